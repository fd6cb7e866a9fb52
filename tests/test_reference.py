"""The reference generators against 50-digit arithmetic (docs/theory.md §6): every sample of
y_d and of its n derivatives within a few ulps of that derivative's largest value, over a
long horizon, computed sample by sample (no recursion whose round-off accumulates)."""

import mpmath as mp
import numpy as np
import pytest

from tdo_mj.parts import reference

L, N = 1e-3, 6000
ULP = np.finfo(float).eps


def _mp_step(y0: float, target: float, poles: list[float], dps: int = 50) -> np.ndarray:
    """out: (N, n + 1) the model's step response in mpmath: the companion matrix of
    Π(s − p) formed exactly from the (float) poles, exp(A L) by mpmath, its powers by
    multiplication (the recursion's error ~N·10^−dps: far below a double's ulp)."""
    with mp.workdps(dps):
        c = [mp.mpf(1)]
        for p in poles:  # c ← c · (s − p), highest power first
            c = [a - mp.mpf(float(p)) * b for a, b in zip([*c, 0], [0, *c], strict=True)]
        n = len(poles)
        A = mp.zeros(n, n)
        for i in range(n - 1):
            A[i, i + 1] = 1
        for j in range(n):
            A[n - 1, j] = -c[n - j]
        Ad = mp.expm(A * mp.mpf(L))
        e = mp.matrix(n, 1)
        e[0] = mp.mpf(y0) - mp.mpf(target)
        out = np.zeros((N, n + 1))
        for k in range(N):
            out[k, 0] = float(e[0] + mp.mpf(target))
            out[k, 1:n] = [float(e[j]) for j in range(1, n)]
            out[k, n] = float(sum(A[n - 1, j] * e[j] for j in range(n)))
            e = Ad * e
    return out


@pytest.mark.parametrize("poles, measured", [
    # max over samples and both outputs of |error| / max|y_d⁽ʲ⁾|, in ulps, j = 0 … n:
    # old (Taylor expm, e ← Ad e)               new (expm per sample, base-9 digits)
    ([-20.0] * 4, "1.5e4 7.1e3 1.2e4 3.2e3 1.0e3 → 3.4 3.3 5.7 8.2 2.3"),  # the arm's
    ([-15.0] * 2, "82 67 16 → 1.2 2.9 1.8"),  # the SCARA's
    ([-12.5, -17.0, -23.0, -31.0], "1.6e4 1.2e4 2.0e4 5.3e3 1.6e3 → 5.0 2.9 7.0 10 3.0"),
    ([-20.0, -20.0001, -19.9999, -20.00002],
     "1.3e4 6.4e3 1.1e4 5.0e3 2.1e3 → 2.5 3.8 4.6 8.0 1.9"),  # near-repeated
])
def test_step_response_exact(poles, measured):
    y0, target = np.array([0.0, 0.2]), np.array([1.0708, -0.3])
    Yd = reference.step_response(y0, target, poles, L, N)
    assert Yd.shape == (N, 2, len(poles) + 1)
    for i in range(2):
        X = _mp_step(float(y0[i]), float(target[i]), poles)
        err = np.abs(Yd[:, i] - X).max(axis=0) / np.abs(X).max(axis=0) / ULP
        # measured ≤ 10 ulps (see ``measured``); scipy's expm alone is off by up to 46 ulps
        # of an entry's largest value at some τ, so a few ulps of slack
        assert err.max() <= 16.0, (poles, i, err)


def test_step_response_small_orders():
    """n = 1 and a start at the target (a constant reference, zero derivatives)."""
    Yd = reference.step_response(np.array([0.0]), np.array([2.0]), [-5.0], L, 200)
    t = np.arange(200) * L
    np.testing.assert_allclose(Yd[:, 0, 0], 2.0 - 2.0 * np.exp(-5.0 * t), rtol=0, atol=4 * ULP)
    np.testing.assert_allclose(Yd[:, 0, 1], 10.0 * np.exp(-5.0 * t), rtol=0, atol=40 * ULP)
    Yd = reference.step_response(np.array([0.7]), np.array([0.7]), [-20.0] * 4, L, 50)
    assert np.all(Yd[:, 0, 0] == 0.7) and np.all(Yd[:, 0, 1:] == 0.0)
    assert reference.step_response(np.zeros(2), np.ones(2), [-3.0, -4.0], L, 0).shape == (0, 2, 3)
    for N_ in (1, 2, 15, 16, 17, 81):  # the base-M digits at and around M^ℓ
        Yd = reference.step_response(np.zeros(1), np.ones(1), [-30.0] * 2, L, N_)
        t = np.arange(N_) * 30.0 * L
        # measured ≤ 10.5 ulps (N = 81, against 50 digits: scipy's expm at those τ)
        np.testing.assert_allclose(Yd[:, 0, 0], 1 - np.exp(-t) * (1 + t), rtol=0, atol=16 * ULP)


def test_sine_exact():
    off, amp, f, n = np.array([0.3, -0.2]), np.array([0.5, 0.25]), np.array([0.5, 1.3]), 4
    Yd = reference.sine(off, amp, f, n, L, N)
    X = np.zeros_like(Yd)
    with mp.workdps(40):
        for i in range(2):
            w = 2 * mp.pi * mp.mpf(float(f[i]))
            for k in range(N):
                t = k * mp.mpf(L)
                for j in range(n + 1):
                    X[k, i, j] = float(mp.mpf(float(amp[i])) * w**j * mp.sin(w * t + j * mp.pi / 2)
                                       + (mp.mpf(float(off[i])) if j == 0 else 0))
    err = np.abs(Yd - X).max(axis=0) / np.abs(X).max(axis=0) / ULP
    # measured max 2.8 ulps (the direct sin(ω k L + j π/2) it replaces: 62)
    assert err.max() <= 6.0, err



def test_a_shorter_run_is_a_prefix_of_a_longer_one():
    """Sample k does not depend on N (the digits' base is fixed): a scenario shortened keeps
    the bits of the longer run's first ticks — a round-off-amplifying loop run for 2.3 s and
    for 3 s must start from the same reference."""
    y0, target = np.array([0.0, 1.5708]), np.array([0.5, 1.0708])
    full = reference.step_response(y0, target, [-20.0] * 4, L, 6000)
    for n in (1, 9, 80, 81, 730, 2300):
        assert np.array_equal(reference.step_response(y0, target, [-20.0] * 4, L, n),
                              full[:n]), n
