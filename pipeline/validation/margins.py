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
    x, v = np.eye(n)[0], np.eye(n)[1]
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


# ---- the linearised robot: gravity (and viscous friction) compensated from delayed measurements ----
def expm(A: np.ndarray) -> np.ndarray:
    """exp(A) of a small square matrix: scaling and squaring of a Taylor series (18 terms after
    scaling to a norm <= 0.5: truncation below 1e-17 relative)."""
    A = np.asarray(A, float)
    norm = float(np.abs(A).sum(axis=1).max()) if A.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = A / (2.0 ** s)
    term = np.eye(len(A))
    out = term.copy()
    for k in range(1, 19):
        term = term @ X / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def held_input_map(F: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x' = F x + B u with u held over tau: x(tau) = Phi x(0) + Gamma u (the
    matrix exponential of [[F, B], [0, 0]] tau)."""
    n, m = B.shape
    Z = np.zeros((n + m, n + m))
    Z[:n, :n], Z[:n, n:] = F * tau, B * tau
    E = expm(Z)
    return E[:n, :n], E[:n, n:]


def linearised_loop_matrix(Kp, Kd, M, D, h: float, delay: float) -> np.ndarray:
    """The exact one-period map of computed torque on the robot linearised at rest at q*, with
    the whole torque computed from the state at t_k and applied at t_k + delay (any value; the
    arrival splits the step as the master does):

        A* d'' + G d + Fv d' = Gamma - Q*                      the plant, d = q - q* (C q' is second order)
        Gamma_k = A* w_k + Q* + G d_k + Fv d'_k                [14.22] with an exact model (H linearised)
        w_k = -Kp d_k - Kd d'_k                                 [14.24] at rest ([14.29] alike)

    so that d'' = -M d - D d' + u(t) with M = A*^-1 G, D = A*^-1 Fv and u the newest command
    arrived, u_k = (M - Kp) d_k + (D - Kd) d'_k: the gravity and friction the law compensates
    with the delayed state act on the present one. Kp, Kd (n,); M, D (n, n). State: d_k, d'_k
    and the commands u_{k-1}, ..., u_{k-q-1} still in flight (q = floor(delay / h)). With M = D
    = 0 this is `sampled_loop_matrix` per joint."""
    Kp, Kd = np.asarray(Kp, float), np.asarray(Kd, float)
    n = len(Kp)
    d = int(math.floor(delay / h + 1e-12))
    f = delay - d * h
    if f < 1e-12 * h:
        f = 0.0
    F = np.block([[np.zeros((n, n)), np.eye(n)], [-np.asarray(M, float), -np.asarray(D, float)]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    K = np.hstack([np.asarray(M, float) - np.diag(Kp), np.asarray(D, float) - np.diag(Kd)])
    Pf, Gf = held_input_map(F, B, f)
    Pg, Gg = held_input_map(F, B, h - f)
    size = 2 * n + (d + 1) * n
    T = np.zeros((size, size))

    def u_rows(j):  # rows giving u_{k-j} from the state (j = 0: the fresh command K x_k)
        r = np.zeros((n, size))
        if j == 0:
            r[:, :2 * n] = K
        else:
            r[:, 2 * n + (j - 1) * n:2 * n + j * n] = np.eye(n)
        return r

    x_rows = np.hstack([np.eye(2 * n), np.zeros((2 * n, size - 2 * n))])
    T[:2 * n] = Pg @ (Pf @ x_rows + Gf @ u_rows(d + 1)) + Gg @ u_rows(d)
    T[2 * n:3 * n] = u_rows(0)                      # u_k joins the queue
    for i in range(1, d + 1):
        T[2 * n + i * n:2 * n + (i + 1) * n] = u_rows(i)  # u_{k-i} moves down
    return T


def linearised_delay_margin(Kp, Kd, M, D, h: float, resolution: float = 1e-6, upto: float = 1.0) -> float:
    """The smallest delay [s] at which `linearised_loop_matrix` loses stability (spectral radius
    1): a scan in steps of h/8, then bisection to `resolution`; inf when stable up to `upto`."""
    def stable(L):
        return np.max(np.abs(np.linalg.eigvals(linearised_loop_matrix(Kp, Kd, M, D, h, L)))) < 1.0

    if not stable(0.0):
        return 0.0
    step = h / 8
    L = 0.0
    while stable(L + step):
        L += step
        if L > upto:
            return math.inf
    lo, hi = L, L + step
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)
