"""Lyapunov-based laws of [Wen 88], [14.71]-[14.73], with U* = 1/2 e^T Kp e (-dU*/dq = Kp e)."""
from __future__ import annotations

import numpy as np

from .block import Param
from .law import Law


class WenLyapunov(Law):
    """variant 71: Gamma = A(q) ddq_d + C(q, dq_d) dq_d + Q(q) + Kp e + Kd de    [14.71]
    variant 72: Gamma = A(q) ddq_d + C(q, dq) dq + Q(q) + Kp e + Kd de        [14.72]
    variant 73: Gamma = A(q_d) ddq_d + C(q_d, dq_d) dq_d + Q(q_d) + Kp e + Kd de  [14.73]
    V = 1/2 de^T A(q) de + 1/2 e^T Kp e (the energy part of Wen's candidates): it decreases under
    71 while Kd + sym C(q, dq_d) > 0 and under 72 while Kd - sym C(q, dq) > 0 (the validator
    checks both, and that condition); under 73 it is not a Lyapunov function (Wen's adds a cross
    term e^T A de, with gain conditions the chapter does not give)."""

    name = "lyapunov_wen"
    title = "Lyapunov-based tracking (Wen)"
    equations = "[14.71] [14.72] [14.73]"
    params = Law.params + (
        Param("Kp", 100.0, "n", "N m/rad", "proportional gain (U* = 1/2 e^T Kp e)"),
        Param("Kd", 20.0, "n", "N m s/rad", "derivative gain"),
        Param("variant", 71, 1, "1", "equation number: 71, 72 or 73", integer=True),
        Param("friction_comp", 1, 1, "1", "1: add the believed friction torque of dq", integer=True),
    )
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "exponential_rate", "bounded")

    def output(self, t, u, x):
        m = self.model
        q, dq, qd, dqd, ddqd = u["q"], u["dq"], u["q_d"], u["dq_d"], u["ddq_d"]
        e, de = self.errors(u)
        v = int(self.p["variant"])
        if v == 71:
            ff = m.A(q) @ ddqd + m.C(q, dqd) @ dqd + m.Q(q)
        elif v == 72:
            ff = m.A(q) @ ddqd + m.C(q, dq) @ dq + m.Q(q)
        elif v == 73:
            ff = m.inverse_dynamics(qd, dqd, ddqd, friction=False)
        else:
            raise ValueError(f"variant must be 71, 72 or 73, got {v}")
        tau = ff + self.p["Kp"] * e + self.p["Kd"] * de
        if int(self.p["friction_comp"]):
            tau = tau + m.friction(dq)
        V = 0.5 * de @ m.A(q) @ de + 0.5 * e @ (self.p["Kp"] * e)
        return {"tau": tau, "e": e, "de": de, "V": np.array([V])}
