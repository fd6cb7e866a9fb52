"""Which estimators ``tdo-mj compare`` puts side by side, and their YAML entries per robot
(docs/theory.md §12.7).

Every registered observer kind takes part, read from the registry (a new module in
``tdo_mj/parts/observers`` joins by registering):

* a kind that declares :class:`~tdo_mj.parts.registry.Tune` runs **tuned** (``<kind>.tuned``:
  its one parameter set by the protocol's search) and, where a shipped scenario names it,
  also with the **shipped** entry (``<kind>.shipped``, e.g. the TDO's printed gains);
* a kind without ``tune`` runs as it is (``numdiff``), with the shipped entry or its
  defaults;
* the ``oracle`` (true states) is the reference: it records the trajectories and heads
  the closed-loop tables; it is not an estimator.

A kind whose parameters have no defaults and that no shipped scenario names (the
``plugin`` kind: its class is the user's), or that refuses a robot, is listed as skipped,
with the reason. A ``<kind>.shipped`` row exists only where a shipped scenario names the
kind.
"""

from dataclasses import dataclass

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.parts import registry
from tdo_mj.parts.contracts import Context, observer_attr
from tdo_mj.parts.robots.robot import Params, Robot, stack_params


@dataclass(frozen=True)
class Estimator:
    """One row of the comparison: ``label`` (``tdo.tuned``, ``tdo.shipped``, ``numdiff``),
    the observer ``kind`` and ``mode`` (``tuned`` | ``shipped`` | ``fixed``)."""

    label: str
    kind: str
    mode: str


@dataclass
class Resolved:
    """An estimator on one robot: the YAML entry it runs with, or why it cannot run there
    (``skipped``). A tuned one also keeps ``base``, the entry its tune value is set in;
    until it is tuned, ``entry`` is that at the middle (in log) of the range."""

    est: Estimator
    entry: dict | None
    skipped: str = ""
    base: dict | None = None


REFERENCE = "oracle"  # the true-state observer: records the trajectories, closed-loop reference
NOT_SHIPPED = "no shipped scenario of this robot names it"


def estimators(kinds: tuple[str, ...] | None = None) -> list[Estimator]:
    """in: the kinds to compare (None: every registered one).  out: the estimators in
    registry order: for a kind with ``tune`` its tuned and shipped forms, for one without
    the kind itself; references (the oracle) are not estimators."""
    out = []
    for name, k in registry.kinds("observer").items():
        if (kinds is not None and name not in kinds) or name == REFERENCE:
            continue
        if k.tune is not None:
            out += [Estimator(f"{name}.shipped", name, "shipped"),
                    Estimator(f"{name}.tuned", name, "tuned")]
        else:
            out.append(Estimator(name, name, "fixed"))
    return out


def check_kinds(kinds: list[str] | None) -> tuple[str, ...] | None:
    """in: kind names a user gave (None: all).  out: them as a tuple; UserError (one line)
    for a name that is not a registered observer kind or that reads the true state."""
    if kinds is None:
        return None
    table = registry.kinds("observer")
    usable = [k for k in table if k not in (REFERENCE, "plugin")]  # plugin: a user's class
    for k in kinds:
        if k not in usable:
            raise UserError(f"--kinds: {k!r} is not an estimator kind; expected some of "
                            f"{', '.join(usable)}")
    return tuple(dict.fromkeys(kinds))


def resolve(est: Estimator, shipped: list[dict], where: registry.Where) -> Resolved:
    """in: an estimator, the observer entries of the robot's shipped scenario, the robot.
    out: its entry on this robot — the shipped entry of its kind (``shipped``; also the
    base a tuned or fixed one starts from), else the kind's defaults — or skipped."""
    kind = registry.kinds("observer")[est.kind]
    if not kind.for_robot(where.robot):
        return Resolved(est, None, f"not for the {where.robot.name}")
    mine = next((dict(e) for e in shipped if e.get("kind") == est.kind), None)
    if est.mode == "shipped" and mine is None:
        return Resolved(est, None, NOT_SHIPPED)
    base = mine if mine is not None else {"kind": est.kind}
    try:
        if est.mode != "tuned":
            params_of(base, where)
            return Resolved(est, base)
        t = kind.tune
        entry = registry.with_tune_value(base, float(np.sqrt(t.lo * t.hi)), where)
        params_of(entry, where)
    except (UserError, ValueError) as e:
        return Resolved(est, None, f"cannot be built from its defaults ({e})")
    return Resolved(est, entry, base=base)


def tuned(res: Resolved, value: float | None, where: registry.Where) -> Resolved:
    """out: a tuned estimator with its tune value set (skipped when there is none: no value
    of the range gave a finite score)."""
    if value is None:
        return Resolved(res.est, None, "no finite calibration score in its range", res.base)
    return Resolved(res.est, registry.with_tune_value(res.base, value, where), base=res.base)


def probe(res: Resolved, ctx: Context) -> Resolved:
    """in: a resolved estimator, a one-lane context.  out: it, or skipped when its kind
    refuses this robot when built (e.g. a filter for degree ≤ 2 on the arm) or reads the
    true state (a reference, not an estimator)."""
    if res.entry is None:
        return res
    try:
        obs = build([params_of(res.entry, ctx_where(ctx))], res.est.kind, ctx)
    except (UserError, ValueError) as e:
        return Resolved(res.est, None, f"refuses the {ctx.robot.name} ({e})", res.base)
    if observer_attr(obs, "needs_state"):
        return Resolved(res.est, None, "reads the true state (a reference)", res.base)
    return res


def ctx_where(ctx: Context) -> registry.Where:
    """out: the validation context of a builder's context."""
    return registry.Where(ctx.robot, ctx.L, ctx.base)


def params_of(entry: dict, where: registry.Where) -> dict:
    """in: an observer's YAML entry (with ``kind``).  out: its validated parameters
    (UserError naming the key, as a scenario's would be)."""
    kind = registry.kinds("observer")[entry["kind"]]
    return registry.parse_params(kind, {k: v for k, v in entry.items() if k != "kind"},
                                 "observer", where)


def context(robot: Robot, L: float, true_params: Params, model: Params, lanes: int,
            meas_std: np.ndarray | None, base=None) -> Context:
    """out: the builder's :class:`~tdo_mj.parts.contracts.Context` for ``lanes`` lanes sharing the
    controller's model ``model``, with each lane's measurement-error std (B, q)."""
    stacked = model if lanes == 1 else stack_params([model] * lanes)
    return Context(robot, L, lanes, true_params, [model] * lanes, stacked, base,
                   [None] * lanes, meas_std)


def build(params: list[dict], kind: str, ctx: Context):
    """in: one parameter dict per lane (sharing the kind's batch key), the kind, the
    context.  out: the lane-shaped observer."""
    return registry.kinds("observer")[kind].build(params, ctx)


def batch_groups(kind: str, params: list[dict]) -> list[list[int]]:
    """out: lane indices grouped by the kind's ``batch_key`` (lanes of one batch share
    it), in first-seen order."""
    key = registry.kinds("observer")[kind].batch_key
    groups: dict = {}
    for i, p in enumerate(params):
        groups.setdefault(repr(key(p)), []).append(i)
    return list(groups.values())
