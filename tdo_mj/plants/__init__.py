"""Plants: the MuJoCo model and the analytic reference, behind one interface.

``Plant`` (in: motor torques u; out: state x in the paper's order, link angles y) is
kept by :class:`MujocoPlant` and :class:`AnalyticPlant`; :func:`make_plant` builds either.
"""

from tdo_mj.plants.analytic import AnalyticPlant
from tdo_mj.plants.base import Plant
from tdo_mj.plants.mujoco_plant import MujocoPlant, load_model, model_kind

__all__ = ["AnalyticPlant", "MujocoPlant", "Plant", "load_model", "model_kind"]
