"""The FMU cache in bounds: what it holds (the FMUs with their seals and descriptions, their
extractions, the native libraries), how large, when each was last used, and pruning of the least
recently used. A use marks an entry by its access time (fmus.files.used: set explicitly, so a
filesystem mounted noatime keeps it too; the modification time, which keys the cached
descriptions, is left alone)."""
from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import stat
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
    """Bytes of the files at or under `paths` that are their own: a file hard-linked elsewhere (an
    extraction's link to a shared blob) counts in the blob's size, a symbolic link is not followed."""
    total = 0
    for p in paths:
        try:
            st = os.lstat(p)
        except OSError:
            continue
        if stat.S_ISDIR(st.st_mode):
            total += _tree_size(str(p))
        elif stat.S_ISREG(st.st_mode):
            total += st.st_size if st.st_nlink == 1 else 0  # a hard link's content: the blob's
    return total


def _tree_size(folder: str) -> int:
    """_own_size of a folder's regular files, all levels down (one lstat a file, from its listing:
    a run sizes the whole cache at its end)."""
    total, todo = 0, [folder]
    while todo:
        try:
            listing = os.scandir(todo.pop())
        except OSError:
            continue
        with listing:
            for d in listing:
                try:
                    if d.is_dir(follow_symlinks=False):
                        todo.append(d.path)
                    elif d.is_file(follow_symlinks=False):
                        st = d.stat(follow_symlinks=False)
                        total += st.st_size if st.st_nlink == 1 else 0
                except OSError:
                    continue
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


def _listing(folder: Path) -> list[os.DirEntry[str]]:
    """A folder's entries, sorted by name, with their types from the listing (none when it is missing
    or a symbolic link)."""
    if folder.is_symlink() or not folder.is_dir():
        return []
    with os.scandir(folder) as it:
        return sorted(it, key=lambda d: d.name)


def _groups(root: Path) -> dict[tuple[str, str], Entry]:
    """The cache's files grouped into entries (a symbolic link is not ours: never followed, sized
    or removed; the cache's last size is not an entry)."""
    groups: dict[tuple[str, str], Entry] = {}
    for d in _listing(root):
        if not (d.is_symlink() or d.is_dir() or d.name == SIZED or d.name.startswith(SIZED + ".")):
            f = Path(d.path)
            _grouped(groups, *_top_kind(f), f)
    for d in _listing(root / "native"):
        if not d.is_symlink():
            _grouped(groups, "native", d.name.split(".")[0], Path(d.path))
    for d in _listing(root / "unzipped"):
        if d.name != ".blobs" and not d.is_symlink():
            groups[("extraction", d.name)] = Entry("extraction", d.name, [Path(d.path)])
    return groups


def entries(root: Path) -> list[Entry]:
    """Every entry of the cache at `root` (none when it does not exist)."""
    root = Path(root)
    groups = _groups(root) if root.is_dir() else {}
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


def _listed(root: Path) -> tuple[list[Entry], int]:
    """The entries, oldest use first, and the cache's total size (theirs and the shared blobs')."""
    es = entries(root)
    return es, sum(e.size for e in es) + shared_size(root)


def total_size(root: Path) -> int:
    return _listed(root)[1]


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


def prune(root: Path, max_bytes: int, keep_s: float = KEEP_S, now: float | None = None,
          listed: tuple[list[Entry], int] | None = None) -> list[Entry]:
    """Remove the least recently used entries until the cache holds at most `max_bytes`, never one
    used in the last `keep_s` seconds nor one whose build is in progress, nor the native libraries
    (a few MB, minutes to build again, and a run whose FMUs are cached does not load them: their
    last use says nothing); with an extraction, the shared blobs no extraction links any more. The
    entries removed, oldest first. `listed`: the cache's entries and total size (_listed), when the
    caller has just sized it."""
    root = Path(root)
    now = time.time() if now is None else now
    es, total = listed if listed is not None else _listed(root)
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


def prune_after_run(root: Path, now: float | None = None) -> list[Entry]:
    """What a run does at its end: prune back under $MOCOSIM_CACHE_MAX (default DEFAULT_MAX). Sizing
    a large cache takes a while (every file of every extraction): it is sized again only when the
    last size (SIZED, at most SIZED_S old) was not well under the limit (below SIZED_SHARE of it)."""
    limit = os.environ.get("MOCOSIM_CACHE_MAX")
    max_bytes = parse_size(limit, key="MOCOSIM_CACHE_MAX") if limit else DEFAULT_MAX
    root = Path(root)
    now = time.time() if now is None else now
    last = _last_size(root)
    if last is not None and 0 <= now - last[0] < SIZED_S and last[1] < SIZED_SHARE * max_bytes:
        return []
    es, total = _listed(root)
    removed = prune(root, max_bytes, now=now, listed=(es, total)) if total > max_bytes else []
    _write_size(root, now, total - sum(e.size for e in removed))  # (the cache listed once, its size after)
    return removed


SIZED = ".size"      # the cache's last size: {"t": when [s since the epoch], "bytes": its size}
SIZED_S = 60.0       # s: how long a last size stands in for sizing again
SIZED_SHARE = 0.9    # of the limit: a last size at or above it is sized again


def _last_size(root: Path) -> tuple[float, int] | None:
    """(when, bytes) of the cache's last size; None when missing, unreadable or not ours."""
    p = root / SIZED
    try:
        if p.is_symlink():
            return None
        d = json.loads(p.read_text())
        return float(d["t"]), int(d["bytes"])
    except (OSError, ValueError, TypeError, KeyError):
        return None


def _write_size(root: Path, t: float, total: int) -> None:
    if not root.is_dir() or root.is_symlink():
        return
    tmp = root / f"{SIZED}.{os.getpid()}.part"
    try:
        tmp.unlink(missing_ok=True)
        tmp.write_text(json.dumps({"t": t, "bytes": total}))
        os.replace(tmp, root / SIZED)  # (replaces a link planted at the name, never writes through it)
    except OSError:
        tmp.unlink(missing_ok=True)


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
