"""The runs behind the report: every shipped paper scenario, the arm on both backends
(MuJoCo, and the analytic plant with the paper's printed parameters) and from both initial
states (as printed, and at rest), each with its linearised loop (``tdo-mj analyze``) — with
the printed gains (``scenarios/<stem>.yaml``) and, by the same protocol, with tuned gains
(``<stem>-tuned.yaml``, docs/theory.md §13).

Where a variant diverges, when it does depends on round-off, so each diverging variant is
also run on the other backend and from a perturbed start (:data:`PERTURB` rad on every link
angle): :attr:`Run.spread` holds those divergence times."""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tdo_mj.analysis import linearise as analysis
from tdo_mj.apps import outputs
from tdo_mj.apps.cases import PAPER, Case
from tdo_mj.base.paths import SCENARIOS, shown
from tdo_mj.core import runner, scenario

# (backend, initial state) for the arm; the SCARA runs as shipped.
ARM_CONFIGS = (("mujoco", "paper"), ("mujoco", "rest"), ("analytic", "paper"),
               ("analytic", "rest"))
CONFIG_LABEL = {("mujoco", "paper"): "MuJoCo arm, printed x(0)",
                ("mujoco", "rest"): "MuJoCo arm, from rest",
                ("analytic", "paper"): "paper's parameters (analytic), printed x(0)",
                ("analytic", "rest"): "paper's parameters (analytic), from rest",
                ("mujoco", "rest-scara"): "MuJoCo SCARA"}


BACKENDS = ("mujoco", "analytic")  # the spread of a divergence time is taken over both
PERTURB = 1e-9  # rad added to every link angle of x(0) for the perturbed start
VARIANTS = ("oracle", "tdo", "tdo-ia", "numdiff")  # what the verdicts read (tuned runs: these)


@dataclass(frozen=True)
class Outcome:
    """One run of a variant in a spread: its backend, start, and when it diverged."""

    backend: str
    start: str  # the named initial state ("paper", "rest")
    perturbed: bool
    diverged_at: float | None  # s; None: the run completed


@dataclass
class Run:
    case: Case
    config: tuple[str, str]
    sc: scenario.Scenario
    traces: dict
    metrics: dict  # {variant: metrics.json entry}
    lin: list = field(default_factory=list)  # analysis.Linearisation at start and target
    gains: str = "printed"  # "printed" (scenarios/<stem>.yaml) or "tuned" (<stem>-tuned.yaml)
    # {variant: [Outcome] over BACKENDS × (as given, perturbed)}, for the variants that
    # diverged in a run of this case and initial state (shared by those runs)
    spread: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return CONFIG_LABEL[self.config]

    def predicted(self, variant: str) -> analysis.Linearisation:
        return next(r for r in self.lin if r.variant == variant and r.point == "target")


def tuned_path(case: Case, folder: Path = SCENARIOS) -> Path:
    """out: where the tuned scenario of ``case`` is looked for: ``folder/<stem>-tuned.yaml``."""
    return Path(folder) / f"{case.stem}-tuned.yaml"


def load_variant(case: Case, backend: str | None, init: str | None,
                 duration_scale: float, *, path: Path | None = None, perturb: float = 0.0,
                 variants: Sequence[str] | None = None) -> scenario.Scenario:
    """in: a case; backend, initial state (None: as in the file); a factor on the duration;
    the scenario file (default: the shipped ``scenarios/<stem>.yaml``); ``perturb`` rad
    added to every link angle of x(0) (0: none); the variants to keep, by name (None: all).
    out: the scenario with those changes."""
    path = SCENARIOS / f"{case.stem}.yaml" if path is None else Path(path)

    def edit(d: dict, x0: list | None = None) -> dict:
        if backend is not None:
            d["plant"]["backend"] = backend
        if init is not None or x0 is not None:
            d["initial_state"] = init if x0 is None else x0
        return d

    sc = scenario.derived(path, duration_scale=duration_scale, variants=variants, edit=edit)
    if perturb:
        x0 = runner.initial_state(sc, runner.make_plant(sc)[1])
        sc.robot.outputs_of(x0)[...] += perturb  # a view: the link angles
        x = [float(v) for v in x0]
        sc = scenario.derived(path, duration_scale=duration_scale, variants=variants,
                              edit=lambda d: edit(d, x))
    return sc


def run_all(duration_scale: float = 1.0, progress: Callable | None = None) -> list[Run]:
    """in: a factor on every scenario's duration (1 for the report, less for tests).
    out: every Run with the printed gains, linearisations (computed once per case and
    backend) and spreads included."""
    return _run_cases({c: SCENARIOS / f"{c.stem}.yaml" for c in PAPER}, "printed",
                      duration_scale, progress, None)


def run_tuned(duration_scale: float = 1.0, progress: Callable | None = None,
              folder: Path = SCENARIOS) -> tuple[list[Run], dict[str, str]]:
    """in: a duration factor, progress callback, the folder of the tuned scenarios.
    out: (the Runs of every case whose ``folder/<stem>-tuned.yaml`` exists and has the
    variants the verdicts read — the same configurations as :func:`run_all`, those variants
    only —, {stem: why it was not run} for the others)."""
    paths, missing = {}, {}
    for case in PAPER:
        p = tuned_path(case, folder)
        if not p.is_file():
            missing[case.stem] = f"{shown(p)} does not exist"
            continue
        names = [v.name for v in scenario.load(p).variants]
        lack = [v for v in VARIANTS if v not in names]
        if lack:
            missing[case.stem] = f"{shown(p)} has no variant {', '.join(lack)}"
        else:
            paths[case] = p
    return _run_cases(paths, "tuned", duration_scale, progress, VARIANTS), missing


def _configs(case: Case) -> tuple:
    return ARM_CONFIGS if case.stem.startswith("flexarm") else (("mujoco", "rest-scara"),)


def _run_cases(paths: dict, gains: str, scale: float, progress: Callable | None,
               variants: Sequence[str] | None) -> list[Run]:
    """out: the Runs of each case's scenario file in ``paths``, in every configuration, the
    linearisations made once per case and backend, the spreads filled in (:func:`_spreads`)."""
    keys, jobs = [], []
    for case, path in paths.items():
        for backend, init in _configs(case):
            lin = (case, backend) not in {(c, b) for c, (b, _) in keys}
            keys.append((case, (backend, init)))
            jobs.append((case, path, backend, _named(init), scale, variants, 0.0, lin))
    res = _map(_run_one, jobs, [f"{c.stem} · {CONFIG_LABEL[cfg]} ({gains} gains)"
                                for c, cfg in keys], progress)
    out, lins = [], {}
    for (case, cfg), job, (traces, metrics, lin) in zip(keys, jobs, res, strict=True):
        lins.setdefault((case, cfg[0]), lin)
        sc = load_variant(case, job[2], job[3], scale, path=job[1], variants=variants)
        out.append(Run(case, cfg, sc, traces, metrics, lins[(case, cfg[0])], gains))
    _spreads(out, paths, scale, progress)
    return out


def _named(init: str) -> str | None:
    return None if init == "rest-scara" else init  # the SCARA runs as shipped


def _run_one(case: Case, path: Path, backend: str, init: str | None, scale: float,
             variants: Sequence[str] | None, perturb: float, lin: bool) -> tuple:
    """out: (traces, metrics.json's variants, linearisations if ``lin`` else None) of the
    scenario :func:`load_variant` makes of these arguments."""
    sc = load_variant(case, backend, init, scale, path=path, variants=variants, perturb=perturb)
    traces = runner.run(sc)
    return (traces, outputs.metrics_doc(sc, sc.path, traces)["variants"],
            analysis.analyze(sc) if lin else None)


def _diverged_at(*job) -> float | None:
    """out: when the one variant of :func:`_run_one`'s job diverged (None: it completed)."""
    (tr,) = _run_one(*job)[0].values()
    return tr.diverged_at if tr.diverged else None


def _spreads(runs: list[Run], paths: dict, scale: float, progress: Callable | None) -> None:
    """Sets the shared ``spread`` of each case and initial state's runs: each variant that
    diverged in one of them, run on every backend of :data:`BACKENDS` from the start as
    given and perturbed by :data:`PERTURB` (only the runs not made yet)."""
    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault((r.case, r.config[1]), []).append(r)
    keys, jobs = [], []
    for (case, init), group in groups.items():
        for v in group[0].traces:
            if any(r.metrics[v]["diverged"] for r in group):
                for backend in BACKENDS:
                    for perturbed in (False, True):
                        keys.append((case, init, v, backend, perturbed))
                        jobs.append((case, paths[case], backend, _named(init), scale, [v],
                                     PERTURB if perturbed else 0.0, False))
    have = {(r.case, r.config[1], r.config[0]): r for r in runs}
    todo = [i for i, (c, init, v, b, pert) in enumerate(keys) if pert or (c, init, b) not in have]
    got = dict(zip(todo, _map(_diverged_at, [jobs[i] for i in todo],
                              [f"{keys[i][0].stem} · {keys[i][2]}: divergence spread"
                               for i in todo], progress), strict=True))
    for i, (case, init, v, backend, pert) in enumerate(keys):
        group = groups[(case, init)]
        if i not in got:
            tr = have[(case, init, backend)].traces[v]
            got[i] = tr.diverged_at if tr.diverged else None
        start = group[0].sc.initial_state
        outs = group[0].spread.setdefault(v, [])  # one list, shared by the group's runs
        outs.append(Outcome(backend, start if isinstance(start, str) else "custom", pert,
                            got[i]))
        for r in group[1:]:
            r.spread[v] = outs


def _map(fn: Callable, jobs: list[tuple], labels: list[str],
         progress: Callable | None) -> list:
    """in: a function of :func:`_run_one`'s arguments, their tuples, a label for each.
    out: [fn(*job) for job in jobs], the jobs spread over one process per core (each run
    alone in its process, as in this one: the same arithmetic; analytic-plant runs, the
    slow ones, first); progress(label) as each ends."""
    n = min(len(jobs), _cores())
    if n <= 1:
        out = []
        for job, label in zip(jobs, labels, strict=True):
            out.append(fn(*job))
            if progress:
                progress(label)
        return out
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context(
        "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    out = [None] * len(jobs)
    first = sorted(range(len(jobs)), key=lambda i: jobs[i][2] != "analytic")  # the slow plant
    with ProcessPoolExecutor(n, mp_context=ctx) as ex:
        futs = {ex.submit(fn, *jobs[i]): i for i in first}
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            if progress:
                progress(labels[futs[f]])
    return out


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def find(runs: list[Run], stem: str, config: tuple[str, str]) -> Run:
    """out: the run of a case (scenario stem) and configuration."""
    return next(r for r in runs if r.case.stem == stem and r.config == config)


def stability_region(obs_scales: Sequence[float], ctl_scales: Sequence[float],
                     progress: Callable | None = None) -> dict:
    """in: factors on the paper TDO's error poles and on the tracking poles.  out: for the
    arm under IOLTDC (Fig. 4 case, MuJoCo, linearised at the target) the spectral radius of
    each TDO form over the grid (``radius``, NaN where the scaled poles admit no gains or
    there is no rest point) and its certified verdict (``verdict``, docs/theory.md §14;
    ``""`` where no gains)."""
    import numpy as np

    from tdo_mj.apps.sweep import spec
    from tdo_mj.base.errors import UserError

    case = PAPER[2]
    base = SCENARIOS / f"{case.stem}.yaml"
    d0 = scenario.read_yaml(base)[1]
    target = np.array(d0["reference"]["target"])
    out, verdicts = {}, {}
    for form in ("tdo", "tdo-ia"):
        d0["variants"] = [{"name": form, "observer": {"kind": form, "gains": "paper"}}]
        R = np.full((len(obs_scales), len(ctl_scales)), np.nan)
        V = [[""] * len(ctl_scales) for _ in obs_scales]
        for i, so in enumerate(obs_scales):
            for j, scl in enumerate(ctl_scales):
                try:  # the sweep's derived axes: gains redesigned at the α nearest the paper's
                    d = spec.apply(d0, {"observer.pole_scale": so, "controller.pole_scale": scl},
                                   folder=base.parent)
                except UserError:  # the scaled poles admit no gains
                    break
                sc = scenario.parse_edited(d, base)
                lm = analysis.LoopMap(sc, sc.variants[0])
                lin = lm.linearise(target, "target")
                R[i, j] = np.nan if lin.radius is None else lin.radius  # no rest point (§14)
                V[i][j] = lin.verdict
            if progress:
                progress(f"stability region: {form}, observer scale {so:g}")
        out[form], verdicts[form] = R, V
    return {"obs_scales": list(obs_scales), "ctl_scales": list(ctl_scales),
            "ctl_poles": d0["controller"]["poles"], "radius": out, "verdict": verdicts}
