"""Run an OSP config or an SSP file in libcosimpy (in its own process) and print JSON:
{"t": [...], "values": [[...] per step]} for the variables named on the command line, from t0
(the values libcosim's initialisation gives, observed by its time-series observer) to the end.
    python libcosim_runner.py OUT.json CONFIG STEP_NS STEPS unit.var [unit.var ...]"""
import json
import sys

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver


def main():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    dest, path, step_ns, steps, refs = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:]
    ex = (CosimExecution.from_ssp_file(path) if path.endswith(".ssp") or path.endswith(".ssd")
          else CosimExecution.from_osp_config_file(path))
    obs = CosimObserver.create_time_series(buffer_size=steps + 10)
    ex.add_observer(observer=obs)
    where = []
    for ref in refs:
        unit, var = ref.split(".", 1)
        idx = ex.slave_index_from_instance_name(unit)
        vr = next(v.reference for v in ex.slave_variables(idx) if v.name.decode() == var)
        obs.start_time_series(slave_index=idx, value_reference=vr, variable_type=CosimVariableType.REAL)
        where.append((idx, vr))
    for _ in range(steps + 1):  # (the observer holds a step's sample once the next step is made)
        assert ex.step()
    series = []
    for i, vr in where:  # (read in chunks: one call returns a few hundred samples at most)
        t, k, v = [], [], []
        while len(k) < steps + 1:
            got = obs.time_series_real_samples(i, vr, len(k), min(100, steps + 1 - len(k)))
            assert got[1], "no sample"
            t += list(got[0])
            k += list(got[1])
            v += list(got[2])
        series.append((t, k, v))
    assert all(list(s[1]) == list(range(steps + 1)) for s in series), "a step without its sample"
    out = {"t": [int(t) for t in series[0][0]], "values": [list(row) for row in zip(*(s[2] for s in series))]}
    assert out["t"] == [k * step_ns for k in range(steps + 1)]
    with open(dest, "w") as f:
        json.dump(out, f)
    import os
    os._exit(0)  # skip native teardown (see pipeline/cli.py)


if __name__ == "__main__":
    main()
