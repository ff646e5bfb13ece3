"""The flight computer: ``step(measurement) -> command``, the whole vehicle logic, no I/O.

Owns: the mission (items → a line/arc path from where the vehicle is, and which item is being
flown), guidance, the lateral (brake) and longitudinal (thrust) channels — each a LESO plus the
sliding-mode law or the LADRC baseline —, the mode (idle / auto / hold / rtl), the paper's
"zero inputs for the first 20 s", the reference prefilter, and the vehicle-time failsafes (GPS
loss, altitude floor: :mod:`.failsafe`). It sees only what a flight controller reports (time,
position, velocity, attitude, GPS fix and the position's age) and returns actuator commands;
it knows nothing of the simulator, sockets or clocks, so an in-process experiment and a
MAVLink flight run the same code on the same numbers, failsafes included.

Units: the lateral channel's input is δa ∈ [−1, 1]; the longitudinal channel's input is the
thrust in units of ``thrust_unit_N`` (10 N by default), the interpretation under which the
paper's b0 = 0.12 matches this model's ḧ/T gain (docs/model.md §8: 0.089 per 10 N). Why the
defaults differ from the law as printed (:meth:`FlightConfig.as_printed`) is docs/control.md.

A request the vehicle cannot carry out (a mode without a position, auto without a mission) is
refused with a :class:`~ppf.protocol.results.Refused` that carries its MAV_RESULT.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from ppf.missions.geo import Home
from ppf.missions.geometry import Arc, Line, Path, circle_entry, wrap_pi
from ppf.missions.model import MissionItem, mission_path
from ppf.protocol.modes import Mode
from ppf.protocol.results import Refused
from ppf.protocol.sensors import GPS_FIX_3D
from ppf.protocol.severity import INFO

from . import events as ev
from .channel import channels
from .config import CONTROLLERS, CRAB_SOURCES, LATERAL_FEEDBACKS, ChannelConfig, FlightConfig
from .control import Prefilter, SlidingMode
from .events import text as event
from .failsafe import Failsafes
from .guidance import Guidance, GuidanceOutput

__all__ = [
    "CONTROLLERS",
    "CRAB_SOURCES",
    "LATERAL_FEEDBACKS",
    "NEUTRAL",
    "ChannelConfig",
    "Command",
    "FlightComputer",
    "FlightConfig",
    "Measurement",
    "Mode",
    "hold_path",
]


class Measurement(NamedTuple):  # a NamedTuple: made every tick, 4× cheaper than a frozen dataclass
    """What a flight controller reports: sim or hardware time, position NED from home (m),
    velocity NED (m/s), attitude (roll, pitch, yaw in rad), the GPS fix type (GPS_FIX_TYPE:
    3 = 3D) and how old the position is (s; it is held through a GPS outage)."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    gps_fix: int = GPS_FIX_3D
    position_age_s: float = 0.0

    def finite(self) -> bool:
        values = (self.t_s, *self.position_ned_m, *self.velocity_ned_m_s, *self.attitude_rad)
        return all(map(math.isfinite, values))


class Command(NamedTuple):
    """Actuator command: brake deflections in [0, 1] and thrust in N."""

    delta_left: float
    delta_right: float
    thrust_N: float

    @property
    def delta_a(self) -> float:
        return self.delta_right - self.delta_left


NEUTRAL = Command(0.0, 0.0, 0.0)


def hold_path(
    position_ned_m: Sequence[float], velocity_ned_m_s: Sequence[float], radius_m: float, alt_m: float
) -> Path:
    """What HOLD flies from here: a clockwise loiter of ``radius_m`` through the position,
    entered along the course of the velocity, at ``alt_m``."""
    n, e = position_ned_m[0], position_ned_m[1]
    course = math.atan2(velocity_ned_m_s[1], velocity_ned_m_s[0])
    r = radius_m
    center = (n + r * math.cos(course + math.pi / 2), e + r * math.sin(course + math.pi / 2))
    start_bearing = math.atan2(e - center[1], n - center[0])
    return Path((Arc(center, r, start_bearing, math.inf, alt_m, alt_m),))


class FlightComputer:
    """Mission, guidance, both channels, modes and failsafes. ``step`` is called at
    ``config.control_rate_hz`` with each measurement; it returns the actuator command."""

    def __init__(self, config: FlightConfig | None = None, path: Path | None = None) -> None:
        self.config = config or FlightConfig()
        self.path = path
        self.mode = Mode.AUTO if path is not None else Mode.IDLE
        self.events: list[tuple[float, int, str]] = []  # (t_s, MAV_SEVERITY, text), see pop_events
        self.failsafes = Failsafes()
        # The mission: the item each path segment belongs to, the item being flown, the items
        # reached since the caller last asked (pop_reached), and whether the last one was.
        self.owners: tuple[int, ...] = ()
        self.mission_item = 0
        self.mission_done = False
        self._reached: list[int] = []
        self._restart(path)

    def _restart(self, path: Path | None) -> None:
        """Everything that starts afresh with the vehicle's clock: channels, prefilter, guidance."""
        c = self.config
        self.lateral, self.longitudinal = channels(c)
        self.prefilter = Prefilter(c.prefilter_omega, 1.0, c.prefilter_rate_max_m_s)
        self.guidance = Guidance(path, c.k_e_m) if path is not None else None
        self.t0_s: float | None = None
        self.control_started = False
        self.last_guidance: GuidanceOutput | None = None
        self.alt_target_m: float | None = None
        self._xi_lat: float | None = None
        self._crab = 0.0
        self._crab_rate = 0.0
        self.wind_ne_m_s = (0.0, 0.0)  # low-passed v_ground − V_a·(cos ψ, sin ψ)
        self._gps_time_ms: int | None = None  # when the position used last was sampled
        self._gps_ticks = 0  # control ticks since then
        self.alt_ref = (math.nan, 0.0, 0.0)
        self._own_guidance: Guidance | None = None  # HOLD's or RTL's path, made as the mode began
        self.command = NEUTRAL  # the last command given
        self._failsafe_active = False  # a failsafe, not the controllers, gave the last command

    def reboot(self) -> None:
        """The vehicle's clock went back (it rebooted): the controllers start afresh from its
        next measurement; the mission, the item being flown, the mode and a hold's or RTL's
        loiter stay (auto only if there is a path to fly), and so do the failsafes, on the new
        clock (a GPS lost before the reboot is said to be back when it is)."""
        mode, own = self.mode, self._own_guidance
        self._restart(self.path)
        self._own_guidance = own
        self.failsafes.clock_restarted()
        self.mode = mode if (mode is not Mode.AUTO or self.path is not None) else Mode.IDLE

    def restart_start_delay(self) -> None:
        """The start-up delay (``startup_delay_s``, zero inputs) counts from the next measurement
        instead of the first one: the autopilot calls this when the vehicle is first armed, so a
        mission started long after boot still gets its delay, and one started at once is not
        flown uncontrolled for the time left over from boot."""
        self.t0_s = None

    def pop_events(self) -> list[tuple[float, int, str]]:
        """What happened since the last call: (t_s, MAV_SEVERITY, text)."""
        events = self.events + [(math.nan, sev, text) for sev, text in self.failsafes.events]
        self.events, self.failsafes.events = [], []
        return events

    def pop_reached(self) -> list[int]:
        """The mission items reached since the last call, in order."""
        reached, self._reached = self._reached, []
        return reached

    # ---- live reconfiguration (MAVLink parameters) ----------------------------------------------

    def restart_channels(self, applied: Command) -> None:
        """After a failsafe took over: observers restart from the next measurement, the laws
        from rest, and the rate limits from what the failsafe applied."""
        lateral, longitudinal = channels(self.config)
        lateral.u_applied = lateral.u_effective = applied.delta_a
        unit = self.config.thrust_unit_N
        longitudinal.u_applied = longitudinal.u_effective = applied.thrust_N / unit
        self.lateral, self.longitudinal = lateral, longitudinal
        self._xi_lat = None

    def reconfigure(self, config: FlightConfig) -> None:
        """Apply new settings in flight: the observers keep their estimates, the laws their
        state where the law type is unchanged, the prefilter its reference, guidance its
        segment. The control rate cannot change in flight."""
        if config.control_rate_hz != self.config.control_rate_hz:
            raise ValueError("control_rate_hz: cannot change in flight")
        lateral, longitudinal = channels(config)
        for new, old in ((lateral, self.lateral), (longitudinal, self.longitudinal)):
            new.leso.z1, new.leso.z2, new.leso.z3 = old.leso.z1, old.leso.z2, old.leso.z3
            new.u_applied, new.u_effective, new.started = old.u_applied, old.u_effective, old.started
            if isinstance(new.law, SlidingMode) and isinstance(old.law, SlidingMode):
                new.law.integral, new.law.sigma = old.law.integral, old.law.sigma
        prefilter = Prefilter(config.prefilter_omega, 1.0, config.prefilter_rate_max_m_s)
        old = self.prefilter
        prefilter.r, prefilter.r_dot, prefilter.r_ddot = old.r, old.r_dot, old.r_ddot
        for g in (self.guidance, self._own_guidance):
            if g is not None:
                g.k_e_m = config.k_e_m
        self.config, self.lateral, self.longitudinal, self.prefilter = (
            config,
            lateral,
            longitudinal,
            prefilter,
        )

    # ---- mode and mission changes ---------------------------------------------------------------

    def set_mission(self, path: Path | None, owners: Sequence[int] = ()) -> None:
        """Fly ``path`` in auto (None: no mission); ``owners`` gives each segment's mission item."""
        self.path = path
        self.owners = tuple(owners)
        self.guidance = Guidance(path, self.config.k_e_m) if path is not None else None

    def start_mission(self, items: Sequence[MissionItem], home: Home, first: int, m: Measurement) -> None:
        """Fly ``items`` from item ``first``, as a path from where the vehicle is (``m``).
        :class:`~ppf.missions.model.MissionError` if they cannot be flown from here."""
        path, owners = mission_path(items[first:], home, start_ne=m.position_ned_m[:2])
        self.set_mission(path, tuple(first + i for i in owners))
        self.mission_item, self.mission_done, self._reached = first, False, []
        self.last_guidance = None  # the old mission's: its end must not end this one
        self.set_mode(Mode.AUTO, m)
        self.events.append((m.t_s, INFO, f"mission started at item {first}"))

    def set_mode(self, mode: Mode, measurement: Measurement | None = None) -> None:
        """Switch mode; HOLD and RTL need the current measurement to place their path.
        :class:`Refused` (TEMPORARILY_REJECTED) if the mode cannot begin yet."""
        if mode is Mode.AUTO and self.guidance is None:
            raise Refused("no mission loaded")
        if mode in (Mode.HOLD, Mode.RTL):
            if measurement is None:
                raise Refused(f"{mode.value}: needs the current position")
            path = self._hold_here(measurement) if mode is Mode.HOLD else self._return_home(measurement)
            self._own_guidance = Guidance(path, self.config.k_e_m)
        self.mode = mode

    def _hold_here(self, m: Measurement) -> Path:
        """A clockwise loiter through the current position, entered along the current course."""
        alt = self.alt_target_m if self.alt_target_m is not None else -m.position_ned_m[2]
        return hold_path(m.position_ned_m, m.velocity_ned_m_s, self.config.hold_radius_m, alt)

    def _return_home(self, m: Measurement) -> Path:
        """A line to the nearest point of a clockwise loiter about home (the local origin), at
        ``rtl_alt_m`` (or the height measured now), then that loiter for ever."""
        here = (m.position_ned_m[0], m.position_ned_m[1])
        alt = -m.position_ned_m[2]  # not the last reference: after a failsafe or idle, it is stale
        rtl_alt = self.config.rtl_alt_m or alt
        circle = circle_entry((0.0, 0.0), self.config.hold_radius_m, True, rtl_alt, from_ne=here)
        if math.hypot(circle.start_ne[0] - here[0], circle.start_ne[1] - here[1]) < 1.0:
            return Path((circle,))  # already on the circle
        return Path((Line(here, circle.start_ne, alt, rtl_alt), circle))

    # ---- the control step -----------------------------------------------------------------------

    def step(self, m: Measurement) -> Command:
        """The command for this tick: the controllers', or a failsafe's while one is active."""
        finite = m.finite()
        flying = self.control_started and self.mode is not Mode.IDLE
        if not flying or not math.isfinite(m.t_s):  # no failsafe to judge (without a time: neutral)
            self.command = command = self._control(m, finite)
            self._progress()
            return command
        cfg, fs = self.config, self.failsafes
        age_s = m.position_age_s
        t_ms, age_ms = round(m.t_s * 1000.0), round(age_s * 1000.0) if math.isfinite(age_s) else math.inf
        if not fs.gps_ok(cfg, t_ms, m.gps_fix, age_ms, finite):
            command = Command(0.0, 0.0, min(cfg.thrust_max_N, max(0.0, cfg.fs_level_thrust_N)))
            self._failsafe_active = True
        else:
            if self._failsafe_active:  # back from a failsafe: the controllers start afresh
                self.restart_channels(self.command)
                self._failsafe_active = False
            command = self._control(m, finite)
        if cfg.fs_alt_floor_m > 0 and fs.below(cfg, -m.position_ned_m[2]):
            command = Command(0.0, 0.0, cfg.thrust_max_N)
            self._failsafe_active = True
        self.command = command
        self._progress()
        return command

    def _progress(self) -> None:
        """The mission item being flown follows guidance's segment; items passed are reached."""
        g = self.last_guidance
        if g is None or not self.owners:
            return
        item = self.owners[min(g.segment, len(self.owners) - 1)]
        if item > self.mission_item and self.mode is Mode.AUTO:
            self._reached += range(self.mission_item, item)
            self.mission_item = item
        if g.finished and not self.mission_done:  # the last item is reached; the computer holds
            self.mission_done = True
            self._reached.append(self.owners[-1])

    def _control(self, m: Measurement, finite: bool) -> Command:
        c = self.config
        if not finite:
            self.events.append((m.t_s, *event(ev.NOT_FINITE, c)))
            return NEUTRAL
        if self.t0_s is None:
            self.t0_s = m.t_s
        vn, ve, _ = m.velocity_ned_m_s
        fresh = self._position_fresh(m)
        xi_lat = self._lateral_measurement(m, fresh)
        if fresh:
            self._estimate_wind(m)
        self.lateral.observe(xi_lat)
        self.longitudinal.observe(-m.position_ned_m[2], fresh)
        # Between GPS samples the altitude is the observer's prediction (a new sample: measured).
        h = -m.position_ned_m[2] if fresh else self.longitudinal.leso.z1

        active = self.mode is not Mode.IDLE and m.t_s - self.t0_s >= c.startup_delay_s - 1e-9
        if not active:
            self.lateral.idle()
            self.longitudinal.idle()
            return NEUTRAL
        guidance = self.guidance if self.mode is Mode.AUTO else self._own_guidance
        if guidance is None:  # the mission was cleared while flying it
            self.events.append((m.t_s, *event(ev.NO_MISSION, c)))
            self.mode = Mode.IDLE
            self.lateral.idle()
            self.longitudinal.idle()
            return NEUTRAL
        n, e = m.position_ned_m[0], m.position_ned_m[1]
        age_s = m.position_age_s
        if 0.0 < age_s < math.inf:  # a position from an earlier GPS sample: dead-reckoned to now
            n, e = n + vn * age_s, e + ve * age_s
        g = guidance.step(n, e, vn, ve)
        self.last_guidance = g
        if g.switched:
            self.events.append((m.t_s, *event(ev.SEGMENT_STARTED, c, g.segment)))
        if g.finished and self.mode is Mode.AUTO:
            self.events.append((m.t_s, *event(ev.MISSION_COMPLETE, c)))
            self.set_mode(Mode.HOLD, m)
        if not self.control_started:
            # Reference prefilter starts from the measured state when control begins.
            self.prefilter.reset(h, self.longitudinal.leso.z2)
            self.control_started = True
            self.events.append((m.t_s, *event(ev.CONTROL_ACTIVE, c)))
        self.alt_target_m = g.alt_ref_m

        # Lateral: course (or crab-compensated heading) toward ψ_d.
        course_cmd = g.course_cmd_rad
        rate_cmd = g.course_cmd_rate_rad_s
        if c.lateral_feedback == "heading" and c.crab_compensation:
            crab, crab_rate = (
                (self._crab, self._crab_rate) if c.crab_source == "measured" else self._wind_crab(g)
            )
            course_cmd -= crab
            if c.crab_rate_compensation:
                # The observer's z2 is a heading rate: compare it with the heading reference's rate
                # (course rate − crab rate), not the course rate, which differ on a circle in wind.
                rate_cmd -= crab_rate
        e1_lat = wrap_pi(xi_lat - course_cmd)
        delta_a = self.lateral.control(xi_lat, e1_lat, rate_cmd, 0.0)

        # Longitudinal: altitude toward the prefiltered reference.
        h_d, h_d_dot, h_d_ddot = self.prefilter.step(g.alt_ref_m, c.dt_s)
        self.alt_ref = (h_d, h_d_dot, h_d_ddot)
        u_thrust = self.longitudinal.control(h, h - h_d, h_d_dot, h_d_ddot)

        return Command(max(-delta_a, 0.0), max(delta_a, 0.0), u_thrust * c.thrust_unit_N)

    def _wind_crab(self, g: GuidanceOutput) -> tuple[float, float]:
        """Crab angle (rad) and its rate for the commanded course, from the wind triangle:
        heading = course − asin(W⊥ / V_a), W⊥ the estimated wind to the right of the course."""
        chi = g.course_cmd_rad
        wn, we = self.wind_ne_m_s
        va = self.config.airspeed_m_s
        w_right = -wn * math.sin(chi) + we * math.cos(chi)
        w_along = wn * math.cos(chi) + we * math.sin(chi)
        crab = math.asin(max(-0.9, min(0.9, w_right / va)))  # |crab| ≤ 64°: beyond, no course is held
        return crab, -w_along * g.course_cmd_rate_rad_s / (va * math.cos(crab))

    def _position_fresh(self, m: Measurement) -> bool:
        """Whether the measurement's position and velocity are a new GPS sample (the first one
        is; with a GPS as fast as the control loop, every one is)."""
        self._gps_ticks += 1
        age_s = m.position_age_s
        if not math.isfinite(age_s):
            return True
        sampled_ms = round((m.t_s - age_s) * 1000.0)
        if sampled_ms == self._gps_time_ms:
            return False
        self._gps_time_ms = sampled_ms
        return True

    def _estimate_wind(self, m: Measurement) -> None:
        """Low-pass the wind triangle's wind with a new GPS velocity (over the ticks since the
        last one)."""
        vn, ve, _ = m.velocity_ned_m_s
        yaw = m.attitude_rad[2]
        va = self.config.airspeed_m_s
        interval_s, self._gps_ticks = self._gps_ticks * self.config.dt_s, 0
        a = min(1.0, interval_s / self.config.wind_filter_s)
        wn, we = self.wind_ne_m_s
        self.wind_ne_m_s = (
            wn + a * (vn - va * math.cos(yaw) - wn),
            we + a * (ve - va * math.sin(yaw) - we),
        )

    def _lateral_measurement(self, m: Measurement, fresh: bool = True) -> float:
        """ξ1 of the lateral channel, unwrapped so the observer sees a continuous angle. The
        measured crab (course − heading) is taken only from a new GPS sample, when course and
        heading are of the same instant; it is held in between."""
        vn, ve, _ = m.velocity_ned_m_s
        course = math.atan2(ve, vn)
        yaw = m.attitude_rad[2]
        if self.config.lateral_feedback == "course":
            raw = course
        elif not fresh:
            raw = yaw
        else:
            raw = yaw
            alpha = (
                1.0
                if self.config.crab_filter_s <= 0
                else min(1.0, self.config.dt_s / self.config.crab_filter_s)
            )
            previous = self._crab
            self._crab += alpha * (wrap_pi(course - yaw) - self._crab)
            if self._xi_lat is not None:  # filtered derivative of the crab angle, over the GPS interval
                interval_s = max(1, self._gps_ticks) * self.config.dt_s
                beta = min(1.0, interval_s / self.config.crab_rate_filter_s)
                rate = wrap_pi(self._crab - previous) / interval_s
                self._crab_rate += beta * (rate - self._crab_rate)
        if self._xi_lat is None:
            self._xi_lat = raw
        else:
            self._xi_lat += wrap_pi(raw - self._xi_lat)
        return self._xi_lat

    def own_loiter(self) -> Arc | None:
        """The circle HOLD or RTL flies (its path's last segment: centre, radius, height above
        home), for the ground station; None in the other modes."""
        own = self._own_guidance
        if self.mode not in (Mode.HOLD, Mode.RTL) or own is None:
            return None
        last = own.path.segments[-1]
        return last if isinstance(last, Arc) else None

    def internals(self) -> dict[str, float]:
        """Controller internals for telemetry: e1, σ, z3 and the commands per channel."""
        lat, lon = self.lateral, self.longitudinal
        g = self.last_guidance
        return {
            "lat_e1": lat.e1,
            "lat_sigma": lat.law.sigma,
            "lat_z3": lat.leso.z3,
            "delta_a": lat.u_applied,
            "alt_e1": lon.e1,
            "alt_sigma": lon.law.sigma,
            "alt_z3": lon.leso.z3,
            "thrust_N": lon.u_applied * self.config.thrust_unit_N,
            "cross_track_m": g.cross_track_m if g else math.nan,
            "alt_ref_m": self.alt_ref[0],
            "crab_rad": self._crab,
            "wind_n_m_s": self.wind_ne_m_s[0],
            "wind_e_m_s": self.wind_ne_m_s[1],
        }
