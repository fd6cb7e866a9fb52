"""TDO gain design and error analysis (paper eqs. 15-24 as corrected in docs/theory.md §4).

Pure functions. Sign convention: K multiplies ``ẑ1 − y`` (eq. 13), gains are negative.
Error characteristic polynomial with ``c = (1 − α)/(αL)``::

    s (s + c) (s^(n-1) − K1 s^(n-2) − … − K_(n-1)) − K_n/(αL) = 0
"""

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import POLE_LIMIT, num


@dataclass(frozen=True)
class Design:
    """One admissible solution of the gain selection."""

    alpha: float
    K: tuple[float, ...]
    poles: tuple[complex, ...]  # recomputed from (K, alpha, L)
    L: float

    @property
    def steady_factor(self) -> float:
        return steady_factor(self.K)

    def as_json(self) -> dict:
        return {"alpha": self.alpha, "K": list(self.K),
                "poles": [[p.real, p.imag] for p in self.poles],
                "steady_factor": self.steady_factor}


def char_poly(K: np.ndarray, alpha: float, L: float) -> np.ndarray:
    """in: gains K (n,), α, L.  out: monic coefficients, highest power first, of the error
    characteristic polynomial (degree n + 1)."""
    K = np.asarray(K, float)
    n = len(K)
    c = (1 - alpha) / (alpha * L)
    inner = np.concatenate([[1.0], -K[: n - 1]])  # s^(n-1) − K1 s^(n-2) − … − K_(n-1)
    poly = np.polymul([1.0, c, 0.0], inner)
    poly[-1] -= K[-1] / (alpha * L)
    return poly


def error_poles(K: np.ndarray, alpha: float, L: float) -> np.ndarray:
    """in: K, α, L.  out: the n + 1 poles of the observation-error dynamics."""
    return _sorted(np.roots(char_poly(K, alpha, L)))


def augmented_error_matrix(K: np.ndarray, alpha: float, L: float) -> np.ndarray:
    """out: Ã of eq. 15 for ẽ = [e1..e_n, ė_n]: ė_j = e_(j+1) + K_j e1 (j < n),
    ė_n = e_(n+1), ė_(n+1) = (K_n e1 − (1 − α) e_(n+1)) / (αL). Its eigenvalues are
    :func:`error_poles`."""
    K = np.asarray(K, float)
    n = len(K)
    A = np.zeros((n + 1, n + 1))
    for j in range(n - 1):
        A[j, j + 1] = 1.0
        A[j, 0] += K[j]
    A[n - 1, n] = 1.0
    A[n, 0] = K[-1] / (alpha * L)
    A[n, n] = -(1 - alpha) / (alpha * L)
    return A


def steady_factor(K: np.ndarray) -> float:
    """out: sqrt(1 + K1² + … + K_(n-1)²) / |K_n| — eq. 19's gain on β."""
    K = np.asarray(K, float)
    return float(np.sqrt(1 + np.sum(K[:-1] ** 2)) / abs(K[-1]))


def theorem1(K: np.ndarray, alpha: float, L: float, P_: float, Psi: float,
             Phi: float) -> dict[str, float]:
    """in: K, α, L and the bounds |a| < P, |ψ| < Ψ, |φ| < Φ.  out: β, the steady-state bound
    ``steady_factor · β`` (eq. 19) and the ball radius ``δ = ‖T⁻¹‖‖T‖ · steady_factor · β``
    (eq. 18), with T the eigenvector transform of Ã."""
    beta = (1 - alpha) * P_ + alpha * L * Psi + alpha * Phi
    _, V = np.linalg.eig(augmented_error_matrix(K, alpha, L))
    cond = float(np.linalg.norm(V, 2) * np.linalg.norm(np.linalg.inv(V), 2))
    f = steady_factor(K)
    return {"beta": beta, "steady_bound": f * beta, "delta": cond * f * beta,
            "cond_T": cond}


def theorem1_measured(E: np.ndarray, d_true: np.ndarray, K: np.ndarray, alpha: float,
                      L: float) -> dict[str, float]:
    """in: a run's state error E (m, n) of one subsystem and its true y⁽ⁿ⁾ (m,).  out:
    :func:`theorem1` with P, Ψ, Φ measured from the run (P = max|y⁽ⁿ⁾|, Φ = max of its
    one-step change, Ψ = max gap between the Euler and central derivative of e_n), plus
    those bounds. The bound is then a statement about this run (the paper's P, Ψ, Φ are
    a priori bounds nobody prints for the arm)."""
    P_ = float(np.abs(d_true).max())
    Phi = float(np.abs(np.diff(d_true)).max())
    en = E[:, -1]
    psi = (en[1:-1] - en[:-2]) / L - (en[2:] - en[:-2]) / (2 * L)
    Psi = float(np.abs(psi).max())
    return {**theorem1(K, alpha, L, P_, Psi, Phi), "P": P_, "Psi": Psi, "Phi": Phi}


def steady_error(K: np.ndarray, alpha: float, a: float) -> np.ndarray:
    """out: the continuous-time steady error of ẑ for a constant ``y⁽ⁿ⁾ = a``:
    ``e1 = (1 − α) a / K_n`` and ``e_(j+1) = −K_j (1 − α) a / K_n`` (j < n); the top one
    equals ``−(Σ 1/|p|) a`` over the error poles."""
    K = np.asarray(K, float)
    e1 = (1 - alpha) * a / K[-1]
    return np.concatenate([[e1], -K[:-1] * e1])


def design(poles: list[complex], L: float) -> list[Design]:
    """in: n + 1 desired poles (conjugate pairs), sample time L.  out: every admissible
    (α ∈ (0, 1), real K) solution, each checked by recomputing its poles.
    Raises UserError naming the condition that fails when there is none."""
    poles = [complex(p) for p in poles]
    _check_poles(poles, L)
    out, roots, constraint, A = _solve(poles, L)
    if not out:
        rs = ", ".join(format_pole(r) for r in roots)
        extra = ""
        if len(poles) == 3:
            extra = (f"; for n = 2 a real c needs A1² ≥ 4·A2, here A1² = {A[0] ** 2:.6g} < "
                     f"4·A2 = {4 * A[1]:.6g}" if A[0] ** 2 < 4 * A[1] else "")
        shown = " ".join(format_pole(p) for p in poles)
        raise UserError(f"poles {shown}: no admissible solution — "
                        f"the constraint {constraint} has no real root c > 0 (roots: {rs})"
                        f"{extra}{_suggestion(poles, L)}")
    return out


def _solve(poles: list[complex], L: float) -> tuple[list[Design], np.ndarray, str, np.ndarray]:
    """in: n + 1 checked poles, L.  out: (the admissible solutions, possibly none; the roots
    c of the constraint; the constraint as text; the coefficients A1 … A_(n+1))."""
    A = np.real(np.poly(poles))[1:]  # A1 .. A_(n+1)
    n = len(poles) - 1
    # K_j as polynomials in c (low power first): K1 = c − A1, K_j = −A_j − c K_(j−1).
    Kc = [np.array([-A[0], 1.0])] if n > 1 else []  # n = 1: K1 = −αL·A2 alone
    for j in range(1, n - 1):
        Kc.append(P.polysub([-A[j]], P.polymulx(Kc[-1])))
    if n == 1:
        roots = np.array([A[0]], dtype=complex)  # s(s + c) − K1/(αL): c = A1
        constraint = "c = A1"
    else:
        g = P.polyadd([A[n - 1]], P.polymulx(Kc[n - 2]))  # A_n + c K_(n−1)(c) = 0
        roots = P.polyroots(g)
        constraint = f"A{n} + c·K{n - 1}(c) = 0"
    out = []
    for c in roots:
        if abs(c.imag) > 1e-9 * max(1.0, abs(c.real)) or c.real <= 0:
            continue
        c = float(c.real)
        alpha = 1.0 / (1.0 + c * L)
        K = [float(P.polyval(c, k)) for k in Kc] + [float(-alpha * L * A[n])]
        got = error_poles(np.array(K), alpha, L)
        want = _sorted(np.array(poles))
        if np.all(np.abs(got - want) <= 1e-6 * np.maximum(np.abs(want), 1.0)):
            out.append(Design(alpha, tuple(K), tuple(complex(p) for p in got), L))
    return out, roots, constraint, A


def _suggestion(poles: list[complex], L: float) -> str:
    """out: a nearby admissible pole set, as text ('' if none is found): the fastest pole
    moved further left (it acts as the observer's filter pole, c ≈ its magnitude). Each
    trial is solved, not designed: a failing trial suggests nothing in turn."""
    i = int(np.argmax([abs(p) for p in poles]))
    if poles[i].imag != 0:
        return ""
    for f in np.geomspace(1.25, 50, 40):
        trial = list(poles)
        trial[i] = poles[i] * f
        if _solve(trial, L)[0]:
            return (f"; admissible, e.g.: {' '.join(format_pole(p) for p in trial)} (the fastest "
                    f"pole × {f:.3g})")
    return ""


def _check_poles(poles: list[complex], L: float) -> None:
    """The poles and L as ``tdo-mj design-gains`` takes them: L the period of an accepted
    ``control.rate``, each |pole| ≤ POLE_LIMIT, in the open left half-plane, in conjugate
    pairs; UserError naming the first that is not."""
    num(L, "--L", lo=1e-6, hi=1e3)  # 1/control.rate (tdo_mj/core/scenario.py)
    if len(poles) < 2:
        raise UserError(f"--poles: need n + 1 ≥ 2 poles for an n-state subsystem, got "
                        f"{len(poles)}")
    for p in poles:
        if not np.isfinite(p):
            raise UserError(f"--poles: {p} is not finite")
        if abs(p) > POLE_LIMIT:
            raise UserError(f"--poles: {format_pole(p)}: |p| must be ≤ {POLE_LIMIT:g} rad/s")
        if p.real >= 0:
            raise UserError(f"--poles: {format_pole(p)} is not in the open left half-plane")
    rest = [p for p in poles if p.imag != 0]
    while rest:
        p = rest.pop()
        match = [q for q in rest if abs(q - p.conjugate()) <= 1e-9 * abs(p)]
        if not match:
            raise UserError(f"--poles: complex pole {format_pole(p)} needs its conjugate "
                            f"{format_pole(p.conjugate())}")
        rest.remove(match[0])


def _sorted(p: np.ndarray) -> np.ndarray:
    return np.array(sorted(np.asarray(p, complex), key=lambda z: (round(z.real, 6), z.imag)))


def format_pole(p: complex) -> str:
    p = complex(p)
    return f"{p.real:.6g}" if p.imag == 0 else f"{p.real:.6g}{p.imag:+.6g}j"


def parse_pole(text: str) -> complex:
    """in: '-5', '-74.3+131j'.  out: the complex number; UserError when it is not one."""
    try:
        return complex(text.replace(" ", "").replace("i", "j"))
    except ValueError:
        raise UserError(f"--poles: {text!r} is not a number (write complex poles as a+bj)") \
            from None
