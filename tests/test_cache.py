"""The FMU cache in bounds (pipeline/cache.py): entries, sizes and last uses; pruning the least
recently used, never what was used in the last hour nor a build in progress; a use marks the
access time and leaves the modification time (the descriptions' key) alone."""
import fcntl
import json
import os
import time

import pytest
from click.testing import CliRunner

from mocosim.pipeline import cache as K
from mocosim.pipeline.cli import main

DAY = 86400.0


def _file(path, size, used=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"x" * size)
    if used is not None:
        st = path.stat()
        os.utime(path, ns=(int(used * 1e9), st.st_mtime_ns))
    return path


@pytest.fixture
def fake(tmp_path):
    """An FMU with its seal, description and lock used 3 days ago; another 2 h ago; a native
    library 10 min ago; an extraction 5 days ago whose large file is a shared blob."""
    now = time.time()
    root = tmp_path / "cache"
    _file(root / "a.fmu", 1000, now - 3 * DAY)
    _file(root / "a.fmu.sha256", 64)
    _file(root / "a.fmu.1000-5.json", 36)
    _file(root / "a.lock", 0)
    _file(root / "b.fmu", 2000, now - 7200)
    _file(root / "native" / "mocosim_plant_x.so", 500, now - 600)
    _file(root / "native" / "mocosim_plant_x.lock", 0)
    blob = _file(root / "unzipped" / ".blobs" / "ab12", 5000)
    ext = root / "unzipped" / "e1"
    _file(ext / "resources" / "model.txt", 280)
    _file(ext / "modelDescription.xml", 20, now - 5 * DAY)
    (ext / "binaries").mkdir()
    os.link(blob, ext / "binaries" / "lib.so")
    return root, now


def test_entries_their_sizes_and_last_uses(fake):
    root, now = fake
    es = {(e.kind, e.name): e for e in K.entries(root)}
    assert set(es) == {("fmu", "a"), ("fmu", "b"), ("native", "mocosim_plant_x"), ("extraction", "e1")}
    assert es[("fmu", "a")].size == 1000 + 64 + 36 and len(es[("fmu", "a")].paths) == 4
    assert es[("extraction", "e1")].size == 300  # the hard-linked 5000 bytes are the shared blob's
    assert K.shared_size(root) == 5000 and K.total_size(root) == 1100 + 2000 + 500 + 300 + 5000
    assert es[("fmu", "a")].used == pytest.approx(now - 3 * DAY, abs=1)
    assert [e.name for e in K.entries(root)][:2] == ["e1", "a"]  # least recently used first
    text = K.summary(root)
    assert f"cache: {root}" in text and "total 8.7 KB" in text  # 8900 bytes
    assert any(x.split()[:3] == ["fmu", "2", "entries"] for x in text.splitlines())


def test_prune_removes_the_least_recently_used_first_and_keeps_the_recent(fake):
    root, now = fake
    total = K.total_size(root)
    gone = K.prune(root, total - 1, now=now)
    assert [e.name for e in gone] == ["e1"]  # the oldest, then the blob no extraction links
    assert not (root / "unzipped" / "e1").exists() and not (root / "unzipped" / ".blobs" / "ab12").exists()
    assert K.total_size(root) == total - 5300 and gone[0].size == 5300  # (its blob freed with it)
    gone = K.prune(root, 0, now=now)
    assert [e.name for e in gone] == ["a", "b"]  # everything older than an hour
    assert not any((root / n).exists() for n in ("a.fmu", "a.fmu.sha256", "a.fmu.1000-5.json", "a.lock", "b.fmu"))
    assert (root / "native" / "mocosim_plant_x.so").is_file()  # used 10 minutes ago: kept
    assert K.prune(root, 0, keep_s=0, now=now) == [] and (root / "native" / "mocosim_plant_x.so").is_file()  # native


def test_a_build_in_progress_is_not_pruned(fake):
    root, now = fake
    with open(root / "a.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        gone = K.prune(root, 0, now=now)
    assert "a" not in [e.name for e in gone] and (root / "a.fmu").is_file()


def test_sizes_and_the_command(fake, monkeypatch):
    root, _ = fake
    assert [K.parse_size(x) for x in ("2GB", "500M", "1.5 G", "1048576", "3kb")] == [
        2 * 2 ** 30, 500 * 2 ** 20, int(1.5 * 2 ** 30), 1048576, 3 * 1024]
    monkeypatch.setenv("MOCOSIM_CACHE", str(root))
    r = CliRunner().invoke(main, ["cache"])
    assert r.exit_code == 0 and r.output.startswith(f"cache: {root}\n")
    r = CliRunner().invoke(main, ["cache", "--prune", "--max-size", "4KB"])
    assert r.exit_code == 0 and r.output.startswith("removed 1 entries (5.2 KB)")  # e1 and its blob: 8.7 -> 3.5 KB
    r = CliRunner().invoke(main, ["cache", "--prune", "--max-size", "2x"])
    assert r.exit_code == 2 and "--max-size: expected a size such as 2GB" in r.output and "Traceback" not in r.output


def test_a_run_marks_what_it_used_and_prunes_above_the_limit(tmp_path, cache, monkeypatch):
    """A run's FMUs and extractions get their access time set (their modification time kept); with
    $MOCOSIM_CACHE_MAX below the cache's size, `mocosim run` removes what is old and says so, never
    what it just used."""
    import shutil

    root = tmp_path / "c"
    shutil.copytree(cache / "native", root / "native")
    monkeypatch.setenv("MOCOSIM_CACHE", str(root))
    scen = str(__import__("pathlib").Path(__file__).resolve().parent.parent / "scenarios" / "planar2_computed_torque.yaml")
    args = ["run", scen, "-o", str(tmp_path / "logs"), "--set", "duration=0.01", "--no-validate"]
    assert CliRunner().invoke(main, args).exit_code == 0
    fmus = sorted(root.glob("*.fmu"))
    assert fmus
    old = time.time() - 3 * DAY
    stamps = {}
    for f in fmus + sorted((root / "unzipped").iterdir()):
        st = f.stat()
        os.utime(f, ns=(int(old * 1e9), st.st_mtime_ns))
        stamps[f] = st.st_mtime_ns
    for f in (root / "native").iterdir():  # native libraries not loaded for a while: kept all the same
        st = f.stat()
        os.utime(f, ns=(int(old * 1e9), st.st_mtime_ns))
    stale = _file(root / "stale.fmu", 4096, old)
    assert CliRunner().invoke(main, args).exit_code == 0
    for f in fmus:
        assert f.stat().st_atime > old + DAY and f.stat().st_mtime_ns == stamps[f], f
    monkeypatch.setenv("MOCOSIM_CACHE_MAX", "1")
    native = sorted(p.name for p in (root / "native").iterdir())
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0 and "was above its limit: removed the 1 least recently used" in r.output
    assert not stale.exists() and all(f.is_file() for f in fmus)
    assert sorted(p.name for p in (root / "native").iterdir()) == native


def test_links_planted_in_the_cache_are_never_followed(fake, tmp_path):
    """A symbolic link in the cache (to a file, to a folder of someone else's) is not an entry: not
    sized, not listed, and pruning leaves what it points to alone."""
    root, now = fake
    outside = tmp_path / "outside"
    _file(outside / "keep.txt", 10_000, now - 9 * DAY)
    precious = _file(tmp_path / "precious.fmu", 10_000, now - 9 * DAY)
    (root / "x.fmu").symlink_to(precious)
    (root / "unzipped" / "e2").symlink_to(outside)
    (root / "native" / "mocosim_evil.so").symlink_to(precious)
    total = K.total_size(root)
    assert not any(e.name in ("x", "e2", "mocosim_evil") for e in K.entries(root))
    assert total == 1100 + 2000 + 500 + 300 + 5000
    K.prune(root, 0, keep_s=0, now=now)
    assert precious.is_file() and (outside / "keep.txt").is_file()


def test_a_run_sizes_the_cache_again_only_when_its_last_size_was_near_the_limit_or_a_minute_old(fake, monkeypatch):
    """prune_after_run sizes the cache (every file of every extraction) and keeps that size a minute:
    the next run within it does not size again while the size was below 90 % of the limit; a size
    near the limit, an older one, a limit lowered under it, a size file that is not one or a link
    planted at its name: sized again. The size file is not an entry of the cache."""
    root, now = fake
    sized = []
    listing = K.entries
    monkeypatch.setattr(K, "entries", lambda r: sized.append(r) or listing(r))

    def real(r):  # (the size, not counted)
        return sum(e.size for e in listing(r)) + K.shared_size(r)

    total = real(root)
    monkeypatch.setenv("MOCOSIM_CACHE_MAX", str(2 * total))
    assert K.prune_after_run(root, now=now) == [] and len(sized) == 1
    assert json.loads((root / K.SIZED).read_text()) == {"t": now, "bytes": total}
    assert K.prune_after_run(root, now=now + 59) == [] and len(sized) == 1  # within the minute: not sized
    assert K.prune_after_run(root, now=now + 61) == [] and len(sized) == 2  # a minute on: sized
    assert not any(e.name.startswith(".size") for e in listing(root)) and real(root) == total
    monkeypatch.setenv("MOCOSIM_CACHE_MAX", str(int(total / 0.95)))  # the last size at 95 % of the limit
    K.prune_after_run(root, now=now + 62)
    assert len(sized) == 3
    monkeypatch.setenv("MOCOSIM_CACHE_MAX", "1000")  # lowered under the last size: sized, and pruned
    gone = K.prune_after_run(root, now=now + 63)
    assert len(sized) == 4 and gone and real(root) < total  # (listed once to size and prune)
    assert json.loads((root / K.SIZED).read_text()) == {"t": now + 63, "bytes": real(root)}  # (its size after)
    (root / K.SIZED).write_text("not json")
    monkeypatch.setenv("MOCOSIM_CACHE_MAX", "10GB")
    K.prune_after_run(root, now=now + 64)
    assert len(sized) == 5
    (root / K.SIZED).unlink()
    (root / K.SIZED).symlink_to(root / "elsewhere.json")
    (root / "elsewhere.json").write_text(json.dumps({"t": now + 65, "bytes": 0}))
    K.prune_after_run(root, now=now + 65)
    assert len(sized) == 6 and not (root / K.SIZED).is_symlink()  # the link replaced, not written through
    assert json.loads((root / "elsewhere.json").read_text()) == {"t": now + 65, "bytes": 0}
