"""A steady-state Kalman filter on the chain of integrators (docs/theory.md §12.4).

Each output of degree n is modelled as n + 1 integrators, states ``x = [y, ẏ, …, y⁽ⁿ⁾]``, the
top one driven by white noise ``y⁽ⁿ⁺¹⁾ = w`` of spectral density ``q`` (per output), and
measured as ``y(k) = x₀(k) + v(k)``, ``v`` white of variance ``R`` (the sensor's
``ctx.meas_std²`` = σ² + Δ²/12, or the ``r`` parameter). The model is sampled exactly at
period L (the closed form of Van Loan's integral for the chain, :func:`chain_model`), and
every sample does the current-estimate (predictor–corrector) step with the steady-state gain
K of the discrete algebraic Riccati equation (DARE)::

    x⁻ = F x(k−1),    x(k) = x⁻ + K (y(k) − x⁻₀)

so ẑ(k) already uses y(k). ẑ = [x₀ … x_(n−1)], ``d_hat`` = x_n (the y⁽ⁿ⁾ estimate), ``a_hat``
= ``d_hat`` (no input model: ``input_aware = False``). An exact sensor (meas_std 0) is taken
as ``MEAS_STD_FLOOR`` = 1e-9 (output units) of measurement noise.

The DARE is solved in numpy in time-scaled coordinates ``v_i = x_i Lⁱ / (i! sⁱ)`` with
``s = min(1, ρ^(1/(2n+2)))`` and ``ρ = q L²ⁿ⁺¹ / R``: there ``F`` is the Pascal matrix with
entries ``C(j, i) s^(j−i)``, ``R = 1`` and the whole problem depends on (n, ρ) alone, the
solution's entries O(s) apart from factorials whatever L and q are (s/L is the filter's
bandwidth: for s ≪ 1 its poles are Butterworth's of radius s/L). The structure-preserving
doubling algorithm (SDA; Lin & Xu, SIAM J. Matrix Anal. Appl. 28, 2006) solves it; for
ρ ≥ 1 Hewer's Newton iteration (IEEE TAC 16, 1971; each step a Stein equation summed by
Smith's doubling, every term positive semi-definite) refines it. :func:`dare_residual` is the
achieved residual, scale-free; a gain is refused above ``MAX_RESIDUAL``.

``process`` picks how the white noise enters the sampled model (docs/theory.md §12.4):
``continuous`` (the above, exact), ``held`` (y⁽ⁿ⁺¹⁾ held constant over a sample, variance
q/L) or ``increment`` (the increment of y⁽ⁿ⁾ over a sample, variance qL, applied at the
interval's start: Γ = F eₙ — Bar-Shalom's discrete Wiener process acceleration model for
n = 2, for which the steady-state gains are exactly Kalata's α-β-γ relations).
"""

from dataclasses import dataclass
from functools import lru_cache
from math import comb, factorial

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import num, nums, short
from tdo_mj.parts.observers.base import MEAS_STD_FLOOR, offsets
from tdo_mj.parts.registry import Kind, Param, Tune, register

PROCESSES = ("continuous", "held", "increment")

MAX_RESIDUAL = 1e-8  # a gain whose DARE residual exceeds this is refused
RANK_ONE_RHO_MAX = 1e12  # held / increment beyond: the singular (deadbeat) limit, refused


def noise_shape(n: int, process: str) -> np.ndarray:
    """in: degree n, process.  out: M (n+1 × n+1) with the sampled process-noise covariance
    in the coordinates ``w_i = x_i Lⁱ / i!`` equal to ``q L²ⁿ⁺¹ M`` (L-free)."""
    N = n + 1
    f = np.array([factorial(i) for i in range(N)], float)
    if process == "continuous":  # ∫₀ᴸ τ^(2n−i−j) / ((n−i)!(n−j)!) dτ, scaled
        g = f * f[::-1]
        i = np.arange(N)
        return 1.0 / (np.outer(g, g) * (2 * n + 1 - i[:, None] - i[None, :]))
    if process == "increment":  # Γ = F eₙ: Lⁿ⁻ⁱ/(n−i)!, variance q L
        g = 1.0 / (f * f[::-1])
    elif process == "held":  # Γ = L^(n+1−i)/(n+1−i)!, variance q / L
        g = 1.0 / (f * np.array([factorial(n + 1 - i) for i in range(N)], float))
    else:
        raise ValueError(f"process: expected one of {', '.join(PROCESSES)}, got {process!r}")
    return np.outer(g, g)


def chain_model(n: int, L: float, q: float = 1.0,
                process: str = "continuous") -> tuple[np.ndarray, np.ndarray]:
    """in: degree n, period L, noise density q, process.  out: (F, Q), the sampled chain of
    n + 1 integrators in the original coordinates [y … y⁽ⁿ⁾]: ``F_ij = L^(j−i)/(j−i)!`` and
    Q the process-noise covariance of one sample (for ``continuous``, Van Loan's integral
    ``q ∫₀ᴸ e^(Aτ) eₙ eₙᵀ e^(Aᵀτ) dτ`` in closed form)."""
    N = n + 1
    t = np.array([L**i / factorial(i) for i in range(N)])  # x_i = w_i / t_i
    F = np.array([[L ** (j - i) / factorial(j - i) if j >= i else 0.0 for j in range(N)]
                  for i in range(N)])
    Q = q * L ** (2 * n + 1) * noise_shape(n, process) / np.outer(t, t)
    return F, Q


def scaled_model(n: int, rho: float, process: str) -> tuple[np.ndarray, np.ndarray, float]:
    """in: degree n, ρ = q L²ⁿ⁺¹ / R, process.  out: (F, Q, s) in the coordinates
    ``v_i = x_i Lⁱ / (i! sⁱ)``, s = min(1, ρ^(1/(2n+2))), covariances over R (so R = 1)."""
    N = n + 1
    s = min(1.0, rho ** (1.0 / (2 * n + 2)))
    d = s ** -np.arange(N, dtype=float)
    F = np.array([[comb(j, i) * s ** (j - i) if j >= i else 0.0 for j in range(N)]
                  for i in range(N)])
    return F, rho * noise_shape(n, process) * np.outer(d, d), s


def _joseph(F: np.ndarray, Q: np.ndarray, X: np.ndarray):
    """in: the scaled model, an a-priori covariance X.  out: (A, C): the Joseph form
    ``X' = A X Aᵀ + C`` of one Riccati step with X's gain k, A = F (I − k e₀ᵀ) (1 − k₀ taken
    as 1/(X₀₀ + 1), not by subtraction), C = F k kᵀ Fᵀ + Q."""
    k = X[:, 0] / (X[0, 0] + 1.0)
    J = np.eye(len(F))
    J[:, 0] -= k
    J[0, 0] = 1.0 / (X[0, 0] + 1.0)
    Fk = F @ k
    return F @ J, Q + np.outer(Fk, Fk)


def _posterior(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """out: (X⁺, k): the covariance after the measurement, Joseph form, and the gain."""
    k = X[:, 0] / (X[0, 0] + 1.0)
    J = np.eye(len(X))
    J[:, 0] -= k
    J[0, 0] = 1.0 / (X[0, 0] + 1.0)
    return J @ X @ J.T + np.outer(k, k), k


def dare_residual(F: np.ndarray, Q: np.ndarray, X: np.ndarray) -> float:
    """in: the scaled model, X.  out: the larger of the Riccati step's residual on the prior,
    max_ij |X − (F X⁺ Fᵀ + Q)|_ij / √(X_ii X_jj), and the same on the posterior X⁺ (which
    the prior's hides where Q dominates X) — unchanged by diagonal changes of coordinates."""
    Y, _ = _posterior(X)
    X1 = F @ Y @ F.T + Q
    Y1, _ = _posterior(X1)
    out = 0.0
    for a, b in ((X1, X), (Y1, Y)):
        d = np.sqrt(np.abs(np.diag(b)))
        out = max(out, float(np.max(np.abs(a - b) / np.outer(d, d))))
    return out


def _sda(F: np.ndarray, Q: np.ndarray, tol: float = 1e-15, maxit: int = 100) -> np.ndarray:
    """out: X = F X Fᵀ − F X e₀ (X₀₀ + 1)⁻¹ e₀ᵀ X Fᵀ + Q by the structure-preserving
    doubling algorithm on (A, G, H) = (Fᵀ, e₀e₀ᵀ, Q) (quadratic convergence)."""
    N = len(F)
    I = np.eye(N)
    A, H = F.T.copy(), Q.copy()
    G = np.zeros((N, N))
    G[0, 0] = 1.0
    for _ in range(maxit):
        W = np.linalg.solve(I + G @ H, np.hstack([A, G]))
        Hn = H + A.T @ H @ W[:, :N]
        G = G + A @ W[:, N:] @ A.T
        A = A @ W[:, :N]
        Hn, G = 0.5 * (Hn + Hn.T), 0.5 * (G + G.T)
        done = np.max(np.abs(Hn - H)) <= tol * np.max(np.abs(Hn))
        H = Hn
        if done:
            break
    return H


def _stein(A: np.ndarray, C: np.ndarray, maxit: int = 100) -> np.ndarray:
    """out: X = A X Aᵀ + C (ρ(A) < 1) by Smith's doubling, X = Σ A^m C A^mᵀ."""
    X, Ak = C.copy(), A.copy()
    for _ in range(maxit):
        inc = Ak @ X @ Ak.T
        X = X + inc
        if not np.isfinite(inc).all() or np.max(np.abs(inc)) <= 1e-18 * np.max(np.abs(X)):
            break
        Ak = Ak @ Ak
    return 0.5 * (X + X.T)


def solve_dare(F: np.ndarray, Q: np.ndarray, refine: bool = True) -> tuple[np.ndarray, float]:
    """in: the scaled model (R = 1, y = v₀).  out: (X, residual): the stabilising a-priori
    covariance by SDA, refined by Hewer steps while they lower the residual."""
    try:
        with np.errstate(all="ignore"):
            X = _sda(F, Q)
            res = dare_residual(F, Q, X) if np.isfinite(X).all() else np.inf
    except np.linalg.LinAlgError:  # (I + G H) singular: ρ far beyond reach
        return np.full_like(Q, np.nan), np.inf
    for _ in range(3 if refine else 0):
        with np.errstate(all="ignore"):
            A, C = _joseph(F, Q, X)
            X1 = _stein(A, C)
            r1 = dare_residual(F, Q, X1) if np.isfinite(X1).all() else np.inf
        if not r1 < res:
            break
        X, res = X1, r1
    return X, res


@lru_cache(maxsize=512)
def _scaled_solution(n: int, rho: float, process: str) -> tuple[np.ndarray, float, float]:
    """out: (X in the scaled coordinates, s, residual) — cached: lanes share it."""
    F, Q, s = scaled_model(n, rho, process)
    X, res = solve_dare(F, Q, refine=rho >= 1.0)
    X.flags.writeable = False
    return X, s, res


@dataclass(frozen=True)
class ChainGain:
    """One output's steady-state filter: ``K`` (n+1,) the current-estimate gain on
    [y … y⁽ⁿ⁾]; ``P_prior`` / ``P_post`` the error covariances before / after the
    measurement (original coordinates); the DARE ``residual`` (:func:`dare_residual`), ρ and
    s of the scaled coordinates; ``miss`` = 1 − K₀, computed without the subtraction."""

    K: np.ndarray
    P_prior: np.ndarray
    P_post: np.ndarray
    residual: float
    rho: float
    s: float
    miss: float


def chain_gain(n: int, L: float, q: float, R: float,
               process: str = "continuous") -> ChainGain:
    """in: degree n, period L, process-noise density q > 0 (of y⁽ⁿ⁺¹⁾), measurement
    variance R > 0, process.  out: the steady-state :class:`ChainGain`. ValueError when the
    DARE residual exceeds ``MAX_RESIDUAL`` (q / R out of reach in double precision)."""
    if not (q > 0 and R > 0 and np.isfinite(q) and np.isfinite(R)):
        raise ValueError(f"q and R must be finite and > 0, got q = {q!r}, R = {R!r}")
    rho = float(q) * L ** (2 * n + 1) / float(R)
    if not 1e-300 < rho < 1e300:
        raise ValueError(f"ρ = q L^(2n+1) / R = {rho:.3g} is out of floating-point range")
    if process != "continuous" and rho > RANK_ONE_RHO_MAX:
        raise ValueError(f"ρ = q L^(2n+1) / R = {rho:.3g} > {RANK_ONE_RHO_MAX:g}: the "
                         f"{process} model's noise has rank one, and so far beyond the "
                         f"sample rate (bandwidth ≈ {rho ** (1 / (2 * n + 2)):.3g} / L) its "
                         f"Riccati equation is singular in double precision; lower q or use "
                         f"process: continuous")
    X, s, res = _scaled_solution(n, rho, process)
    if not res <= MAX_RESIDUAL:
        raise ValueError(f"q / R = {q / R:.3g} on an output of degree {n} (ρ = {rho:.3g}): "
                         f"the Riccati equation is solved only to a residual of {res:.2g} "
                         f"(> {MAX_RESIDUAL:g}); choose a q nearer the signal's bandwidth")
    Xp, k = _posterior(X)
    back = np.array([factorial(i) * s**i / L**i for i in range(n + 1)])  # x_i = back_i v_i
    return ChainGain(k * back, R * X * np.outer(back, back), R * Xp * np.outer(back, back),
                     res, rho, s, float(1.0 / (X[0, 0] + 1.0)))


def update_matrix(gains: list, L: float) -> np.ndarray:
    """in: per output a :class:`ChainGain` or a bare gain K_i (n_i + 1,), L.  out: G
    (N × N + q), N = Σ (n_i + 1), with ``s(k) = G @ [s(k−1), y(k)]`` for the carried state
    ``s = [ẑ (output-major), y⁽ⁿⁱ⁾ of each output]``: the current-estimate step
    ``x = (I − K e₀ᵀ) F x + K y`` of every output."""
    Ks = [np.asarray(getattr(g, "K", g), float) for g in gains]
    miss = [getattr(g, "miss", 1.0 - K[0]) for g, K in zip(gains, Ks, strict=True)]
    degrees = [len(K) - 1 for K in Ks]
    nz, q = sum(degrees), len(Ks)
    N = nz + q
    G = np.zeros((N, N + q))
    for i, (K, n, o) in enumerate(zip(Ks, degrees, offsets(tuple(degrees)), strict=True)):
        idx = np.array([o + j for j in range(n)] + [nz + i])
        F, _ = chain_model(n, L)
        Acl = F - np.outer(K, F[0])
        Acl[0] = miss[i] * F[0]
        G[np.ix_(idx, idx)] = Acl
        G[idx, N + i] = K
    return G


class ChainKalman:
    """in: y(k) (B, q).  out: z_hat (B, nz) = [x₀ … x_(n−1)] per output, d_hat (B, q) =
    x_n (the y⁽ⁿ⁾ estimate), a_hat = d_hat (:mod:`tdo_mj.parts.contracts`).

    ``gains``: per lane, per output the :class:`ChainGain` (or a bare gain K (n_i + 1,));
    each lane has its own update matrix, and one batched product advances them all.
    ``R`` (B, q) the measurement variance each lane's gain was designed for; ``residuals``
    (B, q) the DARE residual each gain achieved (:func:`dare_residual`).
    """

    needs_state = False
    input_aware = False
    x_hat = None

    def __init__(self, degrees: tuple[int, ...], L: float, gains: list[list],
                 R: np.ndarray | None = None):
        self.degrees = tuple(int(n) for n in degrees)
        self.q = q = len(self.degrees)
        self.L = float(L)
        self.lanes = B = len(gains)
        self.gains = gains
        Ks = [[np.asarray(getattr(g, "K", g), float) for g in lane] for lane in gains]
        for lane in Ks:
            if tuple(len(K) - 1 for K in lane) != self.degrees:
                raise ValueError(f"gains of lengths {[len(K) for K in lane]} do not fit "
                                 f"outputs of degrees {self.degrees}")
        self.R = None if R is None else np.asarray(R, float)
        self.residuals = np.array([[getattr(g, "residual", np.nan) for g in lane]
                                   for lane in gains])  # (B, q) the DARE residuals
        self._nz = nz = sum(self.degrees)
        self._N = N = nz + q
        self._G = np.stack([update_matrix(lane, self.L) for lane in gains])
        self._S = np.zeros((B, N + q))  # [s(k−1), y(k)]
        self._O = np.zeros((B, N))  # s(k) = [ẑ, y⁽ⁿ⁾]
        self._Sv, self._Ov = self._S[:, :, None], self._O[:, :, None]
        self.z_hat = self._O[:, :nz]  # views: written by the product itself
        self.d_hat = self._O[:, nz:]
        self.a_hat = self.d_hat
        self._y0 = offsets(self.degrees)
        self._1 = (self._G[0], self._S[0], self._O[0], self._S[0, :N], self._S[0, N:]) \
            if B == 1 else None

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """ẑ(0) = [y(0), 0, …], y⁽ⁿ⁾ = 0. ``x`` (the true state) is not used."""
        self._O[:] = 0.0
        self._O[:, self._y0] = np.reshape(y0, (self.lanes, self.q))
        self._S[:, :self._N] = self._O

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        """One predictor–corrector step on y(k); u(k−1) and x are not used."""
        if self._1 is not None:  # one lane: 1-D views, one matrix-vector product
            G0, S0, O0, s_state, s_y = self._1
            s_y[:] = y[0]
            np.dot(G0, S0, out=O0)
            s_state[:] = O0
            return
        S = self._S
        S[:, self._N:] = y
        np.matmul(self._G, self._Sv, out=self._Ov)
        S[:, :self._N] = self._O

    def get_state(self) -> np.ndarray:
        """out: (B, N) the carried state [ẑ, y⁽ⁿ⁾ per output] (for
        :mod:`tdo_mj.analysis.linearise`)."""
        return self._O.copy()

    def set_state(self, s: np.ndarray) -> None:
        self._O[:] = np.reshape(s, self._O.shape)
        self._S[:, :self._N] = self._O


# --- The scenario kind 'kalman' ----------------------------------------------------------

R_STD_RANGE = (1e-150, 1e150)  # r's range: R = r² a normal float, neither 0 nor inf


def _positive(name: str, lo: float = 0, hi: float | None = None):
    """out: a parser of ``name``: a number > 0 (in [lo, hi] when lo > 0) for every output,
    or a list of q of them."""
    kw = {"lo": lo, "lo_open": lo == 0, "hi": hi}

    def parse(v, path: str, where) -> float | list[float] | None:
        if v is None:
            return None
        if isinstance(v, list):
            return nums(v, path, length=where.q, **kw)
        return float(num(v, path, **kw))

    return parse


def _process(v, path: str, where) -> str:
    """out: v, one of :data:`PROCESSES` (kind parameters are checked by
    ``schema.check_value``, which knows no ``choice``)."""
    if v not in PROCESSES:
        raise UserError(f"{path}: expected one of {', '.join(PROCESSES)}, got {short(v)}")
    return v


def _per_output(v, q: int) -> list[float]:
    return [float(x) for x in v] if isinstance(v, list) else [float(v)] * q


def measurement_variance(params: dict, meas_std: np.ndarray | None, q: int) -> np.ndarray:
    """in: one lane's parameters, its ``ctx.meas_std`` row (q,) or None.  out: R (q,): the
    square of the ``r`` parameter (a standard deviation, rad, as the EKF's ``r`` and the
    sensor's ``noise_std``) if given, else meas_std², an exact sensor (0, or no sensor known)
    taken as ``MEAS_STD_FLOOR``² (docs/theory.md §12.4)."""
    if params.get("r") is not None:
        return np.array(_per_output(params["r"], q)) ** 2
    std = np.zeros(q) if meas_std is None else np.asarray(meas_std, float).reshape(q)
    return np.maximum(std, MEAS_STD_FLOOR) ** 2


def build(params: list[dict], ctx) -> ChainKalman:
    """in: one parameter dict per lane, the context.  out: the lanes' filter, each lane's
    gains from its q, process and measurement variance."""
    q, B = ctx.q, ctx.lanes
    gains, R = [], np.zeros((B, q))
    for b, p in enumerate(params):
        R[b] = measurement_variance(p, None if ctx.meas_std is None else ctx.meas_std[b], q)
        lane = []
        for i, (n, qi) in enumerate(zip(ctx.degrees, _per_output(p["q"], q), strict=True)):
            try:
                lane.append(chain_gain(n, ctx.L, qi, float(R[b, i]), p["process"]))
            except ValueError as e:
                raise UserError(f"observer.q (output {i}): {e}") from None
        gains.append(lane)
    return ChainKalman(ctx.degrees, ctx.L, gains, R)


def _label(p: dict) -> str:
    r = "" if p.get("r") is None else f", r = {p['r']}"
    return f"q = {p['q']}, {p['process']}{r}"


def _register() -> None:
    params = (
        Param("q", "process-noise spectral density of y⁽ⁿ⁺¹⁾ (the white noise driving the "
              "chain's top state), one for every output or one per output; the filter's "
              "bandwidth is about (q / (R L))^(1/(2n+2)) rad/s", type="custom",
              parse=_positive("q"), type_doc="number > 0 \\| q numbers > 0"),
        Param("r", "measurement-noise standard deviation per sample (rad; R = r², the "
              "EKF's `r` and the sensor's `noise_std` alike); default: the sensor's "
              "√(σ² + Δ²/12), an exact sensor taken as 1e-9 rad", type="custom",
              parse=_positive("r", *R_STD_RANGE), default=None,
              type_doc="number in [1e-150, 1e150] \\| q numbers in it",
              default_doc="the sensor's"),
        Param("process", "how the white noise enters the sampled model: `continuous` "
              "(exact, Van Loan), `held` (y⁽ⁿ⁺¹⁾ held over a sample) or `increment` (the "
              "sample's y⁽ⁿ⁾ increment; for n = 2 Kalata's α-β-γ filter)", type="custom",
              parse=_process, type_doc=" \\| ".join(f"`{p}`" for p in PROCESSES),
              choices=PROCESSES, default="continuous"),
    )
    register(Kind("observer", "kalman", "steady-state Kalman filter on the chain of n + 1 "
                  "integrators per output, white noise on y⁽ⁿ⁺¹⁾ (docs/theory.md §12.4)",
                  params, build, label=_label, tune=Tune("q", 1e-10, 1e25)))


_register()
