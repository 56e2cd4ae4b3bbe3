"""The FMU cache in bounds: what it holds (the FMUs with their seals and descriptions, their
extractions, the native libraries), how large, when each was last used, and pruning of the least
recently used. A use marks an entry by its access time (fmus.files.used: set explicitly, so a
filesystem mounted noatime keeps it too; the modification time, which keys the cached
descriptions, is left alone)."""
from __future__ import annotations

import fcntl
import os
import re
import shutil
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UserError

DEFAULT_MAX = 10 * 2 ** 30  # bytes: a run prunes the cache back under this ($MOCOSIM_CACHE_MAX overrides)
KEEP_S = 3600.0             # s: an entry used this recently is never pruned (a run may be about to open it)
_UNITS = {"": 1, "B": 1, "K": 2 ** 10, "KB": 2 ** 10, "M": 2 ** 20, "MB": 2 ** 20, "G": 2 ** 30, "GB": 2 ** 30,
          "T": 2 ** 40, "TB": 2 ** 40}


@dataclass
class Entry:
    """One thing the cache holds and the files that make it (removed together)."""
    kind: str             # fmu | extraction | native | other
    name: str
    paths: list[Path] = field(default_factory=list)
    size: int = 0         # bytes of its own (files hard-linked to the shared blobs not counted)
    used: float = 0.0     # when it was last used [s since the epoch]
    lock: Path | None = None


def parse_size(text: str, key: str = "--max-size") -> int:
    """'2GB', '500M', '1.5 G', '1048576' -> bytes (powers of 1024)."""
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([KMGT]?B?)\s*", str(text).upper())
    if not m:
        raise UserError(f"expected a size such as 2GB, 500MB or a number of bytes, got {str(text)[:40]!r}", key=key)
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def human(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if abs(n) < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GB"


def _own_size(paths: Iterable[Path]) -> int:
    total = 0
    for p in paths:
        for f in ([p] if not p.is_dir() else [x for x in p.rglob("*") if x.is_file() and not x.is_symlink()]):
            st = f.lstat()
            total += st.st_size if st.st_nlink == 1 or f.is_symlink() else 0  # a hard link's content: the blob's
    return total


def _primary(e: "Entry") -> Path:
    """The file whose access time says when an entry was last used: the FMU, the library, an
    extraction's model description (a folder's own access time changes when it is listed)."""
    if e.kind == "extraction":
        md = e.paths[0] / "modelDescription.xml"
        return md if md.is_file() else e.paths[0]
    own = [p for p in e.paths if p != e.lock and not p.name.endswith((".sha256", ".json"))]
    return (own or [p for p in e.paths if p != e.lock] or e.paths)[0]


def use_marker(path: Path) -> Path:
    """What fmus.files.used marks for a cached path (an extraction: its model description)."""
    md = Path(path) / "modelDescription.xml"
    return md if Path(path).is_dir() and md.is_file() else Path(path)


def _grouped(groups: dict[tuple[str, str], Entry], kind: str, base: str, f: Path) -> None:
    """File `f` into the entry (kind, base): its lock, or one of its paths."""
    e = groups.setdefault((kind, base), Entry(kind, base))
    if f.suffix == ".lock":
        e.lock = f
    e.paths.append(f)


def _top_kind(f: Path) -> tuple[str, str]:
    """A file at the cache's top: an FMU (or its build's lock) by its base name, or something else."""
    if ".fmu" in f.name:
        return "fmu", f.name.split(".fmu")[0]
    if f.suffix == ".lock":
        return "fmu", f.name[:-len(".lock")]
    return "other", f.name


def _own_folder(root: Path, name: str) -> list[Path]:
    """The entries of a folder of the cache, sorted (none when it is missing or a symbolic link)."""
    d = root / name
    return sorted(d.iterdir()) if d.is_dir() and not d.is_symlink() else []


def entries(root: Path) -> list[Entry]:
    """Every entry of the cache at `root` (none when it does not exist)."""
    root = Path(root)
    groups: dict[tuple[str, str], Entry] = {}
    if root.is_dir():  # (a symbolic link is not ours: never followed, sized or removed)
        for f in root.iterdir():
            if not (f.is_symlink() or f.is_dir()):
                _grouped(groups, *_top_kind(f), f)
        for f in _own_folder(root, "native"):
            if not f.is_symlink():
                _grouped(groups, "native", f.name.split(".")[0], f)
        for d in _own_folder(root, "unzipped"):
            if d.name != ".blobs" and not d.is_symlink():
                groups[("extraction", d.name)] = Entry("extraction", d.name, [d])
    out = []
    for e in groups.values():
        if e.kind == "fmu" and not [p for p in e.paths if p != e.lock]:  # a lock alone: a build's leftover
            e.kind = "other"
        e.used = _primary(e).lstat().st_atime  # (before the sizes: listing a folder changes its access time)
        e.size = _own_size(e.paths)
        out.append(e)
    return sorted(out, key=lambda e: (e.used, e.kind, e.name))


def shared_size(root: Path) -> int:
    """Bytes of the extractions' shared blobs (each kept once, hard-linked into the extractions)."""
    blobs = Path(root) / "unzipped" / ".blobs"
    if not blobs.is_dir() or blobs.is_symlink():
        return 0
    return sum(f.stat().st_size for f in blobs.iterdir() if f.is_file() and not f.is_symlink())


def total_size(root: Path) -> int:
    return sum(e.size for e in entries(root)) + shared_size(root)


def _remove(e: Entry) -> bool:
    """Remove an entry's files, under its build lock where it has one (a build in progress: kept)."""
    handle = None
    try:
        if e.lock is not None and e.lock.exists():
            handle = open(e.lock, "a")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return False
        for p in e.paths:
            if p == e.lock:
                continue
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        if e.lock is not None:
            e.lock.unlink(missing_ok=True)
        return True
    finally:
        if handle is not None:
            handle.close()


def prune(root: Path, max_bytes: int, keep_s: float = KEEP_S, now: float | None = None) -> list[Entry]:
    """Remove the least recently used entries until the cache holds at most `max_bytes`, never one
    used in the last `keep_s` seconds nor one whose build is in progress, nor the native libraries
    (a few MB, minutes to build again, and a run whose FMUs are cached does not load them: their
    last use says nothing); with an extraction, the shared blobs no extraction links any more. The
    entries removed, oldest first."""
    root = Path(root)
    now = time.time() if now is None else now
    es = entries(root)
    total = sum(e.size for e in es) + shared_size(root)
    removed = []
    for e in es:  # oldest use first
        if total <= max_bytes:
            break
        if now - e.used < keep_s or e.kind == "native":
            continue
        if _remove(e):
            if e.kind == "extraction":
                e.size += _drop_unlinked_blobs(root)
            removed.append(e)
            total -= e.size
    return removed


def _drop_unlinked_blobs(root: Path) -> int:
    """Remove the shared blobs no extraction links any more: the bytes freed."""
    blobs = Path(root) / "unzipped" / ".blobs"
    freed = 0
    for f in blobs.iterdir() if blobs.is_dir() and not blobs.is_symlink() else ():
        if f.is_symlink():
            continue
        st = f.stat()
        if f.is_file() and st.st_nlink == 1:
            f.unlink(missing_ok=True)
            freed += st.st_size
    return freed


def prune_after_run(root: Path) -> list[Entry]:
    """What a run does at its end: prune back under $MOCOSIM_CACHE_MAX (default DEFAULT_MAX)."""
    limit = os.environ.get("MOCOSIM_CACHE_MAX")
    max_bytes = parse_size(limit, key="MOCOSIM_CACHE_MAX") if limit else DEFAULT_MAX
    if total_size(root) <= max_bytes:
        return []
    return prune(root, max_bytes)


def summary(root: Path) -> str:
    """The cache's contents by kind: entries, size, the oldest and newest use; the total."""
    es = entries(root)
    lines = [f"cache: {root}"]
    now = time.time()

    def ago(t: float) -> str:
        d = now - t
        return "never" if t == 0 else f"{d / 86400:.1f} d ago" if d > 86400 else f"{d / 3600:.1f} h ago" \
            if d > 3600 else f"{d / 60:.0f} min ago"

    for kind in ("fmu", "extraction", "native", "other"):
        ks = [e for e in es if e.kind == kind]
        if ks:
            lines.append(f"  {kind:<11} {len(ks):>6} entries {human(sum(e.size for e in ks)):>10}  last used "
                         f"{ago(max(e.used for e in ks))}, least recently {ago(min(e.used for e in ks))}")
    shared = shared_size(root)
    if shared:
        lines.append(f"  {'shared':<11} {'':>6}         {human(shared):>10}  (the extractions' common files, kept once)")
    lines.append(f"  total {human(sum(e.size for e in es) + shared)}")
    return "\n".join(lines)
