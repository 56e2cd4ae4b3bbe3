"""Plant, trajectories and the two foundation laws against closed forms."""
import numpy as np
import pytest

from mocosim.controllers.computed_torque import ComputedTorque
from mocosim.controllers.pd import PDGravity
from mocosim.controllers.plant import RigidPlant
from mocosim.controllers.robots import robot_spec
from mocosim.controllers.trajectories import Constant, Quintic, Sines


@pytest.fixture(scope="module")
def panda():
    return robot_spec("panda")


def test_plant_energy_drift_without_friction_and_torque(panda):
    """RK4 substeps of 0.25 ms: |H(10 s) - H(0)| / |H(0)| < 1e-6 for a panda falling freely."""
    plant = RigidPlant.create(panda, {"friction": 0, "q0": panda["q_home"], "dq0": 0.5})
    u = {"tau": np.zeros(7), "u": np.zeros(7)}
    x = plant.initial_state()
    y = plant.output(0, u, x)
    H0 = y["E"][0] + y["U"][0]
    Hmax_dev = 0.0
    for k in range(10_000):
        x = plant.update(k * 1e-3, u, x, 1e-3)
        if k % 100 == 0:
            y = plant.output(0, u, x)
            Hmax_dev = max(Hmax_dev, abs(y["E"][0] + y["U"][0] - H0))
    assert np.abs(x[7:]).max() > 1.0  # it really moved
    assert Hmax_dev / abs(H0) < 1e-6


def test_plant_rk4_converges_at_fourth_order():
    spec = robot_spec("planar2")
    def final(h_int):
        p = RigidPlant.create(spec, {"q0": [0.3, 0.2], "dq0": [1.0, -2.0], "h_int": h_int})
        x = p.initial_state()
        u = {"tau": np.array([0.5, -0.2]), "u": np.zeros(2)}
        for k in range(100):
            x = p.update(k * 1e-2, u, x, 1e-2)
        return x
    ref = final(1e-4)
    e1, e2 = np.abs(final(1e-2) - ref).max(), np.abs(final(5e-3) - ref).max()
    assert 12 < e1 / e2 < 20  # 2^4 = 16


def test_plant_actuator_and_saturation(panda):
    p = RigidPlant.create(panda, {"input_mode": 1, "N": 10.0, "Ka": 2.0, "KT": 0.5, "tau_max": 3.0})
    tau = p.applied_torque({"u": np.array([0.1, -0.1, 0.2, 0.5, -1.0, 0.0, 0.05]), "tau": np.zeros(7)})
    assert np.allclose(tau, np.clip(10 * 2 * 0.5 * np.array([0.1, -0.1, 0.2, 0.5, -1.0, 0.0, 0.05]), -3, 3))


def test_plant_friction_dissipates(panda):
    spec = robot_spec("puma560")
    p = RigidPlant.create(spec, {"q0": spec["q_home"], "dq0": 1.0})
    x = p.initial_state()
    u = {"tau": p.model.Q(x[:6]), "u": np.zeros(6)}  # hold gravity: friction alone acts
    for k in range(200):
        u["tau"] = p.model.Q(x[:6])
        x = p.update(k * 1e-3, u, x, 1e-3)
    assert np.abs(x[6:]).max() < 1.0


@pytest.mark.parametrize("cls, params", [
    (Quintic, {"q_start": [0.1, -0.2], "q_goal": [1.0, 0.5], "t_start": 0.3, "T": 1.5}),
    (Sines, {"q_offset": [0.2, 0.1], "amplitude": [[0.3, 0.1], [0.05, 0.2], [0.0, 0.1]],
             "omega": [[1.0, 2.0], [3.0, 5.0], [7.0, 0.5]], "phase": 0.4}),
])
def test_trajectory_derivatives_are_consistent(cls, params):
    tr = cls.create(robot_spec("planar2"), params)
    eps = 1e-6
    for t in np.linspace(0.0, 2.0, 23):
        q0, dq, ddq = tr.sample(t)
        qp, dqp, _ = tr.sample(t + eps)
        qm, dqm, _ = tr.sample(t - eps)
        assert np.allclose((qp - qm) / (2 * eps), dq, atol=1e-7)
        assert np.allclose((dqp - dqm) / (2 * eps), ddq, atol=1e-6)


def test_quintic_is_rest_to_rest():
    tr = Quintic.create(robot_spec("planar2"), {"q_start": [0.0, 1.0], "q_goal": [1.0, -1.0], "T": 2.0})
    q, dq, ddq = tr.sample(0.0)
    assert np.allclose(q, [0, 1]) and np.allclose(dq, 0) and np.allclose(ddq, 0)
    q, dq, ddq = tr.sample(2.0)
    assert np.allclose(q, [1, -1]) and np.allclose(dq, 0) and np.allclose(ddq, 0)
    assert np.allclose(tr.sample(1.0)[0], [0.5, 0.0])  # symmetric


def test_constant_trajectory():
    tr = Constant.create(robot_spec("planar2"), {"q_goal": [0.3, -0.4]})
    q, dq, ddq = tr.sample(5.0)
    assert np.allclose(q, [0.3, -0.4]) and not dq.any() and not ddq.any()


def test_pd_gravity_torque_and_lyapunov(panda):
    law = PDGravity.create(panda, {"Kp": 50.0, "Kd": 5.0})
    rng = np.random.default_rng(0)
    q, dq, qd = rng.uniform(-1, 1, (3, 7))
    u = {"q": q, "dq": dq, "q_d": qd, "dq_d": np.zeros(7), "ddq_d": np.zeros(7)}
    y = law.output(0.0, u, None)
    m = law.model
    assert np.allclose(y["tau"], 50 * (qd - q) - 5 * dq + m.Q(q))
    assert np.isclose(y["V"][0], 0.5 * dq @ m.A(q) @ dq + 25 * (qd - q) @ (qd - q))
    y2 = PDGravity.create(panda, {"Kp": 50.0, "Kd": 5.0, "gravity_at_desired": 1}).output(0.0, u, None)
    assert np.allclose(y2["tau"] - y["tau"], m.Q(qd) - m.Q(q))


def test_computed_torque_linearises_exactly(panda):
    """With the plant's own model, A^-1 (tau - H) = w: q_ddot = w of [14.23]."""
    law = ComputedTorque.create(panda, {"omega": [10, 12, 14, 16, 18, 20, 22], "xi": 0.8})
    rng = np.random.default_rng(1)
    q, dq, qd, dqd, ddqd = rng.uniform(-1, 1, (5, 7))
    y = law.output(0.0, {"q": q, "dq": dq, "q_d": qd, "dq_d": dqd, "ddq_d": ddqd}, law.initial_state())
    omega = np.array([10, 12, 14, 16, 18, 20, 22.0])
    w = ddqd + 2 * 0.8 * omega * (dqd - dq) + omega ** 2 * (qd - q)
    assert np.allclose(law.model.forward_dynamics(q, dq, y["tau"]), w, atol=1e-9)


def test_belief_payload_changes_the_law(panda):
    exact = ComputedTorque.create(panda, {})
    heavy = ComputedTorque.create(panda, {"payload_mass": 2.0})
    q = np.array(panda["q_home"])
    u = {"q": q, "dq": np.zeros(7), "q_d": q, "dq_d": np.zeros(7), "ddq_d": np.zeros(7)}
    d = heavy.output(0, u, heavy.initial_state())["tau"] - exact.output(0, u, exact.initial_state())["tau"]
    assert np.abs(d).max() > 1.0  # 2 kg at the tool: newtons-metres at the shoulder


def test_plant_acceleration_is_the_forward_dynamics_under_the_applied_torque():
    """ddq = A(q)^-1 (sat(tau) - C dq - Q - Fv dq - Fc tanh(dq/v_eps)) [14.1], from pinocchio's
    crba and nonLinearEffects and the friction written out here; it follows the torque input."""
    import pinocchio as pin

    spec = robot_spec("puma560")
    p = RigidPlant.create(spec, {"q0": spec["q_home"], "dq0": [0.3, -0.2, 0.1, 0.5, -0.4, 0.2], "tau_max": 5.0})
    x = p.initial_state()
    q, dq = x[:6], x[6:]
    m = p.model
    A = pin.crba(m.model, m.data, q)
    A = np.triu(A) + np.triu(A, 1).T
    nle = pin.nonLinearEffects(m.model, m.data, q, dq)
    fr = m.Fv * dq + m.Fc * np.tanh(dq / 1e-3) + m.Foff * np.abs(np.tanh(dq / 1e-3))
    for tau in (np.zeros(6), np.array([3.0, -9.0, 2.0, 0.5, 7.0, -1.0])):
        y = p.output(0.0, {"tau": tau, "u": np.zeros(6)}, x)
        expect = np.linalg.solve(A, np.clip(tau, -5, 5) - nle - fr)
        assert np.allclose(y["ddq"], expect, rtol=1e-10, atol=1e-10)
    assert RigidPlant.depends("ddq") == ("tau", "u")


@pytest.mark.parametrize("only", ["Fv", "Fc", "Foff"])
def test_each_friction_term_alone_acts_on_the_plant(only):
    """A robot with one friction term alone (the others zero) still has friction: ddq = A^-1 (tau -
    C dq - Q - that term), written out here with pinocchio's crba and nonLinearEffects."""
    import pinocchio as pin

    spec = dict(robot_spec("puma560"))
    for k in ("Fv", "Fc", "Foff"):
        if k != only:
            spec[k] = [0.0] * 6
    p = RigidPlant.create(spec, {"q0": spec["q_home"], "dq0": [0.3, -0.2, 0.1, 0.5, -0.4, 0.2]})
    x = p.initial_state()
    q, dq = x[:6], x[6:]
    m = p.model
    A = pin.crba(m.model, m.data, q)
    A = np.triu(A) + np.triu(A, 1).T
    s = np.tanh(dq / 1e-3)
    fr = {"Fv": m.Fv * dq, "Fc": m.Fc * s, "Foff": m.Foff * np.abs(s)}[only]
    assert np.abs(fr).max() > 0.1
    tau = np.array([3.0, -9.0, 2.0, 0.5, 7.0, -1.0])
    y = p.output(0.0, {"tau": tau, "u": np.zeros(6)}, x)
    expect = np.linalg.solve(A, tau - pin.nonLinearEffects(m.model, m.data, q, dq) - fr)
    assert np.allclose(y["ddq"], expect, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("resolution, sigma", [(1e-3, 0.0), (0.5, 0.0), (0.0, 0.01), (0.0, 0.0)])
def test_the_plants_sensors_quantise_and_add_noise(resolution, sigma):
    """q_m = round(q / r) r per joint (r > 0, also below one radian), dq_m = dq + sigma N(0, 1) of
    the counter-based stream at t; with neither, q_m = q and dq_m = dq exactly."""
    from mocosim.controllers.sensing import standard_normals

    spec = robot_spec("planar2")
    q0 = [0.1234567, -0.7654321]
    p = RigidPlant.create(spec, {"q0": q0, "dq0": [0.3, -0.2], "encoder_resolution": resolution,
                                 "velocity_noise": sigma, "noise_seed": 7})
    x = p.initial_state()
    y = p.output(0.25, {"tau": np.zeros(2), "u": np.zeros(2)}, x)
    q_m = np.round(np.array(q0) / resolution) * resolution if resolution else np.array(q0)
    np.testing.assert_array_equal(y["q_m"], q_m)
    if resolution:
        assert np.abs(y["q_m"] - y["q"]).max() > 0  # a step of the encoder shows
    np.testing.assert_array_equal(y["dq_m"], np.array([0.3, -0.2]) + sigma * standard_normals(7, 250_000_000, 2))


def test_wens_law_refuses_a_variant_it_does_not_have():
    """The declaration's choices refuse it when parameters are resolved; a caller that sets it past
    them (an FMI caller's fmi2SetInteger) gets the law's own refusal, naming the value."""
    from mocosim.controllers.lyapunov import WenLyapunov

    spec = robot_spec("planar2")
    with pytest.raises(ValueError):
        WenLyapunov.resolve_params(2, {"variant": 74})
    law = WenLyapunov.create(spec, {})
    law.p = {**law.p, "variant": np.array(74)}
    u = {k: np.zeros(2) for k in ("q", "dq", "q_d", "dq_d", "ddq_d")}
    with pytest.raises(ValueError) as err:
        law.output(0.0, u, law.initial_state())
    assert str(err.value) == "variant must be 71, 72 or 73, got 74"


@pytest.mark.parametrize("resolution, sigma, same", [(0.0, 0.0, True), (1e-3, 0.0, False), (0.0, 0.01, False)])
def test_the_ideal_sensor_shortcut_gives_what_the_sensors_give_without_resolution_or_noise(resolution, sigma, same):
    """The plant skips its sensors (q_m = q, dq_m = dq) where neither a resolution nor a noise is set: the
    sensors' own path gives those values bitwise then (the shortcut changes no output), and other
    values once either is set (the shortcut is not taken then)."""
    spec = robot_spec("planar2")
    p = RigidPlant.create(spec, {"q0": [0.1234567, -0.7654321], "dq0": [0.3, -0.2], "encoder_resolution": resolution,
                                 "velocity_noise": sigma, "noise_seed": 7})
    x, u = p.initial_state(), {"tau": np.zeros(2), "u": np.zeros(2)}
    assert p.ideal_sensors is (resolution == 0 and sigma == 0)
    p.ideal_sensors = False
    y = p.output(0.25, u, x)
    shortcut = (np.array_equal(y["q_m"], x[:2]) and np.array_equal(y["dq_m"], x[2:]))
    assert shortcut is same
