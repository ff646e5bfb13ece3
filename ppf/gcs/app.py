"""``ppf gcs``: the terminal ground station (Textual), and the screens ``ppf replay --gcs`` shows.

Owns the composition and the keys, nothing else: the tabs are widgets of their own
(:mod:`ppf.gcs.widgets`), the layout is ``app.tcss``, what the operator types is parsed in
:mod:`ppf.gcs.inputs`, and every action goes to the source (:mod:`ppf.gcs.sources`), whose loop
runs in a Textual thread worker and does the talking. Five times a second the visible tab
redraws from the session (:mod:`ppf.gcs.session`) under the source's lock.

Tabs: Flight, Mission, Params, Messages. The key bar (:mod:`ppf.gcs.widgets.keys`) shows every
key that works where you are, in words: everywhere the tabs 1–4, start, hold, rtl, open and
quit; a tab's own keys on that tab; the replay's keys on a replay; two rows at 80 columns. The
mouse works too. On a replay the screens are read-only: nothing is sent, and the keys that would
talk to a vehicle say so.
"""

from __future__ import annotations

import gc
import math
import os
import threading
from collections.abc import Callable
from typing import ClassVar

from textual import on
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Header, TabbedContent

from ppf.missions.model import NAV_TAKEOFF, command_label
from ppf.protocol.severity import ERROR, INFO, WARNING

from .inputs import (
    INSERT_KINDS,
    KIND_HELP,
    extra_of,
    kind_text,
    parse_goto,
    parse_item_edit,
    parse_item_insert,
    parse_item_kind,
)
from .session import ITEM_NAMES, PLACED, GcsSession
from .widgets import FlightTab, KeyBar, MessageLog, MessagesTab, MissionTab, ParamsTab, Prompt, ReplayBar

REFRESH_S = 0.2
SPEEDS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)  # replay speeds, + and - step along


class GcsApp(App):
    """The ground station on a source (a live link or a replay)."""

    TITLE = "ppf gcs"
    CSS_PATH = "app.tcss"
    BINDINGS: ClassVar = [  # the key bar shows them in this order: the app's keys, then the tab's
        # The tabs are numbered in their own titles ("1 Flight"); the bar says "1–4 tabs" once.
        Binding("1", "tab('flight')", "tabs", key_display="1–4"),
        Binding("2", "tab('mission')", "mission", show=False),
        Binding("3", "tab('params')", "params", show=False),
        Binding("4", "tab('messages')", "messages", show=False),
        Binding("s", "start", "start"),
        Binding("p", "pause", "hold"),
        Binding("h", "return_to_launch", "rtl"),
        Binding("o", "open", "open"),
        Binding("q", "quit", "quit"),
        Binding("a", "acknowledge", "acknowledge"),
        Binding("k", "clear_trail", "clear trail"),
        Binding("u", "upload", "upload"),
        Binding("d", "download", "download"),
        Binding("c", "set_current", "set current"),
        Binding("x", "clear", "clear"),
        Binding("w", "save", "save"),
        Binding("l", "load_params", "load"),
        Binding("r", "refresh_params", "fetch"),
        Binding("slash", "filter", "filter"),
        Binding("e", "edit", "edit"),
        Binding("i", "insert_item", "insert"),
        Binding("delete,backspace", "delete_item", "delete"),
        Binding("shift+up", "move_item(-1)", "move up", key_display="⇧↑"),
        Binding("shift+down", "move_item(1)", "move down", key_display="⇧↓"),
        Binding("t", "item_type", "type"),
        Binding("space", "play_pause", "play/pause"),
        Binding("plus,equals_sign", "speed(2.0)", "faster"),
        Binding("minus", "speed(0.5)", "slower"),
        Binding("right_square_bracket", "seek(10)", "+10 s"),
        Binding("left_square_bracket", "seek(-10)", "-10 s"),
        Binding("g", "goto", "go to"),
    ]

    def __init__(self, source, title: str = "") -> None:
        super().__init__()
        # No animations: over SSH or on a Raspberry Pi every animation frame costs bytes and CPU,
        # and a tab should be there the moment its key is pressed.
        self.animation_level = "none"
        self.source = source
        self.sub_title = title
        self.stop = threading.Event()
        self._display_fault = ""  # the last drawing fault said, so a repeating one is said once
        self.flight, self.mission, self.params = FlightTab(), MissionTab(), ParamsTab()
        self.messages = MessagesTab()
        self.replay_bar = ReplayBar(id="replay") if not source.live else None

    # ---- layout -----------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(initial="flight"):
            yield self.flight
            yield self.mission
            yield self.params
            yield self.messages
        if self.replay_bar is not None:
            yield self.replay_bar
        yield KeyBar()  # every key of the tab, in words, on two rows at 80 columns

    @property
    def tabs(self) -> TabbedContent:
        return self.flight.parent.parent  # TabPane → ContentSwitcher → TabbedContent

    def on_mount(self) -> None:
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
        tab = self.tabs.active
        with self.source.lock:
            session, now = self.source.session, self.source.now()
            if tab == "flight":
                self.flight.show(session, now)
            elif tab == "mission":
                self.mission.show(session)
            elif tab == "params":
                self.params.show(session, self.source.live)
            self.messages.show(session, self.source.label)
            if self.replay_bar is not None:
                self.replay_bar.show(self.source.replay)

    @on(TabbedContent.TabActivated)
    def _tab_shown(self) -> None:
        self.refresh_bindings()  # the footer shows this tab's keys
        self.refresh_views()
        tab = {"mission": self.mission, "params": self.params}.get(self.tabs.active)
        if tab is not None:  # so the arrows move its cursor and e/c act on the row shown
            tab.query_one(DataTable).focus()
        elif self.tabs.active == "messages":  # so the arrows, Page Up/Down and End scroll it
            self.messages.query_one(MessageLog).focus()

    # ---- actions ----------------------------------------------------------------------------

    TAB_ACTIONS: ClassVar = {  # keys that act on what a tab shows work there (and show there)
        "flight": {"acknowledge", "clear_trail"},
        "mission": {
            "upload",
            "download",
            "set_current",
            "clear",
            "save",
            "edit",
            "insert_item",
            "delete_item",
            "move_item",
            "item_type",
        },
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
        return not owners or self.flight.parent is None or self.tabs.active in owners  # before compose: all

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
        self.tabs.active = name

    def action_acknowledge(self) -> None:
        """The operator has seen the alerts: the Flight tab's alert line clears till the next."""
        self._do(lambda s, now: s.acknowledge())

    def action_open(self) -> None:
        """Open a mission file; over edits not uploaded only after the operator types yes."""

        def opened(path: str | None) -> None:
            if path and path.strip():
                self._do(lambda s, now: s.open_mission(os.path.expanduser(path.strip()), now))
                self.action_tab("mission")

        def ask_for_file() -> None:
            self.push_screen(Prompt("Open a mission (.plan or WPL 110 .waypoints):"), opened)

        question = "Open a file in place of your {count} edited items (not uploaded)? Type yes:"
        self._over_edits(question, ask_for_file, "open: cancelled, your edits are kept")

    def action_upload(self) -> None:
        if self._vehicle(lambda s, now: s.start_upload(now)):
            self.action_tab("mission")

    def action_download(self) -> None:
        """Download; over edits not uploaded only after the operator types yes (they would be lost)."""
        reason = self._cannot_send()
        if reason is not None:
            self._note(reason)
            return

        def download() -> None:
            if self._vehicle(lambda s, now: s.start_download(now)):
                self.action_tab("mission")

        question = "Replace your {count} edited items with the vehicle's mission? Type yes:"
        self._over_edits(question, download, "download: cancelled, your edits are kept")

    def _over_edits(self, question: str, then: Callable[[], None], cancelled: str) -> None:
        """``then`` at once; with edits not uploaded (which it would replace), only after the
        operator types yes to ``question`` (its ``{count}``: the items on screen)."""
        with self.source.lock:
            edited, count = self.source.session.edited, len(self.source.session.items)
        if not edited:
            then()
            return
        self._confirm(question.format(count=count), then, cancelled)

    def _confirm(self, question: str, then: Callable[[], None], cancelled: str, refused: str = "") -> None:
        """Ask; ``then`` only if the operator types yes. Escape or nothing: the one line
        ``cancelled``; anything else ("y", "ok"): ``refused`` (or ``cancelled``) saying that it
        is not yes, a WARNING, so a short answer is never taken for yes nor dropped unsaid."""

        def answered(text: str | None) -> None:
            if text is not None and text.strip().lower() == "yes":
                then()
            elif text and text.strip():
                self._note(f"{refused or cancelled} ('{text.strip()}' is not yes: type yes in full)")
            else:
                self._note(cancelled, INFO)

        self.push_screen(Prompt(question), answered)

    def action_save(self) -> None:
        params = self.tabs.active == "params"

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

        question = "Clear the vehicle's mission? In auto it then holds where it is.\nType yes to clear:"
        self._confirm(
            question,
            lambda: self._vehicle(lambda s, now: s.clear_mission(now)),
            "clear: cancelled",
            "clear: not cleared",
        )

    async def action_quit(self) -> None:
        """Quit; with the vehicle armed, only after the operator types yes: it flies on without a
        ground station, and its GCS-loss failsafe acts. A vehicle lost while armed asks too (it
        is most likely still flying, and the link may come back); a replay never asks."""
        if not self.source.live:
            self.exit()
            return
        with self.source.lock:
            model, now = self.source.session.model, self.source.now()
            armed, connected, age_s = model.armed, model.connected(now), model.heartbeat_age_s(now)
        if not armed:
            self.exit()
            return

        if connected:
            question = "The vehicle is ARMED and flies on without this ground station.\nType yes to quit:"
        else:
            question = (
                f"The vehicle was ARMED when last heard, {age_s:.0f} s ago: it may still fly, and the"
                " link come back.\nType yes to quit:"
            )
        self._confirm(question, self.exit, "quit: cancelled, the vehicle is armed", "quit: not quit")

    def action_clear_trail(self) -> None:
        """Forget the trail drawn so far but where the vehicle is now (the map only: the vehicle
        and the log are untouched)."""
        with self.source.lock:
            trail = self.source.session.model.trail
            last = list(trail)[-1:]
            trail.clear()
            trail.extend(last)
        self.refresh_views()

    def action_start(self) -> None:
        self._vehicle(lambda s, now: s.start_mission(now))

    def action_pause(self) -> None:
        self._vehicle(lambda s, now: s.pause(now))

    def action_return_to_launch(self) -> None:
        self._vehicle(lambda s, now: s.return_to_launch(now))

    def action_set_current(self) -> None:
        seq = self.mission.selected
        self._vehicle(lambda s, now: s.set_current(seq, now))

    def action_refresh_params(self) -> None:
        if self._vehicle(lambda s, now: s.fetch_params(now)):
            self.action_tab("params")

    def action_filter(self) -> None:
        self.action_tab("params")
        self.params.focus_filter()  # typing filters at once; Enter or Escape goes back to the table

    def action_edit(self) -> None:
        tab = self.tabs.active
        if tab == "params":
            self._edit_param()
        elif tab == "mission":
            self._edit_item()

    def _edit_param(self) -> None:
        row = self.params.selected
        if row is None:
            return
        name = row.name

        def entered(text: str | None) -> None:
            if text is None:
                return
            try:
                number = row.parse(text)
            except ValueError as exc:
                self._note(str(exc))
                return

            def send(s: GcsSession, now: float) -> list:
                msgs, error = s.set_param(name, number, now)
                if error:
                    s.model.event(now, error, WARNING)
                    s.status = error
                return msgs

            self._vehicle(send)

        self.push_screen(Prompt(row.question(), f"{row.value:g}"), entered)

    # ---- mission editing: on screen at once, nothing sent until u ---------------------------

    def _edit_mission(self, edit: Callable[[GcsSession], bool], select: int | None = None) -> None:
        """An edit of the mission on screen; a refusal's line goes to the messages too. The
        cursor then goes to row ``select`` (the item inserted or moved)."""
        with self.source.lock:
            session = self.source.session
            ok = edit(session)
            if not ok:
                session.model.event(self.source.now(), session.status, WARNING)
        if ok and select is not None:
            self.mission.select(select)
        self.refresh_views()

    def _ask_edit(
        self,
        question: str,
        value: str,
        parse: Callable[[str], object],
        edit: Callable[[GcsSession, object], bool],
        select: int | None = None,
    ) -> None:
        """A prompt whose answer, parsed, is an edit; a slip of the finger is one line, a blank
        answer (or Escape) nothing."""

        def entered(text: str | None) -> None:
            try:
                parsed = parse(text or "")
            except ValueError as exc:
                self._note(str(exc))
                return
            if parsed is not None:
                self._edit_mission(lambda s: edit(s, parsed), select)

        self.push_screen(Prompt(question, value), entered)

    def _selected_item(self, what: str):
        """(seq, item) under the cursor, or None (said) with no mission on screen."""
        seq = self.mission.selected
        with self.source.lock:
            items = self.source.session.items
            item = items[seq] if 0 <= seq < len(items) else None
        if item is None:
            self._note(f"{what}: no mission item here (o opens a mission, d downloads one)", INFO)
            return None
        return seq, item

    def _edit_item(self) -> None:
        selected = self._selected_item("edit")
        if selected is None:
            return
        seq, item = selected
        if item.command not in (*PLACED, NAV_TAKEOFF):
            self._note(f"edit: item {seq} ({command_label(item.command)}) has nothing to edit", INFO)
            return
        extra = extra_of(item.command)
        name = ITEM_NAMES.get(item.command, "item")
        value = f"{item.z:g}"
        if item.command in PLACED:
            shape = f"ALT{f' {extra}' if extra else ''}"
            question = f"Item {seq} ({name}): LAT LON {shape}, or 100n 20e {shape} (m from the item before):"
            value = f"{item.x:.7f} {item.y:.7f} {value}"
        else:
            question = f"Item {seq}: altitude m:"
        if extra == "RADIUS":
            value += f" {abs(item.param3):g}"
        elif extra == "DEG":
            value += f" {item.param1:g}"
        self._ask_edit(
            question, value, lambda text: parse_item_edit(seq, text, extra), lambda s, f: s.edit_item(seq, f)
        )

    def action_insert_item(self) -> None:
        with self.source.lock:
            session = self.source.session
            after = self.mission.selected if session.items else -1
            place = session.insert_place(after)
            ref = session.placed_before(after)
            height = session.model.alt_rel_m  # an empty mission: where the vehicle flies
            alt = f"{session.items[ref].z:g}" if ref is not None else f"{height:.0f}"
        value = "waypoint" + (f" {place[0]:.7f} {place[1]:.7f}" if place else "")
        value += f" {alt}" if place and alt != "nan" else ""
        question = f"Insert {'after item ' + str(after) if after >= 0 else 'as item 0'}: {INSERT_KINDS}"
        question += "; then LAT LON ALT" + (f", or 100n 20e (m from item {after}):" if after >= 0 else ":")
        self._ask_edit(
            question,
            value,
            lambda text: parse_item_insert(after, text),
            lambda s, new: s.insert_item(after, *new),
            select=after + 1,
        )

    def action_delete_item(self) -> None:
        selected = self._selected_item("delete")
        if selected is not None:
            seq = selected[0]
            self._edit_mission(lambda s: s.delete_item(seq), select=seq)

    def action_move_item(self, step: int) -> None:
        selected = self._selected_item("move")
        if selected is not None:
            seq = selected[0]
            self._edit_mission(lambda s: s.move_item(seq, step), select=seq + step)

    def action_item_type(self) -> None:
        selected = self._selected_item("type")
        if selected is None:
            return
        seq, item = selected
        if item.command not in PLACED:
            self._note(f"type: item {seq} is not a waypoint, arc or loiter: it keeps its type", INFO)
            return
        question = f"Item {seq} is a {ITEM_NAMES[item.command]}; make it a {KIND_HELP}:"
        self._ask_edit(
            question,
            kind_text(item.command, item.param1),
            lambda text: parse_item_kind(seq, text),
            lambda s, kind: s.set_item_kind(seq, *kind),
        )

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
                target = parse_goto(text, r.start_s, r.duration_s)
            except ValueError as exc:
                message = str(exc)
                self._do(lambda s, now: s.model.event(now, message, WARNING))
                return
            self.source.seek(target)
            self._reset_views()

        self.push_screen(Prompt("Go to (log time in seconds, or a percentage like 50%):"), entered)

    def _reset_views(self) -> None:
        """After a seek the session is new: redraw everything from it."""
        self.messages.reset()
        self.mission.reset()
        self.params.reset()
        self.refresh_views()
