"""Joint-space reference trajectories: q_d(t), dq_d(t), ddq_d(t) with exact derivatives."""
from __future__ import annotations

from typing import ClassVar, TYPE_CHECKING

import numpy as np

from .block import Block, Param, Port, Values

if TYPE_CHECKING:
    from .model import RobotModel

REFERENCE_OUTPUTS = (
    Port("q_d", "n", "rad", "desired joint position"),
    Port("dq_d", "n", "rad/s", "desired joint velocity"),
    Port("ddq_d", "n", "rad/s^2", "desired joint acceleration"),
)


class Trajectory(Block):
    """A reference Block: no inputs, outputs q_d, dq_d, ddq_d (task trajectories: X_d, dX_d, ddX_d)
    at every instant."""
    kind = "trajectory"
    needs_model = False
    inputs = ()
    outputs: ClassVar[tuple[Port, ...]] = REFERENCE_OUTPUTS
    feedthrough = {}

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, dq_d, ddq_d) at t."""
        raise NotImplementedError

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        q, dq, ddq = self.sample(t)
        return {"q_d": q, "dq_d": dq, "ddq_d": ddq}


class Constant(Trajectory):
    """q_d constant (regulation): dq_d = ddq_d = 0."""
    name = "constant"
    title = "Fixed set point"
    params = (Param("q_goal", 0.0, "n", "rad", "set point"),)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = float(self.p["T"])
        s = min(max((t - float(self.p["t_start"])) / T, 0.0), 1.0)
        D = self.p["q_goal"] - self.p["q_start"]
        pos = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        vel = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
        acc = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
        return self.p["q_start"] + D * pos, D * vel, D * acc


class Sines(Trajectory):
    """Sum of K = 3 sines per joint (persistently exciting), anchored at q_d(0) = q_offset:
    q_d = q_offset + sum_i a_i (sin(w_i t + phi_i) - sin(phi_i)); rows i of amplitude, omega and
    phase are the harmonics. The default phase -pi/2 starts at rest: a_i (1 - cos w_i t)."""
    name = "sines"
    title = "Sum of sines (persistently exciting)"
    K = 3
    params = (
        Param("q_offset", 0.0, "n", "rad", "mean position"),
        Param("amplitude", 0.0, (3, "n"), "rad", "amplitude of each harmonic, per joint"),
        Param("omega", 1.0, (3, "n"), "rad/s", "angular frequency of each harmonic"),
        Param("phase", -np.pi / 2, (3, "n"), "rad", "phase of each harmonic"),
    )

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, w, ph = self.p["amplitude"], self.p["omega"], self.p["phase"]
        arg = w * t + ph
        return (self.p["q_offset"] + (a * (np.sin(arg) - np.sin(ph))).sum(0), (a * w * np.cos(arg)).sum(0),
                (-a * w ** 2 * np.sin(arg)).sum(0))


TASK_OUTPUTS = (
    Port("X_d", 6, "m, rad", "desired pose: position, rotation vector"),
    Port("dX_d", 6, "m/s, rad/s", "desired linear and angular velocity"),
    Port("ddX_d", 6, "m/s^2, rad/s^2", "desired linear and angular acceleration"),
)


class TaskQuintic(Trajectory):
    """A straight-line quintic of the tool from its pose at q_start by `dp` (orientation held),
    and its joint-space image: q_d = g(X_d) [14.18], dq_d = J^+ dX_d [14.19],
    ddq_d = J^+ (ddX_d - J_dot dq_d) [14.20], with J^+ a generalized inverse (damped least
    squares; the null space pulls a redundant arm toward q_start)."""
    name = "task_quintic"
    title = "Task-space straight line (quintic), with inverse kinematics to joint space"
    equations = "[14.18] [14.19] [14.20] [14.21]"
    needs_model = True
    model: RobotModel  # the tool pose needs the robot
    params = (
        Param("q_start", 0.0, "n", "rad", "configuration whose tool pose starts the line"),
        Param("dp", 0.0, 3, "m", "displacement of the tool, base frame"),
        Param("t_start", 0.0, 1, "s", "start of the move"),
        Param("T", 1.0, 1, "s", "duration of the move"),
        Param("damping", 1e-6, 1, "1", "damping of the generalized inverse"),
    )
    outputs = TASK_OUTPUTS + REFERENCE_OUTPUTS

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        from .task import pose_vector

        self.X0 = pose_vector(self.model.ee_pose(p["q_start"]))

    def initial_state(self) -> np.ndarray:
        return self.p["q_start"].copy()

    def task(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = float(self.p["T"])
        s = min(max((t - float(self.p["t_start"])) / T, 0.0), 1.0)
        D = np.concatenate([self.p["dp"], np.zeros(3)])
        pos = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        vel = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
        acc = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
        return self.X0 + D * pos, D * vel, D * acc

    def _joint(self, t: float, x: np.ndarray) -> tuple[np.ndarray, ...]:
        from .task import generalized_inverse, inverse_geometry

        X, dX, ddX = self.task(t)
        m = self.model
        q = inverse_geometry(m, X, x, self.p["q_start"], damping=float(self.p["damping"]))
        Jp = generalized_inverse(m.jacobian(q), float(self.p["damping"]))
        dq = Jp @ dX
        ddq = Jp @ (ddX - m.jdot_qdot(q, dq))
        return X, dX, ddX, q, dq, ddq

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        X, dX, ddX, q, dq, ddq = self._joint(t, x)
        return {"X_d": X, "dX_d": dX, "ddX_d": ddX, "q_d": q, "dq_d": dq, "ddq_d": ddq}

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        return self._joint(t, x)[3]  # warm start of the next inverse-geometry solve
