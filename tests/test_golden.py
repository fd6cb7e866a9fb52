"""[recordings] Regression over the golden traces of the shipped scenarios (issue 5, Show 5).

Regenerate: ``tdo-mj golden scenarios/*.yaml --out tests/golden --decimate 20``."""

import mujoco
import pytest
from conftest import ROOT, short_scenario

from tdo_mj import runner, scenario
from tdo_mj.record import assert_traces_close, compare, load

GOLDEN = ROOT / "tests" / "golden"
SHIPPED = sorted((ROOT / "scenarios").glob("*.yaml"))
RTOL, ATOL = 1e-9, 1e-12


def _golden(name: str) -> dict:
    g = load(GOLDEN / name)
    recorded = {tr.meta["mujoco_version"] for tr in g.values()}
    if recorded != {mujoco.__version__}:
        pytest.skip(f"golden traces of {name} were written with MuJoCo {recorded}, this is "
                    f"{mujoco.__version__}: regenerate (tests/golden/README.md)")
    return g


def test_every_shipped_scenario_has_a_golden_trace():
    assert sorted(p.name for p in GOLDEN.iterdir() if p.is_dir()) == sorted(p.stem for p in SHIPPED)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_matches_its_golden_trace(path):
    expected = _golden(path.stem)
    actual = runner.run(scenario.load(path))
    assert set(actual) == set(expected)
    assert_traces_close(actual, expected, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("over,variant", [
    ({"controller.poles": [-21, -20, -20, -20]}, "oracle"),  # a controller gain
    ({"variants": [{"name": "tdo-ia", "observer": {"kind": "tdo-ia", "gains": {
        "poles": [[-300, -30, -41], [-300, -30, -40]]}}}]}, "tdo-ia"),  # an observer gain
], ids=["controller-pole", "observer-pole"])
def test_golden_comparison_catches_a_changed_gain(over, variant, tmp_path):
    name = "flexarm-ioltdc-paper" if variant == "oracle" else "scara-tdc-paper"
    expected = _golden(name)
    dur = 3.0 if name.startswith("flexarm") else 2.0
    p = short_scenario(ROOT / "scenarios" / f"{name}.yaml", tmp_path, dur, **over)
    actual = runner.run(scenario.load(p))
    diffs = compare({variant: actual[variant]}, {variant: expected[variant]}, RTOL, ATOL)
    assert diffs, "a changed gain must change the trace"
    with pytest.raises(AssertionError, match=r"variant .*differs at t = "):
        assert_traces_close(actual[variant], expected[variant], rtol=RTOL, atol=ATOL)
