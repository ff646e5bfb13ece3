"""Every tunable of the flight computer, as frozen, validated configuration.

Owns :class:`FlightConfig` (rates, the controller choice, both channels' observer and law
gains, guidance, crab compensation, actuator rate limits, prefilter, hold/RTL geometry and the
failsafes' settings), :class:`ChannelConfig` (one channel's LESO and laws) and the gain sets,
:data:`GAIN_SETS`: both channels' gains for each pair of control and GPS rates the vehicle
flies, each chosen by the tuning protocol at those rates (``ppf experiment tune --gains NAME``).
The MAVLink parameters map onto these fields (:mod:`ppf.autopilot.params`; ``GAIN_SET`` loads a
set); why the defaults are what they are is ``docs/control.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .control import LadrcGains, SmcGains

CONTROLLERS = ("smc", "ladrc")
LATERAL_FEEDBACKS = ("course", "heading")
CRAB_SOURCES = ("measured", "wind")


@dataclass(frozen=True)
class ChannelConfig:
    omega_o: float  # LESO bandwidth (rad/s)
    b0: float  # nominal input gain
    smc: SmcGains
    ladrc: LadrcGains
    input_lag_s: float = 0.0  # first-order lag of the plant's response to u, modelled in the LESO


@dataclass(frozen=True)
class GainSet:
    """Both channels' gains (and the crab source) for one pair of rates."""

    control_rate_hz: float
    gps_rate_hz: float  # the rate position and velocity arrive at
    lateral: ChannelConfig
    longitudinal: ChannelConfig
    crab_source: str = "measured"


#: The paper's Table 2 (its fourth column, printed "k_c", is k_s) with ppf's boundary layers on
#: e1 (docs/control.md §7, change 2): what every set starts from.
HEADING_TABLE_2 = SmcGains(c0=1.9, k1=0.1, k2=0.05, ks=0.02, boundary_layer_e1=0.1)
ALTITUDE_TABLE_2 = SmcGains(c0=0.05, k1=0.45, k2=0.1, ks=0.1, boundary_layer_e1=10.0)


def _channel(
    omega_o: float, b0: float, lag_s: float, omega_c: float, smc: SmcGains, **smc_changes
) -> ChannelConfig:
    return ChannelConfig(omega_o, b0, replace(smc, **smc_changes), LadrcGains(omega_c), lag_s)


#: The gain sets, by name; the index of a name is its GAIN_SET parameter value. Observer
#: settings (ω_o, b0, input lag), the SMC's law gains where the protocol searches them, and
#: LADRC's ω_c are the tuning protocol's choice at the set's rates (docs/control.md §13); the
#: other SMC gains are Table 2's.
GAIN_SETS: dict[str, GainSet] = {
    "50hz": GainSet(
        50.0,
        50.0,
        lateral=_channel(2.5, 0.8, 0.0, 1.0, HEADING_TABLE_2, boundary_layer=0.1),
        longitudinal=_channel(20.0, 0.12, 1.0, 0.3, ALTITUDE_TABLE_2),
    ),
    "1hz": GainSet(
        1.0,
        1.0,
        lateral=_channel(2.5, 0.8, 0.5, 1.0, HEADING_TABLE_2),
        longitudinal=_channel(10.0, 2.0, 1.0, 1.4, ALTITUDE_TABLE_2, c0=3.0, ks=0.01),
    ),
    "50hz-gps1hz": GainSet(
        50.0,
        1.0,
        lateral=_channel(2.5, 0.8, 0.5, 1.5, HEADING_TABLE_2, boundary_layer=0.1),
        longitudinal=_channel(5.0, 0.5, 1.0, 1.0, ALTITUDE_TABLE_2, c0=1.3, ks=0.01),
        crab_source="wind",
    ),
}
GAIN_SET_NAMES = tuple(GAIN_SETS)


def gain_set_for(control_rate_hz: float, gps_rate_hz: float | None = None) -> str:
    """The set made for the rates nearest these (on a log scale; the GPS at the control rate
    unless given)."""
    gps = control_rate_hz if gps_rate_hz is None else min(gps_rate_hz, control_rate_hz)

    def distance(name: str) -> float:
        g = GAIN_SETS[name]
        return abs(math.log(g.control_rate_hz / control_rate_hz)) + abs(math.log(g.gps_rate_hz / gps))

    return min(GAIN_SET_NAMES, key=distance)


@dataclass(frozen=True)
class FlightConfig:
    """Every tunable of the flight computer (the MAVLink parameters map onto these)."""

    control_rate_hz: float = 50.0
    startup_delay_s: float = 20.0  # the paper: zero inputs for the first 20 s
    controller: str = "smc"
    # The gain set both channels' gains came from (GAIN_SETS; with_gains loads one).
    gain_set: str = "50hz"
    # Lateral channel: ξ1 = payload heading (attitude) or course over ground (GPS velocity).
    lateral: ChannelConfig = GAIN_SETS["50hz"].lateral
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
    longitudinal: ChannelConfig = GAIN_SETS["50hz"].longitudinal
    thrust_unit_N: float = 10.0
    thrust_max_N: float = 272.7
    # Actuator rate limits the commands respect (docs/model.md §9: brake 1/s, thrust 300 N/s).
    brake_rate_per_s: float = 1.0
    thrust_rate_N_s: float = 300.0
    prefilter_omega: float = 0.15
    prefilter_rate_max_m_s: float = 1.2
    hold_radius_m: float = 60.0
    rtl_alt_m: float = 0.0  # height above home to return at; 0: the height when RTL began
    # Failsafes (autopilot.failsafe): GPS loss, altitude floor, silent links.
    fs_gps_timeout_s: float = 2.0
    fs_level_thrust_N: float = 150.0  # level flight at the default mass (docs/model.md §7.3: 150.5 N)
    fs_alt_floor_m: float = 0.0  # 0: off
    fs_alt_hysteresis_m: float = 2.0
    fs_gcs_timeout_s: float = 5.0
    fs_gcs_action: int = 0  # on GCS loss: 0 = keep flying the mission, 1 = hold, 2 = RTL
    fs_vehicle_timeout_s: float = 2.0
    # The ground stations the vehicle obeys, by MAVLink system id (ArduPilot's SYSID_MYGCS): from
    # MAVSDK's 245 to the 255 of QGroundControl, MAVProxy, Mission Planner and ppf gcs.
    gcs_sysid_min: int = 245
    gcs_sysid_max: int = 255
    # Whether AUTO, HOLD and RTL need the vehicle armed first (ArduPlane's ARMING_REQUIRE): with
    # False such a mode change arms it, after the same arming checks.
    arming_require: bool = True

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller: must be smc or ladrc, got {self.controller!r}")
        if self.lateral_feedback not in LATERAL_FEEDBACKS:
            raise ValueError(f"lateral_feedback: must be course or heading, got {self.lateral_feedback!r}")
        if self.gain_set not in GAIN_SETS:
            raise ValueError(f"gain_set: one of {', '.join(GAIN_SET_NAMES)}, got {self.gain_set!r}")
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
        if not 1 <= self.gcs_sysid_min <= 255 or not 1 <= self.gcs_sysid_max <= 255:
            raise ValueError(f"GCS system ids: 1..255, got {self.gcs_sysid_min!r}..{self.gcs_sysid_max!r}")
        if self.fs_gcs_action not in (0, 1, 2):
            raise ValueError(f"fs_gcs_action: 0, 1 or 2, got {self.fs_gcs_action!r}")
        if not (math.isfinite(self.rtl_alt_m) and self.rtl_alt_m >= 0):
            raise ValueError(f"rtl_alt_m: must be >= 0, got {self.rtl_alt_m!r}")
        if not (math.isfinite(self.startup_delay_s) and self.startup_delay_s >= 0):
            raise ValueError(f"startup_delay_s: must be >= 0, got {self.startup_delay_s!r}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def gcs_sysids(self) -> range:
        """The ground stations the vehicle obeys: GCS_SYSID..GCS_SYSID_HI (a HI below it: just it)."""
        return range(self.gcs_sysid_min, max(self.gcs_sysid_min, self.gcs_sysid_max) + 1)

    def is_own_gcs(self, sysid: int) -> bool:
        return sysid in self.gcs_sysids

    @classmethod
    def as_printed(cls) -> FlightConfig:
        """The paper's controller exactly as printed: eq. 12 with −β2 ε1, Table 2 (ω_o = 10 and 20),
        sgn everywhere, the LESO fed the applied input with no lag model, heading feedback."""
        d = cls()
        printed = {"law": "paper", "boundary_layer_e1": 0.0}  # sgn(e1) as eq. 11, no boundary layer
        return cls(
            lateral=ChannelConfig(10.0, 0.8, replace(HEADING_TABLE_2, **printed), d.lateral.ladrc),
            longitudinal=ChannelConfig(
                20.0, 0.12, replace(ALTITUDE_TABLE_2, **printed), d.longitudinal.ladrc
            ),
            crab_compensation=False,
        )

    def with_gains(self, name: str) -> FlightConfig:
        """Both channels' gains and the crab source from the gain set ``name`` (the rates stay)."""
        if name not in GAIN_SETS:
            raise ValueError(f"gain set: one of {', '.join(GAIN_SET_NAMES)}, got {name!r}")
        g = GAIN_SETS[name]
        return replace(
            self, gain_set=name, lateral=g.lateral, longitudinal=g.longitudinal, crab_source=g.crab_source
        )

    def for_rates(self, control_rate_hz: float, gps_rate_hz: float | None = None) -> FlightConfig:
        """At these rates, with the gain set made for them."""
        rated = replace(self, control_rate_hz=control_rate_hz)
        return rated.with_gains(gain_set_for(control_rate_hz, gps_rate_hz))

    def with_law(self, law: str) -> FlightConfig:
        """Both channels' SMC switched to another law variant."""
        return replace(
            self,
            lateral=replace(self.lateral, smc=replace(self.lateral.smc, law=law)),
            longitudinal=replace(self.longitudinal, smc=replace(self.longitudinal.smc, law=law)),
        )
