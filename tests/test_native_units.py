"""Every native unit (the plant, laws, trajectories, the differentiator) against its Python
Block, one call at a time: hypothesis draws the parameters (switches among their declared
choices; saturations, integral gains, limits, encoder steps and noise on and off), the inputs,
the start time and the step sizes; every output after every step must
equal the Block's (outputs after the steps carry the state updates: integrals, filtered errors,
parameter estimates) to 1e-12 relative to its size.

The units are those fmus/declared.py lists (NATIVE_UNITS, the one list; the C++ identity is generated
from it): a new native unit is in this test without anyone adding it."""
import ctypes
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mocosim.controllers.block import MODEL_PARAMS, resolve_shape
from mocosim.controllers.registry import KINDS
from mocosim.controllers.robots import robot_spec
from mocosim.fmus.native import NATIVE_BLOCKS, _block_variables, build_native_block_fmu, build_native_plant_fmu

UNITS = [("plant", "rigid")] + [(kind, name) for kind, names in NATIVE_BLOCKS.items() for name in names]
# planar2 as it is; puma560 (rotor inertia, friction, 6 joints: a square Jacobian) believed with a
# payload and a parameter error; panda (7 joints: redundant in task space)
BELIEFS = {"planar2": {}, "puma560": {"payload_mass": 1.5, "param_error": 0.1}, "panda": {}}
MODEL_KEYS = {p.name for p in MODEL_PARAMS}


@pytest.fixture(scope="module")
def native_ok(cache):
    from mocosim.fmus.native import NativeUnavailable, build_all

    try:
        return build_all(cache)
    except NativeUnavailable as exc:
        pytest.skip(f"native units unavailable here: {exc}")


def test_the_library_reports_the_units_fmus_native_reads(native_ok):
    """The compiled library's own list (mocosim_native_units, from the generated header) is NATIVE_UNITS,
    and every name in it is a Block of the registry."""
    import sysconfig

    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "lib"
    ctypes.CDLL(str(prefix / "libpinocchio_default.so"), mode=ctypes.RTLD_GLOBAL)
    lib = ctypes.CDLL(str(next(p for p in native_ok if "blocks" in p.name)))
    lib.mocosim_native_units.restype = ctypes.c_char_p
    reported = set(lib.mocosim_native_units().decode().split(","))
    assert reported == {n for names in NATIVE_BLOCKS.values() for n in names}
    assert all(any(name in KINDS[k] for k in ("law", "trajectory", "filter")) for name in reported)
    assert {"adaptive_slotine_li", "adaptive_desired_compensation", "pid", "sines"} <= reported


class Unit:
    """A native FMU instance through fmpy, its variables by name."""

    def __init__(self, md, unzipped: str, variables):
        from fmpy.fmi2 import FMU2Slave

        self.vr = {v[0]: k for k, v in enumerate(variables)}
        self.integer = {v[0] for v in variables if v[1] == "Integer"}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="unit")

    def start(self, t0, values: dict):
        s = self.slave
        s.instantiate()
        s.setupExperiment(startTime=t0)
        s.enterInitializationMode()
        self.set(values)
        s.exitInitializationMode()

    def set(self, values: dict):
        for name, v in values.items():
            if name in self.integer:
                self.slave.setInteger([self.vr[name]], [int(v)])
            else:
                self.slave.setReal([self.vr[name]], [float(v)])

    def get(self, names):
        return np.array(self.slave.getReal([self.vr[n] for n in names]))

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def _elements(decls, values: dict, n: int, n_chi: int) -> dict:
    """name[i] -> value of every element (the FMU's variable names)."""
    from mocosim.fmus.names import element_names

    out = {}
    for d in decls:
        names = element_names(d.name, resolve_shape(d.size, n, n_chi))
        out.update(zip(names, np.asarray(values[d.name], float).reshape(-1)))
    return out


def _draw_params(data, cls, n: int, belief: dict, spec: dict) -> dict:
    """Every parameter: switches among their choices, a zero default sometimes kept and sometimes
    drawn (Ki, tau_max, e_int_max: features off and on), the others scaled by 1/4 .. 4. The task
    line is drawn where its inverse kinematics converges (the property compared): from near the
    robot's home pose, a move of at most 0.1 m per axis."""
    p = cls.resolve_params(n, belief)
    if cls.name == "task_quintic":
        home = np.asarray(spec.get("q_home") or np.zeros(n), float)
        p["q_start"] = home + np.array([data.draw(st.floats(-0.2, 0.2)) for _ in range(n)])
        p["dp"] = np.array([data.draw(st.floats(-0.1, 0.1)) for _ in range(3)])
        p["T"] = np.array(data.draw(st.floats(0.5, 2.0)))
        p["t_start"] = np.array(data.draw(st.sampled_from([0.0, 0.3])))
        return p
    for prm in cls.params:
        if prm.name in MODEL_KEYS or (prm.integer and prm.choices is None):
            continue
        if prm.integer:
            p[prm.name] = np.full(p[prm.name].shape, float(data.draw(st.sampled_from(prm.choices), label=prm.name)))
            continue
        flat = [x * data.draw(st.floats(0.25, 4.0)) if x != 0 else
                data.draw(st.one_of(st.just(0.0), st.floats(0.05, 30.0))) for x in p[prm.name].reshape(-1)]
        p[prm.name] = np.array(flat).reshape(p[prm.name].shape)
    return p


def _inverse_condition(blk, u) -> float:
    """1 for a unit that inverts nothing; for the resolved-acceleration law and the task-space
    trajectory's inverse kinematics, cond(G) / 10 with G the Gram matrix its generalized inverse
    solves (J^T J + lambda^2 I or J J^T + lambda^2 I, the smaller): two correct LU solves (LAPACK's,
    Eigen's) of a system of condition kappa agree to a small multiple of n eps kappa, so near a
    singular pose (kappa up to 1e9 with lambda = 1e-4) the outputs agree to that, and to 1e-12
    elsewhere."""
    if blk.name not in ("task_computed_torque", "task_quintic"):
        return 1.0
    J = blk.model.jacobian(u["q"] if "q" in u else blk.p["q_start"])
    G = J.T @ J if J.shape[1] < 6 else J @ J.T
    return float(np.linalg.cond(G + float(blk.p["damping"]) ** 2 * np.eye(len(G)))) / 10


@pytest.mark.parametrize("robot", sorted(BELIEFS))
@pytest.mark.parametrize("kind, name", UNITS)
def test_native_unit_equals_its_python_block(native_ok, cache, tmp_path, kind, name, robot):
    cls = KINDS[kind][name]
    spec = robot_spec(robot)
    if name == "task_quintic" and robot == "planar2":
        pytest.skip("a planar arm cannot hold the tool's orientation along a line: no inverse kinematics to compare")
    belief = BELIEFS[robot] if kind in ("law", "plant") else {}  # what a law believes, what a plant is
    n = cls.create(spec).n
    build = build_native_plant_fmu if kind == "plant" else build_native_block_fmu
    fmu = build(cls, spec, cls.resolve_params(n, belief), cache)
    from fmpy import extract, read_model_description

    md, unzipped = read_model_description(str(fmu)), extract(str(fmu), str(tmp_path / "x"))  # once: it stays loaded
    variables, _ = _block_variables(cls, n)
    n_chi = cls.n_chi(n)
    outputs = [name for name, _, causality, _, _ in variables if causality == "output"]

    @settings(max_examples=25, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(data=st.data())
    def check(data):
        p = _draw_params(data, cls, n, belief, spec)
        blk = cls.create(spec, p)
        t = data.draw(st.sampled_from([0.0, 0.37, 2.5]), label="t0")
        unit = Unit(md, unzipped, variables)
        unit.start(t, _elements(cls.params, p, n, n_chi))
        x = blk.initial_state()
        try:
            for _ in range(data.draw(st.integers(1, 4), label="steps")):
                u = {}
                for port in cls.inputs:
                    k = int(np.prod(resolve_shape(port.size, n, n_chi)))
                    u[port.name] = np.array(data.draw(st.lists(st.one_of(st.just(0.0), st.floats(-2.0, 2.0)),
                                                               min_size=k, max_size=k), label=port.name))
                unit.set(_elements(cls.inputs, u, n, n_chi))
                want = _elements(cls.outputs, blk.output(t, u, x), n, n_chi)
                got = dict(zip(outputs, unit.get(outputs)))
                rel = 1e-12 * max(1.0, _inverse_condition(blk, u))
                for k in outputs:
                    assert abs(got[k] - want[k]) <= rel * max(1.0, abs(want[k])), (k, got[k], want[k], rel)
                h = data.draw(st.sampled_from([1e-4, 1e-3, 4e-3]), label="h")
                try:
                    x = blk.update(t, u, x, h)
                except np.linalg.LinAlgError:  # Craig's A(q, chi_hat) singular (chi_hat = 0): no law to compare
                    assume(False)
                unit.slave.doStep(t, h)  # fmpy raises on an error status
                t += h
        finally:
            unit.close()

    check()
