"""The validator's adapters from a log to a check, on real runs: no_overshoot of a rest-to-rest motion,
a declared passive block, the redundant arm's self motion, and the words the reports print for a
foreign log's timing. Each verdict and figure is set beside a computation written here from the
log's own signals (the overshoot from q and the trajectory's ends, the integral of input . output
by the rectangle rule, the null-space projector from the SVD)."""
import numpy as np
import pytest

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import adapters as AD
from mocosim.pipeline.validation import validate as V

Q0, GOAL = [0.35, 0.55], [0.9, -0.2]


def _run(tmp_path, cache, doc, name):
    log, res = run_scenario(Scenario(doc, f"<{name}>"), tmp_path, log_path=tmp_path / f"{name}.mcap", cache_dir=cache)
    assert res.completed, res.reason
    return log


def _quintic(omega=20, xi=1.0, latency="0ms", checks=None):
    return {"name": "quintic", "robot": "planar2", "period": "1ms", "duration": 1.5,
            "plant": {"q0": Q0}, "controller": {"law": "computed_torque", "omega": omega, "xi": xi},
            "trajectory": {"kind": "quintic", "q_start": Q0, "q_goal": GOAL, "t_start": 0.1, "T": 0.4},
            "latency": {"actuator": latency, "initial": "first"},
            "checks": checks if checks is not None else {"no_overshoot": {}}}


def _overshoot(log):
    """max over t and the joints of (q - q_goal) sign(D) / |D|, D = q_goal - q_start, floored at 0."""
    rd = V.RunData(V.read_log(log))
    D = np.subtract(GOAL, Q0)
    return max(0.0, float(((rd.q - GOAL) * np.sign(D) / np.abs(D)).max())), rd


@pytest.fixture(scope="module")
def quintic_logs(tmp_path_factory, cache):
    """An exact computed-torque loop (no overshoot) and one with xi = 0.3 and 15 ms of latency (it
    passes its goal)."""
    tmp = tmp_path_factory.mktemp("quintic")
    return (_run(tmp, cache, _quintic(), "exact"),
            _run(tmp, cache, _quintic(xi=0.3, latency="15ms"), "overshooting"))


def test_no_overshoot_judges_the_motion_between_its_ends(quintic_logs):
    exact, over = quintic_logs
    for log, holds in ((exact, True), (over, False)):
        worst, rd = _overshoot(log)
        r = next(c for c in V.validate_log(log).results if c.check == "no_overshoot")
        assert r.passed is holds, r.detail
        assert r.values["worst_overshoot"] == pytest.approx(worst, rel=1e-12, abs=1e-15)
        assert r.margin == pytest.approx(0.01 - worst, rel=1e-12, abs=1e-15)  # the default tolerance: 1 % of the move
        assert r.unit == "fraction of the move" and "tolerance 1%" in r.detail
    worst, rd = _overshoot(over)
    assert worst > 0.02
    j = int(np.argmax(((rd.q - GOAL) * np.sign(np.subtract(GOAL, Q0))).max(axis=0)))
    r = next(c for c in V.validate_log(over).results if c.check == "no_overshoot")
    assert f"(joint {rd.joint_names[j]};" in r.detail
    k = int(np.argmax(((rd.q - GOAL) * np.sign(np.subtract(GOAL, Q0)) / np.abs(np.subtract(GOAL, Q0))).max(axis=1)))
    assert r.t_worst == pytest.approx(rd.t[k], abs=1e-12)


def test_no_overshoot_takes_its_tolerance_and_needs_a_rest_to_rest_motion(quintic_logs, tmp_path, cache):
    _, over = quintic_logs
    worst, _ = _overshoot(over)
    for tol, holds in ((1.01 * worst, True), (0.99 * worst, False)):
        r = next(c for c in V.validate_log(over, rejudge={"no_overshoot.tol": tol}).results if c.check == "no_overshoot")
        assert r.passed is holds and r.margin == pytest.approx(tol - worst, rel=1e-9)
    doc = _quintic()
    doc["trajectory"] = {"kind": "constant", "q_goal": GOAL}
    doc["duration"] = 0.05
    r = next(c for c in V.validate_log(_run(tmp_path, cache, doc, "constant")).results if c.check == "no_overshoot")
    assert r.passed is None and r.detail.endswith("needs a rest-to-rest (quintic) trajectory")


def _passive(dq0, beta=0.0, duration=0.3, tol=None):
    """planar2 under PD regulation, the robot declared passive from Gamma to q_dot (tests/test_declared_claims.py)."""
    claim = {"template": "passive", "input": "plant.dq", "output": "plant.tau_applied", "beta": beta}
    doc = {"period": "1ms", "duration": duration, "robot": "planar2",
           "units": [{"name": "plant", "fmu": {"kind": "plant", "name": "rigid", "robot": "planar2"},
                      "values": {"q0": Q0, "dq0": dq0}},
                     {"name": "ctrl", "fmu": {"kind": "law", "name": "pd_gravity", "robot": "planar2"},
                      "values": {"Kp": [400, 200], "Kd": [80, 30], "q_d": [0.3, 0.5]}}],
           "connections": [{"from": "plant.q", "to": "ctrl.q"}, {"from": "plant.dq", "to": "ctrl.dq"},
                           {"from": "ctrl.tau", "to": "plant.tau"}],
           "claims": {"plant": claim}}
    if tol is not None:
        doc["checks"] = {"passivity": {"tol": tol}}
    return doc


def _by_hand(log):
    """The held block's integral (input averaged over each step, output held) and its tolerance."""
    rd = V.RunData(V.read_log(log))
    y, u = rd.field(LC.PASSIVE_INPUT), rd.field(LC.PASSIVE_OUTPUT)
    y_mid = np.concatenate([0.5 * (y[1:] + y[:-1]), y[-1:]])
    p = np.einsum("ki,ki->k", y_mid, u)
    w = np.concatenate([[0.0], np.cumsum(p[:-1] * np.diff(rd.t))])
    scale = float(np.sum(np.abs(p[:-1]) * np.diff(rd.t)))
    return w, V.PASSIVE_REL * scale + V.PASSIVE_FLOOR, rd


def test_a_declared_passive_blocks_integral_tolerance_and_words(tmp_path, cache):
    log = _run(tmp_path, cache, _passive([2.0, -1.0]), "moving")
    w, tol, rd = _by_hand(log)
    r = next(c for c in V.validate_log(log).results if c.check == "passivity")
    assert r.passed is False and r.values["min_integral"] == pytest.approx(w.min(), rel=1e-9)
    assert r.values["beta"] == 0.0 and r.margin == pytest.approx(w.min() + tol, rel=1e-9)
    assert f"(tolerance {tol:.3g} J)" in r.detail and tol > 1e-9  # the relative part counts, not the floor alone
    assert "the declared block plant.dq -> plant.tau_applied: min over t" in r.detail
    beta = -float(w.min())
    for given, holds in ((beta - 2 * tol, False), (beta, True)):
        r = next(c for c in V.validate_log(_run(tmp_path, cache, _passive([2.0, -1.0], given), f"b{given}")).results
                 if c.check == "passivity")
        assert r.passed is holds and r.values["beta"] == given, r.detail
    told = next(c for c in V.validate_log(_run(tmp_path, cache, _passive([2.0, -1.0], tol=2 * beta), "told")).results
                if c.check == "passivity")
    assert told.passed is True and f"(tolerance {2 * beta:.3g} J)" in told.detail
    with pytest.raises(UserError) as err:  # the declared block's tolerance read as the scenario's checks.passivity.tol
        V.validate_log(log, rejudge={"passivity.tol": "x"})
    assert (err.value.file, err.value.key) == (str(log), "checks.passivity.tol")
    at_rest = _run(tmp_path, cache, _passive([0.0, 0.0]), "rest")
    w, tol, _ = _by_hand(at_rest)
    r = next(c for c in V.validate_log(at_rest).results if c.check == "passivity")
    assert r.passed is True and r.margin == pytest.approx(w.min() + tol, rel=1e-9, abs=1e-15)


def test_a_declared_block_the_log_does_not_hold_is_not_judged(tmp_path, cache):
    log = _run(tmp_path, cache, _passive([2.0, -1.0], duration=0.05), "short")
    declared = {"input": "plant.dq", "output": "plant.tau_applied", "beta": 0.0}
    for missing, words in ((LC.PASSIVE_INPUT, "the log does not hold plant.dq (the block's input)"),
                           (LC.PASSIVE_OUTPUT, "the log does not hold plant.tau_applied (the block's output)")):
        topics = {t for t in V.read_log(log).signals} - {missing}
        rd = V.RunData(V.read_log(log, topics=topics))
        r = V._declared_passivity({}, rd, declared, str(log))
        assert (r.check, r.passed, r.detail) == ("passivity", None, words)
    rd = V.RunData(V.read_log(log))
    u = rd.field(LC.PASSIVE_OUTPUT)
    real = rd.field
    rd.field = lambda topic: real(topic)[:, :1] if topic == LC.PASSIVE_INPUT else u
    r = V._declared_passivity({}, rd, declared, str(log))
    assert (r.check, r.passed, r.detail) == ("passivity", None, "the block's input has 1 elements and its output 2")


def test_the_self_motion_check_reads_the_null_space_velocity(every_check_logs):
    """panda, task-space computed torque: (I - J^+ J) q_dot from the SVD's null-space basis; the check's
    figure is its largest element after t_settle (default 0.75 of the duration, 1.875 s of 2.5 s, when the
    self motion of the move, largest before, is dying out), in rad/s."""
    log = every_check_logs["panda"]
    rd = V.RunData(V.read_log(log))
    vN = []
    for q, dq in zip(rd.q, rd.dq):
        _, sv, Vt = np.linalg.svd(rd.plant.jacobian(q))
        N = Vt[int(np.sum(sv > 1e-10)):].T
        vN.append(np.abs(N @ N.T @ dq).max())
    vN = np.array(vN)
    late = vN[rd.t >= 1.875 - 1e-12].max()
    rep = V.validate_log(log)
    r = next(c for c in rep.results if c.check == "null_space_motion")
    assert r.check == "null_space_motion" and r.unit == "rad/s" and r.passed is bool(late < 1e-2)
    assert r.values["max_error_after_settle"] == pytest.approx(late, rel=1e-6, abs=1e-12)
    assert r.detail.startswith(f"{'holds' if r.passed else 'FAIL'}: max |(I - J^+ J) q_dot| after 1.875 s = "
                               f"{late:.3g} rad/s (joint panda_joint") and " (eps 0.01 rad/s) " in r.detail
    t, derived = rep.derived["self_motion"]
    assert np.allclose(derived, vN, rtol=1e-6, atol=1e-12) and len(t) == len(rd.t)
    for eps, holds in ((1.01 * late, True), (0.99 * late, False)):
        r = next(c for c in V.validate_log(log, rejudge={"null_space_motion.eps": eps}).results
                 if c.check == "null_space_motion")
        assert r.passed is holds
    later = vN[rd.t >= 2.2 - 1e-12].max()
    assert later < 0.8 * late < 0.8 * vN.max()  # the figure depends on t_settle
    r = next(c for c in V.validate_log(log, rejudge={"null_space_motion.t_settle": 2.2}).results
             if c.check == "null_space_motion")
    assert r.values["max_error_after_settle"] == pytest.approx(later, rel=1e-6, abs=1e-12)


FACTS = {"sample_period_s": 0.001, "jitter_std_s": 2.5e-5, "jitter_max_s": 1.2e-4, "gaps": 0.0,
         "longest_gap_s": 0.0}


@pytest.mark.parametrize("facts, words", [
    ({}, ""),
    (FACTS, "sample period 1 ms, jitter 0.025 ms (std; largest 0.12 ms), 0 gap(s)"),
    ({**FACTS, "gaps": 2.0, "longest_gap_s": 0.0123},
     "sample period 1 ms, jitter 0.025 ms (std; largest 0.12 ms), 2 gap(s) (longest 12.3 ms)"),
    ({**FACTS, "command_latency_s": 0.0021},
     "sample period 1 ms, jitter 0.025 ms (std; largest 0.12 ms), 0 gap(s), command-to-state latency ~ 2.1 ms"),
    ({**FACTS, "jitter_std_s": 9.99e-4, "jitter_max_s": 9.99e-3, "command_latency_s": 9.99e-4},  # ms: x 1000 exactly
     "sample period 1 ms, jitter 0.999 ms (std; largest 9.99 ms), 0 gap(s), command-to-state latency ~ 0.999 ms"),
    ({**FACTS, "command_latency_s": float("nan")},
     "sample period 1 ms, jitter 0.025 ms (std; largest 0.12 ms), 0 gap(s), command-to-state latency not "
     "measurable (no command, or no effort that follows it)"),
])
def test_a_foreign_logs_timing_in_words(facts, words):
    assert V.facts_text(facts) == words


def test_the_timing_of_a_bag_and_of_two_lines_in_words():
    """Each part of the line in its place, joined by "; ": the bag's sampling, then each line by name,
    its overruns after its losses."""
    facts = {**FACTS, "actuator_samples": 400.0, "actuator_lost": 0.025, "actuator_delay_min_s": 0.001,
             "actuator_delay_max_s": 0.004, "actuator_delay_mean_s": 0.0025, "actuator_delay_std_s": 0.0005,
             "actuator_overruns": 3.0, "actuator_compute_max_s": 0.0013, "sensor_samples": 2.0, "sensor_lost": 1.0}
    assert V.facts_text(facts) == (
        "sample period 1 ms, jitter 0.025 ms (std; largest 0.12 ms), 0 gap(s); "
        "actuator delay 1 to 4 ms (mean 2.5, std 0.5), 2.5% of 400 samples lost, 3 overrun(s) of the sender's "
        "deadline (compute time up to 1.3 ms); sensor delay none arrived, 100% of 2 samples lost")


def test_the_markdown_report_says_the_timing_and_a_run_that_judged_nothing():
    judged = V.Report("bag", "b.mcap", "completed", facts=dict(FACTS))
    judged.results.append(V.C.CheckResult("converges", True, 0.1, 0.0, "holds: max |e| ..."))
    md = V.to_markdown([judged])
    assert "; sample period 1 ms, jitter 0.025 ms" in md and "holds every check" in md
    nothing = V.Report("nothing", "n.mcap", "completed")
    nothing.results.append(V.C.skipped("converges", "not applicable"))
    md = V.to_markdown([nothing])
    assert f"**{V.NO_CLAIM}**" in md and "**FAIL**" not in md and "sample period" not in md


def _puma_friction(latency="0ms", checks=None):
    """PUMA 560 with its viscous and Coulomb friction under PD + gravity, moving from rest."""
    return {"name": "puma_friction", "robot": "puma560", "period": "1ms", "duration": 0.4,
            "plant": {"q0": [0.0, 0.6, -0.4, 0.0, 0.3, 0.0]},
            "controller": {"law": "pd_gravity", "Kp": [200] * 6, "Kd": [20] * 6},
            "trajectory": {"kind": "constant", "q_goal": [0.3, 0.4, -0.2, 0.2, 0.1, 0.2]},
            "latency": {"actuator": latency, "initial": "first"},
            "checks": checks if checks is not None else {"energy_balance": {}}}


def _energy_by_hand(rd):
    """H - H(0) - (work of tau held over each step - the friction losses by the trapezoid rule), and the
    default tolerance 1e-6 max |H| + 1e-3 sum |loss|, from pinocchio's energies and the model's friction."""
    import pinocchio as pin

    m = rd.plant
    H = np.array([pin.computeKineticEnergy(m.model, m.model.createData(), q, dq)
                  + pin.computePotentialEnergy(m.model, m.model.createData(), q) for q, dq in zip(rd.q, rd.dq)])
    work = np.sum(rd.tau[:-1] * np.diff(rd.q, axis=0), axis=1)
    fp = np.array([m.friction(dq, rd.v_eps) @ dq for dq in rd.dq])
    loss = 0.5 * (fp[1:] + fp[:-1]) * np.diff(rd.t)
    resid = H - H[0] - np.concatenate([[0.0], np.cumsum(work - loss)])
    return resid, 1e-6 * np.abs(H).max() + 1e-3 * np.abs(loss).sum(), loss


def test_energy_balance_counts_the_friction_losses(tmp_path, cache):
    log = _run(tmp_path, cache, _puma_friction(), "friction")
    rd = V.RunData(V.read_log(log))
    resid, tol, loss = _energy_by_hand(rd)
    assert np.abs(loss).sum() > 0.05  # friction takes a real share of the work
    rep = V.validate_log(log)
    r = next(c for c in rep.results if c.check == "energy_balance")
    assert r.passed is True and r.unit == "J"
    assert f"(tolerance {tol:.3g} J)" in r.detail and "split" not in r.detail
    assert r.margin == pytest.approx(tol - np.abs(resid).max(), rel=1e-6, abs=1e-12)
    t, derived = rep.derived["energy_residual"]
    assert np.allclose(derived, resid, rtol=1e-9, atol=1e-9 * tol) and len(t) == len(rd.t)
    # without the losses the identity is off by what friction took
    assert np.abs(resid + np.concatenate([[0.0], np.cumsum(loss)])).max() > 10 * tol
    told = next(c for c in V.validate_log(log, rejudge={"energy_balance.tol": 0.5 * np.abs(resid).max()}).results
                if c.check == "energy_balance")
    assert told.passed is False


def test_energy_balance_says_where_it_split_the_step(tmp_path, cache):
    log = _run(tmp_path, cache, _puma_friction("0.5ms"), "split")
    r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
    assert r.passed is True and r.detail.endswith(" (each step split at the torque's arrival, 0.5 ms after its start)")
    assert r.detail.startswith("holds: max |H(t) - H(0) - (work in - friction losses)|")


def _reports():
    judged = V.Report("judged", "j.mcap", "completed", scenario="s.yaml", overrides={"controller.omega": 20},
                      facts=dict(FACTS))
    judged.results += [V.C.CheckResult("converges", True, 0.25, 1.0, "holds: ...", {"max_error_after_settle": 0.1},
                                       "rad", None, "[14.25]"),
                       V.C.CheckResult("bounded", False, -0.5, 2.0, "FAIL: tau beyond", {}, "1", 1.5, "model")]
    nothing = V.Report("nothing", "n.mcap", "completed")
    nothing.results += [V.C.skipped("converges", "not applicable: the reference moves"), V.C.skipped("bounded", "n/a")]
    return judged, nothing


def test_a_run_that_judged_nothing_is_a_failing_junit_testcase():
    """As a CI server counts it: the run's testsuite gets one more testcase, claims_judged, failed with the
    reason (checked by a JUnit consumer, junitparser, and against the JUnit schema)."""
    import junitparser
    import xmlschema

    from conftest import HERE

    judged, nothing = _reports()
    xml = V.to_junit([judged, nothing])
    xmlschema.XMLSchema(str(HERE / "data" / "junit.xsd")).validate(xml)
    suites = {s.name: s for s in junitparser.JUnitXml.fromstring(xml.encode())}
    a, b = suites["mocosim.validate.judged"], suites["mocosim.validate.nothing"]
    assert (a.tests, a.failures, a.skipped) == (2, 1, 0)
    assert (b.tests, b.failures, b.skipped) == (3, 1, 2)
    case = next(c for c in b if c.name == "claims_judged")
    assert {c.classname for c in b} == {"mocosim.validate.nothing"}  # the run's name, as its other testcases'
    (failure,) = case.result
    assert isinstance(failure, junitparser.Failure) and failure.type == "no claim judged" and failure.message == V.NO_CLAIM
    assert not any(c.name == "claims_judged" for c in a)
    top = junitparser.JUnitXml.fromstring(xml.encode())
    assert (top.tests, top.failures) == (5, 2)


def test_the_json_report_round_trips_what_was_judged_and_the_timing():
    import json

    judged, nothing = _reports()
    objs = json.loads(V.to_json([judged, nothing]))
    assert [o["judged"] for o in objs] == [1, 0]  # (bounded, the model's condition, is not a claim)
    assert [o["passed"] for o in objs] == [False, False]
    assert objs[0]["facts"] == FACTS and objs[1]["facts"] == {}
    back = V.report_from_dict(objs[0])
    assert back.facts == FACTS and back.judged == 1 and back.overrides == {"controller.omega": 20}
    assert [c.passed for c in back.results] == [True, False] and back.results[0].values == {"max_error_after_settle": 0.1}
    old = dict(objs[1])
    del old["facts"]  # a report written before the timing facts: none
    assert V.report_from_dict(old).facts == {}
    nan = json.loads(V.to_json([nothing]))[0]
    assert nan["checks"][0]["margin"] is None and np.isnan(V.report_from_dict(nan).results[0].margin)


def test_the_text_report_heads_each_log_with_its_timing_and_a_run_that_judged_nothing():
    judged, nothing = _reports()
    head_a, head_b = (V.table([r]).splitlines()[0] for r in (judged, nothing))
    assert head_a == ("judged: log j.mcap; scenario s.yaml; overrides controller.omega=20; run completed; "
                      + V.facts_text(FACTS))
    assert head_b == f"nothing: log n.mcap; scenario ?; overrides none; run completed; {V.NO_CLAIM}"


# ---- every setting a check reads, and the checks that cannot judge a law ------------------------------------
_ALL = {c: {} for c in V.CHECKS}


def _planar(law: dict, name: str) -> dict:
    return {"name": name, "robot": "planar2", "period": "1ms", "duration": 0.6, "plant": {"q0": Q0},
            "controller": law, "trajectory": {"kind": "quintic", "q_start": Q0, "q_goal": GOAL, "t_start": 0.1, "T": 0.4},
            "checks": _ALL}


@pytest.fixture(scope="module")
def every_check_logs(tmp_path_factory, cache):
    """planar2 on a quintic move with every check asked for: computed torque, Slotine and Li's adaptive
    law (a 20 % model error: its block B3 is judged), PID (no Lyapunov function), and the PUMA 560
    under Wen's [14.73] from its home on a move (the chapter gives it no Lyapunov function: it says
    why), each 0.6 s (the PUMA's 0.2 s), and the panda's task-space computed torque for its self motion
    (2.5 s); every reference moves, from the scenarios' own start."""
    tmp = tmp_path_factory.mktemp("every_check")
    wen = {"name": "wen", "robot": "puma560", "period": "1ms", "duration": 0.2,
           "controller": {"law": "lyapunov_wen", "variant": 73},  # from the robot's home, a moving reference
           "trajectory": {"kind": "quintic", "q_goal": [0.2, 0.9, 2.9, 0.1, 0.6, 0.1], "T": 0.2},
           "checks": _ALL}
    import yaml

    from conftest import HERE

    panda = yaml.safe_load((HERE.parent / "scenarios" / "panda_task_computed_torque.yaml").read_text())
    panda["duration"], panda["checks"] = 2.5, {"null_space_motion": {}}  # the move ends at 1.7 s
    return {"ct": _run(tmp, cache, _planar({"law": "computed_torque", "omega": 20, "xi": 1.0}, "ct"), "ct"),
            "adaptive": _run(tmp, cache, _planar({"law": "adaptive_slotine_li", "model": {"param_error": 0.2}},
                                                 "adaptive"), "adaptive"),
            "pid": _run(tmp, cache, _planar({"law": "pid"}, "pid"), "pid"),
            "wen": _run(tmp, cache, wen, "wen"), "panda": _run(tmp, cache, panda, "panda")}


# (log, check, setting): every numeric setting of every check, on a log where the check reads it
_SETTINGS = [("ct", c, o) for c in ("lyapunov_nonincreasing", "vdot_bound") for o in ("factor", "budget", "abs_tol")] + [
    ("ct", "converges", "eps"), ("ct", "converges", "t_settle"), ("ct", "exponential_rate", "rate"),
    ("ct", "exponential_rate", "t_from"), ("ct", "exponential_rate", "floor"), ("ct", "error_dynamics", "tol"),
    ("ct", "error_dynamics", "factor"), ("ct", "error_dynamics", "floor"), ("ct", "energy_balance", "tol"),
    ("ct", "bounded", "tau"), ("ct", "bounded", "e"), ("ct", "no_overshoot", "tol"),
    ("adaptive", "passivity", "tol"), ("adaptive", "passivity", "budget"), ("adaptive", "passivity", "abs_tol"),
    ("panda", "null_space_motion", "eps"), ("panda", "null_space_motion", "t_settle")]


@pytest.mark.parametrize("log, check, setting", _SETTINGS)
def test_a_setting_that_is_not_a_number_names_the_log_and_the_key(every_check_logs, log, check, setting):
    """`validate --set checks.<check>.<setting>=x`: exit 2's UserError names the log and the key, for
    every numeric setting the check reads (a setting read under another name would pass silently)."""
    path = every_check_logs[log]
    with pytest.raises(UserError) as err:
        V.validate_log(path, rejudge={f"{check}.{setting}": "x"})
    assert (err.value.file, err.value.key, err.value.detail) == (str(path), f"checks.{check}.{setting}",
                                                                 "expected a number, got 'x'")


def _result(path, check):
    return next(c for c in V.validate_log(path).results if c.check == check)


def test_checks_that_cannot_judge_a_law_say_why(every_check_logs):
    """A check the law has no statement for is not judged, under its own name, with the reason: no
    block passivity statement (computed torque), no null space on 2 or 6 joints, no Lyapunov function
    (PID), the chapter's own reason for Wen's [14.73]."""
    from mocosim.controllers.registry import LAWS

    logs = every_check_logs
    for path, check, detail in (
            (logs["ct"], "passivity", "no block passivity statement for law 'computed_torque'"),
            (logs["ct"], "null_space_motion", "the robot has 2 joints: no null space of a 6-row task Jacobian"),
            (logs["wen"], "null_space_motion", "the robot has 6 joints: no null space of a 6-row task Jacobian"),
            (logs["pid"], "lyapunov_nonincreasing", "no Lyapunov function and V_dot for law 'pid'"),
            (logs["pid"], "vdot_bound", "no Lyapunov function and V_dot for law 'pid'"),
            (logs["wen"], "lyapunov_nonincreasing", LAWS["lyapunov_wen"].no_lyapunov),
            (logs["wen"], "vdot_bound", LAWS["lyapunov_wen"].no_lyapunov)):
        r = _result(path, check)
        assert (r.check, r.passed, r.detail) == (check, None, detail), (path.name, check)


def test_a_law_whose_block_statement_gives_nothing_is_not_judged(every_check_logs):
    """A law (a user's, say) whose passive_block returns None on a run: passivity not judged, with the
    law's name; the adaptive law's own block on the same log is judged."""
    rd = V.RunData(V.read_log(every_check_logs["adaptive"]))
    lyap = rd.lyapunov()
    r = V._block_passivity({}, rd, lyap, "<p>")
    assert r.check == "passivity" and r.passed is True
    rd.cls = type("Silent", (rd.cls,), {"passive_block": classmethod(lambda cls, model, g, s: None)})
    r = V._block_passivity({}, rd, lyap, "<p>")
    assert (r.check, r.passed, r.detail) == ("passivity", None, "no block passivity statement for law "
                                                                "'adaptive_slotine_li'")


def test_the_lyapunov_checks_carry_their_budget_unit_and_the_holds_share(every_check_logs):
    """lyapunov_nonincreasing on the adaptive run: the run's a priori budget (_lyapunov_budget), V in J,
    each step's allowance V_k + tol_k from the hold's bound (the adaptation's Euler step added) and the
    V(0) floor, and the hold's share of the worst increase in words; vdot_bound's budget and unit."""
    path = every_check_logs["adaptive"]
    rd = V.RunData(V.read_log(path))
    lyap = rd.lyapunov()
    budget, _ = V._lyapunov_budget({}, rd, lyap.V, str(path), "lyapunov_nonincreasing")
    zoh = rd.zoh_tolerance(lyap.y) + lyap.extra
    assert np.ndim(lyap.extra) == 1 and np.max(lyap.extra) > 0  # Slotine and Li's Euler step allowance
    tol = np.minimum(zoh + 1e-12 + 1e-9 * abs(float(lyap.V[0])), budget)
    report = V.validate_log(path)
    r = next(c for c in report.results if c.check == "lyapunov_nonincreasing")
    assert r.unit == "J" and r.values["budget"] == pytest.approx(budget, rel=1e-12)
    np.testing.assert_allclose(r.values["allowed"], lyap.V[:-1] + tol, rtol=1e-12, atol=0)
    kmax = int(np.argmax(np.diff(lyap.V)))
    assert f"the zero-order hold explains up to {min(zoh[kmax], r.values['worst_increase']):.3g}" in r.detail
    vd = next(c for c in report.results if c.check == "vdot_bound")
    assert vd.unit == "J" and vd.values["budget"] == pytest.approx(budget, rel=1e-12)


# ---- edges of the adapters: the run's duration, a log without a period, the floor of V(0) ------------------
def test_the_default_settling_time_is_a_share_of_the_planned_duration(every_check_logs):
    """converges' t_settle defaults to half the run's planned duration (its metadata's duration_ns; a run
    ended early has a shorter log), to half the log's length when the log does not say."""
    log = V.read_log(every_check_logs["ct"])
    meta = log.metadata[LC.RUN_INFO]
    assert int(meta["duration_ns"]) == 600_000_000 and V.RunData(log).duration == 0.6
    end = float(V.RunData(log).t[-1])  # (0.6 but for the rounding of the stamps' ns to s)
    for given, duration in (("1000000000", 1.0), (None, end), ("0", end)):
        if given is None or given == "0":
            meta.pop("duration_ns", None)
        else:
            meta["duration_ns"] = given
        rd = V.RunData(log)
        assert rd.duration == duration
        r = AD._converges("converges", {}, rd, None, rd.e, "<f>")
        assert f" after {0.5 * duration:.4g} s " in r.detail, r.detail


def test_a_log_without_a_period_balances_its_energy_without_a_split_step(every_check_logs):
    """energy_balance splits each step at the torque's arrival only for a latency that is not a whole
    number of periods: a log without a period (period_ns 0) has none, and gets the unsplit balance."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    whole = AD._energy_balance("energy_balance", {}, rd, None, rd.e, "<f>")
    rd.period_ns = 0
    r = AD._energy_balance("energy_balance", {}, rd, None, rd.e, "<f>")
    assert (r.passed, r.detail) == (whole.passed, whole.detail) and "split" not in r.detail


def test_a_tau_law_bounds_its_hold_by_the_commanded_torque_alone(every_check_logs):
    """zoh_tolerance's u is the commanded torque for a law that holds tau, even where the log's
    /controller/tau also carries some other field; w (the controller's output) for computed torque."""
    y = None
    for name, held in (("pid", "tau"), ("ct", "w")):
        log = V.read_log(every_check_logs[name])
        rd = V.RunData(log)
        assert rd.cls.held_input == held
        y = np.ones_like(rd.q)
        u = rd.tau_cmd if held == "tau" else rd.field(LC.unit_topic("controller", "w"))
        sig = log.signals[LC.CONTROLLER_TAU]
        sig.fields["data"] = 7.0 * np.ones_like(sig.fields["effort"])  # (a crafted field)
        want = np.diff(rd.t) * np.sqrt(rd.q.shape[1]) * np.linalg.norm(np.diff(u, axis=0), axis=1)
        np.testing.assert_allclose(rd.zoh_tolerance(y), want, rtol=1e-12, atol=0)
        assert want.max() > 0


@pytest.mark.parametrize("gam, hold, d_ref", [
    ([[0.0]], 1, 0.0), ([[0.0], [1.0]], 1, 1.0), ([[0.0], [1.0]], 5, 1.0), ([[0.0], [1.0], [3.0]], 1, 2.0),
    ([[0.0], [1.0], [3.0]], 2, 3.0), ([[0.0], [1.0], [3.0]], 5, 3.0), ([[0.0], [1.0], [3.0], [3.5]], 2, 3.0)])
def test_the_reference_step_is_the_largest_change_over_the_hold(every_check_logs, gam, hold, d_ref):
    """d_ref (error space: of w = q_d'') is max_k |w_{k+m} - w_k| over the controller's hold of m steps,
    m cut to the log's length; 0 for a single sample."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    torque = rd._reference_step(error_space=False)
    assert rd._reference_step() == torque != rd._reference_step(error_space=True)  # (the torque's by default)
    rd.ddq_d, rd.hold_steps = np.array(gam), hold
    assert rd._reference_step(error_space=True) == d_ref


@pytest.mark.parametrize("rise, holds", [(5e-10, True), (1.5e-9, False)])
def test_the_lyapunov_floor_is_relative_to_v_at_the_start(every_check_logs, rise, holds):
    """Each step may add 1e-12 + 1e-9 V(0) to V beyond the hold's bound (the rounding of V): a rise of
    5e-10 after V falls from 1 to 1e-3 passes (V(0) = 1 sets the floor), one of 1.5e-9 does not."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    lyap = rd.lyapunov()
    Vc = np.full(len(rd.t), 1e-3)
    Vc[0], Vc[2:] = 1.0, 1e-3 + rise
    crafted = lyap._replace(V=Vc, y=np.zeros_like(lyap.y), extra=0.0)
    r = AD._lyapunov_nonincreasing("lyapunov_nonincreasing", {}, rd, crafted, rd.e, "<f>")
    assert r.passed is holds, r.detail


def test_a_log_without_trajectory_parameters_has_no_rest_to_rest_motion(every_check_logs):
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    assert AD._no_overshoot("no_overshoot", {}, rd, None, rd.e, "<f>").passed is not None
    del rd.params["trajectory"]
    r = AD._no_overshoot("no_overshoot", {}, rd, None, rd.e, "<f>")
    assert (r.passed, r.detail) == (None, "needs a rest-to-rest (quintic) trajectory")


def test_the_validator_judges_the_log_it_is_given(every_check_logs, tmp_path):
    """validate_log(path, log): the log read already is the one judged (the path only names it)."""
    log = V.read_log(every_check_logs["ct"])
    rep = V.validate_log(tmp_path / "elsewhere.mcap", log=log)
    assert rep.path == str(tmp_path / "elsewhere.mcap") and rep.status == "completed" and rep.judged > 0


def test_the_runs_figures_are_the_checks_own_and_the_runs(every_check_logs):
    """summary.csv's figures: the worst increase of V (lyapunov_nonincreasing's own, else the largest
    step of V), max |e| over the second half of the run, the RMS torque, the run's wall time."""
    log = V.read_log(every_check_logs["ct"])
    rd = V.RunData(log)
    lyap = rd.lyapunov()
    rep = V.validate_log(every_check_logs["ct"])
    ly = next(c for c in rep.results if c.check == "lyapunov_nonincreasing")
    m = rep.metrics
    assert m["worst_V_increase"] == ly.values["worst_increase"]
    half = rd.t >= 0.3 - 1e-12  # (0.6 s: the second half from 0.3 s)
    assert m["max_error_after_half"] == float(np.abs(rd.e[half]).max()) != float(np.abs(rd.e[~half]).max())
    assert m["rms_torque"] == pytest.approx(float(np.sqrt(np.mean(rd.tau ** 2))), rel=1e-12)
    assert m["wall_s"] == float(log.run["wall_s"]) > 0
    off = V.validate_log(every_check_logs["ct"], rejudge={"lyapunov_nonincreasing": False})
    assert off.metrics["worst_V_increase"] == float(np.diff(lyap.V).max())
    del log.run["wall_s"]
    assert np.isnan(V.validate_log(every_check_logs["ct"], log=log).metrics["wall_s"])


def test_a_log_the_validator_cannot_judge_says_why_naming_the_file(every_check_logs):
    from mocosim.pipeline.errors import UserError

    path = every_check_logs["ct"]
    for edit, words in (
            (lambda g: g.metadata.pop(LC.RUN_INFO), "not a mocosim log (missing its mocosim metadata record): "
                                                   "nothing to validate"),
            (lambda g: g.metadata[LC.RUN_INFO].update(law=""), "the log has no law and no declared claims with the "
             "plant's model (a generic scenario without `robot:` and `claims:`?): nothing to validate"),
            (lambda g: g.attachments.pop(LC.model_attachment("plant")), "the log has no law and no declared claims "
             "with the plant's model (a generic scenario without `robot:` and `claims:`?): nothing to validate")):
        log = V.read_log(path)
        edit(log)
        with pytest.raises(UserError) as err:
            V.validate_log(path, log=log)
        assert (err.value.file, err.value.detail) == (str(path), words)
    log = V.read_log(path)
    log.metadata[LC.RUN_INFO]["overrides"] = "[1, 2]"  # JSON, not an object: no overrides listed
    assert V.validate_log(path, log=log).overrides == {}


# ---- bounded: the commanded torque against the limits, |e|, the parameter error ---------------------------------
def _bounded(rd, opts=None, lyap=None, e=None):
    return AD._bounded("bounded", opts or {}, rd, lyap, rd.e if e is None else e, "<f>")


def _first_over(t, x, bound):
    """The first t at which any |x_j| > bound_j, None when none is."""
    over = np.flatnonzero((np.abs(x) > bound).any(axis=1))
    return float(t[over[0]]) if len(over) else None


@pytest.mark.parametrize("sat, robot", [([30.0, 8.0], [np.inf, np.inf]), ([30.0, 8.0], [20.0, 100.0]),
                                        ([1e6, 0.0], [np.inf, np.inf]), ([0.0, 0.0], [40.0, np.inf]),
                                        ([1e6, 0.5], [np.inf, np.inf])])
def test_bounded_judges_the_commanded_torque_per_joint_against_its_limit(every_check_logs, sat, robot):
    """The limit of joint j: the smaller of the plant's saturation (0: none) and the robot's own; 1e4 N m
    where neither is given. The worst ratio |tau_cmd| / limit over the run and the joints is the verdict,
    its joint and time the detail's, the first sample over a limit the violation's time."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.params["plant"]["tau_max"], rd.plant.tau_max = sat, np.array(robot)
    limit = np.array([min(s if s > 0 else np.inf, r) for s, r in zip(sat, robot)])
    limit[~np.isfinite(limit)] = 1e4
    ratio = np.abs(rd.tau_cmd) / limit
    k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
    worst = float(ratio[k, j])
    assert worst > float(np.abs(rd.e).max()) / np.pi  # (the torque is the worst signal)
    r = _bounded(rd)
    assert r.passed is (worst <= 1.0) and r.margin == pytest.approx(1.0 - worst, rel=1e-12, abs=1e-15)
    assert r.values == {"worst_ratio": pytest.approx(worst, rel=1e-12)} and r.t_worst == rd.t[k]
    assert f"|tau commanded| / limit (joint {rd.joint_names[j]}) at {100 * worst:.1f}% of its bound" in r.detail
    assert r.t_first == _first_over(rd.t, rd.tau_cmd, limit)
    assert (r.t_first is None) is (worst <= 1.0)


def test_bounded_takes_one_torque_bound_for_every_joint_when_given(every_check_logs):
    """tau: one bound [N m] for every joint, over the limits; the default 1e4 N m for a robot without any."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    top = float(np.abs(rd.tau_cmd).max())
    rd.params["plant"]["tau_max"] = [30.0, 8.0]  # (the bound replaces them)
    for opts, bound in (({"tau": top / 0.7}, top / 0.7), ({"tau": 0.5 * top}, 0.5 * top)):
        r = _bounded(rd, opts)
        assert r.values["worst_ratio"] == pytest.approx(top / bound, rel=1e-12) and r.passed is (top <= bound)
        assert "largest |tau commanded| (joint joint1)" in r.detail or "bound: |tau commanded| (joint joint1)" in r.detail
        assert r.t_first == _first_over(rd.t, rd.tau_cmd, np.full(2, bound))
    rd.params["plant"]["tau_max"] = [0.0, 0.0]
    r = _bounded(rd)
    assert r.values["worst_ratio"] == pytest.approx(top / 1e4, rel=1e-12) and "|tau commanded| (joint" in r.detail


@pytest.mark.parametrize("share", [0.9, 1.25])
def test_bounded_judges_the_error_against_its_bound(every_check_logs, share):
    """|e| against e (pi rad by default): the worst signal when its share of the bound is the largest."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    top = float(np.abs(rd.e).max())
    assert _bounded(rd).values["worst_ratio"] == pytest.approx(float(np.abs(rd.tau_cmd).max()) / 1e4, rel=1e-12)
    r = _bounded(rd, {"e": top / share})
    assert r.values["worst_ratio"] == pytest.approx(share, rel=1e-12) and r.passed is (share <= 1.0)
    assert "|e| (joint " in r.detail and r.t_first == _first_over(rd.t, rd.e, np.full(2, top / share))
    k = int(np.argmax(np.abs(rd.e).max(axis=1)))
    assert r.t_worst == rd.t[k]
    crafted = rd.e.copy()
    crafted[:] = 0.0
    crafted[3, 1] = 0.99 * np.pi  # (no setting: the bound is pi)
    r = _bounded(rd, e=crafted)
    assert r.values["worst_ratio"] == pytest.approx(0.99, rel=1e-12) and r.t_worst == rd.t[3] and r.passed


def test_bounded_holds_the_adaptive_parameter_error_to_v_at_the_start(every_check_logs):
    """Slotine and Li's law: 1/2 chi~^T F chi~ (chi~ = chi - chi_hat, F = 1/gamma on the adapted entries)
    at most V(0) plus the Lyapunov budget; without a Lyapunov function |chi_hat| against the chi setting
    (1e3 (1 + max |chi|) by default)."""
    from mocosim.controllers.adaptive import parameter_weights

    rd = V.RunData(V.read_log(every_check_logs["adaptive"]))
    lyap = rd.lyapunov()
    chi_hat = rd.field(LC.unit_topic("controller", "chi_hat"))[:len(rd.t)]
    tilde = rd.plant.chi() - chi_hat
    F = parameter_weights(rd.gains, rd.plant.n)
    energy = np.array([0.5 * float(x @ (F * x)) for x in tilde])
    budget, _ = AD._lyapunov_budget({}, rd, lyap.V, "<f>", "bounded")
    share = float(energy.max()) / (abs(float(lyap.V[0])) + budget)
    assert 0.5 < share <= 1.0  # (the parameter error is the worst signal, and within its bound)
    r = _bounded(rd, lyap=lyap)
    assert r.values["worst_ratio"] == pytest.approx(share, rel=1e-13) and r.passed
    crafted = lyap._replace(V=lyap.V.copy())
    crafted.V[1] *= 0.9  # (the bound is V at the start)
    assert _bounded(rd, lyap=crafted).values["worst_ratio"] == pytest.approx(share, rel=1e-13)
    assert r.t_worst == rd.t[int(np.argmax(energy))] and "1/2 chi~^T F chi~ against V(0)" in r.detail
    r = _bounded(rd)  # no Lyapunov function
    top = float(np.abs(chi_hat).max())
    default = 1e3 * (1 + float(np.abs(rd.plant.chi()).max()))
    assert r.values["worst_ratio"] == pytest.approx(max(top / default, float(np.abs(rd.tau_cmd).max()) / 1e4),
                                                    rel=1e-12)
    r = _bounded(rd, {"chi": top / 0.8})
    assert r.values["worst_ratio"] == pytest.approx(0.8, rel=1e-12)
    assert r.detail.startswith("holds: largest |chi_hat| at 80.0% of its bound (t = ")
    rd.tau_cmd = np.zeros_like(rd.tau_cmd)  # (the default bound alone)
    assert _bounded(rd, e=np.zeros_like(rd.e)).values["worst_ratio"] == pytest.approx(top / default, rel=1e-12)
    from mocosim.pipeline.errors import UserError

    with pytest.raises(UserError) as err:
        _bounded(rd, {"chi": "big"})
    assert (err.value.file, err.value.key) == ("<f>", "checks.bounded.chi")


# ---- error_dynamics: the run against the ideal sampled loop, within a share of the hold's own effect -------------
def _crafted_hold(rd, hold=1e-4, dev=0.0, at=(20, 1), n=None):
    """rd's hold_effect made (e_s, e*, e, e'): the ideal loop off the chapter's solution by `hold` at
    sample 10 of coordinate 0, the run off the ideal loop by `dev` at `at`."""
    n = rd.q.shape[1] if n is None else n
    e_star = np.zeros((len(rd.t), n))
    e_s = e_star.copy()
    e_s[10, 0] = hold
    e_run = e_s.copy()
    e_run[at] += dev
    rd.hold_effect = lambda: (e_s, e_star, e_run, np.zeros_like(e_s))
    return e_s, e_star, e_run


def _error_dynamics(rd, opts=None):
    return AD._error_dynamics("error_dynamics", opts or {}, rd, None, None, "<f>")  # (e: unused)


@pytest.mark.parametrize("opts, tol", [({}, 0.5 * 1e-4 + 1e-8), ({"factor": 2.0, "floor": 1e-6}, 2e-4 + 1e-6),
                                       ({"factor": 2.0}, 2e-4 + 1e-8), ({"floor": 1e-6}, 0.5e-4 + 1e-6),
                                       ({"tol": 3e-5}, 3e-5), ({"tol": 3e-5, "factor": 9.0}, 3e-5)])
def test_error_dynamics_allows_a_share_of_the_holds_effect_and_a_floor(every_check_logs, opts, tol):
    """max |e - e_s| <= factor H + floor, H = max |e_s - e*| (factor 0.5 and floor 1e-8 by default; tol:
    an absolute tolerance instead, whatever the factor): a deviation just inside passes, just outside fails,
    at its sample and joint."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    for dev, holds in ((tol * (1 - 1e-6), True), (tol * (1 + 1e-6), False)):
        _crafted_hold(rd, dev=dev)
        r = _error_dynamics(rd, opts)
        assert r.passed is holds and r.margin == pytest.approx(tol - dev, rel=1e-9, abs=1e-18), r.detail
        assert r.values == {"max_deviation": pytest.approx(dev, rel=1e-12), "hold_effect": pytest.approx(1e-4, rel=1e-12),
                            "deviation_from_chapter": pytest.approx(max(dev, 1e-4), rel=1e-12),
                            "tolerance": pytest.approx(tol, rel=1e-12)}
        assert r.t_worst == rd.t[20] and f"[14.25] {dev:.3g} rad (joint {rd.joint_names[1]})" in r.detail
        assert r.t_first == (None if holds else rd.t[20]) and r.unit == "rad"


def test_error_dynamics_is_judged_up_to_a_logs_first_gap(every_check_logs):
    """The ideal loop cannot follow the run across a gap (a step longer than GAP periods): the samples
    after the first one are not judged, and the detail says where it stopped."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.t = rd.t.copy()
    rd.t[30:] += 0.01  # (the step from sample 29 to 30: 11 periods)
    rd.t[200:] += 0.01  # (a second gap)
    for at, holds in ((29, False), (30, True), (250, True)):
        _crafted_hold(rd, dev=1.0, at=(at, 0))
        r = _error_dynamics(rd)
        assert r.passed is holds, (at, r.detail)
        assert r.detail.endswith(f"; judged up to the log's first gap, at t = {rd.t[29]:.4g} s")
        assert r.detail.startswith("FAIL: max deviation from the ideal sampled loop of [14.25] 1 rad" if not holds else
                                   "holds: max deviation from the ideal sampled loop of [14.25] ")
    rd.t[30:] -= 0.01 - 0.0004  # (1.4 periods: not a gap)
    rd.t[200:] -= 0.01
    _crafted_hold(rd, dev=1.0, at=(250, 0))
    r = _error_dynamics(rd)
    assert r.passed is False and "gap" not in r.detail and r.t_worst == rd.t[250]


def test_error_dynamics_says_which_laws_and_references_it_cannot_judge(every_check_logs):
    from mocosim.controllers.computed_torque import ComputedTorquePosition

    rd = V.RunData(V.read_log(every_check_logs["pid"]))
    r = _error_dynamics(rd)
    assert (r.check, r.passed, r.detail) == ("error_dynamics", None, "needs a computed-torque law")
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.joint_ref = False
    r = _error_dynamics(rd)
    assert (r.check, r.passed, r.detail) == ("error_dynamics", None, "needs the joint reference (/reference)")
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.cls = ComputedTorquePosition  # (its [14.30] on a moving reference)
    r = _error_dynamics(rd)
    assert (r.check, r.passed, r.detail) == ("error_dynamics", None, "[14.30] is checked for a constant q_d (regulation) only")
    rd.q_d = np.broadcast_to(rd.q_d[-1], rd.q_d.shape).copy()
    _crafted_hold(rd, dev=1.0)
    r = _error_dynamics(rd)
    assert r.passed is False and "ideal sampled loop of [14.30] 1 rad (joint" in r.detail
    rd.q_d = rd.q_d[:1]  # (a reference of one sample: constant)
    assert _error_dynamics(rd).passed is False


def test_error_dynamics_of_a_task_law_is_the_position_error_per_axis(every_check_logs):
    rd = V.RunData(V.read_log(every_check_logs["panda"]))
    assert rd.cls.error_scheme == "task"
    for j, axis in enumerate("xyz"):
        _crafted_hold(rd, dev=2e-3, at=(40, j), n=3)
        r = _error_dynamics(rd)
        assert r.passed is False and r.unit == "m" and r.t_worst == rd.t[40]
        assert f"ideal sampled loop of [14.36] (position) 0.002 m (axis {axis}) at t = " in r.detail
    assert "tolerance 0.5 x the hold's effect 0.0001 m + 1e-08 m" in r.detail
    field = rd.field
    rd.field = lambda topic: None if topic in (LC.unit_topic("trajectory", "X_d"),
                                               LC.unit_topic("trajectory", "ddX_d")) else field(topic)
    assert _error_dynamics(rd).detail == "needs /trajectory/X_d, ddX_d"


# ---- converges: max |e| below eps after t_settle, on the law's own error signal ---------------------------------
def _converges(rd, opts=None, e=None):
    return AD._converges("converges", opts or {}, rd, None, e, "<f>")


@pytest.mark.parametrize("opts, eps, t_settle", [({}, 1e-2, 0.3), ({"eps": 1e-3}, 1e-3, 0.3),
                                                 ({"t_settle": 0.1}, 1e-2, 0.1), ({"eps": 0.2, "t_settle": 0.5}, 0.2, 0.5)])
def test_converges_judges_the_error_after_the_settling_time(every_check_logs, opts, eps, t_settle):
    """eps 1e-2 rad and t_settle half the planned duration (0.6 s) by default: an error just over eps at
    t_settle fails there, at its joint; the same before t_settle, or just under eps, passes."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    k = int(np.flatnonzero(rd.t >= t_settle - 1e-12)[0])
    for at, size, holds in ((k, 1.001, False), (k - 1, 50.0, True), (k + 5, 0.999, True), (len(rd.t) - 1, 1.001, False)):
        e = np.zeros_like(rd.q)
        e[at, 1] = -size * eps
        r = _converges(rd, opts, e)
        assert r.passed is holds and r.margin == pytest.approx(eps - (size * eps if at >= k else 0.0), rel=1e-12)
        if at >= k:
            assert r.t_worst == rd.t[at] and f"= {size * eps:.3g} rad (joint {rd.joint_names[1]}) (eps {eps:.3g} rad)" in r.detail
            assert r.t_first == (None if holds else rd.t[at])
        assert f"max |e| after {t_settle:g} s" in r.detail and r.values["max_error_after_settle"] >= 0


def test_converges_reads_the_laws_error_signal(every_check_logs):
    """No error: not judged. A law whose claim is e~ -> 0 and e_dot -> 0 ([14.68]) is judged on (e~, e_dot);
    `signal: e` asks for e itself; any other signal, or e~ of a law without it, is the scenario's mistake."""
    from mocosim.controllers.passivity import PadenPanjaFiltered
    from mocosim.pipeline.errors import UserError

    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    r = _converges(rd)
    assert (r.check, r.passed, r.detail) == ("converges", None, "no error signal")
    e = np.zeros_like(rd.q)
    for opts, words in (({"signal": "de"}, "expected 'e' or 'e_tilde_and_de', got 'de'"),
                        ({"signal": "e_tilde_and_de"}, "e_tilde_and_de needs a law with a filtered error output "
                                                       "e_tilde ([14.67])")):
        with pytest.raises(UserError) as err:
            _converges(rd, opts, e)
        assert (err.value.file, err.value.key, err.value.detail) == ("<f>", "checks.converges.signal", words)
    rd.cls, rd.gains = PadenPanjaFiltered, {**rd.gains, "Lambda": np.array([5.0, 5.0])}
    et = np.zeros_like(rd.q)
    et[-1, 1] = 0.05
    rd.e_tilde = lambda: et
    rd.de = np.zeros_like(rd.q)
    r = _converges(rd, {}, e)  # (e is 0: the verdict is e~'s)
    assert r.passed is False and r.margin == pytest.approx(1e-2 - 0.05, rel=1e-12)
    assert f"max |(e~, e_dot)| after 0.3 s = 0.05 rad (rad/s) (joint e~ {rd.joint_names[1]})" in r.detail
    rd.de[-3, 0] = 0.07
    r = _converges(rd, {}, e)
    assert r.margin == pytest.approx(1e-2 - 0.07, rel=1e-12) and f"(joint e_dot {rd.joint_names[0]})" in r.detail
    rd.joint_names = None  # (a log whose joints have no names: their indices)
    assert "(joint e_dot 0)" in _converges(rd, {}, e).detail
    rd.de[:] = 0.0
    assert "(joint e~ 1)" in _converges(rd, {}, e).detail
    assert _converges(rd, {"signal": "e"}, e).passed is True


def test_converges_of_a_task_law_names_the_task_axes(every_check_logs):
    rd = V.RunData(V.read_log(every_check_logs["panda"]))
    e = np.zeros((len(rd.t), 6))
    e[-1, 4] = 0.5
    r = _converges(rd, {}, e)
    assert r.passed is False and "(joint theta_y)" in r.detail


# ---- exponential_rate: the rate of the chapter's closed loop, from the error equation's own solution ------------
class _Spy:
    """checks.exponential_rate recording each call's (e, rate, t_from, floor)."""

    def __init__(self, real):
        self.real, self.calls = real, []

    def __call__(self, t, e, rate, t_from=0.0, down_to=0.01, floor=0.0):
        assert down_to == 0.01
        self.calls.append((np.asarray(e), rate, t_from, floor))
        return self.real(t, e, rate, t_from, floor=floor)


@pytest.fixture
def rate_spy(monkeypatch):
    spy = _Spy(AD.C.exponential_rate)
    monkeypatch.setattr(AD.C, "exponential_rate", spy)
    return spy


def test_exponential_rate_requires_a_share_of_the_chapters_own_decay(every_check_logs, rate_spy):
    """Computed torque: the rate fitted to the chapter's solution e* from e(0), e'(0) ([14.25]), at most the
    slowest pole's (xi omega for xi <= 1), times RATE_MARGIN; the floor 1.5 times the hold's effect + 1e-8
    (where the ideal loop stops following [14.25]); settings replace each; t_from passed on."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    e_s, e_star, e_run = _crafted_hold(rd, hold=2e-4)
    t = rd.t
    e_star[:] = 0.01 * np.exp(-25.0 * t)[:, None]  # (faster than the slowest pole, 20 1/s)
    e_s[:] = e_star
    e_s[10, 0] += 2e-4
    e_run[:] = 0.01 * np.exp(-18.0 * t)[:, None]
    r = AD._exponential_rate("exponential_rate", {}, rd, None, rd.e, "<f>")
    (fit_e, fit_rate, fit_from, fit_floor), (e, rate, t_from, floor) = rate_spy.calls
    assert fit_e is e_star and (fit_rate, fit_from) == (0.0, 0.0) and e is e_run and t_from == 0.0
    assert fit_floor == floor == pytest.approx(1.5 * np.abs(e_s - e_star).max() + 1e-8, rel=1e-12)
    assert rate == pytest.approx(0.8 * 20.0, rel=1e-12) and r.passed  # min(fit 25, pole 20)
    assert r.detail.endswith("; required 0.8 x the rate of the chapter's own solution from e(0), e'(0) "
                             "(25 1/s; slowest pole 20 1/s)")
    e_star[:] = 0.01 * np.exp(-12.0 * t)[:, None]  # (slower than the pole: e(0), e'(0) excite it less)
    e_s[:] = e_star
    rate_spy.calls.clear()
    r = AD._exponential_rate("exponential_rate", {"t_from": 0.05}, rd, None, rd.e, "<f>")
    assert rate_spy.calls[-1][1] == pytest.approx(0.8 * 12.0, rel=1e-6) and rate_spy.calls[-1][2] == 0.05
    assert rate_spy.calls[0][2] == 0.05 and "(12 1/s; slowest pole 20 1/s)" in r.detail
    e_star[:] = 0.0  # (no decay to fit: the slowest pole's)
    rate_spy.calls.clear()
    AD._exponential_rate("exponential_rate", {}, rd, None, rd.e, "<f>")
    assert rate_spy.calls[-1][1] == pytest.approx(0.8 * 20.0, rel=1e-12)
    rate_spy.calls.clear()
    r = AD._exponential_rate("exponential_rate", {"rate": 3.0, "floor": 1e-5}, rd, None, rd.e, "<f>")
    assert rate_spy.calls[-1][1:] == (3.0, 0.0, 1e-5) and "the chapter's own solution" not in r.detail


def test_exponential_rate_of_a_law_without_an_error_equation_needs_a_rate(every_check_logs, rate_spy):
    """PID: the chapter gives no rate, so none without checks.exponential_rate.rate; given one, the floor is
    twice the reference's step over min Kp + 1e-6 (the hold's steady error), 1e-6 without a joint reference."""
    rd = V.RunData(V.read_log(every_check_logs["pid"]))
    r = AD._exponential_rate("exponential_rate", {}, rd, None, rd.e, "<f>")
    assert (r.check, r.passed, r.detail) == ("exponential_rate", None,
                                             "the chapter gives no rate for law 'pid': give checks.exponential_rate.rate")
    assert not rate_spy.calls
    AD._exponential_rate("exponential_rate", {"rate": 2.0}, rd, None, rd.e, "<f>")
    Kp = float(np.min(rd.gains["Kp"]))
    assert rate_spy.calls[-1][1:] == (2.0, 0.0, pytest.approx(2 * rd.reference_step() / Kp + 1e-6, rel=1e-12))
    assert rd.reference_step() > 0
    rd.joint_ref = False
    AD._exponential_rate("exponential_rate", {"rate": 2.0}, rd, None, rd.e, "<f>")
    assert rate_spy.calls[-1][3] == 1e-6
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.joint_ref = False
    r = AD._exponential_rate("exponential_rate", {}, rd, None, rd.e, "<f>")
    assert (r.check, r.passed, r.detail) == ("exponential_rate", None, "needs the joint reference (/reference)")


def test_exponential_rate_of_a_task_law_is_in_metres(every_check_logs, rate_spy):
    rd = V.RunData(V.read_log(every_check_logs["panda"]))
    e_s, e_star, e_run = _crafted_hold(rd, n=3)
    e_star[:] = e_s[:] = 0.01 * np.exp(-30.0 * rd.t)[:, None]
    e_run[:] = 0.01 * np.exp(-2.0 * rd.t)[:, None]
    r = AD._exponential_rate("exponential_rate", {}, rd, None, None, "<f>")
    assert r.passed is False and r.unit == "1/s" and r.detail.endswith(" (the position error p_d - p)")
    e_run[:] = 0.0  # (at the floor: the margin is the error's, in metres)
    r = AD._exponential_rate("exponential_rate", {}, rd, None, None, "<f>")
    assert r.passed and r.unit == "m" and " rad" not in r.detail and " m is at the floor " in r.detail


@pytest.mark.parametrize("drop", ["plant", "tau_max"])
def test_bounded_without_a_plant_saturation_judges_the_robots_limits(every_check_logs, drop):
    """A log whose parameters give no plant saturation (no plant section, or none in it): the robot's limits."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    rd.plant.tau_max = np.array([40.0, np.inf])
    rd.params.pop("plant") if drop == "plant" else rd.params["plant"].pop("tau_max")
    r = _bounded(rd)
    assert r.values["worst_ratio"] == pytest.approx(float(np.abs(rd.tau_cmd[:, 0]).max()) / 40.0, rel=1e-12)
    assert r.passed is False and "|tau commanded| / limit (joint joint1)" in r.detail


@pytest.mark.parametrize("decay, required", [(0.5, 0.8 * 0.5), (3.0, 0.8 * 3.0)])
def test_exponential_rate_takes_a_slow_fit(every_check_logs, rate_spy, decay, required):
    """The chapter's solution decaying slower than the pole from its e(0), e'(0): that rate (even below
    1 1/s)."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    e_s, e_star, _ = _crafted_hold(rd, hold=2e-4)
    e_star[:] = e_s[:] = 0.01 * np.exp(-decay * rd.t)[:, None]
    AD._exponential_rate("exponential_rate", {}, rd, None, rd.e, "<f>")
    assert rate_spy.calls[0][0] is e_star and rate_spy.calls[-1][1] == pytest.approx(required, rel=1e-6)


def test_exponential_rate_from_past_the_logs_end_is_not_judged(every_check_logs):
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    r = AD._exponential_rate("exponential_rate", {"t_from": 1.0}, rd, None, rd.e, "<f>")
    assert (r.check, r.passed) == ("exponential_rate", None)
    assert r.detail.startswith("the log ends before t_from = 1 s")


def test_the_lyapunov_budget_is_the_holds_work_the_references_and_the_rounding(every_check_logs):
    """V(0) (BUDGET + 2 h Kp/Kd) + T d_ref^2 / min Kd + 1e-12 + 1e-9 V(0) for computed torque (Kp = omega^2,
    Kd = 2 xi omega, d_ref of w = q_d''), T the log's length whatever its first time."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    Vc = rd.lyapunov().V - 0.5  # (V(0) = -0.5: its size counts)
    V0, d_ref = 0.5, rd.reference_step(True)
    assert d_ref > 0
    want = V0 * (1e-3 + 2 * 1e-3 * 400.0 / 40.0) + 0.6 * d_ref ** 2 / 40.0 + 1e-12 + 1e-9 * V0
    got, _ = AD._lyapunov_budget({}, rd, Vc, "<f>", "lyapunov_nonincreasing")
    assert got == pytest.approx(want, rel=1e-12)
    rd.t = rd.t + 1.0  # (a run that starts at 1 s)
    assert AD._lyapunov_budget({}, rd, Vc, "<f>", "lyapunov_nonincreasing")[0] == pytest.approx(want, rel=1e-12)


# ---- the checks a log is judged by: the law's, the scenario's, then `validate --set` -----------------------------
def did_you_mean_of(word, choices):
    from mocosim.pipeline.errors import did_you_mean

    return did_you_mean(word, choices) or f" (its settings: {', '.join(choices)})"


def test_validate_set_tunes_adds_and_removes_checks_over_the_scenarios(every_check_logs):
    """The law's claims, each {} by default; `--set checks.<check>.<setting>=v` tunes one (keeping the others
    it had), `--set checks.<check>=false` removes it, `=true` adds it, a mapping gives its settings."""
    import yaml

    log = V.read_log(every_check_logs["ct"])
    log.attachments[LC.SCENARIO] = yaml.safe_dump(
        {**log.scenario, "checks": {"converges": {"t_settle": 0.4}, "error_dynamics": False}}).encode()
    rd = V.RunData(log)
    base = V._settings(log, rd.cls)
    assert base["converges"] == {"t_settle": 0.4} and "error_dynamics" not in base
    assert set(base) == set(rd.cls.claims) - {"error_dynamics"}
    got = V._settings(log, rd.cls, {"converges.eps": 1e-4, "exponential_rate": False, "no_overshoot": True,
                                     "passivity": {"tol": 0.1}, "error_dynamics.floor": 1e-6})
    assert got["converges"] == {"t_settle": 0.4, "eps": 1e-4} and "exponential_rate" not in got
    assert got["no_overshoot"] == {} and got["passivity"] == {"tol": 0.1} and got["error_dynamics"] == {"floor": 1e-6}
    assert list(got)[:len(base) - 1] == [c for c in base if c != "exponential_rate"]  # (the law's order first)
    assert V._settings(log, rd.cls, {"bounded": None}).keys() == base.keys() - {"bounded"}


@pytest.mark.parametrize("rejudge, key, words", [
    ({"converges.epss": 1}, "--set checks.converges.epss",
     "unknown setting 'epss' of check converges" + did_you_mean_of("epss", ("eps", "t_settle", "signal"))),
    ({"converges.eps.x": 1}, "--set checks.converges.eps.x",
     "unknown setting 'eps.x' of check converges" + did_you_mean_of("eps.x", ("eps", "t_settle", "signal"))),
    ({"convergse": True}, "--set checks.convergse", None),
    ({"converges": 3}, "--set checks.converges", "expected true, false or a mapping of the check's settings")])
def test_validate_set_names_the_setting_it_cannot_take(every_check_logs, rejudge, key, words):
    from mocosim.pipeline.errors import UserError

    log = V.read_log(every_check_logs["ct"])
    with pytest.raises(UserError) as err:
        V._settings(log, V.RunData(log).cls, rejudge)
    assert err.value.key == key and err.value.file is None
    if words is not None:
        assert err.value.detail == words
    else:
        assert err.value.detail.startswith("unknown check 'convergse'")


def test_a_log_without_joint_states_fails_its_run_and_judges_nothing(every_check_logs):
    log = V.read_log(every_check_logs["ct"])
    del log.signals[LC.JOINT_STATES]
    rep = V.validate_log(every_check_logs["ct"], log=log)
    assert [(r.check, r.passed, r.detail) for r in rep.results] == [
        ("run_completed", False, "FAIL: no /joint_states in the log")]


def test_the_slowest_pole_of_each_damping(every_check_logs):
    """xi omega for xi <= 1, omega (xi - sqrt(xi^2 - 1)) above; the slowest over the coordinates."""
    assert AD.slowest_pole(20.0, 0.3) == pytest.approx(6.0, rel=1e-15)
    assert AD.slowest_pole(20.0, 1.0) == pytest.approx(20.0, rel=1e-15)
    assert AD.slowest_pole(20.0, 2.0) == pytest.approx(20.0 * (2.0 - np.sqrt(3.0)), rel=1e-14)
    assert AD.slowest_pole(20.0, 1.2) == pytest.approx(20.0 * (1.2 - np.sqrt(0.44)), rel=1e-14)
    assert AD.slowest_pole([20.0, 10.0], [0.5, 2.0]) == pytest.approx(10.0 * (2.0 - np.sqrt(3.0)), rel=1e-14)
    assert AD.slowest_pole([20.0, 10.0], 0.7) == pytest.approx(7.0, rel=1e-15)


def test_the_report_carries_the_runs_overrides_and_facts(every_check_logs):
    log = V.read_log(every_check_logs["ct"])
    log.metadata[LC.RUN_INFO]["overrides"] = '{"duration": 0.6, "controller.omega": 20}'
    rep = V.validate_log(every_check_logs["ct"], log=log, rejudge={"converges.eps": 0.02})
    assert rep.overrides == {"duration": 0.6, "controller.omega": 20, "checks.converges.eps": 0.02}
    assert rep.facts == {} and rep.scenario == log.metadata[LC.RUN_INFO]["scenario_file"]
    del log.metadata[LC.RUN_INFO]["scenario_file"]
    assert V.validate_log(every_check_logs["ct"], log=log).scenario == ""
    panda = V.read_log(every_check_logs["panda"])  # (its checks: the law's and null_space_motion)
    cls = V.RunData(panda).cls
    assert "no_overshoot" not in V._settings(panda, cls)
    assert V._settings(panda, cls, {"no_overshoot": False}) == V._settings(panda, cls)  # (removing one not asked for)


def test_the_report_derives_the_error_and_the_lyapunov_signals_view_shows(every_check_logs):
    """report.derived: max |e| per sample, V, its closed-form derivative and its finite differences (a
    law with a Lyapunov function), each on the joint states' times."""
    rd = V.RunData(V.read_log(every_check_logs["ct"]))
    lyap = rd.lyapunov()
    d = V.validate_log(every_check_logs["ct"]).derived
    t, e_max = d["e_max"]
    assert np.array_equal(t, rd.t) and np.array_equal(e_max, np.abs(rd.e).max(axis=1)) and e_max.shape == rd.t.shape
    assert np.array_equal(d["V"][1], lyap.V) and np.array_equal(d["V_dot_closed_form"][1], lyap.V_dot)
    tn, vn = d["V_dot_numeric"]
    assert np.array_equal(tn, rd.t[1:]) and np.allclose(vn, np.diff(lyap.V) / np.diff(rd.t), rtol=1e-12, atol=0)
    pid = V.validate_log(every_check_logs["pid"]).derived  # (no Lyapunov function)
    assert "e_max" in pid and not {"V", "V_dot_closed_form", "V_dot_numeric"} & set(pid)


def _settings_refused(*args, **kw):
    with pytest.raises(UserError) as err:
        AD.check_settings(*args, **kw)
    return err.value.detail, err.value.file, err.value.key


def test_a_checks_setting_as_a_scenario_gives_it():
    """true: the defaults ({}); false or none: off (None); a mapping: its options, a copy; anything else, an
    unknown check or option, or a retired check: refused with the file and the key (checks.<name>[.<option>]
    unless the caller names another)."""
    from mocosim.pipeline.errors import did_you_mean

    assert AD.check_settings("converges", True) == {}
    assert AD.check_settings("converges", False) is None and AD.check_settings("converges", None) is None
    given = {"eps": 1e-3, "t_settle": 0.5}
    got = AD.check_settings("converges", given, "s.yaml")
    assert got == given and got is not given
    assert _settings_refused("converges", 1, "s.yaml") == (
        "expected true, false or a mapping of the check's settings", "s.yaml", "checks.converges")
    assert _settings_refused("converges", "yes", "s.yaml", "--set checks.converges") == (
        "expected true, false or a mapping of the check's settings", "s.yaml", "--set checks.converges")
    assert _settings_refused("converges", {"epss": 1e-4}, "s.yaml") == (
        "unknown setting 'epss' of check converges" + did_you_mean("epss", ("eps", "t_settle", "signal")), "s.yaml",
        "checks.converges.epss")
    assert _settings_refused("energy_balance", {"zzz": 1}, "s.yaml") == (
        "unknown setting 'zzz' of check energy_balance (valid: tol)", "s.yaml", "checks.energy_balance.zzz")
    assert _settings_refused("converges", {"x" * 60: 1}, None)[0] == (
        f"unknown setting {'x' * 40!r} of check converges (valid: eps, signal, t_settle)")
    assert _settings_refused("convergs", True, "s.yaml") == (
        "unknown check 'convergs'" + did_you_mean("convergs", AD.CHECKS), "s.yaml", "checks.convergs")
    assert _settings_refused("skew_symmetry", True, "s.yaml", "k") == (AD.RETIRED["skew_symmetry"], "s.yaml", "k")
    assert AD.known_check("bounded") == "bounded"
    with pytest.raises(UserError) as err:
        AD.known_check("skew_symmetry", "f")
    assert (err.value.file, err.value.key) == ("f", "checks.skew_symmetry")
    with pytest.raises(UserError) as err:
        AD.known_check("nope", "f", "there")
    assert (err.value.file, err.value.key) == ("f", "there")


def test_a_check_without_settings_says_so(monkeypatch):
    monkeypatch.setitem(AD._REGISTRY, "bounded", AD._REGISTRY["bounded"]._replace(options=()))
    assert _settings_refused("bounded", {"tau": 1}, "s.yaml")[0] == "unknown setting 'tau' of check bounded (it has no settings)"


def test_a_check_with_more_settings_than_a_hint_lists_names_them_all(monkeypatch):
    """did_you_mean lists at most 20 choices: past that, with no close one, the settings are listed here."""
    many = tuple(f"opt{k:02d}" for k in range(21))
    monkeypatch.setitem(AD._REGISTRY, "bounded", AD._REGISTRY["bounded"]._replace(options=many))
    assert _settings_refused("bounded", {"zzz": 1}, "s.yaml")[0] == (
        f"unknown setting 'zzz' of check bounded (its settings: {', '.join(many)})")


def test_an_unknown_check_is_named_under_its_own_key_by_default():
    with pytest.raises(UserError) as err:
        AD.known_check("nope", "f")
    assert (err.value.file, err.value.key) == ("f", "checks.nope")


def test_running_a_check_hands_it_everything_it_is_given(monkeypatch):
    """_run_check: the named check's adapter with the check's name, its options, the run's data, V, the
    error and the file, exactly; an unknown name refused under the file."""
    seen = []
    monkeypatch.setitem(AD._REGISTRY, "bounded", AD._REGISTRY["bounded"]._replace(
        run=lambda *args: seen.append(args) or "verdict"))
    assert AD._run_check("bounded", {"tau": 1.0}, "rd", "lyap", "e", "s.yaml") == "verdict"
    assert seen == [("bounded", {"tau": 1.0}, "rd", "lyap", "e", "s.yaml")]
    with pytest.raises(UserError) as err:
        AD._run_check("bounde", {}, "rd", "lyap", "e", "s.yaml")
    assert err.value.file == "s.yaml"
