"""The ground station's domain state without the screen: the vehicle model, the operator's
session against the real autopilot object (every message packed by one side and decoded by the
other, as on a socket), and the track canvas."""

from __future__ import annotations

import math
import re
import struct
from dataclasses import replace

import numpy as np
import pytest

from ppf.autopilot.core import Autopilot
from ppf.gcs.canvas import BrailleCanvas
from ppf.gcs.model import MAX_SENDERS, VehicleModel
from ppf.gcs.paramfile import read_params
from ppf.gcs.session import GcsSession
from ppf.gcs.widgets.flight import to_go
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.missions.geometry import segment_points
from ppf.missions.model import MissionItem
from ppf.protocol import statustext
from ppf.protocol.dialect import mavlink
from ppf.protocol.modes import Mode, custom_mode
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.vehicle import SitlVehicle

VEHICLE = mavlink.MAVLink(None, 1, 1)
GCS = mavlink.MAVLink(None, 255, 190)


def _wire(msg, sender: mavlink.MAVLink):
    """``msg`` as the other side decodes it: packed by ``sender``, parsed from bytes."""
    return mavlink.MAVLink(None, 0, 0).decode(bytearray(msg.pack(sender)))


def _exchange(session: GcsSession, ap: Autopilot, first: list, now_s: float = 0.0, rounds: int = 200) -> None:
    """Carry messages both ways until both sides fall silent."""
    to_vehicle = list(first)
    for _ in range(rounds):
        to_gcs = [r for m in to_vehicle for r in ap.on_gcs(_wire(m, GCS), now_s)]
        to_vehicle = [r for m in to_gcs for r in session.handle(_wire(m, VEHICLE), now_s)]
        if not to_vehicle:
            return
    raise AssertionError("the exchange did not end")


def test_packet_loss_is_counted_from_sequence_numbers():
    model = VehicleModel()
    sender = mavlink.MAVLink(None, 1, 1)
    heartbeat = Autopilot().gcs.heartbeat()
    for k in range(100):
        raw = heartbeat.pack(sender)
        sender.seq = (sender.seq + 1) % 256  # as MAVLink.send does after packing
        if k % 10 != 3:  # every tenth frame lost on the way
            model.handle(mavlink.MAVLink(None, 0, 0).decode(bytearray(raw)), float(k))
    assert model.link.received == 90 and model.link.lost == 10
    assert abs(model.link.loss_percent - 10.0) < 1e-9


def test_mode_names_for_ppf_and_for_ardupilot():
    ap = Autopilot()
    model = VehicleModel()
    model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    assert model.ppf and model.mode == "idle" and model.vehicle_type == "parafoil"
    ap.fc.mode = Mode.HOLD
    model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 1.0)
    assert model.mode == "hold" and model.heartbeat_age_s(3.5) == 2.5
    plane = VehicleModel()
    hb = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 10, mavlink.MAV_STATE_ACTIVE, 3
    )
    plane.handle(_wire(hb, VEHICLE), 0.0)
    assert plane.mode == "AUTO" and not plane.ppf  # pymavlink's ArduPlane names


def test_chunked_statustext_is_joined_as_utf8():
    model = VehicleModel()
    text = "wind from 270° at 3 m/s, so the crab is 12°; " * 3  # '°' straddles a chunk boundary
    chunks = statustext.chunks(mavlink.MAV_SEVERITY_WARNING, text, 7)
    assert len(chunks) == 3 and all(len(c.text) == 50 for c in chunks[:-1])
    for msg in chunks:
        model.handle(_wire(msg, VEHICLE), 0.0)
    assert [m.text for m in model.messages] == [text] and model.messages[0].severity_name == "warning"
    lost = statustext.chunks(mavlink.MAV_SEVERITY_INFO, text, 8)
    for msg in (lost[0], lost[2]):  # the middle chunk lost: both parts shown, marked
        model.handle(_wire(msg, VEHICLE), 1.0)
    assert [m.text.count("[...]") for m in list(model.messages)[1:]] == [1, 1]


def test_made_up_senders_do_not_grow_the_loss_bookkeeping():
    """Every frame of a hostile stream may claim another (sysid, compid): the loss figure follows
    at most MAX_SENDERS of them, and still counts every frame."""
    model = VehicleModel()
    for sysid in range(1, 200):
        for compid in (1, 2, 3):
            sender = mavlink.MAVLink(None, sysid, compid)
            raw = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(sender))
            model.handle(mavlink.MAVLink(None, 0, 0).parse_buffer(raw)[0], 0.0)
    assert len(model.link.last_seq) == MAX_SENDERS and model.link.received == 199 * 3


def test_unnamed_messages_keep_their_place_in_the_sequence_and_nan_is_not_plotted():
    model = VehicleModel()
    sender = mavlink.MAVLink(None, 1, 1)
    for k in range(20):
        if k % 2:  # an ArduPilot message this dialect cannot name (AHRS, id 163)
            raw = bytearray(mavlink.MAVLink_named_value_float_message(k, b"x", 0.0).pack(sender))
            raw[7:10] = (163).to_bytes(3, "little")
        else:
            raw = bytearray(mavlink.MAVLink_named_value_float_message(k, b"lat_e1", math.nan).pack(sender))
        sender.seq = (sender.seq + 1) % 256
        parser = mavlink.MAVLink(None, 0, 0)
        parser.robust_parsing = True
        for msg in parser.parse_buffer(bytes(raw)) or []:
            model.handle(msg, float(k))
    assert model.link.lost == 0
    assert math.isnan(model.internals["lat_e1"]) and len(model.history["lat_e1"]) == 0


def test_upload_download_and_a_refused_upload_keeps_the_old_mission():
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    assert session.open_mission(example_path("s-path"), 0.0)
    _exchange(session, ap, session.start_upload(0.0))
    assert session.status == "uploaded 4 items" and ap.missions.items == session.items
    good = list(ap.missions.items)
    # An item the autopilot refuses (unsupported command): the upload fails and says why.
    session.items = [*good[:2], MissionItem(command=21, x=49.1, y=8.7, z=0.0)]
    _exchange(session, ap, session.start_upload(1.0))
    assert "upload failed" in session.status and "MAV_MISSION_UNSUPPORTED" in session.status
    assert ap.missions.items == good
    assert any(m.text.startswith("upload failed") and m.source == "gcs" for m in session.model.messages)
    _exchange(session, ap, session.start_download(2.0))
    assert session.items == good and session.status == "downloaded 4 items"


def test_a_silent_vehicle_fails_the_upload_with_a_reason():
    session = GcsSession()
    session.open_mission(example_path("circle"), 0.0)
    session.start_upload(0.0)
    t = 0.0
    while session.transfer_progress is not None and t < 30.0:
        t += 0.05
        session.poll(t)
    assert session.status.startswith("upload failed: no answer from the vehicle")
    assert 9.0 <= t < 9.2  # the count sent 6 times (5 retries), 1.5 s apart


def test_parameters_are_range_checked_before_sending_and_confirmed_after():
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    _exchange(session, ap, session.fetch_params(0.0))
    assert len(session.model.params) == session.model.param_count == len(ap.params.names)
    msgs, error = session.set_param("GUID_KE", 1e6, 0.0)
    assert msgs == [] and "outside" in error
    session.status = error  # as the Params tab shows it (GcsApp._note)
    msgs, error = session.set_param("GUID_KE", 25.0, 0.0)
    assert error is None
    _exchange(session, ap, msgs)
    assert ap.params.value("GUID_KE") == 25.0 and session.model.params["GUID_KE"].value == 25.0
    assert session.model.messages[-1].text == "GUID_KE = 25"
    assert session.status == "GUID_KE = 25"  # the old error is gone from the tab's status line


def test_parameters_saved_to_a_file_and_loaded_back_all_or_nothing(tmp_path):
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    assert not session.save_params(tmp_path / "none.params", 0.0)  # nothing fetched yet
    _exchange(session, ap, session.fetch_params(0.0))
    saved = tmp_path / "ppf.params"
    assert session.save_params(saved, 0.0)
    rows = [line.split("\t") for line in saved.read_text().splitlines() if not line.startswith("#")]
    assert len(rows) == len(ap.params.names) and all(len(r) == 5 and r[:2] == ["1", "1"] for r in rows)
    # What the vehicle sent, exactly: 9 significant digits give back the same float32.
    back = {n: np.float32(v) for n, v in read_params(saved).items()}
    assert back == {n: np.float32(ap.params.value(n)) for n in ap.params.names}
    # A QGC file with two changes, one unchanged value and one name this vehicle lacks.
    tuned = saved.read_text().replace("\tGUID_KE\t", "\tXX\t")
    tuned += "1\t1\tGUID_KE\t25\t9\n"
    tuned = re.sub(r"\tLAT_K1\t[^\t]+\t", "\tLAT_K1\t0.5\t", tuned)
    (tmp_path / "tuned.params").write_text(tuned.replace("\tXX\t", "\tNOT_OURS\t"))
    _exchange(session, ap, session.load_params(tmp_path / "tuned.params", 1.0), 1.0)
    assert ap.params.value("GUID_KE") == 25.0 and ap.params.value("LAT_K1") == 0.5
    assert "setting 2" in session.status and "not on this vehicle: NOT_OURS" in session.status
    # ArduPilot / MAVProxy .parm: one value out of range, so none is sent.
    (tmp_path / "half.parm").write_text("GUID_KE 31\nCTRL_TYPE 0.5\n")  # ppf's integers travel as REAL32
    assert (
        session.load_params(tmp_path / "half.parm", 2.0) == []
        and "CTRL_TYPE: 0.5 is not a whole" in session.status
    )
    (tmp_path / "bad.parm").write_text("# tuning\nGUID_KE 30\nHOLD_RADIUS,5\n")
    assert session.load_params(tmp_path / "bad.parm", 2.0) == []
    assert "HOLD_RADIUS: 5 is outside 20..1000; nothing was set" in session.status
    assert ap.params.value("GUID_KE") == 25.0
    # A malformed line: one clear line with the file and line number; nothing sent.
    (tmp_path / "broken.parm").write_text("GUID_KE 30\nGUID_KE thirty\n")
    assert session.load_params(tmp_path / "broken.parm", 3.0) == []
    assert session.status.endswith("broken.parm:2: GUID_KE: 'thirty' is not a number")
    assert session.load_params(tmp_path / "missing.parm", 3.0) == [] and "No such file" in session.status


def test_mission_edits_below_home_or_tighter_than_a_hold_are_refused():
    session = GcsSession()
    session.handle(_wire(Autopilot().gcs.heartbeat(), VEHICLE), 0.0)  # a ppf vehicle: its hold limit
    assert session.open_mission(example_path("circle"), 0.0)  # one loiter, 160 m above home
    assert not session.set_item_altitude(0, -5.0) and "below 0 m, home" in session.status
    assert not session.set_item_radius(0, 5.0) and "too tight" in session.status
    assert not session.set_item_radius(0, -5.0) and "too tight" in session.status
    assert session.items[0].z == 160.0 and session.items[0].param3 == 120.0  # kept as they were
    assert session.set_item_altitude(0, 150.0) and session.set_item_radius(0, 80.0)
    assert (session.items[0].z, session.items[0].param3) == (150.0, 80.0)
    assert session.set_item_radius(0, -80.0) and session.items[0].param3 == -80.0  # counter-clockwise
    assert session.set_item_radius(0, 0.0) and session.items[0].param3 == 0.0  # MAVLink's default
    amsl = replace(session.items[0], frame=mavlink.MAV_FRAME_GLOBAL)  # AMSL: home is 110 m
    session.items[0] = amsl
    assert not session.set_item_altitude(0, 100.0) and "below 110 m AMSL" in session.status


def test_px4_integer_parameters_are_packed_bytewise_and_ardupilots_are_cast():
    """PX4 carries an INT32 parameter's bits in the float (4001 is 5.6e-42 as a float); ArduPilot
    and ppf send the number itself. The GCS shows and sets the integer either way."""
    bits = struct.unpack("<f", struct.pack("<i", 4001))[0]
    for autopilot, wire_value in (
        (mavlink.MAV_AUTOPILOT_PX4, bits),
        (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 4001.0),
    ):
        session = GcsSession()
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_FIXED_WING, autopilot, 0, 0, 3, 3)
        session.handle(_wire(hb, VEHICLE), 0.0)
        value = mavlink.MAVLink_param_value_message(
            b"SYS_AUTOSTART", wire_value, mavlink.MAV_PARAM_TYPE_INT32, 1, 0
        )
        session.handle(_wire(value, VEHICLE), 0.0)
        assert session.model.params["SYS_AUTOSTART"].value == 4001.0
        assert session.set_param("SYS_AUTOSTART", 2.5, 0.0) == (
            [],
            "SYS_AUTOSTART: 2.5 is not a whole number (an integer parameter)",
        )
        msgs, error = session.set_param("SYS_AUTOSTART", 4010.0, 0.0)
        sent = _wire(msgs[0], GCS)
        expected = struct.unpack("<f", struct.pack("<i", 4010))[0] if wire_value == bits else 4010.0
        assert (
            error is None and sent.param_value == expected and sent.param_type == mavlink.MAV_PARAM_TYPE_INT32
        )
        echo = mavlink.MAVLink_param_value_message(
            b"SYS_AUTOSTART", expected, mavlink.MAV_PARAM_TYPE_INT32, 1, 0
        )
        session.handle(_wire(echo, VEHICLE), 1.0)
        assert session.model.messages[-1].text == "SYS_AUTOSTART = 4010"  # confirmed, decoded
    # A vehicle that says so in AUTOPILOT_VERSION (ppf does not: it casts) is decoded bytewise too.
    model = VehicleModel()
    caps = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    model.handle(
        _wire(
            mavlink.MAVLink_autopilot_version_message(caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0),
            VEHICLE,
        ),
        0.0,
    )
    assert model.params_bytewise and not VehicleModel().params_bytewise


def test_a_loaded_file_goes_out_five_at_a_time_and_all_arrive(tmp_path):
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    _exchange(session, ap, session.fetch_params(0.0))
    names = ["GUID_KE", "HOLD_RADIUS", "RTL_ALT", "LAT_K1", "LAT_K2", "ALT_K1", "ALT_K2", "LAT_C0", "ALT_C0",
             "PREF_VMAX", "FS_GPS_TIMEOUT", "FS_GCS_TIMEOUT"]  # fmt: skip
    wanted = {n: round(ap.params.value(n) * 1.1 + 1.0, 3) for n in names}
    (tmp_path / "twelve.parm").write_text("".join(f"{n} {v}\n" for n, v in wanted.items()))
    first = session.load_params(tmp_path / "twelve.parm", 1.0)
    assert len(first) == 5 and len(session.param_queue) == 7
    _exchange(session, ap, first, 1.0)  # each answer lets the next one go
    assert not session.param_queue and not session.param_sets
    assert {n: round(ap.params.value(n), 3) for n in names} == wanted


def test_integer_parameters_survive_the_wire_and_files_exactly(tmp_path):
    """PX4 INT32s whose bits are a float32 signalling NaN (-5000000) or that need 10 digits
    (1234567891), a negative INT8, and an ArduPilot UINT8 out of its range."""
    session = GcsSession()
    hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3)
    session.handle(_wire(hb, VEHICLE), 0.0)
    table = [(b"NAN_BITS", -5000000, mavlink.MAV_PARAM_TYPE_INT32, "<i"),
             (b"TEN_DIGITS", 1234567891, mavlink.MAV_PARAM_TYPE_INT32, "<i"),
             (b"SMALL", -3, mavlink.MAV_PARAM_TYPE_INT8, "<b")]  # fmt: skip
    for index, (name, value, kind, fmt) in enumerate(table):
        bits = struct.unpack("<f", struct.pack(fmt, value).ljust(4, b"\x00"))[0]
        msg = mavlink.MAVLink_param_value_message(name, bits, kind, len(table), index)
        frame = bytearray(msg.pack(VEHICLE))
        frame[10:14] = struct.pack(fmt, value).ljust(4, b"\x00")  # the exact bits, as PX4 sends them
        frame[-2:] = struct.pack("<H", _crc(frame))
        session.handle(mavlink.MAVLink(None, 0, 0).decode(frame), 0.0)
    assert {n: p.value for n, p in session.model.params.items()} == {
        "NAN_BITS": -5000000.0, "TEN_DIGITS": 1234567891.0, "SMALL": -3.0}  # fmt: skip
    assert "cannot be sent bytewise" in session.set_param("NAN_BITS", -5000001.0, 0.0)[1]
    saved = tmp_path / "px4.params"
    assert session.save_params(saved, 0.0)
    assert "\tTEN_DIGITS\t1234567891\t6" in saved.read_text()  # as QGC writes it, no exponent
    (tmp_path / "bom.params").write_bytes(
        b"\xef\xbb\xbf" + saved.read_bytes().replace(b"1234567891", b"1234567892")
    )
    msgs = session.load_params(tmp_path / "bom.params", 1.0)
    assert len(msgs) == 1 and "setting 1, 2 unchanged" in session.status  # float32 would merge them
    ardupilot = GcsSession()
    hb = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3
    )
    ardupilot.handle(_wire(hb, VEHICLE), 0.0)
    value = mavlink.MAVLink_param_value_message(b"SERIAL1_PROT", 2.0, mavlink.MAV_PARAM_TYPE_UINT8, 2, 0)
    ardupilot.handle(_wire(value, VEHICLE), 0.0)
    assert "does not fit the parameter's 8-bit type" in ardupilot.set_param("SERIAL1_PROT", 300.0, 0.0)[1]
    (tmp_path / "one.parm").write_text("SERIAL1_PROT 1\n")
    assert ardupilot.load_params(tmp_path / "one.parm", 0.0) == []  # 1 of 2 fetched: not yet
    assert "fetch all of the vehicle's parameters first" in ardupilot.status


def _crc(frame: bytearray) -> int:
    """MAVLink's X.25 CRC of a PARAM_VALUE frame (without its checksum), with the CRC extra."""
    from pymavlink.generator.mavcrc import x25crc

    crc = x25crc(bytes(frame[1:-2]))
    crc.accumulate(bytes([mavlink.MAVLink_param_value_message.crc_extra]))
    return crc.crc


def test_start_and_pause_are_the_modes_mavsdk_sends():
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    msg = _wire(session.pause(0.0)[0], GCS)
    assert (
        msg.command == mavlink.MAV_CMD_DO_SET_MODE and msg.param1 == mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    )
    reply = ap.on_gcs(msg, 0.0)  # no position yet: the autopilot refuses, the GCS shows why
    for m in reply:
        session.handle(_wire(m, VEHICLE), 0.0)
    assert any("DO_SET_MODE refused" in m.text for m in session.model.messages)


def test_modes_in_each_autopilots_numbering():
    session = GcsSession()
    plane = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
    session.model.handle(_wire(plane, VEHICLE), 0.0)
    start, hold = session.set_mode(Mode.AUTO, "start", 0.0)[0], session.pause(0.0)[0]
    assert (start.param1, start.param2) == (1.0, 10.0)  # ArduPlane AUTO
    assert (hold.param1, hold.param2) == (1.0, 12.0)  # ArduPlane LOITER
    other = GcsSession()
    gimbal = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
    other.model.handle(_wire(gimbal, VEHICLE), 0.0)
    assert other.model.target is None  # not a vehicle
    generic = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_GENERIC, 1, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
    other.model.handle(_wire(generic, VEHICLE), 0.0)
    assert other.set_mode(Mode.AUTO, "start", 0.0) == [] and "mode numbers are unknown" in other.status


def test_start_arms_a_disarmed_vehicle_first_then_asks_for_auto():
    """As QGroundControl's "start mission": ARM, and DO_SET_MODE auto once the arming is taken."""
    ap, session = Autopilot(), GcsSession()
    vehicle = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    for m in vehicle.bundle():  # the flight controller's telemetry: home, position, attitude
        ap.on_vehicle(_wire(m, vehicle.mav))
    items, _ = load_mission(example_path("circle"))
    session.items = items
    _exchange(session, ap, session.start_upload(0.0))
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    assert not session.model.armed
    sent = session.start_mission(0.0)
    assert [(m.command, m.param1) for m in sent] == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)]
    follow = [r for m in ap.on_gcs(_wire(sent[0], GCS), 0.0) for r in session.handle(_wire(m, VEHICLE), 0.0)]
    assert [m.command for m in follow] == [mavlink.MAV_CMD_DO_SET_MODE]
    _exchange(session, ap, follow)
    assert ap.gcs.armed and ap.mode is Mode.AUTO and session.status == "start: accepted"


def test_the_canvas_draws_a_mission_to_fit():
    items, home = load_mission(example_path("circle"))
    session = GcsSession()
    session.items, session.file_home = items, home
    path, owners = session.path()
    assert owners == (0,)  # the circle passes through home, where the drawing starts: no entry leg
    canvas = BrailleCanvas(40, 12)
    points = [pt for seg in path.segments for pt in segment_points(seg)]
    canvas.fit(points)
    for seg in path.segments:
        canvas.polyline(segment_points(seg), 1)
    text = canvas.render({1: "blue"})
    lines = text.plain.split("\n")
    assert len(lines) == 12 and all(len(line) == 40 for line in lines)
    drawn = [(c, r) for (c, r) in canvas.cells]
    cols, rows = [c for c, _ in drawn], [r for _, r in drawn]
    # Fitted with a 5 % margin on the tighter axis (height: 48 dots for a 240 m circle).
    assert min(rows) <= 1 and max(rows) >= 10
    assert min(cols) > 0 and max(cols) < 39  # round: narrower than the box, centred
    # The legend's scale: 240 m over 90 % of 48 dots, two dots a column (the circle is drawn
    # from 200 points, whose extremes here fall 0.003 % short of its diameter).
    assert abs(canvas.metres_per_column - 2 * 240 / (0.9 * 48)) < 1e-4 * 11.1


def test_waypoint_numbers_and_the_way_to_the_current_item():
    items, home = load_mission(example_path("s-path"))
    session = GcsSession()
    session.items, session.file_home = items, home
    canvas = BrailleCanvas(40, 12)
    canvas.fit([(0.0, 0.0), (100.0, 100.0)])
    canvas.polyline([(0.0, 0.0), (100.0, 100.0)], 1)
    canvas.label(50.0, 50.0, "12", 2, yield_to=3)
    line = canvas.render({1: "blue", 2: "bold"}).plain.split("\n")[canvas.to_dot(50.0, 50.0)[1] // 4]
    col = canvas.to_dot(50.0, 50.0)[0] // 2
    assert line[col + 1 : col + 3] == "12" and len(line) == 40  # right of the point, over the line
    canvas.mark(50.0, 50.0 + 2.0 / canvas.scale, 3)  # a higher layer (the vehicle) in the label's cell
    line = canvas.render({1: "blue", 2: "bold"}).plain.split("\n")[canvas.to_dot(50.0, 50.0)[1] // 4]
    assert line[col + 1] != "1" and line[col + 2] == "2"
    assert session.to_current_item() is None  # no position yet
    n, e, _ = home.to_local(items[2].x, items[2].y, home.alt_m)
    session.model.trail.append((n - 300.0, e + 400.0))  # 500 m from item 2
    session.model.mission_current, session.model.ground_speed_m_s = 2, 8.0
    session.model.mode = "hold"  # not going there: no way to the item, the way home instead
    assert session.to_current_item() is None
    session.model.home = home
    here_n, here_e = session.model.trail[-1]
    home_m, bearing = math.hypot(here_n, here_e), math.degrees(math.atan2(-here_e, -here_n)) % 360.0
    assert session.to_home() == (home_m, bearing, home_m / 8.0)  # the HUD's home line
    assert to_go(session) == "→ — (hold)"
    session.model.mode = "rtl"
    assert to_go(session) == f"→ home {home_m:.0f} m {home_m / 8.0:.0f} s"
    session.model.mode = "auto"
    seq, distance, eta = session.to_current_item()
    assert seq == 2 and abs(distance - 500.0) < 1e-6 and abs(eta - 62.5) < 1e-6
    session.items[2] = MissionItem(command=20, x=0.0, y=0.0, z=0.0)  # NAV_RETURN_TO_LAUNCH: no place
    assert session.to_current_item() is None


def test_one_transfer_at_a_time_and_the_vehicle_coming_and_going_is_said():
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    session.open_mission(example_path("s-path"), 0.0)
    assert session.start_upload(0.0) and session.start_download(0.0) == []
    assert session.status == "download: wait for the transfer in progress"
    session.poll(0.5)
    session.poll(10.0)  # no heartbeat for 10 s
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 11.0)
    session.poll(11.0)
    said = [m.text for m in session.model.messages]
    assert any(t.startswith("vehicle 1:1 connected") for t in said)
    assert "vehicle lost: no heartbeat for 3 s" in said and said[-1].startswith("vehicle 1:1 connected")


def test_what_the_operator_types_is_parsed_or_refused_in_one_line():
    from ppf.gcs.inputs import ItemFields, parse_goto, parse_item_edit, parse_number

    assert parse_number("GUID_KE", " 25 ") == 25.0
    with pytest.raises(ValueError, match="GUID_KE: 'x' is not a number"):
        parse_number("GUID_KE", "x")
    assert parse_item_edit(3, "180") == ItemFields(alt_m=180.0)
    assert parse_item_edit(3, "180, -60", "RADIUS") == ItemFields(alt_m=180.0, extra=-60.0)
    assert parse_item_edit(3, " , ", "RADIUS") is None  # blank: nothing to do
    with pytest.raises(ValueError, match=r"item 3: '180 60': expected ALT, LAT LON ALT or 100n 20e ALT$"):
        parse_item_edit(3, "180 60")
    assert parse_goto("120s", 10.0, 400.0) == 120.0 and parse_goto("50%", 10.0, 400.0) == 210.0
    with pytest.raises(ValueError, match=r"go to: must be 0\.\.100 %"):
        parse_goto("150%", 10.0, 400.0)


def test_an_upload_in_flight_says_first_where_the_vehicle_goes_on():
    """Before an in-flight upload the operator is told the vehicle's rule: it goes on at the
    item it is flying if the new mission has it."""
    session = GcsSession()
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    flying = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, base, custom_mode(Mode.AUTO), 4, 3
    )
    session.model.handle(_wire(flying, VEHICLE), 0.0)
    session.model.handle(_wire(mavlink.MAVLink_mission_current_message(3), VEHICLE), 0.0)
    session.items, _ = load_mission(example_path("s-path"))
    session.start_upload(0.0)
    assert session.status.endswith("the vehicle continues at item 3")
    assert any(m.text == "upload in flight: the vehicle continues at item 3" for m in session.model.messages)
    session.items = session.items[:2]  # shorter than the item flown: from the first
    session.upload = None
    assert session.in_flight_upload() == "the vehicle continues at item 0"


def test_a_message_the_vehicle_has_not_yet_is_named_and_no_warning():
    """On connect the GCS asks for HOME_POSITION, which a vehicle without a fix has not got: one
    line naming the message, not a warning "REQUEST_MESSAGE refused"."""
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    _exchange(session, ap, session.poll(0.0))
    texts = [(m.severity, m.text) for m in session.model.messages]
    assert (
        mavlink.MAV_SEVERITY_INFO,
        "HOME_POSITION not available yet (DENIED): it comes when the vehicle has it",
    ) in texts
    assert not [t for _, t in texts if "REQUEST_MESSAGE" in t]


def test_after_a_clear_the_vehicle_has_no_items_on_screen():
    """The Mission tab's "vehicle: N items" follows a clear at once, and MISSION_CURRENT says
    "no mission" (UINT16_MAX, common.xml) rather than a count of 0 ("not supported")."""
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    session.items, _ = load_mission(example_path("s-path"))
    _exchange(session, ap, session.start_upload(0.0))
    session.model.handle(_wire(ap.missions.mission_current(), VEHICLE), 0.0)
    assert session.model.mission_count == 4
    _exchange(session, ap, session.clear_mission(0.0))
    assert session.model.mission_count == 0 and session.status == "the vehicle's mission is cleared"
    assert ap.missions.mission_current().total == 65535
    session.model.mission_count = 4  # a stale count: the next MISSION_CURRENT puts it right
    session.model.handle(_wire(ap.missions.mission_current(), VEHICLE), 0.0)
    assert session.model.mission_count == 0
