"""``tdo-mj run SCENARIO.yaml [--out DIR]``: run every variant, print a comparison table and
write ``DIR/<name>/`` — ``<name>.rrd``, one ``<variant>.mcap`` each, ``metrics.json`` —
replacing any earlier run's folder whole (see :mod:`tdo_mj.record.session`)."""

import platform
from pathlib import Path

import mujoco

from tdo_mj import __version__, interrupt, metrics, runner, scenario


def metrics_doc(sc: scenario.Scenario, path: str | Path, traces: dict,
                complete: bool = True) -> dict:
    """out: the metrics.json document of a run (the variants that ran)."""
    target = sc.reference.target
    return {"scenario": sc.name, "seed": sc.seed, "file": str(path), "complete": complete,
            "versions": {"tdo_mj": __version__, "mujoco": mujoco.__version__,
                         "python": platform.python_version()},
            "variants": {name: {"status": tr.status, **metrics.metrics(tr, sc.kind, target)}
                         for name, tr in traces.items()}}


@interrupt.deferred()
def run_scenario(path: str | Path, out: str | Path | None = "logs", progress: bool = True,
                 rrd: bool = True, mcap: bool = True, pose_rate: float = 50.0,
                 decimate: int = 1) -> tuple[scenario.Scenario, dict, dict]:
    """in: scenario path, output folder (None: write nothing), which recordings.
    out: (scenario, traces, metrics document). Validates everything before running or
    writing. SIGINT/SIGTERM stop the run between two ticks (:mod:`tdo_mj.interrupt`): the
    folder still gets every tick run so far (marked interrupted) before KeyboardInterrupt
    propagates."""
    sc = scenario.load(path)
    if out is None:
        traces = runner.run(sc, progress=progress)
        return sc, traces, metrics_doc(sc, path, traces)
    from tdo_mj.record.session import Recorder

    rec = Recorder(sc, out, rrd=rrd, mcap=mcap, pose_rate=pose_rate, decimate=decimate)
    try:
        runner.run(sc, progress=progress, sink=rec)
    except BaseException:
        rec.finish(metrics_doc(sc, path, rec.traces, complete=False))
        raise
    doc = metrics_doc(sc, path, rec.traces)
    rec.finish(doc)
    return sc, rec.traces, doc


def print_table(sc: scenario.Scenario, doc: dict) -> None:
    """in: a scenario and its metrics document.  Prints one row per variant."""
    outs = sc.robot.outputs
    zn = sc.robot.z_names
    hdr = f"{'variant':<14}{'status':<16}" + "".join(
        f"{o + ' rms':>12}{'ovs %':>9}{'settle s':>9}" for o in outs) + "".join(
        f"{'e(' + z + ')':>11}" for z in zn[1::2]) + f"{'u peak':>20}"
    print(f"\n{sc.name}: {sc.controller.kind}, {sc.plant.backend} backend, {sc.duration:g} s, "
          f"seed {sc.seed}")
    print(hdr)
    for name, m in doc["variants"].items():
        st = f"diverged@{m['diverged_at']:.3f}s" if m["diverged"] else m.get("status", "ok")
        st = "ok" if st == "complete" else st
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
