"""The trace: one object with named numpy arrays, written by the loop into preallocated
buffers and read by metrics, recordings, plots and regression tests alike."""

import os
import shutil
import tempfile
import weakref
from dataclasses import dataclass, field

import numpy as np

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
    d_true: np.ndarray | None = None  # (N, q) true y⁽ⁿ⁾ at t − L
    n_written: int = 0  # ticks written (N unless the run stopped early)
    diverged: bool = False
    diverged_at: float | None = None
    status: str = "complete"  # complete | diverged | interrupted
    wall_s: float = 0.0
    meta: dict = field(default_factory=dict)

    @classmethod
    def allocate(cls, variant: str, N: int, L: float, n_state: int, q: int, nz: int, p: int,
                 n_deg: int) -> "Trace":
        """out: a trace of N ticks, every signal NaN. A long run's buffers (over
        :data:`MEMMAP_BYTES` in all) are memory-mapped temporary files, so its memory does
        not grow with its duration; the files go when the trace does."""
        shapes = {"x": (N, n_state), "y_true": (N, q), "y_meas": (N, q), "z_hat": (N, nz),
                  "d_hat": (N, q), "u": (N, p), "y_d": (N, q, n_deg + 1), "z_true": (N, nz),
                  "d_true": (N, q)}
        total = 8 * sum(int(np.prod(s)) for s in shapes.values())
        if total > MEMMAP_BYTES:
            folder = tempfile.mkdtemp(prefix="tdo_mj-trace-")
            arrays = {k: np.lib.format.open_memmap(os.path.join(folder, f"{k}.npy"), "w+",
                                                   np.float64, s) for k, s in shapes.items()}
            for a in arrays.values():
                a[:] = np.nan
        else:
            folder = None
            arrays = {k: np.full(s, np.nan) for k, s in shapes.items()}
        tr = cls(variant=variant, t=np.arange(N) * L, **arrays)
        if folder is not None:
            weakref.finalize(tr, shutil.rmtree, folder, True)
        return tr

    def signals(self) -> dict[str, np.ndarray]:
        """out: every array signal by name, cut to the ticks written."""
        n = self.n_written
        out = {k: getattr(self, k)[:n] for k in ("t", "x", "y_true", "y_meas", "z_hat",
                                                  "d_hat", "u", "y_d")}
        for k in ("z_true", "d_true"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)[:n]
        return out
