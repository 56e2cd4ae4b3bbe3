"""Bad input gets exit 2 and a message naming file, key and what was expected; faults end one
run and lose nothing; runs are deterministic; archives and ids cannot escape their folders."""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import units
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.scenario.expand import Scenario

ROOT = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load((ROOT / "scenarios" / "panda_pd_gravity.yaml").read_text())


def _merge(base, patch):
    out = dict(base)
    for k, v in patch.items():
        if v is ... and k in out:
            del out[k]
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def _generic(cache, tmp, **patch):
    clock = build_block_fmu(units.Clock, None, cache)
    pas = build_block_fmu(units.Pass, None, cache)
    doc = {"period": "1ms", "duration": "10ms",
           "units": [{"name": "clock", "fmu": str(clock)}, {"name": "a", "fmu": str(pas)}, {"name": "b", "fmu": str(pas)}],
           "connections": [{"from": "clock.y", "to": "a.u"}]}
    doc.update(patch)
    return doc


# (id, document patch or raw text, words expected in the message)
RUN_CASES = [
    ("malformed_yaml", "robot: [panda\nperiod: 1ms", ["malformed YAML", "line"]),
    ("top_level_list", "- 1\n- 2\n", ["mapping"]),
    ("unknown_top_key", {"robto": "panda"}, ["robto", "did you mean 'robot'"]),
    ("unknown_plant_key", {"plant": {"q00": 0}}, ["plant.q00", "did you mean 'q0'"]),
    ("unknown_law_param", {"controller": {"Kpp": 1}}, ["controller.Kpp", "did you mean 'Kp'"]),
    ("period_not_a_duration", {"period": "abc"}, ["period", "duration such as"]),
    ("negative_duration", {"duration": "-1 s"}, ["duration", ">= 0"]),
    ("absurd_period", {"period": 1.797693134862316e+299}, ["period", "146 years"]),  # found by hypothesis
    ("negative_sensor_latency", {"latency": {"sensor": "-1ms"}}, ["latency.sensor", ">= 0"]),
    ("non_numeric_latency", {"latency": {"actuator": "soon"}}, ["latency.actuator", "duration such as"]),
    ("duration_not_multiple", {"duration": "1.0005 s"}, ["duration", "multiple of the period"]),
    ("unit_period_not_multiple", {"period": "2ms", "controller": {"period": "3ms"}}, ["controller.period", "multiple"]),
    ("unknown_robot", {"robot": "pandaa"}, ["robot", "did you mean 'panda'"]),
    ("unknown_law", {"controller": {"law": "pd_gravitty"}}, ["controller.law", "did you mean 'pd_gravity'"]),
    ("unknown_trajectory", {"trajectory": {"kind": "cubic"}}, ["trajectory.kind", "valid:"]),
    ("gains_wrong_length", {"controller": {"Kp": [1, 2, 3, 4, 5, 6]}}, ["controller.Kp", "7 numbers", "7-joint"]),
    ("gains_not_numbers", {"controller": {"Kd": "stiff"}}, ["controller.Kd", "unknown configuration"]),
    ("gain_is_bool", {"controller": {"Kp": True}}, ["controller.Kp", "boolean"]),
    ("q0_wrong_length", {"plant": {"q0": [0, 0]}}, ["plant.q0", "7 numbers"]),
    ("q0_unknown_configuration", {"plant": {"q0": "hoem"}}, ["plant.q0", "did you mean 'home'"]),
    ("missing_controller", {"controller": ...}, ["controller", "required"]),
    ("missing_robot", {"robot": ...}, ["robot", "required"]),
    ("negative_payload", {"plant": {"model": {"payload": {"mass": -1}}}}, ["plant.model.payload.mass", "greater than or equal"]),
    ("bad_initial", {"latency": {"initial": "never"}}, ["latency.initial"]),
    ("q_goal_nan", {"trajectory": {"q_goal": [float("nan")] * 7}}, ["trajectory.q_goal", "finite"]),
    ("unknown_check", {"checks": {"lyapunov": {}}}, ["checks.lyapunov", "did you mean"]),
    ("check_not_mapping", {"checks": {"converges": 3}}, ["checks.converges", "true, false or a mapping"]),
    ("urdf_missing", {"robot": "nothere.urdf"}, ["robot", "No such file"]),
    ("guard_unknown_variable", {"guards": {"plant.dqq": 1.0}}, ["guards", "did you mean 'dq'"]),
    ("task_law_joint_trajectory", {"controller": {"law": "task_pid", "Kp": ..., "Kd": ...}},
     ["trajectory.kind", "needs", "X_d"]),
]


def _run_cli(args):
    r = CliRunner().invoke(main, args, catch_exceptions=True)
    return r.exit_code, r.output + (str(r.exception) if r.exception and not isinstance(r.exception, SystemExit) else "")


@pytest.mark.parametrize("case, patch, words", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_bad_scenarios(tmp_path, case, patch, words):
    f = tmp_path / f"{case}.yaml"
    f.write_text(patch if isinstance(patch, str) else yaml.safe_dump(_merge(BASE, patch)))
    code, out = _run_cli(["run", str(f), "-o", str(tmp_path)])
    assert code == 2, out
    assert "Traceback" not in out and str(f) in out
    for w in words:
        assert w in out, out


def test_corrupt_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_merge(BASE, {"robot": str(bad)})))
    code, out = _run_cli(["run", str(f)])
    assert code == 2 and "robot" in out and "cannot" in out and "Traceback" not in out


def test_bad_set_overrides(tmp_path):
    scen = str(ROOT / "scenarios" / "panda_pd_gravity.yaml")
    code, out = _run_cli(["run", scen, "--set", "duration"])
    assert code == 2 and "--set" in out and "key=value" in out
    code, out = _run_cli(["run", scen, "--set", "controler.Kp=3"])
    assert code == 2 and "controler" in out and "did you mean 'controller'" in out
    code, out = _run_cli(["run", str(tmp_path / "missing.yaml")])
    assert code == 2 and "not found" in out


GENERIC_CASES = [
    ("unknown_variable", {"connections": [{"from": "clock.yy", "to": "a.u"}]}, ["connections[0].src", "did you mean 'y'"]),
    ("unknown_unit", {"connections": [{"from": "clok.y", "to": "a.u"}]}, ["connections[0].src", "did you mean 'clock'"]),
    ("feedthrough_loop", {"connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}]},
     ["zero-latency feedthrough loop", "a.y", "b.y"]),
    ("to_an_output", {"connections": [{"from": "clock.y", "to": "a.y"}]}, ["not an input"]),
    ("fed_twice", {"connections": [{"from": "clock.y", "to": "a.u"}, {"from": "b.y", "to": "a.u"}]}, ["fed twice"]),
    ("fmu_missing", {"units": [{"name": "x", "fmu": "nothere.fmu"}]}, ["units[0].fmu", "not found"]),
    ("unit_period", {"period": "2ms", "units": None}, ["period", "not a multiple"]),
    ("unknown_builtin", {"units": [{"name": "x", "fmu": {"kind": "law", "name": "pd_grav", "robot": "panda"}}]},
     ["units[0].fmu.name", "did you mean 'pd_gravity'"]),
    ("latency_negative", {"connections": [{"from": "clock.y", "to": "a.u", "latency": "-1ms"}]},
     ["connections.0.latency", ">= 0"]),
]


@pytest.mark.parametrize("case, patch, words", GENERIC_CASES, ids=[c[0] for c in GENERIC_CASES])
def test_bad_generic_scenarios(tmp_path, cache, case, patch, words):
    doc = _generic(cache, tmp_path)
    if patch.get("units", 0) is None:
        doc["units"][1]["period"] = "3ms"
        patch = {k: v for k, v in patch.items() if k != "units"}
    doc.update(patch)
    f = tmp_path / f"{case}.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _run_cli(["run", str(f), "-o", str(tmp_path)])
    assert code == 2, out
    assert "Traceback" not in out
    for w in words:
        assert w.replace("connections.0", "connections[0]") in out or w in out, out


def test_corrupt_and_escaping_fmus(tmp_path, cache):
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip at all")
    evil = tmp_path / "evil.fmu"
    good = build_block_fmu(units.Pass, None, cache)
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../../escaped.txt", "x")
    for fmu, words in ((junk, "not a readable FMU"), (evil, "escapes its extraction folder")):
        doc = _generic(cache, tmp_path)
        doc["units"][1]["fmu"] = str(fmu)
        f = tmp_path / "s.yaml"
        f.write_text(yaml.safe_dump(doc))
        code, out = _run_cli(["run", str(f), "-o", str(tmp_path)])
        assert code == 2 and words in out and "Traceback" not in out, out
    assert not (tmp_path.parent / "escaped.txt").exists()


def test_bad_logs_for_validate_view_info(tmp_path, cache):
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    for cmd in ("validate", "view", "info", "replay"):
        code, out = _run_cli([cmd, str(tmp_path / "missing.mcap")])
        assert code == 2 and "not found" in out, (cmd, out)
        code, out = _run_cli([cmd, str(text)] + (["--save", str(tmp_path / "x.rrd")] if cmd == "view" else []))
        assert code == 2 and "not a readable MCAP" in out and "Traceback" not in out, (cmd, out)
    # a generic run has no law to validate
    doc = _generic(cache, tmp_path)
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _run_cli(["run", str(f), "-o", str(tmp_path)])
    assert code == 0, out
    code, out = _run_cli(["validate", out.strip().splitlines()[-1]])
    assert code == 2 and "nothing to validate" in out


BATCH_CASES = [
    ({"base": "panda_pd_gravity.yaml", "sweep": {"grid": {"controller.omega": []}}}, ["sweep.controller.omega", "empty"]),
    ({"base": "panda_pd_gravity.yaml", "sweep": {"zip": {"a": [1], "b": [1, 2]}}}, ["sweep.zip", "one length"]),
    ({"sweep": {"grid": {"controller.omega": [1]}}}, ["base"]),
    ({"base": "panda_pd_gravity.yaml", "swep": {}}, ["swep", "did you mean 'sweep'"]),
    ({"base": "panda_pd_gravity.yaml", "sweep": {"random": {"count": 2, "params": {"x": {"uniform": [0, 1], "normal": [0, 1]}}}}},
     ["sweep.random.params.x", "exactly one"]),
    ({"base": "nothere.yaml"}, ["base", "not found"]),
]


@pytest.mark.parametrize("doc, words", BATCH_CASES)
def test_bad_batches(tmp_path, doc, words):
    scen_dir = tmp_path
    (scen_dir / "panda_pd_gravity.yaml").write_text((ROOT / "scenarios" / "panda_pd_gravity.yaml").read_text())
    f = scen_dir / "b.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _run_cli(["batch", str(f), "-o", str(tmp_path / "out"), "-q"])
    assert code == 2 and "Traceback" not in out, out
    for w in words:
        assert w in out, out


def test_bad_batch_options_and_gates(tmp_path):
    f = tmp_path / "b.yaml"
    f.write_text(yaml.safe_dump({"base": str(ROOT / "scenarios" / "panda_pd_gravity.yaml")}))
    code, out = _run_cli(["batch", str(f), "--scheduler", "tcp://127.0.0.1:1", "--local-cluster"])
    assert code == 2 and "not both" in out
    code, out = _run_cli(["gate", str(tmp_path / "nosuite.yaml")])
    assert code == 2 and "not found" in out
    for doc, words in (({"runs": []}, "no runs"),
                       ({"runs": [{"scenario": "x.yaml", "expect": {"converges": "passs"}}]}, "runs[0].expect.converges"),
                       ({"runz": []}, "did you mean 'runs'")):
        s = tmp_path / "suite.yaml"
        s.write_text(yaml.safe_dump(doc))
        code, out = _run_cli(["gate", str(s)])
        assert code == 2 and words in out and "Traceback" not in out, out


# ---- property-based: any scenario document -> a scenario or a UserError, nothing else ----
KEYS = ["robot", "period", "duration", "plant", "controller", "trajectory", "latency", "checks", "seed", "name",
        "q0", "Kp", "Kd", "law", "kind", "q_goal", "sensor", "actuator", "initial", "model", "payload", "mass",
        "units", "connections", "record", "guards", "omega", "xi", "T", "friction", "zzz"]
leaf = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from(["1ms", "0.5 s", "panda", "pd_gravity", "home", "-3ms", "x", "quintic", ""]),
                 st.lists(st.floats(-3, 3), max_size=8))
doc_strategy = st.recursive(leaf, lambda children: st.one_of(
    st.lists(children, max_size=4), st.dictionaries(st.sampled_from(KEYS), children, max_size=6)), max_leaves=25)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(KEYS), doc_strategy, max_size=8))
def test_fuzz_scenario_documents(doc):
    try:
        Scenario(doc, "fuzz.yaml")
    except UserError as exc:
        assert str(exc).startswith("fuzz.yaml")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["controller", "plant", "latency", "trajectory", "period", "duration"]),
                       doc_strategy, max_size=3))
def test_fuzz_patches_of_a_valid_scenario(patch):
    try:
        Scenario(_merge(BASE, patch), "fuzz.yaml")
    except UserError as exc:
        assert str(exc).startswith("fuzz.yaml")


# ---- faults inside a run ---------------------------------------------------------------
@pytest.mark.parametrize("mode, words", [(1, "injected fault"), (2, "non-finite output"), (3, "diverged"),
                                         (0, "wall-clock limit")])
def test_faults_end_the_run_keep_the_log_and_fail_validation(tmp_path, cache, mode, words):
    faulty = build_block_fmu(units.Faulty, None, cache)
    doc = _generic(cache, tmp_path)
    doc["units"].append({"name": "f", "fmu": str(faulty), "values": {"t_fault": 0.005, "mode": mode}})
    doc["connections"].append({"from": "clock.y", "to": "f.u"})
    doc["guards"] = {"f.y": 1e3}
    if mode == 0:
        doc["duration"] = "600 s"
        doc["wall_limit"] = "0.5 s"
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _run_cli(["run", str(f), "-o", str(tmp_path)])
    assert code == 1, out
    log = read_log(out.strip().splitlines()[-1])
    assert log.complete and log.run["status"] == "ended_early" and words in log.run["reason"]
    assert log.run["unit"] == ("f" if mode else "") and float(log.run["t_end_ns"]) > 0
    assert len(log.signal("/f/y").t_ns) >= 5  # what happened before the fault is kept


def test_a_fault_in_one_batch_run_does_not_stop_the_others(tmp_path, cache):
    from mocosim.pipeline.batch.batch import run_batch

    f = tmp_path / "b.yaml"
    f.write_text(yaml.safe_dump({"base": str(ROOT / "scenarios" / "panda_pd_gravity.yaml"),
                                 "set": {"duration": 0.2, "checks": {"converges": False}},
                                 "sweep": {"grid": {"guards": [{"plant.dq": 1000}, {"plant.dq": 1e-3}]}}}))
    _, jobs, summaries = run_batch(f, tmp_path / "out", n_jobs=2, cache_dir=cache, quiet=True)
    assert sorted(s["status"] for s in summaries) == ["completed", "ended_early"]
    assert all(read_log(tmp_path / "out" / f"{j.id}.mcap").complete for j in jobs)


# ---- determinism ----------------------------------------------------------------------
def test_same_scenario_same_signals_across_processes(tmp_path):
    scen = ROOT / "scenarios" / "puma560_pd_differentiated.yaml"  # noise and quantisation included
    logs = []
    for k in range(2):
        out = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(scen), "-o", str(tmp_path / str(k)),
                              "--set", "duration=0.3", "--set", "plant.velocity_noise=0.01", "--no-validate"],
                             capture_output=True, text=True, check=True)
        logs.append(read_log(out.stdout.strip().splitlines()[-1]))
    from mocosim.pipeline.inspect_log import compare_logs
    assert compare_logs(*logs) == []


def test_the_scenario_seed_drives_the_sensor_noise():
    base = ROOT / "scenarios" / "puma560_pd_differentiated.yaml"
    a = Scenario.load(base, ["seed=3", "plant.velocity_noise=0.01"])
    b = Scenario.load(base, ["seed=3", "plant.velocity_noise=0.01", "plant.noise_seed=5"])
    assert int(a.resolved["plant"]["noise_seed"]) == 3 and int(b.resolved["plant"]["noise_seed"]) == 5


def test_a_bug_is_an_internal_error_exit_70_with_its_traceback_kept(tmp_path, cache, monkeypatch):
    """`mocosim run` when mocosim's own code fails inside the run (its recorder, here): exit 70, the
    message says it is a bug, the traceback is written beside the log (which is finished up to there)
    and named; outside a run, an unexpected exception is exit 70 with the traceback on stderr."""
    from mocosim.pipeline.log import recorder

    def broken(self, *args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(recorder._Rows, "add", broken)  # (the Python loop's call)
    monkeypatch.setattr(recorder._Rows, "add_many", broken)  # (the compiled loop's)
    scen = Path(__file__).resolve().parent.parent / "scenarios" / "planar2_computed_torque.yaml"
    r = CliRunner().invoke(main, ["run", str(scen), "-o", str(tmp_path), "--set", "duration=0.01"],
                           env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 70, r.output
    assert "internal error: ZeroDivisionError: a bug (a bug in mocosim; the traceback:" in r.output
    trace = next(tmp_path.glob("*.mcap.traceback.txt"))
    assert 'raise ZeroDivisionError("a bug")' in trace.read_text() and str(trace) in r.output
    assert read_log(next(tmp_path.glob("*.mcap"))).complete
    code = "import mocosim.pipeline.cli as c; c.main.main = lambda **k: 1 / 0; c.entry()"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 70 and "internal error (a bug in mocosim" in p.stderr and "ZeroDivisionError" in p.stderr
