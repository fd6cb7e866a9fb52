"""[layers] docs/extending.md's worked controller law runs as the page shows it: its module,
taken from the page and loaded as a built-in kind would be, registers ``pd``; the registry
refuses it for the arm naming what it needs; on the SCARA it gives the PD plug-in's trace
(examples/pd_controller.py, the same gains) to within round-off, and the loop tracks.

The bound is measured: the two forms sum the same terms in another order, and on the true
states their torques (up to 12.4 N m) differ by at most 1.1e-14 N m over the 0.6 s run;
1e-9 N m leaves room for another kernel, while a gain off by 1e-6 moves them by 6e-7 N m.
Behind the resolver (backward differences) the same 1e-6 moves the torque by 0.1 N m — one
count read otherwise —, so that variant is held to tracking only: both forms' final errors
are below 1e-3 rad (2 % of the step is 0.02 rad).
"""

import importlib.util
import re

import numpy as np
import pytest
import yaml
from conftest import ROOT

from tdo_mj.base.errors import UserError
from tdo_mj.core import runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.robots import ROBOTS

PAGE = ROOT / "docs" / "extending.md"
INERTIA, OMEGA = [0.0527, 0.0103], 30.0  # motor-side M / N of the SCARA's joints; a double pole


@pytest.fixture
def pd_kind(tmp_path):
    """The page's module, written out and imported: ``pd`` registered for the test only."""
    text = PAGE.read_text(encoding="utf-8")
    section = text.split("## A controller law", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    path = tmp_path / "pd_law.py"
    path.write_text(code)
    registry.kinds("controller")  # the built-ins first, as in a run
    saved = dict(registry.CONTROLLERS)
    spec = importlib.util.spec_from_file_location("pd_law", path)
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
    try:
        yield registry.CONTROLLERS["pd"]
    finally:
        registry.CONTROLLERS.clear()
        registry.CONTROLLERS.update(saved)


def _scenario(tmp_path, name: str, controller: dict) -> scenario.Scenario:
    d = yaml.safe_load((ROOT / "examples" / "scara-pd.yaml").read_text())
    d.update(name=name, duration=0.6, controller=controller)
    d["plant"]["model"] = str(ROOT / "assets" / "scara.xml")
    d["control"]["torque_limit"] = [20, 8]
    d["variants"] = [{"name": "oracle", "observer": {"kind": "oracle"}},
                     {"name": "numdiff", "observer": {"kind": "numdiff"}}]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return scenario.load(path)


def test_the_page_s_law_registers_with_what_it_needs(pd_kind):
    assert [r for r, rb in ROBOTS.items() if pd_kind.for_robot(rb)] == ["scara"]
    with pytest.raises(UserError, match=r"^controller.kind: pd is not for the flexarm \(it "
                                        r"needs outputs of relative degree 2"):
        registry.lookup("controller", "pd", "controller.kind", ROBOTS["flexarm"])


def test_the_page_s_law_is_the_plug_in_s_and_tracks(pd_kind, tmp_path):
    (tmp_path / "pd_controller.py").write_text((ROOT / "examples" / "pd_controller.py").read_text())
    inertia = np.array(INERTIA)
    plug = {"kind": "plugin", "class": "pd_controller:PD",
            "params": {"kp": (inertia * OMEGA ** 2).tolist(), "kff": INERTIA,
                       "kd": (2 * inertia * OMEGA).tolist(), "limit": [20, 8]}}
    built = {"kind": "pd", "poles": [-OMEGA, -OMEGA], "inertia": INERTIA}
    a = runner.run(_scenario(tmp_path, "plug", plug))
    b = runner.run(_scenario(tmp_path, "built", built))
    assert np.max(np.abs(a["oracle"].u - b["oracle"].u)) < 1e-9
    for tr in (*a.values(), *b.values()):
        n = tr.n_written
        assert not tr.diverged and n == len(tr.t)
        err = np.abs(tr.y_d[n - 1, :, 0] - tr.y_true[n - 1])
        assert np.all(err < 0.02 * np.abs(tr.y_d[n - 1, :, 0])), (tr.variant, err)
