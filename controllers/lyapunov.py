"""Lyapunov-based laws of [Wen 88], [14.71]-[14.73], with U* = 1/2 e^T Kp e (-dU*/dq = Kp e)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .block import Param, Values
from .law import Law, LawCondition, Lyapunov, Motion, inertias, quadratic

if TYPE_CHECKING:
    from .model import RobotModel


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
        Param("variant", 71, 1, "1", "equation number: 71, 72 or 73", integer=True,
              choices=(71, 72, 73)),
        Param("friction_comp", 1, 1, "1", "1: add the believed friction torque of dq", integer=True,
              choices=(0, 1)),
    )
    # [Wen 88] gives no rate: exponential_rate is opt-in, with one
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "bounded")
    no_lyapunov = ("[14.73]: the chapter gives no Lyapunov function for it (Wen's has a cross term e^T A e_dot and "
                   "gain conditions the chapter does not state)")

    @classmethod
    def conditions(cls, model: RobotModel, g: Values, s: Motion) -> list[LawCondition]:
        """V decreases under [14.71] while Kd + sym C(q, q_d') > 0, under [14.72] while
        Kd - sym C(q, q') > 0 (the V_dot of `lyapunov`): its smallest eigenvalue along the run."""
        variant = int(g.get("variant", 71))
        if variant not in (71, 72):
            return []
        v71 = variant == 71
        Kd = np.diag(np.broadcast_to(np.asarray(g["Kd"], float), (s.q.shape[1],)))
        lams: list[float] = []
        for q, v in zip(s.q, s.dq_d if v71 else s.dq):
            Cv = model.C(q, v)
            S = 0.5 * (Cv + Cv.T)
            lams.append(float(np.linalg.eigvalsh(Kd + S if v71 else Kd - S)[0]))
        lam = np.array(lams)  # N m s/rad
        what = "Kd + sym C(q, q_d')" if v71 else "Kd - sym C(q, q')"
        return [LawCondition(f"{what} positive definite along the run (V_dot <= 0 of [14.{variant}])", lam <= 0,
                             f"its smallest eigenvalue {float(lam.min()):.4g} N m s/rad")]

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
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
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u)}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 e'^T A e' + U* (U* = 1/2 e^T Kp e) with each variant's exact V_dot (derived
        from its error equation; 1/2 e'^T A_dot e' = e'^T C(q, q') e'):
          [14.71] A e'' + Kd e' + Kp e = -(C(q, q') + C(q, q_d')) e':  V_dot = -e'^T Kd e' - e'^T C(q, q_d') e'
          [14.72] A e'' + Kd e' + Kp e = 0:                           V_dot = -e'^T Kd e' + e'^T C(q, q') e'
          [14.73] no V_dot: the chapter gives no Lyapunov function for it (Wen's has a cross term
          e^T A e' and gain conditions the chapter does not state)."""
        de = s.de
        V = 0.5 * quadratic(de, inertias(model, s.q)) + 0.5 * quadratic(s.e, g["Kp"])
        variant = int(g.get("variant", 71))
        if variant not in (71, 72):
            return Lyapunov(V, "1/2 e'^T A e' + U* (no Lyapunov function for [14.73] in the chapter)", lambda: de)
        if variant == 71:
            return Lyapunov(V, "1/2 e'^T A e' + U* ([14.71]), V_dot = -e'^T Kd e' - e'^T C(q, q_d') e'", lambda: de,
                            lambda: -quadratic(de, g["Kd"]) - np.array([x @ model.C(a, b) @ x for a, b, x in
                                                                        zip(s.q, s.dq_d, de)]))
        return Lyapunov(V, "1/2 e'^T A e' + U* ([14.72]), V_dot = -e'^T Kd e' + e'^T C(q, q') e'", lambda: de,
                        lambda: -quadratic(de, g["Kd"]) + np.array([x @ model.C(a, b) @ x for a, b, x in
                                                                    zip(s.q, s.dq, de)]))
