"""``<variant>.mcap``: one variant's trace as protobuf messages (schemas built at run time),
zstd chunks, ``log_time`` = sim time in ns, Foxglove's FrameTransforms and SceneUpdate for
the robot, and metadata records holding the scenario and the run's outcome.

Channels: ``/x``, ``/y_true``, ``/y_meas``, ``/y_d``, ``/z_hat``, ``/z_true``, ``/d_hat``,
``/d_true``, ``/u`` (one field per column, names from :mod:`layout`), ``/errors``
(tracking and estimation errors, derived, for plotting), ``/tf`` and ``/scene``.
Metadata: ``tdo_mj`` (format, scenario name and YAML, variant, seed, L, versions and the
machine's fingerprint as JSON, :mod:`tdo_mj.base.provenance`) at the start; ``tdo_mj.status``
(complete | diverged | interrupted, ticks written, wall time) at the end — a file without
it was not closed by tdo_mj.
"""

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from tdo_mj.base import provenance
from tdo_mj.base.errors import UserError
from tdo_mj.core.record import protoschema as P
from tdo_mj.core.record.geometry import Shape
from tdo_mj.core.record.layout import GROUPS, columns, order
from tdo_mj.core.trace import Trace

FORMAT = "tdo_mj.trace/1"


def tick_times_ns(ks: np.ndarray, L: float) -> np.ndarray:
    """in: tick indices, control period.  out: sim time of each tick in integer ns."""
    return np.rint(ks * (L * 1e9)).astype(np.int64)


def multiples(k0: int, k1: int, step: int) -> np.ndarray:
    """out: the ticks in [k0, k1) that are multiples of ``step`` (decimation, pose rate)."""
    return np.arange(-(-k0 // step) * step, k1, step)


def error_rows(tr: Trace, idx: np.ndarray) -> np.ndarray:
    """out: (m, …) tracking errors y − y_d, then estimation errors ẑ − z and d̂ − d."""
    return np.concatenate([tr.y_true[idx] - tr.y_d[idx, :, 0], tr.z_hat[idx] - tr.z_true[idx],
                           tr.d_hat[idx] - tr.d_true[idx]], axis=1)


class McapTraceWriter:
    """in: the tick blocks of one variant's trace.  out: ``path`` (written as it goes; the
    zstd chunk buffer is the only thing held in memory)."""

    def __init__(self, path: Path, header: dict[str, str], shapes: list[Shape],
                 poses, decimate: int = 1, pose_every: int = 20):
        self.path, self.header, self.shapes, self.poses = path, header, shapes, poses
        self.decimate, self.pose_every = decimate, pose_every
        self.kind = header["kind"]
        self._f = None

    def begin(self, tr: Trace) -> None:
        self.L = float(tr.meta["L"])
        self._f = open(self.path, "wb")
        w = self._w = Writer(self._f, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        w.start(profile="", library=f"tdo_mj {self.header['tdo_mj_version']}")
        sig = P.schema_data(self.kind, "signals")
        self._ch = {}
        cols = columns(self.kind)
        for g in (*GROUPS, "errors"):
            mname = P.ERRORS if g == "errors" else P.message_name(g)
            sid = w.register_schema(f"tdo_mj.{self.kind}.{mname}", "protobuf", sig)
            names = P.error_columns(self.kind) if g == "errors" else cols[g]
            self._ch[g] = w.register_channel(f"/{g}", "protobuf", sid,
                                             {"columns": ",".join(names)})
        fox = P.schema_data(self.kind, "foxglove")
        self._tf = w.register_channel(
            "/tf", "protobuf", w.register_schema("foxglove.FrameTransforms", "protobuf", fox))
        self._scene = w.register_channel(
            "/scene", "protobuf", w.register_schema("foxglove.SceneUpdate", "protobuf", fox))
        w.add_metadata("tdo_mj", {**self.header, "format": FORMAT, "variant": tr.variant,
                                  "decimate": str(int(self.header.get("decimate", 1))
                                                  * self.decimate),
                                  "observer": str(tr.meta.get("observer", "")),
                                  "gains": str(tr.meta.get("gains", ""))})
        w.add_message(self._scene, 0, self._scene_update(), 0)
        self._seq = 0

    def write(self, tr: Trace, k0: int, k1: int) -> None:
        d = self.decimate
        idx = multiples(k0, k1, d)
        if len(idx):
            times = tick_times_ns(np.rint(tr.t[idx] / self.L), self.L).tolist()
            m = len(idx)
            for g in GROUPS:
                self._emit(self._ch[g], getattr(tr, g)[idx].reshape(m, -1), times)
            with np.errstate(all="ignore"):
                self._emit(self._ch["errors"], error_rows(tr, idx), times)
        pe = self.pose_every
        ip = multiples(k0, k1, pe) if self.poses else ()
        if len(ip):
            self._transforms(tr.x[ip], tick_times_ns(np.rint(tr.t[ip] / self.L), self.L))

    def _emit(self, ch: int, vals: np.ndarray, times: list[int]) -> None:
        blob, sz = P.encode_rows(np.ascontiguousarray(vals, dtype=np.float64))
        add = self._w.add_message
        for j, t in enumerate(times):
            add(ch, t, blob[j * sz:(j + 1) * sz], t, self._seq)
            self._seq += 1

    def _transforms(self, X: np.ndarray, times: np.ndarray) -> None:
        Msg = P.message_class(self.kind, "foxglove.FrameTransforms")
        names, pos, quat = self.poses(X)
        for i, t in enumerate(times.tolist()):
            msg = Msg()
            for b, name in enumerate(names):
                tf = msg.transforms.add(parent_frame_id="world", child_frame_id=name)
                tf.timestamp.seconds, tf.timestamp.nanos = divmod(t, 1_000_000_000)
                tr_, q = pos[i, b], quat[i, b]
                tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in tr_)
                tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z = (float(v) for v in q)
            self._w.add_message(self._tf, t, msg.SerializeToString(), t, self._seq)
            self._seq += 1

    def _scene_update(self) -> bytes:
        Msg = P.message_class(self.kind, "foxglove.SceneUpdate")
        msg = Msg()
        ents = {}
        for s in self.shapes:
            e = ents.get(s.body)
            if e is None:
                e = ents[s.body] = msg.entities.add(frame_id=s.body, id=f"robot/{s.body}",
                                                   frame_locked=True)
            prim = {"box": e.cubes, "plane": e.cubes, "sphere": e.spheres,
                    "ellipsoid": e.spheres}.get(s.kind, e.cylinders).add()
            p = prim.pose
            p.position.x, p.position.y, p.position.z = (float(v) for v in s.pos)
            o = p.orientation
            o.w, o.x, o.y, o.z = (float(v) for v in s.quat)
            full = 2 * s.half
            if s.kind == "capsule":  # drawn as a cylinder spanning the caps
                full = full + np.array([0, 0, 2 * s.radius])
            prim.size.x, prim.size.y, prim.size.z = (float(v) for v in full)
            if s.kind in ("cylinder", "capsule"):
                prim.bottom_scale = prim.top_scale = 1.0
            c = prim.color
            c.r, c.g, c.b, c.a = (float(v) for v in s.rgba)
        return msg.SerializeToString()

    def end(self, tr: Trace) -> None:
        if self._f is None:
            return
        self._w.add_metadata("tdo_mj.status", status_record(tr))
        self._w.finish()
        self._f.close()
        self._f = None


def write(path: str | Path, tr: Trace, header: dict[str, str] | None = None,
          decimate: int = 1) -> None:
    """in: a whole trace (e.g. one loaded and edited), the header (default: the trace's own
    ``meta``, as loaded).  out: ``path``, a tdo_mj MCAP without the robot's 3D channels' data."""
    meta = {**tr.meta, "L": tr.meta["L"]}
    head = header or {k: (v if isinstance(v, str) else provenance.as_json(v)
                          if k == "fingerprint" else repr(v)) for k, v in meta.items()
                      if v is not None}
    head.setdefault("tdo_mj_version", "unknown")
    w = McapTraceWriter(Path(path), head, [], None, decimate)
    w.begin(tr)
    w.write(tr, 0, tr.n_written)
    w.end(tr)


def status_record(tr: Trace) -> dict[str, str]:
    """out: the run's outcome as metadata strings."""
    return {"status": tr.status, "n_written": str(tr.n_written),
            "n_planned": str(len(tr.t)), "diverged": str(tr.diverged).lower(),
            "diverged_at": "" if tr.diverged_at is None else repr(tr.diverged_at),
            "reason": tr.reason or "", "wall_s": repr(tr.wall_s)}


def read(path: str | Path) -> Trace:
    """in: a ``.mcap`` written by tdo_mj.  out: the Trace it holds (ticks as recorded; t
    rebuilt as k·L so values match the runner's bit for bit).  Raises UserError when the
    file is unreadable, truncated or not a tdo_mj recording."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            if reader.get_summary() is None:
                raise UserError(f"{p}: no MCAP summary (truncated or still being written)")
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            if meta.get("tdo_mj", {}).get("format") != FORMAT:
                raise UserError(f"{p}: not a tdo_mj recording (no '{FORMAT}' metadata)")
            topics = [f"/{g}" for g in GROUPS]
            got: dict[str, tuple[list, list, object]] = {}
            for schema, channel, message in reader.iter_messages(topics=topics):
                ts, ds, _ = got.setdefault(channel.topic, ([], [], (schema, channel)))
                ts.append(message.log_time)
                ds.append(message.data)
    except UserError:
        raise
    except Exception as e:  # any decoding failure of a damaged file
        raise UserError(f"{p}: unreadable MCAP ({type(e).__name__}: {e})") from None
    head = meta["tdo_mj"]
    return _assemble(p, head, meta.get("tdo_mj.status"), got)


def _assemble(p: Path, head: dict, status: dict | None, got: dict) -> Trace:
    kind, L = head["kind"], float(head["L"])
    cols = columns(kind)
    arrays = {}
    times = None
    for g in GROUPS:
        if f"/{g}" not in got:
            arrays[g] = np.empty((0, len(cols[g])))
            continue
        ts, ds, (schema, channel) = got[f"/{g}"]
        ts = np.array(ts, dtype=np.int64)
        if times is None:
            times = ts
        elif not np.array_equal(ts, times):
            raise UserError(f"{p}: channel /{g} has different times from the others")
        arrays[g] = _decode(p, g, cols[g], schema, channel, ds)
    tr = trace_from_arrays(p, head["variant"], kind, L,
                           np.zeros(0, np.int64) if times is None else times, arrays)
    apply_status(tr, status, head)
    return tr


def trace_from_arrays(p: Path, variant: str, kind: str, L: float, times_ns: np.ndarray,
                      arrays: dict[str, np.ndarray]) -> Trace:
    """in: the file, tick times (ns) and each group's (n, columns) array, as a recording
    holds them.  out: the Trace (t = k·L, y_d reshaped to (n, q, n + 1)); UserError when
    the times do not increase (a damaged file)."""
    n = len(times_ns)
    if n > 1 and not (np.diff(times_ns) > 0).all():
        raise UserError(f"{p}: tick times are not strictly increasing (a damaged file)")
    k = np.rint(times_ns / (L * 1e9)).astype(np.int64)
    q = len(columns(kind)["y_true"])
    yd = arrays["y_d"].reshape(n, q, order(kind) + 1)
    return Trace(variant=variant, t=k * L, x=arrays["x"], y_true=arrays["y_true"],
                 y_meas=arrays["y_meas"], z_hat=arrays["z_hat"], d_hat=arrays["d_hat"],
                 u=arrays["u"], y_d=yd, z_true=arrays["z_true"], d_true=arrays["d_true"],
                 n_written=n)


def apply_status(tr: Trace, status: dict | None, head: dict) -> None:
    """Fill a loaded trace's flags and meta from the header and status records;
    ``meta["fingerprint"]`` is the recording machine's fingerprint as a dict ({} for a file
    made before fingerprints were recorded)."""
    if status is None:
        tr.status = "incomplete"
    else:
        tr.status = status.get("status", "incomplete")
        tr.diverged = status.get("diverged") == "true"
        at = status.get("diverged_at")
        tr.diverged_at = float(at) if at else None
        tr.reason = status.get("reason") or None
        tr.wall_s = float(status.get("wall_s") or 0.0)
    tr.meta = {**head, "L": float(head["L"]), "decimate": int(head.get("decimate", 1)),
               "fingerprint": provenance.parse(head.get("fingerprint"))}


def _decode(p: Path, g: str, cols: tuple[str, ...], schema, channel, ds: list) -> np.ndarray:
    if channel.metadata.get("columns") == ",".join(cols):
        fast = P.decode_rows(b"".join(ds), len(cols), len(ds))
        if fast is not None:
            return fast
    try:  # any valid protobuf encoding of the schema, field by name
        Msg = P.classes_from_schema(schema.data, schema.name)
        out = np.empty((len(ds), len(cols)))
        for i, d in enumerate(ds):
            m = Msg.FromString(d)
            out[i] = [getattr(m, c) for c in cols]
        return out
    except Exception as e:
        raise UserError(f"{p}: channel /{g} does not decode as {schema.name} "
                        f"({type(e).__name__}: {e})") from None
