"""What the observers share: the contract (:class:`tdo_mj.parts.contracts.Observer`, lane-shaped)
and small helpers on per-subsystem, per-lane gains."""

import numpy as np

from tdo_mj.parts.contracts import Observer

# the measurement std a statistical estimator (kalman, ekf) assumes for an exact sensor
# (Context.meas_std 0), in output units: R > 0 keeps their Riccati equations well posed
MEAS_STD_FLOOR = 1e-9


def offsets(degrees: tuple[int, ...]) -> np.ndarray:
    """out: start of each subsystem's block in the flat z_hat."""
    return np.concatenate([[0], np.cumsum(degrees)[:-1]]).astype(np.intp)


def lane_gains(Ks: list, alphas: list, lanes: int | None = None) -> tuple[list, list]:
    """in: per subsystem, gains (n_i,) or (B, n_i) and α scalar or (B,).  out: (per lane a
    list of per-subsystem gain arrays, per lane a list of α) — B from the arrays, or
    ``lanes`` copies of shared gains."""
    Ks = [np.asarray(K, float) for K in Ks]
    al = [np.asarray(a, float) for a in alphas]
    B = max([K.shape[0] for K in Ks if K.ndim == 2] + [a.shape[0] for a in al if a.ndim == 1]
            + [lanes or 1])
    K_l = [[K if K.ndim == 1 else K[b] for K in Ks] for b in range(B)]
    a_l = [[float(a) if a.ndim == 0 else float(a[b]) for a in al] for b in range(B)]
    return K_l, a_l


__all__ = ["MEAS_STD_FLOOR", "Observer", "lane_gains", "offsets"]
