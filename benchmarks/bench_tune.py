"""Wall time of one ``tdo-mj tune`` of the Fig. 4 case (arm IOLTDC, the input-aware TDO,
default budget of 800 linearisations — the TDO's pole family × tracking-pole scale —, model
scales 0.7 / 1 / 1.3, 3 candidates verified by
batched 3 s simulations), split into the search (linearisation) and the verification
(simulation) — docs/theory.md §13. Aim (issue [design]): a full tune of one case under two
minutes on this machine.

With ``--goals``: one ``tdo-mj tune --goals`` of the same case on the motor profile from
rest (docs/theory.md §17.4: differential evolution, one batched simulation per generation
on ``--search-duration`` s runs, then the front run for 3 s and certified), split into the
search and the verification.

Run: ``python benchmarks/bench_tune.py [--variant V] [--budget N]``, or
``python benchmarks/bench_tune.py --goals [--population P] [--generations G]
[--search-duration S]``. Ends with one JSON line.
"""

import argparse
import json
import time
from pathlib import Path

from tdo_mj.apps import service
from tdo_mj.base import defaults as D

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml"))
    ap.add_argument("--variant", default="tdo-ia")
    ap.add_argument("--budget", type=int, default=D.TUNE_BUDGET)
    ap.add_argument("--goals", action="store_true")
    ap.add_argument("--population", type=int, default=3)
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--search-duration", type=float, default=1.5)
    a = ap.parse_args()
    if a.goals:
        return goals_run(a)
    t0 = time.perf_counter()
    res = service.tune(a.scenario, a.variant, budget=a.budget)
    wall = time.perf_counter() - t0
    t, st = res["times"], res["stats"]
    lin = st["linearisations"]
    print(f"tune {Path(a.scenario).name} --variant {a.variant}: {wall:.1f} s wall")
    print(f"  search (linearisation): {t['search_s']:.1f} s for {lin} linearisations "
          f"({1e3 * t['search_s'] / max(lin, 1):.0f} ms each)")
    print(f"  verification (batched simulation): {t['simulate_s']:.1f} s")
    print(f"  worst radius: as shipped {res['baseline'].worst:.6f}, best "
          f"{res['best'][0].worst:.6f}" if res["best"] else "  no complete candidate")
    print(json.dumps({"wall_s": wall, "search_s": t["search_s"], "simulate_s": t["simulate_s"],
                      "linearisations": lin, "baseline_radius": res["baseline"].worst,
                      "best_radius": res["best"][0].worst if res["best"] else None}))


def goals_run(a) -> None:
    from tdo_mj.apps.tune import goals

    t0 = time.perf_counter()
    st = goals.setup(a.scenario, a.variant, "motor", "rest", (0.7, 1.0))
    res = goals.design(st, 0, 0.0, a.population, a.generations,
                       search_duration=a.search_duration)
    wall = time.perf_counter() - t0
    t, n = res["times"], len(res["evaluations"])
    print(f"tune --goals {Path(a.scenario).name} --variant {a.variant}: {wall:.1f} s wall")
    print(f"  search: {t['search_s']:.1f} s for {n} designs on {a.search_duration:g} s runs "
          f"({1e3 * t['search_s'] / max(n, 1):.0f} ms each)")
    print(f"  verification (front run for 3 s, certified): {t['verify_s']:.1f} s")
    c = res["chosen"]
    print(f"  chosen: {goals.describe(c) if c else 'none'}")
    print(json.dumps({"wall_s": wall, **t, "designs": n, "verified": c is not None}))


if __name__ == "__main__":
    main()
