"""PD control with gravity compensation, joint space ([14.11]-[14.16], [14.54], [14.56])."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .block import Param, Values
from .law import LAW_OUTPUTS, Law, LawCondition, Lyapunov, Motion, inertias, quadratic
from .pid import inertia_bound

if TYPE_CHECKING:
    from .model import RobotModel


def gravity_jacobian_norm(model: RobotModel, s: Motion, poses: int = 300) -> float:
    """max ||dQ/dq||_2 [N m/rad] over `poses` seeded poses within the joint limits and the run's
    q_d(0), q(0), q(end) (central differences of the model's Q)."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(model.model.lowerPositionLimit), model.model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.model.upperPositionLimit), model.model.upperPositionLimit, np.pi)
    qs = [rng.uniform(lo, hi) for _ in range(poses)] + [s.q_d[0], s.q[0], s.q[-1]]
    eps = 1e-6
    eye = np.eye(model.n)
    return max(float(np.linalg.norm(np.array([(model.Q(q + eps * d) - model.Q(q - eps * d)) / (2 * eps)
                                              for d in eye]).T, 2)) for q in qs)


class PDGravity(Law):
    """Gamma = Kp e - Kd dq + Q(q)  [14.12]/[14.54], or + Q(q_d) with gravity_at_desired [14.56].

    V = 1/2 dq^T A(q) dq + 1/2 e^T Kp e  [14.11];  V_dot = -dq^T Kd dq <= 0  [14.16]
    (for a constant q_d, no friction, exact gravity).
    """

    tunes_from_inertia_bound = True

    name = "pd_gravity"
    title = "PD + gravity compensation"
    equations = "[14.12] [14.54] [14.56]"
    params = Law.params + (
        Param("Kp", 100.0, "n", "N m/rad", "proportional gain"),
        Param("Kd", 20.0, "n", "N m s/rad", "derivative gain"),
        Param("gravity_at_desired", 0, 1, "1", "1: compensate Q(q_d) [14.56] instead of Q(q)", integer=True,
              choices=(0, 1)),
        Param("omega", 0.0, "n", "rad/s", "> 0: Kp = a omega^2, Kd = 2 a omega with a_j = max A_jj (as [14.10])"),
    )
    outputs = LAW_OUTPUTS
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "bounded")
    regulation_claims = ("lyapunov_nonincreasing", "vdot_bound", "converges")  # [14.11]-[14.16]: q_d constant

    @classmethod
    def conditions(cls, model: RobotModel, g: Values, s: Motion) -> list[LawCondition]:
        """[14.56] (Q(q_d) compensated) needs Kp_j > ||dQ/dq|| over the workspace."""
        if not int(g.get("gravity_at_desired", 0)):
            return []
        norm = gravity_jacobian_norm(model, s)
        kp = float(np.min(g["Kp"]))
        return [LawCondition("Kp_j > ||dQ/dq|| (the 2-norm, over the workspace) of [14.56]", not kp > norm,
                             f"min Kp = {kp:.4g} N m/rad, max ||dQ/dq|| = {norm:.4g} N m/rad")]

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        self.Kp, self.Kd = p["Kp"].copy(), p["Kd"].copy()
        tuned = p["omega"] > 0
        if tuned.any():
            a = inertia_bound(self.model)
            w = p["omega"]
            self.Kp, self.Kd = np.where(tuned, a * w ** 2, self.Kp), np.where(tuned, 2 * a * w, self.Kd)
        p["Kp"][...], p["Kd"][...] = self.Kp, self.Kd  # the gains in use, for the log and the validator

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de = self.errors(u)
        q, dq = u["q"], u["dq"]
        Kp, Kd = self.Kp, self.Kd
        Qg = self.model.Q(u["q_d"] if self.p["gravity_at_desired"] else q)
        tau = Kp * e - Kd * dq + Qg
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u)}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 dq^T A dq + 1/2 e^T Kp e [14.11], V_dot = -dq^T Kd dq [14.16]; with
        gravity_at_desired the U* of [14.55]: + U(q) - U(q_d) + e^T Q(q_d), V_dot of [14.52]."""
        e, dq = s.e, s.dq
        V = 0.5 * quadratic(dq, inertias(model, s.q)) + 0.5 * quadratic(e, g["Kp"])
        eq = "[14.11], V_dot = -q_dot^T Kd q_dot [14.16]"
        if int(g.get("gravity_at_desired", 0)):
            V = V + np.array([model.potential_energy(a) - model.potential_energy(b) + x @ model.Q(b)
                              for a, b, x in zip(s.q, s.q_d, e)])
            eq = "E + U* of [14.55], V_dot = -q_dot^T Kd q_dot [14.52]"
        return Lyapunov(V, eq, lambda: dq, lambda: -quadratic(dq, g["Kd"]))
