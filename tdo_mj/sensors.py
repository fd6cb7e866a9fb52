"""Sensors: resolver quantisation, Gaussian noise and a whole-sample delay (SPEC section 7).

The true value and the measurement are both kept by the loop's trace.
"""

import numpy as np


def quantum(counts_per_rev: int, gear: np.ndarray, side: str) -> np.ndarray:
    """out: the joint-side angle step per count. A motor-side resolver sees the joint angle
    times the gear ratio, so its joint quantum is 2π/(counts·N)."""
    gear = np.asarray(gear, float)
    return 2 * np.pi / (counts_per_rev * (gear if side == "motor" else np.ones_like(gear)))


class Sensor:
    """in: true output y(k)  out: measured y(k − delay): ``floor((y + noise)/q)·q``.

    ``q`` None means no quantisation. One ``numpy`` Generator per sensor, from the scenario's
    seed (``SeedSequence``), so runs are reproducible and variants see independent noise
    when asked to.
    """

    def __init__(self, n: int, q: np.ndarray | None, noise_std: np.ndarray, delay: int,
                 rng: np.random.Generator):
        self.n = n
        self.q = None if q is None else np.asarray(q, float)
        self.noise_std = np.asarray(noise_std, float)
        self.delay = int(delay)
        self.rng = rng
        self._noisy = bool(np.any(self.noise_std > 0))
        self._buf = np.zeros((self.delay + 1, n))
        self._head = 0
        self._primed = False
        self.y = np.zeros(n)
        self._v = np.zeros(n)

    def measure(self, y_true: np.ndarray) -> np.ndarray:
        v = self._v
        if self._noisy:
            np.multiply(self.rng.standard_normal(self.n), self.noise_std, out=v)
            v += y_true
        else:
            v[:] = y_true
        if self.q is not None:  # floor(v / q) · q, in place
            np.divide(v, self.q, out=v)
            np.floor(v, out=v)
            v *= self.q
        if self.delay == 0:
            self.y[:] = v
            return self.y
        if not self._primed:
            self._buf[:] = v
            self._primed = True
        self._buf[self._head] = v
        self._head = (self._head + 1) % (self.delay + 1)
        self.y[:] = self._buf[self._head]  # the oldest: delay samples ago
        return self.y
