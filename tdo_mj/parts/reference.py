"""Reference generators: a step smoothed by a reference model (so y_d and its derivatives up
to order n exist — the paper's "desired response"), and a sinusoid. Pure, precomputed
before the loop: ``out: Yd (N, q, n + 1)`` with ``Yd[k, i, j] = y_d,i⁽ʲ⁾(kL)``."""

import numpy as np
from scipy.linalg import expm
from threadpoolctl import threadpool_limits


def _matmul(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """in: stacks (…, n, n).  out: X @ Y by elementwise products summed in a fixed order
    (the same bits on every CPU: no BLAS kernel, no fused multiply-add)."""
    out = X[..., :, :1] * Y[..., :1, :]
    for m in range(1, X.shape[-1]):
        out = out + X[..., :, m:m + 1] * Y[..., m:m + 1, :]
    return out


def _expms(A: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """in: A (n, n), times τ (K,).  out: exp(A τ_k) (K, n, n) by scipy.linalg.expm, one call
    per time (faster here than its stacked form), on one BLAS thread: for n × n matrices
    this small OpenBLAS's threads only cost (measured on a loaded 2-core machine: 16 ms per
    call with 2 threads, 0.2 ms with one)."""
    with threadpool_limits(1, user_api="blas"):
        return np.stack([expm(float(t) * A) for t in taus])


BASE = 9  # k written in base 9, whatever N is: sample k's bits never depend on N (a shorter
# run is a prefix of a longer one); a level whose digit is 0 multiplies by exp(0) = I, which
# the fixed-order product leaves exact. Measured against 50 digits (tests/test_reference.py,
# 6000 samples, the four pole sets there), worst ulps of a derivative's scale by base:
# 4: 20, 6: 35, 8: 20, 9: 10.5, 10: 14, 16: 35, 32: 20 (scipy's expm is off by up to 46 ulps
# at some τ; which τ a base uses decides how often it meets them)


def _levels(N: int) -> int:
    """out: the number of base-:data:`BASE` digits of N − 1 (at least 1)."""
    levels, top = 1, BASE
    while top < N:
        levels, top = levels + 1, top * BASE
    return levels


def step_response(y0: np.ndarray, target: np.ndarray, poles: list[float], L: float,
                  N: int) -> np.ndarray:
    """in: start and target per output, reference-model poles (order n), L, N samples.
    out: Yd (N, q, n + 1), the samples of the model ``Π(−p)/Π(s − p)`` driven by the step,
    each computed on its own (no recursion over k; docs/theory.md §6).

    In the time-scaled companion form (τ = ω t, ω the poles' geometric mean, so the matrix
    Â has O(1) entries whatever the bandwidth) the deviation from the target is
    e⁽ʲ⁾(t) = e(0) ωʲ Ê_j0(τ) with Ê(τ) = exp(Â τ), and the n-th derivative
    e⁽ⁿ⁾ = −e(0) Π|p| Ê_(n−1)(n−1) (Â Ê = Ê Â: no sum, no cancellation). With k written
    in base M = :data:`BASE` (digits d_ℓ), Ê(k ω L) = Π_ℓ Ê(d_ℓ M^ℓ ω L): at most 9 expms a
    digit (36 for N = 6000) and one fixed-order product per further digit, each sample its
    own and the same whatever N.
    Accuracy (tests/test_reference.py, against 50-digit arithmetic, 6000 samples): within
    11 ulps of each derivative's largest value for repeated, near-repeated and distinct
    poles — scipy's expm itself is off by up to 46 ulps of an entry's largest value at some
    τ (measured, the 2 × 2 model at τ ≈ 2), so the bound is its, not a recursion's (the
    hand-written Taylor expm and recursion this replaced: up to 2.1e4 ulps)."""
    poles_c = np.asarray(poles, complex)
    n = len(poles_c)
    w = float(np.exp(np.mean(np.log(np.abs(poles_c)))))
    c = np.real(np.poly(poles_c / w))  # s^n + ĉ1 s^(n−1) + … + ĉn, the scaled model
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -c[1:][::-1]
    h = w * L
    if N == 0:
        return np.zeros((0, len(y0), n + 1))
    M = BASE
    k = np.arange(N)
    E = _expms(A, np.arange(min(M, N)) * h)[k % M]
    for level in range(1, _levels(N)):
        digits = (k // M**level) % M
        used = int(digits.max()) + 1
        if used == 1:  # every digit 0: the factor is I
            continue
        E = _matmul(_expms(A, np.arange(used) * (M**level * h))[digits], E)
    g = np.empty((N, n + 1))
    g[:, :n] = E[:, :, 0]
    g[:, n] = -c[-1] * E[:, n - 1, n - 1]
    g *= w ** np.arange(n + 1)
    e0 = np.asarray(y0, float) - np.asarray(target, float)  # decays through the model
    Yd = g[:, None, :] * e0[None, :, None]
    Yd[:, :, 0] += np.asarray(target, float)
    return Yd


def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """out: (hi, lo), a = hi + lo exactly, each with at most 26 significant bits
    (Veltkamp)."""
    c = 134217729.0 * a  # 2^27 + 1
    hi = c - (c - a)
    return hi, a - hi


def _two_prod(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """out: (p, e) with p = fl(a b) and a b = p + e exactly (Dekker; no fused multiply-add
    needed, so the same bits on every CPU)."""
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def sine(offset: np.ndarray, amplitude: np.ndarray, freq_hz: np.ndarray, n: int, L: float,
         N: int) -> np.ndarray:
    """out: Yd (N, q, n + 1) for ``offset + A sin(2π f t)`` and its derivatives
    A ωʲ sin(ω t + j π/2), ω = 2π f, at t = k L (docs/theory.md §6).

    The phase is carried in cycles, f k L = c + r exactly (error-free products), reduced
    exactly to c − round(c) + r ∈ [−½, ½] before it is multiplied by 2π, and j π/2 is a
    quadrant (sin, cos, −sin, −cos), not an added angle: within 3 ulps of each derivative's
    amplitude at every sample, however long the run (tests/test_reference.py; the direct
    sin(ω k L + j π/2) lost up to 62 ulps over 6000 samples at 1.3 Hz)."""
    f = np.asarray(freq_hz, float)
    k = np.arange(N, dtype=float)[:, None]
    fl, fl_e = _two_prod(f, np.float64(L))  # f L = fl + fl_e
    c, c_e = _two_prod(k, fl)  # k fl = c + c_e
    phase = 2 * np.pi * ((c - np.round(c)) + (c_e + k * fl_e))
    quad = (np.sin(phase), np.cos(phase))
    w = 2 * np.pi * f
    Yd = np.zeros((N, len(offset), n + 1))
    for j in range(n + 1):
        Yd[:, :, j] = (np.asarray(amplitude, float) * w**j) * (
            quad[j % 2] if j % 4 < 2 else -quad[j % 2])
    Yd[:, :, 0] += offset
    return Yd
