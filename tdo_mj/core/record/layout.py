"""What a recording holds: the signal groups of a trace and the name of every column.

One table serves the MCAP writer (message fields), the Rerun writer (series names), the
loaders (which columns go back where) and ``tdo-mj diff`` (which signal and column differ).
"""

from tdo_mj.parts.robots import ROBOTS

# Trace attributes written to a recording, in a fixed order. t is not stored as a signal:
# it is k·L, rebuilt from the tick index that log_time / sim_time carries.
GROUPS = ("x", "y_true", "y_meas", "y_d", "z_hat", "z_true", "d_hat", "d_true", "u")



def order(kind: str) -> int:
    """out: n, the relative degree of the robot's outputs."""
    return ROBOTS[kind].order


def columns(kind: str) -> dict[str, tuple[str, ...]]:
    """in: robot kind.  out: {group: column names}; y_d is flattened output-major."""
    robot = ROBOTS[kind]
    joints = [*robot.links, *robot.motors]
    x = tuple(n for j in joints for n in (j, f"{j}_dot"))
    outs = robot.outputs
    n = robot.order
    yd = tuple(o if j == 0 else f"{o}_d{j}" for o in outs for j in range(n + 1))
    d = tuple(f"{o}_d{n}" for o in outs)
    u = tuple(robot.actuators)
    z = tuple(robot.z_names)
    return {"x": x, "y_true": outs, "y_meas": outs, "y_d": yd, "z_hat": z, "z_true": z,
            "d_hat": d, "d_true": d, "u": u}


def label(kind: str, group: str, col: int) -> str:
    """out: a readable name for one column, e.g. ``z_hat[z13]``."""
    return f"{group}[{columns(kind)[group][col]}]"
