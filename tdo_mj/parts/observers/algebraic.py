"""Algebraic differentiators (Mboup, Join & Fliess 2009; Kiltz & Rudolph 2013) in their
discrete least-squares form, with the Savitzky–Golay differentiator as the case
α = β = 0 (docs/theory.md §12.5).

Over the last W samples y(k−m), m = 0 … W−1 (age m L), fit the polynomial p of degree N
that minimises ``Σ_m w_m (y(k−m) − p(−m L))²`` with the Jacobi weight
``w_m = τ_m^α (1 − τ_m)^β``, ``τ_m = (m + ½)/W`` (the sample's age as a fraction of the
window: α > 0 discounts the newest samples, β > 0 the oldest); then
``ẑ_(j+1) = p⁽ʲ⁾(−δL)`` (j = 0 … n−1) and ``d_hat = p⁽ⁿ⁾(−δL)``, δ the delay in samples.
Every estimate is a fixed linear combination of the window, so the filter is an FIR:
one (W × n+1) weight matrix per lane, built once, and one matrix product per tick.

Exact for polynomials of degree ≤ N, for every derivative and every δ. The weights come
from a QR factorisation of the √w-scaled Chebyshev–Vandermonde matrix on the window
mapped to [−1, 1], never from inverting a monomial Vandermonde or normal equations.
"""

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as cheb

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import num, short
from tdo_mj.parts.registry import Kind, Param, Tune, register

MAX_DEGREE = 20
MAX_WINDOW = 5000


@dataclass(frozen=True)
class Design:
    """One lane's differentiator: window W (samples), degree N, Jacobi α, β, delay δ
    (samples from the newest sample back; δ = 0 is the window's end)."""

    window: int
    degree: int
    alpha: float = 0.0
    beta: float = 0.0
    delay: float = 0.0


def abscissa(W: int) -> tuple[np.ndarray, np.ndarray]:
    """in: window W ≥ 2.  out: (x, τ) per sample age m = 0 … W−1: x = 1 − 2m/(W−1) on
    [−1, 1] (newest at +1), τ = (m + ½)/W the midpoint age fraction the weight is read at."""
    m = np.arange(W, dtype=float)
    return 1.0 - 2.0 * m / (W - 1), (m + 0.5) / W


def jacobi_weight(tau: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """in: age fractions τ ∈ (0, 1), exponents α, β > −1.  out: w = τ^α (1 − τ)^β."""
    return tau**alpha * (1.0 - tau) ** beta


def _projector(d: Design) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """out: (x, R, P): the window abscissa, R of the QR of √w·T(x) and
    ``P = R⁻¹ Qᵀ diag(√w)`` (N+1 × W), which maps the window (age order) to the fit's
    Chebyshev coefficients."""
    x, tau = abscissa(d.window)
    sw = np.sqrt(jacobi_weight(tau, d.alpha, d.beta))
    Q, R = np.linalg.qr(sw[:, None] * cheb.chebvander(x, d.degree))
    return x, R, np.linalg.solve(R, (Q * sw[:, None]).T)


def derivative_rows(N: int, xs: float, orders: int) -> np.ndarray:
    """out: D (orders+1 × N+1), ``D[j, k] = T_k⁽ʲ⁾(xs)`` (derivatives in x)."""
    D = np.zeros((orders + 1, N + 1))
    for k in range(N + 1):
        e = np.zeros(N + 1)
        e[k] = 1.0
        for j in range(orders + 1):
            D[j, k] = cheb.chebval(xs, cheb.chebder(e, j)) if j <= k else 0.0
    return D


def weights(d: Design, L: float, orders: int) -> np.ndarray:
    """in: a design, the sample period L, the highest derivative wanted (≤ N).
    out: G (orders+1 × W): ``G[j] @ [y(k), y(k−1), …, y(k−W+1)] = p⁽ʲ⁾(t_k − δL)``."""
    _, _, P = _projector(d)
    xs = 1.0 - 2.0 * d.delay / (d.window - 1)
    scale = (2.0 / ((d.window - 1) * L)) ** np.arange(orders + 1)  # (dx/dt)^j
    return scale[:, None] * (derivative_rows(d.degree, xs, orders) @ P)


def exact_delay(d: Design, n: int) -> float:
    """in: a design (its delay ignored), the derivative order n ≤ N.  out: the delay δ*
    (samples) at which ``p⁽ⁿ⁾`` is exact for polynomials of degree N+1 too: the root of
    ``π_(N+1)⁽ⁿ⁾`` nearest the window's end, π_(N+1) the monic polynomial orthogonal to
    degrees ≤ N in the window's weighted inner product (y − p = π_(N+1) for a monic y of
    degree N+1; docs/theory.md §12.5)."""
    x, _, P = _projector(d)
    pi = -(P @ cheb.chebvander(x, d.degree + 1)[:, -1])  # −(fit of T_(N+1))
    pi = np.append(pi, 1.0)  # T_(N+1) − its fit, in Chebyshev coefficients
    r = cheb.chebroots(cheb.chebder(pi, n))
    r = r[np.abs(r.imag) < 1e-9].real
    r = r[(r > -1 - 1e-9) & (r < 1 + 1e-9)]
    return float((1.0 - r.max()) * (d.window - 1) / 2)


def noise_gains(d: Design, L: float, orders: int) -> np.ndarray:
    """out: (orders+1,) ‖G[j]‖₂: the std of derivative j's estimate per unit std of white
    measurement noise (it scales as W^(−j−½) L^(−j), docs/theory.md §12.5)."""
    return np.linalg.norm(weights(d, L, orders), axis=1)


class AlgebraicDifferentiator:
    """in: y(k) (B, q)  out: z_hat (B, nz) = [p, p′, …, p⁽ⁿ⁻¹⁾] at t − δL per output (p the
    window's weighted least-squares polynomial: its value, not the raw sample), d_hat =
    p⁽ⁿ⁾(t − δL), a_hat = d_hat (:mod:`tdo_mj.parts.contracts`; docs/theory.md §12.5).

    ``designs``: one :class:`Design` per lane, all with the same window and degree (the
    arrays' shapes); α, β, δ may differ. Before W samples have arrived the window is padded
    with y(0) (derivatives start at 0). State: the last W−1 samples per output.
    """

    needs_state = False
    input_aware = False
    x_hat = None

    def __init__(self, degrees: tuple[int, ...], L: float, designs: list[Design]):
        self.degrees = tuple(int(n) for n in degrees)
        self.q = q = len(self.degrees)
        self.lanes = B = len(designs)
        self.W = W = designs[0].window
        nmax = max(self.degrees)
        if any((d.window, d.degree) != (W, designs[0].degree) for d in designs):
            raise ValueError("lanes of one differentiator share window and degree")
        if designs[0].degree < nmax or W < designs[0].degree + 1:
            raise ValueError(f"need degree ≥ n = {nmax} and window ≥ degree + 1")
        # weights, oldest sample first (the buffer's order): (B, W, nmax+1)
        G = np.stack([weights(d, L, nmax)[:, ::-1].T for d in designs])
        shared = all(d == designs[0] for d in designs)
        self._G = np.ascontiguousarray(G[:1] if shared else G)  # (1 | B, W, nmax+1)
        self._buf = np.zeros((B, q, 2 * W))  # both halves equal: a ring read as one slice
        self._slots = [self._buf[:, :, h::W] for h in range(W)]  # slots h and h + W
        self._windows = [self._buf[:, :, h + 1:h + 1 + W] for h in range(W)]
        self._head = W - 1
        self._out = np.zeros((B, q, nmax + 1))
        self.z_hat = np.zeros((B, sum(self.degrees)))
        self.d_hat = np.zeros((B, q))
        self.a_hat = self.d_hat
        self._uniform = len(set(self.degrees)) == 1  # then z_hat is (B, q, n) in place
        self._z3 = self.z_hat.reshape(B, q, nmax) if self._uniform else None
        idx_z, idx_d = [], []
        for i, n in enumerate(self.degrees):
            idx_z += [i * (nmax + 1) + j for j in range(n)]
            idx_d.append(i * (nmax + 1) + n)
        self._i_z = np.array(idx_z, dtype=np.intp)
        self._i_d = np.array(idx_d, dtype=np.intp)

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """in: y(0) (B, q).  The whole window set to y(0); emits z_hat = [y(0), 0, …]."""
        self._buf[:] = np.reshape(y0, (self.lanes, self.q, 1))
        self._head = self.W - 1
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (B, q·(W−1)) the samples kept for the next tick, per output, oldest first:
        y(k−W+2) … y(k)."""
        h = self._head
        return self._buf[:, :, h + 2:h + 1 + self.W].reshape(self.lanes, -1).copy()

    def set_state(self, s: np.ndarray) -> None:
        """in: (B, q·(W−1)) as :meth:`get_state` gives it.  The next update continues from
        those samples (z_hat is not re-emitted)."""
        W = self.W
        s = np.asarray(s, float).reshape(self.lanes, self.q, W - 1)
        self._buf[:, :, 1:W] = s  # slots 0 and W are written by the next update first
        self._buf[:, :, W + 1:] = s
        self._head = W - 1

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        """in: y(k) (B, q), u(k−1) (unused).  out: z_hat, d_hat from the new window."""
        h = self._head = (self._head + 1) % self.W
        self._slots[h][...] = np.asarray(y)[..., None]
        self._emit()

    def _emit(self) -> None:
        # one (q × W)(W × n+1) product per lane, the same call for B = 1 and B lanes: a
        # lane's arithmetic is its single run's, to the bit
        out = self._out
        np.matmul(self._windows[self._head], self._G, out=out)
        if self._uniform:
            n = self.degrees[0]
            self._z3[...] = out[:, :, :n]
            self.d_hat[...] = out[:, :, n]
        else:
            flat = out.reshape(self.lanes, -1)
            flat.take(self._i_z, axis=1, out=self.z_hat)
            flat.take(self._i_d, axis=1, out=self.d_hat)


# --- the scenario kind -------------------------------------------------------------------

def _parse_delay(v, path: str, where) -> float | str:
    if v == "exact":
        return v
    if isinstance(v, str):
        raise UserError(f"{path}: expected a number of samples ≥ 0 or exact, got {short(v)}")
    return float(num(v, path, lo=0))


def _check(p: dict, path: str, where) -> dict:
    """in: one lane's parameters.  out: them with the defaults filled (degree n, window
    2 (degree + 1)); UserError unless degree ≥ n, window ≥ degree + 1, delay ≤ window − 1."""
    n = max(where.robot.degrees)
    N = n if p["degree"] is None else p["degree"]
    W = 2 * (N + 1) if p["window"] is None else p["window"]
    if N < n:
        raise UserError(f"{path}.degree: must be ≥ n = {n} (the derivative y⁽ⁿ⁾ is needed), "
                        f"got {N}")
    if W < N + 1:
        raise UserError(f"{path}.window: must be ≥ degree + 1 = {N + 1} samples, got {W}")
    if p["delay"] != "exact" and p["delay"] > W - 1:
        raise UserError(f"{path}.delay: must be ≤ window − 1 = {W - 1} samples, got "
                        f"{p['delay']:g}")
    return {**p, "degree": N, "window": W}


def design_of(p: dict, n: int) -> Design:
    """in: one lane's checked parameters, the highest derivative n.  out: its Design
    (``delay: exact`` resolved to δ* of :func:`exact_delay`)."""
    d = Design(int(p["window"]), int(p["degree"]), float(p["alpha"]), float(p["beta"]), 0.0)
    delay = exact_delay(d, n) if p["delay"] == "exact" else float(p["delay"])
    return Design(d.window, d.degree, d.alpha, d.beta, delay)


def _build(params: list[dict], ctx) -> AlgebraicDifferentiator:
    n = max(ctx.degrees)
    return AlgebraicDifferentiator(ctx.degrees, ctx.L, [design_of(p, n) for p in params])


def _label(p: dict) -> str:
    return (f"W={p['window']} N={p['degree']} α={p['alpha']:g} β={p['beta']:g} "
            f"δ={p['delay']}")


def _register() -> None:
    params = (
        Param("window", "window length W in control periods (samples); W ≥ degree + 1 "
              "(W = degree + 1: interpolation, the top derivative is the backward difference)",
              type="integer", default=None, lo=2, hi=MAX_WINDOW,
              default_doc="`2 (degree + 1)`"),
        Param("degree", "degree N of the window's least-squares polynomial, N ≥ n (N = n: the "
              "minimal estimator, least noise; exact for degree ≤ N)", type="integer",
              default=None, lo=1, hi=MAX_DEGREE, default_doc="n"),
        Param("alpha", "Jacobi weight exponent at the window's newest end, w = τ^α (1 − τ)^β "
              "(τ the age fraction; 0 with beta 0: Savitzky–Golay)", default=0.0, lo=-1,
              lo_open=True, hi=100),
        Param("beta", "Jacobi weight exponent at the window's oldest end", default=0.0, lo=-1,
              lo_open=True, hi=100),
        Param("delay", "evaluation point δ in samples back from the newest (0: no lag, most "
              "noise), or `exact`: the δ at which y⁽ⁿ⁾ is also exact for degree N + 1",
              type="custom", parse=_parse_delay, default=0.0,
              type_doc="number ≥ 0 \\| exact"),
    )
    register(Kind("observer", "algebraic", "algebraic (Jacobi-weighted least-squares) "
                  "differentiator on a sliding window; Savitzky–Golay for α = β = 0 "
                  "(docs/theory.md §12.5)", params, _build, check=_check,
                  label=_label, batch_key=lambda p: (p["window"], p["degree"]),
                  tune=Tune("window", 3, 500, integer=True)))


_register()
