"""Run an area's surviving mutants against tests written since its mutmut run, and record the ones
they kill in mutmut's own state (so the area's record and docs/mutation.md count them), without
a new mutmut run of the whole area (which re-checks every mutant when its test list changes).

    python scripts/recheck_survivors.py AREA TEST ... [--pattern GLOB] [--unchecked] [--open-in-record] [--dry-run]

Each surviving mutant (mutmut exit code 0; GLOB: fnmatch on its name) runs the TESTs (pytest node
ids or files of tests/, copied into the area's mutants folder first) exactly as mutmut runs one: in
a process forked from one that imported the mutated package, the mutant switched on by mutmut's
trampoline, pytest with -x. A test failure kills it (exit code 1 in the area's .meta, as mutmut
writes it); a pass leaves it surviving. A clean session runs first and must pass (else nothing is
recorded). --unchecked runs the mutants mutmut has not checked yet too: a test that fails kills one
(as it would in mutmut's run); one that passes leaves it not checked (other tests might kill it).
--open-in-record runs only the mutants the area's record (benchmarks/mutation/AREA.json) has as surviving or
not checked: an area's copy is made again for a later mutmut run, so its .meta may not hold the verdicts the
record keeps from earlier runs. Stop `mutmut run` of the area before (both write the .meta files; rechecks
of one module side by side keep each other's kills); --dry-run writes nothing. The tests' runs are
shared through tests/run_cache.py for an area that declares `run_cache`.
"""
from __future__ import annotations

import atexit
import fcntl
import fnmatch
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import layout  # noqa: E402


def _open_in_record(record: Path) -> set[str]:
    """The mutants an area's record (benchmarks/mutation/<area>.json) has as surviving or not checked, by
    mutmut's name (`mocosim.` first): its other verdicts were measured, whatever this copy's .meta says."""
    status = json.loads(record.read_text())["status"]
    return {f"mocosim.{k}" for k, v in status.items() if v in ("survived", "not checked")}


def _survivors(mutants: Path, pattern: str, unchecked: bool = False,
               only: set[str] | None = None) -> dict[Path, list[str]]:
    """meta file -> the names of its surviving mutants (matching the pattern; with `unchecked`, the
    ones mutmut has not run yet as well; with `only`, those of them in that set)."""
    out = {}
    for meta in sorted(mutants.rglob("*.meta")):
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        names = [k for k, v in codes.items() if (v == 0 or (unchecked and v is None)) and fnmatch.fnmatch(k, pattern)
                 and (only is None or k in only)]
        if names:
            out[meta] = names
    return out


def _record_kill(meta: Path, name: str) -> None:
    """Mark one mutant killed (exit code 1) in its module's .meta: read, changed and replaced under the
    meta's lock, so that rechecks of the same module side by side keep each other's kills."""
    with open(meta.with_name(meta.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        data = json.loads(meta.read_text())
        data["exit_code_by_key"][name] = 1
        tmp = meta.with_name(meta.name + ".tmp")
        tmp.write_text(json.dumps(data))
        tmp.replace(meta)


def _run(mutant: str, tests: list[str], timeout: float | None = None) -> int:
    """pytest over the tests with `mutant` switched on, in a forked child (mutmut's way): its exit code
    (-9 when it ran past `timeout` seconds and was killed: a hang, which mutmut counts as killed too)."""
    pid = os.fork()
    if pid == 0:
        import pytest
        from mutmut.mutation.trampoline import set_mutant_under_test

        set_mutant_under_test(mutant)
        os.environ["MOCOSIM_CLEAN_EXIT"] = "0"
        code = pytest.main(["-x", "-q", "-p", "no:randomly", "-p", "no:cacheprovider", "--no-header", "-o",
                            "addopts=", *tests])
        sys.stdout.flush()
        os._exit(int(code))
    end = None if timeout is None else time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, 0 if end is None else os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > end:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return -9
        time.sleep(0.2)


def _options(argv: list[str]) -> dict | None:
    """The command line's area, tests, pattern and switches (None when it names no area and test)."""
    flags = ("--dry-run", "--unchecked", "--open-in-record")
    opts = {f[2:].replace("-", "_"): f in argv for f in flags}
    argv = [a for a in argv if a not in flags]
    opts["pattern"] = "*"
    if "--pattern" in argv:
        i = argv.index("--pattern")
        opts["pattern"] = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    if len(argv) < 2:
        return None
    return {**opts, "area": argv[0], "tests": argv[1:]}


def _selection(mutants: Path, record: Path, opts: dict) -> dict[Path, list[str]]:
    """The mutants to run: the survivors (and, with --unchecked, the mutants not run yet) matching the
    pattern; with --open-in-record, only those the area's record has open."""
    only = _open_in_record(record) if opts["open_in_record"] else None
    return _survivors(mutants, opts["pattern"], opts["unchecked"], only)


def main(argv: list[str]) -> int:
    opts = _options(argv)
    if opts is None:
        print(__doc__, file=sys.stderr)
        return 2
    area, tests, dry = opts["area"], opts["tests"], opts["dry_run"]
    known = layout.areas((ROOT / "pyproject.toml").read_text())
    if area not in known:
        print(f"unknown mutation area {area!r} (areas: {', '.join(known)})", file=sys.stderr)
        return 2
    mutants = ROOT / "build" / "mutation" / area / "mutants"
    for t in {t.split("::")[0] for t in tests}:  # the new tests, into the mutants' copy of tests/
        shutil.copy2(ROOT / t, mutants / t)
    os.chdir(mutants)
    sys.path.insert(0, str(mutants))
    if known[area].get("run_cache"):
        # this recheck's own (a recheck of another module of the area may run beside it: one folder each,
        # so that one's clean session never empties the runs the other's mutants are reading)
        runs = ROOT / "build" / "mutation-runs" / f"{area}-recheck-{os.getpid()}"
        shutil.rmtree(runs, ignore_errors=True)
        atexit.register(shutil.rmtree, runs, True)  # (the forked sessions leave by os._exit: not theirs)
        os.environ["MOCOSIM_TEST_RUN_CACHE"] = str(runs)
    os.environ["MOCOSIM_TEST_CACHE"] = str(ROOT / "build" / "mutation-fmus")
    import mocosim  # the mutated package, imported once before the forks (as mutmut does)

    if not str(mocosim.__file__).startswith(str(mutants)):
        print(f"mocosim imports from {mocosim.__file__}, not the mutants' copy", file=sys.stderr)
        return 2
    began = time.monotonic()
    if _run("", tests) != 0:
        print("the tests fail on the code as it is: nothing recorded", file=sys.stderr)
        return 1
    timeout = max(60.0, 10 * (time.monotonic() - began))  # (mutmut's rule of thumb: a multiple of the clean run)
    killed = survived = 0
    for meta, names in _selection(mutants, ROOT / "benchmarks" / "mutation" / f"{area}.json", opts).items():
        for name in names:
            code = _run(name, tests, timeout)
            if code != 0:
                killed += 1
            else:
                survived += 1
            print(f"{'timeout ' if code == -9 else 'killed  ' if code else 'survived'} {name}", flush=True)
            if code and not dry:  # at once: a recheck stopped part way keeps what it killed
                _record_kill(meta, name)
    print(f"{killed} killed, {survived} still surviving", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
