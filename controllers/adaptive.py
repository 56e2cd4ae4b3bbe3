"""Adaptive control: adaptive computed torque [14.74]-[14.84], passivity-based adaptive
[14.87]+[14.96], the variant with Kp [14.98], and desired compensation [14.105]-[14.106].

The estimate chi_hat has the layout of RobotModel.chi() (10 inertial parameters per body,
rotor inertia, Fv, Fc, Foff per joint: 14 n). `adapt` chooses which entries adapt (all, the
payload-carrying last body only, or the inertial ones); the others stay at the belief model's
values. chi_hat(0) is the belief model's chi (estimate0 = 0) or zero (estimate0 = 1). The
adaptation is integrated with explicit Euler at the controller's period.
"""
from __future__ import annotations

from typing import ClassVar, TYPE_CHECKING

import numpy as np

from .block import Param, Port, Values
from .computed_torque import bandwidth_gains
from .law import Law, LawCondition, Lyapunov, Motion, PassiveBlock, inertias, quadratic
from .passivity import reference_velocity_lyapunov

if TYPE_CHECKING:
    from .model import RobotModel

ADAPT_PARAMS = (
    Param("gamma", 0.1, "chi", "1", "adaptation gain F^-1 (diagonal) per parameter"),
    Param("estimate0", 0, 1, "1", "chi_hat(0): 0 the belief model's chi, 1 zero", integer=True,
          choices=(0, 1)),
    Param("adapt", 0, 1, "1", "0: all parameters, 1: last body only (payload), 2: inertial only",
          integer=True, choices=(0, 1, 2)),
)


def adapt_mask(n: int, mode: int) -> np.ndarray:
    """Which entries of chi (14 n) adapt: 0 all, 1 the last body's 10 inertial ones (the
    payload), 2 the 10 n inertial ones."""
    k = 10 * n
    mask = np.ones(14 * n, dtype=bool)
    if mode == 1:
        mask[:] = False
        mask[k - 10:k] = True
    elif mode == 2:
        mask[k:] = False
    return mask


def parameter_weights(g: Values, n: int) -> np.ndarray:
    """F of the chapter's parameter term (F^-1 = gamma, the adaptation gain) on the adapted
    entries, 0 on the others (and where gamma = 0: they do not adapt either)."""
    gamma = np.broadcast_to(np.asarray(g["gamma"], float), (14 * n,))
    on = adapt_mask(n, int(g.get("adapt", 0))) & (gamma > 0)
    F = np.zeros(14 * n)
    F[on] = 1.0 / gamma[on]
    return F


def estimated_inertia(model: RobotModel, q: np.ndarray, chi_hat: np.ndarray) -> np.ndarray:
    """A(q, chi_hat) at every sample (k, n, n), by the regressor: A_hat v = Phi(q, 0, v) chi_hat -
    Phi(q, 0, 0) chi_hat."""
    n = q.shape[1]
    z = np.zeros(n)
    out = []
    for a, c in zip(q, chi_hat):
        base = model.regressor(a, z, z) @ c
        out.append(np.column_stack([model.regressor(a, z, v) @ c - base for v in np.eye(n)]))
    return np.array(out)


def estimated_inertia_eigenvalues(model: RobotModel, q: np.ndarray, chi_hat: np.ndarray) -> np.ndarray:
    """The eigenvalues of the symmetric part of A(q, chi_hat) at every sample (k, n)."""
    A = estimated_inertia(model, q, chi_hat)
    return np.linalg.eigvalsh(0.5 * (A + A.transpose(0, 2, 1)))


class AdaptiveLaw(Law):
    """Common state and outputs of the adaptive laws."""

    outputs = (
        Port("tau", "n", "N m", "commanded joint torque"),
        Port("e", "n", "rad", "position error"),
        Port("de", "n", "rad/s", "velocity error"),
        Port("e_r", "n", "rad/s", "reference velocity error de + Lambda e"),
        Port("V", 1, "J", "the law's Lyapunov function with its belief: the parameter error is chi_belief - chi_hat"),
        Port("chi_hat", "chi", "SI", "parameter estimate (RobotModel.chi layout)"),
    )

    @classmethod
    def n_chi(cls, n: int) -> int:
        return 14 * n

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        self.mask = adapt_mask(self.n, int(p["adapt"]))
        self.chi_belief = self.model.chi()

    def initial_state(self) -> np.ndarray:
        chi0 = self.chi_belief.copy()
        if int(self.p["estimate0"]):
            chi0[self.mask] = 0.0
        return chi0

    def A_hat_times(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray) -> np.ndarray:
        """A(q, chi_hat) v by the regressor: Phi(q, 0, v) chi - Phi(q, 0, 0) chi."""
        z = np.zeros(self.n)
        m = self.model
        return (m.regressor(q, z, v) - m.regressor(q, z, z)) @ chi

    def adapt_step(self, chi: np.ndarray, Phi: np.ndarray, y: np.ndarray, h: float) -> np.ndarray:
        """chi_hat += h F^-1 Phi^T y on the adapted entries."""
        return chi + h * np.where(self.mask, self.p["gamma"] * (Phi.T @ y), 0.0)


class SlotineLiAdaptive(AdaptiveLaw):
    """Gamma = Phi(q, dq, dq_r, ddq_r) chi_hat + Kd e_r  [14.87] (+ Kp e: [14.98]),
    d chi_hat/dt = F^-1 Phi^T e_r  [14.96] (i.e. d chi~/dt = -F^-1 Phi^T e_r).
    V = 1/2 [e_r^T A e_r + chi~^T F chi~]  [14.88] (+ 1/2 e^T Kp e: [14.103]);
    V_dot = -e_r^T Kd e_r  [14.97]  (- e^T Lambda Kp e: [14.104])."""

    name = "adaptive_slotine_li"
    title = "Passivity-based adaptive (Slotine-Li)"
    equations = "[14.87] [14.88] [14.96] [14.97]"
    params = Law.params + ADAPT_PARAMS + (
        Param("Lambda", 20.0, "n", "1/s", "sliding-surface slope"),
        Param("Kd", 100.0, "n", "N m s/rad", "gain on e_r"),
    )
    claims: ClassVar[tuple[str, ...]] = ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity", "bounded")
    use_kp = False
    euler_allowance: ClassVar[str | None] = "slotine_li"
    # V non-increasing bounds it by V(0)
    parameter_bound: ClassVar[tuple[str, float] | None] = ("1/2 chi~^T F chi~ against V(0)", 1.0)

    @classmethod
    def passive_block(cls, model: RobotModel, g: Values, s: Motion) -> PassiveBlock | None:
        """[14.102], block B3: input Phi(q, q', q_r', q_r'') chi~ (chi~ = chi - chi_hat, chi `model`'s,
        on the adapted entries), output -e_r: integral >= -1/2 chi~(0)^T F chi~(0). Needs chi_hat."""
        if s.chi_hat is None:
            return None
        n = s.q.shape[1]
        tilde = (model.chi() - s.chi_hat) * adapt_mask(n, int(g.get("adapt", 0)))
        F = parameter_weights(g, n)
        L = g["Lambda"]
        e_r = s.de + L * s.e
        u = np.array([model.regressor_sl(a, b, b + er, acc) @ x for a, b, er, acc, x in
                      zip(s.q, s.dq, e_r, s.ddq_d + L * s.de, tilde)])
        return PassiveBlock(-e_r, u, 0.5 * tilde[0] @ (F * tilde[0]), "[14.102], block B3")

    def _terms(self, u: Values, chi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        e, de = self.errors(u)
        L = self.p["Lambda"]
        dq_r, ddq_r = u["dq_d"] + L * e, u["ddq_d"] + L * de
        e_r = de + L * e
        Phi = self.model.regressor_sl(u["q"], u["dq"], dq_r, ddq_r)
        return e, de, e_r, Phi

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de, e_r, Phi = self._terms(u, x)
        tau = Phi @ x + self.p["Kd"] * e_r
        if self.use_kp:
            tau = tau + self.p["Kp"] * e
        return {"tau": tau, "e": e, "de": de, "e_r": e_r, "V": self.lyapunov_now(u, chi_hat=x),
                "chi_hat": x.copy()}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """[14.88] (+ Kp: [14.103]) with the parameter term 1/2 chi~^T F chi~, V_dot [14.97]
        ([14.104]); needs chi_hat."""
        if s.chi_hat is None:
            return None
        return reference_velocity_lyapunov(model, g, s, parameter_weights(g, s.q.shape[1]))

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        _, _, e_r, Phi = self._terms(u, x)
        return self.adapt_step(x, Phi, e_r, h)


class SlotineLiAdaptiveKp(SlotineLiAdaptive):
    """[14.98]: the law of [14.87] plus Kp e; Lyapunov function [14.103], V_dot [14.104]."""

    name = "adaptive_slotine_li_kp"
    title = "Passivity-based adaptive with Kp (Landau / Sadegh-Horowitz)"
    equations = "[14.98] [14.96] [14.103] [14.104]"
    params = SlotineLiAdaptive.params + (Param("Kp", 100.0, "n", "N m/rad", "proportional gain"),)
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity", "bounded")
    use_kp = True


class DesiredCompensationAdaptive(SlotineLiAdaptive):
    """Gamma = Phi(q_d, dq_d, ddq_d) chi_hat + Kd e_r + Kp e + Kn ||e|| e_r  [14.105],
    d chi_hat/dt = F^-1 Phi^T(q_d, dq_d, ddq_d) e_r  [14.106]  (Sadegh-Horowitz)."""

    name = "adaptive_desired_compensation"
    title = "Adaptive with desired compensation (Sadegh-Horowitz)"
    equations = "[14.105] [14.106]"
    params = SlotineLiAdaptive.params + (
        Param("Kp", 100.0, "n", "N m/rad", "proportional gain"),
        Param("Kn", 10.0, 1, "N m s/rad^2", "nonlinear gain on ||e|| e_r"),
    )
    claims = ("bounded",)  # the chapter gives no gain conditions: converges is opt-in
    euler_allowance = None  # (no V_dot is claimed)
    parameter_bound = None
    passive_block = Law.passive_block  # the chapter states no block passivity for [14.105]

    def _terms(self, u: Values, chi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        e, de = self.errors(u)
        e_r = de + self.p["Lambda"] * e
        Phi = self.model.regressor(u["q_d"], u["dq_d"], u["ddq_d"])
        return e, de, e_r, Phi

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de, e_r, Phi = self._terms(u, x)
        tau = Phi @ x + self.p["Kd"] * e_r + self.p["Kp"] * e + float(self.p["Kn"]) * np.linalg.norm(e) * e_r
        return {"tau": tau, "e": e, "de": de, "e_r": e_r, "V": self.lyapunov_now(u, chi_hat=x),
                "chi_hat": x.copy()}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """The candidate of [14.103] with the parameter term; the chapter states no V_dot for
        [14.105] (Sadegh-Horowitz's conditions on Kn and the gains are not in it)."""
        if s.chi_hat is None:
            return None
        out = reference_velocity_lyapunov(model, g, s, parameter_weights(g, s.q.shape[1]))
        return Lyapunov(out.V, "[14.103] as a candidate for [14.105] (no V_dot in the chapter)", out.passive)


def craig_P(Kp: np.ndarray, Kd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p11, p12, p22) per joint of the P > 0 with a^T P + P a = -I, a = [[0, 1], [-Kp, -Kd]]
    [14.82], in closed form: p12 = 1/(2 Kp), p22 = (1 + Kp)/(2 Kp Kd), p11 = (1 + Kp)/(2 Kd) +
    Kd/(2 Kp)."""
    return (1 + Kp) / (2 * Kd) + Kd / (2 * Kp), 1 / (2 * Kp), (1 + Kp) / (2 * Kp * Kd)


def lyapunov_P(Kp: np.ndarray, Kd: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per joint j, the 2x2 P_j > 0 with a_j^T P_j + P_j a_j = -F_j I, a_j = [[0, 1], [-Kp_j, -Kd_j]]
    [14.82]; returned as (n, 2, 2)."""
    out = []
    for kp, kd, f in zip(Kp, Kd, F):
        a = np.array([[0.0, 1.0], [-kp, -kd]])
        M = np.kron(np.eye(2), a.T) + np.kron(a.T, np.eye(2))  # vec(a^T P + P a) = M vec(P)
        out.append(np.linalg.solve(M, -f * np.eye(2).reshape(-1)).reshape(2, 2))
    return np.array(out)


class AdaptiveComputedTorque(AdaptiveLaw):
    """Gamma = A(q, chi_hat) w + H(q, dq, chi_hat) = Phi(q, dq, w) chi_hat  [14.74]-[14.76],
    w = ddq_d + Kd de + Kp e  [14.75],
    d chi_hat/dt = F^-1 Phi^T(q, dq, ddq) A_hat^-1 b^T P x  [14.84], x = [e; de], a^T P + P a = -I.

    The joint accelerations ddq the adaptation needs are measured (the ddq input, e.g. the
    plant's ideal accelerometer: `acceleration: 1`, the chapter's condition) or estimated (0: the
    backward difference of the measured dq over the controller period, low-pass filtered with
    time constant T_acc). V = x^T P x (the law's part of [14.81]: the validator adds
    chi~^T F chi~ with the true chi); V_dot = -x^T x [14.85] for exact accelerations."""

    name = "adaptive_computed_torque"
    title = "Adaptive computed torque (Craig)"
    equations = "[14.74] [14.75] [14.81] [14.84]"
    params = Law.params + ADAPT_PARAMS + (
        Param("omega", 10.0, "n", "rad/s", "Kp = omega^2"),
        Param("xi", 1.0, "n", "1", "Kd = 2 xi omega"),
        Param("T_acc", 0.005, 1, "s", "time constant of the acceleration estimate's filter"),
        Param("acceleration", 1, 1, "1", "1: the measured ddq input ([14.84]'s condition); 0: the filtered "
              "backward difference of dq", integer=True, choices=(0, 1)),
    )
    inputs = Law.inputs + (Port("ddq", "n", "rad/s^2", "measured joint acceleration (acceleration = 1)"),)
    # the torque and the errors do not read ddq: only the adaptation (update) does
    feedthrough = {name: ("q", "dq", "q_d", "dq_d", "ddq_d") for name in ("tau", "e", "de", "e_r", "V", "chi_hat")}
    claims = ("lyapunov_nonincreasing", "vdot_bound", "converges", "bounded")
    euler_allowance = "craig"
    parameter_bound = ("chi~^T F chi~ against V(0)", 2.0)  # [14.81]: chi~^T F chi~ <= V <= V(0)

    @classmethod
    def conditions(cls, model: RobotModel, g: Values, s: Motion) -> list[LawCondition]:
        """[14.84] needs the joint accelerations (measured) and A_hat(q, chi_hat)^-1: A_hat positive
        definite along the run (its smallest eigenvalue above 1e-6 of the largest)."""
        measured = int(g.get("acceleration", 0)) == 1
        out = [LawCondition("measured joint accelerations of [14.84]", not measured,
                            "the plant's ddq" if measured else "the law estimates them (filtered backward difference "
                            "of q_dot)")]
        if s.chi_hat is not None:
            lam = estimated_inertia_eigenvalues(model, s.q, s.chi_hat)
            bad = (lam.min(axis=1) <= 0) | (lam.min(axis=1) <= 1e-6 * np.abs(lam).max())
            out.append(LawCondition("A_hat(q, chi_hat) positive definite, its inverse bounded ([14.84])", bad,
                                    f"smallest eigenvalue of A_hat along the run {float(np.min(lam)):.3g} (largest "
                                    f"{float(np.max(lam)):.3g})"))
        return out

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        self.Kp, self.Kd = bandwidth_gains(p, self.n)
        self.P = lyapunov_P(self.Kp, self.Kd, np.ones(self.n))

    def initial_state(self) -> np.ndarray:
        # [chi_hat, dq of the previous instant, filtered ddq, has-previous flag]
        return np.concatenate([super().initial_state(), np.zeros(2 * self.n), [0.0]])

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        k = 14 * self.n
        return x[:k], x[k:k + self.n], x[k + self.n:k + 2 * self.n], x[-1]

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        chi, _, _, _ = self._split(x)
        e, de = self.errors(u)
        w = u["ddq_d"] + self.Kd * de + self.Kp * e
        tau = self.model.regressor(u["q"], u["dq"], w) @ chi
        return {"tau": tau, "e": e, "de": de, "e_r": de + e, "V": self.lyapunov_now(u, chi_hat=chi),
                "chi_hat": chi.copy()}

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """[14.81] V = x^T P x + chi~^T F chi~ (x = [e; e_dot] per joint, a^T P + P a = -I, P in
        closed form: `craig_P`), V_dot = -x^T x [14.85] for exact accelerations. The passive
        output y = 2 A^-1 b^T P x (V_dot's sensitivity to the torque). Needs chi_hat."""
        if s.chi_hat is None:
            return None
        n = s.q.shape[1]
        p11, p12, p22 = craig_P(*bandwidth_gains(g, n))
        e, de = s.e, s.de
        V = quadratic(e, p11) + 2 * np.einsum("ki,i,ki->k", e, p12, de) + quadratic(de, p22)
        V = V + quadratic(model.chi() - s.chi_hat, parameter_weights(g, n))
        bPx = p12 * e + p22 * de
        return Lyapunov(V, "[14.81], V_dot = -x^T x [14.85]",
                        lambda: 2 * np.linalg.solve(inertias(model, s.q), bPx[..., None])[..., 0],
                        lambda: -quadratic(e, np.ones(n)) - quadratic(de, np.ones(n)))

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        chi, dq_prev, ddq_f, has_prev = self._split(x)
        if int(self.p["acceleration"]):
            ddq = u["ddq"].copy()
        else:
            raw = (u["dq"] - dq_prev) / h if has_prev else np.zeros(self.n)
            alpha = h / (float(self.p["T_acc"]) + h)
            ddq = ddq_f + alpha * (raw - ddq_f)
        e, de = self.errors(u)
        y = self.P[:, 1, 0] * e + self.P[:, 1, 1] * de  # b^T P x, per joint
        q = u["q"]
        A_hat = np.column_stack([self.A_hat_times(q, c, chi) for c in np.eye(self.n)])
        z = np.linalg.solve(A_hat, y)
        Phi = self.model.regressor(q, u["dq"], ddq)
        chi = self.adapt_step(chi, Phi, z, h)
        return np.concatenate([chi, u["dq"], ddq, [1.0]])
