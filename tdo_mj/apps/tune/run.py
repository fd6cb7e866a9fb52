"""``tdo-mj tune`` as one call: search, simulate the best, verify (docs/theory.md §13)."""


import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from tdo_mj.apps.tune.core import (
    Budget,
    Candidate,
    Setup,
    controller_section,
    pick_variant,
    search,
    setup,
    simulate,
)
from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError
from tdo_mj.base.jsonable import finite
from tdo_mj.core import runner, scenario
from tdo_mj.core.scenario import Scenario
from tdo_mj.parts import registry

# --- the command ---------------------------------------------------------------------------

def tune(path: "str | Path | Scenario", variant: str | None = None, budget: int = D.TUNE_BUDGET,
         model_scales=D.TUNE_MODEL_SCALES, verify: int = D.TUNE_VERIFY, progress: bool = False,
         which: tuple = D.TUNE_POSES, keep_poles: bool = False) -> dict:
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


def tune_many(path: str | Path, variants: list, budget: int = D.TUNE_BUDGET,
              model_scales=D.TUNE_MODEL_SCALES, verify: int = D.TUNE_VERIFY, progress: bool = False,
              which: tuple = D.TUNE_POSES, keep_poles: bool = False) -> list[dict]:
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


