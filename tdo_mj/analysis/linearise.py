"""Linearised sampled closed loops: the one-tick map of the loop built from the project's
own observer and controller classes, as a matrix, and its eigenvalues.

- :func:`chain_ioltdc_map` (docs/theory.md §9): every part is linear (chain-of-integrators
  plant, TDO, TDE law at a zero reference), so column j is the tick applied to the j-th
  unit state.
- :class:`LoopMap` / :func:`analyze` (``tdo-mj analyze``): a scenario's real loop (the
  MuJoCo or analytic plant over one period, the observer, the controller and their
  one-sample delays), linearised about its rest point at an output (found by Newton's
  method with a cheap central-difference Jacobian, so unstable rest points are found too)
  by Ridders' extrapolation with an entrywise error estimate — the plant's rows exact to
  round-off where it has an analytic twin (docs/theory.md §14.6) — which the radius's
  certificate (:mod:`tdo_mj.analysis.certify`, docs/theory.md §14) takes; no radius where Newton
  finds no rest point (residual above :data:`REST_TOL`).
- :func:`participation` / :func:`dominant_modes` (docs/theory.md §11.3): where a mode of the
  map lives — its participation factors, summed over the loop's blocks (plant, observer,
  controller, u(k−1)).
"""

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from tdo_mj.analysis.certify import Certificate, certify
from tdo_mj.base.errors import UserError
from tdo_mj.core import runner
from tdo_mj.core.loop import Loop
from tdo_mj.core.scenario import Scenario, Variant
from tdo_mj.parts import controllers
from tdo_mj.parts.contracts import Linearisable
from tdo_mj.parts.observers.tdo import TimeDelayObserver
from tdo_mj.parts.plants import AnalyticPlant, MujocoPlant
from tdo_mj.parts.plants.variational import operations, period_jacobian, period_map
from tdo_mj.parts.sensors import ExactSensor


def zoh(A: np.ndarray, B: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """out: (Ad, Bd), the exact zero-order-hold discretisation."""
    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * L)
    return E[:n, :n], E[:n, n:]


class _Mixed:
    """An observer whose state feedback (z_hat) and TDE signal (d_hat) come from the TDO or
    from the true chain state, as docs/theory.md §9's table mixes them (one lane)."""

    needs_state = True
    x_hat = None

    def __init__(self, tdo: TimeDelayObserver, z_true: bool, d_true: bool, b: float,
                 input_aware: bool):
        self.tdo, self.z_true, self.d_true, self.b = tdo, z_true, d_true, b
        self.input_aware = input_aware and not d_true
        self.z_hat = np.zeros((1, 4))
        self.d_hat = np.zeros((1, 1))
        self.a_hat = np.zeros((1, 1))

    def update(self, y, u_prev, x):
        self.tdo.update(y, u_prev)
        self.z_hat[:] = x if self.z_true else self.tdo.z_hat
        self.d_hat[:] = self.b * u_prev if self.d_true else self.tdo.d_hat
        self.a_hat[:] = 0.0 if self.d_true else self.tdo.a_hat


def chain_ioltdc_map(lam: float, K: np.ndarray, alpha: float, L: float, *, z_true: bool,
                     d_true: bool, input_aware: bool = False, b: float = 1.0,
                     b_bar: float = 1.0, spring: float = 0.0) -> np.ndarray:
    """in: tracking poles all at −λ, TDO gains, which signals are true.  out: the 11×11
    one-tick map of ``y⁽⁴⁾ = b u − spring·y`` under IOLTDC (state: plant z, the TDO's
    [ẑ, â, y(k−1)], u(k−1)) — docs/theory.md §9."""
    A = np.diag(np.ones(3), 1)
    A[3, 0] = -spring
    Bc = np.array([[0.0], [0.0], [0.0], [b]])
    Ad, Bd = zoh(A, Bc, L)
    ig = (lambda y: np.array([[b_bar]])) if input_aware else None
    tdo = TimeDelayObserver([K], [alpha], L, 1, input_gain=ig)
    obs = _Mixed(tdo, z_true, d_true, b, input_aware)
    ctl = controllers.TDE([-lam] * 4, 1, lambda y: np.array([[b_bar]]))
    ctl.b_prev[:] = b_bar
    yd = np.zeros((1, 1, 5))
    J = np.zeros((11, 11))
    for j in range(11):
        s = np.zeros(11)
        s[j] = 1.0
        x = s[None, :4]
        tdo.set_state(s[None, 4:10])
        ctl.u[:] = s[10]
        u_prev = s[None, 10:11].copy()
        obs.update(x[:, :1], u_prev, x)
        u = ctl(obs, yd, x[:, :1])[0].copy()
        J[:4, j] = Ad @ x[0] + Bd @ u
        J[4:10, j] = tdo.get_state()[0]
        J[10, j] = u[0]
    return J


def spectral_radius(J: np.ndarray) -> float:
    """in: a square matrix.  out: its largest eigenvalue modulus."""
    return float(np.abs(np.linalg.eigvals(J)).max())


# --- Where a mode lives: participation factors (docs/theory.md §11.3) ----------------------

BLOCKS = ("plant", "observer", "controller", "u(k-1)")


def participation(J: np.ndarray, lam: complex) -> np.ndarray:
    """in: a square matrix J, one of its (simple) eigenvalues λ.  out: the participation
    factors of λ's mode, ``p_k = |l_k r_k| / Σ_j |l_j r_j|`` (non-negative, sum 1), with r, l
    the right and left eigenvectors (J r = λ r, l J = λ l) — the null vectors of J − λI from
    its singular value decomposition. Invariant under any diagonal change of units
    (D J D⁻¹ has r' = D r, l' = l D⁻¹)."""
    J = np.asarray(J)
    U, _, Vh = np.linalg.svd(J - lam * np.eye(len(J)))
    w = np.abs(U[:, -1].conj() * Vh[-1].conj())
    return w / w.sum()


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of a loop's one-tick map and the share of each block in its mode."""

    eigenvalue: complex
    shares: dict  # block name → summed participation factor (they sum to 1)
    factors: tuple = ()  # the participation factor of each state (:func:`participation`)

    @property
    def block(self) -> str:
        """out: the block with the largest share (where the mode lives)."""
        return max(self.shares, key=self.shares.get)

    def as_json(self) -> dict:
        """out: {eigenvalue [re, im], modulus, shares, lives_in}."""
        e = self.eigenvalue
        return {"eigenvalue": [float(e.real), float(e.imag)], "modulus": float(abs(e)),
                "shares": {k: float(v) for k, v in self.shares.items()}, "lives_in": self.block}


def modes(J: np.ndarray, blocks: dict, count: int = 3) -> list[Mode]:
    """in: a square matrix, {block name: slice of the state}, how many modes.  out: the
    ``count`` eigenvalues of largest modulus (one of each conjugate pair, the one with
    Im ≥ 0), each with its participation factors summed per block (:func:`participation`)."""
    ev = np.linalg.eigvals(J)
    ev = ev[np.argsort(-np.abs(ev), kind="stable")]
    out: list[Mode] = []
    for e in ev:
        up = complex(e.real, abs(e.imag))
        if len(out) == count:
            break
        if e.imag != 0 and any(abs(m.eigenvalue - up) < 1e-9 * max(1.0, abs(e)) for m in out):
            continue  # the conjugate of one already listed
        p = participation(J, e)
        out.append(Mode(up, {b: float(p[sl].sum()) for b, sl in blocks.items()},
                        tuple(float(x) for x in p)))
    return out


def dominant_modes(lm: "LoopMap", J: np.ndarray, count: int = 3) -> list[Mode]:
    """in: a LoopMap and its one-tick Jacobian (at a rest point), how many modes.  out:
    the ``count`` eigenvalues of largest modulus and which part of the loop each lives in:
    shares of the blocks plant (x), observer (its state), controller (its state) and u(k−1),
    split by the LoopMap's ``nx``/``no``/``nc`` (docs/theory.md §11.3)."""
    return modes(J, lm.blocks(), count)


# --- The real loop of a scenario variant, linearised about an equilibrium -----------------

REST_TOL = 1e-6  # relative residual above which there is no rest point (theory §14.5)
NO_REST = "no rest point"


@dataclass
class Linearisation:
    """One variant's sampled loop linearised at a rest point of output ``y``. Without a rest
    point (residual > :data:`REST_TOL`) it has no radius and the verdict ``no rest point``;
    otherwise the verdict is its certificate's (docs/theory.md §14)."""

    variant: str
    point: str  # "start" | "target"
    y: np.ndarray
    eigenvalues: np.ndarray  # sorted by modulus, largest first
    residual: float  # |F(s*) − s*| at the rest point found (relative)
    modes: list = field(default_factory=list)  # Mode: the largest few and where they live
    jacobian: np.ndarray | None = field(default=None, repr=False)  # ∂F/∂s at the rest point
    certificate: Certificate | None = None  # of the radius (tdo_mj.analysis.certify)
    jacobian_error: np.ndarray | None = field(default=None, repr=False)  # entrywise estimate
    state: np.ndarray | None = field(default=None, repr=False)  # the rest state s* found

    @property
    def rest(self) -> bool:
        """out: whether Newton's method found a rest point (residual ≤ REST_TOL)."""
        return bool(self.residual <= REST_TOL)

    @property
    def radius(self) -> float | None:
        """out: the spectral radius, None without a rest point."""
        return float(np.abs(self.eigenvalues[0])) if self.rest else None

    @property
    def verdict(self) -> str:
        """out: ``no rest point`` | the certificate's ``stable`` / ``unstable`` /
        ``undecided`` (by the radius alone when built without a certificate)."""
        if not self.rest:
            return NO_REST
        if self.certificate is None:
            return "stable" if self.radius < 1.0 else "unstable"
        return self.certificate.verdict

    @property
    def decided(self) -> bool:
        """out: whether the verdict is ``stable`` or ``unstable``."""
        return self.verdict in ("stable", "unstable")

    @property
    def radius_error(self) -> float | None:
        """out: the first-order uncertainty of the radius (None: no rest point or
        certificate)."""
        return self.certificate.radius_error if self.rest and self.certificate else None

    @property
    def distance(self) -> float | None:
        """out: min over |z| = 1 of σ_min(zI − J), balanced (None: no rest point or
        certificate)."""
        return self.certificate.distance if self.rest and self.certificate else None

    @property
    def lives_in(self) -> tuple[str, float] | None:
        """out: (the block the dominant mode lives in, its share), None without modes."""
        if not self.modes:
            return None
        m = self.modes[0]
        return m.block, m.shares[m.block]

    @property
    def stable(self) -> bool:
        """out: True only for a ``stable`` verdict."""
        return self.verdict == "stable"

    def as_json(self) -> dict:
        """out: the JSON of ``tdo-mj analyze --json`` (spectral_radius null without a rest
        point; verdict, radius_error, distance and the certificate's fields)."""
        cert = self.certificate.as_json() if self.rest and self.certificate else None
        return {"variant": self.variant, "point": self.point, "y": self.y.tolist(),
                "spectral_radius": self.radius, "stable": self.stable,
                "verdict": self.verdict, "radius_error": _finite(self.radius_error),
                "distance": self.distance, "certificate": cert,
                "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues[:8]],
                "residual": self.residual, "modes": [m.as_json() for m in self.modes]}


def _finite(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


class NotLinearisableError(UserError):
    """A variant whose loop cannot be linearised: its observer or controller exposes no
    state (``get_state`` / ``set_state``). ``variant`` and ``reason`` say which and why."""

    def __init__(self, variant: str, reason: str):
        super().__init__(f"{variant}: cannot be linearised: {reason}")
        self.variant, self.reason = variant, reason


class LoopMap:
    """in: a scenario variant.  out: its one-tick map s(k) → s(k+1) — the loop's own tick
    (:meth:`tdo_mj.core.loop.Loop.tick`) on its own parts, one lane, with the loop state
    ``s = [x, observer state, controller state, u(k−1)]``. The sensor is taken as exact
    (quantisation, noise and delay are not part of the linear model). ``shared``: an
    existing (plant, true parameters) to use instead of the scenario's own (e.g. a compiled
    model with a parameter changed; the controller's model is built from those parameters)."""

    def __init__(self, sc: Scenario, v: Variant, *, shared: tuple | None = None):
        p = runner.build([(sc, v)], shared=shared)
        for part, what in ((p.observer, "observer"), (p.controller, "controller")):
            if not isinstance(part, Linearisable):
                name = getattr(part, "name", type(part).__name__)
                raise NotLinearisableError(v.name, f"the {what} ({name}) exposes no "
                                                   f"get_state/set_state")
        p.sensor, p.N, p.bound = ExactSensor(), 2, np.inf
        self._yd = np.zeros((2, sc.robot.q, sc.robot.order + 1))  # tick 1's row is set
        p.Yd = [self._yd]  # per linearisation, the loop reads it
        self.sc, self.v, self.parts = sc, v, p
        self.loop = Loop(p, [v.name])
        self.robot = sc.robot
        self.nx = sc.robot.n_state
        self.obs, self.ctl = p.observer, p.controller
        self.obs.reset(self.robot.outputs_of(p.x0), p.x0)
        self.no = self.obs.get_state().shape[1]
        self.nc = self.ctl.get_state().shape[1]
        self._held = _Held(self.nx)

    def blocks(self) -> dict:
        """out: {block: slice of the loop state} — plant, observer, controller, u(k−1)."""
        nx, no, nc = self.nx, self.no, self.nc
        return dict(zip(BLOCKS, (slice(0, nx), slice(nx, nx + no),
                                 slice(nx + no, nx + no + nc), slice(nx + no + nc, None)),
                        strict=True))

    def _split(self, s: np.ndarray):
        nx, no, nc = self.nx, self.no, self.nc
        return s[:nx], s[nx:nx + no], s[nx + no:nx + no + nc], s[nx + no + nc:]

    def tick(self, s: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """in: the loop state s = [x, observer state, controller state, u(k−1)], the
        reference row yd (q, n + 1).  out: s(k+1), by the loop's own tick."""
        x, so, scl, u_prev = self._split(s)
        lp = self.loop
        self.parts.plant.reset(x[None])
        self.obs.set_state(so[None])
        self.ctl.set_state(scl[None])
        lp.u_prev[0] = u_prev
        self._yd[1] = yd
        lp.active[:], lp.all_active = True, True
        lp.tick(1)
        return np.concatenate([self.parts.plant.state(lp.x)[0], self.obs.get_state()[0],
                               self.ctl.get_state()[0], lp.u_prev[0]])

    def rest(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """out: (a first guess of the loop's rest state at output y, the constant reference
        row) — the plant at static rest, the observer run to its fixed point."""
        p = self.parts.true_params
        x = self.robot.rest_state(y, p)
        u = self.robot.rest_torque(y, p)
        yd = np.zeros((self.robot.q, self.robot.order + 1))
        yd[:, 0] = y
        self.obs.reset(y[None], x[None])
        self.obs.set_state(self._observer_rest(y, u, x)[None])
        rest = getattr(self.ctl, "rest_state", None)
        cs = rest(u[None], y[None])[0] if rest else self.ctl.get_state()[0]
        return np.concatenate([x, self.obs.get_state()[0], cs, u]), yd

    def _observer_rest(self, y, u, x) -> np.ndarray:
        """out: the observer's fixed point for constant y, u: Newton's method from its reset
        state (an update affine in its state there lands in one or two steps), or from the
        state it says it rests in where it has ``rest_state(y, u)`` (a filter whose
        covariance follows a Riccati equation: the EKF)."""
        obs = self.obs
        xs = x[None] if obs.needs_state else None
        if hasattr(obs, "rest_state"):
            obs.set_state(obs.rest_state(y[None], u[None]))

        def f(so):
            obs.set_state(so[None])
            obs.update(y[None], u[None], xs)
            return obs.get_state()[0]

        so = obs.get_state()[0]
        for _ in range(3):
            r = f(so) - so
            J = _central_jacobian(f, so, 1e-3)
            so = so - np.linalg.lstsq(J - np.eye(len(so)), r, rcond=None)[0]
        return so

    def jacobian(self, s: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """out: ∂tick/∂s at s, cheap: central differences, step 1e-6 (Newton's)."""
        return _central_jacobian(lambda z: self.tick(z, yd), s, 1e-6)

    split = True  # careful_jacobian splits off the plant where it has a twin (§14.6)

    def careful_jacobian(self, s: np.ndarray, yd: np.ndarray, *,
                         split: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
        """in: the loop state s, the reference row, whether to split where the plant has an
        analytic twin (None: the LoopMap's ``split``).  out: (∂tick/∂s at s, its entrywise
        error estimate) — split (:meth:`split_jacobian`: the plant exact, the parts by
        Ridders; docs/theory.md §14.6), or else the whole tick by Ridders' extrapolation
        (:func:`ridders_jacobian`; docs/theory.md §14.2)."""
        if self.split if split is None else split:
            out = self.split_jacobian(s, yd)
            if out is not None:
                return out
        return ridders_jacobian(lambda z: self.tick(z, yd), s, *self.ridders_steps())

    def parts_map(self, s: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """in: the loop state s = [x, observer state, controller state, u(k−1)], the
        reference row.  out: [observer state', controller state', u(k)] — the loop's own
        tick (:meth:`tdo_mj.core.loop.Loop.tick`) with the plant held at x (measured, not
        advanced)."""
        plant = self.parts.plant
        self.parts.plant = self._held
        try:
            return self.tick(s, yd)[self.nx:]
        finally:
            self.parts.plant = plant

    def twin(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
        """out: the plant's analytic twin ẋ = f(x, u) (the robot's equations with the
        plant's own parameters), when the plant is one whose period map is n_sub classical
        RK4 steps of exactly those equations: the analytic plant, or a MuJoCo plant
        integrated by RK4 without damping or friction loss; else None (a plug-in plant,
        another integrator: no split; docs/theory.md §14.6)."""
        import mujoco

        plant = getattr(self.parts.plant, "plant", None)
        if isinstance(plant, MujocoPlant):
            m = plant.model
            if (m.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
                    or np.any(m.dof_damping) or np.any(m.dof_frictionloss)):
                return None
        elif not (isinstance(plant, AnalyticPlant) and plant.robot is self.robot):
            return None
        robot, params = self.robot, self.parts.true_params
        return lambda x, u: robot.dynamics(x, u, params)

    def _probe(self, s: np.ndarray) -> np.ndarray:
        """out: a state offset away from rest (every plant state moved by ±TWIN_PROBE
        relative, alternating signs) where the twin is checked too: at rest Φ(x, u) = x
        whatever the inertias."""
        d = np.zeros(len(s))
        x = s[:self.nx]
        d[:self.nx] = TWIN_PROBE * np.maximum(1.0, np.abs(x)) * (-1.0) ** np.arange(self.nx)
        return d

    def _twin_agrees(self, f, s: np.ndarray, yd: np.ndarray,
                     x1: np.ndarray | None = None) -> bool:
        """in: the twin f, a loop state, the reference row, the twin's Φ there if known.
        out: whether the plant's own period map (one tick) equals the twin's RK4 there to
        TWIN_TOL (relative)."""
        nx, q = self.nx, self.robot.q
        if x1 is None:
            u = self.parts_map(s, yd)[-q:]
            x1 = period_map(f, s[:nx], u, self.parts.plant.physics_dt, self.parts.n_sub)
        xp = self.tick(s, yd)[:nx]
        return bool(np.abs(x1 - xp).max() <= TWIN_TOL * max(1.0, np.abs(x1).max()))

    def split_jacobian(self, s: np.ndarray,
                       yd: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """in: the loop state s, the reference row.  out: (∂tick/∂s, its entrywise error
        bound) composed from the parts map's Ridders Jacobian G = ∂[so', sc', u]/∂s and the
        plant's exact period Jacobian (:func:`tdo_mj.parts.plants.variational.period_jacobian`):
        ∂x'/∂s = Φ_x·[I 0 0 0] + Φ_u·∂u/∂s. The plant rows' bound: |Φ_u|·(G's u-row bound)
        plus γ_K times the absolute-value recursion composed the same way. None without an analytic
        twin, or when the twin's Φ(x, u) differs from the plant's by more than
        :data:`TWIN_TOL` at s or at s moved off rest (:meth:`_probe`; docs/theory.md §14.6)."""
        f = self.twin()
        if f is None:
            return None
        nx, q = self.nx, self.robot.q
        s = np.asarray(s, float)
        G, EG = ridders_jacobian(lambda z: self.parts_map(z, yd), s, *self.ridders_steps())
        u = self.parts_map(s, yd)[-q:]
        x1, Px, Pu, Pa = period_jacobian(f, s[:nx], u, self.parts.plant.physics_dt,
                                         self.parts.n_sub)
        if not (self._twin_agrees(f, s, yd, x1) and self._twin_agrees(f, s + self._probe(s), yd)):
            return None
        Sx = np.eye(nx, len(s))
        Jx = Px @ Sx + Pu @ G[-q:]
        mag = Pa[:, :nx] @ Sx + Pa[:, nx:] @ np.abs(G[-q:])
        K = operations(nx, q, self.parts.n_sub) + q + 1  # + the composition's product
        Ex = np.abs(Pu) @ EG[-q:] + _gamma(K) * mag
        return np.vstack([Jx, G]), np.vstack([Ex, EG])

    def ridders_steps(self) -> tuple[float, int, float | None]:
        """out: Ridders' (first relative step, levels, wide step): RIDDERS_STEP and
        WIDE_STEP; for an observer that declares a width within which its update is smooth
        (``smooth_within``, a robust exact differentiator's sliding set), a tenth of it,
        within [1e-9, SMOOTH_STEP], and no wide step (docs/theory.md §14.2)."""
        width = getattr(self.obs, "smooth_within", None)
        if width is None:
            return RIDDERS_STEP, RIDDERS_LEVELS, WIDE_STEP
        return float(np.clip(0.1 * width, 1e-9, SMOOTH_STEP)), RIDDERS_LEVELS, None

    def rest_point(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """in: an output y (q,).  out: (the loop state s at rest there, the reference row,
        the relative residual max |tick(s) − s| / max(1, |s₀|)) by damped Newton on
        tick(s) = s from the static guess s₀, with the cheap Jacobian."""
        s, yd = self.rest(np.asarray(y, float))
        self._res = res = self._residual(s, yd)  # linearise's polish measures the same
        r0 = res(s)
        for _ in range(12):  # damped Newton on F(s) = s: the rest point, stable or not
            if r0 < 1e-10:
                break
            s1, r1 = self._newton_step(s, r0, self.jacobian(s, yd), yd, res)
            if r1 >= r0:
                break
            s, r0 = s1, r1
        return s, yd, r0

    def _residual(self, s0: np.ndarray, yd: np.ndarray):
        scale = np.maximum(1.0, np.abs(s0))
        return lambda s: float(np.max(np.abs(self.tick(s, yd) - s) / scale))

    def _newton_step(self, s, r0, J, yd, res, solve: bool = False) -> tuple[np.ndarray, float]:
        """out: (s − λ·step, its residual) for the first λ of 1, ½, …, 1/16 that lowers the
        residual below r0, else (s, r0). The step: least squares, or (``solve``) the linear
        system itself — least squares drops the singular values of J − I below 1e-15 of the
        largest, which J's units (ten decades) make the slow ones."""
        A, r = J - np.eye(len(s)), self.tick(s, yd) - s
        try:
            step = np.linalg.solve(A, r) if solve else np.linalg.lstsq(A, r, rcond=None)[0]
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(A, r, rcond=None)[0]
        for lam in (1.0, 0.5, 0.25, 0.125, 0.0625):
            r1 = res(s - lam * step)
            if r1 < r0:
                return s - lam * step, r1
        return s, r0

    def linearise(self, y: np.ndarray, point: str) -> Linearisation:
        """in: an output y (q,) to rest at, a label.  out: the loop's rest state there
        (:meth:`rest_point`, then up to POLISH Newton steps with the careful Jacobian while
        the residual is above POLISH_TOL), the eigenvalues of the careful one-tick Jacobian
        at it and the certificate of its radius (:func:`tdo_mj.analysis.certify.certify` with
        Ridders' error estimate; docs/theory.md §14). Without a rest point (residual >
        REST_TOL) there is no certificate: the Linearisation has no radius and the verdict
        ``no rest point``."""
        y = np.asarray(y, float)
        s, yd, r0 = self.rest_point(y)
        res = self._res
        J, E = self.careful_jacobian(s, yd)
        for _ in range(POLISH):
            if r0 <= POLISH_TOL:
                break
            s1, r1 = self._newton_step(s, r0, J, yd, res, solve=True)
            if r1 >= r0:
                break
            s, r0 = s1, r1
            J, E = self.careful_jacobian(s, yd)
        cert = certify(J, E) if r0 <= REST_TOL else None
        ev = np.linalg.eigvals(J)
        ev = ev[np.argsort(-np.abs(ev), kind="stable")]
        return Linearisation(self.v.name, point, y, ev, r0, dominant_modes(self, J, MODES),
                             J, cert, E, s)


TWIN_TOL = 1e-12  # the twin's Φ(x, u) must equal the plant's to this (relative; §14.6)
TWIN_PROBE = 1e-2  # ... at the rest point and at a state this far off it (relative)
UNIT_ROUND = 2.2e-16  # u: the bound of one rounded operation, relative


def _gamma(k: int) -> float:
    """out: γ_k = k·u/(1 − k·u), the bound of k rounded operations in a chain (Higham)."""
    return k * UNIT_ROUND / (1.0 - k * UNIT_ROUND)


class _Held:
    """The lane plant of :meth:`LoopMap.parts_map`: reset to x, measured, never advanced
    (``apply`` only takes the torque)."""

    lanes = 1

    def __init__(self, nx: int):
        self.x = np.zeros((1, nx))

    def reset(self, x0: np.ndarray) -> None:
        self.x[:] = x0

    def state(self, out: np.ndarray) -> np.ndarray:
        out[:] = self.x
        return out

    def apply(self, u: np.ndarray, n_sub: int, lanes: np.ndarray | None = None) -> None:
        """in: the torque.  out: nothing (the plant stays at x)."""

    def unstable(self) -> None:
        return None


POLISH = 3  # Newton steps with the careful Jacobian after the cheap ones, at most
POLISH_TOL = 1e-9  # ... while the relative residual is above this
MODES = 3  # modes a Linearisation carries with their block shares


def _central_jacobian(f, s: np.ndarray, rel: float) -> np.ndarray:
    """out: ∂f/∂s by central differences, step ``rel · max(1, |s_j|)`` per column."""
    n = len(s)
    J = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h = rel * max(1.0, abs(s[j]))
        J[:, j] = (f(s + e) - f(s - e)) / (2 * h)
    return J


RIDDERS_STEP = 1e-4  # the first step, relative to max(1, |s_j|)
SMOOTH_STEP = 1e-6  # at most, for an observer with a smooth_within width
RIDDERS_LEVELS = 6  # central differences at steps h, h/2, …, h/2⁵
WIDE_STEP = 1e-2  # the second tableau's first step (relative), where no smooth_within
ROUND_OFF = 4 * 2.2e-16  # the rounding of one difference quotient, relative to |f|/h


def ridders_jacobian(f, s: np.ndarray, rel: float = RIDDERS_STEP,
                     levels: int = RIDDERS_LEVELS,
                     wide: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """in: a map f: Rⁿ → Rᵐ, a point s, the first relative step, how many halvings, a
    second (wider) first step or None.  out: (∂f/∂s, an entrywise error estimate) — per
    column, central differences at steps h·2⁻ⁱ extrapolated by the Neville tableau
    (Ridders): each entry takes the tableau value whose error estimate (its distance to the
    two values it was made of) is smallest, and that estimate, at least the round-off of
    the smallest step's quotient — or, where the quotients agree to the bit at every step
    (an entry that is exactly linear, zero included), the round-off of the value itself.
    Every entry's estimate is at least 4u of itself. With ``wide``, a second tableau from
    that first step refines an entry where its estimate is smaller (the round-off floor
    falls as 1/h where the map is smooth over the wider step) and the two agree; where they
    disagree, :func:`_two_tableaux` says which estimate stands (docs/theory.md §14.2)."""
    s = np.asarray(s, float)
    f0 = np.abs(f(s))
    cols = []
    for j in range(len(s)):
        scale = max(1.0, abs(s[j]))
        d, e = _ridders_column(f, s, j, rel * scale, levels, f0)
        if wide is not None:
            dw, ew = _ridders_column(f, s, j, wide * scale, levels, f0)
            d, e = _two_tableaux(d, e, dw, ew)
        cols.append((d, e))
    return np.column_stack([c[0] for c in cols]), np.column_stack([c[1] for c in cols])


RESOLVED = 1e-3  # a tableau whose estimate is below this share of its value (or of the
# disagreement, for an entry near 0) claims the entry


def _two_tableaux(d, e, dw, ew) -> tuple[np.ndarray, np.ndarray]:
    """in: one column from the first tableau (values, estimates) and from the wide one.
    out: the column kept (docs/theory.md §14.2). Where the two agree within the sum of their
    estimates, the smaller estimate's entry. Where they do not and the wide one claims the
    entry (estimate ≤ RESOLVED of its value or of the disagreement), two confident tableaux
    disagree: the entry of
    the smaller estimate, the disagreement plus the larger estimate (the two tableaux' steps are
    not powers of two apart, so their rounding differs; within one tableau it can repeat
    from step to step, and its estimate then misses it). Where the wide one does not claim
    it (a wide step across a near-singularity of the map), the first's entry stands."""
    gap = np.abs(dw - d)
    agree = gap <= e + ew
    claims = ew <= RESOLVED * np.maximum(np.abs(dw), gap)
    use = (ew < e) & (agree | claims)
    return np.where(use, dw, d), np.where(~agree & claims, gap + np.maximum(e, ew),
                                          np.where(use, ew, e))


def _ridders_column(f, s, j, h, levels, f0) -> tuple[np.ndarray, np.ndarray]:
    """out: (column j of ∂f/∂s, its error estimate) by :func:`ridders_jacobian`'s rule."""
    e = np.zeros(len(s))

    def central(h):
        e[j] = h
        return (f(s + e) - f(s - e)) / (2 * h)

    row = [central(h)]
    best, err = row[0], np.full(len(f0), np.inf)
    same = np.ones(len(f0), bool)  # the quotients agree to the bit at every step
    for i in range(1, levels):
        h /= 2.0
        new = [central(h)]
        same &= new[0] == row[0]
        fac = 4.0
        for k in range(1, i + 1):  # Neville: eliminate the h^(2k) error term
            new.append((new[k - 1] * fac - row[k - 1]) / (fac - 1.0))
            fac *= 4.0
            e_k = np.maximum(np.abs(new[k] - new[k - 1]), np.abs(new[k] - row[k - 1]))
            better = e_k <= err
            best, err = np.where(better, new[k], best), np.where(better, e_k, err)
        row = new
    floor = ROUND_OFF * np.abs(best)  # no entry is known to better than its own ulps
    floor = np.where(same, floor, np.maximum(floor, ROUND_OFF * np.maximum(f0, 1.0) / h))
    return best, np.maximum(err, floor)


def analyze(sc: Scenario) -> list[Linearisation]:
    """in: a scenario.  out: each variant's loop linearised at the start output and at the
    step target (or the sine's offset); NotLinearisableError (a UserError) for the first variant
    that cannot be."""
    return [lin for v in sc.variants for lin in _points(sc, v)]


def analyze_each(sc: Scenario) -> tuple[list[Linearisation], dict[str, str]]:
    """in: a scenario.  out: (:func:`analyze` of every variant that can be linearised,
    {variant: why not} of the others); NotLinearisableError when none can."""
    out, cannot, errors = [], {}, []
    for v in sc.variants:
        try:
            out += _points(sc, v)
        except NotLinearisableError as e:
            cannot[v.name] = e.reason
            errors.append(e)
    if not out:
        raise errors[0]
    return out, cannot


def _points(sc: Scenario, v: Variant) -> list[Linearisation]:
    """out: the variant's loop linearised at its start output and at its target."""
    lm = LoopMap(sc, v)
    y0 = sc.robot.outputs_of(runner.initial_state(sc, lm.parts.true_params))
    r = sc.reference
    target = np.array(r.target) if r.kind == "step" else (
        np.array(r.offset) if r.offset is not None else y0)
    return [lm.linearise(y, point) for point, y in (("start", y0), ("target", target))]
