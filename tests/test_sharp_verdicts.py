"""Sharp verdicts: each check fails at the degradation it exists to detect and never passes a run
that judges nothing. Every case is one a user runs (the shipped scenarios' own values), and
each verdict is set beside an independent analysis written here: the linear sampled recursion
of the double integrator, the energy identity with the split step, a pendulum's gravity torque,
the delay margin found by bisection on the runs."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mocosim.pipeline.batch.margin import find_margin, predicted_margin
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import validate as V

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
PENDULUM = ROOT / "tests" / "data" / "pendulum.urdf"


def _log(tmp_path, cache, scenario, sets=(), name="run"):
    sc = Scenario.load(scenario, list(sets))
    log, res = run_scenario(sc, tmp_path, log_path=tmp_path / f"{name}.mcap", cache_dir=cache)
    assert res.completed, res.reason
    return log


def _by(log):
    return {r.check: r for r in V.validate_log(log).results}


def _linear_hold(t, e0, omega, xi, delay_steps=0):
    """The double integrator under the held w of [14.24] (regulation), with `delay_steps` periods
    on the command and the first command held before it arrives (latency.initial: first)."""
    Kp, Kd = omega * omega, 2 * xi * omega
    e, de = np.empty((len(t), len(e0))), np.empty((len(t), len(e0)))
    e[0], de[0] = e0, 0.0
    sent = []
    for k, h in enumerate(np.diff(t)):
        sent.append(Kd * de[k] + Kp * e[k])
        w = sent[max(0, k - delay_steps)]
        e[k + 1], de[k + 1] = e[k] + h * de[k] - 0.5 * h * h * w, de[k] - h * w
    return e


# ---- error_dynamics: the examples of the issue ----------------------------------------------------
@pytest.fixture(scope="module")
def planar2_runs(tmp_path_factory, cache):
    """planar2, computed torque, omega 20, xi 1, h 1 ms, from [0.35, 0.55] to [0.3, 0.5]: as shipped, with
    5 ms of actuator latency, with a 50 % model error, and with xi = 0.3."""
    out = tmp_path_factory.mktemp("planar2")
    scen = SCEN / "planar2_computed_torque.yaml"
    return {name: _log(out, cache, scen, sets, name) for name, sets in (
        ("exact", []), ("latency_5ms", ["latency.actuator=5ms"]),
        ("model_error_50", ["controller.model.param_error=0.5"]), ("xi_0.3", ["controller.xi=0.3"]))}


def test_error_dynamics_fails_at_5ms_and_at_a_50_percent_model_error_and_holds_with_neither(planar2_runs):
    """The hold alone moves e by 0.00019 rad from [14.25] (the linear recursion here agrees to 1 %);
    5 ms of latency moves it about 11 times that, a 50 % model error about 13 times ([14.28])."""
    exact = _by(planar2_runs["exact"])["error_dynamics"]
    assert exact.passed is True
    hold = exact.values["hold_effect"]
    rd = V.RunData(V.read_log(planar2_runs["exact"]))
    closed = V.C.error_dynamics_solution(rd.t, rd.e[0], rd.de[0], np.full(2, 400.0), np.full(2, 40.0))
    linear = float(np.abs(_linear_hold(rd.t, rd.e[0], 20.0, 1.0) - closed).max())
    assert hold == pytest.approx(linear, rel=0.01) and hold == pytest.approx(1.9e-4, rel=0.02)
    for name, low in (("latency_5ms", 8.0), ("model_error_50", 8.0)):
        r = _by(planar2_runs[name])["error_dynamics"]
        assert r.passed is False, (name, r.detail)
        assert r.values["max_deviation"] > low * hold
        assert r.t_first is not None and r.t_first < 0.05  # seen within the first few periods of the transient


def test_error_dynamics_fails_at_one_period_of_latency_as_the_linear_recursion_says(tmp_path, cache):
    """One period on the torque path (the first command held): the delayed recursion deviates from
    the undelayed one by about twice the hold's effect, so the claim fails; the same run's verdict."""
    log = _log(tmp_path, cache, SCEN / "planar2_computed_torque.yaml", ["latency.actuator=1ms"])
    r = _by(log)["error_dynamics"]
    rd = V.RunData(V.read_log(log))
    undelayed, delayed = _linear_hold(rd.t, rd.e[0], 20.0, 1.0), _linear_hold(rd.t, rd.e[0], 20.0, 1.0, 1)
    predicted = float(np.abs(delayed - undelayed).max())
    assert predicted > V.HOLD_FACTOR * r.values["hold_effect"]
    assert r.passed is False and r.values["max_deviation"] == pytest.approx(predicted, rel=0.05)


def test_exponential_rate_holds_for_xi_0_3_with_an_exact_model(planar2_runs):
    """xi = 0.3: the slowest pole decays at xi omega = 6 1/s (omega / 2 = 10 was the old default)."""
    r = _by(planar2_runs["xi_0.3"])["exponential_rate"]
    assert r.passed is True, r.detail
    assert "slowest pole 6 1/s" in r.detail and 4.0 < r.values["rate"] - r.margin < 6.0
    assert _by(planar2_runs["xi_0.3"])["error_dynamics"].passed is True


@pytest.mark.parametrize("xi", [0.3, 0.7, 1.0, 2.0])
@pytest.mark.parametrize("period", ["0.5ms", "1ms", "2ms", "4ms"])
def test_the_computed_torque_claims_hold_on_exact_undelayed_runs(tmp_path, cache, xi, period):
    """The built-to-hold side: xi from 0.3 to 2, periods of 0.5 to 4 ms, an exact model, no delay."""
    log = _log(tmp_path, cache, SCEN / "planar2_computed_torque.yaml",
               [f"controller.xi={xi}", f"period={period}", "checks.converges.eps=0.002"])
    report = V.validate_log(log)
    assert report.passed, [(r.check, r.detail) for r in report.results if r.passed is not True]
    assert {r.check for r in report.results if r.passed} >= {"error_dynamics", "exponential_rate", "converges"}


# ---- rates: none that cannot fail -----------------------------------------------------------------
def test_wens_law_with_an_unknown_payload_passes_no_rate_claim(tmp_path, cache):
    """[14.71] on the PUMA with a 2 kg payload its model lacks: the chapter gives no rate, so none is
    judged by default (a rate of 1e-9 was no claim); asked for without a rate it is not judged; the
    payload breaks convergence."""
    log = _log(tmp_path, cache, SCEN / "puma560_lyapunov_wen.yaml", ["plant.model.payload.mass=2"])
    r = _by(log)
    assert "exponential_rate" not in r and r["converges"].passed is False
    log = _log(tmp_path, cache, SCEN / "puma560_lyapunov_wen.yaml",
               ["plant.model.payload.mass=2", "checks.exponential_rate=true"], "asked")
    rate = _by(log)["exponential_rate"]
    assert rate.passed is None and "gives no rate" in rate.detail


# ---- energy and saturation ------------------------------------------------------------------------
@pytest.mark.parametrize("latency", ["0.5ms", "1.7ms"])
def test_energy_balance_counts_the_step_the_master_splits(tmp_path, cache, latency, monkeypatch):
    """A latency that is not a whole number of periods: the torque applied at t_k acts until the
    arrival t_k + f, the next one after; counted so, [14.45] closes to round-off; counted as held
    over the whole step (the old rule) it fails by orders of magnitude."""
    log = _log(tmp_path, cache, SCEN / "planar2_computed_torque.yaml",
               [f"latency.actuator={latency}", "checks.energy_balance=true"])
    r = _by(log)["energy_balance"]
    assert r.passed is True and "split at the torque's arrival" in r.detail
    rd = V.RunData(V.read_log(log))
    assert rd.actuator_latency_ns == int(float(latency[:-2]) * 1e6)
    rd.actuator_latency_ns = 0  # the step held whole
    assert V._run_check("energy_balance", {}, rd, None, None, str(log)).passed is False


@pytest.fixture(scope="module")
def saturating_pendulum(tmp_path_factory, cache):
    """PD + gravity lifts a 2 kg pendulum (gravity torque up to 9.81 N m) through a plant that
    saturates at 10.5 N m: the start's command is 5.5 times that, 27 % of the samples saturate."""
    out = tmp_path_factory.mktemp("pendulum")
    doc = {"name": "pendulum_saturating", "robot": str(PENDULUM), "period": "1ms", "duration": 3.0,
           "plant": {"q0": [0.0], "friction": 0, "tau_max": [10.5]},
           "controller": {"law": "pd_gravity", "Kp": [60], "Kd": [12]},
           "trajectory": {"kind": "constant", "q_goal": [-0.8]}}
    path = out / "pendulum.yaml"
    path.write_text(yaml.safe_dump(doc))
    return _log(out, cache, path), path


def test_a_saturating_run_does_not_pass(saturating_pendulum):
    log, _ = saturating_pendulum
    rd = V.RunData(V.read_log(log))
    frac = float(np.mean(np.abs(rd.tau_cmd) > 10.5))
    assert 0.1 < frac < 0.5 and np.abs(rd.tau).max() <= 10.5 + 1e-12  # the applied torque is saturated
    report = V.validate_log(log)
    r = {x.check: x for x in report.results}
    assert r["bounded"].passed is False and "|tau commanded|" in r["bounded"].detail
    for claim in ("lyapunov_nonincreasing", "vdot_bound", "converges"):
        assert r[claim].passed is None and "no saturation" in r[claim].detail, claim
    assert not report.passed and report.judged == 0


def test_the_saturating_run_exits_1_from_the_command_line(saturating_pendulum):
    log, _ = saturating_pendulum
    out = CliRunner().invoke(main, ["validate", str(log)])
    assert out.exit_code == 1 and "no claim judged" in out.output


# ---- conditions, vacuous passes, typos --------------------------------------------------------------
def test_pd_gravity_with_a_moving_reference_is_not_applicable_and_no_pass(tmp_path, cache):
    """[14.11]-[14.16] are for regulation: on a sine reference they are not applicable (with when the
    condition broke), never failed as if the chapter promised them; the run judges no claim: exit 1."""
    log = _log(tmp_path, cache, SCEN / "panda_pd_gravity.yaml", [
        "duration=1", "checks.converges.t_settle=0.5",
        "trajectory={kind: sines, amplitude: [[0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1], [0, 0, 0, 0, 0, 0, 0], "
        "[0, 0, 0, 0, 0, 0, 0]], omega: 2.0}"])
    report = V.validate_log(log)
    r = {x.check: x for x in report.results}
    for claim in ("lyapunov_nonincreasing", "vdot_bound", "converges"):
        assert r[claim].passed is None, claim
        assert r[claim].detail.startswith("not applicable (condition regulation (q_d constant) violated at t = 0.001 s")
    assert r["bounded"].passed is True and report.judged == 0 and not report.passed
    out = CliRunner().invoke(main, ["validate", str(log)])
    assert out.exit_code == 1 and "no claim judged" in out.output


def test_a_reference_that_never_moves_from_a_run_at_rest_judges_nothing(tmp_path, cache):
    """A quintic without q_start and q_goal starts and ends at q0: nothing moves, and the passes it
    would get are 'not exercised'."""
    log = _log(tmp_path, cache, SCEN / "panda_computed_torque.yaml",
               ["duration=1", "plant.q0=home", "trajectory={kind: quintic, t_start: 0.2, T: 0.5}"])
    report = V.validate_log(log)
    for r in report.results:
        if r.check != "bounded":
            assert r.passed is None and r.detail.startswith("not exercised"), r.check
    assert report.judged == 0 and not report.passed
    # one micro-radian more than the floor from the reference: judged again
    log = _log(tmp_path, cache, SCEN / "panda_computed_torque.yaml",
               ["duration=1", "plant.q0=[0, -0.785396, 0, -2.356194, 0, 1.570796, 0.785398]",
                "trajectory={kind: quintic, q_start: home, q_goal: home, t_start: 0.2, T: 0.5}"], "moved")
    assert V.validate_log(log).judged > 0


def test_a_typo_in_a_checks_setting_is_refused_naming_the_key(tmp_path, cache):
    with pytest.raises(UserError) as info:
        Scenario.load(SCEN / "planar2_computed_torque.yaml", ["checks.converges={epss: 1e-4}"])
    assert info.value.key == "checks.converges.epss" and "did you mean 'eps'" in info.value.detail
    out = CliRunner().invoke(main, ["run", str(SCEN / "planar2_computed_torque.yaml"), "-o", str(tmp_path),
                                    "--set", "checks.converges={epss: 1e-4}"])
    assert out.exit_code == 2 and "checks.converges.epss" in out.output and "Traceback" not in out.output
    with pytest.raises(UserError) as info:
        Scenario.load(SCEN / "planar2_computed_torque.yaml", ["checks.bounded={x: 1}"])
    assert "(valid: chi, e, tau)" in info.value.detail


# ---- the margin: a prediction that is safe ------------------------------------------------------------
UR5 = {"name": "ur5_computed_torque", "robot": "ur5", "period": "2ms", "duration": 6.0,
       "plant": {"q0": [0.05, -1.5208, 1.6208, -1.5208, -1.5208, 0.05], "friction": 0},
       "controller": {"law": "computed_torque", "omega": 8, "xi": 0.7},
       "trajectory": {"kind": "constant", "q_goal": "home"}, "latency": {"initial": "first"},
       "checks": {"exponential_rate": {"rate": 0.02}}}


def _puma_urdf(tmp_path) -> dict:
    """The PUMA 560 as a URDF (gravity, no friction, no rotor inertia): computed torque on it is exact."""
    from mocosim.controllers.robots import robot_spec

    urdf = tmp_path / "puma560.urdf"
    urdf.write_text(robot_spec("puma560")["urdf"])
    return {"name": "puma560_computed_torque", "robot": str(urdf), "period": "1ms", "duration": 6.0,
            "plant": {"q0": [0.05, 0.8354, 3.1916, 0.05, 0.8354, 0.05], "friction": 0},
            "controller": {"law": "computed_torque", "omega": 10, "xi": 1},
            "trajectory": {"kind": "constant", "q_goal": [0, 0.785398, 3.141593, 0, 0.785398, 0]},
            "latency": {"initial": "first"}, "checks": {"exponential_rate": {"rate": 0.02}}}


@pytest.mark.parametrize("robot, without_gravity", [("ur5", 91.14e6), ("puma560", 64.24e6)])
def test_the_margin_is_predicted_with_the_delayed_gravity_compensation(tmp_path, cache, robot, without_gravity):
    """The double integrator alone predicts 91.14 ms (UR5, omega 8, xi 0.7, h 2 ms), where a run at 90 ms
    diverges; linearised with gravity compensated from the delayed state it predicts 82.5 ms. The
    bisected boundary of the runs is within 3 % of the prediction, and below the double integrator's."""
    doc = UR5 if robot == "ur5" else _puma_urdf(tmp_path)
    path = tmp_path / f"{robot}.yaml"
    path.write_text(yaml.safe_dump(doc))
    predicted, how = predicted_margin(Scenario.load(path), "latency.actuator")
    assert "gravity" in how and predicted < without_gravity
    if robot == "ur5":
        assert predicted == pytest.approx(82.5e6, rel=0.002)
    r = find_margin(path, "latency.actuator", "exponential_rate", f"{0.95 * predicted:.0f}ns",
                    f"{1.05 * predicted:.0f}ns", f"{0.005 * predicted:.0f}ns", out_dir=tmp_path / "m",
                    cache_dir=cache)
    assert r.flipped and r.verdict_lo == "pass" and r.verdict_hi == "fail"
    assert abs(r.boundary - predicted) <= 0.03 * predicted, (r.boundary, predicted)


def test_no_number_where_no_exact_prediction_exists():
    """A model error, Coulomb friction, a law that is not computed torque, another key: said so."""
    cases = [("panda_computed_torque.yaml", ["controller.model.param_error=0.2"], "latency.actuator", "model error"),
             ("panda_pd_gravity.yaml", [], "latency.actuator", "computed torque only"),
             ("panda_computed_torque.yaml", [], "controller.omega", "the actuator or sensor latency, or latency.actuator.high"),
             ("planar2_computed_torque.yaml", ["plant.tau_max=[5, 5]"], "latency.actuator", "saturates")]
    for scen, sets, key, words in cases:
        value, how = predicted_margin(Scenario.load(SCEN / scen, sets), key)
        assert value is None and words in how, (scen, how)
    puma = {"name": "p", "robot": "puma560", "period": "1ms", "duration": 1.0, "plant": {"q0": "qn"},
            "controller": {"law": "computed_torque"}, "trajectory": {"kind": "constant", "q_goal": "qn"}}
    value, how = predicted_margin(Scenario(puma, "<puma>"), "latency.actuator")
    assert value is None and "Coulomb" in how
    puma["plant"]["friction"] = 0
    value, how = predicted_margin(Scenario(puma, "<puma>"), "latency.actuator")
    assert value is None and "plant.friction: 0" in how


def test_a_sensor_latency_counts_in_whole_periods():
    """The law reads the newest sample arrived by its instant: a sensor latency L acts as ceil(L/h)
    periods; the boundary along latency.sensor is the last whole period inside the margin."""
    sc = Scenario.load(SCEN / "planar2_computed_torque.yaml")
    total, _ = predicted_margin(sc, "latency.actuator")  # 31.87 ms at omega 20, xi 1, h 1 ms
    assert total == pytest.approx(31.87e6, rel=1e-3)
    sensor, _ = predicted_margin(sc, "latency.sensor")
    assert sensor == 31e6
    with_sensor, _ = predicted_margin(Scenario.load(SCEN / "planar2_computed_torque.yaml",
                                                    ["latency.sensor=0.3ms"]), "latency.actuator")
    assert with_sensor == pytest.approx(total - 1e6, abs=1)
