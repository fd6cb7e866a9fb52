"""Steps 2 and 3 of the comparison protocol (docs/theory.md §12.7) on one robot's recorded
trajectories: the calibration criterion a tuned estimator is searched on, and the
open-loop accuracy of every estimator on the evaluation runs over the sensor grid.

Lanes: every value a tuning round asks (× calibration seeds), or every sensor condition of
the grid (× evaluation seeds), is one lane of one observer object, split only where the
kind's ``batch_key`` says lanes cannot share a batch.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tdo_mj.apps.compare import estimators as est
from tdo_mj.apps.compare import openloop as ol
from tdo_mj.apps.compare.trajectories import Trajectories
from tdo_mj.base.errors import UserError
from tdo_mj.core.trace import Trace
from tdo_mj.parts import registry


@dataclass(frozen=True)
class Point:
    """A sensor grid point: joint-side counts per revolution and noise std (rad); both None
    for the shipped scenario's own sensor."""

    counts: int | None = None
    noise: float | None = None

    @property
    def label(self) -> str:
        if self.counts is None:
            return "shipped sensor"
        return f"2^{round(np.log2(self.counts))}, σ {self.noise:g}"

    def condition(self, P: Trajectories, seed: int) -> ol.Condition:
        if self.counts is None:
            return ol.shipped(P.base, seed)
        return ol.grid(P.base.robot.q, self.counts, self.noise, seed)

    def as_json(self) -> dict:
        return {"counts": self.counts, "noise": self.noise, "label": self.label}


def lane_errors(P: Trajectories, kind: str, params: list[dict | None], tr: Trace,
                conds: list[ol.Condition], skip: float, model=None, at_t: bool = False
                ) -> tuple[np.ndarray, list[str]]:
    """in: one parameter dict per candidate (None: no observer), a trajectory, the sensor
    conditions, the controller's model the estimator is given (None: the plant's,
    ``P.model``), whether to add d̂'s error against y⁽ⁿ⁾ at t.  out: (E (candidates,
    conditions, q, n, or n + 1 with ``at_t``: that error last) the RMS errors — +inf for a
    candidate that could not be built or run —, notes on those failures). Candidates
    sharing the kind's batch key run as one batch of candidates × conditions lanes; a
    batch that fails is retried one candidate at a time."""
    r = P.base.robot
    w = r.order + at_t
    E = np.full((len(params), len(conds), r.q, w), np.inf)
    T = ol.truth_at_t(r, P.true_params, tr) if at_t else None
    notes: list[str] = []
    ok = [i for i, p in enumerate(params) if p is not None]

    def run(idx: list[int]) -> None:
        lanes = conds * len(idx)  # candidate-major
        ctx = est.context(r, P.base.L, P.true_params, P.model if model is None else model,
                          len(lanes), np.array([c.std for c in lanes]), P.where.base)
        obs = est.build([params[i] for i in idx for _ in conds], kind, ctx)
        Z, D = ol.replay(obs, tr, r, lanes)
        e = ol.errors(r, tr, Z, D, skip)
        if at_t:
            e = np.concatenate([e, ol.dn_errors_at_t(T, D, ol.first_row(tr, skip))[..., None]],
                               axis=-1)
        E[idx] = e.reshape(len(idx), len(conds), r.q, w)

    for group in est.batch_groups(kind, [params[i] for i in ok]):
        idx = [ok[g] for g in group]
        try:
            run(idx)
        except Exception as e:  # a kind's failure is its result, not the comparison's end
            if len(idx) == 1:
                notes.append(_note(kind, tr, e))
                continue
            for i in idx:  # one candidate at a time: those that fail stay +inf
                try:
                    run([i])
                except Exception as e1:
                    notes.append(_note(kind, tr, e1))
    return E, notes


def _note(kind: str, tr: Trace, e: Exception) -> str:
    return f"{kind} on {tr.variant}: {type(e).__name__}: {str(e)[:160]}"


def params_or_none(entry: dict, where) -> dict | None:
    """out: the entry's validated parameters, None when they are invalid."""
    try:
        return est.params_of(entry, where)
    except (UserError, ValueError):
        return None


def criterion(P: Trajectories, res: est.Resolved, seeds: tuple[int, ...], skip: float,
              notes: list[str]) -> Callable[[np.ndarray], np.ndarray]:
    """in: a robot's trajectories, a tuned estimator (its ``base`` entry), the calibration
    seeds.  out: f(values) -> scores: for each value of the tune key, the mean over the
    calibration runs (trajectories × seeds, at the shipped sensor) of the score
    (:func:`tdo_mj.apps.compare.openloop.score`); +inf where the value admits no observer."""
    conds = [ol.shipped(P.base, s) for s in seeds]
    where = P.where

    def at(v: float) -> dict | None:
        try:
            return params_or_none(registry.with_tune_value(res.base, v, where), where)
        except (UserError, ValueError):
            return None

    def f(values: np.ndarray) -> np.ndarray:
        params = [at(v) for v in values]
        return calibration_scores(P, res.est.kind, params, conds, skip, notes)

    return f


def calibration_scores(P: Trajectories, kind: str, params: list[dict | None],
                       conds: list[ol.Condition], skip: float, notes: list[str]
                       ) -> np.ndarray:
    """out: (candidates,) the mean score over the calibration trajectories × ``conds``."""
    r = P.base.robot
    total = np.zeros(len(params))
    for name in P.of("calibration"):
        tr = P.traces[name]
        E, n = lane_errors(P, kind, params, tr, conds, skip)
        notes += n
        s = ol.score(E.reshape(-1, r.q, r.order), ol.truth_rms(r, tr, skip))
        total += s.reshape(len(params), len(conds)).mean(axis=1)
    return total / len(P.of("calibration"))


def evaluate(P: Trajectories, kind: str, entry: dict, points: list[Point], seeds: tuple[int, ...],
             skip: float, notes: list[str], model_error: float | None = None) -> dict:
    """in: an estimator's entry, the sensor grid, the evaluation seeds, the model scale of
    the paper's error cases (None: not judged with it).  out: per evaluation trajectory
    {"score": [point], "rms": [point][j] (outputs pooled), "rms_output": [point][output][j],
    "rms_dn_at_t": [point] (d̂ against y⁽ⁿ⁾ at t instead of t − L, outputs pooled), and
    "model_error": {"scale", "score", "rms": [j]} — the shipped sensor with the controller's
    model scaled by ``model_error`` (a model-free estimator gives its plant-model numbers)}:
    the score averaged over the seeds, the RMS errors pooled over them (j = 1 … n)."""
    r = P.base.robot
    params = [params_or_none(entry, P.where)]
    conds = [pt.condition(P, s) for pt in points for s in seeds]  # point-major
    out = {}
    for name in P.of("evaluation"):
        tr = P.traces[name]
        R = ol.truth_rms(r, tr, skip)
        E, n = lane_errors(P, kind, params, tr, conds, skip, at_t=True)
        notes += n
        E = E[0].reshape(len(points), len(seeds), r.q, r.order + 1)
        out[name] = {**_pooled(E[..., :-1], R), "rms_dn_at_t": _rms(E[..., -1]).tolist()}
        if model_error is not None:
            shipped = [Point().condition(P, s) for s in seeds]
            E, n = lane_errors(P, kind, params, tr, shipped, skip,
                               model=r.scale(P.true_params, model_error))
            notes += n
            m = _pooled(E[0][None], R)
            out[name]["model_error"] = {"scale": model_error, "score": m["score"][0],
                                        "rms": m["rms"][0]}
    return out


def _rms(E: np.ndarray) -> np.ndarray:
    """in: (points, seeds, q).  out: (points,) pooled over seeds and outputs."""
    with np.errstate(all="ignore"):
        return np.sqrt(np.mean(E ** 2, axis=(1, 2)))


def _pooled(E: np.ndarray, R: np.ndarray) -> dict:
    """in: E (points, seeds, q, n), the truth RMS.  out: {"score": [point] (mean over the
    seeds), "rms": [point][j] (outputs and seeds pooled), "rms_output": [point][i][j]}."""
    P_, S = E.shape[:2]
    s = ol.score(E.reshape(-1, *E.shape[2:]), R).reshape(P_, S)
    with np.errstate(all="ignore"):
        per_out = np.sqrt(np.mean(E ** 2, axis=1))
    return {"score": s.mean(axis=1).tolist(), "rms": ol.pooled(per_out).tolist(),
            "rms_output": per_out.tolist()}
