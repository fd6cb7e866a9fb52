"""What a geometric spread of a generated pole set costs and buys (docs/theory.md §12.2,
``tdo_mj/parts/poles.py``): for the chain observer's own discrete error matrix (I − M e₁ᵀ) T
(current form; N poles −ω ρ^(j − (N−1)/2): the ESO's N = n + 1, the HGO's N = n) and for its
continuous error polynomial, per ρ:

- κ, the largest eigenvalue condition number ‖x‖‖y‖/|yᴴx| (∞ for the exact Jordan block;
  what numpy returns there is round-off), and dρ, the largest rise of the spectral radius
  under 20 random relative perturbations of the matrix entries of size 1e-10 (a defective
  k-block moves by ~ε^(1/k));
- the radius itself (its slowest mode, ω ρ^(−(N−1)/2): a spread set's radius is larger);
- the continuous bandwidth (|H(jω)| = 1/√2 of ŷ/y = (P(s) − s^N)/P(s)) and the 2 % settling
  time of the error from a unit error in y, both relative to the exactly repeated set.

Run: ``python benchmarks/bench_pole_spread.py``. Ends with one JSON line.
"""

import json

import numpy as np
from scipy.linalg import expm

from tdo_mj.analysis.certify import condition_numbers
from tdo_mj.parts.observers import linear
from tdo_mj.parts.poles import geometric

RHOS = (1.0, 1.01, 1.02, 1.03, 1.04, 1.05, 1.1)
# (N, ω L): N = n + 1 for the ESO (the SCARA's n = 2: 3, the arms' n = 4: 5), N = n for the HGO
CASES = ((2, 0.3), (3, 0.3), (4, 0.3), (5, 0.3), (5, 1.0))
L = 1e-3


def radius_rise(F: np.ndarray, eps: float = 1e-10, tries: int = 20) -> float:
    rng = np.random.default_rng(0)
    r0 = np.max(np.abs(np.linalg.eigvals(F)))
    return float(max(np.max(np.abs(np.linalg.eigvals(F * (1 + eps * rng.standard_normal(
        F.shape))))) - r0 for _ in range(tries)))


def continuous(N: int, rho: float) -> tuple[float, float]:
    """out: (bandwidth, 2 % settling time) of the unit-rate set spread by ρ."""
    P = np.real(np.poly(geometric(N, 1.0, rho - 1.0)))
    num = P.copy()
    num[0] = 0.0
    ws = np.geomspace(0.01, 100.0, 200001)
    H = np.abs(np.polyval(num, 1j * ws) / np.polyval(P, 1j * ws))
    bw = float(ws[np.argmax(H < 1 / np.sqrt(2))])
    A = np.zeros((N, N))
    A[:-1, 1:] = np.eye(N - 1)
    A[-1] = -P[1:][::-1]
    dt, K = 0.005, 8000
    Ed = expm(A.T * dt)  # the observer error in observer form, from e = e₁
    x = np.eye(N)[0]
    h = np.empty(K)
    for k in range(K):
        h[k] = abs(x[0])
        x = Ed @ x
    return bw, float((np.nonzero(h > 0.02)[0][-1] + 1) * dt)


def main() -> None:
    out = {}
    for N, wl in CASES:
        bw0, ts0 = continuous(N, 1.0)
        print(f"N = {N}, ω L = {wl}")
        print("    ρ       κ        dρ(1e-10)   radius    bandwidth  settling")
        rows = []
        for rho in RHOS:
            F = linear.error_matrix(geometric(N, wl / L, rho - 1.0), L)
            bw, ts = continuous(N, rho)
            row = {"rho": rho, "kappa": float(np.max(condition_numbers(F)[1])),
                   "radius_rise": radius_rise(F),
                   "radius": float(np.max(np.abs(np.linalg.eigvals(F)))),
                   "bandwidth": bw / bw0, "settling": ts / ts0}
            rows.append(row)
            print(f"  {rho:5.2f}  {row['kappa']:9.2e}  {row['radius_rise']:9.2e}  "
                  f"{row['radius']:.5f}   {row['bandwidth']:.4f}     {row['settling']:.4f}")
        out[f"N{N}_wl{wl}"] = rows
    print(json.dumps(out))


if __name__ == "__main__":
    main()
