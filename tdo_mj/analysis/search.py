"""The search core every tuner runs on (docs/theory.md §12.7, §13, §17.4): an archive of
scored points, asked in batches, where each point is scored once and a score that is not
finite (a diverged run, a design that admits no observer) is +inf and never wins.

Three strategies ask it:

* ``compare``'s one-parameter search (:func:`tdo_mj.apps.compare.tuning.search`): a
  :func:`log_grid`, then finer grids between the best point's neighbours;
* ``tdo-mj tune``'s grid (:func:`tdo_mj.apps.tune.core.search`): a product grid in the
  :func:`spread` order, then the half-step neighbours of the best, one point per batch (each
  score prunes against the ones before it);
* ``tdo-mj tune --goals`` (:func:`tdo_mj.apps.tune.goals.search`): SciPy's differential
  evolution, one batch per generation.

A strategy says what to ask next; the archive says what was tried, in order, and how it
scored.
"""

import math
from collections.abc import Callable, Hashable, Sequence
from typing import Any

import numpy as np


class Archive:
    """in: ``score(points) -> scores`` (one batch, in order) and ``key(point) ->`` a
    hashable identity (default: the point itself).  out: :meth:`ask`'s scores; ``points``
    and ``scores`` every point scored, in the order first asked."""

    def __init__(self, score: Callable[[list], Sequence[float]],
                 key: Callable[[Any], Hashable] = lambda p: p):
        self._score, self._key = score, key
        self.points: list = []
        self.scores: list[float] = []
        self._at: dict[Hashable, int] = {}

    def __contains__(self, point: Any) -> bool:
        return self._key(point) in self._at

    def __len__(self) -> int:
        return len(self.points)

    def ask(self, points: Sequence) -> list[float]:
        """in: points.  out: their scores. The points not scored before are scored in one
        batch (each once, in the order given); the others are looked up."""
        new, keys = [], set()
        for p in points:
            k = self._key(p)
            if k not in self._at and k not in keys:
                new.append(p)
                keys.add(k)
        if new:
            got = [float(s) for s in self._score(new)]
            if len(got) != len(new):
                raise ValueError(f"score gave {len(got)} scores for {len(new)} points")
            for p, s in zip(new, got, strict=True):
                self._at[self._key(p)] = len(self.points)
                self.points.append(p)
                self.scores.append(s if math.isfinite(s) else math.inf)
        return [self.scores[self._at[self._key(p)]] for p in points]

    def tell(self, point: Any, score: float) -> None:
        """Records a point scored elsewhere (a strategy's starting design): it is not asked
        again. ValueError for a point already in the archive."""
        k = self._key(point)
        if k in self._at:
            raise ValueError(f"{point!r} is scored already")
        self._at[k] = len(self.points)
        self.points.append(point)
        self.scores.append(float(score) if math.isfinite(score) else math.inf)

    def score_of(self, point: Any) -> float:
        """out: the score of a point asked before (KeyError for one that was not)."""
        return self.scores[self._at[self._key(point)]]

    def best(self) -> Any | None:
        """out: the first point of the lowest finite score, None when none is finite."""
        finite = [i for i, s in enumerate(self.scores) if s < math.inf]
        return self.points[min(finite, key=lambda i: self.scores[i])] if finite else None


def log_grid(lo: float, hi: float, points: int, integer: bool = False) -> list[float]:
    """out: ``points`` values spaced evenly in log between lo and hi (both included; to 12
    significant digits, so a value reached from two grids is one value; distinct whole
    numbers when ``integer``)."""
    v = np.geomspace(lo, hi, max(points, 2)) if hi > lo else np.array([lo])
    if integer:
        return sorted({float(max(round(x), 1)) for x in v})
    return sorted({float(f"{x:.12g}") for x in v})


def spread(n: int) -> list[int]:
    """out: 0 … n−1 in a spread order (the golden-ratio permutation): a budget spent after
    any prefix of it has covered the whole range coarsely, not one corner of it."""
    phi = (math.sqrt(5) - 1) / 2
    return sorted(range(n), key=lambda i: (i * phi) % 1.0)
