"""The README's set-up commands are what CI runs (issue 2, Show 7)."""

import re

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
