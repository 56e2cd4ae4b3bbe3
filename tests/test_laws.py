"""Every law against closed forms or a second implementation."""
import numpy as np
import pinocchio as pin
import pytest

from mocosim.controllers.adaptive import (AdaptiveComputedTorque, DesiredCompensationAdaptive, SlotineLiAdaptive,
                                  SlotineLiAdaptiveKp, lyapunov_P)
from mocosim.controllers.computed_torque import (ComputedTorquePosition, ComputedTorquePredictive, TaskComputedTorque,
                                         TaskPID)
from mocosim.controllers.lyapunov import WenLyapunov
from mocosim.controllers.passivity import PadenPanja, PadenPanjaFiltered, SlotineLi
from mocosim.controllers.pid import JointPID, triple_pole_gains
from mocosim.controllers.plant import RigidPlant
from mocosim.controllers.robots import robot_spec
from mocosim.controllers.sensing import Differentiator
from mocosim.controllers.task import task_error
from mocosim.controllers.trajectories import TaskQuintic


@pytest.fixture(scope="module")
def ur5():
    return robot_spec("ur5")


def _inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    q, dq, qd, dqd, ddqd = rng.uniform(-1, 1, (5, n))
    return {"q": q, "dq": dq, "q_d": qd, "dq_d": dqd, "ddq_d": ddqd}


def _pin_terms(law, q, dq):
    """A, C, Q straight from pinocchio (not through RobotModel)."""
    m, d = law.model.model, law.model.model.createData()
    return pin.crba(m, d, q), pin.computeCoriolisMatrix(m, d, q, dq), pin.computeGeneralizedGravity(m, d, q)


def test_slotine_li_torque_term_by_term(ur5):
    law = SlotineLi.create(ur5, {"Kp": 30.0, "Kd": 7.0, "Lambda": 3.0, "friction_comp": 0})
    u = _inputs(6, 1)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    dq_r, ddq_r = u["dq_d"] + 3 * e, u["ddq_d"] + 3 * de
    A, C, Q = _pin_terms(law, u["q"], u["dq"])
    expected = A @ ddq_r + C @ dq_r + Q + 30 * e + 7 * (dq_r - u["dq"])
    y = law.output(0, u, law.initial_state())
    assert np.allclose(y["tau"], expected, atol=1e-10)
    assert np.isclose(y["V"][0], 0.5 * (dq_r - u["dq"]) @ A @ (dq_r - u["dq"]) + 15 * e @ e)


def test_paden_panja_and_filtered(ur5):
    u = _inputs(6, 2)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    law = PadenPanja.create(ur5, {"Kp": 20.0, "Kd": 4.0, "friction_comp": 0})
    A, C, Q = _pin_terms(law, u["q"], u["dq"])
    assert np.allclose(law.output(0, u, None)["tau"], A @ u["ddq_d"] + C @ u["dq_d"] + Q + 20 * e + 4 * de, atol=1e-10)
    f = PadenPanjaFiltered.create(ur5, {"Kp": 20.0, "Kd": 4.0, "Lambda": 2.0, "friction_comp": 0})
    et = np.linspace(-0.1, 0.1, 6)
    assert np.allclose(f.output(0, u, et)["tau"], A @ u["ddq_d"] + C @ u["dq_d"] + Q + 20 * et + 4 * de, atol=1e-10)
    assert np.allclose(f.update(0, u, et, 1e-3), et + 1e-3 * (-2 * et + de))


@pytest.mark.parametrize("variant", [71, 72, 73])
def test_wen_variants(ur5, variant):
    u = _inputs(6, 3)
    law = WenLyapunov.create(ur5, {"variant": variant, "Kp": 10.0, "Kd": 3.0, "friction_comp": 0})
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    if variant == 71:
        A, C, Q = _pin_terms(law, u["q"], u["dq_d"])
        ff = A @ u["ddq_d"] + C @ u["dq_d"] + Q
    elif variant == 72:
        A, C, Q = _pin_terms(law, u["q"], u["dq"])
        ff = A @ u["ddq_d"] + C @ u["dq"] + Q
    else:
        A, C, Q = _pin_terms(law, u["q_d"], u["dq_d"])
        ff = A @ u["ddq_d"] + C @ u["dq_d"] + Q
    assert np.allclose(law.output(0, u, None)["tau"], ff + 10 * e + 3 * de, atol=1e-10)


def test_wen_refuses_a_variant_the_chapter_does_not_number(ur5):
    """Only [14.71], [14.72] and [14.73]: another number is refused when the torque is computed, by its value."""
    law = WenLyapunov.create(ur5, {"variant": 71, "Kp": 10.0, "Kd": 3.0, "friction_comp": 0})
    law.p["variant"] = 74
    with pytest.raises(ValueError) as err:
        law.output(0, _inputs(6, 3), None)
    assert str(err.value) == "variant must be 71, 72 or 73, got 74"


def test_ct_position_and_predictive(ur5):
    u = _inputs(6, 4)
    e = u["q_d"] - u["q"]
    p = ComputedTorquePosition.create(ur5, {"omega": 5.0})
    A, C, Q = _pin_terms(p, u["q"], u["dq"])
    w = 25 * e - 10 * u["dq"]
    assert np.allclose(p.output(0, u, p.initial_state())["tau"], A @ w + C @ u["dq"] + Q + p.model.friction(u["dq"]),
                       atol=1e-9)
    pr = ComputedTorquePredictive.create(ur5, {"omega": 5.0})
    A, C, Q = _pin_terms(pr, u["q_d"], u["dq_d"])
    w = u["ddq_d"] + 10 * (u["dq_d"] - u["dq"]) + 25 * e
    assert np.allclose(pr.output(0, u, pr.initial_state())["tau"],
                       A @ w + C @ u["dq_d"] + Q + pr.model.friction(u["dq_d"]), atol=1e-9)


def test_slotine_li_adaptation_step_by_hand(ur5):
    """chi_hat_1 = chi_hat_0 + h F^-1 Phi^T e_r [14.96]; Phi^T e_r is the gradient of
    e_r^T Gamma_model(chi) in chi, here by finite differences through set_chi."""
    law = SlotineLiAdaptive.create(ur5, {"gamma": 0.7, "Lambda": 2.0, "Kd": 5.0})
    u = _inputs(6, 5)
    chi0 = law.initial_state()
    h = 1e-3
    chi1 = law.update(0, u, chi0, h)
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    e_r, dq_r, ddq_r = de + 2 * e, u["dq_d"] + 2 * e, u["ddq_d"] + 2 * de
    model = law.model.copy()

    def s(chi):  # e_r^T (A(chi) ddq_r + C(chi) dq_r + Q(chi) + Fv dq_r + Fc sign dq + Foff |sign dq|)
        model.set_chi(chi)
        A, C, Q = model.A(u["q"]), model.C(u["q"], u["dq"]), model.Q(u["q"])
        sg = np.sign(u["dq"])
        return e_r @ (A @ ddq_r + C @ dq_r + Q + model.Fv * dq_r + model.Fc * sg + model.Foff * np.abs(sg))
    grad = np.array([(s(chi0 + 1e-6 * ei) - s(chi0 - 1e-6 * ei)) / 2e-6 for ei in np.eye(len(chi0))])
    assert np.allclose(chi1, chi0 + h * 0.7 * grad, atol=1e-9)
    # the torque with chi_hat = the true chi is the non-adaptive [14.69] with Kp = 0
    ref = SlotineLi.create(ur5, {"Kp": 0.0, "Kd": 5.0, "Lambda": 2.0})
    assert np.allclose(law.output(0, u, chi0)["tau"], ref.output(0, u, None)["tau"], atol=1e-9)


def test_adaptive_variants_and_masks(ur5):
    u = _inputs(6, 6)
    kp = SlotineLiAdaptiveKp.create(ur5, {"Kp": 9.0, "Kd": 5.0, "Lambda": 2.0})
    base = SlotineLiAdaptive.create(ur5, {"Kd": 5.0, "Lambda": 2.0})
    chi = kp.initial_state()
    assert np.allclose(kp.output(0, u, chi)["tau"] - base.output(0, u, chi)["tau"], 9 * (u["q_d"] - u["q"]))
    pay = SlotineLiAdaptive.create(ur5, {"adapt": 1})
    moved = pay.update(0, u, chi, 1e-3) != chi
    assert moved[50:60].any() and not moved[:50].any() and not moved[60:].any()  # last body only
    zero = SlotineLiAdaptive.create(ur5, {"estimate0": 1, "adapt": 2}).initial_state()
    assert not zero[:60].any() and np.array_equal(zero[60:], chi[60:])
    dc = DesiredCompensationAdaptive.create(ur5, {"Kp": 9.0, "Kd": 5.0, "Lambda": 2.0, "Kn": 3.0})
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    e_r = de + 2 * e
    ff = dc.model.inverse_dynamics(u["q_d"], u["dq_d"], u["ddq_d"])
    assert np.allclose(dc.output(0, u, chi)["tau"], ff + 5 * e_r + 9 * e + 3 * np.linalg.norm(e) * e_r, atol=1e-9)


def test_lyapunov_equation_solution():
    Kp, Kd = np.array([100.0, 4.0]), np.array([20.0, 1.0])
    P = lyapunov_P(Kp, Kd, np.ones(2))
    for j in range(2):
        a = np.array([[0, 1], [-Kp[j], -Kd[j]]])
        assert np.allclose(a.T @ P[j] + P[j] @ a, -np.eye(2), atol=1e-12)
        assert np.all(np.linalg.eigvalsh(P[j]) > 0)


def test_adaptive_computed_torque_with_exact_estimate_is_computed_torque(ur5):
    law = AdaptiveComputedTorque.create(ur5, {"omega": 4.0, "T_acc": 0.0, "acceleration": 0})
    u = _inputs(6, 7)
    x = law.initial_state()
    e, de = u["q_d"] - u["q"], u["dq_d"] - u["dq"]
    w = u["ddq_d"] + 8 * de + 16 * e
    assert np.allclose(law.output(0, u, x)["tau"], law.model.inverse_dynamics(u["q"], u["dq"], w), atol=1e-9)
    x1 = law.update(0, u, x, 1e-3)
    x2 = law.update(1e-3, {**u, "dq": u["dq"] + 1e-3}, x1, 1e-3)
    assert np.allclose(x2[84 + 6:84 + 12], 1.0)  # the acceleration estimate: (dq_k - dq_{k-1}) / h
    measured = AdaptiveComputedTorque.create(ur5, {"omega": 4.0, "acceleration": 1})
    ddq = np.linspace(-1.0, 2.0, 6)
    x3 = measured.update(0, {**u, "ddq": ddq}, measured.initial_state(), 1e-3)
    assert np.array_equal(x3[84 + 6:84 + 12], ddq)  # measured: the ddq input as given
    assert "ddq" not in AdaptiveComputedTorque.depends("tau")  # only the update reads it: no loop


def test_triple_pole_tuning(ur5):
    law = JointPID.create(ur5, {"omega": 10.0})
    kp, kd, ki, a = triple_pole_gains(law.model, np.full(6, 10.0))
    Fv = law.model.Fv
    for j in range(6):  # a s^3 + (Kd + Fv) s^2 + Kp s + Ki = a (s + w)^3  [14.9]
        assert np.allclose([a[j], kd[j] + Fv[j], kp[j], ki[j]], a[j] * np.array([1, 30, 300, 1000]))
    rng = np.random.default_rng(9)
    for _ in range(20):  # a_j bounds A_jj (max over sampled configurations)
        assert np.all(np.diag(law.model.A(rng.uniform(-np.pi, np.pi, 6))) <= a * 1.05)
    assert np.allclose(law.Kp, kp) and np.allclose(law.Ki, ki)


def test_pid_integral_switching_and_anti_windup(ur5):
    law = JointPID.create(ur5, {"Kp": 10.0, "Kd": 1.0, "Ki": 5.0, "e_int_max": 0.5, "e_int_min": 0.01,
                                "tau_max": 3.0})
    z = np.zeros(6)
    u = {"q": z, "dq": z, "q_d": np.array([1.0, 0.2, 0.005, 0.2, -0.2, 0.0]), "dq_d": z, "ddq_d": z}
    x = law.update(0, u, np.zeros(6), 0.1)
    # joint 1: |e| > e_int_max; joint 3: |e| < e_int_min; joints 2, 4, 5 integrate (not saturated: 2 N m)
    assert np.allclose(x, [0.0, 0.02, 0.0, 0.02, -0.02, 0.0])
    u["q_d"] = np.array([0.4, 0.4, 0.4, 0.4, 0.4, 0.4])  # 10 * 0.4 = 4 > 3: saturated, no windup
    assert np.allclose(law.update(0, u, np.zeros(6), 0.1), 0.0)
    assert np.allclose(law.output(0, u, np.zeros(6))["tau"], 3.0)


def test_a_law_without_a_lyapunov_function_says_so_when_asked_for_v(ur5):
    """Law.lyapunov_now: V as the law believes it; a law whose chapter gives none (the PID) refuses by name."""
    law = JointPID.create(ur5, {"Kp": 10.0, "Kd": 1.0, "Ki": 5.0})
    with pytest.raises(ValueError) as err:
        law.lyapunov_now(_inputs(6))
    assert str(err.value) == f"law {JointPID.name!r} declares no Lyapunov function"


def test_task_trajectory_inverse_kinematics(ur5):
    traj = TaskQuintic.create(ur5, {"q_start": ur5["q_home"], "dp": [0.1, -0.05, 0.08], "T": 1.0})
    m = traj.model
    x = traj.initial_state()
    for t in np.linspace(0, 1.0, 11):
        y = traj.output(t, {}, x)
        assert np.abs(task_error(y["X_d"], m.ee_pose(y["q_d"]))).max() < 1e-9      # q_d = g(X_d)   [14.18]
        J = m.jacobian(y["q_d"])
        assert np.allclose(J @ y["dq_d"], y["dX_d"], atol=1e-6)                     # [14.19]
        assert np.allclose(J @ y["ddq_d"] + m.jdot_qdot(y["q_d"], y["dq_d"]), y["ddX_d"], atol=1e-5)  # [14.20]
        x = traj.update(t, {}, x, 0.1)


def test_task_computed_torque_resolves_the_acceleration():
    spec = robot_spec("panda")
    law = TaskComputedTorque.create(spec, {"omega": 5.0, "q_rest": spec["q_home"], "damping": 1e-8})
    m = law.model
    q = np.array(spec["q_home"]) + 0.1
    dq = np.linspace(-0.3, 0.3, 7)
    X_d = np.concatenate([m.ee_pose(q)[:3, 3] + 0.01, pin.log3(m.ee_pose(q)[:3, :3])])
    u = {"q": q, "dq": dq, "X_d": X_d, "dX_d": np.zeros(6), "ddX_d": np.zeros(6)}
    y = law.output(0, u, None)
    ddq = m.forward_dynamics(q, dq, y["tau"])
    w = 10 * y["de_x"] + 25 * y["e_x"]
    assert np.allclose(m.jacobian(q) @ ddq + m.jdot_qdot(q, dq), w, atol=1e-6)  # X_ddot = w  [14.34]


def test_task_pid_is_jacobian_transpose(ur5):
    law = TaskPID.create(ur5, {"Kp": 100.0, "Kd": 10.0, "Dq": 0.0})
    u = _inputs(6, 8)
    u["X_d"], u["dX_d"], u["ddX_d"] = np.array([0.3, 0.1, 0.4, 0.1, 0.2, 0.3]), np.zeros(6), np.zeros(6)
    m = law.model
    J = m.jacobian(u["q"])
    F = 100 * task_error(u["X_d"], m.ee_pose(u["q"])) + 10 * (-J @ u["dq"])
    assert np.allclose(law.output(0, u, np.zeros(6))["tau"], J.T @ F + m.Q(u["q"]), atol=1e-9)


def test_differentiator():
    d = Differentiator.create(robot_spec("planar2"), {})
    x = d.initial_state()
    h = 1e-3
    for k in range(5):
        t = k * h
        q = np.array([np.sin(t), 2 * t])
        y = d.output(t, {"q": q}, x)["dq"]
        x = d.update(t, {"q": q}, x, h)
    assert np.allclose(y, [(np.sin(4 * h) - np.sin(3 * h)) / h, 2.0])
    f = Differentiator.create(robot_spec("planar2"), {"T_f": 9e-3})  # alpha = 0.1
    x = f.initial_state()
    for k in range(3):
        y = f.output(k * h, {"q": np.array([k * h, 0.0])}, x)["dq"]
        x = f.update(k * h, {"q": np.array([k * h, 0.0])}, x, h)
    assert np.isclose(y[0], 0.1 + 0.9 * 0.1)  # two filtered unit slopes: 0.1, then 0.19


def test_measurement_noise_is_deterministic_per_instant():
    spec = robot_spec("planar2")
    p = RigidPlant.create(spec, {"velocity_noise": 0.1, "encoder_resolution": 0.01, "q0": [0.123, -0.456]})
    x = p.initial_state()
    u = {"tau": np.zeros(2), "u": np.zeros(2)}
    a, b, c = p.output(0.5, u, x), p.output(0.5, u, x), p.output(0.501, u, x)
    assert np.array_equal(a["dq_m"], b["dq_m"]) and not np.array_equal(a["dq_m"], c["dq_m"])
    assert np.allclose(a["q_m"], [0.12, -0.46])
    samples = np.array([p.output(k * 1e-3, u, x)["dq_m"] for k in range(2000)])
    assert abs(samples.mean()) < 0.01 and 0.09 < samples.std() < 0.11


def test_craigs_acceleration_estimate_is_a_first_order_filter_of_the_backward_difference(ur5):
    """acceleration = 0: ddq_k = ddq_{k-1} + h/(T_acc + h) ((dq_k - dq_{k-1})/h - ddq_{k-1}), from 0
    before the first difference; three updates written out here."""
    law = AdaptiveComputedTorque.create(ur5, {"omega": 4.0, "T_acc": 0.003, "acceleration": 0})
    u = _inputs(6, 11)
    h, a = 1e-3, 1e-3 / (0.003 + 1e-3)
    x, f, prev = law.initial_state(), np.zeros(6), None
    for k, dq in enumerate((u["dq"], u["dq"] + 2e-3, u["dq"] + 1e-3)):
        x = law.update(k * h, {**u, "dq": dq}, x, h)
        raw = np.zeros(6) if prev is None else (dq - prev) / h
        f = f + a * (raw - f)
        prev = dq
        assert np.allclose(x[84 + 6:84 + 12], f, rtol=1e-12, atol=1e-15), k
    assert np.abs(f).max() > 0.1


def _normals_written_out(seed, t_ns, n):
    """The noise stream of sensing.standard_normals, a second time: splitmix64 with 64-bit
    wrapping arithmetic (numpy uint64), the key from seed and t, Box-Muller."""
    M = np.uint64

    def mix(z):
        with np.errstate(over="ignore"):
            z = M(z) + M(0x9E3779B97F4A7C15)
            z = (z ^ (z >> M(30))) * M(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> M(27))) * M(0x94D049BB133111EB)
        return z ^ (z >> M(31))

    key = mix(mix(seed) ^ M(t_ns))
    out = []
    for i in range(n):
        with np.errstate(over="ignore"):
            k1, k2 = mix(key + M(2 * i + 1)), mix(key + M(2 * i + 2))
        u1, u2 = (float(k1 >> M(11)) + 0.5) / 2 ** 53, (float(k2 >> M(11)) + 0.5) / 2 ** 53
        out.append(np.sqrt(-2 * np.log(u1)) * np.cos(2 * np.pi * u2))
    return np.array(out)


def test_the_noise_stream_is_standard_normal_and_independent():
    """10^4 draws over instants and joints: the empirical CDF within 0.02 of the normal one
    (Kolmogorov-Smirnov; 0.0163 is the 1 % critical value), no correlation between joints or from
    one instant to the next (|r| < 0.05), other seeds other draws."""
    from math import erf, sqrt

    from mocosim.controllers.sensing import standard_normals

    z = np.array([standard_normals(3, k * 1_000_000, 5) for k in range(2000)])
    flat = np.sort(z.reshape(-1))
    cdf = np.array([0.5 * (1 + erf(x / sqrt(2))) for x in flat])
    k = np.arange(1, flat.size + 1) / flat.size
    assert max(np.abs(k - cdf).max(), np.abs(k - 1 / flat.size - cdf).max()) < 0.02
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.05 and abs(np.corrcoef(z[:-1, 2], z[1:, 2])[0, 1]) < 0.05
    assert not np.array_equal(standard_normals(4, 0, 5), standard_normals(3, 0, 5))
    assert np.array_equal(standard_normals(3, 123, 5), standard_normals(3, 123, 5))


def test_the_measurement_model_written_out():
    """q_m rounds each joint to its own encoder step (0: exact); dq_m = dq + sigma N(0, 1) from the
    counter-based stream of (noise_seed, t in ns), one draw per joint; no noise: dq itself."""
    spec = robot_spec("planar2")
    p = RigidPlant.create(spec, {"velocity_noise": [0.1, 0.3], "encoder_resolution": [0.01, 0.0], "noise_seed": 7,
                                 "q0": [0.123, -0.456], "dq0": [0.5, -0.25]})
    x = p.initial_state()
    u = {"tau": np.zeros(2), "u": np.zeros(2)}
    t = 0.257
    y = p.output(t, u, x)
    assert y["q_m"][0] == pytest.approx(0.12, abs=1e-15) and y["q_m"][1] == -0.456  # the exact joint untouched
    draw = _normals_written_out(7, 257_000_000, 2)
    assert np.allclose(y["dq_m"], np.array([0.5, -0.25]) + np.array([0.1, 0.3]) * draw, rtol=0, atol=1e-15)
    quiet = RigidPlant.create(spec, {"q0": [0.123, -0.456], "dq0": [0.5, -0.25]})
    yq = quiet.output(t, u, quiet.initial_state())
    assert yq["dq_m"].tolist() == [0.5, -0.25] and yq["q_m"].tolist() == [0.123, -0.456]


def test_each_laws_V_unit_is_its_V_outputs():
    """One source for V's unit: the law's V_unit (what the validator and the view read) is the unit
    its V output declares (what its FMU says): rad^2/s^2 for the computed-torque error equation's,
    J for an energy."""
    from mocosim.controllers.registry import LAWS

    for name, cls in LAWS.items():
        V = next((p for p in cls.outputs if p.name == "V"), None)
        if V is not None:
            assert V.unit == cls.V_unit, name
    assert LAWS["computed_torque"].V_unit == "rad^2/s^2" and LAWS["pd_gravity"].V_unit == "J"


@pytest.fixture(scope="module")
def ur5m():
    from mocosim.controllers.model import RobotModel

    return RobotModel(robot_spec("ur5"))


def test_the_estimated_inertia_is_the_models_at_the_true_parameters(ur5m):
    """A(q, chi_hat) by the regressor, at chi_hat = chi, is the model's A(q) (CRBA and the rotors) on
    a robot with gravity (the regressor's Phi(q, 0, 0) chi is Q(q): it must be taken away), and its
    eigenvalues are A's."""
    from mocosim.controllers.adaptive import estimated_inertia, estimated_inertia_eigenvalues

    ur5 = ur5m
    rng = np.random.default_rng(4)
    q = rng.uniform(-2, 2, (3, ur5.n))
    chi = np.tile(ur5.chi(), (3, 1))
    A = estimated_inertia(ur5, q, chi)
    for k in range(3):
        M = ur5.A(q[k])
        assert np.allclose(A[k], M, atol=1e-9)
        assert np.allclose(estimated_inertia_eigenvalues(ur5, q[k:k + 1], chi[k:k + 1])[0], np.linalg.eigvalsh(M),
                           atol=1e-9)


def test_block_b3_holds_the_error_of_the_adapted_parameters_only(ur5m):
    """[14.102]'s block B3 takes Phi chi~ over the adapted entries (`adapt`: 1 the last body's 10): the
    other entries' error, however large, is not in its input."""
    from mocosim.controllers.adaptive import adapt_mask
    from mocosim.controllers.law import Motion

    ur5 = ur5m
    rng = np.random.default_rng(5)
    k, n = 4, ur5.n
    s = Motion(rng.uniform(-1, 1, (k, n)), rng.uniform(-1, 1, (k, n)), rng.uniform(-1, 1, (k, n)),
               rng.uniform(-1, 1, (k, n)), rng.uniform(-1, 1, (k, n)),
               chi_hat=np.tile(ur5.chi(), (k, 1)) * rng.uniform(0.5, 1.5, (k, len(ur5.chi()))))
    g = {"Lambda": np.full(n, 5.0), "gamma": np.array(1.0), "adapt": np.array(1)}
    block = SlotineLiAdaptive.passive_block(ur5, g, s)
    tilde = (ur5.chi() - s.chi_hat) * adapt_mask(n, 1)
    e_r = s.de + 5.0 * s.e
    want = np.array([ur5.regressor_sl(a, b, b + er, acc) @ x for a, b, er, acc, x in
                     zip(s.q, s.dq, e_r, s.ddq_d + 5.0 * s.de, tilde)])
    assert np.allclose(block.u, want, atol=1e-12) and np.allclose(block.y, -e_r)
    every = SlotineLiAdaptive.passive_block(ur5, {**g, "adapt": np.array(0)}, s)
    assert not np.allclose(every.u, block.u)  # (the mask matters here)
