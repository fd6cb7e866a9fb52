"""Protobuf schemas built at run time (``descriptor_pb2``), no generated code.

- ``tdo_mj.<kind>.<Group>``: one message per signal group, one ``double`` field per column
  (named as in :mod:`layout`), so Foxglove plots ``/z_hat.z13`` directly.
- ``foxglove.FrameTransforms`` and ``foxglove.SceneUpdate``: the subset of Foxglove's own
  schemas we write, with Foxglove's field numbers, so its 3D panel and Rerun's MCAP
  importer recognise them by name.

The signal messages are all-double and fixed-size, so :func:`encode_rows` writes a whole
block of them with one numpy copy; they are ordinary protobuf (any decoder reads them).
"""

from functools import cache

import numpy as np
from google.protobuf import (
    descriptor_pb2,
    descriptor_pool,
    duration_pb2,
    message_factory,
    timestamp_pb2,
)

from tdo_mj.core.record.layout import columns

F = descriptor_pb2.FieldDescriptorProto
ERRORS = "Errors"


def message_name(group: str) -> str:
    """out: the CamelCase message name of a group (``z_hat`` → ``ZHat``)."""
    return "".join(p[:1].upper() + p[1:] for p in group.split("_"))


def error_columns(kind: str) -> tuple[str, ...]:
    """out: the columns of the derived ``/errors`` channel (not read back)."""
    c = columns(kind)
    return (*(f"tracking_{o}" for o in c["y_true"]), *(f"estimation_{z}" for z in c["z_hat"]),
            *(f"estimation_{d}" for d in c["d_hat"]))


def _signals_file(kind: str) -> descriptor_pb2.FileDescriptorProto:
    f = descriptor_pb2.FileDescriptorProto(name=f"tdo_mj/{kind}.proto", package=f"tdo_mj.{kind}",
                                           syntax="proto3")
    groups = {message_name(g): cols for g, cols in columns(kind).items()}
    groups[ERRORS] = error_columns(kind)
    for mname, cols in groups.items():
        m = f.message_type.add(name=mname)
        for i, c in enumerate(cols, 1):
            m.field.add(name=c, number=i, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    return f


def _msg(f, name: str, fields: list[tuple]) -> None:
    """Add message ``name``: fields are (name, number, type[, type_name[, repeated]])."""
    m = f.message_type.add(name=name)
    for fname, num, typ, *rest in fields:
        kw = {"type_name": rest[0]} if rest else {}
        label = F.LABEL_REPEATED if len(rest) > 1 and rest[1] else F.LABEL_OPTIONAL
        m.field.add(name=fname, number=num, type=typ, label=label, **kw)


def _foxglove_file() -> descriptor_pb2.FileDescriptorProto:
    f = descriptor_pb2.FileDescriptorProto(name="foxglove/tdo_mj_subset.proto",
                                           package="foxglove", syntax="proto3")
    f.dependency.extend(["google/protobuf/timestamp.proto", "google/protobuf/duration.proto"])
    D, S, B, M = F.TYPE_DOUBLE, F.TYPE_STRING, F.TYPE_BOOL, F.TYPE_MESSAGE
    ts, du = ".google.protobuf.Timestamp", ".google.protobuf.Duration"
    _msg(f, "Vector3", [("x", 1, D), ("y", 2, D), ("z", 3, D)])
    _msg(f, "Quaternion", [("x", 1, D), ("y", 2, D), ("z", 3, D), ("w", 4, D)])
    _msg(f, "Color", [("r", 1, D), ("g", 2, D), ("b", 3, D), ("a", 4, D)])
    _msg(f, "Pose", [("position", 1, M, ".foxglove.Vector3"),
                     ("orientation", 2, M, ".foxglove.Quaternion")])
    _msg(f, "FrameTransform", [("timestamp", 1, M, ts), ("parent_frame_id", 2, S),
                               ("child_frame_id", 3, S), ("translation", 4, M, ".foxglove.Vector3"),
                               ("rotation", 5, M, ".foxglove.Quaternion")])
    _msg(f, "FrameTransforms", [("transforms", 1, M, ".foxglove.FrameTransform", True)])
    prim = [("pose", 1, M, ".foxglove.Pose"), ("size", 2, M, ".foxglove.Vector3")]
    _msg(f, "CubePrimitive", [*prim, ("color", 3, M, ".foxglove.Color")])
    _msg(f, "SpherePrimitive", [*prim, ("color", 3, M, ".foxglove.Color")])
    _msg(f, "CylinderPrimitive", [*prim, ("bottom_scale", 3, D), ("top_scale", 4, D),
                                  ("color", 5, M, ".foxglove.Color")])
    _msg(f, "SceneEntity", [("timestamp", 1, M, ts), ("frame_id", 2, S), ("id", 3, S),
                            ("lifetime", 4, M, du), ("frame_locked", 5, B),
                            ("cubes", 8, M, ".foxglove.CubePrimitive", True),
                            ("spheres", 9, M, ".foxglove.SpherePrimitive", True),
                            ("cylinders", 10, M, ".foxglove.CylinderPrimitive", True)])
    _msg(f, "SceneUpdate", [("entities", 2, M, ".foxglove.SceneEntity", True)])
    return f


@cache
def _pool(kind: str) -> tuple[descriptor_pool.DescriptorPool, dict[str, bytes]]:
    """out: a pool with every schema, and each file's FileDescriptorSet by top message."""
    files = []
    for mod in (timestamp_pb2, duration_pb2):
        fp = descriptor_pb2.FileDescriptorProto()
        mod.DESCRIPTOR.CopyToProto(fp)
        files.append(fp)
    fox, sig = _foxglove_file(), _signals_file(kind)
    pool = descriptor_pool.DescriptorPool()
    for fp in (*files, fox, sig):
        pool.Add(fp)
    fox_set = descriptor_pb2.FileDescriptorSet(file=[*files, fox]).SerializeToString()
    sig_set = descriptor_pb2.FileDescriptorSet(file=[sig]).SerializeToString()
    return pool, {"foxglove": fox_set, "signals": sig_set}


def schema_data(kind: str, which: str) -> bytes:
    """in: robot kind, ``signals`` or ``foxglove``.  out: the serialized FileDescriptorSet
    an MCAP Schema record carries."""
    return _pool(kind)[1][which]


def message_class(kind: str, full_name: str) -> type:
    """out: a protobuf message class for ``full_name`` (e.g. ``foxglove.FrameTransforms``)."""
    pool, _ = _pool(kind)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(full_name))


def classes_from_schema(data: bytes, full_name: str) -> type:
    """in: an MCAP schema's FileDescriptorSet, a message name.  out: its class (for reading
    files written by anyone)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    known = set()
    while pending:  # add files after their dependencies
        progressed = False
        for fp in list(pending):
            if all(d in known for d in fp.dependency):
                pool.Add(fp)
                known.add(fp.name)
                pending.remove(fp)
                progressed = True
        if not progressed:
            raise ValueError("schema has unresolved dependencies")
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(full_name))


@cache
def _row_dtype(n_fields: int) -> np.dtype:
    fields = []
    for i in range(1, n_fields + 1):
        tag = _varint((i << 3) | 1)  # wire type 1: 64-bit
        fields += [(f"t{i}", "u1", (len(tag),)) if len(tag) > 1 else (f"t{i}", "u1"),
                   (f"v{i}", "<f8")]
    return np.dtype(fields)


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b, v = v & 0x7F, v >> 7
        out.append(b | (0x80 if v else 0))
        if not v:
            return bytes(out)


def encode_rows(values: np.ndarray) -> tuple[bytes, int]:
    """in: (m, n_fields) float64.  out: (m concatenated messages, bytes per message): field
    i+1 of message r holds values[r, i], every field written (NaN and 0 included)."""
    m, n = values.shape
    dt = _row_dtype(n)
    rec = np.empty(m, dtype=dt)
    for i in range(1, n + 1):
        rec[f"t{i}"] = np.frombuffer(_varint((i << 3) | 1), np.uint8) if i > 15 else (i << 3) | 1
        rec[f"v{i}"] = values[:, i - 1]
    return rec.tobytes(), dt.itemsize


def decode_rows(blob: bytes, n_fields: int, count: int) -> np.ndarray | None:
    """in: ``count`` concatenated messages from :func:`encode_rows`.  out: (count, n_fields)
    values, or None when the bytes are not exactly that layout (use a protobuf decoder)."""
    dt = _row_dtype(n_fields)
    if len(blob) != count * dt.itemsize:
        return None
    rec = np.frombuffer(blob, dtype=dt)
    for i in range(1, n_fields + 1):
        want = _varint((i << 3) | 1)
        tags = rec[f"t{i}"].reshape(count, -1)
        if not (tags == np.frombuffer(want, np.uint8)).all():
            return None
    return np.stack([rec[f"v{i}"] for i in range(1, n_fields + 1)], axis=1)
