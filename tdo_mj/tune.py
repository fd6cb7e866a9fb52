"""``tdo-mj tune``: search one variant's observer parameters together with the
controller's tracking poles for the smallest worst spectral radius of the linearised
sampled loop (docs/theory.md §11) over operating points and modelling errors, verify the
best by batched simulation, and write a tuned scenario (docs/theory.md §13).

The objective of a candidate θ is ``ρ(θ) = max over poses y and model scales m of the
spectral radius of the one-tick Jacobian at the rest point at y``
(:class:`tdo_mj.analysis.LoopMap`). The search is a log grid, then one refinement at half
the step around the best; every candidate's max is evaluated with branch and bound (a
candidate stops at the first (pose, scale) whose radius already reaches the k-th best
complete score: its max cannot be lower), so the result is the grid's exact minimax —
of the candidates the linearisation budget reached (the table says how many it did not).
"""

import copy
import dataclasses
import itertools
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from tdo_mj import analysis, metrics, poles, reference, registry, runner, scenario, schema, text
from tdo_mj.compare.estimators import tune_key, with_value
from tdo_mj.errors import UserError
from tdo_mj.jsonable import finite
from tdo_mj.scenario import ControllerSection, ObserverSpec, Scenario, Variant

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
MODEL_SCALES = (0.7, 1.0, 1.3)
BUDGET = 800  # linearisations (≈ 70 ms each on the arm)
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
    key = tune_key(kind)
    n_obs = int(np.clip(coarse // n_ctl, 3, 25))
    g = np.geomspace(t.lo, t.hi, n_obs)
    ax = {key: sorted({round(v) for v in g}) if t.integer else [float(v) for v in g], **ctl}
    return ax, {key, CTL_SCALE}, set()


POSE_GROUPS = ("start", "path", "target")


def setup(path: "str | Path | Scenario", variant: str | None, scales, coarse: int,
          which: tuple = POSE_GROUPS, keep_poles: bool = False) -> Setup:
    """in: the scenario path, the variant, model scales, the coarse grid's size, which
    poses (of POSE_GROUPS), whether the tracking poles stay as given.  out: the
    :class:`Setup` (UserError for bad input)."""
    bad = [w for w in which if w not in POSE_GROUPS]
    if bad or not which:
        raise UserError(f"--poses: expected some of {', '.join(POSE_GROUPS)}, got "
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
    key = tune_key(kind) if kind.tune is not None else None
    ctl = {"kind": st.sc.controller.kind, **st.sc.controller.params}
    if CTL_SCALE in values:
        ctl = distinct_poles(registry.kinds("controller")[ctl["kind"]].axes[CTL_SCALE](
            ctl, values[CTL_SCALE], st.where))
    try:
        e = dict(st.entry)
        for a in st.axes:
            if a == CTL_SCALE or a not in values:
                continue
            e = with_value(e, values[a], st.where) if a == key else kind.axes[a](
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
    (:func:`tdo_mj.poles.spread_repeats`, geometric mean kept): the design scored and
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
    baseline, the coarse grid, then the refinement around the best at half the step."""
    order = [(i, s) for s in st.scales for i in range(len(st.poses))]
    base = Candidate({}, st.entry, {"kind": st.sc.controller.kind, **st.sc.controller.params})
    evaluate(st, base, order, math.inf, budget)
    seen = {()}
    done = [base]
    stats = {"coarse": 0, "refined": 0, "pruned": 0, "invalid": 0, "unevaluated": 0}

    def run(values_list, stage):
        for values in values_list:
            key = tuple(sorted(values.items()))
            if key in seen:
                continue
            seen.add(key)
            c = candidate(st, values)
            if budget.left <= 0:
                stats["unevaluated"] += 1
                continue
            evaluate(st, c, order, _kth(done, k), budget)
            stats[stage] += 1
            stats["invalid"] += c.obs is None
            if c.complete and c.obs is not None:
                done.append(c)
            elif c.obs is not None and budget.left > 0:
                stats["pruned"] += 1

    names = list(st.axes)
    grid = [dict(zip(names, p, strict=True)) for p in itertools.product(*st.axes.values())]
    # a spread order (golden-ratio permutation): a budget spent early has still covered the
    # whole grid coarsely, not one corner of it
    phi = (math.sqrt(5) - 1) / 2
    run([grid[i] for i in sorted(range(len(grid)), key=lambda i: (i * phi) % 1.0)], "coarse")
    best = min((c for c in done if c.values), key=lambda c: c.worst, default=None)
    if best is not None:
        run(_neighbours(st, best.values), "refined")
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


# --- the command ---------------------------------------------------------------------------

def tune(path: "str | Path | Scenario", variant: str | None = None, budget: int = BUDGET,
         model_scales=MODEL_SCALES, verify: int = 3, progress: bool = False,
         which: tuple = POSE_GROUPS, keep_poles: bool = False) -> dict:
    """in: a scenario path, the variant (None: the first with a tune key), the cap on
    linearisations, the controller model scales, how many candidates to simulate, which
    poses (start, path, target), whether the tracking poles are kept (not searched).
    out: {"setup", "baseline", "best" (candidates, best first, ≤ verify), "sim" (per
    [baseline, *best], per model scale), "stats", "times"} (docs/theory.md §13)."""
    if budget < 1 or verify < 1:
        raise UserError(f"--budget and --verify: must be ≥ 1, got {budget}, {verify}")
    t0 = time.perf_counter()
    st = setup(path, variant, tuple(model_scales), max(budget // 3, 15), tuple(which),
               keep_poles)
    bar = runner.progress_bar(budget, "  tune: linearise", "lin") if progress else None
    b = Budget(budget, bar)
    try:
        base, ranked, stats = search(st, b, verify)
    finally:
        if bar is not None:
            bar.close()
    t1 = time.perf_counter()
    best = ranked[:verify]
    sim = simulate(st, [base, *best], progress)
    t2 = time.perf_counter()
    stats["linearisations"] = b.used
    ok = verified(sim[0], sim[1:])
    chosen = next((i for i, v in enumerate(ok) if v), 0 if best else None)
    return {"setup": st, "baseline": base, "best": best, "sim": sim, "stats": stats,
            "verified": ok, "chosen": chosen,
            "times": {"search_s": t1 - t0, "simulate_s": t2 - t1}}


def tune_many(path: str | Path, variants: list, budget: int = BUDGET,
              model_scales=MODEL_SCALES, verify: int = 3, progress: bool = False,
              which: tuple = POSE_GROUPS, keep_poles: bool = False) -> list[dict]:
    """in: a scenario path, the variants to tune in order, the rest as :func:`tune` (the
    budget per variant).  out: one :func:`tune` result per variant — the first searched
    together with the tracking poles (unless ``keep_poles``), each later one with the
    tracking poles the first chose kept (the controller is shared by every variant)."""
    sc = scenario.load(path)
    table = registry.kinds("observer")
    for i, name in enumerate(variants):  # every name checked before any search starts
        v = pick_variant(sc, name)
        if (i > 0 or keep_poles) and table[v.observer.kind].tune is None:
            raise UserError(f"--variant {name}: its observer ({v.observer.kind}) has nothing "
                            f"to tune, and the tracking poles are "
                            f"{'kept' if keep_poles else 'the first variant’s'}")
    out = []
    for i, name in enumerate(variants):
        if progress and len(variants) > 1:
            print(f"tune {i + 1}/{len(variants)}: {name}", file=sys.stderr)
        out.append(tune(sc, name, budget, model_scales, verify, progress, which,
                        keep_poles or i > 0))
        c = chosen(out[0])
        if i == 0 and c is not None and not keep_poles:
            sc = _with_controller(sc, c.ctl, out[0]["setup"].where)
    return out


def chosen(res: dict) -> "Candidate | None":
    """out: the candidate ``--out`` writes (None when there is none that beats the
    scenario as it is)."""
    i = res["chosen"]
    if i is None or res["best"][i].worst >= res["baseline"].worst * (1 - 1e-9):
        return None
    return res["best"][i]


def _with_controller(sc: Scenario, ctl: dict, where: registry.Where) -> Scenario:
    """out: the scenario with the controller's entry ``ctl`` (its model scale kept)."""
    return dataclasses.replace(sc, controller=controller_section(
        ctl, sc.controller.model_scale, where))


def verified(base: list[dict], sims: list[list[dict]]) -> list[bool]:
    """in: the baseline's simulations, each candidate's (per model scale).  out: per
    candidate, whether every run completed with a tracking RMS (each output) no larger than
    the baseline's largest among its completed runs (any finite RMS when none completed):
    the linearisation is local (docs/theory.md §11.2), the simulation checks the transient."""
    ref = [x["rms"] for x in base if x["status"] == "complete"]
    lim = np.max(ref, axis=0) if ref else np.inf
    return [all(x["status"] == "complete" and None not in x["rms"]
                and bool(np.all(np.array(x["rms"], float) <= lim)) for x in s) for s in sims]


def cand_json(st: Setup, c: Candidate, sim: list[dict]) -> dict:
    """out: a candidate as JSON: its values, entries, worst radius and where, every radius,
    the simulations per model scale."""
    label, s = c.where
    return {"values": c.values, "observer": c.obs, "controller": c.ctl,
            "worst_radius": c.worst, "at": {"pose": label, "model_scale": s},
            "complete": c.complete,
            "radii": [{"pose": p, "y": st.poses[[x[0] for x in st.poses].index(p)][1].tolist(),
                       "model_scale": m, "radius": r, "verdict": c.verdicts.get((p, m))}
                      for (p, m), r in c.radii.items()],
            "simulation": [{"model_scale": m, **x} for m, x in zip(st.scales, sim, strict=True)]}


def as_json(res: dict) -> dict:
    """out: :func:`tune`'s result as a JSON document (non-finite numbers as null)."""
    return finite(_as_json(res))


def _as_json(res: dict) -> dict:
    st = res["setup"]
    return {"scenario": st.sc.name, "variant": st.sc.variants[0].name,
            "observer_kind": st.entry["kind"], "model_scales": list(st.scales),
            "poses": [{"pose": p, "y": y.tolist()} for p, y in st.poses],
            "axes": st.axes, "baseline": cand_json(st, res["baseline"], res["sim"][0]),
            "candidates": [cand_json(st, c, s) for c, s in
                           zip(res["best"], res["sim"][1:], strict=True)],
            "verified": res["verified"], "chosen": res["chosen"],
            "stats": res["stats"], "times": res["times"]}


def write(results: "dict | list[dict]", source: str | Path, out: str | Path,
          label: str | None = None, options: dict | None = None,
          name: str | None = None) -> Path:
    """in: :func:`tune`'s result (or :func:`tune_many`'s list), the scenario it tuned, a
    .yaml path, the command the comments name (default: :func:`command` of ``options``, the
    search's options), the written scenario's name (default: :func:`tuned_name`).  out: the
    path: the scenario document with each tuned variant's observer entry replaced by its
    chosen candidate's, the controller's poles by the first's, their radii and margins
    1 − ρ as comments — written whole, or the previous file kept (:mod:`tdo_mj.atomic`).
    UserError when no variant has a candidate that beats the scenario as it is, ``out`` is
    the scenario itself, or the file cannot be written."""
    check_out(out, source)
    results = [results] if isinstance(results, dict) else list(results)
    if all(chosen(r) is None for r in results):
        r = next((r for r in results if r["chosen"] is None), None)
        if r is not None:
            raise UserError(f"tune {r['setup'].sc.variants[0].name}: no candidate was "
                            f"evaluated completely; raise --budget")
        raise UserError(f"tune: no candidate beats the scenario as it is (worst radius "
                        f"{results[0]['baseline'].worst:.6f}); nothing written")
    src = Path(source)
    _, doc = scenario.read_yaml(src)
    doc = copy.deepcopy(doc)
    for res in results:
        c = chosen(res)
        if c is None:
            continue
        for v in doc["variants"]:
            if v.get("name") == res["setup"].sc.variants[0].name:
                v["observer"] = _plain(c.obs)
    doc["controller"] = {**doc["controller"], "poles": _plain(
        (chosen(results[0]) or results[0]["baseline"]).ctl["poles"])}
    out = Path(out)
    doc["plant"] = {**doc["plant"], "model": model_path_for(doc["plant"]["model"], src, out)}
    doc["name"] = name or tuned_name(doc["name"], out)
    cmd = label or command(src, results, out, options or {})
    from tdo_mj import atomic, provenance  # provenance: the machine the radii were computed on

    text = "".join(_header(r, cmd) for r in results) + (
        f"# radii computed by {provenance.made_with()}\n") + yaml.safe_dump(
        doc, allow_unicode=True, sort_keys=False, width=100, default_flow_style=None)
    return atomic.write_text(out, text)


def check_out(out: str | Path, source: str | Path) -> None:
    """in: tune's ``--out`` and the scenario it tunes.  UserError (one line) when ``out``
    is not a .yaml file that can be written (:func:`tdo_mj.atomic.check_destination`) or
    is the scenario itself (directly or through a link)."""
    from tdo_mj.atomic import check_destination
    from tdo_mj.schema import short

    if Path(out).suffix.lower() not in (".yaml", ".yml"):
        raise UserError(f"--out {short(str(out), 80)}: expected a .yaml file")
    check_destination(out, "file")
    if Path(out).resolve() == Path(source).resolve() or (
            Path(out).exists() and os.path.samefile(out, source)):  # a link, hard or soft
        raise UserError(f"--out {short(str(out), 80)}: is the scenario being tuned; write "
                        f"the tuned one to another file")


def tuned_name(name: str, out: Path) -> str:
    """in: the tuned scenario's name, the file it is written to.  out: the written
    scenario's name: the file's stem (its runs go to their own ``logs/<stem>/``), or
    ``<name>-tuned`` when the stem is not a scenario name or is the tuned one's own."""
    stem = out.stem
    ok = scenario.SAFE_NAME.fullmatch(stem) and len(stem) <= 100 and stem != name
    return stem if ok else f"{name[:94]}-tuned"


def command(src: Path, results: list[dict], out: Path, options: dict) -> str:
    """in: the tuned scenario, the results, ``--out``, the search's other options (budget,
    poses, verify, keep_poles; those absent are left out).  out: the ``tdo-mj tune``
    command line that repeats the search, every option spelled out."""
    import shlex

    st = results[0]["setup"]
    argv = ["tdo-mj", "tune", str(src), "--variant",
            *(r["setup"].sc.variants[0].name for r in results)]
    if "budget" in options:
        argv += ["--budget", str(options["budget"])]
    if "poses" in options:
        argv += ["--poses", *options["poses"]]
    argv += ["--model-scales", *(f"{m:g}" for m in st.scales)]
    if "verify" in options:
        argv += ["--verify", str(options["verify"])]
    if options.get("keep_poles"):
        argv += ["--keep-poles"]
    return shlex.join([*argv, "--out", str(out)])


def model_path_for(model: str, src: Path, out: Path) -> str:
    """out: the MJCF path as the written file must give it: relative to its folder when
    the two share that folder's parent (``../assets/x.xml`` beside ``scenarios/``), else
    absolute."""
    m = Path(os.path.normpath(scenario.resolve(model, src.parent).resolve()))
    try:
        rel = os.path.relpath(m, out.resolve().parent)
    except ValueError:  # another drive
        return str(m)
    return str(m) if rel.startswith(("../..", "..\\..")) else rel


def _plain(x):
    """out: x with numpy scalars and tuples as plain YAML numbers and lists."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items() if k != "label"}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _header(res: dict, cmd: str) -> str:
    """out: the comment block of one tuned variant: the command, what was replaced, the
    axes whose searched range it ends on, its worst radius and where, the shipped one's, and
    ρ and 1 − ρ at every pose and model scale."""
    st, b, c = res["setup"], res["baseline"], chosen(res)
    name = st.sc.variants[0].name
    what = ("the controller's poles (shared by every variant)" if list(st.axes) == [CTL_SCALE]
            else "its observer and the controller's poles (shared by every variant)"
            if CTL_SCALE in st.axes else "its observer (the tracking poles kept)")
    lines = [f"# variant {name}, by `{cmd}` (docs/theory.md §13): {what}"]
    if c is None:
        lines.append(f"#   left as it was: no candidate beats its worst radius {b.worst:.6f} "
                     f"at {b.where[0]}, model_scale {b.where[1]:g}")
        return "\n".join(lines) + "\n"
    i = res["chosen"]
    ver = (f"candidate #{i + 1} by radius, the first whose simulations completed with a "
           f"tracking RMS within the shipped one's" if res["verified"][i] else
           "candidate #1 by radius: NOT verified (no candidate's simulations completed "
           "within the shipped tracking RMS)")
    lines += [f"#   replaced by: {', '.join(f'{k} = {v:.6g}' for k, v in c.values.items())}",
              f"#   ({ver})",
              *([f"#   at the edge of the searched range in {', '.join(edge)}"]
                if (edge := at_edge(st, c)) else []),
              f"#   worst spectral radius of the linearised loop {c.worst:.6f} at {c.where[0]}"
              f", model_scale {c.where[1]:g} (as shipped: {b.worst:.6f} at {b.where[0]}, "
              f"model_scale {b.where[1]:g})",
              RADII_HEAD, *radius_rows(st, c)]
    return "\n".join(lines) + "\n"


RADII_HEAD = ("#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per "
              "pose and controller model_scale:")


def radius_rows(st: Setup, c: Candidate) -> list[str]:
    """out: one comment row per pose — its output y and, per model scale, :func:`cell`."""
    rows = []
    for p, y in st.poses:
        cells = "  ".join(f"m={s:g}: {cell(c, (p, s))}" for s in st.scales)
        ys = ", ".join(f"{v:.4g}" for v in y)
        rows.append(f"#     {p:<8} y=[{ys}]  {cells}")
    return rows


def cell(c: Candidate, key: tuple) -> str:
    """in: a candidate, a (pose, model scale).  out: "0.948129 ±2.1e-06 stable" — the radius,
    its first-order uncertainty (∞ when the eigenvalues are too ill-conditioned for one) and
    the certificate's verdict (docs/theory.md §14)."""
    err = c.errors.get(key, math.inf)
    pm = f"±{err:.1e}" if math.isfinite(err) else "±inf"
    return f"{c.radii[key]:.6f} {pm} {c.verdicts.get(key, 'undecided')}"


def at_edge(st: Setup, c: Candidate) -> list[str]:
    """out: the searched (not discrete) axes whose value in c is an end of its range, as
    "axis = value (lower|upper end)"."""
    out = []
    for a, g in st.axes.items():
        if len(g) > 1 and a not in st.discrete and a in c.values and c.values[a] in (g[0], g[-1]):
            out.append(f"{a} = {c.values[a]:.4g} ({'lower' if c.values[a] == g[0] else 'upper'}"
                       f" end)")
    return out


def print_table(res: dict, file=sys.stdout) -> None:
    """Print the baseline and the candidates: values, worst radius and where, and per model
    scale the simulated status, tracking RMS, overshoot and peak torque."""
    st = res["setup"]
    s = res["stats"]
    print(f"{st.sc.name}, variant {st.sc.variants[0].name} ({st.entry['kind']}): worst "
          f"spectral radius over {len(st.poses)} poses × model scales "
          f"{', '.join(f'{m:g}' for m in st.scales)}; {s['linearisations']} linearisations "
          f"({s['coarse']} coarse + {s['refined']} refined candidates, {s['pruned']} stopped "
          f"early, {s['invalid']} inadmissible, {s['unevaluated']} not reached)", file=file)
    if s["unevaluated"]:
        print(f"  the budget ran out before {s['unevaluated']} candidates: the best below is "
              f"the best of those reached (raise --budget to cover the grid)", file=file)
    keys = list(st.axes)
    print(f"{'':<10}" + "".join(f"{k:>22}" for k in keys) + f"{'worst ρ':>11}  {'at':<16}"
          f"{'m':>5} {'status':<10}{'rms':>10}{'ovs %':>9}{'u peak':>10}{'u end':>10}",
          file=file)
    rows = [("baseline", res["baseline"], res["sim"][0])] + [
        (f"#{i + 1}{'*' if i == res['chosen'] else ''}{'' if ok else ' ✗'}", c, sm)
        for i, (c, sm, ok) in enumerate(zip(res["best"], res["sim"][1:], res["verified"],
                                            strict=True))]
    for label, c, sm in rows:
        vals = "".join(f"{text.cell(c.values.get(k), '.4g', 'shipped'):>22}" for k in keys)
        p, m = c.where
        for j, (ms, x) in enumerate(zip(st.scales, sm, strict=True)):
            head = (f"{label:<10}{vals}{c.worst:>11.6f}  {p + ' m=' + f'{m:g}':<16}" if j == 0
                    else " " * (10 + 22 * len(keys) + 29))
            print(f"{head}{ms:>5g} {x['status']:<10} {_gs(x['rms']):>9} "
                  f"{_gs(x['overshoot_pct']):>8} {_gs(x['u_peak']):>9} "
                  f"{_gs(x['u_end']):>9}", file=file)
    if s.get("at_edge"):
        print(f"the best lies at the edge of the searched range in {', '.join(s['at_edge'])}",
              file=file)
    print("* written by --out (the first candidate, by radius, whose runs all completed "
          "within the shipped tracking RMS); ✗ not verified; u end: the largest |u| over "
          "the run's last quarter (sensor quantisation the radius does not see shows there)",
          file=file)


def _gs(vs) -> str:
    return "/".join("-" if v is None else f"{v:.3g}" for v in vs)
