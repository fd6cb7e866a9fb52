"""[examples] the user plug-ins of examples/: an α-β-γ observer and a PD controller, named in
scenarios as ``{kind: plugin, class: "module:Class"}`` and run, swept, analysed and plotted
through the CLI as a user would (tdo_mj/parts/plugins.py)."""

import importlib.util
import json
import shutil
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

EX = ROOT / "examples"
PLUGINS = EX / "scara-plugins.yaml"
PD_SCEN = EX / "scara-pd.yaml"
ABG = {"kind": "plugin", "class": "abg_observer:AlphaBetaGamma", "params": {"alpha": 0.99}}
# the motor-side resolver quantum on each SCARA joint: 2π / (4096 counts × gear 100, 80)
QUANTUM = 2 * np.pi / (4096 * np.array([100.0, 80.0]))
L = 1e-3


def _module(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EX / f"{name}.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def _ctx(degrees=(2, 2), name="scara"):
    return SimpleNamespace(degrees=degrees, q=len(degrees), L=L,
                           robot=SimpleNamespace(name=name))


def _beside(tmp_path, scen=PLUGINS, duration=0.2, **over):
    """A shortened copy of an example scenario in tmp_path, with the plug-in modules beside it
    (short_scenario makes the model path absolute)."""
    for f in ("abg_observer.py", "pd_controller.py"):
        shutil.copy(EX / f, tmp_path / f)
    return short_scenario(scen, tmp_path, duration, **over)


# --- the filter itself --------------------------------------------------------------------

def test_abg_is_exact_on_a_parabola_and_its_state_round_trips():
    """The constant-acceleration model is exact for a parabola, so the (stable) filter's
    errors decay to round-off: ẑ = [y, ẏ], d_hat = ÿ per output."""
    m = _module("abg_observer")
    f = m.AlphaBetaGamma(_ctx(), alpha=0.5)
    c = np.array([[0.1, -0.2], [0.5, 1.0], [3.0, -7.0]])  # y = c0 + c1 t + c2 t² per output

    def y(t):
        return c[0] + c[1] * t + c[2] * t * t

    f.reset(y(0.0))
    for k in range(1, 2001):
        f.update(y(k * L), np.zeros(2))
    t = 2000 * L
    np.testing.assert_allclose(f.z_hat, [y(t)[0], (c[1] + 2 * c[2] * t)[0],
                                         y(t)[1], (c[1] + 2 * c[2] * t)[1]], atol=1e-8)
    np.testing.assert_allclose(f.d_hat, 2 * c[2], atol=1e-6)
    assert f.a_hat is f.d_hat and f.x_hat is None and not f.needs_state
    s = f.get_state()
    f.update(y(t + L), np.zeros(2))
    after = f.z_hat.copy()
    f.set_state(s)
    f.update(y(t + L), np.zeros(2))
    np.testing.assert_array_equal(f.z_hat, after)


def test_abg_default_gains_are_the_steady_state_kalman_filter():
    """The docstring's Kalata relations against the Riccati equation of the CA model with a
    white acceleration increment per sample (noise input [L²/2, L, 1]): the steady-state
    gains W = [α, β/L, 2γ/L²]."""
    m = _module("abg_observer")
    F = np.array([[1, L, L * L / 2], [0, 1, L], [0, 0, 1]])
    G = np.array([[L * L / 2], [L], [1.0]])
    H = np.array([[1.0, 0, 0]])
    for q in (1e4, 1e8):  # jerk variance / measurement variance
        P = np.eye(3)
        for _ in range(20000):
            Pp = F @ P @ F.T + q * G @ G.T
            K = Pp @ H.T / (H @ Pp @ H.T + 1.0)
            P = (np.eye(3) - K @ H) @ Pp
        alpha = K[0, 0]
        beta, gamma = m.kalman_beta_gamma(alpha)
        np.testing.assert_allclose([beta / L, 2 * gamma / L**2], K[1:, 0], rtol=1e-6)
        f = m.AlphaBetaGamma(_ctx(), alpha=alpha)
        assert (f.beta, f.gamma) == (beta, gamma)


def test_abg_refuses_degree_above_two_and_unstable_gains():
    m = _module("abg_observer")
    with pytest.raises(ValueError, match=r"flexarm's are \(4, 4\)"):
        m.AlphaBetaGamma(_ctx((4, 4), "flexarm"))
    with pytest.raises(ValueError, match="unstable"):
        m.AlphaBetaGamma(_ctx(), alpha=1.5, beta=3.5, gamma=3.0)
    with pytest.raises(ValueError, match="alpha < 1"):
        m.AlphaBetaGamma(_ctx(), alpha=1.2)
    m.AlphaBetaGamma(_ctx((1,), "x"), alpha=1.0, beta=1.5, gamma=0.5)  # dead-beat, n = 1


# --- (a) run ------------------------------------------------------------------------------

def test_run_plugin_scenario_completes_with_small_errors(tmp_path):
    proc = run_cli("run", str(PLUGINS), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "abg" in proc.stdout
    doc = json.loads((tmp_path / "scara-plugins" / "metrics.json").read_text())
    v, oracle = doc["variants"]["abg"], doc["variants"]["oracle"]
    assert v["status"] == "complete" and not v["diverged"]
    est = v["estimation_rms"]
    for i, j in enumerate(("joint1", "joint2")):
        # Tracking: the oracle's loop (true states) follows the reference model to 2-3 mrad
        # RMS; the filter at α = 0.99 feeds TDC an estimate as prompt as the differences', so
        # its loop is the oracle's within 50 %. (A lagging estimate, α ≤ 0.95, destabilises
        # the TDE loop: RMS ≥ 0.08 rad, or divergence.)
        assert v["tracking"][j]["rms"] < 1.5 * oracle["tracking"][j]["rms"], j
        # Estimation: the quantiser's error is uniform in [0, Δ) (Δ the resolver quantum),
        # so a position estimate can do no better than ~Δ/√3 RMS and a rate from quantised
        # samples ~Δ/L; a working filter stays within a few of those (measured: 0.6 Δ and
        # 0.9-1.2 Δ/L; a filter that failed is off by orders of magnitude).
        assert est[f"q{i + 1}"] < 2 * QUANTUM[i], (j, est)
        assert est[f"q{i + 1}_dot"] < 3 * QUANTUM[i] / L, (j, est)


# --- (b) sweep ----------------------------------------------------------------------------

def test_sweep_runs_the_plugin_batched(tmp_path):
    from tdo_mj.apps.sweep import execute, spec
    from tdo_mj.core import runner

    f = tmp_path / "sweep.yaml"
    f.write_text(yaml.safe_dump({
        "name": "abg-noise", "base": str(PLUGINS), "overrides": {"duration": 0.3},
        "variants": ["oracle", "abg"],
        "axes": [{"path": "sensor.noise_std", "values": [0.0, 1.0e-5]},
                 # the plug-in's own parameter, one value per lane of the same batch
                 {"path": "variants[1].observer.params.alpha", "values": [0.99, 0.995]}]}))
    sw = spec.load(f)
    # all four members' plug-in lanes share one batch: a PerLaneObserver of four instances
    assert [[(ln.member, ln.variant) for ln in s] for s in execute.shards(sw)] == [
        [(i, "oracle") for i in range(4)], [(i, "abg") for i in range(4)]]
    proc = run_cli("sweep", str(f), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "o" / "abg-noise" / "rows.jsonl").read_text().splitlines()
    rows = [json.loads(s) for s in lines[1:]]
    assert sorted((r["member"], r["variant"]) for r in rows) == [
        (i, v) for i in range(4) for v in ("abg", "oracle")]
    assert all(r["status"] == "complete" for r in rows)
    assert (tmp_path / "o" / "abg-noise" / "sweep.parquet").is_file()
    abg = {r["member"]: r for r in rows if r["variant"] == "abg"}
    actual = {r["member"]: r for r in rows if r["variant"] == "oracle"}
    assert len({r["estimation_rms.q1_dot"] for r in abg.values()}) == 4  # every axis reached it
    for i, m in enumerate(sw.members):
        # as in the single run (test_run_plugin_scenario_…): the oracle's tracking within 50 %
        assert abg[i]["tracking_rms"] < 1.5 * actual[i]["tracking_rms"], (m.values, abg[i])
        # each batched lane is its single run, to the bit (tdo_mj/apps/sweep: bit for bit on the
        # SCARA), so every lane got its own α and its own noise
        tr = runner.run_variant(m.sc, next(v for v in m.sc.variants if v.name == "abg"))
        assert abg[i] == json.loads(json.dumps(execute.row(sw, execute.Lane(i, "abg"), m.sc,
                                                           tr)))


# --- (c) analyze --------------------------------------------------------------------------

def test_analyze_linearises_the_plugin_observer():
    proc = run_cli("analyze", str(PLUGINS), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    res = [r for r in doc["results"] if r["variant"] == "abg"]
    assert {r["point"] for r in res} == {"start", "target"}
    for r in res:
        # 0.987 measured: the tracking double pole e^(−15 L) = 0.985 and the plant's modes;
        # the filter at α = 0.99 adds no slower one
        assert np.isfinite(r["spectral_radius"]) and 0.9 < r["spectral_radius"] < 1.0, r
        assert r["residual"] < 1e-6, r
    assert doc["prediction"]["abg"] in ("stable", "undecided")  # certified or not, §14


# --- (d) the PD controller plug-in --------------------------------------------------------

def test_pd_controller_plugin_runs(tmp_path):
    proc = run_cli("run", str(PD_SCEN), "--out", str(tmp_path), "--no-rrd", "--no-mcap")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "scara-pd" / "metrics.json").read_text())
    vs = doc["variants"]
    assert set(vs) == {"oracle", "numdiff", "abg"}
    for name, v in vs.items():
        assert v["status"] == "complete", name
        # the PD law's own lag behind the reference model (true states: 5 and 30 mrad RMS,
        # joint 2 the lighter, more coupled one) is what the observers may add little to
        for j in ("joint1", "joint2"):
            assert v["tracking"][j]["rms"] < 1.2 * vs["oracle"]["tracking"][j]["rms"], (name, j)
        assert max(v["u_peak"]) <= 20.0  # the law's own limit: [20, 8]
    proc = run_cli("analyze", str(PD_SCEN), "--json")
    assert proc.returncode == 0, proc.stderr
    pred = json.loads(proc.stdout)["prediction"]
    assert pred["oracle"] == pred["numdiff"] == "stable"
    # abg at the target: the distance to the unit circle 1.05e-4 against the Jacobian's
    # estimated error 1.09e-4 (measured) — a verdict round-off can flip either way, so only
    # "never unstable" (its run completes) is asserted; at the start it is certified stable
    assert pred["abg"] in ("stable", "undecided")


def test_pd_controller_law():
    m = _module("pd_controller")
    pd = m.PD(_ctx(), kp=[10.0, 2.0], kd=[1.0, 0.5], kff=[0.1, 0.01], limit=[5.0, 5.0])
    obs = SimpleNamespace(z_hat=np.array([0.1, 0.2, -0.1, 0.0]))
    yd = np.array([[0.3, 0.5, 10.0], [0.0, 0.0, 0.0]])
    u = pd(obs, yd, np.array([0.1, -0.1]))
    np.testing.assert_allclose(u, [0.1 * 10 + 10 * 0.2 + 1.0 * 0.3, 2.0 * 0.1])
    u = pd(obs, yd * 10, np.zeros(2))
    assert u[0] == 5.0  # clipped
    with pytest.raises(ValueError, match="degree 2"):
        m.PD(_ctx((4, 4), "flexarm"), kp=[1, 1], kd=[1, 1])


# --- (e) the plotting script --------------------------------------------------------------

def test_run_and_plot_writes_a_png(tmp_path):
    scen = _beside(tmp_path)
    png = tmp_path / "trace.png"
    proc = subprocess.run([sys.executable, str(EX / "run_and_plot.py"), str(png),
                           "--scenario", str(scen), "--output", "1"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"wrote {png}"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


# --- (f) plug-ins that cannot be used: one line, exit 2 ----------------------------------

BAD_CLASS = """
class NoUpdate:
    degrees = (2, 2)

    def __init__(self, ctx):
        pass

    def reset(self, y0, x=None):
        pass
"""


@pytest.mark.parametrize("observer,needles", [
    ({"kind": "plugin", "class": "no_such_module:X"},
     ["variants[0].observer.class", "cannot import 'no_such_module'"]),
    ({"kind": "plugin", "class": "abg_observer:Nope"}, ["has no 'Nope'"]),
    ({"kind": "plugin", "class": "bad:NoUpdate"}, ["class NoUpdate lacks update()"]),
    ({**ABG, "params": {"alpha": 5}}, ["observer.params.alpha", "must be in (0, 2), got 5"]),
    ({**ABG, "params": {"alpha": 0.5, "gama": 0.1}}, ["unknown key", "did you mean 'gamma'"]),
    # valid one by one, refused by the class itself (its error polynomial)
    ({**ABG, "params": {"alpha": 1.5, "beta": 3.5, "gamma": 3.0}},
     ["AlphaBetaGamma rejects its params", "unstable"]),
], ids=["no-module", "no-class", "no-method", "out-of-range", "unknown-key", "unstable"])
def test_unusable_plugins_are_one_line_errors(observer, needles, tmp_path):
    (tmp_path / "bad.py").write_text(BAD_CLASS)
    scen = _beside(tmp_path, variants=[{"name": "p", "observer": observer}])
    assert_one_line_error(run_cli("run", str(scen), "--out", str(tmp_path / "o")), *needles)


def test_plugin_refuses_a_robot_of_higher_degree(tmp_path):
    for f in ("abg_observer.py",):
        shutil.copy(EX / f, tmp_path / f)
    scen = short_scenario(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml", tmp_path, 0.1,
                          variants=[{"name": "p", "observer": ABG}])
    assert_one_line_error(run_cli("run", str(scen), "--out", str(tmp_path / "o")),
                          "rejects its params", "flexarm's are (4, 4)")


def test_pd_plugin_rejects_bad_params(tmp_path):
    ctl = {"kind": "plugin", "class": "pd_controller:PD", "params": {"kp": [1.0], "kd": [1, 1]}}
    scen = _beside(tmp_path, PD_SCEN, controller=ctl)
    assert_one_line_error(run_cli("run", str(scen), "--out", str(tmp_path / "o")),
                          "controller.params.kp", "expected 2 values, got 1")
