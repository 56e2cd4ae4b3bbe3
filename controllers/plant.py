"""The robot plant of [14.1] with the actuator of [14.4], as a Block integrated by RK4.

    A(q) q_ddot + C(q, dq) dq + Q(q) + Fv dq + Fc s(dq) + Foff |s(dq)| = Gamma        [14.1]
    Gamma = sat(N Ka KT u)  (input_mode 1, amplifier command)  or  sat(tau)  (mode 0)  [14.4]

s(dq) = tanh(dq / v_eps), a smooth sign, so that a fixed-step integrator stays accurate near
dq = 0 (v_eps = 0 gives the discontinuous sign). Each step h is split into ceil(h / h_int) equal
RK4 substeps; Gamma is held over the step (zero-order hold).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import math

import numpy as np
import pinocchio as pin

from .block import Block, MODEL_PARAMS, Param, Port, Values
from .sensing import standard_normals

if TYPE_CHECKING:
    from .model import RobotModel


class RigidPlant(Block):
    """The robot as a plant: A(q) q'' + C(q, q') q' + Q(q) + friction = Gamma [14.1], integrated
    with RK4 at h_int; the motor chain, encoder quantisation, velocity noise and the energies it
    outputs."""
    name = "rigid"
    title = "Rigid manipulator plant (RK4)"
    equations = "[14.1] [14.4]"
    kind = "plant"
    model: RobotModel  # the plant always has its model (needs_model)
    params = (
        Param("q0", 0.0, "n", "rad", "initial joint position"),
        Param("dq0", 0.0, "n", "rad/s", "initial joint velocity"),
        Param("friction", 1, 1, "1", "1: viscous and Coulomb friction of the robot's spec; 0: none",
              integer=True, choices=(0, 1)),
        Param("v_eps", 0.001, 1, "rad/s", "velocity scale of the smooth sign tanh(dq/v_eps)", low=0.0),
        Param("h_int", 2.5e-4, 1, "s", "largest RK4 substep", above=0.0),
        Param("input_mode", 0, 1, "1", "0: torque input tau; 1: amplifier command u [14.4]", integer=True,
              choices=(0, 1)),
        Param("N", 1.0, "n", "1", "gear ratio [14.4]"),
        Param("Ka", 1.0, "n", "A/V", "amplifier gain [14.4]"),
        Param("KT", 1.0, "n", "N m/A", "torque constant [14.4]"),
        Param("tau_max", 0.0, "n", "N m", "torque saturation per joint (0: none)", low=0.0),
        Param("encoder_resolution", 0.0, "n", "rad", "quantization step of the measured position q_m (0: exact)",
              low=0.0),
        Param("velocity_noise", 0.0, "n", "rad/s", "standard deviation of the noise on the measured dq_m", low=0.0),
        Param("noise_seed", 0, 1, "1", "seed of the velocity noise", integer=True, low=0),
    ) + MODEL_PARAMS
    inputs = (
        Port("tau", "n", "N m", "joint torque command (input_mode 0)"),
        Port("u", "n", "V", "amplifier command (input_mode 1)"),
    )
    outputs = (
        Port("q", "n", "rad", "joint position"),
        Port("dq", "n", "rad/s", "joint velocity"),
        Port("tau_applied", "n", "N m", "torque acting over the step after the actuator and saturation"),
        Port("E", 1, "J", "kinetic energy 1/2 dq^T A dq"),
        Port("U", 1, "J", "potential energy"),
        Port("q_m", "n", "rad", "measured position (encoder quantization)"),
        Port("dq_m", "n", "rad/s", "measured velocity (with noise)"),
        Port("ddq", "n", "rad/s^2", "joint acceleration under the torque just applied (an ideal accelerometer)"),
    )
    feedthrough = {"tau_applied": ("tau", "u"), "ddq": ("tau", "u")}

    def __init__(self, model: RobotModel | None, p: Values, n: int | None = None) -> None:
        super().__init__(model, p, n)
        if not int(p["friction"]):
            self.model.Fv[:], self.model.Fc[:], self.model.Foff[:] = 0.0, 0.0, 0.0
        tau_max = p["tau_max"]
        self.tau_max = np.where(tau_max > 0, tau_max, np.inf)
        self.v_eps = float(p["v_eps"])
        self.h_int = float(p["h_int"])
        m = self.model
        self.has_friction = bool(np.any(m.Fv) or np.any(m.Fc) or np.any(m.Foff))
        self.ideal_sensors = not (np.any(p["encoder_resolution"] > 0) or np.any(p["velocity_noise"] > 0))

    def initial_state(self) -> np.ndarray:
        return np.concatenate([self.p["q0"], self.p["dq0"]])

    def applied_torque(self, u: Values) -> np.ndarray:
        """Gamma = sat(tau) or sat(N Ka KT u) [14.4]."""
        raw = self.p["N"] * self.p["Ka"] * self.p["KT"] * u["u"] if int(self.p["input_mode"]) else u["tau"]
        return np.clip(raw, -self.tau_max, self.tau_max)

    def output(self, t: float, u: Values, x: np.ndarray) -> Values:
        n = self.n
        q, dq = x[:n], x[n:]
        E = self.model.kinetic_energy(q, dq)
        U = self.model.potential_energy(q)
        q_m, dq_m = (q, dq) if self.ideal_sensors else (self.measured_q(q), self.measured_dq(t, dq))
        tau = self.applied_torque(u)
        return {"q": q, "dq": dq, "tau_applied": tau, "E": np.array([E]), "U": np.array([U]),
                "q_m": q_m, "dq_m": dq_m, "ddq": self._f(x, tau)[n:]}

    def measured_q(self, q: np.ndarray) -> np.ndarray:
        """q rounded to the encoder resolution."""
        res = self.p["encoder_resolution"]
        return np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q)

    def measured_dq(self, t: float, dq: np.ndarray) -> np.ndarray:
        """dq plus sigma N(0, 1) from the counter-based stream of (noise_seed, t in ns)
        (sensing.standard_normals): the same at every evaluation of an instant, in every process
        and in the native plant."""
        sigma = self.p["velocity_noise"]
        if not (sigma > 0).any():
            return dq.copy()
        return dq + sigma * standard_normals(int(self.p["noise_seed"]), int(round(t * 1e9)), self.n)

    def _f(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        n = self.n
        q, dq = x[:n], x[n:]
        if self.has_friction:
            tau = tau - self.model.friction(dq, self.v_eps)
        return np.concatenate([dq, pin.aba(self.model.model, self.model.data, q, dq, tau)])

    def update(self, t: float, u: Values, x: np.ndarray, h: float) -> np.ndarray:
        tau = self.applied_torque(u)
        m = max(1, math.ceil(h / self.h_int - 1e-9))
        dt = h / m
        f = self._f
        for _ in range(m):
            k1 = f(x, tau)
            k2 = f(x + 0.5 * dt * k1, tau)
            k3 = f(x + 0.5 * dt * k2, tau)
            k4 = f(x + dt * k3, tau)
            x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
