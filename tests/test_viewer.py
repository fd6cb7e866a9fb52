"""[daily-use] `tdo-mj view --web` in a real browser: a short recording of the Fig. 2 case
(true states complete; the TDO, input-aware TDO and numerical differentiation diverge) is
served by tdo_mj.apps.viewer to Rerun's web viewer, loaded in headless Chromium (the system's,
driven by Playwright) and checked from screenshots: the stored views rendered (the robots'
links in the 3D views) and the plots' y ranges follow the true and desired signals rather
than the diverged traces. A control run with the ranges removed shows the check can fail."""

import os
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, short_scenario

SCEN = ROOT / "scenarios" / "flexarm-iolc-paper.yaml"
VIEW = (1400, 900)


def _need_browser():
    from tdo_mj.apps.viewer import chromium
    from tdo_mj.base.errors import UserError

    try:
        chromium()
    except UserError as e:
        if os.environ.get("CI"):  # .ci/run installs both
            pytest.fail(str(e))
        pytest.skip(str(e))


def _near(img: np.ndarray, rgb, tol: int = 30) -> np.ndarray:
    return (np.abs(img[..., :3].astype(int) - np.asarray(rgb)) <= tol).all(axis=-1)


def _metrics(png: bytes, link_rgb) -> tuple[int, int]:
    """out: (rows of link 1's plot — the first view of the outputs tab, top left of the
    signal half — that hold the first variant's colour: a curve that fills its plot spans
    many rows, one flattened by a far range a few; pixels of the robot links' colour in the
    3D half)."""
    import io

    import matplotlib.image as mpimg

    img = (mpimg.imread(io.BytesIO(png)) * 255).astype(np.uint8)
    h, w = img.shape[:2]
    left = img[int(0.1 * h):int(0.48 * h), int(0.15 * w):int(0.34 * w)]
    right = img[:, w // 2:]
    c = left[..., :3].astype(int)  # the first variant's blue, anti-aliased lighter or not
    blue = (c[..., 2] - c[..., 0] > 50) & (c[..., 2] - c[..., 1] > 15)
    return int(blue.any(axis=1).sum()), int(_near(right, link_rgb).sum())


def _look(w, link_rgb) -> tuple[int, int, bytes]:
    """out: the metrics and the screenshot once the viewer settled (the 3D views drawn)."""
    from tdo_mj.apps.viewer import capture

    png, seen = capture(w, VIEW, measure=lambda png: _metrics(png, link_rgb),
                        ready=lambda m: m[1] > 200)
    return (*seen[-1], png)


def _link_rgb():
    import mujoco

    from tdo_mj.core.record.geometry import shapes

    m = mujoco.MjModel.from_xml_path(str(ROOT / "assets" / "flexarm.xml"))
    s = next(s for s in shapes(m) if s.body == "link1")
    return (s.rgba[:3] * 255).round()


def _record(tmp_path, name: str):
    from tdo_mj.apps import service

    d = tmp_path / name
    d.mkdir()
    service.run_scenario(short_scenario(SCEN, d, 0.6), d / "out", progress=False, mcap=False)
    return next((d / "out").glob("*/*.rrd"))


@pytest.mark.slow
def test_web_viewer_shows_the_stored_views_with_ranges_from_true_and_desired(tmp_path,
                                                                               monkeypatch):
    _need_browser()
    from tdo_mj.apps.viewer import WebViewer
    from tdo_mj.core.record import rrdio

    rrd = _record(tmp_path, "ranged")
    t = rrdio.read(rrd)
    assert t["oracle"].status == "complete" and t["numdiff"].status == "diverged"
    link = _link_rgb()
    with WebViewer([rrd]) as w:
        rows, robot_px, png = _look(w, link)
    shots = Path(os.environ.get("TDO_MJ_SHOTS", tmp_path))  # to look at them
    (shots / "viewer-ranged.png").write_bytes(png)
    # the control: the same run with the layout's ranges removed (auto-scaled plots)
    monkeypatch.setattr(rrdio, "visible_ranges", lambda *a: {})
    with WebViewer([_record(tmp_path, "auto")]) as w:
        rows_auto, robot_auto, png_auto = _look(w, link)
    (shots / "viewer-auto.png").write_bytes(png_auto)
    assert robot_px > 200 and robot_auto > 200, (robot_px, robot_auto)  # 3D views drawn
    # the true-state step fills link 1's plot with the stored range (measured: 304 of its
    # 342 rows) and is a flat line under the diverged traces' range without it (13)
    assert rows > 150 and rows > 4 * rows_auto, (rows, rows_auto)


@pytest.mark.slow
def test_view_web_serves_the_file_prints_the_url_and_stops_cleanly(tmp_path):
    """`tdo-mj view --web` (no browser needed): the printed URL's page answers, the file URL
    in it gives the recording's bytes with the CORS header the page needs (its origin), and
    SIGINT stops both servers (no viewer process left listening)."""
    import signal
    import socket
    import subprocess
    import sys
    import urllib.parse
    import urllib.request

    rrd = _record(tmp_path, "web")
    proc = subprocess.Popen([sys.executable, "-m", "tdo_mj", "view", "--web", str(rrd)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("Rerun's web viewer")
        url = proc.stdout.readline().strip()
        page = urllib.parse.urlsplit(url)
        file_url = urllib.parse.parse_qs(page.query)["url"][0]
        origin = f"{page.scheme}://{page.netloc}"  # the viewer's page may read it, only it
        req = urllib.request.Request(file_url, headers={"Origin": origin})
        with urllib.request.urlopen(req, timeout=30) as r:
            assert r.headers["Access-Control-Allow-Origin"] == origin
            assert r.read() == rrd.read_bytes()
        with urllib.request.urlopen(f"{page.scheme}://{page.netloc}/", timeout=30) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        with pytest.raises(urllib.error.HTTPError):  # nothing but the named recordings
            urllib.request.urlopen(file_url.rsplit("/", 1)[0] + "/etc", timeout=30)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and "stopped" in out and "Traceback" not in err, err
    with pytest.raises(OSError):
        socket.create_connection((page.hostname, page.port), timeout=2).close()
