"""An α-β-γ tracking filter as a tdo-mj observer plug-in (one filter per output).

Name it in a scenario beside this file::

    observer: {kind: plugin, class: "abg_observer:AlphaBetaGamma", params: {alpha: 0.5}}

Each output i carries (x, v, a) — its position, rate and acceleration under a
constant-acceleration model — and every sample of period L does (the g-h-k filter of
Brookner, *Tracking and Kalman Filtering Made Easy*, Wiley 1998, ch. 1, with g, h, k = α, β, γ)::

    predict:  x⁻ = x + L v + L²/2 a,   v⁻ = v + L a,   a⁻ = a
    correct:  r = y(k) − x⁻
              x = x⁻ + α r,   v = v⁻ + (β / L) r,   a = a⁻ + (2γ / L²) r

It is the steady-state Kalman filter of that model (a white acceleration increment per
sample — Bar-Shalom's discrete Wiener process acceleration model —, white measurement
noise) when (Kalata, "The tracking index", IEEE Trans. AES 20(2), 1984;
Bar-Shalom, Li & Kirubarajan 2001, §6.5)::

    β = 2 (2 − α) − 4 √(1 − α),    γ = β² / (4 α)          (0 < α < 1)

which is what ``beta`` and ``gamma`` default to: ``alpha`` alone then trades noise (small α)
against lag (large α); tests/test_examples.py checks the relations against the Riccati
equation. The error dynamics' characteristic polynomial is
``z³ + (α + β + γ − 3) z² + (3 − 2α − β + γ) z + (α − 1)``; the class refuses gains whose
roots leave the unit circle. (A triple root at z = p: α = 1 − p³, β = 1.5 (1 − p)² (1 + p),
γ = (1 − p)³ / 2; p = 0 is the dead-beat filter α, β, γ = 1, 1.5, 0.5.)

Time delay control needs α close to 1: it subtracts b̄ u(k−1) from the acceleration
estimate, which this filter (knowing no input) must then reflect within about a sample
(docs/theory.md §9.3). On the SCARA under TDC α = 0.99 is stable and α ≤ 0.95 is not
(examples/scara-plugins.yaml); a PD law, with no time delay estimation, is stable from
α = 0.5 up (examples/scara-pd.yaml, α = 0.7).

Outputs (:mod:`tdo_mj.parts.contracts`, one lane): for degree n = 2 (the SCARA) ẑ = [x, v] and
``d_hat`` = a, the acceleration estimate; for n = 1, ẑ = [x] and ``d_hat`` = v. The filter
knows no derivative beyond the acceleration, so a robot with an output of degree n > 2 (the
flexible arm, n = 4) is refused rather than handed made-up zeros. The filter ignores the
input (``input_aware = False``: ``a_hat`` = ``d_hat``) and the true state (``needs_state =
False``). ``get_state`` / ``set_state`` expose [x, v, a] so ``tdo-mj analyze`` linearises it.
"""

import numpy as np

from tdo_mj.parts.registry import Param


def kalman_beta_gamma(alpha: float) -> tuple[float, float]:
    """in: α in (0, 1).  out: (β, γ) of the steady-state Kalman filter (Kalata 1984)."""
    beta = 2.0 * (2.0 - alpha) - 4.0 * np.sqrt(1.0 - alpha)
    return float(beta), float(beta * beta / (4.0 * alpha))


def error_roots(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """out: the roots (z-plane) of the filter's error dynamics."""
    return np.roots([1.0, alpha + beta + gamma - 3.0, 3.0 - 2.0 * alpha - beta + gamma,
                     alpha - 1.0])


class AlphaBetaGamma:
    """in: y(k) (q,).  out: z_hat (Σ n_i,), d_hat (q,), a_hat = d_hat (q,) — one lane."""

    PARAMS = (
        Param("alpha", "position gain α (0 < α < 2; the Kalman relation needs α < 1)",
              default=0.5, lo=0, hi=2, lo_open=True, hi_open=True),
        Param("beta", "rate gain β (default: the Kalman relation of α)", default=None,
              lo=0, hi=4, lo_open=True, hi_open=True),
        Param("gamma", "acceleration gain γ, the correction being 2γ r / L² (default: the "
              "Kalman relation of α)", default=None, lo=0, hi=4, lo_open=True, hi_open=True),
    )
    needs_state = False
    input_aware = False
    x_hat = None

    def __init__(self, ctx, alpha: float = 0.5, beta: float | None = None,
                 gamma: float | None = None):
        self.degrees = tuple(int(n) for n in ctx.degrees)
        if max(self.degrees) > 2:
            raise ValueError(f"AlphaBetaGamma estimates y, y', y'' only: it needs outputs of "
                             f"degree ≤ 2, the {ctx.robot.name}'s are {self.degrees}")
        if beta is None or gamma is None:
            if not alpha < 1.0:
                raise ValueError(f"alpha = {alpha:g}: the Kalman relation for beta and gamma "
                                 f"needs alpha < 1; give beta and gamma too")
            kb, kg = kalman_beta_gamma(alpha)
            beta = kb if beta is None else beta
            gamma = kg if gamma is None else gamma
        radius = float(np.abs(error_roots(alpha, beta, gamma)).max())
        if radius >= 1.0:
            raise ValueError(f"alpha, beta, gamma = {alpha:g}, {beta:g}, {gamma:g}: the filter "
                             f"is unstable (error root of modulus {radius:.4g} ≥ 1)")
        self.alpha, self.beta, self.gamma = float(alpha), float(beta), float(gamma)
        self.L = float(ctx.L)
        self.q = q = len(self.degrees)
        self._s = np.zeros((3, q))  # rows x, v, a
        self._xp = np.zeros(q)
        self._r = np.zeros(q)
        self.z_hat = np.zeros(sum(self.degrees))
        self.d_hat = np.zeros(q)
        self.a_hat = self.d_hat
        # where each output's x and v go in z_hat, and which row is its d_hat
        start = np.concatenate([[0], np.cumsum(self.degrees)[:-1]]).astype(int)
        self._zi = [(int(s), n) for s, n in zip(start, self.degrees, strict=True)]

    def _emit(self) -> None:
        s = self._s
        for i, (b, n) in enumerate(self._zi):
            self.z_hat[b:b + n] = s[:n, i]
            self.d_hat[i] = s[n, i]

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """x = y(0), v = a = 0."""
        self._s[:] = 0.0
        self._s[0] = y0
        self._emit()

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        L, (xs, v, a) = self.L, self._s
        np.multiply(a, 0.5 * L * L, out=self._xp)  # predict
        self._xp += xs + L * v
        v += L * a
        np.subtract(y, self._xp, out=self._r)  # correct
        xs[:] = self._xp + self.alpha * self._r
        v += (self.beta / L) * self._r
        a += (2.0 * self.gamma / (L * L)) * self._r
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (3q,) [x, v, a] of every output, what the next update starts from."""
        return self._s.ravel().copy()

    def set_state(self, s: np.ndarray) -> None:
        self._s[:] = np.reshape(s, self._s.shape)
        self._emit()
