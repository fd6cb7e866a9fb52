"""Two-link flexible-joint arm, paper eq. 25 (docs/theory.md §2).

State ``x = [x1, ẋ1, x2, ẋ2, x3, ẋ3, x4, ẋ4]`` (x1, x2 link angles; x3, x4 motor
angles), output ``y = [x1, x2]``, input ``u = [u1, u2]`` motor torques.
All functions here are pure and work on arrays with the state on the last axis.
"""

import math
from dataclasses import dataclass, fields, replace

import mujoco
import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.parts.robots import gobcf
from tdo_mj.parts.robots.inertia import first_moment, inertia_about_axis, subtree, tendon_coefs
from tdo_mj.parts.robots.robot import NOISE_LSB, Hardware, Robot

# Names in assets/flexarm.xml — the only place that knows them.
LINKS = ("link1", "link2")
MOTORS = ("motor1", "motor2")
ACTUATORS = ("u1", "u2")
SPRINGS = ("spring1", "spring2")
OUTPUTS = ("link1", "link2")
# Canonical (GOBCF) state names, docs/theory.md §3.
Z_NAMES = ("z11", "z12", "z13", "z14", "z21", "z22", "z23", "z24")
STATE_NAMES = ("x1", "x1_dot", "x2", "x2_dot", "x3", "x3_dot", "x4", "x4_dot")


@dataclass(frozen=True)
class FlexArmParams:
    """The eight constants of eq. 25 (SI units)."""

    h1: float  # inverse inertia of link 2 about its pitch axis, (kg m²)⁻¹
    h2: float  # cos²x2 part of link 1's axis inertia, kg m²
    h3: float  # rotor 1 inertia, kg m²
    h4: float  # rotor 2 inertia, kg m²
    h5: float  # link 1 axis inertia with link 2 vertical, kg m²
    h6: float  # gravity torque on link 2 at x2 = 0, N m
    k1: float  # spring 1 stiffness, N m / rad
    k2: float  # spring 2 stiffness, N m / rad

    def scaled_h(self, s: float) -> "FlexArmParams":
        """out: the same set with every h multiplied by s (the paper's modelling error)."""
        return replace(self, **{f"h{i}": getattr(self, f"h{i}") * s for i in range(1, 7)})

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


# Paper section III.1, the values listed under eq. 25.
PAPER = FlexArmParams(h1=0.095, h2=22.058, h3=23.296, h4=70.656, h5=0.084, h6=291.106,
                      k1=29800.0, k2=14210.0)

# The paper's TDO gains (section III.2), L = 1 ms, α1 = α2 = 0.8. Subsystem 1 (link 1):
# K11..K14 as printed. Subsystem 2 (link 2): the paper prints K23 = +682100; with that sign
# the error dynamics are unstable (poles at +24.4 and +3.9), with −682100 they are −344,
# −249.5, −16.3±39.3j, −3.9 (docs/theory.md §4.4). We use the minus sign: a typesetting
# erratum, like the others in eq. 21.
TDO_L = 0.001
TDO_ALPHA = 0.8
TDO_K1 = np.array([-380.0, -57610.0, -5456737.0, -4862789.0])
TDO_K2 = np.array([-380.0, -14423.0, -682100.0, -486278.0])
TDO_K2_AS_PRINTED = np.array([-380.0, -14423.0, +682100.0, -486278.0])

# The paper's initial condition (section III.2): link 2 at π/2 with rotor 2 at 0.
PAPER_INITIAL_STATE = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])


def dynamics(x: np.ndarray, u: np.ndarray, p: FlexArmParams) -> np.ndarray:
    """in: x (…, 8), u (…, 2), p.  out: ẋ (…, 8) from eq. 25."""
    x1, v1, x2, v2, x3, v3, x4, v4 = np.moveaxis(np.asarray(x), -1, 0)
    u = np.asarray(u)
    M = p.h5 + p.h2 * np.cos(x2) ** 2
    S = np.sin(2 * x2)
    a1 = (-p.k1 * (x1 - x3) + p.h2 * S * v1 * v2) / M
    a2 = -p.h1 * (p.k2 * (x2 - x4) + p.h6 * np.cos(x2) + 0.5 * p.h2 * S * v1**2)
    a3 = (u[..., 0] + p.k1 * (x1 - x3)) / p.h3
    a4 = (u[..., 1] + p.k2 * (x2 - x4)) / p.h4
    return np.stack([v1, a1, v2, a2, v3, a3, v4, a4], axis=-1)


def mass_matrix(x2: float, p: FlexArmParams) -> np.ndarray:
    """in: link-2 angle.  out: 4×4 mass matrix in (x1, x2, x3, x4) order."""
    return np.diag([p.h5 + p.h2 * np.cos(x2) ** 2, 1.0 / p.h1, p.h3, p.h4])


def bias_minus_passive(x: np.ndarray, p: FlexArmParams) -> np.ndarray:
    """in: x (8,).  out: generalised forces c(x) in (x1, x2, x3, x4) order such that
    M ẍ = B u − c, i.e. MuJoCo's ``qfrc_bias − qfrc_passive``."""
    x1, v1, x2, v2, x3, _, x4, _ = x
    S = np.sin(2 * x2)
    s1 = p.k1 * (x1 - x3)
    s2 = p.k2 * (x2 - x4)
    return np.array([
        s1 - p.h2 * S * v1 * v2,
        s2 + p.h6 * np.cos(x2) + 0.5 * p.h2 * S * v1**2,
        -s1,
        -s2,
    ])


def static_rest_state(x2: float, p: FlexArmParams) -> np.ndarray:
    """out: the state at rest with link 2 at x2 and x4 at its static equilibrium
    (spring 2 carries the gravity torque: k2 (x2 − x4) = −h6 cos x2)."""
    x4 = x2 + p.h6 * np.cos(x2) / p.k2
    return np.array([0.0, 0.0, x2, 0.0, 0.0, 0.0, x4, 0.0])


def static_torque(x2: float, p: FlexArmParams) -> np.ndarray:
    """out: the motor torques that hold :func:`static_rest_state` (u2 carries gravity)."""
    return np.array([0.0, p.h6 * np.cos(x2)])


def identify(model: mujoco.MjModel) -> FlexArmParams:
    """in: a compiled flexarm MJCF.  out: its own h1..h6, k1, k2.

    Read from body masses and inertias (via forward kinematics at two link-2 angles),
    joint armatures and tendon stiffness — not from ``mj_fullM``, so that comparing with
    MuJoCo's mass matrix is an independent check.
    """
    data = mujoco.MjData(model)
    jl1, jl2 = (model.joint(n) for n in LINKS)
    jm1, jm2 = (model.joint(n) for n in MOTORS)
    b_link1, b_link2 = int(jl1.bodyid[0]), int(jl2.bodyid[0])
    b_rot1, b_rot2 = int(jm1.bodyid[0]), int(jm2.bodyid[0])

    def kin(x2: float) -> None:
        data.qpos[:] = 0.0
        data.qpos[jl2.qposadr[0]] = x2
        mujoco.mj_kinematics(model, data)

    link1_tree = subtree(model, b_link1)
    link2_tree = subtree(model, b_link2)
    m_axis = []
    for x2 in (0.0, np.pi / 2):
        kin(x2)
        j = int(jl1.id)
        m_axis.append(inertia_about_axis(model, data, link1_tree, data.xanchor[j], data.xaxis[j])
                      + float(model.dof_armature[jl1.dofadr[0]]))
    kin(0.0)
    j2 = int(jl2.id)
    J2 = inertia_about_axis(model, data, link2_tree, data.xanchor[j2], data.xaxis[j2]) + float(
        model.dof_armature[jl2.dofadr[0]])
    g = np.linalg.norm(model.opt.gravity)
    mom = first_moment(model, data, link2_tree, data.xanchor[j2])
    gdir = model.opt.gravity / g if g > 0 else np.array([0, 0, -1.0])
    h6 = float(g * np.linalg.norm(mom - (mom @ gdir) * gdir))  # horizontal lever at x2 = 0

    def rotor(jm, body: int) -> float:
        jid = int(jm.id)
        return float(model.dof_armature[jm.dofadr[0]]) + inertia_about_axis(
            model, data, subtree(model, body), data.xanchor[jid], data.xaxis[jid])

    k = []
    for name, (link, motor) in zip(SPRINGS, zip(LINKS, MOTORS, strict=True), strict=True):
        t = model.tendon(name)
        k.append(float(model.tendon_stiffness[t.id]))
        coefs = tendon_coefs(model, int(t.id))
        if coefs != {link: 1.0, motor: -1.0}:
            raise UserError(f"tendon {name}: expected a fixed tendon {link} - {motor}, "
                            f"got coefficients {coefs}")
    return FlexArmParams(h1=1.0 / J2, h2=m_axis[0] - m_axis[1], h3=rotor(jm1, b_rot1),
                         h4=rotor(jm2, b_rot2), h5=m_axis[1], h6=h6, k1=k[0], k2=k[1])


# --- The descriptor the loop reads (tdo_mj/parts/robots/robot.py) --------------------------------

def input_gain(p: FlexArmParams):
    """in: the controller's model (fields floats, or (B,) arrays for B lanes).  out: y (B, 2)
    ↦ b̄(y) (B, 2) = [k1/(h3 M(x2)), h1 k2/h4] — what IOLTDC divides by and the input-aware
    TDO multiplies u by (docs/theory.md §3, §6). Written into one reused buffer: copy to keep.
    The arithmetic is ``(k1/h3) / (h5 + (h2·c)·c)`` with ``c = cos x2`` for every lane
    count (one lane in Python floats, as fast as a scalar loop), so a batched lane equals
    its single run to the bit."""
    num, h5, h2 = p.k1 / p.h3, p.h5, p.h2
    b2 = p.h1 * p.k2 / p.h4
    out: dict[int, np.ndarray] = {}
    scalar = np.ndim(num) == 0
    one = np.zeros((1, 2))
    if scalar:
        one[0, 1] = b2

    def b(y: np.ndarray) -> np.ndarray:
        if scalar and len(y) == 1 and math.isfinite(y[0, 1]):
            c = math.cos(y[0, 1])
            one[0, 0] = num / (h5 + h2 * c * c)
            return one
        buf = out.get(len(y))
        if buf is None:
            buf = out[len(y)] = np.zeros((len(y), 2))
            buf[:, 1] = b2
        c = np.cos(y[:, 1])
        t = h2 * c
        t *= c
        t += h5
        np.divide(num, t, out=buf[:, 0])
        return buf

    return b


def _rest(y: np.ndarray, p: FlexArmParams) -> np.ndarray:
    x = static_rest_state(float(y[1]), p)
    x[0] = x[4] = y[0]
    return x


def _structure(x: np.ndarray, p: FlexArmParams) -> tuple[np.ndarray, np.ndarray]:
    return mass_matrix(x[2], p), bias_minus_passive(x, p)


def _random_states(n: int, rng: np.random.Generator) -> np.ndarray:
    """out: n states over angles ±π and rates ±5 rad/s, motors within 0.1 rad of links."""
    x = rng.uniform(-1, 1, (n, 8)) * np.array([np.pi, 5, np.pi, 5, 0, 5, 0, 5])
    x[:, 4] = x[:, 0] + rng.uniform(-0.1, 0.1, n)
    x[:, 6] = x[:, 2] + rng.uniform(-0.1, 0.1, n)
    return x


def _observability(p: FlexArmParams, seed: int) -> dict:
    return gobcf.transformability(p, n_samples=100, seed=seed)


def _robot():
    hardware = (Hardware("motor", "500 N m per motor (the MJCF's u_max, 1.7x the gravity torque "
                                  "h6), 4096-count link-side resolvers, noise 1/sqrt(12) count",
                         4096, (1.0, 1.0), "joint", NOISE_LSB),)  # assets/README.md

    def y4(x, u, p):  # true y⁽⁴⁾ = a(x) + b(x) u (docs/theory.md §3)
        a, b = gobcf.a_b(x, p)
        return a + b * u

    return Robot(
        name="flexarm", title="two-link flexible-joint arm (paper eq. 25)",
        links=LINKS, motors=MOTORS, actuators=ACTUATORS, outputs=OUTPUTS, z_names=Z_NAMES,
        state_names=STATE_NAMES, degrees=(4, 4), paper=PAPER, identify=identify,
        dynamics=dynamics, canonical=gobcf.v, canonical_inv=gobcf.v_inv, a_b=gobcf.a_b,
        highest_derivative=y4, input_gain=input_gain, scale=lambda p, s: p.scaled_h(s),
        rest_state=_rest, rest_torque=lambda y, p: static_torque(float(y[1]), p),
        initial_states={"paper": lambda p: PAPER_INITIAL_STATE.copy(),
                        "rest": lambda p: static_rest_state(np.pi / 2, p)},
        structure=_structure, random_states=_random_states,
        check_states=lambda p: {"paper": PAPER_INITIAL_STATE.copy(),
                                "rest": static_rest_state(0.0, p)},
        observability=_observability, decoupled_rotors=True, canonical_a_b=gobcf.v_a_b,
        paper_gains={"K": [TDO_K1.tolist(), TDO_K2.tolist()], "alpha": [TDO_ALPHA] * 2,
                     "L": TDO_L}, hardware=hardware)


ROBOT = _robot()
