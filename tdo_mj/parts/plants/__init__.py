"""Plants: the MuJoCo model and the analytic reference, behind one interface.

``SinglePlant`` (in: motor torques u; out: state x in the robot's order, link angles y) — one
simulation, 1-D arrays — is kept by :class:`MujocoPlant` and :class:`AnalyticPlant`;
:func:`tdo_mj.core.runner.make_plant` builds either, :mod:`tdo_mj.parts.plants.lanes` runs
them as the loop's lanes (:class:`tdo_mj.parts.contracts.Plant`).
"""

from tdo_mj.parts.plants.analytic import AnalyticPlant
from tdo_mj.parts.plants.base import SinglePlant
from tdo_mj.parts.plants.mujoco_plant import MujocoPlant, load_model, model_kind

__all__ = ["AnalyticPlant", "MujocoPlant", "SinglePlant", "load_model", "model_kind"]
