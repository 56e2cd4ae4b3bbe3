"""A sweep of short runs on a Dask cluster started the way users start one (`dask scheduler` and
two `dask worker` processes, tests/dask_cluster.py), through `mocosim batch --scheduler`, as a
whole process: runs per second, every run validated on its worker and its log sent back.

    python benchmarks/dask_sweep.py [--runs 200] [--json benchmarks/dask_sweep.json]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml"


def runs_per_s(runs: int = 200, workers: int = 2) -> dict:
    """Wall time and runs/s of a `runs`-run sweep (0.02 s each, each its own payload) on a fresh
    cluster of `workers`, from a cache without their FMUs."""
    sys.path.insert(0, str(ROOT / "tests"))
    from dask_cluster import dask_cluster

    from mocosim.pipeline.cosim.system import default_cache_dir

    doc = {"base": str(BASE), "set": {"duration": 0.02, "checks": {"converges": False}},
           "sweep": {"random": {"count": runs, "seed": 3, "params": {"plant.model.payload.mass": {"uniform": [0, 2]}}}}}
    with tempfile.TemporaryDirectory(prefix="mocosim-dask-bench-") as tmp:
        batch = Path(tmp) / "sweep.yaml"
        batch.write_text(yaml.safe_dump(doc))
        # a cache of its own holding only the native libraries: each run builds its plant FMU (a new
        # payload), as in a user's sweep
        (Path(tmp) / "cache").mkdir()
        if (Path(default_cache_dir()) / "native").is_dir():
            (Path(tmp) / "cache" / "native").symlink_to(Path(default_cache_dir()) / "native")
        cache = str(Path(tmp) / "cache")
        with dask_cluster(workers, env={"MOCOSIM_CACHE": cache}) as address:
            t = time.perf_counter()
            r = subprocess.run([str(Path(sys.executable).parent / "mocosim"), "batch", str(batch), "-o",
                                str(Path(tmp) / "out"), "-q", "--scheduler", address], capture_output=True, text=True,
                               env={**os.environ, "MOCOSIM_CACHE": cache})
            wall = time.perf_counter() - t
        if r.returncode != 0:
            raise SystemExit(f"the Dask sweep failed:\n{r.stderr[-2000:]}")
        rows = list(csv.DictReader(open(Path(tmp) / "out" / "summary.csv")))
        assert len(rows) == runs and all(row["status"] == "completed" for row in rows)
    return {"runs": runs, "workers": workers, "wall_s": round(wall, 2), "runs_per_s": round(runs / wall, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "dask_sweep.json"))
    args = ap.parse_args(argv)
    report = runs_per_s(args.runs)
    print(f"Dask sweep: {report['runs']} runs on {report['workers']} workers in {report['wall_s']} s, "
          f"{report['runs_per_s']} runs/s")
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
