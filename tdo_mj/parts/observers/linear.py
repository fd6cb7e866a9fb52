"""Linear observers of an integrator chain, sampled: the shared core of the extended state
observer (kinds ``eso``, ``eso-ia``; docs/theory.md §12.2) and of the high-gain observer
(kind ``hgo``, :mod:`tdo_mj.parts.observers.hgo`; docs/theory.md §12.3).

Per output of degree n the observer models a chain of N integrators (N = n + 1 for the
ESO, whose last state is the "total disturbance"; N = n for the HGO) and places the N
error poles of its discrete form where the continuous poles λ_1 … λ_N put them:

- ``current`` (default): the chain's exact (zero-order-hold) transition, corrected with
  y(k) in the same update (the *current estimator*), with gains M such that the error
  matrix (I − M C) Φ has characteristic polynomial Π (z − exp(λ_i L)).
- ``euler``: the forward-Euler sampling of the continuous observer, corrected with
  y(k − 1) (the form most ADRC code uses); its error poles are 1 + λ_i L.

The design is done in the time-scaled coordinates w_j = L^j z_j, where the chain's
transition is the Pascal matrix T_ij = 1/(j − i)! whatever L is, and the gains are a
fixed rational basis times the coefficients of Π (x + δ_i) in x = z − 1, δ_i = 1 − e^(λ_i L),
evaluated in exact rationals and rounded once: no term of size ω^N is formed, and the gains
are correct to the last bit for n = 8 and ω L up to 3 (docs/theory.md §12.2). Each update
first forms the innovation by one exact subtraction, so the large gains multiply only small
numbers (the increment form, §12.2).
"""

from collections.abc import Callable, Sequence
from fractions import Fraction
from functools import cache
from math import factorial

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import num, nums, short
from tdo_mj.parts.observers.base import offsets
from tdo_mj.parts.poles import geometric, spread_param
from tdo_mj.parts.registry import Kind, Param, Tune, register

FORMS = ("current", "euler")


# --- The design, in the time-scaled coordinates w_j = L^j z_j -----------------------------

def _solve_exact(A: list[list[Fraction]], b: list[Fraction]) -> list[Fraction]:
    """out: x with A x = b, by Gauss–Jordan elimination in exact rational arithmetic."""
    n = len(A)
    M = [[*row, b[i]] for i, row in enumerate(A)]
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [a - f * m for a, m in zip(M[r], M[c], strict=True)]
    return [M[i][n] / M[i][i] for i in range(n)]


@cache
def current_basis(N: int) -> tuple[tuple[Fraction, ...], ...]:
    """in: the chain length N.  out: H (N × N, exact, row-major): column k = (T − I)^k g with
    g = O⁻¹ e_N and O the rows e_1ᵀ T^r, r = 1 … N — Ackermann's formula for the pair
    (T, e_1ᵀ T). The current estimator's gains are ``M_w = H γ`` with γ_k the coefficients
    of its error polynomial in x = z − 1 (docs/theory.md §12.2); (T − I)^N g = 0 (T − I is
    nilpotent), so γ_N = 1 needs no column."""
    T = _pascal_exact(N)
    O = [[Fraction(r**j, factorial(j)) for j in range(N)] for r in range(1, N + 1)]
    v = _solve_exact(O, [Fraction(0)] * (N - 1) + [Fraction(1)])
    cols = []
    for _ in range(N):
        cols.append(v)
        v = [sum(T[i][j] * v[j] for j in range(i + 1, N)) for i in range(N)]
    return tuple(tuple(c[j] for c in cols) for j in range(N))


def _pascal_exact(N: int) -> list[list[Fraction]]:
    """out: T (N × N), T_ij = 1/(j − i)! for j ≥ i — the chain's transition over one period
    in w_j = L^j z_j (the exponential of the shift matrix), whatever L is."""
    return [[Fraction(1, factorial(j - i)) if j >= i else Fraction(0) for j in range(N)]
            for i in range(N)]


def pascal(N: int) -> np.ndarray:
    """out: T (N × N) of :func:`_pascal_exact`, as floats."""
    return np.array(_pascal_exact(N), float)


def _factors(poles: Sequence[complex], L: float, form: str) -> list[list[Fraction]]:
    """in: N continuous poles λ (real, or conjugate pairs), L, the form.  out: the discrete
    error polynomial's monic factors in x = z − 1 (coefficients lowest power first, each a
    float made exact): a real pole gives x + δ, a pair x² + 2 Re δ x + |δ|², with
    δ = 1 − e^(λL) (``current``, by expm1: no cancellation for small λL) or −λL (``euler``)."""
    lam = [complex(p) for p in poles]
    up = [p for p in lam if p.imag > 0]
    if len(up) != sum(p.imag < 0 for p in lam):
        raise ValueError(f"poles must be real or conjugate pairs, got {poles}")
    out = []
    for p in [p for p in lam if p.imag == 0] + up:
        a, b = p.real * L, p.imag * L
        if form == "current":
            re = -(np.expm1(a) * np.cos(b) - 2.0 * np.sin(b / 2) ** 2)
            im = -np.exp(a) * np.sin(b)
        else:
            re, im = -a, -b
        out.append([Fraction(float(re)), Fraction(1)] if b == 0 else
                   [Fraction(float(re * re + im * im)), Fraction(float(2 * re)), Fraction(1)])
    return out


def error_poly(poles: Sequence[complex], L: float, form: str) -> list[Fraction]:
    """out: γ (N,) — the discrete error polynomial x^N + Σ_k γ_k x^k in x = z − 1, the exact
    product of :func:`_factors` (its roots: x = −δ_i, i.e. z = e^(λ_i L) or 1 + λ_i L)."""
    c = [Fraction(1)]
    for f in _factors(poles, L, form):
        out = [Fraction(0)] * (len(c) + len(f) - 1)
        for i, ci in enumerate(c):
            for j, fj in enumerate(f):
                out[i + j] += ci * fj
        c = out
    return c[:-1]


def scaled_gains(poles: Sequence[complex], L: float, form: str) -> list[Fraction]:
    """in: N continuous poles, L, the form.  out: M_w (N, exact), the correction gains in
    w_j = L^j z_j (the physical gains are M_w,j / L^j): the discrete error poles are
    e^(λ_i L) (``current``: M_w = H γ, :func:`current_basis`) or 1 + λ_i L (``euler``: the
    continuous gains l_j times L^(j+1), which is γ_(N−1−j))."""
    g = error_poly(poles, L, form)
    if form == "current":
        return [sum(h * gk for h, gk in zip(row, g, strict=True))
                for row in current_basis(len(g))]
    return g[::-1]


def error_matrix(poles: Sequence[complex], L: float, form: str = "current") -> np.ndarray:
    """in: N continuous error poles, L, the form.  out: the observer's error transition
    (I − M_w e₁ᵀ) T over one period in w_j = L^j z_j (:func:`scaled_gains`, :func:`pascal`);
    its eigenvalues are the discrete error poles."""
    N = len(poles)
    M = np.array([float(x) for x in scaled_gains(tuple(poles), L, form)])
    return (np.eye(N) - np.outer(M, np.eye(N)[0])) @ pascal(N)


@cache
def block(n: int, N: int, poles: tuple[complex, ...], L: float, form: str,
          with_input: bool, d: str | None) -> np.ndarray:
    """One output's update in w coordinates, in increment form (exact rationals, rounded once).

    in: degree n, chain length N (n + 1: extended, n), N poles, L, form, whether b̄u
    enters (into the derivative of state n − 1), which d row to add: None, ``"top"`` (the
    increment of state n − 1 over L) or ``"total"`` (the extended state plus b̄u).
    out: G ((N + (d is not None)) × (N + 2), read-only) with
    ``[w(k) − w(k−1); L^n d] = G @ [w(k−1), e, L^n b̄u(k−1)]``, where the innovation
    e = y(k) − w_1(k−1) (``current``) or y(k−1) − w_1(k−1) (``euler``) is formed first, by
    one subtraction of nearby numbers (exact): the large gains then multiply only small
    quantities. ``current``: w(k) = (I − M e1ᵀ)(T w + g L^n b̄u) + M y(k), i.e. the increment
    (I − M e1ᵀ)((T − I) w + g L^n b̄u) + M e; ``euler``: S w + e_n L^n b̄u + M e."""
    M = scaled_gains(poles, L, form)
    T, zero = _pascal_exact(N), Fraction(0)
    G = [[zero] * (N + 2) for _ in range(N + int(d is not None))]
    if form == "current":
        gin = [Fraction(1, factorial(n - i)) if i < n else zero for i in range(N)]
        for i in range(N):
            for j in range(N):  # (I − M e1ᵀ)(T − I): row i of T − I, minus M_i × row 1
                G[i][j] = T[i][j] - (i == j) - M[i] * (T[0][j] - (j == 0))
            if with_input:  # the chain's zero-order-hold input column, in w units
                G[i][N + 1] = gin[i] - M[i] * gin[0]
    else:
        for i in range(N - 1):
            G[i][i + 1] = Fraction(1)
        if with_input:
            G[n - 1][N + 1] = Fraction(1)
    for i in range(N):
        G[i][N] = M[i]
    if d == "top":
        G[N] = G[n - 1][:]
    elif d == "total":  # w_n(k) + L^n b̄u = w_n(k−1) + increment + L^n b̄u
        G[N] = G[N - 1][:]
        G[N][N - 1] += 1
        G[N][N + 1] += 1
    out = np.array(G, float)
    out.flags.writeable = False
    return out


def binomial_poles(N: int, rate: float) -> np.ndarray:
    """out: N poles at −rate ((s + rate)^N, gains from the binomial coefficients) — the
    exactly repeated set, what ``spread: 0`` asks for (:func:`tdo_mj.parts.poles.geometric`)."""
    return geometric(N, rate, 0.0)


# --- The lane-shaped observer ---------------------------------------------------------------

class LinearChainObserver:
    """in: y(k) (B, q), u(k−1) (B, q)  out: z_hat (B, nz) = ẑ(k), d_hat (B, q) (the estimate
    of y⁽ⁿ⁾), a_hat (B, q) (:mod:`tdo_mj.parts.contracts`; docs/theory.md §12).

    ``poles``: per lane, per output, the N continuous error poles (N = n + 1 when
    ``extended``, else n). ``extended`` (ESO): the last state estimates the total
    disturbance f = y⁽ⁿ⁾ − b̄u, a_hat = f̂, d_hat = f̂ + b̄(y(k−1)) u(k−1) (b̄ from
    ``input_gain``; without it b̄ = 0 and d_hat = a_hat = f̂ estimates y⁽ⁿ⁾ itself). Not
    extended (HGO): d_hat = a_hat = (ẑ_n(k) − ẑ_n(k−1)) / L, the top state's derivative
    from the observer equation. ``bounds`` (B, q, n + 1) or None: |ẑ_j| and |d| clipped to
    them on output (the observer's own state is not clipped).

    One update: the innovation e by one subtraction, then one matrix–vector product per
    lane giving the increments (physical units: the w-coordinate design of :func:`block`
    rescaled by powers of L, each entry rounded once), added to the state."""

    needs_state = False
    x_hat = None

    def __init__(self, degrees: Sequence[int], poles: list[list[np.ndarray]], L: float,
                 form: str = "current", extended: bool = True,
                 input_gain: Callable[[np.ndarray], np.ndarray] | None = None,
                 bounds: np.ndarray | None = None):
        if form not in FORMS:
            raise ValueError(f"form: expected one of {FORMS}, got {form!r}")
        self.degrees = tuple(int(n) for n in degrees)
        self.q = q = len(self.degrees)
        self.L, self.form, self.extended = float(L), form, bool(extended)
        self.lanes = B = len(poles)
        self.input_gain = input_gain
        self.input_aware = input_gain is not None
        if input_gain is not None and not extended:
            raise ValueError("an input term needs the extended state (the ESO)")
        nz = sum(self.degrees)
        self._nz, self._ns = nz, nz + (q if extended else 0)
        self._qp = q if (form == "euler" or input_gain is not None) else 0  # y(k−1) kept
        self._qb = q if input_gain is not None else 0  # b̄u column
        self._qd = 0 if (extended and input_gain is None) else q  # d rows
        self._layout()
        self._G = np.stack([self._lane_matrix(poles[b]) for b in range(B)])
        self._S = np.zeros((B, self._nS))
        self._O = np.zeros((B, self._nO))
        self._bounds_setup(bounds)
        self._views()

    # construction ---------------------------------------------------------------------

    def _layout(self) -> None:
        """Columns of S: [ẑ parts (nz, output-major) | f̂ (q if extended) | y(k−1) (qp) |
        e (q) | b̄u (qb)]; rows of O: [the state's increment (ns) | d (qd)]."""
        ns, qp, q = self._ns, self._qp, self.q
        self._c_yp, self._c_e, self._c_bu = ns, ns + qp, ns + qp + q
        self._nS = ns + qp + q + self._qb
        self._nO = ns + self._qd
        self._carried = ns + qp

    def _lane_matrix(self, lane_poles: list[np.ndarray]) -> np.ndarray:
        """out: one lane's G (nO × nS) in physical units: each output's w-block (:func:`block`)
        with entry (r, c) times L^(c's order − r's order), scattered into place."""
        L = self.L
        G = np.zeros((self._nO, self._nS))
        z0 = offsets(self.degrees)
        d = None if not self._qd else ("total" if self.extended else "top")
        for i, n in enumerate(self.degrees):
            N = n + int(self.extended)
            poles = tuple(complex(p) for p in np.ravel(lane_poles[i]))
            if len(poles) != N:
                raise ValueError(f"output {i}: expected {N} poles, got {len(poles)}")
            Gw = block(n, N, poles, L, self.form, self.input_aware, d)
            st = [z0[i] + j for j in range(n)] + ([self._nz + i] if self.extended else [])
            rows = st + ([self._ns + i] if d else [])
            cols = [*st, self._c_e + i, self._c_bu + i if self._qb else -1]
            rpow = np.array([*range(N), n][:len(rows)])
            cpow = np.array([*range(N), 0, n])
            Gs = Gw * L ** (cpow[None, :] - rpow[:, None]).astype(float)
            keep = [j for j, c in enumerate(cols) if c >= 0]
            G[np.ix_(rows, [cols[j] for j in keep])] = Gs[:, keep]
        return G

    def gains(self) -> np.ndarray:
        """out: (B, ns) the correction gains on the innovation in physical units (state i of
        output k on e_k: M_w,i / L^i), state order as :meth:`get_state`."""
        z0 = offsets(self.degrees)
        out = np.zeros((self.lanes, self._ns))
        for i, n in enumerate(self.degrees):
            st = [z0[i] + j for j in range(n)] + ([self._nz + i] if self.extended else [])
            out[:, st] = self._G[:, st, self._c_e + i]
        return out

    def _bounds_setup(self, bounds: np.ndarray | None) -> None:
        self._zb = self._db = self._zb_lo = self._db_lo = None
        if bounds is None:
            return
        b = np.broadcast_to(np.asarray(bounds, float), (self.lanes, self.q,
                                                        max(self.degrees) + 1))
        self._zb = np.concatenate([b[:, i, :n] for i, n in enumerate(self.degrees)], axis=1)
        self._db = np.stack([b[:, i, n] for i, n in enumerate(self.degrees)], axis=1)
        if self.lanes == 1:  # 1-D, like the one-lane views they meet
            self._zb, self._db = self._zb[0], self._db[0]
        self._zb_lo, self._db_lo = -self._zb, -self._db

    def _views(self) -> None:
        """The exposed arrays: views of S and O where no clipping intervenes; for one lane,
        1-D views of the same buffers for :meth:`update`."""
        S, O, nz, ns, q = self._S, self._O, self._nz, self._ns, self.q
        clip = self._zb is not None
        self.z_hat = np.zeros((self.lanes, nz)) if clip else S[:, :nz]
        d_src = O[:, ns:] if self._qd else S[:, nz:ns]
        self.d_hat = np.zeros((self.lanes, q)) if clip and not self._qd else d_src
        self.a_hat = S[:, nz:ns] if (self.extended and self.input_aware) else self.d_hat
        self._Sv, self._Ov = S[:, :, None], O[:, :, None]
        self._y0 = offsets(self.degrees)
        if len(set(self.degrees)) == 1:  # ẑ_1 of each output: a strided view, no copy
            self._s_z0 = S[:, 0:nz:self.degrees[0]]
        else:
            self._s_z0 = None
        self._s_st, self._o_inc = S[:, :ns], O[:, :ns]
        self._s_yp = S[:, self._c_yp:self._c_yp + q]
        self._s_e = S[:, self._c_e:self._c_e + q]
        self._s_bu = S[:, self._c_bu:self._c_bu + q]
        one = (lambda a: a[0]) if self.lanes == 1 else (lambda a: a)
        self._1 = None
        if self.lanes == 1:
            z0 = None if self._s_z0 is None else self._s_z0[0]
            self._1 = (*(a[0] for a in (self._G, S, O, self._s_st, self._o_inc, self._s_yp,
                                        self._s_e, self._s_bu)), z0)
        self._clip = (one(S[:, :nz]), one(self.z_hat), self._zb, self._zb_lo, one(d_src),
                      one(self.d_hat), self._db, self._db_lo) if clip else None

    # the contract ---------------------------------------------------------------------

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """ẑ = [y(0), 0, …], f̂ = 0, d = 0 (y(k−1) = y(0)). ``x`` is not used."""
        S = self._S
        S[:] = 0.0
        self._O[:] = 0.0
        S[:, self._y0] = y0
        if self._qp:
            self._s_yp[:] = y0
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (B, m) the carried state [ẑ (output-major), f̂ (ESO), y(k−1) (eso-ia,
        euler)], in physical units (for :mod:`tdo_mj.analysis.linearise`)."""
        return self._S[:, :self._carried].copy()

    def set_state(self, s: np.ndarray) -> None:
        self._S[:, :self._carried] = s

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        if self._1 is not None:  # one lane: 1-D views, a scalar loop's cost
            G, S, O, st, inc, yp, e, bu, z0 = self._1
            y, u_prev = y[0], u_prev[0]
            if self._qb:
                np.multiply(self.input_gain(self._s_yp)[0], u_prev, out=bu)
        else:
            G, S, O, st, inc, yp, e, bu, z0 = (self._G, self._Sv, self._Ov, self._s_st,
                                               self._o_inc, self._s_yp, self._s_e,
                                               self._s_bu, self._s_z0)
            if self._qb:
                np.multiply(self.input_gain(yp), u_prev, out=bu)
        if z0 is None:
            z0 = self._S[..., self._y0] if self.lanes > 1 else self._S[0, self._y0]
        np.subtract(yp if self.form == "euler" else y, z0, out=e)
        np.matmul(G, S, out=O)
        st += inc
        if self._qp:
            yp[:] = y
        if self._clip is not None:
            self._emit()

    def _emit(self) -> None:
        """Clip the exposed estimates to the bounds, if any (the state stays unclipped)."""
        if self._clip is None:
            return
        sz, z, zb, zlo, sd, d, db, dlo = self._clip  # min/max: np.clip costs several times more
        np.minimum(sz, zb, out=z)
        np.maximum(z, zlo, out=z)
        np.minimum(sd, db, out=d)
        np.maximum(d, dlo, out=d)


# --- The scenario kinds 'eso' and 'eso-ia' ----------------------------------------------------

def parse_rates(v, path: str, where) -> list[float]:
    """in: a positive number or one per output.  out: q floats (a Param parser)."""
    if isinstance(v, list):
        return nums(v, path, length=where.q, lo=0, lo_open=True)
    return [float(num(v, path, lo=0, lo_open=True))] * where.q


def _check_eso(p: dict, path: str, where) -> dict:
    """The Euler form is stable only while its fastest error pole 1 + λ L stays inside the
    unit circle: |λ| L < 2, |λ| = ω (1 + spread)^(n/2)."""
    if p["discretisation"] == "euler":
        for i, w in enumerate(p["omega"]):
            fast = abs(geometric(where.n + 1, w, p["spread"])[-1]) * where.L
            if fast >= 2.0:
                raise UserError(f"{path}.omega: the euler form's error poles 1 + λ L leave "
                                f"the unit circle for |λ| L ≥ 2: output {i}'s fastest has "
                                f"|λ| L = {fast:g} (ω L = {w * where.L:g})")
    return p


def _build_eso(input_aware: bool):
    """out: the builder of ``eso`` (b̄ = 0) or ``eso-ia`` (b̄ from the controller's model):
    per lane, per output, the n + 1 poles about −ω_o spread by ``spread`` (docs/theory.md
    §12.2)."""
    def build(params: list[dict], ctx) -> LinearChainObserver:
        poles = [[geometric(n + 1, p["omega"][i], p["spread"]) for i, n in
                  enumerate(ctx.degrees)] for p in params]
        ig = ctx.robot.input_gain(ctx.model) if input_aware else None
        return LinearChainObserver(ctx.degrees, poles, ctx.L, params[0]["discretisation"],
                                   extended=True, input_gain=ig)

    return build


def _parse_form(v, path: str, where) -> str:
    """out: v, one of :data:`FORMS` (a Param parser)."""
    if v not in FORMS:
        raise UserError(f"{path}: expected one of {', '.join(FORMS)}, got {short(v)}")
    return v


def form_param():
    """out: the ``discretisation`` Param, shared with the HGO (:mod:`tdo_mj.parts.observers.hgo`).
    (A ``custom`` type: :func:`tdo_mj.parts.registry.parse_params` does not take ``choice``.)"""
    return Param("discretisation", "`current`: the chain's exact transition corrected with "
                 "y(k) in the same update, discrete error poles at exp(λ L); `euler`: forward "
                 "Euler of the continuous observer corrected with y(k − 1), poles at "
                 "1 + λ L (docs/theory.md §12.2)", type="custom", parse=_parse_form,
                 type_doc=" \\| ".join(f"`{f}`" for f in FORMS), default="current")


def _register() -> None:
    omega = Param("omega", "observer bandwidth ω_o (rad/s): the n + 1 continuous error poles "
                  "about −ω_o, their geometric mean (a number, or one per output)",
                  type="custom", parse=parse_rates, type_doc="number > 0 \\| q numbers > 0")
    spread = spread_param("the n + 1 error poles spread geometrically about −ω_o: "
                          "−ω_o ρ^(j − n/2), j = 0 … n, ρ = 1 + spread (their geometric mean "
                          "stays ω_o; `0`: all at −ω_o, binomial gains — a defective error "
                          "matrix, docs/theory.md §12.2)")
    for name, ia, doc in (
            ("eso", False, "linear extended state observer (ADRC, bandwidth "
                           "parameterisation), no input term: the extended state estimates "
                           "y⁽ⁿ⁾ (docs/theory.md §12.2)"),
            ("eso-ia", True, "linear extended state observer with the input term b̄(y)u "
                             "of the controller's model: the extended state estimates "
                             "y⁽ⁿ⁾ − b̄u (docs/theory.md §12.2)")):
        register(Kind("observer", name, doc, (omega, spread, form_param()), _build_eso(ia),
                      check=_check_eso, label=lambda p: f"ω_o = {p['omega']}",
                      batch_key=lambda p: (p["discretisation"],),
                      tune=Tune("omega", 10.0, 3000.0)))


_register()
