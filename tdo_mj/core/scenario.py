"""Scenario files: a safe YAML loader into a typed, documented schema (scenarios/README.md).

Every user mistake is one :class:`UserError` naming the key path and what was expected,
e.g. ``observer.alpha[1]: must be in (0, 1), got 1.2``; all checks run before anything
runs or is written.
"""

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from tdo_mj.base import schema
from tdo_mj.base.errors import UserError
from tdo_mj.base.paths import resolve
from tdo_mj.base.schema import REQUIRED, P, short, unknown_key
from tdo_mj.base.schema import num as _num
from tdo_mj.base.schema import nums as _nums
from tdo_mj.base.schema import tname as _tname
from tdo_mj.parts import registry
from tdo_mj.parts.plants.mujoco_plant import custom_numeric, load_model, model_kind
from tdo_mj.parts.robots import ROBOTS, Robot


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

SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class ObserverSpec:
    """A variant's observer: its registered kind and validated parameters."""

    kind: str  # a registered observer kind (tdo_mj.parts.registry)
    params: dict[str, Any] = field(default_factory=dict)
    gains_label: str = ""  # "paper" or "design poles …" (for reports)
    entry: dict[str, Any] = field(default_factory=dict)  # the YAML entry as given


@dataclass
class Variant:
    name: str
    observer: ObserverSpec


@dataclass
class Friction:
    coulomb: list[float] | None = P("Coulomb friction per link (MuJoCo `frictionloss`), N m",
                                    "numbers", None, length="q", lo=0)
    viscous: list[float] | None = P("viscous damping per link (MuJoCo `damping`), N m s/rad",
                                    "numbers", None, length="q", lo=0)


@dataclass
class PlantSection:
    model: Path = P("an MJCF declaring `<custom><text name=\"tdo_mj.kind\">` (one of "
                    "`assets/*.xml`)", "path", type_doc="path")
    backend: str = P("MuJoCo physics, or the robot's equations integrated by RK4", "choice",
                     "mujoco", choices=("mujoco", "analytic"))
    params: str | None = P("analytic only: the printed set (`paper`) or the MJCF's identified "
                           "one; MuJoCo always simulates the model's own", "choice", None,
                           choices=("paper", "model"), default_doc="`paper` (analytic)")
    physics_dt: float | None = P("physics step, s; must divide 1/`control.rate` into a whole "
                                 "number", "number", None, lo=0, lo_open=True, hi=0.1,
                                 default_doc="the MJCF's")
    integrator: str | None = P("MuJoCo integrator", "choice", None,
                               choices=("RK4", "implicitfast", "implicit", "Euler"),
                               default_doc="the MJCF's")
    friction: Friction | None = P("unmodelled joint friction (MuJoCo backend)", "section", None,
                                  section=Friction, default_doc="off")


@dataclass
class ControlSection:
    rate: float = P("control rate, Hz (L = 1/rate)", "number", 1000.0, lo=1e-3, hi=1e6)
    torque_limit: list[float] | None = P("symmetric motor-torque clamp per input", "numbers",
                                         None, length="q", lo=0, lo_open=True)


@dataclass
class ReferenceSection:
    kind: str = P("a step through a reference model, or a sinusoid", "choice",
                  choices=("step", "sine"))
    target: list[float] | None = P("step (required): final outputs, rad", "numbers", None,
                                   length="q")
    model_poles: list[float] | None = P("step (required): reference model Π(−p)/Π(s−p), "
                                        "giving y_d … y_d⁽ⁿ⁾", "numbers", None, length="n",
                                        lo=-schema.POLE_LIMIT, hi=0, hi_open=True)
    amplitude: list[float] | None = P("sine (required): A in offset + A sin(2πft)", "numbers",
                                      None, length="q")
    frequency_hz: list[float] | None = P("sine (required): f, Hz", "numbers", None,
                                         length="q", lo=0)
    offset: list[float] | None = P("sine: offset (default y(0))", "numbers", None, length="q")

    _ONLY: ClassVar[dict] = {"step": ("target", "model_poles"),
                             "sine": ("amplitude", "frequency_hz", "offset")}

    def check(self) -> None:
        """Each kind's own keys: required ones given, the other kind's absent."""
        for kind, keys in self._ONLY.items():
            for k in keys:
                given = getattr(self, k) is not None
                if kind != self.kind and given:
                    raise UserError(f"reference.{k}: only with kind: {kind}")
                if kind == self.kind and not given and k != "offset":
                    raise UserError(f"reference.{k}: required with kind: {kind}")


@dataclass
class ResolverSection:
    counts_per_rev: int = P("resolver counts per revolution", "integer", lo=1)
    gear: list[float] | None = P("gear ratio between the resolver and the joint", "numbers",
                                 None, length="q", lo=0, lo_open=True, default_doc="all 1")
    side: str = P("a motor-side resolver has joint quantum 2π/(counts·gear)", "choice",
                  "motor", choices=("motor", "joint"))


@dataclass
class SensorSection:
    resolver: ResolverSection | None = P("quantisation of the measured outputs", "section",
                                         None, section=ResolverSection,
                                         default_doc="none (exact)")
    noise_std: list[float] | None = P("additive Gaussian noise per output (rad), before "
                                      "quantisation", "numbers", None, length="q", lo=0,
                                      default_doc="all 0")
    delay: int = P("whole samples of measurement delay", "integer", 0, lo=0)
    seed: int = P("seeds the sensor's numpy Generator (via SeedSequence)", "integer", 0, lo=0)


@dataclass
class ControllerSection:
    """``kind`` and ``model_scale``; every other key is a parameter of the kind."""

    kind: str = P("a registered controller kind (see below)", "any", type_doc="name")
    model_scale: float = P("every inertia of the controller's model × this (the robot's "
                           "`scale`); the paper's 30 % case is 0.7", "number", 1.0, lo=1e-3,
                           hi=1e3)
    params: dict = field(default_factory=dict)


@dataclass
class DivergenceSection:
    max_abs_state: float = P("a variant stops, marked diverged, when any |state| exceeds it or "
                             "turns non-finite", "number", 1e6, lo=0, lo_open=True,
                             default_doc="`1e6`")


def safe_name(v: Any, path: str, where: Any = None) -> str:
    """out: v, a name that is safe as a folder or file name (≤ 100 characters)."""
    if not isinstance(v, str) or not SAFE_NAME.fullmatch(v) or len(v) > 100:
        raise UserError(f"{path}: expected up to 100 letters, digits, '_', '-', '.', got "
                        f"{short(v)}")
    return v


def _initial_state(v: Any, path: str, where: registry.Where) -> str | list[float]:
    robot = where.robot
    if isinstance(v, str):
        if v not in robot.initial_states:
            raise UserError(f"{path}: expected {', '.join(robot.initial_states)} or "
                            f"{robot.n_state} numbers (for the {robot.name}), got {short(v)}")
        return v
    return _nums(v, path, length=robot.n_state)


def _hardware(v: Any, path: str, where: registry.Where) -> str | None:
    """out: the name of one of the robot's hardware profiles (docs/theory.md §17), or None."""
    names = [h.name for h in where.robot.hardware]
    if v is None or v in names:
        return v
    raise UserError(f"{path}: expected {' or '.join(names) or 'nothing'} (the "
                    f"{where.robot.name}'s hardware profiles), got {short(v)}")


HARDWARE_KEYS = (("control", "torque_limit"), ("sensor", "resolver"), ("sensor", "noise_std"))


def _controller(v: Any, path: str, where: registry.Where) -> ControllerSection:
    """in: the controller entry.  out: its kind, model scale and the kind's parameters."""
    if not isinstance(v, dict):
        raise UserError(f"{path}: expected a mapping, got {_tname(v)}")
    kind = registry.lookup("controller", v.get("kind"), f"{path}.kind", where.robot)
    scale = schema.field_value(ControllerSection, "model_scale", v.get("model_scale", 1.0),
                               f"{path}.model_scale")
    params = registry.parse_params(
        kind, {k: x for k, x in v.items() if k not in ("kind", "model_scale")}, path, where)
    return ControllerSection(kind.name, float(scale), params)


def _variants(vs: Any, path: str, where: registry.Where) -> list[Variant]:
    if not isinstance(vs, list) or not vs:
        raise UserError(f"{path}: expected a non-empty list")
    out, names = [], set()
    for i, v in enumerate(vs):
        vm = YamlMap(v, f"{path}[{i}]")
        vname = safe_name(vm.get("name", required=True), f"{path}[{i}].name")
        if vname in names:
            raise UserError(f"{path}[{i}].name: {vname!r} appears twice")
        names.add(vname)
        out.append(Variant(vname, _observer(vm.get("observer", required=True),
                                            f"{path}[{i}].observer", where)))
        vm.done()
    return out


def _observer(o: Any, path: str, where: registry.Where) -> ObserverSpec:
    """in: a variant's observer entry.  out: its kind and validated parameters."""
    if not isinstance(o, dict):
        raise UserError(f"{path}: expected a mapping, got {_tname(o)}")
    kind = registry.lookup("observer", o.get("kind"), f"{path}.kind", where.robot)
    params = registry.parse_params(kind, {k: v for k, v in o.items() if k != "kind"}, path,
                                   where)
    return ObserverSpec(kind.name, params, kind.label(params), dict(o))


@dataclass
class Scenario:
    """A validated scenario: one dataclass per section (``scenarios/README.md`` is generated
    from their declarations, :func:`docs_table`)."""

    name: str = P("output folder name (`logs/<name>/`); letters, digits, `_ - .`", "custom",
                  type_doc="string", parse=safe_name)
    description: str = P("free text", "string", "")
    plant: PlantSection = P("the robot and its physics", "section", section=PlantSection)
    initial_state: str | list[float] = P(
        "a named state of the robot's (the arm: `paper` = x of section III.2, `rest` = that "
        "pose with the springs at static equilibrium; SCARA: `rest` = zeros; single flexible "
        "joint: `rest` = link horizontal, held by the spring) or the state in the robot's "
        "order", "custom", "rest", type_doc="name \\| numbers", parse=_initial_state)
    duration: float = P("simulated seconds", "number", lo=0, lo_open=True)
    control: ControlSection = P("the control loop", "section", {}, section=ControlSection,
                                default_doc="")
    reference: ReferenceSection = P("the desired response", "section",
                                    section=ReferenceSection)
    sensor: SensorSection = P("what the observers see", "section", {}, section=SensorSection,
                              default_doc="")
    controller: ControllerSection = P("the control law: `kind`, `model_scale` and the kind's "
                                      "parameters (below)", "custom", type_doc="mapping",
                                      parse=_controller)
    hardware: str | None = P(
        "the robot as built (docs/theory.md §17): a profile's name (`motor`) sets "
        "`control.torque_limit`, `sensor.resolver` and `sensor.noise_std` (give none of them "
        "with it); `tdo-mj run --hardware motor` puts it in place of a file's own",
        "custom", None, type_doc="name", parse=_hardware, default_doc="none (the scenario's "
        "own: the paper's idealisation)")
    divergence: DivergenceSection = P("when a variant counts as diverged", "section", {},
                                      section=DivergenceSection, default_doc="")
    variants: list[Variant] = P("each `{name, observer: {kind, …}}`", "custom",
                                type_doc="non-empty list", parse=_variants)
    sweep: Any = P("read by `tdo-mj sweep` (sweeps/README.md); `tdo-mj run` ignores it", "any",
                   None)
    source: str = ""  # the YAML text as given
    path: Path | None = None
    kind: str = ""  # the robot, from the model (a key of models.ROBOTS)
    model_dt: float = 0.0  # the MJCF's own physics step, read when the model was compiled
    u_nominal: list[float] | None = None  # the MJCF's declared motor torques (tdo_mj.u_max)

    @property
    def robot(self) -> Robot:
        return ROBOTS[self.kind]

    @property
    def L(self) -> float:
        """out: the control period, s."""
        return 1.0 / self.control.rate

    @property
    def N(self) -> int:
        """out: the number of ticks (t = 0 … duration)."""
        return round(self.duration / self.L) + 1

    @property
    def physics_dt(self) -> float:
        """out: the physics step the run uses: plant.physics_dt, or the MJCF's."""
        return self.plant.physics_dt if self.plant.physics_dt is not None else self.model_dt

    def n_sub(self, physics_dt: float) -> int:
        """out: physics steps per control period (validated to be whole at load)."""
        return round(self.L / physics_dt)

    @property
    def seed(self) -> int:
        return self.sensor.seed


class YamlMap:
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

    def choice(self, key: str, options: tuple[str, ...], default: Any = ...) -> Any:
        v = self.get(key, default)
        if v is default and default is not ...:
            return v
        if v not in options:
            raise UserError(f"{self._p(key)}: expected one of {', '.join(options)}, got "
                            f"{short(v)}")
        return v

    def sub(self, key: str, default: Any = ...) -> "YamlMap | None":
        v = self.get(key, default)
        if v is None:
            return None
        return YamlMap(v, self._p(key))

    def done(self) -> None:
        extra = [k for k in self.d if k not in self.seen]
        if extra:
            raise UserError(unknown_key(self.path, extra[0], list(self.seen)))




def read_yaml(path: str | Path, what: str = "scenario") -> tuple[str, Any]:
    """in: a YAML file's path, what it should be (for the messages).  out: (its text, the
    document). UserError (one line naming the file) when it is missing, too large, not
    UTF-8, not YAML, or nested too deeply; every read of a user's YAML file goes here."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: no such {what} file")
    if p.stat().st_size > MAX_FILE_BYTES:
        raise UserError(f"{p}: {p.stat().st_size / 2**20:.0f} MB is not a {what} file (limit "
                        f"{MAX_FILE_BYTES // 2**20} MB)")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise UserError(f"{p}: not UTF-8 text (byte {e.start}: {e.reason})") from None
    except OSError as e:
        raise UserError(f"{p}: cannot read ({e.strerror})") from None
    try:
        data = yaml.load(text, Loader=YamlLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise UserError(f"{p}{where}: not valid YAML "
                        f"({short(str(getattr(e, 'problem', e)), 80)})") from None
    except RecursionError:
        raise UserError(f"{p}: nested too deeply to be a {what}") from None
    if _too_deep(data, MAX_DEPTH):
        raise UserError(f"{p}: nested too deeply to be a {what} (more than {MAX_DEPTH} "
                        f"levels)")
    return text, data


def _too_deep(data: Any, limit: int) -> bool:
    """in: a YAML document, a depth.  out: whether any value lies more than ``limit``
    mappings or lists deep. Iterative, and each (node, depth) is visited once, so an alias
    bomb or a self-referencing anchor costs no more than its distinct nodes."""
    stack, seen = [(data, 0)], set()
    while stack:
        node, d = stack.pop()
        if not isinstance(node, dict | list) or (id(node), d) in seen:
            continue
        if d >= limit:
            return True
        seen.add((id(node), d))
        items = list(node.keys()) + list(node.values()) if isinstance(node, dict) else node
        stack.extend((x, d + 1) for x in items)
    return False


MAX_DEPTH = 64  # a scenario or sweep is about 6 levels deep; deeper is not one
MAX_FILE_BYTES = 16 * 2**20  # a scenario or sweep file larger than this is not one


def load(path: str | Path, base: Path | None = None, hardware: str | None = None,
         start: str | None = None) -> Scenario:
    """in: a scenario YAML path, optionally the folder its relative paths and plug-in
    modules are looked up in (default: the file's own), a hardware profile to run it on in
    place of its own torque limits and sensor and a named start (:func:`edited`).  out: the
    validated
    Scenario (model compiled, plug-ins imported). Raises UserError for anything wrong,
    naming the key."""
    p = Path(path)
    text, data = _document(p, hardware, start)
    return parse(data, base=p.parent if base is None else Path(base), source=text, path=p)


def _document(p: Path, hardware: str | None, start: str | None) -> tuple[str, dict]:
    """out: (the file's text, its document run on ``hardware`` from ``start``: :func:`edited`
    where either is given) — by :func:`read_yaml`, UserError unless a mapping."""
    text, data = read_yaml(p)
    if not isinstance(data, dict):
        raise UserError(f"{p}: expected a scenario (a YAML mapping), got {_tname(data)}")
    if hardware is not None or start is not None:
        data = edited(data, hardware, start)
    return text, data


def derived(path: str | Path, *, hardware: str | None = None, start: str | None = None,
            duration_scale: float = 1.0, variants: Sequence[str] | None = None,
            edit: Callable[[dict], dict] | None = None) -> Scenario:
    """in: a scenario file and the changes to make to it: a hardware profile and a named
    start (:func:`edited`), a factor on the duration, the variants to keep (by name, in the
    file's order), then ``edit(document) -> document`` for anything else.  out: the
    validated scenario of the changed document (:func:`parse_edited`). The one way the
    applications derive a scenario from a file: read by :func:`read_yaml` (the hardened
    reader), each change applied to the document, then parsed as a user's file is."""
    p = Path(path)
    _, d = _document(p, hardware, start)
    if duration_scale != 1.0 and isinstance(d.get("duration"), int | float):
        d["duration"] = float(d["duration"]) * duration_scale
    if variants is not None and isinstance(d.get("variants"), list):
        d["variants"] = [v for v in d["variants"]
                         if isinstance(v, dict) and v.get("name") in variants]
    if edit is not None:
        d = edit(d)
    return parse_edited(d, p)


def parse_edited(data: dict, path: str | Path) -> Scenario:
    """in: a scenario document edited in code, the file it came from (its relative paths
    and plug-ins are looked up beside it).  out: the validated scenario, its ``source`` the
    document as YAML (what ran: a recording stores it)."""
    p = Path(path)
    text = yaml.safe_dump(data, allow_unicode=True, sort_keys=False)
    return parse(data, base=p.parent, source=text, path=p)


def parse(data: Any, base: Path | None = None, source: str = "",
          path: Path | None = None) -> Scenario:
    """in: the YAML document as Python data, the folder paths are relative to.  out: a
    validated Scenario: the model compiled (it names the robot, whose output count and
    degree the lengths depend on), every section read by its declarations, then the checks
    that join sections."""
    if not isinstance(data, dict):
        raise UserError(f"scenario: expected a mapping, got {_tname(data)}")
    pdata = _section(data, "plant")
    if not isinstance(pdata, dict):
        raise UserError(f"plant: expected a mapping, got {_tname(pdata)}")
    model_path, model, robot = _model(pdata.get("model", ...), base)
    ctl = schema.read(ControlSection, data.get("control") or {}, "control",
                      registry.Where(robot, 1e-3, base))
    sc = schema.read(Scenario, data, "", registry.Where(robot, 1.0 / ctl.rate, base))
    sc.plant.model = model_path
    sc.kind, sc.source, sc.path = robot.name, source, path
    sc.model_dt = float(model.opt.timestep)
    sc.u_nominal = _u_nominal(model, robot.q)
    _plant(sc.plant)
    _check_timing(sc)
    sc.reference.check()
    sen = sc.sensor
    if sen.resolver is not None and sen.resolver.gear is None:
        sen.resolver.gear = [1.0] * robot.q
    if sen.noise_std is None:
        sen.noise_std = [0.0] * robot.q
    if sc.hardware is not None:
        _apply_hardware(sc, data)
    return sc


def _u_nominal(model, q: int) -> list[float] | None:
    """out: the MJCF's ``tdo_mj.u_max`` (q positive numbers), or None."""
    u = custom_numeric(model, "tdo_mj.u_max")
    ok = u is not None and len(u) == q and bool(np.all(np.isfinite(u) & (u > 0)))
    return [float(x) for x in u] if ok else None


def _apply_hardware(sc: Scenario, data: dict) -> None:
    """Puts the named profile's torque limits, resolver and noise in place (docs/theory.md
    §16); UserError when the scenario also gives one of them (which would win is not
    obvious) or the profile takes its limits from an MJCF that declares none."""
    for sec, key in HARDWARE_KEYS:
        if isinstance(data.get(sec), dict) and key in data[sec]:
            raise UserError(f"{sec}.{key}: hardware: {sc.hardware} sets it; give one of them")
    hw = next(h for h in sc.robot.hardware if h.name == sc.hardware)
    limit = hw.torque_limit or sc.u_nominal
    if limit is None:
        raise UserError(f"hardware: {sc.plant.model.name} declares no tdo_mj.u_max with "
                        f"{sc.robot.q} numbers for the profile's torque limits")
    sc.control.torque_limit = [float(x) for x in limit]
    sc.sensor.resolver = ResolverSection(hw.counts_per_rev, list(hw.gear), hw.side)
    sc.sensor.noise_std = hw.noise_std()


def edited(data: dict, hardware: str | None = None, start: str | None = None) -> dict:
    """in: a scenario document, a hardware profile's name, a named initial state (None:
    the document's own).  out: a copy run on that profile (``hardware`` set, the keys a
    profile sets dropped) from that start, named ``<name>-<hardware>``, ``…-from-<start>``
    so its output does not replace the file's own — what ``--hardware`` / ``--start`` run."""
    import copy

    d = copy.deepcopy(data)
    name = d.get("name") if isinstance(d.get("name"), str) else None
    if hardware is not None:
        for sec, key in HARDWARE_KEYS:
            if isinstance(d.get(sec), dict):
                d[sec].pop(key, None)
        d["hardware"] = hardware
        name = name and f"{name}-{hardware}"
    if start is not None:
        d["initial_state"] = start
        name = name and f"{name}-from-{start}"
    if name:
        d["name"] = name[:100]
    return d


def _model(v: Any, base: Path | None):
    """out: (the MJCF's path, the compiled model, its robot)."""
    if v is ...:
        raise UserError("plant.model: required")
    if not isinstance(v, str):
        raise UserError(f"plant.model: expected a file path, got {_tname(v)}")
    model_path = resolve(v, base)
    if not model_path.is_file():
        raise UserError(f"plant.model: no such file {short(v)}")
    try:
        model = load_model(model_path)
    except UserError as e:
        raise UserError(f"plant.model: {e}") from None
    return model_path, model, ROBOTS[model_kind(model, "plant.model")]


def _section(data: dict, key: str) -> Any:
    if key not in data:
        raise UserError(f"{key}: required")
    return data[key]


def _plant(pl: PlantSection) -> None:
    if pl.params is None:
        pl.params = "paper" if pl.backend == "analytic" else "model"
    if pl.backend == "mujoco" and pl.params != "model":
        raise UserError("plant.params: the mujoco backend simulates the model's own "
                        "parameters; 'paper' needs backend: analytic")
    if pl.friction is not None and pl.backend == "analytic":
        raise UserError("plant.friction: only the mujoco backend models friction")


def _check_timing(sc: Scenario) -> None:
    L, dt = sc.L, sc.physics_dt
    n_sub = L / dt
    if abs(n_sub - round(n_sub)) > 1e-9 * n_sub or round(n_sub) < 1:
        raise UserError(f"plant.physics_dt: must divide the control period 1/rate = {L:g} s "
                        f"into a whole number of steps, got {dt:g} s ({n_sub:.6g} steps)")
    if sc.duration < L:
        raise UserError(f"duration: must be at least one control period ({L:g} s), "
                        f"got {sc.duration}")
    if sc.sensor.delay >= sc.N:
        raise UserError(f"sensor.delay: must be shorter than the run ({sc.N} ticks), got "
                        f"{sc.sensor.delay}")




def _cell(text: str) -> str:
    """out: text safe in a Markdown table cell (a bare | would split it)."""
    return text.replace("|", "\\|")


def docs_table() -> str:
    """out: the Markdown field table of ``scenarios/README.md``: every key of every
    section, then every registered observer and controller kind with its parameters —
    generated from the declarations that validate them."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    extra = {"controller": schema.rows(ControllerSection, "controller."),
             "variants": [("variants[i].name", schema.Param("", "the variant's name (its "
                                                            "recording and column)", "string")),
                          ("variants[i].observer", schema.Param(
                              "", "`kind` (below) and that kind's parameters", "mapping"))]}
    for key, p in schema.rows(Scenario):
        if not (p.type == "section" and p.default_doc == "" and p.default is not REQUIRED):
            lines.append(f"| `{key}` | {p.describe_type()} | {p.describe_default()} | "
                         f"{_cell(p.doc)} |")
        for k2, p2 in extra.get(key, ()):
            lines.append(f"| `{k2}` | {p2.describe_type()} | {p2.describe_default()} | "
                         f"{_cell(p2.doc)} |")
    for role, base in (("controller", "controller"), ("observer", "variants[i].observer")):
        lines += ["", f"### {role} kinds (`{base}.kind`)", "",
                  "| kind | robots | parameters | what it is |", "|---|---|---|---|"]
        for k in registry.kinds(role).values():
            robots = ", ".join(r for r, rb in ROBOTS.items() if k.for_robot(rb))
            robots += f" (needs {_cell(k.needs)})" if k.needs else ""
            ps = "<br>".join(f"`{p.name}`: {p.describe_type()}, {p.describe_default()} — "
                             f"{_cell(p.doc)}" for p in k.params) or "—"
            lines.append(f"| `{k.name}` | {robots} | {ps} | {_cell(k.doc)} |")
    return "\n".join(lines) + "\n"
