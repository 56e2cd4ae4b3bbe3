"""validate_log's report beyond the checks: the run's own testcase for an early end or a cut log,
the ended-early rule's words and times, the derived signals the viewer shows (values, not only
names), the scenario and overrides it names, what a resumed log cannot judge."""
import json

import numpy as np
import pytest

from corpus import scenario_doc
from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario


@pytest.fixture(scope="module")
def diverged(tmp_path_factory, cache):
    doc = scenario_doc("pd_gravity", "breaks", duration=3.0)  # 60 ms of latency: ends on a guard
    log, res = run_scenario(Scenario(doc, "<r>"), tmp_path_factory.mktemp("d"), cache_dir=cache)
    assert not res.completed
    return log, res


@pytest.fixture(scope="module")
def holds(tmp_path_factory, cache):
    doc = scenario_doc("pd_gravity", "holds", duration=0.2)
    sc = Scenario(doc, "<r>")
    sc.overrides = {"controller.Kp": [400, 200]}
    log, res = run_scenario(sc, tmp_path_factory.mktemp("h"), cache_dir=cache)
    assert res.completed
    return log


def test_an_early_end_is_its_own_failing_testcase_with_the_logs_reason_and_time(diverged):
    log, res = diverged
    rep = V.validate_log(log)
    run = [r for r in rep.results if r.check == "run_completed"]
    assert len(run) == 1 and run[0].passed is False
    assert run[0].detail == f"FAIL: ended_early: {res.reason}"
    ended = f"the run ended early at t = {res.t_end_ns * 1e-9:.4g} s ({res.reason})"
    for r in rep.results:
        if r.check in V.WHOLE_RUN:
            assert r.passed is False and r.detail.startswith(f"FAIL: {ended}; the claim is about the whole run. ")
    assert rep.status == "ended_early" and not rep.passed


def test_a_completed_run_has_no_run_testcase_and_its_derived_signals_are_its_values(holds):
    rep = V.validate_log(holds)
    assert "run_completed" not in {r.check for r in rep.results} and rep.status == "completed"
    rd = V.RunData(V.read_log(holds))
    Vv, Vdot, *_ = rd.lyapunov()
    t, v = rep.derived["V"]
    assert np.array_equal(t, rd.t) and np.array_equal(v, Vv)
    t1, vn = rep.derived["V_dot_numeric"]
    assert np.array_equal(t1, rd.t[1:]) and np.allclose(vn, np.diff(Vv) / np.diff(rd.t), rtol=1e-12, atol=0)
    t2, vc = rep.derived["V_dot_closed_form"]
    assert np.array_equal(t2, rd.t) and np.array_equal(vc, Vdot)
    t3, ea = rep.derived["e_max"]
    assert np.array_equal(ea, np.abs(rd.e).max(axis=1)) and ea.shape == rd.t.shape
    assert rep.overrides == {"controller.Kp": [400, 200]} and rep.scenario.endswith("<r>")
    second = rd.t >= rd.t[0] + 0.5 * (rd.t[-1] - rd.t[0])
    assert rep.metrics["max_error_after_half"] == float(np.abs(rd.e[second]).max())
    assert rep.metrics["rms_torque"] == pytest.approx(float(np.sqrt(np.mean(rd.tau ** 2))), rel=1e-12)


def test_a_cut_log_says_so(tmp_path, holds):
    data = holds.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    rep = V.validate_log(cut)
    run = next(r for r in rep.results if r.check == "run_completed")
    assert run.passed is False and run.detail == "FAIL: truncated: the log is truncated"
    assert any(r.detail.startswith("FAIL: the run ended early (the log is truncated)") for r in rep.results
               if r.check in V.WHOLE_RUN)


def test_a_resumed_log_skips_exactly_the_claims_that_need_the_start(tmp_path, cache):
    sc = Scenario(scenario_doc("pd_gravity", "holds", duration=0.2), "<r>")
    first, _ = run_scenario(sc, tmp_path / "a", cache_dir=cache, checkpoint_every_ns=100_000_000)
    ck = json.loads(first.with_suffix(".ckpt.json").read_text())
    log, res = run_scenario(sc, tmp_path / "b", cache_dir=cache, resume=ck)
    assert res.completed
    rep = V.validate_log(log)
    for r in rep.results:
        if r.check in V.FROM_START:
            assert (r.passed, r.detail) == (None, "not judged: the log resumes a run at t = 0.1 s and this claim "
                                                  "needs the run from its start (validate the log of the whole run)")
        else:
            assert r.passed is not None, r
