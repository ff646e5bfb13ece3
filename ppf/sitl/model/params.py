"""Physical parameters of the powered parafoil, and the quantities derived from them.

Owns: the frozen :class:`Params` (the paper's Table 1 as docs/model.md §10.1 lists it, Set B
aerodynamics, joint and actuator values), its validation, loading from TOML, and the derived
mass properties (canopy arc geometry, enclosed air, canopy inertia, Lissaman–Brown apparent
mass, twist spring).

Everything is SI (m, kg, s, N, rad). A field that defaults to ``None`` is derived from the
others (docs/model.md §3, §6, §7.3) unless it is set explicitly; so a payload-mass override for
Monte-Carlo also scales the payload inertia and the twist stiffness, as the physics says.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib


def _require_number(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name}: must be a number, got {value!r}")


def _require_finite(name: str, value: Any, positive: bool = False, non_negative: bool = False) -> None:
    _require_number(name, value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name}: must be > 0, got {value!r}")
    if non_negative and value < 0:
        raise ValueError(f"{name}: must be >= 0, got {value!r}")


def _require_triple(name: str, value: Any) -> None:
    if not isinstance(value, (tuple, list)) or len(value) != 3:
        raise ValueError(f"{name}: must be 3 numbers, got {value!r}")
    for i, v in enumerate(value):
        _require_finite(f"{name}[{i}]", v, positive=True)


@dataclass(frozen=True)
class AeroCoefficients:
    """Canopy aerodynamic derivatives (docs/model.md §3.5, §5); angles in rad, deflections normalised."""

    CL0: float = 0.51
    CLa: float = 2.0
    CLds: float = 0.21
    CD0: float = 0.12
    CDa2: float = 1.0
    CDds: float = 0.30
    CYb: float = -0.40
    Clb: float = -0.036
    Clp: float = -0.10
    Clr: float = 0.0
    Clda: float = 0.0021
    Cm0: float = 0.018
    Cma: float = -0.20
    Cmq: float = -2.0
    Cnb: float = 0.0
    Cnp: float = 0.0
    Cnr: float = -0.07
    Cnda: float = 0.016

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _require_finite(f"aero.{f.name}", getattr(self, f.name))

    @classmethod
    def named(cls, name: str) -> AeroCoefficients:
        """One of docs/model.md §5's sets: "B" (default PPF), "A" (Slegers & Costello), "M" (Mortaloni)."""
        try:
            return AERO_SETS[name.upper()]
        except KeyError:
            raise ValueError(f"aero_set: unknown coefficient set {name!r} (choose A, B or M)") from None


AERO_SETS: dict[str, AeroCoefficients] = {
    "B": AeroCoefficients(),
    "A": AeroCoefficients(CL0=0.40, CD0=0.15, CYb=0.0, Clb=0.0, Cnda=0.004),
    "M": AeroCoefficients(
        CL0=0.091,
        CLa=0.90,
        CLds=0.21,
        CD0=0.25,
        CDa2=0.12,
        CDds=0.05,
        CYb=-0.40,
        Clb=-0.036,
        Clp=-0.84,
        Clr=-0.082,
        Clda=-0.0035,
        Cm0=0.35,
        Cma=-0.72,
        Cmq=-1.49,
        Cnb=-0.0015,
        Cnp=-0.082,
        Cnr=-0.27,
        Cnda=0.0115,
    ),
}


@dataclass(frozen=True)
class Params:
    """Parameters of the 8-DOF model. Construct with :func:`default_params` or :func:`load_params`."""

    # Canopy geometry and mass (Table 1).
    span_m: float = 11.18
    chord_m: float = 2.23
    thickness_m: float = 0.34
    area_m2: float = 24.97
    rigging_angle_rad: float = math.radians(-7.0)
    line_length_m: float = 6.28  # lc: canopy CG Oc to the confluence point Om
    canopy_mass_kg: float = 6.9
    include_enclosed_air: bool = True
    aero_ref_chord_fraction: float = 0.25  # x_ac / c: aero reference point ahead of Oc
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)
    munk_moment: bool = False

    # Payload (Table 1 and docs/model.md §3.4).
    payload_mass_kg: float = 76.5
    payload_hinge_m: float = 0.50  # lp: payload CG Op up to Om
    suspension_halfwidth_m: float = 0.25  # l: Om to each suspension point
    payload_area_m2: float = 0.6
    payload_cd: float = 0.4
    payload_box_m: tuple[float, float, float] = (1.0, 0.75, 0.8)  # uniform box for J_p
    payload_inertia_kg_m2: tuple[float, float, float] | None = None  # diag J_p; None: from the box

    # Joint (docs/model.md §6). None: derived (bifilar stiffness, damping ratio).
    twist_stiffness_N_m_rad: float | None = None
    twist_damping_N_m_s_rad: float | None = None
    twist_damping_ratio: float = 0.5
    hinge_stiffness_N_m_rad: float = 0.0
    hinge_damping_N_m_s_rad: float = 0.0

    # Environment.
    rho_kg_m3: float = 1.225
    g_m_s2: float = 9.81

    # Actuators (docs/model.md §9). A zero lag means none; an infinite slew means none.
    thrust_max_N: float | None = None  # None: W/3
    thrust_lag_s: float = 0.3
    thrust_slew_N_s: float = 300.0
    brake_lag_s: float = 0.0
    brake_slew_per_s: float = 1.0

    # Numerical guard for the b/2V rate factors (docs/model.md §9, item 6).
    min_airspeed_m_s: float = 0.1

    def __post_init__(self) -> None:
        positive = (
            "span_m",
            "chord_m",
            "thickness_m",
            "area_m2",
            "line_length_m",
            "canopy_mass_kg",
            "payload_mass_kg",
            "payload_hinge_m",
            "suspension_halfwidth_m",
            "min_airspeed_m_s",
        )
        non_negative = (
            "payload_area_m2",
            "payload_cd",
            "twist_damping_ratio",
            "hinge_stiffness_N_m_rad",
            "hinge_damping_N_m_s_rad",
            "rho_kg_m3",
            "g_m_s2",
            "thrust_lag_s",
            "brake_lag_s",
            "aero_ref_chord_fraction",
        )
        for name in positive:
            _require_finite(name, getattr(self, name), positive=True)
        for name in non_negative:
            _require_finite(name, getattr(self, name), non_negative=True)
        for name in ("thrust_slew_N_s", "brake_slew_per_s"):  # inf means no slew limit
            value = getattr(self, name)
            _require_number(name, value)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (inf for no slew limit), got {value!r}")
        _require_finite("rigging_angle_rad", self.rigging_angle_rad)
        if abs(self.rigging_angle_rad) >= math.pi / 4:
            raise ValueError(f"rigging_angle_rad: |mu| must be < pi/4, got {self.rigging_angle_rad!r}")
        for name in ("twist_stiffness_N_m_rad", "twist_damping_N_m_s_rad", "thrust_max_N"):
            value = getattr(self, name)
            if value is not None:
                _require_finite(name, value, non_negative=True)
        _require_triple("payload_box_m", self.payload_box_m)
        if self.payload_inertia_kg_m2 is not None:
            _require_triple("payload_inertia_kg_m2", self.payload_inertia_kg_m2)
        if not isinstance(self.aero, AeroCoefficients):
            raise ValueError(f"aero: must be AeroCoefficients, got {type(self.aero).__name__}")
        # The arc construction (docs/model.md §3.1) has a solution ε < π/2 only if lc > 2b/π².
        if self.line_length_m <= 2.0 * self.span_m / math.pi**2:
            raise ValueError(
                f"line_length_m: must exceed 2·span/π² = {2 * self.span_m / math.pi**2:.3f} m "
                "for the canopy arc construction (docs/model.md §3.1)"
            )

    def replace(self, **changes: Any) -> Params:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ---- derived quantities (docs/model.md §3.1, §3.2, §6) -------------------------------------------

    @cached_property
    def arc_half_angle_rad(self) -> float:
        """ε solving b·sin ε/(2ε²) = lc: arc centred on Om with Oc at the arc's centroid."""
        b, lc = self.span_m, self.line_length_m
        lo, hi = 1e-6, math.pi / 2
        for _ in range(200):  # bisection: b sin ε/(2ε²) decreases monotonically on (0, π/2]
            mid = 0.5 * (lo + hi)
            if b * math.sin(mid) / (2.0 * mid * mid) > lc:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    @cached_property
    def arc_radius_m(self) -> float:
        return self.span_m / (2.0 * self.arc_half_angle_rad)

    @cached_property
    def arc_height_m(self) -> float:
        return self.arc_radius_m * (1.0 - math.cos(self.arc_half_angle_rad))

    @cached_property
    def enclosed_air_mass_kg(self) -> float:
        if not self.include_enclosed_air:
            return 0.0
        return self.rho_kg_m3 * self.span_m * self.chord_m * self.thickness_m / 2.0

    @cached_property
    def canopy_inertial_mass_kg(self) -> float:
        """m_ci = m_c + m_air: the canopy's inertial mass (gravity acts on m_c only)."""
        return self.canopy_mass_kg + self.enclosed_air_mass_kg

    @cached_property
    def canopy_inertia_kg_m2(self) -> np.ndarray:
        """J_c about Oc in canopy axes: a thin arc shell of mass m_ci (docs/model.md §3.1)."""
        eps, R = self.arc_half_angle_rad, self.arc_radius_m
        c, t = self.chord_m, self.thickness_m
        e_y2 = R * R * (0.5 - math.sin(2 * eps) / (4 * eps))
        e_z2 = R * R * (0.5 + math.sin(2 * eps) / (4 * eps)) - (R * math.sin(eps) / eps) ** 2
        J_l = self.canopy_inertial_mass_kg * np.diag(
            [e_y2 + e_z2 + t * t / 12, c * c / 12 + e_z2 + t * t / 12, c * c / 12 + e_y2]
        )
        C_cl = rot_y(self.rigging_angle_rad)
        return C_cl @ J_l @ C_cl.T

    @cached_property
    def apparent_mass_kg(self) -> np.ndarray:
        """diag(A, B, C) of Lissaman–Brown, canopy axes at Oc (docs/model.md §3.2)."""
        return np.array(self._apparent()[:3])

    @cached_property
    def apparent_inertia_kg_m2(self) -> np.ndarray:
        """diag(I_A, I_B, I_C) of Lissaman–Brown (docs/model.md §3.2)."""
        return np.array(self._apparent()[3:])

    def _apparent(self) -> tuple[float, float, float, float, float, float]:
        rho, b, c, t = self.rho_kg_m3, self.span_m, self.chord_m, self.thickness_m
        a = self.arc_height_m
        AR, a_s, t_s = b / c, a / b, t / c
        k = AR / (1.0 + AR)
        A = 0.666 * rho * (1 + 8 / 3 * a_s**2) * t * t * b
        B = 0.267 * rho * (t * t + 2 * a * a * (1 - t_s**2)) * c
        C = 0.785 * rho * math.sqrt(1 + 2 * a_s**2 * (1 - t_s**2)) * k * c * c * b
        IA = 0.055 * rho * k * c * c * b**3
        IB = 0.0308 * rho * k * (1 + math.pi / 6 * (1 + AR) * AR * a_s**2 * t_s**2) * c**4 * b
        IC = 0.0555 * rho * (1 + 8 * a_s**2) * t * t * b**3
        return A, B, C, IA, IB, IC

    @cached_property
    def payload_inertia(self) -> np.ndarray:
        """diag J_p about Op (payload axes): the given diagonal, or a uniform box of m_p."""
        if self.payload_inertia_kg_m2 is not None:
            return np.diag(np.asarray(self.payload_inertia_kg_m2, dtype=float))
        x, y, z = self.payload_box_m
        m = self.payload_mass_kg
        return np.diag([m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12])

    @cached_property
    def twist_stiffness(self) -> float:
        """k_ψ: bifilar estimate m_p g l²/lc unless given (docs/model.md §6)."""
        if self.twist_stiffness_N_m_rad is not None:
            return float(self.twist_stiffness_N_m_rad)
        l = self.suspension_halfwidth_m  # noqa: E741 - the spec's symbol
        return self.payload_mass_kg * self.g_m_s2 * l * l / self.line_length_m

    @cached_property
    def twist_damping(self) -> float:
        """c_ψ = 2ζ sqrt(k_ψ J_p,zz) unless given (docs/model.md §6)."""
        if self.twist_damping_N_m_s_rad is not None:
            return float(self.twist_damping_N_m_s_rad)
        return 2.0 * self.twist_damping_ratio * math.sqrt(self.twist_stiffness * self.payload_inertia[2, 2])

    @cached_property
    def thrust_max(self) -> float:
        """T_max: thrust-to-weight 1:3 unless given (docs/model.md §7.3)."""
        if self.thrust_max_N is not None:
            return float(self.thrust_max_N)
        return self.weight_N / 3.0

    @cached_property
    def weight_N(self) -> float:
        return (self.payload_mass_kg + self.canopy_mass_kg) * self.g_m_s2

    @cached_property
    def r_c_m(self) -> np.ndarray:
        """Oc → Om in canopy axes: C_cl [0, 0, lc]."""
        return rot_y(self.rigging_angle_rad) @ np.array([0.0, 0.0, self.line_length_m])

    @cached_property
    def r_p_m(self) -> np.ndarray:
        """Op → Om in payload axes."""
        return np.array([0.0, 0.0, -self.payload_hinge_m])

    @cached_property
    def aero_ref_x_m(self) -> float:
        return self.aero_ref_chord_fraction * self.chord_m


def rot_x(a: float) -> np.ndarray:
    """Passive rotation about x (docs/model.md §1.2)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def default_params(**overrides: Any) -> Params:
    """Table 1 / Set B parameters, with any field overridden (e.g. ``payload_mass_kg=90``).

    ``aero_set="A"`` picks another coefficient set; ``aero={...}`` overrides single coefficients.
    """
    return _build(overrides, source="default_params")


def load_params(path: str | Path) -> Params:
    """Parameters from a TOML file: top-level keys are :class:`Params` fields, ``[aero]`` the
    coefficients, ``aero_set`` a named set. Raises ``ValueError`` naming the bad field."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read parameter file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    return _build(data, source=str(path))


_PARAM_FIELDS = {f.name: f for f in dataclasses.fields(Params)}
_AERO_FIELDS = {f.name for f in dataclasses.fields(AeroCoefficients)}


def _build(data: Mapping[str, Any], source: str) -> Params:
    try:
        return _build_unchecked(dict(data), source)
    except ValueError as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(source) else f"{source}: {message}") from None


def _build_unchecked(data: dict[str, Any], source: str) -> Params:
    aero_set = data.pop("aero_set", "B")
    if not isinstance(aero_set, str):
        raise ValueError(f"{source}: aero_set must be a string, got {aero_set!r}")
    aero = AeroCoefficients.named(aero_set)
    aero_over = data.pop("aero", None)
    if isinstance(aero_over, AeroCoefficients):
        aero = aero_over
    elif aero_over is not None:
        if not isinstance(aero_over, Mapping):
            raise ValueError(f"{source}: aero must be a table of coefficients")
        for key, value in aero_over.items():
            if key not in _AERO_FIELDS:
                raise ValueError(f"{source}: unknown aero coefficient {key!r}")
            _require_number(f"aero.{key}", value)
        aero = dataclasses.replace(aero, **{k: float(v) for k, v in aero_over.items()})
    kwargs: dict[str, Any] = {"aero": aero}
    for key, value in data.items():
        if key not in _PARAM_FIELDS or key == "aero":
            raise ValueError(f"{source}: unknown parameter {key!r}")
        kwargs[key] = _coerce(key, value)
    return Params(**kwargs)


def _coerce(name: str, value: Any) -> Any:
    if name in ("include_enclosed_air", "munk_moment"):
        if not isinstance(value, bool):
            raise ValueError(f"{name}: must be true or false, got {value!r}")
        return value
    if name in ("payload_box_m", "payload_inertia_kg_m2"):
        if value is None:
            return None
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name}: must be a list of 3 numbers, got {value!r}")
        for i, v in enumerate(value):
            _require_number(f"{name}[{i}]", v)
        return tuple(float(v) for v in value)
    if value is None:
        return None
    _require_number(name, value)
    return float(value)
