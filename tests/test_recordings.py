"""[recordings] Rerun and MCAP recordings, loaders, diff (issue 5, Show 1-4)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run_cli, short_scenario

from tdo_mj.apps import service
from tdo_mj.core.record import assert_traces_close, load, mcapio, protoschema
from tdo_mj.core.record.layout import GROUPS, columns

SCEN = ROOT / "scenarios"


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    """A short arm run with noise (every variant, one diverges) and its recordings."""
    tmp = tmp_path_factory.mktemp("arm")
    p = short_scenario(SCEN / "flexarm-ioltdc-paper.yaml", tmp, 1.3,
                       **{"sensor.noise_std": [1e-4, 1e-4]})
    sc, traces, _ = service.run_scenario(p, tmp / "out", progress=False)
    return sc, traces, tmp / "out" / sc.name


def _same_bits(a, b, what):
    assert a.shape == b.shape, (what, a.shape, b.shape)
    assert a.tobytes() == b.tobytes(), what


# --- Show 1: write → read is bit-exact --------------------------------------------------------

@pytest.mark.parametrize("fmt", ["mcap", "rrd"])
def test_round_trip_is_bit_exact(arm_run, fmt):
    sc, traces, d = arm_run
    back = load(d / f"{sc.name}.rrd") if fmt == "rrd" else load(d)
    assert set(back) == set(traces)
    assert traces["tdo"].diverged and traces["oracle"].n_written == 1301  # > one 1000-tick block
    for v, tr in traces.items():
        got = back[v]
        assert got.n_written == tr.n_written
        assert (got.status, got.diverged, got.diverged_at) == (tr.status, tr.diverged,
                                                              tr.diverged_at)
        for sig, arr in tr.signals().items():
            _same_bits(arr, got.signals()[sig], f"{fmt} {v}.{sig}")


def test_recordings_do_not_change_the_trace(arm_run, tmp_path):
    from tdo_mj.core import runner, scenario

    sc, traces, _ = arm_run
    bare = runner.run(scenario.load(sc.path))
    for v in traces:
        for sig, arr in traces[v].signals().items():
            _same_bits(arr, bare[v].signals()[sig], f"{v}.{sig}")


# --- Show 2: the real readers open the files --------------------------------------------------

def test_mcap_opens_with_the_mcap_reader_and_decodes_as_protobuf(arm_run):
    from mcap.reader import make_reader

    sc, traces, d = arm_run
    tr = traces["oracle"]
    with open(d / "oracle.mcap", "rb") as f:
        r = make_reader(f, validate_crcs=True)  # chunk and summary CRCs checked
        summ = r.get_summary()
        chunks = summ.chunk_indexes
        assert chunks and all(c.compression == "zstd" for c in chunks)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        head = meta["tdo_mj"]
        assert head["scenario_yaml"] == sc.source and head["seed"] == str(sc.seed)
        for k in ("tdo_mj_version", "mujoco_version", "python_version"):
            assert head[k]
        assert meta["tdo_mj.status"]["status"] == "complete"
        seen = {g: [] for g in GROUPS}
        tf = 0
        for schema, channel, msg in r.iter_messages():
            topic = channel.topic.lstrip("/")
            Msg = protoschema.classes_from_schema(schema.data, schema.name)
            m = Msg.FromString(msg.data)  # the protobuf runtime, not our numpy fast path
            if topic in seen:
                k = round(msg.log_time / 1e6)  # sim time in ns, L = 1 ms
                seen[topic].append((k, [getattr(m, c) for c in columns("flexarm")[topic]]))
            elif topic == "tf":
                assert schema.name == "foxglove.FrameTransforms"
                names = [t.child_frame_id for t in m.transforms]
                assert names == ["rotor1", "link1", "rotor2", "link2"]
                tf += 1
    assert tf == len(range(0, 1301, 20))  # 50 Hz poses
    for g, rows in seen.items():
        ks = [k for k, _ in rows]
        assert ks == list(range(1301)), g
        vals = np.array([v for _, v in rows])
        np.testing.assert_array_equal(vals, getattr(tr, g).reshape(1301, -1), err_msg=g)


def test_mcap_opens_with_rerun_mcap_reader(arm_run):
    import rerun.chunk as rc

    _sc, traces, d = arm_run
    tr = traces["oracle"]
    r = rc.McapReader(d / "oracle.mcap")
    got, tf_rows = [], 0
    for ch in r.stream().to_chunks():
        rb = ch.to_record_batch()
        if ch.entity_path == "/z_hat" and "tdo_mj.flexarm.ZHat:message" in rb.schema.names:
            got += rb.column("tdo_mj.flexarm.ZHat:message").to_pylist()
        if ch.entity_path == "/tf" and "Transform3D:translation" in rb.schema.names:
            tf_rows += ch.num_rows  # Rerun recognises Foxglove's FrameTransforms
    assert len(got) == 1301
    z = np.array([[row[0][c] for c in columns("flexarm")["z_hat"]] for row in got])
    np.testing.assert_array_equal(z, tr.z_hat)
    assert tf_rows == 4 * len(range(0, 1301, 20))


def _blueprint(r, store) -> tuple[list, list, dict]:
    """out: (view kinds, view names, {view name: its stored y range}) of one blueprint."""
    kinds, names, ranges, by_view = [], [], {}, {}
    first = lambda x: x[0] if isinstance(x, list) else x  # noqa: E731
    for ch in r.stream(store=store).to_chunks():
        rb = ch.to_record_batch()
        for col, acc in (("ViewBlueprint:class_identifier", kinds),
                         ("ViewBlueprint:display_name", names)):
            if col in rb.schema.names:
                acc += [first(x) for x in rb.column(col).to_pylist() if x]
        if "ViewBlueprint:display_name" in rb.schema.names:
            for x in rb.column("ViewBlueprint:display_name").to_pylist():
                by_view[ch.entity_path] = first(x)
        if "ScalarAxis:range" in rb.schema.names:
            ranges[ch.entity_path.rsplit("/", 1)[0]] = first(rb.column("ScalarAxis:range")
                                                             .to_pylist()[0])
    return kinds, names, {by_view[k]: v for k, v in ranges.items() if k in by_view}


def test_rrd_opens_with_rrd_reader_including_its_blueprint(arm_run):
    import rerun.chunk as rc

    sc, traces, d = arm_run
    r = rc.RrdReader(d / f"{sc.name}.rrd")
    # two layouts: auto-scaled while loading, then (made active) with the ranges
    assert len(r.recordings()) == 1 and len(r.blueprints()) == 2
    kinds, names, ranges = max((_blueprint(r, b) for b in r.blueprints()),
                               key=lambda t: len(t[2]))
    assert kinds.count("3D") == len(traces)  # one robot view per variant
    assert kinds.count("TimeSeries") >= 8 + 2
    assert {"oracle", "tdo", "tdo-ia", "numdiff"} <= set(names)
    assert "z13: true vs estimate" in names
    # the ranges span the true and desired signals of the variants that did not diverge
    calm = [tr for tr in traces.values() if tr.status != "diverged"]
    assert calm and len(calm) < len(traces)
    lo, hi = ranges["link1: true vs desired"]
    y = np.concatenate([tr.y_true[:, 0] for tr in calm] + [calm[0].y_d[:, 0, 0]])
    span = y.max() - y.min()
    assert lo < y.min() < lo + 0.2 * span and hi - 0.2 * span < y.max() < hi
    wild = max(np.nanmax(np.abs(tr.z_hat)) for tr in traces.values() if tr.status == "diverged")
    zlo, zhi = ranges["z13: true vs estimate"]
    # a diverged estimate does not set the range: it is bounded by the calm variants' own
    # signals (+8 % margin; a calm variant may itself be wild: the Fig. 4 input-aware TDO
    # completes with 383 rad of tracking error since the exact reference)
    calm_max = max(float(np.nanmax(np.abs(np.concatenate([tr.z_hat.ravel(), tr.z_true.ravel()]))))
                   for tr in calm)
    assert max(abs(zlo), abs(zhi)) <= 1.1 * calm_max and wild > 0
    # and Rerun's own command-line check loads and interprets the whole file
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    exe = os.path.join(os.path.dirname(sys.executable), "rerun")
    proc = subprocess.run([exe, "rrd", "verify", str(d / f"{sc.name}.rrd")], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "verified without error" in proc.stdout + proc.stderr, (
        proc.stdout + proc.stderr)
    paths = {ch.entity_path for ch in r.stream().to_chunks()}
    for v in traces:
        assert f"/states/z13/{v}" in paths and f"/robot/{v}/link2" in paths
        assert f"/robot/{v}/link2/link2_geom" in paths


# --- Show 3: tdo-mj diff --------------------------------------------------------------------

@pytest.mark.slow
def test_diff_exit_codes(arm_run, tmp_path):
    sc, _traces, d = arm_run
    f = d / "tdo-ia.mcap"
    proc = run_cli("diff", str(f), str(f))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = run_cli("diff", str(d), str(d / f"{sc.name}.rrd"))  # folder of MCAPs vs the .rrd
    assert proc.returncode == 0, proc.stdout + proc.stderr

    tr = load(f)["tdo-ia"]
    tr.z_hat[700, 2] *= 1 + 1e-6
    mcapio.write(tmp_path / "perturbed.mcap", tr)
    proc = run_cli("diff", str(tmp_path / "perturbed.mcap"), str(f))
    assert proc.returncode == 1
    assert "z_hat[z13]" in proc.stdout and "t = 0.7 s" in proc.stdout
    proc = run_cli("diff", str(tmp_path / "perturbed.mcap"), str(f), "--rtol", "1e-5")
    assert proc.returncode == 0, proc.stdout
    proc = run_cli("diff", str(tmp_path / "perturbed.mcap"), str(f), "--signals", "u", "x")
    assert proc.returncode == 0, proc.stdout

    data = f.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    assert_one_line_error(run_cli("diff", str(tmp_path / "cut.mcap"), str(f)), "cut.mcap")
    rrd = (d / f"{sc.name}.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(rrd[: len(rrd) // 2])
    assert_one_line_error(run_cli("diff", str(f), str(tmp_path / "cut.rrd")), "cut.rrd")
    (tmp_path / "notes.mcap").write_text("not a recording\n")
    assert_one_line_error(run_cli("diff", str(tmp_path / "notes.mcap"), str(f)),
                          "not a recording")
    assert_one_line_error(run_cli("diff", str(f), str(tmp_path / "absent.mcap")), "no such")


def test_assert_traces_close_names_signal_time_and_values(arm_run):
    _sc, _traces, d = arm_run
    exp = load(d / "oracle.mcap")["oracle"]
    act = load(d / "oracle.mcap")["oracle"]
    assert_traces_close(act, exp, rtol=0, atol=0)
    act.u[1000, 1] += 1e-3
    with pytest.raises(AssertionError) as e:
        assert_traces_close(act, exp, rtol=1e-9, atol=1e-9)
    msg = str(e.value)
    assert "u[u2]" in msg and "t = 1 s" in msg and repr(float(exp.u[1000, 1]))[:8] in msg
    assert_traces_close(act, exp, signals=["x", "z_hat", "u[u1]"])


def test_view_prints_the_command_without_a_display(arm_run):
    sc, _traces, d = arm_run
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "tdo_mj", "view", str(d)], env=env,
                          capture_output=True, text=True)
    assert proc.returncode == 0 and f"{sc.name}.rrd" in proc.stdout and "rerun" in proc.stdout
    assert_one_line_error(run_cli("view", str(d / "metrics.json")), "not a recording")


def test_recording_flags(tmp_path):
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.1)
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-rrd")
    assert proc.returncode == 0, proc.stderr
    files = sorted(x.name for x in (tmp_path / "o" / "scara-tdc-paper").iterdir())
    assert files == ["metrics.json", "numdiff.mcap", "oracle.mcap", "tdo-ia.mcap", "tdo.mcap"]
    proc = run_cli("run", str(p), "--out", str(tmp_path / "o"), "--no-mcap")
    files = sorted(x.name for x in (tmp_path / "o" / "scara-tdc-paper").iterdir())
    assert files == ["metrics.json", "scara-tdc-paper.rrd"]  # the re-run replaced the folder


# --- Show 4: an interrupted run leaves whole, readable files --------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_leaves_readable_files(sig, tmp_path):
    out = tmp_path / "o"
    # A first, complete run with two variants, then a long one interrupted in its first:
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.2)
    assert run_cli("run", str(p), "--out", str(out)).returncode == 0
    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 600.0,
                       variants=[{"name": "oracle", "observer": {"kind": "oracle"}},
                                 {"name": "numdiff", "observer": {"kind": "numdiff"}}])
    proc = subprocess.Popen([sys.executable, "-m", "tdo_mj", "run", str(p), "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = out / f".scara-tdc-paper.partial-{proc.pid}"
    deadline = time.monotonic() + 120
    while not (partial / "oracle.mcap").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    sizes = {0}  # well into the run: wait for two more 1000-tick blocks, whatever the load
    while len(sizes) < 4 and time.monotonic() < deadline:
        sizes.add((partial / "oracle.mcap").stat().st_size)
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    d = out / "scara-tdc-paper"
    assert not partial.exists()
    # only this run's files: the earlier run's tdo / tdo-ia recordings are gone
    assert sorted(x.name for x in d.iterdir()) == ["metrics.json", "oracle.mcap",
                                                   "scara-tdc-paper.rrd"]
    m = load(d / "oracle.mcap")["oracle"]
    r = load(d / "scara-tdc-paper.rrd")
    assert m.status == "interrupted" and r["oracle"].status == "interrupted"
    assert 1000 < m.n_written < 600_001
    np.testing.assert_array_equal(m.t, np.arange(m.n_written) * 1e-3)
    assert np.isfinite(m.x).all() and np.isfinite(m.z_true).all()
    assert set(r) == {"oracle"}  # numdiff never started
    assert_traces_close(r["oracle"], m, rtol=0, atol=0)
    assert run_cli("diff", str(d / "oracle.mcap"), str(d / "scara-tdc-paper.rrd")).returncode == 0
    doc = json.loads((d / "metrics.json").read_text())
    assert doc["complete"] is False and doc["variants"]["oracle"]["status"] == "interrupted"


def test_long_run_buffers_are_memory_mapped(tmp_path, monkeypatch):
    """A run above trace.MEMMAP_BYTES keeps its buffers in memory-mapped files (memory
    does not grow with duration): same values, and the files go with the trace."""
    import gc

    from tdo_mj.core import runner, scenario, trace

    p = short_scenario(SCEN / "scara-tdc-paper.yaml", tmp_path, 0.3)
    ram = runner.run(scenario.load(p))
    monkeypatch.setattr(trace, "MEMMAP_BYTES", 0)
    mapped = runner.run(scenario.load(p))
    tr = mapped["tdo-ia"]
    assert isinstance(tr.x, np.memmap)
    folder = os.path.dirname(tr.x.filename)
    for v in ram:
        for sig, arr in ram[v].signals().items():
            _same_bits(np.asarray(mapped[v].signals()[sig]), arr, f"{v}.{sig}")
    del tr, mapped
    gc.collect()
    assert not os.path.exists(folder)


def test_visible_ranges_follow_the_variants_that_did_not_diverge():
    from tdo_mj.core.record.rrdio import MARGIN, visible_ranges

    ext = {"outputs/link1": {"desired": np.array([0.0, 0.5]), "a": np.array([-0.1, 0.6]),
                             "b": np.array([-300.0, 1e3])},
           "states/z13": {"a": np.array([2.0, 2.0]), "b": np.array([-1e15, 1e15])},
           "errors/estimation/z14": {"b": np.array([-1.0, 1.0])}}
    r = visible_ranges(ext, {"a": "complete", "b": "diverged"})
    pad = MARGIN * 0.7
    np.testing.assert_allclose(r["outputs/link1"], (-0.1 - pad, 0.6 + pad))
    assert r["states/z13"][0] < 2.0 < r["states/z13"][1] < 3.0  # a flat signal gets a margin
    assert "errors/estimation/z14" not in r  # only a diverged variant: auto-scaled
    # an estimation error that only an exact estimate (the oracle's, ~0) spans: auto-scaled
    r = visible_ranges({"errors/estimation/z11": {"a": np.array([-1e-13, 1e-13])}},
                       {"a": "complete"})
    assert r == {}
    # every variant diverged: the desired signal alone sets the outputs' range
    r = visible_ranges(ext, {"a": "diverged", "b": "diverged"})
    np.testing.assert_allclose(r["outputs/link1"], (-MARGIN * 0.5, 0.5 + MARGIN * 0.5))
