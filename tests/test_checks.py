"""Every check on synthetic signals built to pass and built to fail."""
import numpy as np
import pytest

from mocosim.pipeline.validation import checks as C

t = np.linspace(0.0, 2.0, 2001)


def test_lyapunov_nonincreasing():
    V = np.exp(-t)
    assert C.lyapunov_nonincreasing(t, V, 0.0).passed
    bumped = V.copy()
    bumped[1000:] += 0.01
    r = C.lyapunov_nonincreasing(t, bumped, 1e-6)
    assert not r.passed and r.t_worst == pytest.approx(1.0) and r.values["worst_increase"] == pytest.approx(0.01, rel=0.1)
    assert r.values["fraction_violating"] == pytest.approx(1 / 2000)
    assert C.lyapunov_nonincreasing(t, bumped, 0.02).passed  # within tolerance


def test_vdot_bound():
    V = np.exp(-3 * t)
    assert C.vdot_bound(t, V, -3 * V, 1e-6).passed
    assert not C.vdot_bound(t, V, -2 * V, 1e-6).passed  # the wrong closed form


def test_converges():
    e = np.exp(-5 * t)[:, None] * np.array([1.0, -0.5])
    assert C.converges(t, e, 1e-3, 1.5).passed
    r = C.converges(t, e, 1e-3, 0.5)
    assert not r.passed and r.t_worst == pytest.approx(0.5)
    assert C.converges(t, e, 1e-3, 5.0).passed is None  # ends before t_settle: skipped


def test_exponential_rate():
    e = np.exp(-4 * t)
    r = C.exponential_rate(t, e, 3.5)
    assert r.passed and r.values["rate"] == pytest.approx(4.0, rel=1e-3)
    assert not C.exponential_rate(t, e, 5.0).passed
    assert not C.exponential_rate(t, np.ones_like(t) * 0.1, 0.1).passed  # no decay at all


def test_error_dynamics_solution_is_exact():
    Kp, Kd = np.array([400.0, 100.0, 25.0]), np.array([40.0, 5.0, 20.0])  # critical, under, over damped
    e0, de0 = np.array([0.1, -0.2, 0.3]), np.array([0.0, 1.0, -2.0])
    sol = C.error_dynamics_solution(t, e0, de0, Kp, Kd)
    w = 20.0
    assert np.allclose(sol[:, 0], (0.1 + (0 + w * 0.1) * t) * np.exp(-w * t), atol=1e-12)
    wd = np.sqrt(100 - 6.25)
    assert np.allclose(sol[:, 1], np.exp(-2.5 * t) * (-0.2 * np.cos(wd * t) + (1.0 + 2.5 * -0.2) / wd * np.sin(wd * t)),
                       atol=1e-12)
    # residual of the ODE by finite differences
    h = t[1] - t[0]
    dd = (sol[2:] - 2 * sol[1:-1] + sol[:-2]) / h ** 2
    d = (sol[2:] - sol[:-2]) / (2 * h)
    assert np.abs(dd + Kd * d + Kp * sol[1:-1]).max() < 1e-2 * np.abs(dd).max()


def test_error_dynamics_check():
    Kp, Kd = np.array([100.0]), np.array([20.0])
    e = C.error_dynamics_solution(t, [0.1], [0.0], Kp, Kd)
    de = np.gradient(e[:, 0], t)[:, None]
    de[0] = 0.0
    assert C.error_dynamics(t, e, de, Kp, Kd, 1e-6).passed
    assert not C.error_dynamics(t, e + 0.01 * np.sin(3 * t)[:, None], de, Kp, Kd, 1e-3).passed


def test_energy_balance_and_passivity():
    H = 10 + np.cumsum(np.r_[0.0, np.full(2000, 0.001)])  # 1 mJ in per step, no losses
    assert C.energy_balance(t, H, np.full(2000, 0.001), np.zeros(2000), 1e-9).passed
    assert not C.energy_balance(t, H, np.full(2000, 0.0011), np.zeros(2000), 1e-3).passed



def test_block_passivity_inequality_at_its_edge():
    """[14.64] on a block whose input . output has a closed-form integral: y = -sin t, out =
    cos t gives integral -sin^2(t)/2, min -1/2 at t = pi/2: passive for beta >= 1/2 only."""
    tt = np.linspace(0.0, 2.0, 20001)
    y, out = -np.sin(tt)[:, None], np.cos(tt)[:, None]
    assert C.passivity(tt, y, out, 0.5 + 1e-6, 0.0).passed
    r = C.passivity(tt, y, out, 0.5 - 1e-3, 0.0)
    assert r.passed is False and r.t_worst == pytest.approx(np.pi / 2, abs=1e-3)
    assert r.values["min_integral"] == pytest.approx(-0.5, abs=1e-8)
    assert r.t_first == pytest.approx(np.arcsin(np.sqrt(1 - 2e-3)), abs=1e-3)  # where -sin^2/2 < -(0.5 - 1e-3)
    assert C.passivity(tt, y, out, 0.5 - 1e-3, 2e-3).passed       # the tolerance counts, with its sign
    assert C.passivity(tt, y, -out, 0.0, 0.0).passed              # the reverse block only stores energy


def test_bounded_overshoot():
    tau = np.sin(t)[:, None] * np.array([5.0, 50.0])
    assert C.bounded(t, {"tau": (tau, 60.0)}).passed
    assert not C.bounded(t, {"tau": (tau, 40.0)}).passed
    nan = tau.copy()
    nan[7, 0] = np.nan
    assert not C.bounded(t, {"tau": (nan, 1e9)}).passed
    q = (1 - np.exp(-5 * t))[:, None] * np.array([1.0, -2.0])
    assert C.no_overshoot(t, q, [0, 0], [1, -2], 0.01).passed
    q_over = q * (1 + 0.05 * np.sin(np.pi * t / 2))[:, None]
    assert not C.no_overshoot(t, q_over, [0, 0], [1, -2], 0.01).passed


def test_vdot_bound_leaves_out_the_steps_it_is_told_not_to_judge():
    """judged=False on a step (a foreign log's gap): its residual neither fails the step nor counts
    toward the budget; judged everywhere, the same step fails."""
    t = np.arange(6) * 1e-3
    V = np.array([1.0, 0.9, 0.8, 1.5, 1.4, 1.3])  # the step into t = 3 ms rises by 0.7
    Vdot = np.full(6, -100.0)                    # dV = -0.1 per step elsewhere: the identity holds
    mask = np.array([True, True, False, True, True])
    assert C.vdot_bound(t, V, Vdot, 1e-9, budget=1e-6, judged=mask).passed is True
    assert C.vdot_bound(t, V, Vdot, 1e-9, budget=1e-6).passed is False
