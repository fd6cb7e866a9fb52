"""Step 4 of the comparison protocol (docs/theory.md §12.7): every paper case with each
estimator feeding its controller, the true-state run (``oracle``) beside them.

Each case is its shipped scenario with the variants replaced; variants that may share a
batch (:func:`tdo_mj.core.runner.group_key`: the same kind, e.g. the shipped and the tuned TDO)
run as lanes of one batch. The metrics are those of ``tdo-mj run``'s metrics.json
(:func:`tdo_mj.core.metrics.metrics`): status, whether it works (docs/theory.md §17: judged
against the case's true states), tracking RMS, overshoot, peak and settled torque.
"""

from tdo_mj.apps.cases import CLOSED_LOOP
from tdo_mj.apps.compare.trajectories import load_doc
from tdo_mj.core import metrics, runner, scenario

CASES = tuple(c.stem for c in CLOSED_LOOP)
REFERENCE_VARIANT = {"name": "oracle", "observer": {"kind": "oracle"}}


def case_robot(stem: str) -> str:
    """out: the robot a case runs (read from its model)."""
    doc, path = load_doc(stem)
    return scenario.parse_edited(doc, path).kind


def run_case(stem: str, entries: dict[str, dict], duration_scale: float,
             on_lane=None) -> dict:
    """in: a case, {label: observer entry} (labels are variant names), a factor on the
    duration.  out: {"scenario", "duration", "controller", "variants": {label: row}} —
    a row is the status, when it diverged, each output's tracking RMS, overshoot and
    settling time, the peak |u| of each input (or the failure, for a lane that could
    not run)."""
    doc, path = load_doc(stem)
    doc["duration"] = float(doc["duration"]) * duration_scale
    doc["variants"] = [REFERENCE_VARIANT] + [{"name": k, "observer": e}
                                             for k, e in entries.items()]
    sc = scenario.parse_edited(doc, path)
    groups: dict = {}
    for v in sc.variants:
        groups.setdefault(runner.group_key(sc, v), []).append(v)
    ms = {}
    for vs in groups.values():
        for v, m in _run_group(sc, vs).items():
            ms[v] = m
            if on_lane is not None:
                on_lane()
    ran = metrics.with_baseline({k: m for k, m in ms.items() if "error" not in m}, "oracle")
    c = sc.controller
    return {"scenario": stem, "duration": sc.duration, "robot": sc.kind,
            "controller": {"kind": c.kind, "model_scale": c.model_scale},
            "variants": {v.name: row(sc, ran[v.name]) if v.name in ran else ms[v.name]
                         for v in sc.variants}}


def _run_group(sc, vs: list) -> dict:
    """out: {variant: its metrics (:func:`tdo_mj.core.metrics.metrics` with its status)} of lanes
    sharing a batch; a batch that fails is run lane by lane, a lane that fails is a row
    saying so."""
    try:
        traces = runner.run_lanes([(sc, v) for v in vs])
        return {v.name: {"status": tr.status, **metrics.metrics(tr, sc.kind, sc.reference.target)}
                for v, tr in zip(vs, traces, strict=True)}
    except Exception as e:  # one kind's failure is its row, not the comparison's end
        if len(vs) == 1:
            return {vs[0].name: {"status": "failed", "error": f"{type(e).__name__}: "
                                                              f"{str(e)[:160]}"}}
        out = {}
        for v in vs:
            out.update(_run_group(sc, [v]))
        return out


def row(sc, m: dict) -> dict:
    """in: a variant's metrics, judged against the case's true states.  out: its
    closed-loop row (metrics.json's numbers): status, whether it works and why not
    (docs/theory.md §17), tracking, peak and settled torque."""
    outs = sc.robot.outputs
    return {"status": m["status"], "diverged_at": m["diverged_at"],
            "works": m["works"]["works"], "problems": m["works"]["problems"],
            "tracking_rms": [m["tracking"][o]["rms"] for o in outs],
            "overshoot_pct": [m["tracking"][o].get("overshoot_pct") for o in outs],
            "settling_time_s": [m["tracking"][o].get("settling_time_s") for o in outs],
            "u_peak": m["u_peak"], "u_settled": m["torque"]["settled"]}
