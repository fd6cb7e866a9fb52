"""The radius certificate (tdo_mj.analysis.certify, docs/theory.md §14) against independent oracles:
a Jordan block's ε^(1/k) eigenvalue motion, a normal matrix's exact distance, random
perturbations, a brute-force grid and a badly scaled matrix."""

import time

import numpy as np
import pytest

from tdo_mj.analysis import certify as C


def jordan(lam: float, k: int) -> np.ndarray:
    return lam * np.eye(k) + np.diag(np.ones(k - 1), 1)


@pytest.mark.parametrize("k", [2, 3, 4])
def test_a_jordan_blocks_eigenvalue_moves_like_eps_to_the_1_over_k(k):
    eps = 1e-8
    P = jordan(0.5, k)
    P[-1, 0] = eps  # characteristic polynomial (z − λ)^k − ε: |z − λ| = ε^(1/k) exactly
    moved = np.abs(np.linalg.eigvals(P) - 0.5)
    assert moved == pytest.approx(np.full(k, eps ** (1 / k)), rel=1e-4)


@pytest.mark.parametrize("k", [2, 3, 4])
def test_a_jordan_block_near_the_circle_is_undecided_and_inside_it_stable(k):
    eps = 1e-8
    reach = eps ** (1 / k)  # how far an ε-perturbation moves the eigenvalue
    near = C.certify(jordan(1 - reach / 2, k), np.full((k, k), eps))  # every entry ± ε
    assert near.verdict == "undecided"  # the box holds a matrix with an eigenvalue outside:
    P = jordan(1 - reach / 2, k)
    P[-1, 0] = eps  # the perturbation that crosses: one eigenvalue now outside
    assert np.abs(np.linalg.eigvals(P)).max() > 1
    assert near.radius < 1 and near.radius_error > reach / 2  # κ ε: the defect is seen
    inside = C.certify(jordan(0.5, k), eps / np.sqrt(k))
    assert inside.verdict == "stable" and inside.distance_lower > inside.epsilon


@pytest.mark.parametrize("lams", [[0.9, 0.3, -0.5], [0.2, -0.95, 0.1, 0.7], [1.2, 0.4]])
def test_a_normal_matrix_has_distance_one_minus_rho(lams):
    c = C.certify(np.diag(lams), 1e-12)
    rho = max(abs(x) for x in lams)
    assert c.radius == pytest.approx(rho, abs=1e-15)
    assert c.distance == pytest.approx(abs(1 - rho), abs=1e-14)
    assert c.distance_lower <= c.distance and c.distance_lower > (1 - C.RTOL) * abs(1 - rho)
    assert c.verdict == ("stable" if rho < 1 else "unstable")
    assert c.radius_error == pytest.approx(c.epsilon, rel=1e-6)  # κ = 1


def test_a_rotation_normal_matrix_distance_off_the_real_axis():
    r, phi = 0.8, 1.0
    c, s = np.cos(phi), np.sin(phi)
    J = r * np.array([[c, -s], [s, c]])
    cert = C.certify(J, 1e-12)
    assert cert.distance == pytest.approx(0.2, rel=C.RTOL)
    assert cert.distance_lower <= 0.2 + 1e-15 and cert.verdict == "stable"


def brute(B: np.ndarray, n: int = 40001) -> float:
    return float(C._smin(B, np.linspace(0, np.pi, n)).min())


@pytest.mark.parametrize("seed", range(6))
def test_the_distance_agrees_with_a_fine_brute_force_grid(seed):
    rng = np.random.default_rng(seed)
    n = 6
    J = rng.normal(size=(n, n)) / np.sqrt(n) * rng.uniform(0.6, 1.3)
    c = C.certify(J, 1e-12)
    B, _ = C.balanced(J, 1e-12)
    d = brute(B)
    assert c.distance_lower <= d + 1e-12  # a lower bound indeed
    assert c.distance >= d - 1e-12 and c.distance <= d / (1 - C.RTOL) + np.pi / 40000


@pytest.mark.parametrize("seed", range(12))
def test_perturbations_inside_the_bound_never_flip_a_decided_verdict(seed):
    rng = np.random.default_rng(100 + seed)
    n = 8
    J = rng.normal(size=(n, n)) / np.sqrt(n) * rng.uniform(0.5, 1.5)
    e = np.full((n, n), 10.0 ** rng.uniform(-4, -2))
    c = C.certify(J, e)
    if c.verdict == "undecided":
        assert c.distance_lower <= c.epsilon
        return
    for _ in range(300):
        E = e * rng.uniform(-1, 1, size=(n, n))
        E[rng.random((n, n)) < 0.3] = 0.0
        if rng.random() < 0.5:
            E = e * np.sign(E)  # corners of the box too
        rho = np.abs(np.linalg.eigvals(J + E)).max()
        assert (rho < 1) == (c.verdict == "stable")


def test_an_undecided_one_has_a_perturbation_of_size_d_onto_the_circle():
    rng = np.random.default_rng(7)
    J = rng.normal(size=(5, 5)) / np.sqrt(5)
    J *= 0.97 / np.abs(np.linalg.eigvals(J)).max()
    c = C.certify(J, np.full((5, 5), 0.02))  # ε = 0.1 > d
    assert c.verdict == "undecided" and c.distance <= c.epsilon
    B, _ = C.balanced(J, 0.0)
    th = np.linspace(0, np.pi, 20001)
    z = np.exp(1j * th[np.argmin(C._smin(B, th))])
    U_, S, Vh = np.linalg.svd(z * np.eye(5) - B)
    E = S[-1] * np.outer(U_[:, -1], Vh[-1])  # ‖E‖₂ = d: (zI − B − E) is singular
    assert S[-1] <= c.epsilon
    assert np.abs(np.abs(np.linalg.eigvals(B + E)) - 1).min() < 1e-9


def test_balancing_keeps_the_verdict_of_a_badly_scaled_matrix():
    rng = np.random.default_rng(3)
    n = 6
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    A *= 0.8 / np.abs(np.linalg.eigvals(A)).max()
    D = np.diag(10.0 ** np.arange(0, 2 * n, 2))  # entries from 1e-10 to 1e10
    J = D @ A @ np.linalg.inv(D)
    plain = C.certify(A, 1e-6)
    scaled = C.certify(J, 1e-6)  # the same relative error: ‖|J|‖ alone is ~1e10
    assert plain.verdict == scaled.verdict == "stable"
    assert scaled.radius == pytest.approx(plain.radius, rel=1e-9)
    assert scaled.epsilon < 1e-4
    assert np.linalg.norm(1e-6 * np.abs(J)) > 1e3  # unbalanced, ε would be hopeless


def test_the_round_off_floor_and_shapes():
    c = C.certify(np.diag([0.5, 0.25]), 0.0)
    assert c.epsilon == pytest.approx(C.FLOOR_C * 2 * C.U * np.linalg.norm([0.5, 0.25]))
    with pytest.raises(ValueError):
        C.certify(np.eye(3), np.zeros((2, 2)))
    assert C.certify(np.eye(2), 1e-9).verdict == "undecided"  # on the circle
    assert set(C.certify(np.eye(2) * 0.5, 1e-9).as_json()) >= {"radius", "verdict",
                                                               "distance", "radius_error"}


def test_a_certificate_is_cheap():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(30, 30)) / np.sqrt(30) * 0.97
    C.certify(J, 1e-8)
    t = time.perf_counter()
    for _ in range(5):
        c = C.certify(J, 1e-8)
    us = (time.perf_counter() - t) / 5 * 1e6
    print(f"30×30: {us:.0f} µs per certificate, {c.evaluations} σ_min")
    assert c.evaluations < 400 and us < 0.5e6


# --- the Jacobian's error estimate and the Linearisation's fields (tdo_mj.analysis.linearise) ---

def test_ridders_jacobian_is_accurate_and_its_estimate_bounds_the_error():
    from tdo_mj.analysis.linearise import _central_jacobian, ridders_jacobian

    def f(x):
        return np.array([np.sin(3 * x[0]) * np.exp(x[1]), x[0] ** 3 + 1e4 * x[1] ** 2,
                         np.cos(x[2]) / (1 + x[0] ** 2)])

    x = np.array([0.3, -0.7, 1.1])
    exact = np.array([
        [3 * np.cos(0.9) * np.exp(-0.7), np.sin(0.9) * np.exp(-0.7), 0.0],
        [3 * 0.09, 2e4 * -0.7, 0.0],
        [-np.cos(1.1) * 2 * 0.3 / (1 + 0.09) ** 2, 0.0, -np.sin(1.1) / (1 + 0.09)]])
    J, E = ridders_jacobian(f, x, 1e-2)
    err = np.abs(J - exact)
    assert np.all(err <= E + 1e-15), (err, E)
    assert err.max() < 1e-10 and E.max() < 1e-7
    old = np.abs(_central_jacobian(f, x, 1e-6) - exact).max()
    assert err.max() < old / 10  # better than the single central difference
    assert E[0, 2] == 0.0 and E[1, 2] == 0.0  # structural zeros: exact quotients


def test_the_wide_tableau_refines_a_noisy_entry_and_yields_to_a_near_singularity():
    from tdo_mj.analysis.linearise import ridders_jacobian

    def f(x):  # a small slope on 1 (the floor 4u·|f|/h), a pole pair of width 1e-3 at x₂ = 0
        return np.array([1.0 + 4.3e-5 * np.sin(x[0]), x[1] / (x[1] ** 2 + 1e-6)])

    x = np.array([0.7, 0.0])
    exact = np.array([4.3e-5 * np.cos(0.7), 1e6])
    J1, E1 = ridders_jacobian(f, x, 1e-4)
    J2, E2 = ridders_jacobian(f, x, 1e-4, wide=1e-2)
    assert np.all(np.abs(np.diag(J2) - exact) <= np.diag(E2))
    assert E2[0, 0] < E1[0, 0] / 10  # the floor fell as 1/h
    wrong, _ = ridders_jacobian(f, x, 1e-2)  # from h = 10 widths: nonsense
    assert abs(wrong[1, 1] - 1e6) > 1e5
    assert J2[1, 1] == J1[1, 1] and E2[1, 1] == E1[1, 1]  # the first tableau's entry stands


def test_two_confident_tableaux_that_disagree_widen_the_estimate():
    from tdo_mj.analysis.linearise import ridders_jacobian

    def f(x):  # a slope read off a cancelling sum: rounding repeats as h halves
        big = 1e3 * (1 + x[0])
        return np.array([(big + 4.3e-5 * x[0]) - big])

    J1, E1 = ridders_jacobian(f, np.array([0.7]), 1e-4)
    J2, E2 = ridders_jacobian(f, np.array([0.7]), 1e-4, wide=1e-2)
    assert abs(J1[0, 0] - 4.3e-5) > 10 * E1[0, 0]  # one tableau alone: optimistic
    assert abs(J2[0, 0] - 4.3e-5) <= E2[0, 0] and E2[0, 0] >= abs(J1 - J2)[0, 0]


def test_a_linearisation_without_a_rest_point_has_no_radius():
    from tdo_mj.analysis.linearise import REST_TOL, Linearisation

    ev = np.array([0.5 + 0j, 0.2 + 0j])
    cert = C.certify(np.diag([0.5, 0.2]), 1e-9)
    ok = Linearisation("v", "target", np.zeros(1), ev, 1e-12, certificate=cert)
    no = Linearisation("v", "target", np.zeros(1), ev, 10 * REST_TOL, certificate=cert)
    assert ok.radius == 0.5 and ok.verdict == "stable" and ok.stable and ok.decided
    assert ok.distance == pytest.approx(0.5) and ok.radius_error == pytest.approx(cert.epsilon)
    assert no.radius is None and no.verdict == "no rest point" and not no.stable
    assert not no.decided and no.distance is None and no.radius_error is None
    j = no.as_json()
    assert j["spectral_radius"] is None and j["verdict"] == "no rest point"
    assert j["certificate"] is None and ok.as_json()["certificate"]["verdict"] == "stable"
    und = Linearisation("v", "start", np.zeros(1), ev, 0.0,
                        certificate=C.certify(np.diag([0.5, 0.2]), np.full((2, 2), 0.5)))
    assert und.verdict == "undecided" and not und.stable and und.radius == 0.5


# --- the componentwise certificate: Gershgorin disks about the eigenvectors (§14.7) --------

def nonnormal(seed: int, n: int, rho: float) -> np.ndarray:
    """A diagonalizable, non-normal matrix of spectral radius rho (eigenvectors of condition
    ~1e3): V diag(λ) V⁻¹ with V badly scaled."""
    rng = np.random.default_rng(seed)
    lam = rng.uniform(-1, 1, n) * rho
    lam[0] = rho
    V = rng.normal(size=(n, n)) @ np.diag(10.0 ** rng.uniform(-1.5, 1.5, n))
    return V @ np.diag(lam) @ np.linalg.inv(V)


@pytest.mark.parametrize("seed", range(8))
def test_the_disks_enclose_the_radius_of_every_matrix_within_the_bound(seed):
    rng = np.random.default_rng(200 + seed)
    n = 7
    J = nonnormal(seed, n, rng.uniform(0.8, 1.2))
    e = np.abs(J) * 10.0 ** rng.uniform(-9, -6)
    e[rng.random((n, n)) < 0.4] = 0.0  # a structure: those entries are exact
    lo, hi = C.disks(J, e)
    assert 0 <= lo <= hi < np.inf
    for _ in range(300):
        E = e * (np.sign(rng.uniform(-1, 1, (n, n))) if rng.random() < 0.5
                 else rng.uniform(-1, 1, (n, n)))
        r = np.abs(np.linalg.eigvals(J + E)).max()
        assert lo <= r <= hi, (lo, r, hi)


def test_an_error_where_the_loop_is_insensitive_costs_the_disks_nothing():
    # J = [[a, b], [0, c]]: an error on b, however large, moves no eigenvalue. The distance
    # admits every direction of size ε (balanced) and cannot decide; the disks see that the
    # error on b reaches eigenvalue a only through the eigenvector of c (≈ 5e-4 of it).
    J = np.array([[0.99, 1e3], [0.0, 0.5]])
    e = np.array([[1e-12, 10.0], [0.0, 1e-12]])
    c = C.certify(J, e)
    assert c.distance_lower <= c.epsilon  # the normwise test alone: undecided
    assert c.verdict == "stable" and c.radius_lower <= 0.99 <= c.radius_upper < 0.996
    assert c.bound == c.radius_upper


def test_the_disks_certify_an_isolated_eigenvalue_outside_as_unstable():
    J = np.diag([1.05, 0.3, -0.4]) + 1e-3 * np.triu(np.ones((3, 3)), 1)
    lo, hi = C.disks(J, 1e-6)
    assert 1.0 < lo <= 1.05 <= hi
    assert C.certify(J, 1e-6).verdict == "unstable"


@pytest.mark.parametrize("k,seed", [(2, 0), (3, 1), (4, 2), (2, 3)])
def test_block_disks_enclose_a_near_defective_cluster(k, seed):
    # a Jordan block of k (repeated tracking poles, sampled) beside well-separated modes, in
    # a random basis: the eigenvectors are no basis, the block is
    rng = np.random.default_rng(300 + seed)
    n = k + 3
    A = np.zeros((n, n))
    A[:k, :k] = jordan(0.97, k)
    A[k:, k:] = np.diag(rng.uniform(-0.8, 0.8, 3))
    S = rng.normal(size=(n, n))
    J = S @ A @ np.linalg.inv(S)
    e = np.full((n, n), 1e-13)
    b = C.block_gershgorin(J, e)
    assert b is not None
    lo, hi = C.enclosure(*b)
    assert hi < 1 and C.certify(J, e).verdict == "stable"
    for _ in range(200):
        E = e * (np.sign(rng.uniform(-1, 1, (n, n))) if rng.random() < 0.5
                 else rng.uniform(-1, 1, (n, n)))
        assert lo <= np.abs(np.linalg.eigvals(J + E)).max() <= hi


def test_block_disks_see_a_cluster_move_by_the_kth_root():
    # the perturbation in the Jordan block's corner moves its eigenvalue by ε^(1/k): the
    # block's disk must reach that far
    k, eps = 3, 1e-9
    J = jordan(0.5, k)
    b = C.block_gershgorin(J, np.full((k, k), eps))
    assert b is not None
    _, hi = C.enclosure(*b)
    P = J.copy()
    P[-1, 0] = eps
    assert np.abs(np.linalg.eigvals(P)).max() <= hi
    assert hi - 0.5 >= eps ** (1 / k) * 0.99


def test_the_bound_is_the_disks_not_the_first_order_estimate():
    # a near-defective pair where the first-order ρ + κε is below the radius of a corner of
    # the box (found by a review's search); the disks' upper end is a bound
    J = np.array([[4.44747907764207, 3.778230350251777],
                  [-4.507040382167677, -3.805675973146691]])
    e = np.full((2, 2), 1.1954894940059888e-13)
    c = C.certify(J, e)
    corners = [np.abs(np.linalg.eigvals(J + e * np.array(sg).reshape(2, 2))).max()
               for sg in np.array(np.meshgrid(*[[-1, 1]] * 4)).T.reshape(-1, 4)]
    assert c.radius + c.radius_error < max(corners)  # the estimate is not a bound
    assert c.bound == c.radius_upper >= max(corners)


def test_two_tableaux_disagreeing_near_zero_widen_the_estimate():
    from tdo_mj.analysis.linearise import _two_tableaux

    _, e = _two_tableaux(np.array([1e-8]), np.array([1e-12]), np.array([1e-14]),
                         np.array([1e-13]))
    assert e[0] >= 1e-8  # the disagreement, not the first tableau's 1e-12


def test_a_defective_matrix_gets_no_disks_from_a_full_error_box():
    lo, hi = C.disks(jordan(0.5, 3), np.full((3, 3), 1e-8))
    assert lo <= 0.5 - 1e-3 or hi == np.inf or hi >= 0.5 + 1e-3  # ε^(1/3) motion is seen


# --- the README's verdict sentences, recomputed -----------------------------------------------

PAPER = ("flexarm-iolc-paper", "flexarm-iolc-error30", "flexarm-ioltdc-paper",
         "flexarm-ioltdc-error30", "scara-tdc-paper")


def _verdicts(stem: str, names: set | None = None) -> dict:
    import dataclasses

    from conftest import ROOT

    from tdo_mj.analysis import linearise as analysis
    from tdo_mj.core import scenario

    sc = scenario.load(ROOT / "scenarios" / f"{stem}.yaml")
    keep = [v for v in sc.variants if names is None or v.name in names]
    return {(lin.variant, lin.point): lin.verdict
            for lin in analysis.analyze(dataclasses.replace(sc, variants=keep))}


@pytest.mark.parametrize("stem", PAPER)
def test_the_paper_form_tdo_is_certified_unstable_in_every_paper_case(stem):
    """README: "certified unstable at the start and at the target of each"."""
    from conftest import ROOT

    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert "certified unstable at the start and at the target of each" in text
    assert set(_verdicts(stem, {"tdo"}).values()) == {"unstable"}


@pytest.mark.slow
def test_the_readme_flexjoint_verdicts_are_analyzes():
    from conftest import ROOT

    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert ("certifies the true-state, EKF and algebraic-differentiator loops stable at the "
            "start and at the target, both TDOs unstable at both, numerical differentiation "
            "stable at the start and unstable at the target, and the other five undecided") in text
    got = _verdicts("flexjoint-iolc")
    want = {"oracle": "stable", "ekf": "stable", "algebraic": "stable", "tdo": "unstable",
            "tdo-ia": "unstable"}
    for (v, point), verdict in got.items():
        if v == "numdiff":
            assert verdict == ("stable" if point == "start" else "unstable")
        else:
            assert verdict == want.get(v, "undecided"), (v, point, verdict)
    assert len({v for v, _ in got}) == 11
