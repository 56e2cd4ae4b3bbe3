"""Sweep runs per second per core against the loop's limit, on this machine (issue: short runs are
dominated by start-up). The same N runs of `duration` seconds (panda, computed torque, one gain each):

- sweep: `run_batch` with one local worker (-j 1): each run in its own forked process, recorded and
  validated, as `mocosim batch` does;
- limit: the same runs' loops back to back in this process (systems built and FMUs cached before,
  no recording, no validation): what the simulation alone costs;

and the same for a sweep of actuator latency (0 to 3 ms) x noise seed, whose runs validated in one
worker share one ideal sampled loop (pipeline/validation/ideal.py `shared`: it has neither).

    python benchmarks/sweep_rate.py [--runs 20] [--duration 1] [--short]

Prints both as runs/s and their ratio (the target: the sweep at >= 0.7 of the limit), and where a sweep's
run spends its time (start-up, simulation, recording, validation) measured in one warm process.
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
SCENARIO = ROOT / "scenarios" / "panda_computed_torque.yaml"


def _limit(grid: dict, duration: float, cache: Path) -> float:
    """Seconds for the runs' loops back to back in one process (no recording, no validation)."""
    import itertools

    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.scenario.expand import Scenario

    systems = [Scenario.load(SCENARIO, [f"duration={duration}"] + [f"{k}={v}" for k, v in zip(grid, values)])
               .to_system(cache) for values in itertools.product(*grid.values())]
    Master(systems[0], cache).run([])  # warm: descriptions read, libraries loaded
    t = time.perf_counter()
    for s in systems:
        assert Master(s, cache).run([]).completed
    return time.perf_counter() - t


def _phases(duration: float, cache: Path, tmp: Path) -> dict[str, float]:
    """One warm run's phases in this process [s]: the system, the recorded run, the validation."""
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.validation import ideal
    from mocosim.pipeline.validation.validate import validate_log

    out = {}
    for k in range(2):  # the second one is measured
        t0 = time.perf_counter()
        sc = Scenario.load(SCENARIO, [f"duration={duration}"])
        t1 = time.perf_counter()
        path, _ = run_scenario(sc, tmp / f"p{k}", cache_dir=cache)
        ideal._SHARED.clear()  # (the second run's ideal loop is the first's: a gain sweep's runs share none)
        t2 = time.perf_counter()
        validate_log(path)
        t3 = time.perf_counter()
        out = {"scenario_s": t1 - t0, "run_and_record_s": t2 - t1, "validate_s": t3 - t2}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--short", action="store_true", help="CI's sanity check: 4 runs")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "sweep_rate.json"))
    args = ap.parse_args(argv)
    runs = 4 if args.short else args.runs
    from mocosim.pipeline.batch.batch import run_batch
    from mocosim.pipeline.cosim.system import default_cache_dir

    cache = default_cache_dir()
    gains = {"controller.omega": [10 + k for k in range(runs)]}  # each run its own ideal loop
    # whole periods of latency x noise seeds: the runs of a worker share one ideal loop (it has neither)
    latencies = {"latency.actuator": ["0ms", "1ms", "2ms", "3ms"], "seed": list(range(1, max(2, runs // 4) + 1))}
    with tempfile.TemporaryDirectory() as tmp:
        limit_s, sweep_s = _sweep(run_batch, gains, args.duration, cache, Path(tmp) / "gains")
        lat_limit_s, lat_sweep_s = _sweep(run_batch, latencies, args.duration, cache, Path(tmp) / "latency")
        lat_runs = 4 * len(latencies["seed"])
        phases = _phases(args.duration, cache, Path(tmp))
    ratio, lat_ratio = limit_s / sweep_s, lat_limit_s / lat_sweep_s
    print(f"{runs} runs of {args.duration:g} s on one core: sweep {runs / sweep_s:.2f} runs/s, the loops alone "
          f"{runs / limit_s:.2f} runs/s: the sweep at {ratio:.2f} of the limit (target 0.7)")
    print(f"{lat_runs} runs of a latency x seed sweep (a worker's runs share the ideal loop): "
          f"{lat_runs / lat_sweep_s:.2f} runs/s against {lat_runs / lat_limit_s:.2f}: {lat_ratio:.2f} of the limit")
    print("one warm run: " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items())
          + f"; a sweep's run {sweep_s / runs:.3f} s")
    if not args.short:
        record = {"runs": runs, "duration_s": args.duration, "cores": os.cpu_count(),
                  "sweep_runs_per_s": round(runs / sweep_s, 3), "limit_runs_per_s": round(runs / limit_s, 3),
                  "ratio": round(ratio, 3), "sweep_run_s": round(sweep_s / runs, 3),
                  "latency": {"runs": lat_runs, "sweep_runs_per_s": round(lat_runs / lat_sweep_s, 3),
                              "limit_runs_per_s": round(lat_runs / lat_limit_s, 3), "ratio": round(lat_ratio, 3)},
                  **{k: round(v, 4) for k, v in phases.items()}}
        Path(args.json).write_text(json.dumps(record, indent=2) + chr(10))


def _sweep(run_batch, grid: dict, duration: float, cache: Path, out: Path) -> tuple[float, float]:
    """(the loops' limit, the sweep) in seconds for the runs of the grid (key -> values)."""
    limit_s = _limit(grid, duration, cache)
    out.mkdir(parents=True)
    batch = out / "batch.yaml"
    batch.write_text(yaml.safe_dump({"base": str(SCENARIO), "set": {"duration": duration},
                                     "sweep": {"grid": grid}}))
    t = time.perf_counter()
    _, jobs, summaries = run_batch(batch, out / "sweep", n_jobs=1, quiet=True)
    sweep_s = time.perf_counter() - t
    assert len(summaries) == len(jobs) and all(s["status"] == "completed" for s in summaries)
    return limit_s, sweep_s

if __name__ == "__main__":
    main()
