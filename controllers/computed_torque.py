"""Computed torque (inverse dynamics) control, joint space [14.22]-[14.31] and task space
(resolved acceleration) [14.33]-[14.35]."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .block import Param, Port, Values
from .law import LAW_OUTPUTS, Law, Lyapunov, MEASURED_INPUTS, Motion, quadratic

if TYPE_CHECKING:
    from .model import RobotModel

GAINS = (
    Param("omega", 20.0, "n", "rad/s", "closed-loop bandwidth per joint: Kp = omega^2 [14.26]"),
    Param("xi", 1.0, "n", "1", "damping ratio per joint: Kd = 2 xi omega [14.26]"),
    Param("Ki", 0.0, "n", "1/s^3", "optional integral action on w (footnote of [14.24])"),
)


def bandwidth_gains(g: Values, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Kp = omega^2 [1/s^2], Kd = 2 xi omega [1/s] [14.26], per coordinate (n,), from the gains'
    omega and xi (one per coordinate, or one for all)."""
    omega = np.broadcast_to(np.asarray(g["omega"], float), (n,))
    return omega ** 2, 2 * np.broadcast_to(np.asarray(g["xi"], float), (n,)) * omega


class ComputedTorque(Law):
    """Gamma = A_hat(q) w + H_hat(q, dq)  [14.22],  w = ddq_d + Kd de + Kp e (+ Ki int e)  [14.24]

    With an exact model: e_ddot + Kd e_dot + Kp e = 0  [14.25], Kp = omega^2, Kd = 2 xi omega [14.26].
    V = 1/2 de^T de + 1/2 e^T Kp e, V_dot = -de^T Kd de for that error equation.
    """

    name = "computed_torque"
    title = "Computed torque, joint-space tracking"
    equations = "[14.22] [14.24] [14.26]"
    params = Law.params + GAINS
    outputs = tuple(Port("V", 1, "rad^2/s^2", "1/2 e_dot^T e_dot + 1/2 e^T Kp e (the error equation's)")
                    if p.name == "V" else p for p in LAW_OUTPUTS) + (
        Port("w", "n", "rad/s^2", "new input: the commanded acceleration"),)
    claims = ("error_dynamics", "exponential_rate", "converges", "bounded")
    error_scheme = "tracking"
    V_unit = "rad^2/s^2"  # V of the error equation [14.25]
    held_input = "w"      # the hold keeps w over a period: [14.25] sees the change of w

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Kp = omega^2, Kd = 2 xi omega [14.26]."""
        return bandwidth_gains(self.p, self.n)

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n)  # integral of e

    def w(self, u: Values, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e, e_dot, the new input w [14.24]); x is the integral of e."""
        e, de = self.errors(u)
        Kp, Kd = self.gains()
        return e, de, u["ddq_d"] + Kd * de + Kp * e + self.p["Ki"] * x

    def torque(self, u: Values, w: np.ndarray) -> np.ndarray:
        """Gamma = A_hat(q) w + H_hat(q, dq) [14.22], by Newton-Euler with ddq = w."""
        return self.model.inverse_dynamics(u["q"], u["dq"], w)  # Newton-Euler, ddq = w (§14.4.2.5)

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de, w = self.w(u, x)
        return {"tau": self.torque(u, w), "e": e, "de": de, "V": self.lyapunov_now(u), "w": w}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 e_dot^T e_dot + 1/2 e^T Kp e, V_dot = -e_dot^T Kd e_dot for the error
        equation [14.25] (Kp = omega^2, Kd = 2 xi omega); model-free, in rad^2/s^2."""
        de = s.de
        Kp, Kd = bandwidth_gains(g, de.shape[1])
        V = 0.5 * (de * de).sum(axis=1) + 0.5 * quadratic(s.e, Kp)
        return Lyapunov(V, "1/2 e_dot^T e_dot + 1/2 e^T Kp e", lambda: de, lambda: -quadratic(de, Kd))

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        return x + h * (u["q_d"] - u["q"]) if (self.p["Ki"] != 0).any() else x


class ComputedTorquePosition(ComputedTorque):
    """Regulation: w = Kp (q_d - q) - Kd dq  [14.29]  ->  q_ddot + Kd q_dot + Kp q = Kp q_d [14.30]."""

    name = "computed_torque_position"
    title = "Computed torque, position (regulation) scheme"
    equations = "[14.22] [14.29] [14.30]"
    claims = ("error_dynamics", "exponential_rate", "converges", "bounded")  # [14.30]: globally exponentially stable
    error_scheme = "position"
    regulation_claims = ("error_dynamics",)  # [14.30] for a constant q_d

    def w(self, u: Values, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e, e_dot, w = Kp e - Kd dq [14.29])."""
        e, de = self.errors(u)
        Kp, Kd = self.gains()
        return e, de, Kp * e - Kd * u["dq"] + self.p["Ki"] * x

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """1/2 e_dot^T e_dot + 1/2 e^T Kp e as a value only: it decreases under [14.30] for a
        constant q_d alone, and the chapter claims exponential stability, not this V_dot."""
        out = ComputedTorque.lyapunov(model, g, s)
        assert out is not None  # computed torque states its V
        return Lyapunov(out.V, "1/2 e_dot^T e_dot + 1/2 e^T Kp e (no V_dot claimed for [14.30])", out.passive)


class ComputedTorquePredictive(ComputedTorque):
    """Predictive dynamic control: Gamma = A_hat(q_d) w + H_hat(q_d, dq_d)  [14.31] (the model
    evaluated on the desired state, not on noisy measurements)."""

    name = "computed_torque_predictive"
    title = "Computed torque, predictive (model at the desired state)"
    equations = "[14.24] [14.31]"

    def torque(self, u: Values, w: np.ndarray) -> np.ndarray:
        """Gamma = A_hat(q_d) w + H_hat(q_d, dq_d) [14.31]."""
        return self.model.inverse_dynamics(u["q_d"], u["dq_d"], w)


TASK_INPUTS = MEASURED_INPUTS + (
    Port("X_d", 6, "m, rad", "desired pose"),
    Port("dX_d", 6, "m/s, rad/s", "desired velocity"),
    Port("ddX_d", 6, "m/s^2, rad/s^2", "desired acceleration"),
)
TASK_OUTPUTS = (
    Port("tau", "n", "N m", "commanded joint torque"),
    Port("e_x", 6, "m, rad", "task error [p_d - p, log(R_d R^T)]"),
    Port("de_x", 6, "m/s, rad/s", "task velocity error"),
    Port("V", 1, "1", "1/2 de_x^T de_x + 1/2 e_x^T Kp e_x"),
)


class TaskComputedTorque(Law):
    """Resolved acceleration: Gamma = A_hat J^+ (w - J_dot dq) + H_hat  [14.33],
    w = ddX_d + Kd (dX_d - dX) + Kp e_x  [14.35]  ->  e_x'' + Kd e_x' + Kp e_x = 0  [14.36].

    J^+ is a damped generalized inverse; for a redundant arm the null-space acceleration
    (I - J^+ J)(Kn (q_rest - q) - Dn dq) keeps the self motion from drifting (NOTE under [14.36]).
    """

    name = "task_computed_torque"
    title = "Computed torque in task space (resolved acceleration)"
    equations = "[14.33] [14.34] [14.35] [14.36]"
    inputs = TASK_INPUTS
    outputs = TASK_OUTPUTS
    V_unit = "1"  # (its V adds m^2/s^2 and rad^2/s^2: the task error's, as its port says)
    params = Law.params + (
        Param("omega", 20.0, 6, "rad/s", "task bandwidth: Kp = omega^2"),
        Param("xi", 1.0, 6, "1", "task damping: Kd = 2 xi omega"),
        Param("damping", 1e-4, 1, "1", "damping of the generalized inverse"),
        Param("q_rest", 0.0, "n", "rad", "posture the null-space term pulls toward"),
        Param("Kn", 25.0, 1, "1/s^2", "null-space stiffness"),
        Param("Dn", 10.0, 1, "1/s", "null-space damping"),
    )
    claims = ("error_dynamics", "exponential_rate", "converges", "null_space_motion", "bounded")
    error_scheme = "task"

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        from .task import generalized_inverse, task_error

        m, q, dq = self.model, u["q"], u["dq"]
        T = m.ee_pose(q)
        J = m.jacobian(q)
        e_x = task_error(u["X_d"], T)
        de_x = u["dX_d"] - J @ dq
        Kp, Kd = bandwidth_gains(self.p, 6)
        w = u["ddX_d"] + Kd * de_x + Kp * e_x
        Jp = generalized_inverse(J, float(self.p["damping"]))
        ddq = Jp @ (w - m.jdot_qdot(q, dq))
        N = np.eye(self.n) - Jp @ J
        ddq = ddq + N @ (float(self.p["Kn"]) * (self.p["q_rest"] - q) - float(self.p["Dn"]) * dq)
        tau = m.inverse_dynamics(q, dq, ddq)
        V = 0.5 * de_x @ de_x + 0.5 * e_x @ (Kp * e_x)
        return {"tau": tau, "e_x": e_x, "de_x": de_x, "V": np.array([V])}


class TaskPID(Law):
    """PID in task space mapped to the joints by J^T (Fig. 14.2), with gravity compensation:
    Gamma = J^T (Kp e_x + Kd (dX_d - dX) + Ki int e_x) + Q(q) - Dq dq (joint damping for the
    null space of a redundant arm)."""

    name = "task_pid"
    title = "Task-space PID through J^T"
    equations = "[14.5] Fig. 14.2"
    inputs = TASK_INPUTS
    outputs = TASK_OUTPUTS
    V_unit = "1"  # (as its port says)
    params = Law.params + (
        Param("Kp", 500.0, 6, "N/m, N m/rad", "task stiffness"),
        Param("Kd", 50.0, 6, "N s/m, N m s/rad", "task damping"),
        Param("Ki", 0.0, 6, "N/(m s)", "task integral gain"),
        Param("Dq", 1.0, "n", "N m s/rad", "joint damping"),
        Param("gravity", 1, 1, "1", "1: add Q(q)", integer=True, choices=(0, 1)),
    )
    claims = ("bounded",)  # no claim in the chapter: converges is opt-in

    def initial_state(self) -> np.ndarray:
        return np.zeros(6)

    def _terms(self, u: Values, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from .task import task_error

        m, q, dq = self.model, u["q"], u["dq"]
        J = m.jacobian(q)
        e_x = task_error(u["X_d"], m.ee_pose(q))
        de_x = u["dX_d"] - J @ dq
        return J, e_x, de_x

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        J, e_x, de_x = self._terms(u, x)
        F = self.p["Kp"] * e_x + self.p["Kd"] * de_x + self.p["Ki"] * x
        tau = J.T @ F - self.p["Dq"] * u["dq"]
        if int(self.p["gravity"]):
            tau = tau + self.model.Q(u["q"])
        V = 0.5 * de_x @ de_x + 0.5 * e_x @ (self.p["Kp"] * e_x)
        return {"tau": tau, "e_x": e_x, "de_x": de_x, "V": np.array([V])}

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        return x + h * self._terms(u, x)[1] if (self.p["Ki"] != 0).any() else x
