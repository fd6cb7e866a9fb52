"""[loop] sensors, controllers, runner, scenarios (issue 4, Show 1-3, 5)."""

import json

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.core import runner, scenario
from tdo_mj.parts.sensors import Sensor, quantum

SCEN = ROOT / "scenarios"
SHIPPED = sorted(SCEN.glob("*.yaml"))


_short = short_scenario


# --- Show 2: sensors -------------------------------------------------------------------------

def test_quantiser_gives_exact_staircase_on_a_ramp():
    q = quantum(4096, [100.0, 1.0], "motor")
    assert q[0] == 2 * np.pi / 409600 and q[1] == 2 * np.pi / 4096
    s = Sensor(q[None], [[0, 0]], 0, [np.random.default_rng(0)])
    for k in range(2000):
        y = np.array([k * 1e-6, -k * 1e-4])
        m = s.measure(y[None], k)[0].copy()
        np.testing.assert_array_equal(m, np.floor(y / q) * q)
        assert np.all(m <= y) and np.all(y - m < q)


def test_delay_shifts_by_exactly_the_given_samples():
    rng = np.random.default_rng(0)
    ys = rng.normal(size=(50, 2))
    s0 = Sensor(None, [[0, 0]], 0, [np.random.default_rng(0)])
    s3 = Sensor(None, [[0, 0]], 3, [np.random.default_rng(0)])
    a = np.array([s0.measure(y[None], k)[0].copy() for k, y in enumerate(ys)])
    b = np.array([s3.measure(y[None], k)[0].copy() for k, y in enumerate(ys)])
    np.testing.assert_array_equal(b[3:], a[:-3])
    np.testing.assert_array_equal(b[:3], np.repeat(a[:1], 3, axis=0))


def test_noise_is_seeded():
    def draw(seed):
        s = Sensor(None, [[0.01, 0.02]], 0, [np.random.default_rng(seed)])
        return np.array([s.measure(np.zeros((1, 2)), k)[0].copy() for k in range(100)])

    np.testing.assert_array_equal(draw(1), draw(1))
    assert not np.array_equal(draw(1), draw(2))
    assert draw(1)[:, 1].std() == pytest.approx(0.02, rel=0.2)


# --- Show 1: determinism ---------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_same_scenario_and_seed_bit_identical(path, tmp_path):
    sc = scenario.load(path)  # noise on: a hardware profile has its own, else 1e-4 rad
    edit = {} if sc.hardware else {"sensor.noise_std": [1e-4] * sc.robot.q}
    assert sc.hardware is None or max(sc.sensor.noise_std) > 0
    p = _short(path, tmp_path, 0.2, **edit)
    a = runner.run(scenario.load(p))
    b = runner.run(scenario.load(p))
    for name in a:
        for sig, arr in a[name].signals().items():
            np.testing.assert_array_equal(arr, b[name].signals()[sig], err_msg=f"{name}.{sig}")


def test_another_seed_gives_different_noise(tmp_path):
    p1 = _short(SHIPPED[0], tmp_path, 0.1, **{"sensor.noise_std": [1e-4, 1e-4]})
    a = runner.run(scenario.load(p1))["oracle"]
    p2 = _short(SHIPPED[0], tmp_path, 0.1, **{"sensor.noise_std": [1e-4, 1e-4], "sensor.seed": 7})
    b = runner.run(scenario.load(p2))["oracle"]
    assert not np.array_equal(a.y_meas, b.y_meas)
    np.testing.assert_array_equal(a.t, b.t)


# --- Show 3: true states, no model error → the plant follows the reference model -------------

def _arm_rest(x2: float) -> list[float]:
    from tdo_mj.parts.robots import flexarm

    p = flexarm.identify(__import__("tdo_mj.parts.plants", fromlist=["MujocoPlant"]).MujocoPlant(
        ROOT / "assets" / "flexarm.xml").model)
    return [float(v) for v in flexarm.static_rest_state(x2, p)]


@pytest.mark.parametrize("name,tol", [
    # From static rest with link 2 at 0.3 rad (M(x2) ≈ 9.7, spring modes ≤ 60 rad/s), true z
    # and exact linearisation make the loop the reference model up to the zero-order hold:
    # u is held for L while a(x) moves, an error O(L · max|ẏ_d|) ≈ 1e-3 · 2.7 rad/s per
    # output, plus the 1.5e-3 rad joint-side resolver quantum on the measured y: 5e-3 rad.
    ("flexarm-iolc-paper.yaml", 5e-3),
    # IOLTDC estimates a(x) from the previous sample: a second O(L · max|ẏ_d|): 1e-2 rad.
    ("flexarm-ioltdc-paper.yaml", 1e-2),
    # SCARA: 60° steps, max|ẏ_d| = 1.047 · 15/e = 5.8 rad/s → L · ẏ_d = 5.8e-3 rad, amplified
    # by 1/(1 − ρ) = 3.3 with the TDE loop gain ρ(I − M̄M⁻¹) ≤ 0.70: 2e-2 rad.
    ("scara-tdc-paper.yaml", 2e-2),
])
def test_true_states_follow_reference_model(name, tol, tmp_path):
    over = {}
    if name.startswith("flexarm"):
        over = {"initial_state": _arm_rest(0.3), "reference.target": [0.5, 0.8]}
    else:
        over = {"initial_state": "rest"}
    p = _short(SCEN / name, tmp_path, 1.5,
               variants=[{"name": "oracle", "observer": {"kind": "oracle"}}], **over)
    tr = runner.run(scenario.load(p))["oracle"]
    assert not tr.diverged
    err = np.abs(tr.y_true - tr.y_d[:, :, 0]).max()
    print(f"{name}: max |y − y_d| = {err:.3g} rad")
    assert err < tol


def test_diverged_variant_is_reported_and_others_go_on(tmp_path):
    p = _short(SCEN / "flexarm-ioltdc-paper.yaml", tmp_path, 0.5)
    traces = runner.run(scenario.load(p))
    assert not traces["oracle"].diverged and traces["oracle"].n_written == 501
    assert traces["tdo"].diverged and 0 < traces["tdo"].diverged_at < 0.5
    assert traces["tdo"].n_written < 501


def test_run_command_writes_metrics(tmp_path):
    p = _short(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.5)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "out" / "scara-tdc-paper" / "metrics.json").read_text())
    assert doc["scenario"] == "scara-tdc-paper" and doc["seed"] == 0
    v = doc["variants"]["oracle"]
    assert set(v) >= {"diverged", "diverged_at", "tracking", "estimation_rms", "u_peak",
                      "realtime_factor"}
    assert set(v["tracking"]["joint1"]) == {"rms", "overshoot_pct", "settling_time_s",
                                            "rise_time_s"}
    assert "oracle" in proc.stdout and "numdiff" in proc.stdout


def test_callback_controller(tmp_path):
    (tmp_path / "mylaw.py").write_text(
        "def law(k, t, obs, yd, y, u):\n    u[:] = [0.0, 0.0]\n")
    p = _short(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05,
               controller={"kind": "callback", "poles": [-15, -15], "callback": "mylaw:law"})
    tr = runner.run(scenario.load(p))["oracle"]
    assert np.all(tr.u == 0) and np.all(tr.x == 0)


# --- Show 5: malformed scenarios -------------------------------------------------------------

GOOD = yaml.load((SCEN / "scara-tdc-paper.yaml").read_text(), Loader=scenario.YamlLoader)
GOOD["plant"]["model"] = str(ROOT / "assets" / "scara.xml")


def _with(path: str, value):
    d = json.loads(json.dumps(GOOD))
    cur = d
    *head, last = path.split(".")
    for h in head:
        cur = cur[int(h)] if h.isdigit() else cur[h]
    if value is KeyError:
        del cur[last]
    else:
        cur[int(last) if last.isdigit() else last] = value
    return yaml.safe_dump(d)


ARM = yaml.load((SCEN / "flexarm-ioltdc-paper.yaml").read_text(), Loader=scenario.YamlLoader)
ARM["plant"]["model"] = str(ROOT / "assets" / "flexarm.xml")
ARM["variants"][1]["observer"]["gains"] = {"K": [[-380, -57610, -5456737, -4862789]] * 2,
                                           "alpha": [0.8, 1.2]}

MALFORMED = [
    ("not-yaml", "name: [unclosed\n  - : :", "not valid YAML"),
    ("list-top", "- a\n- b\n", "expected a scenario (a YAML mapping)"),
    ("unknown-key", _with("colour", "red"), "colour: unknown key"),
    ("unknown-nested", _with("plant.mass", 3), "plant.mass: unknown key"),
    ("wrong-type", _with("duration", "long"), "duration: expected a number"),
    ("negative-duration", _with("duration", -1.0), "duration: must be > 0"),
    ("alpha-range", yaml.safe_dump(ARM), "variants[1].observer.gains.alpha[1]: must be in (0, 1)"),
    ("dt-not-dividing", _with("plant.physics_dt", 0.0003), "plant.physics_dt"),
    ("missing-model", _with("plant.model", "nope.xml"), "plant.model"),
    ("bad-callback", _with("controller", {"kind": "callback", "poles": [-1, -1],
                                          "callback": "no_such_mod:law"}), "controller.callback"),
    ("backend", _with("plant.backend", "bullet"), "plant.backend"),
    ("controller-kind", _with("controller.kind", "iolc"), "controller.kind"),
    ("poles-positive", _with("controller.poles", [-1, 2]), "controller.poles[1]"),
    ("poles-length", _with("controller.poles", [-1, -2, -3]), "controller.poles"),
    ("noise-negative", _with("sensor.noise_std", [0, -1]), "sensor.noise_std[1]"),
    ("counts-float", _with("sensor.resolver.counts_per_rev", 40.5), "counts_per_rev"),
    ("no-variants", _with("variants", []), "variants"),
    ("dup-variant", _with("variants", [{"name": "a", "observer": {"kind": "oracle"}}] * 2),
     "appears twice"),
    ("observer-kind", _with("variants.0.observer.kind", "luenberger"), "variants[0].observer.kind"),
    ("bad-design-poles", _with("variants.1.observer.gains", {"poles": [[-3, -3, -3]] * 2}),
     "no admissible solution"),
    ("missing-name", _with("name", KeyError), "name: required"),
    ("rate-zero", _with("control.rate", 0), "control.rate"),
]


@pytest.mark.parametrize("label,text,needle", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_scenarios_exit_2_and_write_nothing(label, text, needle, tmp_path):
    p = tmp_path / f"{label}.yaml"
    p.write_text(text)
    out = tmp_path / "out"
    proc = run_cli("run", str(p), "--out", str(out))
    assert_one_line_error(proc, needle)
    assert not out.exists() or not any(out.rglob("*"))


def test_missing_scenario_file(tmp_path):
    assert_one_line_error(run_cli("run", str(tmp_path / "none.yaml")), "no such scenario")


def test_fast_arm_input_gain_equals_gobcf():
    from tdo_mj.parts.robots import flexarm, gobcf

    p = flexarm.PAPER.scaled_h(0.7)
    b = lambda y: flexarm.input_gain(p)(y[None])[0]  # noqa: E731
    rng = np.random.default_rng(0)
    for y in rng.uniform(-3, 3, (50, 2)):
        np.testing.assert_allclose(b(y), gobcf.input_gain(y, p), rtol=1e-14)
