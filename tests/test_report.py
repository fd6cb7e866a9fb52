"""[reproduction] tdo-mj report and tdo-mj analyze (issue 6, Show 1-3)."""

import copy
import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli

from tdo_mj.analysis.linearise import analyze
from tdo_mj.apps import cases
from tdo_mj.apps.reproduce import runs as R
from tdo_mj.apps.reproduce import verdicts
from tdo_mj.core import runner, scenario

FIGURES = ["arm_flexarm-iolc-paper.png", "arm_flexarm-iolc-error30.png",
           "arm_flexarm-ioltdc-paper.png", "arm_flexarm-ioltdc-error30.png", "scara.png",
           "theorem1_bound.png", "noise_sensitivity.png", "stability_region.png",
           "sweep_estimation_rms.z14_observer.alpha_sensor.noise_std_tdo-ia.png"]
VERDICT = re.compile(r"^\| (\d)\. [^|]*\| \*\*(reproduced|partly|not reproduced)\*\* \| "
                     r"\*\*(reproduced|partly|not reproduced|not judged)\*\* \| "
                     r"(?:printed|tuned|designed on the motor), from [^|]*\|$", re.M)
SCARA_TDO_IA = [[-300, -30, -40], [-300, -30, -40]]  # scenarios/scara-tdc-paper.yaml's tdo-ia


def tuned_copy(folder, stem="scara-tdc-paper", tdo_ia_poles=None, drop=()):
    """Write folder/<stem>-tuned.yaml: the shipped scenario (model path made absolute), with
    the tdo-ia variant's error poles replaced and the named variants dropped."""
    src = ROOT / "scenarios" / f"{stem}.yaml"
    d = yaml.load(src.read_text(), Loader=scenario.YamlLoader)
    d["plant"]["model"] = str((src.parent / d["plant"]["model"]).resolve())
    if tdo_ia_poles is not None:
        next(v for v in d["variants"] if v["name"] == "tdo-ia")["observer"]["gains"] = {
            "poles": tdo_ia_poles}
    d["variants"] = [v for v in d["variants"] if v["name"] not in drop]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}-tuned.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    """The report at durations × 0.1, its tuned column from a folder holding one tuned file:
    the SCARA case, a copy of the shipped scenario (the other four cases have none)."""
    pytest.importorskip("matplotlib")
    from tdo_mj.apps.reproduce import document

    out = tmp_path_factory.mktemp("report")
    tuned = tuned_copy(tmp_path_factory.mktemp("tuned"), tdo_ia_poles=SCARA_TDO_IA)
    return out, document.build(out, duration_scale=0.1, grid=(0.5, 1.0, 2.0), tuned=tuned)


@pytest.mark.slow
def test_report_writes_every_figure_and_a_verdict_per_claim(quick_report):
    out, res = quick_report
    for f in FIGURES:
        p = out / f
        assert p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
    text = (out / "REPORT.md").read_text()
    found = {c: (p, t) for c, p, t in VERDICT.findall(text)}
    assert sorted(found) == ["1", "2", "3", "4", "5"], found
    for v in res["verdicts"]:  # each short cell's details below the table
        assert f"- **Claim {v.claim}.** **{v.verdict}** — {v.why}. **" in text
    assert (out / "motor.json").is_file() and "## `scara-tdc-paper.yaml` from rest" in (
        out / "MOTOR.md").read_text()
    assert [found[str(v.claim)] for v in res["verdicts"]] == [
        (v.verdict, t.verdict) for v, t in zip(res["verdicts"], res["tuned_verdicts"],
                                                strict=True)]
    for head in ("## What was run", "## Measured metrics", "## Why, where a case fails",
                 "## Theorem 1 on the arm", "## Noise sensitivity", "## Backends",
                 "## Robustness"):
        assert head in text
    assert "2^10" in text and "2^20" in text  # resolution sweep from 2^10 to 2^20
    for f in FIGURES:
        assert f"]({f})" in text, f"REPORT.md does not show {f}"
    from tdo_mj.base import provenance  # the machine the figures were made on, from its fingerprint

    assert f"Made with {provenance.made_with()};" in text.splitlines()[4]
    # the stability map is computed: the paper's point has a finite radius, the grid points
    # are admissible (a map of NaN — e.g. a gain redesign that silently failed — is caught)
    at = re.findall(r"our poles \(1, 1\): (radius [0-9.]+|no rest point)", text)
    assert len(at) == 2 and float(at[0].split()[1]) > 0, at  # the paper form has one there
    # (the input-aware form's loop has none at the target since the polished Newton, §14.5)
    assert "of 0 admissible" not in text


def test_verdicts_follow_the_metrics(quick_report):
    """The verdict is computed: make the paper TDO's metrics those of the true-state run
    (and numerical differentiation diverge) and claim 1 must become reproduced; make both
    TDO forms diverge and claim 2 must be not reproduced."""
    _, res = quick_report
    runs = copy.deepcopy(res["runs"])
    for r in runs:
        r.metrics["tdo"] = copy.deepcopy(r.metrics["oracle"])
        r.metrics["tdo"]["estimation_rms"] = {k: 0.0 for k in r.metrics["tdo"]["estimation_rms"]}
        r.metrics["numdiff"]["diverged"] = True
        r.metrics["numdiff"]["diverged_at"] = 0.01
    got = {v.claim: v.verdict for v in verdicts.judge(runs)}
    before = {v.claim: v.verdict for v in res["verdicts"]}
    assert got[1] == "reproduced", (got, before)
    assert before[1] != "reproduced"  # the measured runs do not
    runs = copy.deepcopy(res["runs"])
    for r in runs:
        for form in ("tdo", "tdo-ia"):
            r.metrics[form]["diverged"], r.metrics[form]["diverged_at"] = True, 0.05
    assert {v.claim: v.verdict for v in verdicts.judge(runs)}[2] == "not reproduced"


def test_report_cli_needs_the_report_extra(tmp_path):
    code = ("import sys, importlib.abc\n"
            "class Block(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path, target=None):\n"
            "        if name.split('.')[0] == 'matplotlib':\n"
            "            raise ImportError('blocked')\n"
            "sys.meta_path.insert(0, Block())\n"
            "import importlib.util\n"
            "importlib.util.find_spec = lambda n, *a: None if n == 'matplotlib' else 1\n"
            "from tdo_mj.cli.main import main\n"
            f"sys.exit(main(['report', '--out', {str(tmp_path / 'r')!r}]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT)
    assert_one_line_error(proc, "tdo-mj[report]")
    assert not (tmp_path / "r").exists()


# --- Show 3: analyze predicts what the simulation does ---------------------------------------

@pytest.mark.parametrize("stem,stable,unstable", [
    ("flexarm-iolc-paper", "oracle", "tdo"),      # IOLC
    ("flexarm-ioltdc-paper", "oracle", "tdo"),    # IOLTDC
    ("scara-tdc-paper", "oracle", "tdo"),         # TDC
    ("scara-tdc-paper", "tdo-ia", "tdo"),         # TDC, an observer that works and one not
])
def test_analyze_predicts_stability_as_simulated(stem, stable, unstable):
    sc = scenario.load(ROOT / "scenarios" / f"{stem}.yaml")
    pred = {r.variant: r for r in analyze(sc) if r.point == "target"}
    traces = runner.run(sc)
    # ρ on the simulated side; the certified verdict never contradicts the simulation (it
    # may be undecided: the Jacobian's error reaches the unit circle, docs/theory.md §14)
    assert pred[stable].radius < 1 and pred[stable].verdict in ("stable", "undecided")
    assert not traces[stable].diverged
    assert pred[unstable].radius > 1 and pred[unstable].verdict in ("unstable", "undecided")
    assert not pred[unstable].stable and traces[unstable].diverged
    assert pred[stable].residual < 1e-6 and pred[unstable].residual < 1e-6
    print(stem, {v: p.verdict if p.radius is None else f"{p.radius:.5f} {p.verdict}"
                 for v, p in pred.items()})


def test_analyze_cli():
    proc = run_cli("analyze", "scenarios/scara-tdc-paper.yaml")
    assert proc.returncode == 0, proc.stderr
    assert "prediction (at the target" in proc.stdout and "tdo unstable" in proc.stdout
    proc = run_cli("analyze", "scenarios/scara-tdc-paper.yaml", "--json")
    import json

    doc = json.loads(proc.stdout)
    assert doc["prediction"] == {"oracle": "stable", "tdo": "unstable", "tdo-ia": "stable",
                                 "numdiff": "stable"}
    assert_one_line_error(run_cli("analyze", "scenarios/nope.yaml"), "no such scenario")


def test_report_has_where_the_tdo_stands_from_the_comparison(quick_report):
    out, _ = quick_report
    text = (out / "REPORT.md").read_text()
    assert "## Where the TDO stands" in text and "compare/COMPARE.md" in text
    assert (out / "compare" / "compare.json").is_file()
    assert (out / "compare" / "COMPARE.md").is_file()


def test_where_the_tdo_stands_is_computed_from_the_comparison():
    """The section ranks by the comparison's numbers: changing one score reorders it."""
    from tdo_mj.apps.reproduce.document import standing_section

    def doc(tdo_score):
        ests = {lb: {"entry": {"kind": lb.split(".")[0]}} for lb in ("tdo.tuned", "numdiff")}
        return {"robots": {"scara": {"estimators": ests}},
                "open_loop": {"scara": {"tdo.tuned": {"step": {"score": [tdo_score]}},
                                        "numdiff": {"step": {"score": [-1.0]}}}},
                "tuning": {"scara": {"tdo.tuned": {"value": 2.5}}},
                "closed_loop": {"scara-tdc-paper": {"robot": "scara", "variants": {
                    "tdo.tuned": {"status": "diverged", "works": False},
                    "numdiff": {"status": "complete", "works": True}}}}}

    a, b = standing_section(doc(-2.0)), standing_section(doc(0.5))
    assert "best open loop: `tdo.tuned` (-2.00)" in a and "`tdo.tuned` 1 of 2" in a
    assert "best open loop: `numdiff` (-1.00)" in b and "`tdo.tuned` 2 of 2" in b
    assert "| `numdiff` | — | -1.00 | 1/1 |" in a and "| `tdo.tuned` | 2.5 | -2.00 | 0/1 |" in a
    # with the model error measured: a column, "model-free" where the score does not move
    d = doc(-2.0)
    for lb, s_model in (("tdo.tuned", -2.0), ("numdiff", -0.25)):
        d["open_loop"]["scara"][lb]["step"].update(
            rms=[[0.1]], rms_dn_at_t=[0.2], model_error={"scale": 0.7, "score": s_model})
    c = standing_section(d)
    assert "score, model × 0.7" in c and "| `tdo.tuned` | 2.5 | -2.00 | model-free | 0/1 |" in c
    assert "| `numdiff` | — | -1.00 | -0.25 | 1/1 |" in c


@pytest.mark.slow
def test_analyze_rates_recomputes_the_loop_at_each_rate():
    """`analyze --rates`: at the scenario's own rate it is plain analyze's worst radius; at
    another rate the loop is linearised anew (a different radius), and ln ρ / L is given."""
    scen = str(ROOT / "scenarios" / "flexjoint-iolc.yaml")
    plain = json.loads(run_cli("analyze", scen, "--json").stdout)["results"]
    proc = run_cli("analyze", scen, "--rates", "1000", "2000", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    for v in ("oracle", "tdo", "numdiff"):
        want = max(r["spectral_radius"] for r in plain if r["variant"] == v)
        # one linearisation, two processes: equal to the bit under OpenBLAS Haswell and
        # Sandybridge alike, though numdiff's radius itself moves 1.6e-8 between the two
        assert doc["radius"]["1000"][v] == pytest.approx(want, rel=1e-12)
        assert doc["rate_per_s"]["1000"][v] == pytest.approx(1000 * np.log(want), rel=1e-9)
    assert doc["radius"]["2000"]["tdo"] != doc["radius"]["1000"]["tdo"]


# --- issue 15 item 4: the tuned column, divergence times as spreads --------------------------

def _scara_checks(vs):
    return {(c.form, c.part): c for c in next(v for v in vs if v.claim == 5).checks}


def test_tuned_column_is_computed(quick_report, tmp_path):
    """The tuned column is judged from the tuned files: a missing file or variant makes a
    claim "not judged" (saying which file); the SCARA's tuned file, a copy of the shipped
    one, gives the printed checks exactly; destabilising its input-aware TDO's error poles
    flips that TDO's part (a) from holds to fails and changes the verdict."""
    out, res = quick_report
    tvs, folder = res["tuned_verdicts"], res["tuned_runs"][0].sc.path.parent
    for v in tvs[:4]:
        stem = cases.PAPER[v.claim - 1].stem
        assert v.verdict == "not judged" and v.gains == "tuned" and not v.checks
        assert v.why == f"with tuned gains: {folder / f'{stem}-tuned.yaml'} does not exist"
    text = (out / "REPORT.md").read_text()
    assert f"with tuned gains ({folder / 'scara-tdc-paper-tuned.yaml'}): " in text
    printed, same = _scara_checks(res["verdicts"]), _scara_checks(tvs)
    assert {k: (c.holds, c.numbers) for k, c in same.items()} == {
        k: (c.holds, c.numbers) for k, c in printed.items()}
    assert tvs[4].verdict == res["verdicts"][4].verdict
    assert same[("tdo-ia", "a")].holds and "tdo-ia completed" in same[("tdo-ia", "a")].numbers

    fast = [[-3000, -300, -400], [-3000, -300, -400]]  # linearised radius 1.86 on this loop
    runs, unavailable = R.run_tuned(0.1, folder=tuned_copy(tmp_path, tdo_ia_poles=fast))
    changed = verdicts.judge(runs, unavailable)
    got = _scara_checks(changed)[("tdo-ia", "a")]
    assert not got.holds and "tdo-ia unstable (diverged" in got.numbers, got.numbers
    assert changed[4].verdict != tvs[4].verdict, (changed[4].why, tvs[4].why)

    tuned_copy(tmp_path, drop=("numdiff",))
    runs, unavailable = R.run_tuned(0.1, folder=tmp_path)
    assert runs == [] and unavailable["scara-tdc-paper"] == (
        f"{tmp_path / 'scara-tdc-paper-tuned.yaml'} has no variant numdiff")
    assert verdicts.judge(runs, unavailable)[4].verdict == "not judged"


_SPREAD = re.compile(r"unstable \(diverged between ([0-9.]+) s and ([0-9.]+) s over MuJoCo / "
                     r"analytic × (printed|at-rest) / perturbed start\)")


def test_a_diverged_run_is_reported_as_unstable_with_its_spread(quick_report):
    """Where a variant diverged on both backends, its check quotes "unstable (diverged
    between a s and b s over MuJoCo / analytic × … / perturbed start)", a and b the least
    and greatest of the four measured divergence times (the two backend runs' own among
    them); the verdicts never quote one run's time alone."""
    out, res = quick_report
    text = (out / "REPORT.md").read_text()
    seen = 0
    for r in res["runs"]:
        if r.config[0] != "mujoco" or r.case.stem.startswith("scara"):
            continue
        twin = R.find(res["runs"], r.case.stem, ("analytic", r.config[1]))
        for v, outs in r.spread.items():
            times = [o.diverged_at for o in outs]
            if None in times or min(times) == max(times):
                continue
            assert twin.spread[v] is outs
            assert [(o.backend, o.perturbed) for o in outs] == [
                ("mujoco", False), ("mujoco", True), ("analytic", False), ("analytic", True)]
            # the same tick read twice: measured ≤ 2.8e-17 s under OpenBLAS Sandybridge
            # (10 variants); abs 1e-9 s is a millionth of the 1 ms tick
            assert times[0] == pytest.approx(r.metrics[v]["diverged_at"], abs=1e-9)
            assert times[2] == pytest.approx(twin.metrics[v]["diverged_at"], abs=1e-9)
            words = verdicts.unstable(outs)
            m = _SPREAD.fullmatch(words)
            assert m, words
            assert float(m[1]) == pytest.approx(min(times), abs=1e-9)
            assert float(m[2]) == pytest.approx(max(times), abs=1e-9)
            assert m[3] == verdicts.START_NAME[r.config[1]]
            if v in ("tdo", "tdo-ia", "numdiff"):
                assert f"{v} {words}" in text
            seen += 1
    assert seen >= 2, "no variant diverged on both backends at different times"
    quoted = [v.why for v in res["verdicts"]] + [
        c.numbers for v in res["verdicts"] + res["tuned_verdicts"] for c in v.checks]
    one_time = re.compile(r"diverged at [0-9.]+ s(?! in every run)")
    assert not [q for q in quoted if one_time.search(q)]


def test_a_perturbed_start_moves_the_link_angles_only_and_is_deterministic():
    """load_variant(perturb=ε): x(0) is the named state with ε on every link angle (the
    at-rest state computed from the backend's parameters); the run differs from the
    unperturbed one and repeats bit for bit."""
    case = cases.PAPER[2]
    for backend, init in (("mujoco", "paper"), ("analytic", "rest")):
        plain = R.load_variant(case, backend, init, 0.05, variants=["oracle"])
        moved = R.load_variant(case, backend, init, 0.05, variants=["oracle"],
                               perturb=R.PERTURB)
        x0 = runner.initial_state(plain, runner.make_plant(plain)[1])
        x1 = runner.initial_state(moved, runner.make_plant(moved)[1])
        links = [plain.robot.state_names.index(n) for n in ("x1", "x2")]
        want = x0.copy()
        want[links] += R.PERTURB
        assert np.array_equal(x1, want) and not np.array_equal(x1, x0)
        a, b = runner.run(plain)["oracle"], runner.run(moved)["oracle"]
        again = runner.run(R.load_variant(case, backend, init, 0.05, variants=["oracle"],
                                          perturb=R.PERTURB))["oracle"]
        n = a.n_written
        assert n == b.n_written == again.n_written and n > 100
        d = np.abs(b.x[:n] - a.x[:n]).max()
        assert 0 < d < 1e-3, d
        assert np.array_equal(again.x[:n], b.x[:n]) and np.array_equal(again.u[:n], b.u[:n])


def test_torque_note_is_the_largest_settled_torque(quick_report):
    """The "Torque (tuned gains)" note quotes the largest |u| over the last quarter of a
    completed tuned TDO run and its true-state run's, recomputed here from the traces."""
    import numpy as np

    out, res = quick_report

    def end(tr):
        n = tr.n_written
        return float(np.abs(np.asarray(tr.u)[n - n // 4:n]).max())

    rows = [(end(r.traces[v]), end(r.traces["oracle"])) for r in res["tuned_runs"]
            for v in ("tdo", "tdo-ia") if r.traces[v].status == "complete"
            and r.traces["oracle"].status == "complete"]
    assert rows
    u, ref = max(rows)
    text = (out / "REPORT.md").read_text()
    assert f"holds up to {u:.3g} N m" in text and f"holds {ref:.3g} N m" in text
