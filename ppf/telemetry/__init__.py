"""Telemetry: ppf's MCAP flight logs (sim-time stamps, raw MAVLink decoded on read, compact
per-tick records, Foxglove schemas) and their replay.

The writer and the readers live in :mod:`ppf.telemetry.log` (re-exported here) on the MCAP byte
layer of :mod:`.mcapio` and the codecs of :mod:`.codec`; the replay clock in :mod:`.replay`,
``ppf replay --to`` in :mod:`.stream`. The topic names are :mod:`ppf.protocol.topics`'.
"""

from ppf.telemetry.log import (
    Columns,
    LogContents,
    LogFile,
    LogRecord,
    TelemetryLog,
    export_log,
    mavlink_frames,
    open_log,
    read_log,
)

__all__ = [
    "Columns",
    "LogContents",
    "LogFile",
    "LogRecord",
    "TelemetryLog",
    "export_log",
    "mavlink_frames",
    "open_log",
    "read_log",
]
