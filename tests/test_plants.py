"""[plants] MuJoCo models against the paper's equations (issue 2, Show 1, 2, 4, 5, 6)."""

import mujoco
import numpy as np
import pytest
from conftest import FLEXARM, MODELS, SCARA, assert_one_line_error, run_cli

from tdo_mj.core import checks
from tdo_mj.parts.plants import AnalyticPlant, MujocoPlant
from tdo_mj.parts.plants.mujoco_plant import custom_numeric
from tdo_mj.parts.robots import flexarm, scara


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_mass_matrix_and_forces_match_equations(path):
    plant = MujocoPlant(path)
    rep = checks.compare_structure(plant, checks.identified(plant), n=200, seed=1)
    assert rep.samples >= 100
    assert rep.mass_rel_err <= 1e-9
    assert rep.force_rel_err <= 1e-9
    assert rep.cross_max <= checks.CROSS_ATOL_REL  # zero to round-off of an exact zero


def test_flexarm_identified_parameters_keep_paper_values():
    own = flexarm.identify(MujocoPlant(FLEXARM).model)
    for name in ("h1", "h3", "h4", "h5", "h6", "k1", "k2"):
        assert getattr(own, name) == pytest.approx(getattr(flexarm.PAPER, name), rel=1e-12)
    # h2 is as close to the paper's 22.058 as a rigid body allows: h2 ≤ 1/h1.
    assert own.h2 == pytest.approx(1 / flexarm.PAPER.h1, rel=1e-12)
    assert own.h2 <= 1 / own.h1 * (1 + 1e-12)


def test_identification_sees_a_changed_model(tmp_path):
    """identify() reads the MJCF: change a spring and a mass, and it says so."""
    text = FLEXARM.read_text().replace('stiffness="29800"', 'stiffness="31000"')
    text = text.replace('armature="70.655999"', 'armature="60"')
    p = tmp_path / "arm.xml"
    p.write_text(text)
    own = flexarm.identify(MujocoPlant(p).model)
    assert own.k1 == 31000 and own.h4 == pytest.approx(60 + 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_open_loop_trajectory_matches_analytic_plant(path):
    plant = MujocoPlant(path)
    own = checks.identified(plant)
    for name, x0 in checks.initial_states(plant.kind, own).items():
        err = checks.compare_trajectory(plant, own, x0, duration=1.0)
        assert err <= checks.TRAJECTORY_ATOL, name


def test_trajectory_check_detects_a_parameter_change():
    """The 1e-8 rad tolerance is tight enough to see a 1e-6 relative change in h6."""
    from dataclasses import replace

    plant = MujocoPlant(FLEXARM)
    own = checks.identified(plant)
    wrong = replace(own, h6=own.h6 * (1 + 1e-6))
    err = checks.compare_trajectory(plant, wrong, flexarm.PAPER_INITIAL_STATE, duration=1.0)
    assert err > 10 * checks.TRAJECTORY_ATOL


def test_analytic_plant_runs_paper_parameters():
    """The paper's printed set (not realisable in MuJoCo) runs on the analytic backend."""
    p = AnalyticPlant("flexarm", flexarm.PAPER, 1e-4)
    p.reset(flexarm.static_rest_state(0.3, flexarm.PAPER))
    p.set_torque(flexarm.static_torque(0.3, flexarm.PAPER))
    p.step(1000)
    x = p.state()
    assert np.all(np.isfinite(x)) and p.time == pytest.approx(0.1)
    # at static equilibrium with gravity held by spring 2, nothing moves
    assert np.abs(x - flexarm.static_rest_state(0.3, flexarm.PAPER)).max() < 1e-9


def test_scara_mass_matrix_is_textbook_with_reflected_rotor_inertia():
    plant = MujocoPlant(SCARA)
    P = scara.PAPER
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        plant.reset(np.array([q[0], 0, q[1], 0]))
        c2 = np.cos(q[1])
        m11 = (P.I1 + P.m1 * P.lc1**2 + P.I2 + P.m2 * (P.l1**2 + P.lc2**2 + 2 * P.l1 * P.lc2 * c2)
               + P.N1**2 * P.Jr1)
        m12 = P.I2 + P.m2 * (P.lc2**2 + P.l1 * P.lc2 * c2)
        m22 = P.I2 + P.m2 * P.lc2**2 + P.N2**2 * P.Jr2
        np.testing.assert_allclose(plant.mass_matrix(), [[m11, m12], [m12, m22]], rtol=1e-12)


def test_scara_unit_motor_torque_gives_gear_ratio_joint_torque():
    plant = MujocoPlant(SCARA)
    plant.reset(np.zeros(4))
    for i, N in enumerate((100.0, 80.0)):
        u = np.zeros(2)
        u[i] = 1.0
        plant.set_torque(u)
        mujoco.mj_forward(plant.model, plant.data)
        tau = plant.data.qfrc_actuator[[plant.model.joint(n).dofadr[0] for n in scara.LINKS]]
        np.testing.assert_allclose(tau, N * u, rtol=1e-15)


def test_scara_friction_is_off_by_default_and_can_be_switched_on():
    plant = MujocoPlant(SCARA)
    assert np.all(plant.model.dof_frictionloss == 0) and np.all(plant.model.dof_damping == 0)
    plant.set_friction(coulomb=[2.0, 1.0], viscous=[0.5, 0.2])
    assert plant.model.dof_frictionloss.tolist() == [2.0, 1.0]
    plant.reset(np.array([0, 1.0, 0, 1.0]))
    plant.step(1000)
    assert abs(plant.link_rates()).max() < 1.0  # friction slowed the free motion


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_steps_one_second_of_random_torques_without_warnings(path):
    plant = MujocoPlant(path)
    u_max = custom_numeric(plant.model, "tdo_mj.u_max")
    rng = np.random.default_rng(0)
    x0 = (flexarm.static_rest_state(0.0, checks.identified(plant)) if plant.kind == "flexarm"
          else np.zeros(4))
    plant.reset(x0)
    n_sub = round(0.01 / plant.physics_dt)
    for _ in range(100):  # a new torque every 10 ms, spread over the whole range
        plant.set_torque(rng.uniform(-1, 1, plant.n_inputs) * u_max)
        plant.step(n_sub)
        assert np.all(np.isfinite(plant.state()))
    assert plant.time == pytest.approx(1.0)
    assert plant.warnings() == {}


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_every_element_is_named(path):
    m = MujocoPlant(path).model
    for kind, count in [(mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                        (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon),
                        (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                        (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
                        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom)]:
        for i in range(count):
            name = mujoco.mj_id2name(m, kind, i)
            assert name, f"{path.name}: unnamed {kind.name} {i}"


def test_named_accessors_follow_the_paper_state_order(flexarm_plant):
    x = np.arange(1.0, 9.0) / 10
    flexarm_plant.reset(x)
    np.testing.assert_array_equal(flexarm_plant.state(), x)
    np.testing.assert_array_equal(flexarm_plant.link_angles(), [0.1, 0.3])
    np.testing.assert_array_equal(flexarm_plant.link_rates(), [0.2, 0.4])
    np.testing.assert_array_equal(flexarm_plant.motor_angles(), [0.5, 0.7])
    np.testing.assert_array_equal(flexarm_plant.motor_rates(), [0.6, 0.8])


@pytest.mark.slow
def test_check_model_passes_on_shipped_models():
    for path in MODELS:
        proc = run_cli("check-model", str(path), "--states", "100")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "dynamics match" in proc.stdout


def test_check_model_fails_with_exit_1_on_a_mismatched_model(tmp_path):
    """A tendon spring with a rest length breaks eq. 25: check-model says so, exit 1."""
    p = tmp_path / "arm.xml"
    p.write_text(FLEXARM.read_text().replace('stiffness="14210" springlength="0"',
                                             'stiffness="14210" springlength="0.1"'))
    proc = run_cli("check-model", str(p), "--states", "20")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "DO NOT match" in proc.stdout and "FAIL" in proc.stdout


def test_check_model_bad_files_exit_2(tmp_path):
    assert_one_line_error(run_cli("check-model", str(tmp_path / "missing.xml")), "missing.xml")
    notxml = tmp_path / "notxml.xml"
    notxml.write_text("this is { not xml")
    assert_one_line_error(run_cli("check-model", str(notxml)), "notxml.xml", "not XML")
    bad = tmp_path / "bad.xml"
    bad.write_text(FLEXARM.read_text().replace('diaginertia="0.01 3.10771232362251',
                                               'diaginertia="0.01 1.0'))
    assert_one_line_error(run_cli("check-model", str(bad)), "bad.xml", "A + B >= C")
