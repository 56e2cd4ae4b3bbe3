"""The plan of a system, before any FMU runs: what `values:` set (typed against each
modelDescription), the element-level connections (vector names expanded, causalities, types
and sizes checked), and the order of an instant (`make_plan`): which outputs are read, in
which dependency order and in which groups, and the links that carry them. Pure: it reads
model descriptions only. The master and `export` both start from it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, NamedTuple, Sequence, cast

import numpy as np

from ..errors import UserError, did_you_mean, excerpt
from .fmi import FLOATS, INT_RANGE, NUMBERS, TEXTS, FmuDescription, Variable, kind, read_description
from .timing import Timing

if TYPE_CHECKING:
    from pathlib import Path

    from .system import Connection, Unit

Node = tuple[int, str]  # (unit index, output name)

FLOAT32_MAX = 3.4028234663852886e38


def expand(desc: FmuDescription, unit: str, name: str, what: str) -> list[str]:
    """A variable name, or a vector name expanded to its elements name[1], name[2], ..."""
    if name in desc.variables:
        return [name]
    elems = desc.elements(name)
    if elems:
        return elems
    prefixes = {v.split("[")[0] for v in desc.variables}
    raise UserError(f"unit {unit!r} has no variable {name!r}{did_you_mean(name, prefixes)}", key=what)


def _a(vtype: str) -> str:
    return ("an " if vtype[0] in "AEIO" else "a ") + vtype  # a UInt8, an Int8


def _float_value(vtype: str, x: Any) -> tuple[bool, str, object]:
    ok = isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
    if ok and vtype == "Float32" and abs(x) > FLOAT32_MAX:
        return False, f"a Float32 value (|x| <= {FLOAT32_MAX:.7g})", x
    return ok, f"{_a(vtype)} value", float(x) if ok else x


def _integer_value(vtype: str, x: Any) -> tuple[bool, str, object]:
    lo, hi = INT_RANGE.get(vtype, INT_RANGE["Int32"])  # an enumeration's values: 32-bit (FMI 2 and 3 alike)
    ok = isinstance(x, int) and not isinstance(x, bool) or (isinstance(x, float) and x.is_integer())
    ok = ok and lo <= x <= hi
    return ok, f"{_a(vtype)} value (an integer in [{lo}, {hi}])", int(x) if ok else x


def _binary_value(x: Any) -> tuple[bool, str, object]:
    """Hexadecimal digits, two per byte."""
    what = "a Binary value (hexadecimal digits, two per byte, at most 10000 bytes)"
    if not (isinstance(x, str) and len(x) <= 20_002):
        return False, what, x
    try:
        return True, what, bytes.fromhex(x.removeprefix("0x"))
    except ValueError:
        return False, what, x


def _typed(vtype: str, x: Any) -> tuple[bool, str, object]:
    """(whether x is a value of the type, what one is, x converted)."""
    if vtype in FLOATS:
        return _float_value(vtype, x)
    if vtype in INT_RANGE or vtype == "Enumeration":
        return _integer_value(vtype, x)
    if vtype == "Boolean":
        return isinstance(x, bool), f"{_a(vtype)} value", x
    if vtype == "String":
        return isinstance(x, str) and len(x) <= 10_000, f"{_a(vtype)} value", x
    if vtype == "Binary":
        return _binary_value(x)
    return False, f"nothing: {_a(vtype)} variable cannot be given a value here", x


def typed_value(vtype: str, x: Any, key: str) -> object:
    """x as a value of an FMI variable type (UserError naming `key` when it is not one)."""
    ok, what, value = _typed(vtype, x)
    if not ok:
        raise UserError(f"expected {what}, got {excerpt(x)}", key=key)
    return value


def unit_description(u: Unit, cache_dir: Path | None = None) -> FmuDescription:
    """A unit's modelDescription, its arrays sized by the structural parameters its `values:`
    give (the master sets them in Configuration Mode) or else by their start values (an FMU of
    the cache `cache_dir`: its description kept beside it, fmi.read_description)."""
    fmu = cast("Path", u.fmu)  # (a file by now: system.build_fmus built the BlockSources)
    desc = read_description(fmu, cache_dir=cache_dir)
    given = {n: x for n, x in u.values.items()
             if n in desc.variables and desc.variables[n].causality == "structuralParameter"}
    if not given:
        return desc
    sizes = {n: typed_value(desc.variables[n].type, x, f"units.{u.name}.values.{n}") for n, x in given.items()}
    try:
        return read_description(fmu, cast(dict[str, int], sizes))  # (typed as the parameters' integer type)
    except UserError as err:
        raise UserError(err.detail, key=f"units.{u.name}.values.{next(iter(given))}") from None


def settable_before_initialisation(var: Variable) -> bool:
    """What FMI lets a master set before Initialization Mode: parameters and inputs, and any other
    variable that is not a constant whose start is exact or approximate (FMI 2.0 section 3.2.3,
    FMI 3.0 section 2.4.7.4: BouncingBall's initial height h)."""
    if var.variability == "constant":
        return False
    return var.causality in ("parameter", "structuralParameter", "input") or var.initial in ("exact", "approx")


def _initial(var: Variable) -> str:
    return f" (initial={var.initial!r})" if var.initial else ""


def start_values(u: Unit, desc: FmuDescription) -> dict[str, object]:
    """A unit's `values:` typed against its modelDescription: each names a parameter, an input or
    another variable FMI lets a master set before initialisation (a vector name sets all its
    elements, a scalar broadcasts), with a value of the variable's type (UserError naming the key
    otherwise)."""
    out = {}
    for name, value in u.values.items():
        key = f"units.{u.name}.values.{name}"
        names = expand(desc, u.name, name, key)
        var = desc.variables[names[0]]
        if not settable_before_initialisation(var):
            raise UserError(f"{name} is a {var.variability} {var.causality}{_initial(var)}: only parameters, inputs and "
                            "variables with an exact or approximate start (initial=\"exact\" or \"approx\") can be "
                            "given a value", key=key)
        flat = value if isinstance(value, (list, tuple)) else [value]
        if any(isinstance(x, (list, tuple, dict)) for x in flat):
            raise UserError(f"expected a value or a flat list of values, got {excerpt(value)}", key=key)
        if len(flat) == 1 and len(names) > 1:
            flat = flat * len(names)
        if len(flat) != len(names):
            raise UserError(f"{name} has {len(names)} elements, got {len(flat)} values", key=key)
        for nm, x in zip(names, flat):
            out[nm] = typed_value(desc.variables[nm].type, x, key)
    return out


def split(ref: str, index: dict[str, int], descs: list[FmuDescription], what: str) -> tuple[int, list[str]]:
    """'unit.variable' -> (the unit's index, the variable's element names)."""
    if "." not in ref:
        raise UserError(f"expected 'unit.variable', got {ref!r}", key=what)
    unit, var = ref.split(".", 1)
    if unit not in index:
        raise UserError(f"unknown unit {unit!r}{did_you_mean(unit, index)}", key=what)
    i = index[unit]
    return i, expand(descs[i], unit, var, what)


class ElementLink(NamedTuple):
    """One element of a connection: an output element into an input element."""
    src_unit: int      # index of the sending unit
    src: str           # its output element (x[2] for an array's)
    dst_unit: int      # index of the receiving unit
    dst: str           # its input element
    latency_ns: int    # a value sent at t arrives at t + latency (with a timing model: its shortest delay)
    initial: str | float  # what the receiver holds before: "start", "first" or a number
    timing: Timing | None = None  # the delay drawn per sample, losses


def _checked_latency(c: Connection, what: str) -> int:
    """A connection's latency [ns] for the instant's order (a timing model's shortest delay), checked."""
    if c.latency_ns < 0:
        raise UserError(f"latency must be >= 0, got {c.latency_ns} ns", key=what)
    if c.timing is None:
        return c.latency_ns
    wrong = c.timing.problem()
    if wrong:
        raise UserError(f"timing of line {c.timing.line!r}: {wrong}", key=what + ".latency")
    return c.timing.min_ns


def element_connections(units: Sequence[Unit], descs: list[FmuDescription],
                        connections: Sequence[Connection]) -> list[ElementLink]:
    """Every connection element by element (ElementLink), each an output into an input of equal size and
    of one kind (fmi.kind), no input fed twice (UserError naming the connection)."""
    index = {u.name: i for i, u in enumerate(units)}
    conns, fed = [], set()
    lines: dict[str, Timing] = {}  # line name -> its timing model (one per line)
    for k, c in enumerate(connections):
        what = f"connections[{k}]"
        latency = _checked_latency(c, what)
        if c.timing is not None and lines.setdefault(c.timing.line, c.timing) != c.timing:
            raise UserError(f"line {c.timing.line!r} has another timing model on an earlier connection (the "
                            "connections of one line are one message: give them one latency, loss and seed)",
                            key=what + ".line")
        si, snames = split(c.src, index, descs, what + ".src")
        di, dnames = split(c.dst, index, descs, what + ".dst")
        if len(snames) != len(dnames):
            raise UserError(f"{c.src} has {len(snames)} elements but {c.dst} has {len(dnames)}", key=what)
        for s, d in zip(snames, dnames):
            sv, dv = descs[si].variables[s], descs[di].variables[d]
            if sv.causality != "output":
                raise UserError(f"{units[si].name}.{s} is not an output ({sv.causality})", key=what)
            if dv.causality != "input":
                raise UserError(f"{units[di].name}.{d} is not an input ({dv.causality})", key=what)
            if kind(sv.type) != kind(dv.type) or sv.type not in NUMBERS + TEXTS:
                raise UserError(f"{units[si].name}.{s} is {_a(sv.type)} and {units[di].name}.{d} {_a(dv.type)}: only "
                                "variables of one kind connect (floats, integers, booleans, strings or binaries)",
                                key=what)
            if isinstance(c.initial, (int, float)) and not isinstance(c.initial, bool) and dv.type in TEXTS:
                raise UserError(f"{units[di].name}.{d} is {_a(dv.type)}: its initial value is 'start' or 'first'",
                                key=what)
            if (di, d) in fed:
                raise UserError(f"input {units[di].name}.{d} is fed twice", key=what)
            fed.add((di, d))
            if c.timing is not None and sv.type in TEXTS:
                raise UserError(f"{units[si].name}.{s} is {_a(sv.type)}: a timing model (a varying delay, losses) is "
                                "for numbers; give a String or Binary connection a fixed latency", key=what + ".latency")
            conns.append(ElementLink(si, s, di, d, latency, c.initial, c.timing))
    return conns


@dataclass(frozen=True, slots=True)
class Segment:
    """A run of consecutive outputs of one unit in the instant's order, read with one call."""
    unit: int                 # index of the unit in the system
    names: tuple[str, ...]    # the outputs, in reading order
    inputs: tuple[str, ...]   # the connected inputs they depend on: set before reading
    types: tuple[str, ...] = ()  # the outputs' FMI types (every number rides as float64)


@dataclass(frozen=True, slots=True)
class Link:
    """A connection group: elements from one segment into one receiver, with one latency and
    one initial value (the master gives each its queue)."""
    src_seg: int
    src_idx: np.ndarray       # positions in the segment's outputs
    dst_unit: int
    dst_slots: np.ndarray     # positions in the receiver's input buffer
    latency_ns: int
    initial: str | float      # "start", "first" or a number
    timing: Timing | None = None  # its delay drawn per sample and losses, None for a fixed latency


@dataclass(frozen=True, slots=True)
class Plan:
    """The order of an instant: segments in dependency order, links, the connected inputs of
    every unit (its input buffer), where each segment's outputs sit in one array, and which
    units a value can reach inside a step."""
    segments: tuple[Segment, ...]
    links: tuple[Link, ...]
    in_names: tuple[tuple[str, ...], ...]
    output_slices: tuple[tuple[int, int], ...]
    may_cut: tuple[bool, ...]
    texts: tuple[tuple[int, str], ...] = ()  # String/Binary outputs read at every instant: (unit, name)
    text_links: tuple[ElementLink, ...] = ()  # their connections

    @property
    def n_outputs(self) -> int:
        """The size of the outputs array."""
        return self.output_slices[-1][1] if self.output_slices else 0

    def slot(self, unit: int, name: str) -> int | None:
        """Where output `name` of unit `unit` sits in the outputs array (None: not read)."""
        for seg, (a, _) in zip(self.segments, self.output_slices):
            if seg.unit == unit and name in seg.names:
                return a + seg.names.index(name)
        return None


def make_plan(units: Sequence[Unit], descs: list[FmuDescription], connections: Sequence[Connection],
              record: Sequence[str], guards: Mapping[str, float], periods: list[int],
              jacobi: bool = False) -> Plan:
    """The plan of one instant. Needed outputs: connected, recorded or guarded. An output
    depends on the inputs its modelDescription declares (all inputs when it declares none); an
    input fed by a zero-latency line makes it depend on the source output (not under Jacobi
    coupling, where every output is read before any input of the instant is set). A cycle is an
    algebraic loop (UserError naming it)."""
    every = element_connections(units, descs, connections)
    conns = [c for c in every if descs[c.src_unit].variables[c.src].type not in TEXTS]  # numbers: the instant's order
    text_links = tuple(c for c in every if descs[c.src_unit].variables[c.src].type in TEXTS)
    fed = {(c.dst_unit, c.dst): k for k, c in enumerate(conns)}
    needed, texts = _needed_outputs(units, descs, conns, text_links, record, guards)
    nodes = [(i, y) for i in range(len(units)) for y in needed[i]]
    deps = _dependencies(descs, nodes, jacobi)
    order, preds = _order(units, nodes, deps, fed, conns)
    segs = _segments(order, preds, deps, fed)
    in_names = _input_names(len(units), fed)
    links = _links(conns, segs, in_names)
    bounds = np.cumsum([0] + [len(names) for _, names, _ in segs])
    may_cut = _may_cut(units, descs, links, periods)
    return Plan(tuple(Segment(i, tuple(names), tuple(ins), tuple(descs[i].variables[x].type for x in names))
                      for i, names, ins in segs), links,
                tuple(tuple(x) for x in in_names),
                tuple((int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])), may_cut, tuple(texts), text_links)


def _needed_outputs(units: Sequence[Unit], descs: list[FmuDescription], conns: list[ElementLink],
                    text_links: Sequence[ElementLink], record: Sequence[str],
                    guards: Mapping[str, float]) -> tuple[list[dict[str, bool]], dict[Node, bool]]:
    """The numeric outputs an instant reads, per unit (connected, recorded or guarded, in that
    order), and the String/Binary outputs read at every instant (connected or recorded)."""
    index = {u.name: i for i, u in enumerate(units)}
    texts = {(c.src_unit, c.src): True for c in text_links}
    needed: list[dict[str, bool]] = [dict() for _ in units]
    for c in conns:
        needed[c.src_unit][c.src] = True
    for k, ref in enumerate(record):
        i, names = split(ref, index, descs, f"record[{k}]")
        for nme in names:
            var = descs[i].variables[nme]
            if var.type in TEXTS:
                texts[(i, nme)] = True
            elif var.type in NUMBERS:
                needed[i][nme] = True
            else:
                raise UserError(f"{nme} is {_a(var.type)}: it cannot be recorded", key=f"record[{k}]")
    for ref in guards:
        i, names = split(ref, index, descs, "guards")
        for nme in names:
            _check_guarded(units[i].name, nme, descs[i].variables[nme])
            needed[i][nme] = True
    return needed, texts


def _check_guarded(unit: str, name: str, var: Variable) -> None:
    if var.type not in NUMBERS:
        raise UserError(f"{name} is {_a(var.type)}: a guard bounds a number", key="guards")
    if var.causality != "output":  # an input or parameter is never read: it would guard nothing
        article = "an" if var.causality[0] in "aeiou" else "a"
        raise UserError(f"{unit}.{name} is {article} {var.causality}: a guard bounds an output", key="guards")


def _dependencies(descs: list[FmuDescription], nodes: list[Node], jacobi: bool) -> dict[Node, list[str]]:
    """(unit, output) -> the inputs it depends on (none under Jacobi coupling)."""
    inputs_of = [{v.name for v in d.of("input")} for d in descs]
    deps: dict[tuple[int, str], list[str]] = {}
    for i, y in nodes:
        declared = descs[i].variables[y].dependencies
        if jacobi:
            deps[(i, y)] = []
        else:
            deps[(i, y)] = sorted(inputs_of[i]) if declared is None else [d for d in declared if d in inputs_of[i]]
    return deps


def _order(units: Sequence[Unit], nodes: list[Node], deps: dict[Node, list[str]], fed: dict[Node, int],
           conns: list[ElementLink]) -> tuple[list[Node], dict[Node, list[Node]]]:
    """The instant's reading order of the nodes and each node's zero-latency predecessors. A
    delayed `first` line makes its receiver hold the first value sent, so at t_0 it is read after
    its source where that leaves no loop (a loop through it: the receiver reads its start value)."""
    preds: dict[Node, list[Node]] = {n: [] for n in nodes}
    firsts: dict[Node, list[Node]] = {n: [] for n in nodes}
    for n in nodes:
        for u in deps[n]:
            k = fed.get((n[0], u))
            if k is None:
                continue
            link = conns[k]
            if link.latency_ns == 0:
                preds[n].append((link.src_unit, link.src))
            elif link.initial == "first" and (link.src_unit, link.src) in preds:
                firsts[n].append((link.src_unit, link.src))
    if any(firsts.values()):
        try:
            return toposort(nodes, {n: preds[n] + firsts[n] for n in nodes}, units), preds
        except UserError:
            pass
    return toposort(nodes, preds, units), preds


def _segments(order: list[Node], preds: dict[Node, list[Node]], deps: dict[Node, list[str]],
              fed: dict[Node, int]) -> list[tuple[int, list[str], list[str]]]:
    """Runs of consecutive outputs of one unit in the order, read with one call: (unit, names,
    the connected inputs to set first). A run breaks where an output depends on one read in it."""
    segs: list[tuple[int, list[str], list[str]]] = []
    read: set[Node] = set()  # the nodes of the last segment
    for i, y in order:
        if segs and segs[-1][0] == i and not any(p in read for p in preds[(i, y)]):
            segs[-1][1].append(y)
            segs[-1][2].extend(u for u in deps[(i, y)] if (i, u) in fed and u not in segs[-1][2])
        else:
            segs.append((i, [y], [u for u in deps[(i, y)] if (i, u) in fed]))
            read = set()
        read.add((i, y))
    return segs


def _input_names(n_units: int, fed: dict[Node, int]) -> list[list[str]]:
    """Each unit's connected inputs, in the order of their connections: its one input buffer."""
    in_names: list[list[str]] = [[] for _ in range(n_units)]
    for (di, d) in sorted(fed, key=lambda x: (x[0], fed[x])):
        in_names[di].append(d)
    return in_names


def _links(conns: list[ElementLink], segs: list[tuple[int, list[str], list[str]]],
           in_names: list[list[str]]) -> tuple[Link, ...]:
    """The connection elements grouped by (source segment, receiver, latency, initial value, timing)."""
    seg_of = {(i, nme): (k, j) for k, (i, names, _) in enumerate(segs) for j, nme in enumerate(names)}
    in_slot = [{nme: j for j, nme in enumerate(names)} for names in in_names]
    groups: dict[tuple[Any, ...], tuple[list[int], list[int], str | float]] = {}
    for c in conns:
        k, j = seg_of[(c.src_unit, c.src)]
        g = groups.setdefault((k, c.dst_unit, c.latency_ns, str(c.initial), c.timing), ([], [], c.initial))
        g[0].append(j)
        g[1].append(in_slot[c.dst_unit][c.dst])
    return tuple(Link(k, np.array(src), di, np.array(dst), lat, init, timing)
                 for (k, di, lat, _, timing), (src, dst, init) in groups.items())


def _may_cut(units: Sequence[Unit], descs: list[FmuDescription], links: tuple[Link, ...],
             periods: list[int]) -> tuple[bool, ...]:
    """The units a value can reach strictly inside a step (a latency not a multiple of the
    period); each must be able to vary its step size."""
    may_cut = tuple(any(ln.timing.off_grid(periods[i]) if ln.timing is not None else ln.latency_ns % periods[i]
                        for ln in links if ln.dst_unit == i) for i in range(len(units)))
    for i, cut in enumerate(may_cut):
        if cut and not descs[i].can_handle_variable_step:
            raise UserError(f"unit {units[i].name!r} cannot vary its step size, so a latency "
                            "that is not a multiple of its period cannot reach it", key="latency")
    return may_cut


def toposort(nodes: list[Node], preds: dict[Node, list[Node]], units: Sequence[Unit]) -> list[Node]:
    """A dependency order of the (unit, output) nodes, staying on one unit where it can (fewer
    get calls); UserError naming the cycle of an algebraic loop."""
    indeg = {n: len(p) for n, p in preds.items()}
    succ: dict[Node, list[Node]] = {n: [] for n in nodes}
    for n, ps in preds.items():
        for p in ps:
            if p not in succ:
                raise UserError(f"output {units[p[0]].name}.{p[1]} is connected but not read")
            succ[p].append(n)
    ready = [n for n in nodes if indeg[n] == 0]
    out: list[Node] = []
    while ready:
        same = [n for n in ready if out and n[0] == out[-1][0]]  # the last node's unit first
        n = (same or ready)[0]
        ready.remove(n)
        out.append(n)
        for m in succ[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    if len(out) != len(nodes):
        _loop_error(nodes, out, preds, units)
    return out


def _loop_error(nodes: list[Node], ordered: list[Node], preds: dict[Node, list[Node]],
                units: Sequence[Unit]) -> None:
    """UserError naming a cycle among the nodes toposort could not order (an algebraic loop)."""
    left = {n for n in nodes if n not in set(ordered)}
    names = " -> ".join(f"{units[i].name}.{y}" for i, y in find_cycle(left, preds))
    raise UserError(f"zero-latency feedthrough loop: {names}; add latency to one of its connections",
                    key="connections")


def find_cycle(left: set[Node], preds: dict[Node, list[Node]]) -> list[Node]:
    """A cycle among the nodes `left` (each has a predecessor in it), in dependency order."""
    start = sorted(left)[0]
    path, seen = [start], {start: 0}
    node = start
    while True:
        nxt = next(p for p in preds[node] if p in left)
        if nxt in seen:
            return list(reversed(path[seen[nxt]:] + [nxt]))
        seen[nxt] = len(path)
        path.append(nxt)
        node = nxt


@dataclass(frozen=True, slots=True)
class GuardRun:
    """Consecutive slots of the outputs array with one divergence bound."""
    slots: slice
    bound: float
    names: tuple[tuple[str, str], ...]  # (unit, variable) per slot


def guard_runs(plan: Plan, units: Sequence[Unit], descs: list[FmuDescription],
               guards: Mapping[str, float]) -> list[GuardRun]:
    """The guards ("unit.variable" -> bound on |value|) as runs of consecutive slots."""
    index = {u.name: i for i, u in enumerate(units)}
    runs: list[GuardRun] = []
    for ref, bound in guards.items():
        i, elems = split(ref, index, descs, "guards")
        for nme in elems:
            at = plan.slot(i, nme)
            if at is None:  # not read by this plan (the master's plan reads every guarded output)
                continue
            last = runs[-1] if runs else None
            if last and last.bound == float(bound) and last.slots.stop == at:
                runs[-1] = GuardRun(slice(last.slots.start, at + 1), last.bound, last.names + ((units[i].name, nme),))
            else:
                runs.append(GuardRun(slice(at, at + 1), float(bound), ((units[i].name, nme),)))
    return runs
