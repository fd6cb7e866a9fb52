"""Single-link flexible-joint arm (Spong 1987): the benchmark of the flexible-joint
literature (Khalil, *Nonlinear Systems*; Marino & Tomei, *Nonlinear Control Design*).

    I q̈1 + m g l sin q1 + k (q1 − q2) = 0,      J q̈2 − k (q1 − q2) = u

State ``x = [q1, q̇1, q2, q̇2]`` (q1 link angle, 0 hanging down; q2 motor angle), output
``y = q1``, input ``u`` motor torque: SISO, relative degree 4. Canonical (observability)
form ``z = [y, ẏ, ÿ, y⁽³⁾] = v(x)``, explicit ``v⁻¹``, ``y⁽⁴⁾ = a(x) + b·u`` with the
constant ``b = k / (I J)``. All functions are pure and work on arrays with the state on the
last axis; parameter fields may be floats or (B,) arrays (one set per lane), and complex
input is allowed (the tests differentiate by complex step).
"""

from dataclasses import dataclass, fields, replace

import mujoco
import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.parts.robots.inertia import first_moment, inertia_about_axis, subtree, tendon_coefs
from tdo_mj.parts.robots.observability import jacobian as jac
from tdo_mj.parts.robots.observability import rank_test
from tdo_mj.parts.robots.robot import NOISE_LSB, Hardware, Robot

# Names in assets/flexjoint.xml — the only place that knows them.
LINKS = ("link",)
MOTORS = ("motor",)
ACTUATORS = ("u",)
SPRINGS = ("spring",)
OUTPUTS = ("link",)
Z_NAMES = ("z1", "z2", "z3", "z4")
STATE_NAMES = ("q1", "q1_dot", "q2", "q2_dot")


@dataclass(frozen=True)
class FlexJointParams:
    """The four constants of the equations (SI units)."""

    I: float  # link inertia about the joint axis, kg m²
    J: float  # motor (rotor) inertia about its axis, kg m²
    mgl: float  # gravity torque of the link held horizontal, m g l, N m
    k: float  # joint spring stiffness, N m / rad

    def scaled(self, s: float) -> "FlexJointParams":
        """out: the same set with I, J and mgl multiplied by s, k kept (the modelling error:
        every mass-proportional constant off by one factor, the spring known — as the
        arm's ``scaled_h`` scales every h and keeps k1, k2). b = k/(I J) becomes b/s²."""
        return replace(self, I=self.I * s, J=self.J * s, mgl=self.mgl * s)

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


# The benchmark set (assets/README.md) — chosen by us, NOT from the Lee & Chang paper (which
# has no single-link robot); named PAPER for uniformity with the other robots. A thin uniform
# aluminium rod of 0.5 kg and 0.3 m (I = m L²/3, m g l = m g L/2, g = 9.81), a gear-reduced
# rotor (J = N² J_r = 50² · 4e-6), and k chosen for a fastest mode sqrt(k/I + k/J) = 500 rad/s.
PAPER = FlexJointParams(I=0.015, J=0.01, mgl=0.73575, k=1500.0)

# The angle the "rest" start holds the link at: horizontal, where the spring carries the
# whole gravity torque m g l (the largest static load; the arm's "rest" likewise holds link 2
# horizontal).
REST_ANGLE = np.pi / 2


def dynamics(x: np.ndarray, u: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: x (…, 4), u (…, 1), p.  out: ẋ (…, 4) from the equations of motion."""
    q1, w1, q2, w2 = np.moveaxis(np.asarray(x), -1, 0)
    u = np.asarray(u)
    s = p.k * (q1 - q2)
    a1 = -(p.mgl * np.sin(q1) + s) / p.I
    a2 = (u[..., 0] + s) / p.J
    return np.stack([w1, a1, w2, a2], axis=-1)


def mass_matrix(q1: np.ndarray | float, p: FlexJointParams) -> np.ndarray:
    """in: link angle (…) (M does not depend on it).  out: M (…, 2, 2) = diag(I, J) in
    (link, motor) order — rotor and link are separate bodies on the world: no coupling."""
    shape = np.broadcast_shapes(np.shape(q1), np.shape(p.I), np.shape(p.J))
    M = np.zeros((*shape, 2, 2))
    M[..., 0, 0] = p.I
    M[..., 1, 1] = p.J
    return M


def bias_minus_passive(x: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: x (…, 4).  out: generalised forces c (…, 2) in (link, motor) order such that
    M ẍ = B u − c, i.e. MuJoCo's ``qfrc_bias − qfrc_passive``: gravity m g l sin q1 on the
    link (bias), the spring ±k (q1 − q2) (passive). No Coriolis terms."""
    q1, _, q2, _ = np.moveaxis(np.asarray(x), -1, 0)
    s = p.k * (q1 - q2)
    return np.stack([p.mgl * np.sin(q1) + s, -s], axis=-1)


def _z3(q1, q2, p):
    """ÿ = q̈1 = −(m g l sin q1 + k (q1 − q2)) / I."""
    return -(p.mgl * np.sin(q1) + p.k * (q1 - q2)) / p.I


def v(x: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: x (…, 4).  out: z (…, 4) = v(x) = [y, ẏ, ÿ, y⁽³⁾]:

        z1 = q1,  z2 = q̇1,  z3 = −(m g l sin q1 + k (q1 − q2)) / I,
        z4 = −(m g l cos q1 · q̇1 + k (q̇1 − q̇2)) / I.
    """
    q1, w1, q2, w2 = np.moveaxis(np.asarray(x), -1, 0)
    z4 = -(p.mgl * np.cos(q1) * w1 + p.k * (w1 - w2)) / p.I
    return np.stack([q1, w1, _z3(q1, q2, p), z4], axis=-1)


def v_inv(z: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: z (…, 4).  out: x (…, 4) = v⁻¹(z), solving z3, z4 for the motor side:

        q1 = z1,  q̇1 = z2,  q2 = z1 + (I z3 + m g l sin z1) / k,
        q̇2 = z2 + (I z4 + m g l cos z1 · z2) / k.
    """
    z1, z2, z3, z4 = np.moveaxis(np.asarray(z), -1, 0)
    q2 = z1 + (p.I * z3 + p.mgl * np.sin(z1)) / p.k
    w2 = z2 + (p.I * z4 + p.mgl * np.cos(z1) * z2) / p.k
    return np.stack([z1, z2, q2, w2], axis=-1)


def a_b(x: np.ndarray, p: FlexJointParams) -> tuple[np.ndarray, np.ndarray]:
    """in: x (…, 4).  out: a (…, 1), b (…, 1) with ``y⁽⁴⁾ = a + b u``.

    Differentiating z4 along the dynamics (ż3 = z4, q̈2 = (u + k (q1 − q2)) / J):

        y⁽⁴⁾ = (m g l / I) sin q1 · q̇1² − ((m g l cos q1 + k) / I) z3
               + (k² / (I J)) (q1 − q2) + (k / (I J)) u,

    so a is everything but the last term and b = k / (I J), constant (checked against
    complex-step derivatives of v in the tests)."""
    q1, w1, q2, _ = np.moveaxis(np.asarray(x), -1, 0)
    z3 = _z3(q1, q2, p)
    a = (p.mgl * np.sin(q1) * w1**2 - (p.mgl * np.cos(q1) + p.k) * z3) / p.I \
        + (p.k * p.k / (p.I * p.J)) * (q1 - q2)
    b = np.broadcast_to(p.k / (p.I * p.J), np.shape(a))
    return a[..., None], b[..., None]


def static_rest_state(q1: np.ndarray | float, p: FlexJointParams) -> np.ndarray:
    """in: link angle (…).  out: x (…, 4) at rest with the link at q1 and the motor where the
    spring holds gravity: k (q2 − q1) = m g l sin q1."""
    q1 = np.asarray(q1, float)
    q2 = q1 + p.mgl * np.sin(q1) / p.k
    zero = np.zeros(np.shape(q2))
    return np.stack([q1 + zero, zero, q2, zero], axis=-1)


def static_torque(q1: np.ndarray | float, p: FlexJointParams) -> np.ndarray:
    """in: link angle (…).  out: u (…, 1) that holds :func:`static_rest_state`: m g l sin q1."""
    return np.asarray(p.mgl * np.sin(np.asarray(q1, float)))[..., None]


def identify(model: mujoco.MjModel) -> FlexJointParams:
    """in: a compiled flexjoint MJCF.  out: its own I, J, m g l, k.

    Read from body masses and inertias (forward kinematics at q = 0), joint armatures and
    the tendon stiffness — not from ``mj_fullM``, so that comparing with MuJoCo's mass
    matrix is an independent check. Raises UserError when the MJCF is not of the modelled
    form (link not hanging along gravity at q1 = 0, gravity torque on the rotor, a spring
    that is not ``link − motor``).
    """
    data = mujoco.MjData(model)
    jl, jm = model.joint(LINKS[0]), model.joint(MOTORS[0])
    b_link, b_rot = int(jl.bodyid[0]), int(jm.bodyid[0])
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    il, im = int(jl.id), int(jm.id)
    link_tree, rotor_tree = subtree(model, b_link), subtree(model, b_rot)
    if set(link_tree) & set(rotor_tree):
        raise UserError("flexjoint: link and rotor must be separate bodies (no coupling)")
    I = inertia_about_axis(model, data, link_tree, data.xanchor[il], data.xaxis[il]) + float(
        model.dof_armature[jl.dofadr[0]])
    J = inertia_about_axis(model, data, rotor_tree, data.xanchor[im], data.xaxis[im]) + float(
        model.dof_armature[jm.dofadr[0]])

    def perp(vec: np.ndarray, axis: np.ndarray) -> np.ndarray:
        return vec - (vec @ axis) * axis

    g_perp = perp(np.asarray(model.opt.gravity, float), data.xaxis[il])
    mom = perp(first_moment(model, data, link_tree, data.xanchor[il]), data.xaxis[il])
    mgl = float(np.linalg.norm(g_perp) * np.linalg.norm(mom))
    if mgl > 0 and mom @ g_perp < (1 - 1e-12) * mgl:
        raise UserError("flexjoint: at q1 = 0 the link's centre of mass must hang straight "
                        "down (along gravity), so that its torque is m g l sin q1")
    rot_mom = perp(first_moment(model, data, rotor_tree, data.xanchor[im]), data.xaxis[im])
    if np.linalg.norm(rot_mom) * np.linalg.norm(g_perp) > 1e-12 * max(mgl, 1.0):
        raise UserError("flexjoint: the rotor's centre of mass must lie on its axis")
    t = model.tendon(SPRINGS[0])
    coefs = tendon_coefs(model, int(t.id))
    if coefs != {LINKS[0]: 1.0, MOTORS[0]: -1.0}:
        raise UserError(f"tendon {SPRINGS[0]}: expected a fixed tendon {LINKS[0]} - "
                        f"{MOTORS[0]}, got coefficients {coefs}")
    return FlexJointParams(I=I, J=J, mgl=mgl, k=float(model.tendon_stiffness[t.id]))


# --- The descriptor the loop reads (tdo_mj/parts/robots/robot.py) --------------------------------

def input_gain(p: FlexJointParams):
    """in: the controller's model (fields floats, or (B,) arrays for B lanes).  out: y (B, 1)
    ↦ b̄ (B, 1) = k / (I J), constant (what IOLTDC divides by and the input-aware TDO
    multiplies u by). Written into one reused buffer per lane count: copy to keep."""
    b = np.asarray(p.k / (p.I * p.J), float)
    out: dict[int, np.ndarray] = {}

    def gain(y: np.ndarray) -> np.ndarray:
        buf = out.get(len(y))
        if buf is None:
            buf = out[len(y)] = np.empty((len(y), 1))
        buf[:, 0] = b
        return buf

    return gain


def highest_derivative(x: np.ndarray, u: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: x (…, 4), u (…, 1).  out: the true y⁽⁴⁾ (…, 1) = a(x) + b u."""
    a, b = a_b(x, p)
    return a + b * np.asarray(u)


def _structure(x: np.ndarray, p: FlexJointParams) -> tuple[np.ndarray, np.ndarray]:
    return mass_matrix(x[..., 0], p), bias_minus_passive(x, p)


def _random_states(n: int, rng: np.random.Generator) -> np.ndarray:
    """out: n states over angles ±π and rates ±5 rad/s, the motor within 1e-3 rad of the link
    (spring torque up to 1.5 N m, twice m g l, so gravity weighs in the comparison)."""
    x = rng.uniform(-1, 1, (n, 4)) * np.array([np.pi, 5, 0, 5])
    x[:, 2] = x[:, 0] + rng.uniform(-1e-3, 1e-3, n)
    return x


def jacobian(x: np.ndarray, p: FlexJointParams) -> np.ndarray:
    """in: x (4,).  out: ∂v/∂x (4×4), exact to round-off by complex step (the observability
    matrix; analytically lower triangular with diagonal 1, 1, k/I, k/I)."""
    return jac(v, x, p)


def observability(p: FlexJointParams, seed: int = 0, n_samples: int = 100) -> dict:
    """in: parameters, a seed.  out: ``{"samples", "min_rank", "max_condition", "need"}``
    (:func:`tdo_mj.parts.robots.observability.rank_test` over angles ±π, rates ±3 rad/s)."""
    return rank_test(v, p, np.array([np.pi, 3, np.pi, 3]), n_samples, seed)


def _robot():
    hardware = (Hardware("motor", "1.5 N m (the MJCF's u_max, 2x the gravity torque m g l), a "
                                  "4096-count link-side resolver, noise 1/sqrt(12) count",
                         4096, (1.0,), "joint", NOISE_LSB),)  # assets/README.md

    return Robot(
        name="flexjoint", title="single-link flexible-joint arm (Spong 1987 benchmark)",
        links=LINKS, motors=MOTORS, actuators=ACTUATORS, outputs=OUTPUTS, z_names=Z_NAMES,
        state_names=STATE_NAMES, degrees=(4,), paper=PAPER, identify=identify,
        dynamics=dynamics, canonical=v, canonical_inv=v_inv, a_b=a_b,
        highest_derivative=highest_derivative, input_gain=input_gain,
        scale=lambda p, s: p.scaled(s),
        rest_state=lambda y, p: static_rest_state(float(np.asarray(y).reshape(-1)[0]), p),
        rest_torque=lambda y, p: static_torque(float(np.asarray(y).reshape(-1)[0]), p),
        initial_states={"rest": lambda p: static_rest_state(REST_ANGLE, p)},
        structure=_structure, random_states=_random_states,
        check_states=lambda p: {"hanging": static_rest_state(0.0, p),
                                "horizontal": static_rest_state(REST_ANGLE, p)},
        observability=observability, decoupled_rotors=True, hardware=hardware,
        input_gain_constant=True)


ROBOT = _robot()
