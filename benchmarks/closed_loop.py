"""Closed-loop speed: panda, computed-torque tracking, 1 kHz, plant + trajectory + controller.

Runs, back to back in one process: the FMU loop with MCAP recording, the FMU loop without
recording, and the bare in-process loop of the same maths (pipeline/reference_loop.py).
Prints steps/s and the ratios measured in this run (absolute times drift on a shared machine)
and writes them to a JSON file.

    python benchmarks/closed_loop.py [--duration 10] [--short] [--json benchmarks/closed_loop.json]
"""
from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import os

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    ap.add_argument("--short", action="store_true", help="1 s simulated: a sanity check of the ratios' direction")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "closed_loop.json"))
    ap.add_argument("--no-scaling", action="store_true", help="skip the 60 s run (cost and memory vs duration)")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats of each loop (best kept)")
    args = ap.parse_args(argv)
    duration = 1.0 if args.short else args.duration

    from pipeline.master import Master
    from pipeline.reference_loop import run_in_process
    from pipeline.run import run_scenario
    from pipeline.scenario import Scenario, default_cache_dir

    scen = ROOT / "scenarios" / "panda_computed_torque.yaml"
    sc = Scenario.load(scen, [f"duration={duration}"])
    steps = sc.typed.duration // sc.typed.period
    cache = default_cache_dir()
    sc.to_system(cache)  # build the FMUs before timing

    native = Scenario.load(scen, [f"duration={duration}", "plant.backend=native"])
    has_native = "native" in str(native.to_system(cache).units[0].fmu)  # compiles it once (cached)
    drake = None
    import importlib.util

    if importlib.util.find_spec("pydrake") is not None:  # the Drake loop, when drake is installed
        import logging
        import sys

        logging.getLogger("drake").setLevel(logging.ERROR)
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from drake_loop import drake_steps_per_s

        tr = sc.resolved["trajectory"]
        drake = lambda: drake_steps_per_s(duration, sc.resolved["plant"]["q0"], tr["q_goal"],  # noqa: E731
                                          float(tr["t_start"]), float(tr["T"]),
                                          float(sc.resolved["controller"]["omega"][0]))

    def timed(fn):
        t = time.perf_counter()
        fn()
        return steps / (time.perf_counter() - t)

    def recorded(scenario):
        with tempfile.TemporaryDirectory() as tmp:
            _, res = run_scenario(scenario, log_path=Path(tmp) / "b.mcap", cache_dir=cache)
            assert res.completed, res.reason

    def unrecorded():
        assert Master(sc.to_system(cache), cache).run([]).completed

    loops = {"fmu_recorded": lambda: recorded(sc), "fmu_unrecorded": unrecorded,
             "in_process": lambda: run_in_process(sc)}
    if has_native:
        loops["fmu_native_plant_recorded"] = lambda: recorded(native)
    results = {k: 0.0 for k in loops}
    if drake:
        results["drake"] = 0.0
    # interleaved repeats, best of each: the ratios of one run then compare like with like
    for _ in range(1 if args.short else args.repeat):
        for name, fn in loops.items():
            results[name] = max(results[name], timed(fn))
        if drake:
            results["drake"] = max(results["drake"], drake())

    import resource

    from pipeline.validate import validate_log

    extra = {}
    with tempfile.TemporaryDirectory() as tmp:
        log, _ = run_scenario(sc, log_path=Path(tmp) / "v.mcap", cache_dir=cache)
        t = time.perf_counter()
        validate_log(log)
        extra["validate_s"] = round(time.perf_counter() - t, 3)
        extra["validated_log_s"] = duration
        if not (args.short or args.no_scaling):
            def per_step(seconds):
                s2 = Scenario.load(scen, [f"duration={seconds}"])
                t = time.perf_counter()
                run_scenario(s2, log_path=Path(tmp) / f"d{seconds}.mcap", cache_dir=cache)
                return (time.perf_counter() - t) / (s2.typed.duration // s2.typed.period)

            per_step_10 = per_step(10)  # back to back, the same way
            rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            per_step_60 = per_step(60)
            rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            extra["cost_per_step_60s_over_10s"] = round(per_step_60 / per_step_10, 3)
            extra["peak_rss_growth_MiB_for_60s_run"] = round((rss1 - rss0) / 1024, 1)

    report = {
        "loop": "panda computed torque, 1 kHz, plant+trajectory+controller",
        "simulated_s": duration,
        "steps": steps,
        "steps_per_s": {k: round(v, 1) for k, v in results.items()},
        "ratios": {
            "fmu_recorded / in_process": round(results["fmu_recorded"] / results["in_process"], 3),
            "fmu_unrecorded / in_process": round(results["fmu_unrecorded"] / results["in_process"], 3),
            "recording overhead": round(results["fmu_unrecorded"] / results["fmu_recorded"] - 1.0, 3),
            **({"fmu_recorded / drake": round(results["fmu_recorded"] / results["drake"], 3)}
               if "drake" in results else {}),
            **({"fmu_native_plant_recorded / fmu_recorded":
                round(results["fmu_native_plant_recorded"] / results["fmu_recorded"], 3)}
               if "fmu_native_plant_recorded" in results else {}),
            **({"fmu_native_plant_recorded / drake":
                round(results["fmu_native_plant_recorded"] / results["drake"], 3)}
               if "fmu_native_plant_recorded" in results and "drake" in results else {}),
        },
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        **extra,
    }
    for k, v in report["steps_per_s"].items():
        print(f"{k:<16} {v:>10.0f} steps/s")
    for k, v in report["ratios"].items():
        print(f"{k:<28} {v:>7.3f}")
    for k, v in extra.items():
        print(f"{k:<36} {v}")
    # a sanity check of the direction, not a timed test: the FMU loop cannot beat its own maths
    if results["fmu_unrecorded"] > 1.5 * results["in_process"]:
        raise SystemExit("implausible: the FMU loop is faster than the bare loop of the same maths")
    if not args.short:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
