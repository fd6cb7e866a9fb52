"""Rerun's web viewer for a machine without a display (``tdo-mj view --web``).

Two local servers: a small HTTP server that serves just the named recordings (with the CORS
header the viewer's page needs to fetch them), and ``rerun --serve-web``, which hosts the
viewer's page and is given the recordings' URLs. The page then loads the files itself, and
the layout stored in each file (:mod:`tdo_mj.record.rrdio`) applies. Nothing is copied.
"""

import functools
import http.server
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path

from tdo_mj.errors import UserError

READY_TIMEOUT_S = 30.0  # how long rerun may take to open its port


class _Files(http.server.SimpleHTTPRequestHandler):
    """Serves ``/<i>/<name>`` for the i-th allowed file, nothing else."""

    def __init__(self, *a, files: list[Path], **kw):
        self.files = files
        super().__init__(*a, **kw)

    def translate_path(self, path: str) -> str:
        parts = urllib.parse.urlsplit(path).path.strip("/").split("/")
        if len(parts) == 2 and parts[0].isdigit() and int(parts[0]) < len(self.files):
            f = self.files[int(parts[0])]
            if urllib.parse.unquote(parts[1]) == f.name:
                return str(f)
        return "/nonexistent"

    def do_GET(self) -> None:
        served = self.translate_path(self.path) != "/nonexistent"
        super().do_GET()
        if served:  # a named recording, sent whole
            with self.server.lock:
                self.server.sent += 1

    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, *a) -> None:  # quiet: the command prints what matters
        pass


def free_port(host: str) -> int:
    """out: a TCP port free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _wait_open(host: str, port: int, proc: subprocess.Popen) -> None:
    t_end = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise UserError(f"rerun --serve-web exited with {proc.returncode} "
                            f"(port {port} in use?)")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise UserError(f"rerun --serve-web did not open port {port} in {READY_TIMEOUT_S:.0f} s")


def rerun_exe() -> list[str]:
    """out: the command that starts this environment's Rerun viewer."""
    exe = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "rerun"]


class WebViewer:
    """in: recordings (.rrd or .mcap), the address to listen on, the viewer's port (0: a free
    one).  out: ``url`` — the page that opens them all in Rerun's web viewer — while open.
    ``sent()``: how many file requests were answered in full. A context manager;
    ``close()`` stops both servers. The page fetches the files from the file server's own
    port: a browser on another machine needs both ports (:attr:`ports`)."""

    def __init__(self, files: list[Path], host: str = "127.0.0.1", port: int = 0):
        self.files = [Path(f).resolve() for f in files]
        self.host = host
        if not 0 <= port <= 65535:
            raise UserError(f"--port: expected 0 … 65535, got {port}")
        handler = functools.partial(_Files, files=self.files)
        try:
            self.http = http.server.ThreadingHTTPServer((host, 0), handler)
            if port:  # taken by another process: say so now, not after rerun failed
                socket.create_server((host, port)).close()
        except OSError as e:
            raise UserError(f"--host {host} / --port {port}: {e.strerror or e}") from None
        self.http.sent, self.http.lock = 0, threading.Lock()  # responses completed
        threading.Thread(target=self.http.serve_forever, daemon=True).start()
        hp = self.http.server_address[1]
        # the address the page is given (a browser elsewhere reaches this machine by name)
        shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
        self.file_urls = [f"http://{shown}:{hp}/{i}/{urllib.parse.quote(f.name)}"
                          for i, f in enumerate(self.files)]
        self.port = port or free_port(host)
        cmd = [*rerun_exe(), "--serve-web", "--web-viewer-port", str(self.port), "--bind", host,
               *self.file_urls]
        # its own process group: `rerun` may be a wrapper that starts the viewer binary
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     env={**os.environ, "RERUN_ANALYTICS": "0"},
                                     start_new_session=True)
        try:
            _wait_open(shown, self.port, self.proc)
            time.sleep(0.2)
            if self.proc.poll() is not None:  # the port answered, but not for our viewer
                raise UserError(f"rerun --serve-web exited with {self.proc.returncode}")
        except BaseException:
            self.close()
            raise
        self.ports = (self.port, hp)
        query = "&".join(f"url={urllib.parse.quote(u, safe='')}" for u in self.file_urls)
        self.url = f"http://{shown}:{self.port}/?{query}"

    def sent(self) -> int:
        with self.http.lock:
            return self.http.sent

    def close(self) -> None:
        """Stops the viewer's whole process group and the file server."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(5)
                break
            except subprocess.TimeoutExpired:
                continue
        self.http.shutdown()
        self.http.server_close()

    def __enter__(self) -> "WebViewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                 "--ignore-gpu-blocklist"]  # WebGL without a GPU: Chromium's software path


def chromium() -> str:
    """out: the system's Chromium (from the package manager), or UserError."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        raise UserError("--screenshot: needs the system's Chromium (e.g. apt-get install "
                        "chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        raise UserError("--screenshot: needs playwright (pip install playwright; its own "
                        "browser download is not needed)") from None
    return exe


def _digest(png: bytes) -> bytes:
    """out: a fingerprint of a screenshot (equal when the picture is the same, pixel for
    pixel)."""
    import hashlib

    return hashlib.sha1(png).digest()


def capture(w: WebViewer, size: tuple[int, int] = (1400, 900), limit_s: float = 300.0,
            measure=_digest, ready=lambda m: True, every_ms: int = 4000) -> tuple[bytes, list]:
    """in: a serving viewer, the page size, a bound on the wait, ``measure(png)`` and
    ``ready(measure)``.  out: (the last screenshot, every measure taken). Opens the page in
    headless Chromium, waits until the recordings were sent in full, then screenshots every
    ``every_ms`` until three successive measures are equal and ready (the viewer has
    loaded and drawn everything) or ``limit_s`` passes (:func:`settled` then says False)."""
    from playwright.sync_api import sync_playwright

    t_end = time.monotonic() + limit_s
    with sync_playwright() as p:
        b = launch(p)
        try:
            page = b.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(w.url)
            while time.monotonic() < t_end and w.sent() < len(w.files):
                page.wait_for_timeout(500)
            seen: list = []
            while True:
                page.wait_for_timeout(every_ms)
                png = page.screenshot(timeout=120_000)
                seen.append(measure(png))
                if settled(seen, ready) or time.monotonic() > t_end:
                    return png, seen
        finally:
            b.close()


def launch(p):
    """in: a started playwright.  out: headless Chromium (the system's) launched in it;
    UserError (one line) when it does not start (e.g. too little address space,
    ``ulimit -v``): playwright's first line and how the browser exited."""
    from playwright.sync_api import Error

    exe = chromium()
    try:
        return p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
    except Error as e:
        raise UserError(f"--screenshot: {exe} did not start: {_why(str(e))}{_limited()}") \
            from None


def _limited() -> str:
    """out: a note when this process's address space is capped (Chromium reserves far more
    than it uses: under ``ulimit -v 6000000`` it dies at launch), else ""."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return "" if soft == resource.RLIM_INFINITY else (
        f"; the address space is capped at {soft / 2**30:.3g} GiB (ulimit -v), too little "
        f"for Chromium")


def _why(message: str) -> str:
    """out: a playwright error's first line, with the browser's exit when it names one."""
    lines = [ln.strip() for ln in message.splitlines() if ln.strip()] or ["no reason given"]
    exit_ = next((ln.split("process did exit:", 1)[1].strip(" >") for ln in lines
                  if "process did exit:" in ln), None)
    return lines[0][:200] + (f" (the browser exited: {exit_})" if exit_ else "")


def settled(seen: list, ready=lambda m: True) -> bool:
    """out: whether the last three measures are equal and ready."""
    return len(seen) >= 3 and seen[-1] == seen[-2] == seen[-3] and ready(seen[-1])
