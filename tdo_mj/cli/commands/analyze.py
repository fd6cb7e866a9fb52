"""``tdo-mj analyze``: the linearised loops' radii, certified verdicts, noise floors, and the
radius over control rates (``--rates``; docs/theory.md §11, §14, §16)."""

import argparse
import json
import math

from tdo_mj.base import text


def _analyze(args: argparse.Namespace) -> int:
    from tdo_mj.analysis import noise
    from tdo_mj.apps import service

    if args.rates:
        return _analyze_rates(args)
    sc, res, cannot = service.analyze_each(args.scenario)
    floors = noise.floors(sc, res)  # docs/theory.md §16
    if args.json:
        tgt = [r for r in res if r.point == "target"]
        print(json.dumps({"scenario": sc.name,
                          "results": [{**r.as_json(), "noise_floor": f.as_json()}
                                      for r, f in zip(res, floors, strict=True)],
                          "prediction": {**{r.variant: r.verdict for r in tgt},
                                         **dict.fromkeys(cannot, CANNOT)},
                          "counts": {w: sum(r.verdict == w for r in tgt) for w in
                                     ("stable", "unstable", "undecided", "no rest point")},
                          "cannot_linearise": cannot}))
        return 0
    print(f"{sc.name}: {sc.controller.kind.upper()}, {sc.plant.backend} backend, "
          f"L = {1e3 * sc.L:g} ms;"
          f" sampled loop linearised at rest (sensor taken exact: no quantisation, noise or"
          f" delay)")
    print(f"{'variant':<12}{'point':<8}{'output y':<22}{'radius ρ, certified range':<36}"
          f"{'verdict':<15}{'lives in':<18}largest eigenvalues")
    for r, fl in zip(res, floors, strict=True):
        ev = ", ".join(_eig(e) for e in _conj_once(r.eigenvalues)[:3]) if r.rest else "—"
        y = "[" + ", ".join(f"{v:.4g}" for v in r.y) + "]"
        flag = "" if r.rest else f"  (residual {r.residual:.1e})"
        home = f"{r.lives_in[0]} {r.lives_in[1]:.2f}" if r.lives_in and r.rest else "—"
        print(f"{r.variant:<12}{r.point:<8}{y:<22}{_rho(r):<36}{r.verdict:<15}{home:<18}"
              f"{ev}{flag}")
        print(f"{'':<12}{fl.line()}")
    for v, why in cannot.items():
        print(f"{v:<12}{'—':<8}{'—':<22}{'—':<36}{CANNOT}: {why}")
    print("\nρ in [a, b]: the true radius lies there for every Jacobian within the estimated "
          "entrywise error (Gershgorin disks about the eigenvectors, §14.7); where the "
          "eigenvectors give none, ρ ± δ: δ = max_i(|λ_i| + κ_i ε) − ρ, first order in the "
          "error ε (balanced). Verdict: certified stable / unstable when [a, b] lies on one "
          "side of 1 or the distance d = min over |z| = 1 of σ_min(zI − J) exceeds ε, else "
          "undecided (docs/theory.md §14)")
    print("lives in: the block of the loop state (plant, observer, controller, u(k-1)) with "
          "the largest share of the dominant mode's participation factors (docs/theory.md "
          "§11.3)")
    print("noise floor: the stationary RMS of the torque and of the tracking error about "
          "the rest point that the sensor's quantisation (Δ²/12) and noise (σ²) cause in the "
          "linearised loop, white, by the discrete Lyapunov equation; only for a certified "
          "stable loop. Quantisation is white only where the signal crosses many quanta "
          "(the loop moving, or σ ≳ Δ): at rest without noise the loop can sit inside one "
          "quantum and the floor is 0 (docs/theory.md §16)")
    print(f"\nprediction (at the target, where the loop settles): "
          f"{_prediction([r for r in res if r.point == 'target'])}"
          + (f"; {CANNOT}: {', '.join(cannot)}" if cannot else ""))
    return 0


CANNOT = "cannot linearise"  # the verdict of a variant whose parts expose no state


def _rho(r) -> str:
    """out: ``ρ = 0.97413 in [0.97412, 0.97414]`` (the certified enclosure), else
    ``ρ = 0.97413 ± 0.008`` (first order); ``—`` without a rest point."""
    if r.radius is None:
        return "—"
    c = r.certificate
    if c is not None and math.isfinite(c.radius_upper):
        return f"ρ = {r.radius:.5f} in {text.interval(c.radius_lower, c.radius_upper)}"
    e = r.radius_error
    err = "" if e is None else (" ± ∞" if not math.isfinite(e) else f" ± {e:.2g}")
    return f"ρ = {r.radius:.5f}{err}"


def _prediction(res: list) -> str:
    """out: the decided verdicts, then how many are undecided or have no rest point."""
    decided = ", ".join(f"{r.variant} {r.verdict}" for r in res if r.decided) or "none"
    n_und = sum(r.verdict == "undecided" for r in res)
    n_no = sum(not r.rest for r in res)
    more = [f"{n} {w}" for n, w in ((n_und, "undecided"), (n_no, "without a rest point")) if n]
    names = [r.variant for r in res if not r.decided]
    return decided + (f"; {', '.join(more)} ({', '.join(names)})" if more else "")


def _conj_once(ev):
    out = []
    for e in ev:
        if e.imag < 0 and any(abs(o - e.conjugate()) < 1e-12 for o in out):
            continue
        out.append(e)
    return out


def _eig(e: complex) -> str:
    return f"{e.real:.5f}" if abs(e.imag) < 1e-12 else f"{e.real:.5f}±{abs(e.imag):.5f}j"


def _analyze_rates(args: argparse.Namespace) -> int:
    from tdo_mj.apps import service
    from tdo_mj.base.schema import field_value
    from tdo_mj.core.scenario import ControlSection

    for r in args.rates:  # each rate as control.rate takes it
        field_value(ControlSection, "rate", r, "--rates")
    sc, by_rate, cannot = service.analyze_rates(args.scenario, args.rates)
    worst = {r: _worst(res) for r, res in by_rate.items()}
    # ρ tends to 1 as L → 0 for any loop: ln ρ / L (1/s, the slowest mode's rate) compares
    rate = {r: {v: (None if x is None else math.log(x[0]) * r) for v, x in w.items()}
            for r, w in worst.items()}
    if args.json:
        print(json.dumps({"scenario": sc.name,
                          "radius": {f"{r:g}": {v: x and x[0] for v, x in w.items()}
                                     for r, w in worst.items()},
                          "verdict": {f"{r:g}": {v: x[1] if x else "no rest point"
                                                 for v, x in w.items()}
                                      for r, w in worst.items()},
                          "rate_per_s": {f"{r:g}": w for r, w in rate.items()},
                          "cannot_linearise": cannot}))
        return 0
    print(f"{sc.name}: worst spectral radius ρ of the linearised loop (start, target), its "
          f"verdict and ln ρ / L in 1/s (> 0: unstable) against the control rate; printed "
          f"gains kept, pole-designed gains designed for each period (docs/theory.md §14)")
    print(f"{'variant':<12}" + "".join(f"{f'{r:g} Hz':>32}" for r in by_rate))
    for v in (x.name for x in sc.variants):
        if v in cannot:
            print(f"{v:<12}{CANNOT}: {cannot[v]}")
            continue
        print(f"{v:<12}" + "".join(f"{_rate_cell(worst[r][v], rate[r][v]):>32}"
                                   for r in by_rate))
    return 0


def _worst(res: list) -> dict:
    """out: {variant: (the largest radius over its points, that point's verdict), or None
    when no point has a rest point}."""
    out: dict = {}
    for x in res:
        out.setdefault(x.variant, None)
        if x.radius is not None and (out[x.variant] is None or x.radius > out[x.variant][0]):
            out[x.variant] = (x.radius, x.verdict)
    return out


def _rate_cell(w: tuple | None, rate: float | None) -> str:
    if w is None:
        return "no rest point"
    return f"{w[0]:.5f} ({rate:+.3g}) {w[1]}"


def add_analyze(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyze", help="linearise each variant's sampled loop: eigenvalues, "
                                       "predicted stability")
    p.add_argument("scenario", help="scenario file")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.add_argument("--rates", nargs="+", type=float, metavar="HZ",
                   help="the worst radius of each variant at each of these control rates "
                        "(e.g. 1000 2000 5000 10000)")
    p.set_defaults(func=_analyze)
