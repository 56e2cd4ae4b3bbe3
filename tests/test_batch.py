"""Sweeps, the local and Dask executors, resume, crashes, the summary files."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from mocosim.pipeline.batch.batch import run_batch
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.batch.sweep import expand, run_id

ROOT = Path(__file__).resolve().parent.parent
PD = str(ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml")


def _batch(tmp_path, doc, name="b.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def test_grid_zip_random_expansion(tmp_path):
    p = _batch(tmp_path, {"base": PD, "sweep": {
        "grid": {"latency.actuator": ["0ms", "2ms"], "controller.omega": [10, 20, 40]},
        "zip": {"plant.q0": [[0.0] * 7, [0.1] * 7], "trajectory.q_goal": [[0.2] * 7, [0.3] * 7]},
        "random": {"count": 3, "seed": 7, "params": {"plant.model.payload.mass": {"uniform": [0, 2]}}}}})
    _, jobs = expand(p)
    assert len(jobs) == 2 * 3 * 2 * 3
    assert len({j.id for j in jobs}) == len(jobs)
    masses = sorted({j.swept["plant.model.payload.mass"] for j in jobs})
    rng = np.random.default_rng(7)
    assert np.allclose(masses, sorted(rng.uniform(0, 2, 3)))  # seeded: the same draws every time
    _, again = expand(p)
    assert [j.id for j in again] == [j.id for j in jobs] and [j.overrides for j in again] == [j.overrides for j in jobs]
    z = [j for j in jobs if j.swept["plant.q0"] == [0.1] * 7]
    assert all(j.swept["trajectory.q_goal"] == [0.3] * 7 for j in z)  # zipped, not crossed


def test_run_ids_are_readable_stable_and_safe():
    a = run_id("dir/panda_pd_gravity.yaml", {"latency.actuator": "2ms", "controller.omega": 20.0})
    assert a == "panda_pd_gravity__actuator=2ms__omega=20"
    evil = run_id("x.yaml", {"name": "../../etc/passwd", "k": "a/b\\c"})
    assert "/" not in evil and "\\" not in evil and ".." not in evil
    long = run_id("x.yaml", {f"k{i}": "v" * 20 for i in range(10)})
    assert len(long) <= 120 and long == run_id("x.yaml", {f"k{i}": "v" * 20 for i in range(10)})


@pytest.mark.parametrize("doc, words", [
    ({"base": PD, "sweep": {"grid": {"controller.omega": []}}}, "empty list"),
    ({"sweep": {"grid": {"controller.omega": [1]}}}, "base"),
    ({"base": PD, "sweep": {"zip": {"a": [1, 2], "b": [1]}}}, "one length"),
    ({"base": PD, "sweep": {"grdi": {}}}, "did you mean 'grid'"),
    ({"base": "nope.yaml"}, "not found"),
])
def test_bad_batch_files(tmp_path, doc, words):
    with pytest.raises(UserError, match=words):
        expand(_batch(tmp_path, doc))


SMALL = {"base": PD, "set": {"duration": 0.1, "checks": {"converges": False}},
         "sweep": {"grid": {"latency.actuator": ["0ms", "4.5ms"], "controller.omega": [10, 20]}}}


def _signals(out):
    return {p.name: read_log(p).signal("/joint_states").fields["position"] for p in sorted(out.glob("*.mcap"))}


def test_local_batch_summary_resume_and_force(tmp_path, cache):
    p = _batch(tmp_path, SMALL)
    out = tmp_path / "out"
    _, jobs, summaries = run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    assert [(s["status"], s.get("reason")) for s in summaries] == [("completed", "")] * 4
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 4 and {"latency.actuator", "controller.omega", "check:lyapunov_nonincreasing",
                               "max_error_after_half", "worst_V_increase", "rms_torque", "wall_s"} <= set(rows[0])
    md = (out / "report.md").read_text()
    assert "stability_map.png" in md and (out / "stability_map.png").stat().st_size > 1000
    assert (out / "checks.png").is_file() and (out / "metric.png").is_file()
    before = {f: f.stat().st_mtime_ns for f in out.glob("*.mcap")}
    run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)  # complete logs: nothing re-run
    assert {f: f.stat().st_mtime_ns for f in out.glob("*.mcap")} == before
    (out / f"{jobs[0].id}.mcap").unlink()
    run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)  # only the missing one
    after = {f: f.stat().st_mtime_ns for f in out.glob("*.mcap")}
    assert sum(after[f] != before.get(f) for f in after) == 1
    run_batch(p, out, n_jobs=1, force=True, cache_dir=cache, quiet=True)
    assert all(f.stat().st_mtime_ns != before[f] for f in out.glob("*.mcap"))


def test_dask_local_cluster_gives_the_same_results_as_local(tmp_path, cache):
    p = _batch(tmp_path, SMALL)
    run_batch(p, tmp_path / "local", n_jobs=2, cache_dir=cache, quiet=True)
    _, _, summaries = run_batch(p, tmp_path / "dask", n_jobs=2, local_cluster=True, quiet=True)
    assert len(summaries) == 4
    a, b = _signals(tmp_path / "local"), _signals(tmp_path / "dask")
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_a_killed_worker_is_recorded_as_crashed_and_rerun(tmp_path, cache):
    doc = {"base": PD, "set": {"checks": {"converges": False}},
           "sweep": {"grid": {"duration": [8, 0.2]}}}  # the long run gets killed, the short one goes on
    slow = _batch(tmp_path, doc, "slow.yaml")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "batch", str(slow), "-o", str(out), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    part = None
    deadline = time.time() + 60
    while time.time() < deadline:
        parts = list(out.glob("*.mcap.part"))
        if parts and parts[0].stat().st_size > 200_000:
            part = parts[0]
            break
        time.sleep(0.2)
    assert part is not None, proc.stderr.read().decode()
    # kill the worker (the batch process's child), not the batch
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    for c in children:
        os.kill(int(c), signal.SIGKILL)
    proc.wait(timeout=60)
    crashed = json.loads((out / part.name.replace(".mcap.part", ".json")).read_text())
    assert crashed["status"] == "crashed" and "signal 9" in crashed["reason"]
    log = read_log(out / part.name.replace(".part", ""))
    assert log.truncated and len(log.signal("/joint_states").t_ns) > 100
    others = [json.loads(f.read_text()) for f in out.glob("*.json") if f.name != part.name.replace(".mcap.part", ".json")]
    assert [o["status"] for o in others] == ["completed"]  # the other run finished
    assert proc.returncode == 1
    done = {f.name: f.stat().st_mtime_ns for f in out.glob("*.mcap")}
    _, _, summaries = run_batch(slow, out, cache_dir=cache, quiet=True)  # redo only the crashed run
    assert sorted(s["status"] for s in summaries) == ["completed", "completed"]
    again = {f.name: f.stat().st_mtime_ns for f in out.glob("*.mcap")}
    assert [n for n in again if again[n] != done.get(n)] == [part.name.replace(".part", "")]


def test_ctrl_c_keeps_finished_logs_and_the_summary_and_resume_finishes(tmp_path, cache):
    # a short run, then two long ones (120 s simulated: about two seconds with the native units and the
    # compiled loop), so that the Ctrl-C sent right after the first summary appears finds the others running
    doc = {"base": PD, "set": {"checks": {"converges": False}}, "sweep": {"grid": {"duration": [0.3, 120, 121]}}}
    p = _batch(tmp_path, doc)
    out = tmp_path / "out"
    # as from a terminal: SIGINT handled (a test session started in the background of a non-interactive shell
    # ignores SIGINT, and its children inherit that)
    proc = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "batch", str(p), "-o", str(out), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 90
    while time.time() < deadline and not list(out.glob("*.json")):
        time.sleep(0.1)
    time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the batch and its worker
    proc.wait(timeout=60)
    assert proc.returncode == 130, (proc.stdout.read().decode()[-2000:], proc.stderr.read().decode()[-2000:])
    rows = list(csv.DictReader(open(out / "summary.csv")))
    status = {float(r["duration"]): r["status"] for r in rows}
    assert status[0.3] == "completed" and status[120.0] in ("interrupted", "not run") and status[121.0] in (
        "interrupted", "not run")
    for f in out.glob("*.mcap"):
        assert read_log(f).complete  # the interrupted run finished its log too
    _, jobs, summaries = run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    assert [s["status"] for s in summaries] == ["completed"] * 3, summaries


def test_one_figure_per_quantity_in_the_csv_the_json_the_report_and_the_check(tmp_path, cache):
    """summary.csv, the run's JSON summary, `validate --json` and the check itself give the same
    worst V increase and the same max error after half the run, for the same log."""
    from mocosim.pipeline.validation.validate import to_json, validate_log

    p = _batch(tmp_path, {"base": PD, "set": {"duration": 0.3, "checks": {"converges": False}},
                          "sweep": {"grid": {"latency.actuator": ["0ms", "4.5ms"]}}})
    out = tmp_path / "out"
    run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    for row in csv.DictReader(open(out / "summary.csv")):
        log = out / f"{row['id']}.mcap"
        rep = validate_log(log)
        check = next(r for r in rep.results if r.check == "lyapunov_nonincreasing")
        js = json.loads(to_json([rep]))[0]
        summary = json.loads((out / f"{row['id']}.json").read_text())
        worst = check.values["worst_increase"]
        assert float(row["worst_V_increase"]) == worst == summary["metrics"]["worst_V_increase"]
        assert js["metrics"]["worst_V_increase"] == worst
        assert next(c for c in js["checks"] if c["check"] == "lyapunov_nonincreasing")["worst_increase"] == worst
        # max error after half: over the second half of the run, recomputed here from the log
        rd_e = rep.derived["e_max"]
        t, e = rd_e
        assert float(row["max_error_after_half"]) == pytest.approx(float(e[t >= 0.15 - 1e-9].max()), rel=0, abs=0)


def test_stability_map_margin_uses_the_bases_own_xi_and_period(tmp_path):
    from mocosim.pipeline.batch.report import _ct_loop
    from mocosim.pipeline.batch.sweep import Job

    ct = Path(ROOT / "scenarios" / "panda_computed_torque.yaml")
    assert _ct_loop([Job("a", ct, {}, {"controller.xi": 0.7, "period": "2ms", "duration": 2})], ct.name) == (0.7, 2e-3)
    assert _ct_loop([Job("b", Path(PD), {}, {})], Path(PD).name) is None  # PD + gravity: no curve drawn


def test_sweep_claims_hold_fail_and_name_what_broke_them():
    from mocosim.pipeline.batch.report import sweep_claims
    from mocosim.pipeline.batch.sweep import BatchFile

    b = BatchFile.model_validate({"claims": [{"metric": "max_error_after_half", "decreases_with": "controller.omega"}]})
    row = lambda om, v, lat="0ms", status="completed": {"id": f"r{om}{lat}", "base": "x.yaml", "controller.omega": om,
                                                         "latency.actuator": lat, "status": status, "passed": True,
                                                         "max_error_after_half": v}
    ok = [row(5, 0.04), row(10, 0.014), row(20, 0.004), row(5, 0.05, "2ms"), row(10, 0.02, "2ms")]
    assert sweep_claims(b, ok)[0][1] is True
    bad = ok[:2] + [row(20, 0.02)] + ok[3:]
    (text, holds, detail), = sweep_claims(b, bad)
    assert holds is False and "0.02 at controller.omega = 20, not below 0.014 at 10" in detail
    ended = ok[:2] + [row(20, "", status="ended_early")]
    assert sweep_claims(b, ended)[0][1] is False
    b2 = BatchFile.model_validate({"claims": [{"metric": "max_error_after_half", "decreases_with": "period"}]})
    assert "not swept" in sweep_claims(b2, ok)[0][2]


def test_the_model_error_batch_shows_the_error_fall_with_omega(tmp_path, cache):
    """[14.28] on the shipped batch, shortened: the CLI exits 0 only when the sweep claim holds."""
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    doc = yaml.safe_load((ROOT / "scenarios" / "batch_ct_model_error.yaml").read_text())
    doc["base"] = str(ROOT / "scenarios" / doc["base"])
    doc["set"]["duration"] = 1
    doc["set"]["checks"]["converges"]["t_settle"] = 0.5
    doc["sweep"]["grid"]["controller.omega"] = [10, 20, 40]
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["batch", str(p), "-j", "2", "-q", "-o", str(tmp_path / "out")],
                           env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0, r.output
    assert "holds sweep claim: max_error_after_half decreases with controller.omega" in r.output
    assert "## Sweep claims" in (tmp_path / "out" / "report.md").read_text()


def test_figure_axes_carry_units_and_a_scale_that_shows_small_values():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mocosim.pipeline.batch.report import _scale, axis_label

    table = [{"latency.actuator": "2ms", "controller.omega": 10, "period": "1ms"}]
    assert axis_label(table, "latency.actuator") == "latency.actuator [ms]"
    assert axis_label(table, "controller.omega") == "controller.omega [rad/s]"
    assert axis_label(table, "max_error_after_half") == "max_error_after_half [rad]"
    assert axis_label(table, "controller.xi") == "controller.xi"
    fig, axes = plt.subplots(1, 4)
    _scale(axes[0], "y", [5.8e-8, 1e-3])          # a decade or more, positive: log
    _scale(axes[1], "y", [0.0, 5.8e-8, 1e-3])     # a zero among small values: symlog down to the smallest
    _scale(axes[2], "y", [1.0, 2.0, 3.0])         # less than a decade: linear
    _scale(axes[3], "x", [10, 20, 40, 80])        # omega from 10 to 80: stays linear (under a decade)
    assert [ax.get_yscale() for ax in axes[:3]] == ["log", "symlog", "linear"] and axes[3].get_xscale() == "linear"
    assert axes[1].yaxis.get_transform().linthresh == 5.8e-8  # 5.8e-8 is not drawn as "0"
    plt.close(fig)


def test_report_md_says_why_a_check_failed_and_why_a_run_ended(tmp_path):
    """The report's table (rendered by GitHub's own renderer) carries the failing check's detail
    and the reason a run ended early, not only their names."""
    import cmarkgfm

    from mocosim.pipeline.batch.report import write_summary
    from mocosim.pipeline.batch.sweep import BatchFile, Job

    jobs = [Job("a", Path(PD), {"controller.omega": 10}), Job("b", Path(PD), {"controller.omega": 20})]
    summaries = [{"id": "a", "status": "completed", "passed": False, "checks": {"converges": "fail"},
                  "why": {"converges": "FAIL: max |e| after 1 s = 0.02 rad | above eps"}, "metrics": {}, "reason": ""},
                 {"id": "b", "status": "ended_early", "passed": False, "checks": {}, "metrics": {},
                  "reason": "guard: |plant.q[2]| > 100 at t = 0.4 s"}]
    _, md = write_summary(BatchFile.model_validate({}), jobs, summaries, tmp_path)
    html = cmarkgfm.github_flavored_markdown_to_html(md.read_text())
    row_a = next(r for r in html.split("<tr>") if "<td>a</td>" in r)
    assert "<strong>converges</strong>: FAIL: max |e| after 1 s = 0.02 rad | above eps" in row_a
    row_b = next(r for r in html.split("<tr>") if "<td>b</td>" in r)
    assert row_b.count("<td>") == 6 and "guard: |plant.q[2]| &gt; 100 at t = 0.4 s" in row_b


def test_every_figure_has_a_title_and_labelled_axes(tmp_path, monkeypatch):
    """Each axes of the three figures, caught as it is saved: a title, both axis labels, units
    where the quantity has one, and 150 dpi."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from mocosim.pipeline.batch.report import write_summary
    from mocosim.pipeline.batch.sweep import BatchFile, Job

    saved = {}

    def record(fig, path, dpi=None, **kw):
        saved[Path(path).name] = (dpi, [(ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes])

    monkeypatch.setattr(Figure, "savefig", record)
    ct = str(ROOT / "scenarios" / "panda_computed_torque.yaml")
    jobs, summaries = [], []
    for k, (lat, om) in enumerate([(lat, om) for lat in ("0ms", "5ms") for om in (10, 40)]):
        jobs.append(Job(f"r{k}", Path(ct if k % 2 else PD), {"latency.actuator": lat, "controller.omega": om}))
        summaries.append({"id": f"r{k}", "status": "ended_early" if k == 3 else "completed", "passed": k == 0,
                          "checks": {"converges": "pass" if k == 0 else "fail", "vdot_bound": "skip"},
                          "metrics": {"max_error_after_half": 10.0 ** -(k + 3)}, "reason": ""})
    batch = BatchFile.model_validate({"report": {"map": ["latency.actuator", "controller.omega"],
                                                 "check": "converges", "metric": "max_error_after_half"}})
    write_summary(batch, jobs, summaries, tmp_path)
    assert set(saved) == {"stability_map.png", "metric.png", "checks.png"}
    for name, (dpi, axes) in saved.items():
        assert dpi == 150 and axes, name
        for title, xlabel, ylabel in axes:
            assert title and xlabel or name == "checks.png", (name, title, xlabel)
            assert title and ylabel, (name, title, ylabel)
    assert saved["stability_map.png"][1][0][1:] == ("latency.actuator [ms]", "controller.omega [rad/s]")
    assert saved["metric.png"][1][0][2] == "max_error_after_half [rad]"
    assert len(saved["checks.png"][1]) == 2 and saved["checks.png"][1][0][2] == "runs"  # one panel per base


def test_a_sweep_of_200_runs_on_a_dask_cluster_started_as_users_start_one(tmp_path, cache):
    """`dask scheduler` and two `dask worker` processes (not a LocalCluster), `mocosim batch
    --scheduler`: every run comes back, each log is the run its summary names (its payload mass
    in the log's own resolved scenario), and two of them equal the same runs made here, sample
    for sample."""
    from dask_cluster import dask_cluster
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    doc = {"base": PD, "set": {"duration": 0.02, "checks": {"converges": False}},
           "sweep": {"random": {"count": 200, "seed": 3, "params": {"plant.model.payload.mass": {"uniform": [0, 2]}}}}}
    p = _batch(tmp_path, doc)
    out = tmp_path / "out"
    with dask_cluster(2, env={"MOCOSIM_CACHE": str(cache)}) as address:
        proc = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "batch", str(p), "-o", str(out), "-q",
                               "--scheduler", address], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 200 and {r["status"] for r in rows} == {"completed"}
    _, jobs = expand(p)
    logs = sorted(out.glob("*.mcap"))
    assert sorted(f.stem for f in logs) == sorted(j.id for j in jobs)
    for job in jobs[:3] + jobs[-3:]:
        log = read_log(out / f"{job.id}.mcap")
        assert log.scenario["plant"]["model"]["payload"]["mass"] == job.swept["plant.model.payload.mass"]
    for job in (jobs[0], jobs[-1]):
        here, _ = run_scenario(Scenario.load(PD, job.overrides), tmp_path / "here", cache_dir=cache)
        a = read_log(here).signal("/joint_states").fields["position"]
        b = read_log(out / f"{job.id}.mcap").signal("/joint_states").fields["position"]
        assert a.shape == (21, 7) and np.array_equal(a, b)


def test_report_md_counts_each_check_names_the_first_failure_and_explains_the_torque_limit_once(tmp_path):
    """The headline: per check, the runs it held in, failed in and did not judge. Each run's line: its
    first violated check (by the time of its first violation) with why, the others by name; a
    `bounded` failing on the torque limits is explained once above the table, not in every row."""
    import cmarkgfm

    from mocosim.pipeline.batch.report import TORQUE_NOTE, write_summary
    from mocosim.pipeline.batch.sweep import BatchFile, Job

    torque = "FAIL: exceeds its bound: |tau commanded| / limit (joint panda_joint1) at 300% of its bound"
    jobs = [Job(x, Path(PD), {"controller.omega": w}) for x, w in (("a", 10), ("b", 20), ("c", 40))]
    summaries = [
        {"id": "a", "status": "completed", "passed": True, "checks": {"converges": "pass", "bounded": "pass"},
         "metrics": {}, "reason": ""},
        {"id": "b", "status": "completed", "passed": False, "checks": {"converges": "fail", "bounded": "fail"},
         "why": {"converges": "FAIL: max |e| = 0.3 rad", "bounded": torque}, "first": {"converges": 0.5, "bounded": 0.0},
         "metrics": {}, "reason": ""},
        {"id": "c", "status": "completed", "passed": False, "checks": {"converges": "fail", "bounded": "skip"},
         "why": {"converges": "FAIL: max |e| = 0.1 rad"}, "first": {"converges": 1.0}, "metrics": {}, "reason": ""}]
    _, md = write_summary(BatchFile.model_validate({}), jobs, summaries, tmp_path)
    text = md.read_text()
    html = cmarkgfm.github_flavored_markdown_to_html(text)
    counts = {r.split("<td>")[1].split("<")[0]: [c.split("<")[0] for c in r.split("<td>")[2:]]
              for r in html.split("<tr>") if r.count("<td>") == 4}
    assert counts == {"bounded": ["1", "1", "1"], "converges": ["1", "2", "0"]}
    assert text.count("the law commands more torque than the robot's limits") == 1
    row_b = next(r for r in html.split("<tr>") if "<td>b</td>" in r)
    cells = [c.split("</td>")[0] for c in row_b.split("<td>")[1:]]
    assert cells[3] == f"<strong>bounded</strong>: {TORQUE_NOTE}" and cells[4] == "converges"
    assert "300%" not in text  # the torque detail is not repeated per run
    row_c = next(r for r in html.split("<tr>") if "<td>c</td>" in r)
    assert "<strong>converges</strong>: FAIL: max |e| = 0.1 rad" in row_c


def test_an_exploratory_batch_exits_0_when_its_runs_ran(tmp_path, cache, monkeypatch):
    """A sweep built to cross the boundary fails some checks: `batch` exits 1, `batch --explore` 0;
    both write the same summary."""
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    p = _batch(tmp_path, SMALL)
    r = CliRunner().invoke(main, ["batch", str(p), "-o", str(tmp_path / "o1"), "-q"])
    assert r.exit_code == 1, r.output
    r = CliRunner().invoke(main, ["batch", str(p), "-o", str(tmp_path / "o2"), "-q", "--explore"])
    assert r.exit_code == 0, r.output
    a, b = ((tmp_path / o / "summary.csv").read_text().splitlines() for o in ("o1", "o2"))
    assert [x.split(",")[:6] for x in a] == [x.split(",")[:6] for x in b]


PRELOAD_CHECK = r"""
import sys, tempfile
from pathlib import Path
from mocosim.pipeline.batch import batch as B
from mocosim.pipeline.batch.sweep import expand
B._preload()
before = set(sys.modules)
_, jobs = expand(Path(sys.argv[1]))
summary = B.run_job(jobs[0], Path(tempfile.mkdtemp()), Path(sys.argv[2]))
assert summary["status"] == "completed", summary
print(" ".join(sorted(m for m in set(sys.modules) - before if m.split(".")[0] in ("mocosim", "mcap", "fmpy", "pinocchio",
                                                                                 "zstandard", "yaml", "click"))))
"""


def test_a_forked_run_imports_nothing_of_mocosim_or_its_libraries_the_batch_did_not_preload(tmp_path, cache):
    """What a batch's parent imports before forking its runs (batch._preload) is all a run imports of mocosim,
    mcap, fmpy and pinocchio: each forked run would otherwise import it again (0.1 s a run). The run builds
    its FMUs (a cache holding only the native libraries: a payload sweep's runs each build one)."""
    fresh = tmp_path / "cache"
    fresh.mkdir()
    if (Path(cache) / "native").is_dir():
        (fresh / "native").symlink_to(Path(cache) / "native")
    cache = fresh
    bf = tmp_path / "b.yaml"
    bf.write_text(yaml.safe_dump({"base": str(ROOT / "scenarios" / "panda_computed_torque.yaml"), "set": {"duration": 0.05},
                                  "sweep": {"grid": {"controller.omega": [10]}}}))
    out = subprocess.run([sys.executable, "-c", PRELOAD_CHECK, str(bf), str(cache)], capture_output=True, text=True,
                         cwd=tmp_path, env={**os.environ, "MOCOSIM_CLEAN_EXIT": "0"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "", f"imported by the run itself: {out.stdout.strip()}"


def test_chunk_sizes_leave_work_for_every_worker_to_the_end():
    from mocosim.pipeline.batch.batch import CHUNK_MAX, chunk_size

    assert [chunk_size(p, 2) for p in (1, 3, 4, 8, 40, 1000)] == [1, 1, 1, 2, 10, CHUNK_MAX]
    left, chunks = 20, []
    while left:
        chunks.append(chunk_size(left, 1))
        left -= chunks[-1]
    assert chunks == [10, 5, 2, 1, 1, 1]  # halving: the last runs go one by one


def test_a_worker_runs_its_chunk_in_one_process_and_a_crash_ends_only_the_run_it_was_in(tmp_path, cache, monkeypatch):
    """-j 1 over 6 runs: the first worker takes 3 (chunk_size). The second run kills it (SIGKILL, as a
    segfault would): that run is recorded crashed, with the signal; the third, which it had not begun,
    goes back to the runs left (the next worker takes 2 of those 4, then 1 and 1); every other run
    completes."""
    from mocosim.pipeline.batch import batch as B

    doc = {"base": PD, "set": {"duration": 0.05, "checks": {"converges": False}},
           "sweep": {"grid": {"controller.omega": [10, 11, 12, 13, 14, 15]}}}
    p = _batch(tmp_path, doc)
    _, jobs = expand(p)
    victim = jobs[1].id
    real = B.run_job
    pids = tmp_path / "pids"
    pids.mkdir()

    def run_job(job, out_dir, cache_dir=None, keep_report=False):
        (pids / job.id).write_text(str(os.getpid()))
        if job.id == victim:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(job, out_dir, cache_dir, keep_report)

    monkeypatch.setattr(B, "run_job", run_job)
    _, _, summaries = run_batch(p, tmp_path / "out", n_jobs=1, cache_dir=cache, quiet=True)
    by_id = {s["id"]: s for s in summaries}
    assert by_id[victim]["status"] == "crashed" and "signal 9" in by_id[victim]["reason"]
    assert all(by_id[j.id]["status"] == "completed" for j in jobs if j.id != victim)
    pid = [(pids / j.id).read_text() for j in jobs]
    groups = [[k + 1 for k in range(6) if pid[k] == w] for w in dict.fromkeys(pid)]
    assert groups == [[1, 2], [3, 4], [5], [6]]  # 3 of 6 (2 killed it), then 2 of the 4 left, then 1 and 1
