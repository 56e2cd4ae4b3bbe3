"""Validation from a log alone: rebuild the models and gains from the log, recompute the
Lyapunov function, errors and energies from the logged state, run the law's claims.

Soundness rule (README, "Checks"): a check passes only if the claim holds for the sampled run
as recorded. Tolerances come from a priori quantities (the period, the gains, V(0), e(0) and the
reference) and bounded numerical floors, never from quantities that grow with a divergence;
a per-step allowance is capped and bounded in total over the run. A run that ended early
fails every stability, convergence, rate and error-dynamics claim. With a zero-order hold the
torque acting over [t_k, t_k + h] is the one computed at t_k: where the chapter's proof gives
V_dot = -(...) + y^T (Gamma_held - Gamma(t)), the hold makes V grow by at most
h |y| |Gamma_{k+1} - Gamma_k| over a step; that bound is reported as the part of an increase
the hold explains, and used per step only below the run's a priori budget.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np


from . import arrivals
from . import checks as C
from ..log import log_contract as LC
from .claims import is_claim, provenance
from ..errors import UserError
from mocosim.controllers.model import RobotModel

from ..log.logreader import RunLog, read_log
from .adapters import (BUDGET, CHECKS, FROM_START, HOLD_FACTOR, HOLD_FLOOR, PASSIVE_FLOOR, PASSIVE_REL, RATE_MARGIN,
                       RETIRED, TASK_AXES, WHOLE_RUN, _REGISTRY, _arg, _block_passivity, _declared_passivity,
                       _lyapunov_budget, _run_check, check_settings, known_check, slowest_pole)
from .reports import (NO_CLAIM, Report, facts_text, md_cell, report_dict, report_from_dict, summary, table, to_json,
                      to_junit, to_markdown)
from .rundata import EXERCISE_FLOOR, GAP, JudgedLyapunov, PassiveBlock, RunData, _model_from_log, acting, declared_claims

def _settings(log: RunLog, cls, rejudge: dict | None = None) -> dict[str, dict]:
    """The law's default checks (`cls`: its class, as RunData found it; every law claims `bounded`),
    then the scenario's `checks:` (false removes, a dict tunes), then `rejudge` ({"converges.eps":
    1e-4, "passivity": False}: `validate --set checks.<check>[.<setting>]=VALUE`, over the scenario's)."""
    chosen = {name: {} for name in cls.claims}
    for name, value in (log.scenario.get("checks") or {}).items():
        opts = check_settings(name, value, str(log.path))
        if opts is None:
            chosen.pop(name, None)
        else:
            chosen[name] = opts
    for key, value in (rejudge or {}).items():
        name, _, opt = key.partition(".")
        opts = check_settings(name, {opt: value} if opt else value, None, f"--set checks.{name}")
        if opts is None:
            chosen.pop(name, None)
        else:
            chosen[name] = {**chosen.get(name, {}), **opts}
    return chosen


def validate_log(path: str | Path, log: RunLog | None = None, rejudge: dict | None = None) -> Report:
    """Every check the law claims (or the scenario asks for) on one log (`log`: the log at
    `path` when the caller has read it already; `rejudge`: the checks' settings changed, as
    {"converges.eps": 1e-4}, listed in the report's overrides as checks.<key>)."""
    log = read_log(path) if log is None else log
    report = _new_report(log, path, rejudge)
    ended = _ended(log, report)
    if LC.JOINT_STATES not in log.signals:
        report.results.append(C.CheckResult("run_completed", False, detail="FAIL: no /joint_states in the log"))
        return report
    rd = RunData(log)
    settings = _settings(log, rd.cls, rejudge)
    file = str(path)
    lyap = rd.lyapunov() if rd.joint_ref else None
    e = rd.e if rd.joint_ref else rd.task_error()
    _derived(report, rd, lyap, e)
    conds = conditions(rd)
    rest = rd.at_rest(e)
    for check, opts in settings.items():
        res = _judged(check, opts, rd, lyap, e, file, report)
        _apply_rules(res, check, opts, rd, conds, ended, rest, file)
        report.results.append(res)
    report.derived.update(rd.derived)
    _metrics(report, log, rd, lyap, e)
    return report


def _new_report(log: RunLog, path, rejudge: dict | None) -> Report:
    """The report of a log that can be judged (UserError otherwise): its run, scenario, the run's
    overrides then the re-judging's (as checks.<key>), a foreign log's timing facts."""
    meta = log.metadata.get(LC.RUN_INFO, {})
    if not meta:
        raise UserError("not a mocosim log (missing its mocosim metadata record): nothing to validate",
                        file=str(path))
    if not (meta.get("law") or LC.CLAIMS in log.attachments) or LC.model_attachment("plant") not in log.attachments:
        raise UserError("the log has no law and no declared claims with the plant's model (a generic scenario "
                        "without `robot:` and `claims:`?): nothing to validate", file=str(path))
    name = meta.get("scenario_name", Path(path).stem)
    overrides = _overrides(meta.get("overrides"))
    overrides.update({f"checks.{k}": v for k, v in (rejudge or {}).items()})  # (the run's own, then the re-judging)
    return Report(name, str(path), log.status,
                  scenario=meta.get("scenario_file", ""), overrides=overrides, facts=_facts(log))


def _overrides(raw) -> dict:
    """The run's overrides (its metadata's JSON object; none when it holds something else)."""
    try:
        doc = json.loads(raw)
    except (TypeError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _ended(log: RunLog, report: Report) -> str | None:
    """How the run ended early, in words (its run_completed failure in the report), None when it completed."""
    if log.status == "completed":
        return None
    reason = log.run.get("reason", "the log is truncated")
    t_end = log.run.get("t_end_ns")
    report.results.append(C.CheckResult("run_completed", False, detail=f"FAIL: {log.status}: {reason}"))
    return f"the run ended early{f' at t = {int(t_end) * 1e-9:.4g} s' if t_end else ''} ({reason})"


def _derived(report: Report, rd: RunData, lyap, e) -> None:
    """The signals the validation derived: |e| max, V and V_dot (closed form and numeric)."""
    t = rd.t
    if e is not None:
        report.derived["e_max"] = (t, np.abs(e).max(axis=1))
    if lyap is not None:
        report.derived["V"] = (t, lyap.V)
        report.derived["V_dot_closed_form"] = (t, lyap.V_dot)
        report.derived["V_dot_numeric"] = (t[1:], np.diff(lyap.V) / np.diff(t))


def _judged(check: str, opts: dict, rd: RunData, lyap, e, file: str, report: Report) -> C.CheckResult:
    """The check's result on the run: not judged on a resumed log where it needs the run from its
    start; a check that cannot run is the validator's error (in the report), never a skip."""
    if rd.resumed_from is not None and check in FROM_START:
        return C.skipped(check, f"not judged: the log resumes a run at t = {rd.resumed_from:.4g} s and this "
                                "claim needs the run from its start (validate the log of the whole run)")
    try:
        return _run_check(check, opts, rd, lyap, e, file)
    except UserError:
        raise
    except Exception as exc:  # a bug or a log the check cannot read: the validator's error
        report.error = f"check {check} could not run: {type(exc).__name__}: {exc}"
        return C.CheckResult(check, False, detail=f"ERROR: {report.error}")


def _apply_rules(res: C.CheckResult, check: str, opts: dict, rd: RunData, conds: list, ended: str | None,
                 rest, file: str) -> None:
    """The verdict rules, in order: where the claim comes from; not applicable where the run broke
    its conditions; a whole-run claim fails on a run that ended early; a pass of a loop that never
    left its equilibrium is "not exercised"."""
    res.source = _source(check, rd)
    broken = [c for c in conds if not c.holds and (not c.checks or check in c.checks)]
    if is_claim(res.source) and broken:
        _not_applicable(res, broken, rd.h)
    if ended and check in WHOLE_RUN:  # a run that diverged has not converged, applicable or not
        res.passed = False
        res.detail = f"FAIL: {ended}; the claim is about the whole run. " + res.detail.removeprefix("holds: ")
    if res.passed and _unexercised(check, opts, rest, file):
        res.passed = None  # a pass that judged nothing: the loop never left its equilibrium
        res.detail = (f"not exercised: the reference never moves and the run starts at it (|e(0)| = "
                      f"{rest[0]:.3g}, |e'(0)| = {rest[1]:.3g}); as run: {res.detail}")


def _source(check: str, rd: RunData) -> str:
    """Where a check's claim comes from: the chapter's (claims.provenance), or the scenario's declaration."""
    if (rd.cls is PassiveBlock or rd.cls.name.startswith("lyapunov:")) and check != "bounded":
        return f"declared: {rd.cls.title}"
    return provenance(rd.law, check, rd.gains)


def _unexercised(check: str, opts: dict, rest, file: str) -> bool:
    """The run never left the loop's equilibrium (the reference still and the start at it, within
    the check's eps for converges, EXERCISE_FLOOR else): a pass there judged nothing (not `bounded`)."""
    if check == "bounded" or rest is None:
        return False
    return rest[0] <= (_arg(opts, "eps", 1e-2, file, check) if check == "converges" else EXERCISE_FLOOR)


def _metrics(report: Report, log: RunLog, rd: RunData, lyap, e) -> None:
    """One figure per quantity (the check's own value where it ran): the worst increase of V, the
    largest error over the second half, the RMS torque, the run's wall time."""
    t = rd.t
    if lyap is not None:
        V = lyap.V
        ly = next((r for r in report.results if r.check == "lyapunov_nonincreasing"), None)
        report.metrics["worst_V_increase"] = (ly.values["worst_increase"] if ly is not None and "worst_increase" in
                                              ly.values else float(np.diff(V).max()) if len(V) > 1 else 0.0)
    if e is not None:
        second_half = t >= t[0] + 0.5 * (t[-1] - t[0])
        report.metrics["max_error_after_half"] = float(np.abs(e[second_half]).max())
    report.metrics["rms_torque"] = float(np.sqrt(np.mean(rd.tau ** 2)))
    report.metrics["wall_s"] = float(log.run.get("wall_s") or "nan")


def _facts(log: RunLog) -> dict[str, float]:
    """The run's timing facts: a foreign log's (pipeline/foreign.py: metadata `bag`) and each timed
    line's measured delays and losses (arrivals.timing_facts), as numbers."""
    out = arrivals.timing_facts(log)
    for k, v in log.metadata.get("bag", {}).items():
        try:
            out[k] = float(v)
        except ValueError:
            continue
    return out


def _not_applicable(res, broken: list, h: float) -> None:
    """A chapter claim whose conditions the run broke: not applicable (with what broke and when),
    except a failure seen before every condition broke (from the step into the sample where it is
    first seen broken): a claim that failed first (the delay's doing) stays a failure."""
    violated = "; ".join(f"condition {c.name} violated{'' if c.t_broken is None else f' at t = {c.t_broken:.4g} s'}"
                         f": {c.value}" for c in broken)
    broke_at = min(c.t_broken for c in broken) if all(c.t_broken is not None for c in broken) else None
    if broke_at is not None and res.passed is False and res.t_first is not None and res.t_first < broke_at - 1.5 * h:
        res.detail += f" (it failed before the conditions broke, at t = {broke_at:.4g} s: {violated})"
    else:
        verdict = res.verdict
        res.passed = None
        res.detail = f"not applicable ({violated}); as run: {verdict}: {res.detail}"


class Condition(NamedTuple):
    """A condition a law's claims need, whether the run meets it, the value seen, when it first
    broke and the checks it conditions."""
    name: str
    holds: bool
    value: str
    t_broken: float | None = None  # a condition along the run: when it first broke [s]
    checks: tuple[str, ...] = ()   # the claims it is a condition of (empty: every chapter claim of the law)


def _first_broken(t, bad) -> float | None:
    bad = np.asarray(bad, bool)
    return float(t[int(np.argmax(bad))]) if bad.any() else None


# a task Jacobian is singular for the claims of [14.33]-[14.36] where its smallest singular value falls
# below this fraction of its largest (the generalized inverse then no longer inverts it)
SINGULAR_RATIO = 1e-3


def saturation_condition(rd: RunData) -> Condition | None:
    """[14.1]'s model applies the torque as commanded: the commanded torque within the plant's
    saturation (its tau_max) along the run; None for a plant that does not saturate."""
    sat = np.broadcast_to(np.asarray(rd.params.get("plant", {}).get("tau_max", 0.0), float), (rd.plant.n,))
    if not (sat > 0).any():
        return None
    limit = np.where(sat > 0, sat, np.inf)
    over = np.abs(rd.tau_cmd) > limit * (1 + 1e-12)
    ratio = float(np.max(np.abs(rd.tau_cmd) / limit))
    return Condition("the torque applied as commanded (no saturation) of [14.1]", not bool(over.any()),
                     f"largest |tau commanded| / saturation = {ratio:.3g} ({100 * float(over.any(axis=1).mean()):.3g}% of "
                     "the samples saturate)", _first_broken(rd.t, over.any(axis=1)))


def conditions(rd: RunData) -> list[Condition]:
    """The conditions the law's chapter claims need that a scenario can break by its setting
    (not the delay, the sampling or a model error: those are what mocosim measures, and a claim
    they break fails). [Condition(name, holds, the value seen, when it first broke along the
    run: None for a condition of the setting, the checks it conditions)]."""
    g, m = rd.gains, rd.plant
    out = []
    declared = {p.name for p in rd.cls.params}
    positive = {"Kp", "Kd", "Lambda", "omega", "xi", "gamma"} & declared
    if "Kp" in declared:  # omega there is an optional tuning (0: the Kp, Kd given)
        positive.discard("omega")
    for k in ("Kp", "Kd", "Lambda", "omega", "xi", "gamma"):
        if k in g and k in positive:
            v = np.asarray(g[k], float)
            if k == "gamma":
                v = v[rd._adapt_mask(len(np.broadcast_to(v, m.chi().shape)))] if v.size > 1 else v
            out.append(Condition(f"{k} > 0", bool(np.all(v > 0)), f"min {k} = {float(np.min(v)):.4g}"))
    sat = saturation_condition(rd)
    if sat is not None:
        out.append(sat)
    regulation = rd.cls.regulation_claims
    if regulation and rd.joint_ref:  # [14.11]-[14.16] and [14.30] are for a constant q_d
        moved = np.abs(rd.q_d - rd.q_d[0]).max(axis=1) > 0
        out.append(Condition("regulation (q_d constant)", not bool(moved.any()),
                             f"q_d moves by up to {float(np.abs(rd.q_d - rd.q_d[0]).max()):.3g} rad",
                             _first_broken(rd.t, moved), regulation))
    if rd.cls.error_scheme in ("tracking", "position") and "Ki" in g:  # footnote of [14.24]
        ki = float(np.abs(np.asarray(g["Ki"], float)).max())
        out.append(Condition("no integral action (Ki = 0): [14.25] is the error equation of [14.24] without it",
                             ki == 0, f"max Ki = {ki:.4g} 1/s^3", None, ("error_dynamics", "exponential_rate")))
    if rd.cls.error_scheme == "task":  # [14.33] inverts J; the NOTE under [14.36]: non-singular configurations
        sv = np.array([np.linalg.svd(m.jacobian(q), compute_uv=False) for q in rd.q])
        ratio = sv[:, -1] / sv[:, 0]
        bad = ratio < SINGULAR_RATIO
        out.append(Condition(f"J non-singular (smallest / largest singular value >= {SINGULAR_RATIO:g})",
                             not bool(bad.any()), f"smallest singular value of J along the run {float(sv[:, -1].min()):.3g} "
                             f"(ratio {float(ratio.min()):.3g})", _first_broken(rd.t, bad)))
    if rd.joint_ref:  # the law's own conditions ([14.56], [14.71]/[14.72], [14.84]...), along the logged motion
        out.extend(law_conditions(rd))
    return out


def law_conditions(rd: RunData) -> list[Condition]:
    """The conditions the law states for its claims (Law.conditions), seen along the logged run."""
    out = []
    for c in rd.cls.conditions(rd.plant, rd.gains, rd.motion()):
        bad = np.asarray(c.broken, bool)
        along = bad.ndim > 0
        out.append(Condition(c.name, not bool(bad.any()), c.value, _first_broken(rd.t, bad) if along else None,
                             c.checks))
    return out


# the validator's face: its parts' names (the imports above), for the CLI and the tests that judge them one by one
__all__ = ["BUDGET", "C", "CHECKS", "Condition", "EXERCISE_FLOOR", "FROM_START", "GAP", "HOLD_FACTOR", "HOLD_FLOOR",
           "JudgedLyapunov", "NO_CLAIM", "PASSIVE_FLOOR", "PASSIVE_REL", "RATE_MARGIN", "RETIRED", "Report",
           "RobotModel", "RunData", "TASK_AXES", "UserError", "WHOLE_RUN", "_REGISTRY", "_block_passivity",
           "_declared_passivity", "_lyapunov_budget", "_model_from_log", "_run_check", "acting", "check_settings",
           "conditions", "declared_claims", "facts_text", "known_check", "law_conditions", "md_cell", "read_log",
           "report_dict", "report_from_dict", "saturation_condition", "slowest_pole", "summary", "table", "to_json",
           "to_junit", "to_markdown", "validate_log"]
