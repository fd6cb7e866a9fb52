"""Controllers (SPEC section 6). Each: ``in: k, observer, Yd[k], u_prev  out: u (motor torques)``.

* :class:`IOLC` — input-output linearisation on the arm: ``u = (v − a(x̂)) / b(x̂)``, x̂ from ẑ
  through the model's inverse transform (or the true x for the oracle).
* :class:`TDE` — time delay estimation: ``u = (v − Ĥ) / b̄`` with
  ``Ĥ = ŷ⁽ⁿ⁾(t − L) − b̄ u(t − L)`` from the observer's d_hat (or its a_hat, for the
  input-aware TDO). On the arm this is IOLTDC (b̄ from the model at the measured y); on the
  SCARA it is TDC, ``τ = M̄ (q̈_d + K_D ė + K_P e) + τ(t − L) − M̄ q̈̂(t − L)``, b̄ = N/M̄.

``v = y_d⁽ⁿ⁾ + Σ_j k_j (y_d⁽ʲ⁾ − ẑ_(j+1))`` places the tracking poles. All act on the
controller's model only (the modelling-error scale never touches the plant).
"""

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np

from tdo_mj import gobcf
from tdo_mj.models import scara


def tracking_gains(poles: list[float]) -> np.ndarray:
    """in: n tracking poles.  out: k (n,) with e⁽ⁿ⁾ + k_(n−1) e⁽ⁿ⁻¹⁾ + … + k_0 e = 0."""
    return np.real(np.poly(poles))[1:][::-1].copy()


class _Law:
    def __init__(self, poles: list[float], q: int, torque_limit: np.ndarray | None):
        self.k = tracking_gains(poles)
        self.n = len(poles)
        self.q = q
        self.limit = None if torque_limit is None else np.asarray(torque_limit, float)
        self.u = np.zeros(q)
        self.v = np.zeros(q)
        self._e = np.zeros((q, self.n))

    def _v(self, z_hat: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: v = y_d⁽ⁿ⁾ + Σ k_j (y_d⁽ʲ⁾ − ẑ_j+1), in preallocated buffers."""
        n, e = self.n, self._e
        np.subtract(yd[:, :n], z_hat.reshape(self.q, n), out=e)
        e *= self.k
        e.sum(axis=1, out=self.v)
        self.v += yd[:, n]
        return self.v

    def _clip(self) -> np.ndarray:
        if self.limit is not None:
            np.clip(self.u, -self.limit, self.limit, out=self.u)
        return self.u


class IOLC(_Law):
    """in: observer (z_hat, or x_true), Yd[k]  out: u = (v − a(x̂)) / b(x̂). Arm only."""

    def __init__(self, poles, model_params, torque_limit=None):
        super().__init__(poles, 2, torque_limit)
        self.p = model_params

    def reset(self) -> None:
        self.u[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: nothing: IOLC keeps no state between ticks."""
        return np.zeros(0)

    def set_state(self, s: np.ndarray) -> None:
        pass

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        x_hat = obs.x_true if getattr(obs, "x_true", None) is not None \
            else gobcf.v_inv(obs.z_hat, self.p)
        a, b = gobcf.a_b(x_hat, self.p)
        self.u[:] = (self._v(obs.z_hat, yd) - a) / b
        return self._clip()


class TDE(_Law):
    """in: observer (z_hat, d_hat | a_hat), Yd[k], y  out: u = (v − Ĥ) / b̄.
    ``input_gain(y)`` gives b̄ (q,) from the controller's model."""

    def __init__(self, poles, q: int, input_gain: Callable[[np.ndarray], np.ndarray],
                 torque_limit=None):
        super().__init__(poles, q, torque_limit)
        self.input_gain = input_gain
        self.b_prev = np.ones(q)
        self.H = np.zeros(q)

    def reset(self) -> None:
        self.u[:] = 0.0
        self.H[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: [u(k−1), b̄(k−1)], what the next time-delay estimate uses."""
        return np.concatenate([self.u, self.b_prev])

    def set_state(self, s: np.ndarray) -> None:
        self.u[:] = s[:self.q]
        self.b_prev[:] = s[self.q:]

    def __call__(self, obs, yd: np.ndarray, y: np.ndarray) -> np.ndarray:
        H, u = self.H, self.u
        if getattr(obs, "input_aware", False):
            H[:] = obs.a_hat
        else:
            np.multiply(self.b_prev, u, out=H)
            np.subtract(obs.d_hat, H, out=H)
        b = self.input_gain(y)
        np.subtract(self._v(obs.z_hat, yd), H, out=u)
        u /= b
        self.b_prev[:] = b
        return self._clip()


def arm_input_gain(model_params) -> Callable[[np.ndarray], np.ndarray]:
    """out: y ↦ b̄(y) = [k1/(h3 M(x2)), h1 k2/h4] of the controller's model (IOLTDC) —
    ``gobcf.input_gain`` for one sample, in scalars (it runs twice per tick). The returned
    array is reused: copy it to keep it."""
    p = model_params
    out = np.array([0.0, p.h1 * p.k2 / p.h4])
    num, h5, h2 = p.k1 / p.h3, p.h5, p.h2

    def b(y: np.ndarray) -> np.ndarray:
        c = math.cos(y[1])
        out[0] = num / (h5 + h2 * c * c)
        return out

    return b


@lru_cache(maxsize=16)
def tdc_mbar(coeffs: scara.ScaraCoefficients) -> tuple[np.ndarray, float]:
    """out: (M̄, worst ρ) — the constant diagonal M̄ = s·diag(p1, p4) of TDC, s chosen to
    minimise the worst spectral radius of I − M̄ M⁻¹(q2) over q2 (the time-delay-estimation
    loop gain; TDC needs it < 1). s = 1 gives 1.79 on the paper's SCARA — the coupling
    M12 makes the full diagonal unstable — the chosen s ≈ 0.6 gives 0.70."""
    q2 = np.linspace(-np.pi, np.pi, 73)
    Minv = np.linalg.inv(scara.mass_matrix(q2, coeffs))
    best = (np.inf, 1.0)
    for s in np.linspace(0.05, 1.5, 146):
        Mb = s * np.diag([coeffs.p1, coeffs.p4])
        rho = np.abs(np.linalg.eigvals(np.eye(2) - Mb @ Minv)).max()
        best = min(best, (float(rho), float(s)))
    return best[1] * np.diag([coeffs.p1, coeffs.p4]), best[0]


def scara_input_gain(coeffs: scara.ScaraCoefficients) -> Callable[[np.ndarray], np.ndarray]:
    """out: y ↦ b̄ = N / diag(M̄) of the controller's model (TDC, see :func:`tdc_mbar`)."""
    Mb, _ = tdc_mbar(coeffs)
    b = np.array([coeffs.N1 / Mb[0, 0], coeffs.N2 / Mb[1, 1]])
    return lambda y: b
