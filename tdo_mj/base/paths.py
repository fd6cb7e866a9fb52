"""Where shipped files live: the project root holds ``assets/`` and ``scenarios/``."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ASSETS = ROOT / "assets"
SCENARIOS = ROOT / "scenarios"


def shown(path: str | Path) -> str:
    """out: ``path`` as reports name it: relative to the project root when inside it, else
    as given."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def resolve(path: str | Path, base: Path | None = None) -> Path:
    """in: a path as a user wrote it, and the folder of the file that named it.
    out: the first existing of base/path, ./path, ROOT/path (else ./path unchanged)."""
    p = Path(path)
    if p.is_absolute():
        return p
    for cand in ([base / p] if base is not None else []) + [Path.cwd() / p, ROOT / p]:
        if cand.exists():
            return cand
    return p
