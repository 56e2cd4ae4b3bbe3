"""Files the FMU builders write into the cache."""
from __future__ import annotations

import os
import hashlib
import sys
import tempfile
import time
from pathlib import Path


def _umask_at_import() -> int:
    mask = os.umask(0)  # at import, before any thread of ours
    os.umask(mask)
    return mask


_UMASK_AT_IMPORT = _umask_at_import()


def umask() -> int:
    """The process's umask, read without setting it (setting it to read it races with the threads
    that build FMUs: one would create its files with the mask at 0): /proc/self/status, else the
    value at import."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return _UMASK_AT_IMPORT


def used(path) -> None:
    """Mark a cached file (or folder) as used now: its access time, set explicitly (a noatime mount
    keeps it too), its modification time left as it is (it keys the cached descriptions). The
    cache's pruning removes the least recently used first (pipeline/cache.py)."""
    try:
        st = os.stat(path)
        os.utime(path, ns=(time.time_ns(), st.st_mtime_ns))
    except OSError:  # (a read-only cache: nothing to mark)
        pass


def readable_as_umask_allows(path) -> None:
    """Give a file made by mkstemp (mode 0600) the mode the user's umask gives a new file, so
    other tools (and users) can read the cached FMUs."""
    os.chmod(path, 0o666 & ~umask())


_DIGESTS: dict[tuple, str] = {}  # (path, device, inode, size, mtime [ns]) -> SHA-256, per process


def _digest(path) -> str:
    """The file's SHA-256, computed once per process and version of the file (its inode, size and
    modification time: a write makes another version; `used` keeps the modification time)."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _DIGESTS:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _DIGESTS[key] = h.hexdigest()
    return _DIGESTS[key]


def seal(path) -> None:
    """Record what mocosim built: the file's SHA-256 beside it (<file>.sha256)."""
    side = Path(f"{path}.sha256")
    try:
        side.write_text(_digest(path) + "\n")
    except OSError:  # a read-only cache: the file is checked against nothing next time
        pass


def sealed(path) -> bool:
    """Whether a cached file is still what mocosim built (its SHA-256 as sealed; a file from before
    seals existed is sealed now). False: it was changed since (replaced, edited): not to be used."""
    side = Path(f"{path}.sha256")
    try:
        recorded = side.read_text().strip()
    except FileNotFoundError:
        seal(path)
        return True
    except OSError:
        return False
    return recorded == _digest(path)


def rebuild_notice(path) -> None:
    """A cached file that is not what was built is removed (and built again by the caller), with a notice."""
    sys.stderr.write(f"notice: the cached {Path(path).name} was changed since mocosim built it: building it again\n")
    for p in (Path(path), Path(f"{path}.sha256")):
        try:
            p.unlink()
        except OSError:
            pass


def build_once(target, build) -> bool:
    """Build the cached file `target` once: under a lock beside it (concurrent builders wait, then
    find it built), into a temporary folder next to it, readable as the umask allows, renamed into
    place (no reader sees half a file). build(tmp, work) writes the file tmp (work: a scratch
    folder) and returns whether it succeeded; on failure, or an exception, nothing is left behind.
    True when target exists afterwards."""
    import fcntl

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
