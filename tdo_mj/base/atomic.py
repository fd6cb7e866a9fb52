"""Writing a result whole or not at all: a file or a folder is built under a hidden name
beside its destination (``.<name>.partial-<pid>``) and renamed into place only when it is
complete, so the destination always holds the new result or the previous one — never a
mixture, whatever fails (a full disk, a Ctrl-C, a crash). A process killed outright leaves
only the hidden temporary, which :func:`sweep` removes once its owner is gone.

:func:`check_destination` refuses, before any work starts, a destination that could not
take the result (a folder where a file is wanted or the reverse, ``/proc`` or ``/sys``, a
name too long for the filesystem, a parent that is missing or not writable, ``.`` and the
folders that hold the current one). A failed write becomes a :class:`UserError` naming the
path and the reason ("No space left on device"), exit 2.
"""

import os
import re
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tdo_mj.base.errors import UserError
from tdo_mj.base.leftovers import alive, remove, remove_dead
from tdo_mj.base.schema import short

LEFTOVER = r"\..*\.(partial|old)-(?P<pid>\d+)"  # what a killed writer leaves (or one
# given ``--out .`` before destinations were checked: ``..partial-<pid>``)
SPECIAL = (Path("/proc"), Path("/sys"))


def partial(path: Path, kind: str = "partial") -> Path:
    """in: a destination.  out: its hidden temporary beside it, owned by this process."""
    return path.with_name(f".{path.name}.{kind}-{os.getpid()}")


def sweep(folder: Path) -> list[Path]:
    """in: a folder.  out: the temporaries of writers that are gone (folders and files), now
    removed — except a previous result set aside for a swap that never happened (killed
    between its two renames), which is put back."""
    rx = re.compile(r"\.(?P<name>.+)\.old-(?P<pid>\d+)")
    for d in folder.iterdir() if folder.is_dir() else ():
        m = rx.fullmatch(d.name)
        if m and not (folder / m["name"]).exists() and int(m["pid"]) != os.getpid() \
                and not alive(int(m["pid"])):
            os.rename(d, folder / m["name"])
    return remove_dead(folder, LEFTOVER)


def _failed(path: Path, e: OSError, what: str, verb: str = "cannot write") -> UserError:
    """out: the one line of a failed write: the destination, the reason and, when another
    file failed (one inside a folder being built), that file's name."""
    where = Path(e.filename).name if e.filename and Path(e.filename) != path else ""
    return UserError(f"{what} {short(str(path), 80)}: {verb} ({e.strerror or e}"
                     f"{': ' + where if where else ''})")


MIN_FREE_BYTES = 8 * 2**20  # a write stops, whole, before the disk has less than this left


def check_destination(path: str | Path, kind: str = "file", what: str = "--out",
                      probe: bool = False) -> Path:
    """in: where a result goes; ``kind`` "file", "folder" (the result is the folder, replaced
    whole) or "into" (a folder results are written into, the current one allowed); the
    option that named it; ``probe``: for a folder, also create it, write a temporary file
    in it and check the free space (MIN_FREE_BYTES).  out: the path; UserError (one line)
    when it cannot take the result — checked before any work starts. A file's folder must
    exist; a folder's missing parents are created later (or by the probe), so the nearest
    existing one must be writable."""
    p = Path(path)
    say = f"{what} {short(str(p), 80)}"
    real, here = p.resolve(), Path.cwd().resolve()
    if kind != "into" and (p.name in ("", ".", "..") or real == here or real in here.parents):
        raise UserError(f"{say}: names the current folder or one that holds it; give the "
                        f"new {kind} a name of its own")
    inside = next((s for s in SPECIAL if s == real or s in real.parents), None)
    if inside is not None:
        raise UserError(f"{say}: is inside {inside}, where results cannot be written")
    if kind == "file" and p.is_dir():
        raise UserError(f"{say}: is a folder; expected a file")
    if kind != "file" and p.exists() and not p.is_dir():
        raise UserError(f"{say}: is a file, not a folder")
    into = kind == "into"  # written into, not built under a temporary and renamed
    base = p.parent if kind == "file" else next(
        a for a in ((p, *p.parents) if into else (p.parent, *p.parent.parents)) if a.exists())
    if not base.is_dir():
        raise UserError(f"{say}: its folder does not exist")
    _check_names(p, base, say, whole=not into)
    if not os.access(base, os.W_OK | os.X_OK):
        raise UserError(f"{say}: cannot write in {short(str(base), 80)} (permission denied)")
    if probe and kind != "file":
        _probe(p, say)
    return p


def _probe(p: Path, say: str) -> None:
    """Create the folder, write and remove a temporary file in it, check the free space:
    UserError (one line) where any of it fails."""
    import tempfile

    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".tdo_mj-probe-"):
            pass
    except OSError as e:
        raise UserError(f"{say}: cannot write there ({e.strerror or e})") from None
    free = shutil.disk_usage(p).free
    if free < MIN_FREE_BYTES:
        raise UserError(f"{say}: {free // 1024} kB free, a run needs "
                        f"{MIN_FREE_BYTES // 2**20} MB to write its files")


def _check_names(p: Path, base: Path, say: str, whole: bool = True) -> None:
    """UserError when a name to create under ``base`` — the last one as its temporary, for
    a result written ``whole`` — is longer than the filesystem allows."""
    parts = p.relative_to(base).parts
    names = [*parts[:-1], partial(p).name] if whole else list(parts)
    most = os.pathconf(base, "PC_NAME_MAX")
    if names and max(len(n.encode()) for n in names) > most:
        extra = len(partial(p).name) - len(p.name)
        raise UserError(f"{say}: a name too long for the filesystem (at most {most} bytes, "
                        f"{extra} of them for the temporary it is written under)")


@contextmanager
def file(path: str | Path, what: str = "--out") -> Iterator[Path]:
    """in: a destination file.  Yields its temporary for the caller to write; on leaving
    the block the temporary is flushed to disk and renamed over ``path``. On any failure it
    is removed (``path`` stays as it was); an OSError becomes a UserError."""
    path = Path(path)
    tmp = partial(path)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as e:
        remove(tmp)
        raise _failed(path, e, what) from None
    except BaseException:
        remove(tmp)
        raise


def write_bytes(path: str | Path, data: bytes, what: str = "--out") -> Path:
    """in: a destination, its content.  out: the path, written whole (or left as it was,
    with a UserError)."""
    with file(path, what) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str, what: str = "--out") -> Path:
    """in: a destination, its text (UTF-8).  out: as :func:`write_bytes`."""
    return write_bytes(path, text.encode("utf-8"), what)


class Folder:
    """in: a destination folder, whether to carry over the previous folder's entries the new
    one does not write (hard links: a report's folder holds files it does not make).
    :attr:`tmp` is built by the caller; :meth:`commit` swaps it in (the previous folder is
    kept until the swap, then removed); :meth:`abort` removes it. As a context manager it
    yields :attr:`tmp` and commits on success, aborts on any failure or signal (SIGTERM
    raises KeyboardInterrupt within it when nothing else handles it); an OSError becomes a
    UserError."""

    def __init__(self, final: str | Path, carry: bool = False, what: str = "--out"):
        self.final, self.carry, self.what = Path(final), carry, what
        self.tmp = partial(self.final)
        self.replaced = 0
        try:
            sweep(self.final.parent)
            remove(self.tmp)
            self.tmp.mkdir(parents=True)
        except OSError as e:
            raise _failed(self.final, e, what) from None

    def commit(self) -> Path:
        """out: the destination, now the new folder."""
        old = partial(self.final, "old")
        if self.final.exists():
            self.replaced = sum(1 for _ in self.final.iterdir())
            if self.carry:
                _carry(self.final, self.tmp)
            os.rename(self.final, old)
        try:
            os.rename(self.tmp, self.final)
        except OSError:
            if old.exists() and not self.final.exists():
                os.rename(old, self.final)  # the previous folder back
            raise
        shutil.rmtree(old, ignore_errors=True)
        return self.final

    def abort(self) -> None:
        """Remove the temporary: the previous folder stays as it was."""
        remove(self.tmp)

    def __enter__(self) -> Path:
        self._term = _term_as_interrupt()
        return self.tmp

    def __exit__(self, kind, e, tb) -> bool:
        self._term()
        if kind is None:
            try:
                self.commit()
            except OSError as err:
                self.abort()
                raise _failed(self.final, err, self.what) from None
            return False
        self.abort()
        if isinstance(e, OSError):  # the previous folder kept
            raise _failed(self.final, e, self.what, "not written") from None
        return False


def _carry(old: Path, new: Path) -> None:
    """Hard-link (copy where links fail) every entry of ``old`` that ``new`` lacks."""
    for src in old.iterdir():
        dst = new / src.name
        if dst.exists() or re.fullmatch(LEFTOVER, src.name):
            continue
        if src.is_dir() and not src.is_symlink():
            shutil.copytree(src, dst, symlinks=True, copy_function=_link)
        else:
            _link(src, dst)


def _link(src, dst) -> None:
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)


def _term_as_interrupt():
    """SIGTERM raises KeyboardInterrupt until the returned function is called (only when
    SIGTERM has its default action, in the main thread).  out: the restoring function."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return lambda: None

    def stop(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    return lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL)
