"""A verdict for each of the paper's five claims (docs/theory.md §8), computed from the
measured metrics by the criteria below — the same text goes into REPORT.md.

Each claim splits into a primary part (a), about the TDO, and secondary parts (b, c). A
part is checked in every configuration of its case (backend × initial state) and for
each TDO form ("tdo": the paper's; "tdo-ia": the input-aware form of docs/theory.md §9).

- **reproduced**: every part holds in every configuration with the paper's TDO;
- **partly**: (a) holds with the paper's TDO in some configurations only, or only with the
  input-aware TDO, or (a) holds and a secondary part fails somewhere;
- **not reproduced**: (a) fails in every configuration with both TDO forms.

Each claim gets two verdicts by these criteria: with the printed gains (the shipped
``scenarios/<stem>.yaml``) and with tuned gains (``scenarios/<stem>-tuned.yaml``, written by
``tdo-mj tune``, docs/theory.md §13), the tuned runs made in the same configurations with
the same variants. A claim whose tuned file is missing is **not judged** with tuned gains.

Where a run diverges, when it does depends on round-off: the same variant is run on both
backends, each from the start as given and from that start with every link angle moved by
a tiny fixed amount, and the run is reported as unstable with the spread of those
divergence times — never as one time.
"""

from dataclasses import dataclass, field

from tdo_mj.apps.cases import PAPER
from tdo_mj.apps.reproduce.runs import PERTURB, Outcome, Run
from tdo_mj.base.paths import shown

CLOSE_REL, CLOSE_ABS = 0.25, 0.005  # "≈ true states": RMS within 25 % + 5 mrad
FOLLOW_FRAC = 0.10  # "follows the desired response": RMS ≤ 10 % of the step
BARELY_REL = 0.25  # "barely changes": RMS within 25 % of the no-error case

CRITERIA = {
    1: ["(a) TDO ≈ true states: the TDO run completes and its tracking RMS on each link is "
        f"within {CLOSE_REL:.0%} (+{CLOSE_ABS * 1e3:g} mrad) of the true-state run's",
        "(b) numerical differentiation is more oscillatory: it diverges, or its overshoot "
        "exceeds the TDO run's on a link"],
    2: ["(a) with 30 % model error, TDO ≈ true states (as in claim 1)",
        "(b) numerical differentiation deviates more: it diverges, or its tracking RMS "
        "exceeds the TDO run's on a link",
        "(c) all slower with more overshoot: the true-state run's settling time or "
        "overshoot is larger than without model error on a link"],
    3: [f"(a) TDO and true states follow the desired response: both complete with tracking "
        f"RMS ≤ {FOLLOW_FRAC:.0%} of the step on each link",
        "(b) numerical differentiation oscillates: it diverges, or its overshoot exceeds "
        "the TDO run's by 5 points on a link"],
    4: [f"(a) TDO and true states barely change under 30 % model error: both complete with "
        f"tracking RMS within {BARELY_REL:.0%} (+{CLOSE_ABS * 1e3:g} mrad) of the no-error "
        f"case on each link",
        "(b) numerical differentiation diverges"],
    5: ["(a) TDO slightly better in overshoot and rise time: the TDO run completes with "
        "overshoot and rise time no larger than numerical differentiation's on both joints",
        "(b) TDO estimates are smoother: its RMS error of velocity and acceleration (in the "
        "closed-loop run) is below numerical differentiation's"],
}


@dataclass
class Check:
    part: str
    config: str
    form: str
    holds: bool
    numbers: str


@dataclass
class Verdict:
    claim: int
    verdict: str  # reproduced | partly | not reproduced | not judged (no runs)
    why: str  # begins with the gains it is about ("with the printed gains: …")
    checks: list[Check] = field(default_factory=list)
    gains: str = "printed"  # or "tuned"
    about: str = ""  # which gains, in words: the head of ``why``

    @property
    def reason(self) -> str:
        """out: ``why`` without its head (the gains it is about)."""
        return self.why.removeprefix(f"{self.about}: ")


BACKEND_NAME = {"mujoco": "MuJoCo", "analytic": "analytic"}
START_NAME = {"paper": "printed", "rest": "at-rest"}


def _s(t: float) -> str:
    return f"{t:.6g} s"  # divergence times fall on ticks: this shows them whole


def _over(outs: list[Outcome]) -> str:
    """out: what a spread was taken over, e.g. "over MuJoCo / analytic × printed /
    perturbed start"."""
    bk = " / ".join(BACKEND_NAME.get(b, b) for b in dict.fromkeys(o.backend for o in outs))
    starts = [START_NAME.get(x, x) for x in dict.fromkeys(o.start for o in outs)]
    pert = any(o.perturbed for o in outs)
    if len(starts) == 1:
        st = f"{starts[0]} / perturbed start" if pert else f"{starts[0]} start"
    else:
        st = " / ".join(starts) + " starts" + (", each also perturbed" if pert else "")
    return f"over {bk} × {st}"


def unstable(outs: list[Outcome]) -> str:
    """in: a variant's outcomes over backends and starts, at least one diverged.
    out: "unstable (diverged between a s and b s over …)" with the least and greatest
    divergence time; where some runs completed, "diverged in k of n runs over … (between a s
    and b s; completed: …)"."""
    times = [o.diverged_at for o in outs if o.diverged_at is not None]
    lo, hi, every = min(times), max(times), len(times) == len(outs)
    when = (f"between {_s(lo)} and {_s(hi)}" if lo != hi else f"at {_s(lo)}" if
            len(times) == 1 else f"at {_s(lo)} in every run" if every else f"all at {_s(lo)}")
    over = _over(outs)
    if every:
        return f"unstable (diverged {when} {over})"
    done = ", ".join(f"{BACKEND_NAME.get(o.backend, o.backend)} "
                     f"{'perturbed' if o.perturbed else START_NAME.get(o.start, o.start)}"
                     for o in outs if o.diverged_at is None)
    return f"diverged in {len(times)} of {len(outs)} runs {over} ({when}; completed: {done})"


def _ok(m) -> bool:
    return not m["diverged"] and m.get("status", "complete") == "complete"


def _rms(m, o):
    return m["tracking"][o]["rms"]


def _num(v, unit: str = "") -> str:
    return "—" if v is None else f"{v:.3g}{unit}"


def _close(a, b, rel, absl) -> bool:
    return a is not None and b is not None and a <= b * (1 + rel) + absl


def _steps(run: Run) -> list[float]:
    t = run.sc.reference.target
    y0 = next(iter(run.traces.values())).y_true[0]
    return [abs(t[i] - y0[i]) for i in range(2)]


def _diverged(run: Run, v: str) -> str:
    """out: "completed", or the spread of the variant's divergence times (:func:`unstable`)."""
    m = run.metrics[v]
    if not m["diverged"]:
        return "completed"
    if v in run.spread:
        return unstable(run.spread[v])
    return f"unstable (diverged at {_s(m['diverged_at'])} in this run; no spread measured)"


def _part_checks(claim: int, run: Run, form: str, base: Run | None) -> list[tuple[str, bool, str]]:
    M = run.metrics
    outs = list(M["oracle"]["tracking"])
    t, a, nd = M[form], M["oracle"], M["numdiff"]
    s_t, s_nd = _diverged(run, form), _diverged(run, "numdiff")
    res = []
    if claim in (1, 2):
        ok = _ok(t) and all(_close(_rms(t, o), _rms(a, o), CLOSE_REL, CLOSE_ABS) for o in outs)
        res.append(("a", ok, f"{form} {s_t}; RMS " + ", ".join(
            f"{o} {_num(_rms(t, o))} vs true {_num(_rms(a, o))} rad" for o in outs)))
        if claim == 1:
            worse = nd["diverged"] or any((nd["tracking"][o]["overshoot_pct"] or 0) >
                                          (t["tracking"][o]["overshoot_pct"] or 0) for o in outs)
            res.append(("b", bool(worse), f"numdiff {s_nd}; overshoot " + ", ".join(
                f"{o} {_num(nd['tracking'][o]['overshoot_pct'], ' %')} vs {form} "
                f"{_num(t['tracking'][o]['overshoot_pct'], ' %')}" for o in outs)))
        else:
            worse = nd["diverged"] or any((_rms(nd, o) or 0) > (_rms(t, o) or 0) for o in outs)
            res.append(("b", bool(worse), f"numdiff {s_nd}; RMS " + ", ".join(
                f"{o} {_num(_rms(nd, o))} vs {form} {_num(_rms(t, o))}" for o in outs)))
            if base is not None:
                b = base.metrics["oracle"]
                slower = any(((a["tracking"][o]["settling_time_s"] or 1e9) >
                              (b["tracking"][o]["settling_time_s"] or 1e9)) or
                             ((a["tracking"][o]["overshoot_pct"] or 0) >
                              (b["tracking"][o]["overshoot_pct"] or 0)) for o in outs)
                res.append(("c", bool(slower), "true states: settling " + ", ".join(
                    f"{o} {_num(a['tracking'][o]['settling_time_s'], ' s')} vs "
                    f"{_num(b['tracking'][o]['settling_time_s'], ' s')}, overshoot "
                    f"{_num(a['tracking'][o]['overshoot_pct'], ' %')} vs "
                    f"{_num(b['tracking'][o]['overshoot_pct'], ' %')}" for o in outs)))
    elif claim == 3:
        steps = _steps(run)
        ok = _ok(t) and _ok(a) and all(
            (_rms(x, o) or 1e9) <= FOLLOW_FRAC * s for x in (t, a) for o, s in zip(outs, steps,
                                                                               strict=True))
        res.append(("a", ok, f"{form} {s_t}; RMS " + ", ".join(
            f"{o} {form} {_num(_rms(t, o))}, true {_num(_rms(a, o))} (step {s:.3g}) rad"
            for o, s in zip(outs, steps, strict=True))))
        osc = nd["diverged"] or any((nd["tracking"][o]["overshoot_pct"] or 0) >
                                    (t["tracking"][o]["overshoot_pct"] or 0) + 5 for o in outs)
        res.append(("b", bool(osc), f"numdiff {s_nd}"))
    elif claim == 4:
        bm = base.metrics if base is not None else None
        ok = bm is not None and _ok(t) and _ok(a) and _ok(bm[form]) and all(
            _close(_rms(x, o), _rms(bm[v], o), BARELY_REL, CLOSE_ABS) and
            _close(_rms(bm[v], o), _rms(x, o), BARELY_REL, CLOSE_ABS)
            for v, x in ((form, t), ("oracle", a)) for o in outs)
        res.append(("a", bool(ok), f"{form} {s_t}; RMS with / without model error: "
                    + ", ".join(f"{o} {form} {_num(_rms(t, o))} / "
                                f"{_num(_rms(bm[form], o)) if bm else '—'}, true "
                                f"{_num(_rms(a, o))} / {_num(_rms(bm['oracle'], o)) if bm else '—'}"
                                for o in outs)))
        res.append(("b", bool(nd["diverged"]), f"numdiff {s_nd}"))
    else:
        better = _ok(t) and all(
            (t["tracking"][o]["overshoot_pct"] or 0) <= (nd["tracking"][o]["overshoot_pct"] or 0)
            and (t["tracking"][o]["rise_time_s"] or 1e9) <=
            (nd["tracking"][o]["rise_time_s"] or 1e9) for o in outs)
        res.append(("a", bool(better), f"{form} {s_t}; overshoot / rise " + ", ".join(
            f"{o} {_num(t['tracking'][o]['overshoot_pct'], ' %')} / "
            f"{_num(t['tracking'][o]['rise_time_s'], ' s')} vs numdiff "
            f"{_num(nd['tracking'][o]['overshoot_pct'], ' %')} / "
            f"{_num(nd['tracking'][o]['rise_time_s'], ' s')}" for o in outs)))
        e_t, e_n = t["estimation_rms"], nd["estimation_rms"]
        keys = ["q1_dot", "q2_dot", "joint1_d2", "joint2_d2"]
        smooth = _ok(t) and all((e_t[k] or 1e99) < (e_n[k] or 1e99) for k in keys)
        res.append(("b", bool(smooth), "estimation RMS " + ", ".join(
            f"{k} {_num(e_t[k])} vs {_num(e_n[k])}" for k in keys)))
    return res


def judge(runs: list[Run], unavailable: dict[str, str] | None = None) -> list[Verdict]:
    """in: the runs of one set of gains (:func:`runs.run_all` or :func:`runs.run_tuned`),
    {case stem: why it has no runs} (:func:`runs.run_tuned`'s second value).  out: one
    Verdict per claim; "not judged" for a claim without runs (or whose no-error case,
    which claim 4 compares with, has none)."""
    unavailable = unavailable or {}
    gains = runs[0].gains if runs else "tuned"
    out = []
    for case in PAPER:
        mine = [r for r in runs if r.case == case]
        base_stem = PAPER[case.claim - 2].stem if case.claim in (2, 4) else None
        lacks = unavailable.get(case.stem) or ("no runs" if not mine else None)
        if lacks is None and case.claim == 4 and base_stem in unavailable:
            lacks = f"it compares with the no-error case, and {unavailable[base_stem]}"
        if lacks is not None:
            about = _gains_words(gains)
            out.append(Verdict(case.claim, "not judged", f"{about}: {lacks}", gains=gains,
                               about=about))
            continue
        checks: list[Check] = []
        for r in mine:
            base = None if base_stem is None else next(
                (b for b in runs if b.case.stem == base_stem and b.config == r.config), None)
            for form in ("tdo", "tdo-ia"):
                for part, holds, nums in _part_checks(case.claim, r, form, base):
                    checks.append(Check(part, r.label, form, holds, nums))
        v = _verdict(case.claim, checks, mine)
        if base_stem in unavailable:
            v.why += f"; (c) not checked: {unavailable[base_stem]}"
        out.append(v)
    return out


def _gains_words(gains: str, runs: list[Run] | None = None) -> str:
    """out: which gains a verdict is about, e.g. "with tuned gains (scenarios/….yaml)"."""
    if gains == "printed":
        return "with the printed gains"
    return f"with tuned gains ({shown(runs[0].sc.path)})" if runs else "with tuned gains"


def _verdict(claim: int, checks: list[Check], runs: list[Run]) -> Verdict:
    def holds(form, part, config=None):
        return [c.holds for c in checks if c.form == form and c.part == part and
                (config is None or c.config == config)]

    a_paper, a_ia = holds("tdo", "a"), holds("tdo-ia", "a")
    secondary = [c.holds for c in checks if c.form == "tdo" and c.part != "a"]
    n_cfg = len(a_paper)
    if all(a_paper) and all(secondary):
        v, why = "reproduced", "every part holds in every configuration with the paper's TDO"
    elif not any(a_paper) and not any(a_ia):
        v = "not reproduced"
        why = _reason(runs, "fails with both TDO forms in every configuration", checks)
    else:
        v = "partly"
        bits = []
        if any(a_paper):
            bits.append(f"(a) holds with the paper's TDO in {sum(a_paper)} of {n_cfg} "
                        f"configurations")
        else:
            bits.append("(a) fails with the paper's TDO everywhere")
        if any(a_ia):
            bits.append(f"holds with the input-aware TDO in {sum(a_ia)} of {n_cfg}")
        if not all(secondary):
            bits.append(f"secondary parts fail in {secondary.count(False)} of "
                        f"{len(secondary)} checks")
        why = _reason(runs, "; ".join(bits), checks)
    about = _gains_words(runs[0].gains, runs)
    return Verdict(claim, v, f"{about}: {why}", checks, runs[0].gains, about)


def _reason(runs: list[Run], head: str, checks: list[Check]) -> str:
    """Append what the measurements say about why the TDO falls short."""
    notes = [head]
    ia_done = [r for r in runs if not r.metrics["tdo-ia"]["diverged"]]
    failed = [c for c in checks if c.form == "tdo-ia" and c.part == "a" and not c.holds]
    if ia_done and failed:
        notes.append(f"the input-aware TDO completes {len(ia_done)} of {len(runs)} runs but "
                     f"misses (a) ({failed[0].config}: {failed[0].numbers})")
    div = [r for r in runs if r.metrics["tdo"]["diverged"]]
    if div:
        lins = [r.predicted("tdo") for r in runs if r.lin]
        radii = [x.radius for x in lins if x.radius is not None]  # no rest point: none (§14)
        certified = {x.verdict for x in lins} == {"unstable"}
        outs = spread_of(runs, "tdo")
        notes.append(f"the paper-form TDO diverges in {len(div)} of {len(runs)} runs"
                     + (f", {unstable(outs)}" if outs else "")
                     + (f"; its linearised loop has spectral radius up to {max(radii):.4f} at "
                        f"the target, " if radii else "; its linearised loop at the target: ")
                     + ("certified unstable there (docs/theory.md §9 finds the same for time "
                        "delay control on a chain of integrators)" if certified else
                        "verdicts " + ", ".join(sorted({x.verdict for x in lins}))
                        + " (docs/theory.md §14)"))
    return "; ".join(notes)


def spread_of(runs: list[Run], v: str) -> list[Outcome]:
    """out: every measured outcome of variant ``v`` over the runs' spreads (each once)."""
    seen, outs = set(), []
    for r in runs:
        sp = r.spread.get(v)
        if sp is not None and id(sp) not in seen:
            seen.add(id(sp))
            outs += sp
    return outs


def perturbation_words() -> str:
    """out: the perturbed start, in words."""
    return f"the same x(0) with {PERTURB:g} rad added to every link angle"
