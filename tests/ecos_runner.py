"""Run an SSP file in Ecos (ecospy, in its own process) and write JSON like libcosim_runner.py:
{"t": [...], "values": [[...] per step]} for the variables named, from t0 to the end.
    python ecos_runner.py OUT.json SSP STEP_NS STEPS unit.var [unit.var ...]
Ecos's library needs TBB's (the pip package tbb puts it in the environment's lib/)."""
import ctypes
import json
import sys
from pathlib import Path


def main():
    ctypes.CDLL(str(Path(sys.prefix) / "lib" / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
    from ecospy import EcosSimulation

    dest, path, step_ns, steps, refs = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:]
    sim = EcosSimulation(ssp_path=path, step_size=step_ns * 1e-9)
    sim.init(parameter_set="values")  # the SSP's parameter set, as mocosim's export names it
    out = {"t": [], "values": []}
    for k in range(steps + 1):
        if k:
            sim.step()
        out["t"].append(k * step_ns)
        out["values"].append([sim.get_real(r.replace(".", "::", 1)) for r in refs])  # Ecos names unit::variable
    with open(dest, "w") as f:
        json.dump(out, f)
    import os
    os._exit(0)  # skip native teardown


if __name__ == "__main__":
    main()
