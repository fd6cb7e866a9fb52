"""Levant's arbitrary-order robust exact differentiator (RED), a sliding-mode differentiator
(docs/theory.md §12.1).

Per output of degree n, a differentiator of order n: states z_0 … z_n estimate y … y⁽ⁿ⁾
for signals whose y⁽ⁿ⁾ is Lipschitz with constant ``lipschitz`` (|y⁽ⁿ⁺¹⁾| ≤ L_f). The
continuous law (non-recursive form, Levant 2003/2005), with ⌊a⌉ᵖ = |a|ᵖ sign a and
σ = z_0 − y:

    ż_j = z_(j+1) − λ̃_(n−j) L_f^((j+1)/(n+1)) ⌊σ⌉^((n−j)/(n+1))      j = 0 … n−1
    ż_n = − λ̃_0 L_f sign σ

λ̃ from the recursive-form sequence λ = 1.1, 1.5, 2, 3, 5, 7, 10, 12, 14, 17, 20, 26, 32
(Levant & Livne, valid up to order 12) by λ̃_n = λ_n, λ̃_i = λ_i λ̃_(i+1)^(i/(i+1)),
λ̃_0 = λ_0 (:func:`gains`). Three discretisations at the control period τ:

- ``implicit`` (default): the implicit (backward) Euler step with the set-valued sign, solved
  exactly (one scalar monotone polynomial per output, :func:`solve_q`), and the output
  ``z = T x`` a fixed linear map of the state x (:func:`output_map`). Noise-free, its
  sliding set is reached in finite time and is invariant for every signal within the bound;
  there x_j = ∇ʲy/τʲ and z is the derivative vector of the polynomial through the last n + 1
  samples: exact on polynomials of degree ≤ n, no chattering.
- ``taylor``: explicit, Livne & Levant (2014): ``z(k+1) = e^(Aτ) z(k) − τ g(σ(k))``.
- ``euler``: explicit Euler, ``z(k+1) = (I + τA) z(k) − τ g(σ(k))``.

The explicit forms give z(k) from y(k−1) (as the TDO does); the implicit one uses y(k).
"""

from math import factorial

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import num, nums, short
from tdo_mj.parts.observers.base import offsets
from tdo_mj.parts.registry import Kind, Param, Tune, register

# Recursive-form λ_0 … λ_12 (Levant & Livne 2020, "Robust exact filtering differentiators",
# Eur. J. Control 55; the same sequence as Levant & Livne 2018): any order n ≤ 12.
LAMBDA = (1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0, 14.0, 17.0, 20.0, 26.0, 32.0)
MAX_ORDER = len(LAMBDA) - 1
DISCRETISATIONS = ("implicit", "taylor", "euler")
_NEWTON = 2  # Newton steps after the table: |ln Q(u) − ln R| ≤ 6e-14 for n ≤ 12 (measured)


def gains(n: int) -> np.ndarray:
    """in: the order n (1 … 12).  out: λ̃ (n+1,), the non-recursive form's gains: λ̃_i
    multiplies L_f^((n+1−i)/(n+1)) ⌊σ⌉^(i/(n+1)) in the equation of z_(n−i)."""
    if not 1 <= n <= MAX_ORDER:
        raise ValueError(f"order {n}: the RED gains are tabulated for 1 … {MAX_ORDER}")
    lt = np.zeros(n + 1)
    lt[n] = LAMBDA[n]
    for i in range(n - 1, 0, -1):
        lt[i] = LAMBDA[i] * lt[i + 1] ** (i / (i + 1))
    lt[0] = LAMBDA[0]
    return lt


def output_map(n: int, tau: float) -> np.ndarray:
    """out: T (n+1 × n+1) with ``T @ [∇⁰y, ∇y/τ, …, ∇ⁿy/τⁿ] = [p(t_k), ṗ(t_k), …, p⁽ⁿ⁾]``,
    p the polynomial through the last n + 1 samples (Newton's backward form:
    p(t_k + sτ) = Σ_j C(s + j − 1, j) ∇ʲy). Upper triangular, unit diagonal."""
    T = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        c = np.array([1.0])  # C(s + j − 1, j) = s (s + 1) … (s + j − 1) / j!, low powers first
        for m in range(j):
            c = np.convolve(c, [float(m), 1.0])
        c = c / factorial(j)
        for i in range(min(j, n) + 1):
            T[i, j] = factorial(i) * c[i] * tau ** (j - i)
    return T


def taylor_matrix(n: int, tau: float) -> np.ndarray:
    """out: e^(Aτ) for the chain of n + 1 integrators: entries τᵐ⁻ʲ/(m − j)!."""
    return np.array([[tau ** (m - j) / factorial(m - j) if m >= j else 0.0
                      for m in range(n + 1)] for j in range(n + 1)])


def backward_matrix(n: int, tau: float) -> np.ndarray:
    """out: (I − τA)⁻¹ for the chain of n + 1 integrators: entries τᵐ⁻ʲ (m ≥ j)."""
    return np.array([[tau ** (m - j) if m >= j else 0.0 for m in range(n + 1)]
                     for j in range(n + 1)])


class _Roots:
    """Solves Q(u) = u^(n+1) + Σ_(i=1..n) λ̃_i uⁱ = R for u > 0 (R > 0), elementwise: a
    table of ln Q on a grid of ln u (step 0.01) covering ln R ∈ [−700, 690] (beyond, the
    ends) inverted by linear interpolation, then Newton steps. Q is increasing and
    convex for u ≥ 0, so the root is unique."""

    def __init__(self, n: int):
        lt = gains(n)
        self.c = np.concatenate([lt[1:], [1.0]])  # coefficients of u¹ … u^(n+1)
        self.pw = np.arange(1.0, n + 2)
        self.cc = np.stack([self.c, self.pw * self.c], 1)  # Q and u·Q′ in one product
        x = np.arange(np.floor((-700.0 - np.log(lt[1])) * 100), np.ceil(690.0 / (n + 1) * 100)
                      + 1) * 0.01
        t = x[:, None] * self.pw + np.log(self.c)
        top = t.max(1)
        self.lnq = top + np.log(np.exp(t - top[:, None]).sum(1))
        self.x = x

    def __call__(self, R: np.ndarray) -> np.ndarray:
        u = np.exp(np.interp(np.log(R), self.lnq, self.x))
        for _ in range(_NEWTON):
            Q = np.power(u[..., None], self.pw) @ self.cc  # (…, 2): Q(u), u Q′(u)
            u = u * (1.0 - Q[..., 0] / Q[..., 1] * (1.0 - R / Q[..., 0]))  # u − (Q − R)/Q′
        return u


def solve_q(n: int, R: np.ndarray) -> np.ndarray:
    """in: order n, R > 0 (any shape).  out: the u > 0 with Q(u) = R (see :class:`_Roots`)."""
    return _roots(n)(np.asarray(R, float))


_ROOTS: dict[int, _Roots] = {}


def _roots(n: int) -> _Roots:
    if n not in _ROOTS:
        _ROOTS[n] = _Roots(n)
    return _ROOTS[n]


class RobustExactDifferentiator:
    """in: y(k) (B, q)  out: z_hat (B, nz) — per output z_0 … z_(n−1); d_hat (B, q) = z_n,
    the estimate of y⁽ⁿ⁾; a_hat = d_hat (model-free) (:mod:`tdo_mj.parts.contracts`;
    docs/theory.md §12.1).

    ``lipschitz`` (B, q) or (q,): the bound L_f of |y⁽ⁿ⁺¹⁾| per lane and output;
    ``discretisation``: ``implicit`` | ``taylor`` | ``euler``. The carried state
    (:meth:`get_state`) is x (implicit; z = T x) or [z, y(k−1)] (explicit), (B, q·(n+1)
    [+ q]), each output padded to the largest degree.
    """

    needs_state = False
    input_aware = False
    x_hat = None

    def __init__(self, degrees: tuple[int, ...], tau: float, lipschitz, lanes: int = 1,
                 discretisation: str = "implicit"):
        if discretisation not in DISCRETISATIONS:
            raise ValueError(f"discretisation: expected one of {DISCRETISATIONS}, "
                             f"got {discretisation!r}")
        self.degrees = tuple(int(n) for n in degrees)
        if min(self.degrees) < 1 or max(self.degrees) > MAX_ORDER:
            raise ValueError(f"degrees {self.degrees}: the RED supports 1 … {MAX_ORDER}")
        self.q = q = len(self.degrees)
        self.tau = tau = float(tau)
        self.lanes = B = int(lanes)
        self.discretisation = discretisation
        self.implicit = discretisation == "implicit"
        Lf = np.broadcast_to(np.asarray(lipschitz, float), (B, q)).copy()
        if not np.all(Lf > 0) or not np.all(np.isfinite(Lf)):
            raise ValueError(f"lipschitz: must be finite and > 0, got {Lf.tolist()}")
        self.lipschitz = Lf
        self.N = N = max(self.degrees) + 1
        self._build_matrices()
        self._build_gains(Lf)
        self._x = np.zeros((B, q, N))  # implicit: x; explicit: z
        self._y = np.zeros((B, q))  # explicit: y(k−1)
        self._w = np.zeros((B, q, N, 1))
        self._v = np.zeros((B, q, N, 1))
        self._mv = np.zeros((B, q, N, 1))
        self._z = np.zeros((B, q, N, 1)) if self.implicit else self._x[..., None]
        zf = self._z.reshape(B, q * N)
        self._zf = zf
        self.z_hat = np.zeros((B, sum(self.degrees)))
        self.d_hat = np.zeros((B, q))
        self.a_hat = self.d_hat
        self._i_z = np.concatenate([i * N + np.arange(n) for i, n in enumerate(self.degrees)])
        self._i_d = np.array([i * N + n for i, n in enumerate(self.degrees)], dtype=np.intp)
        self._z0 = offsets(self.degrees)
        groups: dict[int, list[int]] = {}
        for i, n in enumerate(self.degrees):
            groups.setdefault(n, []).append(i)
        self._groups = [(_roots(n), None if len(groups) == 1 else np.array(c))
                        for n, c in groups.items()] if self.implicit else []

    # --- construction -----------------------------------------------------------------------

    def _embed(self, f) -> np.ndarray:
        """out: (q, N, N) per output the (n+1)-block f(n, τ), identity on the padding."""
        out = np.tile(np.eye(self.N), (self.q, 1, 1))
        for i, n in enumerate(self.degrees):
            out[i, :n + 1, :n + 1] = f(n, self.tau)
        return out

    def _build_matrices(self) -> None:
        if self.implicit:
            self._M = self._embed(backward_matrix)
            self._T = self._embed(output_map)
        elif self.discretisation == "taylor":
            self._M = self._embed(taylor_matrix)
        else:
            self._M = self._embed(lambda n, t: np.eye(n + 1) + t * np.eye(n + 1, k=1))

    def _build_gains(self, Lf: np.ndarray) -> None:
        """The per-(lane, output, state) constants of the injection (docs/theory.md §12.1)."""
        B, q, N, tau = self.lanes, self.q, self.N, self.tau
        self._C = np.zeros((B, q, N))  # implicit: τ g_j = C_j ⌊…⌉ u^(n−j); explicit: K_j
        self._E = np.zeros((q, N))  # exponents: implicit of u, explicit of |σ|
        self._inv_lam = np.zeros((B, q))  # 1 / (L_f τ^(n+1))
        for i, n in enumerate(self.degrees):
            lt = gains(n)
            lam = Lf[:, i] * tau ** (n + 1)
            self._inv_lam[:, i] = 1.0 / lam
            for j in range(n + 1):
                if self.implicit:
                    self._C[:, i, j] = lt[n - j] * lam / tau ** j
                    self._E[i, j] = n - j
                else:
                    self._C[:, i, j] = tau * lt[n - j] * Lf[:, i] ** ((j + 1) / (n + 1))
                    self._E[i, j] = (n - j) / (n + 1)
        self._dead = LAMBDA[0]  # the sliding set: |s| ≤ λ̃_0 L_f τ^(n+1)
        self._C_top = self._C * (self._E == 0)  # u⁰ = 1: the sign term's (and padding's)

    @property
    def smooth_within(self) -> float:
        """out: the smallest sliding-set width λ̃_0 L_f τ^(n+1) over the outputs — a loop
        Jacobian's difference steps stay below it (docs/theory.md §14)."""
        n = np.array(self.degrees, float)
        return float(np.min(self._dead * self.lipschitz * self.tau ** (n + 1)))

    # --- the contract ----------------------------------------------------------------------

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """From y(0): z = [y(0), 0, …] (the implicit state x too: T's first column is e_0)."""
        self._x[:] = 0.0
        self._x[:, :, 0] = y0
        self._y[:] = y0
        if self.implicit:
            np.matmul(self._T, self._x[..., None], out=self._z)
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (B, m) — implicit: x (q·N); explicit: [z (q·N), y(k−1) (q)]."""
        s = self._x.reshape(self.lanes, -1)
        return s.copy() if self.implicit else np.concatenate([s, self._y], axis=1)

    def set_state(self, s: np.ndarray) -> None:
        s = np.asarray(s, float)
        m = self.q * self.N
        self._x[:] = s[:, :m].reshape(self._x.shape)
        if self.implicit:
            np.matmul(self._T, self._x[..., None], out=self._z)
        else:
            self._y[:] = s[:, m:]

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        if self.implicit:
            self._step_implicit(np.asarray(y, float))
        else:
            self._step_explicit(np.asarray(y, float))
        self._emit()

    # --- the steps -------------------------------------------------------------------------

    def _step_explicit(self, y: np.ndarray) -> None:
        """z(k) = Φ z(k−1) − τ g(z_0(k−1) − y(k−1)); then y(k) is kept for the next."""
        z, w, v = self._x, self._w, self._v[..., 0]
        sig = z[:, :, 0] - self._y
        np.power(np.abs(sig)[..., None], self._E, out=v)
        v *= self._C
        v *= np.sign(sig)[..., None]
        np.matmul(self._M, z[..., None], out=w)
        np.subtract(w[..., 0], v, out=z)
        self._y[:] = y

    def _step_implicit(self, y: np.ndarray) -> None:
        """x(k) = M (x(k−1) − τ g(σ(k))), σ(k) = x_0(k) − y(k), solved exactly; z = T x."""
        x, w, v = self._x, self._w, self._v
        np.matmul(self._M, x[..., None], out=w)
        s = w[:, :, 0, 0] - y  # the prediction error (σ if there were no injection)
        R = np.abs(s)
        R *= self._inv_lam
        R -= self._dead
        inside = R <= 0.0  # on the sliding set: σ = 0, the sign's value s/(λ̃_0 L_f τ^(n+1))
        vv = v[..., 0]
        if inside.all():  # the common noise-free case: only the top state is corrected
            m = s * self._inv_lam
            m /= self._dead
            np.multiply(self._C_top, m[..., None], out=vv)
        else:
            u = np.empty_like(R)
            Rs = np.where(inside, 1.0, R)
            for roots, cols in self._groups:
                if cols is None:
                    u[:] = roots(Rs)
                else:
                    u[:, cols] = roots(Rs[:, cols])
            np.copyto(u, 0.0, where=inside)
            m = np.where(inside, s * self._inv_lam / self._dead, np.sign(s))
            np.power(u[..., None], self._E, out=vv)
            vv *= self._C
            vv *= m[..., None]
        np.matmul(self._M, v, out=self._mv)
        np.subtract(w[..., 0], self._mv[..., 0], out=x)
        np.matmul(self._T, x[..., None], out=self._z)

    def _emit(self) -> None:
        self._zf.take(self._i_z, axis=1, out=self.z_hat)
        self._zf.take(self._i_d, axis=1, out=self.d_hat)


# --- The scenario kind 'red' -------------------------------------------------------------------

def parse_lipschitz(v, path: str, where) -> list[float]:
    """in: a number > 0 (every output) or a list of q numbers > 0.  out: q floats."""
    if isinstance(v, list):
        return nums(v, path, length=where.q, lo=0.0, lo_open=True)
    return [float(num(v, path, lo=0.0, lo_open=True))] * where.q


def parse_discretisation(v, path: str, where) -> str:
    """in: one of :data:`DISCRETISATIONS`.  out: it (a ``choice`` parameter, checked here:
    the registry's parameter reader takes no ``choice`` type)."""
    if v not in DISCRETISATIONS:
        raise UserError(f"{path}: expected one of {', '.join(DISCRETISATIONS)}, got {short(v)}")
    return v


def _build(params: list[dict], ctx) -> RobustExactDifferentiator:
    Lf = np.array([p["lipschitz"] for p in params], float)
    return RobustExactDifferentiator(ctx.degrees, ctx.L, Lf, ctx.lanes,
                                     params[0]["discretisation"])


def _register() -> None:
    lip = Param("lipschitz", "L_f, the bound of |y⁽ⁿ⁺¹⁾| (the Lipschitz constant of the "
                "highest derivative): one number for every output, or one per output",
                type="custom", parse=parse_lipschitz, type_doc="number > 0 \\| q numbers > 0")
    disc = Param("discretisation", "`implicit` (exact on polynomials of degree ≤ n, no "
                 "chattering), `taylor` (explicit, Livne & Levant 2014) or `euler` "
                 "(explicit Euler)", type="custom", parse=parse_discretisation,
                 default="implicit", choices=DISCRETISATIONS,
                 type_doc=" \\| ".join(f"`{c}`" for c in DISCRETISATIONS))
    register(Kind("observer", "red", "Levant's robust exact (sliding-mode) differentiator of "
                  f"order n per output, n ≤ {MAX_ORDER} (docs/theory.md §12.1)", (lip, disc),
                  _build, label=lambda p: f"L_f {p['lipschitz']}, {p['discretisation']}",
                  batch_key=lambda p: (p["discretisation"],),
                  for_robot=lambda r: max(r.degrees) <= MAX_ORDER,
                  needs=f"outputs of relative degree ≤ {MAX_ORDER}",
                  tune=Tune("lipschitz", 1.0, 1.0e16)))


_register()
