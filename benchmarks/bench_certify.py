"""Before / after the radius certificate (docs/theory.md §14) on every shipped tuned scenario:
for each variant at its start and target rest points, the old linearisation (cheap Newton,
one central difference of step 1e-6, verdict by ρ < 1) against the new one (careful Newton
polish, Ridders' Jacobian with its error estimate, the certificate), with the wall time of
each.

Run: ``python benchmarks/bench_certify.py [scenario …]``. Prints a Markdown table, then one
JSON line (``--json`` only the JSON).
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tdo_mj.analysis import linearise as analysis
from tdo_mj.core import runner, scenario

ROOT = Path(__file__).resolve().parent.parent


def points(sc: scenario.Scenario, lm: analysis.LoopMap) -> list[tuple[str, np.ndarray]]:
    """out: [(start, y0), (target, y)] as :func:`tdo_mj.analysis.linearise.analyze` takes them."""
    y0 = sc.robot.outputs_of(runner.initial_state(sc, lm.parts.true_params))
    r = sc.reference
    target = np.array(r.target) if r.kind == "step" else (
        np.array(r.offset) if r.offset is not None else y0)
    return [("start", y0), ("target", target)]


def old_radius(lm: analysis.LoopMap, y: np.ndarray) -> tuple[float, float, float]:
    """out: (the old radius, its Newton residual, seconds) — the code before §14."""
    t = time.perf_counter()
    s, yd, r0 = lm.rest_point(y)
    rho = analysis.spectral_radius(lm.jacobian(s, yd))
    return rho, r0, time.perf_counter() - t


def rows(path: Path) -> list[dict]:
    """out: one row per variant and point of the scenario at ``path``."""
    sc = scenario.load(path)
    out = []
    for v in sc.variants:
        lm = analysis.LoopMap(sc, v)
        for label, y in points(sc, lm):
            rho0, r_old, t_old = old_radius(lm, y)
            t = time.perf_counter()
            lin = lm.linearise(y, label)
            t_new = time.perf_counter() - t
            c = lin.certificate
            out.append({"scenario": sc.name, "variant": v.name, "point": label,
                        "old_radius": rho0, "old_residual": r_old, "old_s": t_old,
                        "radius": lin.radius, "radius_error": lin.radius_error,
                        "distance": lin.distance, "epsilon": c.epsilon if c else None,
                        "verdict": lin.verdict, "residual": lin.residual, "new_s": t_new})
    return out


def _f(x, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def table(res: list[dict]) -> str:
    """out: the rows as a Markdown table."""
    head = ("| scenario | variant | point | old ρ (1e-6 FD) | old residual | ρ | ± | d | ε | "
            "verdict | residual | old s | new s |\n|" + "---|" * 13)
    lines = [head]
    for r in res:
        lines.append(
            f"| {r['scenario']} | {r['variant']} | {r['point']} | {r['old_radius']:.5f} | "
            f"{r['old_residual']:.1e} | {_f(r['radius'], '.5f')} | "
            f"{_f(r['radius_error'], '.2g')} | {_f(r['distance'], '.2e')} | "
            f"{_f(r['epsilon'], '.2e')} | {r['verdict']} | {r['residual']:.1e} | "
            f"{r['old_s']:.2f} | {r['new_s']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*",
                    default=sorted(str(p) for p in (ROOT / "scenarios").glob("*-tuned.yaml")))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = [r for p in a.scenarios for r in rows(Path(p))]
    if not a.json:
        print(table(res))
    old, new = sum(r["old_s"] for r in res), sum(r["new_s"] for r in res)
    print(json.dumps({"rows": res, "old_s": old, "new_s": new, "cost_ratio": new / old}))


if __name__ == "__main__":
    main()
