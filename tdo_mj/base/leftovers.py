"""What a process killed outright leaves behind (a hidden partial run folder, memory-mapped
trace files, a sweep's lock): whether its owner is still alive, and removing the folders
of processes that are gone. Each carries its owner's process id."""

import os
import re
import shutil
from pathlib import Path


def alive(pid: int) -> bool:
    """in: a process id.  out: whether a process with it exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove(p: Path) -> None:
    """Remove a folder (its tree) or a file or link (the link itself), if it is there."""
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)


def remove_dead(folder: Path, pattern: str) -> list[Path]:
    """in: a folder, a regular expression whose group ``pid`` is the owner's process id.
    out: the entries (folders or files) it matches whose owner (not this process) is gone,
    now removed."""
    rx = re.compile(pattern)
    gone = []
    for d in folder.iterdir() if folder.is_dir() else ():
        m = rx.fullmatch(d.name)
        if m and int(m.group("pid")) != os.getpid() and not alive(int(m.group("pid"))):
            remove(d)
            gone.append(d)
    return gone
