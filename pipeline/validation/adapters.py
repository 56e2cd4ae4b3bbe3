"""The check adapters: each claim of the chapter (pipeline/validation/checks.py's pure checks) fed from a
logged run (RunData) with its a priori tolerance, and the registry of checks with their settings."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mocosim.controllers.computed_torque import bandwidth_gains
from mocosim.controllers.law import Law

from . import checks as C
from . import arrivals, ideal
from ..log import log_contract as LC
from ..log.log_contract import unit_topic
from ..errors import UserError, did_you_mean
from .rundata import RunData

# an a priori budget for the Lyapunov checks: the increases of V (and the residuals of V_dot)
# may add up to this fraction of V(0) over the whole run, plus a round-off floor
BUDGET = 1e-3
# error_dynamics: the run may deviate from the ideal sampled loop (pipeline/validation/ideal.py) by this
# fraction of the hold's own effect on the error equation (so from the chapter's solution by 1 + it times
# that effect), plus a floor for the integrators' round-off [rad, m] (a nominal run: 1e-15 rad; the task
# law's damped generalized inverse against the Moore-Penrose one: 1e-9 m)
HOLD_FACTOR = 0.5
HOLD_FLOOR = 1e-8
# exponential_rate's default: this fraction of the decay rate the same fit finds on the chapter's own
# solution from the run's e(0), e'(0) (never above the slowest pole's rate)
RATE_MARGIN = 0.8


def _arg(opts: dict, key: str, default, file: str, check: str):
    v = opts.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"expected a number, got {v!r}", file=file, key=f"checks.{check}.{key}")
    return float(v)


def _lyapunov_budget(opts, rd: RunData, V, file, check) -> tuple[float, str]:
    """The a priori allowance of a whole run for the increases of V (and for the residuals of
    V_dot), in V's units, with how it was made:
      V(0) (BUDGET + 2 h w_max)   the hold's work over the run: its power is at most
                                  h |y| |Gamma_dot| and what the loop dissipates is at most V(0),
                                  so it adds up to about h w_max V(0), w_max = max(Kp/Kd, Lambda);
      + T d_ref^2 / min Kd        tracking: the ideal torque along the reference (A(q_d) q_d'' +
                                  C q_d' + Q(q_d); w = q_d'' for computed torque) changes by at
                                  most d_ref over a period, the hold's error torque, whose power
                                  through the damped passive output is at most d_ref^2 / Kd;
      + 1e-12 + 1e-9 V(0)         round-off.
    Every term is known before the run (period, gains, V(0), the reference, the model): none
    grows with a divergence."""
    g, h = rd.gains, rd.h * rd.hold_steps  # the hold: the controller's period
    n = rd.q.shape[1]
    V0 = abs(float(V[0])) if np.isfinite(V[0]) else 0.0
    ct = "omega" in g and "Kd" not in g
    if ct:
        Kp, Kd = bandwidth_gains(g, n)
    else:
        Kp = np.broadcast_to(g.get("Kp", 0.0), (n,)).astype(float)
        Kd = np.broadcast_to(g.get("Kd", 1.0), (n,)).astype(float)
    rates = [np.max(Kp / np.maximum(Kd, 1e-300))]
    if "Lambda" in g:
        rates.append(float(np.max(g["Lambda"])))
    w_max = float(max(rates))
    d_ref = rd.reference_step(ct)
    T = float(rd.t[-1] - rd.t[0]) if len(rd.t) else 0.0
    rel = _arg(opts, "budget", BUDGET, file, check)
    zoh_total = V0 * (rel + 2 * h * w_max)
    tracking = T * d_ref ** 2 / float(np.min(Kd))
    floor = _arg(opts, "abs_tol", 1e-12 + 1e-9 * V0, file, check)
    return zoh_total + tracking + floor, (f"V(0) ({rel:g} + 2 h w_max = {2 * h * w_max:.3g}) + T d_ref^2/Kd "
                                          f"{tracking:.3g} + {floor:.3g}")


def _block_passivity(opts, rd: RunData, lyap, file):
    """The chapter's passivity statement for the law's feedback block (Law.passive_block: [14.64]
    for [14.58] and [14.68], its e_r analogue for [14.70], block B3 of [14.102]): integral_0^t y^T u
    >= -beta, from the logged state and the plant's true model, or the block a template declares.
    Tolerance: the run's a priori budget of the Lyapunov checks (the hold and the integration)."""
    declared = ((rd.claims or {}).get("declared") or {}).get("passive")
    if declared:
        return _declared_passivity(opts, rd, declared, file)
    cls = rd.cls
    if not rd.joint_ref or cls.passive_block.__func__ is Law.passive_block.__func__:
        return C.skipped("passivity", f"no block passivity statement for law {rd.law!r}")
    if lyap is None:  # (the adaptive laws' needs the logged estimates, /controller/chi_hat)
        return C.skipped("passivity", "not judged: the law's Lyapunov function, whose V(0) sets the tolerance, "
                                      "cannot be computed from this log")
    block = cls.passive_block(rd.plant, rd.gains, rd.motion())
    if block is None:
        return C.skipped("passivity", f"no block passivity statement for law {rd.law!r}")
    tol, _ = _lyapunov_budget(opts, rd, lyap.V, file, "passivity")
    tol = _arg(opts, "tol", tol, file, "passivity")
    return C.passivity(rd.t, block.y, block.u, block.beta, tol, block.eq)


# a declared passive block's tolerance: this fraction of the integral of |input . output| (the trapezoid
# rule's error on the sampled signals), plus a round-off floor [the signals' units]
PASSIVE_REL, PASSIVE_FLOOR = 1e-6, 1e-12


def _declared_passivity(opts, rd: RunData, declared: dict, file):
    """A declared block (templates.PASSIVE): integral_0^t input^T output >= -beta for every t, its
    input and output as their units recorded them, held at the joint states' instants; tolerance
    PASSIVE_REL of the integral of |input . output| + PASSIVE_FLOOR (or the scenario's `tol`)."""
    sigs = []
    for k, topic in (("input", LC.PASSIVE_INPUT), ("output", LC.PASSIVE_OUTPUT)):
        sig = rd.field(topic)
        if sig is None:
            return C.skipped("passivity", f"the log does not hold {declared[k]} (the block's {k})")
        sigs.append(sig)
    y, u = sigs
    if y.shape != u.shape:
        return C.skipped("passivity", f"the block's input has {y.shape[1]} elements and its output {u.shape[1]}")
    # the output as a sampled unit gives it: held over each step (the trapezoid on the input)
    y_mid = np.concatenate([0.5 * (y[1:] + y[:-1]), y[-1:]])
    p = np.abs(np.einsum("ki,ki->k", y_mid, u))
    scale = float(np.sum(p[:-1] * np.diff(rd.t)))  # (0 for one sample)
    tol = _arg(opts, "tol", PASSIVE_REL * scale + PASSIVE_FLOOR, file, "passivity")
    return C.passivity(rd.t, y_mid, u, float(declared.get("beta", 0.0)), tol,
                       f"the declared block {declared['input']} -> {declared['output']}", held=True)


TASK_AXES = ["x", "y", "z", "theta_x", "theta_y", "theta_z"]  # the task error [p_d - p, theta u]


class _Check(NamedTuple):
    run: object        # (check, opts, rd, lyap, e, file) -> CheckResult
    whole_run: bool    # about the whole run: a run that ended early fails it
    from_start: bool   # needs the run from its start (V(0), e(0)): not judged on a resumed log alone
    options: tuple[str, ...] = ()  # the settings a scenario may give it under checks.<name>


def _lyapunov_nonincreasing(check, opts, rd: RunData, lyap, e, file):
    """V non-increasing / V_dot within its closed form, the law's V with the plant's true model."""
    t = rd.t
    if lyap is None and rd.cls.no_lyapunov:
        return C.skipped(check, rd.cls.no_lyapunov)
    if lyap is None:
        return C.skipped(check, f"no Lyapunov function and V_dot for law {rd.law!r}")
    V, Vdot, y, extra, eq = lyap
    factor = _arg(opts, "factor", 1.0, file, check)
    budget, how = _lyapunov_budget(opts, rd, V, file, check)
    zoh = factor * rd.zoh_tolerance(y) + extra
    floor = 1e-12 + 1e-9 * abs(float(V[0]))
    unit = rd.cls.V_unit
    if check == "vdot_bound":
        gaps = rd.gap_steps()
        res = C.vdot_bound(t, V, Vdot, zoh + floor, budget, unit=unit, judged=~gaps)
        if gaps.any():
            res.detail += f"; {int(gaps.sum())} step(s) across the log's gaps not judged (no sample inside them)"
    else:
        res = C.lyapunov_nonincreasing(t, V, zoh + floor, budget, zoh=zoh, unit=unit)
    res.detail = f"V of {eq}: " + res.detail + f"; allowance {how}"
    return res


def _converges(check, opts, rd: RunData, lyap, e, file):
    """max |e| below eps after t_settle."""
    t = rd.t
    names = rd.joint_names
    if e is None:
        return C.skipped(check, "no error signal")
    # the law's own error signal (Law.error_signal): [14.68] claims e~ -> 0 and e_dot -> 0, not e -> 0
    signal = opts.get("signal", rd.cls.error_signal)
    if signal not in ("e", "e_tilde_and_de"):
        raise UserError(f"expected 'e' or 'e_tilde_and_de', got {signal!r}", file=file, key="checks.converges.signal")
    x, nm = e, (names if rd.joint_ref else TASK_AXES)
    if signal == "e_tilde_and_de":
        if not any(p.name == "e_tilde" for p in rd.cls.outputs):
            raise UserError("e_tilde_and_de needs a law with a filtered error output e_tilde ([14.67])",
                            file=file, key="checks.converges.signal")
        x = np.hstack([rd.e_tilde(), rd.de])
        nm = [f"e~ {j}" for j in (names or range(rd.q.shape[1]))] + [f"e_dot {j}" for j in (names or range(rd.q.shape[1]))]
    res = C.converges(t, x, _arg(opts, "eps", 1e-2, file, check),
                      _arg(opts, "t_settle", 0.5 * rd.duration, file, check), nm)
    if signal != "e":
        res.detail = res.detail.replace("max |e|", "max |(e~, e_dot)|").replace(" rad", " rad (rad/s)")
    return res


def _error_equation(rd: RunData) -> str | None:
    """Why the law's error equation cannot be judged on this log ('' when it can), None for a law
    with no error equation."""
    scheme = rd.cls.error_scheme
    if scheme is None:
        return None
    if scheme == "task":
        need = [f for f in ("X_d", "dX_d", "ddX_d") if rd.field(unit_topic("trajectory", f)) is None]
        return f"needs /trajectory/{', '.join(need)}" if need else ""
    return "" if rd.joint_ref else "needs the joint reference (/reference)"


def slowest_pole(omega, xi) -> float:
    """The decay rate [1/s] of the slowest pole of s^2 + 2 xi omega s + omega^2 ([14.25] with
    [14.26]) over the coordinates: xi omega for xi <= 1, omega (xi - sqrt(xi^2 - 1)) above."""
    w = np.atleast_1d(np.asarray(omega, float))
    z = np.broadcast_to(np.atleast_1d(np.asarray(xi, float)), w.shape)
    rate = np.where(z <= 1, z * w, w * (z - np.sqrt(np.maximum(z * z - 1, 0.0))))
    return float(rate.min())


def _exponential_rate(check, opts, rd: RunData, lyap, e, file):
    """|e| decays at least at the rate the chapter's closed loop gives ([14.25] with [14.26])."""
    t, g = rd.t, rd.gains
    t_from = _arg(opts, "t_from", 0.0, file, check)
    why = _error_equation(rd)
    if why:
        return C.skipped(check, why)
    how = ""
    if why is None:  # no error equation: a rate only where the scenario gives one
        if "rate" not in opts:
            return C.skipped(check, f"the chapter gives no rate for law {rd.law!r}: give checks.{check}.rate")
        floor0 = 2 * rd.reference_step() / float(np.min(g["Kp"])) + 1e-6 if "Kp" in g and rd.joint_ref else 1e-6
        rate0 = 0.0
    else:
        e_s, e_star, e, _ = rd.hold_effect()
        # from e(0) at the hold's own level the claim is that |e| stays there: the ideal sampled loop's
        # deviation from [14.25] widened as error_dynamics widens it
        floor0 = (1 + HOLD_FACTOR) * float(np.abs(e_s - e_star).max()) + HOLD_FLOOR
        sigma = slowest_pole(g["omega"], g["xi"])
        fit = C.exponential_rate(t, e_star, 0.0, t_from, floor=floor0).values.get("rate", float("nan"))
        base = fit if np.isfinite(fit) and fit > 0 else sigma
        rate0 = RATE_MARGIN * min(base, sigma)
        how = (f"; required {RATE_MARGIN:g} x the rate of the chapter's own solution from e(0), e'(0) "
               f"({base:.3g} 1/s; slowest pole {sigma:.3g} 1/s)")
    floor = _arg(opts, "floor", floor0, file, check)
    res = C.exponential_rate(t, e, _arg(opts, "rate", rate0, file, check), t_from, floor=floor)
    if "rate" not in opts:
        res.detail += how
    if rd.cls.error_scheme == "task":
        res.unit, res.detail = res.unit.replace("rad", "m"), res.detail.replace(" rad", " m") + \
            " (the position error p_d - p)"
    return res


def _error_dynamics(check, opts, rd: RunData, lyap, e, file):
    """e follows the ideal sampled loop of the error equation ([14.25], [14.30], [14.36])."""
    why = _error_equation(rd)
    if why is None:
        return C.skipped(check, "needs a computed-torque law")
    if why:
        return C.skipped(check, why)
    scheme = rd.cls.error_scheme
    if scheme == "position" and np.abs(np.diff(rd.q_d, axis=0)).max(initial=0.0) > 0:
        return C.skipped(check, "[14.30] is checked for a constant q_d (regulation) only")
    e_s, e_star, e_run, _ = rd.hold_effect()
    gaps = np.flatnonzero(rd.gap_steps())
    end = int(gaps[0]) + 1 if len(gaps) else len(rd.t)  # the ideal loop cannot follow the run across a gap
    factor = _arg(opts, "factor", HOLD_FACTOR, file, check)
    floor = _arg(opts, "floor", HOLD_FLOOR, file, check)
    if "tol" in opts:  # an absolute tolerance instead
        factor, floor = 0.0, _arg(opts, "tol", 0.0, file, check)
    eq, unit, names, label = {"tracking": ("[14.25]", "rad", rd.joint_names, "joint"),
                              "position": ("[14.30]", "rad", rd.joint_names, "joint"),
                              "task": ("[14.36] (position)", "m", ["x", "y", "z"], "axis")}[scheme]
    res = C.sampled_error_dynamics(rd.t[:end], e_run[:end], e_s[:end], e_star[:end], factor, floor, names, eq, unit,
                                   label)
    if end < len(rd.t):
        res.detail += f"; judged up to the log's first gap, at t = {rd.t[end - 1]:.4g} s"
    return res


def _energy_balance(check, opts, rd: RunData, lyap, e, file):
    """H(t) - H(0) = work of the torque - friction losses [14.44]-[14.45]."""
    t, m = rd.t, rd.plant
    E, U = rd.energies()
    H = E + U
    work = np.einsum("ki,ki->k", rd.tau[:-1], np.diff(rd.q, axis=0))  # tau held over the step: exact
    draws = arrivals.line_draws(rd.log, "actuator")
    f_ns = 0 if draws is not None else rd.actuator_latency_ns % rd.period_ns if rd.period_ns else 0
    if draws is not None:
        work = _timed_work(rd, draws)
    elif f_ns:
        # a latency that is not a whole number of periods splits each step at the arrival t_k + f: the torque
        # applied at t_k acts until then, the one the plant holds at t_k+1 after (the master's semantics)
        f = f_ns * 1e-9
        q_f = np.array([ideal.held_step(m, a, b, tau, f, rd.h_int, rd.v_eps)[0]
                        for a, b, tau in zip(rd.q[:-1], rd.dq[:-1], rd.tau[:-1])]).reshape(len(t) - 1, m.n)
        work = (np.einsum("ki,ki->k", rd.tau[:-1], q_f - rd.q[:-1])
                + np.einsum("ki,ki->k", rd.tau[1:], rd.q[1:] - q_f))
    fr = np.array([m.friction(b, rd.v_eps) for b in rd.dq])
    fp = np.einsum("ki,ki->k", fr, rd.dq)
    loss = 0.5 * (fp[1:] + fp[:-1]) * np.diff(t)
    tol = _arg(opts, "tol", 1e-6 * float(np.abs(H).max()) + 1e-3 * float(np.sum(np.abs(loss))), file, check)
    res = C.energy_balance(t, H, work, loss, tol)
    if f_ns:
        res.detail += f" (each step split at the torque's arrival, {f_ns * 1e-6:g} ms after its start)"
    elif draws is not None:
        res.detail += " (each step split at the torques' recorded arrivals, /timing/actuator)"
    rd.derived["energy_residual"] = (t, res.values.pop("residual"))
    return res


def _timed_work(rd: RunData, draws) -> np.ndarray:
    """The torque's work over each step of a run whose actuator line was timed: the step split at
    each commanded torque taken inside it (arrivals.taken_inside, from the log's /timing/actuator),
    q at the cuts by the plant's own integration of the torque held before (ideal.held_step), each
    torque as the plant applies it (its saturation)."""
    m, q, dq = rd.plant, rd.q, rd.dq
    cmd = rd.log.signals.get(LC.CONTROLLER_TAU)
    send, _, _ = draws
    if cmd is None or "effort" not in cmd.fields or not np.isin(send, cmd.t_ns).all():
        raise UserError("the log's /timing/actuator names samples the commanded torque (/controller/tau) does not "
                        "hold", file=str(rd.log.path))
    u = cmd.fields["effort"][np.searchsorted(cmd.t_ns, send)]
    sat = np.broadcast_to(np.asarray(rd.params.get("plant", {}).get("tau_max", 0.0), float), (m.n,))
    u = np.clip(u, -np.where(sat > 0, sat, np.inf), np.where(sat > 0, sat, np.inf))
    work = np.einsum("ki,ki->k", rd.tau[:-1], np.diff(q, axis=0))
    for k, cuts in enumerate(arrivals.taken_inside(rd.t_ns, *draws)):
        if not cuts:
            continue
        qa, va, s, tau, w = q[k], dq[k], int(rd.t_ns[k]), rd.tau[k], 0.0
        for c, j in cuts:
            qb, vb = ideal.held_step(m, qa, va, tau, (c - s) * 1e-9, rd.h_int, rd.v_eps)
            w += float(tau @ (qb - qa))
            qa, va, s, tau = qb, vb, c, u[j]
        work[k] = w + float(tau @ (q[k + 1] - qa))
    return work


def _passivity(check, opts, rd: RunData, lyap, e, file):
    """the chapter's block passivity statement."""
    return _block_passivity(opts, rd, lyap, file)


def _bounded(check, opts, rd: RunData, lyap, e, file):
    """torque, error (and the parameter error) within bounds."""
    t, m = rd.t, rd.plant
    names = rd.joint_names
    # the commanded torque (what the law asked for, before any saturation) against the plant's
    # saturation and the robot's own limits: a saturating run does not meet [14.1]'s model
    sat = np.broadcast_to(np.asarray(rd.params.get("plant", {}).get("tau_max", 0.0), float), (m.n,))
    lim = np.minimum(np.where(sat > 0, sat, np.inf), m.tau_max)
    if "tau" in opts or not np.isfinite(lim).any():  # one bound for every joint [N m]
        named = {"|tau commanded|": (rd.tau_cmd, _arg(opts, "tau", 1e4, file, check))}
    else:                                             # the limits, per joint (1e4 N m where a joint has none)
        named = {"|tau commanded| / limit": (rd.tau_cmd / np.where(np.isfinite(lim), lim, 1e4), 1.0)}
    if e is not None:
        named["|e|"] = (e, _arg(opts, "e", np.pi, file, check))
    chi_hat = rd.field(unit_topic("controller", "chi_hat"))
    bound = rd.cls.parameter_bound  # V non-increasing bounds the parameter error by V(0) (+ the budget)
    if chi_hat is not None and lyap is not None and bound is not None:
        V = lyap.V
        budget, _ = _lyapunov_budget({}, rd, V, file, check)
        name, factor = bound
        named[name] = (factor * rd.parameter_energy(), abs(float(V[0])) + budget)
    elif chi_hat is not None:
        named["|chi_hat|"] = (chi_hat, _arg(opts, "chi", 1e3 * (1 + float(np.abs(m.chi()).max())), file, check))
    return C.bounded(t, named, names)


def _no_overshoot(check, opts, rd: RunData, lyap, e, file):
    """a rest-to-rest motion stays between its start and goal."""
    t = rd.t
    names = rd.joint_names
    tp = rd.params.get("trajectory", {})
    if "q_goal" not in tp or "q_start" not in tp or not rd.joint_ref:
        return C.skipped(check, "needs a rest-to-rest (quintic) trajectory")
    return C.no_overshoot(t, rd.q, np.asarray(tp["q_start"]), np.asarray(tp["q_goal"]),
                          _arg(opts, "tol", 0.01, file, check), names)


def _null_space_motion(check, opts, rd: RunData, lyap, e, file):
    """the NOTE under [14.36]: no self motion of a redundant arm."""
    t, m = rd.t, rd.plant
    names = rd.joint_names
    if m.n <= 6:
        return C.skipped(check, f"the robot has {m.n} joints: no null space of a 6-row task Jacobian")
    vN = np.array([(np.eye(m.n) - np.linalg.pinv(J) @ J) @ dq for J, dq in
                   ((m.jacobian(q), dq) for q, dq in zip(rd.q, rd.dq))])  # Moore-Penrose: the validator's own
    res = C.converges(t, vN, _arg(opts, "eps", 1e-2, file, check),
                      _arg(opts, "t_settle", 0.75 * rd.duration, file, check), names)
    res.check = "null_space_motion"
    res.detail = res.detail.replace("max |e|", "max |(I - J^+ J) q_dot|").replace(" rad", " rad/s")
    res.unit = "rad/s"
    rd.derived["self_motion"] = (t, np.abs(vN).max(axis=1))
    return res


# the checks: name -> (function, about the whole run, needs the run from its start, settings)
_REGISTRY: dict[str, _Check] = {
    'lyapunov_nonincreasing': _Check(_lyapunov_nonincreasing, True, True, ("factor", "budget", "abs_tol")),
    'vdot_bound': _Check(_lyapunov_nonincreasing, True, True, ("factor", "budget", "abs_tol")),
    'converges': _Check(_converges, True, False, ("eps", "t_settle", "signal")),
    'exponential_rate': _Check(_exponential_rate, True, True, ("rate", "t_from", "floor")),
    'error_dynamics': _Check(_error_dynamics, True, True, ("tol", "factor", "floor")),
    'energy_balance': _Check(_energy_balance, False, False, ("tol",)),
    'passivity': _Check(_passivity, False, True, ("tol", "budget", "abs_tol")),
    'bounded': _Check(_bounded, True, True, ("tau", "e", "chi")),
    'no_overshoot': _Check(_no_overshoot, True, True, ("tol",)),
    'null_space_motion': _Check(_null_space_motion, True, False, ("eps", "t_settle")),
}
CHECKS = tuple(_REGISTRY)
# claims about the whole run: a run that ended early (diverged, faulted) fails them
WHOLE_RUN = tuple(name for name, c in _REGISTRY.items() if c.whole_run)
# claims that need the run from its start (V(0), e(0)): not judged on a resumed log alone
FROM_START = tuple(name for name, c in _REGISTRY.items() if c.from_start)


# checks that were, with why they are not any more
RETIRED = {"skew_symmetry": "skew_symmetry is a property of the robot model (A_dot - 2C skew-symmetric, [14.15], "
                            "[14.62]), not of a run: it is tested with the model (tests/test_model.py); remove it"}


def known_check(name, file: str | None = None, key: str | None = None) -> str:
    """`name` if it is a check; else the UserError every reader of check names gives."""
    if name in RETIRED:
        raise UserError(RETIRED[name], file=file, key=key if key is not None else f"checks.{name}")
    if name not in _REGISTRY:
        raise UserError(f"unknown check {name!r}{did_you_mean(str(name), CHECKS)}", file=file,
                        key=key if key is not None else f"checks.{name}")
    return name


def check_settings(name: str, value, file: str | None = None, key: str | None = None):
    """A check's setting as a scenario gives it (true, false, none or a mapping of its options):
    the options mapping ({} for true, None for off); UserError for an unknown check or option."""
    key = key if key is not None else f"checks.{name}"
    known_check(name, file, key)
    if value is False or value is None:
        return None
    if value is True:
        return {}
    if not isinstance(value, dict):
        raise UserError("expected true, false or a mapping of the check's settings", file=file, key=key)
    allowed = _REGISTRY[name].options
    for opt in value:
        if opt not in allowed:
            hint = did_you_mean(str(opt), allowed) or (f" (its settings: {', '.join(allowed)})" if allowed else
                                                       " (it has no settings)")
            raise UserError(f"unknown setting {str(opt)[:40]!r} of check {name}{hint}", file=file, key=f"{key}.{opt}")
    return dict(value)


def _run_check(check, opts, rd: RunData, lyap, e, file):
    return _REGISTRY[known_check(check, file)].run(check, opts, rd, lyap, e, file)
