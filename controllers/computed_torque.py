"""Computed torque (inverse dynamics) control in joint space ([14.22]-[14.31])."""
from __future__ import annotations

import numpy as np

from .block import Param
from .law import Law

GAINS = (
    Param("omega", 20.0, "n", "rad/s", "closed-loop bandwidth per joint: Kp = omega^2 [14.26]"),
    Param("xi", 1.0, "n", "1", "damping ratio per joint: Kd = 2 xi omega [14.26]"),
)


class ComputedTorque(Law):
    """Gamma = A_hat(q) w + H_hat(q, dq)  [14.22],  w = ddq_d + Kd de + Kp e  [14.24]

    With an exact model: e_ddot + Kd e_dot + Kp e = 0  [14.25], Kp = omega^2, Kd = 2 xi omega [14.26].
    V = 1/2 de^T de + 1/2 e^T Kp e, V_dot = -de^T Kd de for that error equation.
    """

    name = "computed_torque"
    title = "Computed torque, joint-space tracking"
    equations = "[14.22] [14.24] [14.26]"
    params = Law.params + GAINS
    claims = ("error_dynamics", "exponential_rate", "converges", "bounded")

    def gains(self):
        omega, xi = self.p["omega"], self.p["xi"]
        return omega ** 2, 2 * xi * omega

    def output(self, t, u, x):
        e, de = self.errors(u)
        Kp, Kd = self.gains()
        w = u["ddq_d"] + Kd * de + Kp * e
        tau = self.model.inverse_dynamics(u["q"], u["dq"], w)  # Newton-Euler with ddq = w (§14.4.2.5)
        V = 0.5 * de @ de + 0.5 * e @ (Kp * e)
        return {"tau": tau, "e": e, "de": de, "V": np.array([V])}
