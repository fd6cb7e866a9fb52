"""Observers run offline on a recorded true-state trajectory ("shadow" observers): they see
the sensor's measurement of the plant's true output, but their estimates drive nothing, so
estimation accuracy is measured apart from closed-loop stability.

in: a Trace of the true-state variant (x, y_true, u, z_true, d_true) and an observer.
out: its z_hat and d_hat over the run, and RMS errors against the truth.
"""

import numpy as np

from tdo_mj import runner
from tdo_mj.scenario import Scenario
from tdo_mj.sensors import Sensor
from tdo_mj.trace import Trace

RESOLUTIONS = (2 ** 10, 2 ** 12, 2 ** 14, 2 ** 16, 2 ** 18, 2 ** 20)  # counts / joint rev
NOISE_STD = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3)  # rad, Gaussian, no quantisation


def observer_for(sc: Scenario, kind: str) -> object:
    """out: a fresh observer of the scenario's variant whose observer kind is ``kind``."""
    v = next(v for v in sc.variants if v.observer.kind == kind)
    return runner.build(sc, v).observer


def run_observer(obs: object, tr: Trace, q_step: float | None, noise: float,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """out: (z_hat (N, nz), d_hat (N, q)) of ``obs`` fed the trace's true output through a
    joint-side quantiser of step ``q_step`` (None: none) and Gaussian noise."""
    n = tr.n_written
    q = None if q_step is None else np.full(2, q_step)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 1])))
    sensor = Sensor(2, q, np.full(2, noise), 0, rng)
    Z = np.empty((n, tr.z_hat.shape[1]))
    D = np.empty((n, 2))
    for k in range(n):
        y = sensor.measure(tr.y_true[k])
        if k == 0:
            obs.reset(y, x=tr.x[0])
        else:
            obs.update(y, tr.u[k - 1], tr.x[k])
        Z[k] = obs.z_hat
        D[k] = obs.d_hat
    return Z, D


def rms_errors(kind: str, tr: Trace, Z: np.ndarray, D: np.ndarray,
               skip: float = 0.2) -> dict[str, float]:
    """out: RMS over both outputs (after ``skip`` s) of the velocity, acceleration and (arm)
    jerk estimates, and of y⁽ⁿ⁾ (d̂ against the true y⁽ⁿ⁾ at t − L)."""
    n = tr.n_written
    k0 = min(round(skip / (tr.t[1] - tr.t[0])), n - 2) if n > 2 else 0
    E = Z[k0:n] - tr.z_true[k0:n]
    r = lambda cols: float(np.sqrt(np.mean(E[:, cols] ** 2)))  # noqa: E731
    dd = D[k0 + 1:n] - tr.d_true[k0 + 1:n]
    out = {}
    if kind == "flexarm":
        out = {"velocity": r([1, 5]), "acceleration": r([2, 6]), "jerk": r([3, 7])}
        out["y4"] = float(np.sqrt(np.mean(dd ** 2)))
    else:
        out = {"velocity": r([1, 3]), "acceleration": float(np.sqrt(np.mean(dd ** 2)))}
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
