"""The comparison's figures (matplotlib, the ``report`` extra), drawn from compare.json's
document only: the tuning criterion against each tune value, the open-loop score across
the sensor grid, closed-loop tracking per case, and the cost per update."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tdo_mj.base.figure import save

STYLES = ("-", "--", ":", "-.")  # after the 10 colours of the cycle, the next line style


def _finite(v) -> np.ndarray:
    return np.array([np.nan if x is None else x for x in v], float)


def draw(doc: dict, out: Path) -> list[Path]:
    """in: compare.json's document, a folder.  out: the PNGs written there."""
    figs = [f for r in doc["tuning"] if (f := tuning(doc, r, out)) is not None]
    figs += [f for r in doc["open_loop"] if (f := open_loop(doc, r, out)) is not None]
    if doc["closed_loop"]:
        figs.append(closed_loop(doc, out))
    if doc["cost"]:
        figs.append(cost(doc, out))
    return figs


def tuning(doc: dict, robot: str, out: Path) -> Path | None:
    """The calibration score against the tune value of each tuned estimator."""
    T = {lb: t for lb, t in doc["tuning"][robot].items() if "key" in t and t["tried"]}
    if not T:
        return None
    cols = min(len(T), 4)
    rows = -(-len(T) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(T):]:
        ax.axis("off")
    for ax, (lb, t) in zip(axes.ravel(), T.items(), strict=False):
        v, s = np.array([x[0] for x in t["tried"]]), _finite([x[1] for x in t["tried"]])
        ax.semilogx(v, s, "o-", ms=3)
        if np.isfinite(s).any():  # a blow-up at one end does not flatten the minimum
            lo = np.nanmin(s)
            ax.set_ylim(lo - 0.5, min(np.nanmax(s), lo + 8.0) + 0.5)
        if t["value"] is not None:
            ax.axvline(t["value"], color="C3", ls=":", label=f"tuned {t['value']:.3g}")
        shipped = doc["tuning"][robot].get(lb.replace(".tuned", ".shipped"), {}).get("score")
        if shipped is not None:
            ax.axhline(shipped, color="k", ls="--", lw=1, label="shipped entry")
        ax.set_title(f"{lb}: {t['key']}", fontsize=9)
        ax.set_xlabel(t["key"])
        ax.set_ylabel("calibration score")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save(fig, out / f"tuning_{robot}.png", f"{robot}: tuning criterion")


def open_loop(doc: dict, robot: str, out: Path) -> Path | None:
    """The score (mean over the evaluation trajectories) against resolution at noise 0 and
    against noise at the finest resolution, a line per estimator."""
    pts = doc["config"]["points"]
    E = doc["open_loop"][robot]
    if not E:
        return None
    top = max(p["counts"] or 0 for p in pts)
    panels = [("counts", "noise", 0.0, "resolution, counts/rev (noise 0)"),
              ("noise", "counts", top, f"noise σ, rad (2^{int(np.log2(top))} counts)")]
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 3.8))
    for ax, (along, fixed, value, xl) in zip(axes, panels, strict=True):
        idx = [i for i, p in enumerate(pts) if p["counts"] is not None and p[fixed] == value]
        x = np.array([pts[i][along] for i in idx], float)
        for k, (lb, e) in enumerate(E.items()):
            s = np.nanmean([_finite([e[t]["score"][i] for i in idx]) for t in e], axis=0)
            ax.plot(x, s, marker="o", ms=3, ls=STYLES[k // 10 % len(STYLES)], label=lb)
        ax.set_xscale("log" if along == "counts" else "symlog",
                      **({} if along == "counts" else {"linthresh": 1e-7}))
        ax.set_xlabel(xl)
        ax.set_ylabel("score (log RMS error / RMS truth)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    return save(fig, out / f"openloop_{robot}.png", f"{robot}: open-loop accuracy")


def closed_loop(doc: dict, out: Path) -> Path:
    """Tracking RMS (mean over the outputs) of each estimator per case; × for a run that
    diverged or failed."""
    cases = doc["closed_loop"]
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 2.4 * len(cases)), squeeze=False)
    for ax, (stem, c) in zip(axes[:, 0], cases.items(), strict=True):
        labels = list(c["variants"])
        vals = []
        for lb in labels:
            v = c["variants"][lb]
            ok = v["status"] == "complete" and None not in v.get("tracking_rms", [None])
            vals.append(float(np.mean(v["tracking_rms"])) if ok else np.nan)
        y = np.arange(len(labels))
        ax.barh(y, np.nan_to_num(vals, nan=0.0), color="C0")
        bad = [i for i, v in enumerate(vals) if np.isnan(v)]
        if bad:
            ax.plot([np.nanmax([*vals, 1e-06])] * len(bad), bad, "x", color="C3", ms=8)
        ax.set_yticks(y, labels, fontsize=7)
        ax.set_xscale("log")
        ax.set_title(f"{stem} (× diverged or failed)", fontsize=9)
        ax.set_xlabel("tracking RMS, rad")
    return save(fig, out / "closedloop.png", "closed loop")


def cost(doc: dict, out: Path) -> Path:
    """µs per update, one lane and per lane of the batch, a panel per robot; the robot's
    mj_step as a line."""
    C = doc["cost"]
    fig, axes = plt.subplots(1, len(C), figsize=(5 * len(C), 3.6), squeeze=False)
    for ax, (r, c) in zip(axes[0], C.items(), strict=True):
        labels = [lb for lb, e in c["estimators"].items() if "B1_us" in e]
        y = np.arange(len(labels))
        ax.barh(y - 0.2, [c["estimators"][lb]["B1_us"] for lb in labels], 0.4, label="B = 1")
        ax.barh(y + 0.2, [c["estimators"][lb]["per_lane_us"] for lb in labels], 0.4,
                label=f"per lane, B = {c['batch']}")
        ax.axvline(c["mj_step_us"], color="k", ls="--", lw=1, label="mj_step")
        ax.set_yticks(y, labels, fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("µs per update")
        ax.set_title(r, fontsize=9)
        ax.legend(fontsize=7)
    return save(fig, out / "cost.png", "cost per update")
