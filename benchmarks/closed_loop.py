"""Closed-loop speed: panda, computed-torque tracking, 1 kHz, plant + trajectory + controller.

Runs, back to back in one process, interleaved (best of --repeat kept, so that the ratios of one
run compare like with like on a shared machine):

  reference_recorded     native FMUs, the plant one RK4 step per 1 ms period (the same plant
                         step as Drake's discrete plant), recorded to MCAP: the reference loop
  reference_unrecorded   the same without the recorder (same divergence guards)
  native_recorded        native FMUs, the plant's default 4 RK4 substeps per period, recorded
  python_recorded        the Python FMUs (pythonfmu), the reference loop's plant step, recorded
  python_unrecorded      the same without the recorder
  in_process             the bare in-process loop of the same maths (pipeline/reference_loop.py,
                         pinocchio from Python), the reference loop's plant step
  bare_cpp               the same maths in one C++ loop, no FMI and no Python (benchmarks/bare_loop.cpp,
                         the reference loop's plant step): the physical limit; it times its own loop
  drake                  Drake's InverseDynamicsController, ZOH at 1 kHz, discrete plant at 1 ms
                         (benchmarks/drake_loop.py), when pydrake is installed
  reference_*_2x         the reference loop, recorded and not, twice as long: the per-step cost as
                         the slope between the two durations (the start-up apart, as bare_cpp's own
                         timing leaves its set-up out), and the start-up as what is left

It prints steps/s and the ratios, the validation time of the reference 10 s log, the cost per
step of a 60 s run against a 10 s run and the memory a 60 s run adds. Then, as whole processes
(not with --short or --no-processes):

  whole_process          `mocosim run scenarios/panda_computed_torque.yaml --set duration=10s --no-validate`
                         (and, recorded beside it, with the validation `run` does by default) against
                         `python benchmarks/drake_loop.py` (imports, set-up and the same 10 s loop),
                         interleaved, best of 3 each
  gate                   `mocosim gate scenarios/suite.yaml` with -j 1 and -j 2 (benchmarks/gate_speedup.py)
  dask                   a 200-run sweep on a `dask scheduler` + two `dask worker` processes
                         (benchmarks/dask_sweep.py): runs/s

and writes a JSON file (benchmarks/update_readme.py puts its figures in the README and docs).

    python benchmarks/closed_loop.py [--duration 10] [--short] [--no-processes] [--json benchmarks/closed_loop.json]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "panda_computed_torque.yaml"
# native where it builds (auto: the Python units with a notice otherwise, which has_native reports); the
# Python rows ask for the Python units, which are no longer the default
NATIVE = ["backend=auto"]
PYTHON = ["backend=python"]
ONE_STEP = ["plant.h_int=0.001"]  # one RK4 step per 1 ms period


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    ap.add_argument("--short", action="store_true", help="1 s simulated, one repeat: a sanity check of the ratios' direction")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "closed_loop.json"))
    ap.add_argument("--no-scaling", action="store_true", help="skip the 60 s runs (cost and memory vs duration)")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved repeats of each loop (best kept)")
    ap.add_argument("--no-processes", action="store_true", help="skip the whole-process, gate and Dask figures")
    args = ap.parse_args(argv)
    duration = 1.0 if args.short else args.duration

    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.reference_loop import run_in_process
    from mocosim.pipeline.run import DEFAULT_GUARDS, run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.cosim.system import default_cache_dir
    from mocosim.pipeline.validation.validate import validate_log

    cache = default_cache_dir()
    tmp = Path(tempfile.mkdtemp(prefix="mocosim-bench-"))

    def scenario(sets, seconds=duration):
        sc = Scenario.load(SCENARIO, [f"duration={seconds}"] + sets)
        sc.to_system(cache)  # build (or compile, about a minute the first time) before timing
        return sc

    ref, native, python = scenario(NATIVE + ONE_STEP), scenario(NATIVE), scenario(PYTHON + ONE_STEP)
    ref2 = scenario(NATIVE + ONE_STEP, 2 * duration)  # twice as long: the per-step cost without the start-up
    has_native = all("native" in str(u.fmu) for u in ref.to_system(cache).units)
    steps = ref.typed.duration // ref.typed.period

    def recorded(sc, name):
        def run():
            _, res = run_scenario(sc, log_path=tmp / f"{name}.mcap", cache_dir=cache)
            assert res.completed, res.reason
        return run

    def unrecorded(sc):  # what run_scenario does, but the recorder (the same guards)
        def run():
            assert Master(sc.to_system(cache), cache, guards=DEFAULT_GUARDS).run([]).completed
        return run

    loops = {"reference_recorded": recorded(ref, "reference"), "reference_unrecorded": unrecorded(ref),
             "native_recorded": recorded(native, "native"), "python_recorded": recorded(python, "python"),
             "python_unrecorded": unrecorded(python), "in_process": lambda: run_in_process(ref),
             "reference_recorded_2x": recorded(ref2, "reference_2x"), "reference_unrecorded_2x": unrecorded(ref2)}
    steps_of = {"reference_recorded_2x": 2 * steps, "reference_unrecorded_2x": 2 * steps}
    if not has_native:
        for k in ("reference_recorded", "reference_unrecorded", "native_recorded", "reference_recorded_2x",
                  "reference_unrecorded_2x"):
            loops.pop(k)
    import importlib.util
    import shutil as _shutil
    import sys as _sys

    bare_q = None
    if has_native and _shutil.which("g++"):  # the bare C++ loop: us/step measured by itself
        _sys.path.insert(0, str(ROOT / "benchmarks"))
        import bare_loop

        bare_loop.binary()  # compiled before timing

        def bare():
            nonlocal bare_q
            us, bare_q = bare_loop.run(ref, duration)
            return 1e6 / us
        loops["bare_cpp"] = bare

    if importlib.util.find_spec("pydrake") is not None:  # the Drake loop, when drake is installed
        import logging
        import sys

        logging.getLogger("drake").setLevel(logging.ERROR)
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from drake_loop import drake_steps_per_s

        tr = ref.resolved["trajectory"]
        loops["drake"] = lambda: drake_steps_per_s(duration, ref.resolved["plant"]["q0"], tr["q_goal"],
                                                   float(tr["t_start"]), float(tr["T"]),
                                                   float(ref.resolved["controller"]["omega"][0]))

    def timed(name, fn):
        if name in ("drake", "bare_cpp"):
            return fn()  # each times its own simulation (the diagram, the process, are set up outside)
        t = time.perf_counter()
        fn()
        return steps_of.get(name, steps) / (time.perf_counter() - t)

    best = {k: 0.0 for k in loops}
    for _ in range(1 if args.short else args.repeat):
        for name, fn in loops.items():
            best[name] = max(best[name], timed(name, fn))

    ratios = {}

    def ratio(key, a, b, minus_one=False):
        if a in best and b in best:
            ratios[key] = round(best[a] / best[b] - (1.0 if minus_one else 0.0), 3)

    ratio("reference_recorded / drake", "reference_recorded", "drake")
    ratio("recording overhead (reference)", "reference_unrecorded", "reference_recorded", True)
    ratio("native_recorded / drake", "native_recorded", "drake")
    ratio("python_recorded / drake", "python_recorded", "drake")
    ratio("recording overhead (python)", "python_unrecorded", "python_recorded", True)
    ratio("reference_unrecorded / in_process", "reference_unrecorded", "in_process")
    ratio("reference_recorded / python_recorded", "reference_recorded", "python_recorded")  # native vs Python units
    ratio("FMU loop per-step cost / bare C++ loop (reference_recorded)", "bare_cpp", "reference_recorded")
    ratio("FMU loop per-step cost / bare C++ loop (reference_unrecorded)", "bare_cpp", "reference_unrecorded")
    # the per-step cost as the bare loop's timing gives it (its loop alone, its start-up apart): the
    # slope between the run of `steps` and the one of 2 x steps, in us; the start-up: what is left
    slope = {}
    for k in ("reference_recorded", "reference_unrecorded"):
        if k in best and f"{k}_2x" in best:
            t1, t2 = steps / best[k], 2 * steps / best[f"{k}_2x"]
            slope[k] = (t2 - t1) / steps * 1e6
            ratios[f"start-up of a run [ms] ({k})"] = round((t1 - steps * slope[k] * 1e-6) * 1e3, 1)
    if "reference_recorded" in slope and "bare_cpp" in best:
        ratios["FMU loop per-step slope / bare C++ loop (reference_recorded)"] = round(
            slope["reference_recorded"] * best["bare_cpp"] * 1e-6, 3)
        ratios["FMU loop per-step slope / bare C++ loop (reference_unrecorded)"] = round(
            slope["reference_unrecorded"] * best["bare_cpp"] * 1e-6, 3)
        ratios["recording's per-step slope over the unrecorded loop's"] = round(
            slope["reference_recorded"] / slope["reference_unrecorded"] - 1, 3)

    extra = {}
    main_log = tmp / ("reference.mcap" if has_native else "python.mcap")
    if has_native:  # what one RK4 step per period costs in accuracy here
        q1 = read_log(tmp / "reference.mcap").signal("/joint_states").fields["position"]
        q4 = read_log(tmp / "native.mcap").signal("/joint_states").fields["position"]
        extra["max |q(1 RK4 step/ms) - q(4 substeps/ms)| [rad]"] = float(f"{abs(q1 - q4).max():.3g}")
        if bare_q is not None:  # the bare loop is the same maths: q(T) to round-off
            extra["|q_bare(T) - q_fmu(T)| [rad]"] = float(f"{abs(bare_q - q1[-1]).max():.3g}")
    t = time.perf_counter()
    validate_log(main_log)
    extra["validate_s"] = round(time.perf_counter() - t, 3)
    extra["validated_log_s"] = duration
    if not (args.short or args.no_scaling):
        sets = NATIVE + ONE_STEP if has_native else PYTHON
        long, short_ = scenario(sets, 60), scenario(sets, 10)

        def per_step(sc, name):
            t = time.perf_counter()
            run_scenario(sc, log_path=tmp / f"{name}.mcap", cache_dir=cache)
            return (time.perf_counter() - t) / (sc.typed.duration // sc.typed.period)

        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        p60 = per_step(long, "d60")
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        p10 = per_step(short_, "d10")
        for _ in range(2):  # interleaved, best of three each
            p60 = min(p60, per_step(long, "d60"))
            p10 = min(p10, per_step(short_, "d10"))
        extra["cost_per_step_60s_over_10s"] = round(p60 / p10, 3)
        extra["peak_rss_growth_MiB_for_60s_run"] = round((rss1 - rss0) / 1024, 1)

    if not (args.short or args.no_processes):
        extra.update(_processes(ref, tmp, has_native))
        for key, (a, b) in {"mocosim run / drake process (whole process, 10 s)": ("mocosim_run_s", "drake_process_s"),
                            "gate -j 2 / -j 1": ("gate_j2_s", "gate_j1_s")}.items():
            if a in extra and b in extra:
                ratios[key] = round(extra[a] / extra[b], 3)
    report = {"loop": "panda computed torque, 1 kHz, plant+trajectory+controller", "simulated_s": duration,
              "steps": steps, "steps_per_s": {k: round(v, 1) for k, v in best.items()}, "ratios": ratios,
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              **extra}
    for k, v in report["steps_per_s"].items():
        print(f"{k:<24} {v:>10.0f} steps/s")
    for k, v in ratios.items():
        print(f"{k:<36} {v:>7.3f}")
    for k, v in extra.items():
        print(f"{k:<48} {v}")
    # a sanity check of the direction, not a timed test (the Python FMUs run the in-process maths)
    if best["python_unrecorded"] > 1.5 * best["in_process"]:
        raise SystemExit("implausible: the Python FMU loop is faster than the bare loop of the same maths")
    for a, b in (("reference_unrecorded", "reference_recorded"), ("python_unrecorded", "python_recorded")):
        if a in best and best[b] > 1.5 * best[a]:
            raise SystemExit(f"implausible: {b} is faster than {a}")
    if not args.short:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)


def _processes(ref, tmp: Path, has_native: bool) -> dict:
    """The whole-process figures: mocosim run against Drake's process, the gate -j 2 against -j 1,
    the Dask sweep's runs/s."""
    import importlib.util
    import subprocess
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    out = {}
    mocosim = str(Path(sys.executable).parent / "mocosim")

    def wall(cmd) -> float:
        t = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"{' '.join(cmd[:3])} failed:\n{r.stderr[-2000:]}")
        return time.perf_counter() - t

    # the run alone, as Drake's process does it (`mocosim run` validates the log after, unless told not to);
    # and, for the record, with the validation it does by default
    run = [mocosim, "run", str(SCENARIO), "--set", "duration=10s", "-o", str(tmp / "process")]
    cmds = {"mocosim_run_s": run + ["--no-validate"], "mocosim_run_validated_s": run}
    if importlib.util.find_spec("pydrake") is not None:
        from drake_loop import panda_urdf

        tr, p = ref.resolved["trajectory"], ref.resolved["plant"]
        args = {"duration": 10.0, "q0": list(p["q0"]), "q_goal": list(tr["q_goal"]), "t_start": float(tr["t_start"]),
                "T": float(tr["T"]), "omega": float(ref.resolved["controller"]["omega"][0]), "urdf": panda_urdf()}
        cmds["drake_process_s"] = [sys.executable, str(ROOT / "benchmarks" / "drake_loop.py"), json.dumps(args)]
    best = {k: float("inf") for k in cmds}
    for _ in range(3):
        for k, cmd in cmds.items():
            best[k] = min(best[k], wall(cmd))
    out.update({k: round(v, 3) for k, v in best.items()})
    if has_native:
        from gate_speedup import gate_seconds

        gate_seconds(2, tmp / "gate0")  # not timed: builds the suite's FMUs, which -j 1 would pay for alone
        out["gate_j1_s"] = round(gate_seconds(1, tmp / "gate1"), 1)
        out["gate_j2_s"] = round(gate_seconds(2, tmp / "gate2"), 1)
        from gate_speedup import machine_scaling

        out["machine_j2_over_j1"] = round(machine_scaling(), 3)
    from dask_sweep import runs_per_s

    d = runs_per_s(200)
    out["dask_runs_per_s"], out["dask_runs"], out["dask_workers"] = d["runs_per_s"], d["runs"], d["workers"]
    return out


if __name__ == "__main__":
    main()
