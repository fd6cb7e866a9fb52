"""The comparison protocol run end to end (docs/theory.md §12.7): :class:`Config` (its
sizes), :func:`run` (every step, the compare.json document) and :func:`build` (that, and
the folder written)."""

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from tdo_mj.apps.compare import PROTOCOL, tuning
from tdo_mj.apps.compare import accuracy as acc
from tdo_mj.apps.compare import closedloop as cl
from tdo_mj.apps.compare import cost as co
from tdo_mj.apps.compare import estimators as est
from tdo_mj.apps.compare import trajectories as tj
from tdo_mj.base import interrupt
from tdo_mj.base.errors import UserError
from tdo_mj.parts import registry

RESOLUTIONS = tuple(2 ** k for k in range(10, 21, 2))  # counts per revolution, joint side
NOISES = (0.0, 1e-6, 1e-5, 1e-4, 1e-3)  # rad
MODEL_ERROR = 0.7  # the controller's model_scale of the paper's error cases (…-error30)


@dataclass(frozen=True)
class Config:
    """The protocol's sizes: robots and kinds compared (None: all — every robot of the paper
    cases, every registered kind), the factor on every
    scenario's duration, the sensor grid, seeds, the tuner's grids, the cost's batch, the
    model scale every estimator is also judged with (open loop, shipped sensor)."""

    robots: tuple[str, ...] | None = None
    kinds: tuple[str, ...] | None = None
    duration_scale: float = 1.0
    resolutions: tuple[int, ...] = RESOLUTIONS
    noises: tuple[float, ...] = NOISES
    calibration_seeds: tuple[int, ...] = (0,)
    evaluation_seeds: tuple[int, ...] = (1, 2)
    tune_points: int = 13
    tune_rounds: int = 4
    tune_refine: int = 7
    cost_batch: int = 256
    cost_updates: int = 2000
    closed_loop: bool = True
    model_error: float = MODEL_ERROR

    def skip(self, duration: float) -> float:
        """out: the start of a run the errors leave out (the observers' start), s."""
        return min(0.2, duration / 5)

    def as_json(self) -> dict:
        """out: the sizes as JSON, with the sensor points."""
        return {**asdict(self), "points": [p.as_json() for p in self.points()]}

    def points(self) -> list[acc.Point]:
        """out: the shipped sensor, then the grid (resolution-major)."""
        return [acc.Point()] + [acc.Point(c, s) for c in self.resolutions for s in self.noises]


QUICK = Config(duration_scale=0.25, resolutions=(2 ** 12, 2 ** 20), noises=(0.0, 1e-4),
               evaluation_seeds=(1,), tune_points=7, tune_rounds=1, tune_refine=5,
               cost_updates=300)


def config(quick: bool = False, duration_scale: float | None = None,
           robots: list[str] | None = None, kinds: list[str] | None = None) -> Config:
    """in: the command's options.  out: the Config; UserError (one line) for a bad one."""
    cfg = QUICK if quick else Config()
    if duration_scale is not None:
        if not 0 < duration_scale <= 1:
            raise UserError(f"--duration-scale: must be in (0, 1], got {duration_scale:g}")
        cfg = replace(cfg, duration_scale=float(duration_scale))
    if robots is not None:
        known = bases()
        for r in robots:
            if r not in known:
                raise UserError(f"--robots: {r!r} is not a robot of the paper cases; "
                                f"expected some of {', '.join(known)}")
        cfg = replace(cfg, robots=tuple(dict.fromkeys(robots)))
    return replace(cfg, kinds=est.check_kinds(kinds))


def bases() -> dict[str, str]:
    """out: {robot: the first paper case of it} — the scenario its trajectories edit."""
    out: dict[str, str] = {}
    for stem in cl.CASES:
        out.setdefault(cl.case_robot(stem), stem)
    return out


def build(out: Path, cfg: Config, say: Callable[[str], None] | None = None) -> dict:
    """in: the output folder, the protocol's sizes, a progress callback (phase lines).
    out: {"doc" (compare.json), "folder", "files", "notes"}; writes the folder whole."""
    from tdo_mj.apps.compare import document

    doc = run(cfg, say)
    folder, files, fig_note = document.write(out, doc)
    return {"doc": doc, "folder": folder, "files": files, "notes": doc["notes"] + fig_note}


def run(cfg: Config, say: Callable[[str], None] | None = None) -> dict:
    """in: the protocol's sizes, a progress callback.  out: compare.json's document (every
    step run; nothing written)."""
    from tdo_mj.apps.compare import document

    say = say or (lambda s: None)
    t0 = time.perf_counter()
    stems = bases()
    plants, table, notes = {}, {}, []
    for r in cfg.robots or stems:
        say(f"{r}: true-state trajectories ({stems[r]})")
        plants[r] = tj.record(stems[r], cfg.duration_scale)
        table[r] = resolve_all(plants[r], cfg)
    tuned = tune_all(plants, table, cfg, notes, say)
    openloop = evaluate_all(plants, table, cfg, notes, say)
    closed = closed_all(plants, table, cfg, say) if cfg.closed_loop else {}
    cost = cost_all(plants, table, cfg, say)
    return document.json_doc(cfg, plants, table, tuned, openloop, closed, cost, notes,
                             time.perf_counter() - t0)


def resolve_all(P: tj.Trajectories, cfg: Config) -> dict[str, est.Resolved]:
    """out: {label: Resolved} of every estimator on this robot (skipped ones too, with the
    reason; no ``.shipped`` row for a kind no shipped scenario of the robot names)."""
    shipped = [v.observer.entry for v in P.base.variants]
    ctx = est.context(P.base.robot, P.base.L, P.true_params, P.model, 1,
                      acc.Point().condition(P, 0).std[None], P.where.base)
    out = {e.label: est.resolve(e, shipped, P.where) for e in est.estimators(cfg.kinds)}
    return {lb: est.probe(res, ctx) for lb, res in out.items()
            if res.skipped != est.NOT_SHIPPED}


class _Bar:
    """A tqdm bar over a phase's items (silent in a pipe); each step is also where a stop
    asked for by SIGINT/SIGTERM (:mod:`tdo_mj.base.interrupt`) is honoured."""

    def __init__(self, total: int, desc: str):
        from tdo_mj.core.runner import progress_bar

        self.bar = progress_bar(total, f"  {desc}", "item")

    def update(self, n: int = 1) -> None:
        self.bar.update(n)
        interrupt.check()

    def close(self) -> None:
        self.bar.close()


def _bar(total: int, desc: str) -> _Bar:
    return _Bar(total, desc)


def tune_all(plants: dict, table: dict, cfg: Config, notes: list, say) -> dict:
    """Step 2: every tuned estimator's search; its entry in ``table`` becomes the tuned
    one (skipped when no value of the range gives a finite score).  out: {robot: {label:
    search result, the key and range}} with the calibration score of every estimator."""
    out: dict = {}
    todo = [(r, lb) for r in plants for lb, res in table[r].items() if res.entry is not None]
    say(f"tuning and calibration: {len(todo)} estimator(s) × robot")
    bar = _bar(len(todo), "tuning")
    try:
        for r, label in todo:
            P, res = plants[r], table[r][label]
            skip = cfg.skip(P.base.duration)
            if res.est.mode == "tuned":
                out.setdefault(r, {})[label] = _tune_one(P, res, cfg, skip, notes)
                table[r][label] = est.tuned(res, out[r][label]["value"], P.where)
            else:
                conds = [acc.Point().condition(P, s) for s in cfg.calibration_seeds]
                p = acc.params_or_none(res.entry, P.where)
                s = acc.calibration_scores(P, res.est.kind, [p], conds, skip, notes)[0]
                out.setdefault(r, {})[label] = {"score": float(s)}
            bar.update(1)
    finally:
        bar.close()
    return out


def _tune_one(P: tj.Trajectories, res: est.Resolved, cfg: Config, skip: float,
              notes: list) -> dict:
    kind = registry.kinds("observer")[res.est.kind]
    t = kind.tune
    f = acc.criterion(P, res, cfg.calibration_seeds, skip, notes)
    found = tuning.search(f, t.lo, t.hi, t.integer, cfg.tune_points, cfg.tune_rounds,
                          cfg.tune_refine)
    return {**found, "key": registry.tune_key(kind), "lo": t.lo, "hi": t.hi,
            "integer": t.integer, "base_entry": res.base}


def evaluate_all(plants: dict, table: dict, cfg: Config, notes: list, say) -> dict:
    """Step 3.  out: {robot: {label: :func:`tdo_mj.apps.compare.accuracy.evaluate`}}."""
    todo = [(r, lb) for r in plants for lb, res in table[r].items() if res.entry is not None]
    say(f"open loop: {len(todo)} estimator(s) × robot on {len(cfg.points())} sensor "
        f"conditions × {len(cfg.evaluation_seeds)} seed(s)")
    out: dict = {r: {} for r in plants}
    bar = _bar(len(todo), "open loop")
    try:
        for r, label in todo:
            P, res = plants[r], table[r][label]
            out[r][label] = acc.evaluate(P, res.est.kind, res.entry, cfg.points(),
                                        cfg.evaluation_seeds, cfg.skip(P.base.duration),
                                        notes, cfg.model_error)
            bar.update(1)
    finally:
        bar.close()
    return out


def closed_all(plants: dict, table: dict, cfg: Config, say) -> dict:
    """Step 4.  out: {case: :func:`tdo_mj.apps.compare.closedloop.run_case`} for the cases of
    the robots compared."""
    cases = [s for s in cl.CASES if cl.case_robot(s) in plants]
    lanes = sum(1 + sum(res.entry is not None for res in table[cl.case_robot(s)].values())
                for s in cases)
    say(f"closed loop: {len(cases)} case(s), {lanes} runs")
    bar = _bar(lanes, "closed loop")
    try:
        return {s: cl.run_case(s, {lb: res.entry for lb, res in table[cl.case_robot(s)].items()
                                   if res.entry is not None}, cfg.duration_scale,
                               on_lane=lambda: bar.update(1)) for s in cases}
    finally:
        bar.close()


def cost_all(plants: dict, table: dict, cfg: Config, say) -> dict:
    """Step 5.  out: {robot: :func:`tdo_mj.apps.compare.cost.costs`}, the oracle timed too."""
    say(f"cost: µs per update, B = 1 and B = {cfg.cost_batch}")
    out = {}
    total = sum(1 + sum(res.entry is not None for res in t.values()) for t in table.values())
    bar = _bar(total, "cost")
    try:
        for r, P in plants.items():
            entries = {lb: (res.est.kind, res.entry) for lb, res in table[r].items()
                       if res.entry is not None}
            entries[est.REFERENCE] = (est.REFERENCE, {"kind": est.REFERENCE})
            out[r] = co.costs(P, entries, cfg.cost_batch, cfg.cost_updates,
                              on_item=lambda: bar.update(1))
    finally:
        bar.close()
    return out


__all__ = ["PROTOCOL", "QUICK", "Config", "bases", "build", "config", "run"]
