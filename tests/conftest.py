import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the test units (tests/units.py) must import inside FMU hosts

if os.environ.get("MOCOSIM_TEST_RUN_CACHE"):  # mutation testing of the validator only (tests/run_cache.py)
    import run_cache

    run_cache.install(Path(os.environ["MOCOSIM_TEST_RUN_CACHE"]))


NATIVE_NOTE: list[str] = []  # what the session did with the native libraries (printed at the end)


def pytest_sessionstart(session):
    """A session starts with no ideal loop shared (pipeline/validation/ideal.py `shared`): mutmut forks each
    mutant's session from a process that ran the clean tests, whose shared loops would answer the mutant's
    own calls, keyed as they are by the loop's name, not its code (the mutated loop would never run)."""
    ideal = sys.modules.get("mocosim.pipeline.validation.ideal")
    if ideal is not None:
        ideal._SHARED.clear()


def pytest_terminal_summary(terminalreporter):
    for line in NATIVE_NOTE:
        terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """A session-wide FMU cache (builds are content-addressed, so sharing is safe)."""
    path = Path(os.environ.get("MOCOSIM_TEST_CACHE", tmp_path_factory.mktemp("fmu-cache")))
    return path


@pytest.fixture(scope="session", autouse=True)
def _native_units_built_once(cache):
    """The native libraries, built before the first test (a few minutes the first time on 2
    cores), and the session's cache for every mocosim process a test starts: `backend: auto`
    then picks the same units in every test, whatever their order, and no test waits for a
    build inside its own deadline. Without a compiler auto falls back to the Python units (and
    the tests that need native ones skip)."""
    import shutil
    import time

    from mocosim.fmus.native import NativeUnavailable, build_all

    users = Path(os.environ.get("MOCOSIM_CACHE") or Path.home() / ".cache" / "mocosim") / "native"
    os.environ.setdefault("MOCOSIM_CACHE", str(cache))
    mine = Path(cache) / "native"
    if users.is_dir() and users.resolve() != mine.resolve():  # what `make demo` built: content-addressed, the same
        mine.mkdir(parents=True, exist_ok=True)
        for f in users.glob("mocosim_*.so*"):
            if not (mine / f.name).exists():
                shutil.copy2(f, mine / f.name)
    before = {p.name for p in mine.glob("*.so")} if mine.is_dir() else set()
    start = time.perf_counter()
    try:
        libs = build_all(cache)
    except NativeUnavailable as exc:
        NATIVE_NOTE.append(f"native units: not built here ({exc}): the Python units run, the native tests skip")
        return
    built = [p.name for p in libs if p.name not in before]
    NATIVE_NOTE.append(f"native units: built {', '.join(built)} in {time.perf_counter() - start:.0f} s" if built else
                       f"native units: reused ({', '.join(p.name for p in libs)}; from {users.parent} where "
                       "`make demo` built them, or this session's cache)")


def recorded_log(tmp_path_factory, cache, scenario: str, sets: list[str]) -> Path:
    """The log of a shipped scenario with overrides, run to completion in a fresh folder."""
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    out = tmp_path_factory.mktemp(Path(scenario).stem)
    log, res = run_scenario(Scenario.load(HERE.parent / "scenarios" / scenario, sets), out, cache_dir=cache)
    assert res.completed, res.reason
    return log


@pytest.fixture(autouse=True)
def _no_recording_in_a_forked_mutant_worker(monkeypatch):
    """mutmut runs each mutant in a process forked from one that already started rerun: rerun's
    threads do not survive a fork, and writing a recording there waits forever. Inside such a
    worker a test that writes one is skipped (the view is not among the mutated modules)."""
    if "__mutmut_" in os.environ.get("MUTANT_UNDER_TEST", ""):
        import mocosim.pipeline.view as view

        def skip(*args, **kwargs):
            pytest.skip("rerun cannot record in a forked mutmut worker")

        monkeypatch.setattr(view, "view", skip)


_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave without the interpreter's teardown (see pipeline/cli.py: pythonfmu's native
    libraries can corrupt the heap at shutdown, after every result is reported)."""
    if "code" in _EXIT and os.environ.get("MOCOSIM_CLEAN_EXIT", "1") == "1":
        import sys
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["code"])


@pytest.fixture(params=["compiled", "python"])
def both_loops(request, monkeypatch):
    """The test twice: with the master's compiled hot path where it applies (the default) and with
    the Python loop alone (MOCOSIM_FASTLOOP=0), so that both stay under the same tests."""
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1" if request.param == "compiled" else "0")
    return request.param
