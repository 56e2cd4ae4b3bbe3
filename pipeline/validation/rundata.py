"""A logged run's data as the checks read it: the models and gains rebuilt from the log, the signals on
one time base, and the quantities recomputed from the logged state (the law's Lyapunov function with
the plant's true model, e~, chi~, energies, the task error, the hold's a priori effect)."""
from __future__ import annotations

import json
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
from ..errors import UserError
from ..log.logreader import RunLog

# a run whose reference moves by at most this and that starts within it of the reference (|e(0)|, and
# |e'(0)|) never leaves the loop's equilibrium: a claim it passes is "not exercised" [rad, m]
EXERCISE_FLOOR = 1e-6
# a step longer than this many median periods is a gap of the log (a foreign log's lost samples)
GAP = 1.5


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
        constants = (self.claims or {}).get("constants", {})
        self._torques(js, file)
        self.joint_ref = LC.REFERENCE in log.signals or "q_d" in constants
        if self.joint_ref:
            self._reference(constants, file)
        self.derived = {}  # signals a check computed that `mocosim view` shows
        self.joint_names = js.labels or None
        self._timing(log)

    def _torques(self, js, file: str) -> None:
        """tau_cmd, the commanded torque acting at each sample (the controller's, else the applied
        one) and tau, the applied torque (/joint_states effort, else the commanded one)."""
        n = self.q.shape[1]
        cmd = self.log.signals.get(LC.CONTROLLER_TAU)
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

    def _reference(self, constants: dict, file: str) -> None:
        """q_d, dq_d, ddq_d at every sample (held from /reference, or the declared constants) and
        the errors e = q_d - q, de = dq_d - dq."""
        n, k = self.q.shape[1], self.q.shape[0]
        log = self.log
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

    def _timing(self, log: RunLog) -> None:
        """The run's period, the controller's hold in logged steps (a controller slower than the base
        period holds its torque), the actuator latency and where a resumed run started [s]."""
        meta = log.metadata.get(LC.RUN_INFO, {})
        self.period_ns = int(meta.get("period_ns") or 0)
        hold = int(meta.get("controller_period_ns") or 0) or self.period_ns
        self.hold_steps = max(1, int(round(hold / self.period_ns))) if self.period_ns else 1
        self.actuator_latency_ns = _latency_ns(log, "actuator")
        r = meta.get("resumed_from_ns", "")
        self.resumed_from = int(r) * 1e-9 if str(r).strip() not in ("", "0") else None
        # the run's planned duration (its scenario's; a run ended early has a shorter log) [s]
        self.duration = int(meta.get("duration_ns") or 0) / 1e9 or float(self.t[-1])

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
        tilde, F = self.parameter_error()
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
        tilde, F = self.parameter_error()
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
        held = self.cls.held_input
        u = self.tau_cmd if held == "tau" else self.field(unit_topic("controller", held))
        u = self.tau_cmd if u is None else u  # (a foreign log without the law's held input)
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
            q, _ = ideal.shared(ideal.task_loop, m, t, self.q[0], self.dq[0], X_d, dX_d, ddX_d, Kp, Kd, null,
                                self.h_int, self.v_eps)
            e = np.array([x[:3] - m.ee_pose(a)[:3, 3] for x, a in zip(X_d, self.q)])
            de = np.array([v[:3] - m.jacobian(a)[:3] @ b for v, a, b in zip(dX_d, self.q, self.dq)])
            e_s = np.array([x[:3] - m.ee_pose(a)[:3, 3] for x, a in zip(X_d, q)])
            Kp, Kd = Kp[:3], Kd[:3]
        else:
            Kp, Kd = bandwidth_gains(self.gains, self.q.shape[1])
            q, _ = ideal.shared(ideal.joint_loop, m, t, self.q[0], self.dq[0], self.q_d, self.dq_d, self.ddq_d, Kp,
                                Kd, self.h_int, self.v_eps)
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
        if len(gam) < 2:
            return 0.0
        lag = min(self.hold_steps, len(gam) - 1)  # over the controller's hold (a period, or m)
        return float(np.abs(gam[lag:] - gam[:-lag]).max())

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
        parameters (0 elsewhere)), chi the plant's true parameters."""
        chi_hat = self.field(unit_topic("controller", "chi_hat"))[:len(self.t)]
        return self.plant.chi() - chi_hat, parameter_weights(self.gains, self.plant.n)

    def parameter_energy(self) -> np.ndarray:
        """1/2 chi~^T F chi~ along the run."""
        tilde, F = self.parameter_error()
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
