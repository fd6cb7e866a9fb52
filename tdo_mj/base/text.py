"""Numbers and tables as text, for every table the commands print and the documents write:
one formatter, so a missing value and a significant-digit count read alike everywhere."""

MISSING = "—"


def interval(lo: float, hi: float) -> str:
    """in: the ends of a certified range of a spectral radius.  out: ``[0.99720, 0.99721]``
    (five decimals; an upper end of 10 or more in three significant digits)."""
    return f"[{lo:.5f}, {hi:.5f}]" if hi < 10 else f"[{lo:.5f}, {hi:.3g}]"


def cell(v: float | None, fmt: str = ".3g", missing: str = MISSING, unit: str = "") -> str:
    """in: a number or None, a format spec, the text for None, a unit appended.  out: the
    number as text (``missing`` for None)."""
    return missing if v is None else format(v, fmt) + unit


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    """in: column heads, rows of cells.  out: the lines of a Markdown table."""
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(r) + " |" for r in rows]
