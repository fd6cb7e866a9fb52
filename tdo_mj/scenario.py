"""Scenario files: a safe YAML loader into a typed, documented schema (scenarios/README.md).

Every user mistake is one :class:`UserError` naming the key path and what was expected,
e.g. ``observer.alpha[1]: must be in (0, 1), got 1.2``; all checks run before anything
runs or is written.
"""

import importlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tdo_mj.errors import UserError
from tdo_mj.paths import resolve


class YamlLoader(yaml.SafeLoader):
    """SafeLoader that reads YAML 1.2 floats (``1e4``, ``1.0e-3``), which YAML 1.1 leaves
    as strings."""


YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class ObserverSpec:
    kind: str  # oracle | tdo | tdo-ia | numdiff
    K: list[list[float]] | None = None  # per subsystem (tdo, tdo-ia)
    alpha: list[float] | None = None
    gains_label: str = ""  # "paper" or "design poles …" (for reports)


@dataclass
class Variant:
    name: str
    observer: ObserverSpec


@dataclass
class Scenario:
    name: str
    description: str
    model: Path
    backend: str  # mujoco | analytic
    params: str  # paper | model
    physics_dt: float | None
    integrator: str | None
    friction_coulomb: list[float] | None
    friction_viscous: list[float] | None
    initial_state: str | list[float]  # paper | rest | explicit
    duration: float
    rate: float
    torque_limit: list[float] | None
    reference: dict[str, Any]
    counts_per_rev: int | None
    gear: list[float]
    side: str
    noise_std: list[float]
    delay: int
    seed: int
    controller: str  # iolc | ioltdc | tdc | callback
    poles: list[float]
    model_scale: float
    callback: str | None
    max_abs_state: float
    variants: list[Variant]
    source: str = ""  # the YAML text as given
    path: Path | None = None
    kind: str = field(default="")  # flexarm | scara, from the model


class _Map:
    """A YAML mapping being read: every key must be taken once, the rest are unknown."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise UserError(f"{path or 'scenario'}: expected a mapping, got "
                            f"{_tname(data)}")
        self.d, self.path, self.seen = data, path, set()

    def _p(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def get(self, key: str, default: Any = ..., *, required: bool = False) -> Any:
        self.seen.add(key)
        if key not in self.d:
            if required or default is ...:
                raise UserError(f"{self._p(key)}: required")
            return default
        return self.d[key]

    def num(self, key: str, default: Any = ..., *, lo=None, hi=None, lo_open=False,
            integer=False, required=False) -> Any:
        v = self.get(key, default, required=required)
        if v is None or v is default:
            return v
        return _num(v, self._p(key), lo=lo, hi=hi, lo_open=lo_open, integer=integer)

    def nums(self, key: str, default: Any = ..., *, length=None, lo=None, lo_open=False,
             hi=None, hi_open=False) -> Any:
        v = self.get(key, default)
        if v is None or v is default:
            return v
        return _nums(v, self._p(key), length=length, lo=lo, lo_open=lo_open, hi=hi,
                     hi_open=hi_open)

    def choice(self, key: str, options: tuple[str, ...], default: Any = ...) -> Any:
        v = self.get(key, default)
        if v is default and default is not ...:
            return v
        if v not in options:
            raise UserError(f"{self._p(key)}: expected one of {', '.join(options)}, got {v!r}")
        return v

    def sub(self, key: str, default: Any = ...) -> "_Map | None":
        v = self.get(key, default)
        if v is None:
            return None
        return _Map(v, self._p(key))

    def done(self) -> None:
        extra = [k for k in self.d if k not in self.seen]
        if extra:
            raise UserError(f"{self._p(str(extra[0]))}: unknown key")


def _tname(v: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
            type(None): "nothing"}.get(type(v), type(v).__name__)


def _num(v: Any, path: str, *, lo=None, hi=None, lo_open=False, hi_open=False,
         integer=False) -> float | int:
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and
                                                                  not isinstance(v, int)):
        raise UserError(f"{path}: expected {'an integer' if integer else 'a number'}, got "
                        f"{_tname(v)} {v!r}")
    if v != v or v in (float("inf"), float("-inf")):
        raise UserError(f"{path}: must be finite, got {v}")
    bad_lo = lo is not None and (v < lo or (lo_open and v == lo))
    bad_hi = hi is not None and (v > hi or (hi_open and v == hi))
    if bad_lo or bad_hi:
        if lo is not None and hi is not None:
            want = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        elif lo is not None:
            want = f"{'>' if lo_open else '≥'} {lo:g}"
        else:
            want = f"{'<' if hi_open else '≤'} {hi:g}"
        raise UserError(f"{path}: must be {want}, got {v}")
    return v


def _nums(v: Any, path: str, *, length=None, **kw) -> list[float]:
    if not isinstance(v, list):
        raise UserError(f"{path}: expected a list of numbers, got {_tname(v)}")
    if length is not None and len(v) != length:
        raise UserError(f"{path}: expected {length} values, got {len(v)}")
    return [float(_num(x, f"{path}[{i}]", **kw)) for i, x in enumerate(v)]


N_OUT = 2  # both robots have two outputs


def load(path: str | Path) -> Scenario:
    """in: a scenario YAML path.  out: the validated Scenario (model compiled, callback
    imported). Raises UserError for anything wrong, naming the key."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: no such scenario file")
    text = p.read_text()
    try:
        data = yaml.load(text, Loader=YamlLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise UserError(f"{p}{where}: not valid YAML ({getattr(e, 'problem', e)})") from None
    if not isinstance(data, dict):
        raise UserError(f"{p}: expected a scenario (a YAML mapping), got {_tname(data)}")
    return parse(data, base=p.parent, source=text, path=p)


def parse(data: Any, base: Path | None = None, source: str = "",
          path: Path | None = None) -> Scenario:
    """in: the YAML document as Python data.  out: a validated Scenario."""
    from tdo_mj.plants.mujoco_plant import load_model, model_kind

    top = _Map(data, "")
    name = top.get("name", required=True)
    if not isinstance(name, str) or not _NAME.match(name):
        raise UserError(f"name: expected letters, digits, '_', '-', '.', got {name!r}")
    desc = top.get("description", "")
    if not isinstance(desc, str):
        raise UserError(f"description: expected a string, got {_tname(desc)}")

    pl = top.sub("plant")
    model_s = pl.get("model", required=True)
    if not isinstance(model_s, str):
        raise UserError(f"plant.model: expected a file path, got {_tname(model_s)}")
    model_path = resolve(model_s, base)
    if not model_path.is_file():
        raise UserError(f"plant.model: no such file {model_s!r}")
    try:
        model = load_model(model_path)
    except UserError as e:
        raise UserError(f"plant.model: {e}") from None
    kind = model_kind(model, "plant.model")
    backend = pl.choice("backend", ("mujoco", "analytic"), "mujoco")
    params = pl.choice("params", ("paper", "model"), "paper" if backend == "analytic" else "model")
    if backend == "mujoco" and params != "model":
        raise UserError("plant.params: the mujoco backend simulates the model's own "
                        "parameters; 'paper' needs backend: analytic")
    physics_dt = pl.num("physics_dt", None, lo=0, lo_open=True, hi=0.1)
    integrator = pl.choice("integrator", ("RK4", "implicitfast", "implicit", "Euler"), None)
    fr = pl.sub("friction", None)
    coul = visc = None
    if fr is not None:
        coul = fr.nums("coulomb", None, length=N_OUT, lo=0)
        visc = fr.nums("viscous", None, length=N_OUT, lo=0)
        fr.done()
        if kind != "scara" and backend == "analytic":
            raise UserError("plant.friction: only the mujoco backend models friction")
    pl.done()

    init = top.get("initial_state", "rest")
    n_state = 8 if kind == "flexarm" else 4
    if isinstance(init, str):
        if init not in ("paper", "rest"):
            raise UserError(f"initial_state: expected paper, rest or {n_state} numbers, "
                            f"got {init!r}")
        if init == "paper" and kind != "flexarm":
            raise UserError("initial_state: 'paper' is the arm's (section III.2); use rest")
    else:
        init = _nums(init, "initial_state", length=n_state)

    duration = top.num("duration", required=True, lo=0, lo_open=True)
    ctl = top.sub("control")
    rate = ctl.num("rate", 1000.0, lo=0, lo_open=True)
    tl = ctl.nums("torque_limit", None, length=N_OUT, lo=0, lo_open=True)
    ctl.done()
    L = 1.0 / rate
    dt = physics_dt if physics_dt is not None else float(model.opt.timestep)
    n_sub = L / dt
    if abs(n_sub - round(n_sub)) > 1e-9 * n_sub or round(n_sub) < 1:
        raise UserError(f"plant.physics_dt: must divide the control period 1/rate = {L:g} s "
                        f"into a whole number of steps, got {dt:g} s ({n_sub:.6g} steps)")
    if duration < L:
        raise UserError(f"duration: must be at least one control period ({L:g} s), "
                        f"got {duration}")

    n_deg = 4 if kind == "flexarm" else 2
    ref = _reference(top.sub("reference"), n_deg)

    sen = top.sub("sensor", {})
    res = sen.sub("resolver", None)
    counts, gear, side = None, [1.0] * N_OUT, "motor"
    if res is not None:
        counts = res.num("counts_per_rev", required=True, lo=1, integer=True)
        gear = res.nums("gear", [1.0] * N_OUT, length=N_OUT, lo=0, lo_open=True)
        side = res.choice("side", ("motor", "joint"), "motor")
        res.done()
    noise = sen.nums("noise_std", [0.0] * N_OUT, length=N_OUT, lo=0)
    delay = sen.num("delay", 0, lo=0, integer=True)
    seed = sen.num("seed", 0, lo=0, integer=True)
    sen.done()

    c = top.sub("controller")
    ckind = c.choice("kind", ("iolc", "ioltdc", "tdc", "callback"))
    allowed = {"flexarm": ("iolc", "ioltdc", "callback"), "scara": ("tdc", "callback")}[kind]
    if ckind not in allowed:
        raise UserError(f"controller.kind: {ckind} is not for the {kind}; expected one of "
                        f"{', '.join(allowed)}")
    poles = c.nums("poles", None, length=n_deg, hi=0, hi_open=True)
    if poles is None:
        raise UserError(f"controller.poles: required ({n_deg} negative numbers)")
    scale = c.num("model_scale", 1.0, lo=0, lo_open=True)
    cb = c.get("callback", None)
    if ckind == "callback":
        if not isinstance(cb, str):
            raise UserError("controller.callback: expected 'module:function'")
        _import_callback(cb, base)
    elif cb is not None:
        raise UserError("controller.callback: only with kind: callback")
    c.done()

    dv = top.sub("divergence", {})
    bound = dv.num("max_abs_state", 1e6, lo=0, lo_open=True)
    dv.done()

    vs = top.get("variants", required=True)
    if not isinstance(vs, list) or not vs:
        raise UserError("variants: expected a non-empty list")
    variants, names = [], set()
    for i, v in enumerate(vs):
        vm = _Map(v, f"variants[{i}]")
        vname = vm.get("name", required=True)
        if not isinstance(vname, str) or not _NAME.match(vname):
            raise UserError(f"variants[{i}].name: expected letters, digits, '_', '-', got "
                            f"{vname!r}")
        if vname in names:
            raise UserError(f"variants[{i}].name: {vname!r} appears twice")
        names.add(vname)
        obs = _observer(vm.sub("observer"), f"variants[{i}].observer", n_deg, L)
        vm.done()
        variants.append(Variant(vname, obs))
    top.get("sweep", None)  # read by tdo-mj sweep (tdo_mj/sweep/spec.py); run ignores it
    top.done()
    return Scenario(name=name, description=desc, model=model_path, backend=backend,
                    params=params, physics_dt=physics_dt, integrator=integrator,
                    friction_coulomb=coul, friction_viscous=visc, initial_state=init,
                    duration=float(duration), rate=float(rate), torque_limit=tl, reference=ref,
                    counts_per_rev=counts, gear=gear, side=side, noise_std=noise, delay=delay,
                    seed=seed, controller=ckind, poles=poles, model_scale=float(scale),
                    callback=cb, max_abs_state=float(bound), variants=variants, source=source,
                    path=path, kind=kind)


def _reference(r: _Map, n_deg: int) -> dict[str, Any]:
    kind = r.choice("kind", ("step", "sine"))
    out: dict[str, Any] = {"kind": kind}
    if kind == "step":
        out["target"] = r.nums("target", ...)
        if len(out["target"]) != N_OUT:
            raise UserError(f"reference.target: expected {N_OUT} values, got "
                            f"{len(out['target'])}")
        out["model_poles"] = r.nums("model_poles", ..., length=n_deg, hi=0, hi_open=True)
    else:
        out["amplitude"] = r.nums("amplitude", ..., length=N_OUT)
        out["frequency_hz"] = r.nums("frequency_hz", ..., length=N_OUT, lo=0)
        out["offset"] = r.nums("offset", None, length=N_OUT)
    r.done()
    return out


def _observer(o: _Map, path: str, n_deg: int, L: float) -> ObserverSpec:
    from tdo_mj.observers import design
    from tdo_mj.observers import gains as G

    kind = o.choice("kind", ("oracle", "tdo", "tdo-ia", "numdiff"))
    spec = ObserverSpec(kind)
    if kind in ("tdo", "tdo-ia"):
        g = o.get("gains", required=True)
        if g == "paper":
            if n_deg != 4:
                raise UserError(f"{path}.gains: 'paper' gains are the arm's (n = 4); give "
                                f"poles or K and alpha")
            spec.K = [list(G.K1_PAPER), list(G.K2_PAPER)]
            spec.alpha = [G.ALPHA_PAPER, G.ALPHA_PAPER]
            spec.gains_label = "paper"
        else:
            gm = _Map(g, f"{path}.gains")
            if "poles" in g:
                P = gm.get("poles")
                if not isinstance(P, list) or len(P) != N_OUT:
                    raise UserError(f"{path}.gains.poles: expected {N_OUT} lists of "
                                    f"{n_deg + 1} poles")
                pick = gm.num("pick", 0, lo=0, integer=True)
                spec.K, spec.alpha = [], []
                for i, pp in enumerate(P):
                    pp = _nums(pp, f"{path}.gains.poles[{i}]", length=n_deg + 1, hi=0,
                               hi_open=True)
                    try:
                        sols = design.design(pp, L)
                    except UserError as e:
                        raise UserError(f"{path}.gains.poles[{i}]: {e}") from None
                    if pick >= len(sols):
                        raise UserError(f"{path}.gains.pick: {pick} but only {len(sols)} "
                                        f"solutions")
                    spec.K.append(list(sols[pick].K))
                    spec.alpha.append(sols[pick].alpha)
                spec.gains_label = f"designed from poles {P}"
            else:
                K = gm.get("K", required=True)
                if not isinstance(K, list) or len(K) != N_OUT:
                    raise UserError(f"{path}.gains.K: expected {N_OUT} lists of {n_deg} gains")
                spec.K = [_nums(k, f"{path}.gains.K[{i}]", length=n_deg)
                          for i, k in enumerate(K)]
                spec.alpha = _nums(gm.get("alpha", required=True), f"{path}.gains.alpha",
                                   length=N_OUT, lo=0, lo_open=True, hi=1, hi_open=True)
                spec.gains_label = "explicit"
            gm.done()
    o.done()
    return spec


def _import_callback(spec: str, base: Path | None):
    """in: 'module:function'.  out: the callable; UserError when it does not import."""
    import sys

    if spec.count(":") != 1:
        raise UserError(f"controller.callback: expected 'module:function', got {spec!r}")
    mod, fn = spec.split(":")
    added = False
    if base is not None and str(base) not in sys.path:
        sys.path.insert(0, str(base))
        added = True
    try:
        m = importlib.import_module(mod)
    except Exception as e:  # any import failure is the user's file
        raise UserError(f"controller.callback: cannot import {mod!r} "
                        f"({type(e).__name__}: {e})") from None
    finally:
        if added:
            sys.path.remove(str(base))
    f = getattr(m, fn, None)
    if not callable(f):
        raise UserError(f"controller.callback: {mod!r} has no function {fn!r}")
    return f
