"""The one tick of the closed loop, for any number of lanes (docs/theory.md §11).

Each tick k, for every active lane at once:

    measure y(k) → observer.update(y(k), u(k−1)) → controller → record → apply u(k)
    (zero-order hold) and advance the physics n_sub steps

The single run (one lane), the batched sweep (B lanes), ``tdo-mj analyze`` (one lane,
exact sensor, states set from outside) and the report's offline observers (a recorded
plant) all run :meth:`Loop.tick`. No file I/O, logging or array allocation happens inside
it beyond what the parts do. A lane stops there, diverged at t with its reason, when its state
turns non-finite or leaves ``bound``, its control or (in a closed loop) its estimate ẑ,
d_hat turns non-finite — at t = kL, row k recorded as computed — or its physics did not do
what it was asked (MuJoCo reset it or zeroed its control) — at t = (k + 1)L, the first state
that did not happen, the trace ending at row k; the others go on. Parts get the loop's
arrays as read-only views (:mod:`tdo_mj.parts.contracts`).
"""

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tdo_mj.base import interrupt
from tdo_mj.core.trace import Trace, allocate_lanes
from tdo_mj.parts.contracts import Controller, Observer, Plant, Sensor, observer_attr, read_only
from tdo_mj.parts.robots.robot import Params, Robot

CHUNK = 1000  # ticks per truth fill and per recording flush (fixed: traces never depend on
# whether recordings are on)
RUNNING = ""  # the variant(s) whose ticks run now (MuJoCo's warnings name them)


@dataclass
class Parts:
    """The parts of B lanes, ready to run: shapes in :mod:`tdo_mj.parts.contracts`."""

    robot: Robot
    plant: Plant
    sensor: Sensor
    observer: Observer
    controller: Controller
    L: float  # control period, s
    n_sub: int  # physics steps per period
    N: int  # ticks
    x0: np.ndarray  # (B, nx)
    Yd: list[np.ndarray]  # per lane (N, q, n + 1), read-only
    true_params: Params  # the plant's own (for z_true, d_true)
    bound: float = 1e6  # |x| beyond this is divergence
    fill_truth: bool = True  # compute z_true, d_true from x (off for a recorded plant)
    closed: bool = True  # the estimates drive the plant: a non-finite ẑ or d_hat ends the
    # lane (off for a recorded plant, where it is a result: compare scores it +inf)

    @property
    def lanes(self) -> int:
        return len(self.x0)


class Loop:
    """in: :class:`Parts` for B lanes and one variant name per lane.  out: :meth:`run` →
    one :class:`Trace` per lane (true and estimated signals, control, flags, truth)."""

    def __init__(self, parts: Parts, names: list[str]):
        p = self.parts = parts
        r = p.robot
        B, q = p.lanes, r.q
        self.traces, self.buf = allocate_lanes(names, p.N, p.L, r.n_state, q, r.nz, q,
                                               r.order, y_d=p.Yd)
        self.x = np.empty((B, r.n_state))
        self.y_true = r.outputs_of(self.x)  # a view: follows x
        self.u_prev = np.zeros((B, q))
        self.active = np.ones(B, bool)
        self.all_active = True
        self.n_written = np.zeros(B, int)
        self.diverged_at = np.full(B, np.nan)
        self.reason: list[str | None] = [None] * B
        self._x_obs = read_only(self.x) if observer_attr(p.observer, "needs_state") else None
        self._u_obs = read_only(self.u_prev)
        self._y_src = self._y_obs = None
        tr = self.traces[0]
        self._one = (tr.x, tr.y_true, tr.y_meas, tr.z_hat, tr.d_hat, tr.u) if B == 1 else None
        self._x0, self._yt0 = self.x[0], self.y_true[0]
        ids = {id(Y): Y for Y in p.Yd}
        if len(ids) == 1:
            self._Y, self._ref = p.Yd[0][None], None
        else:
            order = list(ids)
            self._Y = np.stack([ids[i] for i in order])
            self._ref = np.array([order.index(id(Y)) for Y in p.Yd])

    def yd(self, k: int) -> np.ndarray:
        """out: the reference row of tick k, (B or 1, q, n + 1)."""
        return self._Y[:, k] if self._ref is None else self._Y[self._ref, k]

    def start(self) -> None:
        """in: nothing.  out: every lane at x0, the controller reset, u(−1) = 0 (the
        observer resets from the first measurement, at tick 0)."""
        self.parts.plant.reset(self.parts.x0)
        self.parts.controller.reset()
        self.u_prev[:] = 0.0

    def tick(self, k: int) -> bool:
        """One tick of every active lane.  out: whether any lane is still active."""
        p = self.parts
        obs = p.observer
        x = p.plant.state(self.x)
        y = self._read_only_y(p.sensor.measure(self.y_true, k))
        if k == 0:
            obs.reset(y, self._x_obs)
        else:
            obs.update(y, self._u_obs, self._x_obs)
        u = p.controller(obs, self.yd(k), y)
        self._record(k, x, y, u)
        us = u.sum()  # non-finite u ⇒ us − us is NaN; NaN in x fails the bound
        if p.closed:  # and so does a non-finite estimate
            us += obs.z_hat.sum() + obs.d_hat.sum()
        if not (self.all_active and x.max() <= p.bound and -x.min() <= p.bound
                and us - us == 0.0):
            self._stop_non_finite(k, x, u)
            if not self.active.any():
                return False
        ia = None if self.all_active else np.nonzero(self.active)[0]
        p.plant.apply(u, p.n_sub, ia)
        bad = p.plant.unstable()
        if bad is not None:
            self._stop(self.active & bad, (k + 1) * p.L, p.plant.breakdown)
        self.u_prev[:] = u
        return self.all_active or bool(self.active.any())

    def _record(self, k: int, x, y, u) -> None:
        b, obs = self.buf, self.parts.observer
        if self._one is not None:  # one lane: row writes on the trace's own 2-D arrays
            X, Yt, Ym, Z, D, U = self._one
            X[k], Yt[k], Ym[k] = self._x0, self._yt0, y[0]
            Z[k], D[k], U[k] = obs.z_hat[0], obs.d_hat[0], u[0]
            self.n_written[0] = k + 1
            return
        if self.all_active:  # plain row writes
            b["x"][:, k], b["y_true"][:, k], b["y_meas"][:, k] = x, self.y_true, y
            b["z_hat"][:, k], b["d_hat"][:, k], b["u"][:, k] = obs.z_hat, obs.d_hat, u
            self.n_written[:] = k + 1
            return
        ia = np.nonzero(self.active)[0]
        b["x"][ia, k], b["y_true"][ia, k], b["y_meas"][ia, k] = x[ia], self.y_true[ia], y[ia]
        b["z_hat"][ia, k], b["d_hat"][ia, k] = obs.z_hat[ia], obs.d_hat[ia]
        b["u"][ia, k] = u[ia]
        self.n_written[ia] = k + 1

    def _read_only_y(self, y: np.ndarray) -> np.ndarray:
        """out: a read-only view of the sensor's output (made once per array it returns)."""
        if y is not self._y_src:
            self._y_src, self._y_obs = y, read_only(y)
        return self._y_obs

    def _stop_non_finite(self, k: int, x: np.ndarray, u: np.ndarray) -> None:
        """Stop, at t = kL, each active lane whose state, control or (closed loop) estimate
        fails, with the first failing check as its reason."""
        p, obs = self.parts, self.parts.observer
        checks = [(~np.isfinite(x).all(axis=1), "the plant state turned non-finite"),
                  (np.abs(x).max(axis=1) > p.bound,
                   f"|x| exceeded divergence.max_abs_state = {p.bound:g}"),
                  (~np.isfinite(u).all(axis=1), "the control u turned non-finite")]
        if p.closed:
            checks += [(~np.isfinite(obs.z_hat).all(axis=1), "the observer's z_hat turned "
                        "non-finite"), (~np.isfinite(obs.d_hat).all(axis=1),
                                        "the observer's d_hat turned non-finite")]
        for bad, why in checks:
            self._stop(self.active & bad, k * p.L, why)

    def _stop(self, lanes: np.ndarray, t: float, why: str | Callable[[int], str]) -> None:
        """in: the lanes to stop, the time, the reason (or a function of the lane giving
        it)."""
        for i in np.nonzero(lanes)[0]:
            self.reason[i] = why(int(i)) if callable(why) else why
        self.diverged_at[lanes] = t
        self.active &= ~lanes
        self.all_active = bool(self.active.all())

    def run(self, sink: object | None = None,
            on_block: Callable[[int, int], None] | None = None) -> list[Trace]:
        """in: an optional sink (``begin(tr)``, ``write(tr, k0, k1)`` per block of ticks as
        it completes, ``end(tr)`` once, also after an interrupt or a divergence) and an
        optional ``on_block(k, N)``.  out: the traces.

        A KeyboardInterrupt (Ctrl-C, or a stop requested under :func:`interrupt.deferred`,
        which lands between ticks) ends the loop; the ticks run so far are flushed to the
        sink, the traces still running are marked ``interrupted`` and it propagates."""
        global RUNNING
        p, stop = self.parts, interrupt.STOP
        names = [tr.variant for tr in self.traces]
        RUNNING = ", ".join(names) if len(names) <= 3 else f"{names[0]} … {len(names)} lanes"
        for tr in self.traces if sink is not None else ():
            sink.begin(tr)
        self.start()
        k0 = 0
        t0 = time.perf_counter()
        with np.errstate(all="ignore"):  # a diverging lane overflows; it is reported
            try:
                for k in range(p.N):
                    if stop.requested:  # a signal under interrupt.deferred(): stop here,
                        interrupt.check()  # between ticks, never inside a writer
                    if not self.tick(k):
                        break
                    if k + 1 - k0 == CHUNK:
                        ka, k0 = k0, k + 1  # advanced first: a block is never written twice
                        self._flush(sink, ka, k0)
                        if on_block is not None:
                            on_block(k0, p.N)
            except BaseException as e:  # a stop, or a part that failed: the lanes still
                status = "interrupted" if isinstance(e, KeyboardInterrupt) else "failed"
                for i in np.nonzero(self.active)[0]:  # running say so
                    self.traces[i].status = status
                    self.traces[i].reason = None if status == "interrupted" else str(e)
                raise
            finally:
                RUNNING = ""
                self._finish(sink, k0, time.perf_counter() - t0)
        return self.traces

    def _flush(self, sink, k0: int, k1: int) -> None:
        for i, tr in enumerate(self.traces):
            n = min(k1, int(self.n_written[i]))
            if n > k0:
                if self.parts.fill_truth:
                    fill_truth(self.parts.robot, self.parts.true_params, tr, k0, n)
                if sink is not None:
                    sink.write(tr, k0, n)

    def _finish(self, sink, k0: int, wall: float) -> None:
        for i, tr in enumerate(self.traces):
            tr.n_written = int(self.n_written[i])
            tr.wall_s = wall
            if np.isfinite(self.diverged_at[i]):
                tr.diverged, tr.diverged_at = True, float(self.diverged_at[i])
                tr.status, tr.reason = "diverged", self.reason[i]
        self._flush(sink, k0, int(self.n_written.max(initial=0)))
        for tr in self.traces if sink is not None else ():
            sink.end(tr)


def fill_truth(robot: Robot, params: Params, tr: Trace, k0: int, k1: int) -> None:
    """in: the robot, the plant's parameters, a trace, rows [k0, k1).  out: those rows of
    ``z_true`` (the canonical state v(x(k))) and ``d_true`` (y⁽ⁿ⁾ at t − L from x(k−1) and
    u(k−1)), vectorised over the block."""
    X = tr.x[k0:k1]
    finite = np.isfinite(X).all(axis=1)
    j0 = max(k0, 1)
    with np.errstate(all="ignore"):
        tr.z_true[k0:k1][finite] = robot.canonical(X[finite], params)
        if k1 > j0:
            tr.d_true[j0:k1] = robot.highest_derivative(tr.x[j0 - 1:k1 - 1],
                                                        tr.u[j0 - 1:k1 - 1], params)
