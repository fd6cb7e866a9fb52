"""The registry of observer and controller kinds: what a scenario may name.

Each kind registers its name, its YAML parameters (:class:`Param`: types, bounds,
defaults — the source of the validation errors and of ``scenarios/README.md``), its
builder (lane-shaped part for B lanes) and the sweep axes it derives. Built-in kinds
register from their own modules (``tdo_mj/parts/observers/*.py``,
``tdo_mj/parts/controllers/*.py``) exactly the way a user's do; a user's class is named in a
scenario as
``{kind: plugin, class: "module:Class", params: {…}}`` (:mod:`tdo_mj.parts.plugins`).
"""

import importlib
import pkgutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import REQUIRED, Param, resolve_length, short, unknown_key, value
from tdo_mj.parts.contracts import Context
from tdo_mj.parts.robots.robot import Robot


@dataclass(frozen=True)
class Where:
    """What a parameter's validation may depend on: the robot, the control period, the
    scenario's folder."""

    robot: Robot
    L: float
    base: Any = None

    @property
    def q(self) -> int:
        return self.robot.q

    @property
    def n(self) -> int:
        return self.robot.order


@dataclass(frozen=True)
class Tune:
    """The one parameter a fair comparison tunes (``tdo-mj compare``): ``key`` is a YAML
    parameter of the kind or one of its derived axes (``observer.pole_scale``), searched
    between ``lo`` and ``hi`` on a log scale (whole numbers when ``integer``)."""

    key: str
    lo: float
    hi: float
    integer: bool = False


@dataclass
class Kind:
    """An observer or controller kind.

    ``build(params, ctx)`` gets one validated parameter dict per lane (lanes of one batch
    share the kind and :attr:`batch_key`) and the :class:`~tdo_mj.parts.contracts.Context`, and
    returns one lane-shaped part. ``axes`` maps a derived sweep axis (``observer.alpha``)
    to ``f(entry, value, where) -> entry`` on the YAML entry. ``check(params, path,
    where)`` validates across parameters and may normalise them (e.g. gains → K, α).
    ``tune`` names the parameter a comparison tunes (None: nothing to tune).
    ``for_robot`` is the kind's declared capability: whether it can run on a robot, from
    what the robot's descriptor offers (``Robot.a_b``, ``input_gain_constant``, its
    degrees), with ``needs`` saying it in words — no robot lists the kinds it accepts."""

    role: str  # "observer" | "controller"
    name: str
    doc: str
    params: tuple[Param, ...]
    build: Callable[[list[dict], Context], Any]
    check: Callable[[dict, str, Where], dict] | None = None
    axes: dict[str, Callable[[dict, Any, Where], dict]] = field(default_factory=dict)
    label: Callable[[dict], str] = lambda p: ""
    batch_key: Callable[[dict], tuple] = lambda p: ()
    for_robot: Callable[[Robot], bool] = lambda r: True
    needs: str = ""  # what ``for_robot`` asks of a robot, in words (the refusal says it)
    tune: Tune | None = None


OBSERVERS: dict[str, Kind] = {}
CONTROLLERS: dict[str, Kind] = {}
_TABLES = {"observer": OBSERVERS, "controller": CONTROLLERS}
BUILT_IN = ("tdo_mj.parts.observers", "tdo_mj.parts.controllers")  # one module per kind
_loaded = False
_ORIGIN: dict[tuple[str, str], str] = {}


def register(kind: Kind) -> Kind:
    """in: a kind.  out: the kind, now nameable in scenarios. A name is taken once."""
    table = _TABLES[kind.role]
    if kind.name in table and table[kind.name] is not kind:
        raise ValueError(f"{kind.role} kind {kind.name!r} is registered twice")
    table[kind.name] = kind
    caller = sys._getframe(1).f_globals.get("__name__", "")
    _ORIGIN[(kind.role, kind.name)] = caller  # the module that registered it: its place
    return kind


def kinds(role: str) -> dict[str, Kind]:
    """out: every registered kind of ``role`` ('observer' | 'controller'), built-ins
    first loaded from ``tdo_mj.parts.observers`` and ``tdo_mj.parts.controllers``."""
    global _loaded
    if not _loaded:
        _loaded = True
        mods = []
        for name in BUILT_IN:  # by name, as plug-ins are: every module of each package
            pkg = importlib.import_module(name)
            mods += [f"{pkg.__name__}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)]
        mods.append("tdo_mj.parts.plugins")
        for m in mods:
            importlib.import_module(m)
        # one order whatever was imported first: the built-ins by module, then the others
        rank = {m: i for i, m in enumerate(mods)}
        for t in _TABLES.values():
            items = sorted(t.items(), key=lambda kv: rank.get(
                _ORIGIN.get((kv[1].role, kv[0]), ""), len(rank)))
            t.clear()
            t.update(items)
    return _TABLES[role]


def lookup(role: str, name: Any, path: str, robot: Robot) -> Kind:
    """out: the kind named ``name``; UserError naming ``path`` when there is none or it is
    not for this robot."""
    table = kinds(role)
    usable = [k for k, v in table.items() if v.for_robot(robot)]
    if not isinstance(name, str) or name not in table:
        raise UserError(f"{path}: expected one of {', '.join(usable)}, got {short(name)}")
    if name not in usable:
        why = f" (it needs {table[name].needs})" if table[name].needs else ""
        raise UserError(f"{path}: {name} is not for the {robot.name}{why}; expected one of "
                        f"{', '.join(usable)}")
    return table[name]


def parse_params(kind: Kind, data: dict, path: str, where: Where) -> dict:
    """in: the kind's YAML entry (its keys besides ``kind``).  out: validated parameters,
    defaults filled. UserError names the key path for anything wrong or unknown."""
    out = {}
    for p in kind.params:
        key = f"{path}.{p.name}"
        if p.name not in data:
            if p.default is REQUIRED:
                raise UserError(f"{key}: required")
            out[p.name] = p.default
            continue
        v = data[p.name]
        out[p.name] = p.parse(v, key, where) if p.parse else value(p, v, key, where)
    unknown = [k for k in data if k not in out]
    if unknown:
        raise UserError(unknown_key(path, unknown[0], [p.name for p in kind.params]))
    return kind.check(out, path, where) if kind.check else out


def tune_key(kind: Kind) -> str:
    """out: the kind's tune key as a sweep path (``observer.<name>``): a derived axis of
    the kind or one of its parameters; ValueError when it is neither."""
    t = kind.tune
    path = t.key if t.key.startswith("observer.") else f"observer.{t.key}"
    name = path.removeprefix("observer.")
    if path not in kind.axes and name not in {p.name for p in kind.params}:
        raise ValueError(f"{kind.name}: tune key {t.key!r} is neither a parameter nor a "
                         f"derived axis of the kind")
    return path


def with_tune_value(entry: dict, value: float, where: Where) -> dict:
    """in: an entry of a kind with ``tune``, a value of its tune key.  out: the entry with
    that value set — through the kind's derived axis (``observer.pole_scale``: gains
    redesigned) or as its parameter (a per-output list gets the value for every output);
    whole numbers when the key is ``integer``. UserError when the value admits no entry."""
    kind = kinds("observer")[entry["kind"]]
    path = tune_key(kind)
    v = round(value) if kind.tune.integer else float(value)
    if path in kind.axes:
        return kind.axes[path](dict(entry), v, where)
    name = path.removeprefix("observer.")
    p = next(p for p in kind.params if p.name == name)
    if p.type == "numbers":
        return {**entry, name: [v] * (resolve_length(p.length, where) or where.q)}
    return {**entry, name: v}


__all__ = ["CONTROLLERS", "OBSERVERS", "REQUIRED", "Kind", "Param", "Tune", "Where", "kinds",
           "lookup", "parse_params", "register", "tune_key", "with_tune_value"]
