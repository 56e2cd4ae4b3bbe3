"""The validator's adapters from a log to a check, on real runs: no_overshoot of a rest-to-rest motion,
a declared passive block, the redundant arm's self motion, and the words the reports print for a
foreign log's timing. Each verdict and figure is set beside a computation written here from the
log's own signals (the overshoot from q and the trajectory's ends, the integral of input . output
by the rectangle rule, the null-space projector from the SVD)."""
import numpy as np
import pytest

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
    from mocosim.pipeline.errors import UserError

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
    from mocosim.pipeline.errors import UserError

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
