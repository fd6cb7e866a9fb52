"""[hardening] writing files (issue 21): every result — a tuned scenario, the report's
folder, the comparison's folder, a screenshot — is written whole or the previous one kept
(:mod:`tdo_mj.base.atomic`), its destination is checked before any work starts, and a failure
is one line with exit 2."""

import errno
import os
import pathlib
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, short_scenario

from tdo_mj.apps import tune as T
from tdo_mj.base import atomic
from tdo_mj.base.errors import UserError
from tdo_mj.cli import main as cli
from tdo_mj.core import scenario

FLEXJOINT = ROOT / "scenarios" / "flexjoint-iolc.yaml"
OPTIONS = dict(budget=25, poses=("start", "target"), verify=1, keep_poles=False)


def full_disk(monkeypatch, after: int = 4096) -> None:
    """Every Path.write_bytes/write_text writes ``after`` bytes, then meets a full disk."""
    def write(self, data, *a, **k):
        with open(self, "wb") as f:
            f.write((data.encode() if isinstance(data, str) else data)[:after])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    monkeypatch.setattr(pathlib.Path, "write_bytes", write)
    monkeypatch.setattr(pathlib.Path, "write_text", write)


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name or
                  ".old-" in p.name)


def one_line(capsys, code: int, *needles: str) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


def refuse(*_a, **_k):
    raise AssertionError("the work started before the destination was checked")


# --- the mechanism ------------------------------------------------------------------------

def test_atomic_write_on_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch):
    f = tmp_path / "old.txt"
    f.write_text("the previous result\n")
    full_disk(monkeypatch)
    with pytest.raises(UserError, match="No space left on device") as e:
        atomic.write_text(f, "x" * 10_000)
    assert str(f) in str(e.value)
    monkeypatch.undo()
    assert f.read_text() == "the previous result\n"
    assert hidden(tmp_path) == []  # no temporary left


def test_atomic_folder_keeps_the_old_one_on_a_failure_or_an_interrupt(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    for exc in (KeyboardInterrupt, OSError(errno.ENOSPC, "No space left on device")):
        with pytest.raises(KeyboardInterrupt if exc is KeyboardInterrupt else UserError):
            with atomic.Folder(out) as tmp:
                (tmp / "a.txt").write_text("new")
                raise exc
        assert [p.name for p in out.iterdir()] == ["a.txt"] and \
            (out / "a.txt").read_text() == "old"
        assert hidden(tmp_path) == []
    with atomic.Folder(out) as tmp:
        (tmp / "b.txt").write_text("new")
    assert [p.name for p in out.iterdir()] == ["b.txt"] and hidden(tmp_path) == []


def test_a_folder_with_carry_keeps_the_files_it_does_not_make(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "DRIFT.md").write_text("kept")
    (out / "fig.png").write_text("old")
    with atomic.Folder(out, carry=True) as tmp:
        (tmp / "fig.png").write_text("new")
    assert (out / "DRIFT.md").read_text() == "kept" and (out / "fig.png").read_text() == "new"


def test_dead_writers_leftovers_are_swept_even_unnamed_ones(tmp_path):
    """``compare --out .`` once left ``..partial-<pid>`` (no name before the dot), which the
    sweep's pattern did not match: never cleaned."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    for name in (f"..partial-{dead.pid}", f".cmp.partial-{dead.pid}", f".cmp.old-{dead.pid}"):
        (tmp_path / name).mkdir()
    (tmp_path / f".shot.png.partial-{dead.pid}").write_bytes(b"half")
    (tmp_path / f".mine.partial-{os.getpid()}").mkdir()  # this process's own: kept
    (tmp_path / "cmp").mkdir()  # the swap happened: its .old is a leftover
    atomic.sweep(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f".mine.partial-{os.getpid()}", "cmp"]


def test_a_previous_folder_set_aside_by_a_killed_swap_is_put_back(tmp_path):
    """Killed between the swap's two renames: the previous result is ``.<name>.old-<pid>``
    and ``<name>`` is missing; the next writer puts it back, not away."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f".cmp.old-{dead.pid}").mkdir()
    (tmp_path / f".cmp.old-{dead.pid}" / "COMPARE.md").write_text("previous")
    (tmp_path / f".cmp.partial-{dead.pid}").mkdir()
    atomic.sweep(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["cmp"]
    assert (tmp_path / "cmp" / "COMPARE.md").read_text() == "previous"


@pytest.mark.parametrize("kind,make,needle", [
    ("file", "folder", "is a folder"),
    ("folder", "file", "is a file"),
    ("file", None, "too long"),
    ("folder", None, "too long"),
])
def test_destination_is_checked(tmp_path, kind, make, needle):
    p = tmp_path / ("x.png" if make else "a" * 251 + ".png")  # 255 bytes: a valid name,
    if make == "folder":                                      # its temporary's is not
        p.mkdir()
    elif make == "file":
        p.write_text("")
    with pytest.raises(UserError, match=needle):
        atomic.check_destination(p, kind)


@pytest.mark.parametrize("where", [".", "..", "/", "/proc/x", "/sys/x", "/proc"])
def test_destination_refuses_the_current_folder_and_proc(where, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError, match=r"current folder|inside /proc|inside /sys"):
        atomic.check_destination(where, "folder")


def test_a_missing_folder_is_refused_for_a_file(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        atomic.check_destination(tmp_path / "no" / "x.yaml", "file")
    assert atomic.check_destination(tmp_path / "no" / "deeper", "folder")  # created later


# --- tune --out ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """A small real search (2 s): the flexjoint's eso at model scale 1."""
    d = tmp_path_factory.mktemp("tune")
    sc = short_scenario(FLEXJOINT, d, duration=0.2)
    res = T.tune(sc, "eso", OPTIONS["budget"], (1.0,), OPTIONS["verify"], False,
                 OPTIONS["poses"], False)
    assert res["chosen"] is not None
    return sc, res


def test_tune_out_on_a_full_disk_keeps_the_old_file(tuned, tmp_path, monkeypatch):
    """Defect 3: the old file was truncated to the 4096 bytes written before the disk
    filled (invalid YAML)."""
    sc, res = tuned
    old = tmp_path / "OLD.yaml"
    old.write_text(sc.read_text())
    full_disk(monkeypatch)
    with pytest.raises(UserError, match=r"OLD\.yaml.*No space left on device"):
        T.write(res, sc, old)
    monkeypatch.undo()
    assert old.read_text() == sc.read_text()
    assert hidden(tmp_path) == []


def test_tune_refuses_to_overwrite_its_scenario(tmp_path, capsys, monkeypatch):
    """Defect 7: ``tune S.yaml --out S.yaml``, or through a link, overwrote the input."""
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.2)
    link, hard = tmp_path / "link.yaml", tmp_path / "hard.yaml"
    link.symlink_to(sc)
    os.link(sc, hard)
    before = sc.read_text()
    monkeypatch.setattr(T, "tune", refuse)
    for out, src in ((sc, sc), (link, sc), (sc, link), (hard, sc)):
        code = cli.main(["tune", str(src), "--variant", "eso", "--out", str(out)])
        one_line(capsys, code, "is the scenario being tuned")
    assert sc.read_text() == before


def test_tuned_file_names_the_whole_command_and_a_scenario_of_its_own(tuned, tmp_path):
    """Defect 28: the comment dropped --poses, --budget, --keep-poles, --verify, and the
    written scenario kept the original's name (running it replaced that run's logs/)."""
    sc, res = tuned
    out = T.write(res, sc, tmp_path / "mine.yaml", options={**OPTIONS, "keep_poles": True})
    head = out.read_text().splitlines()[0]
    for opt in ("--variant eso", "--budget 25", "--poses start target", "--model-scales 1",
                "--verify 1", "--keep-poles", f"--out {out}"):
        assert opt in head, (opt, head)
    assert scenario.load(out).name == "mine"
    # written under the tuned scenario's own file name elsewhere: a name still its own
    (tmp_path / "b").mkdir()
    other = T.write(res, sc, tmp_path / "b" / "flexjoint-iolc.yaml", options=OPTIONS)
    assert scenario.load(other).name == "flexjoint-iolc-tuned"
    assert "--keep-poles" not in other.read_text().splitlines()[0]


# --- report -------------------------------------------------------------------------------

def previous_report(tmp_path: Path) -> Path:
    out = tmp_path / "reproduction"
    (out / "compare").mkdir(parents=True)
    (out / "REPORT.md").write_text("old report")
    (out / "scara.png").write_text("old figure")
    (out / "compare" / "COMPARE.md").write_text("old comparison")
    (out / "DRIFT.md").write_text("not the report's")
    return out


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize("failure", ["interrupt", "disk"])
def test_report_is_the_new_folder_or_the_old_one(failure, tmp_path, monkeypatch, capsys):
    """Defect 4: a Ctrl-C while the figures were written left new figures beside the old
    REPORT.md; a full disk gave a traceback and a partial figure."""
    pytest.importorskip("matplotlib")
    from tdo_mj.apps.reproduce import document

    out = previous_report(tmp_path)
    before = snapshot(out)

    def half_done(tmp, *a, **k):
        (tmp / "scara.png").write_text("new figure")
        (tmp / "compare").mkdir()
        (tmp / "compare" / "COMPARE.md").write_text("new")
        if failure == "interrupt":
            raise KeyboardInterrupt
        (tmp / "theorem1_bound.png").write_bytes(b"x" * 100)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp / "theorem1_bound.png"))

    monkeypatch.setattr(document, "_build", half_done)
    code = cli.main(["report", "--out", str(out), "--duration-scale", "0.1"])
    if failure == "interrupt":
        assert code == 130
    else:
        one_line(capsys, code, "No space left on device", out.name)
    assert snapshot(out) == before
    assert hidden(tmp_path) == []

    def done(tmp, *a, **k):
        (tmp / "scara.png").write_text("new figure")
        (tmp / "REPORT.md").write_text("new report")
        (tmp / "compare").mkdir()
        (tmp / "compare" / "COMPARE.md").write_text("new comparison")
        return {"figures": [tmp / "scara.png"], "report": tmp / "REPORT.md", "verdicts": [],
                "tuned_verdicts": [], "runs": [], "tuned_runs": []}

    monkeypatch.setattr(document, "_build", done)
    res = document.build(out)
    assert snapshot(out) == {"DRIFT.md": "not the report's", "REPORT.md": "new report",
                             "scara.png": "new figure", "compare/COMPARE.md": "new comparison"}
    assert res["report"] == out / "REPORT.md" and res["figures"] == [out / "scara.png"]
    assert hidden(tmp_path) == []


@pytest.mark.parametrize("where,needle", [("file", "is a file"), ("/proc/x", "/proc"),
                                          ("/sys/x", "/sys"), (".", "current folder")])
def test_report_out_is_checked_first(where, needle, tmp_path, monkeypatch, capsys):
    """Defect 12: --out onto a file, /proc/x or /sys/x ran, then failed with a traceback."""
    pytest.importorskip("matplotlib")
    from tdo_mj.apps.reproduce import document

    monkeypatch.setattr(document, "_build", refuse)
    monkeypatch.chdir(tmp_path)
    if where == "file":
        (tmp_path / "file").write_text("")
    one_line(capsys, cli.main(["report", "--out", where]), needle)


# --- compare ------------------------------------------------------------------------------

def test_compare_on_a_full_disk_is_one_line_and_keeps_the_old_folder(tmp_path, monkeypatch,
                                                                      capsys):
    """Defect 8: exit 1 with a traceback; now one line, exit 2, the previous folder kept,
    no temporary left."""
    import importlib.util

    from tdo_mj.apps.compare import document, protocol

    out = tmp_path / "cmp"
    out.mkdir()
    (out / "COMPARE.md").write_text("old")
    real = importlib.util.find_spec  # no figures: the write path alone
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    monkeypatch.setattr(document, "markdown", lambda doc: "new " * 2000)

    def build(o, cfg, say=None):
        return document.write(o, {"notes": []})

    monkeypatch.setattr(protocol, "build", build)
    full_disk(monkeypatch)
    code = cli.main(["compare", "--quick", "--out", str(out)])
    monkeypatch.undo()
    one_line(capsys, code, "No space left on device", out.name)
    assert [p.name for p in tmp_path.iterdir()] == ["cmp"]
    assert [p.name for p in out.iterdir()] == ["COMPARE.md"]
    assert (out / "COMPARE.md").read_text() == "old"


@pytest.mark.parametrize("where", [".", "..", "/", "./"])
def test_compare_out_dot_is_refused_before_it_runs(where, tmp_path, monkeypatch, capsys):
    """Defect 13: ``compare --out .`` ran the whole comparison, then crashed, leaving a
    ``..partial-<pid>`` folder (a folder is replaced whole: the current one cannot be)."""
    from tdo_mj.apps.compare import protocol

    monkeypatch.setattr(protocol, "build", refuse)
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    one_line(capsys, cli.main(["compare", "--quick", "--out", where]), "current folder")
    assert list(tmp_path.iterdir()) == [tmp_path / "sub"] and not any((tmp_path / "sub").iterdir())


# --- view --screenshot --------------------------------------------------------------------

@pytest.fixture
def no_capture(monkeypatch, tmp_path):
    """A view whose recording is taken as given and whose capture must not start."""
    from tdo_mj.apps import viewer
    from tdo_mj.cli.commands import recordings as commands

    rec = tmp_path / "r.rrd"
    rec.write_bytes(b"")
    monkeypatch.setattr(commands, "_recordings", lambda p: [Path(p)])
    monkeypatch.setattr(viewer, "WebViewer", refuse)
    monkeypatch.setattr(viewer, "capture", refuse)
    return rec


@pytest.mark.parametrize("where,needle", [("folder", "is a folder"), ("/proc/x.png", "/proc"),
                                          ("long", "too long")])
def test_screenshot_destination_is_checked_before_the_capture(where, needle, tmp_path,
                                                             no_capture, capsys):
    """Defect 14: an existing folder x.png, /proc/x.png or a 255-byte name failed after the
    minute of capture, with a traceback (the folder case left a .partial file)."""
    png = {"folder": tmp_path / "x.png", "long": tmp_path / ("a" * 251 + ".png")}.get(
        where, Path(where))
    if where == "folder":
        png.mkdir()
    code = cli.main(["view", str(no_capture), "--screenshot", str(png)])
    one_line(capsys, code, needle)
    assert hidden(tmp_path) == []


def test_chromium_that_cannot_start_is_one_line(monkeypatch):
    """Defect 15: under ``ulimit -v 6000000`` Chromium dies at launch: a 52-line playwright
    traceback. The message (measured, RLIMIT_AS 6 GB) is playwright's own."""
    pytest.importorskip("playwright")
    from playwright.sync_api import Error

    from tdo_mj.apps import viewer

    log = ("BrowserType.launch: Target page, context or browser has been closed\n"
           "Browser logs:\n\n<launched> pid=1\nCall log:\n  - <launched> pid=1\n"
           "  - [pid=1] <process did exit: exitCode=null, signal=SIGTRAP>\n" + "  - x\n" * 40)

    class Chromium:
        def launch(self, **k):
            raise Error(log)

    class P:
        chromium = Chromium()

    import resource

    monkeypatch.setattr(viewer, "chromium", lambda: "/usr/bin/chromium")
    with pytest.raises(UserError) as e:
        viewer.launch(P())
    msg = str(e.value)
    assert "\n" not in msg and "did not start" in msg and "signal=SIGTRAP" in msg, msg
    monkeypatch.setattr(resource, "getrlimit", lambda r: (6 * 2**30, resource.RLIM_INFINITY))
    with pytest.raises(UserError, match=r"capped at 6 GiB \(ulimit -v\)"):
        viewer.launch(P())


def test_a_full_disk_at_a_runs_metrics_keeps_the_previous_output(tmp_path, monkeypatch, capsys):
    """The run completes, then ``metrics.json`` meets a full disk: one line, exit 2, the
    previous output folder as it was, no temporary left."""
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.05)
    out = tmp_path / "o"
    assert cli.main(["run", str(sc), "--out", str(out), "--no-rrd"]) == 0
    files = lambda: {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}  # noqa: E731
    before = files()
    capsys.readouterr()
    full_disk(monkeypatch, after=10)
    assert cli.main(["run", str(sc), "--out", str(out), "--no-rrd"]) == 2
    one_line(capsys, 2, "metrics.json", "No space left")
    assert files() == before and hidden(out) == []


# --- one way to derive a scenario from a file (tdo_mj.core.scenario.derived) -------------------

def test_derived_is_the_file_with_exactly_the_changes_asked():
    from tdo_mj.core import scenario

    f = ROOT / "scenarios" / "flexarm-iolc-paper.yaml"
    plain, same = scenario.load(f), scenario.derived(f)
    assert (same.name, same.duration, [v.name for v in same.variants]) == \
        (plain.name, plain.duration, [v.name for v in plain.variants])
    moved = scenario.derived(f, hardware="motor", start="rest", duration_scale=0.5,
                             variants=["tdo", "oracle"])
    ref = scenario.load(f, hardware="motor", start="rest")
    assert moved.name == ref.name == "flexarm-iolc-paper-motor-from-rest"
    assert moved.control.torque_limit == ref.control.torque_limit
    assert moved.duration == 0.5 * plain.duration
    assert [v.name for v in moved.variants] == ["oracle", "tdo"]  # the file's order
    assert "hardware: motor" in moved.source  # what ran, as YAML


def test_derived_reads_through_the_hardened_reader(tmp_path):
    from tdo_mj.core import scenario

    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\xff\xfe not utf-8")
    with pytest.raises(UserError, match=r"bad.yaml: not UTF-8 text"):
        scenario.derived(bad, duration_scale=0.5)
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(UserError, match="expected a scenario"):
        scenario.derived(tmp_path / "list.yaml")
