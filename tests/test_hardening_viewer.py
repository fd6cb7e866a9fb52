"""[hardening] The web viewer's servers (issue 21): each defect reproduced first. No browser:
the recordings served are small stand-ins (a Rerun file's magic and filler), since only the
bytes served matter here; tests/test_viewer.py loads real ones in Chromium."""

import os
import signal
import socket
import subprocess
import sys
import threading
import urllib.error
import urllib.parse
import urllib.request
from contextlib import contextmanager

import pytest
from conftest import assert_one_line_error, run_cli

from tdo_mj.apps import viewer
from tdo_mj.core.record.diff import MCAP_MAGIC, RRD_MAGIC

GUARD_S = 60  # a bound on waits that must end long before it (a hang guard, not a measure)


def _fake(path, size: int = 4096, magic: bytes = RRD_MAGIC):
    path.write_bytes(magic + bytes(range(256)) * (size // 256))
    return path


@contextmanager
def _server(tmp_path, *names: str, size: int = 4096):
    """out: (a running FileServer of fake recordings, their bytes)."""
    files = [_fake(tmp_path / n, size) for n in names or ("a.rrd",)]
    s = viewer.FileServer(files, "127.0.0.1", viewer_port=1234)
    try:
        yield s, [f.read_bytes() for f in files]
    finally:
        s.close()


def _raw(port: int, request: bytes, family=socket.AF_INET, host="127.0.0.1") -> bytes:
    """out: the whole response to a raw HTTP request."""
    with socket.create_connection((host, port), timeout=GUARD_S) as c:
        c.sendall(request)
        out = b""
        while chunk := c.recv(65536):
            out += chunk
    return out


def _get(url: str, **headers) -> urllib.response.addinfourl:
    return urllib.request.urlopen(urllib.request.Request(url, headers=headers),
                                  timeout=GUARD_S)


def _status(url: str, **headers) -> int:
    try:
        with _get(url, **headers) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def _quiet_until_idle(s: viewer.FileServer) -> None:
    """Waits until the server holds no connection (every handler has finished)."""
    ev = threading.Event()
    for _ in range(GUARD_S * 20):
        with s.lock:
            if not s.conns:
                return
        ev.wait(0.05)
    raise AssertionError(f"connections still open: {len(s.conns)}")


# --- defect 5: idle connections ---------------------------------------------------------

def test_many_idle_connections_hold_bounded_threads_and_a_real_request_still_succeeds(
        tmp_path):
    """Each connection had its own thread with no timeout: ~420 idle sockets locked real
    clients out. Now at most MAX_CONNECTIONS are kept (an idle one makes way)."""
    with _server(tmp_path) as (s, [data]):
        before = threading.active_count()
        idle = [socket.create_connection(("127.0.0.1", s.port)) for _ in
                range(4 * viewer.MAX_CONNECTIONS)]
        try:
            with _get(s.urls[0]) as r:
                assert r.read() == data
            assert threading.active_count() - before <= viewer.MAX_CONNECTIONS + 1
        finally:
            for c in idle:
                c.close()


def test_an_idle_connection_is_closed(tmp_path, monkeypatch):
    monkeypatch.setattr(viewer, "IDLE_TIMEOUT_S", 0.2)
    with _server(tmp_path) as (s, _), socket.create_connection(("127.0.0.1", s.port)) as c:
        c.settimeout(GUARD_S)
        assert c.recv(1) == b""  # the server hung up (before: it waited for ever)


# --- defect 18: tracebacks ---------------------------------------------------------------

def test_a_non_ascii_digit_in_the_path_is_a_404_without_a_traceback(tmp_path, capfd):
    with _server(tmp_path) as (s, _):
        for path in (b"/\xb2/a.rrd", b"/\xd9\xa0/a.rrd", b"/0/a.rrd", b"/%ff/%00"):
            out = _raw(s.port, b"GET " + path + b" HTTP/1.0\r\nHost: 127.0.0.1:%d\r\n\r\n"
                       % s.port)
            assert out[:12] in (b"HTTP/1.0 404", b"HTTP/1.0 400"), (path, out[:80])
        _quiet_until_idle(s)
    assert capfd.readouterr().err == ""


def test_a_client_hanging_up_mid_file_prints_nothing(tmp_path, capfd):
    with _server(tmp_path, size=64 << 20) as (s, _):
        for _ in range(3):
            c = socket.create_connection(("127.0.0.1", s.port), timeout=GUARD_S)
            u = urllib.parse.urlsplit(s.urls[0])
            c.sendall(f"GET {u.path} HTTP/1.0\r\nHost: {u.netloc}\r\n\r\n".encode())
            assert c.recv(4096).startswith(b"HTTP/1.0 200")
            c.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\0\0\0\0\0\0\0")
            c.close()  # a reset, mid-file
        _quiet_until_idle(s)
        assert s.sent() == 0
    assert capfd.readouterr().err == ""


# --- defect 19: what is served -----------------------------------------------------------

def test_refused_urls_touch_no_file(tmp_path, monkeypatch):
    """A refused URL became the path /nonexistent, which a chroot could fill."""
    with _server(tmp_path) as (s, _):
        touched = []
        for name in ("open", "stat", "lstat", "listdir", "scandir"):
            real = getattr(os, name)
            monkeypatch.setattr(os, name, lambda *a, _r=real, **k: touched.append(a) or
                                _r(*a, **k))
        base = s.urls[0].rsplit("/", 3)[0]
        token = s.urls[0].rsplit("/", 3)[1]
        for path in ("/nonexistent", "/etc/passwd", "/0/a.rrd", f"/{token}/0/b.rrd",
                     f"/{token}/1/a.rrd", f"/{token}/0/../a.rrd", f"/{token}/0/"):
            assert _status(base + path) == 404, path
        monkeypatch.undo()
        assert touched == []


def test_a_recording_swapped_for_a_symlink_after_start_is_not_followed(tmp_path):
    secret = tmp_path / "secret"
    secret.write_bytes(b"not yours")
    with _server(tmp_path) as (s, [data]):
        (tmp_path / "a.rrd").unlink()
        (tmp_path / "a.rrd").symlink_to(secret)
        with _get(s.urls[0]) as r:
            assert r.read() == data  # what was named at start, never the link's target


# --- defect 20: who may read -------------------------------------------------------------

def test_only_the_viewer_page_may_read_across_origins(tmp_path):
    with _server(tmp_path) as (s, [data]):
        url = s.urls[0]
        for origin in ("http://127.0.0.1:1234", "http://localhost:1234"):
            with _get(url, Origin=origin) as r:
                assert r.headers["Access-Control-Allow-Origin"] == origin
                assert r.read() == data
        for origin in ("http://evil.example:1234", "http://127.0.0.1:8080", "null",
                       "https://127.0.0.1:1234"):
            assert _status(url, Origin=origin) == 403, origin
        with _get(url) as r:  # no Origin (curl, a download): no CORS header at all
            assert "Access-Control-Allow-Origin" not in r.headers


@pytest.mark.parametrize("host", ["evil.example:{p}", "attacker.127.0.0.1.nip.io:{p}",
                                  "127.0.0.1:1", "localhost.:{p}", ""])
def test_a_foreign_host_header_is_refused(tmp_path, host):
    """DNS rebinding: a page of evil.example resolved to 127.0.0.1 is same-origin with the
    server, so only the Host header tells."""
    with _server(tmp_path) as (s, _):
        path = urllib.parse.urlsplit(s.urls[0]).path.encode()
        hdr = f"Host: {host.format(p=s.port)}\r\n".encode() if host else b""
        out = _raw(s.port, b"GET " + path + b" HTTP/1.0\r\n" + hdr + b"\r\n")
        assert out.startswith(b"HTTP/1.0 403"), out[:80]
        for ok in (f"localhost:{s.port}", f"127.0.0.1:{s.port}"):
            out = _raw(s.port, b"GET " + path + b" HTTP/1.0\r\nHost: " + ok.encode() +
                       b"\r\n\r\n")
            assert out.startswith(b"HTTP/1.0 200"), out[:80]


# --- the command: defects 6, 23 -----------------------------------------------------------

@contextmanager
def _view_web(tmp_path, *opts: str):
    """out: (the `tdo-mj view --web` process, its page URL, its file URL) once it prints."""
    rec = _fake(tmp_path / "run.rrd")
    proc = subprocess.Popen([sys.executable, "-m", "tdo_mj", "view", "--web", str(rec), *opts],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    page = None
    try:
        first = proc.stdout.readline()
        assert first.startswith("Rerun's web viewer"), (first, proc.stderr.read()
                                                        if proc.poll() is not None else "")
        page = urllib.parse.urlsplit(proc.stdout.readline().strip())
        yield proc, page, urllib.parse.parse_qs(page.query)["url"][0]
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=GUARD_S)
        if page:
            _kill_leftovers(page.port)


def _kill_leftovers(port: int) -> None:
    """Stops any rerun left serving ``port`` (the defect: it outlived its parent)."""
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
        except OSError:
            continue
        if b"--serve-web" in cmd and str(port).encode() in cmd:
            os.kill(int(pid), signal.SIGKILL)


def _listening(host: str, port: int) -> bool:
    try:
        socket.create_connection((host, port), timeout=2).close()
        return True
    except OSError:
        return False


def _gone(host: str, port: int) -> bool:
    """out: whether the port stops answering (waits up to GUARD_S)."""
    ev = threading.Event()
    for _ in range(GUARD_S * 5):
        if not _listening(host, port):
            return True
        ev.wait(0.2)
    return False


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM])
def test_a_hangup_or_terminate_stops_both_servers(tmp_path, sig):
    with _view_web(tmp_path) as (proc, page, _):
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 0 and "Traceback" not in err, err
        assert not _listening(page.hostname, page.port)  # rerun stopped before we exited


def test_a_killed_view_leaves_no_rerun_listening(tmp_path):
    """SIGKILL: the parent cannot clean up; rerun's watchdog sees the pipe close."""
    with _view_web(tmp_path) as (proc, page, _):
        assert _listening(page.hostname, page.port)
        proc.kill()
        proc.wait(GUARD_S)
        assert _gone(page.hostname, page.port)


@pytest.mark.parametrize("host", ["::1", "::"])
def test_view_web_listens_on_ipv6(tmp_path, host):
    with _view_web(tmp_path, "--host", host) as (_, page, file_url):
        u = urllib.parse.urlsplit(file_url)
        assert page.hostname == u.hostname == ("::1" if host == "::1" else socket.gethostname())
        with _get(f"http://[::1]:{u.port}{u.path}") as r:  # "::" takes IPv6 (and IPv4)
            assert r.read() == (tmp_path / "run.rrd").read_bytes()
        assert _listening("::1", page.port)


@pytest.mark.parametrize("host, needle", [("", "expected an address"),
                                          ("   ", "expected an address"),
                                          ("no.such.host.invalid", "not an address")])
def test_a_bad_host_says_what_is_wrong_with_it(tmp_path, host, needle):
    proc = run_cli("view", "--web", "--host", host, str(_fake(tmp_path / "r.rrd")),
                   timeout=GUARD_S)
    assert_one_line_error(proc, "--host", needle)
    assert "port" not in proc.stderr


# --- defect 27: MCAP in Rerun ------------------------------------------------------------

@pytest.mark.parametrize("web", [[], ["--web"], ["--print"]])
def test_view_of_an_mcap_points_at_the_rrd(tmp_path, web):
    """Rerun 0.41 loads our .mcap as protobuf channels it draws nothing of (an empty
    viewport): the command says so and names the run's .rrd instead."""
    mcap = _fake(tmp_path / "oracle.mcap", magic=MCAP_MAGIC)
    _fake(tmp_path / "run.rrd")
    assert_one_line_error(run_cli("view", *web, str(mcap), timeout=GUARD_S), "oracle.mcap",
                          str(tmp_path / "run.rrd"))
    (tmp_path / "run.rrd").unlink()  # a folder of .mcap only
    assert_one_line_error(run_cli("view", *web, str(tmp_path), timeout=GUARD_S), ".rrd")
