"""What `mocosim view` shows, as plain data: named, coloured series, the check events on the
timeline and the views that group them, per law family. view.py sends it to rerun; this module
never imports rerun, so what a user sees is testable without a viewer.

- joint laws: q with q_d, e and e_dot, the torque commanded and applied (one colour per joint,
  the reference in the same colour, lighter);
- task laws: the end-effector position p (from the plant's kinematics) with p_d, and e_x;
- Lyapunov: the law's V, the validator's V with the largest value each step may reach (V_k plus
  the check's zero-order-hold tolerance), V_dot closed form and numeric;
- adaptive laws: each parameter estimate by its name in the book's notation (M_j, MX_j, XX_j, ...,
  Ia_j, Fv_j, Fc_j, Foff_j), grouped by body, with the plant's true value as a reference line;
- check events: first violation, worst point, and the run's end with its reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .log import log_contract as LC
from .log.logreader import RunLog

# matplotlib's tab10, one colour per joint (or axis)
PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
TASK_AXES = ["x", "y", "z", "rx", "ry", "rz"]
TASK_OUTPUTS = {"X_d", "dX_d", "ddX_d", "e_x", "de_x"}
# the inertial parameters of body j in RobotModel.chi()'s order, named as in the book's
# dynamic models (Khalil and Dombre: M_j, MX_j, ..., ZZ_j), then the drive's
INERTIAL = ["M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ"]
DRIVE = ["Ia", "Fv", "Fc", "Foff"]
# the parameter estimates' views: one per family of one unit (a view's scale is its family's)
FAMILIES = (("masses [kg]", ("M",)), ("first moments [kg m]", ("MX", "MY", "MZ")),
            ("inertias [kg m^2]", ("XX", "XY", "YY", "XZ", "YZ", "ZZ", "Ia")),
            ("viscous friction [N m s/rad]", ("Fv",)), ("Coulomb friction and offset [N m]", ("Fc", "Foff")))


def color(k: int, reference: bool = False) -> tuple[int, int, int, int]:
    """The k-th colour; a reference (q_d, p_d, a true value) in the same hue, translucent."""
    r, g, b = PALETTE[k % len(PALETTE)]
    return (r, g, b, 110 if reference else 255)


def ns(t_s) -> np.ndarray:
    """Seconds (the validator's time axis) as integer nanoseconds (the log's)."""
    return np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)


@dataclass(frozen=True)
class Series:
    """One named, coloured time series of the view."""
    path: str         # entity path
    t_ns: np.ndarray  # int64 ns, as in the log (a float time axis loses nanoseconds far from 0)
    y: np.ndarray     # one value per instant
    name: str        # legend
    color: tuple[int, int, int, int]


@dataclass(frozen=True)
class Event:
    """A check event on the timeline (first violation, worst point, the run's end)."""
    t: float         # s
    level: str       # rerun TextLog level: ERROR, WARN, INFO, DEBUG
    text: str


@dataclass
class Content:
    """Everything `mocosim view` shows, as data: series, events, the signal views and the parameter
    views."""
    series: list[Series] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    views: list[tuple[str, list[str]]] = field(default_factory=list)            # signals
    parameter_views: list[tuple[str, list[str]]] = field(default_factory=list)  # adaptive estimates
    frame: tuple[np.ndarray, float] | None = None  # the robot's reach along the run: (centre, radius) [m]
    paths3d: list[tuple[str, np.ndarray, str, tuple]] = field(default_factory=list)  # (entity, (k, 3) [m], name, colour)
    y_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)  # view title -> its fixed y range

    def add(self, path, t_ns, y, name, colour):
        """Add a series."""
        self.series.append(Series(path, np.asarray(t_ns, dtype=np.int64), np.asarray(y, float), name, colour))
        return path


def parameter_names(n: int) -> list[tuple[str, str]]:
    """(group, name) of each entry of chi for n joints: the bodies' inertial parameters, then
    the rotor inertias and the friction parameters (RobotModel.chi's layout)."""
    out = [(f"body {j}", f"{p}{j}") for j in range(1, n + 1) for p in INERTIAL]
    out += [("drives", f"{p}{j}") for p in DRIVE for j in range(1, n + 1)]
    return out


def _labels(log: RunLog, topic: str, width: int, joints: list[str]) -> list[str]:
    output = topic.rsplit("/", 1)[-1]
    if output in TASK_OUTPUTS and width == 6:
        return TASK_AXES
    if joints and width == len(joints):
        return joints
    sig = log.signals[topic]
    return sig.labels if sig.labels and len(sig.labels) == width else [str(j + 1) for j in range(width)]


SYMBOLS = {LC.unit_topic("controller", "V"): "V (law)", LC.unit_topic("controller", "e_x"): "e_x",
           LC.unit_topic("controller", "de_x"): "de_x", LC.unit_topic("trajectory", "X_d"): "X_d",
           LC.unit_topic("controller", "e_r"): "e_r"}


def _symbol(topic: str, field_: str) -> str:
    return {(LC.JOINT_STATES, "position"): "q", (LC.JOINT_STATES, "velocity"): "dq",
            (LC.JOINT_STATES, "effort"): "tau applied", (LC.REFERENCE, "position"): "q_d",
            (LC.REFERENCE, "velocity"): "dq_d", (LC.CONTROLLER_ERROR, "position"): "e",
            (LC.CONTROLLER_ERROR, "velocity"): "e_dot",
            (LC.CONTROLLER_TAU, "effort"): "tau commanded"}.get((topic, field_), topic.strip("/"))


def _signals(c: Content, log: RunLog, joints: list[str], chi_true) -> dict[str, list[str]]:
    """Every recorded signal (the estimates by parameter name); returns the paths per topic/field."""
    paths: dict[str, list[str]] = {}
    for topic, sig in log.signals.items():
        t = sig.t_ns
        joint_state = sig.schema.endswith("JointState")
        for field_, values in sig.fields.items():
            key = f"{topic}/{field_}" if joint_state else topic
            if topic == LC.unit_topic("controller", "chi_hat") and chi_true is not None \
                    and values.shape[1] == len(chi_true):
                paths[key] = _parameters(c, t, values, chi_true, len(joints))
                continue
            width = values.shape[1]
            labels = joints if joint_state and len(joints) == width else _labels(log, topic, width, joints)
            # the reference, and the second signal of a pair shown together, translucent
            reference = topic in (LC.REFERENCE, LC.unit_topic("trajectory", "X_d")) or \
                (topic, field_) in ((LC.CONTROLLER_ERROR, "velocity"), (LC.JOINT_STATES, "effort"))
            symbol = _symbol(topic, field_) if joint_state else SYMBOLS.get(topic, topic.strip("/"))
            per_element = joint_state or width > 1
            paths[key] = [c.add(f"{key}/{labels[j]}" if per_element else key, t, values[:, j],
                                f"{symbol} {labels[j]}" if per_element else symbol, color(j, reference))
                          for j in range(width)]
    return paths


def _parameters(c: Content, t, values, chi_true, n: int) -> list[str]:
    if not len(t):
        return []
    names = parameter_names(n)
    groups: dict[str, list[str]] = {}
    ends = np.array([t[0], t[-1]])
    for k, (group, name) in enumerate(names):
        base = f"/parameters/{group.replace(' ', '_')}/{name}"
        j = k // 10 if group != "drives" else (k - 10 * n) % n  # the body's (joint's) colour, as in every view
        groups.setdefault(group, []).append(c.add(f"{base}/estimate", t, values[:, k], f"{name} estimate", color(j)))
        c.add(f"{base}/true", ends, np.full(2, chi_true[k]), f"{name} true", color(j, reference=True))
    family = {p: title for title, ps in FAMILIES for p in ps}
    views: dict[str, list[str]] = {}
    for group, name in names:
        kind = name.rstrip("0123456789")
        views.setdefault(family[kind], []).append(f"/parameters/{group.replace(' ', '_')}/{name}/**")
    for title, _ in FAMILIES:
        if title in views:
            c.parameter_views.append((f"estimates: {title}", views[title]))
    return [p for ps in groups.values() for p in ps]


def _task_position(c: Content, log: RunLog, plant) -> list[str]:
    js = log.signals.get(LC.JOINT_STATES)
    if plant is None or js is None or "position" not in js.fields:
        return []
    p = np.array([plant.ee_pose(q)[:3, 3] for q in js.fields["position"]])
    t = js.t_ns
    c.paths3d.append(("/paths/p", p, "p, the end effector's path (plant)", (31, 119, 180, 255)))
    X_d = log.signals.get(LC.unit_topic("trajectory", "X_d"))
    if X_d is not None and X_d.fields.get("data") is not None and X_d.fields["data"].shape[1] >= 3:
        c.paths3d.append(("/paths/p_d", np.asarray(X_d.fields["data"][:, :3], float), "p_d, the desired path",
                          (214, 39, 40, 160)))
    return [c.add(f"/derived/p/{a}", t, p[:, k], f"p {a} (plant)", color(k)) for k, a in enumerate(TASK_AXES[:3])]


DERIVED_NAMES = {"V": "V (validator)", "V_dot_closed_form": "V_dot closed form", "V_dot_numeric": "V_dot numeric (dV/dt)",
                 "e_max": "max |e|", "self_motion": "max |(I - J+ J) dq|", "energy_residual": "energy balance residual"}


def _derived(c: Content, derived: dict) -> dict[str, list[str]]:
    out = {}
    for k, (name, (t, values)) in enumerate(derived.items()):
        values = np.asarray(values, dtype=float).reshape(len(t), -1)
        label = DERIVED_NAMES.get(name, name)
        if values.shape[1] == 1:
            out[name] = [c.add(f"/derived/{name}", ns(t), values[:, 0], label, color(k))]
        else:
            out[name] = [c.add(f"/derived/{name}/{j + 1}", ns(t), values[:, j], f"{label} {j + 1}", color(j))
                         for j in range(values.shape[1])]
    return out


def _events(c: Content, log: RunLog, results) -> None:
    for r in results or ():
        line = " ".join(r.detail.splitlines())
        if r.passed is False:
            if r.t_first is not None:
                c.events.append(Event(r.t_first, "ERROR", f"{r.check} [{r.source}]: first violation: {line}"))
            if r.t_worst is not None:  # a failure is an error at its worst point too, named by what is worst there
                worst = r.values.get("worst_increase")
                what = (f"worst increase {worst:.3g} {r.unit}".rstrip() + f" (margin {r.margin:.3g} {r.unit})".rstrip()
                        if worst is not None else f"margin {r.margin:.3g} {r.unit}".rstrip())
                c.events.append(Event(r.t_worst, "ERROR", f"{r.check}: worst point: {what}"))
        elif r.passed is None:
            c.events.append(Event(0.0, "DEBUG", f"{r.check}: not judged: {line}"))
        elif r.t_worst is not None:
            c.events.append(Event(r.t_worst, "INFO", f"{r.check}: holds, closest at this instant: {line}"))
    end = log.metadata.get(LC.RUN_END, {})
    if end:
        t_end = float(end.get("t_end_ns", 0)) * 1e-9
        status = end.get("status", "?")
        reason = end.get("reason") or ""
        c.events.append(Event(t_end, "INFO" if status == "completed" else "ERROR",
                              f"run {status} at t = {t_end:.4g} s" + (f": {reason}" if reason else "")))
    c.events.sort(key=lambda e: e.t)


def _allowed_V(c: Content, derived: dict, results) -> list[str]:
    ly = next((r for r in results or () if r.check == "lyapunov_nonincreasing" and "allowed" in r.values), None)
    if ly is None or "V" not in derived:
        return []
    t = np.asarray(derived["V"][0], float)
    allowed = np.asarray(ly.values["allowed"], float)
    if len(allowed) != len(t) - 1:
        return []
    return [c.add("/derived/V_allowed", ns(t[1:]), allowed, "V allowed (V_k + tolerance)", (214, 39, 40, 140))]


DECADES = 3.0  # V spanning more decades than this (its positive values) also gets a view of log10 V


def _log_V(c: Content, derived: dict) -> list[str]:
    """log10 of the validator's V where it spans more than DECADES decades (rerun's plots have no log
    axis; on a linear one the late, small increases a Lyapunov check reports are invisible)."""
    if "V" not in derived:
        return []
    t, V = np.asarray(derived["V"][0], float), np.asarray(derived["V"][1], float).reshape(-1)
    positive = V[np.isfinite(V) & (V > 0)]
    if len(positive) < 2 or np.log10(positive.max() / positive.min()) <= DECADES:
        return []
    floor = positive.min()  # (a V of 0 drawn at the smallest positive one)
    return [c.add("/derived/log10_V", ns(t), np.log10(np.maximum(np.where(np.isfinite(V), V, floor), floor)),
                  "log10 V (validator)", color(0))]


LINK_MARGIN = 0.15  # m: the links' and the tool's size beyond their joints' origins


def robot_frame(log: RunLog, plant, samples: int = 20) -> tuple[np.ndarray, float] | None:
    """The ball that holds the robot along the run: its joints' origins (and the base, the end
    effector) at `samples` instants of the logged q, padded by LINK_MARGIN: (centre, radius) [m].
    None without the plant's model or the joint states."""
    js = log.signals.get(LC.JOINT_STATES)
    if plant is None or js is None or "position" not in js.fields or not len(js.t_ns):
        return None
    q = js.fields["position"]
    if q.shape[1] != plant.n:
        return None
    pts = np.vstack([plant.joint_origins(q[k]) for k in np.unique(np.linspace(0, len(q) - 1, samples).astype(int))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    return centre, float(np.linalg.norm(pts - centre, axis=1).max()) + LINK_MARGIN


def _V_unit(log: RunLog) -> str:
    """The unit of the run's V: its law's (Law.V_unit: J, or rad^2/s^2 for an error equation's)."""
    from mocosim.controllers.registry import LAWS

    cls = LAWS.get(log.metadata.get(LC.RUN_INFO, {}).get("law", ""))
    return getattr(cls, "V_unit", "J") if cls is not None else "J"


def content(log: RunLog, derived: dict | None = None, results=None, plant=None) -> Content:
    """The series, events and views of a run; `plant` is its true model (for p and chi)."""
    derived = derived or {}
    joints = plant.joint_names if plant is not None else []
    chi_true = plant.chi() if plant is not None else None
    c = Content()
    sig = _signals(c, log, joints, chi_true)
    der = _derived(c, derived)
    p = _task_position(c, log, plant) if LC.unit_topic("trajectory", "X_d") in log.signals else []
    allowed = _allowed_V(c, derived, results)
    _events(c, log, results)
    c.frame = robot_frame(log, plant)

    def view(title, *paths):
        flat = [x for ps in paths for x in ps]
        if flat:
            c.views.append((title, flat))

    V_unit = _V_unit(log)
    view("q vs q_d [rad]", sig.get(f"{LC.JOINT_STATES}/position", []), sig.get(f"{LC.REFERENCE}/position", []))
    view("e and e_dot [rad, rad/s]", sig.get(f"{LC.CONTROLLER_ERROR}/position", []),
         sig.get(f"{LC.CONTROLLER_ERROR}/velocity", []))
    view("torque [N m]: commanded, applied", sig.get(f"{LC.CONTROLLER_TAU}/effort", []),
         sig.get(f"{LC.JOINT_STATES}/effort", []))
    x_d = sig.get(LC.unit_topic("trajectory", "X_d"), [])
    view("p vs p_d (end effector) [m]", p, x_d[:3])
    view("e_x (task error) [m, rad]", sig.get(LC.unit_topic("controller", "e_x"), []))
    view(f"V [{V_unit}]", sig.get(LC.unit_topic("controller", "V"), []), der.get("V", []), allowed)
    view(f"log10 V [log10 {V_unit}]", _log_V(c, derived))
    view(f"V_dot [{V_unit}/s]", der.get("V_dot_closed_form", []), der.get("V_dot_numeric", []))
    view("errors (validator) [rad, rad/s]", der.get("e_max", []), der.get("self_motion", []))
    timed = [sig[k] for k in sorted(sig) if k.startswith(LC.TIMING + "/")]  # each line's fields, apart by scale
    view("timing: each sample's delay and compute time [s]",
         *[[x for x in ps if x.endswith(("/delay_s", "/compute_s"))] for ps in timed])
    flags = "timing: lost and overrun samples [0/1]"
    view(flags, *[[x for x in ps if x.endswith(("/lost", "/overrun"))] for ps in timed])
    c.y_ranges[flags] = (-0.05, 1.05)  # 0 and 1 both in view (a run of zeros alone would scale to 0.5)
    shown = {"V", "V_dot_closed_form", "V_dot_numeric", "e_max", "self_motion"}
    view("derived", *[v for k, v in der.items() if k not in shown])
    return c
