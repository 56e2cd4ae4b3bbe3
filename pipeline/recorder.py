"""The MCAP recorder: an observer of the master that writes one self-contained log per run.

Channels (ROS 2 `ros2msg` schemas, `cdr` encoding, log_time = simulation time in ns):
  /joint_states          sensor_msgs/msg/JointState   plant q, dq, tau_applied
  /reference             sensor_msgs/msg/JointState   trajectory q_d, dq_d
  /controller/tau        sensor_msgs/msg/JointState   commanded torque (effort)
  /controller/error      sensor_msgs/msg/JointState   e (position), de (velocity)
  /<unit>/<output>       std_msgs/msg/Float64MultiArray every other recorded output
  /robot_description     std_msgs/msg/String          the URDF (once, at t0)
  /tf_static, /tf        tf2_msgs/msg/TFMessage       fixed joints once; moving ones at most at tf_rate
Metadata and attachments carry the resolved scenario, the robot specs (plant and controller
belief), versions, FMU hashes, the seed, and the run's end status, so a log alone is enough
to validate, view or re-run. Small chunks and finish() on every exit path keep a killed run
readable up to its last complete chunk.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import ros2
from .mcap_writer import McapWriter
from .master import Master, Observer, RunResult
from .urdf_tf import MovingFrames, TfTree, quaternion_xyzw

CHUNK_SIZE = 32 * 1024


@dataclass
class ChannelSpec:
    """A topic assembled from unit outputs: JointState (up to three vector fields) or array."""
    topic: str
    kind: str                       # joint_state | array
    fields: list[tuple[str, str] | None]  # (unit, vector output name) per slot
    labels: list[str] | None = None
    # filled at start
    parts: list = field(default_factory=list)
    template: object = None
    channel_id: int = -1


def _elements(names: list[str], var: str) -> list[int]:
    return [k for k, n in enumerate(names) if n == var or n.startswith(var + "[")]


class McapRecorder(Observer):
    def __init__(self, path: Path, *, channels: list[ChannelSpec], joint_names: list[str] | None,
                 urdf: str | None, tf_source: tuple[str, str] | None, tf_every: int = 1,
                 metadata: dict[str, dict[str, str]] | None = None,
                 attachments: list[tuple[str, str, bytes]] = ()):
        self.path = Path(path)
        self.channels = channels
        self.joint_names = joint_names
        self.urdf = urdf
        self.tf_source = tf_source
        self.tf_every = max(1, int(tf_every))
        self.metadata = metadata or {}
        self.attachments = list(attachments)
        self.writer = None
        self._f = None
        self.messages = 0

    # ---- observer ------------------------------------------------------------------
    def on_start(self, master: Master):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        w = McapWriter(self._f, chunk_size=CHUNK_SIZE, profile="ros2", library="mocosim")
        self.writer = w
        schema = {name: w.register_schema(name, "ros2msg", text.encode()) for name, text in ros2.SCHEMAS.items()}
        t0 = master.system.start_ns
        now = time.time_ns()
        for name, media, data in self.attachments:
            w.add_attachment(create_time=now, log_time=t0, name=name, media_type=media, data=data)
        for name, data in self.metadata.items():
            w.add_metadata(name, data)
        # segment lookup: (unit, output name) -> (segment index, position)
        where = {}
        self._seg_names = []
        for k, (i, names, _) in enumerate(master.segments):
            self._seg_names.append((master.units[i].name, names))
            for j, nme in enumerate(names):
                where.setdefault(master.units[i].name, {})[nme] = (k, j)
        self._seg_of_names = {id(names): k for k, (_, names) in enumerate(self._seg_names)}
        self._latest = [None] * len(master.segments)
        self._stamp = [-1] * len(master.segments)
        covered = set()
        for ch in self.channels:
            ch.parts = []
            for fld in ch.fields:
                if fld is None:
                    ch.parts.append(None)
                    continue
                unit, var = fld
                seg_names = [(k, j, nme) for nme, (k, j) in where.get(unit, {}).items()
                             if nme == var or nme.startswith(var + "[")]
                if not seg_names:
                    ch.parts.append(None)
                    continue
                k = seg_names[0][0]
                idx = np.array([j for kk, j, _ in seg_names if kk == k])
                ch.parts.append((k, idx))
                covered.update((unit, nme) for _, _, nme in seg_names)
        self.channels = [ch for ch in self.channels if any(p is not None for p in ch.parts)]
        # every other evaluated output vector gets an array channel
        extra = {}
        for unit, outs in where.items():
            for nme in outs:
                if (unit, nme) not in covered:
                    extra.setdefault((unit, nme.split("[")[0]), []).append(nme)
        for (unit, var), elems in extra.items():
            k = where[unit][elems[0]][0]
            idx = np.array([where[unit][e][1] for e in elems if where[unit][e][0] == k])
            labels = [e[len(var):].strip("[]") or var for e in elems]
            ch = ChannelSpec(f"/{unit}/{var}", "array", [(unit, var)], labels)
            ch.parts = [(k, idx)]
            self.channels.append(ch)
        for ch in self.channels:
            if ch.kind == "joint_state":
                n = len(self.joint_names or [])
                names = self.joint_names or [f"j{i + 1}" for i in range(max(len(p[1]) for p in ch.parts if p))]
                ch.template = ros2.joint_state_template(names, tuple(p is not None for p in ch.parts))
                ch.channel_id = w.register_channel(ch.topic, "cdr", schema["sensor_msgs/msg/JointState"])
            else:
                n = len(ch.parts[0][1])
                labels = ch.labels if ch.labels and n > 1 else None
                ch.template = ros2.float64_array_template(labels, n)
                ch.channel_id = w.register_channel(ch.topic, "cdr", schema["std_msgs/msg/Float64MultiArray"])
        self._tf = None
        if self.urdf:
            rd = w.register_channel("/robot_description", "cdr", schema["std_msgs/msg/String"])
            w.add_message(rd, log_time=t0, publish_time=t0, data=ros2.string_message(self.urdf), sequence=0)
            if self.joint_names and self.tf_source:
                self._tf = TfTree(self.urdf, self.joint_names)
                st = w.register_channel("/tf_static", "cdr", schema["tf2_msgs/msg/TFMessage"])
                w.add_message(st, log_time=t0, publish_time=t0, sequence=0,
                              data=ros2.tf_message(t0, [(p, c, T[:3, 3], quaternion_xyzw(T[:3, :3]))
                                                        for p, c, T in self._tf.static_transforms()]))
                self._tf_channel = w.register_channel("/tf", "cdr", schema["tf2_msgs/msg/TFMessage"])
                self._moving = MovingFrames(self._tf)
                self._tf_template = ros2.TfTemplate(self._moving.frames)
                unit, var = self.tf_source
                k, j = where[unit][f"{var}[1]"] if f"{var}[1]" in where.get(unit, {}) else (None, None)
                self._tf_part = (k, np.array([where[unit][f"{var}[{i + 1}]"][1]
                                              for i in range(len(self.joint_names))])) if k is not None else None
        self._t0 = t0
        self._plans = None
        self._single_rate = len(set(master.periods)) == 1  # every segment is read at every instant
        self._instant = 0
        self._period = master.system.period_ns

    def on_outputs(self, t_ns, unit, names, values):
        # `values` is the master's buffer for this segment: it holds this instant's values until
        # the segment is read again at a later instant, after on_instant has written them
        k = self._seg_of_names[id(names)]
        self._latest[k] = values
        self._stamp[k] = t_ns

    def _plan(self):
        """Per channel, once: (channel id, template, its segments, [(segment, index) per slot])."""
        w = self.writer
        self._plans = [(ch.channel_id,
                        ros2.record_template(w.message_prefix(ch.channel_id, len(ch.template.buf)), ch.template),
                        sorted({p[0] for p in ch.parts if p is not None}), [p for p in ch.parts])
                       for ch in self.channels]

    def on_instant(self, t_ns: int):
        w = self.writer
        stamp, latest = self._stamp, self._latest
        if self._plans is None:
            self._plan()
        single_rate = self._single_rate
        for cid, template, segs, parts in self._plans:
            if not single_rate:
                for k in segs:
                    if stamp[k] == t_ns:
                        break
                else:
                    continue
            arrays = [latest[p[0]][p[1]] if p is not None and latest[p[0]] is not None else () for p in parts]
            w.add_record(cid, t_ns, template.encode(t_ns, *arrays))
            self.messages += 1
        if self._tf is not None and self._tf_part is not None:
            k, idx = self._tf_part
            if self._stamp[k] == t_ns and ((t_ns - self._t0) // self._period) % self.tf_every == 0:
                p, quat = self._moving(self._latest[k][idx])
                w.add_message(self._tf_channel, t_ns, self._tf_template.encode(t_ns, p, quat))

    def on_end(self, result: RunResult):
        if self.writer is None:
            return
        try:
            self.writer.add_metadata("run", {
                "status": result.status, "reason": result.reason, "t_end_ns": str(result.t_end_ns),
                "steps": str(result.steps), "unit": result.unit or "", "variable": result.variable or "",
                "wall_s": f"{result.wall_s:.6f}"})
            self.writer.finish()
        finally:
            self._f.close()
            self.writer = None
