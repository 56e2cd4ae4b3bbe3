"""ROS 2 message schemas (ros2msg) and a fixed-layout CDR encoder for the ones we write.

A message type's layout is fixed once its names and sizes are: `Template` encodes one message
with zeros through the generic `CdrWriter`, remembers where the stamp and each float64 array
live, and then encodes a message by copying the template and writing numbers in place.
Checked against an independent decoder (mcap-ros2-support) in tests/test_ros2.py.
"""
from __future__ import annotations

import struct

import numpy as np

SEP = "=" * 80 + "\n"
_STAMP = struct.Struct("<iI")
_F8 = np.dtype("<f8")
_TIMES = struct.Struct("<QQ")
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"

SCHEMAS = {
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
        + SEP + _HEADER + SEP + _TIME),
    "std_msgs/msg/Float64MultiArray": (
        "std_msgs/MultiArrayLayout layout\nfloat64[] data\n" + SEP
        + "MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n" + SEP
        + "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"),
    "std_msgs/msg/String": "string data\n",
    **{f"std_msgs/msg/{name}MultiArray": (
        f"std_msgs/MultiArrayLayout layout\n{elem}[] data\n" + SEP
        + "MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n" + SEP
        + "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n")
       for name, (elem, _) in {"Float32": ("float32", 0), "Int8": ("int8", 0), "Int16": ("int16", 0),
                               "Int32": ("int32", 0), "Int64": ("int64", 0), "UInt8": ("uint8", 0),
                               "UInt16": ("uint16", 0), "UInt32": ("uint32", 0), "UInt64": ("uint64", 0),
                               "Byte": ("byte", 0)}.items()},
    "rcl_interfaces/msg/Log": (  # an FMU's log message (/rosout, as ROS 2 nodes log)
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\nstring function\n"
        "uint32 line\n" + SEP + _TIME),
    "tf2_msgs/msg/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms\n" + SEP
        + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
          "geometry_msgs/Transform transform\n" + SEP
        + "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
        + SEP + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n" + SEP
        + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
        + SEP + _HEADER + SEP + _TIME),
}


# the array message and element dtype each FMI number type is recorded as (std_msgs has no boolean
# array: booleans are UInt8 0/1; an enumeration is an Int64, as FMI 3 sets it)
ARRAY_OF = {"Real": "Float64", "Float64": "Float64", "Float32": "Float32", "Int8": "Int8", "Int16": "Int16",
            "Int32": "Int32", "Int64": "Int64", "UInt8": "UInt8", "UInt16": "UInt16", "UInt32": "UInt32",
            "UInt64": "UInt64", "Integer": "Int32", "Enumeration": "Int64", "Boolean": "UInt8"}
DTYPE = {"Float64": "<f8", "Float32": "<f4", "Int8": "<i1", "Int16": "<i2", "Int32": "<i4", "Int64": "<i8",
         "UInt8": "<u1", "UInt16": "<u2", "UInt32": "<u4", "UInt64": "<u8", "Byte": "<u1"}


class CdrWriter:
    """Little-endian CDR (XCDR1) with the 4-byte encapsulation header; alignment is relative
    to the end of that header."""

    def __init__(self):
        self.buf = bytearray(b"\x00\x01\x00\x00")

    def align(self, k: int):
        pad = (-(len(self.buf) - 4)) % k
        self.buf += b"\x00" * pad

    def u32(self, v):
        self.align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v):
        self.align(4)
        self.buf += struct.pack("<i", v)

    def f64(self, v):
        self.align(8)
        self.buf += struct.pack("<d", v)

    def string(self, s: str):
        b = s.encode("utf-8") + b"\x00"
        self.u32(len(b))
        self.buf += b

    def f64_seq(self, values) -> int:
        """Write a float64 sequence; return the byte offset of its first element."""
        return self.seq(values, "<f8")

    def seq(self, values, dtype: str) -> int:
        """Write a sequence of numbers of a numpy dtype (aligned to its size); return the byte
        offset of its first element."""
        a = np.asarray(list(values), dtype=dtype)
        self.u32(len(a))
        if len(a):
            self.align(a.dtype.itemsize)
        at = len(self.buf)
        self.buf += a.tobytes()
        return at

    def stamp(self, t_ns: int, frame_id: str) -> int:
        at = len(self.buf)
        self.i32(t_ns // 1_000_000_000)
        self.u32(t_ns % 1_000_000_000)
        self.string(frame_id)
        return at


class Template:
    """A message of fixed layout: bytes with zeros, the stamp offset, float64 slots."""

    def __init__(self, buf: bytearray, stamp_at: int | None, slots: list[tuple[int, int]],
                 times_at: int | None = None, dtypes: list[str] | None = None):
        self.buf = bytes(buf)
        self.stamp_at = stamp_at
        self.slots = slots  # (byte offset, count) of each array, in order
        self.times_at = times_at  # an MCAP record's log and publish times (see record_template)
        self.dtypes = dtypes or ["<f8"] * len(slots)  # each array's element type

    def encode(self, t_ns: int, *arrays) -> bytearray:
        out = bytearray(self.buf)
        if self.times_at is not None:
            _TIMES.pack_into(out, self.times_at, t_ns, t_ns)
        if self.stamp_at is not None:
            _STAMP.pack_into(out, self.stamp_at, t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        for (at, n), a, dt in zip(self.slots, arrays, self.dtypes):
            if n:
                if not (isinstance(a, np.ndarray) and a.dtype == dt):
                    a = np.asarray(a).astype(dt)
                out[at:at + a.dtype.itemsize * n] = a.tobytes()
        return out


def record_template(prefix: bytes, template: Template) -> Template:
    """A whole MCAP Message record of fixed layout: `prefix` (opcode, length, channel,
    sequence, two times at byte 15; McapWriter.message_prefix) + the template's CDR payload."""
    k = len(prefix)
    return Template(bytes(prefix) + template.buf, None if template.stamp_at is None else k + template.stamp_at,
                    [(k + at, n) for at, n in template.slots], times_at=15, dtypes=template.dtypes)


def joint_state_template(names: list[str], fields: tuple[bool, bool, bool], frame_id: str = "") -> Template:
    """JointState with `names`; fields says which of position, velocity, effort are filled."""
    w = CdrWriter()
    at = w.stamp(0, frame_id)
    w.u32(len(names))
    for nm in names:
        w.string(nm)
    slots = []
    for used in fields:
        k = len(names) if used else 0
        slots.append((w.f64_seq([0.0] * k), k))
    return Template(w.buf, at, slots)


def float64_array_template(labels: list[str] | None, n: int) -> Template:
    """Float64MultiArray of n values; one dimension labelled by `labels` joined (or none)."""
    return array_template(labels, n, "Float64")


def array_template(labels: list[str] | None, n: int, array: str) -> Template:
    """<array>MultiArray (Float64, Int32, UInt8, ...: ARRAY_OF's values) of n values; one dimension
    labelled by `labels` joined (or none)."""
    w = CdrWriter()
    if labels:
        w.u32(1)
        w.string(",".join(labels))
        w.u32(n)
        w.u32(n)
    else:
        w.u32(0)
    w.u32(0)  # data_offset
    return Template(w.buf, None, [(w.seq([0] * n, DTYPE[array]), n)], dtypes=[DTYPE[array]])


def byte_array_message(data: bytes) -> bytes:
    """A std_msgs/msg/ByteMultiArray of `data` (a Binary output), CDR-encoded."""
    w = CdrWriter()
    w.u32(0)
    w.u32(0)
    w.u32(len(data))
    w.buf += data
    return bytes(w.buf)


# rcl_interfaces/msg/Log levels of the FMI statuses (OK, warning, discard, error, fatal, pending)
LOG_LEVEL = {0: 20, 1: 30, 2: 30, 3: 40, 4: 50, 5: 20}


def log_message(t_ns: int, status: int, name: str, text: str, category: str) -> bytes:
    """An rcl_interfaces/msg/Log of an FMU's message (its category as `function`), CDR-encoded."""
    w = CdrWriter()
    w.i32(t_ns // 1_000_000_000)
    w.u32(t_ns % 1_000_000_000)
    w.buf += bytes([LOG_LEVEL.get(int(status), 40)])
    w.string(name)
    w.string(text)
    w.string("")
    w.string(category)
    w.u32(0)
    return bytes(w.buf)


def string_message(text: str) -> bytes:
    """A std_msgs/msg/String message, CDR-encoded."""
    w = CdrWriter()
    w.string(text)
    return bytes(w.buf)


def tf_message(t_ns: int, transforms: list[tuple[str, str, np.ndarray, np.ndarray]]) -> bytes:
    """TFMessage of (parent, child, translation xyz, quaternion xyzw)."""
    w = CdrWriter()
    w.u32(len(transforms))
    for parent, child, p, quat in transforms:
        w.stamp(t_ns, parent)
        w.string(child)
        for v in p:
            w.f64(float(v))
        for v in quat:
            w.f64(float(v))
    return bytes(w.buf)


class TfTemplate:
    """TFMessage of fixed frames: stamps and the 7 doubles of each transform written in place."""

    def __init__(self, frames: list[tuple[str, str]]):
        w = CdrWriter()
        w.u32(len(frames))
        self.stamps, self.values = [], []
        for parent, child in frames:
            self.stamps.append(w.stamp(0, parent))
            w.string(child)
            w.align(8)
            self.values.append(len(w.buf))
            for _ in range(7):
                w.f64(0.0)
        self.buf = bytes(w.buf)

    def encode(self, t_ns: int, translations: np.ndarray, quaternions: np.ndarray) -> bytearray:
        out = bytearray(self.buf)
        sec, nsec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
        block = np.ascontiguousarray(np.hstack([translations, quaternions]), dtype=_F8)
        for k, (sa, va) in enumerate(zip(self.stamps, self.values)):
            _STAMP.pack_into(out, sa, sec, nsec)
            out[va:va + 56] = block[k].tobytes()
        return out
