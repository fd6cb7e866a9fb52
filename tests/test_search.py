"""[layers] The one search core (tdo_mj/analysis/search.py) every tuner runs on: each point
scored once, in batches, in the order asked; a score that is not finite never wins; and
tune --goals' evolution asks through it (compare's search: tests/test_compare.py; tune's
grid: tests/test_tune.py)."""

import math

import numpy as np
import pytest

from tdo_mj.analysis.search import Archive, log_grid, spread


def _counting(f):
    calls = []

    def score(points):
        calls.append(list(points))
        return [f(p) for p in points]
    return score, calls


def test_each_point_is_scored_once_in_one_batch_per_ask():
    score, calls = _counting(lambda p: (p - 3.0) ** 2)
    arc = Archive(score)
    assert arc.ask([1.0, 2.0, 2.0, 5.0]) == [4.0, 1.0, 1.0, 4.0]
    assert arc.ask([2.0, 3.0, 1.0]) == [1.0, 0.0, 4.0]
    assert calls == [[1.0, 2.0, 5.0], [3.0]]  # a repeat, in a batch or later, is looked up
    assert arc.points == [1.0, 2.0, 5.0, 3.0] and len(arc) == 4 and 3.0 in arc
    assert arc.best() == 3.0 and arc.score_of(5.0) == 4.0


def test_a_score_that_is_not_finite_never_wins():
    arc = Archive(lambda ps: [math.nan if p < 0 else -math.inf if p == 0 else p for p in ps])
    assert arc.ask([-1.0, 0.0]) == [math.inf, math.inf]
    assert arc.best() is None
    arc.ask([7.0, 2.0])
    assert arc.best() == 2.0


def test_a_point_scored_elsewhere_is_told_and_not_asked():
    score, calls = _counting(lambda p: p["a"])
    arc = Archive(score, key=lambda v: tuple(sorted(v.items())))
    arc.tell({}, 0.5)
    assert arc.ask([{}, {"a": 1.0}]) == [0.5, 1.0] and calls == [[{"a": 1.0}]]
    with pytest.raises(ValueError, match="scored already"):
        arc.tell({"a": 1.0}, 2.0)


def test_a_score_function_that_drops_a_point_is_refused():
    with pytest.raises(ValueError, match="1 scores for 2 points"):
        Archive(lambda ps: [0.0]).ask([1.0, 2.0])


def test_the_grids():
    g = log_grid(1.0, 100.0, 5)
    assert g == [1.0, 3.16227766017, 10.0, 31.6227766017, 100.0]
    assert log_grid(1, 10, 7, integer=True) == [1.0, 2.0, 3.0, 5.0, 7.0, 10.0]
    order = spread(10)
    assert sorted(order) == list(range(10)) and order[:3] == [0, 5, 2]
    # any prefix of half the grid already reaches both ends' neighbourhood
    assert min(order[:5]) == 0 and max(order[:5]) >= 7


def test_tune_s_differential_evolution_asks_through_the_archive(monkeypatch):
    """The goals' strategy: a generation is one batch; the evaluations are the archive's."""
    from tdo_mj.apps.tune import goals

    calls = []

    def fake_simulate(st, ds, thetas, nthread=0):
        calls.append(len(thetas))
        return [goals.Evaluation(np.array(th), {}, {}, score=float(np.sum(th ** 2)))
                for th in thetas]

    monkeypatch.setattr(goals, "simulate", fake_simulate)
    monkeypatch.setattr(goals, "initial", lambda st, ds: np.array([0.5, 0.5]))
    ds = [goals.Dim("a", 0.1, 10.0), goals.Dim("b", 0.1, 10.0)]
    evs = goals.search(None, ds, seed=0, population=8, generations=3)
    assert sum(calls) == len(evs) and len(calls) == 4  # the initial population, 3 generations
    assert len({e.theta.tobytes() for e in evs}) == len(evs)  # none simulated twice
