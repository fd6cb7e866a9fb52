"""[kalman] the steady-state Kalman filter on the chain of integrators (docs/theory.md §12.4):
its sampled model against Van Loan's integral, its gain against the Riccati equation and
scipy, the α-β-γ filter as its n = 2 case, exactness on polynomials, its error covariance
against a Monte-Carlo run, lanes, state, the sensor's measurement variance, the CLI."""

import importlib.util
import json
from math import factorial
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.core import runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.observers import kalman as KF

L = 1e-3
FLEXJOINT = ROOT / "scenarios" / "flexjoint-iolc.yaml"
RESOLVER_VAR = (2 * np.pi / 4096) ** 2 / 12  # the 4096-count joint-side resolver, Δ²/12


def _ctx(degrees, lanes=1, meas_std=None, L_=L):
    q = len(degrees)
    ms = None if meas_std is None else np.broadcast_to(np.asarray(meas_std, float),
                                                       (lanes, q)).copy()
    return SimpleNamespace(degrees=tuple(degrees), q=q, L=L_, lanes=lanes, meas_std=ms)


def _params(q, process="continuous", r=None):
    return {"q": q, "process": process, "r": r}


def _scale(n, s, L_=L):
    """x_i = v_i · i! sⁱ / Lⁱ: the solver's coordinates back to the chain's."""
    return np.array([factorial(i) * s**i / L_**i for i in range(n + 1)])


def _scaled_problem(n, L_, q, R, process):
    """The scaled DARE built independently of the module: the sampled chain (checked against
    Van Loan below) transformed by v = D x, covariances over R."""
    F, Q = KF.chain_model(n, L_, q, process)
    s = min(1.0, (q * L_ ** (2 * n + 1) / R) ** (1 / (2 * n + 2)))
    D = 1 / _scale(n, s, L_)
    return D[:, None] * F / D[None, :], Q * np.outer(D, D) / R, s


# --- the sampled model and the Riccati equation -------------------------------------------

@pytest.mark.parametrize("process", KF.PROCESSES)
@pytest.mark.parametrize(("n", "L"), [(1, 1.0), (2, 0.5), (4, 1.0), (4, 0.3)])
def test_sampled_chain_is_van_loans_integral(n, L, process):
    """continuous: Van Loan's block exponential; held: y⁽ⁿ⁺¹⁾ constant over the sample (its
    variance q/L) and increment: Γ = F eₙ (variance q L), each a rank-one Q. (Periods near 1:
    at L = 1e-3 the block exponential itself loses the small entries to round-off; the closed
    form's dependence on L is the exact Lⁱ⁺ʲ scaling.)"""
    sl = pytest.importorskip("scipy.linalg")
    q, N = 3.7, n + 1
    A = np.eye(N, k=1)
    F, Q = KF.chain_model(n, L, q, process)
    np.testing.assert_allclose(F, sl.expm(A * L), rtol=1e-13, atol=0)
    if process == "continuous":
        bq = np.zeros((N, N))
        bq[n, n] = q
        M = sl.expm(np.block([[-A, bq], [np.zeros((N, N)), A.T]]) * L)
        Qref = M[N:, N:].T @ M[:N, N:]
    else:
        aug = np.zeros((N + 1, N + 1))  # the chain plus a held input on y⁽ⁿ⁺¹⁾
        aug[:N, :N], aug[n, N] = A, 1.0
        g = sl.expm(aug * L)[:N, N] if process == "held" else F[:, n]
        Qref = (q / L if process == "held" else q * L) * np.outer(g, g)
    np.testing.assert_allclose(Q, Qref, rtol=1e-9, atol=0)


CASES = [  # (n, q, R, process): the SCARA, the flexible joint / arm (per output), n = 8
    (2, 3e-2, 2e-11, "continuous"), (2, 1e4, 2e-11, "continuous"), (2, 1e6, 1e-6, "held"),
    (2, 1e3, 1e-6, "increment"), (4, 1e5, RESOLVER_VAR, "continuous"),
    (4, 1e15, RESOLVER_VAR, "continuous"), (4, 1e24, RESOLVER_VAR, "increment"),
    (4, 1e-2, RESOLVER_VAR, "held"), (8, 1e30, RESOLVER_VAR, "continuous"),
    (8, 1e45, RESOLVER_VAR, "continuous"), (8, 1e40, 1e-18, "increment"),
]


@pytest.mark.parametrize(("n", "q", "R", "process"), CASES)
def test_gain_solves_the_riccati_equation_and_matches_scipy(n, q, R, process):
    """In the scaled coordinates (built here from the sampled chain): the residual of the
    filter DARE in its plain form, each entry over √(X_ii X_jj), is ≤ 1e-9, and the a-priori
    covariance and the gain agree with scipy's solve_discrete_are there."""
    sl = pytest.importorskip("scipy.linalg")
    g = KF.chain_gain(n, L, q, R, process)
    F, Q, s = _scaled_problem(n, L, q, R, process)
    assert s == pytest.approx(g.s, rel=1e-12)
    back = _scale(n, s)
    X = g.P_prior / (R * np.outer(back, back))
    Xp = X - np.outer(X[:, 0], X[0]) / (X[0, 0] + 1.0)
    d = np.sqrt(np.diag(X))
    res = np.max(np.abs(F @ Xp @ F.T + Q - X) / np.outer(d, d))
    assert res <= 1e-9 and g.residual <= 1e-9, (res, g.residual)
    Xs = sl.solve_discrete_are(F.T, np.eye(n + 1)[:, :1], Q, np.eye(1))
    np.testing.assert_allclose(X, Xs, rtol=1e-7, atol=1e-9 * np.abs(Xs).max())
    np.testing.assert_allclose(g.K, Xs[:, 0] / (Xs[0, 0] + 1.0) * back, rtol=1e-7)
    # the filter is stable and the posterior is the prior after the measurement
    A = F - np.outer(Xs[:, 0] / (Xs[0, 0] + 1), F[0])
    assert np.abs(np.linalg.eigvals(A)).max() < 1.0
    Pp = (np.eye(n + 1) - np.outer(g.K, np.eye(n + 1)[0])) @ g.P_prior
    np.testing.assert_allclose(g.P_post, Pp, rtol=1e-6, atol=1e-9 * np.abs(g.P_post).max())


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_slow_filter_has_butterworth_poles_of_radius_the_bandwidth(n):
    """For ωL ≪ 1 the filter tends to the continuous one of a chain measured with noise of
    density R L, whose poles lie on the Butterworth pattern of order n + 1 and radius
    ω = (q / (R L))^(1/(2n+2)) = s / L (the return-difference equation)."""
    R, rho = 1e-6, 1e-6 ** (2 * n + 2)  # s = ωL = 1e-6
    q = rho * R / L ** (2 * n + 1)
    g = KF.chain_gain(n, L, q, R)
    w = (q / (R * L)) ** (1 / (2 * n + 2))
    assert g.s / L == pytest.approx(w, rel=1e-12)
    F, _ = KF.chain_model(n, L)
    b = _scale(n, g.s)  # x = b v: in v the poles 1 + s μ are well separated in μ
    Av = (F - np.outer(g.K, F[0])) * b[None, :] / b[:, None]
    mu = np.linalg.eigvals((Av - np.eye(n + 1)) / g.s).astype(complex)
    p = np.sort_complex(np.log1p(g.s * mu) / L / w)
    ref = np.sort_complex(np.exp(1j * np.pi * (2 * np.arange(1, n + 2) + n) / (2 * n + 2)))
    np.testing.assert_allclose(p, ref, atol=1e-4)


def test_unreachable_q_is_refused_not_returned():
    """A rank-one noise model far beyond the sample rate is singular in double precision and
    refused; the continuous model is solved there (it tends to a finite limit)."""
    for n, process in ((8, "increment"), (4, "held")):
        with pytest.raises(ValueError, match="rank one"):
            KF.chain_gain(n, L, 1e13 * 1e-6 / L ** (2 * n + 1), 1e-6, process)
    g = KF.chain_gain(8, L, 1e40 * 1e-6 / L**17, 1e-6)
    assert g.residual <= KF.MAX_RESIDUAL and g.s == 1.0


# --- the α-β-γ filter is the n = 2 case ---------------------------------------------------

def _abg_module():
    spec = importlib.util.spec_from_file_location("example_abg_observer",
                                                  ROOT / "examples" / "abg_observer.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


@pytest.mark.parametrize("lam2", [1e-10, 1e-6, 1e-3, 0.3])
def test_increment_model_gives_kalatas_alpha_beta_gamma(lam2):
    """process = increment on n = 2 is the model of tests/test_examples.py (white increment of
    the acceleration per sample, Γ = [L²/2, L, 1], variance qL): its gains K = [α, β/L, 2γ/L²]
    satisfy Kalata's β = 2(2 − α) − 4√(1 − α), γ = β²/(4α) and the tracking index
    Λ² = qL·L⁴/R = (2γ)²/(1 − α), to round-off; the same Riccati iteration as that test."""
    m = _abg_module()
    R = 1e-6
    q = lam2 * R / L**5
    g = KF.chain_gain(2, L, q, R, "increment")
    alpha, beta, gamma = g.K[0], g.K[1] * L, g.K[2] * L * L / 2
    kb, kg = m.kalman_beta_gamma(alpha)
    np.testing.assert_allclose([beta, gamma], [kb, kg], rtol=1e-9)
    assert (2 * gamma) ** 2 / (1 - alpha) == pytest.approx(lam2, rel=1e-8)
    if lam2 >= 1e-6:  # the iteration converges at the filter's rate: slowly for small Λ
        F = np.array([[1, L, L * L / 2], [0, 1, L], [0, 0, 1]])
        G = np.array([[L * L / 2], [L], [1.0]])
        P = np.eye(3)
        for _ in range(5000):
            Pp = F @ P @ F.T + (q * L / R) * G @ G.T
            K = Pp[:, :1] / (Pp[0, 0] + 1.0)
            P = (np.eye(3) - K @ np.array([[1.0, 0, 0]])) @ Pp
        np.testing.assert_allclose(g.K, K[:, 0], rtol=1e-6)


def test_continuous_and_held_models_are_not_kalatas():
    """The relations are the increment model's: with white jerk (continuous or held over a
    sample) β misses them by far more than round-off at Λ² = 1e-3."""
    m = _abg_module()
    for process in ("continuous", "held"):
        g = KF.chain_gain(2, L, 1e-3 * 1e-6 / L**5, 1e-6, process)
        kb, _ = m.kalman_beta_gamma(g.K[0])
        assert abs(g.K[1] * L / kb - 1) > 1e-6, process


def test_kalman_increment_filter_is_the_abg_plugin():
    """The α-β-γ plug-in with the filter's α (β, γ by Kalata) gives the same estimates on a
    noisy quantised sine: the same filter."""
    m = _abg_module()
    R = (2 * np.pi / 409600) ** 2 / 12
    obs = KF.build([_params(1e4, "increment")], _ctx((2, 2), 1, np.sqrt(R)))
    alpha = obs.gains[0][0].K[0]
    assert obs.gains[0][1].K[0] == alpha
    abg = m.AlphaBetaGamma(SimpleNamespace(degrees=(2, 2), L=L, robot=SimpleNamespace(
        name="scara")), alpha=alpha)
    rng = np.random.default_rng(1)
    t = np.arange(3000) * L
    Y = np.stack([np.sin(3 * t), 0.5 * np.cos(7 * t)], 1) + 1e-5 * rng.standard_normal((3000, 2))
    obs.reset(Y[:1])
    abg.reset(Y[0])
    out = np.zeros((2, len(Y), 6))
    for k, y in enumerate(Y):
        if k:
            obs.update(y[None], np.zeros((1, 2)))
            abg.update(y, np.zeros(2))
        out[0, k] = np.concatenate([obs.z_hat[0], obs.d_hat[0]])
        out[1, k] = np.concatenate([abg.z_hat, abg.d_hat])
    # two implementations of one filter; measured |z| 3.9e-13, |d| 2.4e-10 (OpenBLAS Haswell),
    # 3.8e-13 and 2.1e-10 (Sandybridge): ×2500 and ×4000
    np.testing.assert_allclose(out[0, :, :4], out[1, :, :4], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[0, :, 4:], out[1, :, 4:], rtol=0, atol=1e-6)
    assert np.abs(out[0, 100:, 4:]).max() > 1.0  # accelerations of the sines were tracked


# --- behaviour on signals -----------------------------------------------------------------

@pytest.mark.parametrize(("degrees", "L_", "process"), [((1, 2), 1e-3, "continuous"),
                                                        ((4, 2), 1e-3, "held"),
                                                        ((4,), 1e-3, "increment"),
                                                        ((8,), 0.05, "continuous")])
def test_exact_on_polynomials_of_degree_n(degrees, L_, process):
    """A polynomial of degree ≤ n is the chain without process noise: after the transient the
    estimates of y … y⁽ⁿ⁾ are exact to round-off (relative 1e-7), whatever q."""
    rng = np.random.default_rng(2)
    q = len(degrees)
    T = 400 * L_  # time unit of the polynomial: y stays O(1) over the run
    C = [rng.uniform(-1, 1, n + 1) for n in degrees]

    def deriv(i, t, d):
        n = degrees[i]
        return sum(C[i][m] * factorial(m) / factorial(m - d) * t ** (m - d) / T**m
                   for m in range(d, n + 1))

    qs = [1e-4 / L_ ** (2 * n + 1) * 1e-8 for n in degrees]  # ρ = 1e-4, R = 1e-8: s ≈ 0.2-0.4
    obs = KF.build([_params(qs, process)], _ctx(degrees, 1, 1e-4, L_))
    obs.reset(np.array([[deriv(i, 0.0, 0) for i in range(q)]]))
    K = 400
    for k in range(1, K + 1):
        obs.update(np.array([[deriv(i, k * L_, 0) for i in range(q)]]), np.zeros((1, q)))
    t, o = K * L_, 0
    for i, n in enumerate(degrees):
        gain = obs.gains[0][i].K
        y_max = max(abs(deriv(i, k * L_, 0)) for k in range(K + 1))
        est = np.concatenate([obs.z_hat[0, o:o + n], obs.d_hat[0, i:i + 1]])
        for d in range(n + 1):  # round-off: a few ulps of y amplified by the gain
            ref = deriv(i, t, d)
            tol = 1e-9 * abs(ref) + 1e3 * np.finfo(float).eps * y_max * abs(gain[d])
            assert abs(est[d] - ref) <= tol, (i, d, est[d], ref, tol)
        o += n
    assert obs.a_hat is obs.d_hat and not obs.input_aware and obs.x_hat is None


def _simulate_chain(n, q, R, process, B, steps, rng):
    """B independent chains of n + 1 integrators with the modelled noises (sampled exactly):
    out: x (steps, B, n + 1), y (steps, B)."""
    F, Q = KF.chain_model(n, L, q, process)
    t = np.array([L**i / factorial(i) for i in range(n + 1)])  # w = t x is well scaled
    lam, V = np.linalg.eigh(Q * np.outer(t, t))
    S = (V * np.sqrt(np.clip(lam, 0, None))) / t[:, None]
    x = np.zeros((steps, B, n + 1))
    for k in range(1, steps):
        x[k] = x[k - 1] @ F.T + rng.standard_normal((B, n + 1)) @ S.T
    return x, x[:, :, 0] + np.sqrt(R) * rng.standard_normal((steps, B))


@pytest.mark.parametrize(("n", "process"), [(2, "continuous"), (2, "held"), (4, "continuous"),
                                            (3, "increment")])
def test_error_covariance_matches_riccati_in_a_monte_carlo_run(n, process):
    """Chains simulated with the modelled noises, filtered in one batch: the sample covariance
    of x̂ − x (after the transient) is the Riccati posterior P⁺ (variances within 6 %,
    correlations within 0.05), and the innovation's variance is P⁻₀₀ + R."""
    rng = np.random.default_rng(3)
    R, B, steps, skip = 1e-6, 400, 2500, 500
    q = 1e-4 * R / L ** (2 * n + 1)  # ρ = 1e-4
    x, y = _simulate_chain(n, q, R, process, B, steps, rng)
    obs = KF.build([_params(q, process)] * B, _ctx((n,), B, np.sqrt(R)))
    obs.reset(y[0][:, None])
    err, innov = [], []
    for k in range(1, steps):
        prior0 = obs.get_state() @ KF.chain_model(n, L)[0][0]
        obs.update(y[k][:, None], np.zeros((B, 1)))
        if k >= skip:
            est = np.concatenate([obs.z_hat, obs.d_hat], axis=1)
            err.append(est - x[k])
            innov.append(y[k] - prior0)
    E = np.concatenate(err)
    C = E.T @ E / len(E)
    P = obs.gains[0][0].P_post
    np.testing.assert_allclose(np.diag(C) / np.diag(P), 1.0, atol=0.06)
    d = np.sqrt(np.diag(P))
    np.testing.assert_allclose(C / np.outer(d, d), P / np.outer(d, d), atol=0.05)
    v = np.var(np.concatenate(innov))
    assert v / (obs.gains[0][0].P_prior[0, 0] + R) == pytest.approx(1.0, abs=0.04)


def test_batched_lanes_with_different_q_equal_single_runs():
    """B = 3 lanes with their own q, process and measurement variance give exactly the
    single-lane filters' estimates."""
    rng = np.random.default_rng(4)
    ps = [_params(1e12), _params([1e16, 1e9], "held"), _params(1e20, "increment", r=3e-5)]
    ms = np.array([[4e-4, 4e-4], [1e-3, 2e-4], [0.0, 0.0]])
    batch = KF.build(ps, _ctx((4, 4), 3, ms))
    singles = [KF.build([p], _ctx((4, 4), 1, ms[b])) for b, p in enumerate(ps)]
    Y = np.cumsum(1e-3 * rng.standard_normal((400, 3, 2)), axis=0)
    batch.reset(Y[0])
    for b, s in enumerate(singles):
        s.reset(Y[0, b:b + 1])
    Ks = [{tuple(g.K) for g in lane} for lane in batch.gains]
    assert [len(k) for k in Ks] == [1, 2, 1] and len(set.union(*Ks)) == 4  # lanes differ
    for y in Y[1:]:
        batch.update(y, np.zeros((3, 2)))
        for b, s in enumerate(singles):
            s.update(y[b:b + 1], np.zeros((1, 2)))
            np.testing.assert_array_equal(batch.z_hat[b], s.z_hat[0])
            np.testing.assert_array_equal(batch.d_hat[b], s.d_hat[0])


@pytest.mark.parametrize("B", [1, 2])
def test_state_round_trip_and_outputs_are_the_state(B):
    """get_state → update → set_state → update repeats the estimates bit for bit; set_state
    alone emits ẑ and d_hat (the carried state is exactly [ẑ, y⁽ⁿ⁾])."""
    obs = KF.build([_params(1e14)] * B, _ctx((4, 4), B, 4e-4))
    z_ref, d_ref = obs.z_hat, obs.d_hat
    obs.reset(np.full((B, 2), 0.3))
    np.testing.assert_array_equal(obs.z_hat, np.tile([0.3, 0, 0, 0, 0.3, 0, 0, 0], (B, 1)))
    for k in range(50):
        obs.update(np.full((B, 2), 0.3 + 1e-3 * k**2), np.zeros((B, 2)))
    s = obs.get_state()
    assert s.shape == (B, 10)
    obs.update(np.full((B, 2), 0.31), np.zeros((B, 2)))
    after = (obs.z_hat.copy(), obs.d_hat.copy())
    obs.set_state(np.zeros_like(s))
    assert not obs.z_hat.any()
    obs.set_state(s)
    np.testing.assert_array_equal(np.concatenate([obs.z_hat, obs.d_hat], 1), s)
    obs.update(np.full((B, 2), 0.31), np.zeros((B, 2)))
    np.testing.assert_array_equal(obs.z_hat, after[0])
    np.testing.assert_array_equal(obs.d_hat, after[1])
    assert obs.z_hat is z_ref and obs.d_hat is d_ref  # updated in place


# --- the scenario: sensor, CLI ------------------------------------------------------------

def _scenario(tmp_path, variants, **over):
    f = short_scenario(FLEXJOINT, tmp_path, 0.2, variants=variants, **over)
    return scenario.load(f), f


def _built(tmp_path, obs_entry, **over):
    sc, _ = _scenario(tmp_path, [{"name": "k", "observer": obs_entry}], **over)
    return runner.build([(sc, sc.variants[0])]).observer


def test_measurement_variance_comes_from_the_scenarios_sensor(tmp_path):
    """R is the sensor's σ² + Δ²/12: a coarser resolver raises it (and lowers the gain), noise
    adds to it, an exact sensor takes the floor, and ``r`` overrides all."""
    entry = {"kind": "kalman", "q": 1e15}
    base = _built(tmp_path, entry)
    assert base.R[0, 0] == pytest.approx(RESOLVER_VAR, rel=1e-12)
    coarse = _built(tmp_path, entry, **{"sensor.resolver.counts_per_rev": 1024})
    assert coarse.R[0, 0] == pytest.approx(16 * RESOLVER_VAR, rel=1e-12)
    Kb, Kc = base.gains[0][0].K, coarse.gains[0][0].K
    assert np.all(Kc < Kb)  # a noisier measurement is trusted less
    noisy = _built(tmp_path, entry, **{"sensor.noise_std": [1e-3]})
    assert noisy.R[0, 0] == pytest.approx(RESOLVER_VAR + 1e-6, rel=1e-12)
    exact = _built(tmp_path, entry, sensor={"seed": 0})
    assert exact.R[0, 0] == KF.MEAS_STD_FLOOR**2
    over = _built(tmp_path, {**entry, "r": 5e-4})  # a standard deviation, rad: R = r²
    assert over.R[0, 0] == pytest.approx(2.5e-7, rel=1e-15)
    np.testing.assert_allclose(over.gains[0][0].K,
                               KF.chain_gain(4, L, 1e15, 2.5e-7).K, rtol=1e-12)


def test_kind_is_registered_with_its_tuned_parameter():
    k = registry.kinds("observer")["kalman"]
    assert k.tune is not None and k.tune.key == "q" and k.tune.hi / k.tune.lo >= 1e30
    assert "§12.4" in k.doc and [p.name for p in k.params] == ["q", "r", "process"]


def test_runs_through_the_cli_and_analyze_gives_a_spectral_radius(tmp_path):
    vs = [{"name": "oracle", "observer": {"kind": "oracle"}},
          {"name": "kalman", "observer": {"kind": "kalman", "q": 1e20}},
          {"name": "kalman-held", "observer": {"kind": "kalman", "q": [1e18],
                                               "process": "held"}}]
    _, f = _scenario(tmp_path, vs)
    proc = run_cli("run", str(f), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    assert "kalman-held" in proc.stdout
    proc = run_cli("analyze", str(f), "--json")
    assert proc.returncode == 0, proc.stderr
    res = [r for r in json.loads(proc.stdout)["results"] if r["variant"].startswith("kalman")]
    assert len(res) == 4
    for r in res:
        assert np.isfinite(r["spectral_radius"]) and r["spectral_radius"] > 0.5
        assert r["stable"] == (r["verdict"] == "stable")  # certified only (theory §14)
        assert r["verdict"] != ("stable" if r["spectral_radius"] > 1 else "unstable")
    # q = 1e20 (bandwidth ≈ 3000 rad/s at this resolver) keeps IOLC stable: 0.996 / 0.998
    # (ρ < 1; the certificate may leave it undecided, docs/theory.md §14)
    assert all(r["spectral_radius"] < 1 and r["verdict"] != "unstable"
               for r in res if r["variant"] == "kalman")


@pytest.mark.parametrize(("obs", "needles"), [
    ({"kind": "kalman"}, ["observer.q", "required"]),
    ({"kind": "kalman", "q": 0}, ["observer.q", "must be > 0"]),
    ({"kind": "kalman", "q": [1, 2]}, ["observer.q", "expected 1 values"]),
    ({"kind": "kalman", "q": 1e10, "r": -1}, ["observer.r", "must be in [1e-150, 1e+150]"]),
    ({"kind": "kalman", "q": 1e10, "process": "white"}, ["observer.process", "continuous"]),
    ({"kind": "kalman", "q": 1e10, "qq": 1}, ["unknown key"]),
    ({"kind": "kalman", "q": 1e60, "r": 1e-15, "process": "increment"}, ["observer.q",
                                                                          "rank one"]),
])
def test_bad_parameters_are_refused_with_one_line(tmp_path, obs, needles):
    from tdo_mj.base.errors import UserError

    with pytest.raises(UserError) as e:
        sc, _ = _scenario(tmp_path, [{"name": "k", "observer": obs}])
        runner.build([(sc, sc.variants[0])])
    assert "\n" not in str(e.value)
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_bad_parameter_exits_2_through_the_cli(tmp_path):
    d = yaml.safe_load(short_scenario(FLEXJOINT, tmp_path, 0.1).read_text())
    d["variants"] = [{"name": "k", "observer": {"kind": "kalman", "q": -1}}]
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(d))
    assert_one_line_error(run_cli("run", str(f), "--out", str(tmp_path / "o")), "observer.q",
                          "must be > 0")
