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
to validate, view or re-run. Chunks of about 0.15 s and finish() on every exit path keep a
killed run readable up to its last complete chunk.

At one rate (the usual case) instants are buffered and a chunk's worth of them encoded at once
(`_Rows`); with several rates, a message is written per channel read at the instant.
"""
from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import ros2
from . import log_contract as LC
from .mcap_writer import McapWriter
from .write_thread import WriteThread
from ..outputs import open_log
from ..cosim.master import InstantSinks, Observer, OutputLayout, RunResult
from .urdf_tf import MovingFrames, TfTree, quaternion_xyzw

CHUNK_SIZE = 256 * 1024  # bytes before compression: about 0.15 s of a 7-joint robot at 1 kHz


_TIMING = struct.Struct("<4d")  # a /timing message's data: LC.TIMING_FIELDS

class _Rows:
    """Instants of fixed-layout records encoded together (a chunk's worth at a time): each
    instant's outputs are copied into a row; `flush` hands the buffered rows to `submit` (the
    writer thread), which writes every channel's Message records of those instants in time order,
    with /tf interleaved where due, as one block (`_encode`)."""

    def __init__(self, writer, plans, tf, t0: int, period: int, tf_every: int, outputs: np.ndarray, submit):
        self.w, self.tf, self.t0, self.period, self.tf_every = writer, tf, t0, period, tf_every
        self.submit = submit  # McapRecorder._submit: on the writer thread, in order
        self.outputs = outputs
        width = len(outputs)
        self._row_layout(plans)
        base = self.L
        self.cap = max(8, CHUNK_SIZE // max(base, 1))
        if tf is not None:
            fr = self._tf_layout(writer, tf)
        self.rows = np.empty((self.cap, width))
        self._spare: list[np.ndarray] = []  # buffers written already, to be filled again
        self.first = 0  # the time of the first buffered instant; the others follow every period
        self.n = 0
        # the records of `cap` instants, written in place (names and layout stay from the template)
        self.raw = np.empty((self.cap, base), dtype=np.uint8)
        self.raw[:] = self.template
        rec = self.raw.view(self.dtype).reshape(self.cap)
        self.time_views = [rec[f"t{c}"] for _, c, _, _, _ in self.fields]
        self.stamp_views = [rec[f"s{c}"] for _, c, stamped, _, _ in self.fields if stamped]
        self.data_views = [(rec[name], g) for _, _, _, slots, _ in self.fields for name, g in slots]
        if tf is not None:
            self.tf_raw = np.empty((self.cap, len(self.tf_template)), dtype=np.uint8)
            self.tf_raw[:] = self.tf_template
            trec = self.tf_raw.view(self.tf_dtype).reshape(self.cap)
            self.tf_views = (trec["t"], [trec[f"s{k}"] for k in fr], [trec[f"v{k}"] for k in fr])

    def _row_layout(self, plans) -> None:
        """One instant's records as a structured dtype over their bytes: per channel its times, its
        header stamp (int32 sec, uint32 nanosec, as one uint64) and its data slots; `fields` says
        where each slot's values come from in the outputs (a slice where contiguous)."""
        names, formats, offsets, parts, self.fields = [], [], [], [], []
        base = 0
        for c, (cid, rt, _, slots) in enumerate(plans):
            names.append(f"t{c}")  # log and publish times
            formats.append(("<u8", (2,)))
            offsets.append(base + rt.times_at)
            if rt.stamp_at is not None:
                names.append(f"s{c}")
                formats.append("<u8")
                offsets.append(base + rt.stamp_at)
            data = []
            for j, ((at, n), g, dt) in enumerate(zip(rt.slots, slots, rt.dtypes)):
                if n and g is not None:
                    names.append(f"d{c}_{j}")
                    formats.append((dt, (n,)))
                    offsets.append(base + at)
                    contiguous = len(g) and np.array_equal(g, np.arange(g[0], g[0] + len(g)))
                    data.append((f"d{c}_{j}", slice(int(g[0]), int(g[0]) + len(g)) if contiguous else g))
            self.fields.append((cid, c, rt.stamp_at is not None, data, base))
            parts.append(rt.buf)
            base += len(rt.buf)
        self.L = base  # bytes of one instant's records
        self.template = np.frombuffer(b"".join(parts), dtype=np.uint8)
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": base})

    def _tf_layout(self, writer, tf) -> range:
        """A /tf record's layout: its times, and per frame a stamp and 7 doubles (the frames' range)."""
        cid, tmpl, _, _, _ = tf
        rec = writer.record(cid, 0, bytes(tmpl.buf))
        self.tf_template = np.frombuffer(rec, dtype=np.uint8)
        k0 = len(rec) - len(tmpl.buf)
        fr = range(len(tmpl.stamps))
        self.tf_dtype = np.dtype({"names": ["t"] + [f"s{k}" for k in fr] + [f"v{k}" for k in fr],
                                  "formats": [("<u8", (2,))] + ["<u8"] * len(fr) + [("<f8", (7,))] * len(fr),
                                  "offsets": [15] + [k0 + a for a in tmpl.stamps] + [k0 + a for a in tmpl.values],
                                  "itemsize": len(rec)})
        return fr

    def add(self, t_ns: int):
        """Buffer this instant's outputs (the master's array)."""
        n = self.n
        if not n:
            self.first = t_ns
        self.rows[n] = self.outputs
        self.n = n + 1
        if n + 1 == self.cap:
            self.flush()

    def add_many(self, t_first: int, rows: np.ndarray):
        """Buffer consecutive instants from t_first, one period apart (the master's compiled
        loop hands them over a chunk at a time): as many `add`s."""
        m, j = len(rows), 0
        while j < m:
            if not self.n:
                self.first = t_first + j * self.period
            take = min(self.cap - self.n, m - j)
            self.rows[self.n:self.n + take] = rows[j:j + take]
            self.n += take
            j += take
            if self.n == self.cap:
                self.flush()

    def flush(self):
        """Hand the buffered instants over to be written; fill a new buffer from here on."""
        m, self.n = self.n, 0
        if not m:
            return
        # the writer thread reads the full buffer; a spare one (written already) is filled meanwhile
        full, self.rows = self.rows, (self._spare.pop() if self._spare else np.empty_like(self.rows))
        self.submit(self._encode, full, m, self.first)

    def _encode(self, full: np.ndarray, m: int, first: int) -> None:
        """Write the records of the first m instants of `full` from t = first [ns], one period apart;
        then the buffer is a spare."""
        rows = full[:m]
        ts = first + self.period * np.arange(m, dtype=np.int64)
        times = ts.astype(np.uint64)[:, None]
        stamp = (ts // 1_000_000_000).astype(np.uint32).astype(np.uint64) \
            | ((ts % 1_000_000_000).astype(np.uint64) << np.uint64(32))
        for v in self.time_views:
            v[:m] = times
        for v in self.stamp_views:
            v[:m] = stamp
        for v, g in self.data_views:
            v[:m] = rows[:, g]
        raw = self.raw[:m]
        r = np.arange(m)
        due = np.zeros(0, dtype=np.int64)
        if self.tf is not None:
            due = np.flatnonzero(((ts - self.t0) // self.period) % self.tf_every == 0)
        if not len(due):
            data, shift, tf_index = raw.tobytes(), 0, []
        else:  # a /tf record after the records of each instant where it is due
            cid, _, moving, g, _ = self.tf
            P, QUAT = moving.many(rows[due][:, g])
            d, TL = len(due), self.tf_raw.shape[1]
            t_view, s_views, v_views = self.tf_views
            t_view[:d] = times[due]
            values = np.concatenate([P, QUAT], axis=2)  # (d, frames, 7): x y z, qx qy qz qw
            for k, (sv, vv) in enumerate(zip(s_views, v_views)):
                sv[:d] = stamp[due]
                vv[:d] = values[:, k]
            pieces, prev = [], 0
            for j, k in enumerate(due):
                pieces.append(raw[prev:k + 1])
                pieces.append(self.tf_raw[j])
                prev = k + 1
            pieces.append(raw[prev:])
            data = b"".join(pieces)
            shift = TL * np.searchsorted(due, r, side="left")
            tf_index = [(cid, ts[due].astype(np.uint64),
                         ((due + 1) * self.L + TL * np.arange(d)).astype(np.uint64))]
        ts_u = ts.astype(np.uint64)
        at = (r * self.L + shift).astype(np.uint64)  # where each instant's records start
        index = [(cid, ts_u, at + np.uint64(base)) for cid, _, _, _, base in self.fields]
        self.w.add_block(data, index + tf_index)
        self._spare.append(full)



@dataclass
class ChannelSpec:
    """A topic assembled from unit outputs: JointState (up to three vector fields) or array."""
    topic: str
    kind: str                       # joint_state | array
    fields: list[tuple[str, str] | None]  # (unit, vector output name) per slot
    labels: list[str] | None = None
    fmi_type: str = "Float64"       # array channels: the outputs' FMI type (the array message follows it)
    # filled at start
    parts: list = field(default_factory=list)
    template: object = None
    channel_id: int = -1


class McapRecorder(Observer):
    """The observer that writes a run's MCAP log: channels of what the master evaluated, the robot's
    /tf, metadata and attachments; finished on every exit path."""
    _rows = None  # one rate: the instants' rows, set by on_start

    def __init__(self, path: Path, *, channels: list[ChannelSpec], joint_names: list[str] | None,
                 urdf: str | None, tf_source: tuple[str, str] | None, tf_every: int = 1,
                 metadata: dict[str, dict[str, str]] | None = None,
                 attachments: list[tuple[str, str, bytes]] = (), compression: str = "zstd",
                 write_thread: bool = True):
        self.path = Path(path)
        self.channels = channels
        self.joint_names = joint_names
        self.urdf = urdf
        self.tf_source = tf_source
        self.tf_every = max(1, int(tf_every))
        self.metadata = metadata or {}
        self.attachments = list(attachments)
        self.compression = "" if compression == "none" else compression
        self.writer = None
        self.write_thread = write_thread  # the writes after the start on a thread of their own (write_thread.py)
        self._writes: WriteThread | None = None
        self._f = None
        self.write_error = ""  # why the file could not be written to its end, if it could not

    # ---- observer ------------------------------------------------------------------
    def on_start(self, layout: OutputLayout):
        """Open the log, write what is known before the first instant (attachments, metadata, the
        robot's description and static frames) and plan where each instant's values go."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open_log(self.path)  # never through a symlink at its name
        w = McapWriter(self._f, chunk_size=CHUNK_SIZE, profile="ros2", library="mocosim",
                       compression=self.compression)
        self.writer = w
        schema = {name: w.register_schema(name, "ros2msg", text.encode()) for name, text in ros2.SCHEMAS.items()}
        self._log_schema, self._rosout = schema["rcl_interfaces/msg/Log"], None
        self._array_schema, self._timing = schema["std_msgs/msg/Float64MultiArray"], {}
        t0 = layout.start_ns
        now = time.time_ns()
        for name, media, data in self.attachments:
            w.add_attachment(create_time=now, log_time=t0, name=name, media_type=media, data=data)
        for name, data in self.metadata.items():
            w.add_metadata(name, data)
        where = layout.where()  # unit -> output name -> (segment index, position)
        covered = self._place_channels(where)
        self.channels += self._extra_channels(where, covered, layout)
        self._register_channels(schema)
        # String and Binary outputs: a message each time the master reads them
        self._texts = []
        for unit, var, vtype in layout.texts:
            name = "std_msgs/msg/String" if vtype == "String" else "std_msgs/msg/ByteMultiArray"
            self._texts.append((w.register_channel(LC.unit_topic(unit, var), "cdr", schema[name]), vtype))
        self._tf, self._tf_part = None, None
        if self.urdf:
            self._robot_description(schema, t0, where)
        self._t0 = t0
        self._period = layout.period_ns
        self._outputs = layout.values
        self._stamps = layout.stamps
        if self.write_thread:
            self._writes = WriteThread()
        self._plan_records(layout)

    def _place_channels(self, where) -> set:
        """Each declared channel's fields found among the evaluated outputs (a channel with none
        is dropped); the (unit, output) pairs they cover."""
        covered = set()
        for ch in self.channels:
            ch.parts = []
            for fld in ch.fields:
                unit, var = fld if fld is not None else (None, None)
                seg_names = [(k, j, nme) for nme, (k, j) in where.get(unit, {}).items()
                             if nme == var or nme.startswith(var + "[")] if fld is not None else []
                if not seg_names:
                    ch.parts.append(None)
                    continue
                k = seg_names[0][0]
                ch.parts.append((k, np.array([j for kk, j, _ in seg_names if kk == k])))
                covered.update((unit, nme) for _, _, nme in seg_names)
        self.channels = [ch for ch in self.channels if any(p is not None for p in ch.parts)]
        return covered

    @staticmethod
    def _extra_channels(where, covered: set, layout: OutputLayout) -> list[ChannelSpec]:
        """An array channel for every other evaluated output vector."""
        extra: dict = {}
        for unit, outs in where.items():
            for nme in outs:
                if (unit, nme) not in covered:
                    extra.setdefault((unit, nme.split("[")[0]), []).append(nme)
        out = []
        for (unit, var), elems in extra.items():
            k = where[unit][elems[0]][0]
            idx = np.array([where[unit][e][1] for e in elems if where[unit][e][0] == k])
            labels = [e[len(var):].strip("[]") or var for e in elems]
            ch = ChannelSpec(LC.unit_topic(unit, var), "array", [(unit, var)], labels)
            ch.parts = [(k, idx)]
            ch.fmi_type = layout.segments[k].types[idx[0]]  # (a plan's segments type every output)
            out.append(ch)
        return out

    def _register_channels(self, schema) -> None:
        """Each channel's message template and MCAP channel: JointState or a typed MultiArray."""
        w = self.writer
        for ch in self.channels:
            if ch.kind == "joint_state":
                names = self.joint_names or [f"j{i + 1}" for i in range(max(len(p[1]) for p in ch.parts if p))]
                ch.template = ros2.joint_state_template(names, tuple(p is not None for p in ch.parts))
                ch.channel_id = w.register_channel(ch.topic, "cdr", schema["sensor_msgs/msg/JointState"])
            else:
                n = len(ch.parts[0][1])
                labels = ch.labels if ch.labels and n > 1 else None
                array = ros2.ARRAY_OF[ch.fmi_type]
                ch.template = ros2.array_template(labels, n, array)
                ch.channel_id = w.register_channel(ch.topic, "cdr", schema[f"std_msgs/msg/{array}MultiArray"])

    def _robot_description(self, schema, t0: int, where) -> None:
        """/robot_description, and with joint names and a source of q: /tf_static now and the
        moving frames' /tf plan."""
        w = self.writer
        rd = w.register_channel(LC.ROBOT_DESCRIPTION, "cdr", schema["std_msgs/msg/String"])
        w.add_message(rd, log_time=t0, publish_time=t0, data=ros2.string_message(self.urdf), sequence=0)
        if not (self.joint_names and self.tf_source):
            return
        self._tf = TfTree(self.urdf, self.joint_names)
        st = w.register_channel(LC.TF_STATIC, "cdr", schema["tf2_msgs/msg/TFMessage"])
        w.add_message(st, log_time=t0, publish_time=t0, sequence=0,
                      data=ros2.tf_message(t0, [(p, c, T[:3, 3], quaternion_xyzw(T[:3, :3]))
                                                for p, c, T in self._tf.static_transforms()]))
        self._tf_channel = w.register_channel(LC.TF, "cdr", schema["tf2_msgs/msg/TFMessage"])
        self._moving = MovingFrames(self._tf)
        self._tf_template = ros2.TfTemplate(self._moving.frames)
        unit, var = self.tf_source
        mine = where.get(unit, {})
        if f"{var}[1]" in mine:
            k = mine[f"{var}[1]"][0]
            self._tf_part = (k, np.array([mine[f"{var}[{i + 1}]"][1] for i in range(len(self.joint_names))]))

    def _plan_records(self, layout: OutputLayout) -> None:
        """Per channel (its id, record template, segments, global index per slot) and the /tf plan;
        with one rate the instants are buffered and encoded together (_Rows)."""
        w = self.writer
        starts = [a for a, _ in layout.slices]
        self._plans = []
        for ch in self.channels:
            rt = ros2.record_template(w.message_prefix(ch.channel_id, len(ch.template.buf)), ch.template)
            slots = [None if p is None else starts[p[0]] + p[1] for p in ch.parts]
            self._plans.append((ch.channel_id, rt, sorted({p[0] for p in ch.parts if p is not None}), slots))
        tf = None
        if self._tf is not None and self._tf_part is not None:
            k, idx = self._tf_part
            tf = (self._tf_channel, self._tf_template, self._moving, starts[k] + idx, k)
        self._tf_plan = tf
        self._rows = None
        if len(set(layout.periods)) == 1 and (self._plans or tf is not None):  # (nothing to record: no rows)
            self._rows = _Rows(w, self._plans, tf, t0=layout.start_ns, period=self._period, tf_every=self.tf_every,
                               outputs=self._outputs, submit=self._submit)

    def instant_sinks(self) -> InstantSinks:
        """One rate: the instants buffered and encoded together (_Rows: one at a time from the
        Python loop, or chunks of rows from the compiled one); several rates: on_instant, a message
        per channel whose segments were read at the instant."""
        if self._rows is not None:
            return InstantSinks(self._rows.add, self._rows.add_many)
        return InstantSinks(self.on_instant, None)

    def _submit(self, fn, *args) -> None:
        """A write after the start: on the writer thread, after those asked for before (or now)."""
        if self._writes is not None:
            self._writes.submit(fn, *args)
        else:
            fn(*args)

    def _call(self, fn, *args):
        """A write whose result is needed now (a channel's id): once the writes before are done."""
        return self._writes.call(fn, *args) if self._writes is not None else fn(*args)

    def on_instant(self, t_ns: int):
        # several rates: a message per channel whose segments were read at this instant (encoded
        # now, from the outputs as they are at this instant)
        w, out, stamp = self.writer, self._outputs, self._stamps
        for cid, template, segs, slots in self._plans:
            if not any(stamp[k] == t_ns for k in segs):
                continue
            self._submit(w.add_record, cid, t_ns, template.encode(t_ns, *[() if g is None else out[g] for g in slots]))
        if self._tf_plan is not None:
            cid, tmpl, moving, g, k = self._tf_plan
            if stamp[k] == t_ns and ((t_ns - self._t0) // self._period) % self.tf_every == 0:
                p, quat = moving(out[g])
                self._submit(w.add_message, cid, t_ns, tmpl.encode(t_ns, p, quat))

    def on_texts(self, t_ns: int, values: list):
        w = self.writer
        for (cid, vtype), v in zip(self._texts, values):
            if v is not None:
                data = ros2.string_message(v) if vtype == "String" else ros2.byte_array_message(bytes(v))
                self._submit(w.add_message, cid, t_ns, data)

    def on_message(self, t_ns: int, unit: str, status: int, category: str, text: str):
        """An FMU's log message, on /rosout (its channel made at the first one)."""
        w = self.writer
        if w is None:
            return
        if self._rosout is None:
            self._rosout = self._call(w.register_channel, LC.ROSOUT, "cdr", self._log_schema)
        self._submit(w.add_message, self._rosout, t_ns, ros2.log_message(t_ns, status, unit, text, category))

    def on_timing(self, t_ns: int, line: str, delay_ns: int, lost: bool, compute_ns: int = 0, overrun: bool = False):
        """A timed line's draw for the sample sent at t_ns, on /timing/<line> (made at its first)."""
        w = self.writer
        if w is None:
            return
        if line not in self._timing:
            tmpl = ros2.float64_array_template(list(LC.TIMING_FIELDS), len(LC.TIMING_FIELDS))
            at = tmpl.slots[0][0]
            self._timing[line] = (self._call(w.register_channel, f"{LC.TIMING}/{line}", "cdr", self._array_schema),
                                  tmpl.buf[:at], tmpl.buf[at + 8 * len(LC.TIMING_FIELDS):])
        cid, head, tail = self._timing[line]
        self._submit(w.add_message, cid, t_ns, head + _TIMING.pack(delay_ns * 1e-9, float(lost), compute_ns * 1e-9,
                                                                   float(overrun)) + tail)

    def on_end(self, result: RunResult):
        """Write the rest and the run's end record, and finish the file. A file that cannot be
        written (a full disk, a file-size limit) is left as it is, readable up to its last complete
        chunk and read as truncated: `write_error` says why, and the run's result too."""
        if self.writer is None:
            return
        try:
            try:
                if self._rows is not None:
                    self._rows.flush()
            finally:  # every write asked for done (the first failed one raised here)
                if self._writes is not None:
                    self._writes.close()
            self.writer.add_metadata(LC.RUN_END, {
                "status": result.status, "reason": result.reason, "t_end_ns": str(result.t_end_ns),
                "steps": str(result.steps), "unit": result.unit or "", "variable": result.variable or "",
                "wall_s": f"{result.wall_s:.6f}"})
            self.writer.finish()
        except OSError as exc:  # ENOSPC, EFBIG: the log stays truncated, the run is not a success
            self.write_error = f"the log could not be finished ({exc.strerror or exc}): it is truncated"
            if result.status == "completed":
                result.status = "ended_early"
            result.reason = "; ".join(x for x in (result.reason, self.write_error) if x)
        finally:
            try:
                self._f.close()
            except OSError:
                pass
            self.writer = None
