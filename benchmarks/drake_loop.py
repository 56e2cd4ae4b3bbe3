"""The reference loop in Drake, for comparison (used by closed_loop.py when pydrake imports):
panda (fingers welded), InverseDynamicsController with Kp = omega^2, Kd = 2 omega, its torque
through a ZeroOrderHold at 1 kHz into a discrete MultibodyPlant (time step 1 ms), tracking a
cubic spline through the same start and goal as the quintic of panda_computed_torque.yaml.

As a process (closed_loop.py times it whole, against `mocosim run`):

    python benchmarks/drake_loop.py '{"duration": 10, "q0": [...], "q_goal": [...], "t_start": 0.2, "T": 1.2,
                                      "omega": 20, "urdf": "/path/to/panda.urdf"}'
"""
from __future__ import annotations

import time

import numpy as np


def drake_steps_per_s(duration: float, q0, q_goal, t_start: float, T: float, omega: float,
                      urdf_path: str | None = None) -> float:
    from pydrake.all import (DiagramBuilder, InverseDynamicsController, MultibodyPlant, Parser,
                             PiecewisePolynomial, Simulator, TrajectorySource, ZeroOrderHold)

    import logging

    logging.getLogger("drake").setLevel(logging.ERROR)  # the URDF's unsupported tags, at every parse
    if urdf_path is None:
        urdf_path = panda_urdf()
    with open(urdf_path) as f:
        urdf = f.read()
    for j in ("panda_finger_joint1", "panda_finger_joint2"):  # 7 DOF, as our model
        urdf = urdf.replace(f'<joint name="{j}" type="prismatic">', f'<joint name="{j}" type="fixed">')
    h = 1e-3
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=h))
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0"))
    for i in range(1, 8):  # the URDF has no transmissions: one actuator per arm joint
        joint = plant.GetJointByName(f"panda_joint{i}")
        plant.AddJointActuator(f"act{i}", joint)
    plant.Finalize()
    n = plant.num_positions()
    kp, kd = np.full(n, omega ** 2), np.full(n, 2 * omega)
    ctrl = builder.AddSystem(InverseDynamicsController(plant, kp, np.zeros(n), kd, False))
    times = [0.0, t_start, t_start + T, max(duration, t_start + T + 1.0)]
    knots = np.column_stack([q0, q0, q_goal, q_goal])
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, knots, np.zeros(n), np.zeros(n))
    src = builder.AddSystem(TrajectorySource(traj, output_derivative_order=1))
    zoh = builder.AddSystem(ZeroOrderHold(h, n))
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port_estimated_state())
    builder.Connect(src.get_output_port(), ctrl.get_input_port_desired_state())
    builder.Connect(ctrl.get_output_port_control(), zoh.get_input_port())
    builder.Connect(zoh.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    plant.SetPositions(ctx, np.asarray(q0, dtype=float))
    sim.Initialize()
    t = time.perf_counter()
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - t
    q_end = plant.GetPositions(ctx)
    assert np.abs(q_end - traj.value(duration).ravel()).max() < 0.05, "the Drake loop did not track"
    return duration / h / wall


def panda_urdf() -> str:
    """The panda URDF the benchmark's Drake loop loads (example-robot-data's, as mocosim's model)."""
    from mocosim.controllers.robots import example_robot_data_dir

    return str(example_robot_data_dir() / "robots" / "panda_description" / "urdf" / "panda.urdf")


if __name__ == "__main__":  # the whole process: imports, diagram, simulation (no mocosim import)
    import json
    import sys

    a = json.loads(sys.argv[1])
    print(drake_steps_per_s(a["duration"], a["q0"], a["q_goal"], a["t_start"], a["T"], a["omega"], a["urdf"]))
