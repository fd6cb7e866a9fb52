"""Checking YAML values against declared types and bounds: the one place every scenario,
kind parameter and sweep value is validated, so every error reads the same —
``observer.alpha[1]: must be in (0, 1), got 1.2``."""

import copy
import difflib
import reprlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

from tdo_mj.base.errors import UserError

REQUIRED = object()  # a Param's default when the key must be given
# rad/s: the largest |pole| any pole list takes — 3·10⁵ times the Nyquist rate (π·10³ rad/s)
# of a 1 kHz loop; far beyond it the gain designs' coefficients (products of n + 1 poles) lose
# their digits (no design is found from about 1e20) and then overflow
POLE_LIMIT = 1e9


@dataclass(frozen=True)
class Param:
    """One YAML parameter of a kind. ``type`` is ``number``, ``integer``, ``numbers`` (a
    list; ``length`` an int, or ``"q"`` / ``"n"`` / ``"n+1"`` from the robot), ``string``,
    ``mapping``, ``choice`` (one of ``choices``), ``path`` (a file, resolved beside the
    scenario), ``section`` (a nested mapping read into the dataclass ``section``), ``any``,
    or ``custom`` (then ``parse(value, path, where)`` validates it). ``doc`` is its line in
    the docs; bounds are inclusive unless ``lo_open`` / ``hi_open``."""

    name: str
    doc: str
    type: str = "number"
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    length: int | str | None = None
    parse: Callable[[Any, str, Any], Any] | None = None
    type_doc: str = ""  # how the docs show a custom type
    choices: tuple = ()
    section: Any = None  # a section dataclass
    default_doc: str = ""  # how the docs show the default, where repr would not do

    def describe_type(self) -> str:
        """out: the type column of the docs table."""
        if self.type_doc:
            return self.type_doc
        if self.type == "choice":
            return " \\| ".join(f"`{c}`" for c in self.choices)
        t = {"numbers": "numbers", "integer": "integer", "section": "mapping"}.get(self.type,
                                                                                 self.type)
        if self.length is not None:
            t = f"{self.length} {t}"
        b = self.describe_bounds()
        return f"{t} {b}" if b else t

    def describe_default(self) -> str:
        """out: the default column of the docs table."""
        if self.default_doc:
            return self.default_doc
        if self.default is REQUIRED:
            return "required"
        if self.default is None:
            return "none"
        if self.default == "":
            return '`""`'
        return f"`{self.default}`"

    def describe_bounds(self) -> str:
        """out: the bounds in the notation of the error messages, or ''."""
        if self.lo is None and self.hi is None:
            return ""
        return bounds_text(self.lo, self.hi, self.lo_open, self.hi_open)


def P(doc: str, type: str = "number", default: Any = REQUIRED, **kw: Any) -> Any:
    """out: a dataclass field declared by a :class:`Param` (the reader fills every field)."""
    return field(default=None, metadata={"param": Param("", doc, type, default, **kw)})


def params_of(cls: type) -> dict[str, Param]:
    """out: {field name: its Param} of a section dataclass."""
    return {f.name: replace(f.metadata["param"], name=f.name) for f in fields(cls)
            if "param" in f.metadata}


def read(cls: type, data: Any, path: str, where: Any) -> Any:
    """in: a section dataclass, the YAML mapping, its key path, what lengths depend on.
    out: the section, every value checked by its Param; UserError names the key for a
    missing, unknown or bad one."""
    if not isinstance(data, dict):
        raise UserError(f"{path or 'scenario'}: expected a mapping, got {tname(data)}")
    ps = params_of(cls)
    for k in data:
        if k not in ps:
            raise UserError(unknown_key(path, k, list(ps)))
    vals = {}
    for name, p in ps.items():
        key = f"{path}.{name}" if path else name
        v = data.get(name)
        if name not in data or (v is None and p.default is not REQUIRED):
            if p.default is REQUIRED:
                raise UserError(f"{key}: required")
            d = copy.deepcopy(p.default)
            vals[name] = read(p.section, d, key, where) if p.type == "section" and d is not None \
                else d
        else:
            vals[name] = value(p, v, key, where)
    return cls(**vals)


def value(p: Param, v: Any, key: str, where: Any) -> Any:
    """out: one YAML value checked against its Param."""
    if p.type == "section":
        return read(p.section, v, key, where)
    if p.type == "choice":
        if v not in p.choices:
            raise UserError(f"{key}: expected one of {', '.join(map(str, p.choices))}, got "
                            f"{short(v)}")
        return v
    if p.type == "custom":
        return p.parse(v, key, where)
    if p.type == "any":
        return v
    if p.type == "path":
        if not isinstance(v, str):
            raise UserError(f"{key}: expected a file path, got {tname(v)}")
        return v
    return check_value(v, key, p, where)


def field_value(cls: type, name: str, v: Any, key: str) -> Any:
    """in: a section dataclass, one of its fields, a value, the key (or CLI option) to name.
    out: v checked by that field's Param — a CLI option that sets a scenario key (``--rates``
    sets ``control.rate``) takes exactly the values the key does."""
    return value(params_of(cls)[name], v, key, None)


def rows(cls: type, prefix: str = "") -> list[tuple[str, Param]]:
    """out: (dotted key, Param) of every field of a section, nested sections expanded."""
    out = []
    for name, p in params_of(cls).items():
        key = f"{prefix}{name}"
        out.append((key, p))
        if p.type == "section":
            out += rows(p.section, f"{key}.")
    return out


def tname(v: Any) -> str:
    """out: a YAML-ish name of a value's type ("a mapping", "a string", …)."""
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
            type(None): "nothing"}.get(type(v), type(v).__name__)


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple, _REPR.maxset = 3, 4, 4, 4, 4
_REPR.maxstring, _REPR.maxother = 80, 40


def short(v: Any, n: int = 60) -> str:
    """out: a repr of v of at most n characters (an error quotes no more of a value; the
    repr itself is bounded in depth and width, so a YAML alias bomb costs nothing)."""
    s = _REPR.repr(v)
    return s if len(s) <= n else s[:n - 1] + "…"


def bounds_text(lo, hi, lo_open=False, hi_open=False) -> str:
    """in: bounds (either may be None) and whether each is open.  out: e.g. "in (0, 1]"."""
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
    if isinstance(v, int) and abs(v) > 2**53:
        raise UserError(f"{path}: {short(v, 30)} is too large")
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
    """in: a YAML value, its key path, its declaration (:class:`tdo_mj.parts.registry.Param`).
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
