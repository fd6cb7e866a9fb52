"""A graceful stop for long runs: while :func:`deferred` is active, SIGINT and SIGTERM only
set :data:`STOP.requested`; the loops check it at a tick boundary and raise
KeyboardInterrupt there, so an interrupt never lands inside a file writer. A second signal
while one is pending interrupts at once (the user insists)."""

import signal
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
    """in: the CLI's run or sweep.  Within it SIGINT/SIGTERM request a stop."""

    def handler(signum, frame):
        if STOP.requested:
            raise KeyboardInterrupt
        STOP.requested = True

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    STOP.requested = False
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        STOP.requested = False
