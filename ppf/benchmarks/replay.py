"""Log speed (issue 14): what logging costs a lockstep tick, and opening and plotting a log.

One ``ppf fly`` of the paper's circle (400 s, wind step at 200 s; 10 s with ``--quick``) makes
the two logs; then, each figure beside an anchor measured in the same run:

- **writer**: the records each process wrote in that flight (read back from its log, each
  frame with the pymavlink message its caller had) written again through
  :class:`~ppf.telemetry.TelemetryLog` to a file, and through :class:`LegacyLog` — the writer
  it replaced, doing what it did per record: every frame also decoded with ``to_dict()`` and
  JSON-encoded on its own channel, every record JSON, python-mcap's ``Writer``. ``writer_*_us``
  are µs per tick (the dispatch loop's own cost taken off), ``tick_us`` the flight's wall time
  per lockstep tick (both processes in turn), ``writer_share_of_tick`` the part of a tick the
  two processes' logging takes (``..._legacy``: the same for the old writer, on a tick that
  took it). Anchor: ``record_floor_us``, a plain ``struct.pack`` of one Message record's header
  appended to a buffer — what any MCAP writer pays per record in Python.
- **open**: ``open_s``, ``ppf replay LOG --gcs`` on the autopilot log, from a fresh process to
  the ground station's first drawn screen (headless: no terminal); anchors: ``open_imports_s``,
  the same process without the log (its imports and start-up), and ``read_decompress_s``, the
  file's bytes read and every chunk decompressed and CRC-checked, in-process.
- **plot**: ``plot_s``, ``ppf replay LOG --plot OUT.png`` in a fresh process; anchor:
  ``plot_imports_s``, a fresh process importing the same modules (matplotlib included).
- ``read_all_s``: every record of the autopilot log read and decoded (``read_log`` and each
  record's ``decoded``, the MAVLink ones made from their frames): the cost the indexes avoid.

With ``--quick`` the open and plot figures are measured in-process (no fresh interpreter: a
smoke run must stay short) and the import anchors are left out (NaN).

``python -m ppf.benchmarks.replay [--quick] [--json]``; part of ``ppf bench`` (group ``replay``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from ppf.missions.examples import example_path
from ppf.protocol import topics
from ppf.protocol.dialect import parser
from ppf.protocol.topics import mavlink_topic
from ppf.stack.fly import FlyOptions, fly
from ppf.telemetry import LogFile, TelemetryLog, read_log
from ppf.telemetry.codec import encode_json
from ppf.telemetry.log import (
    _CHUNK_SIZE_BYTES,
    JSON_ENCODING,
    LOCATION_FIX_SCHEMA_NAME,
    MAVLINK2_ENCODING,
    RAW,
    _check_stamp,
    _check_topic,
    _decoded,
    _decoded_topic_name,
    _finite,
    _frame_problem,
    _raw_record,
)
from ppf.telemetry.schemas import GEOJSON, LOG

# ``ppf replay LOG --gcs`` through ppf's own command line, its app drawn headless, timed from the
# interpreter's start to the first screen drawn; argv: the log (or "-" for the imports only).
_OPEN_GCS = """
import time
T0 = time.perf_counter()
import sys
from pathlib import Path
import ppf.gcs.app as gcs_app
from ppf.cli import main


class Timed(gcs_app.GcsApp):
    CSS_PATH = str(Path(gcs_app.__file__).with_name("app.tcss"))

    def on_mount(self):
        super().on_mount()
        self.call_after_refresh(self._first_frame)

    def _first_frame(self):
        print(f"ready {time.perf_counter() - T0}", flush=True)
        self.exit()

    def run(self, **kw):
        return super().run(headless=True)


if sys.argv[1] == "-":
    print(f"ready {time.perf_counter() - T0}", flush=True)
else:
    gcs_app.GcsApp = Timed
    sys.exit(main(["replay", sys.argv[1], "--gcs"]))
"""
_PLOT_IMPORTS = "import ppf.cli, ppf.gcs.cli, ppf.figures"
_TIMEOUT_S = 120.0


class LegacyLog:
    """The writer TelemetryLog replaced, record for record: python-mcap's chunked ``Writer``
    (zstd, 1 MiB chunks), each frame written raw and also decoded with pymavlink's
    ``to_dict()`` as JSON on ``/mavlink/{link}/{dir}/{MSG}``, every record JSON, the same checks
    and the same flush interval. For the benchmark only."""

    def __init__(self, stream: IO[bytes], source: str, flush_interval_s: float = 0.5) -> None:
        self._writer = Writer(stream, chunk_size=_CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=source)
        self._writer.add_metadata("ppf", {"source": source})
        self._channels: dict[str, int] = {}
        self._schema_id = 0
        self._flush_interval_s = flush_interval_s
        self._writer.flush()
        self._last_flush_s = time.monotonic()

    def frame(self, link: str, direction: str, t_ns: int, raw: bytes, msg: Any = None) -> None:
        stamp = _check_stamp(t_ns)
        topic = mavlink_topic(link, direction)
        if msg is not None and not (hasattr(msg, "to_dict") and hasattr(msg, "get_type")):
            raise ValueError("msg must be a decoded pymavlink message")
        reason = _frame_problem(raw)
        if reason is None:
            records = [(topic, MAVLINK2_ENCODING, "", bytes(raw))]
        else:
            records = [(mavlink_topic(link, direction, RAW), JSON_ENCODING, "", _raw_record(raw, reason))]
        if msg is not None:
            decoded = _decoded(msg)
            if decoded is not None:
                name = _decoded_topic_name(msg.get_type())
                records.append((mavlink_topic(link, direction, name), JSON_ENCODING, "", decoded))
        ids = [self._channel(topic_, encoding, schema) for topic_, encoding, schema, _ in records]
        for channel_id, (_, _, _, data) in zip(ids, records, strict=True):
            self._writer.add_message(channel_id, log_time=stamp, data=data, publish_time=stamp)
        self._maybe_flush()

    def json(self, topic: str, t_ns: int, data: Mapping[str, Any]) -> None:
        stamp = _check_stamp(t_ns)
        _check_topic(topic)
        if not isinstance(data, Mapping):
            raise ValueError("data must be a mapping")
        payload = encode_json(data)
        self._writer.add_message(
            self._channel(topic, JSON_ENCODING, ""), log_time=stamp, data=payload, publish_time=stamp
        )
        self._maybe_flush()

    def location(self, topic: str, t_ns: int, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        stamp = _check_stamp(t_ns)
        _check_topic(topic)
        lat, lon, alt = _finite(lat_deg, "lat"), _finite(lon_deg, "lon"), _finite(alt_m, "alt")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise ValueError("out of range")
        fix = {
            "timestamp": {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000},
            "frame_id": "",
            "latitude": lat,
            "longitude": lon,
            "altitude": alt,
            "position_covariance": [0.0] * 9,
            "position_covariance_type": 0,
        }
        channel_id = self._channel(topic, JSON_ENCODING, LOCATION_FIX_SCHEMA_NAME)
        self._writer.add_message(channel_id, log_time=stamp, data=encode_json(fix), publish_time=stamp)
        self._maybe_flush()

    def raw(self, link: str, direction: str, t_ns: int, data: bytes, reason: str) -> None:
        stamp = _check_stamp(t_ns)
        channel_id = self._channel(mavlink_topic(link, direction, RAW), JSON_ENCODING, "")
        self._writer.add_message(
            channel_id, log_time=stamp, data=_raw_record(data, reason), publish_time=stamp
        )
        self._maybe_flush()

    def text(self, topic: str, t_ns: int, message: str, level: int = 2, name: str = "") -> None:
        """What it had for a line of text: a JSON record (it wrote no foxglove.Log)."""
        self.json(topic, t_ns, {"message": message, "level": level, "name": name})

    def geojson(self, topic: str, t_ns: int, geojson: Mapping[str, Any]) -> None:
        self.json(topic, t_ns, {"geojson": json.dumps(geojson)})

    def close(self) -> None:
        self._writer.finish()

    def _maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush_s >= self._flush_interval_s:
            self._writer.flush()
            self._last_flush_s = time.monotonic()

    def _channel(self, topic: str, encoding: str, schema_name: str) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is None:
            schema_id = 0
            if schema_name:
                if not self._schema_id:
                    self._schema_id = self._writer.register_schema(schema_name, "jsonschema", b"{}")
                schema_id = self._schema_id
            channel_id = self._channels[topic] = self._writer.register_channel(topic, encoding, schema_id)
        return channel_id


def logged_calls(path: Path) -> tuple[list[tuple[str, tuple]], int]:
    """The calls a process made to its log, rebuilt from the log (frames with the pymavlink
    message their caller had, flat records with their NaNs), and its number of ticks."""
    log = LogFile(path)
    decode = parser()
    calls: list[tuple[str, tuple]] = []
    ticks = 0
    tick_topics = (topics.SITL_TRUTH, topics.AUTOPILOT_INTERNALS)
    for r in log.iter_records(log.topics):  # the stored topics: no decoded frame is made here
        parts = r.topic.split("/")
        if r.message_encoding == MAVLINK2_ENCODING:
            calls.append(
                ("frame", (parts[2], parts[3], r.log_time_ns, r.data, decode.decode(bytearray(r.data))))
            )
        elif r.topic.endswith("/" + RAW):
            d = r.decoded
            calls.append(("raw", (parts[2], parts[3], r.log_time_ns, bytes.fromhex(d["hex"]), d["reason"])))
        elif r.schema_name == LOCATION_FIX_SCHEMA_NAME:
            d = r.decoded
            calls.append(("location", (r.topic, r.log_time_ns, d["latitude"], d["longitude"], d["altitude"])))
        elif r.schema_name == LOG.name:
            d = r.decoded
            calls.append(("text", (r.topic, r.log_time_ns, d["message"], d["level"], d["name"])))
        elif r.schema_name == GEOJSON.name:
            calls.append(("geojson", (r.topic, r.log_time_ns, json.loads(r.decoded["geojson"]))))
        else:
            row = {k: math.nan if v is None else v for k, v in r.decoded.items()}  # as the process had it
            calls.append(("json", (r.topic, r.log_time_ns, row)))
            ticks += r.topic in tick_topics
    return calls, ticks


class _Null:
    def frame(self, *args: Any) -> None: ...
    def json(self, *args: Any) -> None: ...
    def location(self, *args: Any) -> None: ...
    def raw(self, *args: Any) -> None: ...
    def text(self, *args: Any) -> None: ...
    def geojson(self, *args: Any) -> None: ...
    def close(self) -> None: ...


def _write_s(calls: list[tuple[str, tuple]], make: Callable[[IO[bytes]], Any], out: Path) -> float:
    with open(out, "wb") as f:
        log = make(f)
        kinds = ("frame", "json", "location", "raw", "text", "geojson")
        methods = {name: getattr(log, name) for name in kinds}
        t0 = time.perf_counter()
        for name, args in calls:
            methods[name](*args)
        log.close()
        return time.perf_counter() - t0


def writer_figures(logs: dict[str, Path], tick_us: float, tmp: Path) -> dict[str, float]:
    out: dict[str, float] = {}
    total_new = total_old = 0.0
    for name, path in logs.items():
        calls, ticks = logged_calls(path)
        best: dict[str, float] = {}
        for kind, make in (
            ("null", lambda f: _Null()),
            ("new", lambda f: TelemetryLog(f, source="bench")),
            ("legacy", lambda f: LegacyLog(f, "bench")),
        ):
            best[kind] = min(_write_s(calls, make, tmp / f"{name}-{kind}.mcap") for _ in range(2))
        new_us = (best["new"] - best["null"]) / ticks * 1e6
        old_us = (best["legacy"] - best["null"]) / ticks * 1e6
        out[f"writer_{name}_us"] = new_us
        out[f"writer_{name}_legacy_us"] = old_us
        out[f"records_per_tick_{name}"] = len(calls) / ticks
        out[f"{name}_log_mb"] = (tmp / f"{name}-new.mcap").stat().st_size / 1e6
        out[f"{name}_log_legacy_mb"] = (tmp / f"{name}-legacy.mcap").stat().st_size / 1e6
        total_new += new_us
        total_old += old_us
    out["tick_us"] = tick_us
    out["writer_share_of_tick"] = total_new / tick_us
    out["writer_legacy_share_of_tick"] = total_old / (tick_us - total_new + total_old)
    out["record_floor_us"] = record_floor_us()
    return out


def record_floor_us(n: int = 200_000) -> float:
    """µs for one Message record's header packed and appended with its data to a buffer."""
    head = struct.Struct("<BQHIQQ")
    data = b"\xfd" + bytes(40)
    buf = bytearray()
    t0 = time.perf_counter()
    for t in range(n):
        buf += head.pack(5, 22 + len(data), 1, 0, t, t)
        buf += data
    return (time.perf_counter() - t0) / n * 1e6


def _fresh_ready_s(log: str) -> float:
    """Seconds from a fresh interpreter's start to ``ppf replay LOG --gcs``'s first drawn screen.
    Its stdin and stderr are a pty, the terminal ``ppf replay --gcs`` asks for (the app itself
    runs headless and draws nothing there)."""
    master, terminal = os.openpty()
    try:
        run = subprocess.run(
            [sys.executable, "-c", _OPEN_GCS, log],
            stdin=terminal,
            stdout=subprocess.PIPE,
            stderr=terminal,
            text=True,
            timeout=_TIMEOUT_S,
        )
    finally:
        os.close(terminal)
        os.close(master)
    ready = [line for line in run.stdout.splitlines() if line.startswith("ready ")]
    if run.returncode != 0 or not ready:
        raise RuntimeError(f"ppf replay --gcs did not draw its screen (exit {run.returncode})")
    return float(ready[-1].split()[1])


def _wall_s(argv: list[str]) -> float:
    t0 = time.perf_counter()
    run = subprocess.run(argv, capture_output=True, text=True, timeout=_TIMEOUT_S)
    wall = time.perf_counter() - t0
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(argv[1:4])}... failed: {run.stderr.strip()[-500:]}")
    return wall


def _in_process_open_s(log: Path) -> float:
    """``ppf replay LOG --gcs``'s work in this process: open, replay, missions, first screen."""
    import asyncio

    from ppf.gcs.app import GcsApp
    from ppf.gcs.sources import ReplaySource, uploaded_missions
    from ppf.telemetry import open_log
    from ppf.telemetry.replay import Replay

    async def first_screen(app: GcsApp) -> None:
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()

    t0 = time.perf_counter()
    opened = open_log(log)
    source = ReplaySource(
        Replay.from_file(opened, log), uploaded_missions(opened.contents((topics.GCS_IN, topics.GCS_OUT)))
    )
    asyncio.run(first_screen(GcsApp(source, "replay")))
    return time.perf_counter() - t0


def _read_decompress_s(path: Path) -> float:
    from ppf.telemetry.mcapio import McapReader

    t0 = time.perf_counter()
    reader = McapReader(path.read_bytes())
    reader.segments(reader.channels)  # every chunk decompressed, CRC-checked, its indexes read
    return time.perf_counter() - t0


def _read_all_s(path: Path) -> float:
    t0 = time.perf_counter()
    for record in read_log(path).records:
        record.decoded  # noqa: B018 - made on first access: this is what is timed
    return time.perf_counter() - t0


def run(quick: bool = False) -> dict[str, float]:
    duration_s = 10.0 if quick else 400.0
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        flight = fly(FlyOptions(example_path("circle"), duration_s=duration_s, wind=["1,2,0@200"],
                                out=tmp / "flight", quiet=True))  # fmt: skip
        logs = {Path(p).stem: Path(p) for p in flight.logs}  # {"sitl": ..., "autopilot": ...}
        autopilot = logs["autopilot"]
        ticks = len(LogFile(logs["sitl"]).columns(topics.SITL_TRUTH, ("t_s",)))
        figures = writer_figures(
            {"sitl": logs["sitl"], "autopilot": autopilot}, flight.wall_s / ticks * 1e6, tmp
        )
        figures["read_decompress_s"] = min(_read_decompress_s(autopilot) for _ in range(3))
        figures["read_all_s"] = _read_all_s(autopilot)
        png = tmp / "plot.png"
        if quick:
            from ppf.figures import plot_log

            figures["open_s"] = _in_process_open_s(autopilot)
            t0 = time.perf_counter()
            plot_log(autopilot, png)
            figures["plot_s"] = time.perf_counter() - t0
            figures["open_imports_s"] = figures["plot_imports_s"] = math.nan
        else:
            figures["open_s"] = min(_fresh_ready_s(str(autopilot)) for _ in range(3))
            figures["open_imports_s"] = min(_fresh_ready_s("-") for _ in range(3))
            ppf = [sys.executable, "-m", "ppf", "replay", str(autopilot), "--plot", str(png)]
            figures["plot_s"] = min(_wall_s(ppf) for _ in range(3))
            figures["plot_imports_s"] = min(_wall_s([sys.executable, "-c", _PLOT_IMPORTS]) for _ in range(3))
        figures["autopilot_log_flown_mb"] = autopilot.stat().st_size / 1e6
    return figures


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m ppf.benchmarks.replay", description=(__doc__ or "").splitlines()[0]
    )
    p.add_argument("--quick", action="store_true", help="a 10 s flight, open and plot in-process")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    figures = run(args.quick)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for name, value in figures.items():
            print(f"replay.{name:30s} {value:14.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
