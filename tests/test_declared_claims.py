"""Claims by declaration in the generic form: a built-in law unit claims its own law's, any controller
declares one of the chapter's templates with its parameters, or a passive block; judged from the log
with the plant's true model, failing where the declaration is not what the loop does."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import load_document
from mocosim.pipeline.validation import validate as V

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
GENERIC = SCEN / "generic_panda_pd.yaml"


def _run(tmp_path, cache, doc, name="g", complete=True):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    log, res = run_scenario(Scenario.load(path), tmp_path, log_path=tmp_path / f"{name}.mcap", cache_dir=cache)
    assert res.completed or not complete, res.reason
    return log


def _by(log):
    return {r.check: r for r in V.validate_log(log).results}


@pytest.fixture(scope="module")
def shipped(tmp_path_factory, cache):
    return _run(tmp_path_factory.mktemp("generic"), cache, load_document(GENERIC), "shipped")


def test_the_generic_example_validates_as_the_high_level_form_does(shipped):
    """The built-in PD + gravity unit claims [14.11]-[14.16] by default: judged, and they hold (its
    torque held 2 ms: the controller's period is the hold)."""
    report = V.validate_log(shipped)
    assert report.passed and report.judged == 3, [(r.check, r.detail) for r in report.results]
    r = {x.check: x for x in report.results}
    assert list(r) == ["lyapunov_nonincreasing", "vdot_bound", "converges", "bounded"]
    assert r["lyapunov_nonincreasing"].source == "chapter [14.11]-[14.16]"
    log = V.read_log(shipped)
    assert log.metadata[LC.RUN_INFO]["law"] == "pd_gravity" and log.metadata[LC.RUN_INFO]["form"] == "generic"
    assert log.metadata[LC.RUN_INFO]["controller_period_ns"] == "2000000"
    assert log.counts[LC.CONTROLLER_TAU] == 501 and log.counts[LC.JOINT_STATES] == 1001
    rd = V.RunData(log)
    assert np.allclose(rd.q_d, [0, -0.785, 0, -2.356, 0, 1.571, 0.785]) and rd.hold_steps == 2
    np.testing.assert_array_equal(rd.gains["Kp"], [300, 250, 300, 250, 40, 40, 20])
    # the torque commanded at t_c is held until t_c + 2 ms: the validator reads it so at every instant
    np.testing.assert_array_equal(rd.tau_cmd[1::2], rd.tau_cmd[0:-1:2])


def test_a_sensor_latency_breaks_the_generic_loops_claims(tmp_path, cache):
    """4.5 ms on q and dq: V grows and the V_dot identity fails, as in the high-level form."""
    doc = load_document(GENERIC)
    for c in doc["connections"][:2]:
        c.update(latency="4.5ms", initial="first")
    r = _by(_run(tmp_path, cache, doc, complete=False))
    assert r["lyapunov_nonincreasing"].passed is False and r["vdot_bound"].passed is False


def test_the_same_law_declared_with_other_gains_is_judged_against_the_declaration(tmp_path, cache):
    """A declaration is a claim about the loop: a controller that runs other gains than it declares
    fails the V_dot identity of what it declared."""
    doc = load_document(GENERIC)
    doc["claims"] = {"ctrl": {"template": "pd_gravity", "Kp": [300, 250, 300, 250, 40, 40, 20],
                              "Kd": [60, 50, 60, 50, 8, 8, 4]}}
    r = _by(_run(tmp_path, cache, doc))
    assert r["vdot_bound"].passed is False
    doc["claims"]["ctrl"]["Kd"] = [30, 25, 30, 25, 4, 4, 2]  # what it runs
    assert V.validate_log(_run(tmp_path, cache, doc, "right")).passed


@pytest.mark.parametrize("edit, key, words", [
    (lambda d: d.update(claims={"ctl": {"template": "pd_gravity"}}), "claims.ctl", "did you mean 'ctrl'"),
    (lambda d: d.update(claims={"ctrl": {"template": "pd_gravty"}}), "claims.ctrl.template", "did you mean 'pd_gravity'"),
    (lambda d: d.update(claims={"ctrl": {"template": "pd_gravity", "Kpp": 3}}), "claims.ctrl.Kpp", "did you mean 'Kp'"),
    (lambda d: d.update(claims={"ctrl": {"template": "pd_gravity", "Kp": [1, 2]}}), "claims.ctrl", "7"),
    (lambda d: d.update(claims={"ctrl": {"Kp": 3}}), "claims.ctrl", "expected `template:`"),
    (lambda d: d.update(claims={"ctrl": {"lyapunov": "os:system"}}), "claims.ctrl.lyapunov",
     "not a Lyapunov function an installed package declares"),
    (lambda d: d.update(claims={"ctrl": {"template": "passive", "input": "plant.dq", "output": "tau"}}),
     "claims.ctrl.output", "expected unit.output"),
    (lambda d: d.update(claims={"ctrl": {"template": "pd_gravity"}, "plant": {"template": "pd_gravity"}}), "claims",
     "one controller"),
    (lambda d: d.update(signals={"plant": "robot"}), "signals.plant", "unknown unit 'robot'"),
    (lambda d: d.update(signals={"torque": "ctrl"}), "signals.torque", "expected unit.output"),
    (lambda d: d.pop("robot"), None, None),  # without a robot the built-in law claims nothing by default
    (lambda d: (d.pop("robot"), d.update(claims={"ctrl": {"template": "pd_gravity"}})), "robot", "give `robot:`"),
])
def test_a_wrong_declaration_is_refused_naming_the_key(edit, key, words):
    doc = load_document(GENERIC)
    edit(doc)
    if key is None:
        assert Scenario(doc, "g.yaml").claims is None
        return
    with pytest.raises(UserError) as info:
        Scenario(doc, "g.yaml")
    assert info.value.key == key and words in info.value.detail, info.value
    assert info.value.file == "g.yaml"


def test_a_wrong_declaration_exits_2_from_the_command_line(tmp_path):
    doc = load_document(GENERIC)
    doc["claims"] = {"ctrl": {"template": "computed_torqe"}}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path)])
    assert out.exit_code == 2 and "claims.ctrl.template" in out.output and "Traceback" not in out.output


def _planar2_passive(dq0, beta):
    """planar2 (no gravity: H = E >= 0) under PD regulation: the robot is passive from Gamma to q_dot,
    integral of q_dot^T Gamma = E(t) - E(0) >= -E(0) [14.45]."""
    return {"period": "1ms", "duration": 0.5, "robot": "planar2",
            "units": [{"name": "plant", "fmu": {"kind": "plant", "name": "rigid", "robot": "planar2"},
                       "values": {"q0": [0.35, 0.55], "dq0": dq0}},
                      {"name": "ctrl", "fmu": {"kind": "law", "name": "pd_gravity", "robot": "planar2"},
                       "values": {"Kp": [400, 200], "Kd": [80, 30], "q_d": [0.3, 0.5]}}],
            "connections": [{"from": "plant.q", "to": "ctrl.q"}, {"from": "plant.dq", "to": "ctrl.dq"},
                            {"from": "ctrl.tau", "to": "plant.tau"}],
            "claims": {"plant": {"template": "passive", "input": "plant.dq", "output": "plant.tau_applied",
                                 "beta": beta}}}


def test_a_declared_passive_block(tmp_path, cache):
    """The robot from rest stores what it is given (beta = 0 holds); set moving, it gives its kinetic
    energy back to the controller: with beta = 0 the claim fails, with beta = E(0) it holds."""
    r = _by(_run(tmp_path, cache, _planar2_passive([0.0, 0.0], 0.0), "rest"))
    assert r["passivity"].passed is True and list(r) == ["passivity"]
    assert r["passivity"].source == "declared: a passive block"
    moving = _run(tmp_path, cache, _planar2_passive([2.0, -1.0], 0.0), "moving")
    assert _by(moving)["passivity"].passed is False
    rd = V.RunData(V.read_log(moving))
    E0 = rd.plant.kinetic_energy(rd.q[0], rd.dq[0])
    assert E0 > 1.0
    held = _by(_run(tmp_path, cache, _planar2_passive([2.0, -1.0], float(E0)), "held"))["passivity"]
    assert held.passed is True and held.values["min_integral"] == pytest.approx(-E0, rel=0.02)


def test_an_fmu_plant_with_the_robots_urdf_is_judged_with_that_model(tmp_path, cache, monkeypatch):
    """Any FMU plant (here mocosim's own plant exported as an FMU file, so a plant of no known kind) with
    `robot:` giving its model: the claims of the built-in computed-torque unit are judged with it."""
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    out = CliRunner().invoke(main, ["export", str(SCEN / "planar2_computed_torque.yaml"), "--format", "fmu",
                                    "--unit", "plant", "-o", str(tmp_path)])
    assert out.exit_code == 0, out.output
    doc = {"period": "1ms", "duration": 1.0, "robot": "planar2",
           "units": [{"name": "plant", "fmu": str(tmp_path / "plant.fmu")},
                     {"name": "ctrl", "fmu": {"kind": "law", "name": "computed_torque", "robot": "planar2"},
                      "values": {"omega": 20, "xi": 1, "q_d": [0.3, 0.5]}}],
           "connections": [{"from": "plant.q", "to": "ctrl.q"}, {"from": "plant.dq", "to": "ctrl.dq"},
                           {"from": "ctrl.tau", "to": "plant.tau"}]}
    log = _run(tmp_path, cache, doc, "fmu_plant")
    report = V.validate_log(log)
    assert report.passed and {r.check for r in report.results if r.passed} >= {"error_dynamics", "converges"}
    r = {x.check: x for x in report.results}
    assert r["error_dynamics"].values["max_deviation"] < 1e-9  # the exported plant is the ideal loop's plant


def test_a_template_gain_must_be_numbers_and_a_logs_lyapunov_function_installed():
    """A claims template's gain that is a boolean, text or not finite is exit 2 naming the file and
    the gain's key; a log whose Lyapunov function is not installed here names it (cut at 80)."""
    import pytest

    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation.templates import LYAPUNOV_ENTRY_POINTS, lyapunov_law, resolve

    for value, detail in ((True, "expected a number or a list of numbers, got a boolean"),
                          ("big", "expected a number or a list of numbers, got 'big'"),
                          ([1.0, float("inf")], "expected finite numbers")):
        with pytest.raises(UserError) as err:
            resolve({"template": "pd_gravity", "Kp": value, "Kd": [1.0, 1.0]}, 2, "c.yaml", "claims")
        assert (err.value.file, err.value.key, err.value.detail) == ("c.yaml", "claims.Kp", detail)
    with pytest.raises(UserError) as err:
        lyapunov_law("m:" + "x" * 100, {})
    assert err.value.detail == (f"the log's Lyapunov function {('m:' + 'x' * 100)[:80]!r} is not installed here "
                                f"(entry points {LYAPUNOV_ENTRY_POINTS})")
    cls = lyapunov_law("mocosim_pd_feedforward:pd_energy", {"Kp": [1.0, 2.0], "c": 3.0})
    assert {"Kp", "c"} <= {p.name for p in cls.params} and cls.name == "lyapunov:pd_energy"


def test_a_claims_mapping_its_kinds_and_its_numbers_are_checked(monkeypatch):
    """claims: must be a mapping, with a template or a Lyapunov function (not both); a gain is a
    number, a vector or a matrix (more dimensions refused); text is quoted cut at 40 characters;
    the installed Lyapunov functions are listed, comma-separated."""
    import importlib.metadata

    import pytest

    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation import templates
    from mocosim.pipeline.validation.templates import LYAPUNOV_ENTRY_POINTS, _numbers, resolve

    for decl, detail in (([1, 2], "expected a mapping such as {template: computed_torque, omega: 20, xi: 1}"),
                         ({"template": "pd_gravity", "lyapunov": "pd_energy"},
                          "give a template or a lyapunov function, not both")):
        with pytest.raises(UserError) as err:
            resolve(decl, 2, "c.yaml", "claims")
        assert (err.value.file, err.value.key, err.value.detail) == ("c.yaml", "claims", detail)
    assert resolve({"template": "pd_gravity", "Kp": [1.0, 2.0], "Kd": [1.0, 1.0]}, 2, "c.yaml", "claims")
    assert _numbers([[1, 2], [3, 4]], "f", "k") == [[1.0, 2.0], [3.0, 4.0]]
    with pytest.raises(UserError) as err:
        _numbers([[[1.0]]], "f", "k")
    assert err.value.detail == "expected finite numbers"
    with pytest.raises(UserError) as err:
        _numbers("y" * 60, "f", "k")
    assert err.value.detail == f"expected a number or a list of numbers, got {'y' * 40!r}"

    class EP:
        def __init__(self, name):
            self.name, self.value = name, f"pkg:{name}"

    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: [EP("a"), EP("b")])
    with pytest.raises(UserError) as err:
        templates.lyapunov_entry_point("c")
    assert err.value.detail.endswith(f"(entry points {LYAPUNOV_ENTRY_POINTS}: a, b)")


@pytest.mark.parametrize("decl, key, detail", [
    ({"template": "passive", "input": "a.u", "output": "a.y", "betta": 1}, "claims.betta",
     "unknown key 'betta' (did you mean 'beta'? valid: beta, input, output)"),
    ({"template": "passive", "input": "au", "output": "a.y"}, "claims.input", "expected unit.output"),
    ({"template": "passive", "input": "a.u", "output": 3}, "claims.output", "expected unit.output"),
    ({"template": "passive", "input": "a.u", "output": "a.y.z"}, "claims.output", "expected unit.output"),
    ({"template": "passive", "input": "a.u", "output": "a.y", "beta": -1.0}, "claims.beta", "expected a number >= 0"),
    ({"template": "passive", "input": "a.u", "output": "a.y", "beta": True}, "claims.beta", "expected a number >= 0"),
    ({"template": "passive", "input": "a.u", "output": "a.y", "beta": float("inf")}, "claims.beta",
     "expected a number >= 0"),
    ({"template": "passive", "input": "a.u", "output": "a.y", "beta": "1"}, "claims.beta", "expected a number >= 0"),
    ({"Kp": 1}, "claims", "expected `template:` (a law's name, or passive) or `lyapunov:`"),
    ({"template": "pd_gravty"}, "claims.template", "unknown template 'pd_gravty' (did you mean 'pd_gravity'"),
    ({"template": "pd_gravity", "param_error": 0.1}, "claims.param_error", "unknown parameter 'param_error' of "
     "template pd_gravity"),
    ({"template": "pd_gravity", "payload_mass": 1.0}, "claims.payload_mass", "unknown parameter 'payload_mass'"),
    ({"template": "pd_gravity", "Kp": [1.0, 2.0, 3.0]}, "claims", ""),
])
def test_each_claims_declaration_mistake_names_its_key(decl, key, detail):
    """A passive block's keys (a did-you-mean for a typo), its unit.output names, a beta >= 0 that is a
    number; a template that exists, with the law's own parameters only (the model's belief is not a
    gain), of the robot's size: each mistake names the file, the key and what was expected."""
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation.templates import resolve

    with pytest.raises(UserError) as err:
        resolve(decl, 2, "c.yaml", "claims")
    assert (err.value.file, err.value.key) == ("c.yaml", key)
    assert err.value.detail.startswith(detail), err.value.detail


def test_a_passive_declaration_and_a_template_resolve_to_what_the_validator_reads():
    """A passive block: its input, output and beta (0 by default, as a float); a template: every
    parameter of the law (the defaults where the declaration leaves one out), none of the model's."""
    from mocosim.controllers.registry import LAWS
    from mocosim.pipeline.validation.templates import resolve

    assert resolve({"template": "passive", "input": "a.u", "output": "b.y"}, 2, "c", "claims") == {
        "passive": {"input": "a.u", "output": "b.y", "beta": 0.0}}
    assert resolve({"template": "passive", "input": "a.u", "output": "b.y", "beta": 2}, 2, "c", "claims")[
        "passive"]["beta"] == 2.0
    r = resolve({"template": "pd_gravity", "Kp": [300.0, 200.0]}, 2, "c", "claims")
    own = {p.name for p in LAWS["pd_gravity"].params} - {"payload_mass", "payload_com", "param_error",
                                                         "param_error_seed"}
    assert r["law"] == "pd_gravity" and set(r["gains"]) == own and r["gains"]["Kp"] == [300.0, 200.0]
    assert r["gains"]["Kd"] == [20.0, 20.0]  # the law's default, for each joint


def test_long_names_are_cut_and_a_lyapunov_declarations_gains_are_checked():
    """An unknown template or parameter is quoted cut at 40 characters; a Lyapunov function's gains
    are numbers, named by their key in the file."""
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation.templates import resolve

    long = "t" * 60
    with pytest.raises(UserError) as err:
        resolve({"template": long}, 2, "c.yaml", "claims")
    assert err.value.detail.startswith(f"unknown template {long[:40]!r}")
    with pytest.raises(UserError) as err:
        resolve({"template": "pd_gravity", long: 1.0}, 2, "c.yaml", "claims")
    assert err.value.detail.startswith(f"unknown parameter {long[:40]!r} of template pd_gravity")
    with pytest.raises(UserError) as err:
        resolve({"lyapunov": "pd_energy", "Kp": True}, 2, "c.yaml", "claims")
    assert (err.value.file, err.value.key) == ("c.yaml", "claims.Kp")
