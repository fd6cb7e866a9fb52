"""A joint-space PD law with acceleration feed-forward as a tdo-mj controller plug-in.

Name it in a scenario beside this file::

    controller: {kind: plugin, class: "pd_controller:PD", params: {kp: [...], kd: [...]}}

Per output i, on the observer's estimate ẑ = [ŷ, ŷ̇] (degree 2, the SCARA)::

    u_i = kff_i ÿ_d,i + kp_i (y_d,i − ŷ_i) + kd_i (ẏ_d,i − ŷ̇_i),   clipped to ±limit_i

No plant model enters (no M̄, no time delay estimate): kff is a constant inertia guess
(motor side, N·m·s²/rad; 0 for a pure PD). It serves robots whose outputs are all of degree
2 (ẑ = [y, ẏ] per output) and refuses others.
The law keeps no state, so ``get_state`` / ``set_state`` are empty (``tdo-mj analyze``).
"""

import numpy as np

from tdo_mj.parts.registry import Param


class PD:
    """in: obs (1-D z_hat), yd (q, n + 1), y (q,).  out: u (q,) — one lane."""

    PARAMS = (
        Param("kp", "proportional gains, N·m/rad (motor side)", type="numbers", length="q",
              lo=0),
        Param("kd", "derivative gains, N·m·s/rad", type="numbers", length="q", lo=0),
        Param("kff", "acceleration feed-forward gains (a constant inertia guess), "
              "N·m·s²/rad", type="numbers", length="q", lo=0, default=None),
        Param("limit", "torque limit per output, N·m (default: none)", type="numbers",
              length="q", lo=0, lo_open=True, default=None),
    )

    def __init__(self, ctx, kp, kd, kff=None, limit=None):
        q = ctx.q
        self.degrees = tuple(int(n) for n in ctx.degrees)
        if set(self.degrees) != {2}:
            raise ValueError(f"PD acts on y and y': it needs outputs of degree 2, the "
                             f"{ctx.robot.name}'s are {self.degrees}")
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)
        self.kff = np.zeros(q) if kff is None else np.asarray(kff, float)
        self.limit = None if limit is None else np.asarray(limit, float)
        self._i0 = np.arange(0, 2 * q, 2)  # ŷ_i in z_hat; ŷ̇_i follows it
        self.u = np.zeros(q)

    def reset(self) -> None:
        self.u[:] = 0.0

    def get_state(self) -> np.ndarray:
        return np.zeros(0)

    def set_state(self, s: np.ndarray) -> None:
        pass

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        z, i = obs.z_hat, self._i0
        self.u[:] = (self.kff * yd[:, 2] + self.kp * (yd[:, 0] - z[i])
                     + self.kd * (yd[:, 1] - z[i + 1]))
        if self.limit is not None:
            np.clip(self.u, -self.limit, self.limit, out=self.u)
        return self.u
