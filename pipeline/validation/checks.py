"""The chapter's claims as small composable checks over sampled signals.

Each check takes arrays (time t [s] of shape (k,), signals of shape (k,) or (k, n)) and a
tolerance, and returns a CheckResult: the verdict, the margin (>= 0 when it holds: how far
from failing; < 0: by how much it fails), where the worst point is, and a one-line detail.
They know nothing of logs or laws (pipeline/validation/adapters.py feeds them).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class CheckResult:
    """The verdict of one check (passed, failed, or None: not judged), its margin, where it failed
    first and worst, and the detail."""
    check: str
    passed: bool | None          # None: skipped (not judged)
    margin: float = float("nan")
    t_worst: float | None = None
    detail: str = ""
    values: dict = field(default_factory=dict)
    unit: str = ""               # of the margin
    t_first: float | None = None  # the first violation [s]
    source: str = ""             # provenance: 'chapter [14.104]', 'project expectation', ... (pipeline/validation/claims.py)

    @property
    def verdict(self) -> str:
        """holds, FAIL or not judged."""
        return "skip" if self.passed is None else ("pass" if self.passed else "fail")


def skipped(name: str, why: str) -> CheckResult:
    """A check not judged, with the reason."""
    return CheckResult(name, None, detail=why)


def _norm_rows(x):
    x = np.asarray(x, dtype=float)
    return np.abs(x) if x.ndim == 1 else np.abs(x).max(axis=1)


def _first(t, bad) -> float | None:
    idx = np.flatnonzero(bad)
    return float(t[idx[0]]) if len(idx) else None


def _when(t_first) -> str:
    return "" if t_first is None else f"; first violation at t = {t_first:.4g} s"


def lyapunov_nonincreasing(t, V, tol, budget: float = np.inf, zoh=None, unit: str = "") -> CheckResult:
    """V(t_{k+1}) <= V(t_k) + tol_k for every step, and the increases add up to at most
    `budget` over the run: sum_k max(dV_k, 0) <= budget (no slow creep). `budget` must come
    from a priori quantities (V(0), the gains, the period); tol_k (scalar or per step, shape
    (k-1,)) is capped by it. `zoh` (per step) is the part of an increase the zero-order hold
    explains, reported in the detail only."""
    t, V = np.asarray(t, float), np.asarray(V, float)
    dV = np.diff(V)
    if not len(dV):
        return skipped("lyapunov_nonincreasing", "fewer than two samples")
    tol = np.minimum(np.broadcast_to(np.asarray(tol, float), dV.shape), budget)
    excess = dV - tol
    creep = np.cumsum(np.maximum(dV, 0.0))
    step_ok = excess <= 0
    creep_ok = creep <= budget
    ok = bool(step_ok.all() and creep_ok.all() and np.isfinite(V).all())
    k = int(np.argmax(excess))
    kmax = int(np.argmax(dV))
    frac = float(np.mean(~step_ok))
    t_first = _first(t[1:], ~step_ok | ~creep_ok)
    margin = float(min(-excess[k], budget - creep[-1]))
    worst = float(dV[kmax])
    detail = (f"{'holds' if ok else 'FAIL'}: worst increase {worst:.3g}{' ' + unit if unit else ''} at "
              f"t = {t[kmax + 1]:.4g} s (V(0) = {V[0]:.3g}); increases add up to {creep[-1]:.3g} "
              f"(allowed {budget:.3g}); {100 * frac:.2f}% of steps above their tolerance{_when(t_first)}")
    if zoh is not None and worst > 0:
        z = float(np.broadcast_to(np.asarray(zoh, float), dV.shape)[kmax])
        detail += f"; the zero-order hold explains up to {min(z, worst):.3g} of the worst increase"
    return CheckResult("lyapunov_nonincreasing", ok, margin, float(t[kmax + 1]), detail,
                       {"worst_increase": worst, "fraction_violating": frac, "total_increase": float(creep[-1]),
                        "budget": float(budget), "V0": float(V[0]), "allowed": V[:-1] + tol}, unit, t_first)


def vdot_bound(t, V, Vdot, tol, budget: float = np.inf, unit: str = "", judged=None) -> CheckResult:
    """V_{k+1} - V_k against the closed-form V_dot integrated by the trapezoid rule over the step:
    |dV_k - h (Vdot_k + Vdot_{k+1}) / 2| <= tol_k (capped by `budget`), and the residuals add up
    to at most `budget` over the run. `judged` (per step, default all): the steps the identity is
    checked over (a foreign log's gap, where no sample says what happened, is not)."""
    t, V, Vdot = np.asarray(t, float), np.asarray(V, float), np.asarray(Vdot, float)
    h = np.diff(t)
    if not len(h):
        return skipped("vdot_bound", "fewer than two samples")
    resid = np.abs(np.diff(V) - h * 0.5 * (Vdot[1:] + Vdot[:-1]))
    resid = np.where(np.isfinite(resid), resid, np.inf)
    if judged is not None:
        resid = np.where(np.asarray(judged, bool), resid, 0.0)
    tol = np.minimum(np.broadcast_to(np.asarray(tol, float), resid.shape), budget)
    excess = resid - tol
    total = np.cumsum(resid)
    bad = (excess > 0) | (total > budget)
    ok = not bad.any()
    k = int(np.argmax(resid))
    t_first = _first(t[1:], bad)
    return CheckResult("vdot_bound", ok, float(min(-excess.max(), budget - total[-1])), float(t[k + 1]),
                       f"{'holds' if ok else 'FAIL'}: worst |dV - integral of V_dot| = {resid[k]:.3g}"
                       f"{' ' + unit if unit else ''} (tolerance {tol[k]:.3g}) at t = {t[k + 1]:.4g} s; "
                       f"residuals add up to {total[-1]:.3g} (allowed {budget:.3g}); "
                       f"{100 * np.mean(excess > 0):.2f}% of steps above{_when(t_first)}",
                       {"worst_residual": float(resid[k]), "fraction_violating": float(np.mean(excess > 0)),
                        "total_residual": float(total[-1]), "budget": float(budget)}, unit, t_first)


def converges(t, e, eps: float, t_settle: float, names=None) -> CheckResult:
    """|e(t)|_inf <= eps for all t >= t_settle (skipped when the log ends before t_settle: the
    validator fails a run that ended early before asking)."""
    t = np.asarray(t, float)
    ea = np.abs(np.asarray(e, float))
    m = _norm_rows(e)
    sel = t >= t_settle - 1e-12
    if not sel.any():
        return skipped("converges", f"the log ends at {t[-1]:.4g} s, before t_settle = {t_settle:g} s")
    m = np.where(np.isfinite(m), m, np.inf)
    k = int(np.flatnonzero(sel)[np.argmax(m[sel])])
    j = int(np.argmax(ea[k])) if ea.ndim == 2 else 0
    joint = f" (joint {names[j]})" if names is not None and j < len(names) else ""
    ok = bool(m[k] <= eps)
    t_first = _first(t, sel & (m > eps))
    return CheckResult("converges", ok, float(eps - m[k]), float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: max |e| after {t_settle:g} s = {m[k]:.3g} rad{joint} "
                       f"(eps {eps:.3g} rad) at t = {t[k]:.4g} s{_when(t_first)}",
                       {"max_error_after_settle": float(m[k])}, "rad", t_first)


def exponential_rate(t, e, rate: float, t_from: float = 0.0, down_to: float = 0.01,
                     floor: float = 0.0) -> CheckResult:
    """The decay rate of |e| is at least `rate` [1/s]: least squares on log of the envelope
    env(t) = max_{s >= t} |e(s)| (non-increasing; a growing or non-decaying error has rate <= 0)
    from t_from until env first falls below `down_to` times env(t_from) or to `floor`. From
    |e(t_from)| <= floor the claim is that |e| stays below the floor."""
    t = np.asarray(t, float)
    m = _norm_rows(e)
    m = np.where(np.isfinite(m), m, np.inf)
    start = int(np.searchsorted(t, t_from - 1e-12))
    if start >= len(t) - 1:
        return skipped("exponential_rate", f"the log ends before t_from = {t_from:g} s")
    env = np.maximum.accumulate(m[start:][::-1])[::-1]
    m0 = float(m[start])
    if m0 <= floor:
        peak = float(env[0])
        ok = peak <= floor
        return CheckResult("exponential_rate", ok, floor - peak, float(t[start + int(np.argmax(m[start:]))]),
                           f"{'holds' if ok else 'FAIL'}: |e({t_from:g} s)| = {m0:.3g} rad is at the floor "
                           f"{floor:.3g} rad (nothing to fit); |e| then reaches {peak:.3g} rad",
                           {"rate": float("nan"), "peak": peak}, "rad",
                           _first(t[start:], m[start:] > floor))
    stop_at = max(down_to * float(env[0]), floor)
    below = np.flatnonzero(env <= stop_at)
    stop = int(below[0]) + 1 if len(below) else len(env)
    tt, ee = t[start:start + stop], env[:stop]
    if len(tt) < 3 or not np.isfinite(ee).all():
        fitted = -np.inf if not np.isfinite(ee).all() else float(np.log(ee[0] / ee[-1]) / max(tt[-1] - tt[0], 1e-300))
    else:
        fitted = -float(np.polyfit(tt, np.log(np.maximum(ee, 1e-300)), 1)[0])
    grows = float(m[-1]) > m0
    win = m[start:start + stop]
    third = len(win) // 3
    # still growing at the end of the window: its last third peaks above its middle third
    tail_grows = third >= 3 and float(win[2 * third:].max()) > float(win[third:2 * third].max())
    ok = bool(fitted >= rate and not grows and not tail_grows)
    detail = (f"{'holds' if ok else 'FAIL'}: fitted decay rate of the envelope of |e| {fitted:.3g} 1/s "
              f"(required >= {rate:.3g}) over [{tt[0]:.4g}, {tt[-1]:.4g}] s")
    if grows:
        detail += f"; |e| grows from {m0:.3g} to {m[-1]:.3g} rad"
    elif tail_grows:
        detail += (f"; |e| grows again at the end: peak {win[2 * third:].max():.3g} rad in the last third "
                   f"against {win[third:2 * third].max():.3g} rad before")
    return CheckResult("exponential_rate", ok, fitted - rate, None, detail, {"rate": fitted}, "1/s")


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


def error_dynamics_solution(t, e0, de0, Kp, Kd, derivative: bool = False):
    """e(t) of e'' + Kd e' + Kp e = 0 [14.25] from e(t0), e'(t0), per joint (k, n); with
    `derivative`, (e, e') both in closed form."""
    t = np.asarray(t, float) - float(t[0])
    out = np.empty((len(t), len(e0)))
    dout = np.empty((len(t), len(e0)))
    for j in range(len(e0)):
        E = _expm_2x2(float(Kp[j]), float(Kd[j]), t)
        out[:, j] = E[:, 0, 0] * e0[j] + E[:, 0, 1] * de0[j]
        dout[:, j] = E[:, 1, 0] * e0[j] + E[:, 1, 1] * de0[j]
    return (out, dout) if derivative else out


def error_dynamics(t, e, de, Kp, Kd, tol: float, e0=None, de0=None, t0=None, names=None,
                   eq: str = "[14.25]") -> CheckResult:
    """The logged e(t) follows e'' + Kd e' + Kp e = 0 from e(t0), e'(t0) (default: the first
    logged sample) within tol (absolute, rad)."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    e0 = e[0] if e0 is None else np.asarray(e0, float)
    de0 = np.asarray(de, float)[0] if de0 is None else np.asarray(de0, float)
    t0 = float(t[0]) if t0 is None else float(t0)
    ref = error_dynamics_solution(np.concatenate([[t0], t]), e0, de0, Kp, Kd)[1:]
    dev_j = np.abs(e - ref)
    dev = np.where(np.isfinite(dev_j).all(axis=1), dev_j.max(axis=1), np.inf)
    k = int(np.argmax(dev))
    j = int(np.argmax(np.where(np.isfinite(dev_j[k]), dev_j[k], np.inf)))
    joint = f" (joint {names[j]})" if names is not None and j < len(names) else ""
    scale = float(np.abs(e0).max())
    rel = f"{dev[k] / scale:.2%} of |e(0)|; " if scale > 0 and np.isfinite(dev[k]) else ""
    ok = bool(dev[k] <= tol)
    t_first = _first(t, dev > tol)
    return CheckResult("error_dynamics", ok, float(tol - dev[k]), float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: max deviation from the solution of {eq} {dev[k]:.3g} rad"
                       f"{joint} ({rel}tolerance {tol:.3g} rad) at t = {t[k]:.4g} s{_when(t_first)}",
                       {"max_deviation": float(dev[k]), "solution": ref}, "rad", t_first)


def sampled_error_dynamics(t, e, e_ideal, e_chapter, factor: float, floor: float, names=None,
                           eq: str = "[14.25]", unit: str = "rad", label: str = "joint") -> CheckResult:
    """The logged e follows the ideal sampled loop of the error equation `eq` (e_ideal: the same
    loop with an exact model, no delay and the zero-order hold, from the same initial state and
    reference) within `factor` times the hold's own effect H = max |e_ideal - e_chapter| (e_chapter:
    the chapter's continuous solution) plus `floor`: max |e - e_ideal| <= factor H + floor, so
    that max |e - e_chapter| <= (1 + factor) H + floor. Every array (k, n); `label` names a
    coordinate of `names` (joint, axis)."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    e_ideal, e_chapter = np.asarray(e_ideal, float), np.asarray(e_chapter, float)
    hold = float(np.abs(e_ideal - e_chapter).max()) if e.size else 0.0
    tol = factor * hold + floor
    dev_j = np.abs(e - e_ideal)
    dev = np.where(np.isfinite(dev_j).all(axis=1), dev_j.max(axis=1), np.inf)
    k = int(np.argmax(dev))
    j = int(np.argmax(np.where(np.isfinite(dev_j[k]), dev_j[k], np.inf)))
    joint = f" ({label} {names[j]})" if names is not None and j < len(names) else ""
    chapter_dev = np.abs(e - e_chapter)
    to_chapter = float(np.where(np.isfinite(chapter_dev), chapter_dev, np.inf).max())
    ok = bool(dev[k] <= tol)
    t_first = _first(t, dev > tol)
    ratio = f"{dev[k] / hold:.3g} times the hold's effect; " if hold > 0 and np.isfinite(dev[k]) else ""
    return CheckResult("error_dynamics", ok, float(tol - dev[k]), float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: max deviation from the ideal sampled loop of {eq} "
                       f"{dev[k]:.3g} {unit}{joint} at t = {t[k]:.4g} s ({ratio}tolerance {factor:g} x the hold's "
                       f"effect {hold:.3g} {unit} + {floor:.3g} {unit}); from {eq} itself {to_chapter:.3g} {unit}"
                       f"{_when(t_first)}",
                       {"max_deviation": float(dev[k]), "hold_effect": hold, "deviation_from_chapter": to_chapter,
                        "tolerance": float(tol)}, unit, t_first)


def energy_balance(t, H, power_in_step, loss_step, tol: float) -> CheckResult:
    """H(t_k) - H(0) = sum of the energy delivered minus the friction losses up to t_k
    ([14.44]-[14.45]); per-step energies are given; tol absolute [J]."""
    t, H = np.asarray(t, float), np.asarray(H, float)
    work = np.concatenate([[0.0], np.cumsum(np.asarray(power_in_step) - np.asarray(loss_step))])
    resid = (H - H[0]) - work
    k = int(np.argmax(np.abs(resid)))
    ok = bool(abs(resid[k]) <= tol)
    return CheckResult("energy_balance", ok, float(tol - abs(resid[k])), float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: max |H(t) - H(0) - (work in - friction losses)| = "
                       f"{abs(resid[k]):.3g} J (tolerance {tol:.3g} J) at t = {t[k]:.4g} s"
                       f"{_when(_first(t, np.abs(resid) > tol))}",
                       {"residual": resid}, "J", _first(t, np.abs(resid) > tol))


def passivity(t, y, out, beta: float, tol: float, eq: str = "[14.64]", held: bool = False) -> CheckResult:
    """A feedback block's passivity inequality: integral_0^t y^T out dt >= -beta for every t
    (the integral by the trapezoid rule), with the block's input y, its output `out` and beta
    from the initial state: [14.64] (y = -e_dot, out = tau = Kp e + Kd e_dot), its e_r analogue
    for [14.70], [14.102] (adaptive block B3: y = -e_r, out = Phi chi~). `held`: the product over a
    step is its value at the step's start (an output held over the step, the input averaged by the
    caller)."""
    t = np.asarray(t, float)
    p = np.einsum("ki,ki->k", np.asarray(y, float), np.asarray(out, float))
    step = p[:-1] if held else 0.5 * (p[1:] + p[:-1])  # held: p_k over [t_k, t_k+1] (the rectangle rule)
    w = np.concatenate([[0.0], np.cumsum(step * np.diff(t))])
    w = np.where(np.isfinite(w), w, -np.inf)
    k = int(np.argmin(w))
    margin = float(w[k] + beta + tol)
    ok = bool(margin >= 0)
    t_first = _first(t, w + beta + tol < 0)
    return CheckResult("passivity", ok, margin, float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: {eq}: min over t of the integral of the block's input . output "
                       f"= {w[k]:.4g} J {'>=' if ok else '<'} -beta = {-beta:.4g} J (tolerance {tol:.3g} J) at "
                       f"t = {t[k]:.4g} s{_when(t_first)}", {"beta": float(beta), "min_integral": float(w[k])},
                       "J", t_first)


def bounded(t, named: dict[str, tuple[np.ndarray, float]], names=None) -> CheckResult:
    """Every named signal stays finite and within its bound: {name: (values, bound)}; the
    margin is 1 - (largest value / its bound). `names`: the joints, for per-joint signals."""
    t = np.asarray(t, float)
    worst_name, worst_ratio, worst_t, t_first = "", -np.inf, None, None
    for name, (values, bound) in named.items():
        m = _norm_rows(values)
        va = np.abs(np.asarray(values, float))
        if names is not None and va.ndim == 2 and va.shape[1] == len(names) and np.isfinite(va).all():
            k = int(np.argmax(m))
            name = f"{name} (joint {names[int(np.argmax(va[k]))]})"
        if not np.isfinite(m).all():
            k = int(np.flatnonzero(~np.isfinite(m))[0])
            return CheckResult("bounded", False, -np.inf, float(t[k]), f"FAIL: {name} is not finite at t = {t[k]:.4g} s",
                               {}, "1 - value/bound", float(t[k]))
        k = int(np.argmax(m))
        ratio = m[k] / bound if bound > 0 else 0.0
        over = _first(t, m > bound)
        if over is not None and (t_first is None or over < t_first):
            t_first = over
        if ratio > worst_ratio:
            worst_name, worst_ratio, worst_t = name, ratio, float(t[k])
    ok = bool(worst_ratio <= 1.0)
    verdict = "holds: largest" if ok else "FAIL: exceeds its bound:"
    return CheckResult("bounded", ok, float(1.0 - worst_ratio), worst_t,
                       f"{verdict} {worst_name} at {100 * worst_ratio:.1f}% of its bound (t = {worst_t:.4g} s)"
                       f"{_when(t_first)}", {"worst_ratio": float(worst_ratio)}, "1 - value/bound", t_first)


def no_overshoot(t, q, q_start, q_goal, tol: float, names=None) -> CheckResult:
    """Rest-to-rest: no joint passes its goal by more than tol (relative to its move)."""
    q = np.asarray(q, float)
    D = np.asarray(q_goal, float) - np.asarray(q_start, float)
    moving = np.abs(D) > 1e-9
    if not moving.any():
        return skipped("no_overshoot", "no joint moves")
    over = (q - q_goal) * np.sign(D)  # > 0: beyond the goal
    rel = np.where(moving, over / np.where(moving, np.abs(D), 1.0), -np.inf)
    rel = np.where(np.isfinite(rel) | (rel == -np.inf), rel, np.inf)
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
    worst = float(max(rel[k, j], 0.0))
    ok = bool(worst <= tol)
    joint = names[j] if names is not None and j < len(names) else str(j + 1)
    return CheckResult("no_overshoot", ok, float(tol - worst), float(t[k]),
                       f"{'holds' if ok else 'FAIL'}: largest overshoot {100 * worst:.3g}% of the move "
                       f"(joint {joint}; tolerance {100 * tol:.3g}%){_when(_first(t, rel.max(axis=1) > tol))}",
                       {"worst_overshoot": worst}, "fraction of the move", _first(t, rel.max(axis=1) > tol))
