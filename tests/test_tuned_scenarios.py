"""The shipped tuned scenarios (docs/theory.md §13.3): the radii their comments state are the
linearised loops' own — ``analyze`` and tune's scoring on the file give them back, at every
pose and model scale, within the uncertainty each states and with the same certified verdict
(docs/theory.md §14) — and the SCARA's tuned input-aware TDO, stable by them, tracks.

Cross-machine: a radius is compared within its stated uncertainty plus the one computed now —
each the certified enclosure's reach above the radius (docs/theory.md §14.7), else the
first-order κ·ε, where ε is the Jacobian's error estimate: both enclose the true radius, so
they overlap, and the estimate is above what another BLAS kernel moves the Jacobian by
(≤ 3e-14 relative, docs/reproduction/DRIFT.md). A radius stated with uncertainty ∞
(eigenvalues too ill-conditioned for any bound) is not a number another machine reproduces:
there only its verdict is compared."""

import math

import numpy as np
import pytest
import yaml
from conftest import ROOT, same_numerics_as_shipped, same_verdict

from tdo_mj.apps import service
from tdo_mj.apps.reproduce import tuned
from tdo_mj.core import runner, scenario

TUNED = sorted((ROOT / "scenarios").glob("*-tuned.yaml"))
SLACK = 1e-9  # beside the stated uncertainty: the last printed digit (%.6f) is 5e-7 at most
stated = tuned.stated
SAME = same_numerics_as_shipped()  # else a decided verdict may be undecided (conftest)


def assert_rescored(key, claim: tuple, radius: float, verdict: str,
                    err_now: float = 0.0) -> None:
    """The radius computed now against the one stated: the same verdict, and the two radii
    within the two uncertainties (each an enclosure of the true radius about its own
    computed one, so the two must overlap; plus the printed rounding) where finite."""
    r, err, want = claim
    open_ = ("undecided", "no rest point")  # neither claims anything: a rest residual at
    # REST_TOL flips between them with an ulp in the pose (measured on the EKF's, path25%)
    assert same_verdict(verdict, want, SAME) or (verdict in open_ and want in open_), \
        (key, verdict, want)
    if want in ("stable", "unstable", "undecided") and math.isfinite(err) and (
            SAME or verdict == want):
        assert abs(radius - r) <= err + err_now + 5e-7 + SLACK, (key, radius, r, err)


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
        rho = float(abs(lin.eigenvalues[0]))
        now = lin.certificate.bound - rho if lin.certificate else math.inf
        assert_rescored(key, claim, rho, lin.verdict, now if math.isfinite(now) else 0.0)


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
            now = c.errors[(label, s)]
            assert_rescored((v, label, s), claims[(v, label, s)], r, c.verdicts[(label, s)],
                            now if math.isfinite(now) else 0.0)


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


def test_readme_verdict_table_is_the_tuned_files():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert tuned.rendered_readme(text) == text  # python -m tdo_mj.apps.reproduce.tuned --readme
    everywhere = {  # the README's sentences after the table
        ("scara-tdc-paper", "tdo-ia"): "stable", ("scara-tdc-paper", "eso-ia"): "stable",
        ("scara-tdc-paper", "tdo"): "unstable", ("scara-tdc-paper", "oracle"): "stable",
        ("flexarm-iolc-paper", "oracle"): "stable", ("flexarm-ioltdc-paper", "oracle"): "stable",
        ("flexarm-iolc-paper", "tdo"): "unstable", ("flexarm-ioltdc-paper", "tdo"): "unstable",
        ("flexarm-iolc-paper", "kalman"): "unstable"}
    for (case, v), want in everywhere.items():
        got = {w for (vv, _, _), (_, _, w) in tuned.stated(tuned.path_of(case)).items()
               if vv == v}
        assert got == {want}, (case, v, got)
    for case, v in (("flexarm-iolc-paper", "ekf"), ("flexarm-ioltdc-paper", "ekf"),
                    ("flexarm-iolc-paper", "tdo-ia"), ("flexarm-ioltdc-paper", "tdo-ia"),
                    ("flexarm-ioltdc-paper", "eso-ia")):  # "split" / "undecided at every"
        got = {w for (vv, _, _), (_, _, w) in tuned.stated(tuned.path_of(case)).items()
               if vv == v}
        assert len(got) > 1 if v != "eso-ia" else got == {"undecided"}, (case, v, got)
