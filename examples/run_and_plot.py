"""Run a scenario from Python and plot one output's true vs desired trace into a PNG.

    python examples/run_and_plot.py [PNG] [--scenario YAML] [--output I]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from tdo_mj.core import runner, scenario

HERE = Path(__file__).resolve().parent
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("png", nargs="?", default=str(HERE.parent / "logs" / "trace.png"),
                help="the PNG to write (default logs/trace.png)")
ap.add_argument("--scenario", default=str(HERE / "scara-plugins.yaml"))
ap.add_argument("--output", type=int, default=0, help="which output (0-based)")
args = ap.parse_args()

sc = scenario.load(args.scenario)
traces = runner.run(sc)  # {variant: Trace}, every signal sampled at the control rate
i, name = args.output, sc.robot.outputs[args.output]
fig, ax = plt.subplots(figsize=(7, 4))
first = next(iter(traces.values()))
ax.plot(first.t, first.y_d[:, i, 0], "k--", label="desired")
for v, tr in traces.items():
    n = tr.n_written  # fewer than N if the variant diverged
    ax.plot(tr.t[:n], tr.y_true[:n, i], label=v + (" (diverged)" if tr.diverged else ""))
ax.set(xlabel="t [s]", ylabel=f"{name} [rad]", title=f"{sc.name}: {name}")
ax.legend()
fig.tight_layout()
fig.savefig(args.png, dpi=100)
print(f"wrote {args.png}")
