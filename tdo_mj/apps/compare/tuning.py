"""The protocol's tuner (docs/theory.md §12.7, step 2): one parameter searched on a log
scale — a grid between the kind's bounds, then finer grids around the best so far.

:func:`search` is pure: it asks a batch criterion ``f(values) -> scores`` (every value of
one round at once, so a round is one batch of lanes) and keeps the smallest. A score of
+inf (a divergent or non-finite estimate, a value that admits no observer) never wins.
"""

from collections.abc import Callable

import numpy as np


def log_grid(lo: float, hi: float, points: int, integer: bool = False) -> list[float]:
    """out: ``points`` values spaced evenly in log between lo and hi (both included; to 12
    significant digits, so a value reached from two grids is one value; distinct whole
    numbers when ``integer``)."""
    v = np.geomspace(lo, hi, max(points, 2)) if hi > lo else np.array([lo])
    if integer:
        return sorted({float(max(round(x), 1)) for x in v})
    return sorted({float(f"{x:.12g}") for x in v})


def search(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float,
           integer: bool = False, points: int = 13, rounds: int = 3,
           refine: int = 7) -> dict:
    """in: a batch criterion, the bounds, whether values are whole, the coarse grid's size,
    the refinement rounds and each fine grid's size.  out: {"value", "score", "tried":
    [[value, score], …] sorted by value, "edge": whether the best is a bound of the range}
    — value None when every score is +inf.

    Each round grids the interval between the best value's neighbours among those tried
    (log-spaced, ``refine`` points); it stops early when that interval holds nothing new
    (whole numbers exhausted)."""
    tried: dict[float, float] = {}

    def ask(values: list[float]) -> None:
        new = [v for v in values if v not in tried]
        if new:
            s = np.asarray(f(np.array(new)), float)
            tried.update(zip(new, np.where(np.isfinite(s), s, np.inf), strict=True))

    ask(log_grid(lo, hi, points, integer))
    for _ in range(rounds):
        vs = sorted(tried)
        i = int(np.argmin([tried[v] for v in vs]))
        if not np.isfinite(tried[vs[i]]):
            break
        a, b = vs[max(i - 1, 0)], vs[min(i + 1, len(vs) - 1)]
        fine = [v for v in log_grid(a, b, refine, integer) if v not in tried]
        if not fine:
            break
        ask(fine)
    vs = sorted(tried)
    best = min(vs, key=lambda v: tried[v])
    ok = np.isfinite(tried[best])
    return {"value": best if ok else None, "score": tried[best] if ok else None,
            "tried": [[v, tried[v]] for v in vs],
            "edge": bool(ok and best in (vs[0], vs[-1]))}
