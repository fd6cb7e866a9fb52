"""A full ``tdo-mj run`` of a shipped arm scenario with both recordings (Rerun + MCAP)
against the same run with recordings off, in one process, alternating, best of N.
Prints the ratio and the bytes written per simulated second (summed over variants) and
ends with one JSON line. Run: ``python benchmarks/bench_recordings.py [SCENARIO]``.

Aim (issue 5): the recordings cost less than the simulation itself (ratio < 2).
"""

import json
import sys
import tempfile
import time
from pathlib import Path

from tdo_mj.apps import service

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "scenarios" / "flexarm-ioltdc-error30.yaml"  # two variants run all 3 s


def measure(path: Path, repeats: int = 3) -> dict:
    best = {True: float("inf"), False: float("inf")}
    nbytes = sim_s = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            for rec in (False, True):
                out = Path(tmp) / f"{int(rec)}-{i}"
                t0 = time.perf_counter()
                sc, traces, _ = service.run_scenario(path, out, progress=False, rrd=rec,
                                                     mcap=rec)
                best[rec] = min(best[rec], time.perf_counter() - t0)
                if rec:
                    files = [f for f in (out / sc.name).iterdir() if f.suffix in
                             (".rrd", ".mcap")]
                    nbytes = sum(f.stat().st_size for f in files)
                    sim_s = sum(tr.n_written * sc.L for tr in traces.values())
    return {"with_s": best[True], "without_s": best[False], "ratio": best[True] / best[False],
            "bytes": nbytes, "sim_s": sim_s, "bytes_per_sim_s": nbytes / sim_s}


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    r = measure(path)
    print(f"{path.name}: {r['sim_s']:.2f} simulated s over its variants")
    print(f"  run without recordings {r['without_s']:.3f} s, with .rrd + .mcap "
          f"{r['with_s']:.3f} s → ratio {r['ratio']:.2f} (aim < 2)")
    print(f"  {r['bytes'] / 1e6:.2f} MB written, {r['bytes_per_sim_s'] / 1e3:.0f} kB per "
          f"simulated second")
    print(json.dumps({"ratio": round(r["ratio"], 3),
                      "bytes_per_sim_s": round(r["bytes_per_sim_s"])}))


if __name__ == "__main__":
    main()
