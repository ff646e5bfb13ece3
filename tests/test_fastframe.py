"""The tick's fast path (ppf.transport.fastframe) against pymavlink, byte for byte and object for
object: packed frames, parsed messages, signed and unsigned, and every frame the fast path must
leave to pymavlink (so its refusals keep their reasons)."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf.protocol.dialect import mavlink
from ppf.transport import Link, free_udp_port
from ppf.transport.fastframe import TICK_TYPES, FastFrames
from ppf.transport.signing import SigningMAVLink, key_from_passphrase

KEY = key_from_passphrase("fast path")
T0 = 123_456_789  # a signing timestamp, 10 µs units


def ends(signed: bool, ids=(1, 1)) -> tuple[SigningMAVLink, SigningMAVLink]:
    """Two packers (or parsers) in the same state: one for pymavlink, one for the fast path."""
    pair = SigningMAVLink(None, *ids), SigningMAVLink(None, *ids)
    for mav in pair:
        mav.robust_parsing = True
        if signed:
            mav.enable_signing(KEY, T0)
    return pair


def f32s(n):
    return st.lists(st.floats(width=32, allow_nan=False), min_size=n, max_size=n)


def u(bits):
    return st.integers(0, 2**bits - 1)


def i(bits):
    return st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)


MESSAGES = st.one_of(
    st.builds(lambda t, f: mavlink.MAVLink_attitude_message(t, *f), u(32), f32s(6)),
    st.builds(
        lambda t, ll, alts, v, h: mavlink.MAVLink_global_position_int_message(t, *ll, *alts, *v, h),
        u(32),
        st.tuples(i(32), i(32)),
        st.tuples(i(32), i(32)),
        st.tuples(i(16), i(16), i(16)),
        u(16),
    ),
    st.builds(mavlink.MAVLink_system_time_message, u(64), u(32)),
    st.builds(
        lambda t, c, mode, flags: mavlink.MAVLink_hil_actuator_controls_message(t, c, mode, flags),
        u(64),
        f32s(16),
        u(8),
        u(64),
    ),
)


def state(msg) -> tuple:
    """What pymavlink leaves on a message it packed or parsed."""
    h = msg.get_header()
    header = (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent)
    return (
        msg.to_dict(), bytes(msg.get_msgbuf()), bytes(msg.get_payload()), msg.get_crc(), msg.get_signed(),
        msg.get_link_id(), header,
    )  # fmt: skip


@pytest.mark.parametrize("signed", [False, True])
@settings(max_examples=150, deadline=None)
@given(msgs=st.lists(MESSAGES, min_size=1, max_size=6), seq=u(8))
def test_packing_is_pymavlinks_byte_for_byte(signed, msgs, seq):
    slow, fast_mav = ends(signed)
    slow.seq = fast_mav.seq = seq
    fast = FastFrames(fast_mav)
    for msg in msgs:
        expected = bytes(msg.pack(slow))
        before = state(msg)
        assert fast.pack(msg) == expected
        assert state(msg) == before  # the same header, buffer, payload and CRC left on the message
        slow.seq = fast_mav.seq = (slow.seq + 1) % 256
    assert fast_mav.signing.timestamp == slow.signing.timestamp  # one timestamp step per signed frame


@pytest.mark.parametrize("signed", [False, True])
@settings(max_examples=150, deadline=None)
@given(msgs=st.lists(MESSAGES, min_size=1, max_size=6))
def test_parsing_is_pymavlinks_message_for_message(signed, msgs):
    sender = ends(signed)[0]
    data = b""
    for msg in msgs:
        data += bytes(msg.pack(sender))
        sender.seq = (sender.seq + 1) % 256
    slow, fast_mav = ends(signed, (255, 191))
    expected = slow.parse_buffer(data)
    out: list = []
    assert FastFrames(fast_mav).parse(data, 64, out) == len(data)
    assert [state(m) for m in out] == [state(m) for m in expected]
    assert [type(m) for m in out] == [type(m) for m in expected]
    assert fast_mav.signing.stream_timestamps == slow.signing.stream_timestamps


def test_the_fast_types_are_the_ticks_and_nothing_else_is_taken():
    assert {c.msgname for c in TICK_TYPES} == {
        "ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME", "HIL_ACTUATOR_CONTROLS",
    }  # fmt: skip
    other = mavlink.MAVLink_heartbeat_message(28, 0, 0, 0, 4, 3)
    slow, fast_mav = ends(False)
    assert FastFrames(fast_mav).pack(other) == bytes(other.pack(slow))  # pymavlink's own pack
    out: list = []
    assert FastFrames(fast_mav).parse(bytes(other.pack(slow)), 64, out) == 0 and out == []


def frame(msg, mav) -> bytes:
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def datagrams(signed: bool) -> list[bytes]:
    """Datagrams that mix the tick's frames with everything the fast path must hand over."""
    mav = ends(signed)[0]
    att = lambda: frame(mavlink.MAVLink_attitude_message(20, 0.1, -0.2, 3.0, 0.0, 0.0, 0.0), mav)  # noqa: E731
    tick = lambda: frame(mavlink.MAVLink_system_time_message(0, 20), mav)  # noqa: E731
    beat = frame(mavlink.MAVLink_heartbeat_message(28, 0, 0, 0, 4, 3), mav)
    good = att()
    bad_crc = bytearray(att())
    bad_crc[12] ^= 0xFF
    unsigned = frame(mavlink.MAVLink_system_time_message(0, 40), SigningMAVLink(None, 1, 1))
    mav1 = mavlink.MAVLink(None, 1, 1)
    v1 = bytes(mavlink.MAVLink_system_time_message(0, 60).pack(mav1, force_mavlink1=True))
    forged = bytearray(tick())
    forged[-1] ^= 0x01  # a wrong signature (or, unsigned, a wrong CRC byte)
    # SYSTEM_TIME with a 13th payload byte, its CRC made right: longer than the message
    head = struct.pack("<BBBBBBBHB", 253, 13, 0, 0, 7, 1, 1, 2, 0)
    body = head + bytes(range(1, 14))
    crc = mavlink.x25crc(body[1:] + bytes([mavlink.MAVLink_system_time_message.crc_extra])).crc
    too_long = body + struct.pack("<H", crc)
    return [
        good + tick(), beat + att() + tick(), att() + beat + tick(), bytes(bad_crc) + tick(),
        att() + unsigned, att() + v1 + tick(), bytes(forged) + att(), att() + tick()[:-3],
        b"\x00garbage" + att(),
        att() + att() + b"\xfd\x09", too_long + tick(), b"", att() * 5,
        good,  # replayed: the same signed frame again
    ]  # fmt: skip


@pytest.mark.parametrize("signed", [False, True])
def test_a_link_parses_any_datagram_as_pymavlink_alone_would(signed):
    """The same messages, refusals (with their reasons) and budget, fast path or not."""
    results = []
    for fast in (True, False):
        link = Link(f"udpin:127.0.0.1:{free_udp_port()}", 255, 191)
        try:
            if signed:
                link.enable_signing(KEY, T0)
            if not fast:
                link.fast = None
            seen = []
            for data in datagrams(signed):
                for budget in (64, 2):
                    out: list = []
                    left = link._datagram(data, ("127.0.0.1", 9), budget, out)
                    seen.append(([state(m) for m in out], left, link.pop_rejects()))
            results.append(seen)
        finally:
            link.close()
    assert results[0] == results[1]


def test_a_frame_shorter_than_its_message_is_padded_as_pymavlink_pads_it():
    """MAVLink 2 drops a payload's trailing zeros: a zero yaw rate makes ATTITUDE shorter."""
    slow, fast_mav = ends(False)
    msg = mavlink.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    data = FastFrames(fast_mav).pack(msg)
    assert data[1] == 1 and data == bytes(msg.pack(slow))  # one byte of payload kept
    out: list = []
    FastFrames(SigningMAVLink(None, 2, 2)).parse(data, 64, out)
    assert out[0].to_dict() == slow.parse_buffer(data)[0].to_dict()
    assert all(v == 0 for k, v in out[0].to_dict().items() if k != "mavpackettype")
