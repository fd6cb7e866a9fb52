"""Observers run offline on a recorded true-state trajectory ("shadow" observers): they see
the sensor's measurement of the plant's true output, but their estimates drive nothing, so
estimation accuracy is measured apart from closed-loop stability.

in: a Trace of the true-state variant (x, y_true, u, z_true, d_true) and an observer.
out: its z_hat and d_hat over the run, and RMS errors against the truth.
"""

import numpy as np

from tdo_mj.core import runner
from tdo_mj.core.loop import Loop, Parts
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace
from tdo_mj.parts.robots import ROBOTS
from tdo_mj.parts.sensors import Sensor

RESOLUTIONS = (2 ** 10, 2 ** 12, 2 ** 14, 2 ** 16, 2 ** 18, 2 ** 20)  # counts / joint rev
NOISE_STD = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3)  # rad, Gaussian, no quantisation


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
    :func:`tdo_mj.apps.compare.openloop.replay` are its one-lane and grid forms)."""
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


def rms_errors(kind: str, tr: Trace, Z: np.ndarray, D: np.ndarray,
               skip: float = 0.2) -> dict[str, float]:
    """out: RMS over both outputs (after ``skip`` s) of the velocity, acceleration and (arm)
    jerk estimates, and of y⁽ⁿ⁾ (d̂ against the true y⁽ⁿ⁾ at t − L)."""
    n = tr.n_written
    k0 = min(round(skip / (tr.t[1] - tr.t[0])), n - 2) if n > 2 else 0
    E = Z[k0:n] - tr.z_true[k0:n]
    r = lambda cols: float(np.sqrt(np.mean(E[:, cols] ** 2)))  # noqa: E731
    dd = D[k0 + 1:n] - tr.d_true[k0 + 1:n]
    robot = ROBOTS[kind]
    names = ("velocity", "acceleration", "jerk", "snap")
    z0 = np.concatenate([[0], np.cumsum(robot.degrees)[:-1]])
    out = {names[j - 1]: r(list(z0 + j)) for j in range(1, robot.order)}
    dname = names[robot.order - 1] if robot.order == 2 else f"y{robot.order}"
    out[dname] = float(np.sqrt(np.mean(dd ** 2)))
    return out


def sensitivity(sc: Scenario, tr: Trace) -> dict:
    """out: {"resolution": {counts: {observer: errors}}, "noise": {σ: {observer: errors}}}
    for the TDO (the scenario's ``tdo`` gains) and numerical differentiation."""
    res: dict = {"resolution": {}, "noise": {}}
    for counts in RESOLUTIONS:
        res["resolution"][counts] = {
            k: rms_errors(sc.kind, tr, *run_observer(observer_for(sc, k), tr,
                                                     2 * np.pi / counts, 0.0))
            for k in ("tdo", "numdiff")}
    for s in NOISE_STD:
        res["noise"][s] = {k: rms_errors(sc.kind, tr, *run_observer(observer_for(sc, k), tr,
                                                                    None, s))
                           for k in ("tdo", "numdiff")}
    return res
