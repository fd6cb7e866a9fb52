"""The contract of one simulation, shared by the MuJoCo and analytic backends (1-D arrays:
what a script or a check drives by hand). The loop runs plants through the lane-shaped
contract :class:`tdo_mj.parts.contracts.Plant`; :mod:`tdo_mj.parts.plants.lanes` adapts one to
the other."""

from typing import Protocol

import numpy as np


class SinglePlant(Protocol):
    """in: motor torques u (held until the next ``set_torque``)  out: state x, output y.

    The state is ordered as the paper's: for each link joint ``(angle, rate)``, then for
    each motor joint ``(angle, rate)`` — for the arm ``[x1, ẋ1, x2, ẋ2, x3, ẋ3, x4, ẋ4]``,
    for the SCARA ``[q1, q̇1, q2, q̇2]``. The output y is the link angles.
    """

    kind: str  # a key of tdo_mj.parts.robots.ROBOTS
    physics_dt: float
    n_inputs: int
    n_state: int

    @property
    def time(self) -> float: ...

    def reset(self, x0: np.ndarray) -> None: ...

    def set_torque(self, u: np.ndarray) -> None: ...

    def step(self, n: int = 1) -> None: ...

    def unstable(self) -> bool:
        """out: whether a step since the last reset did not do what it was asked."""

    def breakdown(self) -> str:
        """out: why (called once :meth:`unstable` said so)."""

    def state(self, out: np.ndarray | None = None) -> np.ndarray: ...

    def link_angles(self) -> np.ndarray: ...

    def link_rates(self) -> np.ndarray: ...

    def motor_angles(self) -> np.ndarray: ...

    def motor_rates(self) -> np.ndarray: ...
