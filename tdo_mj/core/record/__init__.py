"""Recordings: Rerun (``.rrd``, one per scenario) and MCAP (``.mcap``, one per variant),
written from the trace buffers in blocks, and read back into the same :class:`Trace`."""

from tdo_mj.core.record.diff import assert_traces_close, diff, differences, load

__all__ = ["assert_traces_close", "diff", "differences", "load"]
