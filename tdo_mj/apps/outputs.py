"""A scenario run into its folder: the run itself (:func:`run_scenario`) and the
metrics.json document (:func:`metrics_doc`) — the layer :mod:`tdo_mj.apps.service` (the
commands' face), the sweep and the reproduction all run scenarios through.
"""

from pathlib import Path

from tdo_mj.base import defaults as D
from tdo_mj.base import interrupt, provenance
from tdo_mj.base.atomic import check_destination
from tdo_mj.base.errors import UserError
from tdo_mj.core import metrics, runner, scenario


def metrics_doc(sc: scenario.Scenario, path: str | Path, traces: dict,
                complete: bool = True) -> dict:
    """out: the metrics.json document of a run (the variants that ran); ``versions`` is
    the machine's :func:`tdo_mj.base.provenance.fingerprint` (the versions of tdo_mj, MuJoCo,
    numpy, scipy and Python, the CPU, the BLAS kernel)."""
    target = sc.reference.target
    ms = {name: {"status": tr.status, **metrics.metrics(tr, sc.kind, target)}
          for name, tr in traces.items()}
    oracle = next((v.name for v in sc.variants if v.observer.kind == "oracle"), None)
    return {"scenario": sc.name, "seed": sc.seed, "file": str(path), "complete": complete,
            "hardware": sc.hardware, "versions": dict(provenance.fingerprint()),
            "variants": metrics.with_baseline(ms, oracle)}


def run_scenario(path: str | Path, out: str | Path | None = D.OUT, progress: bool = True,
                 rrd: bool = True, mcap: bool = True, pose_rate: float = D.POSE_RATE,
                 decimate: int = 1, base: str | Path | None = None, large: bool = False,
                 hardware: str | None = None, start: str | None = None
                 ) -> tuple[scenario.Scenario, dict, dict]:
    """in: scenario path, output folder (None: write nothing), which recordings, the folder
    its relative paths and plug-ins are looked up in (default: the file's own), a hardware
    profile and a named start to run it on and from (:func:`tdo_mj.core.scenario.edited`).
    out: (scenario, traces, metrics document). Validates everything before running or
    writing. SIGINT/SIGTERM stop the run between two ticks (:mod:`tdo_mj.base.interrupt`): the
    folder still gets every tick run so far (marked interrupted) before KeyboardInterrupt
    propagates. Any other failure (a plug-in's error) removes the partial folder, so the
    previous run's folder is left as it was. A run beyond :func:`tdo_mj.core.runner.budget`'s
    limits is refused; one that is merely large needs ``large=True``. Validation runs
    before the graceful-stop mode (a Ctrl-C there stops at once)."""
    sc = scenario.load(path, base, hardware, start)
    runner.check_budget(sc, large)
    if out is not None:
        check_destination(out, "into", probe=True)
    with interrupt.deferred():
        return _run_recorded(sc, path, out, progress, rrd, mcap, pose_rate, decimate)


def _run_recorded(sc, path, out, progress, rrd, mcap, pose_rate, decimate) -> tuple:
    if out is None:
        traces = runner.run(sc, progress=progress)
        return sc, traces, metrics_doc(sc, path, traces)
    from tdo_mj.core.record.session import Recorder

    rec = Recorder(sc, out, rrd=rrd, mcap=mcap, pose_rate=pose_rate, decimate=decimate)
    try:
        runner.run(sc, progress=progress, sink=rec)
    except KeyboardInterrupt:  # a stop: the ticks run so far, whole and marked
        rec.finish(metrics_doc(sc, path, rec.traces, complete=False))
        raise
    except OSError as e:  # a write failed (a full disk): one line, the old output stays
        rec.abort()
        raise UserError(f"{e.filename or out}: cannot write ({e.strerror or e})") from None
    except BaseException:  # a failure: the previous good output stays
        rec.abort()
        raise
    doc = metrics_doc(sc, path, rec.traces)
    rec.finish(doc)
    return sc, rec.traces, {**doc, "replaced": rec.replaced}  # how many files it replaced

