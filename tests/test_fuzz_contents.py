"""A fuzzer of contents: seeded edits of what a real log holds (message payloads, their stamps, the
channel and schema tables) and of a real checkpoint's fields, each handed to the commands that read
them. For every case: an exit code of 0, 1 or 2 only, never a traceback, nothing written outside the
output folder, and a bounded time. Quick in `make test` (MOCOSIM_FUZZ cases, 24 by default); run it
longer with MOCOSIM_FUZZ=2000."""
import base64
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import recorded_log
from mocosim.pipeline.cli import main
from mocosim.pipeline.log.mcap_writer import McapWriter

CASES = int(os.environ.get("MOCOSIM_FUZZ", "24"))
ROOT = Path(__file__).resolve().parent.parent


def rewrite(src: Path, dst: Path, rng) -> str:
    """A copy of the log with one seeded edit; what was edited."""
    from mcap.reader import make_reader

    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = list(reader.iter_messages())
        f.seek(0)
        atts = list(make_reader(f).iter_attachments())
        f.seek(0)
        metas = list(make_reader(f).iter_metadata())
    kind = rng.choice(["flip", "cut", "grow", "stamp", "stamps", "topic", "schema", "drop"])
    victim = rng.choice(sorted({c.topic for _, c, _ in msgs}))
    schemas = {k: s.name for k, s in summary.schemas.items()}
    topics = {k: c.topic for k, c in summary.channels.items()}
    if kind == "topic":
        k = rng.choice(sorted(topics))
        topics[k] = rng.choice(["/joint_states", "/reference", "/controller/tau", "/x", topics[k] + "/"])
    if kind == "schema":
        k = rng.choice(sorted(schemas))
        schemas[k] = rng.choice(["sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray",
                                 "std_msgs/msg/String", "tf2_msgs/msg/TFMessage", "std_msgs/msg/Int8MultiArray", "x"])
    with open(dst, "wb") as out:
        w = McapWriter(out)
        sid = {k: w.register_schema(schemas[k], s.encoding, s.data) for k, s in summary.schemas.items()}
        cid = {k: w.register_channel(topics[k], c.message_encoding, sid.get(c.schema_id, 0), dict(c.metadata))
               for k, c in summary.channels.items()}
        n = sum(c.topic == victim for _, c, _ in msgs)
        pick = int(rng.integers(0, max(n, 1)))
        seen = -1
        for _, ch, m in msgs:
            data, t = bytes(m.data), m.log_time
            if ch.topic == victim:
                seen += 1
                if seen == pick or kind == "stamps":
                    if kind == "flip" and data:
                        b = bytearray(data)
                        for _ in range(int(rng.integers(1, 8))):
                            b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
                        data = bytes(b)
                    elif kind == "cut":
                        data = data[:int(rng.integers(0, len(data) + 1))]
                    elif kind == "grow":
                        data = data + bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
                    elif kind in ("stamp", "stamps"):
                        t = int(rng.choice([0, t - 10 ** 6, t + 10 ** 15, 2 ** 63 - 1, int(rng.integers(0, 10 ** 10))]))
                        t = max(0, min(t, 2 ** 64 - 1))
                    elif kind == "drop":
                        continue
            w.add_message(cid[ch.id], t, data, t)
        for a in atts:
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        for m in metas:
            w.add_metadata(m.name, dict(m.metadata))
        w.finish()
    return f"{kind} on {victim}"


def _files(folder: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def _judge(result, what: str, took: float):
    assert result.exit_code in (0, 1, 2), (what, result.exit_code, result.output[-500:])
    assert result.exception is None or isinstance(result.exception, SystemExit), (what, repr(result.exception))
    assert "Traceback" not in result.output, (what, result.output[-500:])
    assert took < 60, (what, took)


@pytest.fixture(scope="module")
def sources(tmp_path_factory, cache):
    logs = [recorded_log(tmp_path_factory, cache, scen, ["duration=0.1"]) for scen in (
        "planar2_computed_torque.yaml", "planar2_adaptive_slotine_li.yaml", "panda_task_computed_torque.yaml")]
    out = tmp_path_factory.mktemp("ckpt")
    res = CliRunner().invoke(main, ["run", str(ROOT / "scenarios" / "planar2_computed_torque.yaml"), "-o", str(out),
                                    "--set", "duration=0.1", "--checkpoint-every", "0.05s"],
                             env={"MOCOSIM_CACHE": str(cache)})
    assert res.exit_code == 0, res.output
    ck = next(out.glob("*.ckpt.json"))
    return logs, ck


@pytest.mark.parametrize("seed", range(CASES))
def test_edited_log_contents_end_in_an_exit_code_never_a_traceback(sources, tmp_path, seed, cache, monkeypatch):
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    rng = np.random.default_rng(seed)
    logs, _ = sources
    log = logs[seed % len(logs)]  # a joint-space law, an adaptive one (chi_hat), a task-space one (X_d)
    work = tmp_path / "work"
    work.mkdir()
    bad = work / "fuzzed.mcap"
    what = rewrite(log, bad, rng)
    before = _files(tmp_path)
    for cmd in (["info", str(bad)], ["validate", str(bad), "--json", str(work / "r.json")],
                ["view", str(bad), "--save", str(work / "v.rrd"), "--meshes", "none"]):
        t = time.perf_counter()
        r = CliRunner().invoke(main, cmd)
        _judge(r, f"{what}: {cmd[0]}", time.perf_counter() - t)
    written = set(_files(tmp_path)) - set(before)
    assert all(p.parent == work for p in written), (what, written)  # nothing outside the output folder


@pytest.mark.parametrize("seed", range(max(4, CASES // 3)))
def test_edited_checkpoints_end_in_an_exit_code_never_a_traceback(sources, tmp_path, seed, cache, monkeypatch):
    from mocosim.pipeline.cosim.checkpoint import seal_of

    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    rng = np.random.default_rng(1000 + seed)
    _, ck = sources
    data = json.loads(ck.read_text())
    field = str(rng.choice(["k", "t_ns", "period_ns", "units", "inputs", "lines", "format", "run"]))
    def one(options):
        return options[int(rng.integers(0, len(options)))]
    if field in ("k", "t_ns", "period_ns", "format"):
        data[field] = one([-1, 0, 2 ** 70, "x", None, 3.5, data[field] + 1])
    elif field == "units":
        name = rng.choice(sorted(data["units"]))
        raw = bytearray(base64.b64decode(data["units"][name]))
        if raw:
            raw[int(rng.integers(0, len(raw)))] ^= 0xFF
        data["units"][name] = one([base64.b64encode(bytes(raw)).decode(), "!!", "", base64.b64encode(raw[:3]).decode()])
    elif field == "inputs":
        data["inputs"] = one([[], [[1e308] * 3], data["inputs"][:1], [["x"]]])
    elif field == "lines":
        data["lines"] = one([[], [{"queue": [[-5, 10 ** 12, [1.0]]], "current": None}], None])
    else:
        data["run"] = {"scenario_sha256": "0" * 64}
    if rng.random() < 0.7:  # most resealed: the checks behind the seal are what is fuzzed
        data["seal"] = seal_of(data)
    bad = tmp_path / "fuzzed.ckpt.json"
    bad.write_text(json.dumps(data, default=str))
    t = time.perf_counter()
    r = CliRunner().invoke(main, ["run", str(ROOT / "scenarios" / "planar2_computed_torque.yaml"), "-o",
                                  str(tmp_path / "out"), "--set", "duration=0.1", "--resume", str(bad)])
    _judge(r, f"checkpoint {field}", time.perf_counter() - t)
