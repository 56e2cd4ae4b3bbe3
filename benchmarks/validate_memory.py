"""Validation's peak memory and time against the log's length (issue: scale): the panda's
computed-torque scenario run for a short and a long duration (1 kHz), each log validated in a
fresh process; its peak resident memory (ru_maxrss) above the process before validating, and the
time per simulated second.

    python benchmarks/validate_memory.py [--short 10] [--long 600]

The target is a long log within 1.2 x the short one's memory (a validator that streams the log);
today's reader and checks hold the whole run's signals, so memory grows with the log.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "panda_computed_torque.yaml"
MEASURE = r"""
import resource, sys, time
from mocosim.pipeline.validation.validate import validate_log
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
validate_log(sys.argv[1])
took = time.perf_counter() - t
print(before / 1024, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, took)
"""


def measure(seconds: float, tmp: Path) -> dict:
    out = subprocess.run([str(Path(sys.executable).parent / "mocosim"), "run", str(SCENARIO), "--set",
                          f"duration={seconds}", "-o", str(tmp / f"d{seconds:g}"), "--no-validate"],
                         capture_output=True, text=True, check=True)
    log = out.stdout.strip().splitlines()[-1]
    r = subprocess.run([sys.executable, "-c", MEASURE, log], capture_output=True, text=True, check=True, cwd=tmp)
    before, peak, took = map(float, r.stdout.split())
    return {"simulated_s": seconds, "log_MB": round(Path(log).stat().st_size / 1e6, 1),
            "peak_above_start_MB": round(peak - before, 1), "validate_s": round(took, 2),
            "validate_s_per_simulated_s": round(took / seconds, 4)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=float, default=10.0)
    ap.add_argument("--long", type=float, default=600.0)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "validate_memory.json"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mocosim-validate-memory-") as tmp:
        short, long = measure(args.short, Path(tmp)), measure(args.long, Path(tmp))
    ratio = long["peak_above_start_MB"] / max(short["peak_above_start_MB"], 1e-9)
    print(f"validation: a {args.short:g} s log {short['peak_above_start_MB']} MB above the process, "
          f"{short['validate_s_per_simulated_s']} s per simulated s; a {args.long:g} s log {long['peak_above_start_MB']} MB, "
          f"{long['validate_s_per_simulated_s']} s per simulated s: {ratio:.1f} x the memory (target 1.2)")
    Path(args.json).write_text(json.dumps({"short": short, "long": long, "memory_ratio": round(ratio, 2)}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
