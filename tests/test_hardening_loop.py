"""[hardening] The run loop and plug-ins (issue 21): a run that did not happen as recorded is
never reported complete — MuJoCo's refusals and resets, non-finite estimates — plug-ins get
read-only inputs and the contract's defaults, and their errors say where."""

import json
import textwrap

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.base.errors import UserError
from tdo_mj.core import runner, scenario

SCEN = ROOT / "scenarios"
HOSTILE = ROOT / "tests" / "hostile"


def _run(path) -> dict:
    """out: {variant: Trace} of a scenario file (no files written)."""
    return runner.run(scenario.load(path))


def _short(tmp_path, name: str, duration: float, **over):
    return short_scenario(SCEN / name, tmp_path, duration, **over)


def _stopped_by_mujoco(tr, warning: str, tick: int) -> None:
    """The variant stopped in the period of ``tick``: diverged at the next tick's time, the
    trace ending at ``tick`` (the last state that happened), the reason naming the warning."""
    assert tr.status == "diverged", (tr.variant, tr.status)
    assert tr.n_written == tick + 1
    assert tr.diverged_at == pytest.approx((tick + 1) * tr.meta["L"])
    assert warning in tr.reason and "MuJoCo" in tr.reason, tr.reason


# --- defect 1: controls MuJoCo never applied -------------------------------------------------

def test_a_control_mujoco_zeroes_ends_the_variant_with_the_warning(tmp_path):
    """Defect 1: IOLC asked |u| ≈ 2e12 N m at t = 0 (the reference model's poles at −3000
    ×4; the issue's controller model scale of 1e8 is now refused by its range); MuJoCo
    zeroed it (BADCTRL) and the run recorded it as applied for every tick, complete."""
    p = _short(tmp_path, "flexarm-iolc-paper.yaml", 0.2,
               **{"reference.model_poles": [-3000.0] * 4})
    traces = _run(p)
    for tr in traces.values():
        assert tr.status != "complete", tr.variant
    _stopped_by_mujoco(traces["oracle"], "BADCTRL", 0)
    assert np.abs(traces["oracle"].u[0]).max() > 1e10  # the refused control, as asked


def test_red_with_a_huge_lipschitz_constant_is_not_ok(tmp_path):
    """Defect 1: RED with L_f = 1e300 on the SCARA ran "ok" with u up to 2.2e296 (the
    explicit discretisation; the implicit one stays near the truth)."""
    p = _short(tmp_path, "scara-tdc-paper.yaml", 0.2, variants=[
        {"name": "red", "observer": {"kind": "red", "lipschitz": 1e300,
                                     "discretisation": "euler"}}])
    tr = _run(p)["red"]
    assert tr.status == "diverged" and "BADCTRL" in tr.reason, (tr.status, tr.reason)
    assert tr.n_written < 201


# --- defect 2: a reset in the first physics step ---------------------------------------------

FIRST_STEP_RESET = {"reference.model_poles": [-2e4] * 4,  # u(0) = 8e9 N m: below 1e10,
                    "variants": [{"name": "oracle", "observer": {"kind": "oracle"}}]}
# but the motor's acceleration is beyond it: BADQACC in the very first physics step


def test_a_reset_in_the_first_physics_step_is_caught(tmp_path):
    """Defect 2: MuJoCo reset the simulation in its first step (BADQACC); time went on from
    0, so the time check missed it and the state sat at qpos0 from tick 1, complete."""
    p = _short(tmp_path, "flexjoint-iolc.yaml", 0.05, **FIRST_STEP_RESET)
    tr = _run(p)["oracle"]
    _stopped_by_mujoco(tr, "BADQACC", 0)
    assert "reset" in tr.reason


def test_batched_lanes_stop_on_mujoco_warnings_each_at_its_own_tick(tmp_path):
    """Defect 2, sweeps: the same warnings end a lane of ``mujoco.batch``, the others go on
    exactly as their single runs."""
    good = scenario.load(_short(tmp_path, "flexjoint-iolc.yaml", 0.05,
                                variants=FIRST_STEP_RESET["variants"]))
    (tmp_path / "b").mkdir()
    reset = scenario.load(_short(tmp_path / "b", "flexjoint-iolc.yaml", 0.05,
                                 **FIRST_STEP_RESET))
    (tmp_path / "c").mkdir()
    refused = scenario.load(_short(tmp_path / "c", "flexjoint-iolc.yaml", 0.05,
                                   **{**FIRST_STEP_RESET,
                                      "reference.model_poles": [-3e4] * 4}))  # 4e10 N m
    lanes = [(sc, sc.variants[0]) for sc in (good, reset, refused)]
    a, b, c = runner.run_lanes(lanes)
    single = runner.run_variant(good, good.variants[0])
    assert a.status == "complete" and a.reason is None
    np.testing.assert_allclose(a.x, single.x, rtol=1e-9, atol=1e-12)
    _stopped_by_mujoco(b, "BADQACC", 0)
    _stopped_by_mujoco(c, "BADCTRL", 0)


def test_the_reason_is_recorded_in_metrics_and_the_mcap(tmp_path):
    """Defects 1–2: the status says why — metrics.json, the MCAP's status record, the table."""
    from tdo_mj.core.record import load

    p = _short(tmp_path, "flexjoint-iolc.yaml", 0.05, **FIRST_STEP_RESET)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    d = tmp_path / "o" / "flexjoint-iolc"
    m = json.loads((d / "metrics.json").read_text())["variants"]["oracle"]
    assert m["status"] == "diverged" and "BADQACC" in m["reason"]
    for f in ("oracle.mcap", "flexjoint-iolc.rrd"):
        tr = load(d / f)["oracle"]
        assert tr.status == "diverged" and "BADQACC" in tr.reason, (f, tr.reason)
        assert tr.n_written == 1 and tr.diverged_at == pytest.approx(0.001)
    assert "BADQACC" in proc.stdout  # the table's reason line


# --- defect 10: read-only inputs -------------------------------------------------------------

LANE_OBSERVER = """
    import numpy as np

    class Obs:
        lanes = True

        def __init__(self, ctx, mode="ok"):
            self.mode, self.nz, self.q = mode, sum(ctx.degrees), ctx.q
            self.z_hat = np.zeros((ctx.lanes, self.nz))
            self.d_hat = np.zeros((ctx.lanes, ctx.q))
            self.k = 0

        def reset(self, y0, x=None):
            self.z_hat[:, 0::self.nz // self.q] = y0

        def update(self, y, u_prev, x=None):
            self.k += 1
            if self.mode == "write-y":
                y[:] = 0.0
            if self.mode == "write-u":
                u_prev[:] = 0.0
            if self.mode == "nan" and self.k == 5:
                self.d_hat[:] = np.nan
            if self.mode == "short":
                self.z_hat = np.zeros((len(y), self.nz - 1))
            self.z_hat[:, 0::self.nz // self.q] = y
    """


def _plugin(tmp_path, source: str, observer: dict, name="flexjoint-iolc.yaml",
            duration=0.02):
    (tmp_path / "plug.py").write_text(textwrap.dedent(source))
    return _short(tmp_path, name, duration,
                  variants=[{"name": "p", "observer": {"kind": "plugin", **observer}}])


@pytest.mark.parametrize("mode", ["write-y", "write-u"])
def test_a_lane_shaped_plugin_cannot_overwrite_the_loop_s_arrays(mode, tmp_path):
    """Defect 10: a lane-shaped plug-in's inputs were the loop's own arrays: writing them
    changed the recorded measurement (and the held torque); the run stayed complete."""
    p = _plugin(tmp_path, LANE_OBSERVER, {"class": "plug:Obs", "params": {"mode": mode}})
    with pytest.raises(UserError, match="read-only"):
        _run(p)


def test_a_needs_state_plugin_gets_the_true_state_read_only(tmp_path):
    """Defect 10: the true state handed to a ``needs_state`` plug-in is the loop's x."""
    src = LANE_OBSERVER + """
    class Spy(Obs):
        needs_state = True

        def update(self, y, u_prev, x=None):
            x[:] = 0.0
    """
    p = _plugin(tmp_path, src, {"class": "plug:Spy"})
    with pytest.raises(UserError, match="read-only"):
        _run(p)


# --- defect 21: the contract's defaults ------------------------------------------------------

def test_a_lane_shaped_plugin_to_the_readme_s_contract_runs(tmp_path):
    """Defect 21: no needs_state, x_hat, a_hat, input_aware or degrees (the README calls them
    optional) — the loop and the controllers read them and crashed."""
    p = _plugin(tmp_path, LANE_OBSERVER, {"class": "plug:Obs"})
    tr = _run(p)["p"]
    assert tr.status == "complete", tr.status
    assert np.array_equal(tr.z_hat[:, 0], tr.y_meas[:, 0])


def test_the_defaults_are_the_contract_s_own():
    from tdo_mj.parts import plugins

    class Bare:
        z_hat, d_hat = np.zeros((1, 2)), np.ones((1, 1))

    g = plugins._Guarded(Bare(), "observer plugin x:Bare", "observer", {})
    assert (g.needs_state, g.input_aware, g.x_hat) == (False, False, None)
    assert g.a_hat is Bare.d_hat  # a_hat left out is d_hat


# --- defect 22: a non-finite estimate --------------------------------------------------------

@pytest.mark.parametrize("lanes", [True, False], ids=["lane-shaped", "single-lane"])
def test_a_plugin_s_nan_d_hat_ends_the_variant(lanes, tmp_path):
    """Defect 22: NaN d_hat (IOLC does not use it) was recorded, the variant complete and its
    metric null."""
    src = LANE_OBSERVER if lanes else """
        import numpy as np

        class Obs:
            def __init__(self, ctx, mode="nan"):
                self.z_hat, self.d_hat, self.k = np.zeros(4), np.zeros(1), 0

            def reset(self, y0, x=None):
                self.z_hat[0] = y0[0]

            def update(self, y, u_prev, x=None):
                self.k += 1
                self.z_hat[0] = y[0]
                if self.k == 5:
                    self.d_hat[0] = np.inf
        """
    p = _plugin(tmp_path, src, {"class": "plug:Obs", "params": {"mode": "nan"}})
    tr = _run(p)["p"]
    assert tr.status == "diverged" and tr.n_written == 6, (tr.status, tr.n_written)
    assert tr.diverged_at == pytest.approx(0.005)
    assert "d_hat" in tr.reason, tr.reason


def test_open_loop_replays_keep_non_finite_estimates_as_results(tmp_path):
    """Defect 22's boundary: an observer replayed on a recorded plant drives nothing — its
    non-finite estimate is a result (compare scores it +inf), not a stop: the one replay
    (``replay.replay``, which compare's open loop runs through) keeps every tick of it, while
    the same estimate in a closed loop ends the variant (the test above)."""
    from tdo_mj.apps.compare import openloop
    from tdo_mj.core import replay
    from tdo_mj.core.loop import Parts

    assert Parts.__dataclass_fields__["closed"].default is True
    sc = scenario.load(short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.05,
                                      variants=[{"name": "o", "observer": {"kind": "oracle"}}]))
    tr = runner.run_variant(sc, sc.variants[0])
    r = sc.robot

    class Obs:
        degrees = r.degrees

        def __init__(self, lanes):
            self.k, self.z_hat, self.d_hat = 0, np.zeros((lanes, r.nz)), np.zeros((lanes, r.q))

        def reset(self, y0, x=None):
            self.k = 0

        def update(self, y, u_prev, x=None):
            self.k += 1
            self.z_hat[:, 0] = y[:, 0]
            if self.k >= 5:
                self.d_hat[:] = np.inf

    conds = [openloop.grid(r.q, 2 ** 16, 0.0, 1), openloop.grid(r.q, 2 ** 12, 1e-4, 2)]
    Z, D = openloop.replay(Obs(2), tr, r, conds)
    assert Z.shape[:2] == D.shape[:2] == (2, tr.n_written)
    assert np.isinf(D[:, 5:]).all() and np.isfinite(Z).all()
    _, D1 = replay.run_observer(Obs(1), tr, None, 0.0)
    assert len(D1) == tr.n_written and np.isinf(D1[5:]).all()


# --- defect 26: plug-in errors for their authors ---------------------------------------------

RAISER = """
    import numpy as np

    class Obs:
        def __init__(self, ctx):
            self.z_hat, self.d_hat = np.zeros(4), np.zeros(1)

        def reset(self, y0, x=None):
            pass

        def update(self, y, u_prev, x=None):
            raise RuntimeError("the author's bug")
    """


@pytest.mark.parametrize("how", ["flag", "flag-after", "env"])
def test_debug_prints_the_plugin_s_own_traceback(how, tmp_path):
    """Defect 26: one line for users; ``--debug`` / ``TDO_MJ_DEBUG=1`` adds the traceback
    with the file and line of the plug-in's code."""
    import os
    import subprocess
    import sys

    p = _plugin(tmp_path, RAISER, {"class": "plug:Obs"})
    plain = run_cli("run", str(p), "--out", str(tmp_path / "o"))
    assert_one_line_error(plain, "plug:Obs", "RuntimeError")
    before, after = (["--debug"] if how == "flag" else []), (["--debug"] if how ==
                                                             "flag-after" else [])
    env = {**os.environ, **({"TDO_MJ_DEBUG": "1"} if how == "env" else {})}
    dbg = subprocess.run([sys.executable, "-m", "tdo_mj", *before, "run", str(p), "--out",
                          str(tmp_path / "o"), *after], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=600)
    assert dbg.returncode == 2
    assert "Traceback" in dbg.stderr and f'{tmp_path / "plug.py"}", line 12' in dbg.stderr
    assert dbg.stderr.strip().splitlines()[-1] == plain.stderr.strip()


@pytest.mark.parametrize("lanes", [True, False], ids=["lane-shaped", "single-lane"])
def test_a_wrong_z_hat_length_names_the_length_and_the_plugin(lanes, tmp_path):
    """Defect 26: a z_hat of 3 entries for the flexible joint's 4 gave numpy's broadcast
    message (a traceback, for a lane-shaped plug-in)."""
    src = LANE_OBSERVER if lanes else """
        import numpy as np

        class Obs:
            def __init__(self, ctx, mode="short"):
                self.z_hat, self.d_hat = np.zeros(3), np.zeros(1)

            def reset(self, y0, x=None):
                pass

            def update(self, y, u_prev, x=None):
                pass
        """
    p = _plugin(tmp_path, src, {"class": "plug:Obs", "params": {"mode": "short"}})
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"))
    assert_one_line_error(proc, "plug:Obs", "z_hat must have 4 entries")


# --- the hostile files of this area ----------------------------------------------------------

@pytest.mark.parametrize("name,status,why", [
    ("physics-iolc-huge-torque.yaml", "diverged", "BADCTRL"),
    ("physics-red-lipschitz-huge.yaml", "diverged", "BADCTRL"),
    ("physics-reset-first-step.yaml", "diverged", "BADQACC"),
    ("physics-plugin-nan-dhat.yaml", "diverged", "d_hat"),
])
def test_hostile_physics_files_report_their_variant_stopped(name, status, why, tmp_path):
    path = HOSTILE / name
    assert path.read_text().startswith("# hostile (exit 0): ")
    proc = run_cli("run", str(path), "--out", str(tmp_path / "o"), "--no-rrd", "--no-mcap",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(next((tmp_path / "o").glob("*/metrics.json")).read_text())
    for v, m in doc["variants"].items():
        assert m["status"] == status and why in m["reason"], (v, m["status"], m["reason"])


# --- defect 9: a plug-in named out of the scenario's folder ---------------------------------

@pytest.mark.parametrize("spec", ["ABSOLUTE", "..outside.mod:Obs", ".outside.mod:Obs",
                                  "outside/mod:Obs", "/tmp/mod:Obs", "outside..mod:Obs"])
def test_a_plugin_module_name_cannot_leave_the_scenario_s_folder(spec, tmp_path):
    """Defect 9: ``"..tmp.x.mod:Cls"`` became the path ``base//tmp/x/mod.py``, an absolute
    file outside the scenario's folder, and was run. A module name is dotted identifiers."""
    here, outside = tmp_path / "scen", tmp_path / "outside"
    here.mkdir()
    outside.mkdir()
    marker = tmp_path / "ran"
    (outside / "mod.py").write_text(f"open({str(marker)!r}, 'w').close()\nclass Obs: pass\n")
    if spec == "ABSOLUTE":  # the "..tmp.x.mod": its dots became /tmp/x/mod.py
        spec = "." + str(outside / "mod").replace("/", ".") + ":Obs"
    p = _short(here, "flexjoint-iolc.yaml", 0.02,
               variants=[{"name": "p", "observer": {"kind": "plugin", "class": spec}}])
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"), cwd=here)
    assert_one_line_error(proc, "is not a module name")
    assert not marker.exists()
