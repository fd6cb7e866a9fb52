"""Input-output linearisation, ``iolc`` (docs/theory.md §6.1): u = (v − a(x̂)) / b(x̂) on the
controller's model. It needs the robot's y⁽ⁿ⁾ = a(x) + b(x)·u form (``Robot.a_b``)."""

import numpy as np

from tdo_mj.parts.controllers.base import AXES, POLES, Law, torque_limits
from tdo_mj.parts.registry import Kind, register
from tdo_mj.parts.robots.robot import Params, Robot, rows


class IOLC(Law):
    """in: observer (z_hat, or x_hat), yd, y  out: u = (v − a(x̂)) / b(x̂), from the robot's
    ``a_b`` and ``canonical_inv`` with the controller's model ``P`` (stacked over lanes)."""

    def __init__(self, poles, robot: Robot, P: Params, torque_limit=None,
                 lanes: int | None = None):
        super().__init__(poles, robot.q, torque_limit, lanes)
        self.robot, self.p = robot, P

    def reset(self) -> None:
        self.u[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: nothing: IOLC keeps no state between ticks."""
        return np.zeros((self.lanes, 0))

    def set_state(self, s: np.ndarray) -> None:
        pass

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        z = rows(obs.z_hat)
        x_hat = rows(obs.x_hat) if obs.x_hat is not None else self.robot.canonical_inv(z, self.p)
        a, b = self.robot.a_b(x_hat, self.p)
        np.subtract(self.tracking(obs.z_hat, yd), a, out=self.u)
        self.u /= b
        return self.clipped()


def _build(params: list[dict], ctx) -> IOLC:
    return IOLC(np.array([p["poles"] for p in params]), ctx.robot, ctx.model,
                torque_limits(ctx))


register(Kind("controller", "iolc", "input-output linearisation u = (v − a(x̂)) / b(x̂) on the "
              "controller's model (docs/theory.md §6.1)", (POLES,), _build, axes=AXES,
              for_robot=lambda r: r.a_b is not None,
              needs="`Robot.a_b`: y⁽ⁿ⁾ = a(x) + b(x)·u, b diagonal"))
