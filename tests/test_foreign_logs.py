"""Foreign logs: ROS 2 bags in MCAP written by mcap-ros2-support's writer (not mocosim's recorder)
from a loop simulated in tests/bags.py, validated and viewed through a map, timed by their header
stamps, with the jitter, the gap and the command-to-state latency they hold reported as facts; the
built-to-hold bag holds its PD + gravity claims, the built-to-fail one (the command applied five
samples late) does not; a map that does not fit the bag exits 2 naming the key."""

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import bags
from mocosim.pipeline.cli import main
from mocosim.pipeline.foreign import foreign_log
from mocosim.pipeline.validation import validate as V


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("bags")
    runs = {}
    for name, delay in (("hold", 0), ("fail", 5)):
        t, q, dq, cmd, applied = bags.simulate(delay=delay)
        runs[name] = (bags.write_bag(out / f"{name}.mcap", t, q, dq, cmd, applied), t, q, dq)
    (out / "map.yaml").write_text(yaml.safe_dump(bags.MAP))
    return runs, out / "map.yaml"


def test_the_bags_are_ros2_bags_any_reader_decodes(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (bag, t, _, _), _ = recorded[0]["hold"], None
    with open(bag, "rb") as f:
        msgs = [(c.topic, m) for _, c, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    js = [m for topic, m in msgs if topic == "/joint_states"]
    assert js[0].name == ["joint2", "joint1"] and js[0].header.frame_id == "base_link"
    assert len(js) < len(t)  # the lost stretch


def test_the_built_to_hold_bag_holds_its_claims_with_its_timing_reported(recorded):
    runs, map_file = recorded
    bag, t, q, dq = runs["hold"]
    report = V.validate_log(bag, foreign_log(bag, map_file))
    assert report.passed and report.judged == 3, [(r.check, r.detail) for r in report.results]
    f = report.facts
    kept = t[(t < 1.0) | (t >= 1.08)]
    dt = np.diff(kept)
    steady = dt[dt < 1.5e-3]
    assert f["sample_period_s"] == pytest.approx(np.median(dt), rel=1e-6)
    assert f["jitter_std_s"] == pytest.approx(np.std(steady), rel=1e-6) and 1e-4 < f["jitter_std_s"] < 3e-4
    assert f["gaps"] == 1 and f["longest_gap_s"] == pytest.approx(dt.max(), rel=1e-6) and f["longest_gap_s"] > 0.07
    assert f["command_latency_s"] == 0.0
    vdot = next(r for r in report.results if r.check == "vdot_bound")
    assert "1 step(s) across the log's gaps not judged" in vdot.detail
    assert "sample period 0.996 ms" in V.table([report]) and "1 gap(s)" in V.table([report])
    rd = V.RunData(foreign_log(bag, map_file))  # the joints in the robot's order, though the bag lists them reversed
    np.testing.assert_allclose(rd.q[0], q[0], atol=0)
    np.testing.assert_allclose(rd.t, kept - kept[0], atol=1e-9)


def test_the_built_to_fail_bag_fails_its_claims(recorded):
    """The loop's own V (tests/bags.py, the closed-form model) rises 2e-4 J with the command five
    samples late; the validator sees the same rise, beyond the hold's bound, and the latency."""
    runs, map_file = recorded
    bag, t, q, dq = runs["fail"]
    assert np.diff(bags.lyapunov(q, dq)).max() > 1e-4
    report = V.validate_log(bag, foreign_log(bag, map_file))
    r = {x.check: x for x in report.results}
    assert r["lyapunov_nonincreasing"].passed is False and r["vdot_bound"].passed is False
    assert r["lyapunov_nonincreasing"].values["worst_increase"] == pytest.approx(np.diff(bags.lyapunov(q, dq)).max(),
                                                                                 rel=1e-6)
    assert report.facts["command_latency_s"] == pytest.approx(5 * report.facts["sample_period_s"], rel=1e-9)


def test_validate_view_and_info_from_the_command_line(recorded, tmp_path):
    runs, map_file = recorded
    out = CliRunner().invoke(main, ["validate", str(runs["hold"][0]), "--map", str(map_file), "--junit",
                                    str(tmp_path / "j.xml")])
    assert out.exit_code == 0, out.output
    assert 'name="fact.gaps" value="1.0"' in (tmp_path / "j.xml").read_text()
    out = CliRunner().invoke(main, ["validate", str(runs["fail"][0]), "--map", str(map_file)])
    assert out.exit_code == 1
    out = CliRunner().invoke(main, ["view", str(runs["hold"][0]), "--map", str(map_file), "--save",
                                    str(tmp_path / "b.rrd"), "--meshes", "none"])
    assert out.exit_code == 0 and (tmp_path / "b.rrd").stat().st_size > 10_000, out.output
    out = CliRunner().invoke(main, ["info", str(runs["hold"][0])])
    assert out.exit_code == 0 and "not written by mocosim" in out.output
    assert "/joint_states" in out.output and "1 gap(s)" in out.output and "/rosout" in out.output


@pytest.mark.parametrize("edit, key, words", [
    (lambda m: m["topics"].update(joint_states="/joint_state"), "topics.joint_states", "did you mean '/joint_states'"),
    (lambda m: m["topics"].update(command="/rosout"), "topics.command", "std_msgs/msg/String"),
    (lambda m: m.update(joints=["joint1", "shoulder"]), "joints[1]", "no joint 'shoulder'"),
    (lambda m: m.update(joints=["joint1"]), "joints", "missing joint2"),
    (lambda m: m.update(robot="planar3"), "robot", "unknown robot"),
    (lambda m: m.pop("q_d"), "topics.reference", "a constant q_d"),
    (lambda m: m.update(q_d=[0.3]), "q_d", "2 values"),
    (lambda m: m.update(claims={"template": "pd_gravty"}), "claims.template", "did you mean 'pd_gravity'"),
    (lambda m: m.update(checks={"converges": {"epss": 1}}), "checks.converges.epss", "did you mean 'eps'"),
    (lambda m: m.update(extra=1), "extra", ""),
])
def test_a_map_that_does_not_fit_the_bag_exits_2_naming_the_key(recorded, tmp_path, edit, key, words):
    import copy

    runs, _ = recorded
    doc = copy.deepcopy(bags.MAP)
    edit(doc)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = CliRunner().invoke(main, ["validate", str(runs["hold"][0]), "--map", str(path)])
    assert out.exit_code == 2 and key in out.output and words in out.output and "Traceback" not in out.output, out.output
    assert str(path) in out.output  # the file named, not only the key


def test_the_map_file_itself_and_its_robot_file_next_to_it(recorded, tmp_path, monkeypatch):
    """load_map: a missing or non-mapping map file says so and names it; a robot given as a URDF
    next to the map is read from there (not from the working folder); one pinocchio cannot parse is
    exit 2 naming robot; a joint listed twice is refused naming joints."""
    import copy

    from mocosim.controllers.robots import robot_spec
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.foreign import load_map

    for text, words in ((None, "map file not found"), ("- a list", "expected a mapping of keys at the top level")):
        path = tmp_path / "m.yaml"
        if text is not None:
            path.write_text(text)
        with pytest.raises(UserError) as err:
            load_map(path)
        assert (err.value.file, err.value.detail) == (str(path), words)
    doc = copy.deepcopy(bags.MAP)
    (tmp_path / "arm").mkdir()
    (tmp_path / "arm" / "mine.urdf").write_text(robot_spec("planar2")["urdf"])
    doc.update(robot="mine.urdf")
    path = tmp_path / "arm" / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    monkeypatch.chdir(tmp_path)  # mine.urdf is not in the working folder: next to the map
    _, spec, model = load_map(path)
    assert model.n == 2 and list(model.joint_names) == ["joint1", "joint2"] and spec["name"] != "planar2"
    (tmp_path / "arm" / "bad.urdf").write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                                               "</joint></robot>")
    doc.update(robot="bad.urdf")
    path = tmp_path / "arm" / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        load_map(path)
    assert (err.value.file, err.value.key) == (str(path), "robot")
    assert err.value.detail.startswith("cannot build a robot model from 'bad.urdf'")
    doc.update(robot="nothere.urdf")
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        load_map(path)
    assert (err.value.file, err.value.key) == (str(path), "robot")
    assert err.value.detail.startswith("unknown robot 'nothere.urdf'") and "a .urdf file next to the map" in err.value.detail
    doc = copy.deepcopy(bags.MAP)
    doc.update(joints=["joint1", "joint2", "joint2"])
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        load_map(path)
    assert (err.value.file, err.value.key) == (str(path), "joints")
    assert err.value.detail == "expected each of the robot's joints once (joint1, joint2), missing none"
    doc["joints"] = ["joint1", "shoulder"]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        load_map(path)
    assert (err.value.file, err.value.key, err.value.detail) == (
        str(path), "joints[1]", "the robot has no joint 'shoulder' (valid: joint1, joint2)")


def test_a_bag_topic_of_another_type_or_without_messages_is_named(recorded):
    """The map's topic must be of a type the reader takes ('a or b' when several) and hold at least
    one message it decodes: otherwise the map file, its key and why."""
    from mocosim.pipeline.foreign import _topic
    from mocosim.pipeline.log.logreader import read_log

    runs, _ = recorded
    bag = read_log(runs["hold"][0])
    assert _topic(bag, "/joint_states", ("sensor_msgs/msg/JointState",), "m.yaml", "k") is bag.signals["/joint_states"]
    for schema, shown in (("sensor_msgs/msg/JointState", "sensor_msgs/msg/JointState"), ("", "of no known type")):
        bag.schemas["/joint_states"] = schema
        with pytest.raises(V.UserError) as err:
            _topic(bag, "/joint_states", ("a/msg/A", "b/msg/B"), "m.yaml", "topics.command")
        assert (err.value.file, err.value.key, err.value.detail) == (
            "m.yaml", "topics.command", f"/joint_states is {shown}; expected a/msg/A or b/msg/B")
    bag.schemas["/joint_states"] = "sensor_msgs/msg/JointState"
    sig = bag.signals["/joint_states"]
    for signals in ({k: v for k, v in bag.signals.items() if k != "/joint_states"},
                    {**bag.signals, "/joint_states": type(sig)(sig.topic, sig.schema, sig.t_ns[:0], {})}):
        bag.signals = signals
        with pytest.raises(V.UserError) as err:
            _topic(bag, "/joint_states", ("sensor_msgs/msg/JointState",), "m.yaml", "topics.joint_states")
        assert (err.value.file, err.value.key, err.value.detail) == (
            "m.yaml", "topics.joint_states", "/joint_states has no message this reader can decode")


@pytest.mark.parametrize("edit, detail", [
    (lambda js: js.fields.pop("velocity"), "/joint_states has no position and velocity in its messages"),
    (lambda js: js.fields.pop("position"), "/joint_states has no position and velocity in its messages"),
    (lambda js: js.labels.__setitem__(0, "elbow"), "/joint_states names no joint 'joint2' (its joints: elbow, joint1)"),
])
def test_a_joint_state_without_what_the_claims_need_is_named(recorded, monkeypatch, edit, detail):
    """A JointState without positions or without velocities, or without one of the robot's joints:
    exit 2 naming the map file and topics.joint_states."""
    from mocosim.pipeline import foreign
    from mocosim.pipeline.log.logreader import read_log

    runs, map_path = recorded
    bag = read_log(runs["hold"][0])
    edit(bag.signals["/joint_states"])
    monkeypatch.setattr(foreign, "read_log", lambda path: bag)
    with pytest.raises(V.UserError) as err:
        foreign_log(runs["hold"][0], map_path)
    assert (err.value.file, err.value.key, err.value.detail) == (str(map_path), "topics.joint_states", detail)


def test_an_unknown_lyapunov_function_names_what_is_installed(monkeypatch):
    """A Lyapunov function is only one an installed package declares: another name (cut at 80
    characters) is refused, listing the installed ones, or 'none installed'; under the key
    `lyapunov` unless told."""
    from mocosim.pipeline.validation.templates import LYAPUNOV_ENTRY_POINTS, lyapunov_entry_point

    assert lyapunov_entry_point("pd_energy") == "mocosim_pd_feedforward:pd_energy"
    assert lyapunov_entry_point("mocosim_pd_feedforward:pd_energy") == "mocosim_pd_feedforward:pd_energy"
    with pytest.raises(V.UserError) as err:
        lyapunov_entry_point("os:system", "s.yaml")
    assert (err.value.file, err.value.key, err.value.detail) == (
        "s.yaml", "lyapunov", f"'os:system' is not a Lyapunov function an installed package declares (entry points "
        f"{LYAPUNOV_ENTRY_POINTS}: pd_energy)")
    with pytest.raises(V.UserError) as err:
        lyapunov_entry_point("x" * 100, key="claims.lyapunov")
    assert err.value.key == "claims.lyapunov" and err.value.detail.startswith(repr("x" * 80) + " is not")
    import importlib.metadata

    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: [])
    with pytest.raises(V.UserError) as err:
        lyapunov_entry_point("pd_energy")
    assert err.value.detail.endswith(f"(entry points {LYAPUNOV_ENTRY_POINTS}: none installed)")
