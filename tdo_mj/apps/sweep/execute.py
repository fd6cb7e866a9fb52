"""Running a sweep: lanes (member × variant) grouped by what a batch must share, cut into
shards, each shard one :class:`BatchLoop` (plug-ins without a lane-shaped form run one
instance per lane inside it),
run here or on Ray. A shard is a pure function of its lanes, so the rows do not depend on
which executor ran it or in which order."""

from collections.abc import Callable
from dataclasses import dataclass

from tdo_mj.apps.sweep.batch import BatchLoop, group_key
from tdo_mj.apps.sweep.columns import TORQUE_COLUMNS
from tdo_mj.apps.sweep.spec import Sweep
from tdo_mj.base import interrupt
from tdo_mj.core import metrics
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace, row_bytes

SHARD = 64  # lanes per batch, at most
BATCH_BYTES = 512 * 2**20  # and no more lanes than keep a batch's traces within this


@dataclass(frozen=True)
class Lane:
    member: int
    variant: str


def shards(sw: Sweep, done: set[Lane] = frozenset(), size: int = SHARD) -> list[list[Lane]]:
    """out: the lanes still to run, grouped (same group key) and cut into shards of ≤ size,
    in a fixed order."""
    groups: dict[tuple, list[Lane]] = {}
    for m in sw.members:
        for v in m.sc.variants:
            lane = Lane(m.index, v.name)
            if lane in done:
                continue
            groups.setdefault(group_key(m.sc, v), []).append(lane)
    out = []
    for lanes in groups.values():
        sc = sw.members[lanes[0].member].sc
        n_ticks = sc.N
        fit = max(1, int(BATCH_BYTES // (n_ticks * row_bytes(sc.robot))))  # long: fewer lanes
        step = min(size, fit)
        out += [lanes[i:i + step] for i in range(0, len(lanes), step)]
    return out


def run_shard(sw: Sweep, lanes: list[Lane], nthread: int = 0) -> list[dict]:
    """in: a sweep and some of its lanes.  out: one row per lane (axis values, flags,
    metrics)."""
    pairs = []
    for ln in lanes:
        sc = sw.members[ln.member].sc
        pairs.append((sc, next(v for v in sc.variants if v.name == ln.variant)))
    traces = BatchLoop(pairs, nthread).run()
    return [row(sw, ln, sc, tr) for ln, (sc, _), tr in zip(lanes, pairs, traces, strict=True)]


def row(sw: Sweep, ln: Lane, sc: Scenario, tr: Trace) -> dict:
    """out: a lane's row: member, variant, axis values, status flags, flattened metrics."""
    m = metrics.metrics(tr, sc.kind, sc.reference.target)
    r = {"member": ln.member, "variant": ln.variant}
    r.update({f"axis:{k}": v for k, v in sw.members[ln.member].values.items()})
    r.update({"status": tr.status, "diverged": m["diverged"], "diverged_at": m["diverged_at"],
              "reason": m["reason"]})
    for o, t in m["tracking"].items():
        for k, v in t.items():
            r[f"tracking.{o}.{k}"] = v
    for k, v in m["estimation_rms"].items():
        r[f"estimation_rms.{k}"] = v
    for i, v in enumerate(m["u_peak"]):
        r[f"u_peak.{i + 1}"] = v
    for k in TORQUE_COLUMNS:
        for i, v in enumerate(m["torque"][k] or []):
            r[f"torque.{k}.{i + 1}"] = v
    r["tracking_rms"] = _mean([m["tracking"][o]["rms"] for o in m["tracking"]])
    r["works"], r["problems"] = m["works"]["works"], m["works"]["problems"]
    return r


def _mean(vals):
    vals = [v for v in vals if v is not None]
    return sum(vals) / len(vals) if vals else None


def run_local(sw: Sweep, todo: list[list[Lane]], on_rows: Callable, nthread: int = 0) -> None:
    """Run the shards here, one after another, handing each one's rows to ``on_rows``."""
    for i, lanes in enumerate(todo):
        interrupt.check()
        on_rows(run_shard(sw, lanes, nthread), i, len(todo))


def run_ray(sw: Sweep, todo: list[list[Lane]], on_rows: Callable,
            address: str | None = None) -> None:
    """Each shard a Ray task (the sweep file is re-read in the worker: files, not pickled
    models, cross the wire). Rows are handed over as shards finish."""
    try:
        import ray
    except ImportError:
        from tdo_mj.base.errors import UserError

        raise UserError("--executor ray: needs the ray extra: pip install 'tdo-mj[ray]'") from None
    started = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR")
        started = True
    try:
        task = ray.remote(_ray_shard)
        pending = {task.remote(str(sw.path), sw.duration_scale,
                               [(ln.member, ln.variant) for ln in lanes]): None
                   for lanes in todo}
        n = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            pending.pop(ready[0])
            on_rows(ray.get(ready[0]), n, len(todo))
            n += 1
    finally:
        if started:
            ray.shutdown()


def _ray_shard(path: str, scale: float, lanes: list[tuple[int, str]]) -> list[dict]:
    from tdo_mj.apps.sweep import spec

    sw = spec.load(path, scale, large=True)  # the driver checked its size
    return run_shard(sw, [Lane(m, v) for m, v in lanes], nthread=1)


def progress(total: int):
    """out: a tqdm bar over the sweep's lanes (with an ETA; silent when stderr is not a
    terminal)."""
    from tdo_mj.core.runner import progress_bar

    return progress_bar(total, "  sweep", "lane")
