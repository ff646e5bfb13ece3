"""STATUSTEXT both ways: a text cut into MAVLink 2 chunks, and chunks joined back into the text.

A STATUSTEXT carries 50 bytes. A longer text goes as chunks with the same ``id`` and
``chunk_seq`` 0, 1, ...; every chunk but the last is exactly 50 bytes, and a shorter one (the
spec's NUL terminator) ends the text — so a full last chunk is followed by an empty one. The
text is UTF-8 and a character may straddle two chunks, so the joiner joins bytes, read from the
frame (pymavlink decodes the field as ASCII), before decoding them.
"""

from __future__ import annotations

from .dialect import mavlink

CHUNK_BYTES = 50


def chunks(severity: int, text: str, text_id: int) -> list:
    """The STATUSTEXT messages for ``text`` (``text_id`` 1..65535 names a chunked one)."""
    data = text.encode("utf-8", "replace")
    if len(data) <= CHUNK_BYTES:
        return [mavlink.MAVLink_statustext_message(severity, data)]
    parts = [data[k : k + CHUNK_BYTES] for k in range(0, len(data), CHUNK_BYTES)]
    if len(parts[-1]) == CHUNK_BYTES:  # a full last chunk has no NUL: an empty chunk ends the text
        parts.append(b"")
    return [mavlink.MAVLink_statustext_message(severity, c, text_id, k) for k, c in enumerate(parts)]


def text_bytes(msg) -> bytes:
    """The text field's bytes as sent, read from the frame: the payload's bytes 1..50, after the
    severity byte, up to the first NUL (or the decoded field, for a message not from the wire)."""
    buf = bytes(msg.get_msgbuf() or b"")
    if len(buf) >= 11 and buf[0] == 0xFD:  # MAVLink 2: 10-byte header, then the payload
        return buf[10 : 10 + buf[1]][1 : 1 + CHUNK_BYTES].split(b"\0", 1)[0]
    if len(buf) >= 7 and buf[0] == 0xFE:  # MAVLink 1: 6-byte header
        return buf[6 : 6 + buf[1]][1 : 1 + CHUNK_BYTES].split(b"\0", 1)[0]
    text = msg.text if isinstance(msg.text, bytes) else msg.text.encode("utf-8")
    return text.split(b"\0", 1)[0]


class Joiner:
    """Feed every STATUSTEXT of one sender; :meth:`feed` returns the texts it completes, as
    ``(severity, text)``. A lost chunk does not lose the rest: what came before it is given,
    marked ``[...]``, and the text goes on from the next chunk, marked ``[...]`` too."""

    def __init__(self) -> None:
        # id → (severity, chunks so far, the chunk_seq expected next)
        self._open: dict[int, tuple[int, list[bytes], int]] = {}

    def feed(self, msg) -> list[tuple[int, str]]:
        data = text_bytes(msg)
        last = len(data) < CHUNK_BYTES  # a short chunk (the NUL terminator) ends the text
        text_id, chunk = getattr(msg, "id", 0), getattr(msg, "chunk_seq", 0)
        if text_id == 0:
            return [(msg.severity, data.decode("utf-8", "replace"))]
        done: list[tuple[int, str]] = []
        severity, parts, expected = self._open.pop(text_id, (msg.severity, [], 0))
        if chunk != expected:  # a chunk was lost: show what came, marked, and go on from here
            if parts:
                done.append((severity, _text(parts) + " [...]"))
            severity, parts = msg.severity, [] if chunk == 0 else [b"[...] "]
        parts.append(data)
        if last:
            done.append((severity, _text(parts)))
        else:
            self._open[text_id] = (severity, parts, chunk + 1)
        return done


def _text(parts: list[bytes]) -> str:
    return b"".join(parts).decode("utf-8", "replace")
