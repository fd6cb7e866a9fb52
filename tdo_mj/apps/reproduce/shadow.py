"""The reproduction's offline observers ("shadow" observers, :mod:`tdo_mj.core.replay`):
the estimation errors of an observer replayed on a recorded true-state run, and their
sensitivity to the resolver's resolution and to sensor noise (the report's Fig. 6 table
and noise figure).

in: a Trace of the true-state variant (x, y_true, u, z_true, d_true) and an observer.
out: RMS errors against the truth.
"""

import numpy as np

from tdo_mj.core.replay import observer_for, run_observer
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace
from tdo_mj.parts.robots import ROBOTS

RESOLUTIONS = (2 ** 10, 2 ** 12, 2 ** 14, 2 ** 16, 2 ** 18, 2 ** 20)  # counts / joint rev
NOISE_STD = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3)  # rad, Gaussian, no quantisation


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
