"""Exact interop from the states users run: our exported units in other masters (libcosim, Ecos)
and in fmpy, from the shipped scenarios' own initial states (q0 != 0) and moving references;
Initialization Mode right for every unit; an FMI 3 export that starts from the scenario's values;
the SSP of FMI 3 units named as FMI 3 names them."""
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from click.testing import CliRunner
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from mocosim.pipeline.cli import main
from mocosim.pipeline.cosim.fmi import read_description
from mocosim.pipeline.cosim.master import Master
from mocosim.pipeline.cosim.plan import start_values
from mocosim.pipeline.scenario.expand import Scenario
from test_master import MS, Trace

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
HERE = Path(__file__).resolve().parent
# the shipped scenarios with the states users run: q0 = home + 0.05 rad and a quintic from 0.2 s (panda);
# q0 = home and sines from t = 0 (UR5)
MOVING = ["panda_computed_torque", "ur5_paden_panja"]
REFS = ["plant.q[1]", "plant.q[2]", "plant.dq[2]", "trajectory.q_d[2]", "controller.tau[1]", "controller.tau[2]"]
STEPS = 400


def _ours(scen: Path, sets: list[str], cache) -> np.ndarray:
    trace = Trace()
    system = Scenario.load(scen, sets).to_system(cache)
    assert Master(system, cache).run([trace]).completed
    return np.column_stack([trace.series(*r.split(".", 1))[1] for r in REFS])


def _theirs(runner: str, config: str, tmp_path) -> np.ndarray:
    out = tmp_path / f"{runner}.json"
    p = subprocess.run([sys.executable, str(HERE / runner), str(out), config, str(MS), str(STEPS), *REFS],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return np.array(json.loads(out.read_text())["values"])


def _export(scen, fmt, dest, sets, cache) -> str:
    r = CliRunner().invoke(main, ["export", str(scen), "--format", fmt, "-o", str(dest),
                                  *[a for s in sets for a in ("--set", s)]], env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0, r.output
    return r.output.strip().splitlines()[-1]


@pytest.mark.parametrize("name", MOVING)
def test_libcosim_and_ecos_run_our_export_as_our_master_from_the_scenarios_own_state(name, tmp_path, cache):
    """The FMI 2 export (OSP and SSP) in libcosim, and the SSP in Ecos, against our master with
    `coupling: jacobi` and `initialization: exchange`, from the scenario's own q0 and moving
    reference: equal to 1e-12 at every sample, t0 included. Ecos observes a controller's output
    after it has passed the step's values on (one sample ahead of libcosim and us); its states equal."""
    scen = SCENARIOS / f"{name}.yaml"
    sets = [f"duration={STEPS / 1000}", "coupling=jacobi", "initialization=exchange", "backend=native"]
    ours = _ours(scen, sets, cache)
    sc = Scenario.load(scen, sets)
    assert np.abs(sc.resolved["plant"]["q0"]).max() > 0.1 and np.ptp(ours[:, 3]) > 1e-2  # a start away from 0, a moving reference
    tight = dict(rtol=1e-12, atol=1e-12)
    for fmt in ("osp", "ssp"):
        theirs = _theirs("libcosim_runner.py", _export(scen, fmt, tmp_path / fmt, sets, cache), tmp_path)
        assert theirs.shape == ours.shape and np.allclose(ours, theirs, **tight), (fmt, np.abs(ours - theirs).max(0))
    ecos = _theirs("ecos_runner.py", str(next((tmp_path / "ssp").glob("*.ssp"))), tmp_path)
    assert np.allclose(ours[:, :4], ecos[:, :4], **tight), np.abs(ours[:, :4] - ecos[:, :4]).max(0)
    assert np.allclose(ours[1:, 4:], ecos[:-1, 4:], **tight)  # the controller read after its inputs are updated
    # the exchange gives the law the true initial state: its first torque is the one of gauss-seidel's instant
    # (which reads the plant after Initialization Mode); a plant that reported q = 0 there would differ
    gauss_seidel = _ours(scen, [s for s in sets if "coupling" not in s], cache)
    np.testing.assert_array_equal(gauss_seidel[0], ours[0])
    # the other start-up: every input holds its start value at t0, so the first torque is not the true one
    start_values_run = _ours(scen, [s for s in sets if "initialization" not in s], cache)
    assert np.abs(start_values_run[0, 4:] - ours[0, 4:]).max() > 1.0
    assert np.array_equal(start_values_run[0, :4], ours[0, :4])  # the same state, another first torque


def _slave(fmu: str, desc, tag: str):
    """An fmpy slave of our FMU, instantiated as a third-party master does (fmpy's own calls)."""
    unzip = fmpy.extract(fmu)
    kw = dict(guid=desc.guid, unzipDirectory=unzip, modelIdentifier=desc.model_identifier, instanceName=tag)
    if desc.fmi_version.startswith("3"):
        s = FMU3Slave(**kw)
        s.instantiate()
    else:
        s = FMU2Slave(**kw)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
    return s


def _set(s, desc, values: dict):
    """Every value given, an FMI 3 array whole."""
    grouped = {}
    for name, v in values.items():
        var = desc.variables[name]
        grouped.setdefault((var.vr, var.type), []).append((var.index, v))
    for (vr, t), items in grouped.items():
        vals = [v for _, v in sorted(items)]
        if t in ("Real", "Float64"):
            (s.setFloat64 if desc.fmi_version.startswith("3") else s.setReal)([vr], vals)
        else:
            (s.setInt32 if desc.fmi_version.startswith("3") else s.setInteger)([vr], [int(v) for v in vals])


def _get(s, desc, names: list[str]) -> np.ndarray:
    out = []
    for name in names:
        var = desc.variables[name]
        if desc.fmi_version.startswith("3"):
            out.append(s.getFloat64([var.vr], nValues=var.size)[var.index])
        else:
            out.append(s.getReal([var.vr])[0])
    return np.array(out)


@pytest.mark.parametrize("backend", ["native", "native-fmi3", "python"])
def test_every_unit_reports_its_initial_state_in_initialization_mode(backend, cache):
    """FMI 2 section 4.2.4 (FMI 3 likewise): outputs read in Initialization Mode are those of the
    initial state, from the start values and the parameters set. Each unit of a shipped scenario
    (q0 = home + 0.05 rad), driven by fmpy's calls as a master that reads there: the plant gives q0
    and dq0, the trajectory its start, the law the torque of those inputs; each equal to what it gives
    after Initialization Mode; and a read there changes nothing later (the plant's ddq is not frozen)."""
    sc = Scenario.load(SCENARIOS / "panda_computed_torque.yaml", [f"backend={backend}"])
    q0 = sc.resolved["plant"]["q0"]
    system = sc.to_system(cache)
    state = {}
    for u in system.units:
        desc = read_description(u.fmu)
        values = start_values(u, desc)
        outs = [v.name for v in desc.variables.values() if v.causality == "output"]
        ins = [v.name for v in desc.variables.values() if v.causality == "input"]
        feed = {n: state[n] for n in ins if n in state}  # the law's inputs: the plant's and the trajectory's
        early, late = _slave(u.fmu, desc, "early"), _slave(u.fmu, desc, "late")
        for s in (early, late):
            _set(s, desc, values | feed)
            s.enterInitializationMode()
        y_init = _get(early, desc, outs)  # read in Initialization Mode (only `early`)
        for s in (early, late):
            s.exitInitializationMode()
        np.testing.assert_array_equal(y_init, _get(late, desc, outs))
        for s in (early, late):
            s.doStep(0.0, 1e-3)
        np.testing.assert_array_equal(_get(early, desc, outs), _get(late, desc, outs))
        for s in (early, late):
            s.terminate()
            s.freeInstance()
        got = dict(zip(outs, y_init))
        if u.name == "plant":
            np.testing.assert_array_equal([got[f"q[{i + 1}]"] for i in range(7)], q0)
            np.testing.assert_array_equal([got[f"dq[{i + 1}]"] for i in range(7)], np.zeros(7))
            assert np.abs(q0).max() > 0.1
            state |= {k: v for k, v in got.items() if k.startswith(("q[", "dq["))}
        elif u.name == "trajectory":
            np.testing.assert_array_equal([got[f"q_d[{i + 1}]"] for i in range(7)], sc.resolved["trajectory"]["q_start"])
            state |= got
        else:
            assert np.abs([got[f"tau[{i + 1}]"] for i in range(7)]).max() > 1.0  # e(0) = -0.05 rad under Kp = 400


SCENARIO_KINDS = ["panda_computed_torque", "ur5_paden_panja", "puma560_pd_differentiated", "planar2_adaptive_slotine_li",
                  "panda_task_computed_torque", "panda_pd_gravity"]  # every trajectory, the differentiator, law families


@pytest.mark.parametrize("name", SCENARIO_KINDS)
def test_an_fmi3_export_of_every_unit_starts_from_the_scenarios_values(name, tmp_path, cache):
    """`mocosim export --format fmu --unit U` with backend native-fmi3: loaded by fmpy with no value
    given, every parameter (every element of every vector) reads as the scenario sets it, and
    fmpy's simulate_fmu of the export equals that of the cached FMU given the scenario's values."""
    scen = SCENARIOS / f"{name}.yaml"
    sets = ["backend=native-fmi3"]
    system = Scenario.load(scen, sets).to_system(cache)
    vectors = 0
    for u in system.units:
        r = CliRunner().invoke(main, ["export", str(scen), "--format", "fmu", "--unit", u.name, "-o", str(tmp_path),
                                      "--set", sets[0]], env={"MOCOSIM_CACHE": str(cache)})
        assert r.exit_code == 0, r.output
        exported = r.output.strip().splitlines()[-1]
        desc = read_description(exported)
        assert desc.fmi_version.startswith("3")
        values = start_values(u, read_description(u.fmu))
        s = _slave(exported, desc, "bare")
        s.enterInitializationMode()
        for pname, want in values.items():
            var = desc.variables[pname]
            got = (s.getFloat64([var.vr], nValues=var.size)[var.index] if var.type == "Float64"
                   else s.getInt32([var.vr], nValues=var.size)[var.index])
            assert got == want, (u.name, pname, got, want)
            vectors += var.size > 1
        s.exitInitializationMode()
        s.terminate()
        s.freeInstance()
        outs = [v for v in fmpy.read_model_description(exported).modelVariables if v.causality == "output"][:3]
        kw = dict(stop_time=0.02, step_size=1e-3, output_interval=1e-3, output=[v.name for v in outs], fmi_type="CoSimulation")
        mine = fmpy.simulate_fmu(exported, **kw)
        theirs = fmpy.simulate_fmu(u.fmu, start_values=_fmpy_starts(read_description(u.fmu), values), **kw)
        for v in outs:
            np.testing.assert_array_equal(mine[v.name], theirs[v.name])
    assert vectors > 20  # q0, Kp, Kd, q_goal, ... element by element


def _fmpy_starts(desc, values):
    """fmpy's start_values of an FMI 3 unit: an array by its name, as a list."""
    out = {}
    for name, v in values.items():
        var = desc.variables[name]
        base = name.split("[")[0] if var.size > 1 or "[" in name else name
        if base != name:
            out.setdefault(base, [None] * var.size)[var.index] = v
        else:
            out[name] = v
    return out


def test_the_ssp_of_fmi3_units_names_their_own_variables_and_resolves(tmp_path, cache):
    """The SSP of FMI 3 units: every connector, connection end and parameter names a variable of its
    FMU (an FMI 3 array whole: `q`, not `q[1]`), checked against each embedded FMU's
    modelDescription; Ecos builds the system from it (it stops on a name it cannot resolve); the
    arrays' values travel as the embedded FMUs' start values (SSP 1.0 has no array value)."""
    import xml.etree.ElementTree as ET

    scen = SCENARIOS / "panda_computed_torque.yaml"
    ssp = _export(scen, "ssp", tmp_path, ["backend=native-fmi3", "duration=0.01"], cache)
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        names = {}
        for comp in root.iter(f"{{{ns['ssd']}}}Component"):
            inner = tmp_path / f"{comp.get('name')}.fmu"
            inner.write_bytes(z.read(comp.get("source")))
            md = fmpy.read_model_description(str(inner))
            assert md.fmiVersion.startswith("3")
            names[comp.get("name")] = {v.name for v in md.modelVariables}
            connectors = [c.get("name") for c in comp.iter(f"{{{ns['ssd']}}}Connector")]
            params = [p.get("name") for p in comp.iter(f"{{{ns['ssv']}}}Parameter")]
            assert connectors and set(connectors) <= names[comp.get("name")], set(connectors) - names[comp.get("name")]
            assert set(params) <= names[comp.get("name")]
            assert "q0" in connectors or comp.get("name") != "plant"
            q0 = next((v.start for v in md.modelVariables if v.name == "q0"), None)
            if comp.get("name") == "plant":  # the scenario's q0 in the embedded FMU
                assert [float(x) for x in q0.split()] == list(Scenario.load(scen, []).resolved["plant"]["q0"])
    conns = list(root.iter(f"{{{ns['ssd']}}}Connection"))
    assert len(conns) == 6  # q, dq, q_d, dq_d, ddq_d, tau: whole arrays
    for c in conns:
        assert c.get("startConnector") in names[c.get("startElement")]
        assert c.get("endConnector") in names[c.get("endElement")]
    p = subprocess.run([sys.executable, "-c", "import ctypes, sys, pathlib; ctypes.CDLL(str(pathlib.Path(sys.prefix) / "
                        "'lib' / 'libtbb.so.12'), mode=ctypes.RTLD_GLOBAL); from ecospy import EcosSimulation; "
                        f"s = EcosSimulation(ssp_path={ssp!r}, step_size=0.001); s.init(parameter_set='values'); "
                        "print('built'); import os; os._exit(0)"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "built" in p.stdout, p.stderr[-1500:]


@pytest.mark.parametrize("backend", ["native", "native-fmi3", "python"])
def test_a_start_value_set_after_a_read_in_initialization_mode_is_the_one_the_unit_starts_from(backend, cache):
    """A master may read in Initialization Mode and then set again (libcosim iterates so): the plant's
    outputs there follow q0 as last set, and it starts from that q0."""
    sc = Scenario.load(SCENARIOS / "panda_computed_torque.yaml", [f"backend={backend}"])
    u = sc.to_system(cache).units[0]
    desc = read_description(u.fmu)
    s = _slave(u.fmu, desc, "twice")
    _set(s, desc, start_values(u, desc))
    s.enterInitializationMode()
    first = _get(s, desc, ["q[1]", "q[2]"])
    moved = {f"q0[{i + 1}]": x + 0.25 for i, x in enumerate(sc.resolved["plant"]["q0"])}
    _set(s, desc, moved)
    np.testing.assert_array_equal(_get(s, desc, ["q[1]", "q[2]"]), first + 0.25)
    s.exitInitializationMode()
    np.testing.assert_array_equal(_get(s, desc, ["q[1]", "q[2]"]), first + 0.25)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("backend", ["python", "native", "native-fmi3"])
def test_our_fmus_declare_units_descriptions_and_types_from_the_block_declarations(backend, cache):
    """What a tool user reads in FMPy's columns: every variable described, every Real (Float64)
    variable with a unit its declared type and unit (the declaration's), each unit defined by its SI
    base units; outputs calculated (no start of their own) and listed as initial unknowns; the
    modelDescription valid against the FMI schema (fmpy validate)."""
    system = Scenario.load(SCENARIOS / "panda_computed_torque.yaml", [f"backend={backend}"]).to_system(cache)
    for u in system.units:
        from fmpy.validation import validate_fmu
        assert list(validate_fmu(str(u.fmu))) == [], u.name
        md = fmpy.read_model_description(str(u.fmu))
        defs = {d.name: d for d in md.unitDefinitions}
        types = {t.name: t for t in md.typeDefinitions}
        variables = [v for v in md.modelVariables if v.causality != "independent"]
        assert all(v.description for v in variables), [v.name for v in variables if not v.description]
        for v in variables:
            if v.causality == "output":
                assert v.initial == "calculated" and v.start is None, v.name
        if u.name == "plant":
            q = next(v for v in md.modelVariables if v.name in ("q", "q[1]"))
            tau = next(v for v in md.modelVariables if v.name in ("tau", "tau[1]"))
            assert (q.declaredType.name, q.declaredType.unit, q.unit or q.declaredType.unit) == ("Angle", "rad", "rad")
            assert tau.declaredType.name == "Torque" and types["Torque"].quantity == "Torque"
            nm = defs["N m"].baseUnit
            assert (nm.kg, nm.m, nm.s, nm.rad) == (1, 2, -2, 0)
            assert (defs["rad/s"].baseUnit.rad, defs["rad/s"].baseUnit.s) == (1, -1)
        assert {x.variable.name for x in md.initialUnknowns} >= {v.name for v in variables if v.causality == "output"}


def test_a_units_si_base_units_and_its_fmi_elements():
    """fmus/units.py by hand: a unit string as SI exponents (derived N, J, V expanded; a quotient
    with parentheses; powers), none for no unit, "1", a mixed task vector or "SI"; each defined
    unit an FMI <Unit> with its BaseUnit, each declared type a quantity where one is known."""
    from mocosim.fmus.units import base_units, declared_type, type_definitions, unit_definitions

    assert base_units("rad/s^2") == {"rad": 1, "s": -2}
    assert base_units("N m/(rad s)") == {"kg": 1, "m": 2, "s": -3, "rad": -1}
    assert base_units("N m s/rad^2") == {"kg": 1, "m": 2, "s": -1, "rad": -2}
    assert base_units("J") == {"kg": 1, "m": 2, "s": -2} and base_units("1/s^3") == {"s": -3}
    assert base_units("N m/A") == {"kg": 1, "m": 2, "s": -2, "A": -1} and base_units("A/V") == {
        "A": 2, "kg": -1, "m": -2, "s": 3}
    assert base_units("rad s") == {"rad": 1, "s": 1} and base_units("kg") == {"kg": 1}
    for none in ("", "1", "m, rad", "SI", "furlong", "m^x"):
        assert base_units(none) is None, none
    assert unit_definitions(["rad/s", "1", "N m", "rad/s"]) == (
        '  <UnitDefinitions>\n    <Unit name="N m"><BaseUnit kg="1" m="2" s="-2"/></Unit>\n'
        '    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>\n  </UnitDefinitions>\n')
    assert unit_definitions(["", "1"]) == "" and type_definitions(["m, rad"], 2) == ""
    assert (declared_type("N m"), declared_type("N m/A"), declared_type("1/s^3"), declared_type("1")) == (
        "Torque", "TorqueConstant", "mocosim.1/s^3", None)
    assert type_definitions(["rad", "1/s^3"], 3) == (
        '  <TypeDefinitions>\n    <Float64Type name="mocosim.1/s^3" unit="1/s^3"/>\n'
        '    <Float64Type name="Angle" quantity="Angle" unit="rad"/>\n  </TypeDefinitions>\n')
    assert type_definitions(["rad"], 2) == ('  <TypeDefinitions>\n    <SimpleType name="Angle"><Real quantity="Angle" '
                                            'unit="rad"/></SimpleType>\n  </TypeDefinitions>\n')
