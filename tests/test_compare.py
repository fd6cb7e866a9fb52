"""[compare] tdo-mj compare: one protocol for every estimator (docs/theory.md §12.7).

At a small scale (the SCARA, 0.1 s trajectories, a 2 × 2 sensor grid): the tuner finds the
minimum of a known criterion; the batched replay is replay.run_observer lane by lane; the
score is the mean log of the normalised errors; a tune key goes through a derived axis or
a parameter; the tables follow the runs (a changed tuning result changes them); the folder
is replaced whole; the command runs end to end and refuses bad input in one line.
"""

import importlib.util
import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from tdo_mj.apps.compare import (
    accuracy,
    document,
    estimators,
    openloop,
    protocol,
    trajectories,
    tuning,
)
from tdo_mj.apps.reproduce import shadow
from tdo_mj.base.schema import Param
from tdo_mj.cli import main as cli
from tdo_mj.core import replay, scenario
from tdo_mj.parts import registry

SCALE = 0.05  # the SCARA's 2 s → 0.1 s
TINY = replace(protocol.QUICK, robots=("scara",), kinds=("tdo", "numdiff"), duration_scale=SCALE,
               tune_points=5, cost_batch=4, cost_updates=30)


@pytest.fixture(scope="module")
def scara():
    return trajectories.record("scara-tdc-paper", SCALE)


@pytest.fixture(scope="module")
def tiny_doc():
    return protocol.run(TINY)


# --- the tuner --------------------------------------------------------------------------

def test_search_finds_the_minimum_of_a_known_criterion():
    calls = []

    def f(v):
        calls.append(len(v))
        return (np.log(v) - np.log(3.7)) ** 2

    res = tuning.search(f, 0.1, 100.0, points=13, rounds=3, refine=7)
    assert abs(np.log(res["value"] / 3.7)) < 0.02  # the last grid's spacing is ~2 %
    assert res["score"] == pytest.approx((np.log(res["value"]) - np.log(3.7)) ** 2)
    assert calls[0] == 13 and len(calls) == 4  # one batch per round, nothing asked twice
    assert sum(calls) == len(res["tried"]) and not res["edge"]


def test_search_integer_and_infinite_regions():
    res = tuning.search(lambda v: np.where(v > 9, np.inf, (v - 7.0) ** 2), 1, 64, integer=True)
    assert res["value"] == 7.0 and all(float(v).is_integer() for v, _ in res["tried"])
    edge = tuning.search(lambda v: -np.log(v), 0.5, 8.0)  # decreasing: the upper bound wins
    assert edge["value"] == pytest.approx(8.0) and edge["edge"]
    none = tuning.search(lambda v: np.full(len(v), np.inf), 0.5, 8.0)
    assert none["value"] is None and none["score"] is None


# --- replay and score -------------------------------------------------------------------

def test_batched_replay_is_run_observer_lane_by_lane(scara):
    sc, r, tr = scara.base, scara.base.robot, scara.traces["eva-step"]
    conds = [openloop.Condition(None, (0.0, 0.0), 0), openloop.grid(r.q, 2 ** 16, 0.0, 2),
             openloop.grid(r.q, 2 ** 12, 1e-4, 3)]  # run_observer: one quantum for all outputs
    entry = next(v.observer.entry for v in sc.variants if v.observer.kind == "tdo")
    params = estimators.params_of(entry, scara.where)
    ctx = estimators.context(r, sc.L, scara.true_params, scara.model, len(conds),
                             np.array([c.std for c in conds]))
    Z, D = openloop.replay(estimators.build([params] * 3, "tdo", ctx), tr, r, conds)
    E = openloop.errors(r, tr, Z, D, 0.02)
    for i, c in enumerate(conds):
        q_step = None if c.quantum is None else c.quantum[0]
        z1, d1 = replay.run_observer(replay.observer_for(sc, "tdo"), tr, q_step, c.noise[0],
                                     seed=c.seed)
        # batched lane vs single run, measured under OpenBLAS Haswell and Sandybridge: Z and D
        # bit-identical (0) in both; the pooled errors 7.1e-15 abs (2.1e-16 rel) in both.
        # (The traces themselves move across kernels by 4.9e-16 rel; both sides move together.)
        np.testing.assert_allclose(Z[i], z1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(D[i], d1, rtol=1e-12, atol=1e-9)
        ref = shadow.rms_errors(sc.kind, tr, z1, d1, skip=0.02)
        np.testing.assert_allclose(openloop.pooled(E[i]), list(ref.values()), rtol=1e-12)
    assert not np.allclose(Z[0], Z[2])  # each lane saw its own sensor


def test_model_error_and_the_instant_of_d_hat(scara):
    """Every estimator is also judged with the model of the paper's error cases: a
    model-free one (tdo) gives its plant-model numbers to the bit, an input-aware one
    (tdo-ia) moves. d̂ is scored against y⁽ⁿ⁾(t − L) and against y⁽ⁿ⁾ at t: for the oracle
    (whose d̂ is y⁽ⁿ⁾(t − L) itself) the first is 0 and the second the RMS gap between the
    two instants, computed here from the trace directly."""
    sc, r, tr = scara.base, scara.base.robot, scara.traces["eva-step"]
    assert protocol.MODEL_ERROR == scenario.derived(
        trajectories.SCENARIOS / "flexarm-iolc-error30.yaml").controller.model_scale
    pts, seeds, skip = [accuracy.Point()], (1,), 0.02
    out = {}
    for kind in ("tdo", "tdo-ia", "oracle"):
        entry = next(v.observer.entry for v in sc.variants if v.observer.kind == kind)
        out[kind] = accuracy.evaluate(scara, kind, entry, pts, seeds, skip, [], 0.7)["eva-step"]
    tdo, ia, oracle = out["tdo"], out["tdo-ia"], out["oracle"]
    assert tdo["model_error"]["score"] == tdo["score"][0] and tdo["model_error"]["scale"] == 0.7
    assert ia["model_error"]["score"] != pytest.approx(ia["score"][0], rel=1e-3)
    assert oracle["rms"][0][-1] == 0.0
    n, k0 = tr.n_written, openloop.first_row(tr, skip)
    at_t = r.highest_derivative(tr.x[k0 + 1:n], tr.u[k0:n - 1], scara.true_params)
    gap = np.sqrt(np.mean((tr.d_true[k0 + 1:n] - at_t) ** 2))
    assert gap > 0 and oracle["rms_dn_at_t"][0] == pytest.approx(gap, rel=1e-12)
    doc = {"open_loop": {"scara": {lb: {"eva-step": v} for lb, v in out.items()}}}
    rows = {x["label"]: x for x in document.given(doc)["scara"]}
    assert not rows["tdo"]["uses_model"] and rows["tdo-ia"]["uses_model"]
    assert document._closer(rows["oracle"]["dn_lag"], rows["oracle"]["dn_t"]) == "t − L"


def test_score_is_the_mean_log_of_normalised_errors():
    R = np.array([[1.0, 10.0], [2.0, 0.0]])  # output 2's y'' is 0: left out
    E = np.array([[[0.1, 1.0], [0.2, 5.0]], [[0.1, np.nan], [0.2, 1.0]]])
    s = openloop.score(E, R)
    assert s[0] == pytest.approx(np.log(0.1))  # every kept term is a 10 % error
    assert s[1] == np.inf


# --- estimators from the registry -------------------------------------------------------

@pytest.fixture
def fake_kind(monkeypatch):
    """A kind registered for one test only: a per-output parameter as its tune key."""
    k = registry.Kind("observer", "fake-bw", "test only",
                      (Param("bandwidth", "rad/s", type="numbers", length="q", default=[50.0, 50.0],
                             lo=0, lo_open=True), Param("order", "", type="integer", default=2)),
                      lambda params, ctx: None, tune=registry.Tune("bandwidth", 10, 1000))
    registry.kinds("observer")
    monkeypatch.setitem(registry.OBSERVERS, k.name, k)
    return k


def test_every_kind_with_tune_joins_and_a_tune_key_sets_a_parameter(fake_kind, scara):
    ests = {e.label: e for e in estimators.estimators()}
    assert ests["fake-bw.tuned"].mode == "tuned" and "oracle" not in ests
    assert {"tdo.shipped", "tdo.tuned", "tdo-ia.tuned", "numdiff"} <= set(ests)
    res = estimators.resolve(ests["fake-bw.shipped"], [], scara.where)
    assert res.entry is None and "no shipped scenario" in res.skipped
    tuned = estimators.resolve(ests["fake-bw.tuned"], [], scara.where)
    assert tuned.entry["bandwidth"] == [pytest.approx(100.0)] * 2  # the range's middle
    base = tuned.base
    assert registry.with_tune_value(base, 123.0, scara.where)["bandwidth"] == [123.0, 123.0]
    fake_kind.tune = registry.Tune("order", 1, 5, integer=True)
    assert registry.with_tune_value(base, 2.6, scara.where)["order"] == 3
    fake_kind.tune = registry.Tune("nosuch", 1, 5)
    with pytest.raises(ValueError, match="neither a parameter nor a derived axis"):
        registry.with_tune_value(base, 2.0, scara.where)


def test_the_tdo_tunes_its_pole_scale_and_scale_1_is_the_shipped_gains(scara):
    kind = registry.kinds("observer")["tdo"]
    assert registry.tune_key(kind) == "observer.pole_scale"
    entry = next(v.observer.entry for v in scara.base.variants if v.observer.kind == "tdo")
    res = estimators.Resolved(estimators.Estimator("tdo.tuned", "tdo", "tuned"), entry,
                              base=entry)
    f = accuracy.criterion(scara, res, (0,), 0.02, notes := [])
    conds = [openloop.shipped(scara.base, 0)]
    shipped = accuracy.calibration_scores(scara, "tdo", [estimators.params_of(entry,
                                                                               scara.where)],
                                          conds, 0.02, notes)
    s1, s2 = f(np.array([1.0, 2.0]))
    # s1 - shipped: 6.7e-16 (Haswell), 5.6e-16 (Sandybridge) on a score of 0.25; ×1000
    # (was abs=1e-6)
    assert s1 == pytest.approx(shipped[0], abs=1e-12) and s2 != pytest.approx(s1)
    assert not notes


# --- the tables follow the runs ---------------------------------------------------------

def _rows(md: str, label: str, section: str) -> list[str]:
    part = md.split(section, 1)[1].split("\n## ", 1)[0]
    return [ln for ln in part.splitlines() if f"| {label} |" in ln]


def test_tables_are_computed_from_the_runs(tiny_doc, scara, monkeypatch):
    doc = tiny_doc
    t = doc["tuning"]["scara"]["tdo.tuned"]
    assert t["key"] == "observer.pole_scale" and t["value"] is not None
    md = document.markdown(doc)
    from tdo_mj.base import provenance

    assert doc["versions"] == provenance.fingerprint() and provenance.made_with() in md
    # the open-loop row of the tuned TDO is its entry's evaluation, computed here again
    entry = doc["robots"]["scara"]["estimators"]["tdo.tuned"]["entry"]
    again = accuracy.evaluate(scara, "tdo", entry, TINY.points(), TINY.evaluation_seeds,
                              TINY.skip(scara.base.duration), [])
    # the same computation in one process: equal to the bit under Haswell and Sandybridge
    # (the score itself moves 2.0e-15 between the two kernels); approx's default 1e-6 rel
    assert again["eva-step"]["score"] == pytest.approx(doc["open_loop"]["scara"]["tdo.tuned"]
                                                       ["eva-step"]["score"])
    # another tuning result: the tuned rows change, the others do not
    monkeypatch.setattr(tuning, "search", lambda f, lo, hi, *a, **k: {
        "value": 0.5, "score": float(f(np.array([0.5]))[0]), "tried": [[0.5, 0.0]],
        "edge": False})
    doc2 = protocol.run(replace(TINY, closed_loop=True))
    assert doc2["tuning"]["scara"]["tdo.tuned"]["value"] == 0.5
    md2 = document.markdown(doc2)
    for section in ("## Open-loop accuracy", "## Closed loop"):
        assert _rows(md, "tdo.tuned", section) != _rows(md2, "tdo.tuned", section), section
        for other in ("tdo.shipped", "numdiff", "oracle"):
            assert _rows(md, other, section) == _rows(md2, other, section), (section, other)
    assert _rows(md, "tdo.tuned", "## Tuning") != _rows(md2, "tdo.tuned", "## Tuning")


def test_the_folder_is_replaced_whole_and_a_failure_keeps_the_old_one(tiny_doc, tmp_path,
                                                                      monkeypatch):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "stale.txt").write_text("from an earlier run")
    real = importlib.util.find_spec  # no matplotlib: the figures are skipped, and said so
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    folder, _, note = document.write(out, json.loads(json.dumps(tiny_doc)))
    assert sorted(p.name for p in folder.iterdir()) == ["COMPARE.md", "compare.json"]
    assert note and "figures skipped" in note[0]
    monkeypatch.setattr(document, "markdown", lambda doc: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        document.write(out, json.loads(json.dumps(tiny_doc)))
    assert sorted(p.name for p in out.iterdir()) == ["COMPARE.md", "compare.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["cmp"]  # no partial folder left


# --- the command ------------------------------------------------------------------------

@pytest.mark.slow
def test_compare_runs_end_to_end(tmp_path):
    out = tmp_path / "cmp"
    proc = run_cli("compare", "--quick", "--duration-scale", str(SCALE), "--robots", "scara",
                   "--kinds", "tdo", "numdiff", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "compare.json").read_text())
    assert set(doc["robots"]["scara"]["estimators"]) == {"tdo.shipped", "tdo.tuned", "numdiff"}
    assert doc["config"]["resolutions"] == [2 ** 12, 2 ** 20]
    md = (out / "COMPARE.md").read_text()
    assert "## The protocol" in md and "## Closed loop" in md and "| tdo.tuned |" in md
    assert "## What each estimator was given" in md
    assert "tdo.tuned" in proc.stdout and f"wrote {out}/" in proc.stdout
    for f in doc["figures"]:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({f})" in md


@pytest.mark.parametrize("args, needle", [
    (["--kinds", "nosuch"], "--kinds: 'nosuch' is not an estimator kind"),
    (["--kinds", "oracle"], "--kinds: 'oracle' is not an estimator kind"),
    (["--duration-scale", "0"], "--duration-scale: must be in (0, 1]"),
    (["--robots", "nosuch"], "--robots: 'nosuch' is not a robot"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle, capsys, tmp_path):
    assert cli.main(["compare", "--out", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "x").exists()


def test_bad_flag_from_a_shell_is_one_line():
    assert_one_line_error(run_cli("compare", "--duration-scale", "x"), "--duration-scale")
