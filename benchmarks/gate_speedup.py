"""The CI gate's speed-up: `mocosim gate scenarios/suite.yaml` with -j 1 and -j 2, each a whole
process as CI runs it, interleaved (best of --repeat each), the native units built beforehand.

    python benchmarks/gate_speedup.py [--repeat 2] [--json benchmarks/gate_speedup.json]

Prints both wall times and -j 2 / -j 1 (the target on two cores: at most 0.5), and the same ratio for two
independent CPU-bound processes (machine_scaling): what this machine's two cores allow.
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


SPIN = "x = 0\nfor i in range(%d): x += i * i\n"  # pure CPU work, no I/O, no shared memory


def machine_scaling(loops: int = 20_000_000, repeat: int = 2) -> float:
    """This machine's own -j 2 / -j 1: the wall time of two independent CPU-bound processes side by
    side against one after the other (best of `repeat` each). On two cores that scale perfectly it
    is 0.5; the gate's ratio cannot be lower, save for noise."""
    cmd = [sys.executable, "-c", SPIN % loops]
    one, two = float("inf"), float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True)
        subprocess.run(cmd, check=True)
        one = min(one, time.perf_counter() - t)
        t = time.perf_counter()
        procs = [subprocess.Popen(cmd) for _ in range(2)]
        for pr in procs:
            pr.wait()
        two = min(two, time.perf_counter() - t)
    return two / one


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
              "j2_over_j1": round(best[2] / best[1], 3), "cores": os.cpu_count(),
              "machine_j2_over_j1": round(machine_scaling(), 3)}
    print(f"gate -j 1 {report['j1_s']} s, -j 2 {report['j2_s']} s: -j 2 / -j 1 = {report['j2_over_j1']} "
          f"(two independent CPU-bound processes here: {report['machine_j2_over_j1']})")
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
