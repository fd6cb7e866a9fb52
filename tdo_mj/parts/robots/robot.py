"""The robot descriptor: everything the loop, the observers, the recorders and the checks
need to know about one robot, in one object (docs/theory.md §1).

Outside ``tdo_mj/parts/robots`` no code asks which robot it runs: it reads a :class:`Robot`.
A new robot is an MJCF in ``assets/`` (declaring ``<custom><text name="tdo_mj.kind"
data="NAME"/>``) plus one module here that builds a :class:`Robot` and is listed in
:data:`tdo_mj.parts.robots.ROBOTS`.

Conventions every function keeps (lane-shaped: any leading axes, the last one named):

* state ``x (…, n_state)``: for each link joint ``(angle, rate)``, then for each motor
  joint ``(angle, rate)``; the output is the link angles, ``y = x[..., 0:2q:2]``;
* canonical state ``z (…, Σn_i)``: per output ``[y_i, ẏ_i, …, y_i⁽ⁿⁱ⁻¹⁾]``;
* inputs ``u (…, p)`` motor torques, one per output (``p = q``).
"""

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import mujoco
import numpy as np

from tdo_mj.parts.sensors import quantum

Params = Any  # a frozen dataclass of floats (FlexArmParams, ScaraCoefficients, …)


NOISE_LSB = 12 ** -0.5  # the shipped profiles' noise: σ of one count's rounding, Δ/√12


@dataclass(frozen=True)
class Hardware:
    """A robot's actuators and sensor as built (docs/theory.md §17): what a scenario's
    ``hardware: NAME`` puts in place of its ``control.torque_limit``, ``sensor.resolver``
    and ``sensor.noise_std``. in: the facts, with their provenance in ``assets/README.md``.
    out: :meth:`noise_std` per output. ``torque_limit`` None takes the MJCF's declared
    ``tdo_mj.u_max``."""

    name: str
    doc: str  # one line: what it is and where its numbers come from
    counts_per_rev: int  # the resolver
    gear: tuple[float, ...]  # between the resolver and the joint
    side: str  # "motor" | "joint"
    noise_lsb: float  # additive Gaussian noise, σ in joint quanta (least significant bits)
    torque_limit: tuple[float, ...] | None = None  # per input, N m; None: the MJCF's

    def quantum(self) -> np.ndarray:
        """out: the joint-side angle step per count, per output (rad)."""
        return quantum(self.counts_per_rev, np.asarray(self.gear, float), self.side)

    def noise_std(self) -> list[float]:
        """out: σ per output, rad."""
        return [float(x) for x in self.noise_lsb * self.quantum()]


@dataclass(frozen=True)
class Robot:
    """in: the robot's facts.  out: what the loop needs, by name (docs/theory.md §1)."""

    name: str  # the MJCF's tdo_mj.kind
    title: str  # for tables and reports
    links: tuple[str, ...]  # MJCF joint names of the links (the outputs), in order
    motors: tuple[str, ...]  # MJCF joint names of the motors (after the links in x)
    actuators: tuple[str, ...]  # MJCF actuator names, one per input
    outputs: tuple[str, ...]  # output names used in recordings and metrics
    z_names: tuple[str, ...]  # canonical state names, flat like z_hat
    state_names: tuple[str, ...]  # plant state names, in x's order
    degrees: tuple[int, ...]  # relative degree n_i of each output
    paper: Params  # the paper's (or the benchmark's) printed parameters
    identify: Callable[[mujoco.MjModel], Params]  # parameters read back from a compiled MJCF
    dynamics: Callable[[np.ndarray, np.ndarray, Params], np.ndarray]  # (x, u, p) → ẋ
    canonical: Callable[[np.ndarray, Params], np.ndarray]  # v: x → z
    canonical_inv: Callable[[np.ndarray, Params], np.ndarray]  # v⁻¹: z → x
    a_b: Callable[[np.ndarray, Params], tuple[np.ndarray, np.ndarray]] | None  # y⁽ⁿ⁾ = a + b·u
    highest_derivative: Callable[[np.ndarray, np.ndarray, Params], np.ndarray]  # true y⁽ⁿ⁾
    input_gain: Callable[[Params], Callable[[np.ndarray], np.ndarray]]  # p → (y → b̄(y))
    scale: Callable[[Params, float], Params]  # the modelling error: p ↦ p scaled by s
    rest_state: Callable[[np.ndarray, Params], np.ndarray]  # static rest at output y
    rest_torque: Callable[[np.ndarray, Params], np.ndarray]  # the torque that holds it
    initial_states: dict[str, Callable[[Params], np.ndarray]]  # named x(0): "rest", …
    structure: Callable[[np.ndarray, Params], tuple[np.ndarray, np.ndarray]]  # (M, c)
    random_states: Callable[[int, np.random.Generator], np.ndarray]  # for check-model
    check_states: Callable[[Params], dict[str, np.ndarray]]  # open-loop check starts
    observability: Callable[[Params, int], dict] | None = None  # rank test, or None
    decoupled_rotors: bool = False  # check: rotor–link entries of M must vanish
    canonical_a_b: Callable[[np.ndarray, Params], tuple] | None = None  # (v, a, b) at once
    paper_gains: dict | None = None  # printed TDO gains {K: per output, alpha, L}, if any
    hardware: tuple[Hardware, ...] = ()  # the robot as built, selectable by name
    input_gain_constant: bool = False  # b̄ does not depend on y (TDC's fixed M̄ applies)

    @property
    def q(self) -> int:
        """out: the number of outputs (= inputs)."""
        return len(self.links)

    @property
    def n_state(self) -> int:
        return 2 * (len(self.links) + len(self.motors))

    @property
    def nz(self) -> int:
        return int(sum(self.degrees))

    @property
    def order(self) -> int:
        """out: the common relative degree n (every shipped robot has one for all outputs)."""
        if len(set(self.degrees)) != 1:
            raise ValueError(f"{self.name}: outputs of different degrees {self.degrees}")
        return self.degrees[0]

    def outputs_of(self, x: np.ndarray) -> np.ndarray:
        """in: x (…, n_state).  out: y (…, q) — the link angles (a view)."""
        return x[..., 0:2 * self.q:2]


def stack_params(ps: list[Params]) -> Params:
    """in: B parameter sets of one robot.  out: one set whose fields are (B,) arrays — the
    robot's functions broadcast them over lanes (element-wise, so each lane's arithmetic
    is that of its own set)."""
    p0 = ps[0]
    return replace(p0, **{f.name: np.array([getattr(p, f.name) for p in ps], float)
                          for f in fields(p0)})


def lane_params(P: Params, i: int) -> Params:
    """out: lane i's parameter set from a stacked one (:func:`stack_params`)."""
    return replace(P, **{f.name: float(np.asarray(getattr(P, f.name))[i]) for f in fields(P)})


def rows(x: np.ndarray) -> np.ndarray:
    """in: a lane-shaped array (B, …).  out: x itself, or for one lane its row x[0].

    numpy rounds some operations (``v**3``) differently on a 0-d value than on an array;
    evaluating one lane's model functions on its row keeps a single run's arithmetic that of
    a hand-written scalar loop. (B lanes use the array form: equal to ~1 ulp.)"""
    return x[0] if len(x) == 1 else x
