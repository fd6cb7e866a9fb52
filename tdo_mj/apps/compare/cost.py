"""Step 5 of the comparison protocol (docs/theory.md §12.7): what one update costs, per
estimator, one lane (B = 1) and per lane in a batch (B = 256), beside one ``mj_step`` of
the robot's MJCF — all timed in this process, the best of a few repeats (other load on
the machine only ever adds time).

An update is ``observer.update(y(k), u(k−1))`` on a recorded trajectory's quantised
output and torques, the arrays prepared beforehand (the loop's own call, nothing else).
"""

import time

import mujoco
import numpy as np

from tdo_mj.apps.compare import estimators as est
from tdo_mj.apps.compare import openloop as ol
from tdo_mj.apps.compare.trajectories import Trajectories
from tdo_mj.parts.contracts import observer_attr

REPEATS = 5
BUDGET_S = 0.1  # seconds of updates per repeat, at most


def mj_step_us(P: Trajectories, steps: int) -> float:
    """out: µs per ``mj_step`` of the robot's MJCF at the scenario's physics step."""
    m = mujoco.MjModel.from_xml_path(str(P.base.plant.model))
    m.opt.timestep = P.base.physics_dt
    d = mujoco.MjData(m)
    best = np.inf
    for _ in range(REPEATS):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / steps


def update_us(P: Trajectories, kind: str, entry: dict, lanes: int, updates: int) -> float:
    """out: µs per ``update`` of the estimator's observer built for ``lanes`` lanes (all of
    the whole batch: divide by ``lanes`` for the cost per lane). At most ``updates``
    updates per repeat, fewer for a slow one (about :data:`BUDGET_S` a repeat)."""
    r = P.base.robot
    tr = P.traces[P.of("evaluation")[0]]
    m = min(updates + 1, tr.n_written)
    cond = ol.shipped(P.base, 0)
    y = tr.y_true[:m]
    if cond.quantum is not None:
        y = np.floor(y / np.array(cond.quantum)) * np.array(cond.quantum)
    Y = np.ascontiguousarray(np.repeat(y[:, None], lanes, axis=1))
    U = np.ascontiguousarray(np.repeat(tr.u[:m, None], lanes, axis=1))
    X = np.ascontiguousarray(np.repeat(tr.x[:m, None], lanes, axis=1))
    ctx = est.context(r, P.base.L, P.true_params, P.model, lanes,
                      np.tile(cond.std, (lanes, 1)), P.where.base)
    params = est.params_of(entry, P.where)

    def timed(n: int) -> float:
        obs = est.build([params] * lanes, kind, ctx)
        xs = X if observer_attr(obs, "needs_state") else [None] * m
        obs.reset(Y[0], xs[0])
        t0 = time.perf_counter()
        for k in range(1, n + 1):
            obs.update(Y[k], U[k - 1], xs[k])
        return (time.perf_counter() - t0) / n

    probe = timed(min(10, m - 1))
    n = int(np.clip(BUDGET_S / max(probe, 1e-9), min(20, m - 1), m - 1))
    return 1e6 * min(timed(n) for _ in range(REPEATS))


def costs(P: Trajectories, entries: dict[str, tuple[str, dict]], batch: int, updates: int,
          on_item=None) -> dict:
    """in: {label: (kind, entry)}, the batch size, updates to time.  out: {"mj_step_us",
    "n_sub" (physics steps per control period), "batch", "estimators": {label: {"B1_us",
    "per_lane_us"}}} (or {"error"} for one that could not be timed)."""
    out = {"mj_step_us": mj_step_us(P, 10 * updates), "n_sub": P.base.n_sub(P.base.physics_dt),
           "batch": batch, "updates": updates, "estimators": {}}
    for label, (kind, entry) in entries.items():
        try:
            one = update_us(P, kind, entry, 1, updates)
            many = update_us(P, kind, entry, batch, max(updates // 10, 20))
            out["estimators"][label] = {"B1_us": one, "per_lane_us": many / batch}
        except Exception as e:  # the cost of a kind that fails is not known
            out["estimators"][label] = {"error": f"{type(e).__name__}: {str(e)[:160]}"}
        if on_item is not None:
            on_item()
    return out
