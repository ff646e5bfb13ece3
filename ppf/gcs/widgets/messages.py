"""The Messages tab: the vehicle's STATUSTEXT and the ground station's own events (the vehicle
lost and back, refusals, transfers), one line each, coloured by severity.

A line is written only while the tab is shown, at the tab's width (a hidden RichLog has none and
would wrap at its minimum), and the whole list is written again when the width changes. The
newest line stays in view unless the operator has scrolled back; the arrows, Page Up/Down, Home
and End scroll."""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import RichLog, TabPane

from ..model import Message
from ..session import GcsSession

SEVERITY_STYLES = {
    0: "bold red",
    1: "bold red",
    2: "bold red",
    3: "red",
    4: "yellow",
    5: "cyan",
    6: "",
    7: "dim",
}


class MessageLog(RichLog):
    """The list, scrolled from the keyboard (a RichLog alone has no keys)."""

    BINDINGS: ClassVar = [
        Binding("up", "scroll_up", "scroll up", show=False),
        Binding("down", "scroll_down", "scroll down", show=False),
        Binding("home", "scroll_home", "first", show=False),
        Binding("end", "scroll_end", "newest", show=False),
        Binding("pageup", "page_up", "page up", show=False),
        Binding("pagedown", "page_down", "page down", show=False),
    ]


class MessagesTab(TabPane):
    def __init__(self) -> None:
        super().__init__("4 Messages", id="messages")
        self._shown = 0  # the session's running total of messages already written
        self._width = 0  # the width they were written at

    def compose(self) -> ComposeResult:
        yield MessageLog(id="log", wrap=True, markup=False, max_lines=1000, min_width=20)

    def reset(self) -> None:
        """Start again from the session's first message (a new session, after a seek)."""
        self._shown = 0
        self.query_one("#log", RichLog).clear()

    def show(self, session: GcsSession, label: Callable[[float], str]) -> None:
        """Append what arrived since the last call (a RichLog only appends, so it costs nothing
        idle); ``label`` turns a message's time into its stamp. Hidden, it waits: lines are
        written at the width they are seen at."""
        log = self.query_one("#log", RichLog)
        width = log.scrollable_content_region.width
        if not self.is_on_screen or width < 20:
            return
        if width != self._width:  # shown at a new width: every line again, wrapped to it
            self._width, self._shown = width, 0
            log.clear()
        messages: list[Message] = list(session.model.messages)
        total = session.model.messages_total
        new = messages[max(0, len(messages) - (total - self._shown)) :] if total > self._shown else []
        follow = log.is_vertical_scroll_end or not log.lines  # scrolled back: stay there
        for msg in new:
            style = SEVERITY_STYLES.get(msg.severity, "")
            line = Text()
            line.append(f"{label(msg.t_s)} ", "dim")
            line.append(f"{msg.severity_name:<9}", style)
            line.append(f"{'GCS ' if msg.source == 'gcs' else ''}{msg.text}", style)
            log.write(line, scroll_end=follow)
        self._shown = total
