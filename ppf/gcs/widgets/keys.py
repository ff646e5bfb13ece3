"""The key bar: every key that works where the operator is, in words, on as many rows as the
terminal's width needs (two at 80 columns).

It is Textual's :class:`~textual.widgets.Footer` (the keys come from the screen's active
bindings, a click presses the key, a disabled key is dimmed), laid out in rows instead of one
line that scrolls out of sight: the app's own keys first (tabs, start, pause, rtl, open, quit),
then the tab's, a row broken between keys, never inside one.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import HorizontalGroup
from textual.widget import Widget
from textual.widgets import Footer
from textual.widgets._footer import FooterKey, FooterLabel, KeyGroup

MAX_ROWS = 3


def cell_width(item: Widget) -> int:
    """Columns an item of a compact footer takes, its margin included (``FooterKey``: key, a
    space, the words and one column of margin; a group: its keys run together, then its label)."""
    if isinstance(item, FooterKey):
        words = f" {item.description}" if item.description else ""
        return len(item.key_display) + len(words) + 1
    if isinstance(item, KeyGroup):
        return sum(len(k.key_display) for k in item.children if isinstance(k, FooterKey)) + 2
    if isinstance(item, FooterLabel):
        return len(str(item.render())) + 1
    return 0


class KeyBar(Footer):
    """The footer, wrapped into rows at the terminal's width."""

    DEFAULT_CSS = """
    KeyBar {
        layout: vertical;
        height: auto;
        max-height: 3;
        overflow: hidden hidden;
    }
    KeyBar > HorizontalGroup.key-row { height: 1; width: 100%; }
    """

    def __init__(self) -> None:
        super().__init__(compact=True, show_command_palette=False)
        self._width = 0  # the width the rows were broken at

    def compose(self) -> ComposeResult:
        items = list(super().compose())
        width = self._width = max(20, self.app.size.width)
        rows: list[list[Widget]] = [[]]
        used = 0
        for item in items:
            w = cell_width(item)
            if rows[-1] and used + w > width and len(rows) < MAX_ROWS:
                rows.append([])
                used = 0
            rows[-1].append(item)
            used += w
        for row in rows:
            with HorizontalGroup(classes="key-row"):
                yield from row

    def on_resize(self) -> None:
        if max(20, self.app.size.width) != self._width:  # the rows break at the new width
            self.call_after_refresh(self.recompose)
