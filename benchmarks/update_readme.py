"""Rewrite the README's benchmark figures from benchmarks/closed_loop.json and batch_speedup.json
(run closed_loop.py and batch_speedup.py first). The figures live between the markers
<!-- bench:start --> and <!-- bench:end -->."""
from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def figures() -> str:
    r = json.loads((ROOT / "benchmarks" / "closed_loop.json").read_text())
    sp, ra = r["steps_per_s"], r["ratios"]
    rows = [("FMUs, recorded to MCAP", sp["fmu_recorded"]), ("FMUs, not recorded", sp["fmu_unrecorded"])]
    if "fmu_native_plant_recorded" in sp:
        rows.append(("FMUs with the native plant (`plant.backend: native`), recorded", sp["fmu_native_plant_recorded"]))
    rows.append(("bare in-process loop (same maths)", sp["in_process"]))
    if "drake" in sp:
        rows.append(("Drake (InverseDynamicsController, ZOH 1 kHz, discrete plant 1 ms; `benchmarks/drake_loop.py`)",
                     sp["drake"]))
    out = ["| loop | steps/s | ratio to the bare loop |", "|---|---|---|"]
    out += [f"| {name} | {v:.0f} | {v / sp['in_process']:.2f} |" for name, v in rows]
    out.append("")
    text = [f"Recording costs {100 * ra['recording overhead']:.0f}% on top of the unrecorded FMU loop in this run."]
    if "fmu_native_plant_recorded / fmu_recorded" in ra:
        text.append(f"The native plant makes the recorded loop {ra['fmu_native_plant_recorded / fmu_recorded']:.2f} times faster.")
    if "fmu_recorded / drake" in ra:
        text.append(f"Against Drake: {ra['fmu_recorded / drake']:.2f} with the Python plant"
                    + (f", {ra['fmu_native_plant_recorded / drake']:.2f} with the native plant."
                       if "fmu_native_plant_recorded / drake" in ra else "."))
    text.append(f"Validating the {r['validated_log_s']:g} s log takes {r['validate_s']:.2f} s.")
    if "cost_per_step_60s_over_10s" in r:
        text.append(f"A 60 s run costs {r['cost_per_step_60s_over_10s']:.2f} times the per-step time of a 10 s run "
                    f"(back to back) and grows the peak memory by {r['peak_rss_growth_MiB_for_60s_run']:.0f} MiB.")
    b = ROOT / "benchmarks" / "batch_speedup.json"
    if b.is_file():
        bs = json.loads(b.read_text())
        text.append(f"Batch of {bs['runs']} runs: -j 1 {bs['j1_s']:.1f} s, -j 2 {bs['j2_s']:.1f} s, "
                    f"a {bs['speedup']:.2f}x speed-up on {bs['cores']} cores.")
    out.append(" ".join(text))
    out.append(f"Machine: {r['machine']}.")
    return "\n".join(out)


def main():
    readme = ROOT / "README.md"
    s = readme.read_text()
    new = re.sub(r"<!-- bench:start -->.*<!-- bench:end -->",
                 lambda m: "<!-- bench:start -->\n" + figures() + "\n<!-- bench:end -->", s, flags=re.S)
    readme.write_text(new)


if __name__ == "__main__":
    main()
