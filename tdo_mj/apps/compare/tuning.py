"""The protocol's tuner (docs/theory.md §12.7, step 2): one parameter searched on a log
scale — a grid between the kind's bounds, then finer grids around the best so far — on the
search core (:class:`tdo_mj.analysis.search.Archive`).

:func:`search` is pure: it asks a batch criterion ``f(values) -> scores`` (every value of
one round at once, so a round is one batch of lanes) and keeps the smallest. A score of
+inf (a divergent or non-finite estimate, a value that admits no observer) never wins.
"""

from collections.abc import Callable

import numpy as np

from tdo_mj.analysis.search import Archive, log_grid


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
    arc = Archive(lambda vs: np.asarray(f(np.array(vs)), float))
    arc.ask(log_grid(lo, hi, points, integer))
    for _ in range(rounds):
        vs = sorted(arc.points)
        i = int(np.argmin([arc.score_of(v) for v in vs]))
        if not np.isfinite(arc.score_of(vs[i])):
            break
        a, b = vs[max(i - 1, 0)], vs[min(i + 1, len(vs) - 1)]
        fine = [v for v in log_grid(a, b, refine, integer) if v not in arc]
        if not fine:
            break
        arc.ask(fine)
    vs = sorted(arc.points)
    best = min(vs, key=arc.score_of)
    ok = np.isfinite(arc.score_of(best))
    return {"value": best if ok else None, "score": arc.score_of(best) if ok else None,
            "tried": [[v, arc.score_of(v)] for v in vs],
            "edge": bool(ok and best in (vs[0], vs[-1]))}
