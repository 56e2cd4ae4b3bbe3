"""Read a run's MCAP log back in one streaming pass: signals as arrays, metadata, attachments.

Works on a truncated log (a writer killed mid-run): everything up to the last complete chunk is
returned and `truncated` is True. Messages of our fixed-layout types are decoded with numpy
at offsets found from the first message of each channel.
"""
from __future__ import annotations

import io
import json
import struct
from array import array
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import zstandard

from . import log_contract as LC
from ..errors import UserError


class _Cdr:
    def __init__(self, data: bytes):
        self.b, self.o = data, 4

    def align(self, k):
        self.o += (-(self.o - 4)) % k

    def u32(self):
        self.align(4)
        v = struct.unpack_from("<I", self.b, self.o)[0]
        self.o += 4
        return v

    def i32(self):
        self.align(4)
        v = struct.unpack_from("<i", self.b, self.o)[0]
        self.o += 4
        return v

    def string(self):
        n = self.u32()
        s = self.b[self.o:self.o + n - 1].decode()
        self.o += n
        return s

    def f64_seq(self):
        return self.seq(8)

    def seq(self, size: int):
        n = self.u32()
        if n:
            self.align(size)
        at = self.o
        self.o += size * n
        return at, n


def _layout(schema: str, data: bytes):
    """(field names, [(offset, count)], labels) of a JointState or Float64MultiArray message."""
    r = _Cdr(data)
    if schema == "sensor_msgs/msg/JointState":
        r.i32(), r.u32(), r.string()
        names = [r.string() for _ in range(r.u32())]
        return ("position", "velocity", "effort"), [r.f64_seq() for _ in range(3)], names
    array = _ARRAYS.get(schema)
    if array is not None:
        labels = []
        for _ in range(r.u32()):
            labels = r.string().split(",")
            r.u32(), r.u32()
        r.u32()
        return ("data",), [r.seq(np.dtype(array).itemsize)], labels
    return None


# the numeric arrays a log may hold (recorder: ros2.ARRAY_OF), read as float64; a ByteMultiArray
# (a Binary output) is kept as raw messages, as strings are
_ARRAYS = {f"std_msgs/msg/{name}MultiArray": dt for name, dt in (
    ("Float64", "<f8"), ("Float32", "<f4"), ("Int8", "<i1"), ("Int16", "<i2"), ("Int32", "<i4"), ("Int64", "<i8"),
    ("UInt8", "<u1"), ("UInt16", "<u2"), ("UInt32", "<u4"), ("UInt64", "<u8"))}


def _dtype(schema: str) -> str:
    return "<f8" if schema == "sensor_msgs/msg/JointState" else _ARRAYS[schema]


@dataclass
class Signal:
    """A channel's messages: t_ns (k,) their log times, per field an array (k, n), and for a
    JointState its header stamps (k,) [ns] (a ROS 2 bag times its samples by them)."""
    topic: str
    schema: str
    t_ns: np.ndarray
    fields: dict[str, np.ndarray]
    labels: list[str] = field(default_factory=list)
    stamp_ns: np.ndarray | None = None

    @property
    def t(self) -> np.ndarray:
        """The sample times [s]."""
        return self.t_ns * 1e-9


@dataclass
class RunLog:
    """A log read back: metadata, attachments, message counts, the signals as arrays, the run's
    status."""
    path: Path
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    counts: dict[str, int]
    schemas: dict[str, str]
    signals: dict[str, Signal]
    strings: dict[str, list[tuple[int, bytes]]]
    truncated: bool
    complete: bool
    corrupted: list[str] = field(default_factory=list)  # records whose CRC failed

    @property
    def scenario(self) -> dict:
        """The scenario document the run came from (the scenario.yaml attachment, read as untrusted
        YAML)."""
        raw = self.attachments.get(LC.SCENARIO)
        if not raw:
            return {}
        from .. import safe_yaml

        try:
            doc = safe_yaml.load(raw.decode("utf-8", errors="strict"), file=f"{self.path} (scenario.yaml)")
        except UnicodeDecodeError:
            raise UserError("the scenario.yaml attachment is not UTF-8 text", file=str(self.path)) from None
        if not isinstance(doc, dict):
            raise UserError("the scenario.yaml attachment is not a mapping", file=str(self.path))
        return doc

    def model_spec(self, role: str) -> dict | None:
        """The robot spec of `role` (plant, controller) from its attachment, or None."""
        raw = self.attachments.get(LC.model_attachment(role))
        return json.loads(raw) if raw else None

    @property
    def run(self) -> dict[str, str]:
        """The run's end record: status, reason, t_end_ns, wall time."""
        return self.metadata.get(LC.RUN_END, {})

    @property
    def status(self) -> str:
        """completed, ended_early, interrupted, or truncated (no end record: the writer was killed)."""
        if self.truncated or not self.run:
            return "truncated"
        return self.run.get("status", "unknown")

    def signal(self, topic: str) -> Signal:
        """The signal of a topic (KeyError when the log has none)."""
        if topic not in self.signals:
            raise KeyError(topic)
        return self.signals[topic]

    def texts(self, topic: str) -> list[tuple[int, object]]:
        """A String (str) or Binary (bytes: a ByteMultiArray) output's messages: (t_ns, value)."""
        if self.schemas.get(topic) not in ("std_msgs/msg/String", "std_msgs/msg/ByteMultiArray"):
            raise KeyError(topic)
        out = []
        for t, data in self.strings.get(topic, []):
            r = _Cdr(data)
            if self.schemas[topic] == "std_msgs/msg/String":
                out.append((t, r.string()))
            else:
                for _ in range(r.u32()):
                    r.string(), r.u32(), r.u32()
                r.u32()
                n = r.u32()
                out.append((t, bytes(data[r.o:r.o + n])))
        return out


def _bad_metadata(metadata: dict) -> list[str]:
    """The numeric fields of our metadata that do not parse (dropped from `metadata`)."""
    bad = []
    for record, keys in LC.NUMERIC.items():
        rec = metadata.get(record, {})
        for key, typ in keys.items():
            v = rec.get(key)
            if v is None or (v == "" and key in LC.MAY_BE_EMPTY):
                continue
            try:
                x = typ(v)
                if typ is int and not 0 <= x < 2 ** 63:
                    raise ValueError
            except (ValueError, OverflowError):
                bad.append(f"metadata {record}.{key} = {v[:40]!r} is not a {'non-negative integer' if typ is int else 'number'}")
                rec.pop(key)
    return bad


def _message_layout(topic: str, schema: str, data: bytes, k: int, file: str):
    """Message k's layout (UserError naming the channel and the message when it is not one)."""
    try:
        return _layout(schema, data)
    except (struct.error, ValueError, UnicodeDecodeError, IndexError):
        raise UserError(f"{topic}: message {k + 1} is not a {schema} (cut short or malformed)", file=file) from None


def _own_layouts(topic: str, schema: str, msgs: list, slots, itemsize: int, file: str) -> list:
    """Messages of different sizes: each one's own slots, which must give the first's counts and fit."""
    per = []
    for k, m in enumerate(msgs):
        lay_k = _message_layout(topic, schema, m[1], k, file)
        counts = [n for _, n in lay_k[1]]
        if counts != [n for _, n in slots]:
            raise UserError(f"{topic}: message {k + 1} holds {counts} values where message 1 holds "
                            f"{[n for _, n in slots]}", file=file)
        if any(at + itemsize * n > len(m[1]) for at, n in lay_k[1]):
            raise UserError(f"{topic}: message {k + 1} is cut short", file=file)
        per.append(lay_k[1])
    return per


def _joint_state_stamps(msgs: list, blob) -> np.ndarray:
    """header.stamp of JointState messages [ns]: int32 sec, uint32 nanosec after the CDR header."""
    head = (blob[:, 4:12].copy() if blob is not None else
            np.frombuffer(b"".join(m[1][4:12] for m in msgs), dtype=np.uint8).reshape(len(msgs), 8))
    sec = head[:, :4].copy().view("<i4").reshape(-1).astype(np.int64)
    nsec = head[:, 4:].copy().view("<u4").reshape(-1).astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _decode(topic: str, schema: str, msgs: _Messages, file: str) -> Signal | None:
    """One channel's messages as a Signal (None for a type this reader does not decode): every
    message checked against its schema's layout and against the first message's sizes (UserError
    naming the channel and the message otherwise: a log's contents are data, as its container)."""
    lay = _message_layout(topic, schema, msgs[0][1], 0, file)
    if lay is None:
        return None
    names, slots, labels = lay
    t = np.array(msgs.t, dtype=np.int64)
    fields = {}
    sizes = msgs.sizes()
    size = int(sizes[0])
    same = bool(np.all(sizes == size))
    blob = np.frombuffer(msgs.data, dtype=np.uint8).reshape(len(msgs), -1) if same else None
    dt = np.dtype(_dtype(schema))
    per = None if blob is not None else _own_layouts(topic, schema, msgs, slots, dt.itemsize, file)
    if blob is not None and any(at + dt.itemsize * n > size for at, n in slots):
        raise UserError(f"{topic}: its messages are cut short", file=file)
    for j, (name, (at, n)) in enumerate(zip(names, slots)):
        if not n:
            continue
        if per is None:
            fields[name] = blob[:, at:at + dt.itemsize * n].copy().view(dt).reshape(len(msgs), n).astype(float, copy=False)
        else:
            fields[name] = np.array([np.frombuffer(m[1], dt, n, lay_k[j][0]) for m, lay_k in zip(msgs, per)]
                                    ).astype(float, copy=False)
    stamps = _joint_state_stamps(msgs, blob) if schema == "sensor_msgs/msg/JointState" else None
    return Signal(topic, schema, t, fields, labels, stamps)


# what a log's chunks may expand to: each at most MAX_CHUNK bytes, all of them at most MAX_RATIO times
# the file (or MAX_CHUNK for a small file): a chunk that declares more is a decompression bomb, refused
# before anything is decompressed (mocosim writes chunks of 256 KiB; ros2 bag, of 4 MiB)
MAX_CHUNK = 64 * 1024 * 1024
MAX_RATIO = 1000


def _check_chunk_sizes(f, size: int, file: str) -> None:
    """Walk the file's top-level records: every Chunk's declared uncompressed size within the bounds
    (UserError naming the chunk otherwise)."""
    total, pos, k = 0, 8, 0
    while pos + 9 <= size:
        f.seek(pos)
        head = f.read(9)
        if len(head) < 9:
            break
        op, length = head[0], struct.unpack("<Q", head[1:9])[0]
        if op == 0x06 and length >= 24:  # Chunk: start, end, uncompressed size, ...
            k += 1
            body = f.read(24)
            if len(body) < 24:
                break
            declared = struct.unpack_from("<Q", body, 16)[0]
            total += declared
            if declared > MAX_CHUNK or total > max(MAX_CHUNK, MAX_RATIO * size):
                raise UserError(f"chunk {k} declares {declared} bytes uncompressed ({total} in all, from a file of "
                                f"{size}): more than a log holds (a decompression bomb?): refused", file=file)
        elif op == 0x02:  # Footer
            break
        pos += 9 + length


def _bad_attachments(f) -> list[str]:
    """Names of the attachments whose CRC32 (over the record's preceding fields) fails, found
    by walking the file's top-level records (the `mcap` reader drops attachment CRCs)."""
    bad = []
    f.seek(0, 2)
    size = f.tell()
    pos = 8  # after the magic
    while pos + 9 <= size:
        f.seek(pos)
        head = f.read(9)
        op, length = head[0], struct.unpack("<Q", head[1:9])[0]
        if pos + 9 + length > size:
            break
        if op == 0x09 and length >= 4:  # Attachment
            body = f.read(length)
            crc = struct.unpack("<I", body[-4:])[0]
            if crc and zlib.crc32(body[:-4]) & 0xFFFFFFFF != crc:
                try:
                    n = struct.unpack_from("<I", body, 16)[0]
                    name = body[20:20 + min(n, 80)].decode("utf-8", "replace")
                except struct.error:
                    name = "?"
                bad.append(name)
        elif op == 0x02:  # Footer: the end
            break
        pos += 9 + length
    return bad


class _Messages:
    """One channel's messages as read: their log times [ns] and their data end to end (message k is
    data[ends[k-1]:ends[k]]): 16 bytes a message beside its data, where a bytes object and a tuple
    cost about 120, and no copy to join them for decoding (a 40 s log's read peak 136 -> 75 MB above
    the process, benchmarks/validate_memory.py measures it). Reads as a list of (log time, data) pairs."""

    __slots__ = ("t", "data", "ends")

    def __init__(self):
        self.t, self.data, self.ends = array("q"), bytearray(), array("q")

    def append(self, log_time: int, data) -> None:
        self.t.append(log_time)
        self.data += data
        self.ends.append(len(self.data))

    def __len__(self) -> int:
        return len(self.t)

    def __getitem__(self, k: int) -> tuple[int, bytes]:
        k = range(len(self.t))[k]
        return self.t[k], bytes(self.data[self.ends[k - 1] if k else 0:self.ends[k]])

    def __iter__(self):
        return (self[k] for k in range(len(self.t)))

    def __eq__(self, other) -> bool:
        return list(self) == list(other)

    def sizes(self) -> np.ndarray:
        """Each message's size [bytes]."""
        return np.diff(np.frombuffer(self.ends, np.int64), prepend=0)


class _Scan:
    """What one pass over a log's records collects: schemas and channels by id, message counts per
    topic, each decoded topic's (log time, data) (text-like ones apart), attachments, metadata, and
    whether the data's end was reached. The record types are mcap's (imported by read_log)."""

    def __init__(self, topics, Schema, Channel, Message, Attachment, Metadata, ends):
        self.topics = topics
        self.types = (Schema, Channel, Message, Attachment, Metadata, ends)
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}
        self.metadata: dict[str, dict] = {}
        self.attachments: dict[str, bytes] = {}
        self.counts: dict[str, int] = {}
        self.raw: dict[int, _Messages] = {}
        self.strings: dict[str, list] = {}
        self.complete = False

    def add(self, rec) -> None:
        Schema, Channel, Message, Attachment, Metadata, ends = self.types
        if isinstance(rec, Message):
            self._message(rec)
        elif isinstance(rec, Schema):
            self.schemas[rec.id] = rec.name
        elif isinstance(rec, Channel):
            self.channels[rec.id] = (rec.topic, self.schemas.get(rec.schema_id, ""))
        elif isinstance(rec, Attachment):
            self.attachments[rec.name] = bytes(rec.data)
        elif isinstance(rec, Metadata):
            self.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, ends):
            self.complete = True

    def _message(self, rec) -> None:
        self.message(rec.channel_id, rec.log_time, rec.data)

    def message(self, channel_id: int, log_time: int, data) -> None:
        """One Message record's channel, log time [ns] and data (bytes, or a memoryview of a chunk)."""
        topic, schema = self.channels[channel_id]
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.topics is not None and topic not in self.topics:
            return
        if schema in ("std_msgs/msg/String", "tf2_msgs/msg/TFMessage", "std_msgs/msg/ByteMultiArray"):
            self.strings.setdefault(topic, []).append((log_time, bytes(data)))
        else:
            if channel_id not in self.raw:
                self.raw[channel_id] = _Messages()
            self.raw[channel_id].append(log_time, data)


_RECORD = struct.Struct("<BQ")          # a record's opcode and length
_MESSAGE = struct.Struct("<HIQQ")       # a Message's channel id, sequence, log time, publish time
_SCHEMA, _CHANNEL, _MESSAGE_OP, _MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x07


def _scan_chunk(chunk, scan: _Scan, mcap) -> None:
    """Add a Chunk's records to `scan`: its data decompressed (zstd or none; other compressions through
    mcap's own `breakup_chunk`) and its CRC verified as mcap does, its Messages read straight from the
    buffer (mcap's record objects cost about 20 us a message) and its Schemas and Channels by mcap's
    parsers, each within its record's length (the bytes after its fields skipped, as the format says
    a reader does). `mcap`: mcap's names (read_log imports them). A record whose length runs past the
    chunk, a Message shorter than its header, or lz4 data that does not decompress raises ValueError (the
    log reads as cut there)."""
    if chunk.compression not in ("zstd", ""):
        try:
            records = mcap.breakup_chunk(chunk, validate_crc=True)
        except RuntimeError as exc:  # lz4's error for data that does not decompress
            raise ValueError(f"a {chunk.compression} chunk does not decompress ({exc})") from None
        for rec in records:
            scan.add(rec)
        return
    data = zstandard.decompress(chunk.data, chunk.uncompressed_size) if chunk.compression else chunk.data
    if chunk.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise mcap.CRCValidationError(expected=chunk.uncompressed_crc, actual=crc, record=chunk)
    records: list = []  # the whole chunk parsed before any of it is added (as mcap does: a bad chunk adds nothing)
    view, end, pos = memoryview(data), len(data), 0
    while pos < end:
        op, length = _RECORD.unpack_from(view, pos)
        body, pos = pos + 9, pos + 9 + length
        if pos > end:
            raise ValueError(f"a record in a chunk runs {pos - end} bytes past the chunk's end")
        if op == _MESSAGE_OP:
            if length < _MESSAGE.size:
                raise ValueError(f"a message record of {length} bytes, shorter than its header")
            channel_id, _seq, log_time, _pub = _MESSAGE.unpack_from(view, body)
            records.append((channel_id, log_time, view[body + _MESSAGE.size:pos]))
        elif op in (_SCHEMA, _CHANNEL):
            stream = mcap.ReadDataStream(io.BytesIO(data[body:pos]))
            records.append((mcap.Schema if op == _SCHEMA else mcap.Channel).read(stream))
    for rec in records:
        if type(rec) is tuple:
            scan.message(*rec)
        else:
            scan.add(rec)


def _corrupted_records(path: Path, attachments: dict, metadata: dict) -> list[str]:
    """The attachments that fail their CRC (removed from `attachments`) and the metadata numbers
    that do not parse, one line each."""
    out = []
    with open(path, "rb") as f:
        for name in _bad_attachments(f):
            out.append(f"attachment {name!r} fails its CRC")
            attachments.pop(name, None)
    return out + _bad_metadata(metadata)


def _signals(scan, file: str) -> dict[str, Signal]:
    """Every decoded channel's Signal by topic."""
    signals = {}
    for cid in list(scan.raw):
        msgs = scan.raw.pop(cid)  # (each channel's messages let go once decoded)
        topic, schema = scan.channels[cid]
        sig = _decode(topic, schema, msgs, file)
        if sig is not None:
            signals[topic] = sig
    return signals


def _without_message_indexes(StreamReader):
    """mcap's StreamReader that reads past MessageIndex records instead of parsing them (a pass over
    the log needs none; mcap's parser of one costs about 1.5 us an entry, 15 % of a validation): their
    bytes are still read, so the data section's CRC still covers them."""

    class Reader(StreamReader):
        def _read_record(self, opcode: int, length: int):
            if opcode == _MESSAGE_INDEX:
                self._stream.read(length)
                return None
            return super()._read_record(opcode, length)

    return Reader


def read_log(path: str | Path, topics: set[str] | None = None, allow_corrupt: bool = False) -> RunLog:
    """One pass over an MCAP log; `topics` limits which channels are decoded. Chunk CRCs (or
    zstd's checksums) and attachment CRCs are verified: a chunk that fails ends the data there
    (a truncated log); an attachment that fails, or a metadata number that does not parse,
    refuses the log (UserError naming the record) unless `allow_corrupt` (`info` describes
    it; `corrupted` says what failed)."""
    path = Path(path)
    if not path.is_file():
        raise UserError("log file not found", file=str(path))
    # the mcap package's reader, imported here: a run (which checks its scenario's check names
    # against the validator) never reads a log
    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import McapError
    from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

    scan = _Scan(topics, Schema, Channel, Message, Attachment, Metadata, (DataEnd, Footer))
    mcap = SimpleNamespace(Schema=Schema, Channel=Channel, ReadDataStream=ReadDataStream, breakup_chunk=breakup_chunk,
                           CRCValidationError=CRCValidationError)
    truncated = False
    corrupted: list[str] = []
    try:
        with open(path, "rb") as f:
            size = path.stat().st_size
            _check_chunk_sizes(f, size, str(path))
            f.seek(0)
            for rec in _without_message_indexes(StreamReader)(f, skip_magic=False, emit_chunks=True, validate_crcs=True,
                                                              record_size_limit=size).records:
                if isinstance(rec, Chunk):
                    _scan_chunk(rec, scan, mcap)
                else:
                    scan.add(rec)
    except (CRCValidationError, zstandard.ZstdError) as exc:  # a chunk's CRC or zstd checksum: data up to it kept
        corrupted.append(f"a chunk fails its {'CRC' if isinstance(exc, CRCValidationError) else 'zstd checksum'} "
                         "(the data after it is lost)")
        truncated = True
    except (McapError, struct.error, EOFError, ValueError, KeyError, MemoryError,
            UnicodeDecodeError, OverflowError) as exc:  # cut or corrupt
        if not scan.schemas and not scan.channels:
            raise UserError(f"not a readable MCAP log ({type(exc).__name__}: {exc})", file=str(path)) from None
        truncated = True
    channels, metadata, attachments = scan.channels, scan.metadata, scan.attachments
    counts, strings, complete = scan.counts, scan.strings, scan.complete
    truncated = truncated or not complete
    corrupted += _corrupted_records(path, attachments, metadata)
    fatal = [c for c in corrupted if not c.startswith("a chunk")]  # a lost chunk reads as a truncated log
    if fatal and not allow_corrupt:
        raise UserError(f"the log is corrupted: {'; '.join(fatal[:3])} (see `mocosim info`)", file=str(path))
    signals = _signals(scan, str(path))
    return RunLog(path, metadata, attachments, counts, {channels[c][0]: channels[c][1] for c in channels},
                  signals, strings, truncated, complete and not truncated, corrupted)
