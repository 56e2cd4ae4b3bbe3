"""The conditions the validator checks before judging a chapter claim (pipeline/validate.py,
`conditions`), law by law: exactly the gains each law's claims need positive, each one broken
by hand in a log's parameters, the [14.56] gravity condition at its edge, the adapted entries of
gamma only."""
import numpy as np
import pytest

from corpus import LAW_CASES, LAW_OF, scenario_doc
from pipeline import validate as V
from pipeline.run import run_scenario
from pipeline.scenario import Scenario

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
    norm = rd.gravity_jacobian_norm()
    assert norm > 10
    for kp, holds in ((norm * 1.001, True), (norm * 0.999, False)):
        rd.gains = {**rd.gains, "gravity_at_desired": np.array(1), "Kp": np.array([kp] + [2 * kp] * 6)}
        c = next(c for n, c in _named(rd).items() if n.startswith("Kp_j > ||dQ/dq||"))
        assert c.holds is holds and f"min Kp = {kp:.4g} N m/rad" in c.value and f"{norm:.4g}" in c.value
