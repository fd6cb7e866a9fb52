"""The contracts of the four parts of a tick — plant, sensor, observer, controller — in one
place (docs/theory.md §11). :mod:`tdo_mj.core.loop` runs any parts that keep them.

Every part is **lane-shaped**: each array carries a leading lane axis of length B; a single
run is one lane (B = 1), a batched sweep is B lanes, and the parts are the same objects in
both. Shapes below use q outputs (= p inputs), nx plant states and nz = Σ n_i canonical
states (n_i the relative degree of output i).

Arrays a part exposes (``z_hat``, ``u``, …) are owned by it and overwritten by its next
call: copy them to keep them. Arrays a part is handed (y, u(k−1), x, yd) are the loop's, as
read-only views: a part that writes one fails (they are what the trace records). A part
whose carried state can be read and written (``get_state() -> (B, m)`` /
``set_state((B, m))``) can be linearised by :mod:`tdo_mj.analysis.linearise`; one without those
methods still runs everywhere else.
"""

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tdo_mj.parts.robots.robot import Params, Robot


class Plant(Protocol):
    """in: u (B, p) held over one control period (zero-order hold).  out: x (B, nx) in the
    robot's state order (links' (angle, rate), then motors'); y = ``robot.outputs_of(x)``."""

    lanes: int
    n_state: int
    physics_dt: float

    def reset(self, x0: np.ndarray) -> None:
        """in: x0 (B, nx).  All lanes at x0, zero input, time 0."""

    def state(self, out: np.ndarray) -> np.ndarray:
        """out: x (B, nx), written into ``out``."""

    def apply(self, u: np.ndarray, n_sub: int, lanes: np.ndarray | None = None) -> None:
        """in: u (B, p), physics steps per period, the lane indices to advance (None: all).
        Holds u and advances those lanes by n_sub physics steps."""

    def unstable(self) -> np.ndarray | None:
        """out: (B,) bool — lanes whose physics did not do what it was asked since the last
        reset (MuJoCo resets a simulation silently after a bad position, velocity or
        acceleration and zeroes a bad control; a finite state alone does not prove a sane
        run) — or None when no lane did (the common case, kept cheap)."""

    def breakdown(self, i: int) -> str:
        """out: why lane i broke down (called for the lanes :meth:`unstable` gave)."""


class Sensor(Protocol):
    """in: y_true (B, q) at tick k.  out: y (B, q), the measurement the observer sees."""

    def measure(self, y_true: np.ndarray, k: int) -> np.ndarray: ...


class Observer(Protocol):
    """in: y(k) (B, q), u(k−1) (B, p), and the true x(k) (B, nx) only if ``needs_state``.
    out: ``z_hat`` (B, nz) — ẑ = [y, ẏ, …, y⁽ⁿ⁻¹⁾] per output; ``d_hat`` (B, q) — the
    estimate of y⁽ⁿ⁾ over the last interval (at t − L, u(k−1) applied); ``a_hat`` (B, q) —
    ``d_hat`` minus the part the observer attributes to the input (equal to ``d_hat`` when
    it knows no input); ``x_hat`` (B, nx) or None — a plant-state estimate, if it has one
    (IOLC uses it instead of inverting ẑ). ``input_aware`` says whether ``a_hat`` already
    excludes b̄u (time delay control then uses it directly). ``needs_state``,
    ``input_aware``, ``x_hat`` and ``a_hat`` may be left out: :data:`OBSERVER_DEFAULTS`."""

    degrees: tuple[int, ...]
    needs_state: bool
    input_aware: bool
    z_hat: np.ndarray
    d_hat: np.ndarray
    a_hat: np.ndarray
    x_hat: np.ndarray | None

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """From the first measurement y(0) (B, q) (and x(0) if it needs the state)."""

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        """One sample: y(k), the control u(k−1) held over the last interval."""


OBSERVER_DEFAULTS: dict[str, Any] = {"needs_state": False, "input_aware": False,
                                     "x_hat": None, "a_hat": "d_hat"}
"""What an observer that leaves an attribute out means by it: no true state, no input model,
no plant-state estimate, ``a_hat`` = ``d_hat`` (a string names the attribute it equals)."""


def read_only(a: np.ndarray) -> np.ndarray:
    """out: a read-only view of ``a`` (it follows a's values): what a part is handed."""
    v = a.view()
    v.flags.writeable = False
    return v


def observer_attr(obs: object, name: str) -> Any:
    """in: an observer, an attribute of the contract.  out: its value, or the contract's
    default (:data:`OBSERVER_DEFAULTS`) when it leaves it out; AttributeError otherwise."""
    try:
        return getattr(obs, name)
    except AttributeError:
        if name not in OBSERVER_DEFAULTS:
            raise
        v = OBSERVER_DEFAULTS[name]
        return getattr(obs, v) if isinstance(v, str) else v


class Controller(Protocol):
    """in: the observer (its outputs above), yd (B or 1, q, n + 1) — the desired output and
    its derivatives at tick k — and y (B, q).  out: u (B, p), the torques for [t, t + L)."""

    u: np.ndarray

    def reset(self) -> None:
        """Zero torque, no memory: called before a run's first tick."""

    def __call__(self, obs: Observer, yd: np.ndarray, y: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Linearisable(Protocol):
    """A part whose carried state can be read and written (observers, controllers)."""

    def get_state(self) -> np.ndarray: ...

    def set_state(self, s: np.ndarray) -> None: ...


@dataclass
class Context:
    """What a part's builder is given, besides its own parameters (one per lane).

    ``model_params`` are the controller's model (modelling error applied), one set per lane,
    and ``model`` the same stacked (fields (B,) arrays; for one lane the set itself);
    ``true_params`` are the plant's own (shared by the lanes). A model-free part ignores all
    three. ``torque_limits`` holds each lane's ``control.torque_limit`` (None: none).
    ``meas_std`` (B, q) is each lane's measurement-error standard deviation as the sensor
    makes it, √(σ_noise² + Δ²/12) with Δ the resolver quantum (0 for an exact sensor): what
    a statistical estimator (a Kalman filter) takes as its measurement noise."""

    robot: Robot
    L: float
    lanes: int
    true_params: Params
    model_params: list[Params]
    model: Params
    base: Any = None  # the scenario's folder (plug-in modules are looked up there first)
    torque_limits: list = field(default_factory=list)
    meas_std: np.ndarray | None = None

    def lane(self, i: int) -> "Context":
        """out: lane i's context, for a part built one lane at a time."""
        mp = self.model_params[i]
        ms = None if self.meas_std is None else self.meas_std[i:i + 1]
        return Context(self.robot, self.L, 1, self.true_params, [mp], mp, self.base,
                       self.torque_limits[i:i + 1], ms)

    @property
    def q(self) -> int:
        return self.robot.q

    @property
    def degrees(self) -> tuple[int, ...]:
        return self.robot.degrees
