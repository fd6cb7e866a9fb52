"""Cost of one TDO update (arm: n = 8, q = 2; SCARA: n = 4, q = 2) beside one bare
``mj_step`` of the arm model, in one process. Run: ``python benchmarks/bench_observers.py``.
Ends with one JSON line."""

import json
import time
from pathlib import Path

import mujoco
import numpy as np

from tdo_mj.observers import TimeDelayObserver
from tdo_mj.observers import design as D
from tdo_mj.observers import gains as G

ROOT = Path(__file__).resolve().parent.parent


def per_call_us(fn, n: int = 20000, repeats: int = 5) -> float:
    """Best-of-repeats mean cost of fn() in µs."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> None:
    arm = TimeDelayObserver([G.K1_PAPER, G.K2_PAPER], [0.8, 0.8], G.L_PAPER, 2)
    sol = D.design([-300, -30, -40], G.L_PAPER)[0]
    scara = TimeDelayObserver([np.array(sol.K)] * 2, [sol.alpha] * 2, G.L_PAPER, 2)
    y, u = np.array([0.1, 0.2]), np.array([1.0, 2.0])
    for o in (arm, scara):
        o.reset(y)
    m = mujoco.MjModel.from_xml_path(str(ROOT / "assets" / "flexarm.xml"))
    d = mujoco.MjData(m)
    d.qpos[m.joint("link2").qposadr[0]] = 0.3
    tdo_arm = per_call_us(lambda: arm.update(y, u))
    tdo_scara = per_call_us(lambda: scara.update(y, u))
    step = per_call_us(lambda: mujoco.mj_step(m, d), n=5000)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    step_if = per_call_us(lambda: mujoco.mj_step(m, d), n=5000)
    print(f"TDO update, arm (n=8, q=2):    {tdo_arm:7.2f} µs")
    print(f"TDO update, SCARA (n=4, q=2):  {tdo_scara:7.2f} µs")
    print(f"mj_step, arm, RK4 (shipped):   {step:7.2f} µs  ratio TDO/step {tdo_arm / step:.2f}")
    print(f"mj_step, arm, implicitfast:    {step_if:7.2f} µs  "
          f"ratio TDO/step {tdo_arm / step_if:.2f}")
    print(json.dumps({"tdo_update_us": tdo_arm, "tdo_update_scara_us": tdo_scara,
                      "mj_step_us": step, "mj_step_implicitfast_us": step_if,
                      "ratio": tdo_arm / step}))


if __name__ == "__main__":
    main()
