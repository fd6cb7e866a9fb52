"""The columns of a sweep's rows: every numeric metric a lane's row carries for a
scenario's robot (what a sweep's ``metric`` and heat maps may name) and each one's unit —
read by the sweep file's validation (:mod:`.spec`), the runs (:mod:`.execute`) and the
tables (:mod:`.output`)."""

from tdo_mj.core.scenario import Scenario

TORQUE_COLUMNS = ("settled", "rms", "chatter", "saturated_settled")  # of metrics.torque


def unit(metric: str) -> str:
    """out: a row column's unit (for tables and heat maps): rad, N m, s, or a share."""
    head = metric.split(".", 1)[0]
    if metric.startswith("torque.saturated"):
        return "share of ticks"
    return {"tracking_rms": "rad", "tracking": "rad", "u_peak": "N m", "torque": "N m",
            "diverged_at": "s"}.get(head, "") if not metric.endswith("overshoot_pct") else "%"


def metric_names(sc: Scenario) -> list[str]:
    """out: every numeric column of a lane's row (:func:`row`) for this scenario's robot —
    what a sweep's ``metric`` and heat maps may name."""
    r = sc.robot
    out = ["tracking_rms", "diverged_at"]
    keys = ("rms",) + (("overshoot_pct", "settling_time_s", "rise_time_s")
                       if sc.reference.kind == "step" else ())
    out += [f"tracking.{o}.{k}" for o in r.outputs for k in keys]
    out += [f"estimation_rms.{z}" for z in r.z_names]
    out += [f"estimation_rms.{o}_d{r.order}" for o in r.outputs]
    out += [f"torque.{k}.{i + 1}" for k in TORQUE_COLUMNS for i in range(r.q)]
    return out + [f"u_peak.{i + 1}" for i in range(r.q)]
