"""Running a sweep file: members batched (or on Ray), rows appended as shards finish,
the table, summary and heat maps written (``tdo-mj sweep`` prints :func:`run_sweep`'s
result)."""

import importlib.util
import json
import sys
from pathlib import Path

import yaml

from tdo_mj.apps.outputs import run_scenario
from tdo_mj.apps.sweep import execute, output, spec
from tdo_mj.base import defaults as D
from tdo_mj.base import interrupt
from tdo_mj.base.atomic import check_destination


def run_sweep(path: str | Path, out: str | Path = D.OUT, executor: str = D.EXECUTOR,
              address: str | None = None, fresh: bool = False, nthread: int = D.THREADS,
              quiet: bool = False, duration_scale: float = D.DURATION_SCALE,
              record: bool = True,
              large: bool = False) -> dict:
    """in: a sweep file, an output folder.  out: {"folder", "rows", "files", "resumed"};
    writes ``DIR/<name>/`` (rows.jsonl, sweep.parquet, summary.json, heat maps, recordings
    of the members the file names). Resumes from rows.jsonl unless ``fresh``. SIGINT/SIGTERM
    stop it between batches (:mod:`tdo_mj.base.interrupt`), the finished rows kept."""
    sw = spec.load(path, duration_scale, large)  # validation: a Ctrl-C stops it at once
    folder = check_destination(Path(out) / sw.name, "into", probe=True)
    with interrupt.deferred(), output.locked(folder):
        return _run(sw, folder, executor, address, fresh, nthread, quiet, record)


def _run(sw, folder: Path, executor, address, fresh, nthread, quiet, record) -> dict:
    rows = output.Rows(folder, sw.digest(), fresh)
    say = (lambda s: None) if quiet else (lambda s: print(s, file=sys.stderr))
    if rows.discarded:
        say(f"  {folder}/rows.jsonl was for another version of the sweep: starting afresh")
    total = sum(len(m.sc.variants) for m in sw.members)
    todo = execute.shards(sw, rows.done())
    if rows.resumed:
        say(f"  resuming: {rows.resumed} of {total} lanes already done")

    bar = None if quiet else execute.progress(total)
    if bar is not None:
        bar.update(rows.resumed)

    def on_rows(rs, i, n):
        rows.add(rs)
        if bar is not None:
            bar.update(len(rs))

    try:
        if executor == "ray":
            execute.run_ray(sw, todo, on_rows, address)
        else:
            execute.run_local(sw, todo, on_rows, nthread)
    except KeyboardInterrupt:
        say(f"  sweep interrupted: {len(rows.rows)} of {total} lanes done (kept; run it again "
            f"to resume)")
        raise
    finally:
        if bar is not None:
            bar.close()
    variant_order = [v.name for v in sw.members[0].sc.variants]
    allrows = output.ordered(rows.rows, variant_order)
    files = [folder / "rows.jsonl"]
    output.write_parquet(allrows, folder / "sweep.parquet")
    files.append(folder / "sweep.parquet")
    summ = output.summary(allrows, [a.path for a in sw.axes])
    (folder / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    files.append(folder / "summary.json")
    files += _heatmaps(sw, allrows, folder, variant_order)
    notes = []
    if sw.heatmaps and importlib.util.find_spec("matplotlib") is None:
        notes.append(f"heat maps skipped ({len(sw.heatmaps)} asked for): they need matplotlib, "
                     f"pip install 'tdo-mj[report]'")
    if record:
        files += _record(sw, allrows, folder, variant_order)
    return {"folder": folder, "rows": allrows, "files": files, "resumed": rows.resumed,
            "sweep": sw, "notes": notes}


def _heatmaps(sw, rows, folder: Path, variants) -> list[Path]:
    import importlib.util

    if not sw.heatmaps or importlib.util.find_spec("matplotlib") is None:
        return []
    out = []
    for h in sw.heatmaps:
        metric = h.get("metric", sw.metric)
        for v in ([h["variant"]] if "variant" in h else variants):
            name = f"heatmap_{metric}_{h['x']}_{h['y']}_{v}.png".replace("/", "_")
            out.append(output.heatmap(rows, h["x"], h["y"], metric, v, folder / name,
                                      true_states(sw)))
    return out


def true_states(sw: spec.Sweep) -> str | None:
    """out: the name of the sweep's true-state variant (observer kind ``oracle``), or None."""
    return next((v.name for v in sw.members[0].sc.variants if v.observer.kind == "oracle"),
                None)


def pick(sw: spec.Sweep, rows: list[dict], which: str | int, variant: str) -> int | None:
    """out: the member index of ``best``/``worst`` (by the sweep's metric among the
    variant's completed rows), or the index itself."""
    if isinstance(which, int):
        return which
    ok = [r for r in rows if r["variant"] == variant and not r["diverged"]
          and r.get(sw.metric) is not None]
    if not ok:
        return None
    def key(r):
        return (r[sw.metric])
    return (min(ok, key=key) if which == "best" else max(ok, key=key))["member"]


def _record(sw, rows, folder: Path, variants) -> list[Path]:
    out = []
    chosen = dict.fromkeys(i for i in (pick(sw, rows, w, variants[0]) for w in sw.record)
                           if i is not None)
    for i in chosen:
        m = sw.members[i]
        d = folder / "members"
        d.mkdir(exist_ok=True)
        f = d / f"{m.data['name']}.yaml"
        f.write_text(f"# member {i} of {sw.name}: {json.dumps(m.values)}\n"
                     + yaml.safe_dump(m.data, allow_unicode=True, sort_keys=False))
        sc, _, _ = run_scenario(f, d, progress=False, base=sw.base.parent)
        out.append(d / sc.name)
    return out
