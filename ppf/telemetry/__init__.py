"""Telemetry: ppf's MCAP flight logs (sim-time stamps, raw MAVLink, decoded JSON, Foxglove schemas).

The writer and the reader live in :mod:`telemetry.log`; this package re-exports them.
"""

from ppf.telemetry.log import LogContents, LogRecord, TelemetryLog, mavlink_frames, read_log

__all__ = ["LogContents", "LogRecord", "TelemetryLog", "mavlink_frames", "read_log"]
