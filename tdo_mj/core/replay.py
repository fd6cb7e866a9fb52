"""An observer replayed on a recorded run: it sees the sensor's measurement of the
recorded plant's true output and the recorded torques, but its estimates drive nothing —
estimation accuracy apart from closed-loop stability. The loop's own tick runs it
(:class:`tdo_mj.core.loop.Loop`, ``closed=False``), on one lane or many.

in: a Trace of a true-state run (x, y_true, u) and a lane-shaped observer.
out: its z_hat and d_hat over the run.
"""

import numpy as np

from tdo_mj.core import runner
from tdo_mj.core.loop import Loop, Parts
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace
from tdo_mj.parts.robots import ROBOTS
from tdo_mj.parts.sensors import Sensor


def observer_for(sc: Scenario, kind: str) -> object:
    """out: a fresh observer (one lane) of the scenario's variant whose kind is ``kind``."""
    v = next(v for v in sc.variants if v.observer.kind == kind)
    return runner.build([(sc, v)]).observer


class Recorded:
    """A plant that plays one recorded trajectory back on B lanes (default one): x(k) on
    every lane at tick k."""

    def __init__(self, tr: Trace, lanes: int = 1):
        self.tr, self.k, self.lanes = tr, 0, lanes
        self.n_state = tr.x.shape[1]
        self.physics_dt = float(tr.t[1] - tr.t[0]) if len(tr.t) > 1 else 1.0

    def reset(self, x0: np.ndarray) -> None:
        self.k = 0

    def state(self, out: np.ndarray) -> np.ndarray:
        out[:] = self.tr.x[self.k]
        return out

    def apply(self, u: np.ndarray, n_sub: int, lanes=None) -> None:
        self.k += 1

    def unstable(self) -> None:
        return None


class Replay:
    """A controller that replays the recorded torques u(k) on B lanes (default one)."""

    def __init__(self, tr: Trace, lanes: int = 1):
        self.tr, self.k = tr, 0
        self.u = np.zeros((lanes, tr.u.shape[1]))

    def reset(self) -> None:
        self.k = 0

    def __call__(self, obs, yd, y) -> np.ndarray:
        self.u[:] = self.tr.u[self.k]
        self.k += 1
        return self.u


def replay(obs: object, tr: Trace, sensor: Sensor, lanes: int = 1
           ) -> tuple[np.ndarray, np.ndarray]:
    """in: a lane-shaped observer of ``lanes`` lanes, a recorded true-state trace, the lanes'
    sensor.  out: (Z (lanes, N, nz), D (lanes, N, q)) — its z_hat and d_hat, fed the trace's
    true output through the sensor: the loop's own tick on the recorded plant, the recorded
    torques replayed, nothing closed (the one replay: :func:`run_observer` and
    compare's open-loop grid are its one-lane and grid forms)."""
    n = tr.n_written
    parts = Parts(ROBOTS[tr.meta["kind"]], Recorded(tr, lanes), sensor, obs, Replay(tr, lanes),
                  float(tr.meta["L"]), 1, n, np.repeat(tr.x[:1], lanes, axis=0),
                  [tr.y_d[:n]] * lanes, None, np.inf, fill_truth=False, closed=False)
    out = Loop(parts, [tr.variant] * lanes).run()
    return (np.stack([o.z_hat[:n] for o in out]), np.stack([o.d_hat[:n] for o in out]))


def run_observer(obs: object, tr: Trace, q_step: float | None, noise: float,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """out: (z_hat (N, nz), d_hat (N, q)) of ``obs`` (one lane) fed the trace's true output
    through a joint-side quantiser of step ``q_step`` (None: none) and Gaussian noise — the
    noise stream of seed s is ``SeedSequence([s, 1])`` (:func:`replay`, one lane)."""
    q = tr.y_true.shape[1]
    Q = None if q_step is None else np.full((1, q), q_step)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 1])))
    Z, D = replay(obs, tr, Sensor(Q, np.full((1, q), noise), 0, [rng]))
    return Z[0], D[0]
