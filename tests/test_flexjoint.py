"""[plants] The single-link flexible-joint arm: its MJCF against its equations, its
canonical form against the dynamics, its descriptor.

MuJoCo is driven directly here (joint addresses from the descriptor's names), not through
MujocoPlant/AnalyticPlant/checks, so these tests judge the model alone."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from conftest import ROOT

from tdo_mj.base.errors import UserError
from tdo_mj.parts.robots import ROBOTS, flexjoint
from tdo_mj.parts.robots.robot import lane_params, stack_params

MODEL = ROOT / "assets" / "flexjoint.xml"
P = flexjoint.PAPER
R = flexjoint.ROBOT
STRUCTURE_RTOL = 1e-9  # as tdo_mj.core.checks: closed form on both sides, round-off apart
TRAJECTORY_ATOL = 1e-8  # rad, as tdo_mj.core.checks


class _Mj:
    """The MJCF with x in the descriptor's order (links then motors, (angle, rate) each)."""

    def __init__(self, model: mujoco.MjModel | None = None):
        self.m = model if model is not None else mujoco.MjModel.from_xml_path(str(MODEL))
        self.d = mujoco.MjData(self.m)
        joints = [*R.links, *R.motors]
        self.qadr = np.array([self.m.joint(n).qposadr[0] for n in joints])
        self.vadr = np.array([self.m.joint(n).dofadr[0] for n in joints])
        self.act = np.array([self.m.actuator(n).id for n in R.actuators])

    def reset(self, x: np.ndarray, u: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[self.qadr] = x[0::2]
        self.d.qvel[self.vadr] = x[1::2]
        self.d.ctrl[self.act] = 0.0 if u is None else u
        mujoco.mj_forward(self.m, self.d)

    def state(self) -> np.ndarray:
        x = np.empty(R.n_state)
        x[0::2] = self.d.qpos[self.qadr]
        x[1::2] = self.d.qvel[self.vadr]
        return x

    def mass_matrix(self) -> np.ndarray:
        M = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M)
        return M[np.ix_(self.vadr, self.vadr)]

    def forces(self) -> np.ndarray:
        return (self.d.qfrc_bias - self.d.qfrc_passive)[self.vadr]


def test_descriptor_is_registered_and_consistent():
    from tdo_mj.parts.plants.mujoco_plant import custom_numeric, model_kind

    m = mujoco.MjModel.from_xml_path(str(MODEL))
    assert model_kind(m) == "flexjoint" and ROBOTS["flexjoint"] is R
    assert custom_numeric(m, "tdo_mj.u_max").shape == (R.q,)
    assert (R.q, R.n_state, R.nz, R.order) == (1, 4, 4, 4)
    assert len(R.state_names) == R.n_state and len(R.z_names) == R.nz
    assert R.paper is P and R.scale(P, 1.3) == P.scaled(1.3)
    assert P.scaled(2.0).as_dict() == {"I": 2 * P.I, "J": 2 * P.J, "mgl": 2 * P.mgl, "k": P.k}


def test_identified_parameters_equal_the_benchmark_set():
    own = flexjoint.identify(_Mj().m)
    for name, val in P.as_dict().items():
        assert getattr(own, name) == pytest.approx(val, rel=1e-12, abs=0), name


def test_identification_sees_a_changed_model(tmp_path):
    text = MODEL.read_text().replace('stiffness="1500"', 'stiffness="1700"')
    text = text.replace('armature="0.009999"', 'armature="0.02"')
    text = text.replace('mass="0.5"', 'mass="0.6"')
    p = tmp_path / "fj.xml"
    p.write_text(text)
    own = flexjoint.identify(mujoco.MjModel.from_xml_path(str(p)))
    assert own.k == 1700 and own.J == pytest.approx(0.02 + 1e-6, rel=1e-12)
    assert own.mgl == pytest.approx(0.6 * 9.81 * 0.15, rel=1e-12)
    assert own.I == pytest.approx(0.00375 + 0.6 * 0.15**2, rel=1e-12)


def test_identification_refuses_a_link_not_hanging_at_zero(tmp_path):
    text = MODEL.read_text().replace('<inertial pos="0 0 -0.15"', '<inertial pos="0.15 0 0"')
    p = tmp_path / "fj.xml"
    p.write_text(text)
    with pytest.raises(UserError, match="hang"):
        flexjoint.identify(mujoco.MjModel.from_xml_path(str(p)))


def test_mass_matrix_and_forces_match_equations():
    mj = _Mj()
    X = R.random_states(200, np.random.default_rng(1))
    assert X.shape == (200, 4)
    em = ef = cross = 0.0
    for x in X:
        mj.reset(x)
        M, c = mj.mass_matrix(), mj.forces()
        Ma, ca = R.structure(x, P)
        em = max(em, float(np.abs(M - Ma).max() / np.abs(Ma).max()))
        ef = max(ef, float(np.abs(c - ca).max() / max(np.abs(ca).max(), 1.0)))
        cross = max(cross, abs(M[0, 1]), abs(M[1, 0]))
    assert em <= STRUCTURE_RTOL and ef <= STRUCTURE_RTOL
    assert R.decoupled_rotors and cross == 0.0  # separate bodies on the world: exactly zero


def test_gravity_sign_matches_mujoco():
    """Horizontal link, spring relaxed: MuJoCo's link acceleration is −m g l / I (falls)."""
    mj = _Mj()
    mj.reset(np.array([np.pi / 2, 0.0, np.pi / 2, 0.0]))
    qacc = mj.d.qacc[mj.vadr]
    assert qacc[0] == pytest.approx(-P.mgl / P.I, rel=1e-12)
    assert qacc[0] == pytest.approx(flexjoint.dynamics(mj.state(), np.zeros(1), P)[1],
                                    rel=1e-12)


def test_static_rest_is_an_equilibrium_in_mujoco():
    mj = _Mj()
    for q1 in (0.0, 0.7, np.pi / 2, -2.5):
        x = flexjoint.static_rest_state(q1, P)
        u = flexjoint.static_torque(q1, P)
        assert x.shape == (4,) and u.shape == (1,)
        np.testing.assert_allclose(flexjoint.dynamics(x, u, P), 0.0, atol=1e-9)
        mj.reset(x, u)
        # measured ≤ 7.6e-12 rad/s², identical under OpenBLAS Haswell and Sandybridge: ×130
        np.testing.assert_allclose(mj.d.qacc, 0.0, atol=1e-9)
    y = np.array([np.pi / 2])
    np.testing.assert_array_equal(R.rest_state(y, P), R.initial_states["rest"](P))
    assert R.rest_torque(y, P)[0] == pytest.approx(P.mgl, rel=1e-15)


def _torque(t: float, u_max: float) -> np.ndarray:
    """Steps plus a 2 Hz sinusoid within ±0.6 u_max (as checks.open_loop_torque)."""
    step = 0.3 * ((t >= 0.2) * 1.0 - (t >= 0.6) * 0.5)
    return np.array([u_max * (step + 0.3 * np.sin(2 * np.pi * 2.0 * t))])


def _trajectory_error(p: flexjoint.FlexJointParams, x0: np.ndarray, duration: float = 1.0,
                      control_dt: float = 1e-3) -> float:
    """out: max |Δq1| (rad) between MuJoCo's RK4 and classical RK4 of the equations with
    parameters p, both at the MJCF's step under the same zero-order-hold torques."""
    from tdo_mj.parts.plants.mujoco_plant import custom_numeric

    mj = _Mj()
    h = float(mj.m.opt.timestep)
    assert h == 1e-4 and mj.m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    u_max = float(custom_numeric(mj.m, "tdo_mj.u_max")[0])
    n_sub = round(control_dt / h)
    mj.reset(x0)
    x = np.array(x0, float)
    worst = 0.0
    for k in range(round(duration / control_dt)):
        u = _torque(k * control_dt, u_max)
        mj.d.ctrl[mj.act] = u
        mujoco.mj_step(mj.m, mj.d, n_sub)
        for _ in range(n_sub):
            k1 = flexjoint.dynamics(x, u, p)
            k2 = flexjoint.dynamics(x + 0.5 * h * k1, u, p)
            k3 = flexjoint.dynamics(x + 0.5 * h * k2, u, p)
            k4 = flexjoint.dynamics(x + h * k3, u, p)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(float(mj.state()[0] - x[0])))
    assert np.isfinite(worst)
    return worst


@pytest.mark.parametrize("name", ["hanging", "horizontal"])
def test_open_loop_trajectory_matches_equations(name):
    x0 = R.check_states(P)[name]
    assert _trajectory_error(P, x0) <= TRAJECTORY_ATOL


def test_trajectory_check_detects_a_parameter_change():
    """The 1e-8 rad tolerance sees a 1e-6 relative change of m g l."""
    x0 = R.check_states(P)["horizontal"]
    assert _trajectory_error(replace(P, mgl=P.mgl * (1 + 1e-6)), x0) > 10 * TRAJECTORY_ATOL


def _states(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 4)) * np.array([np.pi, 5, np.pi, 5])


def test_inverse_transform_round_trip():
    x = _states(500, 0)
    err = np.abs(flexjoint.v_inv(flexjoint.v(x, P), P) - x) / np.maximum(np.abs(x), 1)
    assert err.max() <= 1e-12
    z = _states(500, 3) * np.array([1, 1, 100, 1000])
    err = np.abs(flexjoint.v(flexjoint.v_inv(z, P), P) - z) / np.maximum(np.abs(z), 1)
    assert err.max() <= 1e-9


def test_canonical_state_is_the_chain_of_derivatives_by_complex_step():
    """Exact (to round-off): ż = ∂v/∂x · f(x, u) = [z2, z3, z4, a + b u]."""
    rng = np.random.default_rng(5)
    h = 1e-30
    for x in _states(200, 7):
        u = rng.normal(size=1) * 2.0
        f = flexjoint.dynamics(x, u, P)
        zdot = flexjoint.v(x + 1j * h * f, P).imag / h
        z = flexjoint.v(x, P)
        a, b = flexjoint.a_b(x, P)
        expect = np.array([z[1], z[2], z[3], (a + b * u)[0]])
        np.testing.assert_allclose(zdot, expect, rtol=1e-11, atol=1e-9)
        np.testing.assert_allclose(R.highest_derivative(x, u, P), a + b * u, rtol=1e-15)
        assert b[0] == pytest.approx(P.k / (P.I * P.J), rel=1e-15)


def test_canonical_state_by_central_differences_along_a_trajectory():
    """Independent of complex arithmetic: a fine RK4 run, central differences of z."""
    dt, n = 1e-5, 20000
    x = flexjoint.static_rest_state(0.4, P)
    xs, us = [], []
    for k in range(n):
        u = flexjoint.static_torque(0.4, P) + np.array([0.3 * np.sin(6 * k * dt)])
        xs.append(x)
        us.append(u)
        k1 = flexjoint.dynamics(x, u, P)
        k2 = flexjoint.dynamics(x + 0.5 * dt * k1, u, P)
        k3 = flexjoint.dynamics(x + 0.5 * dt * k2, u, P)
        k4 = flexjoint.dynamics(x + dt * k3, u, P)
        x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    X, U = np.array(xs), np.array(us)
    z = flexjoint.v(X, P)
    a, b = flexjoint.a_b(X, P)
    # the difference at t_k straddles the holds of u_(k−1) and u_k: it sees their mean
    y4 = (a[1:-1] + b[1:-1] * 0.5 * (U[:-2] + U[1:-1]))[:, 0]
    top = np.column_stack([z[1:-1, 1:], y4])
    fd = (z[2:] - z[:-2]) / (2 * dt)
    for j in range(4):
        assert np.abs(fd[:, j] - top[:, j]).max() <= 1e-5 * np.abs(top[:, j]).max(), j


def test_observability_rank_is_full():
    for x in _states(50, 11):
        Q = flexjoint.jacobian(x, P)
        assert np.linalg.matrix_rank(Q) == 4
        assert np.linalg.det(Q) == pytest.approx((P.k / P.I) ** 2, rel=1e-12)
    t = R.observability(P, 0)
    assert t["min_rank"] == t["need"] == 4 and t["samples"] >= 100
    assert np.isfinite(t["max_condition"])


def test_lanes_equal_single_runs_to_the_bit():
    ps = [P, P.scaled(0.7), P.scaled(1.3)]
    S = stack_params(ps)
    x = _states(3, 2)
    u = np.array([[0.1], [-0.4], [0.9]])
    y = x[:, [0]]
    b_lanes = R.input_gain(S)(y)
    assert b_lanes.shape == (3, 1)
    for i, p in enumerate(ps):
        assert lane_params(S, i) == p
        for f in (flexjoint.v, flexjoint.v_inv, flexjoint.bias_minus_passive):
            np.testing.assert_array_equal(f(x, S)[i], f(x[i], p))
        np.testing.assert_array_equal(flexjoint.dynamics(x, u, S)[i],
                                      flexjoint.dynamics(x[i], u[i], p))
        for lane, single in zip(flexjoint.a_b(x, S), flexjoint.a_b(x[i], p), strict=True):
            np.testing.assert_array_equal(lane[i], single)
        np.testing.assert_array_equal(flexjoint.mass_matrix(x[:, 0], S)[i],
                                      flexjoint.mass_matrix(x[i, 0], p))
        b1 = R.input_gain(p)(y[i:i + 1])
        assert b1.shape == (1, 1) and b1[0, 0] == b_lanes[i, 0] == p.k / (p.I * p.J)
    assert R.input_gain(P)(np.zeros((5, 1))).shape == (5, 1)


def test_package_plants_agree_with_the_equations():
    """The same two checks through tdo_mj.parts.plants (MujocoPlant's mj_fullM and forces,
    AnalyticPlant's RK4), as check-model runs them — not through tdo_mj.core.checks, whose
    compare_structure and initial_states still switch on the two shipped robots."""
    from tdo_mj.parts.plants import AnalyticPlant, MujocoPlant

    plant = MujocoPlant(MODEL)
    assert plant.kind == "flexjoint" and plant.n_state == 4 and plant.n_inputs == 1
    for x in R.random_states(200, np.random.default_rng(4)):
        plant.reset(x)
        Ma, ca = R.structure(x, P)
        np.testing.assert_allclose(plant.mass_matrix(), Ma, rtol=0,
                                   atol=STRUCTURE_RTOL * np.abs(Ma).max())
        np.testing.assert_allclose(plant.generalized_forces(), ca, rtol=0,
                                   atol=STRUCTURE_RTOL * max(np.abs(ca).max(), 1.0))
    ref = AnalyticPlant("flexjoint", P, plant.physics_dt)
    for x0 in R.check_states(P).values():
        plant.reset(x0)
        ref.reset(x0)
        worst = 0.0
        for k in range(1000):
            u = _torque(k * 1e-3, 1.5)
            plant.set_torque(u)
            ref.set_torque(u)
            plant.step(10)
            ref.step(10)
            worst = max(worst, float(np.abs(plant.link_angles() - ref.link_angles()).max()))
        assert not plant.unstable() and worst <= TRAJECTORY_ATOL


# --- issue 11, Show 4: check-model and every built-in observer kind ------------------------

def test_check_model_passes_on_the_single_flexible_joint():
    from conftest import run_cli

    proc = run_cli("check-model", str(ROOT / "assets" / "flexjoint.xml"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "rank 4 (need 4)" in proc.stdout and "dynamics match" in proc.stdout


@pytest.mark.slow
def test_its_scenario_runs_every_built_in_observer_kind():
    from tdo_mj.core import runner, scenario
    from tdo_mj.parts import registry

    sc = scenario.load(ROOT / "scenarios" / "flexjoint-iolc.yaml")
    builtin = {k for k in registry.kinds("observer") if k != "plugin"}
    assert {v.observer.kind for v in sc.variants} == builtin
    traces = runner.run(sc)
    actual = traces["oracle"]
    assert actual.status == "complete" and actual.y_true.shape[1] == 1
    # true states + exact IOLC: the link follows the reference model up to the zero-order
    # hold — u is held for L while a(x) moves with the 500 rad/s spring mode (ωL = 0.5), which
    # gives a 15 % overshoot (measured: max |y − y_d| = 0.094 rad on the 0.5 rad step). A
    # wrong canonical map or input gain diverges or misses by the whole step.
    assert np.abs(actual.y_true[:, 0] - actual.y_d[:, 0, 0]).max() < 0.15
    for name, tr in traces.items():
        assert tr.n_written > 0 and tr.z_hat.shape[1] == 4, name
