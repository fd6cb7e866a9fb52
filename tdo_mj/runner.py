"""The closed loop at the control rate (SPEC section 1; STYLE: the hot loop reads top to
bottom). Each tick k:

    measure y(k) → observer.update(y(k), u(k−1)) → controller → apply u(k) (zero-order
    hold) → advance physics L / physics_dt steps → write the tick into the trace buffers

No file I/O, logging calls or array allocation happen inside the tick beyond what the
observer and controller do (the paper-form TDO allocates none). A variant whose state turns
non-finite or leaves ``max_abs_state`` stops there and is marked diverged at t.

Custom control law (``controller: {kind: callback, callback: "module:function"}``)::

    def law(k: int, t: float, obs, yd: np.ndarray, y: np.ndarray, u: np.ndarray) -> None

``obs`` keeps the observer contract (``obs.z_hat``, ``obs.d_hat``, ``obs.a_hat``), ``yd`` is
``(q, n + 1)`` (desired output and derivatives), ``y`` the measurement; write the torques
into ``u`` (it holds u(k−1) on entry).
"""

import sys
import time
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from tdo_mj import controllers, gobcf, interrupt, reference
from tdo_mj.models import flexarm, scara
from tdo_mj.observers import NumericalDifferentiator, Oracle, TimeDelayObserver
from tdo_mj.plants import AnalyticPlant, MujocoPlant
from tdo_mj.scenario import Scenario, Variant, _import_callback
from tdo_mj.sensors import Sensor, quantum
from tdo_mj.trace import Trace

_INTEGRATORS = {"RK4": mujoco.mjtIntegrator.mjINT_RK4, "Euler": mujoco.mjtIntegrator.mjINT_EULER,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


@dataclass
class Built:
    """The parts of one variant, ready to run."""

    plant: object
    true_params: object
    model_params: object
    sensor: Sensor
    observer: object
    controller: object
    Yd: np.ndarray
    x0: np.ndarray
    n_sub: int
    L: float
    N: int
    n_deg: int


def make_plant(sc: Scenario) -> tuple:
    """in: a scenario.  out: (plant, its true parameters) — MuJoCo, or the analytic plant
    with the paper's or the model's parameters."""
    if sc.backend == "mujoco":
        plant = MujocoPlant(sc.model, physics_dt=sc.physics_dt)
        if sc.integrator:
            plant.model.opt.integrator = _INTEGRATORS[sc.integrator]
        if sc.friction_coulomb or sc.friction_viscous:
            plant.set_friction(sc.friction_coulomb, sc.friction_viscous)
        return plant, plant.robot.identify(plant.model)
    mp = MujocoPlant(sc.model)
    if sc.params == "paper":
        params = flexarm.PAPER if sc.kind == "flexarm" else scara.PAPER.coefficients()
    else:
        params = mp.robot.identify(mp.model)
    dt = sc.physics_dt if sc.physics_dt is not None else mp.physics_dt
    return AnalyticPlant(sc.kind, params, dt), params


def initial_state(sc: Scenario, params: object) -> np.ndarray:
    """in: a scenario, the true parameters.  out: x(0) in the paper's order (as printed,
    at rest, or the scenario's numbers)."""
    if isinstance(sc.initial_state, list):
        return np.array(sc.initial_state, dtype=float)
    if sc.kind == "flexarm":
        if sc.initial_state == "paper":
            return flexarm.PAPER_INITIAL_STATE.copy()
        return flexarm.static_rest_state(np.pi / 2, params)  # the paper's pose, springs at rest
    return np.zeros(4)


def build(sc: Scenario, v: Variant, plant_and_params: tuple | None = None) -> Built:
    """in: scenario, variant, optionally an existing (plant, true parameters) to share
    (the batched loop builds its lanes around one).  out: the parts of one run."""
    plant, true_params = plant_and_params or make_plant(sc)
    model_params = (true_params.scaled_h(sc.model_scale) if sc.kind == "flexarm"
                    else true_params.scaled(sc.model_scale))
    L = 1.0 / sc.rate
    dt = plant.physics_dt
    n_sub = round(L / dt)
    N = round(sc.duration / L) + 1
    n_deg = 4 if sc.kind == "flexarm" else 2
    q_res = None if sc.counts_per_rev is None else quantum(sc.counts_per_rev, sc.gear, sc.side)
    # one Generator per sensor from the scenario seed; every variant sees the same noise
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([sc.seed, 0])))
    sensor = Sensor(2, q_res, sc.noise_std, sc.delay, rng)
    if sc.kind == "flexarm":
        b_model = controllers.arm_input_gain(model_params)
    else:
        b_model = controllers.scara_input_gain(model_params)
    o = v.observer
    if o.kind == "oracle":
        obs = Oracle(sc.kind, true_params)
    elif o.kind == "numdiff":
        obs = NumericalDifferentiator((n_deg, n_deg), L)
    else:
        ig = _diag_gain(b_model) if o.kind == "tdo-ia" else None
        obs = TimeDelayObserver([np.array(k) for k in o.K], o.alpha, L, 2, input_gain=ig)
    tl = None if sc.torque_limit is None else np.array(sc.torque_limit)
    if sc.controller == "iolc":
        ctl = controllers.IOLC(sc.poles, model_params, tl)
    elif sc.controller in ("ioltdc", "tdc"):
        ctl = controllers.TDE(sc.poles, 2, b_model, tl)
    else:
        ctl = _Callback(_import_callback(sc.callback, sc.path.parent if sc.path else None), L)
    x0 = initial_state(sc, true_params)
    y0 = x0[[0, 2]]
    r = sc.reference
    if r["kind"] == "step":
        Yd = _step_response(tuple(y0), tuple(r["target"]), tuple(r["model_poles"]), L, N)
    else:
        off = np.array(r["offset"]) if r.get("offset") is not None else y0
        Yd = reference.sine(off, np.array(r["amplitude"]), np.array(r["frequency_hz"]), n_deg,
                            L, N)
    return Built(plant, true_params, model_params, sensor, obs, ctl, Yd, x0, n_sub, L, N, n_deg)


@lru_cache(maxsize=32)
def _step_response(y0: tuple, target: tuple, poles: tuple, L: float, N: int) -> np.ndarray:
    """The reference model's response, computed once per distinct reference (members of a
    sweep share it); read-only — the loop only reads rows of it."""
    Yd = reference.step_response(np.array(y0), np.array(target), list(poles), L, N)
    Yd.flags.writeable = False
    return Yd


def _diag_gain(b_model):
    """out: y ↦ diag(b̄(y)) (q × q), written into one reused buffer."""
    buf = np.zeros((2, 2))
    idx = np.array([0, 3])

    def gain(y):
        buf.put(idx, b_model(y))
        return buf

    return gain


class _Callback:
    def __init__(self, fn, L: float):
        self.fn, self.L = fn, L
        self.u = np.zeros(2)
        self.k = 0

    def reset(self) -> None:
        self.u[:] = 0.0
        self.k = 0

    def __call__(self, obs, yd, y):
        self.fn(self.k, self.k * self.L, obs, yd, y, self.u)
        self.k += 1
        return self.u


def trace_meta(sc: Scenario, v: Variant, b: Built) -> dict:
    """out: what a trace records about how it was run (read by recordings and metrics)."""
    return {"L": b.L, "n_sub": b.n_sub, "physics_dt": b.plant.physics_dt, "kind": sc.kind,
            "observer": v.observer.kind, "gains": v.observer.gains_label}


CHUNK = 1000  # ticks per truth fill and per recording flush (fixed: traces never depend on
# whether recordings are on)


def run_variant(sc: Scenario, v: Variant, progress: bool = False,
                sink: object | None = None) -> Trace:
    """in: scenario, variant, an optional sink (``begin(tr)``, ``write(tr, k0, k1)`` for each
    block of ticks as it completes, ``end(tr)`` once, also after an interrupt or a
    divergence).  out: its Trace (true and estimated signals, control, flags).

    A KeyboardInterrupt (Ctrl-C, or a stop requested under :func:`interrupt.deferred`, which
    lands between ticks) ends the loop; the ticks written so far are flushed to the sink, the
    trace is marked ``interrupted`` and the interrupt propagates."""
    b = build(sc, v)
    plant, sensor, obs, ctl, Yd = b.plant, b.sensor, b.observer, b.controller, b.Yd
    nz = 2 * b.n_deg
    tr = Trace.allocate(v.name, b.N, b.L, plant.n_state, 2, nz, 2, b.n_deg)
    tr.y_d[:] = Yd
    tr.meta = trace_meta(sc, v, b)
    X, Ym, Yt, Z, Dh, U = tr.x, tr.y_meas, tr.y_true, tr.z_hat, tr.d_hat, tr.u
    bound, n_sub, kind, params = sc.max_abs_state, b.n_sub, sc.kind, b.true_params
    stop = interrupt.STOP
    if sink is not None:
        sink.begin(tr)
    plant.reset(b.x0)
    ctl.reset()
    u_prev = np.zeros(2)
    x = np.empty(plant.n_state)
    every = max(b.N // 20, 1) if progress and sys.stderr.isatty() and b.N > 2000 else 0
    k0 = 0
    t0 = time.perf_counter()
    with np.errstate(all="ignore"):  # a diverging variant overflows; it is reported
        try:
            for k in range(b.N):
                if stop.requested:  # a signal under interrupt.deferred(): stop here,
                    interrupt.check()  # between ticks, never inside a writer
                plant.state(out=x)
                y_true = x[0:4:2]
                y = sensor.measure(y_true)
                if k == 0:
                    obs.reset(y, x=x)
                else:
                    obs.update(y, u_prev, x)
                u = ctl(obs, Yd[k], y)
                X[k] = x
                Yt[k] = y_true
                Ym[k] = y
                Z[k] = obs.z_hat
                Dh[k] = obs.d_hat
                U[k] = u
                tr.n_written = k + 1
                us = u.sum()  # non-finite u ⇒ us − us is NaN; NaN in x fails the bound
                if not (x.max() <= bound and -x.min() <= bound and us - us == 0.0):
                    tr.diverged, tr.diverged_at = True, k * b.L
                    break
                plant.set_torque(u)
                plant.step(n_sub)
                if plant.unstable():  # MuJoCo reset the state after a blow-up inside the step
                    tr.diverged, tr.diverged_at = True, (k + 1) * b.L
                    break
                u_prev[:] = u
                if k + 1 - k0 == CHUNK:
                    _fill_truth(tr, kind, params, k0, k + 1)
                    ka, k0 = k0, k + 1  # advanced first: a block is never written twice
                    if sink is not None:
                        sink.write(tr, ka, k0)
                if every and k % every == 0:
                    print(f"\r  {v.name}: {100 * k // b.N:3d}%", end="", file=sys.stderr,
                          flush=True)
        except BaseException:
            tr.status = "interrupted"
            raise
        finally:
            tr.wall_s = time.perf_counter() - t0
            if tr.diverged:
                tr.status = "diverged"
            if tr.n_written > k0:
                _fill_truth(tr, kind, params, k0, tr.n_written)
                if sink is not None:
                    sink.write(tr, k0, tr.n_written)
            if sink is not None:
                sink.end(tr)
    if every:
        print(f"\r  {v.name}: done in {tr.wall_s:.1f} s", file=sys.stderr)
    return tr


def _fill_truth(tr, kind: str, params, k0: int, k1: int) -> None:
    """Rows [k0, k1): true canonical states from x(k), true y⁽ⁿ⁾ at t − L from x(k−1) and
    u(k−1) (vectorised over the block)."""
    X = tr.x[k0:k1]
    finite = np.isfinite(X).all(axis=1)
    j0 = max(k0, 1)
    with np.errstate(all="ignore"):
        if kind == "flexarm":
            tr.z_true[k0:k1][finite] = gobcf.v(X[finite], params)
            if k1 > j0:
                a, bb = gobcf.a_b(tr.x[j0 - 1:k1 - 1], params)
                tr.d_true[j0:k1] = a + bb * tr.u[j0 - 1:k1 - 1]
        else:
            tr.z_true[k0:k1] = X
            if k1 > j0:
                tr.d_true[j0:k1] = scara.dynamics(tr.x[j0 - 1:k1 - 1], tr.u[j0 - 1:k1 - 1],
                                                  params)[:, [1, 3]]


def run(sc: Scenario, progress: bool = False, sink: object | None = None) -> dict:
    """in: a validated scenario, an optional sink (see :func:`run_variant`).  out: {variant
    name: Trace} — every variant runs, diverged ones included. Same scenario and seed →
    bit-identical traces."""
    return {v.name: run_variant(sc, v, progress, sink) for v in sc.variants}
