"""``tdo-mj run SCENARIO.yaml [--out DIR]``: run every variant, print a comparison table and
write ``DIR/<name>/metrics.json`` (atomically: a file is whole or absent)."""

import json
import os
import platform
from pathlib import Path

import mujoco

from tdo_mj import __version__, metrics, runner, scenario


def run_scenario(path: str | Path, out: str | Path | None = "logs",
                 progress: bool = True) -> tuple[scenario.Scenario, dict, dict]:
    """in: scenario path, output folder (None: write nothing).  out: (scenario, traces,
    metrics document). Validates everything before running or writing."""
    sc = scenario.load(path)
    traces = runner.run(sc, progress=progress)
    target = sc.reference.get("target")
    doc = {"scenario": sc.name, "seed": sc.seed, "file": str(path),
           "versions": {"tdo_mj": __version__, "mujoco": mujoco.__version__,
                        "python": platform.python_version()},
           "variants": {name: metrics.metrics(tr, sc.kind, target)
                        for name, tr in traces.items()}}
    if out is not None:
        d = Path(out) / sc.name
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / ".metrics.json.tmp"
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, d / "metrics.json")
    return sc, traces, doc


def print_table(sc: scenario.Scenario, doc: dict) -> None:
    outs = metrics.OUTPUTS[sc.kind]
    zn = metrics.Z_NAMES[sc.kind]
    hdr = f"{'variant':<14}{'status':<16}" + "".join(
        f"{o + ' rms':>12}{'ovs %':>9}{'settle s':>9}" for o in outs) + "".join(
        f"{'e(' + z + ')':>11}" for z in zn[1::2]) + f"{'u peak':>20}"
    print(f"\n{sc.name}: {sc.controller}, {sc.backend} backend, {sc.duration:g} s, seed {sc.seed}")
    print(hdr)
    for name, m in doc["variants"].items():
        st = f"diverged@{m['diverged_at']:.3f}s" if m["diverged"] else "ok"
        row = f"{name:<14}{st:<16}"
        for o in outs:
            t = m["tracking"][o]
            row += f"{_g(t['rms']):>12}{_g(t.get('overshoot_pct')):>9}" \
                   f"{_g(t.get('settling_time_s')):>9}"
        for z in zn[1::2]:
            row += f"{_g(m['estimation_rms'][z]):>11}"
        row += f"{'/'.join(_g(u) for u in m['u_peak']):>20}"
        print(row)


def _g(v) -> str:
    return "-" if v is None else f" {v:.3g}"
