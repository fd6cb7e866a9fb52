"""Pole sets the project generates from one rate (the ESO's bandwidth, the HGO's 1/ε, the
tracking poles ``tdo-mj tune`` scales): distinct by default (docs/theory.md §12.2).

A k-fold repeated pole makes the error matrix a defective (Jordan) block: a perturbation ε
of the matrix moves the eigenvalue by ~ε^(1/k), so a spectral radius computed near 1 (the
loop's linearisation, §11) cannot be trusted. A geometric spread of a few percent about the
rate keeps the set's geometric mean (a stated bandwidth keeps its meaning) and changes the
bandwidth and settling by under 0.3 % (``benchmarks/bench_pole_spread.py``), while the
eigenvalue condition number drops by orders of magnitude. ``spread: 0`` asks for the exactly
repeated set.
"""

from collections.abc import Sequence

import numpy as np

from tdo_mj.parts.registry import Param

SPREAD = 0.04  # ρ = 1 + SPREAD between neighbours (benchmarks/bench_pole_spread.py)


def geometric(N: int, rate: float, spread: float = SPREAD) -> np.ndarray:
    """in: N ≥ 1, rate ω > 0, spread s ≥ 0.  out: N poles (complex dtype)
    −ω ρ^(j − (N − 1)/2), j = 0 … N − 1, ρ = 1 + s, slowest first: their geometric mean is
    exactly ω; s = 0 gives N poles at −ω ((s + ω)^N, binomial gains)."""
    if not (spread >= 0 and np.isfinite(spread)):
        raise ValueError(f"spread must be finite and ≥ 0, got {spread}")
    rho = 1.0 + float(spread)
    return (-float(rate) * rho ** (np.arange(N) - (N - 1) / 2)).astype(complex)


def spread_repeats(poles: Sequence[float], spread: float = SPREAD) -> list[float]:
    """in: real poles, spread s ≥ 0.  out: the poles with every group of exactly equal values
    (k of them at p) replaced by :func:`geometric` (k, |p|, s), in the positions the group
    held (slowest first); single poles, and every pole when s = 0, unchanged."""
    out = [float(p) for p in poles]
    for p in sorted(set(out)):
        at = [i for i, x in enumerate(out) if x == p]
        if len(at) > 1 and spread > 0:
            for i, v in zip(at, geometric(len(at), abs(p), spread).real, strict=True):
                out[i] = float(np.copysign(v, p))
    return out


def spread_param(doc: str):
    """in: the docs line.  out: the ``spread`` Param (a number in [0, 1], default
    :data:`SPREAD`) of a kind whose poles are generated from one rate."""
    return Param("spread", doc, lo=0, hi=1, default=SPREAD)
