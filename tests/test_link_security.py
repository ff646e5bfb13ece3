"""Who may command the vehicle (issue 12), on the running stack: real processes, real UDP.

- Without signing, a sender with a sysid outside GCS_SYSID..GCS_SYSID_HI is refused every write
  (parameters, missions, modes, commands, SETUP_SIGNING), and its heartbeats do not keep the
  GCS-loss failsafe away.
- With signing, a rogue (unsigned, with the wrong key, replaying, MAVLink 1), even one that
  claims the ground station's own ids, changes nothing; SETUP_SIGNING is taken only signed.
- On the vehicle link, a forged HEARTBEAT or SYSTEM_TIME from another address changes nothing.
- MAVProxy with the same passphrase flies the vehicle.

Every wait is on a message (a deadline only fails a test that hangs).
"""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from fullstack import CIRCLE, TARGET, running_stack
from mavproxy_console import MavProxyConsole

from ppf.gcs.transfer import MissionUpload
from ppf.missions.examples import example_path
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink, parser
from ppf.protocol.ids import GCS
from ppf.protocol.modes import Mode, custom_mode, set_mode_params
from ppf.protocol.parameters import param_name
from ppf.stack.client import GcsClient
from ppf.stack.fly import FlyOptions, fly
from ppf.telemetry import read_log
from ppf.transport import Link, free_udp_port, reject_kind
from ppf.transport.link import MAX_BATCH
from ppf.transport.signing import (
    KeyFileError,
    SigningMAVLink,
    key_from_passphrase,
    load_key,
    timestamp_now,
    write_key,
)

STRANGER = (200, 190)  # a ground station outside the default GCS_SYSID 245 .. GCS_SYSID_HI 255
AUTO = custom_mode(Mode.AUTO)


def _in_auto(m) -> bool:
    return m.get_type() == "HEARTBEAT" and m.get_srcSystem() == TARGET[0] and m.custom_mode == AUTO


def _param(gcs: GcsClient, name: str) -> float:
    """The vehicle's value of ``name`` (PARAM_REQUEST_READ)."""
    gcs.link.send([mavlink.MAVLink_param_request_read_message(*TARGET, name.encode(), -1)])
    answer = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and param_name(m.param_id) == name)
    return answer.param_value


def _flying_the_circle(gcs: GcsClient) -> tuple[str, int]:
    """Connect, upload the circle, start it; the autopilot's GCS-link address (host, port)."""
    beat = gcs.connect()
    gcs.upload(CIRCLE)
    gcs.start_mission()
    gcs.wait_for(_in_auto, what="auto")
    return beat.link_source


def _writes() -> list:
    """One of every kind of write a ground station can make."""
    return [
        mavlink.MAVLink_param_set_message(*TARGET, b"HOLD_RADIUS", 33.0, mavlink.MAV_PARAM_TYPE_REAL32),
        mavlink.MAVLink_mission_count_message(*TARGET, 1, 0),
        mavlink.MAVLink_mission_clear_all_message(*TARGET, 0),
        mavlink.MAVLink_mission_set_current_message(*TARGET, 2),
        mavlink.MAVLink_set_mode_message(TARGET[0], 1, custom_mode(Mode.HOLD)),
        mavlink.MAVLink_command_long_message(
            *TARGET, mavlink.MAV_CMD_DO_SET_MODE, 0, *set_mode_params(Mode.HOLD), 0, 0, 0, 0
        ),
        mavlink.MAVLink_command_long_message(
            *TARGET, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_command_long_message(
            *TARGET, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_setup_signing_message(*TARGET, list(range(32)), timestamp_now(time.time())),
    ]


def _unchanged(gcs: GcsClient, radius_m: float) -> None:
    """The vehicle still flies the circle in auto, HOLD_RADIUS as it was."""
    gcs.wait_for(_in_auto, what="auto, still")
    assert _param(gcs, "HOLD_RADIUS") == radius_m
    assert gcs.download() == CIRCLE


def test_a_stranger_is_refused_every_write_and_cannot_stand_in_for_the_gcs(tmp_path):
    with running_stack(tmp_path, ("--speedup", "1")) as s, s.client() as gcs:
        address = _flying_the_circle(gcs)
        radius_m = _param(gcs, "HOLD_RADIUS")
        assert gcs.set_param("FS_GCS_TIMEOUT", 3.0) == 3.0  # three of our heartbeats
        assert gcs.set_param("FS_GCS_ACTION", 1.0) == 1.0  # hold on GCS loss
        stranger = Link(f"udpout:{address[0]}:{address[1]}", *STRANGER)
        try:
            said = len(gcs.texts)
            stranger.send(_writes())
            # The answers go where the vehicle's GCS link sends: our ground station hears them.
            # Three commands (COMMAND_ACK) and three mission writes (MISSION_ACK), each DENIED.
            refusals: list = []
            while len(refusals) < 6:
                m = gcs.wait_for(lambda m: m.get_type() in ("COMMAND_ACK", "MISSION_ACK"), what="refusals")
                if m.target_system == STRANGER[0]:
                    refusals.append(m.result if m.get_type() == "COMMAND_ACK" else m.type)
            assert refusals.count(mavlink.MAV_RESULT_DENIED) == 3, refusals
            assert refusals.count(mavlink.MAV_MISSION_DENIED) == 3, refusals
            assert "(GCS_SYSID 245..255)" in gcs.wait_text("from sysid 200", after=said)
            _unchanged(gcs, radius_m)
            # Our ground station falls silent while the stranger keeps beating: the vehicle
            # still declares its GCS lost and holds.
            gcs.speaking, silent = False, len(gcs.texts)
            beat = mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3
            )
            stop = threading.Event()

            def beating() -> None:
                while not stop.wait(0.2):
                    stranger.send([beat])

            beater = threading.Thread(target=beating, daemon=True)
            beater.start()
            try:
                assert "holding" in gcs.wait_text("GCS link lost", after=silent)
            finally:
                stop.set()
                beater.join()
        finally:
            stranger.close()


def _key_file(path: Path, passphrase: str) -> Path:
    write_key(path, key_from_passphrase(passphrase))
    return path


def _mavlink1_frames() -> bytes:
    """Writes as MAVLink 1 frames from the ground station's own ids (MAVLink 1 cannot be signed)."""
    from pymavlink.dialects.v10 import common as v1

    mav = v1.MAVLink(None, *GCS)
    msgs = [
        v1.MAVLink_param_set_message(*TARGET, b"HOLD_RADIUS", 33.0, v1.MAV_PARAM_TYPE_REAL32),
        v1.MAVLink_mission_clear_all_message(*TARGET),
        v1.MAVLink_set_mode_message(TARGET[0], 1, custom_mode(Mode.HOLD)),
        v1.MAVLink_command_long_message(
            *TARGET, v1.MAV_CMD_DO_SET_MODE, 0, *set_mode_params(Mode.HOLD), 0, 0, 0, 0
        ),
    ]
    return b"".join(bytes(m.pack(mav)) for m in msgs)


def test_with_signing_a_rogue_changes_nothing(tmp_path):
    key_file = _key_file(tmp_path / "signing.key", "correct horse battery staple")
    with running_stack(tmp_path, ("--speedup", "1"), signing_key=key_file) as s, s.client() as gcs:
        assert gcs.link.signed
        address = _flying_the_circle(gcs)  # every link signed: the stack flies as without
        radius_m = _param(gcs, "HOLD_RADIUS")
        url = f"udpout:{address[0]}:{address[1]}"
        unsigned, wrong, replaying = (Link(url, *GCS) for _ in range(3))
        wrong.enable_signing(key_from_passphrase("a wrong guess"))
        # The right key, our own ids, timestamps from a minute ago: what a recording of our
        # ground station's frames played back would be.
        replaying.enable_signing(load_key(key_file), timestamp_now(time.time() - 60.0))
        try:
            said = len(gcs.texts)
            for rogue in (unsigned, wrong, replaying):
                rogue.send(_writes())
            unsigned.conn.write(_mavlink1_frames())
            for kind in ("unsigned", "bad signature", "replayed", "MAVLink 1 frame"):
                assert "gcs link: dropped" in gcs.wait_text(f"{kind} so far)", after=said)
            _unchanged(gcs, radius_m)
            assert not [t for t in gcs.texts[said:] if "GCS link lost" in t or "mode" in t.lower()]
        finally:
            for rogue in (unsigned, wrong, replaying):
                rogue.close()


def test_setup_signing_is_taken_only_over_a_signed_link(tmp_path):
    key_file = _key_file(tmp_path / "gcs.key", "first passphrase")
    old_key = load_key(key_file)
    with (
        running_stack(tmp_path, ("--speedup", "1"), ("--signing-key", str(key_file))) as s,
        GcsClient(s.gcs_url, alive=s.check, signing_key=old_key) as gcs,
    ):
        address = gcs.connect().link_source
        new_key = key_from_passphrase("second passphrase")
        setup = mavlink.MAVLink_setup_signing_message(*TARGET, list(new_key), timestamp_now(time.time()))
        said = len(gcs.texts)
        plain = Link(f"udpout:{address[0]}:{address[1]}", *GCS)
        try:
            plain.send([setup])  # in the clear: dropped by the link, never read
            gcs.wait_text("unsigned so far)", after=said)
        finally:
            plain.close()
        assert load_key(key_file) == old_key
        gcs.link.send([setup])  # signed with the old key: taken
        gcs.wait_text("signing key changed by the ground station", after=said)
        # The autopilot now signs with the new key and keeps it in its key file.
        gcs.link.enable_signing(new_key)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == TARGET[0])
        assert load_key(key_file) == new_key
        assert oct(os.stat(key_file).st_mode & 0o777) == "0o600"


def test_a_key_file_others_can_read_is_refused_in_one_line(tmp_path):
    key_file = _key_file(tmp_path / "open.key", "visible")
    os.chmod(key_file, 0o644)
    with pytest.raises(KeyFileError, match="chmod 600"):
        load_key(key_file)
    for command in ("autopilot", "sitl", "gcs"):
        run = subprocess.run(
            [sys.executable, "-m", "ppf", command, "--signing-key", str(key_file)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        lines = run.stderr.strip().splitlines()
        assert run.returncode != 0 and len(lines) == 1 and "chmod 600" in lines[0], run.stderr
    # One file for both of the autopilot's links would have SETUP_SIGNING change both: refused.
    os.chmod(key_file, 0o600)
    both = ["--signing-key", str(key_file), "--vehicle-signing-key", str(key_file)]
    run = subprocess.run(
        [sys.executable, "-m", "ppf", "autopilot", *both], capture_output=True, text=True, timeout=60
    )
    lines = run.stderr.strip().splitlines()
    assert run.returncode != 0 and len(lines) == 1 and "a file of its own" in lines[0], run.stderr


def test_the_key_from_a_passphrase_is_mavproxys():
    signing = pytest.importorskip("MAVProxy.modules.mavproxy_signing")
    passphrase = "the same passphrase"
    mavproxy_key = signing.SigningModule.passphrase_to_key(None, passphrase)
    assert key_from_passphrase(passphrase) == mavproxy_key


def test_a_forged_far_future_timestamp_does_not_silence_a_stream():
    """pymavlink records a stream's timestamp before it checks the signature; ppf checks first,
    so a forged frame cannot make every later genuine frame look like a replay."""
    key = key_from_passphrase("k")
    t0 = timestamp_now(time.time())
    sender = SigningMAVLink(None, *GCS)
    sender.enable_signing(key, t0)
    forger = SigningMAVLink(None, *GCS)
    forger.enable_signing(key_from_passphrase("not k"), t0 + 10**12)  # far in the future
    reader = SigningMAVLink(None, *TARGET)
    reader.robust_parsing = True  # as ppf's links parse: a refused frame is BAD_DATA
    reader.enable_signing(key, t0)
    beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3)
    assert [m.get_type() for m in reader.parse_buffer(bytes(beat.pack(sender))) or []] == ["HEARTBEAT"]
    forged = bytes(beat.pack(forger))
    assert [m.get_type() for m in reader.parse_buffer(forged) or []] == ["BAD_DATA"]
    assert reader.refusal == "bad signature"
    genuine = bytes(beat.pack(sender))
    assert [m.get_type() for m in reader.parse_buffer(genuine) or []] == ["HEARTBEAT"]
    assert [m.get_type() for m in reader.parse_buffer(genuine) or []] == ["BAD_DATA"]  # the same again
    assert reader.refusal == "replayed"


def test_a_forged_heartbeat_or_system_time_on_the_vehicle_link_changes_nothing(tmp_path):
    # 4× real time: every wait is on sim time or a message, so the pace changes nothing but the wall
    with running_stack(tmp_path, ("--speedup", "4")) as s, s.client() as gcs:
        _flying_the_circle(gcs)
        gcs.wait_sim_time(5.0)
        port = int(s.autopilot_end.rsplit(":", 1)[1])
        forger = Link(f"udpout:127.0.0.1:{port}", *TARGET)  # the flight controller's own ids
        try:
            said = len(gcs.texts)
            fc = mavlink.MAV_AUTOPILOT_GENERIC
            forged = [
                mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_PARAFOIL, fc, 0, 0, 4, 3),
                *[mavlink.MAVLink_system_time_message(0, 0) for _ in range(5)],  # "time went back"
                mavlink.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 0),
            ]
            t_forged_ms = gcs.sim_time_ms
            forger.send(forged)
            line = gcs.wait_text("not the flight controller", after=said)
            assert "vehicle link: dropped" in line
            gcs.wait_sim_time(t_forged_ms / 1000.0 + 5.0)  # five more seconds of flight
            gcs.wait_for(_in_auto, what="auto, still")
            assert not [t for t in gcs.texts[said:] if "reboot" in t or "time went back" in t]
            position = gcs.wait_for(lambda m: m.get_type() == "GLOBAL_POSITION_INT")
            assert abs(position.lat / 1e7 - CIRCLE[0].x) < 0.02  # where it flies, not at 0°
            # The forger got no actuator command: they go to the flight controller only.
            heard = [m.get_type() for m in forger.receive()]
            assert "HIL_ACTUATOR_CONTROLS" not in heard and "SET_ACTUATOR_CONTROL_TARGET" not in heard
        finally:
            forger.close()


def test_mavproxy_with_the_same_passphrase_flies_the_vehicle(tmp_path):
    passphrase = "swordfish"
    key_file = _key_file(tmp_path / "signing.key", passphrase)  # ppf signing-key FILE --passphrase
    mission = example_path("circle").with_suffix(".waypoints")  # WPL 110, home first (MAVProxy's)
    # 4× real time: START_DELAY's 20 s before "control active" take 5 s of the test's wall clock
    with running_stack(tmp_path, ("--speedup", "4"), signing_key=key_file) as s:
        mavproxy = MavProxyConsole(s.gcs_url, tmp_path)
        try:
            mavproxy.wait_line("Detected vehicle 1:1")
            # Without the key its frames are dropped (and the vehicle says so, signed: MAVProxy
            # reads signed frames without checking them).
            mavproxy.wait_line("gcs link: dropped unsigned")
            mavproxy.wait_line("GPS lock")  # the vehicle has a position: a mission can start
            mavproxy.type(f"signing key {passphrase}")
            mark = mavproxy.type(f"wp load {mission}")
            mavproxy.wait_line("AP: mission accepted", after=mark)
            mark = mavproxy.type("long COMPONENT_ARM_DISARM 1")  # its arm module is not loaded here
            mavproxy.wait_line("AP: armed", after=mark)
            mark = mavproxy.type("long MISSION_START 0 0")
            mavproxy.wait_line("MISSION_START: ACCEPTED", after=mark)
            mavproxy.wait_line("AP: mission started", after=mark)
            mavproxy.wait_line("AP: control active", after=mark)  # the controllers fly it
            mavproxy.wait_line("waypoint 1", after=mark)  # MISSION_CURRENT: on to the circle
        finally:
            mavproxy.close()


def test_ppf_fly_signing_flies_bit_for_bit_as_unsigned(tmp_path):
    """Signing changes who is heard, never what is flown: the same truth, tick for tick."""
    truths = []
    for signing in (False, True):
        out = tmp_path / ("signed" if signing else "plain")
        options = FlyOptions(example_path("circle"), duration_s=30.0, out=out, quiet=True, signing=signing)
        result = fly(options)
        sitl_log = next(p for p in result.logs if p.endswith("sitl.mcap"))
        truths.append([r.data for r in read_log(sitl_log).records if r.topic == topics.SITL_TRUTH])
    assert len(truths[0]) == 1500 and truths[0] == truths[1]  # 30 s at 50 Hz
    for name in ("signing.key", "vehicle-signing.key"):  # one key per link, owner-only
        key = tmp_path / "signed" / name
        assert load_key(key) and oct(os.stat(key).st_mode & 0o777) == "0o600"
    assert load_key(tmp_path / "signed" / "signing.key") != load_key(
        tmp_path / "signed" / "vehicle-signing.key"
    )


def test_a_restarted_autopilot_locks_onto_the_waiting_sitl_again(tmp_path):
    """A lockstep SITL holds its tick when the autopilot dies and re-sends it each second, with a
    HEARTBEAT: the new autopilot locks onto its flight controller by it, and the flight goes on."""
    with running_stack(tmp_path, ("--speedup", "1")) as s, s.client() as gcs:
        gcs.connect()
        gcs.wait_sim_time(2.0)
        s.kill("autopilot")
        held_ms = gcs.sim_time_ms
        s.start("autopilot", s.autopilot_command())
        said = len(gcs.texts)
        gcs.wait_text("vehicle link: flight controller 1/1", after=said)
        gcs.wait_sim_time(held_ms / 1000.0 + 3.0)  # lockstep goes on


def _udp_pair() -> tuple[Link, socket.socket, tuple[str, int]]:
    port = free_udp_port()
    link = Link(f"udpin:127.0.0.1:{port}", *TARGET)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.bind(("127.0.0.1", 0))
    return link, sender, ("127.0.0.1", port)


def _drain(link: Link, expect: int) -> list:
    """Receive until ``expect`` messages or refusals have come (or nothing more does)."""
    got: list = []
    for _ in range(1000):
        batch = link.receive()
        got += batch + link.pop_rejects()
        if len(got) >= expect:
            break
        select.select([link.fileno()], [], [], 0.05)
    return got


def test_a_link_reads_at_most_a_budget_of_frames_a_turn():
    """A datagram packed with frames (a flood in one) is read up to MAX_BATCH frames; the rest
    of it is refused as a flood, and a sender of nothing usable is not made a peer."""
    link, sender, address = _udp_pair()
    try:
        mav = parser(*GCS)
        beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3)
        packed = b"".join(bytes(beat.pack(mav)) for _ in range(60_000 // 21))
        sender.sendto(b"\xff" * 100, address)  # garbage first: no frame, no peer
        sender.sendto(packed, address)
        select.select([link.fileno()], [], [], 5.0)
        got: list = []
        for _ in range(100):
            got += link.receive()
            if got:
                break
            select.select([link.fileno()], [], [], 0.05)
        rejects = link.pop_rejects()
        assert len(got) + len(rejects) - 1 == MAX_BATCH  # frames and refusals share the budget
        assert len(got) >= MAX_BATCH - 2
        assert [reject_kind(r) for _, r in rejects][-1] == "flood"
        assert link.conn.clients == {sender.getsockname()}  # the heartbeats' sender only
    finally:
        link.close()
        sender.close()


def test_on_a_signed_link_a_message_of_an_unknown_id_is_refused():
    """pymavlink returns a message of an id it lacks before it checks a signature or a CRC: on a
    signed link that is a frame nobody can vouch for."""
    link, sender, address = _udp_pair()
    try:
        link.enable_signing(key_from_passphrase("k"))
        unknown = bytes([0xFD, 1, 0, 0, 0, 255, 190]) + (703710).to_bytes(3, "little") + b"\x07\0\0"
        sender.sendto(unknown, address)
        got = _drain(link, 1)
        assert [type(g) for g in got] == [tuple] and got[0][1] == "unsigned"
    finally:
        link.close()
        sender.close()


def test_a_strangers_refusal_does_not_end_our_upload():
    """The vehicle answers a stranger's MISSION_COUNT with DENIED to the stranger; on a shared
    radio our ground station hears it, and must not take it for the end of its own upload."""
    up = MissionUpload(CIRCLE, TARGET)
    vehicle = parser(*TARGET)
    reader = parser()

    def heard(msg):
        return reader.parse_buffer(bytes(msg.pack(vehicle)))[0]

    up.start(0.0)
    denied = mavlink.MAVLink_mission_ack_message(*STRANGER, mavlink.MAV_MISSION_DENIED, 0)
    assert up.handle(heard(denied), 0.1) == [] and not up.done
    request = mavlink.MAVLink_mission_request_int_message(*GCS, 0, 0)
    assert up.handle(heard(request), 0.2)  # our own request is answered
    assert not up.done
