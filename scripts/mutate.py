"""`make mutate`: mutmut over each mutation area of pyproject.toml ([[tool.mocosim.mutation]]), each
in its own installed layout build/mutation/<area> with the area's tests, then each area's record
(benchmarks/mutation/<area>.json) and the report of every recorded area in docs/mutation.md
(an area not run keeps its last record). Incremental: an area's second run re-checks only what changed.

    python scripts/mutate.py [AREA ...] [-- PATTERN ...]

AREA: some areas only (default: all); PATTERN: mutmut's mutant-name patterns (fnmatch), e.g.
`mocosim.pipeline.cosim.plan.*`. One FMU cache serves every mutant (build/mutation-fmus): the
FMUs load the mutated package, which picks the mutant to run from the environment, so a
content-addressed build is the same for all of them.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import layout  # noqa: E402

REPORT = ROOT / "scripts" / "mutation_report.py"
RECORDS = ROOT / "benchmarks" / "mutation"  # each area's verdicts, committed: the report outlives build/


def _code_hash(layout_dir: Path, mutated: list[str]) -> str:
    """The package's code but the area's modules, and the tests: what the area's recorded runs depend on."""
    skip = {layout_dir / "mocosim" / m for m in mutated}
    h = hashlib.sha256()
    for f in sorted([*(layout_dir / "mocosim").rglob("*"), *(layout_dir / "tests").rglob("*")]):
        if f.is_file() and f.suffix in {".py", ".cpp", ".hpp", ".c", ".yaml", ".xml", ".urdf"} and f not in skip:
            h.update(str(f.relative_to(layout_dir)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def repair(dest: Path, modules: list[str]) -> list[Path]:
    """mutmut's copies of the area's modules (dest/mutants/mocosim/...) that a run cut short left
    unusable (empty, or not Python): removed, so that mutmut writes them again; mutmut itself takes a
    copy newer than its source for a good one. The paths removed."""
    removed = []
    for m in modules:
        rel = layout.installed(m)
        copy, source = dest / "mutants" / rel, dest / rel
        if not copy.is_file() or not source.is_file():
            continue
        text = copy.read_bytes()
        try:
            compile(text, str(copy), "exec")
            broken = not text.strip() and bool(source.read_bytes().strip())
        except (SyntaxError, ValueError):
            broken = True
        if broken:
            copy.unlink()
            removed.append(copy)
    return removed


def _measured_since(dest: Path, began: float) -> bool:
    """Whether mutmut wrote a verdict in the area since `began` (a run stopped part way keeps those)."""
    return any(meta.stat().st_mtime >= began for meta in (dest / "mutants").rglob("*.meta"))


def main(argv: list[str]) -> int:
    names, patterns = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    known = layout.areas((ROOT / "pyproject.toml").read_text())
    unknown = [n for n in names if n not in known]
    if unknown:
        print(f"unknown mutation area {unknown[0]!r} (areas: {', '.join(known)})", file=sys.stderr)
        return 2
    mutmut = Path(sys.executable).parent / "mutmut"
    # the tests leave with os._exit (tests/conftest.py); mutmut runs them in its own process, which must go on
    env = {**os.environ, "MOCOSIM_CLEAN_EXIT": "0", "MOCOSIM_TEST_CACHE": str(ROOT / "build" / "mutation-fmus")}
    status = 0
    for name in names or list(known):
        dest = ROOT / "build" / "mutation" / name
        layout.build(dest, area=name)
        print(f"== mutation area {name}: {len(known[name]['modules'])} modules, {len(known[name]['tests'])} test "
              "files", flush=True)
        area_env = dict(env)
        if known[name].get("run_cache"):  # the area cannot change a simulation: its tests share the recorded runs
            runs = ROOT / "build" / "mutation-runs" / name
            code = _code_hash(dest, known[name]["modules"])
            for old in (runs.iterdir() if runs.is_dir() else ()):
                if old.name != code:  # logs of other simulation code
                    shutil.rmtree(old, ignore_errors=True)
            area_env["MOCOSIM_TEST_RUN_CACHE"] = str(runs / code)
        for path in repair(dest, known[name]["modules"]):
            print(f"   {path.relative_to(dest)}: left unusable by a run cut short; mutmut writes it again", flush=True)
        began = time.time()
        code = subprocess.run([str(mutmut), "run", *patterns], cwd=dest, env=area_env).returncode
        status |= code
        if not _measured_since(dest, began):  # (its clean test session failed, say): the record stays as it was
            print(f"   mutmut measured nothing in area {name} (exit code {code}): its record is left as it was",
                  flush=True)
            status |= 1
            continue
        subprocess.run([sys.executable, str(REPORT), "--record", str(dest), str(RECORDS / f"{name}.json")], check=True)
        # the hash of the code of verdicts from before records kept it, where git shows that code unchanged
        subprocess.run([sys.executable, str(ROOT / "scripts" / "mutation_hashes.py"), str(dest),
                        str(RECORDS / f"{name}.json")], check=True)
    records = [RECORDS / f"{a}.json" for a in known if (RECORDS / f"{a}.json").is_file()]
    report = subprocess.run([sys.executable, str(REPORT), *map(str, records)],
                            capture_output=True, text=True, check=True).stdout
    (ROOT / "docs" / "mutation.md").write_text(report)
    print("\n".join(report.splitlines()[:14]))
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
