"""``tdo-mj report``, ``tdo-mj sweep`` and ``tdo-mj compare``."""

import argparse
from pathlib import Path

from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError
from tdo_mj.cli.commands.tables import print_compare, print_summary


def _report(args: argparse.Namespace) -> int:
    import importlib.util
    import sys
    from pathlib import Path

    if importlib.util.find_spec("matplotlib") is None:
        raise UserError("report: plotting needs the report extra: pip install 'tdo-mj[report]'")
    if not 0 < args.duration_scale <= 1:
        raise UserError(f"--duration-scale: must be in (0, 1], got {args.duration_scale:g}")
    from tdo_mj.apps import service

    if args.grid is not None and any(not g > 0 for g in args.grid):
        raise UserError("--grid: scales must be > 0")
    res = service.report(Path(args.out), args.duration_scale, args.grid,
                         progress=lambda s: print(f"  {s}", file=sys.stderr))
    tuned = {v.claim: v.verdict for v in res.get("tuned_verdicts") or []}
    for v in res["verdicts"]:
        print(f"claim {v.claim}: {v.verdict} with the printed gains"
              + (f"; {tuned[v.claim]} with tuned gains" if v.claim in tuned else ""))
    print(f"wrote {res['report']} and {len(res['figures'])} figures")
    return 0


def add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="reproduce the paper: run its cases, figures, REPORT.md "
                                      "with a verdict per claim")
    p.add_argument("--out", default=D.REPORT_OUT, help=f"folder (default {D.REPORT_OUT})")
    p.add_argument("--duration-scale", type=float, default=D.DURATION_SCALE, metavar="F",
                   help="run each scenario for F × its duration "
                        f"(default {D.DURATION_SCALE:g}; less for a quick look)")
    p.add_argument("--grid", type=float, nargs="+", metavar="S",
                   help="pole scales of the stability-region map (default 0.25 … 4)")
    p.set_defaults(func=_report)


def _sweep(args: argparse.Namespace) -> int:
    from tdo_mj.apps import service

    res = service.run_sweep(args.file, args.out, args.executor, args.address, args.fresh,
                            args.threads, large=args.large)
    print_summary(res)
    return 0


def add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="grid / Monte Carlo sweep over a scenario, batched "
                                     "(sweep.parquet, summary, heat maps)")
    p.add_argument("file", help="sweep file (sweeps/*.yaml) or a scenario with a sweep section")
    p.add_argument("--out", default=D.OUT, help=f"output folder (default {D.OUT}/)")
    p.add_argument("--executor", choices=("local", "ray"), default=D.EXECUTOR,
                   help="local (default): batches in this process; ray: shards on a cluster")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start one)")
    p.add_argument("--fresh", action="store_true", help="ignore rows of an earlier run")
    p.add_argument("--threads", type=int, default=D.THREADS,
                   help="MuJoCo batch threads (default 0: all CPUs)")
    p.add_argument("--large", action="store_true",
                   help="run a sweep of more than 1e4 members or 1e8 physics steps")
    p.set_defaults(func=_sweep)


def _compare(args: argparse.Namespace) -> int:
    import sys

    from tdo_mj.apps import service

    res = service.compare(args.out, args.quick, args.duration_scale, args.robots, args.kinds,
                          progress=lambda s: print(f"  {s}", file=sys.stderr))
    print_compare(res["doc"])
    for note in res["notes"]:
        print(f"\n{note}")
    print(f"\nwrote {res['folder']}/: " + ", ".join(Path(f).name for f in res["files"]))
    return 0


def add_compare(sub: argparse._SubParsersAction) -> None:
    from tdo_mj.apps.compare import PROTOCOL

    p = sub.add_parser("compare", help="every estimator tuned and compared by one protocol: "
                                       "open loop, closed loop, cost (COMPARE.md)")
    p.add_argument("--out", default=D.COMPARE_OUT, help=f"folder (default {D.COMPARE_OUT})")
    p.add_argument("--quick", action="store_true",
                   help="a small grid (2 resolutions × 2 noises, 1 seed, coarse tuning, "
                        "durations × 0.25): minutes, not the full protocol")
    p.add_argument("--duration-scale", type=float, default=None, metavar="F",
                   help="run each trajectory and case for F × its duration (default 1, "
                        "0.25 with --quick)")
    p.add_argument("--robots", nargs="+", metavar="R",
                   help="robots of the paper cases (default: all of them)")
    p.add_argument("--kinds", nargs="+", metavar="K",
                   help="observer kinds to compare (default: every registered one)")
    p.add_argument_group("protocol", description=PROTOCOL)
    p.set_defaults(func=_compare)
