"""The autopilot's MAVLink parameters: how each one maps onto :class:`FlightConfig`, and their file.

The names, ranges, units, descriptions and defaults are the protocol's schema
(:data:`ppf.protocol.parameters.SCHEMA`, which a ground station checks against too, and whose
defaults and choice names this module checks against :class:`FlightConfig` on import); this module
owns the mapping both ways between a ``{name: value}`` dict and a :class:`FlightConfig`, the
range checks as the vehicle applies them, and the JSON file they persist to. Every value is a
float on the wire (MAV_PARAM_TYPE_REAL32); integer-like parameters (controller type, switches)
are whole numbers within their range.

A rejected value (out of range, not finite, or a combination FlightConfig refuses) leaves the
parameters as they were and gives one line saying why. An accepted one is in force at once and
reaches the file at the next :meth:`Parameters.flush` (atomic write; the process flushes at
most once a second and when it stops).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ppf.protocol.parameters import BY_NAME as SCHEMA_BY_NAME
from ppf.protocol.parameters import NAMES

from .config import CONTROLLERS, CRAB_SOURCES, GAIN_SET_NAMES, ChannelConfig, FlightConfig, gain_set_for
from .control import LadrcGains

Getter = Callable[[FlightConfig], float]
Setter = Callable[[FlightConfig, float], FlightConfig]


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


def _accessors() -> dict[str, tuple[Getter, Setter]]:
    """name → (value from a FlightConfig, FlightConfig with the value): the whole mapping."""
    table: dict[str, tuple[Getter, Setter]] = {
        "CTRL_TYPE": (
            lambda c: float(CONTROLLERS.index(c.controller)),
            lambda c, v: replace(c, controller=CONTROLLERS[int(v)]),
        ),
        "GUID_KE": _top("k_e_m"),
        "HOLD_RADIUS": _top("hold_radius_m"),
        "RTL_ALT": _top("rtl_alt_m"),
        "START_DELAY": _top("startup_delay_s"),
        "THR_MAX": _top("thrust_max_N"),
        "THR_RATE": _top("thrust_rate_N_s"),
        "BRK_RATE": _top("brake_rate_per_s"),
        "CRAB_COMP": (
            lambda c: float(c.crab_compensation),
            lambda c, v: replace(c, crab_compensation=bool(int(v))),
        ),
        "CRAB_SRC": (
            lambda c: float(CRAB_SOURCES.index(c.crab_source)),
            lambda c, v: replace(c, crab_source=CRAB_SOURCES[int(v)]),
        ),
        "PREF_OMEGA": _top("prefilter_omega"),
        "FS_GPS_TIMEOUT": _top("fs_gps_timeout_s"),
        "FS_THR_LEVEL": _top("fs_level_thrust_N"),
        "FS_ALT_MIN": _top("fs_alt_floor_m"),
        "FS_GCS_TIMEOUT": _top("fs_gcs_timeout_s"),
        "FS_GCS_ACTION": _top("fs_gcs_action", int),
        "PREF_VMAX": _top("prefilter_rate_max_m_s"),
        "GCS_SYSID": _top("gcs_sysid_min", int),
        "GCS_SYSID_HI": _top("gcs_sysid_max", int),
        # Loads a whole set into the LAT_* and ALT_* values below (which come after it, so a
        # parameters file restores the set and then the edits made to it).
        "GAIN_SET": (
            lambda c: float(GAIN_SET_NAMES.index(c.gain_set)),
            lambda c, v: c.with_gains(GAIN_SET_NAMES[int(v)]),
        ),
    }
    for prefix, channel in (("LAT", "lateral"), ("ALT", "longitudinal")):
        field, smc, ladrc = _channel(channel)
        table |= {
            f"{prefix}_WO": field("omega_o"),
            f"{prefix}_B0": field("b0"),
            f"{prefix}_LAG": field("input_lag_s"),
            f"{prefix}_C0": smc("c0"),
            f"{prefix}_K1": smc("k1"),
            f"{prefix}_K2": smc("k2"),
            f"{prefix}_KS": smc("ks"),
            f"{prefix}_PHI_S": smc("boundary_layer"),
            f"{prefix}_PHI_E": smc("boundary_layer_e1"),
            f"{prefix}_WC": ladrc(),
        }
    table["ARMING_REQUIRE"] = (
        lambda c: float(c.arming_require),
        lambda c, v: replace(c, arming_require=bool(int(v))),
    )
    if tuple(table) != NAMES:  # the schema and this mapping describe the same parameters, in order
        raise AssertionError(f"parameter mapping and schema differ: {set(table) ^ set(NAMES)}")
    return table


ACCESSORS = _accessors()


def _check_schema() -> None:
    """The schema's defaults and choice names are this flight computer's (a ground station
    shows them, and cannot import this layer to ask)."""
    config = FlightConfig()
    wrong = [n for n in NAMES if ACCESSORS[n][0](config) != SCHEMA_BY_NAME[n].default]
    choices = {"CTRL_TYPE": CONTROLLERS, "CRAB_SRC": CRAB_SOURCES, "GAIN_SET": GAIN_SET_NAMES}
    wrong += [n for n, names in choices.items() if SCHEMA_BY_NAME[n].labels != names]
    if wrong:
        raise AssertionError(f"the parameter schema's defaults or choices differ from FlightConfig: {wrong}")


_check_schema()


class ParamError(ValueError):
    pass


class Parameters:
    """The live parameter set: values, the FlightConfig they make, and their file."""

    def __init__(self, config: FlightConfig | None = None, path: Path | None = None) -> None:
        self.config = config or FlightConfig()
        self.path = path
        self.warnings: list[str] = []
        self.unsaved = False  # values set since the file was written
        self.save_failed = False  # the last save failed (said once until one succeeds)
        if path is not None and path.exists():
            self._load(path)

    @property
    def names(self) -> tuple[str, ...]:
        return NAMES

    def value(self, name: str) -> float:
        return float(ACCESSORS[name][0](self.config))

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: float) -> FlightConfig:
        """Apply one value, to be saved by the next :meth:`flush`; ParamError (old values kept)
        if it is unknown or out of range."""
        self.config = self._checked(name, value)
        self.unsaved = True
        return self.config

    def flush(self) -> None:
        """Save the values if any changed since the last save (the process calls this at most
        once a second, and on the way out: a PARAM_SET flood must not become a disk flood)."""
        if self.unsaved:
            failing = self.save_failed
            self.unsaved = not self.save(quiet=failing)  # tried again at the next flush

    def _checked(self, name: str, value: float) -> FlightConfig:
        schema = SCHEMA_BY_NAME.get(name)
        if schema is None:
            raise ParamError(f"{name}: no such parameter")
        value = float(value)
        problem = schema.check(value)
        if problem is not None:
            raise ParamError(problem)
        try:
            return ACCESSORS[name][1](self.config, value)
        except ValueError as exc:
            raise ParamError(f"{name}: {exc}") from None

    def override(self, name: str, value: float) -> FlightConfig:
        """Apply one value for this run only (a command-line choice): checked, not saved."""
        self.config = self._checked(name, value)
        return self.config

    def for_rates(self, control_rate_hz: float, gps_rate_hz: float | None = None) -> str | None:
        """Fly at these rates, on the gain set made for them: loaded for this run (not saved)
        unless the parameters already hold that set, with whatever edits were made to it. A
        line saying what was loaded, or None. ValueError for a rate FlightConfig refuses."""
        self.config = replace(self.config, control_rate_hz=control_rate_hz)
        wanted = gain_set_for(control_rate_hz, gps_rate_hz)
        if wanted == self.config.gain_set:
            return None
        self.override("GAIN_SET", float(GAIN_SET_NAMES.index(wanted)))
        return f"gain set {wanted} for {control_rate_hz:g} Hz control (parameter GAIN_SET)"

    def save(self, quiet: bool = False) -> bool:
        """Write the values (atomically); whether they are on disk. A failure is a warning, once
        for a run of failures (``quiet``: already said)."""
        if self.path is None:
            return True
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps({n: self.value(n) for n in self.names}, indent=1), encoding="utf-8")
            os.replace(tmp, self.path)  # atomic: a crash leaves the old file or the new one
        except OSError as exc:  # the value is in force; only the copy on disk is stale
            if not quiet:
                self.warnings.append(f"parameters not saved to {self.path}: {exc} (trying again each second)")
            self.save_failed = True
            return False
        self.save_failed = False
        return True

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
