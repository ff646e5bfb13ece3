"""The Flight tab: the alert line (the worst WARNING-or-worse message not yet acknowledged);
link, mode and GPS; the HUD (roll, pitch, heading, ground speed, climb, height above home, the
way home, flight time, the way to the item being flown), position, wind, brakes and throttle;
the controllers' internals as sparklines with their units and range; the map."""

from __future__ import annotations

import math

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Label, Sparkline, Static, TabPane

from ..model import INTERNAL_SERIES
from ..session import RTL_MODES, GcsSession
from .track import Track

DEG = math.degrees(1.0)
SERIES = {  # NAMED_VALUE_FLOAT name: (label with the unit shown, factor from the wire's SI unit)
    "lat_e1": ("hdg err°", DEG),  # ψ − ψ_d, rad
    "lat_sigma": ("hdg σ°/s", DEG),  # the heading manifold σ = c0 e1 + ϵ2 + ∫, rad/s
    "lat_z3": ("hdg d°/s²", DEG),  # the LESO's total disturbance z3, rad/s²
    "alt_e1": ("alt err m", 1.0),  # h − h_d
    "alt_sigma": ("alt σ m/s", 1.0),
    "alt_z3": ("alt d m/s²", 1.0),
    "xtrack_m": ("xtrack m", 1.0),  # the cross-track error e_p the guidance steers out
}
SEVERITY_WORDS = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING"}


def num(value: float | None, fmt: str = ".1f", unit: str = "") -> str:
    """A reading for the screen: ``—`` when there is none."""
    return "—" if value is None or not math.isfinite(value) else f"{value:{fmt}}{unit}"


def to_go(session: GcsSession) -> str:
    """Where the vehicle is going, for the HUD: ``→ item 2 340 m 42 s`` flying the mission,
    ``→ home 480 m 60 s`` returning, ``→ — (hold)`` otherwise (the HUD's home line has the way
    home in every mode)."""
    target, home = session.to_current_item(), session.to_home()
    if target is not None:
        seq, distance, eta = target
        return f"→ item {seq} {distance:.0f} m" + (f" {eta:.0f} s" if math.isfinite(eta) else "")
    if home is not None and session.model.mode in RTL_MODES:
        distance, _, eta = home
        return f"→ home {distance:.0f} m" + (f" {eta:.0f} s" if math.isfinite(eta) else "")
    return f"→ — ({session.model.mode})"


def now_and_peak(now: float, values: list[float]) -> str:
    """A sparkline's figures: the value now and the largest magnitude in its window (the scale
    it swings within), with the decimals the peak needs: ``-16 ±30``, ``-0.38 ±0.61``, at most
    13 characters (``-0.004 ±0.009``) so the column never cuts one."""
    peak = max((abs(v) for v in values), default=math.nan)
    if not math.isfinite(now) or not math.isfinite(peak):
        return "—"
    decimals = 0 if peak >= 10.0 or peak == 0.0 else (1 if peak >= 1.0 else (2 if peak >= 0.01 else 3))
    shown = round(now, decimals) + 0.0  # -0.0 + 0.0 is 0.0: "+0", never "-0"
    return f"{shown:+.{decimals}f} ±{peak:.{decimals}f}"


def clock(seconds: float) -> str:
    """``mm:ss``, or ``h:mm:ss`` from an hour."""
    whole = int(seconds)
    h, rest = divmod(whole, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60:02d}:{rest % 60:02d}"


def alert_line(session: GcsSession, now: float) -> Text:
    """The alert line: ``CRITICAL 12 s ago vehicle lost … (+2 more) · a acknowledge``."""
    alert = session.alert()
    if alert is None:
        return Text("no alerts", style="dim")
    msg, count = alert
    style = "bold red" if msg.severity <= 2 else ("red" if msg.severity == 3 else "yellow")
    line = Text()
    line.append(f" {SEVERITY_WORDS.get(msg.severity, msg.severity_name)} ", f"{style} reverse")
    line.append(f" {max(0.0, now - msg.t_s):.0f} s ago  ", "dim")
    line.append(msg.text, style)
    if count > 1:
        line.append(f"  (+{count - 1} more in Messages)")
    line.append("  · a acknowledge", "dim")
    return line


def frozen(m, now: float) -> bool:
    """Whether the readings are the last ones heard and nothing newer comes: no heartbeat and no
    position for 3 s. (A replay of a flight faster than real time has its heartbeats seconds of
    sim time apart, but a position every tick: not frozen.)"""
    heard = m.heartbeat_age_s(now)
    return not math.isinf(heard) and not m.connected(now) and m.position_age_s(now) > 3.0


class FlightTab(TabPane):
    def __init__(self) -> None:
        super().__init__("1 Flight", id="flight")
        self._parts: dict[str, Static | Sparkline | Label] = {}

    def compose(self) -> ComposeResult:
        yield Static(id="alert")
        with Horizontal(id="flight-body"):
            with Vertical(id="left"):
                yield Static(id="status")
                yield Static(id="telemetry")
                with Vertical(id="series"):
                    for name in INTERNAL_SERIES:
                        with Horizontal(classes="series"):
                            yield Label(SERIES[name][0])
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
        self._w("#alert").update(alert_line(session, now))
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
        if frozen(m, now):  # said in words (a monochrome terminal shows no dim)
            stale = "  (last heard)"
        home = session.to_home()
        home_text = "home —" if home is None else f"home {home[0]:.0f} m {home[1]:03.0f}°"
        lines = [
            f"roll {num(m.roll_deg, '+.1f', '°')}  pitch {num(m.pitch_deg, '+.1f', '°')}"
            f"  hdg {num(m.heading_deg, '03.0f', '°')}",
            f"gs {num(m.ground_speed_m_s, '.1f', ' m/s')}  climb {num(m.climb_m_s, '+.2f', ' m/s')}",
            f"height {num(m.alt_rel_m, '.1f', ' m')} · {num(m.alt_amsl_m, '.0f', ' m')} AMSL",
            f"{home_text} · flight {clock(m.flight_time_s(now))}",
            to_go(session),
            f"pos {num(m.lat_deg, '.6f')} {num(m.lon_deg, '.6f')}{stale}",
            f"wind {wind_text}",
            f"brk L {num(left, '.2f')} R {num(right, '.2f')}  thr {num(m.throttle * 100, '.0f', ' %')}",
        ]
        text = "\n".join(lines)
        self._w("#telemetry").update(Text(text, style="dim" if frozen(m, now) else ""))
        for name in INTERNAL_SERIES:
            factor = SERIES[name][1]
            values = [v * factor for v in m.history[name]]
            self._w(f"#spark-{name}").data = values
            now_value = m.internals.get(name, math.nan) * factor
            self._w(f"#value-{name}").update(now_and_peak(now_value, values))
