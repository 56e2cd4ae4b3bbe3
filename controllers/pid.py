"""Decentralised joint PID [14.5] with the triple-pole tuning [14.10]."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .block import Param, Port, Values
from .law import Law

if TYPE_CHECKING:
    from .model import RobotModel


def inertia_bound(model: RobotModel, samples: int = 200, seed: int = 0) -> np.ndarray:
    """a_j = max A_jj over `samples` configurations drawn uniformly within the joint limits
    (seeded): the largest inertia joint j sees, which the tunings of [14.10] scale by."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.model.lowerPositionLimit), model.model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.model.upperPositionLimit), model.model.upperPositionLimit, np.pi)
    a = np.zeros(model.n)
    for _ in range(samples):
        a = np.maximum(a, np.diag(model.A(rng.uniform(lo, hi))))
    return a


def triple_pole_gains(model: RobotModel, omega: float | np.ndarray, samples: int = 200,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kp, Kd, Ki of [14.10] for Delta(s) = a_j (s + omega_j)^3, a_j the inertia bound
    (`inertia_bound`), and Fv_j of the model: Kp = 3 a w^2, Kd = 3 a w - Fv, Ki = a w^3; and a."""
    a = inertia_bound(model, samples, seed)
    omega = np.asarray(omega, dtype=float)
    return 3 * a * omega ** 2, np.maximum(3 * a * omega - model.Fv, 0.0), a * omega ** 3, a


class JointPID(Law):
    """Gamma = Kp e + Kd (dq_d - dq) + Ki int e  [14.5]  (Kd (-dq) without the feed-forward).

    Gains given, or from omega_j > 0 by [14.10]. The integral is frozen while |e_j| > e_int_max
    (the proportional action suffices) or |e_j| < e_int_min (Coulomb friction would make it
    oscillate), and while the torque saturates in the direction of the error (anti-windup).
    """

    tunes_from_inertia_bound = True

    name = "pid"
    title = "Joint PID (triple-pole tuning, anti-windup)"
    equations = "[14.5] [14.10]"
    params = Law.params + (
        Param("omega", 0.0, "n", "rad/s", "triple-pole frequency; > 0 sets Kp, Kd, Ki by [14.10]"),
        Param("Kp", 100.0, "n", "N m/rad", "proportional gain (when omega = 0)"),
        Param("Kd", 10.0, "n", "N m s/rad", "derivative gain (when omega = 0)"),
        Param("Ki", 0.0, "n", "N m/(rad s)", "integral gain (when omega = 0)"),
        Param("feedforward", 1, 1, "1", "1: Kd (dq_d - dq) as in [14.5]; 0: -Kd dq", integer=True,
              choices=(0, 1)),
        Param("e_int_max", 0.0, "n", "rad", "integral frozen while |e| exceeds this (0: never)"),
        Param("e_int_min", 0.0, "n", "rad", "integral frozen while |e| is below this"),
        Param("tau_max", 0.0, "n", "N m", "torque limit for the output and anti-windup (0: none)"),
    )
    outputs = (
        Port("tau", "n", "N m", "commanded joint torque"),
        Port("e", "n", "rad", "position error q_d - q"),
        Port("de", "n", "rad/s", "velocity error dq_d - dq"),
        Port("integral", "n", "rad s", "integral of e"),
        Port("Kp_used", "n", "N m/rad", "proportional gain in use"),
    )
    claims = ("bounded",)  # the chapter gives a tuning, not a proof: converges, no_overshoot are opt-in

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        Kp, Kd, Ki = p["Kp"].copy(), p["Kd"].copy(), p["Ki"].copy()
        tuned = p["omega"] > 0
        if tuned.any():
            kp, kd, ki, _ = triple_pole_gains(self.model, np.where(tuned, p["omega"], 1.0))
            Kp, Kd, Ki = np.where(tuned, kp, Kp), np.where(tuned, kd, Kd), np.where(tuned, ki, Ki)
        self.Kp, self.Kd, self.Ki = Kp, Kd, Ki
        p["Kp"][...], p["Kd"][...], p["Ki"][...] = Kp, Kd, Ki  # the gains in use, for the log
        self.tau_max = np.where(p["tau_max"] > 0, p["tau_max"], np.inf)

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n)

    def _raw(self, u: Values, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e, de = self.errors(u)
        d = de if int(self.p["feedforward"]) else -u["dq"]
        return e, de, self.Kp * e + self.Kd * d + self.Ki * x

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        e, de, raw = self._raw(u, x)
        return {"tau": np.clip(raw, -self.tau_max, self.tau_max), "e": e, "de": de, "integral": x.copy(),
                "Kp_used": self.Kp}

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        e, _, raw = self._raw(u, x)
        active = np.ones(self.n, dtype=bool)
        if (self.p["e_int_max"] > 0).any():
            active &= ~((self.p["e_int_max"] > 0) & (np.abs(e) > self.p["e_int_max"]))
        active &= np.abs(e) >= self.p["e_int_min"]
        saturated = (np.abs(raw) > self.tau_max) & (np.sign(raw) == np.sign(e))
        active &= ~saturated
        return x + h * np.where(active, e, 0.0)
