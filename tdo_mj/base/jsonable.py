"""Plain JSON from the project's results: numpy scalars and arrays' items as numbers, tuples
as lists, complex numbers as [re, im], keys as strings, non-finite numbers as null."""

import math

import numpy as np


def plain(x):
    """in: nested dicts, lists, tuples, numpy scalars, complex.  out: the same as plain
    Python (non-finite floats kept)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def finite(x):
    """out: :func:`plain` of x with every non-finite float as None (strict JSON)."""
    x = plain(x)
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
