"""``<name>.rrd``: one Rerun recording per scenario, every variant in it, so the viewer
overlays them; a blueprint stored in the file lays out the comparison.

Entity tree (``v`` = variant; every series is float64 on the ``sim_time`` timeline):

- ``outputs/<out>/v``: true output; ``measured/<out>/v``: what the sensor gave
- ``reference/<out>/v``: the desired output and its derivatives 1 … n (every variant of a
  scenario has the same); ``desired/<out>``: the desired output once, for the plots
- ``states/<z>/v``: true and estimated canonical state
- ``d/<out>/v``: true and estimated y⁽ⁿ⁾ at t − L
- ``control/<u>/v``: torque; ``plant/v``: the full true state (paper order)
- ``errors/tracking/<out>/v``, ``errors/estimation/<z or d>/v``: derived, for plotting
- ``robot/v/<body>``: body poses (decimated) with the MJCF's geoms below them

The stored layout comes twice: at the start (auto-scaled, so a viewer shows it while the file
loads) and, made active, when the file is closed: each plot's y range spans the true and
desired signals of the variants that did not diverge (plus a margin), so a diverged
variant — still drawn, thinner, "(diverged)" in the legend — cannot flatten the others;
one legend per tab (a variant has one colour in every view).

Properties: ``tdo_mj`` (format, scenario, YAML, seed, L, versions, the fingerprint as JSON)
and ``status_<v>`` per variant (complete | diverged | interrupted, ticks written); a variant
without one was not closed by tdo_mj.
"""

import warnings
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from tdo_mj.base import provenance
from tdo_mj.base.errors import UserError
from tdo_mj.core.record import mcapio
from tdo_mj.core.record.geometry import Shape
from tdo_mj.core.record.layout import GROUPS, columns, order
from tdo_mj.core.trace import Trace

PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (23, 190, 207)]
TIMELINE = "sim_time"


def series(kind: str, v: str) -> list[tuple[str, list[tuple[str, int]], list[str]]]:
    """out: (entity path, [(group, flat column)], series names) of every stored series of
    variant ``v`` — the one map the writer and the reader share."""
    c = columns(kind)
    n = order(kind)
    out = []
    for i, o in enumerate(c["y_true"]):
        b = i * (n + 1)
        out.append((f"outputs/{o}/{v}", [("y_true", i)], [f"{v}"]))
        out.append((f"measured/{o}/{v}", [("y_meas", i)], [f"{v} measured"]))
        out.append((f"reference/{o}/{v}", [("y_d", b + j) for j in range(n + 1)],
                    ["desired"] + [f"d{j}" for j in range(1, n + 1)]))
        out.append((f"d/{o}/{v}", [("d_true", i), ("d_hat", i)],
                    [f"{v} true", f"{v} estimate"]))
    for j, z in enumerate(c["z_hat"]):
        out.append((f"states/{z}/{v}", [("z_true", j), ("z_hat", j)],
                    [f"{v} true", f"{v} estimate"]))
    for j, a in enumerate(c["u"]):
        out.append((f"control/{a}/{v}", [("u", j)], [v]))
    out.append((f"plant/{v}", [("x", j) for j in range(len(c["x"]))],
                [f"{v} {s}" for s in c["x"]]))
    return out


def _error_paths(kind: str, v: str) -> list[str]:
    c = columns(kind)
    return ([f"errors/tracking/{o}/{v}" for o in c["y_true"]]
            + [f"errors/estimation/{z}/{v}" for z in (*c["z_hat"], *c["d_hat"])])


def _shade(rgb, f: float) -> list[int]:
    return [int(255 - (255 - x) * f) for x in rgb]


# Which columns of a series set its view's visible range: the true and desired signals (not
# the estimates or measurements, which a diverging observer drives off scale).
_RANGE_COLS = {"d": (0,), "states": (0,)}
MARGIN = 0.08  # of the span, on each side of a view's range


def view_of(path: str) -> tuple[str, str]:
    """in: a series entity path (``outputs/link1/tdo``).  out: (its view's key — the view
    origin, ``plant`` for every variant's plant view —, the variant)."""
    head, v = path.rsplit("/", 1)
    return ("plant" if head == "plant" else head), v


def _extent(vals: np.ndarray) -> np.ndarray | None:
    """out: [min, max] of the finite values, or None."""
    f = vals[np.isfinite(vals)]
    return np.array([f.min(), f.max()]) if f.size else None


def _widen(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    if a is None or b is None:
        return b if a is None else a
    return np.array([min(a[0], b[0]), max(a[1], b[1])])


def visible_ranges(extents: dict[str, dict[str, np.ndarray]], statuses: dict[str, str],
                   ) -> dict[str, tuple[float, float]]:
    """in: per view key, per variant, the [min, max] of the range-setting signals; each
    variant's status.  out: per view key, the y range the stored layout shows — the span of
    the variants that did not diverge (or, if every variant diverged, of the desired
    signals alone) with a margin. A diverged variant stays drawn but sets no range."""
    calm = [v for v, st in statuses.items() if st != "diverged"]
    out = {}
    for key, per in extents.items():
        span = per.get("desired")
        for v in calm:
            span = _widen(span, per.get(v))
        if span is None:
            continue
        lo, hi = (float(x) for x in span)
        if key.startswith("errors/") and hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi)):
            continue  # only a (near) exact estimate set it, e.g. the oracle's: auto-scale
        pad = MARGIN * (hi - lo) if hi > lo else max(abs(hi) * MARGIN, 1e-9)
        out[key] = (lo - pad, hi + pad)
    return out


def blueprint(kind: str, variants: list[str], ranges: dict | None = None,
              eye: tuple | None = None) -> rrb.Blueprint:
    """in: robot kind, variants, per view key its visible y range (:func:`visible_ranges`;
    missing: auto), the 3D views' (eye position, look target).  out: the stored layout:
    signal tabs on the left, one 3D view per variant right, half the width; one legend per
    tab (a variant has one colour in every view)."""
    c = columns(kind)
    n = order(kind)
    ranges = ranges or {}

    def ts(origin: str, name: str, key: str | None = None, legend: bool = False):
        r = ranges.get(key or origin)
        extra = ([f"+ desired/{origin.split('/', 1)[1]}"] if origin.startswith("outputs/") else
                 [f"+ limits/{origin.split('/', 1)[1]}"] if origin.startswith("control/") else [])
        return rrb.TimeSeriesView(
            origin=origin, name=name, contents=["$origin/**", *extra],
            axis_y=None if r is None else rrb.ScalarAxis(range=r, zoom_lock=False),
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightBottom, visible=legend))

    def grid(name: str, views: list) -> rrb.Grid:
        first = [ts(*views[0][:2], *views[0][2:3], legend=True)]
        return rrb.Grid(*first, *[ts(*a) for a in views[1:]], name=name)

    outs, zs, acts = c["y_true"], c["z_hat"], c["u"]
    tabs = rrb.Tabs(
        grid("outputs", [(f"outputs/{o}", f"{o}: true vs desired") for o in outs]
             + [(f"errors/tracking/{o}", f"{o} tracking error") for o in outs]),
        grid("canonical states", [(f"states/{z}", f"{z}: true vs estimate") for z in zs]),
        grid("estimation errors", [(f"errors/estimation/{z}", f"{z} estimation error")
                                   for z in (*zs, *c["d_hat"])]),
        grid("y^(n), control", [(f"d/{o}", f"{o}: y^({n}) true vs estimate") for o in outs]
             + [(f"control/{a}", f"{a} torque") for a in acts]),
        grid("plant, reference", [(f"plant/{v}", f"{v}: plant state", "plant") for v in variants]
             + [(f"reference/{o}/{variants[0]}", f"{o}: desired and its derivatives",
                 f"reference/{o}") for o in outs]),
    )
    eyes = None if eye is None else rrb.EyeControls3D(position=eye[0], look_target=eye[1],
                                                      eye_up=(0, 0, 1))
    robots = rrb.Grid(*[rrb.Spatial3DView(origin=f"robot/{v}", name=f"{v}", eye_controls=eyes)
                        for v in variants], grid_columns=2 if len(variants) > 2 else 1)
    return rrb.Blueprint(rrb.Horizontal(tabs, robots, column_shares=[1, 1]),
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"))


def eye_for(body_pos: np.ndarray, shapes: list[Shape]) -> tuple[list, list]:
    """in: the bodies' world positions (nb, 3) at the start, the shapes.  out: (eye position,
    look target) of a three-quarter view that frames the robot with room to move: the
    target at the bodies' centre, the eye 2.5 reaches away."""
    size = max([float(np.max(s.half)) for s in shapes if s.kind != "plane"] + [0.05])
    centre = body_pos.mean(axis=0)
    reach = float(np.max(np.linalg.norm(body_pos - body_pos[0], axis=1))) + 2 * size
    d = np.array([1.0, -1.2, 0.9]) / np.linalg.norm([1.0, -1.2, 0.9])
    return list(centre + 2.5 * max(reach, 0.2) * d), list(centre)


class RrdScenarioWriter:
    """in: every variant's tick blocks, in turn.  out: ``path``, streamed as it goes (Rerun
    writes chunks as they are sent; nothing accumulates here)."""

    def __init__(self, path: Path, header: dict[str, str], variants: list[str],
                 shapes: list[Shape], poses, pose_every: int = 20):
        self.path, self.header, self.shapes, self.poses = path, header, shapes, poses
        self.kind, self.pose_every = header["kind"], pose_every
        self.variants = variants
        import uuid

        self.rec = rr.RecordingStream("tdo_mj", recording_id=str(uuid.uuid4()),
                                      send_properties=False)
        # the layout, auto-scaled while the file loads; with the ranges once they are known
        self.rec.save(str(path), default_blueprint=blueprint(self.kind, variants))
        self._extents: dict[str, dict[str, np.ndarray]] = {}
        self._status: dict[str, str] = {}
        self._eye = None
        self._desired_by: str | None = None
        self.rec.send_recording_name(header["scenario"])
        self.rec.send_property("tdo_mj", rr.AnyValues(**header, format=mcapio.FORMAT,
                                                      variants=",".join(variants)))
        self.rec.log("description", rr.TextDocument(_describe(header), media_type="text/markdown"),
                     static=True)
        self._open = True

    def begin(self, tr: Trace) -> None:
        v = tr.variant
        self.L = tr.meta["L"]
        rgb = PALETTE[self.variants.index(v) % len(PALETTE)]
        log = self.rec.log
        for path, cols, names in series(self.kind, v):
            shades = np.linspace(0.45, 1.0, len(cols))[::-1] if len(cols) > 1 else [1.0]
            colors = [_shade(rgb, f) for f in shades]
            log(path, rr.SeriesLines(names=names, colors=colors), static=True)
        for path in _error_paths(self.kind, v):
            log(path, rr.SeriesLines(names=[v], colors=[list(rgb)]), static=True)
        if self._desired_by is None:  # the scenario's reference, drawn once
            self._desired_by = v
            for o in columns(self.kind)["y_true"]:
                log(f"desired/{o}", rr.SeriesLines(names=["desired"], colors=[[90, 90, 90]]),
                    static=True)
        self._limit = tr.meta.get("torque_limit") if v == self._desired_by else None
        for a in columns(self.kind)["u"] if self._limit else ():  # the motor's, drawn once
            log(f"limits/{a}", rr.SeriesLines(names=["limit", "-limit"],
                                              colors=[[200, 40, 40]] * 2), static=True)
        root = f"robot/{v}"
        if self._eye is None and len(tr.x):
            self._eye = eye_for(self.poses(tr.x[:1])[1][0], self.shapes)
        log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for s in self.shapes:
            log(f"{root}/{s.body}/{s.name}", _archetype(s), static=True)
        self._meta = {"observer": tr.meta["observer"], "gains": tr.meta["gains"]}

    def write(self, tr: Trace, k0: int, k1: int) -> None:
        v, m = tr.variant, k1 - k0
        ks = np.arange(k0, k1)
        idx = [rr.TimeColumn(TIMELINE, duration=mcapio.tick_times_ns(ks, self.L)
                             .astype("timedelta64[ns]"))]
        flat = {g: getattr(tr, g)[k0:k1].reshape(m, -1) for g in GROUPS}
        send = self.rec.send_columns
        for path, cols, _ in series(self.kind, v):
            vals = np.stack([flat[g][:, j] for g, j in cols], axis=1)
            send(path, indexes=idx, columns=rr.Scalars.columns(scalars=vals.ravel())
                 .partition([len(cols)] * m))
            self._note(path, vals)
        if v == self._desired_by:
            n1 = order(self.kind) + 1
            for i, o in enumerate(columns(self.kind)["y_true"]):
                send(f"desired/{o}", indexes=idx,
                     columns=rr.Scalars.columns(scalars=flat["y_d"][:, i * n1]))
        if v == self._desired_by and self._limit:
            self._send_limits(ks[[0, -1]])
        with np.errstate(all="ignore"):
            err = mcapio.error_rows(tr, ks)
        for j, path in enumerate(_error_paths(self.kind, v)):
            send(path, indexes=idx, columns=rr.Scalars.columns(scalars=err[:, j]))
            self._note(path, err[:, j:j + 1])
        pe = self.pose_every
        ip = mcapio.multiples(k0, k1, pe)
        if len(ip):
            names, pos, quat = self.poses(tr.x[ip])
            pidx = [rr.TimeColumn(TIMELINE, duration=mcapio.tick_times_ns(ip, self.L)
                                  .astype("timedelta64[ns]"))]
            for b, name in enumerate(names):
                send(f"robot/{v}/{name}", indexes=pidx, columns=rr.Transform3D.columns(
                    translation=pos[:, b], quaternion=quat[:, b][:, [1, 2, 3, 0]]))

    def _send_limits(self, ks: np.ndarray) -> None:
        """Draws ±limit of each input at ticks ``ks`` (a block's first and last: the lines
        span the run); the control views' ranges include them."""
        idx = [rr.TimeColumn(TIMELINE, duration=mcapio.tick_times_ns(ks, self.L)
                             .astype("timedelta64[ns]"))]
        for a, lim in zip(columns(self.kind)["u"], self._limit, strict=True):
            vals = np.tile([lim, -lim], len(ks))
            self.rec.send_columns(f"limits/{a}", indexes=idx, columns=rr.Scalars.columns(
                scalars=vals).partition([2] * len(ks)))
            per = self._extents.setdefault(f"control/{a}", {})
            per["desired"] = _widen(per.get("desired"), np.array([-lim, lim]))

    def _note(self, path: str, vals: np.ndarray) -> None:
        """Widens the extent of ``path``'s view by the block's range-setting columns
        (:data:`_RANGE_COLS`; the desired signals also under the pseudo-variant ``desired``)."""
        key, v = view_of(path)
        group = key.split("/", 1)[0]
        per = self._extents.setdefault(key, {})
        per[v] = _widen(per.get(v), _extent(vals[:, list(_RANGE_COLS.get(group, range(
            vals.shape[1])))]))
        if group == "reference":  # the desired signals set their views' ranges always
            per["desired"] = _widen(per.get("desired"), _extent(vals))
            out = self._extents.setdefault(f"outputs/{key.split('/', 1)[1]}", {})
            out["desired"] = _widen(out.get("desired"), _extent(vals[:, :1]))

    def end(self, tr: Trace) -> None:
        st = mcapio.status_record(tr)
        self._status[tr.variant] = tr.status
        self.rec.send_property(f"status_{tr.variant}", rr.AnyValues(**st, **self._meta))
        if tr.status == "diverged":  # still drawn, thinner and named so in the legends
            v = tr.variant
            named = [(p, names) for p, _c, names in series(self.kind, v)
                     if names[0].startswith(v)] + [(p, [v]) for p in _error_paths(self.kind, v)]
            for path, names in named:
                self.rec.log(path, rr.SeriesLines(
                    names=[f"{x} (diverged)" for x in names], widths=[0.75] * len(names)),
                    static=True)

    def close(self) -> None:
        if self._open:
            self.rec.send_blueprint(blueprint(self.kind, self.variants,
                                              visible_ranges(self._extents, self._status),
                                              self._eye))
            self.rec.flush()
            self.rec.disconnect()
            self._open = False


def _describe(h: dict[str, str]) -> str:
    fp = provenance.parse(h.get("fingerprint"))
    made = (provenance.made_with(fp) if fp else f"tdo_mj {h['tdo_mj_version']}, MuJoCo "
            f"{h['mujoco_version']}, Python {h['python_version']}")
    return (f"# {h['scenario']}\n\nseed {h['seed']}, L = {h['L']} s; {made}"
            f"\n\n```yaml\n{h['scenario_yaml']}\n```\n")


def _archetype(s: Shape):
    w, x, y, z = s.quat
    q = rr.Quaternion(xyzw=[x, y, z, w])
    col = [round(float(255 * c)) for c in s.rgba]
    if s.kind in ("box", "plane"):
        return rr.Boxes3D(half_sizes=[s.half], centers=[s.pos], quaternions=[q], colors=[col],
                          fill_mode="solid")
    if s.kind in ("sphere", "ellipsoid"):
        return rr.Ellipsoids3D(half_sizes=[s.half], centers=[s.pos], quaternions=[q],
                               colors=[col], fill_mode="solid")
    if s.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * s.half[2]], radii=[s.radius], centers=[s.pos],
                              quaternions=[q], colors=[col], fill_mode="solid")
    # capsule: Rerun's runs from its origin along +z; start it half a length below centre
    R = _rot(s.quat)
    start = s.pos - R[:, 2] * s.half[2]
    return rr.Capsules3D(lengths=[2 * s.half[2]], radii=[s.radius], translations=[start],
                         quaternions=[q], colors=[col], fill_mode="solid")


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read(path: str | Path) -> dict[str, Trace]:
    """in: a ``.rrd`` written by tdo_mj.  out: {variant: Trace}, bit-exact to the runner's
    (t rebuilt as k·L).  Raises UserError when unreadable or not a tdo_mj recording."""
    import rerun.chunk as rc

    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: no such file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = rc.RrdReader(p)
        if any("no footer" in str(w.message) for w in caught):
            raise UserError(f"{p}: RRD has no footer (truncated or still being written)")
        recs = reader.recordings()
        if not recs:
            raise UserError(f"{p}: no recording in the file")
        props: dict[str, dict] = {}
        data: dict[str, list] = {}
        for ch in reader.stream(store=recs[0]).to_chunks():
            ep = ch.entity_path
            if ep.startswith("/__properties/"):
                d = ch.to_record_batch().to_pydict()
                props[ep.removeprefix("/__properties/")] = {
                    k: _scalar(v[-1]) for k, v in d.items() if not k.startswith("rerun.")}
            elif not ch.is_static and ch.num_rows:
                rb = ch.to_record_batch()
                if TIMELINE not in rb.schema.names or "Scalars:scalars" not in rb.schema.names:
                    continue
                t = rb.column(TIMELINE).cast("int64").to_numpy()
                col = rb.column("Scalars:scalars")
                vals = col.flatten().to_numpy(zero_copy_only=False).reshape(len(t), -1)
                data.setdefault(ep.lstrip("/"), []).append((t, vals))
    except UserError:
        raise
    except Exception as e:
        raise UserError(f"{p}: unreadable RRD ({type(e).__name__}: {' '.join(str(e).split())})"
                        ) from None
    head = props.get("tdo_mj")
    if not head or head.get("format") != mcapio.FORMAT:
        raise UserError(f"{p}: not a tdo_mj recording (no '{mcapio.FORMAT}' property)")
    out = {}
    for v in head["variants"].split(","):
        st = props.get(f"status_{v}")
        if st is None and not any(path in data for path, _, _ in series(head["kind"], v)):
            continue  # never started (the run was interrupted before it)
        out[v] = _assemble(p, head, v, st, data)
    return out


def _scalar(v):
    return v[0] if isinstance(v, list) and len(v) == 1 else v


def _assemble(p: Path, head: dict, v: str, status: dict | None, data: dict) -> Trace:
    kind, L = head["kind"], float(head["L"])
    cols = columns(kind)
    arrays = {g: None for g in GROUPS}
    times = None
    for path, spec, _ in series(kind, v):
        parts = data.get(path, [])
        if parts:
            t = np.concatenate([a for a, _ in parts])
            vals = np.concatenate([b for _, b in parts])
            order = np.argsort(t, kind="stable")
            t, vals = t[order], vals[order]
        else:
            t, vals = np.zeros(0, np.int64), np.zeros((0, len(spec)))
        if times is None:
            times = t
        elif not np.array_equal(t, times):
            raise UserError(f"{p}: entity {path} has different times from the others")
        for j, (g, c) in enumerate(spec):
            if arrays[g] is None:
                arrays[g] = np.full((len(t), len(cols[g])), np.nan)
            arrays[g][:, c] = vals[:, j]
    tr = mcapio.trace_from_arrays(p, v, kind, L, times, arrays)
    mcapio.apply_status(tr, status, {**head, "variant": v})
    if status:
        tr.meta.update(observer=status.get("observer"), gains=status.get("gains"))
    return tr
