"""Plants behind the lane-shaped loop contract (:class:`tdo_mj.parts.contracts.Plant`).

* :class:`One` — any single plant (:class:`MujocoPlant`, :class:`AnalyticPlant`) as one
  lane: the single run's path, exactly the calls a hand-written loop would make.
* :class:`MujocoBatch` — B MuJoCo simulations of one model stepped by
  ``mujoco.batch.Batch`` (multi-threaded, bit-identical to serial ``mj_step``).
* :class:`AnalyticLanes` — B analytic plants integrated together (classical RK4 on
  (B, nx) arrays, element-wise, so each lane equals its single run).
"""

import mujoco
import mujoco.batch
import numpy as np

from tdo_mj.parts.plants.analytic import BROKE_ANALYTIC
from tdo_mj.parts.plants.mujoco_plant import BAD, MujocoPlant, breakdown_reason
from tdo_mj.parts.plants.variational import period_map
from tdo_mj.parts.robots.robot import Params, Robot


class One:
    """in: a single plant (reset/state/set_torque/step/unstable/breakdown on 1-D arrays).
    out: the same plant as one lane."""

    lanes = 1

    def __init__(self, plant):
        self.plant = plant
        self.n_state = plant.n_state
        self.physics_dt = plant.physics_dt
        self._bad = np.zeros(1, bool)
        self._set, self._step, self._broke = plant.set_torque, plant.step, plant.unstable

    def reset(self, x0: np.ndarray) -> None:
        self.plant.reset(x0[0])

    def state(self, out: np.ndarray) -> np.ndarray:
        self.plant.state(out=out[0])
        return out

    def apply(self, u: np.ndarray, n_sub: int, lanes: np.ndarray | None = None) -> None:
        self._set(u[0])
        self._step(n_sub)

    def unstable(self) -> np.ndarray | None:
        if self._broke():
            self._bad[0] = True
            return self._bad
        return None

    def breakdown(self, i: int) -> str:
        return self.plant.breakdown()


class MujocoBatch:
    """in: a MuJoCo plant (its model and name maps) and a lane count.  out: B simulations
    of that model, stepped together."""

    def __init__(self, plant: MujocoPlant, lanes: int, nthread: int = 0):
        self.lanes = lanes
        self.n_state = plant.n_state
        self.physics_dt = plant.physics_dt
        self.qadr, self.vadr, self.act = plant._qadr, plant._vadr, plant._act
        self.batch = mujoco.batch.Batch(plant.model, lanes, nthread, persistent=True)
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self._bad = self.batch.warning[:, BAD, 1]  # live (B, 4) breakdown counters

    def reset(self, x0: np.ndarray) -> None:
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[:, self.qadr] = x0[:, 0::2]
        self.qvel[:, self.vadr] = x0[:, 1::2]
        self.batch.forward()

    def state(self, out: np.ndarray) -> np.ndarray:
        out[:, 0::2] = self.qpos[:, self.qadr]
        out[:, 1::2] = self.qvel[:, self.vadr]
        return out

    def apply(self, u: np.ndarray, n_sub: int, lanes: np.ndarray | None = None) -> None:
        if lanes is None:
            self.ctrl[:, self.act] = u
            self.batch.step(nstep=n_sub)
        else:
            self.ctrl[lanes[:, None], self.act[None, :]] = u[lanes]
            self.batch.step(ids=lanes, nstep=n_sub)

    def unstable(self) -> np.ndarray | None:
        """out: the lanes whose MuJoCo reset them or zeroed their controls (the counters of
        :data:`tdo_mj.parts.plants.mujoco_plant.BREAKDOWNS`, zeroed by :meth:`reset`), or None."""
        bad = self._bad.any(axis=1)
        return bad if bad.any() else None

    def breakdown(self, i: int) -> str:
        w = self.batch.warning[i]
        return breakdown_reason(w[:, 1], w[:, 0])


class AnalyticLanes:
    """in: a robot, its parameters, the physics step, a lane count.  out: B analytic plants
    (the robot's equations, classical RK4) advanced together."""

    def __init__(self, robot: Robot, params: Params, physics_dt: float, lanes: int):
        self.robot, self.params, self.lanes = robot, params, lanes
        self.n_state = robot.n_state
        self.physics_dt = float(physics_dt)
        self._x = np.zeros((lanes, self.n_state))
        self._u = np.zeros((lanes, robot.q))

    def reset(self, x0: np.ndarray) -> None:
        self._x[:] = x0
        self._u[:] = 0.0

    def state(self, out: np.ndarray) -> np.ndarray:
        out[:] = self._x
        return out

    def apply(self, u: np.ndarray, n_sub: int, lanes: np.ndarray | None = None) -> None:
        ia = slice(None) if lanes is None else lanes
        self._u[ia] = u[ia]
        robot, p = self.robot, self.params
        self._x[ia] = period_map(lambda x, u: robot.dynamics(x, u, p), self._x[ia],
                                 self._u[ia], self.physics_dt, n_sub)

    def unstable(self) -> np.ndarray | None:
        bad = ~np.isfinite(self._x).all(axis=1)
        return bad if bad.any() else None

    def breakdown(self, i: int) -> str:
        return BROKE_ANALYTIC
