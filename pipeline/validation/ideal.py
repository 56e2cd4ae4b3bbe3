"""The ideal sampled loop: what a computed-torque claim becomes under the zero-order hold alone.

The chapter's claims are statements about the continuous loop: with an exact model, [14.22]
gives q'' = w [14.23] and the error obeys e'' + Kd e' + Kp e = 0 [14.25] ([14.34], [14.36] in
task space). Run by a computer, the torque computed at t_k is held over [t_k, t_k + h]: with an
exact model and no delay that is the best any implementation can do. This module re-simulates
that loop, independently of the law under test, from the log's initial state and reference with
the plant's true model (the plant's RK4 with its substeps, the torque held over each period):

    Gamma_k = A(q_k) w_k + H(q_k, q'_k)            [14.22] (Newton-Euler with q'' = w_k)
    w_k     = q_d''_k + Kd e'_k + Kp e_k           [14.24]   (= Kp e_k - Kd q'_k of [14.29] for a constant q_d)
    (q, q')_{k+1} = RK4 of A q'' + H = Gamma_k over [t_k, t_k+1]

and in task space Gamma_k = A J^+ (w_k - J' q') + H [14.33] with w_k of [14.35] (J^+ the
Moore-Penrose inverse; for a redundant arm the law's null-space term, the NOTE under [14.36]).
Every input is known before the run (the period, the gains, the model, the initial state, the
reference): the difference between this loop and the chapter's solution is the hold's own effect
on the claim; what the logged run adds beyond it is a delay, a model error, noise, saturation.
"""
from __future__ import annotations

import hashlib
import math
from collections import OrderedDict

import numpy as np

from mocosim.controllers.model import RobotModel
from mocosim.controllers.task import task_error


def held_step(model: RobotModel, q, dq, tau, h: float, h_int: float, v_eps: float):
    """(q, q') after h [s] under the torque tau held, by ceil(h / h_int) RK4 substeps of
    q'' = A^-1 (tau - H) with the plant's friction (the plant's own scheme, controllers/plant.py).
    The RK4 stages on q and q' apart (the same operations, element by element, as on x = (q, q'))."""
    m = max(1, math.ceil(h / h_int - 1e-9))
    dt = h / m
    h2, h6 = 0.5 * dt, dt / 6.0
    if model.Fv.any() or model.Fc.any() or model.Foff.any():
        def a(q, dq):  # q'' [rad/s^2]
            return model.forward_dynamics(q, dq, tau, v_eps)
    else:
        def a(q, dq):  # (no friction: the articulated-body algorithm alone)
            return model.aba(q, dq, tau)
    for _ in range(m):
        a1 = a(q, dq)
        dq2 = dq + h2 * a1
        a2 = a(q + h2 * dq, dq2)
        dq3 = dq + h2 * a2
        a3 = a(q + h2 * dq2, dq3)
        dq4 = dq + dt * a3
        a4 = a(q + dt * dq3, dq4)
        q, dq = q + h6 * (dq + 2 * dq2 + 2 * dq3 + dq4), dq + h6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q, dq


def exact_torque(model: RobotModel, q, dq, ddq, v_eps: float):
    """Gamma = A(q) q'' + H(q, q') with the plant's own friction law (its smooth sign)."""
    return model.inverse_dynamics(q, dq, ddq, friction=False) + model.friction(dq, v_eps)


def joint_loop(model: RobotModel, t, q0, dq0, q_d, dq_d, ddq_d, Kp, Kd, h_int: float, v_eps: float):
    """(q, q') (k, n) of the exactly modelled, undelayed computed-torque loop sampled at t [s] with
    the torque held, w of [14.24] (for a constant q_d, the only case [14.30] is judged in, the w of
    [14.29]: Kp (q_d - q) - Kd q')."""
    k = len(t)
    q = np.empty((k, len(q0)))
    dq = np.empty_like(q)
    q[0], dq[0] = q0, dq0
    for i in range(k - 1):
        w = ddq_d[i] + Kd * (dq_d[i] - dq[i]) + Kp * (q_d[i] - q[i])
        tau = exact_torque(model, q[i], dq[i], w, v_eps)
        q[i + 1], dq[i + 1] = held_step(model, q[i], dq[i], tau, float(t[i + 1] - t[i]), h_int, v_eps)
    return q, dq


def task_loop(model: RobotModel, t, q0, dq0, X_d, dX_d, ddX_d, Kp, Kd, null_space, h_int: float, v_eps: float):
    """(q, q') (k, n) of the exactly modelled, undelayed task-space loop [14.33] + [14.35]
    sampled at t with the torque held; `null_space` (Kn, Dn, q_rest) the homogeneous term
    (I - J^+ J)(Kn (q_rest - q) - Dn q') of a redundant arm, None for none."""
    k, n = len(t), len(q0)
    q = np.empty((k, n))
    dq = np.empty_like(q)
    q[0], dq[0] = q0, dq0
    eye = np.eye(n)
    for i in range(k - 1):
        J = model.jacobian(q[i])
        e_x = task_error(X_d[i], model.ee_pose(q[i]))
        w = ddX_d[i] + Kd * (dX_d[i] - J @ dq[i]) + Kp * e_x
        Jp = np.linalg.pinv(J)
        ddq = Jp @ (w - model.jdot_qdot(q[i], dq[i]))
        if null_space is not None:
            Kn, Dn, q_rest = null_space
            ddq = ddq + (eye - Jp @ J) @ (Kn * (q_rest - q[i]) - Dn * dq[i])
        tau = exact_torque(model, q[i], dq[i], ddq, v_eps)
        q[i + 1], dq[i + 1] = held_step(model, q[i], dq[i], tau, float(t[i + 1] - t[i]), h_int, v_eps)
    return q, dq


SHARED_BYTES = 64 * 2 ** 20  # what a process keeps of the loops it ran (a loop larger than this: not kept)
_SHARED: OrderedDict[str, tuple[np.ndarray, ...]] = OrderedDict()


def _digest(loop, model: RobotModel, args: tuple) -> str:
    """What a loop's result is made from: the loop, the model's dynamics (RobotModel.digest) and
    every argument (arrays by shape and values)."""
    h = hashlib.sha256(f"{loop.__module__}.{loop.__qualname__}/{model.digest()}".encode())
    for x in args:
        parts = x if isinstance(x, tuple) else (x,)
        h.update(f"|{len(parts) if isinstance(x, tuple) else -1}".encode())
        for p in parts:
            a = np.ascontiguousarray(p, dtype=float) if p is not None else None
            h.update(b"None" if a is None else f"{a.shape}".encode() + a.tobytes())
    return h.hexdigest()


def shared(loop, model: RobotModel, *args):
    """loop(model, *args) (joint_loop or task_loop), or the same loop's result this process computed
    already from the same model and arguments: a sweep's runs that differ in what the ideal loop
    leaves out (a latency, the controller's belief, a noise seed) share one. Read-only arrays; the
    least recently used are dropped beyond SHARED_BYTES."""
    key = _digest(loop, model, args)
    got = _SHARED.get(key)
    if got is not None:
        _SHARED.move_to_end(key)
        return got
    got = tuple(loop(model, *args))
    for a in got:
        a.flags.writeable = False
    if sum(a.nbytes for a in got) <= SHARED_BYTES:
        _SHARED[key] = got
        kept = sum(a.nbytes for v in _SHARED.values() for a in v)
        while kept > SHARED_BYTES:
            kept -= sum(a.nbytes for a in _SHARED.popitem(last=False)[1])
    return got
