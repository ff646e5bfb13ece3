"""The flight computer: ``step(measurement) -> command``, the one object every front end wraps.

Owns: guidance, the lateral (brake) and longitudinal (thrust) channels — each a LESO plus the
sliding-mode law or the LADRC baseline — the mode (idle / auto / hold / rtl), the paper's "zero
inputs for the first 20 s", and the reference prefilter. It sees only what a flight
controller sends (time, position, velocity, attitude) and returns actuator commands; it
knows nothing of the simulator, sockets or clocks, so an in-process experiment and a
MAVLink flight run the same code on the same numbers.

Units: the lateral channel's input is δa ∈ [−1, 1]; the longitudinal channel's input is the
thrust in units of ``thrust_unit_N`` (10 N by default), the interpretation under which the
paper's b0 = 0.12 matches this model's ḧ/T gain (model.md §8: 0.089 per 10 N).

Why the defaults differ from the law as printed (:meth:`FlightConfig.as_printed`), from
closed-loop runs on the 8-DOF model:
- The plant's response to the input lags (thrust: the payload must pitch before the climb
  rate changes, ḧ peaks ~1 s after a step; brake: the canopy must roll and yaw first). A LESO
  built on ξ̈ = b0 u + ξ3 books the missing response as disturbance, and −z3/b0 in the law then
  cancels the input: positive feedback around a lag, a 0.3 Hz thrust limit cycle between 0
  and T_max. The altitude observer is therefore fed the applied input through a first-order
  model of that lag (``input_lag_s``), which keeps z3 a true disturbance estimate; the
  heading observer, at the tuning protocol's ω_o = 2.5 rad/s, needs none.
- The relay integral ∫k_s sgn(e1) limit-cycles against the same lag; ``boundary_layer_e1``
  makes it a linear integral within ±φ_e of the reference (k_s and the sgn(σ) term unchanged).
- −β2 ε1 in eq. 12 cancels the observer's correction of z2 (``law="no_beta2"`` drops it).
- The commands respect the actuators' rate limits, so the observer's input is what the
  servos really deliver.
- Course over ground as ξ1 destabilises the heading loop (the course lags the heading by the
  payload's lateral pendulum); heading feedback with the crab angle added to the error keeps
  the fast loop on the heading and the tracking on course. The crab is either measured
  (course − heading) or taken from the wind triangle of a low-passed wind estimate
  (``crab_source``); the tuning protocol picks the measured one, which sees a wind step at
  once, while the wind triangle (with its rate) tracks a steady wind on a circle better.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum

from ppf.missions.geometry import Arc, Line, Path, circle_entry, wrap_pi

from .control import Ladrc, LadrcGains, Leso, Prefilter, SlidingMode, SmcGains
from .guidance import Guidance, GuidanceOutput

CONTROLLERS = ("smc", "ladrc")
LATERAL_FEEDBACKS = ("course", "heading")
CRAB_SOURCES = ("measured", "wind")


class Mode(str, Enum):
    IDLE = "idle"  # zero inputs, observers running
    AUTO = "auto"  # fly the mission
    HOLD = "hold"  # loiter about the current point
    RTL = "rtl"  # return to launch: a line to home, then loiter about it


@dataclass(frozen=True)
class ChannelConfig:
    omega_o: float  # LESO bandwidth (rad/s)
    b0: float  # nominal input gain
    smc: SmcGains
    ladrc: LadrcGains
    input_lag_s: float = 0.0  # first-order lag of the plant's response to u, modelled in the LESO


@dataclass(frozen=True)
class FlightConfig:
    """Every tunable of the flight computer (the MAVLink parameters map onto these)."""

    control_rate_hz: float = 50.0
    startup_delay_s: float = 20.0  # the paper: zero inputs for the first 20 s
    controller: str = "smc"
    # Lateral channel: ξ1 = payload heading (attitude) or course over ground (GPS velocity).
    # Observer settings and LADRC's ω_c in both channels: the choice of the tuning protocol
    # (`ppf experiment tune`, experiments/tuning.py); the SMC gains are Table 2, unchanged.
    lateral: ChannelConfig = field(
        default_factory=lambda: ChannelConfig(
            omega_o=2.5,
            b0=0.8,
            smc=SmcGains(c0=1.9, k1=0.1, k2=0.05, ks=0.02, boundary_layer_e1=0.1),
            ladrc=LadrcGains(omega_c=1.0),
            input_lag_s=0.0,
        )
    )
    lateral_feedback: str = "heading"
    crab_compensation: bool = True
    # "measured": the crab is course − heading as measured (filtered by crab_filter_s);
    # "wind": the wind triangle for the commanded course, from a low-passed wind estimate.
    crab_source: str = "measured"
    crab_filter_s: float = 0.0  # 0: the measured crab is used unfiltered
    airspeed_m_s: float = 7.9  # nominal horizontal airspeed (level-flight trim) for the wind triangle
    wind_filter_s: float = 10.0  # time constant of the wind estimate
    crab_rate_compensation: bool = False
    crab_rate_filter_s: float = 2.0  # time constant of the crab-rate estimate
    k_e_m: float = 20.0
    # Longitudinal channel: ξ1 = altitude above home, u = thrust / thrust_unit_N.
    longitudinal: ChannelConfig = field(
        default_factory=lambda: ChannelConfig(
            omega_o=20.0,
            b0=0.12,
            smc=SmcGains(c0=0.05, k1=0.45, k2=0.1, ks=0.1, boundary_layer_e1=10.0),
            ladrc=LadrcGains(omega_c=0.3),
            input_lag_s=1.0,
        )
    )
    thrust_unit_N: float = 10.0
    thrust_max_N: float = 272.7
    # Actuator rate limits the commands respect (model.md §9: brake 1/s, thrust 300 N/s).
    brake_rate_per_s: float = 1.0
    thrust_rate_N_s: float = 300.0
    prefilter_omega: float = 0.15
    prefilter_rate_max_m_s: float = 1.2
    hold_radius_m: float = 60.0
    rtl_alt_m: float = 0.0  # height above home to return at; 0: the height when RTL began
    # Failsafes (autopilot.failsafe): GPS loss, altitude floor, silent links.
    fs_gps_timeout_s: float = 2.0
    fs_level_thrust_N: float = 150.0  # level flight at the default mass (model.md §7.2: 150.5 N)
    fs_alt_floor_m: float = 0.0  # 0: off
    fs_alt_hysteresis_m: float = 2.0
    fs_gcs_timeout_s: float = 5.0
    fs_gcs_action: int = 0  # on GCS loss: 0 = keep flying the mission, 1 = hold, 2 = RTL
    fs_vehicle_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller: must be smc or ladrc, got {self.controller!r}")
        if self.lateral_feedback not in LATERAL_FEEDBACKS:
            raise ValueError(f"lateral_feedback: must be course or heading, got {self.lateral_feedback!r}")
        if self.crab_source not in CRAB_SOURCES:
            raise ValueError(f"crab_source: must be measured or wind, got {self.crab_source!r}")
        positive = (
            "control_rate_hz",
            "thrust_unit_N",
            "thrust_max_N",
            "k_e_m",
            "hold_radius_m",
            "fs_gps_timeout_s",
            "fs_gcs_timeout_s",
            "fs_vehicle_timeout_s",
            "crab_rate_filter_s",
            "airspeed_m_s",
            "wind_filter_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        if self.fs_gcs_action not in (0, 1, 2):
            raise ValueError(f"fs_gcs_action: 0, 1 or 2, got {self.fs_gcs_action!r}")
        if not (math.isfinite(self.rtl_alt_m) and self.rtl_alt_m >= 0):
            raise ValueError(f"rtl_alt_m: must be >= 0, got {self.rtl_alt_m!r}")
        if not (math.isfinite(self.startup_delay_s) and self.startup_delay_s >= 0):
            raise ValueError(f"startup_delay_s: must be >= 0, got {self.startup_delay_s!r}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @classmethod
    def as_printed(cls) -> FlightConfig:
        """The paper's controller exactly as printed: eq. 12 with −β2 ε1, Table 2 (ω_o = 10 and 20),
        sgn everywhere, the LESO fed the applied input with no lag model, heading feedback."""
        d = cls()
        return cls(
            lateral=ChannelConfig(10.0, 0.8, SmcGains(1.9, 0.1, 0.05, 0.02, law="paper"), d.lateral.ladrc),
            longitudinal=ChannelConfig(
                20.0, 0.12, SmcGains(0.05, 0.45, 0.1, 0.1, law="paper"), d.longitudinal.ladrc
            ),
            crab_compensation=False,
        )

    def with_law(self, law: str) -> FlightConfig:
        """Both channels' SMC switched to another law variant."""
        return replace(
            self,
            lateral=replace(self.lateral, smc=replace(self.lateral.smc, law=law)),
            longitudinal=replace(self.longitudinal, smc=replace(self.longitudinal.smc, law=law)),
        )


@dataclass(frozen=True)
class Measurement:
    """What a flight controller reports: sim or hardware time, position NED from home (m),
    velocity NED (m/s), attitude (roll, pitch, yaw in rad)."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]

    def finite(self) -> bool:
        values = (self.t_s, *self.position_ned_m, *self.velocity_ned_m_s, *self.attitude_rad)
        return all(map(math.isfinite, values))


@dataclass(frozen=True)
class Command:
    """Actuator command: brake deflections in [0, 1] and thrust in N."""

    delta_left: float
    delta_right: float
    thrust_N: float

    @property
    def delta_a(self) -> float:
        return self.delta_right - self.delta_left


NEUTRAL = Command(0.0, 0.0, 0.0)


class _Channel:
    """One control channel: LESO + law, with the applied input remembered for the observer."""

    def __init__(
        self, cfg: ChannelConfig, controller: str, dt_s: float, u_min: float, u_max: float, rate_max: float
    ) -> None:
        self.leso = Leso(cfg.omega_o, cfg.b0, dt_s)
        self.du_max = rate_max * dt_s
        self.lag_alpha = 1.0 if cfg.input_lag_s <= 0 else 1.0 - math.exp(-dt_s / cfg.input_lag_s)
        self.u_effective = 0.0
        if controller == "smc":
            self.law: SlidingMode | Ladrc = SlidingMode(cfg.smc, cfg.b0, self.leso.beta2, dt_s)
        else:
            self.law = Ladrc(cfg.ladrc, cfg.b0)
        self.u_min, self.u_max = u_min, u_max
        self.u_applied = 0.0
        self.e1 = self.u_raw = 0.0
        self.started = False

    def observe(self, y: float) -> None:
        if not self.started:
            self.leso.reset(y)
            self.started = True
        else:
            # The observer's input is the applied input through the plant's modelled response lag.
            self.u_effective += self.lag_alpha * (self.u_applied - self.u_effective)
            self.leso.step(y, self.u_effective)

    def control(self, y: float, e1: float, ref_rate: float, ref_accel: float) -> float:
        eps2 = self.leso.z2 - ref_rate
        self.e1 = e1
        u, self.u_raw = self.law.step(
            e1, eps2, self.leso.z3, y - self.leso.z1, ref_accel, self.u_min, self.u_max
        )
        # Never ask for more than the actuator can do in one tick: then the observer's input is
        # what the actuator really delivers.
        u = min(self.u_applied + self.du_max, max(self.u_applied - self.du_max, u))
        self.u_applied = u
        return u

    def idle(self) -> None:
        self.u_applied = 0.0  # neutral: the actuator is assumed at rest when control begins
        self.e1 = self.u_raw = 0.0


def _channels(c: FlightConfig) -> tuple[_Channel, _Channel]:
    """(lateral, longitudinal) channels for a configuration."""
    lateral = _Channel(c.lateral, c.controller, c.dt_s, -1.0, 1.0, c.brake_rate_per_s)
    unit = c.thrust_unit_N
    longitudinal = _Channel(
        c.longitudinal, c.controller, c.dt_s, 0.0, c.thrust_max_N / unit, c.thrust_rate_N_s / unit
    )
    return lateral, longitudinal


class FlightComputer:
    """Guidance + both channels + modes. ``step`` is called at ``config.control_rate_hz``."""

    def __init__(self, config: FlightConfig | None = None, path: Path | None = None) -> None:
        self.config = config or FlightConfig()
        c = self.config
        self.lateral, self.longitudinal = _channels(c)
        self.prefilter = Prefilter(c.prefilter_omega, 1.0, c.prefilter_rate_max_m_s)
        self.mode = Mode.AUTO if path is not None else Mode.IDLE
        self.path = path
        self.guidance = Guidance(path, c.k_e_m) if path is not None else None
        self.t0_s: float | None = None
        self.control_started = False
        self.events: list[tuple[float, str]] = []
        self.last_guidance: GuidanceOutput | None = None
        self.alt_target_m: float | None = None
        self._xi_lat: float | None = None
        self._crab = 0.0
        self._crab_rate = 0.0
        self.wind_ne_m_s = (0.0, 0.0)  # low-passed v_ground − V_a·(cos ψ, sin ψ)
        self.alt_ref = (math.nan, 0.0, 0.0)
        self._own_guidance: Guidance | None = None  # HOLD's or RTL's path, made as the mode began

    # ---- live reconfiguration (MAVLink parameters) ----------------------------------------------

    def restart_channels(self, applied: Command) -> None:
        """After a failsafe took over: observers restart from the next measurement, the laws
        from rest, and the rate limits from what the failsafe applied."""
        lateral, longitudinal = _channels(self.config)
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
        lateral, longitudinal = _channels(config)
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

    def set_mission(self, path: Path | None, start_segment: int = 0) -> None:
        self.path = path
        self.guidance = Guidance(path, self.config.k_e_m) if path is not None else None
        if self.guidance is not None and start_segment:
            self.guidance.reset(start_segment)

    def set_mode(self, mode: Mode, measurement: Measurement | None = None) -> None:
        """Switch mode; HOLD and RTL need the current measurement to place their path."""
        if mode is Mode.AUTO and self.guidance is None:
            raise ValueError("auto: no mission loaded")
        if mode in (Mode.HOLD, Mode.RTL):
            if measurement is None:
                raise ValueError(f"{mode.value}: needs the current position")
            path = self._hold_here(measurement) if mode is Mode.HOLD else self._return_home(measurement)
            self._own_guidance = Guidance(path, self.config.k_e_m)
        self.mode = mode

    def _hold_here(self, m: Measurement) -> Path:
        """A clockwise loiter through the current position, entered along the current course."""
        n, e, d = m.position_ned_m
        course = math.atan2(m.velocity_ned_m_s[1], m.velocity_ned_m_s[0])
        r = self.config.hold_radius_m
        center = (n + r * math.cos(course + math.pi / 2), e + r * math.sin(course + math.pi / 2))
        alt = self.alt_target_m if self.alt_target_m is not None else -d
        start_bearing = math.atan2(e - center[1], n - center[0])
        return Path((Arc(center, r, start_bearing, math.inf, alt, alt),))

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
        c = self.config
        if not m.finite():
            self.events.append((m.t_s, "measurement not finite: neutral command"))
            return NEUTRAL
        if self.t0_s is None:
            self.t0_s = m.t_s
        vn, ve, _ = m.velocity_ned_m_s
        h = -m.position_ned_m[2]
        xi_lat = self._lateral_measurement(m)
        self._estimate_wind(m)
        self.lateral.observe(xi_lat)
        self.longitudinal.observe(h)

        active = self.mode is not Mode.IDLE and m.t_s - self.t0_s >= c.startup_delay_s - 1e-9
        if not active:
            self.lateral.idle()
            self.longitudinal.idle()
            return NEUTRAL
        guidance = self.guidance if self.mode is Mode.AUTO else self._own_guidance
        if guidance is None:  # the mission was cleared while flying it
            self.events.append((m.t_s, "auto: no mission loaded: idle"))
            self.mode = Mode.IDLE
            self.lateral.idle()
            self.longitudinal.idle()
            return NEUTRAL
        g = guidance.step(m.position_ned_m[0], m.position_ned_m[1], vn, ve)
        self.last_guidance = g
        if g.switched:
            self.events.append((m.t_s, f"segment {g.segment} started"))
        if g.finished and self.mode is Mode.AUTO:
            self.events.append((m.t_s, "mission complete: holding"))
            self.set_mode(Mode.HOLD, m)
        if not self.control_started:
            # Reference prefilter starts from the measured state when control begins.
            self.prefilter.reset(h, self.longitudinal.leso.z2)
            self.control_started = True
            self.events.append((m.t_s, "control active"))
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

    def _estimate_wind(self, m: Measurement) -> None:
        vn, ve, _ = m.velocity_ned_m_s
        yaw = m.attitude_rad[2]
        va = self.config.airspeed_m_s
        a = min(1.0, self.config.dt_s / self.config.wind_filter_s)
        wn, we = self.wind_ne_m_s
        self.wind_ne_m_s = (
            wn + a * (vn - va * math.cos(yaw) - wn),
            we + a * (ve - va * math.sin(yaw) - we),
        )

    def _lateral_measurement(self, m: Measurement) -> float:
        """ξ1 of the lateral channel, unwrapped so the observer sees a continuous angle."""
        vn, ve, _ = m.velocity_ned_m_s
        course = math.atan2(ve, vn)
        yaw = m.attitude_rad[2]
        if self.config.lateral_feedback == "course":
            raw = course
        else:
            raw = yaw
            alpha = (
                1.0
                if self.config.crab_filter_s <= 0
                else min(1.0, self.config.dt_s / self.config.crab_filter_s)
            )
            previous = self._crab
            self._crab += alpha * (wrap_pi(course - yaw) - self._crab)
            if self._xi_lat is not None:  # filtered derivative of the crab angle
                beta = min(1.0, self.config.dt_s / self.config.crab_rate_filter_s)
                rate = wrap_pi(self._crab - previous) / self.config.dt_s
                self._crab_rate += beta * (rate - self._crab_rate)
        if self._xi_lat is None:
            self._xi_lat = raw
        else:
            self._xi_lat += wrap_pi(raw - self._xi_lat)
        return self._xi_lat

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
