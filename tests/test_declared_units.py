"""One declaration, two backends: the native units' identity is generated from the Python Block
declarations (fmus/declared.py -> declared.hpp), and the C++ says which variables it handles of each
unit (fmus/native/implements.cpp). A parameter added to or renamed in a Python law and not in the
C++, or a unit listed native without C++, fails the native build with a message naming it; the real
compiler runs (the check is a syntax-only pass over implements.cpp, so it takes about a second)."""
import dataclasses
import re
from pathlib import Path

import pytest

import mocosim.fmus.native as native
from mocosim.controllers.block import Param
from mocosim.controllers.pd import PDGravity
from mocosim.fmus import declared

HERE = Path(native.__file__).resolve().parent / "native"


def _build_fails(tmp_path) -> str:
    with pytest.raises(native.NativeUnavailable) as info:
        native.compile_library(tmp_path, "blocks")
    assert not list((tmp_path / "native").glob("*.so"))  # nothing built, nothing cached
    return str(info.value)


def test_a_parameter_added_in_python_only_fails_the_native_build(tmp_path, monkeypatch):
    monkeypatch.setattr(PDGravity, "params", PDGravity.params + (Param("zeta", 1.0, "n", "1", "a new gain"),))
    said = _build_fails(tmp_path)
    assert "do not match their Python declarations" in said and "PD_GRAVITY" in said, said


def test_a_parameter_renamed_in_python_only_fails_the_native_build(tmp_path, monkeypatch):
    renamed = tuple(dataclasses.replace(p, name="Kv") if p.name == "Kd" else p for p in PDGravity.params)
    monkeypatch.setattr(PDGravity, "params", renamed)
    said = _build_fails(tmp_path)
    assert "PD_GRAVITY" in said, said


def test_a_unit_listed_native_without_cpp_fails_the_native_build(tmp_path, monkeypatch):
    assert declared.header() == declared.header()  # deterministic (the build's digest hashes it)
    from mocosim.controllers.registry import LAWS

    extra = next(name for name in LAWS if name not in declared.NATIVE_UNITS["law"])  # a law with no C++
    monkeypatch.setitem(declared.NATIVE_UNITS, "law", declared.NATIVE_UNITS["law"] + (extra,))
    said = _build_fails(tmp_path)
    assert f"{extra} is listed native" in said and "no MOCOSIM_IMPLEMENTS" in said, said


def test_the_header_is_the_declarations_and_python_owns_the_list():
    """declared.hpp lists every native unit with its variables in declaration order, the variable
    names the C++ reads by (no string lookups left in the C++ laws), n_chi as the laws give it;
    NATIVE_BLOCKS is NATIVE_UNITS (no C++ source is parsed by Python)."""
    from mocosim.controllers.registry import KINDS

    text = declared.header()
    for kind, names in declared.NATIVE_UNITS.items():
        for name in names:
            cls = KINDS[kind][name]
            vars_ = ", ".join(f"Var::{v}" for v in declared.declared_names(cls))
            assert f'name = "{name}"; static constexpr int size = {len(declared.declared_names(cls))}; ' \
                   f"static constexpr Var vars[{len(declared.declared_names(cls))}] = {{{vars_}}}" in text
            a, b = cls.n_chi(2) - cls.n_chi(1), 2 * cls.n_chi(1) - cls.n_chi(2)
            assert (f"case {name.upper()}: return {a} * n + {b};" in text) is ((a, b) != (0, 0))
    assert native.NATIVE_BLOCKS == {k: v for k, v in declared.NATIVE_UNITS.items() if k != "plant"}
    for source in ("blocks.cpp", "laws.cpp", "adaptive.cpp", "task.cpp"):
        code = (HERE / source).read_text()
        assert not re.search(r'\b(vec|at|full)\("', code), source  # every variable by its generated name
    src = Path(native.__file__).read_text()
    assert '"blocks.cpp").read_text' not in src and "re.findall" not in src


def test_the_header_and_the_librarys_version_are_remembered_only_while_what_they_read_is_unchanged(tmp_path,
                                                                                                    monkeypatch):
    """Each run asks for the header and each library's digest (to find the built library): a
    process remembers them, and makes them again when a declaration, a source's bytes (its size
    kept) or declared.hpp's text changes; a remembered digest is the one made from scratch."""
    import shutil

    before = declared.header()
    monkeypatch.setattr(PDGravity, "params", PDGravity.params + (Param("zeta", 1.0, "n", "1", "a new gain"),))
    changed = declared.header()
    assert changed != before and "Var::zeta" in changed
    monkeypatch.undo()
    assert declared.header() == before
    src = tmp_path / "native"
    shutil.copytree(HERE, src)
    monkeypatch.setattr(native, "HERE", src)
    sources = (src / "plant.cpp",)

    def fresh(text):
        monkeypatch.setattr(native, "_DIGESTS", {})
        return native._digest("plant", sources, text)

    first = native._digest("plant", sources, before)
    assert native._digest("plant", sources, before) == first == fresh(before)
    hpp = sorted(src.glob("*.hpp"))[0]
    data = bytearray(hpp.read_bytes())
    data[-2] = ord("x") if data[-2] != ord("x") else ord("y")  # one byte: the same size
    hpp.write_bytes(bytes(data))
    second = native._digest("plant", sources, before)
    assert second != first and second == fresh(before)
    assert native._digest("plant", sources, changed) not in (first, second)
