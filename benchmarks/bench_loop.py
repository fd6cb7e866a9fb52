"""Closed loop of the arm (sensor + observer + IOLTDC + trace buffers, no recordings)
against the bare ``mj_step`` calls it makes, in one process: the input-aware TDO at one
physics step per control period and at the shipped scenario's setting (10 steps), and the
per-tick cost of every observer kind (oracle, tdo, tdo-ia, numdiff) at one step per period.
Run: ``python benchmarks/bench_loop.py``. Ends with one JSON line.

Per-kind costs: the paper-form TDO and numerical differentiation destabilise IOLTDC within
0.1 s (docs/theory.md §9), so each kind is run repeatedly until ``MIN_TICKS`` ticks have
been timed; the cost per tick is the best run's loop time over its ticks (wall time inside
the loop only; building the parts is not counted).
"""

import json
import time
from pathlib import Path

import mujoco
import yaml

from tdo_mj.core import runner, scenario
from tdo_mj.parts.robots import flexarm

ROOT = Path(__file__).resolve().parent.parent
DURATION = 1.0  # the input-aware TDO + IOLTDC loop drifts unstable after ~1.5 s (measured)
KINDS = {"oracle": {"kind": "oracle"}, "tdo": {"kind": "tdo", "gains": "paper"},
         "tdo-ia": {"kind": "tdo-ia", "gains": "paper"}, "numdiff": {"kind": "numdiff"}}
MIN_TICKS = 3000


def _scenario(physics_dt: float, observer: dict) -> scenario.Scenario:
    d = yaml.load((ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml").read_text(),
                  Loader=scenario.YamlLoader)
    d["plant"]["model"] = str(ROOT / "assets" / "flexarm.xml")
    d["plant"]["physics_dt"] = physics_dt
    d["duration"] = DURATION
    p = flexarm.identify(mujoco.MjModel.from_xml_path(d["plant"]["model"]))
    d["initial_state"] = [float(v) for v in flexarm.static_rest_state(0.3, p)]
    d["reference"]["target"] = [0.5, 0.8]
    d["variants"] = [{"name": observer["kind"], "observer": observer}]
    return scenario.parse(d)


def _bare_steps(physics_dt: float, n: int) -> float:
    m = mujoco.MjModel.from_xml_path(str(ROOT / "assets" / "flexarm.xml"))
    m.opt.timestep = physics_dt
    d = mujoco.MjData(m)
    d.qpos[m.joint("link2").qposadr[0]] = 0.3
    d.ctrl[:] = [0.0, 278.0]
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def measure(physics_dt: float, repeats: int = 3) -> dict:
    sc = _scenario(physics_dt, KINDS["tdo-ia"])
    best_loop = best_bare = float("inf")
    for _ in range(repeats):
        tr = runner.run_variant(sc, sc.variants[0])
        assert not tr.diverged, "benchmark run diverged"
        n_steps = (tr.n_written) * tr.meta["n_sub"]
        best_loop = min(best_loop, tr.wall_s)
        best_bare = min(best_bare, _bare_steps(physics_dt, n_steps))
    return {"loop_s": best_loop, "bare_s": best_bare, "ratio": best_loop / best_bare,
            "ticks": tr.n_written, "steps_per_tick": tr.meta["n_sub"]}


def per_kind(repeats: int = 3) -> dict[str, float]:
    """out: {kind: µs per tick} at one physics step per period (best of ``repeats`` rounds,
    each round ≥ MIN_TICKS ticks)."""
    out = {}
    for name, obs in KINDS.items():
        sc = _scenario(1e-3, obs)
        best = float("inf")
        for _ in range(repeats):
            ticks, wall = 0, 0.0
            while ticks < MIN_TICKS:
                tr = runner.run_variant(sc, sc.variants[0])
                ticks += tr.n_written
                wall += tr.wall_s
            best = min(best, wall / ticks)
        out[name] = best * 1e6
    return out


def main() -> None:
    one = measure(1e-3)
    shipped = measure(1e-4)
    for label, r in (("1 physics step / period", one), ("shipped (10 steps / period)", shipped)):
        print(f"{label:<30} loop {r['loop_s']:.3f} s, bare mj_step {r['bare_s']:.3f} s, "
              f"ratio {r['ratio']:.2f}, {r['ticks'] / r['loop_s']:.0f} ticks/s")
    step_us = one["bare_s"] / one["ticks"] * 1e6
    kinds = per_kind()
    for k, us in kinds.items():
        print(f"  observer {k:<8} {us:6.1f} µs per tick = {us / step_us:.2f} × mj_step "
              f"({step_us:.1f} µs)")
    print(json.dumps({"ratio_1step": one["ratio"], "ratio_scenario": shipped["ratio"],
                      "loop_us_per_tick_1step": one["loop_s"] / one["ticks"] * 1e6,
                      "mj_step_us": step_us,
                      "realtime_factor_scenario": DURATION / shipped["loop_s"],
                      "us_per_tick": kinds,
                      "ratio_per_kind": {k: us / step_us for k, us in kinds.items()}}))


if __name__ == "__main__":
    main()
