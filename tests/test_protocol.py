"""The protocol layer's paired codecs round-trip through real pymavlink frames (Hypothesis), and
its inbound check refuses what cannot be true without ever raising.

Every tolerance below is the wire's own resolution: 1e-7° of latitude is 1.11 cm (rounding:
half of it), 1e-7° of longitude at 60° is 0.56 cm; altitudes travel in mm, velocities in cm/s,
angles and controls as float32 (relative 2^-24 ≈ 6e-8), PWM in whole µs (1/1000 of the range).
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ppf.missions.geo import Home
from ppf.missions.model import MissionItem
from ppf.protocol import actuators, inbound, missions, modes, nmea, parameters, sensors, statustext
from ppf.protocol.dialect import enum_name, mavlink, parser, republish

SENDER = parser(1, 1)


def wire(msg):
    """``msg`` as a receiver decodes it: packed into a frame, parsed from the bytes."""
    frame = bytes(msg.pack(SENDER))
    decoded = parser(255, 190).parse_buffer(frame)
    assert decoded is not None and len(decoded) == 1
    return decoded[0]


finite = st.floats(allow_nan=False, allow_infinity=False)
homes = st.builds(
    Home,
    st.floats(-60.0, 60.0),
    st.floats(-179.0, 179.0),
    st.floats(-400.0, 5000.0),
)
# A mission's reach: 20 km about home, up to 5 km above it, and a parafoil's speeds.
positions = st.tuples(st.floats(-2e4, 2e4), st.floats(-2e4, 2e4), st.floats(-5000.0, 0.0))
velocities = st.tuples(st.floats(-300.0, 300.0), st.floats(-300.0, 300.0), st.floats(-300.0, 300.0))
angles = st.tuples(st.floats(-math.pi, math.pi), st.floats(-math.pi / 2, math.pi / 2), st.floats(-50.0, 50.0))


# ---- modes -------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", list(modes.Mode))
def test_every_mode_round_trips_through_heartbeat_and_set_mode(mode):
    params = modes.set_mode_params(mode)
    cmd = wire(
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, *params, 0, 0, 0, 0)
    )
    assert modes.decode_set_mode(cmd.param1, cmd.param2, cmd.param3) is mode
    hb = wire(mavlink.MAVLink_heartbeat_message(28, 0, 1, modes.custom_mode(mode), 3, 3))
    assert modes.mode_of(hb.custom_mode) is mode


@given(st.floats(), st.floats(), st.floats())
def test_any_set_mode_params_decode_to_a_mode_or_none(base, main, sub):
    assert modes.decode_set_mode(base, main, sub) in (None, *modes.Mode)


# ---- vehicle sensors ---------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(home=homes, position=positions, velocity=velocities, t_ms=st.integers(0, 2**32 - 1))
def test_global_position_round_trips_to_the_wire_resolution(home, position, velocity, t_ms):
    fields = sensors.global_position_fields(t_ms, position, velocity, home)
    msg = wire(mavlink.MAVLink_global_position_int_message(**fields))
    assert inbound.check(msg) is None
    (n, e, d), (vn, ve, vd) = sensors.position_from_global_int(msg, home)
    assert abs(n - position[0]) <= 0.0056 and abs(e - position[1]) <= 0.0056  # half of 1e-7° at 60°
    assert abs(d - position[2]) <= 0.0005 + 1e-9  # half a mm, and the doubles' rounding
    for got, sent in zip((vn, ve, vd), velocity, strict=True):
        assert abs(got - sent) <= 0.005 + 1e-12  # cm/s
    # Quantisation is a projection: what was decoded encodes to the very same integers.
    again = sensors.global_position_fields(t_ms, (n, e, d), (vn, ve, vd), home)
    assert {k: again[k] for k in ("lat", "lon", "relative_alt", "vx", "vy", "vz")} == {
        k: fields[k] for k in ("lat", "lon", "relative_alt", "vx", "vy", "vz")
    }


@settings(max_examples=300, deadline=None)
@given(attitude=angles, rates=st.tuples(finite, finite, finite).filter(lambda r: max(map(abs, r)) < 1e30))
def test_attitude_round_trips_as_float32_with_yaw_wrapped(attitude, rates):
    msg = wire(mavlink.MAVLink_attitude_message(**sensors.attitude_fields(20, attitude, rates)))
    roll, pitch, yaw = sensors.attitude_from(msg)
    assert roll == sensors.f32(attitude[0]) and pitch == sensors.f32(attitude[1])
    wrapped = math.remainder(attitude[2], 2 * math.pi)
    assert abs(math.remainder(yaw - wrapped, 2 * math.pi)) <= 4e-7  # float32 of an angle ≤ π
    assert -math.pi - 1e-6 <= yaw <= math.pi + 1e-6


@given(home=homes, t_us=st.integers(0, 2**63 - 1))
def test_home_position_round_trips_to_the_wire_resolution(home, t_us):
    got = sensors.home_from(wire(sensors.home_position_message(home, t_us)))
    assert abs(got.lat_deg - home.lat_deg) <= 0.5e-7 and abs(got.lon_deg - home.lon_deg) <= 0.5e-7
    assert abs(got.alt_m - home.alt_m) <= 0.0005 + 1e-12  # half a mm, and the doubles' rounding


@settings(max_examples=200, deadline=None)
@given(home=homes, position=positions, velocity=velocities, t_s=st.floats(0.0, 86000.0))
def test_nmea_gga_and_rmc_round_trip_to_their_resolution(home, position, velocity, t_s):
    reader = nmea.NmeaReader(home, nmea.NmeaFix())
    reader.feed("".join(nmea.sentences(t_s, position, velocity, home)))
    assert reader.epochs == 1 and reader.checksum_errors == reader.parse_errors == 0
    n, e, d = reader.fix.position_ned_m
    # 6 decimals of a minute of arc: 1.85 mm of latitude; the altitude has 3 decimals.
    assert (
        abs(n - position[0]) <= 0.0011 and abs(e - position[1]) <= 0.0011 and abs(d - position[2]) <= 0.0006
    )
    vn, ve = reader.fix.velocity_ne_m_s
    speed = math.hypot(velocity[0], velocity[1])
    # 0.001 kn is 0.51 mm/s (half: 0.26); 0.01° of course moves the vector by speed · 8.7e-5 rad.
    assert math.hypot(vn - velocity[0], ve - velocity[1]) <= 0.0003 + speed * 0.9e-4


# ---- actuators ---------------------------------------------------------------------------------

controls = st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))


@settings(max_examples=200, deadline=None)
@pytest.mark.parametrize("backend", actuators.BACKENDS)
@given(sent=controls)
def test_every_backend_round_trips_to_its_resolution(backend, sent):
    got = [0.0, 0.0, 0.0]
    commanded = set()
    for msg in actuators.encode(backend, sent, lockstep=True):
        setting = actuators.decode(wire(msg))
        assert setting is not None
        for index, value in setting.values.items():
            got[index] = value
        commanded |= set(setting.commanded)
    assert commanded == {0, 1, 2}  # one command set sets every output: a lockstep tick's answer
    # float32; float32 of 2x − 1; half a µs of a 1000 µs range (and the doubles' rounding).
    tolerance = {"sitl": 6e-8, "px4": 1.2e-7, "ardupilot": 0.0005 + 1e-12, "rc-override": 0.0005 + 1e-12}[
        backend
    ]
    assert all(abs(g - s) <= tolerance for g, s in zip(got, sent, strict=True)), (got, sent)


@given(st.tuples(st.floats(), st.floats(), st.floats()))
def test_no_backend_ever_sends_nan_or_out_of_range(raw):
    assert all(0.0 <= v <= 1.0 for v in actuators.sanitize(*raw))
    for backend in actuators.BACKENDS:
        for msg in actuators.encode(backend, raw):
            setting = actuators.decode(wire(msg))
            assert all(0.0 <= v <= 1.0 for v in setting.values.values())


def test_what_a_flight_controller_refuses():
    unwired = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_DO_SET_SERVO, 0, 9, 1500, 0, 0, 0, 0, 0
    )
    with pytest.raises(actuators.ActuatorError):
        actuators.decode(wire(unwired))
    set2 = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_ACTUATOR, 0, 0, 0, 0, 0, 0, 0, 1)
    with pytest.raises(actuators.ActuatorError):
        actuators.decode(wire(set2))
    other = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 4, 0, 0, 0, 0)
    assert actuators.decode(wire(other)) is None


# ---- STATUSTEXT --------------------------------------------------------------------------------

texts = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=400)


@settings(max_examples=300, deadline=None)
@given(text=texts, text_id=st.integers(1, 65535), severity=st.integers(0, 7))
def test_statustext_chunks_join_back_to_the_text(text, text_id, severity):
    joiner = statustext.Joiner()
    done = []
    for msg in statustext.chunks(severity, text, text_id):
        received = wire(msg)
        assert len(statustext.text_bytes(received)) <= statustext.CHUNK_BYTES
        done += joiner.feed(received)
    assert done == [(severity, text)]


@given(text=st.text(st.characters(codec="ascii", blacklist_characters="\x00"), min_size=101, max_size=300))
def test_a_lost_chunk_is_marked_and_the_rest_is_not_lost(text):
    chunk_list = statustext.chunks(4, text, 9)
    joiner = statustext.Joiner()
    done = []
    for k, msg in enumerate(chunk_list):
        if k != 1:
            done += joiner.feed(wire(msg))
    assert len(done) == 2 and done[0][1].endswith(" [...]") and done[1][1].startswith("[...] ")


# ---- parameters --------------------------------------------------------------------------------

INT_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8: (0, 2**8 - 1),
    mavlink.MAV_PARAM_TYPE_INT8: (-(2**7), 2**7 - 1),
    mavlink.MAV_PARAM_TYPE_UINT16: (0, 2**16 - 1),
    mavlink.MAV_PARAM_TYPE_INT16: (-(2**15), 2**15 - 1),
    mavlink.MAV_PARAM_TYPE_UINT32: (0, 2**32 - 1),
    mavlink.MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}


@settings(max_examples=400, deadline=None)
@given(data=st.data(), kind=st.sampled_from(sorted(INT_TYPES)), bytewise=st.booleans())
def test_integer_parameters_round_trip_bytewise_and_cast(data, kind, bytewise):
    low, high = INT_TYPES[kind]
    value = data.draw(st.integers(low, high))
    if not bytewise:
        assume(abs(value) <= 2**24)  # a C cast through float32 is exact up to 2^24
    try:
        on_wire = parameters.param_to_wire(float(value), kind, bytewise)
    except ValueError:  # bits that make a signalling NaN: refused before sending, never mangled
        assert bytewise
        return
    msg = wire(mavlink.MAVLink_param_value_message(b"X", on_wire, kind, 1, 0))
    got = parameters.param_from_wire(msg.param_value, kind, bytewise, parameters.value_bytes(msg))
    assert got == value


@given(finite.filter(lambda v: abs(v) < 3e38))
def test_real_parameters_round_trip_as_float32(value):
    msg = wire(parameters.param_value_message("GUID_KE", value, 1, 30))
    assert parameters.param_name(msg.param_id) == "GUID_KE"
    assert msg.param_value == struct.unpack("<f", struct.pack("<f", value))[0]


def test_the_schema_names_fit_mavlink_and_the_ranges_are_sane():
    for s in parameters.SCHEMA:
        assert 0 < len(s.name) <= 16 and s.low <= s.high and s.description
        assert s.check(s.low) is None and s.check(s.high) is None
        assert s.check(math.nan) is not None and s.check(s.high + 1) is not None


# ---- mission items -----------------------------------------------------------------------------

items = st.builds(
    MissionItem,
    st.sampled_from((16, 17, 18, 19, 36)),
    st.floats(-90.0, 90.0),
    st.floats(-180.0, 180.0),
    st.floats(-1e4, 1e4),
    st.sampled_from((0, 3, 5, 6, 10)),
    st.floats(-1e4, 1e4),
    st.floats(-1e4, 1e4),
    st.floats(-1e4, 1e4),
    st.floats(-1e4, 1e4),
    st.integers(0, 1),
)


@settings(max_examples=300, deadline=None)
@given(item=items, seq=st.integers(0, 999), integer=st.booleans())
def test_mission_items_round_trip_to_the_wire_resolution(item, seq, integer):
    msg = wire(missions.item_message((1, 1), seq, item, integer=integer))
    assert msg.seq == seq
    got = missions.item_from_message(msg)
    f32 = sensors.f32
    if integer:  # 1e-7° integers; the rest float32
        assert (got.x, got.y) == (round(item.x * 1e7) / 1e7, round(item.y * 1e7) / 1e7)
    else:
        assert (got.x, got.y) == (f32(item.x), f32(item.y))
    assert (got.z, got.param1, got.param2, got.param3, got.param4) == tuple(
        f32(v) for v in (item.z, item.param1, item.param2, item.param3, item.param4)
    )
    assert (got.command, got.frame, got.autocontinue) == (item.command, item.frame, item.autocontinue)


# ---- the inbound check, and the dialect ----------------------------------------------------------


@given(
    lat=st.integers(-(2**31), 2**31 - 1),
    lon=st.integers(-(2**31), 2**31 - 1),
    roll=st.floats(width=32),
    fix=st.integers(0, 255),
)
def test_the_inbound_check_refuses_what_cannot_be_true_and_never_raises(lat, lon, roll, fix):
    position = wire(mavlink.MAVLink_global_position_int_message(0, lat, lon, 0, 0, 0, 0, 0, 0))
    ok = abs(lat) <= 90e7 and abs(lon) <= 180e7
    assert (inbound.check(position) is None) == ok
    attitude = wire(mavlink.MAVLink_attitude_message(0, roll, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert (inbound.check(attitude) is None) == (math.isfinite(roll) and abs(roll) <= 2 * math.pi)
    gps = wire(mavlink.MAVLink_gps_raw_int_message(0, fix, 0, 0, 0, 0, 0, 0, 0, 0))
    assert (inbound.check(gps) is None) == (fix <= 8)


def test_the_dialect_is_mavlink_2_and_names_things():
    frame = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(parser(255, 190)))
    assert frame[0] == 0xFD  # MAVLink 2, whatever the environment says
    assert enum_name("MAV_CMD", mavlink.MAV_CMD_DO_SET_MODE) == "DO_SET_MODE"
    assert enum_name("MAV_CMD", 99999) == "99999"
    hb = wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    assert republish(hb).to_dict() == hb.to_dict()
