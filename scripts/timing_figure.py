"""docs/img/switching_delay.png and docs/img/switching_delay.json: the worked example of docs/timing.md.

Computed torque on the two-link arm (scenarios/planar2_computed_torque.yaml at omega = 1000 1/s,
xi = 0.7, h = 1 ms): the error |e| of three runs, a constant delay of 0 ms, a constant 0.297 ms, and
the delay alternating between the two (a trace), beside the growth per period each has by the
analysis (pipeline/validation/jitter.py: the spectral radius of the loop's map, of the alternating
pair's product to the power 1/2). The JSON record holds the figures the page quotes.

    python scripts/timing_figure.py [--out docs/img]
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CASES = {"constant 0 ms": "0ms", "constant 0.297 ms": "0.297ms",
         "alternating 0 / 0.297 ms": "{dist: trace, trace: [0ms, 0.297ms]}"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "img"))
    args = ap.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mocosim.pipeline.cosim.system import default_cache_dir
    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.validation import jitter as J
    from mocosim.pipeline.validation.margins import sampled_delay_margin, sampled_loop_matrix

    Kp, Kd, h = 1000.0 ** 2, 2 * 0.7 * 1000.0, 1e-3
    rho = {"constant 0 ms": max(abs(np.linalg.eigvals(sampled_loop_matrix(Kp, Kd, h, 0.0)))),
           "constant 0.297 ms": max(abs(np.linalg.eigvals(sampled_loop_matrix(Kp, Kd, h, 0.297e-3))))}
    rate, seq = J.worst_switching(Kp, Kd, h, 0.0, 0.297e-3)
    rho["alternating 0 / 0.297 ms"] = rate
    tmp = Path(tempfile.mkdtemp(prefix="mocosim-figure-"))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    record = {"fixed_delay_margin_ms": sampled_delay_margin(Kp, Kd, h) * 1e3,
              "worst_case_jitter_margin_ms": J.worst_case_jitter_margin(Kp, Kd, h, 0.0, h / 1000) * 1e3,
              "worst_sequence_ms": [t * 1e3 for t in seq], "cases": {}}
    for label, latency in CASES.items():
        sc = Scenario.load(ROOT / "scenarios" / "planar2_computed_torque.yaml",
                           ["controller.omega=1000", "controller.xi=0.7", f"latency.actuator={latency}"])
        log, res = run_scenario(sc, tmp, cache_dir=default_cache_dir())
        js = read_log(log).signals["/joint_states"]
        ref = read_log(log).signals["/reference"]
        t = js.t_ns * 1e-9
        e = np.abs(ref.fields["position"][:len(t)] - js.fields["position"]).max(axis=1)
        ax.semilogy(t, np.maximum(e, 1e-12), label=f"{label}: growth {rho[label]:.3f} per period")
        record["cases"][label] = {"growth_per_period": float(rho[label]), "status": res.status,
                                  "t_end_s": float(t[-1]), "final_error_rad": float(e[-1])}
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max |e| [rad]")
    ax.set_title("computed torque, omega = 1000 1/s, xi = 0.7, h = 1 ms: delays jumping within a stable range")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "switching_delay.png", dpi=110)
    (out / "switching_delay.json").write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
