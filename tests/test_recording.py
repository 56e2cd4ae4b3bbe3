"""The MCAP log: every channel, metadata and attachments read back; truncation; rerun readers."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mocosim.controllers.model import RobotModel
from mocosim.pipeline.inspect_log import compare_logs, describe, replay
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.log.urdf_tf import TfTree

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def pd_log(tmp_path_factory, cache):
    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.3", "record=[plant.E, plant.U]"])
    path, res = run_scenario(sc, tmp_path_factory.mktemp("rec"), cache_dir=cache)
    assert res.completed
    return sc, path


def test_every_channel_decodes_with_an_independent_decoder(pd_log):
    sc, path = pd_log
    ours = read_log(path)
    decoded = {}
    with open(path, "rb") as f:
        for _schema, channel, msg, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((msg.log_time, ros))
    expected = {"/joint_states", "/reference", "/controller/tau", "/controller/error", "/controller/V",
                "/trajectory/ddq_d", "/robot_description", "/tf_static", "/tf"}
    assert expected <= set(decoded)
    names = RobotModel(sc.spec).joint_names
    steps = 301
    for topic in ("/joint_states", "/reference", "/controller/tau", "/controller/error", "/controller/V"):
        assert len(decoded[topic]) == steps
        assert [t for t, _ in decoded[topic]] == list(range(0, 300_000_001, 1_000_000))  # log_time = sim time
    js = decoded["/joint_states"]
    assert list(js[0][1].name) == names
    assert np.array_equal(np.array([m.position for _, m in js]), ours.signal("/joint_states").fields["position"])
    assert np.array_equal(np.array([m.effort for _, m in js]), ours.signal("/joint_states").fields["effort"])
    assert js[5][1].header.stamp.nanosec == 5_000_000
    assert decoded["/controller/tau"][0][1].position == [] and len(decoded["/controller/tau"][0][1].effort) == 7
    V = np.array([m.data[0] for _, m in decoded["/controller/V"]])
    assert np.allclose(V, ours.signal("/controller/V").fields["data"][:, 0])
    assert len(decoded["/plant/E"]) == steps  # asked for by `record:`
    tf = decoded["/tf"][3][1]
    assert [x.child_frame_id for x in tf.transforms][:2] == ["panda_link1", "panda_link2"]
    assert tf.transforms[0].header.stamp.nanosec == 30_000_000
    assert decoded["/robot_description"][0][1].data == sc.spec["urdf"]
    assert len(decoded["/tf"]) == 31  # every 10th step at 1 kHz: 100 Hz


def test_tf_composes_to_the_pinocchio_end_effector_pose(pd_log):
    sc, path = pd_log
    model = RobotModel(sc.spec)
    q = read_log(path).signal("/joint_states").fields["position"][100]
    tree = TfTree(sc.spec["urdf"], model.joint_names)
    assert np.allclose(tree.world_pose(model.ee_frame, q), model.ee_pose(q), atol=1e-12)
    # the recorder's vectorised transforms equal the tree's, joint by joint
    from mocosim.pipeline.log.urdf_tf import MovingFrames, quaternion_xyzw
    p, quat = MovingFrames(tree)(q)
    for k, (_parent, _child, T) in enumerate(tree.moving_transforms(q)):
        assert np.allclose(p[k], T[:3, 3], atol=1e-12)
        qq = quaternion_xyzw(T[:3, :3])
        assert np.allclose(quat[k], qq, atol=1e-12) or np.allclose(quat[k], -qq, atol=1e-12)


def test_metadata_and_attachments_make_the_log_self_contained(pd_log):
    sc, path = pd_log
    log = read_log(path)
    assert log.complete and not log.truncated
    assert {"mocosim", "versions", "fmus", "run"} <= set(log.metadata)
    assert log.metadata["mocosim"]["law"] == "pd_gravity" and log.metadata["mocosim"]["seed"] == "0"
    assert log.metadata["versions"]["pin"] and log.metadata["versions"]["fmpy"]
    assert set(log.metadata["fmus"]) == {"plant", "trajectory", "controller"}
    assert all(len(h) == 64 for h in log.metadata["fmus"].values())
    assert log.run["status"] == "completed" and log.run["steps"] == "300"
    assert yaml.safe_load(log.attachments["scenario.yaml"]) == sc.doc
    params = json.loads(log.attachments["resolved_parameters.json"])
    assert params["controller"]["Kp"] == sc.resolved["controller"]["Kp"].tolist()
    plant = RobotModel(log.model_spec("plant"))
    assert np.array_equal(plant.chi(), RobotModel(sc.spec).chi())
    assert "robot.urdf" in log.attachments


def test_replay_is_bit_identical(pd_log, tmp_path, cache):
    _, path = pd_log
    new, diffs = replay(path, tmp_path, cache_dir=cache)
    assert diffs == []
    # and the comparison is able to see a difference
    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.3", "controller.Kp=601"])
    other, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    assert compare_logs(read_log(path), read_log(other))


def test_a_killed_writer_leaves_a_readable_truncated_log(tmp_path):
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(ROOT / "scenarios/panda_pd_gravity.yaml"),
                             "-o", str(tmp_path), "--set", "duration=60"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    logs = []
    while time.time() < deadline:
        logs = list(tmp_path.glob("*.mcap"))
        if logs and logs[0].stat().st_size > 300_000:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert logs, proc.stderr.read().decode()
    log = read_log(logs[0])
    assert log.truncated and not log.complete and log.status == "truncated"
    js = log.signal("/joint_states")
    assert len(js.t_ns) > 100 and np.array_equal(js.t_ns, np.arange(len(js.t_ns)) * 1_000_000)
    assert "scenario.yaml" in log.attachments  # written at the start, so it survives
    assert "TRUNCATED" in describe(log)


def test_rerun_reads_our_logs_and_our_recordings(pd_log, tmp_path):
    from mocosim.pipeline.view import mcap_to_rrd, rrd_entities, view

    _, path = pd_log
    log = read_log(path)
    rrd = tmp_path / "run.rrd"
    view(log, {"V": (np.array([0.0, 0.1]), np.array([1.0, 0.5]))}, save=rrd)
    ents = rrd_entities(rrd)
    assert "/joint_states/position/panda_joint1" in ents
    assert "/transforms/panda_joint7" in ents
    assert "/derived/V" in ents
    assert any(e.startswith("/panda/visual_geometries/") for e in ents)  # meshes resolved
    converted = tmp_path / "converted.rrd"
    mcap_to_rrd(path, converted)
    ents = rrd_entities(converted)
    assert {"/joint_states", "/tf", "/tf_static", "/robot_description"} <= ents


def test_view_without_a_display_or_a_viewer_says_what_to_do(pd_log, monkeypatch):
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    _, path = pd_log
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = CliRunner().invoke(main, ["view", str(path)])  # the user's setting: exit 2, "error: ..."
    assert r.exit_code == 2 and r.output.startswith("error: view: no display") and "--save" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(main, ["view", str(path), "--no-spawn"])  # nothing listens on 9876 here
    assert r.exit_code == 2 and "error: view: no rerun viewer is listening" in r.output


@pytest.mark.parametrize("sets", [
    [],                                   # one rate: instants encoded a chunk at a time
    ["controller.period=2ms"],            # two rates: a message per channel read at the instant
    ["trajectory.period=2ms"],            # a slow channel before fast ones
    ["log_compression=none"],
    ["duration=1.3", "tf_rate=300"],      # stamps past a whole second; /tf every third instant
    ["tf_rate=1"],                        # /tf at t = 0 only: the later chunks hold none
])
def test_every_recorded_value_is_what_the_master_computed(tmp_path, cache, sets):
    """Decoded independently (mcap + mcap-ros2), in file order and in index order: every
    message of every channel carries the outputs the master read at its instant, bit for bit,
    and /tf the transforms of the recorded q, across many chunks."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from test_master import Trace
    from mocosim.pipeline.log.urdf_tf import quaternion_xyzw

    sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", ["duration=0.7"] + sets)
    duration_ns, tf_rate = sc.typed.duration, sc.typed.tf_rate
    trace = Trace()
    path, res = run_scenario(sc, tmp_path, cache_dir=cache, observers=(trace,))
    assert res.completed
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        in_file = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        by_index = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
        f.seek(0)
        summary = make_reader(f).get_summary()
        f.seek(0)
        decoded = {}
        for _, c, m, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(c.topic, []).append((m.log_time, ros))
    assert len(summary.chunk_indexes) >= 4
    assert {c.compression for c in summary.chunk_indexes} == {sc.typed.log_compression.replace("none", "")}
    _check_message_indexes(path)
    assert sorted(in_file, key=lambda x: x[1]) == sorted(by_index, key=lambda x: x[1])
    assert [t for _, t, _ in in_file] == sorted(t for _, t, _ in in_file)  # written in time order

    def values(unit, var, n=7):
        cols = [trace.series(unit, f"{var}[{i + 1}]") for i in range(n)]
        return cols[0][0], np.column_stack([c[1] for c in cols])

    fields = {"/joint_states": [("plant", "q", "position"), ("plant", "dq", "velocity"),
                                ("plant", "tau_applied", "effort")],
              "/reference": [("trajectory", "q_d", "position"), ("trajectory", "dq_d", "velocity")],
              "/controller/tau": [("controller", "tau", "effort")],
              "/controller/error": [("controller", "e", "position"), ("controller", "de", "velocity")]}
    for topic, parts in fields.items():
        msgs = decoded[topic]
        for unit, var, field_name in parts:
            t, v = values(unit, var)
            assert [m[0] for m in msgs] == t.tolist(), topic
            assert np.array_equal(np.array([getattr(m, field_name) for _, m in msgs]), v), (topic, var)
        assert all(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t for t, m in msgs)
    for topic in ("/reference", "/controller/error"):  # fields no output feeds are empty, not filled
        assert all(len(m.effort) == 0 for _, m in decoded[topic])
    t_w, w = values("controller", "w")
    assert np.array_equal(np.array([m.data for _, m in decoded["/controller/w"]]), w)
    t_q, q = values("plant", "q")
    tree = TfTree(sc.spec["urdf"], RobotModel(sc.spec).joint_names)
    tf = decoded["/tf"]
    every = max(1, round(1e9 / tf_rate / 1e6))  # instants of 1 ms between two /tf (10 at 100 Hz, 3 at 300 Hz)
    assert [t for t, _ in tf] == list(range(0, duration_ns + 1, every * 1_000_000))
    for t, m in tf + decoded["/joint_states"]:  # the header stamp of every message is its instant
        stamps = [x.header.stamp for x in m.transforms] if hasattr(m, "transforms") else [m.header.stamp]
        assert all((st.sec, st.nanosec) == (t // 10**9, t % 10**9) for st in stamps)
    for t, m in tf:
        qk = q[t_q.tolist().index(t)]
        for x, (parent, child, T) in zip(m.transforms, tree.moving_transforms(qk)):
            assert (x.header.frame_id, x.child_frame_id) == (parent, child)
            assert x.header.stamp.nanosec == t % 10**9
            p = x.transform.translation
            assert np.allclose([p.x, p.y, p.z], T[:3, 3], atol=1e-12)
            r = x.transform.rotation
            qq = quaternion_xyzw(T[:3, :3])
            assert np.allclose([r.x, r.y, r.z, r.w], qq, atol=1e-12) or np.allclose([r.x, r.y, r.z, r.w], -qq, atol=1e-12)


def _check_message_indexes(path):
    """Every MessageIndex entry points at a Message record of its channel and log time, every
    message is indexed once, and the chunk's time range and CRC are right (readers that seek
    by the index depend on this; the mcap package's readers above do not use the offsets)."""
    import struct
    import zlib

    import zstandard
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    chunk, seen, total, messages = None, 0, 0, {}
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                if chunk is not None:
                    assert seen == len(messages)
                if record.compression == "zstd":  # zstd verifies the frame's content checksum
                    chunk = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
                else:
                    chunk = record.data
                assert len(chunk) == record.uncompressed_size
                assert record.uncompressed_crc == (0 if record.compression else zlib.crc32(chunk))
                messages, at = {}, 0
                while at < len(chunk):  # walk the chunk's records
                    op, length = struct.unpack_from("<BQ", chunk, at)
                    if op == 0x05:
                        cid, sequence, log_time, publish_time = struct.unpack_from("<HIQQ", chunk, at + 9)
                        messages[at] = (cid, log_time)
                        assert sequence == 0 and publish_time == log_time  # (no sequence numbers: 0)
                    at += 9 + length
                assert at == len(chunk)
                logged = [lt for _, lt in messages.values()] or [0]  # the chunk's time range is its messages'
                assert (record.message_start_time, record.message_end_time) == (min(logged), max(logged))
                seen = 0
                total += len(messages)
            elif isinstance(record, MessageIndex):
                for log_time, offset in record.records:
                    assert messages[offset] == (record.channel_id, log_time)
                    seen += 1
    assert chunk is not None and seen == len(messages) and total > 0
    with open(path, "rb") as f:  # the summary's statistics count what the file holds
        from mcap.reader import make_reader as _reader

        summary = _reader(f).get_summary()
        stats = summary.statistics
        f.seek(0)
        counts, times = {}, []
        for _, c, m in _reader(f, validate_crcs=True).iter_messages(log_time_order=False):  # CRCs verified
            counts[c.id] = counts.get(c.id, 0) + 1
            times.append(m.log_time)
    assert stats.message_count == total == len(times)
    assert dict(stats.channel_message_counts) == {cid: counts.get(cid, 0) for cid in summary.channels}
    assert (stats.message_start_time, stats.message_end_time) == (min(times), max(times))


def test_a_corrupt_chunk_is_detected_and_what_precedes_it_kept(tmp_path, cache):
    """Chunks carry zstd's content checksum (their CRC-32 is 0): a flipped byte is caught."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.6"])
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    whole = read_log(path)
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) >= 3 and all(c.uncompressed_crc == 0 and c.compression == "zstd" for c in chunks)
    at = data.find(bytes(chunks[2].data[100:140]))  # inside the third chunk's compressed bytes
    data[at + 20] ^= 0x40
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    log = read_log(bad)
    assert log.truncated and not log.complete
    n = len(log.signal("/joint_states").t_ns)
    assert 0 < n < len(whole.signal("/joint_states").t_ns)
    assert np.array_equal(log.signal("/joint_states").fields["position"], whole.signal("/joint_states").fields["position"][:n])


def test_moving_frames_equal_the_tree_for_revolute_and_prismatic_joints():
    from mocosim.pipeline.log.urdf_tf import MovingFrames, quaternion_xyzw

    urdf = """<robot name="rp">
      <link name="base"/><link name="a"/><link name="b"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.5 1.1"/><axis xyz="0 0.6 0.8"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="0.4 0 -0.1" rpy="-0.7 0.2 0.4"/><axis xyz="1 1 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"""
    tree = TfTree(urdf, ["j1", "j2"])
    Q = np.random.default_rng(3).uniform(-2, 2, (5, 2))
    P, QUAT = MovingFrames(tree).many(Q)
    for m, q in enumerate(Q):
        for k, (_, _, T) in enumerate(tree.moving_transforms(q)):
            assert np.allclose(P[m, k], T[:3, 3], atol=1e-12)
            qq = quaternion_xyzw(T[:3, :3])
            assert np.allclose(QUAT[m, k], qq, atol=1e-12) or np.allclose(QUAT[m, k], -qq, atol=1e-12)
    assert abs(P[0, 1] - P[1, 1]).max() > 1e-3  # the prismatic joint moves its child
    # the document is read once per process: the joints are shared, so they cannot be changed
    from mocosim.pipeline.log.urdf_tf import parse_joints

    again = TfTree(urdf, ["j1", "j2"])
    assert [j for j, _ in again.moving] == [j for j, _ in tree.moving] and parse_joints(urdf)[0] is tree.joints[0]
    with pytest.raises(ValueError):
        tree.joints[0].origin[0, 3] = 1.0
    with pytest.raises(ValueError):
        tree.joints[1].axis[0] = 0.0


def test_a_log_holds_exactly_what_the_log_contract_names(tmp_path, cache):
    """Every channel, metadata record and attachment of a log is one the contract
    (pipeline/log/log_contract.py) names: the readers find what the recorder wrote."""
    import re

    from mocosim.pipeline.log import log_contract as LC

    sc = Scenario.load(ROOT / "scenarios/planar2_adaptive_computed_torque.yaml", ["duration=0.02"])
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    log = read_log(path)
    fixed = {LC.JOINT_STATES, LC.REFERENCE, LC.CONTROLLER_TAU, LC.CONTROLLER_ERROR, *LC.STRING_TOPICS}
    units = {u.name for u in sc.to_system(cache).units}
    for topic in log.counts:
        m = re.fullmatch(r"/(\w+)/(\w+)", topic)
        assert topic in fixed or (m and m.group(1) in units and topic == LC.unit_topic(*m.groups())), topic
    assert {LC.JOINT_STATES, LC.REFERENCE, LC.unit_topic("controller", "chi_hat"), LC.TF}.issubset(log.counts)
    assert set(log.metadata) == {LC.RUN_INFO, LC.VERSIONS, LC.FMUS, LC.BACKENDS, LC.RUN_END}
    # backend: auto: every unit has its native twin here
    assert log.metadata[LC.BACKENDS] == {"plant": "native", "trajectory": "native", "controller": "native"}
    assert log.metadata[LC.RUN_INFO]["format"] == LC.FORMAT
    assert set(log.attachments) == {LC.SCENARIO, LC.PARAMETERS, LC.URDF, LC.model_attachment("plant"),
                                    LC.model_attachment("controller")}
    for record, keys in LC.NUMERIC.items():
        assert set(keys) <= set(log.metadata[record]) | {"resumed_from_ns"}


@pytest.mark.parametrize("scenario", ["panda_pd_gravity.yaml", "panda_task_computed_torque.yaml",
                                      "planar2_adaptive_slotine_li.yaml"])
def test_every_view_of_the_blueprint_shows_entities_the_recording_has(tmp_path, cache, scenario):
    """Read back with rerun's own reader: each pattern of each time-series view matches at least
    one entity of the .rrd (no view asks for a path nobody logs)."""
    from mocosim.pipeline.validation.validate import validate_log
    from mocosim.pipeline.view import rrd_entities, series_views, view

    sc = Scenario.load(ROOT / "scenarios" / scenario, ["duration=0.2"])
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    log = read_log(path)
    report = validate_log(path)
    view(log, report.derived, save=tmp_path / "r.rrd", results=report.results)
    entities = rrd_entities(tmp_path / "r.rrd")
    views = series_views(log, report.derived, report.results)
    assert views
    for title, patterns in views:
        for pat in patterns:
            prefix = pat.removesuffix("/**")
            assert any(e == prefix or e.startswith(prefix + "/") for e in entities), (title, pat)


def test_info_prints_what_rerun_needs_to_find_the_meshes(tmp_path, cache):
    """`rerun mcap convert LOG` alone cannot resolve the URDF's package:// meshes; with the
    ROS_PACKAGE_PATH that `mocosim info` prints, it resolves every one of them."""
    import os
    import re
    import subprocess

    from mocosim.pipeline.inspect_log import describe

    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.02"])
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    line = next(x for x in describe(read_log(path)).splitlines() if x.startswith("meshes:"))
    m = re.fullmatch(r"meshes:\s+ROS_PACKAGE_PATH=(\S+) rerun (\S+)", line)
    assert m and m.group(2) == str(path)
    exe = Path(sys.executable).with_name("rerun")
    runs = {}
    for name, extra in (("bare", {}), ("set", {"ROS_PACKAGE_PATH": m.group(1)})):
        env = {k: v for k, v in os.environ.items() if k != "ROS_PACKAGE_PATH"} | extra
        out = subprocess.run([str(exe), "mcap", "convert", str(path), "-o", str(tmp_path / f"{name}.rrd")],
                             capture_output=True, text=True, env=env, timeout=300)
        assert out.returncode == 0, out.stderr
        runs[name] = out.stdout + out.stderr
    assert "Could not resolve" in runs["bare"] and "Could not resolve" not in runs["set"]
    assert (tmp_path / "set.rrd").stat().st_size > 5 * (tmp_path / "bare.rrd").stat().st_size  # the meshes


def test_a_log_without_a_robot_records_every_instant_and_no_tf(tmp_path, cache):
    """A generic scenario without `robot:` has no /tf: every channel holds one message per instant
    of its unit (the controller's every 2 ms), values as the master read them, stamps as instants,
    decoded by the mcap package's reader."""
    import sys

    import yaml

    sys.path.insert(0, str(Path(__file__).parent))
    from test_master import Trace
    from mocosim.pipeline.scenario.load import load_document

    doc = load_document(ROOT / "scenarios/generic_panda_pd.yaml", {"duration": 0.25})
    doc.pop("robot")
    (tmp_path / "g.yaml").write_text(yaml.safe_dump(doc))
    sc = Scenario.load(tmp_path / "g.yaml")
    trace = Trace()
    path, res = run_scenario(sc, tmp_path / "out", cache_dir=cache, observers=(trace,))
    assert res.completed
    times = {}
    with open(path, "rb") as f:
        for _, c, m, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            times.setdefault(c.topic, []).append((m.log_time, ros))
    assert "/tf" not in times and "/tf_static" not in times and times
    ctrl = [t for t, _ in times["/ctrl/V"]]
    assert ctrl == list(range(0, 250_000_001, 2_000_000))
    t, v = trace.series("ctrl", "V")
    assert [list(m.data) for _, m in times["/ctrl/V"]] == [[x] for x in v.tolist()] and t.tolist() == ctrl
    assert set(times) == {"/joint_states", "/ctrl/tau", "/ctrl/V"}  # the plant's q, dq as joint states
    plant = [t for t, _ in times["/joint_states"]]
    assert plant == list(range(0, 250_000_001, 1_000_000))
    assert all((m.header.stamp.sec, m.header.stamp.nanosec) == (0, t) for t, m in times["/joint_states"])


def test_a_block_whose_first_channel_has_no_message_indexes_the_others(tmp_path):
    """McapWriter.add_block with a channel that has no record in the block, listed first: the
    other channels' records are indexed all the same (every index entry points at its record, the
    statistics count them), as read back by the mcap package."""
    from mcap.reader import make_reader

    from mocosim.pipeline.log.mcap_writer import McapWriter

    path = tmp_path / "b.mcap"
    with open(path, "wb") as f:
        w = McapWriter(f)
        sid = w.register_schema("s", "jsonschema", b"{}")
        a, b = w.register_channel("/a", "json", sid), w.register_channel("/b", "json", sid)

        def block(times):
            recs = [w.record(b, t, b'{"t": %d}' % t) for t in times]
            offsets = np.cumsum([0] + [len(r) for r in recs[:-1]]).astype(np.uint64)
            w.add_block(b"".join(recs), [(a, np.zeros(0, np.uint64), np.zeros(0, np.uint64)),
                                         (b, np.array(times, np.uint64), offsets)])
        block([5, 6, 7])  # then, in the same chunk: another block, a single record, two more blocks
        block([8, 9])
        w.add_record(a, 10, w.record(a, 10, b'{"a": 10}'))
        block([11])
        block([12, 13])
        w.finish()
    with open(path, "rb") as f:
        got = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=True)]
    assert got == [("/b", t, b'{"t": %d}' % t) for t in (5, 6, 7, 8, 9)] + [("/a", 10, b'{"a": 10}')] + [
        ("/b", t, b'{"t": %d}' % t) for t in (11, 12, 13)]
    _check_message_indexes(path)


def _records(data: bytes, start: int, end: int):
    """(offset, opcode, body) of the MCAP records in data[start:end] (opcode, uint64 length, body)."""
    import struct

    at, out = start, []
    while at < end:
        op, n = struct.unpack_from("<BQ", data, at)
        out.append((at, op, data[at + 9:at + 9 + n]))
        at += 9 + n
    assert at == end
    return out


def test_the_files_indexes_and_checksums_are_what_the_spec_says(pd_log):
    """Against the MCAP specification, on a real log: every CRC (data section, chunks, summary,
    attachments) verified by the mcap reader; the header's profile and library; each chunk index
    points at its Chunk record (length, sizes, compression, time range) and at the MessageIndex
    records that follow it (one per channel, their total length); each attachment and metadata
    index at its record; each summary offset at a group of records of its opcode, back to back."""
    import struct
    import zlib

    from mcap.reader import make_reader

    path = pd_log[1]
    data = Path(path).read_bytes()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        n_messages = sum(1 for _ in reader.iter_messages())
        attachments = list(reader.iter_attachments())
        metadata = list(reader.iter_metadata())
    assert header.profile == "ros2" and header.library.startswith("mocosim")
    assert n_messages == summary.statistics.message_count > 0
    for ci in summary.chunk_indexes:
        (at, op, body), = _records(data, ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length)
        assert op == 0x06
        start, end, usize, crc = struct.unpack_from("<QQQI", body)
        assert (start, end, usize) == (ci.message_start_time, ci.message_end_time, ci.uncompressed_size)
        clen = struct.unpack_from("<I", body, 28)[0]
        assert body[32:32 + clen].decode() == ci.compression
        assert struct.unpack_from("<Q", body, 32 + clen)[0] == ci.compressed_size == len(body) - 40 - clen
        after = ci.chunk_start_offset + ci.chunk_length
        index = _records(data, after, after + ci.message_index_length)
        assert [op for _, op, _ in index] == [0x07] * len(index)
        assert {struct.unpack_from("<H", b)[0]: at for at, _, b in index} == ci.message_index_offsets
    assert len(summary.attachment_indexes) == len(attachments) > 0
    for ai, a in zip(summary.attachment_indexes, attachments):
        (at, op, body), = _records(data, ai.offset, ai.offset + ai.length)
        assert op == 0x09 and (ai.name, ai.media_type, ai.data_size) == (a.name, a.media_type, len(a.data))
        assert struct.unpack_from("<I", body, len(body) - 4)[0] == zlib.crc32(body[:-4])  # computed, not 0
    assert len(summary.metadata_indexes) == len(metadata) > 0
    for mi, m in zip(summary.metadata_indexes, metadata):
        (at, op, body), = _records(data, mi.offset, mi.offset + mi.length)
        assert op == 0x0C and mi.name == m.name
    footer_at = len(data) - 8 - 29
    (_, op, body), = _records(data, footer_at, len(data) - 8)
    assert op == 0x02
    summary_start, offsets_start, _ = struct.unpack("<QQI", body)
    groups = _records(data, offsets_start, footer_at)
    assert groups and all(op == 0x0E for _, op, _ in groups)
    covered = []
    for _, _, b in groups:
        group_op, start, length = struct.unpack("<BQQ", b)
        recs = _records(data, start, start + length)
        assert recs and all(op == group_op for _, op, _ in recs)
        covered.append((start, start + length))
    assert min(a for a, _ in covered) == summary_start and max(b for _, b in covered) == offsets_start


def test_the_writer_refuses_a_compression_it_does_not_have(tmp_path):
    from mocosim.pipeline.log.mcap_writer import COMPRESSIONS, McapWriter

    with open(tmp_path / "x.mcap", "wb") as f, pytest.raises(ValueError) as err:
        McapWriter(f, compression="lz4")
    assert str(err.value) == f"compression must be one of {COMPRESSIONS}, got 'lz4'"


def test_an_extra_vector_output_is_a_labelled_array_and_the_log_folder_is_made(tmp_path, cache):
    """`record: [plant.ddq]` (7 elements): a Float64MultiArray whose one dimension is labelled
    1,...,7 (size and stride 7) with the master's values; a scalar extra (plant.E) has no
    dimension; the log's folder is created with its parents."""
    from test_master import Trace

    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.02", "record=[plant.ddq, plant.E]"])
    trace = Trace()
    where = tmp_path / "a" / "b" / "run.mcap"
    path, res = run_scenario(sc, log_path=where, cache_dir=cache, observers=(trace,))
    assert res.completed and path == where
    decoded = {}
    with open(path, "rb") as f:
        for _, c, m, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(c.topic, []).append((m.log_time, ros))
    ddq = decoded["/plant/ddq"]
    dims = ddq[0][1].layout.dim
    assert len(dims) == 1 and (dims[0].label, dims[0].size, dims[0].stride) == (",".join(map(str, range(1, 8))), 7, 7)
    cols = [trace.series("plant", f"ddq[{i}]") for i in range(1, 8)]
    assert [t for t, _ in ddq] == cols[0][0].tolist()
    np.testing.assert_array_equal(np.array([list(m.data) for _, m in ddq]), np.column_stack([c[1] for c in cols]))
    assert all(len(m.layout.dim) == 0 for _, m in decoded["/plant/E"])


def test_the_run_record_is_what_the_master_reported(tmp_path, cache):
    """The log's `run` metadata record (read by the mcap package) holds the master's RunResult of a
    run that diverged: status, reason, the unit and variable, the instant and the steps; a run
    that completed names no unit or variable."""
    from mcap.reader import make_reader

    for sets, ended in ((["duration=0.2", "guards={plant.dq: 0.05}"], True), (["duration=0.02"], False)):
        sc = Scenario.load(ROOT / "scenarios/planar2_computed_torque.yaml", sets)
        path, res = run_scenario(sc, tmp_path / str(ended), cache_dir=cache)
        with open(path, "rb") as f:
            run = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}["run"]
        assert {k: run[k] for k in ("status", "reason", "t_end_ns", "steps", "unit", "variable")} == {
            "status": res.status, "reason": res.reason, "t_end_ns": str(res.t_end_ns), "steps": str(res.steps),
            "unit": res.unit or "", "variable": res.variable or ""}
        if ended:
            assert res.status == "ended_early" and res.unit == "plant" and res.variable.startswith("dq[")
            assert 0 < res.t_end_ns < 200_000_000 and "diverged" in res.reason
        else:
            assert res.status == "completed" and run["unit"] == run["variable"] == "" and run["steps"] == "20"


def _messages(path):
    """(header, {topic: [(log_time, decoded message)]}) by the mcap package's reader and decoder."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        out = {}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return header, out


def test_the_recorder_on_its_own_terms(tmp_path, cache):
    """McapRecorder driven directly by the master, on a system that starts at 1 ms: a ros2 log written by
    mocosim; /tf at every instant by default and, with tf_every = 3, at the instants 3 periods apart from
    the start; a 2-element array labelled; /joint_states named j1, j2 without joint names; the same
    recorder used for a second run of another rate structure writes what a fresh one writes; on_end
    before any start, or twice, does nothing."""
    import dataclasses

    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.log.recorder import McapRecorder
    from mocosim.pipeline.run import channel_plan

    sc = Scenario.load(ROOT / "scenarios/planar2_computed_torque.yaml", ["duration=0.012"])
    system = dataclasses.replace(sc.to_system(cache), start_ns=1_000_000)
    instants = [1_000_000 + k * 1_000_000 for k in range(13)]
    names = RobotModel(sc.spec).joint_names

    def record(path, system, **kw):
        channels, tf_source = channel_plan(sc)
        kw = {"joint_names": names, "urdf": sc.spec["urdf"], "tf_source": tf_source, **kw}
        rec = McapRecorder(path, channels=channels, **kw)
        assert Master(system, cache).run([rec]).completed
        return rec

    record(tmp_path / "every.mcap", system)
    record(tmp_path / "third.mcap", system, tf_every=3)
    header, every = _messages(tmp_path / "every.mcap")
    assert (header.profile, header.library) == ("ros2", "mocosim")
    assert [t for t, _ in every["/tf"]] == instants
    _, third = _messages(tmp_path / "third.mcap")
    assert [t for t, _ in third["/tf"]] == instants[::3]
    ddq = every["/trajectory/ddq_d"]  # an output no channel of the plan names: an array channel of its own
    assert [t for t, _ in ddq] == instants
    assert [d.label for d in ddq[0][1].layout.dim] == ["1,2"] and len(ddq[0][1].data) == 2
    assert len(every["/controller/V"][0][1].layout.dim) == 0  # one value: no label
    record(tmp_path / "anonymous.mcap", system, joint_names=None, urdf=None, tf_source=None)
    _, anonymous = _messages(tmp_path / "anonymous.mcap")
    assert "/tf" not in anonymous and list(anonymous["/joint_states"][0][1].name) == ["j1", "j2"]
    assert list(every["/joint_states"][0][1].name) == list(names)
    # a second run of the same recorder, now at two rates (the controller every 2 ms)
    slow = dataclasses.replace(system, units=tuple(dataclasses.replace(u, period_ns=2_000_000) if u.name == "controller"
                                                   else u for u in system.units))
    rec = record(tmp_path / "first.mcap", system)
    rec.path = tmp_path / "again.mcap"
    assert Master(slow, cache).run([rec]).completed
    record(tmp_path / "fresh.mcap", slow)
    _, again = _messages(tmp_path / "again.mcap")
    _, fresh = _messages(tmp_path / "fresh.mcap")
    assert again.keys() == fresh.keys()
    for topic in fresh:
        assert [t for t, _ in again[topic]] == [t for t, _ in fresh[topic]], topic
    assert [t for t, _ in fresh["/controller/tau"]] == instants[::2]
    record(tmp_path / "slow3.mcap", slow, tf_every=3)  # the several-rate path's /tf
    _, slow3 = _messages(tmp_path / "slow3.mcap")
    assert [t for t, _ in slow3["/tf"]] == instants[::3] and [t for t, _ in slow3["/joint_states"]] == instants
    unstarted = McapRecorder(tmp_path / "never.mcap", channels=[], joint_names=None, urdf=None, tf_source=None)
    res = Master(system, cache).run([rec])
    unstarted.on_end(res)
    rec.on_end(res)  # already finished by the run
    assert not (tmp_path / "never.mcap").exists()


def test_chunks_smaller_than_the_compiled_loops_write_the_same_messages(tmp_path, cache, monkeypatch):
    """The compiled loop hands the recorder 128 instants at a time; with a chunk size that holds only 8
    of them (the least), the buffer fills and is flushed inside one hand-over, and the log holds the same
    messages, byte for byte, at the same times, as with the default size."""
    from mocosim.pipeline.log import recorder

    sc = Scenario.load(ROOT / "scenarios/panda_pd_gravity.yaml", ["duration=0.3"])
    default, _ = run_scenario(sc, tmp_path / "default", cache_dir=cache)
    seen = []
    add_many = recorder._Rows.add_many

    def spy(self, t_first, rows):
        seen.append((len(rows), self.cap))
        return add_many(self, t_first, rows)

    monkeypatch.setattr(recorder._Rows, "add_many", spy)
    monkeypatch.setattr(recorder, "CHUNK_SIZE", 4096)
    small, _ = run_scenario(sc, tmp_path / "small", cache_dir=cache)
    assert seen and all(cap == 8 for _, cap in seen) and max(m for m, _ in seen) == 128

    def raw(path):
        with open(path, "rb") as f:
            return [(c.topic, m.log_time, m.publish_time, m.data) for _, c, m in make_reader(f).iter_messages()]

    a, b = raw(default), raw(small)
    assert len(a) == len(b) > 300 and a == b
