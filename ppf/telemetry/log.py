"""MCAP flight logs: the writer every ppf process logs through, and the reader replay uses.

Owns the log format. Every record is stamped with **sim time** in integer nanoseconds, passed
by the caller (log_time = publish_time = ``t_ns``); the writer reads a clock only to decide
when to flush, never for a stamp. Topics:

- ``/mavlink/{link}/{in|out}``: the exact MAVLink 2 frame, message_encoding ``mavlink2``, no
  schema. Replay re-sends these bytes unchanged, so sysid, compid, seq and signature survive.
- ``/mavlink/{link}/{in|out}/{MSG_NAME}``: the same frame decoded (pymavlink ``to_dict()``),
  schemaless ``json``, so Foxglove can plot any field.
- ``/mavlink/{link}/{in|out}/raw``: whatever a link delivered that is not one whole MAVLink 2
  frame (a MAVLink 1 frame, a torn frame, garbage), as ``json`` with the bytes in hex and why.
  A log takes any bytes: what a link brings in never makes a writer raise.
- any topic through :meth:`TelemetryLog.json` (controller internals, truth state, events):
  schemaless ``json``.
- any topic through :meth:`TelemetryLog.location`: ``foxglove.LocationFix`` as ``json`` with its
  ``jsonschema`` schema, which Foxglove's Map panel draws as the track.

JSON has no NaN or infinity: they are written as ``null``. Bytes (a char field handed to
pymavlink as bytes) become text the way pymavlink's own ``to_dict`` does it.

Crash safety. python-mcap's chunked ``Writer`` holds the open chunk in memory and writes it only
when it outgrows ``chunk_size`` or on ``flush()``/``finish()``, and the footer comes only from
``finish()``. So after every record this writer checks the injected ``clock`` and, once
``flush_interval_s`` has passed since the last flush, closes the chunk and flushes the file
(``Writer.flush()``, python-mcap >= 1.6). Chunks are also capped at 64 KiB. A process killed with
SIGKILL loses only what it wrote since its last flush: the kernel keeps what was flushed, no
fsync needed (an OS crash or power cut is not covered). With records arriving every ``p``
seconds that is at most the last ``flush_interval_s + p`` of wall time. Measured (a real process
writing every 5 ms, SIGKILLed after 2–2.7 s, 20 runs, default 0.5 s): the newest recovered record
was 0.02–0.50 s older than the kill, median 0.20 s, and every record before it was recovered.
The check runs only when a record is written, so a writer that falls silent keeps its tail in
memory until the next record, :meth:`TelemetryLog.flush` or :meth:`TelemetryLog.close`.

Reading. :func:`read_log` returns every record in file order and says whether the file was
complete. A complete file (footer present) goes through ``mcap.reader.make_reader``; a file whose
writer died has no footer, which that reader refuses, so it is scanned with
``mcap.stream_reader.StreamReader`` and every chunk up to the break is recovered (a chunk torn by
the kill is lost whole: it is compressed and CRC-checked as a unit). The mcap package has no JSON
decoder; JSON records are ``json.loads``-ed here.

Not thread-safe: one writer, used from one thread (or one asyncio loop).
"""

from __future__ import annotations

import json
import math
import numbers
import os
import struct
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from ppf.protocol.topics import mavlink_topic

if not hasattr(Writer, "flush"):
    raise ImportError("telemetry needs mcap >= 1.6 (Writer.flush) to bound what a killed writer loses")

MAVLINK2_ENCODING = "mavlink2"
JSON_ENCODING = "json"
LOCATION_FIX_SCHEMA_NAME = "foxglove.LocationFix"
METADATA_NAME = "ppf"
RAW = "raw"  # the sub-topic of bytes that are not a MAVLink 2 frame
UNKNOWN = "UNKNOWN"  # the sub-topic of decoded messages of ids the dialect does not define

# At the rates ppf logs in flight (a few hundred records/s) the flush interval, not this size,
# closes the chunks. Under a flood (10^5 records/s from a fuzzed link) the size does: the writer
# keeps every chunk's index, with a message index offset per channel, until the file is closed,
# and 64 KiB chunks grew a fuzzed autopilot by ~40 MB in 10^6 frames. 1 MiB keeps that to the
# flush interval's count; a torn chunk still costs at most 0.5 s.
_CHUNK_SIZE_BYTES = 1024 * 1024
# A corrupt length field must not make the recovery scan allocate gigabytes (mcap issue #1220).
_RECORD_SIZE_LIMIT_BYTES = 256 * 1024 * 1024
_MAX_STAMP_NS = 2**64 - 1

# MCAP spec: the magic opens and closes a file; the footer record (opcode, u64 length, two u64
# offsets, u32 crc) sits just before the closing magic.
_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD_BYTES = 1 + 8 + 8 + 8 + 4

# MAVLink 2 framing: STX, 9 more header bytes, payload, 2-byte checksum, 13-byte signature when
# incompat_flags bit 0 is set.
_MAVLINK2_STX = 0xFD
_MAVLINK1_STX = b"\xfe"
_MAVLINK2_HEADER_BYTES = 10
_MAVLINK2_CHECKSUM_BYTES = 2
_MAVLINK2_SIGNATURE_BYTES = 13
_MAVLINK_IFLAG_SIGNED = 0x01

# What a stream cut inside a record raises from the recovery scan: EOF or a short read
# (McapError, struct.error), a truncated compressed chunk (ZstdError), a CRC mismatch or a
# half-written string (ValueError).
_TRUNCATION_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    zstandard.ZstdError,
    ValueError,
    EOFError,
)

# foxglove.LocationFix as Foxglove's JSON schema defines it (github.com/foxglove/schemas,
# schemas/jsonschema/LocationFix.json).
_LOCATION_FIX_SCHEMA: dict[str, Any] = {
    "title": LOCATION_FIX_SCHEMA_NAME,
    "description": "A navigation satellite fix for any Global Navigation Satellite System",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
            },
            "description": "Timestamp of the message",
        },
        "frame_id": {"type": "string", "description": "Frame for the sensor"},
        "latitude": {"type": "number", "description": "Latitude in degrees"},
        "longitude": {"type": "number", "description": "Longitude in degrees"},
        "altitude": {"type": "number", "description": "Altitude in meters"},
        "position_covariance": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 9,
            "maxItems": 9,
            "description": "Position covariance (m^2), ENU tangent plane, row-major",
        },
        "position_covariance_type": {
            "title": "foxglove.PositionCovarianceType",
            "description": "Type of position_covariance",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "APPROXIMATED", "const": 1},
                {"title": "DIAGONAL_KNOWN", "const": 2},
                {"title": "KNOWN", "const": 3},
            ],
        },
    },
}
_LOCATION_FIX_SCHEMA_BYTES = json.dumps(_LOCATION_FIX_SCHEMA).encode()


class TelemetryLog:
    """Writes one MCAP log.

    :param path_or_stream: a file path (parent directories are created; the file is closed by
        :meth:`close`) or a binary stream such as ``io.BytesIO`` (flushed by :meth:`close`, left
        open for its owner).
    :param source: who writes the log (e.g. ``"ppf autopilot"``); goes into the MCAP header's
        library field and the ``ppf`` metadata record.
    :param flush_interval_s: wall time between flushes to the file; bounds what a killed
        process loses (see the module docstring).
    :param clock: monotonic wall clock in seconds, used only for the flush interval.

    Every ``t_ns`` is sim time in integer nanoseconds, not wall time.
    """

    def __init__(
        self,
        path_or_stream: str | os.PathLike[str] | IO[bytes],
        *,
        source: str,
        flush_interval_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(source, str) or not source:
            raise ValueError(f"source must be a non-empty string, got {source!r}")
        if (
            isinstance(flush_interval_s, bool)
            or not isinstance(flush_interval_s, numbers.Real)
            or not math.isfinite(flush_interval_s)
            or flush_interval_s <= 0
        ):
            raise ValueError(f"flush_interval_s must be a finite number > 0, got {flush_interval_s!r}")
        if not callable(clock):
            raise ValueError("clock must be callable")
        if isinstance(path_or_stream, (str, os.PathLike)):
            path = Path(path_or_stream)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed by close()
            self._owns_stream = True
        elif hasattr(path_or_stream, "write"):
            self._stream = path_or_stream
            self._owns_stream = False
        else:
            raise ValueError(f"path_or_stream must be a path or a binary stream, got {path_or_stream!r}")
        self._clock = clock
        self._flush_interval_s = float(flush_interval_s)
        self._channels: dict[str, tuple[int, str, str]] = {}
        self._schema_ids: dict[str, int] = {}
        self._closed = False
        self._writer = Writer(self._stream, chunk_size=_CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"{source} ({LIBRARY_IDENTIFIER})")
        self._writer.add_metadata(
            METADATA_NAME, {"source": source, "timestamps": "sim time, integer nanoseconds"}
        )
        # The header reaches the file now, so a writer killed before its first flush still
        # leaves a file that reads as an (empty) MCAP log.
        self.flush()

    def frame(self, link: str, direction: str, t_ns: int, raw: bytes, msg: Any = None) -> None:
        """Log one MAVLink 2 frame as received or sent on ``link``.

        :param direction: ``"in"`` (received) or ``"out"`` (sent).
        :param raw: the frame's exact bytes, signature included.
        :param msg: the decoded pymavlink message, if the caller has it; adds a JSON record on
            ``/mavlink/{link}/{direction}/{MSG_NAME}``.
        """
        self._check_open()
        stamp = _check_stamp(t_ns)
        topic = mavlink_topic(link, direction)
        if msg is not None and not (hasattr(msg, "to_dict") and hasattr(msg, "get_type")):
            raise ValueError(f"msg must be a decoded pymavlink message, got {type(msg).__name__}")
        reason = _frame_problem(raw)
        if reason is None:
            records = [(topic, MAVLINK2_ENCODING, "", bytes(raw))]
        else:  # not one whole MAVLink 2 frame: kept as bytes, never replayed as a frame
            records = [(mavlink_topic(link, direction, RAW), JSON_ENCODING, "", _raw_record(raw, reason))]
        if msg is not None:
            decoded = _decoded(msg)
            if decoded is not None:
                name = _decoded_topic_name(msg.get_type())
                records.append((mavlink_topic(link, direction, name), JSON_ENCODING, "", decoded))
        # Resolve every channel before writing, so a refused one leaves no half-logged frame.
        channel_ids = [self._channel(topic_, encoding, schema) for topic_, encoding, schema, _ in records]
        for channel_id, (_, _, _, data) in zip(channel_ids, records, strict=True):
            self._writer.add_message(channel_id, log_time=stamp, data=data, publish_time=stamp)
        self._maybe_flush()

    def raw(self, link: str, direction: str, t_ns: int, data: bytes, reason: str) -> None:
        """Log bytes a link delivered that are not a frame pymavlink could use (garbage, a frame
        that failed its CRC or its signature), on ``/mavlink/{link}/{direction}/raw``."""
        self._check_open()
        stamp = _check_stamp(t_ns)
        topic = mavlink_topic(link, direction, RAW)
        channel_id = self._channel(topic, JSON_ENCODING, "")
        payload = _raw_record(data, str(reason))
        self._writer.add_message(channel_id, log_time=stamp, data=payload, publish_time=stamp)
        self._maybe_flush()

    def json(self, topic: str, t_ns: int, data: Mapping[str, Any]) -> None:
        """Log any JSON object (controller internals, truth state, events) on ``topic``."""
        self._check_open()
        stamp = _check_stamp(t_ns)
        _check_topic(topic)
        if not isinstance(data, Mapping):
            raise ValueError(f"data must be a mapping, got {type(data).__name__}")
        payload = _encode_json(data)
        channel_id = self._channel(topic, JSON_ENCODING, "")
        self._writer.add_message(channel_id, log_time=stamp, data=payload, publish_time=stamp)
        self._maybe_flush()

    def location(
        self,
        topic: str,
        t_ns: int,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        *,
        frame_id: str = "",
        position_covariance: tuple[float, ...] | None = None,
        position_covariance_type: int = 0,
    ) -> None:
        """Log a ``foxglove.LocationFix`` (WGS-84 degrees, altitude in metres) on ``topic``.

        :param position_covariance: 9 values (m², ENU, row-major); zeros if not given.
        :param position_covariance_type: 0 unknown, 1 approximated, 2 diagonal known, 3 known.
        """
        self._check_open()
        stamp = _check_stamp(t_ns)
        _check_topic(topic)
        lat = _finite(lat_deg, "lat_deg")
        lon = _finite(lon_deg, "lon_deg")
        alt = _finite(alt_m, "alt_m")
        if not -90.0 <= lat <= 90.0:
            raise ValueError(f"lat_deg must be in [-90, 90], got {lat}")
        if not -180.0 <= lon <= 180.0:
            raise ValueError(f"lon_deg must be in [-180, 180], got {lon}")
        if not isinstance(frame_id, str):
            raise ValueError(f"frame_id must be a string, got {frame_id!r}")
        if position_covariance is None:
            covariance = [0.0] * 9
        elif isinstance(position_covariance, (str, bytes)) or not hasattr(position_covariance, "__iter__"):
            raise ValueError(f"position_covariance must be 9 numbers, got {position_covariance!r}")
        else:
            covariance = [_finite(c, "position_covariance") for c in position_covariance]
            if len(covariance) != 9:
                raise ValueError(f"position_covariance needs 9 values, got {len(covariance)}")
        if position_covariance_type not in (0, 1, 2, 3) or isinstance(position_covariance_type, bool):
            raise ValueError(f"position_covariance_type must be 0..3, got {position_covariance_type!r}")
        fix = {
            "timestamp": {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000},
            "frame_id": frame_id,
            "latitude": lat,
            "longitude": lon,
            "altitude": alt,
            "position_covariance": covariance,
            "position_covariance_type": int(position_covariance_type),
        }
        payload = _encode_json(fix)
        channel_id = self._channel(topic, JSON_ENCODING, LOCATION_FIX_SCHEMA_NAME)
        self._writer.add_message(channel_id, log_time=stamp, data=payload, publish_time=stamp)
        self._maybe_flush()

    def flush(self) -> None:
        """Close the open chunk and push everything written so far to the file."""
        self._check_open()
        self._writer.flush()
        self._last_flush_s = self._clock()

    def close(self) -> None:
        """Write the summary and footer; closes the file if this log opened it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._stream.flush()
        finally:
            if self._owns_stream:
                self._stream.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> TelemetryLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("the telemetry log is closed")

    def _maybe_flush(self) -> None:
        if self._clock() - self._last_flush_s >= self._flush_interval_s:
            self.flush()

    def _channel(self, topic: str, encoding: str, schema_name: str) -> int:
        known = self._channels.get(topic)
        if known is not None:
            channel_id, known_encoding, known_schema = known
            if (known_encoding, known_schema) != (encoding, schema_name):
                raise ValueError(
                    f"topic {topic!r} is already {known_encoding!r}/{known_schema or 'no schema'}, "
                    f"not {encoding!r}/{schema_name or 'no schema'}"
                )
            return channel_id
        schema_id = 0
        if schema_name:
            schema_id = self._schema_ids.get(schema_name, 0)
            if schema_id == 0:
                # Only LocationFix carries a schema; the other JSON channels are schemaless,
                # which the MCAP spec allows for self-describing json.
                schema_id = self._writer.register_schema(
                    name=schema_name, encoding="jsonschema", data=_LOCATION_FIX_SCHEMA_BYTES
                )
                self._schema_ids[schema_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=encoding, schema_id=schema_id
        )
        self._channels[topic] = (channel_id, encoding, schema_name)
        return channel_id


@dataclass(frozen=True)
class LogRecord:
    """One message of a log. ``decoded`` is the parsed JSON on json channels, else None."""

    topic: str
    log_time_ns: int
    message_encoding: str
    schema_name: str
    data: bytes
    decoded: Any = None


@dataclass(frozen=True)
class LogContents:
    """Every record of a log, in file order.

    ``complete`` is False for a file without footer (its writer died); ``stop_reason`` then says
    where the recovery scan stopped. ``source`` is the writer's ``source``, if the log has it.
    """

    records: tuple[LogRecord, ...]
    complete: bool
    source: str | None
    stop_reason: str | None


def read_log(path: str | os.PathLike[str]) -> LogContents:
    """Read a whole log; a truncated one yields every record up to the break, without raising.

    Raises ValueError for a file that is not MCAP at all; errors in a complete file (bad CRC)
    propagate, since they mean corruption rather than a writer that died.
    """
    with open(path, "rb") as f:
        head = f.read(len(_MAGIC))
        if not _MAGIC.startswith(head):
            raise ValueError(f"{os.fspath(path)!r} is not an MCAP file")
        if len(head) < len(_MAGIC):
            return LogContents((), False, None, "file ends inside the opening magic")
        if _has_footer(f):
            f.seek(0)
            return _read_complete(f)
        f.seek(0)
        return _read_truncated(f)


def load_log(path: str | os.PathLike[str]) -> LogContents:
    """:func:`read_log` for a file a user named: every failure is one ValueError naming it."""
    try:
        return read_log(path)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a directory, not an MCAP log") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except (McapError, struct.error, zstandard.ZstdError, EOFError) as exc:
        raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc})") from None
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if str(path) in text else f"{path}: {text}") from None


def mavlink_frames(
    path: str | os.PathLike[str], link: str | None = None, direction: str | None = None
) -> Iterator[tuple[int, bytes]]:
    """Yield ``(t_ns, raw frame)`` of the logged MAVLink frames in file order, for replay.

    ``link`` and ``direction`` (``"in"``/``"out"``) filter; None takes all.
    """
    if direction not in (None, "in", "out"):
        raise ValueError(f"direction must be None, 'in' or 'out', got {direction!r}")
    if link is not None:
        mavlink_topic(link, "in")
    for record in read_log(path).records:
        if record.message_encoding != MAVLINK2_ENCODING:
            continue
        parts = record.topic.split("/")
        if len(parts) != 4 or parts[1] != "mavlink":
            continue
        if (link is None or parts[2] == link) and (direction is None or parts[3] == direction):
            yield record.log_time_ns, record.data


def _has_footer(f: IO[bytes]) -> bool:
    size = f.seek(0, os.SEEK_END)
    tail_bytes = _FOOTER_RECORD_BYTES + len(_MAGIC)
    if size < len(_MAGIC) + tail_bytes:
        return False
    f.seek(-tail_bytes, os.SEEK_END)
    tail = f.read(tail_bytes)
    opcode, length = struct.unpack_from("<BQ", tail)
    return opcode == Opcode.FOOTER and length == _FOOTER_RECORD_BYTES - 9 and tail.endswith(_MAGIC)


def _read_complete(f: IO[bytes]) -> LogContents:
    reader = make_reader(f, validate_crcs=True)
    source = None
    for metadata in reader.iter_metadata():
        if metadata.name == METADATA_NAME:
            source = metadata.metadata.get("source")
    records = tuple(
        _record(channel, schema, message)
        for schema, channel, message in reader.iter_messages(log_time_order=False)
    )
    return LogContents(records, True, source, None)


def _read_truncated(f: IO[bytes]) -> LogContents:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    records: list[LogRecord] = []
    source = None
    stop_reason = None
    try:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=_RECORD_SIZE_LIMIT_BYTES)
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                source = record.metadata.get("source")
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    stop_reason = f"message on unknown channel {record.channel_id}"
                    break
                records.append(_record(channel, schemas.get(channel.schema_id), record))
    except _TRUNCATION_ERRORS as exc:
        kind = type(exc)
        name = (
            kind.__qualname__ if kind.__module__ == "builtins" else f"{kind.__module__}.{kind.__qualname__}"
        )
        stop_reason = f"{name}: {exc}" if str(exc) else name
    # The scan ends cleanly only past a footer and the closing magic: then the file was whole.
    return LogContents(tuple(records), stop_reason is None, source, stop_reason)


def _record(channel: Channel, schema: Schema | None, message: Message) -> LogRecord:
    data = bytes(message.data)
    decoded = json.loads(data) if channel.message_encoding == JSON_ENCODING else None
    return LogRecord(
        topic=channel.topic,
        log_time_ns=message.log_time,
        message_encoding=channel.message_encoding,
        schema_name=schema.name if schema is not None else "",
        data=data,
        decoded=decoded,
    )


def _check_stamp(t_ns: object) -> int:
    # numpy integers are Integral but not int; bool is an int but never a stamp.
    if isinstance(t_ns, bool) or not isinstance(t_ns, numbers.Integral):
        raise ValueError(f"t_ns must be an integer number of sim-time nanoseconds, got {t_ns!r}")
    stamp = int(t_ns)
    if not 0 <= stamp <= _MAX_STAMP_NS:
        raise ValueError(f"t_ns must be in [0, 2**64), got {stamp}")
    return stamp


def _check_topic(topic: object) -> None:
    if not isinstance(topic, str) or not topic:
        raise ValueError(f"topic must be a non-empty string, got {topic!r}")


def _frame_problem(raw: object) -> str | None:
    """Why ``raw`` is not one whole MAVLink 2 frame, or None. Replay sends each frame record
    as one frame, so a partial or doubled frame must not go on a frame topic."""
    if not isinstance(raw, (bytes, bytearray, memoryview)):
        raise ValueError(f"raw must be bytes, got {type(raw).__name__}")
    frame = bytes(raw)
    if frame[:1] == _MAVLINK1_STX:
        return "a MAVLink 1 frame"
    if len(frame) < _MAVLINK2_HEADER_BYTES + _MAVLINK2_CHECKSUM_BYTES or frame[0] != _MAVLINK2_STX:
        return "not a MAVLink 2 frame (it must start with 0xFD)"
    expected = _MAVLINK2_HEADER_BYTES + frame[1] + _MAVLINK2_CHECKSUM_BYTES
    if frame[2] & _MAVLINK_IFLAG_SIGNED:
        expected += _MAVLINK2_SIGNATURE_BYTES
    if len(frame) != expected:
        return f"{len(frame)} bytes, but the header announces a {expected}-byte frame"
    return None


def _raw_record(data: object, reason: str) -> bytes:
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else repr(data).encode()
    return _encode_json({"length": len(raw), "hex": raw.hex(), "reason": reason})


def _decoded_topic_name(kind: str) -> str:
    """The decoded record's topic name: the message's, but one ``UNKNOWN`` for every id the
    dialect lacks (its record keeps the id). A channel per unknown id would let a stream of
    hostile ids (24 bits of them) grow the writer's channel table without end."""
    return UNKNOWN if kind.startswith("UNKNOWN_") else kind


def _decoded(msg: Any) -> bytes | None:
    """A received message as JSON; None if pymavlink cannot even describe it (the frame record
    keeps its bytes)."""
    try:
        return _encode_json(msg.to_dict())
    except Exception:  # whatever a hostile frame makes to_dict raise: the bytes are logged anyway
        return None


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _encode_json(data: Any) -> bytes:
    # Fast path: plain JSON data (nearly every record) is dumped directly; only data json
    # refuses (NaN, bytes, numpy values, odd keys) pays for the sanitising walk.
    try:
        return json.dumps(data, allow_nan=False, separators=(",", ":")).encode()
    except (TypeError, ValueError):
        return json.dumps(_json_safe(data), allow_nan=False, separators=(",", ":")).encode()


def _json_safe(value: Any) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        as_float = float(value)
        return as_float if math.isfinite(as_float) else None
    if isinstance(value, (bytes, bytearray, memoryview)):
        # The rule pymavlink's to_dict applies to a char field held as bytes.
        return bytes(value).decode(errors="backslashreplace").rstrip("\x00")
    if isinstance(value, Mapping):
        safe = {}
        for key, item in value.items():
            if isinstance(key, bool) or not isinstance(key, (str, int)):
                raise ValueError(f"JSON object keys must be strings or ints, got {key!r}")
            safe[str(key)] = _json_safe(item)
        return safe
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    if hasattr(value, "tolist"):
        # numpy arrays and scalars
        return _json_safe(value.tolist())
    raise ValueError(f"cannot log a {type(value).__name__} as JSON")
