"""[hardening] Defects found by hostile testing (issue 12), each reproduced first."""

import json
import textwrap

import pytest
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.apps import service
from tdo_mj.base import interrupt
from tdo_mj.core.record import load

SCEN = ROOT / "scenarios"


def test_a_stop_between_two_variants_leaves_whole_marked_files(tmp_path, monkeypatch):
    """Defect 2: a stop landing after one variant ended and before the next ticked crashed
    the metrics (a 0-tick trace: 'zero-size array to reduction operation fmax')."""
    from tdo_mj.core.record.session import Recorder

    end = Recorder.end

    def end_then_stop(self, tr):  # the signal, delivered right between two variants
        end(self, tr)
        if tr.variant == "oracle":
            interrupt.STOP.requested = True

    monkeypatch.setattr(Recorder, "end", end_then_stop)
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.2)
    with pytest.raises(KeyboardInterrupt):
        service.run_scenario(p, tmp_path / "o", progress=False)
    d = tmp_path / "o" / "scara-tdc-paper"
    doc = json.loads((d / "metrics.json").read_text())
    assert doc["complete"] is False
    assert doc["variants"]["oracle"]["status"] == "complete"
    second = doc["variants"]["tdo"]
    assert second["status"] == "interrupted" and second["u_peak"] == [None, None]
    rec = load(d / "scara-tdc-paper.rrd")
    assert rec["oracle"].n_written == 201 and rec["tdo"].n_written == 0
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
    assert doc["variants"]["oracle"]["u_peak"] == [0.0, 0.0]


def test_a_law_that_fails_at_its_first_tick_is_one_line(tmp_path):
    """Defect 2's twin: a callback failing at its first tick hid behind the 0-tick crash."""
    p = _plugin_scenario(tmp_path, "broken", "def law(k, t, obs, yd, y, u):\n    1 / 0\n")
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "o")),
                          "ZeroDivisionError")


def test_a_plugin_failing_mid_run_leaves_the_previous_output_in_place(tmp_path):
    """Defect 6: a crash after a run started replaced the previous good folder."""
    good = _plugin_scenario(tmp_path, "law1", "def law(k, t, obs, yd, y, u):\n    u[:] = 0.0\n")
    out = tmp_path / "o"
    assert run_cli("run", str(good), "--out", str(out)).returncode == 0
    before = (out / "scara-tdc-paper" / "metrics.json").read_text()
    bad = _plugin_scenario(tmp_path, "law1", """
        def law(k, t, obs, yd, y, u):
            if k == 20:
                raise RuntimeError("broke at tick 20")
            u[:] = 0.0
        """)
    assert_one_line_error(run_cli("run", str(bad), "--out", str(out)), "broke at tick 20")
    assert (out / "scara-tdc-paper" / "metrics.json").read_text() == before
    assert [p.name for p in out.iterdir()] == ["scara-tdc-paper"]  # no partial folder left


def test_a_kind_that_is_not_a_name_is_one_line(tmp_path):
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.1,
                       variants=[{"name": "a", "observer": {"kind": ["tdo"]}}])
    assert_one_line_error(run_cli("run", str(p)), "variants[0].observer.kind")


def test_a_plugin_module_with_postponed_annotations_and_a_dataclass_loads(tmp_path):
    (tmp_path / "dcobs.py").write_text(textwrap.dedent("""
        from __future__ import annotations
        from dataclasses import dataclass
        import numpy as np

        @dataclass
        class Gains:
            k: float = 1.0

        class Copy:
            needs_state = False
            def __init__(self, ctx):
                self.degrees, self.g = ctx.degrees, Gains()
                self.z_hat, self.d_hat = np.zeros(sum(ctx.degrees)), np.zeros(ctx.q)
            def reset(self, y0, x=None):
                self.z_hat[::2] = y0
            def update(self, y, u_prev, x=None):
                self.z_hat[::2] = y
        """))
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05,
                       variants=[{"name": "c", "observer": {"kind": "plugin",
                                                            "class": "dcobs:Copy"}}])
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr


def test_a_scalar_axis_value_fills_every_output_of_a_one_output_robot(tmp_path):
    import yaml

    from tdo_mj.apps.sweep import spec

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"name": "q1", "base": str(SCEN / "flexjoint-iolc.yaml"),
                                 "overrides": {"duration": 0.05},
                                 "axes": [{"path": "sensor.noise_std", "values": [0, 1e-4]}]}))
    sw = spec.load(f)
    assert [m.sc.sensor.noise_std for m in sw.members] == [[0.0], [1e-4]]


def test_a_derived_axis_value_that_is_not_a_number_is_one_line(tmp_path):
    import yaml

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"name": "bad", "base": str(SCEN / "scara-tdc-paper.yaml"),
                                 "axes": [{"path": "controller.pole_scale",
                                           "values": ["abc"]}]}))
    assert_one_line_error(run_cli("sweep", str(f), "--out", str(tmp_path / "o")),
                          "controller.pole_scale")


def test_the_single_state_fast_path_overflows_like_the_lane_path():
    import numpy as np

    from tdo_mj.parts.robots import flexarm, gobcf

    x = np.array([0, 1e110, 0.3, 1, 0, 0, 0, 0.0])
    with np.errstate(all="ignore"):
        a1, _ = gobcf.a_b(x, flexarm.PAPER)
        a2, _ = gobcf.a_b(x[None], flexarm.PAPER)
    np.testing.assert_array_equal(a1, a2[0])


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs of a given size mounted in tmp_path (root only; skipped elsewhere)."""
    import subprocess

    mounted = []

    def mount(size: str):
        d = tmp_path / f"disk{len(mounted)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip()[:80]})")
        mounted.append(d)
        return d

    yield mount
    for d in mounted:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def test_a_disk_too_small_for_a_run_is_refused_before_it_starts(small_disk, tmp_path):
    """Defect 1: a 300 kB --out made Rerun wait for ever in its flush."""
    out = small_disk("300k")
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.2)
    for flags in ([], ["--no-rrd"]):
        assert_one_line_error(run_cli("run", str(p), "--out", str(out), *flags, timeout=120),
                              "kB free")
    assert list(out.iterdir()) == []


@pytest.mark.slow
def test_a_disk_filling_during_a_run_stops_it_and_keeps_the_previous_output(small_disk,
                                                                            tmp_path):
    """Defect 1: a write failure must end the run promptly, in one line naming the file and
    the cause, and leave the previous good output in place."""
    out = small_disk("12m")
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.3)
    assert run_cli("run", str(p), "--out", str(out)).returncode == 0
    before = (out / "scara-tdc-paper" / "metrics.json").read_text()
    long = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path / "l", 60.0) \
        if (tmp_path / "l").mkdir() is None else None
    proc = run_cli("run", str(long), "--out", str(out), timeout=300)
    assert_one_line_error(proc, "scara-tdc-paper", "left on the device")
    assert (out / "scara-tdc-paper" / "metrics.json").read_text() == before
    assert [x.name for x in out.iterdir()] == ["scara-tdc-paper"]


# --- Defect 4: resource exhaustion foreseen ------------------------------------------------

@pytest.mark.parametrize("duration,over,needle", [
    (1e9, {}, "GB"),  # an 8 GB reference, refused with its estimate and the limit
    (3.0, {"sensor.delay": 10**9}, "sensor.delay"),
    (3.0, {"plant.physics_dt": 1e-9}, "--large"),  # 10^6 sub-steps a tick: merely large
])
def test_a_run_too_big_is_refused_with_its_estimate(duration, over, needle, tmp_path):
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, duration, **over)
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "o"), timeout=60),
                          needle)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_a_plugin_interrupting_validation_stops_at_once(tmp_path):
    """Ctrl-C during validation (here: a plug-in sending SIGINT as it is imported) stops
    the command at once, exit 130, nothing written — validation is not in the graceful-stop
    mode that defers signals to the next tick."""
    p = _plugin_scenario(tmp_path, "ctrlc", """
        import os
        import signal

        os.kill(os.getpid(), signal.SIGINT)

        def law(k, t, obs, yd, y, u):
            u[:] = 0.0
        """)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"), timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# --- Defects 8 and 9: a sweep folder held by one writer; left-overs swept ---------------------

def _sweep_file(tmp_path):
    import yaml

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"name": "lk", "base": str(SCEN / "scara-tdc-paper.yaml"),
                                 "overrides": {"duration": 0.05}, "variants": ["oracle"],
                                 "axes": [{"path": "sensor.seed", "values": [0, 1, 2]}]}))
    return f


def test_a_second_sweep_into_a_busy_folder_is_refused(tmp_path):
    import subprocess
    import sys

    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        folder = tmp_path / "o" / "lk"
        folder.mkdir(parents=True)
        (folder / ".lock").write_text(str(holder.pid))
        assert_one_line_error(run_cli("sweep", str(_sweep_file(tmp_path)), "--out",
                                      str(tmp_path / "o")), "another sweep", str(holder.pid))
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lock is taken over
    assert run_cli("sweep", str(_sweep_file(tmp_path)), "--out",
                   str(tmp_path / "o")).returncode == 0
    assert not (tmp_path / "o" / "lk" / ".lock").exists()


def test_resume_keeps_one_row_per_lane(tmp_path):
    import pyarrow.parquet as pq

    f = _sweep_file(tmp_path)
    assert run_cli("sweep", str(f), "--out", str(tmp_path / "o")).returncode == 0
    rows = tmp_path / "o" / "lk" / "rows.jsonl"
    lines = rows.read_text().splitlines()
    rows.write_text("\n".join(lines + lines[1:]) + "\n")  # two writers' worth of rows
    assert run_cli("sweep", str(f), "--out", str(tmp_path / "o")).returncode == 0
    assert pq.read_table(tmp_path / "o" / "lk" / "sweep.parquet").num_rows == 3


def test_a_damaged_rows_file_is_run_again_not_a_traceback(tmp_path):
    f = _sweep_file(tmp_path)
    folder = tmp_path / "o" / "lk"
    folder.mkdir(parents=True)
    (folder / "rows.jsonl").write_bytes(b"\xff\xfe{not json\n[1, 2]\n")
    proc = run_cli("sweep", str(f), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr


def test_a_killed_runs_partial_folder_is_swept_at_the_next_run(tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "o"
    stale = out / f".scara-tdc-paper.partial-{dead.pid}"
    stale.mkdir(parents=True)
    (stale / "oracle.mcap").write_bytes(b"half a file")
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05)
    assert run_cli("run", str(p), "--out", str(out)).returncode == 0
    assert not stale.exists()
    assert [x.name for x in out.iterdir()] == ["scara-tdc-paper"]


def test_out_that_is_a_file_is_one_line(tmp_path):
    (tmp_path / "f").write_text("x")
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05)
    assert_one_line_error(run_cli("run", str(p), "--out", str(tmp_path / "f")), "is a file")


@pytest.mark.parametrize("args,needle", [
    (["golden", "scenarios/scara-tdc-paper.yaml", "--decimate", "0"], "--decimate"),
    (["golden", "scenarios/scara-tdc-paper.yaml", "--decimate", "-3"], "--decimate"),
    (["check-model", "assets/scara.xml", "--states", "0"], "--states"),
    (["diff", "tests/golden/scara-tdc-paper", "tests/golden/scara-tdc-paper", "--rtol", "nan"],
     "--rtol"),
    (["report", "--grid", "nan", "--out", "/nonexistent-report"], "--grid"),
])
def test_bad_flag_values_are_one_line(args, needle, tmp_path):
    """Defect 6: these were accepted (and wrote 2-message files, or checked nothing)."""
    assert_one_line_error(run_cli(*args, "--out", str(tmp_path / "o")) if args[0] == "golden"
                          else run_cli(*args), needle)
    assert not (tmp_path / "o").exists()
