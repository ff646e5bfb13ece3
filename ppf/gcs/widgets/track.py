"""The Flight tab's map: the trail, the mission path (the item being flown highlighted, items
numbered), the circle the vehicle holds and its way home in RTL, home (``H``) and the vehicle
(an arrow pointing its heading), fitted to the box at a rounded scale and drawn in braille dots
(:mod:`ppf.gcs.canvas`). Every mark has a shape, so a terminal without colour shows it too.

The hold circle is the vehicle's: its centre from POSITION_TARGET_GLOBAL_INT (ppf's autopilot
sends it in hold and RTL), its radius the HOLD_RADIUS parameter (the session asks for it). RTL
flies to the nearest point of that circle about home, then holds on it."""

from __future__ import annotations

import math

from rich.text import Text
from textual.widgets import Static

from ppf.missions.geometry import segment_points

from ..canvas import BrailleCanvas
from ..session import HOLD_MODES, HOLD_RADIUS, RTL_MODES, GcsSession

# A cell shows its highest layer's colour.
LAYER_PATH, LAYER_TRAIL, LAYER_TARGET, LAYER_OWN, LAYER_HOME, LAYER_VEHICLE = 1, 2, 3, 4, 5, 6
TRACK_STYLES = {
    LAYER_PATH: "blue",
    LAYER_TARGET: "bold yellow",
    LAYER_TRAIL: "green",
    LAYER_OWN: "bold magenta",
    LAYER_HOME: "bold",
    LAYER_VEHICLE: "bold red",
}
ARROWS = "↑↗→↘↓↙←↖"  # the heading to the nearest 45°, from north clockwise
NO_HEADING = "●"
HOME_GLYPH = "H"
MIN_SPAN_M = 100.0  # the least the map shows across: a vehicle alone at home is not a dot per mm
CIRCLE_POINTS = 96
MARGIN = 0.05  # of the box, each side, left free when fitting (a rounded scale may use it)


def arrow(heading_deg: float) -> str:
    """The arrow nearest ``heading_deg`` (true, clockwise from north), or a dot without one."""
    if not math.isfinite(heading_deg):
        return NO_HEADING
    return ARROWS[round(heading_deg % 360.0 / 45.0) % 8]


def own_path(session: GcsSession) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """What the vehicle flies of its own in hold or RTL, as (north, east) metres about home:
    (the circle it holds, the line it flies to it). The circle is empty until both its centre
    and its radius are known; in RTL the line goes from the vehicle to the circle's nearest
    point (to home itself while the radius is not known)."""
    m = session.model
    home, here = m.home, m.position_ne_m
    holding, returning = m.mode in HOLD_MODES, m.mode in RTL_MODES
    if home is None or not (holding or returning):
        return [], []
    centre: tuple[float, float] | None = None
    if m.loiter_centre is not None:
        n, e, _ = home.to_local(*m.loiter_centre, home.alt_m)
        centre = (n, e)
    elif returning:
        centre = (0.0, 0.0)  # ppf's, ArduPilot's and PX4's RTL go home (no rally points here)
    if centre is None:
        return [], []
    radius = m.params[HOLD_RADIUS].value if HOLD_RADIUS in m.params else math.nan
    circle: list[tuple[float, float]] = []
    if math.isfinite(radius) and radius > 0:
        circle = [
            (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a))
            for a in (2 * math.pi * k / CIRCLE_POINTS for k in range(CIRCLE_POINTS + 1))
        ]
    line: list[tuple[float, float]] = []
    if returning and here is not None:
        away = math.hypot(here[0] - centre[0], here[1] - centre[1])
        if not circle or away < 1e-6:
            line = [here, centre]
        else:
            k = radius / away
            line = [here, (centre[0] + (here[0] - centre[0]) * k, centre[1] + (here[1] - centre[1]) * k)]
    if holding and not circle:
        line = [centre]  # the centre alone, as a point, until the radius comes
    return circle, line


def render_track(session: GcsSession, cols: int, rows: int) -> tuple[Text, str]:
    """The map in ``cols`` × ``rows`` cells, and its title (the scale once something is drawn)."""
    canvas = draw_track(session, cols, rows)
    if canvas is None:
        return Text("no position or mission yet", style="dim"), "track"
    return canvas.render(TRACK_STYLES), f"N ↑ · {canvas.metres_per_column:g} m/column"


def draw_track(session: GcsSession, cols: int, rows: int) -> BrailleCanvas | None:
    """The map drawn on a canvas of ``cols`` × ``rows`` cells; None with nothing to draw."""
    canvas = BrailleCanvas(cols, rows)
    model = session.model
    mission = session.path()
    path, owners = mission if mission is not None else (None, ())
    segments = [segment_points(seg, 120) for seg in path.segments] if path is not None else []
    trail = list(model.trail)
    circle, line = own_path(session)
    has_home = model.home is not None or session.file_home is not None
    points = [pt for seg in segments for pt in seg] + trail + circle + line
    if not points:
        return None
    canvas.fit(points + ([(0.0, 0.0)] if has_home else []), margin=MARGIN, min_span_m=MIN_SPAN_M)
    canvas.round_scale(slack=MARGIN)
    for pts, owner in zip(segments, owners, strict=True):  # the current item's segments stand out
        canvas.polyline(pts, LAYER_TARGET if owner == model.mission_current else LAYER_PATH)
    canvas.polyline(trail, LAYER_TRAIL)
    canvas.polyline(circle, LAYER_OWN)
    if len(line) == 1:
        canvas.mark(*line[0], LAYER_OWN)
    else:
        canvas.polyline(line, LAYER_OWN)
    for k, (pts, owner) in enumerate(zip(segments, owners, strict=True)):  # leg ends: waypoints
        layer = LAYER_TARGET if owner == model.mission_current else LAYER_PATH
        canvas.mark(*pts[-1], layer)
        if k + 1 == len(owners) or owners[k + 1] != owner:  # an item's last leg: its number
            canvas.label(*pts[-1], str(owner), layer, yield_to=LAYER_HOME)
    if has_home:
        canvas.glyph(0.0, 0.0, HOME_GLYPH, LAYER_HOME)
    if trail:
        canvas.glyph(*trail[-1], arrow(model.heading_deg), LAYER_VEHICLE)
    return canvas


class Track(Static):
    """The map, redrawn from the session to the widget's size."""

    def draw(self, session: GcsSession) -> None:
        width, height = self.size.width, self.size.height
        if width < 4 or height < 2:
            return
        text, self.border_title = render_track(session, width, height)
        self.update(text)
