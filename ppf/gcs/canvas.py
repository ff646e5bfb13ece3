"""A braille-dot canvas for the track view: lines and points in metres, scaled to fit a box.

Owns the drawing of the mission path, the trail, the vehicle and the waypoints' numbers into
terminal cells, at a scale rounded to a readable figure. Each cell is a Unicode braille
character (2 × 4 dots), so a 60 × 20 cell view has 120 × 80 dots, and the dots are square on a
terminal whose cells are twice as tall as wide, so circles stay round. A label (a waypoint's
number) replaces the dots of the cells it covers, unless a layer it yields to (the vehicle,
home) was drawn there; a glyph (the vehicle's heading arrow, home's H) replaces whatever is in
its cell. A cell shows one colour: that of the highest-priority layer drawn in it. Pure: points
in, a ``rich.text.Text`` out. (No maintained library draws braille into Rich text; this is the
60 lines it takes.)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence

from rich.text import Text

BRAILLE_BASE = 0x2800
# Dot bit for (column 0..1, row 0..3) within a cell (Unicode braille patterns).
DOT_BITS = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))
READABLE = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)  # scale figures, per decade


class BrailleCanvas:
    """``cols`` × ``rows`` cells; :meth:`fit` the world box first, then draw in metres (N, E)."""

    def __init__(self, cols: int, rows: int) -> None:
        self.cols, self.rows = max(1, cols), max(1, rows)
        self.width, self.height = 2 * self.cols, 4 * self.rows  # dots
        self.cells: dict[tuple[int, int], list[int]] = {}  # (col, row) → [bits, layer priority]
        # (col, row) → (character, its layer, the layer of dots it yields to)
        self.labels: dict[tuple[int, int], tuple[str, float, float]] = {}
        self.scale = 1.0  # dots per metre
        self.origin_ne = (0.0, 0.0)  # the world point at the canvas centre

    def fit(
        self, points_ne: Iterable[tuple[float, float]], margin: float = 0.05, min_span_m: float = 1.0
    ) -> bool:
        """Scale so every point fits, the same scale both ways, centred; the box shows at least
        ``min_span_m`` each way (a lone point is not drawn at a millimetre a column). Returns
        whether there was anything to fit."""
        pts = [(n, e) for n, e in points_ne if math.isfinite(n) and math.isfinite(e)]
        if not pts:
            return False
        ns, es = [p[0] for p in pts], [p[1] for p in pts]
        span_n, span_e = max(ns) - min(ns), max(es) - min(es)
        usable_w, usable_h = self.width * (1 - 2 * margin), self.height * (1 - 2 * margin)
        self.scale = min(usable_w / max(span_e, min_span_m), usable_h / max(span_n, min_span_m))
        self.origin_ne = ((max(ns) + min(ns)) / 2, (max(es) + min(es)) / 2)
        return True

    def round_scale(self, slack: float = 0.0) -> None:
        """Coarsen the scale to the next readable figure of metres a column (1, 1.5, 2, 2.5, 3,
        4, 5, 6 or 8 × 10ⁿ: at most a third more), so a legend says it exactly. ``slack`` lets
        the drawing grow that fraction into :meth:`fit`'s margin instead (10.1 m is shown at
        10, not 15); with ``slack`` up to the margin, what was fitted still fits."""
        per_column = self.metres_per_column * (1.0 - slack)
        decade = 10.0 ** math.floor(math.log10(per_column))
        nice = next(f * decade for f in READABLE if f * decade >= per_column * (1 - 1e-9))
        self.scale = 2.0 / nice

    def to_dot(self, n: float, e: float) -> tuple[int, int]:
        x = self.width / 2 + (e - self.origin_ne[1]) * self.scale  # east to the right
        y = self.height / 2 - (n - self.origin_ne[0]) * self.scale  # north up
        return math.floor(x), math.floor(y)

    def dot(self, x: int, y: int, layer: int) -> None:
        if not (0 <= x < self.width and 0 <= y < self.height):
            return
        cell = self.cells.setdefault((x // 2, y // 4), [0, layer])
        cell[0] |= DOT_BITS[x % 2][y % 4]
        cell[1] = max(cell[1], layer)

    def point(self, n: float, e: float, layer: int) -> None:
        self.dot(*self.to_dot(n, e), layer)

    def mark(self, n: float, e: float, layer: int, size: int = 1) -> None:
        """A plus sign centred on (n, e), ``size`` dots each way: a waypoint, home, the vehicle."""
        if not (math.isfinite(n) and math.isfinite(e)):
            return
        x, y = self.to_dot(n, e)
        for k in range(-size, size + 1):
            self.dot(x + k, y, layer)
            self.dot(x, y + k, layer)

    def label(self, n: float, e: float, text: str, layer: int, yield_to: int | None = None) -> None:
        """``text`` in the cells just right of (n, e) (a waypoint's number), over the dots drawn
        there, except those of layer ``yield_to`` and above (the vehicle's mark stays visible)."""
        if not (math.isfinite(n) and math.isfinite(e)):
            return
        x, y = self.to_dot(n, e)
        col, row = x // 2 + 1, y // 4
        for k, char in enumerate(text):
            self._put(col + k, row, char, layer, layer + 1 if yield_to is None else yield_to)

    def glyph(self, n: float, e: float, char: str, layer: int) -> None:
        """``char`` in the cell of (n, e), over everything drawn there (the vehicle's arrow,
        home's H): a shape that reads on a terminal without colour."""
        if math.isfinite(n) and math.isfinite(e):
            x, y = self.to_dot(n, e)
            self._put(x // 2, y // 4, char, layer, math.inf)

    def _put(self, col: int, row: int, char: str, layer: float, yield_to: float) -> None:
        """A character in a cell, unless one of a higher layer is there."""
        if 0 <= col < self.cols and 0 <= row < self.rows:
            there = self.labels.get((col, row))
            if there is None or there[1] <= layer:
                self.labels[(col, row)] = (char, layer, yield_to)

    @property
    def metres_per_column(self) -> float:
        """The scale, for a legend: a cell is two dots wide."""
        return 2.0 / self.scale

    def polyline(self, points_ne: Sequence[tuple[float, float]], layer: int) -> None:
        """Straight lines between consecutive points, one dot per dot-step."""
        dots = [self.to_dot(n, e) for n, e in points_ne if math.isfinite(n) and math.isfinite(e)]
        if len(dots) == 1:
            self.dot(*dots[0], layer)
        for (x0, y0), (x1, y1) in itertools.pairwise(dots):
            steps = min(max(abs(x1 - x0), abs(y1 - y0), 1), 4 * (self.width + self.height))
            for k in range(steps + 1):
                self.dot(round(x0 + (x1 - x0) * k / steps), round(y0 + (y1 - y0) * k / steps), layer)

    def render(self, styles: dict[int, str]) -> Text:
        """The canvas as text, each cell in its layer's style."""
        text = Text(no_wrap=True, overflow="crop")
        for row in range(self.rows):
            run, run_style = [], ""  # consecutive cells of one style go in as one span
            for col in range(self.cols):
                cell, label = self.cells.get((col, row)), self.labels.get((col, row))
                if label is not None and (cell is None or cell[1] < label[2]):
                    char, style = label[0], styles.get(label[1], "")
                elif cell is None:
                    char, style = " ", ""
                else:
                    char, style = chr(BRAILLE_BASE + cell[0]), styles.get(cell[1], "")
                if style != run_style and run:
                    text.append("".join(run), run_style)
                    run = []
                run.append(char)
                run_style = style
            text.append("".join(run) + ("\n" if row < self.rows - 1 else ""), run_style)
        return text
