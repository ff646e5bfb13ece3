"""Wind fields: callables ``(t_s, position_ned_m) -> wind_ned_m_s`` (air velocity over ground).

Owns: constant wind, timed steps (optionally first-order ramps), shear with altitude (linear
or logarithmic), 1−cos discrete gusts, Dryden turbulence (MIL-HDBK-1797 low-altitude forms),
and their sums (``a + b``). Every random field takes a ``numpy.random.Generator``; the same
seed gives the same wind, bit for bit, whatever order or times it is queried at.

Dryden: the three shaping filters are realised in state space and discretised exactly
(Van Loan: the sampled process has the continuous process's covariance at the samples), so
the sample spectrum matches the analytic PSD up to aliasing near Nyquist. Turbulence
velocities are generated on a fixed time grid and held between grid points; σ and L are
evaluated at a reference altitude and the Taylor frozen-field speed is a nominal airspeed
(the vehicle's ~8 m/s), both constructor arguments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

FT = 0.3048  # m per ft
KNOT = 0.514444  # m/s per knot

Vec3 = Sequence[float] | np.ndarray


def _vec3(name: str, v: Vec3) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected 3 finite NED components (m/s), got {v!r}")
    return a


class WindField:
    """Base class: a wind field is called as ``field(t_s, position_ned_m)``; fields add.
    :meth:`sample` gives many times at once, equal to the calls bit for bit."""

    #: Whether the wind depends on where it is sampled (not only on time).
    position_dependent = False

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def sample(self, times_s: np.ndarray, position_ned_m: np.ndarray) -> np.ndarray:
        """The wind (n, 3) at each of ``times_s``, all at one position: the calls, one by one
        (a field that can, overrides this with array operations giving the same numbers)."""
        return np.array([self(t, position_ned_m) for t in times_s.tolist()]).reshape(len(times_s), 3)

    def __add__(self, other: WindField) -> WindField:
        if not isinstance(other, WindField):
            return NotImplemented
        return WindSum((self, other))


@dataclass(frozen=True)
class WindSum(WindField):
    """The sum of several fields."""

    parts: tuple[WindField, ...]

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        total = np.zeros(3)
        for part in self.parts:
            total = total + part(t_s, position_ned_m)
        return total

    @property
    def position_dependent(self) -> bool:  # type: ignore[override]
        return any(part.position_dependent for part in self.parts)

    def sample(self, times_s: np.ndarray, position_ned_m: np.ndarray) -> np.ndarray:
        total = np.zeros((len(times_s), 3))
        for part in self.parts:
            total = total + part.sample(times_s, position_ned_m)
        return total

    def __add__(self, other: WindField) -> WindField:
        if not isinstance(other, WindField):
            return NotImplemented
        return WindSum((*self.parts, other))


@dataclass(frozen=True)
class ConstantWind(WindField):
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "wind_ned_m_s", _vec3("wind_ned_m_s", self.wind_ned_m_s))

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        return self.wind_ned_m_s.copy()

    def sample(self, times_s: np.ndarray, position_ned_m: np.ndarray) -> np.ndarray:
        return np.tile(self.wind_ned_m_s, (len(times_s), 1))


@dataclass(frozen=True)
class StepWind(WindField):
    """Piecewise-constant wind: ``steps`` = [(t_s, wind_ned), ...]; before the first step the wind
    is ``initial_ned_m_s``. With ``ramp_tau_s > 0`` each change is approached as a first-order lag
    (w → w_new with time constant τ) instead of jumping. The paper: StepWind([(200, (1, 2, 0))])."""

    steps: Sequence[tuple[float, Vec3]]
    initial_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    ramp_tau_s: float = 0.0

    def __post_init__(self) -> None:
        parsed = []
        for i, item in enumerate(self.steps):
            try:
                t, w = item
            except (TypeError, ValueError):
                raise ValueError(f"steps[{i}]: expected (t_s, (n, e, d)), got {item!r}") from None
            if not math.isfinite(float(t)):
                raise ValueError(f"steps[{i}]: time must be finite, got {t!r}")
            parsed.append((float(t), _vec3(f"steps[{i}] wind", w)))
        parsed.sort(key=lambda s: s[0])
        object.__setattr__(self, "steps", tuple(parsed))
        object.__setattr__(self, "initial_ned_m_s", _vec3("initial_ned_m_s", self.initial_ned_m_s))
        if not (math.isfinite(self.ramp_tau_s) and self.ramp_tau_s >= 0):
            raise ValueError(f"ramp_tau_s: must be >= 0, got {self.ramp_tau_s!r}")

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        w = self.initial_ned_m_s.copy()
        for t_step, target in self.steps:
            if t_s < t_step:
                break
            if self.ramp_tau_s > 0.0:
                w = target + (w - target) * math.exp(-(t_s - t_step) / self.ramp_tau_s)
            else:
                w = target.copy()
        return w

    def sample(self, times_s: np.ndarray, position_ned_m: np.ndarray) -> np.ndarray:
        if self.ramp_tau_s > 0.0:  # math.exp one by one: numpy's exp may differ in the last bit
            return super().sample(times_s, position_ned_m)
        out = np.tile(self.initial_ned_m_s, (len(times_s), 1))
        for t_step, target in self.steps:  # sorted: each later step overrides the earlier
            out[times_s >= t_step] = target
        return out


@dataclass(frozen=True)
class ShearWind(WindField):
    """Horizontal wind growing with altitude h = −z_D: ``reference_ned_m_s`` at ``reference_alt_m``.

    profile "log": w(h) = w_ref · ln(h/z0)/ln(h_ref/z0), zero at and below z0 (roughness length);
    profile "linear": w(h) = w_ref · (1 + gradient_per_m · (h − h_ref)).
    """

    reference_ned_m_s: Vec3
    reference_alt_m: float = 10.0
    profile: str = "log"
    roughness_m: float = 0.03
    gradient_per_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "reference_ned_m_s", _vec3("reference_ned_m_s", self.reference_ned_m_s))
        if self.profile not in ("log", "linear"):
            raise ValueError(f"profile: must be 'log' or 'linear', got {self.profile!r}")
        if self.profile == "log" and not (0 < self.roughness_m < self.reference_alt_m):
            raise ValueError(f"roughness_m: need 0 < z0 < reference_alt_m, got {self.roughness_m!r}")
        if not math.isfinite(self.gradient_per_m):
            raise ValueError(f"gradient_per_m: must be finite, got {self.gradient_per_m!r}")

    position_dependent = True

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        h = -float(position_ned_m[2])
        if self.profile == "log":
            z0 = self.roughness_m
            factor = math.log(h / z0) / math.log(self.reference_alt_m / z0) if h > z0 else 0.0
        else:
            factor = 1.0 + self.gradient_per_m * (h - self.reference_alt_m)
        return self.reference_ned_m_s * factor


@dataclass(frozen=True)
class Gust1Cos(WindField):
    """A discrete 1−cos gust: w = A/2 · (1 − cos(2π (t − t0)/T)) for t0 ≤ t ≤ t0 + T."""

    start_s: float
    duration_s: float
    amplitude_ned_m_s: Vec3

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude_ned_m_s", _vec3("amplitude_ned_m_s", self.amplitude_ned_m_s))
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s: must be > 0, got {self.duration_s!r}")
        if not math.isfinite(self.start_s):
            raise ValueError(f"start_s: must be finite, got {self.start_s!r}")

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        tau = t_s - self.start_s
        if tau < 0.0 or tau > self.duration_s:
            return np.zeros(3)
        return self.amplitude_ned_m_s * (0.5 * (1.0 - math.cos(2.0 * math.pi * tau / self.duration_s)))


# ---- Dryden turbulence -------------------------------------------------------------------------

#: W20, the wind speed at 20 ft, for MIL-HDBK-1797's low-altitude intensities (m/s).
DRYDEN_W20_M_S = {"light": 15 * KNOT, "moderate": 30 * KNOT, "severe": 45 * KNOT}


@dataclass(frozen=True)
class DrydenScales:
    """σ (m/s) and L (m) of the three components, MIL-HDBK-1797 low altitude (h < 1000 ft)."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    L_u: float
    L_v: float
    L_w: float

    @classmethod
    def low_altitude(cls, altitude_m: float, w20_m_s: float) -> DrydenScales:
        h_ft = min(max(altitude_m / FT, 10.0), 1000.0)  # the forms hold for 10 ft < h < 1000 ft
        L_u_ft = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
        sigma_w = 0.1 * w20_m_s
        sigma_uv = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
        # MIL-HDBK-1797 writes L_u = 2 L_v and 2 L_w = h, with 2L_v, 2L_w in the spectra.
        return cls(sigma_uv, sigma_uv, sigma_w, L_u_ft * FT, L_u_ft * FT / 2, h_ft * FT / 2)


def dryden_psd(omega_rad_s: np.ndarray, sigma: float, L_m: float, V_m_s: float, component: str) -> np.ndarray:
    """One-sided analytic PSD Φ(ω) in (m/s)²/(rad/s) of MIL-HDBK-1797 (∫₀^∞ Φ dω = σ²)."""
    w = np.asarray(omega_rad_s, dtype=float)
    if component == "u":
        return sigma**2 * 2 * L_m / (math.pi * V_m_s) / (1 + (L_m * w / V_m_s) ** 2)
    x = 2 * L_m * w / V_m_s
    return sigma**2 * 2 * L_m / (math.pi * V_m_s) * (1 + 3 * x**2) / (1 + x**2) ** 2


def _shaping_filter(
    sigma: float, L_m: float, V_m_s: float, component: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space (A, B, C) whose output, driven by unit-intensity white noise, has Dryden's PSD.

    With the one-sided Φ(ω) = |H(jω)|²/π convention: H_u = σ√(2L/V) / (1 + (L/V)s);
    H_v,w = σ√T·(1 + √3 T s)/(1 + T s)² with T = 2L/V (1797's notation, L_v = L_u/2).
    """
    if component == "u":
        T = L_m / V_m_s
        K = sigma * math.sqrt(2 * L_m / V_m_s)
        return np.array([[-1 / T]]), np.array([[K / T]]), np.array([[1.0]])
    T = 2 * L_m / V_m_s
    K = sigma * math.sqrt(T)
    # H(s) = K (1 + a s) / (1 + T s)², a = √3 T: controllable canonical form.
    a = math.sqrt(3.0) * T
    A = np.array([[0.0, 1.0], [-1 / T**2, -2 / T]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[K / T**2, K * a / T**2]])
    return A, B, C


def _discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of dx = A x dt + B dW (unit intensity): Φ = e^{A dt}, Q = Cov(w_k)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = scipy.linalg.expm(M * dt)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    Q = 0.5 * (Q + Q.T)
    return Phi, Q


@dataclass
class DrydenTurbulence(WindField):
    """Dryden turbulence (linear velocities), MIL-HDBK-1797 low-altitude forms.

    ``intensity`` is "light", "moderate" or "severe" (W20 = 15, 30, 45 kt), or give ``w20_m_s``.
    u is along ``heading_rad`` (the mean-wind direction; 0 = north), v to its right, w down.
    Samples lie on a grid of ``dt_s`` and are held between grid points.
    """

    rng: np.random.Generator
    intensity: str = "light"
    altitude_m: float = 200.0
    airspeed_m_s: float = 8.0
    heading_rad: float = 0.0
    dt_s: float = 0.01
    w20_m_s: float | None = None
    scales: DrydenScales = field(init=False)
    _samples: np.ndarray = field(init=False, repr=False)
    _count: int = field(init=False, repr=False)
    _filters: list = field(init=False, repr=False)
    _states: list = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rng, np.random.Generator):
            raise ValueError("rng: pass a numpy.random.Generator, e.g. numpy.random.default_rng(seed)")
        if self.w20_m_s is None:
            if self.intensity not in DRYDEN_W20_M_S:
                raise ValueError(f"intensity: must be light, moderate or severe, got {self.intensity!r}")
            w20 = DRYDEN_W20_M_S[self.intensity]
        else:
            w20 = float(self.w20_m_s)
        for name in ("altitude_m", "airspeed_m_s", "dt_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        if not (math.isfinite(w20) and w20 >= 0):
            raise ValueError(f"w20_m_s: must be >= 0, got {w20!r}")
        self.scales = s = DrydenScales.low_altitude(self.altitude_m, w20)
        self._filters = []
        self._states = []
        for sigma, L, comp in ((s.sigma_u, s.L_u, "u"), (s.sigma_v, s.L_v, "v"), (s.sigma_w, s.L_w, "w")):
            A, B, C = _shaping_filter(sigma, L, self.airspeed_m_s, comp)
            Phi, Q = _discretize(A, B, self.dt_s)
            # Start in the stationary distribution (solve P = Φ P Φᵀ + Q).
            P = scipy.linalg.solve_discrete_lyapunov(Phi, Q)
            x0 = _gaussian(self.rng, P)
            self._filters.append((Phi, np.linalg.cholesky(Q), C[0]))
            self._states.append(x0)
        self._samples = np.empty((0, 3))
        self._count = 0

    def _extend(self, n_needed: int) -> None:
        block = max(4096, n_needed - self._count)
        new = np.empty((block, 3))
        noise = self.rng.standard_normal((block, 3, 2))
        for j, (Phi, L_q, C) in enumerate(self._filters):
            self._states[j] = _run_filter(
                Phi, L_q, C, self._states[j], noise[:, j, : Phi.shape[0]], new[:, j]
            )
        self._samples = np.concatenate([self._samples, new]) if self._count else new
        self._count = self._samples.shape[0]

    def body_components(self, t_s: float) -> np.ndarray:
        """(u, v, w) in the turbulence axes at time t (held between grid points)."""
        if not math.isfinite(t_s) or t_s < 0:
            return np.zeros(3)
        k = int(t_s / self.dt_s + 1e-9)
        if k >= self._count:
            self._extend(k + 1)
        return self._samples[k].copy()

    def series(self, n: int) -> np.ndarray:
        """The first n grid samples (u, v, w), e.g. for spectral checks."""
        if n > self._count:
            self._extend(n)
        return self._samples[:n].copy()

    def __call__(self, t_s: float, position_ned_m: np.ndarray) -> np.ndarray:
        u, v, w = self.body_components(t_s)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return np.array([c * u - s * v, s * u + c * v, w])

    def sample(self, times_s: np.ndarray, position_ned_m: np.ndarray) -> np.ndarray:
        valid = np.isfinite(times_s) & (times_s >= 0)
        k = np.zeros(len(times_s), dtype=np.int64)
        k[valid] = (times_s[valid] / self.dt_s + 1e-9).astype(np.int64)  # int(): toward zero, as here ≥ 0
        if valid.any() and k.max() >= self._count:
            self._extend(int(k.max()) + 1)
        uvw = np.where(valid[:, None], self._samples[k] if self._count else 0.0, 0.0)
        u, v, w = uvw[:, 0], uvw[:, 1], uvw[:, 2]
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return np.stack([c * u - s * v, s * u + c * v, w], axis=1)


def _gaussian(rng: np.random.Generator, P: np.ndarray) -> np.ndarray:
    return np.linalg.cholesky(0.5 * (P + P.T)) @ rng.standard_normal(len(P))


@njit(cache=True)
def _run_filter(Phi, L_q, C, x0, noise, out):
    """y_k = C x_k; x_{k+1} = Φ x_k + L_q n_k, for each row n_k of noise. Returns the last x."""
    m = x0.shape[0]
    x = x0.copy()
    xn = np.empty(m)
    for k in range(noise.shape[0]):
        y = 0.0
        for i in range(m):
            y += C[i] * x[i]
        out[k] = y
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += Phi[i, j] * x[j] + L_q[i, j] * noise[k, j]
            xn[i] = acc
        x[:] = xn
    return x


# ---- command-line wind specifications ------------------------------------------------------------


def parse_wind(
    specs: Sequence[str],
    turbulence: str | None = None,
    seed: int = 0,
    altitude_m: float = 200.0,
    ramp_tau_s: float = 0.0,
) -> WindField | None:
    """A wind field from command-line strings.

    Each spec is ``N,E,D`` (m/s, NED, from t = 0) or ``N,E,D@T`` (the wind becomes N,E,D at
    T seconds); several specs make a schedule, e.g. ``["0,0,0", "1,2,0@200"]`` is the paper's
    step. ``turbulence`` adds Dryden turbulence ("light", "moderate", "severe") seeded by ``seed``.
    Returns None for no wind. Raises ``ValueError`` with the offending spec.
    """
    initial = np.zeros(3)
    steps: list[tuple[float, np.ndarray]] = []
    for spec in specs:
        text = spec.strip()
        at = None
        if "@" in text:
            text, _, when = text.partition("@")
            try:
                at = float(when)
            except ValueError:
                raise ValueError(f"--wind {spec!r}: the time after '@' must be a number of seconds") from None
            if not math.isfinite(at) or at < 0:
                raise ValueError(f"--wind {spec!r}: the time after '@' must be >= 0")
        parts = text.split(",")
        try:
            vec = np.array([float(v) for v in parts])
        except ValueError:
            raise ValueError(f"--wind {spec!r}: expected N,E,D in m/s, e.g. 1,2,0@200") from None
        if vec.shape != (3,) or not np.all(np.isfinite(vec)):
            raise ValueError(f"--wind {spec!r}: expected three finite numbers N,E,D in m/s")
        if at is None or at == 0.0:
            initial = vec
        else:
            steps.append((at, vec))
    field_: WindField | None = None
    if steps or np.any(initial):
        field_ = StepWind(steps, initial_ned_m_s=initial, ramp_tau_s=ramp_tau_s)
    if turbulence:
        heading = math.atan2(initial[1], initial[0]) if np.any(initial[:2]) else 0.0
        dryden = DrydenTurbulence(
            np.random.default_rng(seed), intensity=turbulence, altitude_m=altitude_m, heading_rad=heading
        )
        field_ = dryden if field_ is None else field_ + dryden
    return field_
