"""Linearised sampled closed loops (SPEC section 9): the one-tick map of the loop built from
the project's own observer and controller classes, as a matrix, and its eigenvalues.

Every part of the tick used here is linear (chain-of-integrators plant, TDO, TDE law at a
zero reference), so column j of the map is the tick applied to the j-th unit state.
"""

import numpy as np

from tdo_mj import controllers, reference
from tdo_mj.observers import TimeDelayObserver


def zoh(A: np.ndarray, B: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """out: (Ad, Bd), the exact zero-order-hold discretisation."""
    n, m = B.shape
    E = reference.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * L)
    return E[:n, :n], E[:n, n:]


class _Mixed:
    """An observer whose state feedback (z_hat) and TDE signal (d_hat) come from the TDO or
    from the true chain state, as SPEC section 9's table mixes them."""

    def __init__(self, tdo: TimeDelayObserver, z_true: bool, d_true: bool, b: float,
                 input_aware: bool):
        self.tdo, self.z_true, self.d_true, self.b = tdo, z_true, d_true, b
        self.input_aware = input_aware and not d_true
        self.z_hat = np.zeros(4)
        self.d_hat = np.zeros(1)
        self.a_hat = np.zeros(1)

    def update(self, y, u_prev, x):
        self.tdo.update(y, u_prev)
        self.z_hat[:] = x if self.z_true else self.tdo.z_hat
        self.d_hat[:] = self.b * u_prev if self.d_true else self.tdo.d_hat
        self.a_hat[:] = 0.0 if self.d_true else self.tdo.a_hat


def chain_ioltdc_map(lam: float, K: np.ndarray, alpha: float, L: float, *, z_true: bool,
                     d_true: bool, input_aware: bool = False, b: float = 1.0,
                     b_bar: float = 1.0, spring: float = 0.0) -> np.ndarray:
    """in: tracking poles all at −λ, TDO gains, which signals are true.  out: the 11×11
    one-tick map of ``y⁽⁴⁾ = b u − spring·y`` under IOLTDC (state: plant z, the TDO's
    [ẑ, â, y(k−1)], u(k−1))."""
    A = np.diag(np.ones(3), 1)
    A[3, 0] = -spring
    Bc = np.array([[0.0], [0.0], [0.0], [b]])
    Ad, Bd = zoh(A, Bc, L)
    ig = (lambda y: np.array([[b_bar]])) if input_aware else None
    tdo = TimeDelayObserver([K], [alpha], L, 1, input_gain=ig)
    obs = _Mixed(tdo, z_true, d_true, b, input_aware)
    ctl = controllers.TDE([-lam] * 4, 1, lambda y: np.array([b_bar]))
    ctl.b_prev[:] = b_bar
    yd = np.zeros((1, 5))
    J = np.zeros((11, 11))
    for j in range(11):
        s = np.zeros(11)
        s[j] = 1.0
        x = s[:4]
        tdo._S[:6] = s[4:10]
        ctl.u[:] = s[10]
        u_prev = s[10:11].copy()
        obs.update(x[:1], u_prev, x)
        u = ctl(obs, yd, x[:1]).copy()
        J[:4, j] = Ad @ x + Bd @ u
        J[4:10, j] = tdo._S[:6]
        J[10, j] = u[0]
    return J


def spectral_radius(J: np.ndarray) -> float:
    return float(np.abs(np.linalg.eigvals(J)).max())
