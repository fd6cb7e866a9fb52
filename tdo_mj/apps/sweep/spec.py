"""Sweep files: axes over a base scenario's fields, expanded into members.

A sweep is either a file naming its base (``base: ../scenarios/x.yaml``) or a ``sweep:``
section inside a scenario. Fields (``sweeps/README.md`` documents them with examples)::

    name, base, overrides (dotted path → value, for every member), variants (subset),
    mode: grid | monte_carlo, samples (monte_carlo), seed (random draws),
    axes: [{path, values | range: {start, stop, num | step} | random: {dist, low, high}}],
    record: [best, worst, <member index>…], metric (for best/worst), heatmaps: [{x, y, metric}]

``path`` is a dotted path into the scenario (``controller.model_scale``,
``sensor.resolver.counts_per_rev``, ``sensor.noise_std``; ``variants[2].observer.gains``),
or one of the derived axes ``observer.alpha`` (α of every TDO variant, gains kept),
``observer.pole_scale`` (every TDO variant's error poles × s, gains redesigned) and
``controller.pole_scale`` (tracking poles × s). A scalar given where the scenario holds
two numbers sets both. Every axis value and every member is validated by the scenario
schema before anything runs; errors name the axis.
"""

import copy
import hashlib
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tdo_mj.apps.sweep.columns import metric_names
from tdo_mj.base.errors import UserError
from tdo_mj.base.paths import resolve
from tdo_mj.base.schema import short
from tdo_mj.core import scenario
from tdo_mj.parts import registry

DISTS = ("uniform", "loguniform", "normal", "integers")


@dataclass
class Axis:
    path: str
    values: list | None  # explicit (list or range); None for random
    random: dict | None = None

    @property
    def name(self) -> str:
        return self.path


@dataclass
class Member:
    index: int
    values: dict[str, Any]  # axis path → value
    data: dict  # the member's scenario document
    sc: scenario.Scenario | None = None


@dataclass
class Sweep:
    name: str
    path: Path
    base: Path
    base_data: dict
    axes: list[Axis]
    mode: str
    samples: int | None
    seed: int
    variants: list[str] | None
    record: list
    metric: str
    heatmaps: list[dict]
    members: list[Member] = field(default_factory=list)
    text: str = ""
    duration_scale: float = 1.0
    base_text: str = ""

    def digest(self) -> str:
        """out: a hash of what determines the rows (for resuming)."""
        h = hashlib.sha256(self.text.encode())  # the sweep file and the base scenario's text
        h.update(self.base_text.encode())  # (not the parsed data: a YAML alias bomb
        return h.hexdigest()[:16]  # would expand in a serialisation)


def _set(data: dict, path: str, value, where: str) -> None:
    cur: Any = data
    keys = _split(path, where)
    for k in keys[:-1]:
        if isinstance(k, int):
            if not isinstance(cur, list) or k >= len(cur):
                raise UserError(f"{where}: unknown path {path!r} (no element [{k}])")
            cur = cur[k]
        else:
            if not isinstance(cur, dict):
                raise UserError(f"{where}: unknown path {path!r} ({k!r} is not a mapping)")
            cur = cur.setdefault(k, {})
    last = keys[-1]
    if isinstance(last, int):
        if not isinstance(cur, list) or last >= len(cur):
            raise UserError(f"{where}: unknown path {path!r}")
        cur[last] = value
        return
    if not isinstance(cur, dict):
        raise UserError(f"{where}: unknown path {path!r}")
    old = cur.get(last)
    if (isinstance(old, list) and old and all(isinstance(v, int | float) for v in old)
            and isinstance(value, int | float) and not isinstance(value, bool)):
        value = [value] * len(old)  # one number for every output
    cur[last] = value


def _split(path: str, where: str) -> list:
    out: list = []
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if not name:
            raise UserError(f"{where}: bad path {path!r}")
        out.append(name)
        while rest:
            idx, _, rest = rest.partition("]")
            if not idx.isdigit():
                raise UserError(f"{where}: bad index in path {path!r}")
            out.append(int(idx))
            rest = rest.lstrip("[")
    return out


def _walk(data: dict, keys: list) -> tuple[bool, Any]:
    """out: (found, the value at keys) in nested mappings and lists."""
    cur: Any = data
    for k in keys:
        if isinstance(k, int):
            if not isinstance(cur, list) or k >= len(cur):
                return False, None
        elif not isinstance(cur, dict) or k not in cur:
            return False, None
        cur = cur[k]
    return True, cur


def _exists(data: dict, path: str) -> bool:
    return _walk(data, _split(path, "path"))[0]


def _parent_exists(data: dict, path: str) -> bool:
    found, cur = _walk(data, _split(path, "path")[:-1])
    return found and isinstance(cur, dict)


def derived_axes() -> dict[str, str]:
    """out: {derived axis path: its kinds} — every axis a registered kind derives
    (``observer.alpha``, ``observer.pole_scale``, ``controller.pole_scale``, …)."""
    out: dict[str, list[str]] = {}
    for role in ("observer", "controller"):
        for k in registry.kinds(role).values():
            for ax in k.axes:
                out.setdefault(ax, []).append(k.name)
    return {ax: ", ".join(ks) for ax, ks in out.items()}


def apply(base: dict, values: dict[str, Any], where: str = "sweep",
          folder: Path | None = None) -> dict:
    """in: a scenario document, {axis path: value}, the folder its paths are relative to.
    out: a new document with them set; a derived axis is applied by every entry whose kind
    derives it (the others are kept)."""
    d = copy.deepcopy(base)
    derived = derived_axes()
    for path, v in values.items():
        w = f"{where} ({path} = {short(v)})"
        if path not in derived:
            _set(d, path, _per_output(d, path, v, folder), w)
            continue
        role = path.split(".")[0]
        entries = ([d.get("controller", {})] if role == "controller" else
                   [var.get("observer", {}) for var in d.get("variants", [])])
        for e in entries:
            kind = registry.kinds(role).get(e.get("kind")) if isinstance(e, dict) else None
            if kind is None or path not in kind.axes:
                continue
            try:
                new = kind.axes[path](e, v, _where_of(d, folder))
            except UserError as err:
                raise UserError(f"{w}: {err}") from None
            except (TypeError, ValueError, KeyError) as err:
                raise UserError(f"{w}: expected a number ({type(err).__name__}: "
                                f"{short(str(err), 80)})") from None
            e.clear()
            e.update(new)
    return d


def _per_output(d: dict, path: str, v: Any, folder: Path | None) -> Any:
    """out: v, or a number given for a per-output (or per-derivative) list repeated to that
    list's length, read from the schema and the document's robot."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return v
    from tdo_mj.base import schema

    p = dict(schema.rows(scenario.Scenario)).get(path)
    if p is None or p.type != "numbers" or not isinstance(p.length, str):
        return v
    return [v] * schema.resolve_length(p.length, _where_of(d, folder))


def _where_of(d: dict, folder: Path | None = None) -> registry.Where:
    """out: the robot and control period a document's derived axes need."""
    from tdo_mj.parts.plants.mujoco_plant import load_model, model_kind
    from tdo_mj.parts.robots import ROBOTS

    model = d.get("plant", {}).get("model")
    if not isinstance(model, str):
        raise UserError("plant.model: expected a file path")
    model = str(resolve(model, folder))
    kind = _KINDS.get(model) or model_kind(load_model(model), "plant.model")
    _KINDS[model] = kind
    rate = d.get("control", {}).get("rate", 1000.0)
    if isinstance(rate, bool) or not isinstance(rate, int | float) or rate <= 0:
        raise UserError(f"control.rate: must be > 0, got {rate!r}")
    return registry.Where(ROBOTS[kind], 1.0 / float(rate))


_KINDS: dict[str, str] = {}


def _axis(a: Any, i: int) -> Axis:
    w = f"sweep.axes[{i}]"
    m = scenario.YamlMap(a, w)
    path = m.get("path", required=True)
    if not isinstance(path, str) or not path:
        raise UserError(f"{w}.path: expected a dotted path, got {path!r}")
    kinds = [k for k in ("values", "range", "random") if k in a]
    if len(kinds) != 1:
        raise UserError(f"{w} ({path}): give exactly one of values, range, random")
    if "values" in a:
        vals = m.get("values")
        if not isinstance(vals, list):
            raise UserError(f"{w}.values ({path}): expected a list")
        if not vals:
            raise UserError(f"{w}.values ({path}): empty axis")
        if len(vals) > MAX_AXIS:
            raise UserError(f"{w}.values ({path}): {len(vals)} values; the limit is "
                            f"{MAX_AXIS} per axis")
        m.done()
        return Axis(path, list(vals))
    if "range" in a:
        r = m.sub("range")
        start = r.num("start", required=True)
        stop = r.num("stop", required=True)
        num, step = r.num("num", None, lo=1, integer=True), r.num("step", None, lo=0,
                                                                  lo_open=True)
        scale = r.choice("scale", ("linear", "log"), "linear")
        r.done()
        m.done()
        if (num is None) == (step is None):
            raise UserError(f"{w}.range ({path}): give num or step")
        n = num if step is None else int(np.floor((stop - start) / step + 1e-9)) + 1
        if n > MAX_AXIS:
            raise UserError(f"{w}.range ({path}): {n:.3g} values; the limit is {MAX_AXIS} per "
                            f"axis")
        if step is not None:
            if n < 1:
                raise UserError(f"{w}.range ({path}): empty axis (stop < start)")
            vals = [start + j * step for j in range(n)]
            if all(isinstance(x, int) for x in (start, stop, step)):
                vals = [int(v) for v in vals]
        elif scale == "log":
            if start <= 0 or stop <= 0:
                raise UserError(f"{w}.range ({path}): a log range needs start, stop > 0")
            vals = list(np.geomspace(start, stop, num))
        else:
            vals = list(np.linspace(start, stop, num))
        return Axis(path, [float(v) if isinstance(v, np.floating) else v for v in vals])
    r = m.sub("random")
    dist = r.choice("dist", DISTS, "uniform")
    low, high = r.num("low", required=True), r.num("high", required=True)
    r.done()
    m.done()
    if high <= low:
        raise UserError(f"{w}.random ({path}): high must exceed low")
    if dist == "loguniform" and low <= 0:
        raise UserError(f"{w}.random ({path}): loguniform needs low > 0")
    return Axis(path, None, {"dist": dist, "low": low, "high": high})


def _draw(ax: Axis, rng: np.random.Generator):
    r = ax.random
    if r is None:
        return ax.values[int(rng.integers(len(ax.values)))]
    if r["dist"] == "uniform":
        return float(rng.uniform(r["low"], r["high"]))
    if r["dist"] == "loguniform":
        return float(np.exp(rng.uniform(np.log(r["low"]), np.log(r["high"]))))
    if r["dist"] == "integers":
        return int(rng.integers(int(r["low"]), int(r["high"]) + 1))
    mu, sd = (r["low"] + r["high"]) / 2, (r["high"] - r["low"]) / 4  # ±2σ = [low, high]
    return float(rng.normal(mu, sd))


MAX_AXIS = 10_000  # values on one axis
LARGE_MEMBERS = 10_000  # members beyond this need the large flag (validating them takes long)
MAX_MEMBERS = 1_000_000  # and beyond this a sweep is refused


def _check_size(sw: "Sweep", base: scenario.Scenario, large: bool) -> None:
    """Refuse, before the members are built, a sweep too big to validate or run (one line
    with the estimate and the limit); a merely large one needs ``large``."""
    from tdo_mj.core import runner

    n = sw.samples if sw.mode == "monte_carlo" else int(np.prod([len(a.values)
                                                               for a in sw.axes]))
    if n > MAX_MEMBERS:
        raise UserError(f"axes: {n:.3g} members; the limit is {MAX_MEMBERS:.0e}")
    steps = n * runner.budget(base)["steps"]
    if not large and n > LARGE_MEMBERS:
        raise UserError(f"axes: {n} members (the limit without --large is {LARGE_MEMBERS})")
    if steps > runner.MAX_STEPS:
        raise UserError(f"axes: {steps:.3g} physics steps in all; the limit is "
                        f"{runner.MAX_STEPS:.0e}")
    if not large and steps > runner.LARGE_STEPS:
        raise UserError(f"axes: {steps:.3g} physics steps in all (over "
                        f"{runner.LARGE_STEPS:.0e}: ten minutes or more); pass --large to run "
                        f"it anyway")


def _check_metrics(sw: "Sweep", base: scenario.Scenario) -> None:
    """The sweep's metric and its heat maps' name columns the rows will have."""
    from tdo_mj.base.schema import unknown_key
    names = metric_names(base)
    wanted = [("metric", sw.metric)] + [(f"heatmaps[{i}].metric", h.get("metric"))
                                        for i, h in enumerate(sw.heatmaps)
                                        if isinstance(h, dict) and "metric" in h]
    for key, m in wanted:
        if m not in names:
            hint = unknown_key("", str(m), names).split("(", 1)
            extra = f" ({hint[1]}" if len(hint) > 1 else ""
            raise UserError(f"{key}: {short(m)} is not a metric of the rows{extra}; e.g. "
                            f"tracking_rms, estimation_rms.{base.robot.z_names[1]}")


def _documents(p: Path) -> tuple:
    """in: a sweep file's path.  out: (its text, its document, the sweep mapping, the base
    scenario's path, its document (without a sweep section), its text ('' when the sweep is
    a section of the scenario itself)). UserError for a base that is missing, the sweep
    itself, a sweep, or not a scenario with a plant.model."""
    text, doc = scenario.read_yaml(p, "sweep")
    if not isinstance(doc, dict):
        raise UserError(f"{p}: expected a sweep (a YAML mapping)")
    if "sweep" in doc:  # a scenario with a sweep section
        sw = doc["sweep"]
        base_path, base_data = p, {k: v for k, v in doc.items() if k != "sweep"}
        base_text = ""
        if not isinstance(sw, dict):
            raise UserError("sweep: expected a mapping")
        sw = {"name": f"{doc.get('name', p.stem)}-sweep", **sw}
    else:
        sw = doc
        b = sw.get("base")
        if not isinstance(b, str):
            what = ("a scenario without a sweep section" if "variants" in sw else "a sweep")
            raise UserError(f"{p}: {what}; a sweep file needs base: (the scenario it varies) "
                            f"and axes:, or add a sweep: section to the scenario")
        base_path = resolve(b, p.parent)
        if not base_path.is_file():
            raise UserError(f"base: no such scenario file {short(b)}")
        if base_path.resolve() == p.resolve():
            raise UserError(f"base: {short(b)} is this sweep file itself, not a scenario")
        base_text, base_data = scenario.read_yaml(base_path)
        if not isinstance(base_data, dict) or "variants" not in base_data:
            raise UserError(f"base: {short(b)} is not a scenario (a mapping with plant, "
                            f"variants, …)")
        base_data = {k: v for k, v in base_data.items() if k != "sweep"}
        if "base" in base_data or "axes" in base_data:
            raise UserError(f"base: {short(b)} is a sweep file, not a scenario")
    if not isinstance(base_data.get("plant"), dict) or not isinstance(
            base_data["plant"].get("model"), str):
        raise UserError("base: the scenario has no plant.model (the MJCF it runs)")
    return text, doc, sw, base_path, base_data, base_text


def _check_record_and_heatmaps(sw: "Sweep") -> None:
    """The members ``record`` names and the axes the heat maps name exist."""
    record, heat, axes = sw.record, sw.heatmaps, sw.axes
    for i, r in enumerate(record):
        if not (r in ("best", "worst") or (isinstance(r, int) and 0 <= r < len(sw.members))):
            raise UserError(f"record[{i}]: expected best, worst or a member index "
                            f"0…{len(sw.members) - 1}, got {r!r}")
    for i, h in enumerate(heat):
        if not isinstance(h, dict) or {"x", "y"} - set(h):
            raise UserError(f"heatmaps[{i}]: expected {{x: axis, y: axis, metric: …}}")
        for k in ("x", "y"):
            if h[k] not in [a.path for a in axes]:
                raise UserError(f"heatmaps[{i}].{k}: {h[k]!r} is not an axis of this sweep")


def load(path: str | Path, duration_scale: float = 1.0, large: bool = False) -> Sweep:
    """in: a sweep file, or a scenario with a ``sweep:`` section; a factor on the members'
    duration (1: as written; the report's quick runs use less); whether a large sweep may
    run.  out: the validated Sweep with every member's scenario parsed. Raises UserError
    naming the axis."""
    p = Path(path)
    text, doc, sw, base_path, base_data, base_text = _documents(p)
    m = scenario.YamlMap(sw, "sweep" if "sweep" in doc else "")
    name = scenario.safe_name(m.get("name", required=True), "name")
    m.get("base", None)
    over = m.get("overrides", {}) or {}
    if not isinstance(over, dict):
        raise UserError("overrides: expected a mapping of dotted path → value")
    for k, v in over.items():
        _set(base_data, str(k), v, f"overrides.{k}")
    if over:  # the overridden base, whole, before anything below reads its sections
        _validate(base_data, base_path, "base with its overrides")
    base_data["plant"]["model"] = str(resolve(base_data["plant"]["model"], base_path.parent))
    if duration_scale != 1.0:
        base_data["duration"] = float(base_data["duration"]) * duration_scale
    vsel = m.get("variants", None)
    if vsel is not None:
        names = [v.get("name") for v in base_data.get("variants", [])]
        if not isinstance(vsel, list) or not vsel:
            raise UserError("variants: expected a non-empty list of the base's variant names")
        for v in vsel:
            if v not in names:
                raise UserError(f"variants: the base has no variant {v!r} ({', '.join(names)})")
        base_data["variants"] = [v for v in base_data["variants"] if v["name"] in vsel]
    mode = m.choice("mode", ("grid", "monte_carlo"), "grid")
    samples = m.num("samples", None, lo=1, integer=True)
    seed = m.num("seed", 0, lo=0, integer=True)
    raw = m.get("axes", required=True)
    if not isinstance(raw, list) or not raw:
        raise UserError("axes: expected a non-empty list")
    axes = [_axis(a, i) for i, a in enumerate(raw)]
    if len({a.path for a in axes}) != len(axes):
        raise UserError("axes: the same path appears twice")
    if mode == "monte_carlo" and samples is None:
        raise UserError("samples: required with mode: monte_carlo (how many members)")
    if mode == "grid":
        for i, a in enumerate(axes):
            if a.random is not None:
                raise UserError(f"axes[{i}] ({a.path}): random draws need mode: monte_carlo")
        if samples is not None:
            raise UserError("samples: only with mode: monte_carlo (a grid is the product)")
    record = m.get("record", []) or []
    if not isinstance(record, list):
        raise UserError("record: expected a list (best, worst, member indices)")
    metric = m.get("metric", "tracking_rms")
    heat = m.get("heatmaps", []) or []
    m.done()
    sw_obj = Sweep(name, p, base_path, base_data, axes, mode, samples, seed, vsel, record,
                   metric, heat, text=text + f"\n# duration × {duration_scale!r}",
                   duration_scale=duration_scale, base_text=base_text)
    base_sc = _validate(base_data, base_path, "base")
    _check_size(sw_obj, base_sc, large)
    _check_metrics(sw_obj, base_sc)
    for i, a in enumerate(axes):  # each axis alone, on the base: errors name the axis
        w = f"sweep.axes[{i}]"
        if a.path not in derived_axes() and not _exists(base_data, a.path) and not _parent_exists(
                base_data, a.path):
            raise UserError(f"{w}.path: unknown path {a.path!r} in the base scenario")
        probe = a.values if a.values is not None else [a.random["low"], a.random["high"]]
        for v in probe:
            _validate(apply(base_data, {a.path: v}, w), base_path, f"{w} ({a.path} = {short(v)})")
    sw_obj.members = expand(sw_obj)
    for mem in sw_obj.members:
        mem.sc = _validate(mem.data, base_path, f"member {mem.index} {mem.values}")
    _check_record_and_heatmaps(sw_obj)
    return sw_obj


def _validate(d: dict, base_path: Path, where: str) -> scenario.Scenario:
    try:
        return scenario.parse(copy.deepcopy(d), base=base_path.parent, path=base_path,
                              source=yaml.safe_dump(d, allow_unicode=True, sort_keys=False))
    except UserError as e:
        raise UserError(f"{where}: {e}") from None


def expand(sw: Sweep) -> list[Member]:
    """out: the members: the product of the axes (grid) or ``samples`` draws."""
    if sw.mode == "grid":
        combos = itertools.product(*[a.values for a in sw.axes])
        vals = [dict(zip([a.path for a in sw.axes], c, strict=True)) for c in combos]
    else:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([sw.seed, 7])))
        vals = [{a.path: _draw(a, rng) for a in sw.axes} for _ in range(sw.samples)]
    out = []
    for i, v in enumerate(vals):
        d = apply(sw.base_data, v, f"member {i}")
        d["name"] = f"{sw.name}-m{i:05d}"
        out.append(Member(i, v, d))
    return out
