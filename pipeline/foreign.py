"""A log mocosim did not write: a ROS 2 bag in MCAP (`ros2 bag record -s mcap ...`) read through a map
into the log the validator and the viewer read, timed by its messages' header stamps.

    robot: path/to/robot.urdf              # or a built-in robot; a path is taken next to the map
    topics:
      joint_states: /joint_states          # sensor_msgs/JointState: q, dq (effort: the applied torque)
      command: /effort_controller/commands # std_msgs/Float64MultiArray in the order of `joints` (or a JointState's effort)
      reference: /reference/joint_states   # optional: sensor_msgs/JointState of q_d (and dq_d)
    joints: [joint1, joint2]               # the robot's joints by name, the order of the command's data
    q_d: [0.3, 0.5]                        # or a constant reference, where the bag has no topic of it
    claims: {template: pd_gravity, Kp: [...], Kd: [...]}
    checks: {converges: {eps: 0.01}}       # optional, as in a scenario
    plant: {friction: 0}                   # optional: the plant's parameters the claims are judged with

The samples are judged as they are: each topic held from one message to the next at the joint
states' stamps (no resampling that hides a gap). The report states the facts of the log: the
sample period, its jitter, the gaps, and the command-to-state latency.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .errors import UserError, did_you_mean
from .log import log_contract as LC
from .log.logreader import RunLog, Signal, read_log
from .scenario.load import read_yaml_mapping, validated

from .validation.rundata import GAP  # a step longer than this many median periods is a gap

JOINT_STATE, ARRAY = "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Topics(_Strict):
    """Which topics of the bag are the loop's signals."""
    joint_states: str = Field(description="sensor_msgs/JointState: q, dq (and effort, the applied torque)")
    command: str | None = Field(None, description="the commanded torque: std_msgs/Float64MultiArray in the "
                                "order of `joints`, or sensor_msgs/JointState effort")
    reference: str | None = Field(None, description="sensor_msgs/JointState of q_d (and dq_d)")


class BagMap(_Strict):
    """How a ROS 2 bag maps onto the loop the claims are about."""
    robot: str = Field(description="a built-in robot or a URDF file (next to the map)")
    topics: Topics
    joints: list[str] = Field(description="the robot's joints by name, in the order of the command's data")
    q_d: list[float] | None = Field(None, description="a constant reference where the bag has no topic of it")
    claims: dict[str, Any] = Field(description="the claims the controller makes (a template, as in a generic "
                                   "scenario's `claims:`)")
    checks: dict[str, Any] = Field({}, description="checks to tune or remove, as in a scenario")
    plant: dict[str, Any] = Field({}, description="the plant's parameters the validator reads (friction, v_eps, "
                                  "h_int)")


def load_map(path: Path):
    """The map file, checked: (BagMap, robot spec, the robot's model)."""
    from mocosim.controllers.model import RobotModel
    from mocosim.controllers.robots import BUILTIN_ROBOTS, robot_spec

    path = Path(path)
    bag_map = validated(BagMap, read_yaml_mapping(path, "map file"), path)
    name = bag_map.robot
    if name not in BUILTIN_ROBOTS:
        local = path.parent / name
        if not local.is_file():
            raise UserError(f"unknown robot {name!r}{did_you_mean(name, BUILTIN_ROBOTS)} (or the path of a .urdf file "
                            "next to the map)", file=str(path), key="robot")
        name = str(local)
    try:
        spec = robot_spec(name)
        model = RobotModel(spec)
    except Exception as exc:  # pinocchio's parser errors come in many types
        raise UserError(f"cannot build a robot model from {bag_map.robot!r}: {str(exc)[:160]}", file=str(path),
                        key="robot") from None
    names = list(model.joint_names)
    for k, j in enumerate(bag_map.joints):
        if j not in names:
            raise UserError(f"the robot has no joint {j!r}{did_you_mean(j, names)}", file=str(path),
                            key=f"joints[{k}]")
    missing = [j for j in names if j not in bag_map.joints]
    if missing or len(set(bag_map.joints)) != len(bag_map.joints):
        raise UserError(f"expected each of the robot's joints once ({', '.join(names)}), missing "
                        f"{', '.join(missing) or 'none'}", file=str(path), key="joints")
    if bag_map.q_d is not None and len(bag_map.q_d) != len(names):
        raise UserError(f"expected {len(names)} values, one per joint", file=str(path), key="q_d")
    return bag_map, spec, model


def _topic(bag: RunLog, topic: str, types: tuple[str, ...], file: str, key: str) -> Signal:
    if topic not in bag.schemas:
        raise UserError(f"the bag has no topic {topic!r}{did_you_mean(topic, list(bag.schemas))}", file=file, key=key)
    if bag.schemas[topic] not in types:
        raise UserError(f"{topic} is {bag.schemas[topic] or 'of no known type'}; expected {' or '.join(types)}",
                        file=file, key=key)
    if topic not in bag.signals or not len(bag.signals[topic].t_ns):
        raise UserError(f"{topic} has no message this reader can decode", file=file, key=key)
    return bag.signals[topic]


def _times(sig: Signal) -> np.ndarray:
    """A topic's sample times [ns]: its header stamps (a JointState), else its log times."""
    if sig.stamp_ns is not None and np.any(sig.stamp_ns):
        return sig.stamp_ns
    return sig.t_ns


def _ordered(sig: Signal, names: list[str], file: str, key: str) -> np.ndarray:
    """The permutation that puts a JointState's columns in the robot's joint order."""
    if not sig.labels:
        return np.arange(len(names))
    idx = []
    for j in names:
        if j not in sig.labels:
            raise UserError(f"{sig.topic} names no joint {j!r} (its joints: {', '.join(sig.labels)[:200]})",
                            file=file, key=key)
        idx.append(sig.labels.index(j))
    return np.array(idx)


def facts(t_ns: np.ndarray, command=None, effort=None) -> dict[str, float]:
    """The facts of a bag's timing: the median sample period [s], its jitter (the standard deviation
    of the steps that are no gap, and their largest distance from the median), the gaps (steps longer than
    GAP periods: how many, the longest), and the command-to-state latency (the lag of the best
    correlation of the command's and the applied torque's increments, NaN where not measurable)."""
    dt = np.diff(t_ns) * 1e-9
    period = float(np.median(dt))
    gaps = dt > GAP * period
    steady = dt[~gaps]  # the jitter of the samples that came (a gap is counted as one)
    out = {"sample_period_s": period, "jitter_std_s": float(np.std(steady)),
           "jitter_max_s": float(np.abs(steady - period).max()), "gaps": int(gaps.sum()),
           "longest_gap_s": float(dt[gaps].max()) if gaps.any() else 0.0, "command_latency_s": float("nan")}
    if command is not None and effort is not None and len(command) > 8:
        a, b = np.diff(command, axis=0), np.diff(effort, axis=0)
        j = int(np.argmax(a.std(axis=0)))
        a, b = a[:, j] - a[:, j].mean(), b[:, j] - b[:, j].mean()
        best, lag = -np.inf, 0
        for L in range(0, min(200, len(a) // 4)):
            x, y = a[:len(a) - L], b[L:]
            den = float(np.linalg.norm(x) * np.linalg.norm(y))
            c = float(x @ y) / den if den > 0 else -np.inf
            if c > best:
                best, lag = c, L
        if best > 0.5:
            out["command_latency_s"] = lag * period
    return out


def _joint_states(bag: RunLog, bag_map, names: list[str], mf: str, bag_file: str) -> tuple[np.ndarray, int, dict]:
    """The joint states by their stamps from the first (repeated stamps dropped; UserError where
    they go backwards or are fewer than three), in the robot's joint order: (t [ns from t0], t0,
    the fields)."""
    n = len(names)
    js = _topic(bag, bag_map.topics.joint_states, (JOINT_STATE,), mf, "topics.joint_states")
    if "position" not in js.fields or "velocity" not in js.fields:
        raise UserError(f"{js.topic} has no position and velocity in its messages", file=mf, key="topics.joint_states")
    order = _ordered(js, names, mf, "topics.joint_states")
    t = _times(js)
    keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated or backward stamp: not a new sample
    if not np.all(np.diff(t) >= 0):
        raise UserError(f"{js.topic}'s stamps go backwards (message {int(np.argmax(np.diff(t) < 0)) + 1}): not a "
                        "recording of one run", file=bag_file)
    t = t[keep]
    if len(t) < 3:
        raise UserError(f"{js.topic} has fewer than three samples", file=bag_file)
    t0 = int(t[0])
    held = {k: js.fields[k] for k in ("position", "velocity", "effort") if k in js.fields
            and (k != "effort" or js.fields[k].shape[1])}  # (an empty effort: a broadcaster without one)
    if any(v.shape[1] != (len(js.labels) or n) for v in held.values()):  # unnamed: the robot's joints, in order
        raise UserError(f"{js.topic} does not hold {n} joints", file=bag_file)
    return (t - t0).astype(np.int64), t0, {k: v[keep][:, order] for k, v in held.items()}


def _command(bag: RunLog, bag_map, names: list[str], t0: int, mf: str) -> Signal:
    """The commanded torque (a JointState's effort or a Float64MultiArray), one per joint in the robot's order."""
    n = len(names)
    c = _topic(bag, bag_map.topics.command, (ARRAY, JOINT_STATE), mf, "topics.command")
    if c.schema == JOINT_STATE:
        data = c.fields.get("effort")
        if data is None:
            raise UserError(f"{c.topic} has no effort", file=mf, key="topics.command")
        data = data[:, _ordered(c, names, mf, "topics.command")]
    else:
        data = c.fields["data"]
        if data.shape[1] != n:
            raise UserError(f"{c.topic} holds {data.shape[1]} values, not one per joint ({n})", file=mf,
                            key="topics.command")
    ct = (_times(c) - t0).astype(np.int64)
    return Signal(LC.CONTROLLER_TAU, JOINT_STATE, ct, {"effort": data}, names)


def _reference(bag: RunLog, bag_map, names: list[str], t0: int, mf: str) -> Signal:
    """The reference's position (and velocity) in the robot's joint order."""
    r = _topic(bag, bag_map.topics.reference, (JOINT_STATE,), mf, "topics.reference")
    ro = _ordered(r, names, mf, "topics.reference")
    rf = {k: r.fields[k][:, ro] for k in ("position", "velocity") if k in r.fields}
    if "position" not in rf:
        raise UserError(f"{r.topic} has no position", file=mf, key="topics.reference")
    return Signal(LC.REFERENCE, JOINT_STATE, (_times(r) - t0).astype(np.int64), rf, names)


def _records(bag_path: Path, map_path: Path, bag_map, spec: dict, declared: dict, rel: np.ndarray,
             fact: dict) -> tuple[dict, dict]:
    """The metadata and attachments of a mocosim log for the bag: its run, timing facts, the
    robot's model, the declared claims, the parameters and the checks."""
    claims = {"controller": "controller", "plant": "plant", "declared": declared, "sources": {},
              "constants": {"q_d": bag_map.q_d} if bag_map.q_d is not None and not bag_map.topics.reference else {},
              "torque": bag_map.topics.command or "", "outputs": []}
    params = {"plant": {k: v for k, v in bag_map.plant.items()}, "controller": declared.get("gains", {})}
    period = int(np.median(np.diff(rel)))
    meta = {LC.RUN_INFO: {"format": LC.FORMAT, "scenario_name": bag_path.stem, "law": declared.get("law", ""),
                          "robot": bag_map.robot, "seed": "", "period_ns": str(period),
                          "duration_ns": str(int(rel[-1])), "form": "bag", "scenario_file": str(map_path.resolve()),
                          "resumed_from_ns": "", "overrides": "{}"},
            LC.RUN_END: {"status": "completed", "steps": str(len(rel) - 1), "t_end_ns": str(int(rel[-1])),
                         "wall_s": "nan", "reason": ""},
            "bag": {k: repr(v) for k, v in fact.items()}}
    from . import safe_yaml

    spec_doc = dict(spec, perturbation={})
    attachments = {LC.model_attachment("plant"): json.dumps(spec_doc).encode(), LC.CLAIMS: json.dumps(claims).encode(),
                   LC.PARAMETERS: json.dumps(params).encode(), LC.URDF: spec["urdf"].encode(),
                   LC.SCENARIO: safe_yaml.dump({"name": bag_path.stem, "checks": dict(bag_map.checks)}).encode()}
    return meta, attachments


def foreign_log(bag_path: Path, map_path: Path) -> RunLog:
    """The bag at `bag_path` as the log the validator reads: /joint_states, /controller/tau and
    /reference in the robot's joint order, timed by the joint states' stamps from the first, the
    robot's model, the declared claims and the facts of the bag's timing (metadata `bag`)."""
    from .validation.adapters import check_settings
    from .validation.rundata import acting
    from .validation.templates import resolve

    map_path, bag_path = Path(map_path), Path(bag_path)
    bag_map, spec, model = load_map(map_path)
    mf = str(map_path)
    bag = read_log(bag_path)
    names = list(model.joint_names)
    rel, t0, fields = _joint_states(bag, bag_map, names, mf, str(bag_path))
    signals = {LC.JOINT_STATES: Signal(LC.JOINT_STATES, JOINT_STATE, rel, fields, names)}
    command = None
    if bag_map.topics.command:
        cmd = signals[LC.CONTROLLER_TAU] = _command(bag, bag_map, names, t0, mf)
        command = cmd.fields["effort"][acting(cmd.t_ns, rel)]
    if bag_map.topics.reference:
        signals[LC.REFERENCE] = _reference(bag, bag_map, names, t0, mf)
    elif bag_map.q_d is None:
        raise UserError("expected topics.reference or a constant q_d", file=mf, key="topics.reference")
    declared = resolve(bag_map.claims, len(names), mf, "claims")
    for name, value in bag_map.checks.items():
        check_settings(name, value, mf, f"checks.{name}")
    meta, attachments = _records(bag_path, map_path, bag_map, spec, declared, rel,
                                 facts(rel, command, fields.get("effort")))
    counts = {topic: len(sig.t_ns) for topic, sig in signals.items()}
    schemas = {topic: sig.schema for topic, sig in signals.items()}
    return RunLog(bag_path, meta, attachments, counts, schemas, signals, {}, False, True)
