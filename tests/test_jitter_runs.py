"""Runs under random delays beside the analysis (pipeline/validation/jitter.py): computed torque on
the two-link arm (the shipped scenario's regulation from a 0.05 rad offset, 3 s, exact model), its
actuator delays drawn i.i.d. uniform over [0, high] per sample, for three (omega, xi, h).

A run is one sample path: it converges where the top Lyapunov exponent of the random loop is below 0
(almost-sure stability), which the mean-square boundary (the expected energy) never exceeds. For
light damping the two nearly coincide; at xi = 0.7 the almost-sure one lies 23 % beyond: runs there
converge although the expected energy grows. So: below the mean-square boundary every seed converges;
above the almost-sure one most diverge; `mocosim margin --seeds` finds the runs' boundary (the median
over seeds) within 5 % of the almost-sure prediction."""
from pathlib import Path

import pytest

from mocosim.pipeline.batch.margin import find_margins, predicted_jitter_boundary
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import jitter as J
from mocosim.pipeline.validation.validate import validate_log

SCEN = Path(__file__).resolve().parent.parent / "scenarios" / "planar2_computed_torque.yaml"
TRIPLES = [(800.0, 0.3, "1ms", 1e-3), (1000.0, 0.7, "1ms", 1e-3), (300.0, 0.3, "2ms", 2e-3)]


def _sets(omega, xi, period, high_ms):
    return [f"controller.omega={omega}", f"controller.xi={xi}", f"period={period}",
            f"latency.actuator={{dist: uniform, low: 0ms, high: {high_ms:.6f}ms}}",
            "checks={converges: {eps: 1.0e-3, t_settle: 2.0}}"]


def _verdicts(tmp_path, cache, sets, seeds=10):
    out = []
    for seed in range(seeds):
        log, res = run_scenario(Scenario.load(SCEN, sets + [f"seed={seed}"]), tmp_path, cache_dir=cache)
        r = next(c for c in validate_log(log).results if c.check == "converges")
        out.append("pass" if r.passed else "diverged" if not res.completed else "fail")
    return out


@pytest.mark.parametrize("omega, xi, period, h", TRIPLES)
def test_runs_converge_below_the_mean_square_boundary_and_diverge_beyond_the_almost_sure_one(
        tmp_path, cache, omega, xi, period, h):
    Kp, Kd = omega * omega, 2 * xi * omega
    ms = J.mean_square_jitter_margin(Kp, Kd, h, 0.0, h / 1000)
    a_s = J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, h / 1000)
    assert 0 < ms <= a_s < h  # mean-square stability implies almost-sure
    below = _verdicts(tmp_path / "below", cache, _sets(omega, xi, period, 0.9 * ms * 1e3))
    assert below == ["pass"] * 10, below
    above = _verdicts(tmp_path / "above", cache, _sets(omega, xi, period, 1.15 * a_s * 1e3))
    assert above.count("pass") <= 2 and above.count("diverged") >= 5, above


@pytest.mark.parametrize("omega, xi, period, h", TRIPLES)
def test_margin_over_seeds_finds_the_almost_sure_boundary_within_5_percent(tmp_path, cache, omega, xi, period, h):
    sets = _sets(omega, xi, period, 0.3 * h * 1e3)
    predicted, how = predicted_jitter_boundary(Scenario.load(SCEN, sets))
    Kp, Kd = omega * omega, 2 * xi * omega
    assert predicted == pytest.approx(J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, h / 1000) * 1e9, abs=1)
    assert f"mean-square stable (the expected energy decays) up to " \
           f"{J.mean_square_jitter_margin(Kp, Kd, h, 0.0, h / 1000) * 1e3:.4g} ms" in how
    lo, hi = f"{0.75 * predicted}ns", f"{1.25 * predicted}ns"
    found = find_margins(SCEN, "latency.actuator.high", "converges", lo, hi, f"{0.01 * predicted}ns", sets,
                         tmp_path, seeds=5, cache_dir=cache)
    assert all(r.flipped and r.verdict_lo == "pass" for r in found)
    assert found[0].predicted == predicted
    boundaries = sorted(r.boundary for r in found)
    assert boundaries[2] == pytest.approx(predicted, rel=0.05), boundaries
