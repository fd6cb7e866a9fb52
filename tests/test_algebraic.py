"""[observers] The algebraic / Savitzky–Golay differentiator (docs/theory.md §12.5): exact on
polynomials, the weights against independent constructions (numpy.polyfit, exact rational
least squares, backward differences, the continuous Kiltz–Rudolph kernel), the lag and
noise-gain laws, lanes, state, and the CLI."""

import json
import re
from fractions import Fraction
from math import factorial

import numpy as np
import pytest
from conftest import ROOT, run_cli, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.parts.observers import algebraic as A
from tdo_mj.parts.observers.numdiff import NumericalDifferentiator
from tdo_mj.parts.registry import Where, kinds, parse_params
from tdo_mj.parts.robots import flexarm, flexjoint

L = 1e-3
EPS = np.finfo(float).eps


def _feed(obs, f, ks):
    """Feed y(k) = f(k L) (B, q) for k in ks after reset at ks[0]; out: the last z_hat,
    d_hat (copies)."""
    obs.reset(f(ks[0] * L))
    for k in ks[1:]:
        obs.update(f(k * L), None)
    return obs.z_hat.copy(), obs.d_hat.copy()


def _poly(coefs, t0, T):
    """out: y(t) = Σ c_k ((t − t0)/T)^k as numpy poly1d in t (scaled: every term O(1) on the
    window, so round-off is not mistaken for inexactness)."""
    p = np.poly1d([0.0])
    for k, c in enumerate(coefs):
        p = p + c * np.poly1d([1 / T, -t0 / T]) ** k
    return p


# --- exactness --------------------------------------------------------------------------

@pytest.mark.parametrize("W,N,alpha,beta,delay", [
    (9, 8, 0.0, 0.0, 0.0),        # W = N + 1: interpolation
    (30, 8, 0.0, 0.0, 0.0),       # Savitzky–Golay, end point
    (50, 8, 1.5, 0.5, 3.3),       # Jacobi, delayed
    (40, 10, 0.0, 2.0, 7.0),      # degree above n
    (400, 8, 3.0, 1.0, 0.0),      # a long window
])
def test_exact_on_polynomials_of_degree_up_to_N(W, N, alpha, beta, delay):
    """Two outputs, each a polynomial of degree N: every derivative 0 … 8 at t − δL to
    round-off (bounded by 1e-10 · Σ|G_jm y_m|, the sum's own condition)."""
    rng = np.random.default_rng(W)
    T = W * L
    ps = [_poly(rng.uniform(-1, 1, N + 1), -0.3 * T * i, T) for i in range(2)]
    obs = A.AlgebraicDifferentiator((8, 8), L, [A.Design(W, N, alpha, beta, delay)])
    K = 3 * W
    z, d = _feed(obs, lambda t: np.array([[p(t) for p in ps]]), range(K))
    G = A.weights(A.Design(W, N, alpha, beta, delay), L, 8)
    t_s = (K - 1 - delay) * L
    for i, p in enumerate(ps):
        ywin = p((K - 1 - np.arange(W)) * L)
        est = np.append(z[0, 8 * i:8 * i + 8], d[0, i])
        for j in range(9):
            tol = 1e-10 * np.abs(G[j] * ywin).sum()
            assert abs(est[j] - p.deriv(j)(t_s) if j else est[j] - p(t_s)) <= tol, (i, j)


def test_weights_reproduce_monomials_to_round_off():
    """G @ (scaled monomials) = their derivatives: relative residual near ε, degree 8 and
    several hundred samples (no Vandermonde inverse)."""
    for W in (9, 60, 300, 900):
        d = A.Design(W, 8, 0.0, 0.0, 0.0)
        G = A.weights(d, L, 8)
        T = (W - 1) * L
        u = -np.arange(W) * L / T  # in [−1, 0]
        for k in range(9):
            for j in range(9):
                exact = factorial(k) / factorial(k - j) * 0.0 ** (k - j) if j <= k else 0.0
                got = (G[j] @ u**k) * T**j
                scale = np.abs(G[j]).sum() * T**j
                assert abs(got - exact) <= 1e3 * EPS * scale, (W, k, j, got, exact)


# --- independent constructions of the weights -------------------------------------------

@pytest.mark.parametrize("alpha,beta,delay", [(0.0, 0.0, 0.0), (0.0, 0.0, 2.5), (1.5, 0.5, 4.0)])
def test_weights_equal_numpy_polyfit(alpha, beta, delay):
    """At W = 30, N = 8: each column of G is the weighted polyfit of a unit impulse,
    differentiated (numpy.polyder) and evaluated (numpy.polyval) at −δ."""
    W, N = 30, 8
    G = A.weights(A.Design(W, N, alpha, beta, delay), L, N)
    u = -np.arange(W, dtype=float)  # sample times in units of L
    tau = (np.arange(W) + 0.5) / W
    w = np.sqrt(tau**alpha * (1 - tau) ** beta)  # polyfit weighs the residuals
    C = np.polyfit(u, np.eye(W), N, w=w)
    ref = np.array([[np.polyval(np.polyder(C[:, m], j), -delay) for m in range(W)]
                    for j in range(N + 1)]) / L ** np.arange(N + 1)[:, None]
    for j in range(N + 1):
        np.testing.assert_allclose(G[j], ref[j], rtol=0, atol=1e-8 * np.abs(ref[j]).max())


def test_window_of_degree_plus_one_gives_backward_differences():
    """W = N + 1 = n + 1 interpolates; its n-th derivative is ∇ⁿy/Lⁿ, numdiff's d_hat."""
    rng = np.random.default_rng(1)
    Y = np.cumsum(rng.standard_normal((40, 1, 2)), axis=0) * 1e-3
    alg = A.AlgebraicDifferentiator((4, 4), L, [A.Design(5, 4)])
    nd = NumericalDifferentiator((4, 4), L, 1)
    for o in (alg, nd):
        o.reset(Y[0])
    for y in Y[1:]:
        alg.update(y, None)
        nd.update(y, None)
        np.testing.assert_allclose(alg.d_hat, nd.d_hat, rtol=1e-9,
                                   atol=1e-9 * np.abs(nd.d_hat).max())
        np.testing.assert_allclose(alg.z_hat[:, [0, 4]], y, rtol=0, atol=1e-13)


@pytest.mark.parametrize("N", [4, 5])
def test_degree_plus_one_error_is_the_orthogonal_polynomial(N):
    """Savitzky–Golay (α = β = 0), W = 12, n = 4, on y = (t/L − 3)^(N+1) + lower terms:
    the error of every derivative j at the evaluation point is −π_(N+1)⁽ʲ⁾(u_s)/Lʲ, π the
    monic polynomial orthogonal to degrees ≤ N on the samples u = 0, −1, …, −11 — built
    here in exact rational arithmetic from the normal equations (docs/theory.md §12.5)."""
    W, n = 12, 4
    pi = _orthogonal_monic(list(range(0, -W, -1)), N + 1)
    K = 2 * W  # y centred in the last window: samples of moderate size
    y = np.poly1d([1.0, 6.0 - K]) ** (N + 1) + np.poly1d([0.5, -2.0, 1.0])  # in u = t/L
    for delay in (0.0, 2.0, float(A.exact_delay(A.Design(W, N), n))):
        obs = A.AlgebraicDifferentiator((n,), L, [A.Design(W, N, 0.0, 0.0, delay)])
        z, d = _feed(obs, lambda t: np.array([[y(t / L)]]), range(K))
        est = np.append(z[0], d[0])
        u_s = K - 1 - delay
        for j in range(n + 1):
            err_theory = -_eval(_deriv(pi, j), -delay) / L**j
            err = est[j] - y.deriv(j)(u_s) / L**j if j else est[j] - y(u_s)
            assert err == pytest.approx(err_theory, rel=1e-7, abs=1e-7 / L**j), (delay, j)


def _orthogonal_monic(us: list[int], deg: int) -> list[Fraction]:
    """out: coefficients (ascending) of u^deg minus its least-squares fit of degree deg−1
    on the points us (uniform weights), exactly."""
    m = deg
    M = [[Fraction(sum(u ** (i + j) for u in us)) for j in range(m)] for i in range(m)]
    b = [Fraction(sum(u ** (i + deg) for u in us)) for i in range(m)]
    for c in range(m):  # Gauss–Jordan, exact
        piv = M[c][c]
        M[c] = [v / piv for v in M[c]]
        b[c] /= piv
        for r in range(m):
            if r != c and M[r][c]:
                f = M[r][c]
                M[r] = [a - f * bb for a, bb in zip(M[r], M[c], strict=True)]
                b[r] -= f * b[c]
    return [-v for v in b] + [Fraction(1)]


def _deriv(c: list[Fraction], j: int) -> list[Fraction]:
    for _ in range(j):
        c = [k * c[k] for k in range(1, len(c))]
    return c


def _eval(c: list[Fraction], u: float) -> float:
    return float(sum(ck * Fraction(u) ** k for k, ck in enumerate(c)))


def test_lag_on_degree_n_plus_1_end_point_versus_exact_delay():
    """N = n = 8 (Savitzky–Golay): d_hat on a degree-9 polynomial is y⁽⁸⁾ at (W − 1)/2
    samples back wherever it is evaluated (p⁽ⁿ⁾ is constant; the window is symmetric).
    N = n + 1: at the end d_hat misses y⁽⁸⁾(t) by −π⁽⁸⁾(0)/L⁸ ≠ 0; at ``delay: exact`` it is
    exact, and δ* tends to the continuous value (1 − 1/√(2n + 3)) W/2 (a root of the
    Gegenbauer polynomial C₂^(n+½))."""
    W, n = 41, 8
    T = W * L
    for N in (8, 9):
        y = _poly(np.r_[np.linspace(1, -1, N + 1), 1.0], -0.2 * T, T)  # degree N + 1
        outs = {}
        for name, delay in (("end", 0.0), ("exact", A.exact_delay(A.Design(W, N), n))):
            obs = A.AlgebraicDifferentiator((n,), L, [A.Design(W, N, 0.0, 0.0, delay)])
            K = 2 * W
            _, d = _feed(obs, lambda t, y=y: np.array([[y(t)]]), range(K))
            outs[name] = (d[0, 0], delay, K - 1)
        y8 = y.deriv(8)
        scale = abs(y8((2 * W - 1) * L)) + abs(y8.deriv(1)(0.0)) * T
        if N == 8:
            assert outs["exact"][1] == pytest.approx((W - 1) / 2, abs=1e-9)
            for d_, _, k in outs.values():
                assert d_ == pytest.approx(y8((k - (W - 1) / 2) * L), abs=1e-9 * scale)
            assert abs(outs["end"][0] - y8((2 * W - 1) * L)) > 1e-3 * scale  # it lags
        else:
            d_end, _, k = outs["end"]
            d_ex, delta, _ = outs["exact"]
            assert d_ex == pytest.approx(y8((k - delta) * L), abs=1e-9 * scale)
            assert abs(d_end - y8(k * L)) > 1e-3 * scale
    big = A.exact_delay(A.Design(2001, 9), 8)
    assert big / 2001 == pytest.approx((1 - 1 / np.sqrt(2 * 8 + 3)) / 2, abs=2e-3)


@pytest.mark.parametrize("alpha,beta", [(0.0, 0.0), (3.0, 1.0), (0.5, 4.0)])
def test_exact_delay_of_minimal_estimator_is_the_jacobi_centroid(alpha, beta):
    """N = n: δ* → (α + n + 1)/(α + β + 2n + 2) · W − ½ samples for long windows — the
    delay of Kiltz & Rudolph's minimal (N = 0) estimator with their (α + n, β + n)."""
    n, W = 8, 800
    delta = A.exact_delay(A.Design(W, n, alpha, beta), n)
    assert delta == pytest.approx((alpha + n + 1) / (alpha + beta + 2 * n + 2) * W - 0.5,
                                  abs=0.05)


# --- noise gains and the continuous limit -----------------------------------------------

@pytest.mark.parametrize("alpha,beta", [(0.0, 0.0), (2.0, 1.0)])
def test_noise_gain_scales_as_window_to_minus_j_minus_half(alpha, beta):
    """‖G_j‖₂ ∝ W^(−j−½) (exponent fitted over W = 400 … 3200; the discrete correction is
    O(1/W)) and ∝ L^(−j)."""
    Ws = np.array([400, 800, 1600, 3200])
    g = np.array([A.noise_gains(A.Design(W, 8, alpha, beta), L, 8) for W in Ws])
    for j in range(9):
        slope = np.polyfit(np.log(Ws), np.log(g[:, j]), 1)[0]
        assert slope == pytest.approx(-j - 0.5, abs=0.025), (j, slope)
    g2 = A.noise_gains(A.Design(800, 8, alpha, beta), 2 * L, 8)
    np.testing.assert_allclose(g2 * 2.0 ** np.arange(9), g[1], rtol=1e-9)


def test_savitzky_golay_end_point_noise_gain_constant():
    """α = β = 0, end point: ‖G_j‖₂ W^(j+½) L^j → √C_j, C_j = Σ_(k=j..N) (2k+1)
    ((k+j)!/(j!(k−j)!))² — the continuous least-squares kernel on the shifted Legendre basis,
    whose derivatives at the end are P_k⁽ʲ⁾(1) = (k+j)!/(2ʲ j!(k−j)!) — as 1/W."""
    N = 8
    C = np.array([sum((2 * k + 1) * (factorial(k + j) / (factorial(j) * factorial(k - j))) ** 2
                      for k in range(j, N + 1)) for j in range(N + 1)])
    dev = []
    for W in (800, 3200):
        g = A.noise_gains(A.Design(W, N), L, N)
        dev.append(np.abs(g * W ** (np.arange(N + 1) + 0.5) * L ** np.arange(N + 1)
                          / np.sqrt(C) - 1))
    assert dev[1].max() < 0.01
    assert np.all(dev[1] < dev[0] / 3 + 1e-6)


def test_continuous_limit_is_the_kiltz_rudolph_kernel():
    """Derivative j of the degree-N fit under the weight τ^α (1 − τ)^β tends (as W²) to
    Kiltz & Rudolph's estimator: the projection of y⁽ʲ⁾ on degree N − j under the Jacobi
    weight (1 − ν)^(α+j) (1 + ν)^(β+j), at the same point — computed here by Gauss–Jacobi
    quadrature on the analytic y⁽ʲ⁾ (scipy.special)."""
    sp = pytest.importorskip("scipy.special")
    al, be, N, T = 1.0, 2.0, 9, 0.2
    om, ph = 40.0, 0.3

    def kr(j, a, b, Np, theta, Ls):
        x, wq = sp.roots_jacobi(60, a, b)
        age = (1 - x) / 2 * T - Ls / 2
        f = om**j * np.sin(-om * age + ph + j * np.pi / 2)
        P = np.array([sp.eval_jacobi(i, a, b, x) for i in range(Np + 1)])
        h = (wq * P * P).sum(axis=1)
        return sum(sp.eval_jacobi(i, a, b, theta) / h[i] * (wq * P[i] * f).sum()
                   for i in range(Np + 1))

    errs = []
    for W in (400, 800, 1600):
        Ls = T / W
        dl = 0.1 * W
        G = A.weights(A.Design(W, N, al, be, dl), Ls, N)
        y = np.sin(-om * np.arange(W) * Ls + ph)
        theta = 1 - 2 * (dl * Ls + Ls / 2) / T
        errs.append([abs(G[j] @ y - kr(j, al + j, be + j, N - j, theta, Ls)) / om**j
                     for j in range(N + 1)])
    errs = np.array(errs)
    assert errs[-1].max() < 1e-5  # of ω^j, the size of y⁽ʲ⁾
    assert np.all(errs[0] / errs[1] > 3.5) and np.all(errs[1] / errs[2] > 3.5)


# --- lanes, state, padding --------------------------------------------------------------

def _signal(t):
    return np.array([[np.sin(3 * t) + 0.1 * np.cos(40 * t), 0.5 * np.cos(7 * t)]])


@pytest.mark.parametrize("designs", [
    [A.Design(25, 8, 0.0, 0.0, 0.0), A.Design(25, 8, 1.0, 2.0, 3.5),
     A.Design(25, 8, 0.5, 0.0, 12.0)],
    [A.Design(25, 8)] * 3,  # shared weights: one product for all lanes
], ids=["per-lane", "shared"])
def test_single_and_batched_lanes_identical(designs):
    rng = np.random.default_rng(2)
    ks = range(80)
    noise = rng.standard_normal((len(ks), 3, 2)) * 1e-4
    Y = np.array([np.vstack([_signal(k * L)] * 3) for k in ks]) + noise
    batch = A.AlgebraicDifferentiator((8, 8), L, designs)
    singles = [A.AlgebraicDifferentiator((8, 8), L, [d]) for d in designs]
    batch.reset(Y[0])
    for b, s in enumerate(singles):
        s.reset(Y[0][b:b + 1])
    for y in Y[1:]:
        batch.update(y, None)
        for b, s in enumerate(singles):  # the same per-lane product: equal to the bit
            s.update(y[b:b + 1], None)
            np.testing.assert_array_equal(batch.z_hat[b], s.z_hat[0])
            np.testing.assert_array_equal(batch.d_hat[b], s.d_hat[0])


def test_state_round_trip_and_padding():
    """get_state → set_state on a fresh object continues identically; reset pads with y(0):
    z_hat = [y(0), 0, …], d_hat = 0 (to round-off)."""
    d = A.Design(20, 8, 1.0, 1.0, 2.0)
    a = A.AlgebraicDifferentiator((8, 8), L, [d])
    y0 = np.array([[0.3, -1.2]])
    a.reset(y0)
    G = A.weights(d, L, 8)
    for i in range(2):
        est = np.append(a.z_hat[0, 8 * i:8 * i + 8], a.d_hat[0, i])
        tol = 1e-12 * np.abs(G).sum(axis=1) * abs(y0[0, i])
        assert abs(est[0] - y0[0, i]) <= tol[0]
        assert np.all(np.abs(est[1:]) <= tol[1:])
    for k in range(1, 33):
        a.update(_signal(k * L), None)
    s = a.get_state()
    assert s.shape == (1, 2 * 19)
    b = A.AlgebraicDifferentiator((8, 8), L, [d])
    b.reset(np.zeros((1, 2)))
    b.set_state(s)
    np.testing.assert_array_equal(b.get_state(), s)
    for k in range(33, 60):
        a.update(_signal(k * L), None)
        b.update(_signal(k * L), None)
        np.testing.assert_array_equal(a.z_hat, b.z_hat)
        np.testing.assert_array_equal(a.d_hat, b.d_hat)
    assert a.a_hat is a.d_hat and not a.input_aware


def test_outputs_of_different_degrees_laid_out_output_major():
    """degrees (2, 3), degree N = 3: z_hat = [y₀, ẏ₀, y₁, ẏ₁, ÿ₁], d_hat = [ÿ₀, y₁⁽³⁾], each
    G_j applied to that output's window (docs/theory.md §12.5; observers/base.offsets)."""
    d = A.Design(12, 3, 0.5, 1.0, 1.5)
    obs = A.AlgebraicDifferentiator((2, 3), L, [d])
    K = 30
    z, dh = _feed(obs, _signal, range(K))
    G = A.weights(d, L, 3)
    win = np.array([_signal((K - 1 - m) * L)[0] for m in range(12)])  # (W, q), newest first
    e, c = G @ win, 1e-12 * np.abs(G) @ np.abs(win)  # (4, q): estimates, round-off bounds
    np.testing.assert_array_less(np.abs(z[0] - e.T.ravel()[[0, 1, 4, 5, 6]]),
                                 c.T.ravel()[[0, 1, 4, 5, 6]])
    np.testing.assert_array_less(np.abs(dh[0] - e.T.ravel()[[2, 7]]), c.T.ravel()[[2, 7]])


# --- the kind ---------------------------------------------------------------------------

def _parse(robot, **p):
    return parse_params(kinds("observer")["algebraic"], p, "observer", Where(robot, L))


def test_kind_defaults_and_validation():
    k = kinds("observer")["algebraic"]
    assert k.tune.key == "window" and k.tune.integer
    p = _parse(flexarm.ROBOT)  # n = 4 per output
    assert (p["degree"], p["window"], p["delay"]) == (4, 10, 0.0)
    assert k.batch_key(p) == (10, 4)
    assert k.batch_key(_parse(flexarm.ROBOT, window=30)) != k.batch_key(p)
    assert _parse(flexjoint.ROBOT, degree=6)["window"] == 14
    for bad, needle in ((dict(window=4), "observer.window: must be ≥ degree + 1 = 5"),
                        (dict(degree=3), "observer.degree: must be ≥ n = 4"),
                        (dict(window=20, delay=20), "observer.delay: must be ≤ window − 1"),
                        (dict(delay="late"), "observer.delay: expected a number"),
                        (dict(alpha=-1), "observer.alpha: must be")):
        with pytest.raises(UserError, match=re.escape(needle)):
            _parse(flexarm.ROBOT, **bad)
    ex = A.design_of(_parse(flexjoint.ROBOT, window=10, delay="exact"), 4)
    assert ex.delay == pytest.approx(4.5)


def test_cli_run_and_analyze(tmp_path):
    """A shortened flexjoint-iolc with numdiff and algebraic (W = 10 = 2 (n + 1)) variants:
    the run completes and the algebraic y⁽⁴⁾ error is below numdiff's (measured 2 s:
    2.9e8 vs 4.1e9); ``analyze --json`` gives its spectral radius (measured 0.99765)."""
    variants = [{"name": "numdiff", "observer": {"kind": "numdiff"}},
                {"name": "alg", "observer": {"kind": "algebraic", "window": 10}},
                {"name": "alg-exact", "observer": {"kind": "algebraic", "window": 10,
                                                   "degree": 5, "delay": "exact"}}]
    path = short_scenario(ROOT / "scenarios" / "flexjoint-iolc.yaml", tmp_path, 0.3,
                          variants=variants)
    proc = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "out" / "flexjoint-iolc" / "metrics.json").read_text())
    v = m["variants"]
    assert not v["alg"]["diverged"] and not v["alg-exact"]["diverged"]
    assert v["alg"]["estimation_rms"]["link_d4"] < v["numdiff"]["estimation_rms"]["link_d4"]
    proc = run_cli("analyze", str(path), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    res = [r for r in doc["results"] if r["variant"] == "alg"]
    assert {r["point"] for r in res} == {"start", "target"}
    for r in res:
        assert np.isfinite(r["spectral_radius"]) and r["residual"] < 1e-6, r
    target = next(r for r in res if r["point"] == "target")
    assert target["spectral_radius"] == pytest.approx(0.99765, abs=5e-5)
    assert doc["prediction"]["alg"] in ("stable", "undecided")  # certified or not, §14
