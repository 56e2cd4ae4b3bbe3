"""The units of the Block declarations as FMI declares them: each unit string (`rad/s`, `N m`,
`N m s/rad`) as SI base-unit exponents for a modelDescription's UnitDefinitions (FMI 2.0
section 2.2.2, FMI 3.0 section 2.4.3: the same element in both). Shared by the Python and the
native FMU builders, so both describe a variable alike."""
from __future__ import annotations

import re
from xml.sax.saxutils import quoteattr

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")  # FMI's BaseUnit attributes (rad among them)
DERIVED = {"N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
           "V": {"kg": 1, "m": 2, "s": -3, "A": -1}}


def _factor(text: str, sign: int, out: dict) -> bool:
    for token in text.replace("(", " ").replace(")", " ").split():
        m = re.fullmatch(r"([A-Za-z]+|1)(?:\^(-?\d+))?", token)
        if not m:
            return False
        name, power = m.group(1), sign * int(m.group(2) or 1)
        if name == "1":
            continue
        parts = DERIVED.get(name) or ({name: 1} if name in BASE else None)
        if parts is None:
            return False
        for base, e in parts.items():
            out[base] = out.get(base, 0) + e * power
    return True


def base_units(unit: str) -> dict[str, int] | None:
    """The SI exponents of a unit string (`N m s/rad` -> kg 1, m 2, s -1, rad -1); None for no
    unit, a dimensionless one ("1") or one that is not a single unit ("m, rad": a task vector's
    mixed elements; "SI")."""
    unit = (unit or "").strip()
    if not unit or unit == "1" or "," in unit:
        return None
    num, _, den = unit.partition("/")
    out: dict[str, int] = {}
    if not _factor(num, 1, out) or (den and not _factor(den, -1, out)):
        return None
    return {b: e for b, e in out.items() if e}


def fmi_unit(unit: str) -> str | None:
    """The unit name a variable declares (`unit=`), or None when it has none FMI can state."""
    return unit.strip() if base_units(unit) is not None else None


def unit_definitions(units) -> str:
    """The <UnitDefinitions> element of the units named (every one with its BaseUnit), or ''."""
    names = sorted({u for u in (fmi_unit(x) for x in units) if u})
    if not names:
        return ""
    rows = []
    for name in names:
        exps = base_units(name) or {}
        attrs = " ".join(f'{b}="{exps[b]}"' for b in BASE if b in exps)
        rows.append(f"    <Unit name={quoteattr(name)}><BaseUnit {attrs}/></Unit>")
    return "  <UnitDefinitions>\n" + "\n".join(rows) + "\n  </UnitDefinitions>\n"


# the quantity each unit measures here, which names its declared type (the others: "mocosim.<unit>")
QUANTITY = {"rad": "Angle", "rad/s": "AngularVelocity", "rad/s^2": "AngularAcceleration", "N m": "Torque",
            "m": "Length", "kg": "Mass", "J": "Energy", "s": "Time", "1/s": "Frequency", "V": "Voltage",
            "N m/rad": "RotationalStiffness", "N m s/rad": "RotationalDamping", "N m/A": "TorqueConstant"}


def declared_type(unit: str) -> str | None:
    """The name of the declared type of a variable of this unit (None: no unit FMI can state)."""
    u = fmi_unit(unit)
    return None if u is None else QUANTITY.get(u, f"mocosim.{u}")


def type_definitions(units, fmi: int) -> str:
    """The <TypeDefinitions> element of the units named: a Real (FMI 2) or Float64 (FMI 3) type per
    unit, its quantity and unit; '' when none."""
    names = sorted({u for u in (fmi_unit(x) for x in units) if u})
    if not names:
        return ""
    rows = []
    for u in names:
        t, q = declared_type(u) or "", QUANTITY.get(u, "")
        quantity = f" quantity={quoteattr(q)}" if q else ""
        rows.append(f"    <SimpleType name={quoteattr(t)}><Real{quantity} unit={quoteattr(u)}/></SimpleType>" if fmi == 2
                    else f"    <Float64Type name={quoteattr(t)}{quantity} unit={quoteattr(u)}/>")
    return "  <TypeDefinitions>\n" + "\n".join(rows) + "\n  </TypeDefinitions>\n"
