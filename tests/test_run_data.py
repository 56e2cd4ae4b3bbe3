"""RunData, the validator's view of a log: what it reads from the run's parameters (friction, the smooth
sign, the RK4 substep, the gains), the joint states, the torques and the reference, each set beside the
log's own messages: held references, the commanded torque acting over each step, the widths and the
constants a declared-claims log gives instead of a /reference."""
import json

import numpy as np
import pytest

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.validation.rundata import RunData

Q0, GOAL = [0.35, 0.55], [0.9, -0.2]


def _run(tmp, cache, doc):
    log, res = run_scenario(Scenario(doc, f"<{doc['name']}>"), tmp, log_path=tmp / f"{doc['name']}.mcap", cache_dir=cache)
    assert res.completed, res.reason
    return log


@pytest.fixture(scope="module")
def logs(tmp_path_factory, cache):
    """planar2 under computed torque on a quintic move (0.3 s, from off the reference), exact and with 2 ms
    of actuator latency; the panda's task-space computed torque on a move (0.3 s, from off it); the PUMA 560 with its
    friction and without (0.05 s, its plant's v_eps and h_int set)."""
    tmp = tmp_path_factory.mktemp("run_data")
    ct = {"name": "ct", "robot": "planar2", "period": "1ms", "duration": 0.3, "plant": {"q0": [0.3, 0.5]},
          "controller": {"law": "computed_torque", "omega": 20, "xi": 1.0},
          "trajectory": {"kind": "quintic", "q_start": Q0, "q_goal": GOAL, "t_start": 0.05, "T": 0.2}}
    puma = {"name": "puma", "robot": "puma560", "period": "1ms", "duration": 0.05,
            "plant": {"v_eps": 0.002, "h_int": 1e-4}, "controller": {"law": "pd_gravity"}}
    off_home = [0.0, -0.765398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]  # (the home's joint 2 by 0.02 rad)
    task = {"name": "task", "robot": "panda", "period": "1ms", "duration": 0.3, "plant": {"q0": off_home},
            "controller": {"law": "task_computed_torque", "omega": 20, "q_rest": "home"},
            "trajectory": {"kind": "task_quintic", "q_start": "home", "dp": [0.1, 0.15, -0.1], "t_start": 0.02,
                           "T": 0.25}}
    return {"ct": _run(tmp, cache, ct), "puma": _run(tmp, cache, puma), "task": _run(tmp, cache, task),
            "ct_late": _run(tmp, cache, {**ct, "name": "ct_late", "latency": {"actuator": "2ms", "initial": "first"}}),
            "puma_frictionless": _run(tmp, cache, {**puma, "name": "puma_nf",
                                                   "plant": {**puma["plant"], "friction": 0}})}


def test_run_data_reads_the_plants_parameters_and_the_gains(logs):
    rd = RunData(V.read_log(logs["puma"]))
    assert (rd.v_eps, rd.h_int, rd.law, rd.cls.name) == (0.002, 1e-4, "pd_gravity", "pd_gravity")
    assert rd.plant.Fv.any() and rd.plant.Fc.any()
    free = RunData(V.read_log(logs["puma_frictionless"]))
    assert not (free.plant.Fv.any() or free.plant.Fc.any() or free.plant.Foff.any())
    ct = RunData(V.read_log(logs["ct"]))
    assert (ct.v_eps, ct.h_int) == (0.001, 2.5e-4)  # (the plant's defaults)
    assert set(ct.gains) >= {"omega", "xi"} and all(isinstance(v, np.ndarray) for v in ct.gains.values())
    assert float(np.ravel(ct.gains["omega"])[0]) == 20.0
    log = V.read_log(logs["puma"])
    params = json.loads(log.attachments[LC.PARAMETERS])
    params["plant"].pop("h_int")
    params["plant"]["v_eps"] = 0.25
    log.attachments[LC.PARAMETERS] = json.dumps(params).encode()
    rd = RunData(log)
    assert (rd.v_eps, rd.h_int) == (0.25, 2.5e-4)


def test_run_data_reads_the_joint_states_and_their_period(logs):
    log = V.read_log(logs["ct"])
    js = log.signals[LC.JOINT_STATES]
    rd = RunData(log)
    assert rd.t is not None and np.array_equal(rd.t_ns, js.t_ns) and np.array_equal(rd.t, js.t)
    assert np.array_equal(rd.q, js.fields["position"]) and np.array_equal(rd.dq, js.fields["velocity"])
    assert rd.h == pytest.approx(1e-3, rel=1e-12) and len(rd.t) == 301
    assert rd.joint_names == js.labels == ["joint1", "joint2"] and rd.derived == {}
    assert rd.duration == pytest.approx(0.3, rel=1e-12) and rd.period_ns == 1_000_000 and rd.hold_steps == 1
    js.labels = []
    assert RunData(log).joint_names is None
    t = js.t_ns.copy()
    js.t_ns = t[:1].copy()
    for f in js.fields:
        js.fields[f] = js.fields[f][:1]
    one = RunData(log)
    assert one.h == 0.0 and len(one.t) == 1


def test_the_commanded_torque_is_the_one_acting_over_each_step(logs):
    """tau_cmd: the controller's last command sent before the step's end (here: the one at the step's
    start); tau: the applied (the joint states' effort); without a controller channel, the applied one."""
    log = V.read_log(logs["ct"])
    cmd = log.signals[LC.CONTROLLER_TAU]
    rd = RunData(log)
    assert np.array_equal(rd.tau, log.signals[LC.JOINT_STATES].fields["effort"])
    idx = np.searchsorted(cmd.t_ns, rd.t_ns, side="right") - 1
    assert np.array_equal(rd.tau_cmd, cmd.fields["effort"][idx])
    cmd.t_ns = cmd.t_ns + 500_000  # (each command published half a period after its sample)
    rd = RunData(log)
    assert np.array_equal(rd.tau_cmd[1:-1], cmd.fields["effort"][np.arange(1, len(rd.t) - 1)])
    assert np.array_equal(rd.tau_cmd[0], cmd.fields["effort"][0])
    del log.signals[LC.CONTROLLER_TAU]
    rd = RunData(log)
    assert np.array_equal(rd.tau_cmd, rd.tau)
    del log.signals[LC.JOINT_STATES].fields["effort"]
    assert _js_error(log) == "the log has neither the applied torque (/joint_states effort) nor the commanded one"


def test_the_commanded_torque_stands_in_for_an_applied_one_the_log_lacks(logs):
    log = V.read_log(logs["ct"])
    del log.signals[LC.JOINT_STATES].fields["effort"]
    rd = RunData(log)
    assert rd.tau is rd.tau_cmd and np.array_equal(rd.tau, log.signals[LC.CONTROLLER_TAU].fields["effort"][:len(rd.t)])


def test_a_controller_channel_of_the_wrong_width_is_the_logs_fault(logs):
    log = V.read_log(logs["ct"])
    cmd = log.signals[LC.CONTROLLER_TAU]
    cmd.fields["effort"] = np.hstack([cmd.fields["effort"], cmd.fields["effort"][:, :1]])
    assert _js_error(log) == f"{LC.CONTROLLER_TAU}'s effort holds 3 values, the robot model has 2 joints"


def test_the_reference_is_held_between_its_messages(logs):
    """q_d, dq_d at each joint state: the reference's last message at or before it (its first before
    it); e = q_d - q, de = dq_d - dq; ddq_d from the trajectory unit's output."""
    log = V.read_log(logs["ct"])
    ref = log.signals[LC.REFERENCE]
    full = RunData(log)
    assert full.joint_ref and np.array_equal(full.e, full.q_d - full.q) and np.array_equal(full.de, full.dq_d - full.dq)
    assert np.abs(np.diff(full.ddq_d, axis=0)).max() > 0  # (a moving reference, its acceleration logged)
    keep = np.arange(3, len(ref.t_ns), 5)  # (every fifth message, the first three gone)
    ref.t_ns = ref.t_ns[keep]
    for f in ref.fields:
        ref.fields[f] = ref.fields[f][keep]
    rd = RunData(log)
    at = np.clip(np.searchsorted(ref.t_ns, rd.t_ns, side="right") - 1, 0, None)
    assert np.array_equal(rd.q_d, ref.fields["position"][at]) and np.array_equal(rd.dq_d, ref.fields["velocity"][at])
    assert np.array_equal(rd.q_d[:3], np.repeat(ref.fields["position"][:1], 3, axis=0))
    del ref.fields["velocity"]
    rd = RunData(log)
    assert not rd.dq_d.any() and rd.dq_d.shape == rd.q.shape


@pytest.mark.parametrize("field, width, words", [
    ("position", 3, f"{LC.REFERENCE}'s position holds 3 values, the robot model has 2 joints"),
    ("velocity", 1, f"{LC.REFERENCE}'s velocity holds 1 values, the robot model has 2 joints"),
    ("position", None, f"{LC.REFERENCE} holds no position")])
def test_a_reference_of_the_wrong_shape_is_the_logs_fault(logs, field, width, words):
    log = V.read_log(logs["ct"])
    ref = log.signals[LC.REFERENCE]
    if width is None:
        del ref.fields[field]
    else:
        ref.fields[field] = np.ones((len(ref.t_ns), width))
    with pytest.raises(UserError, match=words.replace("(", r"\(").replace(")", r"\)")) as err:
        RunData(log)
    assert err.value.file == str(logs["ct"])


def test_a_trajectory_acceleration_of_the_wrong_width_is_the_logs_fault(logs):
    log = V.read_log(logs["ct"])
    sig = log.signals[LC.unit_topic("trajectory", "ddq_d")]
    sig.fields["data"] = np.ones((len(sig.t_ns), 3))
    assert _js_error(log) == "/trajectory/ddq_d holds 3 values, not 2"


def _declared(log, constants):
    """The log's /reference gone, its claims.json declaring the reference's constants instead."""
    del log.signals[LC.REFERENCE]
    log.attachments[LC.CLAIMS] = json.dumps({"declared": {}, "sources": {}, "constants": constants}).encode()
    return log


def test_a_declared_constant_reference_stands_for_a_reference_channel(logs):
    """q_d (and dq_d, ddq_d, 0 where not given) from claims.json's constants, at every sample."""
    log = V.read_log(logs["ct"])
    k = len(log.signals[LC.JOINT_STATES].t_ns)
    del log.signals[LC.unit_topic("trajectory", "ddq_d")]
    rd = RunData(_declared(log, {"q_d": [0.1, 0.2]}))
    assert rd.joint_ref and np.array_equal(rd.q_d, np.tile([0.1, 0.2], (k, 1)))
    assert rd.dq_d.shape == rd.ddq_d.shape == (k, 2) and not rd.dq_d.any() and not rd.ddq_d.any()
    assert np.array_equal(rd.e, rd.q_d - rd.q)
    rd = RunData(_declared(V.read_log(logs["ct"]), {"q_d": 0.3, "dq_d": [1.0, 2.0], "ddq_d": 5.0}))
    assert np.array_equal(rd.q_d, np.full((k, 2), 0.3)) and np.array_equal(rd.dq_d, np.tile([1.0, 2.0], (k, 1)))
    assert not np.array_equal(rd.ddq_d, np.full((k, 2), 5.0))  # (the trajectory's logged ddq_d comes first)
    log = _declared(V.read_log(logs["ct"]), {"q_d": 0.3, "ddq_d": 5.0})
    del log.signals[LC.unit_topic("trajectory", "ddq_d")]
    assert np.array_equal(RunData(log).ddq_d, np.full((k, 2), 5.0))
    rd = RunData(_declared(V.read_log(logs["ct"]), {}))
    assert not rd.joint_ref and not hasattr(rd, "q_d")


@pytest.mark.parametrize("constants, what", [({"q_d": [1.0, 2.0, 3.0]}, "q_d"), ({"q_d": "up"}, "q_d"),
                                             ({"q_d": 0.0, "dq_d": [[1.0]]}, "dq_d")])
def test_a_declared_constant_that_is_not_n_numbers_is_the_logs_fault(logs, constants, what):
    log = _declared(V.read_log(logs["ct"]), constants)
    assert _js_error(log) == f"the log's claims.json: {what} is not 2 numbers"


# ---- the hold's effect: the ideal sampled loop and the chapter's solution -------------------------------------
def test_the_ideal_loop_is_the_exact_undelayed_run(logs):
    """An exact, undelayed computed-torque run is the ideal sampled loop (the native plant against the
    validator's Python RK4, same substeps: to 1e-12 rad), e* is [14.25]'s critically damped solution
    (e(0) + (e'(0) + omega e(0)) t) exp(-omega t) from the run's e(0), e'(0), and the hold moves the ideal
    loop off it by far more than that."""
    rd = RunData(V.read_log(logs["ct"]))
    e_s, e_star, e, de = rd.hold_effect()
    assert e is rd.e and de is rd.de
    assert np.abs(e - e_s).max() < 1e-12
    t, w = rd.t[:, None], 20.0
    closed = (rd.e[0] + (rd.de[0] + w * rd.e[0]) * t) * np.exp(-w * t)
    assert np.abs(e_star - closed).max() < 1e-12 and np.abs(rd.e[0]).min() > 0.04
    assert np.abs(e_s - e_star).max() > 1e-4


def test_the_ideal_loop_is_a_priori(logs):
    """With 2 ms of actuator latency the ideal loop is the same as the exact run's: it depends on the
    period, the gains, the model, the initial state and the reference only (not on the logged motion)."""
    exact = RunData(V.read_log(logs["ct"]))
    late = RunData(V.read_log(logs["ct_late"]))
    e_s, e_star, e, _ = late.hold_effect()
    assert np.abs(e_s - exact.e).max() < 1e-12 and np.abs(e_star - exact.hold_effect()[1]).max() < 1e-15
    assert np.abs(e - e_s).max() > 4 * np.abs(e_s - e_star).max()  # (the latency's effect, not the hold's)


def test_the_task_laws_ideal_loop_is_in_the_position_error(logs):
    """Task space: e = p_d - p from the plant's kinematics ([14.36], position part), e_s the same of the
    ideal loop; the run (a damped inverse of J) is within 1e-7 m of the loop (Moore-Penrose), the hold's
    effect over 1e-4 m."""
    log = V.read_log(logs["task"])
    rd = RunData(log)
    e_s, e_star, e, de = rd.hold_effect()
    X_d = log.signals[LC.unit_topic("trajectory", "X_d")]
    at = np.searchsorted(X_d.t_ns, rd.t_ns, side="right") - 1
    p_d = X_d.fields["data"][at][:, :3]
    p = np.array([rd.plant.ee_pose(q)[:3, 3] for q in rd.q])
    assert e.shape == (len(rd.t), 3) and np.abs(e - (p_d - p)).max() < 1e-15
    v = np.array([rd.plant.jacobian(q)[:3] @ dq for q, dq in zip(rd.q, rd.dq)])
    dX_d = log.signals[LC.unit_topic("trajectory", "dX_d")].fields["data"][at][:, :3]
    assert np.abs(de - (dX_d - v)).max() < 1e-15
    assert np.abs(e - e_s).max() < 1e-7 and np.abs(e_s - e_star).max() > 1e-4
    t, w = rd.t[:, None], 20.0
    closed = (e[0] + (de[0] + w * e[0]) * t) * np.exp(-w * t)
    assert np.abs(e_star - closed).max() < 1e-12


# ---- the saturation condition of [14.1]: the torque applied as commanded ------------------------------------
@pytest.mark.parametrize("sat", [None, [0.0, 0.0], 0.0])
def test_a_plant_that_does_not_saturate_has_no_saturation_condition(logs, sat):
    rd = RunData(V.read_log(logs["ct"]))
    if sat is None:
        rd.params["plant"].pop("tau_max", None)
    else:
        rd.params["plant"]["tau_max"] = sat
    assert V.saturation_condition(rd) is None
    rd.params.pop("plant")
    assert V.saturation_condition(rd) is None


@pytest.mark.parametrize("sat", [[30.0, 8.0], [1e6, 0.0], [0.0, 5.0], [0.5, 1e6], 12.0, 0.5, [0.0, 0.8]])
def test_the_saturation_condition_is_the_commanded_torque_within_each_limit(logs, sat):
    """Broken where |tau_cmd_j| > tau_max_j (a joint at 0 does not saturate), first at the first such
    sample; its value the largest ratio and the share of the samples that saturate."""
    rd = RunData(V.read_log(logs["ct"]))
    rd.params["plant"]["tau_max"] = sat
    limit = np.broadcast_to(np.asarray(sat, float), (2,))
    limit = np.where(limit > 0, limit, np.inf)
    over = (np.abs(rd.tau_cmd) > limit).any(axis=1)
    c = V.saturation_condition(rd)
    assert c.name == "the torque applied as commanded (no saturation) of [14.1]" and c.holds is (not over.any())
    ratio = float((np.abs(rd.tau_cmd) / limit).max())
    assert c.value == f"largest |tau commanded| / saturation = {ratio:.3g} ({100 * over.mean():.3g}% of the samples saturate)"
    assert c.t_broken == (float(rd.t[np.flatnonzero(over)[0]]) if over.any() else None) and c.checks == ()


def test_the_saturation_condition_allows_the_rounding_of_the_limit(logs):
    """A command at the limit (within 1e-12 of it: the plant's own clip) is applied as commanded."""
    rd = RunData(V.read_log(logs["ct"]))
    top = np.abs(rd.tau_cmd).max(axis=0)
    rd.params["plant"]["tau_max"] = list(top * (1 - 5e-13))
    assert V.saturation_condition(rd).holds
    rd.params["plant"]["tau_max"] = list(top * (1 - 1e-11))
    c = V.saturation_condition(rd)
    assert not c.holds and c.value.startswith("largest |tau commanded| / saturation = 1 (")


# ---- the run's timing, from its metadata ---------------------------------------------------------------------
def _with_meta(path, **meta):
    log = V.read_log(path)
    info = log.metadata[LC.RUN_INFO]
    for k, v in meta.items():
        if v is None:
            info.pop(k, None)
        else:
            info[k] = v
    return RunData(log)


def test_the_controllers_hold_is_its_period_in_logged_steps(logs):
    assert _with_meta(logs["ct"]).hold_steps == 1
    assert _with_meta(logs["ct"], controller_period_ns="5000000").hold_steps == 5
    assert _with_meta(logs["ct"], controller_period_ns="2400000").hold_steps == 2  # (rounded)
    assert _with_meta(logs["ct"], controller_period_ns="2600000").hold_steps == 3
    assert _with_meta(logs["ct"], controller_period_ns="100000").hold_steps == 1  # (at least one step)
    assert _with_meta(logs["ct"], controller_period_ns="0").hold_steps == 1
    rd = _with_meta(logs["ct"], period_ns=None, controller_period_ns="5000000")
    assert (rd.period_ns, rd.hold_steps) == (0, 1)
    assert _with_meta(logs["ct"], period_ns="", controller_period_ns="3000000").hold_steps == 1
    assert _with_meta(logs["ct"], period_ns="2000000", controller_period_ns="").hold_steps == 1


def test_the_runs_latency_resume_and_planned_duration(logs):
    late = RunData(V.read_log(logs["ct_late"]))
    assert late.actuator_latency_ns == 2_000_000 and RunData(V.read_log(logs["ct"])).actuator_latency_ns == 0
    assert _with_meta(logs["ct"], latency_actuator_ns="1500000").actuator_latency_ns == 1_500_000
    rd = _with_meta(logs["ct"], duration_ns=None)
    assert rd.duration == float(rd.t[-1]) == pytest.approx(0.3)
    assert _with_meta(logs["ct"], duration_ns="0").duration == float(rd.t[-1])
    assert _with_meta(logs["ct"], duration_ns="900000000").duration == 0.9
    for given, resumed in (("", None), ("0", None), (" ", None), ("2000000", 0.002), (None, None)):
        assert _with_meta(logs["ct"], resumed_from_ns=given).resumed_from == resumed


# ---- at rest: a reference that never moves, the start at it -------------------------------------------------
def test_a_still_reference_is_at_rest_with_the_starts_error(logs):
    """(max |e(0)|, max |e'(0)|) where q_d moves by at most 1e-6 rad along the log, None where it moves
    more, for a resumed log, or without an error."""
    rd = RunData(V.read_log(logs["ct"]))
    assert rd.at_rest(rd.e) is None  # (the quintic moves)
    assert rd.at_rest(None) is None
    k = len(rd.t)
    rd.q_d = np.tile([0.3, 0.5], (k, 1))
    rd.q_d[k // 2, 1] += 0.9e-6
    rd.de = np.zeros_like(rd.q)
    rd.de[0] = [0.0, -0.25]
    e = rd.q_d - rd.q
    e[0] = [-0.125, 0.0625]
    assert rd.at_rest(e) == (0.125, 0.25)
    assert rd.at_rest(None) is None  # (a still reference, no error)
    rd.q_d[-1, 0] += 1.1e-6  # (past the last sample: 1.1e-6 from q_d(0))
    assert rd.at_rest(e) is None
    rd.q_d[-1, 0] -= 1.1e-6
    still = rd.q_d.copy()
    rd.q_d[:, 0], rd.q_d[1, 0], rd.q_d[-1, 0] = 0.0, 0.9e-6, -0.9e-6  # (from q_d(0), not q_d(1): 0.9e-6)
    assert rd.at_rest(e) == (0.125, 0.25)
    rd.q_d[1, 0], rd.q_d[-1, 0] = 0.0, 1e-6  # (exactly the floor: still)
    assert rd.at_rest(e) == (0.125, 0.25)
    rd.q_d = still
    rd.resumed_from = 0.1
    assert rd.at_rest(e) is None


def test_a_task_reference_at_rest_reads_the_task_velocity(logs):
    log = V.read_log(logs["task"])
    rd = RunData(log)
    e = np.zeros((len(rd.t), 6))
    assert rd.at_rest(e) is None  # (the move)
    X = log.signals[LC.unit_topic("trajectory", "X_d")]
    X.fields["data"] = np.tile(X.fields["data"][0], (len(X.t_ns), 1))
    dX = log.signals[LC.unit_topic("trajectory", "dX_d")]
    e[0, 2] = -0.02
    rd.dq, rd.q = rd.dq.copy(), rd.q.copy()
    rd.dq[0] = 0.1 * np.arange(1, 8)
    rd.q[1] = rd.q[0] + 0.3
    v0 = rd.plant.jacobian(rd.q[0]) @ rd.dq[0]
    dX.fields["data"] = np.ones_like(dX.fields["data"])
    dX.fields["data"][0] = 3 * v0  # (e'(0) = dX_d(0) - J(q(0)) q'(0) = 2 J q'(0), whatever follows)
    want = float(np.abs(2 * v0).max())
    assert rd.at_rest(e) == (0.02, pytest.approx(want, rel=1e-12)) and want > 0.1
    del log.signals[LC.unit_topic("trajectory", "dX_d")]
    assert rd.at_rest(e) is None


def test_a_field_is_held_at_the_joint_states_and_missing_where_the_log_has_none(logs):
    log = V.read_log(logs["ct"])
    rd = RunData(log)
    topic = LC.unit_topic("trajectory", "ddq_d")
    sig = log.signals[topic]
    at = np.clip(np.searchsorted(sig.t_ns, rd.t_ns, side="right") - 1, 0, None)
    assert np.array_equal(rd.field(topic), sig.fields["data"][at])
    assert rd.field(topic, "effort") is None and rd.field("/nowhere") is None
    sig.t_ns = sig.t_ns[:0]
    sig.fields["data"] = sig.fields["data"][:0]
    assert rd.field(topic) is None


def test_a_gap_is_a_step_longer_than_one_and_a_half_periods(logs):
    rd = RunData(V.read_log(logs["ct"]))
    assert not rd.gap_steps().any() and len(rd.gap_steps()) == len(rd.t) - 1
    rd.t = rd.t.copy()
    rd.t[10:] += 0.00049  # (1.49 periods)
    rd.t[20:] += 0.00052  # (1.52 periods)
    assert list(np.flatnonzero(rd.gap_steps())) == [19]
    rd.h, rd.t = 0.5, np.array([0.0, 0.5, 1.0, 1.75, 2.5 + 2 ** -40])  # (exactly 1.5 periods: not a gap; past it: one)
    assert rd.gap_steps().tolist() == [False, False, False, True]
    rd.t = rd.t[:1]
    assert rd.gap_steps().shape == (0,) and rd.gap_steps().dtype == bool


def test_a_log_without_the_plants_model_is_refused_naming_the_file(logs):
    log = V.read_log(logs["ct"])
    del log.attachments[LC.model_attachment("plant")]
    with pytest.raises(UserError) as err:
        RunData(log)
    assert str(err.value) == (f"{logs['ct']}: the log has no plant model (a generic scenario without `robot:`?): "
                              "nothing to validate") and err.value.file == str(logs["ct"])


@pytest.mark.parametrize("plant", [{}, {"v_eps": 0.002}, None])
def test_a_plant_without_its_friction_switch_keeps_the_robots_friction(logs, plant):
    """The plant's parameters as the block's defaults where the log leaves them out: friction on, v_eps 0
    (the sign), the RK4 substep 0.25 ms."""
    log = V.read_log(logs["puma"])
    params = json.loads(log.attachments[LC.PARAMETERS])
    if plant is None:
        params.pop("plant")
    else:
        params["plant"] = plant
    log.attachments[LC.PARAMETERS] = json.dumps(params).encode()
    rd = RunData(log)
    assert rd.plant.Fv.any() and rd.plant.Fc.any() and rd.h_int == 2.5e-4
    assert rd.v_eps == (plant or {}).get("v_eps", 0.0)


# ---- the joint states as the validator reads them --------------------------------------------------------------
def _js_error(log):
    with pytest.raises(UserError) as err:
        RunData(log)
    assert err.value.file == str(log.path)
    return str(err.value).removeprefix(f"{log.path}: ")


@pytest.mark.parametrize("edit, words", [
    (lambda js: js.fields.pop("velocity"), "/joint_states holds no velocity (its messages name no joint?)"),
    (lambda js: js.fields.update(position=js.fields["position"][:, :1]), "/joint_states holds 1 joints, the robot model has 2"),
    (lambda js: js.fields.update(effort=np.ones((len(js.t_ns), 3))), "/joint_states's effort holds 3 values, not 2"),
    (lambda js: js.t_ns.__setitem__(7, js.t_ns[6]), "/joint_states: message 8 is not later than the one before it "
                                                    "(t = 0.006 s): not one run's samples"),
    (lambda js: js.fields["velocity"].__setitem__((40, 1), np.nan),
     "/joint_states: message 41 has a non-finite velocity in a run that completed")])
def test_joint_states_the_validator_cannot_read_name_the_message(logs, edit, words):
    log = V.read_log(logs["ct"])
    js = log.signals[LC.JOINT_STATES]
    js.t_ns = js.t_ns.copy()
    js.fields = {k: v.copy() for k, v in js.fields.items()}
    edit(js)
    assert _js_error(log) == words


def test_a_run_that_ended_early_may_end_on_a_non_finite_sample(logs):
    log = V.read_log(logs["ct"])
    js = log.signals[LC.JOINT_STATES]
    js.fields = {k: v.copy() for k, v in js.fields.items()}
    js.fields["position"][-1] = np.inf
    assert log.status == "completed" and "non-finite position" in _js_error(log)
    log.run["status"] = "ended_early"
    assert not np.isfinite(RunData(log).q[-1]).any()


def test_two_samples_make_a_period(logs):
    log = V.read_log(logs["ct"])
    js = log.signals[LC.JOINT_STATES]
    js.t_ns = js.t_ns[:2].copy()
    js.fields = {k: v[:2] for k, v in js.fields.items()}
    assert RunData(log).h == pytest.approx(1e-3, rel=1e-12)


def test_a_reference_without_velocity_takes_the_declared_one(logs):
    """A /reference of positions only: dq_d from claims.json's constants (0 without one)."""
    log = V.read_log(logs["ct"])
    del log.signals[LC.REFERENCE].fields["velocity"]
    log.attachments[LC.CLAIMS] = json.dumps({"declared": {}, "sources": {}, "constants": {"dq_d": [1.0, -2.0]}}).encode()
    rd = RunData(log)
    assert np.array_equal(rd.dq_d, np.tile([1.0, -2.0], (len(rd.t), 1)))
    log.attachments[LC.CLAIMS] = json.dumps({"declared": {}, "sources": {}, "constants": {"dq_d": "slow"}}).encode()
    assert _js_error(log) == "the log's claims.json: dq_d is not 2 numbers"


def test_a_declared_acceleration_that_is_not_n_numbers_is_the_logs_fault(logs):
    log = _declared(V.read_log(logs["ct"]), {"q_d": 0.0, "ddq_d": [1.0, 2.0, 3.0]})
    assert RunData(log).ddq_d.shape == (len(log.signals[LC.JOINT_STATES].t_ns), 2)  # (the trajectory's, logged)
    del log.signals[LC.unit_topic("trajectory", "ddq_d")]
    assert _js_error(log) == "the log's claims.json: ddq_d is not 2 numbers"


def test_the_applied_torque_is_the_plants_and_the_commanded_the_controllers(logs):
    """With 2 ms of actuator latency the plant applies each command two periods late: tau is the joint
    states' effort, tau_cmd the controller's command acting over each step (not the applied one)."""
    log = V.read_log(logs["ct_late"])
    rd = RunData(log)
    effort = log.signals[LC.JOINT_STATES].fields["effort"]
    cmd = log.signals[LC.CONTROLLER_TAU]
    assert np.array_equal(rd.tau, effort)
    assert np.array_equal(rd.tau_cmd, cmd.fields["effort"][np.searchsorted(cmd.t_ns, rd.t_ns, side="right") - 1])
    assert np.abs(rd.tau - rd.tau_cmd).max() > 1.0
    assert np.array_equal(rd.tau[3:], rd.tau_cmd[1:-2])  # (two periods late)


def test_a_declared_claims_log_without_the_run_record_reads_as_untimed(logs):
    """No mocosim metadata (a log that declares a passive block only): no law, no period, one step of
    hold, no latency, the planned duration its last sample's time."""
    log = _declared(V.read_log(logs["ct"]), {"q_d": 0.0})
    claims = json.loads(log.attachments[LC.CLAIMS])
    claims["declared"] = {"passive": {"input": "controller.w", "output": "controller.tau", "beta": 0.0}}
    log.attachments[LC.CLAIMS] = json.dumps(claims).encode()
    log.metadata.pop(LC.RUN_INFO)
    params = json.loads(log.attachments[LC.PARAMETERS])
    params["controller"] = {}  # (a block declared passive: no law's gains)
    log.attachments[LC.PARAMETERS] = json.dumps(params).encode()
    rd = RunData(log)
    assert (rd.law, rd.period_ns, rd.hold_steps, rd.actuator_latency_ns, rd.resumed_from) == ("passive", 0, 1, 0, None)
    assert rd.duration == float(rd.t[-1])


def test_each_a_priori_quantity_is_computed_once_per_log_and_arguments_and_is_its_own(logs, monkeypatch):
    """The memo of RunData's a priori quantities: each name and argument its own value (the same as
    computed afresh), computed once however often asked, and kept per instance."""
    rd = RunData(V.read_log(logs["ct"]))
    calls = []
    real = RunData._reference_step
    monkeypatch.setattr(RunData, "_reference_step", lambda self, *a: calls.append(a) or real(self, *a))
    e_s = rd.hold_effect()[0]
    torque, accel = rd.reference_step(), rd.reference_step(True)
    assert (torque, accel) == (real(rd), real(rd, True)) and torque != accel
    assert rd.reference_step() == torque and rd.reference_step(True) == accel and calls == [(False,), (True,)]
    assert rd.hold_effect()[0] is e_s and np.array_equal(e_s, rd._hold_effect()[0])
    other = RunData(V.read_log(logs["ct"]))
    assert other.reference_step() == torque and len(calls) == 3  # (a second log's own)


def test_joint_states_one_nanosecond_apart_are_later():
    """Strictly increasing times are one run's samples, however close (1 ns); equal ones are not."""
    from types import SimpleNamespace

    from mocosim.pipeline.validation.rundata import _check_joint_states

    fields = {"position": np.zeros((3, 2)), "velocity": np.zeros((3, 2))}
    _check_joint_states(SimpleNamespace(topic="/joint_states", fields=fields, t_ns=np.array([0, 1, 2])), 2, "f")
    with pytest.raises(UserError, match="message 3 is not later"):
        _check_joint_states(SimpleNamespace(topic="/joint_states", fields=fields, t_ns=np.array([0, 1, 1])), 2, "f")


@pytest.mark.parametrize("doc, ok", [
    ({"declared": {}}, True), ({"declared": {}, "sources": {"converges": "x"}, "constants": {"q_d": 0.0}}, True),
    ({"declared": []}, False), ({"declared": {}, "sources": ["converges"]}, False),
    ({"declared": {}, "constants": [0.0]}, False), ({"sources": {}}, False),
    ({"declared": {"passive": {"input": "c.s", "output": "c.tau"}}}, True),
    ({"declared": {"passive": {"input": "c.s", "output": "tau"}}}, False),
    ({"declared": {"passive": {"input": "c.s.x", "output": "c.tau"}}}, False),
    ({"declared": {"passive": {"input": 3, "output": "c.tau"}}}, False),
    ({"declared": {"passive": "c.s"}}, False)])
def test_a_claims_declaration_the_validator_reads_or_refuses(doc, ok):
    """claims.json: declared, sources and constants mappings (sources and constants may be left out), a
    passive block's input and output each unit.output; anything else names the log."""
    from types import SimpleNamespace

    from mocosim.pipeline.validation.rundata import declared_claims

    log = SimpleNamespace(attachments={LC.CLAIMS: json.dumps(doc).encode()}, path="d.mcap")
    if ok:
        assert declared_claims(log) == doc
    else:
        with pytest.raises(UserError) as err:
            declared_claims(log)
        assert err.value.file == "d.mcap" and err.value.detail in (
            "the log's claims.json is not a claims declaration",
            "the log's claims.json: passive is not {input: unit.output, output: unit.output}")
    assert declared_claims(SimpleNamespace(attachments={}, path="d.mcap")) is None


def _at(path="l.mcap", **kw):
    from types import SimpleNamespace

    return SimpleNamespace(path=path, **kw)


@pytest.mark.parametrize("meta, scenario, want", [
    ({"latency_actuator_ns": "3000000"}, {"latency": {"actuator": "1ms"}}, 3_000_000),  # (the record first)
    ({"latency_actuator_ns": " "}, {"latency": {"actuator": "2ms"}}, 2_000_000),        # (older logs: the scenario)
    ({}, {"latency": {"actuator": "2ms", "sensor": "1ms"}}, 2_000_000), ({}, {"latency": {"sensor": "1ms"}}, 0),
    ({}, {"latency": "2ms"}, 0), ({}, {}, 0), ({}, {"latency": None}, 0)])
def test_a_runs_latency_from_its_record_or_an_older_logs_scenario(meta, scenario, want):
    from mocosim.pipeline.validation.rundata import _latency_ns

    assert _latency_ns(_at(metadata={LC.RUN_INFO: meta}, scenario=scenario), "actuator") == want


def test_a_latency_that_is_not_a_duration_names_the_log():
    from mocosim.pipeline.validation.rundata import _latency_ns

    with pytest.raises(UserError) as err:
        _latency_ns(_at(metadata={}, scenario={"latency": {"sensor": "soon" * 20}}), "sensor")
    assert (err.value.detail, err.value.file) == (
        f"the log's scenario has latency.sensor = {('soon' * 20)[:40]!r}, not a duration", "l.mcap")


def test_a_channels_width_is_the_models_and_a_required_field_is_there():
    from mocosim.pipeline.validation.rundata import _check_width

    sig = _at(topic="/reference", fields={"position": np.zeros((4, 2))})
    _check_width(sig, "position", 2, "f", required=True)
    _check_width(sig, "velocity", 2, "f")  # (not required: left out is fine)
    with pytest.raises(UserError) as err:
        _check_width(sig, "velocity", 2, "f", required=True)
    assert (err.value.detail, err.value.file) == ("/reference holds no velocity", "f")
    with pytest.raises(UserError) as err:
        _check_width(sig, "position", 3, "f")
    assert (err.value.detail, err.value.file) == ("/reference's position holds 2 values, the robot model has 3 joints",
                                                  "f")


def test_a_log_naming_a_law_not_installed_is_refused_with_the_laws_that_could_not_be_taken(monkeypatch):
    from mocosim.pipeline.validation import rundata

    with pytest.raises(UserError) as err:
        rundata._law_class(_at(), "x" * 60, None)
    errors = rundata.LAWS.errors
    assert (err.value.detail, err.value.file) == (f"the log names an unknown law {'x' * 40!r}" + (
        f" (installed laws that could not be taken: {'; '.join(errors)})" if errors else ""), "l.mcap")
    monkeypatch.setattr(rundata.LAWS, "errors", ["a: broken", "b: old"])
    with pytest.raises(UserError) as err:
        rundata._law_class(_at(), "nope", None)
    assert err.value.detail == "the log names an unknown law 'nope' (installed laws that could not be taken: a: broken; b: old)"
    assert rundata._law_class(_at(), "pd_gravity", None) is rundata.LAWS["pd_gravity"]
    with pytest.raises(UserError, match="has no law and declares no claims"):
        rundata._law_class(_at(), "", {"declared": {}})


def test_a_log_without_a_law_is_judged_by_its_declared_lyapunov_function_or_passive_block():
    """No law: a declared Lyapunov function (text: an entry point) gives its class, with the declared
    gains as parameters; one not installed is refused naming the log; else a declared passive block;
    else (no claims, or neither declared) nothing to validate, naming the log."""
    from mocosim.pipeline.validation import rundata

    cls = rundata._law_class(_at(), "", {"declared": {"lyapunov": "mocosim_pd_feedforward:pd_energy",
                                                      "gains": {"Kp": [1.0, 2.0], "c": 3.0}, "passive": {"x": 1}}})
    assert cls.name == "lyapunov:pd_energy" and {"Kp", "c"} <= {p.name for p in cls.params}
    bare = rundata._law_class(_at(), "", {"declared": {"lyapunov": "mocosim_pd_feedforward:pd_energy"}})
    assert bare.name == "lyapunov:pd_energy" and not {"Kp", "c"} & {p.name for p in bare.params}
    with pytest.raises(UserError) as err:
        rundata._law_class(_at("mine.mcap"), "", {"declared": {"lyapunov": "no.such:fn", "passive": {"x": 1}}})
    assert err.value.file == "mine.mcap" and err.value.detail.startswith("the log's Lyapunov function 'no.such:fn'")
    assert rundata._law_class(_at(), "", {"declared": {"lyapunov": 3, "passive": {"input": "a.b"}}}) is \
        rundata.PassiveBlock
    for claims in (None, {}, {"declared": {"passive": {}}}, {"declared": {"lyapunov": None}}):
        with pytest.raises(UserError) as err:
            rundata._law_class(_at("g.mcap"), "", claims)
        assert (err.value.detail, err.value.file) == (
            "the log has no law and declares no claims (a generic scenario without `claims:`?): nothing to "
            "validate", "g.mcap"), claims


@pytest.mark.parametrize("t_ns, sig_t_ns, want", [
    ([0, 10, 20], [0, 10, 20], [0, 1, 2]),        # (mocosim's logs: each command at its sample's instant)
    ([0, 10, 20], [3, 13, 23], [0, 1, 2]),        # published a little after: the last one sent before t_k+1
    ([0, 10, 20], [0, 10, 25], [0, 1, 2]),        # the last step ends one median step (10 ns) after its start
    ([0, 10, 20], [0, 10, 31], [0, 1, 1]),
    ([0, 10], [0, 15], [0, 1]),                   # two samples: the median of one step
    ([0], [0, 1], [0]), ([0], [0, 0], [1]),       # one sample: its step ends 1 ns after it
    ([0, 10, 20], [50, 60], [0, 0, 0])])          # before the first command: the first
def test_the_command_acting_over_each_step(t_ns, sig_t_ns, want):
    from mocosim.pipeline.validation.rundata import acting

    assert acting(np.array(sig_t_ns), np.array(t_ns)).tolist() == want


def test_a_held_field_is_its_last_sample_at_each_instant():
    """Before the first sample: the first; between samples: the one before; at a sample: it; after the
    last: the last."""
    from mocosim.pipeline.validation.rundata import _held

    sig = _at(t_ns=np.array([10, 20, 30]), fields={"data": np.array([[1.0], [2.0], [3.0]])})
    assert _held(sig, "data", np.array([0, 10, 15, 20, 29, 30, 45, 1000]))[:, 0].tolist() == [1, 1, 1, 2, 2, 3, 3, 3]


def test_a_log_without_a_law_is_judged_by_its_declared_block(logs):
    """A declared passive block and no law in the run's record: judged as the passive block, under its name;
    a record that declares nothing either is refused naming the log."""
    from mocosim.pipeline.validation.rundata import PassiveBlock

    log = V.read_log(logs["ct"])
    log.metadata[LC.RUN_INFO] = {k: v for k, v in log.metadata[LC.RUN_INFO].items() if k != "law"}
    params = json.loads(log.attachments[LC.PARAMETERS])
    params.pop("controller")  # (the computed-torque gains: not a passive block's)
    log.attachments[LC.PARAMETERS] = json.dumps(params).encode()
    log.attachments[LC.CLAIMS] = json.dumps({"declared": {"passive": {"input": "controller.w", "output": "plant.q"}},
                                             "sources": {}, "constants": {}}).encode()
    rd = RunData(log)
    assert rd.law == "passive" and rd.cls is PassiveBlock
    log.attachments[LC.CLAIMS] = json.dumps({"declared": {}}).encode()
    assert _js_error(log).startswith("the log has no law and declares no claims")


def test_a_law_without_an_euler_allowance_is_judged_with_none(logs):
    """PD + gravity's V ([14.11]-[14.16]) has no discretisation allowance of its own: 0 beside the hold's."""
    rd = RunData(V.read_log(logs["puma"]))
    judged = rd.lyapunov()
    assert rd.cls.euler_allowance is None and judged.extra == 0.0
    assert judged.eq and judged.eq == rd.cls.lyapunov(rd.plant, rd.gains, rd.motion()).eq  # (the law's equation)
