"""Untrusted input: a log, a scenario or an FMU from someone else is data. It may not make
mocosim read, run or write anything outside what the user asked (exit 2 with a short message,
never a traceback)."""
import os
import shutil
import struct
import zipfile
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

import units
from conftest import recorded_log
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cli import main
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.log.mcap_writer import McapWriter
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.log.urdf_files import confined_urdf, known_roots

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _cli(args, **kw):
    r = CliRunner().invoke(main, args, catch_exceptions=True, **kw)
    out = r.output + (str(r.exception) if r.exception and not isinstance(r.exception, SystemExit) else "")
    return r.exit_code, out


def rewrite_log(src: Path, dst: Path, attachments: dict | None = None, metadata: dict | None = None,
                drop_topics: tuple = (), drop_attachments: tuple = ()):
    """A copy of a log with some attachments or metadata records replaced or added, or the messages of
    some topics or some attachments left out (a crafted log), re-encoded by the `mcap` package's own reader and our
    writer."""
    from mcap.reader import make_reader

    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas, channels, msgs = summary.schemas, summary.channels, list(reader.iter_messages())
        f.seek(0)
        atts = {a.name: a for a in make_reader(f).iter_attachments()}
        f.seek(0)
        metas = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    with open(dst, "wb") as out:
        w = McapWriter(out)
        sid = {k: w.register_schema(s.name, s.encoding, s.data) for k, s in schemas.items()}
        cid = {k: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0), dict(c.metadata))
               for k, c in channels.items()}
        for _, ch, m in msgs:
            if ch.topic not in drop_topics:
                w.add_message(cid[ch.id], m.log_time, m.data, m.publish_time)
        for name, a in atts.items():
            if name in drop_attachments:
                continue
            data = (attachments or {}).get(name, a.data)
            w.add_attachment(a.log_time, a.create_time, name, a.media_type, data)
        for name, data in (attachments or {}).items():  # new ones
            if name not in atts:
                w.add_attachment(0, 0, name, "application/octet-stream", data)
        for name, d in metas.items():
            w.add_metadata(name, (metadata or {}).get(name, d))
        w.finish()
    return dst


def _stl(path: Path, header: bytes) -> Path:
    tri = struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
    path.write_bytes(header.ljust(80, b"\0") + struct.pack("<I", 1) + tri)
    return path


@pytest.fixture(scope="module")
def planar_log(tmp_path_factory, cache):
    return recorded_log(tmp_path_factory, cache, "planar2_computed_torque.yaml", ["duration=0.03"])


# ---- logs are data: view reads no file the log names outside the robot packages -----------------
@pytest.mark.parametrize("ref", ["{secret}", "file://{secret}", "package://example-robot-data/../../../{rel}",
                                 "package://../{rel}", "secret.stl", "package://example-robot-data/%2e%2e/x.stl"])
def test_view_reads_no_mesh_the_log_names_outside_the_robot_packages(tmp_path, planar_log, ref):
    marker = os.urandom(64)  # incompressible: found verbatim in the .rrd if the file was read
    secret = _stl(tmp_path / "secret.stl", marker)
    ref = ref.format(secret=secret, rel=str(secret).lstrip("/"))
    urdf = read_log(planar_log).attachments["robot.urdf"].decode()
    evil = urdf.replace("</link>", f'<visual><geometry><mesh filename="{ref}"/></geometry></visual></link>', 1)
    crafted = rewrite_log(planar_log, tmp_path / "crafted.mcap", attachments={"robot.urdf": evil.encode()})
    code, out = _cli(["view", str(crafted), "--save", str(tmp_path / "out.rrd")])
    assert code == 0, out
    assert marker not in (tmp_path / "out.rrd").read_bytes()


def test_the_robot_packages_meshes_are_kept_and_a_symlink_out_of_them_is_not(tmp_path):
    from mocosim.controllers.robots import robot_spec

    urdf = robot_spec("panda")["urdf"].encode()
    kept, dropped = confined_urdf(urdf, known_roots())
    assert dropped == [] and kept.count(b"<mesh") == urdf.count(b"<mesh") > 0
    root = tmp_path / "root"
    (root / "pkg").mkdir(parents=True)
    _stl(tmp_path / "outside.stl", b"x")
    (root / "pkg" / "link.stl").symlink_to(tmp_path / "outside.stl")
    _stl(root / "pkg" / "inside.stl", b"y")
    text = (b'<robot name="r"><link name="a"><visual><geometry><mesh filename="package://pkg/link.stl"/>'
            b'</geometry></visual><visual><geometry><mesh filename="package://pkg/inside.stl"/></geometry>'
            b'</visual></link></robot>')
    kept, dropped = confined_urdf(text, [root])
    assert dropped == ["package://pkg/link.stl"] and b"inside.stl" in kept and b"link.stl" not in kept


# ---- FMUs: the binary an FMU names stays inside it ----------------------------------------------------
def test_an_fmu_whose_model_identifier_is_a_path_is_refused(tmp_path, cache):
    good = build_block_fmu(units.Pass, None, cache)
    evil = tmp_path / "evil.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelIdentifier="', b'modelIdentifier="../../x/', 1)
            dst.writestr(item, data)
    doc = {"period": "1ms", "duration": "5ms", "units": [{"name": "a", "fmu": str(evil)}], "connections": []}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["run", str(f), "-o", str(tmp_path / "logs")])
    assert code == 2 and "is not a C identifier" in out and "Traceback" not in out, out


# ---- replay runs only what the log names by content -----------------------------------------------------
@pytest.fixture()
def generic_log(tmp_path, cache):
    fmu = tmp_path / "clock.fmu"
    shutil.copy(build_block_fmu(units.Clock, None, cache), fmu)
    doc = {"name": "g", "period": "1ms", "duration": "5ms", "units": [{"name": "clock", "fmu": str(fmu)}],
           "connections": [], "record": ["clock.y"]}
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["run", str(f), "-o", str(tmp_path / "logs")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 0, out
    return next((tmp_path / "logs").glob("*.mcap")), fmu


def test_replay_runs_an_fmu_only_if_it_is_the_one_the_log_recorded(tmp_path, cache, generic_log):
    log, fmu = generic_log
    env = {"MOCOSIM_CACHE": str(cache)}
    code, out = _cli(["replay", str(log), "-o", str(tmp_path / "r1")], env=env)
    assert code == 0, out
    shutil.copy(build_block_fmu(units.Pass, None, cache), fmu)  # someone swapped the file
    code, out = _cli(["replay", str(log), "-o", str(tmp_path / "r2")], env=env)
    assert code == 2 and "unit 'clock'" in out and "is not the FMU this log recorded" in out, out
    assert "Traceback" not in out
    assert not list((tmp_path / "r2").glob("*.mcap"))  # refused before anything ran


def test_replay_refuses_a_log_whose_scenario_names_another_fmu(tmp_path, cache, generic_log):
    log, _ = generic_log
    other = tmp_path / "other.fmu"
    shutil.copy(build_block_fmu(units.Pass, None, cache), other)
    doc = yaml.safe_load(read_log(log).attachments["scenario.yaml"])
    doc["units"][0]["fmu"] = str(other)
    crafted = rewrite_log(log, tmp_path / "crafted.mcap", attachments={"scenario.yaml": yaml.safe_dump(doc).encode()})
    code, out = _cli(["replay", str(crafted), "-o", str(tmp_path / "r")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "is not the FMU this log recorded" in out and "Traceback" not in out, out


def test_replay_reads_no_robot_file_the_log_does_not_hold(tmp_path, cache, planar_log):
    from mocosim.controllers.robots import robot_spec

    urdf = tmp_path / "other.urdf"
    urdf.write_text(robot_spec("planar2")["urdf"].replace("</robot>", "<!-- not the log's -->\n</robot>"))
    doc = yaml.safe_load(read_log(planar_log).attachments["scenario.yaml"])
    doc["robot"] = str(urdf)
    crafted = rewrite_log(planar_log, tmp_path / "crafted.mcap",
                          attachments={"scenario.yaml": yaml.safe_dump(doc).encode()})
    code, out = _cli(["replay", str(crafted), "-o", str(tmp_path / "r")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "is not the log's robot.urdf" in out and "Traceback" not in out, out


# ---- signals end a run cleanly; a batch's workers die with it ------------------------------------------
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402


def _wait_for(cond, timeout=90.0):
    deadline = time.time() + timeout
    while time.time() < deadline and not cond():
        time.sleep(0.1)
    return cond()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_sigterm_and_sighup_end_a_run_like_ctrl_c(tmp_path, cache, sig):
    """The log is finished (status interrupted, an end record), the exit code is 128 + the
    signal's number, the message names the signal."""
    env = {**os.environ, "MOCOSIM_CACHE": str(cache)}
    proc = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(SCEN / "panda_pd_gravity.yaml"),
                             "-o", str(tmp_path), "--set", "duration=60"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert _wait_for(lambda: any(f.stat().st_size > 50_000 for f in tmp_path.glob("*.mcap")))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err.decode()
    log = read_log(next(tmp_path.glob("*.mcap")))
    assert log.complete and log.status == "interrupted"
    name = "the user" if sig == signal.SIGINT else signal.Signals(sig).name
    assert f"interrupted by {name}" in err.decode() and "Traceback" not in err.decode()


def _batch_file(tmp_path, runs=3, duration=6):
    doc = {"base": str(SCEN / "panda_pd_gravity_tuned.yaml"), "set": {"duration": duration, "checks": {"converges": False}},
           "sweep": {"grid": {"controller.omega": [10 + k for k in range(runs)]}}}
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _worker_pids(parent: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(parent)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def test_a_killed_batch_takes_its_workers_and_a_rerun_redoes_exactly_the_incomplete_runs(tmp_path, cache):
    from mocosim.pipeline.batch.batch import run_batch

    p = _batch_file(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "MOCOSIM_CACHE": str(cache)}
    proc = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "batch", str(p), "-o", str(out), "-q", "-j", "2"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert _wait_for(lambda: len(list(out.glob("*.mcap.part"))) == 2)
    workers = _worker_pids(proc.pid)
    assert len(workers) >= 2
    proc.kill()  # SIGKILL: no handler runs in the batch process
    proc.wait()
    assert _wait_for(lambda: not any(Path(f"/proc/{w}").exists() and
                                     "zombie" not in Path(f"/proc/{w}/status").read_text().lower()
                                     for w in workers), timeout=60)
    done_before = {f.name for f in out.glob("*.mcap")}
    _, jobs, summaries = run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    assert [s["status"] for s in summaries] == ["completed"] * 3
    assert len(done_before) < 3  # something was left to redo


def test_a_second_batch_on_the_same_folder_is_refused_while_the_first_runs(tmp_path, cache):
    p = _batch_file(tmp_path, runs=1, duration=20)
    out = tmp_path / "out"
    env = {**os.environ, "MOCOSIM_CACHE": str(cache)}
    first = subprocess.Popen([sys.executable, "-m", "mocosim.pipeline.cli", "batch", str(p), "-o", str(out), "-q"],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert _wait_for(lambda: list(out.glob("*.mcap.part")))
        code, text = _cli(["batch", str(p), "-o", str(out), "-q"], env={"MOCOSIM_CACHE": str(cache)})
        assert code == 2 and "another batch" in text, text
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert first.returncode == 128 + signal.SIGTERM
    logs = [f for f in out.iterdir() if f.name.endswith((".mcap", ".mcap.part"))]
    assert logs and all(read_log(f).complete and read_log(f).status == "interrupted" for f in logs)


# ---- values checked at load: exit 2 naming the key, before anything runs -----------------------------------
@pytest.mark.parametrize("override, key, words", [
    ("latency.initial=.nan", "latency.initial", "'start' or 'first'"),
    ("controller.model.payload.mass=.inf", "controller.model.payload.mass", "finite number"),
    ("controller.model.param_error=.inf", "controller.model.param_error", "finite number"),
    ("controller.model.param_error=-1", "controller.model.param_error", "greater than -1"),
    ("plant.noise_seed=-3", "plant.noise_seed", "expected values >= 0"),
    ("plant.noise_seed=1.5", "plant.noise_seed", "expected integers"),
    ("plant.h_int=0", "plant.h_int", "expected values > 0"),
    ("plant.velocity_noise=-0.1", "plant.velocity_noise", "expected values >= 0"),
    ("seed=-1", "seed", "greater than or equal to 0"),
    ("seed=3000000000", "seed", "less than 2147483648"),
    ("plant.noise_seed=3000000000", "plant.noise_seed", "expected integers in [-2^31, 2^31)"),
    ("tf_rate=1e-300", "tf_rate", "greater than or equal to 0.001"),
    ("controller.omega=.inf", "controller.omega", "expected finite numbers"),
    ("period=1e-300", "period", "expected a duration > 0"),
])
def test_values_are_checked_at_load(tmp_path, override, key, words):
    sets = ["--set", override, "--set", "duration=0.01"]
    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), *sets, "-o", str(tmp_path)])
    assert code == 2 and f"{key}: " in out and words in out and "Traceback" not in out, out
    assert not list(tmp_path.glob("*.mcap"))  # refused before anything ran


def test_the_edges_of_what_is_accepted():
    """The largest FMI Integer is a valid seed; YAML 1.2 reads 1e3 as a number (1000 s)."""
    sc = Scenario.load(SCEN / "planar2_computed_torque.yaml", ["plant.noise_seed=2147483647", "duration=1e3"])
    assert int(sc.resolved["plant"]["noise_seed"]) == 2147483647 and sc.typed.duration == 1000 * 10 ** 9


@pytest.mark.parametrize("values, words", [
    ({"u": "abc"}, "expected a Real value, got 'abc'"),
    ({"u": [[1, 2], [3]]}, "a flat list of values"),
    ({"u": None}, "expected a Real value, got None"),
    ({"u": True}, "expected a Real value, got True"),
    ({"u": [1, 2]}, "u has 1 elements, got 2 values"),
    ({"nope": 1}, "has no variable 'nope'"),
    ({"y": 1}, "only parameters, inputs and variables with an exact or approximate start"),
])
def test_generic_values_are_typed_against_the_model_description(tmp_path, cache, values, words):
    doc = {"period": "1ms", "duration": "5ms",
           "units": [{"name": "a", "fmu": str(build_block_fmu(units.Pass, None, cache)), "values": values}],
           "connections": []}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["run", str(f), "-o", str(tmp_path / "logs")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and words in out and "units.a.values." in out and "Traceback" not in out, out
    assert not list((tmp_path / "logs").glob("*.mcap"))


def _checkpoint(tmp_path, cache):
    import json

    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "duration=0.04",
                      "--checkpoint-every", "20ms", "-o", str(tmp_path / "a")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 0, out
    ck = next((tmp_path / "a").glob("*.ckpt.json"))
    return ck, json.loads(ck.read_text())


@pytest.mark.parametrize("edit", [{"k": -1}, {"k": 40}, {"k": 10**30}, {"t_ns": 1}, {"inputs": [[1.0]]},
                                  {"units": {"plant": "!!not base64!!", "trajectory": "", "controller": ""}},
                                  {"lines": "x"}, {"k": "abc"}])
def test_a_checkpoint_is_checked_before_it_is_resumed(tmp_path, cache, edit):
    import json

    ck, data = _checkpoint(tmp_path, cache)
    bad = tmp_path / "bad.ckpt.json"
    bad.write_text(json.dumps({**data, **edit}))
    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "duration=0.04", "--resume",
                      str(bad), "-o", str(tmp_path / "b")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and ("--resume" in out or "not a readable checkpoint" in out) and "Traceback" not in out, out
    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "duration=0.04", "--resume",
                      str(ck), "-o", str(tmp_path / "c")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 0, out  # the checkpoint as written resumes


def _huge_state(*counts: int) -> str:
    """A serialized FMU state whose header claims `counts` doubles (size_t each) that the bytes do
    not hold: sizes chosen so that 8 * count wraps around 2^64 to a small number."""
    import base64
    import struct

    return base64.b64encode(struct.pack(f"<{len(counts)}Q", *counts) + bytes(16)).decode()


@pytest.mark.parametrize("unit, counts", [("plant", (2 ** 61 + 1, 0)), ("plant", (0, 2 ** 61 + 1)),
                                          ("controller", (2 ** 61 + 1, 0)),
                                          ("controller", (0, 2 ** 61 + 1)), ("trajectory", (2 ** 62, 2 ** 62))])
def test_a_checkpoint_state_whose_sizes_wrap_around_is_refused_not_a_crash(tmp_path, cache, unit, counts):
    """The native units check a state's claimed sizes against its bytes without overflow (8 n can
    wrap around 2^64), and no C++ exception crosses the FMI boundary: the crafted state is refused
    by the unit, exit 2 naming --resume and the unit, never an abort."""
    import json

    from mocosim.pipeline.cosim.checkpoint import seal_of

    ck, data = _checkpoint(tmp_path, cache)
    bad = tmp_path / "bad.ckpt.json"
    crafted = {**data, "units": {**data["units"], unit: _huge_state(*counts)}}
    crafted["seal"] = seal_of(crafted)  # the seal is a checksum, not a secret: a crafted state gets past it
    bad.write_text(json.dumps(crafted))
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(SCEN / "planar2_computed_torque.yaml"),
                        "--set", "duration=0.04", "--resume", str(bad), "-o", str(tmp_path / "b")],
                       capture_output=True, text=True, env={**os.environ, "MOCOSIM_CACHE": str(cache)}, timeout=300)
    out = r.stdout + r.stderr  # a subprocess: an abort (C++ terminate) must not take the test run with it
    assert r.returncode == 2 and "--resume" in out and f"unit {unit}" in out and "Traceback" not in out, out


# ---- names and outputs stay where they are told ---------------------------------------------------------------
def test_a_batch_name_cannot_leave_logs(tmp_path, cache, monkeypatch):
    monkeypatch.chdir(tmp_path)
    doc = {"name": "../../escaped", "base": str(SCEN / "planar2_computed_torque.yaml"),
           "set": {"duration": 0.01, "checks": {"converges": False}}, "sweep": {"grid": {"controller.omega": [10]}}}
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(doc))
    code, out = _cli(["batch", "b.yaml", "-q"], env={"MOCOSIM_CACHE": str(cache)})
    assert code in (0, 1) and "Traceback" not in out, out  # (the 10 ms run does not converge: exit 1)
    assert (tmp_path / "logs" / "escaped").is_dir() and not (tmp_path.parent.parent / "escaped").exists()


def test_repeated_random_draws_get_distinct_ids(tmp_path):
    from mocosim.pipeline.batch.sweep import expand

    doc = {"base": str(SCEN / "planar2_computed_torque.yaml"),
           "sweep": {"random": {"count": 6, "seed": 1, "params": {"controller.xi": {"choice": [0.7, 1.0]}}}}}
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(doc))
    _, jobs = expand(tmp_path / "b.yaml")
    assert len({j.id for j in jobs}) == 6 and len({j.swept["controller.xi"] for j in jobs}) <= 2


def test_exported_names_are_file_safe_and_unit_names_identifiers(tmp_path, cache):
    doc = {"name": "../../evil", "period": "1ms", "duration": "5ms",
           "units": [{"name": "../osp_escape", "fmu": str(build_block_fmu(units.Pass, None, cache))}], "connections": []}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["export", str(f), "--format", "ssp", "-o", str(tmp_path / "a" / "b")],
                     env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "units[0].name" in out, out
    doc["units"][0]["name"] = "pass1"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["export", str(f), "--format", "ssp", "-o", str(tmp_path / "a" / "b"), "--allow-python-fmus"],
                     env={"MOCOSIM_CACHE": str(cache)})
    assert code == 0, out
    ssp = Path(out.strip().splitlines()[-1])
    assert ssp.parent == tmp_path / "a" / "b" and ssp.name == "evil.ssp"
    with zipfile.ZipFile(ssp) as z:
        assert all(not n.startswith("/") and ".." not in n.split("/") for n in z.namelist())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "s.yaml"]


@pytest.mark.parametrize("option", ["-o", "--json", "--save", "--junit"])
@pytest.mark.parametrize("target", ["a_file", "dangling", "under_a_file", "devnull"])
def test_outputs_that_cannot_be_written_are_refused_before_anything_runs(tmp_path, cache, planar_log, option, target):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    path = {"a_file": tmp_path / "a_file", "dangling": tmp_path / "dangling", "devnull": Path("/dev/null"),
            "under_a_file": tmp_path / "a_file" / "x"}[target]
    if option in ("--json", "--save", "--junit") and target in ("a_file", "devnull", "dangling"):
        path = path / "out" if target != "dangling" else path  # a file inside a file / a dangling link's folder
        if target == "dangling":
            path = tmp_path / "dangling" / "out.json"
    cmd = {"-o": ["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "duration=0.01"],
           "--json": ["validate", str(planar_log)], "--junit": ["validate", str(planar_log)],
           "--save": ["view", str(planar_log)]}[option]
    code, out = _cli(cmd + [option, str(path)], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "Invalid value" in out and "Traceback" not in out, (option, target, out)


def test_an_fmu_without_a_binary_for_this_platform_is_refused_with_the_ones_it_has(tmp_path, cache):
    good = build_block_fmu(units.Pass, None, cache)
    other = tmp_path / "other.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(other, "w") as dst:
        for item in src.infolist():
            name = item.filename.replace("binaries/linux64/", "binaries/darwin64/")
            dst.writestr(name, src.read(item))
    doc = {"period": "1ms", "duration": "5ms", "units": [{"name": "a", "fmu": str(other)}], "connections": []}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    code, out = _cli(["run", str(f), "-o", str(tmp_path / "logs")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "no binary for this platform" in out and "darwin64, win64" in out, out


# ---- YAML limits, overrides, names that become files ---------------------------------------------------------
def _bomb(levels: int, width: int = 10, key: str = "Kp") -> str:
    lines = [f"l0: &l0 [{', '.join(['1'] * width)}]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, words", [
    (_bomb(9) + "controller: {law: pd_gravity, Kp: *l8}\n", "expands to more than"),  # 10^9 leaves in Kp
    (_bomb(6) + "description: *l5\n", "expands to more than"),                       # 10^6 in a string field
    (_bomb(9) + "checks: {converges: {eps: *l8}}\n", "expands to more than"),        # inside checks:
    ("description: " + "[" * 20000 + "]" * 20000 + "\n", "nests deeper than"),
    ("robot: planar2\nrobot: panda\n", "duplicate key 'robot'"),
])
def test_yaml_limits(tmp_path, text, words):
    import time

    f = tmp_path / "s.yaml"
    f.write_text("name: y\n" + text)
    t0 = time.perf_counter()
    code, out = _cli(["run", str(f), "-o", str(tmp_path)])
    assert code == 2 and words in out and "Traceback" not in out, out
    assert len(out) < 600 and time.perf_counter() - t0 < 20  # a short message, at once


def test_yaml_1_2_numbers(tmp_path):
    f = tmp_path / "s.yaml"
    doc = (SCEN / "planar2_computed_torque.yaml").read_text() + "\ntf_rate: 1e2\n"
    f.write_text(doc)
    assert Scenario.load(f).typed.tf_rate == 100.0


@pytest.mark.parametrize("override, words", [
    ("record.5=x", "record: Input should be a valid list"),
    ("record.foo=x", "record: Input should be a valid list"),
    (".".join(["a"] * 5000) + "=1", "a key of at most 16 parts"),
    ("plant.q0.7=1", "is not an index of a list of 2"),
    ("plant.q0.x=1", "is not an index of a list of 2"),
])
def test_set_paths_are_checked(tmp_path, override, words):
    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", override, "-o", str(tmp_path)])
    assert code == 2 and words in out and "Traceback" not in out and len(out) < 800, out


def test_a_dotted_guard_key_can_be_overridden():
    sc = Scenario.load(SCEN / "planar2_computed_torque.yaml", ["guards.plant.dq=5"])
    assert dict(sc.typed.guards) == {"plant.dq": 5.0}


def test_a_gate_entry_name_cannot_leave_the_output_folder(tmp_path, cache):
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"runs": [{"scenario": str(SCEN / "planar2_computed_torque.yaml"),
                                               "name": "../../escaped", "set": {"duration": 0.01},
                                               "expect": {"converges": "skip"}}]}))
    out = tmp_path / "o"
    code, text = _cli(["gate", str(suite), "-o", str(out), "--rrd", str(out / "rrd"), "--rrd-all"],
                      env={"MOCOSIM_CACHE": str(cache)})
    assert code in (0, 1) and "Traceback" not in text, text
    assert (out / "escaped.mcap").is_file() and (out / "rrd" / "escaped.rrd").is_file()
    assert not (tmp_path.parent / "escaped.mcap").exists() and not (tmp_path / "escaped.mcap").exists()


def test_an_unusable_fmu_cache_is_exit_2(tmp_path):
    (tmp_path / "file").write_text("x")
    code, out = _cli(["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "duration=0.01", "-o",
                      str(tmp_path / "logs")], env={"MOCOSIM_CACHE": str(tmp_path / "file")})
    assert code == 2 and "MOCOSIM_CACHE" in out and "Traceback" not in out, out
