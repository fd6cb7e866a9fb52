"""Cost of the reference generators (docs/theory.md §6) against one run they serve: the step
response of the arm's model (poles −20 ×4) and of the SCARA's (−15 ×2) and the sine, for
N = 3000 and 6000 samples at L = 1e-3, beside one true-state run of
``scenarios/flexarm-iolc-paper.yaml`` (3 s, N = 3000; it computes its reference once).
Accuracy is tests/test_reference.py's.

Run: ``python benchmarks/bench_reference.py``. Ends with one JSON line (ms, best of 9; the
machine's load only ever adds time).
"""

import json
import time

import numpy as np

from tdo_mj.base.paths import ROOT
from tdo_mj.core import runner, scenario
from tdo_mj.parts import reference


def best(f, r: int = 9) -> float:
    """out: the fastest of r calls of f, in ms."""
    ts = []
    for _ in range(r):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return 1e3 * min(ts)


def main() -> None:
    y0, tg = np.zeros(2), np.array([0.5, 1.0708])
    out = {}
    for N in (3000, 6000):
        out[f"step_arm_{N}"] = best(lambda N=N: reference.step_response(y0, tg, [-20.0] * 4,
                                                                        1e-3, N))
        out[f"step_scara_{N}"] = best(lambda N=N: reference.step_response(y0, tg, [-15.0] * 2,
                                                                          1e-3, N))
        out[f"sine_{N}"] = best(lambda N=N: reference.sine(y0, np.ones(2), np.array([0.5, 1.3]),
                                                           4, 1e-3, N))
    sc = scenario.load(ROOT / "scenarios" / "flexarm-iolc-paper.yaml")
    v = next(v for v in sc.variants if v.name == "oracle")
    out["run_oracle_flexarm_iolc_paper"] = best(lambda: runner.run_variant(sc, v), 3)
    for k, ms in out.items():
        print(f"{k:32s} {ms:9.1f} ms")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
