"""The library face of every command: running a scenario, a sweep, an analysis, the
report, golden traces. The CLI (:mod:`tdo_mj.cli.commands`) only parses arguments, calls these
and prints; a script or notebook calls them the same way::

    from tdo_mj.apps import service
    sc, traces, doc = service.run_scenario("scenarios/scara-tdc-paper.yaml", out=None)
    res = service.run_sweep("sweeps/arm-alpha-noise.yaml", out="logs")
    sc, lins = service.analyze("scenarios/flexarm-ioltdc-paper.yaml")
"""

from collections.abc import Iterator
from pathlib import Path

from tdo_mj.apps.outputs import metrics_doc, run_scenario  # the face re-exports them
from tdo_mj.base import defaults as D
from tdo_mj.base import interrupt
from tdo_mj.base.errors import UserError
from tdo_mj.core import scenario


def analyze(path: str | Path) -> tuple[scenario.Scenario, list]:
    """in: a scenario path.  out: (the scenario, each variant's loop linearised at its
    start and target rest points — :func:`tdo_mj.analysis.linearise.analyze` — each with the
    certificate of its radius and its verdict: stable / unstable / undecided / no rest point,
    docs/theory.md §14)."""
    from tdo_mj.analysis import linearise as analysis

    sc = scenario.load(path)
    return sc, analysis.analyze(sc)


def analyze_each(path: str | Path) -> tuple[scenario.Scenario, list, dict[str, str]]:
    """in: a scenario path.  out: :func:`analyze` of the variants that can be linearised, and
    {variant: why it cannot be} of the others (``tdo-mj analyze``; UserError when none
    can)."""
    from tdo_mj.analysis import linearise as analysis

    sc = scenario.load(path)
    return (sc, *analysis.analyze_each(sc))


def tune(path: str | Path, variant: str | None = None, budget: int = D.TUNE_BUDGET,
         model_scales: tuple = D.TUNE_MODEL_SCALES, verify: int = D.TUNE_VERIFY,
         out: str | Path | None = None, progress: bool = False, poses: tuple = D.TUNE_POSES,
         keep_poles: bool = False) -> dict:
    """in: a scenario path, the variant to tune (None: the first with a tune key), the cap
    on linearisations, the controller model scales, how many candidates to simulate, a
    .yaml path for the tuned scenario (None: none), which poses, whether the tracking poles
    are kept.  out:
    :func:`tdo_mj.apps.tune.tune`'s result
    (+ ``"written"``): the observer's parameters and the tracking poles that minimise the
    worst spectral radius over poses and model scales, verified by batched simulation
    (docs/theory.md §13)."""
    from tdo_mj.apps import tune as T

    if out is not None:
        T.check_out(out, path)
    res = T.tune(path, variant, budget, model_scales, verify, progress, poses, keep_poles)
    opts = dict(budget=budget, poses=poses, verify=verify, keep_poles=keep_poles)
    res["written"] = None if out is None else T.write(res, path, out, options=opts)
    return res


def tune_many(path: str | Path, variants: list[str], budget: int = D.TUNE_BUDGET,
              model_scales: tuple = D.TUNE_MODEL_SCALES, verify: int = D.TUNE_VERIFY,
              out: str | Path | None = None, progress: bool = False,
              poses: tuple = D.TUNE_POSES, keep_poles: bool = False) -> dict:
    """in: as :func:`tune`, with several variants (the first tuned with the tracking poles,
    the others with the poles it chose kept; docs/theory.md §13).  out: {"results": one
    :func:`tdo_mj.apps.tune.tune` result per variant, "written": the tuned scenario's path or
    None}."""
    from tdo_mj.apps import tune as T

    if out is not None:
        T.check_out(out, path)
    if len(set(variants)) != len(variants):
        raise UserError(f"--variant: each variant once, got {' '.join(variants)}")
    res = T.tune_many(path, variants, budget, model_scales, verify, progress, poses,
                      keep_poles)
    opts = dict(budget=budget, poses=poses, verify=verify, keep_poles=keep_poles)
    return {"results": res,
            "written": None if out is None else T.write(res, path, out, options=opts)}


def analyze_rates(path: str | Path,
                  rates: list[float]) -> tuple[scenario.Scenario, dict, dict[str, str]]:
    """in: a scenario path, control rates (Hz).  out: (the scenario, {rate: each variant's
    loop linearised at start and target with ``control.rate`` set to that rate, each with
    its certificate and verdict (docs/theory.md §14)}, {variant: why it cannot be
    linearised} of the variants left out, as :func:`analyze_each`). Gains
    given as numbers (the TDO's ``paper`` gains) are kept; gains given as poles are
    designed anew for each period (docs/theory.md §4.3, §11)."""
    from tdo_mj.analysis import linearise as analysis
    from tdo_mj.apps.sweep.spec import apply

    p = Path(path)
    sc0 = scenario.load(p)
    _, doc = scenario.read_yaml(p)
    out, cannot = {}, {}
    for r in rates:
        d = apply(doc, {"control.rate": float(r)}, where=f"--rates {r:g}", folder=p.parent)
        sc = scenario.parse(d, base=p.parent, path=p)
        out[float(r)], cannot = analysis.analyze_each(sc)
    return sc0, out, cannot


def run_sweep(path: str | Path, out: str | Path = D.OUT, executor: str = D.EXECUTOR,
              address: str | None = None, fresh: bool = False, nthread: int = D.THREADS,
              quiet: bool = False, duration_scale: float = D.DURATION_SCALE,
              record: bool = True,
              large: bool = False) -> dict:
    """in: a sweep file, an output folder, where to run (``local`` batches or ``ray``),
    whether to ignore earlier rows.  out: {"folder", "rows", "files", "resumed", "sweep"}
    (:func:`tdo_mj.apps.sweep.run.run_sweep`: batched, resumable, Ctrl-C keeps finished rows)."""
    from tdo_mj.apps.sweep.run import run_sweep as run

    return run(path, out, executor, address, fresh, nthread, quiet, duration_scale, record,
               large)


def report(out: str | Path, duration_scale: float = D.DURATION_SCALE, grid: tuple | None = None,
           progress=None) -> dict:
    """in: an output folder, a duration factor, the stability map's pole scales.  out:
    :func:`tdo_mj.apps.reproduce.document.build`'s result (verdicts, REPORT.md, figures)."""
    from tdo_mj.apps.reproduce import document

    grid = document.FULL_GRID if grid is None else tuple(grid)
    return document.build(Path(out), duration_scale, grid, progress=progress)


def compare(out: str | Path = D.COMPARE_OUT, quick: bool = False,
            duration_scale: float | None = None, robots: list[str] | None = None,
            kinds: list[str] | None = None, progress=None) -> dict:
    """in: an output folder, the protocol's size (``quick``: a small grid), a factor on the
    durations, the robots and estimator kinds to compare (None: all).  out:
    :func:`tdo_mj.apps.compare.protocol.build`'s result ({"doc", "folder", "files", "notes"}): every
    estimator tuned and compared by one protocol (docs/theory.md §12.7), the folder
    written whole. Options are checked (UserError) before anything runs."""
    from tdo_mj.apps.compare import protocol as C
    from tdo_mj.base.atomic import check_destination

    cfg = C.config(quick, duration_scale, robots, kinds)
    check_destination(out, "folder", probe=True)  # a folder of its own: replaced whole
    with interrupt.deferred():
        return C.build(Path(out), cfg, progress)


def golden(paths: list[str | Path], out: str | Path = D.GOLDEN_OUT,
           decimate: int = D.GOLDEN_DECIMATE, tolerance: bool = True,
           workers: int = D.GOLDEN_WORKERS) -> Iterator[tuple]:
    """in: scenario paths, a folder, keep every decimate-th tick, whether to measure the
    tolerance, processes for its reruns.  out: yields (scenario, metrics document, tolerance
    document or None) as each is written — decimated MCAP golden traces in ``out/<name>/``
    and, with ``tolerance``, ``tolerance.json`` beside them (:mod:`tdo_mj.core.record.golden`:
    this machine's fingerprint, each variant's envelope from perturbed reruns, its horizon
    and divergence window). The reruns of every scenario share one pool of ``workers``
    processes and start as soon as that scenario's golden run is written."""
    from tdo_mj.core.record import golden as G

    with G.Reruns(workers if tolerance else 1) as rr:
        pending = []
        for p in paths:
            sc, traces, doc = run_scenario(p, out, progress=False, rrd=False, pose_rate=0.0,
                                           decimate=decimate)
            pending.append((sc, doc, rr.submit(p, traces, decimate) if tolerance else None))
        for sc, doc, result in pending:
            tol = None if result is None else result()
            if tol is not None:
                G.write_tolerance(Path(out) / sc.name, tol)
            else:  # a stale one would describe other traces
                (Path(out) / sc.name / G.TOLERANCE_FILE).unlink(missing_ok=True)
            yield sc, doc, tol


__all__ = ["analyze", "analyze_each", "analyze_rates", "compare", "golden", "metrics_doc",
           "report", "run_scenario", "run_sweep", "tune", "tune_many"]
