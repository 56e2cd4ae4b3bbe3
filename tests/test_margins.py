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


@pytest.mark.parametrize("theta", [1.4, 3.0])
def test_expm_is_exact_to_a_few_ulps_where_one_or_two_squarings_scale_it(theta):
    """Scaled to a norm <= 0.5 the series' truncation is below 1e-17: what is left of exp is rounding,
    within 4 ulps of the rotation (a scaling to a norm of 1.5 or 2, or none at 1.4, truncates at 1e-14)."""
    R = M.expm(np.array([[0.0, theta], [-theta, 0.0]]))
    want = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])
    np.testing.assert_allclose(R, want, rtol=0, atol=4 * np.finfo(float).eps * theta)


def test_expm_squared_from_half_the_matrix_is_expm_to_rounding():
    """exp(A) = exp(A / 2)^2: for matrices of norm <= 0.5 (no scaling) and up to 300 (scaled), one squaring
    more than the scaling asks for moves the result by rounding only, within 4e-15 of its largest entry."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 8))
        A = rng.normal(size=(n, n))
        A *= rng.choice([rng.uniform(0.01, 0.5), rng.uniform(0.5, 300.0)]) / np.abs(A).sum(axis=1).max()
        E = M.expm(A)
        half = M.expm(A / 2)
        assert np.abs(half @ half - E).max() <= 4e-15 * np.abs(E).max()


def test_a_loop_unstable_without_delay_has_no_margin():
    """Gains the period cannot hold (the sampled double integrator at h = 0.1 s, Kp h^2 = 4): unstable
    at zero delay, margin 0 (at h = 0.04 s the same gains hold up to about 17 ms)."""
    Z = np.zeros((1, 1))
    assert M.linearised_delay_margin([400.0], [40.0], Z, Z, 0.1) == 0.0
    assert 0.016 < M.linearised_delay_margin([400.0], [40.0], Z, Z, 0.04) < 0.018


def test_a_delay_a_tenth_of_a_nanosecond_past_a_period_is_a_fractional_one():
    """Only a remainder below 1e-12 h is rounding: 0.1 ns past a whole period splits the step, which
    moves the map by about f (the velocity's share of the older command), 1e-16 s does not move it."""
    h, Kp, Kd = 1e-3, 400.0, 40.0
    whole = M.sampled_loop_matrix(Kp, Kd, h, h)
    moved = np.abs(M.sampled_loop_matrix(Kp, Kd, h, h + 1e-10) - whole).max()
    assert 0.5e-10 < moved < 2e-10
    assert np.array_equal(M.sampled_loop_matrix(Kp, Kd, h, h + 1e-16), whole)


def _simulated(Kp, Kd, Mm, Dm, h, delay, x0, queue, periods, sub=400):
    """The linearised robot d'' = -M d - D d' + u(t) run by itself (a second implementation of
    linearised_loop_matrix): RK4 over `sub` steps per piece of each period, u the newest command
    arrived (sent at t_j = j h from u_j = (M - Kp) d_j + (D - Kd) d'_j, arriving at t_j + delay);
    `queue`: the commands sent before t_0, newest first."""
    n = len(Kp)
    F = np.block([[np.zeros((n, n)), np.eye(n)], [-Mm, -Dm]])
    K = np.hstack([Mm - np.diag(Kp), Dm - np.diag(Kd)])
    sent = {-(j + 1): np.asarray(u, float) for j, u in enumerate(queue)}
    x, out = np.asarray(x0, float), []

    def rk4(x, u, tau):
        dt = tau / sub
        for _ in range(sub):
            f = lambda y: F @ y + np.concatenate([np.zeros(n), u])  # noqa: E731
            k1 = f(x)
            k2 = f(x + 0.5 * dt * k1)
            k3 = f(x + 0.5 * dt * k2)
            k4 = f(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    for k in range(periods):
        sent[k] = K @ x
        # the pieces of [t_k, t_k+1] between arrivals: a command sent at t_j arrives at j h + delay
        cuts = sorted({0.0, h} | {j * h + delay - k * h for j in sent if 0.0 < j * h + delay - k * h < h})
        for a, b in zip(cuts[:-1], cuts[1:]):
            newest = max(j for j in sent if j * h + delay <= k * h + a + 1e-15)
            x = rk4(x, sent[newest], b - a)
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("delay_periods", [0.0, 0.3, 1.0, 2.5])
def test_the_linearised_loop_map_is_the_delayed_linear_robot_period_by_period(delay_periods):
    """Two joints coupled by a non-diagonal gravity stiffness M and friction D, the torque computed from
    the state at t_k and arriving delay_periods later: T^k of the augmented state is the simulated
    robot to 1e-9 over 30 periods, commands in flight at t_0 included."""
    Kp, Kd, h = np.array([400.0, 225.0]), np.array([40.0, 30.0]), 1e-3
    Mm, Dm = np.array([[30.0, -8.0], [5.0, 12.0]]), np.array([[0.4, 0.1], [0.0, 0.7]])
    delay = delay_periods * h
    T = M.linearised_loop_matrix(Kp, Kd, Mm, Dm, h, delay)
    d = int(math.floor(delay / h + 1e-12))
    x0 = np.array([0.05, -0.03, 0.2, 0.1])
    queue = [np.array([1.5, -0.5]) * (j + 1) for j in range(d + 1)]
    assert T.shape == (4 + 2 * (d + 1),) * 2
    z = np.concatenate([x0, *queue])
    got = _simulated(Kp, Kd, Mm, Dm, h, delay, x0, queue, 30)
    for k in range(30):
        z = T @ z
        np.testing.assert_allclose(z[:4], got[k], rtol=0, atol=1e-9)
    if delay_periods == int(delay_periods):  # 0.5 ns past whole periods is a split step (below 1e-12 h: none)
        near = M.linearised_loop_matrix(Kp, Kd, Mm, Dm, h, delay + 5e-10)
        assert 0 < np.abs(near - T).max() < 1e-6
        assert np.array_equal(M.linearised_loop_matrix(Kp, Kd, Mm, Dm, h, delay + 1e-16), T)


def test_the_linearised_margin_searches_up_to_one_second_by_default():
    """Slow gains, a long period: the continuous loop's margin (its phase margin over its crossover, in
    closed form) less the hold's h/2 is 1.31 s. The search stops at 1 s unless asked further: inf
    (stable as far as it looked), then the margin itself within 0.1 % of the closed form."""
    h, kp, kd = 0.05, 0.3, 0.8
    Z = np.zeros((1, 1))
    wc = math.sqrt((kd ** 2 + math.sqrt(kd ** 4 + 4 * kp ** 2)) / 2)
    closed = math.atan2(kd * wc, kp) / wc - h / 2
    assert 1.2 < closed < 1.4
    assert M.linearised_delay_margin([kp], [kd], Z, Z, h) == math.inf
    assert M.linearised_delay_margin([kp], [kd], Z, Z, h, upto=2.0) == pytest.approx(closed, rel=1e-3)
    # at the search's edge (scanned in steps of h/8, 6.25 ms): a margin 0.1 s past `upto` is not looked for,
    # one 10 ms inside it is found
    assert M.linearised_delay_margin([kp], [kd], Z, Z, h, upto=closed - 0.1) == math.inf
    assert M.linearised_delay_margin([kp], [kd], Z, Z, h, upto=closed + 0.01) == pytest.approx(closed, rel=1e-3)


def test_the_linearised_margin_is_the_double_integrators_without_gravity_and_moves_with_it():
    """M = D = 0: the sampled double integrator's margin per joint (the smallest of the joints'). A
    gravity stiffness compensated from the delayed state moves it: down when it destabilises (the
    link above its pivot, M < 0), up when it restores; and 0.2 ms either side of the moved margin
    (inside the double integrator's) the simulated robot decays, then grows."""
    h = 1e-3
    Kp, Kd = np.array([64.0, 400.0]), np.array([11.2, 40.0])
    Z = np.zeros((2, 2))
    L0 = M.linearised_delay_margin(Kp, Kd, Z, Z, h)
    assert L0 == pytest.approx(min(M.sampled_delay_margin(k, d, h) for k, d in zip(Kp, Kd)), abs=2e-6)
    Mm = np.diag([0.0, -150.0])
    L = M.linearised_delay_margin(Kp, Kd, Mm, Z, h)
    assert L < L0 - 4e-4 and M.linearised_delay_margin(Kp, Kd, -Mm, Z, h) > L0 + 1e-4

    def growth(delay):  # from a moving state, the commands of the state before it in flight
        dd = int(math.floor(delay / h + 1e-12))
        x0 = np.array([0.02, 0.01, -0.1, 0.05])
        K = np.hstack([Mm - np.diag(Kp), Z - np.diag(Kd)])
        x = _simulated(Kp, Kd, Mm, Z, h, delay, x0, [K @ x0] * (dd + 1), 3000, sub=8)
        return np.abs(x[-500:, 1]).max() / np.abs(x[500:1000, 1]).max()

    assert growth(L - 2e-4) < 0.8 and growth(L + 2e-4) > 1.25 and L + 2e-4 < L0


def test_a_loop_the_period_alone_destabilises_has_no_margin():
    """Kd h = 3: the sampled loop is unstable at zero delay (its spectral radius from the second
    implementation above 1), so neither margin is a delay: 0."""
    kp, kd, h = 4e6, 3e3, 1e-3
    assert radius(kp, kd, h, 0.0) > 1.0
    Z = np.zeros((1, 1))
    assert M.linearised_delay_margin([kp], [kd], Z, Z, h) == 0.0 == M.sampled_delay_margin(kp, kd, h)
