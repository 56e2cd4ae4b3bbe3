"""A controller FMU from elsewhere, judged: computed torque for the two-link arm written in C (FMI 2.0
and FMI 3.0: tests/cfmu/ct_planar2*.c, built here with gcc) and in Python with pythonfmu (no mocosim
import: tests/foreign/ct_planar2_py.py), run with mocosim's plant and reference in the generic form,
its declared claims ([14.25]/[14.26]) judged from the log with the plant's true model. The right
controller holds them; a subtly wrong one (a Coriolis sign, a damping gain halved) fails them."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from mocosim.controllers.model import RobotModel
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import validate as V
from test_interop import build_c_fmu

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    import fmpy

    headers = (Path(fmpy.__file__).parent / "c-code", HERE / "cfmu")
    out = {"fmi2": build_c_fmu(tmp_path_factory, "ct_planar2.c", "modelDescriptionCT.xml", "ct_planar2", "linux64",
                               *headers),
           "fmi3": build_c_fmu(tmp_path_factory, "ct_planar2_3.c", "modelDescriptionCT3.xml", "ct_planar2_3",
                               "x86_64-linux", *headers)}
    from pythonfmu.builder import FmuBuilder

    build = tmp_path_factory.mktemp("pythonfmu")
    script = build / "ct_planar2_py.py"
    shutil.copy(HERE / "foreign" / "ct_planar2_py.py", script)
    out["pythonfmu"] = Path(FmuBuilder.build_FMU(script, dest=build / "out"))
    return out


def _torques(fmu: Path, states, variant=0):
    """The FMU's tau at each (q, dq, q_d, dq_d, ddq_d), through fmpy (its own instantiation)."""
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(fmu))
    unzipped = fmpy.extract(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    three = md.fmiVersion.startswith("3")
    cls = FMU3Slave if three else FMU2Slave
    token = md.instantiationToken if three else md.guid
    s = cls(guid=token, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ct")
    s.instantiate()
    if three:
        s.setInt32([vr["variant"]], [variant])
        s.enterInitializationMode()
        s.exitInitializationMode()
    else:
        s.setInteger([vr["variant"]], [variant])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
    out = []
    names = ("q", "dq", "q_d", "dq_d", "ddq_d")
    for x in states:
        if three:
            s.setFloat64([vr[n] for n in names], np.concatenate(x).tolist())
            out.append(s.getFloat64([vr["tau"]], 2))
        else:
            s.setReal([vr[f"{n}[{j}]"] for n in names for j in (1, 2)], np.concatenate(x).tolist())
            out.append(s.getReal([vr["tau[1]"], vr["tau[2]"]]))
    s.terminate()
    s.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return np.array(out)


@pytest.mark.parametrize("kind", ["fmi2", "fmi3", "pythonfmu"])
def test_the_foreign_controllers_are_computed_torque_on_the_true_model(fmus, kind):
    """At random states their torque is A(q) w + C q' of mocosim's planar2 model to 1e-12 (independent
    implementations of the same closed form), and the wrong variants differ from it."""
    m = RobotModel.load("planar2")
    rng = np.random.default_rng(3)
    states = [tuple(rng.normal(size=2) for _ in range(5)) for _ in range(5)]
    Kp, Kd = 400.0, 40.0
    exact = np.array([m.inverse_dynamics(q, dq, ddqd + Kd * (dqd - dq) + Kp * (qd - q)) for q, dq, qd, dqd, ddqd in states])
    assert np.abs(_torques(fmus[kind], states) - exact).max() < 1e-9
    assert np.abs(_torques(fmus[kind], states, variant=1) - exact).max() > 1e-3


def _scenario(fmu: Path, variant: int, tmp_path: Path) -> Path:
    doc = {"name": f"foreign_ct_{variant}", "period": "1ms", "duration": 2.0, "robot": "planar2",
           "units": [{"name": "plant", "fmu": {"kind": "plant", "name": "rigid", "robot": "planar2"},
                      "values": {"q0": [0.35, 0.45]}},
                     {"name": "traj", "fmu": {"kind": "trajectory", "name": "sines", "robot": "planar2"},
                      "values": {"amplitude": [0.3, 0.4, 0, 0, 0, 0], "omega": 3.0, "q_offset": [0.3, 0.5]}},
                     {"name": "ctrl", "fmu": str(fmu), "values": {"omega": 20.0, "xi": 1.0, "variant": variant}}],
           "connections": [{"from": "plant.q", "to": "ctrl.q"}, {"from": "plant.dq", "to": "ctrl.dq"},
                           {"from": "traj.q_d", "to": "ctrl.q_d"}, {"from": "traj.dq_d", "to": "ctrl.dq_d"},
                           {"from": "traj.ddq_d", "to": "ctrl.ddq_d"}, {"from": "ctrl.tau", "to": "plant.tau"}],
           "claims": {"ctrl": {"template": "computed_torque", "omega": 20, "xi": 1}}}
    path = tmp_path / f"ct_{variant}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("kind", ["fmi2", "fmi3", "pythonfmu"])
def test_the_right_controller_holds_its_declared_claims_and_a_wrong_one_fails_them(fmus, kind, tmp_path, cache):
    variants = (0, 1) if kind == "pythonfmu" else (0, 1, 2)
    for variant in variants:
        log, res = run_scenario(Scenario.load(_scenario(fmus[kind], variant, tmp_path)), tmp_path, cache_dir=cache)
        assert res.completed, res.reason
        report = V.validate_log(log)
        r = {x.check: x for x in report.results}
        assert list(r) == ["error_dynamics", "exponential_rate", "converges", "bounded"]
        if variant == 0:
            assert report.passed, [(x.check, x.detail) for x in report.results]
            assert r["error_dynamics"].values["max_deviation"] < 1e-9  # the ideal sampled loop itself
        else:
            assert r["error_dynamics"].passed is False, (kind, variant, r["error_dynamics"].detail)
            assert r["error_dynamics"].values["max_deviation"] > 2 * r["error_dynamics"].values["hold_effect"]
