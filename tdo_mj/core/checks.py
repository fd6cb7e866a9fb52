"""Model checks: MuJoCo's dynamics against the analytic equations (used by ``check-model``
and by the tests, so both judge by the same code)."""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tdo_mj.parts.plants.analytic import AnalyticPlant
from tdo_mj.parts.plants.mujoco_plant import MujocoPlant, custom_numeric
from tdo_mj.parts.robots import ROBOTS

# Agreement thresholds (relative) for the structural comparison at random states:
# both sides are closed-form in double precision, so only round-off separates them.
STRUCTURE_RTOL = 1e-9
# Link-angle agreement of a 1 s open-loop trajectory. Both backends run classical RK4 at
# the same step with the same zero-order-hold torques, so they share the truncation error
# and differ by round-off (~1e-15 per step) carried through ~10⁴ steps of a lightly damped
# oscillator, plus the 1e-14 relative mismatch of the identified parameters: 1e-8 rad
# leaves three orders of margin without hiding a modelling difference (a 1e-6 change in
# any h moves the link angles by >1e-7 rad over the run).
TRAJECTORY_ATOL = 1e-8
# Rotor–link entries of M are zero by construction (spherical rotor-2 inertia on link 1's
# axis); MuJoCo's world-frame rotation of that inertia leaves round-off of ~1e-22.
CROSS_ATOL_REL = 1e-15


def identified(plant: MujocoPlant) -> object:
    """out: the model's own parameters, read back from its MJCF (the robot's identify)."""
    return plant.robot.identify(plant.model)


def paper_parameters(kind: str) -> object:
    """out: the robot's printed parameter set."""
    return ROBOTS[kind].paper


def random_states(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """out: n states spread over the robot's working range (its descriptor says how)."""
    return ROBOTS[kind].random_states(n, rng)


def analytic_structure(kind: str, x: np.ndarray, params: object) -> tuple[np.ndarray, np.ndarray]:
    """in: state.  out: (M, c) from the analytic equations, in link-then-motor order,
    with M ẍ = B u − c."""
    return ROBOTS[kind].structure(x, params)


@dataclass
class StructureReport:
    samples: int
    mass_rel_err: float  # max |M_mj − M| / |M| over samples
    force_rel_err: float  # max |c_mj − c| / max(|c|, 1)
    cross_max: float  # max |M_mj[rotor, link]| / max|M| (robots with decoupled rotors)

    @property
    def ok(self) -> bool:
        return (self.mass_rel_err <= STRUCTURE_RTOL and self.force_rel_err <= STRUCTURE_RTOL
                and self.cross_max <= CROSS_ATOL_REL)


def compare_structure(plant: MujocoPlant, params: object, n: int = 200,
                      seed: int = 0) -> StructureReport:
    """in: a MuJoCo plant and the parameters to compare with.  out: worst mismatches of
    mass matrix (``mj_fullM``) and bias − passive forces over n random states."""
    rng = np.random.default_rng(seed)
    em = ef = cross = 0.0
    nl = plant.robot.q
    for x in random_states(plant.kind, n, rng):
        plant.reset(x)
        M, c = plant.mass_matrix(), plant.generalized_forces()
        Ma, ca = analytic_structure(plant.kind, x, params)
        em = max(em, float(np.abs(M - Ma).max() / np.abs(Ma).max()))
        ef = max(ef, float(np.abs(c - ca).max() / max(np.abs(ca).max(), 1.0)))
        if plant.robot.decoupled_rotors:
            cross = max(cross, float(np.abs(M[nl:, :nl]).max() / np.abs(M).max()))
    return StructureReport(n, em, ef, cross)


def open_loop_torque(u_max: np.ndarray) -> Callable[[float], np.ndarray]:
    """out: t ↦ u, steps plus sinusoids within ±u_max (different per motor)."""
    u_max = np.asarray(u_max, float)

    def u(t: float) -> np.ndarray:
        k = np.arange(len(u_max))
        step = 0.3 * ((t >= 0.2 + 0.1 * k) * 1.0 - (t >= 0.6 + 0.1 * k) * 0.5)
        sine = 0.3 * np.sin(2 * np.pi * (2.0 + 1.5 * k) * t + k)
        return u_max * (step + sine)

    return u


def compare_trajectory(plant: MujocoPlant, params: object, x0: np.ndarray,
                       duration: float = 1.0, control_dt: float = 1e-3) -> float:
    """in: MuJoCo plant, analytic parameters, initial state.  out: max |link-angle
    difference| (rad) between MuJoCo and the analytic RK4 plant under the same torques."""
    u_max = custom_numeric(plant.model, "tdo_mj.u_max")
    u_of_t = open_loop_torque(u_max if u_max is not None else np.ones(plant.n_inputs))
    ref = AnalyticPlant(plant.kind, params, plant.physics_dt)
    n_sub = round(control_dt / plant.physics_dt)
    plant.reset(x0)
    ref.reset(x0)
    worst = 0.0
    for k in range(round(duration / control_dt)):
        u = u_of_t(k * control_dt)
        plant.set_torque(u)
        ref.set_torque(u)
        plant.step(n_sub)
        ref.step(n_sub)
        worst = max(worst, float(np.abs(plant.link_angles() - ref.link_angles()).max()))
    return worst


def initial_states(kind: str, params: object) -> dict[str, np.ndarray]:
    """out: the named initial states a model is checked from."""
    return ROBOTS[kind].check_states(params)
