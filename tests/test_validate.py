"""Validation of real runs: claims hold at latency 0, break under latency; reports; the gate."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from pipeline.cli import main
from pipeline.gate import run_suite
from pipeline.run import run_scenario
from pipeline.scenario import Scenario
from pipeline.validate import validate_log

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"


def _run(tmp, cache, name, *sets):
    sc = Scenario.load(SCEN / name, list(sets))
    return run_scenario(sc, tmp, cache_dir=cache)[0]


def _verdicts(report):
    return {r.check: r for r in report.results}


@pytest.mark.parametrize("scenario", ["panda_pd_gravity.yaml", "panda_passivity.yaml"])
def test_lyapunov_holds_at_latency_zero_and_breaks_with_latency(tmp_path, cache, scenario):
    ok = _verdicts(validate_log(_run(tmp_path, cache, scenario, "duration=1.5")))
    assert ok["lyapunov_nonincreasing"].passed and ok["vdot_bound"].passed
    ly = ok["lyapunov_nonincreasing"].values
    # the hold's increases: a few uJ at most per step, and far inside the a priori budget in total
    assert 0 < ly["worst_increase"] < 1e-5 and ly["total_increase"] < 0.01 * ly["budget"]
    latency = "4.5ms" if "pd" in scenario else "1ms"
    bad = _verdicts(validate_log(_run(tmp_path, cache, scenario, "duration=1.5", f"latency.actuator={latency}",
                                      "latency.initial=first")))
    r = bad["lyapunov_nonincreasing"]
    assert r.passed is False and r.t_worst is not None and r.values["worst_increase"] > 0
    assert "worst increase" in r.detail and "% of steps" in r.detail


def test_energy_balance_and_skew_symmetry_on_a_real_run(tmp_path, cache):
    log = _run(tmp_path, cache, "panda_passivity.yaml", "duration=1.0",
               "checks={energy_balance: {}, skew_symmetry: {}, passivity: {}}")
    v = _verdicts(validate_log(log))
    assert v["energy_balance"].passed and v["skew_symmetry"].passed and v["passivity"].passed


def test_energy_balance_catches_a_torque_the_plant_did_not_apply(tmp_path, cache):
    """Data built to fail: the same run with its logged torque scaled by 1.02."""
    from pipeline import validate as V

    log = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.5", "checks={energy_balance: {}}")
    assert _verdicts(validate_log(log))["energy_balance"].passed
    rd = V.RunData(V.read_log(log))
    rd.tau = rd.tau * 1.02
    assert V._run_check("energy_balance", {}, rd, None, None, str(log)).passed is False


def test_error_dynamics_on_a_real_run_and_with_an_unknown_payload(tmp_path, cache):
    good = _verdicts(validate_log(_run(tmp_path, cache, "panda_computed_torque.yaml", "duration=1.0")))
    assert good["error_dynamics"].passed and good["exponential_rate"].passed
    bad = _verdicts(validate_log(_run(tmp_path, cache, "panda_computed_torque.yaml", "duration=1.0",
                                      "plant.model.payload.mass=3.0")))
    assert bad["error_dynamics"].passed is False


def test_validate_cli_reports(tmp_path, cache):
    good = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.3", "checks={converges: false}")
    bad = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.3", "latency.actuator=4.5ms",
               "latency.initial=first", "checks={converges: false}", "name=pd_late")
    r = CliRunner().invoke(main, ["validate", str(good), "--json", str(tmp_path / "r.json")])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["validate", str(good), str(bad), "--junit", str(tmp_path / "j.xml"),
                                  "--markdown", str(tmp_path / "r.md"), "--json", str(tmp_path / "r.json")])
    assert r.exit_code == 1 and "FAIL" in r.output
    suite = ET.parse(tmp_path / "j.xml").getroot()
    cases = suite.findall("testcase")
    assert int(suite.get("tests")) == len(cases) and int(suite.get("failures")) >= 1
    assert {c.get("classname") for c in cases} == {"panda_pd_gravity", "pd_late"}
    assert any(c.find("failure") is not None and c.get("name") == "lyapunov_nonincreasing" for c in cases)
    data = json.loads((tmp_path / "r.json").read_text())
    assert [d["passed"] for d in data] == [True, False]
    assert "| pd_late | lyapunov_nonincreasing | **FAIL**" in (tmp_path / "r.md").read_text()


def test_validate_an_early_ended_run_fails(tmp_path, cache):
    log = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.5", "guards={plant.dq: 0.01}")
    rep = validate_log(log)
    assert not rep.passed and rep.results[0].check == "run_completed"


def test_unknown_check_in_scenario_is_a_user_error(tmp_path, cache):
    r = CliRunner().invoke(main, ["run", str(SCEN / "panda_pd_gravity.yaml"), "-o", str(tmp_path),
                                  "--set", "checks={lyapunov_decreasing: {}}"])
    assert r.exit_code == 2 and "did you mean 'lyapunov_nonincreasing'" in r.output


def test_gate_detects_a_wrong_expectation(tmp_path, cache):
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"runs": [
        {"scenario": str(SCEN / "panda_pd_gravity.yaml"), "set": {"duration": 0.3, "checks": {"converges": False}}},
        {"scenario": str(SCEN / "panda_pd_gravity.yaml"), "name": "wrong",
         "set": {"duration": 0.3, "checks": {"converges": False}}, "expect": {"lyapunov_nonincreasing": "fail"}},
    ]}))
    out = run_suite(suite, tmp_path / "logs", cache_dir=cache)
    assert out[0].ok and not out[1].ok and "expected fail, got pass" in out[1].mismatches[0]
    r = CliRunner().invoke(main, ["gate", str(suite), "-o", str(tmp_path / "g"), "--junit", str(tmp_path / "g.xml")])
    assert r.exit_code == 1 and "1 of 2 runs as expected" in r.output
