"""The cost of a payload sweep's run whose plant FMU is new: a short native run with a payload no
run had before (its plant FMU built, extracted and loaded) against the same run again (everything
cached), interleaved in one process, from a cache holding only the native libraries.

    python benchmarks/new_payload.py [--runs 10]

Prints seconds per run of each kind (best of --runs) and their ratio: what a new FMU adds to a run.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    args = ap.parse_args(argv)
    from mocosim.fmus.native import build_all
    from mocosim.pipeline.cosim.master import Master
    from mocosim.pipeline.cosim.system import default_cache_dir
    from mocosim.pipeline.scenario.expand import Scenario

    build_all(default_cache_dir())  # not timed
    with tempfile.TemporaryDirectory(prefix="mocosim-new-payload-") as tmp:
        cache = Path(tmp)
        (cache / "native").symlink_to(Path(default_cache_dir()) / "native")

        def run(mass: float) -> float:
            t = time.perf_counter()
            sc = Scenario.load(BASE, ["duration=0.02", "backend=native", f"plant.model.payload.mass={mass}"])
            if not Master(sc.to_system(cache), cache).run([]).completed:
                raise SystemExit("a run did not complete")
            return time.perf_counter() - t

        run(0.05)  # imports and the libraries' zip, not timed
        new, cached = [], []
        for i in range(args.runs):
            mass = 0.1 + 0.0137 * i
            new.append(run(mass))
            cached.append(run(mass))
    a, b = min(new), min(cached)
    print(f"a run with a new payload {a:.3f} s, the same run cached {b:.3f} s: {a / b:.2f} x (best of {args.runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
