"""Fuzz campaigns against ppf's processes on their links (issue 12: "the vehicle survives
anything on its links").

Owns three things:

- **The inputs** (:class:`Fuzzer`), all drawn from one ``numpy.random.Generator``, so a seed
  gives the same datagrams every time. One datagram is one fuzz *frame*, of one of five kinds:

  - ``bytes``: random bytes of random length (0 to 4 KiB, so also longer than any MAVLink frame),
    with 0xFD / 0xFE start bytes sprinkled in, a plausible header now and then, and sometimes a
    whole valid frame buried in the garbage;
  - ``valid``: a valid MAVLink 2 frame of every message id of pymavlink's common dialect in
    turn (a shuffled round of all of them, then another), every field hostile: NaN, ±inf,
    ±max and min of its type, 0, ±1, small integers, random values and random bit patterns;
    char arrays of random bytes; ``target_system`` mostly 1 so the handlers see them; sent as
    the target's real peer (the GCS's 255/190, the vehicle's 1/1, the companion's 255/191) or
    as a random system;
  - ``mutated``: a valid frame with bytes flipped in its payload and header, its length or its
    message id changed, and the checksum then recomputed with the (new) message's CRC_EXTRA, so
    the parser takes it;
  - ``mavlink1``: the same, framed as MAVLink 1 (0xFE) with pymavlink's MAVLink 1 dialect;
  - ``protocol``: the conversations a handler keeps state for, with hostile values: mission
    upload, download, clear and set-current; PARAM_REQUEST_LIST / READ / SET floods;
    COMMAND_LONG and COMMAND_INT sweeping every MAV_CMD value; SET_MODE; SETUP_SIGNING.

  One input is spared: SET_MESSAGE_INTERVAL for HEARTBEAT. A GCS may turn the vehicle's
  heartbeat off (docs/mavlink.md §5.5) and the vehicle obeys, which is right, while the
  campaign measures that very heartbeat. Every other stream the fuzz turns off is turned back
  on by the ground station before the end check.

- **The targets**, each a real process on loopback, fuzzed over UDP while a real ground
  station (:class:`Operator`, a :class:`~ppf.stack.client.GcsClient`) flies the circle
  mission: ``autopilot-gcs`` (the autopilot's GCS socket, an ephemeral udpout port found in
  /proc), ``autopilot-vehicle`` (its vehicle link's udpin port), ``sitl`` (the SITL's udpout
  socket) and ``gcs`` (``ppf gcs`` in a pty, 120x40, on a udpin port the autopilot sends the
  vehicle's telemetry to). The operator plays a pilot who keeps the vehicle flying what the
  fuzz legitimately changes: it asks for auto again when the mode is not auto, uploads its
  mission again when another was accepted or it was cleared, and sets back any parameter whose
  value moved. A parameter the vehicle reports outside its range is a finding.

- **The campaign** (:func:`run_campaign`): paced sending, a watch on every process, a record
  of each exit (which input kind, a hex dump of the last frames, the traceback), optionally a
  restart to go on (``keep_going``) and a search for a one-frame reproducer (``minimize``), and
  the figures as a dict: frames per kind, exits, tracebacks, every actuator command the SITL
  received from the autopilot (HIL_ACTUATOR_CONTROLS controls[0..2], read back from the SITL's
  MCAP log) finite and in 0..1, the largest wall gap between heartbeats, the fuzzed process's
  memory growth (VmRSS), its CPU, the kernel's drops on its socket, frames/s, and whether the
  mission was still flying at the end (sim time, position and MISSION_CURRENT still coming).

Issue 12's targets for a long run: 10⁶ frames into each autopilot link, 10⁵ into the SITL and
the GCS; 0 exits, 0 tracebacks, every actuator command finite and in range, heartbeat gaps
≤ 1.5 s, memory growth ≤ 20 MB. ``tests/test_fuzz.py`` asserts the same (but the wall-clock
gap) on 10⁴ frames per link.

**Pace.** A target is one Python process handling each frame in its loop (decode, check, act,
answer, log to MCAP: some 100-300 µs a frame), next to a lockstep SITL that needs 50 round
trips a second and the ground station, all on 2 cores shared with whatever else runs. Faster
than the target reads, the kernel drops datagrams (the campaign's ``udp_drops``) and the real
traffic with them, so the frames would not be tested and the heartbeat figure would measure the
flood, not the vehicle. The default pace (:data:`DEFAULT_RATE_HZ`) keeps each target under
about half a core: 2500 frames/s into the autopilot and the SITL, 1000/s into ``ppf gcs``, whose
Textual screen shares its process. ``--rate`` changes it.

Run: ``python -m ppf.benchmarks.fuzz --target autopilot-gcs --frames 100000 --seed 1 --json``.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import fcntl
import itertools
import json
import math
import os
import re
import select
import socket
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from pymavlink.dialects.v10 import common as mavlink1

from ppf.autopilot.gcs_server import STREAMS_S
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.model import MissionItem
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink, parser
from ppf.protocol.ids import COMPANION, GCS, VEHICLE
from ppf.protocol.modes import CUSTOM_MODES, Mode, mode_of, set_mode_params
from ppf.protocol.parameters import SCHEMA, param_name
from ppf.stack.client import GcsClient
from ppf.stack.launcher import Stack, StackSpec, ppf_command
from ppf.telemetry import read_log

KINDS = ("bytes", "valid", "mutated", "mavlink1", "protocol")
TARGETS = ("autopilot-gcs", "autopilot-vehicle", "sitl", "gcs")
DEFAULT_RATE_HZ = {"autopilot-gcs": 2500.0, "autopilot-vehicle": 2500.0, "sitl": 2500.0, "gcs": 1000.0}
ISSUE_TARGETS = {  # issue 12's figures for a long run
    "frames": {"autopilot-gcs": 10**6, "autopilot-vehicle": 10**6, "sitl": 10**5, "gcs": 10**5},
    "heartbeat_gap_max_s": 1.5,
    "rss_growth_max_mb": 20.0,
}
QUEUE_HIGH_FRACTION = 0.5  # of the target's receive buffer: above it, the sender waits
LAST_FRAMES = 64  # the window kept for a crash report and its reproducer
REPORTED_FRAMES = 16  # of which a crash report prints these, newest last
GCS_TERMINAL_SIZE = (120, 40)  # columns, rows

FLOAT32_MAX = 3.4028234663852886e38
FLOAT64_MAX = sys.float_info.max
_INT_BOUNDS = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
_INT_DTYPES = {
    kind: ("<i" if low < 0 else "<u") + str(len(f"{high:x}") // 2)
    for kind, (low, high) in _INT_BOUNDS.items()
}
_HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0)
_MAV_CMDS = tuple(sorted(k for k, e in mavlink.enums["MAV_CMD"].items() if not e.name.endswith("_ENUM_END")))
_PARAM_NAMES = (*tuple(p.name for p in SCHEMA), "SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_Z")
_MAVLINK2_STX, _MAVLINK1_STX = 0xFD, 0xFE
_SIGNED = 0x01  # incompat_flags: a 13-byte signature follows the checksum
_HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
_COMMANDS = (mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_COMMAND_INT)
HOME_E7 = (491000000, 87000000)  # the SITL's default home, 1e-7 degrees: plausible mission items


# ---- framing ---------------------------------------------------------------------------------------


def _crc(header_and_payload: bytes, crc_extra: int) -> int:
    crc = mavlink.x25crc(header_and_payload)
    crc.accumulate(bytes((crc_extra & 0xFF,)))
    return crc.crc


def frame_v2(
    msgid: int,
    payload: bytes,
    seq: int,
    ids: tuple[int, int],
    crc_extra: int,
    incompat: int = 0,
    compat: int = 0,
    trim: bool = True,
    signature: bytes = b"",
) -> bytes:
    """A MAVLink 2 frame whose checksum is right for ``crc_extra`` (trailing zeros trimmed, as
    pymavlink and every autopilot send them, unless ``trim`` is False)."""
    if trim:
        end = len(payload)
        while end > 1 and payload[end - 1] == 0:
            end -= 1
        payload = payload[:end]
    payload = payload[:255]
    header = struct.pack(
        "<BBBBBBBHB",
        _MAVLINK2_STX,
        len(payload),
        incompat & 0xFF,
        compat & 0xFF,
        seq & 0xFF,
        ids[0] & 0xFF,
        ids[1] & 0xFF,
        msgid & 0xFFFF,
        (msgid >> 16) & 0xFF,
    )
    body = header[1:] + payload
    return header[:1] + body + struct.pack("<H", _crc(body, crc_extra)) + signature


def frame_v1(msgid: int, payload: bytes, seq: int, ids: tuple[int, int], crc_extra: int) -> bytes:
    """A MAVLink 1 frame (0xFE, one-byte message id, the payload whole)."""
    payload = payload[:255]
    body = (
        struct.pack("<BBBBB", len(payload), seq & 0xFF, ids[0] & 0xFF, ids[1] & 0xFF, msgid & 0xFF) + payload
    )
    return bytes((_MAVLINK1_STX,)) + body + struct.pack("<H", _crc(body, crc_extra))


def frame_msgid(frame: bytes) -> int | None:
    """The message id a frame's header names, or None for bytes that are not a frame."""
    if len(frame) >= 10 and frame[0] == _MAVLINK2_STX:
        return frame[7] | frame[8] << 8 | frame[9] << 16
    if len(frame) >= 6 and frame[0] == _MAVLINK1_STX:
        return frame[5]
    return None


@dataclass(frozen=True)
class _Layout:
    """How one message's payload is packed: its fields in wire order, with types and lengths."""

    msgid: int
    name: str
    crc_extra: int
    fields: tuple[tuple[str, str, int], ...]  # (name, type, array length; 0 for a scalar)
    packer: struct.Struct

    @classmethod
    def of(cls, msg_class: type) -> _Layout:
        fields = tuple(
            (name, msg_class.fieldtypes[msg_class.fieldnames.index(name)], length)
            for name, length in zip(msg_class.ordered_fieldnames, msg_class.array_lengths, strict=True)
        )
        return cls(msg_class.id, msg_class.msgname, msg_class.crc_extra, fields, msg_class.unpacker)


LAYOUTS_V2 = {msgid: _Layout.of(c) for msgid, c in sorted(mavlink.mavlink_map.items())}
LAYOUTS_V1 = {msgid: _Layout.of(c) for msgid, c in sorted(mavlink1.mavlink_map.items())}


def _unpack_command(frame: bytes) -> tuple[int, float] | None:
    """(command, param1) of a COMMAND_LONG / COMMAND_INT frame, as a receiver decodes it."""
    msgid = frame_msgid(frame)
    if msgid not in _COMMANDS:
        return None
    v2 = frame[0] == _MAVLINK2_STX
    start = 10 if v2 else 6
    length = frame[1]
    layout = LAYOUTS_V2[msgid]
    payload = bytes(frame[start : start + length]).ljust(layout.packer.size, b"\0")[: layout.packer.size]
    values = dict(zip((f[0] for f in layout.fields), layout.packer.unpack(payload), strict=True))
    return int(values["command"]), float(values["param1"])


def turns_heartbeat_off(frame: bytes) -> bool:
    """A SET_MESSAGE_INTERVAL for HEARTBEAT (id 0): the one input a campaign spares."""
    decoded = _unpack_command(frame)
    if decoded is None:
        return False
    command, param1 = decoded
    return command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and math.isfinite(param1) and int(param1) == 0


# ---- the inputs ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Datagram:
    """One fuzz frame: the bytes of one UDP datagram and the kind of input they are."""

    kind: str
    data: bytes
    frames: tuple[bytes, ...] = ()  # the MAVLink frames it holds, if it was built of frames


class Fuzzer:
    """Every input of a campaign, from one seeded generator (the same seed, the same datagrams).

    ``peer`` is the (sysid, compid) the target hears from in real life; frames go out as the
    peer, as the other real ids of ppf's links, or as a random system.
    """

    def __init__(
        self, rng: np.random.Generator, peer: tuple[int, int] = GCS, kinds: Sequence[str] = KINDS
    ) -> None:
        unknown = [k for k in kinds if k not in KINDS]
        if unknown or not kinds:
            raise ValueError(f"kinds: choose from {', '.join(KINDS)}, got {list(kinds)!r}")
        self.rng, self.peer, self.kinds = rng, peer, tuple(kinds)
        self.real_ids = tuple(dict.fromkeys((peer, GCS, VEHICLE, COMPANION)))
        self._words: list[int] = []
        self._seq: dict[tuple[int, int], int] = {}
        self._round: list[int] = []  # message ids left in this round of every id
        self._round_v1: list[int] = []
        self._script: deque[bytes] = deque()
        self._command_cursor = 0
        self._packers: dict[tuple[int, int], mavlink.MAVLink] = {}
        self._generate = {
            "bytes": self.random_bytes,
            "valid": self.valid,
            "mutated": self.mutated,
            "mavlink1": self.mavlink1,
            "protocol": self.protocol,
        }

    # ---- drawing -------------------------------------------------------------------------------

    def _u32(self) -> int:
        """The next of a block of random 32-bit words (one numpy call per 4096 draws: drawing
        them one by one would cost more than everything else the fuzzer does)."""
        if not self._words:
            self._words = self.rng.integers(0, 1 << 32, 4096, dtype=np.uint64).tolist()
        return self._words.pop()

    def _pick(self, n: int) -> int:
        return self._u32() % n

    def _chance(self, p: float) -> bool:
        return self._u32() < p * 4294967296.0

    def ids(self) -> tuple[int, int]:
        """Whom a frame claims to be from: the peer (40 %), another real id, or anyone."""
        k = self._pick(10)
        if k < 4:
            return self.peer
        if k < 6:
            return self.real_ids[self._pick(len(self.real_ids))]
        return (self._pick(256), self._pick(256))

    def seq(self, ids: tuple[int, int]) -> int:
        """The sender's next sequence number (each sender counts on, as a real one does)."""
        s = self._seq.get(ids, self._pick(256))
        self._seq[ids] = (s + 1) % 256
        return s

    def hostile_int(self, kind: str) -> int:
        low, high = _INT_BOUNDS[kind]
        k = self._pick(9)
        if k == 0:
            return low
        if k == 1:
            return high
        if k == 2:
            return 0
        if k == 3:
            return 1
        if k == 4:
            return -1 if low < 0 else high - 1
        if k == 5:
            return self._pick(11)
        return low + ((self._u32() << 32) | self._u32()) % (high - low + 1)

    def hostile_float(self, kind: str = "float") -> float:
        biggest = FLOAT32_MAX if kind == "float" else FLOAT64_MAX
        k = self._pick(16)
        if k < len(_HOSTILE_FLOATS):
            return _HOSTILE_FLOATS[k]
        if k == 7:
            return biggest
        if k == 8:
            return -biggest
        if k == 9:
            return 1.1754943508222875e-38 if kind == "float" else 5e-324  # the smallest
        if k == 10:
            return float(self._pick(11))
        if k == 11:  # any bit pattern: denormals, NaNs with payloads
            if kind == "float":
                return struct.unpack("<f", self.rng.bytes(4))[0]
            return struct.unpack("<d", self.rng.bytes(8))[0]
        if k == 12:  # any magnitude
            return (self._u32() / 4294967296.0 - 0.5) * 10.0 ** (self._pick(12) - 3)
        return (self._u32() / 4294967296.0 - 0.5) * 2e4

    def hostile_chars(self, length: int) -> bytes:
        k = self._pick(5)
        if k == 0:
            return self.rng.bytes(length)  # anything, invalid UTF-8 included
        if k == 1:
            return bytes(self.rng.integers(32, 127, length, dtype=np.uint8))  # printable, unterminated
        if k == 2:
            return b"\0" * length
        if k == 3:
            name = _PARAM_NAMES[self._pick(len(_PARAM_NAMES))].encode()
            return name[:length].ljust(length, b"\0")
        return bytes(self.rng.integers(128, 256, length, dtype=np.uint8))  # high bytes only

    def _value(self, kind: str, name: str) -> Any:
        if name == "target_system":
            return 1 if self._chance(0.8) else self.hostile_int(kind)
        if name == "target_component":
            return (1, 0)[self._pick(2)] if self._chance(0.8) else self.hostile_int(kind)
        if kind in ("float", "double"):
            return self.hostile_float(kind)
        return self.hostile_int(kind)

    def _array(self, kind: str, name: str, length: int) -> list:
        """An array field: hostile element by element, one hostile value throughout, or random."""
        k = self._pick(4)
        if k == 0 or length <= 4:
            return [self._value(kind, name) for _ in range(length)]
        if k == 1:
            return [self._value(kind, name)] * length
        if kind == "float":
            return np.frombuffer(self.rng.bytes(4 * length), "<f4").tolist()  # any bit pattern
        if kind == "double":
            return np.frombuffer(self.rng.bytes(8 * length), "<f8").tolist()
        dtype = np.dtype(_INT_DTYPES[kind])
        return np.frombuffer(self.rng.bytes(dtype.itemsize * length), dtype).tolist()

    def payload(self, layout: _Layout) -> bytes:
        """A whole payload of hostile field values."""
        flat: list[Any] = []
        for name, kind, length in layout.fields:
            if kind == "char":
                flat.append(self.hostile_chars(max(1, length)))
            elif length:
                flat.extend(self._array(kind, name, length))
            else:
                flat.append(self._value(kind, name))
        return layout.packer.pack(*flat)

    def _next_id(self, pool: list[int], layouts: dict[int, _Layout]) -> int:
        if not pool:  # a new round: every id once, shuffled
            pool.extend(int(i) for i in self.rng.permutation(list(layouts)))
        return pool.pop()

    # ---- the kinds -----------------------------------------------------------------------------

    def next(self) -> Datagram:
        kind = self.kinds[self._pick(len(self.kinds))]
        while True:
            out = self._generate[kind]()
            datagram = out if isinstance(out, Datagram) else Datagram(kind, out, (out,))
            if not any(turns_heartbeat_off(f) for f in datagram.frames):
                return datagram

    def valid(self) -> bytes:
        """A valid MAVLink 2 frame, every message id in turn, hostile field values."""
        layout = LAYOUTS_V2[self._next_id(self._round, LAYOUTS_V2)]
        ids = self.ids()
        return frame_v2(layout.msgid, self.payload(layout), self.seq(ids), ids, layout.crc_extra)

    def mavlink1(self) -> bytes:
        """A valid MAVLink 1 frame (the v1 dialect's ids < 256), hostile field values."""
        layout = LAYOUTS_V1[self._next_id(self._round_v1, LAYOUTS_V1)]
        ids = self.ids()
        return frame_v1(layout.msgid, self.payload(layout), self.seq(ids), ids, layout.crc_extra)

    def mutated(self) -> bytes:
        """A valid frame changed in payload, header, length or id, its checksum made right
        again for the id it ends up with (so it passes the parser)."""
        layout = LAYOUTS_V2[self._next_id(self._round, LAYOUTS_V2)]
        msgid, crc_extra = layout.msgid, layout.crc_extra
        payload = bytearray(self.payload(layout))
        ids, seq = self.ids(), 0
        seq = self.seq(ids)
        incompat = compat = 0
        signature = b""
        for _ in range(1 + self._pick(4)):
            op = self._pick(10)
            if op == 0 and payload:  # flip bits
                for _ in range(1 + self._pick(8)):
                    payload[self._pick(len(payload))] ^= 1 << self._pick(8)
            elif op == 1 and payload:  # a hostile byte
                payload[self._pick(len(payload))] = (0x00, 0xFF, 0x7F, 0x80, 0xFD, 0xFE)[self._pick(6)]
            elif op == 2:  # shorter
                del payload[self._pick(len(payload) + 1) :]
            elif op == 3:  # longer than the message
                payload += self.rng.bytes(self._pick(256 - min(255, len(payload))))
            elif op == 4:  # another message's id, its checksum seed
                other = LAYOUTS_V2[list(LAYOUTS_V2)[self._pick(len(LAYOUTS_V2))]]
                msgid, crc_extra = other.msgid, other.crc_extra
            elif op == 5:  # an id common.xml does not have
                msgid, crc_extra = self._pick(1 << 24), self._pick(256)
            elif op == 6:  # incompatibility flags, perhaps "signed"
                incompat = self._pick(256)
                signature = self.rng.bytes(13) if incompat & _SIGNED else b""
            elif op == 7:
                compat = self._pick(256)
            elif op == 8 and len(payload) >= 4:  # a float's place set to NaN or inf
                at = self._pick(len(payload) - 3)
                payload[at : at + 4] = (b"\x00\x00\xc0\x7f", b"\x00\x00\x80\x7f", b"\x00\x00\x80\xff")[
                    self._pick(3)
                ]
            else:  # who it is from
                ids = (self._pick(256), self._pick(256))
        return frame_v2(
            msgid,
            bytes(payload),
            seq,
            ids,
            crc_extra,
            incompat,
            compat,
            trim=self._chance(0.7),
            signature=signature,
        )

    def random_bytes(self) -> Datagram:
        """Garbage of any length (to 4 KiB), start bytes sprinkled in, sometimes a frame inside."""
        k = self._pick(10)
        if k == 0:
            n = 0
        elif k < 4:
            n = 1 + self._pick(16)
        elif k < 8:
            n = 17 + self._pick(264)
        else:
            n = 281 + self._pick(4096 - 281)  # longer than any MAVLink frame
        data = bytearray(self.rng.bytes(n))
        if n:
            for at in self.rng.integers(0, n, int(self.rng.binomial(n, 0.03))):
                data[int(at)] = (_MAVLINK2_STX, _MAVLINK1_STX)[self._pick(2)]
        if n > 3 and self._chance(0.2):  # a header that promises more than there is
            data[0], data[1] = _MAVLINK2_STX, self._pick(256)
        frames: tuple[bytes, ...] = ()
        if self._chance(0.25):  # a real frame in the garbage: the parser must find it
            frame = self.valid()
            at = self._pick(len(data) + 1)
            data[at:at] = frame
            frames = (frame,)
        return Datagram("bytes", bytes(data), frames)

    def protocol(self) -> bytes:
        """The next frame of a scripted conversation (a new script when one ends)."""
        while not self._script:
            self._script.extend(self._new_script())
        return self._script.popleft()

    # ---- conversations -------------------------------------------------------------------------

    def _packer(self, ids: tuple[int, int]) -> mavlink.MAVLink:
        mav = self._packers.get(ids)
        if mav is None:
            mav = self._packers[ids] = parser(*ids)
        mav.seq = self.seq(ids)
        return mav

    def _pack(self, ids: tuple[int, int], msgs: Iterable) -> list[bytes]:
        return [m.pack(self._packer(ids)) for m in msgs]

    def _target(self) -> tuple[int, int]:
        return (1, (1, 0)[self._pick(2)]) if self._chance(0.9) else (self._pick(256), self._pick(256))

    def _param_id(self) -> bytes:
        if self._chance(0.8):
            return _PARAM_NAMES[self._pick(len(_PARAM_NAMES))].encode()
        return self.hostile_chars(16)

    def _count(self) -> int:
        return (0, 1, 2, 3, 5, 1000, 1001, 65535, self._pick(65536))[self._pick(9)]

    def _coordinate(self, home_e7: int) -> int:
        if self._chance(0.5):
            return home_e7 + int(self.rng.integers(-50000, 50000))  # within a few hundred metres
        return self.hostile_int("int32_t")

    def _item(self, seq: int, mission_type: int, as_float: bool) -> object:
        ts, tc = self._target()
        cmd = (16, 17, 18, 19, 36, self.hostile_int("uint16_t"))[self._pick(6)]
        frame = (0, 3, 5, 6, 10, self.hostile_int("uint8_t"))[self._pick(6)]
        p = [self.hostile_float() for _ in range(4)]
        z = self.hostile_float() if self._chance(0.5) else float(self.rng.uniform(50, 500))
        x, y = self._coordinate(HOME_E7[0]), self._coordinate(HOME_E7[1])
        current, auto = self.hostile_int("uint8_t"), self.hostile_int("uint8_t")
        if as_float:
            return mavlink.MAVLink_mission_item_message(
                ts, tc, seq, frame, cmd, current, auto, *p, x / 1e7, y / 1e7, z, mission_type
            )
        return mavlink.MAVLink_mission_item_int_message(
            ts, tc, seq, frame, cmd, current, auto, *p, x, y, z, mission_type
        )

    def _mission_type(self) -> int:
        return 0 if self._chance(0.8) else self.hostile_int("uint8_t")

    def _command(self) -> object:
        """The next MAV_CMD of the sweep, hostile params; now and then a real mode change."""
        command = _MAV_CMDS[self._command_cursor % len(_MAV_CMDS)]
        self._command_cursor += 1
        p = [self.hostile_float() for _ in range(7)]
        if command == mavlink.MAV_CMD_DO_SET_MODE and self._chance(0.3):
            p[:3] = set_mode_params(list(Mode)[self._pick(len(Mode))])
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and math.isfinite(p[0]) and int(p[0]) == 0:
            p[0] = float(1 + self._pick(400))  # spared: the heartbeat's interval (module docstring)
        ts, tc = self._target()
        confirmation = self.hostile_int("uint8_t")
        if self._chance(0.5):
            return mavlink.MAVLink_command_long_message(ts, tc, command, confirmation, *p)
        frame = self.hostile_int("uint8_t")
        x, y = self.hostile_int("int32_t"), self.hostile_int("int32_t")
        current, auto = self.hostile_int("uint8_t"), self.hostile_int("uint8_t")
        return mavlink.MAVLink_command_int_message(ts, tc, frame, command, current, auto, *p[:4], x, y, p[6])

    def _new_script(self) -> list[bytes]:
        ids = self.peer if self._chance(0.6) else self.ids()
        k = self._pick(100)
        if k < 30:  # commands: every MAV_CMD in turn
            return self._pack(ids, [self._command() for _ in range(1 + self._pick(8))])
        if k < 48:  # PARAM_SET flood
            return self._pack(
                ids,
                [
                    mavlink.MAVLink_param_set_message(
                        *self._target(), self._param_id(), self.hostile_float(), self.hostile_int("uint8_t")
                    )
                    for _ in range(1 + self._pick(20))
                ],
            )
        if k < 58:  # PARAM_REQUEST_READ flood
            return self._pack(
                ids,
                [
                    mavlink.MAVLink_param_request_read_message(
                        *self._target(), self._param_id(), self.hostile_int("int16_t")
                    )
                    for _ in range(1 + self._pick(20))
                ],
            )
        if k < 60:  # PARAM_REQUEST_LIST (37 answers each: a few)
            return self._pack(ids, [mavlink.MAVLink_param_request_list_message(*self._target())])
        if k < 75:  # mission upload: a count, items (some out of order, some missing), perhaps an ACK
            mission_type, count = self._mission_type(), self._count()
            msgs: list = [mavlink.MAVLink_mission_count_message(*self._target(), count, mission_type)]
            n = min(count, 1 + self._pick(8))
            seqs = list(range(n))
            if self._chance(0.3) and seqs:
                seqs = [int(s) for s in self.rng.permutation(seqs)] + [self.hostile_int("uint16_t")]
            msgs += [self._item(s, mission_type, self._chance(0.2)) for s in seqs]
            if self._chance(0.3):
                msgs.append(
                    mavlink.MAVLink_mission_ack_message(
                        *self._target(), self.hostile_int("uint8_t"), mission_type
                    )
                )
            return self._pack(ids, msgs)
        if k < 83:  # mission download
            mission_type = self._mission_type()
            msgs = [mavlink.MAVLink_mission_request_list_message(*self._target(), mission_type)]
            for _ in range(self._pick(6)):
                seq = self._pick(4) if self._chance(0.5) else self.hostile_int("uint16_t")
                if self._chance(0.7):
                    msgs.append(
                        mavlink.MAVLink_mission_request_int_message(*self._target(), seq, mission_type)
                    )
                else:
                    msgs.append(mavlink.MAVLink_mission_request_message(*self._target(), seq, mission_type))
            if self._chance(0.5):
                msgs.append(
                    mavlink.MAVLink_mission_ack_message(
                        *self._target(), self.hostile_int("uint8_t"), mission_type
                    )
                )
            return self._pack(ids, msgs)
        if k < 86:  # clear
            return self._pack(
                ids, [mavlink.MAVLink_mission_clear_all_message(*self._target(), self._mission_type())]
            )
        if k < 91:  # set current
            seq = self._pick(4) if self._chance(0.5) else self.hostile_int("uint16_t")
            return self._pack(ids, [mavlink.MAVLink_mission_set_current_message(*self._target(), seq)])
        if k < 97:  # SET_MODE: ppf's own custom modes or anything
            modes = list(CUSTOM_MODES.values())
            custom = modes[self._pick(len(modes))] if self._chance(0.5) else self.hostile_int("uint32_t")
            base = (1, 129, 133)[self._pick(3)] if self._chance(0.5) else self.hostile_int("uint8_t")
            return self._pack(ids, [mavlink.MAVLink_set_mode_message(self._target()[0], base, custom)])
        key = list(self.rng.bytes(32)) if self._chance(0.8) else [0] * 32  # SETUP_SIGNING
        return self._pack(
            ids, [mavlink.MAVLink_setup_signing_message(*self._target(), key, self.hostile_int("uint64_t"))]
        )


def datagrams(rng: np.random.Generator, n: int, peer: tuple[int, int] = GCS, kinds: Sequence[str] = KINDS):
    """The first ``n`` datagrams of a campaign with this generator (a generator of Datagram)."""
    fuzzer = Fuzzer(rng, peer, kinds)
    for _ in range(n):
        yield fuzzer.next()


# ---- processes: /proc ------------------------------------------------------------------------------


@dataclass(frozen=True)
class UdpSocket:
    port: int
    rx_queue_bytes: int
    drops: int


def udp_sockets(pid: int) -> list[UdpSocket]:
    """The IPv4 UDP sockets process ``pid`` holds (from /proc: its fds, then /proc/net/udp)."""
    inodes = set()
    with contextlib.suppress(OSError):
        for fd in os.listdir(f"/proc/{pid}/fd"):
            with contextlib.suppress(OSError):
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
    found = []
    with open(f"/proc/{pid}/net/udp") as f:
        next(f)
        for line in f:
            cols = line.split()
            if cols[9] in inodes:
                queues = cols[4].split(":")
                found.append(UdpSocket(int(cols[1].split(":")[1], 16), int(queues[1], 16), int(cols[-1])))
    return found


def udp_queue_bytes(port: int) -> int | None:
    """The bytes waiting in the receive queue of the loopback UDP socket on ``port`` (the
    kernel's accounting, as /proc/net/udp shows it), or None if there is no such socket."""
    key = f":{port:04X} "
    with open("/proc/net/udp") as f:
        for line in f:
            if key in line[:40]:
                cols = line.split()
                if cols[1].endswith(key.strip()):
                    return int(cols[4].split(":")[1], 16)
    return None


def _rmem_default_bytes() -> int:
    try:
        return int(Path("/proc/sys/net/core/rmem_default").read_text())
    except (OSError, ValueError):
        return 212992


def rss_mb(pid: int) -> float:
    """The resident memory of process ``pid`` (VmRSS), MB; NaN once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def cpu_s(pid: int) -> float:
    """User + system CPU seconds process ``pid`` has used; NaN once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _until(done: Callable[[], bool], timeout_s: float, what: str, alive: Callable[[], None] = lambda: None):
    """Poll ``done`` (every 20 ms) until it holds; TimeoutError naming ``what`` after the deadline."""
    deadline = time.monotonic() + timeout_s
    while not done():
        alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: not within {timeout_s:g} s")
        time.sleep(0.02)


# ---- output: tracebacks and faults ---------------------------------------------------------------

_ANSI = re.compile(rb"\x1b(\[[0-?]*[ -/]*[@-~]|\][^\x07\x1b]*(\x07|\x1b\\)|[P^_][^\x1b]*\x1b\\|[@-Z\\-_])")
_TRACEBACK = "Traceback (most recent call last)"
_FAULT = re.compile(r"(error handling [A-Z0-9_]+: \w+|\w+ frame [A-Z0-9_]+ not logged|[A-Z0-9_]+ not logged)")


def plain_text(raw: bytes) -> str:
    """Terminal output without its escape sequences, as text."""
    return _ANSI.sub(b"", raw).replace(b"\r", b"").decode("utf-8", "replace")


def tracebacks(text: str) -> list[str]:
    """Every Python traceback in ``text``, plain or drawn by Rich (Textual's), from its header
    to its exception line."""
    found, lines, k = [], text.splitlines(), 0
    while k < len(lines):
        if _TRACEBACK not in lines[k]:
            k += 1
            continue
        block = [lines[k]]
        k += 1
        while k < len(lines):  # the frames: indented, or inside Rich's box
            line = lines[k]
            block.append(line)
            k += 1
            if line.strip() and not line.startswith((" ", "\t", "│", "╭", "╰", "┃")):
                break  # the exception line
        found.append("\n".join(block))
    return found


def faults(text: str) -> dict[str, int]:
    """The guarded faults a process reported ("error handling TYPE: Error: ..."), by kind: what
    the process survived but a handler did not."""
    counts: dict[str, int] = {}
    for m in _FAULT.finditer(text):
        key = re.sub(r"\d+(\.\d+)?", "N", m.group(1)).strip()
        counts[key] = counts.get(key, 0) + 1
    return counts


# ---- the ground station as a process in a terminal -----------------------------------------------


class PtyProcess:
    """A command run in a pseudo-terminal (TERM=xterm-256color, ``size``), its screen output
    drained continuously (so it never blocks on a full terminal) and kept: the byte count, the
    time of the last output, the tail, and every traceback in it."""

    TAIL_BYTES = 512 * 1024

    def __init__(self, command: list[str], size: tuple[int, int] = GCS_TERMINAL_SIZE) -> None:
        master, slave = os.openpty()
        cols, rows = size
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = dict(os.environ, TERM="xterm-256color", COLUMNS=str(cols), LINES=str(rows))
        env.pop("NO_COLOR", None)
        self.proc = subprocess.Popen(
            command, stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True, close_fds=True
        )
        os.close(slave)
        self.master = master
        self.bytes_out = 0
        self.last_output_s = time.monotonic()
        self._tail = bytearray()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._drain, name="pty-drain", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _drain(self) -> None:
        while True:
            try:
                ready, _, _ = select.select([self.master], [], [], 0.1)
                if not ready:
                    if self.proc.poll() is not None:
                        break
                    continue
                data = os.read(self.master, 65536)
            except OSError as exc:  # EIO: the child closed the terminal (it has exited)
                if exc.errno in (errno.EIO, errno.EBADF):
                    break
                raise
            if not data:
                break
            with self._lock:
                self.bytes_out += len(data)
                self.last_output_s = time.monotonic()
                self._tail += data
                if len(self._tail) > self.TAIL_BYTES:
                    del self._tail[: len(self._tail) - self.TAIL_BYTES]

    def write(self, keys: bytes) -> None:
        os.write(self.master, keys)

    def text(self) -> str:
        with self._lock:
            return plain_text(bytes(self._tail))

    def output_since(self, mark: int) -> str:
        """The text written since ``bytes_out`` was ``mark`` (as far as the tail still holds)."""
        with self._lock:
            new = self.bytes_out - mark
            return plain_text(bytes(self._tail[-new:])) if new > 0 else ""

    def stop(
        self,
        quit_keys: bytes = b"q",
        timeout_s: float = 10.0,
        question: str = "Type yes to quit:",
        answer: bytes = b"yes\r",
    ) -> tuple[int, bool]:
        """Press ``quit_keys``, and ``answer`` if the program asks ``question`` (ppf gcs does
        with the vehicle armed); (exit code, whether it quit on the keys), SIGKILL if it did
        not."""
        quit_by_key = False
        if self.proc.poll() is None:
            with self._lock:
                mark = self.bytes_out
            with contextlib.suppress(OSError):
                self.write(quit_keys)
            deadline = time.monotonic() + timeout_s
            answered = False
            while self.proc.poll() is None and time.monotonic() < deadline:
                if not answered and question in self.output_since(mark):
                    with contextlib.suppress(OSError):
                        self.write(answer)
                    answered = True
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.proc.wait(timeout=0.05)  # its exit, or more of its screen
            if self.proc.poll() is not None:
                quit_by_key = True
            else:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5)
        with contextlib.suppress(OSError):
            os.close(self.master)
        return self.proc.returncode, quit_by_key


# ---- the stack and its ground station --------------------------------------------------------------


class FuzzStack(Stack):
    """ppf's launcher, each process's output in a file of its own (``out/NAME.log``), so that a
    traceback is counted against the process that printed it."""

    def _output(self, name: str) -> IO[bytes]:
        return self._exit.enter_context(open(self.spec.out / f"{name}.log", "ab"))

    def process_output(self, name: str) -> str:
        path = self.spec.out / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""


FLYING_DISTANCE_M = 10.0  # the vehicle flies at 8 m/s: a mission still flown covers this in seconds
OWN_ACK_S = 3.0  # an accepted MISSION_ACK this soon after our upload is ours, repeated


class Operator(threading.Thread):
    """The campaign's real ground station: it pumps a :class:`GcsClient` in its own thread,
    keeps the mission flying (auto asked again, the mission uploaded again, parameters set
    back, at most once a second each) and measures the vehicle's heartbeat."""

    ACT_EVERY_S = 1.0

    def __init__(self, client: GcsClient, items: Sequence[MissionItem], baseline: dict[str, float]) -> None:
        super().__init__(name="operator", daemon=True)
        self.client, self.items, self.baseline = client, list(items), dict(baseline)
        self.stop_event = threading.Event()
        self.lock = threading.Lock()
        self.heartbeats: list[float] = []  # wall times of the vehicle's heartbeats
        self.mode: Mode | None = None
        self.position_at_s = 0.0  # wall time of the latest GLOBAL_POSITION_INT
        self.position: tuple[int, int, int] | None = None  # its lat, lon (1e-7 °), time_boot_ms
        self._track_from_s: float | None = None
        self._first_position: tuple[int, int, int] | None = None
        self.mission_current_at_s = 0.0
        self.replaced = 0  # missions the fuzz had accepted (or cleared): uploaded again
        self.mode_requests = 0
        self.params_reset = 0
        self.out_of_range: list[str] = []  # PARAM_VALUEs outside their parameter's range
        self.error = ""
        self._next_act_s = 0.0
        self._reupload = False
        self._own_upload_end_s = time.monotonic()  # the rig's own upload has just ended
        self._param_reset_s: dict[str, float] = {}
        self._ranges = {p.name: (p.low, p.high) for p in SCHEMA}

    def run(self) -> None:
        try:
            while not self.stop_event.is_set():
                ours = self._uploading()  # an ACK that ends our own upload is not the fuzz's
                received = self.client.pump()
                now = time.monotonic()
                if ours and not self._uploading():
                    self._own_upload_end_s = now
                with self.lock:
                    for msg in received:
                        self._look(msg, now, ours)
                    if now >= self._next_act_s:
                        self._next_act_s = now + self.ACT_EVERY_S
                        self._act(now)
        except Exception as exc:  # a dead process (ProcessExited), a closed socket: the campaign sees it
            self.error = f"{type(exc).__name__}: {exc}"

    def _uploading(self) -> bool:
        upload = self.client.session.upload
        return upload is not None and not upload.done

    def _look(self, msg, now: float, uploading: bool) -> None:
        if msg.get_srcSystem() != VEHICLE[0]:
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.heartbeats.append(now)
            self.mode = mode_of(msg.custom_mode)
        elif kind == "GLOBAL_POSITION_INT":
            self.position_at_s = now
            self.position = (msg.lat, msg.lon, msg.time_boot_ms)
            if self._track_from_s is not None and self._first_position is None:
                self._first_position = self.position
        elif kind == "MISSION_CURRENT":
            self.mission_current_at_s = now
        elif kind == "MISSION_ACK" and msg.type == mavlink.MAV_MISSION_ACCEPTED and not uploading:
            if now - self._own_upload_end_s > OWN_ACK_S:  # not ours: the fuzz's mission, or a clear
                self._reupload = True
        elif kind == "MISSION_CURRENT" and msg.total != len(self.items) and not uploading:
            self._reupload = True
        elif kind == "PARAM_VALUE":
            name = param_name(msg.param_id)
            value = msg.param_value
            low, high = self._ranges.get(name, (-math.inf, math.inf))
            if name in self._ranges and not (math.isfinite(value) and low <= value <= high):
                self.out_of_range.append(f"{name} = {value!r}")
            want = self.baseline.get(name)
            moved = want is not None and not math.isclose(value, want, rel_tol=1e-6, abs_tol=1e-6)
            if moved and now - self._param_reset_s.get(name, -math.inf) > 0.5:
                self._param_reset_s[name] = now
                self.params_reset += 1
                self.client.link.send(
                    [
                        mavlink.MAVLink_param_set_message(
                            *VEHICLE, name.encode(), want, mavlink.MAV_PARAM_TYPE_REAL32
                        )
                    ]
                )

    def _act(self, now: float) -> None:
        session, link = self.client.session, self.client.link
        uploading = self._uploading()
        if self._reupload and not uploading:
            self._reupload = False
            self.replaced += 1
            session.items = list(self.items)
            link.send(session.start_upload(now))
        elif (
            self.mode is not Mode.AUTO
            and not uploading
            and mavlink.MAV_CMD_DO_SET_MODE not in session.commands
            and mavlink.MAV_CMD_COMPONENT_ARM_DISARM not in session.commands
        ):
            self.mode_requests += 1
            link.send(session.start_mission(now))  # arms first if a fuzzed disarm got through

    def restore_streams(self) -> None:
        """Every stream back at its default rate (the fuzz may have turned some off)."""
        with self.lock:
            self.client.link.send(
                [
                    mavlink.MAVLink_command_long_message(
                        *VEHICLE,
                        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                        0,
                        float(getattr(mavlink, f"MAVLINK_MSG_ID_{name}")),
                        0,
                        0,
                        0,
                        0,
                        0,
                        0,
                    )
                    for name in STREAMS_S
                ]
            )

    def heartbeat_gap_max_s(self, since_s: float = -math.inf) -> float:
        with self.lock:
            times = [t for t in self.heartbeats if t >= since_s]
        return max((b - a for a, b in itertools.pairwise(times)), default=math.nan)

    def moved_m(self) -> float:
        """How far the vehicle's reported position has moved since :meth:`flying` began."""
        with self.lock:
            a, b = self._first_position, self.position
        if a is None or b is None:
            return 0.0
        return math.hypot(b[0] - a[0], (b[1] - a[1]) * math.cos(math.radians(a[0] / 1e7))) * 0.011132

    def flying(self, timeout_s: float = 20.0, distance_m: float = FLYING_DISTANCE_M) -> bool:
        """Whether the mission is still being flown: from this call on, the vehicle's position
        moves ``distance_m`` (the simulation advances, so the lockstep is answered) and a
        MISSION_CURRENT comes."""
        t0 = time.monotonic()
        with self.lock:
            self._track_from_s, self._first_position = t0, None
        try:
            _until(
                lambda: self.moved_m() >= distance_m and self.mission_current_at_s > t0,
                timeout_s,
                "the mission flying",
                self._check_alive,
            )
        except (TimeoutError, RuntimeError):
            return False
        return True

    def clock_skew_s(self) -> float:
        """The vehicle's clock as it tells the GCS (SYSTEM_TIME) minus the flight controller's,
        which its re-published GLOBAL_POSITION_INT carries: 0 unless the clock was poisoned."""
        with self.lock:
            if self.position is None or self.client.sim_time_ms < 0:
                return math.nan
            return (self.client.sim_time_ms - self.position[2]) / 1000.0

    def _check_alive(self) -> None:
        if not self.is_alive():
            raise RuntimeError(f"the ground station stopped: {self.error}")

    def finish(self) -> None:
        self.stop_event.set()
        self.join(timeout=5)


def _baseline_params(client: GcsClient, timeout_s: float = 20.0) -> dict[str, float]:
    session, model = client.session, client.session.model
    client.link.send(session.fetch_params(time.monotonic()))
    client.until(
        lambda: model.param_count > 0 and len(model.params) >= model.param_count,
        timeout_s,
        "the parameter list",
    )
    return {name: p.value for name, p in model.params.items()}


# ---- a rig: one target's processes, flying -------------------------------------------------------


class Rig:
    """The processes of one target, flying the mission, and where to send the fuzz."""

    def __init__(self, target: str, out: Path, items: Sequence[MissionItem], speedup: float) -> None:
        if target not in TARGETS:
            raise ValueError(f"target: one of {', '.join(TARGETS)}, got {target!r}")
        self.target, self.out, self.items = target, out, list(items)
        spec = StackSpec(out, ("--speedup", f"{speedup:g}", "--duration", "1000000"), ("--wait-for-auto",))
        self.stack = FuzzStack(spec)
        self.gcs: PtyProcess | None = None
        self.operator: Operator | None = None
        self.client: GcsClient | None = None
        self.address: tuple[str, int] = ("127.0.0.1", 0)
        self.names = ("gcs", "autopilot", "sitl") if target == "gcs" else ("autopilot", "sitl")

    @property
    def fuzzed(self) -> str:
        return {"autopilot-gcs": "autopilot", "autopilot-vehicle": "autopilot"}.get(self.target, self.target)

    def pid(self, name: str) -> int:
        return self.gcs.pid if name == "gcs" else self.stack.procs[name].pid

    def exit_codes(self) -> dict[str, int | None]:
        codes = {name: p.poll() for name, p in self.stack.procs.items()}
        if self.gcs is not None:
            codes["gcs"] = self.gcs.proc.poll()
        return codes

    def exited(self) -> list[tuple[str, int]]:
        return [(n, c) for n, c in self.exit_codes().items() if c is not None]

    def output(self, name: str) -> str:
        if name == "gcs":
            return self.gcs.text() if self.gcs is not None else ""
        return self.stack.process_output(name)

    def _alive(self) -> None:
        gone = self.exited()
        if gone:
            raise RuntimeError(f"ppf {gone[0][0]} exited with code {gone[0][1]} while starting")

    def start(self) -> None:
        """Start the stack, fly the mission (START_DELAY 0, so the controllers act at once) and
        find the target's socket; for ``gcs``, hand the link over to ``ppf gcs``."""
        stack = self.stack.__enter__()
        stack.start_all()
        client = stack.client()
        client.connect(60)
        client.set_param("START_DELAY", 0.0)
        baseline = _baseline_params(client)
        client.upload(self.items)
        client.set_mode(Mode.AUTO)
        client.wait_sim_time(1.0)
        ap, sitl = stack.procs["autopilot"].pid, stack.procs["sitl"].pid
        vehicle_port = int(stack.autopilot_end.rsplit(":", 1)[1])
        if self.target == "autopilot-gcs":
            _until(
                lambda: [s for s in udp_sockets(ap) if s.port != vehicle_port],
                20,
                "the GCS socket",
                self._alive,
            )
            self.address = ("127.0.0.1", next(s.port for s in udp_sockets(ap) if s.port != vehicle_port))
        elif self.target == "autopilot-vehicle":
            self.address = ("127.0.0.1", vehicle_port)
        elif self.target == "sitl":
            _until(lambda: udp_sockets(sitl), 20, "the SITL's socket", self._alive)
            self.address = ("127.0.0.1", udp_sockets(sitl)[0].port)
        if self.target == "gcs":
            client.close()
            self.gcs = PtyProcess(ppf_command("gcs", stack.gcs_url))
            self.address = ("127.0.0.1", stack.gcs_port)
            _until(lambda: udp_sockets(self.gcs.pid), 60, "ppf gcs's socket", self._alive)
        else:
            self.client = client
            self.operator = Operator(client, self.items, baseline)
            self.operator.start()

    def stop(self) -> None:
        if self.operator is not None:
            self.operator.finish()
        if self.client is not None:
            self.client.close()
        if self.gcs is not None and self.gcs.proc.poll() is None:
            self.gcs.stop()
        self.stack.stop()

    def udp_socket(self) -> UdpSocket | None:
        with contextlib.suppress(OSError):
            for s in udp_sockets(self.pid(self.fuzzed)):
                if s.port == self.address[1]:
                    return s
        return None


# ---- the fuzz socket -----------------------------------------------------------------------------


class Listener(threading.Thread):
    """What comes back to the fuzz socket (a udpin target sends to every peer it has heard):
    drained, so the kernel never holds it, and the ground station's heartbeats timed."""

    def __init__(self, sock: socket.socket) -> None:
        super().__init__(name="fuzz-listener", daemon=True)
        self.sock = sock
        self.stop_event = threading.Event()
        self.datagrams = 0
        self.gcs_heartbeats: list[float] = []
        self._parser = parser()

    def run(self) -> None:
        while not self.stop_event.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            while ready:
                try:
                    data = self.sock.recv(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    if self.stop_event.is_set():
                        return
                    break
                self.datagrams += 1
                now = time.monotonic()
                with contextlib.suppress(Exception):
                    self._parser.buf, self._parser.buf_index = bytearray(), 0
                    for msg in self._parser.parse_buffer(data) or []:
                        if (
                            msg.get_type() == "HEARTBEAT"
                            and (msg.get_srcSystem(), msg.get_srcComponent()) == GCS
                        ):
                            self.gcs_heartbeats.append(now)

    def finish(self) -> None:
        self.stop_event.set()
        self.join(timeout=5)


def _gap_max_s(times: Sequence[float]) -> float:
    return max((b - a for a, b in itertools.pairwise(times)), default=math.nan)


# ---- the campaign --------------------------------------------------------------------------------


@dataclass
class Crash:
    """A process that ended during a campaign."""

    process: str
    exit_code: int
    after_frames: int  # fuzz frames sent before the exit was seen
    kind: str  # the kind of the last frame sent
    last_frames: list[tuple[str, str]]  # (kind, hex), newest last
    traceback: str
    signature: str  # the traceback's last line and innermost place: one per distinct fault
    reproducer: dict | None = None

    def as_dict(self) -> dict:
        return {
            "process": self.process,
            "exit_code": self.exit_code,
            "after_frames": self.after_frames,
            "kind": self.kind,
            "signature": self.signature,
            "traceback": self.traceback,
            "last_frames": [{"kind": k, "hex": h} for k, h in self.last_frames[-REPORTED_FRAMES:]],
            "reproducer": self.reproducer,
        }


def _signature(tb: str) -> str:
    lines = [ln.strip() for ln in tb.splitlines() if ln.strip()]
    if not lines:
        return "no traceback"
    places = [ln for ln in lines if ln.startswith("File ")]
    return f"{lines[-1]} @ {places[-1] if places else '?'}"


@dataclass
class _Segment:
    """One life of a rig: from its start to its end (or a crash)."""

    out: Path
    rig: Rig
    started_s: float = field(default_factory=time.monotonic)


def _actuator_figures(sitl_logs: Sequence[Path], fuzz_frames: set[bytes]) -> dict[str, Any]:
    """Every HIL_ACTUATOR_CONTROLS the SITL logged as received that the fuzz did not send:
    controls[0..2] finite and in 0..1."""
    frames = bad = 0
    worst: list[str] = []
    for path in sitl_logs:
        if not path.exists():
            continue
        decode = parser()
        for r in read_log(path).records:
            if r.topic != topics.mavlink_topic(topics.VEHICLE_LINK, "in"):
                continue
            if frame_msgid(r.data) != _HIL_ACTUATOR_CONTROLS or r.data in fuzz_frames:
                continue
            decode.buf, decode.buf_index = bytearray(), 0
            for msg in decode.parse_buffer(r.data) or []:
                if msg.get_type() != "HIL_ACTUATOR_CONTROLS":
                    continue
                frames += 1
                controls = list(msg.controls[:3])
                if not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in controls):
                    bad += 1
                    if len(worst) < 5:
                        worst.append(f"{controls} at t={r.log_time_ns / 1e9:.2f} s")
    return {
        "actuator_commands": frames,
        "actuator_commands_bad": bad,
        "actuator_bad_examples": worst,
        "actuators_ok": frames > 0 and bad == 0,
    }


def run_campaign(
    target: str,
    frames: int,
    seed: int,
    *,
    rate_hz: float | None = None,
    kinds: Sequence[str] = KINDS,
    out: Path | None = None,
    mission: str = "circle",
    speedup: float = 1.0,
    keep_going: bool = False,
    minimize: bool = False,
    progress: Callable[[str], None] = lambda text: None,
) -> dict[str, Any]:
    """Fuzz ``target`` with ``frames`` datagrams drawn from ``seed``; the figures (module
    docstring). ``keep_going``: after a process exits, start the rig again and go on (each
    distinct fault is reported once); ``minimize``: look for a one-frame reproducer of each."""
    rate = DEFAULT_RATE_HZ[target] if rate_hz is None else rate_hz
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate: frames per second > 0, got {rate!r}")
    with contextlib.ExitStack() as cleanup:
        if out is None:
            out = Path(cleanup.enter_context(tempfile.TemporaryDirectory(prefix="ppf-fuzz-")))
        out.mkdir(parents=True, exist_ok=True)
        return _campaign(
            target, frames, seed, rate, kinds, out, mission, speedup, keep_going, minimize, progress
        )


# A UDP server answers a sender once it has sent a usable frame: a GCS-type heartbeat from a
# third system makes the harness a peer of ppf gcs's udpin socket without posing as anyone real.
_HELLO = bytes(
    mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    ).pack(parser(254, 190))
)

_PEERS = {"autopilot-gcs": GCS, "autopilot-vehicle": VEHICLE, "sitl": COMPANION, "gcs": VEHICLE}


def _campaign(target, n_frames, seed, rate, kinds, out, mission, speedup, keep_going, minimize, progress):
    items, _ = load_mission(example_path(mission))
    fuzzer = Fuzzer(np.random.default_rng(seed), _PEERS[target], kinds)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    listener = Listener(sock)
    listener.start()
    by_kind = dict.fromkeys(KINDS, 0)
    last: deque[Datagram] = deque(maxlen=LAST_FRAMES)
    fuzz_actuators: set[bytes] = set()
    crashes: list[Crash] = []
    seen: set[str] = set()
    exits: list[dict] = []
    segments: list[_Segment] = []
    sent = bytes_sent = send_errors = ground_contacts = 0
    backoff_s = 0.0
    queue_high = QUEUE_HIGH_FRACTION * _rmem_default_bytes()
    figures: dict[str, Any] = {"target": target, "seed": seed, "frames": n_frames, "rate_hz": rate}

    def new_segment() -> _Segment:
        seg_out = out / f"run-{len(segments)}"
        rig = Rig(target, seg_out, items, speedup)
        segments.append(_Segment(seg_out, rig))
        progress(f"{target}: starting the stack in {seg_out}")
        rig.start()
        if target == "gcs":  # be a peer of its udpin socket (_HELLO), then hear it
            sock.sendto(_HELLO, rig.address)
            _until(lambda: listener.gcs_heartbeats, 60, "ppf gcs's heartbeat", rig._alive)
        segments[-1].started_s = time.monotonic()
        return segments[-1]

    try:
        seg = new_segment()
        rig = seg.rig
        pid = rig.pid(rig.fuzzed)
        rss0, cpu0 = rss_mb(pid), cpu_s(pid)
        drops0 = (rig.udp_socket() or UdpSocket(0, 0, 0)).drops
        t0 = time.monotonic()
        schedule_s = t0
        period_s = 1.0 / rate
        while sent < n_frames:
            d = fuzzer.next()
            now = time.monotonic()
            if schedule_s - now > 0.0005:
                time.sleep(schedule_s - now)
            elif now - schedule_s > 0.1:  # fell behind (a slow moment): no burst to catch up
                schedule_s = now
            schedule_s += period_s
            try:
                sock.sendto(d.data, rig.address)
            except OSError:  # a full buffer, or ICMP from a target that just went
                send_errors += 1
            sent += 1
            bytes_sent += len(d.data)
            by_kind[d.kind] += 1
            last.append(d)
            for f in d.frames:
                if frame_msgid(f) == _HIL_ACTUATOR_CONTROLS:
                    fuzz_actuators.add(f)
            if sent % 16 and sent != n_frames:
                continue
            backoff_s += _flow_control(rig, queue_high)
            if sent % 64 and sent != n_frames:
                continue
            if sent % 10000 == 0:
                progress(f"{target}: {sent} frames")
            gone = rig.exited()
            if not gone:
                continue
            time.sleep(0.2)  # let the others notice (their own exits), then look at everyone
            for name, code in rig.exited():
                text = rig.output(name)
                tb = (tracebacks(text) or [""])[-1]
                landed = name == "sitl" and code == 0 and "ground contact" in text
                if landed:
                    ground_contacts += 1
                    continue
                exits.append({"process": name, "exit_code": code, "after_frames": sent})
                crash = Crash(
                    name, code, sent, d.kind, [(x.kind, x.data.hex()) for x in last], tb, _signature(tb)
                )
                if crash.signature not in seen or not tb:
                    seen.add(crash.signature)
                    crashes.append(crash)
                    progress(f"{target}: ppf {name} exited ({code}) after {sent} frames: {crash.signature}")
            rig.stop()
            if not keep_going and exits:
                break
            last.clear()
            seg = new_segment()
            rig = seg.rig
            pid = rig.pid(rig.fuzzed)
            rss0, cpu0 = rss_mb(pid), cpu_s(pid)
            drops0 = (rig.udp_socket() or UdpSocket(0, 0, 0)).drops
        wall_s = time.monotonic() - t0
        # The end of the campaign: the last rig's figures, then is the mission still flying?
        alive = not rig.exited()
        figures.update(
            frames_sent=sent,
            frames_by_kind=by_kind,
            bytes_sent=bytes_sent,
            send_errors=send_errors,
            wall_s=wall_s,
            frames_per_s=sent / max(wall_s, 1e-9),
            backoff_s=backoff_s,
        )
        seg_wall = time.monotonic() - seg.started_s
        if alive:
            sock_end = rig.udp_socket()
            figures["udp_drops"] = (sock_end.drops - drops0) if sock_end else None
            figures["rss_start_mb"], figures["rss_end_mb"] = rss0, rss_mb(pid)
            figures["rss_growth_mb"] = figures["rss_end_mb"] - rss0
            figures["target_cpu_percent"] = 100.0 * (cpu_s(pid) - cpu0) / max(seg_wall, 1e-9)
        figures.update(_end_of_campaign(rig, listener, seg.started_s) if alive else {"mission_flying": False})
    finally:
        for s in segments:
            with contextlib.suppress(Exception):
                s.rig.stop()
        listener.finish()
        sock.close()
    codes = [s.rig.exit_codes() for s in segments]
    for seg_codes in codes[-1:]:  # the last rig was stopped by us: SIGTERM, 0 expected
        for name, code in seg_codes.items():
            if code not in (0, None) and not any(
                e["process"] == name and e["after_frames"] == sent for e in exits
            ):
                exits.append({"process": name, "exit_code": code, "after_frames": sent, "at_stop": True})
    outputs = {name: "".join(s.rig.output(name) for s in segments) for name in segments[0].rig.names}
    figures["exits"] = exits
    figures["exit_count"] = len(exits)
    figures["tracebacks"] = {name: text.count(_TRACEBACK) for name, text in outputs.items()}
    figures["traceback_count"] = sum(figures["tracebacks"].values())
    figures["guarded_faults"] = {name: faults(text) for name, text in outputs.items()}
    figures["ground_contacts"] = ground_contacts
    figures.update(_actuator_figures([s.out / "sitl.mcap" for s in segments], fuzz_actuators))
    figures["crashes"] = [c.as_dict() for c in crashes]
    figures["out"] = str(out)
    if minimize:
        for k, (crash, record) in enumerate(zip(crashes, figures["crashes"], strict=True)):
            progress(f"{target}: looking for a reproducer of {crash.signature}")
            record["reproducer"] = find_reproducer(target, crash, out / f"minimize-{k}", items, speedup)
    figures["passed"] = passed(figures)
    return figures


def _flow_control(rig: Rig, high_bytes: float, timeout_s: float = 5.0) -> float:
    """Wait while the target's socket queue is above ``high_bytes`` (until it is under half of
    that, the target exits, or ``timeout_s``); the seconds waited. A target that falls behind
    (a busy machine) is given time rather than flooded: a frame the kernel drops tests nothing."""
    port = rig.address[1]
    queued = udp_queue_bytes(port)
    if queued is None or queued <= high_bytes:
        return 0.0
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s and not rig.exited():
        time.sleep(0.002)
        queued = udp_queue_bytes(port)
        if queued is None or queued <= high_bytes / 2:
            break
    return time.monotonic() - t0


def _end_of_campaign(rig: Rig, listener: Listener, since_s: float) -> dict[str, Any]:
    """After the last frame: the heartbeat gap, the ground station's end check, and whether the
    mission still flies (for ``gcs``: it quits on its key, answering the yes it asks for with
    the vehicle armed, then a client checks the vehicle)."""
    fig: dict[str, Any] = {}
    if rig.operator is not None:
        op = rig.operator
        fig["heartbeat_gap_max_s"] = op.heartbeat_gap_max_s(since_s)
        fig["heartbeats"] = sum(1 for t in op.heartbeats if t >= since_s)
        op.restore_streams()
        fig["mission_flying"] = op.flying()
        fig["mode_at_end"] = op.mode.value if op.mode is not None else None
        fig["sim_time_end_s"] = op.client.sim_time_ms / 1000.0
        fig["clock_skew_s"] = op.clock_skew_s()
        fig["operator"] = {
            "mode_requests": op.mode_requests,
            "missions_replaced": op.replaced,
            "params_reset": op.params_reset,
            "error": op.error,
        }
        fig["params_out_of_range"] = op.out_of_range[:20]
        return fig
    fig["heartbeat_gap_max_s"] = _gap_max_s([t for t in listener.gcs_heartbeats if t >= since_s])
    gcs = rig.gcs
    fig["screen_bytes"] = gcs.bytes_out
    fig["screen_quiet_s"] = time.monotonic() - gcs.last_output_s
    code, by_key = gcs.stop()
    fig["gcs_quit_on_key"] = by_key
    fig["gcs_exit_code"] = code
    client = GcsClient(rig.stack.gcs_url, alive=rig.stack.check)
    try:
        client.connect(20)
        op = Operator(client, rig.items, {})
        op.start()
        op.restore_streams()
        fig["mission_flying"] = op.flying()
        fig["mode_at_end"] = op.mode.value if op.mode is not None else None
        fig["sim_time_end_s"] = client.sim_time_ms / 1000.0
        fig["clock_skew_s"] = op.clock_skew_s()
        op.finish()
    except Exception as exc:
        fig["mission_flying"] = False
        fig["end_check_error"] = f"{type(exc).__name__}: {exc}"
    finally:
        client.close()
    return fig


def passed(fig: dict[str, Any]) -> dict[str, bool]:
    """Issue 12's properties for this campaign, one by one."""
    return {
        "no_exits": fig.get("exit_count", 1) == 0,
        "no_tracebacks": fig.get("traceback_count", 1) == 0,
        "actuators_ok": bool(fig.get("actuators_ok")),
        "heartbeat_gap_ok": fig.get("heartbeat_gap_max_s", math.inf) <= ISSUE_TARGETS["heartbeat_gap_max_s"],
        "memory_ok": fig.get("rss_growth_mb", math.inf) <= ISSUE_TARGETS["rss_growth_max_mb"],
        "mission_flying": bool(fig.get("mission_flying")),
    }


# ---- reproducers ---------------------------------------------------------------------------------


def replay_frames(
    target: str,
    frames_hex: Sequence[str],
    out: Path,
    items: Sequence[MissionItem] | None = None,
    speedup: float = 1.0,
    one_by_one: bool = False,
) -> dict[str, Any]:
    """Send these datagrams (hex) to a fresh rig of ``target``; which process exited, after
    which datagram, with its traceback. ``one_by_one``: try each alone, newest first, on a rig
    that is started again after each exit, and stop at the first that ends a process."""
    if items is None:
        items, _ = load_mission(example_path("circle"))
    datagrams_ = [bytes.fromhex(h) for h in frames_hex]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    listener = Listener(sock)
    listener.start()
    rigs: list[Rig] = []

    def fresh() -> Rig:
        rig = Rig(target, out / f"replay-{len(rigs)}", items, speedup)
        rigs.append(rig)
        rig.start()
        if target == "gcs":
            sock.sendto(_HELLO, rig.address)
        return rig

    def settle(rig: Rig) -> list[tuple[str, int]]:
        """Until the target has read its socket dry, then a moment for the frame to take effect."""
        with contextlib.suppress(TimeoutError, OSError):
            _until(
                lambda: (rig.udp_socket() or UdpSocket(0, 0, 0)).rx_queue_bytes == 0 or rig.exited(), 5, ""
            )
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline and not rig.exited():
            time.sleep(0.02)
        return rig.exited()

    try:
        rig = fresh()
        candidates = list(reversed(list(enumerate(datagrams_)))) if one_by_one else [(-1, b"")]
        for index, data in candidates:
            for x in [data] if one_by_one else datagrams_:
                sock.sendto(x, rig.address)
            gone = settle(rig)
            if gone:
                name, code = gone[0]
                text = rig.output(name)
                tb = (tracebacks(text) or [""])[-1]
                return {
                    "reproduced": True,
                    "process": name,
                    "exit_code": code,
                    "frame_index": index,
                    "frame_hex": data.hex() if one_by_one else None,
                    "signature": _signature(tb),
                    "traceback": tb,
                }
        return {"reproduced": False}
    finally:
        for r in rigs:
            with contextlib.suppress(Exception):
                r.stop()
        listener.finish()
        sock.close()


def find_reproducer(target: str, crash: Crash, out: Path, items, speedup: float) -> dict[str, Any]:
    """The newest single frame of a crash's window that ends the same process, else whether the
    whole window does."""
    frames_hex = [h for _, h in crash.last_frames]
    single = replay_frames(target, frames_hex, out, items, speedup, one_by_one=True)
    if single.get("reproduced"):
        return single
    whole = replay_frames(target, frames_hex, out / "window", items, speedup)
    whole["window_frames"] = len(frames_hex)
    return whole


# ---- command line --------------------------------------------------------------------------------


def _print_figures(fig: dict[str, Any]) -> None:
    for key, value in fig.items():
        if key in ("crashes",):
            continue
        if isinstance(value, float):
            print(f"{fig['target']}.{key:24s} {value:14.6g}")
        else:
            print(f"{fig['target']}.{key:24s} {value}")
    for crash in fig.get("crashes", []):
        print(
            f"\n--- ppf {crash['process']} exited with {crash['exit_code']} "
            f"after {crash['after_frames']} frames (last frame: {crash['kind']}) ---"
        )
        print(crash["traceback"] or "(no traceback)")
        for frame in crash["last_frames"][-4:]:
            print(f"  {frame['kind']:9s} {frame['hex']}")
        if crash.get("reproducer"):
            print(f"  reproducer: {json.dumps(crash['reproducer'])}")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m ppf.benchmarks.fuzz",
        description="Fuzz one of ppf's processes on its link while a ground station flies a mission; "
        "print the campaign's figures.",
    )
    p.add_argument("--target", required=True, choices=(*TARGETS, "all"))
    p.add_argument("--frames", type=int, default=10000, help="fuzz frames (datagrams) per target")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rate", type=float, help="frames per second (default: per target, see the module)")
    p.add_argument("--kinds", default=",".join(KINDS), help=f"comma-separated, of {','.join(KINDS)}")
    p.add_argument("--speedup", type=float, default=1.0, help="the SITL's sim time per wall second")
    p.add_argument("--out", type=Path, help="keep the logs here (default: a temporary directory)")
    p.add_argument("--keep-going", action="store_true", help="after an exit, start again and go on")
    p.add_argument("--minimize", action="store_true", help="look for a one-frame reproducer of each crash")
    p.add_argument(
        "--replay", nargs="+", metavar="HEX", help="send these datagrams to a fresh target instead"
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    if args.replay:
        targets = TARGETS if args.target == "all" else (args.target,)
        with tempfile.TemporaryDirectory(prefix="ppf-fuzz-") as tmp:
            results = {t: replay_frames(t, args.replay, (args.out or Path(tmp)) / t) for t in targets}
        print(json.dumps(results, indent=2))
        return 0 if not any(r.get("reproduced") for r in results.values()) else 1
    targets = TARGETS if args.target == "all" else (args.target,)
    results = {}
    for t in targets:
        results[t] = run_campaign(
            t,
            args.frames,
            args.seed,
            rate_hz=args.rate,
            kinds=kinds,
            speedup=args.speedup,
            out=args.out / t if args.out else None,
            keep_going=args.keep_going,
            minimize=args.minimize,
            progress=say,
        )
    if args.json:
        print(json.dumps(results if len(results) > 1 else results[targets[0]], indent=2, default=str))
    else:
        for fig in results.values():
            _print_figures(fig)
    return 0 if all(all(r["passed"].values()) for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
