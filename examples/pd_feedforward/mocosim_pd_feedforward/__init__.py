"""PD with feed-forward of the reference's inertia and gravity, a law the chapter does not have:

    Gamma = A(q_d) ddq_d + Q(q_d) + Kp e + Kd e_dot

declared as mocosim's laws are (parameters with units, ports, its Lyapunov function and claims), and
found by mocosim through the entry point `mocosim.laws` of this package's pyproject.toml. For a
constant q_d it is PD with the gravity of the desired position, the chapter's [14.56]: with
Kp_j > ||dQ/dq|| the function V = E + U* of [14.55] does not increase, V_dot = -q_dot^T Kd q_dot.
Its claims are those, for regulation only; tracking a moving reference it claims nothing.

`pd_energy` is a Lyapunov function on its own (entry point `mocosim.lyapunov`), for a generic
scenario's `claims: {ctrl: {lyapunov: pd_energy, Kp: [...], Kd: [...]}}`: V = E + 1/2 e^T Kp e,
the chapter's [14.11] with V_dot = -q_dot^T Kd q_dot of [14.16].
"""
from __future__ import annotations

import numpy as np

from mocosim.controllers.block import Param
from mocosim.controllers.law import Law, Lyapunov, inertias, quadratic


class PDFeedForward(Law):
    """Gamma = A(q_d) ddq_d + Q(q_d) + Kp e + Kd e_dot; V = E + U* of [14.55] for a constant q_d."""

    name = "pd_feedforward"
    title = "PD with the reference's inertia and gravity fed forward"
    equations = "(after [14.55]-[14.56])"
    params = Law.params + (
        Param("Kp", 100.0, "n", "N m/rad", "proportional gain"),
        Param("Kd", 20.0, "n", "N m s/rad", "derivative gain"),
    )
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "bounded")
    regulation_claims = ("lyapunov_nonincreasing", "vdot_bound", "converges")

    def output(self, t, u, x):
        m = self.model
        e, de = self.errors(u)
        tau = m.A(u["q_d"]) @ u["ddq_d"] + m.Q(u["q_d"]) + self.p["Kp"] * e + self.p["Kd"] * de
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u)}

    @classmethod
    def lyapunov(cls, model, g, s):
        """V = 1/2 q_dot^T A q_dot + 1/2 e^T Kp e + U(q) - U(q_d) + e^T Q(q_d) [14.55],
        V_dot = -q_dot^T Kd q_dot (for a constant q_d)."""
        e, dq = s.e, s.dq
        V = (0.5 * quadratic(dq, inertias(model, s.q)) + 0.5 * quadratic(e, g["Kp"])
             + np.array([model.potential_energy(a) - model.potential_energy(b) + x @ model.Q(b)
                         for a, b, x in zip(s.q, s.q_d, e)]))
        return Lyapunov(V, "E + U* of [14.55], V_dot = -q_dot^T Kd q_dot", lambda: dq,
                        lambda: -quadratic(dq, g["Kd"]))


def pd_energy(model, g, s):
    """V = 1/2 q_dot^T A q_dot + 1/2 e^T Kp e [14.11], V_dot = -q_dot^T Kd q_dot [14.16] (g: Kp, Kd)."""
    dq = s.dq
    V = 0.5 * quadratic(dq, inertias(model, s.q)) + 0.5 * quadratic(s.e, np.asarray(g["Kp"], float))
    return Lyapunov(V, "E + 1/2 e^T Kp e", lambda: dq, lambda: -quadratic(dq, np.asarray(g["Kd"], float)))
