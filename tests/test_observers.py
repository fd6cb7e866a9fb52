"""[observers] TDO, gain design, error bounds, numerical differentiation (issue 3, Show 1-6)."""

import json

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from tdo_mj.base.errors import UserError
from tdo_mj.parts.observers import design as D
from tdo_mj.parts.observers import gains as G
from tdo_mj.parts.observers.numdiff import NumericalDifferentiator
from tdo_mj.parts.observers.oracle import Oracle
from tdo_mj.parts.observers.tdo import TimeDelayObserver
from tdo_mj.parts.plants import AnalyticPlant
from tdo_mj.parts.robots import flexarm, gobcf

L = 1e-3


# --- Show 1: the gain design returns the paper's gains --------------------------------------

@pytest.mark.parametrize("K", [G.K1_PAPER, G.K2_PAPER], ids=["sub1", "sub2"])
def test_design_from_paper_poles_returns_paper_gains(K):
    poles = D.error_poles(K, 0.8, L)
    sols = D.design(list(poles), L)
    match = [s for s in sols if abs(s.alpha - 0.8) < 1e-9]
    assert len(match) == 1
    np.testing.assert_allclose(match[0].K, K, rtol=1e-9)
    for s in sols:  # every solution reproduces the requested poles
        np.testing.assert_allclose(s.poles, D._sorted(poles), rtol=1e-6)
        assert 0 < s.alpha < 1 and all(np.isreal(s.K))


def test_spec_pole_values():
    np.testing.assert_allclose(D.error_poles(G.K1_PAPER, 0.8, L).real,
                               [-263.9, -212.8, -74.3, -74.3, -4.8], atol=0.06)
    p2 = D.error_poles(G.K2_PAPER, 0.8, L)
    np.testing.assert_allclose(sorted(p2.real), [-344.0, -249.5, -16.3, -16.3, -3.9], atol=0.05)
    assert D.error_poles(G.K2_AS_PRINTED, 0.8, L).real.max() == pytest.approx(24.36, abs=0.05)


def test_augmented_matrix_has_the_error_poles():
    A = D.augmented_error_matrix(G.K1_PAPER, 0.8, L)
    np.testing.assert_allclose(D._sorted(np.linalg.eigvals(A)), D.error_poles(G.K1_PAPER, 0.8, L),
                               rtol=1e-9)


def test_infeasible_pole_set_is_refused_with_reason():
    with pytest.raises(UserError, match="A1² ≥ 4·A2"):
        D.design([-3, -3, -3], L)
    sols = D.design([-1000, -100, -150], L)  # spread: one fast pole acts as the filter
    assert len(sols) >= 1


# --- Show 2: error decay rate, steady error, Theorem 1 ---------------------------------------

def _drive(obs, f, T, warm=False):
    """Feed y = f(t)[0]; out: t, error ẑ − z (z from f's derivatives), d − y⁽ⁿ⁾."""
    z0 = np.array(f(0.0)[:4])
    obs.reset(np.array([[z0[0]]]), z0=z0[None] if warm else None)  # one lane
    ts, E, Ed = [], [], []
    for k in range(1, round(T / L) + 1):
        t = k * L
        obs.update(np.array([[f(t)[0]]]), np.zeros((1, 1)))
        ts.append(t)
        E.append(obs.z_hat[0] - np.array(f(t)[:4]))
        Ed.append(obs.d_hat[0, 0] - f(t - L)[4])
    return np.array(ts), np.array(E), np.array(Ed)


def _cubic(t):
    return (1 + 2 * t + 3 * t**2 + t**3, 2 + 6 * t + 3 * t**2, 6 + 6 * t, 6.0, 0.0)


def _sines(t, w=(1.0, 2.3), amp=(1.0, 0.5)):
    return tuple(sum(a * w_**j * np.sin(w_ * t + j * np.pi / 2)
                     for a, w_ in zip(amp, w, strict=True))
                 for j in range(5))


def _slowest_rate():
    return -max(D.error_poles(G.K1_PAPER, 0.8, L).real)


@pytest.mark.parametrize("signal", ["cubic", "sines"])
def test_error_decays_at_slowest_design_pole(signal):
    f = _cubic if signal == "cubic" else _sines
    t, E, _ = _drive(TimeDelayObserver([G.K1_PAPER], [0.8], L, 1), f, 3.0)
    if signal == "sines":  # remove the driven (steady) part: a warm-started twin's error
        _, Ew, _ = _drive(TimeDelayObserver([G.K1_PAPER], [0.8], L, 1), f, 3.0, warm=True)
        E = E - Ew
    win = (t > 1.0) & (t < 3.0)
    rate = -np.polyfit(t[win], np.log(np.abs(E[win, 0])), 1)[0]
    print(f"{signal}: fitted decay {rate:.4f} /s, slowest design pole {_slowest_rate():.4f}")
    assert rate == pytest.approx(_slowest_rate(), rel=0.10)


def test_steady_error_for_constant_fourth_derivative():
    """y = a t⁴/24: e1 → (1−α) a / K_n (docs/theory.md §4: −4.1129e-5 for a = 1000). The
    forward-Euler update adds a lag of about jL/2 to state j+1; the derived discrete values
    are checked."""
    a = 1000.0

    def f(t):
        return (a * t**4 / 24, a * t**3 / 6, a * t**2 / 2, a * t, a)

    t, E, _Ed = _drive(TimeDelayObserver([G.K1_PAPER], [0.8], L, 1), f, 20.0)
    ss = D.steady_error(G.K1_PAPER, 0.8, a)
    assert ss[0] == pytest.approx(-4.1129e-5, rel=1e-4)
    assert E[-1, 0] == pytest.approx(ss[0], rel=1e-3)
    tf = t[-1]
    # discrete lags (docs/theory.md §4): ẑ2 + (L/2) ÿ, ẑ3 + L y⁽³⁾ + ss, ẑ4 + (3/2) L a + ss
    assert E[-1, 1] == pytest.approx(L / 2 * a * tf**2 / 2, rel=1e-3)
    assert E[-1, 2] == pytest.approx(L * a * tf + ss[2], rel=1e-3)
    assert E[-1, 3] == pytest.approx(ss[3] + 1.5 * L * a, rel=1e-2)
    # top-state quasi-static error = (Σ 1/p) a over the error poles (exactly: the s¹ over the
    # s⁰ coefficient). The cruder −(Σ 1/|p|) a is equal only for real poles: 0.2244 vs 0.2312.
    assert ss[3] == pytest.approx(np.sum(1 / D.error_poles(G.K1_PAPER, 0.8, L)).real * a,
                                  rel=1e-9)


def _theorem1_check(E, dz_top, K, alpha):
    """Measured P, Ψ, Φ from the run → Theorem 1 on the last half of it.

    Measured finding: the steady bound (eq. 19) holds for the state error [e1..e_n]; the
    augmented component ė_n (the error of d) can exceed it when y⁽ⁿ⁾ varies faster than the
    observer's slow pole (the arm's spring modes) — eq. 39 is a quasi-static argument. The
    ball radius δ (eq. 18, ‖T⁻¹‖‖T‖ ~ 1e8 here) bounds the whole augmented error."""
    e_aug = np.column_stack([E, np.gradient(E[:, -1], L)])
    th = D.theorem1_measured(E, dz_top, K, alpha, L)
    P_, Psi, Phi = th["P"], th["Psi"], th["Phi"]
    half = len(E) // 2
    worst = np.linalg.norm(E[half:], axis=1).max()
    worst_aug = np.linalg.norm(e_aug[half:], axis=1).max()
    print(f"  P={P_:.3g} Ψ={Psi:.3g} Φ={Phi:.3g}: max ‖e‖ {worst:.3g}, max ‖ẽ‖ (with ė_n) "
          f"{worst_aug:.3g}, steady bound {th['steady_bound']:.3g}, δ {th['delta']:.3g}")
    assert worst < th["steady_bound"]
    assert worst_aug < th["delta"]
    return worst, th


@pytest.mark.parametrize("signal", ["cubic", "sines", "quartic"])
def test_theorem1_steady_bound_holds(signal):
    def quartic(t):
        return (t**4 / 24 * 50, t**3 / 6 * 50, t**2 / 2 * 50, t * 50, 50.0)

    f = {"cubic": _cubic, "sines": _sines, "quartic": quartic}[signal]
    t, E, _Ed = _drive(TimeDelayObserver([G.K1_PAPER], [0.8], L, 1), f, 4.0)
    y4 = np.array([f(tt)[4] for tt in t])
    worst, th = _theorem1_check(E, y4, G.K1_PAPER, 0.8)
    print(f"{signal}: max ‖ẽ‖ {worst:.3g} < bound {th['steady_bound']:.3g}")


# --- Show 3: numerical differentiation exact on polynomials -----------------------------------

def test_backward_differences_exact_on_polynomials():
    rng = np.random.default_rng(0)
    n = 4
    nd = NumericalDifferentiator((n,), L)
    for deg in range(n + 1):
        c = rng.normal(size=deg + 1)
        poly = np.polynomial.Polynomial(c)
        t0 = 0.37
        nd.reset(np.array([[poly(t0 - n * L)]]))
        for k in range(n, -1, -1):
            nd.update(np.array([[poly(t0 - k * L)]]), np.zeros((1, 1)))
        got = np.concatenate([nd.z_hat[0], nd.d_hat[0]])
        for j in range(n + 1):
            if j >= deg:  # ∇ʲ/Lʲ is exact for degree ≤ j
                assert got[j] == pytest.approx(poly.deriv(j)(t0), abs=1e-7 * 10 ** (2 * j))
            if j == deg - 1 and j > 0:  # degree j+1: exact at t − jL/2
                assert got[j] == pytest.approx(poly.deriv(j)(t0 - j * L / 2),
                                               rel=1e-6, abs=1e-6 * 10 ** (2 * j))


# --- Show 4: quantised sinusoid: TDO vs backward differences -----------------------------------

def _quantised_sine_rms(freq, amp=0.5, counts=4096, gear=100, T=4.0):
    q = 2 * np.pi / (counts * gear)
    w = 2 * np.pi * freq
    obs = [TimeDelayObserver([G.K1_PAPER], [0.8], L, 1), NumericalDifferentiator((4,), L)]
    for o in obs:
        o.reset(np.array([[0.0]]))
    err = [[], []]
    for k in range(1, round(T / L) + 1):
        t = k * L
        y = np.array([[np.round(amp * np.sin(w * t) / q) * q]])
        acc = -amp * w**2 * np.sin(w * t)
        for i, o in enumerate(obs):
            o.update(y, np.zeros((1, 1)))
            if t > 1.5:  # after the TDO's slowest transient (−4.8/s) has died
                err[i].append(o.z_hat[0, 2] - acc)
    return [float(np.sqrt(np.mean(np.square(e)))) for e in err]


def test_tdo_beats_backward_differences_on_quantised_sine():
    rows = {}
    for f in (0.5, 1.0, 2.0, 5.0):
        tdo, nd = _quantised_sine_rms(f)
        rows[f] = (tdo, nd, nd / tdo)
        print(f"{f:>4} Hz: TDO acc RMS {tdo:.4g}, backward diff {nd:.4g}, ratio {nd / tdo:.1f}")
    assert rows[0.5][2] >= 50
    assert rows[0.5][2] > rows[5.0][2]  # the advantage shrinks as the frequency rises


# --- Show 5: on the analytic arm, within the Theorem 1 bound ---------------------------------

def test_tdo_on_analytic_arm_within_theorem1_bound():
    P = flexarm.PAPER
    plant = AnalyticPlant("flexarm", P, 1e-4)
    x0 = flexarm.static_rest_state(0.3, P)
    plant.reset(x0)
    tdo = TimeDelayObserver([G.K1_PAPER, G.K2_PAPER], [0.8, 0.8], L, 2)
    oracle = Oracle(flexarm.ROBOT, P)
    y = plant.link_angles()[None]
    tdo.reset(y)
    oracle.reset(y, x0[None])
    u_hold = flexarm.static_torque(0.3, P)
    Z, Zt, D4 = [], [], []
    u_prev = np.zeros(2)
    for k in range(3000):
        t = k * L
        u = u_hold + np.array([3 * np.sin(2 * t), 4 * np.sin(3 * t + 1)])
        if k > 0:
            x = plant.state()[None]
            tdo.update(plant.link_angles()[None], u_prev[None])
            oracle.update(plant.link_angles()[None], u_prev[None], x)
            Z.append(tdo.z_hat[0].copy())
            Zt.append(oracle.z_hat[0].copy())
            D4.append(oracle.d_hat[0].copy())
        plant.set_torque(u)
        plant.step(10)
        u_prev = u
    Z, Zt, D4 = map(np.array, (Z, Zt, D4))
    for i, K in enumerate((G.K1_PAPER, G.K2_PAPER)):
        E = Z[:, 4 * i:4 * i + 4] - Zt[:, 4 * i:4 * i + 4]
        worst, th = _theorem1_check(E, D4[:, i], K, 0.8)
        print(f"link {i + 1}: max ‖ẽ‖ {worst:.3g} < Theorem 1 bound {th['steady_bound']:.3g}")


def test_oracle_matches_canonical_form():
    P = flexarm.PAPER
    x = flexarm.static_rest_state(0.2, P) + 0.01
    o = Oracle(flexarm.ROBOT, P)
    o.reset(x[None, [0, 2]], x[None])
    np.testing.assert_array_equal(o.z_hat[0], gobcf.v(x, P))


# --- input-aware form ------------------------------------------------------------------------

def test_input_aware_tdo_with_zero_gain_is_the_paper_form():
    a = TimeDelayObserver([G.K1_PAPER], [0.8], L, 1)
    b = TimeDelayObserver([G.K1_PAPER], [0.8], L, 1, input_gain=lambda y: np.zeros((1, 1)))
    rng = np.random.default_rng(1)
    for o in (a, b):
        o.reset(np.array([[0.1]]))
    for _ in range(200):
        y, u = rng.normal(size=(1, 1)), rng.normal(size=(1, 1))
        a.update(y, u)
        b.update(y, u)
    np.testing.assert_array_equal(a.z_hat, b.z_hat)
    np.testing.assert_array_equal(a.d_hat, a.a_hat)


def test_input_aware_tdo_follows_input_within_one_sample():
    """y⁽ⁿ⁾ = b u on a chain of integrators: the IA form's d answers a step of u at once."""
    b = 3.0
    obs = TimeDelayObserver([G.K1_PAPER], [0.8], L, 1, input_gain=lambda y: np.array([[b]]))
    obs.reset(np.array([[0.0]]))
    obs.update(np.array([[0.0]]), np.array([[2.0]]))
    assert obs.d_hat[0, 0] == pytest.approx(b * 2.0)
    assert obs.a_hat[0, 0] == pytest.approx(0.0)


def test_alpha_out_of_range_is_refused():
    with pytest.raises(ValueError, match=r"alpha\[0\]"):
        TimeDelayObserver([G.K1_PAPER], [1.2], L, 1)


# --- Show 6 and the command -----------------------------------------------------------------

def test_design_gains_command_prints_and_json():
    poles = [D.format_pole(p) for p in D.error_poles(G.K1_PAPER, 0.8, L)]
    proc = run_cli("design-gains", "--poles", *poles, "--L", "0.001")
    assert proc.returncode == 0, proc.stderr
    assert "alpha = 0.8" in proc.stdout and "steady-state factor" in proc.stdout
    proc = run_cli("design-gains", "--poles", *poles, "--L", "0.001", "--json")
    doc = json.loads(proc.stdout)
    sol = min(doc["solutions"], key=lambda s: abs(s["alpha"] - 0.8))
    assert sol["alpha"] == pytest.approx(0.8, abs=1e-6)
    np.testing.assert_allclose(sol["K"], G.K1_PAPER, rtol=1e-5)
    assert len(sol["poles"]) == 5 and all(len(p) == 2 for p in sol["poles"])


@pytest.mark.parametrize("args,needle", [
    (["--poles", "-1", "--L", "0.001"], "--poles"),  # too few values
    (["--poles", "-1", "-2+1j", "-3", "--L", "0.001"], "conjugate"),  # odd number of complex
    (["--poles", "-1", "-2", "--L", "0"], "--L"),
    (["--poles", "-1", "-2", "--L", "-0.001"], "--L"),
    (["--poles", "-1", "abc", "--L", "0.001"], "not a number"),
    (["--poles", "-1", "-2", "--L", "fast"], "--L"),
    (["--poles", "-3", "-3", "-3", "--L", "0.001"], "no admissible solution"),
    (["--poles", "1", "-2", "--L", "0.001"], "left half-plane"),
])
def test_malformed_design_requests_exit_2(args, needle):
    assert_one_line_error(run_cli("design-gains", *args), needle)


def test_paper_form_update_allocates_no_arrays():
    import tracemalloc

    obs = TimeDelayObserver([G.K1_PAPER, G.K2_PAPER], [0.8, 0.8], L, 2)
    y, u = np.array([[0.1, 0.2]]), np.array([[1.0, 2.0]])
    obs.reset(y)
    for _ in range(10):
        obs.update(y, u)
    tracemalloc.start()
    snap0 = tracemalloc.take_snapshot()
    for _ in range(1000):
        obs.update(y, u)
    snap1 = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in snap1.compare_to(snap0, "filename") if s.size_diff > 0
                and "tdo_mj" in str(s.traceback))
    assert grown < 1000  # 1000 updates: nothing per update stays allocated in tdo_mj
