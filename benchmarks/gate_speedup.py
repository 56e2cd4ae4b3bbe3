"""The CI gate's speed-up: `mocosim gate scenarios/suite.yaml` with -j 1 and -j 2, each a whole
process as CI runs it, interleaved (best of --repeat each), the native units built beforehand.

    python benchmarks/gate_speedup.py [--repeat 2] [--json benchmarks/gate_speedup.json]

Prints both wall times and -j 2 / -j 1 (the target on two cores: at most 0.5).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "scenarios" / "suite.yaml"


def gate_seconds(jobs: int, out: Path) -> float:
    """Wall time of one gate process with `jobs` workers (it must pass)."""
    mocosim = Path(sys.executable).parent / "mocosim"
    t = time.perf_counter()
    r = subprocess.run([str(mocosim), "gate", str(SUITE), "-j", str(jobs), "-o", str(out)], capture_output=True,
                       text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"the gate failed (-j {jobs}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "gate_speedup.json"))
    args = ap.parse_args(argv)
    subprocess.run([str(Path(sys.executable).parent / "mocosim"), "build"], check=True)  # not timed
    best = {1: float("inf"), 2: float("inf")}
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.repeat):
            for jobs in (1, 2):
                best[jobs] = min(best[jobs], gate_seconds(jobs, Path(d) / f"j{jobs}-{k}"))
    report = {"suite": "scenarios/suite.yaml", "j1_s": round(best[1], 1), "j2_s": round(best[2], 1),
              "j2_over_j1": round(best[2] / best[1], 3), "cores": os.cpu_count()}
    print(f"gate -j 1 {report['j1_s']} s, -j 2 {report['j2_s']} s: -j 2 / -j 1 = {report['j2_over_j1']}")
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
