"""The shipped tuned scenarios ``scenarios/<case>-tuned.yaml`` (docs/theory.md §13.3): each
paper case with its TDO gains, its other estimators' parameters and its tracking poles found by
``tdo-mj tune`` over the paper's two model conditions (controller model scale 0.7 and 1), so
that one set of gains serves a case with and without modelling error.

``python -m tdo_mj.apps.reproduce.tuned [CASE …]`` rewrites them (≈ 2–4 min a case on a 2-core
machine); the search is deterministic, so the files come out the same.
"""

import argparse
import math
import re
import sys
import tempfile
from pathlib import Path

import yaml

from tdo_mj.apps import tune as T
from tdo_mj.apps.cases import TWINS
from tdo_mj.base.errors import UserError
from tdo_mj.base.paths import SCENARIOS
from tdo_mj.core import scenario

MODEL_SCALES = (0.7, 1.0)  # the paper's conditions: exact model, 30 % modelling error

# case → the variants tuned, in order, and the estimators added to the shipped variants,
# with their starting parameters. One protocol for every case: the tracking poles are tuned on
# the true-state loop (the benchmark every claim compares with), then each estimator for
# those poles — the controller first, then the observers, as a separation-style design does.
# The added estimators are the comparison's best (docs/reproduction/compare/COMPARE.md): under
# IOLTDC/TDC the input-aware ones (a model-free estimator feeding time delay estimation is
# unstable there, docs/theory.md §9.3), under IOLC the EKF and the Kalman filter.
_IOLC = (("oracle", "tdo", "tdo-ia", "ekf", "kalman"),
         ({"name": "ekf", "observer": {"kind": "ekf"}},
          {"name": "kalman", "observer": {"kind": "kalman", "q": 1.0e17}}))
_TDE = (("oracle", "tdo-ia", "tdo", "ekf", "eso-ia"),
        ({"name": "ekf", "observer": {"kind": "ekf"}},
         {"name": "eso-ia", "observer": {"kind": "eso-ia", "omega": 1500}}))
PLAN = {"flexarm-iolc-paper": _IOLC, "flexarm-ioltdc-paper": _TDE,
        "scara-tdc-paper": (("oracle", "tdo-ia", "tdo", "ekf", "eso-ia"), _TDE[1])}
# A case with modelling error is its twin's tuned file with the twin's controller model scale
# changed: the search over MODEL_SCALES does not depend on the scenario's own model scale
# (every candidate is scored at each of MODEL_SCALES), so tuning it again finds the same
# (the pairs: tdo_mj.apps.cases.TWINS).


def path_of(case: str) -> Path:
    """out: the tuned scenario file of a paper case."""
    return SCENARIOS / f"{case}-tuned.yaml"


def start_doc(case: str) -> dict:
    """out: the shipped scenario's document with the added estimators, its name and
    description marking it tuned, the model given by absolute path (for a temporary copy)."""
    src = SCENARIOS / f"{case}.yaml"
    _, d = scenario.read_yaml(src)
    d["name"] = f"{case}-tuned"
    added = " and ".join(v["name"] for v in PLAN[case][1])
    d["description"] = (f"the {case} case, the {added} variants added, with gains found by "
                        f"`tdo-mj tune` over controller model scales 0.7 and 1 "
                        f"(docs/theory.md §13.3): " + d["description"])
    d["plant"]["model"] = str(scenario.resolve(d["plant"]["model"], src.parent).resolve())
    d["variants"] = list(d["variants"]) + [dict(v) for v in PLAN[case][1]]
    return d


def make(case: str, progress: bool = True) -> Path:
    """in: a paper case (a key of PLAN or TWINS).  out: the written tuned scenario's path."""
    if case in TWINS:
        return twin(case)
    if case not in PLAN:
        raise UserError(f"{case}: expected one of {', '.join([*PLAN, *TWINS])}")
    with tempfile.TemporaryDirectory() as tmp:
        start = Path(tmp) / f"{case}.yaml"
        start.write_text(yaml.safe_dump(start_doc(case), allow_unicode=True,
                                        sort_keys=False), encoding="utf-8")
        res = T.tune_many(start, list(PLAN[case][0]), model_scales=MODEL_SCALES,
                          progress=progress)
        return T.write(res, start, path_of(case), label=f"python -m tdo_mj.apps.reproduce.tuned "
                                                           f"{case}", name=f"{case}-tuned")


def twin(case: str) -> Path:
    """in: a case of TWINS.  out: its tuned file's path, written with :func:`twin_text`."""
    out = path_of(case)
    out.write_text(twin_text(case), encoding="utf-8")
    return out


def twin_text(case: str) -> str:
    """in: a case of TWINS.  out: its tuned file's text: its twin's tuned file with the name,
    description and controller model scale of the case's own scenario (UserError when the
    twin's tuned file is missing)."""
    src = path_of(TWINS[case])
    if not src.exists():
        raise UserError(f"{src}: missing; make {TWINS[case]} first")
    _, own = scenario.read_yaml(SCENARIOS / f"{case}.yaml")
    head = "".join(ln for ln in src.read_text(encoding="utf-8").splitlines(True)
                   if ln.startswith("#"))
    _, d = scenario.read_yaml(src)
    d["name"] = f"{case}-tuned"
    d["description"] = (f"the {case} case with the tuned gains of {src.name} (tuned over "
                        f"controller model scales 0.7 and 1, docs/theory.md §13.3): "
                        + own["description"])
    d["controller"]["model_scale"] = own["controller"]["model_scale"]
    note = (f"# {case}: the tuned file of {TWINS[case]} with controller.model_scale "
            f"{own['controller']['model_scale']} (python -m tdo_mj.apps.reproduce.tuned {case})\n")
    return note + head + yaml.safe_dump(d, allow_unicode=True, sort_keys=False, width=100,
                                        default_flow_style=None)


BLOCK = re.compile(r"^# variant (\S+), by `")
ROW = re.compile(r"^#\s+(start|path\d+%|target)\s+y=")
WORST = re.compile(r"(worst spectral radius of the linearised loop )\S+ at \S+, model_scale \S+")


def scored(path: Path, variant: str) -> tuple:
    """in: a tuned file, one of its variants.  out: (tune's Setup, the Candidate of the
    file's own entries) with its radius, uncertainty and verdict at every pose and model
    scale of MODEL_SCALES — tune's own scoring (docs/theory.md §13, §14)."""
    st = T.setup(path, variant, MODEL_SCALES, 15)
    c = T.candidate(st, {})
    order = [(i, s) for s in st.scales for i in range(len(st.poses))]
    T.evaluate(st, c, order, math.inf, T.Budget(len(order)))
    return st, c


def rescored_text(case: str) -> str:
    """in: a case of PLAN.  out: its tuned file's text with every stated radius, uncertainty
    and verdict (and each variant's worst radius) computed anew for the gains the file holds
    — for a change of the linearisation that leaves the search's picks as they are."""
    path, out, rows = path_of(case), [], []
    for ln in path.read_text(encoding="utf-8").splitlines(True):
        if m := BLOCK.match(ln):
            st, c = scored(path, m.group(1))
            rows = T.radius_rows(st, c)
        elif ln.startswith("#   radius ρ"):
            ln = T.RADII_HEAD + "\n"
        elif WORST.search(ln):
            worst = f"{c.worst:.6f} at {c.where[0]}, model_scale {c.where[1]:g}"
            ln = WORST.sub(lambda w, worst=worst: w.group(1) + worst, ln)
        elif ROW.match(ln) and rows:
            ln = rows.pop(0) + "\n"
        elif ln.startswith("# radii computed by "):
            from tdo_mj.base import provenance

            ln = f"# radii computed by {provenance.made_with()}\n"
        out.append(ln)
    return "".join(out)


CELL = re.compile(r"m=([0-9.]+): ([0-9.]+|inf) ±(\S+) (stable|unstable|undecided|no rest point"
                  r"|failed)")
ROW_POSE = re.compile(r"^#\s+(start|path\d+%|target)\s+y=\[[^]]*\]\s+(.*)$")
VERDICT_ORDER = ("stable", "unstable", "undecided", "no rest point", "failed")
README = SCENARIOS.parent / "README.md"
_README_BLOCK = re.compile(r"(<!-- BEGIN generated by `python -m tdo_mj.apps.reproduce.tuned "
                           r"--readme`[^>]*-->\n)(.*?)(<!-- END generated -->)", re.S)


def stated(path: Path) -> dict:
    """in: a tuned file.  out: {(variant, pose, model scale): (radius, its uncertainty,
    verdict)} from its comment blocks (what :func:`rescored_text` wrote)."""
    out, v = {}, None
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if m := BLOCK.match(line):
            v = m.group(1)
        elif (m := ROW_POSE.match(line)) and v is not None:
            for s, r, e, verdict in CELL.findall(m.group(2)):
                out[(v, m.group(1), float(s))] = (float(r), float(e), verdict)
    return out


def verdict_table(paths: list[Path]) -> str:
    """out: the README's table of the tuned files' certified verdicts: per file and variant,
    how many of its pose × model-scale points are stable / unstable / undecided / without a
    rest point, with the range of the radius at each (from the files' comments)."""
    L = ["| tuned file | variant | " + " | ".join(VERDICT_ORDER[:4]) + " |",
         "|---|---|" + "---|" * 4]
    for p in paths:
        st = stated(p)
        for v in dict.fromkeys(k[0] for k in st):
            by: dict[str, list[float]] = {}
            for (vv, _, _), (r, _, verdict) in st.items():
                if vv == v:
                    by.setdefault(verdict, []).append(r)
            cells = [_range(by.get(w)) for w in VERDICT_ORDER[:4]]
            L.append(f"| `{p.name}` | `{v}` | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def _range(rs: list[float] | None) -> str:
    if not rs:
        return "—"
    lo, hi = min(rs), max(rs)
    span = f"{lo:.6g}" if f"{lo:.6g}" == f"{hi:.6g}" else f"{lo:.6g}–{hi:.6g}"
    return f"{len(rs)}: {span}"


def rendered_readme(text: str) -> str:
    """in: the README's text.  out: it with the tuned files' verdict table rewritten."""
    if not _README_BLOCK.search(text):
        raise ValueError("README.md: no block generated by tdo_mj.apps.reproduce.tuned --readme")
    table = verdict_table([path_of(c) for c in PLAN])  # the error30 twins repeat these
    return _README_BLOCK.sub(lambda m: m.group(1) + table + m.group(3), text, count=1)


def main(argv: list[str]) -> int:
    """in: ``[--rescore] [--readme] [CASE …]`` (no case: all).  Writes each case's tuned
    file (tuned anew, or with ``--rescore`` its stated radii computed anew), then the
    README's verdict table (``--readme`` alone: only the table); out: the exit status."""
    ap = argparse.ArgumentParser(prog="python -m tdo_mj.apps.reproduce.tuned",
                                 description="tune the paper cases' files anew (minutes "
                                 "each), or rescore their stated radii; then the README's "
                                 "verdict table")
    ap.add_argument("cases", nargs="*", metavar="CASE",
                    help=f"of {', '.join([*PLAN, *TWINS])} (default: all)")
    ap.add_argument("--rescore", action="store_true", help="compute the stated radii anew")
    ap.add_argument("--readme", action="store_true", help="alone: only the README's table")
    args = ap.parse_args(argv)
    unknown = [c for c in args.cases if c not in (*PLAN, *TWINS)]
    if unknown:
        ap.error(f"CASE: expected some of {', '.join([*PLAN, *TWINS])}, got {unknown[0]!r}")
    if args.readme and not args.rescore and not args.cases:
        README.write_text(rendered_readme(README.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    rescore = args.rescore
    for case in args.cases or [*PLAN, *TWINS]:
        if rescore and case in PLAN:
            path_of(case).write_text(rescored_text(case), encoding="utf-8")
            print(f"rescored {path_of(case)}")
        else:
            print(f"wrote {make(case)}")
    README.write_text(rendered_readme(README.read_text(encoding="utf-8")), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
