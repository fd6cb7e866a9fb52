"""[observers] The linear extended state observer (kinds eso, eso-ia) and Khalil's high-gain
observer (kind hgo) on their shared discrete integrator-chain core (docs/theory.md §12.2,
§12.3)."""

import json
from fractions import Fraction
from math import comb, factorial

import numpy as np
import pytest
from conftest import ROOT, run_cli, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.parts import registry
from tdo_mj.parts.contracts import Context
from tdo_mj.parts.observers.hgo import hgo_poles
from tdo_mj.parts.observers.linear import LinearChainObserver, binomial_poles, current_basis
from tdo_mj.parts.robots import ROBOTS
from tdo_mj.parts.robots.robot import stack_params

L = 1e-3


# --- independent oracles ------------------------------------------------------------------

def charpoly_exact(A: np.ndarray) -> list[float]:
    """out: the characteristic polynomial of the float matrix A (coefficients lowest power
    first, monic), by Faddeev–LeVerrier in exact rationals: no eigenvalue computation, so a
    repeated root costs no accuracy."""
    n = len(A)
    a = [[Fraction(float(x)) for x in row] for row in A]
    c = [Fraction(0)] * n + [Fraction(1)]
    Mk = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        Mk = [[sum(a[i][m] * Mk[m][j] for m in range(n)) + (c[n - k + 1] if i == j else 0)
               for j in range(n)] for i in range(n)]
        c[n - k] = -sum(sum(a[i][m] * Mk[m][i] for m in range(n)) for i in range(n)) / k
    return [float(x) for x in c]


def poly_from_roots(mu: np.ndarray) -> np.ndarray:
    """out: Π (z − μ_i), lowest power first (real part)."""
    return np.real(np.poly(mu))[::-1]


def error_matrix(obs, m: int) -> np.ndarray:
    """out: the first m rows/columns (the chain states) of the observer's one-step map with
    y = 0, u = 0, read off by setting unit states through set_state."""
    s0 = obs.get_state()
    E = np.zeros((s0.shape[1], s0.shape[1]))
    for j in range(s0.shape[1]):
        e = np.zeros_like(s0)
        e[0, j] = 1.0
        obs.set_state(e)
        obs.update(np.zeros((1, obs.q)), np.zeros((1, obs.q)))
        E[:, j] = obs.get_state()[0]
    return E[:m, :m]


def context(robot: str, lanes: int = 1) -> Context:
    r = ROBOTS[robot]
    model = r.paper if lanes == 1 else stack_params([r.paper] * lanes)
    return Context(r, L, lanes, r.paper, [r.paper] * lanes, model, None, [None] * lanes)


def build(kind: str, entries: list[dict], robot: str = "flexjoint"):
    """out: the kind's observer built through the registry (parameters parsed as a
    scenario's), one lane per entry."""
    k = registry.kinds("observer")[kind]
    where = registry.Where(ROBOTS[robot], L)
    params = [registry.parse_params(k, e, "observer", where) for e in entries]
    return k.build(params, context(robot, len(entries)))


# --- error poles ----------------------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 4, 8])
@pytest.mark.parametrize("form", ["current", "euler"])
@pytest.mark.parametrize("omega", [30.0, 400.0, 1300.0])
def test_eso_error_poles(n, form, omega):
    """The n + 1 discrete error poles are all at exp(−ω L) (current) or 1 − ω L (euler): the
    characteristic polynomial of the map read from the object is (z − β)^(n+1)."""
    obs = LinearChainObserver((n,), [[binomial_poles(n + 1, omega)]], L, form)
    obs.reset(np.zeros((1, 1)))
    c = charpoly_exact(error_matrix(obs, n + 1))
    beta = np.exp(-omega * L) if form == "current" else 1.0 - omega * L
    want = [comb(n + 1, k) * (-beta) ** (n + 1 - k) for k in range(n + 2)]
    np.testing.assert_allclose(c, want, rtol=1e-8, atol=0)


@pytest.mark.parametrize("n", [2, 4, 8])
@pytest.mark.parametrize("form", ["current", "euler"])
@pytest.mark.parametrize("alpha", ["binomial", "spread", "distinct"])
def test_hgo_error_poles(n, form, alpha):
    """The n discrete error poles sit at the α-polynomial's roots / ε, discretised:
    exp(λ_i L / ε) (current) or 1 + λ_i L / ε (euler); roots from numpy, independently.
    Without α: the roots about −1 spread by ρ = 1.04 (the default), or all at −1 (spread 0)."""
    eps, spread = 1.0 / 300.0, 0.04
    if alpha == "binomial":
        a, lam, spread = None, np.full(n, -1.0), 0.0
    elif alpha == "spread":  # −ρ^(j − (n−1)/2), written out independently
        a, lam = None, -np.array([1.04 ** (j - (n - 1) / 2) for j in range(n)])
    else:  # roots −1, −2, …, −n (distinct)
        lam = -np.arange(1.0, n + 1)
        a = list(np.real(np.poly(lam))[1:])
        assert np.allclose(np.sort(np.roots([1.0, *a]).real), np.sort(lam), rtol=1e-6)
    obs = LinearChainObserver((n,), [[hgo_poles(a, eps, n, spread)]], L, form, extended=False)
    obs.reset(np.zeros((1, 1)))
    E = error_matrix(obs, n)
    mu = np.exp(lam * L / eps) if form == "current" else 1.0 + lam * L / eps
    np.testing.assert_allclose(charpoly_exact(E), poly_from_roots(mu), rtol=1e-8, atol=0)
    if alpha == "distinct" and n <= 4:  # simple poles: the eigenvalues themselves
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(E).real), np.sort(mu),
                                   rtol=1e-8)


def test_gains_match_exact_rational_design():
    """The float gains equal Ackermann's formula evaluated in exact rationals (the same δ)
    to a few ulps over ω L from 1e-4 to 3, for N = 9 (n = 8): the gains of size
    (ω L)^9 ≈ 1e-36 in scaled units are not lost to cancellation."""
    N = 9
    H = current_basis(N)
    for wl in np.geomspace(1e-4, 3.0, 12):
        obs = LinearChainObserver((8,), [[binomial_poles(N, wl / L)]], L)
        d = Fraction(float(-np.expm1(-wl)))
        g = [comb(N, k) * d ** (N - k) for k in range(N)]
        exact = [sum(h * gk for h, gk in zip(row, g, strict=True)) for row in H]
        got = obs.gains()[0] * L ** np.arange(N)  # physical gains M_w,j / L^j
        np.testing.assert_allclose(got, [float(x) for x in exact], rtol=1e-13, atol=0)


# --- exactness on polynomials ----------------------------------------------------------------

def _poly_run(obs, n: int, deg: int, seed: int = 0, K: int = 2000, tau: float = 0.2):
    """Feed y = Σ c_m ((t − t0)/τ)^m; out: |ẑ_j − y⁽ʲ⁾| and |d − y⁽ⁿ⁾| at the end (y⁽ⁿ⁾ at
    t), each over the largest |y⁽ʲ⁾| of the run (or |y| / τ^j where y⁽ʲ⁾ ≡ 0)."""
    c = np.random.default_rng(seed).normal(size=deg + 1)
    t0 = K * L / 2

    def der(t, j):
        return sum(c[m] * factorial(m) / factorial(m - j) * (t - t0) ** (m - j) / tau**m
                   for m in range(j, deg + 1))

    ts = np.arange(K + 1) * L
    ymax = max(abs(der(t, 0)) for t in ts)  # a derivative that is 0 throughout: |y| / τ^j
    scale = np.array([max(max(abs(der(t, j)) for t in ts), ymax / tau**j)
                      for j in range(n + 1)])
    obs.reset(np.array([[der(0.0, 0)]]))
    for k in range(1, K + 1):
        obs.update(np.array([[der(k * L, 0)]]), np.zeros((1, 1)))
    t = K * L
    err = [obs.z_hat[0, j] - der(t, j) for j in range(n)] + [obs.d_hat[0, 0] - der(t, n)]
    return np.abs(err) / scale


@pytest.mark.parametrize("n", [2, 4])
def test_eso_exact_on_polynomials_of_degree_n(n):
    """The current form's prediction is the chain's exact transition: after the transient,
    ẑ and d are exact for y of degree ≤ n (f = y⁽ⁿ⁾ constant); degree n + 1 (f a ramp)
    leaves a lag — the check can fail."""
    def mk():
        return LinearChainObserver((n,), [[binomial_poles(n + 1, 200.0)]], L)

    for deg in range(n + 1):
        assert _poly_run(mk(), n, deg, seed=deg).max() < 1e-8, deg
    assert _poly_run(mk(), n, n + 1).max() > 1e-5
    euler = LinearChainObserver((n,), [[binomial_poles(n + 1, 200.0)]], L, "euler")
    assert _poly_run(euler, n, n).max() > 1e-7  # forward Euler is not exact


def test_eso_exact_on_polynomials_n8():
    """n = 8: orders 0 … 4 are exact to 1e-8 after the transient for y of degree 8 (higher
    orders reach the round-off floor of an 8th derivative from 1 kHz samples)."""
    obs = LinearChainObserver((8,), [[binomial_poles(9, 200.0)]], L)
    err = _poly_run(obs, 8, 8)
    assert err[:5].max() < 1e-8, err


@pytest.mark.parametrize("n", [2, 4])
def test_hgo_polynomials(n):
    """HGO (n states, no extended state): exact for degree ≤ n − 1; for degree n (y⁽ⁿ⁾
    constant) ẑ keeps a steady error but d_hat = Δẑ_n / L is exact."""
    def mk():
        return LinearChainObserver((n,), [[hgo_poles(None, 1 / 150.0, n)]], L, extended=False)

    assert _poly_run(mk(), n, n - 1)[:n].max() < 1e-8
    e = _poly_run(mk(), n, n)
    assert e[:n].max() > 1e-6  # the steady error of a constant y⁽ⁿ⁾
    assert e[n] < 1e-8


# --- the input term ----------------------------------------------------------------------------

def _chain_plant_run(obs, n=4, K=3000, seed=1):
    """The chain y⁽ⁿ⁾ = b(y(k−1)) u(k−1), held over each period (exact zero-order hold),
    b(y) = 2 + 0.5 sin y, u random. out: max |ẑ − z| / max |z| over the second half, and
    the last (a_hat, d_hat − b u(k−1))."""
    Phi = np.array([[L ** (j - i) / factorial(j - i) if j >= i else 0.0 for j in range(n)]
                    for i in range(n)])
    Gam = np.array([L ** (n - i) / factorial(n - i) for i in range(n)])
    rng = np.random.default_rng(seed)
    x = np.array([0.3] + [0.0] * (n - 1))
    obs.reset(x[None, :1])
    u, err, zmax = 0.0, 0.0, 0.0
    for k in range(1, K + 1):
        b = 2.0 + 0.5 * np.sin(x[0])
        x = Phi @ x + Gam * b * u
        obs.update(x[None, :1], np.array([[u]]))
        if k > K // 2:
            err = max(err, np.max(np.abs(obs.z_hat[0] - x)))
            zmax = max(zmax, np.max(np.abs(x)))
        last = (obs.a_hat[0, 0], obs.d_hat[0, 0] - b * u)
        u = 50.0 * rng.normal()
    return err / zmax, last


def test_eso_ia_uses_the_input_term():
    """eso-ia knows b̄(y(k−1)) u(k−1): on a chain plant whose input is exactly that, its
    estimates are exact (f̂ = a_hat = 0, d_hat = b̄u); eso, which does not, is far off."""
    def bbar(y):
        return 2.0 + 0.5 * np.sin(y)

    ia = LinearChainObserver((4,), [[binomial_poles(5, 200.0)]], L, input_gain=bbar)
    assert ia.input_aware
    err, (a, d_minus_bu) = _chain_plant_run(ia)
    assert err < 1e-8
    assert abs(a) < 1e-4 and abs(d_minus_bu) < 1e-4  # vs |b u| ~ 100
    eso = LinearChainObserver((4,), [[binomial_poles(5, 200.0)]], L)
    assert not eso.input_aware and eso.a_hat is eso.d_hat
    assert _chain_plant_run(eso)[0] > 1e-3


def test_eso_ia_registry_uses_the_model_input_gain():
    """Built as a scenario builds it, eso-ia's b̄ is the robot's input_gain of the model,
    at the measured y(k−1) (the arm: b̄_1 depends on y_2): d_hat − a_hat = b̄(y(k−1)) u(k−1)."""
    obs = build("eso-ia", [{"omega": 300.0}], robot="flexarm")
    r = ROBOTS["flexarm"]
    y0, y1, u = np.array([[0.2, 0.1]]), np.array([[0.21, 0.9]]), np.array([[1.5, -0.7]])
    obs.reset(y0)
    obs.update(y1, u)
    b0 = r.input_gain(r.paper)(y0)[0].copy()
    b1 = r.input_gain(r.paper)(y1)[0].copy()
    assert abs(b0[0] - b1[0]) > 1e-3 * abs(b0[0])
    tol = 1e-13 * np.abs(obs.a_hat[0]).max()  # d is f̂ + b̄u: round-off of f̂'s size
    np.testing.assert_allclose(obs.d_hat[0] - obs.a_hat[0], b0 * u[0], rtol=0, atol=tol)
    assert np.abs((b1 - b0) * u[0]).max() > 1e3 * tol


# --- lanes and state ---------------------------------------------------------------------

@pytest.mark.parametrize("kind,entries", [
    ("eso", [{"omega": w} for w in (100.0, 400.0, 1500.0)]),
    ("eso-ia", [{"omega": w, "discretisation": "euler"} for w in (100.0, 400.0, 1200.0)]),
    ("hgo", [{"epsilon": e, "saturation": [1.0, 50.0, 1e3, 1e5, 1e7]}
             for e in (0.01, 0.002, 0.0007)]),
])
def test_batched_equals_single(kind, entries):
    """B = 3 lanes with different ω (ε) give each lane's single run, to the bit."""
    batch = build(kind, entries)
    singles = [build(kind, [e]) for e in entries]
    rng = np.random.default_rng(3)
    Y = 0.3 + np.cumsum(rng.normal(size=(400, 3, 1)) * 1e-3, axis=0)
    U = rng.normal(size=(400, 3, 1))
    batch.reset(Y[0])
    for b, s in enumerate(singles):
        s.reset(Y[0, b:b + 1])
    for k in range(1, 400):
        batch.update(Y[k], U[k])
        for b, s in enumerate(singles):
            s.update(Y[k, b:b + 1], U[k, b:b + 1])
            for name in ("z_hat", "d_hat", "a_hat"):
                np.testing.assert_array_equal(getattr(batch, name)[b],
                                              getattr(s, name)[0], err_msg=f"{name} {k}")
    np.testing.assert_array_equal(batch.get_state(),
                                  np.concatenate([s.get_state() for s in singles]))


@pytest.mark.parametrize("kind,entry", [("eso", {"omega": 300.0}),
                                        ("eso-ia", {"omega": 300.0}),
                                        ("hgo", {"epsilon": 0.003,
                                                 "saturation": [1.0, 50.0, 1e3, 1e5, 1e7]})])
def test_state_round_trip(kind, entry):
    """get_state → set_state on a fresh object continues the run exactly."""
    rng = np.random.default_rng(4)
    a, b = build(kind, [entry]), build(kind, [entry])
    a.reset(np.array([[0.1]]))
    b.reset(np.array([[0.7]]))
    for _ in range(50):
        a.update(0.1 + rng.normal(size=(1, 1)) * 1e-3, rng.normal(size=(1, 1)))
    s = a.get_state()
    b.set_state(s)
    np.testing.assert_array_equal(b.get_state(), s)
    for _ in range(20):
        y, u = 0.1 + rng.normal(size=(1, 1)) * 1e-3, rng.normal(size=(1, 1))
        a.update(y, u)
        b.update(y, u)
        for name in ("z_hat", "d_hat", "a_hat"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_saturation_clips_outputs_not_state():
    """hgo's saturation bounds what is handed on (z_hat, d_hat), never the observer state:
    its state equals an unsaturated twin's while z_hat stays within the bounds."""
    bound = [1.0, 0.5, 2.0, 5.0, 10.0]
    sat = build("hgo", [{"epsilon": 0.002, "saturation": bound}])
    free = build("hgo", [{"epsilon": 0.002}])
    for o in (sat, free):
        o.reset(np.array([[0.0]]))
    for k in range(1, 200):
        y = np.array([[0.8 * np.sin(5 * k * L) + (0.3 if k > 20 else 0.0)]])  # a step: peaking
        sat.update(y, np.zeros((1, 1)))
        free.update(y, np.zeros((1, 1)))
        np.testing.assert_array_equal(sat.get_state(), free.get_state())
        np.testing.assert_array_equal(sat.z_hat, np.clip(free.z_hat, -np.array(bound[:4]),
                                                         bound[:4]))
        np.testing.assert_array_equal(sat.d_hat, np.clip(free.d_hat, -10.0, 10.0))
    assert np.abs(free.z_hat).max() > 5.0  # the bounds were active


# --- parameters ---------------------------------------------------------------------------------

def test_parameters_validated():
    k = registry.kinds("observer")
    where = registry.Where(ROBOTS["flexarm"], L)
    p = registry.parse_params(k["eso"], {"omega": [100, 200]}, "observer", where)
    assert p == {"omega": [100.0, 200.0], "spread": 0.04, "discretisation": "current"}
    # the euler limit is on the fastest pole, ω (1 + spread)^(n/2): ω L = 1.9 passes only
    # exactly repeated (1.9 × 1.04² = 2.055)
    euler = {"omega": 1900, "discretisation": "euler"}
    assert registry.parse_params(k["eso"], euler | {"spread": 0}, "observer", where)
    assert registry.parse_params(k["hgo"], {"epsilon": 0.01}, "observer", where)["epsilon"] \
        == [0.01, 0.01]
    bad = [("eso", {"omega": 0}, "observer.omega: must be > 0"),
           ("eso", {"omega": [1, 2, 3]}, "observer.omega: expected 2 values"),
           ("eso-ia", {"omega": 2500, "discretisation": "euler"}, "ω L = 2.5"),
           ("eso", euler, "fastest has |λ| L = 2.05504"),
           ("eso", {"omega": 100, "spread": -0.01},
            r"observer.spread: must be in \[0, 1\], got -0.01"),
           ("hgo", {"epsilon": 0.01, "spread": 2}, r"observer.spread: must be in \[0, 1\], got 2"),
           ("eso", {"omega": 100, "discretisation": "tustin"},
            "observer.discretisation: expected one of current, euler"),
           ("hgo", {"epsilon": 0.01, "alpha": [1, -2, 3, 4]}, "must be Hurwitz"),
           ("hgo", {"epsilon": 1e-4, "discretisation": "euler"}, "take ε larger"),
           ("hgo", {"epsilon": 0.01, "saturation": [1, 2]}, "expected 5 values")]
    for kind, entry, msg in bad:
        with pytest.raises(UserError, match=msg.replace("(", r"\(")):
            registry.parse_params(k[kind], entry, "observer", where)
    assert k["eso"].tune.key == "omega" and k["hgo"].tune.key == "epsilon"


@pytest.mark.parametrize("spread", [None, 0.0, 0.1])
def test_per_output_omega_reaches_each_output(spread):
    """omega as a list: output i's error poles at exp(λ_j L), λ_j = −ω_i ρ^(j − 2) with
    ρ = 1 + spread (default 0.04; the arm, n = 4, q = 2); ``spread: 0``: all five at
    exp(−ω_i L), the binomial polynomial (z − β)^5."""
    entry = {"omega": [150.0, 900.0]} | ({} if spread is None else {"spread": spread})
    obs = build("eso", [entry], robot="flexarm")
    obs.reset(np.zeros((1, 2)))
    E = error_matrix(obs, 10)
    idx = [[0, 1, 2, 3, 8], [4, 5, 6, 7, 9]]  # output i's ẑ, then its f̂
    assert np.all(E[np.ix_(idx[0], idx[1])] == 0) and np.all(E[np.ix_(idx[1], idx[0])] == 0)
    rho = 1.0 + (0.04 if spread is None else spread)
    for i, w in enumerate((150.0, 900.0)):
        c = charpoly_exact(E[np.ix_(idx[i], idx[i])])
        if spread == 0.0:
            beta = np.exp(-w * L)
            want = [comb(5, k) * (-beta) ** (5 - k) for k in range(6)]
        else:
            want = poly_from_roots(np.exp(-w * L * rho ** (np.arange(5) - 2.0)))
        np.testing.assert_allclose(c, want, rtol=1e-8, atol=0)
        lam = np.log(np.sort(np.linalg.eigvals(E[np.ix_(idx[i], idx[i])]).real)) / L
        if spread != 0.0:  # simple poles: the eigenvalues themselves; geometric mean ω_i
            np.testing.assert_allclose(np.exp(np.mean(np.log(-lam))), w, rtol=1e-6)


# --- through the CLI ------------------------------------------------------------------------------

def test_cli_run_and_analyze(tmp_path):
    """The flexjoint IOLC scenario with eso / eso-ia / hgo variants runs, and analyze gives
    each a spectral radius (the largest eigenvalue modulus it lists)."""
    variants = [{"name": "eso", "observer": {"kind": "eso", "omega": 1000}},
                {"name": "eso-ia", "observer": {"kind": "eso-ia", "omega": 1500}},
                {"name": "eso-euler", "observer": {"kind": "eso", "omega": 500,
                                                   "discretisation": "euler"}},
                {"name": "hgo", "observer": {"kind": "hgo", "epsilon": 0.001}},
                {"name": "hgo-sat", "observer": {"kind": "hgo", "epsilon": 0.001,
                                                 "saturation": [4, 20, 500, 1e4, 1e6]}}]
    f = short_scenario(ROOT / "scenarios" / "flexjoint-iolc.yaml", tmp_path, 0.3,
                       variants=variants)
    r = run_cli("run", str(f), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "out" / "flexjoint-iolc" / "metrics.json").read_text())
    assert set(json.dumps(m).split('"')) >= {v["name"] for v in variants}
    r = run_cli("analyze", str(f), "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)["results"]
    assert {x["variant"] for x in res} == {v["name"] for v in variants}
    for x in res:
        rho = x["spectral_radius"]
        assert np.isfinite(rho) and rho > 0
        ev = np.array(x["eigenvalues"])
        assert rho == pytest.approx(np.hypot(ev[:, 0], ev[:, 1]).max(), rel=1e-12)
        assert x["residual"] < 1e-6  # the rest point was found
