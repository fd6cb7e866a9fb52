"""Cost of one update of every registered observer kind, single (B = 1) and per lane in a
batch of 256, beside one ``mj_step`` of the robot's MJCF, all in one process — the arm
(q = 2, n = 4), the SCARA (n = 2) and the single flexible joint (q = 1, n = 4). Each kind
runs with the entry ``tdo-mj compare`` would tune from (a tuned kind at the middle, in log,
of its range; the shipped TDO gains where a scenario names them), on a recorded true-state
trajectory, quantised as the scenario's sensor does (docs/theory.md §12.7, step 5).

Run: ``python benchmarks/bench_observers.py [--robots flexarm …]``. Ends with one JSON line.
Aims (issue [estimators]): every model-free estimator < one arm ``mj_step`` at B = 1, the
EKF < 5. Ratios, not µs, are the result: the machine's load only ever adds time.
"""

import argparse
import json

from tdo_mj.apps.compare import cost, protocol
from tdo_mj.apps.compare import trajectories as tj

BATCH = 256
UPDATES = 2000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", nargs="+", default=None)
    a = ap.parse_args()
    cfg = protocol.config(quick=True, robots=a.robots)
    stems = protocol.bases()
    out = {}
    for r in cfg.robots or stems:
        P = tj.record(stems[r], 0.25)
        table = protocol.resolve_all(P, cfg)
        entries = {lb: (res.est.kind, res.entry) for lb, res in table.items()
                   if res.entry is not None}
        entries["oracle"] = ("oracle", {"kind": "oracle"})
        c = cost.costs(P, entries, BATCH, UPDATES)
        step = c["mj_step_us"]
        print(f"\n{r}: mj_step {step:.2f} µs (× {c['n_sub']} per control period)")
        print(f"  {'estimator':18s} {'B=1 µs':>9s} {'/ mj_step':>9s} {'per lane µs':>12s}")
        for lb, e in c["estimators"].items():
            if "error" in e:
                print(f"  {lb:18s} {e['error']}")
                continue
            print(f"  {lb:18s} {e['B1_us']:9.2f} {e['B1_us'] / step:9.2f} "
                  f"{e['per_lane_us']:12.3f}")
        out[r] = c
    print(json.dumps(out))


if __name__ == "__main__":
    main()
