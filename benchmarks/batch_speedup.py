"""Batch speed-up on this machine: the same sweep with -j 1 and -j 2, back to back.

    python benchmarks/batch_speedup.py [--runs 8] [--duration 3]
Prints both wall times and their ratio (the target on two cores: >= 1.7).
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "batch_speedup.json"))
    args = ap.parse_args(argv)
    from mocosim.pipeline.batch.batch import run_batch
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.cosim.system import default_cache_dir

    scen = ROOT / "scenarios" / "panda_computed_torque.yaml"
    Scenario.load(scen).to_system(default_cache_dir())  # FMUs built before timing
    with tempfile.TemporaryDirectory() as tmp:
        batch = Path(tmp) / "batch.yaml"
        batch.write_text(yaml.safe_dump({"base": str(scen), "set": {"duration": args.duration},
                                         "sweep": {"grid": {"controller.omega": list(range(10, 10 + args.runs))}}}))
        times = {}
        for j in (1, 2):
            t = time.perf_counter()
            _, jobs, summaries = run_batch(batch, Path(tmp) / f"j{j}", n_jobs=j, quiet=True)
            times[j] = time.perf_counter() - t
            assert len(summaries) == len(jobs) == args.runs
    ratio = times[1] / times[2]
    print(f"{args.runs} runs of {args.duration:g} s: -j 1 {times[1]:.1f} s, -j 2 {times[2]:.1f} s, "
          f"speed-up {ratio:.2f}x on {os.cpu_count()} cores")
    Path(args.json).write_text(json.dumps({"runs": args.runs, "duration_s": args.duration, "j1_s": round(times[1], 2),
                                           "j2_s": round(times[2], 2), "speedup": round(ratio, 3),
                                           "cores": os.cpu_count()}, indent=2) + "\n")


if __name__ == "__main__":
    main()
