"""[reproduction] The mechanisms, measured (issue 15 item 3): participation factors, the
stiffness study's plant, the mechanisms dict and the report section written from it."""

import copy
import hashlib
import json
import math

import numpy as np
import pytest
import yaml
from conftest import ROOT

from tdo_mj.analysis import linearise as analysis
from tdo_mj.apps.reproduce import mechanisms as M
from tdo_mj.apps.reproduce import mechanisms_doc as MD
from tdo_mj.base.errors import UserError
from tdo_mj.core import runner, scenario

# --- participation factors -------------------------------------------------------------------

R = np.array([[1.0, 2.0, 0.0, 0.5],
              [0.0, 1.0, 3.0, 0.0],
              [0.5, 0.0, 1.0, 1.0],
              [0.0, 0.2, 0.0, 1.0]])
LAMS = np.array([0.9, 0.5, -0.3, 0.2])


def test_participation_matches_the_known_eigenvectors_and_sums_to_one():
    """J = R Λ R⁻¹: the right eigenvectors are R's columns, the left ones R⁻¹'s rows, so
    p_k = |(R⁻¹)_ik R_ki| / Σ; and a change of units D J D⁻¹ leaves them as they are."""
    J = R @ np.diag(LAMS) @ np.linalg.inv(R)
    Li = np.linalg.inv(R)
    for i, lam in enumerate(LAMS):
        want = np.abs(Li[i] * R[:, i])
        want /= want.sum()
        p = analysis.participation(J, lam)
        assert p.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(p, want, atol=1e-9)
        D = np.diag([1e-3, 10.0, 2.0, 1e4])
        np.testing.assert_allclose(analysis.participation(D @ J @ np.linalg.inv(D), lam), want,
                                   atol=1e-8)


def test_a_block_diagonal_matrix_gives_shares_one_and_zero():
    A = np.array([[0.5, 2.0], [0.0, 0.3]])
    B = np.array([[0.0, -0.8], [0.8, 0.0]])  # a rotation: ±0.8j, modulus 0.8
    J = np.block([[A, np.zeros((2, 2))], [np.zeros((2, 2)), B]])
    ms = analysis.modes(J, {"a": slice(0, 2), "b": slice(2, 4)}, count=3)
    # the conjugate pair is listed once (Im ≥ 0), then A's eigenvalues by modulus
    assert [complex(m.eigenvalue) for m in ms] == pytest.approx([0.8j, 0.5, 0.3])
    assert ms[0].shares == pytest.approx({"a": 0.0, "b": 1.0}, abs=1e-12)
    assert ms[1].shares == pytest.approx({"a": 1.0, "b": 0.0}, abs=1e-12)
    assert [m.block for m in ms] == ["b", "a", "a"]
    assert sum(ms[1].factors) == pytest.approx(1.0)


def test_a_linearisation_says_where_its_dominant_mode_lives():
    sc = scenario.load(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml")
    v = next(v for v in sc.variants if v.name == "tdo")
    lm = analysis.LoopMap(sc, v)
    lin = lm.linearise(np.array([0.5, 1.0708]), "target")
    m = lin.modes[0]
    assert abs(m.eigenvalue) == pytest.approx(lin.radius, rel=1e-12)
    assert sum(m.shares.values()) == pytest.approx(1.0)
    assert list(m.shares) == list(analysis.BLOCKS)
    assert lin.lives_in == (m.block, m.shares[m.block])
    b = lm.blocks()
    assert b["u(k-1)"].start == lm.nx + lm.no + lm.nc and lin.jacobian.shape[0] == \
        b["u(k-1)"].start + sc.robot.q
    assert json.loads(json.dumps(lin.as_json()))["modes"][0]["lives_in"] == m.block


# --- the stiffness study's plant ---------------------------------------------------------------

def test_the_stiffness_change_moves_the_fastest_mode_as_the_square_root_of_k():
    """k1 × s on the compiled model: the identified k1 follows, the plant's fastest
    oscillation (measured, one control period) moves as √s and matches ω = √(k1/M + k1/h3);
    nothing is written to the repository's model file."""
    asset = ROOT / "assets" / "flexarm.xml"
    digest = hashlib.sha256(asset.read_bytes()).hexdigest()
    sc = scenario.load(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml")
    w, k = {}, {}
    for s in (0.25, 1.0, 4.0):
        plant, p = M.stiff_plant(sc, s)
        y0 = sc.robot.outputs_of(runner.initial_state(sc, p))
        w[s] = M.plant_frequency(sc, plant, p, y0)
        k[s] = p.k1
        assert w[s] == pytest.approx(M.spring_omega(p, float(y0[1])), rel=5e-3)
    assert k[4.0] / k[1.0] == pytest.approx(4.0) and k[0.25] / k[1.0] == pytest.approx(0.25)
    assert w[4.0] / w[1.0] == pytest.approx(2.0, rel=1e-3)
    assert w[1.0] / w[0.25] == pytest.approx(2.0, rel=1e-3)
    assert 550 < w[1.0] < 650  # ≈ 597 rad/s at x2 = π/2
    assert hashlib.sha256(asset.read_bytes()).hexdigest() == digest


def test_the_stiffness_study_refuses_another_robot():
    sc = scenario.load(ROOT / "scenarios" / "scara-tdc-paper.yaml")
    with pytest.raises(UserError, match="MuJoCo flexarm"):
        M.stiff_plant(sc, 2.0)
    with pytest.raises(UserError, match="k1 scale"):
        M.stiff_plant(scenario.load(ROOT / "scenarios" / "flexarm-iolc-paper.yaml"), -1.0)


# --- the measurement, shortened ----------------------------------------------------------------

@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """The quick configuration, with a tuned file of one input-aware variant (its poles
    the geometric family's) in a temporary folder."""
    d = tmp_path_factory.mktemp("tuned")
    src = ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml"
    doc = scenario.read_yaml(src)[1]
    doc["plant"]["model"] = str(ROOT / "assets" / "flexarm.xml")
    doc["controller"]["poles"] = [-160.0] * 4
    poles = [-35.36 * 2.236**j for j in range(5)]
    doc["variants"] = [{"name": "tdo-ia", "observer": {"kind": "tdo-ia", "gains": {
        "poles": [poles, poles], "pick": 1}}}]
    (d / "flexarm-ioltdc-paper-tuned.yaml").write_text(yaml.safe_dump(doc))
    return M.measure(M.config(quick=True, tuned_dir=d))


@pytest.mark.slow
def test_the_quick_measurement_is_complete_and_json(quick):
    stem = "flexarm-ioltdc-paper"
    assert json.loads(json.dumps(quick, allow_nan=False)) == quick
    loops = quick["conditions"]["cases"][stem]["loops"]
    assert list(loops) == ["oracle", "tdo (printed)", "tdo-ia (tuned)"]
    assert loops["tdo-ia (tuned)"]["controller"]["poles"] == [-160.0] * 4
    rates = quick["rates"][stem]
    assert [r["rate_hz"] for r in rates["tdo (printed)"]] == [1000.0, 2000.0]
    # the printed design is unstable at 1 kHz (docs/theory.md §9.6), and the rate table is
    # the linearisation's own worst radius
    sc = scenario.load(ROOT / "scenarios" / f"{stem}.yaml")
    want = max(x.radius for x in analysis.analyze(sc) if x.variant == "tdo")
    r1 = rates["tdo (printed)"][0]
    # the same linearisation twice: equal to the bit under OpenBLAS Haswell and Sandybridge
    # alike, though the radius itself moves 1.5e-9 between the two kernels (measured)
    assert r1["worst"] == pytest.approx(want, rel=1e-12) and want > 1
    assert r1["rate_per_s"] == pytest.approx(1000 * math.log(want))
    st = quick["stiffness"][stem]
    assert [o["scale"] for o in st["omega"]] == [0.5, 1.0]
    assert st["omega"][1]["omega"] / st["omega"][0]["omega"] == pytest.approx(math.sqrt(2))
    assert set(st["loops"]) == set(loops)
    m = quick["modes"][stem]["tdo (printed)"]["start"]["modes"][0]
    assert sum(m["shares"].values()) == pytest.approx(1.0) and m["lives_in"] in analysis.BLOCKS
    ch = quick["chain"]
    assert ch["paper"]["evaluated"] == ch["input-aware"]["evaluated"] > 0
    assert ch["paper"]["best_radius"] > 1 > ch["input-aware"]["best_radius"]
    fam = quick["family"]["flexarm-iolc-paper"]
    assert fam["controller"] == "iolc" and fam["evaluated"] >= 1


def test_a_missing_tuned_file_is_named(tmp_path):
    lps, notes = M.loops("flexarm-ioltdc-paper", M.config(quick=True, tuned_dir=tmp_path))
    assert [lp.label for lp in lps] == ["oracle", "tdo (printed)"]
    assert notes["missing"].endswith("flexarm-ioltdc-paper-tuned.yaml")


def test_the_section_is_computed_from_the_numbers(quick):
    """A sentence flips when the number behind it does."""
    text = MD.section(quick)
    assert text.startswith("## Why the printed design fails, and what works")
    assert f"]({M.FIG_RATE})" in text and f"]({M.FIG_STIFF})" in text
    assert "`tdo (printed)`: ρ" in text and "ρ ≥ 1 at every rate" in text
    assert "no design of the grid stabilises it" in text

    m = copy.deepcopy(quick)
    for r in m["rates"]["flexarm-ioltdc-paper"]["tdo (printed)"]:
        r["worst"], r["rate_per_s"] = 0.99, -10.0
    line = next(x for x in MD.section(m).splitlines() if "`tdo (printed)`: ρ 0.99" in x)
    assert "ρ < 1 at every rate; certified" in line

    m = copy.deepcopy(quick)  # certified verdicts, not ρ < 1, say "stable"
    for r in m["rates"]["flexarm-ioltdc-paper"]["tdo (printed)"]:
        r["verdict"] = {"start": "stable", "target": "undecided"}
    line = next(x for x in MD.section(m).splitlines() if "`tdo (printed)`: ρ" in x)
    assert line.endswith("certified undecided at every rate.")
    m["rates"]["flexarm-ioltdc-paper"]["tdo (printed)"][0]["verdict"]["start"] = "unstable"
    line = next(x for x in MD.section(m).splitlines() if "`tdo (printed)`: ρ" in x)
    assert "certified: unstable at 1 kHz, undecided at 2 kHz" in line

    m = copy.deepcopy(quick)  # no rest point anywhere a radius is quoted: said, no crash
    st = m["stiffness"]["flexarm-ioltdc-paper"]["loops"]["oracle"][0]
    st.update(radius=None, verdict="no rest point", rate_per_s=None)
    m["modes"]["flexarm-ioltdc-paper"]["oracle"]["start"]["radius"] = None
    text = MD.section(m)
    assert "no rest point at k1 × 0.5" in text and "| — |" in text

    m = copy.deepcopy(quick)
    m["chain"]["paper"]["stable"] = 3
    assert "no design of the grid stabilises it" not in MD.section(m).split("paper TDO")[1]

    m = copy.deepcopy(quick)
    fam = m["family"]["flexarm-iolc-paper"]
    # the quick search leaves candidates unreached: the text must not call it exhaustive
    assert fam["stats"]["unevaluated"] > 0
    q = MD.section(m)
    assert "every admissible candidate evaluated" not in q
    assert "not reached" in q and "unsuited to IOLC" not in q
    for f in m["family"].values():  # as if every candidate had been reached
        f["stats"]["unevaluated"] = 0
    a = MD.section(m)
    assert "every admissible candidate evaluated" in a
    fam["best"]["radius"] = 0.99
    b = MD.section(m)
    assert ("no candidate of the family is stable" in a) != ("no candidate of the family is "
                                                            "stable" in b)
    assert "can be stabilised under IOLC" in b


def test_write_stores_the_dict_and_two_figures(quick, tmp_path):
    pytest.importorskip("matplotlib")
    figs = MD.write(quick, tmp_path)
    assert [f.name for f in figs] == [M.FIG_RATE, M.FIG_STIFF]
    assert all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in figs)
    assert json.loads((tmp_path / "mechanisms.json").read_text()) == quick
