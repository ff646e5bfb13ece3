"""``ppf fly``'s progress line: one line on a terminal, rewritten in place while the flight runs.

Owns what the user sees between ``ppf fly`` starting and its summary: the phase (starting the
processes, waiting for the vehicle's position, uploading, starting the mission; after the
flight, stopping the processes and summarising), and the flight as the ground station hears
it — sim time against ``--duration``, the real-time factor, the vehicle's mode (HEARTBEAT), the
mission item it flies (MISSION_CURRENT) and how far it is
(:meth:`~ppf.gcs.session.GcsSession.to_current_item`). Everything comes from what the
:class:`~ppf.stack.client.GcsClient` already receives; nothing is asked of the vehicle.

The line goes to stderr only when stderr is a terminal and the run is not ``--quiet`` or
``--json`` (so stdout stays the summary alone, and a pipe or a test sees nothing new). It is
redrawn at most :data:`REDRAW_S` apart, cut to the terminal's width (a wrapped line could not be
rewritten), and erased before the summary or an error is printed.
"""

from __future__ import annotations

import os
import sys
import time
from typing import TextIO

from ppf.protocol.ids import SYSID

REDRAW_S = 0.25  # at most four redraws a second
ERASE = "\r\x1b[K"  # back to the line's start, clear to its end (ANSI, every terminal we know)
TIMED = ("SYSTEM_TIME", "GLOBAL_POSITION_INT", "ATTITUDE")  # messages that carry the vehicle's clock
RTF_AFTER_S = 1.0  # the real-time factor is shown once this much wall time of flight has passed


class Progress:
    """The progress line of one flight on ``stream`` (None: say nothing)."""

    def __init__(self, stream: TextIO | None, label: str, duration_s: float) -> None:
        self.stream, self.label, self.duration_s = stream, label, duration_s
        self.shown = False  # a line is on the screen (to erase at the end)
        self.next_draw_s = 0.0
        self.sim_s = -1.0  # the vehicle's clock, the latest heard
        self.start: tuple[float, float] | None = None  # (wall s, sim s) when the flight was first heard

    @classmethod
    def on_terminal(cls, quiet: bool, label: str, duration_s: float) -> Progress:
        """A line on stderr if it is a terminal and the run is not quiet; else a silent one."""
        speak = not quiet and sys.stderr.isatty()
        return cls(sys.stderr if speak else None, label, duration_s)

    def phase(self, text: str) -> None:
        """Before the flight: what is being waited for (drawn at once)."""
        self._draw(f"{self.label}: {text}", force=True)

    def flight(self, gcs, received: list) -> None:
        """A redraw (when due) from what the client knows and the messages just ``received``."""
        if self.stream is None:
            return
        for msg in received:
            if msg.get_type() in TIMED and msg.get_srcSystem() == SYSID:
                self.sim_s = max(self.sim_s, msg.time_boot_ms / 1000.0)
        self.sim_s = max(self.sim_s, gcs.sim_time_ms / 1000.0)
        now = time.monotonic()
        if self.start is None and self.sim_s >= 0:
            self.start = (now, self.sim_s)
        if now >= self.next_draw_s:
            self._draw(self.line(gcs.session, now))

    def line(self, session, now_s: float) -> str:
        """The flight's line: ``ppf fly smc: 12.4/60 s sim, 5.1× real time, auto, item 2/4 (85 m)``."""
        parts = [f"{max(self.sim_s, 0.0):.1f}/{self.duration_s:g} s sim"]
        if self.start is not None and now_s - self.start[0] >= RTF_AFTER_S:
            rtf = (self.sim_s - self.start[1]) / (now_s - self.start[0])
            parts.append(f"{rtf:.1f}× real time")
        parts.append(session.model.mode)
        current = session.to_current_item()
        if current is not None:
            seq, distance_m, _ = current
            parts.append(f"item {seq + 1}/{len(session.items)} ({distance_m:.0f} m)")
        return f"{self.label}: {', '.join(parts)}"

    def _draw(self, text: str, force: bool = False) -> None:
        if self.stream is None or not (force or time.monotonic() >= self.next_draw_s):
            return
        self.stream.write(ERASE + text[: _width(self.stream) - 1])  # the last column may wrap
        self.stream.flush()
        self.shown = True
        self.next_draw_s = time.monotonic() + REDRAW_S

    def close(self) -> None:
        """Erase the line: what follows (the summary, an error) starts on a clean line."""
        if self.stream is not None and self.shown:
            self.stream.write(ERASE)
            self.stream.flush()
            self.shown = False


def _width(stream: TextIO) -> int:
    """The terminal's columns (stderr's own: stdout may be a pipe); 80 if it will not say."""
    try:
        columns = os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError):
        columns = 0
    return columns if columns >= 20 else 80  # 0: a terminal whose size was never set
