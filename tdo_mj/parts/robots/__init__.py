"""The robots: each module holds one robot's equations, parameters, MJCF names and its
:class:`~tdo_mj.parts.robots.robot.Robot` descriptor (``ROBOT``), which is all the rest of the
package knows of it. :data:`ROBOTS` maps the MJCF's ``tdo_mj.kind`` to the descriptor."""

from tdo_mj.parts.robots import flexarm, flexjoint, scara
from tdo_mj.parts.robots.robot import Robot

ROBOTS: dict[str, Robot] = {r.name: r for r in (flexarm.ROBOT, scara.ROBOT, flexjoint.ROBOT)}

__all__ = ["ROBOTS", "Robot", "flexarm", "flexjoint", "scara"]
