"""Open-loop accuracy on recorded trajectories (docs/theory.md §12.7, steps 2-3): an
observer fed a recorded plant's output through a sensor, its estimates driving nothing.

:func:`replay` is :func:`tdo_mj.core.replay.run_observer` for B lanes at once — the
loop's own tick on the recorded plant, the recorded torques replayed, each lane with its
own sensor condition (quantum, noise, seed: the same noise stream as ``run_observer`` with
that seed). :func:`errors` gives the RMS error of every derivative y⁽ʲ⁾, j = 1 … n, per
output, and the protocol's score: the mean over outputs and derivatives of
``log(RMS error of y⁽ʲ⁾ / RMS of the true y⁽ʲ⁾)`` — every derivative counts alike; a
non-finite estimate scores +inf.
"""

from dataclasses import dataclass

import numpy as np

from tdo_mj.core import replay as recorded
from tdo_mj.core.trace import Trace
from tdo_mj.parts.observers.base import offsets
from tdo_mj.parts.robots.robot import Robot
from tdo_mj.parts.sensors import Sensor, measurement_std, quantum


@dataclass(frozen=True)
class Condition:
    """A sensor condition: joint-side quantum per output (None: exact), Gaussian noise std
    per output (rad), the noise seed; ``counts`` labels a grid point (joint-side counts per
    revolution; 0 for the shipped resolver)."""

    quantum: tuple[float, ...] | None
    noise: tuple[float, ...]
    seed: int
    counts: int = 0

    @property
    def std(self) -> np.ndarray:
        """out: (q,) the measurement error's std (:func:`tdo_mj.parts.sensors.measurement_std`)."""
        return measurement_std(self.quantum, self.noise)


def shipped(sc, seed: int) -> Condition:
    """out: the scenario's own sensor (resolver and noise) with noise seed ``seed``."""
    r = sc.sensor.resolver
    qt = None if r is None else tuple(float(v) for v in quantum(r.counts_per_rev, r.gear,
                                                                 r.side))
    return Condition(qt, tuple(float(v) for v in sc.sensor.noise_std), seed)


def grid(q: int, counts: int, noise: float, seed: int) -> Condition:
    """out: a grid point: a joint-side resolver of ``counts`` per revolution on every
    output and noise ``noise`` rad."""
    return Condition((2 * np.pi / counts,) * q, (float(noise),) * q, seed, counts)


def sensor(conds: list[Condition], q: int) -> Sensor:
    """out: the lanes' sensor, lane i at ``conds[i]`` (noise stream SeedSequence([seed, 1]),
    as :func:`tdo_mj.core.replay.run_observer`)."""
    Q = np.array([np.full(q, np.nan) if c.quantum is None else c.quantum for c in conds])
    rngs = [np.random.Generator(np.random.PCG64(np.random.SeedSequence([c.seed, 1])))
            for c in conds]
    return Sensor(None if np.isnan(Q).all() else Q, np.array([c.noise for c in conds]), 0,
                  rngs)


def replay(obs: object, tr: Trace, robot: Robot, conds: list[Condition]
           ) -> tuple[np.ndarray, np.ndarray]:
    """in: a lane-shaped observer of B = len(conds) lanes, a recorded true-state trace, the
    lanes' sensor conditions.  out: (Z (B, N, nz), D (B, N, q)) — its z_hat and d_hat
    (:func:`tdo_mj.core.replay.replay` with the conditions' sensor)."""
    return recorded.replay(obs, tr, sensor(conds, robot.q), len(conds))


def first_row(tr: Trace, skip: float) -> int:
    """out: the first tick the errors count from (``skip`` s in, as the report's
    ``shadow.rms_errors``)."""
    n = tr.n_written
    return min(round(skip / (tr.t[1] - tr.t[0])), n - 2) if n > 2 else 0


def truth_rms(robot: Robot, tr: Trace, skip: float) -> np.ndarray:
    """out: (q, n) the RMS of the true y⁽ʲ⁾ of each output, j = 1 … n, after ``skip`` s."""
    n, k0 = tr.n_written, first_row(tr, skip)
    z0, order = offsets(robot.degrees), robot.order
    R = np.empty((robot.q, order))
    for j in range(1, order):
        R[:, j - 1] = np.sqrt(np.mean(tr.z_true[k0:n, z0 + j] ** 2, axis=0))
    R[:, -1] = np.sqrt(np.mean(tr.d_true[k0 + 1:n] ** 2, axis=0))
    return R


def errors(robot: Robot, tr: Trace, Z: np.ndarray, D: np.ndarray, skip: float
           ) -> np.ndarray:
    """in: estimates Z (B, N, nz), D (B, N, q) along ``tr``.  out: E (B, q, n): the RMS error
    of each output's y⁽ʲ⁾, j = 1 … n (ẑ for j < n, d̂ against y⁽ⁿ⁾ at t − L for j = n),
    after ``skip`` s; NaN/inf where an estimate is not finite."""
    n, k0 = tr.n_written, first_row(tr, skip)
    z0, order = offsets(robot.degrees), robot.order
    E = np.empty((len(Z), robot.q, order))
    with np.errstate(all="ignore"):
        for j in range(1, order):
            e = Z[:, k0:n, z0 + j] - tr.z_true[k0:n, z0 + j]
            E[:, :, j - 1] = np.sqrt(np.mean(e ** 2, axis=1))
        e = D[:, k0 + 1:n] - tr.d_true[k0 + 1:n]
        E[:, :, -1] = np.sqrt(np.mean(e ** 2, axis=1))
    return E


def truth_at_t(robot: Robot, params, tr: Trace) -> np.ndarray:
    """out: (N, q) y⁽ⁿ⁾ at tick k itself, with the torque held over the last interval:
    f(x(k), u(k − 1)) (NaN at k = 0) — the instant an estimator that uses y(k) could also
    claim, beside the contract's y⁽ⁿ⁾(t − L) = f(x(k − 1), u(k − 1)) (``tr.d_true``)."""
    n = tr.n_written
    T = np.full((n, robot.q), np.nan)
    with np.errstate(all="ignore"):
        T[1:] = robot.highest_derivative(tr.x[1:n], tr.u[:n - 1], params)
    return T


def dn_errors_at_t(T: np.ndarray, D: np.ndarray, k0: int) -> np.ndarray:
    """in: :func:`truth_at_t`, d̂ (B, N, q), the first tick counted.  out: (B, q) the RMS
    error of d̂ against y⁽ⁿ⁾ at t (the rows :func:`errors` scores against t − L)."""
    n = len(T)
    with np.errstate(all="ignore"):
        return np.sqrt(np.mean((D[:, k0 + 1:n] - T[k0 + 1:n]) ** 2, axis=1))


def score(E: np.ndarray, R: np.ndarray) -> np.ndarray:
    """in: errors E (B, q, n), truth RMS R (q, n).  out: (B,) the mean over outputs and
    derivatives of log(E / R) (terms whose truth is 0 left out); +inf for a lane with any
    non-finite error."""
    use = R > 0
    with np.errstate(all="ignore"):
        logs = np.log(np.maximum(E, 1e-300) / np.where(use, R, 1.0))
    s = np.where(use, logs, 0.0).sum(axis=(1, 2)) / max(int(use.sum()), 1)
    bad = ~np.isfinite(E).all(axis=(1, 2))
    return np.where(bad | ~np.isfinite(s), np.inf, s)


def pooled(E: np.ndarray) -> np.ndarray:
    """in: E (…, q, n).  out: (…, n) the RMS over the outputs of each derivative's error
    (what the report's ``shadow.rms_errors`` reports: every output's samples pooled)."""
    return np.sqrt(np.mean(E ** 2, axis=-2))
