"""The plant trajectories of the comparison (docs/theory.md §12.7, step 1): each robot of a
shipped scenario run in closed loop on its true states (the ``oracle`` observer), along a
smooth (sine) and a step-like (step through the reference model) reference.

The references are edits of the shipped scenario's: with Δ = target − y(0) its step,

* calibration: the shipped step (Δ), and a sine of amplitude 0.5 Δ at 0.5 Hz;
* evaluation: a step of −0.6 Δ (the other way, smaller), and a sine of 0.8 Δ at 1 Hz;

all from rest (the robot's ``rest`` state). The closed loop is the shipped controller,
which sees the true state here, so the plant follows the reference as well as that law can.
"""

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdo_mj.base.paths import SCENARIOS
from tdo_mj.core import runner, scenario
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace
from tdo_mj.parts import registry


@dataclass(frozen=True)
class Shape:
    """A reference edit: ``set`` (calibration | evaluation), ``shape`` (smooth | step),
    the step's factor on Δ or the sine's amplitude factor on Δ and its frequency."""

    set: str
    shape: str
    factor: float
    freq_hz: float = 0.0

    @property
    def name(self) -> str:
        return f"{self.set[:3]}-{self.shape}"


SHAPES = (Shape("calibration", "smooth", 0.5, 0.5), Shape("calibration", "step", 1.0),
          Shape("evaluation", "smooth", 0.8, 1.0), Shape("evaluation", "step", -0.6))


@dataclass
class Trajectories:
    """One robot's recorded trajectories: the shipped scenario they come from, the plant's
    true parameters, the controller's model, and a Trace per :data:`SHAPES` entry."""

    robot: str
    base: Scenario
    true_params: object
    model: object
    traces: dict[str, Trace]
    shapes: dict[str, Shape]
    references: dict[str, dict]

    @property
    def where(self) -> registry.Where:
        """out: what the robot's parameters are validated against."""
        return registry.Where(self.base.robot, self.base.L, self.base.path.parent)

    def of(self, which: str) -> list[str]:
        """out: the trajectory names of the ``calibration`` or ``evaluation`` set."""
        return [n for n, s in self.shapes.items() if s.set == which]


def load_doc(stem: str) -> tuple[dict, Path]:
    """out: (a shipped scenario's YAML document, by the hardened reader, and its path) — to
    edit and parse with :func:`tdo_mj.core.scenario.parse_edited`."""
    path = SCENARIOS / f"{stem}.yaml"
    return scenario.read_yaml(path)[1], path


def reference(shape: Shape, base: Scenario, y0: np.ndarray) -> dict:
    """out: the ``reference`` section of ``shape`` edited from ``base``'s step."""
    delta = np.array(base.reference.target) - y0
    if shape.shape == "step":
        return {"kind": "step", "target": [float(v) for v in y0 + shape.factor * delta],
                "model_poles": list(base.reference.model_poles)}
    return {"kind": "sine", "amplitude": [float(v) for v in shape.factor * delta],
            "frequency_hz": [shape.freq_hz] * len(y0), "offset": [float(v) for v in y0]}


def record(stem: str, duration_scale: float) -> Trajectories:
    """in: the shipped scenario of a robot, a factor on its duration.  out: its
    :class:`Trajectories` — the :data:`SHAPES` trajectories run as one batch of oracle
    lanes."""
    doc, path = load_doc(stem)
    doc["duration"] = float(doc["duration"]) * duration_scale
    base = scenario.parse_edited(doc, path)
    _, true_params = runner.make_plant(base)
    model = base.robot.scale(true_params, base.controller.model_scale)
    rest = copy.deepcopy(doc)
    rest["initial_state"] = "rest"
    y0 = base.robot.outputs_of(runner.initial_state(scenario.parse_edited(rest, path), true_params))
    lanes, refs = [], {}
    for s in SHAPES:
        d = copy.deepcopy(rest)
        d["reference"] = refs[s.name] = reference(s, base, y0)
        d["variants"] = [{"name": s.name, "observer": {"kind": "oracle"}}]
        sc = scenario.parse_edited(d, path)
        lanes.append((sc, sc.variants[0]))
    traces = runner.run_lanes(lanes)
    for tr in traces:
        if tr.status != "complete":
            raise RuntimeError(f"{stem}: the true-state trajectory {tr.variant} {tr.status}")
    return Trajectories(base.kind, base, true_params, model, {t.variant: t for t in traces},
                 {s.name: s for s in SHAPES}, refs)
