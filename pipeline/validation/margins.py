"""Delay margin of the linearised loop: a double integrator under PD with a pure delay and a
zero-order hold, L(s) = (Kp + Kd s) e^{-s tau} / s^2 (per joint, after computed-torque
linearisation or for PD on a joint of inertia a with gains Kp/a, Kd/a).

Crossover: |Kp + j Kd w| = w^2  ->  w_c^2 = (Kd^2 + sqrt(Kd^4 + 4 Kp^2)) / 2;
phase margin PM = atan2(Kd w_c, Kp); the loop stays stable for a delay up to PM / w_c, of which
the zero-order hold already uses about h/2.
"""
from __future__ import annotations

import math

import numpy as np


def delay_margin(Kp: float, Kd: float, h: float = 0.0) -> float:
    """Largest extra delay [s] (beyond the ZOH's h/2) before the loop loses stability."""
    wc = math.sqrt((Kd ** 2 + math.sqrt(Kd ** 4 + 4 * Kp ** 2)) / 2)
    return math.atan2(Kd * wc, Kp) / wc - h / 2


def delay_margin_omega(omega: float, xi: float = 1.0, h: float = 0.0) -> float:
    """The margin for Kp = omega^2, Kd = 2 xi omega (0.6475 / omega for xi = 1)."""
    return delay_margin(omega ** 2, 2 * xi * omega, h)


def sampled_stable(Kp: float, Kd: float, h: float, delay_steps: int) -> bool:
    """Exact: spectral radius < 1 of the sampled double integrator under PD with ZOH and
    `delay_steps` samples of delay (state: x, v and the queued inputs)."""
    d = delay_steps
    n = 2 + d
    M = np.zeros((n, n))
    # input applied now: the oldest queued value, or the fresh one when d = 0
    k = np.array([-Kp, -Kd])
    if d == 0:
        Ad = np.array([[1, h], [0, 1]]) + np.outer([h * h / 2, h], k)
        M[:2, :2] = Ad
    else:
        M[:2, :2] = [[1, h], [0, 1]]
        M[0, 2 + d - 1] = h * h / 2
        M[1, 2 + d - 1] = h
        M[2, :2] = k  # newest queued input from the current state
        for i in range(1, d):
            M[2 + i, 2 + i - 1] = 1.0
    return bool(np.max(np.abs(np.linalg.eigvals(M))) < 1.0)


def sampled_loop_matrix(Kp: float, Kd: float, h: float, delay: float) -> np.ndarray:
    """The exact one-period map of the double integrator under PD with a zero-order hold and a
    delay of `delay` seconds (any value, not only whole periods), as the master runs it: the
    command sent at t_k arrives at t_k + delay and splits the step it lands in. State:
    x_k, v_k and the commands u_{k-1}, ..., u_{k-d-1} still in flight (d = floor(delay / h))."""
    d = int(math.floor(delay / h + 1e-12))
    f = delay - d * h                   # over [t_k, t_k + f] u_{k-d-1} acts, then u_{k-d}
    if f < 1e-12 * h:
        f = 0.0
    n = 2 + d + 1
    k = np.array([-Kp, -Kd])
    M = np.zeros((n, n))

    def u_row(j):  # row vector giving u_{k-j} from the state (j = 0: the fresh command)
        r = np.zeros(n)
        if j == 0:
            r[:2] = k
        else:
            r[2 + j - 1] = 1.0
        return r

    ua, ub = u_row(d + 1), u_row(d)
    g = h - f
    x = np.zeros(n); x[0] = 1.0
    v = np.zeros(n); v[1] = 1.0
    x1, v1 = x + f * v + 0.5 * f * f * ua, v + f * ua
    M[0] = x1 + g * v1 + 0.5 * g * g * ub
    M[1] = v1 + g * ub
    M[2] = u_row(0)                     # u_k joins the queue
    for i in range(1, d + 1):
        M[2 + i] = u_row(i)             # u_{k-i} moves down
    return M


def sampled_delay_margin(Kp: float, Kd: float, h: float, resolution: float = 1e-6) -> float:
    """The smallest delay [s] at which the sampled loop of `sampled_loop_matrix` loses
    stability (spectral radius 1), found by a scan in steps of h/8 and bisection."""
    def stable(L):
        return np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(Kp, Kd, h, L)))) < 1.0

    if not stable(0.0):
        return 0.0
    step = h / 8
    L = 0.0
    while stable(L + step):
        L += step
        if L > 1e3:
            return math.inf
    lo, hi = L, L + step
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)
