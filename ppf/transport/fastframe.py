"""A fast path for the few MAVLink 2 messages a lockstep tick carries, byte for byte pymavlink's.

Every 50 Hz tick the SITL sends ATTITUDE, GLOBAL_POSITION_INT and SYSTEM_TIME and the
autopilot answers with HIL_ACTUATOR_CONTROLS (docs/mavlink.md §3.5); pymavlink's generic
``pack`` and ``parse_char``/``decode`` spend most of their time in bookkeeping around the
``struct`` call. :class:`FastFrames` packs and parses just these types (:data:`TICK_TYPES`) with
their precompiled ``struct.Struct`` (pymavlink's own), one header ``Struct`` and the CRC of the
``fastcrc`` package (the one pymavlink uses when it is installed), and yields the same bytes and
the same pymavlink message objects: fields, header, CRC, ``_msgbuf``, ``_payload``, signature
flag and link id. MAVLink 2 signing is done the same way (SHA-256 over key + frame, 6 bytes,
the timestamp advanced by one per frame), and a signed frame is checked by the link's own
:meth:`~ppf.transport.signing.SigningMAVLink.check_signature`.

Anything the fast path does not take exactly as it is — another message type, MAVLink 1, a bad
CRC, a frame cut short, an unsigned frame on a signed link, a signature that fails, a payload
longer than the message — stops it, and pymavlink parses the rest of the datagram as before,
so every refusal keeps its reason. ``tests/test_fastframe.py`` checks the bytes and the objects
against pymavlink, signed and unsigned.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from operator import attrgetter

from ppf.protocol.dialect import mavlink

try:  # pymavlink's own choice of CRC (pymavlink/generator/mavcrc.py)
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - fastcrc is a dependency; pymavlink's pure-Python CRC then
    _mcrf4xx = None

STX = 253  # MAVLink 2
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
SIGNATURE_BYTES = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13: link id, 6-byte timestamp, 6-byte signature
HEADER = struct.Struct("<BBBBBBBHB")
CRC = struct.Struct("<H")
SIGN_STAMP = struct.Struct("<BQ")
HEADER_BYTES = HEADER.size  # 10
TICK_TYPES = (
    mavlink.MAVLink_attitude_message,
    mavlink.MAVLink_global_position_int_message,
    mavlink.MAVLink_system_time_message,
    mavlink.MAVLink_hil_actuator_controls_message,
)


def crc16(data: bytes) -> int:
    """CRC-16/MCRF4XX, MAVLink's frame checksum (crc_extra appended by the caller)."""
    if _mcrf4xx is not None:
        return _mcrf4xx(data, 0xFFFF)
    return mavlink.x25crc(data).crc  # pragma: no cover


@dataclass(frozen=True)
class _Spec:
    cls: type
    msg_id: int
    extra: bytes  # crc_extra as one byte
    body: struct.Struct  # the payload in wire order (pymavlink's ``unpacker``)
    wire: Callable  # msg -> the payload values in wire order
    args: Callable  # unpacked payload -> the constructor's arguments (pymavlink's decode order)


def _spec(cls) -> _Spec:
    if any(t.startswith("char") for t in cls.fieldtypes):
        raise ValueError(f"{cls.msgname}: char fields are pymavlink's to decode")
    names, arrays = cls.ordered_fieldnames, cls.array_lengths
    if not any(arrays):
        get = attrgetter(*names)
        wire = get if len(names) > 1 else (lambda m: (get(m),))
    else:
        fields = tuple(zip(names, arrays, strict=True))

        def wire(m, fields=fields):
            values = []
            for name, n in fields:
                v = getattr(m, name)
                if n:
                    if len(v) < n:  # pymavlink's pack indexes each element
                        raise IndexError(f"{name}: {len(v)} values, the message has {n}")
                    values += v[:n]
                else:
                    values.append(v)
            return values

    lengths = cls.lengths  # per wire field
    if sum(lengths) == len(lengths):
        order = tuple(cls.orders)

        def args(t, order=order):
            return [t[i] for i in order]
    else:
        slots = tuple((sum(lengths[:o]), lengths[o]) for o in cls.orders)

        def args(t, slots=slots):
            return [t[tip] if n == 1 else list(t[tip : tip + n]) for tip, n in slots]

    return _Spec(cls, cls.id, bytes([cls.crc_extra]), cls.unpacker, wire, args)


class FastFrames:
    """Pack and parse :data:`TICK_TYPES` for one pymavlink ``MAVLink`` (its ids, sequence and
    signing state); everything else goes to pymavlink."""

    def __init__(self, mav: mavlink.MAVLink, types: Iterable[type] = TICK_TYPES) -> None:
        self.mav = mav
        self.by_class = {cls: _spec(cls) for cls in types}
        self.by_id = {spec.msg_id: spec for spec in self.by_class.values()}

    # ---- sending ---------------------------------------------------------------------------------

    def pack(self, msg) -> bytes:
        """``msg.pack(mav)``: the same bytes, and the same state left on ``msg``."""
        spec = self.by_class.get(type(msg))
        if spec is None or _mcrf4xx is None:
            return msg.pack(self.mav)
        mav = self.mav
        payload = spec.body.pack(*spec.wire(msg))
        payload = payload.rstrip(b"\x00") or payload[:1]  # MAVLink 2 drops trailing zeros, keeps one byte
        signing = mav.signing
        flags = IFLAG_SIGNED if signing.sign_outgoing else 0
        msg_id = spec.msg_id
        head = HEADER.pack(
            STX,
            len(payload),
            flags,
            0,
            mav.seq,
            mav.srcSystem,
            mav.srcComponent,
            msg_id & 0xFFFF,
            msg_id >> 16,
        )
        crc = _mcrf4xx(head[1:] + payload + spec.extra, 0xFFFF)
        frame = head + payload + CRC.pack(crc)
        if flags:
            frame += SIGN_STAMP.pack(signing.link_id, signing.timestamp)[:7]
            frame += hashlib.sha256(signing.secret_key + frame).digest()[:6]
            signing.timestamp += 1
        msg._payload = payload
        msg._header = mavlink.MAVLink_header(
            msg_id, flags, 0, len(payload), mav.seq, mav.srcSystem, mav.srcComponent
        )
        msg._crc = crc
        msg._msgbuf = bytearray(frame)
        return frame

    # ---- receiving -------------------------------------------------------------------------------

    def takes(self, data: bytes, i: int) -> bool:
        """Whether the frame at ``data[i:]`` is one of the fast types, by its header alone."""
        return (
            len(data) - i >= HEADER_BYTES
            and data[i] == STX
            and (data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16) in self.by_id
        )

    def parse(self, data: bytes, budget: int, out: list, start: int = 0) -> int:
        """Append to ``out`` the messages of the frames from ``data[start:]`` on that the fast
        path takes exactly (at most ``budget``); returns the offset where it stopped."""
        mav, by_id = self.mav, self.by_id
        if _mcrf4xx is None:
            return start  # pragma: no cover
        signing = mav.signing
        signed_link = signing.secret_key is not None
        n, i = len(data), start
        while i < n and budget > 0:
            if n - i < HEADER_BYTES or data[i] != STX:
                return i
            mlen, flags = data[i + 1], data[i + 2]
            if flags != (IFLAG_SIGNED if signed_link else 0):
                return i  # unsigned on a signed link, signed on an open one, unknown flags: pymavlink's
            msg_id = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            spec = by_id.get(msg_id)
            end = i + HEADER_BYTES + mlen
            total = end + 2 + (SIGNATURE_BYTES if flags else 0) - i
            if spec is None or mlen > spec.body.size or i + total > n:
                return i
            crc = data[end] | data[end + 1] << 8
            if _mcrf4xx(data[i + 1 : end] + spec.extra, 0xFFFF) != crc:
                return i
            msgbuf = bytearray(data[i : i + total])
            src, comp = data[i + 5], data[i + 6]
            if flags:
                signing.sig_count += 1
                if not mav.check_signature(msgbuf, src, comp):
                    signing.sig_count -= 1  # pymavlink counts it again when it refuses it
                    return i
                signing.goodsig_count += 1
            payload = data[i + HEADER_BYTES : end]
            if mlen < spec.body.size:
                payload += bytes(spec.body.size - mlen)
            msg = spec.cls(*spec.args(spec.body.unpack(payload)))
            msg._signed = bool(flags)
            if flags:
                msg._link_id = msgbuf[-SIGNATURE_BYTES]
            msg._msgbuf = msgbuf
            msg._payload = msgbuf[6 : -(2 + (SIGNATURE_BYTES if flags else 0))]
            msg._crc = crc
            msg._header = mavlink.MAVLink_header(msg_id, flags, data[i + 3], mlen, data[i + 4], src, comp)
            mav.total_packets_received += 1
            out.append(msg)
            budget -= 1
            i += total
        return i
