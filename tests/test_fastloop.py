"""The master's compiled hot path (pipeline/cosim/fastloop.c) against the Python loop it replaces:
the same systems run both ways give the same log, value for value, and the same end (status,
reason, instant, steps, unit, variable); every fault the Python loop names is named the same;
checkpoints are the same file and resume the same way; what it cannot run goes to the Python
loop. A spy on the compiled loop makes sure each comparison did run it (a comparison of the
Python loop with itself would pass whatever fastloop.c does)."""
import dataclasses
import json
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import ctypes

import numpy as np
import pytest

import units
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cosim import fastloop
from mocosim.pipeline.cosim.checkpoint import FORMAT
from mocosim.pipeline.cosim.master import Master, Observer
from mocosim.pipeline.cosim.system import Connection, System, Unit
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

ROOT = Path(__file__).resolve().parent.parent
MS = 1_000_000

# skipped without a C compiler only: with one, a compiled loop that does not build or load fails here
pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler: the Python loop runs (tested everywhere else)")


@pytest.fixture
def chunks(monkeypatch):
    """The number of runs that went through the compiled loop, per mode (MOCOSIM_FASTLOOP)."""
    seen = []
    real = Master._run_chunks

    def spy(self, *args, **kw):
        seen.append(self)
        return real(self, *args, **kw)

    monkeypatch.setattr(Master, "_run_chunks", spy)
    return seen


def both(monkeypatch, chunks, fn):
    """fn() with the compiled loop, then with the Python loop; the first must have used the
    compiled loop and the second not."""
    out = []
    for on in ("1", "0"):
        monkeypatch.setenv("MOCOSIM_FASTLOOP", on)
        before = len(chunks)
        out.append(fn())
        assert len(chunks) - before == (1 if on == "1" else 0), f"MOCOSIM_FASTLOOP={on}: compiled loop used?"
    return out


def end(res):
    return dataclasses.replace(res, wall_s=0.0)


def same_logs(a: Path, b: Path):
    la, lb = read_log(a), read_log(b)
    assert la.complete and lb.complete
    assert la.signals.keys() == lb.signals.keys()
    for topic, sa in la.signals.items():
        sb = lb.signals[topic]
        assert np.array_equal(sa.t, sb.t), topic
        assert sa.fields.keys() == sb.fields.keys(), topic
        for f in sa.fields:
            assert np.array_equal(sa.fields[f], sb.fields[f], equal_nan=True), (topic, f)
    ra, rb = dict(la.metadata["run"]), dict(lb.metadata["run"])  # the run record
    assert la.strings == lb.strings
    ra.pop("wall_s"), rb.pop("wall_s")
    assert ra == rb
    return la


@pytest.mark.parametrize("scenario, sets", [
    ("panda_computed_torque.yaml", ["duration=0.6"]),
    # whole-period latencies on both connections, the first value held, a sensor with noise and encoders
    ("panda_pd_gravity.yaml", ["duration=0.5", "latency.actuator=1ms", "latency.sensor=1ms", "latency.initial=first",
                               "plant.encoder_resolution=0.001", "plant.velocity_noise=0.01", "plant.noise_seed=4"]),
    ("panda_pd_gravity.yaml", ["duration=0.3", "latency.actuator=1ms", "latency.initial=0.5"]),
    ("puma560_pd_differentiated.yaml", ["duration=0.4"]),  # the differentiator unit between them
    ("planar2_adaptive_slotine_li.yaml", ["duration=0.5", "latency.actuator=2ms"]),
    ("ur5_task_joint_pid.yaml", ["duration=0.3"]),
])
def test_a_shipped_scenario_gives_the_same_log_both_ways(tmp_path, cache, monkeypatch, chunks, scenario, sets):
    sc = Scenario.load(ROOT / "scenarios" / scenario, sets)
    (a, ra), (b, rb) = both(monkeypatch, chunks, lambda: run_scenario(sc, tmp_path / f"{len(chunks)}", cache_dir=cache))
    assert ra.completed and end(ra) == end(rb)
    log = same_logs(a, b)
    assert len(log.signals["/joint_states"].t) == ra.steps + 1


def _fmu(cache, cls):
    return build_block_fmu(cls, None, cache)


def _faulty(cache, mode, t_fault=0.005, guards=None, start_ns=0, wall=None):
    us = (Unit("clock", _fmu(cache, units.Clock)),
          Unit("f", _fmu(cache, units.Faulty), {"t_fault": t_fault, "mode": mode}))
    system = System(MS, 300 * MS, us, (Connection("clock.y", "f.u", 2 * MS, "first"),), ("f.y",), start_ns=start_ns)
    return Master(system, cache, guards=guards, wall_limit_s=wall).run()


@pytest.mark.parametrize("mode, t_fault, guards, start_ns", [
    (1, 0.005, None, 0),            # doStep raises: fmi2DoStep's error status
    (2, 0.005, None, 0),            # NaN output
    (2, 0.0, None, 2_000_000_000),  # NaN at the first instant: no step made
    (3, 0.005, {"f.y": 1e3}, 0),    # runs away upwards past the guard
    (4, 0.005, {"f.y": 1e3}, 0),    # downwards
    (5, 0.005, None, 0),            # fmi2GetReal fails
    (5, 0.2, None, 0),              # ... after a chunk or more of instants
    (3, 0.25, {"clock.y": 1.0}, 0),  # a guard on another unit, never passed: f runs away unguarded
])
def test_every_fault_ends_the_run_the_same_way(cache, monkeypatch, chunks, mode, t_fault, guards, start_ns):
    a, b = both(monkeypatch, chunks, lambda: _faulty(cache, mode, t_fault, guards, start_ns))
    assert end(a) == end(b)
    assert a.status == ("completed" if guards and "clock.y" in guards else "ended_early")


def test_the_wall_clock_limit_ends_the_run_after_a_step(cache, monkeypatch, chunks):
    a, b = both(monkeypatch, chunks, lambda: _faulty(cache, 0, wall=1e-12))
    assert end(a) == end(b)
    assert (a.status, a.reason, a.steps, a.t_end_ns) == ("ended_early", "t = 0.001 s: wall-clock limit of 1e-12 s "
                                                         "exceeded", 1, MS)


class _Rows(Observer):
    """Takes the instants as rows, as the recorder does."""

    def __init__(self):
        self.t, self.rows = [], []

    def on_instants(self, t_first, rows):
        self.t += [t_first + j * MS for j in range(len(rows))]
        self.rows.append(rows.copy())


class _Each(Observer):
    def __init__(self):
        self.rows = []

    def on_start(self, layout):
        self.values = layout.values

    def on_instant(self, t_ns):
        self.rows.append(self.values.copy())


def test_observers_see_every_instant_and_one_that_reads_each_instant_gets_the_python_loop(cache, monkeypatch, chunks):
    us = (Unit("clock", _fmu(cache, units.Clock)), Unit("f", _fmu(cache, units.Faulty), {"mode": 0}))
    system = System(MS, 300 * MS, us, (Connection("clock.y", "f.u", 3 * MS),), ("f.y", "clock.y"))
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    rows = _Rows()
    assert Master(system, cache).run([rows]).completed and len(chunks) == 1
    each = _Each()
    assert Master(system, cache).run([each]).completed and len(chunks) == 1  # not compiled: reads each instant
    assert rows.t == [j * MS for j in range(301)]
    assert np.array_equal(np.concatenate(rows.rows), np.array(each.rows))


def test_an_integer_output_read_with_its_own_call_runs_in_python(cache, monkeypatch, chunks, tmp_path_factory):
    """An FMI 2 Integer output (decay's step count) is read with fmi2GetInteger, not through the
    compiled loop's fmi2GetReal: the Python loop runs it, and it still records every step."""
    import fmpy
    from test_interop import build_c_fmu

    decay = build_c_fmu(tmp_path_factory, "decay.c", "modelDescription.xml", "decay", "linux64",
                        Path(fmpy.__file__).parent / "c-code")
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    rows = _Rows()  # it takes rows only: the Python loop hands it each instant as a row
    assert Master(System(MS, 5 * MS, (Unit("d", decay),), (), ("d.n", "d.y")), cache).run([rows]).completed
    assert chunks == [] and rows.t == [k * MS for k in range(6)]
    assert np.concatenate(rows.rows)[:, 0].tolist() == [0, 1, 2, 3, 4, 5]  # n, read with fmi2GetInteger
    compiled = _Rows()
    assert Master(System(MS, 5 * MS, (Unit("d", decay),), (), ("d.n", "d.y")), cache).run([compiled]).completed
    assert Master(System(MS, 5 * MS, (Unit("d", decay),), (), ("d.y",)), cache).run([compiled]).completed
    assert len(chunks) == 1 and sum(len(r) for r in compiled.rows) == 12 and compiled.t[6:] == rows.t


def test_a_multirate_or_fmi3_system_runs_in_python(cache, monkeypatch, chunks):
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    us = (Unit("clock", _fmu(cache, units.Clock)), Unit("f", _fmu(cache, units.Faulty), {"mode": 0}, period_ns=2 * MS))
    assert Master(System(MS, 20 * MS, us, (Connection("clock.y", "f.u"),), ("f.y",)), cache).run().completed
    us = (Unit("clock", _fmu(cache, units.Clock)), Unit("f", _fmu(cache, units.Faulty), {"mode": 0}))
    frac = System(MS, 20 * MS, us, (Connection("clock.y", "f.u", MS // 2),), ("f.y",))  # splits f's steps
    assert Master(frac, cache).run().completed
    assert chunks == []


def test_checkpoints_are_the_same_file_and_resume_the_same_way(tmp_path, cache, monkeypatch, chunks):
    sc = Scenario.load(ROOT / "scenarios" / "panda_pd_gravity.yaml",
                       ["duration=0.4", "latency.actuator=3ms", "latency.initial=first", "latency.sensor=1ms"])
    every = 130 * MS  # not a multiple of the chunk: a chunk ends at each checkpoint

    def go():
        d = tmp_path / f"run{len(chunks)}"
        log, res = run_scenario(sc, d, cache_dir=cache, checkpoint_every_ns=every)
        return log, res, json.loads(log.with_suffix(".ckpt.json").read_text())
    (la, ra, ca), (lb, rb, cb) = both(monkeypatch, chunks, go)
    assert ca == cb and ca["format"] == FORMAT and ca["k"] == 390 and any(ln["queue"] for ln in ca["lines"])
    same_logs(la, lb)

    def resume():
        d = tmp_path / f"resumed{len(chunks)}"
        return run_scenario(sc, d, cache_dir=cache, resume=ca)
    (a, rra), (b, rrb) = both(monkeypatch, chunks, resume)
    assert end(rra) == end(rrb) and rra.completed
    same_logs(a, b)
    q_whole = read_log(la).signal("/joint_states").fields["position"]
    q_resumed = read_log(a).signal("/joint_states").fields["position"]
    assert np.array_equal(q_resumed, q_whole[-len(q_resumed):])  # and equal to the run made in one go


def test_a_checkpoint_queue_no_run_makes_is_left_to_the_python_loop(tmp_path, cache, monkeypatch, chunks):
    sc = Scenario.load(ROOT / "scenarios" / "panda_pd_gravity.yaml", ["duration=0.2", "latency.actuator=3ms"])
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "0")
    log, _ = run_scenario(sc, tmp_path / "a", cache_dir=cache, checkpoint_every_ns=100 * MS)
    ck = json.loads(log.with_suffix(".ckpt.json").read_text())
    line = next(ln for ln in ck["lines"] if ln["queue"])
    line["queue"][0][0] += 10**15  # arrives in 11 days: the queue would only grow
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    _, res = run_scenario(sc, tmp_path / "b", cache_dir=cache, resume=ck)
    assert res.completed and chunks == []


def test_a_signal_ends_a_compiled_run_at_a_step_boundary_with_its_log_readable(tmp_path, cache, monkeypatch, chunks):
    sc = Scenario.load(ROOT / "scenarios" / "panda_computed_torque.yaml", ["duration=60"])
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    timer = threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGTERM))
    timer.start()
    t = time.monotonic()
    try:
        log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    finally:
        timer.cancel()
    assert len(chunks) == 1 and time.monotonic() - t < 30
    assert (res.status, res.reason, res.signal) == ("interrupted", "interrupted by SIGTERM", signal.SIGTERM)
    assert 0 < res.steps < 60_000 and res.t_end_ns == (res.steps - 1) * MS  # the instant whose step was made
    js = read_log(log).signal("/joint_states")
    assert read_log(log).complete and round(js.t[-1] * 1e9) == res.t_end_ns and len(js.t) == res.steps


def test_the_compiled_loops_faults_raise_the_python_loops_errors(cache):
    """Master._fast_fault, fault by fault: the FMI call each kind names, the unit (the segment's
    or the stepper's), the instant; the wall-clock limit at the end of the step; a fault the
    Python loop has no counterpart for is named as the compiled loop's."""
    from mocosim.pipeline.errors import RunError

    us = (Unit("clock", _fmu(cache, units.Clock)), Unit("f", _fmu(cache, units.Faulty), {"mode": 0}))
    m = Master(System(MS, 10 * MS, us, (Connection("clock.y", "f.u"),), ("f.y",)), cache, wall_limit_s=0.5)
    m._seg_plan = [type("Call", (), {"unit": 1, "names": ["y"], "values": np.array([np.nan]), "unit_name": "f"})()]

    class Inst:
        def __init__(self, name):
            self.name, self.calls = name, []

        def check(self, status, what, t):
            self.calls.append((status, what, t))
            raise RunError(f"{what} returned {status}", unit=self.name, t_ns=t)

    for kind, which, unit, what in ((1, 0, 1, "fmi2SetReal"), (2, 0, 1, "fmi2GetReal"), (5, 0, 0, "fmi2SetReal"),
                                    (6, 1, 1, "doStep")):
        insts = [Inst("clock"), Inst("f")]
        with pytest.raises(RunError):
            m._fast_fault(fastloop.Outcome(0, 0, 3, kind, which, 3), insts, [], 3 * MS)
        assert insts[unit].calls == [(3, what, 3 * MS)] and insts[1 - unit].calls == [], kind
    with pytest.raises(RunError) as info:
        m._fast_fault(fastloop.Outcome(0, 0, 3, 3, 0, 0), [Inst("clock"), Inst("f")], [], 3 * MS)
    assert str(info.value) == "unit 'f', variable 'y', t = 0.003 s: non-finite output"
    with pytest.raises(RunError) as info:
        m._fast_fault(fastloop.Outcome(0, 4, 3, 7, 0, 0), [], [], 3 * MS)
    assert str(info.value) == "t = 0.004 s: wall-clock limit of 0.5 s exceeded"
    with pytest.raises(RunError) as info:
        m._fast_fault(fastloop.Outcome(0, 4, 3, 8, 0, 0), [], [], 3 * MS)
    assert str(info.value) == "t = 0.003 s: the compiled loop stopped (queue) where the Python loop would not"
    m.outputs[:] = 5.0
    with pytest.raises(RunError) as info:
        m._fast_fault(fastloop.Outcome(0, 4, 3, 4, 0, 0), [], [(slice(0, 1), 2.0, (("f", "y"),))], 3 * MS)
    assert str(info.value) == "unit 'f', variable 'y', t = 0.003 s: diverged: |y| = 5 > 2"


def test_an_observer_that_set_its_own_on_instant_gets_the_python_loop(cache, monkeypatch, chunks):
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    seen = []

    class Own(Observer):
        def on_start(self, layout):
            self.on_instant = seen.append  # as the recorder does for one rate, without on_instants

    system = System(MS, 5 * MS, (Unit("clock", _fmu(cache, units.Clock)),), (), ("clock.y",))
    assert Master(system, cache).run([Own()]).completed
    assert chunks == [] and seen == [k * MS for k in range(6)]


def test_an_observer_declares_how_it_takes_the_instants(cache, monkeypatch, chunks):
    """Observer.instant_sinks decides, not the methods an observer happens to have: rows only gets
    the compiled loop's chunks (with an on_instant it does not declare); `each` gets every instant
    from the Python loop (with an on_instants it does not declare); neither: nothing."""
    from mocosim.pipeline.cosim.master import InstantSinks

    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    system = System(MS, 5 * MS, (Unit("clock", _fmu(cache, units.Clock)),), (), ("clock.y",))
    got = {"rows": [], "each": [], "undeclared": []}

    class Declared(Observer):
        def __init__(self, which):
            self.which = which

        def on_instant(self, t_ns):
            got["undeclared" if self.which == "rows" else "each"].append(t_ns)

        def on_instants(self, t_first, rows):
            got["undeclared" if self.which == "each" else "rows"].append((t_first, len(rows)))

        def instant_sinks(self):
            return InstantSinks(rows=self.on_instants) if self.which == "rows" else \
                InstantSinks(each=self.on_instant) if self.which == "each" else InstantSinks()

    assert Master(system, cache).run([Declared("rows")]).completed
    assert chunks and sum(n for _, n in got["rows"]) == 6 and got["undeclared"] == []
    chunks.clear()
    assert Master(system, cache).run([Declared("each")]).completed
    assert chunks == [] and got["each"] == [k * MS for k in range(6)] and got["undeclared"] == []
    assert Master(system, cache).run([Declared("none")]).completed and got["undeclared"] == []


@pytest.mark.parametrize("every_ms, duration, expected_k", [(2, "0.4", 398), (100, "0.2", 100), (300, "0.2", None)])
def test_checkpoints_at_their_instants_only_both_ways(tmp_path, cache, monkeypatch, chunks, every_ms, duration,
                                                    expected_k):
    """A checkpoint every 2 ms with 3 ms of latency (the delayed line has held nothing yet at 2 ms,
    so a run's first checkpoint holds no value for it), one at 100 ms of a 200 ms run (never at the
    last instant), none when the interval is longer than the run: the same files both ways."""
    sc = Scenario.load(ROOT / "scenarios" / "panda_pd_gravity.yaml", [f"duration={duration}", "latency.actuator=3ms"])
    seen_first = []

    def go():
        d = tmp_path / f"run{len(chunks)}-{os.environ['MOCOSIM_FASTLOOP']}"
        real = Master.checkpoint

        def spy(self, k, t, insts, set_bufs):
            data = real(self, k, t, insts, set_bufs)
            if not seen_first or seen_first[-1][0] != os.environ["MOCOSIM_FASTLOOP"]:
                seen_first.append((os.environ["MOCOSIM_FASTLOOP"], data))
            return data
        monkeypatch.setattr(Master, "checkpoint", spy)
        log, res = run_scenario(sc, d, cache_dir=cache, checkpoint_every_ns=every_ms * MS)
        monkeypatch.setattr(Master, "checkpoint", real)
        ck = log.with_suffix(".ckpt.json")
        return res, (json.loads(ck.read_text()) if ck.exists() else None)
    (ra, ca), (rb, cb) = both(monkeypatch, chunks, go)
    assert ra.completed and end(ra) == end(rb) and ca == cb
    assert (ca["k"] if ca else None) == expected_k
    if every_ms == 2:
        firsts = [d for _, d in seen_first]
        assert len(firsts) == 2 and firsts[0] == firsts[1] and firsts[0]["k"] == 2
        assert any(ln["current"] is None and ln["queue"] for ln in firsts[0]["lines"])  # sent, not arrived


@pytest.mark.parametrize("change", ["swap", "duplicate"])
def test_a_checkpoint_queue_out_of_order_is_left_to_the_python_loop(tmp_path, cache, monkeypatch, chunks, change):
    sc = Scenario.load(ROOT / "scenarios" / "panda_pd_gravity.yaml", ["duration=0.2", "latency.actuator=3ms"])
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "0")
    log, _ = run_scenario(sc, tmp_path / "a", cache_dir=cache, checkpoint_every_ns=100 * MS)
    ck = json.loads(log.with_suffix(".ckpt.json").read_text())
    line = next(ln for ln in ck["lines"] if len(ln["queue"]) >= 2)
    q = line["queue"]
    q[0], q[1] = (q[1], q[0]) if change == "swap" else (q[0], list(q[0]))  # each still arrives L after it was sent
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    _, res = run_scenario(sc, tmp_path / "b", cache_dir=cache, resume=ck)
    assert res.completed and chunks == []


def test_the_library_is_built_once_into_the_cache_and_refused_when_it_cannot_be(tmp_path, monkeypatch):
    """fastloop.library from an empty cache: compiled into <cache>/native with the mode the umask
    gives, loaded, the same object the second time; None when turned off, without a C compiler,
    when the compiler fails (nothing left behind) or when the cached file is no library (it is
    removed, so that the next call builds it again)."""
    import stat
    import subprocess

    monkeypatch.setattr(fastloop, "_LIB", {})  # this process's memo: start from nothing
    monkeypatch.delenv("MOCOSIM_FASTLOOP", raising=False)
    dll = fastloop.library(tmp_path / "a")
    (lib,) = (tmp_path / "a" / "native").glob("mocosim_fastloop_*.so")
    assert dll is not None and hasattr(dll, "mocosim_fastloop_run") and fastloop.library(tmp_path / "a") is dll
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(lib.stat().st_mode) == 0o666 & ~mask
    assert dll.mocosim_fastloop_run.restype is ctypes.c_int and len(dll.mocosim_fastloop_run.argtypes) == 5
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "0")
    assert fastloop.library(tmp_path / "b") is None and not (tmp_path / "b").exists()
    monkeypatch.setenv("MOCOSIM_FASTLOOP", "1")
    monkeypatch.setattr(fastloop.shutil, "which", lambda name: None)
    assert fastloop.library(tmp_path / "c") is None
    monkeypatch.undo()
    monkeypatch.setattr(fastloop, "_LIB", {})
    real = subprocess.run
    monkeypatch.setattr(fastloop.subprocess, "run", lambda cmd, **kw: real(["false"], **kw))
    assert fastloop.library(tmp_path / "d") is None and list((tmp_path / "d" / "native").glob("*.so")) == []
    monkeypatch.setattr(fastloop.subprocess, "run", real)
    bad = tmp_path / "e" / "native" / lib.name
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"not a library")
    assert fastloop.library(tmp_path / "e") is None and not bad.exists()
    assert fastloop.library(tmp_path / "e") is not None and bad.is_file()  # built again


def test_the_library_is_named_by_its_source_and_flags_and_found_under_either_compiler_name(tmp_path, monkeypatch):
    """The cache holds <cache>/native/mocosim_fastloop_<first 16 hex digits of SHA-256(source + the
    generated structs' header + flags)>.so, so an edited fastloop.c is compiled anew, never mistaken
    for the old build; the compiler is `cc` or else `gcc`; the entry point is declared with its C
    signature."""
    import hashlib

    monkeypatch.delenv("MOCOSIM_FASTLOOP", raising=False)
    monkeypatch.setattr(fastloop, "_LIB", {})
    digest = hashlib.sha256(fastloop.SOURCE.read_bytes() + fastloop.header().encode()
                            + " ".join(fastloop.FLAGS).encode()).hexdigest()[:16]
    dll = fastloop.library(tmp_path / "a")
    assert [p.name for p in (tmp_path / "a" / "native").glob("*.so")] == [f"mocosim_fastloop_{digest}.so"]
    P = ctypes.POINTER
    assert dll.mocosim_fastloop_run.argtypes == [P(fastloop._Loop), ctypes.c_int64, ctypes.c_int64,
                                                 P(ctypes.c_double), P(fastloop.Outcome)]
    edited = tmp_path / "fastloop.c"
    edited.write_bytes(fastloop.SOURCE.read_bytes() + b"\n/* edited */\n")
    monkeypatch.setattr(fastloop, "SOURCE", edited)
    assert fastloop.library(tmp_path / "a") is not dll
    assert len(list((tmp_path / "a" / "native").glob("mocosim_fastloop_*.so"))) == 2
    which = shutil.which
    for missing in ("cc", "gcc"):
        monkeypatch.setattr(fastloop, "_LIB", {})
        monkeypatch.setattr(fastloop.shutil, "which", lambda name, m=missing: None if name == m else which(name))
        assert fastloop.library(tmp_path / missing) is not None, missing


def test_the_c_structs_are_generated_from_the_ctypes_ones_and_checked_at_load(tmp_path, monkeypatch, capfd):
    """fastloop.c reads the tables through a header generated from fastloop.py's ctypes structs (one
    layout), with the fault codes by name; a library whose sizes are not ctypes' (here: built from a
    header with one more field) is not used: a notice, and the Python loop runs."""
    import ctypes as C
    import re

    text = fastloop.header()
    for name, cls in fastloop.STRUCTS.items():
        assert f"}} {name};" in text and all(re.search(rf"[ *]{f};", text) for f, _ in cls._fields_), name
    assert "FAULT_NON_FINITE = 3" in text and "FAULT_QUEUE = 8" in text
    assert "fault(o, k, FAULT_" in fastloop.SOURCE.read_text() and "fault(o, k, 3" not in fastloop.SOURCE.read_text()
    monkeypatch.delenv("MOCOSIM_FASTLOOP", raising=False)
    monkeypatch.setattr(fastloop, "_LIB", {})
    dll = fastloop.library(tmp_path)
    assert dll is not None and [dll.mocosim_fastloop_sizeof(i) for i in range(len(fastloop.STRUCTS))] == \
        [C.sizeof(cls) for cls in fastloop.STRUCTS.values()]
    wider = text.replace("  double h_s;\n} Unit;", "  double h_s;\n  double extra;\n} Unit;")
    assert wider != text
    monkeypatch.setattr(fastloop, "header", lambda: wider)
    capfd.readouterr()
    assert fastloop.library(tmp_path) is None
    assert "lays out its tables otherwise than this code: the Python loop runs" in capfd.readouterr().err


def test_a_compiled_loop_that_does_not_build_says_nothing(tmp_path, monkeypatch, capfd):
    """A fastloop.c the compiler rejects: library() returns None (the master then takes the Python
    loop), leaves no library behind and prints nothing: the compiler's errors are captured, a user
    sees the run, not gcc."""
    broken = tmp_path / "fastloop.c"
    broken.write_text("this is not C\n")
    monkeypatch.setattr(fastloop, "SOURCE", broken)
    monkeypatch.setattr(fastloop, "_LIB", {})
    monkeypatch.delenv("MOCOSIM_FASTLOOP", raising=False)
    capfd.readouterr()
    assert fastloop.library(tmp_path / "c") is None
    out, err = capfd.readouterr()
    assert (out, err) == ("", "") and list((tmp_path / "c" / "native").glob("*.so")) == []
