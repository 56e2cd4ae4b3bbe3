"""Every field of every check's result on inputs small enough to work out by hand: the verdict,
the margin and its unit, the worst and the first time, the values, and the sentence a user
reads (the numbers in it are the hand-computed ones)."""
import math

import numpy as np
import pytest

from mocosim.pipeline.validation import checks as C


NAMES = {"exponential_rate": "at the floor", "bounded  ": "is not finite", "lyapunov_nonincreasing": "worst increase",
         "vdot_bound": "integral of V_dot", "converges": "max |e| after",
         "exponential_rate ": "decay rate", "error_dynamics": "deviation", "energy_balance": "H(t) - H(0)",
         "passivity": "block's input", "bounded": "bound", "no_overshoot": "overshoot"}


def same(r, passed, margin, t_worst, t_first, unit, detail, values=None):
    name = next(k for k, words in NAMES.items() if words in detail)
    assert r.check == name.strip()
    assert r.passed is passed
    if margin is None:
        assert math.isnan(r.margin)
    else:
        assert r.margin == pytest.approx(margin, abs=1e-12)
    assert r.t_worst == (None if t_worst is None else pytest.approx(t_worst, abs=1e-12))
    assert r.t_first == (None if t_first is None else pytest.approx(t_first, abs=1e-12))
    assert r.unit == unit
    assert r.detail == detail
    for k, v in (values or {}).items():
        assert r.values[k] == pytest.approx(v, abs=1e-12), k


T4 = np.array([0.0, 1.0, 2.0, 3.0])


def test_lyapunov_nonincreasing_by_hand():
    # dV = [-1, 0.5, -1.5]: the second step rises 0.5 against a tolerance of 0.1
    r = C.lyapunov_nonincreasing(T4, [3, 2, 2.5, 1], 0.1, 1.0, zoh=[0.0, 0.2, 0.0], unit="J")
    same(r, False, -0.4, 2.0, 2.0, "J",
         "FAIL: worst increase 0.5 J at t = 2 s (V(0) = 3); increases add up to 0.5 (allowed 1); 33.33% of steps "
         "above their tolerance; first violation at t = 2 s; the zero-order hold explains up to 0.2 of the worst "
         "increase", {"worst_increase": 0.5, "fraction_violating": 1 / 3, "total_increase": 0.5, "budget": 1.0,
                      "V0": 3.0})
    r = C.lyapunov_nonincreasing(T4, [3, 2, 2.05, 1], 0.1, 1.0, zoh=[0.0, 0.2, 0.0], unit="J")
    same(r, True, 0.05, 2.0, None, "J",
         "holds: worst increase 0.05 J at t = 2 s (V(0) = 3); increases add up to 0.05 (allowed 1); 0.00% of steps "
         "above their tolerance; the zero-order hold explains up to 0.05 of the worst increase")
    # a creep: each step +0.5, at its tolerance 0.5 (allowed), the total 1.5 beyond the budget 1.2 from t = 3 s
    r = C.lyapunov_nonincreasing(T4, [1, 1.5, 2, 2.5], 0.5, 1.2)
    same(r, False, -0.3, 1.0, 3.0, "",
         "FAIL: worst increase 0.5 at t = 1 s (V(0) = 1); increases add up to 1.5 (allowed 1.2); 0.00% of steps "
         "above their tolerance; first violation at t = 3 s", {"total_increase": 1.5})
    assert C.lyapunov_nonincreasing(T4, [1, 1.5, 2, 2.5], 0.5, 1.5).passed is True  # at the budget: allowed
    # the per-step tolerance is capped by the budget
    assert C.lyapunov_nonincreasing(T4, [1, 1.6, 1.6, 1.6], 10.0, 0.5).passed is False
    assert C.lyapunov_nonincreasing([0.0], [1.0], 0.0).passed is None


def test_vdot_bound_by_hand():
    # residuals |dV - h (Vdot_k + Vdot_k+1) / 2| = |-1 + 1|, |-0.5 + 0.75| = 0, 0.25
    r = C.vdot_bound([0, 1, 2], [2, 1, 0.5], [-1, -1, -0.5], 0.1, 1.0, unit="J")
    same(r, False, -0.15, 2.0, 2.0, "J",
         "FAIL: worst |dV - integral of V_dot| = 0.25 J (tolerance 0.1) at t = 2 s; residuals add up to 0.25 "
         "(allowed 1); 50.00% of steps above; first violation at t = 2 s",
         {"worst_residual": 0.25, "fraction_violating": 0.5, "total_residual": 0.25, "budget": 1.0})
    r = C.vdot_bound([0, 1, 2], [2, 1, 0.5], [-1, -1, -0.5], 0.3, 1.0)
    same(r, True, 0.05, 2.0, None, "",
         "holds: worst |dV - integral of V_dot| = 0.25 (tolerance 0.3) at t = 2 s; residuals add up to 0.25 "
         "(allowed 1); 0.00% of steps above")
    assert C.vdot_bound([0, 1, 2], [2, 1, 0.5], [-1, -1, -0.5], 0.3, 0.2).passed is False  # the total counts
    assert C.vdot_bound([0.0], [1.0], [0.0], 0.0).passed is None


E4 = np.array([[1.0, 0.0], [0.5, -0.2], [0.01, -0.03], [0.001, 0.002]])


def test_converges_by_hand():
    r = C.converges(T4, E4, 0.02, 2.0, ["a", "b"])
    same(r, False, -0.01, 2.0, 2.0, "rad",
         "FAIL: max |e| after 2 s = 0.03 rad (joint b) (eps 0.02 rad) at t = 2 s; first violation at t = 2 s",
         {"max_error_after_settle": 0.03})
    r = C.converges(T4, E4, 0.05, 2.0, ["a", "b"])
    same(r, True, 0.02, 2.0, None, "rad", "holds: max |e| after 2 s = 0.03 rad (joint b) (eps 0.05 rad) at t = 2 s")
    r = C.converges(T4, E4, 0.05, 5.0)
    assert r.passed is None and r.detail == "the log ends at 3 s, before t_settle = 5 s"
    assert C.converges(T4, E4, 0.02, 3.0).passed is True  # t_settle itself is included


def test_exponential_rate_by_hand():
    t = np.linspace(0.0, 3.0, 301)
    r = C.exponential_rate(t, np.exp(-2 * t), 1.5)  # fitted until |e| <= 1%: t = 2.31 s
    same(r, True, 0.5, None, None, "1/s",
         "holds: fitted decay rate of the envelope of |e| 2 1/s (required >= 1.5) over [0, 2.31] s", {"rate": 2.0})
    assert C.exponential_rate(t, np.exp(-2 * t), 2.5).passed is False
    grow = C.exponential_rate(t, 0.1 * np.exp(t), 0.0)
    assert grow.passed is False and abs(grow.values["rate"]) < 1e-9
    assert grow.detail.endswith("1/s (required >= 0) over [0, 3] s; |e| grows from 0.1 to 2.01 rad")
    late = C.exponential_rate(t, np.exp(-2 * t) + 1e-3 * np.exp(2 * t), 0.0)
    assert late.passed is False and late.detail.endswith(
        "; |e| grows again at the end: peak 0.406 rad in the last third against 0.143 rad before")
    r = C.exponential_rate(t, np.zeros_like(t), 1.0, floor=1e-3)
    same(r, True, 1e-3, 0.0, None, "rad", "holds: |e(0 s)| = 0 rad is at the floor 0.001 rad (nothing to fit); "
         "|e| then reaches 0 rad", {"peak": 0.0})
    r = C.exponential_rate(t, np.where(t > 1, 0.01, 0.0), 1.0, floor=1e-3)
    same(r, False, 1e-3 - 0.01, 1.01, 1.01, "rad", "FAIL: |e(0 s)| = 0 rad is at the floor 0.001 rad (nothing to "
         "fit); |e| then reaches 0.01 rad", {"peak": 0.01})
    assert C.exponential_rate(t, np.exp(-2 * t), 1.5, t_from=5.0).passed is None
    r = C.exponential_rate(t, np.exp(-2 * (t - 1).clip(0)), 1.5, t_from=1.0)  # fitted from t_from on
    assert r.passed and r.values["rate"] == pytest.approx(2.0, rel=1e-9)


def test_error_dynamics_by_hand():
    """e'' + 4 e' + 4 e = 0 from e = 1, e' = 0: e = (1 + 2 t) e^{-2 t}."""
    t = np.array([0.0, 0.5, 1.0])
    ref = (1 + 2 * t) * np.exp(-2 * t)
    e = (ref + np.array([0.0, 0.1, 0.0]))[:, None]
    r = C.error_dynamics(t, e, np.zeros_like(e), np.array([4.0]), np.array([4.0]), 0.05, names=["j1"])
    same(r, False, -0.05, 0.5, 0.5, "rad",
         "FAIL: max deviation from the solution of [14.25] 0.1 rad (joint j1) (10.00% of |e(0)|; tolerance 0.05 rad) "
         "at t = 0.5 s; first violation at t = 0.5 s", {"max_deviation": 0.1})
    r = C.error_dynamics(t, e, np.zeros_like(e), np.array([4.0]), np.array([4.0]), 0.2, names=["j1"], eq="[14.30]")
    same(r, True, 0.1, 0.5, None, "rad", "holds: max deviation from the solution of [14.30] 0.1 rad (joint j1) "
         "(10.00% of |e(0)|; tolerance 0.2 rad) at t = 0.5 s")
    # from a given origin: e(t0 = -0.5) = 1, e' = 0, evaluated at t = 0, 0.5, 1
    r = C.error_dynamics(t, ((1 + 2 * (t + 0.5)) * np.exp(-2 * (t + 0.5)))[:, None], np.zeros((3, 1)),
                         np.array([4.0]), np.array([4.0]), 1e-12, e0=[1.0], de0=[0.0], t0=-0.5)
    assert r.passed is True


def test_energy_balance_passivity_skew_by_hand():
    r = C.energy_balance([0, 1, 2], [10, 11, 11.5], [1, 0.6], [0, 0], 0.05)
    same(r, False, -0.05, 2.0, 2.0, "J", "FAIL: max |H(t) - H(0) - (work in - friction losses)| = 0.1 J "
         "(tolerance 0.05 J) at t = 2 s; first violation at t = 2 s")
    r = C.energy_balance([0, 1, 2], [10, 11, 11.5], [1, 0.6], [0, 0.1], 0.05)
    same(r, True, 0.05, 0.0, None, "J", "holds: max |H(t) - H(0) - (work in - friction losses)| = 0 J (tolerance "
         "0.05 J) at t = 0 s")
    r = C.passivity([0, 1, 2], [[-1.0], [-1.0], [0.0]], [[1.0], [1.0], [0.0]], 0.5, 0.0, eq="[14.64]")
    # integral of y . out: 0, -1, -1.5 (trapezoid): min -1.5 at t = 2 < -0.5
    same(r, False, -1.0, 2.0, 1.0, "J", "FAIL: [14.64]: min over t of the integral of the block's input . output = "
         "-1.5 J < -beta = -0.5 J (tolerance 0 J) at t = 2 s; first violation at t = 1 s",
         {"beta": 0.5, "min_integral": -1.5})


def test_bounded_and_no_overshoot_by_hand():
    t = [0.0, 1.0, 2.0]
    tau = np.array([[1.0, 2.0], [3.0, -4.0], [0.0, 1.0]])
    e = np.array([[0.1, 0.0], [0.2, 0.0], [0.05, 0.0]])
    r = C.bounded(t, {"|tau|": (tau, 5.0), "|e|": (e, 0.5)}, ["j1", "j2"])
    same(r, True, 0.2, 1.0, None, "1 - value/bound", "holds: largest |tau| (joint j2) at 80.0% of its bound "
         "(t = 1 s)", {"worst_ratio": 0.8})
    r = C.bounded(t, {"|tau|": (tau, 3.0), "|e|": (e, 0.5)}, ["j1", "j2"])
    same(r, False, 1 - 4 / 3, 1.0, 1.0, "1 - value/bound", "FAIL: exceeds its bound: |tau| (joint j2) at 133.3% "
         "of its bound (t = 1 s); first violation at t = 1 s")
    r = C.bounded(t, {"|tau|": (tau, 5.0), "|e|": (e, 0.1)}, ["j1", "j2"])  # e is the worst: 200% at t = 1
    assert r.passed is False and r.detail.startswith("FAIL: exceeds its bound: |e| (joint j1) at 200.0%")
    assert r.t_first == 1.0
    bad = tau.copy()
    bad[2, 0] = np.nan
    r = C.bounded(t, {"|tau|": (bad, 5.0)})
    same(r, False, -np.inf, 2.0, 2.0, "1 - value/bound", "FAIL: |tau| is not finite at t = 2 s")
    q = np.array([[0.0, 0.0], [0.5, 1.02], [1.0, 1.0]])
    r = C.no_overshoot(t, q, [0.0, 0.0], [1.0, 1.0], 0.01, ["j1", "j2"])
    same(r, False, -0.01, 1.0, 1.0, "fraction of the move",
         "FAIL: largest overshoot 2% of the move (joint j2; tolerance 1%); first violation at t = 1 s",
         {"worst_overshoot": 0.02})
    r = C.no_overshoot(t, -q, [0.0, 0.0], [-1.0, -1.0], 0.05)  # moving down: the same overshoot
    same(r, True, 0.03, 1.0, None, "fraction of the move", "holds: largest overshoot 2% of the move (joint 2; "
         "tolerance 5%)")
    assert C.no_overshoot(t, q, [1.0, 1.0], [1.0, 1.0], 0.01).passed is None


def test_the_matrix_exponential_by_hand():
    t = np.array([0.0, 0.3])
    E = C._expm_2x2(9.0, 10.0, t)  # eigenvalues -1, -9: e^{a t} in closed form
    a = np.array([[0.0, 1.0], [-9.0, -10.0]])
    V = np.array([[1.0, 1.0], [-1.0, -9.0]])
    ref = V @ np.diag(np.exp(np.array([-1.0, -9.0]) * 0.3)) @ np.linalg.inv(V)
    assert np.allclose(E[0], np.eye(2), atol=1e-15) and np.allclose(E[1], ref, atol=1e-14)
    assert np.allclose(a @ ref, ref @ a, atol=1e-13)


def test_skips_name_their_check_and_say_why():
    for r, name, why in [
        (C.lyapunov_nonincreasing([0.0], [1.0], 0.0), "lyapunov_nonincreasing", "fewer than two samples"),
        (C.vdot_bound([0.0], [1.0], [0.0], 0.0), "vdot_bound", "fewer than two samples"),
        (C.converges(T4, E4, 0.05, 5.0), "converges", "the log ends at 3 s, before t_settle = 5 s"),
        (C.exponential_rate(T4, E4, 1.0, t_from=3.0), "exponential_rate", "the log ends before t_from = 3 s"),
        (C.no_overshoot(T4, np.zeros((4, 2)), [1.0, 1.0], [1.0, 1.0], 0.01), "no_overshoot", "no joint moves"),
        (C.skipped("bounded", "because"), "bounded", "because"),
    ]:
        assert (r.check, r.passed, r.detail, r.verdict) == (name, None, why, "skip")


def test_every_tolerance_is_inclusive_at_its_edge():
    """A value exactly at its tolerance holds (the claims say <=), a hair above fails."""
    assert C.converges(T4, E4, 0.03, 2.0).passed is True
    assert C.converges(T4, E4, 0.03, 2.0).t_first is None
    assert C.converges(T4, E4, 0.03 - 1e-15, 2.0).passed is False
    assert C.converges(T4, E4, 0.03, 2.0 + 1e-13).passed is True  # t_settle a rounding above a sample: included
    t = np.array([0.0, 0.5, 1.0])
    ref = ((1 + 2 * t) * np.exp(-2 * t))[:, None]
    e = ref + np.array([[0.0], [0.125], [0.0]])
    dev = float(np.abs(e - C.error_dynamics_solution(t, e[0], [0.0], [4.0], [4.0])).max())
    r = C.error_dynamics(t, e, np.zeros_like(e), np.array([4.0]), np.array([4.0]), dev)
    assert r.passed is True and r.t_first is None
    assert C.error_dynamics(t, e, np.zeros_like(e), np.array([4.0]), np.array([4.0]), dev * (1 - 1e-12)).passed is False
    r = C.energy_balance([0, 1, 2], [10, 11, 11.5], [1, 0.625], [0, 0], 0.125)  # |resid| = 0.125 exactly
    assert r.passed is True and r.t_first is None
    r = C.bounded([0, 1], {"|tau|": (np.array([[1.0], [4.0]]), 4.0)})
    assert r.passed is True and r.t_first is None and r.margin == 0.0
    r = C.vdot_bound([0, 1, 2], [2, 1, 0.5], [-1, -1, -0.5], 0.25, 0.25)  # residual = tolerance = total = budget
    assert r.passed is True and r.t_first is None and r.values["fraction_violating"] == 0.0
    assert r.detail.endswith("residuals add up to 0.25 (allowed 0.25); 0.00% of steps above")
    r = C.passivity([0, 1, 2], [[-1.0], [-1.0], [0.0]], [[1.0], [1.0], [0.0]], 1.0, 0.5)  # -1.5 + 1 + 0.5 = 0
    assert r.passed is True and r.t_first is None and r.margin == 0.0


def test_the_sentences_of_failures():
    r = C.passivity([0, 1, 2], [[-1.0], [-1.0], [0.0]], [[1.0], [1.0], [0.0]], 2.0, 0.0)
    same(r, True, 0.5, 2.0, None, "J", "holds: [14.64]: min over t of the integral of the block's input . output = "
         "-1.5 J >= -beta = -2 J (tolerance 0 J) at t = 2 s")
    r = C.passivity([0, 1, 2], [[1.0], [np.nan], [0.0]], [[1.0], [1.0], [0.0]], 2.0, 0.0)
    assert r.passed is False and r.values["min_integral"] == -np.inf  # a non-finite integral is no pass
    r = C.passivity([0, 1, 2], [[-1.0], [-1.0], [0.0]], [[1.0], [1.0], [0.0]], 0.5, 0.75)  # t_first with the tol
    assert r.passed is False and r.t_first == 2.0
    r = C.energy_balance([0, 1, 2], [10, 11, 11.5], [1, 0.5], [0, 0], 0.0)
    assert r.t_first is None and r.passed is True and r.margin == 0.0  # 1.5 = 1 + 0.5: no residual at all
    t = np.arange(9.0)
    e = np.array([1, .9, .8, .45, .4, .3, .35, .45, .5])
    env = np.array([1, .9, .8, .5, .5, .5, .5, .5, .5])
    fitted = -np.polyfit(t, np.log(env), 1)[0]
    r = C.exponential_rate(t, e, 0.0)
    same(r, False, fitted, None, None, "1/s", f"FAIL: fitted decay rate of the envelope of |e| {fitted:.3g} 1/s "
         "(required >= 0) over [0, 8] s; |e| grows again at the end: peak 0.5 rad in the last third against 0.45 rad "
         "before", {"rate": fitted})
    r = C.exponential_rate(t, np.array([0.5, 0.4, 0.3, 0.2, 0.1, 0.1, 0.1, 0.2, 0.6]), 0.0)
    assert r.passed is False and r.detail.endswith("; |e| grows from 0.5 to 0.6 rad")
    r = C.exponential_rate(t, np.full(9, 0.3), 0.0)  # flat: a rate of 0 >= 0, no growth anywhere
    assert r.passed is True and r.values["rate"] == pytest.approx(0.0, abs=1e-12)
    r = C.exponential_rate(T4, np.array([1.0, 0.001, 0.0001, 0.0]), 1.0)  # below 1% after one step: two samples
    same(r, True, np.log(1000.0) - 1.0, None, None, "1/s",
         "holds: fitted decay rate of the envelope of |e| 6.91 1/s (required >= 1) over [0, 1] s",
         {"rate": np.log(1000.0)})
    r = C.exponential_rate(T4, np.array([1.0, np.nan, 0.5, 0.2]), 1.0)
    assert r.passed is False and r.values["rate"] == -np.inf
    r = C.exponential_rate(T4, np.array([1e-3, 5e-4, 0.0, 0.0]), 1.0, floor=1e-3)  # at the floor exactly
    same(r, True, 0.0, 0.0, None, "rad", "holds: |e(0 s)| = 0.001 rad is at the floor 0.001 rad (nothing to fit); "
         "|e| then reaches 0.001 rad", {"peak": 1e-3})
    assert math.isnan(r.values["rate"])
    r = C.exponential_rate(T4, np.array([1e-3, 2e-3, 0.0, 0.0]), 1.0, floor=1e-3)
    assert r.passed is False and r.t_first == 1.0 and r.values["peak"] == 2e-3


def test_overshoot_relative_to_each_move_and_bounds_by_joint():
    t = [0.0, 1.0, 2.0]
    q = np.array([[0.0, 0.0], [1.0, 2.04], [2.0, 2.0]])
    r = C.no_overshoot(t, q, [0.0, 0.0], [2.0, 2.0], 0.01, ["j1", "j2"])  # 0.04 past a move of 2: 2%
    same(r, False, -0.01, 1.0, 1.0, "fraction of the move", "FAIL: largest overshoot 2% of the move (joint j2; "
         "tolerance 1%); first violation at t = 1 s", {"worst_overshoot": 0.02})
    r = C.no_overshoot(t, np.array([[0.0, 5.0], [1.0, 5.5], [2.0, 6.0]]), [0.0, 5.0], [2.0, 5.0], 0.01)
    assert r.passed is True and r.values["worst_overshoot"] == 0.0  # the joint that does not move is not judged
    assert C.no_overshoot(t, np.array([[0.0], [1.0], [np.nan]]), [0.0], [2.0], 0.01).passed is False
    r = C.bounded(t, {"|tau|": (np.array([[1.0, 2.0], [3.0, 0.0], [1.0, 3.9]]), 4.0)}, ["j1", "j2"])
    assert r.detail == "holds: largest |tau| (joint j2) at 97.5% of its bound (t = 2 s)"
    r = C.bounded(t, {"|a|": (np.array([5.0, 1.0, 1.0]), 4.0), "|b|": (np.array([1.0, 6.0, 1.0]), 4.0)})
    assert r.detail.startswith("FAIL: exceeds its bound: |b| at 150.0%") and r.t_first == 0.0  # the earliest of both
    r = C.bounded(t, {"|a|": (np.array([5.0, 1.0, 1.0]), 4.0), "|b|": (np.array([1.0, 5.0, 1.0]), 4.0)})
    assert r.detail.startswith("FAIL: exceeds its bound: |a| at 125.0%")  # a tie: the first named
    r = C.bounded(t, {"|a|": (np.array([5.0, 1.0, 1.0]), 0.0)})
    assert r.passed is True and r.values["worst_ratio"] == 0.0  # a bound of 0: not judged (ratio 0)


def test_more_edges_each_a_mutation_that_once_survived():
    t4 = np.array([0.0, 1.0, 2.0, 3.0])
    # vdot: three steps, the totals differ from the last residual
    r = C.vdot_bound(t4, [3, 2, 1.5, 1.5], [-1, -1, -0.5, 0], 0.3, 0.52)
    assert r.passed is True and r.margin == pytest.approx(0.02) and r.values["total_residual"] == pytest.approx(0.5)
    assert "residuals add up to 0.5 (allowed 0.52)" in r.detail
    # converges: the worst after t_settle is not its first sample; a single joint; no names
    r = C.converges(t4, np.array([[1.0, 0], [0.5, 0], [0.01, 0], [0.0, 0.03]]), 0.02, 2.0, ["a", "b"])
    assert r.t_worst == 3.0 and "(joint b)" in r.detail and r.t_first == 3.0
    r = C.converges(t4, np.array([1.0, 0.5, 0.01, 0.03]), 0.02, 2.0, ["only"])
    assert "(joint only)" in r.detail and r.t_worst == 3.0
    r = C.converges(t4, np.array([1.0, 0.5, 0.01, 0.03]), 0.02, 2.0)
    assert r.detail == "FAIL: max |e| after 2 s = 0.03 rad (eps 0.02 rad) at t = 3 s; first violation at t = 3 s"
    # the rate: a window of two samples from t_from, a stop exactly at 1%, amplitude other than 1
    r = C.exponential_rate(t4, np.array([1.0, 1.0, 1.0, 0.5]), 0.5, t_from=2.0)
    assert r.passed is True and r.values["rate"] == pytest.approx(np.log(2.0))
    r = C.exponential_rate(t4, np.array([1.0, 0.01, 0.001, 0.0]), 1.0)
    assert r.values["rate"] == pytest.approx(np.log(100.0)) and r.detail.endswith("over [0, 1] s")
    r = C.exponential_rate(np.array([0.0, 1.0, 3.0, 4.0]), np.array([1.0, 0.5, 0.001, 0.0]), 1.0)
    assert r.values["rate"] == pytest.approx(-np.polyfit([0.0, 1.0, 3.0], np.log([1.0, 0.5, 0.001]), 1)[0])
    th = np.array([1.0, 1.5, 2.0, 2.5])
    r = C.exponential_rate(th, np.array([1.0, 0.001, 0.0001, 0.0]), 1.0, t_from=1.0)
    assert r.values["rate"] == pytest.approx(np.log(1000.0) / 0.5) and r.detail.endswith("over [1, 1.5] s")
    tt = np.linspace(0.0, 3.0, 301)
    r = C.exponential_rate(tt, 2 * np.exp(-2 * tt), 1.5)
    assert r.detail.endswith("over [0, 2.31] s")  # 1% of its own start, whatever the amplitude
    # the matrix exponential near (not at) a double root, and the closed-form derivative
    E = C._expm_2x2(5.0, 4.5, np.array([0.7]))  # roots -2, -2.5
    V = np.array([[1.0, 1.0], [-2.0, -2.5]])
    ref = V @ np.diag(np.exp(np.array([-2.0, -2.5]) * 0.7)) @ np.linalg.inv(V)
    assert np.allclose(E[0], ref, atol=1e-14)
    ts = np.linspace(0.0, 1.0, 2001)
    e, de = C.error_dynamics_solution(ts, [0.3], [-2.0], [25.0], [4.0], derivative=True)
    assert de[0, 0] == pytest.approx(-2.0, abs=1e-15)
    assert np.allclose(de[1:-1, 0], (e[2:, 0] - e[:-2, 0]) / (ts[2] - ts[0]), atol=1e-5)
    # error dynamics: a given e'(0), a NaN at one instant, the worst joint, e(0) = 0, |e(0)| = 2
    t3 = np.array([0.0, 0.5, 1.0])
    ok = C.error_dynamics(t3, np.zeros((3, 1)), np.zeros((3, 1)), [4.0], [4.0], 1e-9, e0=[0.0], de0=[0.0])
    assert ok.passed is True
    kick = C.error_dynamics(t3, np.zeros((3, 1)), np.zeros((3, 1)), [4.0], [4.0], 1e-9, e0=[0.0], de0=[1.0])
    assert kick.passed is False  # from e'(0) = 1 the solution leaves 0: the given de0 is used
    e = np.zeros((3, 2))
    e[0, 1], e[2, 0] = 0.0, np.nan
    r = C.error_dynamics(t3, e, np.zeros_like(e), [4.0, 4.0], [4.0, 4.0], 0.5)
    assert r.passed is False and r.t_first == 1.0  # only the instant with the NaN fails
    e2 = np.array([[0.0, 0.0], [0.0, 0.3], [0.0, 0.0]])
    r = C.error_dynamics(t3, e2, np.zeros_like(e2), [4.0, 4.0], [4.0, 4.0], 0.1, names=["a", "b"])
    assert "0.3 rad (joint b) (tolerance 0.1 rad)" in r.detail  # e(0) = 0: no share of |e(0)|
    r = C.error_dynamics(t3, np.array([[2.0], [0.0], [0.0]]), np.zeros((3, 1)), [4.0], [4.0], 10.0)
    dev = float(np.abs(np.array([2.0, 0.0, 0.0]) - 2 * (1 + 2 * t3) * np.exp(-2 * t3)).max())
    assert f"({dev / 2:.2%} of |e(0)|;" in r.detail and "(joint" not in r.detail
    # energy balance, passivity, skew, bounded, overshoot: the remaining edges
    r = C.energy_balance([0, 1, 2], [10, 11, 11.5], [1, 0.625], [0, 0], 0.125)
    assert "first violation" not in r.detail
    r = C.passivity([0, 1, 2], [[1.0], [1.0], [0.0]], [[1.0], [1.0], [0.0]], 0.0, 0.0)
    assert r.passed is True and r.values["min_integral"] == 0.0 and r.t_worst == 0.0
    assert C.bounded([0, 1], {"|x|": (np.array([[1.0], [np.nan]]), 4.0)}).values == {}
    r = C.bounded([0, 1], {"|tau|": (np.array([[3.0, 1.0], [1.0, 4.0]]), 5.0)}, ["j1", "j2"])
    assert "(joint j2)" in r.detail
    q = np.array([[0.0], [1.01], [1.0]])
    r = C.no_overshoot([0, 1, 2], q, [0.0], [1.0], 0.01)
    assert r.values["worst_overshoot"] == pytest.approx(0.01)
    r = C.no_overshoot([0, 1, 2], np.array([[0.0], [1.25], [1.0]]), [0.0], [1.0], 0.25)  # exactly at 25%
    assert r.passed is True and r.t_first is None and "first violation" not in r.detail
    r = C.lyapunov_nonincreasing([0, 1, 2], [1.0, 1.0, 1.0], 0.0, 1.0, zoh=[0.5, 0.5])
    assert r.passed is True and "explains" not in r.detail  # nothing rose: nothing to explain


def test_the_largest_value_each_step_of_v_may_reach():
    """values['allowed'] (what the view draws above V): V_k plus the step's tolerance, capped by the budget."""
    t = np.arange(5) * 0.1
    V = np.array([1.0, 0.9, 0.95, 0.7, 0.6])
    tol = np.array([0.01, 0.2, 0.01, 0.5])
    r = C.lyapunov_nonincreasing(t, V, tol, budget=0.3)
    assert np.array_equal(r.values["allowed"], V[:-1] + np.minimum(tol, 0.3))
    assert r.passed  # the increase 0.05 at t = 0.2 s is within that step's 0.2


def test_the_sampled_error_dynamics_by_hand():
    """The deviation from the ideal sampled loop against factor x the hold's effect (the ideal loop's
    deviation from the chapter's solution) + floor; the deviation from the solution itself reported."""
    t = np.array([0.0, 0.5, 1.0])
    chapter = np.array([[1.0, 0.0], [0.5, 0.0], [0.25, 0.0]])
    ideal = chapter + np.array([[0.0, 0.0], [0.0, 0.25], [0.0, 0.0]])   # the hold moves joint 2 by 0.25
    e = ideal + np.array([[0.0, 0.0], [0.0, 0.0], [0.375, 0.0]])        # the run: 0.375 more on joint 1
    r = C.sampled_error_dynamics(t, e, ideal, chapter, 0.5, 0.125, ["j1", "j2"], "[14.25]")
    same(r, False, -0.125, 1.0, 1.0, "rad",
         "FAIL: max deviation from the ideal sampled loop of [14.25] 0.375 rad (joint j1) at t = 1 s (1.5 times the "
         "hold's effect; tolerance 0.5 x the hold's effect 0.25 rad + 0.125 rad); from [14.25] itself 0.375 rad; "
         "first violation at t = 1 s", {"max_deviation": 0.375, "hold_effect": 0.25, "deviation_from_chapter": 0.375,
                                       "tolerance": 0.25})
    r = C.sampled_error_dynamics(t, e, ideal, chapter, 0.5, 0.25, ["j1", "j2"], "[14.25]")
    assert r.passed is True and r.t_first is None and r.margin == 0.0  # inclusive at its edge
    r = C.sampled_error_dynamics(t, e, ideal, chapter, 0.5, 0.25 - 1e-15, ["j1", "j2"], "[14.25]")
    assert r.passed is False
    r = C.sampled_error_dynamics(t, e, ideal, chapter, 2.0, 0.0, None, "[14.36] (position)", "m")
    assert r.passed is True and "(joint" not in r.detail and r.detail.startswith(
        "holds: max deviation from the ideal sampled loop of [14.36] (position) 0.375 m at t = 1 s")
    bad = e.copy()
    bad[1, 0] = np.nan
    r = C.sampled_error_dynamics(t, bad, ideal, chapter, 0.5, 0.125)
    assert r.passed is False and r.margin == -np.inf and r.t_worst == 0.5
    # the worst coordinate named where it is not the first (the default equation [14.25], a label), and
    # none named where the names stop before it; a NaN in one coordinate names that one
    second = ideal + np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.375]])
    r = C.sampled_error_dynamics(t, second, ideal, chapter, 0.5, 0.125, ["x", "y"], label="axis")
    assert r.detail.startswith("FAIL: max deviation from the ideal sampled loop of [14.25] 0.375 rad (axis y) at "
                               "t = 1 s"), r.detail
    r = C.sampled_error_dynamics(t, second, ideal, chapter, 0.5, 0.125, ["j1"])
    assert "(joint" not in r.detail and r.detail.startswith("FAIL: max deviation from the ideal sampled loop of "
                                                            "[14.25] 0.375 rad at t = 1 s")
    bad = second.copy()
    bad[1, 1] = np.nan
    r = C.sampled_error_dynamics(t, bad, ideal, chapter, 0.5, 0.125, ["j1", "j2"])
    assert "(joint j2) at t = 0.5 s" in r.detail and r.t_worst == 0.5
    # a hold with no effect (the ideal loop on the chapter's solution): no ratio to it, the tolerance its floor
    r = C.sampled_error_dynamics(t, e, chapter, chapter, 0.5, 0.5, ["j1", "j2"])
    same(r, True, 0.125, 1.0, None, "rad",
         "holds: max deviation from the ideal sampled loop of [14.25] 0.375 rad (joint j1) at t = 1 s (tolerance 0.5 "
         "x the hold's effect 0 rad + 0.5 rad); from [14.25] itself 0.375 rad", {
             "max_deviation": 0.375, "hold_effect": 0.0, "deviation_from_chapter": 0.375, "tolerance": 0.5})


def test_error_dynamics_without_joint_names_names_no_joint():
    t = np.arange(3) * 0.1
    e = np.array([[1.0], [0.9], [0.9]])
    r = C.error_dynamics(t, e, np.zeros((3, 1)), np.array([1.0]), np.array([2.0]), 1e-3)
    assert not r.passed and "(joint" not in r.detail
    assert r.detail.startswith(f"FAIL: max deviation from the solution of [14.25] {r.values['max_deviation']:.3g} rad (")
