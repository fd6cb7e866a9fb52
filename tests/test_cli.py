"""[daily-use] The command's own help: usage once, --version, an example per command, a
reader that goes away (issue 13, Deliver 4)."""

import os
import sys

import pytest
from conftest import run_cli

from tdo_mj import __version__
from tdo_mj.cli import main as cli


def test_no_command_prints_the_usage_once_and_exits_2():
    proc = run_cli()
    assert proc.returncode == 2
    assert proc.stderr.count("usage: tdo-mj") == 1 and "tdo-mj: error" not in proc.stderr
    assert "tdo-mj run scenarios/" in proc.stderr  # the description says where to start


def test_version():
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"tdo-mj {__version__}"


def test_every_command_has_a_description_and_an_example():
    p = cli.build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        text = sp.format_help()
        assert sp.description, name
        assert "example:\n  tdo-mj " + name in text, name


def test_a_reader_that_goes_away_gives_no_traceback(monkeypatch, capsys):
    r, w = os.pipe()
    os.close(r)  # the reader (| head) is gone
    out = os.fdopen(w, "w")
    monkeypatch.setattr(sys, "stdout", out)
    code = cli.main(["design-gains", "--poles", "-300", "-100", "-60", "-40", "-20", "--L",
                     "0.001", "--json"])
    assert code == 0
    assert "Traceback" not in capsys.readouterr().err


def test_design_gains_says_what_would_be_admissible():
    import re

    from conftest import assert_one_line_error

    from tdo_mj.parts.observers import design

    proc = run_cli("design-gains", "--poles", "-3", "-3", "-3", "--L", "0.001")
    assert_one_line_error(proc, "no admissible solution", "admissible, e.g.:")
    trial = re.search(r"admissible, e\.g\.: ([-0-9.e ]+) \(", proc.stderr).group(1).split()
    assert design.design([float(p) for p in trial], 1e-3)  # the suggestion is admissible
    assert "5 for the flexarm" in run_cli("design-gains", "--help").stdout


def test_mujoco_warnings_name_their_variant_and_a_rerun_says_what_it_replaced(tmp_path):
    """Issue 13, Deliver 6: no silent surprises."""
    from conftest import ROOT, short_scenario

    # the SCARA's paper-form TDO: certified unstable (ρ ≥ 1.09 at every pose, the tuned file),
    # so it blows up whatever the round-off (at 0.26 s here) — unlike the arm's input-aware
    # TDO, whose divergence within 3 s round-off decides (docs/theory.md §15)
    p = short_scenario(ROOT / "scenarios" / "scara-tdc-paper.yaml", tmp_path, 1.0,
                       variants=[{"name": "tdo", "observer": {"kind": "tdo", "gains": {
                           "poles": [[-300, -30, -40], [-300, -30, -40]]}}}])
    first = run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-rrd")
    assert first.returncode == 0 and "replaced" not in first.stdout
    assert "MuJoCo warning (tdo): " in first.stderr
    again = run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-rrd")
    assert "replaced the earlier run in" in again.stdout and "(2 files)" in again.stdout


def test_golden_does_not_write_into_the_regression_set_unless_asked():
    p = cli.build_parser()
    args = p.parse_args(["golden", "scenarios/scara-tdc-paper.yaml"])
    assert "tests/golden" not in args.out


@pytest.mark.slow
def test_progress_shows_on_a_terminal_and_not_in_a_pipe(tmp_path):
    """Issue 13, Deliver 1: a bar with an ETA (tqdm) on a terminal; nothing in a pipe."""
    import pty
    import subprocess

    from conftest import ROOT, short_scenario

    p = short_scenario(ROOT / "scenarios" / "scara-tdc-paper.yaml", tmp_path, 3.0)
    cmd = [sys.executable, "-m", "tdo_mj", "run", str(p), "--out", str(tmp_path / "o"),
           "--no-rrd", "--no-mcap"]
    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        seen += chunk
    assert proc.wait(timeout=300) == 0
    os.close(master)
    assert b"%|" in seen and b"tick" in seen, seen[-500:]
    piped = run_cli(*cmd[3:])
    assert piped.returncode == 0 and "%|" not in piped.stderr


def test_times_in_metrics_json_read_as_decimals(tmp_path):
    import json

    from conftest import ROOT, short_scenario

    p = short_scenario(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml", tmp_path, 0.1,
                       variants=[{"name": "numdiff", "observer": {"kind": "numdiff"}}])
    assert run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-rrd",
                   "--no-mcap").returncode == 0
    text = (tmp_path / "o" / "flexarm-ioltdc-paper" / "metrics.json").read_text()
    assert json.loads(text)["variants"]["numdiff"]["diverged_at"] == 0.026
    assert "0.026000000000000002" not in text


def test_a_default_is_written_once_and_every_face_reads_it():
    """The CLI's option, the service's keyword and the application's parameter have one
    default, tdo_mj/base/defaults.py's: change it there and all three follow."""
    import inspect

    from tdo_mj.apps import outputs, service
    from tdo_mj.apps.tune import goals
    from tdo_mj.apps.tune import run as tune_run
    from tdo_mj.base import defaults as D

    p = cli.build_parser()
    tune = p.parse_args(["tune", "x.yaml"])
    assert (tune.budget, tuple(tune.model_scales), tune.verify, tuple(tune.poses)) == (
        D.TUNE_BUDGET, D.TUNE_MODEL_SCALES, D.TUNE_VERIFY, D.TUNE_POSES)
    assert (tune.seed, tune.population, tune.generations, tune.margin) == (
        D.GOALS_SEED, D.GOALS_POPULATION, D.GOALS_GENERATIONS, D.GOALS_MARGIN)
    run = p.parse_args(["run", "x.yaml"])
    assert (run.out, run.pose_rate) == (D.OUT, D.POSE_RATE)
    for fn in (service.tune, tune_run.tune):
        kw = inspect.signature(fn).parameters
        assert kw["budget"].default == D.TUNE_BUDGET and kw["verify"].default == D.TUNE_VERIFY
        assert tuple(kw["model_scales"].default) == D.TUNE_MODEL_SCALES
    kw = inspect.signature(goals.design).parameters
    assert (kw["seed"].default, kw["margin"].default, kw["population"].default) == (
        D.GOALS_SEED, D.GOALS_MARGIN, D.GOALS_POPULATION)
    kw = inspect.signature(outputs.run_scenario).parameters
    assert (kw["out"].default, kw["pose_rate"].default) == (D.OUT, D.POSE_RATE)
    assert inspect.signature(service.compare).parameters["out"].default == D.COMPARE_OUT
    assert p.parse_args(["compare"]).out == D.COMPARE_OUT
    assert p.parse_args(["report"]).out == D.REPORT_OUT
