"""The plant's one-period map differentiated exactly (docs/theory.md §14.6).

Φ(x, u): n_sub classical RK4 steps of the robot's equations ẋ = f(x, u) with u held (the
analytic twin of the MJCF: the same equations, the same integrator and step). Its Jacobian
[Φ_x Φ_u] is propagated through every RK4 stage by the variational equation (the chain rule
on the stages, no differences), with the dynamics Jacobian [f_x f_u] at each stage by complex
step: ``f(x + i·t·e_j).imag / t`` has no subtractive cancellation, so it is exact to round-off
for any t small enough that the t² term vanishes (t = 1e-30).
"""

from collections.abc import Callable

import numpy as np

Dynamics = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (x (…, nx), u (…, m)) → ẋ
CS_STEP = 1e-30  # the complex step: t² terms are below round-off for any |f''| < 1e270


def dynamics_jacobian(f: Dynamics, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """in: a complex-safe, lane-shaped dynamics f, a state x (nx,), an input u (m,).
    out: [f_x f_u] (nx, nx + m) by complex step, all columns in one lane-shaped call."""
    nx, m = len(x), len(u)
    probe = np.eye(nx + m) * (1j * CS_STEP)
    X = x[None, :] + probe[:, :nx]
    U = u[None, :] + probe[:, nx:]
    return (np.asarray(f(X, U)).imag / CS_STEP).T


def rk4_step(f: Dynamics, x: np.ndarray, u: np.ndarray, h: float, M: np.ndarray,
             Ma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """in: f, x (nx,), u (m,), the step h, M = ∂x/∂(x₀, u) (nx, nx + m) and Ma, the same
    recursion run on absolute values.  out: (x after one classical RK4 step, its
    ∂/∂(x₀, u), its Ma) — each stage k_i = f(X_i, u) with dk_i = f_x(X_i) dX_i + f_u(X_i) du,
    dX_i = dx + c_i h dk_{i−1}; Ma bounds the sum of the absolute terms of every entry
    (the round-off of M is at most γ_K·Ma, K the operations of the chain)."""
    nx = len(x)
    dU = np.zeros((len(u), M.shape[1]))
    dU[:, nx:] = np.eye(len(u))
    ks, dks, das = [], [], []
    X, dX, dXa = x, M, Ma
    for c in (0.5, 0.5, 1.0, None):
        A = dynamics_jacobian(f, X, u)
        ks.append(np.asarray(f(X[None], u[None]))[0])
        dks.append(A[:, :nx] @ dX + A[:, nx:] @ dU)
        das.append(np.abs(A[:, :nx]) @ dXa + np.abs(A[:, nx:]) @ dU)
        if c is not None:
            X = x + c * h * ks[-1]
            dX, dXa = M + c * h * dks[-1], Ma + c * h * das[-1]
    x1 = x + (h / 6.0) * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
    M1 = M + (h / 6.0) * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
    Ma1 = Ma + (h / 6.0) * (das[0] + 2 * das[1] + 2 * das[2] + das[3])
    return x1, M1, Ma1


def period_jacobian(f: Dynamics, x: np.ndarray, u: np.ndarray, h: float,
                    n_sub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """in: f, the state x (nx,) and held input u (m,) at the start of the period, the
    physics step h, the steps per period.  out: (x' = Φ(x, u), Φ_x (nx, nx), Φ_u (nx, m),
    |Φ| (nx, nx + m): the recursion on absolute values) — Φ_x, Φ_u exact to round-off (the
    variational RK4 with complex-step stage Jacobians), their rounding at most
    γ_K·|Φ| with K = :func:`operations`."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    nx = len(x)
    M = np.hstack([np.eye(nx), np.zeros((nx, len(u)))])
    Ma = M.copy()
    for _ in range(n_sub):
        x, M, Ma = rk4_step(f, x, u, h, M, Ma)
    return x, M[:, :nx], M[:, nx:], Ma


def operations(nx: int, m: int, n_sub: int) -> int:
    """out: K, the longest chain of rounded operations behind one entry of Φ_x or Φ_u:
    per step four stages, each a product of length nx + m plus its stage update and the
    final combination (+ 8), and one for the complex step's stage Jacobian."""
    return n_sub * (4 * (nx + m + 3) + 8)


def period_map(f: Dynamics, x: np.ndarray, u: np.ndarray, h: float, n_sub: int) -> np.ndarray:
    """out: Φ(x, u) alone: n_sub classical RK4 steps — the integrator of
    :class:`tdo_mj.parts.plants.AnalyticPlant` (its ``step`` calls this)."""
    x = np.asarray(x, float)
    for _ in range(n_sub):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
