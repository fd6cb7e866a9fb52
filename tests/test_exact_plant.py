"""The plant's period map differentiated exactly (docs/theory.md §14.6): the analytic twin
equals MuJoCo's Φ, the variational RK4 equals differences of Φ, the model functions are
complex-safe, and the split Jacobian of a loop equals the whole-tick Ridders Jacobian."""

import numpy as np
import pytest

from tdo_mj.analysis import linearise as analysis
from tdo_mj.base.paths import ROOT
from tdo_mj.core import runner, scenario
from tdo_mj.parts.plants import MujocoPlant
from tdo_mj.parts.plants import variational as V
from tdo_mj.parts.robots import ROBOTS

ASSETS = {"flexarm": "flexarm.xml", "scara": "scara.xml", "flexjoint": "flexjoint.xml"}


def _twin(kind: str):
    mp = MujocoPlant(ROOT / "assets" / ASSETS[kind], physics_dt=1e-4)
    r = ROBOTS[kind]
    p = r.identify(mp.model)
    return mp, r, (lambda x, u: r.dynamics(x, u, p))


@pytest.mark.parametrize("kind", sorted(ASSETS))
def test_the_analytic_twin_is_mujocos_period_map(kind):
    """MuJoCo's Φ (10 RK4 steps of 1e-4 s) and the twin's at random states and torques.
    Measured max relative difference: flexarm 4.7e-17, SCARA 0, flexjoint 9.6e-17."""
    mp, r, f = _twin(kind)
    rng = np.random.default_rng(0)
    for x in r.random_states(5, rng):
        u = rng.uniform(-5, 5, r.q)
        mp.reset(x)
        mp.set_torque(u)
        mp.step(10)
        xm = mp.state()
        xa = V.period_map(f, x, u, 1e-4, 10)
        assert np.abs(xm - xa).max() <= 1e-13 * max(1.0, np.abs(xm).max())


@pytest.mark.parametrize("kind", sorted(ASSETS))
def test_the_variational_rk4_is_the_derivative_of_the_period_map(kind):
    """[Φ_x Φ_u] against central differences (step 1e-6) of Φ: agree to the differences'
    own error (measured ≤ 4e-8 absolute on entries up to 144); x' is Φ(x, u) to the bit."""
    _, r, f = _twin(kind)
    rng = np.random.default_rng(1)
    x, u = r.random_states(1, rng)[0], rng.uniform(-5, 5, r.q)
    x1, Px, Pu, Pa = V.period_jacobian(f, x, u, 1e-4, 10)
    assert np.array_equal(x1, V.period_map(f, x, u, 1e-4, 10))
    n, z = len(x), np.r_[x, u]
    P = np.hstack([Px, Pu])
    assert np.all(Pa >= np.abs(P) * (1 - 1e-12))
    for j in range(len(z)):
        e = np.zeros(len(z))
        e[j] = 1e-6 * max(1.0, abs(z[j]))
        col = (V.period_map(f, (z + e)[:n], (z + e)[n:], 1e-4, 10)
               - V.period_map(f, (z - e)[:n], (z - e)[n:], 1e-4, 10)) / (2 * e[j])
        assert np.abs(col - P[:, j]).max() <= 1e-8 * max(1.0, np.abs(P).max())


@pytest.mark.parametrize("kind", sorted(ASSETS))
def test_the_dynamics_are_complex_safe(kind):
    """No cast drops the imaginary part on the state path (the model code is unchanged: the
    golden traces stay): the complex evaluation's real part is the real one to round-off
    (complex products round differently), its imaginary part along a complex step is the
    directional derivative."""
    _, r, f = _twin(kind)
    rng = np.random.default_rng(2)
    X, U = r.random_states(3, rng), rng.uniform(-5, 5, (3, r.q))
    dx = rng.standard_normal(X.shape)
    fz = f(X + 1e-30j * dx, U.astype(complex))
    assert np.allclose(fz.real, f(X, U), rtol=1e-14, atol=1e-14)
    fd = (f(X + 1e-6 * dx, U) - f(X - 1e-6 * dx, U)) / 2e-6
    assert np.allclose(fz.imag / 1e-30, fd, rtol=1e-6, atol=1e-6)


def _compare(path: str, name: str, point: str) -> tuple[float, float]:
    """out: (max over entries of |J_split − J_Ridders| / (E_Ridders + E_split + Ridders'
    resolution 4u·max(1, |F_i|)/h_j at the smallest step), the same over the plant rows)."""
    sc = scenario.load(ROOT / "scenarios" / path)
    v = next(v for v in sc.variants if v.name == name)
    lm = analysis.LoopMap(sc, v)
    y = (sc.robot.outputs_of(runner.initial_state(sc, lm.parts.true_params))
         if point == "start" else np.array(sc.reference.target))
    s, yd, _ = lm.rest_point(y)
    assert lm.twin() is not None
    J1, E1 = lm.careful_jacobian(s, yd, split=False)
    J2, E2 = lm.careful_jacobian(s, yd)
    h = analysis.RIDDERS_STEP * np.maximum(1.0, np.abs(s)) / 2 ** (analysis.RIDDERS_LEVELS - 1)
    F = np.maximum(1.0, np.abs(lm.tick(s, yd)))
    r = np.abs(J1 - J2) / (E1 + E2 + analysis.ROUND_OFF * F[:, None] / h[None, :])
    return float(r.max()), float(r[:lm.nx].max())


@pytest.mark.parametrize("path, name, point", [
    ("flexarm-iolc-paper-tuned.yaml", "tdo", "start"),
    ("flexarm-iolc-paper-tuned.yaml", "oracle", "target"),
    ("scara-tdc-paper-tuned.yaml", "tdo", "target"),
])
def test_the_split_jacobian_is_the_ridders_jacobian_within_its_estimate(path, name, point):
    """The composed J (plant exact, parts by Ridders) against the whole tick by Ridders.
    Measured: |ΔJ| / (E_R + E_split + resolution) ≤ 0.22 (arm IOLC oracle, tdo), 0.14 (SCARA
    tdo target) — over all flexarm-paper, SCARA and flexjoint variants at most 15.9 (arm
    IOLTDC numdiff target; flexjoint targets 22), where fourth-order differences at steps
    1e-2…1e-3 put the truth nearer the split value (docs/theory.md §14.6): Ridders' own
    estimate is optimistic there, not the split off."""
    worst, plant = _compare(path, name, point)
    assert worst <= 1.0 and plant <= 1.0


def test_the_split_keeps_the_rest_point_and_shrinks_the_plant_rows_error():
    """The same rest point either way (the polish's Newton steps take the careful Jacobian),
    and the balanced error ε drops by two decades (five before the whole tick's Ridders
    Jacobian had its wide tableau, docs/theory.md §14.2)."""
    sc = scenario.load(ROOT / "scenarios" / "flexarm-iolc-paper-tuned.yaml")
    v = next(v for v in sc.variants if v.name == "oracle")
    lm = analysis.LoopMap(sc, v)
    y = np.array(sc.reference.target)
    a = lm.linearise(y, "target")
    lm.split = False
    b = lm.linearise(y, "target")
    assert a.residual == b.residual
    assert np.abs(a.jacobian - b.jacobian).max() <= 1e-6
    assert a.certificate.epsilon < 3e-2 * b.certificate.epsilon  # measured 1.3e-11, 2.0e-9


def test_without_a_twin_the_whole_tick_is_differentiated():
    """Another integrator, joint damping the equations lack, or parameters that are not the
    plant's: no twin or no split — the careful Jacobian is the whole tick's Ridders
    Jacobian, bit for bit."""
    import mujoco

    sc = scenario.load(ROOT / "scenarios" / "scara-tdc-paper-tuned.yaml")
    v = next(v for v in sc.variants if v.name == "oracle")
    lm = analysis.LoopMap(sc, v)
    s, yd, _ = lm.rest_point(np.array(sc.reference.target))
    model = lm.parts.plant.plant.model
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    assert lm.twin() is None and lm.split_jacobian(s, yd) is None
    J, E = lm.careful_jacobian(s, yd)
    J1, E1 = lm.careful_jacobian(s, yd, split=False)
    assert np.array_equal(J, J1) and np.array_equal(E, E1)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    assert lm.twin() is not None
    model.dof_damping[0] = 0.1
    assert lm.twin() is None
    model.dof_damping[0] = 0.0
    assert lm.split_jacobian(s, yd) is not None
    lm.parts.true_params = sc.robot.scale(lm.parts.true_params, 1.1)  # not the plant's own
    assert lm.split_jacobian(s, yd) is None  # caught off rest: at rest Φ(x, u) = x anyway


@pytest.mark.parametrize("kind", ["flexarm", "flexjoint"])  # SCARA: no long-double solve
def test_the_variational_rk4_is_within_its_round_off_bound(kind):
    """The float64 [Φ_x Φ_u] against the same recursion in 80-bit long double: within
    γ_K·|Φ| (K = :func:`operations`). Measured: ≤ 60 u·|Φ| (flexarm, K = 600), ≤ 1.2 u·|Φ|
    (flexjoint, K = 400)."""
    _, r, f = _twin(kind)
    rng = np.random.default_rng(3)
    for x in r.random_states(2, rng):
        u = rng.uniform(-5, 5, r.q)
        _, Px, Pu, Pa = V.period_jacobian(f, x, u, 1e-4, 10)
        nx = len(x)
        xl, ul = x.astype(np.longdouble), u.astype(np.longdouble)
        M = np.hstack([np.eye(nx), np.zeros((nx, r.q))]).astype(np.longdouble)
        Ma = M.copy()
        for _ in range(10):
            xl, M, Ma = V.rk4_step(f, xl, ul, np.longdouble(1e-4), M, Ma)
        err = np.abs(np.hstack([Px, Pu]) - M.astype(float))
        K = V.operations(nx, r.q, 10)
        assert np.all(err <= K * 2.2e-16 * Pa)
