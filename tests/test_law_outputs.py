"""Every output of every law (not only the torque), and every state update, against formulas
written here from the chapter with pinocchio's A, C, Q, friction and regressors taken directly:
the errors, the Lyapunov values the log records, the reference velocity error, the estimates,
the integrals. The output names are exactly the declared ports."""
import numpy as np
import pinocchio as pin
import pytest

from mocosim.controllers.adaptive import lyapunov_P
from mocosim.controllers.model import RobotModel
from mocosim.controllers.registry import BUILTIN_LAWS as LAWS
from mocosim.controllers.robots import robot_spec
from mocosim.controllers.task import task_error

JOINT_LAWS = [n for n, c in LAWS.items() if "X_d" not in {p.name for p in c.inputs}]
TASK_LAWS = [n for n, c in LAWS.items() if "X_d" in {p.name for p in c.inputs}]


def A_of(model, q):
    A = pin.crba(model.model, model.data, q)
    return np.triu(A) + np.triu(A, 1).T


def joint_inputs(n, seed):
    r = np.random.default_rng(seed)
    return {k: r.uniform(-1, 1, n) for k in ("q", "dq", "q_d", "dq_d", "ddq_d", "ddq")}  # ddq: Craig's


# law -> (parameters, V(law, u, x, A) written from its docstring equation)
def _v_energy(law, u, x, A):
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    return 0.5 * de @ A @ de + 0.5 * e @ (law.p["Kp"] * e)


def _v_reference(law, u, x, A, kp=True):
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    e_r = de + law.p["Lambda"] * e
    return 0.5 * e_r @ A @ e_r + (0.5 * e @ (law.p["Kp"] * e) if kp else 0.0)


PARAMS = {
    "pid": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Ki": [5.0, 4.0]}, None),
    "pd_gravity": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0]},
                   lambda law, u, x, A: 0.5 * u["dq"] @ A @ u["dq"]
                   + 0.5 * (u["q_d"] - u["q"]) @ (law.p["Kp"] * (u["q_d"] - u["q"]))),
    "computed_torque": ({"omega": [4.0, 6.0], "xi": [1.0, 0.7], "Ki": [2.0, 3.0]},
                        lambda law, u, x, A: 0.5 * (u["dq_d"] - u["dq"]) @ (u["dq_d"] - u["dq"])
                        + 0.5 * (u["q_d"] - u["q"]) @ (np.array([16.0, 36.0]) * (u["q_d"] - u["q"]))),
    "computed_torque_position": ({"omega": [4.0, 6.0], "xi": [1.0, 0.7]},
                                 lambda law, u, x, A: 0.5 * (u["dq_d"] - u["dq"]) @ (u["dq_d"] - u["dq"])
                                 + 0.5 * (u["q_d"] - u["q"]) @ (np.array([16.0, 36.0]) * (u["q_d"] - u["q"]))),
    "computed_torque_predictive": ({"omega": [4.0, 6.0], "xi": [1.0, 0.7]},
                                   lambda law, u, x, A: 0.5 * (u["dq_d"] - u["dq"]) @ (u["dq_d"] - u["dq"])
                                   + 0.5 * (u["q_d"] - u["q"]) @ (np.array([16.0, 36.0]) * (u["q_d"] - u["q"]))),
    "paden_panja": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0]}, _v_energy),
    "paden_panja_filtered": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0]},
                             lambda law, u, x, A: 0.5 * (u["dq_d"] - u["dq"]) @ A @ (u["dq_d"] - u["dq"])
                             + 0.5 * x @ (law.p["Kp"] * x)),
    "passivity_reference_velocity": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0]}, _v_reference),
    "lyapunov_wen": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0]}, _v_energy),
    "adaptive_computed_torque": ({"omega": [4.0, 6.0], "xi": [1.0, 0.7], "gamma": 0.3}, None),
    "adaptive_slotine_li": ({"Kd": [3.0, 2.0], "Lambda": [5.0, 7.0], "gamma": 0.3},
                            lambda law, u, x, A: _v_reference(law, u, x, A, kp=False)),
    "adaptive_slotine_li_kp": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0], "gamma": 0.3},
                               _v_reference),
    "adaptive_desired_compensation": ({"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0], "gamma": 0.3,
                                       "Kn": 2.0}, _v_reference),
}


@pytest.fixture(scope="module")
def planar2():
    return robot_spec("planar2")


@pytest.mark.parametrize("name", JOINT_LAWS)
def test_every_joint_law_outputs_its_ports_errors_and_lyapunov_value(planar2, name):
    assert name in PARAMS, f"{name}: add its outputs to this test"
    params, V = PARAMS[name]
    law = LAWS[name].create(planar2, params)
    m = RobotModel(planar2)
    for seed in range(3):
        u = joint_inputs(2, seed)
        x = law.initial_state()
        if not name.startswith("adaptive"):  # the estimates stay at the belief: A_hat = A(q)
            x = law.update(0.0, u, x, 1e-3)   # a state that is not the initial one
        out = law.output(0.0, u, x)
        assert set(out) == {p.name for p in LAWS[name].outputs}
        e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
        assert np.array_equal(out["e"], e) and np.array_equal(out["de"], de)
        if V is not None:
            assert float(out["V"][0]) == pytest.approx(V(law, u, x, A_of(m, u["q"])), rel=1e-12, abs=1e-15)
        if "e_r" in out and name != "adaptive_computed_torque":
            assert np.allclose(out["e_r"], de + law.p["Lambda"] * e, rtol=0, atol=1e-15)


def test_craigs_outputs_and_the_pid_outputs(planar2):
    law = LAWS["adaptive_computed_torque"].create(planar2, PARAMS["adaptive_computed_torque"][0])
    u = joint_inputs(2, 5)
    x0 = law.initial_state()  # [chi_hat (14 n), dq of the previous instant, filtered ddq, has-previous flag]
    assert np.array_equal(x0, np.concatenate([RobotModel(planar2).chi(), np.zeros(2 + 2 + 1)]))
    x = law.update(0.0, u, x0, 1e-3)
    assert np.array_equal(x[28:30], u["dq"]) and np.array_equal(x[30:32], u["ddq"]) and x[32] == 1.0 and len(x) == 33
    out = law.output(0.0, u, x)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    P = lyapunov_P(np.array([16.0, 36.0]), np.array([8.0, 8.4]), np.ones(2))
    # [14.81] with the law's belief: chi~ = chi_belief - chi_hat, F = 1/gamma on every parameter
    chi_tilde = RobotModel(planar2).chi() - x[:28]
    assert np.abs(chi_tilde).max() > 0  # the update moved the estimates
    # [14.84], one Euler step from chi_hat = chi: F^-1 Phi^T(q, dq, ddq) A_hat^-1 b^T P x, A_hat = A (chi_hat = chi),
    # b^T P x = p12 e + p22 de per joint, gamma = 0.3 on every parameter
    m = RobotModel(planar2)
    y = P[:, 0, 1] * e + P[:, 1, 1] * de
    step = 1e-3 * 0.3 * m.regressor(u["q"], u["dq"], u["ddq"]).T @ np.linalg.solve(m.A(u["q"]), y)
    np.testing.assert_allclose(x[:28], m.chi() + step, rtol=1e-12, atol=1e-15)
    assert float(out["V"][0]) == pytest.approx(sum(np.array([e[j], de[j]]) @ P[j] @ np.array([e[j], de[j]])
                                                   for j in range(2)) + chi_tilde @ chi_tilde / 0.3, rel=1e-12)
    assert np.array_equal(out["e_r"], de + e) and np.array_equal(out["chi_hat"], x[:28])
    pid = LAWS["pid"].create(planar2, PARAMS["pid"][0])
    xi = np.array([0.01, -0.02])
    out = pid.output(0.0, u, xi)
    assert np.array_equal(out["integral"], xi) and np.array_equal(out["Kp_used"], [30.0, 20.0])
    assert np.allclose(out["tau"], np.array([30.0, 20.0]) * e + np.array([3.0, 2.0]) * de + np.array([5.0, 4.0]) * xi)
    nofeed = LAWS["pid"].create(planar2, {**PARAMS["pid"][0], "feedforward": 0})
    assert np.allclose(nofeed.output(0.0, u, xi)["tau"], np.array([30.0, 20.0]) * e - np.array([3.0, 2.0]) * u["dq"]
                       + np.array([5.0, 4.0]) * xi)


@pytest.mark.parametrize("name", TASK_LAWS)
def test_the_task_laws_output_their_task_errors(name):
    spec = robot_spec("ur5")
    m = RobotModel(spec)
    r = np.random.default_rng(2)
    q, dq = r.uniform(-1, 1, 6), r.uniform(-1, 1, 6)
    X_d = np.concatenate([m.ee_pose(q)[:3, 3] + 0.01, [0.1, -0.2, 0.3]])
    u = {"q": q, "dq": dq, "X_d": X_d, "dX_d": r.uniform(-1, 1, 6), "ddX_d": r.uniform(-1, 1, 6)}
    law = LAWS[name].create(spec, {"Ki": 2.0} if name == "task_pid" else {})
    x = law.update(0.0, u, law.initial_state(), 1e-3)
    out = law.output(0.0, u, x)
    assert set(out) == {p.name for p in LAWS[name].outputs}
    e_x = task_error(X_d, m.ee_pose(q))
    de_x = u["dX_d"] - m.jacobian(q) @ dq
    assert np.allclose(out["e_x"], e_x, atol=1e-14) and np.allclose(out["de_x"], de_x, atol=1e-14)
    Kp = law.p["Kp"] if name == "task_pid" else law.p["omega"] ** 2
    assert float(out["V"][0]) == pytest.approx(0.5 * de_x @ de_x + 0.5 * e_x @ (Kp * e_x), rel=1e-12)
    if name == "task_pid":  # Gamma = J^T (Kp e_x + Kd de_x + Ki int e_x) + Q - Dq dq, int e_x += h e_x
        assert np.allclose(x, 1e-3 * e_x, atol=1e-16)
        J = m.jacobian(q)
        ref = J.T @ (law.p["Kp"] * e_x + law.p["Kd"] * de_x + law.p["Ki"] * x) + m.Q(q) - law.p["Dq"] * dq
        assert np.allclose(out["tau"], ref, atol=1e-10)
        nog = LAWS[name].create(spec, {"Ki": 2.0, "gravity": 0})
        assert np.allclose(nog.output(0.0, u, x)["tau"], ref - m.Q(q), atol=1e-10)
        assert np.array_equal(LAWS[name].create(spec, {}).update(0.0, u, np.zeros(6), 1e-3), np.zeros(6))  # Ki = 0


def test_the_integrators_of_the_laws(planar2):
    u = joint_inputs(2, 7)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    ct = LAWS["computed_torque"].create(planar2, {"Ki": [1.0, 0.0]})
    x0 = np.array([0.1, 0.2])
    assert np.allclose(ct.update(0.0, u, x0, 2e-3), x0 + 2e-3 * e, atol=1e-16)
    assert np.array_equal(LAWS["computed_torque"].create(planar2, {}).update(0.0, u, x0, 2e-3), x0)  # Ki = 0
    w = ct.output(0.0, u, x0)["w"]
    assert np.allclose(w, u["ddq_d"] + 2 * 20.0 * de + 400.0 * e + np.array([1.0, 0.0]) * x0)
    pos = LAWS["computed_torque_position"].create(planar2, {"omega": 4.0, "Ki": [1.0, 2.0]})
    assert np.allclose(pos.output(0.0, u, x0)["w"], 16.0 * e - 8.0 * u["dq"] + np.array([1.0, 2.0]) * x0)
    ppf = LAWS["paden_panja_filtered"].create(planar2, {"Lambda": [5.0, 7.0]})
    et = np.array([0.01, -0.03])
    assert np.allclose(ppf.update(0.0, u, et, 1e-3), et + 1e-3 * (-np.array([5.0, 7.0]) * et + de), atol=1e-16)
    assert np.array_equal(ppf.initial_state(), np.zeros(2))
    assert np.array_equal(LAWS["pid"].create(planar2, {}).initial_state(), np.zeros(2))
    assert np.array_equal(LAWS["computed_torque"].create(planar2, {}).initial_state(), np.zeros(2))


def test_friction_compensation_and_the_wen_variants():
    """PUMA (it has friction): friction_comp adds Fv dq + Fc sign(dq) + Foff |sign(dq)| of the
    belief; variant 73 evaluates the feedforward at the desired state without friction."""
    spec = robot_spec("puma560")
    m = RobotModel(spec)
    u = joint_inputs(6, 3)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    Kp, Kd = np.full(6, 40.0), np.full(6, 4.0)
    f = m.Fv * u["dq"] + m.Fc * np.sign(u["dq"]) + m.Foff * np.abs(np.sign(u["dq"]))
    assert np.abs(f).max() > 0.1
    for variant, ff in ((71, A_of(m, u["q"]) @ u["ddq_d"] + m.C(u["q"], u["dq_d"]) @ u["dq_d"] + m.Q(u["q"])),
                        (72, A_of(m, u["q"]) @ u["ddq_d"] + m.C(u["q"], u["dq"]) @ u["dq"] + m.Q(u["q"])),
                        (73, A_of(m, u["q_d"]) @ u["ddq_d"] + m.C(u["q_d"], u["dq_d"]) @ u["dq_d"] + m.Q(u["q_d"]))):
        for comp in (0, 1):
            law = LAWS["lyapunov_wen"].create(spec, {"Kp": Kp, "Kd": Kd, "variant": variant, "friction_comp": comp})
            tau = law.output(0.0, u, law.initial_state())["tau"]
            assert np.allclose(tau, ff + Kp * e + Kd * de + comp * f, atol=1e-9), (variant, comp)
    with pytest.raises(ValueError, match="expected one of 71, 72, 73, got 70"):  # its declared choices
        bad = LAWS["lyapunov_wen"].create(spec, {"variant": 70})
        bad.output(0.0, u, bad.initial_state())
    # a value set past the declaration (as an FMI caller sets a Python FMU's variables): the law refuses it
    law = LAWS["lyapunov_wen"].create(spec, {})
    law.p["variant"] = np.array(74)
    with pytest.raises(ValueError, match=r"^variant must be 71, 72 or 73, got 74$"):
        law.output(0.0, u, law.initial_state())
    for comp in (0, 1):  # [14.69]: A ddq_r + C(q, dq) dq_r + Q + Kp e + Kd e_r (+ friction of dq)
        sl = LAWS["passivity_reference_velocity"].create(spec, {"Kp": Kp, "Kd": Kd, "Lambda": 3.0, "friction_comp": comp})
        dq_r, ddq_r = u["dq_d"] + 3.0 * e, u["ddq_d"] + 3.0 * de
        ref = A_of(m, u["q"]) @ ddq_r + m.C(u["q"], u["dq"]) @ dq_r + m.Q(u["q"]) + Kp * e + Kd * (de + 3.0 * e)
        assert np.allclose(sl.output(0.0, u, sl.initial_state())["tau"], ref + comp * f, atol=1e-9)
    for comp in (0, 1):  # Paden-Panja [14.57]: A ddq_d + C(q, dq) dq_d + Q (+ friction of dq)
        pp = LAWS["paden_panja"].create(spec, {"Kp": Kp, "Kd": Kd, "friction_comp": comp})
        ref = A_of(m, u["q"]) @ u["ddq_d"] + m.C(u["q"], u["dq"]) @ u["dq_d"] + m.Q(u["q"]) + Kp * e + Kd * de
        assert np.allclose(pp.output(0.0, u, pp.initial_state())["tau"], ref + comp * f, atol=1e-9)


def test_adaptation_masks_and_the_estimated_inertia_on_a_robot_with_gravity():
    spec = robot_spec("ur5")
    m = RobotModel(spec)
    u = joint_inputs(6, 6)
    chi = LAWS["adaptive_slotine_li"].create(spec, {}).initial_state()
    inertial = LAWS["adaptive_slotine_li"].create(spec, {"adapt": 2})
    moved = inertial.update(0, u, chi, 1e-3) != chi
    assert moved[:60].any() and not moved[60:].any()  # the 10 inertial parameters per body only
    everything = LAWS["adaptive_slotine_li"].create(spec, {"adapt": 0})
    assert (everything.update(0, u, chi, 1e-3) != chi)[60:].any()
    law = LAWS["adaptive_slotine_li"].create(spec, {"Lambda": 2.0})
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    e_r = de + 2.0 * e
    out = law.output(0, u, chi)  # with gravity, A_hat v = Phi(q, 0, v) chi - Phi(q, 0, 0) chi removes Q
    assert float(out["V"][0]) == pytest.approx(0.5 * e_r @ A_of(m, u["q"]) @ e_r, rel=1e-10)


def test_pid_gains_per_joint_limits_and_anti_windup():
    spec = robot_spec("puma560")
    m = RobotModel(spec)
    from mocosim.controllers.pid import triple_pole_gains

    kp, kd, ki, a = triple_pole_gains(m, np.full(6, 10.0))
    assert np.allclose(kd, np.maximum(30.0 * a - m.Fv, 0.0)) and m.Fv.max() > 0  # the friction is damping already
    mixed = LAWS["pid"].create(spec, {"omega": [0.5, 0, 0, 0, 0, 20.0], "Kp": 7.0, "Kd": 1.0, "Ki": 0.5,
                                      "tau_max": [0, 3.0, 0.5, 0, 0, 0]})
    kp2, kd2, ki2, a2 = triple_pole_gains(m, np.array([0.5, 1, 1, 1, 1, 20.0]))
    assert mixed.Kp[0] == pytest.approx(kp2[0]) and mixed.Kp[5] == pytest.approx(kp2[5])  # omega 0.5 is tuned
    assert np.array_equal(mixed.Kp[1:5], [7.0] * 4) and np.array_equal(mixed.Kd[1:5], [1.0] * 4)
    assert np.array_equal(mixed.Ki[1:5], [0.5] * 4) and mixed.Ki[5] == pytest.approx(ki2[5])
    assert mixed.Kd[0] == pytest.approx(kd2[0]) and mixed.Kd[5] == pytest.approx(kd2[5])
    big = {"q": np.zeros(6), "dq": np.zeros(6), "q_d": np.array([0, 1.0, -1.0, 0, 0, 0]), "dq_d": np.zeros(6),
           "ddq_d": np.zeros(6)}
    tau = mixed.output(0, big, np.zeros(6))["tau"]
    assert tau[1] == 3.0 and tau[2] == -0.5  # clipped at +-tau_max, both ways
    assert np.array_equal(mixed.tau_max, [np.inf, 3.0, 0.5, np.inf, np.inf, np.inf])  # 0: no limit
    law = LAWS["pid"].create(spec, {"Kp": 10.0, "Kd": 0.0, "Ki": 1.0, "e_int_max": [0.5, 0, 0, 0, 0, 0],
                                    "e_int_min": [0, 0.01, 0, 0, 0, 0], "tau_max": [0, 0, 2.0, 0, 0, 0]})
    q_d = np.zeros(6)
    q = -np.array([0.6, 0.005, 0.3, 0.02, 0.5, 0.5])  # e = -q
    u = {"q": q, "dq": np.zeros(6), "q_d": q_d, "dq_d": np.zeros(6), "ddq_d": np.zeros(6)}
    x = law.update(0, u, np.zeros(6), 1e-3)
    # joint 1: |e| > e_int_max frozen; joint 2: |e| < e_int_min frozen; joint 3: 10 * 0.3 = 3 > 2 N m
    # in the direction of e: saturated, frozen; joints 4-6 integrate (joint 1's limit applies to it only)
    assert np.allclose(x, 1e-3 * np.array([0, 0, 0, 0.02, 0.5, 0.5]), atol=1e-18)
    u2 = {**u, "q": -np.array([0.5, 0.01, 0.2, 0.02, 0.5, 0.5])}  # at each edge: integrating
    assert np.allclose(law.update(0, u2, np.zeros(6), 1e-3), 1e-3 * np.array([0.5, 0.01, 0.2, 0.02, 0.5, 0.5]),
                       atol=1e-18)


def test_task_computed_torque_on_a_redundant_arm():
    """[14.33]-[14.35] with a damped generalized inverse, and the null-space term of the redundant
    panda: ddq = J+ (w - J_dot q_dot) + (I - J+ J)(Kn (q_rest - q) - Dn q_dot), Gamma = A ddq + H
    (RobotModel.inverse_dynamics, itself checked against pinocchio in tests/test_model.py)."""
    spec = robot_spec("panda")
    m = RobotModel(spec)
    r = np.random.default_rng(4)
    q, dq = np.array(spec["q_home"]) + r.uniform(-0.2, 0.2, 7), r.uniform(-0.5, 0.5, 7)
    X_d = np.concatenate([m.ee_pose(q)[:3, 3] + 0.02, pin.log3(m.ee_pose(q)[:3, :3]) + 0.05])
    u = {"q": q, "dq": dq, "X_d": X_d, "dX_d": r.uniform(-0.1, 0.1, 6), "ddX_d": r.uniform(-0.1, 0.1, 6)}
    q_rest = r.uniform(-0.5, 0.5, 7)
    law = LAWS["task_computed_torque"].create(spec, {"omega": 10.0, "xi": 0.7, "damping": 0.05, "Kn": 9.0, "Dn": 4.0,
                                                     "q_rest": q_rest})
    J = m.jacobian(q)
    e_x, de_x = task_error(X_d, m.ee_pose(q)), u["dX_d"] - J @ dq
    w = u["ddX_d"] + 14.0 * de_x + 100.0 * e_x
    Jp = J.T @ np.linalg.inv(J @ J.T + 0.05 ** 2 * np.eye(6))
    ddq = Jp @ (w - m.jdot_qdot(q, dq)) + (np.eye(7) - Jp @ J) @ (9.0 * (q_rest - q) - 4.0 * dq)
    assert np.allclose(law.output(0.0, u, law.initial_state())["tau"], m.inverse_dynamics(q, dq, ddq), atol=1e-9)
    assert np.abs((np.eye(7) - Jp @ J) @ (9.0 * (q_rest - q))).max() > 1e-3  # the null-space term matters here


def test_pd_gravity_tuned_by_one_bandwidth_per_joint(planar2):
    """omega_j > 0: Kp_j = a_j omega_j^2, Kd_j = 2 a_j omega_j with a_j = max A_jj over the sampled
    workspace (as [14.10]); omega_j = 0 keeps the given gains; the gains in use are written back
    into the parameters (what the log stores) and drive the torque."""
    from mocosim.controllers.pid import triple_pole_gains

    law = LAWS["pd_gravity"].create(planar2, {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "omega": [0.5, 0.0]})
    m = law.model
    a = triple_pole_gains(m, np.ones(2))[3]
    rng = np.random.default_rng(0)  # a_j bounds A_jj: checked on poses of our own
    assert all(np.all(np.diag(m.A(rng.uniform(-np.pi, np.pi, 2))) <= a * (1 + 1e-2)) for _ in range(50))
    assert np.allclose(law.Kp, [a[0] * 0.25, 20.0], rtol=1e-12) and np.allclose(law.Kd, [a[0] * 1.0, 2.0], rtol=1e-12)
    assert np.array_equal(law.p["Kp"], law.Kp) and np.array_equal(law.p["Kd"], law.Kd)
    u = joint_inputs(2, 8)
    e = u["q_d"] - u["q"]
    out = law.output(0.0, u, law.initial_state())
    assert np.allclose(out["tau"], law.Kp * e - law.Kd * u["dq"] + m.Q(u["q"]), rtol=1e-12)
    both = LAWS["pd_gravity"].create(planar2, {"omega": [3.0, 2.0]})
    assert np.allclose(both.Kp, a * np.array([9.0, 4.0]), rtol=1e-12)
    assert np.allclose(both.Kd, 2 * a * np.array([3.0, 2.0]), rtol=1e-12)


def test_pd_gravity_at_desired_outputs_the_lyapunov_function_of_14_55():
    spec = robot_spec("puma560")  # under gravity
    Kp = np.array([300.0, 200.0, 100.0, 20.0, 20.0, 10.0])
    law = LAWS["pd_gravity"].create(spec, {"Kp": Kp.tolist(), "Kd": 20.0, "gravity_at_desired": 1})
    m = RobotModel(spec)
    u = joint_inputs(6, 7)
    out = law.output(0.0, u, law.initial_state())
    e = u["q_d"] - u["q"]
    U = lambda q: pin.computePotentialEnergy(m.model, m.data, q)  # noqa: E731
    Q_d = pin.computeGeneralizedGravity(m.model, m.data, u["q_d"]).copy()
    assert abs(U(u["q"]) - U(u["q_d"])) > 1.0  # gravity matters at these poses [J]
    expected = 0.5 * u["dq"] @ A_of(m, u["q"]) @ u["dq"] + 0.5 * e @ (Kp * e) + U(u["q"]) - U(u["q_d"]) + e @ Q_d
    assert float(out["V"][0]) == pytest.approx(expected, rel=1e-12)


def test_each_declared_lyapunov_function_is_the_laws_own_value_at_every_instant(planar2):
    """One declaration per law: evaluated over k samples at once (as the validator does) it gives,
    row by row, what the law outputs at each instant with the same model."""
    from mocosim.controllers.law import Motion

    declared = []
    for name in JOINT_LAWS:
        if "V" not in {p.name for p in LAWS[name].outputs}:
            continue
        params = PARAMS[name][0]
        law = LAWS[name].create(planar2, params)
        rows = [joint_inputs(2, 20 + k) for k in range(4)]
        xs, Vs = [], []
        for u in rows:
            x = law.update(0.0, u, law.initial_state(), 1e-3)
            xs.append(x)
            Vs.append(float(law.output(0.0, u, x)["V"][0]))
        stack = {k: np.array([u[k] for u in rows]) for k in ("q", "dq", "q_d", "dq_d", "ddq_d")}
        state = {}
        if name == "paden_panja_filtered":
            state["e_tilde"] = np.array(xs)
        if name.startswith("adaptive"):
            state["chi_hat"] = np.array([x[:28] for x in xs])
        lyap = LAWS[name].lyapunov(law.model, law.p, Motion(**stack, **state))
        if lyap is None:
            continue
        declared.append(name)
        assert lyap.V.shape == (4,) and lyap.y.shape == (4, 2)
        assert np.allclose(lyap.V, Vs, rtol=1e-12, atol=0), name
    assert set(declared) >= {"pd_gravity", "computed_torque", "paden_panja", "paden_panja_filtered",
                             "passivity_reference_velocity", "lyapunov_wen", "adaptive_computed_torque",
                             "adaptive_slotine_li", "adaptive_slotine_li_kp"}


def test_craigs_closed_form_P_solves_the_lyapunov_equation():
    """The declaration's P (closed form) against a^T P + P a = -I solved by numpy, per joint."""
    from mocosim.controllers.law import Motion

    rng = np.random.default_rng(3)
    Kp, Kd = rng.uniform(1, 50, 3), rng.uniform(1, 20, 3)
    e, de = rng.standard_normal((1, 3)), rng.standard_normal((1, 3))
    g = {"omega": np.sqrt(Kp), "xi": Kd / (2 * np.sqrt(Kp)), "gamma": np.zeros(42), "adapt": np.array(0)}
    spec = robot_spec("planar2")
    model = RobotModel(spec)
    model3 = type("ThreeJoints", (), {"chi": lambda self: np.zeros(42), "A": lambda self, q: np.eye(3)})()
    z = np.zeros((1, 3))
    lyap = LAWS["adaptive_computed_torque"].lyapunov(model3, g, Motion(z - e, z - de, z, z, z, chi_hat=np.zeros((1, 42))))
    expected = 0.0
    for j in range(3):
        a = np.array([[0.0, 1.0], [-Kp[j], -Kd[j]]])
        P = np.linalg.solve(np.kron(np.eye(2), a.T) + np.kron(a.T, np.eye(2)), -np.eye(2).reshape(-1)).reshape(2, 2)
        assert np.allclose(a.T @ P + P @ a, -np.eye(2), atol=1e-12)
        x = np.array([e[0, j], de[0, j]])
        expected += x @ P @ x
    assert float(lyap.V[0]) == pytest.approx(expected, rel=1e-12)
    assert float(lyap.V_dot[0]) == pytest.approx(-(e @ e.T + de @ de.T).item(), rel=1e-15)
    assert model.n == 2  # the stand-in model above is what the declaration reads: chi() and A(q)


# the equations each declaration names (what `validate` prints as "V of ..."), as the chapter numbers them
DECLARED_EQ = {
    "pd_gravity": "[14.11], V_dot = -q_dot^T Kd q_dot [14.16]",
    "computed_torque": "1/2 e_dot^T e_dot + 1/2 e^T Kp e",
    "computed_torque_predictive": "1/2 e_dot^T e_dot + 1/2 e^T Kp e",
    "computed_torque_position": "1/2 e_dot^T e_dot + 1/2 e^T Kp e (no V_dot claimed for [14.30])",
    "paden_panja": "1/2 e_dot^T A e_dot + 1/2 e^T Kp e",
    "paden_panja_filtered": "1/2 e_dot^T A e_dot + 1/2 e~^T Kp e~",
    "passivity_reference_velocity": "[14.103], V_dot = -e_r^T Kd e_r - e^T Lambda Kp e [14.104]",
    "lyapunov_wen": "1/2 e'^T A e' + U* ([14.71]), V_dot = -e'^T Kd e' - e'^T C(q, q_d') e'",
    "adaptive_computed_torque": "[14.81], V_dot = -x^T x [14.85]",
    "adaptive_slotine_li": "[14.88], V_dot = -e_r^T Kd e_r [14.97]",
    "adaptive_slotine_li_kp": "[14.103], V_dot = -e_r^T Kd e_r - e^T Lambda Kp e [14.104]",
    "adaptive_desired_compensation": "[14.103] as a candidate for [14.105] (no V_dot in the chapter)",
}
WEN_EQ = {72: "1/2 e'^T A e' + U* ([14.72]), V_dot = -e'^T Kd e' + e'^T C(q, q') e'",
          73: "1/2 e'^T A e' + U* (no Lyapunov function for [14.73] in the chapter)"}


def _motion(law, name, u, x):
    from mocosim.controllers.law import Motion

    state = {"e_tilde": x[None]} if name == "paden_panja_filtered" else {}
    if name.startswith("adaptive"):
        state["chi_hat"] = x[None, :28]
    return Motion(u["q"][None], u["dq"][None], u["q_d"][None], u["dq_d"][None], u["ddq_d"][None], **state)


def test_each_declaration_names_its_equations_and_says_whether_it_claims_a_decrease(planar2):
    for name, eq in DECLARED_EQ.items():
        law = LAWS[name].create(planar2, PARAMS[name][0])
        u = joint_inputs(2, 40)
        lyap = LAWS[name].lyapunov(law.model, law.p, _motion(law, name, u, law.initial_state()))
        assert lyap.eq == eq, name
        claims = name not in ("computed_torque_position", "adaptive_desired_compensation")
        assert (lyap.V_dot is not None) == claims, name
    for variant, eq in WEN_EQ.items():
        law = LAWS["lyapunov_wen"].create(planar2, {**PARAMS["lyapunov_wen"][0], "variant": variant})
        lyap = LAWS["lyapunov_wen"].lyapunov(law.model, law.p, _motion(law, "lyapunov_wen", joint_inputs(2, 41), None))
        assert lyap.eq == eq and (lyap.V_dot is None) == (variant == 73)


@pytest.mark.parametrize("name", ["adaptive_slotine_li", "adaptive_slotine_li_kp", "adaptive_desired_compensation"])
def test_the_adaptive_laws_v_carries_the_parameter_term_of_their_belief(planar2, name):
    """[14.88]/[14.103] with 1/2 chi~^T F chi~, chi~ = chi_belief - chi_hat, F = 1/gamma: once
    the estimates have moved, written here with pinocchio's A."""
    law = LAWS[name].create(planar2, PARAMS[name][0])
    m = RobotModel(planar2)
    u = joint_inputs(2, 42)
    x = law.update(0.0, u, law.initial_state(), 1e-2)
    chi_tilde = m.chi() - x
    assert np.abs(chi_tilde).max() > 1e-6
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    e_r = de + law.p["Lambda"] * e
    expected = 0.5 * e_r @ A_of(m, u["q"]) @ e_r + 0.5 * chi_tilde @ chi_tilde / 0.3
    if "Kp" in law.p:
        expected += 0.5 * e @ (law.p["Kp"] * e)
    assert float(law.output(0.0, u, x)["V"][0]) == pytest.approx(expected, rel=1e-12)


CLOSED_LOOP = {  # law -> parameters (the belief is the plant; planar2: no gravity, no friction)
    "pd_gravity": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0]},
    "computed_torque": {"omega": [4.0, 6.0], "xi": [1.0, 0.7]},
    # not computed_torque_predictive: with the model at the desired state [14.31], the error
    # equation [14.25] (and so its V_dot) holds on the reference only (the test sees -8.6 against -13.3)
    "paden_panja": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0]},
    "paden_panja_filtered": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0]},
    "passivity_reference_velocity": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0]},
    "lyapunov_wen": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "variant": 71},
    "lyapunov_wen_72": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "variant": 72},
    "adaptive_slotine_li": {"Kd": [3.0, 2.0], "Lambda": [5.0, 7.0], "gamma": 0.3},
    "adaptive_slotine_li_kp": {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "Lambda": [5.0, 7.0], "gamma": 0.3},
    "adaptive_computed_torque": {"omega": [4.0, 6.0], "xi": [1.0, 0.7], "gamma": 0.3},
}


@pytest.mark.parametrize("key", sorted(CLOSED_LOOP))
def test_each_declared_v_dot_is_the_derivative_of_v_along_the_exact_closed_loop(planar2, key):
    """The chapter's V_dot against a central difference of V along the continuous closed loop
    (plant = belief, pinocchio's ABA for the plant's acceleration under the law's torque; the
    law's own state advanced by its update). A regulation reference for pd_gravity ([14.16]
    holds for a constant q_d), a moving one for the tracking laws."""
    name = "lyapunov_wen" if key.startswith("lyapunov_wen") else key
    law = LAWS[name].create(planar2, CLOSED_LOOP[key])
    m = RobotModel(planar2)
    assert not (m.Fv.any() or m.Fc.any() or m.Foff.any())
    w = np.array([1.3, 0.7])
    if name == "pd_gravity":
        ref = lambda t: (np.array([0.4, -0.3]), np.zeros(2), np.zeros(2))  # noqa: E731
    else:
        ref = lambda t: (0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t), -0.5 * w ** 2 * np.sin(w * t))  # noqa: E731
    t0, q0, dq0 = 0.3, np.array([0.2, 0.5]), np.array([-0.4, 0.6])
    x0 = law.update(t0, {**dict(zip(("q_d", "dq_d", "ddq_d"), ref(t0))), "q": q0, "dq": dq0, "ddq": np.zeros(2)},
                    law.initial_state(), 1e-3)  # a law state off its start (estimates moved, e~ != 0)

    def inputs(t, q, dq):
        u = {"q": q, "dq": dq, **dict(zip(("q_d", "dq_d", "ddq_d"), ref(t)))}
        u["ddq"] = np.zeros(2)
        tau = law.output(t, u, x0)["tau"]
        u["ddq"] = pin.aba(m.model, m.data, q, dq, tau).copy()  # Craig's measured acceleration
        return u

    def V(t, q, dq, x):
        u = inputs(t, q, dq)
        return float(LAWS[name].lyapunov(law.model, law.p, _motion(law, name, u, x)).V[0])

    u0 = inputs(t0, q0, dq0)
    ddq0 = u0["ddq"]
    lyap = LAWS[name].lyapunov(law.model, law.p, _motion(law, name, u0, x0))
    h = 1e-5
    side = {}
    for sgn in (1, -1):
        s = sgn * h
        q, dq = q0 + s * dq0 + 0.5 * s * s * ddq0, dq0 + s * ddq0
        side[sgn] = V(t0 + s, q, dq, law.update(t0, u0, x0, s))
    numeric = (side[1] - side[-1]) / (2 * h)
    assert abs(float(lyap.V_dot[0])) > 1e-3  # a state where V changes
    assert float(lyap.V_dot[0]) == pytest.approx(numeric, rel=1e-5, abs=1e-8), key


def test_parameter_weights_follow_the_adapt_mask_and_gamma():
    """F = 1/gamma on the adapted entries of chi (adapt 0: all 14 n, 1: the last body's 10, 2: the
    10 n inertial ones), 0 elsewhere and where gamma = 0."""
    from mocosim.controllers.adaptive import parameter_weights

    n = 2
    gamma = np.full(28, 0.5)
    gamma[3] = 0.0
    everything = parameter_weights({"gamma": gamma, "adapt": np.array(0)}, n)
    assert everything[3] == 0.0 and np.all(np.delete(everything, 3) == 2.0)
    last_body = parameter_weights({"gamma": gamma, "adapt": np.array(1)}, n)
    assert np.all(last_body[10:20] == 2.0) and not last_body[:10].any() and not last_body[20:].any()
    inertial = parameter_weights({"gamma": gamma, "adapt": np.array(2)}, n)
    assert inertial[3] == 0.0 and np.all(np.delete(inertial[:20], 3) == 2.0) and not inertial[20:].any()
    assert np.all(parameter_weights({"gamma": 0.25}, n) == 4.0)  # one gain for all; adapt defaults to all


def test_the_estimated_inertia_under_gravity_is_the_belief_models():
    """A_hat(q, chi) v = Phi(q, 0, v) chi - Phi(q, 0, 0) chi removes gravity: with chi the belief's
    own parameters it is A(q) v (PUMA 560, under gravity)."""
    spec = robot_spec("puma560")
    law = LAWS["adaptive_computed_torque"].create(spec, {})
    m = RobotModel(spec)
    r = np.random.default_rng(5)
    q, v = r.uniform(-1, 1, 6), r.uniform(-1, 1, 6)
    assert np.abs(m.Q(q)).max() > 1.0  # gravity matters here
    assert np.allclose(law.A_hat_times(q, v, m.chi()), A_of(m, q) @ v, rtol=1e-10, atol=1e-10)


def test_pd_gravity_at_desired_and_wen_73_declarations():
    spec = robot_spec("puma560")
    law = LAWS["pd_gravity"].create(spec, {"gravity_at_desired": 1})
    u = joint_inputs(6, 43)
    lyap = LAWS["pd_gravity"].lyapunov(law.model, law.p, _motion(law, "pd_gravity", u, None))
    assert lyap.eq == "E + U* of [14.55], V_dot = -q_dot^T Kd q_dot [14.52]"
    wen = LAWS["lyapunov_wen"].create(robot_spec("planar2"), {"Kp": [30.0, 20.0], "Kd": [3.0, 2.0], "variant": 73})
    u = joint_inputs(2, 44)
    lyap = LAWS["lyapunov_wen"].lyapunov(wen.model, wen.p, _motion(wen, "lyapunov_wen", u, None))
    assert float(lyap.V[0]) == pytest.approx(_v_energy(wen, u, None, A_of(wen.model, u["q"])), rel=1e-12)
    assert lyap.V_dot is None
