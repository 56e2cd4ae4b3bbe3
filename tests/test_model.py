"""RobotModel against independent computations: closed forms, finite differences, identities."""
import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from mocosim.controllers.model import RobotModel
from mocosim.controllers.robots import SHARED_DATA, _dh_matrix

ROBOTS = ["panda", "ur5", "planar2", "puma560"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return RobotModel.load(request.param)


def _state(r, seed=0):
    rng = np.random.default_rng(seed)
    return (r.q_home + rng.uniform(-0.5, 0.5, r.n), rng.uniform(-1, 1, r.n), rng.uniform(-2, 2, r.n))


def test_dof_and_names():
    assert RobotModel.load("panda").n == 7
    assert RobotModel.load("ur5").n == 6
    assert RobotModel.load("planar2").n == 2
    assert RobotModel.load("puma560").n == 6


def test_inertia_symmetric_positive(robot):
    q, _, _ = _state(robot)
    A = robot.A(q)
    assert np.allclose(A, A.T, atol=1e-14)
    assert np.linalg.eigvalsh(A).min() > 0


def test_skew_symmetry_of_Adot_minus_2C(robot):
    q, dq, _ = _state(robot, 1)
    eps = 1e-6
    Adot = (robot.A(q + eps * dq) - robot.A(q - eps * dq)) / (2 * eps)  # A_dot along q_dot
    N = Adot - 2 * robot.C(q, dq)
    assert np.abs(N + N.T).max() < 1e-7


def test_gravity_is_gradient_of_potential(robot):
    q, _, _ = _state(robot, 2)
    eps = 1e-6
    grad = np.array([(robot.potential_energy(q + eps * e) - robot.potential_energy(q - eps * e)) / (2 * eps)
                     for e in np.eye(robot.n)])
    assert np.allclose(grad, robot.Q(q), atol=1e-6)


def test_H_and_inverse_dynamics(robot):
    q, dq, ddq = _state(robot, 3)
    tau = robot.inverse_dynamics(q, dq, ddq)
    assert np.allclose(robot.A(q) @ ddq + robot.H(q, dq), tau, atol=1e-10)
    assert np.allclose(robot.A(q) @ ddq + robot.C(q, dq) @ dq + robot.Q(q) + robot.friction(dq), tau, atol=1e-10)
    assert np.allclose(robot.forward_dynamics(q, dq, tau), ddq, atol=1e-9)


def test_regressor_times_chi_is_inverse_dynamics(robot):
    q, dq, ddq = _state(robot, 4)
    assert np.allclose(robot.regressor(q, dq, ddq) @ robot.chi(), robot.inverse_dynamics(q, dq, ddq), atol=1e-10)


def test_slotine_li_regressor(robot):
    q, dq, ddq_r = _state(robot, 5)
    dq_r = np.linspace(-0.7, 0.4, robot.n)
    s = np.sign(dq)
    ref = (robot.A(q) @ ddq_r + robot.C(q, dq) @ dq_r + robot.Q(q)
           + robot.Fv * dq_r + robot.Fc * s + robot.Foff * np.abs(s))
    assert np.allclose(robot.regressor_sl(q, dq, dq_r, ddq_r) @ robot.chi(), ref, atol=1e-10)
    assert np.allclose(robot.rnea_cw(q, dq, dq_r, ddq_r),
                       robot.A(q) @ ddq_r + robot.C(q, dq) @ dq_r + robot.Q(q), atol=1e-10)


def test_set_chi_roundtrip(robot):
    q, dq, ddq = _state(robot, 6)
    other = robot.with_param_error(0.2, seed=3)
    other.set_chi(robot.chi())
    assert np.allclose(other.inverse_dynamics(q, dq, ddq), robot.inverse_dynamics(q, dq, ddq), atol=1e-10)


def test_jacobian_by_finite_differences(robot):
    q, dq, _ = _state(robot, 7)
    eps = 1e-6
    J = robot.jacobian(q)
    T0 = robot.ee_pose(q)
    for i in range(robot.n):
        e = np.eye(robot.n)[i] * eps
        Tp, Tm = robot.ee_pose(q + e), robot.ee_pose(q - e)
        assert np.allclose((Tp[:3, 3] - Tm[:3, 3]) / (2 * eps), J[:3, i], atol=1e-7)
        w = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * eps)  # world-frame angular rate
        assert np.allclose(w, J[3:, i], atol=1e-6)
    assert np.allclose(T0[:3, :3] @ T0[:3, :3].T, np.eye(3), atol=1e-12)


def test_jdot_qdot_by_finite_differences(robot):
    q, dq, _ = _state(robot, 8)
    eps = 1e-6
    Jdot = (robot.jacobian(q + eps * dq) - robot.jacobian(q - eps * dq)) / (2 * eps)
    assert np.allclose(robot.jdot_qdot(q, dq), Jdot @ dq, atol=1e-6)


def test_kinetic_energy_matches_pinocchio_without_rotor():
    r = RobotModel.load("panda")
    q, dq, _ = _state(r, 9)
    assert math.isclose(r.kinetic_energy(q, dq), pin.computeKineticEnergy(r.model, r.data, q, dq), rel_tol=1e-12)


def test_planar2_closed_form():
    """Slotine & Li, example 9.1: H11 = a1 + 2 a3 c2 + 2 a4 s2, H12 = a2 + a3 c2 + a4 s2, H22 = a2;
    h = a3 s2 - a4 c2, C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]."""
    p = yaml.safe_load(open(SHARED_DATA / "planar2_slotine_li.yaml"))
    d = math.radians(p["delta_e_deg"])
    a1 = p["I1"] + p["m1"] * p["lc1"] ** 2 + p["Ie"] + p["me"] * p["lce"] ** 2 + p["me"] * p["l1"] ** 2
    a2 = p["Ie"] + p["me"] * p["lce"] ** 2
    a3 = p["me"] * p["l1"] * p["lce"] * math.cos(d)
    a4 = p["me"] * p["l1"] * p["lce"] * math.sin(d)
    assert np.allclose([a1, a2, a3, a4], [3.34, 0.97, 1.039, 0.6], atol=1e-3)
    r = RobotModel.load("planar2")
    for q2 in [0.0, 0.4, -1.3, 2.9]:
        q = np.array([0.3, q2])
        dq = np.array([0.7, -1.1])
        c2, s2 = math.cos(q2), math.sin(q2)
        H = np.array([[a1 + 2 * a3 * c2 + 2 * a4 * s2, a2 + a3 * c2 + a4 * s2], [a2 + a3 * c2 + a4 * s2, a2]])
        h = a3 * s2 - a4 * c2
        C = np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])
        assert np.allclose(r.A(q), H, atol=1e-12)
        assert np.allclose(r.C(q, dq), C, atol=1e-12)
        assert np.allclose(r.Q(q), 0.0)  # horizontal plane


def test_puma560_kinematics_and_gravity_match_dh_and_published_values():
    p = yaml.safe_load(open(SHARED_DATA / "puma560.yaml"))
    r = RobotModel.load("puma560")
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        T = np.eye(4)
        for i, (d, a, alpha) in enumerate(p["dh"]):
            T = T @ _dh_matrix(q[i], d, a, alpha)
        assert np.allclose(r.ee_pose(q), T, atol=1e-12)
    # Corke's Robotics Toolbox, p560.gravload(qz) = [0, 37.4837, 0.2489, 0, 0, 0] N m
    assert np.allclose(r.Q(np.zeros(6)), [0, 37.4837, 0.2489, 0, 0, 0], atol=1e-3)
    # rotor inertia reflected to the link side: Jm G^2 on the diagonal
    G = np.array(p["gear_ratio"], dtype=float)
    assert np.allclose(r.model.armature, np.array(p["motor_inertia"], dtype=float) * G ** 2)


def test_payload_gravity_is_point_mass_closed_form():
    r = RobotModel.load("panda")
    q, _, _ = _state(r, 10)
    m, com = 1.5, np.array([0.0, 0.0, 0.05])
    rp = r.with_payload(m, com)
    # the point mass at p = ee position + R com: Q gains J_p^T * m * 9.81 e_z
    T = r.ee_pose(q)
    J = r.jacobian(q)
    pos_arm = T[:3, :3] @ com
    Jp = J[:3] - np.cross(pos_arm, J[3:].T).T  # linear Jacobian of the payload point (LWA)
    expected = r.Q(q) + Jp.T @ np.array([0, 0, m * 9.81])
    assert np.allclose(rp.Q(q), expected, atol=1e-9)
    assert rp.payload["mass"] == m


def test_param_error_scales_rigid_body_dynamics():
    r = RobotModel.load("ur5")
    q, dq, ddq = _state(r, 11)
    e = r.with_param_error(0.1)
    assert np.allclose(e.inverse_dynamics(q, dq, ddq, friction=False),
                       1.1 * r.inverse_dynamics(q, dq, ddq, friction=False), atol=1e-10)
    e1, e2 = r.with_param_error(0.1, seed=4), r.with_param_error(0.1, seed=4)
    assert np.array_equal(e1.chi(), e2.chi())
    assert not np.allclose(e1.chi(), r.chi())


def test_friction_smooth_and_sign():
    r = RobotModel.load("puma560")
    dq = np.array([1.0, -1.0, 0.5, -0.5, 2.0, 0.0])
    f = r.friction(dq)
    assert np.allclose(f[:5], r.Fv[:5] * dq[:5] + r.Fc[:5] * np.sign(dq[:5]) + r.Foff[:5])
    assert f[5] == 0.0
    assert np.allclose(r.friction(dq, v_eps=1e-6)[:5], f[:5], atol=1e-9)


def test_any_urdf_path(tmp_path):
    """A robot from a URDF file: the same dynamics as the built-in model written from it."""
    from mocosim.controllers.robots import planar2_spec

    f = tmp_path / "arm.urdf"
    f.write_text(planar2_spec()["urdf"])
    r = RobotModel.load(str(f))
    ref = RobotModel.load("planar2")
    q, dq = np.array([0.3, -0.7]), np.array([1.0, 0.5])
    assert r.n == 2 and r.ee_frame == "tool"
    assert np.allclose(r.A(q), ref.A(q)) and np.allclose(r.C(q, dq), ref.C(q, dq))
    assert np.allclose(r.ee_pose(q), ref.ee_pose(q))


def test_a_models_digest_follows_its_dynamics_and_nothing_else():
    """RobotModel.digest: equal for a copy and for the same robot loaded again; different for a payload
    (which changes the pinocchio model and not the spec), a parameter error, friction, gravity, rotor
    inertia, the end-effector frame, an unaligned joint's axis."""
    import copy as _copy

    from mocosim.controllers.robots import robot_spec

    m = RobotModel.load("panda")
    d = m.digest()
    assert m.copy().digest() == d == RobotModel.load("panda").digest()
    other = [m.with_payload(0.1).digest(), m.with_param_error(0.2).digest()]
    f = m.copy()
    f.Fv = f.Fv + 1e-9
    g = m.copy()
    g.model.gravity.linear = np.array([0.0, 0.0, -9.8])
    a = m.copy()
    a.model.armature = a.model.armature + 1e-6
    spec = _copy.deepcopy(robot_spec("panda"))
    spec["ee_frame"] = m.model.frames[m.ee_id - 1].name
    other += [f.digest(), g.digest(), a.digest(), RobotModel(spec).digest()]
    urdf = """<robot name="u"><link name="base"/><link name="a"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 AX 0.8"/>
      <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""
    u = [RobotModel({"urdf": urdf.replace("AX", ax)}).digest() for ax in ("0.6", "0.5")]
    assert len({d, *other}) == len(other) + 1 and u[0] != u[1]
