"""The runs behind the report: every shipped paper scenario, the arm on both backends
(MuJoCo, and the analytic plant with the paper's printed parameters) and from both initial
states (as printed, and at rest), each with its linearised loop (``tdo-mj analyze``)."""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import yaml

from tdo_mj import analysis, runner, scenario, service
from tdo_mj.paths import SCENARIOS


@dataclass(frozen=True)
class Case:
    stem: str  # scenario file stem
    claim: int  # the claim of docs/theory.md §8 it tests
    figure: str
    title: str


CASES = (
    Case("flexarm-iolc-paper", 1, "Fig. 2", "arm, IOLC, no model error"),
    Case("flexarm-iolc-error30", 2, "Fig. 3", "arm, IOLC, 30 % model error"),
    Case("flexarm-ioltdc-paper", 3, "Fig. 4", "arm, IOLTDC, no model error"),
    Case("flexarm-ioltdc-error30", 4, "Fig. 5", "arm, IOLTDC, 30 % model error"),
    Case("scara-tdc-paper", 5, "Fig. 6", "SCARA, TDC, 60° steps"),
)

# (backend, initial state) for the arm; the SCARA runs as shipped.
ARM_CONFIGS = (("mujoco", "paper"), ("mujoco", "rest"), ("analytic", "paper"),
               ("analytic", "rest"))
CONFIG_LABEL = {("mujoco", "paper"): "MuJoCo arm, printed x(0)",
                ("mujoco", "rest"): "MuJoCo arm, from rest",
                ("analytic", "paper"): "paper's parameters (analytic), printed x(0)",
                ("analytic", "rest"): "paper's parameters (analytic), from rest",
                ("mujoco", "rest-scara"): "MuJoCo SCARA"}


@dataclass
class Run:
    case: Case
    config: tuple[str, str]
    sc: scenario.Scenario
    traces: dict
    metrics: dict  # {variant: metrics.json entry}
    lin: list = field(default_factory=list)  # analysis.Linearisation at start and target

    @property
    def label(self) -> str:
        return CONFIG_LABEL[self.config]

    def predicted(self, variant: str) -> analysis.Linearisation:
        return next(r for r in self.lin if r.variant == variant and r.point == "target")


def load_variant(case: Case, backend: str | None, init: str | None,
                 duration_scale: float) -> scenario.Scenario:
    """out: the shipped scenario of ``case`` with backend, initial state and duration
    changed (None: as shipped)."""
    path = SCENARIOS / f"{case.stem}.yaml"
    d = yaml.load(path.read_text(), Loader=scenario.YamlLoader)
    if backend is not None:
        d["plant"]["backend"] = backend
    if init is not None:
        d["initial_state"] = init
    d["duration"] = float(d["duration"]) * duration_scale
    text = yaml.safe_dump(d, allow_unicode=True, sort_keys=False)
    return scenario.parse(d, base=path.parent, source=text, path=path)


def run_all(duration_scale: float = 1.0, progress: Callable | None = None) -> list[Run]:
    """in: a factor on every scenario's duration (1 for the report, less for tests).
    out: every Run, linearisations included (computed once per case and backend)."""
    out = []
    for case in CASES:
        configs = ARM_CONFIGS if case.stem.startswith("flexarm") else (("mujoco", "rest-scara"),)
        lin_cache: dict[str, list] = {}
        for backend, init in configs:
            sc = load_variant(case, backend, None if init == "rest-scara" else init,
                              duration_scale)
            if progress:
                progress(f"{case.stem} · {CONFIG_LABEL[(backend, init)]}")
            traces = runner.run(sc)
            doc = service.metrics_doc(sc, sc.path, traces)
            if backend not in lin_cache:
                lin_cache[backend] = analysis.analyze(sc)
            out.append(Run(case, (backend, init), sc, traces, doc["variants"],
                           lin_cache[backend]))
    return out


def find(runs: list[Run], stem: str, config: tuple[str, str]) -> Run:
    """out: the run of a case (scenario stem) and configuration."""
    return next(r for r in runs if r.case.stem == stem and r.config == config)


def stability_region(obs_scales: Sequence[float], ctl_scales: Sequence[float],
                     progress: Callable | None = None) -> dict:
    """in: factors on the paper TDO's error poles and on the tracking poles.  out: for the
    arm under IOLTDC (Fig. 4 case, MuJoCo, linearised at the target) the spectral radius of
    each TDO form over the grid (NaN where the scaled poles admit no gains)."""
    import numpy as np

    from tdo_mj.errors import UserError
    from tdo_mj.sweep import spec

    case = CASES[2]
    base = SCENARIOS / f"{case.stem}.yaml"
    d0 = yaml.load(base.read_text(), Loader=scenario.YamlLoader)
    target = np.array(d0["reference"]["target"])
    out = {}
    for form in ("tdo", "tdo-ia"):
        d0["variants"] = [{"name": form, "observer": {"kind": form, "gains": "paper"}}]
        R = np.full((len(obs_scales), len(ctl_scales)), np.nan)
        for i, so in enumerate(obs_scales):
            for j, scl in enumerate(ctl_scales):
                try:  # the sweep's derived axes: gains redesigned at the α nearest the paper's
                    d = spec.apply(d0, {"observer.pole_scale": so, "controller.pole_scale": scl},
                                   folder=base.parent)
                except UserError:  # the scaled poles admit no gains
                    break
                sc = scenario.parse(d, base=base.parent, path=base)
                lm = analysis.LoopMap(sc, sc.variants[0])
                R[i, j] = lm.linearise(target, "target").radius
            if progress:
                progress(f"stability region: {form}, observer scale {so:g}")
        out[form] = R
    return {"obs_scales": list(obs_scales), "ctl_scales": list(ctl_scales),
            "ctl_poles": d0["controller"]["poles"], "radius": out}
