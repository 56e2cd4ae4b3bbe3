"""Rewrite the benchmark figures of docs/benchmarks.md (between <!-- bench:start --> and
<!-- bench:end -->) and of the README (<!-- speed:start --> ... <!-- speed:end -->) from
benchmarks/closed_loop.json and batch_speedup.json (run closed_loop.py and batch_speedup.py first)."""
from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

LOOPS = [
    ("reference_recorded", "**reference loop**: native FMUs, one RK4 step per 1 ms period, recorded to MCAP"),
    ("reference_unrecorded", "the same, not recorded"),
    ("native_recorded", "native FMUs, the plant's default 4 RK4 substeps per period, recorded"),
    ("python_recorded", "Python FMUs (pythonfmu), one RK4 step per period, recorded"),
    ("python_unrecorded", "Python FMUs, not recorded"),
    ("in_process", "bare in-process loop of the same maths (pinocchio from Python, 1 RK4 step per period)"),
    ("drake", "Drake: InverseDynamicsController, ZOH 1 kHz, discrete plant 1 ms (`benchmarks/drake_loop.py`)"),
]


def figures() -> str:
    r = json.loads((ROOT / "benchmarks" / "closed_loop.json").read_text())
    sp, ra = r["steps_per_s"], r["ratios"]
    base = sp.get("drake")
    out = ["| loop | steps/s |" + (" ratio to Drake |" if base else ""), "|---|---|" + ("---|" if base else "")]
    for key, name in LOOPS:
        if key in sp:
            out.append(f"| {name} | {sp[key]:.0f} |" + (f" {sp[key] / base:.2f} |" if base else ""))
    out.append("")
    text = []
    if "reference_recorded / drake" in ra:
        text.append(f"The recorded reference loop runs at {ra['reference_recorded / drake']:.2f} times Drake's speed.")
    if "recording overhead (reference)" in ra:
        text.append(f"Recording costs {100 * ra['recording overhead (reference)']:.0f}% on top of the unrecorded "
                    f"loop ({100 * ra['recording overhead (python)']:.0f}% for the slower Python FMUs).")
    if "FMU loop per-step slope / bare C++ loop (reference_recorded)" in ra:
        text.append("Per step, start-up apart (the slope between a run and one twice as long), the recorded loop "
                    f"costs {ra['FMU loop per-step slope / bare C++ loop (reference_recorded)']:.2f} times the bare "
                    "C++ loop and the unrecorded one "
                    f"{ra['FMU loop per-step slope / bare C++ loop (reference_unrecorded)']:.2f} times; a run's "
                    f"start-up is {ra['start-up of a run [ms] (reference_recorded)']:.0f} ms recorded, "
                    f"{ra['start-up of a run [ms] (reference_unrecorded)']:.0f} ms not.")
    key = "max |q(1 RK4 step/ms) - q(4 substeps/ms)| [rad]"
    if key in r:
        text.append(f"One RK4 step per period changes q by at most {r[key]:.1e} rad against 4 substeps here.")
    text.append(f"Validating the {r['validated_log_s']:g} s log takes {r['validate_s']:.2f} s.")
    if "cost_per_step_60s_over_10s" in r:
        text.append(f"A 60 s run costs {r['cost_per_step_60s_over_10s']:.2f} times the per-step time of a 10 s run "
                    f"and grows the peak memory by {r['peak_rss_growth_MiB_for_60s_run']:.0f} MiB.")
    b = ROOT / "benchmarks" / "batch_speedup.json"
    if b.is_file():
        bs = json.loads(b.read_text())
        text.append(f"Batch of {bs['runs']} runs: -j 1 {bs['j1_s']:.1f} s, -j 2 {bs['j2_s']:.1f} s, "
                    f"a {bs['speedup']:.2f}x speed-up on {bs['cores']} cores.")
    out.append(" ".join(text))
    out.append(f"Machine: {r['machine']}. Command: `make bench` (`python benchmarks/closed_loop.py`).")
    return "\n".join(out)


def speed() -> str:
    """The README's five figures (issue targets beside them), from one run of closed_loop.py."""
    r = json.loads((ROOT / "benchmarks" / "closed_loop.json").read_text())
    ra = r["ratios"]
    rows = []

    def row(what, key, fmt, target):
        if key in ra or key in r:
            rows.append(f"| {what} | {fmt.format(ra.get(key, r.get(key)))} | {target} |")

    validated = r.get("mocosim_run_validated_s")
    row("`mocosim run scenarios/panda_computed_torque.yaml --set duration=10s --no-validate`, the whole process, "
        "against `benchmarks/drake_loop.py` as a process (the same loop in Drake)",
        "mocosim run / drake process (whole process, 10 s)", "{:.2f} x Drake's wall time"
        + (f" (with the validation `run` does by default: {validated:.1f} s against {r['drake_process_s']:.1f} s)"
           if validated and r.get("drake_process_s") else ""), "at most 0.8")
    row("the recorded reference loop (native FMUs, one RK4 step per period, MCAP), in-process",
        "reference_recorded / drake", "{:.2f} x Drake's steps/s", "at least 1.5")
    slope = "FMU loop per-step slope / bare C++ loop (reference_recorded)"
    whole = "FMU loop per-step cost / bare C++ loop (reference_recorded)"
    if slope in ra:  # the per-step cost as the bare loop's own timing gives it: its start-up apart
        start = ra.get("start-up of a run [ms] (reference_recorded)")
        rows.append("| the recorded reference loop's cost per step against the bare C++ loop of the same maths "
                    "(`benchmarks/bare_loop.cpp`, which times its loop alone): the slope between a run and one twice "
                    f"as long | {ra[slope]:.2f} x (the whole run, its start-up of {start:.0f} ms in: "
                    f"{ra[whole]:.2f} x) | at most 1.25 |")
    else:
        row("the recorded reference loop's cost per step against the bare C++ loop of the same maths "
            "(`benchmarks/bare_loop.cpp`)", whole, "{:.2f} x", "at most 1.25")
    row("recording's cost per step over the unrecorded loop's (the same slopes; the log's writes on a thread of "
        "their own)", "recording's per-step slope over the unrecorded loop's", "{:.1%}", "at most 15 %")
    machine = r.get("machine_j2_over_j1")
    row("`mocosim gate scenarios/suite.yaml -j 2` against `-j 1`", "gate -j 2 / -j 1", "{:.2f} x the wall time"
        + (f" (two independent CPU-bound processes on this machine: {machine:.2f} x)" if machine else ""),
        "at most 0.5")
    row(f"a sweep of {r.get('dask_runs', 200)} short runs on a Dask cluster (`dask scheduler` + "
        f"{r.get('dask_workers', 2)} `dask worker`s, `benchmarks/dask_sweep.py`)", "dask_runs_per_s",
        "{:.1f} runs/s", "")
    rows += _scale_rows()
    head = ["| figure | measured | target |", "|---|---|---|"]
    return "\n".join([f"Measured by `make bench` (`benchmarks/closed_loop.py` and the scripts named) on {r['machine']}; "
                      "each is a ratio of two runs made side by side, or a count (absolute times drift on a shared "
                      "machine):",
                      "", *head, *rows])


def _sweep_rate(r: dict) -> tuple[str, str, str]:
    return (f"a sweep of {r['runs']} runs of {r['duration_s']:g} s on one core, recorded and validated "
            "(`benchmarks/sweep_rate.py`), against the same runs' loops back to back in one process",
            f"{r['ratio']:.2f} of the limit ({r['sweep_runs_per_s']:.1f} against {r['limit_runs_per_s']:.1f} runs/s; "
            f"a run validated in {r['validate_s']:.2f} s)"
            + (f"; a latency x noise seed sweep, whose runs share the ideal loop: {r['latency']['ratio']:.2f}"
               if "latency" in r
               else ""), "at least 0.7")


def _validate_memory(r: dict) -> tuple[str, str, str]:
    a, b = r["short"], r["long"]
    return (f"validation's peak memory, a {b['simulated_s']:g} s log against a {a['simulated_s']:g} s one "
            "(`benchmarks/validate_memory.py`)",
            f"{r['memory_ratio']:.1f} x ({b['peak_above_start_MB']:.0f} against {a['peak_above_start_MB']:.0f} MB; "
            f"{b['validate_s_per_simulated_s']:.3f} s per simulated s)", "at most 1.2")


def _dask_resume(r: dict) -> tuple[str, str, str]:
    once = r["in_store"] == r["distinct_in_store"] == r["runs"] and r["finished_runs_run_again"] == 0
    verdict = "every run once in the store, no finished run run again" if once else "NOT every run once"
    return (f"a sweep of {r['runs']} runs of {r['duration_s']:g} s on a Dask cluster (a scheduler, 2 workers) that "
            "loses a worker and its client part way and is resumed (`benchmarks/dask_resume.py`)",
            f"{r['runs_per_s']:.1f} runs/s; {verdict}", "every run once")


SCALE = (("sweep_rate.json", _sweep_rate), ("validate_memory.json", _validate_memory),
         ("dask_resume.json", _dask_resume))


def _scale_rows() -> list[str]:
    """The scale figures (figure | measured | target), each from its benchmark's record when it has run:
    runs/s against the loops' limit, validation's memory, the resumed Dask sweep."""
    rows = []
    for name, row in SCALE:
        path = ROOT / "benchmarks" / name
        if path.is_file():
            rows.append("| " + " | ".join(row(json.loads(path.read_text()))) + " |")
    return rows


def _replace(path: Path, marker: str, text: str):
    s = path.read_text()
    new = re.sub(rf"<!-- {marker}:start -->.*<!-- {marker}:end -->",
                 lambda m: f"<!-- {marker}:start -->\n" + text + f"\n<!-- {marker}:end -->", s, flags=re.S)
    path.write_text(new)


def main():
    _replace(ROOT / "docs" / "benchmarks.md", "bench", figures())
    _replace(ROOT / "README.md", "speed", speed())


if __name__ == "__main__":
    main()
