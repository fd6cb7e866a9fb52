"""Scenario files: a safe YAML loader into a typed, documented schema (scenarios/README.md).

Every user mistake is one :class:`UserError` naming the key path and what was expected,
e.g. ``observer.alpha[1]: must be in (0, 1), got 1.2``; all checks run before anything
runs or is written.
"""

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tdo_mj import registry
from tdo_mj.errors import UserError
from tdo_mj.models import ROBOTS, Robot
from tdo_mj.paths import resolve
from tdo_mj.schema import num as _num
from tdo_mj.schema import nums as _nums
from tdo_mj.schema import short, unknown_key
from tdo_mj.schema import tname as _tname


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
    kind: str  # a registered observer kind (tdo_mj.registry)
    params: dict[str, Any] = field(default_factory=dict)  # its validated parameters
    gains_label: str = ""  # "paper" or "design poles …" (for reports)
    entry: dict[str, Any] = field(default_factory=dict)  # the YAML entry as given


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
    controller: str  # a registered controller kind (tdo_mj.registry)
    controller_params: dict[str, Any]
    model_scale: float
    max_abs_state: float
    variants: list[Variant]
    source: str = ""  # the YAML text as given
    path: Path | None = None
    kind: str = field(default="")  # the robot, from the model (a key of models.ROBOTS)

    @property
    def robot(self) -> "Robot":
        return ROBOTS[self.kind]

    @property
    def poles(self) -> list[float] | None:
        """out: the controller's tracking poles, where its kind has them."""
        return self.controller_params.get("poles")

    @property
    def L(self) -> float:
        """out: the control period, s."""
        return 1.0 / self.rate

    @property
    def N(self) -> int:
        """out: the number of ticks (t = 0 … duration)."""
        return round(self.duration / self.L) + 1

    def n_sub(self, physics_dt: float) -> int:
        """out: physics steps per control period (validated to be whole at load)."""
        return round(self.L / physics_dt)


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
            raise UserError(f"{self._p(key)}: expected one of {', '.join(options)}, got "
                            f"{short(v)}")
        return v

    def sub(self, key: str, default: Any = ...) -> "_Map | None":
        v = self.get(key, default)
        if v is None:
            return None
        return _Map(v, self._p(key))

    def done(self) -> None:
        extra = [k for k in self.d if k not in self.seen]
        if extra:
            raise UserError(unknown_key(self.path, extra[0], list(self.seen)))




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
    if not isinstance(name, str) or not _NAME.fullmatch(name):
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
    robot = ROBOTS[kind]
    N_OUT = robot.q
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
        if backend == "analytic":
            raise UserError("plant.friction: only the mujoco backend models friction")
    pl.done()

    init = top.get("initial_state", "rest")
    n_state = robot.n_state
    if isinstance(init, str):
        named = list(robot.initial_states)
        if init not in named:
            raise UserError(f"initial_state: expected {', '.join(named)} or {n_state} numbers "
                            f"(for the {kind}), got {short(init)}")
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

    n_deg = robot.order
    ref = _reference(top.sub("reference"), n_deg, N_OUT)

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

    where = registry.Where(robot, L, base)
    cdata = top.get("controller", required=True)
    if not isinstance(cdata, dict):
        raise UserError(f"controller: expected a mapping, got {_tname(cdata)}")
    ckind = registry.lookup("controller", cdata.get("kind"), "controller.kind", robot).name
    scale = _num(cdata.get("model_scale", 1.0), "controller.model_scale", lo=0, lo_open=True)
    cparams = registry.parse_params(
        registry.kinds("controller")[ckind],
        {k: v for k, v in cdata.items() if k not in ("kind", "model_scale")}, "controller",
        where)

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
        if not isinstance(vname, str) or not _NAME.fullmatch(vname):
            raise UserError(f"variants[{i}].name: expected letters, digits, '_', '-', got "
                            f"{vname!r}")
        if vname in names:
            raise UserError(f"variants[{i}].name: {vname!r} appears twice")
        names.add(vname)
        obs = _observer(vm.get("observer", required=True), f"variants[{i}].observer", where)
        vm.done()
        variants.append(Variant(vname, obs))
    top.get("sweep", None)  # read by tdo-mj sweep (tdo_mj/sweep/spec.py); run ignores it
    top.done()
    return Scenario(name=name, description=desc, model=model_path, backend=backend,
                    params=params, physics_dt=physics_dt, integrator=integrator,
                    friction_coulomb=coul, friction_viscous=visc, initial_state=init,
                    duration=float(duration), rate=float(rate), torque_limit=tl, reference=ref,
                    counts_per_rev=counts, gear=gear, side=side, noise_std=noise, delay=delay,
                    seed=seed, controller=ckind, controller_params=cparams,
                    model_scale=float(scale), max_abs_state=float(bound), variants=variants,
                    source=source, path=path, kind=kind)


def _reference(r: _Map, n_deg: int, N_OUT: int) -> dict[str, Any]:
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


def _observer(o: Any, path: str, where: registry.Where) -> ObserverSpec:
    """in: a variant's observer entry.  out: its kind and validated parameters."""
    if not isinstance(o, dict):
        raise UserError(f"{path}: expected a mapping, got {_tname(o)}")
    kind = registry.lookup("observer", o.get("kind"), f"{path}.kind", where.robot)
    params = registry.parse_params(kind, {k: v for k, v in o.items() if k != "kind"}, path,
                                   where)
    return ObserverSpec(kind.name, params, kind.label(params), dict(o))
