"""``tdo-mj tune``: the radius search, or ``--goals`` (docs/theory.md §13, §17.4)."""

import argparse
import json
import time

from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError
from tdo_mj.cli.commands.run import add_hardware_options


def _tune(args: argparse.Namespace) -> int:
    import sys

    from tdo_mj.apps import service
    from tdo_mj.apps import tune as T

    if args.goals:
        return _tune_goals(args)
    names = args.variant or [None]
    kw = dict(budget=args.budget, model_scales=tuple(args.model_scales), verify=args.verify,
              out=args.out, progress=not args.json, poses=tuple(args.poses),
              keep_poles=args.keep_poles)
    if len(names) == 1:
        one = service.tune(args.scenario, names[0], **kw)
        doc = {"results": [one], "written": one["written"]}
    else:
        doc = service.tune_many(args.scenario, names, **kw)
    written = doc["written"] and str(doc["written"])
    if args.json:
        js = [T.as_json(r) for r in doc["results"]]
        print(json.dumps({**js[0], "written": written} if len(js) == 1 else
                         {"variants": js, "written": written}))
        return 0
    for res in doc["results"]:
        T.print_table(res)
        t = res["times"]
        print(f"\nsearch {t['search_s']:.1f} s, simulation {t['simulate_s']:.1f} s\n",
              file=sys.stderr)
    if written:
        print(f"wrote {written}")
    return 0


def _tune_goals(args: argparse.Namespace) -> int:
    """``tune --goals``: the goal-based design (docs/theory.md §17.4); exit 1 when no design
    meets every goal."""
    import shlex
    import sys

    from tdo_mj.apps.tune import goals
    from tdo_mj.base.schema import num

    if args.variant and len(args.variant) > 1:
        raise UserError("--variant: --goals designs one variant (its tracking poles with it)")
    num(args.generations, "--generations", lo=1, hi=1000, integer=True)
    num(args.population, "--population", lo=1, hi=1000, integer=True)
    num(args.margin, "--margin", lo=0, hi=0.5)
    if args.out:
        from tdo_mj.apps.tune import check_out

        check_out(args.out, args.scenario)
    t0 = time.perf_counter()
    st = goals.setup(args.scenario, (args.variant or [None])[0], args.hardware, args.start,
                     tuple(args.model_scales))
    if args.search_duration is not None:
        num(args.search_duration, "--search-duration", lo=0, lo_open=True, hi=1e6)
    def said(n: int) -> None:
        print(f"  {n} designs simulated", file=sys.stderr, flush=True)

    res = goals.design(st, args.seed, args.margin, args.population, args.generations,
                       search_duration=args.search_duration, on_generation=said)
    goals.print_front(res, st)
    if args.figure:
        goals.figure(res, args.figure)
        print(f"wrote {args.figure}")
    if args.out and res["chosen"] is not None:
        goals.write(res, st, args.scenario, args.out, "tdo-mj " + shlex.join(sys.argv[1:]))
        print(f"wrote {args.out}")
    t = res["times"]
    print(f"{time.perf_counter() - t0:.0f} s (search {t['search_s']:.0f} s on "
          f"{res['search_duration']:g} s runs, verification {t['verify_s']:.0f} s)",
          file=sys.stderr)
    return 0 if res["chosen"] is not None else 1


def add_tune(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="search an observer's parameter and the tracking poles "
                                    "for the smallest worst spectral radius; write the tuned "
                                    "scenario")
    p.add_argument("scenario", help="scenario file")
    p.add_argument("--variant", nargs="+", default=None, metavar="V",
                   help="the variant(s) to tune (default: the first whose observer has a tune "
                        "key); with several, the first is tuned with the tracking poles and "
                        "the others with the poles it chose kept")
    p.add_argument("--out", default=None, metavar="FILE.yaml", help="write the tuned scenario")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.add_argument("--budget", type=int, default=D.TUNE_BUDGET, metavar="N",
                   help=f"at most N linearisations (default {D.TUNE_BUDGET})")
    p.add_argument("--poses", nargs="+", default=list(D.TUNE_POSES),
                   metavar="WHERE", help="the operating points the worst case is taken over: "
                   "start, path (three poses along the reference), target (default: all)")
    p.add_argument("--model-scales", type=float, nargs="+", default=list(D.TUNE_MODEL_SCALES),
                   metavar="M", help="controller model scales the worst case is taken over "
                                     f"(default {' '.join(map(str, D.TUNE_MODEL_SCALES))})")
    p.add_argument("--keep-poles", action="store_true",
                   help="keep the controller's tracking poles as given (tune the observer only)")
    p.add_argument("--verify", type=int, default=D.TUNE_VERIFY, metavar="K",
                   help=f"simulate the K best candidates (default {D.TUNE_VERIFY})")
    g = p.add_argument_group(
        "design with goals (--goals; docs/theory.md §17.4)",
        "search tracking poles and observer jointly (log coordinates, any clustering) by "
        "differential evolution for a loop that works on the hardware: hard goals works, "
        "torque + 3 × noise floor within the limit, certified radius below 1 − margin; the "
        "front of tracking error vs chatter vs radius; exit 1 when no design meets every goal")
    g.add_argument("--goals", action="store_true", help="design with goals")
    g.add_argument("--seed", type=int, default=D.GOALS_SEED,
                   help=f"the search's random seed (default {D.GOALS_SEED})")
    g.add_argument("--generations", type=int, default=D.GOALS_GENERATIONS,
                   help=f"default {D.GOALS_GENERATIONS}")
    g.add_argument("--population", type=int, default=D.GOALS_POPULATION,
                   help="members per generation, per search coordinate "
                        f"(default {D.GOALS_POPULATION})")
    g.add_argument("--margin", type=float, default=D.GOALS_MARGIN,
                   help=f"the certified radius must stay below 1 − margin "
                        f"(default {D.GOALS_MARGIN:g})")
    g.add_argument("--figure", metavar="FILE.png", help="write the front's figure")
    g.add_argument("--search-duration", type=float, default=None, metavar="S",
                   help="simulate S seconds per design while searching (default: the "
                        "scenario's duration); the front is run again for the full duration "
                        "and judged on that")
    add_hardware_options(g)
    p.set_defaults(func=_tune)
