"""Time delay estimation (docs/theory.md §6.2, §6.3): u = (v − Ĥ) / b̄, Ĥ the time-delayed
estimate of what the model leaves out. Two kinds, one law: ``ioltdc`` takes b̄(y) from the
controller's model at the measured output (IOLTDC, the paper's arm); ``tdc`` is the same law
for a robot whose input gain is constant (TDC with a fixed M̄, the paper's SCARA)."""

from collections.abc import Callable

import numpy as np

from tdo_mj.parts.controllers.base import AXES, POLES, Law, torque_limits
from tdo_mj.parts.registry import Kind, register


class TDE(Law):
    """in: observer (z_hat, d_hat | a_hat), yd, y  out: u = (v − Ĥ) / b̄.
    ``input_gain(y)`` gives b̄ (B, q) from the controller's model."""

    def __init__(self, poles, q: int, input_gain: Callable[[np.ndarray], np.ndarray],
                 torque_limit=None, lanes: int | None = None):
        super().__init__(poles, q, torque_limit, lanes)
        self.input_gain = input_gain
        self.b_prev = np.ones((self.lanes, q))
        self.H = np.zeros((self.lanes, q))
        self._bp0, self._H0 = self.b_prev[0], self.H[0]

    def reset(self) -> None:
        self.u[:] = 0.0
        self.H[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: (B, 2q) [u(k−1), b̄(k−1)], what the next time-delay estimate uses."""
        return np.concatenate([self.u, self.b_prev], axis=1)

    def set_state(self, s: np.ndarray) -> None:
        self.u[:] = s[:, :self.q]
        self.b_prev[:] = s[:, self.q:]

    def rest_state(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """out: the state at rest under torque u (B, q) at output y (B, q)."""
        return np.concatenate([u, self.input_gain(y)], axis=1)

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.one:
            return self._call1(obs, yd[0], y)
        H, u = self.H, self.u
        if obs.input_aware:
            H[:] = obs.a_hat
        else:
            np.multiply(self.b_prev, u, out=H)
            np.subtract(obs.d_hat, H, out=H)
        b = self.input_gain(y)
        np.subtract(self.tracking(obs.z_hat, yd), H, out=u)
        u /= b
        self.b_prev[:] = b
        return self.clipped()

    def _call1(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        H, u = self._H0, self._u0
        if obs.input_aware:
            H[:] = obs.a_hat[0]
        else:
            np.multiply(self._bp0, u, out=H)
            np.subtract(obs.d_hat[0], H, out=H)
        b = self.input_gain(y)[0]
        np.subtract(self.tracking1(obs.z_hat[0], yd), H, out=u)
        u /= b
        self._bp0[:] = b
        return self.clipped()


def _build(params: list[dict], ctx) -> TDE:
    return TDE(np.array([p["poles"] for p in params]), ctx.q, ctx.robot.input_gain(ctx.model),
               torque_limits(ctx))


register(Kind("controller", "ioltdc", "IOLC with time delay estimation of a: u = (v − Ĥ) / "
              "b̄(y) (docs/theory.md §6.2)", (POLES,), _build, axes=AXES))
register(Kind("controller", "tdc", "time delay control with a constant M̄ (docs/theory.md §6.3, "
              "§7.3)", (POLES,), _build, axes=AXES,
              for_robot=lambda r: r.input_gain_constant,
              needs="`Robot.input_gain_constant`: b̄ independent of y"))
