"""What Scenario.expand() makes of a scenario, key by key, without building anything: a generic
scenario's built-in units as BlockSources of the named Block and robot, its connections with
their latency and initial value, what it records, its coupling, the backend each section asks
for (the top-level key unless the section sets its own), the robot's named configurations;
and where to_system's errors point (the scenario file, or MOCOSIM_CACHE)."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from mocosim.controllers.registry import KINDS
from mocosim.controllers.robots import robot_spec
from mocosim.pipeline.cosim.system import BlockSource
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import load_document

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _generic(tmp_path, **changes):
    doc = load_document(SCEN / "generic_panda_pd.yaml")
    doc.update(changes)
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(doc))
    return Scenario.load(f), doc


def test_a_generic_scenarios_units_connections_record_and_coupling(tmp_path):
    doc = load_document(SCEN / "generic_panda_pd.yaml")
    doc["connections"][0]["initial"] = "first"
    doc["connections"][1]["initial"] = 0.25
    sc, _ = _generic(tmp_path, connections=doc["connections"], coupling="jacobi")
    system = sc.expand()
    plant, ctrl = system.units
    assert (plant.name, ctrl.name) == ("plant", "ctrl") and plant.role == ctrl.role == ""
    for u, kind, name in ((plant, "plant", "rigid"), (ctrl, "law", "pd_gravity")):
        assert isinstance(u.fmu, BlockSource) and u.fmu.cls is KINDS[kind][name]
        assert u.fmu.spec["name"] == robot_spec("panda")["name"]
        np.testing.assert_array_equal(u.fmu.spec["q_home"], robot_spec("panda")["q_home"])
    assert plant.values == {"friction": 0, "q0": [0, -0.5, 0, -2.0, 0, 1.6, 0.8]} and ctrl.period_ns == 2_000_000
    assert [(c.src, c.dst, c.latency_ns, c.initial) for c in system.connections] == [
        ("plant.q", "ctrl.q", 500_000, "first"), ("plant.dq", "ctrl.dq", 500_000, 0.25),
        ("ctrl.tau", "plant.tau", 0, "start")]
    assert system.record == ("ctrl.V",) and system.coupling == "jacobi"
    assert (system.period_ns, system.duration_ns) == (1_000_000, 1_000_000_000)
    assert _generic(tmp_path)[0].expand().coupling == "gauss-seidel"  # the default


def test_an_unknown_block_names_the_file_and_the_key(tmp_path):
    doc = load_document(SCEN / "generic_panda_pd.yaml")
    doc["units"][1]["fmu"]["name"] = "pd_gravty"
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        Scenario.load(f).expand()
    assert (err.value.file, err.value.key) == (str(f), "units[1].fmu.name") and "pd_gravity" in err.value.detail


@pytest.mark.parametrize("top, section, expected", [
    (None, None, "auto"), ("python", None, "python"), ("python", "native", "native"), (None, "python", "python"),
    ("native", "auto", "auto")])
def test_each_unit_takes_the_top_level_backend_unless_its_section_sets_one(top, section, expected):
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    if top:
        doc["backend"] = top
    if section:
        doc["controller"]["backend"] = section
    units = {u.name: u for u in Scenario(doc, "s.yaml").expand().units}
    assert units["controller"].fmu.backend == expected
    assert units["plant"].fmu.backend == (top or "auto") and units["trajectory"].fmu.backend == (top or "auto")


def test_a_robots_named_configurations_include_home(tmp_path):
    """`q_start: home` is the robot's q_home where its spec lists no `home` configuration (the
    planar arm names only `zero`); an unknown name says which ones there are."""
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    sc = Scenario(doc, "s.yaml")
    assert "home" not in robot_spec("planar2")["configurations"]
    np.testing.assert_array_equal(sc.named_configuration("home", "k"), robot_spec("planar2")["q_home"])
    np.testing.assert_array_equal(sc.named_configuration("zero", "k"), robot_spec("planar2")["configurations"]["zero"])
    with pytest.raises(UserError) as err:
        sc.named_configuration("hom", "trajectory.q_start")
    assert err.value.key == "trajectory.q_start" and err.value.file == "s.yaml"
    assert err.value.detail.startswith("unknown configuration 'hom' (did you mean 'home'?")


def test_to_system_names_the_scenario_file(cache):
    """A unit that cannot be built as asked names the scenario file and the key (the cache folder
    is checked before, by default_cache_dir, naming MOCOSIM_CACHE: tests/test_user_errors.py)."""
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc["controller"]["backend"] = "native"
    import mocosim.fmus.native as native

    sc = Scenario(doc, "s.yaml")
    saved = native.NATIVE_BLOCKS
    try:
        native.NATIVE_BLOCKS = {k: tuple(n for n in v if n != "computed_torque") for k, v in saved.items()}
        with pytest.raises(UserError) as err:
            sc.to_system(cache)
    finally:
        native.NATIVE_BLOCKS = saved
    assert err.value.file == "s.yaml" and err.value.key == "controller.backend"


def test_an_unparsable_override_names_its_key_cut_at_80_characters():
    from mocosim.pipeline.scenario.load import _split_override

    key = "k" * 100
    with pytest.raises(UserError) as err:
        _split_override(f"{key}=[1, 2")
    assert err.value.detail == f"cannot parse the value of {'k' * 80!r}" and err.value.key == "--set"


@pytest.mark.parametrize("section, key", [
    ("plant", "backend"), ("plant", "model"), ("plant", "period"),
    ("trajectory", "kind"), ("trajectory", "backend"), ("trajectory", "period"),
    ("controller", "law"), ("controller", "backend"), ("controller", "model"), ("controller", "period"),
    ("controller", "velocity"), ("controller", "velocity_filter")])
def test_a_misspelt_key_of_a_section_is_named_with_the_key_meant(section, key):
    """A section's own keys (not the Block's parameters) are among the suggestions for a typo."""
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    typo = key[:-1] + "x" + key[-1]  # one letter more, before the last
    doc[section][typo] = 1
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml")
    assert (err.value.file, err.value.key) == ("s.yaml", f"{section}.{typo}")
    assert f"did you mean '{key}'" in err.value.detail, err.value.detail


def test_the_start_and_the_goal_default_to_the_plants_q0_and_q0_to_home():
    """Without plant.q0 the arm starts at the robot's q_home; a trajectory's q_start, q_goal or
    q_offset left out is the plant's q0 (a reference that holds the start)."""
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc["plant"].pop("q0")
    doc["trajectory"] = {"kind": "quintic", "q_goal": [0.5, 0.2], "T": 1.0}
    sc = Scenario(doc, "s.yaml")
    home = np.asarray(robot_spec("planar2")["q_home"], float)
    np.testing.assert_array_equal(sc.resolved["plant"]["q0"], home)
    np.testing.assert_array_equal(sc.resolved["trajectory"]["q_start"], home)
    np.testing.assert_array_equal(sc.resolved["trajectory"]["q_goal"], [0.5, 0.2])
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc["trajectory"] = {"kind": "sines", "amplitude": [[0.1, 0.1], [0, 0], [0, 0]]}
    sc = Scenario(doc, "s.yaml")
    np.testing.assert_array_equal(sc.resolved["trajectory"]["q_offset"], doc["plant"]["q0"])
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc["trajectory"] = {"kind": "constant"}
    np.testing.assert_array_equal(Scenario(doc, "s.yaml").resolved["trajectory"]["q_goal"], doc["plant"]["q0"])


@pytest.mark.parametrize("section, key, value, words", [
    ("trajectory", "kind", "quintc", "unknown trajectory 'quintc' (did you mean 'quintic'"),
    ("controller", "law", "computed_torqe", "unknown law 'computed_torqe' (did you mean 'computed_torque'")])
def test_an_unknown_trajectory_or_law_is_named_with_what_was_meant(section, key, value, words):
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc[section][key] = value
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml")
    assert (err.value.file, err.value.key) == ("s.yaml", f"{section}.{key}") and err.value.detail.startswith(words)


def test_omega_or_the_gains_a_tuning_law_takes_not_both():
    """pd_gravity and pid: omega > 0 sets Kp, Kd (, Ki) by [14.10], so a gain given with it is
    refused naming controller.omega; omega 0 leaves the gains; computed torque's omega is its
    bandwidth and takes no Kp."""
    doc = load_document(SCEN / "panda_pd_gravity.yaml")
    doc["controller"].update({"omega": 5.0, "Kd": 3.0})
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml")
    assert err.value.key == "controller.omega"
    given = "/".join(sorted({"Kp", "Kd"} & set(doc["controller"])))  # (the shipped scenario gives Kp too)
    assert err.value.detail == f"omega sets Kd, Kp for law 'pd_gravity': give omega or {given}, not both"
    doc["controller"]["omega"] = 0.0
    assert Scenario(doc, "s.yaml").resolved["controller"]["Kd"].tolist() == [3.0] * 7
    doc = load_document(SCEN / "puma560_pid.yaml")
    doc["controller"].update({"omega": 5.0, "Ki": 1.0, "Kp": 2.0})
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml")
    given = "/".join(sorted({"Kp", "Kd", "Ki"} & set(doc["controller"])))
    assert "Ki" in given and err.value.detail == f"omega sets Kd, Ki, Kp for law 'pid': give omega or {given}, not both"
    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    assert Scenario(doc, "s.yaml").resolved["controller"]["omega"].tolist() == [20.0, 20.0]


def test_the_high_level_wiring_written_out():
    """The whole system of a high-level scenario against the wiring written here: the measured q
    to the law and to the differentiator with the sensor latency, the differentiator's dq to the
    law at once (it runs with the controller's period and backend, T_f in seconds), the reference
    to the law at once, the torque back with the actuator latency; what is recorded (the scenario's
    extras once), the coupling."""
    from mocosim.controllers.registry import FILTERS

    doc = load_document(SCEN / "planar2_computed_torque.yaml")
    doc["controller"].update({"velocity": "differentiated", "velocity_filter": "5ms", "period": "2ms",
                              "backend": "python"})
    doc.update({"latency": {"sensor": "1ms", "actuator": "2ms", "initial": "first"}, "coupling": "jacobi",
                "record": ["plant.E", "controller.V"]})
    system = Scenario(doc, "s.yaml").expand()
    assert [u.name for u in system.units] == ["plant", "trajectory", "controller", "differentiator"]
    d = system.units[3]
    assert (d.role, d.period_ns, d.values) == ("filter", 2_000_000, {"T_f": 0.005})
    assert d.fmu.cls is FILTERS["differentiator"] and d.fmu.backend == "python"
    assert d.fmu.params["T_f"] == pytest.approx(0.005, abs=1e-18) and d.fmu.spec["name"] == "planar2"
    assert [(c.src, c.dst, c.latency_ns, c.initial) for c in system.connections] == [
        ("plant.q", "controller.q", 1_000_000, "first"), ("plant.q", "differentiator.q", 1_000_000, "first"),
        ("differentiator.dq", "controller.dq", 0, "start"), ("trajectory.ddq_d", "controller.ddq_d", 0, "start"),
        ("trajectory.dq_d", "controller.dq_d", 0, "start"), ("trajectory.q_d", "controller.q_d", 0, "start"),
        ("controller.tau", "plant.tau", 2_000_000, "first")]
    assert system.record == ("plant.q", "plant.dq", "plant.tau_applied", "controller.e", "controller.de",
                             "controller.V", "controller.w", "plant.E")
    assert system.coupling == "jacobi"


def test_a_task_reference_is_recorded_and_a_missing_one_is_named():
    doc = load_document(SCEN / "panda_task_computed_torque.yaml")
    system = Scenario(doc, "s.yaml").expand()
    assert system.record[:4] == ("plant.q", "plant.dq", "plant.tau_applied", "trajectory.X_d")
    assert ("trajectory.X_d", "controller.X_d", 0, "start") in [(c.src, c.dst, c.latency_ns, c.initial)
                                                               for c in system.connections]
    doc["trajectory"] = {"kind": "constant"}
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml").expand()
    assert (err.value.file, err.value.key) == ("s.yaml", "trajectory.kind")
    assert err.value.detail == ("law 'task_computed_torque' needs ['X_d', 'dX_d', 'ddX_d'] but trajectory 'constant' "
                                "gives ['ddq_d', 'dq_d', 'q_d']")


def test_a_dotted_key_has_at_most_16_parts_and_1000_characters():
    from mocosim.pipeline.scenario.load import MAX_KEY_PARTS, set_dotted

    assert MAX_KEY_PARTS == 16
    doc = {}
    set_dotted(doc, ".".join(["a"] * 16), 1)  # the edge itself is fine
    set_dotted(doc, "b" * 1000, 2)
    assert doc["b" * 1000] == 2
    for key, parts, chars in ((".".join(["a"] * 17), 17, 33), ("c" * 1001, 1, 1001)):
        with pytest.raises(UserError) as err:
            set_dotted({}, key, 1)
        assert err.value.detail == (f"a key of at most 16 parts and 1000 characters is expected, got {parts} parts, "
                                    f"{chars} characters")
        assert err.value.key == key[:200]
