"""The installed layout of the package, built from the repository's folders: DEST/mocosim/ with
__init__.py, controllers/, fmus/ and pipeline/ (copies, __pycache__ left out; a file is copied
only when it changed, so its modification time stays and mutmut's incremental runs keep their
results). Tools that find modules by walking folders need it: import-linter (`make test`) and
mutmut (`make mutate`), whose mutant names come from file paths (mocosim/pipeline/cosim/master.py ->
mocosim.pipeline.cosim.master, the name the modules are imported under).

    python scripts/layout.py DEST                 the package only
    python scripts/layout.py DEST --mutation AREA the package, the tests and what they read, and a
                                                  pyproject.toml whose [tool.mutmut] is that area's of
                                                  [[tool.mocosim.mutation]], paths into the copies
"""
from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = {"mocosim": "mocosim", "mocosim/controllers": "controllers", "mocosim/fmus": "fmus",
           "mocosim/pipeline": "pipeline"}
FOR_TESTS = ("tests", "scenarios", "examples", "docs", "README.md", "LICENSE")


def _sync(src: Path, dst: Path) -> set[Path]:
    """Copy src into dst (a file or a tree), skipping unchanged files; the paths written or kept."""
    kept = set()
    files = [src] if src.is_file() else [f for f in src.rglob("*") if f.is_file() and "__pycache__" not in f.parts]
    for f in files:
        target = dst if src.is_file() else dst / f.relative_to(src)
        kept.add(target)
        if target.is_file() and target.stat().st_size == f.stat().st_size and target.read_bytes() == f.read_bytes():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
    return kept


def installed(module: str) -> str:
    """A module's path in the installed layout: pipeline/cosim/plan.py -> mocosim/pipeline/cosim/plan.py."""
    return re.sub(r"^(pipeline|controllers|fmus)/", r"mocosim/\1/", module)


def build(dest: Path, area: str | None = None) -> None:
    dest = Path(dest)
    kept = set()
    for to, frm in PACKAGE.items():
        if to == "mocosim":
            kept |= _sync(ROOT / "mocosim" / "__init__.py", dest / "mocosim" / "__init__.py")
        else:
            kept |= _sync(ROOT / frm, dest / to)
    if area is not None:
        for name in FOR_TESTS:
            kept |= _sync(ROOT / name, dest / name)
        kept.add(dest / "pyproject.toml")
        config = mutation_config((ROOT / "pyproject.toml").read_text(), area)
        if not (dest / "pyproject.toml").is_file() or (dest / "pyproject.toml").read_text() != config:
            (dest / "pyproject.toml").write_text(config)  # rewritten only when it changes: mutmut resets its verdicts then
        (dest / "COMMIT").write_text(_commit() + "\n")  # what the report measures
    for f in list((dest / "mocosim").rglob("*")):  # a module removed from the repository goes here too
        if f.is_file() and f not in kept and "__pycache__" not in f.parts:
            f.unlink()


def _commit() -> str:
    """The repository's commit, with "+changes" when the working tree differs from it."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    head = git("rev-parse", "--short", "HEAD") or "unknown"
    return head + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def areas(pyproject: str) -> dict[str, dict]:
    """The mutation areas of pyproject.toml: name -> {modules, tests}."""
    import tomllib

    return {a["area"]: a for a in tomllib.loads(pyproject)["tool"]["mocosim"]["mutation"]}


def _toml_list(items) -> str:
    return "[" + ", ".join(f'"{x}"' for x in items) + "]"


def mutation_config(pyproject: str, area: str) -> str:
    """A pyproject.toml for mutmut in the installed layout: the area's modules and tests as its
    [tool.mutmut] (paths into the package), and the project's pytest options."""
    known = areas(pyproject)
    if area not in known:
        raise SystemExit(f"unknown mutation area {area!r} (areas: {', '.join(known)})")
    a = known[area]
    table = "\n".join([
        "[tool.mutmut]",
        'source_paths = ["mocosim"]',
        "only_mutate = " + _toml_list(installed(m) for m in a["modules"]),
        'also_copy = ["scenarios", "examples", "docs", "README.md", "LICENSE"]',
        "pytest_add_cli_args_test_selection = " + _toml_list(a["tests"]),
    ])
    start = pyproject.index("[tool.pytest.ini_options]")
    end = pyproject.find("\n[", start + 1)
    return table + "\n\n" + pyproject[start:end].rstrip() + "\n"


if __name__ == "__main__":
    if len(sys.argv) not in (2, 4) or (len(sys.argv) == 4 and sys.argv[2] != "--mutation"):
        sys.exit("usage: python scripts/layout.py DEST [--mutation AREA]")
    build(Path(sys.argv[1]), area=sys.argv[3] if len(sys.argv) == 4 else None)
