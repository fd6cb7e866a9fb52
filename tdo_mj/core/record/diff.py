"""Traces as a library for users' own tests: load recordings back, compare traces.

    from tdo_mj.core.record import load, assert_traces_close
    assert_traces_close(load("logs/x/tdo.mcap"), load("tests/golden/x/tdo.mcap"), rtol=1e-9)

Ticks are matched by index (t = k·L), so a full trace compares against a decimated one on
the ticks both hold; a trace that stops early differs at the first tick it lacks.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import short
from tdo_mj.core.record import mcapio, rrdio
from tdo_mj.core.record.layout import GROUPS, columns
from tdo_mj.core.trace import Trace

MCAP_MAGIC, RRD_MAGIC = b"\x89MCAP0\r\n", b"RRF2"


def load(path: str | Path) -> dict[str, Trace]:
    """in: a ``.mcap``, a ``.rrd`` or a run folder (``logs/<name>/``: its ``.mcap`` files).
    out: {variant: Trace}. Raises UserError (unreadable, truncated, not a tdo_mj recording)."""
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap")) or sorted(p.glob("*.rrd"))
        if not files:
            raise UserError(f"{p}: folder holds no .mcap or .rrd recording")
        out: dict[str, Trace] = {}
        for f in files:
            out.update(load(f))
        return out
    if not p.is_file():
        raise UserError(f"{p}: no such file")
    if recording_format(p) == "mcap":
        tr = mcapio.read(p)
        return {tr.variant: tr}
    return rrdio.read(p)


def recording_format(p: Path) -> str:
    """in: a file.  out: ``mcap`` or ``rrd`` by its magic bytes; UserError otherwise."""
    with open(p, "rb") as f:
        magic = f.read(8)
    if magic == MCAP_MAGIC:
        return "mcap"
    if magic[:4] == RRD_MAGIC:
        return "rrd"
    raise UserError(f"{p}: not a recording (expected an MCAP or Rerun .rrd file)")


@dataclass
class Difference:
    """Where two traces part: the first tick, and how many ticks differ."""

    variant: str
    signal: str  # e.g. "z_hat[z13]", or "ticks", "diverged"
    t: float | None
    actual: object
    expected: object
    count: int = 1

    def __str__(self) -> str:
        at = "" if self.t is None else f" at t = {self.t:.6g} s"
        more = f" ({self.count} ticks differ)" if self.count > 1 else ""
        return (f"variant {self.variant}: {self.signal} differs{at}: actual {_fmt(self.actual)}"
                f", expected {_fmt(self.expected)}{more}")


def _fmt(v) -> str:
    return f"{v:.17g}" if isinstance(v, float) else str(v)


def _ticks(tr: Trace) -> np.ndarray:
    L = tr.meta.get("L") or (tr.t[1] - tr.t[0] if len(tr.t) > 1 else 1.0)
    return np.rint(tr.t[: tr.n_written] / L).astype(np.int64)


def differences(actual: Trace, expected: Trace, rtol: float = 0.0, atol: float = 0.0,
                signals: list[str] | None = None) -> list[Difference]:
    """out: the first difference of each signal column beyond ``atol + rtol·|expected|``
    (NaN equals NaN, ±inf equals itself), a tick-set and a divergence-flag difference."""
    v = expected.variant
    kind = expected.meta.get("kind") or actual.meta.get("kind")
    want = _select(kind, signals)
    out = []
    if actual.diverged != expected.diverged:
        out.append(Difference(v, "diverged", None, actual.diverged, expected.diverged))
    ka, ke = _ticks(actual), _ticks(expected)
    da, de = int(actual.meta.get("decimate", 1)), int(expected.meta.get("decimate", 1))
    step = max(da, de)
    ka_c, ke_c = ka[ka % step == 0], ke[ke % step == 0]
    common = np.intersect1d(ka_c, ke_c)
    only = np.setxor1d(ka_c, ke_c)
    if len(only):
        k = int(only[0])
        L = expected.meta.get("L", 1.0)
        out.append(Difference(v, "ticks", k * L, f"{len(ka_c)} ticks ({actual.status})",
                              f"{len(ke_c)} ticks ({expected.status})"))
    ia = np.searchsorted(ka, common)
    ie = np.searchsorted(ke, common)
    t = expected.t[ie]
    for g, cols in want.items():
        A, E = getattr(actual, g), getattr(expected, g)
        if A is None or E is None:
            continue
        A = A[ia].reshape(len(ia), -1)
        E = E[ie].reshape(len(ie), -1)
        with np.errstate(all="ignore"):
            bad = ~(np.abs(A - E) <= atol + rtol * np.abs(E))
            bad &= ~((A == E) | (np.isnan(A) & np.isnan(E)))
        for c in cols:
            rows = np.nonzero(bad[:, c])[0]
            if len(rows):
                r = rows[0]
                out.append(Difference(v, f"{g}[{columns(kind)[g][c]}]", float(t[r]),
                                      float(A[r, c]), float(E[r, c]), len(rows)))
    out.sort(key=lambda d: (d.t is not None, d.t if d.t is not None else 0.0))
    return out


def _select(kind: str, signals: list[str] | None) -> dict[str, list[int]]:
    cols = columns(kind)
    if not signals:
        return {g: list(range(len(cols[g]))) for g in GROUPS}
    out: dict[str, list[int]] = {}
    for s in signals:
        g, _, c = s.partition("[")
        if g not in cols:
            raise UserError(f"--signals: unknown signal {s!r}; expected one of "
                            f"{', '.join(GROUPS)} (optionally group[column])")
        if c:
            c = c.rstrip("]")
            if c not in cols[g]:
                raise UserError(f"--signals: {g} has no column {c!r}; it has "
                                f"{', '.join(cols[g])}")
            out.setdefault(g, []).append(cols[g].index(c))
        else:
            out[g] = list(range(len(cols[g])))
    return out


def comparable(actual: dict[str, Trace], expected: dict[str, Trace]) -> None:
    """in: {variant: Trace} twice.  Raises UserError ``not comparable: <why>`` when the two
    cannot be compared signal by signal, so that no answer of equal or different would mean
    anything: recordings of other robots, no variant in common (when both hold some), or a
    shared variant whose signal has another width."""
    robots = [sorted({str(tr.meta.get("kind")) for tr in d.values() if tr.meta.get("kind")})
              for d in (actual, expected)]
    if all(robots) and robots[0] != robots[1]:
        raise UserError(f"not comparable: recordings of other robots (actual: "
                        f"{', '.join(robots[0])}; expected: {', '.join(robots[1])})")
    if actual and expected and not set(actual) & set(expected):
        raise UserError(f"not comparable: no variant in common (actual: "
                        f"{short(', '.join(sorted(actual)), 80)}; expected: "
                        f"{short(', '.join(sorted(expected)), 80)})")
    for v in sorted(set(actual) & set(expected)):
        for g in GROUPS:
            a, e = getattr(actual[v], g), getattr(expected[v], g)
            if a is not None and e is not None and a.shape[1:] != e.shape[1:]:
                raise UserError(f"not comparable: variant {v}: {g} is {a.shape[1:]} per tick "
                                f"in actual, {e.shape[1:]} in expected")


def diff(actual: dict[str, Trace], expected: dict[str, Trace], rtol: float = 0.0,
         atol: float = 0.0, signals: list[str] | None = None) -> list[Difference]:
    """in: {variant: Trace} twice.  out: every variant's differences (a variant present in
    only one side is a difference); UserError when they are not :func:`comparable`."""
    comparable(actual, expected)
    out = []
    for v in sorted(set(actual) | set(expected)):
        if v not in actual or v not in expected:
            out.append(Difference(v, "variant", None, "present" if v in actual else "absent",
                                  "present" if v in expected else "absent"))
            continue
        out += differences(actual[v], expected[v], rtol, atol, signals)
    return out


def assert_traces_close(actual: "Trace | dict | str | Path", expected: "Trace | dict | str | Path",
                        rtol: float = 1e-9, atol: float = 1e-12,
                        signals: list[str] | None = None) -> None:
    """in: Traces, {variant: Trace} dicts or recording paths.  Raises AssertionError naming
    the signal, the first time and both values where they part (first difference first)."""
    a, e = _as_dict(actual), _as_dict(expected)
    diffs = diff(a, e, rtol, atol, signals)
    if diffs:
        lines = [str(d) for d in diffs[:8]]
        more = f"\n  … and {len(diffs) - 8} more" if len(diffs) > 8 else ""
        raise AssertionError(f"traces differ (rtol={rtol:g}, atol={atol:g}):\n  "
                             + "\n  ".join(lines) + more)


def _as_dict(x) -> dict[str, Trace]:
    if isinstance(x, Trace):
        return {x.variant: x}
    if isinstance(x, str | Path):
        return load(x)
    return dict(x)
