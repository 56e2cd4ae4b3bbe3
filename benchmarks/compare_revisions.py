"""The same recorded run under two revisions of the code, interleaved in one invocation: the
ratio of their best wall times (this machine is shared: absolute times drift, a ratio measured
side by side holds). Each revision is checked out into a temporary worktree and imported from
its installed layout (scripts/layout.py), everything else (the venv, the FMU cache) shared.

    python benchmarks/compare_revisions.py OLD NEW [--scenario S] [--set K=V ...] [--rounds 3]

e.g. `python benchmarks/compare_revisions.py 30eb9c2 HEAD --set duration=2s` (Python units) or
`... --set duration=10s --set backend=native` (the native loop). `--validate`: the validation of one
run's log is timed instead (`mocosim validate`'s work: the log read, the checks).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

ONE_RUN = r'''
import sys, tempfile, time
from pathlib import Path
try:
    from mocosim.pipeline.scenario.expand import Scenario
except ImportError:                      # revisions before pipeline/ was grouped by role
    from mocosim.pipeline.scenario import Scenario
from mocosim.pipeline.run import run_scenario
sc = Scenario.load(Path(sys.argv[1]), sys.argv[3:])
cache = Path(sys.argv[2])
with tempfile.TemporaryDirectory() as d:
    log, _ = run_scenario(sc, Path(d), cache_dir=cache)  # builds (or takes from the cache) the FMUs
    best = float("inf")
    for k in range(5):
        t = time.perf_counter()
        run_scenario(sc, Path(d) / str(k), cache_dir=cache)
        best = min(best, time.perf_counter() - t)
import mocosim
print(mocosim.__file__, best)
'''

ONE_VALIDATION = ONE_RUN.replace(
    "        run_scenario(sc, Path(d) / str(k), cache_dir=cache)", "        validate_log(log)").replace(
    "from mocosim.pipeline.run import run_scenario",
    "from mocosim.pipeline.run import run_scenario\nfrom mocosim.pipeline.validation.validate import validate_log")


def layout(rev: str, tmp: Path) -> Path:
    tree = tmp / f"tree-{rev}"
    subprocess.run(["git", "worktree", "add", "--detach", "-q", str(tree), rev], cwd=ROOT, check=True)
    dest = tmp / f"layout-{rev}"
    subprocess.run([sys.executable, str(tree / "scripts" / "layout.py"), str(dest)], check=True,
                   capture_output=True)
    return dest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "panda_passivity.yaml"))
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--validate", action="store_true", help="time the validation of a run's log instead")
    args = ap.parse_args()
    code = ONE_VALIDATION if args.validate else ONE_RUN
    scenario = str(Path(args.scenario).resolve())
    cache = Path(os.environ.get("MOCOSIM_CACHE", Path.home() / ".cache" / "mocosim"))
    with tempfile.TemporaryDirectory(prefix="mocosim-revs-") as tmp:
        tmp = Path(tmp)
        try:
            paths = {rev: layout(rev, tmp) for rev in (args.old, args.new)}
            best = {rev: float("inf") for rev in paths}
            for _ in range(args.rounds):
                for rev, path in paths.items():
                    out = subprocess.run([sys.executable, "-c", code, scenario, str(cache), *args.sets],
                                         capture_output=True, text=True, check=True, cwd=tmp,
                                         env={**os.environ, "PYTHONPATH": str(path), "MOCOSIM_CLEAN_EXIT": "0"})
                    where, took = out.stdout.split()[-2:]
                    if not where.startswith(str(path)):  # (from the repository's root, -c finds its mocosim/ first)
                        raise SystemExit(f"revision {rev} imported mocosim from {where}, not from its layout {path}")
                    best[rev] = min(best[rev], float(took))
        finally:
            for rev in (args.old, args.new):
                subprocess.run(["git", "worktree", "remove", "--force", str(tmp / f"tree-{rev}")], cwd=ROOT,
                               capture_output=True)
    for rev, t in best.items():
        print(f"{rev:>12s}  best {t:.3f} s")
    print(f"ratio {args.new} / {args.old}: {best[args.new] / best[args.old]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
