"""The Flight tab's map: the trail, the mission path (the item being flown highlighted, items
numbered), home and the vehicle, fitted to the box, drawn in braille dots (:mod:`ppf.gcs.canvas`)."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from ppf.missions.geometry import segment_points

from ..canvas import BrailleCanvas
from ..session import GcsSession

LAYER_PATH, LAYER_TRAIL, LAYER_TARGET, LAYER_HOME, LAYER_VEHICLE = 1, 2, 3, 4, 5  # a cell shows its highest
TRACK_STYLES = {
    LAYER_PATH: "blue",
    LAYER_TARGET: "bold yellow",
    LAYER_TRAIL: "green",
    LAYER_VEHICLE: "bold red",
}


class Track(Static):
    """The trail, the mission path (current target highlighted) and the vehicle, fitted."""

    def draw(self, session: GcsSession) -> None:
        width, height = self.size.width, self.size.height
        if width < 4 or height < 2:
            return
        canvas = BrailleCanvas(width, height)
        model = session.model
        mission = session.path()
        path, owners = mission if mission is not None else (None, ())
        segments = [segment_points(seg, 120) for seg in path.segments] if path is not None else []
        trail = list(model.trail)
        canvas.fit([pt for seg in segments for pt in seg] + trail)
        for pts, owner in zip(segments, owners, strict=True):  # the current item's segments stand out
            canvas.polyline(pts, LAYER_TARGET if owner == model.mission_current else LAYER_PATH)
        canvas.polyline(trail, LAYER_TRAIL)
        for k, (pts, owner) in enumerate(zip(segments, owners, strict=True)):  # leg ends: waypoints
            layer = LAYER_TARGET if owner == model.mission_current else LAYER_PATH
            canvas.mark(*pts[-1], layer)
            if k + 1 == len(owners) or owners[k + 1] != owner:  # an item's last leg: its number
                canvas.label(*pts[-1], str(owner), layer, yield_to=LAYER_HOME)
        if model.home is not None or session.file_home is not None:
            canvas.mark(0.0, 0.0, LAYER_HOME)
        if trail:
            canvas.mark(*trail[-1], LAYER_VEHICLE)
        text = canvas.render(TRACK_STYLES)
        if not segments and not trail:
            text = Text("no position or mission yet", style="dim")
            self.border_title = "track"
        else:
            self.border_title = f"N ↑ · {canvas.metres_per_column:.0f} m/column"
        self.update(text)
