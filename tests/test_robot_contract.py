"""[layers] One contract test over every robot in :data:`tdo_mj.parts.robots.ROBOTS`, as a
model collection lints all its models: a new robot module is checked here by being listed,
with no test of its own needed for the contract. Per robot:

- **its files**: exactly one shipped MJCF declares it (``tdo_mj.kind``), ``assets/README.md``
  gives its provenance under a heading naming that file, and at least one shipped scenario
  runs it;
- **the descriptor agrees with itself and with its MJCF**: one actuator, one output and
  one degree per link; the state and canonical names fit; every joint and actuator it names
  is in the MJCF; its parameters read back from the MJCF (``identify``) are a finite set of
  the printed set's type; the MJCF declares a torque limit per input and every hardware
  profile a resolver and a limit per input;
- **the equations agree with each other** at states spread over the working range
  (:func:`Robot.random_states`): the canonical map and its inverse round-trip, y⁽ⁿ⁾ = a(x) +
  b(x)·u is the true highest derivative for any u (where the robot offers ``a_b``: the
  capability ``iolc`` needs), the rest state at an output holds with its rest torque, and
  the input gain is constant exactly when the robot declares it so (the capability ``tdc``
  needs);
- **the equations are MuJoCo's** with the parameters read back from the MJCF: mass matrix
  and forces within ``tdo-mj check-model``'s tolerances.

The thresholds are round-off bounds measured here: the worst round trip is 2e-14 rad, the
worst y⁽ⁿ⁾ mismatch 1e-11 relative to its size, the worst rest residual 1e-11.

A part declares what it needs of a robot (``Kind.for_robot`` and ``Kind.needs``, from the
descriptor); the last tests check that every kind's acceptance follows from it.
"""

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import ROOT, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.core import checks, runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.plants.mujoco_plant import MujocoPlant, custom_numeric, custom_text
from tdo_mj.parts.robots import ROBOTS

NAMES = list(ROBOTS)
N_STATES = 20


def _mjcf(name: str) -> list:
    return [p for p in sorted((ROOT / "assets").glob("*.xml"))
            if custom_text(mujoco.MjModel.from_xml_path(str(p)), "tdo_mj.kind") == name]


@pytest.fixture(scope="module", params=NAMES)
def robot(request):
    """out: (descriptor, its MJCF's path, the compiled model)."""
    r = ROBOTS[request.param]
    paths = _mjcf(r.name)
    assert len(paths) == 1, f"{r.name}: {len(paths)} shipped MJCFs declare it"
    return r, paths[0], mujoco.MjModel.from_xml_path(str(paths[0]))


def _states(r, n=N_STATES):
    return r.random_states(n, np.random.default_rng(0))


def test_its_files_are_there(robot):
    _, path, _ = robot
    readme = (ROOT / "assets" / "README.md").read_text(encoding="utf-8")
    assert any(line.startswith("## ") and f"`{path.name}`" in line
               for line in readme.splitlines()), f"assets/README.md: no section on {path.name}"
    runs = [p for p in (ROOT / "scenarios").glob("*.yaml") if f"/{path.name}" in p.read_text()]
    assert runs, f"no shipped scenario runs {path.name}"


def test_the_descriptor_fits_itself(robot):
    r, _, _ = robot
    q = r.q
    assert len(r.actuators) == len(r.outputs) == len(r.degrees) == q
    assert len(r.state_names) == r.n_state == 2 * (q + len(r.motors))
    assert len(r.z_names) == sum(r.degrees) and min(r.degrees) >= 1
    assert len(r.links) == q and len(r.motors) in (0, q)
    assert set(r.initial_states) >= {"rest"}
    x = _states(r, 1)[0]
    assert x.shape == (r.n_state,) and np.all(np.isfinite(x))


def test_the_descriptor_fits_its_mjcf(robot):
    r, _, model = robot
    for j in r.links + r.motors:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) >= 0, f"joint {j}"
    for a in r.actuators:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) >= 0, f"actuator {a}"
    assert model.nq == len(r.links) + len(r.motors)
    got = r.identify(model)
    assert type(got) is type(r.paper)
    assert all(np.isfinite(v) for v in vars(got).values())
    u_max = custom_numeric(model, "tdo_mj.u_max")
    assert u_max is not None and u_max.shape == (r.q,) and np.all(u_max > 0)
    assert r.hardware, f"{r.name}: no hardware profile"
    for hw in r.hardware:
        lims = hw.torque_limit if hw.torque_limit is not None else tuple(u_max)
        assert len(lims) == r.q and all(v > 0 for v in lims), hw.name
        assert hw.counts_per_rev > 0 and len(hw.gear) == r.q and hw.side in ("motor", "joint")
        assert np.all(np.asarray(hw.noise_std()) >= 0)


def test_the_canonical_map_round_trips(robot):
    r, _, _ = robot
    p = r.paper
    for x in _states(r):
        back = r.canonical_inv(r.canonical(x[None], p), p)[0]
        assert np.max(np.abs(back - x)) < 1e-9 * (1 + np.max(np.abs(x)))


def test_a_plus_b_u_is_the_highest_derivative(robot):
    r, _, _ = robot
    if r.a_b is None:  # no such form: the law that needs it is refused, the others are not
        assert not registry.kinds("controller")["iolc"].for_robot(r)
        assert registry.kinds("controller")["ioltdc"].for_robot(r)
        return
    p, rng = r.paper, np.random.default_rng(1)
    for x in _states(r):
        u = rng.uniform(-1, 1, r.q) * 10.0
        a, b = r.a_b(x[None], p)
        want = r.highest_derivative(x[None], u[None], p)[0]
        got = a[0] + b[0] * u
        assert np.max(np.abs(got - want)) <= 1e-9 * (1 + np.max(np.abs(want)))


def test_the_rest_state_holds_with_its_torque(robot):
    r, _, _ = robot
    p = r.paper
    for y in (np.zeros(r.q), np.full(r.q, 0.5)):
        x = r.rest_state(y, p)
        u = r.rest_torque(y, p)
        assert np.allclose(r.outputs_of(x), y, atol=1e-12)
        xdot = r.dynamics(x, u, p)
        assert np.max(np.abs(xdot)) < 1e-8 * (1 + np.max(np.abs(u)))


def test_a_constant_input_gain_is_constant(robot):
    r, _, _ = robot
    g = r.input_gain(r.paper)
    ys = _states(r)[:, 0:2 * r.q:2]
    b = np.array([np.array(g(y[None]), copy=True)[0] for y in ys])
    spread = np.max(np.abs(b - b[0])) / np.max(np.abs(b[0]))
    if r.input_gain_constant:
        assert spread == 0.0
    else:
        assert spread > 1e-6  # declared varying, and it varies


def test_the_equations_are_mujoco_s(robot):
    _, path, _ = robot
    plant = MujocoPlant(path)
    rep = checks.compare_structure(plant, checks.identified(plant), n=50)
    assert rep.ok, rep


# --- a part declares what it needs of a robot; no robot lists the parts it accepts --------

# a robot offering less than any shipped one: no a(x) + b(x)·u, a varying input gain, and
# outputs of degree 13 (beyond the robust exact differentiator's table)
BARE = dataclasses.replace(ROBOTS["scara"], name="bare", degrees=(13, 13), a_b=None,
                           input_gain_constant=False)


@pytest.mark.parametrize("role", ["controller", "observer"])
def test_a_kind_is_for_a_robot_exactly_when_the_robot_offers_what_it_needs(role):
    """Every registered kind against every robot and a bare one: ``lookup`` accepts it where
    its declared capability holds and otherwise refuses in one line that names the need —
    and some kind of each role is refused somewhere, so the refusal is tested."""
    refused = 0
    for name, kind in registry.kinds(role).items():
        for r in (*ROBOTS.values(), BARE):
            if kind.for_robot(r):
                assert registry.lookup(role, name, f"{role}.kind", r) is kind
                continue
            assert kind.needs, f"{name}: refuses the {r.name} without saying what it needs"
            with pytest.raises(UserError) as e:
                registry.lookup(role, name, f"{role}.kind", r)
            assert str(e.value).startswith(f"{role}.kind: {name} is not for the {r.name} "
                                           f"(it needs {kind.needs})")
            refused += 1
    assert refused > 0


def test_the_laws_follow_from_the_robots_descriptors():
    """IOLC needs y⁽ⁿ⁾ = a(x) + b(x)·u (the SCARA's inputs couple through M⁻¹: it has none);
    TDC needs a constant input gain (the arm's b̄ depends on its elbow angle)."""
    ok = {name: [r for r, rb in ROBOTS.items() if k.for_robot(rb)]
          for name, k in registry.kinds("controller").items() if name != "plugin"}
    assert ok["iolc"] == ["flexarm", "flexjoint"]
    assert ok["ioltdc"] == ["flexarm", "scara", "flexjoint"]
    assert ok["tdc"] == ["scara", "flexjoint"]


def test_ioltdc_is_tdc_where_the_input_gain_is_constant(tmp_path):
    """One law under the paper's two names: on the SCARA (constant b̄) the two kinds give
    the same trace to the bit."""
    runs = []
    for k in ("tdc", "ioltdc"):
        (tmp_path / k).mkdir()
        path = short_scenario(ROOT / "scenarios" / "scara-tdc-paper.yaml", tmp_path / k, 0.2,
                              **{"controller.kind": k})
        runs.append(runner.run(scenario.load(path)))
    tdc, ioltdc = runs
    assert list(tdc) == list(ioltdc) and len(tdc) >= 3
    for name, a in tdc.items():
        b = ioltdc[name]
        assert a.n_written == b.n_written > 100
        assert np.array_equal(a.u, b.u) and np.array_equal(a.x, b.x), name
