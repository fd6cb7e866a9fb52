"""The report's "Why the printed design fails, and what works": the mechanisms of
docs/theory.md §9, measured on the arm's real sampled loops (docs/theory.md §11, §13.4).

:func:`measure` computes one JSON-able dict, with its conditions:

- ``rates``: each loop's worst spectral radius (start, target) and ln ρ / L against the
  control rate (the loops of ``tdo-mj analyze --rates``: printed gains kept, pole-designed
  gains designed per period);
- ``stiffness``: the radius at the start (x2 = π/2) against link 1's spring stiffness k1,
  changed on the compiled MuJoCo model (the true parameters are identified from it, so the
  controller's model and the oracle know the new k1), with link 1's spring frequency
  ω = √(k1/M(x2) + k1/h3) from the robot's parameters and measured on the plant;
- ``modes``: each loop's largest eigenvalues at the start and the target and the block of
  the loop they live in (participation factors, :func:`tdo_mj.analysis.linearise.dominant_modes`);
- ``chain``: the paper-form and input-aware TDO under IOLTDC on the chain of integrators
  (:func:`tdo_mj.analysis.linearise.chain_ioltdc_map`) over a grid of admissible designs;
- ``family``: the input-aware TDO on the arm under IOLC and under IOLTDC over the same pole
  family (:mod:`tdo_mj.apps.tune`'s search at the start, model scale 1).

:mod:`tdo_mj.apps.reproduce.mechanisms_doc` writes it up from that dict alone (the section, every
claim a comparison of its numbers; ``mechanisms.json``; the two figures).
"""

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdo_mj.analysis import linearise as analysis
from tdo_mj.apps.cases import by_stem
from tdo_mj.base.errors import UserError
from tdo_mj.base.jsonable import finite, plain
from tdo_mj.base.paths import SCENARIOS, shown
from tdo_mj.core import runner, scenario

CASES = {s: by_stem(s).figure for s in ("flexarm-ioltdc-paper", "flexarm-iolc-paper")}
PAPER_VARIANTS = ("oracle", "tdo", "tdo-ia")  # from the paper scenario, printed gains
PRINTED = "tdo (printed)"  # the paper's design: its TDO with its printed gains
SPRING = 0  # link 1's spring: flexarm.SPRINGS[0], stiffness k1
FIG_RATE, FIG_STIFF = "mechanisms_rate.png", "mechanisms_stiffness.png"


@dataclass(frozen=True)
class Config:
    """What :func:`measure` computes over."""

    cases: tuple = tuple(CASES)
    rates: tuple = (1000.0, 2000.0, 5000.0, 10000.0)
    k1_scales: tuple = (0.25, 0.5, 1.0, 2.0, 4.0)
    tuned_dir: str = str(SCENARIOS)  # where <stem>-tuned.yaml is looked for
    paper_variants: tuple = PAPER_VARIANTS
    chain_bases: tuple = tuple(float(w) for w in np.geomspace(0.5, 500.0, 13))  # ω, rad/s
    chain_ratios: tuple = (2.0, 2.5, 3.0, 4.0, 6.0)  # r of −ω rʲ
    chain_lams: tuple = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)  # tracking poles −λ, rad/s
    family_budget: int = 840  # linearisations per controller in the arm search (7 ω values)
    family_cases: tuple = ("flexarm-iolc-paper", "flexarm-ioltdc-paper")


def config(quick: bool = False, tuned_dir: str | Path | None = None) -> Config:
    """in: whether to shorten everything (tests, a shortened report), the folder of the
    tuned scenarios (None: scenarios/).  out: the Config."""
    td = str(SCENARIOS if tuned_dir is None else tuned_dir)
    if not quick:
        return Config(tuned_dir=td)
    return Config(cases=("flexarm-ioltdc-paper",), rates=(1000.0, 2000.0),
                  k1_scales=(0.5, 1.0), tuned_dir=td, paper_variants=("oracle", "tdo"),
                  chain_bases=(1.0, 10.0, 100.0), chain_ratios=(2.0, 3.0),
                  chain_lams=(1.0, 10.0), family_budget=3,
                  family_cases=("flexarm-iolc-paper",))


# --- the loops ---------------------------------------------------------------------------

@dataclass(frozen=True)
class LoopCase:
    """One measured loop: a variant of a scenario file, under a label."""

    label: str
    path: Path
    variant: str


def loops(stem: str, cfg: Config) -> tuple[list[LoopCase], dict]:
    """in: a case's scenario stem.  out: (its loops, notes): the paper scenario's
    ``paper_variants`` (printed gains and poles), then from ``<stem>-tuned.yaml`` the true
    states at its tuned poles and every variant whose observer entry differs from the paper
    file's (notes["missing"] names an absent tuned file)."""
    paper = SCENARIOS / f"{stem}.yaml"
    pv = {v["name"]: v for v in scenario.read_yaml(paper)[1]["variants"]}
    out = [LoopCase(n if n == "oracle" else f"{n} (printed)", paper, n)
           for n in cfg.paper_variants if n in pv]
    tuned = Path(cfg.tuned_dir) / f"{stem}-tuned.yaml"
    if not tuned.is_file():
        return out, {"missing": str(tuned)}
    for v in scenario.read_yaml(tuned)[1]["variants"]:
        n = v["name"]
        if v["observer"].get("kind") == "oracle":
            out.append(LoopCase(f"{n} (tuned poles)", tuned, n))
        elif n not in pv or v["observer"] != pv[n]["observer"]:
            out.append(LoopCase(f"{n} (tuned)", tuned, n))
    return out, {}


def scenario_of(lp: LoopCase, rate: float | None = None) -> scenario.Scenario:
    """out: the loop's scenario with that one variant (``control.rate`` set when given, as
    ``tdo-mj analyze --rates`` does: printed gains kept, pole-given gains redesigned)."""
    from tdo_mj.apps.sweep.spec import apply

    doc = copy.deepcopy(scenario.read_yaml(lp.path)[1])
    doc["variants"] = [v for v in doc["variants"] if v["name"] == lp.variant]
    if rate is not None:
        doc = apply(doc, {"control.rate": float(rate)}, where=f"rate {rate:g}",
                    folder=lp.path.parent)
    return scenario.parse_edited(doc, lp.path)


def conditions(lp: LoopCase) -> dict:
    """out: the loop's file, variant, observer entry and controller (kind, poles, model
    scale) — the gains every number of it is measured at."""
    sc = scenario_of(lp)
    c = sc.controller
    return {"file": shown(lp.path), "variant": lp.variant, "rate_hz": sc.control.rate,
            "observer": plain(sc.variants[0].observer.entry),
            "controller": {"kind": c.kind, "poles": plain(c.params.get("poles")),
                           "model_scale": c.model_scale}}


# --- (a) against the control rate ----------------------------------------------------------

def _log(rho: float | None) -> float:
    """out: ln ρ, NaN without a radius (no rest point, docs/theory.md §14)."""
    return math.nan if rho is None else math.log(rho)


def by_rate(lp: LoopCase, rates: tuple) -> list[dict]:
    """out: per rate, the radius at start and target, the worst, ln ρ / L (1/s) and where
    the worst point's dominant mode lives."""
    out = []
    for r in rates:
        lins = analysis.analyze(scenario_of(lp, r))
        w = max(lins, key=lambda x: -1.0 if x.radius is None else x.radius)
        out.append({"rate_hz": float(r), "radius": {x.point: x.radius for x in lins},
                    "verdict": {x.point: x.verdict for x in lins},
                    "worst": w.radius, "rate_per_s": _log(w.radius) * r,
                    "lives_in": list(w.lives_in) if w.lives_in else None})
    return out


# --- (b) against link 1's spring stiffness --------------------------------------------------

def stiff_plant(sc: scenario.Scenario, k_scale: float) -> tuple:
    """in: a flexarm scenario, a factor on k1.  out: (its plant with link 1's tendon
    stiffness × k_scale on the compiled model, the parameters identified from it) — nothing
    written to disk. UserError for a plant that is not the MuJoCo arm."""
    from tdo_mj.parts.robots import flexarm

    if sc.kind != "flexarm" or sc.plant.backend != "mujoco":
        raise UserError(f"{sc.name}: the stiffness study needs the MuJoCo flexarm plant")
    if not (k_scale > 0 and math.isfinite(k_scale)):
        raise UserError(f"k1 scale: expected a number > 0, got {k_scale}")
    plant, _ = runner.make_plant(sc)
    t = plant.model.tendon(flexarm.SPRINGS[SPRING]).id
    plant.model.tendon_stiffness[t] *= k_scale
    return plant, sc.robot.identify(plant.model)


def spring_omega(p, x2: float) -> float:
    """in: flexarm parameters, link 2's angle.  out: link 1's spring frequency (rad/s),
    ω = √(k1/M(x2) + k1/h3), M = h5 + h2 cos² x2 (docs/theory.md §2)."""
    return math.sqrt(p.k1 / (p.h5 + p.h2 * math.cos(x2) ** 2) + p.k1 / p.h3)


def plant_frequency(sc: scenario.Scenario, plant, params, y: np.ndarray) -> float:
    """out: the fastest oscillation (rad/s) of the plant alone over one control period at
    its static rest at y, torque held: max |arg λ| / L of the one-period Jacobian."""
    x0, u = sc.robot.rest_state(y, params), sc.robot.rest_torque(y, params)
    n = sc.n_sub(plant.physics_dt)

    def f(x):
        plant.reset(x)
        plant.set_torque(u)
        plant.step(n)
        return np.array(plant.state(), float)

    J = np.empty((len(x0), len(x0)))
    for j in range(len(x0)):
        e = np.zeros(len(x0))
        e[j] = 1e-6
        J[:, j] = (f(x0 + e) - f(x0 - e)) / 2e-6
    return float(np.abs(np.angle(np.linalg.eigvals(J))).max() / sc.L)


def by_stiffness(lps: list[LoopCase], scales: tuple) -> dict:
    """out: {"omega": per scale k1, ω (formula and measured on the plant), ωL; "loops":
    {label: per scale the radius at the start, ln ρ / L, the dominant mode (where it lives,
    its plant share per output), link 1's largest mode and the loop's spring mode}}."""
    om, res = [], {}
    for i, lp in enumerate(lps):
        sc = scenario_of(lp)
        names, groups = _state_names(sc), output_states(sc.robot)
        g = list(groups.values())
        others = [k for ix in g[1:] for k in ix]
        res[lp.label] = []
        for s in scales:
            plant, p = stiff_plant(sc, s)
            y0 = sc.robot.outputs_of(runner.initial_state(sc, p))
            w = spring_omega(p, float(y0[1]))
            if i == 0:
                om.append({"scale": float(s), "k1": p.k1, "x2": float(y0[1]), "omega": w,
                           "omega_L": w * sc.L,
                           "omega_measured": plant_frequency(sc, plant, p, y0)})
            lin = analysis.LoopMap(sc, sc.variants[0], shared=(plant, p)).linearise(y0, "start")
            res[lp.label].append({
                "scale": float(s), "radius": lin.radius, "verdict": lin.verdict,
                "rate_per_s": _log(lin.radius) / sc.L,
                "dominant": _mode(lin.modes[0], sc.L, names, groups),
                "link1_largest": _largest_of(lin, g[0], others, sc.L),
                "spring_mode": spring_mode(lin, w, sc)})
    return {"omega": om, "loops": res}


SPRING_BAND = 0.15  # a loop mode within ±15 % of ω in frequency may be the spring mode
SPRING_SHARE = 0.5  # … and is when link 1's plant states carry at least half of it


def spring_mode(lin: analysis.Linearisation, w: float, sc: scenario.Scenario) -> dict | None:
    """out: the loop's link-1 spring mode: of the eigenvalues within ±SPRING_BAND of ω in
    frequency, the one whose participation in link 1's plant states (its angle and rate, its
    motor's) is largest, if at least SPRING_SHARE — {eigenvalue, modulus, freq_rad_s,
    rate_per_s, link1_share}; None when the loop has no such mode (e.g. the spring's
    dynamics cancelled by the controller)."""
    idx = next(iter(output_states(sc.robot).values()))
    best = None
    for e in lin.eigenvalues:
        f = abs(np.angle(e)) / sc.L
        if e.imag <= 0 or abs(f - w) > SPRING_BAND * w:
            continue
        share = float(analysis.participation(lin.jacobian, e)[idx].sum())
        if best is None or share > best[1]:
            best = (complex(e), share, f)
    if best is None or best[1] < SPRING_SHARE:
        return None
    e, share, f = best
    return {"eigenvalue": [e.real, e.imag], "modulus": abs(e), "freq_rad_s": f,
            "rate_per_s": math.log(abs(e)) / sc.L, "link1_share": share}


# --- (c) where the dominant modes live -------------------------------------------------------

def modes_of(lp: LoopCase) -> dict:
    """out: {point: {"y", "radius", "modes": the largest few, each with ln|λ|/L, its
    frequency |arg λ|/L, block shares and the states of largest participation}}."""
    sc = scenario_of(lp)
    names, groups = _state_names(sc), output_states(sc.robot)
    out = {}
    for lin in analysis.analyze(sc):
        out[lin.point] = {"y": lin.y.tolist(), "radius": lin.radius, "verdict": lin.verdict,
                          "residual": lin.residual,
                          "modes": [_mode(m, sc.L, names, groups) for m in lin.modes]}
    return out


def _mode(m: analysis.Mode, L: float, names: list, groups: dict) -> dict:
    """out: the mode as JSON with ln|λ|/L, |arg λ|/L, the three states of largest
    participation and the plant part's share per output (its link's and motor's states)."""
    top = np.argsort(m.factors)[::-1][:3]
    f = np.array(m.factors)
    return {**m.as_json(), "rate_per_s": math.log(abs(m.eigenvalue)) / L,
            "freq_rad_s": abs(np.angle(m.eigenvalue)) / L,
            "top_states": [[names[i], m.factors[i]] for i in top],
            "plant_by_output": {o: float(f[ix].sum()) for o, ix in groups.items()}}


def output_states(robot) -> dict:
    """out: {output name: the plant-state indices of its link (angle, rate) and, when the
    robot has motors, of its motor} — the state order of docs/theory.md §2."""
    nl, nm = len(robot.links), len(robot.motors)
    return {o: [2 * i, 2 * i + 1] + ([2 * nl + 2 * i, 2 * nl + 2 * i + 1] if nm == nl else [])
            for i, o in enumerate(robot.outputs)}


def _largest_of(lin: analysis.Linearisation, idx: list, other: list, L: float) -> dict | None:
    """out: the largest eigenvalue whose mode has at least MIN_PLANT of its participation in
    the plant states ``idx`` and more there than in ``other`` (another output's), or None."""
    for e in lin.eigenvalues:
        if e.imag < 0:
            continue
        pf = analysis.participation(lin.jacobian, e)
        a, b = float(pf[idx].sum()), float(pf[other].sum())
        if a >= MIN_PLANT and a > b:
            return {"modulus": abs(e), "freq_rad_s": abs(np.angle(e)) / L,
                    "rate_per_s": math.log(abs(e)) / L, "share": a}
    return None


MIN_PLANT = 0.1  # a mode with less plant participation than this is the parts' own


def _state_names(sc: scenario.Scenario) -> list[str]:
    """out: a name per loop-state entry: the plant's state names, then observer[i],
    controller[i], u(k-1)[i]."""
    lm = analysis.LoopMap(sc, sc.variants[0])
    b = lm.blocks()
    n = b["u(k-1)"].start + sc.robot.q
    names = list(sc.robot.state_names)
    for blk in ("observer", "controller", "u(k-1)"):
        sl = b[blk]
        names += [f"{blk}[{i}]" for i in range(len(range(*sl.indices(n))))]
    return names


# --- (d) structure: the chain of integrators and the pole family on the arm ----------------

def chain(cfg: Config, L: float = 1e-3) -> dict:
    """out: per TDO form ("paper", "input-aware") under IOLTDC on the chain y⁽⁴⁾ = u (b = b̄
    = 1, docs/theory.md §9.1): the best radius over every admissible design of the error
    poles −ω rʲ (j = 0 … 4; every solution of the gain design, |p|L ≤ the tuner's Euler
    limit) × tracking poles −λ, where it is, and how many designs are stable."""
    from tdo_mj.apps import tune
    from tdo_mj.parts.observers import design

    designs = []
    for w in cfg.chain_bases:
        for r in cfg.chain_ratios:
            poles = [-w * r**j for j in range(5)]
            if max(abs(p) for p in poles) * L > tune.EULER_LIMIT:
                continue
            try:
                sols = design.design(poles, L)
            except UserError:
                continue
            designs += [(w, r, i, s) for i, s in enumerate(sols)]
    out = {"grid": {"omega": list(cfg.chain_bases), "ratio": list(cfg.chain_ratios),
                    "lambda": list(cfg.chain_lams), "L": L, "designs": len(designs)}}
    for form, ia in (("paper", False), ("input-aware", True)):
        best, n_stable, n = (math.inf, None, None), 0, 0
        for (w, r, i, s), lam in ((d, lam) for d in designs for lam in cfg.chain_lams):
            J = analysis.chain_ioltdc_map(lam, np.array(s.K), s.alpha, L, z_true=False,
                                          d_true=False, input_aware=ia)
            rho = analysis.spectral_radius(J)
            n, n_stable = n + 1, n_stable + (rho < 1)
            if rho < best[0]:
                best = (rho, {"omega": w, "ratio": r, "pick": i, "alpha": s.alpha,
                              "lambda": lam}, J)
        out[form] = {"best_radius": best[0], "rate_per_s": math.log(best[0]) / L,
                     "at": best[1], "evaluated": n, "stable": n_stable,
                     "at_edge": _edges(best[1], cfg),
                     "mode": None if best[2] is None else
                     analysis.modes(best[2], CHAIN_BLOCKS, 1)[0].as_json()}
    return out


# the chain map's state (docs/theory.md §9.1): z, the TDO's [ẑ, â, y(k−1)], u(k−1) (which
# is also the TDE's memory of its last input)
CHAIN_BLOCKS = {"plant": slice(0, 4), "observer": slice(4, 10), "u(k-1)": slice(10, 11)}


def _edges(at: dict | None, cfg: Config) -> list[str]:
    if at is None:
        return []
    g = {"omega": cfg.chain_bases, "ratio": cfg.chain_ratios, "lambda": cfg.chain_lams}
    return [k for k, v in g.items() if len(v) > 1 and at[k] in (min(v), max(v))]


def family(stem: str, budget: int) -> dict:
    """out: the input-aware TDO of ``stem`` over :mod:`tdo_mj.apps.tune`'s pole family (ratio,
    slowest pole, design solution) × tracking-pole scale, at the start, model scale 1, no
    candidate pruned: the printed gains' radius, the best, how many are stable, where the
    best's dominant mode lives."""
    from tdo_mj.apps import tune as T

    path = SCENARIOS / f"{stem}.yaml"
    st = T.setup(path, "tdo-ia", (1.0,), max(budget // 3, 15), ("start",))
    base, ranked, stats = T.search(st, T.Budget(budget), budget)
    out = {"scenario": shown(path), "variant": "tdo-ia", "controller": st.sc.controller.kind,
           "pose": st.poses[0][0], "y": st.poses[0][1].tolist(), "model_scale": 1.0,
           "axes": st.axes, "printed_radius": base.worst, "evaluated": len(ranked),
           "stable": sum(c.worst < 1 for c in ranked), "stats": stats, "best": None}
    if ranked:
        b = ranked[0]
        one = T.scenario_of(st, b, 1.0)
        lin = analysis.LoopMap(one, one.variants[0]).linearise(st.poses[0][1], "start")
        out["best"] = {"radius": b.worst, "rate_per_s": math.log(b.worst) / st.sc.L,
                       "values": b.values, "poles": plain(b.ctl.get("poles")),
                       "lives_in": list(lin.lives_in) if lin.lives_in else None,
                       "modes": [_mode(m, st.sc.L, _state_names(one),
                                       output_states(one.robot)) for m in lin.modes]}
    return out


# --- the whole measurement ------------------------------------------------------------------

def measure(cfg: Config | None = None, progress=None) -> dict:
    """in: a Config (None: the full one), a progress callback.  out: the mechanisms dict
    (module docstring), JSON-able, with its conditions."""
    cfg = cfg or config()
    say = progress or (lambda s: None)
    mech = {"conditions": {"rates_hz": list(cfg.rates), "k1_scales": list(cfg.k1_scales),
                           "sensor": "exact (the linearisation's, docs/theory.md §11.2)",
                           "cases": {}},
            "rates": {}, "stiffness": {}, "modes": {}}
    for stem in cfg.cases:
        lps, notes = loops(stem, cfg)
        lps, skipped = _linearisable(lps)
        notes = {**notes, **({"skipped": skipped} if skipped else {})}
        say(f"mechanisms: {stem}, {len(lps)} loops")
        mech["conditions"]["cases"][stem] = {"figure": CASES.get(stem, stem), **notes,
                                             "loops": {lp.label: conditions(lp) for lp in lps}}
        mech["rates"][stem] = {lp.label: by_rate(lp, cfg.rates) for lp in lps}
        mech["stiffness"][stem] = by_stiffness(lps, cfg.k1_scales)
        mech["modes"][stem] = {lp.label: modes_of(lp) for lp in lps}
    say("mechanisms: chain of integrators")
    mech["chain"] = chain(cfg)
    mech["family"] = {}
    for stem in cfg.family_cases:
        say(f"mechanisms: pole family on {stem}")
        mech["family"][stem] = family(stem, cfg.family_budget)
    return finite(mech)


def _linearisable(lps: list[LoopCase]) -> tuple[list[LoopCase], dict]:
    """out: (the loops whose parts can be linearised, {label: why not} for the others)."""
    ok, skipped = [], {}
    for lp in lps:
        try:
            sc = scenario_of(lp)
            analysis.LoopMap(sc, sc.variants[0])
            ok.append(lp)
        except UserError as e:
            skipped[lp.label] = str(e)
    return ok, skipped


__all__ = ["Config", "LoopCase", "by_rate", "by_stiffness", "chain", "conditions", "config",
           "family", "loops", "measure", "modes_of", "plant_frequency", "scenario_of",
           "spring_omega", "stiff_plant"]
