"""A small MCAP writer with a fast path for messages (the recorder's hot path).

The `mcap` package's Writer builds a record object per message (about twice our cost per
message: benchmarks/mcap_writers.py); here a message is a ready record appended to the open
chunk (`add_record`, with ros2.record_template) or one struct.pack (`add_message`), and many
records of fixed layout are one block of bytes with their index (`add_block`, the recorder's
vectorised path). The file layout follows the MCAP specification: magic, Header, data section
(Schema and Channel records, Chunks each followed by their MessageIndex records, Attachments,
Metadata), DataEnd, a summary section (Schemas, Channels, Statistics, ChunkIndex, AttachmentIndex,
MetadataIndex records, SummaryOffsets), Footer, magic. Chunks are zstd-compressed (or not, on
request) and written as soon as they are full, so a writer killed mid-run leaves every complete
chunk readable. Checked against the `mcap` package's readers and rerun's in tests/test_recording.py.
"""
from __future__ import annotations

import struct
import zlib

import numpy as np
import zstandard

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
_MSG = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log time, publish time
_INDEX_ENTRY = struct.Struct("<QQ")
COMPRESSIONS = ("zstd", "")  # "": none
# zstd's fast mode: less time per 1 kHz step than level 1 for about 12% more bytes
# (benchmarks/step_costs.py measures both)
ZSTD_LEVEL = -3  # a MessageIndex entry: log time, offset in the chunk


def _str(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _map(d: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(d.items()))
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


class McapWriter:
    """Writes an MCAP file to an open binary stream; call finish() (always)."""

    def __init__(self, stream, chunk_size: int = 32 * 1024, profile: str = "ros2", library: str = "mocosim",
                 compression: str = "zstd"):
        self.f = stream
        self.chunk_size = chunk_size
        self.pos = 0
        self.schemas: dict[int, bytes] = {}
        self.channels: dict[int, bytes] = {}
        self.chunk_indexes: list[bytes] = []
        self.attachment_indexes: list[bytes] = []
        self.metadata_indexes: list[bytes] = []
        self.counts: dict[int, int] = {}
        self.message_count = 0
        self.t_min, self.t_max = None, 0
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
        self.compression = compression
        # a compressed chunk carries zstd's own content checksum (xxh64), verified by every
        # decompressor; its CRC-32 is then 0 ("not computed", as the specification allows),
        # which saves a pass over the data
        self._compress = {"zstd": zstandard.ZstdCompressor(level=ZSTD_LEVEL, write_checksum=True).compress,
                          "": bytes}[compression]
        self._reset_chunk()
        self._write(MAGIC + _record(OP_HEADER, _str(profile) + _str(library)))

    def _write(self, data: bytes):
        self.f.write(data)
        self.pos += len(data)

    def _reset_chunk(self):
        self.buf = bytearray()    # small records, appended one by one
        self.parts: list = []     # what came before them: earlier small records and blocks
        self.parts_len = 0
        self.index: dict[int, list[bytes]] = {}  # channel -> packed MessageIndex entries
        self.c_min, self.c_max = None, 0

    # ---- registration (records go into the current chunk, as the spec allows) ---------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema record; its id."""
        sid = len(self.schemas) + 1
        body = struct.pack("<H", sid) + _str(name) + _str(encoding) + struct.pack("<I", len(data)) + data
        self.schemas[sid] = _record(OP_SCHEMA, body)
        self.buf += self.schemas[sid]
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        """A channel record of a topic with a message encoding and a schema; its id."""
        cid = len(self.channels)
        body = struct.pack("<HH", cid, schema_id) + _str(topic) + _str(message_encoding) + _map(metadata or {})
        self.channels[cid] = _record(OP_CHANNEL, body)
        self.buf += self.channels[cid]
        self.counts[cid] = 0
        return cid

    # ---- the hot path ------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int | None = None,
                    sequence: int = 0):
        """One message into the current chunk (a new chunk when it is full)."""
        header = _MSG.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                           log_time if publish_time is None else publish_time)
        self.add_record(channel_id, log_time, header + data)

    def message_prefix(self, channel_id: int, data_len: int) -> bytes:
        """The first 31 bytes of a Message record of this channel and payload length (its log and
        publish times, at bytes 15 and 23, to be filled in): see add_record."""
        return _MSG.pack(OP_MESSAGE, 22 + data_len, channel_id, 0, 0, 0)

    def record(self, channel_id: int, log_time: int, data: bytes) -> bytes:
        """A whole Message record (publish time = log time, sequence 0)."""
        return _MSG.pack(OP_MESSAGE, 22 + len(data), channel_id, 0, log_time, log_time) + data

    def add_record(self, channel_id: int, log_time: int, record) -> None:
        """Append a complete Message record (message_prefix + payload, times filled in)."""
        buf = self.buf
        idx = self.index.get(channel_id)
        if idx is None:
            idx = self.index[channel_id] = []
        idx.append(_INDEX_ENTRY.pack(log_time, self.parts_len + len(buf)))
        buf += record
        self.counts[channel_id] += 1
        self.message_count += 1
        if self.c_min is None or log_time < self.c_min:
            self.c_min = log_time
        if log_time > self.c_max:
            self.c_max = log_time
        if self.parts_len + len(buf) >= self.chunk_size:
            self._flush_chunk()

    def add_block(self, data: bytes, index: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        """Append many Message records at once: `data` is their bytes, back to back; `index`
        gives, per channel, the records' log times and their offsets in `data` (both uint64,
        in time order). The chunk is written when full."""
        if self.buf:
            self.parts.append(self.buf)
            self.parts_len += len(self.buf)
            self.buf = bytearray()
        base = self.parts_len
        self.parts.append(data)  # not copied: joined with the chunk's other parts when written
        self.parts_len += len(data)
        t_lo, t_hi = None, 0
        for cid, times, offsets in index:
            if not len(times):
                continue
            entries = np.empty((len(times), 2), dtype="<u8")
            entries[:, 0] = times
            np.add(offsets, base, out=entries[:, 1], casting="unsafe")
            self.index.setdefault(cid, []).append(entries.tobytes())
            self.counts[cid] += len(times)
            self.message_count += len(times)
            lo, hi = int(times[0]), int(times[-1])
            t_lo = lo if t_lo is None else min(t_lo, lo)
            t_hi = max(t_hi, hi)
        if t_lo is not None:
            if self.c_min is None or t_lo < self.c_min:
                self.c_min = t_lo
            self.c_max = max(self.c_max, t_hi)
        if self.parts_len >= self.chunk_size:
            self._flush_chunk()

    def _flush_chunk(self):
        if not self.index and not self.buf and not self.parts:
            return
        job = (self.parts + [self.buf], self.index, self.c_min or 0, self.c_max)
        self._reset_chunk()
        self._write_chunk(*job)

    def _write_chunk(self, parts, index, start, end):
        """Compress and write a chunk and its MessageIndex records, in one write."""
        parts = [p for p in parts if len(p)]
        raw = parts[0] if len(parts) == 1 else b"".join(parts)  # most chunks are one block: no copy
        comp = self._compress(raw)
        crc = 0 if self.compression else zlib.crc32(raw) & 0xFFFFFFFF
        body = (struct.pack("<QQQI", start, end, len(raw), crc) + _str(self.compression)
                + struct.pack("<Q", len(comp)) + comp)
        chunk_start = self.pos
        chunk = _record(OP_CHUNK, body)
        records = [chunk]
        at = chunk_start + len(chunk)
        offsets = []
        for cid, entries in sorted(index.items()):
            offsets.append((cid, at))
            payload = b"".join(entries)
            records.append(_record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(payload)) + payload))
            at += len(records[-1])
        index_len = at - chunk_start - len(chunk)
        self._write(b"".join(records))  # one write per chunk
        offs = b"".join(struct.pack("<HQ", cid, o) for cid, o in offsets)
        self.chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack("<QQQQ", start, end, chunk_start, len(chunk))
                                          + struct.pack("<I", len(offs)) + offs
                                          + struct.pack("<Q", index_len) + _str(self.compression)
                                          + struct.pack("<QQ", len(comp), len(raw))))
        if index:
            self.t_min = start if self.t_min is None else min(self.t_min, start)
            self.t_max = max(self.t_max, end)
        self.f.flush()

    # ---- attachments, metadata, the end ---------------------------------------------
    def add_attachment(self, log_time: int, create_time: int, name: str, media_type: str, data: bytes):
        """An attachment record (with its CRC)."""
        self._flush_chunk()
        head = struct.pack("<QQ", log_time, create_time) + _str(name) + _str(media_type)
        body = head + struct.pack("<Q", len(data)) + data
        crc = zlib.crc32(body) & 0xFFFFFFFF
        offset = self.pos
        rec = _record(OP_ATTACHMENT, body + struct.pack("<I", crc))
        self._write(rec)
        self.attachment_indexes.append(_record(OP_ATTACHMENT_INDEX, struct.pack("<QQQQQ", offset, len(rec), log_time,
                                                                                 create_time, len(data))
                                               + _str(name) + _str(media_type)))

    def add_metadata(self, name: str, data: dict[str, str]):
        """A metadata record: a name and string pairs."""
        self._flush_chunk()
        offset = self.pos
        rec = _record(OP_METADATA, _str(name) + _map({k: str(v) for k, v in data.items()}))
        self._write(rec)
        self.metadata_indexes.append(_record(OP_METADATA_INDEX, struct.pack("<QQ", offset, len(rec)) + _str(name)))

    def finish(self):
        """The last chunk, the summary section and the footer: the file is complete."""
        self._flush_chunk()
        self._write(_record(OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self.pos
        groups = []

        def group(op, records):
            if records:
                start = self.pos
                for r in records:
                    self._write(r)
                groups.append((op, start, self.pos - start))

        group(OP_SCHEMA, list(self.schemas.values()))
        group(OP_CHANNEL, list(self.channels.values()))
        counts = b"".join(struct.pack("<HQ", cid, n) for cid, n in sorted(self.counts.items()))
        stats = struct.pack("<QHIIIIQQ", self.message_count, len(self.schemas), len(self.channels),
                            len(self.attachment_indexes), len(self.metadata_indexes), len(self.chunk_indexes),
                            self.t_min or 0, self.t_max) + struct.pack("<I", len(counts)) + counts
        group(OP_STATISTICS, [_record(OP_STATISTICS, stats)])
        group(OP_CHUNK_INDEX, self.chunk_indexes)
        group(OP_ATTACHMENT_INDEX, self.attachment_indexes)
        group(OP_METADATA_INDEX, self.metadata_indexes)
        offsets_start = self.pos
        for op, start, length in groups:
            self._write(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, start, length)))
        self._write(_record(OP_FOOTER, struct.pack("<QQI", summary_start, offsets_start, 0)) + MAGIC)
        self.f.flush()
