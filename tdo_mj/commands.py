"""Subcommands beyond ``check-model``: each ``add_*`` registers its parser."""

import argparse
import json


def _design_gains(args: argparse.Namespace) -> int:
    from tdo_mj.observers import design as D

    poles = [D.parse_pole(p) for p in args.poles]
    sols = D.design(poles, args.L)
    if args.json:
        print(json.dumps({"L": args.L, "solutions": [s.as_json() for s in sols]}))
        return 0
    print(f"{len(sols)} admissible solution(s) for poles {' '.join(args.poles)}, L = {args.L:g} s")
    for i, s in enumerate(sols, 1):
        print(f"\nsolution {i}: alpha = {s.alpha:.10g}")
        print("  K = [" + ", ".join(f"{k:.10g}" for k in s.K) + "]")
        print("  achieved poles: " + ", ".join(D._fmt(p) for p in s.poles))
        print(f"  steady-state factor sqrt(1 + K1² + … + K_(n-1)²)/|K_n| = {s.steady_factor:.6g}")
    return 0


def add_design_gains(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design-gains", help="TDO gains (α, K) from n + 1 desired error poles")
    p.add_argument("--poles", nargs="+", required=True, metavar="P",
                   help="desired poles, complex as a+bj in conjugate pairs")
    p.add_argument("--L", type=float, required=True, help="sample time, s")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.set_defaults(func=_design_gains)


def _run(args: argparse.Namespace) -> int:
    from tdo_mj import run_cmd

    sc, _, doc = run_cmd.run_scenario(args.scenario, args.out)
    run_cmd.print_table(sc, doc)
    print(f"\nmetrics: {args.out}/{sc.name}/metrics.json")
    return 0


def add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario YAML: every variant, a table, metrics.json")
    p.add_argument("scenario", help="scenario file (scenarios/*.yaml)")
    p.add_argument("--out", default="logs", help="output folder (default logs/)")
    p.set_defaults(func=_run)


REGISTRY: list = [add_design_gains, add_run]
