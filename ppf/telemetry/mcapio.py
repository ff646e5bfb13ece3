"""Standard MCAP bytes, written lean and read by their indexes: the layer under ppf's logs.

Owns MCAP's records as bytes (the MCAP format, major version 0), for :mod:`.log`, which owns
what ppf puts in them. Nothing here knows about MAVLink or topics.

- :class:`McapWriter`: a chunked writer. A message costs one ``struct.pack`` and two appends
  to the open chunk, and its place in a per-channel message index (an ``array``, written as
  the Message Index record's bytes as they are). Closing a chunk compresses it (zstd) and
  writes the Chunk record and its Message Index records; :meth:`McapWriter.finish` writes Data
  End, the summary (schemas, channels, statistics, chunk indexes, metadata indexes), the
  summary offsets and the footer, with the CRCs the format defines. Schema and Channel records
  also go into the chunk before their first message, so a file without a summary (its writer
  was killed) still says what its messages are. The python ``mcap`` package reads these files
  (the tests check it, CRCs included).
- :class:`McapReader`: a reader for a file's bytes. With a footer it reads the summary and
  then only the chunks, and within them only the messages, of the channels asked for: a chunk
  is decompressed (and CRC-checked) once, and a channel's messages are located by the chunk's
  Message Index record, read with numpy. Without a footer (or without a summary) it scans the
  records from the start, decompresses each chunk and walks its records, and stops at the
  first record that is cut short or fails its CRC: everything before it is recovered, a chunk
  torn by a kill is lost whole.

Messages come out as :class:`Segment` objects — one per chunk, in file order — holding the
chunk's records and numpy arrays of the channel, log time and offset of each message asked
for, in the order they were written.
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import IO

import numpy as np
import zstandard
from mcap.exceptions import McapError

try:  # lz4 chunks are standard too, and some writers make them
    import lz4.frame as _lz4_frame
except ImportError:  # pragma: no cover - lz4 comes with mcap
    _lz4_frame = None

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

_OPCODE_NAMES = {
    0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message", 0x06: "Chunk",
    0x07: "Message Index", 0x08: "Chunk Index", 0x09: "Attachment", 0x0A: "Attachment Index",
    0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "Metadata Index", 0x0E: "Summary Offset",
    0x0F: "Data End",
}  # fmt: skip

# A Message record: opcode, record length, channel id, sequence, log time, publish time, data.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
MESSAGE_HEAD_BYTES = _MESSAGE_HEAD.size  # 31: the message's data starts this far into its record
_MESSAGE_FIELDS_BYTES = MESSAGE_HEAD_BYTES - 9  # 22: what a Message record's length counts besides data
_RECORD_HEAD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")  # message start, end, uncompressed size, uncompressed crc
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, byte length of the pairs
_FOOTER_BYTES = 9 + 8 + 8 + 4
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_LITTLE_ENDIAN = sys.byteorder == "little"
_NO_TIME = 2**64 - 1


def _string(text: str) -> bytes:
    raw = text.encode()
    return _U32.pack(len(raw)) + raw


def _string_map(items: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in items.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


@dataclass(frozen=True)
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: Mapping[str, str] = field(default_factory=dict)


class McapWriter:
    """A chunked MCAP writer on a binary stream (not closed here).

    :param library: the Header's library field.
    :param chunk_size: a chunk is closed once its records pass this many bytes.
    """

    def __init__(
        self, stream: IO[bytes], *, library: str, profile: str = "", chunk_size: int = 1 << 20
    ) -> None:
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self._pos = 0
        self._data_crc = 0
        self._chunk = bytearray()
        self._index: dict[int, array] = {}
        self._chunk_start = _NO_TIME
        self._chunk_end = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._channel_ids: list[int] = []
        self._counts: dict[int, int] = {}
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._message_start = _NO_TIME
        self._message_end = 0
        self._zstd = zstandard.ZstdCompressor()
        self._finished = False
        self._write(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))

    # -- the hot path

    def add_message(self, channel_id: int, log_time: int, data: bytes | bytearray | memoryview) -> None:
        """One message (log time = publish time, sequence 0) into the open chunk."""
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        index.append(log_time)
        index.append(len(chunk))
        chunk += _MESSAGE_HEAD.pack(
            OP_MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel_id, 0, log_time, log_time
        )
        chunk += data
        if log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        if len(chunk) > self._chunk_size:
            self._close_chunk()

    # -- definitions

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """A Schema record (ids from 1), in the open chunk and the summary."""
        record = _record(
            OP_SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding) + _U32.pack(len(data)) + data
        )
        self._schemas.append(record)
        self._chunk += record

    def add_channel(
        self, channel_id: int, topic: str, message_encoding: str, schema_id: int = 0,
        metadata: Mapping[str, str] | None = None,
    ) -> None:  # fmt: skip
        """A Channel record, in the open chunk (before its first message) and the summary."""
        body = _U16.pack(channel_id) + _U16.pack(schema_id) + _string(topic) + _string(message_encoding)
        record = _record(OP_CHANNEL, body + _string_map(metadata or {}))
        self._channels.append(record)
        self._channel_ids.append(channel_id)
        self._chunk += record

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """A Metadata record, written to the file at once (outside any chunk)."""
        record = _record(OP_METADATA, _string(name) + _string_map(metadata))
        self._metadata_indexes.append(
            _record(OP_METADATA_INDEX, _U64.pack(self._pos) + _U64.pack(len(record)) + _string(name))
        )
        self._write(record)

    # -- chunks, flushing, the end

    def flush(self) -> None:
        """Close the open chunk (if it has a message) and flush the stream."""
        self._close_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Data End, summary, summary offsets, footer and the closing magic. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._close_chunk()
        self._write(_record(OP_DATA_END, _U32.pack(self._data_crc)))
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas)),
            (OP_CHANNEL, b"".join(self._channels)),
            (OP_STATISTICS, self._statistics()),
            (OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (OP_METADATA_INDEX, b"".join(self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets = bytearray()
        for opcode, group in groups:
            if group:
                offsets += _record(
                    OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, summary_start + len(summary), len(group))
                )
                summary += group
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer_fields = (
            _RECORD_HEAD.pack(OP_FOOTER, 20) + _U64.pack(summary_start) + _U64.pack(summary_offset_start)
        )
        crc = zlib.crc32(footer_fields, zlib.crc32(summary))
        self._stream.write(bytes(summary) + footer_fields + _U32.pack(crc) + MAGIC)
        self._stream.flush()

    def _statistics(self) -> bytes:
        counts = b"".join(_U16.pack(cid) + _U64.pack(n) for cid, n in self._counts.items())
        start = 0 if self._message_start == _NO_TIME else self._message_start
        body = struct.pack(
            "<QHIIIIQQ",
            sum(self._counts.values()),
            len(self._schemas),
            len(self._channels),
            0,  # attachments
            len(self._metadata_indexes),
            len(self._chunk_indexes),
            start,
            self._message_end,
        )
        return _record(OP_STATISTICS, body + _U32.pack(len(counts)) + counts)

    def _close_chunk(self) -> None:
        if not self._index:
            return  # no message yet: definitions stay in the open chunk, as python-mcap does
        records = self._chunk
        compressed = self._zstd.compress(records)
        start, end = self._chunk_start, self._chunk_end
        body_head = _CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records)) + _string("zstd")
        body_head += _U64.pack(len(compressed))
        chunk_offset = self._pos
        head = _RECORD_HEAD.pack(OP_CHUNK, len(body_head) + len(compressed)) + body_head
        parts = [head, compressed]
        position = chunk_offset + len(head) + len(compressed)
        index_start = position
        offsets = bytearray()
        for channel_id, index in self._index.items():
            if not _LITTLE_ENDIAN:  # pragma: no cover - the records are little-endian
                index.byteswap()
            pairs = index.tobytes()
            record = (
                _MESSAGE_INDEX_HEAD.pack(OP_MESSAGE_INDEX, 6 + len(pairs), channel_id, len(pairs)) + pairs
            )
            offsets += _U16.pack(channel_id) + _U64.pack(position)
            parts.append(record)
            position += len(record)
            self._counts[channel_id] = self._counts.get(channel_id, 0) + len(index) // 2
        self._write(b"".join(parts))
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                struct.pack("<QQQQ", start, end, chunk_offset, len(head) + len(compressed))
                + _U32.pack(len(offsets)) + bytes(offsets) + _U64.pack(position - index_start)
                + _string("zstd") + _U64.pack(len(compressed)) + _U64.pack(len(records)),
            )
        )  # fmt: skip
        self._message_start = min(self._message_start, start)
        self._message_end = max(self._message_end, end)
        self._chunk = bytearray()
        self._index = {}
        self._chunk_start, self._chunk_end = _NO_TIME, 0

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._pos += len(data)


# ---- reading -----------------------------------------------------------------------------------


@dataclass
class Segment:
    """The messages asked for in one chunk (or run of unchunked records), in file order.

    ``records`` holds the records; message ``i`` is the Message record at ``offset[i]`` in it,
    on ``channel[i]``, stamped ``log_time[i]``. :meth:`bounds` gives where each one's data is.
    """

    records: bytes
    channel: np.ndarray  # uint16
    log_time: np.ndarray  # uint64
    offset: np.ndarray  # int64

    def __len__(self) -> int:
        return len(self.offset)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(start, end) of each message's data in ``records``, as int64 arrays."""
        if not len(self.offset):
            empty = np.zeros(0, np.int64)
            return empty, empty
        u8 = np.frombuffer(self.records, np.uint8)
        lengths = _u64_at(u8, self.offset + 1)
        start = self.offset + MESSAGE_HEAD_BYTES
        return start, self.offset + 9 + lengths.astype(np.int64)

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """``(channel id, log time, data)`` of each message, in order."""
        starts, ends = self.bounds()
        records = self.records
        channels, times = self.channel.tolist(), self.log_time.tolist()
        for cid, t, s, e in zip(channels, times, starts.tolist(), ends.tolist(), strict=True):
            yield cid, t, records[s:e]

    def select(self, keep: np.ndarray) -> Segment:
        return Segment(self.records, self.channel[keep], self.log_time[keep], self.offset[keep])


def _u64_at(u8: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The little-endian u64 at each byte offset ``at`` of ``u8``."""
    return u8[at[:, None] + np.arange(8)].copy().view("<u8").ravel()


def _u16_at(u8: np.ndarray, at: np.ndarray) -> np.ndarray:
    return u8[at[:, None] + np.arange(2)].copy().view("<u2").ravel()


@dataclass
class _Chunk:
    at: int  # file offset of the Chunk record
    index_offsets: dict[int, int] | None  # channel id → file offset of its Message Index record
    walked: Segment | None = None  # scan mode: every message, found by walking the records


class McapReader:
    """Reads an MCAP file's bytes (see the module docstring).

    ``complete`` is True when the footer and summary were read; ``stop_reason`` says where a
    scan of a file without them stopped. Errors in a complete file (a bad CRC, an index that
    does not match its chunk) raise McapError.
    """

    def __init__(self, data: bytes) -> None:
        self._data = data
        self._view = memoryview(data)
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.library: str | None = None
        self.message_counts: dict[int, int] | None = None
        self.complete = False
        self.stop_reason: str | None = None
        self._chunks: list[_Chunk] = []
        self._loose: list[
            tuple[int, int, int, int]
        ] = []  # unchunked messages: (after chunk k, cid, t, offset)
        self._zstd = zstandard.ZstdDecompressor()
        self._cache: dict[int, bytes] = {}
        if not data.startswith(MAGIC):
            raise McapError("not an MCAP file (no magic)")
        if not self._read_summary():
            self._scan()

    # -- what is in the file

    def segments(self, channel_ids: Iterable[int]) -> list[Segment]:
        """The messages of ``channel_ids``, a segment per chunk that has any, in file order."""
        wanted = np.array(sorted(set(channel_ids)), np.uint16)
        out: list[Segment] = []
        loose = self._loose
        for k, chunk in enumerate(self._chunks):
            if loose:
                out += self._loose_segment(wanted, k)
            if chunk.walked is not None:
                seg = chunk.walked
                if len(seg):
                    keep = np.isin(seg.channel, wanted)
                    if keep.any():
                        out.append(seg.select(keep))
                continue
            present = [cid for cid in wanted.tolist() if cid in chunk.index_offsets]
            if present:
                out.append(self._indexed(k, chunk, present))
        if loose:
            out += self._loose_segment(wanted, len(self._chunks))
        return out

    def _indexed(self, k: int, chunk: _Chunk, channel_ids: list[int]) -> Segment:
        records = self._records(k, chunk)
        parts = []
        for cid in channel_ids:
            at = chunk.index_offsets[cid]
            opcode, length = _RECORD_HEAD.unpack_from(self._data, at)
            record_cid, pairs_length = struct.unpack_from("<HI", self._data, at + 9)
            if opcode != OP_MESSAGE_INDEX or record_cid != cid or pairs_length + 6 > length:
                raise McapError(f"the message index of channel {cid} at byte {at} is not one")
            pairs = np.frombuffer(self._data, "<u8", count=pairs_length // 8, offset=at + 15).reshape(-1, 2)
            parts.append((np.full(len(pairs), cid, np.uint16), pairs[:, 0], pairs[:, 1].astype(np.int64)))
        channel = np.concatenate([p[0] for p in parts])
        log_time = np.concatenate([p[1] for p in parts])
        offset = np.concatenate([p[2] for p in parts])
        order = np.argsort(offset, kind="stable")
        seg = Segment(records, channel[order], log_time[order], offset[order])
        u8 = np.frombuffer(records, np.uint8)
        if len(offset) and (
            offset.max() + MESSAGE_HEAD_BYTES > len(records)
            or not (u8[seg.offset] == OP_MESSAGE).all()
            or not (_u16_at(u8, seg.offset + 9) == seg.channel).all()
        ):
            raise McapError(f"a message index does not match the chunk at byte {chunk.at}")
        return seg

    def _loose_segment(self, wanted: np.ndarray, before_chunk: int) -> list[Segment]:
        picked = [m for m in self._loose if m[0] == before_chunk and m[1] in set(wanted.tolist())]
        if not picked:
            return []
        return [
            Segment(
                self._data,
                np.array([m[1] for m in picked], np.uint16),
                np.array([m[2] for m in picked], np.uint64),
                np.array([m[3] for m in picked], np.int64),
            )
        ]

    def _records(self, k: int, chunk: _Chunk) -> bytes:
        """Chunk ``k``'s records, decompressed and CRC-checked (once: they are kept)."""
        cached = self._cache.get(k)
        if cached is not None:
            return cached
        opcode, length = _RECORD_HEAD.unpack_from(self._data, chunk.at)
        body = self._view[chunk.at + 9 : chunk.at + 9 + length]
        if opcode != OP_CHUNK or len(body) != length:
            raise McapError(f"no whole Chunk record at byte {chunk.at}")
        _start, _end, uncompressed_size, crc = _CHUNK_HEAD.unpack_from(body, 0)
        compression, p = _read_string(body, _CHUNK_HEAD.size)
        (records_length,) = _U64.unpack_from(body, p)
        raw = body[p + 8 : p + 8 + records_length]
        if len(raw) != records_length:
            raise McapError(f"the records of the chunk at byte {chunk.at} run past its end")
        if compression == "zstd":
            records = self._zstd.decompress(raw, max_output_size=uncompressed_size)
        elif compression == "lz4" and _lz4_frame is not None:
            records = _lz4_frame.decompress(raw)
        elif compression == "":
            records = bytes(raw)
        else:
            raise McapError(f"chunk compression {compression!r} is not supported")
        if len(records) != uncompressed_size:
            raise McapError(f"the chunk at byte {chunk.at} does not decompress to its size")
        if crc and zlib.crc32(records) != crc:
            raise McapError(f"the chunk at byte {chunk.at} fails its CRC")
        self._cache[k] = records
        return records

    # -- a complete file: the summary

    def _read_summary(self) -> bool:
        """Read footer and summary; False if the file has none to read (then it is scanned)."""
        data = self._data
        size = len(data)
        if size < 2 * len(MAGIC) + _FOOTER_BYTES or not data.endswith(MAGIC):
            return False
        at = size - len(MAGIC) - _FOOTER_BYTES
        opcode, length = _RECORD_HEAD.unpack_from(data, at)
        if opcode != OP_FOOTER or length != _FOOTER_BYTES - 9:
            return False
        summary_start, summary_offset_start, crc = struct.unpack_from("<QQI", data, at + 9)
        if summary_start == 0:
            self.complete = True  # a whole file without a summary: its records say everything
            self._scan(whole=True)
            return True
        if not len(MAGIC) <= summary_start <= at:
            raise McapError(f"the footer's summary start {summary_start} is outside the file")
        if crc and zlib.crc32(self._view[summary_start : at + 9 + 16]) != crc:
            raise McapError("the summary fails its CRC")
        end = summary_offset_start if summary_offset_start else at
        chunks: list[tuple[int, _Chunk]] = []
        metadata_at: list[int] = []
        for opcode, body in self._walk(summary_start, end, "the summary"):
            if opcode == OP_SCHEMA:
                self._add_schema(body)
            elif opcode == OP_CHANNEL:
                self._add_channel(body)
            elif opcode == OP_CHUNK_INDEX:
                chunks.append(self._chunk_from_index(body))
            elif opcode == OP_METADATA_INDEX:
                metadata_at.append(_U64.unpack_from(body, 0)[0])
            elif opcode == OP_STATISTICS:
                self.message_counts = self._statistics_counts(body)
        known = set(self.channels)
        if any(chunk.index_offsets is None or not set(chunk.index_offsets) <= known for _, chunk in chunks):
            # A summary without the channels (or message indexes) its chunks need: read the records.
            self.schemas, self.channels, self.message_counts = {}, {}, None
            self.complete = True
            self._scan(whole=True)
            return True
        self._chunks = [chunk for _, chunk in sorted(chunks, key=lambda c: c[0])]
        for at_ in metadata_at:
            opcode, length = _RECORD_HEAD.unpack_from(data, at_)
            if opcode == OP_METADATA:
                self._add_metadata(self._view[at_ + 9 : at_ + 9 + length])
        self._header()
        self.complete = True
        return True

    def _header(self) -> None:
        opcode, length = _RECORD_HEAD.unpack_from(self._data, len(MAGIC))
        if opcode == OP_HEADER:
            body = self._view[len(MAGIC) + 9 : len(MAGIC) + 9 + length]
            _, at = _read_string(body, 0)
            self.library, _ = _read_string(body, at)

    @staticmethod
    def _chunk_from_index(body: memoryview) -> tuple[int, _Chunk]:
        chunk_at, _chunk_length, offsets_length = struct.unpack_from("<QQI", body, 16)
        offsets = {}
        for k in range(offsets_length // 10):
            cid, offset = struct.unpack_from("<HQ", body, 36 + 10 * k)
            offsets[cid] = offset
        return chunk_at, _Chunk(chunk_at, offsets)

    @staticmethod
    def _statistics_counts(body: memoryview) -> dict[int, int]:
        # message count u64, schema count u16, four u32 counts, start and end times u64: 42 bytes
        length = _U32.unpack_from(body, 42)[0]
        return {
            cid: n for cid, n in (struct.unpack_from("<HQ", body, 46 + 10 * k) for k in range(length // 10))
        }

    # -- a file without a footer: the scan

    def _scan(self, whole: bool = False) -> None:
        """Read the records from the start; stop at the first one cut short or damaged."""
        data, view = self._data, self._view
        size = len(data)
        at = len(MAGIC)
        self.stop_reason = None
        while True:
            if at + 9 > size:
                self.stop_reason = (
                    f"the file ends at byte {size}, before its footer"
                    if at >= size
                    else f"the file ends inside a record header at byte {at}"
                )
                break
            opcode, length = _RECORD_HEAD.unpack_from(data, at)
            end = at + 9 + length
            if end > size:
                name = _OPCODE_NAMES.get(opcode, f"opcode {opcode:#x}")
                self.stop_reason = (
                    f"the {name} record at byte {at} is cut short ({length} bytes, the file ends at {size})"
                )
                break
            body = view[at + 9 : end]
            try:
                if opcode == OP_CHUNK:
                    self._scan_chunk(at, body)
                elif opcode == OP_SCHEMA:
                    self._add_schema(body)
                elif opcode == OP_CHANNEL:
                    self._add_channel(body)
                elif opcode == OP_MESSAGE:
                    cid, _seq, t = struct.unpack_from("<HIQ", body, 0)
                    if cid not in self.channels:
                        raise McapError(f"message on unknown channel {cid}")
                    self._loose.append((len(self._chunks), cid, t, at))
                elif opcode == OP_METADATA:
                    self._add_metadata(body)
                elif opcode == OP_HEADER:
                    _, p = _read_string(body, 0)
                    self.library, _ = _read_string(body, p)
                elif opcode in (OP_DATA_END, OP_FOOTER):
                    self.stop_reason = (
                        None if whole else "the file ends inside its summary (every message is there)"
                    )
                    break
            except (McapError, struct.error, ValueError, zstandard.ZstdError, RuntimeError) as exc:
                if whole:
                    raise McapError(str(exc)) from None
                self.stop_reason = f"the {_OPCODE_NAMES.get(opcode, 'record')} record at byte {at}: {exc}"
                break
            at = end
        if whole and self.stop_reason is not None:
            raise McapError(self.stop_reason)

    def _scan_chunk(self, at: int, body: memoryview) -> None:
        chunk = _Chunk(at, None)
        k = len(self._chunks)
        records = self._records(k, chunk)
        chunk.walked = self._walk_chunk(records)
        self._chunks.append(chunk)

    def _walk_chunk(self, records: bytes) -> Segment:
        view = memoryview(records)
        channel, log_time, offset = array("H"), array("Q"), array("q")
        at, size = 0, len(records)
        unpack_head, unpack_message = _RECORD_HEAD.unpack_from, struct.Struct("<HIQ").unpack_from
        while at < size:
            if at + 9 > size:
                raise McapError("a record inside the chunk is cut short")
            opcode, length = unpack_head(records, at)
            end = at + 9 + length
            if end > size:
                raise McapError("a record inside the chunk runs past its end")
            if opcode == OP_MESSAGE:
                cid, _seq, t = unpack_message(records, at + 9)
                if cid not in self.channels:
                    raise McapError(f"message on unknown channel {cid}")
                channel.append(cid)
                log_time.append(t)
                offset.append(at)
            elif opcode == OP_SCHEMA:
                self._add_schema(view[at + 9 : end])
            elif opcode == OP_CHANNEL:
                self._add_channel(view[at + 9 : end])
            at = end
        return Segment(
            records,
            np.frombuffer(channel, np.uint16) if channel else np.zeros(0, np.uint16),
            np.frombuffer(log_time, np.uint64) if log_time else np.zeros(0, np.uint64),
            np.frombuffer(offset, np.int64) if offset else np.zeros(0, np.int64),
        )

    # -- records both ways share

    def _walk(self, start: int, end: int, what: str):
        at = start
        while at < end:
            if at + 9 > end:
                raise McapError(f"{what} ends inside a record header at byte {at}")
            opcode, length = _RECORD_HEAD.unpack_from(self._data, at)
            if at + 9 + length > end:
                raise McapError(f"a record of {what} at byte {at} runs past its end")
            yield opcode, self._view[at + 9 : at + 9 + length]
            at += 9 + length

    def _add_schema(self, body: memoryview) -> None:
        (sid,) = _U16.unpack_from(body, 0)
        name, p = _read_string(body, 2)
        encoding, p = _read_string(body, p)
        (n,) = _U32.unpack_from(body, p)
        if p + 4 + n > len(body):
            raise McapError("a schema's data runs past its record")
        self.schemas[sid] = SchemaInfo(sid, name, encoding, bytes(body[p + 4 : p + 4 + n]))

    def _add_channel(self, body: memoryview) -> None:
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, p = _read_string(body, 4)
        encoding, p = _read_string(body, p)
        metadata, _ = _read_string_map(body, p)
        self.channels[cid] = ChannelInfo(cid, sid, topic, encoding, metadata)

    def _add_metadata(self, body: memoryview) -> None:
        name, p = _read_string(body, 0)
        values, _ = _read_string_map(body, p)
        self.metadata.append((name, values))


def _read_string(body: memoryview, at: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(body, at)
    end = at + 4 + n
    if end > len(body):
        raise McapError("a string runs past its record")
    return str(body[at + 4 : end], "utf-8"), end


def _read_string_map(body: memoryview, at: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(body, at)
    end = at + 4 + n
    if end > len(body):
        raise McapError("a map runs past its record")
    out: dict[str, str] = {}
    p = at + 4
    while p < end:
        key, p = _read_string(body, p)
        value, p = _read_string(body, p)
        out[key] = value
    return out, end
