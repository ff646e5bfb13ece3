"""Telemetry: ppf's MCAP flight logs (sim-time stamps, raw MAVLink, decoded JSON, Foxglove
schemas) and their replay.

The writer and the reader live in :mod:`ppf.telemetry.log` (re-exported here), the replay clock
in :mod:`.replay`, ``ppf replay --to`` in :mod:`.stream`. The topic names are
:mod:`ppf.protocol.topics`'.
"""

from ppf.telemetry.log import LogContents, LogRecord, TelemetryLog, mavlink_frames, read_log

__all__ = ["LogContents", "LogRecord", "TelemetryLog", "mavlink_frames", "read_log"]
