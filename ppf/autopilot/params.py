"""The autopilot's MAVLink parameters: names, ranges, and how they map onto :class:`FlightConfig`.

Owns the parameter table (≤ 16-character names, as MAVLink carries them), range checks, the
mapping both ways between a ``{name: value}`` dict and a :class:`FlightConfig`, and the JSON
file they persist to. Every value is a float on the wire (MAV_PARAM_TYPE_REAL32); integer-like
parameters (controller type, switches) are whole numbers within their range.

A rejected value (out of range, not finite, or a combination FlightConfig refuses) leaves the
parameters as they were and gives one line saying why.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from ppf.missions.model import MIN_LOITER_RADIUS_M

from .control import LadrcGains
from .flight import CONTROLLERS, CRAB_SOURCES, ChannelConfig, FlightConfig


@dataclass(frozen=True)
class ParamSpec:
    name: str
    low: float
    high: float
    get: Callable[[FlightConfig], float]
    set: Callable[[FlightConfig, float], FlightConfig]
    integer: bool = False
    doc: str = ""


def _channel(name: str):
    """Accessors for one channel's settings: (getter, setter) factories per field."""

    def get_ch(c: FlightConfig) -> ChannelConfig:
        return getattr(c, name)

    def with_ch(c: FlightConfig, ch: ChannelConfig) -> FlightConfig:
        return replace(c, **{name: ch})

    def field(attr: str):
        return (lambda c: getattr(get_ch(c), attr), lambda c, v: with_ch(c, replace(get_ch(c), **{attr: v})))

    def smc(attr: str):
        return (
            lambda c: getattr(get_ch(c).smc, attr),
            lambda c, v: with_ch(c, replace(get_ch(c), smc=replace(get_ch(c).smc, **{attr: v}))),
        )

    def ladrc():
        return (
            lambda c: get_ch(c).ladrc.omega_c,
            lambda c, v: with_ch(c, replace(get_ch(c), ladrc=LadrcGains(v))),
        )

    return field, smc, ladrc


def _top(attr: str, kind=float):
    return (lambda c: float(getattr(c, attr)), lambda c, v: replace(c, **{attr: kind(v)}))


def _specs() -> list[ParamSpec]:
    specs = [
        ParamSpec(
            "CTRL_TYPE", 0, len(CONTROLLERS) - 1,
            lambda c: float(CONTROLLERS.index(c.controller)),
            lambda c, v: replace(c, controller=CONTROLLERS[int(v)]),
            integer=True, doc="0 = LESO + sliding mode (the paper), 1 = LADRC",
        ),
        ParamSpec("GUID_KE", 1.0, 500.0, *_top("k_e_m"), doc="guidance length k_e (m)"),
        ParamSpec(
            "HOLD_RADIUS", MIN_LOITER_RADIUS_M, 1000.0, *_top("hold_radius_m"),
            doc="hold and RTL loiter radius (m)",
        ),
        ParamSpec("RTL_ALT", 0.0, 5000.0, *_top("rtl_alt_m"), doc="RTL height above home (m, 0 = current)"),
        ParamSpec("START_DELAY", 0.0, 600.0, *_top("startup_delay_s"), doc="zero inputs for this long (s)"),
        ParamSpec("THR_MAX", 1.0, 2000.0, *_top("thrust_max_N"), doc="thrust at full throttle (N)"),
        ParamSpec("THR_RATE", 1.0, 10000.0, *_top("thrust_rate_N_s"), doc="thrust command rate limit (N/s)"),
        ParamSpec("BRK_RATE", 0.05, 100.0, *_top("brake_rate_per_s"), doc="brake command rate limit (1/s)"),
        ParamSpec(
            "CRAB_COMP", 0, 1, lambda c: float(c.crab_compensation),
            lambda c, v: replace(c, crab_compensation=bool(int(v))), integer=True,
            doc="add the crab angle to the heading reference (0/1)",
        ),
        ParamSpec(
            "CRAB_SRC", 0, len(CRAB_SOURCES) - 1, lambda c: float(CRAB_SOURCES.index(c.crab_source)),
            lambda c, v: replace(c, crab_source=CRAB_SOURCES[int(v)]), integer=True,
            doc="crab angle: 0 = measured (course − heading), 1 = wind triangle",
        ),
        ParamSpec("PREF_OMEGA", 0.01, 2.0, *_top("prefilter_omega"), doc="altitude prefilter ω (rad/s)"),
        ParamSpec("FS_GPS_TIMEOUT", 0.5, 30.0, *_top("fs_gps_timeout_s"), doc="GPS lost after (s)"),
        ParamSpec("FS_THR_LEVEL", 0.0, 2000.0, *_top("fs_level_thrust_N"), doc="thrust while GPS lost (N)"),
        ParamSpec("FS_ALT_MIN", 0.0, 5000.0, *_top("fs_alt_floor_m"), doc="altitude floor (m, 0 = off)"),
        ParamSpec("FS_GCS_TIMEOUT", 1.0, 600.0, *_top("fs_gcs_timeout_s"), doc="GCS lost after (s)"),
        ParamSpec(
            "FS_GCS_ACTION", 0, 2, *_top("fs_gcs_action", int), integer=True,
            doc="on GCS loss: 0 = continue the mission, 1 = hold, 2 = return to launch",
        ),
        ParamSpec("PREF_VMAX", 0.1, 10.0, *_top("prefilter_rate_max_m_s"), doc="altitude prefilter rate"),
    ]  # fmt: skip
    for prefix, channel, unit in (("LAT", "lateral", "rad"), ("ALT", "longitudinal", "m")):
        field, smc, ladrc = _channel(channel)
        specs += [
            ParamSpec(f"{prefix}_WO", 0.01, 100.0, *field("omega_o"), doc="LESO bandwidth ω_o (rad/s)"),
            ParamSpec(f"{prefix}_B0", 1e-3, 100.0, *field("b0"), doc="nominal input gain b0"),
            ParamSpec(f"{prefix}_LAG", 0.0, 10.0, *field("input_lag_s"), doc="input lag in the LESO (s)"),
            ParamSpec(f"{prefix}_C0", 0.0, 100.0, *smc("c0"), doc="SMC manifold gain c0"),
            ParamSpec(f"{prefix}_K1", 0.0, 100.0, *smc("k1"), doc="SMC reaching gain k1"),
            ParamSpec(f"{prefix}_K2", 0.0, 100.0, *smc("k2"), doc="SMC switching gain k2"),
            ParamSpec(f"{prefix}_KS", 0.0, 100.0, *smc("ks"), doc="SMC integral gain k_s"),
            ParamSpec(f"{prefix}_PHI_S", 0.0, 100.0, *smc("boundary_layer"), doc="boundary layer on σ"),
            ParamSpec(f"{prefix}_PHI_E", 0.0, 1000.0, *smc("boundary_layer_e1"), doc=f"φ on e1 ({unit})"),
            ParamSpec(f"{prefix}_WC", 0.01, 100.0, *ladrc(), doc="LADRC bandwidth ω_c (rad/s)"),
        ]  # fmt: skip
    return specs


SPECS: tuple[ParamSpec, ...] = tuple(_specs())
BY_NAME = {s.name: s for s in SPECS}


class ParamError(ValueError):
    pass


class Parameters:
    """The live parameter set: values, the FlightConfig they make, and their file."""

    def __init__(self, config: FlightConfig | None = None, path: Path | None = None) -> None:
        self.config = config or FlightConfig()
        self.path = path
        self.warnings: list[str] = []
        if path is not None and path.exists():
            self._load(path)

    @property
    def names(self) -> list[str]:
        return [s.name for s in SPECS]

    def value(self, name: str) -> float:
        return float(BY_NAME[name].get(self.config))

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: float) -> FlightConfig:
        """Apply one value and persist; ParamError (old values kept) if it is unknown or out of
        range."""
        self.config = self._checked(name, value)
        self.save()
        return self.config

    def _checked(self, name: str, value: float) -> FlightConfig:
        spec = BY_NAME.get(name)
        if spec is None:
            raise ParamError(f"{name}: no such parameter")
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f"{name}: {value!r} is not a number")
        if not spec.low <= value <= spec.high:
            raise ParamError(f"{name}: {value:g} outside {spec.low:g}..{spec.high:g}")
        if spec.integer and value != int(value):
            raise ParamError(f"{name}: must be a whole number, got {value:g}")
        try:
            return spec.set(self.config, value)
        except ValueError as exc:
            raise ParamError(f"{name}: {exc}") from None

    def override(self, name: str, value: float) -> FlightConfig:
        """Apply one value for this run only (a command-line choice): checked, not saved."""
        self.config = self._checked(name, value)
        return self.config

    def save(self) -> None:
        if self.path is None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps({n: self.value(n) for n in self.names}, indent=1), encoding="utf-8")
            os.replace(tmp, self.path)  # atomic: a crash leaves the old file or the new one
        except OSError as exc:  # the value is in force; only the copy on disk is stale
            self.warnings.append(f"parameters not saved to {self.path}: {exc}")

    def _load(self, path: Path) -> None:
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(stored, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            self.warnings.append(f"parameters file {path} unreadable ({exc}): using defaults")
            return
        for name, value in stored.items():
            try:
                self.config = self._checked(name, float(value))
            except (TypeError, ValueError) as exc:
                self.warnings.append(f"parameters file {path}: {exc}; ignored")
