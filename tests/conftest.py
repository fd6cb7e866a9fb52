import signal
import subprocess
import sys
from pathlib import Path

import pytest

# A suite started in the background of a shell without job control (``cmd &`` in a script,
# ``nohup``) inherits SIGINT ignored, and so would every command a test starts: the tests
# that stop one with Ctrl-C would see it ignored (a hang, or a run that completes). Give the
# tests' commands the terminal's default, as a user's shell does.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parent.parent
FLEXARM = ROOT / "assets" / "flexarm.xml"
SCARA = ROOT / "assets" / "scara.xml"
MODELS = [FLEXARM, SCARA]


def same_numerics_as_shipped() -> bool:
    """out: whether this machine's numerics key (docs/theory.md §15.1) is the one the shipped
    certified verdicts were computed with (motor.json's fingerprint: the tuned files'
    comments, the README's tables and motor.json come from one machine). Elsewhere a
    verdict decided there may be undecided here or the other way round — the Jacobian's
    error estimate of one entry differs by up to 300× between OpenBLAS kernels (measured:
    7 of 140 tuned-file points between Haswell and Sandybridge) — but stable and unstable
    never swap."""
    import json

    from tdo_mj.base import provenance

    doc = json.loads((ROOT / "docs" / "reproduction" / "motor.json").read_text())
    return provenance.numerics_key(provenance.fingerprint()) == \
        provenance.numerics_key(doc["versions"])


def same_verdict(got: str, want: str, strict: bool) -> bool:
    """out: whether a recomputed verdict matches the shipped one: equal on the shipped
    numerics (``strict``); elsewhere also decided ↔ undecided, never stable ↔ unstable."""
    if got == want or (not strict and "undecided" in (got, want)):
        return True
    return False


def run_cli(*args: str, cwd: Path | None = None,
            timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``tdo-mj`` as a user would (a fresh interpreter), capturing its output."""
    return subprocess.run([sys.executable, "-m", "tdo_mj", *args], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=timeout)


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.fixture
def flexarm_plant():
    from tdo_mj.parts.plants import MujocoPlant

    return MujocoPlant(FLEXARM)


def short_scenario(path: Path, tmp_path: Path, duration: float = 0.3, **over) -> Path:
    """A copy of a shipped scenario in tmp_path, shortened, with dotted-path overrides."""
    import yaml

    from tdo_mj.core import scenario

    d = yaml.load(path.read_text(), Loader=scenario.YamlLoader)
    d["duration"] = duration
    d["plant"]["model"] = str(ROOT / "assets" / Path(d["plant"]["model"]).name)
    for k, v in over.items():
        cur = d
        *head, last = k.split(".")
        for h in head:
            cur = cur[h]
        cur[last] = v
    p = tmp_path / path.name
    p.write_text(yaml.safe_dump(d, allow_unicode=True))
    return p


GOLDEN_STRENGTHS: list[str] = []  # "scenario: strength (why)", filled by test_golden


def pytest_terminal_summary(terminalreporter) -> None:
    """Say which strength each golden comparison used (bit-identical or tolerance)."""
    if GOLDEN_STRENGTHS:
        terminalreporter.section("golden comparisons")
        for line in GOLDEN_STRENGTHS:
            terminalreporter.write_line(line)
