"""The recordings' commands: ``tdo-mj diff``, ``tdo-mj view`` (``--web``, ``--screenshot``) and
``tdo-mj golden``."""

import argparse
import time
from pathlib import Path

import numpy as np

from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError


def _diff(args: argparse.Namespace) -> int:
    from tdo_mj.core.record import diff, load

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

    from tdo_mj.apps.viewer import rerun_exe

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

    from tdo_mj.core.record.diff import recording_format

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

    from tdo_mj.apps.viewer import WebViewer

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

    from tdo_mj.apps.viewer import WebViewer, capture, chromium, settled
    from tdo_mj.base import atomic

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
    from tdo_mj.apps import service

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
    p.add_argument("--out", default=D.GOLDEN_OUT,
                   help=f"folder (default {D.GOLDEN_OUT}; the regression set is --out "
                        "tests/golden)")
    p.add_argument("--decimate", type=int, default=D.GOLDEN_DECIMATE,
                   help=f"keep every N-th tick (default {D.GOLDEN_DECIMATE})")
    p.add_argument("--no-tolerance", action="store_true",
                   help="skip tolerance.json (the perturbed reruns that measure round-off)")
    p.add_argument("--workers", type=int, default=D.GOLDEN_WORKERS,
                   help=f"processes for the perturbed reruns (default {D.GOLDEN_WORKERS})")
    p.set_defaults(func=_golden)
