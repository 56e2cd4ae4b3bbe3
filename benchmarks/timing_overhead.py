"""What a timing model costs per step of the recorded loop.

The shipped panda computed-torque scenario (native units, recorded to MCAP), run back to back,
interleaved, best of --repeat each, its actuator line:

  fixed_fractional   latency 2.5 ms, fixed: each step split at the torque's arrival (the master's
                     Python loop, as every timed line runs)
  timed_same         a timing model whose draws give the same arrivals: uniform on [2.5 ms, 2.5 ms]
                     with Bernoulli losses of probability 1e-12 (both streams drawn for every sample,
                     every draw recorded on /timing/actuator, the newest-by-send-time rule): the cost
                     of the timing machinery alone, the plant's work being the same
  uniform_loss       a delay uniform in [1, 4] ms drawn per sample, 2 % of the samples lost
  trace              a recorded trace of delays replayed (the same range)
  fixed_whole        latency 3 ms, whole periods: the compiled loop (what a timed line gives up)

A step split in two costs the plant a second integration, so uniform_loss and trace (fewer splits:
some samples overtake others, or arrive at an instant) are not the measure of the machinery;
timed_same is (target: at most 1.10 x fixed_fractional). It prints microseconds per step and the
ratios, measured in one run, and writes a JSON record.

    python benchmarks/timing_overhead.py [--repeat 3] [--duration 5] [--json benchmarks/timing_overhead.json]
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    "fixed_fractional": ["latency.actuator=2.5ms"],
    "timed_same": ["latency.actuator={dist: uniform, low: 2.5ms, high: 2.5ms}", "latency.loss.actuator=1e-12"],
    "uniform_loss": ["latency.actuator={dist: uniform, low: 1ms, high: 4ms}", "latency.loss.actuator=0.02"],
    "trace": ["latency.actuator={dist: trace, trace: [1.2ms, 3.7ms, 2.2ms, 1ms, 3.1ms, 2.6ms, 4ms, 1.9ms]}"],
    "fixed_whole": ["latency.actuator=3ms"],
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "timing_overhead.json"))
    args = ap.parse_args(argv)

    from mocosim.pipeline.cosim.system import default_cache_dir
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    cache = default_cache_dir()
    scen = ROOT / "scenarios" / "panda_computed_torque.yaml"
    base = [f"duration={args.duration}", "backend=native", "checks={}"]
    scenarios = {name: Scenario.load(scen, base + sets) for name, sets in CASES.items()}
    tmp = Path(tempfile.mkdtemp(prefix="mocosim-timing-"))
    steps = scenarios["fixed_whole"].typed.duration // scenarios["fixed_whole"].typed.period
    best = {name: float("inf") for name in CASES}
    for r in range(args.repeat + 1):  # the first round warms the cache (FMUs built once)
        for name, sc in scenarios.items():
            t0 = time.perf_counter()
            _, res = run_scenario(sc, tmp / f"{name}{r}", cache_dir=cache)
            wall = time.perf_counter() - t0
            if not res.completed:
                raise SystemExit(f"{name}: {res.status}: {res.reason}")
            if r:
                best[name] = min(best[name], wall)
    us = {name: 1e6 * w / steps for name, w in best.items()}
    ratio = {name: us[name] / us["fixed_fractional"] for name in us}
    for name in CASES:
        print(f"{name:18s} {us[name]:8.2f} us/step  {ratio[name]:5.3f} x fixed_fractional  "
              f"{us[name] / us['fixed_whole']:5.3f} x fixed_whole")
    worst = ratio["timed_same"]
    print(f"the timing machinery: {worst:.3f} x the fixed fractional latency per step (target <= 1.10)")
    Path(args.json).write_text(json.dumps({"steps": steps, "repeat": args.repeat, "us_per_step": us,
                                           "ratio_to_fixed_fractional": ratio}, indent=1) + "\n")
    return 0 if worst <= 1.10 else 1


if __name__ == "__main__":
    raise SystemExit(main())
