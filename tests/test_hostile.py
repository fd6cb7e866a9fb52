"""[hardening] Every file of tests/hostile/ (encodings, nesting, aliases, resource limits,
plug-in failures, sweep bases, …) states the exit code it must give, and gives it within
bounded time and memory: exit 2 in one stderr line with nothing written, never a traceback,
nothing left behind.

A file's first line is ``# hostile (exit N): what it tries`` (after a byte-order mark, if
the file tries one); a file that cannot carry that line (a binary encoding) is listed in
``tests/hostile/EXPECTED`` as ``name exit-code reason``. An optional second line
``# command: <subcommand> [options]`` says what runs it (default ``run``, ``sweep`` for
``sweep-*.yaml``); the file's path goes right after the subcommand (an option of several
values, ``--rates 1e308``, would take a path after it), ``--out`` after the options where the
subcommand writes. A refused file may say what its one line must contain in a line
``# error: <text>`` after those (the place it names: ``# error: duration:``), so a file
refused for another reason than the one it tries fails."""

import re
import resource
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

HOSTILE = ROOT / "tests" / "hostile"
HELPERS = {"sweep-base-no-plant-base.yaml"}  # a file another hostile file names
FILES = sorted(p for p in HOSTILE.glob("*.yaml") if p.name not in HELPERS)
MEMORY = 6 * 2**30  # address space a hostile input may take (MuJoCo, numpy and Rerun fit)
FIRST = re.compile(r"^# hostile \(exit (\d+)\): \S")
COMMAND = re.compile(r"^# command: (.+)$")
ERROR = re.compile(r"^# error: (.+)$")
OUT_FOLDER = {"run", "sweep", "golden", "compare", "report"}  # take --out DIR
OUT_FILE = {"tune"}  # take --out FILE.yaml


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def _sidecar() -> dict[str, int]:
    """out: {file name: expected exit code} of tests/hostile/EXPECTED."""
    out = {}
    for line in (HOSTILE / "EXPECTED").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, code, reason = line.split(maxsplit=2)
            assert reason.strip(), line
            out[name] = int(code)
    return out


def expectation(path: Path) -> tuple[int, list[str]]:
    """in: a hostile file.  out: (the exit code it states, the subcommand and options that
    run it). Fails the test when the file states no code."""
    lines = path.read_bytes().removeprefix(b"\xef\xbb\xbf").decode("utf-8", "replace")
    first, second = [*lines.splitlines(), "", ""][:2]
    side = _sidecar()
    m = FIRST.match(first)
    if m and path.name in side:
        pytest.fail(f"{path.name}: states its exit code twice (first line and EXPECTED)")
    if not m and path.name not in side:
        pytest.fail(f"{path.name}: no '# hostile (exit N): …' first line, not in EXPECTED")
    code = int(m.group(1)) if m else side[path.name]
    c = COMMAND.match(second) if m else None
    default = ["sweep" if path.name.startswith("sweep-") else "run"]
    return code, shlex.split(c.group(1)) if c else default


def stated_error(path: Path) -> str | None:
    """in: a hostile file.  out: the text its ``# error:`` line says the refusal contains."""
    text = path.read_bytes().removeprefix(b"\xef\xbb\xbf").decode("utf-8", "replace")
    for line in text.splitlines()[1:3]:
        if m := ERROR.match(line):
            return m.group(1)
    return None


def command(path: Path, out: Path) -> list[str]:
    """out: the tdo-mj argument list of a hostile file: the subcommand, the file's path, the
    options, --out."""
    _, cmd = expectation(path)
    tail = ["--out", str(out)] if cmd[0] in OUT_FOLDER else []
    if cmd[0] in OUT_FILE:
        out.mkdir()
        tail = ["--out", str(out / "tuned.yaml")]
    return [cmd[0], str(path), *cmd[1:], *tail]


def test_there_are_at_least_forty_hostile_files():
    assert len(FILES) >= 40


def test_every_sidecar_entry_names_a_hostile_file():
    assert set(_sidecar()) <= {p.name for p in FILES}


def test_a_file_without_its_code_fails_the_harness(tmp_path):
    bare = tmp_path / "bare.yaml"
    bare.write_text("# hostile: no code stated\nname: x\n")
    with pytest.raises(pytest.fail.Exception, match="no '# hostile"):
        expectation(bare)


def test_a_second_line_names_the_command(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("# hostile (exit 2): a tiny model scale\n"
                 "# command: tune --model-scales 1e-308\nname: x\n")
    assert expectation(f) == (2, ["tune", "--model-scales", "1e-308"])
    assert command(f, tmp_path / "out") == ["tune", str(f), "--model-scales", "1e-308", "--out",
                                            str(tmp_path / "out" / "tuned.yaml")]


def test_most_refused_files_state_the_place_their_error_names():
    refused = [p for p in FILES if p.name not in _sidecar() and expectation(p)[0] == 2]
    assert sum(stated_error(p) is not None for p in refused) >= 0.9 * len(refused)
    f = HOSTILE / "duration-nan.yaml"
    assert stated_error(f) == "duration:" and stated_error(HOSTILE / "valid.yaml") is None


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_hostile_input_exits_as_it_states_and_leaves_nothing(path, tmp_path):
    code, _ = expectation(path)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "tdo_mj", *command(path, out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          preexec_fn=_limit)
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    left = sorted(p.name for p in out.rglob("*")) if out.exists() else []
    if code == 2:
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert (stated_error(path) or "") in proc.stderr, (stated_error(path), proc.stderr)
        assert len(proc.stderr) < 500, proc.stderr[:500]  # a quote of a value, not the value
        assert not any(p.is_file() for p in out.rglob("*")) if out.exists() else True, left
    assert not [n for n in left if ".partial-" in n or n.startswith(".tdo_mj-probe")], left
    assert not list(tmp_path.glob("MUJOCO_LOG.TXT"))
