"""The shipped tuned scenarios (docs/theory.md §13.3): the radii their comments state are the
linearised loops' own — ``analyze`` and tune's scoring on the file give them back, at every
pose and model scale — and the SCARA's tuned input-aware TDO, stable by them, tracks."""

import re

import numpy as np
import pytest
import yaml
from conftest import ROOT

from tdo_mj import runner, scenario, service
from tdo_mj import tune as T
from tdo_mj.reproduce import tuned

TUNED = sorted((ROOT / "scenarios").glob("*-tuned.yaml"))
BLOCK = re.compile(r"^# variant (\S+), by `")
ROW = re.compile(r"^#\s+(start|path\d+%|target)\s+y=\[[^]]*\]\s+(.*)$")
CELL = re.compile(r"m=([0-9.]+): ([0-9.]+)")


def stated(path) -> dict:
    """out: {(variant, pose, model scale): radius} from the file's comment blocks."""
    out, v = {}, None
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if m := BLOCK.match(line):
            v = m.group(1)
        elif (m := ROW.match(line)) and v is not None:
            for s, r in CELL.findall(m.group(2)):
                out[(v, m.group(1), float(s))] = float(r)
    return out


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


@pytest.mark.parametrize("path", TUNED, ids=lambda p: p.stem)
def test_stated_radii_are_the_loops_own(path):
    sc, lins = service.analyze(path)
    m = sc.controller.model_scale
    claims = {(v, p): r for (v, p, s), r in stated(path).items()
              if s == m and p in ("start", "target")}  # the points analyze linearises at
    assert len(claims) >= 4  # the true-state loop and at least one estimator, at both points
    got = {(r.variant, r.point): r.radius for r in lins}
    for key, r in claims.items():
        assert got[key] == pytest.approx(r, abs=2e-6), key


@pytest.mark.parametrize("path", [p for p in TUNED if "error30" not in p.stem],
                         ids=lambda p: p.stem)
def test_every_stated_radius_is_rescored(path):
    """Every radius the comments state — each pose along the path, both model scales — is
    what tune's own scoring gives the file's entries now (the error30 files repeat their
    twins' comments)."""
    claims = stated(path)
    assert {p for _, p, _ in claims} >= {"start", "path25%", "path50%", "path75%", "target"}
    for v in sorted({v for v, _, _ in claims}):
        st = T.setup(path, v, tuned.MODEL_SCALES, 15)
        c = T.candidate(st, {})
        order = [(i, s) for s in st.scales for i in range(len(st.poses))]
        T.evaluate(st, c, order, float("inf"), T.Budget(len(order)))
        for (label, s), r in c.radii.items():
            assert r == pytest.approx(claims[(v, label, s)], abs=2e-6), (v, label, s)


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
    want = stated(path)[("tdo-ia", "target", 1.0)]
    got = {(r.variant, r.point): r.radius for r in service.analyze(other)[1]}
    assert abs(got[("tdo-ia", "target")] - want) > 1e-4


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
