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
from fmus.slave import build_block_fmu
from pipeline.cli import main
from pipeline.logreader import read_log
from pipeline.mcap_writer import McapWriter
from pipeline.run import run_scenario
from pipeline.scenario import Scenario
from pipeline.urdf_files import confined_urdf, known_roots

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _cli(args, **kw):
    r = CliRunner().invoke(main, args, catch_exceptions=True, **kw)
    out = r.output + (str(r.exception) if r.exception and not isinstance(r.exception, SystemExit) else "")
    return r.exit_code, out


def rewrite_log(src: Path, dst: Path, attachments: dict | None = None, metadata: dict | None = None):
    """A copy of a log with some attachments or metadata records replaced (a crafted log),
    re-encoded by the `mcap` package's own reader and our writer."""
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
            w.add_message(cid[ch.id], m.log_time, m.data, m.publish_time)
        for name, a in atts.items():
            data = (attachments or {}).get(name, a.data)
            w.add_attachment(a.log_time, a.create_time, name, a.media_type, data)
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
    out = tmp_path_factory.mktemp("log")
    log, res = run_scenario(Scenario.load(SCEN / "planar2_computed_torque.yaml", ["duration=0.03"]), out,
                            cache_dir=cache)
    assert res.completed
    return log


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
    from controllers.robots import robot_spec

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
    from controllers.robots import robot_spec

    urdf = tmp_path / "other.urdf"
    urdf.write_text(robot_spec("planar2")["urdf"].replace("</robot>", "<!-- not the log's -->\n</robot>"))
    doc = yaml.safe_load(read_log(planar_log).attachments["scenario.yaml"])
    doc["robot"] = str(urdf)
    crafted = rewrite_log(planar_log, tmp_path / "crafted.mcap",
                          attachments={"scenario.yaml": yaml.safe_dump(doc).encode()})
    code, out = _cli(["replay", str(crafted), "-o", str(tmp_path / "r")], env={"MOCOSIM_CACHE": str(cache)})
    assert code == 2 and "is not the log's robot.urdf" in out and "Traceback" not in out, out
