"""The native (C++) plant: the same numbers as the Python plant, and a fallback when unbuildable."""
from pathlib import Path

import numpy as np
import pytest

from pipeline.fmi import validate
from pipeline.master import Master
from pipeline.scenario import Scenario
from test_master import Trace

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def native_ok(cache):
    from fmus.native import NativeUnavailable, compile_library

    try:
        compile_library(cache)  # about a minute, once per cache
    except NativeUnavailable as exc:
        pytest.skip(f"native plant unavailable here: {exc}")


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


def test_fallback_to_the_python_plant_with_a_notice(cache, capsys, monkeypatch):
    import fmus.native as native

    def unavailable(*a, **k):
        raise native.NativeUnavailable("no C++ compiler")

    monkeypatch.setattr(native, "compile_library", unavailable)
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml", ["plant.backend=native", "duration=0.05"])
    system = sc.to_system(cache)
    assert "native" not in str(system.units[0].fmu)
    assert capsys.readouterr().err.count("notice: native plant unavailable (no C++ compiler)") == 1
    assert Master(system, cache).run().completed


def test_native_refuses_what_it_does_not_model(native_ok, cache, capsys):
    sc = Scenario.load(SCEN / "puma560_pd_differentiated.yaml", ["plant.backend=native"])  # quantised encoder
    assert "native" not in str(sc.to_system(cache).units[0].fmu)
    assert "encoder_resolution" in capsys.readouterr().err
