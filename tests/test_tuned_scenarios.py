"""The shipped tuned scenarios (docs/theory.md §13.3): the radii their comments state are the
linearised loops' own — ``analyze`` and tune's scoring on the file give them back, at every
pose and model scale, within the uncertainty each states and with the same certified verdict
(docs/theory.md §14) — and the SCARA's tuned input-aware TDO, stable by them, tracks.

Cross-machine: a radius is compared within its stated first-order uncertainty κ·ε, where ε is
the Jacobian's error estimate — orders of magnitude above what another BLAS kernel moves the
Jacobian by (≤ 3e-14 relative, docs/reproduction/DRIFT.md). A radius stated with
uncertainty ∞ (eigenvalues too ill-conditioned for a first-order bound) is not a number
another machine reproduces: there only its verdict, ``undecided``, is compared."""

import math
import re

import numpy as np
import pytest
import yaml
from conftest import ROOT

from tdo_mj import runner, scenario, service
from tdo_mj.reproduce import tuned

TUNED = sorted((ROOT / "scenarios").glob("*-tuned.yaml"))
BLOCK = re.compile(r"^# variant (\S+), by `")
ROW = re.compile(r"^#\s+(start|path\d+%|target)\s+y=\[[^]]*\]\s+(.*)$")
CELL = re.compile(r"m=([0-9.]+): ([0-9.]+|inf) ±(\S+) (stable|unstable|undecided|no rest point"
                  r"|failed)")
SLACK = 1e-9  # beside the stated uncertainty: the last printed digit (%.6f) is 5e-7 at most


def stated(path) -> dict:
    """out: {(variant, pose, model scale): (radius, its uncertainty, verdict)} from the file's
    comment blocks."""
    out, v = {}, None
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if m := BLOCK.match(line):
            v = m.group(1)
        elif (m := ROW.match(line)) and v is not None:
            for s, r, e, verdict in CELL.findall(m.group(2)):
                out[(v, m.group(1), float(s))] = (float(r), float(e), verdict)
    return out


def assert_rescored(key, claim: tuple, radius: float, verdict: str) -> None:
    """The radius computed now against the one stated: the same verdict, and the radius within
    the stated uncertainty (plus the printed rounding) where that is finite."""
    r, err, want = claim
    open_ = ("undecided", "no rest point")  # neither claims anything: a rest residual at
    # REST_TOL flips between them with an ulp in the pose (measured on the EKF's, path25%)
    assert verdict == want or (verdict in open_ and want in open_), (key, verdict, want)
    if want in ("stable", "unstable", "undecided") and math.isfinite(err):
        assert abs(radius - r) <= err + 5e-7 + SLACK, (key, radius, r, err)


def test_every_paper_case_has_a_tuned_file():
    cases = [*tuned.PLAN, *tuned.TWINS]
    assert sorted(p.name for p in TUNED) == sorted(f"{c}-tuned.yaml" for c in cases)


@pytest.mark.parametrize("case", sorted(tuned.TWINS))
def test_model_error_files_are_their_twins_regenerated(case):
    """The shipped error30 tuned files are exactly what the generator makes from their twins
    (the same gains, the case's own name, description and model scale)."""
    assert tuned.twin_text(case) == tuned.path_of(case).read_text(encoding="utf-8")
    d = scenario.read_yaml(tuned.path_of(case))[1]
    own = scenario.read_yaml(ROOT / "scenarios" / f"{case}.yaml")[1]
    assert d["controller"]["model_scale"] == own["controller"]["model_scale"] == 0.7


@pytest.mark.slow
@pytest.mark.parametrize("path", TUNED, ids=lambda p: p.stem)
def test_stated_radii_are_the_loops_own(path):
    sc, lins = service.analyze(path)
    m = sc.controller.model_scale
    claims = {(v, p): r for (v, p, s), r in stated(path).items()
              if s == m and p in ("start", "target")}  # the points analyze linearises at
    assert len(claims) >= 4  # the true-state loop and at least one estimator, at both points
    got = {(r.variant, r.point): r for r in lins}
    for key, claim in claims.items():
        lin = got[key]
        assert_rescored(key, claim, float(abs(lin.eigenvalues[0])), lin.verdict)


@pytest.mark.parametrize("path", [p for p in TUNED if "error30" not in p.stem],
                         ids=lambda p: p.stem)
@pytest.mark.slow
def test_every_stated_radius_is_rescored(path):
    """Every radius the comments state — each pose along the path, both model scales — is
    what tune's own scoring gives the file's entries now (the error30 files repeat their
    twins' comments)."""
    claims = stated(path)
    assert {p for _, p, _ in claims} >= {"start", "path25%", "path50%", "path75%", "target"}
    for v in sorted({v for v, _, _ in claims}):
        _, c = tuned.scored(path, v)
        for (label, s), r in c.radii.items():
            assert_rescored((v, label, s), claims[(v, label, s)], r, c.verdicts[(label, s)])


def test_a_changed_gain_changes_the_radius(tmp_path):
    """Computed, not copied: the SCARA file with its input-aware TDO's slowest pole moved
    no longer gives the stated radius."""
    path = ROOT / "scenarios" / "scara-tdc-paper-tuned.yaml"
    text = path.read_text(encoding="utf-8")
    d = scenario.read_yaml(path)[1]
    v = next(v for v in d["variants"] if v["name"] == "tdo-ia")
    v["observer"]["gains"]["poles"] = [[p * 0.5 for p in pp]
                                       for pp in v["observer"]["gains"]["poles"]]
    d["plant"]["model"] = str((path.parent / d["plant"]["model"]).resolve())
    other = tmp_path / "other.yaml"
    other.write_text("".join(ln + "\n" for ln in text.splitlines() if ln.startswith("#"))
                     + yaml.safe_dump(d))
    want, err, _ = stated(path)[("tdo-ia", "target", 1.0)]
    got = {(r.variant, r.point): r.radius for r in service.analyze(other)[1]}
    assert math.isfinite(err) and abs(got[("tdo-ia", "target")] - want) > max(1e-4, 10 * err)


def test_scara_tuned_input_aware_tdo_tracks():
    """The SCARA's tuned input-aware TDO (radius 0.988 over every pose and both model
    scales) completes its 60° steps with a tracking RMS at most a fifth of the shipped gains'
    on each joint (measured 0.0075 / 0.0137 rad against 0.090 / 0.164 rad; radius 0.998)."""
    def rms(path):
        sc = scenario.load(path)
        tr = runner.run_variant(sc, next(v for v in sc.variants if v.name == "tdo-ia"))
        assert tr.status == "complete"
        e = tr.y_true[:, :] - tr.y_d[:, :, 0]
        return np.sqrt(np.mean(e ** 2, axis=0))

    tuned_rms = rms(ROOT / "scenarios" / "scara-tdc-paper-tuned.yaml")
    shipped_rms = rms(ROOT / "scenarios" / "scara-tdc-paper.yaml")
    assert np.all(tuned_rms <= shipped_rms / 5), (tuned_rms, shipped_rms)


def test_the_readme_states_the_ekf_radii_of_the_arm_files():
    """The README's "the EKF at A–B" is the range of the radii the arm's tuned files state
    for their EKF (every pose, both model scales), to the printed three decimals."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lo, hi = map(float, re.search(r"the EKF at ([0-9.]+)–([0-9.]+)", text).groups())
    radii = [r for p in TUNED if p.stem.startswith("flexarm")
             for (v, _, _), (r, _, _) in stated(p).items() if v == "ekf"]
    assert radii and (lo, hi) == (round(min(radii), 3), round(max(radii), 3))
