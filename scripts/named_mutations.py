"""The named mutations: hand-written bugs a reviewer once showed the tests did not catch (the
mutation-testing issue's nine), each applied alone to an installed layout of the package and run
against the tests that must catch it. Writes benchmarks/named_mutations.json (scripts/mutation_report.py
puts it in docs/mutation.md). Exit 1 when one survives.

    python scripts/named_mutations.py [NAME ...]
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import layout  # noqa: E402

# name: (the bug, module file in the layout, the code, the mutated code, the tests that must fail)
NAMED = {
    "guard_one_sided": (
        "the divergence guard checks only the + bound", "mocosim/pipeline/cosim/master.py",
        "if max(v) > bound or min(v) < -bound:", "if max(v) > bound:", ["tests/test_master.py"]),
    "zoh_global_max": (
        "the zero-order-hold tolerance of the Lyapunov checks uses the global max of |y|",
        "mocosim/pipeline/validation/rundata.py", "ymax = np.maximum(yn[1:], yn[:-1])",
        "ymax = np.full(len(yn) - 1, yn.max())", ["tests/test_tolerances.py", "tests/test_validator_lyapunov.py"]),
    "error_dynamics_tolerance_x10": (
        "error_dynamics' tolerance times 10", "mocosim/pipeline/validation/adapters.py",
        'factor = _arg(opts, "factor", HOLD_FACTOR, file, check)',
        'factor = _arg(opts, "factor", 10 * HOLD_FACTOR, file, check)', ["tests/test_tolerances.py"]),
    "belief_instead_of_plant": (
        "the validator rebuilds the controller's believed model instead of the plant's true one",
        "mocosim/pipeline/validation/rundata.py", 'self.plant = _model_from_log(log, "plant")',
        'self.plant = _model_from_log(log, "controller")', ["tests/test_validator_lyapunov.py", "tests/test_tolerances.py"]),
    "adaptive_V_without_parameter_term": (
        "the parameter-error term 1/2 chi~^T F chi~ dropped from the adaptive V", "mocosim/controllers/passivity.py",
        "V = V + 0.5 * quadratic(model.chi() - s.chi_hat, F)", "V = V", ["tests/test_law_outputs.py"]),
    "max_error_over_first_half": (
        "max_error_after_half computed over the first half (summary.csv)", "mocosim/pipeline/validation/validate.py",
        'report.metrics["max_error_after_half"] = float(np.abs(e[second_half]).max())',
        'report.metrics["max_error_after_half"] = float(np.abs(e[~second_half]).max())', ["tests/test_batch.py"]),
    "craig_update_sign": (
        "a wrong sign in Craig's adaptive update", "mocosim/controllers/adaptive.py",
        "z = np.linalg.solve(A_hat, y)", "z = np.linalg.solve(A_hat, -y)", ["tests/test_law_outputs.py"]),
    "dq_without_sensor_latency": (
        "the sensor latency dropped on the dq connection", "mocosim/pipeline/scenario/expand.py",
        'conns.append(Connection(f"plant.{dq_out}", "controller.dq", lat.sensor, init))',
        'conns.append(Connection(f"plant.{dq_out}", "controller.dq", 0, init))', ["tests/test_wiring.py"]),
    "clean_dq_with_velocity_noise": (
        "the controller fed clean dq while velocity_noise is on", "mocosim/pipeline/scenario/expand.py",
        'dq_out = "dq_m" if (pp["velocity_noise"] > 0).any() else "dq"', 'dq_out = "dq"', ["tests/test_wiring.py"]),
}
RECORD = ROOT / "benchmarks" / "named_mutations.json"


def run_one(name: str, base: Path) -> dict:
    """Apply one named mutation to a copy of the layout `base` and run its tests (stopping at the
    first failure): killed when they fail."""
    what, module, code, mutated, tests = NAMED[name]
    with tempfile.TemporaryDirectory(prefix=f"mocosim-named-{name}-") as tmp:
        dest = Path(tmp) / "layout"
        shutil.copytree(base, dest, symlinks=True)
        path = dest / module
        text = path.read_text()
        if text.count(code) != 1:
            raise SystemExit(f"{name}: {code!r} is not once in {module} (the code moved: update NAMED)")
        path.write_text(text.replace(code, mutated))
        env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1",
               "MOCOSIM_TEST_CACHE": os.environ.get("MOCOSIM_TEST_CACHE", str(ROOT / "build" / "mutation-fmus"))}
        where = subprocess.run([sys.executable, "-c", "import mocosim; print(mocosim.__file__)"], cwd=dest,
                               capture_output=True, text=True, env=env).stdout.strip()
        if not where.startswith(str(dest)):  # the tests would run the unmutated package
            raise SystemExit(f"{name}: the layout's package is not the one imported ({where})")
        r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                           cwd=dest, capture_output=True, text=True, env=env)
    failed = re.findall(r"^FAILED (.+?)(?: - .*)?$", r.stdout, re.M)
    return {"bug": what, "module": module, "mutation": f"{code} -> {mutated}", "tests": tests,
            "killed": r.returncode == 1 and bool(failed), "killed_by": failed[0] if failed else "",
            "exit": r.returncode}


def main(argv: list[str]) -> int:
    names = argv or list(NAMED)
    unknown = [n for n in names if n not in NAMED]
    if unknown:
        print(f"unknown named mutation {unknown[0]!r} (names: {', '.join(NAMED)})", file=sys.stderr)
        return 2
    record = json.loads(RECORD.read_text()) if RECORD.is_file() else {}
    with tempfile.TemporaryDirectory(prefix="mocosim-named-") as tmp:
        base = Path(tmp) / "layout"
        layout.build(base, area="laws")  # the package as installed, with the tests and their data
        for name in names:
            record[name] = run_one(name, base)
            r = record[name]
            print(f"{name:36} {'killed by ' + r['killed_by'] if r['killed'] else 'SURVIVED (exit %d)' % r['exit']}",
                  flush=True)
    RECORD.write_text(json.dumps({k: record[k] for k in NAMED if k in record}, indent=1) + "\n")
    return 0 if all(record[n]["killed"] for n in names) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
