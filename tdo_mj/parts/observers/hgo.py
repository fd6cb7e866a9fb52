"""Khalil's high-gain observer (kind ``hgo``, docs/theory.md §12.3), on the linear-chain
core of :mod:`tdo_mj.parts.observers.linear`.

Per output of degree n: the chain of n integrators with the correction gains α_i / εⁱ,
s^n + α_1 s^(n−1) + … + α_n Hurwitz (default (s + 1)^n), so the continuous error poles
are the roots of that polynomial divided by ε; sampled as the ESO is (``current``: discrete
error poles at exp(λ_i L / ε); ``euler``: at 1 + λ_i L / ε). The HGO has no state for
y⁽ⁿ⁾: d_hat is the derivative of the top state from the observer equation,
(ẑ_n(k) − ẑ_n(k−1)) / L — in continuous time α_n/εⁿ (y − ŷ). Optionally the estimates
handed on are saturated (Khalil's remedy for peaking); the observer's own state is not.
"""

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.parts.observers.linear import LinearChainObserver, form_param, parse_rates
from tdo_mj.parts.poles import SPREAD, geometric, spread_param
from tdo_mj.parts.registry import Kind, Param, Tune, register


def hgo_poles(alpha: list[float] | None, eps: float, n: int,
              spread: float = SPREAD) -> np.ndarray:
    """in: α_1 … α_n (None: the default), ε, n, the default's spread.  out: the n continuous
    error poles λ_i / ε, λ_i the roots of s^n + α_1 s^(n−1) + … + α_n; the default's roots
    are −ρ^(j − (n−1)/2), ρ = 1 + spread (geometric mean 1; spread 0: all at −1, binomial α;
    docs/theory.md §12.3). Given α are taken as they are."""
    if alpha is None:
        return geometric(n, 1.0 / eps, spread)
    return np.roots([1.0, *alpha]).astype(complex) / eps


def _check(p: dict, path: str, where) -> dict:
    """α must make the polynomial Hurwitz; the euler form needs |1 + λ L / ε| < 1."""
    n = where.n
    if p["alpha"] is not None:
        r = np.roots([1.0, *p["alpha"]])
        if np.max(r.real) >= 0:
            raise UserError(f"{path}.alpha: s^{n} + α_1 s^{n - 1} + … must be Hurwitz; its "
                            f"roots include {complex(r[np.argmax(r.real)]):.4g}")
    if p["discretisation"] == "euler":
        for i, e in enumerate(p["epsilon"]):
            z = 1.0 + hgo_poles(p["alpha"], e, n, p["spread"]) * where.L
            if np.max(np.abs(z)) >= 1.0:
                raise UserError(f"{path}.epsilon: the euler form's error poles 1 + λ L / ε "
                                f"leave the unit circle for output {i} (ε = {e:g}: "
                                f"|z| = {np.max(np.abs(z)):.4g}); take ε larger")
    return p


def build(params: list[dict], ctx) -> LinearChainObserver:
    """out: the HGO for the lanes' ε, α and saturation (lanes share the discretisation and
    whether a saturation is given: :attr:`Kind.batch_key`)."""
    poles = [[hgo_poles(p["alpha"], p["epsilon"][i], n, p["spread"])
              for i, n in enumerate(ctx.degrees)] for p in params]
    bounds = None
    if params[0]["saturation"] is not None:
        bounds = np.array([[p["saturation"]] * ctx.q for p in params])
    return LinearChainObserver(ctx.degrees, poles, ctx.L, params[0]["discretisation"],
                               extended=False, bounds=bounds)


def _register() -> None:
    eps = Param("epsilon", "ε > 0: the gains are α_i / εⁱ, the continuous error poles the "
                "α-polynomial's roots / ε (a number, or one per output)", type="custom",
                parse=parse_rates, type_doc="number > 0 \\| q numbers > 0")
    alpha = Param("alpha", "α_1 … α_n of the Hurwitz polynomial s^n + α_1 s^(n−1) + … + α_n "
                  "(none: its n roots about −1, spread by `spread`; `spread: 0`: binomial, "
                  "all at −1)", type="numbers", length="n", default=None)
    spread = spread_param("without `alpha`: its n roots spread geometrically about −1, "
                          "−ρ^(j − (n−1)/2), ρ = 1 + spread (geometric mean 1, so the error "
                          "poles' is 1/ε; `0`: all at −1, binomial α — a defective error "
                          "matrix, docs/theory.md §12.3)")
    sat = Param("saturation", "bounds on |ŷ|, |ẏ̂|, …, |ŷ⁽ⁿ⁾| handed on (z_hat and d_hat; "
                "the observer state is not clipped) — e.g. 1.5 × the largest |y⁽ʲ⁾| of a "
                "run with the true states (none: no saturation)", type="numbers",
                length="n+1", lo=0, lo_open=True, default=None)
    register(Kind("observer", "hgo", "Khalil's high-gain observer, gains α_i/εⁱ, d_hat the "
                  "top state's derivative (docs/theory.md §12.3)",
                  (eps, alpha, spread, sat, form_param()), build, check=_check,
                  label=lambda p: f"ε = {p['epsilon']}",
                  batch_key=lambda p: (p["discretisation"], p["saturation"] is None),
                  tune=Tune("epsilon", 3e-4, 0.1)))


_register()
