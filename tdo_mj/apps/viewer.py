"""Rerun's web viewer for a machine without a display (``tdo-mj view --web``).

Two local servers: a small HTTP server that serves just the named recordings, and
``rerun --serve-web``, which hosts the viewer's page and is given the recordings' URLs. The
page then loads the files itself, and the layout stored in each file
(:mod:`tdo_mj.core.record.rrdio`) applies. Nothing is copied.

The file server answers only ``GET``/``HEAD`` of the exact URLs it printed — a random token,
the file's index and name — from file descriptors opened at start (a file swapped or
symlinked later is not followed), refuses every other path without touching the filesystem,
accepts only its own ``Host`` names (no DNS rebinding) and lets only the viewer's page read
across origins (``Access-Control-Allow-Origin`` is that page's origin, never ``*``). It keeps
at most :data:`MAX_CONNECTIONS` connections (the oldest idle one makes way for a new one) and
closes one that sends no request for :data:`IDLE_TIMEOUT_S` or takes nothing of a file for
:data:`SEND_TIMEOUT_S`. ``rerun`` runs under a watchdog that stops it
when this process ends in any way, SIGKILL included (it reads a pipe only we hold open).
"""

import http.server
import ipaddress
import os
import secrets
import shutil
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path

from tdo_mj.base.errors import UserError

READY_TIMEOUT_S = 30.0  # how long rerun may take to open its port
MAX_CONNECTIONS = 32  # open connections the file server keeps at once
IDLE_TIMEOUT_S = 20.0  # a connection that sends no request this long is closed
SEND_TIMEOUT_S = 120.0  # and one that takes nothing of a file this long (a busy browser)
CHUNK = 1 << 20  # bytes read and sent at a time
WILDCARDS = ("0.0.0.0", "::")


def address(host: str) -> tuple[socket.AddressFamily, str]:
    """in: ``--host`` (an IP address or a name of this machine).  out: (its address family,
    the IP literal to bind), or UserError saying what is wrong with it."""
    if not host.strip():
        raise UserError(f"--host: expected an address to listen on (127.0.0.1, ::1, 0.0.0.0, "
                        f"::), got {host!r}")
    try:
        fam, _, _, _, sa = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as e:
        raise UserError(f"--host {host}: not an address or a known name "
                        f"({getattr(e, 'strerror', None) or e})") from None
    return fam, sa[0]


def _bracket(ip: str) -> str:
    """out: ``ip`` as a URL's host (IPv6 in brackets)."""
    return f"[{ip}]" if ":" in ip else ip


def _netloc(ip: str, port: int) -> str:
    return f"{_bracket(ip)}:{port}"


def _names(ip: str) -> set[str]:
    """out: the host names a browser may use for a server bound to ``ip`` (lower case; IPv6
    in brackets): loopback, the address itself and, bound to every interface, this
    machine's names and addresses."""
    names = {"localhost", "127.0.0.1", "[::1]", _bracket(ip)}
    if ip in WILDCARDS:
        for n in {socket.gethostname(), socket.getfqdn()}:
            names.add(n.lower())
            try:
                names |= {_bracket(a[4][0]) for a in socket.getaddrinfo(n, None)}
            except OSError:
                pass
    return names


def _split(netloc: str) -> tuple[str, int | None]:
    """out: (host in lower case, IPv6 in brackets; port or None) of a Host header's value."""
    u = urllib.parse.urlsplit(f"//{netloc}")
    try:
        host, port = u.hostname or "", u.port
    except ValueError:
        return "", None
    return _bracket(host), port


class FileServer(http.server.ThreadingHTTPServer):
    """in: recordings, the address to bind (:func:`address`), the viewer page's port.
    out: a running server (``port``, ``urls``: one per recording, ``sent()``: responses
    completed); ``close()`` stops it and hangs up every connection."""

    daemon_threads = True
    request_queue_size = 128  # connections the kernel queues before we accept them

    def __init__(self, files: list[Path], host: str, viewer_port: int):
        self.address_family, ip = address(host)
        self.fds = [_open(f) for f in files]
        try:
            super().__init__((ip, 0), _Files)
        except OSError:
            self._close_fds()
            raise
        self.names = _names(ip)
        self.viewer_port = viewer_port
        self.conns: dict[socket.socket, bool] = {}  # open connection: busy sending a file
        self.lock, self.n_sent = threading.Lock(), 0
        token, shown = secrets.token_urlsafe(16), _shown(ip)
        paths = [f"/{token}/{i}/{f.name}" for i, f in enumerate(files)]
        self.routes = dict(zip(paths, self.fds, strict=True))
        self.urls = [f"http://{_netloc(shown, self.port)}{urllib.parse.quote(p)}"
                     for p in paths]
        threading.Thread(target=self.serve_forever, daemon=True).start()

    @property
    def port(self) -> int:
        return self.server_address[1]

    def server_bind(self) -> None:
        if self.address_family == socket.AF_INET6 and self.server_address[0] == "::":
            self.socket.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)  # and IPv4
        super().server_bind()

    def process_request(self, request, client_address) -> None:
        with self.lock:
            if len(self.conns) >= MAX_CONNECTIONS:
                idle = next((c for c, busy in self.conns.items() if not busy), None)
                if idle is None:  # every one is sending a file: this one waits no turn
                    request.close()
                    return
                del self.conns[idle]
                _hang_up(idle)
            self.conns[request] = False
        super().process_request(request, client_address)

    def shutdown_request(self, request) -> None:
        with self.lock:
            self.conns.pop(request, None)
        super().shutdown_request(request)

    def viewer_origin(self, origin: str) -> bool:
        """out: whether ``origin`` (an Origin header) is the viewer page's."""
        scheme, _, netloc = origin.partition("://")
        host, port = _split(netloc)
        return scheme == "http" and port == self.viewer_port and host in self.names

    def busy(self, conn: socket.socket, flag: bool) -> None:
        with self.lock:
            if conn in self.conns:
                self.conns[conn] = flag

    def count_sent(self) -> None:
        with self.lock:
            self.n_sent += 1

    def sent(self) -> int:
        with self.lock:
            return self.n_sent

    def handle_error(self, request, client_address) -> None:
        e = sys.exc_info()[1]
        if not isinstance(e, OSError):  # a client hanging up or timing out is not news
            print(f"tdo-mj: view: a request failed: {type(e).__name__}: {e}", file=sys.stderr)

    def close(self) -> None:
        self.shutdown()
        self.server_close()
        with self.lock:
            for c in self.conns:
                _hang_up(c)
        self._close_fds()

    def _close_fds(self) -> None:
        for fd in self.fds:
            os.close(fd)
        self.fds = []


def _open(f: Path) -> int:
    """out: a read-only descriptor of the recording ``f`` names now (UserError if none)."""
    try:
        fd = os.open(f, os.O_RDONLY)
    except OSError as e:
        raise UserError(f"{f}: {e.strerror}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UserError(f"{f}: not a regular file")
    return fd


def _hang_up(conn: socket.socket) -> None:
    try:
        conn.shutdown(socket.SHUT_RDWR)  # its handler's read or write returns at once
    except OSError:
        pass


def _shown(ip: str) -> str:
    """out: the host the URLs name (a browser elsewhere reaches this machine by name)."""
    return socket.gethostname() if ip in WILDCARDS else ip


class _Files(http.server.BaseHTTPRequestHandler):
    """in: ``GET``/``HEAD`` of one of the server's ``routes``.  out: that recording's bytes
    from its descriptor; 403 for a Host or Origin not the server's own, 404 for any other
    path (nothing on disk is looked up)."""

    server: FileServer

    def setup(self) -> None:
        self.timeout = IDLE_TIMEOUT_S
        super().setup()

    def do_GET(self) -> None:
        self._answer(body=True)

    def do_HEAD(self) -> None:
        self._answer(body=False)

    def _answer(self, body: bool) -> None:
        s, origin = self.server, self.headers.get("Origin")
        host, port = _split(self.headers.get("Host", ""))
        if port != s.port or (host not in s.names and not _is_ip(host)):
            return self.send_error(403, "not this server's host name")
        if origin is not None and not s.viewer_origin(origin):
            return self.send_error(403, "only the viewer's page may read these files")
        fd = s.routes.get(urllib.parse.unquote(urllib.parse.urlsplit(self.path).path))
        if fd is None:
            return self.send_error(404)
        size = os.fstat(fd).st_size
        self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(size))
        if origin:
            self.send_header("Access-Control-Allow-Origin", origin)
            self.send_header("Vary", "Origin")
        self.end_headers()
        if body:
            s.busy(self.connection, True)
            self.connection.settimeout(SEND_TIMEOUT_S)
            self._copy(fd, size)
            s.count_sent()

    def _copy(self, fd: int, size: int) -> None:
        off = 0
        while off < size:
            chunk = os.pread(fd, min(CHUNK, size - off), off)
            if not chunk:  # shortened since the headers went out
                raise ConnectionAbortedError("the recording shrank while sent")
            self.wfile.write(chunk)
            off += len(chunk)

    def log_message(self, *a) -> None:  # quiet: the command prints what matters
        pass


def _is_ip(host: str) -> bool:
    """out: whether ``host`` is an IP literal (a DNS-rebinding page cannot use one)."""
    try:
        ipaddress.ip_address(host.strip("[]"))
        return True
    except ValueError:
        return False


def free_port(host: str) -> int:
    """out: a TCP port free on ``host`` now."""
    fam, ip = address(host)
    with socket.socket(fam) as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


def _loopback(ip: str) -> str:
    """out: the address to reach a server bound to ``ip`` from this machine."""
    return {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(ip, ip)


def _wait_open(ip: str, port: int, proc: subprocess.Popen) -> None:
    t_end = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise UserError(f"rerun --serve-web exited with {proc.returncode} "
                            f"(port {port} in use?)")
        try:
            with socket.create_connection((_loopback(ip), port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise UserError(f"rerun --serve-web did not open port {port} in {READY_TIMEOUT_S:.0f} s")


def rerun_exe() -> list[str]:
    """out: the command that starts this environment's Rerun viewer."""
    exe = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "rerun"]


# Runs `rerun` (argv) in its own process group and stops that group once stdin reaches EOF:
# the write end is held by the tdo-mj process only, so the kernel closes it however that
# process ends (exit, signal, SIGKILL). POSIX (Linux, macOS): no prctl needed.
_WATCHDOG = """
import os, signal, subprocess, sys, threading
child = subprocess.Popen(sys.argv[1:], stdin=subprocess.DEVNULL)
signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the group's SIGTERM is for rerun
def orphaned():
    sys.stdin.buffer.read()
    os.killpg(0, signal.SIGTERM)
    try:
        child.wait(5)
    finally:
        os.killpg(0, signal.SIGKILL)
threading.Thread(target=orphaned, daemon=True).start()
sys.exit(child.wait() % 256)
"""


def _start_rerun(cmd: list[str]) -> subprocess.Popen:
    """in: the rerun command.  out: its watchdog's process (the leader of a new group)."""
    return subprocess.Popen([sys.executable, "-I", "-c", _WATCHDOG, *cmd],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "RERUN_ANALYTICS": "0"})


class WebViewer:
    """in: recordings (.rrd), the address to listen on, the viewer's port (0: a free
    one).  out: ``url`` — the page that opens them all in Rerun's web viewer — while open.
    ``sent()``: how many file requests were answered in full. A context manager;
    ``close()`` stops both servers. The page fetches the files from the file server's own
    port: a browser on another machine needs both ports (:attr:`ports`)."""

    def __init__(self, files: list[Path], host: str = "127.0.0.1", port: int = 0):
        self.files = [Path(f) for f in files]
        fam, ip = address(host)
        if not 0 <= port <= 65535:
            raise UserError(f"--port: expected 0 … 65535, got {port}")
        try:
            if port:  # taken by another process: say so now, not after rerun failed
                socket.create_server((ip, port), family=fam).close()
            self.port = port or free_port(ip)
            self.http = FileServer(self.files, ip, self.port)
        except OSError as e:
            raise UserError(f"--host {host} / --port {port}: {e.strerror or e}") from None
        self.file_urls = self.http.urls
        cmd = [*rerun_exe(), "--serve-web", "--web-viewer-port", str(self.port), "--bind", ip,
               *self.file_urls]
        self.proc = _start_rerun(cmd)
        try:
            _wait_open(ip, self.port, self.proc)
            time.sleep(0.2)
            if self.proc.poll() is not None:  # the port answered, but not for our viewer
                raise UserError(f"rerun --serve-web exited with {self.proc.returncode}")
        except BaseException:
            self.close()
            raise
        self.ports = (self.port, self.http.port)
        query = "&".join(f"url={urllib.parse.quote(u, safe='')}" for u in self.file_urls)
        self.url = f"http://{_netloc(_shown(ip), self.port)}/?{query}"

    def sent(self) -> int:
        return self.http.sent()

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
        self.proc.stdin.close()
        self.http.close()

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
