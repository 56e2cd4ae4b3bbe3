"""Name the code of verdicts recorded before the mutation records kept hashes, where git shows it.

    python scripts/mutation_hashes.py RUN_DIR RECORD [--dry-run]

A record's verdicts of a function without a hash (benchmarks/mutation/<area>.json, from runs before
scripts/mutation_report.py recorded mutmut's hash of each function) may be of an earlier version of
that function, whose mutants mutmut numbered otherwise. Each checked verdict was set by a run of
the code of a commit the record's history in git names (the version where the verdict took its value,
the commits that version added). A function whose source is the same at those commits of its verdicts
and at every later commit that changed its module, up to HEAD, has had one code since its verdicts
were measured: they are of the code as it is, and it gets the hash that RUN_DIR (the area's copy of
HEAD's code, its mutmut .meta files) gives it. The others stay without one, and are
listed: those are the functions an area run from one commit, or a run of their mutants, settles.
("+changes" in a record's commit: uncommitted changes on that commit were mutated; the later commits
that changed the module hold what was committed of them.)
"""
from __future__ import annotations

import ast
import functools
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mutation_report as R  # noqa: E402


def functions(source: str) -> dict[str, str]:
    """mutmut's name of each function of a module (x_f, xǁClassǁmethod) -> its source text."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return {}
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[f"x_{node.name}"] = ast.get_source_segment(source, node) or ""
        elif isinstance(node, ast.ClassDef):
            for m in node.body:
                if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[f"xǁ{node.name}ǁ{m.name}"] = ast.get_source_segment(source, m) or ""
    return out


def _git(repo: Path, *args: str) -> str | None:
    got = subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True)
    return got.stdout if got.returncode == 0 else None


@functools.lru_cache(maxsize=None)
def _functions_at(repo: Path, commit: str, path: str) -> dict[str, str] | None:
    """functions() of a module at a commit (None where the module was not there), read once: the
    functions of one module ask for the same commits."""
    text = _git(repo, "show", f"{commit}:{path}")
    return None if text is None else functions(text)


@functools.lru_cache(maxsize=None)
def _age(repo: Path, commit: str) -> int | None:
    got = _git(repo, "rev-list", "--count", commit.removesuffix("+changes"))
    return int(got) if got else None


def measured_at(repo: Path, record_path: Path, record: dict) -> dict[str, list[str]]:
    """Each checked verdict's name -> the commits whose code the run that set it may have measured: from the
    record's history in git (and the file as it is), the version where the verdict took its present value,
    and of that version's commits those it added to the one before (all of them for the record's first
    version, or where it added none: the run's commit was listed already)."""
    try:
        rel = str(record_path.resolve().relative_to(repo.resolve()))
    except ValueError:  # a record outside the repository: no history, its commits are all it says
        rel = None
    versions = [record]
    for h in (_git(repo, "log", "--format=%h", "--", rel) or "").split() if rel else ():
        text = _git(repo, "show", f"{h}:{rel}")
        if text is not None:
            versions.append(json.loads(text))
    out = {}
    for name, value in record["status"].items():
        if value == "not checked":
            continue
        i = 0
        while i + 1 < len(versions) and versions[i + 1]["status"].get(name) == value:
            i += 1
        here = versions[i]["commit"].split()
        added = [c for c in here if i + 1 < len(versions) and c not in versions[i + 1]["commit"].split()]
        out[name] = added or here
    return out


def unchanged(repo: Path, where: Path, function: str, since: set[str]) -> bool:
    """Whether `function` (a record's short name: module.x_f) has one source at each commit of `since` (the
    code its verdicts' runs measured, where its module exists), at every later commit that changed the
    module, at HEAD and in the area's copy `where` (whose hash it is given)."""
    module, _, name = function.partition(".x")
    name = "x" + name
    path = "mocosim/" + module.replace(".", "/") + ".py"
    if not (repo / path).is_file():  # the installed layout's path: the repository's is without mocosim/
        path = module.replace(".", "/") + ".py"
    head = functions((repo / path).read_text()) if (repo / path).is_file() else {}
    copy = where / "mocosim" / (module.replace(".", "/") + ".py")
    if name not in head or not copy.is_file() or functions(copy.read_text()).get(name) != head[name]:
        return False
    commits = [c.removesuffix("+changes") for c in sorted(since)]
    ages = [_age(repo, c) for c in commits]
    if not commits or None in ages:  # a commit git does not know: its code cannot be read
        return False
    first = commits[ages.index(min(a for a in ages if a is not None))]
    later = (_git(repo, "log", "--format=%h", f"{first}..HEAD", "--", path) or "").split()
    for c in dict.fromkeys(commits + later):
        at = _functions_at(repo, c, path)
        if at is None:
            continue  # the module was not there (it was split off later): no verdict of it from that run
        if at.get(name) != head[name]:
            return False
    return True


def main(argv: list[str]) -> int:
    args = [a for a in argv if a != "--dry-run"]
    if len(args) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    where, out = Path(args[0]), Path(args[1])
    repo = Path(__file__).resolve().parent.parent
    rec = json.loads(out.read_text())
    current = R.code_hashes(where)
    hashes = dict(rec.get("hash", {}))
    unknown = sorted({R.function_of(n) for n, s in rec["status"].items() if s != "not checked"} - set(hashes))
    settled, left = [], []
    since: dict[str, set[str]] = {}
    for n, commits in measured_at(repo, out, rec).items():
        since.setdefault(R.function_of(n), set()).update(commits)
    for f in unknown:
        (settled if f in current and unchanged(repo, where, f, since.get(f, set())) else left).append(f)
    hashes.update({f: current[f] for f in settled})
    count = {f: sum(1 for n, s in rec["status"].items() if s != "not checked" and R.function_of(n) == f) for f in left}
    print(f"{len(settled)} functions kept one code since their verdicts were measured (hash given); {len(left)} changed "
          f"({sum(count.values())} verdicts of possibly earlier code):")
    for f in sorted(left, key=lambda f: -count[f]):
        print(f"  {count[f]:5d} {f}")
    if "--dry-run" not in argv:
        rec["hash"] = dict(sorted(hashes.items()))
        out.write_text(json.dumps(rec, indent=0, ensure_ascii=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
