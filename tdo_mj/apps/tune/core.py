"""``tdo-mj tune``'s search: search one variant's observer parameters together with the
controller's tracking poles for the smallest worst spectral radius of the linearised
sampled loop (docs/theory.md §11) over operating points and modelling errors, verify the
best by batched simulation, and write a tuned scenario (docs/theory.md §13).

The objective of a candidate θ is ``ρ(θ) = max over poses y and model scales m of the
spectral radius of the one-tick Jacobian at the rest point at y``
(:class:`tdo_mj.analysis.linearise.LoopMap`). The search is a log grid, then one refinement at half
the step around the best; every candidate's max is evaluated with branch and bound (a
candidate stops at the first (pose, scale) whose radius already reaches the k-th best
complete score: its max cannot be lower), so the result is the grid's exact minimax —
of the candidates the linearisation budget reached (the table says how many it did not).
"""


import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tdo_mj.analysis import linearise as analysis
from tdo_mj.analysis.search import Archive, spread
from tdo_mj.base import defaults as D
from tdo_mj.base import schema
from tdo_mj.base.errors import UserError
from tdo_mj.core import metrics, runner, scenario
from tdo_mj.core.scenario import ControllerSection, ObserverSpec, Scenario, Variant
from tdo_mj.parts import poles, reference, registry

CTL_SCALE = "controller.pole_scale"
CTL_RANGE = (0.5, 8.0)  # tracking-pole scales searched (docs/theory.md §13: ±30 % model
# error needs faster poles even with true states)
# The TDO's error poles as the geometric family −ω·rʲ (docs/theory.md §13.2): ratios r
# (the design admits gains from r ≈ 1.63 for n = 4 and r ≈ 2.62 for n = 2), slowest-pole
# magnitudes ω (rad/s; below 5, a quarter of the shipped tracking poles, the observer is
# slower than the loop it serves), and the design's solutions (one α per real root c > 0).
OBS_RATIO, OBS_BASE, OBS_PICK = "observer.pole_ratio", "observer.pole_base", "observer.pick"
RATIOS = (2.0, 2.5, 3.0, 4.0)  # for n = 2 only 3 and 4 are admissible
BASE_RANGE = (5.0, 250.0)
PICKS = (0, 1, 2, 3)
EULER_LIMIT = 2.0  # |p| L beyond which a forward-Euler observer mode leaves the unit circle
PATH_FRACTIONS = (0.25, 0.5, 0.75)  # poses along the reference path, by arc length


@dataclass
class Candidate:
    """One point of the search: ``values`` {axis path: value}; the observer and controller
    YAML entries it gives (``obs`` None with ``error`` when the gain design admits none)."""

    values: dict
    obs: dict | None
    ctl: dict
    error: str = ""
    radii: dict = field(default_factory=dict)  # (pose label, model scale) → ρ
    verdicts: dict = field(default_factory=dict)  # (pose, scale) → its certificate's verdict
    errors: dict = field(default_factory=dict)  # (pose, scale) → the radius's uncertainty
    complete: bool = False  # every (pose, scale) evaluated

    @property
    def worst(self) -> float:
        """out: the largest radius found so far (a lower bound until ``complete``)."""
        if self.obs is None:
            return math.inf
        return max(self.radii.values(), default=-math.inf)

    @property
    def where(self) -> tuple:
        """out: the (pose, model scale) of the worst radius."""
        return max(self.radii, key=self.radii.get) if self.radii else ("", float("nan"))


@dataclass
class Setup:
    """What every candidate is scored on: the scenario with one variant, the variant's
    YAML entry, the poses [(label, y)], the model scales, the search axes."""

    sc: Scenario
    entry: dict
    poses: list
    scales: tuple
    axes: dict  # axis path → grid values (coarse), in the order they are applied
    log_axes: set
    discrete: set  # axes not refined (a choice among solutions)
    where: registry.Where


class Budget:
    """A counter of linearisations with a hard cap (``left`` may reach 0)."""

    def __init__(self, n: int, bar=None):
        self.n, self.used, self.bar = n, 0, bar

    @property
    def left(self) -> int:
        return self.n - self.used

    def take(self) -> None:
        self.used += 1
        if self.bar is not None:
            self.bar.update(1)


# --- setup -----------------------------------------------------------------------------

def pick_variant(sc: Scenario, name: str | None) -> Variant:
    """in: a scenario, a variant name (None: the first whose observer kind has a tune
    key).  out: that variant (one whose observer has nothing to tune gets the tracking poles
    searched alone); UserError (one line) for an unknown name."""
    table = registry.kinds("observer")
    if name is None:
        v = next((v for v in sc.variants if table[v.observer.kind].tune is not None), None)
        if v is None:
            raise UserError(f"{sc.name}: no variant has an observer with a tune key")
        return v
    v = next((v for v in sc.variants if v.name == name), None)
    if v is None:
        raise UserError(f"--variant: {name!r} is not a variant of {sc.name}; expected one of "
                        f"{', '.join(x.name for x in sc.variants)}")
    return v


def poses(sc: Scenario, y0: np.ndarray, fractions=PATH_FRACTIONS) -> list:
    """in: a scenario, its start output.  out: [(label, y)]: the start, the desired output
    where the reference path has covered each fraction of its arc length, the target (the
    sine's offset)."""
    r, rb, L, N = sc.reference, sc.robot, sc.L, sc.N
    if r.kind == "step":
        Yd = reference.step_response(y0, np.array(r.target), list(r.model_poles), L, N)
        end = np.array(r.target, float)
    else:
        off = np.array(r.offset) if r.offset is not None else y0
        Yd = reference.sine(off, np.array(r.amplitude), np.array(r.frequency_hz), rb.order,
                            L, N)
        end = off
    y = Yd[:, :, 0]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(y, axis=0), axis=1))])
    out = [("start", np.asarray(y0, float))]
    if arc[-1] > 0:
        for f in fractions:
            k = int(np.searchsorted(arc, f * arc[-1]))
            out.append((f"path{round(100 * f)}%", y[min(k, N - 1)].copy()))
    out.append(("target", end))
    return out


def axes_of(kind: registry.Kind, entry: dict, where: registry.Where, coarse: int) -> tuple:
    """in: the observer kind, its entry, roughly how many coarse candidates.  out: ({axis:
    grid}, the axes searched in log, the discrete axes) — for a TDO the geometric error-pole
    family (ratio r, slowest pole ω, design solution; docs/theory.md §13.2), for any other
    kind its tune key (log between its bounds); then ``controller.pole_scale`` (log in
    CTL_RANGE). Axes are applied in this order."""
    n_ctl = 5
    ctl = {CTL_SCALE: [float(v) for v in np.geomspace(*CTL_RANGE, n_ctl)]}
    if OBS_RATIO in kind.axes:
        n_base = int(np.clip(coarse // (n_ctl * len(RATIOS) * len(PICKS) // 2), 4, 12))
        ax = {OBS_RATIO: list(RATIOS),
              OBS_BASE: [float(v) for v in np.geomspace(*BASE_RANGE, n_base)],
              OBS_PICK: list(PICKS), **ctl}
        return ax, {OBS_RATIO, OBS_BASE, CTL_SCALE}, {OBS_PICK}
    t = kind.tune
    if t is None:  # nothing to tune in the observer (true states): the tracking poles only
        return ctl, {CTL_SCALE}, set()
    key = registry.tune_key(kind)
    n_obs = int(np.clip(coarse // n_ctl, 3, 25))
    g = np.geomspace(t.lo, t.hi, n_obs)
    ax = {key: sorted({round(v) for v in g}) if t.integer else [float(v) for v in g], **ctl}
    return ax, {key, CTL_SCALE}, set()


def setup(path: "str | Path | Scenario", variant: str | None, scales, coarse: int,
          which: tuple = D.TUNE_POSES, keep_poles: bool = False) -> Setup:
    """in: the scenario path, the variant, model scales, the coarse grid's size, which
    poses (of :data:`tdo_mj.base.defaults.TUNE_POSES`), whether the tracking poles stay as
    given.  out: the :class:`Setup` (UserError for bad input)."""
    bad = [w for w in which if w not in D.TUNE_POSES]
    if bad or not which:
        raise UserError(f"--poses: expected some of {', '.join(D.TUNE_POSES)}, got "
                        f"{' '.join(map(str, which)) or 'nothing'}")
    sc = path if isinstance(path, Scenario) else scenario.load(path)
    v = pick_variant(sc, variant)
    if not scales:
        raise UserError("--model-scales: expected positive numbers, got none")
    for s in scales:  # each scale as controller.model_scale takes it
        schema.field_value(ControllerSection, "model_scale", s, "--model-scales")
    kind = registry.kinds("observer")[v.observer.kind]
    where = registry.Where(sc.robot, sc.L, sc.path.parent if sc.path else None)
    one = dataclasses.replace(sc, variants=[v])
    analysis.LoopMap(one, v)  # UserError now when the observer exposes no state
    params = runner.make_plant(sc)[1]
    y0 = sc.robot.outputs_of(runner.initial_state(sc, params))
    ax, logs, discrete = axes_of(kind, dict(v.observer.entry), where, coarse)
    if keep_poles:
        ax.pop(CTL_SCALE)
        if not ax:
            raise UserError(f"--keep-poles: variant {v.name}'s observer ({v.observer.kind}) "
                            f"has nothing to tune, and the tracking poles are kept")
    ps = [(lb, y) for lb, y in poses(sc, y0)
          if (lb if lb in ("start", "target") else "path") in which]
    if not ps:
        raise UserError(f"--poses {' '.join(which)}: no such pose in {sc.name} (its reference "
                        f"does not move, so it has no path poses)")
    return Setup(one, dict(v.observer.entry), ps, tuple(scales), ax, logs, discrete, where)


# --- candidates and their scores ---------------------------------------------------------

def candidate(st: Setup, values: dict) -> Candidate:
    """in: {axis: value} (missing axes: as shipped).  out: the candidate's entries (the
    tune value applied first — for the TDO the error poles scaled and the gains redesigned
    — then α set with K kept); an entry the design admits none of (a pole set without an
    admissible solution, an α outside (0, 1)) is marked with the error: it scores +inf."""
    kind = registry.kinds("observer")[st.entry["kind"]]
    key = registry.tune_key(kind) if kind.tune is not None else None
    ctl = {"kind": st.sc.controller.kind, **st.sc.controller.params}
    if CTL_SCALE in values:
        ctl = distinct_poles(registry.kinds("controller")[ctl["kind"]].axes[CTL_SCALE](
            ctl, values[CTL_SCALE], st.where))
    try:
        e = dict(st.entry)
        for a in st.axes:
            if a == CTL_SCALE or a not in values:
                continue
            e = registry.with_tune_value(e, values[a], st.where) if a == key else kind.axes[a](
                e, values[a], st.where)
        registry.parse_params(kind, {k: x for k, x in e.items() if k != "kind"}, "observer",
                              st.where)
        _euler_check(e, st.where.L)
    except (UserError, ValueError) as err:
        return Candidate(values, None, ctl, str(err))
    return Candidate(values, e, ctl)


def distinct_poles(ctl: dict) -> dict:
    """in: a controller entry whose tracking poles the search generated (scaled).  out: it
    with each group of exactly repeated poles spread geometrically about its value
    (:func:`tdo_mj.parts.poles.spread_repeats`, geometric mean kept): the design scored and
    written has no defective block (docs/theory.md §12.2). Poles kept as given
    (``--keep-poles``) do not pass here."""
    return {**ctl, "poles": poles.spread_repeats(ctl["poles"])}


def _euler_check(entry: dict, L: float) -> None:
    """UserError when a TDO entry's error poles (given as poles) have |p| L > EULER_LIMIT:
    its forward-Euler update is unstable on its own (docs/theory.md §13.2)."""
    g = entry.get("gains")
    if isinstance(g, dict) and "poles" in g:
        fast = max(abs(complex(p)) for pp in g["poles"] for p in pp)
        if fast * L > EULER_LIMIT:
            raise UserError(f"fastest error pole {fast:.4g} rad/s: |p|·L = {fast * L:.3g} > "
                            f"{EULER_LIMIT:g}")


def scenario_of(st: Setup, c: Candidate, scale: float, name: str | None = None) -> Scenario:
    """out: the one-variant scenario of candidate c at controller model scale ``scale``."""
    kind = registry.kinds("observer")[c.obs["kind"]]
    p = registry.parse_params(kind, {k: x for k, x in c.obs.items() if k != "kind"},
                              "observer", st.where)
    v = Variant(name or st.sc.variants[0].name, ObserverSpec(kind.name, p, kind.label(p),
                                                             dict(c.obs)))
    return dataclasses.replace(st.sc, controller=controller_section(c.ctl, scale, st.where),
                               variants=[v])


def controller_section(ctl: dict, scale: float, where: registry.Where) -> ControllerSection:
    """in: a controller entry {kind, params…}, its model scale.  out: the validated
    section."""
    ck = registry.kinds("controller")[ctl["kind"]]
    cp = registry.parse_params(ck, {k: x for k, x in ctl.items() if k != "kind"},
                               "controller", where)
    return ControllerSection(ck.name, float(scale), cp)


def evaluate(st: Setup, c: Candidate, order: list, bound: float, budget: Budget) -> None:
    """Fill c.radii over ``order`` [(pose index, model scale)] until one reaches ``bound``
    (c cannot be among the best: stop) or the budget is spent; a failed linearisation
    scores +inf. ``order`` is reordered: the pair that stopped c moves to the front."""
    if c.obs is None:
        c.complete = True
        return
    maps: dict = {}
    for i, (pi, s) in enumerate(list(order)):
        label, y = st.poses[pi]
        if (label, s) in c.radii:
            continue
        if budget.left <= 0:
            return
        budget.take()
        try:
            if s not in maps:
                one = scenario_of(st, c, s)
                maps[s] = analysis.LoopMap(one, one.variants[0])
            lin = maps[s].linearise(y, label)  # ranked by the radius at the point Newton
            r, verdict = float(np.abs(lin.eigenvalues[0])), lin.verdict  # ends at, as before
            err = lin.certificate.bound - r if lin.certificate else math.inf  # §14.7
        except (UserError, np.linalg.LinAlgError, FloatingPointError, ValueError):
            r, verdict, err = math.inf, "failed", math.inf
        c.radii[(label, s)] = r if math.isfinite(r) else math.inf
        c.verdicts[(label, s)] = verdict  # docs/theory.md §14; the search ranks by radius
        c.errors[(label, s)] = err
        if c.radii[(label, s)] >= bound:
            order.insert(0, order.pop(i))
            return
    c.complete = True


def _kth(done: list, k: int) -> float:
    w = sorted(c.worst for c in done if c.complete)
    return w[k - 1] if len(w) >= k else math.inf


def search(st: Setup, budget: Budget, k: int) -> tuple[Candidate, list, dict]:
    """out: (the baseline, every complete candidate best first, search statistics): the
    baseline, the coarse grid in the spread order, then the refinement around the best at
    half the step — on the search core (:class:`tdo_mj.analysis.search.Archive`), one
    candidate per batch, since each prunes against the complete ones before it."""
    order = [(i, s) for s in st.scales for i in range(len(st.poses))]
    base = Candidate({}, st.entry, {"kind": st.sc.controller.kind, **st.sc.controller.params})
    evaluate(st, base, order, math.inf, budget)
    done = [base]
    stats = {"coarse": 0, "refined": 0, "pruned": 0, "invalid": 0, "unevaluated": 0}
    stage = "coarse"

    def score(batch: list[dict]) -> list[float]:
        (values,) = batch
        c = candidate(st, values)
        if budget.left <= 0:
            stats["unevaluated"] += 1
            return [math.inf]
        evaluate(st, c, order, _kth(done, k), budget)
        stats[stage] += 1
        stats["invalid"] += c.obs is None
        if c.complete and c.obs is not None:
            done.append(c)
        elif c.obs is not None and budget.left > 0:
            stats["pruned"] += 1
        return [c.worst if c.complete and c.obs is not None else math.inf]

    arc = Archive(score, key=lambda values: tuple(sorted(values.items())))
    arc.tell({}, base.worst)  # the baseline, scored above: never again

    names = list(st.axes)
    grid = [dict(zip(names, p, strict=True)) for p in itertools.product(*st.axes.values())]
    for i in spread(len(grid)):  # a budget spent early has still covered the whole grid
        arc.ask([grid[i]])
    best = min((c for c in done if c.values), key=lambda c: c.worst, default=None)
    if best is not None:
        stage = "refined"
        for values in _neighbours(st, best.values):
            arc.ask([values])
    # the candidates proper: complete, and not the scenario as it is (the baseline)
    ranked = sorted((c for c in done if c.obs is not None and c.values and c.complete),
                    key=lambda c: c.worst)
    if ranked and ranked[0].values:
        stats["at_edge"] = [a for a, g in st.axes.items() if len(g) > 1
                            and a not in st.discrete and ranked[0].values[a] in (g[0], g[-1])]
    return base, ranked, stats


def _neighbours(st: Setup, values: dict) -> list[dict]:
    """out: the candidates at half the coarse step around ``values`` on every axis."""
    steps = []
    for a, g in st.axes.items():
        v = values[a]
        if len(g) < 2 or a in st.discrete:
            steps.append([v])
            continue
        if a in st.log_axes:
            h = math.sqrt(g[1] / g[0])
            opts = [v / h, v, v * h]
        else:
            h = (g[1] - g[0]) / 2
            opts = [v - h, v, v + h]
        opts = [o for o in opts if g[0] <= o <= g[-1]]  # within the searched range
        if isinstance(g[0], int):
            opts = sorted({round(o) for o in opts})
        steps.append(opts)
    return [dict(zip(st.axes, p, strict=True)) for p in itertools.product(*steps)
            if dict(zip(st.axes, p, strict=True)) != values]


# --- verification by simulation ----------------------------------------------------------

def simulate(st: Setup, cands: list, progress: bool = False) -> list[list[dict]]:
    """in: candidates.  out: per candidate, per model scale: {status, rms (per output),
    overshoot_pct, u_peak} of the scenario's own run (its sensor, duration, start) — the
    lanes (candidates × model scales) batched, one batch per :func:`runner.group_key`."""
    lanes = [(scenario_of(st, c, s, f"c{i}@{s:g}"), i, j)
             for i, c in enumerate(cands) for j, s in enumerate(st.scales)]
    groups: dict = {}
    for lane in lanes:
        groups.setdefault(runner.group_key(lane[0], lane[0].variants[0]), []).append(lane)
    out = [[{} for _ in st.scales] for _ in cands]
    bar = runner.progress_bar(st.sc.N * len(groups), "  tune: simulate", "tick") \
        if progress else None
    for g in groups.values():
        n0 = bar.n if bar is not None else 0

        def on_block(k, N, n0=n0):
            if bar is not None:
                bar.update(n0 + k - bar.n)

        trs = runner.run_lanes([(sc, sc.variants[0]) for sc, _, _ in g], on_block=on_block)
        for (sc, i, j), tr in zip(g, trs, strict=True):
            m = metrics.metrics(tr, sc.kind, sc.reference.target)
            tk = m["tracking"]
            out[i][j] = {"status": tr.status, "rms": [tk[o]["rms"] for o in tk],
                         "overshoot_pct": [tk[o].get("overshoot_pct") for o in tk],
                         "u_peak": m["u_peak"], "u_end": _u_end(tr)}
    if bar is not None:
        bar.close()
    return out


def _u_end(tr) -> list:
    """out: per input, the largest |u| over the run's last quarter (None when it diverged
    before): the torque the loop holds once settled — quantisation the linearisation does
    not see can make it chatter far above the static torque (docs/theory.md §13.1)."""
    n = tr.n_written
    if tr.status != "complete" or n < 4:
        return [None] * np.shape(tr.u)[1]
    return [float(v) for v in np.abs(np.asarray(tr.u)[n - n // 4:n]).max(axis=0)]


