"""The robot's drawable shapes, read from the MJCF's geoms (for the 3D views of both
recordings)."""

from dataclasses import dataclass

import mujoco
import numpy as np

_TYPES = {int(mujoco.mjtGeom.mjGEOM_PLANE): "plane", int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
          int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
          int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
          int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder", int(mujoco.mjtGeom.mjGEOM_BOX): "box"}


@dataclass
class Shape:
    """One geom in its body's frame. ``half`` is the half-extent along x, y, z (a cylinder
    or capsule lies along z; a capsule's half-length excludes its caps)."""

    name: str
    body: str  # "world" for static scenery
    kind: str  # box | sphere | ellipsoid | cylinder | capsule | plane
    half: np.ndarray  # (3,)
    radius: float
    pos: np.ndarray  # (3,) in the body frame
    quat: np.ndarray  # (4,) w, x, y, z
    rgba: np.ndarray  # (4,) in [0, 1]


def shapes(model: mujoco.MjModel) -> list[Shape]:
    """in: a compiled model.  out: its drawable geoms (meshes, heightfields skipped)."""
    out = []
    for g in range(model.ngeom):
        kind = _TYPES.get(int(model.geom_type[g]))
        if kind is None:
            continue
        s = model.geom_size[g]
        r = float(s[0])
        half = {"box": s.copy(), "ellipsoid": s.copy(), "sphere": np.full(3, r),
                "cylinder": np.array([r, r, s[1]]), "capsule": np.array([r, r, s[1]]),
                "plane": np.array([s[0], s[1], 0.002])}[kind]
        b = int(model.geom_bodyid[g])
        out.append(Shape(model.geom(g).name or f"geom{g}",
                         "world" if b == 0 else model.body(b).name, kind, np.asarray(half, float),
                         r, model.geom_pos[g].copy(), model.geom_quat[g].copy(),
                         model.geom_rgba[g].copy()))
    return out
