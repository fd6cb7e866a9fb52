"""[hardening] Defects found by hostile testing (issue 12), each reproduced first."""

import json
import textwrap

import pytest
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj import interrupt, service
from tdo_mj.record import load

SCEN = ROOT / "scenarios"


def test_a_stop_between_two_variants_leaves_whole_marked_files(tmp_path, monkeypatch):
    """Defect 2: a stop landing after one variant ended and before the next ticked crashed
    the metrics (a 0-tick trace: 'zero-size array to reduction operation fmax')."""
    from tdo_mj.record.session import Recorder

    end = Recorder.end

    def end_then_stop(self, tr):  # the signal, delivered right between two variants
        end(self, tr)
        if tr.variant == "actual":
            interrupt.STOP.requested = True

    monkeypatch.setattr(Recorder, "end", end_then_stop)
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.2)
    with pytest.raises(KeyboardInterrupt):
        service.run_scenario(p, tmp_path / "o", progress=False)
    d = tmp_path / "o" / "scara-tdc-paper"
    doc = json.loads((d / "metrics.json").read_text())
    assert doc["complete"] is False
    assert doc["variants"]["actual"]["status"] == "complete"
    second = doc["variants"]["tdo"]
    assert second["status"] == "interrupted" and second["u_peak"] == [None, None]
    rec = load(d / "scara-tdc-paper.rrd")
    assert rec["actual"].n_written == 201 and rec["tdo"].n_written == 0
    assert load(d / "tdo.mcap")["tdo"].status == "interrupted"


@pytest.mark.parametrize("name", ["abc\n", "abc\n\n", "x" * 0])
def test_a_name_ending_in_a_newline_is_refused(name, tmp_path):
    """Defect 7: the name check anchored with $ (which matches before a final newline)."""
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.1, name=name)
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "o")), "name:")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def _plugin_scenario(tmp_path, module: str, source: str):
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(source))
    return short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05,
                          controller={"kind": "callback", "callback": f"{module}:law"})


def test_a_plugin_that_exits_on_import_is_an_error_of_that_plugin(tmp_path):
    """Defect 3: a module calling sys.exit(0) on import made tdo-mj exit 0 silently."""
    p = _plugin_scenario(tmp_path, "quitter", "import sys\nsys.exit(0)\n")
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "o")),
                          "controller.callback", "SystemExit")


def test_a_module_beside_the_scenario_does_not_shadow_the_standard_library(tmp_path):
    """Defect 3: the scenario's folder went first on sys.path, so a json.py beside it
    replaced the standard json for the whole process."""
    (tmp_path / "json.py").write_text("raise RuntimeError('the standard json was shadowed')\n")
    p = _plugin_scenario(tmp_path, "mylaw", """
        import json

        def law(k, t, obs, yd, y, u):
            u[:] = json.loads("[0.0, 0.0]")
        """)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "o" / "scara-tdc-paper" / "metrics.json").read_text())
    assert doc["variants"]["actual"]["u_peak"] == [0.0, 0.0]


def test_a_law_that_fails_at_its_first_tick_is_one_line(tmp_path):
    """Defect 2's twin: a callback failing at its first tick hid behind the 0-tick crash."""
    p = _plugin_scenario(tmp_path, "broken", "def law(k, t, obs, yd, y, u):\n    1 / 0\n")
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "o")),
                          "ZeroDivisionError")
