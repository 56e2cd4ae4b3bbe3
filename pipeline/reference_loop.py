"""The same closed loop as a high-level scenario, without FMI: plant, trajectory and law
Blocks called in-process with zero latency at one rate. It is the speed floor the FMU loop is
compared against (benchmarks/) and a second implementation the FMU runs are checked against."""
from __future__ import annotations

import numpy as np

from mocosim.controllers.registry import LAWS, PLANTS, TRAJECTORIES
from mocosim.controllers.model import RobotModel

from .scenario.expand import Scenario


def run_in_process(sc: Scenario) -> dict[str, np.ndarray]:
    """q, dq, tau (k+1, n) at every instant of a zero-latency, single-rate scenario."""
    s = sc.typed
    if s.latency.sensor or s.latency.actuator:
        raise ValueError("the reference loop has no latency")
    spec = sc.spec
    n = RobotModel(spec).n
    plant = PLANTS["rigid"].create(spec, {k: v for k, v in sc.resolved["plant"].items()})
    traj = TRAJECTORIES[s.trajectory.kind].create(spec, sc.resolved["trajectory"])
    law = LAWS[s.controller.law].create(spec, sc.resolved["controller"])
    h = s.period * 1e-9
    K = s.duration // s.period
    x, z, xr = plant.initial_state(), law.initial_state(), traj.initial_state()
    u = {"tau": np.zeros(n), "u": np.zeros(n)}
    out = {"q": np.empty((K + 1, n)), "dq": np.empty((K + 1, n)), "tau": np.empty((K + 1, n))}
    t = 0.0
    for k in range(K + 1):
        if k:  # an FMU knows time as the last communication point plus the step, in floating point
            t = (k - 1) * s.period * 1e-9 + h
        y = plant.output(t, u, x)
        r = traj.output(t, {}, xr)
        measured = {"q": y["q_m"], "dq": y["dq_m"], **r}
        c = law.output(t, measured, z)
        u["tau"] = c["tau"]
        out["q"][k], out["dq"][k], out["tau"][k] = y["q"], y["dq"], c["tau"]
        if k == K:
            break
        z = law.update(t, measured, z, h)
        x = plant.update(t, u, x, h)
        xr = traj.update(t, {}, xr, h)
    return out
