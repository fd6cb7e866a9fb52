"""``python -m tdo_mj.apps.docs``: rewrite the generated field table of ``scenarios/README.md``
from the scenario schema's declarations and the registered kinds (what validates a key is
what documents it). ``--check`` exits 1 when the committed file differs."""

import re
import sys
from pathlib import Path

from tdo_mj.base.paths import ROOT

README = ROOT / "scenarios" / "README.md"
_BLOCK = re.compile(r"(<!-- BEGIN generated[^>]*-->\n)(.*?)(<!-- END generated -->)", re.S)


def rendered(text: str) -> str:
    """in: the README's text.  out: the same with its generated block rewritten."""
    from tdo_mj.core.scenario import docs_table

    if not _BLOCK.search(text):
        raise ValueError("scenarios/README.md: no generated block (BEGIN/END markers)")
    return _BLOCK.sub(lambda m: m.group(1) + docs_table() + m.group(3), text, count=1)


def main(argv: list[str] | None = None, path: Path = README) -> int:
    """out: 0 written (or equal with --check), 1 differs with --check."""
    argv = sys.argv[1:] if argv is None else argv
    text = path.read_text()
    new = rendered(text)
    if "--check" in argv:
        return 0 if new == text else 1
    path.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
