"""The true-state oracle: the observer contract computed from the plant's true state.

Arm: ẑ = v(x) through the canonical form, d = y⁽⁴⁾ = a(x) + b(x) u over the last
interval (at x(k−1) with u(k−1)). SCARA: ẑ_i = [q_i, q̇_i], d = q̈ from the equations.
Uses the plant's own parameters (identified from the MJCF, or the analytic set).
"""

import numpy as np

from tdo_mj import gobcf
from tdo_mj.models import scara


class Oracle:
    """in: y(k), u(k−1), x(k) (true state)  out: z_hat = z(k), d_hat = y⁽ⁿ⁾ at t − L."""

    def __init__(self, kind: str, params: object):
        self.kind = kind
        self.params = params
        self.degrees = (4, 4) if kind == "flexarm" else (2, 2)
        self.z_hat = np.zeros(sum(self.degrees))
        self.d_hat = np.zeros(2)
        self.a_hat = np.zeros(2)
        self._x_prev = None
        self.x_true: np.ndarray | None = None

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0
        self._x_prev = None
        if x is not None:
            self._set_z(x)

    def get_state(self) -> np.ndarray:
        """out: x(k−1), from which the next d_hat comes."""
        return np.array(self._x_prev, dtype=float)

    def set_state(self, s: np.ndarray) -> None:
        self._x_prev = np.array(s, dtype=float)

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        if x is None:
            raise ValueError("the oracle needs the true state x")
        if self._x_prev is not None:
            self.d_hat[:] = self.true_derivative(self._x_prev, u_prev)
            self.a_hat[:] = self.d_hat
        self._set_z(x)

    def true_derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """out: y⁽ⁿ⁾ at state x under input u."""
        if self.kind == "flexarm":
            a, b = gobcf.a_b(x, self.params)
            return a + b * u
        return scara.dynamics(x, u, self.params)[[1, 3]]

    def _set_z(self, x: np.ndarray) -> None:
        if self.kind == "flexarm":
            self.z_hat[:] = gobcf.v(x, self.params)
        else:
            self.z_hat[:] = x
        self._x_prev = np.array(x, dtype=float)
        self.x_true = self._x_prev

