"""The validator's tolerances recomputed by hand (closed forms, an independent formula) and
tried at their edge: a log just inside passes, just outside fails. The models it uses are the
plant's true ones, whatever the controller believed."""
import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from mocosim.controllers.adaptive import AdaptiveComputedTorque, estimated_inertia_eigenvalues, lyapunov_P
from mocosim.controllers.model import RobotModel
from mocosim.controllers.robots import robot_spec
from corpus import scenario_doc
from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario


def _rd(tmp_path, cache, doc):
    log, res = run_scenario(Scenario(doc, "<tol>"), tmp_path, cache_dir=cache)
    assert res.completed
    return V.RunData(V.read_log(log)), log


def test_zoh_tolerance_is_the_per_step_bound_of_each_step(tmp_path, cache):
    """h max(|y_k|, |y_k+1|) |u_k+1 - u_k| step by step (not the run's largest |y|)."""
    rd, _ = _rd(tmp_path, cache, scenario_doc("pd_gravity", "holds", duration=0.2))
    y, u, h = rd.dq, rd.tau_cmd, np.diff(rd.t)
    by_hand = np.array([h[k] * max(np.linalg.norm(y[k]), np.linalg.norm(y[k + 1])) * np.linalg.norm(u[k + 1] - u[k])
                        for k in range(len(h))])
    assert np.allclose(rd.zoh_tolerance(y), by_hand, rtol=1e-12, atol=0)
    assert by_hand.max() > 2 * by_hand.min() > 0  # it varies along the run: a global max would differ


def test_lyapunov_budget_by_hand_and_at_its_edge(tmp_path, cache):
    """Regulation (d_ref = 0) from rest: V(0) = 1/2 e0^T Kp e0 exactly, B = V(0) (1e-3 + 2 h max Kp/Kd)
    + 1e-12 + 1e-9 V(0); a creep of B (1 - 1e-3) passes, of B (1 + 1e-3) fails."""
    rd, log = _rd(tmp_path, cache, scenario_doc("pd_gravity", "holds", duration=0.5))
    Kp, Kd = np.array([400.0, 200.0]), np.array([80.0, 30.0])
    e0 = np.array([-0.05, -0.05])
    V0 = 0.5 * e0 @ (Kp * e0)
    B = V0 * (1e-3 + 2e-3 * np.max(Kp / Kd)) + 1e-12 + 1e-9 * V0
    lyap = rd.lyapunov()
    assert lyap[0][0] == pytest.approx(V0, rel=1e-12)
    budget, _ = V._lyapunov_budget({}, rd, lyap[0], str(log), "lyapunov_nonincreasing")
    assert budget == pytest.approx(B, rel=1e-12)
    from mocosim.pipeline.validation import checks as C
    t = rd.t
    for scale, ok in ((1 - 1e-3, True), (1 + 1e-3, False)):
        Vs = V0 - 1e-3 * t + np.where(t >= 0.25, scale * B, 0.0)  # decreasing, but one jump up by scale * B
        r = C.lyapunov_nonincreasing(t, Vs, np.inf, budget)
        assert r.passed is ok, (scale, r.detail)


def _linear_sampled_loop(t, e0, de0, Kp, Kd):
    """[14.23] under the hold, regulation: e_{k+1} = e_k + h e'_k - h^2/2 w_k, e'_{k+1} = e'_k - h w_k,
    w_k = Kd e'_k + Kp e_k (q'' = w held over the step, e = q_d - q)."""
    e, de = np.empty((len(t), len(e0))), np.empty((len(t), len(e0)))
    e[0], de[0] = e0, de0
    for k, h in enumerate(np.diff(t)):
        w = Kd * de[k] + Kp * e[k]
        e[k + 1], de[k + 1] = e[k] + h * de[k] - 0.5 * h * h * w, de[k] - h * w
    return e


@pytest.mark.parametrize("omega, xi, period", [(20.0, 1.0, "1ms"), (20.0, 0.3, "4ms"), (8.0, 2.0, "0.5ms")])
def test_error_dynamics_tolerance_by_hand_and_at_its_edge(tmp_path, cache, omega, xi, period):
    """Regulation from rest on planar2 (no gravity): the ideal sampled loop the validator re-simulates
    with the plant's model is, to 1% of the hold's effect, the linear recursion of [14.23] under the
    hold written here; the hold's effect H is its distance to the closed-form solution of [14.25]; the
    tolerance HOLD_FACTOR H + HOLD_FLOOR, and a deviation just inside it passes, just outside fails."""
    doc = scenario_doc("computed_torque", "holds", duration=1.0)
    doc["controller"].update(omega=omega, xi=xi)
    doc["period"] = period
    rd, log = _rd(tmp_path, cache, doc)
    t = rd.t
    Kp, Kd = np.full(2, omega * omega), np.full(2, 2 * xi * omega)
    assert rd.e[0] == pytest.approx([-0.05, -0.05], abs=1e-15) and np.all(rd.de[0] == 0)
    e_s, e_star, e, _ = rd.hold_effect()
    closed = V.C.error_dynamics_solution(t, rd.e[0], rd.de[0], Kp, Kd)
    linear = _linear_sampled_loop(t, rd.e[0], rd.de[0], Kp, Kd)
    H = float(np.abs(e_s - closed).max())
    assert np.allclose(e_star, closed, atol=0) and H > 1e-5
    assert np.abs(e_s - linear).max() < 0.01 * H
    assert np.abs(e - e_s).max() < 1e-12  # the run is the ideal loop: exact model, no delay
    tol = V.HOLD_FACTOR * H + V.HOLD_FLOOR
    r = V._run_check("error_dynamics", {}, rd, None, None, str(log))
    assert r.passed and r.values["tolerance"] == pytest.approx(tol, rel=1e-12)
    k = len(t) // 2
    for scale, ok in ((0.999, True), (1.001, False)):
        rd2 = V.RunData(V.read_log(log))
        rd2.e = rd2.e.copy()
        rd2.e[k] += scale * tol
        rd2.__dict__["_memo"] = {}
        r = V._run_check("error_dynamics", {}, rd2, None, None, str(log))
        assert r.passed is ok, (scale, r.detail)


def test_the_validator_uses_the_plants_true_model_not_the_controllers_belief(tmp_path, cache):
    doc = scenario_doc("pd_gravity", "holds", duration=0.5)
    doc["controller"]["model"] = {"param_error": 0.4}
    doc["checks"]["energy_balance"] = {}
    rd, log = _rd(tmp_path, cache, doc)
    plant = RobotModel(robot_spec("planar2"))
    assert np.array_equal(rd.plant.chi(), plant.chi())
    believed = V._model_from_log(V.read_log(log), "controller")
    assert not np.allclose(believed.chi(), plant.chi())
    v = {r.check: r for r in V.validate_log(log).results}
    assert v["energy_balance"].passed is True  # the plant's energy balances with the plant's model
    rd.plant = believed                         # with the belief it would not
    assert V._run_check("energy_balance", {}, rd, None, None, str(log)).passed is False


def test_the_adaptive_lyapunov_function_carries_the_parameter_error(tmp_path, cache):
    """[14.88]: V(0) = 1/2 e_r(0)^T A e_r(0) + 1/2 chi~(0)^T F chi~(0), chi~ = chi - chi_hat(0)."""
    doc = scenario_doc("adaptive_slotine_li", "holds", duration=0.2)
    doc["controller"]["estimate0"] = 1  # chi_hat(0) = 0 on the adapted (inertial) entries
    rd, log = _rd(tmp_path, cache, doc)
    m = RobotModel(robot_spec("planar2"))
    chi = m.chi()
    adapted = np.zeros(len(chi), dtype=bool)
    adapted[:20] = True  # adapt: 2, the 10 inertial parameters of each of the 2 bodies
    e_r = rd.de[0] + 10.0 * rd.e[0]
    V0 = 0.5 * e_r @ m.A(rd.q[0]) @ e_r + 0.5 * np.sum(chi[adapted] ** 2 / 0.5)
    assert rd.lyapunov()[0][0] == pytest.approx(V0, rel=1e-12)
    assert 0.5 * np.sum(chi[adapted] ** 2 / 0.5) > 10 * 0.5 * e_r @ m.A(rd.q[0]) @ e_r  # the term matters


def test_craigs_update_is_the_gradient_of_14_84():
    """One update: chi_hat+ - chi_hat = h F^-1 Phi(q, dq, ddq)^T A^-1 b^T P x [14.84], with Phi
    from pinocchio's regressor and P from the Lyapunov equation, computed here."""
    m = RobotModel(robot_spec("planar2"))
    law = AdaptiveComputedTorque.create(robot_spec("planar2"), {"omega": 5.0, "gamma": 0.3, "acceleration": 0})
    rng = np.random.default_rng(3)
    u = {"q": rng.uniform(-1, 1, 2), "dq": rng.uniform(-1, 1, 2), "q_d": rng.uniform(-1, 1, 2),
         "dq_d": rng.uniform(-1, 1, 2), "ddq_d": rng.uniform(-1, 1, 2)}
    x0 = law.initial_state()
    h = 1e-3
    x1 = law.update(0.0, u, x0, h)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    P = lyapunov_P(np.full(2, 25.0), np.full(2, 10.0), np.ones(2))
    for j in range(2):  # the Lyapunov equation itself
        a = np.array([[0.0, 1.0], [-25.0, -10.0]])
        assert np.allclose(a.T @ P[j] + P[j] @ a, -np.eye(2), atol=1e-12)
    bPx = P[:, 1, 0] * e + P[:, 1, 1] * de
    A = pin.crba(m.model, m.data, u["q"])
    A = np.triu(A) + np.triu(A, 1).T
    Y = pin.computeJointTorqueRegressor(m.model, m.data, u["q"], u["dq"], np.zeros(2))  # ddq estimate: 0 at first
    grad = Y.T @ np.linalg.solve(A, bPx)
    d = (x1 - x0)[:20]
    assert np.allclose(d, h * 0.3 * grad, rtol=1e-9, atol=1e-15)
    assert np.abs(d).max() > 0


def test_a_check_that_raises_is_a_validator_error_never_a_skip(tmp_path, cache, monkeypatch):
    log, _ = run_scenario(Scenario(scenario_doc("pd_gravity", "holds", duration=0.2), "<tol>"), tmp_path, cache_dir=cache)

    def broken(*a, **k):
        raise IndexError("index 7 is out of bounds")

    monkeypatch.setattr(V.C, "converges", broken)
    rep = V.validate_log(log)
    r = next(c for c in rep.results if c.check == "converges")
    assert r.passed is False and "ERROR" in r.detail and rep.error and not rep.passed
    from mocosim.pipeline.cli import main
    out = CliRunner().invoke(main, ["validate", str(log)])
    assert out.exit_code == 1 and "could not run: IndexError: index 7 is out of bounds" in out.output


def test_the_estimated_inertia_of_craigs_law_is_monitored(tmp_path, cache):
    """[14.84] needs A_hat(q, chi_hat) invertible: the validator computes its eigenvalues along
    the run from the logged estimates; at chi_hat = chi (no adaptation yet) they are A(q)'s."""
    doc = scenario_doc("adaptive_computed_torque", "holds", duration=0.2)
    rd, log = _rd(tmp_path, cache, doc)
    lam = estimated_inertia_eigenvalues(rd.plant, rd.q, rd.motion().chi_hat)
    assert lam.shape == (len(rd.t), 2)  # every sample
    m = RobotModel(robot_spec("planar2"))
    assert np.allclose(lam[0], np.linalg.eigvalsh(m.A(rd.q[0])), rtol=1e-9)
    conds = {c.name: (c.holds, c.value) for c in V.conditions(rd)}
    ok, value = conds["A_hat(q, chi_hat) positive definite, its inverse bounded ([14.84])"]
    assert ok and "smallest eigenvalue of A_hat along the run" in value
    rd.gains = dict(rd.gains)
    chi_hat = rd.log.signals["/controller/chi_hat"]
    chi_hat.fields["data"] = -chi_hat.fields["data"]  # a negated estimate: A_hat negative definite
    rd = V.RunData(rd.log)  # (a RunData computes A_hat once per log)
    ok, value = {c.name: (c.holds, c.value) for c in V.conditions(rd)}["A_hat(q, chi_hat) positive definite, its inverse "
                                                           "bounded ([14.84])"]
    assert not ok
    pd, _ = _rd(tmp_path / "pd", cache, scenario_doc("pd_gravity", "holds", duration=0.02))
    assert pd.estimated_inertia() is None  # no estimate logged: no A_hat
    assert not any("A_hat" in c.name for c in V.conditions(pd))


@pytest.mark.parametrize("law, name, factor", [("adaptive_slotine_li", "1/2 chi~^T F chi~ against V(0)", 0.5),
                                               ("adaptive_computed_torque", "chi~^T F chi~ against V(0)", 1.0)])
def test_the_parameter_error_is_bounded_by_v0(tmp_path, cache, law, name, factor):
    """V non-increasing bounds the parameter term of V by V(0) ([14.88], [14.81]): the run holds it;
    an estimate pushed off by hand so that the term is 2 V(0) (computed here from chi and gamma)
    fails it, naming the term."""
    doc = scenario_doc(law, "holds", duration=0.3)
    doc["controller"]["model"] = {"param_error": -0.3}  # a parameter error to adapt: V(0) > 0
    rd, _ = _rd(tmp_path, cache, doc)
    r = V._run_check("bounded", {}, rd, rd.lyapunov(), rd.e, "<tol>")
    assert r.passed is True
    V0 = float(rd.lyapunov()[0][0])
    chi_true = V.RobotModel(robot_spec("planar2")).chi()
    chi_hat = rd.log.signals["/controller/chi_hat"].fields["data"]
    adapted = rd._adapt_mask(len(chi_true))
    Fw = np.where(adapted, 1.0 / np.broadcast_to(rd.gains["gamma"], chi_true.shape), 0.0)
    tilde = chi_true - chi_hat[-1]
    k = int(np.flatnonzero(adapted)[0])
    others = factor * (float(np.sum(Fw * tilde ** 2)) - Fw[k] * tilde[k] ** 2)
    for target, holds in ((0.999 * V0, True), (1.5 * V0, False)):  # just inside V(0), well outside
        assert others < target
        chi_hat[-1, k] = chi_true[k] - np.sqrt((target - others) / (factor * Fw[k]))
        rd2 = V.RunData(rd.log)
        assert factor * float(np.sum(Fw * (chi_true - chi_hat[-1]) ** 2)) == pytest.approx(target, rel=1e-9)
        r = V._run_check("bounded", {}, rd2, rd2.lyapunov(), rd2.e, "<tol>")
        assert r.passed is holds, r.detail
        if not holds:
            assert name in r.detail


@pytest.mark.parametrize("law, gains", [("computed_torque", {}), ("passivity_reference_velocity", {}),
                                         ("pd_gravity", {}), ("pd_gravity", {"Kp": 4.0, "Kd": 0.5})])
def test_lyapunov_budget_of_a_tracking_run_by_hand(tmp_path, cache, law, gains):
    """B = V(0) (budget + 2 h w_max) + T d_ref^2 / min Kd + abs_tol, with w_max = max(Kp/Kd,
    Lambda) and d_ref the largest change over a period of the ideal torque along the reference,
    A(q_d) q_d'' + C(q_d, q_d') q_d' + Q(q_d) (of w = q_d'' for computed torque, whose Kp, Kd are
    omega^2 and 2 xi omega), from pinocchio here; the scenario's budget and abs_tol replace the
    defaults; and the hold's tolerance uses the law's held command (w for computed torque)."""
    import pinocchio as pin

    doc = scenario_doc(law, "holds", duration=0.3)
    doc["trajectory"] = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0,
                         "q_offset": [0.3, 0.5]}
    doc["plant"]["q0"] = [0.33, 0.47]
    doc["plant"]["friction"] = 0
    if law == "computed_torque":
        doc["controller"].update({"omega": 15.0, "xi": 0.8})
    doc["controller"].update(gains)  # (Kd below 1: w_max = Kp / Kd, not Kp / max(Kd, 1))
    rd, log = _rd(tmp_path, cache, doc)
    g = {k: np.asarray(v, float) for k, v in rd.params["controller"].items()}
    ct = law == "computed_torque"
    Kp = np.broadcast_to(g["omega"] ** 2 if ct else g["Kp"], (2,))
    Kd = np.broadcast_to(2 * g["xi"] * g["omega"] if ct else g["Kd"], (2,))
    w_max = max(np.max(Kp / Kd), np.max(g["Lambda"]) if "Lambda" in g else 0.0)
    model = rd.plant.model
    data = model.createData()
    if ct:
        gam = rd.ddq_d
    else:
        gam = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(rd.q_d, rd.dq_d, rd.ddq_d)])
    d_ref = np.abs(np.diff(gam, axis=0)).max()
    assert d_ref > 0
    V_ = rd.lyapunov()[0]
    V0, T, h = abs(V_[0]), rd.t[-1] - rd.t[0], 1e-3
    assert V0 > 0
    B = V0 * (1e-3 + 2 * h * w_max) + T * d_ref ** 2 / Kd.min() + 1e-12 + 1e-9 * V0
    budget, how = V._lyapunov_budget({}, rd, V_, str(log), "lyapunov_nonincreasing")
    assert budget == pytest.approx(B, rel=1e-9)
    tracking = T * d_ref ** 2 / Kd.min()
    assert how == f"V(0) (0.001 + 2 h w_max = {2 * rd.h * w_max:.3g}) + T d_ref^2/Kd {tracking:.3g} + " \
                  f"{1e-12 + 1e-9 * V0:.3g}"
    B2 = V0 * (0.02 + 2 * h * w_max) + T * d_ref ** 2 / Kd.min() + 1e-6
    assert V._lyapunov_budget({"budget": 0.02, "abs_tol": 1e-6}, rd, V_, str(log), "vdot_bound")[0] == \
        pytest.approx(B2, rel=1e-9)
    with pytest.raises(V.UserError) as err:
        V._lyapunov_budget({"abs_tol": "x"}, rd, V_, str(log), "vdot_bound")
    assert (err.value.file, err.value.key) == (str(log), "checks.vdot_bound.abs_tol")
    y = rd.lyapunov()[2]
    u = rd.field("/controller/w") if ct else rd.tau_cmd
    assert u is not None and len(u) >= len(rd.t)
    u = u[:len(rd.t)]
    yn = np.linalg.norm(y, axis=1)
    by_hand = np.diff(rd.t) * np.maximum(yn[1:], yn[:-1]) * np.linalg.norm(np.diff(u, axis=0), axis=1)
    assert np.allclose(rd.zoh_tolerance(y), by_hand, rtol=1e-12, atol=0)


def test_lyapunov_budget_where_a_gain_is_left_out_or_v0_is_not_finite(tmp_path, cache):
    """Without Kp the hold's rate is Lambda alone (Kp/Kd counts as 0); without Kd, Kd counts as 1
    N m s/rad; a non-finite V(0) adds nothing: the budget is then tracking + 1e-12. Against the
    formula of the docstring written here, on a log's reference and period."""
    doc = scenario_doc("pd_gravity", "holds", duration=0.1)
    doc["trajectory"] = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0,
                         "q_offset": [0.3, 0.5]}
    rd, log = _rd(tmp_path, cache, doc)
    d_ref, T, h = rd.reference_step(), rd.t[-1] - rd.t[0], rd.h
    assert d_ref > 0 and h == pytest.approx(1e-3)
    V_ = np.array([2.0, 1.0])

    def budget(gains, V_=V_):
        rd.gains = {k: np.asarray(v, float) for k, v in gains.items()}
        return V._lyapunov_budget({}, rd, V_, str(log), "lyapunov_nonincreasing")[0]
    assert budget({"Kd": 0.1, "Lambda": 2.0}) == pytest.approx(
        2.0 * (1e-3 + 2 * h * 2.0) + T * d_ref ** 2 / 0.1 + 1e-12 + 2e-9, rel=1e-12)
    assert budget({"Kp": 4.0, "Lambda": 1.0}) == pytest.approx(
        2.0 * (1e-3 + 2 * h * 4.0) + T * d_ref ** 2 / 1.0 + 1e-12 + 2e-9, rel=1e-12)
    assert budget({"Kp": [4.0, 6.0], "Kd": [2.0, 1.5]}) == pytest.approx(
        2.0 * (1e-3 + 2 * h * 4.0) + T * d_ref ** 2 / 1.5 + 1e-12 + 2e-9, rel=1e-12)
    nan_first = np.array([np.nan, 1.0])
    assert budget({"Kp": 4.0, "Kd": 2.0}, nan_first) == pytest.approx(T * d_ref ** 2 / 2.0 + 1e-12, rel=1e-12)
    inf_first = np.array([1.0, np.inf])  # only V(0) counts
    assert budget({"Kp": 4.0, "Kd": 2.0}, inf_first) == pytest.approx(
        1.0 * (1e-3 + 2 * h * 2.0) + T * d_ref ** 2 / 2.0 + 1e-12 + 1e-9, rel=1e-12)


def _zoh_by_hand(t, y, u, m):
    """h_k max(|y_k|, |y_k+1|) |u_c+m - u_c| (c the controller's instant the step k is held from, the
    last one's change cut at the log's end): the hold's per-step bound, written from its statement."""
    K = len(t)
    out = []
    for k in range(K - 1):
        c = (k // m) * m
        du = np.linalg.norm(u[min(c + m, K - 1)] - u[c]) if m > 1 else np.linalg.norm(u[k + 1] - u[k])
        out.append((t[k + 1] - t[k]) * max(np.linalg.norm(y[k]), np.linalg.norm(y[k + 1])) * du)
    return np.array(out)


def test_the_holds_bound_over_a_slower_controller(tmp_path, cache):
    """The per-step bound of the hold with the controller at 3 ms over a 1 ms base (each step of a held
    interval gets the interval's change of w, computed torque's held input; the last interval cut at
    the log's end), and at the base period on PD + gravity (the change of its torque)."""
    from mocosim.pipeline.log import log_contract as LC

    q0, goal = [0.35, 0.55], [0.9, -0.2]
    traj = {"kind": "quintic", "q_start": q0, "q_goal": goal, "t_start": 0.05, "T": 0.3}
    slow = {"name": "slow", "robot": "planar2", "period": "1ms", "duration": 0.5, "plant": {"q0": q0},
            "controller": {"law": "computed_torque", "omega": 20, "xi": 1.0, "period": "3ms"}, "trajectory": traj}
    pd = {"name": "pd", "robot": "planar2", "period": "1ms", "duration": 0.5, "plant": {"q0": q0},
          "controller": {"law": "pd_gravity"}, "trajectory": traj}
    for doc, m, held in ((slow, 3, "w"), (pd, 1, "tau")):
        log, res = run_scenario(Scenario(doc, f"<{doc['name']}>"), tmp_path, log_path=tmp_path / f"{doc['name']}.mcap",
                                cache_dir=cache)
        assert res.completed, res.reason
        rd = V.RunData(V.read_log(log))
        assert (rd.hold_steps, rd.cls.held_input, len(rd.t) % m) == (m, held, 501 % m)
        y = rd.lyapunov().y
        u = rd.field(LC.unit_topic("controller", "w")) if held == "w" else rd.tau_cmd
        want = _zoh_by_hand(rd.t, y, u, m)
        assert want.max() > 0
        np.testing.assert_allclose(rd.zoh_tolerance(y), want, rtol=1e-12, atol=0)
        if m > 1:  # not the step-by-step change: within a held interval w does not change
            assert not np.allclose(_zoh_by_hand(rd.t, y, u, 1), want, rtol=1e-6, atol=0)
    # a log of 500 samples (its last held interval one step long), and without the held input w (a foreign
    # log's): the commanded torque's change stands in
    short = {**slow, "duration": 0.499}
    log, res = run_scenario(Scenario(short, "<short>"), tmp_path, log_path=tmp_path / "short.mcap", cache_dir=cache)
    run = V.read_log(log)
    rd = V.RunData(run)
    assert len(rd.t) == 500 and (len(rd.t) - 1) % 3 == 1
    y = rd.lyapunov().y
    np.testing.assert_allclose(rd.zoh_tolerance(y), _zoh_by_hand(rd.t, y, rd.field(LC.unit_topic("controller", "w")), 3),
                               rtol=1e-12, atol=0)
    del run.signals[LC.unit_topic("controller", "w")]
    rd = V.RunData(run)
    np.testing.assert_allclose(rd.zoh_tolerance(y), _zoh_by_hand(rd.t, y, rd.tau_cmd, 3), rtol=1e-12, atol=0)


def test_the_reference_torques_step_on_an_arm_with_gravity_over_the_controllers_hold(tmp_path, cache):
    """d_ref on the panda (gravity, 7 joints) with the controller at 2 ms over a 1 ms base: the largest
    change over the hold of A(q_d) q_d'' + C(q_d, q_d') q_d' + Q(q_d), here from pinocchio's RNEA
    (gravity's share moves d_ref by far more than the comparison's tolerance)."""
    doc = {"name": "panda", "robot": "panda", "period": "1ms", "duration": 0.3, "plant": {"friction": 0},
           "controller": {"law": "pd_gravity", "period": "2ms", "Kp": [300, 250, 300, 250, 40, 40, 20],
                          "Kd": [30, 25, 30, 25, 4, 4, 2]},
           "trajectory": {"kind": "quintic", "q_goal": [0.2, -0.585, 0.2, -2.156, 0.2, 1.771, 0.985], "T": 0.25}}
    log, res = run_scenario(Scenario(doc, "<panda>"), tmp_path, log_path=tmp_path / "panda.mcap", cache_dir=cache)
    assert res.completed, res.reason
    rd = V.RunData(V.read_log(log))
    model = rd.plant.model
    data = model.createData()
    assert rd.hold_steps == 2 and not model.armature.any()
    gam = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(rd.q_d, rd.dq_d, rd.ddq_d)])
    G = np.array([pin.computeGeneralizedGravity(model, data, a) for a in rd.q_d])
    assert rd.reference_step() == pytest.approx(np.abs(gam[2:] - gam[:-2]).max(), rel=1e-12)
    flipped = np.abs((gam - 2 * G)[2:] - (gam - 2 * G)[:-2]).max()  # gravity with the wrong sign
    assert abs(flipped - rd.reference_step()) > 1e-9 * rd.reference_step()  # (the comparison above tells them apart)
    assert rd.reference_step(True) == pytest.approx(np.abs(rd.ddq_d[2:] - rd.ddq_d[:-2]).max(), rel=1e-12)


def test_craigs_allowance_integrates_with_the_plants_own_friction_law(tmp_path, cache):
    """Craig's Euler-step allowance takes q'' under the applied torque as the plant computes it: with the
    plant's smooth sign (its v_eps, 1e-3 rad/s by default, not the discontinuous sign of v_eps = 0), at
    every sample of the run, on the plant's true model."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    sc = Scenario.load(root / "scenarios" / "planar2_adaptive_computed_torque.yaml", ["duration=0.05"])
    log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    assert res.completed
    rd = V.RunData(V.read_log(log))
    assert rd.v_eps == 1e-3
    seen = []
    real = rd.plant.forward_dynamics

    def spy(q, dq, tau, v_eps=0.0):
        seen.append(v_eps)
        return real(q, dq, tau, v_eps)

    rd.plant.forward_dynamics = spy
    allowance = rd.craig_allowance()
    assert len(seen) == len(rd.t) and set(seen) == {1e-3}
    assert allowance.shape == (len(rd.t) - 1,) and np.isfinite(allowance).all()


def test_the_ideal_sampled_loop_starts_from_the_logged_state_when_it_moves():
    """The ideal loop of [14.25] (pipeline/validation/ideal.py) from a moving start: its first sample is the
    logged (q, q') exactly, its second q(0) + h q'(0) to O(h^2), and a different q'(0) gives another loop
    (a reference moving from q(0))."""
    from mocosim.pipeline.validation import ideal

    model = RobotModel.load("planar2")
    h = 1e-3
    t = np.arange(11) * h
    q0, dq0 = np.array([0.3, 0.5]), np.array([0.4, -0.7])
    w = np.array([3.0, -2.0])  # a moving reference from q0: q_d = q0 + 0.2 sin(w t)
    q_d, dq_d, ddq_d = (q0 + 0.2 * np.sin(np.outer(t, w)), 0.2 * w * np.cos(np.outer(t, w)),
                        -0.2 * w * w * np.sin(np.outer(t, w)))
    q, dq = ideal.joint_loop(model, t, q0, dq0, q_d, dq_d, ddq_d, 400.0, 40.0, h, 0.0)
    assert np.array_equal(q[0], q0) and np.array_equal(dq[0], dq0)
    np.testing.assert_allclose(q[1], q0 + h * dq0, rtol=0, atol=5e-5)  # (h^2 / 2 of |q''(0)| = |Kd e'(0)| <= 12: 6e-6)
    q_rest, _ = ideal.joint_loop(model, t, q0, np.zeros(2), q_d, dq_d, ddq_d, 400.0, 40.0, h, 0.0)
    assert np.abs(q_rest[1:] - q[1:]).min() > 1e-5


@pytest.mark.parametrize("robot,friction", [("panda", None), ("panda", (0.3, 0.2, 0.05)), ("planar2", (0.3, 0.2, 0.05)),
                                            ("planar2", (0.0, 0.2, 0.0)), ("planar2", (0.0, 0.0, 0.05))])
def test_the_ideal_loops_held_step_is_rk4_on_the_whole_state(robot, friction):
    """held_step (its stages on q and q' apart, friction left out when the plant has none) against RK4
    written on x = (q, q') with the plant's forward dynamics, friction and its smooth sign included: with
    no friction, all of it, Coulomb friction alone, the offset alone (Fv, Fc, Foff)."""
    from mocosim.pipeline.validation.ideal import held_step

    m = RobotModel.load(robot)
    n = m.n
    m.Fv[:], m.Fc[:], m.Foff[:] = friction or (0.0, 0.0, 0.0)
    rng = np.random.default_rng(3)
    q, dq, tau = rng.normal(size=n), rng.normal(size=n), 5 * rng.normal(size=n)
    for h, h_int, v_eps in ((1e-3, 2.5e-4, 0.0), (2e-3, 1e-3, 0.01), (1e-3, 1e-2, 0.0)):
        x = np.concatenate([q, dq])

        def f(x):
            return np.concatenate([x[n:], m.forward_dynamics(x[:n], x[n:], tau, v_eps)])

        steps = max(1, int(np.ceil(h / h_int - 1e-9)))
        dt = h / steps
        for _ in range(steps):
            k1 = f(x)
            k2 = f(x + 0.5 * dt * k1)
            k3 = f(x + 0.5 * dt * k2)
            k4 = f(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q1, dq1 = held_step(m, q, dq, tau, h, h_int, v_eps)
        np.testing.assert_allclose(np.concatenate([q1, dq1]), x, rtol=1e-13, atol=1e-15)
        assert not np.allclose(dq1, dq)  # it moved


def test_the_ideal_loop_of_a_plant_with_friction_cancels_it_and_holds_the_plants_smooth_sign():
    """The ideal loop on a plant with friction (Fv, Fc, Foff, v_eps > 0) is, to rounding, a loop written here
    on the whole state with the plant's friction law (its smooth sign, v_eps, on a joint moving slower
    than v_eps) in the exact torque of [14.22] and in the held RK4 step. That torque cancels the friction
    at each sample: the loop stays within 5 % of the same loop without friction, measured against how far
    the friction moves a loop that does not cancel it (the hold's drift of the friction is all that is
    left). (Mutation found both unchecked: every earlier test of the loop ran a robot without friction.)"""
    from mocosim.pipeline.validation import ideal

    h, v_eps, h_int = 1e-3, 0.01, 2.5e-4
    t = np.arange(41) * h
    q0, dq0 = np.array([0.3, 0.5]), np.array([0.004, -0.7])  # (a joint near rest: the smooth sign, not the sign)
    w = np.array([3.0, -2.0])
    q_d, dq_d, ddq_d = (q0 + 0.2 * np.sin(np.outer(t, w)), 0.2 * w * np.cos(np.outer(t, w)),
                        -0.2 * w * w * np.sin(np.outer(t, w)))
    Kp, Kd = 400.0, 40.0
    rough = RobotModel.load("planar2")
    rough.Fv[:], rough.Fc[:], rough.Foff[:] = 1.5, 0.8, 0.2
    n = 2

    def friction(dq):
        s = np.tanh(dq / v_eps)
        return rough.Fv * dq + rough.Fc * s + rough.Foff * np.abs(s)

    def loop(cancel: bool, rubs: bool):  # the loop written on x = (q, q'), 4 RK4 substeps a period
        x, out = np.concatenate([q0, dq0]), []
        for i in range(len(t)):
            out.append(x)
            if i == len(t) - 1:
                break
            e, de = q_d[i] - x[:n], dq_d[i] - x[n:]
            tau = pin.rnea(rough.model, rough.data, x[:n], x[n:], ddq_d[i] + Kd * de + Kp * e) \
                + (friction(x[n:]) if cancel else 0.0)

            def f(x):
                return np.concatenate([x[n:], pin.aba(rough.model, rough.data, x[:n], x[n:],
                                                      tau - (friction(x[n:]) if rubs else 0.0))])

            dt = h / 4
            for _ in range(4):
                k1 = f(x)
                k2 = f(x + 0.5 * dt * k1)
                k3 = f(x + 0.5 * dt * k2)
                k4 = f(x + dt * k3)
                x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return np.array(out)

    q, dq = ideal.joint_loop(rough, t, q0, dq0, q_d, dq_d, ddq_d, Kp, Kd, h_int, v_eps)
    np.testing.assert_allclose(np.hstack([q, dq]), loop(cancel=True, rubs=True), rtol=0, atol=1e-12)
    smooth = loop(cancel=False, rubs=False)[:, :n]  # no friction at all
    uncancelled = np.abs(loop(cancel=False, rubs=True)[:, :n] - smooth).max()
    assert uncancelled > 1e-3 and np.abs(q - smooth).max() < 0.05 * uncancelled


def test_the_ideal_task_space_loop_cancels_the_plants_friction_too():
    """The task-space ideal loop ([14.33] with [14.35], tracking a pose that moves from near the PUMA's start) on a
    plant with friction and the smooth sign stays within the hold's drift of the same loop without
    friction (1.5e-5 rad here): its exact torque cancels the friction with the plant's own law (v_eps),
    as the joint-space loop's does (the friction's sign turned in that torque moves it 9e-3 rad)."""
    from mocosim.controllers.task import task_error
    from mocosim.pipeline.validation import ideal

    h, v_eps, h_int = 1e-3, 0.01, 2.5e-4
    t = np.arange(41) * h
    bare = RobotModel.load("puma560")
    bare.Fv[:], bare.Fc[:], bare.Foff[:] = 0.0, 0.0, 0.0
    rough = RobotModel.load("puma560")
    rough.Fv[:], rough.Fc[:], rough.Foff[:] = 1.5, 0.8, 0.2
    q0, dq0 = np.array([0.1, -0.6, 0.4, 0.2, 0.5, -0.3]), np.array([0.4, -0.3, 0.2, 0.5, -0.4, 0.3])
    w = np.array([3.0, -2.0, 2.5, 1.5, -3.0, 2.0])  # a moving pose: that of q_d = q0 + 0.05 + 0.1 sin(w t)
    q_d = q0 + 0.05 + 0.1 * np.sin(np.outer(t, w))
    dq_d, ddq_d = 0.1 * w * np.cos(np.outer(t, w)), -0.1 * w * w * np.sin(np.outer(t, w))
    X_d = np.array([np.concatenate([T[:3, 3], pin.log3(T[:3, :3])]) for T in map(bare.ee_pose, q_d)])
    dX_d = np.array([bare.jacobian(a) @ b for a, b in zip(q_d, dq_d)])
    ddX_d = np.array([bare.jacobian(a) @ c + bare.jdot_qdot(a, b) for a, b, c in zip(q_d, dq_d, ddq_d)])
    assert np.abs(task_error(X_d[0], bare.ee_pose(q0))).max() > 0.01  # a real error to regulate
    q, _ = ideal.task_loop(rough, t, q0, dq0, X_d, dX_d, ddX_d, 100.0, 20.0, None, h_int, v_eps)
    q_bare, _ = ideal.task_loop(bare, t, q0, dq0, X_d, dX_d, ddX_d, 100.0, 20.0, None, h_int, v_eps)
    assert 1e-10 < np.abs(q - q_bare).max() < 5e-5
