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

from dataclasses import dataclass
from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ppf.missions.geo import Home
from ppf.missions.geometry import Path, segment_points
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
    a1.set_ylim(-25, 25)
    a2.set_ylabel("brake δa")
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
    a1.set_ylim(-25, 25)
    a2.set_ylabel("altitude error / m")
    a2.set_xlabel("time / s")
    a1.legend()
    a1.set_title("Monte-Carlo envelope over payload mass")
    return _save(fig, out / "monte-carlo_envelope.png")


def _save(fig, file: FsPath) -> FsPath:
    try:
        fig.tight_layout()
        fig.savefig(file, dpi=110)
    finally:
        plt.close(fig)  # a figure that failed to save must not stay in pyplot's memory
    return file


# ---- one log's flight --------------------------------------------------------------------------


@dataclass(frozen=True)
class FlightSeries:
    """What the figure draws, in SI units against log time in seconds. Optional series are None
    when the log does not have them."""

    kind: str  # "sitl" (truth) or "autopilot" (what it measured and commanded)
    north_m: np.ndarray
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


def _column(columns: Columns, key: str) -> np.ndarray:
    # JSON null (a NaN when logged, or not yet defined) is NaN: matplotlib leaves a gap.
    values = columns.get(key)
    return np.full(len(columns), np.nan) if values is None else np.asarray(values, dtype=float)


def flight_series(log: LogFile, path: str | FsPath = "log") -> FlightSeries:
    """The figure's series from a SITL log (``/sitl/truth``) or an autopilot log
    (``/autopilot/internals`` and the GLOBAL_POSITION_INT it received), read as columns."""
    truth = log.columns(
        topics.SITL_TRUTH, ("t_s", "x_N_m", "y_E_m", "z_D_m", "brake_left", "brake_right", "thrust_N")
    )
    if len(truth):
        t = _column(truth, "t_s")
        return FlightSeries(
            kind="sitl",
            north_m=_column(truth, "x_N_m"),
            east_m=_column(truth, "y_E_m"),
            alt_t_s=t,
            alt_m=-_column(truth, "z_D_m"),
            alt_ref_t_s=None,
            alt_ref_m=None,
            cross_track_t_s=None,
            cross_track_m=None,
            actuator_t_s=t,
            brakes={"left brake": _column(truth, "brake_left"), "right brake": _column(truth, "brake_right")},
            thrust_N=_column(truth, "thrust_N"),
        )
    internals = log.columns(topics.AUTOPILOT_INTERNALS, ("alt_ref_m", "cross_track_m", "delta_a", "thrust_N"))
    positions = log.columns(POSITION_TOPIC, ("lat", "lon", "alt", "relative_alt"))
    if not len(internals) and not len(positions):
        raise ValueError(
            f"{path}: nothing to plot: no {topics.SITL_TRUTH}, {topics.AUTOPILOT_INTERNALS} "
            "or GLOBAL_POSITION_INT records"
        )
    north, east, alt = [], [], []
    if len(positions):
        homes = log.columns(HOME_TOPIC, ("latitude", "longitude", "altitude"))
        if len(homes):
            home = Home(homes["latitude"][0] / 1e7, homes["longitude"][0] / 1e7, homes["altitude"][0] / 1e3)
        else:
            home = Home(positions["lat"][0] / 1e7, positions["lon"][0] / 1e7, positions["alt"][0] / 1e3)
        lat, lon, alt_amsl = (positions[k] / s for k, s in (("lat", 1e7), ("lon", 1e7), ("alt", 1e3)))
        for lat_deg, lon_deg, alt_m in zip(lat.tolist(), lon.tolist(), alt_amsl.tolist(), strict=True):
            n_m, e_m, _ = home.to_local(lat_deg, lon_deg, alt_m)
            north.append(n_m)
            east.append(e_m)
        alt = positions["relative_alt"] / 1e3
    t_int = internals.t_s
    has = bool(len(internals))
    return FlightSeries(
        kind="autopilot",
        north_m=np.array(north),
        east_m=np.array(east),
        alt_t_s=positions.t_s,
        alt_m=np.asarray(alt, dtype=float),
        alt_ref_t_s=t_int if has else None,
        alt_ref_m=_column(internals, "alt_ref_m") if has else None,
        cross_track_t_s=t_int if has else None,
        cross_track_m=_column(internals, "cross_track_m") if has else None,
        actuator_t_s=t_int,
        brakes={"δa command": _column(internals, "delta_a")} if has else {},
        thrust_N=_column(internals, "thrust_N") if has else None,
    )


def plot_log(log_path: str | FsPath, out: str | FsPath) -> FsPath:
    """Draw a log's flight into one PNG (track, altitude, cross-track error, brakes and
    thrust); returns the path written."""
    log = open_log(log_path)
    series = flight_series(log, log_path)
    title = f"{FsPath(log_path).name} ({log.source or series.kind})"
    if not log.complete:
        title += ", cut short"
    return draw_flight(series, FsPath(out), title)


def draw_flight(s: FlightSeries, out: FsPath, title: str) -> FsPath:
    label = "truth" if s.kind == "sitl" else "GPS (GLOBAL_POSITION_INT)"
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    (track, altitude), (lateral, actuators) = axes
    if len(s.north_m):
        track.plot(s.east_m, s.north_m, lw=1, label=label)
        track.plot(s.east_m[:1], s.north_m[:1], "go", ms=5, label="start")
        track.set_aspect("equal", adjustable="datalim")
        track.legend(fontsize=8)
    else:
        _no_data(track, "no position in this log")
    track.set_xlabel("East / m")
    track.set_ylabel("North / m")
    track.set_title("horizontal track")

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
    altitude.set_title("altitude")

    if s.cross_track_m is not None and s.cross_track_t_s is not None:
        lateral.plot(s.cross_track_t_s, s.cross_track_m, lw=1, color="tab:red")
        lateral.axhline(0.0, color="k", lw=0.6)
    else:
        _no_data(lateral, "no cross-track error in a SITL log\n(the mission is the autopilot's)")
    lateral.set_xlabel("time / s")
    lateral.set_ylabel("cross-track error e_p / m")
    lateral.set_title("lateral error")

    for name, values in s.brakes.items():
        actuators.plot(s.actuator_t_s, values, lw=0.8, label=name)
    actuators.set_xlabel("time / s")
    actuators.set_ylabel("brake")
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
    out.parent.mkdir(parents=True, exist_ok=True)
    return _save(fig, out)


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="gray")
    ax.set_xticks([])
    ax.set_yticks([])
