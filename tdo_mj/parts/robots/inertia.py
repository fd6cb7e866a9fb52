"""Rigid-body inertia and tendons read from a compiled MuJoCo model (independent of
``mj_fullM``)."""

import mujoco
import numpy as np


def subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """in: a body id.  out: the ids of that body and all its descendants."""
    return [b for b in range(model.nbody) if _is_descendant(model, b, root)]


def _is_descendant(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b != 0:
        if b == root:
            return True
        b = int(model.body_parentid[b])
    return root == 0


def inertia_about_axis(
    model: mujoco.MjModel, data: mujoco.MjData, bodies: list[int], point: np.ndarray,
    axis: np.ndarray,
) -> float:
    """in: bodies, a world point and unit axis (after ``mj_kinematics``).
    out: Σ aᵀ (R I Rᵀ + m(|d|² 1 − d dᵀ)) a — the bodies' moment of inertia about that line."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    total = 0.0
    for b in bodies:
        R = data.ximat[b].reshape(3, 3)
        Ic = R @ np.diag(model.body_inertia[b]) @ R.T
        d = data.xipos[b] - point
        m = model.body_mass[b]
        total += a @ Ic @ a + m * (d @ d - (a @ d) ** 2)
    return float(total)


def first_moment(model: mujoco.MjModel, data: mujoco.MjData, bodies: list[int],
                 point: np.ndarray) -> np.ndarray:
    """in: bodies and a world point.  out: Σ m (c − point), the bodies' first mass moment."""
    return sum((model.body_mass[b] * (data.xipos[b] - point) for b in bodies), np.zeros(3))


def tendon_coefs(model: mujoco.MjModel, tid: int) -> dict[str, float]:
    """in: a fixed tendon's id.  out: {joint name: coefficient} of its terms."""
    adr, num = int(model.tendon_adr[tid]), int(model.tendon_num[tid])
    return {model.joint(int(model.wrap_objid[w])).name: float(model.wrap_prm[w])
            for w in range(adr, adr + num)}
