"""RobotModel: the rigid manipulator of [14.1] over pinocchio.

    Gamma = A(q) q_ddot + C(q, q_dot) q_dot + Q(q) + diag(q_dot) Fv + diag(sign q_dot) Fc   [14.1]
          = A(q) q_ddot + H(q, q_dot)                                                      [14.2]
          = Phi(q, q_dot, q_ddot) chi                                                      [14.3]

A includes the rotor inertia reflected to the link side (pinocchio's `armature`). An asymmetric
Coulomb friction is carried by an offset term Foff*|sign(q_dot)| (Tc+ = Fc + Foff, Tc- = -Fc + Foff).
Units: q [rad], q_dot [rad/s], Gamma [N m], energies [J].
"""
from __future__ import annotations

import copy
import hashlib
from functools import cached_property
from typing import Any

import numpy as np
import pinocchio as pin

from .robots import robot_spec

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _vec(value: Any, n: int, default: float = 0.0) -> np.ndarray:
    if value is None:
        return np.full(n, default)
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise ValueError(f"expected {n} values, got {a.size}")
    return a.copy()


def inertia_from_parameters(pi: np.ndarray) -> pin.Inertia:
    """pin.Inertia from [m, mc, I about the origin], also for a massless body (m = 0)."""
    if abs(pi[0]) > 1e-12:
        return pin.Inertia.FromDynamicParameters(pi)
    I = np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])
    return pin.Inertia(0.0, np.zeros(3), I)


class RobotModel:
    """Dynamics, kinematics, energies and regressors of one robot (one spec, one belief)."""

    def __init__(self, spec: dict[str, Any]) -> None:
        self.spec = copy.deepcopy(spec)
        full = pin.buildModelFromXML(spec["urdf"])
        locked = [full.getJointId(j) for j in spec.get("locked_joints") or []]
        if any(j >= full.njoints for j in locked):
            raise ValueError(f"unknown locked joint in {spec.get('locked_joints')}")
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        m = self.model
        if m.nq != m.nv:
            raise ValueError("only robots with revolute/prismatic joints (nq == nv) are supported")
        self.n = m.nv
        m.gravity.linear = np.asarray(spec.get("gravity", [0, 0, -9.81]), dtype=float)
        m.armature = _vec(spec.get("armature"), self.n)
        self.Fv = _vec(spec.get("Fv"), self.n)      # [N m s/rad]
        self.Fc = _vec(spec.get("Fc"), self.n)      # [N m]
        self.Foff = _vec(spec.get("Foff"), self.n)  # [N m]
        tau_max = spec.get("tau_max")
        if tau_max == "urdf":
            self.tau_max = np.asarray(m.effortLimit, dtype=float).copy()
        else:
            self.tau_max = _vec(tau_max, self.n, default=np.inf)
        self.joint_names = [str(name) for name in list(m.names)[1:]]
        ee = spec.get("ee_frame") or m.frames[len(m.frames) - 1].name
        if not m.existFrame(ee):
            raise ValueError(f"end-effector frame {ee!r} is not in the URDF")
        self.ee_frame = ee
        self.ee_id = m.getFrameId(ee)
        self.q_home = _vec(spec.get("q_home"), self.n)
        self.data = m.createData()
        self.payload: dict[str, Any] = dict(mass=0.0, com=[0.0, 0.0, 0.0])
        self.param_error = 0.0

    # ---- construction -------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str) -> "RobotModel":
        """A built-in robot by name (panda, ur5, planar2, puma560) or any URDF path."""
        return cls(robot_spec(name_or_path))

    def copy(self) -> "RobotModel":
        """An independent copy (its own pinocchio model and data)."""
        other = RobotModel(self.spec)
        other.model = self.model.copy()
        other.data = other.model.createData()
        other.Fv, other.Fc, other.Foff = self.Fv.copy(), self.Fc.copy(), self.Foff.copy()
        other.payload = copy.deepcopy(self.payload)
        other.param_error = self.param_error
        return other

    def with_payload(self, mass: float, com: Any = (0.0, 0.0, 0.0)) -> "RobotModel":
        """This robot carrying a point mass [kg] at `com` [m] in the end-effector frame."""
        other = self.copy()
        if mass:
            frame = other.model.frames[other.ee_id]
            I_payload = pin.Inertia(float(mass), np.asarray(com, dtype=float), np.zeros((3, 3)))
            jid = frame.parentJoint
            other.model.inertias[jid] = other.model.inertias[jid] + frame.placement.act(I_payload)
            other.data = other.model.createData()
        other.payload = dict(mass=float(mass) + self.payload["mass"], com=list(map(float, com)))
        return other

    def with_param_error(self, rel: float, seed: int | None = None) -> "RobotModel":
        """Inertial parameters of every body scaled by (1 + delta): delta = rel, or, with a seed,
        drawn uniformly in [-rel, rel] per body. Scaling a whole body keeps it physical."""
        other = self.copy()
        if rel:
            nb = other.model.njoints - 1
            delta = (np.full(nb, rel) if seed is None
                     else np.random.default_rng(seed).uniform(-rel, rel, nb))
            for i in range(nb):
                I = other.model.inertias[i + 1]
                other.model.inertias[i + 1] = inertia_from_parameters(I.toDynamicParameters() * (1.0 + delta[i]))
            other.data = other.model.createData()
        other.param_error = float(rel)
        return other

    def digest(self) -> str:
        """SHA-256 of what the dynamics and the kinematics compute from: per joint its type, axis
        and placement and its body's inertial parameters (a payload or a parameter error included),
        the rotor inertia, gravity, friction, the end-effector frame and its placement (two models
        with the same digest give the same A, H, ABA and poses)."""
        m, h = self.model, hashlib.sha256()
        for i in range(m.njoints):
            joint = m.joints[i]
            axis = getattr(joint.extract(), "axis", None) if i else None  # (an unaligned joint's; else its type)
            h.update(joint.shortname().encode() + (np.asarray(axis, dtype=float).tobytes() if axis is not None else b""))
            h.update(np.ascontiguousarray(m.jointPlacements[i].homogeneous, dtype=float).tobytes())
            h.update(np.ascontiguousarray(m.inertias[i].toDynamicParameters(), dtype=float).tobytes())
        f = m.frames[self.ee_id]
        h.update(f"{self.ee_frame}/{f.parentJoint}".encode())
        h.update(np.ascontiguousarray(f.placement.homogeneous, dtype=float).tobytes())
        for v in (m.armature, m.gravity.linear, self.Fv, self.Fc, self.Foff, self.tau_max):
            h.update(np.ascontiguousarray(v, dtype=float).tobytes())
        return h.hexdigest()

    # ---- dynamics -----------------------------------------------------------------
    def A(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix A(q) (symmetric, rotor inertia included) [kg m^2]."""
        return pin.crba(self.model, self.data, q).copy()

    def C(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Christoffel Coriolis/centrifugal matrix: A_dot - 2C is skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, dq).copy()

    def Q(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques Q(q) = dU/dq [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def friction(self, dq: np.ndarray, v_eps: float = 0.0) -> np.ndarray:
        """Fv dq + Fc s + Foff |s|, s = sign(dq), or tanh(dq/v_eps) when v_eps > 0 [N m]."""
        s = np.tanh(dq / v_eps) if v_eps > 0 else np.sign(dq)
        return self.Fv * dq + self.Fc * s + self.Foff * np.abs(s)

    def H(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """H(q, dq) = C dq + Q + friction [14.2]."""
        return pin.nonLinearEffects(self.model, self.data, q, dq) + self.friction(dq)

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, friction: bool = True) -> np.ndarray:
        """Gamma of [14.1] (Newton-Euler + rotor inertia + friction)."""
        tau = pin.rnea(self.model, self.data, q, dq, ddq).copy()
        return tau + self.friction(dq) if friction else tau

    def rnea_cw(self, q: np.ndarray, v: np.ndarray, w: np.ndarray, a: np.ndarray) -> np.ndarray:
        """A(q) a + C(q, v) w + Q(q) from three Newton-Euler calls (C is bilinear-symmetric)."""
        m, d = self.model, self.data
        z = np.zeros(self.n)
        return pin.rnea(m, d, q, z, a) + 0.25 * (pin.rnea(m, d, q, v + w, z) - pin.rnea(m, d, q, v - w, z))

    def aba(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q_ddot = A^-1 (Gamma - C dq - Q), friction left out (articulated-body algorithm)."""
        return pin.aba(self.model, self.data, q, dq, tau).copy()

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, v_eps: float = 0.0) -> np.ndarray:
        """q_ddot = A^-1 (Gamma - H) (articulated-body algorithm)."""
        return pin.aba(self.model, self.data, q, dq, tau - self.friction(dq, v_eps)).copy()

    # ---- energies -----------------------------------------------------------------
    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """E = 1/2 dq^T A(q) dq [J] (rotor inertia included) [14.38]."""
        return 0.5 * float(dq @ self.A(q) @ dq)

    def potential_energy(self, q: np.ndarray) -> float:
        """U(q) [J], with dU/dq = Q(q)."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    # ---- kinematics ---------------------------------------------------------------
    def ee_pose(self, q: np.ndarray) -> np.ndarray:
        """4x4 homogeneous pose of the end-effector frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_id].homogeneous.copy()

    def joint_origins(self, q: np.ndarray) -> np.ndarray:
        """(njoints + 1, 3) [m]: the base, every joint's origin and the end effector, in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([np.zeros(3)] + [self.data.oMi[j].translation.copy() for j in range(1, self.model.njoints)]
                        + [self.data.oMf[self.ee_id].translation.copy()])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """6xn Jacobian (linear; angular) of the end-effector, LOCAL_WORLD_ALIGNED."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, LWA).copy()

    def jdot_qdot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """J_dot q_dot (6): x_ddot = J q_ddot + J_dot q_dot (classical acceleration)."""
        pin.forwardKinematics(self.model, self.data, q, dq, np.zeros(self.n))
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.ee_id, LWA)
        return np.concatenate([a.linear, a.angular])

    # ---- regressors ---------------------------------------------------------------
    @cached_property
    def n_inertial(self) -> int:
        """The number of inertial parameters in chi: 10 per body."""
        return 10 * (int(self.model.njoints) - 1)

    def chi(self) -> np.ndarray:
        """Parameter vector of [14.3]: per body [m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
        (inertia about the joint frame origin), then rotor inertia (n), Fv (n), Fc (n), Foff (n)."""
        inertial = np.concatenate([self.model.inertias[i].toDynamicParameters()
                                   for i in range(1, self.model.njoints)])
        return np.concatenate([inertial, self.model.armature, self.Fv, self.Fc, self.Foff])

    def _friction_columns(self, dq_viscous: np.ndarray, dq_sign: np.ndarray) -> np.ndarray:
        s = np.sign(dq_sign)
        return np.hstack([np.diag(dq_viscous), np.diag(s), np.diag(np.abs(s))])

    def regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Phi(q, dq, ddq) of [14.3]: Phi @ chi == inverse_dynamics(q, dq, ddq)."""
        Y = pin.computeJointTorqueRegressor(self.model, self.data, q, dq, ddq).copy()
        return np.hstack([Y, np.diag(ddq), self._friction_columns(dq, dq)])

    def regressor_sl(self, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray) -> np.ndarray:
        """Slotine-Li Phi(q, dq, dq_r, ddq_r) of [14.94]:
        Phi chi = A ddq_r + C(q, dq) dq_r + Q + Fv dq_r + Fc sign(dq) + Foff |sign(dq)|."""
        m, d = self.model, self.data
        z = np.zeros(self.n)
        Y = (pin.computeJointTorqueRegressor(m, d, q, z, ddq_r)
             + 0.25 * (pin.computeJointTorqueRegressor(m, d, q, dq + dq_r, z)
                       - pin.computeJointTorqueRegressor(m, d, q, dq - dq_r, z)))
        return np.hstack([Y, np.diag(ddq_r), self._friction_columns(dq_r, dq)])

    def set_chi(self, chi: Any) -> None:
        """Rebuild the dynamic parameters from a chi vector (used by the adaptive laws)."""
        chi = np.asarray(chi, dtype=float)
        n, k = self.n, self.n_inertial
        for i in range(1, self.model.njoints):
            self.model.inertias[i] = inertia_from_parameters(chi[10 * (i - 1):10 * i])
        self.model.armature = chi[k:k + n].copy()
        self.Fv, self.Fc, self.Foff = chi[k + n:k + 2 * n], chi[k + 2 * n:k + 3 * n], chi[k + 3 * n:k + 4 * n]
