"""MAVLink 2 message signing on a link: the key, its file, and a signature check that holds.

Owns what signing needs beyond pymavlink:

- **The key**: 32 bytes. A key file holds either those bytes as 64 hex digits, or a
  passphrase, whose SHA-256 is the key — as MAVProxy's ``signing setup PASSPHRASE`` makes it, so
  MAVProxy with the same passphrase signs with the same key. :func:`load_key` refuses a file
  that its group or others may read (a key anyone can read signs for anyone), with one line
  saying how to fix it; :func:`write_key` writes one atomically, readable by its owner only.
  ``ppf signing-key FILE`` makes a fresh random key (or one from ``--passphrase``).
- **The check**: :class:`SigningMAVLink` is pymavlink's parser with the signature checked
  *before* the timestamp is recorded. pymavlink records a frame's timestamp for its stream
  first and checks the signature after, so one forged frame with a far-future timestamp and
  a wrong signature would make every later genuine frame of that stream "old" — a stranger
  without the key could silence a ground station. Here a frame is accepted only with a good
  signature and a timestamp newer than the last one of its stream (link id, sysid, compid);
  a new stream's first frame may be at most a minute older than our own clock.
- **What is dropped and why**: with a key, an unsigned frame, a MAVLink 1 frame (it cannot
  carry a signature), a bad signature and a replayed one (its timestamp not newer) are each
  refused, and :attr:`SigningMAVLink.refusal` names why for the link's reject list.

Timestamps are pymavlink's: 10 µs units since 2015-01-01, started from the wall clock and
advanced by one per frame sent.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import os
import secrets
import stat
import struct
import sys
from pathlib import Path

from ppf.protocol.dialect import mavlink

KEY_BYTES = 32
NEW_STREAM_SLACK = 6_000_000  # a new stream's first timestamp may lag ours by 60 s (10 µs units)
EPOCH_2015_S = 1_420_070_400
_TIMESTAMP = struct.Struct("<IH")


class KeyFileError(ValueError):
    """A key file that cannot be used: one line naming it and why."""


def key_from_passphrase(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASSPHRASE`` makes: SHA-256 of the passphrase."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_key(path: str | os.PathLike[str]) -> bytes:
    """The 32-byte key in ``path`` (64 hex digits, or a passphrase on the first line)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise KeyFileError(f"signing key {path}: no such file (make one: ppf signing-key {path})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise KeyFileError(f"signing key {path}: cannot read it ({exc})") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyFileError(
            f"signing key {path}: group or others may read it (mode {stat.S_IMODE(mode):o}); "
            f"make it yours alone: chmod 600 {path}"
        )
    line = text.strip().splitlines()[0].strip() if text.strip() else ""
    if not line:
        raise KeyFileError(f"signing key {path}: empty (64 hex digits or a passphrase)")
    if len(line) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(line)
        except ValueError:
            pass  # 64 characters, not all hex: a passphrase
    return key_from_passphrase(line)


def new_key() -> bytes:
    """A fresh random key."""
    return secrets.token_bytes(KEY_BYTES)


def write_key(path: str | os.PathLike[str], key: bytes) -> None:
    """Write ``key`` as 64 hex digits to ``path``, atomically, mode 600."""
    if len(key) != KEY_BYTES:
        raise ValueError(f"a signing key is {KEY_BYTES} bytes, got {len(key)}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)  # whatever the umask
        os.write(fd, (key.hex() + "\n").encode())
    finally:
        os.close(fd)
    os.replace(tmp, path)


def timestamp_now(now_unix_s: float) -> int:
    """A signing timestamp for wall time ``now_unix_s``: 10 µs units since 2015-01-01."""
    return max(0, int((now_unix_s - EPOCH_2015_S) * 100_000))


class SigningMAVLink(mavlink.MAVLink):
    """pymavlink's MAVLink with a signature check that verifies before it records (module doc)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.refusal = ""  # why the latest frame's signature was refused

    def enable_signing(self, key: bytes, timestamp: int, link_id: int = 0) -> None:
        """Sign what we send and accept only what is signed with ``key`` from now on."""
        if len(key) != KEY_BYTES:
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, got {len(key)}")
        s = self.signing
        s.secret_key, s.sign_outgoing, s.link_id = bytes(key), True, link_id
        s.timestamp = max(s.timestamp, timestamp)
        s.stream_timestamps = {}
        s.allow_unsigned_callback = self._unsigned

    def decode(self, msgbuf: bytearray):
        self.refusal = ""  # each frame's own reason: pymavlink asks _unsigned after a bad signature too
        return super().decode(msgbuf)

    def _unsigned(self, mav, msg_id: int) -> bool:
        self.refusal = self.refusal or "unsigned"
        return False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        s = self.signing
        expected = hashlib.sha256(s.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            self.refusal = "bad signature"
            return False
        low, high = _TIMESTAMP.unpack(bytes(msgbuf[-12:-6]))
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = s.stream_timestamps.get(stream)
        if (last is not None and timestamp <= last) or (
            last is None and timestamp + NEW_STREAM_SLACK < s.timestamp
        ):
            self.refusal = "replayed"
            return False
        s.stream_timestamps[stream] = timestamp
        s.timestamp = max(s.timestamp, timestamp)
        return True

    def refusal_of(self, data: bytes | bytearray, reason: str) -> str:
        """The kind of a frame pymavlink refused: a signing refusal by name, else ``reason``."""
        if reason != "Invalid signature":
            return reason
        if data[:1] == b"\xfe":
            return "MAVLink 1 frame (cannot be signed)"
        return self.refusal or "bad signature"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "signing-key",
        help="make a MAVLink 2 signing key file (mode 600) for --signing-key",
        description="Write a signing key file: a fresh random 32-byte key, or the key MAVProxy's "
        "'signing setup PASSPHRASE' makes from a passphrase (SHA-256).",
    )
    p.add_argument("file", help="the key file to write (refuses to overwrite one)")
    p.add_argument("--passphrase", help="derive the key from this passphrase instead of at random")
    p.set_defaults(handler=_make_key)


def _make_key(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if path.exists():
        raise KeyFileError(f"signing key {path}: already exists (remove it first to make a new one)")
    key = key_from_passphrase(args.passphrase) if args.passphrase else new_key()
    try:
        write_key(path, key)
    except OSError as exc:
        raise KeyFileError(f"signing key {path}: {exc.strerror or exc}") from None
    print(f"ppf signing-key: wrote {path} (mode 600)", file=sys.stderr)
    return 0
