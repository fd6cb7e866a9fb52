"""A sweep's files: ``rows.jsonl`` (appended as shards finish — what a resumed sweep
keeps), ``sweep.parquet`` (one row per member × variant), ``summary.json`` (each metric
over each axis) and, with the report extra, heat maps.

Parquet, through pyarrow: rerun-sdk already depends on it, so it is always there and no
CSV fallback is needed; it keeps column types (floats, bools, nulls) that CSV loses.
"""

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from tdo_mj.apps.sweep.columns import unit
from tdo_mj.apps.sweep.execute import Lane
from tdo_mj.base import atomic, figure, provenance
from tdo_mj.base.errors import UserError
from tdo_mj.base.leftovers import alive


class Rows:
    """in: rows as they finish.  out: ``DIR/rows.jsonl``, one JSON object per line, the
    first line naming the sweep's digest."""

    def __init__(self, folder: Path, digest: str, fresh: bool = False):
        self.path = folder / "rows.jsonl"
        self.rows: list[dict] = []
        self.resumed = 0
        self.discarded = False
        folder.mkdir(parents=True, exist_ok=True)
        if self.path.exists() and not fresh:
            lines = self.path.read_text(encoding="utf-8", errors="replace").splitlines()
            try:
                head = json.loads(lines[0]) if lines else {}
            except json.JSONDecodeError:
                head = {}
            head = head if isinstance(head, dict) else {}
            if head.get("digest") == digest:
                seen = set()
                for ln in lines[1:]:
                    try:
                        r = json.loads(ln)
                        key = (r["member"], r["variant"])
                    except (json.JSONDecodeError, TypeError, KeyError):  # a line cut by an
                        break  # interrupt, or damaged: what follows is run again
                    if key not in seen:  # a lane written twice is kept once
                        seen.add(key)
                        self.rows.append(r)
                self.resumed = len(self.rows)
            else:
                self.discarded = bool(lines)
        with open(self.path, "w") as f:  # rewrite: header and the whole lines kept
            f.write(json.dumps({"digest": digest}) + "\n")
            for r in self.rows:
                f.write(json.dumps(r) + "\n")

    def done(self) -> set[Lane]:
        return {Lane(r["member"], r["variant"]) for r in self.rows}

    def add(self, rows: list[dict]) -> None:
        with open(self.path, "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.rows += rows


@contextmanager
def locked(folder: Path) -> Iterator[None]:
    """in: a sweep's output folder.  Holds ``folder/.lock`` (this process's id) while the
    sweep writes: a second sweep into the folder is refused in one line; a lock left by a
    process that is gone is taken over."""
    lock = folder / ".lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            pid = _pid_in(lock)
            if pid is not None and alive(pid):
                raise UserError(f"{folder}: another sweep (process {pid}) is writing this "
                                f"folder; wait for it or use another --out") from None
            lock.unlink(missing_ok=True)  # its process is gone
    else:
        raise UserError(f"{folder}: cannot take the lock {lock}")
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _pid_in(lock: Path) -> int | None:
    try:
        return int(lock.read_text().strip())
    except (OSError, ValueError):
        return None


def ordered(rows: list[dict], variant_order: list[str]) -> list[dict]:
    """out: rows in member order, variants as in the scenario (executor-independent)."""
    return sorted(rows, key=lambda r: (r["member"], variant_order.index(r["variant"])))


def _cell(v):
    return json.dumps(v) if isinstance(v, list | dict) else v


def write_parquet(rows: list[dict], path: Path) -> None:
    """in: rows.  out: ``path`` (written whole or not at all); lists become JSON text; the
    schema's metadata ``tdo_mj.fingerprint`` holds the machine's fingerprint (JSON)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, list] = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, [])
    table = pa.table({k: [_cell(r.get(k)) for r in rows] for k in cols},
                     metadata={"tdo_mj.fingerprint": provenance.as_json()})
    with atomic.file(path) as tmp:
        pq.write_table(table, tmp)


def summary(rows: list[dict], axes: list[str]) -> dict:
    """out: {axis: {variant: {level: {n, diverged, diverged_fraction, metric: {median, mean,
    min, max} over the runs that completed}}}}; random axes are binned into quintiles. The
    median is the statistic the text summary and the heat maps show."""
    metrics_ = [k for k in rows[0]
                if k.startswith(("tracking", "estimation_rms", "u_peak", "torque."))]
    out: dict = {}
    for ax in axes:
        col = f"axis:{ax}"
        vals = [r[col] for r in rows]
        numeric = all(isinstance(v, int | float) for v in vals)
        levels = sorted({json.dumps(v) for v in vals})
        binned = numeric and len(levels) > 12
        if binned:
            edges = np.quantile(np.array(vals, float), np.linspace(0, 1, 6))
        out[ax] = {}
        for var in dict.fromkeys(r["variant"] for r in rows):
            per: dict = {}
            for r in rows:
                if r["variant"] != var:
                    continue
                if binned:
                    j = min(int(np.searchsorted(edges, r[col], side="right")) - 1, 4)
                    key = f"[{edges[j]:.4g}, {edges[j + 1]:.4g}]"
                else:
                    key = json.dumps(r[col])
                per.setdefault(key, []).append(r)
            out[ax][var] = {lv: _stats(rs, metrics_) for lv, rs in per.items()}
    return out


def _stats(rs: list[dict], metrics_: list[str]) -> dict:
    div = sum(bool(r["diverged"]) for r in rs)
    works = sum(bool(r.get("works")) for r in rs)
    s = {"n": len(rs), "diverged": div, "diverged_fraction": div / max(len(rs), 1),
         "works": works, "works_fraction": works / max(len(rs), 1)}
    for m in metrics_:
        v = np.array([r[m] for r in rs if not r["diverged"] and r.get(m) is not None], float)
        v = v[np.isfinite(v)]
        s[m] = None if not len(v) else {"median": float(np.median(v)), "mean": float(v.mean()),
                                        "min": float(v.min()), "max": float(v.max())}
    return s


def heatmap(rows: list[dict], x: str, y: str, metric: str, variant: str, path: Path,
            baseline: str | None = None) -> Path:
    """A metric (median over the other axes, log colour, in its unit) over two axes;
    diverged members count as missing and their share is printed in each cell, a cell
    whose every run works (docs/theory.md §17) is marked ✓. The title gives the true-state
    variant ``baseline``'s median of the same metric and says when no run works."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs = [r for r in rows if r["variant"] == variant]
    xs = sorted({json.dumps(r[f"axis:{x}"]) for r in rs}, key=_sort_key)
    ys = sorted({json.dumps(r[f"axis:{y}"]) for r in rs}, key=_sort_key)
    V = np.full((len(ys), len(xs)), np.nan)
    D = np.zeros((len(ys), len(xs)))
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            cell = [r for r in rs if json.dumps(r[f"axis:{x}"]) == xv and
                    json.dumps(r[f"axis:{y}"]) == yv]
            ok = [r[metric] for r in cell if not r["diverged"] and r.get(metric) is not None]
            D[i, j] = sum(bool(r["diverged"]) for r in cell) / max(len(cell), 1)
            if ok:
                V[i, j] = float(np.median(ok))
    W = np.array([[all(r.get("works") for r in rs if json.dumps(r[f"axis:{x}"]) == xv and
                       json.dumps(r[f"axis:{y}"]) == yv) for xv in xs] for yv in ys])
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        im = ax.imshow(np.log10(V), origin="lower", aspect="auto", cmap="viridis")
    for i in range(len(ys)):
        for j in range(len(xs)):
            t = "diverged" if np.isnan(V[i, j]) else f"{V[i, j]:.3g}"
            if D[i, j] and not np.isnan(V[i, j]):
                t += f"\n({D[i, j]:.0%} div.)"
            t += " ✓" if W[i, j] else ""
            ax.text(j, i, t, ha="center", va="center", fontsize=7, color="w")
    ax.set_xticks(range(len(xs)), [_short(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_short(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    u = unit(metric)
    fig.colorbar(im, ax=ax, label=f"log10 {metric}" + (f" / {u}" if u else ""))
    ax.set_title(_title(rows, metric, variant, baseline), fontsize=9)
    return figure.save(fig, path)


def _title(rows: list[dict], metric: str, variant: str, baseline: str | None) -> str:
    """out: a heat map's title: the metric and its unit, the true-state median, how many
    of the variant's runs work (✓: every run of the cell works)."""
    u = unit(metric)
    rs = [r for r in rows if r["variant"] == variant]
    works = sum(bool(r.get("works")) for r in rs)
    t = f"{metric}{f' ({u})' if u else ''}, {variant}: median over the other axes"
    base = [r[metric] for r in rows if r["variant"] == baseline and r.get(metric) is not None
            and not r["diverged"]]
    if baseline and baseline != variant and base:
        t += f"; true states {float(np.median(base)):.3g}"
    return t + ("\nno run works (docs/theory.md §17)" if not works else
                f"\n{works} of {len(rs)} runs work (✓: all of a cell's)")


def _sort_key(s: str):
    v = json.loads(s)
    return (0, v, "") if isinstance(v, int | float) else (1, 0, s)


def _short(s: str) -> str:
    v = json.loads(s)
    return f"{v:.3g}" if isinstance(v, float) else str(v)
