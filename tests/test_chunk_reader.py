"""The log reader's own parse of a Chunk's records (logreader._scan_chunk, which reads Messages
straight from the buffer) against the mcap package's `breakup_chunk` (the second implementation):
the same schemas, channels, counts and message bytes on mocosim's logs and on a ROS 2 bag of another
writer, compressed or not; on chunks with bytes flipped or cut, the same records or both refusing;
a CRC that fails, a record past the chunk's end and a too-short message refused before any of the
chunk's records count."""
from __future__ import annotations

import io
import random
import struct
import zlib
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from bags import simulate, write_bag
from conftest import recorded_log
from mocosim.pipeline.log import logreader

MCAP = SimpleNamespace(Schema=Schema, Channel=Channel, ReadDataStream=ReadDataStream, breakup_chunk=breakup_chunk,
                       CRCValidationError=CRCValidationError)
REFUSED = (McapError, struct.error, ValueError, EOFError, UnicodeDecodeError, OverflowError, zstandard.ZstdError)


def _scan():
    return logreader._Scan(None, Schema, Channel, Message, Attachment, Metadata, (DataEnd, Footer))


def _state(scan) -> tuple:
    return (scan.schemas, scan.channels, scan.counts, scan.raw, scan.strings)


def _both(path: Path):
    """(fast scan, mcap scan, chunks) of the file's records, each chunk through one reader each."""
    fast, ref, chunks = _scan(), _scan(), []
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(rec, Chunk):
                chunks.append(rec)
                logreader._scan_chunk(rec, fast, MCAP)
                for r in breakup_chunk(rec, validate_crc=True):
                    ref.add(r)
            else:
                fast.add(rec)
                ref.add(rec)
    return fast, ref, chunks


@pytest.fixture(scope="module")
def own_log(tmp_path_factory, cache):
    return recorded_log(tmp_path_factory, cache, "planar2_adaptive_slotine_li.yaml", ["duration=0.2"])


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    t, q, dq, cmd, applied = simulate(duration=0.3)
    return write_bag(tmp_path_factory.mktemp("bag") / "arm.mcap", t, q, dq, cmd, applied, lost=(0.1, 0.12))


def _uncompressed(path: Path, out: Path) -> Path:
    """The same records in a file whose chunks are not compressed (mcap's writer, compression none)."""
    from mcap.writer import CompressionType, Writer

    with open(path, "rb") as f, open(out, "wb") as g:
        w = Writer(g, compression=CompressionType.NONE, chunk_size=4096)
        w.start()
        ids = {}
        for rec in StreamReader(f).records:
            if isinstance(rec, Schema):
                ids[("s", rec.id)] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                ids[("c", rec.id)] = w.register_channel(rec.topic, rec.message_encoding, ids[("s", rec.schema_id)],
                                                        rec.metadata)
            elif isinstance(rec, Message):
                w.add_message(ids[("c", rec.channel_id)], rec.log_time, rec.data, rec.publish_time, rec.sequence)
        w.finish()
    return out


@pytest.mark.parametrize("which", ["own", "bag", "own-uncompressed", "bag-uncompressed"])
def test_the_fast_parse_reads_what_mcap_reads(which, own_log, bag, tmp_path):
    path = own_log if which.startswith("own") else bag
    if which.endswith("uncompressed"):
        path = _uncompressed(path, tmp_path / "plain.mcap")
    fast, ref, chunks = _both(path)
    assert chunks and {c.compression for c in chunks} == ({""} if which.endswith("uncompressed") else {"zstd"})
    assert sum(fast.counts.values()) > 100 and fast.channels
    assert _state(fast) == _state(ref)


def test_read_log_gives_the_signals_mcaps_records_give(own_log, bag):
    """read_log (the fast parse) against a scan of mcap's own records decoded the same way."""
    for path in (own_log, bag):
        ref = _scan()
        with open(path, "rb") as f:
            for rec in StreamReader(f, validate_crcs=True).records:
                ref.add(rec)
        signals = logreader._signals(ref, str(path))
        log = logreader.read_log(path)
        assert set(log.signals) == set(signals) and log.counts == ref.counts and log.strings == ref.strings
        for topic, sig in signals.items():
            np.testing.assert_array_equal(log.signals[topic].t, sig.t)
            for name, values in sig.fields.items():
                np.testing.assert_array_equal(log.signals[topic].fields[name], values)


def _plain_chunk(chunk: Chunk, data: bytes, crc: int = 0) -> Chunk:
    return replace(chunk, compression="", data=data, uncompressed_size=len(data), uncompressed_crc=crc)


def _outcome(chunk: Chunk, channels: dict, use_fast: bool):
    scan = _scan()
    scan.channels = dict(channels)
    try:
        if use_fast:
            logreader._scan_chunk(chunk, scan, MCAP)
        else:
            for r in breakup_chunk(chunk, validate_crc=True):
                scan.add(r)
    except REFUSED:
        return "refused", _state(scan)
    except KeyError:  # a message of a channel not declared (the reader's KeyError: a corrupt log)
        return "refused", _state(scan)
    return "read", _state(scan)


def _overruns(data: bytes) -> bool:
    """The chunk's record headers walked by their lengths (the oracle): whether a record runs past the
    end or a header is cut."""
    pos = 0
    while pos < len(data):
        if pos + 9 > len(data):
            return True
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return pos > len(data)


def test_flipped_and_cut_chunks_read_the_same_or_are_refused_by_both(own_log):
    """400 chunks with bytes flipped in their messages' headers and data, or cut. Where the records'
    lengths walk to the chunk's end, the fast parse reads exactly what mcap reads, or both refuse having
    added the same (a flipped channel id: a message of no channel). Where a record runs past the chunk's
    end (a cut, a flipped length) the fast parse refuses the chunk, as the format says; mcap's parser
    returns the last message with its data cut short instead (its stream read returns what is left), so
    there only the refusal is asserted. A flip that turns a Message's opcode into a Schema's or Channel's
    is not compared: mcap's parsers of those ignore the record's length, the format's rule the fast parse
    follows."""
    fast, _, chunks = _both(own_log)
    chunk0 = max(chunks, key=lambda c: c.uncompressed_size)
    data = zstandard.decompress(chunk0.data, chunk0.uncompressed_size)
    messages = _message_starts(data)
    assert len(messages) > 100
    rng = random.Random(7)
    seen = {"read": 0, "refused": 0, "overrun": 0}
    for trial in range(400):
        b = bytearray(data)
        if trial % 4 == 3:
            b = b[:rng.randrange(1, len(b))]
        else:
            for _ in range(rng.randint(1, 3)):
                b[rng.choice(messages) + rng.randrange(0, 40)] ^= 1 << rng.randrange(8)
        overrun = _overruns(bytes(b))
        chunk = _plain_chunk(chunk0, bytes(b))
        fast_outcome = _outcome(chunk, fast.channels, True)
        if overrun:
            assert fast_outcome == ("refused", _state(_with_channels(fast.channels))), trial
            seen["overrun"] += 1
            continue
        if any(b[m] in (0x03, 0x04) for m in messages if m < len(b)):
            continue
        assert fast_outcome == _outcome(chunk, fast.channels, False), trial  # what each read, or where it stopped
        seen[fast_outcome[0]] += 1
    assert min(seen.values()) > 15, seen


def _with_channels(channels):
    s = _scan()
    s.channels = dict(channels)
    return s


def _message_starts(data: bytes) -> list[int]:
    """Where each Message record of a chunk's data starts."""
    out, pos = [], 0
    while pos < len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x05:
            out.append(pos)
        pos += 9 + length
    return out


def test_a_failing_crc_a_record_past_the_end_and_a_short_message_are_refused(own_log):
    fast, _, chunks = _both(own_log)
    data = zstandard.decompress(chunks[0].data, chunks[0].uncompressed_size)
    crc = zlib.crc32(data)
    assert _outcome(_plain_chunk(chunks[0], data, crc), fast.channels, True)[0] == "read"
    with pytest.raises(CRCValidationError):
        logreader._scan_chunk(_plain_chunk(chunks[0], data, crc ^ 1), _with_channels(fast.channels), MCAP)
    cid = next(iter(fast.channels))
    past = struct.pack("<BQ", 0x05, 40) + struct.pack("<HIQQ", cid, 0, 5, 5) + b"x" * 10  # 8 bytes missing
    with pytest.raises(ValueError, match="past the chunk's end"):
        logreader._scan_chunk(_plain_chunk(chunks[0], past), _with_channels(fast.channels), MCAP)
    short = struct.pack("<BQ", 0x05, 21) + b"\0" * 21
    with pytest.raises(ValueError, match="shorter than its header"):
        logreader._scan_chunk(_plain_chunk(chunks[0], short), _with_channels(fast.channels), MCAP)
    exact = struct.pack("<BQ", 0x05, 22) + struct.pack("<HIQQ", cid, 0, 5, 5)  # a message with no data
    scan = _with_channels(fast.channels)
    logreader._scan_chunk(_plain_chunk(chunks[0], exact), scan, MCAP)
    assert list(scan.raw.values()) == [[(5, b"")]] or list(scan.strings.values()) == [[(5, b"")]]


def test_an_unknown_record_in_a_chunk_is_skipped_by_its_length_and_a_schema_keeps_its_extra_bytes_out(own_log):
    """The format's rule: a reader skips records it does not know, and bytes after a record's known
    fields, by the record's length."""
    fast, _, chunks = _both(own_log)
    cid = next(iter(fast.channels))
    schema = Schema(id=99, name="x/msg/Y", encoding="ros2msg", data=b"int32 a")
    body = io.BytesIO()
    from mcap.data_stream import RecordBuilder

    rb = RecordBuilder()
    schema.write(rb)
    raw = rb.end()
    op, length = struct.unpack_from("<BQ", raw, 0)
    extended = struct.pack("<BQ", op, length + 5) + raw[9:] + b"extra"
    body.write(struct.pack("<BQ", 0x7F, 3) + b"abc")  # an unknown opcode
    body.write(extended)
    body.write(struct.pack("<BQ", 0x05, 25) + struct.pack("<HIQQ", cid, 1, 7, 7) + b"abc")
    scan = _with_channels(fast.channels)
    logreader._scan_chunk(_plain_chunk(chunks[0], body.getvalue()), scan, MCAP)
    assert scan.schemas[99] == "x/msg/Y"
    topic = fast.channels[cid][0]
    assert scan.counts == {topic: 1}


def test_an_lz4_chunk_is_read_by_mcap_and_one_that_does_not_decompress_is_refused(own_log):
    """An lz4 chunk (or any other compression) is mcap's to read: the same records as zstd's; its data
    corrupted, a refusal (ValueError, the log read as cut there), not lz4's RuntimeError (a traceback)."""
    import lz4.frame

    fast, _, chunks = _both(own_log)
    chunk0 = max(chunks, key=lambda c: c.uncompressed_size)
    data = zstandard.decompress(chunk0.data, chunk0.uncompressed_size)
    lz4_chunk = replace(chunk0, compression="lz4", data=lz4.frame.compress(data))
    assert _outcome(lz4_chunk, fast.channels, True) == _outcome(_plain_chunk(chunk0, data), fast.channels, True)
    assert _outcome(lz4_chunk, fast.channels, True)[0] == "read"
    with pytest.raises(ValueError, match="lz4 chunk does not decompress"):
        logreader._scan_chunk(replace(chunk0, compression="lz4"), _with_channels(fast.channels), MCAP)


def _top_level(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of a file's top-level records."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length))
        if op == 0x02:
            break
        pos += 9 + length
    return out


def _with_data_section_crc(data: bytes) -> bytes:
    """The file with its DataEnd's data_section_crc set: the CRC-32 of every byte before DataEnd."""
    pos = next(p for p, op, _ in _top_level(data) if op == 0x0F)
    return data[:pos + 9] + struct.pack("<I", zlib.crc32(data[:pos])) + data[pos + 13:]


@pytest.mark.parametrize("which", ["own", "bag"])
def test_message_indexes_are_read_past_and_still_covered_by_the_data_sections_crc(which, own_log, bag, tmp_path):
    """read_log does not parse MessageIndex records. A byte changed in one: in a file with a data-section
    CRC (mcap's writer, the bag) it fails that CRC as mcap's own reader finds it (the log reads as
    corrupted there); in one without (mocosim's writer leaves DataEnd's CRC 0, its chunks carry theirs)
    both readers read the same records as from the file unchanged. (The bag's DataEnd is given its CRC
    here: mcap's writers leave it 0 too.)"""
    path = own_log if which == "own" else bag
    data = path.read_bytes()
    if which == "bag":  # (mcap's writers leave it 0 too: the CRC of the data section written into DataEnd)
        data, path = _with_data_section_crc(data), tmp_path / "bag-with-crc.mcap"
        path.write_bytes(data)
    indexes = [(pos, length) for pos, op, length in _top_level(data) if op == 0x07 and length > 20]
    assert indexes and not logreader.read_log(path).truncated
    with open(path, "rb") as f:
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > 100  # the CRC set right: it holds
    pos, length = indexes[len(indexes) // 2]
    bad = bytearray(data)
    bad[pos + 9 + length - 3] ^= 0x10  # inside an index entry's offset
    edited = tmp_path / "edited.mcap"
    edited.write_bytes(bytes(bad))
    with open(edited, "rb") as f:
        data_end = [r for r in StreamReader(f).records if isinstance(r, DataEnd)][0]
    assert (data_end.data_section_crc != 0) == (which == "bag")
    if which == "bag":
        with pytest.raises(CRCValidationError), open(edited, "rb") as f:
            for _ in StreamReader(f, validate_crcs=True).records:
                pass
        log = logreader.read_log(edited, allow_corrupt=True)
        assert log.truncated and any("CRC" in c for c in log.corrupted)
    else:
        log, clean = logreader.read_log(edited), logreader.read_log(path)
        assert not log.truncated and log.counts == clean.counts and set(log.signals) == set(clean.signals)


def test_a_channels_messages_are_kept_end_to_end_and_read_back_as_pairs():
    m = logreader._Messages()
    for t, data in ((5, b"abc"), (7, b""), (9, memoryview(b"xyz12")[1:4])):
        m.append(t, data)
    assert len(m) == 3 and list(m) == [(5, b"abc"), (7, b""), (9, b"yz1")] and m == [(5, b"abc"), (7, b""), (9, b"yz1")]
    assert m[-1] == (9, b"yz1") and m[1] == (7, b"") and list(m.sizes()) == [3, 0, 3]
    with pytest.raises(IndexError):
        m[3]
