"""A user's mistake in a scenario or an override: the exact message, the file and the key as
the user wrote it (no pydantic internals), for each kind of mistake."""
import copy
from pathlib import Path

import pytest
import yaml

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import split_override, set_dotted
from mocosim.pipeline.cosim.system import default_cache_dir

BASE = yaml.safe_load((Path(__file__).resolve().parent.parent / "scenarios" / "planar2_computed_torque.yaml").read_text())
GENERIC = {"name": "g", "period": "1ms", "duration": 0.01, "connections": []}
TOP = ("backend, checks, clocks, controller, coupling, description, duration, guards, initialization, latency, "
       "log_compression, name, period, plant, record, robot, seed, tf_rate, trajectory, wall_limit")


def _error(doc):
    with pytest.raises(UserError) as err:
        Scenario(doc, "f.yaml")
    return err.value.file, err.value.key, err.value.detail


def _with(**changes):
    doc = copy.deepcopy(BASE)
    for key, value in changes.items():
        set_dotted(doc, key.replace("__", "."), value)
    return doc


@pytest.mark.parametrize("doc, key, detail", [
    (_with(contrller={}), "contrller", f"unknown key 'contrller' (did you mean 'controller'? valid: {TOP})"),
    (_with(controller__model={"param_eror": 0.1}), "controller.model.param_eror",
     "unknown key 'param_eror' (did you mean 'param_error' or 'param_error_seed'? valid: param_error, "
     "param_error_seed, payload)"),
    (_with(latency={"sensr": "1ms"}), "latency.sensr",
     "unknown key 'sensr' (did you mean 'sensor'? valid: actuator, initial, loss, seed, sensor)"),
    ({k: v for k, v in BASE.items() if k != "robot"}, "robot", "required key is missing"),
    (_with(latency={"initial": "bogus"}), "latency.initial", "Input should be 'start' or 'first' (got 'bogus')"),
    (_with(latency={"actuator": -1}), "latency.actuator", "expected a duration >= 0, got -1 s"),
    (_with(record=[1]), "record[0]", "Input should be a valid string (got 1)"),
    ({**GENERIC, "units": [{"name": "a", "fmu": "x.fmu", "valuez": {}}]}, "units[0].valuez",
     "unknown key 'valuez' (did you mean 'values'? valid: fmu, name, period, values)"),
    # a union (a built-in FMU or a path): the member's keys, without pydantic's member tag
    ({**GENERIC, "units": [{"name": "a", "fmu": {"kind": "plant", "nam": "rigid"}}]}, "units[0].fmu.nam",
     "unknown key 'nam' (did you mean 'name'? valid: kind, name, robot)"),
    ({**GENERIC, "units": [{"name": "a", "fmu": {"kind": "plant"}}]}, "units[0].fmu.name", "required key is missing"),
    # a switch outside its declared choices (Param.choices)
    (_with(plant__friction=2), "plant.friction", "expected one of 0, 1, got 2"),
    (_with(backend="cpp"), "backend", "Input should be 'auto', 'native', 'native-fmi3' or 'python' (got 'cpp')"),
])
def test_scenario_mistakes_name_the_file_the_key_and_what_was_expected(doc, key, detail):
    assert _error(doc) == ("f.yaml", key, detail)


def test_override_mistakes():
    with pytest.raises(UserError) as err:
        split_override("abc")
    assert (err.value.key, err.value.detail) == ("--set", "expected dotted.key=value, got 'abc'")
    with pytest.raises(UserError) as err:
        split_override("x=[1,")
    assert (err.value.key, err.value.detail) == ("--set", "cannot parse the value of 'x'")
    assert split_override(" a.b =b=c") == ("a.b", "b=c")  # the value may hold '='
    doc = {"a": 3}
    with pytest.raises(UserError) as err:
        set_dotted(doc, "a.b", 1)
    assert (err.value.key, err.value.detail) == ("a.b", "cannot set 'a.b': 'a' is not a section")
    doc = {"a": [1, {"b": 2}, 3]}
    set_dotted(doc, "a.1.b", 5)
    set_dotted(doc, "a.2", 7)
    set_dotted(doc, "c.d", 8)
    assert doc == {"a": [1, {"b": 5}, 7], "c": {"d": 8}}


def test_the_fmu_cache_defaults_under_the_home_and_follows_mocosim_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("MOCOSIM_CACHE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / ".cache" / "mocosim"
    monkeypatch.setenv("MOCOSIM_CACHE", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    # a relative cache is taken from the working folder (FMUs are opened by absolute file URI);
    # an empty one is unset
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MOCOSIM_CACHE", "rel/cache")
    assert default_cache_dir() == tmp_path / "rel" / "cache" and default_cache_dir().is_absolute()
    monkeypatch.setenv("MOCOSIM_CACHE", "")
    assert default_cache_dir() == tmp_path / ".cache" / "mocosim"


def test_a_typo_in_a_swept_key_stops_the_batch_before_any_run(tmp_path):
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    b = tmp_path / "b.yaml"
    b.write_text(yaml.safe_dump({"base": str(Path(__file__).resolve().parent.parent / "scenarios" /
                                             "planar2_computed_torque.yaml"),
                                 "sweep": {"grid": {"latency.actuatr": ["0ms", "1ms"]}}}))
    r = CliRunner().invoke(main, ["batch", str(b), "-o", str(tmp_path / "out"), "-q"])
    assert r.exit_code == 2 and "did you mean 'actuator'" in r.output and str(b) in r.output
    assert r.output.count("\n") == 1 and list((tmp_path / "out").iterdir()) == []


def test_the_key_of_an_error_is_the_one_the_user_wrote():
    """pydantic's location without its validator tags (wherever they are) and union-member tags,
    and the fields of the model it ends in (for the did-you-mean)."""
    from mocosim.pipeline.scenario.schema import Generic, HighLevel, Payload
    from mocosim.pipeline.scenario.load import _walk

    assert _walk(HighLevel, ("plant", "model", "function-after[f(), int]", "payload", "mass")) == \
        (("plant", "model", "payload", "mass"), [])
    assert _walk(HighLevel, ("plant", "model", "payload")) == (("plant", "model", "payload"), list(Payload.model_fields))
    assert _walk(HighLevel, ("period", "function-after")) == (("period",), [])
    assert _walk(Generic, ("units", 0, "fmu", "BuiltinFmu", "kind")) == (("units", 0, "fmu", "kind"), [])
    assert _walk(Generic, ("units", 0, "fmu", "BuiltinFmu")) == (("units", 0, "fmu"), ["kind", "name", "robot"])
    assert _walk(Generic, ("units", 0, "fmu", "str")) == (("units", 0, "fmu"), [])
    assert _walk(Generic, ("units", 1, "nope", "x")) == (("units", 1, "nope", "x"), [])


def test_an_unusable_fmu_cache_is_named(tmp_path, monkeypatch):
    """In-process (the CLI case is in test_security): a file where the cache folder should be,
    and a folder mocosim cannot write into (os.access says so: root writes anywhere)."""
    import os

    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("MOCOSIM_CACHE", str(tmp_path / "file"))
    with pytest.raises(UserError) as err:
        default_cache_dir()
    assert err.value.key == "MOCOSIM_CACHE"
    assert err.value.detail.startswith(f"cannot use {tmp_path / 'file'} as the FMU cache (") and "None" not in err.value.detail
    monkeypatch.setenv("MOCOSIM_CACHE", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if mode == os.W_OK | os.X_OK else real(p, mode))
    with pytest.raises(UserError) as err:
        default_cache_dir()
    assert (err.value.key, err.value.detail) == ("MOCOSIM_CACHE", f"the FMU cache {tmp_path / 'c'} is not writable")


def test_a_generic_scenarios_fmu_files(tmp_path, monkeypatch):
    """A relative FMU path from the scenario's folder (b: the one next to it, not the working
    folder's), else from the working folder (e); built-in units are no files; a missing file names
    the scenario and the unit's key."""
    here, there = tmp_path / "cwd", tmp_path / "scen"
    here.mkdir()
    there.mkdir()
    (there / "a.fmu").write_bytes(b"x")
    (here / "b.fmu").write_bytes(b"y")
    (there / "b.fmu").write_bytes(b"z")
    (here / "e.fmu").write_bytes(b"w")
    monkeypatch.chdir(here)
    doc = {"period": "1ms", "duration": "2ms", "units": [
        {"name": "p", "fmu": {"kind": "plant", "name": "rigid", "robot": "planar2"}},
        {"name": "a", "fmu": "a.fmu"}, {"name": "b", "fmu": "b.fmu"}, {"name": "c", "fmu": str(there / "a.fmu")},
        {"name": "e", "fmu": "e.fmu"}]}
    sc = Scenario(doc, str(there / "s.yaml"))
    assert sc.fmu_files() == {"a": (1, there / "a.fmu"), "b": (2, there / "b.fmu"), "c": (3, there / "a.fmu"),
                              "e": (4, Path("e.fmu"))}
    doc["units"].append({"name": "d", "fmu": "missing.fmu"})
    with pytest.raises(UserError) as err:
        Scenario(doc, str(there / "s.yaml")).fmu_files()
    assert (err.value.file, err.value.key, err.value.detail) == (str(there / "s.yaml"), "units[5].fmu",
                                                                 "FMU file not found: missing.fmu")


def test_a_list_index_in_a_set_key_is_checked_at_its_edge():
    doc = {"plant": {"q0": [0.1, 0.2]}}
    set_dotted(doc, "plant.q0.1", 0.5)
    assert doc["plant"]["q0"] == [0.1, 0.5]
    with pytest.raises(UserError) as err:
        set_dotted(doc, "plant.q0.2", 0.5)
    assert (err.value.key, err.value.detail) == ("plant.q0.2", "cannot set 'plant.q0.2': '2' is not an index of a list of 2")
    with pytest.raises(UserError) as err:
        set_dotted(doc, "plant.q0." + "9" * 300, 0.5)
    assert err.value.key == ("plant.q0." + "9" * 300)[:200]


def test_a_schema_error_names_the_file():
    from mocosim.pipeline.scenario.schema import HighLevel
    from mocosim.pipeline.scenario.load import validated

    with pytest.raises(UserError) as err:
        validated(HighLevel, {"robot": "planar2", "period": "1ms", "duration": 1}, "s.yaml")
    assert err.value.file == "s.yaml" and err.value.key == "controller"
