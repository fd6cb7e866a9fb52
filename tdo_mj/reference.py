"""Reference generators: a step smoothed by a reference model (so y_d and its derivatives up
to order n exist — the paper's "desired response"), and a sinusoid. Pure, precomputed
before the loop: ``out: Yd (N, q, n + 1)`` with ``Yd[k, i, j] = y_d,i⁽ʲ⁾(kL)``."""

import numpy as np


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential (scaling and squaring with a Taylor series)."""
    s = max(0, int(np.ceil(np.log2(max(np.abs(A).sum(axis=1).max(), 1e-300)))) + 1)
    X = A / 2**s
    E, term = np.eye(len(A)), np.eye(len(A))
    for k in range(1, 20):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def step_response(y0: np.ndarray, target: np.ndarray, poles: list[float], L: float,
                  N: int) -> np.ndarray:
    """in: start and target per output, reference-model poles (order n), L, N samples.
    out: Yd (N, q, n + 1), exact samples of the model ``Π(−p)/Π(s − p)`` driven by the step."""
    coeffs = np.real(np.poly(poles))  # s^n + c1 s^(n-1) + … + cn
    n = len(poles)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -coeffs[1:][::-1]
    Ad = expm(A * L)
    q = len(y0)
    Yd = np.zeros((N, q, n + 1))
    for i in range(q):
        e = np.zeros(n)
        e[0] = y0[i] - target[i]  # deviation from target decays through the model
        for k in range(N):
            Yd[k, i, :n] = e
            Yd[k, i, n] = A[-1] @ e
            e = Ad @ e
        Yd[:, i, 0] += target[i]
    return Yd


def sine(offset: np.ndarray, amplitude: np.ndarray, freq_hz: np.ndarray, n: int, L: float,
         N: int) -> np.ndarray:
    """out: Yd (N, q, n + 1) for ``offset + A sin(2π f t)`` and its derivatives."""
    t = np.arange(N) * L
    w = 2 * np.pi * np.asarray(freq_hz, float)
    Yd = np.zeros((N, len(offset), n + 1))
    for j in range(n + 1):
        Yd[:, :, j] = np.asarray(amplitude) * w**j * np.sin(w * t[:, None] + j * np.pi / 2)
    Yd[:, :, 0] += offset
    return Yd
