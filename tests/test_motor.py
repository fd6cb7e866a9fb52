"""The robot as built (docs/theory.md §17): hardware profiles, torque in every result and the
verdict whether a loop works — each check one that the wrong code would fail."""

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from tdo_mj.apps import service
from tdo_mj.base.errors import UserError
from tdo_mj.core import metrics, scenario
from tdo_mj.parts.robots import ROBOTS
from tests.conftest import (
    ROOT,
    assert_one_line_error,
    run_cli,
    same_numerics_as_shipped,
    same_verdict,
    short_scenario,
)

SCEN = ROOT / "scenarios"


def _doc(name: str) -> dict:
    return yaml.load((SCEN / name).read_text(), Loader=scenario.YamlLoader)


def test_profile_sets_the_motor_and_the_sensor():
    d = scenario.edited(_doc("flexarm-ioltdc-paper.yaml"), hardware="motor")
    sc = scenario.parse(d, base=SCEN)
    assert sc.hardware == "motor" and sc.name == "flexarm-ioltdc-paper-motor"
    assert sc.control.torque_limit == [500.0, 500.0]  # the MJCF's tdo_mj.u_max
    r = sc.sensor.resolver
    assert (r.counts_per_rev, r.side, r.gear) == (4096, "joint", [1.0, 1.0])
    np.testing.assert_allclose(sc.sensor.noise_std, 2 * np.pi / 4096 / np.sqrt(12), rtol=1e-15)
    sc = scenario.parse(scenario.edited(_doc("scara-tdc-paper.yaml"), "motor", "rest"),
                        base=SCEN)
    assert sc.control.torque_limit == [3.0, 2.0] and sc.sensor.resolver.side == "motor"
    assert sc.name == "scara-tdc-paper-motor-from-rest"
    np.testing.assert_allclose(sc.sensor.noise_std,
                               2 * np.pi / (4096 * np.array([100, 80])) / np.sqrt(12))


def test_every_robot_has_a_motor_profile_within_its_mjcf():
    for r in ROBOTS.values():
        hw = {h.name: h for h in r.hardware}
        assert "motor" in hw, r.name
        assert len(hw["motor"].gear) == r.q and hw["motor"].noise_std()[0] > 0


@pytest.mark.parametrize("key,value", [("sensor.resolver", {"counts_per_rev": 100}),
                                       ("sensor.noise_std", [0.0, 0.0]),
                                       ("control.torque_limit", [1.0, 1.0])])
def test_profile_and_its_own_key_is_refused(key, value):
    d = scenario.edited(_doc("flexarm-iolc-paper.yaml"), "motor")
    sec, k = key.split(".")
    d.setdefault(sec, {})[k] = value
    with pytest.raises(UserError, match=rf"^{key}: hardware: motor sets it"):
        scenario.parse(d, base=SCEN)


def test_unknown_profile_is_one_line(tmp_path):
    f = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.01)
    proc = run_cli("run", str(f), "--hardware", "servo", "--out", str(tmp_path / "o"))
    assert_one_line_error(proc, "hardware:", "motor", "servo")
    assert not (tmp_path / "o").exists()


def _trace_like(u: np.ndarray, e: np.ndarray, step: float = 0.5, limit=None):
    tq = metrics.torque(u, limit, [1.0] * u.shape[1])
    m = {"torque": tq}
    return m, metrics._worst_errors(e), step


def test_torque_figures_against_their_definitions():
    rng = np.random.default_rng(1)
    n = 40000
    u = np.column_stack([np.full(n, 2.0), 0.3 * rng.standard_normal(n)])
    u[: n // 2, 0] = 5.0  # at the limit over the first half only
    tq = metrics.torque(np.clip(u, -5.0, 5.0), [5.0, 5.0], None)
    assert tq["saturated"][0] == 0.5 and tq["saturated_settled"] == [0.0, 0.0]
    assert tq["peak"][0] == 5.0 and tq["settled"][0] == 2.0
    assert tq["chatter"][0] == 0.0
    # a white torque noise of σ has chatter σ (10 000 settled ticks: ±1 % at 3 sigma)
    assert abs(tq["chatter"][1] / 0.3 - 1) < 0.01
    assert tq["scale"] == [5.0, 5.0]


def test_verdict_words_follow_the_criteria():
    n = 4000
    e = np.zeros((n, 2))
    e[:, 0] = 0.079  # worst RMS 0.079 < 0.16 × 0.5, but settled 0.079 > 2 % of 0.5
    m, err, step = _trace_like(np.ones((n, 2)) * 0.1, e)
    w = metrics.judge(m, "complete", err, step)
    assert w["problems"] == ["does not track"]
    e[3 * n // 4:, 0] = 0.009  # settled within 2 %: tracks
    m, err, step = _trace_like(np.ones((n, 2)) * 0.1, e)
    assert metrics.judge(m, "complete", err, step)["works"]
    e[: 3 * n // 4, 0] = 0.2  # whole-run RMS 0.17 > 0.08: only a true-state run so bad saves it
    m, err, step = _trace_like(np.ones((n, 2)) * 0.1, e)
    assert metrics.judge(m, "complete", err, step)["problems"] == ["does not track"]
    assert metrics.judge(m, "complete", err, step, true_rms=0.15)["works"]
    u = np.ones((n, 2)) * 0.1
    u[-1, 1] = 2.0  # one tick at the limit in the settled window
    m, err, step = _trace_like(np.clip(u, -2, 2), e, limit=[2.0, 2.0])
    assert "saturates" in metrics.judge(m, "complete", err, step, true_rms=0.15)["problems"]
    u = np.ones((n, 2)) * 3.0  # no clamp: 3 N m settled over a 1 N m motor
    m, err, step = _trace_like(u, e)
    assert metrics.judge(m, "complete", err, step, 0.15)["problems"] == ["over the motor"]
    u = 0.5 + 0.1 * np.random.default_rng(0).standard_normal((n, 2))  # chatter 10 % of 1
    m, err, step = _trace_like(u, e)
    assert metrics.judge(m, "complete", err, step, 0.15)["problems"] == ["chatters"]
    assert metrics.judge(m, "diverged", err, step)["problems"] == ["diverged"]


def test_scara_on_its_motor(tmp_path):
    """The SCARA's Fig. 6 case on the motor profile (1 s): true states and the input-aware
    TDO work; the paper-form TDO saturates. The Rerun file draws each input's ±limit."""
    f = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 2.0)
    sc, _, doc = service.run_scenario(f, tmp_path / "o", progress=False, mcap=False,
                                      hardware="motor")
    v = doc["variants"]
    assert v["oracle"]["works"]["works"] and v["tdo-ia"]["works"]["works"], json.dumps(v)
    assert "saturates" in v["tdo"]["works"]["problems"]
    assert v["tdo"]["torque"]["limit"] == [3.0, 2.0]
    assert max(v["tdo"]["torque"]["peak"]) <= 3.0
    on_disk = json.loads(Path(tmp_path / "o" / sc.name / "metrics.json").read_text())
    assert on_disk["hardware"] == "motor"
    assert on_disk["variants"]["tdo"]["works"]["problems"] == v["tdo"]["works"]["problems"]
    import rerun.chunk as rc

    reader = rc.RrdReader(tmp_path / "o" / sc.name / f"{sc.name}.rrd")
    lims = {}
    for ch in reader.stream(store=reader.recordings()[0]).to_chunks():
        if ch.entity_path.startswith("/limits/") and not ch.is_static:
            col = ch.to_record_batch().column("Scalars:scalars")
            lims.setdefault(ch.entity_path, set()).update(
                col.flatten().to_numpy(zero_copy_only=False).tolist())
    assert lims == {"/limits/motor1": {3.0, -3.0}, "/limits/motor2": {2.0, -2.0}}


def test_compare_counts_loops_that_work_not_runs_that_complete():
    """A run that completes without tracking is not counted (it was, as "closed loop 1/1")."""
    from tdo_mj.apps.compare import document

    ests = {"numdiff": {"entry": {"kind": "numdiff"}}}
    doc = {"robots": {"scara": {"estimators": ests}},
           "open_loop": {"scara": {"numdiff": {"step": {"score": [-1.0]}}}},
           "tuning": {"scara": {}},
           "closed_loop": {c: {"robot": "scara", "variants": {"numdiff": {
               "status": "complete", "works": w, "problems": [] if w else ["does not track"]}}}
               for c, w in (("a", False), ("b", True))}}
    assert document.summary(doc)["scara"][0]["works"] == 1
    del doc["closed_loop"]["b"]["variants"]["numdiff"]["works"]  # written before verdicts
    assert document.summary(doc)["scara"][0]["works"] is None


def test_readme_says_what_motor_json_measured():
    """The README's "on the motor" block is the rendering of docs/reproduction/motor.json."""
    from tdo_mj.apps.reproduce import motor

    doc = json.loads((ROOT / "docs" / "reproduction" / "motor.json").read_text())
    text = (ROOT / "README.md").read_text()
    assert motor.rendered_readme(text, doc) == text, "run: python -m tdo_mj.apps.reproduce.motor"
    assert (ROOT / "docs" / "reproduction" / "MOTOR.md").read_text() == motor.markdown(doc)


def test_motor_json_holds_when_a_case_is_run_again():
    """One case of motor.json rerun here: the same verdicts, the figures within 1e-6
    (measured with OPENBLAS_CORETYPE=Sandybridge against the Haswell file: the worst RMS
    moved by at most 1.3e-12 relative on this case, 3.8e-10 on the arm's IOLC from rest)."""
    from tdo_mj.apps.reproduce import motor

    doc = json.loads((ROOT / "docs" / "reproduction" / "motor.json").read_text())
    want = next(c for c in doc["cases"]
                if c["file"] == "scara-tdc-paper.yaml" and c["start"] == "rest")
    got = motor.run_case(SCEN / "scara-tdc-paper.yaml", "rest")
    for a, b in zip(got["variants"], want["variants"], strict=True):
        assert (a["variant"], a["works"], a["problems"]) == \
            (b["variant"], b["works"], b["problems"])
        if a["works"]:
            assert a["worst_rms"] == pytest.approx(b["worst_rms"], rel=1e-6)


def _motor_row(doc: dict, file: str, variant: str) -> dict:
    case = next(c for c in doc["cases"] if c["file"] == file and c["start"] == "rest")
    return next(r for r in case["variants"] if r["variant"] == variant)


def test_readme_motor_ekf_sentence_is_what_motor_json_certified():
    """Issue [motor]'s Show: on the motor files the EKF works and its loop is certified
    stable — the README's sentence against motor.json's runs and `analyze` verdicts."""
    doc = json.loads((ROOT / "docs" / "reproduction" / "motor.json").read_text())
    text = " ".join((ROOT / "README.md").read_text().split())
    a, b = re.search(r"enclose the radius within 1e-6 of ([0-9.]+) and ([0-9.]+)", text).groups()
    iolc = _motor_row(doc, "flexarm-iolc-paper-motor.yaml", "ekf")
    ioltdc = _motor_row(doc, "flexarm-ioltdc-paper-motor.yaml", "ekf")
    assert iolc["works"] and ioltdc["works"]
    for point, stated in (("start", a), ("target", b)):
        c = iolc["certified"][point]
        assert c["verdict"] == "stable" and c["upper"] < 1
        assert c["upper"] - c["lower"] <= 2e-6 and _same(stated, c["radius"])
    assert ioltdc["certified"]["target"]["verdict"] == "stable"
    start = ioltdc["certified"]["start"]
    assert start["verdict"] == "undecided"
    assert _same(re.search(r"IOLTDC start its radius is ([0-9.]+)", text).group(1),
                 start["radius"])
    assert "the true-state loop there is certified unstable" in text
    oracle = _motor_row(doc, "flexarm-ioltdc-paper-motor.yaml", "oracle")["certified"]
    assert oracle["start"]["verdict"] == "unstable" and oracle["start"]["lower"] > 1
    eso = _motor_row(doc, "flexarm-iolc-paper-motor.yaml", "eso-ia")
    assert eso["certified"]["target"]["verdict"] == "stable" and "saturates" in eso["problems"]


def test_a_motor_file_certified_again_gives_motor_json_verdicts():
    """The certified column recomputed for the IOLC motor file's EKF: the same verdicts, the
    radius inside motor.json's enclosure widened by the new one's (both enclose the true
    radius)."""
    from tdo_mj.analysis import linearise as analysis

    doc = json.loads((ROOT / "docs" / "reproduction" / "motor.json").read_text())
    want = _motor_row(doc, "flexarm-iolc-paper-motor.yaml", "ekf")["certified"]
    sc = scenario.load(SCEN / "flexarm-iolc-paper-motor.yaml")
    one = dataclasses.replace(sc, variants=[v for v in sc.variants if v.name == "ekf"])
    same = same_numerics_as_shipped()  # elsewhere: decided ↔ undecided (measured: the
    # start is undecided under OPENBLAS_CORETYPE=Nehalem, the target stable on 3 kernels)
    for lin in analysis.analyze(one):
        w, c = want[lin.point], lin.certificate
        assert same_verdict(lin.verdict, w["verdict"], same), (lin.point, lin.verdict)
        if np.isfinite(c.radius_upper):
            assert w["lower"] - (c.radius_upper - c.radius_lower) <= lin.radius
            assert lin.radius <= w["upper"] + (c.radius_upper - c.radius_lower)


# --- the README's statements about runs, tested against the golden runs' metrics ----------

CASES = {"arm IOLC (Fig. 2)": "flexarm-iolc-paper",
         "arm IOLC, 30 % model error (Fig. 3)": "flexarm-iolc-error30",
         "arm IOLTDC (Fig. 4)": "flexarm-ioltdc-paper",
         "arm IOLTDC, 30 % model error (Fig. 5)": "flexarm-ioltdc-error30",
         "SCARA TDC, 60° steps (Fig. 6)": "scara-tdc-paper"}
COLUMNS = ("oracle", "tdo", "tdo-ia", "numdiff")


def _golden(case: str) -> dict:
    return json.loads((ROOT / "tests" / "golden" / case / "metrics.json").read_text())["variants"]


def _same(stated: str, value: float) -> bool:
    """out: whether ``value`` rounds to the number as stated (its decimals)."""
    dec = len(stated.split(".")[1]) if "." in stated else 0
    return round(value, dec) == float(stated)


def test_readme_run_table_is_what_the_golden_runs_measured():
    import re

    text = (ROOT / "README.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 5 and (cells[0] in CASES or cells[0].startswith("single flexible joint")):
            rows[CASES.get(cells[0], "flexjoint-iolc")] = cells[1:5]
    assert len(rows) == 6
    for case, cells in rows.items():
        g = _golden(case)
        for v, cell in zip(COLUMNS, cells, strict=True):
            m = re.match(r"diverges \(([\d.]+) s\)", cell)
            if m:
                assert g[v]["diverged_at"] is not None and _same(m.group(1), g[v][
                    "diverged_at"]), (case, v, cell, g[v]["diverged_at"])
            else:
                assert g[v]["diverged_at"] is None, (case, v, cell)
            m = re.search(r"link 1 RMS ([\d.]+) rad", cell)
            if m:
                assert _same(m.group(1), g[v]["tracking"]["link1"]["rms"]), (case, v, cell)


def test_readme_flexjoint_figures_are_the_golden_runs():
    import re

    text = " ".join((ROOT / "README.md").read_text().split())
    para = text.split("Link tracking RMS: ")[1].split(". These hold")[0]
    names = {"true states": "oracle", "extended Kalman filter": "ekf",
             "input-aware extended state observer": "eso-ia", "Kalman filter": "kalman",
             "robust exact differentiator": "red", "algebraic differentiator": "algebraic",
             "extended state observer": "eso", "high-gain observer": "hgo",
             "numerical differentiation": "numdiff", "the TDO with designed gains": "tdo"}
    g = _golden("flexjoint-iolc")
    seen = set()
    for part in para.split("; "):
        name = next(n for n in sorted(names, key=len, reverse=True) if part.startswith(n))
        stated = re.findall(r"(\d+\.\d+)", re.sub(r"\(.*?\)", "", part))[0]
        v = names[name]
        assert _same(stated, g[v]["tracking"]["link"]["rms"]), (part, g[v]["tracking"])
        seen.add(v)
    assert len(seen) == 10


def test_readme_compare_sentence_is_what_compare_json_counts():
    """"of the four arm cases the EKF works in two, the next three … none": from compare.json."""
    from tdo_mj.apps.compare import document

    doc = json.loads((ROOT / "docs" / "reproduction" / "compare" / "compare.json").read_text())
    S = {x["label"]: x for x in document.summary(doc)["flexarm"]}
    text = " ".join((ROOT / "README.md").read_text().split())
    assert "of the four arm cases the EKF works (docs/theory.md §17) in two" in text
    assert (S["ekf.tuned"]["works"], S["ekf.tuned"]["cases"]) == (2, 4)
    ranked = sorted((x for x in S.values() if x["score"] is not None), key=lambda x: x["score"])
    assert [x["label"] for x in ranked[1:4]] == ["kalman.tuned", "algebraic.tuned", "eso.tuned"]
    assert all(x["works"] == 0 for x in ranked[1:4])
