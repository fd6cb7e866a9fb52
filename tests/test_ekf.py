"""[observers] The extended Kalman filter on the robot model (docs/theory.md §12.6)."""

import json
from math import factorial

import numpy as np
import pytest
import yaml
from conftest import ROOT, run_cli, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.core import runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.contracts import Context
from tdo_mj.parts.observers.ekf import ExtendedKalmanFilter
from tdo_mj.parts.robots import ROBOTS
from tdo_mj.parts.robots.robot import stack_params

SCEN = ROOT / "scenarios"
L = 1e-3

# Starts away from rest (rates, spring deflections): the filter, which assumes rest at y(0),
# has a transient to converge from. Per robot: (scenario, x(0)).
CASES = {
    "flexjoint": ("flexjoint-iolc.yaml", [np.pi / 2, 0.2, np.pi / 2 + 1.5e-3, 0.1]),
    "scara": ("scara-tdc-paper.yaml", [0.0, 0.5, 0.0, -0.5]),
    "flexarm": ("flexarm-iolc-paper.yaml",
                [0.0, 0.1, np.pi / 2, -0.2, 5e-4, 0.1, np.pi / 2 - 1e-3, -0.2]),
}


def _scenario(tmp_path, robot: str, duration: float, observer: dict, **over):
    """out: the robot's shipped scenario on the analytic plant, an exact sensor, one variant
    with ``observer``, x(0) off rest."""
    base, x0 = CASES[robot]
    over = {"plant.backend": "analytic", "plant.physics_dt": 1e-4, "sensor": {},
            "initial_state": list(map(float, x0)),
            "variants": [{"name": "v", "observer": observer}], **over}
    return scenario.load(short_scenario(SCEN / base, tmp_path, duration, **over))


def _recorded(tmp_path, robot: str = "flexjoint", duration: float = 0.6):
    """out: (x (N, nx), y (N, 1, q), u (N, 1, p), scenario) of the robot's loop on true
    states (oracle observer; analytic plant, exact sensor, exact model) from x(0) off rest."""
    sc = _scenario(tmp_path, robot, duration, {"kind": "oracle"})
    tr = runner.run_variant(sc, sc.variants[0])
    return tr.x, tr.y_meas[:, None], tr.u[:, None], sc


def _offline(obs, Y: np.ndarray, U: np.ndarray, keep=("x_hat",)) -> dict:
    """Feed the filter a recorded Y (N, B, q), U (N, B, p).  out: {name: (N, B, …)} of the
    attributes ``keep`` per tick."""
    obs.reset(Y[0])
    out = {k: [getattr(obs, k).copy()] for k in keep}
    for k in range(1, len(Y)):
        obs.update(Y[k], U[k - 1])
        for name in keep:
            out[name].append(getattr(obs, name).copy())
    return {k: np.array(v) for k, v in out.items()}


def _rel(est: np.ndarray, true: np.ndarray, k0: int) -> np.ndarray:
    """out: per component, max |est − true| over ticks ≥ k0 over max |true| of the run."""
    return np.abs(est[k0:] - true[k0:]).max(0) / np.abs(true).max(0)


def _ekf(robot: str, params, q: float = 10.0, sigma: float = 0.0, **kw) -> ExtendedKalmanFilter:
    return ExtendedKalmanFilter(ROBOTS[robot], L, [params], np.array([q]),
                                np.full((1, ROBOTS[robot].q), sigma), np.array([0.05, 1.0]),
                                **kw)


# --- Exact model, exact sensor: the filter converges to the true state ----------------------

@pytest.mark.parametrize("robot", ["flexjoint", "scara", "flexarm"])
def test_exact_model_tracks_the_true_state(robot, tmp_path):
    """From rest at y(0) to the true (moving, deflected) state, then within 1e-6 of it
    after 0.5 s: what is left is RK4's error (two steps per period against the plant's
    ten). z = v(x̂) and d = y⁽ⁿ⁾ at x̂(k−1) are the oracle's definitions on the estimate;
    v amplifies the motor-side error by k/I, hence their looser 1e-5."""
    X, Y, U, sc = _recorded(tmp_path, robot, 0.8)
    r, p = sc.robot, sc.robot.paper
    out = _offline(_ekf(robot, p), Y, U, ("x_hat", "z_hat", "d_hat"))
    XH = out["x_hat"][:, 0]
    early, late = _rel(XH[:5], X[:5], 0), _rel(XH, X, 500)
    z_true = r.canonical(X, p)
    d_true = r.highest_derivative(X[:-1], U[:-1, 0], p)
    ez, ed = _rel(out["z_hat"][:, 0], z_true, 500), _rel(out["d_hat"][1:, 0], d_true, 500)
    print(f"{robot}: relative error, first 5 ticks {early.max():.3g}, after 0.5 s x "
          f"{np.array2string(late, precision=2)}, z {np.array2string(ez, precision=2)}, "
          f"d {np.array2string(ed, precision=2)}")
    assert early.max() > 1e-2  # a transient to converge from (the start is off rest)
    assert late.max() <= 1e-6
    assert ez.max() <= 1e-5
    assert ed.max() <= 1e-5


def test_in_the_loop_it_drives_iolc_like_the_true_state(tmp_path):
    """IOLC on x_hat from the rest the filter assumes: the run equals the true-state run
    (to the RK4 error of the filter's model, which v amplifies in z4 by k/I)."""
    runs = {}
    for kind in ("oracle", "ekf"):
        sc = _scenario(tmp_path, "flexjoint", 0.6, {"kind": kind}, initial_state="rest")
        runs[kind] = runner.run_variant(sc, sc.variants[0])
    a, b = runs["oracle"], runs["ekf"]
    assert not b.diverged
    y = a.y_true
    assert np.abs(y[-1] - y[0]).max() > 0.3  # it moved
    rel = np.abs(b.y_true - y).max() / np.abs(y).max()
    ez = _rel(b.z_hat, b.z_true, 0)
    print(f"in the loop: output difference {rel:.3g}, z_hat vs its true z {ez}")
    assert rel <= 1e-5
    assert ez.max() <= 1e-4


def test_modelling_error_makes_it_worse(tmp_path):
    X, Y, U, sc = _recorded(tmp_path)
    r, p = sc.robot, sc.robot.paper
    errs = {}
    for s in (1.0, 0.7):
        XH = _offline(_ekf("flexjoint", r.scale(p, s)), Y, U)["x_hat"][:, 0]
        errs[s] = _rel(XH, X, 300).max()
    print(f"relative state error after 0.3 s: model exact {errs[1.0]:.3g}, "
          f"model × 0.7 {errs[0.7]:.3g}")
    assert errs[1.0] <= 1e-6
    assert errs[0.7] > 1e3 * errs[1.0] and errs[0.7] > 1e-4


# --- Lanes: one object for B lanes equals B single runs ---------------------------------------

@pytest.mark.parametrize("jacobian", ["complex", "forward"])
def test_batched_equals_single(jacobian, tmp_path):
    _, Y, U, sc = _recorded(tmp_path)
    r, p = sc.robot, ROBOTS["flexjoint"].paper
    rng = np.random.default_rng(1)
    Yn = Y + 1e-4 * rng.standard_normal(Y.shape)  # noisy, so that q matters
    mps = [r.scale(p, s) for s in (0.9, 1.0, 1.1)]
    kind = registry.kinds("observer")["ekf"]
    params = [{"q": q, "r": None, "p0": [0.05, 1.0], "substeps": 2, "jacobian": jacobian}
              for q in (1.0, 1e2, 1e4)]
    ctx = Context(r, L, 3, p, mps, stack_params(mps), meas_std=np.full((3, 1), 1e-4))
    batch = kind.build(params, ctx)
    B_x = _offline(batch, np.repeat(Yn, 3, 1), np.repeat(U, 3, 1))["x_hat"]
    for i in range(3):
        one = kind.build([params[i]], ctx.lane(i))
        X1 = _offline(one, Yn, U)["x_hat"][:, 0]
        np.testing.assert_allclose(B_x[:, i], X1, rtol=1e-12, atol=1e-12 * np.abs(X1).max())
        for name in ("z_hat", "d_hat", "a_hat"):
            a, b = getattr(batch, name)[i], getattr(one, name)[0]
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        s1, sb = one.get_state()[0], batch.get_state()[i]
        np.testing.assert_allclose(sb, s1, rtol=1e-12, atol=1e-12 * np.abs(s1).max())
    assert not np.allclose(B_x[-1, 0], B_x[-1, 2], rtol=1e-9)  # the lanes do differ


# --- The carried state ------------------------------------------------------------------------

def test_state_round_trip_is_exact(tmp_path):
    _, Y, U, sc = _recorded(tmp_path)
    a, b = (_ekf("flexjoint", sc.robot.paper, sigma=1e-4) for _ in range(2))
    _offline(a, Y[:50], U[:50])
    s = a.get_state()
    assert s.shape == (1, 4 + 10)  # x̂, the lower triangle of C
    b.reset(Y[0])
    b.set_state(s)
    np.testing.assert_array_equal(b.get_state(), s)
    np.testing.assert_array_equal(b.z_hat, a.z_hat)
    for k in range(50, 60):  # the same state and inputs: the same future, bit for bit
        a.update(Y[k], U[k - 1])
        b.update(Y[k], U[k - 1])
        for name in ("x_hat", "z_hat", "d_hat", "a_hat"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    P = a.P[0]
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


def _expm(A: np.ndarray, terms: int = 30) -> np.ndarray:
    return sum(np.linalg.matrix_power(A, j) / factorial(j) for j in range(terms))


def test_transition_jacobian_matches_the_analytic_one():
    """Φ of the flexible joint against exp(A L), A = ∂f/∂x written out by hand, at a state
    where A is stationary to first order (q1 = q̇1 = 0): Φ of m RK4 steps converges to it
    at RK4's fourth order (×1/16 per halving of the step); forward differences agree."""
    r = ROBOTS["flexjoint"]
    p = r.paper
    x, u = np.array([[0.0, 0.0, 0.02, 0.3]]), np.array([[0.2]])
    A = np.array([[0, 1, 0, 0], [-(p.mgl + p.k) / p.I, 0, p.k / p.I, 0],
                  [0, 0, 0, 1], [p.k / p.J, 0, -p.k / p.J, 0]])
    E = _expm(A * L)
    scale = np.abs(E).max()
    err = {}
    for m in (8, 16, 32):
        obs = _ekf("flexjoint", p, substeps=m)
        F, Phi = obs.propagate(x, u)
        err[m] = np.abs(Phi[0] - E).max() / scale
        xf, h = x[0].copy(), L / m  # F against an independent RK4 on the state alone
        for _ in range(m):
            k1 = r.dynamics(xf, u[0], p)
            k2 = r.dynamics(xf + h / 2 * k1, u[0], p)
            k3 = r.dynamics(xf + h / 2 * k2, u[0], p)
            k4 = r.dynamics(xf + h * k3, u[0], p)
            xf = xf + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(F[0], xf, rtol=1e-14, atol=1e-15)
    print(f"|Φ − exp(AL)| / max|exp(AL)|: {err}")
    assert err[32] < 1e-9
    assert 12 < err[8] / err[16] < 20 and 12 < err[16] / err[32] < 20
    fwd = _ekf("flexjoint", p, substeps=32, jacobian="forward").propagate(x, u)[1][0]
    np.testing.assert_allclose(fwd, obs.propagate(x, u)[1][0], rtol=0, atol=1e-6 * scale)


# --- Statistics: with Gaussian noise the covariance describes the error -----------------------

def test_covariance_is_consistent_with_the_error(tmp_path):
    """Mean NEES (x̂ − x)ᵀ P⁻¹ (x̂ − x) over the last half of the run, white Gaussian
    measurement noise of the std the filter is told, the model exact and q negligible (the
    truth has no process noise): ≈ nx = 4 (measured over 8 seeds: 3.6; each seed's own mean
    spreads 2 … 6.5, the samples being correlated in time). P ten times too small or too
    large would put it near 40 or 0.4."""
    X, Y, U, sc = _recorded(tmp_path)
    sigma = 1e-4
    per_seed = []
    for seed in range(8):
        Yn = Y + sigma * np.random.default_rng(seed).standard_normal(Y.shape)
        obs = _ekf("flexjoint", sc.robot.paper, q=1e-8, sigma=sigma)
        obs.reset(Yn[0])
        nees = []
        for k in range(1, len(Y)):
            obs.update(Yn[k], U[k - 1])
            if k >= len(Y) // 2:
                e = obs.x_hat[0] - X[k]
                nees.append(e @ np.linalg.solve(obs.P[0], e))
        per_seed.append(np.mean(nees))
    m = float(np.mean(per_seed))
    print(f"mean NEES {m:.3f} (nx = 4); per seed {np.round(per_seed, 2)}")
    assert 2.5 < m < 6.0


# --- The scenario kind --------------------------------------------------------------------

def test_cli_runs_the_ekf_and_analyze_linearises_it(tmp_path):
    f = short_scenario(SCEN / "flexjoint-iolc.yaml", tmp_path, 0.3, variants=[
        {"name": "oracle", "observer": {"kind": "oracle"}},
        {"name": "ekf", "observer": {"kind": "ekf", "q": 10.0}}])
    proc = run_cli("run", str(f), "--out", str(tmp_path / "out"), "--no-rrd", "--no-mcap")
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith("ekf "))
    assert "diverged" not in row and "failed" not in row, proc.stdout
    proc = run_cli("analyze", str(f), "--json")
    assert proc.returncode == 0, proc.stderr
    res = {(r["variant"], r["point"]): r for r in json.loads(proc.stdout)["results"]}
    for point in ("start", "target"):
        ekf, actual = res[("ekf", point)], res[("oracle", point)]
        print(point, ekf["spectral_radius"], actual["spectral_radius"], ekf["residual"])
        assert ekf["residual"] < 1e-10
        # the loop on the filter's estimate keeps the true-state loop's slowest modes
        # measured 1.8e-7 (OpenBLAS Haswell), 1.9e-7 (Sandybridge); the EKF loop's radius
        # moves 4.5e-8 between the two. A model-error bound (×500), not a round-off one
        assert ekf["spectral_radius"] == pytest.approx(actual["spectral_radius"], abs=1e-4)
        assert ekf["spectral_radius"] < 1.0


def test_bad_parameters_are_one_line_errors():
    where = registry.Where(ROBOTS["flexjoint"], L)
    kind = registry.kinds("observer")["ekf"]
    with pytest.raises(UserError, match=r"observer\.jacobian: expected one of complex, forward"):
        registry.parse_params(kind, {"jacobian": "central"}, "observer", where)
    with pytest.raises(UserError, match=r"observer\.q: must be > 0"):
        registry.parse_params(kind, {"q": 0}, "observer", where)
    ok = registry.parse_params(kind, {}, "observer", where)
    assert ok == {"q": 10.0, "r": None, "p0": [0.01, 0.1], "substeps": 2,
                  "jacobian": "complex"}
    assert kind.tune.key == "q" and kind.tune.lo < 10.0 < kind.tune.hi


def test_yaml_variant_is_accepted(tmp_path):
    d = yaml.load((SCEN / "flexjoint-iolc.yaml").read_text(), Loader=scenario.YamlLoader)
    d["plant"]["model"] = str(ROOT / "assets" / "flexjoint.xml")
    d["variants"] = [{"name": "ekf", "observer": {"kind": "ekf", "q": 100, "r": 1e-4,
                                                   "p0": [0.1, 2], "substeps": 2,
                                                   "jacobian": "forward"}}]
    sc = scenario.parse(d, base=SCEN)
    assert sc.variants[0].observer.params["substeps"] == 2


def test_a_lane_that_breaks_does_not_stop_the_others(tmp_path):
    """A diverged lane (its measurement NaN, then inf) goes NaN; the others go on as their
    single runs (a batched sweep keeps calling update on every lane)."""
    _, Y, U, sc = _recorded(tmp_path, duration=0.1)
    p = sc.robot.paper
    batch = ExtendedKalmanFilter(sc.robot, L, [p] * 3, np.full(3, 10.0), np.full((3, 1), 1e-4),
                                 np.array([0.05, 1.0]))
    Yb = np.repeat(Y, 3, 1)
    Yb[40:60, 1], Yb[60:, 1] = np.nan, np.inf
    with np.errstate(all="ignore"):  # as in the loop
        out = _offline(batch, Yb, np.repeat(U, 3, 1))["x_hat"]
    one = _offline(_ekf("flexjoint", p, sigma=1e-4), Y, U)["x_hat"][:, 0]
    assert np.isnan(out[-1, 1]).all()
    for i in (0, 2):
        np.testing.assert_allclose(out[:, i], one, rtol=1e-12, atol=1e-12 * np.abs(one).max())


def test_cholesky_of_a_broken_lane_is_nan():
    from tdo_mj.parts.observers.ekf import cholesky

    P = np.stack([np.diag([4.0, 9.0]), -np.eye(2), np.array([[2.0, 1.0], [1.0, 2.0]])])
    C = cholesky(P)
    assert np.isnan(C[1]).all()
    for i in (0, 2):
        np.testing.assert_allclose(C[i] @ C[i].T, P[i], rtol=1e-15)


@pytest.mark.parametrize("robot", ["flexjoint", "scara", "flexarm"])
def test_rest_state_is_a_fixed_point_of_the_update(robot):
    """rest_state (DARE for the covariance, Newton for the estimate) gives the carried state
    one update at that y, u leaves where it is, with the plant's model and a 4096-count
    resolver's σ, and with a model off the plant's (×0.7) and σ = 1e-3 rad; the reset state,
    by contrast, moves (the Riccati transient). Measured: ≤ 7.9e-10 relative over q = 1e-4 …
    10 on the three robots (the covariance; the estimate ≤ 2e-13). With an exact sensor
    (R at its floor) the DARE is ill-conditioned (up to 0.9 relative on the arm): analyze's
    Newton polish then has to do the rest."""
    r = ROBOTS[robot]
    sc = scenario.load(SCEN / CASES[robot][0])
    _, p = runner.make_plant(sc)
    y = np.asarray(sc.reference.target, float)
    u = r.rest_torque(y, p)
    for params, sigma in ((p, 2 * np.pi / 4096 / 12 ** 0.5), (r.scale(p, 0.7), 1e-3)):
        obs = _ekf(robot, params, q=1e-2, sigma=sigma)
        s = obs.rest_state(y[None], u[None])
        obs.set_state(s)
        obs.update(y[None], u[None])
        scale = np.maximum(1.0, np.abs(s))
        assert np.max(np.abs(obs.get_state() - s) / scale) < 1e-8
        obs.reset(y[None])
        s0 = obs.get_state()
        obs.update(y[None], u[None])
        assert np.max(np.abs(obs.get_state() - s0) / np.maximum(1.0, np.abs(s0))) > 1e-6


def test_rest_state_of_two_lanes_is_each_lane_s():
    """Lanes with their own model and sensor rest where each would alone (one batched
    propagation per iteration; each lane's DARE and Newton step its own)."""
    r, sc = ROBOTS["flexjoint"], scenario.load(SCEN / CASES["flexjoint"][0])
    _, p = runner.make_plant(sc)
    y = np.asarray(sc.reference.target, float)
    u = r.rest_torque(y, p)
    lanes = [(p, 4e-4), (r.scale(p, 0.7), 1e-3)]
    both = ExtendedKalmanFilter(r, L, [m for m, _ in lanes], np.array([1e-2, 1e-2]),
                                np.array([[s] * r.q for _, s in lanes]),
                                np.array([[0.05, 1.0]] * 2))
    got = both.rest_state(np.repeat(y[None], 2, 0), np.repeat(u[None], 2, 0))
    for i, (m, s) in enumerate(lanes):
        one = _ekf("flexjoint", m, q=1e-2, sigma=s).rest_state(y[None], u[None])[0]
        np.testing.assert_allclose(got[i], one, rtol=1e-12, atol=1e-12)
    assert not np.allclose(got[0], got[1])


def test_analyze_finds_the_rest_point_of_the_arm_on_the_motor():
    """Newton's method from the reset covariance found none here (residual ~0.5: the Riccati
    map is far from affine there); from rest_state it lands (residual ~1e-13)."""
    from tdo_mj.analysis import linearise as analysis

    sc = scenario.load(SCEN / "flexarm-iolc-paper-motor.yaml")
    v = next(v for v in sc.variants if v.observer.kind == "ekf")
    lin = analysis.LoopMap(sc, v).linearise(np.asarray(sc.reference.target, float), "target")
    assert lin.rest and lin.residual < 1e-11 and lin.verdict != analysis.NO_REST
