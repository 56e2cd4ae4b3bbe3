"""The delay margins against independent evidence: the closed-form phase-margin estimate, the
exact spectral radius of the sampled loop, and the two sampled-loop implementations."""
import math

import numpy as np
import pytest

from mocosim.pipeline.validation import margins as M


def radius(kp, kd, h, delay):
    return float(np.max(np.abs(np.linalg.eigvals(M.sampled_loop_matrix(kp, kd, h, delay)))))


def test_the_continuous_estimate_in_closed_form():
    kp, kd = 400.0, 40.0
    wc = math.sqrt((kd ** 2 + math.sqrt(kd ** 4 + 4 * kp ** 2)) / 2)
    assert abs(wc ** 4 - (kp ** 2 + kd ** 2 * wc ** 2)) < 1e-6 * wc ** 4   # |Kp + j Kd w_c| = w_c^2
    assert M.delay_margin(kp, kd) == pytest.approx(math.atan2(kd * wc, kp) / wc, rel=1e-15)  # no hold: h = 0
    assert M.delay_margin(kp, kd, 2e-3) == pytest.approx(M.delay_margin(kp, kd) - 1e-3, rel=1e-15)
    assert M.delay_margin_omega(20.0, 0.5, 1e-3) == M.delay_margin(400.0, 20.0, 1e-3)  # Kd = 2 xi omega


@pytest.mark.parametrize("kp, kd, h", [(400.0, 40.0, 1e-3), (2500.0, 70.0, 1e-3), (225.0, 45.0, 2e-3)])
def test_the_sampled_margin_is_where_the_spectral_radius_crosses_one(kp, kd, h):
    L = M.sampled_delay_margin(kp, kd, h)
    assert radius(kp, kd, h, L - 2e-6) < 1.0 < radius(kp, kd, h, L + 2e-6)
    assert all(radius(kp, kd, h, x) < 1.0 for x in np.linspace(0.0, L - 1e-5, 40))  # stable all the way below
    fine = M.sampled_delay_margin(kp, kd, h, resolution=1e-9)
    assert abs(fine - L) <= 1e-6  # the default resolution: 1 us


def test_unstable_without_delay_and_the_two_sampled_loops_agree_on_integer_delays():
    assert M.sampled_delay_margin(1e8, 10.0, 1e-3) == 0.0  # gains far too high for the period
    for d in (0, 1, 3):
        for kd in (20.0, 60.0):
            # the critical Kp of each implementation, by bisection: the same to 1e-6 relative
            def crit(stable):
                lo, hi = 1.0, 1e7
                while hi / lo > 1 + 1e-9:
                    mid = math.sqrt(lo * hi)
                    lo, hi = (mid, hi) if stable(mid) else (lo, mid)
                return lo
            a = crit(lambda kp: M.sampled_stable(kp, kd, 1e-3, d))
            b = crit(lambda kp: radius(kp, kd, 1e-3, d * 1e-3) < 1.0)
            assert a == pytest.approx(b, rel=1e-6), (d, kd)


def test_a_fractional_delay_splits_the_step():
    """Half a period of delay: over [t_k, t_k + h/2] the previous command acts, then the new
    one: x_{k+1} = x + h v + (h^2/8 + h^2/4) u_{k-1} + h^2/8 u_k (the first command's velocity
    gain still moves x over the second half), v_{k+1} = v + h/2 u_{k-1} + h/2 u_k."""
    h = 1e-3
    Mx = M.sampled_loop_matrix(100.0, 20.0, h, h / 2)
    assert Mx.shape == (3, 3)
    u_k = np.array([-100.0, -20.0, 0.0])
    assert np.allclose(Mx[0], [1, h, 0] + h * h / 8 * u_k + np.array([0, 0, 3 * h * h / 8]), atol=1e-15)
    assert np.allclose(Mx[1], [0, 1, 0] + h / 2 * u_k + np.array([0, 0, h / 2]), atol=1e-15)
    assert np.allclose(Mx[2], u_k, atol=0)


@pytest.mark.parametrize("periods", [1.5, 2.25, 3.0])
def test_a_delay_longer_than_a_period_against_the_piecewise_exact_loop(periods):
    """A delay of more than one period, fractional or whole: the one-period map iterated from a state
    with commands in flight gives, step after step, the double integrator integrated exactly piece
    by piece here (each command acting from its arrival t_j + delay until the next one's)."""
    kp, kd, h = 400.0, 40.0, 1e-3
    delay = periods * h
    Mx = M.sampled_loop_matrix(kp, kd, h, delay)
    d = int(math.floor(periods + 1e-12))
    assert Mx.shape == (3 + d, 3 + d)
    x, v = 0.01, -0.2
    sent = {-j: 0.0 for j in range(1, d + 2)}  # the commands in flight at t_0: none yet (zeros)
    state = np.array([x, v] + [sent[-j] for j in range(1, d + 2)])
    for k in range(60):
        sent[k] = -kp * x - kd * v
        t0, t1 = k * h, (k + 1) * h
        # the command acting at t: the newest sent by t - delay; its switch inside the step at t_j + delay
        cuts = sorted({t0, t1} | {j * h + delay for j in sent if t0 < j * h + delay < t1})
        for a, b in zip(cuts, cuts[1:]):
            u = sent[max(j for j in sent if j * h + delay <= a + 1e-15)]
            x, v = x + (b - a) * v + 0.5 * (b - a) ** 2 * u, v + (b - a) * u
        state = Mx @ state
        assert state[:2] == pytest.approx([x, v], rel=1e-9, abs=1e-15), k


def test_the_margin_of_omega_and_xi_defaults_to_critical_damping_without_a_hold():
    """delay_margin_omega(omega): xi = 1 and no period: the crossing at w_c = omega sqrt(2 + sqrt 5),
    atan(2 sqrt(2 + sqrt 5)) / w_c, about 0.6474 / omega."""
    r = math.sqrt(2 + math.sqrt(5))
    assert M.delay_margin_omega(20.0) == M.delay_margin(400.0, 40.0, 0.0)
    assert M.delay_margin_omega(20.0) == pytest.approx(math.atan(2 * r) / (20.0 * r), rel=1e-12)


@pytest.mark.parametrize("theta", [0.3, 50.0, 700.0])
def test_expm_of_a_rotation_generator_is_the_rotation_at_any_norm(theta):
    """exp([[0, th], [-th, 0]]) = [[cos, sin], [-sin, cos]] (th): the scaling keeps it exact at large norms."""
    R = M.expm(np.array([[0.0, theta], [-theta, 0.0]]))
    want = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])
    np.testing.assert_allclose(R, want, rtol=0, atol=1e-12 * max(1.0, theta))


def test_a_delay_a_tenth_of_a_nanosecond_past_a_period_is_a_fractional_one():
    """Only a remainder below 1e-12 h is rounding: 0.1 ns past a whole period splits the step, which
    moves the map by about f (the velocity's share of the older command), 1e-16 s does not move it."""
    h, Kp, Kd = 1e-3, 400.0, 40.0
    whole = M.sampled_loop_matrix(Kp, Kd, h, h)
    moved = np.abs(M.sampled_loop_matrix(Kp, Kd, h, h + 1e-10) - whole).max()
    assert 0.5e-10 < moved < 2e-10
    assert np.array_equal(M.sampled_loop_matrix(Kp, Kd, h, h + 1e-16), whole)
