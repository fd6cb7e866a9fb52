"""Golden traces with a measured tolerance: two strengths of comparison (docs/theory.md §15).

A golden folder (``tests/golden/<scenario>/``) holds one decimated MCAP per variant and
``tolerance.json``: the fingerprint of the machine that wrote it and, per variant, the
envelope of round-off — how far the same variant moves when rerun from starts perturbed at
round-off level (:data:`PERTURBATIONS`) — up to a horizon, then its status and the spread of
its divergence time.

    from tdo_mj.core.record import golden
    verdict = golden.check(runner.run(sc), "tests/golden/scara-tdc-paper")
    assert verdict.ok, verdict   # verdict.strength: "bit-identical" or "tolerance"

- same :func:`tdo_mj.base.provenance.numerics_key` as the golden's → **bit-identical**: every
  value equal (rtol = atol = 0);
- otherwise → **tolerance**: ``|actual − golden| ≤ FACTOR·envelope(t) + FLOOR·scale(t) +
  ATOL`` per signal column up to the variant's horizon, then the status, and a divergence
  time inside the measured spread widened by :data:`MARGIN_TICKS` ticks on each side.
"""

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tdo_mj.base import defaults as D
from tdo_mj.base import provenance
from tdo_mj.base.errors import UserError
from tdo_mj.core import runner, scenario
from tdo_mj.core.loop import Loop
from tdo_mj.core.record.diff import Difference, diff, load
from tdo_mj.core.record.layout import GROUPS, columns
from tdo_mj.core.trace import Trace

FORMAT = "tdo_mj.golden-tolerance/1"
TOLERANCE_FILE = "tolerance.json"
EPS = 2.0**-52  # one unit of round-off relative to 1
# The reruns behind an envelope: (kind, argument).
# - ("kernel", core): the variant unperturbed in a process with OPENBLAS_CORETYPE=core —
#   another BLAS kernel's rounding of numpy's products, as another make of CPU has it
#   (Nehalem: SSE, no FMA; Katmai: generic; both run on any x86-64; on this AMD EPYC the
#   default is Haswell, FMA). Elsewhere a core type that does not apply gives a plain rerun.
# - ("jitter", seed): each measured output y(k) from tick 0 on, and from tick 1 on each
#   component of the observer's z_hat (before the controller reads it) and of the torque
#   u, times (1 + s·EPS), s ∈ {−1, 0, 1} drawn from generators seeded with the seed — the
#   rounding of the observer's and the controller's products changed at every tick.
#   z_hat and u are left alone at tick 0: x(0) is exact on every machine.
# - ("x0", k), x(0) times (1 + k·EPS), is available but not used: at the arm's start (link
#   2 at π/2, where cos is ~6e-17) one unit of round-off in x(0) changes u(0) twelvefold,
#   which no kernel does (every OpenBLAS core type gives u(0) bit for bit).
# Sandybridge (AVX, no FMA) is left out on purpose: tests/test_golden.py checks the
# tolerance against it, a kernel the envelope has not seen.
PERTURBATIONS = (("kernel", "Nehalem"), ("kernel", "Katmai"), ("jitter", 1), ("jitter", 2))
FACTOR = 10.0  # tolerance = FACTOR × the measured envelope (chosen from docs/reproduction/DRIFT.md)
FLOOR = 1e-12  # plus FLOOR × the column's running scale max|golden| so far
ATOL = 1e-15  # plus this absolute floor (a column that is exactly zero so far)
FRACTION = 1e-3  # the horizon ends where an envelope exceeds this share of its column's scale
MARGIN_TICKS = 10  # a divergence-time spread is widened by this many ticks on each side


# ---- measuring: the envelope of round-off --------------------------------------------------

def decimated(tr: Trace, decimate: int) -> dict[str, np.ndarray]:
    """in: a full trace, keep every decimate-th tick.  out: {"k": tick indices, group:
    (ticks, columns)} — the rows a golden MCAP of that decimation holds."""
    k = np.arange(0, tr.n_written, decimate)
    out = {"k": k}
    for g in GROUPS:
        a = getattr(tr, g)
        if a is not None:
            out[g] = np.asarray(a[k], dtype=float).reshape(len(k), -1)
    return out


def gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """out: |a − b| row by row, 0 where both are NaN (or equal infinities), inf where only
    one is finite; rows beyond the shorter side are inf."""
    n = min(len(a), len(b))
    with np.errstate(all="ignore"):
        d = np.abs(a[:n] - b[:n])
        same = (a[:n] == b[:n]) | (np.isnan(a[:n]) & np.isnan(b[:n]))
    d = np.where(same, 0.0, np.where(np.isnan(d), np.inf, d))
    pad = np.full((max(len(a), len(b)) - n, a.shape[1]), np.inf)
    return np.vstack([d, pad])[: len(a)]


def envelope(golden: dict[str, np.ndarray], reruns: list[dict[str, np.ndarray]]
             ) -> dict[str, np.ndarray]:
    """in: the golden's decimated rows and each perturbed rerun's (:func:`decimated`).
    out: {group: (ticks, columns)} — the running maximum over time of |golden − rerun|,
    maximal over the reruns (inf from where a rerun lacks a tick the golden has)."""
    out = {}
    for g in GROUPS:
        if g not in golden:
            continue
        e = np.zeros_like(golden[g])
        for r in reruns:
            e = np.maximum(e, gap(golden[g], r[g]))
        out[g] = np.maximum.accumulate(e, axis=0) if len(e) else e
    return out


def running_scale(rows: np.ndarray) -> np.ndarray:
    """in: (ticks, columns).  out: the running max of |value| (NaN and inf ignored)."""
    a = np.where(np.isfinite(rows), np.abs(rows), 0.0)
    return np.maximum.accumulate(a, axis=0) if len(a) else a


def scale(rows: np.ndarray) -> np.ndarray:
    """in: (ticks, columns).  out: (columns,) — a column's scale, max |value| over the rows
    (NaN and inf ignored; 0 for no rows)."""
    return np.where(np.isfinite(rows), np.abs(rows), 0.0).max(axis=0, initial=0.0)


def horizon(golden: dict[str, np.ndarray], env: dict[str, np.ndarray], L: float,
            first_divergence: float | None) -> tuple[int, str]:
    """in: decimated golden rows, their envelope, the period, the earliest divergence time
    of golden and reruns (None: none diverged).  out: (the last comparable tick index,
    why the comparison stops there: "end", "diverges" or "envelope")."""
    k = golden["k"]
    before = np.ones(len(k), bool) if first_divergence is None else (
        k * L <= first_divergence - MARGIN_TICKS * L)
    ok = np.ones(len(k), bool)
    for g, e in env.items():
        ok &= (e <= FRACTION * scale(golden[g][before]) + ATOL).all(axis=1)
    firsts = {"envelope": _first_false(ok)}
    if first_divergence is not None:
        firsts["diverges"] = _first_false(before)
    reason, i = min(firsts.items(), key=lambda kv: kv[1])
    if i >= len(k):
        return int(k[-1]) if len(k) else -1, "end"
    return (int(k[i - 1]) if i > 0 else -1), reason


def _first_false(ok: np.ndarray) -> int:
    """out: the index of the first False (len(ok) when all are True)."""
    bad = np.nonzero(~ok)[0]
    return int(bad[0]) if len(bad) else len(ok)


def grid_up(v: np.ndarray) -> np.ndarray:
    """out: each value rounded up onto the quarter-decade grid 10^(j/4) (0 stays 0, inf
    stays inf) — a compact, conservative envelope."""
    with np.errstate(divide="ignore", invalid="ignore"):
        j = np.ceil(4 * np.log10(v) - 1e-9)
        g = 10.0 ** (j / 4)
    return np.where(v > 0, np.where(np.isfinite(v), np.maximum(g, v), np.inf), 0.0)


def staircase(k: np.ndarray, e: np.ndarray) -> list[list[float]]:
    """in: ticks, one column's nondecreasing envelope on them.  out: [[tick, value], …] at
    the ticks where the gridded value steps up (the first tick always)."""
    g = grid_up(e)
    keep = np.r_[True, g[1:] != g[:-1]] if len(g) else np.zeros(0, bool)
    return [[int(kk), _up3(vv)] for kk, vv in zip(k[keep], g[keep], strict=True)]


def _up3(v: float) -> float:
    """out: v written with three significant digits, never below v."""
    r = float(f"{v:.3g}")
    return r if r >= v else float(f"{v * 1.006:.3g}")


def variant_tolerance(golden_tr: Trace, reruns: list[Trace], decimate: int) -> dict:
    """in: a golden trace and its perturbed reruns (full rate).  out: the variant's entry of
    ``tolerance.json``: statuses seen, divergence spread and window, horizon, and the
    envelope per group and column as staircases up to the horizon."""
    L = float(golden_tr.meta.get("L") or golden_tr.t[1] - golden_tr.t[0])
    g = decimated(golden_tr, decimate)
    env = envelope(g, [decimated(r, decimate) for r in reruns])
    times = [t.diverged_at for t in [golden_tr, *reruns] if t.diverged]
    spread = [min(times), max(times)] if times else None
    last, reason = horizon(g, env, L, spread[0] if spread else None)
    keep = g["k"] <= last
    cols = columns(golden_tr.meta["kind"])
    stairs = {gr: {c: staircase(g["k"][keep], e[keep][:, i]) for i, c in enumerate(cols[gr])}
              for gr, e in env.items()}
    window = None if spread is None else [spread[0] - MARGIN_TICKS * L,
                                          spread[1] + MARGIN_TICKS * L]
    return {"status": golden_tr.status,
            "statuses": sorted({t.status for t in [golden_tr, *reruns]}),
            "diverged_at": golden_tr.diverged_at, "diverged_spread": spread,
            "diverged_window": window, "horizon_tick": last,
            "horizon_s": round(last * L, 9), "horizon_reason": reason, "envelope": stairs}


# ---- the reruns ---------------------------------------------------------------------------

class _Jitter:
    """A controller whose inputs and output are rounded differently: from the second call
    on, before each call every component of the observer's z_hat, after it every torque,
    times (1 + s·EPS)."""

    def __init__(self, inner, seed: int):
        self.inner, self.rng = inner, np.random.Generator(np.random.PCG64(seed))
        self.k = 0

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def reset(self) -> None:
        self.inner.reset()
        self.k = 0

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        self.k += 1
        if self.k == 1:  # tick 0: exact everywhere
            return self.inner(obs, yd, y)
        z = obs.z_hat
        z *= 1.0 + EPS * self.rng.integers(-1, 2, z.shape)
        u = self.inner(obs, yd, y)
        u *= 1.0 + EPS * self.rng.integers(-1, 2, u.shape)
        return u


def _jittered_measure(measure, seed: int):
    """out: the sensor's measure(y_true, k) with each measured component times (1 + s·EPS)
    from tick 0 on (what the observer's products on y see under another rounding)."""
    rng = np.random.Generator(np.random.PCG64([seed, 1]))

    def jittered(y_true: np.ndarray, k: int) -> np.ndarray:
        y = measure(y_true, k)
        y *= 1.0 + EPS * rng.integers(-1, 2, y.shape)
        return y
    return jittered


def run_perturbed(sc, variant_name: str, perturbation: tuple[str, int] | None) -> Trace:
    """in: a scenario, a variant's name, a perturbation from :data:`PERTURBATIONS` (None:
    none).  out: the variant's full trace, run from that start by the loop of
    :func:`tdo_mj.core.runner.run_lanes` (one lane)."""
    v = next(v for v in sc.variants if v.name == variant_name)
    parts = runner.build([(sc, v)])
    if perturbation is not None and perturbation[0] != "kernel":  # a kernel: the process's
        kind, k = perturbation
        if kind == "x0":
            parts.x0 = parts.x0 * (1.0 + k * EPS)
        elif kind == "jitter":
            parts.controller = _Jitter(parts.controller, k)
            parts.sensor.measure = _jittered_measure(parts.sensor.measure, k)
        else:
            raise ValueError(f"unknown perturbation {kind!r}")
    loop = Loop(parts, [v.name])
    loop.traces[0].meta = runner.trace_meta(sc, v, parts.plant.physics_dt)
    return loop.run()[0]


def _rerun_job(job: tuple) -> tuple:
    """in: (scenario path, variant, perturbation).  out: (variant, the rerun reduced to
    :class:`_Light`) — one job of a process pool."""
    path, name, pert = job
    return name, _Light.of(run_perturbed(scenario.load(path), name, pert))


@dataclass
class _Light:
    """A full trace reduced to what an envelope needs (picklable, small)."""

    meta: dict
    n_written: int
    status: str
    diverged: bool
    diverged_at: float | None
    arrays: dict = field(default_factory=dict)

    @classmethod
    def of(cls, tr: Trace) -> "_Light":
        arr = {g: np.array(getattr(tr, g)[: tr.n_written]) for g in GROUPS
               if getattr(tr, g) is not None}
        return cls(dict(tr.meta), tr.n_written, tr.status, tr.diverged, tr.diverged_at, arr)

    def __getattr__(self, name: str):
        if name in GROUPS:
            return self.__dict__["arrays"].get(name)
        raise AttributeError(name)

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n_written) * float(self.meta["L"])


def document(traces: dict[str, Trace], reruns: dict[str, list], decimate: int) -> dict:
    """in: a golden run's traces (full rate), each variant's perturbed reruns, the golden's
    decimation.  out: the ``tolerance.json`` document: this machine's fingerprint and
    numerics key, the constants, and :func:`variant_tolerance` per variant."""
    fp = provenance.fingerprint()
    return {"format": FORMAT, "fingerprint": fp, "numerics_key": list(provenance.numerics_key(fp)),
            "decimate": decimate, "factor": FACTOR, "floor": FLOOR, "atol": ATOL,
            "fraction": FRACTION, "margin_ticks": MARGIN_TICKS,
            "perturbations": [list(p) for p in PERTURBATIONS],
            "variants": {v: variant_tolerance(tr, reruns[v], decimate) for v, tr in traces.items()}}


class Reruns:
    """A pool of ``workers`` spawned processes running the perturbed reruns of many
    scenarios at once (1 worker: in this process)::

        with Reruns(2) as rr:
            pending = rr.submit(path, traces, 20)   # returns at once
            doc = pending()                          # the tolerance document

    A "kernel" rerun runs in a pool whose processes start with that OPENBLAS_CORETYPE (one
    pool per core type, ``workers`` processes shared out); the others in a plain pool.
    """

    def __init__(self, workers: int = D.GOLDEN_WORKERS):
        self.workers, self.pools = workers, {}

    def __enter__(self) -> "Reruns":
        return self

    def __exit__(self, *exc) -> None:
        for ex in self.pools.values():
            ex.shutdown(cancel_futures=exc[0] is not None)

    def _pool(self, core: str | None):
        """out: the pool whose processes run with OPENBLAS_CORETYPE=core (None: as this
        one), started on first use."""
        if core not in self.pools:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            n = max(1, self.workers // 2) if core else self.workers
            old = os.environ.get("OPENBLAS_CORETYPE")
            if core:
                os.environ["OPENBLAS_CORETYPE"] = core  # inherited by the spawned processes
            try:
                ex = ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"))
                ex.submit(int, 0).result()  # spawn them now, under this environment
            finally:
                if old is None:
                    os.environ.pop("OPENBLAS_CORETYPE", None)
                else:
                    os.environ["OPENBLAS_CORETYPE"] = old
            self.pools[core] = ex
        return self.pools[core]

    def submit(self, path: str | Path, traces: dict[str, Trace], decimate: int):
        """in: a scenario path, its golden run's traces, the decimation.  out: a function
        returning its :func:`document` (waiting for the reruns)."""
        jobs = [(str(path), v, p) for v in traces for p in PERTURBATIONS]
        futures = [self._pool(j[2][1] if j[2][0] == "kernel" else None).submit(_rerun_job, j)
                   for j in jobs]

        def result() -> dict:
            res = [f.result() for f in futures]
            reruns: dict[str, list] = {v: [] for v in traces}
            for name, light in res:
                reruns[name].append(light)
            return document(traces, reruns, decimate)
        return result


def tolerances(path: str | Path, traces: dict[str, Trace], decimate: int,
               workers: int = D.GOLDEN_WORKERS) -> dict:
    """in: a scenario path, its golden run's traces (full rate), the golden's decimation,
    processes for the reruns.  out: its ``tolerance.json`` document (:func:`document`;
    ``len(PERTURBATIONS)`` reruns a variant)."""
    with Reruns(workers) as rr:
        return rr.submit(path, traces, decimate)()


def write_tolerance(folder: str | Path, doc: dict) -> Path:
    """in: a golden folder, a :func:`tolerances` document.  out: the file written (the
    header indented, one line per variant)."""
    p = Path(folder) / TOLERANCE_FILE
    head = json.dumps({k: v for k, v in doc.items() if k != "variants"}, indent=1)
    rows = ",\n".join(f"  {json.dumps(v)}: {json.dumps(e, separators=(',', ':'))}"
                      for v, e in doc["variants"].items())
    p.write_text(f'{head[:-2]},\n "variants": {{\n{rows}\n }}\n}}\n', encoding="utf-8")
    return p


# ---- comparing ----------------------------------------------------------------------------

class GoldenUnavailableError(UserError):
    """A golden folder that cannot be compared with: no tolerance file, or unreadable."""


def read_tolerance(folder: str | Path) -> dict:
    """in: a golden folder.  out: its ``tolerance.json`` document; GoldenUnavailableError when it
    is missing, unreadable or of another format."""
    p = Path(folder) / TOLERANCE_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GoldenUnavailableError(f"{p}: no tolerance file (regenerate: tests/golden/README.md)"
                                ) from None
    except (OSError, ValueError) as e:
        raise GoldenUnavailableError(f"{p}: unreadable ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise GoldenUnavailableError(f"{p}: not a {FORMAT} document")
    return doc


@dataclass
class Verdict:
    """The outcome of comparing a run with a golden folder."""

    folder: str
    strength: str  # "bit-identical" | "tolerance"
    differences: list[Difference]
    why: str  # why this strength (the fingerprint fields that differ)
    notes: list[str] = field(default_factory=list)  # horizons, divergence windows

    @property
    def ok(self) -> bool:
        return not self.differences

    def __str__(self) -> str:
        head = f"{self.folder}: {self.strength} comparison ({self.why})"
        if self.ok:
            return head + ": equal" + "".join(f"\n  {n}" for n in self.notes)
        lines = [str(d) for d in self.differences[:8]]
        more = f"\n  … and {len(self.differences) - 8} more" if len(self.differences) > 8 else ""
        return head + ": differs\n  " + "\n  ".join(lines) + more


def strength_for(doc: dict) -> tuple[str, str]:
    """in: a tolerance document.  out: ("bit-identical" | "tolerance", why) — bit-identical
    when this machine's numerics key equals the golden's."""
    mine = provenance.fingerprint()
    if tuple(doc.get("numerics_key", ())) == provenance.numerics_key(mine):
        return "bit-identical", "same numerics key as the golden's machine"
    diff = provenance.differences(doc.get("fingerprint", {}), mine)
    return "tolerance", "numerics differ: " + "; ".join(diff or ["fingerprint fields"])


def check(actual: dict[str, Trace], folder: str | Path, strength: str | None = None) -> Verdict:
    """in: {variant: Trace} of a run, its golden folder, optionally a forced strength.
    out: the :class:`Verdict`. Raises GoldenUnavailableError when the folder cannot be compared."""
    doc = read_tolerance(folder)
    try:
        expected = load(folder)
    except UserError as e:
        raise GoldenUnavailableError(str(e)) from None
    chosen, why = strength_for(doc)
    if strength is not None and strength != chosen:
        chosen, why = strength, f"forced ({why})"
    if chosen == "bit-identical":
        return Verdict(str(folder), chosen, diff(actual, expected, 0.0, 0.0), why)
    diffs, notes = [], []
    for v in sorted(set(actual) | set(expected)):
        if v not in actual or v not in expected or v not in doc["variants"]:
            diffs += diff({v: actual[v]} if v in actual else {},
                             {v: expected[v]} if v in expected else {})
            continue
        tol = doc["variants"][v]
        d = within(actual[v], expected[v], tol, doc)
        diffs += d
        notes.append(_note(v, tol))
    return Verdict(str(folder), "tolerance", diffs, why, notes)


def _note(v: str, tol: dict) -> str:
    w = tol["diverged_window"]
    div = "" if w is None else f", diverges in [{w[0]:.4g}, {w[1]:.4g}] s"
    return (f"{v}: compared up to t = {tol['horizon_s']:.4g} s ({tol['horizon_reason']}), "
            f"status {'/'.join(tol['statuses'])}{div}")


def bound(tol: dict, doc: dict, group: str, kind: str, k: np.ndarray,
          expected_rows: np.ndarray) -> np.ndarray:
    """in: a variant's tolerance entry, the document, a group, the robot kind, tick indices,
    the golden's rows there (up to the horizon).  out: (ticks, columns) — FACTOR·envelope +
    FLOOR·scale + ATOL, the scale a column's max |golden| over those rows."""
    stairs = tol["envelope"][group]
    env = np.zeros(expected_rows.shape)
    for i, c in enumerate(columns(kind)[group]):
        s = np.asarray(stairs[c], dtype=float).reshape(-1, 2)
        j = np.searchsorted(s[:, 0], k, side="right") - 1
        env[:, i] = np.where(j >= 0, s[np.maximum(j, 0), 1], np.inf)
    return doc["factor"] * env + doc["floor"] * scale(expected_rows) + doc["atol"]


def within(actual: Trace, expected: Trace, tol: dict, doc: dict) -> list[Difference]:
    """in: one variant's run and golden, its tolerance entry and document.  out: the
    differences: a column beyond :func:`bound` up to the horizon (first tick), a tick the run
    lacks, a status outside those measured, a divergence time outside the window."""
    v, kind = expected.variant, expected.meta.get("kind")
    L = float(expected.meta.get("L"))
    ke = np.rint(expected.t[: expected.n_written] / L).astype(np.int64)
    ie = np.nonzero(ke <= tol["horizon_tick"])[0]
    k = ke[ie]
    ka = np.rint(actual.t[: actual.n_written] / L).astype(np.int64)
    out = []
    reach = np.isin(k, ka)  # the run holds every golden tick up to the horizon
    if not reach.all():
        out.append(Difference(v, "ticks", float(k[~reach][0] * L), f"{len(ka)} ticks",
                              f"every tick up to the horizon t = {k[-1] * L:.6g} s"))
        k, ie = k[reach], ie[reach]
    ia = np.searchsorted(ka, k)
    for g in tol["envelope"]:
        A, E = getattr(actual, g), getattr(expected, g)
        if A is None or E is None or not len(k):
            continue
        A, E = A[ia].reshape(len(k), -1), E[ie].reshape(len(k), -1)
        diff = gap(A, E)
        bad = diff > bound(tol, doc, g, kind, k, E)
        for c in np.nonzero(bad.any(axis=0))[0]:
            r = np.nonzero(bad[:, c])[0]
            out.append(Difference(v, f"{g}[{columns(kind)[g][c]}] (tolerance)",
                                  float(k[r[0]] * L), float(A[r[0], c]), float(E[r[0], c]),
                                  len(r)))
    out += _status(actual, tol, v)
    out.sort(key=lambda d: (d.t is not None, d.t if d.t is not None else 0.0))
    return out


def _status(actual: Trace, tol: dict, v: str) -> list[Difference]:
    out = []
    if actual.status not in tol["statuses"]:
        out.append(Difference(v, "status", None, actual.status, "/".join(tol["statuses"])))
    w = tol["diverged_window"]
    if actual.diverged and w is not None and not w[0] <= actual.diverged_at <= w[1]:
        out.append(Difference(v, "diverged_at", actual.diverged_at, actual.diverged_at,
                              f"within [{w[0]:.6g}, {w[1]:.6g}] s"))
    return out

