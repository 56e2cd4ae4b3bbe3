"""Claim templates as a scenario or a bag's map declares them (pipeline/validation/templates.py): a
passive block's input, output and beta, a law's template with its gains resolved to the law's
defaults, every mistake named by its key."""
import pytest

from mocosim.pipeline.errors import UserError, did_you_mean
from mocosim.pipeline.validation import templates as T


def _refused(decl, n=2):
    with pytest.raises(UserError) as err:
        T.resolve(decl, n, "claims.yaml", "claims")
    assert err.value.file == "claims.yaml"
    return err.value.detail, err.value.key


def test_a_passive_block_is_its_input_output_and_beta():
    got = T.resolve({"template": "passive", "input": "ctrl.s", "output": "ctrl.tau"}, 2, "f", "claims")
    assert got == {"passive": {"input": "ctrl.s", "output": "ctrl.tau", "beta": 0.0}}
    got = T.resolve({"template": "passive", "input": "a.y", "output": "b.u", "beta": 2}, 2, "f", "claims")
    assert got["passive"]["beta"] == 2.0 and type(got["passive"]["beta"]) is float
    assert T.resolve({"template": "passive", "input": "a.y", "output": "b.u", "beta": 0}, 2, "f", "c")["passive"]["beta"] == 0


@pytest.mark.parametrize("decl, detail, key", [
    ({"template": "passive", "input": "a.y", "output": "b.u", "inptu": 1},
     "unknown key 'inptu'" + did_you_mean("inptu", ("input", "output", "beta")), "claims.inptu"),
    ({"template": "passive", "output": "b.u"}, "expected unit.output", "claims.input"),
    ({"template": "passive", "input": 3, "output": "b.u"}, "expected unit.output", "claims.input"),
    ({"template": "passive", "input": "a", "output": "b.u"}, "expected unit.output", "claims.input"),
    ({"template": "passive", "input": "a.b.c", "output": "b.u"}, "expected unit.output", "claims.input"),
    ({"template": "passive", "input": "a.y", "output": "bu"}, "expected unit.output", "claims.output"),
    ({"template": "passive", "input": "a.y"}, "expected unit.output", "claims.output"),
    ({"template": "passive", "input": "a.y", "output": "b.u", "beta": True}, "expected a number >= 0", "claims.beta"),
    ({"template": "passive", "input": "a.y", "output": "b.u", "beta": "1"}, "expected a number >= 0", "claims.beta"),
    ({"template": "passive", "input": "a.y", "output": "b.u", "beta": float("inf")}, "expected a number >= 0",
     "claims.beta"),
    ({"template": "passive", "input": "a.y", "output": "b.u", "beta": float("nan")}, "expected a number >= 0",
     "claims.beta"),
    ({"template": "passive", "input": "a.y", "output": "b.u", "beta": -0.1}, "expected a number >= 0", "claims.beta")])
def test_a_passive_declaration_the_validator_cannot_judge_is_named(decl, detail, key):
    assert _refused(decl) == (detail, key)


def test_a_laws_template_takes_its_defaults_where_not_given():
    got = T.resolve({"template": "computed_torque", "omega": 30}, 2, "f", "claims")
    assert got == {"law": "computed_torque", "gains": {"omega": [30.0, 30.0], "xi": [1.0, 1.0], "Ki": [0.0, 0.0]}}
    got = T.resolve({"template": "computed_torque", "xi": [0.5, 2.0]}, 2, "f", "claims")
    assert got["gains"] == {"omega": [20.0, 20.0], "xi": [0.5, 2.0], "Ki": [0.0, 0.0]}  # (no model parameters)


@pytest.mark.parametrize("decl, detail, key", [
    ({"template": "computed_torqeu"}, "unknown template 'computed_torqeu'" +
     did_you_mean("computed_torqeu", list(T.LAWS) + ["passive"]), "claims.template"),
    ({"template": 7}, "unknown template '7'" + did_you_mean("7", list(T.LAWS) + ["passive"]), "claims.template"),
    ({"template": "computed_torque", "payload_mass": 2.0},
     "unknown parameter 'payload_mass' of template computed_torque" + did_you_mean("payload_mass", {"omega", "xi", "Ki"}),
     "claims.payload_mass"),
    ({"template": "computed_torque", "omgea": 2.0},
     "unknown parameter 'omgea' of template computed_torque" + did_you_mean("omgea", {"omega", "xi", "Ki"}),
     "claims.omgea"),
    ({"template": "computed_torque", "omega": True}, "expected a number or a list of numbers, got a boolean",
     "claims.omega"),
    ({"template": "computed_torque", "omega": "fast"}, "expected a number or a list of numbers, got 'fast'",
     "claims.omega"),
    ({"template": "computed_torque", "omega": [1.0, float("inf")]}, "expected finite numbers", "claims.omega"),
    ({"template": "computed_torque", "omega": [[[1.0]]]}, "expected finite numbers", "claims.omega"),
    ({"template": "computed_torque", "omega": [1, 2, 3]},
     "expected a number or a list of 2 numbers (shape (2,)), got shape (3,)", "claims"),
    ({"lyapunov": "x:V", "template": "pd_gravity"}, "give a template or a lyapunov function, not both", "claims"),
    ({"omega": 20}, "expected `template:` (a law's name, or passive) or `lyapunov:`", "claims"),
    ([1, 2], "expected a mapping such as {template: computed_torque, omega: 20, xi: 1}", "claims")])
def test_a_law_template_the_validator_cannot_judge_is_named(decl, detail, key):
    assert _refused(decl) == (detail, key)


@pytest.mark.parametrize("exc", [KeyError, ValueError, TypeError])
def test_a_laws_own_refusal_of_its_gains_is_cut_to_200_characters(monkeypatch, exc):
    """A law (maybe a user's package's) that refuses the gains with a long message: its first 200
    characters, under the claims' key."""
    def refuse(n, given):
        raise exc("g" * 300)

    monkeypatch.setattr(T.LAWS["computed_torque"], "resolve_params", refuse)
    detail, key = _refused({"template": "computed_torque", "omega": 20})
    assert key == "claims" and len(detail) == 200 and set(detail.strip("'")) == {"g"}
