"""Subcommands beyond ``check-model``: each ``add_*`` registers its parser."""

import argparse
import json
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tdo_mj import text
from tdo_mj.errors import UserError

if TYPE_CHECKING:
    from tdo_mj.scenario import Scenario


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
        print("  achieved poles: " + ", ".join(D.format_pole(p) for p in s.poles))
        print(f"  steady-state factor sqrt(1 + K1² + … + K_(n-1)²)/|K_n| = {s.steady_factor:.6g}")
    return 0


def add_design_gains(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design-gains", help="TDO gains (α, K) from n + 1 desired error poles")
    from tdo_mj.models import ROBOTS

    need = ", ".join(f"{r.order + 1} for the {name} (n = {r.order})" for name, r in ROBOTS.items())
    p.add_argument("--poles", nargs="+", required=True, metavar="P",
                   help=f"the n + 1 desired error poles of one output, complex as a+bj in "
                        f"conjugate pairs: {need}")
    p.add_argument("--L", type=float, required=True, help="sample time, s")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.set_defaults(func=_design_gains)


def _run(args: argparse.Namespace) -> int:
    from tdo_mj import service
    from tdo_mj.schema import num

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
    p.add_argument("--out", default="logs", help="output folder (default logs/)")
    p.add_argument("--no-rrd", action="store_true", help="do not write the Rerun recording")
    p.add_argument("--no-mcap", action="store_true", help="do not write the MCAP files")
    p.add_argument("--pose-rate", type=float, default=50.0, metavar="HZ",
                   help="rate of the 3D robot poses in the recordings (default 50; 0: none)")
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


def _diff(args: argparse.Namespace) -> int:
    from tdo_mj.record import diff, load

    if not (args.rtol >= 0 and args.atol >= 0) or not np.isfinite([args.rtol, args.atol]).all():
        raise UserError(f"--rtol/--atol: must be finite and ≥ 0, got {args.rtol:g}, "
                        f"{args.atol:g}")
    a, b = load(args.a), load(args.b)
    diffs = diff(a, b, args.rtol, args.atol, args.signals)
    if not diffs:
        n = sum(t.n_written for t in b.values())
        print(f"equal within rtol={args.rtol:g}, atol={args.atol:g}: {len(b)} variant(s), "
              f"{n} ticks")
        return 0
    for d in diffs[: args.max]:
        print(d)
    if len(diffs) > args.max:
        print(f"… {len(diffs) - args.max} more differences")
    return 1


def add_diff(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("diff", help="compare two recordings: 0 equal, 1 differ, 2 unreadable")
    p.add_argument("a", help="actual: .mcap, .rrd or a run folder")
    p.add_argument("b", help="expected: .mcap, .rrd or a run folder")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance (default 0)")
    p.add_argument("--atol", type=float, default=0.0, help="absolute tolerance (default 0)")
    p.add_argument("--signals", nargs="+", metavar="S",
                   help="signals to compare: groups (z_hat, u, …) or group[column]")
    p.add_argument("--max", type=int, default=20, help="differences to print (default 20)")
    p.set_defaults(func=_diff)


def _view(args: argparse.Namespace) -> int:
    import os
    import subprocess
    import sys

    from tdo_mj.viewer import rerun_exe

    files = _recordings(args.path)
    cmd = rerun_exe() + [str(f) for f in files]
    if args.screenshot:
        return _view_screenshot(files, args.screenshot, args.port)
    if args.web:
        return _view_web(files, args.host, args.port)
    headless = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or
                                                         os.environ.get("WAYLAND_DISPLAY"))
    if args.print or headless:
        if headless and not args.print:
            print("no display here: `tdo-mj view --web` serves it to a browser; or, on a "
                  "machine with a display, run:")
        print(" ".join(cmd))
        return 0
    return subprocess.call(cmd)


def _recordings(path: str) -> list:
    """out: the recordings a view path names (a file, or a run folder's .rrd); UserError for
    a .mcap (Rerun draws none of its channels: README, Recordings)."""
    from pathlib import Path

    from tdo_mj.record.diff import recording_format

    p = Path(path)
    files = sorted(p.glob("*.rrd")) or sorted(p.glob("*.mcap")) if p.is_dir() else [p]
    if not files or not all(f.is_file() for f in files):
        raise UserError(f"{p}: no such recording")
    for f in files:
        if recording_format(f) == "mcap":  # UserError when it is not a recording
            rrd = sorted(f.parent.glob("*.rrd"))
            raise UserError(f"{f}: Rerun shows a .mcap's channels but draws none of them; view "
                            f"the run's .rrd{f' ({rrd[0]})' if rrd else ''} (the .mcap is for "
                            "Foxglove and tdo-mj diff)")
    return files


def _view_web(files: list, host: str, port: int) -> int:
    import os
    import signal
    import sys
    import time

    from tdo_mj.viewer import WebViewer

    def stop(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)  # a kill stops the servers too
    signal.signal(signal.SIGHUP, stop)  # and so does closing the terminal
    with WebViewer(files, host, port) as w:
        a, b = w.ports
        where = ("from any machine that reaches this one" if host in ("0.0.0.0", "::") else
                 f"from another machine: ssh -L {a}:localhost:{a} -L {b}:localhost:{b} "
                 "and the same URL, or --host 0.0.0.0")
        try:  # a signal landing in the print (after its text went out) stops cleanly too
            print(f"Rerun's web viewer, serving {len(files)} recording(s):\n  {w.url}\n"
                  f"open it in a browser ({where}); Ctrl-C stops", flush=True)
            while w.proc.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            try:
                print("stopped", flush=True)
            except OSError:  # the terminal is gone (SIGHUP)
                sys.stdout = open(os.devnull, "w")
            return 0
    raise UserError(f"rerun --serve-web stopped (exit {w.proc.returncode})")


def _view_screenshot(files: list, png: str, port: int) -> int:
    import sys
    from pathlib import Path

    from tdo_mj import atomic
    from tdo_mj.viewer import WebViewer, capture, chromium, settled

    out = Path(png)
    if out.suffix.lower() != ".png":
        raise UserError(f"--screenshot: expected a .png path in an existing folder, got {png}")
    atomic.check_destination(out, "file", "--screenshot")  # before the minute of capture
    chromium()  # UserError now, before anything is served
    with WebViewer(files, "127.0.0.1", port) as w:
        shot, seen = capture(w)
    if not settled(seen):
        print("note: the viewer had not settled within the wait; the screenshot may show it "
              "still loading", file=sys.stderr)
    atomic.write_bytes(out, shot, "--screenshot")
    print(f"wrote {out}")
    return 0


def add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="open a recording in the Rerun viewer (--web: in a browser)")
    p.add_argument("path", help=".rrd or a run folder (logs/<name>); a .mcap is for Foxglove")
    p.add_argument("--print", action="store_true", help="print the viewer command only")
    p.add_argument("--web", action="store_true",
                   help="serve it to Rerun's web viewer and print the URL (no display needed)")
    p.add_argument("--host", default="127.0.0.1",
                   help="--web: the address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=0,
                   help="--web: the web viewer's port (default: a free one)")
    p.add_argument("--screenshot", metavar="PNG",
                   help="load it in headless Chromium (the system's), save what the web "
                        "viewer shows once it settled, exit")
    p.set_defaults(func=_view)


def _golden(args: argparse.Namespace) -> int:
    from tdo_mj import service

    if args.decimate < 1:
        raise UserError(f"--decimate: must be ≥ 1 (keep every N-th tick), got {args.decimate}")
    if args.workers < 1:
        raise UserError(f"--workers: must be ≥ 1, got {args.workers}")
    t0 = time.perf_counter()
    for sc, doc, tol in service.golden(args.scenarios, args.out, args.decimate,
                                       not args.no_tolerance, args.workers):
        print(f"{args.out}/{sc.name}/: " + ", ".join(
            f"{v} ({m['status']}{_horizon(tol, v)})" for v, m in doc["variants"].items()),
            flush=True)
    print(f"{len(args.scenarios)} scenario(s) in {time.perf_counter() - t0:.0f} s")
    return 0


def _horizon(tol: dict | None, v: str) -> str:
    """out: ', comparable to 1.2 s' when the variant's tolerance horizon ends early."""
    if tol is None:
        return ""
    e = tol["variants"][v]
    return "" if e["horizon_reason"] == "end" else f", comparable to {e['horizon_s']:.3g} s"


def add_golden(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("golden", help="write decimated MCAP golden traces for regression tests")
    p.add_argument("scenarios", nargs="+", help="scenario files")
    p.add_argument("--out", default="logs/golden",
                   help="folder (default logs/golden; the regression set is --out tests/golden)")
    p.add_argument("--decimate", type=int, default=10, help="keep every N-th tick (default 10)")
    p.add_argument("--no-tolerance", action="store_true",
                   help="skip tolerance.json (the perturbed reruns that measure round-off)")
    p.add_argument("--workers", type=int, default=2,
                   help="processes for the perturbed reruns (default 2)")
    p.set_defaults(func=_golden)


def _analyze(args: argparse.Namespace) -> int:
    from tdo_mj import noise, service

    if args.rates:
        return _analyze_rates(args)
    sc, res, cannot = service.analyze_each(args.scenario)
    floors = noise.floors(sc, res)  # docs/theory.md §16
    if args.json:
        tgt = [r for r in res if r.point == "target"]
        print(json.dumps({"scenario": sc.name,
                          "results": [{**r.as_json(), "noise_floor": f.as_json()}
                                      for r, f in zip(res, floors, strict=True)],
                          "prediction": {**{r.variant: r.verdict for r in tgt},
                                         **dict.fromkeys(cannot, CANNOT)},
                          "counts": {w: sum(r.verdict == w for r in tgt) for w in
                                     ("stable", "unstable", "undecided", "no rest point")},
                          "cannot_linearise": cannot}))
        return 0
    print(f"{sc.name}: {sc.controller.kind.upper()}, {sc.plant.backend} backend, "
          f"L = {1e3 * sc.L:g} ms;"
          f" sampled loop linearised at rest (sensor taken exact: no quantisation, noise or"
          f" delay)")
    print(f"{'variant':<12}{'point':<8}{'output y':<22}{'radius ρ, certified range':<36}"
          f"{'verdict':<15}{'lives in':<18}largest eigenvalues")
    for r, fl in zip(res, floors, strict=True):
        ev = ", ".join(_eig(e) for e in _conj_once(r.eigenvalues)[:3]) if r.rest else "—"
        y = "[" + ", ".join(f"{v:.4g}" for v in r.y) + "]"
        flag = "" if r.rest else f"  (residual {r.residual:.1e})"
        home = f"{r.lives_in[0]} {r.lives_in[1]:.2f}" if r.lives_in and r.rest else "—"
        print(f"{r.variant:<12}{r.point:<8}{y:<22}{_rho(r):<36}{r.verdict:<15}{home:<18}"
              f"{ev}{flag}")
        print(f"{'':<12}{fl.line()}")
    for v, why in cannot.items():
        print(f"{v:<12}{'—':<8}{'—':<22}{'—':<36}{CANNOT}: {why}")
    print("\nρ in [a, b]: the true radius lies there for every Jacobian within the estimated "
          "entrywise error (Gershgorin disks about the eigenvectors, §14.7); where the "
          "eigenvectors give none, ρ ± δ: δ = max_i(|λ_i| + κ_i ε) − ρ, first order in the "
          "error ε (balanced). Verdict: certified stable / unstable when [a, b] lies on one "
          "side of 1 or the distance d = min over |z| = 1 of σ_min(zI − J) exceeds ε, else "
          "undecided (docs/theory.md §14)")
    print("lives in: the block of the loop state (plant, observer, controller, u(k-1)) with "
          "the largest share of the dominant mode's participation factors (docs/theory.md "
          "§11.3)")
    print("noise floor: the stationary RMS of the torque and of the tracking error about "
          "the rest point that the sensor's quantisation (Δ²/12) and noise (σ²) cause in the "
          "linearised loop, white, by the discrete Lyapunov equation; only for a certified "
          "stable loop. Quantisation is white only where the signal crosses many quanta "
          "(the loop moving, or σ ≳ Δ): at rest without noise the loop can sit inside one "
          "quantum and the floor is 0 (docs/theory.md §16)")
    print(f"\nprediction (at the target, where the loop settles): "
          f"{_prediction([r for r in res if r.point == 'target'])}"
          + (f"; {CANNOT}: {', '.join(cannot)}" if cannot else ""))
    return 0


CANNOT = "cannot linearise"  # the verdict of a variant whose parts expose no state


def _rho(r) -> str:
    """out: ``ρ = 0.97413 in [0.97412, 0.97414]`` (the certified enclosure), else
    ``ρ = 0.97413 ± 0.008`` (first order); ``—`` without a rest point."""
    if r.radius is None:
        return "—"
    c = r.certificate
    if c is not None and math.isfinite(c.radius_upper):
        hi = f"{c.radius_upper:.5f}" if c.radius_upper < 10 else f"{c.radius_upper:.3g}"
        return f"ρ = {r.radius:.5f} in [{c.radius_lower:.5f}, {hi}]"
    e = r.radius_error
    err = "" if e is None else (" ± ∞" if not math.isfinite(e) else f" ± {e:.2g}")
    return f"ρ = {r.radius:.5f}{err}"


def _prediction(res: list) -> str:
    """out: the decided verdicts, then how many are undecided or have no rest point."""
    decided = ", ".join(f"{r.variant} {r.verdict}" for r in res if r.decided) or "none"
    n_und = sum(r.verdict == "undecided" for r in res)
    n_no = sum(not r.rest for r in res)
    more = [f"{n} {w}" for n, w in ((n_und, "undecided"), (n_no, "without a rest point")) if n]
    names = [r.variant for r in res if not r.decided]
    return decided + (f"; {', '.join(more)} ({', '.join(names)})" if more else "")


def _conj_once(ev):
    out = []
    for e in ev:
        if e.imag < 0 and any(abs(o - e.conjugate()) < 1e-12 for o in out):
            continue
        out.append(e)
    return out


def _eig(e: complex) -> str:
    return f"{e.real:.5f}" if abs(e.imag) < 1e-12 else f"{e.real:.5f}±{abs(e.imag):.5f}j"


def _analyze_rates(args: argparse.Namespace) -> int:
    from tdo_mj import service
    from tdo_mj.scenario import ControlSection
    from tdo_mj.schema import field_value

    for r in args.rates:  # each rate as control.rate takes it
        field_value(ControlSection, "rate", r, "--rates")
    sc, by_rate, cannot = service.analyze_rates(args.scenario, args.rates)
    worst = {r: _worst(res) for r, res in by_rate.items()}
    # ρ tends to 1 as L → 0 for any loop: ln ρ / L (1/s, the slowest mode's rate) compares
    rate = {r: {v: (None if x is None else math.log(x[0]) * r) for v, x in w.items()}
            for r, w in worst.items()}
    if args.json:
        print(json.dumps({"scenario": sc.name,
                          "radius": {f"{r:g}": {v: x and x[0] for v, x in w.items()}
                                     for r, w in worst.items()},
                          "verdict": {f"{r:g}": {v: x[1] if x else "no rest point"
                                                 for v, x in w.items()}
                                      for r, w in worst.items()},
                          "rate_per_s": {f"{r:g}": w for r, w in rate.items()},
                          "cannot_linearise": cannot}))
        return 0
    print(f"{sc.name}: worst spectral radius ρ of the linearised loop (start, target), its "
          f"verdict and ln ρ / L in 1/s (> 0: unstable) against the control rate; printed "
          f"gains kept, pole-designed gains designed for each period (docs/theory.md §14)")
    print(f"{'variant':<12}" + "".join(f"{f'{r:g} Hz':>32}" for r in by_rate))
    for v in (x.name for x in sc.variants):
        if v in cannot:
            print(f"{v:<12}{CANNOT}: {cannot[v]}")
            continue
        print(f"{v:<12}" + "".join(f"{_rate_cell(worst[r][v], rate[r][v]):>32}"
                                   for r in by_rate))
    return 0


def _worst(res: list) -> dict:
    """out: {variant: (the largest radius over its points, that point's verdict), or None
    when no point has a rest point}."""
    out: dict = {}
    for x in res:
        out.setdefault(x.variant, None)
        if x.radius is not None and (out[x.variant] is None or x.radius > out[x.variant][0]):
            out[x.variant] = (x.radius, x.verdict)
    return out


def _rate_cell(w: tuple | None, rate: float | None) -> str:
    if w is None:
        return "no rest point"
    return f"{w[0]:.5f} ({rate:+.3g}) {w[1]}"


def add_analyze(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyze", help="linearise each variant's sampled loop: eigenvalues, "
                                       "predicted stability")
    p.add_argument("scenario", help="scenario file")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.add_argument("--rates", nargs="+", type=float, metavar="HZ",
                   help="the worst radius of each variant at each of these control rates "
                        "(e.g. 1000 2000 5000 10000)")
    p.set_defaults(func=_analyze)


def _tune(args: argparse.Namespace) -> int:
    import sys

    from tdo_mj import service
    from tdo_mj import tune as T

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
    import time

    from tdo_mj.schema import num
    from tdo_mj.tune import goals

    if args.variant and len(args.variant) > 1:
        raise UserError("--variant: --goals designs one variant (its tracking poles with it)")
    num(args.generations, "--generations", lo=1, hi=1000, integer=True)
    num(args.population, "--population", lo=1, hi=1000, integer=True)
    num(args.margin, "--margin", lo=0, hi=0.5)
    if args.out:
        from tdo_mj.tune import check_out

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
    p.add_argument("--budget", type=int, default=800, metavar="N",
                   help="at most N linearisations (default 800)")
    p.add_argument("--poses", nargs="+", default=["start", "path", "target"],
                   metavar="WHERE", help="the operating points the worst case is taken over: "
                   "start, path (three poses along the reference), target (default: all)")
    p.add_argument("--model-scales", type=float, nargs="+", default=[0.7, 1.0, 1.3],
                   metavar="M", help="controller model scales the worst case is taken over "
                                     "(default 0.7 1.0 1.3)")
    p.add_argument("--keep-poles", action="store_true",
                   help="keep the controller's tracking poles as given (tune the observer only)")
    p.add_argument("--verify", type=int, default=3, metavar="K",
                   help="simulate the K best candidates (default 3)")
    g = p.add_argument_group(
        "design with goals (--goals; docs/theory.md §17.4)",
        "search tracking poles and observer jointly (log coordinates, any clustering) by "
        "differential evolution for a loop that works on the hardware: hard goals works, "
        "torque + 3 × noise floor within the limit, certified radius below 1 − margin; the "
        "front of tracking error vs chatter vs radius; exit 1 when no design meets every goal")
    g.add_argument("--goals", action="store_true", help="design with goals")
    g.add_argument("--seed", type=int, default=0, help="the search's random seed (default 0)")
    g.add_argument("--generations", type=int, default=12, help="default 12")
    g.add_argument("--population", type=int, default=12,
                   help="members per generation, per search coordinate (default 12)")
    g.add_argument("--margin", type=float, default=0.0,
                   help="the certified radius must stay below 1 − margin (default 0)")
    g.add_argument("--figure", metavar="FILE.png", help="write the front's figure")
    g.add_argument("--search-duration", type=float, default=None, metavar="S",
                   help="simulate S seconds per design while searching (default: the "
                        "scenario's duration); the front is run again for the full duration "
                        "and judged on that")
    add_hardware_options(g)
    p.set_defaults(func=_tune)


def _report(args: argparse.Namespace) -> int:
    import importlib.util
    import sys
    from pathlib import Path

    if importlib.util.find_spec("matplotlib") is None:
        raise UserError("report: plotting needs the report extra: pip install 'tdo-mj[report]'")
    if not 0 < args.duration_scale <= 1:
        raise UserError(f"--duration-scale: must be in (0, 1], got {args.duration_scale:g}")
    from tdo_mj import service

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
    p.add_argument("--out", default="docs/reproduction", help="folder (default docs/reproduction)")
    p.add_argument("--duration-scale", type=float, default=1.0, metavar="F",
                   help="run each scenario for F × its duration (default 1; less for a quick look)")
    p.add_argument("--grid", type=float, nargs="+", metavar="S",
                   help="pole scales of the stability-region map (default 0.25 … 4)")
    p.set_defaults(func=_report)


def _sweep(args: argparse.Namespace) -> int:
    from tdo_mj import service

    res = service.run_sweep(args.file, args.out, args.executor, args.address, args.fresh,
                            args.threads, large=args.large)
    print_summary(res)
    return 0


def add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="grid / Monte Carlo sweep over a scenario, batched "
                                     "(sweep.parquet, summary, heat maps)")
    p.add_argument("file", help="sweep file (sweeps/*.yaml) or a scenario with a sweep section")
    p.add_argument("--out", default="logs", help="output folder (default logs/)")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local (default): batches in this process; ray: shards on a cluster")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start one)")
    p.add_argument("--fresh", action="store_true", help="ignore rows of an earlier run")
    p.add_argument("--threads", type=int, default=0,
                   help="MuJoCo batch threads (default 0: all CPUs)")
    p.add_argument("--large", action="store_true",
                   help="run a sweep of more than 1e4 members or 1e8 physics steps")
    p.set_defaults(func=_sweep)


def _compare(args: argparse.Namespace) -> int:
    import sys

    from tdo_mj import service

    res = service.compare(args.out, args.quick, args.duration_scale, args.robots, args.kinds,
                          progress=lambda s: print(f"  {s}", file=sys.stderr))
    print_compare(res["doc"])
    for note in res["notes"]:
        print(f"\n{note}")
    print(f"\nwrote {res['folder']}/: " + ", ".join(Path(f).name for f in res["files"]))
    return 0


def add_compare(sub: argparse._SubParsersAction) -> None:
    from tdo_mj.compare import PROTOCOL

    p = sub.add_parser("compare", help="every estimator tuned and compared by one protocol: "
                                       "open loop, closed loop, cost (COMPARE.md)")
    p.add_argument("--out", default="logs/compare", help="folder (default logs/compare)")
    p.add_argument("--quick", action="store_true",
                   help="a small grid (2 resolutions × 2 noises, 1 seed, coarse tuning, "
                        "durations × 0.25): minutes, not the full protocol")
    p.add_argument("--duration-scale", type=float, default=None, metavar="F",
                   help="run each trajectory and case for F × its duration (default 1, "
                        "0.25 with --quick)")
    p.add_argument("--robots", nargs="+", metavar="R",
                   help="robots of the paper cases: flexarm scara flexjoint (default: all)")
    p.add_argument("--kinds", nargs="+", metavar="K",
                   help="observer kinds to compare (default: every registered one)")
    p.add_argument_group("protocol", description=PROTOCOL)
    p.set_defaults(func=_compare)


REGISTRY: list = [add_design_gains, add_run, add_diff, add_view, add_golden, add_analyze,
                  add_tune, add_report, add_sweep, add_compare]


def print_table(sc: "Scenario", doc: dict) -> None:
    """in: a scenario and its metrics document.  Prints one row per variant: whether it
    works (docs/theory.md §17) or what it does instead, tracking, estimation, torque."""
    outs = sc.robot.outputs
    r = sc.robot  # the first derivative of each output: its velocity estimate
    zn = [r.z_names[o + 1] for o, n in zip(np.cumsum((0, *r.degrees[:-1])), r.degrees,
                                           strict=True) if n > 1]
    hdr = f"{'variant':<14}{'verdict':<30}" + "".join(
        f"{o + ' rms':>11}{'ovs %':>9}" for o in outs) + "".join(
        f"{'e(' + z + ')':>10}" for z in zn) + f"{'u settled':>20}{'sat %':>7}{'chat. %':>9}"
    hw = f", hardware {sc.hardware}" if sc.hardware else ""
    lim = sc.control.torque_limit
    print(f"\n{sc.name}: {sc.controller.kind}, {sc.plant.backend} backend, {sc.duration:g} s, "
          f"seed {sc.seed}{hw}; torque limit "
          f"{'/'.join(f'{x:g}' for x in lim) + ' N m' if lim else 'none'}")
    print(hdr)
    for name, m in doc["variants"].items():
        row = f"{name:<14}{verdict_word(m):<30}"
        for o in outs:
            t = m["tracking"][o]
            row += f"{_cell(t['rms']):>11}{_cell(t.get('overshoot_pct')):>9}"
        for z in zn:
            row += f"{_cell(m['estimation_rms'][z]):>10}"
        tq = m["torque"]
        row += f"{'/'.join(_cell(u).strip() for u in tq['settled'] or [None]):>20}"
        row += f"{100 * max(tq['saturated_settled'], default=0):>7.3g}"
        ch = [c for c in m["works"]["chatter_share"] if c is not None]
        row += f"{_cell(100 * max(ch) if ch and not m['diverged'] else None):>9}"
        print(row)
    for name, m in doc["variants"].items():  # why each stopped variant stopped
        if m.get("reason"):
            print(f"  {name}: {m['status']}: {m['reason']}")
    print(f"  verdict: {WORKS_LEGEND}")


WORKS_LEGEND = ("works = completes, worst output's RMS error ≤ 16 % of the step (or 1.25 × "
                "the true states') and ≤ 2 % over the last quarter, no tick at the limit and "
                "chatter ≤ 5 % of it there (docs/theory.md §17); sat % and chatter over the "
                "last quarter, chatter as a share of the limit (or the MJCF's nominal torque)")


def verdict_word(m: dict) -> str:
    """out: a variant's verdict in one cell: ``works``, ``diverged@0.090s``, or its problems
    (``no track+saturates``)."""
    w = m["works"]
    if w["works"]:
        return "works"
    if m["diverged"]:
        return f"diverged@{m['diverged_at']:.3f}s"
    short_ = {"does not track": "no track", "over the motor": "over motor"}
    return "+".join(short_.get(p, p) for p in w["problems"])


def _cell(v: float | None) -> str:
    """out: a console table's number (3 significant digits, "-" for none)."""
    return text.cell(v, missing="-")


def print_compare(doc: dict) -> None:
    """in: compare.json's document.  Prints per robot each estimator's tuned value, its
    open-loop score at the shipped sensor and the closed-loop cases in which its loop works
    (docs/theory.md §17)."""
    from tdo_mj.compare import document

    for r, rows in document.summary(doc).items():
        print(f"\n{r} ({doc['robots'][r]['scenario']}): open-loop score = mean log(RMS error "
              f"/ RMS truth), lower is better")
        print(f"{'estimator':<20}{'tuned value':>14}{'open-loop score':>17}"
              f"{'loop works':>16}")
        for x in rows:
            print(f"{x['label']:<20}{_cell(x['value']):>14}{_cell(x['score']):>17}"
                  f"{document.of_cases(x['works'], x['cases']):>16}")
        for lb, e in doc["robots"][r]["estimators"].items():
            if e["entry"] is None:
                print(f"{lb:<20}  skipped: {e['skipped']}")


def print_summary(res: dict) -> None:
    """in: :func:`tdo_mj.service.run_sweep`'s result.  Prints the run count, how many runs
    work (docs/theory.md §17; saying so when none does) and the metric, in its unit, by
    axis level, beside the true-state variant's."""
    from tdo_mj.sweep import output as sweep_output
    from tdo_mj.sweep.columns import unit
    from tdo_mj.sweep.run import true_states

    sw, rows = res["sweep"], res["rows"]
    div = sum(bool(r["diverged"]) for r in rows)
    works = sum(bool(r.get("works")) for r in rows)
    print(f"{sw.name}: {len(sw.members)} members × {len(rows) // max(len(sw.members), 1)} "
          f"variant(s) = {len(rows)} runs, {div} diverged, {works} work"
          + (f" ({res['resumed']} resumed)" if res["resumed"] else ""))
    if not works:
        print("no run works: none completes, tracks (worst output's RMS ≤ 16 % of the step, "
              "2 % over the last quarter) and stays off the limit without chatter "
              "(docs/theory.md §17)")
    m, base = sw.metric, true_states(sw)
    for a in sw.axes:
        print(f"\n{m}{f' ({unit(m)})' if unit(m) else ''} by {a.path} (median over the runs "
              f"that completed, as in the heat maps; diverged/total; runs that work):")
        summ = sweep_output.summary(rows, [a.path])[a.path]
        for var, levels in summ.items():
            cells = []
            for lv, s in levels.items():
                v = s.get(m)
                cells.append(f"{lv}: {'—' if v is None else format(v['median'], '.3g')} "
                             f"({s['diverged']}/{s['n']} diverged, {s['works']} work)")
            tag = " (true states)" if var == base else ""
            print(f"  {var + tag:<10} " + "   ".join(cells))
    for note in res.get("notes", ()):
        print(f"\n{note}")
    print(f"\nwrote {res['folder']}/: " + ", ".join(str(Path(f).name) for f in res["files"]))
