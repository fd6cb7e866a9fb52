"""The drift table (docs/reproduction/DRIFT.md): how far every shipped scenario's variants move
when the same code runs on other numerics — another OpenBLAS kernel, numpy's SIMD loops
masked, another MuJoCo — and how that compares with the golden tolerance (docs/theory.md §15).

    python -m tdo_mj.apps.reproduce.drift [--out docs/reproduction/DRIFT.md] [--golden tests/golden]

Each environment runs every shipped scenario in a fresh process (``--worker``), full rate;
each is compared with this machine's run (the base, also what tests/golden was made from):
the largest relative difference ``|a − b| / (max|b| so far + ATOL)`` over all signal columns on the
ticks both have, the first time it exceeds 1e-12, 1e-9 and 1e-6, the shift of the divergence
time, and against ``tests/golden/<scenario>/tolerance.json`` on the golden's ticks up to the
horizon: the multiple of the measured envelope (``|a − g| / (envelope + FLOOR·scale +
ATOL)``; FACTOR must exceed every one) and the verdict of the tolerance comparison. Ends with
one JSON line. The MuJoCo environments need their venvs (``/tmp/venv-mj401``, ``…410``:
``python3 -m venv /tmp/venv-mj401 && /tmp/venv-mj401/bin/pip install -e . mujoco==4.0.1``);
one that is missing or crashes is reported as such.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tdo_mj.base import provenance
from tdo_mj.base.jsonable import finite
from tdo_mj.base.paths import ROOT
from tdo_mj.core.record import golden as G
from tdo_mj.core.record.layout import GROUPS
from tdo_mj.core.trace import Trace

THRESHOLDS = (1e-12, 1e-9, 1e-6)
# (name, python interpreter or None for this one, environment variables added)
ENVIRONMENTS = (
    ("rerun", None, {}),
    ("OPENBLAS_CORETYPE=SkylakeX", None, {"OPENBLAS_CORETYPE": "SkylakeX"}),
    ("OPENBLAS_CORETYPE=Sandybridge", None, {"OPENBLAS_CORETYPE": "Sandybridge"}),
    ("OPENBLAS_CORETYPE=Nehalem", None, {"OPENBLAS_CORETYPE": "Nehalem"}),
    ("NPY_DISABLE_CPU_FEATURES=X86_V3", None, {"NPY_DISABLE_CPU_FEATURES": "X86_V3"}),
    ("MuJoCo 4.0.1", "/tmp/venv-mj401/bin/python", {}),
    ("MuJoCo 4.1.0", "/tmp/venv-mj410/bin/python", {}),
)


# ---- the worker: one environment's runs ---------------------------------------------------

def worker(out: Path, paths: list[Path]) -> None:
    """in: an .npz to write, scenario files.  out: every variant's full trace (each group's
    rows, status, divergence time, period, kind) and this process's fingerprint in ``out``."""
    from tdo_mj.core import runner, scenario

    arrays = {f"probe/{k}": v for k, v in probes().items()}
    meta = {"fingerprint": provenance.fingerprint(), "runs": {}}
    for p in paths:
        sc = scenario.load(p)
        for v, tr in runner.run(sc).items():
            n = tr.n_written
            for g in GROUPS:
                if getattr(tr, g) is not None:
                    arrays[f"{sc.name}/{v}/{g}"] = np.asarray(getattr(tr, g)[:n])
            meta["runs"].setdefault(sc.name, {})[v] = {
                "n": n, "status": tr.status, "diverged_at": tr.diverged_at,
                "L": sc.L, "kind": sc.kind}
    np.savez_compressed(out, meta=np.array(json.dumps(meta)), **arrays)


def probes() -> dict[str, np.ndarray]:
    """out: {name: result} of the computations a make of CPU or a version may change, each
    on fixed inputs: numpy ``@`` on the small matrices of the loop (OpenBLAS kernels),
    numpy's dispatched SIMD loops (sin, cos, exp, log, sqrt, tanh, arctan2, sum), and
    1000 MuJoCo steps of the flexible arm from the paper's state under a fixed torque."""
    import mujoco

    rng = np.random.Generator(np.random.PCG64(7))
    out = {}
    for n in (2, 3, 4, 6, 8):
        A, B, v = rng.standard_normal((n, n)), rng.standard_normal((n, n)), rng.standard_normal(n)
        X = rng.standard_normal((5, n))
        out[f"matmul {n}x{n}"] = np.concatenate([(A @ B).ravel(), A @ v, (X @ A.T).ravel(),
                                                 (np.stack([A, B]) @ v[:, None]).ravel()])
    x = rng.uniform(0.1, 3.0, 4096)
    for name, f in (("sin", np.sin), ("cos", np.cos), ("exp", np.exp), ("log", np.log),
                    ("sqrt", np.sqrt), ("tanh", np.tanh)):
        out[f"ufunc {name}"] = f(x)
    out["ufunc arctan2"] = np.arctan2(x, x[::-1])
    out["reduce sum"] = np.array([x.sum(), x[:37].sum(), (x * x[::-1]).sum()])
    m = mujoco.MjModel.from_xml_path(str(ROOT / "assets" / "flexarm.xml"))
    d = mujoco.MjData(m)
    d.qpos[:] = 0.3
    d.ctrl[:] = 0.3
    for _ in range(1000):
        mujoco.mj_step(m, d)
    out["mujoco mj_step ×1000"] = np.concatenate([d.qpos, d.qvel])
    return out


def probe_diff(a: dict, b: dict) -> dict[str, str]:
    """out: {probe: "equal" or "n of m differ, max rel x"} between two :func:`probes`."""
    res = {}
    for k in b:
        if k not in a:
            res[k] = "missing"
            continue
        d = np.abs(a[k] - b[k])
        n = int((a[k] != b[k]).sum())
        rel = float((d / np.maximum(np.abs(b[k]), 1e-300)).max(initial=0))
        res[k] = "equal" if n == 0 else f"{n}/{a[k].size} differ, max rel {rel:.1e}"
    return res


def load_run(path: Path) -> tuple[dict, dict[str, dict[str, Trace]]]:
    """in: a worker's .npz.  out: (its fingerprint, {scenario: {variant: Trace}})."""
    z = np.load(path)
    meta = json.loads(str(z["meta"]))
    meta["fingerprint"] = {**meta["fingerprint"], "_probes": {
        k[6:]: z[k] for k in z.files if k.startswith("probe/")}}
    runs: dict[str, dict[str, Trace]] = {}
    for s, variants in meta["runs"].items():
        for v, m in variants.items():
            g = {k: z[f"{s}/{v}/{k}"] for k in GROUPS if f"{s}/{v}/{k}" in z}
            tr = Trace(variant=v, t=np.arange(m["n"]) * m["L"], n_written=m["n"],
                       status=m["status"], diverged=m["status"] == "diverged",
                       diverged_at=m["diverged_at"], meta={"L": m["L"], "kind": m["kind"]},
                       **{k: g.get(k) for k in ("x", "y_true", "y_meas", "z_hat", "d_hat",
                                                "u", "y_d")},
                       z_true=g.get("z_true"), d_true=g.get("d_true"))
            runs.setdefault(s, {})[v] = tr
    return meta["fingerprint"], runs


def launch(name: str, python: str | None, extra: dict, out: Path) -> subprocess.Popen | str:
    """out: the worker process of one environment, or why it cannot start."""
    exe = python or sys.executable
    if not Path(exe).exists():
        return f"not installed ({exe})"
    env = {**os.environ, **extra, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([exe, "-m", "tdo_mj.apps.reproduce.drift", "--worker", str(out)],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def run_all(folder: Path, parallel: int = 2) -> dict[str, Path | str]:
    """in: a folder for the runs (an environment's .npz already there is reused), workers
    at once.  out: {environment: its .npz, or why none} — the base run ("base", this
    interpreter as it is) and every :data:`ENVIRONMENTS`."""
    todo = [("base", None, {}), *ENVIRONMENTS]
    done: dict[str, Path | str] = {}
    running: list[tuple[str, subprocess.Popen, Path]] = []
    while todo or running:
        while todo and len(running) < parallel:
            name, py, extra = todo.pop(0)
            out = folder / f"{_slug(name)}.npz"
            if out.exists():
                done[name] = out
                continue
            p = launch(name, py, extra, out)
            if isinstance(p, str):
                done[name] = p
            else:
                running.append((name, p, out))
        if not running:
            continue
        name, p, out = running.pop(0)
        _, err = p.communicate()
        done[name] = out if p.returncode == 0 else _crash(p.returncode, err)
    return done


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def _crash(rc: int, err: str) -> str:
    import signal

    if rc < 0:
        return f"crashed ({signal.Signals(-rc).name})"
    last = (err or "").strip().splitlines()[-1:] or [""]
    return f"failed (exit {rc}: {last[0][:80]})"


# ---- the comparison -----------------------------------------------------------------------

def drift(a: Trace, b: Trace) -> dict:
    """in: a run and the base run of one variant.  out: {"max_rel", "first" {threshold: t or
    None}, "ddiv" (divergence-time shift or None), "bit_identical"} on the ticks both have."""
    n = min(a.n_written, b.n_written)
    rel = np.zeros(n)
    same = a.n_written == b.n_written and a.status == b.status
    for g in GROUPS:
        A, B = getattr(a, g), getattr(b, g)
        if A is None or B is None:
            continue
        A, B = A[:n].reshape(n, -1), B[:n].reshape(n, -1)
        gap = G.gap(A, B)
        same &= not gap.any()
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(gap == 0, 0.0, gap / (G.running_scale(B) + G.ATOL))
        rel = np.maximum(rel, r.max(axis=1, initial=0.0))
    L = float(b.meta["L"])
    first = {f"{th:g}": _first_over(rel, th, L) for th in THRESHOLDS}
    ddiv = (a.diverged_at - b.diverged_at) if a.diverged and b.diverged else None
    return {"max_rel": float(rel.max(initial=0.0)), "first": first, "ddiv": ddiv,
            "bit_identical": bool(same), "status": a.status, "flip": _first_flip(a, b, n, L)}


def _first_flip(a: Trace, b: Trace, n: int, L: float) -> float | None:
    """out: the first time the measured outputs differ by more than round-off (a resolver
    count flipped, or the noise path moved), None if never on the ticks both have."""
    d = G.gap(a.y_meas[:n].reshape(n, -1), b.y_meas[:n].reshape(n, -1))
    i = np.nonzero((d > 1e-9).any(axis=1))[0]
    return round(float(i[0] * L), 9) if len(i) else None


def _first_over(rel: np.ndarray, th: float, L: float) -> float | None:
    i = np.nonzero(rel > th)[0]
    return round(float(i[0] * L), 9) if len(i) else None


def against_tolerance(a: Trace, golden_tr: Trace, tol: dict, doc: dict) -> dict:
    """in: a run, the golden trace (decimated), its tolerance entry and document.  out:
    {"multiple": max |a − g| / (envelope + FLOOR·scale + ATOL) up to the horizon,
    "ratio": the same over the full bound (FACTOR applied; ≤ 1 passes), "ok": the verdict of
    :func:`tdo_mj.core.record.golden.within`, "why": its first difference}."""
    L = float(golden_tr.meta["L"])
    ke = np.rint(golden_tr.t[: golden_tr.n_written] / L).astype(np.int64)
    sel = np.nonzero((ke <= tol["horizon_tick"]) & (ke < a.n_written))[0]
    k = ke[sel]
    mult = ratio = 0.0
    unit = {**doc, "factor": 1.0}
    for g in tol["envelope"]:
        A, E = getattr(a, g), getattr(golden_tr, g)
        if A is None or E is None or not len(k):
            continue
        A, E = A[k].reshape(len(k), -1), E[sel].reshape(len(k), -1)
        gap = G.gap(A, E)
        kind = golden_tr.meta["kind"]
        mult = max(mult, float((gap / G.bound(tol, unit, g, kind, k, E)).max(initial=0)))
        ratio = max(ratio, float((gap / G.bound(tol, doc, g, kind, k, E)).max(initial=0)))
    diffs = G.within(a, golden_tr, tol, doc)
    return {"multiple": mult, "ratio": ratio, "ok": not diffs, "horizon": tol["horizon_s"],
            "why": str(diffs[0]) if diffs else ""}


def compare_env(run: dict, base: dict, golden_dir: Path) -> dict:
    """in: one environment's runs and the base runs ({scenario: {variant: Trace}}), the
    golden folder.  out: {scenario: {variant: drift(...) | against_tolerance(...)}}."""
    from tdo_mj.core.record import load

    out = {}
    for s in sorted(base):
        try:
            doc = G.read_tolerance(golden_dir / s)
            gold = load(golden_dir / s)
        except G.GoldenUnavailableError:
            doc, gold = None, {}
        out[s] = {}
        for v, b in base[s].items():
            row = drift(run[s][v], b)
            if doc is not None and v in gold and v in doc["variants"]:
                row |= against_tolerance(run[s][v], gold[v], doc["variants"][v], doc)
            out[s][v] = row
    return out


# ---- the table ----------------------------------------------------------------------------

def summary(name: str, res: dict | str, fp: dict | None, base_fp: dict) -> dict:
    """out: one environment's line of the summary: runnable, what differs in its
    fingerprint, variants bit-identical, the largest drift, envelope multiple and bound ratio,
    whether every variant passes the tolerance comparison."""
    if isinstance(res, str):
        return {"environment": name, "runnable": False, "why": res}
    rows = [r for s in res.values() for r in s.values()]
    return {"environment": name, "runnable": True,
            "differs": provenance.differences(base_fp, fp or {}),
            "bit_identical": sum(r["bit_identical"] for r in rows), "variants": len(rows),
            "max_rel": max(r["max_rel"] for r in rows),
            "count_flips": sum(r["flip"] is not None for r in rows),
            "flips_inside_horizon": sum(r["flip"] is not None and r.get("horizon") is not None
                                        and r["flip"] <= r["horizon"] for r in rows),
            "max_multiple": max((r.get("multiple", 0.0) for r in rows), default=0.0),
            "max_ratio": max((r.get("ratio", 0.0) for r in rows), default=0.0),
            "pass": all(r.get("ok", False) for r in rows),
            "probes": probe_diff((fp or {}).get("_probes", {}), base_fp.get("_probes", {}))}


def _t(x: float | None) -> str:
    return "—" if x is None else f"{x:.3f}"


def _sci(x: float) -> str:
    return "0" if x == 0 else f"{x:.1e}"


def markdown(sums: list[dict], results: dict, base_fp: dict, command: str,
             wall: float) -> str:
    """out: DRIFT.md — the machine, the command, the summary, one table per environment."""
    fp = "\n".join(f"| {k} | {v} |" for k, v in base_fp.items() if not k.startswith("_"))
    lines = ["# Drift between numerics (generated)", "",
             f"Made by `{command}` in {wall:.0f} s on this machine (the base run; "
             "`tests/golden` was written here too):", "", "| field | value |", "|---|---|",
             fp, "",
             "Each environment reruns every shipped scenario in a fresh process; its traces "
             "are compared with the base run's on every tick both have (max relative "
             "difference `|a − b| / (max|b| so far + 1e-15)` over all signal columns, the "
             "first time it exceeds 1e-12, 1e-9, 1e-6) and with the golden tolerance "
             "(`tests/golden/<scenario>/tolerance.json`, docs/theory.md §15) on the golden's "
             f"ticks up to each variant's horizon: the *multiple* of the measured envelope "
             f"(`|a − g| / (envelope + {G.FLOOR:g}·scale + {G.ATOL:g})`) — the factor "
             f"(FACTOR = {G.FACTOR:g}) must exceed every one — and the verdict of the "
             "tolerance comparison (values up to the horizon, then status and divergence "
             "time). The envelope's reruns include the OpenBLAS kernels "
             + ", ".join(p[1] for p in G.PERTURBATIONS if p[0] == "kernel")
             + " (so those rows are covered by construction); Sandybridge is held out. "
             "A kernel that stops with SIGILL cannot run on this CPU. *count flip*: the "
             "first time the measured outputs differ (a resolver count flipped); inside the "
             "horizon the envelope must hold it.", "", "## Summary", "",
             "| environment | differs from the base | bit-identical | max rel | count flips "
             "(inside the horizon) | max multiple | max ratio to bound | tolerance verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for s in sums:
        if not s["runnable"]:
            lines.append(f"| {s['environment']} | {s['why']} | — | — | — | — | — | — |")
            continue
        lines.append(f"| {s['environment']} | {'; '.join(s['differs']) or '(nothing)'} | "
                     f"{s['bit_identical']}/{s['variants']} | {_sci(s['max_rel'])} | "
                     f"{s['count_flips']} ({s['flips_inside_horizon']}) | "
                     f"{s['max_multiple']:.2g} | {s['max_ratio']:.2g} | "
                     f"{'pass' if s['pass'] else 'FAIL'} |")
    lines += _probe_table(sums)
    for name, res in results.items():
        if isinstance(res, str):
            continue
        lines += ["", f"## {name}", "", "| scenario / variant | status | max rel | > 1e-12 "
                  "| > 1e-9 | > 1e-6 | count flip | horizon | Δt div (s) | multiple | verdict |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for s, vs in res.items():
            for v, r in vs.items():
                f = r["first"]
                dd = "—" if r["ddiv"] is None else f"{r['ddiv']:+.3f}"
                verdict = ("pass" if r.get("ok") else f"FAIL: {r.get('why', 'no golden')}"
                           [:90])
                lines.append(f"| {s} / {v} | {r['status']} | {_sci(r['max_rel'])} | "
                             f"{_t(f['1e-12'])} | {_t(f['1e-09'])} | {_t(f['1e-06'])} | "
                             f"{_t(r['flip'])} | {_t(r.get('horizon'))} | {dd} | "
                             f"{r.get('multiple', 0):.2g} | {verdict} |")
    return "\n".join(lines) + "\n"


def _probe_table(sums: list[dict]) -> list[str]:
    """out: the lines of 'Which computation differs': each probe of :func:`probes` in each
    runnable environment, equal or how far it moved from the base."""
    ok = [s for s in sums if s["runnable"]]
    if not ok:
        return []
    names = list(ok[0]["probes"])
    out = ["", "## Which computation differs", "",
           "The same inputs through each computation the loop relies on "
           "(`drift.probes`), compared with the base process:", "",
           "| computation | " + " | ".join(s["environment"] for s in ok) + " |",
           "|---|" + "---|" * len(ok)]
    for n in names:
        out.append(f"| {n} | " + " | ".join(s["probes"].get(n, "—") for s in ok) + " |")
    return out


def main(argv: list[str] | None = None) -> int:
    """in: command-line arguments.  out: 0 — DRIFT.md written, the table's JSON line
    printed; ``--worker OUT`` runs one environment's scenarios instead."""
    ap = argparse.ArgumentParser(prog="python -m tdo_mj.apps.reproduce.drift")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(ROOT / "docs" / "reproduction" / "DRIFT.md"))
    ap.add_argument("--golden", default=str(ROOT / "tests" / "golden"))
    ap.add_argument("--parallel", type=int, default=2, help="environments at once")
    ap.add_argument("--runs", help="keep each environment's runs in this folder (and reuse "
                    "those already there) instead of a temporary one")
    args = ap.parse_args(argv)
    shipped = sorted((ROOT / "scenarios").glob("*.yaml"))
    if args.worker:
        worker(Path(args.worker), shipped)
        return 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tdo_mj-drift-") as tmp:
        folder = Path(args.runs or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        files = run_all(folder, args.parallel)
        base_fp, base = load_run(files.pop("base"))
        results, sums = {}, []
        for name, f in files.items():
            fp, run = (None, f) if isinstance(f, str) else load_run(f)
            results[name] = run if isinstance(run, str) else compare_env(run, base,
                                                                         Path(args.golden))
            sums.append(summary(name, results[name], fp, base_fp))
    wall = time.perf_counter() - t0
    cmd = "python -m tdo_mj.apps.reproduce.drift" + (f" --runs {args.runs}" if args.runs else "")
    Path(args.out).write_text(markdown(sums, results, base_fp, cmd, wall), encoding="utf-8")
    for s in sums:
        print(f"{s['environment']:<34} " + (s["why"] if not s["runnable"] else
              f"bit-identical {s['bit_identical']}/{s['variants']}, max rel "
              f"{_sci(s['max_rel'])}, max multiple {s['max_multiple']:.2g}, "
              f"{'pass' if s['pass'] else 'FAIL'}"))
    print(json.dumps(finite({"factor": G.FACTOR, "wall_s": round(wall, 1),
                             "environments": {s["environment"]: s for s in sums}})))
    return 0


if __name__ == "__main__":
    sys.exit(main())
