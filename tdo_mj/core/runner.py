"""Building and running the closed loop of a scenario: every variant's parts (plant,
sensor, observer, controller) built from the registry of kinds, and run by the one tick of
:mod:`tdo_mj.core.loop` — one lane for a single run, many for a batch (:mod:`tdo_mj.apps.sweep`).

Custom parts plug in as registered kinds or as plug-ins (:mod:`tdo_mj.parts.plugins`), e.g.
``controller: {kind: callback, callback: "module:function"}`` with ::

    def law(k: int, t: float, obs, yd: np.ndarray, y: np.ndarray, u: np.ndarray) -> None

``obs`` has 1-D ``z_hat``, ``d_hat``, ``a_hat``; ``yd`` is ``(q, n + 1)`` (desired output
and derivatives), ``y`` the measurement; write the torques into ``u`` (it holds u(k−1)).
"""

import sys
from functools import lru_cache

import mujoco
import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.core.loop import CHUNK, Loop, Parts
from tdo_mj.core.scenario import Scenario, Variant
from tdo_mj.core.trace import Trace, row_bytes
from tdo_mj.parts import reference, registry
from tdo_mj.parts.contracts import Context
from tdo_mj.parts.plants import AnalyticPlant, MujocoPlant
from tdo_mj.parts.plants.lanes import AnalyticLanes, MujocoBatch, One
from tdo_mj.parts.robots.robot import stack_params
from tdo_mj.parts.sensors import Sensor, quantum

_INTEGRATORS = {"RK4": mujoco.mjtIntegrator.mjINT_RK4, "Euler": mujoco.mjtIntegrator.mjINT_EULER,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}

__all__ = ["CHUNK", "budget", "build", "check_budget", "group_key", "initial_state",
           "make_plant", "run", "run_lanes", "run_variant"]


def make_plant(sc: Scenario) -> tuple:
    """in: a scenario.  out: (one plant, its true parameters) — MuJoCo, or the analytic
    plant with the paper's or the model's parameters."""
    pl = sc.plant
    if pl.backend == "mujoco":
        plant = MujocoPlant(pl.model, physics_dt=pl.physics_dt)
        if pl.integrator:
            plant.model.opt.integrator = _INTEGRATORS[pl.integrator]
        if pl.friction is not None:
            plant.set_friction(pl.friction.coulomb, pl.friction.viscous)
        return plant, sc.robot.identify(plant.model)
    mp = MujocoPlant(pl.model)
    params = sc.robot.paper if pl.params == "paper" else sc.robot.identify(mp.model)
    return AnalyticPlant(sc.kind, params, sc.physics_dt), params


def initial_state(sc: Scenario, params: object) -> np.ndarray:
    """in: a scenario, the true parameters.  out: x(0) in the robot's state order (named,
    e.g. ``paper`` or ``rest``, or the scenario's numbers)."""
    if isinstance(sc.initial_state, list):
        return np.array(sc.initial_state, dtype=float)
    return sc.robot.initial_states[sc.initial_state](params)


LARGE_STEPS = 1e8  # physics steps: beyond this (ten minutes or more) a run needs --large
MAX_STEPS = 1e12  # and beyond this it is refused (months)
RAM_SHARE = 0.25  # a run's in-memory arrays (references) may take this share of the RAM


def budget(sc: Scenario, lanes: int = 1) -> dict:
    """in: a scenario, how many lanes run at once.  out: {"ticks", "steps" (physics steps
    of all variants), "trace_bytes" (per variant, memory-mapped beyond 512 MB), "ram_bytes"
    (the reference rows held in memory)} — computed from the schema, before anything is
    built."""
    r = sc.robot
    return {"ticks": sc.N, "steps": sc.N * sc.n_sub(sc.physics_dt) * len(sc.variants),
            "trace_bytes": sc.N * row_bytes(r),
            "ram_bytes": sc.N * r.q * (r.order + 1) * 8 * lanes}


def check_budget(sc: Scenario, large: bool = False) -> None:
    """Refuse (UserError, one line with the estimate and the limit) a run that cannot fit
    — the memory or temporary disk its arrays need, or more than MAX_STEPS physics steps
    — and one that is merely large (more than LARGE_STEPS) unless ``large``."""
    import os
    import shutil
    import tempfile

    b = budget(sc)
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if b["ram_bytes"] > RAM_SHARE * ram:
        raise UserError(f"duration: {b['ticks']:.3g} ticks need {b['ram_bytes'] / 2**30:.3g} "
                        f"GB of reference in memory; the limit is {RAM_SHARE * ram / 2**30:.3g}"
                        f" GB ({RAM_SHARE:.0%} of this machine's)")
    free = shutil.disk_usage(tempfile.gettempdir()).free
    if b["trace_bytes"] > 0.9 * free:
        raise UserError(f"duration: a variant's trace needs {b['trace_bytes'] / 2**30:.3g} GB; "
                        f"the temporary folder has {free / 2**30:.3g} GB free")
    if b["steps"] > MAX_STEPS:
        raise UserError(f"duration: {b['steps']:.3g} physics steps; the limit is "
                        f"{MAX_STEPS:.0e} (shorten the run or coarsen plant.physics_dt)")
    if b["steps"] > LARGE_STEPS and not large:
        raise UserError(f"duration: {b['steps']:.3g} physics steps (over {LARGE_STEPS:.0e}: "
                        f"ten minutes or more); pass --large to run it anyway")


def group_key(sc: Scenario, v: Variant) -> tuple:
    """out: what lanes must share to run in one batch: the physics, the shapes, the kinds."""
    okind = registry.kinds("observer")[v.observer.kind]
    c = sc.controller
    ckind = registry.kinds("controller")[c.kind]
    pl = sc.plant
    fr = (None if pl.friction is None else
          (tuple(pl.friction.coulomb or ()), tuple(pl.friction.viscous or ())))
    return (str(pl.model), pl.backend, pl.params, pl.physics_dt, pl.integrator, fr, sc.L,
            sc.N, sc.kind, sc.sensor.delay, sc.divergence.max_abs_state,
            v.observer.kind, okind.batch_key(v.observer.params),
            c.kind, ckind.batch_key(c.params))


def build(lanes: list[tuple[Scenario, Variant]], nthread: int = 0,
          shared: tuple | None = None) -> Parts:
    """in: lanes (scenario, variant) sharing :func:`group_key`, MuJoCo threads for a
    batch, optionally an existing (plant, true parameters).  out: the lanes' parts, each
    built once for all lanes (the same code builds a single run: one lane)."""
    sc0, v0 = lanes[0]
    if len({group_key(sc, v) for sc, v in lanes}) != 1:
        raise ValueError("lanes of one batch must share group_key()")
    robot, B = sc0.robot, len(lanes)
    plant1, true_params = shared or make_plant(sc0)
    if B == 1:
        plant = One(plant1)
    elif sc0.plant.backend == "mujoco":
        plant = MujocoBatch(plant1, B, nthread)
    else:
        plant = AnalyticLanes(robot, true_params, plant1.physics_dt, B)
    L, N, n_sub = sc0.L, sc0.N, sc0.n_sub(plant1.physics_dt)
    model_params = [robot.scale(true_params, sc.controller.model_scale) for sc, _ in lanes]
    model = model_params[0] if B == 1 else stack_params(model_params)  # one lane: floats
    sensor = _sensor([sc for sc, _ in lanes], robot.q)
    ctx = Context(robot, L, B, true_params, model_params, model,
                  sc0.path.parent if sc0.path else None,
                  [sc.control.torque_limit for sc, _ in lanes], sensor.std())
    okind = registry.kinds("observer")[v0.observer.kind]
    ckind = registry.kinds("controller")[sc0.controller.kind]
    obs = okind.build([v.observer.params for _, v in lanes], ctx)
    ctl = ckind.build([sc.controller.params for sc, _ in lanes], ctx)
    x0 = np.stack([initial_state(sc, true_params) for sc, _ in lanes])
    Yd = [_reference(sc, robot.outputs_of(x), L, N, robot.order) for (sc, _), x in
          zip(lanes, x0, strict=True)]
    return Parts(robot, plant, sensor, obs, ctl, L, n_sub,
                 N, x0, Yd, true_params, sc0.divergence.max_abs_state)


def _sensor(scs: list[Scenario], q: int) -> Sensor:
    """out: the lanes' sensor: each lane's quantum, noise and one Generator from its seed
    (every variant of a scenario sees the same noise)."""
    res = [sc.sensor.resolver for sc in scs]
    Q = np.array([np.full(q, np.nan) if r is None else quantum(r.counts_per_rev, r.gear, r.side)
                  for r in res])
    rngs = [np.random.Generator(np.random.PCG64(np.random.SeedSequence([sc.seed, 0])))
            for sc in scs]
    return Sensor(None if np.isnan(Q).all() else Q, np.array([sc.sensor.noise_std for sc in scs]),
                  scs[0].sensor.delay, rngs)


def _reference(sc: Scenario, y0: np.ndarray, L: float, N: int, n: int) -> np.ndarray:
    r = sc.reference
    if r.kind == "step":
        return _step_response(tuple(y0), tuple(r.target), tuple(r.model_poles), L, N)
    off = np.array(r.offset) if r.offset is not None else y0
    Yd = reference.sine(off, np.array(r.amplitude), np.array(r.frequency_hz), n, L, N)
    Yd.flags.writeable = False
    return Yd


@lru_cache(maxsize=32)
def _step_response(y0: tuple, target: tuple, poles: tuple, L: float, N: int) -> np.ndarray:
    """The reference model's response, computed once per distinct reference (members of a
    sweep share it); read-only — the loop and the traces only read it."""
    Yd = reference.step_response(np.array(y0), np.array(target), list(poles), L, N)
    Yd.flags.writeable = False
    return Yd


def trace_meta(sc: Scenario, v: Variant, physics_dt: float) -> dict:
    """out: what a trace records about how it was run (read by recordings and metrics)."""
    return {"L": sc.L, "n_sub": sc.n_sub(physics_dt), "physics_dt": physics_dt,
            "kind": sc.kind, "observer": v.observer.kind, "gains": v.observer.gains_label,
            "torque_limit": sc.control.torque_limit, "u_nominal": sc.u_nominal,
            "hardware": sc.hardware}


def run_lanes(lanes: list[tuple[Scenario, Variant]], sink: object | None = None,
              nthread: int = 0, on_block=None) -> list[Trace]:
    """in: lanes sharing :func:`group_key`, an optional sink (see
    :meth:`tdo_mj.core.loop.Loop.run`).  out: one Trace per lane."""
    parts = build(lanes, nthread)
    loop = Loop(parts, [v.name for _, v in lanes])
    dt = parts.plant.physics_dt
    for tr, (sc, v) in zip(loop.traces, lanes, strict=True):
        tr.meta = trace_meta(sc, v, dt)
    return loop.run(sink, on_block)


def run_variant(sc: Scenario, v: Variant, progress: bool = False,
                sink: object | None = None) -> Trace:
    """in: scenario, variant, whether to show progress (a tqdm bar with an ETA on a
    terminal, nothing in a pipe), an optional sink.  out: its Trace (one lane). A Ctrl-C
    says how far the variant got before it propagates."""
    bar = progress_bar(sc.N, f"  {v.name}", "tick") if progress else None
    done = [0]

    def on_block(k: int, N: int) -> None:
        done[0] = k
        if bar is not None:
            bar.update(k - bar.n)

    try:
        tr = run_lanes([(sc, v)], sink, on_block=on_block)[0]
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        print(f"  {v.name}: interrupted at t = {done[0] * sc.L:.4g} s of {sc.duration:g} s",
              file=sys.stderr)
        raise
    if bar is not None:
        bar.update(tr.n_written - bar.n)
        bar.close()
    return tr


def progress_bar(total: int, desc: str, unit: str):
    """out: a tqdm bar on stderr with an ETA, disabled when stderr is not a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, leave=False,
                disable=not sys.stderr.isatty(), file=sys.stderr, dynamic_ncols=True)


def run(sc: Scenario, progress: bool = False, sink: object | None = None) -> dict:
    """in: a validated scenario, an optional sink.  out: {variant name: Trace} — every
    variant runs, diverged ones included. Same scenario and seed → bit-identical traces."""
    return {v.name: run_variant(sc, v, progress, sink) for v in sc.variants}
