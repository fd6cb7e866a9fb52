"""``tdo-mj tune`` (docs/theory.md §13): the search lowers the worst spectral radius, the
tuned file reproduces it under ``analyze``, and its loops run."""

import json
import math

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.analysis import linearise as analysis
from tdo_mj.apps import service
from tdo_mj.apps import tune as T
from tdo_mj.core import runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.observers import design

FLEXJOINT = ROOT / "scenarios" / "flexjoint-iolc.yaml"
STEP = 0.5  # rad: the flexjoint scenario's step (1.5708 → 2.0708)


@pytest.fixture(scope="module")
def tuned_tdo(tmp_path_factory):
    """The flexjoint's ``tdo`` variant tuned over model scales 0.7, 1, 1.3 (0.6 s run)."""
    d = tmp_path_factory.mktemp("tune")
    sc = short_scenario(FLEXJOINT, d, duration=0.6)
    out = d / "tuned.yaml"
    res = service.tune(sc, "tdo", budget=90, model_scales=(0.7, 1.0, 1.3), verify=2, out=out)
    return res, out


@pytest.mark.slow
def test_tune_lowers_the_worst_radius(tuned_tdo):
    res, _ = tuned_tdo
    base, best = res["baseline"], res["best"][0]
    assert base.complete and best.complete
    # the baseline is the shipped loop: its nominal radius is analyze's (1.0024 at 1 kHz)
    # 1.0024205 − 1.00242 = 4.7e-7 (the printed digits); the radius moves 2.0e-13 between
    # OpenBLAS Haswell and Sandybridge (analysis.analyze, measured): 2e-5 is the print's
    assert base.radii[("target", 1.0)] == pytest.approx(1.00242, abs=2e-5)
    assert best.worst < base.worst
    assert all(c.values and c.complete for c in res["best"])  # the baseline is no candidate
    # the worst is a max over every (pose, scale): 5 poses × 3 scales
    assert len(best.radii) == 15 and best.worst == max(best.radii.values())
    assert res["stats"]["linearisations"] <= 90


def test_tuned_file_reproduces_the_radius(tuned_tdo):
    res, out = tuned_tdo
    c = res["best"][res["chosen"]]
    got = {r.point: r.radius for r in service.analyze(out)[1] if r.variant == "tdo"}
    for point in ("start", "target"):
        # file round trip vs the search's own number: equal to the bit under OpenBLAS
        # Sandybridge (measured); the shipped loop's radii move ≤ 4e-13 between Haswell and
        # Sandybridge, so rel 1e-9 is ×2500 that
        assert got[point] == pytest.approx(c.radii[(point, 1.0)], rel=1e-9)


def test_tuned_file_loads_and_runs(tuned_tdo, tmp_path):
    _, out = tuned_tdo
    text = out.read_text()
    assert text.startswith("# variant tdo, by `tdo-mj tune ")
    sc, lins = service.analyze(out)
    got = {r.point: r.radius for r in lins if r.variant == "tdo"}
    # computed, not copied: other tracking poles in the file, another radius
    d = yaml.safe_load(text)
    d["controller"]["poles"] = [2 * p for p in d["controller"]["poles"]]
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump(d))
    r2 = {r.point: r.radius for r in service.analyze(other)[1] if r.variant == "tdo"}
    assert abs(r2["target"] - got["target"]) > 1e-6
    # the tuned loop runs the scenario's own sensor for its whole duration; a loop that
    # tracks keeps the error's RMS below the step it is asked to make
    v = next(v for v in sc.variants if v.name == "tdo")
    tr = runner.run_variant(sc, v)
    assert tr.status == "complete"
    e = tr.y_true[: tr.n_written, 0] - tr.y_d[: tr.n_written, 0, 0]
    assert math.sqrt(np.mean(e ** 2)) < STEP


@pytest.fixture(scope="module")
def tuned_eso(tmp_path_factory):
    """The flexjoint's ESO tuned at the nominal model for regulation at the start pose."""
    d = tmp_path_factory.mktemp("tune-eso")
    sc0 = scenario.load(FLEXJOINT)
    x0 = runner.initial_state(sc0, runner.make_plant(sc0)[1])
    sc = short_scenario(FLEXJOINT, d, duration=0.5, **{"reference.target": [float(x0[0])]})
    out = d / "tuned-eso.yaml"
    res = service.tune(sc, "eso", budget=40, model_scales=(1.0,), verify=1, out=out)
    return res, out, x0


@pytest.mark.parametrize("backend", ["mujoco", "analytic"])
def test_stable_tune_regulates_a_perturbed_start(tuned_eso, backend, tmp_path):
    """A loop tune finds stable (ρ < 1, the ESO at the nominal model) returns from a
    perturbed start to its rest on either plant: regulation at the start pose, 0.02 rad
    off (linear range)."""
    res, out, x0 = tuned_eso
    y0 = float(x0[0])
    best = res["best"][res["chosen"]]
    assert best.worst < 1.0
    d = yaml.safe_load(out.read_text())
    d["initial_state"] = (x0 + np.array([0.02, 0.0, 0.02, 0.0])).tolist()
    d["plant"]["backend"] = backend
    d["plant"]["model"] = str(out.parent / d["plant"]["model"]) if not \
        d["plant"]["model"].startswith("/") else d["plant"]["model"]
    d["variants"] = [v for v in d["variants"] if v["name"] == "eso"]
    p = tmp_path / "perturbed.yaml"
    p.write_text(yaml.safe_dump(d))
    sp = scenario.load(p)
    tr = runner.run_variant(sp, sp.variants[0])
    assert tr.status == "complete"
    n = tr.n_written
    e = np.abs(tr.y_true[:n, 0] - y0)
    # ρ^ticks bounds the linear decay; a resolver quantum (2π/4096) is the floor
    q = 2 * np.pi / 4096
    assert e[:20].max() > 0.5 * 0.02  # it did start off
    assert e[-50:].max() < 0.5 * 0.02 + 2 * q
    assert np.isfinite(tr.x[:n]).all()


def test_json_and_cli(tmp_path):
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.2)
    out = tmp_path / "t.yaml"
    proc = run_cli("tune", str(sc), "--variant", "eso", "--budget", "25", "--model-scales",
                   "1", "--verify", "1", "--json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["variant"] == "eso" and doc["written"] == str(out)
    assert doc["stats"]["linearisations"] <= 25
    assert doc["candidates"][0]["worst_radius"] <= doc["baseline"]["worst_radius"]
    sims = [s for c in [doc["baseline"], *doc["candidates"]] for s in c["simulation"]]
    done = [s for s in sims if s["status"] == "complete"]
    assert done  # the settled torque: one number per input, ≤ the peak
    for s in done:
        assert len(s["u_end"]) == 1 and 0 < s["u_end"][0] <= s["u_peak"][0]
    assert scenario.load(out).name == "t"  # the written file's own (its runs: logs/t/)


def test_no_pose_selected_is_one_line(tmp_path):
    """--poses path on a reference that does not move leaves no pose: refused at once."""
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.2,
                        **{"reference.target": [float(np.pi / 2)]})
    assert_one_line_error(run_cli("tune", str(sc), "--poses", "path"), "no such pose")
    (tmp_path / "d.yaml").mkdir()
    assert_one_line_error(run_cli("tune", str(sc), "--out", str(tmp_path / "d.yaml")),
                          "is a folder")


def test_many_variants_are_checked_before_any_search(tmp_path):
    """A bad later name, or a later variant with nothing to tune, fails at once (one line),
    naming the variant — not after the first variant's whole search."""
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.2)
    for names, needle in ((["tdo", "nope"], "not a variant"),
                          (["tdo", "oracle"], "first variant")):
        proc = run_cli("tune", str(sc), "--variant", *names, "--budget", "20")
        assert_one_line_error(proc, needle)
        assert "tune 1/2" not in proc.stderr  # no search was started


@pytest.mark.parametrize("args,needle", [
    (["--variant", "nope"], "not a variant"),
    (["--variant", "oracle", "--keep-poles"], "nothing to tune"),
    (["--variant", "tdo", "tdo"], "each variant once"),
    (["--poses", "middle"], "--poses"),
    (["--model-scales", "0"], "--model-scales"),
    (["--out", "x.txt"], ".yaml"),
    # a budget below one complete candidate (5 poses × 3 scales): nothing to write
    (["--variant", "tdo", "--budget", "1", "--verify", "1", "--out", "t.yaml"],
     "no candidate was evaluated completely"),
])
def test_bad_input_is_one_line(args, needle, tmp_path):
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.2)
    assert_one_line_error(run_cli("tune", str(sc), *args), needle)


def test_candidates_apply_each_axis(tmp_path):
    """The TDO's pole family: the ratio and the slowest pole set the poles −ω rʲ, the pick
    chooses the design's solution, the gains are the design's; an inadmissible set (no
    solution, or |p| L beyond the forward-Euler limit) scores +inf."""
    st = T.setup(short_scenario(FLEXJOINT, tmp_path, duration=0.2), "tdo", (1.0,), 30)
    assert list(st.axes)[:3] == [T.OBS_RATIO, T.OBS_BASE, T.OBS_PICK]
    a = T.candidate(st, {T.OBS_RATIO: 2.0, T.OBS_BASE: 20.0, T.OBS_PICK: 0})
    b = T.candidate(st, {T.OBS_RATIO: 2.0, T.OBS_BASE: 20.0, T.OBS_PICK: 1})
    assert a.obs["gains"] == {"poles": [[-20.0, -40.0, -80.0, -160.0, -320.0]], "pick": 0}
    pa = registry.parse_params(registry.kinds("observer")["tdo"], {"gains": a.obs["gains"]},
                               "observer", st.where)["gains"]
    pb = registry.parse_params(registry.kinds("observer")["tdo"], {"gains": b.obs["gains"]},
                               "observer", st.where)["gains"]
    assert pa["alpha"] != pb["alpha"]  # two solutions of one pole set: two α
    for g in (pa, pb):  # each recovers the asked poles
        got = np.sort(np.real(design.error_poles(np.array(g["K"][0]), g["alpha"][0], st.where.L)))
        assert got == pytest.approx([-320, -160, -80, -40, -20], rel=1e-6)
    for bad in ({T.OBS_RATIO: 1.5, T.OBS_BASE: 20.0, T.OBS_PICK: 0},  # no real root c > 0
                {T.OBS_RATIO: 4.0, T.OBS_BASE: 20.0, T.OBS_PICK: 0},  # 5120 rad/s: |p|L > 2
                {T.OBS_RATIO: 2.0, T.OBS_BASE: 20.0, T.OBS_PICK: 3}):  # only 2 solutions
        c = T.candidate(st, bad)
        assert c.obs is None and c.worst == math.inf, bad
    # the score is LoopMap's: one candidate at the target, computed independently
    T.evaluate(st, a, [(len(st.poses) - 1, 1.0)], math.inf, T.Budget(5))
    one = T.scenario_of(st, a, 1.0)  # built from the candidate's own entry
    lm = analysis.LoopMap(one, one.variants[0])
    assert a.radii[("target", 1.0)] == pytest.approx(
        lm.linearise(st.poses[-1][1], "target").radius, rel=1e-12)


ARM = ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml"


@pytest.mark.slow
def test_arm_at_its_start_tuned_below_one(tmp_path):
    """The paper's arm under IOLTDC at its start point (x2 = π/2, where link 1's spring mode
    is fastest), nominal model: the printed gains' loop has radius 1.0054; tune finds the
    input-aware TDO's gains and tracking poles with radius < 1, and the tuned scenario's run
    (printed x(0), its resolver, 3 s) completes and tracks at least as well as the paper's
    benchmark, the true-state loop with the shipped poles (per link RMS ≤ the shipped
    oracle's: claim 3 asks the TDO loop to follow the desired response as that one does).
    The tuned file's own true-state loop, with the faster poles, does far better still
    (5.5e-5 rad): the margin at the start is small (1 − ρ ≈ 2e-4), docs/theory.md §13."""
    out = tmp_path / "tuned.yaml"
    res = service.tune(ARM, "tdo-ia", model_scales=(1.0,), verify=1, out=out,
                       poses=("start",))
    base, best = res["baseline"], res["best"][0]
    # 1.0053963 − 1.00540 = 3.7e-6 (the printed digits); this radius moves 1.0e-8 between
    # OpenBLAS Haswell and Sandybridge (measured): 5e-5 is the print's, ×5000 the kernels'
    assert base.radii[("start", 1.0)] == pytest.approx(1.00540, abs=5e-5)
    assert best.worst < 1.0 < base.worst
    sc = scenario.load(out)
    tuned = runner.run_variant(sc, next(v for v in sc.variants if v.name == "tdo-ia"))
    s0 = scenario.load(ARM)
    bench = runner.run_variant(s0, next(v for v in s0.variants if v.name == "oracle"))
    assert tuned.status == "complete" and bench.status == "complete"
    for o in range(2):
        rms = [math.sqrt(np.mean((tr.y_true[:, o] - tr.y_d[:, o, 0]) ** 2))
               for tr in (tuned, bench)]
        assert rms[0] <= rms[1], (o, rms)


def test_many_variants_share_the_poles(tmp_path):
    """--variant A B: A is tuned with the tracking poles, B with A's poles kept; the file
    holds both observers and one controller, with a comment block each."""
    sc = short_scenario(FLEXJOINT, tmp_path, duration=0.3)
    out = tmp_path / "both.yaml"
    doc = service.tune_many(sc, ["eso", "hgo"], budget=30, model_scales=(1.0,), verify=1,
                            out=out)
    r_eso, r_hgo = doc["results"]
    assert T.CTL_SCALE in r_eso["setup"].axes and T.CTL_SCALE not in r_hgo["setup"].axes
    c = T.chosen(r_eso)
    assert c is not None, "the ESO's tune found nothing better than the shipped entry"
    assert r_hgo["setup"].sc.controller.params["poles"] == pytest.approx(c.ctl["poles"])
    text = out.read_text()
    assert text.count("# variant ") == 2 and "`tdo-mj tune " in text
    d = yaml.safe_load(text)
    assert d["controller"]["poles"] == pytest.approx(c.ctl["poles"])
    got = {v["name"]: v["observer"] for v in d["variants"]}
    assert got["eso"] == T.plain(c.obs)
    h = T.chosen(r_hgo)
    assert got["hgo"] == (T.plain(h.obs) if h is not None else
                          {"kind": "hgo", "epsilon": 0.001})
