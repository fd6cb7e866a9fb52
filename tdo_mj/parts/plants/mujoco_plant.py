"""The MuJoCo backend: an MJCF behind the :class:`~tdo_mj.parts.plants.base.SinglePlant` contract.

Names are resolved once, here; nothing outside this module indexes ``qpos`` by number.
"""

from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.parts.robots import ROBOTS


def load_model(path: str | Path) -> mujoco.MjModel:
    """in: an MJCF path.  out: the compiled model.
    Raises UserError (one line naming the file and MuJoCo's reason) when it cannot."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: no such model file")
    try:
        ElementTree.parse(p)
    except ElementTree.ParseError as e:
        raise UserError(f"{p}: not XML ({e})") from None
    try:
        return mujoco.MjModel.from_xml_path(str(p))
    except ValueError as e:
        reason = " ".join(str(e).split())
        raise UserError(f"{p}: MuJoCo rejected the model: {reason}") from None


def custom_text(model: mujoco.MjModel, name: str) -> str | None:
    """out: the MJCF ``<custom><text name=…>`` value, or None."""
    for i in range(model.ntext):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) == name:
            adr, size = int(model.text_adr[i]), int(model.text_size[i])
            return bytes(model.text_data[adr:adr + size]).split(b"\0")[0].decode()
    return None


def custom_numeric(model: mujoco.MjModel, name: str) -> np.ndarray | None:
    """out: the MJCF ``<custom><numeric name=…>`` values, or None."""
    for i in range(model.nnumeric):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) == name:
            adr, size = int(model.numeric_adr[i]), int(model.numeric_size[i])
            return np.array(model.numeric_data[adr:adr + size], dtype=float)
    return None


# MuJoCo's warnings after which a step did not do what it was asked (src/engine/
# engine_forward.c): a position, velocity or acceleration beyond mjMAXVAL (1e10) or not finite
# resets the simulation (mj_checkPos/Vel/Acc: qpos0, time 0, zero controls); a control beyond
# it makes every control of that step zero (mj_fwdActuation). Each raises its counter in
# ``d->warning`` (after the reset, so the count survives it); the codes are contiguous.
_W = mujoco.mjtWarning
BREAKDOWNS = {
    int(_W.mjWARN_BADQPOS): ("a position", "dof", "it reset the simulation"),
    int(_W.mjWARN_BADQVEL): ("a velocity", "dof", "it reset the simulation"),
    int(_W.mjWARN_BADQACC): ("an acceleration", "dof", "it reset the simulation"),
    int(_W.mjWARN_BADCTRL): ("a control", "actuator", "it applied zero torque instead"),
}
BAD = slice(min(BREAKDOWNS), max(BREAKDOWNS) + 1)
assert BAD.stop - BAD.start == len(BREAKDOWNS)


def breakdown_reason(number: np.ndarray, lastinfo: np.ndarray) -> str:
    """in: one simulation's warning counters and last infos (mjNWARNING,).  out: why its
    last step did not happen as asked, naming the first of MuJoCo's warnings raised, e.g.
    "MuJoCo BADCTRL (a control beyond 1e10 or not finite, actuator 0): it applied zero
    torque instead"."""
    for code, (what, where, did) in BREAKDOWNS.items():
        if number[code] > 0:
            name = _W(code).name.removeprefix("mjWARN_")
            return (f"MuJoCo {name} ({what} beyond 1e10 or not finite, {where} "
                    f"{int(lastinfo[code])}): {did}")
    return "MuJoCo's physics broke down"


def model_kind(model: mujoco.MjModel, where: str = "model") -> str:
    """out: which robot the MJCF declares (``<text name="tdo_mj.kind">``)."""
    kind = custom_text(model, "tdo_mj.kind")
    if kind not in ROBOTS:
        raise UserError(f"{where}: expected <custom><text name=\"tdo_mj.kind\" "
                        f"data=\"{'|'.join(ROBOTS)}\"/>, got {kind!r}")
    return kind


class MujocoPlant:
    """in: motor torques u  out: state x (paper order), link/motor angles and rates.

    Wraps one ``MjModel``/``MjData``; ``step(n)`` advances n physics steps of the model's
    own integrator and time step with the torque held (zero-order hold).
    """

    def __init__(self, model: mujoco.MjModel | str | Path, physics_dt: float | None = None):
        self.model = model if isinstance(model, mujoco.MjModel) else load_model(model)
        if physics_dt is not None:
            self.model.opt.timestep = physics_dt
        self.data = mujoco.MjData(self.model)
        self.kind = model_kind(self.model)
        robot = ROBOTS[self.kind]
        self.robot = robot
        m = self.model
        self._links = robot.links
        self._motors = robot.motors
        joints = [*robot.links, *robot.motors]
        self._qadr = np.array([m.joint(n).qposadr[0] for n in joints], dtype=np.intp)
        self._vadr = np.array([m.joint(n).dofadr[0] for n in joints], dtype=np.intp)
        self._act = np.array([m.actuator(n).id for n in robot.actuators], dtype=np.intp)
        self._nl = len(robot.links)
        self.n_inputs = len(robot.actuators)
        self.n_state = 2 * len(joints)
        self.physics_dt = float(m.opt.timestep)
        self._buf = np.empty(len(joints))
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._bad = self.data.warning.number[BAD]  # a live view of the breakdown counters

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, x0: np.ndarray) -> None:
        """in: x0 in the paper's order.  Sets qpos/qvel, zero torque, time 0."""
        mujoco.mj_resetData(self.model, self.data)
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n_state,):
            raise ValueError(f"initial state: expected {self.n_state} values, got {x0.shape}")
        self.data.qpos[self._qadr] = x0[0::2]
        self.data.qvel[self._vadr] = x0[1::2]
        mujoco.mj_forward(self.model, self.data)

    def set_torque(self, u: np.ndarray) -> None:
        self._ctrl[self._act] = u

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, n)

    def state(self, out: np.ndarray | None = None) -> np.ndarray:
        out = np.empty(self.n_state) if out is None else out
        self._qpos.take(self._qadr, out=self._buf)
        out[0::2] = self._buf
        self._qvel.take(self._vadr, out=self._buf)
        out[1::2] = self._buf
        return out

    def link_angles(self) -> np.ndarray:
        return self.data.qpos[self._qadr[: self._nl]]

    def link_rates(self) -> np.ndarray:
        return self.data.qvel[self._vadr[: self._nl]]

    def motor_angles(self) -> np.ndarray:
        return self.data.qpos[self._qadr[self._nl:]]

    def motor_rates(self) -> np.ndarray:
        return self.data.qvel[self._vadr[self._nl:]]

    def joint_order(self) -> list[str]:
        """out: the link then motor joint names, the order of M from :meth:`mass_matrix`."""
        return [*self._links, *self._motors]

    def mass_matrix(self) -> np.ndarray:
        """out: MuJoCo's dense mass matrix (``mj_fullM``) in :meth:`joint_order`."""
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[np.ix_(self._vadr, self._vadr)]

    def generalized_forces(self) -> np.ndarray:
        """out: ``qfrc_bias − qfrc_passive`` in :meth:`joint_order` (M q̈ = τ − this)."""
        return (self.data.qfrc_bias - self.data.qfrc_passive)[self._vadr]

    def set_friction(self, coulomb: np.ndarray | None = None,
                     viscous: np.ndarray | None = None) -> None:
        """in: per-link Coulomb friction (N m, MuJoCo ``frictionloss``) and viscous damping
        (N m s/rad) on the link joints. Both are off in the shipped MJCFs; a scenario adds
        them as unmodelled friction."""
        dofs = self._vadr[: self._nl]
        if coulomb is not None:
            self.model.dof_frictionloss[dofs] = coulomb
        if viscous is not None:
            self.model.dof_damping[dofs] = viscous

    def unstable(self) -> bool:
        """out: True once a step did not do what it was asked since the last reset: MuJoCo
        reset the data (a bad position, velocity or acceleration — silently, so a finite
        state alone does not prove a sane run) or zeroed the controls (a bad control):
        :data:`BREAKDOWNS`. One count of four counters, cheap enough for every tick; why:
        :meth:`breakdown`, every warning: :meth:`warnings`."""
        return bool(np.count_nonzero(self._bad))

    def breakdown(self) -> str:
        """out: why the physics did not do what it was asked (:func:`breakdown_reason`)."""
        w = self.data.warning
        return breakdown_reason(w.number, w.lastinfo)

    def body_poses(self, X: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray]:
        """in: states (m, n_state) in the paper's order.  out: (body names, world positions
        (m, nbody, 3), world quaternions (m, nbody, 4) as w, x, y, z) from forward
        kinematics. Uses this plant's MjData: call it on a plant kept for drawing only."""
        m, d = self.model, self.data
        names = [m.body(i).name for i in range(1, m.nbody)]
        X = np.atleast_2d(X)
        pos = np.empty((len(X), m.nbody - 1, 3))
        quat = np.empty((len(X), m.nbody - 1, 4))
        for i, x in enumerate(X):
            d.qpos[self._qadr] = np.where(np.isfinite(x[0::2]), x[0::2], 0.0)
            mujoco.mj_kinematics(m, d)
            pos[i] = d.xpos[1:]
            quat[i] = d.xquat[1:]
        return names, pos, quat

    def warnings(self) -> dict[str, int]:
        """out: MuJoCo warnings raised so far, by name (empty when none)."""
        return {mujoco.mjtWarning(i).name: int(w.number)
                for i, w in enumerate(self.data.warning) if w.number > 0}
