"""The console table of a tune: each variant's candidates, radii and verification."""


import sys

from tdo_mj.base import text


def print_table(res: dict, file=sys.stdout) -> None:
    """Print the baseline and the candidates: values, worst radius and where, and per model
    scale the simulated status, tracking RMS, overshoot and peak torque."""
    st = res["setup"]
    s = res["stats"]
    print(f"{st.sc.name}, variant {st.sc.variants[0].name} ({st.entry['kind']}): worst "
          f"spectral radius over {len(st.poses)} poses × model scales "
          f"{', '.join(f'{m:g}' for m in st.scales)}; {s['linearisations']} linearisations "
          f"({s['coarse']} coarse + {s['refined']} refined candidates, {s['pruned']} stopped "
          f"early, {s['invalid']} inadmissible, {s['unevaluated']} not reached)", file=file)
    if s["unevaluated"]:
        print(f"  the budget ran out before {s['unevaluated']} candidates: the best below is "
              f"the best of those reached (raise --budget to cover the grid)", file=file)
    keys = list(st.axes)
    print(f"{'':<10}" + "".join(f"{k:>22}" for k in keys) + f"{'worst ρ':>11}  {'at':<16}"
          f"{'m':>5} {'status':<10}{'rms':>10}{'ovs %':>9}{'u peak':>10}{'u end':>10}",
          file=file)
    rows = [("baseline", res["baseline"], res["sim"][0])] + [
        (f"#{i + 1}{'*' if i == res['chosen'] else ''}{'' if ok else ' ✗'}", c, sm)
        for i, (c, sm, ok) in enumerate(zip(res["best"], res["sim"][1:], res["verified"],
                                            strict=True))]
    for label, c, sm in rows:
        vals = "".join(f"{text.cell(c.values.get(k), '.4g', 'shipped'):>22}" for k in keys)
        p, m = c.where
        for j, (ms, x) in enumerate(zip(st.scales, sm, strict=True)):
            head = (f"{label:<10}{vals}{c.worst:>11.6f}  {p + ' m=' + f'{m:g}':<16}" if j == 0
                    else " " * (10 + 22 * len(keys) + 29))
            print(f"{head}{ms:>5g} {x['status']:<10} {_gs(x['rms']):>9} "
                  f"{_gs(x['overshoot_pct']):>8} {_gs(x['u_peak']):>9} "
                  f"{_gs(x['u_end']):>9}", file=file)
    if s.get("at_edge"):
        print(f"the best lies at the edge of the searched range in {', '.join(s['at_edge'])}",
              file=file)
    print("* written by --out (the first candidate, by radius, whose runs all completed "
          "within the shipped tracking RMS); ✗ not verified; u end: the largest |u| over "
          "the run's last quarter (sensor quantisation the radius does not see shows there)",
          file=file)


def _gs(vs) -> str:
    return "/".join("-" if v is None else f"{v:.3g}" for v in vs)
