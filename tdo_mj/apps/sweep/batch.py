"""Many closed loops in one: B lanes (scenario, variant) built by
:func:`tdo_mj.core.runner.build` — the same part objects as a single run, built for B lanes —
and run by the one tick of :mod:`tdo_mj.core.loop`, the MuJoCo physics stepped by
``mujoco.batch.Batch`` (multi-threaded, bit-identical to serial ``mj_step``).

The lanes of one batch share what the physics and the array shapes need
(:func:`group_key`: the MJCF and its physics settings, rate, duration, robot, the observer
and controller kinds). Everything else (gains, model scale, noise, resolution, seed,
reference, initial state, torque limit) may differ per lane. Each lane's arithmetic is its
single run's: TDO, numerical differentiation and TDE lanes equal their single runs to the
bit; the oracle's and IOLC's model functions round ``v**3`` differently on arrays than on
one state (``tdo_mj.parts.robots.robot.rows``), ~1 ulp a tick. ``tests/test_sweep.py`` checks it.
"""

from tdo_mj.core import runner
from tdo_mj.core.runner import group_key
from tdo_mj.core.trace import Trace

__all__ = ["BatchLoop", "group_key"]


class BatchLoop:
    """in: lanes [(scenario, variant)] sharing :func:`group_key`.  out: :meth:`run` →
    one Trace per lane, as :func:`tdo_mj.core.runner.run_variant` gives."""

    def __init__(self, lanes: list, nthread: int = 0):
        self.lanes, self.nthread = lanes, nthread

    def run(self) -> list[Trace]:
        """out: one Trace per lane (:func:`tdo_mj.core.runner.run_lanes`; ValueError when the
        lanes do not share :func:`group_key`)."""
        return runner.run_lanes(self.lanes, nthread=self.nthread)
