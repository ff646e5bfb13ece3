"""MCAP telemetry logs: round trips, Foxglove's expectations, a writer killed mid-flight, bad input."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from ppf.protocol.dialect import mavlink
from ppf.telemetry.log import _CHUNK_SIZE_BYTES, LogFile, TelemetryLog, mavlink_frames, read_log

ROOT = Path(__file__).resolve().parents[1]
NS = 1_000_000_000
EPOCH_NS = 1_767_225_600_123_456_789  # 2026-01-01T00:00:00.123456789Z: the sample logs' sim time 0


class ManualClock:
    """A wall clock the test moves by hand, to pin down when the writer flushes."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def __call__(self) -> float:
        return self.t_s


def new_mav(srcSystem: int = 1, srcComponent: int = 1) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=srcSystem, srcComponent=srcComponent)


SIGNING_KEY = bytes(range(32))


def decode(raw: bytes, secret_key: bytes | None = None) -> mavlink.MAVLink_message:
    """Parse a frame as a GCS would; with ``secret_key`` it checks the signature too."""
    parser = new_mav(255, 190)
    parser.signing.secret_key = secret_key
    return parser.decode(bytearray(raw))


def sample_frames() -> list[tuple[str, str, int, bytes, mavlink.MAVLink_message]]:
    """Real frames: two links, both directions, a NaN field, a signed frame."""
    vehicle = new_mav(1, 1)
    gcs = new_mav(255, 190)
    signed = new_mav(1, 1)
    signed.signing.secret_key = SIGNING_KEY
    signed.signing.link_id = 3
    signed.signing.timestamp = 123_456
    signed.signing.sign_outgoing = True

    out = []
    # pymavlink bumps seq in send(), not pack(): set it so the log has distinct ones to keep.
    vehicle.seq = 41
    att = vehicle.attitude_encode(1000, 0.1, float("nan"), 0.3, 0.01, 0.02, 0.03)
    out.append(("vehicle", "in", 1 * NS, att.pack(vehicle), att))
    vehicle.seq = 42
    gpi = vehicle.global_position_int_encode(1020, 473_977_420, 85_455_940, 500_000, 20_000, 10, -20, 5, 9000)
    out.append(("vehicle", "in", 1 * NS + 20_000_000, gpi.pack(vehicle), gpi))
    act = gcs.hil_actuator_controls_encode(1_000_000, [0.2, 0.3, 0.7] + [0.0] * 13, 0, 2)
    out.append(("vehicle", "out", 1 * NS + 25_000_000, act.pack(gcs), act))
    hb = signed.heartbeat_encode(28, 0, 0, 0, 4)
    out.append(("gcs", "out", 2 * NS, hb.pack(signed), hb))
    text = vehicle.statustext_encode(6, b"mission started", 0, 0)
    out.append(("gcs", "out", 2 * NS + 1, text.pack(vehicle), text))
    return out


def write_sample_log(target, clock=time.monotonic) -> list[tuple[str, str, int, bytes, object]]:
    frames = sample_frames()
    with TelemetryLog(target, source="ppf autopilot", clock=clock, start_epoch_ns=EPOCH_NS) as log:
        for link, direction, t_ns, raw, msg in frames:
            log.frame(link, direction, t_ns, raw, msg)
        log.location("/vehicle/fix", 3 * NS + 5, 47.397742, 8.545594, 500.0)
        log.json("/controller/lateral", 3 * NS + 6, {"e1": 0.25, "z3": float("nan"), "gains": [1.0, 2.5]})
        log.json("/controller/step", 3 * NS + 7, FLAT_RECORD)
        log.frame("vehicle", "in", 4 * NS, frames[0][3])  # no message given: decoded on read all the same
    return frames


# A flat record (numbers, a bool, a string): written as a ROS 1 message.
FLAT_RECORD = {"e1": 0.25, "sigma": float("nan"), "ticks": 3, "saturated": False, "mode": "auto"}
FLAT_SCHEMA = "float64 e1\nfloat64 sigma\nint64 ticks\nbool saturated\nstring mode\n"


def test_bytesio_log_opens_with_the_standard_reader_as_foxglove_expects_it():
    buf = io.BytesIO()
    frames = write_sample_log(buf)
    reader = make_reader(io.BytesIO(buf.getvalue()))

    assert "ppf autopilot" in reader.get_header().library
    metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert metadata["ppf"]["source"] == "ppf autopilot"
    # Log time is Unix time: the flight's start, from the metadata, plus each record's sim time.
    assert metadata["ppf"]["start_epoch_ns"] == str(EPOCH_NS)
    assert metadata["ppf"]["start_utc"] == "2026-01-01T00:00:00Z"

    got = list(reader.iter_messages(log_time_order=False))
    topics = [channel.topic for _, channel, _ in got]
    # Only the frames: the decoded topics are made on reading (or by an export).
    expected_topics = [f"/mavlink/{link}/{direction}" for link, direction, _, _, _ in frames]
    expected_topics += ["/vehicle/fix", "/controller/lateral", "/controller/step", "/mavlink/vehicle/in"]
    assert topics == expected_topics

    stamps = [f[2] for f in frames] + [3 * NS + 5, 3 * NS + 6, 3 * NS + 7, 4 * NS]
    assert [m.log_time for _, _, m in got] == [EPOCH_NS + t for t in stamps]
    for schema, channel, message in got:
        assert message.log_time == message.publish_time
        assert schema is not None and channel.schema_id == schema.id  # every channel has a schema
        if channel.topic.count("/") == 3:
            assert channel.message_encoding == "mavlink2"
            # The frame's bytes described (no reader decodes mavlink2; the export has them as JSON).
            assert (schema.name, schema.encoding) == ("ppf/MavlinkFrame", "ros1msg")
            assert b"uint8[] payload" in schema.data and message.data[0] == 0xFD
        elif channel.topic == "/controller/step":
            # ROS 1 as Foxglove reads it: the definition in the schema, the fields packed little-endian.
            assert channel.message_encoding == "ros1"
            assert (schema.name, schema.encoding, schema.data.decode()) == (
                "ppf/ControllerStep",
                "ros1msg",
                FLAT_SCHEMA,
            )
            e1, sigma, ticks, saturated, n = struct.unpack_from("<ddq?I", message.data)
            assert (e1, ticks, saturated) == (0.25, 3, False) and math.isnan(sigma)
            assert message.data[29:] == b"auto" and n == 4
        elif channel.topic == "/vehicle/fix":
            assert channel.message_encoding == "json"
            assert schema.name == "foxglove.LocationFix"
            assert schema.encoding == "jsonschema"
            props = json.loads(schema.data)["properties"]
            assert set(props) == {
                "timestamp",
                "frame_id",
                "latitude",
                "longitude",
                "altitude",
                "position_covariance",
                "position_covariance_type",
            }
            assert set(props["timestamp"]["properties"]) == {"sec", "nsec"}
            assert props["position_covariance"]["minItems"] == props["position_covariance"]["maxItems"] == 9
            fix = json.loads(message.data)
            assert set(fix) == set(props)
            assert fix["timestamp"] == {"sec": (EPOCH_NS + 3 * NS + 5) // NS, "nsec": 123_456_794}
            assert (fix["latitude"], fix["longitude"], fix["altitude"]) == (47.397742, 8.545594, 500.0)
            assert fix["position_covariance"] == [0.0] * 9 and fix["position_covariance_type"] == 0
        else:  # a record that is not flat: JSON, with a JSON schema of its first record's fields
            assert channel.topic == "/controller/lateral" and channel.message_encoding == "json"
            assert (schema.name, schema.encoding) == ("ppf.ControllerLateral", "jsonschema")
            assert json.loads(schema.data)["properties"] == {
                "e1": {"type": "number"},
                "z3": {"type": "number"},
                "gains": {"type": "array", "items": {"type": "number"}},
            }


def test_file_round_trip_keeps_frames_byte_exact_and_decodes_them(tmp_path):
    path = tmp_path / "runs" / "today" / "flight.mcap"  # parents do not exist yet
    frames = write_sample_log(path)
    log = read_log(path)
    assert log.complete and log.stop_reason is None
    assert log.source == "ppf autopilot"

    raw_records = [r for r in log.records if r.message_encoding == "mavlink2"]
    assert [r.data for r in raw_records] == [f[3] for f in frames] + [frames[0][3]]
    assert [r.log_time_ns for r in raw_records] == [f[2] for f in frames] + [4 * NS]
    for record in raw_records:
        assert record.decoded is None and record.schema_name == "ppf/MavlinkFrame"
    assert log.start_epoch_ns == EPOCH_NS  # the readers give sim time back

    # Replay gets the exact bytes: header ids, sequence and signature survive.
    replayed = list(mavlink_frames(path))
    assert replayed == [(f[2], f[3]) for f in frames] + [(4 * NS, frames[0][3])]
    assert list(mavlink_frames(path, link="gcs")) == [(f[2], f[3]) for f in frames[3:]]
    assert list(mavlink_frames(path, link="vehicle", direction="out")) == [(frames[2][2], frames[2][3])]
    hb = decode(replayed[3][1], SIGNING_KEY)
    assert hb.get_type() == "HEARTBEAT" and hb.get_signed() and hb.get_link_id() == 3
    assert len(frames[3][3]) == 12 + 9 + 13  # header + checksum, payload, signature
    headers = [decode(raw).get_header() for _, raw in mavlink_frames(path, link="vehicle", direction="in")]
    assert [(h.srcSystem, h.srcComponent, h.seq) for h in headers] == [(1, 1, 41), (1, 1, 42), (1, 1, 41)]
    gcs_header = decode(next(mavlink_frames(path, link="vehicle", direction="out"))[1]).get_header()
    assert (gcs_header.srcSystem, gcs_header.srcComponent) == (255, 190)

    # Each decoded record is the frame's fields, as the pymavlink parser gives them.
    decoded = {r.topic: r.decoded for r in log.records if r.topic.startswith("/mavlink/") and r.decoded}
    for link, direction, _, raw, msg in frames:
        fields = decoded[f"/mavlink/{link}/{direction}/{msg.get_type()}"]
        parsed = decode(raw).to_dict()
        assert set(fields) == set(parsed)
        for name, value in parsed.items():
            if isinstance(value, float) and math.isnan(value):
                assert fields[name] is None
            elif isinstance(value, (float, list)):
                assert fields[name] == pytest.approx(value, rel=1e-6)
            else:
                assert fields[name] == value
    assert decoded["/mavlink/gcs/out/STATUSTEXT"]["text"] == "mission started"

    by_topic = {r.topic: r for r in log.records}
    assert by_topic["/vehicle/fix"].schema_name == "foxglove.LocationFix"
    assert by_topic["/controller/lateral"].decoded == {"e1": 0.25, "z3": None, "gains": [1.0, 2.5]}
    assert by_topic["/controller/step"].decoded == {**FLAT_RECORD, "sigma": None}
    assert by_topic["/controller/step"].schema_name == "ppf/ControllerStep"


def test_nan_and_infinity_become_null_and_numpy_values_are_plain_json(tmp_path):
    path = tmp_path / "nan.mcap"
    mav = new_mav()
    att = mav.attitude_encode(5, float("nan"), float("inf"), -float("inf"), 0.0, 0.0, 0.0)
    raw = att.pack(mav)
    with TelemetryLog(path, source="nan test") as log:
        log.frame("vehicle", "in", 10, raw, att)
        log.json(
            "/truth",
            11,
            {
                "a": float("nan"),
                "nested": {"b": [1.0, float("inf"), {"c": -float("inf")}]},
                "np_scalar": np.float32(0.5),
                "np_nan": np.float64("nan"),
                "np_int": np.int64(7),
                "np_vec": np.array([1.0, np.nan, 3.0]),
                "flag": True,
                "none": None,
                3: "int key",
            },
        )
    records = read_log(path).records
    att_json = next(r for r in records if r.topic == "/mavlink/vehicle/in/ATTITUDE")
    assert b"NaN" not in att_json.data and b"Infinity" not in att_json.data
    assert (att_json.decoded["roll"], att_json.decoded["pitch"], att_json.decoded["yaw"]) == (
        None,
        None,
        None,
    )
    # The raw frame keeps the real NaN for replay.
    assert math.isnan(decode(records[0].data).roll)
    truth = next(r for r in records if r.topic == "/truth")
    assert truth.decoded == {
        "a": None,
        "nested": {"b": [1.0, None, {"c": None}]},
        "np_scalar": 0.5,
        "np_nan": None,
        "np_int": 7,
        "np_vec": [1.0, None, 3.0],
        "flag": True,
        "none": None,
        "3": "int key",
    }


def test_bytes_fields_become_text_like_pymavlink_renders_them(tmp_path):
    buf = io.BytesIO()
    mav = new_mav()
    msg = mav.param_value_encode(b"SMC_K", 1.5, 9, 10, 0)  # char field held as bytes
    raw = msg.pack(mav)
    with TelemetryLog(buf, source="bytes test") as log:
        log.frame("gcs", "out", 0, bytearray(raw), msg)
        log.json("/blob", 1, {"raw": b"ab\x00\x00", "arr": bytearray(b"\xff")})
    written = [
        json.loads(m.data)
        for _, c, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages()
        if c.message_encoding == "json"
    ]
    assert written == [{"raw": "ab", "arr": "\\xff"}]  # bytes values: not flat, so JSON
    path = tmp_path / "bytes.mcap"
    path.write_bytes(buf.getvalue())
    decoded = read_log(path, ["/mavlink/gcs/out/PARAM_VALUE"]).records  # the frame, decoded on read
    assert [r.decoded["param_id"] for r in decoded] == ["SMC_K"]


@pytest.mark.parametrize("stamp", [-1, 1.5, 2.0, True, "5", None, 2**64, float("nan")])
def test_bad_stamps_are_refused_and_nothing_is_written(stamp):
    buf = io.BytesIO()
    mav = new_mav()
    msg = mav.heartbeat_encode(28, 0, 0, 0, 4)
    raw = msg.pack(mav)
    with TelemetryLog(buf, source="stamp test") as log:
        with pytest.raises(ValueError, match="t_ns"):
            log.frame("vehicle", "in", stamp, raw, msg)
        with pytest.raises(ValueError, match="t_ns"):
            log.json("/x", stamp, {"a": 1})
        with pytest.raises(ValueError, match="t_ns"):
            log.location("/fix", stamp, 47.0, 8.0, 400.0)
        log.json("/x", np.int64(7), {"a": 1})  # numpy integers are integers
    got = [(c.topic, m.log_time) for _, c, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages()]
    assert got == [("/x", log.start_epoch_ns + 7)]


def test_bad_arguments_raise_value_error(tmp_path):
    mav = new_mav()
    msg = mav.heartbeat_encode(28, 0, 0, 0, 4)
    raw = msg.pack(mav)
    with pytest.raises(ValueError, match="source"):
        TelemetryLog(io.BytesIO(), source="")
    with pytest.raises(ValueError, match="flush_interval_s"):
        TelemetryLog(io.BytesIO(), source="x", flush_interval_s=0.0)
    with pytest.raises(ValueError, match="flush_interval_s"):
        TelemetryLog(io.BytesIO(), source="x", flush_interval_s=float("inf"))
    with TelemetryLog(io.BytesIO(), source="x") as log:
        with pytest.raises(ValueError, match="direction"):
            log.frame("vehicle", "sideways", 0, raw)
        with pytest.raises(ValueError, match="link"):
            log.frame("vehicle/1", "in", 0, raw)
        with pytest.raises(ValueError, match="pymavlink"):
            log.frame("vehicle", "in", 0, raw, {"not": "a message"})
        with pytest.raises(ValueError, match="mapping"):
            log.json("/x", 0, [1, 2])
        with pytest.raises(ValueError, match="cannot log"):
            log.json("/x", 0, {"when": object()})
        with pytest.raises(ValueError, match="lat_deg"):
            log.location("/fix", 0, 91.0, 8.0, 400.0)
        with pytest.raises(ValueError, match="alt_m"):
            log.location("/fix", 0, 47.0, 8.0, float("nan"))
        with pytest.raises(ValueError, match="position_covariance"):
            log.location("/fix", 0, 47.0, 8.0, 400.0, position_covariance=(1.0, 2.0))
        log.location("/fix", 0, 47.0, 8.0, 400.0)
        with pytest.raises(ValueError, match="already"):
            log.json("/fix", 1, {"a": 1})  # a LocationFix topic cannot take other JSON
    not_mcap = tmp_path / "notes.txt"
    not_mcap.write_bytes(b"hello, not a log")
    with pytest.raises(ValueError, match="not an MCAP file"):
        read_log(not_mcap)
    with pytest.raises(ValueError, match="direction"):
        list(mavlink_frames(not_mcap, direction="both"))


def test_any_bytes_a_link_delivers_are_logged_and_never_replayed_as_frames(tmp_path):
    """A log takes whatever came in: a MAVLink 1 frame, a torn or doubled frame, garbage. They
    go on the link's raw topic with their bytes and why; only whole MAVLink 2 frames are frames."""
    mav = new_mav()
    msg = mav.heartbeat_encode(28, 0, 0, 0, 4)
    raw = msg.pack(mav)
    v1 = mavlink.MAVLink(None, 1, 1)
    v1_frame = mav.heartbeat_encode(28, 0, 0, 0, 4).pack(v1, force_mavlink1=True)
    path = tmp_path / "any.mcap"
    with TelemetryLog(path, source="any bytes") as log:
        log.frame("vehicle", "in", 1, v1_frame, msg)
        log.frame("vehicle", "in", 2, raw[:-1])
        log.frame("vehicle", "in", 3, raw + raw)
        log.raw("gcs", "in", 4, b"\x00\xfd\xff", "Bad prefix")
        log.frame("vehicle", "in", 5, raw, msg)
    records = read_log(path).records
    raws = [r.decoded for r in records if r.topic.endswith("/raw")]
    assert [r["reason"] for r in raws] == [
        "a MAVLink 1 frame",
        f"{len(raw) - 1} bytes, but the header announces a {len(raw)}-byte frame",
        f"{2 * len(raw)} bytes, but the header announces a {len(raw)}-byte frame",
        "Bad prefix",
    ]
    assert bytes.fromhex(raws[0]["hex"]) == v1_frame and raws[3]["length"] == 3
    assert [t for t, _ in mavlink_frames(path)] == [5]  # replay sees the one whole frame
    decoded = [r for r in records if r.topic == "/mavlink/vehicle/in/HEARTBEAT"]
    assert len(decoded) == 2  # the MAVLink 1 heartbeat is decoded too


def test_messages_of_unknown_ids_share_one_topic(tmp_path):
    """Hostile frames carry any of 2^24 message ids: a channel each would grow the log without
    end (the fuzz campaign once saw 80 MB in 10^6 frames). The writer makes no channel per
    message at all, and on reading they share one topic; the record keeps the id."""
    reader = mavlink.MAVLink(None, 1, 1)
    reader.robust_parsing = True
    path = tmp_path / "unknown.mcap"
    with TelemetryLog(path, source="unknown ids") as log:
        for i, msgid in enumerate(range(60000, 60300)):
            header = bytes([0xFD, 1, 0, 0, i % 256, 255, 190]) + msgid.to_bytes(3, "little") + b"\x07"
            frame = header + b"\0\0"  # pymavlink cannot check the CRC of an id it lacks
            msg = reader.parse_buffer(frame)[0]
            assert msg.get_type() == f"UNKNOWN_{msgid}"
            log.frame("gcs", "in", i + 1, frame, msg)
        channels = len(log._channels)
    assert channels == 1  # the frames' topic
    records = [r for r in read_log(path).records if r.topic == "/mavlink/gcs/in/UNKNOWN"]
    assert [r.decoded["mavpackettype"] for r in records] == [f"UNKNOWN_{i}" for i in range(60000, 60300)]
    assert read_log(path, ["/mavlink/gcs/in/UNKNOWN"]).records == tuple(records)


def test_a_record_that_does_not_fit_its_topics_layout_is_kept_as_json(tmp_path):
    """A flat topic's layout is its first record's; a later record that does not fit goes as JSON
    on ``{topic}/json`` and reads back, in order, under the topic's name. None in a number field
    fits (NaN, read back as None), an int in a float64 field is a float."""
    path = tmp_path / "misfits.mcap"
    rows = [
        {"x": 1.5, "n": 2, "on": True, "mode": "auto"},
        {"x": None, "n": 3, "on": False, "mode": "hold"},  # fits: None is NaN
        {"x": 7, "n": 4, "on": True, "mode": "rtl"},  # fits: the int is written as a float
        {"x": "fast", "n": 5, "on": True, "mode": "auto"},  # a string where a number was
        {"x": 1.0, "n": 2.5, "on": True, "mode": "auto"},  # a float in the int64 field
        {"x": 1.0, "n": 6, "on": 1, "mode": "auto"},  # a number in the bool field
        {"x": 1.0, "n": 7, "on": True},  # a key missing
        {"x": 1.0, "n": 8, "on": True, "mode": "auto", "extra": 1},  # a key more
        {"x": 2.0, "n": 2**70, "on": True, "mode": "auto"},  # beyond int64
        {"x": 3.0, "n": 9, "on": False, "mode": "idle"},
    ]
    with TelemetryLog(path, source="misfits") as log:
        for i, row in enumerate(rows):
            log.json("/ctl", i, row)
        log.json("/nested", 0, {"a": [1, 2]})  # not flat from its first record: a JSON topic
    with open(path, "rb") as f:
        channels = {c.topic: c for _, c, _ in make_reader(f).iter_messages()}
    assert channels["/ctl"].message_encoding == "ros1" and channels["/nested"].message_encoding == "json"
    assert channels["/ctl/json"].message_encoding == "json"
    assert channels["/ctl/json"].metadata == {"ppf.record_of": "/ctl"}
    records = read_log(path, ["/ctl"]).records
    assert [r.log_time_ns for r in records] == list(range(len(rows)))
    assert [r.message_encoding for r in records] == ["ros1"] * 3 + ["json"] * 6 + ["ros1"]
    expected = [dict(row) for row in rows]
    expected[1]["x"], expected[2]["x"] = None, 7.0
    assert [r.decoded for r in records] == expected
    assert isinstance(records[2].decoded["x"], float)
    columns = LogFile(path).columns("/ctl")  # a topic with misfits: from its decoded records
    assert columns.t_ns.tolist() == list(range(len(rows))) and columns["mode"][-1] == "idle"


def test_close_is_idempotent_and_writing_after_close_is_refused(tmp_path):
    path = tmp_path / "closed.mcap"
    mav = new_mav()
    msg = mav.heartbeat_encode(28, 0, 0, 0, 4)
    log = TelemetryLog(path, source="close test")
    log.json("/x", 1, {"a": 1})
    log.close()
    log.close()
    assert log.closed
    for write in (
        lambda: log.frame("vehicle", "in", 2, msg.pack(mav), msg),
        lambda: log.json("/x", 2, {"a": 2}),
        lambda: log.location("/fix", 2, 47.0, 8.0, 400.0),
        log.flush,
    ):
        with pytest.raises(ValueError, match="closed"):
            write()
    contents = read_log(path)
    assert contents.complete and [r.decoded for r in contents.records] == [{"a": 1}]


def test_flush_happens_after_the_interval_of_wall_time(tmp_path):
    path = tmp_path / "live.mcap"
    clock = ManualClock()
    log = TelemetryLog(path, source="clock test", flush_interval_s=0.5, clock=clock)
    try:
        for i in range(10):
            clock.t_s = 0.04 * i
            log.json("/tick", i, {"i": i})
        # Still in the open chunk: a kill now would lose these ten, and only these.
        live = read_log(path)
        assert not live.complete and live.source == "clock test" and live.records == ()
        clock.t_s = 0.5
        log.json("/tick", 10, {"i": 10})
        live = read_log(path)
        assert not live.complete
        assert [r.decoded["i"] for r in live.records] == list(range(11))
        # The interval restarts at the flush.
        clock.t_s = 0.9
        log.json("/tick", 11, {"i": 11})
        assert len(read_log(path).records) == 11
        # A frozen clock still cannot build a big chunk: chunks close at 1 MiB, so only the
        # open chunk and the file object's 8 KiB buffer are missing from the file. (Random
        # padding, or zstd would shrink the closed chunks to nothing.) Each record is ~420 B.
        n = 4000
        for i in range(12, n):
            log.json("/tick", i, {"i": i, "pad": os.urandom(200).hex()})
        missing = n - len(read_log(path).records)
        assert 0 < missing <= (_CHUNK_SIZE_BYTES + 8 * 1024) // 400 + 1
    finally:
        log.close()
    assert [r.decoded["i"] for r in read_log(path).records] == list(range(n))


def test_a_log_cut_at_any_byte_reads_as_a_prefix_without_raising(tmp_path):
    full = tmp_path / "full.mcap"
    clock = ManualClock()
    mav = new_mav()
    with TelemetryLog(full, source="cut test", clock=clock) as log:
        for i in range(30):
            clock.t_s = 0.1 * i  # a flush every 5 records: many small chunks
            msg = mav.attitude_encode(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
            log.frame("vehicle", "in", i * 1000, msg.pack(mav), msg)
            log.location("/fix", i * 1000, 47.0 + i * 1e-5, 8.0, 400.0)
    whole = read_log(full)
    assert whole.complete and len(whole.records) == 90
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    seen_counts = set()
    for size in range(0, len(data), 5):
        cut.write_bytes(data[:size])
        part = read_log(cut)
        assert not part.complete and part.stop_reason
        assert part.records == whole.records[: len(part.records)]
        seen_counts.add(len(part.records))
    assert len(seen_counts) > 5  # the cut points really fell between many chunks
    assert max(seen_counts) == 90  # cut inside the summary: every message is still there


KILLED_WRITER = textwrap.dedent(
    """
    import os, sys, time
    sys.path.insert(0, sys.argv[1])
    from ppf.protocol.dialect import mavlink
    from ppf.telemetry.log import TelemetryLog

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    log = TelemetryLog(sys.argv[2], source="kill test")
    print("ready", flush=True)
    period_s = 0.005
    next_s = time.monotonic()
    i = 0
    while True:
        t_ns = i * 20_000_000  # sim time runs 4x faster than the wall clock here
        log.json("/test/tick", t_ns, {"i": i, "wall_s": time.monotonic()})
        msg = mav.attitude_encode(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
        log.frame("vehicle", "in", t_ns, msg.pack(mav), msg)
        i += 1
        if i % 100 == 0:
            print("written", i, flush=True)
        next_s += period_s
        time.sleep(max(0.0, next_s - time.monotonic()))
    """
)


def kill_writer_after(path: Path, records: int) -> float:
    """Run a real writer process, SIGKILL it once it says it has written ``records`` records;
    return the kill's monotonic time."""
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(ROOT), str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        while int(proc.stdout.readline().split()[1]) < records:
            pass
        killed_at_s = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return killed_at_s


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_a_writer_killed_with_sigkill_loses_only_its_unflushed_tail(tmp_path):
    """How much a kill loses is the flush interval's (pinned down on a hand-moved clock above);
    here a real process is killed and everything before its last flush reads back, in order."""
    path = tmp_path / "killed.mcap"
    killed_at_s = kill_writer_after(path, records=400)  # 2 s of writing

    # The normal reader refuses the footerless file (with whatever it finds where the footer
    # should be: EndOfFile, RecordLengthLimitExceeded, struct.error, UnicodeDecodeError, ...)...
    with open(path, "rb") as f, pytest.raises((McapError, struct.error, ValueError, OSError)):
        list(make_reader(f).iter_messages())
    # ...the fallback recovers it.
    log = read_log(path)
    assert not log.complete and log.stop_reason
    assert log.source == "kill test"
    ticks = [r for r in log.records if r.topic == "/test/tick"]
    assert len(ticks) > 100
    assert [t.decoded["i"] for t in ticks] == list(range(len(ticks)))  # no hole before the break
    stamps = [r.log_time_ns for r in log.records]
    assert stamps == sorted(stamps)
    assert ticks[-1].decoded["wall_s"] <= killed_at_s  # nothing after the kill, of course

    frames = list(mavlink_frames(path, link="vehicle", direction="in"))
    assert len(ticks) - 1 <= len(frames) <= len(ticks)
    assert [decode(raw).time_boot_ms for _, raw in frames] == list(range(len(frames)))


def test_an_empty_file_is_an_incomplete_log_with_no_records(tmp_path):
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    log = read_log(path)
    assert not log.complete and log.records == ()
