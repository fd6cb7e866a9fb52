"""``tdo-mj tune --goals`` (docs/theory.md §17.4): the front is what it says, a design is
written only when its runs meet the goals, and the written file's claim holds when it is
run. Small searches on the SCARA (each a few seconds)."""

import json
import math

import numpy as np
import pytest

from tdo_mj.apps import service
from tdo_mj.apps.tune import goals
from tdo_mj.core import metrics
from tests.conftest import ROOT, assert_one_line_error, run_cli

SCARA = ROOT / "scenarios" / "scara-tdc-paper.yaml"


def test_the_front_is_the_non_dominated_set_of_what_ran():
    st = goals.setup(SCARA, "tdo-ia", "motor", "rest", (1.0,))
    ds = goals.dims(st)
    assert [d.name for d in ds] == ["track.p1", "track.p2", "observer.p1", "observer.p2",
                                   "observer.p3"]
    st1 = goals.dataclasses.replace(st, sc=goals.dataclasses.replace(st.sc, duration=1.0))
    evs = goals.search(st1, ds, seed=3, population=1, generations=1)
    assert len(evs) == 2 * 20  # the initial population and one generation, 4 × 5 members
    ok = [e for e in evs if e.m is not None and e.m["status"] == "complete"
          and max(e.m["torque"]["saturated_settled"]) == 0]
    fr = goals.front(evs)
    assert fr and set(map(id, fr)) <= set(map(id, ok))
    for e in fr:  # nothing that ran beats a front member in both goals
        assert not any(o.rms < e.rms and o.chatter < e.chatter for o in ok)
    for e in ok:  # and every other design is beaten or tied by one
        assert any(f.rms <= e.rms and f.chatter <= e.chatter for f in fr)
    assert all(e.score >= goals.FAIL for e in evs if e.m is None or e.m["status"] != "complete")
    assert max(e.score for e in ok) < goals.FAIL
    # the search's first member is the file's own design (its tracking poles −15, −15)
    np.testing.assert_allclose(10 ** evs[0].theta[:2], [15.0, 15.0], rtol=1e-12)


@pytest.mark.slow
def test_a_verified_design_works_when_its_file_is_run(tmp_path):
    out = tmp_path / "scara-goals.yaml"
    proc = run_cli("tune", str(SCARA), "--variant", "tdo-ia", "--goals", "--hardware",
                   "motor", "--start", "rest", "--model-scales", "1", "--population", "1",
                   "--generations", "2", "--search-duration", "1", "--seed", "1",
                   "--out", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "yes" in proc.stdout and f"wrote {out}" in proc.stdout
    head = out.read_text().splitlines()[2]
    rms = float(head.split("worst RMS ")[1].split(" rad")[0])
    sc, _, doc = service.run_scenario(out, None, progress=False)
    assert sc.hardware == "motor" and sc.initial_state == "rest"
    m = doc["variants"]["tdo-ia"]
    assert m["works"]["works"], json.dumps(m["works"])
    assert math.isclose(m["works"]["worst_rms"], rms, rel_tol=1e-3)  # the header's figure
    assert m["works"]["worst_rms"] <= metrics.TRACK_RMS * m["works"]["step"]


def test_no_design_meeting_the_goals_writes_nothing(tmp_path):
    out = tmp_path / "never.yaml"
    proc = run_cli("tune", str(SCARA), "--variant", "numdiff", "--goals", "--hardware",
                   "motor", "--model-scales", "1", "--population", "1", "--generations", "1",
                   "--search-duration", "0.5", "--margin", "0.5", "--out", str(out))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "chosen: none" in proc.stdout and "not certified stable with margin 0.5" in proc.stdout
    assert not out.exists()


def test_goals_designs_one_variant(tmp_path):
    proc = run_cli("tune", str(SCARA), "--variant", "tdo", "tdo-ia", "--goals")
    assert_one_line_error(proc, "--variant", "one variant")
