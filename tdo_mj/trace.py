"""The trace: one object with named numpy arrays, written by the loop into preallocated
buffers and read by metrics, recordings, plots and regression tests alike."""

from dataclasses import dataclass, field

import numpy as np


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
        nan = np.nan
        return cls(variant=variant, t=np.arange(N) * L, x=np.full((N, n_state), nan),
                   y_true=np.full((N, q), nan), y_meas=np.full((N, q), nan),
                   z_hat=np.full((N, nz), nan), d_hat=np.full((N, q), nan),
                   u=np.full((N, p), nan), y_d=np.full((N, q, n_deg + 1), nan))

    def signals(self) -> dict[str, np.ndarray]:
        """out: every array signal by name, cut to the ticks written."""
        n = self.n_written
        out = {k: getattr(self, k)[:n] for k in ("t", "x", "y_true", "y_meas", "z_hat",
                                                  "d_hat", "u", "y_d")}
        for k in ("z_true", "d_true"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)[:n]
        return out
