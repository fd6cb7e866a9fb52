"""The analytic reference plant: a robot's equations integrated directly (classical RK4)."""

from collections.abc import Callable

import numpy as np

from tdo_mj.parts.plants.variational import period_map
from tdo_mj.parts.robots import ROBOTS

BROKE_ANALYTIC = "the integrated state turned non-finite inside a period (RK4)"


class AnalyticPlant:
    """in: motor torques u (held)  out: state x in the paper's order, as
    :class:`~tdo_mj.parts.plants.base.SinglePlant`.

    ``kind`` names the robot (a key of :data:`tdo_mj.parts.robots.ROBOTS`); ``params`` are its
    parameters (the paper's printed set, or any other).
    """

    def __init__(self, kind: str, params: object, physics_dt: float):
        self.kind = kind
        self.robot = ROBOTS[kind]
        self.params = params
        self.physics_dt = float(physics_dt)
        self._f: Callable[[np.ndarray, np.ndarray], np.ndarray] = (
            lambda x, u: self.robot.dynamics(x, u, params))
        self._nl = len(self.robot.links)
        self.n_inputs = len(self.robot.actuators)
        self.n_state = self.robot.n_state
        self._x = np.zeros(self.n_state)
        self._u = np.zeros(self.n_inputs)
        self._steps = 0

    @property
    def time(self) -> float:
        return self._steps * self.physics_dt

    def reset(self, x0: np.ndarray) -> None:
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n_state,):
            raise ValueError(f"initial state: expected {self.n_state} values, got {x0.shape}")
        self._x = x0.copy()
        self._u = np.zeros(self.n_inputs)
        self._steps = 0

    def set_torque(self, u: np.ndarray) -> None:
        self._u[:] = u

    def step(self, n: int = 1) -> None:
        self._x = period_map(self._f, self._x, self._u, self.physics_dt, n)
        self._steps += n

    def unstable(self) -> bool:
        """out: True once the integrated state is no longer finite."""
        return not bool(np.isfinite(self._x).all())

    def breakdown(self) -> str:
        return BROKE_ANALYTIC

    def state(self, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            return self._x.copy()
        out[:] = self._x
        return out

    def link_angles(self) -> np.ndarray:
        return self._x[0: 2 * self._nl: 2].copy()

    def link_rates(self) -> np.ndarray:
        return self._x[1: 2 * self._nl: 2].copy()

    def motor_angles(self) -> np.ndarray:
        return self._x[2 * self._nl::2].copy()

    def motor_rates(self) -> np.ndarray:
        return self._x[2 * self._nl + 1::2].copy()
