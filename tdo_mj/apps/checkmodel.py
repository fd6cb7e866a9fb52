"""``tdo-mj check-model MODEL.xml``: identify a model's parameters, compare them with the
paper's, run the transformability check and compare MuJoCo's dynamics with the equations."""

from pathlib import Path

import mujoco
import numpy as np

from tdo_mj.base import defaults as D
from tdo_mj.core import checks
from tdo_mj.parts.plants.mujoco_plant import MujocoPlant, load_model


def run(path: str | Path, n_states: int = D.CHECK_STATES, seed: int = D.CHECK_SEED) -> int:
    """in: an MJCF path.  out: exit status (0 dynamics match, 1 they do not); prints a report.
    Raises UserError for a missing or uncompilable file."""
    plant = MujocoPlant(load_model(path))
    own = checks.identified(plant)
    paper = checks.paper_parameters(plant.kind)
    print(f"model {path}: {plant.kind}, physics step {plant.physics_dt:g} s, "
          f"integrator {mujoco.mjtIntegrator(plant.model.opt.integrator).name}")
    print(f"\n{'parameter':<10}{'model':>16}{'paper':>16}{'rel. diff':>12}")
    for name, val in own.as_dict().items():
        ref = paper.as_dict()[name]
        rel = (val - ref) / ref if ref else float("nan")
        print(f"{name:<10}{val:>16.8g}{ref:>16.8g}{rel:>+12.2e}")
    ok = True
    robot = plant.robot
    if robot.observability is not None:
        t = robot.observability(own, seed)
        good = t["min_rank"] == t["need"]
        ok &= good
        print(f"\ntransformability: observability matrix rank {t['min_rank']} (need "
              f"{t['need']}) at {t['samples']} random states, worst condition "
              f"{t['max_condition']:.2e}: {'ok' if good else 'FAIL'}")
    else:
        print(f"\ntransformability: phase-variable form (z = x), rank {robot.n_state} by "
              f"construction")
    s = checks.compare_structure(plant, own, n=n_states, seed=seed)
    ok &= s.ok
    print(f"\nMuJoCo vs analytic at {s.samples} random states (limit "
          f"{checks.STRUCTURE_RTOL:g} relative):")
    print(f"  mass matrix (mj_fullM)      {s.mass_rel_err:.2e}")
    print(f"  bias − passive forces        {s.force_rel_err:.2e}")
    if robot.decoupled_rotors:
        print(f"  rotor–link cross terms      {s.cross_max:.2e} "
              f"(limit {checks.CROSS_ATOL_REL:g} × max|M|)")
    print(f"\nopen-loop trajectories, 1 s of steps + sinusoids (limit "
          f"{checks.TRAJECTORY_ATOL:g} rad on the link angles):")
    for name, x0 in checks.initial_states(plant.kind, own).items():
        err = checks.compare_trajectory(plant, own, x0)
        good = bool(np.isfinite(err) and err <= checks.TRAJECTORY_ATOL)
        ok &= good
        print(f"  from {name:<8} max |Δy| = {err:.2e} rad  {'ok' if good else 'FAIL'}")
    print(f"\ndynamics {'match' if ok else 'DO NOT match'} the analytic equations")
    return 0 if ok else 1
