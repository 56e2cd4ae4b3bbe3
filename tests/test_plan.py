"""The plan of a system from model descriptions alone (no FMU loaded): values typed and sized,
connections expanded element by element and checked; `export` plans with it too."""
import re
from pathlib import Path

import pytest

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.cosim.fmi import FmuDescription, Variable
from mocosim.pipeline.cosim.plan import element_connections, start_values
from mocosim.pipeline.cosim.system import Connection, Unit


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
    for values, words in (({"n": 2.5}, "expected an Integer value (an integer in [-2147483648, 2147483647]), got 2.5"),
                          ({"on": 1}, "expected a Boolean value"),
                          ({"y": 1.0}, "y is a continuous output: only parameters, inputs and variables with an exact"),
                          ({"qq": 1.0}, "has no variable 'qq' (did you mean 'q'")):
        with pytest.raises(UserError, match=re.escape(words)):
            start_values(Unit("a", Path("x.fmu"), values), ROBOT)


def test_connections_element_by_element_with_every_check():
    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu"))]
    conns = element_connections(units, [ROBOT, ROBOT], [Connection("a.y", "b.q", 2_000_000, "first")])
    assert conns == [(0, f"y[{i}]", 1, f"q[{i}]", 2_000_000, "first", None) for i in range(1, 8)]
    for c, words in ((Connection("a.y[1]", "b.q"), "a.y[1] has 1 elements but b.q has 7"),
                     (Connection("b.q", "a.q"), "b.q[1] is not an output (input)"),
                     (Connection("a.y", "b.y"), "b.y[1] is not an input (output)"),
                     (Connection("a.s", "b.q[1]"), "a.s is a String and b.q[1] a Real: only variables of one kind connect"),
                     (Connection("c.y", "b.q"), "unknown unit 'c'"),
                     (Connection("a.y", "b.q", -1), "latency must be >= 0")):
        with pytest.raises(UserError, match=re.escape(words)) as err:
            element_connections(units, [ROBOT, ROBOT], [c])
        assert err.value.key.startswith("connections[0]")
    with pytest.raises(UserError, match=r"input b.q\[1\] is fed twice") as err:
        element_connections(units, [ROBOT, ROBOT], [Connection("a.y", "b.q"), Connection("a.y[1]", "b.q[1]")])
    assert err.value.key == "connections[1]"


def _unit_desc(outputs: dict[str, tuple | None], inputs=("u",), variable_step=True) -> FmuDescription:
    """A description with inputs and outputs; each output declares the inputs it depends on
    (None: undeclared, so every input)."""
    d = FmuDescription(Path("x.fmu"), "2.0", "x", "{g}", "x")
    d.can_handle_variable_step = variable_step
    for k, name in enumerate(inputs):
        d.variables[name] = Variable(name, k, "Real", "input", "continuous", 0.0, None)
    for k, (name, deps) in enumerate(outputs.items()):
        d.variables[name] = Variable(name, 100 + k, "Real", "output", "continuous", 0.0, deps)
    return d


def test_the_instants_order_from_descriptions_alone():
    """plant (y: no feedthrough) -> law (tau depends on u: feedthrough) -> plant, with a recorded
    law output that does not depend on u: one dependency order, segments of one unit's
    consecutive outputs, a link per (segment, receiver, latency, initial)."""
    from mocosim.pipeline.cosim.plan import make_plan

    units = [Unit("plant", Path("x.fmu")), Unit("law", Path("x.fmu"))]
    descs = [_unit_desc({"y": ()}), _unit_desc({"tau": ("u",), "V": ()})]
    conns = [Connection("plant.y", "law.u"), Connection("law.tau", "plant.u", 1_000_000)]
    plan = make_plan(units, descs, conns, record=["law.V"], guards={"plant.y": 10.0}, periods=[1_000_000] * 2)
    # y first (law.tau needs it at once); then the law's V (ready from the start) and tau (ready
    # after y) in one call, after y
    assert [(s.unit, s.names, s.inputs) for s in plan.segments] == [(0, ("y",), ()), (1, ("V", "tau"), ("u",))]
    assert plan.output_slices == ((0, 1), (1, 3)) and plan.n_outputs == 3
    assert plan.in_names == (("u",), ("u",))
    assert [(ln.src_seg, ln.src_idx.tolist(), ln.dst_unit, ln.dst_slots.tolist(), ln.latency_ns, ln.initial)
            for ln in plan.links] == [(0, [0], 1, [0], 0, "start"), (1, [1], 0, [0], 1_000_000, "start")]
    assert plan.may_cut == (False, False)
    assert plan.slot(1, "tau") == 2 and plan.slot(0, "u") is None
    # under Jacobi coupling no output waits for another and none sets inputs before it is read
    # (every output of the instant is read first): the order is the units' own
    jac = make_plan(units, descs, conns, record=["law.V"], guards={}, periods=[1_000_000] * 2, jacobi=True)
    assert [(s.unit, s.inputs) for s in jac.segments] == [(0, ()), (1, ())]
    # a latency that is not a multiple of the receiver's period cuts its step ...
    cut = make_plan(units, descs, [conns[0], Connection("law.tau", "plant.u", 300_000)], [], {}, [1_000_000] * 2)
    assert cut.may_cut == (True, False)
    # ... which a unit that cannot vary its step refuses
    rigid = [_unit_desc({"y": ()}, variable_step=False), descs[1]]
    with pytest.raises(UserError, match="unit 'plant' cannot vary its step size") as err:
        make_plan(units, rigid, [conns[0], Connection("law.tau", "plant.u", 300_000)], [], {}, [1_000_000] * 2)
    assert err.value.key == "latency"


def test_an_algebraic_loop_is_named_and_a_delay_breaks_it():
    from mocosim.pipeline.cosim.plan import make_plan

    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu")), Unit("c", Path("x.fmu"))]
    descs = [_unit_desc({"y": ("u",)}), _unit_desc({"y": None}), _unit_desc({"y": ("u",)})]
    loop = [Connection("a.y", "b.u"), Connection("b.y", "c.u"), Connection("c.y", "a.u")]
    with pytest.raises(UserError) as err:
        make_plan(units, descs, loop, [], {}, [1] * 3)
    assert err.value.key == "connections"
    assert "zero-latency feedthrough loop: a.y -> b.y -> c.y -> a.y" in err.value.detail
    plan = make_plan(units, descs, loop[:2] + [Connection("c.y", "a.u", 1)], [], {}, [1] * 3)
    assert [s.unit for s in plan.segments] == [0, 1, 2]  # a reads its held input, then b, then c


def test_guards_become_runs_of_consecutive_slots_with_one_bound():
    from mocosim.pipeline.cosim.plan import guard_runs, make_plan

    units = [Unit("p", Path("x.fmu"))]
    descs = [_unit_desc({"q[1]": (), "q[2]": (), "q[3]": (), "dq[1]": ()})]
    guards = {"p.q": 5.0, "p.dq": 5.0}
    plan = make_plan(units, descs, [], [], guards, [1])
    runs = guard_runs(plan, units, descs, guards)
    assert [(r.slots, r.bound, r.names) for r in runs] == [
        (slice(0, 4), 5.0, (("p", "q[1]"), ("p", "q[2]"), ("p", "q[3]"), ("p", "dq[1]")))]
    split_runs = guard_runs(plan, units, descs, {"p.q": 5.0, "p.dq": 7.0})
    assert [(r.slots, r.bound) for r in split_runs] == [(slice(0, 3), 5.0), (slice(3, 4), 7.0)]


def test_every_fmi_type_takes_its_own_values_only():
    """typed_value: the value a `values:` entry gives, converted to the variable's type, or a
    UserError naming the key: floats (Real, Float64, Float32 within its range), integers (Int*,
    UInt*, FMI 2 Integer, Enumeration: a whole float is accepted, each within its type's range,
    checked at both edges), Boolean, String, Binary (hexadecimal); a type that takes no value here
    (Clock) is refused."""
    from mocosim.pipeline.cosim.plan import typed_value

    for vtype in ("Real", "Float64", "Float32"):
        out = typed_value(vtype, 2, "k")
        assert out == 2.0 and type(out) is float
        for bad in ("2", True, float("inf"), None):
            with pytest.raises(UserError, match=f"expected a {vtype} value") as err:
                typed_value(vtype, bad, "k")
            assert err.value.key == "k"
    assert typed_value("Float32", 3.4028234663852886e38, "k") == 3.4028234663852886e38
    assert typed_value("Float64", 1e300, "k") == 1e300
    with pytest.raises(UserError, match=re.escape("expected a Float32 value (|x| <= 3.402823e+38), got 1e+39")):
        typed_value("Float32", 1e39, "k")
    edges = {"Int8": (-128, 127), "Int16": (-32768, 32767), "Int32": (-2**31, 2**31 - 1), "Int64": (-2**63, 2**63 - 1),
             "UInt8": (0, 255), "UInt16": (0, 65535), "UInt32": (0, 2**32 - 1), "UInt64": (0, 2**64 - 1),
             "Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1)}
    for vtype, (lo, hi) in edges.items():
        for good in (3, 3.0, lo, hi):
            out = typed_value(vtype, good, "k")
            assert out == good and type(out) is int
        article = "an" if vtype[0] in "AEIO" else "a"
        for bad in (2.5, True, "3", lo - 1, hi + 1):
            with pytest.raises(UserError) as err:
                typed_value(vtype, bad, "k")
            assert err.value.detail.startswith(f"expected {article} {vtype} value (an integer in [{lo}, {hi}]), got ")
    assert typed_value("Boolean", False, "k") is False
    with pytest.raises(UserError, match="expected a Boolean value"):
        typed_value("Boolean", 0, "k")
    assert typed_value("String", "abc", "k") == "abc"
    with pytest.raises(UserError, match="expected a String value"):
        typed_value("String", "x" * 10_001, "k")
    assert typed_value("Binary", "0x00ff10", "k") == b"\x00\xff\x10" and typed_value("Binary", "", "k") == b""
    for bad in ("0x0", "zz", 5, "00" * 10_002):
        with pytest.raises(UserError, match=re.escape("expected a Binary value (hexadecimal digits, two per byte")):
            typed_value("Binary", bad, "k")
    with pytest.raises(UserError, match="expected nothing: a Clock variable cannot be given a value here"):
        typed_value("Clock", True, "k")


def _err(fn, *a, **k):
    with pytest.raises(UserError) as info:
        fn(*a, **k)
    return info.value.key, info.value.detail


def test_each_mistake_in_a_system_names_its_key_and_says_what_was_expected():
    """The user-facing contract of the plan's refusals: the key as the user wrote it and the
    exact message, for values, connections, records and guards."""
    from mocosim.pipeline.cosim.plan import guard_runs, make_plan

    CONST = _desc(("c", "parameter", "Real"), ("s", "parameter", "String"), ("y", "output", "Real"),
                  ("i", "output", "Integer"))
    CONST.variables["c"] = Variable("c", 0, "Real", "parameter", "constant", 1.0, None)
    u = lambda values: Unit("a", Path("x.fmu"), values)  # noqa: E731
    assert _err(start_values, u({"c": 1.0}), CONST) == (
        "units.a.values.c", "c is a constant parameter: only parameters, inputs and variables with an exact or "
        "approximate start (initial=\"exact\" or \"approx\") can be given a value")
    assert _err(start_values, u({"q": [[1, 2]]}), ROBOT) == (
        "units.a.values.q", "expected a value or a flat list of values, got [[1, 2]]")
    assert _err(start_values, u({"q[1]": "x"}), ROBOT) == ("units.a.values.q[1]", "expected a Real value, got 'x'")
    assert _err(start_values, u({"zz": 1}), ROBOT) == ("units.a.values.zz",
                                                        "unit 'a' has no variable 'zz' (valid: k, n, on, q, s, y)")
    assert start_values(u({"q[2]": [4.0]}), ROBOT) == {"q[2]": 4.0}  # one element, one value: no broadcast needed
    assert start_values(u({"s": "x" * 10_000}), CONST) == {"s": "x" * 10_000}  # the longest string accepted
    assert _err(start_values, u({"s": "x" * 10_001}), CONST)[1].startswith("expected a String value, got 'xxx")

    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu"))]
    descs = [ROBOT, ROBOT]
    assert _err(element_connections, units, descs, [Connection("a.y", "b.zz")]) == (
        "connections[0].dst", "unit 'b' has no variable 'zz' (valid: k, n, on, q, s, y)")
    assert _err(element_connections, units, descs, [Connection("a.y", "bq")]) == (
        "connections[0].dst", "expected 'unit.variable', got 'bq'")
    assert _err(element_connections, units, descs, [Connection("ay", "b.q")]) == (
        "connections[0].src", "expected 'unit.variable', got 'ay'")
    # a dotted variable name: only the first dot separates the unit
    dotted = _desc(("arm.q", "input", "Real"), ("arm.y", "output", "Real"))
    assert element_connections(units, [dotted, dotted], [Connection("a.arm.y", "b.arm.q")]) == [
        (0, "arm.y", 1, "arm.q", 0, "start", None)]
    plan = lambda **k: make_plan(units, [CONST, CONST], [], **{"record": [], "guards": {}, "periods": [1, 1], **k})  # noqa
    typed = plan(record=["a.y", "a.i", "a.s"])  # numbers of every type ride with the Reals; texts apart
    assert [(g.names, g.types) for g in typed.segments] == [(("y", "i"), ("Real", "Integer"))]
    assert typed.texts == ((0, "s"),) and typed.text_links == () and typed.n_outputs == 2
    assert _err(plan, guards={"a.s": 1.0}) == ("guards", "s is a String: a guard bounds a number")
    assert _err(plan, record=["a.zz"]) == ("record[0]", "unit 'a' has no variable 'zz' (valid: c, i, s, y)")
    assert _err(plan, guards={"a.zz": 1.0}) == ("guards", "unit 'a' has no variable 'zz' (valid: c, i, s, y)")
    p = plan(guards={"a.y": 1.0})
    assert _err(guard_runs, p, units, [CONST, CONST], {"b.zz": 1.0}) == (
        "guards", "unit 'b' has no variable 'zz' (valid: c, i, s, y)")
    # a guard on an output no one reads is skipped, the next one still guarded
    runs = guard_runs(p, units, [CONST, CONST], {"b.y": 2.0, "a.y": 1.0})
    assert [(r.bound, r.names) for r in runs] == [(1.0, (("a", "y"),))]
    # ... element by element: of a vector whose first element is not read, the others are guarded
    one = [Unit("r", Path("x.fmu"))]
    p3 = make_plan(one, [ROBOT], [], record=["r.y[3]", "r.y[5]"], guards={}, periods=[1])
    runs = guard_runs(p3, one, [ROBOT], {"r.y": 9.0})
    assert [n for r in runs for n in r.names] == [("r", "y[3]"), ("r", "y[5]")]
    # the master's plan reads every guarded element; one on an input or a parameter guards nothing
    for ref, what in (("r.q", "r.q[1] is an input"), ("r.k", "r.k is a parameter")):
        assert _err(make_plan, one, [ROBOT], [], record=[], guards={ref: 1.0}, periods=[1]) == (
            "guards", f"{what}: a guard bounds an output")


def test_a_latency_a_unit_cannot_reach_is_refused_with_the_reason():
    from mocosim.pipeline.cosim.plan import make_plan

    units = [Unit("plant", Path("x.fmu")), Unit("law", Path("x.fmu"))]
    descs = [_unit_desc({"y": ()}), _unit_desc({"tau": ("u",)}, variable_step=False)]
    conns = [Connection("plant.y", "law.u", 1_500_000), Connection("law.tau", "plant.u")]
    assert _err(make_plan, units, descs, conns, [], {}, [1_000_000, 2_000_000]) == (
        "latency", "unit 'law' cannot vary its step size, so a latency that is not a multiple of its period cannot "
        "reach it")


def test_the_order_stays_on_one_unit_where_it_can():
    """Two units whose outputs are all ready at once: each unit's outputs in one run (one get
    call each), the first unit's first; a chain a.y -> b.u -> b.z keeps b's outputs together."""
    from mocosim.pipeline.cosim.plan import make_plan, toposort

    nodes = [(0, "x"), (1, "p"), (0, "y"), (1, "q")]
    assert toposort(nodes, {n: [] for n in nodes}, None) == [(0, "x"), (0, "y"), (1, "p"), (1, "q")]
    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu"))]
    descs = [_unit_desc({"y": (), "w": ()}), _unit_desc({"v": (), "z": ("u",)})]
    plan = make_plan(units, descs, [Connection("a.y", "b.u")], ["a.w", "b.v", "b.z"], {}, [1, 1])
    assert [(s.unit, s.names) for s in plan.segments] == [(0, ("y", "w")), (1, ("v", "z"))]
    with pytest.raises(UserError, match=r"^output a\.y is connected but not read$"):
        toposort([(1, "z")], {(1, "z"): [(0, "y")]}, units)


def test_links_differ_by_their_initial_value():
    """Two delayed lines from one segment into one unit with one latency but other initial
    values are two links (each receiver element holds its own value before the first arrival)."""
    from mocosim.pipeline.cosim.plan import make_plan

    units = [Unit("a", Path("x.fmu")), Unit("b", Path("x.fmu"))]
    descs = [_unit_desc({"y1": (), "y2": ()}), _unit_desc({"z": ()}, inputs=("u1", "u2"))]
    conns = [Connection("a.y1", "b.u1", 1_000, 7.5), Connection("a.y2", "b.u2", 1_000, "first")]
    plan = make_plan(units, descs, conns, [], {}, [1_000, 1_000])
    assert sorted((ln.src_idx.tolist(), ln.dst_slots.tolist(), str(ln.initial)) for ln in plan.links) == [
        ([0], [0], "7.5"), ([1], [1], "first")]


def test_a_binary_value_holds_at_most_10000_bytes_with_or_without_its_0x():
    """10000 bytes (20000 hexadecimal digits, 20002 with the 0x) is the largest Binary value a scenario gives."""
    from mocosim.pipeline.cosim.plan import typed_value

    assert typed_value("Binary", "0x" + "ab" * 10_000, "k") == b"\xab" * 10_000
    assert typed_value("Binary", "ab" * 10_000, "k") == b"\xab" * 10_000
    for text in ("0x" + "ab" * 10_000 + "a", "ab" * 10_001 + "a"):  # 20003 characters either way
        with pytest.raises(UserError, match="at most 10000 bytes"):
            typed_value("Binary", text, "k")


@pytest.mark.parametrize("field, value, key, detail", [
    ("period_ns", 0, "period", "must be > 0"), ("duration_ns", -1, "duration", "must be >= 0"),
    ("coupling", "x", "coupling", "expected 'gauss-seidel' or 'jacobi', got 'x'"),
    ("initialization", "x", "initialization", "expected 'start-values' or 'exchange', got 'x'")])
def test_a_system_the_master_cannot_run_names_its_key(field, value, key, detail):
    from types import SimpleNamespace

    from mocosim.pipeline.cosim.master import _check_system

    good = dict(period_ns=1_000_000, duration_ns=0, coupling="jacobi", initialization="exchange", units=())
    _check_system(SimpleNamespace(**good))
    with pytest.raises(UserError) as err:
        _check_system(SimpleNamespace(**{**good, field: value}))
    assert (err.value.key, err.value.detail) == (key, detail)


def test_a_value_that_is_no_integer_is_refused_as_it_was_given():
    """An Int32 given 1.5 or a text: a UserError quoting what was given (not its integer part, not a crash)."""
    from mocosim.pipeline.cosim.plan import typed_value

    for given, shown in ((1.5, "1.5"), ("abc", "'abc'")):
        with pytest.raises(UserError) as err:
            typed_value("Int32", given, "k")
        assert err.value.detail.startswith("expected an Int32 value (an integer in [") and err.value.detail.endswith(
            f"got {shown}"), err.value.detail


def test_a_vectors_elements_in_index_order_and_kept_up_to_date_with_the_variables():
    """FmuDescription.elements (what a vector name expands to): elements in their index order (10
    after 9, [2,1] after [1,2]), [] for a name with none; a variable added, or the variables replaced,
    is seen at the next call; an element whose index is not a number fails only the vector asked for."""
    from mocosim.pipeline.cosim.plan import expand

    d = _desc(*[(f"x[{i}]", "output", "Real") for i in (10, 2, 1, 9)], ("A[2,1]", "output", "Real"),
              ("A[1,2]", "output", "Real"), ("A[1,1]", "output", "Real"), ("w[a]", "output", "Real"),
              ("xs", "output", "Real"))
    assert d.elements("x") == ["x[1]", "x[2]", "x[9]", "x[10]"] == expand(d, "u", "x", "k")
    assert d.elements("A") == ["A[1,1]", "A[1,2]", "A[2,1]"] and d.elements("xs") == d.elements("nothing") == []
    assert expand(d, "u", "xs", "k") == ["xs"]
    with pytest.raises(ValueError):
        d.elements("w")
    d.variables["x[3]"] = Variable("x[3]", 99, "Real", "output", "continuous", None, None)
    assert d.elements("x") == ["x[1]", "x[2]", "x[3]", "x[9]", "x[10]"]
    d.variables = {"x[1]": d.variables["x[1]"]}
    assert d.elements("x") == ["x[1]"] and d.elements("A") == []
    with pytest.raises(UserError, match="no variable 'A'"):
        expand(d, "u", "A", "k")


def test_a_run_of_one_units_outputs_breaks_where_an_output_depends_on_one_read_in_it():
    """The segments (outputs of one unit read with one call): b depends (through a latency-0 line of the
    unit to itself) on a, read in the same run, so it starts a new one; c and d join it (d depends on a,
    read in the run before); each segment sets first the connected inputs its outputs depend on, once
    each, and never an input nothing feeds (u3)."""
    from mocosim.pipeline.cosim.plan import _segments

    order = [(0, "a"), (0, "b"), (0, "c"), (0, "d"), (1, "y")]
    preds = {(0, "a"): [], (0, "b"): [(0, "a")], (0, "c"): [], (0, "d"): [(0, "a")], (1, "y"): [(0, "d")]}
    deps = {(0, "a"): ["u1"], (0, "b"): ["u2"], (0, "c"): ["u1", "u3"], (0, "d"): ["u2"], (1, "y"): ["v"]}
    fed = {(0, "u1"): 0, (0, "u2"): 1, (1, "v"): 2}
    assert _segments(order, preds, deps, fed) == [(0, ["a"], ["u1"]), (0, ["b", "c", "d"], ["u2", "u1"]),
                                                  (1, ["y"], ["v"])]
