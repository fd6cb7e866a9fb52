"""A user's own observer or controller, named in a scenario:

    observer:   {kind: plugin, class: "my_observer:AlphaBetaGamma", params: {…}}
    controller: {kind: plugin, class: "my_law:PD", params: {…}}
    controller: {kind: callback, callback: "my_law:law", poles: […]}   (a plain function)

The module is looked up as a file beside the scenario first (``my_observer.py``), then
among installed packages; it is loaded without touching ``sys.path``. **A scenario that
names a plug-in runs that code like a script**, at validation and in every run.

A plug-in class is built as ``Class(ctx, **params)`` (``ctx``: :class:`tdo_mj.parts.Context`
— robot, L, lanes, parameters) and keeps the contract of :mod:`tdo_mj.parts`. By default it
is **single-lane**: 1-D arrays (y (q,), u_prev (q,), z_hat (nz,), …), and one instance per
lane runs in a batch; a class with ``lanes = True`` is built once for all lanes and gets
(B, …) arrays. ``PARAMS`` (a tuple of :class:`tdo_mj.registry.Param`), if present, declares
and validates its params; otherwise they go to ``__init__`` as keywords and a ``TypeError``
or ``ValueError`` there is reported as a scenario error. An observer with ``get_state`` /
``set_state`` can be linearised by ``tdo-mj analyze``; ``needs_state = True`` gives it the
true plant state (a reference, like the oracle).
"""

import importlib
import importlib.util
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tdo_mj.errors import UserError
from tdo_mj.parts import Context
from tdo_mj.registry import Kind, Param, Where, register
from tdo_mj.schema import short

_LOADED: dict[tuple, Any] = {}


def load_object(spec: Any, path: str, base: Path | None, sep: str = ":") -> Any:
    """in: 'module:name', the key path it came from, the scenario's folder.  out: the
    object. The module is ``base/module.py`` if that file exists, else an installed one;
    any failure (also an exit) inside it is one UserError naming ``path``."""
    if not isinstance(spec, str) or spec.count(sep) != 1 or not all(spec.split(sep)):
        raise UserError(f"{path}: expected 'module:name', got {short(spec)}")
    mod, name = spec.split(sep)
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
        if file is not None and file.is_file():
            spec = importlib.util.spec_from_file_location(f"tdo_mj_plugin_{mod}", file)
            m = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(m)
            return m
        return importlib.import_module(mod)
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):
            raise
        raise UserError(f"{path}: cannot import {mod!r} ({type(e).__name__}: "
                        f"{short(str(e), 120)})") from None


def guarded(path: str, fn: Callable, *args, **kwargs):
    """out: fn(*args) — a failure (also ``sys.exit``) inside plug-in code becomes one
    UserError naming the plug-in."""
    try:
        return fn(*args, **kwargs)
    except (KeyboardInterrupt, UserError):
        raise
    except BaseException as e:
        raise UserError(f"{path}: {type(e).__name__}: {short(str(e), 120)}") from None


class _LaneView:
    """One lane of a lane-shaped observer, seen with 1-D arrays (for single-lane laws)."""

    def __init__(self, obs, i: int):
        self._o, self._i = obs, i

    def __getattr__(self, name: str):
        v = getattr(self._o, name)
        return v[self._i] if isinstance(v, np.ndarray) and v.ndim >= 1 else v


class PerLaneObserver:
    """in: B single-lane observer instances.  out: one lane-shaped observer."""

    def __init__(self, parts: list, nz: int, q: int, path: str):
        self.parts, self.path = parts, path
        o = parts[0]
        self.degrees = tuple(getattr(o, "degrees", ()))
        self.needs_state = bool(getattr(o, "needs_state", False))
        self.input_aware = bool(getattr(o, "input_aware", False))
        B = len(parts)
        self.z_hat, self.d_hat = np.zeros((B, nz)), np.zeros((B, q))
        self.a_hat = np.zeros((B, q))
        self._xh = hasattr(o, "x_hat") and getattr(o, "x_hat", None) is not None
        self.x_hat = None
        if all(hasattr(p, "get_state") and hasattr(p, "set_state") for p in parts):
            self.get_state = lambda: np.stack([np.atleast_1d(p.get_state()) for p in parts])
            self.set_state = lambda s: [p.set_state(s[i]) for i, p in enumerate(parts)]

    def _gather(self) -> None:
        for i, p in enumerate(self.parts):
            self.z_hat[i] = p.z_hat
            self.d_hat[i] = p.d_hat
            self.a_hat[i] = getattr(p, "a_hat", p.d_hat)
        if self._xh:
            self.x_hat = np.stack([p.x_hat for p in self.parts])

    def reset(self, y0, x=None) -> None:
        for i, p in enumerate(self.parts):
            guarded(self.path, p.reset, y0[i].copy(), None if x is None else x[i].copy())
        self._gather()

    def update(self, y, u_prev, x=None) -> None:
        for i, p in enumerate(self.parts):
            guarded(self.path, p.update, y[i].copy(), u_prev[i].copy(),
                    None if x is None else x[i].copy())
        self._gather()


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
        self.u[:] = 0.0
        for p in self.parts:
            guarded(self.path, p.reset)

    def __call__(self, obs, yd, y) -> np.ndarray:
        for i, p in enumerate(self.parts):
            lane_yd = yd[i] if len(yd) > 1 else yd[0]
            self.u[i] = guarded(self.path, p, _LaneView(obs, i), lane_yd, y[i].copy())
        return self.u


_NEEDS = {"observer": ("reset", "update"), "controller": ("reset", "__call__")}


def _plugin_class(v: Any, path: str, where: Where, role: str) -> type:
    cls = load_object(v, path, where.base)
    if not isinstance(cls, type):
        raise UserError(f"{path}: {short(v)} is not a class")
    missing = [m for m in _NEEDS[role] if not callable(getattr(cls, m, None))]
    if missing:
        raise UserError(f"{path}: class {cls.__name__} lacks {', '.join(missing)}() (the "
                        f"{role} contract, tdo_mj/parts.py)")
    return cls


def _check_plugin(role: str):
    def check(params: dict, path: str, where: Where) -> dict:
        cls = _plugin_class(params["class"], f"{path}.class", where, role)
        given = params["params"] or {}
        if not isinstance(given, dict):
            raise UserError(f"{path}.params: expected a mapping, got {type(given).__name__}")
        declared = getattr(cls, "PARAMS", None)
        if declared is not None:
            from tdo_mj.registry import parse_params

            given = parse_params(Kind(role, "plugin", "", tuple(declared), None), given,
                                 f"{path}.params", where)
        r = where.robot  # built once for one lane now, so bad params stop the run before it starts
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
        if getattr(cls, "lanes", False):
            return guarded(path, _construct, cls, ctx, params[0]["params"], role)
        parts = [guarded(path, _construct, cls, ctx.lane(i), p["params"], role)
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


def _class_param(role: str) -> Param:
    return Param("class", f"the {role} class, 'module:Class' (module: a .py file beside the "
                 "scenario, or an installed module)", type="string")


for _role in ("observer", "controller"):
    register(Kind(_role, "plugin", f"a user's own {_role} class (tdo_mj/plugins.py)",
                  (_class_param(_role),
                   Param("params", "keyword arguments of its constructor", type="mapping",
                         default=None)),
                  _build(_role), check=_check_plugin(_role), label=lambda p: p["class"],
                  batch_key=lambda p: (p["class"],)))
register(Kind("controller", "callback", "a plain function law(k, t, obs, yd, y, u) that "
              "writes the torques into u (one lane at a time)",
              (Param("callback", "'module:function'", type="string"),
               Param("poles", "not used by the law (accepted so that older scenarios run)",
                     type="numbers", default=None)),
              _build_callback, check=_check_callback, label=lambda p: p["callback"],
              batch_key=lambda p: (p["callback"],)))
