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
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mocosim.controllers.adaptive import adapt_mask, craig_P, estimated_inertia, parameter_weights
from mocosim.controllers.computed_torque import bandwidth_gains
from mocosim.controllers.block import perturbed_model
from mocosim.controllers.law import Law, Motion
from mocosim.controllers.model import RobotModel
from mocosim.controllers.plant import RigidPlant
from mocosim.controllers.registry import LAWS

from . import checks as C
from . import ideal
from ..log import log_contract as LC
from ..log.log_contract import unit_topic
from .claims import is_claim, provenance
from ..errors import UserError, did_you_mean, printable
from ..log.logreader import RunLog, read_log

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
# a run whose reference moves by at most this and that starts within it of the reference (|e(0)|, and
# |e'(0)|) never leaves the loop's equilibrium: a claim it passes is "not exercised" [rad, m]
EXERCISE_FLOOR = 1e-6
# a step longer than this many median periods is a gap of the log (a foreign log's lost samples)
GAP = 1.5


@dataclass
class Report:
    """The validation of one log: the run's status, a result per check, derived signals and metrics,
    and an error when a check could not run."""
    run: str
    path: str
    status: str
    results: list[C.CheckResult] = field(default_factory=list)
    derived: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    scenario: str = ""          # the scenario file the run came from
    overrides: dict = field(default_factory=dict)  # --set / batch / gate overrides of the run
    error: str = ""             # a check that could not run: a validator error (exit 1), never a skip
    facts: dict = field(default_factory=dict)  # a foreign log's timing: sample period, jitter, gaps, latency [s]

    @property
    def judged(self) -> int:
        """How many claims were judged (passed or failed): `bounded`, the model's condition, not counted."""
        return sum(r.passed is not None for r in self.results if r.check not in ("bounded", "run_completed"))

    @property
    def passed(self) -> bool:
        """Every check holds or is not judged, at least one claim was judged, the run completed and
        no check failed to run."""
        return (self.status == "completed" and not self.error and self.judged > 0
                and all(r.passed is not False for r in self.results))


def _once(rd, name: str, args: tuple, compute):
    """Memoise a RunData quantity per instance and arguments: the a priori quantities several checks
    share (the reference's torque steps, the ideal sampled loop, e~, chi~) are computed once per log,
    and go with it. (Not a decorator: a decorated function is one mutation testing cannot reach.)"""
    memo = rd.__dict__.setdefault("_memo", {})
    key = (name, args)
    if key not in memo:
        memo[key] = compute(*args)
    return memo[key]


def _model_from_log(log: RunLog, role: str) -> RobotModel | None:
    """The robot model a log holds for `role` (UserError when the attachment is not one)."""
    name = LC.model_attachment(role)
    if name not in log.attachments:
        return None
    spec = _json_object(log, name)
    try:
        pert = {k: np.asarray(v, dtype=float) for k, v in (spec.pop("perturbation", None) or {}).items()}
        return perturbed_model(RobotModel(spec), pert) if pert else RobotModel(spec)
    except Exception as exc:  # a log is data: whatever is wrong in it is the log's fault
        raise UserError(f"the log's {name} is not a robot model ({type(exc).__name__}: {str(exc)[:120]})",
                        file=str(log.path)) from None


def _json_object(log: RunLog, name: str) -> dict:
    try:
        doc = json.loads(log.attachments[name])
    except (ValueError, UnicodeDecodeError):
        raise UserError(f"the log's {name} is not JSON", file=str(log.path)) from None
    if not isinstance(doc, dict):
        raise UserError(f"the log's {name} is not a JSON object", file=str(log.path))
    return doc


def _checked_parameters(log: RunLog, law_cls, n: int) -> dict:
    """resolved_parameters.json, each block's values shaped as the block declares them (`law_cls`:
    the law's class, as RunData found it)."""
    from mocosim.controllers.registry import PLANTS

    params = _json_object(log, LC.PARAMETERS) if LC.PARAMETERS in log.attachments else {}
    for role, cls in (("plant", PLANTS["rigid"]), ("controller", law_cls)):
        given = params.get(role, {})
        if not isinstance(given, dict):
            raise UserError(f"the log's resolved_parameters.json: {role} is not a mapping", file=str(log.path))
        try:
            resolved = cls.resolve_params(n, given)
        except (KeyError, ValueError, TypeError) as exc:
            raise UserError(f"the log's resolved_parameters.json: {role}: {str(exc)[:160]}", file=str(log.path)) from None
        params[role] = {k: resolved[k].tolist() for k in given}
    return params


class PassiveBlock(Law):
    """The declared claim of a block's passivity (templates.PASSIVE): no law of the chapter, only the
    inequality integral of input . output >= -beta."""
    name = "passive"
    title = "a passive block"
    claims = ("passivity",)


def declared_claims(log: RunLog) -> dict | None:
    """The generic form's (or a foreign log's map's) declared claims, claims.json, checked for the
    shape the validator reads (UserError naming the log otherwise); None without one."""
    if LC.CLAIMS not in log.attachments:
        return None
    doc = _json_object(log, LC.CLAIMS)
    declared, sources, constants = doc.get("declared"), doc.get("sources", {}), doc.get("constants", {})
    if not (isinstance(declared, dict) and isinstance(sources, dict) and isinstance(constants, dict)):
        raise UserError("the log's claims.json is not a claims declaration", file=str(log.path))
    passive = declared.get("passive")
    if passive is not None and not (isinstance(passive, dict) and all(isinstance(passive.get(k), str) and
                                                                      passive[k].count(".") == 1
                                                                      for k in ("input", "output"))):
        raise UserError("the log's claims.json: passive is not {input: unit.output, output: unit.output}",
                        file=str(log.path))
    return doc


def _law_class(log: RunLog, law: str, claims: dict | None):
    """The class whose claims the log is judged by: the logged law, or the declared Lyapunov function
    or passive block."""
    if law:
        if law not in LAWS:
            raise UserError(f"the log names an unknown law {law[:40]!r}" + (
                f" (installed laws that could not be taken: {'; '.join(LAWS.errors)})" if LAWS.errors else ""),
                file=str(log.path))
        return LAWS[law]
    declared = (claims or {}).get("declared", {})
    if isinstance(declared.get("lyapunov"), str):
        from .templates import lyapunov_law

        try:
            return lyapunov_law(declared["lyapunov"], declared.get("gains") or {})
        except UserError as exc:
            raise exc.in_file(str(log.path)) from None
    if declared.get("passive"):
        return PassiveBlock
    raise UserError("the log has no law and declares no claims (a generic scenario without `claims:`?): nothing "
                    "to validate", file=str(log.path))


def _check_joint_states(js, n: int, file: str, completed: bool = True) -> None:
    """/joint_states as the validator reads it: position and velocity of the model's n joints, at
    strictly increasing times, finite in a run that completed (a run that diverged ends on its
    non-finite sample): UserError naming the channel and the message otherwise."""
    for name in ("position", "velocity"):
        if name not in js.fields:
            raise UserError(f"{js.topic} holds no {name} (its messages name no joint?)", file=file)
        if js.fields[name].shape[1] != n:
            raise UserError(f"{js.topic} holds {js.fields[name].shape[1]} joints, the robot model has {n}", file=file)
    if "effort" in js.fields and js.fields["effort"].shape[1] != n:
        raise UserError(f"{js.topic}'s effort holds {js.fields['effort'].shape[1]} values, not {n}", file=file)
    back = np.flatnonzero(np.diff(js.t_ns) <= 0)
    if len(back):
        raise UserError(f"{js.topic}: message {int(back[0]) + 2} is not later than the one before it (t = "
                        f"{js.t_ns[back[0] + 1] * 1e-9:.9g} s): not one run's samples", file=file)
    for name, values in js.fields.items():
        bad = ~np.isfinite(values).all(axis=1)
        if completed and bad.any():
            raise UserError(f"{js.topic}: message {int(np.flatnonzero(bad)[0]) + 1} has a non-finite {name} in a run "
                            "that completed", file=file)


def _check_width(sig, name: str, n: int, file: str, required: bool = False) -> None:
    """A channel's field, where the validator reads it, holds n values per message (UserError otherwise)."""
    if name not in sig.fields:
        if required:
            raise UserError(f"{sig.topic} holds no {name}", file=file)
        return
    if sig.fields[name].shape[1] != n:
        raise UserError(f"{sig.topic}'s {name} holds {sig.fields[name].shape[1]} values, the robot model has {n} "
                        "joints", file=file)


def _held(sig, name: str, t_ns: np.ndarray) -> np.ndarray:
    """A channel's field at the instants t_ns, each the value the channel last had (its samples are
    held: a unit at a slower rate, a bag's topic at its own stamps); before its first sample, its
    first."""
    at = np.searchsorted(sig.t_ns, t_ns, side="right") - 1
    return sig.fields[name][np.clip(at, 0, len(sig.t_ns) - 1)]


def acting(sig_t_ns: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
    """For each step [t_k, t_k+1) of t_ns, the index of the command that acts over it: the last one
    sent before t_k+1 (a command computed from the sample at t_k is published a little after it;
    in mocosim's logs at t_k itself); before the first command, the first. The last step ends one
    median step after its start."""
    ends = np.append(t_ns[1:], t_ns[-1] + (np.median(np.diff(t_ns)) if len(t_ns) > 1 else 1))
    return np.clip(np.searchsorted(sig_t_ns, ends, side="left") - 1, 0, len(sig_t_ns) - 1)


def _constant(value, n: int, k: int, what: str, file: str) -> np.ndarray:
    try:
        v = np.broadcast_to(np.asarray(value, float), (n,))
    except (TypeError, ValueError):
        raise UserError(f"the log's claims.json: {what} is not {n} numbers", file=file) from None
    return np.tile(v, (k, 1))


def _latency_ns(log: RunLog, line: str) -> int:
    """The run's latency on the high-level loop's `line` (actuator: controller -> plant; sensor) [ns], from
    the run's metadata (older logs: from the scenario as run)."""
    meta = log.metadata.get(LC.RUN_INFO, {})
    key = f"latency_{line}_ns"
    if str(meta.get(key, "")).strip():
        return int(meta[key])
    from ..scenario.schema import parse_duration

    given = (log.scenario.get("latency") or {}).get(line, 0) if isinstance(log.scenario.get("latency"), dict) else 0
    try:
        return max(0, parse_duration(given))
    except ValueError:
        raise UserError(f"the log's scenario has latency.{line} = {str(given)[:40]!r}, not a duration",
                        file=str(log.path)) from None


class RunData:
    """The signals of a high-level run, recomputed where the claims need them."""

    def __init__(self, log: RunLog):
        self.log = log
        file = str(log.path)
        self.claims = declared_claims(log)
        self.law = log.metadata.get(LC.RUN_INFO, {}).get("law", "")
        self.cls = _law_class(log, self.law, self.claims)
        self.law = self.law or self.cls.name
        self.plant = _model_from_log(log, "plant")
        if self.plant is None:
            raise UserError("the log has no plant model (a generic scenario without `robot:`?): nothing to validate",
                            file=file)
        self.params = _checked_parameters(log, self.cls, self.plant.n)
        pp = self.params.get("plant", {})
        if not int(pp.get("friction", 1)):
            self.plant.Fv[:], self.plant.Fc[:], self.plant.Foff[:] = 0.0, 0.0, 0.0
        self.v_eps = float(pp.get("v_eps", 0.0))
        self.h_int = float(pp.get("h_int", next(p.default for p in RigidPlant.params if p.name == "h_int")))
        self.gains = {k: np.asarray(v) for k, v in self.params.get("controller", {}).items()}
        js = log.signal(LC.JOINT_STATES)
        _check_joint_states(js, self.plant.n, file, log.status == "completed")
        self.t, self.t_ns = js.t, js.t_ns
        self.h = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.0
        self.q, self.dq = js.fields["position"], js.fields["velocity"]
        n, k = self.q.shape[1], self.q.shape[0]
        constants = (self.claims or {}).get("constants", {})
        cmd = log.signals.get(LC.CONTROLLER_TAU)
        if cmd is not None:
            _check_width(cmd, "effort", n, file)
        self.tau_cmd = (cmd.fields["effort"][acting(cmd.t_ns, self.t_ns)] if cmd is not None and "effort" in cmd.fields
                        else js.fields.get("effort"))
        self.tau = js.fields.get("effort", self.tau_cmd)
        if self.tau is None:
            raise UserError("the log has neither the applied torque (/joint_states effort) nor the commanded one",
                            file=file)
        if self.tau_cmd is None:
            self.tau_cmd = self.tau
        self.joint_ref = LC.REFERENCE in log.signals or "q_d" in constants
        if self.joint_ref:
            if LC.REFERENCE in log.signals:
                ref = log.signal(LC.REFERENCE)
                _check_width(ref, "position", n, file, required=True)
                _check_width(ref, "velocity", n, file)
                self.q_d = _held(ref, "position", self.t_ns)
                self.dq_d = (_held(ref, "velocity", self.t_ns) if "velocity" in ref.fields else
                             _constant(constants.get("dq_d", 0.0), n, k, "dq_d", file))
            else:
                self.q_d = _constant(constants["q_d"], n, k, "q_d", file)
                self.dq_d = _constant(constants.get("dq_d", 0.0), n, k, "dq_d", file)
            acc = self.field(unit_topic("trajectory", "ddq_d"))
            if acc is not None and acc.shape[1] != n:
                raise UserError(f"{unit_topic('trajectory', 'ddq_d')} holds {acc.shape[1]} values, not {n}", file=file)
            self.ddq_d = acc if acc is not None else _constant(constants.get("ddq_d", 0.0), n, k, "ddq_d", file)
            self.e, self.de = self.q_d - self.q, self.dq_d - self.dq
        self.derived = {}  # signals a check computed that `mocosim view` shows
        self.joint_names = js.labels or None
        meta = log.metadata.get(LC.RUN_INFO, {})
        self.period_ns = int(meta.get("period_ns") or 0)
        hold = int(meta.get("controller_period_ns") or 0) or self.period_ns
        # the controller's hold in logged steps (a controller slower than the base period holds its torque)
        self.hold_steps = max(1, int(round(hold / self.period_ns))) if self.period_ns else 1
        self.actuator_latency_ns = _latency_ns(log, "actuator")
        r = meta.get("resumed_from_ns", "")
        self.resumed_from = int(r) * 1e-9 if str(r).strip() not in ("", "0") else None

    def gap_steps(self) -> np.ndarray:
        """The steps (k - 1,) longer than GAP median periods: a foreign log's gaps (none in ours)."""
        dt = np.diff(self.t)
        return dt > GAP * self.h if len(dt) else np.zeros(0, bool)

    def at_rest(self, e) -> tuple[float, float] | None:
        """(max |e(0)|, max |e'(0)|) when the reference never moves (by more than EXERCISE_FLOOR), so
        that the loop is exercised only by how far it starts from it; None when the reference moves.
        e: the run's error (joint, or the task error)."""
        if e is None or not len(self.t) or self.resumed_from is not None:  # a resumed log: moved before
            return None
        if self.joint_ref:
            ref, de0 = self.q_d, float(np.abs(self.de[0]).max())
        else:
            ref = self.field(unit_topic("trajectory", "X_d"))
            dX_d = self.field(unit_topic("trajectory", "dX_d"))
            if ref is None or dX_d is None:
                return None
            de0 = float(np.abs(dX_d[0] - self.plant.jacobian(self.q[0]) @ self.dq[0]).max())
        if float(np.abs(ref[:len(self.t)] - ref[0]).max()) > EXERCISE_FLOOR:
            return None
        return float(np.abs(e[0]).max()), de0

    def field(self, topic: str, name: str = "data"):
        """A field of a topic's signal at the joint states' instants (held: `_held`), None when the log
        has neither."""
        sig = self.log.signals.get(topic)
        if sig is None or name not in sig.fields or not len(sig.t_ns):
            return None
        return _held(sig, name, self.t_ns)

    # ---- the law's Lyapunov function, its closed-form derivative, its passive output ------
    def motion(self) -> Motion:
        """The logged run as the law's Lyapunov function reads it (e~ re-integrated from the
        logged e_dot for the filtered law, chi_hat where the law outputs it)."""
        cls = self.cls
        chi_hat = self.field(unit_topic("controller", "chi_hat"))
        filtered = any(p.name == "e_tilde" for p in cls.outputs)
        return Motion(self.q, self.dq, self.q_d, self.dq_d, self.ddq_d,
                      e_tilde=self.e_tilde() if filtered else None,
                      chi_hat=None if chi_hat is None else chi_hat[:len(self.t)])

    # ---- the law's Lyapunov function (its declaration, with the plant's true model) -------
    def lyapunov(self) -> "JudgedLyapunov | None":
        """The law's declared Lyapunov function evaluated with the plant's true model along the
        logged run (JudgedLyapunov), or None where the law declares none or no V_dot (no claim that
        V decreases)."""
        lyap = self.cls.lyapunov(self.plant, self.gains, self.motion())
        if lyap is None or lyap.V_dot is None:
            return None
        allowance = _EULER_ALLOWANCE.get(self.cls.euler_allowance)
        extra = allowance(self) if allowance is not None else 0.0
        return JudgedLyapunov(lyap.V, lyap.V_dot, lyap.y, extra, lyap.eq)

    def slotine_li_allowance(self) -> np.ndarray:
        """The adaptation's Euler step adds 1/2 dchi^T F dchi, and holds e_r^T Phi chi~ over the
        step while the plant sees it vary: h |p_{k+1} - p_k| with p = e_r^T Phi chi~ (per step)."""
        m, g = self.plant, self.gains
        L = g["Lambda"]
        e_r = self.de + L * self.e
        tilde, F, _ = self.parameter_error()
        chi_hat = self.field(unit_topic("controller", "chi_hat"))[:len(self.t)]
        d = np.diff(chi_hat, axis=0)
        p = np.array([er @ (m.regressor_sl(a, b, b + er, acc) @ x) for a, b, er, acc, x in
                      zip(self.q, self.dq, e_r, self.ddq_d + L * self.de, tilde)])
        return 0.5 * np.einsum("ki,i,ki->k", d, F, d) + np.diff(self.t) * np.abs(np.diff(p))

    def craig_allowance(self) -> np.ndarray:
        """Craig's [14.84] Euler step: dchi^T F dchi plus the cross term 2 (b^T P x)^T A_hat^-1
        Phi(q, q', q'') chi~ held over the step, q'' the plant's true acceleration under the
        applied torque (per step)."""
        m = self.plant
        _, p12, p22 = craig_P(*bandwidth_gains(self.gains, self.q.shape[1]))
        bPx = p12 * self.e + p22 * self.de
        tilde, F, _ = self.parameter_error()
        chi_hat = self.field(unit_topic("controller", "chi_hat"))[:len(self.t)]
        d = np.diff(chi_hat, axis=0)
        p = []
        for q, dq, tau, x, A_hat, b in zip(self.q, self.dq, self.tau, tilde, self.estimated_inertia(), bPx):
            ddq = m.forward_dynamics(q, dq, tau, self.v_eps)
            p.append(2 * np.linalg.solve(A_hat, b) @ (m.regressor(q, dq, ddq) @ x))
        return np.einsum("ki,i,ki->k", d, F, d) + np.diff(self.t) * np.abs(np.diff(np.array(p)))

    def _adapt_mask(self, k):
        return adapt_mask(self.plant.n, int(self.gains.get("adapt", 0)))[:k]

    def zoh_tolerance(self, y):
        """h max(|y_k|, |y_{k+1}|) |u_{k+1} - u_k| per step (u the commanded torque, or w). A controller
        slower than the log (its hold H = m h) changes u every m steps: each step of a held interval
        gets the interval's change |u_{c+m} - u_c| (the held torque falls behind the ideal one by up
        to that over the interval, the last step's share being h |y| of it)."""
        u = self.field(unit_topic("controller", self.cls.held_input)) if self.cls.held_input != "tau" else None
        u = self.tau_cmd if u is None else u
        yn = np.linalg.norm(y, axis=1)
        ymax = np.maximum(yn[1:], yn[:-1])
        m = self.hold_steps
        if m > 1 and len(u) > 1:
            starts = np.arange(0, len(u) - 1, m)  # the controller's instants (the log starts at one)
            change = np.linalg.norm(u[np.minimum(starts + m, len(u) - 1)] - u[starts], axis=1)
            du = change[np.arange(len(u) - 1) // m]
        else:
            du = np.linalg.norm(np.diff(u, axis=0), axis=1)
        return np.diff(self.t) * ymax * du

    def hold_effect(self):
        return _once(self, 'hold_effect', (), self._hold_effect)

    def _hold_effect(self):
        """The law's error equation under the zero-order hold alone (pipeline/validation/ideal.py):
        (e_s, e*, e, e') with e_s the error of the ideal sampled loop (exact model, no delay, the
        torque held) from the logged q(0), q'(0) and reference, e* the chapter's solution from
        e(0), e'(0) ([14.25]; [14.36] for the position part of the task error, e and e' from the
        plant's kinematics), and the run's own e, e' in the same coordinates. A priori: the period,
        the gains, the true model, the initial state and the reference."""
        scheme = self.cls.error_scheme
        m, t = self.plant, self.t
        if scheme == "task":
            k = len(t)
            X_d, dX_d, ddX_d = (self.field(unit_topic("trajectory", f))[:k] for f in ("X_d", "dX_d", "ddX_d"))
            Kp, Kd = self.task_gains()
            g = self.gains
            null = ((float(np.ravel(g["Kn"])[0]), float(np.ravel(g["Dn"])[0]), np.asarray(g["q_rest"], float))
                    if m.n > 6 else None)
            q, _ = ideal.task_loop(m, t, self.q[0], self.dq[0], X_d, dX_d, ddX_d, Kp, Kd, null, self.h_int, self.v_eps)
            e = np.array([x[:3] - m.ee_pose(a)[:3, 3] for x, a in zip(X_d, self.q)])
            de = np.array([v[:3] - m.jacobian(a)[:3] @ b for v, a, b in zip(dX_d, self.q, self.dq)])
            e_s = np.array([x[:3] - m.ee_pose(a)[:3, 3] for x, a in zip(X_d, q)])
            Kp, Kd = Kp[:3], Kd[:3]
        else:
            Kp, Kd = bandwidth_gains(self.gains, self.q.shape[1])
            q, _ = ideal.joint_loop(m, t, self.q[0], self.dq[0], self.q_d, self.dq_d, self.ddq_d, Kp, Kd,
                                    self.h_int, self.v_eps)
            e, de, e_s = self.e, self.de, self.q_d - q
        e_star = C.error_dynamics_solution(t, e[0], de[0], Kp, Kd)
        return e_s, e_star, e, de

    def task_gains(self):
        """Kp = omega^2, Kd = 2 xi omega of the task law, per task coordinate (6)."""
        return bandwidth_gains(self.gains, 6)

    def reference_step(self, error_space: bool = False) -> float:
        return _once(self, 'reference_step', (error_space,), self._reference_step)

    def _reference_step(self, error_space: bool = False) -> float:
        """d_ref: the largest change over a period of the ideal torque along the reference,
        A(q_d) q_d'' + C(q_d, q_d') q_d' + Q(q_d) (error_space: of w = q_d''). A priori."""
        if error_space:
            gam = self.ddq_d
        else:
            m = self.plant
            gam = np.array([m.A(a) @ c + m.C(a, b) @ b + m.Q(a) for a, b, c in zip(self.q_d, self.dq_d, self.ddq_d)])
        lag = min(self.hold_steps, len(gam) - 1)  # over the controller's hold (a period, or m)
        return float(np.abs(gam[lag:] - gam[:-lag]).max()) if len(gam) > 1 else 0.0

    def e_tilde(self) -> np.ndarray:
        return _once(self, 'e_tilde', (), self._e_tilde)

    def _e_tilde(self) -> np.ndarray:
        """e~ of [14.67] integrated from the logged e_dot as the law does (Euler, e~(0) = 0)."""
        L = self.gains["Lambda"]
        et = np.zeros_like(self.e)
        for k in range(1, len(et)):
            et[k] = et[k - 1] + (self.t[k] - self.t[k - 1]) * (-L * et[k - 1] + self.de[k - 1])
        return et

    def parameter_error(self):
        return _once(self, 'parameter_error', (), self._parameter_error)

    def _parameter_error(self):
        """(chi~ = chi - chi_hat along the run (k, p), the weights F = 1/gamma of the adapted
        parameters (0 elsewhere), the adapted mask), chi the plant's true parameters."""
        chi_true = self.plant.chi()
        chi_hat = self.field(unit_topic("controller", "chi_hat"))[:len(self.t)]
        mask = self._adapt_mask(len(chi_true))
        return chi_true - chi_hat, parameter_weights(self.gains, self.plant.n), mask

    def parameter_energy(self) -> np.ndarray:
        """1/2 chi~^T F chi~ along the run."""
        tilde, F, _ = self.parameter_error()
        return 0.5 * np.einsum("ki,i,ki->k", tilde, F, tilde)

    def estimated_inertia(self) -> np.ndarray | None:
        return _once(self, 'estimated_inertia', (), self._estimated_inertia)

    def _estimated_inertia(self) -> np.ndarray | None:
        """A(q, chi_hat) at every sample (k, n, n) from the logged chi_hat (adaptive.estimated_inertia),
        None without one. Computed once per log."""
        chi_hat = self.field(unit_topic("controller", "chi_hat"))
        return None if chi_hat is None else estimated_inertia(self.plant, self.q, chi_hat[:len(self.t)])

    def energies(self):
        """(E, U) along the run, from the plant's true model [J]."""
        m = self.plant
        E = np.array([m.kinetic_energy(a, b) for a, b in zip(self.q, self.dq)])
        U = np.array([m.potential_energy(a) for a in self.q])
        return E, U

    def task_error(self):
        """The task error [p_d - p, theta u] along the run from the plant's kinematics (None without
        X_d)."""
        from mocosim.controllers.task import task_error

        X_d = self.field(unit_topic("trajectory", "X_d"))
        if X_d is None:
            return None
        return np.array([task_error(x, self.plant.ee_pose(q)) for x, q in zip(X_d, self.q)])


# the per-step allowance of the adaptation's explicit Euler step, by Law.euler_allowance (a tolerance of the
# validator, not part of the law's claim)
_EULER_ALLOWANCE = {"slotine_li": RunData.slotine_li_allowance, "craig": RunData.craig_allowance}


class JudgedLyapunov(NamedTuple):
    """A law's Lyapunov function along a logged run, as the checks judge it."""
    V: np.ndarray        # (k,) in the law's V_unit
    V_dot: np.ndarray    # (k,) its closed form [V_unit/s]
    y: np.ndarray        # (k, n) the passive output the hold's tolerance reads
    extra: np.ndarray | float  # a per-step allowance beyond the hold's (the adaptation's Euler step)
    eq: str              # its equations, for the reports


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


def _arg(opts: dict, key: str, default, file: str, check: str):
    v = opts.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"expected a number, got {v!r}", file=file, key=f"checks.{check}.{key}")
    return float(v)


def validate_log(path: str | Path, log: RunLog | None = None, rejudge: dict | None = None) -> Report:
    """Every check the law claims (or the scenario asks for) on one log (`log`: the log at
    `path` when the caller has read it already; `rejudge`: the checks' settings changed, as
    {"converges.eps": 1e-4}, listed in the report's overrides as checks.<key>)."""
    log = read_log(path) if log is None else log
    meta = log.metadata.get(LC.RUN_INFO, {})
    if not meta:
        raise UserError("not a mocosim log (missing its mocosim metadata record): nothing to validate",
                        file=str(path))
    if not (meta.get("law") or LC.CLAIMS in log.attachments) or LC.model_attachment("plant") not in log.attachments:
        raise UserError("the log has no law and no declared claims with the plant's model (a generic scenario "
                        "without `robot:` and `claims:`?): nothing to validate", file=str(path))
    name = meta.get("scenario_name", Path(path).stem)
    try:
        overrides = json.loads(meta.get("overrides") or "{}")
    except ValueError:
        overrides = {}
    overrides = overrides if isinstance(overrides, dict) else {}
    overrides.update({f"checks.{k}": v for k, v in (rejudge or {}).items()})  # (the run's own, then the re-judging)
    report = Report(name, str(path), log.status if log.status != "completed" else "completed",
                    scenario=meta.get("scenario_file", ""), overrides=overrides, facts=_facts(log))
    ended = None
    if log.status != "completed":
        reason = log.run.get("reason", "the log is truncated")
        t_end = log.run.get("t_end_ns")
        ended = f"the run ended early{f' at t = {int(t_end) * 1e-9:.4g} s' if t_end else ''} ({reason})"
        report.results.append(C.CheckResult("run_completed", False, detail=f"FAIL: {log.status}: {reason}"))
    if LC.JOINT_STATES not in log.signals:
        report.results.append(C.CheckResult("run_completed", False, detail="FAIL: no /joint_states in the log"))
        return report
    rd = RunData(log)
    settings = _settings(log, rd.cls, rejudge)
    file = str(path)
    t = rd.t
    lyap = rd.lyapunov() if rd.joint_ref else None
    e = rd.e if rd.joint_ref else rd.task_error()
    if e is not None:
        report.derived["e_max"] = (t, np.abs(e).max(axis=1))
    if lyap is not None:
        V, Vdot, y, extra, eq = lyap
        report.derived["V"] = (t, V)
        report.derived["V_dot_closed_form"] = (t, Vdot)
        report.derived["V_dot_numeric"] = (t[1:], np.diff(V) / np.diff(t))
    resumed = rd.resumed_from is not None
    conds = conditions(rd)
    rest = rd.at_rest(e)
    for check, opts in settings.items():
        if resumed and check in FROM_START:
            res = C.skipped(check, f"not judged: the log resumes a run at t = {rd.resumed_from:.4g} s and this "
                                   "claim needs the run from its start (validate the log of the whole run)")
        else:
            try:
                res = _run_check(check, opts, rd, lyap, e, file)
            except UserError:
                raise
            except Exception as exc:  # a bug or a log the check cannot read: the validator's error
                report.error = f"check {check} could not run: {type(exc).__name__}: {exc}"
                res = C.CheckResult(check, False, detail=f"ERROR: {report.error}")
        res.source = provenance(rd.law, check, rd.gains)
        if rd.cls is PassiveBlock or rd.cls.name.startswith("lyapunov:"):
            res.source = f"declared: {rd.cls.title}" if check != "bounded" else res.source
        broken = [c for c in conds if not c.holds and (not c.checks or check in c.checks)]
        if is_claim(res.source) and broken:
            _not_applicable(res, broken, rd.h)
        if ended and check in WHOLE_RUN:  # a run that diverged has not converged, applicable or not
            res.passed = False
            res.detail = f"FAIL: {ended}; the claim is about the whole run. " + res.detail.removeprefix("holds: ")
        if res.passed and check != "bounded" and rest is not None and \
                rest[0] <= (_arg(opts, "eps", 1e-2, file, check) if check == "converges" else EXERCISE_FLOOR):
            res.passed = None  # a pass that judged nothing: the loop never left its equilibrium
            res.detail = (f"not exercised: the reference never moves and the run starts at it (|e(0)| = "
                          f"{rest[0]:.3g}, |e'(0)| = {rest[1]:.3g}); as run: {res.detail}")
        report.results.append(res)
    report.derived.update(rd.derived)
    by = {r.check: r for r in report.results}
    if lyap is not None:  # one figure per quantity: the check's own value where it ran
        ly = by.get("lyapunov_nonincreasing")
        report.metrics["worst_V_increase"] = (ly.values["worst_increase"] if ly is not None and "worst_increase" in
                                              ly.values else float(np.diff(V).max()) if len(V) > 1 else 0.0)
    if e is not None:
        second_half = t >= t[0] + 0.5 * (t[-1] - t[0])
        report.metrics["max_error_after_half"] = float(np.abs(e[second_half]).max())
    report.metrics["rms_torque"] = float(np.sqrt(np.mean(rd.tau ** 2)))
    report.metrics["wall_s"] = float(log.run.get("wall_s", "nan") or "nan")
    return report


def _facts(log: RunLog) -> dict[str, float]:
    """A foreign log's timing facts (pipeline/foreign.py: metadata `bag`), as numbers."""
    out = {}
    for k, v in log.metadata.get("bag", {}).items():
        try:
            out[k] = float(v)
        except ValueError:
            continue
    return out


def facts_text(facts: dict) -> str:
    """The facts of a foreign log in one line."""
    if not facts:
        return ""
    text = (f"sample period {1e3 * facts['sample_period_s']:.4g} ms, jitter {1e3 * facts['jitter_std_s']:.3g} ms "
            f"(std; largest {1e3 * facts['jitter_max_s']:.3g} ms), {int(facts['gaps'])} gap(s)"
            + (f" (longest {1e3 * facts['longest_gap_s']:.4g} ms)" if facts["gaps"] else ""))
    if "command_latency_s" in facts:
        lat = facts["command_latency_s"]
        text += (f", command-to-state latency ~ {1e3 * lat:.3g} ms" if lat == lat else
                 ", command-to-state latency not measurable (no command, or no effort that follows it)")
    return text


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
    scale = float(np.sum(p[:-1] * np.diff(rd.t))) if len(p) > 1 else 0.0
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
    duration = int(rd.log.metadata.get(LC.RUN_INFO, {}).get("duration_ns", 0)) * 1e-9 or t[-1]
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
                      _arg(opts, "t_settle", 0.5 * duration, file, check), nm)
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
    f_ns = rd.actuator_latency_ns % rd.period_ns if rd.period_ns else 0
    if f_ns and len(t) > 1:
        # a latency that is not a whole number of periods splits each step at the arrival t_k + f: the torque
        # applied at t_k acts until then, the one the plant holds at t_k+1 after (the master's semantics)
        f = f_ns * 1e-9
        q_f = np.array([ideal.held_step(m, a, b, tau, f, rd.h_int, rd.v_eps)[0]
                        for a, b, tau in zip(rd.q[:-1], rd.dq[:-1], rd.tau[:-1])])
        work = (np.einsum("ki,ki->k", rd.tau[:-1], q_f - rd.q[:-1])
                + np.einsum("ki,ki->k", rd.tau[1:], rd.q[1:] - q_f))
    fr = np.array([m.friction(b, rd.v_eps) for b in rd.dq])
    fp = np.einsum("ki,ki->k", fr, rd.dq)
    loss = 0.5 * (fp[1:] + fp[:-1]) * np.diff(t)
    tol = _arg(opts, "tol", 1e-6 * float(np.abs(H).max()) + 1e-3 * float(np.sum(np.abs(loss))), file, check)
    res = C.energy_balance(t, H, work, loss, tol)
    if f_ns:
        res.detail += f" (each step split at the torque's arrival, {f_ns * 1e-6:g} ms after its start)"
    rd.derived["energy_residual"] = (t, res.values.pop("residual"))
    return res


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
    duration = int(rd.log.metadata.get(LC.RUN_INFO, {}).get("duration_ns", 0)) * 1e-9 or t[-1]
    vN = np.array([(np.eye(m.n) - np.linalg.pinv(J) @ J) @ dq for J, dq in
                   ((m.jacobian(q), dq) for q, dq in zip(rd.q, rd.dq))])  # Moore-Penrose: the validator's own
    res = C.converges(t, vN, _arg(opts, "eps", 1e-2, file, check),
                      _arg(opts, "t_settle", 0.75 * duration, file, check), names)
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


# ---- reports ----------------------------------------------------------------------------
def _margin(c) -> str:
    if c.margin != c.margin:
        return ""
    return f"{c.margin:.3g}" + (f" {c.unit}" if c.unit else "")


def _verdict(c) -> str:
    return "FAIL" if c.passed is False else c.verdict


def _header(r: Report) -> str:
    ov = ", ".join(f"{k}={v}" for k, v in r.overrides.items()) or "none"
    return (f"{r.run}: log {r.path}; scenario {r.scenario or '?'}; overrides {ov}; run {r.status}"
            + (f"; {facts_text(r.facts)}" if r.facts else "") + ("" if r.judged else f"; {NO_CLAIM}"))


NO_CLAIM = "no claim judged (each was not applicable, not exercised or not judged): not a pass"


def table(reports: list[Report]) -> str:
    """Plain text for the terminal: a header per log, a row per check."""
    out = []
    for r in reports:
        rows = [("check", "claim", "verdict", "margin", "first violation", "worst at", "detail")]
        for c in r.results:
            rows.append((c.check, c.source, _verdict(c), _margin(c), "" if c.t_first is None else f"t={c.t_first:.4g}s",
                         "" if c.t_worst is None else f"t={c.t_worst:.4g}s", " ".join(c.detail.splitlines())))
        widths = [max(len(row[i]) for row in rows) for i in range(6)]
        out.append(_header(r))
        out += ["  " + "  ".join(row[i].ljust(widths[i]) for i in range(6)) + "  " + row[6] for row in rows]
    return "\n".join(out)


def summary(r: Report, width: int = 100) -> str:
    """One screen for `mocosim run`: a line per check (verdict, check, margin, the first violation)
    and the verdict of the run; details cut to `width` characters (`mocosim validate` has them whole)."""
    out = [f"validation of {r.path}:"]
    for c in r.results:
        where = "" if c.t_first is None else f" from t = {c.t_first:.4g} s"
        line = f"  {_verdict(c):<14} {c.check:<24} {_margin(c):>14}{where}"
        if c.passed is not True:
            detail = " ".join(c.detail.splitlines()).removeprefix("FAIL: ")
            line += "  " + (detail if len(detail) <= width else detail[:width - 3] + "...")
        out.append(line.rstrip())
    failed = [c.check for c in r.results if c.passed is False]
    if failed:
        out.append(f"{len(failed)} of {len(r.results)} checks FAIL: {', '.join(failed)}"
                   + ("" if r.status == "completed" else f" (the run {r.status})"))
    elif not r.passed:
        out.append(f"the run {r.status}: not a pass" if r.status != "completed" else "not a pass")
    else:
        out.append("every check holds" if r.judged else NO_CLAIM)
    return "\n".join(out)


def report_dict(r: Report) -> dict:
    """A report as the JSON object `validate --format json` writes for it (its derived signals left out)."""
    return {"run": r.run, "log": r.path, "scenario": r.scenario, "overrides": r.overrides,
            "status": r.status, "passed": r.passed, "judged": r.judged, "error": r.error, "metrics": r.metrics,
            "facts": r.facts,
            "checks": [{"check": c.check, "verdict": c.verdict, "margin": None if np.isnan(c.margin)
                        else c.margin, "margin_unit": c.unit, "provenance": c.source,
                        "t_worst": c.t_worst, "t_first": c.t_first,
                        "detail": c.detail, **{k: v for k, v in c.values.items() if np.isscalar(v)}}
                       for c in r.results]}


_CHECK_KEYS = ("check", "verdict", "margin", "margin_unit", "provenance", "t_worst", "t_first", "detail")


def report_from_dict(d: dict) -> Report:
    """The Report of report_dict's object (its derived signals empty); KeyError, TypeError or
    ValueError for an object that is not one."""
    passed = {"pass": True, "fail": False, "skip": None}
    results = [C.CheckResult(str(c["check"]), passed[c["verdict"]],
                             float("nan") if c["margin"] is None else float(c["margin"]),
                             c["t_worst"], str(c["detail"]), {k: v for k, v in c.items() if k not in _CHECK_KEYS},
                             str(c["margin_unit"]), c["t_first"], str(c["provenance"]))
               for c in d["checks"]]
    return Report(str(d["run"]), str(d["log"]), str(d["status"]), results, {}, dict(d["metrics"]),
                  str(d["scenario"]), dict(d["overrides"]), str(d["error"]), dict(d.get("facts", {})))


def to_json(reports: list[Report]) -> str:
    """The reports as JSON (a list, one object per log)."""
    return json.dumps([report_dict(r) for r in reports], indent=2, default=float)


def to_junit(reports: list[Report], suite: str = "mocosim.validate") -> str:
    """JUnit XML for `validate`: a testsuite per log (properties: log, scenario, overrides), a
    testcase per check; a <failure> is a claim that failed, <skipped> one not judged."""
    from xml.sax.saxutils import escape as _escape, quoteattr as _quoteattr

    def quoteattr(text):  # XML 1.0 allows no control character but tab and newline, not even as a reference
        return _quoteattr(printable(text, keep_newlines=True))

    def escape(text):
        return _escape(printable(text, keep_newlines=True))

    parts, total, fails_all = [], 0, 0
    for r in reports:
        unjudged = 0 if r.judged else 1  # a testcase for the exit code's reason, as a CI server counts it
        fails = sum(c.passed is False for c in r.results) + unjudged
        skips = sum(c.passed is None for c in r.results)
        tests = len(r.results) + unjudged
        name = f"{suite}.{r.run}"
        parts += [f"  <testsuite name={quoteattr(name)} tests=\"{tests}\" failures=\"{fails}\" errors=\"0\" "
                  f"skipped=\"{skips}\">", "    <properties>"]
        props = [("log", r.path), ("scenario", r.scenario), ("overrides", json.dumps(r.overrides, default=str))]
        props += [(f"fact.{k}", v) for k, v in r.facts.items()]
        for k, v in props:
            parts.append(f"      <property name={quoteattr(k)} value={quoteattr(str(v))}/>")
        parts.append("    </properties>")
        for c in r.results:
            head = f"    <testcase classname={quoteattr(name)} name={quoteattr(c.check)}"
            if c.passed is False:
                parts.append(head + f"><failure message={quoteattr(c.detail[:300])} type=\"claim failed\">"
                             f"{escape(c.detail)}</failure></testcase>")
            elif c.passed is None:
                parts.append(head + f"><skipped message={quoteattr(c.detail[:300])}/></testcase>")
            else:
                parts.append(head + "/>")
        if unjudged:
            parts.append(f"    <testcase classname={quoteattr(name)} name=\"claims_judged\"><failure "
                         f"message={quoteattr(NO_CLAIM)} type=\"no claim judged\"/></testcase>")
        parts.append("  </testsuite>")
        total += tests
        fails_all += fails
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<testsuites name={quoteattr(suite)} tests="{total}" '
            f'failures="{fails_all}" errors="0">\n' + "\n".join(parts) + "\n</testsuites>\n")


def md_cell(text) -> str:
    """A GFM table cell: pipes escaped, no line breaks, control characters as escapes."""
    text = str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\r", " ").replace("\n", " ")
    return printable(text)


def to_markdown(reports: list[Report]) -> str:
    """The reports as GitHub-flavoured Markdown: a heading and a table per log."""
    lines = []
    for r in reports:
        ov = ", ".join(f"`{k}={v}`" for k, v in r.overrides.items()) or "none"
        verdict = "holds every check" if r.passed else "**FAIL**" if r.judged else f"**{NO_CLAIM}**"
        lines += [f"### {md_cell(r.run)}: {verdict}", "",
                  f"log `{md_cell(r.path)}`, scenario `{md_cell(r.scenario or '?')}`, overrides {md_cell(ov)}, "
                  f"run {r.status}" + (f"; {md_cell(facts_text(r.facts))}" if r.facts else ""), "",
                  "| check | claim | verdict | margin | first violation | worst at | detail |",
                  "|---|---|---|---|---|---|---|"]
        for c in r.results:
            lines.append("| " + " | ".join(md_cell(x) for x in (
                c.check, c.source, "**FAIL**" if c.passed is False else c.verdict, _margin(c),
                "" if c.t_first is None else f"{c.t_first:.4g} s", "" if c.t_worst is None else f"{c.t_worst:.4g} s",
                c.detail)) + " |")
        lines.append("")
    return "\n".join(lines)
