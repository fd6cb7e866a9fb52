"""``tdo-mj tune --goals``: design a loop that works on the motor (docs/theory.md §17.4).

Hard goals: the loop works on the scenario's hardware (:func:`tdo_mj.core.metrics.judge`:
completes, tracks, no saturation and no chatter in the settled window), its settled torque
plus three times the predicted torque-noise floor (docs/theory.md §16) is within the limit,
and its spectral radius is certified below 1 − margin at every pose and model scale
(docs/theory.md §14). Soft goals, traded off on a front: the tracking error (worst output's
RMS, simulated) and the torque noise (chatter).

The search space is the tracking poles and the observer, both in log coordinates: the
tracking poles as n independent magnitudes (any clustering), the TDO's error poles as n + 1
independent magnitudes (one set for every output; its gains designed from them), another
observer's tune parameter (:class:`tdo_mj.parts.registry.Tune`). SciPy's differential evolution
searches it, seeded (``--seed``), its first member the file's own design; each generation
is one batched simulation. The front's members are then certified by the linearisation
(:mod:`tdo_mj.apps.tune`'s evaluation) and "verified" only when they meet every goal.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tdo_mj.analysis.search import Archive
from tdo_mj.apps import tune as T
from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError
from tdo_mj.core import metrics, runner
from tdo_mj.parts import registry

TRACK_RANGE = (2.0, 400.0)  # tracking-pole magnitudes searched, rad/s
TDO_RANGE = (5.0, 5000.0)  # the TDO's error-pole magnitudes searched, rad/s
FRONT = 4  # front members certified (by tracking error)
FAIL = 1e3  # a candidate that does not run or diverges scores this plus how early it stopped


@dataclass(frozen=True)
class Dim:
    """One search coordinate: ``name``, range [lo, hi] searched in log, whole numbers when
    ``integer``."""

    name: str
    lo: float
    hi: float
    integer: bool = False


@dataclass
class Evaluation:
    """One simulated candidate: θ, its entries, its metrics (None: it could not be built,
    ``error`` says why) and its score."""

    theta: np.ndarray
    obs: dict | None
    ctl: dict
    m: dict | None = None
    error: str = ""
    score: float = math.inf
    cert: dict = field(default_factory=dict)  # filled for the front: margin, verdicts, floor

    @property
    def rms(self) -> float:
        w = (self.m or {}).get("works", {})
        return math.inf if w.get("worst_rms") is None else float(w["worst_rms"])

    @property
    def chatter(self) -> float:
        ch = [c for c in (self.m or {}).get("works", {}).get("chatter_share", []) or []
              if c is not None]
        return max(ch) if ch else math.inf

    @property
    def works(self) -> bool:
        return bool(self.m and self.m["works"]["works"])


def dims(st: T.Setup) -> list[Dim]:
    """out: the search coordinates of a setup's variant: n tracking-pole magnitudes, then
    the observer's (n + 1 error-pole magnitudes for a TDO, its tune parameter otherwise,
    nothing for the oracle or numerical differentiation)."""
    n = st.sc.robot.order
    out = [Dim(f"track.p{i + 1}", *TRACK_RANGE) for i in range(n)]
    kind = registry.kinds("observer")[st.entry["kind"]]
    if "observer.pole_ratio" in kind.axes:  # the TDO: its gains designed from its poles
        out += [Dim(f"observer.p{i + 1}", *TDO_RANGE) for i in range(n + 1)]
    elif kind.tune is not None:
        t = kind.tune
        out.append(Dim(registry.tune_key(kind), t.lo, t.hi, t.integer))
    return out


def to_log(ds: list[Dim], values: list[float]) -> np.ndarray:
    """out: values as the optimiser's coordinates (log10), clipped into the ranges."""
    return np.array([np.log10(np.clip(v, d.lo, d.hi)) for d, v in zip(ds, values, strict=True)])


def entries(st: T.Setup, ds: list[Dim], theta: np.ndarray) -> tuple[dict | None, dict, str]:
    """in: coordinates θ.  out: (the observer entry, None when θ admits none; the
    controller entry; why not) — the tracking poles −10^θ sorted, the TDO's error poles the
    same for every output with its gains designed (solution 0), a tune parameter set."""
    v = [10.0 ** x for x in theta]
    n = st.sc.robot.order
    ctl = T.distinct_poles({"kind": st.sc.controller.kind, **st.sc.controller.params,
                            "poles": sorted(-x for x in v[:n])})
    rest = v[n:]
    e = dict(st.entry)
    try:
        if any(d.name.startswith("observer.p") for d in ds):
            e = {"kind": e["kind"], "gains": {"poles": [sorted(-x for x in rest)]
                                              * st.sc.robot.q, "pick": 0}}
        elif rest:
            e = registry.with_tune_value(e, rest[0], st.where)
        kind = registry.kinds("observer")[e["kind"]]
        registry.parse_params(kind, {k: x for k, x in e.items() if k != "kind"}, "observer",
                              st.where)
    except (UserError, ValueError) as err:
        return None, ctl, str(err)
    return e, ctl, ""


def initial(st: T.Setup, ds: list[Dim]) -> np.ndarray:
    """out: the file's own design as coordinates — its tracking poles, the geometric family
    of its TDO's error poles (or the middle of a tune range): the search's first member."""
    n = st.sc.robot.order
    vals = [abs(p) for p in st.sc.controller.params["poles"]]
    obs = [d for d in ds[n:]]
    g = st.entry.get("gains")
    if obs and obs[0].name.startswith("observer.p"):
        ps = g.get("poles") if isinstance(g, dict) else None
        vals += ([abs(p) for p in ps[0]] if ps else
                 [20.0 * 2.0 ** i for i in range(len(obs))])  # −20·2ʲ: the family
    elif obs:
        d = obs[0]
        name = d.name.removeprefix("observer.")
        cur = st.entry.get(name)
        cur = cur[0] if isinstance(cur, list) else cur
        vals.append(float(cur) if isinstance(cur, int | float) else math.sqrt(d.lo * d.hi))
    return to_log(ds, vals)


def score(m: dict, status: str) -> float:
    """in: a candidate's metrics and status.  out: what the search minimises (lower is
    better): for a run that stops, FAIL plus how early; else the soft goals normalised by
    their thresholds, log(RMS / bound) + log(chatter / CHATTER) / 2 (each floored at
    −3), plus 10 per unit of the hard goals' violation (settled-window saturation share,
    settled torque over the limit, settled error over its band)."""
    w = m["works"]
    if status != "complete" or w["worst_rms"] is None:
        stopped = m.get("diverged_at") or 0.0
        return FAIL + 1.0 / (1.0 + stopped)
    bound = w["track_bound"] or 1.0
    tq = m["torque"]
    ch = max((c for c in w["chatter_share"] if c is not None), default=0.0)
    soft = max(math.log(max(w["worst_rms"], 1e-300) / bound), -3.0) + \
        max(math.log(max(ch, 1e-300) / metrics.CHATTER), -3.0) / 2
    hard = max(tq["saturated_settled"])
    if tq["limit"]:
        hard += max(max(0.0, s / lim - 1.0) for s, lim in zip(tq["settled"], tq["limit"],
                                                              strict=True))
    if w["step"]:
        hard += max(0.0, w["settled_rms"] / (metrics.SETTLED_RMS * w["step"]) - 1.0)
    return soft + 10.0 * hard


def simulate(st: T.Setup, ds: list[Dim], thetas: np.ndarray, nthread: int = 0
             ) -> list[Evaluation]:
    """in: coordinates (P, d).  out: one Evaluation per row — every buildable candidate
    simulated on the setup's scenario (its hardware, start, duration), the lanes batched
    per :func:`tdo_mj.core.runner.group_key`."""
    evs = []
    for th in thetas:
        obs, ctl, err = entries(st, ds, th)
        evs.append(Evaluation(np.array(th), obs, ctl, error=err))
    lanes = [(T.scenario_of(st, T.Candidate({}, e.obs, e.ctl), st.sc.controller.model_scale,
                            f"c{i}"), e) for i, e in enumerate(evs) if e.obs is not None]
    groups: dict = {}
    for sc, e in lanes:
        groups.setdefault(runner.group_key(sc, sc.variants[0]), []).append((sc, e))
    for g in groups.values():
        trs = runner.run_lanes([(sc, sc.variants[0]) for sc, _ in g], nthread=nthread)
        for (sc, e), tr in zip(g, trs, strict=True):
            e.m = {"status": tr.status, **metrics.metrics(tr, sc.kind, sc.reference.target)}
            e.score = score(e.m, tr.status)
    for e in evs:
        if e.obs is None:
            e.score = FAIL + 1.0
    return evs


def search(st: T.Setup, ds: list[Dim], seed: int, population: int = D.GOALS_POPULATION,
           generations: int = D.GOALS_GENERATIONS, nthread: int = 0,
           on_generation=None) -> list[Evaluation]:
    """in: a setup, its coordinates, the random seed, the population per dimension, the
    generations.  out: every evaluation made, in order — SciPy's differential evolution
    (vectorised: one batch per generation; its first member the file's own design) on the
    search core (:class:`tdo_mj.analysis.search.Archive`: a point asked twice is simulated
    once)."""
    from scipy.optimize import differential_evolution

    archive: list[Evaluation] = []
    bounds = [(math.log10(d.lo), math.log10(d.hi)) for d in ds]

    def generation(thetas: list[np.ndarray]) -> list[float]:
        evs = simulate(st, ds, np.array(thetas), nthread)
        archive.extend(evs)
        if on_generation is not None:
            on_generation(len(archive))
        return [e.score for e in evs]

    arc = Archive(generation, key=lambda th: th.tobytes())

    def f(X: np.ndarray) -> np.ndarray:
        return np.array(arc.ask([np.array(x) for x in X.T]))

    x0 = np.clip(initial(st, ds), [b[0] for b in bounds], [b[1] for b in bounds])
    differential_evolution(f, bounds, popsize=max(population, -(-16 // len(ds))),
                           maxiter=generations, seed=seed, x0=x0, vectorized=True,
                           updating="deferred", polish=False, tol=0.0, init="latinhypercube")
    return archive


def front(evs: list[Evaluation]) -> list[Evaluation]:
    """out: the candidates no other beats in both tracking error and chatter, among those
    that complete without saturating in the settled window — sorted by tracking error."""
    ok = [e for e in evs if e.m is not None and e.m["status"] == "complete"
          and max(e.m["torque"]["saturated_settled"]) == 0 and math.isfinite(e.rms)]
    nd = [e for e in ok if not any((o.rms <= e.rms and o.chatter <= e.chatter)
                                   and (o.rms < e.rms or o.chatter < e.chatter) for o in ok)]
    uniq = {}
    for e in sorted(nd, key=lambda e: (e.rms, e.chatter)):
        uniq.setdefault((round(e.rms, 12), round(e.chatter, 12)), e)
    return list(uniq.values())


def certify(st: T.Setup, e: Evaluation, margin: float) -> dict:
    """in: a front member, the margin the radius must keep from 1.  out: {"radius" (worst
    certified upper bound of ρ over poses × model scales: the disks' enclosure, else ρ plus
    its first-order uncertainty; docs/theory.md §14.7), "verdicts", "certified" (every verdict
    stable and the worst below 1 − margin), "floor" (the torque-noise floor at the target,
    N m RMS per input, None when not certified)} — by :func:`tdo_mj.apps.tune.evaluate`."""
    c = T.Candidate({}, e.obs, e.ctl)
    T.evaluate(st, c, [(i, s) for i in range(len(st.poses)) for s in st.scales], math.inf,
               T.Budget(10 ** 9))
    worst = max((r + (c.errors.get(k) or 0.0) for k, r in c.radii.items()), default=math.inf)
    ok = bool(c.radii) and all(v == "stable" for v in c.verdicts.values()) and \
        worst < 1.0 - margin
    return {"radius": worst, "verdicts": sorted(set(c.verdicts.values())),
            "certified": ok, "floor": _floor(st, e) if ok else None}


def _floor(st: T.Setup, e: Evaluation) -> list[float] | None:
    """out: the predicted torque-noise RMS per input at the target (docs/theory.md §16)."""
    from tdo_mj.analysis import linearise as analysis
    from tdo_mj.analysis import noise

    sc = T.scenario_of(st, T.Candidate({}, e.obs, e.ctl), st.sc.controller.model_scale)
    label, y = st.poses[-1]
    lm = analysis.LoopMap(sc, sc.variants[0])
    nf = noise.floor(sc, lm.linearise(y, label), lambda: lm)
    return None if not nf.available else [float(x) for x in nf.u_rms]


def verdict(e: Evaluation, margin: float) -> tuple[bool, list[str]]:
    """out: (whether the candidate meets every goal, the goals it fails)."""
    fails = [] if e.works else list(e.m["works"]["problems"] if e.m else ["does not run"])
    c = e.cert
    if not c.get("certified"):
        fails.append(f"not certified stable with margin {margin:g} (worst ρ + error "
                     f"{c.get('radius', math.inf):.4g}; {', '.join(c.get('verdicts', []))})")
    elif c.get("floor") is not None and e.m and e.m["torque"]["limit"]:
        tq = e.m["torque"]
        if any(s + 3 * f > lim for s, f, lim in zip(tq["settled"], c["floor"], tq["limit"],
                                                     strict=True)):
            fails.append("settled torque + 3 × the noise floor over the limit")
    return not fails, fails


def design(st: T.Setup, seed: int = D.GOALS_SEED, margin: float = D.GOALS_MARGIN,
           population: int = D.GOALS_POPULATION,
           generations: int = D.GOALS_GENERATIONS, nthread: int = 0, certify_top: int = FRONT,
           search_duration: float | None = None, on_generation=None) -> dict:
    """in: a setup (its scenario on the hardware and start the design is for), the seed,
    the margin, the search's size, the simulated seconds of the search's runs (None: the
    scenario's).  out: {"dims", "evaluations", "front" [(Evaluation at the scenario's full
    duration, certified; verified; the goals it fails)], "chosen" (the verified front
    member with the smallest tracking error, or None), "times" {search_s, verify_s}}. The
    front is found on the search's runs, then each member is run again for the scenario's
    duration and judged on that run."""
    import time

    ds = dims(st)
    t0 = time.perf_counter()
    short = st if search_duration is None or search_duration >= st.sc.duration else \
        dataclasses.replace(st, sc=dataclasses.replace(st.sc, duration=search_duration))
    evs = search(short, ds, seed, population, generations, nthread, on_generation)
    t1 = time.perf_counter()
    fr = front(evs)[:certify_top]
    if short is not st and fr:
        fr = simulate(st, ds, np.array([e.theta for e in fr]), nthread)
    for e in fr:
        e.cert = certify(st, e, margin) if e.m is not None else {}
    rows = sorted(((e, *verdict(e, margin)) for e in fr), key=lambda r: (not r[1], r[0].rms))
    chosen = next((e for e, ok, _ in rows if ok), None)
    return {"dims": ds, "evaluations": evs, "front": rows, "chosen": chosen,
            "margin": margin, "seed": seed, "search_duration": short.sc.duration,
            "times": {"search_s": t1 - t0, "verify_s": time.perf_counter() - t1}}


def setup(path, variant: str | None, hardware: str | None, start: str | None,
          scales: tuple) -> T.Setup:
    """out: the tune setup of ``variant`` on the file run on ``hardware`` from ``start``
    (:func:`tdo_mj.core.scenario.load`)."""
    from tdo_mj.core import scenario

    sc = scenario.load(path, hardware=hardware, start=start)
    return T.setup(dataclasses.replace(sc), variant, scales, 3)


# --- what the search says: the front, the figure, the tuned file --------------------------

def _poles(ps) -> str:
    return "[" + ", ".join(f"{p:.4g}" for p in ps) + "]"


def describe(e: Evaluation) -> str:
    """out: a candidate's design in one cell: tracking poles; the observer's poles or
    parameter."""
    obs = e.obs or {}
    g = obs.get("gains")
    o = (f"error poles {_poles(g['poles'][0])}" if isinstance(g, dict) and "poles" in g else
         ", ".join(f"{k} {v:.4g}" for k, v in obs.items()
                   if k != "kind" and isinstance(v, int | float)))
    return f"tracking {_poles(e.ctl['poles'])}" + (f"; {o}" if o else "")


def rows(res: dict) -> list[dict]:
    """out: the front as table rows: tracking RMS (rad), chatter (share of the torque
    scale), settled torque (N m), certified worst radius, noise floor (N m), verified, the
    goals failed, the design."""
    out = []
    for e, ok, fails in res["front"]:
        out.append({"rms": e.rms, "chatter": e.chatter, "settled": e.m["torque"]["settled"],
                    "radius": e.cert.get("radius"), "floor": e.cert.get("floor"),
                    "verified": ok, "fails": fails, "design": describe(e),
                    "observer": T.plain(e.obs), "controller": T.plain(e.ctl)})
    return out


def print_front(res: dict, st: T.Setup) -> None:
    """Prints the goals, the front (tracking vs chatter vs margin) and what was chosen."""
    sc = st.sc
    n_ok = sum(e.works for e in res["evaluations"])
    start = sc.initial_state if isinstance(sc.initial_state, str) else "the given state"
    print(f"\n{sc.name}: {st.entry['kind']} under {sc.controller.kind}, hardware "
          f"{sc.hardware or 'none'}, from {start}, {sc.duration:g} s; "
          f"{len(res['evaluations'])} designs simulated (seed {res['seed']}), {n_ok} work")
    print(f"goals: works (docs/theory.md §17), settled torque + 3 × noise floor within the "
          f"limit, certified radius + error < {1 - res['margin']:g} at {len(st.poses)} poses"
          f" × model scales {', '.join(f'{s:g}' for s in st.scales)}")
    print(f"{'rms rad':>10}{'chatter %':>11}{'u settled N m':>20}{'ρ + err':>10}"
          f"{'floor N m':>18}  verified  design")
    for r in rows(res):
        fl = "-" if r["floor"] is None else "/".join(f"{x:.2g}" for x in r["floor"])
        rad = "-" if r["radius"] is None or not math.isfinite(r["radius"]) else \
            f"{r['radius']:.4f}"
        print(f"{r['rms']:>10.4g}{100 * r['chatter']:>11.3g}"
              f"{'/'.join(f'{x:.3g}' for x in r['settled']):>20}{rad:>10}{fl:>18}  "
              f"{'yes' if r['verified'] else 'no':<8}  {r['design']}")
        for f in r["fails"]:
            print(f"{'':>12}fails: {f}")
    if not res["front"]:
        print("  no design completed without saturating in the settled window")
    c = res["chosen"]
    print("chosen: " + (describe(c) if c else "none — no design on the front meets every goal"))


def figure(res: dict, path) -> None:
    """Writes the front's figure: every simulated design's tracking RMS against its
    chatter, the front joined, each certified member marked with its radius."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tdo_mj.base.figure import save as save_png

    evs = [e for e in res["evaluations"] if math.isfinite(e.rms) and math.isfinite(e.chatter)]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.scatter([e.rms for e in evs], [max(e.chatter, 1e-9) for e in evs], s=8, c="0.7",
               label="simulated designs")
    fr = [e for e, _, _ in res["front"]]
    ax.plot([e.rms for e in fr], [max(e.chatter, 1e-9) for e in fr], "o-", color="C0",
            label="front")
    for e, ok, _ in res["front"]:
        r = e.cert.get("radius")
        if r is not None and math.isfinite(r):
            ax.annotate(f"ρ {r:.3f}{' ✓' if ok else ''}", (e.rms, max(e.chatter, 1e-9)),
                        fontsize=7, xytext=(4, 4), textcoords="offset points")
    ax.axvline(fr[0].m["works"]["track_bound"] if fr else np.nan, color="C3", lw=0.8,
               label="tracking bound")
    ax.axhline(metrics.CHATTER, color="C1", lw=0.8, label="chatter bound")
    ax.set(xscale="log", yscale="log", xlabel="worst output's RMS tracking error, rad",
           ylabel="chatter, share of the torque limit")
    ax.legend(fontsize=7)
    save_png(fig, path)


def write(res: dict, st: T.Setup, source, out, command: str) -> None:
    """Writes the tuned scenario: the source file on the hardware and start it was tuned
    for, the chosen design, the true-state variant beside it, a header with the command,
    the goals and the measured figures. Only a verified design is written (UserError
    otherwise: nothing is written)."""
    import yaml

    from tdo_mj.base import atomic, provenance
    from tdo_mj.core import scenario

    c = res["chosen"]
    if c is None:
        raise UserError(f"--out: no design meets every goal (the front above says which "
                        f"failed); {out} not written")
    _, doc = scenario.read_yaml(source)
    sc = st.sc
    doc = scenario.edited(doc, sc.hardware, sc.initial_state
                          if isinstance(sc.initial_state, str) else None)
    doc["name"] = T.tuned_name(doc.get("name", sc.name), Path(out))
    doc["plant"]["model"] = T.model_path_for(doc["plant"]["model"], Path(source),
                                          Path(out))
    doc["controller"] = {**T.plain(c.ctl), "model_scale": sc.controller.model_scale}
    v = st.sc.variants[0].name
    doc["variants"] = ([{"name": "oracle", "observer": {"kind": "oracle"}}] if v != "oracle"
                       else []) + [{"name": v, "observer": T.plain(c.obs)}]
    w = c.m["works"]
    head = [f"# Tuned with goals by `{command}` (docs/theory.md §17.4).",
            f"# {provenance.made_with(provenance.fingerprint())}",
            f"# {v}: worst RMS {w['worst_rms']:.4g} rad (bound {w['track_bound']:.4g}), "
            f"settled torque {'/'.join(f'{x:.3g}' for x in c.m['torque']['settled'])} N m, "
            f"chatter {100 * c.chatter:.3g} % of the limit, certified ρ + error "
            f"{c.cert['radius']:.4f} at every pose and model scale "
            f"{', '.join(f'{s:g}' for s in st.scales)}"]
    text = "\n".join(head) + "\n" + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    scenario.parse(yaml.load(text, Loader=scenario.YamlLoader), base=Path(out).parent)
    atomic.write_text(Path(out), text)
