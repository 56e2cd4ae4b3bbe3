"""Untrusted contents, not just untrusted containers: what a log's messages hold, a checkpoint, the
FMU cache, text with control characters, sizes that would exhaust the machine, names where another
user planted a symlink, and two commands at once. Each case is one a file from someone else can
bring; each ends with a clear exit 2 (or 1 for a run that cannot finish), never a traceback, and
never writes outside what the user asked for (docs/reliability.md lists them)."""
import json
import os
import resource
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from conftest import recorded_log
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError, printable
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.log.mcap_writer import McapWriter
from mocosim.pipeline.validation import validate as V

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
MOCOSIM = Path(sys.executable).parent / "mocosim"


def _cli(args, env=None, timeout=120, limits=None):
    """The installed program as a user runs it: (exit code, stdout, stderr)."""
    def preexec():
        for what, value in (limits or {}).items():
            resource.setrlimit(what, (value, value))
    r = subprocess.run([str(MOCOSIM), *args], capture_output=True, text=True, timeout=timeout,
                       env={**os.environ, **(env or {})}, preexec_fn=preexec if limits else None)
    return r.returncode, r.stdout, r.stderr


def remessage(src: Path, dst: Path, topic: str, edit) -> Path:
    """A copy of a log whose `topic` messages are edited: edit(index, data, log_time) -> (data, log_time)
    (data None: the message left out)."""
    from mcap.reader import make_reader

    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = list(reader.iter_messages())
        f.seek(0)
        atts = list(make_reader(f).iter_attachments())
        f.seek(0)
        metas = list(make_reader(f).iter_metadata())
    with open(dst, "wb") as out:
        w = McapWriter(out)
        sid = {k: w.register_schema(s.name, s.encoding, s.data) for k, s in summary.schemas.items()}
        cid = {k: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0), dict(c.metadata))
               for k, c in summary.channels.items()}
        counts = {}
        for _, ch, m in msgs:
            data, t = m.data, m.log_time
            if ch.topic == topic:
                k = counts[topic] = counts.get(topic, -1) + 1
                data, t = edit(k, data, t)
                if data is None:
                    continue
            w.add_message(cid[ch.id], t, data, t)
        for a in atts:
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        for m in metas:
            w.add_metadata(m.name, dict(m.metadata))
        w.finish()
    return dst


@pytest.fixture(scope="module")
def log(tmp_path_factory, cache):
    return recorded_log(tmp_path_factory, cache, "planar2_computed_torque.yaml", ["duration=0.2"])


def _refused(path, words, key=None):
    with pytest.raises(UserError) as info:
        V.validate_log(path)
    assert words in info.value.detail, info.value
    return info.value


# ---- D1, D2: messages that do not match their schema or the log's model ---------------------------
@pytest.mark.parametrize("what, edit, words", [
    ("three bytes", lambda k, d, t: (d[:3] if k == 5 else d, t), "message 6"),
    ("cut short", lambda k, d, t: (d[:len(d) - 9] if k == 7 else d, t), "message 8"),
    ("every one empty", lambda k, d, t: (b"", t), "message 1 is not a sensor_msgs/msg/JointState"),
    ("a first one cut", lambda k, d, t: (d[:20] if k == 0 else d, t), "message 1"),
])
def test_a_message_that_does_not_match_its_schema_names_the_channel_and_the_message(log, tmp_path, what, edit, words):
    bad = remessage(log, tmp_path / "bad.mcap", LC.JOINT_STATES, edit)
    err = _refused(bad, words)
    assert err.detail.startswith("/joint_states") and err.file == str(bad)
    for cmd in (["info"], ["validate"], ["view", "--save", str(tmp_path / "v.rrd")], ["replay", "-o", str(tmp_path)]):
        out = CliRunner().invoke(main, [cmd[0], str(bad), *cmd[1:]])
        assert out.exit_code == 2 and "/joint_states" in out.output and out.exception is None or \
            isinstance(out.exception, SystemExit), (cmd, out.output)


def test_a_joint_state_with_other_joints_than_the_model_is_refused(log, tmp_path, tmp_path_factory, cache):
    """A 6-joint message in a 2-joint log, and a log whose every message names no joint."""
    other = recorded_log(tmp_path_factory, cache, "puma560_pid.yaml", ["duration=0.01"])
    from mcap.reader import make_reader

    with open(other, "rb") as f:
        six = next(m.data for _, c, m in make_reader(f).iter_messages() if c.topic == LC.JOINT_STATES)
    bad = remessage(log, tmp_path / "six.mcap", LC.JOINT_STATES, lambda k, d, t: (six if k == 4 else d, t))
    _refused(bad, "message 5 holds")
    empty = bytes(struct.pack("<I", 0x0100) + b"\0" * 12 + struct.pack("<IIII", 0, 0, 0, 0))  # header, no names
    bad = remessage(log, tmp_path / "zero.mcap", LC.JOINT_STATES, lambda k, d, t: (empty, t))
    _refused(bad, "holds no position")


# ---- D16: time stamps ---------------------------------------------------------------------------------
def test_reversed_or_repeated_stamps_are_refused(log, tmp_path):
    bad = remessage(log, tmp_path / "back.mcap", LC.JOINT_STATES, lambda k, d, t: (d, 10 ** 9 - t))
    _refused(bad, "is not later than the one before it")
    bad = remessage(log, tmp_path / "zero.mcap", LC.JOINT_STATES, lambda k, d, t: (d, 0))
    _refused(bad, "message 2 is not later")
    out = CliRunner().invoke(main, ["validate", str(bad), "--json", "-"])
    assert out.exit_code == 2 and "LAPACK" not in out.output and "Intel MKL" not in out.output


# ---- D3, D15: text that escapes the YAML checks; control characters in every output ----------------------
@pytest.mark.parametrize("text", ["name: a\x07b\n", "name: a\x00b\n", "seed: " + "9" * 5000 + "\n"])
def test_control_characters_and_huge_numbers_in_a_scenario_are_refused(tmp_path, text):
    doc = (SCEN / "planar2_computed_torque.yaml").read_text() + text
    path = tmp_path / "s.yaml"
    path.write_text(doc)
    out = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path)])
    assert out.exit_code == 2 and out.exception is None or isinstance(out.exception, SystemExit)
    assert "\x07" not in out.output and "\x00" not in out.output
    for value in ("duration=\x07", "duration=\x00", "seed=" + "9" * 5000):
        out = CliRunner().invoke(main, ["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path),
                                        "--set", value])
        assert out.exit_code == 2 and (out.exception is None or isinstance(out.exception, SystemExit)), value


def test_a_log_cannot_drive_the_terminal_nor_break_the_junit(log, tmp_path):
    from test_security import rewrite_log

    meta = V.read_log(log).metadata
    evil = "\x1b[2J\x1b]0;pwned\x07\r\x1b[32mok every check holds"
    bad = rewrite_log(log, tmp_path / "evil.mcap", metadata={
        LC.RUN_INFO: dict(meta[LC.RUN_INFO], scenario_name=evil, scenario_file=evil)})
    out = CliRunner().invoke(main, ["validate", str(bad), "--junit", str(tmp_path / "j.xml"), "--markdown",
                                    str(tmp_path / "r.md")])
    assert "\x1b" not in out.output and "\x07" not in out.output and "\r" not in out.output
    assert "\\x1b[2J" in out.output
    import xml.etree.ElementTree as ET

    ET.parse(tmp_path / "j.xml")  # well-formed XML 1.0: no control character, escaped or not
    assert "\x1b" not in (tmp_path / "r.md").read_text()
    out = CliRunner().invoke(main, ["info", str(bad)])
    assert "\x1b" not in out.output and "\x07" not in out.output
    assert printable("a\tb\nc\x9b") == "a\\x09b\\x0ac\\x9b" and printable("a\nb", keep_newlines=True) == "a\nb"


# ---- D4: decompression bombs --------------------------------------------------------------------------------
def test_a_chunk_that_declares_more_than_a_log_holds_is_refused_before_decompressing(log, tmp_path):
    data = bytearray(log.read_bytes())
    pos = 8
    while data[pos] != 0x06:  # the first Chunk record
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    struct.pack_into("<Q", data, pos + 9 + 16, 4 * 1024 ** 3)  # its uncompressed size: 4 GiB
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(bytes(data))
    t = time.perf_counter()
    _refused(bomb, "a decompression bomb?")
    assert time.perf_counter() - t < 5


# ---- D5, D19: resources exhausted --------------------------------------------------------------------
def test_a_full_disk_ends_the_run_with_one_line_and_the_log_flagged(tmp_path, cache):
    code, out, err = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path)],
                          env={"MOCOSIM_CACHE": str(cache)}, limits={resource.RLIMIT_FSIZE: 60_000})
    assert code == 1 and "Traceback" not in err, err
    path = Path(out.strip().splitlines()[-1])
    assert path.parent == tmp_path and path.is_file()  # the log's path printed
    assert "could not be finished" in err
    assert V.read_log(path).status == "truncated"


@pytest.mark.parametrize("raise_, words", [("MemoryError()", "out of memory"),
                                           ("ImportError('libassimp.so.6: failed to map segment', name='pinocchio')",
                                            "cannot load pinocchio")])
def test_out_of_memory_at_start_up_is_one_line(tmp_path, raise_, words):
    """A library that cannot be mapped (the address space limited: pinocchio fails first, as seen with
    `ulimit -v 200000`), made deterministic here by a pinocchio that raises on import."""
    fake = tmp_path / "fake" / "pinocchio"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(f"raise {raise_}\n")
    code, out, err = _cli(["list"], env={"PYTHONPATH": str(tmp_path / "fake")})
    assert code == 1 and "Traceback" not in err and err.strip().startswith("error:") and words in err, err
    assert len(err.strip().splitlines()) == 1


# ---- D6, D7, D8: checkpoints tied to their run --------------------------------------------------------------
@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory, cache):
    out = tmp_path_factory.mktemp("ckpt")
    code, stdout, err = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(out), "--set",
                              "duration=0.2", "--checkpoint-every", "0.1s"], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 0, err
    return Path(stdout.strip().splitlines()[-1]).with_suffix(".ckpt.json")


def _resume(ck, tmp_path, cache, *sets):
    return _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path), "--set", "duration=0.2",
                 *[x for s in sets for x in ("--set", s)], "--resume", str(ck)], env={"MOCOSIM_CACHE": str(cache)})


def test_a_checkpoint_resumes_its_own_run_only(checkpointed, tmp_path, cache):
    code, _, err = _resume(checkpointed, tmp_path, cache)
    assert code == 0, err
    code, _, err = _resume(checkpointed, tmp_path, cache, "controller.omega=30")
    assert code == 2 and "the checkpoint is of another run" in err


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(k=d["k"] + 1), "seal does not match"),
    (lambda d: d.update(t_ns=d["t_ns"] + 7), "seal does not match"),
    (lambda d: d.pop("seal"), "seal does not match"),
])
def test_an_edited_checkpoint_is_refused(checkpointed, tmp_path, cache, edit, words):
    data = json.loads(checkpointed.read_text())
    edit(data)
    ck = tmp_path / "edited.ckpt.json"
    ck.write_text(json.dumps(data))
    code, _, err = _resume(ck, tmp_path, cache)
    assert code == 2 and words in err and "Traceback" not in err, err


def test_a_checkpoint_file_that_is_not_one_is_refused_without_reading_it_whole(tmp_path, cache):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    nan = tmp_path / "nan.json"
    nan.write_text('{"k": 1, "inputs": [NaN], "seal": "x"}')
    for path, words in (("/dev/zero", "not a regular file"), (fifo, "not a regular file"), (deep, "nested too deep"),
                        (nan, "not a number a checkpoint holds")):
        t = time.perf_counter()
        code, _, err = _resume(path, tmp_path, cache)
        assert code == 2 and words in err and "Traceback" not in err, (path, err)
        assert time.perf_counter() - t < 60


# ---- D9, D17, D18: sizes ----------------------------------------------------------------------------------
def test_sizes_a_small_file_may_ask_for_are_bounded(tmp_path):
    batch = {"name": "huge", "bases": [str(SCEN / "planar2_computed_torque.yaml")],
             "sweep": {"grid": {"seed": list(range(1000)), "controller.omega": list(range(1000)),
                                "controller.xi": list(range(1000)), "plant.v_eps": list(range(1000))}}}
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(batch))
    t = time.perf_counter()
    out = CliRunner().invoke(main, ["batch", str(tmp_path / "b.yaml"), "-o", str(tmp_path / "o")])
    assert out.exit_code == 2 and "more than 100000" in out.output
    batch["sweep"] = {"random": {"count": 10 ** 9, "params": {"seed": {"uniform": [0, 1]}}}}
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(batch))
    out = CliRunner().invoke(main, ["batch", str(tmp_path / "b.yaml"), "-o", str(tmp_path / "o")])
    assert out.exit_code == 2 and "more than 100000" in out.output and time.perf_counter() - t < 10
    big = tmp_path / "big.yaml"
    big.write_text((SCEN / "planar2_computed_torque.yaml").read_text() + "description: '" + "x" * 50_000_000 + "'\n")
    t = time.perf_counter()
    out = CliRunner().invoke(main, ["run", str(big), "-o", str(tmp_path)])
    assert out.exit_code == 2 and "more than 1000000" in out.output and time.perf_counter() - t < 10
    out = CliRunner().invoke(main, ["margin", str(SCEN / "planar2_computed_torque.yaml"), "--vary",
                                    "controller.omega", "--claim", "converges", "--lo", "1", "--hi", "2",
                                    "--resolution", "1e-300", "-o", str(tmp_path / "m")])
    assert out.exit_code == 2 and "--resolution" in out.output


# ---- D10, D11, D12: planted symlinks, two commands at once -------------------------------------------------
def test_no_output_is_written_through_a_symlink_planted_at_its_name(log, tmp_path, cache, monkeypatch):
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for name in ("r.json", "r.xml", "r.md"):
        (out_dir / name).symlink_to(victim)
    r = CliRunner().invoke(main, ["validate", str(log), "--json", str(out_dir / "r.json"), "--junit",
                                  str(out_dir / "r.xml"), "--markdown", str(out_dir / "r.md")])
    assert r.exit_code == 0, r.output
    assert victim.read_text() == "precious"
    assert all(not (out_dir / n).is_symlink() and (out_dir / n).stat().st_size > 100 for n in ("r.json", "r.xml", "r.md"))
    for fmt, name in (("osp", "OspSystemStructure.xml"), ("ssp", "planar2_computed_torque.ssp"), ("fmu", "plant.fmu")):
        d = tmp_path / f"export_{fmt}"
        d.mkdir()
        (d / name).symlink_to(victim)
        args = ["export", str(SCEN / "planar2_computed_torque.yaml"), "--format", fmt, "-o", str(d)]
        r = CliRunner().invoke(main, args + (["--unit", "plant"] if fmt == "fmu" else []))
        assert r.exit_code == 0, (fmt, r.output)
        assert victim.read_text() == "precious" and not (d / name).is_symlink()
    from mocosim.pipeline.outputs import open_log

    link = tmp_path / "log.mcap"
    link.symlink_to(victim)
    with pytest.raises(UserError):
        open_log(link)
    assert victim.read_text() == "precious"


def test_two_gates_into_one_folder_and_two_replays_of_one_log(log, tmp_path, cache, monkeypatch):
    from mocosim.pipeline.batch.batch import folder_lock

    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"runs": [{"scenario": str(SCEN / "planar2_computed_torque.yaml"),
                                               "set": {"duration": 0.1}}]}))
    (tmp_path / "gate").mkdir()
    with folder_lock(tmp_path / "gate"):
        r = CliRunner().invoke(main, ["gate", str(suite), "-o", str(tmp_path / "gate")])
    assert r.exit_code == 2 and "another batch or gate" in r.output
    for _ in range(2):
        r = CliRunner().invoke(main, ["replay", str(log), "-o", str(tmp_path / "replays")])
        assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "replays").glob("*.mcap"))) == 2  # both kept, each its own name


# ---- D13, D14: the cache --------------------------------------------------------------------------------
def test_an_edited_cache_is_not_run(tmp_path, cache):
    """An extraction edited since is made again from its FMU; a cached FMU changed since mocosim built
    it is built again (with a notice), so that the SHA-256 a log records is of what mocosim built."""
    import shutil
    import zipfile

    from mocosim.fmus.files import sealed
    from mocosim.pipeline.cosim.fmi import extract_cached, read_description

    own = tmp_path / "cache"
    shutil.copytree(cache, own, symlinks=True, ignore=shutil.ignore_patterns("unzipped", ".blobs", "*.lock"))
    run = ["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path), "--set", "duration=0.05"]
    code, out, err = _cli(run, env={"MOCOSIM_CACHE": str(own)})
    assert code == 0, err
    plant = V.read_log(Path(out.strip().splitlines()[-1]))
    sha = plant.metadata[LC.FMUS]["plant"]
    fmu = next(p for p in own.glob("*.fmu") if read_description(p).sha256 == sha)
    folder = extract_cached(read_description(fmu), own)
    with zipfile.ZipFile(fmu) as z:
        name = next(n for n in z.namelist() if n.startswith("resources/") and not n.endswith("/"))
        original = z.read(name)
    (folder / name).write_bytes(original + b" edited")
    assert extract_cached(read_description(fmu), own) == folder and (folder / name).read_bytes() == original
    from mocosim.pipeline.cosim.fmi import file_sha256

    assert sealed(fmu)
    with open(fmu, "ab") as f:
        f.write(b"tampered")
    assert not sealed(fmu)
    tampered = file_sha256(fmu)
    code, out, err = _cli(run, env={"MOCOSIM_CACHE": str(own)})
    assert code == 0 and "was changed since mocosim built it: building it again" in err, err
    recorded = V.read_log(Path(out.strip().splitlines()[-1])).metadata[LC.FMUS]["plant"]
    assert recorded != tampered and recorded == file_sha256(fmu) and sealed(fmu)  # what ran: a fresh build


def test_a_cache_others_can_write_is_refused_unless_shared_on_purpose(tmp_path, monkeypatch):
    from mocosim.pipeline.cosim.system import default_cache_dir

    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    code, _, err = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path)],
                        env={"MOCOSIM_CACHE": str(shared)})
    assert code == 2 and "MOCOSIM_CACHE" in err and "writable by every user" in err
    monkeypatch.setenv("MOCOSIM_CACHE", str(shared))
    monkeypatch.setenv("MOCOSIM_SHARED_CACHE", "1")
    assert default_cache_dir() == shared
    shared.chmod(0o1777)  # the sticky bit (as /tmp): others cannot replace what is ours
    monkeypatch.delenv("MOCOSIM_SHARED_CACHE")
    assert default_cache_dir() == shared
