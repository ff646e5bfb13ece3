"""``ppf gcs``: the terminal ground station (Textual), and the screens ``ppf replay --gcs`` shows.

Owns the widgets and the keys. The widgets are thin views: five times a second each reads the
session (:mod:`gcs.session`, :mod:`gcs.model`) under the source's lock and redraws what
changed; every action goes to the source (:mod:`gcs.sources`), whose loop runs in a Textual
thread worker and does the talking.

Tabs: Flight (link, mode, GPS, telemetry, controller internals as sparklines, the track with
the mission drawn as its lines and arcs), Mission (items, transfer progress, status), Params
(filter, edit), Messages (STATUSTEXT and the GCS's own events by severity). The footer shows
the keys that work where you are: everywhere 1–4, start, pause, rtl, open and quit; a tab's
own keys on that tab (all of them fit in 80 columns); the replay's keys on a replay. The mouse
works too. The layout fits 80 × 24 and grows with the terminal. On a replay the screens are read-only:
nothing is sent, and the keys that would talk to a vehicle say so.
"""

from __future__ import annotations

import gc
import math
import os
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

from ppf.missions.geometry import segment_points

from .canvas import BrailleCanvas
from .model import INTERNAL_SERIES, Message
from .replay import parse_start
from .session import GcsSession, items_summary

REFRESH_S = 0.2
SPEEDS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)  # replay speeds, + and - step along
WARNING, ERROR = 4, 3  # MAV_SEVERITY_WARNING, MAV_SEVERITY_ERROR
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
LAYER_PATH, LAYER_TRAIL, LAYER_TARGET, LAYER_HOME, LAYER_VEHICLE = 1, 2, 3, 4, 5  # a cell shows its highest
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


def _to_go(target: tuple[int, float, float] | None) -> str:
    """The way to the item being flown, for the telemetry box: ``  → item 2 340 m 42 s``."""
    if target is None:
        return ""
    seq, distance, eta = target
    return f"  → item {seq} {distance:.0f} m" + (f" {eta:.0f} s" if math.isfinite(eta) else "")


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
    .series .value { width: 11; text-align: right; padding: 0 1 0 1; }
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
        Binding("s", "start", "start"),
        Binding("p", "pause", "pause"),
        Binding("h", "return_to_launch", "rtl"),
        Binding("o", "open", "open"),
        Binding("u", "upload", "up"),  # short labels: a tab's every key fits in 80 columns
        Binding("d", "download", "down"),
        Binding("c", "set_current", "current"),
        Binding("x", "clear", "clear"),
        Binding("w", "save", "save"),
        Binding("l", "load_params", "load"),
        Binding("r", "refresh_params", "fetch"),
        Binding("slash", "filter", "filter"),
        Binding("e", "edit", "edit"),
        Binding("space", "play_pause", "play/pause"),
        Binding("plus,equals_sign", "speed(2.0)", "faster"),
        Binding("minus", "speed(0.5)", "slower"),
        Binding("right_square_bracket", "seek(10)", "+10 s", show=False),
        Binding("left_square_bracket", "seek(-10)", "-10 s", show=False),
        Binding("g", "goto", "go to"),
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
        self._display_fault = ""  # the last drawing fault said, so a repeating one is said once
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
                yield RichLog(id="log", wrap=True, markup=False, max_lines=1000, min_width=20)
        if not self.source.live:
            yield Static(id="replay")
        yield Footer(compact=True, show_command_palette=False)  # every key of a tab fits in 80 columns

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
        """Redraw the visible tab from the session (hidden tabs catch up when shown). A fault in
        drawing is said once in Messages and the rest goes on: the link must outlive a view."""
        try:
            self._refresh_views()
        except Exception as exc:
            text = f"display: {type(exc).__name__}: {exc}"
            if text != self._display_fault:
                self._display_fault = text
                with self.source.lock:
                    self.source.session.model.event(self.source.now(), text, ERROR)

    def _refresh_views(self) -> None:
        tab = self._w(TabbedContent).active
        with self.source.lock:
            session, now = self.source.session, self.source.now()
            if tab == "flight":
                self._status(session, now)
                self._telemetry(session, now)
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
        self.refresh_bindings()  # the footer shows this tab's keys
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
        alive = m.connected(now)
        mode = Text(f"{m.mode}", style="bold" if alive else "dim")
        mode.append(f"  {'ARMED' if m.armed else 'disarmed'}  {m.system_status}", "" if alive else "dim")
        if m.system_status == "critical":
            mode.stylize("bold red")
        fix = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK"}.get(
            m.gps_fix, "?"
        )
        gps = Text(f"GPS {fix} · {m.satellites} sats", style="green" if m.gps_fix >= 3 else "yellow")
        self._w("#status").update(Text("\n").join([link, mode, gps]))

    def _telemetry(self, session: GcsSession, now: float) -> None:
        m = session.model
        wind = m.wind_ne_m_s
        wind_text = "—"
        if wind is not None:
            speed = math.hypot(*wind)
            from_deg = (math.degrees(math.atan2(wind[1], wind[0])) + 180.0) % 360.0
            wind_text = f"{speed:.1f} m/s from {from_deg:03.0f}°"
        left, right = m.brakes
        age = m.position_age_s(now)
        stale = f"  (stale {age:.0f} s)" if math.isfinite(age) and age > 3.0 else ""
        lines = [
            f"pos  {_num(m.lat_deg, '.6f')} {_num(m.lon_deg, '.6f')}{stale}",
            f"alt  {_num(m.alt_rel_m, '.1f', ' m')} rel · {_num(m.alt_amsl_m, '.1f', ' m')} AMSL",
            f"hdg  {_num(m.heading_deg, '05.1f', '°')}  gs {_num(m.ground_speed_m_s, '.1f', ' m/s')}",
            f"climb {_num(m.climb_m_s, '+.2f', ' m/s')}{_to_go(session.to_current_item())}",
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
        count = f"{m.mission_count} items, " if m.mission_count else ""
        line = f"{len(session.items)} items{source} · vehicle: {count}{current}"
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
        if m.param_count:
            got = f"{len(m.params)} of {m.param_count} parameters"
        else:
            got = "no parameters (r to fetch)" if self.source.live else "no parameters in this log"
        filt = f" · filter '{self.param_filter}'" if self.param_filter else ""
        last = f" · {session.status}" if session.status else ""
        self._w("#params-status").update(got + filt + last)
        if shown != self._params_shown:
            table = self._w("#param-table")
            selected = self._params_shown[table.cursor_row][0] if self._params_shown and rows else None
            _refill(table, rows)
            names_shown = [r[0] for r in rows]
            if selected in names_shown:  # the cursor stays on the parameter, not the row number
                table.move_cursor(row=names_shown.index(selected))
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
            line = Text()
            line.append(f"{self.source.label(msg.t_s)} ", "dim")
            line.append(f"{msg.severity_name:<9}", SEVERITY_STYLES.get(msg.severity, ""))
            line.append(
                f"{'GCS ' if msg.source == 'gcs' else ''}{msg.text}", SEVERITY_STYLES.get(msg.severity, "")
            )
            log.write(line)
        self._messages_shown = total

    def _replay_bar(self) -> None:
        r = self.source.replay
        state = "■ end" if r.done else ("⏸" if r.paused else "▶")
        text = (
            f"replay {state} {r.t_s:.1f}/{r.end_s:.1f} s {r.percent:3.0f}% ×{r.speed:g}"
            " · space ▶/⏸ · +/- speed · [ ] ±10 s · g go to"
        )
        self._w("#replay").update(text)

    # ---- actions ----------------------------------------------------------------------------

    TAB_ACTIONS: ClassVar = {  # keys that act on what a tab shows work there (and show there)
        "mission": {"upload", "download", "set_current", "clear", "save", "edit"},
        "params": {"filter", "edit", "refresh_params", "save", "load_params"},
    }
    VEHICLE_ACTIONS: ClassVar = {
        "start",
        "pause",
        "return_to_launch",
        "upload",
        "download",
        "set_current",
        "clear",
        "refresh_params",
        "load_params",
    }
    REPLAY_ACTIONS: ClassVar = {"play_pause", "speed", "seek", "goto"}

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        """Which keys work, and so show in the footer, here: a tab's own keys on that tab, the
        replay's on a replay, none that talk to a vehicle on a replay."""
        if action in self.REPLAY_ACTIONS:
            return not self.source.live
        if action in self.VEHICLE_ACTIONS and not self.source.live:
            return False
        owners = [tab for tab, actions in self.TAB_ACTIONS.items() if action in actions]
        return not owners or not self._widgets or self._w(TabbedContent).active in owners

    def _do(self, action) -> None:
        self.source.submit(action)
        self.refresh_views()

    def _vehicle(self, action) -> bool:
        """An action that talks to the vehicle; refused with one line (shown where you are) on
        a replay or with no vehicle to talk to. Returns whether it went ahead."""
        reason = self._cannot_send()
        if reason is not None:
            self._note(reason)
            return False
        self._do(action)
        return True

    def _cannot_send(self) -> str | None:
        if not self.source.live:
            return "replay: read-only, nothing is sent"
        with self.source.lock:
            model, now = self.source.session.model, self.source.now()
            if not model.connected(now):
                age = model.heartbeat_age_s(now)
                return (
                    "no vehicle: nothing heard yet"
                    if math.isinf(age)
                    else f"no vehicle: no heartbeat for {age:.0f} s"
                )
        return None

    def _note(self, text: str, severity: int = WARNING) -> None:
        """One line for the operator: in the messages, and on the current tab's status line."""

        def note(s: GcsSession, now: float) -> None:
            s.model.event(now, text, severity)
            s.status = text

        self._do(note)

    def action_tab(self, name: str) -> None:
        self._w(TabbedContent).active = name

    def action_open(self) -> None:
        def opened(path: str | None) -> None:
            if path and path.strip():
                self._do(lambda s, now: s.open_mission(os.path.expanduser(path.strip()), now))
                self.action_tab("mission")

        self.push_screen(Prompt("Open a mission (.plan or WPL 110 .waypoints):"), opened)

    def action_upload(self) -> None:
        if self._vehicle(lambda s, now: s.start_upload(now)):
            self.action_tab("mission")

    def action_download(self) -> None:
        if self._vehicle(lambda s, now: s.start_download(now)):
            self.action_tab("mission")

    def action_save(self) -> None:
        params = self._w(TabbedContent).active == "params"

        def entered(path: str | None) -> None:
            if path and path.strip():
                path = os.path.expanduser(path.strip())
                save = GcsSession.save_params if params else GcsSession.save_mission
                self._do(lambda s, now: save(s, path, now))

        question = (
            "Save the vehicle's parameters as (QGC .params):"
            if params
            else "Save the mission on screen as (.plan, or .waypoints for WPL 110):"
        )
        self.push_screen(Prompt(question), entered)

    def action_load_params(self) -> None:
        def entered(path: str | None) -> None:
            if path and path.strip():
                path = os.path.expanduser(path.strip())
                self._vehicle(lambda s, now: s.load_params(path, now))

        self.push_screen(Prompt("Load parameters from (QGC .params, or ArduPilot/MAVProxy .parm):"), entered)

    def action_clear(self) -> None:
        reason = self._cannot_send()
        if reason is not None:
            self._note(reason)
            return

        def confirmed(text: str | None) -> None:
            if text is not None and text.strip().lower() == "yes":
                self._vehicle(lambda s, now: s.clear_mission(now))
            else:
                self._note("clear: cancelled", 6)

        question = (
            "Clear the vehicle's mission? In auto it then holds (loiters where it is). Type yes to clear:"
        )
        self.push_screen(Prompt(question), confirmed)

    def action_start(self) -> None:
        self._vehicle(lambda s, now: s.start_mission(now))

    def action_pause(self) -> None:
        self._vehicle(lambda s, now: s.pause(now))

    def action_return_to_launch(self) -> None:
        self._vehicle(lambda s, now: s.return_to_launch(now))

    def action_set_current(self) -> None:
        seq = self._w("#items").cursor_row
        self._vehicle(lambda s, now: s.set_current(seq, now))

    def action_refresh_params(self) -> None:
        if self._vehicle(lambda s, now: s.fetch_params(now)):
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
                self._note(f"{name}: {text!r} is not a number")
                return

            def send(s: GcsSession, now: float) -> list:
                msgs, error = s.set_param(name, number, now)
                if error:
                    s.model.event(now, error, WARNING)
                    s.status = error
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
            expected = 2 if item.command in (17, 18, 19) else 1
            try:
                if len(parts) > expected:
                    raise ValueError
                alt = float(parts[0])
                radius = float(parts[1]) if len(parts) > 1 else None
            except ValueError:
                self._note(f"item {seq}: {text!r}: expected ALT{' [RADIUS]' if expected == 2 else ''}")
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
        """One step along 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100 (so 1× is always a step away)."""
        if not self.source.live:
            r = self.source.replay
            with self.source.lock:
                k = min(range(len(SPEEDS)), key=lambda i: abs(math.log(SPEEDS[i] / r.speed)))
                r.speed = SPEEDS[min(len(SPEEDS) - 1, max(0, k + (1 if factor > 1 else -1)))]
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
