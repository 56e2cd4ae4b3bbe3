"""The log's writes on their own thread (pipeline/log/write_thread.py): in order, waited for when a
result is needed, bounded, a failed write raised on the caller's thread; and a recorder that uses it
writes the file the in-line recorder writes, record for record."""
import errno
import functools
import threading
from pathlib import Path

import pytest
from mcap.stream_reader import StreamReader
from mcap.records import Attachment, Metadata, Message

from mocosim.pipeline import run as run_module
from mocosim.pipeline.log import mcap_writer, recorder
from mocosim.pipeline.log.write_thread import WriteThread
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

ROOT = Path(__file__).resolve().parent.parent


def test_writes_run_in_the_order_submitted_on_one_other_thread_and_call_waits_for_them():
    w, seen, threads = WriteThread(depth=3), [], set()
    gate = threading.Event()

    def op(k):
        if k == 0:
            gate.wait(5)  # the first write is slow: the others wait behind it
        threads.add(threading.get_ident())
        seen.append(k)

    w.submit(op, 0)
    helper = threading.Thread(target=lambda: [w.submit(op, k) for k in range(1, 500)])
    helper.start()
    helper.join(0.3)
    assert helper.is_alive() and seen == []  # at most `depth` writes wait: the submitter is held back
    gate.set()
    helper.join(5)
    assert w.call(len, seen) == 500 and seen == list(range(500))  # call: after every write before it
    assert threads == {w._thread.ident} and w._thread.ident != threading.get_ident()
    w.close()
    w.close()  # twice: nothing more
    assert not w._thread.is_alive()
    with pytest.raises(RuntimeError, match="^the log's writer thread is closed$"):
        w.submit(op, 0)


def test_a_failed_write_drops_the_rest_and_is_raised_on_the_callers_thread():
    w, seen = WriteThread(), []

    def full(_):
        raise OSError(errno.ENOSPC, "No space left on device")

    w.submit(seen.append, 1)
    w.submit(full, 2)
    w.submit(seen.append, 3)  # (may be queued before the failure is known: dropped)
    with pytest.raises(OSError) as info:
        w.call(seen.append, 4)
    assert info.value.errno == errno.ENOSPC and seen == [1]
    with pytest.raises(OSError):
        w.submit(seen.append, 5)
    with pytest.raises(OSError):
        w.close()
    assert seen == [1] and not w._thread.is_alive()


def _records(path: Path) -> list:
    """The file's records in order (chunks opened), the run's wall time and the attachments'
    creation times left out (they differ between any two runs)."""
    out = []
    with open(path, "rb") as f:
        for r in StreamReader(f, skip_magic=False, emit_chunks=False).records:
            if isinstance(r, Metadata) and r.name == "run":
                r.metadata.pop("wall_s")
            if isinstance(r, Attachment):
                r = (r.name, r.media_type, r.data, r.log_time)
            if type(r).__name__ in ("AttachmentIndex", "SummaryOffset", "Footer", "DataEnd", "MetadataIndex",
                                    "ChunkIndex", "Statistics"):
                continue  # the summary: offsets move with the run's wall time text; the counts are the messages'
            out.append(r)
    return out


def _channel(records: list, topic: str) -> int:
    return next(r.id for r in records if type(r).__name__ == "Channel" and r.topic == topic)


@pytest.mark.parametrize("sets", [
    ["duration=1.0"],                                        # the compiled loop, a moving quintic
    ["duration=0.3", "controller.period=2ms"],               # two rates: the Python loop, a message an instant
    ["duration=2.0", "controller.omega=80", "latency.actuator=8ms"],  # diverges at 0.46 s: flushed at the end
    # a timed line: its /timing channel registered at its first draw, mid-run, among the writes waiting
    ["duration=0.3", "latency.actuator={dist: uniform, low: 0ms, high: 0.3ms}", "latency.loss.actuator=0.1"],
])
def test_the_threaded_recorder_writes_the_file_the_inline_one_writes(tmp_path, cache, monkeypatch, sets):
    """The shipped panda computed-torque scenario (its moving quintic; q0 off the reference), recorded
    with the writes on their thread (the default) and in line: the same records in the same order (so
    the same chunks: the MessageIndex records say where each message is in its chunk), in the
    compiled loop, the two-rate Python loop and a run that diverges part way."""
    sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", sets)
    threaded, res_t = run_scenario(sc, log_path=tmp_path / "threaded.mcap", cache_dir=cache)
    monkeypatch.setattr(run_module, "McapRecorder", functools.partial(recorder.McapRecorder, write_thread=False))
    inline, res_i = run_scenario(sc, log_path=tmp_path / "inline.mcap", cache_dir=cache)
    assert (res_t.status, res_t.steps, res_t.reason) == (res_i.status, res_i.steps, res_i.reason)
    a, b = _records(threaded), _records(inline)
    messages = [r for r in a if isinstance(r, Message)]
    assert len(messages) > 100 and len({r.log_time for r in messages}) > 100
    assert a == b
    if any(x.startswith("latency.loss") for x in sets):
        assert any(isinstance(r, Message) and r.channel_id == _channel(a, "/timing/actuator") for r in a)
    if "controller.omega=80" in sets:
        assert res_t.status == "ended_early" and 300 < res_t.steps < 2000, (res_t.status, res_t.steps)


def test_a_write_that_fails_mid_run_ends_the_run_as_a_write_in_line_would(tmp_path, cache, monkeypatch):
    """The disk fills at the fourth block of records: the run ends early (not a traceback, not a hang),
    its result says why, and the log is read as truncated up to its last complete chunk."""
    from mocosim.pipeline.log.logreader import read_log

    calls = []
    add_block = mcap_writer.McapWriter.add_block

    def filling(self, data, index):
        calls.append(threading.current_thread().name)
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        return add_block(self, data, index)

    monkeypatch.setattr(mcap_writer.McapWriter, "add_block", filling)
    sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", ["duration=2.0"])
    log, res = run_scenario(sc, log_path=tmp_path / "full.mcap", cache_dir=cache)
    assert (res.status, res.reason) == ("ended_early", "OSError: [Errno 28] No space left on device; the log could "
                                                       "not be finished (No space left on device): it is truncated")
    assert set(calls) == {"mocosim-log-writes"}  # the blocks were written on the writer thread
    assert res.t_end_ns < 2_000_000_000
    got = read_log(log)
    assert got.truncated


def test_the_recorders_buffers_go_round(tmp_path, cache, monkeypatch):
    """A buffer the writer thread has written is filled again: over a run of many chunks, a few
    buffers serve them all (at most the waiting writes, the one being written and the one filled)."""
    from mocosim.pipeline.log.write_thread import DEPTH

    seen = []
    encode = recorder._Rows._encode

    def spy(self, full, m, first):
        seen.append(id(full))
        return encode(self, full, m, first)

    monkeypatch.setattr(recorder._Rows, "_encode", spy)
    sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", ["duration=3.0"])
    _, res = run_scenario(sc, log_path=tmp_path / "round.mcap", cache_dir=cache)
    assert res.completed and len(seen) > 10 and len(set(seen)) <= DEPTH + 2, (len(seen), len(set(seen)))


def test_a_recorders_write_that_needs_its_result_waits_for_the_writes_before_it(tmp_path):
    """McapRecorder._call (a channel registered at an FMU's first message or a line's first draw) runs
    after every write submitted before it, on the writer thread's heels, and returns its result; a
    recorder writing in line calls it at once."""
    rec = recorder.McapRecorder(tmp_path / "x.mcap", channels=[], joint_names=None, urdf=None, tf_source=None)
    rec._writes = WriteThread()
    order, gate = [], threading.Event()
    rec._submit(lambda: (gate.wait(5), order.append("before")))
    helper = threading.Thread(target=lambda: order.append(rec._call(lambda: "after")))
    helper.start()
    helper.join(0.3)
    assert helper.is_alive() and order == []  # it waits for the write before it
    gate.set()
    helper.join(5)
    assert order == ["before", "after"]
    rec._writes.close()
    inline = recorder.McapRecorder(tmp_path / "y.mcap", channels=[], joint_names=None, urdf=None, tf_source=None,
                                   write_thread=False)
    assert inline._call(lambda x: x + 1, 41) == 42 and inline._submit(order.append, "now") is None
    assert order[-1] == "now"


def test_a_log_that_cannot_be_finished_makes_a_completed_run_end_early_and_says_why(tmp_path, cache, monkeypatch):
    """The run itself completes, then the disk fills as the log's summary is written: the run is not a
    success (ended_early), its reason says the log is truncated and why, and the log reads as truncated."""
    from mocosim.pipeline.log.logreader import read_log

    def full(self):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(mcap_writer.McapWriter, "finish", full)
    sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", ["duration=0.5"])
    log, res = run_scenario(sc, log_path=tmp_path / "unfinished.mcap", cache_dir=cache)
    assert (res.status, res.reason) == ("ended_early", "the log could not be finished (No space left on device): "
                                                       "it is truncated"), (res.status, res.reason)
    assert res.steps == 500 and read_log(log).truncated


def test_the_writer_thread_does_not_keep_a_process_alive():
    """A thread left unclosed (a process ending another way than through the run's end) does not hold
    the interpreter at exit."""
    import subprocess
    import sys

    code = "; ".join(["from mocosim.pipeline.log.write_thread import WriteThread", "w = WriteThread()",
                      "w.submit(print, 'submitted')", "w.call(lambda: None)"])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and out.stdout.splitlines() == ["submitted"], out
