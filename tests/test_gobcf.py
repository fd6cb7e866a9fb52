"""[plants] The arm's canonical form (issue 2, Show 3)."""

import numpy as np
import pytest

from tdo_mj.parts.plants import AnalyticPlant
from tdo_mj.parts.robots import flexarm, gobcf

P = flexarm.PAPER


def test_inverse_transform_round_trip():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (500, 8)) * np.array([np.pi, 5, np.pi, 5, np.pi, 5, np.pi, 5])
    err = np.abs(gobcf.v_inv(gobcf.v(x, P), P) - x) / np.maximum(np.abs(x), 1)
    assert err.max() <= 1e-9


def _trajectory(dt=1e-5, n=20000):
    """A smooth run of the analytic arm from rest under smooth torques: (t, x, u)."""
    p = AnalyticPlant("flexarm", P, dt)
    x0 = flexarm.static_rest_state(0.4, P)
    p.reset(x0)
    xs, us = [], []
    for k in range(n):
        t = k * dt
        u = flexarm.static_torque(0.4, P) + np.array([40 * np.sin(6 * t), 60 * np.sin(4 * t + 1)])
        p.set_torque(u)
        xs.append(p.state())
        us.append(u)
        p.step(1)
    return dt, np.array(xs), np.array(us)


def test_top_states_are_time_derivatives_along_a_trajectory():
    dt, x, _u = _trajectory()
    z = gobcf.v(x, P)
    for lo, hi in [(2, 3), (6, 7)]:  # z13 → z14, z23 → z24
        fd = (z[2:, lo] - z[:-2, lo]) / (2 * dt)
        scale = np.abs(z[1:-1, hi]).max()
        assert np.abs(fd - z[1:-1, hi]).max() <= 1e-5 * scale


def test_fourth_derivative_is_a_plus_b_u_along_a_trajectory():
    dt, x, u = _trajectory()
    z = gobcf.v(x, P)
    a, b = gobcf.a_b(x, P)
    # u_k is held over [t_k, t_k+1): the central difference at t_k straddles u_{k-1} and
    # u_k, so it sees the mean input; what is left is O(dt²) truncation.
    u_mid = 0.5 * (u[:-2] + u[1:-1])
    y4 = a[1:-1] + b[1:-1] * u_mid
    for i, col in enumerate((3, 7)):
        fd = (z[2:, col] - z[:-2, col]) / (2 * dt)
        scale = np.abs(y4[:, i]).max()
        assert np.abs(fd - y4[:, i]).max() <= 1e-5 * scale


def test_a_and_b_match_complex_step_derivative_of_z4():
    """Exact (to round-off) check of the hand-derived a, b: y⁽⁴⁾ = ∇z_i4 · f(x, u)."""
    rng = np.random.default_rng(5)
    h = 1e-30
    for _ in range(100):
        x = rng.normal(size=8) * np.array([1, 3, 1, 3, 1, 3, 1, 3])
        u = rng.normal(size=2) * 100
        f = flexarm.dynamics(x, u, P)
        y4 = gobcf.v(x + 1j * h * f, P).imag[[3, 7]] / h
        a, b = gobcf.a_b(x, P)
        np.testing.assert_allclose(a + b * u, y4, rtol=1e-11, atol=1e-9)


def test_input_gain_depends_on_output_only():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(20, 8))
    _, b = gobcf.a_b(x, P)
    np.testing.assert_allclose(gobcf.input_gain(x[:, [0, 2]], P), b, rtol=1e-15)
    np.testing.assert_allclose(b[:, 1], P.h1 * P.k2 / P.h4)


def test_observability_rank_is_full_at_random_states():
    t = gobcf.transformability(P, n_samples=300, seed=4)
    assert t["min_rank"] == 8


def test_rank_check_detects_a_degenerate_plant():
    """With k2 = 0 link 2 no longer sees motor 2: the check must report rank < 8."""
    from dataclasses import replace

    t = gobcf.transformability(replace(P, k2=0.0), n_samples=20)
    assert t["min_rank"] < 8


@pytest.mark.parametrize("s", [0.7, 1.0])
def test_scaled_model_scales_every_h_and_not_k(s):
    q = P.scaled_h(s)
    assert q.h2 == P.h2 * s and q.h6 == P.h6 * s and q.k1 == P.k1
