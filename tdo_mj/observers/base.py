"""The observer contract every estimator keeps, so the loop can swap them.

    reset(y0)                   from the first measurement
    update(y, u_prev, x=None)   one sample: y(k), the control u(k−1) held over the last
                                interval, and (oracle only) the plant's true state x(k)
    z_hat                       flat [ẑ_1, …, ẑ_q]; ẑ_i = [y_i, ẏ_i, …, y_i⁽ⁿⁱ⁻¹⁾] at sample k
    d_hat                       (q,) estimate of y_i⁽ⁿⁱ⁾ over the last interval, i.e. at
                                t − L with u(k−1) applied: what time delay control needs
    a_hat                       (q,) d_hat minus the part the observer attributes to the
                                input (input-aware TDO); equals d_hat when it knows no input
Arrays are owned by the observer and overwritten by the next update: copy to keep them.
"""

from typing import Protocol

import numpy as np


class Observer(Protocol):
    degrees: tuple[int, ...]
    z_hat: np.ndarray
    d_hat: np.ndarray
    a_hat: np.ndarray

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None: ...

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None: ...


def offsets(degrees: tuple[int, ...]) -> np.ndarray:
    """out: start of each subsystem's block in the flat z_hat."""
    return np.concatenate([[0], np.cumsum(degrees)[:-1]]).astype(np.intp)
