"""The chapter's claims as small composable checks over sampled signals.

Each check takes arrays (time t [s] of shape (k,), signals of shape (k,) or (k, n)) and a
tolerance, and returns a CheckResult: the verdict, the margin (>= 0 when it holds: how far
from failing; < 0: by how much it fails), where the worst point is, and a one-line detail.
They know nothing of logs or laws (pipeline/validate.py feeds them).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class CheckResult:
    check: str
    passed: bool | None          # None: skipped
    margin: float = float("nan")
    t_worst: float | None = None
    detail: str = ""
    values: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return "skip" if self.passed is None else ("pass" if self.passed else "fail")


def skipped(name: str, why: str) -> CheckResult:
    return CheckResult(name, None, detail=why)


def _norm_rows(x):
    x = np.asarray(x, dtype=float)
    return np.abs(x) if x.ndim == 1 else np.abs(x).max(axis=1)


def lyapunov_nonincreasing(t, V, tol) -> CheckResult:
    """V(t_{k+1}) <= V(t_k) + tol_k for every step (tol: scalar or per step, shape (k-1,))."""
    t, V = np.asarray(t, float), np.asarray(V, float)
    dV = np.diff(V)
    tol = np.broadcast_to(np.asarray(tol, float), dV.shape)
    excess = dV - tol
    k = int(np.argmax(excess)) if len(excess) else 0
    frac = float(np.mean(excess > 0)) if len(excess) else 0.0
    worst = float(dV[k]) if len(dV) else 0.0
    ok = bool((excess <= 0).all())
    scale = max(float(np.abs(V).max()), 1e-300)
    detail = (f"worst increase {worst:.3g} ({worst / scale:.2e} of max V) at t = {t[k + 1]:.4g} s; "
              f"{100 * frac:.2f}% of steps above tolerance")
    return CheckResult("lyapunov_nonincreasing", ok, float(-excess[k]) if len(excess) else 0.0,
                       float(t[k + 1]) if len(t) > 1 else None, detail,
                       {"worst_increase": worst, "fraction_violating": frac, "worst_relative": worst / scale})


def vdot_bound(t, V, Vdot, tol) -> CheckResult:
    """V_{k+1} - V_k against the closed-form V_dot integrated by the trapezoid rule over the step:
    |dV_k - h (Vdot_k + Vdot_{k+1}) / 2| <= tol_k."""
    t, V, Vdot = np.asarray(t, float), np.asarray(V, float), np.asarray(Vdot, float)
    h = np.diff(t)
    resid = np.diff(V) - h * 0.5 * (Vdot[1:] + Vdot[:-1])
    tol = np.broadcast_to(np.asarray(tol, float), resid.shape)
    excess = np.abs(resid) - tol
    k = int(np.argmax(excess))
    ok = bool((excess <= 0).all())
    return CheckResult("vdot_bound", ok, float(-excess[k]), float(t[k + 1]),
                       f"worst |dV - integral of V_dot| = {abs(resid[k]):.3g} (tolerance {tol[k]:.3g}) at "
                       f"t = {t[k + 1]:.4g} s; {100 * np.mean(excess > 0):.2f}% of steps above",
                       {"worst_residual": float(abs(resid[k])), "fraction_violating": float(np.mean(excess > 0))})


def converges(t, e, eps: float, t_settle: float) -> CheckResult:
    """|e(t)|_inf <= eps for all t >= t_settle."""
    t = np.asarray(t, float)
    m = _norm_rows(e)
    sel = t >= t_settle - 1e-12
    if not sel.any():
        return skipped("converges", f"the run ends before t_settle = {t_settle:g} s")
    k = int(np.flatnonzero(sel)[np.argmax(m[sel])])
    return CheckResult("converges", bool(m[k] <= eps), float(eps - m[k]), float(t[k]),
                       f"max |e| after {t_settle:g} s = {m[k]:.3g} (eps {eps:.3g}) at t = {t[k]:.4g} s",
                       {"max_error_after_settle": float(m[k])})


def exponential_rate(t, e, rate: float, t_from: float = 0.0, down_to: float = 0.01) -> CheckResult:
    """The decay rate of |e| fitted by least squares on log |e| from t_from until |e| first falls
    below `down_to` times its value at t_from (beyond, a residual floor would bias the fit)
    is at least `rate` [1/s]."""
    t = np.asarray(t, float)
    m = _norm_rows(e)
    start = int(np.searchsorted(t, t_from - 1e-12))
    below = np.flatnonzero(m[start:] < down_to * max(m[start], 1e-300))
    stop = start + (int(below[0]) if len(below) else len(m) - start)
    sel = np.zeros(len(t), dtype=bool)
    sel[start:stop] = m[start:stop] > 0
    if sel.sum() < 10:
        return skipped("exponential_rate", "too few samples above the noise floor to fit a rate")
    slope = float(np.polyfit(t[sel], np.log(m[sel]), 1)[0])
    fitted = -slope
    return CheckResult("exponential_rate", bool(fitted >= rate), fitted - rate, None,
                       f"fitted decay rate {fitted:.3g} 1/s (required >= {rate:.3g})", {"rate": fitted})


def _expm_2x2(kp: float, kd: float, t: np.ndarray) -> np.ndarray:
    """exp(a t) for a = [[0, 1], [-kp, -kd]], via Cayley-Hamilton: alpha0 I + alpha1 a."""
    disc = complex(kd * kd - 4 * kp)
    l1, l2 = (-kd + np.sqrt(disc)) / 2, (-kd - np.sqrt(disc)) / 2
    t = np.asarray(t, float)
    if abs(l1 - l2) < 1e-7 * max(1.0, abs(l1)):
        lam = (l1 + l2) / 2
        a1 = t * np.exp(lam * t)
        a0 = np.exp(lam * t) * (1 - lam * t)
    else:
        a1 = (np.exp(l1 * t) - np.exp(l2 * t)) / (l1 - l2)
        a0 = np.exp(l1 * t) - a1 * l1
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    out = a0.real[:, None, None] * np.eye(2) + a1.real[:, None, None] * a
    return out


def error_dynamics_solution(t, e0, de0, Kp, Kd) -> np.ndarray:
    """e(t) of e'' + Kd e' + Kp e = 0 [14.25] from e(t0), e'(t0), per joint (k, n)."""
    t = np.asarray(t, float) - float(t[0])
    out = np.empty((len(t), len(e0)))
    for j in range(len(e0)):
        E = _expm_2x2(float(Kp[j]), float(Kd[j]), t)
        out[:, j] = E[:, 0, 0] * e0[j] + E[:, 0, 1] * de0[j]
    return out


def error_dynamics(t, e, de, Kp, Kd, tol: float) -> CheckResult:
    """The logged e(t) follows e'' + Kd e' + Kp e = 0 from the logged e(0), e'(0) within tol
    (absolute, rad)."""
    ref = error_dynamics_solution(t, np.asarray(e)[0], np.asarray(de)[0], Kp, Kd)
    dev = np.abs(np.asarray(e) - ref).max(axis=1)
    k = int(np.argmax(dev))
    scale = float(np.abs(np.asarray(e)[0]).max())
    rel = f"{dev[k] / scale:.2%} of |e(0)|; " if scale > 0 else ""
    return CheckResult("error_dynamics", bool(dev[k] <= tol), float(tol - dev[k]), float(t[k]),
                       f"max deviation from the solution of [14.25] {dev[k]:.3g} rad "
                       f"({rel}tolerance {tol:.3g}) at t = {t[k]:.4g} s",
                       {"max_deviation": float(dev[k]), "solution": ref})


def energy_balance(t, H, power_in_step, loss_step, tol: float) -> CheckResult:
    """H(t_k) - H(0) = sum of the energy delivered minus the friction losses up to t_k
    ([14.44]-[14.45]); per-step energies are given; tol absolute [J]."""
    t, H = np.asarray(t, float), np.asarray(H, float)
    work = np.concatenate([[0.0], np.cumsum(np.asarray(power_in_step) - np.asarray(loss_step))])
    resid = (H - H[0]) - work
    k = int(np.argmax(np.abs(resid)))
    return CheckResult("energy_balance", bool(abs(resid[k]) <= tol), float(tol - abs(resid[k])), float(t[k]),
                       f"max |H(t) - H(0) - (work in - friction losses)| = {abs(resid[k]):.3g} J "
                       f"(tolerance {tol:.3g} J) at t = {t[k]:.4g} s", {"residual": resid})


def passivity(t, work_in, H0: float, H_min: float, tol: float) -> CheckResult:
    """integral_0^t q_dot^T Gamma >= -(H(0) - H_min) for all t (beta = H(0) with the energy
    measured from its lower bound H_min) [14.45]."""
    t = np.asarray(t, float)
    w = np.asarray(work_in, float)
    beta = H0 - H_min
    k = int(np.argmin(w))
    margin = float(w[k] + beta + tol)
    return CheckResult("passivity", bool(margin >= 0), margin, float(t[k]),
                       f"min integral of q_dot^T Gamma = {w[k]:.4g} J >= -beta = {-beta:.4g} J", {"beta": beta})


def skew_symmetry(t, quad, scale, tol: float) -> CheckResult:
    """max |x^T (A_dot - 2C) x| / scale <= tol along the run."""
    r = np.abs(np.asarray(quad, float)) / np.maximum(np.asarray(scale, float), 1e-300)
    k = int(np.argmax(r))
    return CheckResult("skew_symmetry", bool(r[k] <= tol), float(tol - r[k]), float(np.asarray(t)[k]),
                       f"max |x^T (A_dot - 2C) x| / (|x|^2 |A_dot|) = {r[k]:.3g} (tolerance {tol:.3g})")


def bounded(t, named: dict[str, tuple[np.ndarray, float]]) -> CheckResult:
    """Every named signal stays finite and within its bound: {name: (values, bound)}."""
    t = np.asarray(t, float)
    worst_name, worst_ratio, worst_t = "", -np.inf, None
    for name, (values, bound) in named.items():
        m = _norm_rows(values) if np.ndim(values) else np.abs(values)
        if not np.isfinite(m).all():
            k = int(np.flatnonzero(~np.isfinite(m))[0])
            return CheckResult("bounded", False, -np.inf, float(t[k]), f"{name} is not finite at t = {t[k]:.4g} s")
        k = int(np.argmax(m))
        ratio = m[k] / bound if bound > 0 else 0.0
        if ratio > worst_ratio:
            worst_name, worst_ratio, worst_t = name, ratio, float(t[k])
    return CheckResult("bounded", bool(worst_ratio <= 1.0), float(1.0 - worst_ratio), worst_t,
                       f"closest to its bound: {worst_name} at {100 * worst_ratio:.1f}% of it (t = {worst_t:.4g} s)")


def no_overshoot(t, q, q_start, q_goal, tol: float) -> CheckResult:
    """Rest-to-rest: no joint passes its goal by more than tol (relative to its move)."""
    q = np.asarray(q, float)
    D = np.asarray(q_goal, float) - np.asarray(q_start, float)
    moving = np.abs(D) > 1e-9
    if not moving.any():
        return skipped("no_overshoot", "no joint moves")
    over = (q - q_goal) * np.sign(D)  # > 0: beyond the goal
    rel = np.where(moving, over / np.where(moving, np.abs(D), 1.0), -np.inf)
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
    worst = float(max(rel[k, j], 0.0))
    return CheckResult("no_overshoot", bool(worst <= tol), float(tol - worst), float(t[k]),
                       f"largest overshoot {100 * worst:.3g}% of the move (joint {j + 1}; tolerance {100 * tol:.3g}%)")
