"""The plan of a system, before any FMU runs: what `values:` set (typed against each
modelDescription), and the element-level connections (vector names expanded, causalities,
types and sizes checked). Pure: it reads model descriptions only. The master and `export`
both start from it.
"""
from __future__ import annotations

import math

from .errors import UserError, did_you_mean, excerpt
from .fmi import FmuDescription

REAL_TYPES = ("Real", "Float64")


def expand(desc: FmuDescription, unit: str, name: str, what: str) -> list[str]:
    """A variable name, or a vector name expanded to its elements name[1], name[2], ..."""
    if name in desc.variables:
        return [name]
    elems = [v for v in desc.variables if v.startswith(name + "[")]
    if elems:
        return sorted(elems, key=lambda s: [int(x) for x in s[len(name) + 1:-1].split(",")])
    prefixes = {v.split("[")[0] for v in desc.variables}
    raise UserError(f"unit {unit!r} has no variable {name!r}{did_you_mean(name, prefixes)}", key=what)


def typed_value(vtype: str, x, key: str):
    """x as a value of an FMI variable type (UserError naming `key` when it is not one)."""
    ok = True
    if vtype in REAL_TYPES or vtype in ("Float32",):
        ok = isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
        x = float(x) if ok else x
    elif vtype.startswith(("Int", "UInt")) or vtype == "Enumeration":
        ok = isinstance(x, int) and not isinstance(x, bool) or (isinstance(x, float) and x.is_integer())
        x = int(x) if ok else x
    elif vtype == "Boolean":
        ok = isinstance(x, bool)
    elif vtype == "String":
        ok = isinstance(x, str) and len(x) <= 10_000
    if not ok:
        raise UserError(f"expected a {vtype} value, got {excerpt(x)}", key=key)
    return x


def start_values(u, desc: FmuDescription) -> dict:
    """A unit's `values:` typed against its modelDescription: each names a parameter or an
    input (a vector name sets all its elements, a scalar broadcasts), with a value of the
    variable's type (UserError naming the key otherwise)."""
    out = {}
    for name, value in u.values.items():
        key = f"units.{u.name}.values.{name}"
        names = expand(desc, u.name, name, key)
        var = desc.variables[names[0]]
        if var.causality not in ("parameter", "input") or var.variability == "constant":
            raise UserError(f"{name} is a {var.variability} {var.causality}: only parameters and inputs can "
                            "be given a value", key=key)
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


def element_connections(units, descs: list[FmuDescription], connections) -> list[tuple]:
    """Every connection element by element: (source unit index, source element, receiver unit
    index, receiver element, latency [ns], initial), each an output into an input of equal
    size, Real/Float64 on both sides, no input fed twice (UserError naming the connection)."""
    index = {u.name: i for i, u in enumerate(units)}
    conns, fed = [], set()
    for k, c in enumerate(connections):
        what = f"connections[{k}]"
        if c.latency_ns < 0:
            raise UserError(f"latency must be >= 0, got {c.latency_ns} ns", key=what)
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
            if sv.type not in REAL_TYPES or dv.type not in REAL_TYPES:
                raise UserError(f"only Real/Float64 signals can be connected ({s}: {sv.type})", key=what)
            if (di, d) in fed:
                raise UserError(f"input {units[di].name}.{d} is fed twice", key=what)
            fed.add((di, d))
            conns.append((si, s, di, d, c.latency_ns, c.initial))
    return conns
