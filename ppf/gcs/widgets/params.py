"""The Params tab: the vehicle's parameters with what ppf's schema says of each (description,
unit, range, default, a choice's names), those changed from their default marked, a live
filter, how many have arrived, and the last parameter action's outcome.

At 80 columns the table is name, value, unit and a ``*`` for a value changed from its default;
the selected parameter's description, range and default are on the lines under it. From 100
columns the table adds the range and the default. A vehicle that is not ppf (ArduPilot, PX4)
shows its names and values, and blanks for what is not known here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Input, Static, TabPane

from ppf.protocol.parameters import BY_NAME, ParamSchema

from ..inputs import parse_number
from ..session import GcsSession
from .mission import refill

WIDE_COLUMNS = 100  # from this many columns the table shows each parameter's range and default
MODIFIED = "*"
GAIN_SET = BY_NAME["GAIN_SET"]


@dataclass(frozen=True)
class ParamRow:
    """One parameter as the tab shows it."""

    name: str
    value: float
    spec: ParamSchema | None  # None: not a ppf parameter, or not a ppf vehicle
    gain_set: float | None = None  # the vehicle's GAIN_SET, for a parameter GAIN_SET loads

    @property
    def default_known(self) -> bool:
        """Whether the schema's default is this parameter's: a gain's default is the first gain
        set's, so with another set loaded it is not known here."""
        if self.spec is None:
            return False
        return not self.spec.by_gain_set or (self.gain_set is not None and GAIN_SET.is_default(self.gain_set))

    @property
    def modified(self) -> bool:
        return self.default_known and not self.spec.is_default(self.value)

    def value_text(self) -> str:
        label = self.spec.label(self.value) if self.spec else ""
        return f"{self.value:g}" + (f" {label}" if label else "")

    def range_text(self) -> str:
        return "" if self.spec is None else f"{self.spec.low:g}..{self.spec.high:g}"

    def default_text(self) -> str:
        if self.spec is None:
            return ""
        label = self.spec.label(self.spec.default)
        return f"{self.spec.default:g}" + (f" {label}" if label else "")

    def cells(self, wide: bool) -> tuple[str, ...]:
        unit, mark = (self.spec.unit if self.spec else ""), (MODIFIED if self.modified else "")
        if wide:
            return (self.name, self.value_text(), unit, self.range_text(), self.default_text(), mark)
        return (self.name, self.value_text(), unit, mark)

    def choices_text(self) -> str:
        """A choice's values and names: ``0 smc, 1 ladrc``."""
        return ", ".join(f"{i} {label}" for i, label in enumerate(self.spec.labels)) if self.spec else ""

    def detail(self) -> str:
        """What the lines under the table say of the selected parameter."""
        s = self.spec
        if s is None:
            return (
                f"{self.name} = {self.value:g}: not a ppf parameter; no description, unit, range or default"
            )
        limits = f"range {self.range_text()}" + (f" {s.unit}" if s.unit else "")
        limits += " (whole numbers)" if s.integer and not s.labels else ""
        if s.labels:
            limits += f" ({self.choices_text()})"
        if not self.default_known:
            now = "is not fetched yet" if self.gain_set is None else f"{self.gain_set:g} loads its own"
            state = f"default {self.default_text()} with GAIN_SET 0; GAIN_SET {now}"
        elif self.modified:
            state = f"default {self.default_text()} · modified from its default"
        else:
            state = f"default {self.default_text()} · unchanged"
        return f"{self.name}: {s.description}\n{limits} · {state}"

    def question(self) -> str:
        """The edit prompt's question: the range, unit and default to keep within."""
        s = self.spec
        if s is None:
            return f"{self.name} (no range known for this vehicle):"
        if s.labels:
            limits = self.choices_text()
        else:
            limits = self.range_text() + (f" {s.unit}" if s.unit else "")
        return f"{self.name}: {limits}; default {self.default_text()}:"

    def parse(self, text: str) -> float:
        """The value typed: a number, or a choice's name; ValueError saying why not."""
        if self.spec is not None and text.strip().lower() in self.spec.labels:
            return float(self.spec.labels.index(text.strip().lower()))
        return parse_number(self.name, text)


class FilterInput(Input):
    """Typing filters the table at once; Enter or Escape goes back to the table. Focused only
    by ``/`` or a click: when a tab is left, focus must not fall into it and take the keys."""

    BINDINGS: ClassVar = [Binding("escape", "leave", "back to the table", show=False)]

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.can_focus = False

    def enter(self) -> None:
        self.can_focus = True
        self.focus()

    def on_click(self) -> None:
        self.enter()

    def on_blur(self) -> None:
        self.can_focus = False

    def action_leave(self) -> None:
        self.screen.query_one("#param-table", DataTable).focus()


class ParamsTab(TabPane):
    def __init__(self) -> None:
        super().__init__("3 Params", id="params")
        self.rows: tuple | None = None  # the table's cells per row as shown; None: redraw
        self.shown: list[ParamRow] = []
        self.filter = ""
        self.wide: bool | None = None  # the columns shown: with range and default or not

    def compose(self) -> ComposeResult:
        yield Static(id="params-status")
        yield FilterInput(placeholder="/ to filter by name or description", id="param-filter")
        yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)
        yield Static(id="param-detail")

    @property
    def selected(self) -> ParamRow | None:
        """The parameter under the cursor, or None with no rows."""
        if not self.shown:
            return None
        return self.shown[min(self.query_one("#param-table", DataTable).cursor_row, len(self.shown) - 1)]

    def reset(self) -> None:
        self.rows = None

    def focus_filter(self) -> None:
        self.query_one("#param-filter", FilterInput).enter()

    @on(Input.Changed, "#param-filter")
    def _filter_changed(self, event: Input.Changed) -> None:
        self.filter = event.value.strip()
        self.app.refresh_views()

    @on(Input.Submitted, "#param-filter")
    def _filter_done(self) -> None:
        self.query_one("#param-table", DataTable).focus()

    @on(DataTable.RowHighlighted, "#param-table")
    def _row_highlighted(self) -> None:
        self._show_detail()

    def _show_detail(self) -> None:
        row = self.selected
        self.query_one("#param-detail", Static).update("" if row is None else row.detail())

    def _matches(self, name: str, spec: ParamSchema | None) -> bool:
        words = self.filter.upper()
        return words in name.upper() or (spec is not None and words in spec.description.upper())

    def show(self, session: GcsSession, live: bool) -> None:
        m = session.model
        gain_set = m.params["GAIN_SET"].value if "GAIN_SET" in m.params else None
        every = [ParamRow(n, m.params[n].value, session.param_spec(n), gain_set) for n in sorted(m.params)]
        rows = [r for r in every if self._matches(r.name, r.spec)]
        if m.param_count:
            got = f"{len(m.params)} of {m.param_count} parameters"
            if m.ppf:
                got += f" · {sum(r.modified for r in every)} modified"
        else:
            got = "no parameters (r to fetch)" if live else "no parameters in this log"
        filt = f" · filter '{self.filter}': {len(rows)} shown" if self.filter else ""
        last = f" · {session.status}" if session.status else ""
        self.query_one("#params-status", Static).update(got + filt + last)
        table = self.query_one("#param-table", DataTable)
        wide = self.app.size.width >= WIDE_COLUMNS
        if wide != self.wide:
            table.clear(columns=True)
            columns = (
                ("name", "value", "unit", "range", "default", "mod")
                if wide
                else ("name", "value", "unit", "mod")
            )
            table.add_columns(*columns)
            self.wide, self.rows = wide, None
        cells = tuple(r.cells(wide) for r in rows)
        if cells != self.rows:
            selected = self.selected.name if self.shown and rows else None
            refill(table, list(cells))
            names = [r.name for r in rows]
            if selected in names:  # the cursor stays on the parameter, not the row number
                table.move_cursor(row=names.index(selected))
            self.rows = cells
        self.shown = rows
        self._show_detail()
