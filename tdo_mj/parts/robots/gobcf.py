"""Generalised observability canonical form (GOBCF) of the flexible arm, docs/theory.md §3.

``z = v(x)`` with ``z1 = [x1, ẋ1, ẍ1, x1⁽³⁾]``, ``z2 = [x2, ẋ2, ẍ2, x2⁽³⁾]`` (order
``[z11, z12, z13, z14, z21, z22, z23, z24]``); ``v_inv`` is its explicit inverse (eq. 7);
``y_i⁽⁴⁾ = a_i(x) + b_i(x) u_i``. Pure functions of arrays with the state on the last
axis; complex input is allowed (the tests differentiate by complex step).
"""

import functools
import math

import numpy as np

from tdo_mj.parts.robots.observability import jacobian as jac
from tdo_mj.parts.robots.observability import rank_test
from tdo_mj.parts.robots.robot import Params  # p: the arm's FlexArmParams (robots/flexarm.py)


def _split(x: np.ndarray):
    """out: (the components of x along its last axis, the maths module for them). One state
    (a 1-D float array) is split into Python floats and computed with :mod:`math` — the
    same IEEE operations as numpy scalars, several times faster per tick."""
    x = np.asarray(x)
    if x.ndim == 1 and x.dtype == np.float64:
        return x.tolist(), math
    return np.moveaxis(x, -1, 0), np


def _overflow_safe(f):
    """f, evaluated on arrays where Python floats overflow (``float ** n``) or leave the
    domain (``math.cos(inf)``): a diverging state gives inf/NaN, as on the lane path."""

    @functools.wraps(f)
    def g(x, p):
        try:
            return f(x, p)
        except (OverflowError, ValueError):
            x = np.asarray(x)
            if x.ndim != 1:
                raise
            with np.errstate(all="ignore"):
                r = f(x[None], p)
            return tuple(a[0] for a in r) if isinstance(r, tuple) else r[0]

    return g


def _stack(parts: list, m) -> np.ndarray:
    return np.array(parts) if m is math else np.stack(parts, axis=-1)


def _parts(x: np.ndarray, p: Params):
    (x1, v1, x2, v2, x3, v3, x4, v4), m = _split(x)
    M = p.h5 + p.h2 * m.cos(x2) ** 2
    S, C = m.sin(2 * x2), m.cos(2 * x2)
    z13 = (-p.k1 * (x1 - x3) + p.h2 * S * v1 * v2) / M
    z23 = -p.h1 * (p.k2 * (x2 - x4) + p.h6 * m.cos(x2) + 0.5 * p.h2 * S * v1**2)
    z14 = (2 * p.h2 * S * v2 * z13 - p.k1 * (v1 - v3) + 2 * p.h2 * C * v1 * v2**2
           + p.h2 * S * v1 * z23) / M
    z24 = -p.h1 * (p.k2 * (v2 - v4) - p.h6 * m.sin(x2) * v2 + p.h2 * C * v1**2 * v2
                   + p.h2 * S * v1 * z13)
    return x1, v1, x2, v2, x3, x4, M, S, C, z13, z23, z14, z24, m


@_overflow_safe
def v(x: np.ndarray, p: Params) -> np.ndarray:
    """in: x (…, 8).  out: z (…, 8) = v(x)."""
    x1, v1, x2, v2, _, _, _, _, _, z13, z23, z14, z24, m = _parts(x, p)
    return _stack([x1, v1, z13, z14, x2, v2, z23, z24], m)


@_overflow_safe
def v_inv(z: np.ndarray, p: Params) -> np.ndarray:
    """in: z (…, 8).  out: x (…, 8) = v⁻¹(z), the explicit inverse of docs/theory.md §3."""
    (z11, z12, z13, z14, z21, z22, z23, z24), m = _split(z)
    M = p.h5 + p.h2 * m.cos(z21) ** 2
    S, C = m.sin(2 * z21), m.cos(2 * z21)
    x3 = z11 + (M * z13 - p.h2 * S * z12 * z22) / p.k1
    x4 = z21 + (z23 / p.h1 + p.h6 * m.cos(z21) + 0.5 * p.h2 * S * z12**2) / p.k2
    v3 = z12 + (M * z14 - 2 * p.h2 * S * z22 * z13 - 2 * p.h2 * C * z12 * z22**2
                - p.h2 * S * z12 * z23) / p.k1
    v4 = z22 + (z24 / p.h1 - p.h6 * m.sin(z21) * z22 + p.h2 * C * z12**2 * z22
                + p.h2 * S * z12 * z13) / p.k2
    return _stack([z11, z12, z21, z22, x3, v3, x4, v4], m)


@_overflow_safe
def a_b(x: np.ndarray, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """in: x (…, 8).  out: a (…, 2), b (…, 2) with ``y_i⁽⁴⁾ = a_i + b_i u_i``.

    Derived by differentiating z14, z24 once more along eq. 25 (the printed eq. 28 is
    garbled; this form is checked against finite differences and complex-step
    derivatives in the tests)."""
    return _a_b(_parts(x, p), p)


@_overflow_safe
def v_a_b(x: np.ndarray, p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """in: x (…, 8).  out: (v(x), a(x), b(x)) in one pass over the shared terms (what the
    oracle needs each tick), equal to :func:`v` and :func:`a_b` to the bit."""
    parts = _parts(x, p)
    x1, v1, x2, v2, _, _, _, _, _, z13, z23, z14, z24, m = parts
    return (_stack([x1, v1, z13, z14, x2, v2, z23, z24], m), *_a_b(parts, p))


def _a_b(parts: tuple, p: Params) -> tuple[np.ndarray, np.ndarray]:
    x1, v1, x2, v2, x3, x4, M, S, C, z13, z23, z14, z24, m = parts
    h1, h2, h3, h4, h6, k1, k2 = p.h1, p.h2, p.h3, p.h4, p.h6, p.k1, p.k2
    a1 = (6 * h2 * C * (v2**2 * z13 + v1 * v2 * z23)
          + h2 * S * (3 * v2 * z14 + 3 * z13 * z23 + v1 * z24 - 4 * v1 * v2**3)
          - k1 * z13 + (k1**2 / h3) * (x1 - x3)) / M
    a2 = -h1 * (k2 * z23 - (k2**2 / h4) * (x2 - x4)
                - h6 * (m.cos(x2) * v2**2 + m.sin(x2) * z23)
                - 2 * h2 * S * v1**2 * v2**2 + 4 * h2 * C * v1 * v2 * z13
                + h2 * C * v1**2 * z23 + h2 * S * (z13**2 + v1 * z14))
    b1 = k1 / (h3 * M)
    if m is math:
        return np.array([a1, a2]), np.array([b1, h1 * k2 / h4])
    b2 = np.broadcast_to(h1 * k2 / h4, np.shape(b1))
    return np.stack([a1, a2], -1), np.stack([b1, b2], -1)


def input_gain(y: np.ndarray, p: Params) -> np.ndarray:
    """in: y = [x1, x2] (…, 2).  out: b (…, 2) — depends on the output only (b̄ of IOLTDC)."""
    x2 = np.asarray(y)[..., 1]
    b1 = p.k1 / (p.h3 * (p.h5 + p.h2 * np.cos(x2) ** 2))
    return np.stack([b1, np.broadcast_to(p.h1 * p.k2 / p.h4, np.shape(b1))], -1)


def jacobian(x: np.ndarray, p: Params) -> np.ndarray:
    """in: x (8,).  out: ∂v/∂x (8×8), exact to round-off by complex-step differentiation
    (the observability matrix Q of eq. 2, rows ordered as z)."""
    return jac(v, x, p)


def transformability(p: Params, n_samples: int = 200, seed: int = 0,
                     scale: np.ndarray | None = None) -> dict:
    """in: parameters, how many random states to sample.  out: ``{"min_rank", "samples",
    "max_condition", "need"}`` — the GOBCF transformability test of eq. 2
    (:func:`tdo_mj.parts.robots.observability.rank_test`) over angles ±π and rates ±3 rad/s."""
    scale = np.array([np.pi, 3, np.pi, 3, np.pi, 3, np.pi, 3]) if scale is None else scale
    return rank_test(v, p, scale, n_samples, seed)
