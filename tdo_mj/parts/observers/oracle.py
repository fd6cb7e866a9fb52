"""The true-state oracle: the observer contract computed from the plant's true state.

ẑ = v(x) through the robot's canonical map, d = y⁽ⁿ⁾ over the last interval (at x(k−1)
with u(k−1)), both from the robot descriptor (docs/theory.md §3) with the plant's own
parameters (identified from the MJCF, or the analytic set). ``x_hat`` is the true x.
"""

import numpy as np

from tdo_mj.parts.registry import Kind, register
from tdo_mj.parts.robots.robot import Params, Robot, rows


class Oracle:
    """in: y(k), u(k−1), x(k) (B, nx) (true state)  out: z_hat = z(k), d_hat = y⁽ⁿ⁾ at
    t − L, x_hat = x(k) (:mod:`tdo_mj.parts.contracts`)."""

    needs_state = True
    input_aware = False

    def __init__(self, robot: Robot, params: Params, lanes: int = 1):
        self.robot = robot
        self.params = params
        self.degrees = robot.degrees
        self.lanes = B = int(lanes)
        self.z_hat = np.zeros((B, robot.nz))
        self.d_hat = np.zeros((B, robot.q))
        self.a_hat = np.zeros((B, robot.q))
        self.x_hat = np.zeros((B, robot.n_state))
        self._x_prev = np.zeros((B, robot.n_state))
        self._ab: tuple | None = None

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        if x is None:
            raise ValueError("the oracle needs the true state x")
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0
        self._set_z(x)

    def get_state(self) -> np.ndarray:
        """out: (B, nx) x(k−1), from which the next d_hat comes."""
        return self._x_prev.copy()

    def set_state(self, s: np.ndarray) -> None:
        self._x_prev[:] = s
        both = self.robot.canonical_a_b
        self._ab = None if both is None else both(rows(self._x_prev), self.params)[1:]

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        if x is None:
            raise ValueError("the oracle needs the true state x")
        if self._ab is not None:  # y⁽ⁿ⁾ = a + b u at x(k−1), a and b kept from that tick
            a, b = self._ab
            self.d_hat[:] = a + b * rows(u_prev)
        else:
            self.d_hat[:] = self.robot.highest_derivative(rows(self._x_prev), rows(u_prev),
                                                         self.params)
        self.a_hat[:] = self.d_hat
        self._set_z(x)

    def _set_z(self, x: np.ndarray) -> None:
        both = self.robot.canonical_a_b
        if both is not None:  # one pass over the terms v(x) and a(x), b(x) share
            z, a, b = both(rows(x), self.params)
            self._ab = (a, b)
        else:
            z = self.robot.canonical(rows(x), self.params)
        self.z_hat[:] = z
        self._x_prev[:] = x
        self.x_hat[:] = x


def _register() -> None:
    register(Kind("observer", "oracle", "the true canonical state and y⁽ⁿ⁾ from the plant's "
                  "own state and parameters (a reference, not an estimator)", (),
                  lambda params, ctx: Oracle(ctx.robot, ctx.true_params, ctx.lanes)))


_register()
