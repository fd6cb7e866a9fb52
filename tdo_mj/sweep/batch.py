"""Many closed loops in one: the runner's tick with a leading lane axis, the physics
stepped by ``mujoco.batch.Batch`` (multi-threaded, bit-identical to serial ``mj_step``).

Every lane is one (scenario, variant) built by :func:`tdo_mj.runner.build` — so gains,
reference, sensor and initial state come from the same code as a single run — and the
lanes of one :class:`BatchLoop` share what the physics and the array shapes need: the
MJCF and its physics settings, rate, duration, robot, controller kind and observer kind.
Everything else (gains, model scale, noise, resolution, seed, reference, initial state)
may differ per lane. Traces equal the single-run path's to round-off (vectorised sums and
``np.cos`` in place of ``math.cos``); ``tests/test_sweep.py`` checks it.
"""

from dataclasses import fields, replace

import mujoco
import mujoco.batch
import numpy as np

from tdo_mj import gobcf, interrupt, runner
from tdo_mj.controllers import IOLC, TDE
from tdo_mj.models import scara
from tdo_mj.observers import NumericalDifferentiator, Oracle, TimeDelayObserver
from tdo_mj.scenario import Scenario, Variant
from tdo_mj.trace import Trace


def group_key(sc: "Scenario", v: "Variant") -> tuple:
    """out: what lanes must share to run in one batch."""
    return (str(sc.model), sc.backend, sc.physics_dt, sc.integrator,
            tuple(sc.friction_coulomb or ()), tuple(sc.friction_viscous or ()), sc.rate,
            sc.duration, sc.kind, sc.controller, v.observer.kind, sc.delay, sc.max_abs_state,
            sc.torque_limit is None)


def _stack_params(ps):
    """out: one parameter object whose fields are (B,) arrays (gobcf broadcasts them)."""
    p0 = ps[0]
    return replace(p0, **{f.name: np.array([getattr(p, f.name) for p in ps], float)
                          for f in fields(p0)})


class _Sensor:
    def __init__(self, sensors, chunk: int):
        self.q = np.array([np.full(2, np.nan) if s.q is None else s.q for s in sensors])
        self.quantised = np.isfinite(self.q).all(axis=1)
        self.q1 = np.where(self.quantised[:, None], self.q, 1.0)
        self.std = np.array([s.noise_std for s in sensors])
        self.noisy = np.array([s._noisy for s in sensors])
        self.rngs = [s.rng for s in sensors]
        self.delay = sensors[0].delay
        B = len(sensors)
        self.buf = np.zeros((B, self.delay + 1, 2))
        self.head = 0
        self.chunk = chunk
        self.draws = np.zeros((B, chunk, 2))
        self.y = np.zeros((B, 2))

    def measure(self, y_true: np.ndarray, k: int) -> np.ndarray:
        j = k % self.chunk
        if j == 0:
            for i in np.nonzero(self.noisy)[0]:
                self.draws[i] = self.rngs[i].standard_normal((self.chunk, 2))
        # a lane without noise has std 0 and draws 0: y + 0 = y exactly; a lane without
        # quantisation keeps v (q = 1 there only to keep the arithmetic finite)
        v = y_true + self.draws[:, j] * self.std
        v = np.where(self.quantised[:, None], np.floor(v / self.q1) * self.q1, v)
        if self.delay == 0:
            self.y[:] = v
            return self.y
        if k == 0:
            self.buf[:] = v[:, None, :]
        self.buf[:, self.head] = v
        self.head = (self.head + 1) % (self.delay + 1)
        self.y[:] = self.buf[:, self.head]
        return self.y


class _TDO:
    def __init__(self, obs: list[TimeDelayObserver], b_models):
        o = obs[0]
        self.o = o
        self.M = np.stack([x._M for x in obs])
        self.S = np.zeros((len(obs), len(o._S)))
        self.input_aware = o.input_aware
        self.b = b_models  # (y (B, 2)) -> b̄ (B, 2)
        self.L = o.L
        B = len(obs)
        self.z_hat = np.zeros((B, len(o.z_hat)))
        self.d_hat = np.zeros((B, o.q))
        self.a_hat = np.zeros((B, o.q))
        self.x_true = None

    def reset(self, y, x):
        o = self.o
        self.S[:] = 0.0
        self.S[:, o._ns:o._ns + o.q] = y
        self.z_hat[:] = 0.0
        self.z_hat[:, o._z0] = y
        self.S[:, o._i_szs] = self.z_hat
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0

    def update(self, y, u_prev, x):
        o, S = self.o, self.S
        if self.input_aware:
            b = self.b(S[:, o._ns:o._ns + o.q])  # at y(k−1), (B, q): diagonal B̄
            r, c = o._rows_top, o._ucols
            self.M[:, r, c] = self.L * b  # q = p: one input per subsystem
            self.M[:, o._i_d, c] = b
        S[:, o._ns + o.q:] = u_prev
        O = np.matmul(self.M, S[:, :, None])[:, :, 0]
        S[:, :o._ns] = O[:, o._i_state]
        S[:, o._ns:o._ns + o.q] = y
        self.z_hat[:] = O[:, o._i_z]
        self.d_hat[:] = O[:, o._i_d]
        self.a_hat[:] = O[:, o._i_a]


class _NumDiff:
    def __init__(self, obs: list[NumericalDifferentiator]):
        o = self.o = obs[0]
        B = len(obs)
        self.hist = np.zeros((B, *o._hist.shape))
        self.z_hat = np.zeros((B, len(o.z_hat)))
        self.d_hat = np.zeros((B, o.q))
        self.a_hat = self.d_hat
        self.input_aware = False
        self.x_true = None

    def _emit(self):
        out = np.matmul(self.o._D, self.hist).reshape(len(self.hist), -1)
        self.z_hat[:] = out[:, self.o._i_z]
        self.d_hat[:] = out[:, self.o._i_d]

    def reset(self, y, x):
        self.hist[:] = y[:, None, :]
        self._emit()

    def update(self, y, u_prev, x):
        self.hist[:, 1:] = self.hist[:, :-1].copy()
        self.hist[:, 0] = y
        self._emit()


class _Oracle:
    def __init__(self, obs: list[Oracle]):
        self.kind, self.p = obs[0].kind, obs[0].params
        B = len(obs)
        self.z_hat = np.zeros((B, sum(obs[0].degrees)))
        self.d_hat = np.zeros((B, 2))
        self.a_hat = np.zeros((B, 2))
        self.x_true = None
        self.x_prev = None
        self.input_aware = False

    def _z(self, x):
        self.z_hat[:] = gobcf.v(x, self.p) if self.kind == "flexarm" else x
        self.x_true = self.x_prev = x.copy()

    def reset(self, y, x):
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0
        self._z(x)

    def update(self, y, u_prev, x):
        if self.kind == "flexarm":
            a, b = gobcf.a_b(self.x_prev, self.p)
            self.d_hat[:] = a + b * u_prev
        else:
            self.d_hat[:] = scara.dynamics(self.x_prev, u_prev, self.p)[:, [1, 3]]
        self.a_hat[:] = self.d_hat
        self._z(x)


class _Law:
    def __init__(self, ctls, n: int):
        self.k = np.stack([c.k for c in ctls])  # (B, n)
        self.n = n
        lim = [c.limit for c in ctls]
        self.limit = None if lim[0] is None else np.stack(lim)
        self.u = np.zeros((len(ctls), 2))

    def _v(self, z_hat, yd):
        n = self.n
        Z = z_hat.reshape(len(z_hat), 2, n)
        return np.sum(self.k[:, None, :] * (yd[:, :, :n] - Z), axis=2) + yd[:, :, n]

    def _clip(self):
        if self.limit is not None:
            np.clip(self.u, -self.limit, self.limit, out=self.u)
        return self.u


class _TDE(_Law):
    def __init__(self, ctls: list[TDE], n: int, b_models):
        super().__init__(ctls, n)
        self.b = b_models
        self.b_prev = np.ones((len(ctls), 2))

    def __call__(self, obs, yd, y):
        H = obs.a_hat if obs.input_aware else obs.d_hat - self.b_prev * self.u
        b = self.b(y)
        self.u[:] = (self._v(obs.z_hat, yd) - H) / b
        self.b_prev[:] = b
        return self._clip()


class _IOLC(_Law):
    def __init__(self, ctls: list[IOLC], n: int):
        super().__init__(ctls, n)
        self.p = _stack_params([c.p for c in ctls])

    def __call__(self, obs, yd, y):
        x_hat = obs.x_true if obs.x_true is not None else gobcf.v_inv(obs.z_hat, self.p)
        a, b = gobcf.a_b(x_hat, self.p)
        self.u[:] = (self._v(obs.z_hat, yd) - a) / b
        return self._clip()


def _b_models(kind: str, model_params: list):
    """out: y (B, 2) ↦ b̄ (B, 2) of each lane's controller model."""
    if kind == "flexarm":
        P = _stack_params(model_params)
        return lambda y: gobcf.input_gain(y, P)
    from tdo_mj.controllers import scara_input_gain

    b = np.stack([scara_input_gain(p)(None) for p in model_params])
    return lambda y: b


class BatchLoop:
    """in: lanes [(scenario, variant)] sharing :func:`group_key`.  out: :meth:`run` →
    one Trace per lane, as :func:`tdo_mj.runner.run_variant` gives (MuJoCo backend)."""

    def __init__(self, lanes: list, nthread: int = 0):
        keys = {group_key(sc, v) for sc, v in lanes}
        if len(keys) != 1:
            raise ValueError("lanes of one batch must share group_key()")
        sc0, v0 = lanes[0]
        if sc0.backend != "mujoco":
            raise ValueError("batched runs need the mujoco backend")
        if sc0.controller == "callback":
            raise ValueError("callback controllers run one by one")
        self.lanes = lanes
        shared = runner.make_plant(sc0)  # one compiled model for the lanes' builds
        self.built = [runner.build(sc, v, shared) for sc, v in lanes]
        b0 = self.built[0]
        self.kind, self.N, self.L, self.n_sub = sc0.kind, b0.N, b0.L, b0.n_sub
        self.bound = sc0.max_abs_state
        plant = b0.plant
        self.qadr, self.vadr, self.act = plant._qadr, plant._vadr, plant._act
        self.batch = mujoco.batch.Batch(plant.model, len(lanes), nthread, persistent=True)
        self.true_params = b0.true_params
        mp = [b.model_params for b in self.built]
        bm = _b_models(self.kind, mp)
        obs = [b.observer for b in self.built]
        ok = v0.observer.kind
        self.obs = (_Oracle(obs) if ok == "oracle" else _NumDiff(obs) if ok == "numdiff"
                    else _TDO(obs, bm))
        ctls = [b.controller for b in self.built]
        n = b0.n_deg
        self.ctl = _TDE(ctls, n, bm) if sc0.controller in ("ioltdc", "tdc") else _IOLC(ctls, n)
        if isinstance(self.obs, _TDO) and isinstance(self.ctl, _TDE):
            # the TDE law's b̄(y(k−1)) is the input-aware TDO's B̄ at tick k: reuse it
            self.obs.b = lambda y_prev: self.ctl.b_prev
        self.sensor = _Sensor([b.sensor for b in self.built], runner.CHUNK)

    def run(self) -> list[Trace]:
        """out: one Trace per lane, flags and truth filled as in a single run."""
        B, N, L = len(self.lanes), self.N, self.L
        b0 = self.built[0]
        nx = 2 * len(self.qadr)
        X = np.full((B, N, nx), np.nan)
        Yt, Ym, Dh, U = (np.full((B, N, 2), np.nan) for _ in range(4))
        Z = np.full((B, N, 2 * b0.n_deg), np.nan)
        Yd = np.stack([b.Yd for b in self.built])
        qpos, qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        ctrl, simt = self.batch.bind("ctrl"), self.batch.bind("time")
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        x0 = np.stack([b.x0 for b in self.built])
        qpos[:, self.qadr] = x0[:, 0::2]
        qvel[:, self.vadr] = x0[:, 1::2]
        self.batch.forward()
        active = np.ones(B, bool)
        n_written = np.zeros(B, int)
        div_at = np.full(B, np.nan)
        u_prev = np.zeros((B, 2))
        x = np.empty((B, nx))
        obs, ctl, sensor = self.obs, self.ctl, self.sensor
        ctl.u[:] = 0.0
        every = True
        with np.errstate(all="ignore"):
            for k in range(N):
                if interrupt.STOP.requested:
                    interrupt.check()
                x[:, 0::2] = qpos[:, self.qadr]
                x[:, 1::2] = qvel[:, self.vadr]
                y_true = x[:, [0, 2]]
                y = sensor.measure(y_true, k)
                if k == 0:
                    obs.reset(y.copy(), x)
                else:
                    obs.update(y.copy(), u_prev, x)
                u = ctl(obs, Yd[:, k], y)
                if every:  # no lane has stopped: plain row writes
                    X[:, k], Yt[:, k], Ym[:, k] = x, y_true, y
                    Z[:, k], Dh[:, k], U[:, k] = obs.z_hat, obs.d_hat, u
                    n_written[:] = k + 1
                else:
                    ia = np.nonzero(active)[0]
                    X[ia, k], Yt[ia, k], Ym[ia, k] = x[ia], y_true[ia], y[ia]
                    Z[ia, k], Dh[ia, k], U[ia, k] = obs.z_hat[ia], obs.d_hat[ia], u[ia]
                    n_written[ia] = k + 1
                bad = active & ~(np.isfinite(u).all(axis=1) & (np.abs(x).max(axis=1) <= self.bound))
                div_at[bad] = k * L
                active &= ~bad
                every = bool(active.all())
                if every:
                    ctrl[:, self.act] = u
                    self.batch.step(nstep=self.n_sub)
                else:
                    ia = np.nonzero(active)[0]
                    if not len(ia):
                        break
                    ctrl[ia[:, None], self.act[None, :]] = u[ia]
                    self.batch.step(ids=ia, nstep=self.n_sub)
                reset = active & (simt < (k + 0.5) * L)  # MuJoCo reset it after a blow-up
                if reset.any():
                    div_at[reset] = (k + 1) * L
                    active &= ~reset
                    every = False
                u_prev[:] = u
        ZT, DT = np.full_like(Z, np.nan), np.full_like(Dh, np.nan)
        traces = []
        for i, (sc, v) in enumerate(self.lanes):  # each lane's trace: views of the batch's rows
            n = int(n_written[i])
            tr = Trace(variant=v.name, t=np.arange(N) * L, x=X[i], y_true=Yt[i], y_meas=Ym[i],
                       z_hat=Z[i], d_hat=Dh[i], u=U[i], y_d=Yd[i], z_true=ZT[i],
                       d_true=DT[i], n_written=n, meta=runner.trace_meta(sc, v, self.built[i]))
            traces.append(tr)
            if np.isfinite(div_at[i]):
                tr.diverged, tr.diverged_at, tr.status = True, float(div_at[i]), "diverged"
            for k0 in range(0, n, runner.CHUNK):
                runner._fill_truth(tr, self.kind, self.true_params, k0, min(k0 + runner.CHUNK, n))
        return traces
