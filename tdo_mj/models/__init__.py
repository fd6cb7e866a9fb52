"""The two robots of the paper: equations, parameters and the MJCF names they use.

Each module holds one robot's contract with its MJCF (joint, actuator and tendon names),
its parameter set (paper values, with their equation numbers), its equations of motion
``f(x, u, p)`` and ``identify(model)`` that reads the parameters back from a compiled MJCF.
"""

from tdo_mj.models import flexarm, scara

ROBOTS = {"flexarm": flexarm, "scara": scara}

__all__ = ["ROBOTS", "flexarm", "scara"]
