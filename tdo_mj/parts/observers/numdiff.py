"""Numerical differentiation, the paper's baseline (docs/theory.md §5).

Causal backward differences of the measured output: ``ẑ_(j+1) = ∇ʲ y(k) / Lʲ`` and
``d = ∇ⁿ y(k) / Lⁿ``. ``∇ʲ y / Lʲ`` equals ``y⁽ʲ⁾`` exactly for polynomials of degree ≤ j,
and ``y⁽ʲ⁾(t − jL/2)`` exactly for degree j + 1 (its lag).
"""

from math import comb

import numpy as np

from tdo_mj.parts.registry import Kind, register


def difference_matrix(n: int, L: float) -> np.ndarray:
    """out: D (n+1 × n+1) with ``D @ [y(k), y(k−1), …, y(k−n)] = [y, ∇y/L, …, ∇ⁿy/Lⁿ]``."""
    D = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for m in range(j + 1):
            D[j, m] = (-1) ** m * comb(j, m) / L**j
    return D


class NumericalDifferentiator:
    """in: y(k) (B, q)  out: z_hat (B, nz) (backward differences), d_hat = ∇ⁿy(k)/Lⁿ,
    a_hat = d_hat (:mod:`tdo_mj.parts.contracts`).

    Before n samples have arrived the history is padded with y(0) (derivatives start at 0).
    """

    needs_state = False
    input_aware = False
    x_hat = None

    def __init__(self, degrees: tuple[int, ...], L: float, lanes: int = 1):
        self.degrees = tuple(int(n) for n in degrees)
        self.q = len(self.degrees)
        self.L = float(L)
        self.lanes = B = int(lanes)
        nmax = max(self.degrees)
        self._D = difference_matrix(nmax, self.L)
        self._hist = np.zeros((B, nmax + 1, self.q))
        self._out = np.zeros((B, nmax + 1, self.q))
        self._flat = self._out.reshape(B, -1)
        self.z_hat = np.zeros((B, sum(self.degrees)))
        self.d_hat = np.zeros((B, self.q))
        self.a_hat = self.d_hat
        idx_z, idx_d = [], []
        for i, n in enumerate(self.degrees):
            idx_z += [j * self.q + i for j in range(n)]
            idx_d.append(n * self.q + i)
        self._i_z = np.array(idx_z, dtype=np.intp)
        self._i_d = np.array(idx_d, dtype=np.intp)

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        self._hist[:] = np.reshape(y0, (-1, 1, self.q))
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (B, n·q) the samples kept for the next tick, y(k) … y(k−n+1)."""
        return self._hist[:, :-1].reshape(self.lanes, -1).copy()

    def set_state(self, s: np.ndarray) -> None:
        self._hist[:, :-1] = np.asarray(s).reshape(self._hist[:, :-1].shape)

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        h = self._hist
        h[:, 1:] = h[:, :-1]  # numpy buffers the overlapping copy
        h[:, 0] = y
        self._emit()

    def _emit(self) -> None:
        if self.lanes == 1:
            np.dot(self._D, self._hist[0], out=self._out[0])
        else:
            np.matmul(self._D, self._hist, out=self._out)
        self._flat.take(self._i_z, axis=1, out=self.z_hat)
        self._flat.take(self._i_d, axis=1, out=self.d_hat)


def _register() -> None:
    register(Kind("observer", "numdiff", "backward differences of the measured output "
                  "(docs/theory.md §5)", (),
                  lambda params, ctx: NumericalDifferentiator(ctx.degrees, ctx.L, ctx.lanes)))


_register()
