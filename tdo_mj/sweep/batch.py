"""Many closed loops in one: B lanes (scenario, variant) built by
:func:`tdo_mj.runner.build` — the same part objects as a single run, built for B lanes —
and run by the one tick of :mod:`tdo_mj.loop`, the MuJoCo physics stepped by
``mujoco.batch.Batch`` (multi-threaded, bit-identical to serial ``mj_step``).

The lanes of one batch share what the physics and the array shapes need
(:func:`group_key`: the MJCF and its physics settings, rate, duration, robot, the observer
and controller kinds). Everything else (gains, model scale, noise, resolution, seed,
reference, initial state, torque limit) may differ per lane. Each lane's arithmetic is its
single run's, so a batched lane equals its single run to the bit; ``tests/test_sweep.py``
checks it.
"""

from tdo_mj import runner
from tdo_mj.runner import group_key
from tdo_mj.trace import Trace

__all__ = ["BatchLoop", "group_key"]


class BatchLoop:
    """in: lanes [(scenario, variant)] sharing :func:`group_key`.  out: :meth:`run` →
    one Trace per lane, as :func:`tdo_mj.runner.run_variant` gives."""

    def __init__(self, lanes: list, nthread: int = 0):
        if len({group_key(sc, v) for sc, v in lanes}) != 1:
            raise ValueError("lanes of one batch must share group_key()")
        self.lanes, self.nthread = lanes, nthread

    def run(self) -> list[Trace]:
        return runner.run_lanes(self.lanes, nthread=self.nthread)
