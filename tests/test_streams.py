"""What ``ppf sitl`` streams, as a plain pymavlink peer sees it: the tick's three messages every
tick, the rest at their own lower rates, as a Pixhawk streams them (docs/mavlink.md §3.2)."""

from __future__ import annotations

import subprocess
import time
from collections import Counter

from fullstack import ppf
from pymavlink import mavutil

from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import COMPANION
from ppf.transport import free_udp_port

DURATION_S = 4.0


def test_a_pymavlink_peer_sees_each_stream_at_its_rate():
    port = free_udp_port()
    peer = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=COMPANION[0], dialect="common")
    packer = mavlink.MAVLink(None, *COMPANION)
    sitl = subprocess.Popen(
        ppf("sitl", "--link", f"udpout:127.0.0.1:{port}", "--speedup", "0", "--duration", str(DURATION_S)),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    seen: Counter = Counter()
    gps_ticks, answered = [], -1
    deadline = time.monotonic() + 60.0  # a hang fails; the test waits on the SITL's ticks
    try:
        while sitl.poll() is None and time.monotonic() < deadline:
            msg = peer.recv_match(blocking=True, timeout=0.5)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            kind = msg.get_type()
            if kind == "SYSTEM_TIME":
                if msg.time_boot_ms == answered:
                    continue  # a re-sent bundle (it waited a second for us): not a tick
                answered = msg.time_boot_ms
                hil = mavlink.MAVLink_hil_actuator_controls_message(
                    msg.time_boot_ms * 1000, [0.0, 0.0, 0.5] + [0.0] * 13, 0, 1
                )
                peer.write(hil.pack(packer))
                packer.seq = (packer.seq + 1) % 256
            seen[kind] += 1
            if kind == "GPS_RAW_INT":
                gps_ticks.append(msg.time_usec // 1000)
                assert msg.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and msg.satellites_visible > 0
        assert sitl.wait(timeout=10) == 0
    finally:
        if sitl.poll() is None:
            sitl.kill()
        peer.close()
    ticks = round(DURATION_S * 50)  # 50 Hz, t = 0 .. 3.98 s
    assert seen["SYSTEM_TIME"] == seen["ATTITUDE"] == seen["GLOBAL_POSITION_INT"] == ticks
    assert seen["GPS_RAW_INT"] == DURATION_S * 5  # 200 ms, from t = 0
    assert gps_ticks == [200 * k for k in range(round(DURATION_S * 5))]
    assert seen["SERVO_OUTPUT_RAW"] == DURATION_S * 10  # 100 ms
    assert seen["HEARTBEAT"] == DURATION_S  # 1 s
    assert seen["HOME_POSITION"] == DURATION_S / 2  # 2 s
