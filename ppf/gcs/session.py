"""A ground-station session: the vehicle model plus what the operator does, without any screen.

Owns the GCS's side of the conversation with one vehicle: its 1 Hz heartbeat, the mission
(opened from a file, or downloaded; edited on screen: insert, delete, move, change of type,
position, altitude, radius, each checked as a ppf vehicle checks an upload; uploaded, cleared,
set current), mode commands (start = DO_SET_MODE auto, pause = hold, as MAVSDK sends them),
and parameters (fetch, range-checked set, with the answer checked). Every action returns the
MAVLink messages to send; :meth:`handle` takes every received message and :meth:`poll` drives
retries and timeouts, both with the time passed in. The Textual app (``gcs.app``) and its link
worker call these; tests call them directly.

An upload that fails (refused, or the vehicle goes silent) is reported with its reason and
leaves the vehicle's mission as it was: the mission protocol replaces a mission only on its
final ACK.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from pymavlink import mavutil

from ppf.missions.formats import load_mission, save_mission
from ppf.missions.geo import Home
from ppf.missions.geometry import Path as FlightPath
from ppf.missions.model import (
    AMSL_FRAMES,
    DEFAULT_LOITER_RADIUS_M,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    LOITERS,
    MIN_LEG_M,
    MIN_LOITER_RADIUS_M,
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_WAYPOINT,
    RELATIVE_FRAMES,
    MissionError,
    MissionItem,
    check_upload,
    command_label,
    items_said,
    mission_path,
)
from ppf.protocol.dialect import enum_name, mavlink, message_name
from ppf.protocol.ids import GCS
from ppf.protocol.missions import result_name
from ppf.protocol.modes import FORCE_DISARM, Mode, set_mode_params
from ppf.protocol.parameters import BY_NAME as PPF_PARAMS
from ppf.protocol.parameters import FLOAT32_MAX, INTEGER_TYPES, ParamSchema, param_name, param_to_wire

from .inputs import ItemFields
from .model import Message, Param, VehicleModel
from .paramfile import ParamFileError, read_params, write_params
from .transfer import MissionDownload, MissionUpload

ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
# Modes by what the vehicle flies, in ppf's, ArduPilot's and PX4's names (VehicleModel.mode).
MISSION_MODES = ("auto", "AUTO", "MISSION")  # its mission
HOLD_MODES = ("hold", "LOITER", "HOLD")  # a circle where it is
RTL_MODES = ("rtl", "RTL")  # home
COMMAND_TIMEOUT_S = 1.5
COMMAND_RETRIES = 3
PARAM_TIMEOUT_S = 1.0
PARAM_GAP_S = 1.0  # a fetch is stalled after this long without a PARAM_VALUE: ask for the gaps
HOLD_RADIUS = "HOLD_RADIUS"  # a ppf vehicle's radius of the circle hold and RTL fly
HOLD_RADIUS_RETRY_S = 3.0
PARAMS_IN_FLIGHT = 5  # PARAM_SETs of a loaded file awaiting their answer at once
ALERT_SEVERITY = mavlink.MAV_SEVERITY_WARNING  # this or worse is held on the Flight tab's alert line


@dataclass
class PendingCommand:
    command: int
    params: tuple[float, ...]
    label: str
    sent_s: float
    retries: int = 0  # also the COMMAND_LONG confirmation field: 0 first, +1 each retry


@dataclass
class PendingParam:
    name: str
    value: float
    sent_s: float
    retries: int = 0
    from_file: bool = False  # one of a loaded file's: its outcome does not replace the file's line


class GcsSession:
    """The operator's actions on one vehicle, and their outcome in :attr:`model` messages."""

    def __init__(self, model: VehicleModel | None = None) -> None:
        self.model = model or VehicleModel(GCS)
        self.items: list[MissionItem] = []  # the mission on screen (from a file or the vehicle)
        self.items_source = ""
        self.file_home: Home | None = None
        self.upload: MissionUpload | None = None
        self.download: MissionDownload | None = None
        self.commands: dict[int, PendingCommand] = {}
        self.results: dict[int, int | None] = {}  # command → its last MAV_RESULT (None: no answer)
        self.after_arm: Callable[[float], list] | None = None  # what "start" sends once armed
        self.requested_messages: deque[int] = deque(maxlen=16)  # REQUEST_MESSAGE ids, unanswered
        self.param_sets: dict[str, PendingParam] = {}
        self.param_queue: deque[tuple[str, float]] = deque()  # a file's values, not yet sent
        self.next_heartbeat_s = 0.0
        self.requested_streams = False
        self.was_connected = False
        self.clearing_since: float | None = None
        self.hold_radius_asked_s = -math.inf
        self.fetch: dict | None = None  # a parameter fetch: {"last_s", "rounds"}
        self.status = ""  # one line about the last mission action, for the mission panel
        self.edited = False  # the mission on screen has edits the vehicle has not been sent
        self._unreported = {"upload": False, "download": False}  # a finished transfer to report
        self.acknowledged_total = 0  # the messages' running total when the operator last acknowledged

    # ---- helpers ----------------------------------------------------------------------------

    @property
    def target(self) -> tuple[int, int]:
        return self.model.target or (1, 1)

    def _event(self, now_s: float, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.model.event(now_s, text, severity)

    def _fail(self, now_s: float, text: str) -> list:
        self.status = text
        self._event(now_s, text, mavlink.MAV_SEVERITY_ERROR)
        return []

    # ---- link -------------------------------------------------------------------------------

    def handle(self, msg, now_s: float) -> list:
        """Take one received message; returns replies (the mission transfers')."""
        self.model.handle(msg, now_s)
        kind = msg.get_type()
        out: list = []
        if self.upload is not None and not self.upload.done:
            out += self.upload.handle(msg, now_s)
            self._transfer_outcome(now_s)
        if self.download is not None and not self.download.done:
            out += self.download.handle(msg, now_s)
            self._transfer_outcome(now_s)
        from_target = (msg.get_srcSystem(), msg.get_srcComponent()) == self.model.target
        if not from_target:
            return out
        if kind == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            self._request_answered(msg, now_s)
        elif kind == "COMMAND_ACK":
            out += self._command_ack(msg, now_s)
        elif kind == "MISSION_ACK" and self.clearing_since is not None:
            self.clearing_since = None
            if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                self.model.mission_count = 0  # at once, not at the next MISSION_CURRENT
                self.status = "the vehicle's mission is cleared"
                self._event(now_s, self.status)
            else:
                self._fail(now_s, f"clear refused: {result_name(msg.type)}")
        elif kind == "PARAM_VALUE":
            out += self._param_value(msg, now_s)
            out += self._send_queued_params(now_s)  # an answer frees a place for the next
        return out

    def _request_answered(self, msg, now_s: float) -> None:
        """The answer to one of our REQUEST_MESSAGEs (they are answered in order). A message the
        vehicle has not got yet (HOME_POSITION before its first fix) is routine: one line in the
        messages, naming it, not a warning."""
        if not self.requested_messages:
            return
        msg_id = self.requested_messages.popleft()
        if msg.result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            return
        name = message_name(msg_id) or f"message {msg_id}"
        result = enum_name("MAV_RESULT", msg.result)
        self._event(now_s, f"{name} not available yet ({result}): it comes when the vehicle has it")

    def _command_ack(self, msg, now_s: float) -> list:
        """An answer to a command we sent; what follows from it (the mode after an arming)."""
        pending = self.commands.get(msg.command)
        target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        if pending is None or target not in ((0, 0), self.model.gcs_ids):
            return []  # not for us, or not something we are waiting for
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            pending.sent_s = now_s  # still working on it: a final answer follows
            return []
        del self.commands[msg.command]
        self.results[msg.command] = msg.result
        then, self.after_arm = (self.after_arm, None) if msg.command == ARM_DISARM else (None, self.after_arm)
        if msg.result == mavlink.MAV_RESULT_ACCEPTED:
            self.status = f"{pending.label}: accepted"
            return then(now_s) if then is not None else []
        # the model has logged the refusal; the panel says it too
        self.status = f"{pending.label}: refused ({enum_name('MAV_RESULT', msg.result, prefix='')})"
        return []

    def _param_value(self, msg, now_s: float) -> list:
        """An answer to a set is said; after ppf's GAIN_SET, the gains it loaded are asked for
        (the vehicle answers a set with that one value only)."""
        if self.fetch is not None:
            self.fetch["last_s"] = now_s
            if self.model.param_count and len(self.model.params) >= self.model.param_count:
                self.fetch = None
        name = param_name(msg.param_id)
        pending = self.param_sets.get(name)
        if pending is None:
            return []
        value = self.model.params[name].value if name in self.model.params else math.nan
        if math.isclose(value, pending.value, rel_tol=1e-6, abs_tol=1e-6):
            del self.param_sets[name]
            outcome, severity = f"{name} = {value:g}", mavlink.MAV_SEVERITY_INFO
        elif self.fetch is None:  # during a fetch, a PARAM_VALUE may be the list's, not our answer
            del self.param_sets[name]
            outcome = f"{name}: the vehicle kept {value:g} (asked {pending.value:g})"
            severity = mavlink.MAV_SEVERITY_WARNING
        else:
            return []
        self._event(now_s, outcome, severity)
        if not pending.from_file:  # an edit's outcome replaces any earlier error on the tab
            self.status = outcome
        if name != "GAIN_SET" or pending.from_file or self.param_spec(name) is None:
            return []  # a file's own gains follow its GAIN_SET, each set and answered
        loaded = [s.name for s in PPF_PARAMS.values() if s.by_gain_set and s.name in self.model.params]
        return [mavlink.MAVLink_param_request_read_message(*self.target, n.encode(), -1) for n in loaded]

    def poll(self, now_s: float) -> list:
        """Heartbeat, transfer retries, command and parameter timeouts."""
        out: list = []
        if now_s >= self.next_heartbeat_s:
            self.next_heartbeat_s = now_s + 1.0
            out.append(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
                )
            )
        self._watch_connection(now_s)
        if self.model.target is not None and not self.requested_streams:
            self.requested_streams = True
            out += self._stream_requests()
        for transfer in (self.upload, self.download):
            if transfer is not None and not transfer.done:
                out += transfer.poll(now_s)
                self._transfer_outcome(now_s)
        if (
            self.clearing_since is not None
            and now_s - self.clearing_since > COMMAND_TIMEOUT_S * COMMAND_RETRIES
        ):
            self.clearing_since = None
            self._fail(now_s, "clear: no answer from the vehicle")
        for command, pending in list(self.commands.items()):
            if now_s - pending.sent_s < COMMAND_TIMEOUT_S:
                continue
            if pending.retries >= COMMAND_RETRIES:
                del self.commands[command]
                self.results[command] = None
                self._fail(now_s, f"{pending.label}: no answer from the vehicle")
                continue
            pending.retries += 1
            pending.sent_s = now_s
            out.append(self._command_message(pending))
        out += self._param_gaps(now_s)
        out += self._send_queued_params(now_s)
        out += self._ask_hold_radius(now_s)
        for name, pending in list(self.param_sets.items()):
            if now_s - pending.sent_s < PARAM_TIMEOUT_S:
                continue
            if pending.retries >= COMMAND_RETRIES:
                del self.param_sets[name]
                self._event(now_s, f"{name}: no answer from the vehicle", mavlink.MAV_SEVERITY_ERROR)
                continue
            pending.retries += 1
            pending.sent_s = now_s
            out.append(self._param_set_message(name, pending.value))
        return out

    # ---- mission ----------------------------------------------------------------------------

    def open_mission(self, path: str | Path, now_s: float) -> bool:
        """Load a .plan or WPL 110 file onto the screen (not yet the vehicle)."""
        try:
            self.items, self.file_home = load_mission(path)
        except (ValueError, OSError) as exc:
            self._fail(now_s, str(exc))
            return False
        self.items_source, self.edited = str(path), False
        self.status = f"opened {Path(path).name}: {items_said(len(self.items))}"
        self._event(now_s, self.status)
        return True

    def save_mission(self, path: str | Path, now_s: float) -> bool:
        """Write the mission on screen to a file (.plan, or WPL 110 for .waypoints/.txt)."""
        if not self.items:
            self._fail(now_s, "save: no mission on screen")
            return False
        try:
            save_mission(path, self.items, self.model.home or self.file_home)
        except (ValueError, OSError) as exc:
            self._fail(now_s, f"save: {exc}")
            return False
        self.status = f"saved {items_said(len(self.items))} to {Path(path).name}"
        self._event(now_s, self.status)
        return True

    # ---- editing the mission on screen -------------------------------------------------------
    # Each edit is checked as a ppf vehicle checks an upload and refused with one line, the
    # mission on screen kept as it was; a kept one is marked edited until it is uploaded.

    def mission_error(self, items: Sequence[MissionItem]) -> str | None:
        """Why the vehicle would refuse ``items`` as an upload, or None. A ppf vehicle (or none
        yet: the mission is being made for one) runs its mission server's checks
        (:func:`~ppf.missions.model.check_upload`, the path about its home when the home is
        known). Another autopilot has its own list of commands and frames, so for it only the
        items' fields are checked. An empty mission is no error here: nothing is sent for it
        (upload refuses it)."""
        ppf_rules = self.model.ppf or self.model.target is None
        try:
            if items:
                check_upload(items, self.model.home or self.file_home, ppf_rules)
        except MissionError as exc:
            return str(exc)
        return None

    @property
    def downloading(self) -> bool:
        return self.download is not None and not self.download.done

    def _refuse(self, text: str) -> bool:
        self.status = text
        return False

    def _apply(self, items: list[MissionItem], done: str) -> bool:
        """``items`` on screen if the vehicle would take them (or they keep a fault the mission
        already had: fixing one of two faults is an edit too); else one line and no change."""
        if self.downloading:
            return self._refuse("edit: wait for the download (it replaces the mission on screen)")
        error = self.mission_error(items)
        if error is not None and error != self.mission_error(self.items):
            return self._refuse(f"refused: {error}")
        self.items, self.edited = items, True
        self.status = f"{done}, not uploaded" + (f" (the vehicle would refuse it: {error})" if error else "")
        return True

    def set_item_altitude(self, seq: int, alt_m: float) -> bool:
        """The item's altitude in its own frame (AMSL, or above home); never below home."""
        return self.edit_item(seq, ItemFields(alt_m=alt_m))

    def set_item_radius(self, seq: int, radius_m: float) -> bool:
        """A loiter's radius (param3: positive clockwise, negative counter-clockwise; a positive
        one keeps the item's direction). Other items have none."""
        if 0 <= seq < len(self.items) and self.items[seq].command not in LOITERS:
            return self._refuse(f"item {seq} is not a loiter: it has no radius")
        return self.edit_item(seq, ItemFields(extra=radius_m))

    def edit_item(self, seq: int, fields: ItemFields) -> bool:
        """Change an item's position (latitude/longitude, or metres north/east of the item
        before it, or of home for the first), its altitude (in its own frame, never below home)
        and a loiter's radius or an arc's angle (``fields.extra``); None fields are kept."""
        if not 0 <= seq < len(self.items):
            return self._refuse(f"no item {seq}")
        edited = self._filled(seq, self.items[seq], fields, before=seq - 1)
        if edited is None:
            return False
        return self._apply([*self.items[:seq], edited, *self.items[seq + 1 :]], f"item {seq} edited")

    def insert_item(self, after: int, command: int, fields: ItemFields | None = None) -> bool:
        """A waypoint, arc or loiter after item ``after`` (an empty mission: as item 0), at the
        place :meth:`insert_place` offers unless ``fields`` give one, at the altitude and in the
        frame of the item before it; the items after it move up one."""
        at = min(max(after + 1, 0), len(self.items))
        ref = self.placed_before(at - 1)
        place = self.insert_place(at - 1)
        if ref is not None:
            frame, alt = self.items[ref].frame, self.items[ref].z
        else:
            frame, alt = FRAME_GLOBAL_RELATIVE_ALT_INT, math.nan
        base = MissionItem(
            command, *_on_the_wire(place or (math.nan, math.nan)), alt, frame, **_kind_params(command)
        )
        fields = fields or ItemFields()
        if place is None and fields.lat_lon is None and fields.offset_ne_m is None:
            return self._refuse(f"insert: no place to offer: give LAT LON{'' if ref is not None else ' ALT'}")
        if ref is None and fields.alt_m is None:
            return self._refuse("insert: give its altitude (m above home): LAT LON ALT")
        item = self._filled(at, base, fields, before=at - 1)
        if item is None:
            return False
        return self._apply([*self.items[:at], item, *self.items[at:]], f"item {at} inserted")

    def delete_item(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            return self._refuse(f"no item {seq}")
        return self._apply([*self.items[:seq], *self.items[seq + 1 :]], f"item {seq} deleted")

    def move_item(self, seq: int, step: int) -> bool:
        """Swap item ``seq`` with its neighbour ``step`` (−1 up, +1 down) away."""
        to = seq + step
        if not (0 <= seq < len(self.items) and 0 <= to < len(self.items)):
            return self._refuse(f"item {seq} is already {'first' if step < 0 else 'last'}")
        items = list(self.items)
        items[seq], items[to] = items[to], items[seq]
        return self._apply(items, f"item {seq} moved to {to}")

    def set_item_kind(self, seq: int, command: int, value: float | None = None) -> bool:
        """Make a waypoint, arc or loiter another of these at the same place and altitude, with
        ``value`` as its param1 (an arc's angle, turns, seconds), or the one it had if it was of
        that kind, or the default; a loiter keeps its radius, and a new one gets the default."""
        if not 0 <= seq < len(self.items):
            return self._refuse(f"no item {seq}")
        item = self.items[seq]
        if item.command not in PLACED:
            return self._refuse(f"item {seq}: {command_label(item.command)} does not change type")
        params = _kind_params(command)
        if value is not None:
            params["param1"] = value
        elif item.command == command:
            params["param1"] = item.param1
        if command in LOITERS and item.command in LOITERS:
            params["param3"] = item.param3
        changed = MissionItem(
            command, item.x, item.y, item.z, item.frame, autocontinue=item.autocontinue, **params
        )
        if not _carried(changed.param1):
            return self._refuse(f"item {seq}: {value:g} cannot be sent (float32)")
        now_a = f"item {seq} is now {_kind_name(command)}"
        return self._apply([*self.items[:seq], changed, *self.items[seq + 1 :]], now_a)

    def insert_place(self, after: int) -> tuple[float, float] | None:
        """Where a new item after item ``after`` goes unless the operator says: half way to the
        next item; after the last one, 100 m on in the direction of the leg into it (north
        when there is none); in an empty mission where the vehicle is, or home."""
        prev = self.placed_before(after)
        nxt = next((k for k in range(after + 1, len(self.items)) if self.items[k].command in PLACED), None)
        if prev is not None and nxt is not None:
            a, b = self.items[prev], self.items[nxt]
            return (a.x + b.x) / 2.0, (a.y + b.y) / 2.0
        if prev is not None:
            a, before = self.items[prev], self.placed_before(prev - 1)
            n, e = 0.0, 0.0
            if before is not None:
                n, e = _metres_between(self.items[before], a)
            leg = math.hypot(n, e)
            north, east = (n / leg, e / leg) if leg >= MIN_LEG_M else (1.0, 0.0)
            return _moved(a.x, a.y, INSERT_LEG_M * north, INSERT_LEG_M * east) or (a.x, a.y)
        m, home = self.model, self.model.home or self.file_home
        if m.position_ne_m is not None and home is not None:
            lat, lon, _ = home.to_global(*m.position_ne_m, 0.0)
            return lat, lon
        return None if home is None else (home.lat_deg, home.lon_deg)

    def placed_before(self, seq: int) -> int | None:
        """The last item at or before ``seq`` that has a place (a waypoint, arc or loiter)."""
        return next(
            (k for k in range(min(seq, len(self.items) - 1), -1, -1) if self.items[k].command in PLACED), None
        )

    def _filled(self, seq: int, item: MissionItem, fields: ItemFields, before: int) -> MissionItem | None:
        """``item`` with ``fields`` in it (None, said in the status, if they do not fit it);
        an offset is from the item at or before ``before`` that has a place, or from home."""
        changes: dict[str, float] = {}
        if fields.lat_lon is not None or fields.offset_ne_m is not None:
            if item.command not in PLACED:
                return self._cannot(f"item {seq}: {command_label(item.command)} has no position to edit")
            place = fields.lat_lon or self._offset_place(seq, before, fields.offset_ne_m)
            if place is None:
                return None
            changes["x"], changes["y"] = _on_the_wire(place)
        if fields.alt_m is not None:
            floor = self._altitude_floor(item)
            if floor is not None and fields.alt_m < floor[0]:
                return self._cannot(f"item {seq}: {fields.alt_m:g} m is below {floor[1]}")
            changes["z"] = fields.alt_m
        if fields.extra is not None:
            if item.command in LOITERS:
                radius = fields.extra
                low = MIN_LOITER_RADIUS_M  # what a ppf vehicle refuses; 0 is MAVLink's "the default"
                if self.model.ppf and math.isfinite(radius) and 0 < abs(radius) < low:
                    return self._cannot(
                        f"item {seq}: a radius under {low:g} m (HOLD_RADIUS's least) is too tight"
                    )
                # a negative radius is how a user writes counter-clockwise; a positive one keeps the direction
                changes["param3"] = radius if radius < 0 else math.copysign(radius, item.param3 or 1.0)
            elif item.command == NAV_ARC_WAYPOINT:
                changes["param1"] = fields.extra
            else:
                return self._cannot(f"item {seq}: {_kind_name(item.command)} has no radius or angle")
        if not all(_carried(v) for v in changes.values()):
            shown = ", ".join(f"{v:g}" for v in changes.values())
            return self._cannot(f"item {seq}: {shown} cannot be sent (float32)")
        return replace(item, **changes)

    def _cannot(self, text: str) -> None:
        """Why fields do not fit an item, in the status (for the caller to return None)."""
        self.status = text

    def _altitude_floor(self, item: MissionItem) -> tuple[float, str] | None:
        """(the least altitude in the item's frame, said), home's; None where it is unknown."""
        home = self.model.home or self.file_home
        if item.frame in RELATIVE_FRAMES:
            return 0.0, "0 m, home"
        if item.frame in AMSL_FRAMES and home is not None:
            return home.alt_m, f"{home.alt_m:g} m AMSL, the home's"
        return None

    def _offset_place(self, seq: int, before: int, ne_m: tuple[float, float]) -> tuple[float, float] | None:
        ref = self.placed_before(before)
        home = self.model.home or self.file_home
        if ref is None and home is None:
            return self._cannot(f"item {seq}: no item before it nor a home to be metres from: give LAT LON")
        lat0, lon0 = (
            (self.items[ref].x, self.items[ref].y) if ref is not None else (home.lat_deg, home.lon_deg)
        )
        place = _moved(lat0, lon0, *ne_m)
        if place is None:
            return self._cannot(f"item {seq}: no metres north/east within 1° of a pole: give LAT LON")
        return place

    def start_upload(self, now_s: float) -> list:
        if not self.items:
            return self._fail(now_s, "upload: no mission open")
        if self.transfer_progress is not None:
            return self._fail(now_s, "upload: wait for the transfer in progress")
        self.upload = MissionUpload(self.items, self.target, self.model.gcs_ids)
        self._unreported["upload"] = True
        self.status = f"uploading {items_said(len(self.items))}…"
        then = self.in_flight_upload()
        if then is not None:  # said before it happens, as the operator decides
            self.status += f" {then}"
            self._event(now_s, f"upload in flight: {then}", mavlink.MAV_SEVERITY_NOTICE)
        return self.upload.start(now_s)

    def in_flight_upload(self) -> str | None:
        """What a ppf vehicle flying its mission does with the one on screen once uploaded (the
        vehicle's rule: the item being flown goes on if the new mission has it), or None when it
        is not flying a mission."""
        m = self.model
        if not (m.ppf and m.armed and m.mode == "auto"):
            return None
        item = m.mission_current if 0 <= m.mission_current < len(self.items) else 0
        return f"the vehicle continues at item {item}"

    def start_download(self, now_s: float) -> list:
        if self.transfer_progress is not None:
            return self._fail(now_s, "download: wait for the transfer in progress")
        self.download = MissionDownload(self.target, self.model.gcs_ids)
        self._unreported["download"] = True
        self.status = "downloading…"
        return self.download.start(now_s)

    def clear_mission(self, now_s: float) -> list:
        if self.transfer_progress is not None:
            return self._fail(now_s, "clear: wait for the transfer in progress")
        self.clearing_since = now_s
        self.status = "clearing the vehicle's mission…"
        return [mavlink.MAVLink_mission_clear_all_message(*self.target, mavlink.MAV_MISSION_TYPE_MISSION)]

    def set_current(self, seq: int, now_s: float) -> list:
        if not 0 <= seq < len(self.items):
            return self._fail(now_s, f"set current: no item {seq} on screen (download the mission first)")
        if self.edited:  # the rows on screen are not the vehicle's items until the upload
            return self._fail(now_s, "set current: the mission on screen is edited; upload it first")
        label = f"set current item {seq}"
        return self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, label, now_s, float(seq))

    def _transfer_outcome(self, now_s: float) -> None:
        up = self.upload
        if up is not None and up.done and self._unreported["upload"]:
            self._unreported["upload"] = False
            if up.error:
                self._fail(now_s, f"upload failed: {up.error}; the vehicle keeps its previous mission")
            else:
                self.status = f"uploaded {items_said(len(up.items))}"
                self.edited = self.edited and up.items != self.items  # edits made meanwhile stay unsent
                self._event(now_s, self.status)
        down = self.download
        if down is not None and down.done and self._unreported["download"]:
            self._unreported["download"] = False
            if down.error:
                self._fail(now_s, f"download failed: {down.error}")
            else:
                self.items, self.items_source, self.file_home = list(down.items), "vehicle", None
                self.edited = False
                self.status = f"downloaded {items_said(len(down.items))}"
                self._event(now_s, self.status)

    @property
    def transfer_progress(self) -> float | None:
        """0..1 while an upload or download runs, else None."""
        if self.upload is not None and not self.upload.done:
            return self.upload.progress
        d = self.download
        if d is not None and not d.done:
            return 0.0 if not d.count else len(d.items) / d.count
        return None

    def alert(self) -> tuple[Message, int] | None:
        """What the Flight tab's alert line holds: the worst (then the newest) WARNING-or-worse
        message since the operator last acknowledged, and how many such there are in all; None
        when every one is acknowledged."""
        m = self.model
        unseen = min(len(m.messages), m.messages_total - self.acknowledged_total)
        alerts = [
            msg for msg in list(m.messages)[len(m.messages) - unseen :] if msg.severity <= ALERT_SEVERITY
        ]
        if not alerts:
            return None
        worst = min(alerts, key=lambda msg: (msg.severity, -msg.t_s))
        return worst, len(alerts)

    def acknowledge(self) -> None:
        """The operator has seen every alert so far: the alert line clears until the next one."""
        self.acknowledged_total = self.model.messages_total

    def to_home(self) -> tuple[float, float, float] | None:
        """(distance m, bearing ° true, time to go s) from the vehicle to home; None without a
        position or a home."""
        m = self.model
        here = m.position_ne_m
        if here is None or m.home is None:
            return None
        distance = math.hypot(*here)
        bearing = math.degrees(math.atan2(-here[1], -here[0])) % 360.0
        return distance, bearing, self._eta(distance)

    def _eta(self, distance_m: float) -> float:
        speed = self.model.ground_speed_m_s
        return distance_m / speed if math.isfinite(speed) and speed > 0.5 else math.nan

    def to_current_item(self) -> tuple[int, float, float] | None:
        """(seq, distance m, time to go s) from the vehicle to the item it flies: to a waypoint or
        an arc's end, or to the edge of a loiter's circle; the time at the present ground speed
        (NaN when nearly still). None without a current item, a position or a home, and when the
        vehicle is not flying its mission (hold, RTL, idle: it is not going there)."""
        m, home = self.model, self.model.home or self.file_home
        here = m.position_ne_m
        if m.mode not in MISSION_MODES:
            return None
        if here is None or home is None or not 0 <= m.mission_current < len(self.items):
            return None
        item = self.items[m.mission_current]
        if item.command not in (16, 17, 18, 19, 36) or (item.x, item.y) == (0.0, 0.0):
            return None  # a DO_ command, or a place the item does not give (RTL, land)
        n, e, _ = home.to_local(item.x, item.y, home.alt_m)
        distance = math.hypot(n - here[0], e - here[1])
        if item.command in LOITERS:  # a loiter: to its circle
            distance = abs(distance - (abs(item.param3) or DEFAULT_LOITER_RADIUS_M))
        return m.mission_current, distance, self._eta(distance)

    def path(self) -> tuple[FlightPath, tuple[int, ...]] | None:
        """The on-screen mission as the path it describes, from where the vehicle was first
        seen (home if it has not been), with the mission item each segment belongs to; None
        without a mission or a home."""
        home = self.model.home or self.file_home
        if not self.items or home is None:
            return None
        start = self.model.first_ne or (0.0, 0.0)
        try:
            return mission_path(self.items, home, start_ne=start)
        except (MissionError, ValueError):
            return None

    # ---- modes ------------------------------------------------------------------------------

    def start_mission(self, now_s: float) -> list:
        """Start (auto), arming first if the vehicle is disarmed, as QGroundControl's "start
        mission" does: the mode is asked for once the arming is accepted."""
        if self.model.armed:
            return self.set_mode(Mode.AUTO, "start", now_s)
        self.after_arm = lambda t: self.set_mode(Mode.AUTO, "start", t)
        return self.arm(now_s)

    def arm(self, now_s: float) -> list:
        return self.command(ARM_DISARM, "arm", now_s, 1.0)

    def disarm(self, now_s: float, force: bool = False) -> list:
        """Disarm (motor off, brakes neutral); in flight the vehicle takes it only ``force``d."""
        return self.command(
            ARM_DISARM, "force disarm" if force else "disarm", now_s, 0.0, FORCE_DISARM if force else 0.0
        )

    def pause(self, now_s: float) -> list:
        return self.set_mode(Mode.HOLD, "pause (hold)", now_s)

    def return_to_launch(self, now_s: float) -> list:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH: every autopilot's own number for it (ppf, PX4, ArduPilot)."""
        return self.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, "return to launch", now_s)

    def set_mode(self, mode: Mode, label: str, now_s: float) -> list:
        """DO_SET_MODE in the vehicle's own numbering: ppf and PX4 share PX4's custom mode (main
        mode, sub mode); ArduPilot numbers its modes per vehicle type (pymavlink's tables)."""
        m = self.model
        if m.ppf or m.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            params = set_mode_params(mode)
        elif m.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            names = mavutil.mode_mapping_byname(m.mav_type) or {}
            wanted = ("AUTO",) if mode is Mode.AUTO else ("LOITER", "HOLD")
            number = next((names[n] for n in wanted if n in names), None)
            if number is None:
                return self._fail(now_s, f"{label}: no {'/'.join(wanted)} mode on this vehicle type")
            params = (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(number))
        else:
            return self._fail(
                now_s, f"{label}: this autopilot's mode numbers are unknown (not ppf, PX4 or ArduPilot)"
            )
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, label, now_s, *params)

    def command(self, command: int, label: str, now_s: float, *params: float) -> list:
        """COMMAND_LONG ``command`` with ``params`` (the rest 0), retried until it is answered;
        the answer goes to :attr:`results`, a refusal to the messages too."""
        pending = PendingCommand(command, (*params, *([0.0] * (7 - len(params)))), label, now_s)
        self.commands[command] = pending
        self.status = f"{label}…"
        return [self._command_message(pending)]

    def _command_message(self, pending: PendingCommand):
        return mavlink.MAVLink_command_long_message(
            *self.target, pending.command, min(pending.retries, 255), *pending.params
        )

    def _watch_connection(self, now_s: float) -> None:
        """One line when the vehicle's heartbeat stops (3 s) and when it is back."""
        m = self.model
        if m.target is None:
            return
        connected = m.connected(now_s)
        if connected == self.was_connected:
            return
        self.was_connected = connected
        if connected:
            m.link.last_seq.clear()  # a rebooted vehicle starts its sequence again: not a loss
            self._event(
                now_s, f"vehicle {m.target[0]}:{m.target[1]} connected ({m.vehicle_type}, mode {m.mode})"
            )
        else:
            self._event(now_s, "vehicle lost: no heartbeat for 3 s", mavlink.MAV_SEVERITY_CRITICAL)

    def _ask_hold_radius(self, now_s: float) -> list:
        """A ppf vehicle in hold or RTL: its HOLD_RADIUS, for the map's circle, when not known
        (asked again every few seconds while unanswered)."""
        m = self.model
        if not m.ppf or m.mode not in ("hold", "rtl") or HOLD_RADIUS in m.params:
            return []
        if now_s < self.hold_radius_asked_s + HOLD_RADIUS_RETRY_S:
            return []
        self.hold_radius_asked_s = now_s
        return [mavlink.MAVLink_param_request_read_message(*self.target, HOLD_RADIUS.encode(), -1)]

    def _stream_requests(self) -> list:
        """Once the vehicle is known: ask for its home and its capabilities (AUTOPILOT_VERSION:
        how it packs integer parameters), and an ArduPilot for its streams."""
        out = [
            mavlink.MAVLink_command_long_message(
                *self.target, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, float(msg_id), 0, 0, 0, 0, 0, 0,
            )
            for msg_id in (mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        ]  # fmt: skip
        self.requested_messages.clear()  # a new round: the answers to come are to these
        self.requested_messages.extend(int(m.param1) for m in out)
        if self.model.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            out.append(
                mavlink.MAVLink_request_data_stream_message(*self.target, mavlink.MAV_DATA_STREAM_ALL, 4, 1)
            )
        return out

    # ---- parameters -------------------------------------------------------------------------

    def fetch_params(self, now_s: float) -> list:
        self.fetch = {"last_s": now_s, "rounds": 0}
        return [mavlink.MAVLink_param_request_list_message(*self.target)]

    def _param_gaps(self, now_s: float) -> list:
        """A stalled fetch: ask for the missing indexes one by one (3 rounds, then say so)."""
        f, m = self.fetch, self.model
        if f is None or now_s - f["last_s"] < PARAM_GAP_S:
            return []
        have = {p.index for p in m.params.values()}
        missing = [i for i in range(m.param_count) if i not in have]
        if m.param_count and not missing:
            self.fetch = None
            return []
        if f["rounds"] >= 3:
            self.fetch = None
            total = m.param_count or "?"
            self._event(
                now_s, f"parameters: {len(missing)} of {total} never arrived", mavlink.MAV_SEVERITY_WARNING
            )
            return []
        f["rounds"] += 1
        f["last_s"] = now_s
        if not m.param_count:  # nothing at all came back: ask for the list again
            return [mavlink.MAVLink_param_request_list_message(*self.target)]
        return [mavlink.MAVLink_param_request_read_message(*self.target, b"", i) for i in missing[:50]]

    def param_spec(self, name: str) -> ParamSchema | None:
        """What ppf's schema says of ``name`` (description, unit, range, default), or None: a
        parameter ppf does not have, or a vehicle that is not ppf (ArduPilot's and PX4's
        metadata is not known here)."""
        return PPF_PARAMS.get(name) if self.model.ppf else None

    def param_range(self, name: str) -> tuple[float, float] | None:
        spec = self.param_spec(name)
        return None if spec is None else (spec.low, spec.high)

    def set_param(self, name: str, value: float, now_s: float) -> tuple[list, str | None]:
        """(messages, None), or ([], the reason it was not sent)."""
        error = self._param_error(name, value)
        if error is not None:
            return [], error
        self.param_sets[name] = PendingParam(name, value, now_s)
        return [self._param_set_message(name, value)], None

    def _param_error(self, name: str, value: float) -> str | None:
        """Why ``value`` cannot be sent for ``name``, or None."""
        if name not in self.model.params:
            return f"{name}: no such parameter on the vehicle (refresh the list)"
        if not math.isfinite(value) or abs(value) > FLOAT32_MAX:
            return f"{name}: {value} is not a number MAVLink can carry (float32)"
        limits = self.param_range(name)
        if limits is not None and not limits[0] <= value <= limits[1]:
            return f"{name}: {value:g} is outside {limits[0]:g}..{limits[1]:g}"
        spec = self.param_spec(name)
        if spec is not None and spec.integer and not value.is_integer():  # ppf sends them as REAL32
            return f"{name}: {value:g} is not a whole number (an integer parameter)"
        try:
            param_to_wire(value, self.model.params[name].type, self.model.params_bytewise)
        except ValueError as exc:
            return f"{name}: {exc}"
        return None

    def save_params(self, path: str | Path, now_s: float) -> bool:
        """Write the vehicle's parameters, as fetched, to a QGC parameter file."""
        m = self.model
        if not m.params:
            self._fail(now_s, "save: no parameters yet (fetch them first)")
            return False
        if m.param_count and len(m.params) < m.param_count:
            self._fail(now_s, f"save: only {len(m.params)} of {m.param_count} parameters fetched")
            return False
        try:
            write_params(path, {n: (p.value, p.type) for n, p in m.params.items()}, self.target)
        except OSError as exc:
            self._fail(now_s, f"save: {path}: {exc.strerror or exc}")
            return False
        self.status = f"saved {len(m.params)} parameters to {Path(path).name}"
        self._event(now_s, self.status)
        return True

    def load_params(self, path: str | Path, now_s: float) -> list:
        """Set every parameter a file gives a new value, as QGC's "load from file" does. All or
        nothing: one value out of range (or not a number) and none is sent. Names the vehicle
        does not have are skipped and named."""
        m = self.model
        if not m.params or (m.param_count and len(m.params) < m.param_count):
            return self._fail(now_s, "load: fetch all of the vehicle's parameters first")
        try:
            wanted = read_params(path)
        except ParamFileError as exc:
            return self._fail(now_s, f"load: {exc}")
        unknown = sorted(n for n in wanted if n not in self.model.params)
        changes = {
            n: v
            for n, v in wanted.items()
            if n in self.model.params and not _same_value(v, self.model.params[n])
        }
        for name, value in changes.items():
            error = self._param_error(name, value)
            if error is not None:
                return self._fail(now_s, f"load: {error}; nothing was set")
        self.param_queue.extend(changes.items())
        out = self._send_queued_params(now_s)
        unchanged = len(wanted) - len(changes) - len(unknown)
        self.status = f"{Path(path).name}: setting {len(changes)}, {unchanged} unchanged"
        severity = mavlink.MAV_SEVERITY_INFO
        if unknown:
            shown = ", ".join(unknown[:5]) + (", …" if len(unknown) > 5 else "")
            self.status += f"; not on this vehicle: {shown}"
            severity = mavlink.MAV_SEVERITY_WARNING
        self._event(now_s, self.status, severity)
        return out

    def _send_queued_params(self, now_s: float) -> list:
        """A file's values a few at a time, as QGC does: a slow radio is not flooded, and each
        is confirmed (or retried) before the queue moves on."""
        out = []
        while self.param_queue and len(self.param_sets) < PARAMS_IN_FLIGHT:
            name, value = self.param_queue.popleft()
            msgs, error = self.set_param(name, value, now_s)
            if error is not None:  # checked before queueing; the list may have changed since
                self._event(now_s, error, mavlink.MAV_SEVERITY_WARNING)
            else:
                self.param_sets[name].from_file = True
            out += msgs
        return out

    def _param_set_message(self, name: str, value: float):
        kind = self.model.params[name].type if name in self.model.params else mavlink.MAV_PARAM_TYPE_REAL32
        wire = param_to_wire(value, kind, self.model.params_bytewise)
        return mavlink.MAVLink_param_set_message(*self.target, name.encode(), wire, kind)


def _same_value(value: float, param: Param) -> bool:
    """Whether ``value`` is what the vehicle has: an integer parameter as an integer (float32
    would merge neighbours above 2^24), a float once both are float32, as the vehicle stores it."""
    if param.type in INTEGER_TYPES:
        return value == param.value
    return struct.pack("<f", value) == struct.pack("<f", param.value)


PLACED = (NAV_WAYPOINT, *LOITERS, NAV_ARC_WAYPOINT)  # the items with a place, which edits move
INSERT_LEG_M = 100.0  # a new item after the last one goes this far on, where the operator sees it
ITEM_NAMES = {16: "waypoint", 17: "loiter", 18: "loiter turns", 19: "loiter time", 36: "arc"}


def _kind_params(command: int) -> dict[str, float]:
    """A new item's parameters: a quarter circle clockwise for an arc, one turn or a minute
    for a loiter, which flies the default radius (60 m, said as such in param3)."""
    params = {NAV_ARC_WAYPOINT: 90.0, NAV_LOITER_TURNS: 1.0, NAV_LOITER_TIME: 60.0}
    out = {"param1": params.get(command, 0.0)}
    if command in LOITERS:
        out["param3"] = DEFAULT_LOITER_RADIUS_M
    return out


def _moved(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float] | None:
    """The point ``north_m``, ``east_m`` from a latitude/longitude (on the local plane there);
    None within 1° of a pole, where there is none."""
    try:
        lat, lon, _ = Home(lat_deg, lon_deg).to_global(north_m, east_m, 0.0)
    except ValueError:
        return None
    return lat, lon


def _on_the_wire(lat_lon: tuple[float, float]) -> tuple[float, float]:
    """A place as MISSION_ITEM_INT carries it (1e-7°, 1.1 cm): what the screen shows is what the
    vehicle gets, and a download reads back equal."""
    return round(lat_lon[0], 7), round(lat_lon[1], 7)


def _metres_between(a: MissionItem, b: MissionItem) -> tuple[float, float]:
    """(north, east) m from item ``a`` to item ``b``; (0, 0) near a pole."""
    try:
        n, e, _ = Home(a.x, a.y).to_local(b.x, b.y, 0.0)
    except ValueError:
        return 0.0, 0.0
    return n, e


def _kind_name(command: int) -> str:
    """``an arc``, ``a waypoint``, ``a loiter turns``: an item's kind as said in a sentence."""
    name = ITEM_NAMES.get(command, command_label(command))
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def _carried(value: float) -> bool:
    """Whether MAVLink's float32 fields carry ``value`` (finite, in range)."""
    return math.isfinite(value) and abs(value) <= FLOAT32_MAX


def items_summary(items: Sequence[MissionItem]) -> list[tuple[str, ...]]:
    """Rows for a mission table: seq, command, lat, lon, alt, radius/angle."""
    rows = []
    for seq, item in enumerate(items):
        extra = ""
        if item.command in LOITERS:
            extra = f"r {abs(item.param3):.0f} m {'cw' if item.param3 >= 0 else 'ccw'}"
        elif item.command == NAV_ARC_WAYPOINT:
            extra = f"{item.param1:+.0f}°"
        rows.append(
            (str(seq), ITEM_NAMES.get(item.command, str(item.command)), f"{item.x:.6f}", f"{item.y:.6f}",
             f"{item.z:.1f}", extra)
        )  # fmt: skip
    return rows
