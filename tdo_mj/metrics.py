"""Metrics of a trace: tracking (RMS against the desired response, overshoot, settling and
rise time of each output's step), estimation RMS per canonical state, peak torque."""

import numpy as np

from tdo_mj.models import ROBOTS
from tdo_mj.trace import Trace


def _f(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _rms(e: np.ndarray) -> float | None:
    """out: the RMS of e, None when e is empty (a run stopped before its first tick) or not
    finite."""
    return _f(np.sqrt(np.mean(e ** 2))) if e.size else None


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, target: float) -> dict:
    """in: time, output, start, target.  out: overshoot (% of the step), 2 % settling time,
    10–90 % rise time (None where undefined)."""
    step = target - y0
    if step == 0 or len(y) == 0 or not np.isfinite(y).all():
        return {"overshoot_pct": None, "settling_time_s": None, "rise_time_s": None}
    s = (y - y0) / step
    over = max(0.0, float(s.max() - 1.0) * 100)
    outside = np.nonzero(np.abs(s - 1.0) > 0.02)[0]
    settle = None if len(outside) and outside[-1] == len(s) - 1 else (
        float(t[outside[-1] + 1]) if len(outside) else 0.0)
    i10, i90 = np.argmax(s >= 0.1), np.argmax(s >= 0.9)
    rise = float(t[i90] - t[i10]) if s.max() >= 0.9 else None
    return {"overshoot_pct": over, "settling_time_s": _time(settle), "rise_time_s": _time(rise)}


def _time(t: float | None) -> float | None:
    """out: a time k·L as the decimal it is (0.026, not 0.026000000000000002)."""
    return None if t is None else round(float(t), 12)


def metrics(tr: Trace, kind: str, target: list[float] | None) -> dict:
    """in: a trace, the robot kind, the step targets (None for a sine).  out: the metrics
    object of metrics.json for this variant."""
    n = tr.n_written
    t, y, yd = tr.t[:n], tr.y_true[:n], tr.y_d[:n, :, 0]
    tracking = {}
    robot = ROBOTS[kind]
    for i, name in enumerate(robot.outputs):
        m = {"rms": _rms(y[:, i] - yd[:, i])}
        if target is not None:
            y0 = float(tr.y_true[0, i]) if n else float("nan")
            m.update(step_metrics(t, y[:, i], y0, target[i]))
        tracking[name] = m
    est = {}
    with np.errstate(all="ignore"):
        for j, name in enumerate(robot.z_names):
            est[name] = _rms(tr.z_hat[:n, j] - tr.z_true[:n, j])
        d_err = tr.d_hat[1:n] - tr.d_true[1:n]
        for i in range(robot.q):
            est[f"{robot.outputs[i]}_d{robot.order}"] = _rms(d_err[:, i])  # as recordings
        peak = np.nanmax(np.abs(tr.u[:n]), 0) if n else np.full(tr.u.shape[1], np.nan)
    sim_s = float(t[-1]) if n else 0.0
    return {"diverged": tr.diverged, "diverged_at": _time(tr.diverged_at),
            "reason": tr.reason, "tracking": tracking,
            "estimation_rms": est, "u_peak": [_f(v) for v in peak],
            "realtime_factor": _f(sim_s / tr.wall_s) if tr.wall_s > 0 else None}
