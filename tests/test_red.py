"""[observers] Levant's robust exact differentiator, kind ``red`` (docs/theory.md §12.1)."""

import dataclasses
import json
from math import factorial
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.parts.observers import red as R
from tdo_mj.parts.observers.numdiff import difference_matrix

TAU = 1e-3
EPS = np.finfo(float).eps
FLEXJOINT = ROOT / "scenarios" / "flexjoint-iolc.yaml"


def _poly(n: int, seed: int):
    """out: f(t, d), the d-th derivative of a random polynomial of degree n on t ∈ [0, 1]."""
    co = np.random.default_rng(seed).uniform(-1, 1, n + 1)

    def f(t, d=0):
        return sum(co[j] * factorial(j) / factorial(j - d) * t ** (j - d)
                   for j in range(d, n + 1))
    return f


def _run(obs, ys):
    """in: an observer, samples (K, B, q).  out: [z, d] after each update (K, B, Σ(n+1))."""
    obs.reset(ys[0])
    out = []
    for y in ys[1:]:
        obs.update(y, np.zeros_like(y))
        out.append(np.concatenate([obs.z_hat, obs.d_hat], axis=1).copy())
    return np.array(out)


# --- the pieces against independent computations --------------------------------------------

def test_gains_are_the_non_recursive_form_of_the_tabulated_sequence():
    # n = 1: the super-twisting differentiator 1.5 L^(1/2), 1.1 L (Levant 1998)
    np.testing.assert_array_equal(R.gains(1), [1.1, 1.5])
    # λ̃_n = λ_n, λ̃_i = λ_i λ̃_(i+1)^(i/(i+1)): n = 2 → 2, 1.5·√2, 1.1
    np.testing.assert_allclose(R.gains(2), [1.1, 1.5 * 2**0.5, 2.0], rtol=1e-15)
    lt = R.gains(4)
    assert lt[4] == 5.0 and lt[3] == pytest.approx(3 * 5 ** 0.75, rel=1e-15)
    with pytest.raises(ValueError, match="1 … 12"):
        R.gains(13)


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_output_map_gives_the_interpolating_polynomials_derivatives(n):
    f = _poly(n, 1)
    t0 = 0.37
    ys = np.array([f(t0 - m * TAU) for m in range(n + 1)])  # y(k), y(k−1), …
    x = difference_matrix(n, TAU) @ ys  # ∇ʲy/τʲ
    z = R.output_map(n, TAU) @ x
    true = np.array([f(t0, d) for d in range(n + 1)])
    # a degree-n polynomial is its own interpolant: exact up to the differences' round-off
    tol = 100 * EPS * np.abs(ys).max() * (2 / TAU) ** np.arange(n + 1)
    assert np.all(np.abs(z - true) <= tol), (z - true, tol)


@pytest.mark.parametrize("n", [1, 2, 4, 8, 12])
def test_the_implicit_steps_scalar_equation_is_solved_to_round_off(n):
    lr = np.linspace(-700, 690, 20001)
    u = R.solve_q(n, np.exp(lr))
    c = np.concatenate([R.gains(n)[1:], [1.0]])
    t = np.log(u)[:, None] * np.arange(1, n + 2) + np.log(c)
    top = t.max(1)
    lnq = top + np.log(np.exp(t - top[:, None]).sum(1))
    assert np.abs(lnq - lr).max() < 1e-12


# --- exact on polynomials, the sliding set, accuracy -----------------------------------------

@pytest.mark.parametrize("n,lip,converge", [(1, 1e4, 10), (2, 1e6, 10), (4, 1e6, 100),
                                            (8, 1e8, 500)])
def test_implicit_is_exact_on_polynomials_after_converging(n, lip, converge):
    """Degree n, derivatives started at 0: after the convergence time (measured: 1, 1, 48,
    390 steps) every estimate is exact up to round-off, which for derivative i is that of
    the i-th difference quotient of the samples: ≲ 2ⁱ ε max|y| / τⁱ (factor 1000 for the
    recursion's accumulation; measured ≤ 100). Any discretisation bias (e.g. the backward
    Euler state without the output map T: ∇ʲy/τʲ lags by jτ/2) is 1e6× larger."""
    f = _poly(n, n)
    ys = np.array([[[f(k * TAU)]] for k in range(801)])
    est = _run(R.RobustExactDifferentiator((n,), TAU, [[lip]]), ys)[:, 0]
    true = np.array([[f(k * TAU, d) for d in range(n + 1)] for k in range(1, 801)])
    tol = 1000 * EPS * np.abs(ys).max() * (2 / TAU) ** np.arange(n + 1)
    bad = np.where((np.abs(est - true) > tol).any(1))[0]
    assert bad.size == 0 or bad.max() < converge, (bad.max(), n)


def test_on_the_sliding_set_the_state_is_the_backward_differences():
    """The invariance argument of docs/theory.md §12.1: noise-free, with |y⁽ⁿ⁺¹⁾| ≤ L_f, the
    prediction error is −∇ⁿ⁺¹y(k) (|·| ≤ L_f τⁿ⁺¹ < λ̃_0 L_f τⁿ⁺¹), so σ stays 0 and
    x_j = ∇ʲy(k)/τʲ exactly; d_hat = ∇ⁿy/τⁿ, numerical differentiation's."""
    n, w = 3, 7.0
    lip = 1.2 * w ** (n + 1)  # y = sin ωt: |y⁽⁴⁾| = ω⁴ ≤ L_f
    ys = np.sin(w * TAU * np.arange(3000))
    obs = R.RobustExactDifferentiator((n,), TAU, [[lip]])
    obs.reset(ys[:1, None])
    D = difference_matrix(n, TAU)
    tol = 100 * EPS * (2 / TAU) ** np.arange(n + 1)  # the differences' own round-off
    for k in range(1, 3000):
        obs.update(ys[k:k + 1, None], None)
        if k >= 1000:  # converged (measured: from step 827 on; ratio to tol ≤ 0.006)
            x = D @ ys[k - np.arange(n + 1)]
            assert np.all(np.abs(obs.get_state()[0] - x) <= tol), k
    assert abs(obs.d_hat[0, 0] - x[n]) <= tol[n]


@pytest.mark.parametrize("n", [2, 3])
def test_taylor_form_error_band_scales_as_the_step_to_the_homogeneous_weight(n):
    """The explicit form with Taylor terms (Livne & Levant 2014) chatters on a polynomial,
    in a band |z_i − y⁽ⁱ⁾| ≤ μ_i L_f τ^(n+1−i): with the polynomial exactly propagated, the
    error dynamics is homogeneous, so the band normalised by L_f τ^(n+1−i) is the same at
    τ and τ/4 (measured equal to 1 %); explicit Euler's is not for n = 3 (its z_1 band
    grows 4× as τ shrinks 4×: the missing Taylor terms)."""
    lip = 1e6
    f = _poly(n, n)

    def band(tau, disc):
        K = round(1.0 / tau)
        ys = np.array([[[f(k * tau)]] for k in range(K + 1)])
        est = _run(R.RobustExactDifferentiator((n,), tau, [[lip]], 1, disc), ys)[:, 0]
        true = np.array([[f(k * tau, d) for d in range(n + 1)] for k in range(1, K + 1)])
        err = np.abs(est - true)[int(0.7 * K):].max(0)
        return err / (lip * tau ** (n + 1 - np.arange(n + 1)))

    b1, b2 = band(1e-3, "taylor"), band(2.5e-4, "taylor")
    np.testing.assert_allclose(b1, b2, rtol=0.05)
    assert np.all(b1 < 20)  # measured ≤ 3.8 (n = 2), ≤ 9.8 (n = 3)
    if n == 3:
        e1, e2 = band(1e-3, "euler"), band(2.5e-4, "euler")
        assert e2[1] > 3 * e1[1]


@pytest.mark.parametrize("n", [2, 4])
def test_noise_error_scales_with_the_homogeneous_exponents(n):
    """|z_i − y⁽ⁱ⁾| ≤ μ_i L_f^(i/(n+1)) ε^((n+1−i)/(n+1)) (Levant 2003), for noise |η| ≤ ε.
    The bound is a worst case over bounded noises; the noise here is ε times a fixed random
    sequence held for T_ε = (ε/L_f)^(1/(n+1)) (the differentiator's own time scale at ε), so
    that it is the same noise on each ε's scale. (White noise sampled at τ is averaged over
    T_ε/τ samples and gives smaller exponents: measured 0.07-0.13 below.) Fitted over four
    decades of ε ≥ 1000 L_f τ^(n+1) on a polynomial (no Lipschitz term), each exponent is
    the theory's within 0.06 (measured)."""
    lip = 1e3
    lo = np.log10(lip * TAU ** (n + 1)) + 3
    eps = 10.0 ** np.arange(lo, lo + 4.01)
    B = len(eps)
    Te = (eps / lip) ** (1 / (n + 1))
    xi = np.random.default_rng(1).uniform(-1, 1, 100000)
    f = _poly(n, n)
    K = 8000
    t = TAU * np.arange(K + 1)
    clean = np.array([f(s) for s in t])
    noise = eps[None, :] * xi[(t[:, None] / Te[None, :]).astype(int)]
    est = _run(R.RobustExactDifferentiator((n,), TAU, np.full((B, 1), lip), B),
               (clean[:, None] + noise)[:, :, None])
    true = np.array([[f(s, d) for d in range(n + 1)] for s in t[1:]])
    err = np.abs(est - true[:, None, :])[K // 2:].max(0)  # (B, n+1)
    for i in range(n + 1):
        slope = np.polyfit(np.log10(eps), np.log10(err[:, i]), 1)[0]
        # |slope − theory| measured ≤ 0.031 (OpenBLAS Haswell), ≤ 0.026 (Sandybridge); the
        # slope itself moves up to 7.3e-3 between the two (a sliding mode amplifies round-off)
        assert slope == pytest.approx((n + 1 - i) / (n + 1), abs=0.1), (i, slope)
        mu = err[:, i] / (lip ** (i / (n + 1)) * eps ** ((n + 1 - i) / (n + 1)))
        assert np.all(mu < 10), (i, mu)  # measured μ_i ≤ 5.7


# --- lanes, state --------------------------------------------------------------------------

@pytest.mark.parametrize("disc", R.DISCRETISATIONS)
def test_batched_lanes_equal_single_runs(disc):
    lips = np.array([[1e3, 3e4], [1e5, 1e2], [1e7, 1e6]])
    rng = np.random.default_rng(3)
    t = TAU * np.arange(600)
    ys = np.stack([np.sin(3 * t + b) + 1e-4 * rng.standard_normal(600)
                   for b in range(6)], 1).reshape(600, 3, 2)
    batched = _run(R.RobustExactDifferentiator((2, 2), TAU, lips, 3, disc), ys)
    for b in range(3):
        single = _run(R.RobustExactDifferentiator((2, 2), TAU, lips[b:b + 1], 1, disc),
                      ys[:, b:b + 1])
        np.testing.assert_array_equal(batched[:, b], single[:, 0])


@pytest.mark.parametrize("disc", R.DISCRETISATIONS)
def test_state_round_trip_is_exact(disc):
    rng = np.random.default_rng(4)
    ys = 0.3 + np.cumsum(1e-3 * rng.standard_normal((400, 2, 1)), axis=0)
    obs = R.RobustExactDifferentiator((4,), TAU, [[1e6], [1e9]], 2, disc)
    _run(obs, ys[:200])
    s = obs.get_state()
    assert s.shape == (2, 5 if disc == "implicit" else 6)
    first = _run_from(obs, ys[200:])
    obs.set_state(s)
    np.testing.assert_array_equal(obs.get_state(), s)
    np.testing.assert_array_equal(_run_from(obs, ys[200:]), first)


def _run_from(obs, ys):
    out = []
    for y in ys:
        obs.update(y, None)
        out.append(np.concatenate([obs.z_hat, obs.d_hat], axis=1).copy())
    return np.array(out)


def test_mixed_degrees_are_padded_per_output():
    f2, f4 = _poly(2, 7), _poly(4, 8)
    ys = np.array([[[f2(k * TAU), f4(k * TAU)]] for k in range(301)])
    both = _run(R.RobustExactDifferentiator((2, 4), TAU, [[1e6, 1e6]]), ys)[:, 0]
    a = _run(R.RobustExactDifferentiator((2,), TAU, [[1e6]]), ys[:, :, :1])[:, 0]
    b = _run(R.RobustExactDifferentiator((4,), TAU, [[1e6]]), ys[:, :, 1:])[:, 0]
    np.testing.assert_array_equal(both, np.concatenate([a[:, :2], b[:, :4], a[:, 2:],
                                                        b[:, 4:]], axis=1))


# --- what `tdo-mj analyze` sees --------------------------------------------------------------

def _one_tick_jacobian(obs, s0, y, h):
    m = len(s0)
    J = np.empty((m, m))
    for j in range(m):
        e = np.zeros(m)
        e[j] = h
        cols = []
        for sgn in (1, -1):
            obs.set_state((s0 + sgn * e)[None])
            obs.update(y, None)
            cols.append(obs.get_state()[0])
        J[:, j] = (cols[0] - cols[1]) / (2 * h)
    return J


def test_linearisation_on_the_sliding_set_is_the_dead_beat_map():
    """At rest (x = [y, 0, …]) a perturbation within the sliding set's width λ̃_0 L_f τⁿ⁺¹
    sees the linear map x ↦ (I − M e_n e_0ᵀ/τⁿ) M x (+ y terms): dead beat, all eigenvalues
    0 — what `tdo-mj analyze` linearises when its step 1e-6 fits in (L_f τⁿ⁺¹ ≳ 1e-6).
    Below that the central difference straddles |σ|^((n−j)/(n+1)), whose slope at 0 is
    infinite: the 'Jacobian' then depends on the step and means nothing."""
    n = 2
    y = np.array([[0.5]])
    s0 = np.array([0.5, 0.0, 0.0])
    M = R.backward_matrix(n, TAU)
    en = M[:, n:] / TAU**n
    A = (np.eye(n + 1) - en @ np.eye(n + 1)[:1]) @ M
    big = R.RobustExactDifferentiator((n,), TAU, [[1e4]])  # width 1.1e-5
    big.reset(y)
    for h in (1e-6, 1e-7):
        np.testing.assert_allclose(_one_tick_jacobian(big, s0, y, h), A, rtol=1e-6,
                                   atol=1e-6 * np.abs(A).max())
    assert np.abs(np.linalg.eigvals(A)).max() < 1e-4
    small = R.RobustExactDifferentiator((n,), TAU, [[1.0]])  # width 1.1e-9
    small.reset(y)
    J6, J8 = (_one_tick_jacobian(small, s0, y, h) for h in (1e-6, 1e-8))
    assert np.abs(J6 - J8).max() > 0.1 * np.abs(J8).max()


# --- through the CLI ------------------------------------------------------------------------

def _scenario(tmp_path: Path, variants: list, duration: float = 0.3) -> Path:
    return short_scenario(FLEXJOINT, tmp_path, duration=duration, variants=variants)


def test_runs_in_the_closed_loop_and_is_numdiff_exactly_on_the_sliding_set(tmp_path):
    """IOLC on the single flexible joint with the quantising resolver (Δ = 2π/4096). With
    L_f = 1e14, λ̃_0 L_f τ⁵ = 0.11 rad exceeds every |∇⁵y| of the quantised signal, so the
    differentiator stays on its sliding set: z_hat is the interpolating polynomial's
    derivatives of the last five measurements and d_hat = ∇⁴y/τ⁴, to round-off, all run
    long. Measured over 0.5 s: tracking RMS 0.091 rad vs numdiff's 0.145 (its derivatives
    lag jτ/2; these do not); L_f = 1e8 (the sliding-mode regime at the quantum) diverges."""
    from tdo_mj.core import runner, scenario

    variants = [{"name": "numdiff", "observer": {"kind": "numdiff"}},
                {"name": "red", "observer": {"kind": "red", "lipschitz": 1.0e14}}]
    p = _scenario(tmp_path, variants, duration=0.5)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-rrd", "--no-mcap")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "o" / "flexjoint-iolc" / "metrics.json").read_text())
    v, nd = doc["variants"]["red"], doc["variants"]["numdiff"]
    assert v["status"] == "complete" and not v["diverged"]
    assert v["tracking"]["link"]["rms"] < nd["tracking"]["link"]["rms"]
    sc = scenario.load(p)
    tr = runner.run_variant(sc, next(x for x in sc.variants if x.name == "red"))
    y = tr.y_meas[:, 0]
    H = np.stack([y[k - np.arange(5)] for k in range(4, len(y))])
    Z = H @ difference_matrix(4, TAU).T @ R.output_map(4, TAU).T
    est = np.column_stack([tr.z_hat[4:], tr.d_hat[4:]])
    scale = np.abs(Z).max(0)
    assert np.all(np.abs(est - Z) <= 1e-10 * scale), (np.abs(est - Z).max(0), scale)


def test_analyze_linearises_it_on_the_sliding_set(tmp_path):
    """L_f = 1e10 and 1e14 (sliding-set width 1.1e-5 and 0.11 rad, both above analyze's
    step 1e-6): the same linear loop, so the same spectrum (measured ρ = 1.59 at the start:
    the interpolating observer's loop is unstable under IOLC, as numdiff's is marginal at
    1.00005). L_f = 1e4 (width 1.1e-11): a secant of the sign function, another number."""
    variants = [{"name": f"red{e}", "observer": {"kind": "red", "lipschitz": 10.0 ** e}}
                for e in (4, 10, 14)]
    proc = run_cli("analyze", str(_scenario(tmp_path, variants)), "--json")
    assert proc.returncode == 0, proc.stderr
    res = {(r["variant"], r["point"]): r for r in json.loads(proc.stdout)["results"]}
    for point in ("start", "target"):
        a, b = res[("red10", point)], res[("red14", point)]
        assert np.isfinite(a["spectral_radius"]) and a["residual"] < 1e-9
        # red10 vs red14: 2.2e-11 relative under both Haswell and Sandybridge (each radius
        # moves 2e-15 between the kernels); ×46
        assert a["spectral_radius"] == pytest.approx(b["spectral_radius"], rel=1e-9)
        assert abs(res[("red4", point)]["spectral_radius"] - a["spectral_radius"]) > 0.01


# --- the kind's parameters --------------------------------------------------------------------

def test_kind_parameters_and_robots():
    from tdo_mj.parts import registry
    from tdo_mj.parts.robots import ROBOTS

    kind = registry.kinds("observer")["red"]
    where = registry.Where(ROBOTS["scara"], TAU)
    p = registry.parse_params(kind, {"lipschitz": 50}, "observer", where)
    assert p == {"lipschitz": [50.0, 50.0], "discretisation": "implicit"}
    assert registry.parse_params(kind, {"lipschitz": [1, 2], "discretisation": "euler"},
                                 "observer", where)["lipschitz"] == [1.0, 2.0]
    for bad, msg in (({"lipschitz": 0}, "observer.lipschitz: must be > 0"),
                     ({"lipschitz": [1.0]}, "expected 2 values"),
                     ({}, "observer.lipschitz: required"),
                     ({"lipschitz": 1, "discretisation": "rk4"}, "expected one of implicit")):
        with pytest.raises(UserError, match=msg):
            registry.parse_params(kind, bad, "observer", where)
    assert all(kind.for_robot(r) for r in ROBOTS.values())
    assert not kind.for_robot(dataclasses.replace(ROBOTS["scara"], degrees=(13, 13)))
    assert kind.tune.key == "lipschitz" and kind.batch_key(p) == ("implicit",)
