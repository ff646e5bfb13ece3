"""``ppf gcs``: the terminal ground station (Textual), and the screens ``ppf replay --gcs`` shows.

Owns the widgets and the keys. The widgets are thin views: five times a second each reads the
session (:mod:`gcs.session`, :mod:`gcs.model`) under the source's lock and redraws what
changed; every action goes to the source (:mod:`gcs.sources`), whose loop runs in a Textual
thread worker and does the talking.

Tabs: Flight (link, mode, GPS, telemetry, controller internals as sparklines, the track with
the mission drawn as its lines and arcs), Mission (items, transfer progress, status), Params
(filter, edit), Messages (STATUSTEXT and the GCS's own events by severity). The main keys are
in the footer, all of them in the command palette (ctrl+p) and the README; the mouse works too.
The layout fits 80 × 24 and grows with the terminal. On a replay the screens are read-only:
nothing is sent, and the keys that would talk to a vehicle say so.
"""

from __future__ import annotations

import gc
import math
import threading
from typing import ClassVar

from rich.text import Text
from textual import on
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import (
    DataTable,
    Footer,
    Header,
    Input,
    Label,
    ProgressBar,
    RichLog,
    Sparkline,
    Static,
    TabbedContent,
    TabPane,
)

from missions.geometry import segment_points

from .canvas import BrailleCanvas
from .model import INTERNAL_SERIES, Message
from .replay import parse_start
from .session import GcsSession, items_summary

REFRESH_S = 0.2
WARNING = 4  # MAV_SEVERITY_WARNING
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
LAYER_PATH, LAYER_TARGET, LAYER_TRAIL, LAYER_VEHICLE = 1, 2, 3, 4
TRACK_STYLES = {
    LAYER_PATH: "blue",
    LAYER_TARGET: "bold yellow",
    LAYER_TRAIL: "green",
    LAYER_VEHICLE: "bold red",
}
SERIES_LABELS = {
    "lat_e1": "ψ e1", "lat_sigma": "ψ σ", "lat_z3": "ψ z3",
    "alt_e1": "h e1", "alt_sigma": "h σ", "alt_z3": "h z3", "xtrack_m": "e_p m",
}  # fmt: skip


def _num(value: float, fmt: str = ".1f", unit: str = "") -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:{fmt}}{unit}"


class Prompt(ModalScreen[str | None]):
    """One line of input (a file name, a value, a time); Escape cancels."""

    BINDINGS: ClassVar = [Binding("escape", "cancel", "cancel")]

    def __init__(self, question: str, value: str = "") -> None:
        super().__init__()
        self.question, self.value = question, value

    def compose(self) -> ComposeResult:
        with Vertical(id="prompt"):
            yield Label(self.question)
            yield Input(value=self.value, id="prompt-input")

    @on(Input.Submitted)
    def submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value)

    def action_cancel(self) -> None:
        self.dismiss(None)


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
        if trail:
            n, e = trail[-1]
            x, y = canvas.to_dot(n, e)
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    canvas.dot(x + dx, y + dy, LAYER_VEHICLE)
        text = canvas.render(TRACK_STYLES)
        if not segments and not trail:
            text = Text("no position or mission yet", style="dim")
        self.update(text)


def _refill(table: DataTable, rows: list) -> None:
    """Replace a table's rows, keeping the cursor where it was (or on the last row)."""
    cursor = table.cursor_row
    table.clear()
    table.add_rows(rows)
    if rows:
        table.move_cursor(row=min(cursor, len(rows) - 1))


class GcsApp(App):
    """The ground station on a source (a live link or a replay)."""

    TITLE = "ppf gcs"
    CSS = """
    #flight { height: 1fr; }
    #left { width: 40; min-width: 34; }
    #status, #telemetry { height: auto; padding: 0 1; }
    .series { height: 1; }
    .series Label { width: 7; padding: 0 0 0 1; }
    .series Sparkline { width: 1fr; }
    .series .value { width: 9; text-align: right; padding: 0 1 0 0; }
    #track { width: 1fr; height: 1fr; border: round $primary-darken-2; }
    #mission-status, #params-status { height: 1; padding: 0 1; }
    #transfer { height: 1; padding: 0 1; }
    TabbedContent { height: 1fr; }
    #replay { height: 1; padding: 0 1; background: $boost; }
    #prompt { width: 70; height: auto; border: thick $primary; background: $surface; padding: 1 2; }
    Prompt { align: center middle; }
    DataTable { height: 1fr; }
    """
    BINDINGS: ClassVar = [
        Binding("1", "tab('flight')", "flight", show=False),
        Binding("2", "tab('mission')", "mission", show=False),
        Binding("3", "tab('params')", "params", show=False),
        Binding("4", "tab('messages')", "messages", show=False),
        Binding("o", "open", "open"),
        Binding("u", "upload", "upload"),
        Binding("d", "download", "download"),
        Binding("s", "start", "start"),
        Binding("p", "pause", "pause"),
        Binding("c", "set_current", "set current", show=False),
        Binding("x", "clear", "clear", show=False),
        Binding("e", "edit", "edit"),
        Binding("r", "refresh_params", "params", show=False),
        Binding("slash", "filter", "filter", show=False),
        Binding("space", "play_pause", "play/pause", show=False),
        Binding("plus,equals_sign", "speed(2.0)", "faster", show=False),
        Binding("minus", "speed(0.5)", "slower", show=False),
        Binding("right_square_bracket", "seek(10)", "+10 s", show=False),
        Binding("left_square_bracket", "seek(-10)", "-10 s", show=False),
        Binding("g", "goto", "go to", show=False),
        Binding("q", "quit", "quit"),
    ]

    def __init__(self, source, title: str = "") -> None:
        super().__init__()
        # No animations: over SSH or on a Raspberry Pi every animation frame costs bytes and CPU,
        # and a tab should be there the moment its key is pressed.
        self.animation_level = "none"
        self.source = source
        self.sub_title = title
        self.stop = threading.Event()
        self._messages_shown = 0
        self._items_shown: list | None = None
        self._params_shown: tuple | None = None
        self._widgets: dict = {}
        self.param_filter = ""

    # ---- layout -----------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(initial="flight"):
            with TabPane("Flight", id="flight"), Horizontal():
                with Vertical(id="left"):
                    yield Static(id="status")
                    yield Static(id="telemetry")
                    for name in INTERNAL_SERIES:
                        with Horizontal(classes="series"):
                            yield Label(SERIES_LABELS[name])
                            yield Sparkline([], id=f"spark-{name}")
                            yield Label("—", id=f"value-{name}", classes="value")
                yield Track(id="track")
            with TabPane("Mission", id="mission"):
                yield Static(id="mission-status")
                yield ProgressBar(total=1.0, show_eta=False, id="transfer")
                yield DataTable(id="items", cursor_type="row", zebra_stripes=True)
            with TabPane("Params", id="params"):
                yield Static(id="params-status")
                yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)
            with TabPane("Messages", id="messages"):
                yield RichLog(id="log", wrap=True, markup=False, max_lines=1000)
        if not self.source.live:
            yield Static(id="replay")
        yield Footer()

    def _w(self, selector):
        """A widget of the main screen, looked up once (a CSS query per redraw adds up)."""
        widget = self._widgets.get(selector)
        if widget is None:
            widget = self._widgets[selector] = self._main.query_one(selector)
        return widget

    def on_mount(self) -> None:
        self._main = self.screen  # the tabs' screen (a prompt is a screen of its own, on top)
        self._w("#items").add_columns("#", "command", "lat", "lon", "alt m", "")
        self._w("#param-table").add_columns("name", "value", "range")
        if self.source.live:
            self.source.open()
        self.run_worker(
            lambda: self.source.run(self.stop), thread=True, exclusive=True, name="link", exit_on_error=False
        )
        self.refresh_views()
        self.set_interval(REFRESH_S, self.refresh_views)
        # Everything built so far lives as long as the app: keep it out of the garbage
        # collector's full passes, which would otherwise stall a keypress by ~0.1 s.
        gc.freeze()

    def on_unmount(self) -> None:
        self.stop.set()

    # ---- views ------------------------------------------------------------------------------

    def refresh_views(self) -> None:
        """Redraw the visible tab from the session (hidden tabs catch up when shown)."""
        tab = self._w(TabbedContent).active
        with self.source.lock:
            session, now = self.source.session, self.source.now()
            if tab == "flight":
                self._status(session, now)
                self._telemetry(session)
                self._w(Track).draw(session)
            elif tab == "mission":
                self._mission(session)
            elif tab == "params":
                self._params(session)
            self._log(session)  # a RichLog only appends: keep it current, it costs nothing idle
            if not self.source.live:
                self._replay_bar()

    @on(TabbedContent.TabActivated)
    def _tab_shown(self) -> None:
        self.refresh_views()
        table = {"mission": "#items", "params": "#param-table"}.get(self._w(TabbedContent).active)
        if table is not None:  # so the arrows move its cursor and e/c act on the row shown
            self._w(table).focus()

    def _status(self, session: GcsSession, now: float) -> None:
        m = session.model
        age = m.heartbeat_age_s(now)
        if math.isinf(age):
            link = Text("no vehicle yet", style="yellow")
        else:
            style = "green" if m.connected(now) else "bold red"
            link = Text(f"link {age:4.1f} s", style=style)
        link.append(f"  loss {m.link.loss_percent:.1f} %")
        mode = Text(f"{m.mode}", style="bold")
        mode.append(f"  {'ARMED' if m.armed else 'disarmed'}  {m.system_status}")
        fix = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK"}.get(
            m.gps_fix, "?"
        )
        gps = Text(f"GPS {fix} · {m.satellites} sats", style="green" if m.gps_fix >= 3 else "yellow")
        self._w("#status").update(Text("\n").join([link, mode, gps]))

    def _telemetry(self, session: GcsSession) -> None:
        m = session.model
        wind = m.wind_ne_m_s
        wind_text = "—"
        if wind is not None:
            speed = math.hypot(*wind)
            from_deg = (math.degrees(math.atan2(wind[1], wind[0])) + 180.0) % 360.0
            wind_text = f"{speed:.1f} m/s from {from_deg:03.0f}°"
        left, right = m.brakes
        lines = [
            f"pos  {_num(m.lat_deg, '.6f')} {_num(m.lon_deg, '.6f')}",
            f"alt  {_num(m.alt_rel_m, '.1f', ' m')} rel · {_num(m.alt_amsl_m, '.1f', ' m')} AMSL",
            f"hdg  {_num(m.heading_deg, '05.1f', '°')}  gs {_num(m.ground_speed_m_s, '.1f', ' m/s')}",
            f"climb {_num(m.climb_m_s, '+.2f', ' m/s')}",
            f"wind {wind_text}",
            f"brk  L {_num(left, '.2f')} R {_num(right, '.2f')}  thr {_num(m.throttle * 100, '.0f', ' %')}",
        ]
        self._w("#telemetry").update("\n".join(lines))
        for name in INTERNAL_SERIES:
            self._w(f"#spark-{name}").data = list(m.history[name])
            value = m.internals.get(name, math.nan)
            self._w(f"#value-{name}").update(_num(value, ".3g"))

    def _mission(self, session: GcsSession) -> None:
        m = session.model
        source = f" ({session.items_source})" if session.items_source else ""
        current = f"current item {m.mission_current}" if m.mission_current >= 0 else "no current item"
        line = f"{len(session.items)} items{source} · vehicle: {current}"
        if session.status:
            line += f" · {session.status}"
        self._w("#mission-status").update(line)
        progress = session.transfer_progress
        bar = self._w("#transfer")
        bar.display = progress is not None
        if progress is not None:
            bar.update(progress=progress)
        rows = items_summary(session.items)
        marked = [(("▶ " if int(r[0]) == m.mission_current else "  ") + r[0], *r[1:]) for r in rows]
        if marked != self._items_shown:
            _refill(self._w("#items"), marked)
            self._items_shown = marked

    def _params(self, session: GcsSession) -> None:
        m = session.model
        names = sorted(n for n in m.params if self.param_filter.upper() in n.upper())
        rows = []
        for name in names:
            limits = session.param_range(name)
            rng = "" if limits is None else f"{limits[0]:g}..{limits[1]:g}"
            rows.append((name, f"{m.params[name].value:g}", rng))
        shown = tuple(rows)
        got = (
            f"{len(m.params)} of {m.param_count} parameters"
            if m.param_count
            else "no parameters (r to fetch)"
        )
        filt = f" · filter '{self.param_filter}'" if self.param_filter else ""
        self._w("#params-status").update(got + filt)
        if shown != self._params_shown:
            _refill(self._w("#param-table"), rows)
            self._params_shown = shown

    def _log(self, session: GcsSession) -> None:
        messages: list[Message] = list(session.model.messages)
        total = session.model.messages_total
        new = (
            messages[max(0, len(messages) - (total - self._messages_shown)) :]
            if total > self._messages_shown
            else []
        )
        log = self._w("#log")
        for msg in new:
            line = Text(f"{self.source.label(msg.t_s)} ", style="dim")
            line.append(f"{msg.severity_name:<9}", SEVERITY_STYLES.get(msg.severity, ""))
            line.append(
                f"{'GCS ' if msg.source == 'gcs' else ''}{msg.text}", SEVERITY_STYLES.get(msg.severity, "")
            )
            log.write(line)
        self._messages_shown = total

    def _replay_bar(self) -> None:
        r = self.source.replay
        state = "⏸" if r.paused else "▶"
        text = (
            f"replay {state} {r.t_s:7.1f} / {r.end_s:.1f} s ({r.percent:3.0f} %) ×{r.speed:g}"
            "   space play/pause · +/- speed · [ ] 10 s · g go to"
        )
        self._w("#replay").update(text)

    # ---- actions ----------------------------------------------------------------------------

    def _do(self, action) -> None:
        self.source.submit(action)
        self.refresh_views()

    def _vehicle(self, action) -> None:
        """An action that talks to the vehicle: refused, with one line, on a replay."""
        if not self.source.live:
            self._do(lambda s, now: s.model.event(now, "replay: read-only, nothing is sent", WARNING))
            self.action_tab("messages")
            return
        self._do(action)

    def action_tab(self, name: str) -> None:
        self._w(TabbedContent).active = name

    def action_open(self) -> None:
        def opened(path: str | None) -> None:
            if path:
                self._do(lambda s, now: s.open_mission(path.strip(), now))
                self.action_tab("mission")

        self.push_screen(Prompt("Open a mission (.plan or WPL 110 .waypoints):"), opened)

    def action_upload(self) -> None:
        self._vehicle(lambda s, now: s.start_upload(now))
        self.action_tab("mission")

    def action_download(self) -> None:
        self._vehicle(lambda s, now: s.start_download(now))
        self.action_tab("mission")

    def action_clear(self) -> None:
        def confirmed(text: str | None) -> None:
            if text is not None and text.strip().lower() == "yes":
                self._vehicle(lambda s, now: s.clear_mission(now))

        self.push_screen(Prompt("Clear the vehicle's mission? Type yes to clear:"), confirmed)

    def action_start(self) -> None:
        self._vehicle(lambda s, now: s.start_mission(now))

    def action_pause(self) -> None:
        self._vehicle(lambda s, now: s.pause(now))

    def action_set_current(self) -> None:
        seq = self._w("#items").cursor_row
        self._vehicle(lambda s, now: s.set_current(seq, now))

    def action_refresh_params(self) -> None:
        self._vehicle(lambda s, now: s.fetch_params(now))
        self.action_tab("params")

    def action_filter(self) -> None:
        def filtered(text: str | None) -> None:
            if text is not None:
                self.param_filter = text.strip()
                self.refresh_views()

        self.action_tab("params")
        self.push_screen(Prompt("Filter parameters by name:", self.param_filter), filtered)

    def action_edit(self) -> None:
        tab = self._w(TabbedContent).active
        if tab == "params":
            self._edit_param()
        elif tab == "mission":
            self._edit_item()

    def _edit_param(self) -> None:
        table = self._w("#param-table")
        if not self._params_shown:
            return
        name, value, rng = self._params_shown[min(table.cursor_row, len(self._params_shown) - 1)]

        def entered(text: str | None) -> None:
            if text is None:
                return
            try:
                number = float(text)
            except ValueError:
                self._do(lambda s, now: s.model.event(now, f"{name}: {text!r} is not a number", WARNING))
                return

            def send(s: GcsSession, now: float) -> list:
                msgs, error = s.set_param(name, number, now)
                if error:
                    s.model.event(now, error, WARNING)
                return msgs

            self._vehicle(send)

        hint = f" ({rng})" if rng else ""
        self.push_screen(Prompt(f"{name}{hint}:", value), entered)

    def _edit_item(self) -> None:
        session = self.source.session
        seq = self._w("#items").cursor_row
        if not 0 <= seq < len(session.items):
            return
        item = session.items[seq]

        def entered(text: str | None) -> None:
            parts = (text or "").replace(",", " ").split()
            if not parts:
                return
            try:
                alt = float(parts[0])
                radius = float(parts[1]) if len(parts) > 1 else None
            except ValueError:
                self._do(
                    lambda s, now: s.model.event(now, f"item {seq}: {text!r}: expected ALT [RADIUS]", WARNING)
                )
                return

            def edit(s: GcsSession, now: float) -> list:
                ok = s.set_item_altitude(seq, alt)
                if ok and radius is not None:
                    s.set_item_radius(seq, radius)
                return []

            self._do(edit)

        loiter = item.command in (17, 18, 19)
        question = f"Item {seq}: altitude m{' and radius m' if loiter else ''}:"
        value = f"{item.z:g}" + (f" {abs(item.param3):g}" if loiter else "")
        self.push_screen(Prompt(question, value), entered)

    # ---- replay -----------------------------------------------------------------------------

    def action_play_pause(self) -> None:
        if not self.source.live:
            with self.source.lock:
                self.source.replay.toggle()
            self.refresh_views()

    def action_speed(self, factor: float) -> None:
        if not self.source.live:
            r = self.source.replay
            with self.source.lock:
                r.speed = min(100.0, max(0.1, r.speed * factor))
            self.refresh_views()

    def action_seek(self, delta_s: float) -> None:
        if not self.source.live:
            self.source.seek(self.source.replay.t_s + delta_s)
            self._reset_views()

    def action_goto(self) -> None:
        if self.source.live:
            return

        def entered(text: str | None) -> None:
            if not text:
                return
            r = self.source.replay
            try:
                start = parse_start(text.removesuffix("s"))
            except ValueError as exc:
                message = str(exc).replace("--start", "go to")
                self._do(lambda s, now: s.model.event(now, message, WARNING))
                return
            target = r.start_s + r.duration_s * start.value / 100.0 if start.percent else start.value
            self.source.seek(target)
            self._reset_views()

        self.push_screen(Prompt("Go to (log time in seconds, or a percentage like 50%):"), entered)

    def _reset_views(self) -> None:
        """After a seek the session is new: redraw everything from it."""
        self._messages_shown = 0
        self._items_shown = self._params_shown = None
        self._w("#log").clear()
        self.refresh_views()
