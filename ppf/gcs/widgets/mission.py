"""The Mission tab: the items on screen (from a file, or downloaded; "edited: not uploaded"
while they have edits the vehicle has not got), the vehicle's progress, the transfer in
progress and the last mission action's outcome (in full: the status line wraps)."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.widgets import DataTable, ProgressBar, Static, TabPane

from ppf.missions.model import items_said

from ..session import GcsSession, items_summary


def refill(table: DataTable, rows: list) -> None:
    """Replace a table's rows, keeping the cursor where it was (or on the last row)."""
    cursor = table.cursor_row
    table.clear()
    table.add_rows(rows)
    if rows:
        table.move_cursor(row=min(cursor, len(rows) - 1))


class MissionTab(TabPane):
    def __init__(self) -> None:
        super().__init__("2 Mission", id="mission")
        self._items_shown: list | None = None
        self._select: int | None = None  # the row to put the cursor on at the next redraw

    def compose(self) -> ComposeResult:
        yield Static(id="mission-status")
        yield ProgressBar(total=1.0, show_eta=False, id="transfer")
        yield DataTable(id="items", cursor_type="row", zebra_stripes=True)

    def on_mount(self) -> None:
        self.query_one("#items", DataTable).add_columns("#", "command", "lat", "lon", "alt m", "")

    @property
    def selected(self) -> int:
        """The row (mission item) under the cursor."""
        return self.query_one("#items", DataTable).cursor_row

    def select(self, row: int) -> None:
        """Put the cursor on ``row`` once the table shows it (after an insert or a move)."""
        self._select = row

    def reset(self) -> None:
        self._items_shown = None

    def show(self, session: GcsSession) -> None:
        m = session.model
        source = f" ({session.items_source})" if session.items_source else ""
        if session.edited:  # what matters most about the mission on screen: the vehicle has not got it
            source = ", edited: not uploaded"
        current = f"current item {m.mission_current}" if m.mission_current >= 0 else "no current item"
        count = f"{items_said(m.mission_count)}, " if m.mission_count else ""
        line = f"{items_said(len(session.items))}{source} · vehicle: {count}{current}"
        if session.status:
            line += f" · {session.status}"
        self.query_one("#mission-status", Static).update(line)
        progress = session.transfer_progress
        bar = self.query_one("#transfer", ProgressBar)
        bar.display = progress is not None
        if progress is not None:
            bar.update(progress=progress)
        rows = items_summary(session.items)
        marked = [(("▶ " if int(r[0]) == m.mission_current else "  ") + r[0], *r[1:]) for r in rows]
        if marked != self._items_shown:
            refill(self.query_one("#items", DataTable), marked)
            self._items_shown = marked
        if self._select is not None and marked:
            self.query_one("#items", DataTable).move_cursor(row=min(self._select, len(marked) - 1))
        self._select = None
