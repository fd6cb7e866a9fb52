"""A graceful stop for long runs: while :func:`deferred` is active, SIGINT and SIGTERM only
set :data:`STOP.requested`; the loops check it at a tick boundary and raise
KeyboardInterrupt there, so an interrupt never lands inside a file writer. A request made
after the loops ended (while files are being closed) is raised when the block ends. A
second signal while one is pending interrupts at once (the user insists)."""

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class _Stop:
    requested = False


STOP = _Stop()


def check() -> None:
    """Raise KeyboardInterrupt if a stop was requested (call between ticks or shards)."""
    if STOP.requested:
        STOP.requested = False
        raise KeyboardInterrupt


@contextmanager
def deferred() -> Iterator[None]:
    """in: a run or sweep that writes files.  Within it SIGINT/SIGTERM request a stop.
    Nests; outside the main thread (where Python delivers signals) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if STOP.requested:
            raise KeyboardInterrupt
        STOP.requested = True

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        pending, STOP.requested = STOP.requested, False
    if pending:  # asked for while the files were being closed: honoured now
        raise KeyboardInterrupt
