"""Noise through the loop, predicted (docs/theory.md §16): the stationary RMS of the torque
and of the tracking error that the resolver's quantisation (Δ²/12 per output) and the
sensor noise (σ²) cause in a linearised loop that is certified stable.

About the rest point s* of :meth:`tdo_mj.analysis.linearise.LoopMap.linearise`, the loop's own tick
with a measurement perturbation v (q,) added to y at tick k is, to first order,

    s(k+1) − s* = J (s(k) − s*) + G v(k),     G = ∂s(k+1)/∂v

(G by Ridders' extrapolation on the loop's own tick, the sensor an
:class:`tdo_mj.parts.sensors.OffsetSensor`). For v white with covariance W = diag(σ² + Δ²/12) the
stationary covariance solves P = J P Jᵀ + G W Gᵀ; u(k−1), the state's last block, gives the
torque's variance and C P Cᵀ (y = C x) the output's, which is the tracking error's at a
constant reference. Only for a ``stable`` verdict: an unstable or undecided loop has no
floor to report.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import matrix_balance, solve_discrete_lyapunov

from tdo_mj.analysis.linearise import Linearisation, LoopMap, ridders_jacobian
from tdo_mj.core.scenario import Scenario
from tdo_mj.parts.sensors import OffsetSensor, measurement_std, quantum

SOURCES = ("quantisation", "noise")


@dataclass
class NoiseFloor:
    """One variant's stationary noise floor at one rest point: per source and in total,
    the torque RMS (q,) and the tracking-error RMS (q,) — None (and ``why``) when the loop
    is not certified stable or no source is present."""

    variant: str
    point: str
    verdict: str
    quantum: np.ndarray  # Δ per output (0: none)
    sigma: np.ndarray  # σ per output
    u_rms: np.ndarray | None = None  # total, N m
    y_rms: np.ndarray | None = None  # total, rad
    by_source: dict = field(default_factory=dict)  # source → (u_rms, y_rms)
    why: str = ""  # why there is no floor
    residual: float = 0.0  # the Lyapunov equation's relative residual, worst source
    y_bias: np.ndarray | None = None  # the mean shift of y from the truncation's −Δ/2, rad

    @property
    def available(self) -> bool:
        """out: whether a floor was computed."""
        return self.u_rms is not None

    def as_json(self) -> dict:
        """out: {verdict, quantum, sigma, u_rms, y_rms (null without a floor), by_source
        {source: {u_rms, y_rms}}, why, residual, y_bias}."""
        def lst(a):
            return None if a is None else [float(x) for x in a]

        return {"verdict": self.verdict, "quantum": lst(self.quantum),
                "sigma": lst(self.sigma), "u_rms": lst(self.u_rms), "y_rms": lst(self.y_rms),
                "by_source": {k: {"u_rms": lst(u), "y_rms": lst(y)}
                              for k, (u, y) in self.by_source.items()}, "why": self.why,
                "residual": self.residual, "y_bias": lst(self.y_bias)}

    def line(self) -> str:
        """out: the ``tdo-mj analyze`` line: ``noise floor: u RMS …; y error RMS … rad
        (Δ … rad, σ …)``, or ``noise floor:`` and why there is none."""
        if not self.available:
            return f"noise floor: {self.why}"
        src = f"Δ {_nums(self.quantum, '.2g')} rad, σ {_nums(self.sigma, '.2g')}"
        return (f"noise floor: u RMS {_nums(self.u_rms, '.3g')} N m; y error RMS "
                f"{_nums(self.y_rms, '.2e')} rad ({src})")


def _nums(a: np.ndarray, fmt: str) -> str:
    return ", ".join("0" if x == 0 else format(float(x), fmt) for x in a)


def sources(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """in: a scenario.  out: (Δ per output, 0 without a resolver; σ per output), from its
    sensor section as the simulation's sensor takes them (:func:`tdo_mj.parts.sensors.quantum`)."""
    r, q = sc.sensor.resolver, sc.robot.q
    dq = np.zeros(q) if r is None else quantum(r.counts_per_rev, r.gear, r.side) * np.ones(q)
    return dq, np.asarray(sc.sensor.noise_std, float) * np.ones(q)


def input_jacobian(lm: LoopMap, s: np.ndarray,
                   yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """in: a LoopMap, a loop state s, the reference row.  out: (G = ∂tick/∂v at v = 0, its
    entrywise error estimate) — v an additive perturbation of the measurement y that the
    observer and the controller see at this tick, by Ridders' extrapolation
    (:func:`tdo_mj.analysis.linearise.ridders_jacobian`) from the LoopMap's first step."""
    q = lm.robot.q
    sensor, lm.parts.sensor = lm.parts.sensor, OffsetSensor(q)
    off = lm.parts.sensor.offset

    def f(v: np.ndarray) -> np.ndarray:
        off[0] = v
        return lm.tick(s, yd)

    try:
        return ridders_jacobian(f, np.zeros(q), lm.ridders_steps()[0])  # one tableau
    finally:
        lm.parts.sensor = sensor


def output_matrix(lm: LoopMap) -> np.ndarray:
    """out: C (q, n_loop) with y = C s: the robot's outputs of the plant state (linear in
    x), zero on the observer, controller and u(k−1) blocks."""
    C = np.zeros((lm.robot.q, lm.nx + lm.no + lm.nc + lm.robot.q))
    C[:, :lm.nx] = lm.robot.outputs_of(np.eye(lm.nx)).T
    return C


def stationary_covariance(J: np.ndarray, G: np.ndarray, W: np.ndarray) -> np.ndarray:
    """in: the one-tick map J (ρ(J) < 1), the input matrix G, the input covariance W.
    out: P solving P = J P Jᵀ + G W Gᵀ — solved (scipy's discrete Lyapunov solver) in the
    coordinates where J is balanced (``scipy.linalg.matrix_balance``, a diagonal T:
    B = T⁻¹ J T; the loop state's units span ten decades) and mapped back, P = T P_B Tᵀ;
    symmetrised. 0 when G W Gᵀ is."""
    Q = G @ W @ G.T
    if not Q.any():
        return np.zeros_like(Q)
    _, (sc, _) = matrix_balance(J, permute=False, separate=True)
    Ti = 1.0 / sc
    PB = solve_discrete_lyapunov(Ti[:, None] * J * sc[None], Ti[:, None] * Q * Ti[None])
    P = sc[:, None] * PB * sc[None]
    return 0.5 * (P + P.T)


def lyapunov_residual(J: np.ndarray, G: np.ndarray, W: np.ndarray, P: np.ndarray) -> float:
    """out: ‖J P Jᵀ + G W Gᵀ − P‖ / ‖P‖ (max norms; 0 for P = 0)."""
    r = J @ P @ J.T + G @ W @ G.T - P
    n = np.abs(P).max()
    return float(np.abs(r).max() / n) if n else 0.0


def rms(P: np.ndarray, lm: LoopMap) -> tuple[np.ndarray, np.ndarray]:
    """in: a loop-state covariance, the LoopMap.  out: (torque RMS (q,) from the u(k−1)
    block, output RMS (q,) from C P Cᵀ)."""
    C = output_matrix(lm)
    u = np.diag(P[lm.blocks()["u(k-1)"], lm.blocks()["u(k-1)"]])
    y = np.diag(C @ P @ C.T)
    return np.sqrt(np.maximum(u, 0.0)), np.sqrt(np.maximum(y, 0.0))


def floor(sc: Scenario, lin: Linearisation, lm: Callable[[], LoopMap]) -> NoiseFloor:
    """in: a scenario, one of its variants' linearisations at a rest point, a function
    giving that variant's LoopMap (called only when needed).  out: the NoiseFloor there —
    per source (Δ²/12 and σ² on the diagonal of W) and in total (their sum: the loop is
    linear, the sources independent) — or none, saying why, when the verdict is not
    ``stable`` or the sensor is exact."""
    dq, sig = sources(sc)
    out = NoiseFloor(lin.variant, lin.point, lin.verdict, dq, sig)
    if lin.verdict != "stable" or lin.state is None:
        out.why = f"no stationary floor (verdict {lin.verdict})"
        return out
    if not (dq.any() or sig.any()):
        out.why = "none, the sensor is exact (no resolver, σ 0)"
        return out
    lm = lm()
    yd = np.zeros((lm.robot.q, lm.robot.order + 1))
    yd[:, 0] = lin.y
    G, _ = input_jacobian(lm, lin.state, yd)
    var = {"quantisation": measurement_std(dq, 0.0) ** 2,  # Δ²/12
           "noise": measurement_std(None, sig) ** 2}  # σ²
    tot_u, tot_y = np.zeros(lm.robot.q), np.zeros(lm.robot.q)
    for name in SOURCES:
        if var[name].any():
            W = np.diag(var[name])
            P = stationary_covariance(lin.jacobian, G, W)
            out.residual = max(out.residual, lyapunov_residual(lin.jacobian, G, W, P))
            u, y = rms(P, lm)
            out.by_source[name] = (u, y)
            tot_u, tot_y = tot_u + u ** 2, tot_y + y ** 2
    out.u_rms, out.y_rms = np.sqrt(tot_u), np.sqrt(tot_y)
    out.y_bias = static_shift(lin.jacobian, G, lm, -dq / 2)
    return out


def static_shift(J: np.ndarray, G: np.ndarray, lm: LoopMap, v: np.ndarray) -> np.ndarray:
    """in: the one-tick map, the input matrix, the LoopMap, a constant measurement offset v.
    out: the shift of the output's rest value it causes, C (I − J)⁻¹ G v — for v = −Δ/2,
    the mean of the floor's truncation error (docs/theory.md §7.5, §16)."""
    return output_matrix(lm) @ np.linalg.solve(np.eye(len(J)) - J, G @ v)


def floors(sc: Scenario, lins: list[Linearisation]) -> list[NoiseFloor]:
    """in: a scenario, linearisations of its variants (:func:`tdo_mj.analysis.linearise.analyze`).
    out: one NoiseFloor per linearisation, in order (one LoopMap per variant)."""
    by_name = {v.name: v for v in sc.variants}
    maps: dict[str, LoopMap] = {}

    def loop_map(name: str) -> LoopMap:
        if name not in maps:
            maps[name] = LoopMap(sc, by_name[name])
        return maps[name]

    return [floor(sc, lin, lambda n=lin.variant: loop_map(n)) for lin in lins]
