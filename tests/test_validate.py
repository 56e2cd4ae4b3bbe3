"""Validation of real runs: claims hold at latency 0, break under latency; reports; the gate."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mocosim.pipeline.cli import main
from mocosim.pipeline.batch.gate import run_suite
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation.validate import validate_log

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


def test_energy_balance_on_a_real_run_and_skew_symmetry_is_no_claim_of_a_run(tmp_path, cache):
    log = _run(tmp_path, cache, "panda_passivity.yaml", "duration=1.0", "checks={energy_balance: {}, passivity: {}}")
    v = _verdicts(validate_log(log))
    assert v["energy_balance"].passed and v["passivity"].passed
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.scenario.expand import Scenario
    with pytest.raises(UserError) as info:  # a property of the model (tests/test_model.py), not of a run
        Scenario.load(SCEN / "panda_passivity.yaml", ["checks={skew_symmetry: {}}"])
    assert info.value.key == "checks.skew_symmetry" and "property of the robot model" in info.value.detail


def test_energy_balance_catches_a_torque_the_plant_did_not_apply(tmp_path, cache):
    """Data built to fail: the same run with its logged torque scaled by 1.02."""
    from mocosim.pipeline.validation import validate as V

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
    check_junit(tmp_path / "j.xml")
    root = ET.parse(tmp_path / "j.xml").getroot()
    suites = root.findall("testsuite")
    assert [x.get("name") for x in suites] == ["mocosim.validate.panda_pd_gravity", "mocosim.validate.pd_late"]
    props = {p.get("name"): p.get("value") for p in suites[1].find("properties")}
    assert props["log"] == str(bad) and props["scenario"].endswith("panda_pd_gravity.yaml")
    assert json.loads(props["overrides"])["latency.actuator"] == "4.5ms"
    good_cases = suites[0].findall("testcase")
    assert good_cases and all(c.find("failure") is None for c in good_cases)   # claims held: no failure
    bad_fail = {c.get("name") for c in suites[1].findall("testcase") if c.find("failure") is not None}
    assert "lyapunov_nonincreasing" in bad_fail                                  # the claim failed: a failure
    data = json.loads((tmp_path / "r.json").read_text())
    assert [d["passed"] for d in data] == [True, False]
    md = (tmp_path / "r.md").read_text()
    assert "| lyapunov_nonincreasing | chapter [14.11]-[14.16] | **FAIL** |" in md
    assert str(bad) in md and "`latency.actuator=4.5ms`" in md
    check_gfm_tables(md, columns=7)


def check_junit(path, failures=None):
    """Valid against the JUnit schema, and read back by a JUnit consumer library; returns the
    (suite, case) names that failed, checked against `failures` when given."""
    import junitparser
    import xmlschema

    xmlschema.XMLSchema(str(Path(__file__).parent / "data" / "junit.xsd")).validate(str(path))
    xml = junitparser.JUnitXml.fromfile(str(path))
    failed = set()
    for suite in xml:
        for case in suite:
            if any(isinstance(r, (junitparser.Failure, junitparser.Error)) for r in case.result):
                failed.add((suite.name, case.name))
    if failures is not None:
        assert failed == set(failures), failed
    return failed


def check_gfm_tables(md: str, columns: int):
    """Rendered by GitHub's cmark-gfm: every table row has exactly `columns` cells, and no
    literal '|' is left outside the cells (a broken row)."""
    import html.parser

    import cmarkgfm
    from cmarkgfm.cmark import Options

    page = cmarkgfm.github_flavored_markdown_to_html(md, options=Options.CMARK_OPT_UNSAFE)

    class Rows(html.parser.HTMLParser):
        def __init__(self):
            super().__init__()
            self.rows, self.cur, self.tables = [], None, 0

        def handle_starttag(self, tag, attrs):
            if tag == "table":
                self.tables += 1
            if tag == "tr":
                self.cur = 0
            if tag in ("td", "th") and self.cur is not None:
                self.cur += 1

        def handle_endtag(self, tag):
            if tag == "tr":
                self.rows.append(self.cur)
                self.cur = None

    p = Rows()
    p.feed(page)
    body_lines = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("|---")]
    assert p.tables >= 1 and len(p.rows) == len(body_lines)
    assert all(n == columns for n in p.rows), p.rows


def test_markdown_cells_with_pipes_render_as_one_cell_each():
    from mocosim.pipeline.validation.checks import CheckResult
    from mocosim.pipeline.validation.validate import Report, to_markdown

    rep = Report("r|un", "logs/a|b.mcap", "completed", [CheckResult("vdot_bound", False, 1.5, 0.2,
                 "FAIL: worst |dV - integral of V_dot| = 3 | again\nnew line", unit="J", t_first=0.1)],
                 scenario="s.yaml", overrides={"latency.actuator": "4.5ms"})
    md = to_markdown([rep])
    check_gfm_tables(md, columns=7)
    assert "0.1 s" in md and "1.5 J" in md


def test_validate_an_early_ended_run_fails(tmp_path, cache):
    log = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.5", "guards={plant.dq: 0.01}")
    rep = validate_log(log)
    assert not rep.passed and rep.results[0].check == "run_completed"


def test_unknown_check_in_scenario_is_a_user_error(tmp_path, cache):
    r = CliRunner().invoke(main, ["run", str(SCEN / "panda_pd_gravity.yaml"), "-o", str(tmp_path),
                                  "--set", "checks={lyapunov_decreasing: {}}"])
    assert r.exit_code == 2 and "did you mean 'lyapunov_nonincreasing'" in r.output


# two gate runs of PD + gravity: on time (every claim holds) and with 4.5 ms of actuator latency (three fail)
_ON_TIME_AND_LATE = [
    {"scenario": str(SCEN / "panda_pd_gravity.yaml"), "set": {"duration": 0.3, "checks": {"converges": False}}},
    {"scenario": str(SCEN / "panda_pd_gravity.yaml"), "name": "late",
     "set": {"duration": 0.3, "latency.actuator": "4.5ms", "latency.initial": "first", "checks": {"converges": False}},
     "expect": {"lyapunov_nonincreasing": "fail", "vdot_bound": "fail", "bounded": "fail"}}]


def test_gate_detects_a_wrong_expectation(tmp_path, cache):
    """Conventional JUnit: an expected failure that fails is a passing testcase; the one wrong
    expectation is the only <failure>, with expected, got and the detail."""
    suite = tmp_path / "suite.yaml"
    pd = str(SCEN / "panda_pd_gravity.yaml")
    suite.write_text(yaml.safe_dump({"runs": [*_ON_TIME_AND_LATE,
        {"scenario": pd, "name": "wrong",
         "set": {"duration": 0.3, "checks": {"converges": False}}, "expect": {"lyapunov_nonincreasing": "fail"}},
    ]}))
    out = run_suite(suite, tmp_path / "logs", cache_dir=cache)
    assert [o.ok for o in out] == [True, True, False]
    assert out[2].mismatches[0].startswith("lyapunov_nonincreasing: expected fail, got pass")
    r = CliRunner().invoke(main, ["gate", str(suite), "-o", str(tmp_path / "g"), "-j", "2", "--junit",
                                  str(tmp_path / "g.xml"), "--markdown", str(tmp_path / "g.md"),
                                  "--rrd", str(tmp_path / "rrd")], env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 1 and "2 of 3 runs as expected" in r.output
    assert sorted(p.name for p in (tmp_path / "rrd").iterdir()) == ["wrong.rrd"]  # only what to look at
    check_junit(tmp_path / "g.xml", failures={("mocosim.gate.wrong", "lyapunov_nonincreasing (expect fail)")})
    root = ET.parse(tmp_path / "g.xml").getroot()
    fail = root.find(".//failure")
    assert fail.get("message") == "expected fail, got pass" and "holds" in fail.text and "wrong.mcap" in fail.text
    assert all(float(c.get("time")) > 0 for c in root.iter("testcase"))
    md = (tmp_path / "g.md").read_text()
    check_gfm_tables(md, columns=6)
    assert "2 of 3 runs as expected" in md and "**NO**" in md
    # the same suite with the wrong expectation removed: exit 0, no failing testcase
    doc = yaml.safe_load(suite.read_text())
    doc["runs"] = doc["runs"][:2]
    suite.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["gate", str(suite), "-o", str(tmp_path / "g2"), "--junit", str(tmp_path / "g2.xml"),
                                  "--rrd", str(tmp_path / "rrd2"), "--rrd-all"], env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "rrd2").glob("*.rrd"))) == 2
    assert check_junit(tmp_path / "g2.xml", failures=set()) == set()


def test_the_gate_takes_each_runs_validation_from_where_it_ran(tmp_path, cache, monkeypatch):
    """Each run's process validates its log and keeps the whole report beside it: the gate's cases
    are made from it without validating again, and equal those of validate_log of the same log (every
    verdict, margin, detail, the status and the error); a report that cannot be read, or that is of
    another log, is not taken: that log is validated by the gate."""
    from mocosim.pipeline.batch import gate as G
    from mocosim.pipeline.validation.validate import report_dict

    def _as_json(report):  # NaN as NaN (a dict of two NaNs is not equal to itself)
        return json.dumps(report_dict(report), default=float, sort_keys=True)

    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"runs": _ON_TIME_AND_LATE}))
    calls = []
    validated = G._validated
    monkeypatch.setattr(G, "_validated", lambda log: (log is not None and calls.append(log)) or validated(log))
    out = run_suite(suite, tmp_path / "logs", cache_dir=cache)
    assert calls == [] and [o.ok for o in out] == [True, True]
    for o, entry in zip(out, G.load_suite(suite).runs):
        fresh = validate_log(o.log)
        assert _as_json(o.report) == _as_json(fresh)
        assert [(c.name, c.expected, c.got, c.detail) for c in o.cases] == \
            [(c.name, c.expected, c.got, c.detail) for c in G.cases(fresh, entry.expect, entry.strict)]
    # the reports left by the runs: one unreadable, one of another log
    logs = tmp_path / "logs"
    name0, name1 = out[0].name, out[1].name
    import mocosim.pipeline.batch.batch as B
    real = B.run_local

    def tamper(jobs, out_dir, *a, **k):
        res = real(jobs, out_dir, *a, **k)
        (Path(out_dir) / f"{name0}.report.json").write_text("{not json")
        other = json.loads((Path(out_dir) / f"{name1}.report.json").read_text())
        other["log"] = str(Path(out_dir) / f"{name0}.mcap")
        (Path(out_dir) / f"{name1}.report.json").write_text(json.dumps(other))
        return res
    monkeypatch.setattr(B, "run_local", tamper)
    out2 = run_suite(suite, logs, cache_dir=cache)
    assert sorted(Path(c).name for c in calls) == sorted([f"{name0}.mcap", f"{name1}.mcap"])
    assert [_as_json(o.report) for o in out2] == [_as_json(validate_log(o.log)) for o in out2]
    assert [o.ok for o in out2] == [True, True]


def test_gate_refuses_duplicate_names(tmp_path):
    suite = tmp_path / "suite.yaml"
    pd = str(SCEN / "panda_pd_gravity.yaml")
    suite.write_text(yaml.safe_dump({"runs": [{"scenario": pd}, {"scenario": pd}]}))
    r = CliRunner().invoke(main, ["gate", str(suite), "-o", str(tmp_path / "g")])
    assert r.exit_code == 2 and "two runs are named 'panda_pd_gravity'" in r.output


def test_gate_initial_states_are_seeded_within_the_joint_limits(tmp_path):
    from mocosim.controllers.model import RobotModel
    from mocosim.pipeline.batch.gate import _entries, load_suite

    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"runs": [{"scenario": str(SCEN / "panda_pd_gravity.yaml"), "name": "g",
                                               "initial_states": {"count": 3, "seed": 7, "spread": 5.0}}]}))
    a = _entries(suite, load_suite(suite))
    b = _entries(suite, load_suite(suite))
    assert [x[3] for x in a] == ["g__q0_0", "g__q0_1", "g__q0_2"]
    assert [x[2]["plant.q0"] for x in a] == [x[2]["plant.q0"] for x in b]  # seeded: the same draws
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml")
    model = RobotModel(sc.spec).model
    for _, _, ov, _ in a:
        q0 = ov["plant.q0"]
        assert all(lo <= q <= hi for q, lo, hi in zip(q0, model.lowerPositionLimit, model.upperPositionLimit))
    assert len({tuple(x[2]["plant.q0"]) for x in a}) == 3


def test_gate_does_not_accept_an_unlisted_claim_that_is_not_applicable(tmp_path, cache):
    """An unlisted chapter claim the run cannot meet the conditions of ('not applicable': Craig's
    law with estimated accelerations) is a mismatch (expected pass, got skip); listed as `skip`
    it is as expected. A check that could not judge the run ([14.73]: no Lyapunov function) is
    accepted unlisted."""
    suite = tmp_path / "suite.yaml"
    craig = str(SCEN / "planar2_adaptive_computed_torque.yaml")
    wen = str(SCEN / "puma560_lyapunov_wen.yaml")
    na = {"duration": 0.3, "controller.acceleration": 0, "checks": {"converges": False}}
    suite.write_text(yaml.safe_dump({"runs": [
        {"scenario": craig, "name": "unlisted", "set": na},
        {"scenario": craig, "name": "listed", "set": na,
         "expect": {"lyapunov_nonincreasing": "skip", "vdot_bound": "skip", "claims": "none"}},
        {"scenario": wen, "name": "wen73", "set": {"duration": 0.2, "controller.variant": 73,
                                                   "checks": {"converges": False}}, "expect": {"claims": "none"}},
    ]}))
    out = run_suite(suite, tmp_path / "logs", cache_dir=cache)
    assert [o.ok for o in out] == [False, True, True]
    assert sorted(m.split(" (")[0] for m in out[0].mismatches) == [  # and no claim judged: no pass either
        "claims: expected judged, got none", "lyapunov_nonincreasing: expected pass, got skip",
        "vdot_bound: expected pass, got skip"]


def test_a_log_without_joint_states_fails_run_completed_and_the_metrics_are_the_logs(tmp_path_factory, cache):
    """run_completed fails, with its reason, on a log whose /joint_states were left out; on the
    log itself the report's metrics are the log's: worst_V_increase from its own V samples (the
    largest step up of /controller/V, by the mcap package's reader here) and wall_s from its run
    record; a file that is not a mocosim log is refused naming the file."""
    import json as _json

    from conftest import recorded_log
    from mcap.reader import make_reader
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation.validate import validate_log
    from test_security import rewrite_log

    log = recorded_log(tmp_path_factory, cache, "planar2_adaptive_slotine_li.yaml", ["duration=0.2"])
    report = validate_log(log)
    with open(log, "rb") as f:
        reader = make_reader(f)
        metas = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert report.metrics["wall_s"] == float(metas["run"]["wall_s"]) > 0
    from mocosim.pipeline.log.logreader import read_log
    V = read_log(log).signal("/controller/V").fields["data"][:, 0]
    by = {r.check: r for r in report.results}
    ly = by.get("lyapunov_nonincreasing")
    want = ly.values["worst_increase"] if ly is not None and "worst_increase" in ly.values else float(np.diff(V).max())
    assert report.metrics["worst_V_increase"] == want
    assert "run_completed" not in by  # reported only when it fails
    crafted = rewrite_log(log, tmp_path_factory.mktemp("crafted") / "no_js.mcap", drop_topics=("/joint_states",))
    bad = {r.check: r for r in validate_log(crafted).results}
    assert bad["run_completed"].passed is False and bad["run_completed"].detail == "FAIL: no /joint_states in the log"
    other = tmp_path_factory.mktemp("foreign") / "x.mcap"
    rewrite_log(log, other, metadata={"mocosim": {}})
    with pytest.raises(UserError) as info:
        validate_log(other)
    assert (info.value.file, info.value.detail) == (
        str(other), "not a mocosim log (missing its mocosim metadata record): nothing to validate")
    _json.dumps(report.metrics)  # the metrics are plain numbers (they go into JSON reports)


def test_a_crafted_logs_settings_and_law_are_refused_naming_the_file_and_the_key(tmp_path_factory, cache):
    """The log's own scenario decides the checks: `true` adds one with its defaults, `false`
    removes one the law claims, a mapping tunes it; anything else, an unknown check or an
    unknown law is exit 2 naming the log file and the key."""
    from conftest import recorded_log
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.log import log_contract as LC
    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.validation.validate import validate_log
    from test_security import rewrite_log

    log = recorded_log(tmp_path_factory, cache, "planar2_computed_torque.yaml", ["duration=0.1"])
    doc = read_log(log).scenario
    where = tmp_path_factory.mktemp("crafted")

    def with_checks(checks, name):
        return rewrite_log(log, where / name, attachments={LC.SCENARIO: yaml.safe_dump({**doc, "checks": checks}).encode()})

    rep = validate_log(with_checks({"converges": False, "no_overshoot": True, "null_space_motion": False,
                                    "exponential_rate": None, "error_dynamics": {"tol": 1e-12}}, "a.mcap"))
    names = [r.check for r in rep.results]  # the law's claims in their order, then what the scenario adds
    assert names == ["error_dynamics", "bounded", "no_overshoot"] and rep.error == ""
    by = {r.check: r for r in rep.results}
    assert not by["no_overshoot"].detail.startswith("ERROR") and by["bounded"].passed is True
    assert by["error_dynamics"].values["tolerance"] == 1e-12  # the mapping's tolerance replaced the a priori one
    for checks, key, detail in [
        ({"bounded": 5}, "checks.bounded", "expected true, false or a mapping of the check's settings"),
        ({"converges": {"eps": "big"}}, "checks.converges.eps", "expected a number, got 'big'"),
        ({"bounde": True}, "checks.bounde", "unknown check 'bounde' (did you mean 'bounded' or 'vdot_bound'?")]:
        crafted = with_checks(checks, "b.mcap")
        with pytest.raises(UserError) as info:
            validate_log(crafted)
        assert (info.value.file, info.value.key) == (str(crafted), key) and info.value.detail.startswith(detail)
    meta = {**read_log(log).metadata[LC.RUN_INFO], "law": "x" * 60}
    crafted = rewrite_log(log, where / "c.mcap", metadata={LC.RUN_INFO: meta})
    with pytest.raises(UserError) as info:
        validate_log(crafted)
    assert (info.value.file, info.value.detail) == (str(crafted), f"the log names an unknown law {'x' * 40!r}")


@pytest.mark.parametrize("data, detail", [
    (b"{not json", "the log's resolved_parameters.json is not JSON"),
    (b"[1]", "the log's resolved_parameters.json is not a JSON object"),
    (b'{"controller": [1, 2]}', "the log's resolved_parameters.json: controller is not a mapping"),
    (b'{"controller": {"Kd": "abc"}}', "the log's resolved_parameters.json: controller: "),
])
def test_a_crafted_parameters_attachment_is_refused_with_what_is_wrong(tmp_path_factory, cache, data, detail):
    from conftest import recorded_log
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.log import log_contract as LC
    from mocosim.pipeline.validation.validate import validate_log
    from test_security import rewrite_log

    log = recorded_log(tmp_path_factory, cache, "planar2_computed_torque.yaml", ["duration=0.05"])
    crafted = rewrite_log(log, tmp_path_factory.mktemp("crafted") / "p.mcap", attachments={LC.PARAMETERS: data})
    with pytest.raises(UserError) as info:
        validate_log(crafted)
    assert info.value.file == str(crafted) and info.value.detail.startswith(detail)
    assert len(info.value.detail) <= len(detail) + 160  # the reason is cut, not the whole exception


def test_validate_set_rejudges_a_log_as_the_scenarios_checks_would(tmp_path, cache):
    """`validate LOG --set checks.converges.eps=1e-6` judges the log as a run whose scenario said
    that under checks: (the same verdict, margin and detail); `checks.X=false` leaves X out; the
    report lists what was changed; a key outside checks:, an unknown check or setting is exit 2
    naming the --set key."""
    scen = SCEN / "panda_computed_torque.yaml"
    log, _ = run_scenario(Scenario.load(scen, ["duration=1"]), tmp_path / "a", cache_dir=cache)
    base = {r.check: r for r in validate_log(log).results}
    assert base["converges"].passed is True
    told, _ = run_scenario(Scenario.load(scen, ["duration=1", "checks.converges.eps=1e-6",
                                                "checks.exponential_rate=false"]), tmp_path / "b", cache_dir=cache)
    want = {r.check: r for r in validate_log(told).results}
    r = CliRunner().invoke(main, ["validate", str(log), "--set", "checks.converges.eps=1e-6", "--set",
                                  "checks.exponential_rate=false", "--json", "-"])
    assert r.exit_code == 1, r.output
    got = json.loads(r.stdout)[0]
    checks = {c["check"]: c for c in got["checks"]}
    assert set(checks) == set(want) == set(base) - {"exponential_rate"}
    assert checks["converges"]["verdict"] == "fail" and want["converges"].passed is False
    for name, c in checks.items():
        assert (c["margin"], c["detail"]) == (want[name].margin, want[name].detail), name
    assert got["overrides"]["checks.converges.eps"] == 1e-6 and got["overrides"]["checks.exponential_rate"] is False
    for bad, words in ((["--set", "plant.friction=0"], "--set: expected checks.<check>[.<setting>]=VALUE"),
                       (["--set", "checks.convrges.eps=1"],
                        "--set checks.convrges: unknown check 'convrges' (did you mean 'converges'"),
                       (["--set", "checks.converges.epz=1"], "--set checks.converges.epz: unknown setting 'epz'"),
                       (["--set", "checks.converges.eps=x"], "checks.converges.eps"),
                       (["--set", "checks.converges"], "expected dotted.key=value")):
        r = CliRunner().invoke(main, ["validate", str(log), *bad])
        assert r.exit_code == 2 and words in r.output and "Traceback" not in r.output, (bad, r.output)
