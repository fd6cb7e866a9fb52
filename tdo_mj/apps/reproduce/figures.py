"""The report's figures (matplotlib, the ``report`` extra). Each function writes one PNG
and returns its path; diverged curves stop where the run stopped, marked ×, and the axes
are scaled to the desired and true-state responses so a blow-up does not hide them."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tdo_mj.base.figure import save

STYLE = {"oracle": ("true states", "C0", "-"), "tdo": ("TDO (paper)", "C3", "-"),
         "tdo-ia": ("TDO (input-aware)", "C2", "-"), "numdiff": ("numerical diff.", "C1", "--")}


def _curve(ax, tr, y, key):
    label, color, ls = STYLE[key]
    n = tr.n_written
    ax.plot(tr.t[:n], y[:n], color=color, ls=ls, lw=1.2, label=label)
    if tr.diverged:
        ax.plot(tr.t[n - 1], np.clip(y[n - 1], *ax.get_ylim()), "x", color=color, ms=8, mew=2)


def _limits(ax, *arrays):
    v = np.concatenate([a[np.isfinite(a)] for a in arrays])
    lo, hi = v.min(), v.max()
    pad = 0.25 * max(hi - lo, 1e-3)
    ax.set_ylim(lo - pad, hi + pad)


def arm_case(runs: list, out: Path, stem: str, title: str) -> Path:
    """Link 1 and link 2 step responses, one row per configuration."""
    fig, axes = plt.subplots(len(runs), 2, figsize=(11, 2.6 * len(runs)), squeeze=False,
                             sharex=True)
    for row, r in zip(axes, runs, strict=True):
        a = r.traces["oracle"]
        for i, ax in enumerate(row):
            yd = a.y_d[:a.n_written, i, 0]
            ax.plot(a.t[:a.n_written], yd, "k:", lw=1.5, label="desired")
            _limits(ax, yd, a.y_true[:a.n_written, i])
            for key in STYLE:
                if key in r.traces:
                    _curve(ax, r.traces[key], r.traces[key].y_true[:, i], key)
            ax.set_title(f"link {i + 1} — {r.label}", fontsize=9)
            ax.set_ylabel("rad")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=8, loc="best")
    return save(fig, out / f"arm_{stem}.png", title)


def scara(run: object, shadow_est: dict, out: Path) -> Path:
    """Joint positions of every variant; velocity and acceleration reconstructed by the TDO
    and by numerical differentiation (shadow observers on the true-state run) beside the
    true ones."""
    a = run.traces["oracle"]
    n = a.n_written
    t = a.t[:n]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True)
    for i in range(2):
        ax = axes[0, i]
        ax.plot(t, a.y_d[:n, i, 0], "k:", lw=1.5, label="desired")
        _limits(ax, a.y_d[:n, i, 0], a.y_true[:n, i])
        for key in STYLE:
            if key in run.traces:
                _curve(ax, run.traces[key], run.traces[key].y_true[:, i], key)
        ax.set_title(f"joint {i + 1} position (each variant's own run)", fontsize=9)
        ax.set_ylabel("rad")
        for row, (col, what, unit) in ((1, (2 * i + 1, "velocity", "rad/s")),
                                       (2, (None, "acceleration", "rad/s²"))):
            ax = axes[row, i]
            true = a.z_true[:n, col] if col is not None else a.d_true[:n, i]
            ax.plot(t, true, "k", lw=1.6, label="true")
            for key, (Z, D) in shadow_est.items():
                est = Z[:n, col] if col is not None else D[:n, i]
                label, color, ls = STYLE[key]
                ax.plot(t, est, color=color, ls=ls, lw=0.8, alpha=0.85,
                        label=label.replace(" (paper)", ""))
            _limits(ax, true)
            ax.set_title(f"joint {i + 1} {what} (estimated from the true-state run's "
                         f"measurements)", fontsize=9)
            ax.set_ylabel(unit)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    return save(fig, out / "scara.png", "SCARA, TDC (Fig. 6)")


def theorem1(t: np.ndarray, errs: list[np.ndarray], bounds: list[dict], out: Path) -> Path:
    """‖e(t)‖ of each subsystem's state error with its Theorem 1 steady-state bound."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for i, (ax, E, b) in enumerate(zip(axes, errs, bounds, strict=True)):
        ax.semilogy(t, np.linalg.norm(E, axis=1), "C3", lw=1, label="‖e‖ = ‖ẑ − z‖ (TDO)")
        ax.axhline(b["steady_bound"], color="k", ls="--", lw=1.2,
                   label=f"Theorem 1 steady bound {b['steady_bound']:.3g}")
        ax.set_title(f"subsystem {i + 1} (link {i + 1})", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="lower right")
    return save(fig, out / "theorem1_bound.png",
                 "Arm: TDO state error against Theorem 1 (P, Ψ, Φ measured from the run)")


def sensitivity(sens: dict, out: Path) -> Path:
    """RMS estimation error against resolver resolution and against Gaussian noise."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    for row, (robot, res) in enumerate(sens.items()):
        for col, axis in enumerate(("resolution", "noise")):
            ax = axes[row, col]
            levels = list(res[axis])
            quantities = list(next(iter(res[axis].values()))["tdo"])
            quantities = [q for q in quantities if q != "y4"]
            for qi, qn in enumerate(quantities):
                for key, ls in (("tdo", "-"), ("numdiff", "--")):
                    ax.loglog(levels, [res[axis][lv][key][qn] for lv in levels], ls,
                              color=f"C{qi}", marker="o", ms=3,
                              label=f"{qn}, {'TDO' if key == 'tdo' else 'num. diff.'}")
            ax.set_xlabel("counts per joint revolution" if axis == "resolution"
                          else "noise σ (rad)")
            if axis == "resolution":
                ax.set_xscale("log", base=2)
            ax.set_ylabel("RMS error")
            ax.set_title(f"{robot}: against {axis}", fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7, ncol=2)
    return save(fig, out / "noise_sensitivity.png",
                 "Noise sensitivity (observers run on the true-state trajectory)")


def stability_region(reg: dict, out: Path) -> Path:
    """Spectral radius of the arm's IOLTDC loop over observer- and controller-pole scales."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    so, scl = reg["obs_scales"], reg["ctl_scales"]
    for ax, (form, R) in zip(axes, reg["radius"].items(), strict=True):
        stable = np.where(np.isnan(R), np.nan, (R < 1).astype(float))
        ax.imshow(stable, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        for i in range(len(so)):
            for j in range(len(scl)):
                txt = "n/a" if np.isnan(R[i, j]) else f"{R[i, j]:.4f}"
                ax.text(j, i, txt, ha="center", va="center", fontsize=6.5)
        ax.set_xticks(range(len(scl)), [f"{s:g}" for s in scl])
        ax.set_yticks(range(len(so)), [f"{s:g}" for s in so])
        ax.set_xlabel(f"controller pole scale (1 = {reg['ctl_poles'][0]:g} rad/s)")
        ax.set_ylabel("observer pole scale (1 = paper's gains)")
        ax.set_title(f"{STYLE[form][0]}: green: radius < 1 (certified verdicts: REPORT.md)",
                     fontsize=9)
        if 1.0 in so and 1.0 in scl:
            ax.add_patch(plt.Rectangle((scl.index(1.0) - 0.5, so.index(1.0) - 0.5), 1, 1,
                                       fill=False, ec="k", lw=2))
    return save(fig, out / "stability_region.png",
                 "Arm under IOLTDC (Fig. 4 case): linearised loop at the target")
