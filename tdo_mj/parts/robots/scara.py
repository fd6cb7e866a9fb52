"""Horizontal two-link SCARA of the paper's section IV (docs/theory.md §7).

State ``x = [q1, q̇1, q2, q̇2]`` (joint angles), output ``y = [q1, q2]``, input
``u = [u1, u2]`` motor torques, amplified by the harmonic drives: joint torque ``N u``.
No gravity acts on the vertical joint axes.
"""

from dataclasses import dataclass, fields, replace
from functools import lru_cache

import mujoco
import numpy as np

from tdo_mj.parts.robots.inertia import first_moment, inertia_about_axis, subtree
from tdo_mj.parts.robots.robot import NOISE_LSB, Hardware, Robot, lane_params

# Names in assets/scara.xml.
LINKS = ("joint1", "joint2")
MOTORS: tuple[str, ...] = ()
ACTUATORS = ("motor1", "motor2")
OUTPUTS = ("joint1", "joint2")
STATE_NAMES = ("q1", "q1_dot", "q2", "q2_dot")


@dataclass(frozen=True)
class ScaraParams:
    """Link data of section IV plus the drive (gear ratio, rotor inertia)."""

    l1: float = 0.35  # link 1 length, m (paper)
    l2: float = 0.20  # link 2 length, m (paper)
    m1: float = 11.17  # kg (paper)
    m2: float = 6.82  # kg (paper)
    I1: float = 1.03  # kg m² about the centre of mass (paper)
    I2: float = 0.224  # kg m² about the centre of mass (paper)
    lc1: float = 0.30  # joint-to-centre-of-mass distance, m (paper "L1")
    lc2: float = 0.28  # m (paper "L2")
    N1: float = 100.0  # harmonic drive ratio (paper)
    N2: float = 80.0  # (paper)
    Jr1: float = 3.0e-5  # rotor inertia, kg m² — not in the paper: assets/README.md
    Jr2: float = 1.0e-5  # kg m² — not in the paper: assets/README.md

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def coefficients(self) -> "ScaraCoefficients":
        """out: the mass-matrix coefficients (what the dynamics depend on)."""
        return ScaraCoefficients(
            p1=self.I1 + self.m1 * self.lc1**2 + self.I2
            + self.m2 * (self.l1**2 + self.lc2**2) + self.N1**2 * self.Jr1,
            p2=self.m2 * self.l1 * self.lc2,
            p3=self.I2 + self.m2 * self.lc2**2,
            p4=self.I2 + self.m2 * self.lc2**2 + self.N2**2 * self.Jr2,
            N1=self.N1, N2=self.N2,
        )


@dataclass(frozen=True)
class ScaraCoefficients:
    """``M = [[p1 + 2 p2 cos q2, p3 + p2 cos q2], [p3 + p2 cos q2, p4]]``, joint torque N u."""

    p1: float
    p2: float
    p3: float
    p4: float
    N1: float
    N2: float

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def scaled(self, s: float) -> "ScaraCoefficients":
        """out: every inertia coefficient times s (a modelling error); gears unchanged."""
        return replace(self, p1=self.p1 * s, p2=self.p2 * s, p3=self.p3 * s, p4=self.p4 * s)


PAPER = ScaraParams()


def mass_matrix(q2: np.ndarray | float, c: ScaraCoefficients) -> np.ndarray:
    """in: q2 (…), coefficients.  out: M (…, 2, 2), the textbook two-link expression."""
    cq = np.cos(q2)
    m11 = c.p1 + 2 * c.p2 * cq
    m12 = c.p3 + c.p2 * cq
    m22 = np.broadcast_to(c.p4, np.shape(cq))
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def coriolis(x: np.ndarray, c: ScaraCoefficients) -> np.ndarray:
    """in: x (…, 4).  out: Coriolis/centrifugal forces (…, 2), so M q̈ + c = N u."""
    _, v1, q2, v2 = np.moveaxis(np.asarray(x), -1, 0)
    hs = c.p2 * np.sin(q2)
    return np.stack([-hs * (2 * v1 * v2 + v2**2), hs * v1**2], -1)


def dynamics(x: np.ndarray, u: np.ndarray, c: ScaraCoefficients) -> np.ndarray:
    """in: x (…, 4), u (…, 2) motor torques.  out: ẋ (…, 4)."""
    x = np.asarray(x)
    tau = np.asarray(u) * np.stack([c.N1, c.N2], -1) - coriolis(x, c)  # per lane when stacked
    qdd = np.linalg.solve(mass_matrix(x[..., 2], c), tau[..., None])[..., 0]
    return np.stack([x[..., 1], qdd[..., 0], x[..., 3], qdd[..., 1]], -1)


def identify(model: mujoco.MjModel) -> ScaraCoefficients:
    """in: a compiled SCARA MJCF.  out: its mass-matrix coefficients and gears, read from
    body inertias (forward kinematics at q = 0 and q2 = π/2), armatures and actuator gears."""
    data = mujoco.MjData(model)
    j1, j2 = (model.joint(n) for n in LINKS)
    b1, b2 = int(j1.bodyid[0]), int(j2.bodyid[0])
    tree1, tree2 = subtree(model, b1), subtree(model, b2)
    arm1 = float(model.dof_armature[j1.dofadr[0]])
    arm2 = float(model.dof_armature[j2.dofadr[0]])
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    i1, i2 = int(j1.id), int(j2.id)
    m11_0 = inertia_about_axis(model, data, tree1, data.xanchor[i1], data.xaxis[i1]) + arm1
    p3 = inertia_about_axis(model, data, tree2, data.xanchor[i2], data.xaxis[i2])
    # p2 = m2 l1 lc2: link 2's first moment about its joint, dotted with link 1's vector.
    mom2 = first_moment(model, data, tree2, data.xanchor[i2])
    l1_vec = data.xanchor[i2] - data.xanchor[i1]
    a = data.xaxis[i1]
    l1_vec = l1_vec - (l1_vec @ a) * a
    mom2 = mom2 - (mom2 @ a) * a
    p2 = float(l1_vec @ mom2)
    gear = [float(model.actuator(n).gear[0]) for n in ACTUATORS]
    return ScaraCoefficients(p1=m11_0 - 2 * p2, p2=p2, p3=p3, p4=p3 + arm2, N1=gear[0],
                             N2=gear[1])


# --- The descriptor the loop reads (tdo_mj/parts/robots/robot.py) --------------------------------

@lru_cache(maxsize=16)
def tdc_mbar(coeffs: ScaraCoefficients) -> tuple[np.ndarray, float]:
    """out: (M̄, worst ρ) — the constant diagonal M̄ = s·diag(p1, p4) of TDC, s chosen to
    minimise the worst spectral radius of I − M̄ M⁻¹(q2) over q2 (the time-delay-estimation
    loop gain; TDC needs it < 1; docs/theory.md §7). s = 1 gives 1.79 on the paper's SCARA
    — the coupling M12 makes the full diagonal unstable — the chosen s ≈ 0.6 gives 0.70."""
    q2 = np.linspace(-np.pi, np.pi, 73)
    Minv = np.linalg.inv(mass_matrix(q2, coeffs))
    best = (np.inf, 1.0)
    for s in np.linspace(0.05, 1.5, 146):
        Mb = s * np.diag([coeffs.p1, coeffs.p4])
        rho = np.abs(np.linalg.eigvals(np.eye(2) - Mb @ Minv)).max()
        best = min(best, (float(rho), float(s)))
    return best[1] * np.diag([coeffs.p1, coeffs.p4]), best[0]


def input_gain(c: ScaraCoefficients):
    """in: the controller's model (floats, or (B,) arrays for B lanes).  out: y (B, 2) ↦
    b̄ = N / diag(M̄) (B, 2), constant (see :func:`tdc_mbar`)."""
    B = np.atleast_1d(np.asarray(c.p1)).shape[0]
    lanes = [lane_params(c, i) for i in range(B)] if np.ndim(c.p1) else [c]
    b = np.array([[ci.N1 / tdc_mbar(ci)[0][0, 0], ci.N2 / tdc_mbar(ci)[0][1, 1]]
                  for ci in lanes])
    return lambda y: b


def _structure(x: np.ndarray, c: ScaraCoefficients) -> tuple[np.ndarray, np.ndarray]:
    return mass_matrix(x[2], c), coriolis(x, c)


def _robot():
    hardware = (Hardware("motor", "3 / 2 N m motor torque (the MJCF's u_max: peak torque of "
                                  "200-400 W AC servos), 4096-count motor-side resolvers "
                                  "through the 100 / 80 harmonic drives, noise 1/sqrt(12) "
                                  "count",
                         4096, (100.0, 80.0), "motor", NOISE_LSB),)  # assets/README.md

    def ident(x, c):
        return np.asarray(x)

    return Robot(
        name="scara", title="two-link SCARA (paper section IV)",
        links=LINKS, motors=MOTORS, actuators=ACTUATORS, outputs=OUTPUTS,
        z_names=("q1", "q1_dot", "q2", "q2_dot"), state_names=STATE_NAMES, degrees=(2, 2),
        paper=PAPER.coefficients(), identify=identify, dynamics=dynamics, canonical=ident,
        canonical_inv=ident,
        a_b=None,  # the SCARA's inputs couple through M⁻¹: no a(x) + b·u with b diagonal
        highest_derivative=lambda x, u, c: dynamics(x, u, c)[..., [1, 3]],
        input_gain=input_gain, scale=lambda c, s: c.scaled(s),
        rest_state=lambda y, c: np.array([y[0], 0.0, y[1], 0.0]),
        rest_torque=lambda y, c: np.zeros(2),
        initial_states={"rest": lambda c: np.zeros(4)},
        structure=_structure,
        random_states=lambda n, rng: rng.uniform(-1, 1, (n, 4)) * np.array([np.pi, 5, np.pi, 5]),
        check_states=lambda c: {"rest": np.zeros(4), "moving": np.array([0.2, 1.0, -0.4, -1.5])},
        hardware=hardware, input_gain_constant=True)


ROBOT = _robot()
