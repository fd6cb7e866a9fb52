"""The trace: one object with named numpy arrays, written by the loop into preallocated
buffers and read by metrics, recordings, plots and regression tests alike."""

import os
import shutil
import tempfile
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tdo_mj.base.leftovers import remove_dead

MEMMAP_BYTES = 512 * 2**20  # a trace above this (~25 simulated minutes of the arm at 1 kHz)
# lives in memory-mapped files


@dataclass
class Trace:
    """Signals of one variant, sampled at the control rate (row k ↔ t = kL)."""

    variant: str
    t: np.ndarray  # (N,)
    x: np.ndarray  # (N, n_state) true plant state, paper order
    y_true: np.ndarray  # (N, q)
    y_meas: np.ndarray  # (N, q)
    z_hat: np.ndarray  # (N, Σn_i) observer estimate
    d_hat: np.ndarray  # (N, q) estimate of y⁽ⁿ⁾ at t − L
    u: np.ndarray  # (N, p) control applied over [t, t + L)
    y_d: np.ndarray  # (N, q, n + 1) desired response and its derivatives
    z_true: np.ndarray | None = None  # (N, Σn_i), filled after the loop
    d_true: np.ndarray | None = None  # (N, q) true y⁽ⁿ⁾ at t − L (NaN at t = 0)
    n_written: int = 0  # ticks written (N unless the run stopped early)
    diverged: bool = False
    diverged_at: float | None = None
    status: str = "complete"  # complete | diverged | interrupted | failed
    reason: str | None = None  # why a diverged or failed run stopped
    wall_s: float = 0.0
    meta: dict = field(default_factory=dict)
    keep: object = field(default=None, repr=False, compare=False)  # what its buffers need

    def signals(self) -> dict[str, np.ndarray]:
        """out: every array signal by name, cut to the ticks written."""
        n = self.n_written
        out = {k: getattr(self, k)[:n] for k in ("t", "x", "y_true", "y_meas", "z_hat",
                                                  "d_hat", "u", "y_d")}
        for k in ("z_true", "d_true"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)[:n]
        return out


def allocate_lanes(variants: list[str], N: int, L: float, n_state: int, q: int, nz: int,
                   p: int, n_deg: int, y_d: list[np.ndarray] | None = None
                   ) -> tuple[list[Trace], dict[str, np.ndarray]]:
    """in: one variant name per lane, ticks, shapes, optionally each lane's (read-only)
    reference (N, q, n + 1).  out: (one Trace per lane, the lane-shaped buffers {signal:
    (B, N, …)} whose rows the traces view), every signal NaN. Buffers over
    :data:`MEMMAP_BYTES` in all are memory-mapped temporary files, so a long run's memory
    does not grow with its duration; the files go when the last trace does."""
    B = len(variants)
    shapes = {"x": n_state, "y_true": q, "y_meas": q, "z_hat": nz, "d_hat": q, "u": p,
              "z_true": nz, "d_true": q}
    if y_d is None:
        shapes["y_d"] = (q, n_deg + 1)
    full = {k: (B, N, *np.atleast_1d(s)) for k, s in shapes.items()}
    total = 8 * sum(int(np.prod(s)) for s in full.values())
    folder = None
    if total > MEMMAP_BYTES:
        # the trace folders of processes killed outright
        remove_dead(Path(tempfile.gettempdir()), r"tdo_mj-trace-(?P<pid>\d+)-.*")
        folder = tempfile.mkdtemp(prefix=f"tdo_mj-trace-{os.getpid()}-")
    if folder is None:
        bufs = {k: np.full(s, np.nan) for k, s in full.items()}
    else:
        bufs = {k: np.lib.format.open_memmap(os.path.join(folder, f"{k}.npy"), "w+",
                                             np.float64, s) for k, s in full.items()}
        for a in bufs.values():
            a[:] = np.nan
    t = np.arange(N) * L
    traces = [Trace(variant=v, t=t, **{k: bufs[k][i] for k in shapes},
                    **({} if y_d is None else {"y_d": y_d[i]})) for i, v in enumerate(variants)]
    if folder is not None:
        anchor = _Folder(folder)
        for tr in traces:
            tr.keep = anchor  # the folder lives as long as any trace does
    return traces, bufs


class _Folder:
    def __init__(self, path: str):
        weakref.finalize(self, shutil.rmtree, path, True)


def row_bytes(robot) -> int:
    """out: one tick of one lane's trace: x, the q-signals (y true and measured, d and its
    truth, u), ẑ and its truth, and the lane's reference row."""
    return 8 * (robot.n_state + 5 * robot.q + 2 * robot.nz + robot.q * (robot.order + 1))
