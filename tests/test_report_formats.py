"""The validator's four report formats on a report built by hand (one pass, one failure, one
skip, one check without a margin), compared with the exact text each must be; the JUnit read
back with junitparser, the JSON with json."""
import json
import math

import junitparser
import pytest

from mocosim.pipeline.validation import checks as C
from mocosim.pipeline.validation.validate import Report, md_cell, table, to_json, to_junit, to_markdown


def _report():
    r = Report("run|1", "logs/a b.mcap", "completed", scenario="s.yaml", overrides={"latency.actuator": "2ms"})
    r.results = [
        C.CheckResult("converges", True, 0.0123, 1.5, "holds: fine", {"max_error_after_settle": 0.002}, "rad", None,
                      "chapter [14.25]"),
        C.CheckResult("lyapunov_nonincreasing", False, -0.5, 2.25, "FAIL: V grew\nat 2.25 s", {"worst_increase": 0.5},
                      "J", 1.75, "chapter [14.16]"),
        C.CheckResult("passivity", None, math.nan, None, "not applicable (condition x violated)", {}, "", None,
                      "chapter [14.64]"),
    ]
    r.metrics = {"rms_torque": 1.5}
    return r


def test_the_terminal_table():
    text = table([_report()])
    assert text.splitlines() == [
        "run|1: log logs/a b.mcap; scenario s.yaml; overrides latency.actuator=2ms; run completed",
        "  check                   claim            verdict  margin      first violation  worst at  detail",
        "  converges               chapter [14.25]  pass     0.0123 rad                   t=1.5s    holds: fine",
        "  lyapunov_nonincreasing  chapter [14.16]  FAIL     -0.5 J      t=1.75s          t=2.25s   FAIL: V grew at 2.25 s",
        "  passivity               chapter [14.64]  skip                                            not applicable "
        "(condition x violated)",
    ]  # one line per check: a detail's line breaks are flattened


def test_the_json():
    rows = json.loads(to_json([_report()]))
    assert len(rows) == 1
    row = rows[0]
    assert {k: row[k] for k in ("run", "log", "scenario", "overrides", "status", "passed", "error", "metrics")} == {
        "run": "run|1", "log": "logs/a b.mcap", "scenario": "s.yaml", "overrides": {"latency.actuator": "2ms"},
        "status": "completed", "passed": False, "error": "", "metrics": {"rms_torque": 1.5}}
    assert row["checks"] == [
        {"check": "converges", "verdict": "pass", "margin": 0.0123, "margin_unit": "rad", "provenance": "chapter [14.25]",
         "t_worst": 1.5, "t_first": None, "detail": "holds: fine", "max_error_after_settle": 0.002},
        {"check": "lyapunov_nonincreasing", "verdict": "fail", "margin": -0.5, "margin_unit": "J",
         "provenance": "chapter [14.16]", "t_worst": 2.25, "t_first": 1.75, "detail": "FAIL: V grew\nat 2.25 s",
         "worst_increase": 0.5},
        {"check": "passivity", "verdict": "skip", "margin": None, "margin_unit": "", "provenance": "chapter [14.64]",
         "t_worst": None, "t_first": None, "detail": "not applicable (condition x violated)"},
    ]


def test_the_junit(tmp_path):
    p = tmp_path / "r.xml"
    p.write_text(to_junit([_report()]))
    xml = junitparser.JUnitXml.fromfile(str(p))
    suites = list(xml)
    assert len(suites) == 1 and suites[0].name == "mocosim.validate.run|1"
    s = suites[0]
    assert (s.tests, s.failures, s.errors, s.skipped) == (3, 1, 0, 1)
    assert {pr.name: pr.value for pr in s.properties()} == {"log": "logs/a b.mcap", "scenario": "s.yaml",
                                                             "overrides": '{"latency.actuator": "2ms"}'}
    cases = {c.name: c for c in s}
    assert cases["converges"].is_passed and cases["converges"].classname == "mocosim.validate.run|1"
    (fail,) = cases["lyapunov_nonincreasing"].result
    assert isinstance(fail, junitparser.Failure) and fail.message == "FAIL: V grew\nat 2.25 s"
    assert fail.type == "claim failed" and fail.text == "FAIL: V grew\nat 2.25 s"
    (skip,) = cases["passivity"].result
    assert isinstance(skip, junitparser.Skipped) and skip.message == "not applicable (condition x violated)"
    root = p.read_text().splitlines()[1]
    assert root == '<testsuites name="mocosim.validate" tests="3" failures="1" errors="0">'


def test_the_markdown():
    assert to_markdown([_report()]).splitlines() == [
        "### run\\|1: **FAIL**", "",
        "log `logs/a b.mcap`, scenario `s.yaml`, overrides `latency.actuator=2ms`, run completed", "",
        "| check | claim | verdict | margin | first violation | worst at | detail |",
        "|---|---|---|---|---|---|---|",
        "| converges | chapter [14.25] | pass | 0.0123 rad |  | 1.5 s | holds: fine |",
        "| lyapunov_nonincreasing | chapter [14.16] | **FAIL** | -0.5 J | 1.75 s | 2.25 s | FAIL: V grew at 2.25 s |",
        "| passivity | chapter [14.64] | skip |  |  |  | not applicable (condition x violated) |"]
    assert md_cell("a|b\\c\r\nd") == "a\\|b\\\\c  d"


def _passing():
    from pathlib import Path

    r = Report("ok", "logs/b.mcap", "completed", scenario="", overrides={"plant.urdf": Path("x.urdf")})
    r.results = [C.CheckResult("converges", True, 0.5, 1.0, "holds: a", {}, "rad", None, "chapter [14.25]"),
                 C.CheckResult("bounded", True, 0.9, 2.0, "holds: b", {}, "", None, "condition [14.1]")]
    return r


def _long():
    r = Report("long", "logs/c.mcap", "completed", scenario="c.yaml")
    r.results = [C.CheckResult("converges", False, -1.0, 1.0, "F" * 400, {}, "rad", 0.5, "chapter [14.25]"),
                 C.CheckResult("bounded", None, math.nan, None, "S" * 350, {}, "", None, "condition [14.1]")]
    return r


def test_several_reports_in_one_junit(tmp_path):
    """Counts per suite and in total over three logs (two passing checks, so a count of passes
    cannot stand for the failures); messages cut at 300 characters, the text whole; an override
    that JSON cannot write (a path) written as its text."""
    p = tmp_path / "r.xml"
    p.write_text(to_junit([_report(), _passing(), _long()]))
    suites = {s.name: s for s in junitparser.JUnitXml.fromfile(str(p))}
    assert [(n, s.tests, s.failures, s.skipped) for n, s in suites.items()] == [
        ("mocosim.validate.run|1", 3, 1, 1), ("mocosim.validate.ok", 2, 0, 0), ("mocosim.validate.long", 2, 1, 1)]
    assert {pr.name: pr.value for pr in suites["mocosim.validate.ok"].properties()} == {
        "log": "logs/b.mcap", "scenario": "", "overrides": '{"plant.urdf": "x.urdf"}'}
    cases = {c.name: c for c in suites["mocosim.validate.long"]}
    (fail,) = cases["converges"].result
    assert fail.message == "F" * 300 and fail.text == "F" * 400
    (skip,) = cases["bounded"].result
    assert skip.message == "S" * 300
    root = p.read_text().splitlines()[1]
    assert root == '<testsuites name="mocosim.validate" tests="7" failures="2" errors="0">'


def test_several_reports_in_one_markdown():
    ok = _passing()
    ok.overrides = {}
    lines = to_markdown([_report(), ok]).splitlines()
    assert lines[0] == "### run\\|1: **FAIL**"
    k = lines.index("### ok: holds every check")
    assert lines[k + 2] == "log `logs/b.mcap`, scenario `?`, overrides none, run completed"
    assert lines[k + 6:] == ["| converges | chapter [14.25] | pass | 0.5 rad |  | 1 s | holds: a |",
                             "| bounded | condition [14.1] | pass | 0.9 |  | 2 s | holds: b |"]


def test_the_terminal_header_of_a_run_without_scenario_or_with_two_overrides():
    ok = _passing()
    ok.overrides = {}
    assert table([ok]).splitlines()[0] == "ok: log logs/b.mcap; scenario ?; overrides none; run completed"
    ok.overrides = {"a": 1, "b": "2ms"}
    ok.scenario = "s.yaml"
    assert table([ok]).splitlines()[0] == "ok: log logs/b.mcap; scenario s.yaml; overrides a=1, b=2ms; run completed"


def test_the_json_is_indented_and_takes_numpy_numbers():
    """Two-space indentation (the file is read by people too); numpy scalars (a metric or a check's
    value of a float32 or integer type) are numbers, not a TypeError."""
    import numpy as np

    r = _report()
    r.metrics = {"rms_torque": np.float32(1.5), "steps": np.int64(3)}
    text = to_json([r])
    assert text.startswith('[\n  {\n    "run": "run|1",\n    "log": "logs/a b.mcap",')
    assert json.loads(text)[0]["metrics"] == {"rms_torque": 1.5, "steps": 3.0}


def test_several_overrides_in_every_header():
    r = _report()
    r.overrides = {"latency.actuator": "2ms", "seed": 3}
    assert table([r]).splitlines()[0] == ("run|1: log logs/a b.mcap; scenario s.yaml; overrides "
                                          "latency.actuator=2ms, seed=3; run completed")
    assert "overrides `latency.actuator=2ms`, `seed=3`, run completed" in to_markdown([r])
    r.overrides = {}
    assert "overrides none; run completed" in table([r]) and "overrides none, run completed" in to_markdown([r])


def test_a_report_read_back_from_its_json_object_is_the_report():
    """report_from_dict(report_dict(r)) for a report with a check of each verdict (a skipped one
    without a margin), values, metrics, overrides and a validator error: the same JSON, each field
    of each result, the error; no derived signals; an object that is not one is refused."""
    from mocosim.pipeline.validation.validate import report_dict, report_from_dict

    r = Report("run1", "/logs/run1.mcap", "ended_early", [
        C.CheckResult("bounded", True, 0.25, 1.5, "holds", {"worst": 0.75}, "N m", None, "project expectation"),
        C.CheckResult("converges", False, -0.1, 2.0, "FAIL: 0.1 rad", {}, "rad", 0.5, "chapter [14.26]"),
        C.skipped("error_dynamics", "not applicable: the run has latency")],
        derived={"V": [1.0]}, metrics={"rms_torque": 2.0}, scenario="s.yaml", overrides={"duration": 1},
        error="a check raised KeyError")
    back = report_from_dict(json.loads(json.dumps(report_dict(r))))
    assert json.dumps(report_dict(back)) == json.dumps(report_dict(r))
    assert back.derived == {} and back.error == "a check raised KeyError" and back.passed is False
    assert [(c.check, c.passed, c.t_worst, c.detail, c.values, c.unit, c.t_first, c.source) for c in back.results] == \
        [(c.check, c.passed, c.t_worst, c.detail, c.values, c.unit, c.t_first, c.source) for c in r.results]
    assert [c.margin for c in back.results[:2]] == [0.25, -0.1] and math.isnan(back.results[2].margin)
    for bad in ({}, {**report_dict(r), "checks": [{"check": "x", "verdict": "maybe"}]}):
        with pytest.raises((KeyError, TypeError, ValueError)):
            report_from_dict(bad)


def test_the_one_screen_summary_of_a_run():
    """`mocosim run`'s summary: a line per check (verdict, name, margin, the first violation), the
    detail of what did not pass cut to the width, and the run's verdict: the failing checks named, a
    run that ended early said, a run that judged nothing not a pass, a pass said."""
    from mocosim.pipeline.validation.validate import NO_CLAIM, summary

    r = _report()
    r.results[1].detail = "FAIL: " + "x" * 120
    assert summary(r, width=40).splitlines() == [
        "validation of logs/a b.mcap:",
        "  pass           converges" + " " * 20 + "0.0123 rad",  # (verdict 14 wide, check 24, margin 14 right)
        "  FAIL           lyapunov_nonincreasing" + " " * 11 + "-0.5 J from t = 1.75 s  " + "x" * 37 + "...",
        "  skip           passivity" + " " * 32 + "not applicable (condition x violated)",
        "1 of 3 checks FAIL: lyapunov_nonincreasing"]
    assert summary(r).splitlines()[2].endswith("  " + "x" * 97 + "...")
    r.results[1].detail = "FAIL: two\nlines" + "y" * 31  # 40 characters once joined: whole at width 40
    assert summary(r, width=40).splitlines()[2].endswith("  two lines" + "y" * 31)
    assert summary(r, width=39).splitlines()[2].endswith("  two lines" + "y" * 27 + "...")
    r.results[0].passed, r.results[0].detail = False, "FAIL: e"
    assert summary(r).splitlines()[-1] == "2 of 3 checks FAIL: converges, lyapunov_nonincreasing"
    r.results[0].passed = True
    r.status = "ended_early"
    assert summary(r).splitlines()[-1] == "1 of 3 checks FAIL: lyapunov_nonincreasing (the run ended_early)"
    r.results = r.results[::2]
    assert summary(r).splitlines()[-1] == "the run ended_early: not a pass"
    r.status = "completed"
    assert summary(r).splitlines()[-1] == "every check holds"
    r.error = "check x could not run: ValueError: y"
    assert summary(r).splitlines()[-1] == "not a pass: check x could not run: ValueError: y"
    r.error = ""
    r.results = r.results[1:]  # only the skip: nothing judged, said so (not "every check holds")
    assert summary(r).splitlines()[-1] == NO_CLAIM
