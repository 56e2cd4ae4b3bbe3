"""Run an OSP config or an SSP file in libcosimpy (in its own process) and print JSON:
{"t": [...], "values": [[...] per step]} for the variables named on the command line.
    python libcosim_runner.py OUT.json CONFIG STEP_NS STEPS unit.var [unit.var ...]"""
import json
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver


def main():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    dest, path, step_ns, steps, refs = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:]
    ex = (CosimExecution.from_ssp_file(path) if path.endswith(".ssp") or path.endswith(".ssd")
          else CosimExecution.from_osp_config_file(path))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    where = []
    for ref in refs:
        unit, var = ref.split(".", 1)
        idx = ex.slave_index_from_instance_name(unit)
        vr = next(v.reference for v in ex.slave_variables(idx) if v.name.decode() == var)
        where.append((idx, vr))
    out = {"t": [], "values": []}
    for k in range(steps + 1):
        if k:
            assert ex.step()
        out["t"].append(k * step_ns)
        out["values"].append([obs.last_real_values(i, [vr])[0] for i, vr in where])
    with open(dest, "w") as f:
        json.dump(out, f)
    import os
    os._exit(0)  # skip native teardown (see pipeline/cli.py)


if __name__ == "__main__":
    main()
