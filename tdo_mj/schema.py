"""Checking YAML values against declared types and bounds: the one place every scenario,
kind parameter and sweep value is validated, so every error reads the same —
``observer.alpha[1]: must be in (0, 1), got 1.2``."""

import difflib
from typing import Any

from tdo_mj.errors import UserError


def tname(v: Any) -> str:
    """out: a YAML-ish name of a value's type ("a mapping", "a string", …)."""
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
            type(None): "nothing"}.get(type(v), type(v).__name__)


def short(v: Any, n: int = 60) -> str:
    """out: ``repr(v)`` cut to n characters (an error quotes no more of a value)."""
    s = repr(v)
    return s if len(s) <= n else s[:n - 1] + "…"


def bounds_text(lo, hi, lo_open=False, hi_open=False) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '≥'} {lo:g}"
    return f"{'<' if hi_open else '≤'} {hi:g}"


def num(v: Any, path: str, *, lo=None, hi=None, lo_open=False, hi_open=False,
        integer=False) -> float | int:
    """out: v, checked to be a finite number (an integer if asked) within the bounds."""
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and
                                                                  not isinstance(v, int)):
        raise UserError(f"{path}: expected {'an integer' if integer else 'a number'}, got "
                        f"{tname(v)} {short(v)}")
    if v != v or v in (float("inf"), float("-inf")):
        raise UserError(f"{path}: must be finite, got {v}")
    bad_lo = lo is not None and (v < lo or (lo_open and v == lo))
    bad_hi = hi is not None and (v > hi or (hi_open and v == hi))
    if bad_lo or bad_hi:
        raise UserError(f"{path}: must be {bounds_text(lo, hi, lo_open, hi_open)}, got {v}")
    return v


def nums(v: Any, path: str, *, length=None, **kw) -> list[float]:
    """out: v, checked to be a list of numbers (of ``length`` if given)."""
    if not isinstance(v, list):
        raise UserError(f"{path}: expected a list of numbers, got {tname(v)}")
    if length is not None and len(v) != length:
        raise UserError(f"{path}: expected {length} values, got {len(v)}")
    return [float(num(x, f"{path}[{i}]", **kw)) for i, x in enumerate(v)]


def resolve_length(length: int | str | None, where: Any) -> int | None:
    """out: a declared list length, "q" / "n" / "n+1" read from the robot."""
    if length is None or isinstance(length, int):
        return length
    return {"q": where.q, "n": where.n, "n+1": where.n + 1}[length]


def check_value(v: Any, path: str, p: Any, where: Any) -> Any:
    """in: a YAML value, its key path, its declaration (:class:`tdo_mj.registry.Param`).
    out: the checked value."""
    kw = {"lo": p.lo, "hi": p.hi, "lo_open": p.lo_open, "hi_open": p.hi_open}
    if p.type in ("number", "integer"):
        if v is None and p.default is None:
            return None
        return num(v, path, integer=p.type == "integer", **kw)
    if p.type == "numbers":
        if v is None and p.default is None:
            return None
        return nums(v, path, length=resolve_length(p.length, where), **kw)
    if p.type == "string":
        if not isinstance(v, str):
            raise UserError(f"{path}: expected a string, got {tname(v)}")
        return v
    if p.type == "mapping":
        if not isinstance(v, dict):
            raise UserError(f"{path}: expected a mapping, got {tname(v)}")
        return v
    raise ValueError(f"{path}: unknown parameter type {p.type!r}")


def unknown_key(path: str, key: Any, valid: list[str]) -> str:
    """out: the error line for an unknown key, with the closest valid one if any."""
    full = f"{path}.{key}" if path else str(key)
    close = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    full = full if len(full) <= 80 else full[:79] + "…"
    return f"{full}: unknown key{hint}"
