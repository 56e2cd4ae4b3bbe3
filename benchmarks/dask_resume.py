"""A large sweep on a Dask cluster that loses a worker and its client part way, and is resumed:
every run done once in the results store, no finished run run again.

A `dask scheduler` and two `dask worker` processes (tests/dask_cluster.py); `mocosim batch --scheduler`
as its own process over N runs of `--duration` seconds (PD + gravity on the panda, omega and the
actuator latency drawn, `record: metrics`). When 30 % of the runs are done one worker is killed
(SIGKILL; another one joins, as a restarted machine would); at 60 % the client is killed (SIGKILL),
then started again and left to finish. Checked at the end: the store (DIR/results) holds every run
exactly once, each with its verdicts and metrics, none crashed; every run whose summary was written
before the client died was not run again (its summary untouched).

    python benchmarks/dask_resume.py [--runs 10000] [--duration 0.2] [--short]

Prints the runs/s over the whole sweep and how many runs were in flight at the kills (run again).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml"
MOCOSIM = Path(sys.executable).parent / "mocosim"


def _summaries(out: Path) -> dict[str, int]:
    """The runs' summaries written so far: file -> mtime [ns]."""
    out_ = {}
    for p in out.glob("*.json"):
        with contextlib.suppress(FileNotFoundError):
            out_[p.name] = p.stat().st_mtime_ns
    return out_


def _client(batch: Path, out: Path, address: str) -> subprocess.Popen:
    return subprocess.Popen([str(MOCOSIM), "batch", str(batch), "-o", str(out), "-q", "--scheduler", address],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def _wait_for(out: Path, count: int, client: subprocess.Popen) -> None:
    while len(_summaries(out)) < count:
        if client.poll() is not None:
            raise SystemExit(f"the client ended before {count} runs: {client.stderr.read().decode()[-2000:]}")
        time.sleep(0.05)


def resume(runs: int, duration: float) -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    import dask_cluster as DC

    from mocosim.pipeline.batch.store import ResultStore

    doc = {"base": str(BASE), "set": {"duration": duration, "checks": {"converges": False}}, "record": "metrics",
           "sweep": {"random": {"count": runs, "seed": 5, "params": {
               "controller.omega": {"uniform": [8, 30]}, "latency.actuator": {"choice": ["0ms", "1ms", "3ms"]}}}}}
    procs: list = []
    with tempfile.TemporaryDirectory(prefix="mocosim-dask-resume-") as tmp:
        batch, out = Path(tmp) / "sweep.yaml", Path(tmp) / "out"
        batch.write_text(yaml.safe_dump(doc))
        with DC.dask_cluster(2, procs=procs) as address:
            t0 = time.perf_counter()
            client = _client(batch, out, address)
            _wait_for(out, int(0.3 * runs), client)
            os.killpg(procs[1].pid, signal.SIGKILL)  # a worker, mid-run
            procs.append(subprocess.Popen(DC.WORKER_ARGS + ["--name", "w-again"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
            _wait_for(out, int(0.6 * runs), client)
            os.killpg(client.pid, signal.SIGKILL)  # the client
            client.wait()
            before = _summaries(out)
            client = _client(batch, out, address)
            code = client.wait()
            wall = time.perf_counter() - t0
            if code not in (0, 1):
                raise SystemExit(f"the resumed client failed ({code}): {client.stderr.read().decode()[-2000:]}")
        rows = ResultStore(out).rows()
        ids = [r["id"] for r in rows]
        after = _summaries(out)
        report = {"runs": runs, "duration_s": duration, "wall_s": round(wall, 1), "runs_per_s": round(runs / wall, 2),
                  "summaries_before_the_client_died": len(before),
                  "in_store": len(ids), "distinct_in_store": len(set(ids)),
                  "crashed": sum(r["status"] == "crashed" for r in rows),
                  "without_verdicts": sum(not any(k.startswith("check.") and v for k, v in r.items()) for r in rows),
                  "finished_runs_run_again": sum(after.get(k) != v for k, v in before.items()),
                  "logs_kept": len(list(out.glob("*.mcap")))}
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=0.2)
    ap.add_argument("--short", action="store_true", help="CI's sanity check: 60 runs of 0.05 s")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "dask_resume.json"))
    args = ap.parse_args(argv)
    runs, duration = (60, 0.05) if args.short else (args.runs, args.duration)
    r = resume(runs, duration)
    ok = (r["in_store"] == r["distinct_in_store"] == runs and r["crashed"] == 0 and r["without_verdicts"] == 0
          and r["finished_runs_run_again"] == 0 and r["logs_kept"] == 0 and r["summaries_before_the_client_died"] < runs)
    print(f"{runs} runs of {duration:g} s on a Dask cluster of 2 workers, a worker and the client killed part way: "
          f"{r['runs_per_s']} runs/s; in the store {r['in_store']} rows, {r['distinct_in_store']} runs, "
          f"{r['crashed']} crashed; finished before the client died {r['summaries_before_the_client_died']}, run again "
          f"{r['finished_runs_run_again']}: {'every run once' if ok else 'FAILED'}")
    if not args.short:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
