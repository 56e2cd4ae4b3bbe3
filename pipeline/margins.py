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
