"""The Flight tab: link, mode and GPS; position, altitude, heading, speed, wind, brakes and
throttle; the controllers' internals as sparklines; the way to the item being flown; the map."""

from __future__ import annotations

import math

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Label, Sparkline, Static, TabPane

from ..model import INTERNAL_SERIES
from ..session import GcsSession
from .track import Track

SERIES_LABELS = {
    "lat_e1": "ψ e1", "lat_sigma": "ψ σ", "lat_z3": "ψ z3",
    "alt_e1": "h e1", "alt_sigma": "h σ", "alt_z3": "h z3", "xtrack_m": "e_p m",
}  # fmt: skip


def num(value: float | None, fmt: str = ".1f", unit: str = "") -> str:
    """A reading for the screen: ``—`` when there is none."""
    return "—" if value is None or not math.isfinite(value) else f"{value:{fmt}}{unit}"


def to_go(session: GcsSession) -> str:
    """Where the vehicle is going, for the telemetry box: ``  → item 2 340 m 42 s`` flying the
    mission, ``  → home 480 m 60 s`` returning, else the way home, ``  home 480 m 135°``."""
    target, home = session.to_current_item(), session.to_home()
    if target is not None:
        seq, distance, eta = target
        return f"  → item {seq} {distance:.0f} m" + (f" {eta:.0f} s" if math.isfinite(eta) else "")
    if home is None:
        return ""
    distance, bearing, eta = home
    if session.model.mode in ("rtl", "RTL"):
        return f"  → home {distance:.0f} m" + (f" {eta:.0f} s" if math.isfinite(eta) else "")
    return f"  home {distance:.0f} m {bearing:03.0f}°"


def frozen(m, now: float) -> bool:
    """Whether the readings are the last ones heard and nothing newer comes: no heartbeat and no
    position for 3 s. (A replay of a flight faster than real time has its heartbeats seconds of
    sim time apart, but a position every tick: not frozen.)"""
    heard = m.heartbeat_age_s(now)
    return not math.isinf(heard) and not m.connected(now) and m.position_age_s(now) > 3.0


class FlightTab(TabPane):
    def __init__(self) -> None:
        super().__init__("Flight", id="flight")
        self._parts: dict[str, Static | Sparkline | Label] = {}

    def compose(self) -> ComposeResult:
        with Horizontal():
            with Vertical(id="left"):
                yield Static(id="status")
                yield Static(id="telemetry")
                for name in INTERNAL_SERIES:
                    with Horizontal(classes="series"):
                        yield Label(SERIES_LABELS[name])
                        yield Sparkline([], id=f"spark-{name}")
                        yield Label("—", id=f"value-{name}", classes="value")
            yield Track(id="track")

    def _w(self, selector: str):
        """A child, looked up once (a CSS query per redraw adds up)."""
        widget = self._parts.get(selector)
        if widget is None:
            widget = self._parts[selector] = self.query_one(selector)
        return widget

    def show(self, session: GcsSession, now: float) -> None:
        """Redraw from the session at time ``now`` (the caller holds the source's lock)."""
        self._status(session, now)
        self._telemetry(session, now)
        self._w("#track").draw(session)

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
        if not frozen(m, now):
            gps = Text(f"GPS {fix} · {m.satellites} sats", style="green" if m.gps_fix >= 3 else "yellow")
        else:  # what the vehicle last said, not what it has now
            gps = Text(f"GPS {fix} · {m.satellites} sats (last heard)", style="dim")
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
            f"pos  {num(m.lat_deg, '.6f')} {num(m.lon_deg, '.6f')}{stale}",
            f"alt  {num(m.alt_rel_m, '.1f', ' m')} rel · {num(m.alt_amsl_m, '.1f', ' m')} AMSL",
            f"hdg  {num(m.heading_deg, '05.1f', '°')}  gs {num(m.ground_speed_m_s, '.1f', ' m/s')}",
            f"climb {num(m.climb_m_s, '+.2f', ' m/s')}{to_go(session)}",
            f"wind {wind_text}",
            f"brk  L {num(left, '.2f')} R {num(right, '.2f')}  thr {num(m.throttle * 100, '.0f', ' %')}",
        ]
        if frozen(m, now):
            # Every reading is the last one heard. Dimmed, and said in words on the first line
            # (a monochrome terminal shows no dim).
            lines[0] = f"pos  {num(m.lat_deg, '.6f')} {num(m.lon_deg, '.6f')}  (last heard)"
            self._w("#telemetry").update(Text("\n".join(lines), style="dim"))
        else:
            self._w("#telemetry").update("\n".join(lines))
        for name in INTERNAL_SERIES:
            self._w(f"#spark-{name}").data = list(m.history[name])
            value = m.internals.get(name, math.nan)
            self._w(f"#value-{name}").update(num(value, ".3g"))
