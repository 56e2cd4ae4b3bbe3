"""Every numerical floor and factor of the validator at its edge: a value just inside it passes, just
outside fails, with the number written here (so a floor made looser, or a factor changed, fails a
test): the Lyapunov checks' per-step floor and hold bound, error_dynamics' floor, the default
rate's margin, the exercise floor, the singular-Jacobian ratio, the saturation test, the energy
identity's tolerance."""
import numpy as np
import pytest

from corpus import scenario_doc
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import validate as V

EDGE = 1e-3  # just inside: (1 - EDGE) times the floor; just outside: (1 + EDGE) times it


def _rd(tmp_path, cache, doc):
    log, res = run_scenario(Scenario(doc, "<floors>"), tmp_path, cache_dir=cache)
    assert res.completed
    return V.RunData(V.read_log(log)), log


@pytest.fixture(scope="module")
def pd_run(tmp_path_factory, cache):
    """PD + gravity regulation on planar2, 0.5 s."""
    return _rd(tmp_path_factory.mktemp("pd"), cache, scenario_doc("pd_gravity", "holds", duration=0.5))


@pytest.fixture(scope="module")
def ct_run(tmp_path_factory, cache):
    """Computed torque regulation on planar2, 1 s, from 0.05 rad off the goal."""
    return _rd(tmp_path_factory.mktemp("ct"), cache, scenario_doc("computed_torque", "holds", duration=1.0))


def _decreasing_V_with_one_rise(t, rise, k):
    Vs = 1.0 - 0.5 * t / t[-1]  # V(0) = 1
    Vs[k + 1:] += rise + (Vs[k] - Vs[k + 1])  # a rise of `rise` over step k, then decreasing again
    return Vs


def _fresh(run):
    """A RunData of the fixture's log of its own (a test edits its signals)."""
    return V.RunData(V.read_log(run[1])), run[1]


@pytest.mark.parametrize("scale, ok", [(1 - EDGE, True), (1 + EDGE, False)])
def test_the_lyapunov_per_step_floor_is_1e_12_plus_1e_9_of_v0(pd_run, scale, ok):
    """A rise the hold does not explain (its passive output zero: no hold bound) between 1e-9 V(0) and
    1e-8 V(0): the per-step floor 1e-12 + 1e-9 V(0) is what it is judged against, not the budget."""
    rd, log = pd_run
    t = rd.t
    floor = 1e-12 + 1e-9 * 1.0
    Vs = _decreasing_V_with_one_rise(t, scale * floor, len(t) // 2)
    lyap = (Vs, np.zeros_like(Vs), np.zeros_like(rd.dq), 0.0, "test")
    r = V._run_check("lyapunov_nonincreasing", {}, rd, lyap, None, str(log))
    assert r.passed is ok, r.detail
    budget, _ = V._lyapunov_budget({}, rd, Vs, str(log), "lyapunov_nonincreasing")
    assert budget > 100 * floor  # the budget would have allowed it: the per-step floor decides


@pytest.mark.parametrize("scale, ok", [(1 - EDGE, True), (1 + EDGE, False)])
def test_the_lyapunov_per_step_hold_bound_is_h_max_y_times_the_torque_step(pd_run, scale, ok):
    """The hold explains at most h max(|y_k|, |y_k+1|) |u_k+1 - u_k| of a rise over step k (u the commanded
    torque): a rise of that (plus the floor) times 1 -+ 1e-3."""
    rd, log = pd_run
    t = rd.t
    k = len(t) // 4
    y = np.zeros_like(rd.dq)
    y[k] = y[k + 1] = [1.0, 0.0]
    u = rd.tau_cmd
    hold = (t[k + 1] - t[k]) * 1.0 * float(np.linalg.norm(u[k + 1] - u[k]))
    assert hold > 1e-6
    Vs = _decreasing_V_with_one_rise(t, scale * (hold + 1e-12 + 1e-9), k)
    r = V._run_check("lyapunov_nonincreasing", {}, rd, (Vs, np.zeros_like(Vs), y, 0.0, "test"), None, str(log))
    assert r.passed is ok, r.detail


@pytest.mark.parametrize("scale, ok", [(1 - EDGE, True), (1 + EDGE, False)])
def test_error_dynamics_floor_is_1e_8_rad(tmp_path_factory, cache, scale, ok):
    """From the goal at rest the hold has no effect (H = 0): the tolerance is the floor alone, 1e-8 rad."""
    doc = scenario_doc("computed_torque", "holds", duration=0.2)
    doc["plant"]["q0"] = [0.3, 0.5]
    rd, log = _rd(tmp_path_factory.mktemp("rest"), cache, doc)
    assert np.abs(rd.e).max() < 1e-14
    rd.e = rd.e.copy()
    rd.e[len(rd.t) // 2, 1] += scale * 1e-8
    r = V._run_check("error_dynamics", {}, rd, None, None, str(log))
    assert r.values["hold_effect"] < 1e-15 and r.passed is ok, r.detail


@pytest.mark.parametrize("scale, ok", [(1 + EDGE, True), (1 - EDGE, False)])
def test_the_default_rate_is_0_8_of_the_chapters_solutions_rate(ct_run, scale, ok):
    """A run decaying as a pure exponential at 0.8 x (1 -+ 1e-3) of the rate the fit finds on the
    closed-form solution of [14.25] from the run's e(0), e'(0)."""
    rd, log = _fresh(ct_run)
    t = rd.t
    e_s, e_star, _, _ = rd.hold_effect()
    floor = 1.5 * float(np.abs(e_s - e_star).max()) + 1e-8
    closed = V.C.error_dynamics_solution(t, rd.e[0], rd.de[0], np.full(2, 400.0), np.full(2, 40.0))
    fit = V.C.exponential_rate(t, closed, 0.0, floor=floor).values["rate"]
    assert 12.0 < fit < 16.0  # (1 + omega t) e^{-omega t} over its first decades, omega = 20
    rd.e = rd.e[0] * np.exp(-scale * 0.8 * fit * t)[:, None]
    rd.__dict__["_memo"] = {}
    r = V._run_check("exponential_rate", {}, rd, None, rd.e, str(log))
    assert r.passed is ok and r.values["rate"] == pytest.approx(scale * 0.8 * fit, rel=1e-9), r.detail


@pytest.mark.parametrize("offset, judged", [(0.9e-6, False), (1.1e-6, True)])
def test_the_exercise_floor_is_a_micro_radian(tmp_path, cache, offset, judged):
    """A constant reference and a start |e(0)| below 1e-6 rad judges nothing; just above it, it does."""
    doc = scenario_doc("computed_torque", "holds", duration=0.3)
    doc["plant"]["q0"] = [0.3 + offset, 0.5]
    doc["checks"] = {"converges": False}
    rd, log = _rd(tmp_path, cache, doc)
    report = V.validate_log(log)
    assert (report.judged > 0) is judged, [(r.check, r.detail) for r in report.results]


@pytest.fixture(scope="module")
def task_run(tmp_path_factory, cache):
    """The panda's task-space computed torque [14.33] + [14.35], 0.05 s of a moving reference."""
    doc = {"name": "task", "robot": "panda", "period": "1ms", "duration": 0.05, "plant": {"q0": "home"},
           "controller": {"law": "task_computed_torque", "omega": 20, "q_rest": "home"},
           "trajectory": {"kind": "task_quintic", "dp": [0.1, 0.0, 0.0], "t_start": 0.0, "T": 1.0}}
    return _rd(tmp_path_factory.mktemp("task"), cache, doc)


@pytest.mark.parametrize("ratio, holds", [(1.001e-3, True), (1e-3, True), (0.999e-3, False)])
def test_a_task_jacobian_is_singular_below_1e_3_of_its_largest_singular_value(task_run, ratio, holds, monkeypatch):
    """J's singular values 2 (1, 0.9, 0.8, 0.7, 0.6, r) in a non-diagonal J (its rows and columns permuted
    and signed: the singular values exact, so 1e-3 is the edge itself), r = 0.5 up to the 20th sample and
    `ratio` from it: the condition holds at ratio >= 1e-3, breaks at the 20th sample below it, and names
    the smallest singular value and the ratio it saw."""
    from mocosim.controllers.model import RobotModel

    rd, _ = _fresh(task_run)
    U = np.eye(6)[[2, 5, 0, 4, 1, 3]] * [1, -1, 1, 1, -1, 1]
    W = np.eye(7)[[3, 0, 6, 1, 5, 2, 4]] * [-1, 1, 1, -1, 1, 1, 1]

    def jacobian(self, q):  # (6, 7), rank 6, at the logged q of sample k
        k = int(np.flatnonzero((rd.q == q).all(axis=1))[0])
        s = 2.0 * np.array([1.0, 0.9, 0.8, 0.7, 0.6, ratio if k >= 20 else 0.5])
        return U @ np.hstack([np.diag(s), np.zeros((6, 1))]) @ W.T

    monkeypatch.setattr(RobotModel, "jacobian", jacobian)
    cond = next(c for c in V.conditions(rd) if c.name.startswith("J non-singular"))
    assert cond.holds is holds and cond.t_broken == (None if holds else pytest.approx(rd.t[20]))
    assert cond.name == "J non-singular (smallest / largest singular value >= 0.001)"
    assert cond.value == f"smallest singular value of J along the run {2 * ratio:.3g} (ratio {ratio:.3g})"


@pytest.mark.parametrize("scale, holds", [(1.0, True), (1 + 1e-9, False)])
def test_the_saturation_condition_at_the_plants_limit(pd_run, scale, holds):
    rd, _ = _fresh(pd_run)
    rd.params = {**rd.params, "plant": {**rd.params["plant"], "tau_max": [3.0, 0.0]}}
    rd.tau_cmd = np.zeros_like(rd.tau_cmd)
    rd.tau_cmd[3, 0] = -3.0 * scale
    rd.tau_cmd[5, 1] = 1e6  # joint 2 has no saturation (tau_max 0)
    cond = V.saturation_condition(rd)
    assert cond.holds is holds and cond.t_broken == (None if holds else pytest.approx(rd.t[3]))


@pytest.mark.parametrize("scale, ok", [(1 - EDGE, True), (1 + EDGE, False)])
def test_the_energy_identitys_tolerance_is_1e_6_of_the_largest_energy(ct_run, scale, ok):
    """planar2 has no friction: the tolerance is 1e-6 max |H| (H from pinocchio's energies, here); a
    torque error that adds that much work (times 1 -+ 1e-3) over one step."""
    import pinocchio as pin

    rd, log = _fresh(ct_run)
    m = rd.plant
    H = [pin.computeKineticEnergy(m.model, m.data, a, b) + pin.computePotentialEnergy(m.model, m.data, a)
         for a, b in zip(rd.q, rd.dq)]
    tol = 1e-6 * float(np.max(np.abs(H)))
    k = int(np.argmax(np.abs(np.diff(rd.q[:, 0]))))
    rd.tau = rd.tau.copy()
    rd.tau[k, 0] += scale * tol / float(rd.q[k + 1, 0] - rd.q[k, 0])
    r = V._run_check("energy_balance", {}, rd, None, None, str(log))
    assert r.passed is ok, r.detail
