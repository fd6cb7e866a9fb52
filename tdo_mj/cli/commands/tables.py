"""The console tables the commands print: a run's variants, a comparison, a sweep's summary."""

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tdo_mj.base import text

if TYPE_CHECKING:
    from tdo_mj.core.scenario import Scenario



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
    from tdo_mj.apps.compare import document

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
    """in: :func:`tdo_mj.apps.service.run_sweep`'s result.  Prints the run count, how many runs
    work (docs/theory.md §17; saying so when none does) and the metric, in its unit, by
    axis level, beside the true-state variant's."""
    from tdo_mj.apps.sweep import output as sweep_output
    from tdo_mj.apps.sweep.columns import unit
    from tdo_mj.apps.sweep.run import true_states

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
