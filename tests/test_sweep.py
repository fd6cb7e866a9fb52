"""[sweeps] sweep files, the batched loop, executors, resume (issue 7, Show 1-3)."""

import json

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run_cli

from tdo_mj.apps import service
from tdo_mj.apps.sweep import spec
from tdo_mj.apps.sweep.batch import BatchLoop
from tdo_mj.core import runner, trace

SCEN = ROOT / "scenarios"


def _write(tmp_path, name, doc) -> str:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(p)


def _sweep(tmp_path, base="scara-tdc-paper", **kw) -> str:
    doc = {"name": "t", "base": str(SCEN / f"{base}.yaml"), "overrides": {"duration": 0.4},
           "axes": [{"path": "controller.model_scale", "values": [0.8, 1.0]},
                    {"path": "sensor.noise_std", "values": [0.0, 1.0e-4]}], **kw}
    return _write(tmp_path, "sweep", doc)


# --- Show 1: batched = single run, member by member ---------------------------------------

@pytest.mark.parametrize("base,over,rtol", [
    # SCARA TDC: each lane's arithmetic is its single run's, to the bit
    ("scara-tdc-paper", {}, 0.0),
    # arm IOLTDC from rest: the TDE and TDO lanes are bit-exact too; the oracle lane's model
    # functions round v**3 differently on arrays than on one row (models/robot.rows): ~1 ulp
    # per tick, carried by the loop. Measured, largest |batched − single| over each signal's
    # range: 9.1e-17 (OpenBLAS Haswell), 1.5e-15 (Sandybridge); 1e-11 is ×7000 (was 1e-7)
    ("flexarm-ioltdc-paper", {"initial_state": "rest"}, 1e-11),
    # arm IOLC lanes (inverse canonical map and a(x), b(x) on arrays, as the oracle's):
    # measured 9.6e-16 (Haswell), 4.8e-18 (Sandybridge) of the range; ×10000 (was 1e-7)
    ("flexarm-iolc-paper", {"initial_state": "rest"}, 1e-11),
    # a two-sample sensor delay, torque limits (lane-wise clip) and unmodelled friction
    ("scara-tdc-paper", {"sensor.delay": 2, "control.torque_limit": [2.0, 1.5],
                         "plant.friction": {"coulomb": [0.5, 0.2], "viscous": [1.0, 0.5]}},
     0.0),
    # the single flexible joint's IOLC with every estimator kind of docs/theory.md §12:
    # measured bit-identical (0) under both Haswell and Sandybridge; 1e-11 (was 1e-7)
    ("flexjoint-iolc", {}, 1e-11),
])
@pytest.mark.slow
def test_batched_equals_single_runs(base, over, rtol, tmp_path):
    axes = [{"path": "controller.model_scale", "values": [0.9, 1.0, 1.1]},
            {"path": "sensor.noise_std", "values": [0.0, 1.0e-5]},
            {"path": "sensor.seed", "values": [0, 1]}]
    if base.startswith("flexarm"):
        axes.append({"path": "observer.pole_scale", "values": [2.0]})
    f = _write(tmp_path, "s", {"name": "eq", "base": str(SCEN / f"{base}.yaml"),
                               "overrides": {"duration": 0.5, **over}, "axes": axes})
    sw = spec.load(f)
    assert len(sw.members) == 12
    for vname in [v.name for v in sw.members[0].sc.variants]:
        lanes = [(m.sc, next(v for v in m.sc.variants if v.name == vname)) for m in sw.members]
        batched = BatchLoop(lanes).run()
        for (sc, v), b in zip(lanes, batched, strict=True):
            s = runner.run_variant(sc, v)
            assert (b.n_written, b.diverged, b.diverged_at) == (s.n_written, s.diverged,
                                                               s.diverged_at), vname
            exact = rtol == 0.0 or (v.observer.kind != "oracle" and sc.controller.kind != "iolc")
            if s.diverged:  # an unstable loop amplifies round-off: compare the first half
                n = s.n_written // 2
            else:
                n = s.n_written
            for sig, arr in s.signals().items():
                if exact:
                    np.testing.assert_array_equal(b.signals()[sig][:n], arr[:n],
                                                  err_msg=f"{vname}.{sig}")
                    continue
                a = arr[:n]
                scale = np.nanmax(np.abs(a)) if np.isfinite(a).any() else 0.0
                np.testing.assert_allclose(b.signals()[sig][:n], a, rtol=rtol,
                                           atol=rtol * scale, err_msg=f"{vname}.{sig}")


# --- Show 2: Ray gives the same table as the local executor ---------------------------------

@pytest.mark.slow
def test_ray_executor_gives_the_local_table(tmp_path):
    pytest.importorskip("ray")
    import pyarrow.parquet as pq

    f = _sweep(tmp_path, variants=["oracle", "tdo-ia"])
    loc = service.run_sweep(f, tmp_path / "local", quiet=True)
    ray_ = service.run_sweep(f, tmp_path / "ray", executor="ray", quiet=True)
    a = pq.read_table(loc["folder"] / "sweep.parquet")
    b = pq.read_table(ray_["folder"] / "sweep.parquet")
    assert a.num_rows == 8 and a.equals(b)


# --- Show 3: malformed sweeps: exit 2, one line, nothing run ---------------------------------

@pytest.mark.parametrize("label,axes,extra,needle", [
    ("unknown axis", [{"path": "controller.gainz", "values": [1]}], {}, "controller.gainz"),
    ("unknown nested", [{"path": "sensor.resolver.countz", "values": [1]}], {},
     "sweep.axes[0]"),
    ("empty axis", [{"path": "controller.model_scale", "values": []}], {}, "empty axis"),
    ("out of range", [{"path": "controller.model_scale", "values": [1.0, -2.0]}], {},
     "sweep.axes[0] (controller.model_scale = -2.0)"),
    ("bad noise", [{"path": "sensor.noise_std", "values": [-1e-3]}], {}, "sensor.noise_std"),
    ("monte carlo without count", [{"path": "controller.model_scale",
                                    "random": {"low": 0.5, "high": 1.5}}],
     {"mode": "monte_carlo"}, "samples: required"),
    ("random in a grid", [{"path": "controller.model_scale",
                           "random": {"low": 0.5, "high": 1.5}}], {}, "monte_carlo"),
])
def test_malformed_sweeps_exit_2(label, axes, extra, needle, tmp_path):
    f = _write(tmp_path, "bad", {"name": "bad", "base": str(SCEN / "scara-tdc-paper.yaml"),
                                 "axes": axes, **extra})
    proc = run_cli("sweep", f, "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, needle)
    assert not (tmp_path / "out").exists()


# --- the rest: Monte Carlo, resume, a sweep section, the CLI's files ------------------------

def test_monte_carlo_is_seeded_and_in_range(tmp_path):
    f = _sweep(tmp_path, mode="monte_carlo", samples=6, seed=3, axes=[
        {"path": "controller.model_scale", "random": {"dist": "uniform", "low": 0.7,
                                                      "high": 1.3}},
        {"path": "sensor.resolver.counts_per_rev", "values": [1024, 4096]}])
    a, b = spec.load(f), spec.load(f)
    va = [m.values for m in a.members]
    assert va == [m.values for m in b.members] and len(va) == 6
    assert all(0.7 <= v["controller.model_scale"] <= 1.3 for v in va)
    assert {m.sc.sensor.resolver.counts_per_rev for m in a.members} <= {1024, 4096}


def test_interrupted_sweep_resumes(tmp_path):
    import pyarrow.parquet as pq

    f = _sweep(tmp_path)
    full = service.run_sweep(f, tmp_path / "o", quiet=True)
    rows = (full["folder"] / "rows.jsonl").read_text().splitlines()
    assert len(rows) == 1 + 16
    (full["folder"] / "rows.jsonl").write_text("\n".join(rows[:6]) + "\n" + rows[6][:20])
    again = service.run_sweep(f, tmp_path / "o", quiet=True)
    assert again["resumed"] == 5
    ref = service.run_sweep(f, tmp_path / "fresh", fresh=True, quiet=True)
    assert pq.read_table(again["folder"] / "sweep.parquet").equals(
        pq.read_table(ref["folder"] / "sweep.parquet"))


def test_sweep_section_in_a_scenario_and_cli_outputs(tmp_path):
    d = yaml.load((SCEN / "scara-tdc-paper.yaml").read_text(), Loader=__import__(
        "tdo_mj.core.scenario", fromlist=["YamlLoader"]).YamlLoader)
    d["duration"] = 0.3
    d["plant"]["model"] = str(ROOT / "assets" / "scara.xml")
    d["sweep"] = {"variants": ["tdo-ia"], "axes": [{"path": "controller.pole_scale",
                                                    "values": [0.8, 1.2]}],
                  "record": ["best"], "heatmaps": []}
    f = _write(tmp_path, "scen", d)
    assert run_cli("run", f, "--out", str(tmp_path / "run")).returncode == 0  # run ignores it
    proc = run_cli("sweep", f, "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "o" / "scara-tdc-paper-sweep"
    names = {p.name for p in folder.iterdir()}
    assert {"rows.jsonl", "sweep.parquet", "summary.json", "members"} <= names
    summ = json.loads((folder / "summary.json").read_text())
    assert set(summ["controller.pole_scale"]["tdo-ia"]) == {"0.8", "1.2"}
    recorded = list((folder / "members").glob("*/*.mcap"))
    assert recorded, "the best member's recordings"


@pytest.mark.slow
def test_sigint_keeps_finished_rows_and_the_rerun_resumes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    f = _sweep(tmp_path, overrides={"duration": 8.0})  # 4 observer kinds: 4 batches
    out = tmp_path / "o"
    rows = out / "t" / "rows.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "tdo_mj", "sweep", f, "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (
            not rows.exists() or len(rows.read_text().splitlines()) < 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    kept = len(rows.read_text().splitlines()) - 1
    assert 0 < kept < 16, kept
    assert not (out / "t" / "sweep.parquet").exists()
    proc = run_cli("sweep", f, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert f"resuming: {kept} of 16" in proc.stderr
    assert len(rows.read_text().splitlines()) == 17


def test_long_members_make_smaller_batches(tmp_path, monkeypatch):
    from tdo_mj.apps.sweep import execute

    sw = spec.load(_sweep(tmp_path, variants=["oracle"]))
    assert [len(s) for s in execute.shards(sw)] == [4]
    row = trace.row_bytes(sw.members[0].sc.robot)
    monkeypatch.setattr(execute, "BATCH_BYTES", 3 * 401 * row)  # 0.4 s: 401 ticks
    assert [len(s) for s in execute.shards(sw)] == [3, 1]


def test_the_summary_gives_the_diverged_fraction_beside_every_aggregate(tmp_path):
    """Issue 13, Deliver 5: the text summary used means of the completed runs only (and the
    heat maps medians); now both show the median, with the diverged share."""
    f = _sweep(tmp_path, variants=["tdo", "tdo-ia"])
    res = service.run_sweep(f, tmp_path / "o", quiet=True)
    summ = json.loads((res["folder"] / "summary.json").read_text())
    cell = summ["controller.model_scale"]["tdo"]["0.8"]
    assert cell["diverged"] == cell["n"] == 2 and cell["diverged_fraction"] == 1.0
    assert cell["tracking_rms"] is None  # no completed run: no aggregate pretends otherwise
    ok = summ["controller.model_scale"]["tdo-ia"]["0.8"]
    assert ok["diverged_fraction"] == 0.0 and set(ok["tracking_rms"]) >= {"median", "mean"}
    proc = run_cli("sweep", f, "--out", str(tmp_path / "p"))
    assert "median over the runs that completed" in proc.stdout
    assert "(2/2 diverged, 0 work)" in proc.stdout and "no run works" in proc.stdout
