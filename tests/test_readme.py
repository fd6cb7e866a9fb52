"""The README's set-up commands are what CI runs (issue 2, Show 7)."""

import re

import pytest
from conftest import ROOT


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    return [b.strip() for b in blocks[:2]]


def test_readme_opens_with_install_and_test_commands():
    main, test = _commands()
    assert "pip install" in main and "tdo-mj" in main
    assert "pip install" in test and "pytest" in test


def test_ci_runs_the_readme_test_command():
    _, test = _commands()
    assert test in (ROOT / ".ci" / "run").read_text()


def _python_snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


@pytest.mark.slow
def test_every_python_snippet_in_the_readme_runs():
    import subprocess
    import sys

    snippets = _python_snippets()
    assert len(snippets) >= 2
    for code in snippets:
        proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, (code, proc.stderr[-2000:])
