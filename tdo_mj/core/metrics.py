"""Metrics of a trace: tracking (RMS against the desired response, overshoot, settling and
rise time of each output's step), estimation RMS per canonical state, the torque (peak,
RMS, settled, chatter, share of ticks at the limit) — and whether the loop works
(:func:`judge`, docs/theory.md §17): it completes, tracks, does not saturate or chatter."""

import numpy as np

from tdo_mj.core.trace import Trace
from tdo_mj.parts.robots import ROBOTS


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
    out = {"diverged": tr.diverged, "diverged_at": _time(tr.diverged_at),
           "reason": tr.reason, "tracking": tracking,
           "estimation_rms": est, "u_peak": [_f(v) for v in peak],
           "torque": torque(tr.u[:n], tr.meta.get("torque_limit"), tr.meta.get("u_nominal")),
           "realtime_factor": _f(sim_s / tr.wall_s) if tr.wall_s > 0 else None}
    out["works"] = judge(out, tr.status, _worst_errors(y - yd),
                         _span(tr.y_d[:, :, 0], target is None))
    return out


SETTLED = 0.25  # the settled window: the run's last quarter
TRACK_RMS = 0.16  # tracks: worst output's RMS error ≤ 16 % of the step (0.08 rad on 0.5 rad) …
TRACK_VS_TRUE = 1.25  # … or ≤ 1.25 × the true-state run's of the same file, and …
SETTLED_RMS = 0.02  # … over the settled window ≤ 2 % of the step (the 2 % settling band)
CHATTER = 0.05  # chatters: torque noise over the settled window > 5 % of the torque scale
# over the motor: no clamp, and the settled torque above the MJCF's nominal one


def _window(n: int) -> slice:
    """out: the settled window of n ticks: the last quarter (all of a run under 4 ticks)."""
    return slice(n - n // 4 if n >= 4 else 0, n)


def _worst_errors(e: np.ndarray) -> tuple[float | None, float | None]:
    """in: tracking errors (n, q).  out: (the worst output's RMS over the run, over the
    settled window)."""
    with np.errstate(all="ignore"):
        whole = [_rms(e[:, i]) for i in range(e.shape[1])]
        settled = [_rms(e[_window(len(e)), i]) for i in range(e.shape[1])]
    worst = [None if None in v else max(v) for v in (whole, settled)]
    return worst[0], worst[1]


def _span(yd: np.ndarray, sine: bool) -> float | None:
    """out: the size of the reference: the largest step of a desired output (for a sine,
    its amplitude, half its span), None when it does not move."""
    if not len(yd) or not np.isfinite(yd).all():
        return None
    s = float(np.max(yd.max(0) - yd.min(0))) * (0.5 if sine else 1.0)
    return s if s > 0 else None


def torque(u: np.ndarray, limit: list | None, nominal: list | None) -> dict:
    """in: the torques applied (n, p), the clamp per input (None: none), the MJCF's nominal
    torques (None: none).  out: per input the peak, RMS and settled (mean |u| over the
    settled window) torque, the chatter (RMS of u(k) − u(k−1) over that window, /√2: the σ of
    a white torque noise), the share of ticks at the limit over the run and over the
    settled window; the scale chatter is judged against (the limit, else the nominal)."""
    n, w = len(u), _window(len(u))
    with np.errstate(all="ignore"):
        du = np.diff(u[w], axis=0)
        chatter = (np.sqrt(np.mean(du ** 2, 0) / 2) if len(du)
                   else np.full(u.shape[1], np.nan))
        rows = {"peak": np.nanmax(np.abs(u), 0) if n else None,
                "rms": np.sqrt(np.mean(u ** 2, 0)) if n else None,
                "settled": np.mean(np.abs(u[w]), 0) if n else None, "chatter": chatter}
    out = {k: None if v is None else [_f(x) for x in v] for k, v in rows.items()}
    lim = None if limit is None else np.asarray(limit, float)
    at = (np.zeros_like(u, bool) if lim is None or not n
          else np.abs(u) >= lim * (1 - 1e-12))
    out.update(limit=None if lim is None else [float(x) for x in lim],
               saturated=_share(at), saturated_settled=_share(at[w]),
               scale=None if lim is None and nominal is None else
               [float(x) for x in (lim if lim is not None else nominal)])
    return out


def _share(at: np.ndarray) -> list[float]:
    """in: (n, p) flags.  out: per column the share of rows set (0 for no rows)."""
    return [float(x) for x in at.mean(0)] if len(at) else [0.0] * at.shape[1]


def judge(m: dict, status: str, errors: tuple, step: float | None,
          true_rms: float | None = None) -> dict:
    """in: a variant's metrics (with ``torque``), its status, (worst output's RMS error over
    the run, over the settled window), the reference's size, the true-state run's worst RMS
    of the same file (None: none).  out: {"works", "problems": the words that say why not
    (diverged / failed / interrupted / does not track / saturates / chatters / over the motor:
    unclamped, settled torque above the nominal), the figures each was judged by}
    (docs/theory.md §17)."""
    whole, settled = errors
    tq = m["torque"]
    bound = None if step is None else max(TRACK_RMS * step,
                                          TRACK_VS_TRUE * (true_rms or 0.0))
    tracks = (status == "complete" and whole is not None and settled is not None
              and step is not None and whole <= bound and settled <= SETTLED_RMS * step)
    done = status == "complete"
    saturates = done and any(x > 0 for x in tq["saturated_settled"])
    ch = [c / s if c is not None and s else None
          for c, s in zip(tq["chatter"], tq["scale"] or [None] * len(tq["chatter"]),
                          strict=True)]
    chatters = done and bool(tq["scale"]) and any(x is None or x > CHATTER for x in ch)
    problems = ([] if done else [status]) + (["does not track"] if done and not tracks else [])
    over = (done and tq["limit"] is None and tq["scale"] is not None
            and any(u is None or u > s
                    for u, s in zip(tq["settled"] or [], tq["scale"], strict=False)))
    problems += (["saturates"] if saturates else []) + (["chatters"] if chatters else [])
    problems += ["over the motor"] if over else []
    return {"works": not problems, "problems": problems, "status": status,
            "worst_rms": whole, "settled_rms": settled, "step": step, "track_bound": bound,
            "vs_true_states": None if not (true_rms and whole is not None) else whole / true_rms,
            "chatter_share": ch}


def with_baseline(ms: dict[str, dict], oracle: str | None) -> dict[str, dict]:
    """in: every variant's metrics of one run, the name of its true-state variant (None:
    none).  out: the same, each ``works`` judged against that variant's worst RMS as well as
    the step — when that run completed."""
    base = ms.get(oracle) if oracle else None
    if base is None or base["works"]["status"] != "complete":
        return ms
    true_rms = base["works"]["worst_rms"]
    for m in ms.values():
        w = m["works"]
        m["works"] = judge(m, w["status"], (w["worst_rms"], w["settled_rms"]), w["step"],
                           true_rms)
    return ms
    for m in ms.values():
        w = m["works"]
        status = next((p for p in w["problems"] if p in ("diverged", "failed", "interrupted")),
                      "complete")
        m["works"] = judge(m, status, (w["worst_rms"], w["settled_rms"]), w["step"], true_rms)
    return ms
