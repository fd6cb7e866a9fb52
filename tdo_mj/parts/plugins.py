"""A user's own observer or controller, named in a scenario:

    observer:   {kind: plugin, class: "my_observer:AlphaBetaGamma", params: {…}}
    controller: {kind: plugin, class: "my_law:PD", params: {…}}
    controller: {kind: callback, callback: "my_law:law", poles: […]}   (a plain function)

The module is looked up as a file beside the scenario first (``my_observer.py``), then
among installed packages; it is loaded without touching ``sys.path``. **A scenario that
names a plug-in runs that code like a script**, at validation and in every run.

A plug-in class is built as ``Class(ctx, **params)`` (``ctx``:
:class:`tdo_mj.parts.contracts.Context` — robot, L, lanes, parameters) and keeps the
contract of :mod:`tdo_mj.parts.contracts`. By default it is **single-lane**: 1-D arrays (y
(q,), u_prev (q,), z_hat (nz,), …), and one instance per lane runs in a batch; a class with
``lanes = True`` is built once for all lanes and gets (B, …) arrays. ``PARAMS`` (a tuple of
:class:`tdo_mj.parts.registry.Param`), if present, declares and validates its params;
otherwise they go to ``__init__`` as keywords and a ``TypeError`` or ``ValueError`` there is
reported as a scenario error. An observer with ``get_state`` / ``set_state`` can be
linearised by ``tdo-mj analyze``; ``needs_state = True`` gives it the true plant state (a
reference, like the oracle).
"""

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import short
from tdo_mj.parts.contracts import Context, observer_attr, read_only
from tdo_mj.parts.registry import Kind, Param, Where, parse_params, register

_LOADED: dict[tuple, Any] = {}


def load_object(spec: Any, path: str, base: Path | None, sep: str = ":") -> Any:
    """in: 'module:name', the key path it came from, the scenario's folder.  out: the
    object. The module is ``base/module.py`` if that file exists, else an installed one; its
    name is dotted identifiers, so the file is always inside ``base`` (``..x`` or ``/x`` are
    refused); any failure (also an exit) inside it is one UserError naming ``path``."""
    if not isinstance(spec, str) or spec.count(sep) != 1 or not all(spec.split(sep)):
        raise UserError(f"{path}: expected 'module:name', got {short(spec)}")
    mod, name = spec.split(sep)
    if not all(part.isidentifier() for part in mod.split(".")):  # no path out of the folder
        raise UserError(f"{path}: {short(mod)} is not a module name (dotted Python "
                        f"identifiers: 'my_observer' is my_observer.py beside the scenario)")
    key = (str(base), mod)
    if key not in _LOADED:
        _LOADED[key] = _import(mod, path, base)
    obj = getattr(_LOADED[key], name, None)
    if obj is None:
        raise UserError(f"{path}: {mod!r} has no {name!r}")
    return obj


def _import(mod: str, path: str, base: Path | None):
    file = None if base is None else Path(base) / (mod.replace(".", "/") + ".py")
    try:
        if file is not None and file.is_file():  # by file: sys.path is left alone
            name = f"tdo_mj_plugin_{hashlib.sha1(str(file.resolve()).encode()).hexdigest()[:8]}" \
                   f"_{mod.replace('.', '_')}"
            spec = importlib.util.spec_from_file_location(name, file)
            m = importlib.util.module_from_spec(spec)
            sys.modules[name] = m  # as an import would (dataclasses, pickling look it up)
            try:
                spec.loader.exec_module(m)
            except BaseException:
                sys.modules.pop(name, None)
                raise
            return m
        return importlib.import_module(mod)
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):
            raise
        raise UserError(f"{path}: cannot import {mod!r} ({type(e).__name__}: "
                        f"{short(str(e), 120)})") from None


def guarded(path: str, fn: Callable, *args, **kwargs):
    """out: fn(*args) — a failure (also ``sys.exit``) inside plug-in code becomes one
    UserError naming the plug-in, caused by the failure (``tdo-mj --debug`` prints its
    traceback: the plug-in's own file and line)."""
    try:
        return fn(*args, **kwargs)
    except (KeyboardInterrupt, UserError):
        raise
    except BaseException as e:
        raise UserError(f"{path}: {type(e).__name__}: {short(str(e), 120)}") from e


def put(dst: np.ndarray, value: Any, name: str) -> None:
    """``dst[...] = value`` for a plug-in's output, or ValueError "<name> must have n
    entries, got m" (not numpy's broadcast message)."""
    a = np.asarray(value, dtype=float)
    if a.size != dst.size:
        raise ValueError(f"{name} must have {dst.size} entries, got {a.size}")
    dst[...] = a.reshape(dst.shape)


def check_shape(value: Any, shape: tuple, name: str) -> None:
    """ValueError unless a lane-shaped plug-in's output is an array of ``shape`` (B, n)."""
    got = value.shape if isinstance(value, np.ndarray) else type(value).__name__
    if got != shape:
        raise ValueError(f"{name} must have {shape[-1]} entries per lane: an array of shape "
                         f"{shape}, got {got}")


class _LaneView:
    """A lane-shaped observer as a plug-in law sees it: lane i with 1-D arrays (i None: all
    lanes), read-only (its outputs are what the trace records), the contract's defaults
    for what it leaves out."""

    def __init__(self, obs, i: int | None):
        self._o, self._i = obs, i

    def __getattr__(self, name: str):
        v = observer_attr(self._o, name)
        if not isinstance(v, np.ndarray) or v.ndim == 0:
            return v
        return read_only(v if self._i is None else v[self._i])


class _Guarded:
    """in: a lane-shaped plug-in, its path, its role and the shapes of its outputs
    ({name: (B, n)}).  out: the plug-in with its calls guarded (a failure is one
    UserError), its outputs' shapes checked after each call, an observer's left-out
    attributes at the contract's defaults, a controller handed the observer read-only."""

    def __init__(self, part, path: str, role: str, shapes: dict[str, tuple]):
        self._part, self._path, self.name = part, path, type(part).__name__
        self._role, self._shapes = role, shapes

    def __getattr__(self, name: str):
        observer = self._role == "observer"
        v = observer_attr(self._part, name) if observer else getattr(self._part, name)
        if callable(v) and observer and name in ("reset", "update"):
            return lambda *a, **k: guarded(self._path, self._checked, v, *a, **k)
        if callable(v) and name in ("reset", "get_state", "set_state"):
            return lambda *a, **k: guarded(self._path, v, *a, **k)
        return v

    def _checked(self, fn, *a, **k) -> None:
        fn(*a, **k)
        for name, shape in self._shapes.items():
            check_shape(observer_attr(self._part, name), shape, name)

    def __call__(self, obs, yd, y):
        u = guarded(self._path, self._part, _LaneView(obs, None), yd, y)
        guarded(self._path, check_shape, u, self._shapes["u"], "u")
        return u


class PerLaneObserver:
    """in: B single-lane observer instances.  out: one lane-shaped observer."""

    def __init__(self, parts: list, nz: int, q: int, path: str):
        self.parts, self.path = parts, path
        o = parts[0]
        self.degrees = tuple(getattr(o, "degrees", ()))
        self.needs_state = bool(guarded(path, observer_attr, o, "needs_state"))
        self.input_aware = bool(guarded(path, observer_attr, o, "input_aware"))
        B = len(parts)
        self.z_hat, self.d_hat = np.zeros((B, nz)), np.zeros((B, q))
        self.a_hat = np.zeros((B, q))
        self._xh = guarded(path, observer_attr, o, "x_hat") is not None
        self.x_hat = None
        if all(hasattr(p, "get_state") and hasattr(p, "set_state") for p in parts):
            self.get_state = lambda: np.stack([np.atleast_1d(p.get_state()) for p in parts])
            self.set_state = lambda s: [p.set_state(s[i]) for i, p in enumerate(parts)]

    def _gather(self, i: int, p) -> None:
        put(self.z_hat[i], p.z_hat, "z_hat")
        put(self.d_hat[i], p.d_hat, "d_hat")
        put(self.a_hat[i], observer_attr(p, "a_hat"), "a_hat")
        if self._xh:
            if self.x_hat is None:
                self.x_hat = np.zeros((len(self.parts), np.size(p.x_hat)))
            put(self.x_hat[i], p.x_hat, "x_hat")

    def reset(self, y0, x=None) -> None:
        """in: y0 (B, q), x (B, nx) or None.  Resets every lane's instance."""
        for i, p in enumerate(self.parts):
            guarded(self.path, p.reset, y0[i].copy(), None if x is None else x[i].copy())
            guarded(self.path, self._gather, i, p)

    def update(self, y, u_prev, x=None) -> None:
        """in: y (B, q), u_prev (B, q), x or None.  One update of every live lane's instance
        (a lane whose inputs are no longer finite has stopped: it is left alone)."""
        for i, p in enumerate(self.parts):
            if not (np.isfinite(y[i]).all() and np.isfinite(u_prev[i]).all()):
                continue
            guarded(self.path, p.update, y[i].copy(), u_prev[i].copy(),
                    None if x is None else x[i].copy())
            guarded(self.path, self._gather, i, p)


class PerLaneController:
    """in: B single-lane controller instances (``reset()``, ``__call__(obs, yd, y) -> u``).
    out: one lane-shaped controller."""

    def __init__(self, parts: list, q: int, path: str):
        self.parts, self.path = parts, path
        self.u = np.zeros((len(parts), q))
        if all(hasattr(p, "get_state") and hasattr(p, "set_state") for p in parts):
            self.get_state = lambda: np.stack([np.atleast_1d(p.get_state()) for p in parts])
            self.set_state = lambda s: [p.set_state(s[i]) for i, p in enumerate(parts)]

    def reset(self) -> None:
        """Zero torque; every lane's instance reset."""
        self.u[:] = 0.0
        for p in self.parts:
            guarded(self.path, p.reset)

    def __call__(self, obs, yd, y) -> np.ndarray:
        """in: the lane-shaped observer, yd (B or 1, q, n + 1), y (B, q).  out: u (B, q),
        each live lane's law called on its own 1-D view."""
        for i, p in enumerate(self.parts):
            if not np.isfinite(y[i]).all():
                continue
            lane_yd = yd[i] if len(yd) > 1 else yd[0]
            u = guarded(self.path, p, _LaneView(obs, i), lane_yd, y[i].copy())
            guarded(self.path, self._put, i, u)
        return self.u

    def _put(self, i: int, u) -> None:
        if u is None:
            raise ValueError("the law returned nothing (expected u, one torque per input)")
        put(self.u[i], u, "u")


_NEEDS = {"observer": ("reset", "update"), "controller": ("reset", "__call__")}


def _plugin_class(v: Any, path: str, where: Where, role: str) -> type:
    cls = load_object(v, path, where.base)
    if not isinstance(cls, type):
        raise UserError(f"{path}: {short(v)} is not a class")
    missing = [m for m in _NEEDS[role] if not callable(getattr(cls, m, None))]
    if missing:
        raise UserError(f"{path}: class {cls.__name__} lacks {', '.join(missing)}() (the "
                        f"{role} contract, tdo_mj/parts/contracts.py)")
    return cls


def _check_plugin(role: str):
    def check(params: dict, path: str, where: Where) -> dict:
        cls = _plugin_class(params["class"], f"{path}.class", where, role)
        given = params["params"] or {}
        if not isinstance(given, dict):
            raise UserError(f"{path}.params: expected a mapping, got {type(given).__name__}")
        declared = getattr(cls, "PARAMS", None)
        if declared is not None and (not isinstance(declared, tuple | list) or not all(
                isinstance(p, Param) for p in declared)):
            raise UserError(f"{path}.class: {cls.__name__}.PARAMS must be a tuple of "
                            f"tdo_mj.parts.registry.Param")
        if declared is not None:
            given = parse_params(Kind(role, "plugin", "", tuple(declared), None), given,
                                 f"{path}.params", where)
        r = where.robot  # built once for one lane now: bad params stop the run before it starts
        probe = Context(r, where.L, 1, r.paper, [r.paper], r.paper, where.base, [None])
        guarded(f"{path}.params", _construct, cls, probe, given, f"{path}")
        return {**params, "params": given, "cls": cls}

    return check


def _construct(cls: type, ctx: Context, params: dict, path: str):
    try:
        return cls(ctx, **params)
    except (TypeError, ValueError) as e:
        raise UserError(f"{path}.params: {cls.__name__} rejects its params ({e})") from None


def _build(role: str):
    def build(params: list[dict], ctx: Context):
        path = f"{role} plugin {params[0]['class']}"
        cls = params[0]["cls"]
        if getattr(cls, "lanes", False):  # one instance for all lanes (they share params)
            r, B = ctx.robot, ctx.lanes
            shapes = ({"z_hat": (B, r.nz), "d_hat": (B, r.q)} if role == "observer"
                      else {"u": (B, r.q)})
            return _Guarded(guarded(path, _construct, cls, ctx, params[0]["params"], path),
                            path, role, shapes)
        parts = [guarded(path, _construct, cls, ctx.lane(i), p["params"], path)
                 for i, p in enumerate(params)]
        wrap = (PerLaneObserver(parts, ctx.robot.nz, ctx.q, path) if role == "observer"
                else PerLaneController(parts, ctx.q, path))
        wrap.name = cls.__name__
        return wrap

    return build


class _Callback:
    """The ``callback`` kind: ``law(k, t, obs, yd, y, u)`` writes the torques into u (it
    holds u(k−1) on entry); ``obs`` has 1-D ``z_hat``, ``d_hat``, ``a_hat``."""

    def __init__(self, ctx: Context, fn: Callable, path: str):
        self.fn, self.L, self.path = fn, ctx.L, path
        self.u = np.zeros(ctx.q)
        self.k = 0

    def reset(self) -> None:
        self.u[:] = 0.0
        self.k = 0

    def __call__(self, obs, yd, y):
        self.fn(self.k, self.k * self.L, obs, yd, y, self.u)
        self.k += 1
        return self.u


def _build_callback(params: list[dict], ctx: Context) -> PerLaneController:
    path = f"controller.callback {params[0]['callback']}"
    fn = params[0]["fn"]
    return PerLaneController([_Callback(ctx, fn, path) for _ in params], ctx.q, path)


def _check_callback(params: dict, path: str, where: Where) -> dict:
    fn = load_object(params["callback"], f"{path}.callback", where.base)
    if not callable(fn):
        raise UserError(f"{path}.callback: {short(params['callback'])} is not a function")
    return {**params, "fn": fn}


def _plugin_batch_key(p: dict) -> tuple:
    """out: what plug-in lanes of one batch share: the class (and, for a lane-shaped class,
    which is built once, its params)."""
    if getattr(p.get("cls"), "lanes", False):
        return (p["class"], repr(sorted((p["params"] or {}).items())))
    return (p["class"],)


def _class_param(role: str) -> Param:
    return Param("class", f"the {role} class, 'module:Class' (module: a .py file beside the "
                 "scenario, or an installed module)", type="string")


for _role in ("observer", "controller"):
    register(Kind(_role, "plugin", f"a user's own {_role} class (tdo_mj/parts/plugins.py)",
                  (_class_param(_role),
                   Param("params", "keyword arguments of its constructor", type="mapping",
                         default=None)),
                  _build(_role), check=_check_plugin(_role), label=lambda p: p["class"],
                  batch_key=_plugin_batch_key))
register(Kind("controller", "callback", "a plain function law(k, t, obs, yd, y, u) that "
              "writes the torques into u (one lane at a time)",
              (Param("callback", "'module:function'", type="string"),
               Param("poles", "not used by the law (accepted so that older scenarios run)",
                     type="numbers", default=None)),
              _build_callback, check=_check_callback, label=lambda p: p["callback"],
              batch_key=lambda p: (p["callback"],)))
