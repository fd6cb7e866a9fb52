"""[motor] Noise through the loop, predicted (issue 22, deliverable 3; docs/theory.md §16):
the stationary RMS of the torque and of the tracking error that the linearised loop's
discrete Lyapunov equation predicts, against batched simulations of loops certified stable,
held at rest (a zero step) or, for quantisation alone, moving."""

import copy

import numpy as np
import pytest
from conftest import ROOT

from tdo_mj.analysis import linearise as analysis
from tdo_mj.analysis import noise
from tdo_mj.core import runner, scenario

SCARA = ROOT / "scenarios" / "scara-tdc-paper-tuned.yaml"
FLEXJOINT = ROOT / "scenarios" / "flexjoint-iolc.yaml"
TARGET = [1.0471976, 1.0471976]  # the SCARA step's target (numdiff is unstable at the start)
SKIP = 0.5  # s of each run discarded (the start's transient)
LANES = 4  # seeds, one lane each, pooled


def test_stationary_covariance_is_the_sum_of_the_series():
    """P = Σ_j J^j Q (J^j)ᵀ for a stable J whose rows span ten decades of units (as the
    loop state's do), G of two inputs: the balanced solve against the summed series."""
    rng = np.random.default_rng(3)
    D = np.diag(10.0 ** np.linspace(-5, 5, 7))
    A = rng.standard_normal((7, 7))
    J = D @ (0.9 * A / np.abs(np.linalg.eigvals(A)).max()) @ np.linalg.inv(D)
    G, W = D @ rng.standard_normal((7, 2)), np.diag([2.0, 0.5])
    P, Jk, want = noise.stationary_covariance(J, G, W), np.eye(7), np.zeros((7, 7))
    for _ in range(600):
        want += Jk @ G @ W @ G.T @ Jk.T
        Jk = J @ Jk
    assert np.allclose(P, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    assert noise.lyapunov_residual(J, G, W, P) < 1e-12
    assert not noise.stationary_covariance(J, 0 * G, W).any()


def _doc(path, variant: str, duration: float, edit: dict | None = None) -> dict:
    d = copy.deepcopy(scenario.read_yaml(path)[1])
    d["variants"] = [v for v in d["variants"] if v["name"] == variant]
    d["duration"] = duration
    for k, v in (edit or {}).items():
        d[k] = {**d[k], **v} if isinstance(v, dict) else v
    return d


def _parse(path, d: dict) -> scenario.Scenario:
    return scenario.parse(copy.deepcopy(d), base=path.parent, path=path)


def _held(path, variant: str, sigma: float, pose: list | None, duration: float = 2.0,
          lanes: int = LANES, edit: dict | None = None) -> list[scenario.Scenario]:
    """out: one scenario per seed: the variant held at rest at ``pose`` (None: the file's
    start) — the initial state the robot's static rest there, a step to that same output
    — with noise σ on every output and the file's resolver."""
    d = _doc(path, variant, duration, edit)
    sc0 = _parse(path, d)
    p = runner.make_plant(sc0)[1]
    x0 = (runner.initial_state(sc0, p) if pose is None
          else sc0.robot.rest_state(np.array(pose, float), p))
    d["initial_state"] = [float(v) for v in x0]
    d["reference"] = {"kind": "step", "target": [float(v) for v in sc0.robot.outputs_of(x0)],
                      "model_poles": d["reference"]["model_poles"]}
    d["sensor"] = {**d["sensor"], "noise_std": [sigma] * sc0.robot.q}
    return [_parse(path, {**d, "sensor": {**d["sensor"], "seed": s}}) for s in range(lanes)]


def _floor(sc: scenario.Scenario) -> noise.NoiseFloor:
    """out: the scenario's (one variant's) noise floor at its initial output."""
    lm = analysis.LoopMap(sc, sc.variants[0])
    lin = lm.linearise(sc.robot.outputs_of(lm.parts.x0[0]), "held")
    return noise.floor(sc, lin, lambda: lm)


def _simulated(scs: list[scenario.Scenario]) -> tuple[np.ndarray, np.ndarray]:
    """out: (torque RMS, output RMS) about each lane's own mean after SKIP, pooled over the
    lanes (one batched run)."""
    trs = runner.run_lanes([(sc, sc.variants[0]) for sc in scs])
    assert not any(tr.diverged for tr in trs)
    k0 = int(SKIP / scs[0].L)
    U = np.concatenate([tr.u[k0:] - tr.u[k0:].mean(0) for tr in trs])
    Y = np.concatenate([tr.y_true[k0:] - tr.y_true[k0:].mean(0) for tr in trs])
    return U.std(0), Y.std(0)


# Measured (simulated / predicted, per output; 4 seeds pooled, each run's first 0.5 s
# discarded):
#   SCARA TDC, σ = 5e-5 rad (≈ 3Δ), 2 s at the target pose:
#     tdo-ia   u 1.004, 1.005   y 1.016, 1.019   (one seed alone: y 0.90–1.13)
#     numdiff  u 1.015, 1.003   y 1.006, 1.001
#   flexjoint IOLC, tracking poles −100 ×4 (at the file's −20 every loop is undecided),
#   σ = 2e-3 rad (≈ 1.3Δ), 1.5 s at the start:
#     ekf      u 1.009          y 0.976          (one seed alone: y 0.85–1.05)
# The torque agrees to 1–2 %; the output's estimate has a sampling spread of about 5 % at
# this length (its fluctuation is slow: the dominant mode, ρ ≈ 0.97–0.98, correlates it over
# tens of ticks), which TOL holds at about 2.5 standard deviations.
TOL = 0.12
CASES = [(SCARA, "tdo-ia", 5e-5, TARGET, None),
         (SCARA, "numdiff", 5e-5, TARGET, None),
         (FLEXJOINT, "ekf", 2e-3, None, {"controller": {"poles": [-100.0] * 4}})]


@pytest.mark.parametrize("path, variant, sigma, pose, edit", CASES,
                         ids=lambda c: c.stem if hasattr(c, "stem") else None)
def test_predicted_floor_matches_simulation_at_rest(path, variant, sigma, pose, edit):
    scs = _held(path, variant, sigma, pose, duration=1.5 if path == FLEXJOINT else 2.0,
                edit=edit)
    fl = _floor(scs[0])
    assert fl.verdict == "stable" and fl.available, fl.why
    assert fl.residual < 1e-10
    su, sy = _simulated(scs)
    ru, ry = su / fl.u_rms, sy / fl.y_rms
    print(variant, "u", ru.round(3), "y", ry.round(3), fl.line())
    assert np.all(np.abs(ru - 1) < TOL) and np.all(np.abs(ry - 1) < TOL), (ru, ry)
    # the two sources add in variance: the total is their root sum of squares
    parts = np.array([fl.by_source[s][0] for s in noise.SOURCES])
    assert np.allclose(np.sqrt((parts ** 2).sum(0)), fl.u_rms, rtol=1e-12)


def test_true_states_see_no_noise_and_none_is_predicted():
    """The SCARA's TDC on true states: the measurement reaches u only through b̄(y), which
    the TDC holds constant (M̄): G = 0, the floor is 0 and so is the simulated one."""
    scs = _held(SCARA, "oracle", 5e-5, TARGET, duration=1.0, lanes=1)
    fl = _floor(scs[0])
    assert fl.available and not fl.u_rms.any() and not fl.y_rms.any()
    su, sy = _simulated(scs)
    assert su.max() < 1e-9 and sy.max() < 1e-12, (su, sy)


def test_no_floor_for_a_loop_not_certified_stable():
    """The paper-form TDO's loop is certified unstable: no number, the verdict said."""
    sc = _held(SCARA, "tdo", 5e-5, TARGET, duration=0.1, lanes=1)[0]
    fl = _floor(sc)
    assert not fl.available and fl.u_rms is None
    assert fl.line() == "noise floor: no stationary floor (verdict unstable)"
    assert fl.as_json()["u_rms"] is None


# Quantisation alone (σ = 0). At rest the white-noise model fails: the loop sits inside one
# quantum, the measurement is constant and the simulated floor is exactly 0 (predicted:
# u 0.019, 0.0061 N m). Moving (a sine, 0.5 rad at 0.5 and 0.9 Hz), the quantisation error
# crosses many quanta per tick and is white enough: the difference between each run and the
# same run with an exact sensor, pooled, against the floor at the start pose, measured
# u 1.007, 1.012 and y 0.929, 0.955 (the model's error, not sampling: 0.961, 0.975 over four
# frequencies) — and the difference's mean is the truncation's bias, C (I − J)⁻¹ G (−Δ/2):
# 7.671e-6 against 7.670e-6 rad on joint 1, 9.517e-6 against 9.587e-6 on joint 2.
FREQS = (0.5, 0.9)


def test_quantisation_alone_at_rest_is_not_white():
    scs = _held(SCARA, "tdo-ia", 0.0, None, duration=1.0, lanes=1)
    fl = _floor(scs[0])
    assert fl.available and fl.u_rms.min() > 1e-3  # the model predicts a floor …
    su, sy = _simulated(scs)
    assert su.max() == 0.0 and sy.max() == 0.0  # … that the loop at rest does not have


def test_quantisation_alone_while_moving_matches_the_floor():
    d = _doc(SCARA, "tdo-ia", 2.0)
    sc0 = _parse(SCARA, d)
    q = sc0.robot.q
    lanes = []
    for f in FREQS:
        ref = {"kind": "sine", "amplitude": [0.5] * q, "frequency_hz": [f] * q,
               "offset": [0.0] * q}
        for exact in (False, True):
            sen = {k: v for k, v in d["sensor"].items() if not (exact and k == "resolver")}
            lanes.append(_parse(SCARA, {**d, "reference": ref, "sensor": sen}))
    fl = _floor(lanes[0])
    trs = runner.run_lanes([(sc, sc.variants[0]) for sc in lanes])
    assert not any(tr.diverged for tr in trs)
    k0 = int(SKIP / sc0.L)
    du = np.concatenate([(a.u - b.u)[k0:] for a, b in zip(trs[::2], trs[1::2], strict=True)])
    dy = np.concatenate([(a.y_true - b.y_true)[k0:] for a, b in zip(trs[::2], trs[1::2],
                                                                      strict=True)])
    ru, ry = du.std(0) / fl.u_rms, dy.std(0) / fl.y_rms
    print("quantisation moving: u", ru.round(3), "y", ry.round(3), "bias", dy.mean(0),
          fl.y_bias)
    assert np.all(np.abs(ru - 1) < TOL) and np.all(np.abs(ry - 1) < TOL), (ru, ry)
    assert np.allclose(dy.mean(0), fl.y_bias, rtol=0.05), (dy.mean(0), fl.y_bias)


def test_analyze_prints_and_reports_the_floor(tmp_path, capsys):
    """`tdo-mj analyze`: one noise-floor line under each variant's row, and ``noise_floor``
    in each --json result; none for a loop that is not certified stable."""
    import argparse
    import json

    import yaml

    from tdo_mj.cli.commands import analyze as commands

    d = _doc(SCARA, "tdo-ia", 2.0)
    d["variants"] += _doc(SCARA, "tdo", 2.0)["variants"]
    d["plant"] = {**d["plant"], "model": str(ROOT / "assets" / "scara.xml")}
    d["sensor"] = {**d["sensor"], "noise_std": [5e-5, 5e-5]}
    p = tmp_path / "held.yaml"
    p.write_text(yaml.safe_dump(d))
    for as_json in (False, True):
        ns = argparse.Namespace(scenario=str(p), json=as_json, rates=None)
        assert commands._analyze(ns) == 0
        out = capsys.readouterr().out
        if not as_json:
            lines = out.splitlines()
            rows = [i for i, ln in enumerate(lines) if ln.split()[:1] in (["tdo-ia"], ["tdo"])]
            floors = [lines[i + 1].strip() for i in rows]
            assert len(rows) == 4 and all(f.startswith("noise floor: ") for f in floors), out
            assert "u RMS 0.21" in floors[0] and "σ 5e-05, 5e-05" in floors[0], floors
            assert floors[2] == "noise floor: no stationary floor (verdict unstable)", floors
        else:
            res = {(r["variant"], r["point"]): r["noise_floor"]
                   for r in json.loads(out)["results"]}
            assert res[("tdo-ia", "target")]["u_rms"][0] == pytest.approx(0.212, rel=0.01)
            assert res[("tdo", "start")]["u_rms"] is None
