"""What the built-in laws share: the tracking gains of a pole set, the tracking law v and
the torque clamp (:class:`Law`), the ``poles`` parameter and the ``controller.pole_scale``
sweep axis, and the clamp's limits from a context (docs/theory.md §6, §17)."""

import numpy as np

from tdo_mj.base.schema import POLE_LIMIT, Param


def tracking_gains(poles: list[float]) -> np.ndarray:
    """in: n tracking poles.  out: k (n,) with e⁽ⁿ⁾ + k_(n−1) e⁽ⁿ⁻¹⁾ + … + k_0 e = 0."""
    return np.real(np.poly(poles))[1:][::-1].copy()


class Law:
    """The tracking law v every built-in law shares (IOLC, TDE): a law subclasses it, sets
    ``u`` from :meth:`tracking` (or :meth:`tracking1`, one lane) and returns
    :meth:`clipped`. ``poles`` (n,) shared or (B, n) per lane; ``torque_limit`` (q,) or
    (B, q) (inf: none), or None for no lane."""

    def __init__(self, poles, q: int, torque_limit, lanes: int | None = None):
        P = np.atleast_2d(np.asarray(poles, float))
        B = max(P.shape[0], lanes or 1)
        self.k = np.stack([tracking_gains(list(p)) for p in np.broadcast_to(P, (B, P.shape[1]))])
        self.n = P.shape[1]
        self.q = q
        self.lanes = B
        self.limit = None if torque_limit is None else np.broadcast_to(
            np.asarray(torque_limit, float), (B, q)).copy()
        self.u = np.zeros((B, q))
        self.v = np.zeros((B, q))
        self._e = np.zeros((B, q, self.n))
        self._k = self.k[:, None, :]
        self.one = B == 1  # one lane: compute on 1-D views (a scalar loop's cost)
        self._u0, self._v0, self._e0, self._k0 = self.u[0], self.v[0], self._e[0], self.k[0]

    def tracking(self, z_hat: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: v = y_d⁽ⁿ⁾ + Σ k_j (y_d⁽ʲ⁾ − ẑ_j+1), in preallocated buffers."""
        n, e = self.n, self._e
        np.subtract(yd[:, :, :n], z_hat.reshape(self.lanes, self.q, n), out=e)
        e *= self._k
        e.sum(axis=2, out=self.v)
        self.v += yd[:, :, n]
        return self.v

    def tracking1(self, z: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: :meth:`tracking` of one lane: z (nz,), yd (q, n + 1) → v (q,)."""
        n, e = self.n, self._e0
        np.subtract(yd[:, :n], z.reshape(self.q, n), out=e)
        e *= self._k0
        e.sum(axis=1, out=self._v0)
        self._v0 += yd[:, n]
        return self._v0

    def clipped(self) -> np.ndarray:
        if self.limit is not None:
            np.clip(self.u, -self.limit, self.limit, out=self.u)
        return self.u


POLES = Param("poles", "tracking poles: the error obeys Π(s − p_i) e = 0 (one per "
              "derivative, n of them)", type="numbers", length="n", lo=-POLE_LIMIT, hi=0,
              hi_open=True)


def pole_scale_axis(entry: dict, value, where) -> dict:
    """``controller.pole_scale``: every tracking pole × s."""
    return {**entry, "poles": [float(p) * float(value) for p in entry["poles"]]}


AXES = {"controller.pole_scale": pole_scale_axis}


def torque_limits(ctx) -> np.ndarray | None:
    """in: a :class:`~tdo_mj.parts.contracts.Context`.  out: the clamp's limits (B, q), inf
    where an input has none; None when no lane has one."""
    lims = ctx.torque_limits
    if all(lim is None for lim in lims):
        return None
    return np.array([[np.inf] * ctx.q if lim is None else lim for lim in lims])
