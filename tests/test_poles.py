"""Generated pole sets are distinct unless asked (docs/theory.md §12.2, tdo_mj/parts/poles.py):
the spread keeps the geometric mean, removes the defective block (the eigenvalue condition
number of the ESO's error matrix drops by orders of magnitude) and leaves the bandwidth
unchanged within 1 % (benchmarks/bench_pole_spread.py measures more)."""

import numpy as np
import pytest

from tdo_mj.analysis.certify import condition_numbers
from tdo_mj.apps import tune
from tdo_mj.parts import poles
from tdo_mj.parts.observers import linear
from tdo_mj.parts.observers.hgo import hgo_poles

L = 1e-3


def test_geometric_keeps_the_rate():
    p = poles.geometric(5, 300.0)
    assert poles.SPREAD == 0.04
    np.testing.assert_allclose(p.real, -300.0 * 1.04 ** np.arange(-2.0, 3.0), rtol=1e-15)
    assert np.all(p.imag == 0)
    np.testing.assert_allclose(np.exp(np.mean(np.log(-p.real))), 300.0, rtol=1e-15)
    assert np.all(poles.geometric(4, 7.0, 0.0) == -7.0)  # spread 0: exactly repeated
    assert np.all(linear.binomial_poles(3, 7.0) == -7.0)
    np.testing.assert_array_equal(hgo_poles(None, 0.01, 3), poles.geometric(3, 100.0))
    with pytest.raises(ValueError):
        poles.geometric(3, 1.0, -0.1)


def test_spread_repeats():
    out = poles.spread_repeats([-15.0, -30.0, -15.0])
    assert out[1] == -30.0 and out[0] > -15.0 > out[2]  # the group keeps its positions
    np.testing.assert_allclose(out[2] / out[0], 1.04, rtol=1e-15)
    np.testing.assert_allclose(np.sqrt(out[0] * out[2]), 15.0, rtol=1e-15)
    assert poles.spread_repeats([-20.0] * 4, 0.0) == [-20.0] * 4
    assert poles.spread_repeats([-1.0, -2.0]) == [-1.0, -2.0]
    ctl = tune.distinct_poles({"kind": "iolc", "poles": [-160.0] * 4})
    assert ctl["kind"] == "iolc" and len(set(ctl["poles"])) == 4
    np.testing.assert_allclose(np.exp(np.mean(np.log(-np.array(ctl["poles"])))), 160.0,
                               rtol=1e-14)


def _kappa(p: np.ndarray) -> float:
    """out: the largest eigenvalue condition number of the error matrix of poles p."""
    return float(np.max(condition_numbers(linear.error_matrix(p, L))[1]))


def _bandwidth(p: np.ndarray) -> float:
    """out: ω with |H(jω)| = 1/√2 for ŷ/y = (P(s) − s^N)/P(s), P = Π(s − p)."""
    P = np.real(np.poly(p))
    num = P.copy()
    num[0] = 0.0
    ws = np.geomspace(1.0, 1e5, 400001)
    H = np.abs(np.polyval(num, 1j * ws) / np.polyval(P, 1j * ws))
    return float(ws[np.argmax(H < 1 / np.sqrt(2))])


@pytest.mark.parametrize("N", [3, 5])
def test_spread_conditions_the_error_matrix(N):
    """ω L = 0.3. Measured κ (spread 0 → 0.04): N = 3 1.1e10 → 6.2e3, N = 5 4.4e12 →
    1.5e7; bandwidth ratio 1.0004 and 1.0014 (settling 1.0007, 1.0024)."""
    rep, spr = poles.geometric(N, 300.0, 0.0), poles.geometric(N, 300.0)
    assert _kappa(spr) < 1e-4 * _kappa(rep)
    assert abs(_bandwidth(spr) / _bandwidth(rep) - 1) < 0.01
