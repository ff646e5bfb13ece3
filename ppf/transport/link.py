"""A MAVLink 2 link over pymavlink's transports: open a URL, send bundles, drain what arrived.

Owns the byte-level plumbing every ppf process shares: URL checking (one clear error for a
bad one), packing a list of messages with the link's sysid/compid and sequence numbers into
*one* write (a lockstep bundle is one UDP datagram), draining the complete messages that
have arrived without blocking, and the raw bytes of each frame in both directions for the
log. What the messages mean is the caller's business.

What a receiver gets is bounded and tagged:

- at most ``max_batch`` frames per :meth:`Link.receive`, messages and refused frames alike, so a
  flooded link cannot hold a loop away from its other links; the rest waits in the socket (the
  rest of a datagram over the budget is refused);
- every message carries ``link_source``: the UDP address it came from (None on a serial line);
- bytes that are not a usable frame (garbage, a failed CRC, a torn frame) are kept with their
  reason in :attr:`Link.rejects` for the caller to log and count (:meth:`Link.pop_rejects`);
- :meth:`Link.lock_peer` makes a UDP server answer one peer only (its flight controller):
  pymavlink would otherwise write to every address that ever sent it a datagram;
- :meth:`Link.enable_signing` signs every frame sent and drops every received frame that is
  not signed with the key (:mod:`ppf.transport.signing`), each with why.
"""

from __future__ import annotations

import contextlib
import errno
import re
import socket
import time
from collections.abc import Iterable

from pymavlink import mavutil

from .fastframe import FastFrames
from .signing import SigningMAVLink, timestamp_now

_MIN_FRAME = 8  # pymavlink's initial expected length: a MAVLink 1 header + CRC
MAX_BATCH = 64  # frames per receive(), usable or not: a 50 Hz tick's bundle is about six
MAX_PEERS = 8  # a UDP server writes to at most this many senders (the latest)
_URL = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):([^:]*):(\d+)$")


class LinkError(ValueError):
    pass


def reject_kind(reason: str) -> str:
    """A short name for why bytes were rejected (the reasons name CRCs and ids; the kinds are
    few, so a count and a rate limit per kind mean something)."""
    if reason.startswith("invalid MAVLink CRC"):
        return "bad CRC"
    if reason.startswith("MAVLink 1 frame"):
        return "MAVLink 1 frame"
    if reason in ("unsigned", "bad signature", "replayed"):
        return reason
    if reason == "Bad prefix":
        return "not a frame"
    if reason == "over the frame budget":
        return "flood"
    if reason.startswith("a torn frame"):
        return "torn frame"
    return "unparsable"


def check_url(url: str) -> str:
    """A pymavlink URL we accept: udpin/udpout/udp/tcp/tcpin:HOST:PORT, or a serial device
    (``/dev/...`` or ``serial:/dev/...``); raises LinkError with a one-line reason."""
    if url.startswith("serial:"):
        url = url[len("serial:") :]
    if url.startswith("/dev/") or url.startswith("COM"):
        return url
    m = _URL.match(url)
    if not m:
        raise LinkError(
            f"link {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or /dev/..."
        )
    if not 0 < int(m.group(3)) < 65536:
        raise LinkError(f"link {url!r}: port must be 1..65535")
    return url


def _refuse_a_taken_udp_port(url: str) -> None:
    """pymavlink binds a listening UDP socket with SO_REUSEADDR, so a second process on the same
    port starts without a word and steals half the first one's datagrams. A probe bound without
    it fails on a port anyone holds: that is one clear line instead."""
    m = _URL.match(url)
    if m is None or m.group(1) not in ("udpin", "udp"):
        return
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((m.group(2) or "0.0.0.0", int(m.group(3))))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise LinkError(
                f"link {url}: port {m.group(3)} is in use (another ppf process or GCS?)"
            ) from None
        raise LinkError(f"link {url}: {exc.strerror or exc}") from None
    finally:
        probe.close()


class Link:
    """One MAVLink connection as a given (sysid, compid)."""

    def __init__(self, url: str, source_system: int, source_component: int, baud: int = 115200) -> None:
        device = check_url(url)
        _refuse_a_taken_udp_port(url)
        try:
            self.conn = mavutil.mavlink_connection(
                device,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                robust_parsing=True,
                dialect="common",
            )
        except (OSError, socket.error) as exc:  # noqa: UP024 - pymavlink raises either
            raise LinkError(f"link {url}: {exc}") from None
        # MAVLink 2 whatever the environment says: mavutil picks its dialect from MAVLINK20,
        # and would otherwise switch on the first MAVLink 2 byte it reads (setting MAVLINK20).
        self.conn.mav = SigningMAVLink(self.conn, srcSystem=source_system, srcComponent=source_component)
        self.conn.mav.robust_parsing = True
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.url = url
        self.mav = self.conn.mav
        self.fast = FastFrames(self.mav)  # the tick's messages without pymavlink's generic path
        port = getattr(self.conn, "port", None)
        if hasattr(port, "reset_input_buffer"):  # a serial port keeps bytes from before we opened it
            port.reset_input_buffer()
        self.bad_frames = 0
        self.last_error = ""  # the latest transport error, for a reader that finds nothing to read
        self.rejects: list[tuple[bytes, str]] = []  # (bytes, why) not usable as frames, for the log
        self.peer: tuple | None = None  # a UDP server's one peer once locked (lock_peer)

    def fileno(self) -> int:
        return self.conn.fd if getattr(self.conn, "fd", None) is not None else self.conn.port.fileno()

    def pack(self, msgs: Iterable) -> list[bytes]:
        """Frames for ``msgs`` with this link's ids and consecutive sequence numbers."""
        frames = []
        mav, pack = self.mav, self.fast.pack
        for m in msgs:
            frames.append(pack(m))
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
        return frames

    def send(self, msgs: Iterable) -> list[bytes]:
        """Send ``msgs`` in one write; returns their frames (for the log)."""
        frames = self.pack(msgs)
        if frames:
            data = b"".join(frames)
            self.mav.total_bytes_sent += len(data)
            self.conn.write(data)
        return frames

    @property
    def signed(self) -> bool:
        return self.mav.signing.secret_key is not None

    def enable_signing(self, key: bytes, timestamp: int | None = None) -> None:
        """Sign every frame sent with ``key`` and drop every frame received that is not signed
        with it (unsigned, MAVLink 1, bad signature, replayed: :mod:`ppf.transport.signing`)."""
        self.mav.enable_signing(key, timestamp_now(time.time()) if timestamp is None else timestamp)

    def lock_peer(self, addr: tuple | None) -> None:
        """Answer only ``addr`` from now on (a UDP server; None unlocks). Datagrams from others
        are still read, and tagged with their address, for the caller to drop and count."""
        self.peer = addr
        conn = self.conn
        if addr is not None and isinstance(conn, mavutil.mavudp) and conn.udp_server:
            conn.clients = {addr}
            conn.clients_last_alive = {addr: time.time()}

    def pop_rejects(self) -> list[tuple[bytes, str]]:
        """The unusable bytes received since the last call, each with why."""
        rejects, self.rejects = self.rejects, []
        return rejects

    def _reject(self, data: bytes | bytearray, reason: str) -> None:
        self.bad_frames += 1
        if len(self.rejects) < 10 * MAX_BATCH:  # a caller that never pops must not grow without end
            self.rejects.append((bytes(data), reason))

    def receive(self, max_batch: int = MAX_BATCH) -> list:
        """The complete messages that have arrived, at most ``max_batch`` frames (messages and
        refused frames alike; never blocks). Unusable bytes go to :attr:`rejects`."""
        if isinstance(self.conn, mavutil.mavudp):
            return self._receive_datagrams(max_batch)
        return self._receive_stream(max_batch)

    def _receive_stream(self, budget: int) -> list:
        """Serial and TCP: pymavlink's read loop without its ``post_message``, which keeps a copy
        of every message per sender, type and instance (unbounded under hostile input)."""
        conn, mav, out = self.conn, self.mav, []
        while budget > 0:
            try:
                data = conn.recv(mav.bytes_needed())
                msg = mav.parse_char(data)
            except (OSError, ValueError) as exc:  # a transport hiccup or a frame pymavlink chokes on
                self.bad_frames += 1
                self.last_error = str(exc)
                break
            if msg is None:
                if not data:
                    break
                continue
            budget -= 1
            self._take(msg, None, out)
        return out

    def _receive_datagrams(self, budget: int) -> list:
        """UDP: parse each whole datagram on its own (a lockstep bundle is one). A sender becomes
        one of pymavlink's peers (whom its writes reach) only once it has sent a usable frame."""
        conn, out = self.conn, []
        while budget > 0:
            try:
                data, addr = conn.port.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # an ICMP error from an earlier send: the peer is not there yet
                continue
            foreign = self.peer is not None and addr != self.peer  # read, tagged, never answered
            budget = self._datagram(data, addr, budget, out, foreign)
        return out

    def _datagram(self, data: bytes, addr, budget: int, out: list, foreign: bool = False) -> int:
        """One datagram's frames into ``out`` (at most ``budget``); returns the budget left.
        The tick's messages take the fast path (:mod:`.fastframe`) when they come exactly as
        expected; pymavlink parses every other frame, so every refusal is its, with its reason."""
        mav, fast = self.mav, self.fast
        taken, n, off = len(out), len(data), 0
        leftover = b""
        try:
            while off < n and budget > 0:
                if fast is not None:
                    first = len(out)
                    off = fast.parse(data, budget, out, off)
                    for msg in out[first:]:
                        msg.link_source = addr  # fast-path messages are always usable frames (_take)
                    budget -= len(out) - first
                    if off >= n or budget <= 0:
                        break
                # pymavlink from here, frame by frame, until a frame the fast path takes
                mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, _MIN_FRAME
                msg = mav.parse_char(data[off:] if off else data)
                while msg is not None:
                    budget -= 1
                    self._take(msg, addr, out)
                    off = n - mav.buf_len()
                    if budget <= 0 or off >= n or (fast is not None and fast.takes(data, off)):
                        break
                    msg = mav.parse_char(b"")
                if msg is None or budget <= 0:  # a frame never spans datagrams: a leftover is
                    leftover = mav.buf[mav.buf_index :]  # torn, or over the budget
                    break
        except Exception as exc:  # whatever pymavlink raises on a hostile datagram
            self.last_error = str(exc)
            self._reject(data, f"{type(exc).__name__}: {exc}")
            return budget - 1
        mav.total_bytes_received += n
        if not leftover and off < n:  # the budget ran out within the fast frames
            leftover = data[off:]
        if leftover:
            why = "over the frame budget" if budget <= 0 else "a torn frame at the end of a datagram"
            self._reject(leftover, why)
        if len(out) > taken and not foreign:
            self._heard_from(addr)
        return budget

    def _take(self, msg, addr, out: list) -> None:
        """One parsed frame: a message for the caller, or a refusal. On a signed link a message of
        an id the dialect lacks is refused too: pymavlink returns those before it checks a
        signature (or a CRC: it cannot without the id's CRC_EXTRA)."""
        if msg.get_type() == "BAD_DATA":
            self._reject(msg.data, self.mav.refusal_of(msg.data, msg.reason))
        elif self.signed and msg.get_msgId() < 0:
            self._reject(msg.get_msgbuf(), "unsigned")
        else:
            msg.link_source = addr
            out.append(msg)

    def _heard_from(self, addr) -> None:
        """pymavlink's peer bookkeeping for a sender of usable frames: a UDP server writes to every
        peer it has (at most MAX_PEERS, the latest), a broadcast link to the last."""
        conn = self.conn
        if conn.udp_server:
            conn.clients.discard(addr)
            conn.clients.add(addr)
            while len(conn.clients) > MAX_PEERS:
                oldest = min(conn.clients, key=lambda a: conn.clients_last_alive.get(a, 0.0))
                conn.clients.discard(oldest)
                conn.clients_last_alive.pop(oldest, None)
            conn.clients_last_alive[addr] = time.time()
        elif conn.broadcast:
            conn.last_address = addr

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()


def free_udp_port() -> int:
    """A UDP port free on loopback now (for tests and ``ppf fly``)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
