"""The complexity gate `make test` runs (scripts/complexity.py, radon's cyclomatic complexity):
it fails on one function above 25 and on an eleventh function above 15, at the boundary, and
counts a method once."""
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "complexity.py"


def _function(name: str, branches: int, indent: str = "") -> str:
    """A function of complexity 1 + branches (one `if` each)."""
    body = "".join(f"{indent}    if x == {k}:\n{indent}        return {k}\n" for k in range(branches))
    return f"{indent}def {name}(x):\n{body}{indent}    return -1\n"


def _gate(tmp_path, source: str) -> subprocess.CompletedProcess:
    f = tmp_path / "mod.py"
    f.write_text(source)
    return subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True, timeout=120)


def test_one_function_above_25_fails_and_25_passes(tmp_path):
    assert _gate(tmp_path, _function("f", 24)).returncode == 0  # complexity 25
    r = _gate(tmp_path, _function("f", 25))  # 26
    assert r.returncode == 1 and "complexity 26 > 25" in r.stderr and "mod.py:1 f" in r.stderr


def test_an_eleventh_function_above_15_fails(tmp_path):
    ten = "".join(_function(f"f{k}", 15) for k in range(10))  # ten of complexity 16
    assert _gate(tmp_path, ten + _function("g", 14)).returncode == 0  # (15: not above)
    r = _gate(tmp_path, ten + _function("g", 15))
    assert r.returncode == 1 and "11 functions above complexity 15" in r.stderr


def test_a_method_counts_once(tmp_path):
    methods = "class A:\n" + "".join(_function(f"m{k}", 15, "    ") for k in range(10))
    assert _gate(tmp_path, methods).returncode == 0
    r = _gate(tmp_path, methods + _function("g", 15))
    assert r.returncode == 1 and "A.m0" in r.stderr
