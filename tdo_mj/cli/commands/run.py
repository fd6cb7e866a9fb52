"""``tdo-mj design-gains`` and ``tdo-mj run`` (with the ``--hardware`` / ``--start`` options
the other commands share)."""

import argparse
import json

from tdo_mj.base import defaults as D
from tdo_mj.cli.commands.tables import print_table


def _design_gains(args: argparse.Namespace) -> int:
    from tdo_mj.parts.observers import design as D

    poles = [D.parse_pole(p) for p in args.poles]
    sols = D.design(poles, args.L)
    if args.json:
        print(json.dumps({"L": args.L, "solutions": [s.as_json() for s in sols]}))
        return 0
    print(f"{len(sols)} admissible solution(s) for poles {' '.join(args.poles)}, L = {args.L:g} s")
    for i, s in enumerate(sols, 1):
        print(f"\nsolution {i}: alpha = {s.alpha:.10g}")
        print("  K = [" + ", ".join(f"{k:.10g}" for k in s.K) + "]")
        print("  achieved poles: " + ", ".join(D.format_pole(p) for p in s.poles))
        print(f"  steady-state factor sqrt(1 + K1² + … + K_(n-1)²)/|K_n| = {s.steady_factor:.6g}")
    return 0


def add_design_gains(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design-gains", help="TDO gains (α, K) from n + 1 desired error poles")
    from tdo_mj.parts.robots import ROBOTS

    need = ", ".join(f"{r.order + 1} for the {name} (n = {r.order})" for name, r in ROBOTS.items())
    p.add_argument("--poles", nargs="+", required=True, metavar="P",
                   help=f"the n + 1 desired error poles of one output, complex as a+bj in "
                        f"conjugate pairs: {need}")
    p.add_argument("--L", type=float, required=True, help="sample time, s")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.set_defaults(func=_design_gains)


def _run(args: argparse.Namespace) -> int:
    from tdo_mj.apps import service
    from tdo_mj.base.schema import num

    num(args.pose_rate, "--pose-rate", lo=0, hi=1e6)  # Hz, 0: none; at most control.rate's
    sc, _, doc = service.run_scenario(args.scenario, args.out, rrd=not args.no_rrd,
                                      mcap=not args.no_mcap, pose_rate=args.pose_rate,
                                      large=args.large, hardware=args.hardware,
                                      start=args.start)
    print_table(sc, doc)
    d = f"{args.out}/{sc.name}"
    if doc.get("replaced"):
        print(f"\nreplaced the earlier run in {d}/ ({doc['replaced']} files)")
    files = ["metrics.json"] + ([] if args.no_rrd else [f"{sc.name}.rrd"]) + (
        [] if args.no_mcap else [f"{v}.mcap" for v in doc["variants"]])
    print(f"\nwrote {d}/: {', '.join(files)}")
    if not args.no_rrd:
        print(f"view: tdo-mj view {d}/{sc.name}.rrd")
    return 0


def add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario YAML: every variant, a table, recordings")
    p.add_argument("scenario", help="scenario file (scenarios/*.yaml)")
    p.add_argument("--out", default=D.OUT, help=f"output folder (default {D.OUT}/)")
    p.add_argument("--no-rrd", action="store_true", help="do not write the Rerun recording")
    p.add_argument("--no-mcap", action="store_true", help="do not write the MCAP files")
    p.add_argument("--pose-rate", type=float, default=D.POSE_RATE, metavar="HZ",
                   help="rate of the 3D robot poses in the recordings "
                        f"(default {D.POSE_RATE:g}; 0: none)")
    p.add_argument("--large", action="store_true",
                   help="run a scenario of more than 1e8 physics steps (refused without it)")
    add_hardware_options(p)
    p.set_defaults(func=_run)


def add_hardware_options(p: argparse.ArgumentParser) -> None:
    """``--hardware`` and ``--start``: run a file on its robot as built, from another start."""
    p.add_argument("--hardware", metavar="NAME", default=None,
                   help="run on the robot's hardware profile NAME (motor: torque limits, "
                        "resolver and noise in place of the file's; docs/theory.md §17); "
                        "output named <name>-NAME")
    p.add_argument("--start", metavar="STATE", default=None,
                   help="start from the robot's named state (rest, paper …) in place of the "
                        "file's initial_state; output named <name>-from-STATE")
