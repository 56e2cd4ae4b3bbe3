"""The task-space claims as the validator judges them ([14.36] on the position error, its
exponential rate, the self motion of the redundant arm), against quantities computed here from
pinocchio directly, the closed-form solution of e'' + 2 omega e' + omega^2 e = 0 (xi = 1):
e(t) = (e0 + (de0 + omega e0) t) exp(-omega t), and the linear sampled recursion of [14.34]
(the double integrator under the held w of [14.35]), written here."""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

SCEN = Path(__file__).resolve().parent.parent / "scenarios" / "panda_task_computed_torque.yaml"
OFFSET = ["trajectory.q_start=home", "plant.q0=[0.03, -0.755398, 0.0, -2.326194, 0.0, 1.570796, 0.785398]",
          "plant.dq0=[0.05, 0.0, -0.04, 0.0, 0.0, 0.03, 0.0]"]  # off the line and moving: e(0), e'(0) != 0


@pytest.fixture(scope="module")
def offset_run(tmp_path_factory, cache):
    log, res = run_scenario(Scenario.load(SCEN, ["duration=0.4"] + OFFSET), tmp_path_factory.mktemp("task"),
                            cache_dir=cache)
    assert res.completed
    return V.RunData(V.read_log(log)), log


def _by_hand(rd):
    """e = p_d - p and e' = p_d' - J_v q' from pinocchio, the closed-form solution from e(0), e'(0)."""
    model = rd.plant.model
    data = model.createData()
    frame = rd.plant.ee_id
    X_d = rd.field("/trajectory/X_d")
    dX_d = rd.field("/trajectory/dX_d")
    ddX_d = rd.field("/trajectory/ddX_d")
    e, de = [], []
    for x, v, q, dq in zip(X_d, dX_d, rd.q, rd.dq):
        pin.framesForwardKinematics(model, data, q)
        e.append(x[:3] - data.oMf[frame].translation)
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        de.append(v[:3] - J[:3] @ dq)
    e, de = np.array(e), np.array(de)
    w = float(rd.gains["omega"][0]) if np.ndim(rd.gains["omega"]) else float(rd.gains["omega"])
    t = rd.t[:, None]
    ref = (e[0] + (de[0] + w * e[0]) * t) * np.exp(-w * t)
    # [14.34] under the hold: p_{k+1} = p_k + h v_k + h^2/2 w_k, v_{k+1} = v_k + h w_k
    h = np.diff(rd.t)
    p, v = np.empty_like(e), np.empty_like(e)
    p[0], v[0] = X_d[0, :3] - e[0], dX_d[0, :3] - de[0]
    for k in range(len(h)):
        cmd = ddX_d[k, :3] + 2 * w * (dX_d[k, :3] - v[k]) + w * w * (X_d[k, :3] - p[k])
        p[k + 1], v[k + 1] = p[k] + h[k] * v[k] + 0.5 * h[k] ** 2 * cmd, v[k] + h[k] * cmd
    return e, de, ref, X_d[:len(rd.t), :3] - p, w


def test_the_task_error_dynamics_against_pinocchio_and_the_closed_form(offset_run):
    rd, _ = offset_run
    assert np.allclose(rd.gains["xi"], 1.0) and np.allclose(rd.gains["omega"], rd.gains["omega"][0])
    e, de, ref, linear, w = _by_hand(rd)
    assert 5e-3 < np.abs(e[0]).max() < 2e-2  # 9 mm off the line
    Kp, Kd = rd.task_gains()
    assert np.allclose(Kp, w * w, rtol=1e-15) and np.allclose(Kd, 2 * w, rtol=1e-15) and Kp.shape == (6,)
    assert np.allclose(rd.task_error()[:, :3], e, atol=1e-15)
    e_s, e_star, e_run, de_run = rd.hold_effect()
    assert np.allclose(e_run, e, atol=1e-15) and np.allclose(de_run, de, atol=1e-15)
    assert np.allclose(e_star, ref, atol=1e-14)  # the chapter's solution, in closed form here
    hold = np.abs(e_s - ref).max()
    assert 1e-5 < hold < 1e-4
    assert np.abs(e_s - linear).max() < 0.02 * hold  # the nonlinear ideal loop is [14.34] under the hold
    res = V._run_check("error_dynamics", {}, rd, None, None, "x")
    dev = np.abs(e - e_s).max(axis=1)
    assert res.passed and res.values["max_deviation"] == pytest.approx(dev.max(), rel=1e-9, abs=1e-15)
    assert dev.max() < 1e-3 * hold  # the run is the ideal loop (the damped inverse: 1e-9 m)
    assert res.values["hold_effect"] == pytest.approx(hold, rel=1e-12) and res.unit == "m"
    assert res.margin == pytest.approx(V.HOLD_FACTOR * hold + V.HOLD_FLOOR - dev.max(), rel=1e-9)
    assert res.t_worst == pytest.approx(rd.t[int(np.argmax(dev))], abs=1e-12)
    assert "(axis " in res.detail and " m " in res.detail and "[14.36] (position)" in res.detail
    assert np.abs(de[0]).max() > 5e-3  # the arm moves at t = 0: e'(0) = p_d'(0) - J_v q'(0) matters
    with pytest.raises(V.UserError) as err:
        V._run_check("error_dynamics", {"tol": "x"}, rd, None, None, "s.yaml")
    assert (err.value.file, err.value.key) == ("s.yaml", "checks.error_dynamics.tol")
    tight = V._run_check("error_dynamics", {"tol": 0.5 * dev.max()}, rd, None, None, "x")  # below what it deviates
    assert not tight.passed and tight.t_first == pytest.approx(rd.t[int(np.argmax(dev > 0.5 * dev.max()))], abs=1e-12)


def test_the_task_rate_and_the_checks_of_the_run(offset_run):
    """The validator's verdicts on the offset run, and the exponential rate on the position part:
    required RATE_MARGIN x the rate the same fit finds on the chapter's solution."""
    rd, log = offset_run
    e, de, ref, _, w = _by_hand(rd)
    report = {r.check: r for r in V.validate_log(log).results}
    assert report["error_dynamics"].passed and report["error_dynamics"].unit == "m"
    rate = report["exponential_rate"]
    e_s, e_star, _, _ = rd.hold_effect()
    floor = (1 + V.HOLD_FACTOR) * np.abs(e_s - e_star).max() + V.HOLD_FLOOR
    fit = V.C.exponential_rate(rd.t, ref, 0.0, floor=floor).values["rate"]
    assert 0.5 * w < fit <= w
    assert rate.passed and rate.unit == "1/s" and rate.margin == pytest.approx(rate.values["rate"] - V.RATE_MARGIN * fit,
                                                                               rel=1e-9)


def test_the_task_checks_need_the_trajectory_they_judge(offset_run):
    rd, log = offset_run
    for topic in ("/trajectory/ddX_d", "/trajectory/dX_d", "/trajectory/X_d"):
        rd2 = V.RunData(V.read_log(log))
        rd2.log.signals.pop(topic)
        for check in ("error_dynamics", "exponential_rate"):
            res = V._run_check(check, {}, rd2, None, None, "x")
            assert (res.check, res.passed, res.detail) == (check, None, f"needs {topic}")
    rd3 = V.RunData(V.read_log(log))
    rd3.log.signals.pop("/trajectory/X_d")
    assert rd3.task_error() is None


def test_the_task_error_dynamics_names_its_axes_and_its_equation(offset_run, monkeypatch):
    """The position part is judged per axis x, y, z, and the report names [14.36]: what the check
    hands C.sampled_error_dynamics, seen by a wrapper."""
    rd, _ = offset_run
    seen = {}
    real = V.C.sampled_error_dynamics

    def spy(t, e, e_ideal, e_chapter, factor, floor, names=None, eq="", unit="", label=""):
        seen.update(e=e, names=names, eq=eq, unit=unit, label=label, factor=factor, floor=floor)
        return real(t, e, e_ideal, e_chapter, factor, floor, names, eq, unit, label)
    monkeypatch.setattr(V.C, "sampled_error_dynamics", spy)
    res = V._run_check("error_dynamics", {}, rd, None, None, "x")
    assert seen["names"] == ["x", "y", "z"] and seen["eq"] == "[14.36] (position)" and seen["label"] == "axis"
    assert (seen["factor"], seen["floor"]) == (V.HOLD_FACTOR, V.HOLD_FLOOR)
    assert seen["e"].shape == (len(rd.t), 3) and res.unit == "m" and seen["unit"] == "m"
