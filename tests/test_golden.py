"""[recordings] Regression over the golden traces of the shipped scenarios (issue 5, Show 5;
issue [portable]): bit-identical on the golden's numerics, the measured tolerance elsewhere.

Regenerate: ``tdo-mj golden scenarios/*.yaml --out tests/golden --decimate 20`` (writes each
folder's ``tolerance.json`` too; tests/golden/README.md). A golden that cannot be compared
fails under ``CI`` and skips loudly otherwise (``pytest -rs``)."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import GOLDEN_STRENGTHS, ROOT, short_scenario

from tdo_mj.base import provenance
from tdo_mj.core import runner, scenario
from tdo_mj.core.record import golden as G
from tdo_mj.core.record import load

GOLDEN = ROOT / "tests" / "golden"
SHIPPED = sorted((ROOT / "scenarios").glob("*.yaml"))
# the scenarios the other-kernel subprocess compares (unstable variants, quantisation, TDC)
EMULATED = ("flexarm-ioltdc-paper", "flexarm-iolc-paper", "scara-tdc-paper")


def _check(name: str, actual: dict, strength: str | None = None) -> G.Verdict:
    """out: the verdict against tests/golden/<name>; a golden that cannot be compared fails
    under CI and skips (with the reason) otherwise."""
    try:
        verdict = G.check(actual, GOLDEN / name, strength)
    except G.GoldenUnavailableError as e:
        msg = f"GOLDEN NOT COMPARED — {e}"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    GOLDEN_STRENGTHS.append(f"{name}: {verdict.strength} ({verdict.why})")
    return verdict


def test_every_shipped_scenario_has_a_golden_trace_and_tolerance():
    assert sorted(p.name for p in GOLDEN.iterdir() if p.is_dir()) == sorted(p.stem for p in SHIPPED)
    for p in SHIPPED:
        doc = G.read_tolerance(GOLDEN / p.stem)
        assert set(doc["variants"]) == {v.name for v in scenario.load(p).variants}


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_matches_its_golden_trace(path):
    verdict = _check(path.stem, runner.run(scenario.load(path)))
    print(verdict)
    assert verdict.ok, str(verdict)


@pytest.mark.parametrize("strength", ["bit-identical", "tolerance"])
@pytest.mark.parametrize("over,variant", [
    ({"controller.poles": [-21, -20, -20, -20]}, "oracle"),  # a controller gain
    ({"variants": [{"name": "tdo-ia", "observer": {"kind": "tdo-ia", "gains": {
        "poles": [[-300, -30, -41], [-300, -30, -40]]}}}]}, "tdo-ia"),  # an observer gain
], ids=["controller-pole", "observer-pole"])
def test_golden_comparison_catches_a_changed_gain(over, variant, strength, tmp_path):
    name = "flexarm-ioltdc-paper" if variant == "oracle" else "scara-tdc-paper"
    dur = 3.0 if name.startswith("flexarm") else 2.0
    p = short_scenario(ROOT / "scenarios" / f"{name}.yaml", tmp_path, dur, **over)
    actual = runner.run(scenario.load(p))
    expected = load(GOLDEN / name)
    doc = G.read_tolerance(GOLDEN / name)
    verdict = G.check({variant: actual[variant]}, GOLDEN / name, strength)
    assert verdict.strength == strength
    mine = [d for d in verdict.differences if d.variant == variant]
    assert mine, f"a changed gain must change the trace ({strength}): {verdict}"
    assert any(d.signal not in ("status", "diverged_at") for d in mine), mine
    if strength == "tolerance":  # caught within the horizon, by the values themselves
        assert min(d.t for d in mine if d.t is not None) <= (
            doc["variants"][variant]["horizon_s"] + 1e-9)
    assert expected[variant].status == "complete"


def test_a_golden_without_tolerance_fails_under_ci_and_skips_loudly_otherwise(tmp_path,
                                                                             monkeypatch):
    shutil.copytree(GOLDEN / "scara-tdc-paper", tmp_path / "scara-tdc-paper")
    (tmp_path / "scara-tdc-paper" / G.TOLERANCE_FILE).unlink()
    monkeypatch.setattr(sys.modules[__name__], "GOLDEN", tmp_path)
    monkeypatch.setenv("CI", "1")
    with pytest.raises(pytest.fail.Exception, match=r"GOLDEN NOT COMPARED .*no tolerance file"):
        _check("scara-tdc-paper", {})
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception, match="GOLDEN NOT COMPARED"):
        _check("scara-tdc-paper", {})
    (tmp_path / "scara-tdc-paper" / G.TOLERANCE_FILE).write_text("{not json")
    with pytest.raises(pytest.skip.Exception, match="unreadable"):
        _check("scara-tdc-paper", {})


def test_strength_follows_the_numerics_key():
    doc = G.read_tolerance(GOLDEN / "scara-tdc-paper")
    mine = provenance.fingerprint()
    same = {**doc, "numerics_key": list(provenance.numerics_key(mine))}
    assert G.strength_for(same)[0] == "bit-identical"
    other = {**doc, "numerics_key": ["?"], "fingerprint": {**mine, "blas_core": "Elsewhere"}}
    s, why = G.strength_for(other)
    assert s == "tolerance" and "blas_core" in why


def test_envelope_staircase_is_conservative_and_compact():
    k = np.arange(0, 2000, 20)
    e = np.maximum.accumulate(1e-15 * np.exp(k / 100.0))
    st = np.array(G.staircase(k, e))
    j = np.searchsorted(st[:, 0], k, side="right") - 1
    assert (st[j, 1] >= e).all() and (st[j, 1] <= 10**0.25 * e * 1.01).all()
    assert len(st) < 4 * 9 + 2  # quarter decades over ~8.7 decades


def _probe(core: str) -> dict | None:
    """out: the fingerprint a fresh interpreter reports under OPENBLAS_CORETYPE=core after a
    small matrix product, or None when that kernel cannot run on this CPU (SIGILL)."""
    code = ("import numpy as np, json; np.ones((2, 2)) @ np.ones((2, 2)); "
            "from tdo_mj.base import provenance; print(json.dumps(provenance.fingerprint()))")
    env = {**os.environ, "OPENBLAS_CORETYPE": core, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                       text=True)
    return json.loads(p.stdout) if p.returncode == 0 else None


def other_kernel() -> tuple[str, dict]:
    """out: (the first OpenBLAS core type of SkylakeX (the golden-writing Intel machine's),
    Sandybridge, Nehalem that runs here and differs from this machine's, its fingerprint)."""
    here = provenance.fingerprint()["blas_core"]
    for core in ("SkylakeX", "Sandybridge", "Nehalem"):
        fp = _probe(core)
        if fp is not None and fp["blas_core"] == core != here:
            return core, fp
    pytest.skip(f"no other OpenBLAS kernel runs here (this one: {here})")


@pytest.mark.slow
def test_tolerance_mode_passes_under_another_blas_kernel():
    core, fp = other_kernel()
    assert fp["env OPENBLAS_CORETYPE"] == core  # the variable took effect
    code = (
        "import json, sys\nfrom tdo_mj.core import runner, scenario\n"
        "from tdo_mj.core.record import golden as G\nout = {}\n"
        "for name in sys.argv[1:]:\n"
        "    tr = runner.run(scenario.load(f'scenarios/{name}.yaml'))\n"
        "    v = G.check(tr, f'tests/golden/{name}')\n"
        "    out[name] = [v.strength, v.ok, str(v)]\n"
        "print(json.dumps(out))\n")
    env = {**os.environ, "OPENBLAS_CORETYPE": core, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", code, *EMULATED], env=env, cwd=ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads(p.stdout.strip().splitlines()[-1])
    for name, (strength, ok, text) in res.items():
        GOLDEN_STRENGTHS.append(f"{name} under OPENBLAS_CORETYPE={core}: {strength}")
        assert strength == "tolerance", text
        assert ok, text


@pytest.mark.slow
def test_golden_writes_a_tolerance_its_own_run_passes_and_no_tolerance_removes_it(tmp_path):
    from tdo_mj.apps import service

    p = short_scenario(ROOT / "scenarios" / "scara-tdc-paper.yaml", tmp_path, 0.3)
    out = tmp_path / "golden"
    [(sc, _, tol)] = list(service.golden([p], out, 20, workers=2))
    assert [q for q, _ in tol["perturbations"]] == [q for q, _ in G.PERTURBATIONS]
    assert set(tol["variants"]) == {v.name for v in sc.variants}
    run = runner.run(scenario.load(p))
    for strength in ("bit-identical", "tolerance"):
        verdict = G.check(run, out / sc.name, strength)
        assert verdict.ok and verdict.strength == strength, str(verdict)
    list(service.golden([p], out, 20, tolerance=False))
    assert not (out / sc.name / G.TOLERANCE_FILE).exists()
