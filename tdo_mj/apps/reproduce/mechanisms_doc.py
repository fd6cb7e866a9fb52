"""The mechanisms written up (docs/theory.md §9, §11, §13.4): from the dict
:func:`tdo_mj.apps.reproduce.mechanisms.measure` returns, and nothing else, the report's section
"Why the printed design fails, and what works" (:func:`section`: every claim a comparison of
the dict's numbers under its stated conditions), ``mechanisms.json`` and the two figures
(:func:`write`)."""

import json
import math
from pathlib import Path

import numpy as np

from tdo_mj.analysis.linearise import BLOCKS
from tdo_mj.apps.reproduce.mechanisms import FIG_RATE, FIG_STIFF, MIN_PLANT, PRINTED


def write(mech: dict, out: Path) -> list[Path]:
    """Stores ``mechanisms.json`` and draws the two figures in ``out``.  out: the figures."""
    (out / "mechanisms.json").write_text(json.dumps(mech, indent=1))
    return [_fig_rate(mech, out), _fig_stiffness(mech, out)]


# --- the section ----------------------------------------------------------------------------

def section(mech: dict) -> str:
    """in: :func:`measure`'s dict.  out: the Markdown section "## Why the printed design
    fails, and what works": figures, the dominant-mode table and statements, each a
    comparison of the dict's numbers under its stated conditions."""
    c = mech["conditions"]
    L = ["## Why the printed design fails, and what works\n",
         "Each loop is linearised at rest (sensor exact; docs/theory.md §11). A radius ρ "
         "above 1 grows by ρ per tick, ln ρ / L per second; ρ tends to 1 as L → 0 for any "
         "loop, so ln ρ / L is what compares rates. Where a mode lives is the sum of its "
         "participation factors over the loop's blocks — plant, observer, controller, "
         "u(k−1) (docs/theory.md §11.3); a part that keeps a copy of another's state (the "
         "oracle its last true state) shares that state's participation. The plant's share "
         "is split per output (its link's and motor's states). `mechanisms.json` holds every "
         "number below.\n"]
    L.append(_decoupling_text(mech))
    for stem, cs in c["cases"].items():
        L.append(_conditions_text(stem, cs))
    L.append(f"![radius against the control rate]({FIG_RATE})\n")
    L += _rate_text(mech)
    L.append(f"![radius against link 1's stiffness]({FIG_STIFF})\n")
    L += _stiffness_text(mech)
    L += _modes_table(mech)
    L += _structure_text(mech)
    return "\n".join(L) + "\n"


def _decoupling_text(mech: dict) -> str:
    """out: how much of any listed dominant mode's plant share is not its own output's."""
    mix = [sum(m["plant_by_output"].values()) - max(m["plant_by_output"].values())
           for by in mech["modes"].values() for pts in by.values() for d in pts.values()
           for m in d["modes"]]
    if not mix:
        return ""
    w = max(mix)
    return (f"At rest the outputs' subsystems decouple: in each loop's three largest modes "
            f"(start, target) the plant share outside the mode's own output is at most "
            f"{w:.2g}, so each mode is one link's.\n" if w < 0.01 else
            f"At rest the outputs' subsystems do not decouple: a listed mode has a plant share "
            f"of {w:.2g} outside its own output.\n")


def _conditions_text(stem: str, cs: dict) -> str:
    rows = []
    for lb, d in cs["loops"].items():
        ctl = d["controller"]
        rows.append(f"`{lb}` = `{d['file']}` variant `{d['variant']}` ({_entry(d['observer'])}"
                    f"; {ctl['kind'].upper()} poles {_poles(ctl['poles'])}, model scale "
                    f"{ctl['model_scale']:g})")
    miss = (f" No tuned scenario at `{cs['missing']}`: its tuned loops are left out."
            if "missing" in cs else "")
    miss += "".join(f" `{lb}` left out: {why}." for lb, why in cs.get("skipped", {}).items())
    return f"**{cs['figure']} case (`{stem}`), loops:** " + "; ".join(rows) + "." + miss + "\n"


def _rate_text(mech: dict) -> list[str]:
    rates = mech["conditions"]["rates_hz"]
    span = f"{_khz(rates[0])} … {_khz(rates[-1])}"
    out = [f"**Against the control rate** ({span}; the worst of start and target):\n"]
    for stem, by in mech["rates"].items():
        fig = mech["conditions"]["cases"][stem]["figure"]
        for lb, rs in by.items():
            w = [r["worst"] for r in rs]
            g = [r["rate_per_s"] for r in rs]
            out.append(f"- {fig}, `{lb}`: ρ {_seq(w, '.5f')}, ln ρ / L {_seq(g, '+.3g')} /s — "
                       + _rate_verdict(rs))
    out.append("")
    return out


def _rate_verdict(rs: list[dict]) -> str:
    """out: what the worst radius says over the rates, then the certified verdicts."""
    uns = [r["rate_hz"] for r in rs if r["worst"] is not None and r["worst"] >= 1]
    none = [r["rate_hz"] for r in rs if r["worst"] is None]
    g0, g1 = rs[0]["rate_per_s"], rs[-1]["rate_per_s"]
    certified = _certified([r["rate_hz"] for r in rs],
                           [_worst(r["verdict"].values()) for r in rs], _khz, "rate")
    if none:  # no rest point at some rate (docs/theory.md §14.5): no radius to judge by
        return f"no rest point at {', '.join(_khz(x) for x in none)}; {certified}."
    if not uns:
        return f"ρ < 1 at every rate; {certified}."
    if len(uns) == len(rs):
        return (f"ρ ≥ 1 at every rate (its growth rate {_trend(g0, g1)}: {g0:+.3g} → "
                f"{g1:+.3g} /s); a faster rate does not remove the mechanism; {certified}.")
    ok = [r["rate_hz"] for r in rs if r["worst"] < 1]
    return (f"ρ ≥ 1 at {', '.join(_khz(x) for x in uns)}, < 1 at "
            f"{', '.join(_khz(x) for x in ok)}; {certified}.")


SEVERITY = ("unstable", "undecided", "no rest point", "stable")  # worst first


def _worst(verdicts) -> str:
    """in: a loop's certified verdicts at several points.  out: the worst of them: one
    unstable point makes the loop unstable; it is stable only if every point is."""
    vs = set(verdicts)
    return next(v for v in SEVERITY if v in vs)


def _certified(xs: list, vs: list[str], fmt, what: str) -> str:
    """in: grid values, their certified verdicts (docs/theory.md §14), how to print a value,
    its name.  out: "certified stable at every rate" or "certified: undecided at 1, 2 kHz,
    stable at 5 kHz"."""
    if len(set(vs)) == 1:
        return f"certified {vs[0]} at every {what}"
    by = {v: [fmt(x) for x, w in zip(xs, vs, strict=True) if w == v] for v in SEVERITY}
    return "certified: " + ", ".join(f"{v} at {', '.join(b)}" for v, b in by.items() if b)


def _trend(a: float, b: float, tol: float = 0.05) -> str:
    """out: how b compares with a > 0: about the same (within tol), grows, shrinks by
    less than half, or shrinks by more."""
    if abs(b - a) <= tol * abs(a):
        return "stays about the same"
    if b > a:
        return "grows"
    return "shrinks by less than half" if b > 0.5 * a else "shrinks by more than half"


def _stiffness_text(mech: dict) -> list[str]:
    out = []
    for stem, st in mech["stiffness"].items():
        fig = mech["conditions"]["cases"][stem]["figure"]
        om = st["omega"]
        ws = ", ".join(f"× {o['scale']:g}: {o['omega']:.0f} rad/s (ωL {o['omega_L']:.2f}, "
                       f"measured {o['omega_measured']:.0f})" for o in om)
        sc = ", ".join(f"{o['scale']:g}" for o in om)
        out.append(f"**Against link 1's stiffness, {fig} case** (k1 × {sc} on the compiled "
                   f"MuJoCo model; the controller's model and the oracle identify the new k1, "
                   f"the printed TDO gains are kept, pole-given gains too; at the start, x2 = "
                   f"{om[0]['x2']:.4g} rad). Link 1's spring mode ω = √(k1/h5 + k1/h3): {ws}.\n")
        for lb, rs in st["loops"].items():
            out.append(f"- `{lb}`: ρ {_seq([x['radius'] for x in rs], '.5f')}; link 1's "
                       f"largest mode |λ| {_seq_opt(rs, 'link1_largest', 'modulus', '.5f')}; "
                       f"its spring mode ln|λ| / L "
                       f"{_seq_opt(rs, 'spring_mode', 'rate_per_s', '+.3g')} /s — "
                       + _stiff_verdict(rs))
        out.append("")
    return out


def _seq_opt(rs: list[dict], key: str, field: str, fmt: str) -> str:
    return " → ".join("—" if x[key] is None else format(x[key][field], fmt) for x in rs)


FLAT = 1e-4  # radii closer than this over the stiffness range: ρ does not depend on k1


def _trend_k(r: list[float]) -> str:
    d = np.diff(r)
    return (f"does not depend on k1 (spread {max(r) - min(r):.1e})" if max(r) - min(r) < FLAT
            else "rises with k1" if np.all(d > 0) else "falls with k1" if np.all(d < 0)
            else "is not monotone in k1")


def _owner(d: dict) -> tuple[str, float, float]:
    """out: (whose the mode is — an output's, by most of its plant share, or with less than
    MIN_PLANT in the plant the block it lives in —, that share, the other outputs' share)."""
    pb = d["plant_by_output"]
    tot = sum(pb.values())
    if tot < MIN_PLANT:
        return f"the {d['lives_in']}'s own", tot, 0.0
    o = max(pb, key=pb.get)
    return f"{o}'s", pb[o], tot - pb[o]


def _dominant_kind(d: dict) -> str:
    who, a, b = _owner(d)
    return (f"{who} (plant share {a:.2f})" if who.startswith("the ") else
            f"{who} (plant share {a:.2f}, other outputs {b:.2f})")


def _owners(ds: list[dict], s: list[float]) -> str:
    """out: whose the dominant modes over the stiffness scales are, grouped by owner."""
    own = [_owner(d) for d in ds]
    by: dict = {}
    for x, (who, a, b) in zip(s, own, strict=True):
        by.setdefault(who, []).append((x, a, b))
    parts = []
    for who, xs in by.items():
        at = "every k1" if len(xs) == len(s) else "k1 × " + ", ".join(f"{x:g}" for x, _, _ in xs)
        a = [v for _, v, _ in xs]
        other = max(v for _, _, v in xs)
        parts.append(f"{who} at {at} (plant share {min(a):.2f}–{max(a):.2f}"
                     + ("" if who.startswith("the ") else f", other outputs ≤ {other:.2f}")
                     + ")")
    return "the dominant mode is " + "; ".join(parts)


def _stiff_verdict(rs: list[dict]) -> str:
    s = [x["scale"] for x in rs]
    r = [x["radius"] for x in rs]
    known = [v for v in r if v is not None]  # None: no rest point (docs/theory.md §14.5)
    uns = [x for x, v in zip(s, r, strict=True) if v is not None and v >= 1]
    where = ("ρ ≥ 1 at every stiffness" if len(uns) == len(s) else
             "ρ < 1 at every stiffness" if not uns and len(known) == len(s) else
             "ρ < 1 wherever there is a rest point" if not uns else
             f"ρ ≥ 1 at k1 × {', '.join(f'{x:g}' for x in uns)}")
    certified = _certified(s, [x["verdict"] for x in rs], lambda x: f"k1 × {x:g}", "stiffness")
    trend = f"; ρ {_trend_k(known)}" if len(known) > 1 else ""
    dom = _owners([x["dominant"] for x in rs], s)
    l1 = [x["link1_largest"]["modulus"] for x in rs if x["link1_largest"]]
    link1 = (f"; link 1's largest mode {_trend_k(l1)}" if len(l1) == len(rs) else "")
    sm = [x["spring_mode"] for x in rs]
    if all(m is None for m in sm):
        spring = "; no mode of the loop is link 1's spring mode"
    else:
        grow = [x for x, m in zip(s, sm, strict=True) if m and m["rate_per_s"] > 0]
        spring = ("; the spring mode grows at k1 × " + ", ".join(f"{x:g}" for x in grow)
                  if grow else "; the spring mode decays at every stiffness")
    return f"{where} ({certified}){trend}; {dom}{link1}{spring}."


def _modes_table(mech: dict) -> list[str]:
    out = ["**Where the dominant modes live** (nominal k1 and rate, each loop's own gains; "
           "the eigenvalue of largest modulus):\n",
           "| case | loop | point | ρ | eigenvalue | ln|λ| / L (1/s) | |arg λ| / L (rad/s) "
           "| lives in | shares plant / observer / controller / u(k−1) | plant share per "
           "output | top states |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for stem, by in mech["modes"].items():
        fig = mech["conditions"]["cases"][stem]["figure"]
        for lb, pts in by.items():
            for pt, d in pts.items():
                for m in d["modes"][:1]:
                    sh = m["shares"]
                    e = m["eigenvalue"]
                    top = ", ".join(f"{n} {p:.2f}" for n, p in m["top_states"])
                    rest = ("" if (d.get("residual") or 0.0) < 1e-6 else
                            f" (no exact rest point: residual {d['residual']:.1e})")
                    out.append(f"| {fig} | `{lb}` | {pt}{rest} | {_rho_cell(d)} | "
                               f"{e[0]:.5f}{e[1]:+.5f}j | {m['rate_per_s']:+.3g} | "
                               f"{m['freq_rad_s']:.3g} | {m['lives_in']} "
                               f"{sh[m['lives_in']]:.2f} | "
                               + " / ".join(f"{sh[b]:.2f}" for b in BLOCKS)
                               + " | " + ", ".join(f"{o} {v:.2f}" for o, v in
                                                   m["plant_by_output"].items())
                               + f" | {top} |")
    out.append("")
    out += _modes_text(mech)
    return out


def _rho_cell(d: dict) -> str:
    """out: "1.06657 (undecided)" — the radius with its certified verdict — or "—" without a
    rest point (docs/theory.md §14)."""
    return "—" if d["radius"] is None else f"{d['radius']:.5f} ({d.get('verdict', '?')})"


def _modes_text(mech: dict) -> list[str]:
    out = []
    for stem, by in mech["modes"].items():
        fig = mech["conditions"]["cases"][stem]["figure"]
        if PRINTED not in by:
            continue
        d = by[PRINTED]
        for pt in d:
            m = d[pt]["modes"][0]
            out.append(f"- {fig}, the printed design at the {pt}: its dominant mode "
                       f"(modulus {m['modulus']:.5f}, "
                       f"{m['rate_per_s']:+.3g} /s at {m['freq_rad_s']:.3g} rad/s) lives in "
                       f"the {m['lives_in']} ({m['shares'][m['lives_in']]:.2f}), "
                       + _spread(m["shares"]) + f"; it is {_dominant_kind(m)}.")
    out += _memory_text(mech)
    out.append("")
    return out


def _memory(sh: dict) -> float:
    """out: the share of the TDE's memory of its last input: u(k−1) and the controller's
    state ([u(k−1), b̄(k−1)] for IOLTDC; none for IOLC)."""
    return sh.get("controller", 0.0) + sh.get("u(k-1)", 0.0)


def _memory_text(mech: dict) -> list[str]:
    out = []
    for stem, by in mech["modes"].items():
        fig = mech["conditions"]["cases"][stem]["figure"]
        mem = {lb: _memory(d["start"]["modes"][0]["shares"]) for lb, d in by.items()
               if "start" in d and d["start"]["modes"]}
        kind = {lb: d["observer"].get("kind")
                for lb, d in mech["conditions"]["cases"][stem]["loops"].items()}
        paper = [lb for lb in mem if kind.get(lb) == "tdo"]
        rest = [lb for lb in mem if kind.get(lb) != "tdo"]
        if not paper or not rest:
            continue
        rank = sorted(mem, key=mem.get, reverse=True)
        lo, hi = min(mem[lb] for lb in paper), max(mem[lb] for lb in rest)
        out.append(f"- {fig}, the share of u(k−1) and the controller's state (what the loop "
                   f"keeps of its last input: the time delay estimate's [u(k−1), b̄(k−1)], "
                   f"docs/theory.md §9.3; the held torque the input-aware TDO's b̄u reads) in "
                   f"each loop's dominant mode at the start: "
                   + ", ".join(f"`{lb}` {mem[lb]:.2f}" for lb in rank) + " — the paper-form "
                   + (f"TDO's loops hold more of it (≥ {lo:.2f}) than any other (≤ {hi:.2f})."
                      if lo > hi else
                      f"TDO's loops do not stand out (theirs ≥ {lo:.2f}, another's up to "
                      f"{hi:.2f})."))
    ch = mech.get("chain", {})
    if all(ch.get(f, {}).get("mode") for f in ("paper", "input-aware")):
        a, b = (_memory(ch[f]["mode"]["shares"]) for f in ("paper", "input-aware"))
        out.append(f"- On the chain of integrators (best designs below): u(k−1)'s share in "
                   f"the dominant mode is {a:.2f} with the paper-form TDO and {b:.2f} with the "
                   f"input-aware one — " + ("the TDE's memory takes part in the paper form's "
                                            "mode and not in the input-aware one's."
                                            if a >= 0.05 > b else
                                            "no such contrast at this threshold (0.05)."))
    return out


def _spread(sh: dict) -> str:
    big = [b for b in BLOCKS if sh[b] >= 0.1]
    return ("a mode of the closed loop as a whole (blocks with ≥ 0.1: "
            + ", ".join(f"{b} {sh[b]:.2f}" for b in big) + ")" if len(big) > 1
            else "a mode of that block alone")


def _structure_text(mech: dict) -> list[str]:
    ch = mech["chain"]
    g = ch["grid"]
    out = ["**Structure, on the chain of integrators** (y⁽⁴⁾ = u, b̄ = b, IOLTDC, L = "
           f"{1e3 * g['L']:g} ms; error poles −ω rʲ, ω ∈ {_span(g['omega'])} rad/s, r ∈ "
           f"{g['ratio']}, every solution of the gain design; λ ∈ {g['lambda']}; "
           f"{g['designs']} admissible designs):\n"]
    for form in ("paper", "input-aware"):
        d = ch[form]
        at = d["at"] or {}
        edge = (f", at the grid's edge in {', '.join(d['at_edge'])}" if d["at_edge"] else "")
        out.append(f"- {form} TDO: best ρ {d['best_radius']:.5f} ({d['rate_per_s']:+.3g} /s) "
                   f"at ω {at.get('omega', math.nan):.3g}, r {at.get('ratio', math.nan):g}, "
                   f"solution {at.get('pick', '—')}, λ {at.get('lambda', math.nan):g}{edge}; "
                   f"stable at {d['stable']} of {d['evaluated']} (design, λ) pairs — "
                   + ("no design of the grid stabilises it." if d["stable"] == 0 else
                      "every design of the grid stabilises it." if d["stable"] == d["evaluated"]
                      else "some designs stabilise it."))
    out.append("")
    fam = mech.get("family", {})
    if fam:
        out.append("**The input-aware TDO on the arm, by controller** (the tuner's pole family "
                   "— ratio, slowest pole, design solution — × tracking-pole scale, at the "
                   "start, model scale 1"
                   + ("" if any(f["stats"].get("unevaluated") for f in fam.values()) else
                      ", every admissible candidate evaluated") + "):\n")
        for stem, f in fam.items():
            out.append(_family_line(stem, f))
        out.append(_family_verdict(fam))
        out.append("")
    return out


def _family_line(stem: str, f: dict) -> str:
    b = f["best"]
    if b is None:
        return f"- `{stem}` ({f['controller'].upper()}): no admissible candidate evaluated."
    ax = ", ".join(f"{k.split('.')[-1]} {v:.4g}" for k, v in b["values"].items())
    m = b["modes"][0]
    edge = f["stats"].get("at_edge") or []
    ax += f", at the searched range's edge in {', '.join(edge)}" if edge else ""
    grid = "; ".join(f"{k.split('.')[-1]} ∈ {{{', '.join(f'{x:.3g}' for x in g)}}}"
                     for k, g in f["axes"].items())
    return (f"- `{stem}` ({f['controller'].upper()}; grid {grid}): printed gains ρ "
            f"{f['printed_radius']:.5f};"
            f" best ρ {b['radius']:.5f} ({b['rate_per_s']:+.3g} /s; {ax}); stable at "
            f"{f['stable']} of {f['evaluated']} candidates"
            + (f" ({f['stats']['unevaluated']} not reached within the budget)"
               if f["stats"].get("unevaluated") else "") + "; the best's dominant mode lives in "
            f"the {m['lives_in']} ({m['shares'][m['lives_in']]:.2f}; top states "
            + ", ".join(f"{n} {p:.2f}" for n, p in m["top_states"]) + ").")


def _family_verdict(fam: dict) -> str:
    best = {f["controller"]: f["best"]["radius"] for f in fam.values() if f["best"]}
    if "iolc" not in best:
        return ""
    b = best["iolc"]
    other = best.get("ioltdc")
    tail = "" if other is None else f"; under IOLTDC {other:.5f}"
    f = next(f for f in fam.values() if f["controller"] == "iolc")
    m = f["best"]["modes"][0]
    where = (f" Its best loop's dominant mode lives in the observer "
             f"({m['shares']['observer']:.2f}): the input-aware TDO's b̄u term carries IOLC's "
             f"u = (v − a(ẑ))/b̄, that is −a(ẑ), back into the observer."
             if m["lives_in"] == "observer" else
             f" Its best loop's dominant mode lives in the {m['lives_in']} "
             f"({m['shares'][m['lives_in']]:.2f}), not in the observer.")
    if b >= 1 and f["stats"].get("unevaluated"):
        return (f"Under IOLC none of the {f['evaluated']} candidates reached is stable (best "
                f"{b:.5f}{tail}); {f['stats']['unevaluated']} were not reached, so this "
                f"search does not decide whether the form suits IOLC.{where}")
    if b >= 1:
        return (f"Under IOLC no candidate of the family is stable (best {b:.5f}{tail}): the "
                f"input-aware form is unsuited to IOLC on this arm.{where}")
    return (f"Under IOLC the family reaches ρ {b:.5f}{tail}: the input-aware TDO can be "
            f"stabilised under IOLC on this arm at the start, so it is not unsuited there by "
            f"this measure.{where}")


# --- figures --------------------------------------------------------------------------------

def _fig_rate(mech: dict, out: Path) -> Path:
    from tdo_mj.apps.reproduce import figures as F

    plt = F.plt
    cases = list(mech["rates"])
    fig, axes = plt.subplots(2, len(cases), figsize=(5.5 * len(cases), 7), squeeze=False,
                             sharex=True)
    for j, stem in enumerate(cases):
        for lb, rs in mech["rates"][stem].items():
            x = [r["rate_hz"] / 1e3 for r in rs]
            axes[0, j].plot(x, [r["worst"] for r in rs], "o-", ms=3, lw=1.2, label=lb)
            axes[1, j].plot(x, [r["rate_per_s"] for r in rs], "o-", ms=3, lw=1.2, label=lb)
        axes[0, j].axhline(1.0, color="k", lw=0.8, ls=":")
        axes[1, j].axhline(0.0, color="k", lw=0.8, ls=":")
        axes[0, j].set_title(f"{mech['conditions']['cases'][stem]['figure']} case ({stem})",
                             fontsize=9)
        axes[0, j].set_ylabel("worst spectral radius ρ")
        axes[1, j].set_ylabel("ln ρ / L (1/s)")
        axes[1, j].set_yscale("symlog", linthresh=1.0)
        axes[1, j].set_xlabel("control rate (kHz)")
        for ax in axes[:, j]:
            ax.set_xscale("log")
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7)
    return F.save(fig, out / FIG_RATE, "Linearised loop (start, target) against the control rate")


def _fig_stiffness(mech: dict, out: Path) -> Path:
    from tdo_mj.apps.reproduce import figures as F

    plt = F.plt
    cases = list(mech["stiffness"])
    fig, axes = plt.subplots(2, len(cases), figsize=(5.5 * len(cases), 7), squeeze=False,
                             sharex="col")
    for j, stem in enumerate(cases):
        st = mech["stiffness"][stem]
        s = [o["scale"] for o in st["omega"]]
        for lb, rs in st["loops"].items():
            axes[0, j].plot(s, [x["radius"] for x in rs], "o-", ms=3, lw=1.2, label=lb)
            l1 = [np.nan if x["link1_largest"] is None else x["link1_largest"]["rate_per_s"]
                  for x in rs]
            axes[1, j].plot(s, l1, "o-", ms=3, lw=1.2, label=lb)
        axes[0, j].axhline(1.0, color="k", lw=0.8, ls=":")
        axes[1, j].axhline(0.0, color="k", lw=0.8, ls=":")
        axes[0, j].set_ylabel("spectral radius ρ at the start")
        axes[1, j].set_ylabel("link 1's largest mode: ln|λ| / L (1/s)")
        axes[1, j].set_yscale("symlog", linthresh=1.0)
        axes[0, j].set_title(f"{mech['conditions']['cases'][stem]['figure']} case ({stem})",
                             fontsize=9)
        for ax in axes[:, j]:
            ax.set_xscale("log", base=2)
            ax.set_xticks(s, [f"{v:g}\n{o['omega']:.0f}" for v, o in
                              zip(s, st["omega"], strict=True)])
            ax.grid(alpha=0.3, which="both")
        axes[1, j].set_xlabel("k1 scale / link 1 spring ω (rad/s)")
    axes[0, 0].legend(fontsize=7)
    return F.save(fig, out / FIG_STIFF, "Linearised loop at the start (x2 = π/2) against "
                  "link 1's stiffness")


# --- helpers --------------------------------------------------------------------------------

def _khz(r: float) -> str:
    return f"{r / 1e3:g} kHz"


def _seq(v: list, fmt: str) -> str:
    """out: the values joined by arrows, "no rest point" for a missing one (docs/theory.md
    §14.5)."""
    return " → ".join("no rest point" if x is None else format(x, fmt) for x in v)


def _span(v: list) -> str:
    return f"{min(v):.3g} … {max(v):.3g}" if v else "—"


def _poles(p) -> str:
    if not p:
        return "—"
    vals = sorted({float(x) for x in p})
    return f"{vals[0]:g} ×{len(p)}" if len(vals) == 1 else str([float(x) for x in p])


def _entry(e: dict) -> str:
    g = e.get("gains")
    if isinstance(g, dict) and "poles" in g:
        pp = g["poles"][0]
        return (f"{e['kind']}, error poles {_span([abs(x) for x in pp])} rad/s (×{len(pp)}), "
                f"solution {g.get('pick', 0)}")
    if g is not None:
        return f"{e['kind']}, gains {g if isinstance(g, str) else 'K, α given'}"
    rest = {k: v for k, v in e.items() if k != "kind"}
    return e["kind"] + (f", {json.dumps(rest)}" if rest else "")


__all__ = ["section", "write"]
