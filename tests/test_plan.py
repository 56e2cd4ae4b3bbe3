"""The plan of a system from model descriptions alone (no FMU loaded): values typed and sized,
connections expanded element by element and checked; `export` plans with it too."""
import re
from pathlib import Path

import pytest

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.fmi import FmuDescription, Variable
from mocosim.pipeline.plan import element_connections, start_values
from mocosim.pipeline.system import Connection, Unit


def _desc(*variables) -> FmuDescription:
    d = FmuDescription(Path("x.fmu"), "2.0", "x", "{g}", "x")
    for k, (name, causality, vtype) in enumerate(variables):
        d.variables[name] = Variable(name, k, vtype, causality, "continuous" if causality != "parameter" else "fixed",
                                     None, None)
    return d


VEC = [(f"q[{i}]", "input", "Real") for i in range(1, 8)]
ROBOT = _desc(*VEC, *[(f"y[{i}]", "output", "Real") for i in range(1, 8)], ("k", "parameter", "Real"),
              ("n", "parameter", "Integer"), ("on", "parameter", "Boolean"), ("s", "output", "String"))


def test_values_broadcast_a_scalar_and_refuse_a_list_of_the_wrong_length():
    u = Unit("a", Path("x.fmu"), {"q": 0.5, "k": 2, "n": 3.0, "on": True})
    assert start_values(u, ROBOT) == {**{f"q[{i}]": 0.5 for i in range(1, 8)}, "k": 2.0, "n": 3, "on": True}
    with pytest.raises(UserError) as err:
        start_values(Unit("a", Path("x.fmu"), {"q": [1, 2, 3]}), ROBOT)  # was cut to 3 elements by export
    assert (err.value.key, err.value.detail) == ("units.a.values.q", "q has 7 elements, got 3 values")
    for values, words in (({"n": 2.5}, "expected a Integer value, got 2.5"), ({"on": 1}, "expected a Boolean value"),
                          ({"y": 1.0}, "y is a continuous output: only parameters and inputs"),
                          ({"qq": 1.0}, "has no variable 'qq' (did you mean 'q'")):
        with pytest.raises(UserError, match=re.escape(words)):
            start_values(Unit("a", Path("x.fmu"), values), ROBOT)


def test_connections_element_by_element_with_every_check():
    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu"))]
    conns = element_connections(units, [ROBOT, ROBOT], [Connection("a.y", "b.q", 2_000_000, "first")])
    assert conns == [(0, f"y[{i}]", 1, f"q[{i}]", 2_000_000, "first") for i in range(1, 8)]
    for c, words in ((Connection("a.y[1]", "b.q"), "a.y[1] has 1 elements but b.q has 7"),
                     (Connection("b.q", "a.q"), "b.q[1] is not an output (input)"),
                     (Connection("a.y", "b.y"), "b.y[1] is not an input (output)"),
                     (Connection("a.s", "b.q[1]"), "only Real/Float64 signals can be connected (s: String)"),
                     (Connection("c.y", "b.q"), "unknown unit 'c'"),
                     (Connection("a.y", "b.q", -1), "latency must be >= 0")):
        with pytest.raises(UserError, match=re.escape(words)) as err:
            element_connections(units, [ROBOT, ROBOT], [c])
        assert err.value.key.startswith("connections[0]")
    with pytest.raises(UserError, match=r"input b.q\[1\] is fed twice") as err:
        element_connections(units, [ROBOT, ROBOT], [Connection("a.y", "b.q"), Connection("a.y[1]", "b.q[1]")])
    assert err.value.key == "connections[1]"
