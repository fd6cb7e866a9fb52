"""Controllers (docs/theory.md §6), lane-shaped (:class:`tdo_mj.parts.contracts.Controller`):
``in: observer, yd (B, q, n + 1), y (B, q)  out: u (B, q)`` motor torques.

* :class:`IOLC` — input-output linearisation: ``u = (v − a(x̂)) / b(x̂)``, x̂ the observer's
  own state estimate if it has one (the oracle's true x), else ẑ through the model's inverse
  canonical map.
* :class:`TDE` — time delay estimation: ``u = (v − Ĥ) / b̄`` with
  ``Ĥ = ŷ⁽ⁿ⁾(t − L) − b̄ u(t − L)`` from the observer's d_hat (or its a_hat, for an
  input-aware observer). On the arm this is IOLTDC (b̄ from the model at the measured y); on
  the SCARA it is TDC, ``τ = M̄ (q̈_d + K_D ė + K_P e) + τ(t − L) − M̄ q̈̂(t − L)``, b̄ = N/M̄.

``v = y_d⁽ⁿ⁾ + Σ_j k_j (y_d⁽ʲ⁾ − ẑ_(j+1))`` places the tracking poles. All act on the
controller's model only (the modelling-error scale never touches the plant).
"""

from collections.abc import Callable

import numpy as np

from tdo_mj.parts.robots.robot import Params, Robot, rows


def tracking_gains(poles: list[float]) -> np.ndarray:
    """in: n tracking poles.  out: k (n,) with e⁽ⁿ⁾ + k_(n−1) e⁽ⁿ⁻¹⁾ + … + k_0 e = 0."""
    return np.real(np.poly(poles))[1:][::-1].copy()


class _Law:
    """The tracking law v shared by IOLC and TDE. ``poles`` (n,) shared or (B, n) per lane;
    ``torque_limit`` (q,) or (B, q) (inf: none), or None for no lane."""

    def __init__(self, poles, q: int, torque_limit, lanes: int | None = None):
        P = np.atleast_2d(np.asarray(poles, float))
        B = max(P.shape[0], lanes or 1)
        self.k = np.stack([tracking_gains(list(p)) for p in np.broadcast_to(P, (B, P.shape[1]))])
        self.n = P.shape[1]
        self.q = q
        self.lanes = B
        self.limit = None if torque_limit is None else np.broadcast_to(
            np.asarray(torque_limit, float), (B, q)).copy()
        self.u = np.zeros((B, q))
        self.v = np.zeros((B, q))
        self._e = np.zeros((B, q, self.n))
        self._k = self.k[:, None, :]
        self.one = B == 1  # one lane: compute on 1-D views (a scalar loop's cost)
        self._u0, self._v0, self._e0, self._k0 = self.u[0], self.v[0], self._e[0], self.k[0]

    def _v(self, z_hat: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: v = y_d⁽ⁿ⁾ + Σ k_j (y_d⁽ʲ⁾ − ẑ_j+1), in preallocated buffers."""
        n, e = self.n, self._e
        np.subtract(yd[:, :, :n], z_hat.reshape(self.lanes, self.q, n), out=e)
        e *= self._k
        e.sum(axis=2, out=self.v)
        self.v += yd[:, :, n]
        return self.v

    def _v1(self, z: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: :meth:`_v` of one lane: z (nz,), yd (q, n + 1) → v (q,)."""
        n, e = self.n, self._e0
        np.subtract(yd[:, :n], z.reshape(self.q, n), out=e)
        e *= self._k0
        e.sum(axis=1, out=self._v0)
        self._v0 += yd[:, n]
        return self._v0

    def _clip(self) -> np.ndarray:
        if self.limit is not None:
            np.clip(self.u, -self.limit, self.limit, out=self.u)
        return self.u


class IOLC(_Law):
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
        np.subtract(self._v(obs.z_hat, yd), a, out=self.u)
        self.u /= b
        return self._clip()


class TDE(_Law):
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
        np.subtract(self._v(obs.z_hat, yd), H, out=u)
        u /= b
        self.b_prev[:] = b
        return self._clip()

    def _call1(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        H, u = self._H0, self._u0
        if obs.input_aware:
            H[:] = obs.a_hat[0]
        else:
            np.multiply(self._bp0, u, out=H)
            np.subtract(obs.d_hat[0], H, out=H)
        b = self.input_gain(y)[0]
        np.subtract(self._v1(obs.z_hat[0], yd), H, out=u)
        u /= b
        self._bp0[:] = b
        return self._clip()


# --- The scenario kinds ------------------------------------------------------------------

def _pole_scale_axis(entry: dict, value, where) -> dict:
    """``controller.pole_scale``: every tracking pole × s."""
    return {**entry, "poles": [float(p) * float(value) for p in entry["poles"]]}


def _limit(ctx):
    lims = ctx.torque_limits
    if all(lim is None for lim in lims):
        return None
    return np.array([[np.inf] * ctx.q if lim is None else lim for lim in lims])


def _build_iolc(params: list[dict], ctx) -> IOLC:
    return IOLC(np.array([p["poles"] for p in params]), ctx.robot, ctx.model,
                _limit(ctx))


def _build_tde(params: list[dict], ctx) -> TDE:
    return TDE(np.array([p["poles"] for p in params]), ctx.q, ctx.robot.input_gain(ctx.model),
               _limit(ctx))


def _register() -> None:
    from tdo_mj.base.schema import POLE_LIMIT
    from tdo_mj.parts.registry import Kind, Param, register

    poles = Param("poles", "tracking poles: the error obeys Π(s − p_i) e = 0 (one per "
                  "derivative, n of them)", type="numbers", length="n", lo=-POLE_LIMIT, hi=0,
                  hi_open=True)
    axes = {"controller.pole_scale": _pole_scale_axis}
    for name, build, doc in (
            ("iolc", _build_iolc, "input-output linearisation u = (v − a(x̂)) / b(x̂) on the "
                                  "controller's model (docs/theory.md §6.1)"),
            ("ioltdc", _build_tde, "IOLC with time delay estimation of a: u = (v − Ĥ) / b̄(y) "
                                   "(docs/theory.md §6.2)"),
            ("tdc", _build_tde, "time delay control with a constant M̄ (docs/theory.md §6.3, "
                              "§7.3)")):
        register(Kind("controller", name, doc, (poles,), build, axes=axes,
                      for_robot=lambda r, name=name: name in r.controllers))


_register()
