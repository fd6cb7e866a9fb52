"""The time delay observer for MIMO plants (paper eqs. 13-14, SPEC sections 4 and 9).

One update per sample ``update(y(k), u(k−1))``, per subsystem i (degree n, gains K, α):

    e(k−1) = ẑ1(k−1) − y(k−1)
    d_j    = ẑ_(j+1)(k−1) + K_j e(k−1)                       j = 1 .. n−1
    d_n    = α â(k−2) + B̄_i u(k−1) + K_n e(k−1)
    ẑ(k)   = ẑ(k−1) + L d,     â(k−1) = d_n − B̄_i u(k−1)

With ``B̄ = 0`` this is the paper's TDO as printed (``d_n = α d_n(k−1) + K_n e``, no plant
model); with B̄ from the controller's model it is the input-aware form of SPEC section 9.
The update is linear, so it is one matrix-vector product: :func:`tdo_matrix` builds it.
"""

from collections.abc import Callable

import numpy as np

from tdo_mj.observers.base import offsets


def tdo_matrix(Ks: list[np.ndarray], alphas: list[float], L: float,
               B: np.ndarray) -> np.ndarray:
    """in: per-subsystem gains K_i (n_i,), α_i, L, input matrix B̄ (q × p).
    out: M with ``[o_1 … o_q] = M @ [s_1 … s_q, y(k−1), u(k−1)]`` where
    ``s_i = [ẑ_i(k−1), â_i(k−2)]`` and ``o_i = [ẑ_i(k), â_i(k−1), d_i]``."""
    q = len(Ks)
    p = B.shape[1]
    ns = sum(len(K) + 1 for K in Ks)
    M = np.zeros((ns + q, ns + q + p))
    r = c = 0
    for i, (K, alpha) in enumerate(zip(Ks, alphas, strict=True)):
        n = len(K)
        ycol, ucol = ns + i, slice(ns + q, ns + q + p)
        for j in range(n):  # ẑ_j(k) = ẑ_j + L (ẑ_(j+1) + K_j e)  (top: α â + B̄u + K_n e)
            M[r + j, c + j] += 1.0
            M[r + j, c + j + 1] += L * (alpha if j == n - 1 else 1.0)
            M[r + j, c] += L * K[j]
            M[r + j, ycol] -= L * K[j]
        M[r + n - 1, ucol] = L * B[i]
        for row in (r + n, r + n + 1):  # â(k−1) = α â + K_n e;  d = â(k−1) + B̄u
            M[row, c + n] = alpha
            M[row, c] += K[-1]
            M[row, ycol] -= K[-1]
        M[r + n + 1, ucol] = B[i]
        r += n + 2
        c += n + 1
    return M


class TimeDelayObserver:
    """in: y(k), u(k−1)  out: z_hat (ẑ(k)), d_hat (d_n, estimate of y⁽ⁿ⁾ at t − L), a_hat.

    ``input_gain`` (optional) maps the output y to B̄ (q × p); given, the observer is the
    input-aware TDO, evaluated at y(k−1), the output u(k−1) was computed from. Without it,
    the paper's form: no plant model enters. The paper-form update allocates nothing.
    """

    def __init__(self, Ks: list[np.ndarray], alphas: list[float], L: float, n_inputs: int,
                 input_gain: Callable[[np.ndarray], np.ndarray] | None = None):
        self.Ks = [np.asarray(K, float) for K in Ks]
        self.alphas = [float(a) for a in alphas]
        for i, a in enumerate(self.alphas):
            if not 0.0 < a < 1.0:
                raise ValueError(f"alpha[{i}]: must be in (0, 1), got {a}")
        self.L = float(L)
        self.degrees = tuple(len(K) for K in self.Ks)
        self.q = len(self.Ks)
        self.p = int(n_inputs)
        self.input_gain = input_gain
        self.input_aware = input_gain is not None
        self._M = tdo_matrix(self.Ks, self.alphas, self.L, np.zeros((self.q, self.p)))
        self._ns = sum(n + 1 for n in self.degrees)
        self._S = np.zeros(self._ns + self.q + self.p)
        self._O = np.zeros(self._ns + self.q)
        blocks = np.concatenate([[0], np.cumsum([n + 2 for n in self.degrees])])
        self._i_state = np.concatenate([np.arange(b, b + n + 1)
                                        for b, n in zip(blocks, self.degrees, strict=False)])
        self._i_z = np.concatenate([np.arange(b, b + n)
                                    for b, n in zip(blocks, self.degrees, strict=False)])
        self._i_a = blocks[:-1] + np.array(self.degrees)
        self._i_d = self._i_a + 1
        s0 = np.concatenate([[0], np.cumsum([n + 1 for n in self.degrees])[:-1]])
        self._i_szs = np.concatenate([np.arange(b, b + n)
                                      for b, n in zip(s0, self.degrees, strict=False)])
        self._rows_top = np.array([b + n - 1 for b, n in zip(blocks, self.degrees, strict=False)])
        self._ucols = np.arange(self._ns + self.q, self._ns + self.q + self.p)
        shape = self._M.shape
        self._flat_top = np.ravel_multi_index(np.ix_(self._rows_top, self._ucols), shape).ravel()
        self._flat_d = np.ravel_multi_index(np.ix_(self._i_d, self._ucols), shape).ravel()
        self._LB = np.zeros(self.q * self.p)
        self.z_hat = np.zeros(sum(self.degrees))
        self.d_hat = np.zeros(self.q)
        self.a_hat = np.zeros(self.q)
        self._z0 = offsets(self.degrees)

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None, *,
              z0: np.ndarray | None = None) -> None:
        """ẑ(0) = [y(0), 0, …] (or a known ``z0``, flat like z_hat), â = 0, e(0) = 0.
        ``x`` (the true state) is part of the contract and not used."""
        self._S[:] = 0.0
        self._S[self._ns:self._ns + self.q] = y0
        if z0 is None:
            self.z_hat[:] = 0.0
            self.z_hat[self._z0] = y0
        else:
            self.z_hat[:] = z0
        self._S[self._i_szs] = self.z_hat
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: the internal state carried from tick to tick ([ẑ, â] per subsystem, y(k−1)),
        for linearising the loop (:mod:`tdo_mj.analysis`)."""
        return self._S[:self._ns + self.q].copy()

    def set_state(self, s: np.ndarray) -> None:
        self._S[:self._ns + self.q] = s

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        S, O = self._S, self._O
        if self.input_gain is not None:
            B = self.input_gain(S[self._ns:self._ns + self.q]).reshape(-1)  # at y(k−1)
            np.multiply(B, self.L, out=self._LB)
            self._M.put(self._flat_top, self._LB)
            self._M.put(self._flat_d, B)
        S[self._ns + self.q:] = u_prev
        np.dot(self._M, S, out=O)
        O.take(self._i_state, out=S[:self._ns])
        S[self._ns:self._ns + self.q] = y
        O.take(self._i_z, out=self.z_hat)
        O.take(self._i_d, out=self.d_hat)
        O.take(self._i_a, out=self.a_hat)
