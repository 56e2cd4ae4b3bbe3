"""docs/mutation.md from the last `mutmut run` (make mutate): the score per module, and every
surviving mutant with its diff, marked equivalent where a rule below says why."""
from __future__ import annotations

import collections
import re
import subprocess
import sys

MUTMUT = [sys.executable, "-m", "mutmut"]

# a surviving mutant is equivalent (no input can tell it apart) when its change matches one of
# these, for the reason given
EQUIVALENT = [
    (re.compile(r"np\.asarray\((\w+), (None|)\)"), "the dtype of an array the callers pass as float64 anyway"),
    (re.compile(r"np\.broadcast_to\(np\.asarray\(tol, (None|)\)"), "the dtype of an array the callers pass as float64"),
]


def run(*args) -> str:
    return subprocess.run(MUTMUT + list(args), capture_output=True, text=True, check=False).stdout


def diff_of(name: str) -> str:
    lines = [ln for ln in run("show", name).splitlines() if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
    return "\n".join(lines[:4])


def main():
    rows = [ln.strip().split(": ") for ln in run("results", "--all", "true").splitlines() if ": " in ln]
    by_module = collections.defaultdict(collections.Counter)
    survivors = []
    for name, status in rows:
        module = name.split(".x_")[0]
        by_module[module][status] += 1
        if status in ("survived", "no tests"):
            survivors.append(name)
    out = ["# Mutation testing", "",
           "Produced by `make mutate` (mutmut over the modules in `pyproject.toml` `[tool.mutmut]`, with the tests",
           "listed there), then `python scripts/mutation_report.py > docs/mutation.md`.", "",
           "| module | mutants | killed | survived | equivalent | timeout | score (killed / non-equivalent) |",
           "|---|---|---|---|---|---|---|"]
    equivalent = {}
    for name in survivors:
        d = diff_of(name)
        for rx, why in EQUIVALENT:
            plus = "\n".join(ln for ln in d.splitlines() if ln.startswith("+"))
            if rx.search(plus):
                equivalent[name] = (d, why)
                break
        else:
            equivalent.setdefault(name, None)
    for module, c in sorted(by_module.items()):
        total = sum(c.values())
        eq = sum(1 for n, v in equivalent.items() if v and n.startswith(module + ".x_"))
        killed = c["killed"] + c["timeout"]  # a mutant that makes the tests hang is caught too
        score = killed / max(total - eq, 1)
        out.append(f"| `{module}` | {total} | {c['killed']} | {c['survived']} | {eq} | {c['timeout']} | {100 * score:.1f}% |")
    out += ["", "## Surviving mutants", ""]
    for name in survivors:
        v = equivalent.get(name)
        out += [f"### `{name}`" + (f" (equivalent: {v[1]})" if v else ""), "", "```diff", v[0] if v else diff_of(name),
                "```", ""]
    print("\n".join(out))


if __name__ == "__main__":
    main()
