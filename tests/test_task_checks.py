"""The task-space claims as the validator judges them ([14.36] on the position error, its
exponential rate, the self motion of the redundant arm), against quantities computed here from
pinocchio directly and the closed-form solution of e'' + 2 omega e' + omega^2 e = 0 (xi = 1):
e(t) = (e0 + (de0 + omega e0) t) exp(-omega t); the hold's tolerance with the L1 norm of
t exp(-omega t), which is 1 / omega^2."""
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
    dref = (de[0] - w * (de[0] + w * e[0]) * t) * np.exp(-w * t)
    cmd = ddX_d[:, :3] + 2 * w * dref + w * w * ref  # w = p_d'' + Kd e' + Kp e along the ideal solution
    tol = 2.0 * np.max(np.abs(np.diff(cmd, axis=0)).max(axis=0) / (w * w)) + 1e-6
    return e, de, ref, tol, w


def test_the_task_error_dynamics_against_pinocchio_and_the_closed_form(offset_run):
    rd, _ = offset_run
    assert np.allclose(rd.gains["xi"], 1.0) and np.allclose(rd.gains["omega"], rd.gains["omega"][0])
    e, de, ref, tol, w = _by_hand(rd)
    assert 5e-3 < np.abs(e[0]).max() < 2e-2  # 9 mm off the line
    Kp, Kd = rd.task_gains()
    assert np.allclose(Kp, w * w, rtol=1e-15) and np.allclose(Kd, 2 * w, rtol=1e-15) and Kp.shape == (6,)
    assert np.allclose(rd.task_error()[:, :3], e, atol=1e-15)
    floor = rd.task_zoh_floor(e[0], de[0], rd.field("/trajectory/ddX_d")[:, :3], Kp[:3], Kd[:3])
    assert floor == pytest.approx(tol, rel=1e-3)  # the L1 norm integrated numerically: 1/omega^2 to 1e-4
    res = V._task_error_dynamics({}, rd, "x")
    dev = np.abs(e - ref).max(axis=1)
    assert res.passed and res.values["max_deviation"] == pytest.approx(dev.max(), rel=1e-9, abs=1e-15)
    assert res.t_worst == pytest.approx(rd.t[int(np.argmax(dev))], abs=1e-12) and res.unit == "m"
    assert res.margin == pytest.approx(floor - dev.max(), rel=1e-9)
    worst_axis = "xyz"[int(np.argmax(np.abs(e - ref)[int(np.argmax(dev))]))]
    assert f"(axis {worst_axis})" in res.detail and " m " in res.detail and "[14.36] (position)" in res.detail
    assert np.abs(de[0]).max() > 5e-3  # the arm moves at t = 0: e'(0) = p_d'(0) - J_v q'(0) matters
    with pytest.raises(V.UserError) as err:
        V._task_error_dynamics({"tol": "x"}, rd, "s.yaml")
    assert (err.value.file, err.value.key) == ("s.yaml", "checks.error_dynamics.tol")
    tight = V._task_error_dynamics({"tol": 0.5 * dev.max()}, rd, "x")  # a tolerance below what it deviates
    assert not tight.passed and tight.t_first == pytest.approx(rd.t[int(np.argmax(dev > 0.5 * dev.max()))], abs=1e-12)


def test_the_task_rate_and_the_checks_of_the_run(offset_run):
    """The validator's verdicts on the offset run, and the exponential rate on the position part
    with the hold's floor in task coordinates."""
    rd, log = offset_run
    e, de, ref, tol, w = _by_hand(rd)
    report = {r.check: r for r in V.validate_log(log).results}
    assert report["error_dynamics"].passed and report["error_dynamics"].unit == "m"
    rate = report["exponential_rate"]
    assert rate.passed and rate.unit == "1/s" and rate.margin == pytest.approx(rate.values["rate"] - 0.5 * w, rel=1e-12)


def test_the_task_checks_need_the_trajectory_they_judge(offset_run):
    rd, log = offset_run
    for topic in ("/trajectory/ddX_d", "/trajectory/dX_d", "/trajectory/X_d"):
        rd2 = V.RunData(V.read_log(log))
        rd2.log.signals.pop(topic)
        res = V._task_error_dynamics({}, rd2, "x")
        assert (res.check, res.passed, res.detail) == ("error_dynamics", None, "needs /trajectory/X_d, dX_d and ddX_d")
    rd3 = V.RunData(V.read_log(log))
    rd3.log.signals.pop("/trajectory/X_d")
    assert rd3.task_error() is None


def test_the_task_error_dynamics_names_its_axes_and_its_equation(offset_run, monkeypatch):
    """The position part is judged per axis x, y, z with the gains of those three axes, and the
    report names [14.36]: what the check hands C.error_dynamics, seen by a wrapper."""
    rd, _ = offset_run
    seen = {}
    real = V.C.error_dynamics

    def spy(t, e, de, Kp, Kd, tol, **kw):
        seen.update(Kp=np.array(Kp), Kd=np.array(Kd), e=e, **kw)
        return real(t, e, de, Kp, Kd, tol, **kw)
    monkeypatch.setattr(V.C, "error_dynamics", spy)
    res = V._task_error_dynamics({}, rd, "x")
    Kp, Kd = rd.task_gains()
    assert seen["names"] == ["x", "y", "z"] and seen["eq"] == "[14.36] (position)"
    np.testing.assert_array_equal(seen["Kp"], Kp[:3])
    np.testing.assert_array_equal(seen["Kd"], Kd[:3])
    assert seen["e"].shape == (len(rd.t), 3) and res.unit == "m"


def test_the_task_hold_floor_takes_each_axis_with_its_own_gains(offset_run):
    """safety max_j(dw_j L1_j) + 1e-6, per axis: dw_j the largest change over a period of axis j's
    w along its ideal solution, L1_j that of 1/(s^2 + Kd_j s + Kp_j) (gains differing per axis
    here, so that the largest dw and the largest L1 are on different axes); one sample: 1e-6."""
    rd, _ = offset_run
    e, de, _, _, _ = _by_hand(rd)
    ddX = rd.field("/trajectory/ddX_d")[:, :3]
    Kp, Kd = np.array([400.0, 25.0, 100.0]), np.array([40.0, 10.0, 20.0])
    t = rd.t[:len(ddX)]
    floor = rd.task_zoh_floor(e[0], de[0], ddX, Kp, Kd, safety=3.0)
    terms = []
    for j in range(3):
        ref, dref = V.C.error_dynamics_solution(t, e[0, j:j + 1], de[0, j:j + 1], Kp[j:j + 1], Kd[j:j + 1],
                                                derivative=True)
        w = ddX[:, j] + Kd[j] * dref[:, 0] + Kp[j] * ref[:, 0]
        terms.append(np.abs(np.diff(w)).max() * V.C.impulse_l1(Kp[j], Kd[j]))
    assert floor == pytest.approx(3.0 * max(terms) + 1e-6, rel=1e-12)
    dws = [terms[j] / V.C.impulse_l1(Kp[j], Kd[j]) for j in range(3)]
    l1s = [V.C.impulse_l1(Kp[j], Kd[j]) for j in range(3)]
    assert int(np.argmax(dws)) != int(np.argmax(l1s))  # the per-axis pairing matters here
    assert rd.task_zoh_floor(e[0], de[0], ddX[:1], Kp, Kd) == 1e-6
