"""The native (C++) units: the same numbers as the Python ones, and a fallback when unbuildable."""
import json
from pathlib import Path

import numpy as np
import pytest

from mocosim.pipeline.cosim.fmi import validate
from mocosim.pipeline.cosim.master import Master
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import load_document
from test_master import Trace

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def native_ok(cache):
    from mocosim.fmus.native import NativeUnavailable, build_all

    try:  # about a minute each, once per cache, side by side
        build_all(cache)
    except NativeUnavailable as exc:
        pytest.skip(f"native units unavailable here: {exc}")


def _q(sc, cache):
    trace = Trace()
    assert Master(sc.to_system(cache), cache).run([trace]).completed
    return np.column_stack([trace.series("plant", f"q[{i + 1}]")[1] for i in range(len(sc.resolved["plant"]["q0"]))])


@pytest.mark.parametrize("scenario, sets", [
    ("panda_computed_torque.yaml", ["duration=0.5"]),
    ("puma560_pid.yaml", ["duration=0.5", "plant.friction=1"]),                      # Coulomb, rotor inertia
    ("ur5_adaptive_payload.yaml", ["duration=0.3", "latency.actuator=1.5ms"]),       # payload, split steps
])
def test_native_plant_equals_the_python_plant(native_ok, cache, scenario, sets):
    py = _q(Scenario.load(SCEN / scenario, sets + ["plant.backend=python"]), cache)
    sc = Scenario.load(SCEN / scenario, sets + ["plant.backend=native"])
    assert "native" in str(sc.to_system(cache).units[0].fmu)
    nat = _q(sc, cache)
    assert np.abs(py - nat).max() <= 1e-12
    assert np.abs(py[-1] - py[0]).max() > 1e-3  # it moved


def test_native_fmu_is_valid(native_ok, cache):
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["plant.backend=native"])
    assert validate(sc.to_system(cache).units[0].fmu) == []


def test_fallback_to_the_python_units_with_a_notice(cache, capsys, monkeypatch):
    import mocosim.fmus.native as native

    def unavailable(*a, **k):
        raise native.NativeUnavailable("no C++ compiler")

    monkeypatch.setattr(native, "compile_library", unavailable)
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["duration=0.05"])  # backend: auto, the default
    system = sc.to_system(cache)
    assert not any("native" in str(u.fmu) for u in system.units)
    err = capsys.readouterr().err
    assert err.count("notice: native plant unavailable (no C++ compiler)") == 1
    assert err.count("notice: native trajectory unavailable (no C++ compiler)") == 1
    assert err.count("notice: native controller unavailable (no C++ compiler)") == 1
    assert Master(system, cache).run().completed


def test_backend_native_is_a_promise_or_an_error(native_ok, cache, capsys, monkeypatch):
    """`native` asked for explicitly: the twin or exit 2 naming the section's key, never a silent
    Python unit (`auto` is the one that falls back). Every built-in unit has a twin now: a
    blocks.cpp without pd_gravity stands in for a missing one."""
    import mocosim.fmus.native as native
    from mocosim.pipeline.errors import UserError

    units = Scenario.load(SCEN / "panda_computed_torque.yaml").to_system(cache).units  # auto: every twin
    assert [u.name for u in units if "mocosim_native_" in Path(u.fmu).name] == ["plant", "trajectory", "controller"]
    monkeypatch.setattr(native, "NATIVE_BLOCKS", {k: tuple(n for n in v if n != "pd_gravity")
                                                  for k, v in native.NATIVE_BLOCKS.items()})
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["controller.backend=native"])
    with pytest.raises(UserError) as info:
        sc.to_system(cache)
    assert info.value.key == "controller.backend" and "has no native implementation" in info.value.detail
    assert info.value.file == str(SCEN / "panda_pd_gravity.yaml")


NATIVE_ALL = ["plant.backend=native", "controller.backend=native", "trajectory.backend=native"]


def _trace(sc, cache):
    trace = Trace()
    res = Master(sc.to_system(cache), cache).run([trace])
    assert res.completed, res.reason
    return trace


@pytest.mark.parametrize("scenario, sets", [
    ("panda_computed_torque.yaml", ["duration=0.6"]),                                  # [14.22] + quintic
    ("panda_computed_torque.yaml", ["duration=0.4", "controller.Ki=50", "controller.model.payload.mass=2",
                                    "latency.actuator=1.5ms"]),                       # integral state, belief, split
    ("panda_ct_position.yaml", ["duration=0.4"]),                                      # [14.29]
    ("panda_ct_predictive.yaml", ["duration=0.4"]),                                    # [14.31]
    ("panda_pd_gravity.yaml", ["duration=0.4"]),                                       # [14.12], constant
    ("panda_pd_gravity_desired.yaml", ["duration=0.4"]),                               # [14.56]
    # rotor inertia, friction; moving from the start: at rest the law's sign(dq) of Coulomb friction
    # turns a last-bit difference of the torque into dq = +-1e-20, hence +-Fc (seen: 1.7 N m)
    ("puma560_pid.yaml", ["duration=0.3", "plant.friction=1", "plant.dq0=0.2"]),
    ("ur5_paden_panja.yaml", ["duration=0.3", "controller.law=pd_gravity"]),            # sines
    ("puma560_pid.yaml", ["duration=0.4", "--pid"]),                                    # [14.5], anti-windup
    ("puma560_pid.yaml", ["duration=0.4", "--pid", "controller.tau_max=20", "controller.feedforward=0"]),
    ("ur5_paden_panja.yaml", ["duration=0.3"]),                                         # [14.57]
    ("ur5_paden_panja_filtered.yaml", ["duration=0.3"]),                                # [14.67]
    ("panda_passivity.yaml", ["duration=0.3", "controller.friction_comp=0"]),           # [14.69]
    ("panda_passivity.yaml", ["duration=0.3", "latency.sensor=0.5ms"]),               # split steps
    ("puma560_lyapunov_wen.yaml", ["duration=0.3", "controller.variant=71"]),          # [14.71]
    ("puma560_lyapunov_wen.yaml", ["duration=0.3", "controller.variant=72"]),          # [14.72]
    ("puma560_lyapunov_wen.yaml", ["duration=0.3", "controller.variant=73", "controller.friction_comp=0"]),
    ("planar2_adaptive_slotine_li.yaml", ["duration=0.4"]),                             # [14.87] [14.96]
    ("planar2_adaptive_slotine_li.yaml", ["duration=0.3", "controller.estimate0=1", "plant.friction=1"]),
    ("planar2_adaptive_kp.yaml", ["duration=0.3", "controller.adapt=2", "latency.sensor=0.5ms"]),  # [14.98]
    ("ur5_adaptive_payload.yaml", ["duration=0.3"]),                                     # adapt 1: the payload
    ("planar2_adaptive_desired.yaml", ["duration=0.4"]),                                 # [14.105] [14.106]
    ("planar2_adaptive_desired.yaml", ["duration=0.3", "controller.gamma=0", "controller.model.payload.mass=1"]),
    ("puma560_pd_differentiated.yaml", ["duration=0.3"]),                                # encoder, differentiator
    ("planar2_adaptive_computed_torque.yaml", ["duration=0.4"]),                         # [14.74] [14.84], measured ddq
    ("planar2_adaptive_computed_torque.yaml", ["duration=0.3", "controller.acceleration=0", "plant.friction=1"]),
    ("panda_task_computed_torque.yaml", ["duration=0.3"]),   # [14.33] [14.35], redundant; task_quintic's IK
    ("panda_task_pid.yaml", ["duration=0.3", "controller.Ki=20"]),                         # J^T, integral
    ("panda_computed_torque.yaml", ["duration=0.3", "plant.velocity_noise=0.01", "plant.encoder_resolution=1e-4",
                                    "seed=5"]),                                          # the noise's stream
])
def test_native_laws_and_trajectories_equal_the_python_ones(native_ok, cache, scenario, sets):
    """Every output of every unit, at every instant, within 1e-12 (relative to its size) of the
    Python units'."""
    pid = "--pid" in sets

    def load(more):
        doc = load_document(SCEN / scenario, [x for x in sets if x != "--pid"] + more)
        if doc["controller"]["law"] == "pid" and not pid:  # as computed torque
            doc["controller"] = {k: v for k, v in doc["controller"].items() if k in ("omega", "backend")}
            doc["controller"]["law"] = "computed_torque"
        return Scenario(doc, str(SCEN / scenario))

    py = _trace(load([x.replace("native", "python") for x in NATIVE_ALL]), cache)
    assert not any("native" in str(u.fmu) for u in load(["backend=python"]).to_system(cache).units)
    python_trajectory = "trajectory.backend=python" in sets  # task_quintic: no native twin
    sc = load(NATIVE_ALL[:2] if python_trajectory else NATIVE_ALL)
    assert all(("native" in str(u.fmu)) != (python_trajectory and u.name == "trajectory")
               for u in sc.to_system(cache).units)
    nat = _trace(sc, cache)
    assert set(nat.data) == set(py.data)
    for key in py.data:
        t_py, v_py = py.series(*key)
        t_nat, v_nat = nat.series(*key)
        assert np.array_equal(t_py, t_nat)
        # 1e-12 relative to the signal's size (at least 1): a torque of 200 N m differs in its 15th digit
        assert np.abs(v_py - v_nat).max() <= 1e-12 * max(1.0, np.abs(v_py).max()), key
    moved = [np.ptp(py.series(*key)[1]) for key in py.data if key[0] == "controller" and key[1].startswith("tau[")]
    assert max(moved) > 1e-2  # the comparison saw a working loop


def test_a_law_without_a_native_implementation_falls_back_with_a_notice(native_ok, cache, capsys, monkeypatch):
    """backend: auto and a law without a twin (a blocks.cpp without pd_gravity stands in): the
    Python law, one notice saying why, the other units native, and the run works."""
    import mocosim.fmus.native as native

    monkeypatch.setattr(native, "NATIVE_BLOCKS", {k: tuple(n for n in v if n != "pd_gravity")
                                                  for k, v in native.NATIVE_BLOCKS.items()})
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["duration=0.05"])
    system = sc.to_system(cache)
    assert ["native" in str(u.fmu) for u in system.units] == [True, True, False]
    err = capsys.readouterr().err
    assert err.count("notice: native controller unavailable (law 'pd_gravity' has no native implementation") == 1
    assert err.count("notice:") == 1
    assert Master(system, cache).run().completed


def test_native_block_fmus_are_valid_and_declare_their_dependencies(native_ok, cache):
    from mocosim.pipeline.cosim.fmi import read_description

    sc = Scenario.load(SCEN / "panda_computed_torque.yaml", NATIVE_ALL)
    units = sc.to_system(cache).units
    for u in units:
        assert validate(u.fmu) == [], u.name
    law = read_description(units[2].fmu)
    assert set(law.variables["tau[1]"].dependencies) == {f"{v}[{i}]" for v in ("q", "dq", "q_d", "dq_d", "ddq_d")
                                                          for i in range(1, 8)}
    assert read_description(units[1].fmu).variables["q_d[3]"].dependencies == ()


def test_one_backend_key_for_every_unit_and_a_section_overrides_it(cache):
    sc = Scenario.load(SCEN / "panda_computed_torque.yaml", ["backend=native", "trajectory.backend=python"])
    assert [sc.backend(getattr(sc.typed, r)) for r in ("plant", "trajectory", "controller")] == \
        ["native", "python", "native"]
    assert Scenario.load(SCEN / "panda_computed_torque.yaml").backend(sc.typed.plant) == "auto"


def test_native_plant_acceleration_equals_the_python_one(native_ok, cache):
    """ddq, read after the torque of the instant is set (Craig's law adapts with it), with
    Coulomb friction, a saturation and a latency that splits the steps."""
    sets = ["duration=0.3", "plant.friction=1", "plant.tau_max=[20, 8]", "latency.actuator=1.5ms"]
    series = {}
    for backend in ("python", "native"):
        sc = Scenario.load(SCEN / "planar2_adaptive_computed_torque.yaml", sets + [f"plant.backend={backend}"])
        trace = Trace()
        assert Master(sc.to_system(cache), cache).run([trace]).completed
        series[backend] = np.column_stack([trace.series("plant", f"ddq[{i + 1}]")[1] for i in range(2)])
    assert np.abs(series["python"] - series["native"]).max() <= 1e-9 * np.abs(series["python"]).max()
    assert np.abs(series["python"]).max() > 0.1


def test_a_native_build_says_what_it_builds_and_how_long_it_took(tmp_path, capsys, monkeypatch):
    """The first build takes minutes on a small machine: a line before with the time it will take (the
    last build's here, else the measured figure), one per translation unit as it ends, one after; the
    time kept for the next estimate (the compiler stood in for by a stub that writes its output, so no
    compiler runs here)."""
    import subprocess
    import types

    import mocosim.fmus.native as native

    def fake_compiler(cmd, **kw):
        if "-fsyntax-only" in cmd:  # the declarations' check (implements.cpp against the generated header)
            work = next(Path(c[2:]) for c in cmd if c.startswith("-I"))
            assert cmd[-1].endswith("implements.cpp") and (work / "declared.hpp").is_file()
        else:
            Path(cmd[cmd.index("-o") + 1]).write_bytes(b"\x7fELF")
        return types.SimpleNamespace(returncode=0, stderr="")

    monkeypatch.setattr(subprocess, "run", fake_compiler)
    lib = native.compile_library(tmp_path, "plant")
    assert lib.is_file() and lib.parent == tmp_path / "native"
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ("building the native library plant (once per version of the code; about a minute on 2 idle "
                      "cores, several on a busy machine) ...")  # (no build measured here yet)
    assert len(err) == 3 and err[1].startswith("  plant: compiled plant.cpp (1 of 1) at ") and err[1].endswith(" s")
    assert err[2].startswith("built plant in ") and err[2].endswith(" s")
    took = json.loads((tmp_path / "native" / native.BUILD_TIMES).read_text())["plant"]
    assert took == pytest.approx(float(err[2].split()[3]), abs=0.6)
    native.compile_library(tmp_path, "plant")  # cached: silent
    assert capsys.readouterr().err == ""
    lib.unlink()  # a new version of the code: the estimate is the last build's time here
    (tmp_path / "native" / native.BUILD_TIMES).write_text(json.dumps({"plant": 52.4, "blocks": 80}))
    native.compile_library(tmp_path, "blocks")
    err = capsys.readouterr().err.splitlines()
    assert err[0].endswith("(once per version of the code; about 80 s, as its last build here took) ...")
    assert sorted(ln.split(" (")[0] for ln in err[1:4]) == ["  blocks: compiled adaptive.cpp", "  blocks: compiled "
                                                             "blocks_laws.cpp", "  blocks: compiled task.cpp"]
    assert [ln.split(" (")[1].split(")")[0] for ln in err[1:4]] == ["1 of 3", "2 of 3", "3 of 3"]
    times = json.loads((tmp_path / "native" / native.BUILD_TIMES).read_text())
    assert times["plant"] == 52.4 and times["blocks"] < 60  # (the fake compiler is fast)
    (tmp_path / "native" / native.BUILD_TIMES).write_text("[not a table")
    for f in (tmp_path / "native").glob("mocosim_blocks_*.so"):
        f.unlink()
    native.compile_library(tmp_path, "blocks")  # a record it cannot read: the default estimate, a new record
    err = capsys.readouterr().err.splitlines()
    assert "about a minute on 2 idle cores" in err[0] and json.loads((tmp_path / "native" / native.BUILD_TIMES)
                                                                     .read_text()).keys() == {"blocks"}
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    r = CliRunner().invoke(main, ["build"], env={"MOCOSIM_CACHE": str(tmp_path)})  # `mocosim build`: both
    assert r.exit_code == 0 and [Path(x).parent for x in r.stdout.split()] == [tmp_path / "native"] * 2

    monkeypatch.setattr(native.shutil, "which", lambda name: None)
    (tmp_path / "empty").mkdir()
    r = CliRunner().invoke(main, ["build"], env={"MOCOSIM_CACHE": str(tmp_path / "empty")})
    assert r.exit_code == 2 and r.output.startswith("error: build: the native units cannot be built here: no C++")


def test_the_log_and_info_say_which_backend_each_unit_ran_with(native_ok, cache, tmp_path):
    from mocosim.pipeline.log import log_contract as LC
    from mocosim.pipeline.inspect_log import describe
    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.run import run_scenario

    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["duration=0.01", "backend=python", "plant.backend=native"])
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    log = read_log(path)
    assert log.metadata[LC.BACKENDS] == {"plant": "native", "trajectory": "python", "controller": "python"}
    lines = [x for x in describe(log).splitlines() if x.startswith("fmu:")]
    assert sorted(x.split()[1:3] for x in lines) == [["controller", "python"], ["plant", "native"], ["trajectory", "python"]]


def test_a_native_fmu_carries_the_libraries_it_needs(native_ok, cache, tmp_path):
    """Self-contained: pinocchio and boost are in binaries/linux64 next to the unit, which finds
    them through RUNPATH $ORIGIN; extracted elsewhere, the loader resolves every library either
    inside the FMU or from the system (none from this installation), and fmpy runs it there, in a
    process that starts in another folder."""
    import re
    import subprocess
    import sys
    import zipfile

    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["plant.backend=native"])
    fmu = sc.to_system(cache).units[0].fmu
    where = tmp_path / "x"
    zipfile.ZipFile(fmu).extractall(where)
    binaries = where / "binaries" / "linux64"
    names = sorted(p.name for p in binaries.iterdir())
    assert "libpinocchio_default.so" in names and any(n.startswith("libboost_serialization") for n in names)
    unit = next(p for p in binaries.iterdir() if p.name.startswith("mocosim_native_plant"))
    symbols = subprocess.run(["objdump", "-T", str(unit)], capture_output=True, text=True).stdout
    needs = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBCXX_([0-9.]+)", symbols)}
    assert needs and max(needs) <= (3, 4, 29)  # libstdc++ of GCC 11 or newer suffices (docs/interop.md)
    for lib in binaries.iterdir():  # glibc 2.29 or newer suffices, for every library in the FMU (docs/interop.md)
        out = subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True).stdout
        glibc = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", out)}
        assert glibc and max(glibc) <= (2, 29), (lib.name, max(glibc))
    dyn = subprocess.run(["readelf", "-d", str(unit)], capture_output=True, text=True).stdout
    assert "[$ORIGIN]" in dyn and ".venv" not in dyn
    ldd = subprocess.run(["ldd", str(unit)], capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}).stdout
    assert "not found" not in ldd
    for line in ldd.splitlines():
        if "=>" in line and "/" in line.split("=>")[1]:
            path = line.split("=>")[1].split("(")[0].strip()
            assert path.startswith((str(binaries), "/lib", "/usr/lib")), line
    copy = tmp_path / "elsewhere.fmu"
    copy.write_bytes(Path(fmu).read_bytes())
    code = ("import fmpy; r = fmpy.simulate_fmu(%r, stop_time=0.01, step_size=0.001, output_interval=0.001); "
            "print(len(r))" % str(copy))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "11", out.stderr[-2000:]


def test_the_bundled_libraries_are_compressed_once_and_extracted_once(native_ok, cache, tmp_path):
    """Two plant FMUs of a payload sweep: each holds every entry (the bundled libraries byte for byte
    those of this installation, its own unit library and resources); extracted for a run, the
    large libraries of both are one file (hard links to the blob named by its SHA-256), the small
    entries each FMU's own; a user's FMU with a large entry is extracted equal to its zip."""
    import hashlib
    import zipfile

    from mocosim.fmus.native import bundled_libraries
    from mocosim.pipeline.cosim.fmi import SHARED_MIN, extract_cached, read_description

    run_cache = tmp_path / "runs"
    run_cache.mkdir()
    folders = []
    for mass in (0.25, 0.5):
        sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["plant.backend=native", f"plant.model.payload.mass={mass}"])
        fmu = Path(sc.to_system(cache).units[0].fmu)
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            assert z.testzip() is None
            for dep in bundled_libraries():
                assert z.read(f"binaries/linux64/{dep.name}") == dep.read_bytes()
            assert f"binaries/linux64/{fmu.stem}.so" in names and z.read("resources/model.txt").decode().startswith("n 7")
            assert len(names) == len(set(names)) == 4 + len(bundled_libraries())
        where = extract_cached(read_description(fmu), run_cache)
        with zipfile.ZipFile(fmu) as z:
            for name in names:
                assert (where / name).read_bytes() == z.read(name), name
        folders.append(where)
    assert folders[0] != folders[1]
    pin0, pin1 = (f / "binaries/linux64/libpinocchio_default.so" for f in folders)
    digest = hashlib.sha256(pin0.read_bytes()).hexdigest()
    assert pin0.stat().st_ino == pin1.stat().st_ino == (run_cache / "unzipped" / ".blobs" / digest).stat().st_ino
    md0, md1 = (f / "modelDescription.xml" for f in folders)
    assert md0.stat().st_ino != md1.stat().st_ino and md0.read_text() != md1.read_text()
    assert not list((run_cache / "unzipped" / ".blobs").glob("*.part"))
    big = tmp_path / "big.zip"  # a user's archive: a large entry and a small one
    payload = np.random.default_rng(0).bytes(SHARED_MIN + 7)
    with zipfile.ZipFile(big, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("binaries/linux64/big.so", payload)
        z.writestr("small.txt", "x")
    from mocosim.pipeline.cosim.fmi import safe_extract
    out = safe_extract(big, tmp_path / "out", blobs=tmp_path / "blobs")
    assert (out / "binaries/linux64/big.so").read_bytes() == payload and (out / "small.txt").read_text() == "x"
    assert (tmp_path / "blobs" / hashlib.sha256(payload).hexdigest()).stat().st_ino == \
        (out / "binaries/linux64/big.so").stat().st_ino


def test_only_the_laws_tuned_by_the_inertia_bound_are_handed_it(native_ok, cache):
    """pd_gravity and pid tune Kp, Kd (, Ki) from omega by [14.10] with a_j = max A_jj: their unit.txt
    carries a_j, equal to pid.inertia_bound of the law's model; computed torque's omega is a
    bandwidth and no bound is computed for it."""
    import zipfile

    from mocosim.controllers.model import RobotModel
    from mocosim.controllers.pid import inertia_bound
    from mocosim.controllers.registry import BUILTIN_LAWS as LAWS
    from mocosim.controllers.robots import robot_spec
    from mocosim.fmus.native import NATIVE_BLOCKS, build_native_block_fmu

    spec = robot_spec("planar2")
    tuned = {name for name, cls in LAWS.items() if cls.tunes_from_inertia_bound}
    assert tuned == {"pd_gravity", "pid"}
    for name in NATIVE_BLOCKS["law"]:
        cls = LAWS[name]
        fmu = build_native_block_fmu(cls, spec, cls.resolve_params(2), cache)
        with zipfile.ZipFile(fmu) as z:
            lines = z.read("resources/unit.txt").decode().splitlines()
        bound = [ln for ln in lines if ln.startswith("bound ")]
        if name in tuned:
            a = [float(x) for x in bound[0].split()[1:]]
            np.testing.assert_array_equal(a, inertia_bound(RobotModel(spec)))
        else:
            assert bound == [], name


SHIPPED = sorted(p.name for p in SCEN.glob("*.yaml")
                 if p.name != "suite.yaml" and not p.name.startswith(("batch_", "generic_")))


@pytest.mark.parametrize("scenario", SHIPPED)
def test_every_shipped_scenario_runs_natively_by_default_with_the_python_units_verdicts(native_ok, cache, tmp_path,
                                                                                       scenario):
    """Each shipped scenario as it is (backend: auto), 0.25 s of it: every unit is its native twin,
    and the validator's verdict on every claim is the one it gives the same run with the Python
    units, the margins equal to 1e-6 of their size."""
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.validation.validate import validate_log

    reports = {}
    for backend in ("auto", "python"):
        sc = Scenario.load(SCEN / scenario, ["duration=0.25"] + ([] if backend == "auto" else ["backend=python"]))
        natives = ["native" in Path(u.fmu).name for u in sc.to_system(cache).units]
        assert all(natives) if backend == "auto" else not any(natives), (scenario, backend)
        log, res = run_scenario(sc, tmp_path / backend, cache_dir=cache)
        reports[backend] = validate_log(log)
    nat, py = ({r.check: r for r in reports[b].results} for b in ("auto", "python"))
    assert list(nat) == list(py) and nat
    for check in nat:
        assert nat[check].passed == py[check].passed, (scenario, check, nat[check].detail, py[check].detail)
        a, b = nat[check].margin, py[check].margin
        assert (np.isnan(a) and np.isnan(b)) or abs(a - b) <= 1e-6 * max(1.0, abs(b)), (scenario, check, a, b)
    assert reports["auto"].status == reports["python"].status


def test_a_native_fmu_asked_again_is_the_one_built_and_only_the_model_values_are_baked_in(native_ok, cache,
                                                                                         monkeypatch):
    """build_native_fmu keeps, per process, the FMU it built for a block, robot and model values (payload,
    parameter error): what it gives again must be what building it afresh gives. For every native unit of
    two shipped scenarios, with gains, limits and every other non-model value changed, building with the
    memory emptied gives the same FMU (nothing but the model values is baked in); a payload gives another;
    an FMU edited since is built again."""
    import mocosim.fmus.native as native
    from mocosim.controllers.block import MODEL_PARAMS
    from mocosim.pipeline.cosim.system import BlockSource

    model_names = {m.name for m in MODEL_PARAMS}
    for scen in ("panda_pd_gravity_tuned.yaml", "planar2_adaptive_slotine_li.yaml"):
        for u in Scenario.load(SCEN / scen).expand().units:
            if not isinstance(u.fmu, BlockSource) or (u.fmu.cls.kind != "plant" and not native.has_native(u.fmu.cls)):
                continue
            b = u.fmu
            first, _ = native.build_native_fmu(b.cls, b.spec, b.params, cache)
            other = {k: (v if k in model_names else np.asarray(v, float) * 1.37 + 0.5) for k, v in b.params.items()}
            calls: list = []
            monkeypatch.setattr(native, "_fmu", lambda *a, **k: calls.append(a))
            again, _ = native.build_native_fmu(b.cls, b.spec, other, cache)  # from the memory: nothing made
            assert calls == [], (scen, u.name)
            monkeypatch.undo()
            monkeypatch.setattr(native, "_BUILT", {})
            fresh, _ = native.build_native_fmu(b.cls, b.spec, other, cache)  # built again from nothing
            assert first == again == fresh, (scen, u.name)
            if "payload_mass" in b.params:
                heavier = {**b.params, "payload_mass": np.asarray(1.5), "payload_com": np.asarray([0.0, 0.0, 0.05])}
                assert native.build_native_fmu(b.cls, b.spec, heavier, cache)[0] != first
    path, _ = native.build_native_fmu(b.cls, b.spec, b.params, cache)
    assert native.build_native_fmu(b.cls, b.spec, b.params, cache)[0] == path
    from mocosim.fmus.files import sealed

    data = path.read_bytes()
    edited = data[:-1] + bytes([data[-1] ^ 1])
    path.write_bytes(edited)  # no longer what was sealed
    rebuilt, _ = native.build_native_fmu(b.cls, b.spec, b.params, cache)
    assert rebuilt == path and path.read_bytes() != edited and sealed(path)
