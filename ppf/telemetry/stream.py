"""``ppf replay --to URL``: a replay's logged frames sent to any MAVLink peer at log timing.

Owns the streaming loop: each frame's exact logged bytes (not re-encoded, so sysid, compid,
sequence numbers and signatures survive), joined into writes no larger than a UDP datagram
should be, paced on the wall clock at log time / speed, until the end or Ctrl-C.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ppf.protocol import ids
from ppf.transport import Link

from .replay import Replay

# One write carries consecutive due frames up to this size: under a 1500-byte Ethernet MTU, so
# a UDP datagram is never fragmented (a MAVLink 2 frame is at most 280 bytes).
MAX_WRITE_BYTES = 1400
# The longest single sleep while streaming, so a long gap in the log is waited in short steps.
MAX_SLEEP_S = 0.25
EXIT_INTERRUPTED = 130


def _writes(frames: Sequence[bytes]) -> list[bytes]:
    """Consecutive frames joined into writes of at most MAX_WRITE_BYTES (a frame never split)."""
    writes: list[bytes] = []
    chunk: list[bytes] = []
    size = 0
    for frame in frames:
        if chunk and size + len(frame) > MAX_WRITE_BYTES:
            writes.append(b"".join(chunk))
            chunk, size = [], 0
        chunk.append(frame)
        size += len(frame)
    if chunk:
        writes.append(b"".join(chunk))
    return writes


def stream(replay: Replay, url: str) -> int:
    """Send the replay's frames to ``url`` at log timing / speed until the end or Ctrl-C, then
    print one summary line. The bytes go out through pymavlink's connection as logged (a
    ``udpin`` URL reaches only peers it has heard from, as in pymavlink)."""
    link = Link(url, *ids.COMPANION)  # its ids are unused: only logged bytes go out
    sent = 0
    from_s = replay.t_s
    interrupted = False
    wall_start_s = last_s = time.monotonic()
    try:
        while (next_s := replay.next_s) is not None:
            wait_s = (next_s - replay.t_s) / replay.speed
            if wait_s > 0:
                time.sleep(min(wait_s, MAX_SLEEP_S))
            now_s = time.monotonic()
            frames = replay.advance(now_s - last_s)
            last_s = now_s
            for data in _writes(frames):
                link.conn.write(data)
            sent += len(frames)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        link.close()
    wall_s = time.monotonic() - wall_start_s
    what = "interrupted: sent" if interrupted else "sent"
    print(
        f"{what} {sent} frames from {replay.topic} to {url}: {replay.t_s - from_s:.2f} s of log "
        f"({from_s:.2f}..{replay.t_s:.2f} s) in {wall_s:.2f} s wall at speed {replay.speed:g}"
    )
    return EXIT_INTERRUPTED if interrupted else 0
