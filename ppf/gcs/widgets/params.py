"""The Params tab: the vehicle's parameters (filtered by name), their ranges where the vehicle is
ppf, how many have arrived, and the last parameter action's outcome."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.widgets import DataTable, Static, TabPane

from ..session import GcsSession
from .mission import refill


class ParamsTab(TabPane):
    def __init__(self) -> None:
        super().__init__("Params", id="params")
        self.rows: tuple | None = None  # (name, value, range) per row as shown; None: redraw
        self.filter = ""

    def compose(self) -> ComposeResult:
        yield Static(id="params-status")
        yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)

    def on_mount(self) -> None:
        self.query_one("#param-table", DataTable).add_columns("name", "value", "range")

    @property
    def selected(self) -> tuple[str, str, str] | None:
        """(name, value, range) of the row under the cursor, or None with no rows."""
        if not self.rows:
            return None
        return self.rows[min(self.query_one("#param-table", DataTable).cursor_row, len(self.rows) - 1)]

    def reset(self) -> None:
        self.rows = None

    def show(self, session: GcsSession, live: bool) -> None:
        m = session.model
        names = sorted(n for n in m.params if self.filter.upper() in n.upper())
        rows = []
        for name in names:
            limits = session.param_range(name)
            rng = "" if limits is None else f"{limits[0]:g}..{limits[1]:g}"
            rows.append((name, f"{m.params[name].value:g}", rng))
        shown = tuple(rows)
        if m.param_count:
            got = f"{len(m.params)} of {m.param_count} parameters"
        else:
            got = "no parameters (r to fetch)" if live else "no parameters in this log"
        filt = f" · filter '{self.filter}'" if self.filter else ""
        last = f" · {session.status}" if session.status else ""
        self.query_one("#params-status", Static).update(got + filt + last)
        if shown != self.rows:
            table = self.query_one("#param-table", DataTable)
            selected = self.rows[table.cursor_row][0] if self.rows and rows else None
            refill(table, rows)
            names_shown = [r[0] for r in rows]
            if selected in names_shown:  # the cursor stays on the parameter, not the row number
                table.move_cursor(row=names_shown.index(selected))
            self.rows = shown
