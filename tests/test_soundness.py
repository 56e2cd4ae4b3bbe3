"""Verdicts you can trust: runs built to break fail their claims, runs built to hold pass them,
a run that ended early passes no whole-run claim, and the tolerances do not grow with a
divergence. Small robot (planar2), short runs."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from corpus import LAW_CASES, scenario_doc
from mocosim.pipeline.validation import checks as C
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.batch.margin import find_margin
from mocosim.pipeline.validation.margins import sampled_delay_margin, sampled_loop_matrix, sampled_stable
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import set_dotted
from mocosim.pipeline.validation.validate import WHOLE_RUN, validate_log

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _run(tmp, cache, doc):
    return run_scenario(Scenario(doc, "<test>"), tmp, cache_dir=cache)


def _verdicts(log):
    return {r.check: r for r in validate_log(log).results}


def ct_doc(omega=20.0, xi=1.0, latency="0ms", period="1ms", duration=3.0, e0=0.05, law="computed_torque",
           checks=None, **extra):
    doc = {"name": f"ct_{omega}_{xi}_{latency}_{period}", "robot": "planar2", "period": period, "duration": duration,
           "plant": {"q0": [0.3 + e0, 0.5 + e0]}, "controller": {"law": law, "omega": omega, "xi": xi},
           "trajectory": {"kind": "constant", "q_goal": [0.3, 0.5]},
           "latency": {"actuator": latency, "initial": "first"},
           "checks": checks or {"error_dynamics": {}, "exponential_rate": {},
                                "converges": {"eps": 1e-3, "t_settle": duration * 2 / 3}}}
    doc.update(extra)
    return doc


# ---- the corpus: every law with a stability claim, built to hold and built to break ----------
# laws whose chapter claims the corpus's runs cannot meet the conditions of: none (Craig's law
# [14.84] reads the plant's measured accelerations; with its estimate see the test below)
NOT_APPLICABLE: dict[str, str] = {}


@pytest.mark.parametrize("law", sorted(LAW_CASES))
def test_corpus_holds_inside_the_chapters_conditions(tmp_path, cache, law):
    log, res = _run(tmp_path, cache, scenario_doc(law, "holds"))
    assert res.completed
    v = _verdicts(log)
    for claim in LAW_CASES[law][3]:
        if law in NOT_APPLICABLE:
            assert v[claim].passed is None and NOT_APPLICABLE[law] in v[claim].detail
            assert "as run: pass" in v[claim].detail
        else:
            assert v[claim].passed is True, (law, claim, v[claim].detail)


@pytest.mark.parametrize("kind", ["breaks", "breaks_early"])
@pytest.mark.parametrize("law", sorted(LAW_CASES))
def test_corpus_breaks_every_claim_beyond_its_limits(tmp_path, cache, law, kind):
    log, res = _run(tmp_path, cache, scenario_doc(law, kind))
    v = _verdicts(log)
    for claim in LAW_CASES[law][3]:
        if law in NOT_APPLICABLE and res.completed:
            assert v[claim].passed is None and "as run: fail" in v[claim].detail
            continue
        assert v[claim].passed is False, (law, kind, claim, v[claim].detail)
    if res.completed:  # nothing ended early: each check saw the violation in the signals
        for claim in LAW_CASES[law][3]:
            assert "ended early" not in v[claim].detail


@pytest.mark.parametrize("law", ["adaptive_slotine_li", "adaptive_slotine_li_kp"])
def test_adaptive_block_b3_is_passive_and_a_sign_flipped_update_is_not(tmp_path, cache, law):
    """[14.102]: with the chapter's update chi_hat' = F^-1 Phi^T e_r the block B3 is passive; the
    same law with the update's sign flipped (gamma < 0, judged with the chapter's F) is not."""
    from mocosim.pipeline.validation import validate as V

    doc = scenario_doc(law, "holds", duration=2.0)
    doc["controller"]["estimate0"] = 1  # chi_hat(0) = 0: a parameter error to adapt away
    v = _verdicts(_run(tmp_path, cache, doc)[0])
    assert v["passivity"].passed and v["passivity"].values["beta"] > 0, v["passivity"].detail
    doc["name"] += "_flipped"
    doc["controller"]["gamma"] = -0.5
    log, _ = _run(tmp_path, cache, doc)
    rd = V.RunData(V.read_log(log))
    rd.gains["gamma"] = -rd.gains["gamma"]  # the block judged as the chapter writes it
    r = V._block_passivity({}, rd, rd.lyapunov(), str(log))
    assert r.passed is False, r.detail


def test_computed_torque_with_a_model_error_fails_its_exact_model_claim(tmp_path, cache):
    doc = ct_doc(duration=1.0)
    doc["trajectory"] = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0}
    doc["controller"]["model"] = {"param_error": 0.3}
    v = _verdicts(_run(tmp_path, cache, doc)[0])
    assert v["error_dynamics"].passed is False


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(law=st.sampled_from(sorted(LAW_CASES)), bound=st.floats(0.005, 0.2), kind=st.sampled_from(["holds", "breaks"]))
def test_property_a_run_that_ended_on_a_guard_passes_no_stability_claim(tmp_path_factory, cache, law, bound, kind):
    doc = scenario_doc(law, kind, duration=1.0)
    doc["guards"] = {"plant.dq": bound}  # rad/s: the first motion trips it, at a drawn instant
    log, res = _run(tmp_path_factory.mktemp("guard"), cache, doc)
    assert res.status == "ended_early" and "diverged" in res.reason
    rep = validate_log(log)
    assert not rep.passed
    for r in rep.results:
        if r.check in WHOLE_RUN:
            assert r.passed is False, (law, r.check, r.detail)


# ---- the examples ------------------------------------------------------------------
def test_pd_gravity_with_gains_too_high_for_the_period_fails_and_reports_one_figure(tmp_path, cache):
    """panda, omega = 80 at 0 ms (the latency sweep's corner): the sampled loop diverges at once;
    the Lyapunov checks fail, and the summary's worst V increase is the check's own figure."""
    sc = Scenario.load("scenarios/panda_pd_gravity_tuned.yaml",
                       ["duration=0.3", "controller.omega=80", "latency.initial=first"])
    log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    rep = validate_log(log)
    v = {r.check: r for r in rep.results}
    assert v["lyapunov_nonincreasing"].passed is False and v["vdot_bound"].passed is False
    assert v["converges"].passed is False
    worst = v["lyapunov_nonincreasing"].values["worst_increase"]
    assert rep.metrics["worst_V_increase"] == worst
    # the allowance is a priori: the same whatever the run did after t = 0
    assert v["lyapunov_nonincreasing"].values["budget"] < 1e-2 * worst


def test_computed_torque_beyond_its_delay_margin_fails_error_dynamics(tmp_path, cache):
    """planar2, omega = 50, 13 ms on the torque path (margin 12.46 ms)."""
    assert sampled_delay_margin(2500.0, 100.0, 1e-3) < 0.013
    v = _verdicts(_run(tmp_path, cache, ct_doc(omega=50, latency="13ms", duration=2.0))[0])
    for claim in ("error_dynamics", "exponential_rate", "converges"):
        assert v[claim].passed is False, v[claim].detail


def test_exponential_rate_fails_on_a_growing_oscillation(tmp_path, cache):
    """omega = 10 at 65 ms (margin 64.2 ms): |e| crosses zero early (the old fit stopped there and
    found 10.4 1/s); the envelope does not decay at the claimed rate, and grows at the end."""
    log, res = _run(tmp_path, cache, ct_doc(omega=10, latency="65ms", duration=3.0, checks={"exponential_rate": {}}))
    assert res.completed
    r = _verdicts(log)["exponential_rate"]
    assert r.passed is False and r.values["rate"] < 1.0, r.detail
    strict = _verdicts(_run(tmp_path, cache, ct_doc(omega=10, latency="65ms", duration=3.0,
                                                    checks={"exponential_rate": {"rate": 0.0}}))[0])
    assert strict["exponential_rate"].passed is False and "grows" in strict["exponential_rate"].detail


def test_a_run_that_diverged_and_ended_before_t_settle_has_not_converged(tmp_path, cache):
    doc = ct_doc(omega=50, latency="30ms", duration=3.0,
                 checks={"converges": {"eps": 1e-3, "t_settle": 2.5}})
    log, res = _run(tmp_path, cache, doc)
    assert res.status == "ended_early" and res.t_end_ns < 2.5e9
    r = _verdicts(log)["converges"]
    assert r.passed is False and "ended early" in r.detail


def test_tolerances_do_not_grow_with_the_divergence():
    """A check's allowance must not come from the run's own growth: the same early samples
    followed by a divergence get the same tolerance and a failure."""
    t = np.linspace(0, 1, 1001)
    V = np.exp(-5 * t)
    diverged = V.copy()
    diverged[500:] = V[500] * np.exp(20 * (t[500:] - t[500]))
    budget = 1e-3 * V[0]
    assert C.lyapunov_nonincreasing(t, V, 0.0, budget).passed
    r = C.lyapunov_nonincreasing(t, diverged, np.full(1000, 1e9), budget)  # a huge per-step allowance
    assert r.passed is False and r.values["budget"] == budget
    # a slow creep: every step within its per-step allowance, the total beyond the budget
    creep = V[0] + 2e-6 * np.arange(1001)
    r = C.lyapunov_nonincreasing(t, creep, 3e-6, budget)
    assert r.passed is False and r.values["fraction_violating"] == 0.0 and r.values["total_increase"] > budget


# ---- the computed-torque margin, swept and bisected ------------------------------------------
TRIPLES = [(20.0, 1.0, "1ms"), (40.0, 0.7, "1ms"), (15.0, 1.5, "2ms")]


@pytest.mark.parametrize("omega, xi, period", TRIPLES)
def test_computed_torque_sweep_around_its_analytic_margin(tmp_path, cache, omega, xi, period):
    h = float(period[:-2]) * 1e-3
    L = sampled_delay_margin(omega ** 2, 2 * xi * omega, h)
    below = _verdicts(_run(tmp_path, cache, ct_doc(omega, xi, f"{0.5 * L * 1e3:.3f}ms", period, duration=6.0,
                                                   checks={"converges": {"eps": 2e-3, "t_settle": 5.0}}))[0])
    assert below["converges"].passed, below["converges"].detail
    above = _verdicts(_run(tmp_path, cache, ct_doc(omega, xi, f"{1.25 * L * 1e3:.3f}ms", period, duration=3.0))[0])
    for claim in ("converges", "exponential_rate", "error_dynamics"):
        assert above[claim].passed is False, (claim, above[claim].detail)


@pytest.mark.parametrize("omega, xi, period", TRIPLES)
def test_margin_finds_the_computed_torque_delay_margin(tmp_path, cache, omega, xi, period):
    """Bisection on latency.actuator for the flip of a decay claim, within one resolution step
    of the sampled loop's exact margin."""
    h = float(period[:-2]) * 1e-3
    L = sampled_delay_margin(omega ** 2, 2 * xi * omega, h)
    scen = tmp_path / "ct.yaml"
    import yaml
    scen.write_text(yaml.safe_dump(ct_doc(omega, xi, "0ms", period, duration=5.0,
                                          checks={"exponential_rate": {"rate": 0.02}})))
    r = find_margin(scen, "latency.actuator", "exponential_rate", "0ms", f"{2 * L * 1e3:.3f}ms", "0.5ms",
                    out_dir=tmp_path / "m", cache_dir=cache)
    assert r.flipped and r.verdict_lo == "pass" and r.verdict_hi == "fail"
    assert r.hi - r.lo <= 0.5e6
    assert r.predicted == pytest.approx(L * 1e9)
    assert abs(r.boundary - L * 1e9) <= 0.5e6, (r.boundary, L)
    assert len(list((tmp_path / "m").glob("*.mcap"))) == len(r.probes)


def test_margin_cli(tmp_path, cache, monkeypatch):
    import yaml
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    scen = tmp_path / "ct.yaml"
    scen.write_text(yaml.safe_dump(ct_doc(20, 1, "0ms", "1ms", duration=4.0, checks={"exponential_rate": {"rate": 0.02}})))
    r = CliRunner().invoke(main, ["margin", str(scen), "--vary", "latency.actuator", "--claim", "exponential_rate",
                                  "--lo", "20ms", "--hi", "40ms", "--resolution", "1ms", "-o", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    import re
    found = float(re.search(r"boundary ([0-9.]+) ms", r.output).group(1))
    assert "predicted: 31.87 ms" in r.output and abs(found - 31.87) <= 1.0
    r = CliRunner().invoke(main, ["margin", str(scen), "--vary", "latency.actuator", "--claim", "converged"])
    assert r.exit_code == 2 and "did you mean 'converges'" in r.output


def test_sampled_loop_matrix_is_the_masters_loop():
    """Integer delays: the same spectrum as margins.sampled_stable; the continuous-time
    estimate agrees with the exact sampled margin within a tenth of a period."""
    for d in range(4):
        for kp, kd in ((400.0, 40.0), (2500.0, 100.0)):
            M = sampled_loop_matrix(kp, kd, 1e-3, d * 1e-3)
            assert (np.max(np.abs(np.linalg.eigvals(M))) < 1.0) == sampled_stable(kp, kd, 1e-3, d)
    from mocosim.pipeline.validation.margins import delay_margin_omega
    for w in (10.0, 20.0, 40.0, 80.0):
        assert abs(sampled_delay_margin(w * w, 2 * w, 1e-3) - delay_margin_omega(w, 1.0, 1e-3)) < 1e-4


def test_fractional_latency_double_integrator_matches_the_lifted_matrix(cache):
    """The master with 2.5 ms on the command of a double integrator under PD, against powers of
    sampled_loop_matrix (a second implementation of the same sampled loop)."""
    import units
    from mocosim.fmus.slave import build_block_fmu
    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.cosim.system import Connection, System, Unit

    from test_master import MS, Trace

    us = [Unit("plant", build_block_fmu(units.DoubleIntegrator, None, cache)),
          Unit("ctrl", build_block_fmu(units.PD, None, cache))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", latency_ns=2_500_000)]
    tr = Trace()
    assert Master(System(MS, 100 * MS, tuple(us), tuple(conns)), cache).run([tr]).completed
    _, x = tr.series("plant", "x")
    M = sampled_loop_matrix(100.0, 20.0, 1e-3, 2.5e-3)
    z = np.zeros(M.shape[0])
    z[0] = 1.0  # from rest at x = 1, nothing in flight (start value 0)
    ref = []
    for _ in range(101):
        ref.append(z[0])
        z = M @ z
    assert np.allclose(x, ref, atol=1e-12, rtol=0)


# ---- bad scenarios, resumed logs ----------------------------------------------------------------
@pytest.mark.parametrize("sets, key, words", [
    (["duration=0"], "duration", "> 0"),
    (["duration=0.0005"], "duration", "shorter than the period"),
    (["latency.actuator=5"], "latency.actuator", "not shorter than the run"),
    (["controller.omega=40"], "controller.omega", "not both"),
])
def test_bad_scenarios_are_refused_naming_the_key(tmp_path, sets, key, words):
    with pytest.raises(UserError) as exc:
        Scenario.load("scenarios/panda_pd_gravity.yaml", sets)
    assert exc.value.key == key and words in str(exc.value)
    r = CliRunner().invoke(main, ["run", "scenarios/panda_pd_gravity.yaml", "-o", str(tmp_path)]
                           + [a for s in sets for a in ("--set", s)])
    assert r.exit_code == 2 and key in r.output and "Traceback" not in r.output


def test_shipped_scenarios_and_batches_load():
    from pathlib import Path

    from mocosim.pipeline.batch.sweep import expand
    for p in sorted(Path("scenarios").glob("*.yaml")):
        if p.name == "suite.yaml":
            continue
        if p.name.startswith("batch_"):
            for job in expand(p)[1]:
                Scenario.load(job.base, dict(job.overrides))
        else:
            Scenario.load(p)


def test_a_resumed_log_says_which_claims_it_cannot_judge(tmp_path, cache):
    doc = ct_doc(omega=20, duration=2.0)
    sc = Scenario(doc, str(tmp_path / "ct.yaml"))
    whole, _ = run_scenario(sc, tmp_path / "a", cache_dir=cache, checkpoint_every_ns=1_000_000_000)
    ck = json.loads(whole.with_suffix(".ckpt.json").read_text())
    part, res = run_scenario(sc, tmp_path / "b", cache_dir=cache, resume=ck)
    assert res.completed
    full, rest = _verdicts(whole), _verdicts(part)
    assert full["error_dynamics"].passed and full["exponential_rate"].passed
    for claim in ("error_dynamics", "exponential_rate", "bounded"):
        assert rest[claim].passed is None and "resumes a run at t = 1 s" in rest[claim].detail
    # converges only looks after t_settle (1.33 s, inside the resumed part): the same verdict
    assert rest["converges"].passed == full["converges"].passed is True
    assert rest["converges"].values == full["converges"].values


def test_ended_early_runs_with_nan_fail_cleanly():
    t = np.linspace(0, 1, 11)
    e = np.full((11, 2), 0.1)
    e[7:] = np.nan
    assert C.converges(t, e, 1e-2, 0.5).passed is False
    assert C.exponential_rate(t, e, 1.0).passed is False
    assert C.error_dynamics(t, e, np.zeros_like(e), np.array([4.0, 4.0]), np.array([4.0, 4.0]), 1.0).passed is False
    assert C.lyapunov_nonincreasing(t, np.r_[np.ones(7), [np.nan] * 4], 0.0, 1.0).passed is False
    assert C.vdot_bound(t, np.r_[np.ones(7), [np.nan] * 4], np.zeros(11), 0.0, 1.0).passed is False


def test_claims_reference_matches_the_code_and_defaults_are_the_chapters_claims():
    from pathlib import Path

    from mocosim.controllers.registry import BUILTIN_LAWS as LAWS
    from mocosim.pipeline.validation.claims import CHAPTER, OPT_IN, provenance, reference

    assert Path("docs/claims.md").read_text() == reference(), \
        "regenerate: python -m mocosim.pipeline.validation.claims > docs/claims.md"
    for name, cls in LAWS.items():
        # a law's default checks: exactly its chapter claims but the opt-in ones, plus the model's condition `bounded`
        assert set(cls.claims) - {"bounded"} == set(CHAPTER[name]) - set(OPT_IN.get(name, {})), name
        assert "bounded" in cls.claims, name
        for check in cls.claims:
            assert provenance(name, check).startswith(("chapter", "condition", "project derivation")), (name, check)
    assert OPT_IN == {"lyapunov_wen": OPT_IN["lyapunov_wen"]} and set(OPT_IN["lyapunov_wen"]) == {"exponential_rate"}
    assert provenance("lyapunov_wen", "vdot_bound") == "project derivation [14.71]-[14.72]"
    assert provenance("pid", "converges") == "project expectation"
    assert provenance("passivity_reference_velocity", "vdot_bound") == "chapter [14.69]-[14.70]"


def test_reports_label_each_check_with_its_provenance(tmp_path, cache):
    doc = scenario_doc("pd_gravity", "holds", duration=1.0)
    doc["checks"]["energy_balance"] = {}
    doc["checks"]["no_overshoot"] = {}
    rep = validate_log(_run(tmp_path, cache, doc)[0])
    src = {r.check: r.source for r in rep.results}
    assert src["lyapunov_nonincreasing"] == "chapter [14.11]-[14.16]" and src["bounded"] == "condition [14.1]"
    assert src["energy_balance"] == "robot [14.44]-[14.45]" and src["no_overshoot"] == "project expectation"
    from mocosim.pipeline.validation.validate import to_json
    assert json.loads(to_json([rep]))[0]["checks"][0]["provenance"].startswith("chapter")


def test_a_claim_whose_condition_the_run_violates_is_not_applicable_never_a_pass(tmp_path, cache):
    """[14.56] needs Kp_j > ||dQ/dq|| (66.8 N m/rad on the panda's workspace): with the wrist at
    Kp = 20 the claims are 'not applicable', whatever the run did; the shipped scenario meets it."""
    bad = Scenario.load("scenarios/panda_pd_gravity_desired.yaml",
                        ["duration=1.0", "controller.Kp=[300, 250, 300, 250, 40, 40, 20]", "name=desired_low_kp"])
    rep = validate_log(run_scenario(bad, tmp_path, cache_dir=cache)[0])
    v = {r.check: r for r in rep.results}
    for claim in ("lyapunov_nonincreasing", "vdot_bound", "converges"):
        assert v[claim].passed is None and v[claim].source == "chapter [14.55]-[14.56]"
        assert "not applicable (condition Kp_j > ||dQ/dq||" in v[claim].detail and "min Kp = 20" in v[claim].detail
        assert "max ||dQ/dq|| = 66.78 N m/rad" in v[claim].detail  # the figure the scenario's comment quotes
    assert v["bounded"].passed is not None  # the model's condition itself is still judged
    good = Scenario.load("scenarios/panda_pd_gravity_desired.yaml", ["duration=1.0"])
    v = {r.check: r for r in validate_log(run_scenario(good, tmp_path, cache_dir=cache)[0]).results}
    assert v["lyapunov_nonincreasing"].passed is True and v["vdot_bound"].passed is True


def test_gains_that_are_not_positive_make_the_claims_not_applicable(tmp_path, cache):
    doc = scenario_doc("passivity_reference_velocity", "holds", duration=0.5)
    doc["controller"]["Lambda"] = -1.0
    v = _verdicts(_run(tmp_path, cache, doc)[0])
    assert v["lyapunov_nonincreasing"].passed is None and "condition Lambda > 0 violated" in v["lyapunov_nonincreasing"].detail


@pytest.mark.parametrize("setting, condition", [
    ({"controller.acceleration": 0}, "measured joint accelerations of [14.84] violated"),
    ({"controller.gamma": 5.0, "duration": 4.0}, "A_hat(q, chi_hat) positive definite"),
])
def test_craigs_claims_are_not_applicable_off_their_conditions(tmp_path, cache, setting, condition):
    """[14.85] needs the measured accelerations and a bounded A_hat^-1: with the law's estimate
    (the backward difference), or a gain that drives A_hat(q, chi_hat) singular, the claims are
    'not applicable', never a pass, whatever the run did."""
    doc = yaml.safe_load((SCEN / "planar2_adaptive_computed_torque.yaml").read_text())
    for key, value in setting.items():
        set_dotted(doc, key, value)
    log, res = _run(tmp_path, cache, doc)
    v = _verdicts(log)
    for claim in ("lyapunov_nonincreasing", "vdot_bound", "converges"):
        assert v[claim].passed is None and "not applicable" in v[claim].detail and condition in v[claim].detail
        assert "as run:" in v[claim].detail


def test_craigs_lyapunov_function_holds_with_measured_accelerations_and_breaks_under_latency(tmp_path, cache):
    """[14.81] V = x^T P x + chi~^T F chi~ with V_dot = -x^T x [14.85], the shipped scenario (measured
    accelerations, A_hat positive definite along the run) within the a priori budget; 3 ms on the
    torque path (from the first command on) breaks both, after the start."""
    doc = yaml.safe_load((SCEN / "planar2_adaptive_computed_torque.yaml").read_text())
    log, _ = _run(tmp_path, cache, doc)
    v = _verdicts(log)
    assert all(v[c].passed for c in ("lyapunov_nonincreasing", "vdot_bound", "converges", "bounded"))
    set_dotted(doc, "latency", {"actuator": "3ms", "initial": "first"})
    log, _ = _run(tmp_path / "late", cache, doc)
    v = _verdicts(log)
    assert v["lyapunov_nonincreasing"].passed is False and v["vdot_bound"].passed is False
    assert v["lyapunov_nonincreasing"].t_first > 0.5


def test_a_condition_that_breaks_along_the_run_does_not_excuse_what_failed_before(tmp_path, cache):
    """60 ms on Craig's torque path: V grows first (the delay), A_hat(q, chi_hat) turns indefinite
    later as the estimates run away; the claims stay failures, with both times in the detail."""
    log, res = _run(tmp_path, cache, scenario_doc("adaptive_computed_torque", "breaks_early"))
    assert res.completed
    v = _verdicts(log)
    r = v["lyapunov_nonincreasing"]
    assert r.passed is False and "it failed before the conditions broke, at t = " in r.detail
    assert "A_hat(q, chi_hat) positive definite" in r.detail


@pytest.mark.parametrize("variant", [71, 72])
def test_wens_lyapunov_function_needs_its_coriolis_term_and_its_damping_condition(tmp_path, cache, variant):
    """V = 1/2 e'^T A e' + 1/2 e^T Kp e under [14.71] / [14.72]: from an offset on a fast reference,
    V_dot as derived (with -e'^T C(q, q_d') e' or +e'^T C(q, q') e', C by pinocchio) matches the
    run within the a priori tolerance, and V_dot without the Coriolis term does not. With a
    damping too small for the reference (Kd + sym C(q, q_d') or Kd - sym C(q, q') indefinite) the
    claims are not applicable."""
    from mocosim.pipeline.validation import validate as V

    doc = scenario_doc("lyapunov_wen", "holds", duration=1.0)
    doc["controller"]["variant"] = variant
    doc["trajectory"] = {"kind": "sines", "amplitude": [[1.0, 1.5], [0, 0], [0, 0]], "omega": 4.0,
                         "q_offset": [0.3, 0.5]}
    log, _ = _run(tmp_path, cache, doc)
    rd = V.RunData(V.read_log(log))
    assert all(c.holds for c in V.conditions(rd))
    lyap = rd.lyapunov()
    ok = V._run_check("vdot_bound", {}, rd, lyap, rd.e, "<t>")
    assert ok.passed is True and V._run_check("lyapunov_nonincreasing", {}, rd, lyap, rd.e, "<t>").passed is True
    Vv, Vdot, y, extra, eq = lyap
    bare = -np.einsum("ki,i,ki->k", rd.de, rd.gains["Kd"], rd.de)
    assert np.abs(Vdot - bare).max() > 0.02 * np.abs(bare).max()  # the Coriolis term is not negligible here
    wrong = V._run_check("vdot_bound", {}, rd, (Vv, bare, y, extra, eq), rd.e, "<t>")
    assert wrong.passed is False
    doc["controller"]["Kd"] = [0.5, 0.2]
    log, _ = _run(tmp_path / "weak", cache, doc)
    v = _verdicts(log)
    assert v["lyapunov_nonincreasing"].passed is None and "positive definite along the run" in \
        v["lyapunov_nonincreasing"].detail


TASK_OFFSET = {"trajectory.q_start": "home", "plant.q0": [0.03, -0.755398, 0.0, -2.326194, 0.0, 1.570796, 0.785398]}


@pytest.mark.parametrize("setting, holds", [
    (TASK_OFFSET, True),                                               # from 9 mm off: the decay itself
    ({**TASK_OFFSET, "controller.model.param_error": 0.1}, False),     # [14.36] needs the exact model
    ({}, True),                                                        # on the line: the hold's bound is small
    ({"latency.actuator": "5ms", "latency.initial": "first"}, False),  # ... and 5 ms exceed it
])
def test_task_space_error_dynamics_of_the_position(tmp_path, cache, setting, holds):
    """[14.36] e_x'' + Kd e_x' + Kp e_x = 0 for the position part of the panda's task error,
    computed by the validator from the plant's kinematics (not the law's outputs), within the
    hold's a priori bound (2 max dw L1 = 8% of |e(0)| at omega = 20 rad/s, h = 1 ms)."""
    doc = yaml.safe_load((SCEN / "panda_task_computed_torque.yaml").read_text())
    for key, value in {"duration": 1.0, **setting}.items():
        set_dotted(doc, key, value)
    log, res = _run(tmp_path, cache, doc)
    assert res.completed
    v = _verdicts(log)
    r = v["error_dynamics"]
    assert r.passed is holds, r.detail
    assert r.unit == "m" and "[14.36] (position)" in r.detail
    assert v["exponential_rate"].passed is holds and v["exponential_rate"].unit in ("m", "1/s")
    dev = r.values["max_deviation"]
    assert (dev < 0.5 * (r.margin + dev)) if holds else dev > r.margin + dev  # inside / outside


@pytest.mark.parametrize("null_space, holds", [({}, True), ({"controller.Kn": 0, "controller.Dn": 0}, False)])
def test_the_redundant_arms_self_motion_dies_out_only_with_the_null_space_term(tmp_path, cache, null_space, holds):
    """The NOTE under [14.36]: the panda's self motion (I - J^+ J) q_dot, from the validator's
    Moore-Penrose inverse and checked here against the SVD's null-space basis N N^T q_dot, dies
    out after the move with the law's null-space term, and persists without it."""
    from mocosim.pipeline.validation import validate as V

    doc = yaml.safe_load((SCEN / "panda_task_computed_torque.yaml").read_text())
    for key, value in null_space.items():
        set_dotted(doc, key, value)
    log, _ = _run(tmp_path, cache, doc)
    rep = V.validate_log(log)
    r = next(c for c in rep.results if c.check == "null_space_motion")
    assert r.passed is holds and r.unit == "rad/s", r.detail
    rd = V.RunData(V.read_log(log))
    t, vmax = rep.derived["self_motion"]
    for k in range(0, len(t), 400):
        J = rd.plant.jacobian(rd.q[k])
        _, sv, Vt = np.linalg.svd(J)
        N = Vt[int(np.sum(sv > 1e-10)):].T
        assert np.abs(N @ N.T @ rd.dq[k]).max() == pytest.approx(vmax[k], abs=1e-9)
    late = t >= 3.0
    assert bool(vmax[late].max() < 1e-2) is holds and vmax[(t > 0.5) & (t < 1.5)].max() > 1e-3  # it moved


def test_null_space_motion_is_not_judged_on_a_non_redundant_arm(tmp_path, cache):
    from mocosim.pipeline.validation import validate as V

    doc = scenario_doc("pd_gravity", "holds", duration=0.1)
    doc["checks"] = {"null_space_motion": {}}
    log, _ = _run(tmp_path, cache, doc)
    r = next(c for c in V.validate_log(log).results if c.check == "null_space_motion")
    assert r.passed is None and "no null space" in r.detail


# the equations the chapter labels: [14.1]-[14.106]; in the copy this project was written from the
# filtered law after [14.66] carries no label (it is [14.67] by its place between [14.66] and
# [14.68]), and no equation is labelled [14.17]: the paragraph after [14.16] (La Salle's argument)
# has no number
CHAPTER_LABELS = set(range(1, 107)) - {17}


def test_every_equation_a_claim_cites_is_one_the_chapter_labels():
    import re

    from mocosim.pipeline.validation.claims import BOUNDED, CHAPTER, ROBOT, VARIANTS

    claims = {c for law in CHAPTER.values() for c in law.values()} | {BOUNDED} | set(ROBOT.values()) | \
        {c for v in VARIANTS.values() for c in v.values()}
    for c in claims:
        cited = [int(n) for n in re.findall(r"\[14\.(\d+)\]", c.where + " " + c.says + " " + c.conditions)]
        assert cited and set(cited) <= CHAPTER_LABELS, (c.where, cited)
        ends = [int(n) for n in re.findall(r"\[14\.(\d+)\]", c.where)]
        assert ends == sorted(ends), c.where
    derived = {c.where for c in claims if c.derived}
    assert derived == {"[14.71]-[14.72]"}  # Wen's Lyapunov functions are this project's derivation
