"""Files the FMU builders write into the cache."""
from __future__ import annotations

import os


def readable_as_umask_allows(path) -> None:
    """Give a file made by mkstemp (mode 0600) the mode the user's umask gives a new file, so
    other tools (and users) can read the cached FMUs."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def build_once(target, build) -> bool:
    """Build the cached file `target` once: under a lock beside it (concurrent builders wait, then
    find it built), into a temporary folder next to it, readable as the umask allows, renamed into
    place (no reader sees half a file). build(tmp, work) writes the file tmp (work: a scratch
    folder) and returns whether it succeeded; on failure, or an exception, nothing is left behind.
    True when target exists afterwards."""
    import fcntl
    import tempfile
    from pathlib import Path

    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if target.is_file():
            return True
        with tempfile.TemporaryDirectory(dir=target.parent) as work:
            tmp = Path(work) / target.name
            if not build(tmp, Path(work)) or not tmp.is_file() or tmp.stat().st_size == 0:
                return False
            readable_as_umask_allows(tmp)
            os.replace(tmp, target)
    return True
