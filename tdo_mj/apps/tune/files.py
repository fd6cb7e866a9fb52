"""Writing a tuned scenario: the chosen candidates into the source document, with the
command, the radii and the margins as comments (docs/theory.md §13.3)."""


import copy
import math
import os
from pathlib import Path

import numpy as np
import yaml

from tdo_mj.apps.tune.core import CTL_SCALE, Candidate, Setup
from tdo_mj.apps.tune.run import chosen
from tdo_mj.base.errors import UserError
from tdo_mj.core import scenario


def write(results: "dict | list[dict]", source: str | Path, out: str | Path,
          label: str | None = None, options: dict | None = None,
          name: str | None = None) -> Path:
    """in: :func:`tune`'s result (or :func:`tune_many`'s list), the scenario it tuned, a
    .yaml path, the command the comments name (default: :func:`command` of ``options``, the
    search's options), the written scenario's name (default: :func:`tuned_name`).  out: the
    path: the scenario document with each tuned variant's observer entry replaced by its
    chosen candidate's, the controller's poles by the first's, their radii and margins
    1 − ρ as comments — written whole, or the previous file kept (:mod:`tdo_mj.base.atomic`).
    UserError when no variant has a candidate that beats the scenario as it is, ``out`` is
    the scenario itself, or the file cannot be written."""
    check_out(out, source)
    results = [results] if isinstance(results, dict) else list(results)
    if all(chosen(r) is None for r in results):
        r = next((r for r in results if r["chosen"] is None), None)
        if r is not None:
            raise UserError(f"tune {r['setup'].sc.variants[0].name}: no candidate was "
                            f"evaluated completely; raise --budget")
        raise UserError(f"tune: no candidate beats the scenario as it is (worst radius "
                        f"{results[0]['baseline'].worst:.6f}); nothing written")
    src = Path(source)
    _, doc = scenario.read_yaml(src)
    doc = copy.deepcopy(doc)
    for res in results:
        c = chosen(res)
        if c is None:
            continue
        for v in doc["variants"]:
            if v.get("name") == res["setup"].sc.variants[0].name:
                v["observer"] = plain(c.obs)
    doc["controller"] = {**doc["controller"], "poles": plain(
        (chosen(results[0]) or results[0]["baseline"]).ctl["poles"])}
    out = Path(out)
    doc["plant"] = {**doc["plant"], "model": model_path_for(doc["plant"]["model"], src, out)}
    doc["name"] = name or tuned_name(doc["name"], out)
    cmd = label or command(src, results, out, options or {})
    from tdo_mj.base import atomic, provenance  # provenance: the machine the radii were computed on

    text = "".join(_header(r, cmd) for r in results) + (
        f"# radii computed by {provenance.made_with()}\n") + yaml.safe_dump(
        doc, allow_unicode=True, sort_keys=False, width=100, default_flow_style=None)
    return atomic.write_text(out, text)


def check_out(out: str | Path, source: str | Path) -> None:
    """in: tune's ``--out`` and the scenario it tunes.  UserError (one line) when ``out``
    is not a .yaml file that can be written (:func:`tdo_mj.base.atomic.check_destination`) or
    is the scenario itself (directly or through a link)."""
    from tdo_mj.base.atomic import check_destination
    from tdo_mj.base.schema import short

    if Path(out).suffix.lower() not in (".yaml", ".yml"):
        raise UserError(f"--out {short(str(out), 80)}: expected a .yaml file")
    check_destination(out, "file")
    if Path(out).resolve() == Path(source).resolve() or (
            Path(out).exists() and os.path.samefile(out, source)):  # a link, hard or soft
        raise UserError(f"--out {short(str(out), 80)}: is the scenario being tuned; write "
                        f"the tuned one to another file")


def tuned_name(name: str, out: Path) -> str:
    """in: the tuned scenario's name, the file it is written to.  out: the written
    scenario's name: the file's stem (its runs go to their own ``logs/<stem>/``), or
    ``<name>-tuned`` when the stem is not a scenario name or is the tuned one's own."""
    stem = out.stem
    ok = scenario.SAFE_NAME.fullmatch(stem) and len(stem) <= 100 and stem != name
    return stem if ok else f"{name[:94]}-tuned"


def command(src: Path, results: list[dict], out: Path, options: dict) -> str:
    """in: the tuned scenario, the results, ``--out``, the search's other options (budget,
    poses, verify, keep_poles; those absent are left out).  out: the ``tdo-mj tune``
    command line that repeats the search, every option spelled out."""
    import shlex

    st = results[0]["setup"]
    argv = ["tdo-mj", "tune", str(src), "--variant",
            *(r["setup"].sc.variants[0].name for r in results)]
    if "budget" in options:
        argv += ["--budget", str(options["budget"])]
    if "poses" in options:
        argv += ["--poses", *options["poses"]]
    argv += ["--model-scales", *(f"{m:g}" for m in st.scales)]
    if "verify" in options:
        argv += ["--verify", str(options["verify"])]
    if options.get("keep_poles"):
        argv += ["--keep-poles"]
    return shlex.join([*argv, "--out", str(out)])


def model_path_for(model: str, src: Path, out: Path) -> str:
    """out: the MJCF path as the written file must give it: relative to its folder when
    the two share that folder's parent (``../assets/x.xml`` beside ``scenarios/``), else
    absolute."""
    m = Path(os.path.normpath(scenario.resolve(model, src.parent).resolve()))
    try:
        rel = os.path.relpath(m, out.resolve().parent)
    except ValueError:  # another drive
        return str(m)
    return str(m) if rel.startswith(("../..", "..\\..")) else rel


def plain(x):
    """out: x with numpy scalars and tuples as plain YAML/JSON numbers and lists, without
    the registry's ``label`` keys (a design as a scenario entry)."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items() if k != "label"}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _header(res: dict, cmd: str) -> str:
    """out: the comment block of one tuned variant: the command, what was replaced, the
    axes whose searched range it ends on, its worst radius and where, the shipped one's, and
    ρ and 1 − ρ at every pose and model scale."""
    st, b, c = res["setup"], res["baseline"], chosen(res)
    name = st.sc.variants[0].name
    what = ("the controller's poles (shared by every variant)" if list(st.axes) == [CTL_SCALE]
            else "its observer and the controller's poles (shared by every variant)"
            if CTL_SCALE in st.axes else "its observer (the tracking poles kept)")
    lines = [f"# variant {name}, by `{cmd}` (docs/theory.md §13): {what}"]
    if c is None:
        lines.append(f"#   left as it was: no candidate beats its worst radius {b.worst:.6f} "
                     f"at {b.where[0]}, model_scale {b.where[1]:g}")
        return "\n".join(lines) + "\n"
    i = res["chosen"]
    ver = (f"candidate #{i + 1} by radius, the first whose simulations completed with a "
           f"tracking RMS within the shipped one's" if res["verified"][i] else
           "candidate #1 by radius: NOT verified (no candidate's simulations completed "
           "within the shipped tracking RMS)")
    lines += [f"#   replaced by: {', '.join(f'{k} = {v:.6g}' for k, v in c.values.items())}",
              f"#   ({ver})",
              *([f"#   at the edge of the searched range in {', '.join(edge)}"]
                if (edge := at_edge(st, c)) else []),
              f"#   worst spectral radius of the linearised loop {c.worst:.6f} at {c.where[0]}"
              f", model_scale {c.where[1]:g} (as shipped: {b.worst:.6f} at {b.where[0]}, "
              f"model_scale {b.where[1]:g})",
              RADII_HEAD, *radius_rows(st, c)]
    return "\n".join(lines) + "\n"


RADII_HEAD = ("#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per "
              "pose and controller model_scale:")


def radius_rows(st: Setup, c: Candidate) -> list[str]:
    """out: one comment row per pose — its output y and, per model scale, :func:`cell`."""
    rows = []
    for p, y in st.poses:
        cells = "  ".join(f"m={s:g}: {cell(c, (p, s))}" for s in st.scales)
        ys = ", ".join(f"{v:.4g}" for v in y)
        rows.append(f"#     {p:<8} y=[{ys}]  {cells}")
    return rows


def cell(c: Candidate, key: tuple) -> str:
    """in: a candidate, a (pose, model scale).  out: "0.948129 ±2.1e-06 stable" — the radius,
    its first-order uncertainty (∞ when the eigenvalues are too ill-conditioned for one) and
    the certificate's verdict (docs/theory.md §14)."""
    err = c.errors.get(key, math.inf)
    pm = f"±{err:.1e}" if math.isfinite(err) else "±inf"
    return f"{c.radii[key]:.6f} {pm} {c.verdicts.get(key, 'undecided')}"


def at_edge(st: Setup, c: Candidate) -> list[str]:
    """out: the searched (not discrete) axes whose value in c is an end of its range, as
    "axis = value (lower|upper end)"."""
    out = []
    for a, g in st.axes.items():
        if len(g) > 1 and a not in st.discrete and a in c.values and c.values[a] in (g[0], g[-1]):
            out.append(f"{a} = {c.values[a]:.4g} ({'lower' if c.values[a] == g[0] else 'upper'}"
                       f" end)")
    return out


