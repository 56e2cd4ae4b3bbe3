"""Passivity-based tracking control ([14.57], [14.67], [14.69]).

All three use the robot's own structure: A(q) a + C(q, dq) w + Q(q) is computed with three
Newton-Euler calls (RobotModel.rnea_cw), since C is bilinear-symmetric; the belief model's
friction is compensated (the chapter neglects or compensates it)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .block import Param, Port, Values
from .law import LAW_OUTPUTS, Law, Lyapunov, Motion, PassiveBlock, inertias, quadratic

if TYPE_CHECKING:
    from .model import RobotModel

KPKD = (
    Param("Kp", 100.0, "n", "N m/rad", "proportional gain"),
    Param("Kd", 20.0, "n", "N m s/rad", "derivative gain"),
    Param("friction_comp", 1, 1, "1", "1: add the believed friction torque of dq", integer=True,
          choices=(0, 1)),
)


class PadenPanja(Law):
    """Gamma = A(q) ddq_d + C(q, dq) dq_d + Q(q) + Kp e + Kd de  [14.57].
    V = 1/2 de^T A de + 1/2 e^T Kp e, V_dot = -de^T Kd de (no friction) [Paden 88]."""

    name = "paden_panja"
    title = "Passivity-based tracking (Paden-Panja)"
    equations = "[14.57] [14.58]"
    params = Law.params + KPKD
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity", "bounded")

    def feedforward(self, u: Values) -> np.ndarray:
        """A(q) ddq_d + C(q, dq) dq_d + Q(q) (+ the believed friction) [14.57]."""
        m = self.model
        tau = m.rnea_cw(u["q"], u["dq"], u["dq_d"], u["ddq_d"])
        return tau + m.friction(u["dq"]) if int(self.p["friction_comp"]) else tau

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de = self.errors(u)
        tau = self.feedforward(u) + self.p["Kp"] * e + self.p["Kd"] * de
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u)}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 e_dot^T A e_dot + 1/2 e^T Kp e, V_dot = -e_dot^T Kd e_dot [Paden 88]."""
        de = s.de
        V = 0.5 * quadratic(de, inertias(model, s.q)) + 0.5 * quadratic(s.e, g["Kp"])
        return Lyapunov(V, "1/2 e_dot^T A e_dot + 1/2 e^T Kp e", lambda: de, lambda: -quadratic(de, g["Kd"]))

    @classmethod
    def passive_block(cls, model: RobotModel, g: Values, s: Motion) -> PassiveBlock | None:
        """[14.64]: block B2 of [14.58], input tau = Kp e + Kd e_dot (B1's output), output -e_dot:
        integral of -e_dot^T tau >= -1/2 e_dot(0)^T A(q(0)) e_dot(0)."""
        return cls._block_b2(model, g, s, s.e, "[14.64], block B2 of [14.58]")

    @staticmethod
    def _block_b2(model: RobotModel, g: Values, s: Motion, x: np.ndarray, eq: str) -> PassiveBlock:
        de = s.de
        return PassiveBlock(-de, g["Kp"] * x + g["Kd"] * de, 0.5 * de[0] @ model.A(s.q[0]) @ de[0], eq)


class PadenPanjaFiltered(PadenPanja):
    """Gamma = A ddq_d + C(q, dq) dq_d + Q + Kp e~ + Kd de, with de~/dt = -Lambda e~ + de  [14.67]:
    H(s) = Kd + Kp (sI + Lambda)^-1 is strictly positive real [14.66].
    V = 1/2 de^T A de + 1/2 e~^T Kp e~, V_dot = -de^T Kd de - e~^T Lambda Kp e~."""

    name = "paden_panja_filtered"
    title = "Passivity-based tracking, filtered error"
    equations = "[14.66] [14.67] [14.68]"
    params = PadenPanja.params + (Param("Lambda", 5.0, "n", "1/s", "filter pole"),)
    outputs = LAW_OUTPUTS + (Port("e_tilde", "n", "rad", "filtered error"),)
    # e~ -> 0 and e_dot -> 0, "but unfortunately we cannot conclude that e -> 0" (§14.5.4)
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity", "bounded")  # converges: e~, e_dot
    error_signal = "e_tilde_and_de"

    @classmethod
    def passive_block(cls, model: RobotModel, g: Values, s: Motion) -> PassiveBlock | None:
        """[14.64] for [14.68]: block B2 with input tau = Kp e~ + Kd e_dot."""
        assert s.e_tilde is not None  # the filtered law's motion carries e~
        return cls._block_b2(model, g, s, s.e_tilde, "[14.64] for [14.68], block B2")

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n)

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de = self.errors(u)
        tau = self.feedforward(u) + self.p["Kp"] * x + self.p["Kd"] * de
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u, e_tilde=x), "e_tilde": x.copy()}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 e_dot^T A e_dot + 1/2 e~^T Kp e~, V_dot = -e_dot^T Kd e_dot - e~^T Lambda Kp e~."""
        de, et = s.de, s.e_tilde
        assert et is not None  # the filtered law's motion carries e~
        V = 0.5 * quadratic(de, inertias(model, s.q)) + 0.5 * quadratic(et, g["Kp"])
        return Lyapunov(V, "1/2 e_dot^T A e_dot + 1/2 e~^T Kp e~", lambda: de,
                        lambda: -quadratic(de, g["Kd"]) - quadratic(et, g["Lambda"] * g["Kp"]))

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        _, de = self.errors(u)
        return x + h * (-self.p["Lambda"] * x + de)


class SlotineLi(PadenPanja):
    """Reference velocity law: Gamma = A(q) ddq_r + C(q, dq) dq_r + Q(q) + Kp e + Kd e_r  [14.69],
    dq_r = dq_d + Lambda e, e_r = de + Lambda e = dq_r - dq.
    V = 1/2 e_r^T A e_r + 1/2 e^T Kp e  ([14.103] without the parameter term),
    V_dot = -e_r^T Kd e_r - e^T Lambda Kp e  [14.104]."""

    name = "passivity_reference_velocity"
    title = "Passivity-based tracking, reference velocity (Slotine-Li)"
    equations = "[14.69] [14.70] [14.103] [14.104]"
    params = PadenPanja.params + (Param("Lambda", 5.0, "n", "1/s", "sliding-surface slope"),)
    outputs = LAW_OUTPUTS + (Port("e_r", "n", "rad/s", "reference velocity error dq_r - dq"),)
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity", "bounded")

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de = self.errors(u)
        L = self.p["Lambda"]
        dq_r, ddq_r = u["dq_d"] + L * e, u["ddq_d"] + L * de
        e_r = de + L * e
        m = self.model
        tau = m.rnea_cw(u["q"], u["dq"], dq_r, ddq_r) + self.p["Kp"] * e + self.p["Kd"] * e_r
        if int(self.p["friction_comp"]):
            tau = tau + m.friction(u["dq"])
        return {"tau": tau, "e": e, "de": de, "V": self.lyapunov_now(u), "e_r": e_r}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """V = 1/2 e_r^T A e_r + 1/2 e^T Kp e [14.103] without the parameter term, V_dot =
        -e_r^T Kd e_r - e^T Lambda Kp e [14.104]; the passive output e_r."""
        return reference_velocity_lyapunov(model, g, s)

    @classmethod
    def passive_block(cls, model: RobotModel, g: Values, s: Motion) -> PassiveBlock | None:
        """The e_r analogue of [14.64] for [14.70]: input tau = Kp e + Kd e_r, output -e_r,
        beta = 1/2 e_r(0)^T A(q(0)) e_r(0)."""
        e_r = s.de + g["Lambda"] * s.e
        return PassiveBlock(-e_r, g["Kp"] * s.e + g["Kd"] * e_r, 0.5 * e_r[0] @ model.A(s.q[0]) @ e_r[0],
                            "the e_r analogue of [14.64] for [14.70]")


def reference_velocity_lyapunov(model: RobotModel, g: Values, s: Motion, F: np.ndarray | None = None) -> Lyapunov:
    """V = 1/2 e_r^T A e_r [14.88] (+ 1/2 e^T Kp e with a Kp gain: [14.103]), e_r = e_dot +
    Lambda e; V_dot = -e_r^T Kd e_r [14.97] (- e^T Lambda Kp e: [14.104]). With the weights F
    (the adaptive laws, F = 1/gamma on the adapted parameters) + 1/2 chi~^T F chi~, chi~ =
    model.chi() - chi_hat: the parameter error as `model` has it."""
    e, de = s.e, s.de
    L = g["Lambda"]
    e_r = de + L * e
    V = 0.5 * quadratic(e_r, inertias(model, s.q))
    eq = "[14.88], V_dot = -e_r^T Kd e_r [14.97]"
    kp = "Kp" in g
    if kp:
        V = V + 0.5 * quadratic(e, g["Kp"])
        eq = "[14.103], V_dot = -e_r^T Kd e_r - e^T Lambda Kp e [14.104]"
    if F is not None:
        V = V + 0.5 * quadratic(model.chi() - s.chi_hat, F)
    return Lyapunov(V, eq, lambda: e_r, lambda: -quadratic(e_r, g["Kd"]) - (quadratic(e, L * g["Kp"]) if kp else 0.0))
