"""ppf's flight figures (matplotlib, no display), one module for every command that draws:

- :func:`scenario_figures`: per scenario, the horizontal track with the reference path, the
  lateral error with the brake, and altitude with thrust, one curve per controller (``ppf
  experiment``, ``ppf fly``);
- :func:`monte_carlo_figure`: the Monte-Carlo envelope over payload mass;
- :func:`plot_log` / :func:`draw_flight`: one log's flight on one page — track, altitude,
  cross-track error, brakes and thrust — from a SITL log (truth) or an autopilot log (what it
  measured and commanded), for ``ppf replay --plot``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ppf.missions.geo import Home
from ppf.missions.geojson import COMMAND_NAMES
from ppf.missions.geometry import TWO_PI, Arc, Path, segment_points
from ppf.missions.model import NAV_TAKEOFF, NO_POSITION, MissionError, MissionItem, mission_path
from ppf.protocol import topics
from ppf.telemetry.log import Columns, LogFile, open_log

_NS_PER_S = 1_000_000_000
POSITION_TOPIC = topics.mavlink_topic(topics.VEHICLE_LINK, "in", "GLOBAL_POSITION_INT")
HOME_TOPIC = topics.mavlink_topic(topics.VEHICLE_LINK, "in", "HOME_POSITION")

STYLES = {"smc": dict(ls="--", color="tab:red"), "ladrc": dict(ls=":", color="tab:blue")}


def path_points(path: Path) -> np.ndarray:
    """(N, E) points along the path; loiters drawn as one full circle."""
    return np.array([pt for seg in path.segments for pt in segment_points(seg)])


def scenario_figures(name: str, path: Path, logs: dict[str, dict], out: FsPath) -> list[FsPath]:
    out.mkdir(parents=True, exist_ok=True)
    files = []
    ref = path_points(path)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(ref[:, 1], ref[:, 0], "k-", lw=1.2, label="reference")
    for ctrl, log in logs.items():
        s = log["states"]
        ax.plot(s[:, 1], s[:, 0], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    ax.set_xlabel("East / m")
    ax.set_ylabel("North / m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"{name}: horizontal trajectory")
    files.append(_save(fig, out / f"{name}_track.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ctrl, log in logs.items():
        a1.plot(log["t_s"], log["cross_track_m"], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
        a2.plot(log["t_s"], log["commands"][:, 0], lw=0.8, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    a1.set_ylabel("lateral error e_p / m")
    _lateral_view(a1, [(log["t_s"], log["cross_track_m"]) for log in logs.values()])
    a2.set_ylabel("brake δa (−1..1)")
    a2.set_xlabel("time / s")
    a1.legend()
    files.append(_save(fig, out / f"{name}_lateral.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, (ctrl, log) in enumerate(logs.items()):
        if i == 0:
            a1.plot(log["t_s"], log["alt_target_m"], "k-", lw=1, label="reference")
        a1.plot(log["t_s"], -log["states"][:, 2], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
        a2.plot(log["t_s"], log["commands"][:, 2], lw=0.8, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    a1.set_ylabel("altitude / m")
    a2.set_ylabel("thrust / N")
    a2.set_xlabel("time / s")
    a1.legend()
    files.append(_save(fig, out / f"{name}_altitude.png"))
    return files


def monte_carlo_figure(series: dict[str, list[dict]], out: FsPath) -> FsPath:
    out.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ctrl, runs in series.items():
        t = runs[0]["t_s"]
        e = np.array([r["cross_track_m"] for r in runs])
        h = np.array([r["alt_error_m"] for r in runs])
        style = STYLES.get(ctrl, {})
        a1.fill_between(
            t, e.min(axis=0), e.max(axis=0), alpha=0.3, color=style.get("color"), label=ctrl.upper()
        )
        a2.fill_between(
            t, h.min(axis=0), h.max(axis=0), alpha=0.3, color=style.get("color"), label=ctrl.upper()
        )
    a1.set_ylabel("lateral error / m")
    _lateral_view(a1, [(t, e.min(axis=0)), (t, e.max(axis=0))])
    a2.set_ylabel("altitude error / m")
    a2.set_xlabel("time / s")
    a1.legend()
    a1.set_title("Monte-Carlo envelope over payload mass")
    return _save(fig, out / "monte-carlo_envelope.png")


LATERAL_VIEW_M = 25.0  # the lateral panels show the tracking, not the first approach to the path


def _lateral_view(ax, curves: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """Zoom the lateral error to ±LATERAL_VIEW_M; if a curve leaves that, say so on the panel,
    with its largest value and when."""
    ax.set_ylim(-LATERAL_VIEW_M, LATERAL_VIEW_M)
    peak_m, peak_s = 0.0, math.nan
    for t, e in curves:
        e = np.asarray(e, dtype=float)
        if np.isfinite(e).any():
            k = int(np.nanargmax(np.abs(e)))
            if abs(e[k]) > abs(peak_m):
                peak_m, peak_s = float(e[k]), float(np.asarray(t)[k])
    if abs(peak_m) > LATERAL_VIEW_M:
        note = f"clipped at ±{LATERAL_VIEW_M:g} m: the error reaches {peak_m:+.0f} m at {peak_s:.0f} s"
        ax.text(
            0.99, 0.03, note,
            transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="0.3", gid="clip note",
            bbox=dict(facecolor="white", edgecolor="0.6", alpha=0.9),
        )  # fmt: skip


def _save(fig, file: FsPath) -> FsPath:
    try:
        fig.tight_layout()
        fig.savefig(file, dpi=110)
    finally:
        plt.close(fig)  # a figure that failed to save must not stay in pyplot's memory
    return file


# ---- one log's flight --------------------------------------------------------------------------

MODE_COLORS = {"idle": "0.55", "auto": "tab:green", "hold": "tab:orange", "rtl": "tab:purple"}
COMPANION_LOG = "autopilot.mcap"  # ppf fly writes it beside sitl.mcap: the mission and the modes
_MISSION_STARTED = re.compile(r"mission started at item (\d+)")
_COMMAND_IDS = {name: command for command, name in COMMAND_NAMES.items()}


@dataclass(frozen=True)
class ModeSpan:
    """One stretch of the log in one autopilot mode, in log seconds."""

    start_s: float
    end_s: float
    mode: str  # "idle", "auto", "hold", "rtl" (ppf.protocol.modes.Mode values)


@dataclass(frozen=True)
class FlownMission:
    """The mission as the autopilot flew it, rebuilt from its log: the items of the mission it
    started last, and the reference path it built at each start — from the item it started at
    and where it measured itself then, with :func:`~ppf.missions.model.mission_path`, as the
    autopilot does. ``note`` says what could not be rebuilt ("" when nothing is missing)."""

    items: tuple[tuple[int, float, float], ...]  # (seq, north m, east m) of the items with a place
    starts_s: tuple[float, ...]  # the log time of each start
    paths: tuple[Path, ...]  # the reference path of each start
    note: str = ""


@dataclass(frozen=True)
class FlightSeries:
    """What the figure draws, in SI units against log time in seconds. Optional series are None
    when the log does not have them."""

    kind: str  # "sitl" (truth) or "autopilot" (what it measured and commanded)
    north_m: np.ndarray  # of home (the autopilot's local frame)
    east_m: np.ndarray
    alt_t_s: np.ndarray
    alt_m: np.ndarray  # height above home
    alt_ref_t_s: np.ndarray | None
    alt_ref_m: np.ndarray | None
    cross_track_t_s: np.ndarray | None
    cross_track_m: np.ndarray | None
    actuator_t_s: np.ndarray
    brakes: dict[str, np.ndarray]  # label: values (0..1 per side, or δa in -1..1)
    thrust_N: np.ndarray | None
    modes: tuple[ModeSpan, ...] = ()
    mission: FlownMission | None = None
    cross_track_label: str = ""  # what the lateral panel's curve is, or why there is none
    mission_from: str = ""  # the other log the mission and modes came from ("" for this one)


def _column(columns: Columns, key: str) -> np.ndarray:
    # JSON null (a NaN when logged, or not yet defined) is NaN: matplotlib leaves a gap.
    values = columns.get(key)
    return np.full(len(columns), np.nan) if values is None else np.asarray(values, dtype=float)


@dataclass(frozen=True)
class _Positions:
    """An autopilot log's GPS fixes (GLOBAL_POSITION_INT from its flight controller) in its
    local frame, and the home that frame is about."""

    home: Home | None
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    alt_m: np.ndarray  # height above home


def _positions(log: LogFile) -> _Positions:
    positions = log.columns(POSITION_TOPIC, ("lat", "lon", "alt", "relative_alt"))
    if not len(positions):
        empty = np.zeros(0)
        return _Positions(None, empty, empty, empty, empty)
    homes = log.columns(HOME_TOPIC, ("latitude", "longitude", "altitude"))
    if len(homes):
        home = Home(homes["latitude"][0] / 1e7, homes["longitude"][0] / 1e7, homes["altitude"][0] / 1e3)
    else:
        home = Home(positions["lat"][0] / 1e7, positions["lon"][0] / 1e7, positions["alt"][0] / 1e3)
    north, east = [], []
    lat, lon, alt_amsl = (positions[k] / s for k, s in (("lat", 1e7), ("lon", 1e7), ("alt", 1e3)))
    for lat_deg, lon_deg, alt_m in zip(lat.tolist(), lon.tolist(), alt_amsl.tolist(), strict=True):
        n_m, e_m, _ = home.to_local(lat_deg, lon_deg, alt_m)
        north.append(n_m)
        east.append(e_m)
    return _Positions(
        home, positions.t_s, np.array(north), np.array(east), np.asarray(positions["relative_alt"]) / 1e3
    )


def mode_spans(log: LogFile) -> tuple[ModeSpan, ...]:
    """The autopilot's modes over the log, from the mode each control tick logged
    (``/autopilot/internals``); each span ends where the next begins (the last at its last tick)."""
    internals = log.columns(topics.AUTOPILOT_INTERNALS, ("mode",))
    modes = internals.get("mode")
    if not len(internals) or modes is None:
        return ()
    t = internals.t_s
    changes = [0] + [i for i in range(1, len(modes)) if modes[i] != modes[i - 1]]
    ends = [*(float(t[i]) for i in changes[1:]), float(t[-1])]
    return tuple(ModeSpan(float(t[i]), end, str(modes[i])) for i, end in zip(changes, ends, strict=True))


def _item_of(properties: dict, coordinates: list) -> MissionItem:
    """The mission item a ``/autopilot/mission`` Point carries (null: NaN; a log from before
    ``param1``..4 were logged: 0, and a loiter's radius as clockwise)."""
    command = properties.get("command", "")
    lon, lat = (math.nan if v is None else float(v) for v in coordinates[:2])
    params = [properties.get(f"param{k}", 0.0) for k in range(1, 5)]
    if "param3" not in properties and "radius_m" in properties:
        params[2] = properties["radius_m"]
    p1, p2, p3, p4 = (math.nan if p is None else float(p) for p in params)
    altitude = properties.get("altitude_m")
    z = math.nan if altitude is None else float(altitude)
    code = _COMMAND_IDS.get(command) or int(command)
    return MissionItem(code, lat, lon, z, int(properties.get("frame", 6)), p1, p2, p3, p4)


def logged_missions(log: LogFile) -> list[tuple[float, list[MissionItem]]]:
    """``(log s, items)`` for each mission the autopilot logged as its stored one."""
    missions = []
    for record in log.iter_records([topics.AUTOPILOT_MISSION]):
        points = [
            f for f in json.loads(record.decoded["geojson"]).get("features", [])
            if f.get("geometry", {}).get("type") == "Point"
        ]  # fmt: skip
        points.sort(key=lambda f: f["properties"]["seq"])
        items = [_item_of(f["properties"], f["geometry"]["coordinates"]) for f in points]
        missions.append((record.log_time_ns / _NS_PER_S, items))
    return missions


def flown_mission(log: LogFile, positions: _Positions) -> FlownMission | None:
    """The mission and its reference paths from an autopilot log: each "mission started at item
    N" it logged, with the mission it had stored then and its GPS position then; None if the
    log has no mission record."""
    missions = logged_missions(log)
    if not missions:
        return None
    home = positions.home
    starts = [
        (r.log_time_ns / _NS_PER_S, int(m[1]))
        for r in log.iter_records([topics.AUTOPILOT_LOG])
        if (m := _MISSION_STARTED.fullmatch(str(r.decoded.get("message", ""))))
    ]
    paths, times, problems = [], [], []
    flown: list[MissionItem] = []
    for t_s, first in starts:
        items = next((items for t, items in reversed(missions) if t <= t_s), [])
        if not items or home is None or not len(positions.t_s):
            problems.append(f"the start at {t_s:.1f} s: no mission or no position before it")
            continue
        k = max(0, int(np.searchsorted(positions.t_s, t_s, side="right")) - 1)
        try:
            path, _ = mission_path(
                items[first:], home, start_ne=(float(positions.north_m[k]), float(positions.east_m[k]))
            )
        except (MissionError, ValueError) as exc:
            problems.append(f"the start at {t_s:.1f} s: {exc}")
            continue
        paths.append(path)
        times.append(t_s)
        flown = items
    if not starts:
        problems.append("the mission was never started")
    if not flown:
        flown = next((items for _, items in reversed(missions) if items), [])
    places = []
    if home is not None:
        for seq, item in enumerate(flown):
            if item.command not in NO_POSITION and item.command != NAV_TAKEOFF and math.isfinite(item.x):
                n, e, _ = home.to_local(item.x, item.y, home.alt_m)
                places.append((seq, n, e))
    return FlownMission(tuple(places), tuple(times), tuple(paths), "; ".join(problems))


def path_cross_track(path: Path, north_m: np.ndarray, east_m: np.ndarray) -> np.ndarray:
    """The signed distance (+ left, as guidance's e_p) of each point from the path's nearest
    segment; a point beyond a segment's ends is as far from it as from the nearer end."""
    best = np.full(len(north_m), np.inf)
    signed = np.full(len(north_m), np.nan)
    for seg in path.segments:
        if isinstance(seg, Arc):
            dn, de = north_m - seg.center_ne[0], east_m - seg.center_ne[1]
            sign = 1.0 if seg.clockwise else -1.0
            cross = (np.hypot(dn, de) - seg.radius_m) * sign
            turned = (sign * (np.arctan2(de, dn) - seg.start_bearing_rad)) % TWO_PI
            inside = turned <= abs(seg.sweep_rad) if abs(seg.sweep_rad) < TWO_PI else np.ones(len(dn), bool)
        else:
            length = seg.length_m
            un = (seg.end_ne[0] - seg.start_ne[0]) / length
            ue = (seg.end_ne[1] - seg.start_ne[1]) / length
            dn, de = north_m - seg.start_ne[0], east_m - seg.start_ne[1]
            along = dn * un + de * ue
            cross = dn * ue - de * un
            inside = (along >= 0.0) & (along <= length)
        ends = np.minimum(*(np.hypot(north_m - p[0], east_m - p[1]) for p in (seg.start_ne, seg.end_ne)))
        distance = np.where(inside, np.abs(cross), np.minimum(ends, np.inf))
        closer = distance < best
        best = np.where(closer, distance, best)
        signed = np.where(closer, np.where(inside, cross, np.copysign(distance, cross)), signed)
    return signed


def _truth_cross_track(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    mission: FlownMission,
    modes: tuple[ModeSpan, ...],
) -> np.ndarray:
    """The truth's e_p from the reference path flown at each time, in auto only (hold and RTL
    fly paths of their own); NaN before the first start."""
    out = np.full(len(t_s), np.nan)
    bounds = [*mission.starts_s, math.inf]
    for path, t0, t1 in zip(mission.paths, bounds, bounds[1:], strict=False):
        k = (t_s >= t0) & (t_s < t1)
        out[k] = path_cross_track(path, north_m[k], east_m[k])
    if modes:
        auto = np.zeros(len(t_s), bool)
        for span in modes:
            if span.mode == "auto":
                auto |= (t_s >= span.start_s) & (t_s <= span.end_s)
        out[~auto] = np.nan
    return out


def _companion(log_path: FsPath) -> tuple[LogFile, FsPath] | None:
    """The autopilot log ``ppf fly`` wrote beside a SITL log, if it is there and readable."""
    other = log_path.with_name(COMPANION_LOG)
    if other == log_path or not other.is_file():
        return None
    try:
        return open_log(other), other
    except (OSError, ValueError):
        return None


def flight_series(log: LogFile, path: str | FsPath = "log") -> FlightSeries:
    """The figure's series from a SITL log (``/sitl/truth``; the mission and the modes from the
    ``autopilot.mcap`` beside it, when there is one) or an autopilot log (``/autopilot/internals``,
    the GLOBAL_POSITION_INT it received, its mission and modes), read as columns."""
    truth = log.columns(
        topics.SITL_TRUTH, ("t_s", "x_N_m", "y_E_m", "z_D_m", "brake_left", "brake_right", "thrust_N")
    )
    if len(truth):
        t = _column(truth, "t_s")
        north, east = _column(truth, "x_N_m"), _column(truth, "y_E_m")
        mission, modes, source, cross, label = None, (), "", None, ""
        companion = _companion(FsPath(path))
        if companion is not None:
            other, other_path = companion
            modes, source = mode_spans(other), other_path.name
            mission = flown_mission(other, _positions(other))
        if mission is not None and mission.paths:
            cross = _truth_cross_track(t, north, east, mission, modes)
            label = "truth, from the reference path's nearest segment (auto only)"
        elif companion is None:
            label = "no cross-track error: a SITL log has no mission\n"
            label += f"(and there is no {COMPANION_LOG} beside it)"
        else:
            label = f"no cross-track error: no mission flown in {source}"
        return FlightSeries(
            kind="sitl",
            north_m=north,
            east_m=east,
            alt_t_s=t,
            alt_m=-_column(truth, "z_D_m"),
            alt_ref_t_s=None,
            alt_ref_m=None,
            cross_track_t_s=t if cross is not None else None,
            cross_track_m=cross,
            actuator_t_s=t,
            brakes={"left brake": _column(truth, "brake_left"), "right brake": _column(truth, "brake_right")},
            thrust_N=_column(truth, "thrust_N"),
            modes=modes,
            mission=mission,
            cross_track_label=label,
            mission_from=source,
        )
    internals = log.columns(topics.AUTOPILOT_INTERNALS, ("alt_ref_m", "cross_track_m", "delta_a", "thrust_N"))
    positions = _positions(log)
    if not len(internals) and not len(positions.t_s):
        raise ValueError(
            f"{path}: nothing to plot: no {topics.SITL_TRUTH}, {topics.AUTOPILOT_INTERNALS} "
            "or GLOBAL_POSITION_INT records"
        )
    t_int = internals.t_s
    has = bool(len(internals))
    return FlightSeries(
        kind="autopilot",
        north_m=positions.north_m,
        east_m=positions.east_m,
        alt_t_s=positions.t_s,
        alt_m=positions.alt_m,
        alt_ref_t_s=t_int if has else None,
        alt_ref_m=_column(internals, "alt_ref_m") if has else None,
        cross_track_t_s=t_int if has else None,
        cross_track_m=_column(internals, "cross_track_m") if has else None,
        actuator_t_s=t_int,
        brakes={"δa command": _column(internals, "delta_a")} if has else {},
        thrust_N=_column(internals, "thrust_N") if has else None,
        modes=mode_spans(log),
        mission=flown_mission(log, positions),
        cross_track_label="autopilot's, from GPS to the segment it flew"
        if has
        else "no controller internals",
    )


def plot_log(log_path: str | FsPath, out: str | FsPath) -> FsPath:
    """Draw a log's flight into one PNG (track with the mission's reference path, altitude,
    cross-track error, brakes and thrust, the time plots shaded by mode); returns the path
    written."""
    log = open_log(log_path)
    series = flight_series(log, log_path)
    title = f"{FsPath(log_path).name} ({log.source or series.kind})"
    if series.mission_from:
        title += f", mission and modes from {series.mission_from}"
    if not log.complete:
        title += ", cut short"
    return draw_flight(series, FsPath(out), title)


def _arrow(ax, tail_ne: tuple[float, float], head_ne: tuple[float, float], color: str) -> None:
    """An arrowhead at ``head_ne`` pointing from ``tail_ne`` (the way a path goes there)."""
    ax.annotate(
        "", xy=(head_ne[1], head_ne[0]), xytext=(tail_ne[1], tail_ne[0]), gid="direction",
        arrowprops=dict(arrowstyle="-|>", color=color, lw=1.2, mutation_scale=16, shrinkA=0, shrinkB=0),
    )  # fmt: skip


def _draw_track(ax, s: FlightSeries) -> None:
    label = "truth" if s.kind == "sitl" else "GPS (GLOBAL_POSITION_INT)"
    mission = s.mission
    if mission is not None:
        for i, path in enumerate(mission.paths):
            ref = path_points(path)
            ax.plot(ref[:, 1], ref[:, 0], "k--", lw=1.0, zorder=3, gid="reference",
                    label="reference path" if i == 0 else None)  # fmt: skip
            for seg in path.segments:  # each segment's direction, at its middle
                pts = segment_points(seg, 41)
                if len(pts) == 2:  # a line: its two ends
                    (n0, e0), (n1, e1) = pts
                    pts = [(n0 + f * (n1 - n0), e0 + f * (e1 - e0)) for f in (0.45, 0.55)]
                _arrow(ax, pts[len(pts) // 2 - 1], pts[len(pts) // 2], "k")
        if mission.items:
            _, n, e = (np.array(v) for v in zip(*mission.items, strict=True))
            ax.plot(e, n, "kD", ms=5, mfc="white", label="mission items", gid="mission items")
            for k, n_m, e_m in mission.items:
                ax.annotate(str(k), (e_m, n_m), xytext=(5, 5), textcoords="offset points", fontsize=9,
                            gid="item number")  # fmt: skip
    if len(s.north_m):
        ax.plot(s.east_m, s.north_m, lw=1.4, color="tab:blue", label=label)
        finite = np.flatnonzero(np.isfinite(s.north_m) & np.isfinite(s.east_m))
        if len(finite):
            n, e = s.north_m[finite], s.east_m[finite]
            ax.plot(e[:1], n[:1], "o", color="tab:green", ms=7, label="start", gid="start")
            ax.plot(e[-1:], n[-1:], "s", color="tab:red", ms=5, label="end")
            travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])
            for share in (0.05, 0.35, 0.65):  # the direction of flight, from near the start on
                i = min(int(np.searchsorted(travelled, share * travelled[-1])), len(n) - 1)
                j = min(int(np.searchsorted(travelled, travelled[i] + 1.0)), len(n) - 1)  # 1 m on
                if j > i:
                    _arrow(ax, (n[i], e[i]), (n[j], e[j]), "tab:blue")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8, loc="best")
    else:
        _no_data(ax, "no position in this log")
    if mission is None or mission.note:
        note = "no mission in this log" if mission is None else f"reference: {mission.note}"
        ax.text(0.01, 0.01, note, transform=ax.transAxes, fontsize=7, color="gray", va="bottom", wrap=True)
    ax.set_xlabel("east of home / m")
    ax.set_ylabel("north of home / m")
    ax.set_title("horizontal track (north/east of home)")


def _shade_modes(ax, spans: tuple[ModeSpan, ...], legend: bool) -> None:
    """Each mode span a band of its colour behind the curves (labelled on one panel only)."""
    seen: set[str] = set()
    for span in spans:
        first = span.mode not in seen
        seen.add(span.mode)
        ax.axvspan(
            span.start_s, span.end_s, color=MODE_COLORS.get(span.mode, "0.8"), alpha=0.15, lw=0, zorder=0,
            label=f"mode: {span.mode}" if legend and first else None, gid=f"mode {span.mode}",
        )  # fmt: skip


def draw_flight(s: FlightSeries, out: FsPath, title: str) -> FsPath:
    out.parent.mkdir(parents=True, exist_ok=True)
    return _save(flight_figure(s, title), out)


def flight_figure(s: FlightSeries, title: str) -> Figure:
    """The one-page figure of a flight (the caller closes it: :func:`draw_flight` saves it)."""
    label = "truth" if s.kind == "sitl" else "GPS (GLOBAL_POSITION_INT)"
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    (track, altitude), (lateral, actuators) = axes
    _draw_track(track, s)

    _shade_modes(altitude, s.modes, legend=True)
    if len(s.alt_m):
        altitude.plot(s.alt_t_s, s.alt_m, lw=1, label=label)
    if s.alt_ref_m is not None and s.alt_ref_t_s is not None:
        altitude.plot(s.alt_ref_t_s, s.alt_ref_m, "k--", lw=1, label="reference")
    if len(s.alt_m) or s.alt_ref_m is not None:
        altitude.legend(fontsize=8)
    else:
        _no_data(altitude, "no altitude in this log")
    altitude.set_xlabel("time / s")
    altitude.set_ylabel("height above home / m")
    altitude.set_title("altitude" + ("" if s.modes else " (no modes in this log)"))

    _shade_modes(lateral, s.modes, legend=False)
    if s.cross_track_m is not None and s.cross_track_t_s is not None:
        lateral.plot(s.cross_track_t_s, s.cross_track_m, lw=1, color="tab:red", label=s.cross_track_label)
        lateral.axhline(0.0, color="k", lw=0.6)
        lateral.legend(fontsize=8)
    else:
        _no_data(lateral, s.cross_track_label or "no cross-track error in this log")
    lateral.set_xlabel("time / s")
    lateral.set_ylabel("cross-track error e_p / m (+ left of the path)")
    lateral.set_title("lateral error")

    _shade_modes(actuators, s.modes, legend=False)
    for name, values in s.brakes.items():
        actuators.plot(s.actuator_t_s, values, lw=0.8, label=name)
    actuators.set_xlabel("time / s")
    actuators.set_ylabel("brake (0 none, 1 full)" if s.kind == "sitl" else "δa command (−1..1)")
    actuators.set_title("brakes and thrust")
    if s.thrust_N is not None:
        thrust = actuators.twinx()
        thrust.plot(s.actuator_t_s, s.thrust_N, lw=0.8, color="tab:gray", label="thrust")
        thrust.set_ylabel("thrust / N")
        thrust.legend(loc="upper right", fontsize=8)
    if s.brakes:
        actuators.legend(loc="upper left", fontsize=8)
    elif s.thrust_N is None:
        _no_data(actuators, "no actuator data in this log")

    fig.suptitle(title)
    return fig


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="gray")
    ax.set_xticks([])
    ax.set_yticks([])
