"""Where a step of the reference loop goes, and what recording costs with each compression.

The reference loop of closed_loop.py (panda computed torque, native units, one RK4 step per
1 ms period, 10 s) and its parts, run back to back, interleaved, best of --repeat each:

  loop_unrecorded       the whole loop, no recorder (the divergence guards of a run)
  plant_alone           the native plant by itself (zero torque), its outputs read each step
  units_alone           the native trajectory and controller by themselves (q, dq left at 0)
  recorded_zstd-3       the loop recorded with the default zstd level (mcap_writer.ZSTD_LEVEL)
  recorded_inline       ... with the log's writes in line instead of on their thread (the same file)
  recorded_zstd1        ... with zstd level 1
  recorded_none         ... uncompressed (log_compression: none)

Each part alone includes the master's calls for it. It prints microseconds per step (wall time, and the
process's CPU time: the log's writes run on a thread of their own), what coupling the parts
costs beyond running them apart (connections, guards, the plant's second read), the recording
overhead (wall and CPU) and the log size of each compression, and writes a JSON file.

    python benchmarks/step_costs.py [--repeat 5] [--json benchmarks/step_costs.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "step_costs.json"))
    args = ap.parse_args(argv)

    import functools

    import mocosim.pipeline.log.mcap_writer as mcap_writer
    import mocosim.pipeline.log.recorder as recorder
    import mocosim.pipeline.run as run_module
    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.run import DEFAULT_GUARDS, run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.cosim.system import default_cache_dir
    from mocosim.pipeline.cosim.system import Connection

    cache = default_cache_dir()
    scen = ROOT / "scenarios" / "panda_computed_torque.yaml"
    base = [f"duration={args.duration}", "backend=native", "plant.h_int=0.001"]
    sc = {c: Scenario.load(scen, base + [f"log_compression={c}"]) for c in ("zstd", "none")}
    system = sc["zstd"].to_system(cache)
    if not all("native" in str(u.fmu) for u in system.units):
        raise SystemExit("the native units are unavailable here")
    steps = system.duration_ns // system.period_ns
    plant, traj, ctrl = system.units
    plant_alone = dataclasses.replace(system, units=(plant,), connections=(),
                                      record=("plant.q", "plant.dq", "plant.tau_applied"))
    units_alone = dataclasses.replace(system, units=(traj, ctrl), record=tuple(
        r for r in system.record if not r.startswith("plant.")), connections=tuple(
        Connection(f"trajectory.{v}", f"controller.{v}") for v in ("q_d", "dq_d", "ddq_d")))
    tmp = Path(tempfile.mkdtemp(prefix="mocosim-costs-"))
    level = mcap_writer.ZSTD_LEVEL

    def recorded(compression, zstd_level, inline=False):
        def run():
            mcap_writer.ZSTD_LEVEL = zstd_level
            if inline:
                run_module.McapRecorder = functools.partial(recorder.McapRecorder, write_thread=False)
            try:
                run_scenario(sc[compression], log_path=tmp / f"{compression}{zstd_level}.mcap", cache_dir=cache)
            finally:
                mcap_writer.ZSTD_LEVEL = level
                run_module.McapRecorder = recorder.McapRecorder
        return run

    loops = {
        "loop_unrecorded": lambda: Master(sc["zstd"].to_system(cache), cache, guards=DEFAULT_GUARDS).run([]),
        "plant_alone": lambda: Master(plant_alone, cache).run([]),
        "units_alone": lambda: Master(units_alone, cache).run([]),
        f"recorded_zstd{level}": recorded("zstd", level),
        "recorded_zstd1": recorded("zstd", 1),
        "recorded_none": recorded("none", level),
        "recorded_inline": recorded("zstd", level, inline=True),
    }
    best = {k: float("inf") for k in loops}
    cpu = dict(best)  # the process's CPU time (every thread: the log's writer thread's work too)
    for _ in range(args.repeat):
        for name, fn in loops.items():
            t, c = time.perf_counter(), time.process_time()
            fn()
            best[name] = min(best[name], (time.perf_counter() - t) / steps * 1e6)
            cpu[name] = min(cpu[name], (time.process_time() - c) / steps * 1e6)
    us = {k: round(v, 2) for k, v in best.items()}
    loop = best["loop_unrecorded"]
    report = {"us_per_step": us, "cpu_us_per_step": {k: round(v, 2) for k, v in cpu.items()},
              "coupling_us": round(loop - best["plant_alone"] - best["units_alone"], 2),
              "recording_overhead": {k: round(best[k] / loop - 1, 3) for k in loops if k.startswith("recorded")},
              "recording_cpu_overhead": {k: round(cpu[k] / cpu["loop_unrecorded"] - 1, 3) for k in loops
                                         if k.startswith("recorded")},
              "log_bytes": {k: (tmp / f"{c}{z}.mcap").stat().st_size for k, c, z in
                            ((f"recorded_zstd{level}", "zstd", level), ("recorded_zstd1", "zstd", 1),
                             ("recorded_none", "none", level), ("recorded_inline", "zstd", level))},
              "steps": steps}
    for k, v in us.items():
        print(f"{k:<20} {v:>8.2f} us/step  (CPU {report['cpu_us_per_step'][k]:.2f})")
    print(f"{'coupling':<20} {report['coupling_us']:>8.2f} us/step (the loop beyond its parts run apart)")
    for k, v in report["recording_overhead"].items():
        print(f"{k:<20} overhead {v:6.3f} (CPU {report['recording_cpu_overhead'][k]:6.3f})   "
              f"log {report['log_bytes'][k] / 1e6:6.2f} MB")
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json}")
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
