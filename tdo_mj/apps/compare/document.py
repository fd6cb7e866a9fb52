"""The comparison written up: ``compare.json`` (every number and the conditions it was
measured under), ``COMPARE.md`` (the protocol and the tables, computed from that
document only) and the figures — one folder, written aside and renamed into place.
"""

import json
from pathlib import Path

import numpy as np

from tdo_mj.base import provenance, text
from tdo_mj.base.paths import shown

DERIV = "y⁽{}⁾"


def clean(v):
    """out: v as JSON: numpy values as Python ones, non-finite numbers as None."""
    if isinstance(v, dict):
        return {str(k): clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def json_doc(cfg, plants: dict, table: dict, tuned: dict, openloop: dict, closed: dict,
             cost: dict, notes: list, runtime_s: float) -> dict:
    """out: compare.json: the protocol, conditions (config, per robot its scenario, L,
    trajectories' references, seeds), every estimator's entry (tuned value applied) or why
    it was skipped, the tuning searches, open-loop, closed-loop and cost results."""
    from tdo_mj.apps.compare import PROTOCOL

    robots = {}
    for r, P in plants.items():
        sc = P.base
        robots[r] = {
            "scenario": sc.name, "L": sc.L, "degrees": list(sc.robot.degrees),
            "plant": {"model": shown(sc.plant.model), "backend": sc.plant.backend,
                      "physics_dt": sc.physics_dt, "n_sub": sc.n_sub(sc.physics_dt)},
            "outputs": list(sc.robot.outputs), "duration": sc.duration,
            "skip_s": cfg.skip(sc.duration), "controller": sc.controller.kind,
            "model_scale": sc.controller.model_scale,
            "sensor": {"resolver": None if sc.sensor.resolver is None else
                       {"counts_per_rev": sc.sensor.resolver.counts_per_rev,
                        "gear": sc.sensor.resolver.gear, "side": sc.sensor.resolver.side},
                       "noise_std": sc.sensor.noise_std},
            "trajectories": {n: {"set": s.set, "shape": s.shape, "reference": P.references[n]}
                             for n, s in P.shapes.items()},
            "estimators": {lb: {"kind": res.est.kind, "mode": res.est.mode,
                                "entry": res.entry, "skipped": res.skipped or None}
                           for lb, res in table[r].items()}}
    return clean({
        "protocol": PROTOCOL, "config": cfg.as_json(), "robots": robots, "tuning": tuned,
        "open_loop": openloop, "closed_loop": closed, "cost": cost,
        "notes": sorted(set(notes)), "runtime_s": runtime_s,
        "versions": dict(provenance.fingerprint())})


def summary(doc: dict) -> dict[str, list[dict]]:
    """out: per robot, per estimator that ran: its tuned value (None: not tuned), its
    open-loop score at the shipped sensor (mean over the evaluation trajectories), and how
    many of the robot's closed-loop cases it works in (docs/theory.md §17: completes,
    tracks, neither saturates nor chatters; of how many)."""
    out = {}
    for r, R in doc["robots"].items():
        cases = [c for c in doc["closed_loop"].values() if c["robot"] == r]
        rows = []
        for lb, e in R["estimators"].items():
            if e["entry"] is None:
                continue
            s = [v["score"][0] for v in doc["open_loop"].get(r, {}).get(lb, {}).values()]
            rows.append({"label": lb, "value": doc["tuning"].get(r, {}).get(lb, {}).get("value"),
                         "score": None if not s or None in s else float(np.mean(s)),
                         "works": _works(cases, lb), "cases": len(cases)})
        out[r] = rows
    return out


def _works(cases: list[dict], lb: str) -> int | None:
    """out: in how many cases estimator ``lb``'s loop works; None for a compare.json written
    before verdicts (its rows say only whether a run completed)."""
    rows = [c["variants"].get(lb, {}) for c in cases]
    if any("works" not in r and "error" not in r for r in rows if r):
        return None
    return sum(bool(r.get("works")) for r in rows)


def _summary(doc: dict) -> list[str]:
    L = ["## Summary", "",
         "Open-loop score at the shipped sensor (mean over the evaluation trajectories; lower "
         "is better) and closed-loop cases in which the loop works (completes, tracks, "
         "neither saturates nor chatters: docs/theory.md §17).", ""]
    S = summary(doc)
    labels = list(dict.fromkeys(x["label"] for rows in S.values() for x in rows))
    head = ["estimator"] + [f"{r} {c}" for r in S for c in ("tuned", "score", "closed loop")]
    rows = []
    for lb in labels:
        cells = [lb]
        for r in S:
            x = next((x for x in S[r] if x["label"] == lb), None)
            cells += (["—"] * 3 if x is None else
                      [text.cell(x["value"], ".4g"), text.cell(x["score"], ".2f"),
                       of_cases(x["works"], x["cases"])])
        rows.append(cells)
    return L + text.table(head, rows) + [""]


def given(doc: dict) -> dict[str, list[dict]]:
    """out: per robot, per estimator that ran, what it was given and what it gained (the
    evaluation trajectories, the shipped sensor): its score with the plant's exact model
    and with the model of the paper's error cases (``uses_model``: they differ), and d̂'s
    RMS error against y⁽ⁿ⁾(t − L) (the contract's instant, docs/theory.md §1) and against
    y⁽ⁿ⁾ at t. Empty for a compare.json written before these were measured."""
    out = {}
    for r, E in doc["open_loop"].items():
        rows = []
        for lb, e in E.items():
            runs = list(e.values())
            if not runs or any("model_error" not in v for v in runs):
                continue
            rows.append({"label": lb, "scale": runs[0]["model_error"]["scale"],
                         "score": _mean_or_none([v["score"][0] for v in runs]),
                         "score_model": _mean_or_none([v["model_error"]["score"]
                                                       for v in runs]),
                         "uses_model": any(v["model_error"]["score"] != v["score"][0]
                                           for v in runs),
                         "dn_lag": _pool([v["rms"][0][-1] for v in runs]),
                         "dn_t": _pool([v["rms_dn_at_t"][0] for v in runs])})
        if rows:
            out[r] = rows
    return out


def _mean_or_none(v: list) -> float | None:
    return None if None in v else float(np.mean(v))


def _pool(v: list) -> float | None:
    return None if None in v else float(np.sqrt(np.mean(np.square(v))))


def _given(doc: dict) -> list[str]:
    G = given(doc)
    if not G:
        return []
    scale = next(iter(G.values()))[0]["scale"]
    L = ["## What each estimator was given", "",
         "The open loop gives every estimator the plant's exact model (a model-based one "
         "builds on it). Beside it, the same runs with the controller's model scaled by "
         f"{scale:g}, as the paper's error cases have it: an estimator whose score moves "
         "uses the model, and the difference is what the exact model gave it. And d̂ scored "
         "against y⁽ⁿ⁾(t − L), the contract's instant, and against y⁽ⁿ⁾ at t with the same "
         "torque u(k − 1): the instant each estimate is closer to (evaluation trajectories, "
         "shipped sensor; scores averaged, RMS pooled).", ""]
    head = ["estimator", "score, exact model", f"score, model × {scale:g}", "uses the model",
            "y⁽ⁿ⁾ RMS vs t − L", "vs t", "closer to"]
    for r, rows in G.items():
        body = [[x["label"], text.cell(x["score"], ".2f"), text.cell(x["score_model"], ".2f"),
                 "yes" if x["uses_model"] else "no", text.cell(x["dn_lag"]), text.cell(x["dn_t"]),
                 _closer(x["dn_lag"], x["dn_t"])] for x in rows]
        near = sum(_closer(x["dn_lag"], x["dn_t"]) == "t − L" for x in rows)
        L += [f"### {r}", "", *text.table(head, body), "",
              f"d̂ closer to y⁽ⁿ⁾(t − L) than to y⁽ⁿ⁾(t): {near} of {len(rows)}; "
              f"the model moves the score of {sum(x['uses_model'] for x in rows)}.", ""]
    return L


def _closer(lag: float | None, at_t: float | None) -> str:
    """out: which instant an estimate is closer to: ``t − L``, ``t`` or ``—``."""
    if lag is None or at_t is None:
        return "—"
    return "t − L" if lag <= at_t else "t"


def markdown(doc: dict) -> str:
    """out: COMPARE.md, every number read from ``doc`` (compare.json)."""
    L = ["# Estimators compared under one protocol", "",
         "Written by `tdo-mj compare` (docs/theory.md §12.7); every number below is in "
         "`compare.json` with the conditions it was measured under.", "",
         "## The protocol", "", doc["protocol"], ""]
    L += (_summary(doc) + _conditions(doc) + _tuning(doc) + _open_loop(doc) + _given(doc)
          + _closed_loop(doc) + _cost(doc))
    if doc["notes"]:
        L += ["## Notes", ""] + [f"- {n}" for n in doc["notes"]] + [""]
    v = doc["versions"]
    made = (provenance.made_with(v) if "cpu" in v else  # a compare.json made before fingerprints
            f"tdo_mj {v['tdo_mj']}, MuJoCo {v['mujoco']}, {v.get('platform')}")
    L += [f"Computed in {doc['runtime_s']:.0f} s (wall clock); {made}.", ""]
    return "\n".join(L)


def _conditions(doc: dict) -> list[str]:
    cfg = doc["config"]
    L = ["## Conditions", "",
         f"Duration × {cfg['duration_scale']:g}; calibration seeds {cfg['calibration_seeds']}, "
         f"evaluation seeds {cfg['evaluation_seeds']}; sensor grid: resolutions "
         + ", ".join(f"2^{int(np.log2(c))}" for c in cfg["resolutions"]) + " counts/rev "
         "(joint side) × noise " + ", ".join(f"{s:g}" for s in cfg["noises"]) + " rad; tuner: "
         f"{cfg['tune_points']}-point log grid, {cfg['tune_rounds']} refinement(s) of "
         f"{cfg['tune_refine']} points.", ""]
    rows = []
    for r, R in doc["robots"].items():
        used = [lb for lb, e in R["estimators"].items() if e["entry"] is not None]
        skipped = [f"{lb} ({e['skipped']})" for lb, e in R["estimators"].items()
                   if e["entry"] is None]
        rows.append([r, R["scenario"], f"{1e3 * R['L']:g} ms", str(R["degrees"]),
                     f"{R['duration']:g} s (errors from {R['skip_s']:g} s)",
                     _sensor(R["sensor"]), ", ".join(used) or "—", "; ".join(skipped) or "—"])
    head = ["robot", "trajectories from", "L", "degrees", "duration", "shipped sensor",
            "estimators", "skipped"]
    L += [*text.table(head, rows), ""]
    return L


def _sensor(s: dict) -> str:
    """out: a scenario's sensor in words (resolver counts, gear, side; noise)."""
    r = s["resolver"]
    res = "exact" if r is None else (f"{r['counts_per_rev']} counts, {r['side']} side, gear "
                                     + "/".join(f"{g:g}" for g in r["gear"]))
    return res + ", noise " + "/".join(f"{v:g}" for v in s["noise_std"]) + " rad"


def _tuning(doc: dict) -> list[str]:
    L = ["## Tuning (calibration runs, shipped sensor)", "",
         "Score: the mean over outputs and derivatives of log(RMS error / RMS of the truth) "
         "— lower is better; −2.3 is a 10 % error on average (in the log).", ""]
    rows = []
    for r, T in doc["tuning"].items():
        for lb, t in T.items():
            if "key" in t:
                rows.append([r, lb, f"`{t['key']}`", f"[{t['lo']:g}, {t['hi']:g}]",
                             text.cell(t["value"], ".4g") + (" (range edge)" if t["edge"] else ""),
                             text.cell(t["score"]), str(len(t["tried"]))])
            else:
                rows.append([r, lb, "—", "—", "—", text.cell(t["score"]), "—"])
    return L + text.table(["robot", "estimator", "tune key", "range", "tuned value",
                       "calibration score", "values tried"], rows) + [""]


def _open_loop(doc: dict) -> list[str]:
    L = ["## Open-loop accuracy (evaluation runs)", ""]
    pts = doc["config"]["points"]
    for r, E in doc["open_loop"].items():
        R = doc["robots"][r]
        n = R["degrees"][0]
        trajs = list(next(iter(E.values()), {}))
        L += [f"### {r}: shipped sensor", "",
              "RMS error of each derivative (outputs pooled, seeds pooled) and the score.", ""]
        head = ["estimator"] + [f"{R['trajectories'][t]['shape']} {DERIV.format(j)}"
                                for t in trajs for j in range(1, n + 1)] + \
            [f"{R['trajectories'][t]['shape']} score" for t in trajs]
        rows = [[lb] + [text.cell(e[t]["rms"][0][j]) for t in trajs for j in range(n)]
                + [text.cell(e[t]["score"][0], ".2f") for t in trajs] for lb, e in E.items()]
        L += [*text.table(head, rows), ""]
        L += _slice(E, pts, trajs, r, "counts", "noise", 0.0, "resolution (noise 0)")
        L += _slice(E, pts, trajs, r, "noise", "counts", max(p["counts"] or 0 for p in pts),
                    "noise (finest resolution)")
    return L


def _slice(E: dict, pts: list, trajs: list, robot: str, along: str, fixed: str, value,
           title: str) -> list[str]:
    """A table over one axis of the grid, the other held: the score and the y⁽ⁿ⁾ RMS
    (mean / pooled over the evaluation trajectories)."""
    idx = [i for i, p in enumerate(pts) if p["counts"] is not None and p[fixed] == value]
    if len(idx) < 2:
        return []
    lab = [(f"2^{int(np.log2(pts[i]['counts']))}" if along == "counts" else
            f"{pts[i]['noise']:g}") for i in idx]
    rows_s, rows_d = [], []
    for lb, e in E.items():
        s = [[e[t]["score"][i] for t in trajs] for i in idx]
        d = [[e[t]["rms"][i][-1] for t in trajs] for i in idx]
        rows_s.append([lb] + [text.cell(_mean_or_none(v), ".2f") for v in s])
        rows_d.append([lb] + [text.cell(_pool(v)) for v in d])
    return [f"#### {robot}: score vs {title}", "", *text.table(["estimator", *lab], rows_s), "",
            f"#### {robot}: y⁽ⁿ⁾ RMS error vs {title}", "",
            *text.table(["estimator", *lab], rows_d), ""]


def _closed_loop(doc: dict) -> list[str]:
    if not doc["closed_loop"]:
        return []
    L = ["## Closed loop (paper cases, tuned values)", ""]
    for stem, c in doc["closed_loop"].items():
        outs = doc["robots"].get(c["robot"], {}).get("outputs", [])
        L += [f"### {stem}: {c['controller']['kind']}, model scale "
              f"{c['controller']['model_scale']:g}, {c['duration']:g} s", ""]
        head = ["estimator", "verdict"] + [f"{o} rms" for o in outs] + \
            [f"{o} overshoot %" for o in outs] + ["peak \\|u\\|", "settled \\|u\\|"]
        rows = []
        for lb, v in c["variants"].items():
            if "error" in v:
                rows.append([lb, f"failed: {v['error']}"] + ["—"] * (2 * len(outs) + 2))
                continue
            rows.append([lb, _verdict(v)] + [text.cell(x) for x in v["tracking_rms"]]
                        + [text.cell(x) for x in v["overshoot_pct"]]
                        + ["/".join(text.cell(x) for x in v["u_peak"]),
                           "/".join(text.cell(x) for x in v.get("u_settled") or [None])])
        L += [*text.table(head, rows), ""]
    return L


def of_cases(k: int | None, n: int) -> str:
    """out: ``k/n`` (— when there are no cases or no verdicts)."""
    return "—" if not n or k is None else f"{k}/{n}"


def _verdict(v: dict) -> str:
    """out: a closed-loop row's verdict cell: works, diverged @ t, or its problems (a row of
    a compare.json written before verdicts: its status)."""
    if v["status"] == "diverged":
        return f"diverged @ {v['diverged_at']:g} s"
    if "works" not in v:
        return v["status"]
    return "works" if v["works"] else ", ".join(v["problems"])


def _cost(doc: dict) -> list[str]:
    L = ["## Cost (µs per update, this machine)", ""]
    robots = list(doc["cost"])
    if not robots:
        return []
    labels = list(dict.fromkeys(lb for r in robots for lb in doc["cost"][r]["estimators"]))
    B = doc["cost"][robots[0]]["batch"]
    head = ["estimator"] + [f"{r} B=1" for r in robots] + [f"{r} per lane, B={B}"
                                                           for r in robots]
    rows = []
    for lb in labels:
        cells = [doc["cost"][r]["estimators"].get(lb, {}) for r in robots]
        rows.append([lb] + [text.cell(c.get("B1_us")) for c in cells]
                    + [text.cell(c.get("per_lane_us")) for c in cells])
    rows.append(["mj_step (one physics step)"] + [text.cell(doc["cost"][r]["mj_step_us"])
                                                  for r in robots] + [""] * len(robots))
    rows.append(["mj_step × steps per control period"] +
                [text.cell(doc["cost"][r]["mj_step_us"] * doc["cost"][r]["n_sub"]) for r in robots]
                + [""] * len(robots))
    return L + text.table(head, rows) + [""]


def write(out: Path, doc: dict) -> tuple[Path, list[Path], list[str]]:
    """in: the output folder, compare.json's document.  out: (the folder, its files, a note
    when the figures were skipped). Everything goes into ``.<name>.partial-<pid>`` beside
    it first, which then replaces the folder whole (:class:`tdo_mj.base.atomic.Folder`; a failed
    write is a UserError, the previous folder kept)."""
    import importlib.util

    from tdo_mj.base.atomic import Folder

    out = Path(out)
    note = []
    with Folder(out) as tmp:  # dead runs' leftovers swept; removed on any failure
        figs = []
        if importlib.util.find_spec("matplotlib") is None:
            note = ["figures skipped: they need matplotlib, pip install 'tdo-mj[report]'"]
        else:
            from tdo_mj.apps.compare import figures

            figs = figures.draw(doc, tmp)
        doc["figures"] = [f.name for f in figs]
        (tmp / "compare.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
        text = markdown(doc) + "".join(f"\n![{f.stem}]({f.name})\n" for f in figs)
        (tmp / "COMPARE.md").write_text(text)
    files = [out / "compare.json", out / "COMPARE.md"] + [out / f.name for f in figs]
    return out, files, note
