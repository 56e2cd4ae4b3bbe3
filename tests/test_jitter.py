"""Mean-square stability of the sampled loop under random delays below a period and lost samples
(pipeline/validation/jitter.py) against independent evidence: a delay that never varies (the
operator's radius is the square of the one-period map's), the second moment after k periods
summed over every sequence of modes by hand, and the lost sample's map written from the double
integrator."""
import itertools

import numpy as np
import pytest

from mocosim.pipeline.validation import jitter as J
from mocosim.pipeline.validation import margins as M

H = 1e-3


def _radius(A):
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@pytest.mark.parametrize("omega, xi", [(20.0, 1.0), (200.0, 0.7), (800.0, 0.3)])
@pytest.mark.parametrize("tau", [0.0, 0.3e-3, 0.8e-3])
def test_a_delay_that_never_varies_gives_the_square_of_the_loops_radius(omega, xi, tau):
    Kp, Kd = omega * omega, 2 * xi * omega
    rho = J.mean_square_radius(Kp, Kd, H, [tau], [1.0])
    assert rho == pytest.approx(_radius(M.sampled_loop_matrix(Kp, Kd, H, tau)) ** 2, rel=1e-9)


def test_the_lost_samples_map_is_the_held_command_over_the_period():
    """e'' = u with u the held command: e + h e' + h^2/2 u, e' + h u, u kept; every sample lost is the
    open loop (radius 1: the double integrator's)."""
    e, de, u = 0.3, -1.2, 4.0
    np.testing.assert_allclose(J.lost_matrix(H) @ [e, de, u], [e + H * de + 0.5 * H * H * u, de + H * u, u], rtol=1e-15)
    assert J.mean_square_radius(400.0, 40.0, H, [0.0], [1.0], loss=1.0) == pytest.approx(1.0, abs=1e-6)


def test_the_second_moment_after_k_periods_summed_over_every_sequence_of_modes():
    """Two delays and a loss probability: E[s_k s_k^T] over the 3^6 sequences of 6 periods, each
    weighted by its probability, equals the operator applied 6 times to s_0 s_0^T (to 1e-12)."""
    Kp, Kd, loss = 800.0 ** 2, 2 * 0.3 * 800.0, 0.2
    taus, probs = [0.1e-3, 0.7e-3], [0.4, 0.6]
    modes = [(M.sampled_loop_matrix(Kp, Kd, H, t), (1 - loss) * p) for t, p in zip(taus, probs)]
    modes.append((J.lost_matrix(H), loss))
    s0 = np.array([0.01, -0.3, 2.0])
    S = np.zeros((3, 3))
    for seq in itertools.product(modes, repeat=6):
        s, w = s0, 1.0
        for A, p in seq:
            s, w = A @ s, w * p
        S += w * np.outer(s, s)
    Lam = J.second_moment_operator(Kp, Kd, H, taus, probs, loss)
    v = np.outer(s0, s0).reshape(-1)
    for _ in range(6):
        v = Lam @ v
    np.testing.assert_allclose(v.reshape(3, 3), S, rtol=1e-12, atol=1e-15 * np.abs(S).max())


def test_the_jitter_margin_is_the_boundary_of_the_radius_on_its_grid():
    """omega = 800 1/s, xi = 0.3 at h = 1 ms: mean-square stable for delays uniform over [0, J] with J
    the margin, not one grid step further; a loss probability of 0.3 breaks it at zero jitter."""
    Kp, Kd, res = 800.0 ** 2, 2 * 0.3 * 800.0, 1e-5
    j = J.mean_square_jitter_margin(Kp, Kd, H, 0.0, res)
    assert j == pytest.approx(0.33e-3, abs=0.5 * res)  # (the figure docs/checks.md quotes)
    assert J.mean_square_radius(Kp, Kd, H, *J.uniform_delays(0.0, j, res)) < 1.0
    assert J.mean_square_radius(Kp, Kd, H, *J.uniform_delays(0.0, j + res, res)) >= 1.0
    assert J.mean_square_radius(Kp, Kd, H, [0.0], [1.0], loss=0.3) > 1.0
    assert J.mean_square_jitter_margin(Kp, Kd, H, 0.0, res, loss=0.3) == 0.0
    taus, probs = J.uniform_delays(0.2e-3, 0.5e-3, 1e-4)
    np.testing.assert_allclose(taus, [0.2e-3, 0.3e-3, 0.4e-3, 0.5e-3], rtol=1e-12)
    np.testing.assert_allclose(probs, 0.25, rtol=1e-15)


@pytest.mark.parametrize("delays, probs, loss", [([1e-3], [1.0], 0.0), ([-1e-4], [1.0], 0.0), ([0.0], [0.5], 0.0),
                                                 ([0.0], [1.0], 1.5)])
def test_what_the_model_does_not_cover_is_refused(delays, probs, loss):
    with pytest.raises(ValueError):
        J.second_moment_operator(400.0, 40.0, H, delays, probs, loss)


def test_the_almost_sure_exponent_of_one_map_is_its_spectral_radius():
    """With one delay (low = high) the random product is A^N: its top Lyapunov exponent is log rho(A),
    the estimate over N periods within C / N (the start's and the complex pair's share of log |A^N s|:
    C about 13 here)."""
    from mocosim.pipeline.validation.margins import sampled_loop_matrix

    Kp, Kd, h = 800.0 ** 2, 2 * 0.3 * 800.0, 1e-3
    for tau in (0.0, 0.2e-3, 0.6e-3):
        rho = max(abs(np.linalg.eigvals(sampled_loop_matrix(Kp, Kd, h, tau))))
        assert J.almost_sure_exponent(Kp, Kd, h, tau, tau, 1e-5, steps=40_000) == pytest.approx(np.log(rho), abs=20 / 40_000)
    lost = J.almost_sure_exponent(Kp, Kd, h, 0.0, 0.0, 1e-5, loss=1.0, steps=2_000)
    assert lost == 0.0  # every sample lost: no feedback, the held command (0) keeps e where it starts


@pytest.mark.parametrize("omega, xi, h", [(800.0, 0.3, 1e-3), (1000.0, 0.7, 1e-3)])
def test_almost_sure_stability_is_implied_by_mean_square_and_its_margin_is_where_the_exponent_crosses_0(omega, xi, h):
    """lambda <= log rho(Lambda) / 2 (Jensen), so the almost-sure margin is never below the mean-square
    one; at the margin found the exponent is below 0, one grid step beyond it is not."""
    Kp, Kd, res = omega ** 2, 2 * xi * omega, h / 1000
    for j in (0.2e-3, 0.4e-3, 0.6e-3):
        lam = J.almost_sure_exponent(Kp, Kd, h, 0.0, j, res)
        rho = J.mean_square_radius(Kp, Kd, h, *J.uniform_delays(0.0, j, res))
        assert lam <= 0.5 * np.log(rho) + 1e-3
    ms, a_s = J.mean_square_jitter_margin(Kp, Kd, h, 0.0, res), J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, res)
    assert ms <= a_s < h
    assert J.almost_sure_exponent(Kp, Kd, h, 0.0, a_s, res) < 0 <= J.almost_sure_exponent(Kp, Kd, h, 0.0, a_s + res, res)


def test_the_worst_case_bounds_bracket_the_growth_of_every_delay_sequence():
    """worst_case_rate (a common Lyapunov function: an upper bound of the joint spectral radius) is
    never below worst_switching (the fastest periodic sequence found: a lower bound), is rho(A) for one
    delay, and the worst-case margin's interval keeps every product of its delays contracting."""
    Kp, Kd, h = 1000.0 ** 2, 1400.0, 1e-3
    A = M.sampled_loop_matrix(Kp, Kd, h, 0.1e-3)
    assert J.worst_case_rate(Kp, Kd, h, 0.1e-3, 0.1e-3) == pytest.approx(max(abs(np.linalg.eigvals(A))), rel=1e-9)
    for lo, hi in ((0.0, 0.1e-3), (0.0, 0.2e-3), (0.05e-3, 0.3e-3)):
        assert J.worst_case_rate(Kp, Kd, h, lo, hi) >= J.worst_switching(Kp, Kd, h, lo, hi)[0] - 1e-9
    wc = J.worst_case_jitter_margin(Kp, Kd, h, 0.0, h / 1000)
    assert 0.1e-3 < wc < M.sampled_delay_margin(Kp, Kd, h)
    rng = np.random.default_rng(1)
    for _ in range(200):  # random products of 12 delays within [0, wc]: the R-norm contracts
        P = np.eye(3)
        for tau in rng.uniform(0.0, wc, 12):
            P = M.sampled_loop_matrix(Kp, Kd, h, float(tau)) @ P
        R = J._real_eigenbasis(M.sampled_loop_matrix(Kp, Kd, h, 0.5 * wc))
        assert np.linalg.norm(R @ P @ np.linalg.inv(R), 2) < 1.0


def test_delays_switching_within_a_range_of_stable_constant_delays_can_destabilise():
    """omega = 1000, xi = 0.7, h = 1 ms: every constant delay of [0, 0.297 ms] is stable (below the
    0.3003 ms margin), yet alternating 0 and 0.297 ms grows by 1.046 per period."""
    Kp, Kd, h = 1000.0 ** 2, 1400.0, 1e-3
    assert M.sampled_delay_margin(Kp, Kd, h) > 0.297e-3
    assert all(max(abs(np.linalg.eigvals(M.sampled_loop_matrix(Kp, Kd, h, t)))) < 1 for t in np.linspace(0, 0.297e-3, 50))
    rate, seq = J.worst_switching(Kp, Kd, h, 0.0, 0.297e-3)
    assert rate > 1.04 and len(seq) == 2 and seq == (0.0, 0.297e-3)
    pair = M.sampled_loop_matrix(Kp, Kd, h, 0.297e-3) @ M.sampled_loop_matrix(Kp, Kd, h, 0.0)
    assert max(abs(np.linalg.eigvals(pair))) ** 0.5 == pytest.approx(rate, rel=1e-12)


def test_the_margins_at_the_ends_of_their_range():
    """A loop stable for every delay below a period has both margins at the top of the grid (its last
    point below a period: h minus one step); a loop unstable without delay has none; with losses the
    almost-sure margin still lies beyond the mean-square one and the exponent changes sign there."""
    h, res = 1e-3, 1e-5
    slow = (20.0 ** 2, 2 * 20.0)  # omega = 20 1/s: a delay below a period keeps it stable either way
    top = h - res
    assert J.mean_square_jitter_margin(*slow, h, 0.0, res) == pytest.approx(top, abs=1e-15)
    assert J.almost_sure_jitter_margin(*slow, h, 0.0, res, steps=5_000) == pytest.approx(top, abs=1e-15)
    wild = (3000.0 ** 2, 2 * 0.05 * 3000.0)  # unstable without any delay
    assert max(abs(np.linalg.eigvals(M.sampled_loop_matrix(*wild, h, 0.0)))) > 1
    assert J.mean_square_jitter_margin(*wild, h, 0.0, res) == 0.0
    assert J.almost_sure_jitter_margin(*wild, h, 0.0, res, steps=5_000) == 0.0
    Kp, Kd = 800.0 ** 2, 480.0
    ms = J.mean_square_jitter_margin(Kp, Kd, h, 0.0, res, 0.1)
    a_s = J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, res, 0.1)
    assert 0 < ms < J.mean_square_jitter_margin(Kp, Kd, h, 0.0, res) and ms <= a_s
    assert J.almost_sure_exponent(Kp, Kd, h, 0.0, a_s, res, 0.1) < 0 <= J.almost_sure_exponent(Kp, Kd, h, 0.0,
                                                                                              a_s + res, res, 0.1)
    assert J.almost_sure_exponent(Kp, Kd, h, 0.0, a_s, res, 0.1, seed=1) != J.almost_sure_exponent(Kp, Kd, h, 0.0, a_s,
                                                                                                    res, 0.1)


def test_the_second_moment_operator_refuses_what_is_not_its_model_in_words():
    Kp, Kd, h = 400.0, 40.0, 1e-3
    with pytest.raises(ValueError, match=r"^delays must lie in \[0, h\): a delay of a period or more is not this "
                                         r"model's$"):
        J.second_moment_operator(Kp, Kd, h, [0.0, h], [0.5, 0.5])
    J.second_moment_operator(Kp, Kd, h, [0.0, 0.999e-3], [0.5, 0.5])  # just below a period
    with pytest.raises(ValueError, match=r"^expected probabilities >= 0 summing to 1 and a loss probability in "
                                         r"\[0, 1\]$"):
        J.second_moment_operator(Kp, Kd, h, [0.0, 1e-4], [1.5, -0.5])
    J.second_moment_operator(Kp, Kd, h, [0.0, 1e-4], [1.0, 0.0])  # a delay that never happens
    with pytest.raises(ValueError, match=r"^expected 0 <= low <= high, got \[0.002, 0.001\]$"):
        J.uniform_delays(2e-3, 1e-3, 1e-4)
    rate, seq = J.worst_switching(Kp, Kd, h, 2e-4, 2e-4, points=1)
    assert seq == (2e-4,) and rate == pytest.approx(max(abs(np.linalg.eigvals(M.sampled_loop_matrix(Kp, Kd, h, 2e-4)))),
                                                     rel=1e-12)


def _stable_prefix(stable, top):
    """By a scan: the grid steps 0..top where `stable` holds, which must be a prefix (the margins'
    premise), and its last step (0 when not even step 0 is stable)."""
    flags = [stable(k) for k in range(top + 1)]
    n = flags.index(False) if False in flags else len(flags)
    assert not any(flags[n:]), f"not a prefix: {flags}"
    return max(n - 1, 0)


# (omega, xi) at h = 1 ms on a grid of 0.1 ms: the margin at every place of the grid's 10 steps
_PLACES = [(1200.0, 0.3), (1000.0, 0.3), (800.0, 0.3), (700.0, 0.3), (700.0, 0.7), (500.0, 0.7), (800.0, 0.7),
           (300.0, 0.3), (100.0, 0.7)]


@pytest.mark.parametrize("omega, xi", _PLACES)
def test_each_margin_is_the_end_of_the_stable_prefix_of_a_scan(omega, xi):
    """Bisection against a scan of the whole grid (h = 1 ms, 0.1 ms steps: 9 is the last below a
    period), for the mean-square radius and the worst-case rate, margins from none to all."""
    Kp, Kd, h, res = omega ** 2, 2 * xi * omega, 1e-3, 1e-4
    ms = _stable_prefix(lambda k: J.mean_square_radius(Kp, Kd, h, *J.uniform_delays(0.0, k * res, res)) < 1.0, 9)
    wc = _stable_prefix(lambda k: J.worst_case_rate(Kp, Kd, h, 0.0, k * res) < 1.0, 9)
    assert J.mean_square_jitter_margin(Kp, Kd, h, 0.0, res) == pytest.approx(ms * res, abs=1e-15)
    assert J.worst_case_jitter_margin(Kp, Kd, h, 0.0, res) == pytest.approx(wc * res, abs=1e-15)


def test_the_margins_places_seen_by_the_scan_cover_the_grid():
    """The cases above put the mean-square margin at 0, 1, 3, 5, 7 and 9 steps and the worst case at
    0, 1, 2, 3, 7 and 9 (so the bisection's every branch and both ends are taken)."""
    h, res = 1e-3, 1e-4
    ms = {round(J.mean_square_jitter_margin(o * o, 2 * x * o, h, 0.0, res) / res) for o, x in _PLACES}
    wc = {round(J.worst_case_jitter_margin(o * o, 2 * x * o, h, 0.0, res) / res) for o, x in _PLACES}
    assert {0, 1, 3, 5, 7, 9} <= ms and {0, 1, 2, 3, 7, 9} <= wc


@pytest.mark.parametrize("omega, xi, low", [(800.0, 0.3, 0.0), (1000.0, 0.7, 0.0), (800.0, 0.7, 0.2e-3),
                                            (100.0, 0.7, 0.35e-3)])
def test_the_almost_sure_margin_is_the_end_of_the_stable_prefix_of_a_scan(omega, xi, low):
    """The exponent's sign on every grid step from `low` (its estimate over 3000 periods, the margin's
    own steps): the margin is the scan's last stable step, also off the grid's origin (low = 0.35 ms:
    6 steps below a period)."""
    Kp, Kd, h, res, steps = omega ** 2, 2 * xi * omega, 1e-3, 1e-4, 3000
    top = int(np.floor((h - low) / res - 1e-9))
    k = _stable_prefix(lambda k: J.almost_sure_exponent(Kp, Kd, h, low, low + k * res, res, steps=steps) < 0.0, top)
    assert J.almost_sure_jitter_margin(Kp, Kd, h, low, res, steps=steps) == pytest.approx(k * res, abs=1e-15)


def test_the_almost_sure_margin_estimates_with_the_steps_and_loss_it_is_given(monkeypatch):
    seen = []
    real = J.almost_sure_exponent

    def spy(*args, **kwargs):
        seen.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(J, "almost_sure_exponent", spy)
    J.almost_sure_jitter_margin(800.0 ** 2, 480.0, 1e-3, 0.0, 1e-4, loss=0.05, steps=1234)
    assert seen and all(a[6:8] == (0.05, 1234) and not kw for a, kw in seen)


def test_a_low_delay_of_a_period_or_more_has_no_margin():
    Kp, Kd, h = 100.0 ** 2, 140.0, 1e-3
    for f in (J.mean_square_jitter_margin, J.worst_case_jitter_margin, J.almost_sure_jitter_margin):
        assert f(Kp, Kd, h, h, 1e-4) == 0.0
        assert f(Kp, Kd, h, h - 1e-4, 1e-4) == 0.0  # only the delay h - 0.1 ms itself: no jitter
    assert J.mean_square_jitter_margin(Kp, Kd, h, h - 2e-4, 1e-4) == pytest.approx(1e-4, abs=1e-15)


def test_the_real_eigenbasis_makes_the_norm_the_spectral_radius():
    """A complex pair and a real eigenvalue in either order, two real ones, a defective matrix (None)."""
    rng = np.random.default_rng(3)
    T = rng.normal(size=(3, 3))
    for D in (np.array([[0.6, 0.5, 0.0], [-0.5, 0.6, 0.0], [0.0, 0.0, 0.9]]),
              np.array([[0.2, 0.0, 0.0], [0.0, 0.7, 0.3], [0.0, -0.3, 0.7]]),
              np.diag([0.9, -0.4, 0.1])):
        A = T @ D @ np.linalg.inv(T)
        R = J._real_eigenbasis(A)
        assert np.linalg.norm(R @ A @ np.linalg.inv(R), 2) == pytest.approx(max(abs(np.linalg.eigvals(A))), rel=1e-9)
    assert J._real_eigenbasis(np.array([[0.5, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.2]])) is None
    assert J.worst_case_rate(1e6, 2e3, 1e-3, 0.0, 0.0) == pytest.approx(
        max(abs(np.linalg.eigvals(M.sampled_loop_matrix(1e6, 2e3, 1e-3, 0.0)))), rel=1e-9)


def _fastest_periodic(Kp, Kd, h, low, high, points, longest):
    """By brute force: the largest rho(A(tau_k) ... A(tau_1))^(1/k) over every sequence of length
    1..longest on `points` delays spread over [low, high] (rotations included)."""
    taus = np.linspace(low, high, points)
    mats = [M.sampled_loop_matrix(Kp, Kd, h, float(t)) for t in taus]
    best = -1.0
    for k in range(1, longest + 1):
        for seq in itertools.product(range(points), repeat=k):
            P = np.eye(3)
            for i in seq:
                P = mats[i] @ P
            best = max(best, _radius(P) ** (1.0 / k))
    return best


@pytest.mark.parametrize("omega, xi, low, high, longest", [
    (319.8, 1.257, 0.0, 0.83e-3, 3),        # the fastest is a sequence of 3
    (996.4, 0.588, 0.0, 0.638e-3, 1),       # a constant delay within 4; one of 5 is faster (below)
    (1418.5, 0.349, 0.0, 0.683e-3, 2),      # alternating the ends
    (1301.1, 0.362, 0.0563e-3, 0.7236e-3, 3),  # a sequence through the middle of the interval
])
def test_the_worst_switching_is_the_fastest_periodic_sequence_by_brute_force(omega, xi, low, high, longest):
    """worst_switching with its defaults (5 delays, sequences of up to 4) equals the brute force over
    every sequence (to 1e-12), the sequence it names has that growth, and its length is the one the
    brute force needs; searching sequences of 5 finds a faster one where there is one."""
    Kp, Kd, h = omega ** 2, 2 * xi * omega, 1e-3
    rate, seq = J.worst_switching(Kp, Kd, h, low, high)
    assert rate == pytest.approx(_fastest_periodic(Kp, Kd, h, low, high, 5, 4), rel=1e-12)
    P = np.eye(3)
    for t in seq:
        P = M.sampled_loop_matrix(Kp, Kd, h, t) @ P
    assert _radius(P) ** (1.0 / len(seq)) == pytest.approx(rate, rel=1e-12) and len(seq) == longest
    assert set(seq) <= set(np.linspace(low, high, 5).tolist())
    if omega == 1301.1:
        assert any(low < t < high for t in seq)
    if omega == 996.4:
        five, _ = J.worst_switching(Kp, Kd, h, low, high, longest=5)
        assert five == pytest.approx(_fastest_periodic(Kp, Kd, h, low, high, 5, 5), rel=1e-12) and five > rate + 0.01


def test_every_sample_lost_has_no_margin():
    """No sample arrives: the open loop, whose second moment neither grows nor decays (radius 1) and
    whose exponent is 0: neither margin may count that as stable."""
    Kp, Kd, h = 100.0 ** 2, 140.0, 1e-3
    assert J.mean_square_radius(Kp, Kd, h, [0.0], [1.0], loss=1.0) == pytest.approx(1.0, abs=1e-6)
    assert J.almost_sure_exponent(Kp, Kd, h, 0.0, 0.3e-3, 1e-4, loss=1.0, steps=500) == 0.0
    assert J.mean_square_jitter_margin(Kp, Kd, h, 0.0, 1e-4, loss=1.0) == 0.0
    assert J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, 1e-4, loss=1.0, steps=500) == 0.0


def test_the_second_moment_operator_without_a_loss_is_its_delays_alone():
    Kp, Kd, h = 800.0 ** 2, 480.0, 1e-3
    A = M.sampled_loop_matrix(Kp, Kd, h, 0.2e-3)
    np.testing.assert_array_equal(J.second_moment_operator(Kp, Kd, h, [0.2e-3], [1.0]), np.kron(A, A))


def test_the_worst_case_rate_is_the_largest_norm_on_its_grid_and_infinite_without_feedback():
    """Its grid's points alone (2: the interval's ends) in the middle delay's real eigenbasis (on 300
    random loops the largest norm was at an end: the grid's size never changed the bound); no gains:
    the double integrator's Jordan block has no real eigenbasis, no common Lyapunov function."""
    Kp, Kd, h, low, high = 1000.0 ** 2, 1400.0, 1e-3, 0.0, 0.3e-3
    R = J._real_eigenbasis(M.sampled_loop_matrix(Kp, Kd, h, 0.5 * (low + high)))
    ends = max(np.linalg.norm(R @ M.sampled_loop_matrix(Kp, Kd, h, t) @ np.linalg.inv(R), 2) for t in (low, high))
    assert J.worst_case_rate(Kp, Kd, h, low, high, grid=2) == pytest.approx(ends, rel=1e-12)
    assert J.worst_case_rate(Kp, Kd, h, low, high) == J.worst_case_rate(Kp, Kd, h, low, high, grid=200)
    assert J.worst_case_rate(0.0, 0.0, h, 0.0, 1e-4) == float("inf")
