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
    assert vdot.detail.startswith("V of ") and ": holds: " in vdot.detail
    assert "; 1 step(s) across the log's gaps not judged (no sample inside them); allowance " in vdot.detail
    assert "sample period 0.996 ms" in V.table([report]) and "1 gap(s)" in V.table([report])
    rd = V.RunData(foreign_log(bag, map_file))  # the joints in the robot's order, though the bag lists them reversed
    np.testing.assert_allclose(rd.q[0], q[0], atol=0)
    np.testing.assert_allclose(rd.t, kept - kept[0], atol=1e-9)
    # the identity's residuals summed over the steps between samples, the gap's step left out; the run's
    # a priori budget and V's unit (J)
    lyap = rd.lyapunov()
    resid = np.abs(np.diff(lyap.V) - np.diff(rd.t) * 0.5 * (lyap.V_dot[1:] + lyap.V_dot[:-1]))
    gap = np.diff(rd.t) > 1.5 * np.median(np.diff(rd.t))
    assert gap.sum() == 1 and resid[gap].sum() > 0
    assert vdot.values["total_residual"] == pytest.approx(resid[~gap].sum(), rel=1e-9)
    budget, _ = V._lyapunov_budget({}, rd, lyap.V, str(bag), "vdot_bound")
    assert vdot.values["budget"] == pytest.approx(budget, rel=1e-12) and vdot.unit == "J"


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
    assert out.exit_code == 2 and words in out.output and "Traceback" not in out.output, out.output
    assert f"{path}: {key}: " in out.output  # the file and the key, as they are named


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
    from mocosim.controllers.model import RobotModel
    from mocosim.controllers.robots import urdf_spec

    try:  # what pinocchio says of it, cut at 160 characters
        RobotModel(urdf_spec(str(tmp_path / "arm" / "bad.urdf")))
    except Exception as exc:  # noqa: BLE001 (pinocchio's parser errors come in many types)
        said = str(exc)[:160]
    assert said and err.value.detail == f"cannot build a robot model from 'bad.urdf': {said}"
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
    for joints, key, detail in (
            (["joint1", "joint3"], "joints[1]",
             "the robot has no joint 'joint3' (did you mean 'joint2' or 'joint1'? valid: joint1, joint2)"),
            ([], "joints", "expected each of the robot's joints once (joint1, joint2), missing joint1, joint2")):
        doc["joints"] = joints
        path.write_text(yaml.safe_dump(doc))
        with pytest.raises(UserError) as err:
            load_map(path)
        assert (err.value.file, err.value.key, err.value.detail) == (str(path), key, detail)
    doc = copy.deepcopy(bags.MAP)
    doc.update(robot="planar3")
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        load_map(path)
    assert err.value.detail.startswith("unknown robot 'planar3' (did you mean 'planar2'")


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


@pytest.fixture(scope="module")
def referenced(tmp_path_factory):
    """The built-to-hold loop recorded with its own /reference topic and its commands as a stamped
    JointState (in the broadcaster's joint order), and the map that reads them."""
    import copy

    out = tmp_path_factory.mktemp("ref")
    t, q, dq, cmd, applied = bags.simulate(delay=0)
    ref = (np.tile(bags.Q_D, (len(t), 1)), np.zeros((len(t), 2)))
    bag = bags.write_bag(out / "ref.mcap", t, q, dq, cmd, applied, reference=ref, command_as="joint_state")
    doc = copy.deepcopy(bags.MAP)
    doc.pop("q_d")
    doc["topics"]["reference"] = "/reference"
    (out / "map.yaml").write_text(yaml.safe_dump(doc))
    return bag, out / "map.yaml", (t, q, dq, cmd, applied)


def test_a_bag_with_its_own_reference_and_stamped_commands(referenced, recorded):
    """Every signal the validator reads, from the bag: the joint states, the commands and the
    reference in the robot's joint order, timed by their header stamps from the first joint
    state's, the lost stretch left out; the run's metadata (period, length, steps, the map) and
    claims (no constant q_d, the command topic); then the same verdicts as the same loop validated
    with a constant q_d."""
    bag, map_path, (t, q, dq, cmd, applied) = referenced
    rl = foreign_log(bag, map_path)
    kept = ~((t >= 1.0) & (t < 1.08))
    ns = np.round(t[kept] * 1e9).astype(np.int64)
    js = rl.signals["/joint_states"]
    assert js.labels == ["joint1", "joint2"] and np.array_equal(js.t_ns, ns - ns[0])
    for k, want in (("position", q), ("velocity", dq), ("effort", applied)):
        assert np.array_equal(js.fields[k], want[kept]), k
    tau = rl.signals["/controller/tau"]
    assert np.array_equal(tau.t_ns, ns - ns[0] + 30_000) and np.array_equal(tau.fields["effort"], cmd[kept])
    ref = rl.signals["/reference"]
    assert np.array_equal(ref.t_ns, ns - ns[0] + 10_000)
    assert np.array_equal(ref.fields["position"], np.tile(bags.Q_D, (kept.sum(), 1)))
    assert np.array_equal(ref.fields["velocity"], np.zeros((kept.sum(), 2)))
    info = rl.metadata["mocosim"] if "mocosim" in rl.metadata else next(iter(rl.metadata.values()))
    rel = ns - ns[0]
    assert (info["period_ns"], info["duration_ns"], info["law"], info["robot"], info["form"]) == (
        str(int(np.median(np.diff(rel)))), str(int(rel[-1])), "pd_gravity", "planar2", "bag")
    assert info["scenario_file"] == str(map_path.resolve()) and info["scenario_name"] == "ref"
    import json

    from mocosim.pipeline.log import log_contract as LC

    assert rl.metadata[LC.RUN_END]["steps"] == str(len(rel) - 1)
    claims = json.loads(rl.attachments[LC.CLAIMS])
    assert claims["constants"] == {} and claims["torque"] == "/effort_controller/commands"
    assert float(rl.metadata["bag"]["command_latency_s"]) == 0.0 and int(rl.metadata["bag"]["gaps"]) == 1
    mine = validate_report = V.validate_log(bag, rl)
    other = V.validate_log(recorded[0]["hold"][0], foreign_log(recorded[0]["hold"][0], recorded[1]))
    assert mine.passed and {r.check: r.verdict for r in mine.results} == {r.check: r.verdict for r in other.results}
    assert validate_report.judged


def _edited(monkeypatch, bag_path, edit):
    from mocosim.pipeline import foreign
    from mocosim.pipeline.log.logreader import read_log

    bag = read_log(bag_path)
    edit(bag)
    monkeypatch.setattr(foreign, "read_log", lambda path: bag)


def _shorter(sig, k):
    sig.t_ns = sig.t_ns[:k]
    sig.stamp_ns = None if sig.stamp_ns is None else sig.stamp_ns[:k]
    sig.fields = {f: v[:k] for f, v in sig.fields.items()}


@pytest.mark.parametrize("edit, at_map, key, detail", [
    (lambda b: b.signals["/effort_controller/commands"].fields.pop("effort"), True, "topics.command",
     "/effort_controller/commands has no effort"),
    (lambda b: b.signals["/reference"].fields.pop("position"), True, "topics.reference", "/reference has no position"),
    (lambda b: b.signals["/reference"].labels.__setitem__(1, "wrist"), True, "topics.reference",
     "/reference names no joint 'joint1' (its joints: joint2, wrist)"),
    (lambda b: b.signals["/effort_controller/commands"].labels.__setitem__(0, "wrist"), True, "topics.command",
     "/effort_controller/commands names no joint 'joint2' (its joints: wrist, joint1)"),
    (lambda b: b.signals["/joint_states"].stamp_ns.__setitem__(5, b.signals["/joint_states"].stamp_ns[3]), False,
     None, "/joint_states's stamps go backwards (message 5): not a recording of one run"),
    (lambda b: _shorter(b.signals["/joint_states"], 2), False, None, "/joint_states has fewer than three samples"),
])
def test_a_bag_that_the_claims_cannot_read_is_named(referenced, monkeypatch, edit, at_map, key, detail):
    """What the map's topics must hold (a command's effort, a reference's position, the robot's joints
    by name) is named with the map file and key; what the bag itself breaks (stamps going back, too
    few samples) names the bag."""
    bag, map_path, _ = referenced
    _edited(monkeypatch, bag, edit)
    with pytest.raises(V.UserError) as err:
        foreign_log(bag, map_path)
    assert (err.value.file, err.value.key, err.value.detail) == (str(map_path) if at_map else str(bag), key, detail)


def test_an_array_command_or_unnamed_states_of_the_wrong_width(recorded, monkeypatch):
    """A Float64MultiArray command holds one value per joint in the robot's order, and a JointState
    without names holds the robot's joints in its order: another width is named."""
    (bag, *_), map_path = recorded[0]["hold"], recorded[1]
    rl = foreign_log(bag, map_path)

    def wider(b):
        c = b.signals["/effort_controller/commands"]
        c.fields["data"] = np.hstack([c.fields["data"], c.fields["data"][:, :1]])

    _edited(monkeypatch, bag, wider)
    with pytest.raises(V.UserError) as err:
        foreign_log(bag, map_path)
    assert (err.value.file, err.value.key, err.value.detail) == (
        str(map_path), "topics.command", "/effort_controller/commands holds 3 values, not one per joint (2)")

    for width in (3, 1):  # (one column fewer was an IndexError before)
        def unnamed(b):
            js = b.signals["/joint_states"]
            js.labels = []
            js.fields = {k: np.hstack([v, v])[:, :width] for k, v in js.fields.items()}

        _edited(monkeypatch, bag, unnamed)
        with pytest.raises(V.UserError) as err:
            foreign_log(bag, map_path)
        assert (err.value.file, err.value.key, err.value.detail) == (str(bag), None,
                                                                     "/joint_states does not hold 2 joints")

    def unnamed_in_order(b):
        js = b.signals["/joint_states"]
        order = [js.labels.index("joint1"), js.labels.index("joint2")]
        js.labels = []
        js.fields = {k: v[:, order] for k, v in js.fields.items()}

    _edited(monkeypatch, bag, unnamed_in_order)
    assert np.array_equal(foreign_log(bag, map_path).signals["/joint_states"].fields["position"],
                          rl.signals["/joint_states"].fields["position"])


def test_the_log_a_bag_becomes_is_a_mocosim_log_in_every_field(referenced):
    """The RunLog made of a bag, field by field as the validator, `info` and `view` read a log: the
    run's metadata (what a bag has and has not: no seed, no overrides, not resumed, no wall time),
    its end, the claims, parameters, scenario and model attachments, the counts and schemas of its
    signals, each signal's topic, message type and joint names, times as int64 ns."""
    import json

    from mocosim.pipeline import safe_yaml
    from mocosim.pipeline.foreign import load_map
    from mocosim.pipeline.log import log_contract as LC

    bag, map_path, (t, *_) = referenced
    rl = foreign_log(bag, map_path)
    _, spec, _ = load_map(map_path)
    kept = ~((t >= 1.0) & (t < 1.08))
    ns = np.round(t[kept] * 1e9).astype(np.int64)
    rel = ns - ns[0]
    assert rl.metadata[LC.RUN_INFO] == {
        "format": LC.FORMAT, "scenario_name": "ref", "law": "pd_gravity", "robot": "planar2", "seed": "",
        "period_ns": str(int(np.median(np.diff(rel)))), "duration_ns": str(int(rel[-1])), "form": "bag",
        "scenario_file": str(map_path.resolve()), "resumed_from_ns": "", "overrides": "{}"}
    assert rl.metadata[LC.RUN_END] == {"status": "completed", "steps": str(len(rel) - 1), "t_end_ns": str(int(rel[-1])),
                                       "wall_s": "nan", "reason": ""}
    claims = json.loads(rl.attachments[LC.CLAIMS])
    assert {k: v for k, v in claims.items() if k != "declared"} == {
        "controller": "controller", "plant": "plant", "sources": {}, "constants": {},
        "torque": "/effort_controller/commands", "outputs": []}
    params = json.loads(rl.attachments[LC.PARAMETERS])
    assert params["plant"] == {} and params["controller"] == claims["declared"]["gains"] and params["controller"]
    assert safe_yaml.load(rl.attachments[LC.SCENARIO].decode()) == {"name": "ref", "checks": bags.MAP["checks"]}
    assert json.loads(rl.attachments[LC.model_attachment("plant")]) == json.loads(json.dumps(dict(spec, perturbation={})))
    assert rl.attachments[LC.URDF] == spec["urdf"].encode()
    assert rl.path == bag and rl.strings == {} and rl.truncated is False and rl.complete is True
    assert rl.counts == {k: len(s.t_ns) for k, s in rl.signals.items()} and set(rl.counts) == {
        "/joint_states", "/controller/tau", "/reference"}
    assert rl.schemas == {k: "sensor_msgs/msg/JointState" for k in rl.signals}
    for topic, sig in rl.signals.items():
        assert (sig.topic, sig.schema, sig.labels) == (topic, "sensor_msgs/msg/JointState", ["joint1", "joint2"])
        assert sig.t_ns.dtype == np.int64, topic


def test_a_repeated_stamp_is_one_sample_and_three_samples_are_enough(referenced, monkeypatch):
    """A JointState whose stamp repeats the one before is no new sample (a broadcaster publishing
    twice): dropped, 1 ns later is one; going back names the first message that does (after a
    repeat); three samples are a bag, two are not; a broadcaster without efforts (empty, or no
    field) is read without them."""
    from mocosim.pipeline.errors import UserError

    bag, map_path, _ = referenced
    full = foreign_log(bag, map_path).signals["/joint_states"]

    def stamps(change):
        def edit(b):
            s = b.signals["/joint_states"].stamp_ns
            change(s)
        return edit

    _edited(monkeypatch, bag, stamps(lambda s: s.__setitem__(4, s[3])))
    js = foreign_log(bag, map_path).signals["/joint_states"]
    assert len(js.t_ns) == len(full.t_ns) - 1 and np.array_equal(js.fields["position"][4], full.fields["position"][5])
    _edited(monkeypatch, bag, stamps(lambda s: s.__setitem__(4, s[3] + 1)))
    assert len(foreign_log(bag, map_path).signals["/joint_states"].t_ns) == len(full.t_ns)

    def back(s):
        s[2] = s[1]      # a repeat first (message 3) ...
        s[6] = s[4]      # ... then back in time (the step into message 6 of the diffs, counted from 1)
    _edited(monkeypatch, bag, stamps(back))
    with pytest.raises(UserError) as err:
        foreign_log(bag, map_path)
    assert err.value.detail == "/joint_states's stamps go backwards (message 6): not a recording of one run"
    _edited(monkeypatch, bag, lambda b: _shorter(b.signals["/joint_states"], 3))
    assert len(foreign_log(bag, map_path).signals["/joint_states"].t_ns) == 3
    for drop in (lambda js: js.fields.pop("effort"), lambda js: js.fields.__setitem__("effort", js.fields["effort"][:, :0])):
        _edited(monkeypatch, bag, lambda b, drop=drop: drop(b.signals["/joint_states"]))
        js = foreign_log(bag, map_path).signals["/joint_states"]
        assert "effort" not in js.fields and np.array_equal(js.fields["position"], full.fields["position"])


@pytest.mark.parametrize("edit, check", [
    ("no_command", lambda rl, c, p: c["torque"] == "" and "/controller/tau" not in rl.signals),
    ("both", lambda rl, c, p: c["constants"] == {} and "/reference" in rl.signals),
    ("passive", lambda rl, c, p: p["controller"] == {} and rl.metadata["mocosim"]["law"] == ""),
])
def test_what_the_map_leaves_out_is_empty_in_the_log(referenced, tmp_path, edit, check):
    """A map without a command topic: no torque topic in the claims (empty), no commanded torque;
    with a reference topic and a constant q_d: the topic (no constant); passive claims: no law and
    no gains."""
    import copy
    import json

    from mocosim.pipeline.log import log_contract as LC

    bag, map_path, _ = referenced
    doc = yaml.safe_load(map_path.read_text())
    if edit == "no_command":
        doc["topics"].pop("command")
    elif edit == "both":
        doc["q_d"] = copy.deepcopy(bags.MAP["q_d"])
    else:
        doc["claims"] = {"template": "passive", "input": "plant.tau", "output": "plant.dq"}
        doc.pop("checks", None)
    path = map_path.parent / f"m_{edit}.yaml"
    path.write_text(yaml.safe_dump(doc))
    rl = foreign_log(bag, path)
    assert check(rl, json.loads(rl.attachments[LC.CLAIMS]), json.loads(rl.attachments[LC.PARAMETERS]))


def test_a_missing_reference_is_named(referenced, tmp_path):
    """The map's reference topic must be in the bag; without it and without q_d, the map says which
    of the two it needs: the map file and topics.reference named."""
    from mocosim.pipeline.errors import UserError

    bag, map_path, _ = referenced
    doc = yaml.safe_load(map_path.read_text())
    doc["topics"]["reference"] = "/refrence"
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        foreign_log(bag, path)
    assert (err.value.file, err.value.key) == (str(path), "topics.reference")
    assert err.value.detail.startswith("the bag has no topic '/refrence' (did you mean '/reference'")
    doc["topics"].pop("reference")
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        foreign_log(bag, path)
    assert (err.value.file, err.value.key, err.value.detail) == (
        str(path), "topics.reference", "expected topics.reference or a constant q_d")
