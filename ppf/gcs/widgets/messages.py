"""The Messages tab: the vehicle's STATUSTEXT and the ground station's own events (the vehicle
lost and back, refusals, transfers), one line each, coloured by severity."""

from __future__ import annotations

from collections.abc import Callable

from rich.text import Text
from textual.app import ComposeResult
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


class MessagesTab(TabPane):
    def __init__(self) -> None:
        super().__init__("Messages", id="messages")
        self._shown = 0  # the session's running total of messages already written

    def compose(self) -> ComposeResult:
        yield RichLog(id="log", wrap=True, markup=False, max_lines=1000, min_width=20)

    def reset(self) -> None:
        """Start again from the session's first message (a new session, after a seek)."""
        self._shown = 0
        self.query_one("#log", RichLog).clear()

    def show(self, session: GcsSession, label: Callable[[float], str]) -> None:
        """Append what arrived since the last call (a RichLog only appends, so it costs nothing
        idle); ``label`` turns a message's time into its stamp."""
        messages: list[Message] = list(session.model.messages)
        total = session.model.messages_total
        new = messages[max(0, len(messages) - (total - self._shown)) :] if total > self._shown else []
        log = self.query_one("#log", RichLog)
        for msg in new:
            style = SEVERITY_STYLES.get(msg.severity, "")
            line = Text()
            line.append(f"{label(msg.t_s)} ", "dim")
            line.append(f"{msg.severity_name:<9}", style)
            line.append(f"{'GCS ' if msg.source == 'gcs' else ''}{msg.text}", style)
            log.write(line)
        self._shown = total
