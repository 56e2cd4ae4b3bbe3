"""How validate_log combines a check's own verdict with the law's conditions and with how the run
ended (pipeline/validation/validate.py), each rule on a real short log with the checks' results
and the conditions chosen by the test: a condition that broke along the run excuses only what
failed after it broke (1.5 periods of slack), a condition of the setting excuses everything of the
chapter and nothing else, a run that ended early fails every whole-run claim; and the figures of
the report (worst V increase, error over the second half, rms torque, wall time) against sums
written here. What RunData makes of a log that leaves keys or topics out follows."""
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import recorded_log
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.validation import checks as C
from mocosim.pipeline.validation import validate as V
from test_security import rewrite_log

H = 1e-3  # the scenario's period [s]


@pytest.fixture(scope="module")
def ct_log(tmp_path_factory, cache):
    """planar2 computed torque on a sine reference, 50 ms: its checks are error_dynamics,
    exponential_rate, converges (chapter [14.22]-[14.26]) and bounded (condition [14.1])."""
    import yaml

    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    doc = yaml.safe_load((Path(__file__).parent.parent / "scenarios" / "planar2_computed_torque.yaml").read_text())
    doc["duration"] = 0.05
    doc["trajectory"] = {"kind": "sines", "amplitude": [[0.2, 0.3], [0, 0], [0, 0]], "omega": 4.0,
                         "q_offset": [0.3, 0.5]}
    log, res = run_scenario(Scenario(doc, "planar2_computed_torque.yaml"), tmp_path_factory.mktemp("ct"),
                            cache_dir=cache)
    assert res.completed
    return log


def _fake(monkeypatch, conds, results):
    """conditions() returns `conds`; each check returns results[check] = (passed, t_first)."""
    monkeypatch.setattr(V, "conditions", lambda rd: list(conds))

    def run(check, opts, rd, lyap, e, file):
        passed, t_first = results.get(check, (True, None))
        return C.CheckResult(check, passed, detail=("holds: made" if passed else "FAIL: made"), t_first=t_first)
    monkeypatch.setattr(V, "_run_check", run)


def _by(report):
    return {r.check: r for r in report.results}


def test_the_checks_of_the_law_and_their_sources(ct_log):
    rep = V.validate_log(ct_log)
    assert rep.error == ""  # (exponential_rate fails over 50 ms: too short to fit a rate)
    r = _by(rep)
    assert r["bounded"].passed is True and r["error_dynamics"].passed is True
    assert list(r) == ["error_dynamics", "exponential_rate", "converges", "bounded"]
    assert {k: v.source for k, v in r.items()} == {
        "error_dynamics": "chapter [14.22]-[14.26]", "exponential_rate": "chapter [14.22]-[14.26]",
        "converges": "chapter [14.22]-[14.26]", "bounded": "condition [14.1]"}


@pytest.mark.parametrize("dt, stays_a_failure", [(-1e-9, True), (0.0, False), (1e-9, False)])
def test_a_claim_that_failed_before_its_condition_broke_stays_a_failure(monkeypatch, ct_log, dt, stays_a_failure):
    """The condition broke at 30 ms; the claim failed first at 30 ms - 1.5 h + dt."""
    broke = 0.030
    _fake(monkeypatch, [V.Condition("X holds", False, "X = -1", broke)],
          {"error_dynamics": (False, broke - 1.5 * H + dt)})
    r = _by(V.validate_log(ct_log))["error_dynamics"]
    if stays_a_failure:
        assert r.passed is False
        assert r.detail == "FAIL: made (it failed before the conditions broke, at t = 0.03 s: condition X holds " \
                           "violated at t = 0.03 s: X = -1)"
    else:
        assert r.passed is None
        assert r.detail == "not applicable (condition X holds violated at t = 0.03 s: X = -1); as run: fail: FAIL: made"


def test_the_earliest_of_the_broken_conditions_counts(monkeypatch, ct_log):
    _fake(monkeypatch, [V.Condition("A", False, "a", 0.040), V.Condition("B", False, "b", 0.020),
                        V.Condition("C", True, "c", None)],
          {"error_dynamics": (False, 0.015), "converges": (False, 0.025)})
    r = _by(V.validate_log(ct_log))
    assert r["error_dynamics"].passed is False
    assert r["error_dynamics"].detail.endswith("at t = 0.02 s: condition A violated at t = 0.04 s: a; condition B "
                                               "violated at t = 0.02 s: b)")
    assert r["converges"].passed is None  # 25 ms: after B broke
    assert r["converges"].detail.startswith("not applicable (condition A violated at t = 0.04 s: a; condition B "
                                            "violated at t = 0.02 s: b)")


def test_a_condition_of_the_setting_excuses_every_chapter_claim_whenever_it_failed(monkeypatch, ct_log):
    """A condition of the setting (no instant) holds from the start or never: with it broken, an early
    failure is not applicable either, and a pass is reported as run; the robot's condition
    ([14.1], bounded) is judged all the same."""
    _fake(monkeypatch, [V.Condition("A", False, "a", 0.040), V.Condition("S", False, "s", None)],
          {"error_dynamics": (False, 0.001), "bounded": (False, 0.001)})
    r = _by(V.validate_log(ct_log))
    assert r["error_dynamics"].passed is None
    assert r["error_dynamics"].detail == ("not applicable (condition A violated at t = 0.04 s: a; condition S "
                                          "violated: s); as run: fail: FAIL: made")
    assert r["converges"].passed is None
    assert r["converges"].detail == ("not applicable (condition A violated at t = 0.04 s: a; condition S violated: "
                                     "s); as run: pass: holds: made")
    assert r["bounded"].passed is False and r["bounded"].detail == "FAIL: made"


def test_a_condition_of_some_claims_leaves_the_others_judged(monkeypatch, ct_log):
    """A condition that names its claims (Ki = 0 for [14.25], regulation for [14.11]-[14.16]) makes those
    not applicable and no other."""
    _fake(monkeypatch, [V.Condition("K", False, "k", None, ("error_dynamics",))],
          {"error_dynamics": (False, 0.001), "converges": (False, 0.001)})
    r = _by(V.validate_log(ct_log))
    assert r["error_dynamics"].passed is None and r["error_dynamics"].detail.startswith("not applicable (condition K")
    assert r["converges"].passed is False and r["converges"].detail == "FAIL: made"


def test_conditions_that_hold_change_nothing(monkeypatch, ct_log):
    _fake(monkeypatch, [V.Condition("A", True, "a", None)], {"error_dynamics": (False, 0.001)})
    r = _by(V.validate_log(ct_log))
    assert r["error_dynamics"].passed is False and r["error_dynamics"].detail == "FAIL: made"
    assert r["converges"].passed is True and r["converges"].detail == "holds: made"


def test_a_check_that_raises_is_the_validators_error(monkeypatch, ct_log):
    def run(check, opts, rd, lyap, e, file):
        if check == "converges":
            raise IndexError("made up")
        return C.CheckResult(check, True, detail="holds: made")
    monkeypatch.setattr(V, "_run_check", run)
    rep = V.validate_log(ct_log)
    r = _by(rep)["converges"]
    assert rep.error == "check converges could not run: IndexError: made up"
    assert r.passed is False and r.detail == "ERROR: check converges could not run: IndexError: made up"
    assert r.source == "chapter [14.22]-[14.26]"
    assert not rep.passed


def test_a_run_that_ended_early_fails_its_whole_run_claims_applicable_or_not(monkeypatch, tmp_path, ct_log):
    """The run record says the run stopped at 30 ms: run_completed fails with the reason, every
    whole-run claim fails with the instant and the claim's own detail (its 'holds: ' dropped); the
    others keep their verdicts."""
    log = V.read_log(ct_log)
    run = dict(log.run, status="diverged", reason="q out of bounds", t_end_ns="30000000")
    crafted = rewrite_log(ct_log, tmp_path / "ended.mcap", metadata={LC.RUN_END: run})
    _fake(monkeypatch, [V.Condition("S", False, "s", None)], {})
    rep = V.validate_log(crafted)
    r = _by(rep)
    assert rep.status == "diverged"
    assert r["run_completed"].passed is False and r["run_completed"].detail == "FAIL: diverged: q out of bounds"
    ended = "FAIL: the run ended early at t = 0.03 s (q out of bounds); the claim is about the whole run. "
    assert set(V.WHOLE_RUN) >= {"error_dynamics", "exponential_rate", "converges", "bounded"}
    assert r["converges"].passed is False
    assert r["converges"].detail == ended + "not applicable (condition S violated: s); as run: pass: holds: made"
    assert r["bounded"].passed is False and r["bounded"].detail == ended + "made"


def test_an_unfinished_log_without_instant_says_so(monkeypatch, tmp_path, ct_log):
    log = V.read_log(ct_log)
    run = {k: v for k, v in log.run.items() if k not in ("t_end_ns", "reason")}
    crafted = rewrite_log(ct_log, tmp_path / "ended.mcap", metadata={LC.RUN_END: dict(run, status="interrupted")})
    _fake(monkeypatch, [], {})
    r = _by(V.validate_log(crafted))
    assert r["run_completed"].detail == "FAIL: interrupted: the log is truncated"
    assert r["bounded"].detail == ("FAIL: the run ended early (the log is truncated); the claim is about the "
                                   "whole run. made")


def _messages(path: Path, topic: str):
    """(log time [s], payload) of a topic, by the `mcap` package's reader."""
    with open(path, "rb") as f:
        return [(m.log_time * 1e-9, m.data) for _, ch, m in make_reader(f).iter_messages() if ch.topic == topic]


def test_the_reports_figures_against_the_log(ct_log):
    rep = V.validate_log(ct_log)
    rd = V.RunData(V.read_log(ct_log))
    t, e = rd.t, rd.q_d - rd.q
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    assert len(t) == len(_messages(ct_log, LC.JOINT_STATES)) == 51
    assert rep.metrics["max_error_after_half"] == float(np.abs(e[half]).max())
    assert rep.metrics["max_error_after_half"] < float(np.abs(e).max())  # the first half is left out
    assert rep.metrics["rms_torque"] == pytest.approx(float(np.sqrt(np.mean(rd.tau ** 2))), rel=1e-15)
    V_ = rd.lyapunov()[0]
    np.testing.assert_array_equal(rep.derived["V"][1], V_)
    assert rep.metrics["worst_V_increase"] == float(np.diff(V_).max())  # no lyapunov check for this law
    assert rep.metrics["wall_s"] == float(V.read_log(ct_log).run["wall_s"]) > 0
    assert rep.scenario.endswith("planar2_computed_torque.yaml") and rep.overrides == {}
    assert rep.run == "planar2_computed_torque" and rep.status == "completed" and rep.path == str(ct_log)


def test_the_lyapunov_checks_own_figure_is_the_reports(monkeypatch, ct_log):
    monkeypatch.setattr(V, "_settings", lambda log, law, rejudge=None: {"lyapunov_nonincreasing": {}})

    def run(check, opts, rd, lyap, e, file):
        return C.CheckResult(check, True, detail="holds", values={"worst_increase": 0.125})
    monkeypatch.setattr(V, "_run_check", run)
    assert V.validate_log(ct_log).metrics["worst_V_increase"] == 0.125


def test_a_report_without_figures_in_the_run_record(tmp_path, ct_log):
    log = V.read_log(ct_log)
    meta = {k: v for k, v in log.metadata[LC.RUN_INFO].items() if k not in ("scenario_name", "scenario_file",
                                                                             "overrides")}
    run = {k: v for k, v in log.run.items() if k != "wall_s"}
    crafted = rewrite_log(ct_log, tmp_path / "bare.mcap", metadata={LC.RUN_INFO: meta, LC.RUN_END: run})
    rep = V.validate_log(crafted)
    assert np.isnan(rep.metrics["wall_s"]) and rep.run == "bare" and rep.scenario == "" and rep.overrides == {}
    meta["overrides"] = "[1, 2]"  # JSON, not a mapping
    rep = V.validate_log(rewrite_log(ct_log, tmp_path / "list.mcap", metadata={LC.RUN_INFO: meta}))
    assert rep.overrides == {}
    meta["overrides"] = "{not json"
    rep = V.validate_log(rewrite_log(ct_log, tmp_path / "bad.mcap", metadata={LC.RUN_INFO: meta}))
    assert rep.overrides == {}


def test_a_log_without_law_or_plant_is_refused_naming_the_file(tmp_path, ct_log):
    log = V.read_log(ct_log)
    meta = {k: v for k, v in log.metadata[LC.RUN_INFO].items() if k != "law"}
    for crafted in (rewrite_log(ct_log, tmp_path / "nolaw.mcap", metadata={LC.RUN_INFO: meta}),
                    rewrite_log(ct_log, tmp_path / "noplant.mcap",
                                drop_attachments=(LC.model_attachment("plant"),))):
        with pytest.raises(UserError) as err:
            V.validate_log(crafted)
        assert err.value.detail == ("the log has no law and no declared claims with the plant's model (a generic "
                                    "scenario without `robot:` and `claims:`?): nothing to validate")
        assert err.value.file == str(crafted)
        with pytest.raises(UserError) as err:
            V.RunData(V.read_log(crafted))
        assert err.value.detail in (
            "the log has no law and declares no claims (a generic scenario without `claims:`?): nothing to validate",
            "the log has no plant model (a generic scenario without `robot:`?): nothing to validate")
        assert err.value.file == str(crafted)


# what RunData reads from a log, key by key


def test_rundata_reads_the_logs_signals(ct_log):
    log = V.read_log(ct_log)
    rd = V.RunData(log)
    assert rd.law == "computed_torque" and rd.h == pytest.approx(H, rel=1e-9) and rd.resumed_from is None
    assert rd.joint_names == ["joint1", "joint2"] and len(rd.t) == 51 and rd.joint_ref
    np.testing.assert_array_equal(rd.tau_cmd, log.signal(LC.CONTROLLER_TAU).fields["effort"])
    np.testing.assert_array_equal(rd.ddq_d, log.signal(LC.unit_topic("trajectory", "ddq_d")).fields["data"])
    assert np.abs(rd.ddq_d).max() > 0


def test_rundata_falls_back_where_a_topic_is_left_out(tmp_path, ct_log):
    crafted = rewrite_log(ct_log, tmp_path / "lean.mcap",
                          drop_topics=(LC.CONTROLLER_TAU, LC.unit_topic("trajectory", "ddq_d")))
    rd = V.RunData(V.read_log(crafted))
    np.testing.assert_array_equal(rd.tau_cmd, rd.tau)
    np.testing.assert_array_equal(rd.ddq_d, np.zeros((51, 2)))


@pytest.mark.parametrize("given, expected", [("", None), ("0", None), (" 0 ", None), ("1500000000", 1.5)])
def test_rundata_resumed_from(tmp_path, ct_log, given, expected):
    log = V.read_log(ct_log)
    meta = dict(log.metadata[LC.RUN_INFO], resumed_from_ns=given)
    rd = V.RunData(V.read_log(rewrite_log(ct_log, tmp_path / "r.mcap", metadata={LC.RUN_INFO: meta})))
    assert rd.resumed_from == expected
    meta.pop("resumed_from_ns")
    rd = V.RunData(V.read_log(rewrite_log(ct_log, tmp_path / "r2.mcap", metadata={LC.RUN_INFO: meta})))
    assert rd.resumed_from is None


def test_rundata_plant_parameters_friction_and_v_eps(tmp_path, cache, tmp_path_factory):
    """The plant's friction switch and v_eps from resolved_parameters.json: friction 0 zeroes the
    model's Fv, Fc and Foff; a key left out takes the plant Block's default (friction on, v_eps 0)."""
    log_path = recorded_log(tmp_path_factory, cache, "puma560_pid.yaml", ["duration=0.01"])
    log = V.read_log(log_path)
    params = json.loads(log.attachments[LC.PARAMETERS])
    model = V._model_from_log(log, "plant")
    assert np.abs(model.Fv).max() > 0 and np.abs(model.Fc).max() > 0
    on = V.RunData(log)
    assert on.v_eps == params["plant"]["v_eps"] > 0
    np.testing.assert_array_equal(on.plant.Fv, model.Fv)
    np.testing.assert_array_equal(on.plant.Fc, model.Fc)
    off = dict(params, plant=dict(params["plant"], friction=0.0))
    rd = V.RunData(V.read_log(rewrite_log(log_path, tmp_path / "off.mcap",
                                          attachments={LC.PARAMETERS: json.dumps(off).encode()})))
    assert not rd.plant.Fv.any() and not rd.plant.Fc.any() and not rd.plant.Foff.any()
    bare = dict(params, plant={k: v for k, v in params["plant"].items() if k not in ("friction", "v_eps")})
    rd = V.RunData(V.read_log(rewrite_log(log_path, tmp_path / "bare.mcap",
                                          attachments={LC.PARAMETERS: json.dumps(bare).encode()})))
    assert rd.v_eps == 0.0
    np.testing.assert_array_equal(rd.plant.Fv, model.Fv)
    noplant = {k: v for k, v in params.items() if k != "plant"}
    rd = V.RunData(V.read_log(rewrite_log(log_path, tmp_path / "noplant.mcap",
                                          attachments={LC.PARAMETERS: json.dumps(noplant).encode()})))
    assert rd.v_eps == 0.0 and np.array_equal(rd.plant.Fv, model.Fv)
    assert set(rd.gains) == set(params["controller"])
    for k, v in params["controller"].items():
        np.testing.assert_array_equal(rd.gains[k], np.asarray(v, float))
    nocontroller = {k: v for k, v in params.items() if k != "controller"}
    rd = V.RunData(V.read_log(rewrite_log(log_path, tmp_path / "noctl.mcap",
                                          attachments={LC.PARAMETERS: json.dumps(nocontroller).encode()})))
    assert rd.gains == {}


# a log's attachments as data: what is wrong in them is named, with the file


def _refusal(path):
    with pytest.raises(UserError) as err:
        V.RunData(V.read_log(path))
    assert err.value.file == str(path)
    return err.value.detail


@pytest.mark.parametrize("data, message", [
    (b"{not json", "the log's resolved_parameters.json is not JSON"),
    (b"\xff\xfe", "the log's resolved_parameters.json is not JSON"),
    (b"[1, 2]", "the log's resolved_parameters.json is not a JSON object"),
    (b'{"plant": [1, 2]}', "the log's resolved_parameters.json: plant is not a mapping"),
    (b'{"controller": 3}', "the log's resolved_parameters.json: controller is not a mapping"),
])
def test_a_crafted_parameters_attachment_is_named(tmp_path, ct_log, data, message):
    crafted = rewrite_log(ct_log, tmp_path / "p.mcap", attachments={LC.PARAMETERS: data})
    assert _refusal(crafted) == message


def test_parameters_the_law_cannot_take_are_named_with_the_reason(tmp_path, ct_log):
    params = json.loads(V.read_log(ct_log).attachments[LC.PARAMETERS])
    params["controller"]["omega"] = [1.0, 2.0, 3.0]  # 3 values for 2 joints
    crafted = rewrite_log(ct_log, tmp_path / "p.mcap", attachments={LC.PARAMETERS: json.dumps(params).encode()})
    from mocosim.controllers.registry import LAWS
    with pytest.raises((KeyError, ValueError, TypeError)) as exc:
        LAWS["computed_torque"].resolve_params(2, params["controller"])
    assert _refusal(crafted) == f"the log's resolved_parameters.json: controller: {str(exc.value)[:160]}"


def test_a_log_without_parameters_runs_on_the_blocks_defaults(tmp_path, ct_log):
    crafted = rewrite_log(ct_log, tmp_path / "p.mcap", drop_attachments=(LC.PARAMETERS,))
    rd = V.RunData(V.read_log(crafted))
    assert rd.params == {"plant": {}, "controller": {}} and rd.gains == {} and rd.v_eps == 0.0


@pytest.mark.parametrize("data, start", [
    (b"{not json", "the log's {name} is not JSON"),
    (b'"a string"', "the log's {name} is not a JSON object"),
    (b'{"name": "x"}', "the log's {name} is not a robot model (KeyError: "),
])
def test_a_crafted_plant_model_is_named(tmp_path, ct_log, data, start):
    name = LC.model_attachment("plant")
    crafted = rewrite_log(ct_log, tmp_path / "m.mcap", attachments={name: data})
    got = _refusal(crafted)
    assert got.startswith(start.format(name=name)) and got.endswith(("JSON", "object", ")"))
    if "KeyError" in start:
        with pytest.raises(KeyError) as exc:
            V.RobotModel(json.loads(data))
        assert got == f"the log's {name} is not a robot model (KeyError: {str(exc.value)[:120]})"


def test_the_plant_models_perturbation_is_applied(tmp_path, ct_log):
    """A plant model with a `perturbation` (the scenario's model error on the true plant) is the
    perturbed model, the same as perturbed_model builds from the unperturbed spec."""
    from mocosim.controllers.block import perturbed_model

    name = LC.model_attachment("plant")
    spec = json.loads(V.read_log(ct_log).attachments[name])
    assert not any(np.any(v) for k, v in spec.pop("perturbation").items() if k != "param_error_seed")  # none here
    base = V._model_from_log(V.read_log(ct_log), "plant")
    pert = {"payload_mass": 0.5, "payload_com": [0.1, 0.0, 0.0]}
    expected = perturbed_model(V.RobotModel(dict(spec)), {k: np.asarray(v, float) for k, v in pert.items()})
    crafted = rewrite_log(ct_log, tmp_path / "m.mcap",
                          attachments={name: json.dumps(dict(spec, perturbation=pert)).encode()})
    got = V._model_from_log(V.read_log(crafted), "plant")
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(got.A(q), expected.A(q), rtol=1e-14)
    assert not np.allclose(got.A(q), base.A(q))
    assert V._model_from_log(V.read_log(ct_log), "nobody") is None


def _rules(check, opts, rest, law="computed_torque", cls_name="computed_torque"):
    """_apply_rules on a passing result of `check`, no condition, a run that completed."""
    from types import SimpleNamespace

    rd = SimpleNamespace(cls=SimpleNamespace(name=cls_name, title=f"the {cls_name} law"), law=law, gains={}, h=H)
    res = C.CheckResult(check, True, detail="holds: made")
    V._apply_rules(res, check, opts, rd, [], None, rest, "s.yaml")
    return res


def test_a_pass_on_a_run_that_never_left_its_equilibrium_is_not_exercised():
    """The start within converges' eps (1e-2 by default, the check's own where given) or, for the other
    claims, within EXERCISE_FLOOR (1e-6 rad): not judged, with |e(0)| and |e'(0)|; bounded is judged on any run."""
    res = _rules("converges", {"eps": 1e-3}, (5e-4, 2e-4))
    assert res.passed is None and res.detail == ("not exercised: the reference never moves and the run starts at it "
                                                 "(|e(0)| = 0.0005, |e'(0)| = 0.0002); as run: holds: made")
    assert _rules("converges", {"eps": 1e-4}, (5e-4, 2e-4)).passed is True  # (its eps, not the default)
    assert _rules("converges", {}, (5e-3, 0.0)).passed is None             # (the default eps)
    assert _rules("converges", {}, (2e-2, 0.0)).passed is True
    assert _rules("error_dynamics", {}, (5e-4, 0.0)).passed is True        # above the floor
    assert _rules("error_dynamics", {}, (1e-6, 0.0)).passed is None        # at it
    assert _rules("error_dynamics", {}, (1.01e-6, 0.0)).passed is True
    assert _rules("bounded", {}, (0.0, 0.0)).passed is True
    assert _rules("converges", {"eps": 1e-3}, None).passed is True  # (a moving reference: nothing said)
    with pytest.raises(UserError) as err:
        _rules("converges", {"eps": "small"}, (5e-4, 0.0))
    assert err.value.file == "s.yaml" and err.value.key.endswith("converges.eps")


def test_a_declared_laws_claims_are_the_declarations_but_bounded_is_the_chapters_condition():
    res = _rules("lyapunov_nonincreasing", {}, None, law="lyapunov:mine", cls_name="lyapunov:mine")
    assert res.source == "declared: the lyapunov:mine law"
    assert _rules("bounded", {}, None, law="lyapunov:mine", cls_name="lyapunov:mine").source == "condition [14.1]"
    assert _rules("converges", {}, None).source == "chapter [14.22]-[14.26]"


def test_the_report_of_a_log_carries_its_name_overrides_and_a_bags_timing_facts():
    """_new_report on a log's records: the scenario's name and file, the run's overrides then the
    re-judging's, the bag's sampling facts as numbers (a value that is not one left out)."""
    from types import SimpleNamespace

    meta = {"law": "computed_torque", "scenario_name": "arm", "scenario_file": "arm.yaml",
            "overrides": json.dumps({"duration": 2})}
    log = SimpleNamespace(metadata={LC.RUN_INFO: meta, "bag": {"robot": "ur5", "sample_period_s": "0.002"}},
                          attachments={LC.model_attachment("plant"): b"{}"}, signals={}, status="completed")
    rep = V._new_report(log, "a.mcap", {"converges.eps": 1e-3})
    assert (rep.run, rep.path, rep.status, rep.scenario) == ("arm", "a.mcap", "completed", "arm.yaml")
    assert rep.overrides == {"duration": 2, "checks.converges.eps": 1e-3}
    assert rep.facts == {"sample_period_s": 0.002}
    assert V._new_report(SimpleNamespace(**{**vars(log), "metadata": {LC.RUN_INFO: meta}}), "a.mcap", None).facts == {}
    log.metadata = {"bag": {}}
    with pytest.raises(UserError, match="not a mocosim log"):
        V._new_report(log, "a.mcap", None)


def test_the_reports_figures_by_hand_without_a_lyapunov_check():
    """Without a lyapunov_nonincreasing result: the worst step of V (0 for one sample); the largest |e|
    from halfway between the first and last instants; the RMS torque; the wall time (nan without it)."""
    from types import SimpleNamespace

    rd = SimpleNamespace(t=np.array([0.0, 4.0, 5.0, 6.0, 10.0]), tau=np.array([[3.0], [4.0], [0.0], [0.0], [0.0]]))
    e = np.array([[0.0], [9.0], [1.0], [-3.0], [2.0]])
    for V_, worst in (([1.0], 0.0), ([1.0, 1.5], 0.5), ([2.0, 1.0, 1.25], 0.25)):
        rep = V.Report("r", "p", "completed")
        V._metrics(rep, SimpleNamespace(run={"wall_s": "0.5"}), rd, SimpleNamespace(V=np.array(V_)), e)
        assert rep.metrics == {"worst_V_increase": worst, "max_error_after_half": 3.0, "rms_torque": np.sqrt(5.0),
                               "wall_s": 0.5}
    rep = V.Report("r", "p", "completed")
    V._metrics(rep, SimpleNamespace(run={}), rd, None, None)
    assert set(rep.metrics) == {"rms_torque", "wall_s"} and np.isnan(rep.metrics["wall_s"])
