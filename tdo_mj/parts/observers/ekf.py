"""The extended Kalman filter on the robot's own equations (docs/theory.md §12.6).

The state is the plant state x (links' (angle, rate), then motors'), the model the
controller's (``ctx.model_params``: the scenario's ``controller.model_scale`` applies), the
measurement the link angles y = H x. One update per sample, with u(k−1) held over the
period L:

    predict   x⁻ = F(x̂(k−1), u(k−1))      m classical RK4 sub-steps of L/m on ẋ = f(x, u)
              P⁻ = Φ P Φᵀ + Q_d            Φ = ∂F/∂x by complex step (or forward
                                           differences), every column in one batched call
    update    K = P⁻Hᵀ S⁻¹, S = H P⁻ Hᵀ + R,  x̂ = x⁻ + K (y − H x⁻),  P = P⁻ − K S Kᵀ

in square-root form: the filter carries the Cholesky factor C of P (P = C Cᵀ) — C⁻ by a
Cholesky factorisation of P⁻, the update by one QR of the array [[R^½, H C⁻], [0, C⁻]].
P stays positive definite with an exact sensor (R at :data:`R_FLOOR`) and the carried state
has one fixed point, the stabilising one (P itself would also admit the other, indefinite
solutions of the Riccati equation, where ``tdo-mj analyze``'s Newton search lands).

``Q_d`` is white acceleration noise of spectral density q (rad²/s³) on every rate, each
(angle, rate) pair discretised as ``q [[L³/3, L²/2], [L²/2, L]]``; R = diag(σ²) with σ the
sensor's √(σ_noise² + Δ²/12) (or the parameter ``r``), floored at :data:`R_FLOOR`.
Outputs: ``x_hat`` = x̂(k), ``z_hat`` = v(x̂(k)), ``d_hat`` = the model's y⁽ⁿ⁾ at x̂(k−1)
with u(k−1) (the oracle's definition, on the estimate), ``a_hat`` = d_hat − b̄ u(k−1)
with the controller's b̄ — the filter knows the model's input, so it is input-aware.
"""

from dataclasses import fields, replace

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import short
from tdo_mj.parts.observers.base import MEAS_STD_FLOOR as R_FLOOR
from tdo_mj.parts.registry import Kind, Param, Tune, register
from tdo_mj.parts.robots.robot import Params, Robot, rows, stack_params

EPS_FD = float(np.sqrt(np.finfo(float).eps))  # forward-difference step, relative (≈ 1.5e-8)
H_CS = 1e-20  # complex-step size: no subtraction, so any tiny value is exact to round-off
JACOBIANS = ("complex", "forward")
REST_ITERATIONS = 20  # rest_state: DARE and Newton alternations, at most


def lane_fields(ps: list[Params], column: bool) -> Params:
    """in: one parameter set per lane, whether the robot's functions will see lanes × columns.
    out: one set whose fields are floats where every lane agrees and (B,) arrays — (B, 1)
    with ``column`` — where they differ, so the robot's element-wise arithmetic broadcasts
    each lane's own value (and a shared constant stays a plain number)."""
    out = {}
    for f in fields(ps[0]):
        v = np.array([float(getattr(p, f.name)) for p in ps])
        out[f.name] = float(v[0]) if (v == v[0]).all() else (v[:, None] if column else v)
    return replace(ps[0], **out)


def white_acceleration_q(nx: int, L: float, q: np.ndarray) -> np.ndarray:
    """in: state size, period, spectral densities q (B,).  out: Q_d (B, nx, nx) — for each
    (angle, rate) pair the exact discretisation of a double integrator driven by white
    acceleration noise of density q: ``q [[L³/3, L²/2], [L²/2, L]]`` (docs/theory.md §12.6)."""
    blk = np.array([[L**3 / 3, L**2 / 2], [L**2 / 2, L]])
    return np.asarray(q, float)[:, None, None] * np.kron(np.eye(nx // 2), blk)


def initial_factor(nx: int, p0: np.ndarray) -> np.ndarray:
    """in: state size, p0 (B, 2) = [angle std, rate std].  out: C(0) (B, nx, nx), diagonal:
    p0[0] on every angle, p0[1] on every rate (P(0) = C(0)²)."""
    C = np.zeros((len(p0), nx, nx))
    C[:, np.arange(0, nx, 2), np.arange(0, nx, 2)] = p0[:, :1]
    C[:, np.arange(1, nx, 2), np.arange(1, nx, 2)] = p0[:, 1:]
    return C


def cholesky(P: np.ndarray) -> np.ndarray:
    """in: (B, n, n) symmetric.  out: the lower Cholesky factors; a lane that is not
    positive definite (a diverged one: inf or NaN) gets NaN instead of stopping the rest."""
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        out = np.full_like(P, np.nan)
        for i, Pi in enumerate(P):
            try:
                out[i] = np.linalg.cholesky(Pi)
            except np.linalg.LinAlgError:
                pass
        return out


def forward_substitution(Lo: np.ndarray, b: np.ndarray) -> np.ndarray:
    """in: lower-triangular Lo (B, q, q), b (B, q).  out: w (B, q) with Lo w = b — one
    pass per output, over all lanes at once (a NaN lane stays NaN, stopping nothing)."""
    w = np.empty_like(b)
    for i in range(b.shape[1]):
        w[:, i] = (b[:, i] - np.einsum("bj,bj->b", Lo[:, i, :i], w[:, :i])) / Lo[:, i, i]
    return w


def pow2_near(v: np.ndarray) -> np.ndarray:
    """out: the power of two nearest each v > 0 (scaling by it is exact in floating point)."""
    return np.exp2(np.round(np.log2(v)))


class ExtendedKalmanFilter:
    """in: y(k) (B, q) link angles, u(k−1) (B, p)  out: x_hat (B, nx), z_hat (B, nz),
    d_hat (B, q), a_hat (B, q) (:mod:`tdo_mj.parts.contracts`; docs/theory.md §12.6).

    ``model_params``: one controller model per lane (its ``robot.input_gain`` is the b̄ of
    a_hat); ``q_psd`` (B,) the process-noise density; ``r_std`` (B, q) the measurement std
    (floored at :data:`R_FLOOR`); ``p0`` (B, 2) the initial std of every angle and of
    every rate; ``substeps`` RK4 sub-steps per period; ``jacobian`` ``"complex"`` (exact to
    round-off) or ``"forward"`` (differences, ≈1e-8 relative). ``P`` (B, nx, nx) is C Cᵀ."""

    needs_state = False
    input_aware = True

    def __init__(self, robot: Robot, L: float, model_params: list[Params], q_psd: np.ndarray,
                 r_std: np.ndarray, p0: np.ndarray, substeps: int = 2,
                 jacobian: str = "complex"):
        if jacobian not in JACOBIANS:
            raise ValueError(f"jacobian: expected one of {JACOBIANS}, got {jacobian!r}")
        self.robot, self.L = robot, float(L)
        self.degrees = robot.degrees
        self.lanes = B = len(model_params)
        self.nx = nx = robot.n_state
        self.q = q = robot.q
        self.m, self.jacobian = int(substeps), jacobian
        self._plist = list(model_params)
        self._pc = lane_fields(self._plist, column=True)  # for (B, columns, nx) calls
        self._pz = self._plist[0] if B == 1 else lane_fields(self._plist, column=False)
        self._gain = robot.input_gain(self._plist[0] if B == 1 else stack_params(self._plist))
        self._idx = np.arange(0, 2 * q, 2)  # y = x[..., 0:2q:2]
        self._sig = np.maximum(np.broadcast_to(np.asarray(r_std, float), (B, q)), R_FLOOR)
        self._c = pow2_near(self._sig.min(axis=1))  # (B,) the unit C is carried in
        self._Qd = white_acceleration_q(nx, self.L, np.broadcast_to(q_psd, (B,)))
        self._C0 = initial_factor(nx, np.broadcast_to(np.asarray(p0, float), (B, 2)))
        self._tril = np.tril_indices(nx)
        self.x_hat = np.zeros((B, nx))
        self.C = np.zeros((B, nx, nx))
        self.z_hat = np.zeros((B, robot.nz))
        self.d_hat = np.zeros((B, q))
        self.a_hat = np.zeros((B, q))
        self._ab: tuple | None = None
        self._x_prev = np.zeros((B, nx))
        self._has_ab = robot.a_b is not None  # else y⁽ⁿ⁾ from highest_derivative
        self._buffers()

    def _buffers(self) -> None:
        """The arrays one update works in (the RK4 batch, Φ, the QR pre-array)."""
        B, nx, q = self.lanes, self.nx, self.q
        if self.jacobian == "complex":
            self._X = np.zeros((B, nx, nx), complex)
            self._pert = 1j * H_CS * np.eye(nx)
        else:
            self._X = np.zeros((B, nx + 1, nx))
        self._diag = np.arange(nx)
        self._U = np.zeros((B, 1, q))
        self._Phi = np.zeros((B, nx, nx))
        self._F = np.zeros((B, nx))
        self._T = np.zeros((B, nx, nx))
        self._pre = np.zeros((B, q + nx, q + nx))  # [[R^½, H C⁻], [0, C⁻]]ᵀ for the QR
        self._pre[:, np.arange(q), np.arange(q)] = self._sig

    @property
    def P(self) -> np.ndarray:
        """out: the covariance (B, nx, nx) = C Cᵀ (a new array)."""
        return self.C @ self.C.transpose(0, 2, 1)

    # --- the contract ------------------------------------------------------------------

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None) -> None:
        """x̂(0) = the model's static rest at y(0) (per lane, ``robot.rest_state``), P(0) =
        diag(p0_angle² on every angle, p0_rate² on every rate); d_hat = a_hat = 0."""
        y0 = np.asarray(y0, float).reshape(self.lanes, self.q)
        for i, p in enumerate(self._plist):
            self.x_hat[i] = self.robot.rest_state(y0[i], p)
        self.C[:] = self._C0
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0
        self._emit()

    def get_state(self) -> np.ndarray:
        """out: (B, nx + nx(nx+1)/2) [x̂(k), the lower triangle of C(k)/c row by row] — all
        the filter carries; c (per lane) is the power of two nearest the smallest
        measurement std, so C reads in units of R^½ (entries near 1, where the loop's
        linearisation takes its finite-difference steps) and the round trip is exact."""
        Cs = self.C[:, self._tril[0], self._tril[1]] / self._c[:, None]
        return np.concatenate([self.x_hat, Cs], axis=1)

    def set_state(self, s: np.ndarray) -> None:
        """in: (B, m) as :meth:`get_state` gives.  The outputs are re-emitted from x̂."""
        s = np.asarray(s, float)
        self.x_hat[:] = s[:, :self.nx]
        self.C[:] = 0.0
        self.C[:, self._tril[0], self._tril[1]] = s[:, self.nx:] * self._c[:, None]
        self._emit()

    def rest_state(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """in: a constant measurement y (B, q) and torque u (B, p).  out: (B, m) the carried
        state the filter comes to rest in (:meth:`get_state`'s layout): the covariance at
        the stabilising solution of the Riccati equation of the model linearised there
        (scipy's DARE), the estimate at the fixed point x̂ = F(x̂) + K (y − H F(x̂)) by
        Newton's method, the two alternated until x̂ moves by less than 1e-14 (relative) —
        where ``tdo-mj analyze`` linearises the loop (docs/theory.md §12.6)."""
        import warnings

        from scipy.linalg import LinAlgWarning, solve_discrete_are  # only for a rest point

        B, nx, H = self.lanes, self.nx, np.eye(self.nx)[self._idx]
        y = np.asarray(y, float).reshape(B, self.q)
        u = np.asarray(u, float).reshape(B, -1)
        x = np.stack([self.robot.rest_state(y[i], p) for i, p in enumerate(self._plist)])
        done = np.zeros(B, bool)
        out = np.empty((B, nx + len(self._tril[0])))
        for _ in range(REST_ITERATIONS):
            F, Phi = (a.copy() for a in self.propagate(x, u))  # every lane in one pass
            for i in np.flatnonzero(~done):
                R = np.diag(self._sig[i] ** 2)
                with warnings.catch_warnings():  # rcond ~1e-17 on the arm's units; the
                    warnings.simplefilter("ignore", LinAlgWarning)  # residual judges the rest
                    Pm = solve_discrete_are(Phi[i].T, H.T, self._Qd[i], R)  # the prior's P⁻
                S = H @ Pm @ H.T + R
                K = np.linalg.solve(S, H @ Pm).T
                g = F[i] + K @ (y[i] - H @ F[i]) - x[i]
                x[i] -= np.linalg.solve((np.eye(nx) - K @ H) @ Phi[i] - np.eye(nx), g)
                Pp = Pm - K @ S @ K.T  # the posterior, what the filter carries
                C = np.linalg.cholesky(0.5 * (Pp + Pp.T))
                out[i] = np.concatenate([x[i], C[self._tril] / self._c[i]])
                done[i] = np.max(np.abs(g)) <= 1e-14 * max(1.0, float(np.max(np.abs(x[i]))))
            if done.all():
                break
        return out

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        """in: y(k) (B, q), u(k−1) (B, p) (x, the true state, is not read).  d_hat and a_hat
        at x̂(k−1), then predict over L and correct with y(k); x_hat, z_hat at k."""
        self._input_part(u_prev)
        self._predict(u_prev)
        self._correct(y)
        self._emit()

    # --- the steps ----------------------------------------------------------------------

    def _input_part(self, u_prev: np.ndarray) -> None:
        """d_hat = y⁽ⁿ⁾ of the model at x̂(k−1) with u(k−1); a_hat = d_hat − b̄(ŷ(k−1)) u(k−1)
        with the controller's b̄ (``robot.input_gain``) — a(x̂(k−1)) wherever y⁽ⁿ⁾ = a + b̄ u
        (the arm, the flexible joint), the time-delay controller's own lumped term
        otherwise (the SCARA, whose b = M⁻¹N is not its b̄; docs/theory.md §12.6)."""
        up = rows(u_prev)
        if self._ab is not None:
            a, b = self._ab
            self.d_hat[:] = a + b * up
        else:
            self.d_hat[:] = self.robot.highest_derivative(rows(self._x_prev), up, self._pz)
        bbar = self._gain(self._x_prev[:, self._idx])
        np.multiply(bbar, u_prev, out=self.a_hat)
        np.subtract(self.d_hat, self.a_hat, out=self.a_hat)

    def propagate(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """in: x (B, nx), u (B, p) held over L.  out: (F(x, u) (B, nx), Φ = ∂F/∂x
        (B, nx, nx)) — m RK4 steps of the model on [x + perturbation_j] in one batched
        pass (views of the filter's buffers: copy to keep)."""
        X, Phi = self._X, self._Phi
        if self.jacobian == "complex":  # row j: x + i h e_j; Re → F(x), Im / h → ∂F/∂x_j
            np.add(x[:, None, :], self._pert, out=X)
        else:  # row 0: x; row j: x + δ_j e_j, δ_j the step as represented
            delta = (x + EPS_FD * np.maximum(1.0, np.abs(x))) - x
            X[:] = x[:, None, :]
            X[:, 1 + self._diag, self._diag] += delta
        self._U[:, 0] = u
        Xe = self._rk4(X)
        if self.jacobian == "complex":
            self._F[:] = Xe[:, 0].real
            np.divide(Xe.imag.transpose(0, 2, 1), H_CS, out=Phi)
        else:
            self._F[:] = Xe[:, 0]
            np.subtract(Xe[:, 1:], Xe[:, :1], out=self._T)
            self._T /= delta[:, :, None]
            Phi[:] = self._T.transpose(0, 2, 1)
        return self._F, Phi

    def _predict(self, u_prev: np.ndarray) -> None:
        """x⁻ = F(x̂, u), C⁻ = chol(Φ C Cᵀ Φᵀ + Q_d)."""
        F, Phi = self.propagate(self.x_hat, u_prev)
        self.x_hat[:] = F
        np.matmul(Phi, self.C, out=self._T)
        P = np.matmul(self._T, self._T.transpose(0, 2, 1))
        P += self._Qd
        self.C[:] = cholesky(P)

    def _rk4(self, X: np.ndarray) -> np.ndarray:
        """in: states (B, c, nx).  out: them advanced by L in m classical RK4 steps, u held."""
        f, U, p = self.robot.dynamics, self._U, self._pc
        h = self.L / self.m
        for _ in range(self.m):
            k1 = f(X, U, p)
            k2 = f(X + (0.5 * h) * k1, U, p)
            k3 = f(X + (0.5 * h) * k2, U, p)
            k4 = f(X + h * k3, U, p)
            k2 += k3
            k2 *= 2.0
            k2 += k1
            k2 += k4
            k2 *= h / 6.0
            X = X + k2
        return X

    def _correct(self, y: np.ndarray) -> None:
        """The measurement update with y(k): QR of the transposed pre-array gives the
        lower-triangular post-array [[S^½, 0], [K̄, C⁺]] (columns signed for a positive
        diagonal, so C is the Cholesky factor of P⁺); x̂ += K̄ (S^½)⁻¹ (y − H x⁻)."""
        q, C, pre = self.q, self.C, self._pre
        pre[:, q:, :q] = C[:, self._idx, :].transpose(0, 2, 1)  # (H C⁻)ᵀ
        pre[:, q:, q:] = C.transpose(0, 2, 1)
        post = np.linalg.qr(pre, mode="r").transpose(0, 2, 1)  # lower, post postᵀ = pre'
        d = post[:, np.arange(q + self.nx), np.arange(q + self.nx)]
        post *= np.where(d < 0, -1.0, 1.0)[:, None, :]
        nu = np.asarray(y, float) - self.x_hat[:, self._idx]
        w = forward_substitution(post[:, :q, :q], nu)  # (S^½)⁻¹ ν
        self.x_hat += np.matmul(post[:, q:, :q], w[:, :, None])[:, :, 0]
        C[:] = post[:, q:, q:]

    def _emit(self) -> None:
        """z_hat = v(x̂(k)); a(x̂), b(x̂) kept for the next d_hat (or x̂ itself)."""
        x, p, r = rows(self.x_hat), self._pz, self.robot
        if r.canonical_a_b is not None:
            z, a, b = r.canonical_a_b(x, p)
            self._ab = (a, b)
        else:
            z = r.canonical(x, p)
            self._ab = r.a_b(x, p) if self._has_ab else None
        self.z_hat[:] = z
        self._x_prev[:] = self.x_hat


# --- The scenario kind 'ekf' -----------------------------------------------------------------

def build(params: list[dict], ctx) -> ExtendedKalmanFilter:
    """in: one validated parameter dict per lane, the context.  out: the lanes' EKF on the
    controller's model (docs/theory.md §12.6)."""
    B, q = ctx.lanes, ctx.q
    std = np.zeros((B, q)) if ctx.meas_std is None else np.asarray(ctx.meas_std, float)
    r = np.array([std[i] if p["r"] is None else np.full(q, p["r"]) for i, p in
                  enumerate(params)]).reshape(B, q)
    return ExtendedKalmanFilter(ctx.robot, ctx.L, list(ctx.model_params),
                                np.array([p["q"] for p in params], float), r,
                                np.array([p["p0"] for p in params], float),
                                int(params[0]["substeps"]), params[0]["jacobian"])


def _jacobian_choice(v, path: str, where) -> str:
    """out: v, checked to be ``complex`` or ``forward`` (a kind's Param is checked by
    :func:`tdo_mj.base.schema.check_value`, which has no ``choice`` type)."""
    if v not in JACOBIANS:
        raise UserError(f"{path}: expected one of {', '.join(JACOBIANS)}, got {short(v)}")
    return v


def _register() -> None:
    register(Kind(
        "observer", "ekf", "extended Kalman filter on the controller's model, measuring the "
        "link angles (docs/theory.md §12.6)",
        (Param("q", "process noise: white acceleration of this spectral density on every "
                    "rate (links and motors), rad²/s³", default=10.0, lo=0, lo_open=True),
         Param("r", "measurement std, rad (none: the sensor's √(σ² + Δ²/12)); floored at "
                    "1e-9", default=None, lo=0, lo_open=True),
         Param("p0", "initial std of every angle (rad) and every rate (rad/s) about the "
                     "model's rest at y(0)", type="numbers", length=2, default=[0.01, 0.1],
               lo=0, lo_open=True),
         Param("substeps", "RK4 sub-steps per control period in the prediction",
               type="integer", default=2, lo=1, hi=1000),
         Param("jacobian", "Φ = ∂F/∂x by complex step (exact to round-off) or forward "
                           "differences (≈1e-8 relative)", type="custom", default="complex",
               parse=_jacobian_choice, type_doc="`complex` \\| `forward`")),
        build, batch_key=lambda p: (p["substeps"], p["jacobian"]),
        label=lambda p: f"q = {p['q']:g}", tune=Tune("q", 1.0e-8, 1.0e8)))


_register()
