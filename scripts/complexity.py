"""`make test`'s complexity gate: the cyclomatic complexity (radon) of every function and method
of the package: none above MAX, at most MAX_HIGH above HIGH. Exit 1 with the offenders, else 0.

    python scripts/complexity.py [PATH ...]   (default: controllers fmus pipeline)
"""
from __future__ import annotations

import sys
from pathlib import Path

from radon.complexity import cc_visit

MAX = 25       # no function above this
HIGH = 15      # a long, branchy function: at most MAX_HIGH of them
MAX_HIGH = 10
ROOT = Path(__file__).resolve().parent.parent


def functions(paths: list[Path]) -> list[tuple[int, str]]:
    """(complexity, file:line name) of every function and method under `paths`."""
    out = []
    for path in paths:
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            for b in cc_visit(f.read_text()):
                if hasattr(b, "methods"):  # a class: its methods come as functions of their own
                    continue
                name = f"{b.classname}.{b.name}" if b.classname else b.name
                out.append((b.complexity, f"{f.relative_to(ROOT) if f.is_relative_to(ROOT) else f}:{b.lineno} {name}"))
    return out


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or [ROOT / p for p in ("controllers", "fmus", "pipeline")]
    found = functions(paths)
    over = sorted((c, w) for c, w in found if c > MAX)
    high = sorted(((c, w) for c, w in found if c > HIGH), reverse=True)
    for c, w in over:
        print(f"complexity {c} > {MAX}: {w}", file=sys.stderr)
    if len(high) > MAX_HIGH:
        print(f"{len(high)} functions above complexity {HIGH} (at most {MAX_HIGH}):", file=sys.stderr)
        for c, w in high:
            print(f"  {c}  {w}", file=sys.stderr)
    return 1 if over or len(high) > MAX_HIGH else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
