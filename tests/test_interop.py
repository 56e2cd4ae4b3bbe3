"""Other tools' FMUs in our master: a C FMU compiled here (FMI 2.0), against fmpy.simulate_fmu."""
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import units
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cli import main
from mocosim.pipeline.cosim.fmi import validate
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.cosim.master import Master, exit_code
from mocosim.pipeline.cosim.system import Connection, System, Unit
from test_master import MS, Trace

pytestmark = pytest.mark.usefixtures("both_loops")  # the compiled loop and the Python one

HERE = Path(__file__).resolve().parent / "cfmu"


def build_c_fmu(tmp_path_factory, source: str, description: str, identifier: str, platform: str, *headers):
    """Compile a C FMU from tests/cfmu/ and zip it (no download, no prebuilt binary); an FMI 3 one
    (platform x86_64-linux) with the weak stubs of the entry points it does not implement."""
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    build = tmp_path_factory.mktemp(identifier)
    (build / "binaries" / platform).mkdir(parents=True)
    sources = [HERE / source] + ([HERE / "fmi3_stubs.c"] if platform == "x86_64-linux" else [])  # FMI 3: the rest
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", *[f"-I{h}" for h in headers], *map(str, sources), "-o",
                    str(build / "binaries" / platform / f"{identifier}.so"), "-lm"], check=True)
    shutil.copy(HERE / description, build / "modelDescription.xml")
    fmu = build.parent / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for f in build.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(build).as_posix())
    return fmu


@pytest.fixture(scope="module")
def c_fmu(tmp_path_factory):
    import fmpy

    return build_c_fmu(tmp_path_factory, "decay.c", "modelDescription.xml", "decay", "linux64",
                       Path(fmpy.__file__).parent / "c-code")


def test_the_c_fmu_is_valid(c_fmu):
    assert validate(c_fmu) == []


def test_single_fmu_equals_fmpy_simulate(c_fmu, cache):
    import fmpy

    ref = fmpy.simulate_fmu(str(c_fmu), stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                            start_values={"k": 3.0, "x0": 0.5, "u": 2.0, "label": "ours"}, output=["y"])
    trace = Trace()
    m = Master(System(MS, 1000 * MS, (Unit("d", c_fmu, {"k": 3.0, "x0": 0.5, "u": 2.0, "label": "ours"}),), (),
                      ("d.y",)), cache)
    assert m.run([trace]).completed
    t, y = trace.series("d", "y")
    assert np.allclose(t * 1e-9, ref["time"], atol=1e-15)
    assert np.abs(y - ref["y"]).max() <= 1e-12
    assert np.allclose(y, 2 / 3 + (0.5 - 2 / 3) * np.exp(-3 * t * 1e-9), atol=1e-12)  # closed form


def test_types_and_parameters_by_name(c_fmu, cache):
    trace = Trace()
    m = Master(System(MS, 10 * MS, (Unit("d", c_fmu, {"hold": True, "x0": 1.0, "k": 2.0}),), (), ("d.y",)), cache)
    assert m.run([trace]).completed
    _, y = trace.series("d", "y")
    assert np.allclose(y[-1], np.exp(-2 * 0.01), atol=1e-12)  # hold: u ignored (Boolean parameter set)


def test_c_fmu_with_our_units_and_a_split_step(c_fmu, cache):
    """A step arriving 0.3 ms after a sample splits the C FMU's step: x exact to 1e-12."""
    us = (Unit("step", build_block_fmu(units.Step, None, cache), {"t_step": 0.002}),
          Unit("d", c_fmu, {"k": 5.0, "u": 0.0}))
    trace = Trace()
    m = Master(System(MS, 20 * MS, us, (Connection("step.y", "d.u", latency_ns=300_000),), ("d.y",)), cache)
    assert m.run([trace]).completed
    t, y = trace.series("d", "y")
    s = np.maximum(t * 1e-9 - 0.0023, 0.0)
    assert np.allclose(y, (1 - np.exp(-5 * s)) / 5, atol=1e-12)


def test_c_fmu_in_a_generic_scenario_file(c_fmu, tmp_path):
    doc = {"period": "1ms", "duration": "50ms", "units": [{"name": "d", "fmu": str(c_fmu), "values": {"k": 2.0}}],
           "record": ["d.y"]}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["run", str(f), "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    log = read_log(r.output.strip().splitlines()[-1])
    y = log.signal("/d/y").fields["data"][:, 0]
    assert np.isclose(y[-1], 0.5 * (1 - np.exp(-2 * 0.05)), atol=1e-12)


def test_a_unit_that_refuses_an_input_ends_the_run_naming_it_the_call_and_its_message(c_fmu, cache):
    """A source that runs away from 5 ms (x -> 10 x + 1 per step) into the C FMU, which refuses
    |u| >= 1e6 in fmi2SetReal: the run ends early at the instant of the refused set, naming the
    unit, the call and the FMU's own log message."""
    system = System(MS, 20 * MS, (Unit("f", build_block_fmu(units.Faulty, None, cache), {"t_fault": 0.005, "mode": 3}),
                                  Unit("d", c_fmu)), (Connection("f.y", "d.u"),), ("d.y",))
    res = Master(system, cache).run()
    # f.y: 0.005 at 5 ms, then 1.05, 11.5, 116, 1161, 11611, 116111, 1161111 (>= 1e6) at 12 ms
    assert (res.status, res.unit, res.t_end_ns) == ("ended_early", "d", 12 * MS)
    assert res.reason == "unit 'd', t = 0.012 s: fmi2SetReal returned error (fmi2SetReal: u out of range (|u| >= 1e6))"


def test_a_unit_that_refuses_to_instantiate_ends_the_run_at_its_start(c_fmu, cache, tmp_path):
    """The C FMU with another instantiation token than its library's: fmi2Instantiate refuses
    it (and says why through the logger); the run ends early at its start time, no step made."""
    bad = tmp_path / "bad_token.fmu"
    with zipfile.ZipFile(c_fmu) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"6b1e3c2a", b"00000000")
            dst.writestr(item, data)
    system = System(MS, 10 * MS, (Unit("d", bad),), (), ("d.y",), start_ns=2_000_000_000)
    res = Master(system, cache).run()
    assert (res.status, res.unit, res.t_end_ns, res.steps) == ("ended_early", "d", 2_000_000_000, 0)
    assert res.reason.startswith("unit 'd', t = 2 s: instantiate failed") and "wrong GUID or FMU type" in res.reason


@pytest.mark.parametrize("fmt, backend", [("osp", "python"), ("ssp", "python"), ("osp", "native"), ("ssp", "native")])
def test_our_export_in_libcosim_equals_our_jacobi_master(tmp_path, cache, fmt, backend):
    """Our FMUs in another master: the scenario exported as OSP / SSP, run by libcosim (fixed
    step, Jacobi), against our master with `coupling: jacobi`; the Python FMUs only when asked
    for, the native ones (self-contained) as they are."""
    import json
    import subprocess
    import sys

    pytest.importorskip("libcosimpy")
    scen = Path(__file__).resolve().parent.parent / "scenarios" / "planar2_adaptive_slotine_li.yaml"
    args = ["export", str(scen), "--format", fmt, "-o", str(tmp_path / fmt), "--set", "duration=0.2",
            "--set", "coupling=jacobi", "--set", "initialization=exchange", "--set", f"backend={backend}"]
    if backend == "python":
        r = CliRunner().invoke(main, args)  # our Python FMUs: refused unless asked, with what they need
        assert r.exit_code == 2 and "are Python FMUs: a tool that runs them needs Python 3.11 with numpy, pin" in r.output
        assert "plant, trajectory, controller" in r.output and not any((tmp_path / fmt).iterdir())  # nothing written
        args.append("--allow-python-fmus")
    r = CliRunner().invoke(main, args, env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0, r.output
    cfg = r.output.strip().splitlines()[-1]
    refs = ["plant.q[1]", "plant.q[2]", "controller.tau[1]"]
    out = tmp_path / "theirs.json"
    subprocess.run([sys.executable, str(Path(__file__).parent / "libcosim_runner.py"), str(out), cfg, str(MS), "200",
                    *refs], check=True, capture_output=True, timeout=300)
    theirs = np.array(json.loads(out.read_text())["values"])
    from mocosim.pipeline.scenario.expand import Scenario

    sc = Scenario.load(scen, ["duration=0.2", "coupling=jacobi", "initialization=exchange", f"backend={backend}"])
    assert all(("native" in str(u.fmu)) == (backend == "native") for u in sc.to_system(cache).units)
    trace = Trace()
    assert Master(sc.to_system(cache), cache).run([trace]).completed
    ours = np.column_stack([trace.series(u, v)[1] for u, v in (("plant", "q[1]"), ("plant", "q[2]"),
                                                                ("controller", "tau[1]"))])
    assert ours.shape == theirs.shape
    # equal to 1e-12 relative (libcosim computes time in its own way: the last bits differ)
    assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    assert np.abs(ours[:, 0]).max() > 0.1  # the arm moved


def test_export_refuses_latency(tmp_path):
    scen = Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity.yaml"
    r = CliRunner().invoke(main, ["export", str(scen), "--format", "osp", "-o", str(tmp_path),
                                  "--set", "latency.actuator=2ms", "--allow-python-fmus"])
    assert r.exit_code == 2 and "latency" in r.output


@pytest.fixture(scope="module")
def c_fmu3(tmp_path_factory):
    return build_c_fmu(tmp_path_factory, "decay3.c", "modelDescription3.xml", "decay3", "x86_64-linux")


def test_fmi3_array_fmu_equals_fmpy_simulate(c_fmu3, cache):
    import fmpy

    assert validate(c_fmu3) == []
    start = {"k": 3.0, "x0": [0.5, -1.0], "u": [2.0, 1.0], "label": "ours"}
    ref = fmpy.simulate_fmu(str(c_fmu3), stop_time=0.5, step_size=1e-3, output_interval=1e-3,
                            start_values=start, output=["y"])
    trace = Trace()
    m = Master(System(MS, 500 * MS, (Unit("d", c_fmu3, start),), (), ("d.y",)), cache)
    assert m.run([trace]).completed
    t, y1 = trace.series("d", "y[1]")
    _, y2 = trace.series("d", "y[2]")
    ry = np.array([list(r) for r in ref["y"]])
    assert np.abs(np.column_stack([y1, y2]) - ry).max() <= 1e-12
    tt = t * 1e-9
    assert np.allclose(y2, 1 / 3 + (-1 - 1 / 3) * np.exp(-3 * tt), atol=1e-12)


def test_fmi3_arrays_connected_to_fmi2_units(c_fmu3, c_fmu, cache):
    """An FMI 3 array output element-wise into an FMI 2 input, and that unit's output back into
    one element of the array input: the other element keeps the value it was given (u[1] = 5),
    not its start value. Exact: x1' = -x1 + 5 from 0, so y1 = 5 (1 - e^-t)."""
    us = (Unit("a", c_fmu3, {"k": 1.0, "x0": [0.0, 2.0], "u": [5.0, 0.0]}), Unit("b", c_fmu, {"k": 1.0}))
    conns = (Connection("a.y[2]", "b.u"), Connection("b.y", "a.u[2]"))
    trace = Trace()
    m = Master(System(MS, 100 * MS, us, conns, ("b.y", "a.y")), cache)
    assert m.run([trace]).completed
    t, y1 = trace.series("a", "y[1]")
    assert np.allclose(y1, 5.0 * (1.0 - np.exp(-t * 1e-9)), atol=1e-12, rtol=0)
    assert y1[-1] == pytest.approx(0.4758, abs=1e-4)  # 0.0952 when u[1] was reset to its start value
    _, yb = trace.series("b", "y")
    _, y2 = trace.series("a", "y[2]")
    assert yb[0] == 0.0 and yb[-1] > 0.1        # b integrates a's second output
    assert y2[-1] != pytest.approx(2.0 * np.exp(-0.1), abs=1e-6)  # and feeds it back: a.u[2] = b.y


def test_the_fmi2_double_is_as_strict_as_the_standard(c_fmu, cache):
    """Through our own instance (whose logger formats the FMU's variadic messages): a wrong GUID
    is refused at instantiation, a doStep off the FMU's clock or after fmi2Terminate is refused,
    and each error carries the FMU's message."""
    import dataclasses

    from mocosim.pipeline.errors import RunError
    from mocosim.pipeline.cosim.fmi import FmuInstance, extract_cached, read_description

    ours = read_description(c_fmu)
    where = extract_cached(ours, cache)
    wrong = FmuInstance(dataclasses.replace(ours, guid="{00000000-0000-0000-0000-000000000000}"), "wrong", where)
    with pytest.raises(RunError, match=r"instantiate failed.*\(wrong GUID or FMU type\)"):
        wrong.instantiate(0.0, 1.0, {})
    inst = FmuInstance(ours, "strict2", where)
    inst.instantiate(0.0, 1.0, {"k": 1.0})
    inst.do_step(0, MS)
    with pytest.raises(RunError, match=r"doStep returned error \(fmi2DoStep: currentCommunicationPoint is not the FMU's time\)"):
        inst.do_step(5 * MS, MS)
    late = FmuInstance(ours, "late", where)
    late.instantiate(0.0, 1.0, {"k": 1.0})
    late.fmu.terminate()
    with pytest.raises(RunError, match=r"\(Illegal call sequence: fmi2DoStep outside Step Mode\)"):
        late.do_step(0, MS)


def test_the_fmi3_double_is_as_strict_as_the_standard(c_fmu3, cache, tmp_path):
    """The test FMU refuses what reference FMUs refuse (so a master bug cannot hide behind it),
    and our master gets its messages into the error it raises."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    from mocosim.pipeline.errors import RunError
    from mocosim.pipeline.cosim.fmi import FmuInstance, extract_cached, read_description

    d = tmp_path / "x"
    desc = fmpy.read_model_description(str(c_fmu3))
    fmpy.extract(str(c_fmu3), str(d))
    fmu = FMU3Slave(guid=desc.guid, unzipDirectory=str(d), modelIdentifier="decay3", instanceName="i")
    with pytest.raises(Exception):
        fmu.instantiate(eventModeUsed=True)       # no Event Mode
    fmu.instantiate()
    with pytest.raises(Exception):
        fmu.doStep(0.0, 1e-3)                     # not in Step Mode yet
    ours = read_description(c_fmu3)
    inst = FmuInstance(ours, "strict", extract_cached(ours, cache))
    inst.instantiate(0.0, 1.0, {"k": 1.0})
    inst.do_step(0, MS)
    with pytest.raises(RunError, match=r"doStep returned error \(fmi3DoStep: currentCommunicationPoint is not the FMU's time\)"):
        inst.do_step(5 * MS, MS)                  # time must be consistent with the FMU's clock


def test_an_fmi2_fmu_that_asks_to_stop_ends_the_run_as_completed(c_fmu, cache, tmp_path):
    """fmi2Discard with fmi2Terminated (the FMU reached its t_stop): the run is completed at the
    last instant every unit reached, with the reason; up to there it equals fmpy.simulate_fmu,
    which stops at the same time. A t_stop between two instants: the FMU computed up to it,
    the run ends at the instant before (said in the reason)."""
    import fmpy

    start = {"k": 3.0, "x0": 0.5, "u": 2.0, "t_stop": 0.05}
    ref = fmpy.simulate_fmu(str(c_fmu), stop_time=0.1, step_size=1e-3, output_interval=1e-3,
                            start_values=start, output=["y"])
    trace = Trace()
    r = Master(System(MS, 100 * MS, (Unit("d", c_fmu, start),), (), ("d.y",)), cache).run([trace])
    assert r.status == "completed" and (r.t_end_ns, r.steps, r.unit) == (50 * MS, 50, "d")
    assert r.reason.startswith("unit 'd' asked to end the simulation at t = 0.05 s (fmi2Discard and fmi2Terminated")
    assert exit_code(r) == 0
    t, y = trace.series("d", "y")
    assert t[-1] == 50 * MS and len(t) == 51
    rt, idx = np.unique(np.round(ref["time"], 12), return_index=True)  # fmpy samples its last time twice
    assert rt[-1] == pytest.approx(0.05, abs=1e-12) and np.array_equal(np.round(t * 1e-9, 12), rt)
    assert np.abs(y - ref["y"][idx]).max() <= 1e-12
    r = Master(System(MS, 100 * MS, (Unit("d", c_fmu, {**start, "t_stop": 0.0505}),), (), ("d.y",)), cache).run()
    assert (r.status, r.t_end_ns, r.steps) == ("completed", 50 * MS, 50)
    assert "it computed up to t = 0.0505 s" in r.reason


def test_an_fmi2_fmu_that_ends_after_a_whole_step_gives_that_steps_values(c_fmu, cache):
    """The Reference FMUs' Stair ends so: the step that reaches its stop is made whole, then
    fmi2Discard with fmi2Terminated, its last successful time the step's end. The run is completed
    at the step's end with the outputs there (fmpy.simulate_fmu records them), every other unit
    having made the step too: equal to the same system run to that instant without the stop (the
    run used to end one instant early and drop them)."""
    import fmpy

    start = {"k": 3.0, "x0": 0.5, "u": 2.0, "t_stop": 0.05, "stop_after": True}
    ref = fmpy.simulate_fmu(str(c_fmu), stop_time=0.1, step_size=1e-3, output_interval=1e-3,
                            start_values=start, output=["y", "n"])
    assert ref["time"][-1] == pytest.approx(0.05, abs=1e-12) and ref["n"][-1] == 50
    units_ = lambda d: (Unit("a", c_fmu, {"k": 1.0}), Unit("d", c_fmu, d), Unit("e", c_fmu, {"k": 2.0}))
    conns = (Connection("a.y", "d.u"), Connection("d.y", "e.u"))
    rec = ("a.y", "d.y", "d.n", "e.y")
    trace, whole = Trace(), Trace()
    r = Master(System(MS, 100 * MS, units_(start), conns, rec), cache).run([trace])
    assert r.status == "completed" and (r.t_end_ns, r.steps, r.unit) == (50 * MS, 50, "d"), r.reason
    assert r.reason == ("unit 'd' asked to end the simulation at t = 0.05 s (fmi2Discard and fmi2Terminated after its "
                        "full step to t = 0.05 s)")
    assert Master(System(MS, 50 * MS, units_({**start, "t_stop": 1.0}), conns, rec), cache).run([whole]).completed
    for unit, var in (("a", "y"), ("d", "y"), ("d", "n"), ("e", "y")):
        t, y = trace.series(unit, var)
        tw, yw = whole.series(unit, var)
        assert t[-1] == 50 * MS and np.array_equal(t, tw) and np.array_equal(y, yw), (unit, var)
    alone = Trace()
    assert Master(System(MS, 100 * MS, (Unit("d", c_fmu, {**start, "u": 2.0}),), (), ("d.y",)), cache).run([alone]).steps == 50
    assert np.abs(alone.series("d", "y")[1] - ref["y"][np.unique(np.round(ref["time"], 12), return_index=True)[1]]).max() <= 1e-12


def test_an_fmi3_fmu_that_sets_terminate_simulation_ends_the_run_after_its_step(c_fmu3, c_fmu, cache):
    """terminateSimulation after the step to t_stop: every unit finishes that step, the outputs at
    t_stop are recorded, and the run is completed there, as fmpy.simulate_fmu does for one FMU."""
    import fmpy

    start = {"k": 3.0, "x0": [0.5, -1.0], "u": [2.0, 1.0], "t_stop": 0.03}
    ref = fmpy.simulate_fmu(str(c_fmu3), stop_time=0.1, step_size=1e-3, output_interval=1e-3,
                            start_values=start, output=["y"])
    trace = Trace()
    us = (Unit("a", c_fmu3, start), Unit("b", c_fmu, {"k": 1.0}))
    r = Master(System(MS, 100 * MS, us, (Connection("a.y[1]", "b.u"),), ("a.y", "b.y")), cache).run([trace])
    assert r.status == "completed" and (r.t_end_ns, r.steps, r.unit) == (30 * MS, 30, "a")
    assert r.reason == "unit 'a' asked to end the simulation (terminateSimulation after its step to t = 0.03 s)"
    t, y1 = trace.series("a", "y[1]")
    assert t[-1] == 30 * MS and len(t) == 31
    assert np.array_equal(np.round(t * 1e-9, 12), np.round(ref["time"], 12))
    assert np.abs(y1 - np.array([row[0] for row in ref["y"]])).max() <= 1e-12
    tb, yb = trace.series("b", "y")
    assert tb[-1] == 30 * MS and yb[-1] > 0  # b made the last step too


def test_export_plans_like_the_master(c_fmu3, tmp_path):
    """Three values for the two elements of u: the master refuses them, and so does export (it
    used to write the first two silently)."""
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.export import export_ssp

    sysm = System(MS, 10 * MS, (Unit("a", c_fmu3, {"u": [1.0, 2.0, 3.0]}),), (), ("a.y",))
    with pytest.raises(UserError) as err:
        export_ssp(sysm, tmp_path)
    assert (err.value.key, err.value.detail) == ("units.a.values.u", "u has 2 elements, got 3 values")
    ssp = export_ssp(System(MS, 10 * MS, (Unit("a", c_fmu3, {"u": 4.0}),), (), ("a.y",)), tmp_path)
    # an FMI 3 array's value: the embedded FMU's start (SSP 1.0 has no array value), a scalar broadcast to both elements
    with zipfile.ZipFile(ssp) as z:
        assert 'value="4.0"' not in z.read("SystemStructure.ssd").decode()
        (tmp_path / "a.fmu").write_bytes(z.read("resources/a.fmu"))
    import fmpy
    assert next(v.start for v in fmpy.read_model_description(str(tmp_path / "a.fmu")).modelVariables
                if v.name == "u") == "4.0 4.0"


def test_cached_fmus_have_the_mode_the_umask_gives(tmp_path):
    """Other tools (and users) read the cache: an FMU gets 0666 minus the umask, as any new file,
    not mkstemp's 0600."""
    import os

    old = os.umask(0o022)
    try:
        fmu = build_block_fmu(units.Pass, None, tmp_path / "a")
        assert fmu.stat().st_mode & 0o777 == 0o644
        os.umask(0o077)
        fmu = build_block_fmu(units.Clock, None, tmp_path / "b")
        assert fmu.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


def test_a_value_arriving_at_the_end_of_a_step_does_not_split_it(c_fmu, cache):
    """A 2 ms unit fed through a 3 ms latency: a value sent 1 ms before an instant of the unit
    arrives exactly when its step ends. It is taken at the next instant, not by a zero-length
    step (which the strict FMU refuses); the step step at 2 ms reaches d at 5 ms: y closed form."""
    us = (Unit("step", build_block_fmu(units.Step, None, cache), {"t_step": 0.002}),
          Unit("d", c_fmu, {"k": 5.0, "u": 0.0}, period_ns=2 * MS))
    trace = Trace()
    m = Master(System(MS, 20 * MS, us, (Connection("step.y", "d.u", latency_ns=3 * MS),), ("d.y",)), cache)
    assert m.may_cut == [False, True]
    res = m.run([trace])
    assert res.completed, res.reason
    t, y = trace.series("d", "y")
    s = np.maximum(t * 1e-9 - 0.005, 0.0)
    assert np.allclose(y, (1 - np.exp(-5 * s)) / 5, atol=1e-12)


def test_export_one_unit_as_an_fmu_with_the_scenarios_values(tmp_path, cache):
    """`mocosim export --format fmu --unit plant`: the scenario's plant (its q0, friction, period of
    integration) as a standalone FMU whose start values are the scenario's, so that fmpy with no
    start values runs it exactly as the cached FMU with the values the master sets; a valid FMU;
    a name that is no unit, or --unit without --format fmu, is exit 2 naming --unit."""
    import fmpy

    from mocosim.pipeline.cosim.fmi import read_description
    from mocosim.pipeline.cosim.plan import start_values
    from mocosim.pipeline.scenario.expand import Scenario

    scen = Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity.yaml"
    sets = ["plant.q0=[0.1, -0.5, 0.2, -2.0, 0.1, 1.5, 0.7]", "plant.h_int=0.0005"]
    r = CliRunner().invoke(main, ["export", str(scen), "--format", "fmu", "--unit", "plant", "-o", str(tmp_path),
                                  *[a for s in sets for a in ("--set", s)]], env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0, r.output
    exported = Path(r.output.strip().splitlines()[-1])
    assert exported == tmp_path / "plant.fmu" and validate(exported) == []
    u = Scenario.load(scen, sets).to_system(cache).units[0]
    values = start_values(u, read_description(u.fmu))
    assert values["q0[1]"] == 0.1 and values["h_int"] == 0.0005
    md = read_description(exported)
    assert values and all(float(md.variables[k].start) == float(v) for k, v in values.items())
    kw = dict(stop_time=0.05, step_size=1e-3, output_interval=1e-3, output=["q[1]", "q[4]", "dq[7]"])
    mine = fmpy.simulate_fmu(str(exported), **kw)
    theirs = fmpy.simulate_fmu(u.fmu, start_values=values, **kw)
    for name in ("q[1]", "q[4]", "dq[7]"):
        np.testing.assert_array_equal(mine[name], theirs[name])
    assert mine["q[1]"][0] == 0.1
    for args, words in ((["--unit", "plnt"], "no unit 'plnt' in this system (did you mean 'plant'?"),
                        (["--format", "osp", "--unit", "plant"], "--unit names the unit to export")):
        fmt = [] if "--format" in args else ["--format", "fmu"]
        r = CliRunner().invoke(main, ["export", str(scen), *fmt, *args, "-o", str(tmp_path / "x")],
                               env={"MOCOSIM_CACHE": str(cache)})
        assert r.exit_code == 2 and words in r.output and "--unit" in r.output and "Traceback" not in r.output, r.output


def test_a_native_fmu_runs_where_only_fmpy_is_installed(tmp_path, cache):
    """The native plant's FMU, copied elsewhere, run by fmpy.simulate_fmu in a bare interpreter
    (`python -I -S`: no venv, no site-packages, no .pth files) whose only packages are fmpy and
    what it imports (attrs, lxml, numpy), with no LD_LIBRARY_PATH: pinocchio and boost come from
    the FMU itself. Its outputs equal those of the same FMU run here, to the last bit."""
    import json
    import sys

    import fmpy
    from mocosim.fmus.native import NativeUnavailable, build_all
    from mocosim.pipeline.scenario.expand import Scenario

    try:
        build_all(cache)
    except NativeUnavailable as exc:
        pytest.skip(f"native units unavailable here: {exc}")
    scen = Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity.yaml"
    fmu = Scenario.load(scen, ["plant.backend=native"]).to_system(cache).units[0].fmu
    assert "native" in str(fmu)
    copy = tmp_path / "plant.fmu"
    shutil.copyfile(fmu, copy)
    site = tmp_path / "site"
    site.mkdir()
    packages = Path(fmpy.__file__).resolve().parent.parent
    for name in ("fmpy", "attr", "attrs", "lxml", "numpy", "numpy.libs"):
        if (packages / name).exists():
            (site / name).symlink_to(packages / name)
    kw = dict(stop_time=0.02, step_size=1e-3, output_interval=1e-3, start_values={"tau[2]": 3.0},
              output=["q[1]", "q[2]", "dq[2]"])
    code = ("import sys, json; sys.path.insert(0, %r); import fmpy; assert 'pinocchio' not in sys.modules; "
            "assert not any('venv' in p or 'site-packages' in p for p in sys.path), sys.path; "
            "r = fmpy.simulate_fmu(%r, **json.loads(%r)); print(json.dumps([r[n].tolist() for n in %r]))"
            % (str(site), str(copy), json.dumps(kw), kw["output"]))
    base = getattr(sys, "_base_executable", sys.executable)
    out = subprocess.run([base, "-I", "-S", "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300,
                         env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert out.returncode == 0, out.stderr[-2000:]
    theirs = json.loads(out.stdout)
    here = fmpy.simulate_fmu(str(fmu), **kw)
    for name, values in zip(kw["output"], theirs):
        assert np.array_equal(np.array(values), here[name]), name
    assert abs(here["dq[2]"][-1]) > 1e-3  # the torque moved the arm


# ---- every variable type (tests/cfmu/typed3.c: an FMI 3 FMU with a variable of each) -------------

@pytest.fixture(scope="module")
def c_typed3(tmp_path_factory):
    return build_c_fmu(tmp_path_factory, "typed3.c", "modelDescriptionTyped3.xml", "typed3", "x86_64-linux")


TYPED_OUT = ("f32", "i8", "u16", "i64", "b", "e", "n")


def typed3_outputs(n: int, u: dict) -> dict:
    """typed3's outputs after n steps with inputs u, by its definition (not its code)."""
    return {"f32": float(np.float32(u["f32_in"]) * np.float32(n + 1)), "i8": u["i8_in"] + n % 10,
            "u16": 2 * u["u16_in"], "i64": u["gain"] * u["i64_in"] + n, "b": float(u["b_in"] != (n % 2 == 1)),
            "e": 1 + (u["e_in"] + n) % 3, "n": n, "s": f"{u['s_in']}#{n}",
            "bin": bytes([n % 256, len(u["bin_in"])]) + u["bin_in"]}


def _recorded(cache, tmp_path, system):
    from mocosim.pipeline.log.recorder import McapRecorder

    log = tmp_path / "typed.mcap"
    res = Master(system, cache).run([McapRecorder(log, channels=[], joint_names=None, urdf=None, tf_source=None)])
    return res, read_log(log)


def test_every_fmi3_type_is_set_recorded_in_its_own_type_and_equals_fmpy(c_typed3, cache, tmp_path):
    """values: of every type set by name; each output recorded as a ROS 2 array of its own type
    (Float32MultiArray, Int8MultiArray, ..., booleans as UInt8, enumerations as Int64), strings as
    std_msgs/String and binaries as ByteMultiArray; the numbers equal fmpy.simulate_fmu's exactly,
    the texts typed3's definition."""
    import fmpy

    assert validate(c_typed3) == []
    values = {"f32_in": 0.25, "i8_in": 5, "u16_in": 9, "i64_in": 1000, "b_in": True, "e_in": 2, "s_in": "hi",
              "bin_in": "0a0b", "gain": 3, "tag": "x"}
    system = System(MS, 20 * MS, (Unit("t", c_typed3, values),), (), tuple(f"t.{v}" for v in TYPED_OUT + ("s", "bin")))
    res, log = _recorded(cache, tmp_path, system)
    assert res.completed and log.complete
    kinds = {"f32": "Float32", "i8": "Int8", "u16": "UInt16", "i64": "Int64", "b": "UInt8", "e": "Int64", "n": "UInt32"}
    assert {v: log.schemas[f"/t/{v}"] for v in TYPED_OUT} == {v: f"std_msgs/msg/{k}MultiArray" for v, k in kinds.items()}
    fm = dict(values, bin_in=bytes.fromhex("0a0b"))
    ref = fmpy.simulate_fmu(str(c_typed3), stop_time=0.02, step_size=1e-3, output_interval=1e-3, output=list(TYPED_OUT),
                            start_values={k: v for k, v in values.items() if k not in ("bin_in",)})
    ref_bin = [typed3_outputs(k, {**fm, "bin_in": bytes.fromhex("0a0b")})["bin"] for k in range(21)]
    for v in TYPED_OUT:
        assert np.array_equal(log.signal(f"/t/{v}").fields["data"][:, 0], ref[v].astype(float)), v
        assert np.array_equal(ref[v].astype(float), [typed3_outputs(k, fm)[v] for k in range(21)]), v
    assert [s for _, s in log.texts("/t/s")] == [f"hi#{k}" for k in range(21)]
    assert [b for _, b in log.texts("/t/bin")] == ref_bin
    assert [t for t, _ in log.texts("/t/s")] == [k * MS for k in range(21)]


def test_typed_signals_connect_with_their_latency_and_initial_value(c_typed3, c_fmu, cache, tmp_path):
    """a -> b, output to input of one kind each: Int8, UInt16, Float32, Boolean (one period late),
    Enumeration, String (two periods late, holding the first value sent), Binary (three periods late,
    the receiver's start value until then); and an FMI 2
    Integer (decay's step count) into an FMI 3 Int64. Against typed3's definition with the
    master's semantics: a value read at t_k is given before the receiver's step at t_k, one
    delayed by L at t_k + L."""
    pairs = [("i8", "i8_in", 0, "start"), ("u16", "u16_in", 0, "start"), ("f32", "f32_in", 0, "start"),
             ("b", "b_in", MS, "start"), ("e", "e_in", 0, "start"), ("s", "s_in", 2 * MS, "first"),
             ("bin", "bin_in", 3 * MS, "start")]
    conns = [Connection(f"a.{y}", f"b.{u}", lat, init) for y, u, lat, init in pairs]
    conns.append(Connection("d.n", "a.i64_in"))
    units_ = (Unit("d", c_fmu), Unit("a", c_typed3, {"i8_in": 1, "u16_in": 3, "s_in": "x", "bin_in": "ff"}),
              Unit("b", c_typed3))
    K = 12
    system = System(MS, K * MS, units_, tuple(conns), tuple(f"{u}.{v}" for u in "ab" for v in TYPED_OUT + ("s", "bin")))
    res, log = _recorded(cache, tmp_path, system)
    assert res.completed, res.reason
    start = {"f32_in": 0.5, "i8_in": -3, "u16_in": 7, "i64_in": 1000, "b_in": False, "e_in": 1, "s_in": "a",
             "bin_in": b"\x00", "gain": 1}
    ua = dict(start, i8_in=1, u16_in=3, s_in="x", bin_in=b"\xff")  # the outputs at t0: of the start values
    ub = dict(start)
    ya, yb, sent = [], [], []
    for k in range(K + 1):
        ya.append(typed3_outputs(k, ua))
        yb.append(typed3_outputs(k, ub))
        sent.append(ya[-1])
        ua["i64_in"] = k  # decay's step count at t_k, given before a's step from t_k
        for y, u, lat, init in pairs:
            j = k - lat // MS
            if j >= 0:
                ub[u] = bool(sent[j][y]) if u == "b_in" else sent[j][y]
            elif init == "first":
                ub[u] = sent[0][y]
    for unit, ref in (("a", ya), ("b", yb)):
        for v in TYPED_OUT:
            assert np.array_equal(log.signal(f"/{unit}/{v}").fields["data"][:, 0], [r[v] for r in ref]), (unit, v)
        assert [s for _, s in log.texts(f"/{unit}/s")] == [r["s"] for r in ref], unit
        assert [b for _, b in log.texts(f"/{unit}/bin")] == [r["bin"] for r in ref], unit


def test_a_typed_value_or_connection_that_does_not_fit_is_named(c_typed3, cache, tmp_path):
    """Wrong kinds at load (exit 2 naming the connection or the value's key); an integer that does
    not fit the input it is sent to ends the run naming the receiver, its variable and the
    instant; a system that records only a string runs and leaves a complete log."""
    from mocosim.pipeline.errors import UserError

    two = (Unit("a", c_typed3), Unit("b", c_typed3))
    with pytest.raises(UserError) as info:
        Master(System(MS, MS, two, (Connection("a.s", "b.i8_in"),)), cache)
    assert info.value.key == "connections[0]"
    assert info.value.detail == ("a.s is a String and b.i8_in an Int8: only variables of one kind connect (floats, "
                                 "integers, booleans, strings or binaries)")
    with pytest.raises(UserError) as info:
        Master(System(MS, MS, two, (Connection("a.s", "b.s_in", 0, 1.5),)), cache)
    assert info.value.detail == "b.s_in is a String: its initial value is 'start' or 'first'"
    for values, detail in (({"u16_in": 70000}, "expected a UInt16 value (an integer in [0, 65535]), got 70000"),
                           ({"i8_in": 1.5}, "expected an Int8 value (an integer in [-128, 127]), got 1.5"),
                           ({"bin_in": "xyz"}, "expected a Binary value (hexadecimal digits, two per byte, at most "
                                               "10000 bytes), got 'xyz'")):
        with pytest.raises(UserError) as info:
            Master(System(MS, MS, (Unit("a", c_typed3, values),), ()), cache)
        assert (info.value.key, info.value.detail) == (f"units.a.values.{next(iter(values))}", detail)
    with pytest.raises(UserError) as info:
        Master(System(MS, MS, (Unit("a", c_typed3),), (), ("a.s",)), cache, guards={"a.s": 1.0})
    assert (info.value.key, info.value.detail) == ("guards", "s is a String: a guard bounds a number")
    # i64 = 1000 + n into an Int8: refused by the master when it is set, before the FMU sees it
    res = Master(System(MS, 5 * MS, two, (Connection("a.i64", "b.i8_in"),), ("b.i8",)), cache).run()
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "b", "i8_in", 0)
    assert res.reason == "unit 'b', variable 'i8_in', t = 0 s: 1000 is not an Int8 (an integer in [-128, 127])"
    res, log = _recorded(cache, tmp_path, System(MS, 3 * MS, (Unit("a", c_typed3),), (), ("a.s",)))
    assert res.completed and log.complete and [s for _, s in log.texts("/a/s")] == ["a#0", "a#1", "a#2", "a#3"]
    assert not log.signals


@pytest.mark.parametrize("sign", [1, -1])
def test_a_64_bit_integer_one_past_2_to_the_53_ends_the_run_naming_it(c_typed3, cache, sign):
    """i64 = gain i64_in + n: from i64_in = +-(2^53 + 1) its value at t0 is no float64; the run ends
    there naming it (it was rounded to +-2^53 and the run went on: the check compared the rounded
    float). Up to 2^53 - 1 the run completes with every value exact."""
    big = sign * (2 ** 53 + 1)
    res = Master(System(MS, 3 * MS, (Unit("a", c_typed3, {"i64_in": big}),), (), ("a.i64",)), cache).run()
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "a", "i64", 0)
    assert f"Int64 value {big} is beyond 2^53" in res.reason
    trace = Trace()
    start = sign * (2 ** 53 - 4)  # i64 = start + n, n = 0..3: within 2^53
    res = Master(System(MS, 3 * MS, (Unit("a", c_typed3, {"i64_in": start}),), (), ("a.i64",)), cache).run([trace])
    assert res.completed
    assert [int(v) for v in trace.series("a", "i64")[1]] == [start + k for k in range(4)]


def test_export_writes_each_variables_own_type(c_typed3, tmp_path):
    """SSP (and OSP) of a system of every type: each connector and each value in the type element
    SSP 1.0 has for it (Float32 -> Real, the integers and enumerations -> Integer, Boolean,
    String, Binary in hexadecimal), never a Real for a non-float."""
    import xml.etree.ElementTree as ET

    from mocosim.pipeline.export import export_osp, export_ssp

    values = {"i8_in": -5, "u16_in": 9, "gain": 3, "b_in": True, "e_in": 2, "tag": "x", "bin_in": "0a0b",
              "f32_in": 0.25}
    two = (Unit("a", c_typed3, values), Unit("b", c_typed3))
    system = System(MS, MS, two, (Connection("a.i8", "b.i8_in"), Connection("a.s", "b.s_in")))
    ssp = export_ssp(system, tmp_path / "ssp")
    root = ET.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    a = next(c for c in root.iter(f"{{{ns['ssd']}}}Component") if c.get("name") == "a")
    tags = {c.get("name"): next(iter(c)).tag.split("}")[1] for c in a.iter(f"{{{ns['ssd']}}}Connector")}
    assert {k: tags[k] for k in ("f32_in", "i8_in", "u16_in", "i64_in", "b_in", "e_in", "s_in", "bin_in", "f32", "n",
                                  "gain", "tag", "bin")} == {
        "f32_in": "Real", "i8_in": "Integer", "u16_in": "Integer", "i64_in": "Integer", "b_in": "Boolean",
        "e_in": "Integer", "s_in": "String", "bin_in": "Binary", "f32": "Real", "n": "Integer", "gain": "Integer",
        "tag": "String", "bin": "Binary"}
    params = {p.get("name"): (next(iter(p)).tag.split("}")[1], next(iter(p)).get("value"))
              for p in a.iter(f"{{{ns['ssv']}}}Parameter")}
    assert params == {"i8_in": ("Integer", "-5"), "u16_in": ("Integer", "9"), "gain": ("Integer", "3"),
                      "b_in": ("Boolean", "true"), "e_in": ("Integer", "2"), "tag": ("String", "x"),
                      "bin_in": ("Binary", "0a0b"), "f32_in": ("Real", "0.25")}
    osp = ET.parse(export_osp(system, tmp_path / "osp")).getroot()
    init = {v.get("variable"): (next(iter(v)).tag.split("}")[1], next(iter(v)).get("value"))
            for v in osp.iter("{http://opensimulationplatform.com/MSMI/OSPSystemStructure}InitialValue")}
    assert init["gain"] == ("Integer", "3") and init["b_in"] == ("Boolean", "true") and init["e_in"] == ("Integer", "2")


def test_fmi2_integer_boolean_and_string_variables_are_recorded_in_their_types(c_fmu, cache, tmp_path):
    """decay (FMI 2): its Integer step count as Int32MultiArray, its Boolean parameter as UInt8,
    its String parameter as std_msgs/String, each instant."""
    system = System(MS, 4 * MS, (Unit("d", c_fmu, {"hold": True, "label": "abc"}),), (), ("d.n", "d.hold", "d.label"))
    res, log = _recorded(cache, tmp_path, system)
    assert res.completed
    assert (log.schemas["/d/n"], log.schemas["/d/hold"]) == ("std_msgs/msg/Int32MultiArray", "std_msgs/msg/UInt8MultiArray")
    assert log.signal("/d/n").fields["data"][:, 0].tolist() == [0, 1, 2, 3, 4]
    assert log.signal("/d/hold").fields["data"][:, 0].tolist() == [1] * 5
    assert log.texts("/d/label") == [(k * MS, "abc") for k in range(5)]


def test_an_array_sized_by_a_structural_parameter_runs_with_the_parameters_start_value(c_typed3, cache, tmp_path):
    """typed3's arr has the size of its structural parameter m (start 3): read as arr[1..3],
    recorded, equal to fmpy.simulate_fmu; a dimension naming no structural parameter, or a size
    that is no whole number, is exit 2 naming the file."""
    import fmpy

    from mocosim.pipeline.cosim.fmi import read_description
    from mocosim.pipeline.errors import UserError

    desc = read_description(c_typed3)
    assert [v for v in desc.variables if v.startswith("arr")] == ["arr[1]", "arr[2]", "arr[3]"]
    res, log = _recorded(cache, tmp_path, System(MS, 10 * MS, (Unit("t", c_typed3),), (), ("t.arr",)))
    assert res.completed
    ref = fmpy.simulate_fmu(str(c_typed3), stop_time=0.01, step_size=1e-3, output_interval=1e-3, output=["arr"])
    ours = log.signal("/t/arr").fields["data"]
    assert ours.shape == (11, 3) and np.array_equal(ours, np.array([list(r) for r in ref["arr"]]))
    assert np.array_equal(ours, [[k, k + 0.5, k + 1.0] for k in range(11)])
    for old, new, words in (('<Dimension valueReference="22"/>', '<Dimension valueReference="20"/>',
                             "which is no structural parameter"),
                            ('causality="structuralParameter" variability="fixed" start="3"',
                             'causality="structuralParameter" variability="fixed" start="0"', "a size of 0")):
        bad = tmp_path / f"bad{len(words)}.fmu"
        with zipfile.ZipFile(c_typed3) as src, zipfile.ZipFile(bad, "w") as dst:
            for item in src.namelist():
                data = src.read(item)
                dst.writestr(item, data.replace(old.encode(), new.encode()) if item == "modelDescription.xml" else data)
        with pytest.raises(UserError) as info:
            read_description(bad)
        assert info.value.file == str(bad) and words in info.value.detail, info.value.detail


def _configured_reference(fmu: Path, m: int, steps: int, tmp_path) -> np.ndarray:
    """typed3's arr with m set in Configuration Mode, driven by fmpy's FMU3Slave call by call in the
    standard's order (instantiate, enter/exitConfigurationMode, initialisation, doStep): a second
    driver than our master's. fmpy.simulate_fmu has no Configuration Mode."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    d = tmp_path / f"ref{m}"
    desc = fmpy.read_model_description(str(fmu))
    fmpy.extract(str(fmu), str(d))
    f = FMU3Slave(guid=desc.guid, unzipDirectory=str(d), modelIdentifier="typed3", instanceName="ref")
    f.instantiate()
    f.enterConfigurationMode()
    f.setUInt64([22], [m])
    f.exitConfigurationMode()
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    rows = [f.getFloat64([23], m)]
    for k in range(steps):
        f.doStep(k * 1e-3, 1e-3)
        rows.append(f.getFloat64([23], m))
    f.terminate()
    f.freeInstance()
    return np.array(rows)


def test_a_structural_parameter_in_values_sizes_its_arrays_and_is_set_in_configuration_mode(c_typed3, cache, tmp_path):
    """values: {m: 5} in a scenario file: arr has 5 elements, the master sets m in Configuration Mode
    (typed3 refuses it anywhere else, as the reference FMUs do: fmpy.simulate_fmu's start value is
    refused), and arr equals fmpy's FMU3Slave driven through Configuration Mode and typed3's
    definition exactly. A size that is no UInt64, or out of 1..10^6, is exit 2 naming the key; one
    the FMU refuses (9 > 8) ends the run at its start with the FMU's message."""
    import fmpy

    from mocosim.pipeline.errors import UserError

    with pytest.raises(Exception):
        fmpy.simulate_fmu(str(c_typed3), stop_time=0.01, step_size=1e-3, start_values={"m": 5}, output=["arr"])
    doc = {"period": "1ms", "duration": "10ms", "record": ["t.arr"],
           "units": [{"name": "t", "fmu": str(c_typed3), "values": {"m": 5}}]}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["run", str(f), "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    ours = read_log(r.output.strip().splitlines()[-1]).signal("/t/arr").fields["data"]
    assert ours.shape == (11, 5)
    assert np.array_equal(ours, [[k + j / 2 for j in range(5)] for k in range(11)])
    assert np.array_equal(ours, _configured_reference(c_typed3, 5, 10, tmp_path))
    for m, detail in ((0, "array 'arr': a size of 0 (expected 1 to 1000000)"),
                      (2.5, "expected a UInt64 value (an integer in [0, 18446744073709551615]), got 2.5"),
                      (-1, "expected a UInt64 value (an integer in [0, 18446744073709551615]), got -1")):
        with pytest.raises(UserError) as info:
            Master(System(MS, MS, (Unit("t", c_typed3, {"m": m}),), (), ("t.arr",)), cache)
        assert (info.value.key, info.value.detail) == ("units.t.values.m", detail)
    res = Master(System(MS, 5 * MS, (Unit("t", c_typed3, {"m": 9}),), (), ("t.arr",)), cache).run()
    assert (res.status, res.unit, res.t_end_ns, res.steps) == ("ended_early", "t", 0, 0)
    assert "fmi3SetUInt64: m must be in 1..8" in res.reason, res.reason


# ---- an FMI 3 FMU that declares Event Mode (tests/cfmu/event3.c) ----------------------------------

@pytest.fixture(scope="module")
def c_event3(tmp_path_factory):
    return build_c_fmu(tmp_path_factory, "event3.c", "modelDescriptionEvent3.xml", "event3", "x86_64-linux")


def event3_outputs(u: float, x0: float, T: float, K: int, h: float = 1e-3) -> tuple[list, list]:
    """event3 by its definition: x' = u, at every t_j = j T (j >= 1) x halves and count grows by 1;
    x and count at t_k = k h, k = 0..K (each event at its own time)."""
    xs, cs, x, count, t = [x0], [0], x0, 0, 0.0
    events = [j * T for j in range(1, int(K * h / T) + 2)]
    for _k in range(K):
        end = t + h
        for te in [e for e in events if t < e <= end]:
            x, t = (x + u * (te - t)) * 0.5, te
            count += 1
        x += u * (end - t)
        t = end
        xs.append(x)
        cs.append(count)
    return xs, cs


def test_an_fmi3_fmu_with_event_mode_runs_without_it_and_equals_fmpy(c_event3, cache):
    """event3 declares Event Mode; the master (which has none) instantiates it with eventModeUsed =
    false, so it handles its time events inside doStep: x and count equal fmpy.simulate_fmu's
    (which does the same) and event3's definition, to 1e-12 and exactly, the events at 3.3, 6.6, 9.9,
    13.2, 16.5 and 19.8 ms."""
    import fmpy

    assert validate(c_event3) == []
    start = {"u": 2.0, "x0": 0.25, "T": 0.0033}
    ref = fmpy.simulate_fmu(str(c_event3), stop_time=0.02, step_size=1e-3, output_interval=1e-3,
                            start_values=start, output=["x", "count"])
    trace = Trace()
    r = Master(System(MS, 20 * MS, (Unit("e", c_event3, start),), (), ("e.x", "e.count")), cache).run([trace])
    assert r.completed, r.reason
    t, x = trace.series("e", "x")
    _, count = trace.series("e", "count")
    assert np.array_equal(np.round(t * 1e-9, 12), np.round(ref["time"], 12))
    assert np.abs(x - ref["x"]).max() <= 1e-12 and np.array_equal(count, ref["count"])  # its times: k h vs t + h
    xs, cs = event3_outputs(2.0, 0.25, 0.0033, 20)
    assert np.abs(x - xs).max() <= 1e-12 and count.tolist() == cs
    assert cs[-1] == 6 and cs[3] == 0 and cs[4] == 1  # the first event between 3 and 4 ms


def test_the_event_mode_double_refuses_a_master_that_asks_for_event_mode_and_ignores_it(c_event3, cache, monkeypatch):
    """event3 is as strict as the standard about Event Mode: with eventModeUsed = true a step across
    an event ends with eventHandlingNeeded, and the next doStep is refused until the importer has
    entered Event Mode, updated the discrete states and entered Step Mode (then the event is applied
    at the step's end). So a master that asked for Event Mode (the old positional-argument bug)
    and never entered it would end early at the first event, with the FMU's message."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    from mocosim.pipeline.cosim.fmi import extract_cached, read_description

    desc = read_description(c_event3)
    where = extract_cached(desc, cache)
    f = FMU3Slave(guid=desc.guid, unzipDirectory=str(where), modelIdentifier="event3", instanceName="strict")
    f.instantiate(eventModeUsed=True)
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    for k in range(3):
        assert f.doStep(k * 1e-3, 1e-3)[0] is False  # no event before 3.3 ms
    assert f.doStep(3e-3, 1e-3)[0] is True
    with pytest.raises(Exception):
        f.doStep(4e-3, 1e-3)                          # the event is pending
    with pytest.raises(Exception):
        f.enterStepMode()                             # not in Event Mode
    f.enterEventMode()
    f.updateDiscreteStates()
    f.enterStepMode()
    assert f.getInt32([3]) == [1] and f.getFloat64([2]) == [pytest.approx(4e-3 * 0.5, abs=1e-15)]
    f.doStep(4e-3, 1e-3)
    f.terminate()
    f.freeInstance()

    real = FMU3Slave.instantiate
    monkeypatch.setattr(FMU3Slave, "instantiate", lambda self, **kw: real(self, **{**kw, "eventModeUsed": True}))
    r = Master(System(MS, 20 * MS, (Unit("e", c_event3),), (), ("e.x",)), cache).run()
    assert (r.status, r.unit, r.t_end_ns) == ("ended_early", "e", 4 * MS)
    assert "fmi3DoStep with an event pending" in r.reason, r.reason
    assert fmpy  # the FMU3Slave above is fmpy's own


def test_the_description_of_a_cached_fmu_is_kept_beside_it_and_only_there(c_fmu, tmp_path, monkeypatch):
    """An FMU in the cache (which mocosim writes): its description, SHA-256 included, is kept
    beside it once read and read back equal, for that version of the file only; one that
    cannot be read is read from the FMU again. An FMU outside the cache is read every time and
    nothing is written next to it."""
    import os

    from mocosim.pipeline.cosim import fmi

    cache = tmp_path / "cache"
    cache.mkdir()
    ours = cache / "mocosim_x_0123456789ab.fmu"
    shutil.copy(c_fmu, ours)
    reads = []
    real = fmi._read_description
    monkeypatch.setattr(fmi, "_read_description", lambda p, s: reads.append(p) or real(p, s))
    fresh = fmi.read_description(ours, cache_dir=cache)
    (side,) = cache.glob("*.json")
    st = ours.stat()
    assert side.name == f"{ours.name}.{st.st_size}-{st.st_mtime_ns}.json" and len(reads) == 1
    monkeypatch.setattr(fmi, "_DESCRIPTIONS", {})  # another process
    kept = fmi.read_description(ours, cache_dir=cache)
    assert len(reads) == 1 and kept == fresh and kept.sha256 == fmi.file_sha256(ours)
    assert kept.variables["y"].dependencies == fresh.variables["y"].dependencies
    side.write_text("{not json")
    monkeypatch.setattr(fmi, "_DESCRIPTIONS", {})
    assert fmi.read_description(ours, cache_dir=cache) == fresh and len(reads) == 2
    os.utime(ours, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # another version of the file
    monkeypatch.setattr(fmi, "_DESCRIPTIONS", {})
    fmi.read_description(ours, cache_dir=cache)
    assert len(reads) == 3 and len(list(cache.glob("*.json"))) == 2
    outside = tmp_path / "theirs.fmu"
    shutil.copy(c_fmu, outside)
    for _ in range(2):
        monkeypatch.setattr(fmi, "_DESCRIPTIONS", {})
        fmi.read_description(outside, cache_dir=cache)
    assert len(reads) == 5 and list(tmp_path.glob("*.json")) == []


def test_an_fmi2_enumeration_is_set_by_name_recorded_as_an_integer_and_equals_fmpy(c_fmu, cache, tmp_path):
    """decay's FMI 2.0 Enumeration parameter `phase` set by name, its Enumeration output `level` =
    1 + (phase + n) % 3 recorded (as Int64MultiArray, the enumerations' array) equal to
    fmpy.simulate_fmu's and to the definition, exactly; a value that is no integer is exit 2 naming
    the key; one that is no item of the type is refused by the FMU, which ends the run at its
    start with the FMU's message."""
    import fmpy

    from mocosim.pipeline.errors import UserError

    system = System(MS, 6 * MS, (Unit("d", c_fmu, {"phase": 3}),), (), ("d.level",))
    res, log = _recorded(cache, tmp_path, system)
    assert res.completed and log.schemas["/d/level"] == "std_msgs/msg/Int64MultiArray"
    ours = log.signal("/d/level").fields["data"][:, 0]
    ref = fmpy.simulate_fmu(str(c_fmu), stop_time=0.006, step_size=1e-3, output_interval=1e-3,
                            start_values={"phase": 3}, output=["level"])
    assert np.array_equal(ours, ref["level"].astype(float))
    assert ours.tolist() == [1 + (3 + k) % 3 for k in range(7)]
    with pytest.raises(UserError) as info:
        Master(System(MS, MS, (Unit("d", c_fmu, {"phase": 1.5}),), ()), cache)
    assert (info.value.key, info.value.detail) == (
        "units.d.values.phase", "expected an Enumeration value (an integer in [-2147483648, 2147483647]), got 1.5")
    r = Master(System(MS, 5 * MS, (Unit("d", c_fmu, {"phase": 4}),), (), ("d.level",)), cache).run()
    assert (r.status, r.unit, r.t_end_ns, r.steps) == ("ended_early", "d", 0, 0)
    assert "phase is not an item of Phase" in r.reason, r.reason


def test_a_feedthrough_unit_that_refuses_its_input_fails_where_it_is_set_before_it_is_read(c_fmu, cache):
    """decay's yu = u is direct feedthrough: when yu is read, u is set first in the same instant.
    The runaway source (1161111 >= 1e6 at 12 ms) into d.u with d.yu recorded: the set before the
    read is refused, and the run ends at 12 ms naming the unit, fmi2SetReal and the FMU's message;
    up to there yu is the source's value at the same instant."""
    trace = Trace()
    system = System(MS, 20 * MS, (Unit("f", build_block_fmu(units.Faulty, None, cache), {"t_fault": 0.005, "mode": 3}),
                                  Unit("d", c_fmu)), (Connection("f.y", "d.u"),), ("d.yu", "f.y"))
    res = Master(system, cache).run([trace])
    assert (res.status, res.unit, res.t_end_ns) == ("ended_early", "d", 12 * MS)
    assert res.reason == "unit 'd', t = 0.012 s: fmi2SetReal returned error (fmi2SetReal: u out of range (|u| >= 1e6))"
    _, yu = trace.series("d", "yu")
    _, fy = trace.series("f", "y")
    assert len(yu) == 12 and np.array_equal(yu, fy[:12])


def test_a_guard_names_the_element_beyond_its_bound_not_one_at_it(c_fmu3, cache):
    """decay3's y = x0 = [1, 5] at t0 with a guard of 1 on y: y[1] is at the bound, not beyond it;
    the run ends at t0 naming y[2]."""
    system = System(MS, 5 * MS, (Unit("d", c_fmu3, {"k": 0.0, "x0": [1.0, 5.0], "u": [0.0, 0.0]}),), (), ("d.y",))
    res = Master(system, cache, guards={"d.y": 1.0}).run()
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "d", "y[2]", 0)
    assert res.reason == "unit 'd', variable 'y[2]', t = 0 s: diverged: |y[2]| = 5 > 1"


def test_a_string_the_receiver_refuses_ends_the_run_at_that_instant_naming_it(c_typed3, cache):
    """a.s = s_in "#" n grows with n; b.s_in takes fewer than 64 characters: with 61 of them in
    a.s_in, a.s reaches 64 at n = 10, and b refuses it when it is given, before its step at 10 ms:
    the run ends there naming b, s_in, the call and typed3's message."""
    two = (Unit("a", c_typed3, {"s_in": "x" * 61}), Unit("b", c_typed3))
    res = Master(System(MS, 20 * MS, two, (Connection("a.s", "b.s_in"),), ("b.s",)), cache).run()
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "b", "s_in", 10 * MS)
    assert res.reason.startswith("unit 'b', variable 's_in', t = 0.01 s:") and "s_in too long" in res.reason, res.reason


@pytest.mark.parametrize("read_before_step", [False, True])
def test_a_warning_on_a_set_passes_and_a_discarded_set_ends_the_run(c_fmu, cache, read_before_step):
    """decay takes u >= 1e5 with fmi2Warning and does not take u <= -1e5 (fmi2Discard). The runaway
    source reaches +-116111 at 11 ms: upwards the warning passes and the run ends at 12 ms, where
    1161111 is refused; downwards the discarded set ends it at 11 ms, naming fmi2SetReal, the
    status and the FMU's message. Both where u is set before yu is read in the instant and where it
    is set only before the step."""
    record = ("d.yu", "d.y") if read_before_step else ("d.y",)
    ends = {}
    for mode in (3, 4):
        system = System(MS, 20 * MS, (Unit("f", build_block_fmu(units.Faulty, None, cache), {"t_fault": 0.005, "mode": mode}),
                                      Unit("d", c_fmu)), (Connection("f.y", "d.u"),), record)
        ends[mode] = Master(system, cache).run()
    up, down = ends[3], ends[4]
    assert (up.status, up.unit, up.t_end_ns) == ("ended_early", "d", 12 * MS)
    assert up.reason == "unit 'd', t = 0.012 s: fmi2SetReal returned error (fmi2SetReal: u out of range (|u| >= 1e6))"
    assert (down.status, down.unit, down.t_end_ns) == ("ended_early", "d", 11 * MS)
    assert down.reason == "unit 'd', t = 0.011 s: fmi2SetReal returned discard (fmi2SetReal: u <= -1e5 discarded)"


def test_a_delayed_input_holds_its_modeldescription_start_until_the_first_arrival(c_fmu, cache):
    """clock -> d.u, 3 ms late, initial `start`, no value given for u: until the first arrival u is
    decay's start value in its modelDescription (1.0), so y = 1 - e^-t exactly (k = 1, x0 = 0)."""
    trace = Trace()
    system = System(MS, 5 * MS, (Unit("c", build_block_fmu(units.Clock, None, cache)), Unit("d", c_fmu)),
                    (Connection("c.y", "d.u", 3 * MS, "start"),), ("d.y",))
    assert Master(system, cache).run([trace]).completed
    t, y = trace.series("d", "y")
    assert np.allclose(y[:4], 1.0 - np.exp(-t[:4] * 1e-9), atol=1e-15, rtol=0) and y[3] > 0.0029


def test_a_guard_on_an_array_whose_first_element_is_not_read_still_guards_the_others(c_fmu3, cache):
    """Only d.y[2] is recorded (read), the guard is on all of d.y: y[1] has no value to check,
    y[2] = 5 > 1 ends the run at t0."""
    system = System(MS, 5 * MS, (Unit("d", c_fmu3, {"k": 0.0, "x0": [0.0, 5.0], "u": [0.0, 0.0]}),), (), ("d.y[2]",))
    res = Master(system, cache, guards={"d.y": 1.0}).run()
    assert (res.status, res.variable, res.t_end_ns) == ("ended_early", "y[2]", 0), res.reason


def test_a_guard_on_an_input_or_a_parameter_is_refused(c_fmu3, cache):
    """A guard bounds what a unit computes: on an input or a parameter (never read) it would guard
    nothing, silently; it is exit 2 naming the key."""
    from mocosim.pipeline.errors import UserError

    for ref, what in (("d.u", "d.u[1] is an input"), ("d.k", "d.k is a parameter")):
        with pytest.raises(UserError) as info:
            Master(System(MS, MS, (Unit("d", c_fmu3),), (), ("d.y",)), cache, guards={ref: 1.0})
        assert (info.value.key, info.value.detail) == ("guards", f"{what}: a guard bounds an output")


def test_a_system_with_text_connections_is_neither_checkpointed_nor_resumed(c_typed3, cache):
    """What a String or Binary connection carries is not in a checkpoint: asked to checkpoint, or to
    resume, such a system is refused (exit 2) naming the option; without either it is built."""
    from mocosim.pipeline.errors import UserError

    system = System(MS, 10 * MS, (Unit("a", c_typed3), Unit("b", c_typed3)), (Connection("a.s", "b.s_in"),))
    for kw, key in (({"checkpoint_every_ns": 5 * MS}, "--checkpoint-every"), ({"resume": {"t_ns": 5 * MS}}, "--resume")):
        with pytest.raises(UserError) as info:
            Master(system, cache, **kw)
        assert (info.value.key, info.value.detail) == (key, "a system with String or Binary connections cannot be "
                                                            "checkpointed (what they carry is not saved)")
    assert Master(system, cache).run([]).completed


def _rosout(path):
    """The log's /rosout messages, decoded by mcap-ros2-support (not our reader): (t, level, name, msg)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        return [(m.log_time, d.level, d.name, d.msg) for _, _, m, d in
                make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/rosout"])]


def test_an_fmus_warnings_reach_stderr_and_the_log_with_the_unit_and_the_instant(c_fmu, c_fmu3, cache, tmp_path,
                                                                                  capfd):
    """FMI 2: decay takes u >= 1e5 with fmi2Warning and a message (the runaway source passes it at
    11 ms); FMI 3: decay3's step that leaves |y| > 1000 is made with fmi3Warning and a message. Each
    message is on stderr with its unit and instant, and in the log's /rosout as an
    rcl_interfaces/msg/Log (WARN, the unit as name), read back by another decoder."""
    from mocosim.pipeline.log.recorder import McapRecorder

    def run(system, name):
        log = tmp_path / f"{name}.mcap"
        res = Master(system, cache).run([McapRecorder(log, channels=[], joint_names=None, urdf=None, tf_source=None)])
        return res, _rosout(log)

    system = System(MS, 20 * MS, (Unit("f", build_block_fmu(units.Faulty, None, cache), {"t_fault": 0.005, "mode": 3}),
                                  Unit("d", c_fmu)), (Connection("f.y", "d.u"),), ("d.y",))
    res, msgs = run(system, "fmi2")
    assert res.t_end_ns == 12 * MS  # (the next value is refused: the run's reason)
    err = capfd.readouterr().err
    assert "warning: unit 'd', t = 0.011 s: fmi2SetReal: u >= 1e5" in err
    assert (11 * MS, 30, "d", "fmi2SetReal: u >= 1e5") in msgs
    assert (12 * MS, 40, "d", "fmi2SetReal: u out of range (|u| >= 1e6)") in msgs  # the error too, in the log
    system = System(MS, 10 * MS, (Unit("a", c_fmu3, {"k": 1.0, "x0": [0.0, 0.0], "u": [2e5, 0.0]}),), (), ("a.y",))
    res, msgs = run(system, "fmi3")
    assert res.completed
    # y[1] = 2e5 (1 - e^-t) passes 1000 in the first step (t = 1 ms: 199.9) ... at t = 6 ms: 1196
    warned = [t for t, level, name, text in msgs if (level, name, text) == (30, "a", "fmi3DoStep: |y| > 1000")]
    first = next(k for k in range(1, 11) if 2e5 * (1 - np.exp(-k * 1e-3)) > 1e3) - 1  # the step from t_k ends past it
    assert warned == [k * MS for k in range(first, 10)]
    assert f"warning: unit 'a', t = {first * 1e-3:.9g} s: fmi3DoStep: |y| > 1000" in capfd.readouterr().err


@pytest.mark.parametrize("backend", ["native", "native-fmi3"])
def test_a_native_unit_says_why_it_refuses_through_the_fmi_logger(cache, backend):
    """A native unit's refusal comes with its reason through the importer's logger (FMI 2 and, through
    the FMI 3 layer, FMI 3): setting an output names the call and the value reference."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    from mocosim.pipeline.scenario.expand import Scenario

    u = Scenario.load(Path(__file__).resolve().parent.parent / "scenarios" / "panda_pd_gravity.yaml",
                      [f"backend={backend}"]).to_system(cache).units[0]
    md = read_model_description(str(u.fmu))
    q = next(v for v in md.modelVariables if v.name in ("q", "q[1]"))
    seen = []
    kw = dict(guid=md.guid, unzipDirectory=extract(str(u.fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="p")
    if backend == "native":
        s = FMU2Slave(**kw)
        s.instantiate(loggingOn=True, callbacks=None)
        s.setupExperiment(startTime=0.0)
    else:
        s = FMU3Slave(**kw)
        s.instantiate(logMessage=lambda env, st, cat, msg: seen.append((st, cat, msg)))
    import fmpy

    if backend == "native":  # fmpy's default FMI 2 logger prints; catch it through our instance instead
        from mocosim.pipeline.cosim.fmi import FmuInstance, read_description
        s.freeInstance()
        inst = FmuInstance(read_description(u.fmu), "p", Path(kw["unzipDirectory"]))
        inst.on_message = lambda st, cat, text: seen.append((st, cat.encode(), text.encode()))
        inst.instantiate(0.0, 1.0, {})
        with pytest.raises(fmpy.fmi1.FMICallException):
            inst.fmu.setReal([q.valueReference], [1.0])
        inst.terminate()
    else:
        with pytest.raises(fmpy.fmi1.FMICallException):
            s.setFloat64([q.valueReference], [1.0] * 7)
        s.freeInstance()
    want = f"fmi2SetReal: value reference {q.valueReference} is an output or unknown"
    assert any(st == 3 and msg.decode() == want for st, _, msg in seen), seen


def test_a_variable_fmi_lets_a_master_set_before_initialisation_is_set(c_fmu, cache):
    """decay's output y has initial="exact": FMI lets a master set its start before initialisation
    (as BouncingBall's h, its initial height), and fmpy does; so does `values: {y: 2}`, and the run
    starts from it, equal to fmpy.simulate_fmu. An output without an exact start (yu, calculated)
    is still refused, naming why."""
    import fmpy

    from mocosim.pipeline.errors import UserError

    trace = Trace()
    system = System(MS, 10 * MS, (Unit("d", c_fmu, {"y": 2.0, "k": 3.0, "u": 0.0}),), (), ("d.y",))
    assert Master(system, cache).run([trace]).completed
    ref = fmpy.simulate_fmu(str(c_fmu), stop_time=0.01, step_size=1e-3, output_interval=1e-3,
                            start_values={"y": 2.0, "k": 3.0, "u": 0.0}, output=["y"])
    t, y = trace.series("d", "y")
    assert y[0] == 2.0 and np.allclose(y, 2.0 * np.exp(-3.0 * t * 1e-9), rtol=0, atol=1e-12)
    assert np.allclose(y, ref["y"][np.unique(np.round(ref["time"], 12), return_index=True)[1]], rtol=0, atol=1e-12)
    with pytest.raises(UserError) as err:
        Master(System(MS, MS, (Unit("d", c_fmu, {"yu": 1.0}),), ()), cache)
    assert err.value.key == "units.d.values.yu" and "continuous output (initial='calculated')" in err.value.detail


def _with_start_time(c_fmu, tmp_path, start: str) -> Path:
    """decay with a DefaultExperiment startTime in its modelDescription (as Roberts declares 1e-5 s)."""
    out = tmp_path / f"decay_{start}.fmu"
    with zipfile.ZipFile(c_fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"  <ModelVariables>",
                                    f'  <DefaultExperiment startTime="{start}"/>\n  <ModelVariables>'.encode())
            dst.writestr(item, data)
    return out


def test_an_fmus_declared_start_time_is_the_runs_unless_the_scenario_says(c_fmu, tmp_path, capfd):
    """Roberts declares its experiment's startTime (1e-5 s), and fmpy starts there: so does a generic
    scenario without `start:` (t0 = 10 us, every instant on t0 + k h, equal to fmpy.simulate_fmu);
    `start: 0` chooses; FMUs that declare different start times run from 0 with a notice naming them."""
    import fmpy

    from mocosim.pipeline.scenario.expand import Scenario

    fmu = _with_start_time(c_fmu, tmp_path, "1e-05")
    doc = {"period": "1ms", "duration": "10ms", "units": [{"name": "d", "fmu": fmu.name, "values": {"k": 2.0, "x0": 1.0}}],
           "record": ["d.y"]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    system = Scenario.load(path, []).to_system(tmp_path)
    assert system.start_ns == 10_000
    trace = Trace()
    assert Master(system, tmp_path).run([trace]).completed
    t, y = trace.series("d", "y")
    assert t[0] == 10_000 and t[-1] == 10_010_000
    ref = fmpy.simulate_fmu(str(fmu), stop_time=0.01001, step_size=1e-3, output_interval=1e-3,
                            start_values={"k": 2.0, "x0": 1.0}, output=["y"])
    assert ref["time"][0] == pytest.approx(1e-5) and np.allclose(y, ref["y"][:len(y)], rtol=0, atol=1e-12)
    assert Scenario.load(path, ["start=0"]).to_system(tmp_path).start_ns == 0
    other = _with_start_time(c_fmu, tmp_path, "0.5")
    doc["units"].append({"name": "e", "fmu": other.name})
    path.write_text(yaml.safe_dump(doc))
    capfd.readouterr()
    assert Scenario.load(path, []).to_system(tmp_path).start_ns == 0
    err = capfd.readouterr().err
    assert "the FMUs declare start times the run cannot share (d 1e-05 s, e 0.5 s): it starts at 0 s" in err


def test_what_is_not_supported_is_refused_saying_what_is_missing(c_fmu, c_fmu3, tmp_path, cache):
    """An FMU with only Model Exchange, and an FMI 3 FMU that declares a clock, are exit 2 naming
    the file and what mocosim does not have (an integrator, clocks); a binary for another platform
    lists the platforms it has."""
    from mocosim.pipeline.cosim.fmi import read_description
    from mocosim.pipeline.errors import UserError

    def edited(src, name, edit, rename=None):
        out = tmp_path / name
        with zipfile.ZipFile(src) as a, zipfile.ZipFile(out, "w") as b:
            for item in a.infolist():
                data = a.read(item)
                if item.filename == "modelDescription.xml":
                    data = edit(data)
                b.writestr(rename(item.filename) if rename else item.filename, data)
        return out

    me = edited(c_fmu, "me.fmu", lambda d: d.replace(b"<CoSimulation ", b"<ModelExchange ").replace(
        b' canHandleVariableCommunicationStepSize="true"', b""))
    with pytest.raises(UserError) as err:
        read_description(me)
    assert err.value.file == str(me) and err.value.detail.startswith(
        "the FMU has no co-simulation interface (it offers Model Exchange): mocosim is a co-simulation master")
    clock = edited(c_fmu3, "clock.fmu", lambda d: d.replace(
        b"  </ModelVariables>", b'    <Clock name="tick" valueReference="99" causality="input" variability="discrete" '
        b'intervalVariability="constant" intervalDecimal="0.01"/>\n  </ModelVariables>'))
    with pytest.raises(UserError) as err:
        read_description(clock)
    assert err.value.detail.startswith("the FMU declares clocks (tick): FMI 3 clocks")
    other = edited(c_fmu, "other.fmu", lambda d: d, rename=lambda n: n.replace("linux64", "darwin64"))
    with pytest.raises(UserError) as err:
        read_description(other)
    assert "the FMU has no binary for this platform (binaries/linux64/decay.so); it has: darwin64" == err.value.detail


@pytest.mark.parametrize("which", ["fmi2", "fmi3"])
def test_a_freed_instance_lends_its_bindings_to_the_next_and_a_failed_one_does_not(c_fmu, c_fmu3, cache, which):
    """FmuInstance.terminate frees the FMU's instance and keeps fmpy's bindings for the next instance of
    the same FMU in this process (a batch worker's next run): that instance starts from the FMU's start
    values (the strict test FMU checks the call sequence of each), its name its own; an instance whose
    call failed lends nothing."""
    from mocosim.pipeline.cosim import fmi
    from mocosim.pipeline.errors import RunError

    desc = fmi.read_description(c_fmu if which == "fmi2" else c_fmu3)
    where = fmi.extract_cached(desc, cache)

    def run(name, k):  # from x0 = 0.7 (not at rest at 0), under an input that moves every step
        inst = fmi.FmuInstance(desc, name, where)
        bindings = inst.fmu
        inst.instantiate(0.0, 1.0, {"k": k, **({"x0": 0.7} if which == "fmi2" else {"x0[1]": 0.7, "x0[2]": 0.7})})
        y = inst.prepare(["y" if which == "fmi2" else "y[1]"])
        u = inst.prepare(["u" if which == "fmi2" else "u[1]"])
        ys = [float(inst.get_real(y, 0)[0])]
        for i in range(5):
            u.values[0] = 3.0 * np.sin(0.7 * i)
            inst.set_real(u, i * MS)
            inst.do_step(i * MS, MS)
            ys.append(float(inst.get_real(y, (i + 1) * MS)[0]))
        inst.terminate()
        return bindings, ys

    first, y1 = run("one", 1.0)
    assert first.component is None  # freed
    second, y2 = run("two", 1.0)
    assert second is first and second.instanceName == "two"  # the same bindings, its own name
    assert y1[0] == 0.7 and y1[-1] != 0.7  # it started at x0 and moved
    assert y2 == y1  # from the start values again, not where the first one ended
    third, y3 = run("three", 2.0)
    assert third is first and y3 != y1
    broken = fmi.FmuInstance(desc, "broken", where)
    assert broken.fmu is first
    broken.instantiate(0.0, 1.0, {"k": 1.0})
    with pytest.raises(RunError):
        broken.do_step(5 * MS, MS)  # off the FMU's clock: an error status
    broken.terminate()
    assert fmi.FmuInstance(desc, "after", where).fmu is not first  # the failed one's bindings are not lent
