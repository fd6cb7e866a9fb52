"""Sensors: resolver quantisation, Gaussian noise and a whole-sample delay (docs/theory.md
§7). Lane-shaped (:mod:`tdo_mj.parts.contracts`): one object measures B lanes, each with its own
quantum, noise level and random stream. The true value and the measurement are both kept
by the loop's trace.
"""

import numpy as np

CHUNK = 1000  # noise draws per lane drawn at once (the same stream as one draw per tick)


def measurement_std(quantum: np.ndarray | None, noise_std: np.ndarray) -> np.ndarray:
    """in: the quantum Δ (None or 0: none) and the noise σ, per output (any shape).
    out: the measurement error's standard deviation √(σ² + Δ²/12) (the floor's mean offset
    of Δ/2 is a bias, not counted here)."""
    var = np.asarray(noise_std, float) ** 2
    if quantum is not None:
        var = var + np.asarray(quantum, float) ** 2 / 12
    return np.sqrt(var)


def quantum(counts_per_rev: int, gear: np.ndarray, side: str) -> np.ndarray:
    """out: the joint-side angle step per count. A motor-side resolver sees the joint angle
    times the gear ratio, so its joint quantum is 2π/(counts·N)."""
    gear = np.asarray(gear, float)
    return 2 * np.pi / (counts_per_rev * (gear if side == "motor" else np.ones_like(gear)))


class Sensor:
    """in: y_true (B, q) at tick k.  out: y (B, q), the measurement of tick k − delay:
    ``floor((y + noise)/q)·q``.

    ``q`` is (B, q) with NaN rows for lanes without quantisation (or None: no lane
    quantises); ``noise_std`` (B, q); ``rngs`` one ``numpy`` Generator per lane, from the
    scenario's seed (``SeedSequence``), so runs are reproducible. A lane without noise adds
    exactly 0; a lane without quantisation keeps the value. ``delay`` is shared by the
    lanes. Before ``delay`` samples exist the first one is repeated.
    """

    def __init__(self, q: np.ndarray | None, noise_std: np.ndarray, delay: int,
                 rngs: list[np.random.Generator]):
        self.noise_std = np.atleast_2d(np.asarray(noise_std, float))
        B, n = self.noise_std.shape
        self.lanes, self.n = B, n
        q = None if q is None else np.atleast_2d(np.asarray(q, float))
        self.quantised = (np.zeros(B, bool) if q is None
                          else np.isfinite(q).all(axis=1))
        self.q = np.where(self.quantised[:, None], q, 1.0) if self.quantised.any() else None
        self._all_q = bool(self.quantised.all())
        self.delay = int(delay)
        self.rngs = rngs
        self.noisy = np.array([bool(np.any(s > 0)) for s in self.noise_std])
        self._noisy_lanes = np.nonzero(self.noisy)[0]
        self._draws = np.zeros((B, CHUNK, n))
        self._buf = np.zeros((B, self.delay + 1, n))
        self._head = 0
        self.y = np.zeros((B, n))
        self._v = np.zeros((B, n))

    def std(self) -> np.ndarray:
        """out: (B, n) the measurement error's standard deviation
        (:func:`measurement_std`)."""
        q = None if self.q is None else np.where(self.quantised[:, None], self.q, 0.0)
        return measurement_std(q, self.noise_std)

    def measure(self, y_true: np.ndarray, k: int) -> np.ndarray:
        v = self._v
        if len(self._noisy_lanes):
            j = k % CHUNK
            if j == 0:
                for i in self._noisy_lanes:
                    self._draws[i] = self.rngs[i].standard_normal((CHUNK, self.n))
            np.multiply(self._draws[:, j], self.noise_std, out=v)
            v += y_true
        else:
            v[:] = y_true
        if self.q is not None:  # floor(v / q) · q, in place
            if self._all_q:
                np.divide(v, self.q, out=v)
                np.floor(v, out=v)
                v *= self.q
            else:
                v[:] = np.where(self.quantised[:, None], np.floor(v / self.q) * self.q, v)
        if self.delay == 0:
            self.y[:] = v
            return self.y
        if k == 0:
            self._buf[:] = v[:, None, :]
        self._buf[:, self._head] = v
        self._head = (self._head + 1) % (self.delay + 1)
        self.y[:] = self._buf[:, self._head]  # the oldest: delay samples ago
        return self.y


class ExactSensor:
    """in: y_true (B, q).  out: y_true itself — the sensor of the linearised loop."""

    def measure(self, y_true: np.ndarray, k: int) -> np.ndarray:
        return y_true


class OffsetSensor(ExactSensor):
    """in: y_true (B, q).  out: y_true + ``offset`` (B or 1, q) — the exact sensor with an
    additive measurement perturbation v, for the loop's input Jacobian ∂s(k+1)/∂v
    (:mod:`tdo_mj.analysis.noise`, docs/theory.md §16)."""

    def __init__(self, q: int):
        self.offset = np.zeros((1, q))

    def measure(self, y_true: np.ndarray, k: int) -> np.ndarray:
        return y_true + self.offset
