"""[hardening] Every file of tests/hostile/ (encodings, nesting, aliases, resource limits,
plug-in failures, sweep bases, …; each says what it tries in its first line) exits 0 or 2
within bounded time and memory, with one stderr line on 2, and leaves nothing behind."""

import resource
import subprocess
import sys

import pytest
from conftest import ROOT

HOSTILE = ROOT / "tests" / "hostile"
HELPERS = {"sweep-base-no-plant-base.yaml"}  # a file another hostile file names
FILES = sorted(p for p in HOSTILE.glob("*.yaml") if p.name not in HELPERS)
MEMORY = 6 * 2**30  # address space a hostile input may take (MuJoCo, numpy and Rerun fit)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def test_there_are_at_least_forty_hostile_files():
    assert len(FILES) >= 40


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_hostile_input_exits_0_or_2_in_one_line_and_leaves_nothing(path, tmp_path):
    cmd = "sweep" if path.name.startswith("sweep-") else "run"
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "tdo_mj", cmd, str(path), "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          preexec_fn=_limit)
    assert proc.returncode in (0, 2), (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    left = sorted(p.name for p in out.rglob("*")) if out.exists() else []
    if proc.returncode == 2:
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert len(proc.stderr) < 500, proc.stderr[:500]  # a quote of a value, not the value
        assert not any(p.is_file() for p in out.rglob("*")) if out.exists() else True, left
    assert not [n for n in left if ".partial-" in n or n.startswith(".tdo_mj-probe")], left
    assert not list(tmp_path.glob("MUJOCO_LOG.TXT"))
