"""The conditions the validator checks before judging a chapter claim (pipeline/validation/validate.py,
`conditions`), law by law: exactly the gains each law's claims need positive, each one broken
by hand in a log's parameters, the [14.56] gravity condition at its edge, the adapted entries of
gamma only."""
import numpy as np
import pytest

from corpus import LAW_CASES, LAW_OF, scenario_doc
from mocosim.controllers.adaptive import estimated_inertia_eigenvalues
from mocosim.controllers.pd import gravity_jacobian_norm
from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

# law -> the gains its chapter claims need positive (written here from the chapter)
POSITIVE = {
    "pd_gravity": {"Kp", "Kd"}, "computed_torque": {"omega", "xi"}, "computed_torque_position": {"omega", "xi"},
    "computed_torque_predictive": {"omega", "xi"}, "paden_panja": {"Kp", "Kd"},
    "paden_panja_filtered": {"Kp", "Kd", "Lambda"}, "passivity_reference_velocity": {"Kp", "Kd", "Lambda"},
    "lyapunov_wen": {"Kp", "Kd"}, "adaptive_computed_torque": {"omega", "xi", "gamma"},
    "adaptive_slotine_li": {"Kd", "Lambda", "gamma"}, "adaptive_slotine_li_kp": {"Kp", "Kd", "Lambda", "gamma"},
    "adaptive_desired_compensation": {"Kp", "Kd", "Lambda", "gamma"},
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory, cache):
    out = {}
    for case in sorted(set(LAW_CASES) - {"lyapunov_wen_72"}):
        doc = scenario_doc(case, "holds", duration=0.05)
        log, res = run_scenario(Scenario(doc, "<cond>"), tmp_path_factory.mktemp(case), cache_dir=cache)
        assert res.completed
        out[LAW_OF.get(case, case)] = log
    return out


def _named(rd):
    return {c.name: c for c in V.conditions(rd)}


@pytest.mark.parametrize("law", sorted(POSITIVE))
def test_each_positive_gain_is_a_condition_and_breaks_alone(logs, law):
    rd = V.RunData(V.read_log(logs[law]))
    conds = _named(rd)
    gains = {n[:-4] for n in conds if n.endswith(" > 0")}
    assert gains == POSITIVE[law]
    assert all(c.holds for c in conds.values()), conds
    for k in sorted(POSITIVE[law]):
        rd2 = V.RunData(rd.log)
        v = np.array(np.broadcast_to(rd2.gains[k], np.shape(rd2.gains[k])), dtype=float)
        flat = v.reshape(-1).copy()
        if k == "gamma":  # an adapted entry (the first of the mask)
            idx = int(np.flatnonzero(rd2._adapt_mask(len(rd2.plant.chi())))[0]) if flat.size > 1 else 0
        else:
            idx = flat.size - 1
        flat[idx] = -0.5
        rd2.gains = {**rd2.gains, k: flat.reshape(v.shape) if v.shape else flat[0]}
        after = _named(rd2)
        broken = {n for n, c in after.items() if not c.holds}
        also = {n for n in broken if n.startswith("Kd + sym C")} if (law, k) == ("lyapunov_wen", "Kd") else set()
        assert broken - also == {f"{k} > 0"}, (k, broken)  # (a negative Kd breaks Wen's damping too)
        assert after[f"{k} > 0"].value == f"min {k} = -0.5" and after[f"{k} > 0"].t_broken is None
        zero = {**rd2.gains, k: np.zeros(np.shape(rd2.gains[k]))}
        rd2.gains = zero
        assert not _named(rd2)[f"{k} > 0"].holds  # > 0, not >= 0


def test_a_negative_gamma_on_a_parameter_that_does_not_adapt_breaks_nothing(logs):
    rd = V.RunData(V.read_log(logs["adaptive_slotine_li"]))
    n = len(rd.plant.chi())
    mask = rd._adapt_mask(n)
    assert not mask.all()  # adapt: 2, the inertial parameters only
    gamma = np.full(n, 0.5)
    gamma[int(np.flatnonzero(~mask)[0])] = -1.0
    rd.gains = {**rd.gains, "gamma": gamma}
    assert _named(rd)["gamma > 0"].holds


def test_gravity_at_the_desired_position_needs_kp_above_the_gravity_gradient(logs, tmp_path, cache):
    """[14.56]: min Kp > max ||dQ/dq||_2; just above holds, just below fails; the figure is the
    validator's own norm (a finite-difference check of it is in test_tolerances). The panda:
    the planar arm has no gravity."""
    from pathlib import Path

    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    assert not any(n.startswith("Kp_j > ||dQ/dq||") for n in _named(rd))  # only with gravity_at_desired
    scen = Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity_desired.yaml"
    log, _ = run_scenario(Scenario.load(scen, ["duration=0.02"]), tmp_path, cache_dir=cache)
    rd = V.RunData(V.read_log(log))
    norm = gravity_jacobian_norm(rd.plant, rd.motion())
    assert norm > 10
    from mocosim.pipeline.validation.claims import CHAPTER

    judged = {r.check: r.source for r in V.validate_log(log).results if r.check in CHAPTER["pd_gravity"]}
    assert judged and set(judged.values()) == {"chapter [14.55]-[14.56]"}  # the variant's claim, by its gains
    for kp, holds in ((norm * 1.001, True), (norm * 0.999, False)):
        rd.gains = {**rd.gains, "gravity_at_desired": np.array(1), "Kp": np.array([kp] + [2 * kp] * 6)}
        c = next(c for n, c in _named(rd).items() if n.startswith("Kp_j > ||dQ/dq||"))
        assert c.holds is holds and f"min Kp = {kp:.4g} N m/rad" in c.value and f"{norm:.4g}" in c.value


def _wen(rd):
    """Wen's damping condition as the validator reports it (the law's, WenLyapunov.conditions)."""
    found = [c for c in V.law_conditions(rd) if "sym C" in c.name]
    assert len(found) == 1
    return found[0]


def _A(model, q):
    import pinocchio as pin

    data = model.createData()
    A = pin.crba(model, data, q)
    return np.triu(A) + np.triu(A, 1).T


@pytest.mark.parametrize("case", ["lyapunov_wen", "lyapunov_wen_72"])
def test_wens_damping_condition_from_the_inertia_alone(tmp_path, cache, case):
    """Kd + sym C(q, q_d') [14.71] or Kd - sym C(q, q') [14.72] positive definite along the run,
    with sym C = 1/2 dA/dt along the velocity (A_dot = C + C^T for the Christoffel C): A from
    pinocchio's CRBA differenced along v, not the validator's C. Then a damping that the run's
    own motion breaks, at the first instant it does."""
    from corpus import scenario_doc

    log, _ = run_scenario(Scenario(scenario_doc(case, "holds", duration=0.3), "<wen>"), tmp_path, cache_dir=cache)
    rd = V.RunData(V.read_log(log))
    sign = 1.0 if case == "lyapunov_wen" else -1.0
    vel = rd.dq_d if case == "lyapunov_wen" else rd.dq
    model = rd.plant.model
    eps = 1e-6
    S = [0.5 * (_A(model, q + eps * v) - _A(model, q - eps * v)) / (2 * eps) for q, v in zip(rd.q, vel)]
    Kd = np.diag(np.broadcast_to(rd.gains["Kd"], (rd.q.shape[1],)).astype(float))
    lam = np.array([np.linalg.eigvalsh(Kd + sign * s)[0] for s in S])
    c = _wen(rd)
    assert c.holds and c.t_broken is None and lam.min() > 0
    shown = float(c.value.split()[3])
    assert shown == pytest.approx(lam.min(), rel=1e-3)  # printed to 4 significant digits
    assert c.name.startswith(("Kd + sym C(q, q_d')" if sign > 0 else "Kd - sym C(q, q')") + " positive definite")
    assert c.name.endswith(f"[14.{71 if sign > 0 else 72}])")
    other = "dq" if case == "lyapunov_wen" else "dq_d"  # the velocity the variant's C does not take
    kept = getattr(rd, other)
    setattr(rd, other, 3.0 * kept + 1.0)
    assert _wen(rd) == c  # unchanged
    setattr(rd, other, kept)
    need = np.array([-np.linalg.eigvalsh(sign * s)[0] for s in S])  # damping each instant needs
    assert need.max() > 0
    k = 0.5 * need.max()
    rd.gains = {**rd.gains, "Kd": np.full(rd.q.shape[1], k)}
    c = _wen(rd)
    first = int(np.argmax(need >= k))
    assert not c.holds and c.t_broken == pytest.approx(rd.t[first], abs=1e-12)
    assert float(c.value.split()[3]) == pytest.approx(k - need.max(), rel=1e-3)
    setattr(rd, other, 3.0 * kept + 1.0)  # broken: its smallest eigenvalue is the motion's, still not the other's
    assert _wen(rd) == c


def test_the_gravity_gradient_bound_from_pinocchios_derivative(logs, tmp_path, cache):
    """max ||dQ/dq||_2 over the seeded poses in the joint limits and the logged q_d(0), q(0),
    q(end), against pinocchio's analytic gravity derivative; the logged poses are exactly those
    three (a pose with a larger gradient elsewhere in the log is not one of them)."""
    from pathlib import Path

    import pinocchio as pin

    scen = Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity_desired.yaml"
    log, _ = run_scenario(Scenario.load(scen, ["duration=0.01"]), tmp_path, cache_dir=cache)
    rd = V.RunData(V.read_log(log))
    model = rd.plant.model
    data = model.createData()

    def grad(q):
        return float(np.linalg.norm(pin.computeGeneralizedGravityDerivatives(model, data, q), 2))

    rng = np.random.default_rng(0)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    assert np.isfinite(lo).all() and np.isfinite(hi).all()
    poses = [rng.uniform(lo, hi) for _ in range(300)] + [rd.q_d[0], rd.q[0], rd.q[-1]]
    assert gravity_jacobian_norm(rd.plant, rd.motion()) == pytest.approx(max(grad(q) for q in poses), rel=1e-6)
    upright, low = np.zeros(7), np.array([0.0, 1.5, 0.0, -0.1, 0.0, 1.6, 0.0])  # the upright arm: the largest
    assert grad(upright) > 3 * grad(low)
    a, b, c = low, low + 0.1, low - 0.2
    rd.q = np.array([a, upright, upright, b])
    rd.q_d = np.array([c, upright])
    assert gravity_jacobian_norm(rd.plant, rd.motion(), poses=0) == pytest.approx(max(grad(a), grad(b), grad(c)), rel=1e-6)


def test_the_adapted_entries_of_chi_by_mode(logs):
    """adapt 0: every entry of chi (10 inertial parameters per body, then the drives' 4 per joint),
    1: the last body's 10 only (the payload), 2: the 10 n inertial ones; no `adapt`: all."""
    rd = V.RunData(V.read_log(logs["adaptive_slotine_li"]))
    n = rd.plant.n
    k = 10 * n + 4 * n
    expected = {0: np.ones(k, bool), 1: np.r_[np.zeros(10 * (n - 1), bool), np.ones(10, bool), np.zeros(4 * n, bool)],
                2: np.r_[np.ones(10 * n, bool), np.zeros(4 * n, bool)]}
    for mode, mask in expected.items():
        rd.gains = {**rd.gains, "adapt": np.array(mode)}
        assert np.array_equal(rd._adapt_mask(k), mask), mode
    rd.gains = {key: v for key, v in rd.gains.items() if key != "adapt"}
    assert rd._adapt_mask(k).all()


def test_wens_damping_condition_is_that_of_71_and_72_and_craigs_accelerations_are_named(logs):
    """[14.71]/[14.72] need Kd + sym C > 0; [14.73] (feed-forward at the desired state) does not
    ask it. Craig's [14.84] needs measured accelerations: the condition says where they come from."""
    rd = V.RunData(V.read_log(logs["lyapunov_wen"]))
    for variant, name in ((71, "Kd + sym C(q, q_d') positive definite along the run (V_dot <= 0 of [14.71])"),
                          (72, "Kd - sym C(q, q') positive definite along the run (V_dot <= 0 of [14.72])"),
                          (73, None)):
        rd.gains = {**rd.gains, "variant": variant}
        assert [n for n in _named(rd) if "sym C" in n] == ([name] if name else []), variant
    rd = V.RunData(V.read_log(logs["adaptive_computed_torque"]))
    for acc, holds, value in ((1, True, "the plant's ddq"),
                              (0, False, "the law estimates them (filtered backward difference of q_dot)")):
        rd.gains = {**rd.gains, "acceleration": acc}
        c = _named(rd)["measured joint accelerations of [14.84]"]
        assert (c.holds, c.value) == (holds, value)
    c = _named(rd)["A_hat(q, chi_hat) positive definite, its inverse bounded ([14.84])"]
    lam = estimated_inertia_eigenvalues(rd.plant, rd.q, rd.motion().chi_hat)
    assert c.holds and c.t_broken is None and lam.min() > 1e-6 * np.abs(lam).max()
    assert c.value == f"smallest eigenvalue of A_hat along the run {lam.min():.3g} (largest {lam.max():.3g})"


def test_a_key_left_out_of_the_logged_gains_takes_the_laws_default(logs):
    """Wen without `variant` is [14.71]; Craig without `acceleration` estimates them (0, the law's
    default); pd_gravity without `gravity_at_desired` compensates Q(q) (no [14.56] condition)."""
    rd = V.RunData(V.read_log(logs["lyapunov_wen"]))
    rd.gains = {k: v for k, v in rd.gains.items() if k != "variant"}
    assert [n for n in _named(rd) if "sym C" in n] == [
        "Kd + sym C(q, q_d') positive definite along the run (V_dot <= 0 of [14.71])"]
    rd = V.RunData(V.read_log(logs["adaptive_computed_torque"]))
    rd.gains = {k: v for k, v in rd.gains.items() if k != "acceleration"}
    c = _named(rd)["measured joint accelerations of [14.84]"]
    assert not c.holds and c.value == "the law estimates them (filtered backward difference of q_dot)"
    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    rd.gains = {**rd.gains, "gravity_at_desired": np.array(1)}
    assert any(n.startswith("Kp_j > ||dQ/dq||") for n in _named(rd))
    rd.gains = {k: v for k, v in rd.gains.items() if k != "gravity_at_desired"}
    assert not any(n.startswith("Kp_j > ||dQ/dq||") for n in _named(rd))


def test_the_gravity_condition_is_strict(logs, monkeypatch):
    """[14.56] asks Kp_j > ||dQ/dq||: Kp equal to the norm does not meet it."""
    from mocosim.controllers import pd

    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    norm = 12.5
    monkeypatch.setattr(pd, "gravity_jacobian_norm", lambda model, s, poses=300: norm)
    for kp, holds in ((norm, False), (np.nextafter(norm, np.inf), True)):
        rd.gains = {**rd.gains, "gravity_at_desired": np.array(1), "Kp": np.array([kp, 2 * kp])}
        c = next(c for n, c in _named(rd).items() if n.startswith("Kp_j > ||dQ/dq||"))
        assert c.holds is holds and c.t_broken is None


def test_a_scalar_gamma_is_the_gain_of_every_adapted_parameter(logs):
    rd = V.RunData(V.read_log(logs["adaptive_slotine_li"]))
    for g, holds in ((np.array(5.0), True), (np.array(-5.0), False), (np.array([3.0]), True)):
        rd.gains = {**rd.gains, "gamma": g}
        c = _named(rd)["gamma > 0"]
        assert c.holds is holds and c.value == f"min gamma = {float(np.min(g)):.4g}"


@pytest.mark.parametrize("rows, first", [
    ([[1.0, 10.0], [2.0, 10.0], [1.0, 10.0]], None),           # well conditioned throughout
    ([[1.0, 10.0], [1e-5 - 1e-12, 10.0], [1.0, 10.0]], 1),      # below 1e-6 of the largest (10): singular
    ([[1.0, 10.0], [1.0, 10.0], [-0.5, 10.0]], 2),             # indefinite
    ([[2.0, 1e6], [1.0, 3.0], [2.0, 3.0]], 1),                 # 1.0 is exactly 1e-6 of the largest (1e6, a row before)
])
def test_craigs_inverse_bound_breaks_at_the_first_singular_estimate(logs, rows, first, monkeypatch):
    """A_hat(q, chi_hat) counts as singular where its smallest eigenvalue is <= 0 or <= 1e-6 of the
    largest eigenvalue seen along the run; the condition breaks at the first such sample."""
    rd = V.RunData(V.read_log(logs["adaptive_computed_torque"]))
    from mocosim.controllers import adaptive

    lam = np.array(rows)
    monkeypatch.setattr(adaptive, "estimated_inertia_eigenvalues", lambda model, q, chi_hat: lam)
    rd.t = np.array([0.0, 0.001, 0.002])
    c = _named(rd)["A_hat(q, chi_hat) positive definite, its inverse bounded ([14.84])"]
    assert c.holds is (first is None)
    assert c.t_broken == (None if first is None else rd.t[first])
    assert c.value == f"smallest eigenvalue of A_hat along the run {lam.min():.3g} (largest {lam.max():.3g})"


def test_wens_damping_condition_fails_at_a_zero_eigenvalue(logs):
    """[14.71] needs Kd + sym C(q, q_d') positive definite: at rest on the reference (q_d' = 0, so
    C = 0) a zero damping leaves the eigenvalue 0 exactly, which does not meet it."""
    rd = V.RunData(V.read_log(logs["lyapunov_wen"]))
    rd.dq_d = np.zeros_like(rd.dq_d)
    rd.gains = {**rd.gains, "variant": np.array(71), "Kd": np.zeros(rd.q.shape[1])}
    c = _wen(rd)
    assert not c.holds and c.t_broken == rd.t[0] and c.value == "its smallest eigenvalue 0 N m s/rad"
    rd.gains = {**rd.gains, "Kd": np.full(rd.q.shape[1], 1e-9)}
    assert _wen(rd).holds


def test_a_laws_condition_of_some_claims_is_seen_along_the_run_with_its_claims(logs, monkeypatch):
    """A law (a user's, say) whose condition is of some claims only and breaks part way: the Condition
    holds those claims, breaks at its first broken sample, and a condition of the setting (one value)
    has no time."""
    from mocosim.controllers.law import LawCondition

    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    k = len(rd.t)
    broken = np.zeros(k, int)
    broken[k // 2:] = 1  # (0 and 1: read as their truth)
    monkeypatch.setattr(rd.cls, "conditions", classmethod(lambda cls, m, g, s: [
        LawCondition("along", broken, "seen", ("converges",)), LawCondition("setting", False, "fine")]))
    along, setting = V.law_conditions(rd)
    assert (along.name, along.holds, along.value, along.checks) == ("along", False, "seen", ("converges",))
    assert along.t_broken == rd.t[k // 2] and k // 2 > 0
    assert (setting.holds, setting.t_broken, setting.checks) == (True, None, ())


def test_the_saturation_condition_breaks_at_its_first_saturating_sample(logs):
    """A limit that the commanded torque passes only after the start: broken at that sample, not at t = 0."""
    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    tau = np.abs(rd.tau_cmd)
    j = int(np.argmax(tau.max(axis=0)))
    peak = int(np.argmax(tau[:, j]))
    limit = 0.5 * (tau[0, j] + tau[peak, j]) if tau[peak, j] > tau[0, j] else None
    assert limit is not None, "the run's largest torque is at its start"
    sat = np.full(rd.plant.n, 1e9)
    sat[j] = limit
    rd.params["plant"]["tau_max"] = sat.tolist()
    first = int(np.flatnonzero(tau[:, j] > limit * (1 + 1e-12))[0])
    c = V.saturation_condition(rd)
    assert not c.holds and first > 0 and c.t_broken == rd.t[first]


def test_regulation_and_integral_action_are_conditions_of_their_claims_only(logs):
    """[14.11]-[14.16] and [14.30] are for a constant q_d: a reference that moves from sample 3 on breaks
    the regulation condition there, for the regulation claims alone, with how far it moved. The footnote
    of [14.24]: integral action is a condition of the computed-torque error equation, for the laws whose
    error follows [14.25] ([14.24], [14.30]) only; another law with a Ki (the PID's) has no such condition."""
    rd = V.RunData(V.read_log(logs["pd_gravity"]))
    assert rd.cls.regulation_claims and _named(rd)["regulation (q_d constant)"].holds
    q_d = np.array(rd.q_d, dtype=float)
    q_d[3:, 0] -= 0.25
    rd.q_d = q_d
    c = _named(rd)["regulation (q_d constant)"]
    assert (c.holds, c.value, c.t_broken, c.checks) == (False, "q_d moves by up to 0.25 rad", float(rd.t[3]),
                                                         rd.cls.regulation_claims)
    name = "no integral action (Ki = 0): [14.25] is the error equation of [14.24] without it"
    for law, log in sorted(logs.items()):
        rd = V.RunData(V.read_log(log))
        has = name in _named(rd)
        assert has == (rd.cls.error_scheme in ("tracking", "position")), law
        if has:
            c = _named(rd)[name]
            assert (c.holds, c.value, c.t_broken, c.checks) == (True, "max Ki = 0 1/s^3", None,
                                                                 ("error_dynamics", "exponential_rate")), law
            rd.gains = {**rd.gains, "Ki": np.array([0.0, -2.0] + [0.0] * (rd.plant.n - 2))}
            c = _named(rd)[name]
            assert (c.holds, c.value) == (False, "max Ki = 2 1/s^3"), law
    rd = V.RunData(V.read_log(logs["pd_gravity"]))  # (a law whose error is not [14.25]'s, given a Ki)
    rd.gains = {**rd.gains, "Ki": np.full(rd.plant.n, 2.0)}
    assert name not in _named(rd)
