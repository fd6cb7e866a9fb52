"""The observability (transformability) test of a canonical map, for any robot: the rank
of ∂v/∂x at sampled states (paper eq. 2; docs/theory.md §3.1), by complex-step
differentiation — exact to round-off — after row/column equilibration."""

from collections.abc import Callable

import numpy as np


def jacobian(v: Callable, x: np.ndarray, p: object) -> np.ndarray:
    """in: a canonical map v(x, p) that accepts complex input, a state x (n,).  out: ∂v/∂x
    (n×n) by complex step (the observability matrix Q, rows ordered as z)."""
    h = 1e-30
    x = np.asarray(x, dtype=float)
    J = np.empty((len(x), len(x)))
    for j in range(len(x)):
        xc = x.astype(complex)
        xc[j] += 1j * h
        J[:, j] = v(xc, p).imag / h
    return J


def equilibrate(J: np.ndarray, passes: int = 4) -> np.ndarray:
    """out: D1 J D2 with rows and columns scaled to unit max — same rank, and a condition
    number that reflects geometry rather than units (a stiffness of 3e4 beside 0.08)."""
    J = J.copy()
    for _ in range(passes):
        J /= np.maximum(np.abs(J).max(axis=1, keepdims=True), 1e-300)
        J /= np.maximum(np.abs(J).max(axis=0, keepdims=True), 1e-300)
    return J


def rank_test(v: Callable, p: object, scale: np.ndarray, n_samples: int = 100,
              seed: int = 0) -> dict:
    """in: a canonical map, its parameters, the half-range of each state to sample.  out:
    ``{"samples", "min_rank", "max_condition", "need"}`` — the rank of the equilibrated
    ∂v/∂x at each sampled state, counting singular values above 1e-10 of the largest."""
    rng = np.random.default_rng(seed)
    scale = np.asarray(scale, float)
    ranks, conds = [], []
    for _ in range(n_samples):
        sv = np.linalg.svd(equilibrate(jacobian(v, rng.uniform(-1, 1, len(scale)) * scale, p)),
                           compute_uv=False)
        ranks.append(int(np.sum(sv > sv[0] * 1e-10)))
        conds.append(float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"))
    return {"samples": n_samples, "min_rank": min(ranks), "max_condition": max(conds),
            "need": len(scale)}
