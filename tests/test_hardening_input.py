"""[hardening] Bad input, issue 21 (the input helper's defects): each reproduced first.

Bad input is one line naming the key (or option) and the accepted range, exit 2, never a
traceback; the hostile files of these defects are ``tests/hostile/input-*.yaml``."""

import copy
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli

from tdo_mj.base.errors import UserError
from tdo_mj.core import scenario
from tdo_mj.parts.observers import design

VALID = ROOT / "tests" / "hostile" / "valid.yaml"  # the SCARA's TDC, 0.05 s


def _doc() -> dict:
    return yaml.load(VALID.read_text(), Loader=scenario.YamlLoader)


def _load(tmp_path, doc: dict):
    """in: a scenario document (the model path as valid.yaml has it).  out: its load."""
    doc = copy.deepcopy(doc)
    doc["plant"]["model"] = str(ROOT / "assets" / "scara.xml")
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc))
    return scenario.load(p)


def _refused(tmp_path, doc: dict, *needles: str) -> str:
    with pytest.raises(UserError) as e:
        _load(tmp_path, doc)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 300, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


# 11. extreme numbers


def test_design_of_one_state_places_both_poles():
    """n = 1 (two poles, which the message allows) broadcast K against a 2-gain vector."""
    (sol,) = design.design([-300, -100], 0.001)
    assert len(sol.K) == 1
    assert sorted(p.real for p in sol.poles) == pytest.approx([-300, -100])


def test_design_without_solution_says_so_instead_of_recursing():
    """The suggestion tried nearby sets by calling design, whose failures suggested again:
    a RecursionError 2510 lines long."""
    with pytest.raises(UserError, match="no admissible solution") as e:
        design.design([-600, -630, -600, -630, -660], 0.001)
    assert "admissible, e.g.:" in str(e.value)


def test_design_gains_cli_one_state_and_no_solution():
    assert run_cli("design-gains", "--poles", "-300", "-100", "--L", "0.001").returncode == 0
    assert_one_line_error(run_cli("design-gains", "--poles", "-600", "-630", "-600", "-630",
                                  "-660", "--L", "0.001"), "no admissible solution")


@pytest.mark.parametrize("args, needle", [
    (["--poles", "-1e200", "-30", "-40", "--L", "0.001"], "|p| must be ≤ 1e+09"),
    (["--poles", "-300", "-30", "-40", "--L", "1e308"], "--L: must be in [1e-06, 1000]"),
])
def test_design_gains_refuses_extreme_numbers(args, needle):
    assert_one_line_error(run_cli("design-gains", *args), needle)


def test_tdo_pole_beyond_the_limit_is_refused_naming_it(tmp_path):
    d = _doc()
    d["variants"][1]["observer"]["gains"]["poles"][0][0] = -1e200
    _refused(tmp_path, d, "variants[1].observer.gains.poles[0][0]", "[-1e+09, 0)")


@pytest.mark.parametrize("key, value, needle", [
    ("controller.model_scale", 1e-308, "controller.model_scale: must be in [0.001, 1000]"),
    ("controller.poles", [-1e200, -15], "controller.poles[0]: must be in [-1e+09, 0)"),
    ("reference.model_poles", [-1e200, -15], "reference.model_poles[0]: must be in"),
])
def test_extreme_scenario_numbers_are_refused_with_their_range(tmp_path, key, value, needle):
    d = _doc()
    sec, k = key.split(".")
    d[sec][k] = value
    _refused(tmp_path, d, needle)


def test_cli_number_options_take_the_keys_ranges():
    """tune --model-scales and analyze --rates set scenario keys: the same range, one line
    naming the option (analyze --rates 1e308 was a 2510-line RecursionError)."""
    assert_one_line_error(run_cli("tune", str(VALID), "--model-scales", "1e-308"),
                          "--model-scales: must be in [0.001, 1000], got 1e-308")
    assert_one_line_error(run_cli("analyze", str(VALID), "--rates", "1e308"),
                          "--rates: must be in [0.001, 1e+06], got 1e+308")


# 25. the nesting message only for nesting


def test_a_huge_rate_says_rate_not_nesting(tmp_path):
    d = _doc()
    d["control"]["rate"] = 1e308
    msg = _refused(tmp_path, d, "control.rate: must be in [0.001, 1e+06], got 1e+308")
    assert "nested" not in msg


def test_nesting_is_measured_not_inferred_from_a_recursion_error(tmp_path):
    deep = "x"
    for _ in range(70):
        deep = [deep]
    d = _doc()
    d["description"] = deep  # 70 levels: loads in YAML, would recurse nowhere
    _refused(tmp_path, d, "nested too deeply", "more than 64 levels")
    d["description"] = [[["x"]]]  # a few levels: the schema's own message
    msg = _refused(tmp_path, d, "description: expected a string")
    assert "nested" not in msg


def test_a_self_referencing_anchor_is_nesting(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: &a [*a]\n")
    with pytest.raises(UserError, match="nested too deeply"):
        scenario.load(p)


# 16. diff of recordings that cannot be compared

GOLDEN = ROOT / "tests" / "golden"


def test_diff_of_two_robots_is_not_comparable_exit_2():
    """It raised a broadcast error (exit 1, 'they differ') on the shared variant."""
    for b in ("flexjoint-iolc", "flexjoint-iolc/oracle.mcap"):
        proc = run_cli("diff", str(GOLDEN / "scara-tdc-paper"), str(GOLDEN / b))
        assert_one_line_error(proc, "not comparable", "other robots", "scara", "flexjoint")


def test_traces_without_a_shared_variant_or_of_other_widths_are_not_comparable():
    import dataclasses

    from tdo_mj.core.record import diff, load

    a = load(GOLDEN / "scara-tdc-paper" / "oracle.mcap")
    renamed = {"other": dataclasses.replace(a["oracle"], variant="other")}
    with pytest.raises(UserError, match="no variant in common"):
        diff(a, renamed)
    narrow = {"oracle": dataclasses.replace(a["oracle"], z_hat=a["oracle"].z_hat[:, :3])}
    with pytest.raises(UserError, match=r"oracle: z_hat is \(4,\) .* \(3,\) in expected"):
        diff(a, narrow)
    assert diff(a, {}) != []  # one side empty: the variant is a difference


# 17. sweep overrides (and axes) of every shape


def _sweep(tmp_path, overrides, axes=None) -> Path:
    doc = {"name": "s", "base": str(VALID), "overrides": overrides,
           "axes": axes or [{"path": "sensor.seed", "values": [0, 1]}]}
    p = tmp_path / "sw.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.mark.parametrize("overrides, needle", [
    ({"plant": 3}, "plant: expected a mapping, got int"),  # was 'int' not subscriptable
    ({"plant.model": 3}, "plant.model: expected a file path"),
    ({"plant.model": "nope.xml"}, "plant.model: no such file"),
    ({"control": 3}, "control: expected a mapping"),
    ({"control.rate": "fast"}, "control.rate: expected a number"),
    ({"variants": 3}, "variants: expected a non-empty list"),
    ({"variants[0]": 3}, "variants[0]: expected a mapping"),
    ({"duration": "long"}, "duration: expected a number"),
    ({"sensor.noise_std[7]": 1}, "unknown path"),
    ({"": 1}, "bad path"),
    (3, "overrides: expected a mapping"),
    ("plant", "overrides: expected a mapping"),
])
def test_every_override_shape_is_one_line(tmp_path, overrides, needle):
    from tdo_mj.apps.sweep import spec

    with pytest.raises(UserError) as e:
        spec.load(_sweep(tmp_path, overrides))
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_bad_override_with_a_duration_scale_or_variant_selection_is_one_line(tmp_path):
    """The report scales a sweep's duration and a sweep may select variants: both read the
    overridden base before it was validated (float('long'), 3['name'])."""
    from tdo_mj.apps.sweep import spec

    with pytest.raises(UserError, match="duration: expected a number"):
        spec.load(_sweep(tmp_path, {"duration": "long"}), duration_scale=0.5)
    p = _sweep(tmp_path, {"variants": [3]})
    doc = yaml.safe_load(p.read_text())
    doc["variants"] = ["oracle"]
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError, match=r"variants\[0\]: expected a mapping"):
        spec.load(p)


def test_an_axis_that_replaces_a_section_before_a_derived_axis_is_one_line(tmp_path):
    from tdo_mj.apps.sweep import spec

    axes = [{"path": "control", "values": [3]},
            {"path": "controller.pole_scale", "values": [1.0]}]
    with pytest.raises(UserError, match="control"):
        spec.load(_sweep(tmp_path, {}, axes))


def test_a_sweep_with_an_int_plant_override_exits_2():
    assert_one_line_error(run_cli("sweep", str(ROOT / "tests" / "hostile" /
                                              "input-sweep-overrides-plant-int.yaml")),
                          "plant: expected a mapping")


# 24. numpy warnings on the way to a refusal


def test_kalman_r_beyond_its_range_is_refused_naming_r(tmp_path):
    """r: 1e300 squared to R = inf (a RuntimeWarning, then an error naming observer.q);
    r: 1e-300 squared to 0, the same. R = r² must be a normal float: r in [1e-150, 1e150]."""
    d = _doc()
    for r in (1e300, 1e-300):
        d["variants"] = [{"name": "k", "observer": {"kind": "kalman", "q": 1e10, "r": r}}]
        _refused(tmp_path, d, "variants[0].observer.r: must be in [1e-150, 1e+150]")


def _cli_with(body: str) -> tuple[int, str]:
    """in: the body of a ``run`` command (Python, indented 4).  out: (exit code, stderr) of
    tdo-mj run with that body, in a fresh interpreter (pytest would catch the warnings)."""
    import subprocess
    import sys

    code = ("import sys\nimport numpy as np\nfrom tdo_mj.cli import main as cli\n"
            "from tdo_mj.cli.commands import run as commands\n"
            "from tdo_mj.base.errors import UserError\n"
            f"def body(args):\n{body}\n"
            "commands._run = body\n"
            f"sys.exit(cli.main(['run', {str(VALID)!r}]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT)
    return proc.returncode, proc.stderr


def test_a_refusal_prints_one_line_without_numpy_warnings():
    code, err = _cli_with("    np.float64(1e308) * 10\n"  # RuntimeWarning: overflow
                          "    raise UserError('observer.r: must be in [1e-150, 1e+150]')")
    assert code == 2 and err == "tdo-mj: error: observer.r: must be in [1e-150, 1e+150]\n", err


def test_the_warnings_of_a_command_that_goes_on_are_still_printed():
    code, err = _cli_with("    np.float64(1e308) * 10\n    return 0")
    assert code == 0 and "RuntimeWarning: overflow encountered" in err, err


# 26. analyze: the variants it can linearise, and the one it cannot named

BLIND = '''
import numpy as np


class Blind:
    """An observer that keeps no state it exposes (no get_state/set_state)."""

    def __init__(self, ctx):
        self.z_hat, self.d_hat = np.zeros(sum(ctx.degrees)), np.zeros(ctx.q)

    def reset(self, y0, x=None):
        pass

    def update(self, y, u_prev, x=None):
        pass
'''


def _blind_scenario(tmp_path, with_oracle: bool) -> Path:
    (tmp_path / "blind_observer.py").write_text(BLIND)
    d = _doc()
    d["plant"]["model"] = str(ROOT / "assets" / "scara.xml")
    blind = {"name": "blind", "observer": {"kind": "plugin", "class": "blind_observer:Blind"}}
    d["variants"] = ([{"name": "oracle", "observer": {"kind": "oracle"}}] if with_oracle
                     else []) + [blind]
    p = tmp_path / "blind.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_analyze_reports_the_others_and_names_the_variant_it_cannot_linearise(tmp_path):
    """One plug-in without get_state aborted the whole command (exit 2, nothing analysed)."""
    import json

    p = _blind_scenario(tmp_path, with_oracle=True)
    proc = run_cli("analyze", str(p))
    assert proc.returncode == 0, proc.stderr
    rows = {ln.split()[0]: ln for ln in proc.stdout.splitlines() if ln.split()[:1] in
            (["oracle"], ["blind"])}
    assert "stable" in rows["oracle"], proc.stdout
    assert "cannot linearise: the observer (Blind) exposes no" in rows["blind"], proc.stdout
    assert "get_state" in rows["blind"]
    proc = run_cli("analyze", str(p), "--json")
    doc = json.loads(proc.stdout)
    assert {r["variant"] for r in doc["results"]} == {"oracle"}
    assert "get_state" in doc["cannot_linearise"]["blind"]
    assert doc["prediction"]["blind"] == "cannot linearise"


def test_analyze_with_no_linearisable_variant_is_refused(tmp_path):
    assert_one_line_error(run_cli("analyze", str(_blind_scenario(tmp_path, False))),
                          "blind: cannot be linearised: the observer (Blind)")


@pytest.mark.parametrize("args, needle", [
    (["check-model", str(ROOT / "assets" / "scara.xml"), "--states", "1000000000000"],
     "--states: must be in [1, 100000]"),  # was a 29 TiB allocation's traceback
    (["run", str(VALID), "--pose-rate", "nan"], "--pose-rate: must be finite"),  # ran
    (["run", str(VALID), "--pose-rate", "1e308"], "--pose-rate: must be in [0, 1e+06]"),
])
def test_other_number_options_have_ranges(args, needle, tmp_path):
    assert_one_line_error(run_cli(*args, cwd=tmp_path), needle)
    assert not (tmp_path / "logs").exists()
