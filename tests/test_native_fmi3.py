"""Our native units as FMI 3.0 FMUs (`backend: native-fmi3`, fmus/native/fmi3.hpp over the FMI 2.0
functions): each declared vector one Float64 array (`q[6]` one variable), valid for fmpy, equal to
the FMI 2.0 unit value for value alone in fmpy.simulate_fmu and in closed loop in our master,
checkpoints included."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from mocosim.controllers.registry import KINDS, PLANTS
from mocosim.controllers.robots import robot_spec
from mocosim.pipeline.cosim.fmi import read_description, validate
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def native_ok(cache):
    from mocosim.fmus.native import NativeUnavailable, build_all

    if shutil.which("g++") is None:
        pytest.skip("no C++ compiler")
    try:
        build_all(cache)
    except NativeUnavailable as exc:  # with a compiler, a build that fails is a failure
        pytest.fail(f"the native libraries do not build: {exc}")


def _every_native_unit():
    from mocosim.fmus.native import NATIVE_BLOCKS

    return [("plant", "rigid")] + [(kind, name) for kind, names in sorted(NATIVE_BLOCKS.items()) for name in names]


@pytest.mark.parametrize("kind,name", _every_native_unit())
def test_each_native_unit_as_fmi3_is_valid_has_array_ports_and_equals_its_fmi2_twin_in_fmpy(native_ok, cache, kind,
                                                                                             name):
    """The FMI 3.0 FMU of each native unit on the UR5 (6 joints): fmpy finds no problem in it; each
    declared vector is one array variable whose elements our reader names as the FMI 2.0 unit's;
    with the same inputs (drawn, every element) fmpy.simulate_fmu gives every output equal to the
    FMI 2.0 unit's, exactly (the same C++ behind both)."""
    import fmpy

    from mocosim.fmus.native import _block_variables, build_native_fmu

    cls = PLANTS[name] if kind == "plant" else KINDS[kind][name]
    spec = robot_spec("ur5")
    n = 6
    p = cls.resolve_params(n)
    f2, _ = build_native_fmu(cls, spec, p, cache, fmi=2)
    f3, _ = build_native_fmu(cls, spec, p, cache, fmi=3)
    assert validate(f3) == []
    d2, d3 = read_description(f2), read_description(f3)
    assert d3.fmi_version == "3.0" and set(d3.variables) - {"time"} == set(d2.variables)
    variables, layout = _block_variables(cls, n)
    md = fmpy.read_model_description(str(f3))
    arrays = {v.name: [int(dim.start) for dim in v.dimensions] for v in md.modelVariables if v.dimensions}
    assert {k for k, (_, m) in layout.items() if m > 1} <= set(arrays)
    rng = np.random.default_rng(7)
    s2, s3 = {}, {}
    for decl in cls.inputs:
        first, m = layout[decl.name]
        x = rng.uniform(-0.6, 0.6, m)
        names = [v[0] for v in variables[first:first + m]]
        s2.update(zip(names, x.tolist()))
        s3[decl.name] = x.tolist() if decl.name in arrays else float(x[0])
    opts = dict(stop_time=0.01, step_size=1e-3, output_interval=1e-3)
    r2 = fmpy.simulate_fmu(str(f2), start_values=s2, **opts)
    r3 = fmpy.simulate_fmu(str(f3), start_values=s3, **opts)
    assert len(r2) == len(r3) == 11
    for decl in cls.outputs:
        first, m = layout[decl.name]
        ours = np.asarray(r3[decl.name], dtype=float).reshape(len(r3), -1)
        twin = np.column_stack([r2[v[0]] for v in variables[first:first + m]])
        assert ours.shape == twin.shape and np.array_equal(ours, twin), decl.name


CLOSED_LOOPS = ["panda_computed_torque.yaml", "ur5_adaptive_payload.yaml", "panda_task_computed_torque.yaml",
                "puma560_pd_differentiated.yaml", "planar2_adaptive_computed_torque.yaml"]


@pytest.mark.parametrize("scenario", CLOSED_LOOPS)
def test_a_scenario_with_fmi3_units_equals_the_fmi2_run_value_for_value(native_ok, cache, tmp_path, scenario):
    """A shipped scenario (joint, adaptive, task-space, differentiated and Craig's adaptive law with
    its acceleration estimate), 0.2 s, with backend=native-fmi3: every unit ran as an FMI 3.0 FMU
    (the log says so) and every recorded signal equals the FMI 2.0 run's exactly."""
    logs = {}
    for backend in ("native", "native-fmi3"):
        sc = Scenario.load(SCEN / scenario, ["duration=0.2", f"backend={backend}"])
        log, res = run_scenario(sc, tmp_path / backend, cache_dir=cache)
        assert res.completed, res.reason
        logs[backend] = read_log(log)
    a, b = logs["native"], logs["native-fmi3"]
    assert set(b.metadata["backends"].values()) == {"native-fmi3"} and set(a.metadata["backends"].values()) == {"native"}
    assert sorted(a.signals) == sorted(b.signals) and a.signals
    for topic in a.signals:
        fa, fb = a.signal(topic).fields, b.signal(topic).fields
        assert np.array_equal(a.signal(topic).t, b.signal(topic).t), topic
        for k in fa:
            assert np.array_equal(fa[k], fb[k], equal_nan=True), (topic, k)


def test_an_fmi3_run_checkpointed_and_resumed_equals_the_uninterrupted_one(native_ok, cache, tmp_path):
    """The FMI 3.0 units' state get, serialize, deserialize and set (fmi3.hpp over the FMI 2.0
    ones): a run of the adaptive law resumed from its checkpoint at 0.1 s ends where the
    uninterrupted run does, every recorded value equal."""
    import json

    sets = ["duration=0.2", "backend=native-fmi3"]
    whole, res = run_scenario(Scenario.load(SCEN / "ur5_adaptive_payload.yaml", sets), tmp_path / "a", cache_dir=cache,
                              checkpoint_every_ns=100_000_000)
    assert res.completed
    ck = json.loads(Path(whole).with_suffix(".ckpt.json").read_text())
    again, res = run_scenario(Scenario.load(SCEN / "ur5_adaptive_payload.yaml", sets), tmp_path / "b", cache_dir=cache,
                              resume=ck)
    assert res.completed
    a, b = read_log(whole), read_log(again)
    for topic in a.signals:
        ta, tb = a.signal(topic).t, b.signal(topic).t
        keep = ta >= tb[0]
        assert tb[0] > 0 and np.array_equal(ta[keep], tb), topic
        for k, v in a.signal(topic).fields.items():
            assert np.array_equal(v[keep], b.signal(topic).fields[k], equal_nan=True), (topic, k)


def test_the_fmi3_layer_keeps_the_standards_call_sequence_and_counts(native_ok, cache, tmp_path):
    """As strict as the reference FMUs, each refusal logged: no Event Mode or early return at
    instantiation, no doStep before initialisation, a get whose nValues is not the arrays'
    elements, an unknown value reference, a set after fmi3Terminate."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    from mocosim.fmus.native import build_native_fmu

    cls = KINDS["law"]["computed_torque"]
    f3, _ = build_native_fmu(cls, robot_spec("ur5"), cls.resolve_params(6), cache, fmi=3)
    md = fmpy.read_model_description(str(f3))
    where = tmp_path / "x"
    fmpy.extract(str(f3), str(where))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    said = []

    def slave():
        return FMU3Slave(guid=md.guid, unzipDirectory=str(where), modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName="strict")

    log = lambda env, status, category, message: said.append(message.decode())  # noqa: E731
    for kw, why in (({"eventModeUsed": True}, "Event Mode is not supported"),
                    ({"earlyReturnAllowed": True}, "early return is not supported")):
        with pytest.raises(Exception):
            slave().instantiate(logMessage=log, **kw)
        assert said[-1] == why
    f = slave()
    f.instantiate(logMessage=log)
    with pytest.raises(Exception):
        f.doStep(0.0, 1e-3)
    assert said[-1] == "Illegal call sequence: fmi3DoStep outside Step Mode"
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    assert len(f.getFloat64([vr["tau"]], 6)) == 6
    with pytest.raises(Exception):
        f.getFloat64([vr["tau"]], 5)
    assert said[-1] == "fmi3GetFloat64: unknown variable or wrong nValues"
    with pytest.raises(Exception):
        f.getFloat64([vr["tau"] + 1], 1)  # inside the array: no variable starts there
    f.doStep(0.0, 1e-3)
    f.terminate()
    with pytest.raises(Exception):
        f.setFloat64([vr["q"]], [0.0] * 6)
    assert said[-1] == "Illegal call sequence: set after fmi3Terminate"
    f.freeInstance()
