"""``tdo-mj report``: run everything, draw the figures, write ``REPORT.md``."""

from collections.abc import Callable
from pathlib import Path

import numpy as np

from tdo_mj.apps import cases
from tdo_mj.apps.reproduce import runs as R
from tdo_mj.apps.reproduce import shadow, verdicts
from tdo_mj.base import provenance, text
from tdo_mj.base.paths import SCENARIOS, shown
from tdo_mj.core import replay
from tdo_mj.parts.observers import design
from tdo_mj.parts.observers import gains as G

CLAIMS = {
    1: "Flexible arm, IOLC, no model error: TDO-based control ≈ true-state control (link 1 "
       "slightly slower); numerical differentiation more oscillatory, larger overshoot (Fig. 2).",
    2: "Same with 30 % model error: all slower with more overshoot, TDO still ≈ true states, "
       "numerical differentiation deviates more (Fig. 3).",
    3: "IOLTDC, no model error: TDO and true states follow the desired response; numerical "
       "differentiation oscillates (Fig. 4).",
    4: "IOLTDC, 30 % model error: TDO and true states barely change; numerical "
       "differentiation diverges (Fig. 5).",
    5: "SCARA, TDC: TDO slightly better in overshoot and rise time; its velocity and "
       "acceleration estimates are smooth while numerical differentiation amplifies the "
       "resolver noise (Fig. 6).",
}
FULL_GRID = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0)


def build(out: Path, duration_scale: float = 1.0, grid: tuple = FULL_GRID,
          progress: Callable | None = None, tuned: Path = SCENARIOS) -> dict:
    """in: output folder, a factor on the scenarios' durations, the stability-region grid,
    the folder of the tuned scenarios (``<stem>-tuned.yaml``).  out: {"figures": [...],
    "report": path, "verdicts": [...] (printed gains), "tuned_verdicts": [...], "runs",
    "tuned_runs"}; writes them under ``out`` whole: built in a hidden folder beside it and
    swapped in at the end (:class:`tdo_mj.base.atomic.Folder`), so ``out`` holds the new
    figures, REPORT.md and compare/ or, after any failure or Ctrl-C, the previous ones;
    files there the report does not make (DRIFT.md) are kept. ``out`` is checked first."""
    from tdo_mj.base.atomic import Folder, check_destination

    out = check_destination(out, "folder")
    with Folder(out, carry=True) as tmp:
        res = _build(tmp, duration_scale, grid, progress, tuned)
    moved = {"figures": [out / f.relative_to(tmp) for f in res["figures"]],
             "report": out / res["report"].relative_to(tmp)}
    return {**res, **moved}


def _build(out: Path, duration_scale: float, grid: tuple, progress: Callable | None,
           tuned: Path) -> dict:
    """in: as :func:`build`, ``out`` an empty folder.  out: as :func:`build`, its paths in
    ``out``."""
    from tdo_mj.apps.reproduce import figures as F
    from tdo_mj.apps.reproduce import mechanisms as M
    from tdo_mj.apps.reproduce import mechanisms_doc as MD

    say = progress or (lambda s: None)
    runs = R.run_all(duration_scale, say)
    tuned_runs, unavailable = R.run_tuned(duration_scale, say, tuned)
    figs = []
    for case in cases.PAPER[:4]:
        mine = [r for r in runs if r.case == case]
        figs.append(F.arm_case(mine, out, case.stem, f"{case.title} ({case.figure})"))
    scara_run = R.find(runs, "scara-tdc-paper", ("mujoco", "rest-scara"))
    a = scara_run.traces["oracle"]
    est = {k: replay.run_observer(replay.observer_for(scara_run.sc, k), a,
                                  _scenario_quantum(scara_run.sc), 0.0)
           for k in ("tdo", "numdiff")}
    figs.append(F.scara(scara_run, est, out))

    say("Theorem 1 bound")
    arm = R.find(runs, "flexarm-ioltdc-paper", ("mujoco", "rest"))
    tr = arm.traces["oracle"]
    Z, _ = replay.run_observer(replay.observer_for(arm.sc, "tdo"), tr, None, 0.0)
    n = tr.n_written
    errs, bounds = [], []
    for i, K in enumerate((G.K1_PAPER, G.K2_PAPER)):
        E = Z[1:n, 4 * i:4 * i + 4] - tr.z_true[1:n, 4 * i:4 * i + 4]
        errs.append(E)
        bounds.append(design.theorem1_measured(E, tr.d_true[1:n, i], K, G.ALPHA_PAPER,
                                               G.L_PAPER))
    figs.append(F.theorem1(tr.t[1:n], errs, bounds, out))

    say("noise sensitivity")
    sens = {"arm (Fig. 4 case, from rest)": shadow.sensitivity(arm.sc, tr),
            "SCARA (Fig. 6 case)": shadow.sensitivity(scara_run.sc, a)}
    figs.append(F.sensitivity(sens, out))

    region = R.stability_region(grid, grid, say)
    figs.append(F.stability_region(region, out))

    say("robustness sweep (sweeps/arm-alpha-noise.yaml)")
    robust = _robustness(out, duration_scale)
    figs += robust["figures"]
    say("estimators compared (tdo-mj compare)")
    cmp_doc = _compare(out, duration_scale, say)
    mech = M.measure(M.config(quick=duration_scale < 1, tuned_dir=tuned), say)
    figs += MD.write(mech, out)  # mechanisms.json and its two figures
    from tdo_mj.apps.reproduce import motor

    motor_doc = motor.measure(duration_scale=duration_scale, say=say)
    motor.write(motor_doc, out)
    vs = verdicts.judge(runs)
    tvs = verdicts.judge(tuned_runs, unavailable)
    text = _document(runs, vs, sens, bounds, errs, region, duration_scale, out,
                     tuned=(tuned_runs, tvs), motor_doc=motor_doc)
    text += MD.section(mech)
    text += _robustness_section(robust)
    text += standing_section(cmp_doc)
    rep = out / "REPORT.md"
    rep.write_text(text)
    return {"figures": figs, "report": rep, "verdicts": vs, "runs": runs,
            "tuned_verdicts": tvs, "tuned_runs": tuned_runs}


SWEEP = "arm-alpha-noise"


def _robustness(out: Path, scale: float) -> dict:
    """Run the shipped sweep (rows in a temporary folder) and keep its heat maps."""
    import shutil
    import tempfile

    from tdo_mj.apps.sweep.run import run_sweep
    from tdo_mj.base.paths import ROOT

    with tempfile.TemporaryDirectory() as tmp:
        res = run_sweep(ROOT / "sweeps" / f"{SWEEP}.yaml", tmp, quiet=True,
                        fresh=True, duration_scale=scale, record=False)
        figs = []
        for f in res["files"]:
            if f.suffix == ".png":
                dst = out / f"sweep_{f.name.removeprefix('heatmap_')}"
                shutil.copyfile(f, dst)
                figs.append(dst)
    return {"figures": figs, "rows": res["rows"], "sweep": res["sweep"]}


def _compare(out: Path, scale: float, say) -> dict:
    """Runs ``tdo-mj compare`` (its quick sizes when the report is shortened) into
    ``out/compare``.  out: compare.json's document."""
    from tdo_mj.apps.compare import protocol

    res = protocol.build(out / "compare", protocol.config(quick=scale < 1,
                                                          duration_scale=min(scale, 1.0)),
                         lambda s: say(f"  compare: {s}"))
    for n in res["notes"]:
        say(f"  compare: {n}")
    return res["doc"]


def standing_section(doc: dict) -> str:
    """in: compare.json's document.  out: the report's "Where the TDO stands": per robot,
    the estimators ranked by their open-loop score and the closed-loop cases in which
    each works — every word computed from ``doc``."""
    from tdo_mj.apps.compare import document as cd

    S = cd.summary(doc)
    L = ["## Where the TDO stands\n",
         "Every registered estimator, tuned by one protocol (docs/theory.md §12.7: its one "
         "parameter searched on calibration runs, judged on other seeds and trajectories) "
         "and run open loop on recorded true-state trajectories and in every paper case's "
         "closed loop. Full tables, conditions and figures: [compare/COMPARE.md]"
         "(compare/COMPARE.md). Score: mean over outputs and derivatives of log(RMS error / "
         "RMS of the true signal) at the scenario's sensor (lower is better; 0 is an error "
         "as large as the signal).\n"]
    for r, rows in S.items():
        ranked = sorted((x for x in rows if x["score"] is not None), key=lambda x: x["score"])
        if not ranked:
            continue
        place = {x["label"]: i + 1 for i, x in enumerate(ranked)}
        tdo = [f"`{lb}` {place[lb]}" for lb in ("tdo.shipped", "tdo.tuned") if lb in place]
        L.append(f"**{r}** — best open loop: `{ranked[0]['label']}` "
                 f"({ranked[0]['score']:.2f}); the TDO ranks {', '.join(tdo) or '—'} of "
                 f"{len(ranked)}.\n")
        given = {g["label"]: g for g in cd.given(doc).get(r, [])}
        scale = next(iter(given.values()))["scale"] if given else None
        extra = [] if scale is None else [f"score, model × {scale:g}"]
        head = ["estimator", "tuned value", "score", *extra, "closed-loop cases that work (§17)"]
        rows = [[f"`{x['label']}`", text.cell(x["value"], ".4g"), f"{x['score']:.2f}",
                 *([] if scale is None else [_model_cell(given.get(x["label"]))]),
                 cd.of_cases(x["works"], x["cases"])] for x in ranked]
        L += text.table(head, rows)
        if scale is not None:
            L.append(f"\nScore, model × {scale:g}: the same open-loop runs with the "
                     f"controller's model scaled by {scale:g}, as the paper's error cases "
                     "have it (\"model-free\": the score does not move; the exact model "
                     "is what the open loop gives every estimator).")
        L.append("")
    return "\n".join(L) + "\n"


def _model_cell(g: dict | None) -> str:
    """out: an estimator's score with the model error, "model-free" when it does not move."""
    if g is None or g["score_model"] is None:
        return "—"
    return f"{g['score_model']:.2f}" if g["uses_model"] else "model-free"


def _robustness_section(rb: dict) -> str:
    rows, sw = rb["rows"], rb["sweep"]
    div = sum(bool(r["diverged"]) for r in rows)
    L = ["## Robustness: α and gain scale against noise and model error\n",
         f"The paper's section 5 says α and the gains trade robustness to model error "
         f"against noise sensitivity. `tdo-mj sweep sweeps/{SWEEP}.yaml` answers it for the "
         f"arm (IOLTDC from rest, input-aware TDO): {len(rows)} closed-loop runs over "
         + " × ".join(f"{a.path} {a.values}" for a in sw.axes)
         + f"; {div} diverged. Median over the other axes:\n"]
    for f in rb["figures"]:
        L.append(f"![{f.stem}]({f.name})\n")
    return "\n".join(L) + "\n"


def _settled_torque(tr) -> float | None:
    """out: the largest |u| over a completed run's last quarter (None otherwise)."""
    n = tr.n_written
    if tr.status != "complete" or n < 4:
        return None
    return float(np.abs(np.asarray(tr.u)[n - n // 4:n]).max())


def _torque_note(tuned_runs) -> str:
    """out: the "What differs" note on the tuned runs' settled torque against their true-state
    run's (the sensor's quantisation reaches the torque through the estimator and the fast
    tracking gains; the linearised radius does not see it, docs/theory.md §13.1)."""
    rows = []
    for r in tuned_runs:
        ref = _settled_torque(r.traces["oracle"]) if "oracle" in r.traces else None
        for v in ("tdo", "tdo-ia"):
            u = _settled_torque(r.traces[v]) if v in r.traces else None
            if ref is not None and u is not None:
                rows.append((u, ref, r, v))
    if not rows:
        return "- *Torque (tuned gains).* No TDO run with tuned gains completed."
    u, ref, r, v = max(rows, key=lambda x: x[0])
    return (f"- *Torque (tuned gains).* The criteria judge tracking only. Over the last quarter "
            f"of the completed tuned runs a TDO loop holds up to {u:.3g} N m ({r.case.figure}, "
            f"{r.label}, {v}), where the true-state run of the same file holds {ref:.3g} N m: "
            f"the resolver's quantisation, amplified by the estimator and the tuned tracking "
            f"gains, which the linearised radius does not see (docs/theory.md §13.1).")


def _likely_reasons(runs, region, tuned_runs=()) -> str:
    """What differs from the paper, with the numbers that say so."""
    arm = [r for r in runs if r.case.stem.startswith("flexarm")]
    same = tot = 0
    for r in arm:
        if r.config[0] != "mujoco":
            continue
        twin = R.find(runs, r.case.stem, ("analytic", r.config[1]))
        for v in r.traces:
            tot += 1
            same += r.metrics[v]["diverged"] == twin.metrics[v]["diverged"]
    lins = [r.predicted("tdo") for r in runs if r.lin]
    radii = [x.radius for x in lins if x.radius is not None] or [float("nan")]  # §14
    n_div = sum(bool(r.metrics["tdo"]["diverged"]) for r in runs)
    so, V = region["obs_scales"], region["verdict"]
    stable_rows = [so[i] for i, row in enumerate(V["tdo-ia"]) if "stable" in row]
    robust = (f"It diverges in {n_div} of {len(runs)} runs — both plants, both initial "
              f"states — and is certified stable at none of the stability-region grid's gain "
              f"scales, so this does not hinge on our model choices."
              if n_div == len(runs) and _count(V["tdo"], "stable") == 0
              else f"It diverges in {n_div} of {len(runs)} runs.")
    lines = ["**What differs from the paper, and the likely reasons.**\n",
             f"- *The observer in the loop.* The paper-form TDO's linearised loop has spectral "
             f"radius {min(radii):.4f} … {max(radii):.4f} at the target ({_tally(lins)}): "
             f"it estimates y⁽ⁿ⁾ one sample late and the controllers subtract that estimate, a "
             f"loop docs/theory.md §9 shows unstable on a chain of integrators. {robust}",
             f"- *Gains.* Over the stability-region grid the paper-form TDO is "
             f"{_grid_words(V['tdo'])}; the input-aware form {_grid_words(V['tdo-ia'])}"
             + (f", stable with observer poles scaled by {', '.join(f'{s:g}' for s in stable_rows)}"
                if stable_rows else "") +
             ". The paper's controller gains and step targets are not printed; ours are in "
             "the scenario files.",
             f"- *Model realisability.* The MuJoCo arm differs from the printed parameters "
             f"only in h2; the analytic backend runs the printed set. Divergence outcomes "
             f"agree between the two in {same} of {tot} arm runs.",
             _spread_note(runs),
             _torque_note(tuned_runs),
             "- *Discretisation.* 1 kHz control with zero-order hold and one-sample delays in "
             "the TDO and the time-delay estimate; physics at 0.1 ms (RK4). The paper's "
             "simulation step is not printed.\n"]
    return "\n".join(lines)


def _spread_note(runs) -> str:
    """out: the "What differs" note on divergence times: how far they spread over backends
    and a perturbed start (the widest spread where every run diverged, and a loop that
    diverged in some runs only)."""
    groups = {id(outs): (r, v, outs) for r in runs for v, outs in r.spread.items()}
    if not groups:
        return "- *Divergence times.* No run diverged."

    def times(g):
        return [o.diverged_at for o in g[2] if o.diverged_at is not None]

    def name(g):
        r, v, outs = g
        start = verdicts.START_NAME.get(outs[0].start, outs[0].start)
        return f"{r.case.figure}, {v}, {start} start: {verdicts.unstable(outs)}"

    every = [g for g in groups.values() if len(times(g)) == len(g[2])]
    some = [g for g in groups.values() if len(times(g)) < len(g[2])]
    text = (f"- *Divergence times.* When an unstable loop diverges depends on round-off: each "
            f"of the {len(groups)} diverging loops (case, initial state, variant) was also run "
            f"on the other backend and from a perturbed start "
            f"({verdicts.perturbation_words()}).")
    if every:
        w = max(every, key=lambda g: max(times(g)) - min(times(g)))
        text += (f" In {len(every)} of them every run diverged, the times spreading by up to "
                 f"{max(times(w)) - min(times(w)):.3g} s ({name(w)}).")
    if some:
        late = max(some, key=lambda g: max(times(g)))
        text += (f" In {len(some)} some runs diverged and others completed (the latest "
                 f"divergence: {name(late)}).")
    return text + " So this report gives a diverging run with that spread, never as one time."


def _scenario_quantum(sc) -> float | None:
    from tdo_mj.parts.sensors import quantum

    res = sc.sensor.resolver
    if res is None:
        return None
    return float(quantum(res.counts_per_rev, res.gear, res.side)[0])


def _status(m) -> str:
    return f"diverged {m['diverged_at']:.3g} s" if m["diverged"] else "ok"


def _checks_table(w, v) -> None:
    w("| configuration | TDO form | part | holds | numbers |")
    w("|---|---|---|---|---|")
    for c in v.checks:
        w(f"| {c.config} | {c.form} | ({c.part}) | {'yes' if c.holds else 'no'} | "
          f"{c.numbers} |")
    w("")


def _document(runs, vs, sens, bounds, errs, region, scale, out: Path,
              tuned: tuple = ((), ()), motor_doc: dict | None = None) -> str:
    tuned_runs, tvs = tuned
    L = []
    w = L.append
    w("# Lee & Chang's TDO, reproduced: what holds and what does not\n")
    w("Generated by `tdo-mj report` (`tdo_mj/apps/reproduce/`); every number below is measured "
      "by that command, and every verdict is computed from those numbers by the criteria "
      "stated here.\n")
    w(f"Made with {provenance.made_with()}; durations × {scale:g} of the scenario files'. "
      f"Every recording, metrics.json and compare.json records the whole fingerprint.\n")
    w("![headline](arm_flexarm-ioltdc-paper.png)\n")
    every = list(runs) + list(tuned_runs)
    _verdicts_section(w, runs, vs, tvs, region, tuned_runs, motor_doc)
    _runs_section(w, every)
    _metrics_section(w, every)
    _linear_section(w, runs, region)
    _theorem_section(w, bounds, errs)
    _noise_section(w, sens)
    _backends_section(w, runs)
    return "\n".join(L) + "\n"


def _on_motor(doc: dict | None, stem: str) -> str:
    """out: one short cell: which loops of the case's files work on the motor, per start."""
    if doc is None:
        return "not run"
    tags = {f"{stem}.yaml": "printed", f"{stem}-tuned.yaml": "tuned",
            f"{stem}-motor.yaml": "designed on the motor"}
    bits = []
    for c in doc["cases"]:
        if c["file"] in tags:
            ok = [r["variant"] for r in c["variants"] if r["works"]]
            tag = tags[c["file"]]
            bits.append(f"{tag}, from {c['start']}: {', '.join(ok) or 'none'}")
    return "; ".join(bits) or "not run"


def _verdicts_section(w, runs, vs, tvs, region, tuned_runs, motor_doc=None) -> None:
    """Append to the report (``w`` appends a line) the verdict table, printed and tuned
    gains, what differs, how the verdicts are computed and each claim's checks."""
    w("## Verdicts\n")
    w("With the printed gains: the shipped `scenarios/<stem>.yaml`; with tuned gains: "
      "`<stem>-tuned.yaml` (`tdo-mj tune`, docs/theory.md §13), run in the same "
      "configurations and judged by the same criteria.\n")
    w("On the motor: every variant of the case's files (printed and tuned) run on the "
      "robot's `motor` profile (docs/theory.md §17: torque limits, resolver, noise), from "
      "the paper's start and from rest; the loops that work, from [MOTOR.md](MOTOR.md).\n")
    w("| claim | printed gains | tuned gains | on the motor |")
    w("|---|---|---|---|")
    fig_case = {c.claim: c.stem for c in cases.PAPER}
    for v, t in zip(vs, tvs, strict=True):
        w(f"| {v.claim}. {CLAIMS[v.claim]} | **{v.verdict}** | **{t.verdict}** | "
          f"{_on_motor(motor_doc, fig_case[v.claim])} |")
    w("")
    for v, t in zip(vs, tvs, strict=True):
        w(f"- **Claim {v.claim}.** **{v.verdict}** — {v.why}. **{t.verdict}** — {t.why}.")
    w("")
    w(_likely_reasons(runs, region, tuned_runs))
    w("### How the verdicts are computed\n")
    w(verdicts.__doc__.split("\n\n", 1)[1].strip() + "\n")
    fig_of = {c.claim: (f"arm_{c.stem}.png" if c.stem.startswith("flexarm") else "scara.png")
              for c in cases.PAPER}
    for v, t in zip(vs, tvs, strict=True):
        w(f"**Claim {v.claim}.** " + "; ".join(verdicts.CRITERIA[v.claim]) + ".\n")
        w(f"![claim {v.claim}]({fig_of[v.claim]})\n")
        for x in (v, t):
            w(x.about[:1].upper() + x.about[1:] + ":" + (
                "" if x.checks else f" **{x.verdict}** — {x.reason}") + "\n")
            if x.checks:
                _checks_table(w, x)


def _runs_section(w, every) -> None:
    """Append what was run, and how many spread runs to the report (``w`` appends a line)."""
    w("## What was run\n")
    w("| case | scenario file | configuration | seed | duration | variants |")
    w("|---|---|---|---|---|---|")
    for r in every:
        w(f"| {r.case.figure}: {r.case.title} | `{shown(r.sc.path)}` | {r.label} | "
          f"{r.sc.seed} | {r.sc.duration:g} s | {', '.join(r.traces)} |")
    main = {(r.case, r.gains, r.config) for r in every}
    n_sp = sum(o.perturbed or (r.case, r.gains, (o.backend, r.config[1])) not in main
               for r, outs in {id(x): (r, x) for r in every for x in r.spread.values()}.values()
               for o in outs)
    w(f"\nEvery variant that diverged in one of these runs was run again on both backends "
      f"from its start as given and from a perturbed start ({verdicts.perturbation_words()}): "
      f"{n_sp} runs, the spreads of divergence times quoted as \"unstable (diverged between "
      f"…)\". Tuned runs keep the variants the criteria read "
      f"({', '.join(R.VARIANTS)}).")
    w("\nTargets and controller gains are not printed in the paper; ours are in each scenario "
      "file, commented. \"Printed x(0)\" is the paper's initial state (spring 2 wound by π/2 "
      "at t = 0); \"from rest\" starts at the same output with the springs at static "
      "equilibrium. The analytic backend integrates the paper's equations with its printed "
      "parameters; the MuJoCo arm keeps every parameter but h2, which no rigid body can "
      "have (assets/README.md).\n")


def _metrics_section(w, every) -> None:
    """Append each run's metrics table to the report (``w`` appends a line)."""
    w("## Measured metrics\n")
    w("Tracking RMS against the desired response (rad), overshoot, 2 % settling time, "
      "estimation RMS of the top canonical states, per case, configuration and state "
      "source.\n")
    for r in every:
        outs = list(r.metrics["oracle"]["tracking"])
        est = [k for k in r.metrics["oracle"]["estimation_rms"]][1::2]
        w(f"**{r.case.figure} — {r.case.title} — {r.label} — {r.gains} gains**\n")
        w("| state source | status | " + " | ".join(
            f"{o} RMS | {o} overshoot | {o} settling" for o in outs) + " | " +
          " | ".join(f"e({e})" for e in est) + " |")
        w("|---|---|" + "---|" * (3 * len(outs) + len(est)))
        for name, m in r.metrics.items():
            row = [name, _status(m)]
            for o in outs:
                t = m["tracking"][o]
                row += [text.cell(t["rms"]), text.cell(t["overshoot_pct"], unit=" %"),
                        text.cell(t["settling_time_s"], unit=" s")]
            row += [text.cell(m["estimation_rms"][e]) for e in est]
            w("| " + " | ".join(row) + " |")
        w("")


def _linear_section(w, runs, region) -> None:
    """Append to the report (``w`` appends a line) the linearised loops against the
    simulations, and the stability region."""
    w("## Why, where a case fails: the linearised loops (`tdo-mj analyze`)\n")
    w("Each variant's sampled loop (plant over one period, observer, controller, one-sample "
      "delays; sensor exact) linearised at rest at the target. Predicted stable when the "
      "spectral radius is below 1; beside it, what the simulation did.\n")
    w("| case | backend | variant | spectral radius | predicted | simulated (printed x(0) / "
      "from rest) | agrees |")
    w("|---|---|---|---|---|---|---|")
    n_agree = n_all = 0
    missed = {"stable": [], "unstable": []}  # predicted stable but diverged, and vice versa
    for case in cases.PAPER:
        mine = [r for r in runs if r.case == case]
        for backend in dict.fromkeys(r.config[0] for r in mine):
            rs = [r for r in mine if r.config[0] == backend]
            for v in rs[0].traces:
                p = rs[0].predicted(v)
                sims = [r.metrics[v] for r in rs]
                agree = p.decided and all(m["diverged"] != p.stable for m in sims)
                if p.decided and not agree:
                    missed[p.verdict].append((case, v, p, rs[0]))
                n_agree += agree
                n_all += p.decided  # undecided / no rest point: no prediction (§14)
                rho = "—" if p.radius is None else f"{p.radius:.5f}"
                w(f"| {case.figure} | {backend} | {v} | {rho} | {p.verdict} | "
                  f"{' / '.join(_status(m) for m in sims)} | "
                  f"{('yes' if agree else 'no') if p.decided else '—'} |")
    w(f"\nThe prediction agrees with the simulation in {n_agree} of {n_all} rows with a "
      f"certified verdict (docs/theory.md §14).")
    nd = [m for m in missed["stable"] if m[1] == "numdiff"]
    other = [m for m in missed["stable"] if m[1] != "numdiff"]
    if nd:
        w(f"- Predicted stable, diverged, numerical differentiation ({len(nd)} rows): the linear "
          "model leaves out the sensor; differencing a quantised output feeds steps of q/Lⁿ "
          "into the control — a large-signal effect no linearisation sees.")
    if other:
        w(f"- Predicted stable, diverged, other sources ({len(other)} rows: "
          + ", ".join(f"{c.figure} {v} ({r.config[0]})" for c, v, _, r in other)
          + "): stable at the target "
          "does not mean the transient from x(0) stays in the region of attraction.")
    if missed["unstable"]:
        worst = max(missed["unstable"], key=lambda m: m[2].radius)
        rate = float(np.log(worst[2].radius) / worst[3].traces[worst[1]].meta["L"])
        dur = worst[3].sc.duration
        w(f"- Predicted unstable, completed ({len(missed['unstable'])} rows: "
          + ", ".join(f"{c.figure} {v} ({r.config[0]})" for c, v, _, r in missed["unstable"])
          + f"): the radius is close to 1 (at most {worst[2].radius:.5f}, a growth rate of "
          f"{rate:.2g}/s, ×{np.exp(rate * dur):.1e} over the {dur:g} s run): a small error "
          "grows but stays inside the divergence bound by the end of the run.")
    w("")
    w("![stability region](stability_region.png)\n")
    so, scl = region["obs_scales"], region["ctl_scales"]
    for form, Rm in region["radius"].items():
        w(f"- {form}: {_grid_words(region['verdict'][form])} (observer scale, controller "
          f"scale) points of the grid {so} × {scl}" + (
              f"; at the paper's gains and our poles (1, 1): "
              f"{_radius_or_none(Rm[so.index(1.0), scl.index(1.0)])}"
              if 1.0 in so and 1.0 in scl else ""))
    w("")


def _count(V: list[list[str]], verdict: str) -> int:
    """out: how many cells of a verdict grid say ``verdict``."""
    return sum(row.count(verdict) for row in V)


def _grid_words(V: list[list[str]]) -> str:
    """in: a stability-region verdict grid ("" where the poles admit no gains).
    out: "certified stable at a, unstable at b, undecided at c, no rest point at d of N"."""
    n = sum(bool(v) for row in V for v in row)
    parts = [f"{k} at {_count(V, k)}" for k in ("stable", "unstable", "undecided",
                                                 "no rest point") if _count(V, k)]
    return f"certified {', '.join(parts) or 'nothing'} of {n} admissible"


def _tally(lins: list) -> str:
    """out: "unstable 4, undecided 4" — the certified verdicts of linearisations, counted."""
    vs = [x.verdict for x in lins]
    return ", ".join(f"{v} {vs.count(v)}" for v in dict.fromkeys(sorted(vs))) or "none"


def _radius_or_none(r: float) -> str:
    """out: "radius 0.97413", or "no rest point" for a NaN (docs/theory.md §14.5)."""
    return "no rest point (docs/theory.md §14.5)" if np.isnan(r) else f"radius {r:.5f}"


def _theorem_section(w, bounds, errs) -> None:
    """Append Theorem 1's bound against the measured error to the report (``w`` appends a line)."""
    w("## Theorem 1 on the arm\n")
    w("The paper-form TDO run offline on the true-state IOLTDC run (MuJoCo, from rest, exact "
      "measurement), its state error against the steady-state bound of Theorem 1 with P, Ψ, "
      "Φ measured from the run:\n")
    w("![theorem 1](theorem1_bound.png)\n")
    w("| subsystem | P | Ψ | Φ | steady bound | max ‖e‖ (2nd half) | holds |")
    w("|---|---|---|---|---|---|---|")
    for i, (b, E) in enumerate(zip(bounds, errs, strict=True)):
        worst = float(np.linalg.norm(E[len(E) // 2:], axis=1).max())
        holds = "yes" if worst < b["steady_bound"] else "no"
        w(f"| {i + 1} | {b['P']:.3g} | {b['Psi']:.3g} | {b['Phi']:.3g} | "
          f"{b['steady_bound']:.3g} | {worst:.3g} | {holds} |")
    w("")


def _noise_section(w, sens) -> None:
    """Append the noise-sensitivity tables to the report (``w`` appends a line)."""
    w("## Noise sensitivity\n")
    w("The TDO (paper form, the scenario's gains) and backward differences run offline on the "
      "true-state trajectory, the measurement quantised to a joint-side resolver of the "
      "given counts per revolution (no noise), or with Gaussian noise (no quantisation). "
      "RMS error over both outputs after the first 0.2 s.\n")
    w("![noise sensitivity](noise_sensitivity.png)\n")
    for robot, res in sens.items():
        for axis, head in (("resolution", "counts/rev"), ("noise", "σ (rad)")):
            qs = [q for q in next(iter(res[axis].values()))["tdo"]]
            w(f"**{robot}, against {axis}**\n")
            w(f"| {head} | " + " | ".join(f"{q} TDO | {q} num. diff." for q in qs) + " |")
            w("|---|" + "---|" * (2 * len(qs)))
            for lv, d in res[axis].items():
                lvs = f"2^{int(np.log2(lv))}" if axis == "resolution" else f"{lv:g}"
                w(f"| {lvs} | " + " | ".join(f"{d['tdo'][q]:.3g} | {d['numdiff'][q]:.3g}"
                                            for q in qs) + " |")
            w("")
    w("The TDO's error has a floor set by its lag (it estimates y⁽ⁿ⁾ one sample late and "
      "filters with α): below it, finer resolution does not help; numerical differentiation "
      "has no floor but grows as q/Lⁿ, so the TDO wins at coarse resolution and high noise, "
      "and loses with fine, clean measurements.\n")


def _backends_section(w, runs) -> None:
    """Append MuJoCo against the analytic plant, per run to the report (``w`` appends a line)."""
    w("## Backends: MuJoCo arm against the paper's parameters\n")
    w("| case | initial state | variant | MuJoCo | analytic (paper) |")
    w("|---|---|---|---|---|")
    for case in cases.PAPER[:4]:
        for init in ("paper", "rest"):
            mj = R.find(runs, case.stem, ("mujoco", init))
            an = R.find(runs, case.stem, ("analytic", init))
            for v in mj.traces:
                def cell(m):
                    return (f"{_status(m)}, RMS " + "/".join(
                        text.cell(m['tracking'][o]['rms']) for o in m['tracking']))
                w(f"| {case.figure} | {'printed' if init == 'paper' else 'rest'} | {v} | "
                  f"{cell(mj.metrics[v])} | {cell(an.metrics[v])} |")
    w("\nThe two plants differ only in h2 (10.53 in MuJoCo, 22.06 printed): link 1's inertia "
      "h5 + h2 cos² x2 is up to 52 % smaller on the MuJoCo arm, so its spring mode is "
      "faster; outcomes that differ between the columns trace back to that.\n")
