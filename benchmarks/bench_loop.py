"""Closed loop of the arm (sensor + TDO + IOLTDC + trace buffers, no recordings) against the
bare ``mj_step`` calls it makes, in one process, at one physics step per control period
and at the shipped scenario's setting (10 steps). Run: ``python benchmarks/bench_loop.py``.
Ends with one JSON line.

The TDO here is the input-aware form: the paper's form destabilises IOLTDC within 0.1 s
(SPEC section 9), which would end the run before anything is measured.
"""

import json
import time
from pathlib import Path

import mujoco
import yaml

from tdo_mj import runner, scenario
from tdo_mj.models import flexarm

ROOT = Path(__file__).resolve().parent.parent
DURATION = 1.0  # the input-aware TDO + IOLTDC loop drifts unstable after ~1.5 s (measured)


def _scenario(physics_dt: float) -> scenario.Scenario:
    d = yaml.load((ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml").read_text(),
                  Loader=scenario.YamlLoader)
    d["plant"]["model"] = str(ROOT / "assets" / "flexarm.xml")
    d["plant"]["physics_dt"] = physics_dt
    d["duration"] = DURATION
    p = flexarm.identify(mujoco.MjModel.from_xml_path(d["plant"]["model"]))
    d["initial_state"] = [float(v) for v in flexarm.static_rest_state(0.3, p)]
    d["reference"]["target"] = [0.5, 0.8]
    d["variants"] = [{"name": "tdo-ia", "observer": {"kind": "tdo-ia", "gains": "paper"}}]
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
    sc = _scenario(physics_dt)
    best_loop = best_bare = float("inf")
    for _ in range(repeats):
        tr = runner.run_variant(sc, sc.variants[0])
        assert not tr.diverged, "benchmark run diverged"
        n_steps = (tr.n_written) * tr.meta["n_sub"]
        best_loop = min(best_loop, tr.wall_s)
        best_bare = min(best_bare, _bare_steps(physics_dt, n_steps))
    return {"loop_s": best_loop, "bare_s": best_bare, "ratio": best_loop / best_bare,
            "ticks": tr.n_written, "steps_per_tick": tr.meta["n_sub"]}


def main() -> None:
    one = measure(1e-3)
    shipped = measure(1e-4)
    for label, r in (("1 physics step / period", one), ("shipped (10 steps / period)", shipped)):
        print(f"{label:<30} loop {r['loop_s']:.3f} s, bare mj_step {r['bare_s']:.3f} s, "
              f"ratio {r['ratio']:.2f}, {r['ticks'] / r['loop_s']:.0f} ticks/s")
    print(json.dumps({"ratio_1step": one["ratio"], "ratio_scenario": shipped["ratio"],
                      "loop_us_per_tick_1step": one["loop_s"] / one["ticks"] * 1e6,
                      "mj_step_us": one["bare_s"] / one["ticks"] * 1e6,
                      "realtime_factor_scenario": DURATION / shipped["loop_s"]}))


if __name__ == "__main__":
    main()
