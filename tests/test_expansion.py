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
    doc["connections"][0].update(initial="first", latency="0.5ms")
    doc["connections"][1].update(initial=0.25, latency="0.5ms")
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
    # what the scenario records, then what the validator reads of the claims the built-in law makes
    assert system.record == ("ctrl.V", "ctrl.tau", "plant.tau_applied") and system.coupling == "jacobi"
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
    from mocosim.pipeline.scenario.load import split_override

    key = "k" * 100
    with pytest.raises(UserError) as err:
        split_override(f"{key}=[1, 2")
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


PD_G = SCEN / "panda_pd_gravity.yaml"


def _refusal(sets, path=PD_G):
    with pytest.raises(UserError) as info:
        Scenario.load(path, sets).expand()
    return info.value.file, info.value.key, info.value.detail


@pytest.mark.parametrize("duration, detail", [
    ("0", "expected a duration > 0 (at least one period)"),
    ("1ns", "1e-09 s is shorter than the period 0.001 s"),
    ("999999ns", "0.000999999 s is shorter than the period 0.001 s"),
    ("1.0005", "1.0005 s is not a multiple of the period 0.001 s"),
    ("2500us", "0.0025 s is not a multiple of the period 0.001 s"),
])
def test_a_duration_that_is_not_a_whole_number_of_periods_is_named_with_both(duration, detail):
    assert _refusal([f"duration={duration}"]) == (str(PD_G), "duration", detail)


@pytest.mark.parametrize("duration", ["1ms", "2ms", "3"])  # one period, two, 3000
def test_one_period_or_more_whole_ones_is_a_duration(duration):
    system = Scenario.load(PD_G, [f"duration={duration}"]).expand()
    assert system.duration_ns % system.period_ns == 0 and system.duration_ns >= system.period_ns


@pytest.mark.parametrize("key", ["payload_mass", "payload_com", "param_error", "param_error_seed"])
def test_the_belief_is_set_under_model_not_as_a_laws_parameter(key):
    """The law's belief (its payload and parameter error) is the `model:` section's: given as a
    law's own key it is refused as unknown, and the keys suggested are the law's own."""
    file, where, detail = _refusal([f"controller.{key}=1"])
    assert (file, where) == (str(PD_G), f"controller.{key}")
    assert detail.startswith(f"unknown key {key!r} for 'pd_gravity'")


@pytest.mark.parametrize("value, detail", [
    ("true", "expected a number or a list of numbers, got a boolean"),
    (".nan", "expected finite numbers; pd_gravity on this 7-joint robot takes one value per joint"),
    ("{a: 1}", "expected numbers, got {'a': 1}; pd_gravity on this 7-joint robot takes one value per joint"),
])
def test_a_laws_parameter_that_is_not_numbers_is_named(value, detail):
    assert _refusal([f"controller.Kd={value}"]) == (str(PD_G), "controller.Kd", detail)


def test_an_unknown_robot_and_an_unreadable_one_are_the_robot_keys(tmp_path):
    file, key, detail = _refusal(["robot=pandaa"])
    assert (file, key) == (str(PD_G), "robot")
    assert detail == ("unknown robot 'pandaa' (did you mean 'panda' or 'planar2'? valid: panda, planar2, puma560, ur5) "
                      "(or give the path of a .urdf file)")
    missing = tmp_path / "arm.urdf"
    file, key, detail = _refusal([f"robot={missing}"])
    assert (file, key) == (str(PD_G), "robot")
    assert detail == f"cannot read the robot: [Errno 2] No such file or directory: '{missing}'"


def test_omega_even_below_one_rad_per_s_excludes_the_gains():
    """Any omega > 0 sets the PD gains, so giving Kp with it is refused (the file named)."""
    file, key, detail = _refusal(["controller.omega=0.5", "controller.Kp=100"])
    assert (file, key) == (str(PD_G), "controller.omega")
    assert detail == "omega sets Kd, Kp for law 'pd_gravity': give omega or Kd/Kp, not both"  # Kd from the file


@pytest.mark.parametrize("section", ["plant", "trajectory", "controller"])
def test_a_sections_period_must_be_a_whole_number_of_base_periods(section):
    assert _refusal([f"{section}.period=2.5ms"]) == (
        str(PD_G), f"{section}.period", "2.5 ms is not a multiple of the base period 1 ms")
    assert Scenario.load(PD_G, [f"{section}.period=3ms"]).expand()  # a multiple is a period


@pytest.mark.parametrize("key", ["sensor", "actuator"])
def test_a_latency_as_long_as_the_run_is_refused_one_period_shorter_is_not(key):
    assert _refusal(["duration=0.05", f"latency.{key}=50ms"]) == (
        str(PD_G), f"latency.{key}", "a latency of 0.05 s is not shorter than the run (0.05 s): nothing would "
        "arrive (a bare number is in seconds; write e.g. '5ms')")
    Scenario.load(PD_G, ["duration=0.05", f"latency.{key}=49ms"]).expand()


def test_the_trajectory_starts_from_the_plants_q0_unless_told():
    q0 = [0.1, -0.7, 0.1, -2.2, 0.1, 1.5, 0.7]
    sc = Scenario.load(PD_G, [f"plant.q0={q0}", "trajectory.kind=quintic", "trajectory.q_goal=home"])
    np.testing.assert_array_equal(sc.resolved["trajectory"]["q_start"], q0)
    sc = Scenario.load(PD_G, [f"plant.q0={q0}", "trajectory.kind=quintic", "trajectory.q_start=home"])
    np.testing.assert_array_equal(sc.resolved["trajectory"]["q_start"], robot_spec("panda")["q_home"])


@pytest.mark.parametrize("sets, q_src, dq_src", [
    ([], "plant.q", "plant.dq"),                                          # ideal sensors: q and dq themselves
    (["plant.encoder_resolution=0.001"], "plant.q_m", "plant.dq"),
    (["plant.velocity_noise=0.01"], "plant.q", "plant.dq_m"),
    (["plant.encoder_resolution=[0, 0, 0, 0, 0, 0, 0.001]"], "plant.q_m", "plant.dq"),  # one joint is enough
])
def test_the_controller_reads_the_measured_outputs_only_where_a_sensor_is_not_ideal(sets, q_src, dq_src):
    conns = {c.dst: c.src for c in Scenario.load(PD_G, sets).expand().connections}
    assert (conns["controller.q"], conns["controller.dq"]) == (q_src, dq_src)


def test_the_differentiator_takes_the_backend_the_controller_runs_with():
    sc = SCEN / "puma560_pd_differentiated.yaml"
    for sets, backend in (([], "auto"), (["backend=python"], "python"), (["controller.backend=native"], "native")):
        units = {u.name: u for u in Scenario.load(sc, sets).expand().units}
        assert units["differentiator"].fmu.backend == units["controller"].fmu.backend == backend


def test_a_generic_units_unknown_robot_names_the_scenario_file(tmp_path):
    units = load_document(SCEN / "generic_panda_pd.yaml")["units"]
    units[1]["fmu"]["robot"] = "pandaa"
    sc, _ = _generic(tmp_path, units=units)
    with pytest.raises(UserError) as info:
        sc.expand()
    assert (info.value.file, info.value.key) == (str(tmp_path / "g.yaml"), "robot")
    assert "unknown robot 'pandaa'" in info.value.detail


def test_the_overrides_are_kept_as_given_for_the_log():
    sc = Scenario.load(PD_G, ["duration=0.5", "latency.actuator=2ms"])
    assert sc.overrides == {"duration": 0.5, "latency.actuator": "2ms"}
    assert Scenario.load(PD_G, {"duration": 1}).overrides == {"duration": 1}
    assert Scenario.load(PD_G).overrides == {}


def test_an_unknown_named_configuration_suggests_the_one_meant():
    file, key, detail = _refusal(["trajectory.kind=quintic", "trajectory.q_goal=hom"])
    assert (file, key) == (str(PD_G), "trajectory.q_goal")
    assert detail.startswith("unknown configuration 'hom' (did you mean 'home'")
    puma = SCEN / "puma560_pid.yaml"  # the robot's own named configurations, and home
    assert _refusal(["trajectory.kind=quintic", "trajectory.q_goal=qrr"], puma) == (
        str(puma), "trajectory.q_goal", "unknown configuration 'qrr' (did you mean 'qr'? valid: home, qn, qr, qz)")


def test_an_override_through_a_list_index_that_is_not_there_names_the_override(tmp_path):
    g = SCEN / "generic_panda_pd.yaml"
    with pytest.raises(UserError) as info:
        Scenario.load(g, ["units.5.name=x"])
    assert (info.value.file, info.value.key) == (None, "--set units.5.name")
    assert info.value.detail == "cannot set 'units.5.name': '5' is not an index of a list of 2"
    with pytest.raises(UserError) as info:  # a batch's or a suite's override: the file's mistake
        Scenario.load(g, {"units.5.name": "x"})
    assert (info.value.file, info.value.key) == (str(g), "units.5.name")


def test_a_scenario_file_that_is_missing_binary_or_not_a_mapping_is_named(tmp_path):
    from mocosim.pipeline.scenario.load import read_yaml_mapping

    cases = [(tmp_path / "none.yaml", None, "scenario file not found"),
             (tmp_path / "bin.yaml", b"\xff\xfe\x00\x81", "not a text file"),
             (tmp_path / "list.yaml", b"- a\n- b\n", "expected a mapping of keys at the top level")]
    for path, data, detail in cases:
        if data is not None:
            path.write_bytes(data)
        with pytest.raises(UserError) as info:
            read_yaml_mapping(path)
        assert (info.value.file, info.value.key, info.value.detail) == (str(path), None, detail)
    with pytest.raises(UserError) as info:
        read_yaml_mapping(tmp_path / "none.yaml", "batch file")
    assert info.value.detail == "batch file not found"


@pytest.mark.parametrize("text, ns", [("1ms", 1_000_000), ("0.5 s", 500_000_000), ("250us", 250_000), ("250µs", 250_000),
                                      ("10 ns", 10), ("2", 2_000_000_000), (" 3e-3 ", 3_000_000), (2e-3, 2_000_000),
                                      (1, 1_000_000_000), ("4611686018427387904ns", 2 ** 62)])
def test_a_duration_is_read_in_its_unit_a_bare_number_in_seconds(text, ns):
    from mocosim.pipeline.scenario.schema import parse_duration

    assert parse_duration(text) == ns and type(parse_duration(text)) is int


@pytest.mark.parametrize("value, detail", [
    (True, "expected a duration such as '1ms', '0.5 s' or a number of seconds"),
    ("5 minutes", "expected a duration such as '1ms', '0.5 s' or a number of seconds, got '5 minutes'"),
    ([1], "expected a duration such as '1ms', '0.5 s' or a number of seconds, got [1]"),
    (float("inf"), "expected a duration below 146 years"),
    (float("nan"), "expected a duration below 146 years"),
    ("6e18ns", "expected a duration below 146 years"),      # between 2^62 and 2^63 ns
])
def test_a_duration_that_is_not_one_is_refused_with_what_was_expected(value, detail):
    from mocosim.pipeline.scenario.schema import parse_duration

    with pytest.raises(ValueError) as info:
        parse_duration(value)
    assert str(info.value) == detail


def test_a_period_is_positive_down_to_one_nanosecond_and_a_latency_not_negative():
    sc = Scenario.load(PD_G, ["period=1ns", "duration=4ns"])
    assert (sc.typed.period, sc.typed.duration) == (1, 4)
    file, key, detail = _refusal(["period=-1ms"])
    assert (file, key) == (str(PD_G), "period") and detail.startswith("expected a duration > 0, got -0.001 s")
    file, key, detail = _refusal(["latency.sensor=-2ms"])
    assert (file, key) == (str(PD_G), "latency.sensor") and detail.startswith("expected a duration >= 0, got -0.002 s")


def test_a_scenario_keeps_its_own_copy_of_the_document_and_no_overrides_by_default():
    doc = load_document(PD_G)
    doc["trajectory"]["q_goal"] = [0.1] * 7
    sc = Scenario(doc, str(PD_G))
    doc["trajectory"]["q_goal"][0] = 9.0  # the caller's document changes afterwards
    assert sc.doc["trajectory"]["q_goal"][0] == 0.1 and sc.overrides == {}


def test_a_robot_pinocchio_cannot_build_names_the_robot_key(tmp_path):
    bad = tmp_path / "arm.urdf"
    bad.write_text("<robot name='x'><link name='a'>")  # cut short
    file, key, detail = _refusal([f"robot={bad}"])
    assert (file, key) == (str(PD_G), "robot") and detail.startswith(f"cannot build a robot model from '{bad}': ")


def test_a_checks_value_that_is_no_setting_is_named():
    assert _refusal(["checks.converges=5"]) == (str(PD_G), "checks.converges",
                                                "expected true, false or a mapping of the check's settings")


def test_a_generic_scenarios_duration_and_latency_errors_name_its_file(tmp_path):
    sc_file = tmp_path / "g.yaml"
    doc = load_document(SCEN / "generic_panda_pd.yaml")
    sc_file.write_text(yaml.safe_dump(doc))
    assert _refusal(["duration=0.0005"], sc_file) == (str(sc_file), "duration",
                                                      "0.0005 s is shorter than the period 0.001 s")
    assert _refusal(["duration=0.002", "connections.0.latency=2ms"], sc_file) == (
        str(sc_file), "connections[0].latency", "a latency of 0.002 s is not shorter than the run (0.002 s)")
    Scenario.load(sc_file, ["duration=0.002", "connections.0.latency=1ms"])  # shorter: fine


def test_relative_paths_are_read_from_the_scenarios_folder(tmp_path, monkeypatch, capsys):
    """A robot URDF (or an FMU file) a scenario names by a relative path is the one next to the
    scenario, whatever the working folder; a path given from the working folder still works where
    nothing of that name is next to the scenario; nowhere, exit 2 naming the key."""
    from mocosim.controllers.robots import robot_spec

    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "arm.urdf").write_text(robot_spec("planar2")["urdf"])
    doc = yaml.safe_load((SCEN / "planar2_computed_torque.yaml").read_text())
    doc["robot"] = "arm.urdf"
    (folder / "s.yaml").write_text(yaml.safe_dump(doc))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sc = Scenario.load(folder / "s.yaml")
    assert sc.spec["urdf"] == robot_spec("planar2")["urdf"]
    (elsewhere / "other.urdf").write_text(robot_spec("planar2")["urdf"])
    doc["robot"] = "other.urdf"
    (folder / "s.yaml").write_text(yaml.safe_dump(doc))
    assert Scenario.load(folder / "s.yaml").spec["urdf"] == robot_spec("planar2")["urdf"]
    doc["robot"] = "none.urdf"
    (folder / "s.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as err:
        Scenario.load(folder / "s.yaml")
    assert (err.value.file, err.value.key) == (str(folder / "s.yaml"), "robot")


@pytest.mark.parametrize("key, value, warned", [
    ("latency.actuator", 3, True), ("latency.actuator", 0.1, False), ("latency.actuator", 0.2, True),
    ("latency.actuator", "3ms", False), ("latency.sensor", 1, True), ("duration", 5, False),
    ("latency.initial", 500.0, False), ("controller.period", 0.5, True)])
def test_a_bare_number_of_seconds_far_above_the_period_warns(tmp_path, capsys, key, value, warned):
    """A duration key written as a bare number is seconds: above 100 periods (the shipped
    scenario's 1 ms: 0.1 s) it is probably meant in milliseconds, and a warning says so with the
    number of periods; the run's own length and a non-duration key under latency are not warned."""
    from mocosim.pipeline.scenario import expand

    expand._WARNED.clear()
    doc = yaml.safe_load((SCEN / "planar2_computed_torque.yaml").read_text())
    doc["duration"] = 10
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        Scenario.load(path, [f"{key}={value}"])
    except UserError:
        pass  # (a latency as long as the run is refused too; the warning comes first)
    err = capsys.readouterr().err
    line = f"warning: {path}: {key}: {value:g} = {value:g} s = {value * 1000:.0f} periods; write {value:g}ms for " \
           "milliseconds" if warned else None
    assert (line in err.splitlines()) if warned else ("warning" not in err), err


def test_a_yaml_file_is_parsed_once_per_version_and_each_reader_gets_its_own_copy(tmp_path):
    """read_yaml_mapping keeps a file's mapping per process and version (inode, size, mtime): a batch
    loads its base for every run. The caller may change what it gets (overrides are set into it); a
    file written since is read again; one that became a list is refused."""
    import os

    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.scenario.load import read_yaml_mapping

    f = tmp_path / "s.yaml"
    f.write_text("a: {b: 1}\n")
    first = read_yaml_mapping(f)
    first["a"]["b"] = 99
    assert read_yaml_mapping(f) == {"a": {"b": 1}}  # not the changed copy
    st = f.stat()
    f.write_text("a: {b: 2}\n")  # the same size: the modification time tells the versions apart
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert read_yaml_mapping(f) == {"a": {"b": 2}}
    f.write_text("- 1\n- 2\n")
    with pytest.raises(UserError, match="mapping"):
        read_yaml_mapping(f)
