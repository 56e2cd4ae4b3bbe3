"""The native units' identity on the C++ side, generated from the Python Block declarations: the
one list of what the C++ implements (NATIVE_UNITS) and the header the build writes from it,
declared.hpp, which the C++ sources include.

declared.hpp holds
- `enum Kind`: every native unit (its Block name upper-cased), and `kinds()`, name -> Kind;
- `enum class Var`: every variable a native unit declares (parameters, inputs, outputs), the names
  the C++ reads them by (`u.vec(Var::Kp)`: a renamed variable is a compile error), with VAR_NAMES;
- per unit, `Declared<K>`: its variables in declaration order, `n_chi(K, n)` (the parameter
  vector's size of the adaptive laws), `is_law(K)`, `is_trajectory(K)`;
- `MOCOSIM_IMPLEMENTS(K, Var::a, ...)`: the C++ says which variables its code of unit K handles,
  and the compiler checks that they are the Python declaration's (fmus/native/implements.cpp), so
  a parameter added or renamed in Python and not in C++ fails the build, naming the unit;
  `MOCOSIM_EVERY_UNIT_IMPLEMENTED()` checks that every listed unit has its MOCOSIM_IMPLEMENTS.
"""
from __future__ import annotations

from typing import Any

# the Blocks with a C++ implementation, by kind (fmus/native/: plant.cpp the plant, the others
# libmocosim_blocks); `backend: auto` uses them
NATIVE_UNITS: dict[str, tuple[str, ...]] = {
    "law": ("computed_torque", "computed_torque_position", "computed_torque_predictive", "pd_gravity", "pid",
            "paden_panja", "paden_panja_filtered", "passivity_reference_velocity", "lyapunov_wen",
            "adaptive_slotine_li", "adaptive_slotine_li_kp", "adaptive_desired_compensation",
            "adaptive_computed_torque", "task_computed_torque", "task_pid"),
    "trajectory": ("constant", "quintic", "sines", "task_quintic"),
    "filter": ("differentiator",),
    "plant": ("rigid",),
}


def _classes() -> list[tuple[str, Any]]:
    from mocosim.controllers.registry import KINDS

    return [(kind, KINDS[kind][name]) for kind, names in NATIVE_UNITS.items() for name in names]


def declared_names(cls: Any) -> list[str]:
    """A Block's variables as the native unit lays them out: parameters, inputs, outputs."""
    return [d.name for d in (*cls.params, *cls.inputs, *cls.outputs)]


def _enum(name: str) -> str:
    return name.upper()


def _disjunction(units: list[tuple[str, Any]], kind: str) -> str:
    return " || ".join(f"k == {_enum(cls.name)}" for k, cls in units if k == kind) or "false"


def _identity(units: list[tuple[str, Any]], names: list[str]) -> list[str]:
    """The kinds, the variables by name and the kind predicates."""
    return ["enum Kind { " + ", ".join(_enum(cls.name) for _, cls in units) + " };",
            "enum class Var : int { " + ", ".join(names) + " };",
            f"constexpr int N_VARS = {len(names)};",
            "inline const char* const VAR_NAMES[N_VARS] = {" + ", ".join(f'"{v}"' for v in names) + "};", "",
            "inline const std::map<std::string, Kind>& kinds() {",
            "    static const std::map<std::string, Kind> k = {" +
            ", ".join(f'{{"{cls.name}", {_enum(cls.name)}}}' for _, cls in units) + "};",
            "    return k;", "}", "",
            f"constexpr bool is_law(Kind k) {{ return {_disjunction(units, 'law')}; }}",
            f"constexpr bool is_trajectory(Kind k) {{ return {_disjunction(units, 'trajectory')}; }}", ""]


def _sizes(units: list[tuple[str, Any]]) -> list[str]:
    """n_chi(kind, n): Block.n_chi, linear in n (read at n = 1 and 2)."""
    out = ["// the size of an adaptive law's parameter vector chi (Block.n_chi, linear in n)",
           "constexpr int n_chi(Kind k, int n) {", "    switch (k) {"]
    for _, cls in units:
        a, b = cls.n_chi(2) - cls.n_chi(1), 2 * cls.n_chi(1) - cls.n_chi(2)
        if (a, b) != (0, 0):
            out.append(f"        case {_enum(cls.name)}: return {a} * n + {b};")
    return out + ["        default: return 0;", "    }", "}", ""]


def _declared(units: list[tuple[str, Any]]) -> list[str]:
    """Declared<K>: each unit's variables in declaration order; declared_vars(kind) at run time."""
    out = ["template <Kind K> struct Declared;",
           "template <Kind K> struct Implemented { static constexpr bool value = false; };"]
    for _, cls in units:
        vs = declared_names(cls)
        out.append(f"template <> struct Declared<{_enum(cls.name)}> {{ static constexpr const char* name = "
                   f'"{cls.name}"; static constexpr int size = {len(vs)}; static constexpr Var vars[{len(vs)}] = '
                   "{" + ", ".join(f"Var::{v}" for v in vs) + "}; };")
    out += ["", "struct VarList { const Var* vars; int size; };",
            "// a unit's declared variables, in declaration order",
            "constexpr VarList declared_vars(Kind k) {", "    switch (k) {"]
    out += [f"        case {_enum(cls.name)}: return {{Declared<{_enum(cls.name)}>::vars, "
            f"Declared<{_enum(cls.name)}>::size}};" for _, cls in units]
    return out + ["    }", "    return {nullptr, 0};", "}", ""]


# the set comparison the compiler evaluates, and the namespace's end
_SAME_SET = ["constexpr bool contains(const Var* a, int n, Var x) {",
             "    for (int i = 0; i < n; i++) if (a[i] == x) return true;",
             "    return false;", "}",
             "constexpr bool same_set(const Var* a, int na, const Var* b, int nb) {",
             "    for (int i = 0; i < na; i++) if (!contains(b, nb, a[i])) return false;",
             "    for (int i = 0; i < nb; i++) if (!contains(a, na, b[i])) return false;",
             "    return true;", "}", "", "}  // namespace mocosim", ""]


def _macros(units: list[tuple[str, Any]]) -> list[str]:
    """MOCOSIM_IMPLEMENTS (the C++ code's variables equal to the declaration) and
    MOCOSIM_EVERY_UNIT_IMPLEMENTED (every listed unit has one)."""
    return ["// the variables the C++ code of unit K handles: the compiler holds them equal to its Python declaration",
            "// (used inside namespace mocosim)",
            "#define MOCOSIM_IMPLEMENTS(K, ...) \\",
            "    template <> struct Implemented<K> { static constexpr bool value = true; }; \\",
            "    static_assert([] { constexpr Var handled[] = {__VA_ARGS__}; \\",
            "        return same_set(Declared<K>::vars, Declared<K>::size, "
            "handled, sizeof(handled) / sizeof(handled[0])); }(), \\",
            '        #K ": the variables its C++ code handles are not those of its Python declaration (add or rename '
            'them in fmus/native/ and in MOCOSIM_IMPLEMENTS)")', "",
            "// every listed native unit (fmus/declared.py NATIVE_UNITS) has its MOCOSIM_IMPLEMENTS",
            "#define MOCOSIM_EVERY_UNIT_IMPLEMENTED() \\",
            *[f'    static_assert(Implemented<{_enum(cls.name)}>::value, "{cls.name} is listed native '
              f'(fmus/declared.py) but no MOCOSIM_IMPLEMENTS says the C++ handles it"); \\' for _, cls in units],
            "    static_assert(true, \"\")", ""]


_HEADERS: dict[tuple[object, ...], str] = {}  # what header() reads of the declarations -> its text, per process


def header() -> str:
    """The text of declared.hpp (deterministic: the build's digest includes it); made again only
    when what it reads of the declarations changed (each run asks for it)."""
    units = _classes()
    key = tuple((kind, cls.name, tuple(declared_names(cls)), cls.n_chi(1), cls.n_chi(2)) for kind, cls in units)
    text = _HEADERS.get(key)
    if text is None:
        text = _HEADERS[key] = _header(units)
    return text


def _header(units: list[tuple[str, Any]]) -> str:
    names = list(dict.fromkeys(v for _, cls in units for v in declared_names(cls)))
    out = ["// Generated by fmus/declared.py from the Python Block declarations (controllers/): do not edit.",
           "#pragma once", "", "#include <map>", "#include <string>", "", "namespace mocosim {", "",
           *_identity(units, names), *_sizes(units), *_declared(units), *_SAME_SET, *_macros(units)]
    return "\n".join(out)
