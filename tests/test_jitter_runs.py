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

import numpy as np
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
    assert f"stable for every delay sequence within [low, high] up to " \
           f"{J.worst_case_jitter_margin(Kp, Kd, h, 0.0, h / 1000) * 1e3:.4g} ms" in how
    lo, hi = f"{0.75 * predicted}ns", f"{1.25 * predicted}ns"
    found = find_margins(SCEN, "latency.actuator.high", "converges", lo, hi, f"{0.01 * predicted}ns", sets,
                         tmp_path, seeds=5, cache_dir=cache)
    assert all(r.flipped and r.verdict_lo == "pass" for r in found)
    assert found[0].predicted == predicted
    boundaries = sorted(r.boundary for r in found)
    assert boundaries[2] == pytest.approx(predicted, rel=0.05), boundaries


def _run_converges(tmp_path, cache, sets):
    log, res = run_scenario(Scenario.load(SCEN, sets), tmp_path, cache_dir=cache)
    r = next(c for c in validate_log(log).results if c.check == "converges")
    return "pass" if r.passed else "diverged" if not res.completed else "fail"


def test_delays_jumping_within_a_range_of_stable_constant_delays_destabilise_the_run(tmp_path, cache):
    """The worked example of docs/timing.md: omega = 1000, xi = 0.7, h = 1 ms. A constant delay of 0
    or of 0.297 ms (below the 0.3003 ms margin) converges; the delay alternating between the two, a
    trace, diverges, as its product's growth of 1.046 per period predicts."""
    base = ["controller.omega=1000", "controller.xi=0.7", "checks={converges: {eps: 1.0e-3, t_settle: 2.0}}"]
    rate, seq = J.worst_switching(1e6, 1400.0, 1e-3, 0.0, 0.297e-3)
    assert rate > 1.04 and seq == (0.0, 0.297e-3)
    for fixed in ("0ms", "0.297ms"):
        assert _run_converges(tmp_path / fixed, cache, base + [f"latency.actuator={fixed}"]) == "pass"
    jumping = base + ["latency.actuator={dist: trace, trace: [0ms, 0.297ms]}"]
    assert _run_converges(tmp_path / "jumping", cache, jumping) == "diverged"


@pytest.mark.parametrize("omega, xi, period, h", TRIPLES)
def test_no_run_is_unstable_below_the_worst_case_jitter_margin(tmp_path, cache, omega, xi, period, h):
    """Below worst_case_jitter_margin every delay sequence keeps the loop stable: random delays over
    [0, J] on 5 seeds and the fastest-growing periodic sequence worst_switching finds within [0, J],
    replayed as a trace, all converge."""
    Kp, Kd = omega * omega, 2 * xi * omega
    wc = J.worst_case_jitter_margin(Kp, Kd, h, 0.0, h / 1000)
    assert wc > 0
    sets = _sets(omega, xi, period, wc * 1e3)
    assert _verdicts(tmp_path / "random", cache, sets, seeds=5) == ["pass"] * 5
    _, seq = J.worst_switching(Kp, Kd, h, 0.0, wc)
    trace = ", ".join(f"{t * 1e9:.0f}ns" for t in seq)
    sets[3] = f"latency.actuator={{dist: trace, trace: [{trace}]}}"
    assert _run_converges(tmp_path / "worst", cache, sets) == "pass"


def test_the_shipped_jitter_and_loss_sweep_agrees_with_both_boundaries(tmp_path, cache):
    """scenarios/batch_jitter_loss_map.yaml (the highest delay against the loss probability): every run
    well inside the mean-square boundary converges, every run well beyond the almost-sure one fails, and
    the stability map draws both boundaries (matplotlib's lines read back)."""
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mocosim.pipeline.batch import report as R
    from mocosim.pipeline.batch.batch import run_batch

    batch = SCEN.parent / "batch_jitter_loss_map.yaml"
    _, jobs, _ = run_batch(batch, tmp_path, n_jobs=2, cache_dir=cache, quiet=True)
    Kp, Kd, h = 800.0 ** 2, 480.0, 1e-3
    rows = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert len(rows) == 24
    bounds = {p: (J.mean_square_jitter_margin(Kp, Kd, h, 0.0, h / 1000, p),
                  J.almost_sure_jitter_margin(Kp, Kd, h, 0.0, h / 1000, p))
              for p in sorted({float(r["latency.loss.actuator"]) for r in rows})}
    for r in rows:
        high, p = float(r["latency.actuator.high"].removesuffix("ms")) * 1e-3, float(r["latency.loss.actuator"])
        ms, a_s = bounds[p]
        if high < 0.9 * ms:
            assert r["check:converges"] == "pass", r
        if high > 1.15 * a_s:
            assert r["check:converges"] != "pass", r
    assert (tmp_path / "stability_map.png").is_file()
    fig, ax = plt.subplots()
    R._jitter_curves(ax, jobs, jobs[0].base.name, ("latency.actuator.high", "latency.loss.actuator"), [0.05, 0.55],
                     [0.0, 0.15])
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert set(lines) == {"mean-square boundary (i.i.d. delays and losses)", "almost-sure boundary (every run)"}
    x_ms, y = lines["mean-square boundary (i.i.d. delays and losses)"].get_data()
    assert y[0] == 0.0 and x_ms[0] == pytest.approx(1e3 * J.mean_square_jitter_margin(Kp, Kd, h, 0.0, h / 200), abs=0)
    x_as, _ = lines["almost-sure boundary (every run)"].get_data()
    assert np.all(np.asarray(x_as) >= np.asarray(x_ms) - 1e-9)
    plt.close(fig)


def test_the_map_over_the_lowest_and_highest_delay_draws_both_boundaries(tmp_path):
    """A sweep over latency.actuator.low x latency.actuator.high (the mean delay and the jitter together):
    the map's curves are low + each margin from that low (the analysis's own numbers, read back)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import yaml

    from mocosim.pipeline.batch import report as R
    from mocosim.pipeline.batch.sweep import expand

    doc = yaml.safe_load((SCEN.parent / "batch_jitter_loss_map.yaml").read_text())
    doc["bases"] = [str(SCEN)]
    doc["sweep"] = {"grid": {"latency.actuator.low": ["0ms", "0.1ms"], "latency.actuator.high": ["0.3ms", "0.5ms"]}}
    doc["report"]["map"] = ["latency.actuator.low", "latency.actuator.high"]
    path = tmp_path / "b.yaml"
    path.write_text(yaml.safe_dump(doc))
    _, jobs = expand(path)
    fig, ax = plt.subplots()
    R._jitter_curves(ax, jobs, jobs[0].base.name, ("latency.actuator.low", "latency.actuator.high"), [0.0, 0.1],
                     [0.3, 0.5])
    lines = {ln.get_label(): ln.get_data() for ln in ax.get_lines()}
    lows, highs = lines["mean-square boundary (i.i.d. delays and losses)"]
    Kp, Kd, h = 800.0 ** 2, 480.0, 1e-3
    for lo, hi in zip(lows, highs):
        assert hi == pytest.approx(lo + 1e3 * J.mean_square_jitter_margin(Kp, Kd, h, lo * 1e-3, h / 200), abs=1e-9)
    _, as_highs = lines["almost-sure boundary (every run)"]
    assert np.all(np.asarray(as_highs) >= np.asarray(highs) - 1e-9) and lows[0] == 0.0 and lows[-1] == 0.1
    plt.close(fig)


def test_margin_over_seeds_from_the_command_line(tmp_path):
    """`mocosim margin --seeds 2`: each seed's boundary, the median beside the prediction as a ratio;
    exit 1 when a seed finds no boundary inside [lo, hi]."""
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    args = ["margin", str(SCEN), "--vary", "latency.actuator.high", "--claim", "converges", "--lo", "0.25ms",
            "--hi", "0.45ms", "--resolution", "0.05ms", "--seeds", "2", "-o", str(tmp_path)]
    sets = [x for s in _sets(800.0, 0.3, "1ms", 0.3) for x in ("--set", s)]
    out = CliRunner().invoke(main, args + sets)
    assert out.exit_code == 0, out.output
    lines = [ln for ln in out.output.splitlines() if not ln.startswith("  ")]  # (the probes: progress on stderr)
    assert lines[0].startswith("seed 0: boundary ") and lines[1].startswith("seed 1: boundary ")
    assert "converges along latency.actuator.high over 2 seeds: median boundary " in out.output
    assert "predicted: 0.349 ms (" in out.output and "; median / predicted = " in out.output
    out = CliRunner().invoke(main, args[:6] + ["--lo", "0.05ms", "--hi", "0.1ms"] + args[10:] + sets)
    assert out.exit_code == 1 and "seed 0: converges is pass at both ends: no boundary inside" in out.output
