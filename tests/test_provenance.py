"""[portable] Every artefact records the versions and the machine it was made on
(tdo_mj.base.provenance), and the lock file holds one version per package within pyproject's
ranges (issue portable, item 1)."""

import json
import re
import tomllib

import pytest
from conftest import ROOT, short_scenario

from tdo_mj.apps import service
from tdo_mj.base import provenance
from tdo_mj.core.record import load, mcapio

LOCK = ROOT / "requirements" / "lock.txt"


@pytest.fixture(scope="module")
def scara_run(tmp_path_factory):
    """A 50 ms SCARA run written to a temporary folder (MCAP, RRD and metrics.json)."""
    tmp = tmp_path_factory.mktemp("prov")
    p = short_scenario(ROOT / "scenarios" / "scara-tdc-paper.yaml", tmp, 0.05)
    sc, traces, _ = service.run_scenario(p, tmp / "out", progress=False)
    return sc, traces, tmp / "out" / sc.name


@pytest.mark.parametrize("fmt", ["mcap", "rrd"])
def test_a_recording_gives_back_the_fingerprint_it_was_made_with(scara_run, fmt):
    sc, traces, d = scara_run
    back = load(d / f"{sc.name}.rrd") if fmt == "rrd" else load(d)
    assert set(back) == set(traces)
    for tr in back.values():
        fp = tr.meta["fingerprint"]
        assert isinstance(fp, dict) and fp == provenance.fingerprint()
        assert {"mujoco", "numpy", "cpu", "blas_core", "numpy_simd"} <= set(fp)
        assert tr.meta["mujoco_version"] == fp["mujoco"]  # the old keys stay


def test_a_recording_without_a_fingerprint_loads_with_an_empty_one(scara_run, tmp_path):
    _, _, d = scara_run
    tr = mcapio.read(d / "oracle.mcap")
    again = tmp_path / "again.mcap"
    mcapio.write(again, tr)  # a loaded trace written back keeps its fingerprint
    assert load(again)["oracle"].meta["fingerprint"] == provenance.fingerprint()
    old = {k: v for k, v in tr.meta.items() if k != "fingerprint"}
    old = {k: v if isinstance(v, str) else repr(v) for k, v in old.items()}
    mcapio.write(tmp_path / "old.mcap", tr, header=old)  # as written before fingerprints
    assert load(tmp_path / "old.mcap")["oracle"].meta["fingerprint"] == {}
    assert provenance.parse("not json") == {} and provenance.parse(None) == {}


def test_metrics_json_records_the_fingerprint(scara_run):
    _, _, d = scara_run
    doc = json.loads((d / "metrics.json").read_text())
    assert doc["versions"] == provenance.fingerprint()
    assert {"tdo_mj", "mujoco", "python"} <= set(doc["versions"])  # the keys it had before


def test_a_figure_carries_the_fingerprint(tmp_path):
    pytest.importorskip("matplotlib")
    from PIL import Image

    from tdo_mj.apps.reproduce.figures import plt, save

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    with Image.open(save(fig, tmp_path / "f.png", "a figure")) as im:
        text = im.text
    assert json.loads(text["tdo_mj.fingerprint"]) == provenance.fingerprint()
    assert text["Source"] == provenance.summary()


def test_lock_differences_names_what_is_not_as_pinned(tmp_path):
    import numpy as np

    lock = tmp_path / "lock.txt"
    lock.write_text(f"# a comment\nnumpy=={np.__version__}\n    # via x\nmujoco==0.0.1\n"
                    "colorama==0.4.6 ; sys_platform == 'nonesuch'\nno-such-package==1.0\n")
    assert provenance.lock_differences(str(lock)) == [
        f"mujoco: 0.0.1 → {provenance.fingerprint()['mujoco']}",
        "no-such-package: 1.0 → not installed"]


def _requirements() -> list[str]:
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = proj["optional-dependencies"]
    return proj["dependencies"] + extras["test"] + extras["report"]


def test_the_lock_pins_every_dependency_within_pyprojects_ranges():
    from packaging.requirements import Requirement

    pins = {}
    for line in LOCK.read_text().splitlines():
        if m := re.match(r"^([A-Za-z0-9_.-]+)==(\S+)", line):
            name = re.sub(r"[-_.]+", "-", m.group(1)).lower()
            assert name not in pins, f"{name} pinned twice: the lock forks by Python version"
            pins[name] = m.group(2)
    for spec in _requirements():
        req = Requirement(spec)
        name = re.sub(r"[-_.]+", "-", req.name).lower()
        assert name in pins, f"{name} is not in {LOCK.name}: run bash requirements/relock"
        assert req.specifier.contains(pins[name], prereleases=True), (spec, pins[name])
    for spec in (ROOT / "pyproject.toml").read_text().split("dependencies = [", 1)[1:]:
        # compatible ranges for library users: every core dependency has a lower and an
        # upper bound, none an exact pin
        for dep in re.findall(r'"([^"]+)"', spec.split("]", 1)[0]):
            assert ">=" in dep and "<" in dep and "==" not in dep, dep
    assert "bash requirements/relock" in LOCK.read_text().splitlines()[1]
