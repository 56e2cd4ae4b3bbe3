"""The bare C++ loop (benchmarks/bare_loop.cpp) of a computed-torque scenario with a quintic
trajectory: compiled once (build/bench/), run on the scenario's robot, gains and reference.

    python benchmarks/bare_loop.py [--duration 10]    prints us/step and q(T)
"""
from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SOURCE = Path(__file__).resolve().parent / "bare_loop.cpp"


def binary() -> Path:
    """The compiled loop (cached by source and flags)."""
    from mocosim.fmus import native

    prefix = native._prefix()
    flags = [f for f in native.FLAGS if f not in ("-shared", "-fPIC")]
    declared = native.header()  # robot.hpp includes the header generated from the Python declarations
    digest = hashlib.sha256(SOURCE.read_bytes() + (native.HERE / "robot.hpp").read_bytes() + declared.encode()
                            + " ".join(flags).encode()).hexdigest()[:12]
    exe = ROOT / "build" / "bench" / f"bare_loop_{digest}"
    if not exe.is_file():
        exe.parent.mkdir(parents=True, exist_ok=True)
        work = exe.parent / f"include_{digest}"
        work.mkdir(exist_ok=True)
        (work / "declared.hpp").write_text(declared)
        cmd = ["g++", *flags, f"-I{work}", *[f"-I{i}" for i in native.include_dirs()], str(SOURCE), "-o", str(exe),
               f"-L{prefix / 'lib'}", "-lpinocchio_default",
               f"-Wl,-rpath,{prefix / 'lib'}"]
        subprocess.run(cmd, check=True)
    return exe


def run(sc, duration_s: float) -> tuple[float, np.ndarray]:
    """(us per step, q at the end) of scenario `sc` (computed_torque, quintic, zero latency)."""
    from mocosim.controllers.model import RobotModel
    from mocosim.controllers.block import perturbed_model
    from mocosim.fmus.native import model_text

    s, res = sc.typed, sc.resolved
    assert s.controller.law == "computed_torque" and s.trajectory.kind == "quintic", "the loop of bare_loop.cpp"
    p, c, tr = res["plant"], res["controller"], res["trajectory"]
    model = perturbed_model(RobotModel(sc.spec), p)
    h = s.period * 1e-9
    m = max(1, int(np.ceil(h / float(p["h_int"]) - 1e-9)))
    omega, xi = np.unique(c["omega"]), np.unique(c["xi"])
    assert len(omega) == 1 and len(xi) == 1 and not np.any(c["Ki"]), "one omega and xi for every joint, no integral"
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "model.txt").write_text(model_text(model))
        rows = [p["q0"], np.broadcast_to(p["dq0"], (model.n,)), tr["q_start"], tr["q_goal"]]
        (Path(d) / "loop.txt").write_text(
            f"{model.n} {int(round(duration_s / h))} {h!r} {m} {float(p['v_eps'])!r} {float(omega[0])!r} "
            f"{float(xi[0])!r} {float(tr['t_start'])!r} {float(tr['T'])!r}\n"
            + "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n")
        out = subprocess.run([str(binary()), d], capture_output=True, text=True, check=True).stdout.split("\n")
    us = float(out[0].split()[1])
    return us, np.array([float(v) for v in out[1].split()[1:]])


def main(argv=None) -> int:
    sys.path.insert(0, str(ROOT))
    from mocosim.pipeline.scenario.expand import Scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args(argv)
    sc = Scenario.load(ROOT / "scenarios" / "panda_computed_torque.yaml",
                       [f"duration={args.duration}", "plant.h_int=0.001"])
    us, q = run(sc, args.duration)
    print(f"bare C++ loop: {us:.3g} us/step ({1e6 / us:.0f} steps/s); q(T) = {np.array2string(q, precision=6)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
