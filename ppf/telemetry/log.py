"""MCAP flight logs: the writer every ppf process logs through, and the readers replay uses.

Owns the log format (docs/logs.md is the user's view of it). Time: the caller passes each
record's **sim time** in integer nanoseconds (``t_ns``); the file stamps it at ``log_time =
publish_time = start_epoch_ns + t_ns``, ``start_epoch_ns`` being the Unix time the flight's log
started (the wall clock when it opened, or what the caller gives: ``ppf fly`` gives both
processes one), written in the ``ppf`` metadata record. So Foxglove shows the flight at the
date and time it was flown, and every reader here (:class:`LogFile`, :func:`read_log`, replay,
the plots) subtracts the epoch again: ``LogRecord.log_time_ns`` and ``Columns.t_ns`` are sim
time, and two identical flights give identical records but for their log times. The writer
reads a clock only for the epoch and to decide when to flush, never for a stamp. The file is
standard MCAP (zstd chunks, message indexes, a summary) written by :mod:`.mcapio`; Foxglove
opens it as it is. Every channel has a schema (:mod:`.schemas`). Topics:

- ``/mavlink/{link}/{in|out}``: the exact MAVLink 2 frame, message_encoding ``mavlink2``, the
  ``ros1msg`` schema ``ppf/MavlinkFrame`` that describes its bytes. Replay re-sends these bytes
  unchanged, so sysid, compid, seq and signature survive.
- ``/mavlink/{link}/{in|out}/{MSG_NAME}``: the same frame decoded (pymavlink ``to_dict()``) as
  JSON, schema ``mavlink.{MSG_NAME}``. **Not written in flight**: the readers make these records
  from the frames when a log is read (:func:`read_log`, :class:`LogFile`), and ``ppf replay LOG
  --export OUT.mcap`` (:func:`export_log`) writes a copy of the log with them as ``json``
  channels, for Foxglove to plot any field. Messages of ids the dialect lacks are all
  ``.../UNKNOWN``. The ``ppf`` metadata record says ``mavlink_decoded: on read``; a log without
  it (written before, or exported) carries its decoded channels, and they are read as they are.
- ``/mavlink/{link}/{in|out}/raw``: whatever a link delivered that is not one whole MAVLink 2
  frame (a MAVLink 1 frame, a torn frame, garbage), as ``json`` with the bytes in hex and why.
  A log takes any bytes: what a link brings in never makes a writer raise. Such a frame, when
  the caller has it decoded, also gets its decoded record at once (the reader cannot make it).
- any topic through :meth:`TelemetryLog.json` (controller internals, truth state, events): a
  topic whose first record is flat (names that are ROS 1 field names, values that are numbers,
  booleans, strings or None) is written as a compact ROS 1 message (``ros1`` encoding, a
  ``ros1msg`` schema named ``ppf/...`` from the topic, see :class:`.codec.FlatLayout`), which
  Foxglove decodes and plots like JSON; any other topic as ``json`` with a JSON schema of its
  first record's fields (``ppf....``). A later record that does not fit its topic's layout goes,
  as ``json``, on ``{topic}/json`` (its channel's metadata ``ppf.record_of`` names the topic;
  the readers give its records the topic's name).
- through :meth:`TelemetryLog.location`, :meth:`TelemetryLog.text` and
  :meth:`TelemetryLog.geojson`: ``foxglove.LocationFix`` (the Map panel's track),
  ``foxglove.Log`` (the Log panel's lines) and ``foxglove.GeoJSON`` (shapes on the Map panel), as
  ``json`` with Foxglove's JSON schemas; their ``timestamp`` fields are the record's log time.

JSON has no NaN or infinity: they are written as ``null`` (a ROS 1 record keeps NaN, and reads
back as None). Bytes (a char field handed to pymavlink as bytes) become text the way pymavlink's
own ``to_dict`` does it.

Cost. A frame is one Message record appended to the open chunk (no decoding, no JSON); a flat
record one ``struct.pack``. On the 400 s circle that is about 14 µs of logging a lockstep tick
in each process, where the writer this replaced (every frame also decoded with ``to_dict()`` and
JSON-encoded in flight, every record JSON, python-mcap's ``Writer``) took 150–180 µs, about a
third of the tick; the log is half the size. ``python -m ppf.benchmarks.replay`` measures both
on the same records.

Crash safety. The writer holds the open chunk in memory and writes it only when it outgrows
``_CHUNK_SIZE_BYTES`` or on a flush, and the summary and footer come only from
:meth:`TelemetryLog.close`. So after every record this writer checks the injected ``clock`` and,
once ``flush_interval_s`` has passed since the last flush, closes the chunk and flushes the file.
A process killed with SIGKILL loses only what it wrote since its last flush: the kernel keeps
what was flushed, no fsync needed (an OS crash or power cut is not covered). With records
arriving every ``p`` seconds that is at most the last ``flush_interval_s + p`` of wall time.
Measured (a real process writing every 5 ms, SIGKILLed at a random 2–2.7 s, 20 runs, default
0.5 s): the newest recovered record was 0.01–0.47 s older than the kill, median 0.12 s, and every
record before it was recovered. The check runs only when a record is written, so a writer that falls
silent keeps its tail in memory until the next record, :meth:`TelemetryLog.flush` or
:meth:`TelemetryLog.close`.

Reading. :class:`LogFile` (:func:`open_log`) reads a log by its indexes: the summary says
where each chunk and each channel's message index is, so asking for a topic decompresses only
the chunks that have it and touches only its messages; records are decoded lazily (a
:class:`LogRecord`'s ``decoded`` is made when first asked for), and :meth:`LogFile.columns`
gives a topic's fields as numpy arrays without making a record at all (flat records and MAVLink
messages straight from their bytes). A file whose writer died has no footer: it is scanned from
the start and every chunk up to the break is recovered (a chunk torn by the kill is lost whole:
it is compressed and CRC-checked as a unit). :func:`read_log` returns the records of a whole log
(or of some topics) in file order, the decoded MAVLink records each right after its frame, and
says whether the file was complete.

Not thread-safe: one writer, used from one thread (or one asyncio loop).
"""

from __future__ import annotations

import contextlib
import json
import math
import numbers
import os
import struct
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from mcap.exceptions import McapError

from ppf.protocol.topics import mavlink_topic

from .codec import (
    UNKNOWN,
    FlatLayout,
    encode_json,
    frame_columns,
    frame_fields,
    frame_json,
    frame_message,
    message_id,
)
from .mcapio import MAGIC as _MAGIC
from .mcapio import McapReader, McapWriter, Segment
from .schemas import (
    GEOJSON,
    LOCATION_FIX,
    LOG,
    LOG_LEVELS,
    MAVLINK_FRAME,
    RAW_BYTES,
    ROS1_SCHEMA_ENCODING,
    Schema,
    json_record,
    mavlink_message,
    mavlink_schema_name,
)

MAVLINK2_ENCODING = "mavlink2"
JSON_ENCODING = "json"
ROS1_ENCODING = "ros1"
LOCATION_FIX_SCHEMA_NAME = LOCATION_FIX.name
METADATA_NAME = "ppf"
DECODED_KEY = "mavlink_decoded"  # in the ppf metadata: "on read" (this writer) or "in file"
EPOCH_KEY = "start_epoch_ns"  # in the ppf metadata: the Unix time (ns) of sim time 0
RECORD_OF_KEY = "ppf.record_of"  # channel metadata: the topic a misfit channel's records are of
RAW = "raw"  # the sub-topic of bytes that are not a MAVLink 2 frame
MISFIT = "json"  # the sub-topic of a flat topic's records that do not fit its layout
LIBRARY = "ppf telemetry"

# At the rates ppf logs in flight (a few hundred records/s) the flush interval, not this size,
# closes the chunks. Under a flood (10^5 records/s from a fuzzed link) the size does: the writer
# keeps every chunk's index, with a message index offset per channel, until the file is closed,
# and 64 KiB chunks grew a fuzzed autopilot by ~40 MB in 10^6 frames. 1 MiB keeps that to the
# flush interval's count; a torn chunk still costs at most 0.5 s.
_CHUNK_SIZE_BYTES = 1024 * 1024
_MAX_STAMP_NS = 2**64 - 1
_MAX_EPOCH_NS = 2**63 - 1  # a Unix time in ns: leaves 292 years of sim time below 2**64
_NS_PER_S = 1_000_000_000
_MAX_CHANNEL_ID = 2**16 - 1

# MAVLink 2 framing: STX, 9 more header bytes, payload, 2-byte checksum, 13-byte signature when
# incompat_flags bit 0 is set.
_MAVLINK2_STX = 0xFD
_MAVLINK1_STX = b"\xfe"
_MAVLINK2_HEADER_BYTES = 10
_MAVLINK2_CHECKSUM_BYTES = 2
_MAVLINK2_SIGNATURE_BYTES = 13
_MAVLINK_IFLAG_SIGNED = 0x01
_MAVLINK2_MIN_BYTES = _MAVLINK2_HEADER_BYTES + _MAVLINK2_CHECKSUM_BYTES

_ZERO_COVARIANCE_JSON = encode_json([0.0] * 9)


class TelemetryLog:
    """Writes one MCAP log.

    :param path_or_stream: a file path (parent directories are created; the file is closed by
        :meth:`close`) or a binary stream such as ``io.BytesIO`` (flushed by :meth:`close`, left
        open for its owner).
    :param source: who writes the log (e.g. ``"ppf autopilot"``); goes into the MCAP header's
        library field and the ``ppf`` metadata record, and names the process in its
        foxglove.Log records.
    :param flush_interval_s: wall time between flushes to the file; bounds what a killed
        process loses (see the module docstring).
    :param clock: monotonic wall clock in seconds, used only for the flush interval.
    :param start_epoch_ns: the Unix time in nanoseconds that sim time 0 is stamped as (each
        record's log time is this plus its sim time); None: the wall clock when the log opens.
        Two processes of one flight given the same line up in Foxglove.

    Every ``t_ns`` is sim time in integer nanoseconds, not wall time.
    """

    def __init__(
        self,
        path_or_stream: str | os.PathLike[str] | IO[bytes],
        *,
        source: str,
        flush_interval_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        start_epoch_ns: int | None = None,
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
        epoch = time.time_ns() if start_epoch_ns is None else check_epoch(start_epoch_ns)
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
        self.source = source
        self.start_epoch_ns = epoch
        self._max_stamp_ns = _MAX_STAMP_NS - epoch  # a sim time whose log time still fits a u64
        self._clock = clock
        self._flush_interval_s = float(flush_interval_s)
        self._channels: dict[str, tuple[int, str, str]] = {}  # topic → (id, encoding, schema name)
        self._frame_channels: dict[tuple[str, str], int] = {}  # (link, direction) → frame channel
        self._flat: dict[str, tuple[int, FlatLayout]] = {}  # flat topics: channel and layout
        self._json_topics: set[str] = set()  # topics of ppf records as JSON
        self._schema_ids: dict[tuple[str, bytes], int] = {}
        self._closed = False
        self._writer = McapWriter(self._stream, library=f"{source} ({LIBRARY})", chunk_size=_CHUNK_SIZE_BYTES)
        self._writer.add_metadata(
            METADATA_NAME,
            {
                "source": source,
                "timestamps": "log time = start_epoch_ns + sim time, integer nanoseconds (Unix epoch)",
                EPOCH_KEY: str(epoch),
                "start_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(epoch // _NS_PER_S)),
                DECODED_KEY: "on read",
            },
        )
        # The header reaches the file now, so a writer killed before its first flush still
        # leaves a file that reads as an (empty) MCAP log.
        self.flush()

    def frame(self, link: str, direction: str, t_ns: int, raw: bytes, msg: Any = None) -> None:
        """Log one MAVLink 2 frame as received or sent on ``link``.

        :param direction: ``"in"`` (received) or ``"out"`` (sent).
        :param raw: the frame's exact bytes, signature included.
        :param msg: the decoded pymavlink message, if the caller has it. A whole MAVLink 2
            frame is decoded when the log is read, so it is not needed; for anything else (a
            MAVLink 1 frame) it adds a JSON record on ``/mavlink/{link}/{direction}/{MSG_NAME}``.
        """
        if self._closed:
            raise ValueError("the telemetry log is closed")
        stamp = t_ns if type(t_ns) is int and 0 <= t_ns <= self._max_stamp_ns else self._stamp(t_ns)
        channel_id = self._frame_channels.get((link, direction))
        if channel_id is None:
            channel_id = self._frame_channel(link, direction)
        if msg is not None and not (hasattr(msg, "to_dict") and hasattr(msg, "get_type")):
            raise ValueError(f"msg must be a decoded pymavlink message, got {type(msg).__name__}")
        n = len(raw) if type(raw) in (bytes, bytearray) else -1
        if (
            n >= _MAVLINK2_MIN_BYTES
            and raw[0] == _MAVLINK2_STX
            and n == _MAVLINK2_MIN_BYTES + raw[1] + (_MAVLINK2_SIGNATURE_BYTES if raw[2] & 1 else 0)
        ):
            self._writer.add_message(channel_id, stamp + self.start_epoch_ns, raw)
        else:
            self._other_frame(channel_id, link, direction, stamp, raw, msg)
        if self._clock() - self._last_flush_s >= self._flush_interval_s:
            self.flush()

    def _frame_channel(self, link: str, direction: str) -> int:
        channel_id = self._channel(mavlink_topic(link, direction), MAVLINK2_ENCODING, MAVLINK_FRAME)
        self._frame_channels[(link, direction)] = channel_id
        return channel_id

    def _other_frame(
        self, channel_id: int, link: str, direction: str, stamp: int, raw: Any, msg: Any
    ) -> None:
        """Anything but a whole MAVLink 2 frame as bytes: on the raw topic, never replayed."""
        log_time = stamp + self.start_epoch_ns
        reason = _frame_problem(raw)
        if reason is None:  # a whole frame, in a memoryview
            self._writer.add_message(channel_id, log_time, bytes(raw))
            return
        records = [(self._raw_channel(link, direction), _raw_record(raw, reason))]
        if msg is not None:  # the reader decodes only MAVLink 2 frames: this one is decoded now
            decoded = _decoded(msg)
            if decoded is not None:
                name = _decoded_topic_name(msg.get_type())
                topic = mavlink_topic(link, direction, name)
                records.append((self._channel(topic, JSON_ENCODING, mavlink_message(name)), decoded))
        for channel, data in records:
            self._writer.add_message(channel, log_time, data)

    def _raw_channel(self, link: str, direction: str) -> int:
        return self._channel(mavlink_topic(link, direction, RAW), JSON_ENCODING, RAW_BYTES)

    def raw(self, link: str, direction: str, t_ns: int, data: bytes, reason: str) -> None:
        """Log bytes a link delivered that are not a frame pymavlink could use (garbage, a frame
        that failed its CRC or its signature), on ``/mavlink/{link}/{direction}/raw``."""
        self._check_open()
        stamp = self._stamp(t_ns)
        channel_id = self._raw_channel(link, direction)
        self._writer.add_message(channel_id, stamp + self.start_epoch_ns, _raw_record(data, str(reason)))
        self._maybe_flush()

    def json(self, topic: str, t_ns: int, data: Mapping[str, Any]) -> None:
        """Log a record (controller internals, truth state, events) on ``topic``: flat records
        as compact ROS 1 messages, anything else as JSON (see the module docstring)."""
        if self._closed:
            raise ValueError("the telemetry log is closed")
        stamp = t_ns if type(t_ns) is int and 0 <= t_ns <= self._max_stamp_ns else self._stamp(t_ns)
        flat = self._flat.get(topic)
        if flat is not None:
            payload = flat[1].encode(data)
            if payload is not None:
                self._writer.add_message(flat[0], stamp + self.start_epoch_ns, payload)
                if self._clock() - self._last_flush_s >= self._flush_interval_s:
                    self.flush()
                return
        self._json_record(topic, stamp, data)
        self._maybe_flush()

    def _json_record(self, topic: str, stamp: int, data: Any) -> None:
        _check_topic(topic)
        if not isinstance(data, Mapping):
            raise ValueError(f"data must be a mapping, got {type(data).__name__}")
        if topic in self._flat:  # a record that does not fit its topic's layout
            payload = encode_json(data)
            misfit = f"{topic}/{MISFIT}"
            channel_id = self._json_channel(
                misfit, data, f"records of {topic} that do not fit its ROS 1 layout", {RECORD_OF_KEY: topic}
            )
        elif topic not in self._channels and (layout := FlatLayout.of(data)) is not None:
            schema = Schema(_schema_name(topic, "/"), ROS1_SCHEMA_ENCODING, layout.schema())
            channel_id = self._channel(topic, ROS1_ENCODING, schema)
            self._flat[topic] = (channel_id, layout)
            payload = layout.encode(data)
        else:
            payload = encode_json(data)
            channel_id = self._json_channel(topic, data, f"records of {topic}")
        self._writer.add_message(channel_id, stamp + self.start_epoch_ns, payload)

    def _json_channel(
        self,
        topic: str,
        first: Mapping[str, Any],
        description: str,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """A JSON channel of ppf records; its schema (made once) has the fields of its first."""
        if topic in self._json_topics:
            return self._channels[topic][0]
        schema = json_record(_schema_name(topic, "."), first, description)
        channel_id = self._channel(topic, JSON_ENCODING, schema, metadata)
        self._json_topics.add(topic)
        return channel_id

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
        """Log a ``foxglove.LocationFix`` (WGS-84 degrees, altitude in metres) on ``topic``,
        its timestamp the record's log time.

        :param position_covariance: 9 values (m², ENU, row-major); zeros if not given.
        :param position_covariance_type: 0 unknown, 1 approximated, 2 diagonal known, 3 known.
        """
        self._check_open()
        stamp = self._stamp(t_ns)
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
            covariance = _ZERO_COVARIANCE_JSON
        elif isinstance(position_covariance, (str, bytes)) or not hasattr(position_covariance, "__iter__"):
            raise ValueError(f"position_covariance must be 9 numbers, got {position_covariance!r}")
        else:
            values = [_finite(c, "position_covariance") for c in position_covariance]
            if len(values) != 9:
                raise ValueError(f"position_covariance needs 9 values, got {len(values)}")
            covariance = encode_json(values)
        if position_covariance_type not in (0, 1, 2, 3) or isinstance(position_covariance_type, bool):
            raise ValueError(f"position_covariance_type must be 0..3, got {position_covariance_type!r}")
        log_time = stamp + self.start_epoch_ns
        # The JSON json.dumps would write (finite floats are written as their repr), built directly.
        payload = b'{"timestamp":{"sec":%d,"nsec":%d},"frame_id":%s,"latitude":%r,"longitude":%r,' % (
            log_time // _NS_PER_S, log_time % _NS_PER_S, encode_json(frame_id), lat, lon,
        ) + b'"altitude":%r,"position_covariance":%s,"position_covariance_type":%d}' % (
            alt, covariance, int(position_covariance_type),
        )  # fmt: skip
        channel_id = self._channel(topic, JSON_ENCODING, LOCATION_FIX)
        self._writer.add_message(channel_id, log_time, payload)
        self._maybe_flush()

    def text(self, topic: str, t_ns: int, message: str, level: int = 2, name: str | None = None) -> None:
        """Log a line of text as a ``foxglove.Log`` on ``topic`` (Foxglove's Log panel), its
        timestamp the record's log time.

        :param level: a foxglove.LogLevel, 0 unknown .. 5 fatal (2 info);
            :func:`.schemas.foxglove_level` makes one of a MAV_SEVERITY.
        :param name: the process or node that said it; the log's ``source`` if None.
        """
        self._check_open()
        stamp = self._stamp(t_ns)
        _check_topic(topic)
        if not isinstance(message, str):
            raise ValueError(f"message must be a string, got {type(message).__name__}")
        if isinstance(level, bool) or level not in range(len(LOG_LEVELS)):
            raise ValueError(f"level must be a foxglove.LogLevel 0..{len(LOG_LEVELS) - 1}, got {level!r}")
        who = self.source if name is None else name
        if not isinstance(who, str):
            raise ValueError(f"name must be a string, got {who!r}")
        log_time = stamp + self.start_epoch_ns
        payload = encode_json(
            {
                "timestamp": {"sec": log_time // _NS_PER_S, "nsec": log_time % _NS_PER_S},
                "level": int(level),
                "message": message,
                "name": who,
            }
        )
        self._writer.add_message(self._channel(topic, JSON_ENCODING, LOG), log_time, payload)
        self._maybe_flush()

    def geojson(self, topic: str, t_ns: int, geojson: Mapping[str, Any]) -> None:
        """Log GeoJSON (a FeatureCollection, WGS-84, [longitude, latitude]) as a
        ``foxglove.GeoJSON`` on ``topic`` (Foxglove's Map panel)."""
        self._check_open()
        stamp = self._stamp(t_ns)
        _check_topic(topic)
        if not isinstance(geojson, Mapping) or not isinstance(geojson.get("type"), str):
            raise ValueError("geojson must be a GeoJSON object (a mapping with a 'type')")
        payload = encode_json({"geojson": encode_json(geojson).decode()})
        channel_id = self._channel(topic, JSON_ENCODING, GEOJSON)
        self._writer.add_message(channel_id, stamp + self.start_epoch_ns, payload)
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

    def _stamp(self, t_ns: object) -> int:
        return _check_stamp(t_ns, self._max_stamp_ns)

    def _maybe_flush(self) -> None:
        if self._clock() - self._last_flush_s >= self._flush_interval_s:
            self.flush()

    def _channel(
        self, topic: str, encoding: str, schema: Schema, metadata: Mapping[str, str] | None = None
    ) -> int:
        known = self._channels.get(topic)
        if known is not None:
            channel_id, known_encoding, known_schema = known
            if (known_encoding, known_schema) != (encoding, schema.name):
                raise ValueError(
                    f"topic {topic!r} is already {known_encoding!r}/{known_schema}, "
                    f"not {encoding!r}/{schema.name}"
                )
            return channel_id
        channel_id = len(self._channels) + 1
        if channel_id > _MAX_CHANNEL_ID:
            raise ValueError(f"a log has at most {_MAX_CHANNEL_ID} topics")
        schema_id = _schema_id(self._writer, self._schema_ids, schema)
        self._writer.add_channel(channel_id, topic, encoding, schema_id, metadata)
        self._channels[topic] = (channel_id, encoding, schema.name)
        return channel_id


def _schema_id(writer: McapWriter, known: dict[tuple[str, bytes], int], schema: Schema) -> int:
    """The id of ``schema`` in ``writer``'s file; its Schema record is written the first time."""
    schema_id = known.get((schema.name, schema.data), 0)
    if schema_id == 0:
        schema_id = known[(schema.name, schema.data)] = len(known) + 1
        writer.add_schema(schema_id, schema.name, schema.encoding, schema.data)
    return schema_id


def _schema_name(topic: str, separator: str) -> str:
    """``/autopilot/internals`` → ``ppf/AutopilotInternals`` (a ROS 1 message type name, with
    ``separator`` "/") or ``ppf.AutopilotInternals`` (a JSON schema's, with ".")."""
    words = "".join(c if c.isalnum() else " " for c in topic).split()
    return f"ppf{separator}" + ("".join(w[:1].upper() + w[1:] for w in words) or "Record")


def check_epoch(start_epoch_ns: object) -> int:
    """``start_epoch_ns`` as an int if it is a Unix time in ns (0 ..  2**63 - 1), else ValueError."""
    if isinstance(start_epoch_ns, bool) or not isinstance(start_epoch_ns, numbers.Integral):
        raise ValueError(f"start_epoch_ns must be an integer Unix time in ns, got {start_epoch_ns!r}")
    if not 0 <= start_epoch_ns <= _MAX_EPOCH_NS:
        raise ValueError(f"start_epoch_ns must be in [0, 2**63), got {start_epoch_ns}")
    return int(start_epoch_ns)


# ---- reading ---------------------------------------------------------------------------------------

_UNSET = object()


class LogRecord:
    """One message of a log, stamped ``log_time_ns``: its sim time (the file's log time less
    the log's start epoch). ``decoded`` is the record's value — the parsed JSON on json
    channels, the dict of a flat ROS 1 record, the ``to_dict()`` fields of a decoded MAVLink
    record — else None; it is made when first asked for. A decoded MAVLink record made from a
    frame on reading has its JSON ``data`` made then too."""

    __slots__ = (
        "_data",
        "_decoded",
        "_decoder",
        "_frame",
        "log_time_ns",
        "message_encoding",
        "schema_name",
        "topic",
    )

    def __init__(
        self,
        topic: str,
        log_time_ns: int,
        message_encoding: str,
        schema_name: str,
        data: bytes | None = None,
        decoded: Any = _UNSET,
        *,
        decoder: Callable[[bytes], Any] | None = None,
        frame: bytes | None = None,
    ) -> None:
        self.topic = topic
        self.log_time_ns = log_time_ns
        self.message_encoding = message_encoding
        self.schema_name = schema_name
        self._data = data
        self._decoded = None if decoded is _UNSET and decoder is None and frame is None else decoded
        self._decoder = decoder
        self._frame = frame

    @property
    def data(self) -> bytes:
        if self._data is None:  # a decoded MAVLink record: its JSON
            value = self.decoded
            self._data = b"null" if value is None else encode_json(value)
        return self._data

    @property
    def decoded(self) -> Any:
        value = self._decoded
        if value is _UNSET:
            if self._frame is not None:
                value = self._decoded = frame_fields(self._frame)
            else:
                value = self._decoded = self._decoder(self._data)
        return value

    def _key(self) -> tuple:
        return (self.topic, self.log_time_ns, self.message_encoding, self.schema_name, self.data)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LogRecord) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return (
            f"LogRecord(topic={self.topic!r}, log_time_ns={self.log_time_ns}, "
            f"message_encoding={self.message_encoding!r}, schema_name={self.schema_name!r}, "
            f"data={self.data!r})"
        )


@dataclass(frozen=True)
class LogContents:
    """Records of a log, in file order.

    ``complete`` is False for a file without footer (its writer died); ``stop_reason`` then says
    where the recovery scan stopped. ``source`` is the writer's ``source``, if the log has it;
    ``start_epoch_ns`` the Unix time its sim time 0 is stamped as (0 in a log from before).
    """

    records: tuple[LogRecord, ...]
    complete: bool
    source: str | None
    stop_reason: str | None
    start_epoch_ns: int = 0


@dataclass(frozen=True)
class Columns:
    """A topic's records as columns: ``t_ns`` (sim time, int64) and a numpy array per field
    (a list for text). Missing or null numbers are NaN."""

    t_ns: np.ndarray
    values: Mapping[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_ns)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name in self.values

    def get(self, name: str, default: Any = None) -> Any:
        return self.values.get(name, default)

    @property
    def t_s(self) -> np.ndarray:
        return self.t_ns / 1e9


@dataclass(frozen=True)
class _Channel:
    id: int
    topic: str  # what readers call its records (a misfit channel's: its topic's)
    stored_topic: str
    encoding: str
    schema_name: str
    layout: FlatLayout | None
    decoder: Callable[[bytes], Any] | None
    frames: bool  # a /mavlink/{link}/{dir} frame channel whose messages are decoded on read


def _json_loads(data: bytes) -> Any:
    return json.loads(data)


def _no_value(data: bytes) -> None:
    return None


class LogFile:
    """A ppf log opened for reading by its indexes (see the module docstring).

    Reads the file's bytes once; nothing is decoded until asked for. ``complete``,
    ``stop_reason`` and ``source`` as in :class:`LogContents`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        with open(path, "rb") as f:
            data = f.read()
        if not _MAGIC.startswith(data[: len(_MAGIC)]):
            raise ValueError(f"{os.fspath(path)!r} is not an MCAP file")
        self.source: str | None = None
        self.library: str | None = None
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.start_epoch_ns = 0  # a log from before epoch stamps: its log times are sim times
        self._decode_on_read = False
        self._channels: dict[int, _Channel] = {}
        self._by_topic: dict[str, list[int]] = {}
        if len(data) < len(_MAGIC):
            self._mcap: McapReader | None = None
            self.complete, self.stop_reason = False, "file ends inside the opening magic"
            return
        self._mcap = McapReader(data)
        self.complete, self.stop_reason = self._mcap.complete, self._mcap.stop_reason
        self.library = self._mcap.library
        self.metadata = self._mcap.metadata
        for name, values in self.metadata:
            if name == METADATA_NAME:
                self.source = values.get("source")
                self._decode_on_read = values.get(DECODED_KEY) == "on read"
                if EPOCH_KEY in values:
                    try:
                        self.start_epoch_ns = check_epoch(int(values[EPOCH_KEY]))
                    except ValueError:
                        raise McapError(
                            f"the ppf metadata's {EPOCH_KEY} is no Unix time in ns: {values[EPOCH_KEY]!r}"
                        ) from None
        for cid, info in self._mcap.channels.items():
            schema = self._mcap.schemas.get(info.schema_id)
            layout = None
            decoder: Callable[[bytes], Any] | None = None
            if info.message_encoding == JSON_ENCODING:
                decoder = _json_loads
            elif info.message_encoding == ROS1_ENCODING and schema is not None:
                with contextlib.suppress(ValueError, UnicodeDecodeError):  # not one of ours: no value
                    layout = FlatLayout.from_schema(schema.data.decode())
                decoder = layout.decode if layout is not None else _no_value
            topic = info.metadata.get(RECORD_OF_KEY, info.topic)
            frames = (
                self._decode_on_read
                and info.message_encoding == MAVLINK2_ENCODING
                and info.topic.count("/") == 3
                and info.topic.startswith("/mavlink/")
            )
            self._channels[cid] = _Channel(
                cid, topic, info.topic, info.message_encoding, schema.name if schema else "", layout,
                decoder, frames,
            )  # fmt: skip
            self._by_topic.setdefault(topic, []).append(cid)

    @property
    def topics(self) -> list[str]:
        """The topics stored in the file (the decoded MAVLink ones are made on reading)."""
        return sorted(self._by_topic)

    def _frame_channels_of(self, topic: str) -> list[int]:
        """The frame channels a decoded topic ``/mavlink/{link}/{dir}/{MSG}`` is made from."""
        base, _, name = topic.rpartition("/")
        if not name or name in (RAW, MISFIT):
            return []
        return [cid for cid in self._by_topic.get(base, ()) if self._channels[cid].frames]

    def _segments(self, channel_ids: Iterable[int]) -> list[Segment]:
        """The segments of ``channel_ids``, their log times made sim times again."""
        ids = set(channel_ids)
        if not ids or self._mcap is None:
            return []
        segments = self._mcap.segments(ids)
        epoch = self.start_epoch_ns
        if not epoch:
            return segments
        out = []
        for seg in segments:
            if len(seg) and int(seg.log_time.min()) < epoch:
                raise McapError(f"a record is stamped before the log's {EPOCH_KEY} ({epoch})")
            out.append(Segment(seg.records, seg.channel, seg.log_time - np.uint64(epoch), seg.offset))
        return out

    def iter_records(self, topics: Iterable[str] | None = None) -> Iterator[LogRecord]:
        """The records of ``topics`` (every topic if None) in file order; a frame's decoded
        record right after it."""
        channels = self._channels
        if topics is None:
            emit = set(channels)
            synth: dict[int, set[str] | None] = {cid: None for cid, ch in channels.items() if ch.frames}
        else:
            emit, synth = set(), {}
            for topic in topics:
                emit.update(self._by_topic.get(topic, ()))
                for cid in self._frame_channels_of(topic):
                    names = synth.setdefault(cid, set())
                    if names is not None:
                        names.add(topic.rpartition("/")[2])
        for seg in self._segments(emit | set(synth)):
            for cid, t, data in seg.messages():
                ch = channels[cid]
                if cid in emit:
                    yield LogRecord(
                        ch.topic, t, ch.encoding, ch.schema_name, data, _UNSET, decoder=ch.decoder
                    )
                if cid in synth:
                    names = synth[cid]
                    name = frame_message(data)
                    if names is None or name in names:
                        yield LogRecord(
                            f"{ch.topic}/{name}", t, JSON_ENCODING, mavlink_schema_name(name), None, _UNSET,
                            frame=data,
                        )  # fmt: skip

    def records(self, topics: Iterable[str] | None = None) -> tuple[LogRecord, ...]:
        return tuple(self.iter_records(topics))

    def contents(self, topics: Iterable[str] | None = None) -> LogContents:
        """:class:`LogContents` of ``topics`` (every topic if None)."""
        return LogContents(
            self.records(topics), self.complete, self.source, self.stop_reason, self.start_epoch_ns
        )

    def frames(self, topic: str) -> tuple[np.ndarray, list[bytes]]:
        """``(log times ns, frames)`` of a frame topic such as ``/mavlink/gcs/out``, in file order."""
        ids = [
            cid for cid in self._by_topic.get(topic, ()) if self._channels[cid].encoding == MAVLINK2_ENCODING
        ]
        times, frames = [], []
        for seg in self._segments(ids):
            frames += [data for _, _, data in seg.messages()]
            times.append(seg.log_time)
        return _times(times), frames

    def columns(self, topic: str, names: Sequence[str] | None = None) -> Columns:
        """The records of ``topic`` as columns (only ``names``, if given): a flat topic's and a
        decoded MAVLink topic's straight from their bytes, any other from its decoded records.
        An empty :class:`Columns` if the log has no such records."""
        ids = self._by_topic.get(topic, [])
        if len(ids) == 1 and self._channels[ids[0]].layout is not None:
            layout = self._channels[ids[0]].layout
            times, parts = [], []
            for seg in self._segments(ids):
                starts, ends = seg.bounds()
                if len(starts) and (ends - starts).min() < layout.fixed_bytes:
                    raise McapError(f"{self.path}: a {topic} record is shorter than its layout")
                times.append(seg.log_time)
                parts.append(layout.columns(seg.records, starts, names))
            return Columns(_times(times), _join(parts, layout.names if names is None else names))
        frame_ids = self._frame_channels_of(topic)
        msgid = message_id(topic.rpartition("/")[2])
        if not ids and frame_ids and msgid is not None:
            times, parts = [], []
            for seg in self._segments(frame_ids):
                starts, ends = seg.bounds()
                mask, cols = frame_columns(seg.records, starts, ends, msgid, names)
                times.append(seg.log_time[mask])
                parts.append(cols)
            return Columns(_times(times), _join(parts, None))
        return _columns_of(list(self.iter_records([topic])), names)


def _times(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


def _join(parts: list[dict[str, Any]], names: Sequence[str] | None) -> dict[str, Any]:
    if not parts:
        return {}
    out: dict[str, Any] = {}
    for name in parts[0] if names is None else [n for n in names if n in parts[0]]:
        pieces = [p[name] for p in parts]
        out[name] = (
            [v for piece in pieces for v in piece] if isinstance(pieces[0], list) else np.concatenate(pieces)
        )
    return out


def _columns_of(records: list[LogRecord], names: Sequence[str] | None) -> Columns:
    """Columns from decoded records: numbers (and null) as float arrays, anything else a list."""
    rows = [r.decoded if isinstance(r.decoded, Mapping) else {} for r in records]
    t_ns = np.array([r.log_time_ns for r in records], np.int64)
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(row))
    out: dict[str, Any] = {}
    for key in keys if names is None else [n for n in names if n in keys]:
        values = [row.get(key) for row in rows]
        if all(v is None or (isinstance(v, numbers.Real)) for v in values):
            out[key] = np.array([math.nan if v is None else v for v in values], dtype=float)
        else:
            out[key] = values
    return Columns(t_ns, out)


@contextlib.contextmanager
def _named_errors(path: str | os.PathLike[str]) -> Iterator[None]:
    try:
        yield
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


def open_log(path: str | os.PathLike[str]) -> LogFile:
    """:class:`LogFile` for a file a user named: every failure is one ValueError naming it."""
    with _named_errors(path):
        return LogFile(path)


def read_log(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> LogContents:
    """Read a log's records (``topics`` only, if given; the decoded MAVLink topics are made
    from the frames); a truncated log yields every record up to the break, without raising.

    Raises ValueError for a file that is not MCAP at all; errors in a complete file (bad CRC)
    propagate, since they mean corruption rather than a writer that died.
    """
    return LogFile(path).contents(None if topics is None else list(topics))


def load_log(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> LogContents:
    """:func:`read_log` for a file a user named: every failure is one ValueError naming it."""
    with _named_errors(path):
        return read_log(path, topics)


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
    log = LogFile(path)
    wanted = []
    for topic in log.topics:
        parts = topic.split("/")
        if len(parts) != 4 or parts[1] != "mavlink":
            continue
        if (link is None or parts[2] == link) and (direction is None or parts[3] == direction):
            wanted.append(topic)
    for record in log.iter_records(wanted):
        if record.message_encoding == MAVLINK2_ENCODING:
            yield record.log_time_ns, record.data


def export_log(source: str | os.PathLike[str], out: str | os.PathLike[str]) -> dict[str, Any]:
    """Write a copy of the log ``source`` to ``out`` with every MAVLink frame's decoded record
    on its ``/mavlink/{link}/{dir}/{MSG_NAME}`` json channel, right after the frame: the log
    as Foxglove plots it field by field. Every other record is copied as it is (flat records
    stay ROS 1 messages, which Foxglove reads). A log cut short exports what it recovers.
    Returns the counts; every failure is one ValueError naming the file."""
    log = open_log(source)
    target = Path(out)
    if target.exists() and target.resolve() == log.path.resolve():
        raise ValueError(f"{out}: is the log being exported; write the export elsewhere")
    counts = {"records": 0, "decoded": 0, "complete": log.complete}
    with _named_errors(out):
        target.parent.mkdir(parents=True, exist_ok=True)
        with open(target, "wb") as f:
            writer = McapWriter(
                f, library=f"{log.source or 'ppf'} ({LIBRARY}, exported)", chunk_size=_CHUNK_SIZE_BYTES
            )
            for name, values in log.metadata:
                if name == METADATA_NAME:
                    values = {**values, DECODED_KEY: "in file"}
                writer.add_metadata(name, values)
            mcap = log._mcap
            epoch = log.start_epoch_ns
            new_ids: dict[int, int] = {}  # source channel → export channel
            json_topics: dict[str, int] = {}  # topic → export json channel (decoded records too)
            schema_ids: dict[tuple[str, bytes], int] = {}
            if mcap is not None:
                for cid, info in sorted(mcap.channels.items()):
                    stored = mcap.schemas.get(info.schema_id) if info.schema_id else None
                    schema = (
                        Schema(stored.name, stored.encoding, stored.data)
                        if stored is not None
                        else _schema_for(info.topic, info.message_encoding)
                    )
                    sid = 0 if schema is None else _schema_id(writer, schema_ids, schema)
                    new_ids[cid] = len(new_ids) + 1
                    writer.add_channel(new_ids[cid], info.topic, info.message_encoding, sid, info.metadata)
                    if (
                        info.message_encoding == JSON_ENCODING
                        and _decoded_name(info.topic)
                        and not info.metadata
                    ):
                        json_topics[info.topic] = new_ids[cid]  # a log from before: decoded in flight
            n_channels = len(new_ids)
            for seg in log._segments(new_ids):
                for cid, t, data in seg.messages():
                    writer.add_message(new_ids[cid], t + epoch, data)
                    counts["records"] += 1
                    ch = log._channels[cid]
                    if not ch.frames:
                        continue
                    made = frame_json(data)
                    if made is None:
                        continue
                    name = frame_message(data)
                    topic = f"{ch.topic}/{name}"
                    channel = json_topics.get(topic)
                    if channel is None:
                        n_channels += 1
                        channel = json_topics[topic] = n_channels
                        sid = _schema_id(writer, schema_ids, mavlink_message(name))
                        writer.add_channel(channel, topic, JSON_ENCODING, sid)
                    writer.add_message(channel, t + epoch, made)
                    counts["decoded"] += 1
            writer.finish()
    return counts


def _decoded_name(topic: str) -> str | None:
    """``ATTITUDE`` for a decoded MAVLink topic ``/mavlink/{link}/{dir}/ATTITUDE``, else None."""
    parts = topic.split("/")
    if len(parts) == 5 and parts[1] == "mavlink" and parts[4] and parts[4] not in (RAW, MISFIT):
        return parts[4]
    return None


def _schema_for(topic: str, encoding: str) -> Schema | None:
    """The schema a channel of ``topic`` stored without one (a log from before) is exported
    with; None for an encoding ppf does not write."""
    if encoding == MAVLINK2_ENCODING:
        return MAVLINK_FRAME
    if encoding != JSON_ENCODING:
        return None
    name = _decoded_name(topic)
    if name is not None:
        return mavlink_message(name)
    if topic.endswith(f"/{RAW}"):
        return RAW_BYTES
    return json_record(_schema_name(topic, "."), None, f"records of {topic}")


def _check_stamp(t_ns: object, limit_ns: int = _MAX_STAMP_NS) -> int:
    """``t_ns`` as an int if it is a sim time in [0, ``limit_ns``] (what a u64 log time holds
    after the log's start epoch), else ValueError."""
    # numpy integers are Integral but not int; bool is an int but never a stamp.
    if isinstance(t_ns, bool) or not isinstance(t_ns, numbers.Integral):
        raise ValueError(f"t_ns must be an integer number of sim-time nanoseconds, got {t_ns!r}")
    stamp = int(t_ns)
    if not 0 <= stamp <= limit_ns:
        bound = "2**64)" if limit_ns == _MAX_STAMP_NS else f"{limit_ns}] (2**64 less the start epoch)"
        raise ValueError(f"t_ns must be in [0, {bound}, got {stamp}")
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
    if len(frame) < _MAVLINK2_MIN_BYTES or frame[0] != _MAVLINK2_STX:
        return "not a MAVLink 2 frame (it must start with 0xFD)"
    expected = _MAVLINK2_HEADER_BYTES + frame[1] + _MAVLINK2_CHECKSUM_BYTES
    if frame[2] & _MAVLINK_IFLAG_SIGNED:
        expected += _MAVLINK2_SIGNATURE_BYTES
    if len(frame) != expected:
        return f"{len(frame)} bytes, but the header announces a {expected}-byte frame"
    return None


def _raw_record(data: object, reason: str) -> bytes:
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else repr(data).encode()
    return encode_json({"length": len(raw), "hex": raw.hex(), "reason": reason})


def _decoded_topic_name(kind: str) -> str:
    """The decoded record's topic name: the message's, but one ``UNKNOWN`` for every id the
    dialect lacks (its record keeps the id). A channel per unknown id would let a stream of
    hostile ids (24 bits of them) grow the channel table without end."""
    return UNKNOWN if kind.startswith("UNKNOWN_") else kind


def _decoded(msg: Any) -> bytes | None:
    """A received message as JSON; None if pymavlink cannot even describe it (the frame record
    keeps its bytes)."""
    try:
        return encode_json(msg.to_dict())
    except Exception:  # whatever a hostile frame makes to_dict raise: the bytes are logged anyway
        return None


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)
