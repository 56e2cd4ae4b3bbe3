"""Joint-space reference trajectories: q_d(t), dq_d(t), ddq_d(t) with exact derivatives."""
from __future__ import annotations

import numpy as np

from .block import Block, Param, Port

REFERENCE_OUTPUTS = (
    Port("q_d", "n", "rad", "desired joint position"),
    Port("dq_d", "n", "rad/s", "desired joint velocity"),
    Port("ddq_d", "n", "rad/s^2", "desired joint acceleration"),
)


class Trajectory(Block):
    kind = "trajectory"
    needs_model = False
    inputs = ()
    outputs = REFERENCE_OUTPUTS
    feedthrough = {}

    def output(self, t, u, x):
        q, dq, ddq = self.sample(t)
        return {"q_d": q, "dq_d": dq, "ddq_d": ddq}


class Constant(Trajectory):
    """q_d constant (regulation): dq_d = ddq_d = 0."""
    name = "constant"
    title = "Fixed set point"
    params = (Param("q_goal", 0.0, "n", "rad", "set point"),)

    def sample(self, t):
        z = np.zeros(self.n)
        return self.p["q_goal"].copy(), z, z.copy()


class Quintic(Trajectory):
    """Rest-to-rest quintic from q_start to q_goal over [t_start, t_start + T]:
    q_d = q_start + D (10 s^3 - 15 s^4 + 6 s^5), s = (t - t_start)/T, held before and after."""
    name = "quintic"
    title = "Point-to-point quintic (rest to rest)"
    params = (
        Param("q_start", 0.0, "n", "rad", "start position"),
        Param("q_goal", 0.0, "n", "rad", "goal position"),
        Param("t_start", 0.0, 1, "s", "start of the move"),
        Param("T", 1.0, 1, "s", "duration of the move"),
    )

    def sample(self, t):
        T = float(self.p["T"])
        s = min(max((t - float(self.p["t_start"])) / T, 0.0), 1.0)
        D = self.p["q_goal"] - self.p["q_start"]
        pos = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        vel = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
        acc = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
        return self.p["q_start"] + D * pos, D * vel, D * acc


class Sines(Trajectory):
    """Sum of K = 3 sines per joint (persistently exciting):
    q_d = q_offset + sum_i a_i sin(w_i t + phi_i); rows i of amplitude, omega, phase are harmonics."""
    name = "sines"
    title = "Sum of sines (persistently exciting)"
    K = 3
    params = (
        Param("q_offset", 0.0, "n", "rad", "mean position"),
        Param("amplitude", 0.0, (3, "n"), "rad", "amplitude of each harmonic, per joint"),
        Param("omega", 1.0, (3, "n"), "rad/s", "angular frequency of each harmonic"),
        Param("phase", 0.0, (3, "n"), "rad", "phase of each harmonic"),
    )

    def sample(self, t):
        a, w, ph = self.p["amplitude"], self.p["omega"], self.p["phase"]
        arg = w * t + ph
        return (self.p["q_offset"] + (a * np.sin(arg)).sum(0), (a * w * np.cos(arg)).sum(0),
                (-a * w ** 2 * np.sin(arg)).sum(0))
