"""Every figure the project writes, written one way: a PNG at :data:`DPI`, the machine's
fingerprint in its text chunks (:func:`tdo_mj.base.provenance.figure_metadata`), written
whole or not at all (:func:`tdo_mj.base.atomic.file`). matplotlib is the ``report`` extra:
:func:`save` imports it when called, so importing this module needs none."""

from pathlib import Path
from typing import Any

from tdo_mj.base import atomic, provenance

DPI = 110


def save(fig: Any, path: str | Path, title: str | None = None) -> Path:
    """in: a matplotlib figure, its file, a title over it (None: none).  out: the path —
    the figure titled, laid out, written and closed."""
    import matplotlib.pyplot as plt

    if title is not None:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic.file(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png", metadata=provenance.figure_metadata())
    plt.close(fig)
    return Path(path)
