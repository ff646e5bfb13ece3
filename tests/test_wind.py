"""Check 7 and the deterministic wind components: Dryden spectra, seeds, steps, shear, gusts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from ppf.sitl.wind import (
    ConstantWind,
    DrydenScales,
    DrydenTurbulence,
    Gust1Cos,
    ShearWind,
    StepWind,
    dryden_psd,
    parse_wind,
)

ORIGIN = np.zeros(3)


@pytest.mark.parametrize("intensity", ["light", "severe"])
def test_dryden_spectrum_matches_analytic_per_decade(intensity):
    """Welch spectrum of a long run within 10 % of the analytic PSD in each decade band.

    Bands stop a decade below Nyquist (63 rad/s at dt = 0.05 s), where aliasing starts to add
    power. 2²¹ samples in 2¹⁶-sample segments give ~60 averages: the band means then carry
    ≈ 2–4 % statistical scatter, so 10 % is a real test and not a coin toss.
    """
    dt = 0.05
    turb = DrydenTurbulence(np.random.default_rng(42), intensity=intensity, altitude_m=200.0, dt_s=dt)
    y = turb.series(2**21)
    s = turb.scales
    for j, (comp, sigma, L) in enumerate(
        [("u", s.sigma_u, s.L_u), ("v", s.sigma_v, s.L_v), ("w", s.sigma_w, s.L_w)]
    ):
        f_hz, psd_hz = welch(y[:, j], fs=1 / dt, nperseg=2**16)
        omega, psd = 2 * np.pi * f_hz, psd_hz / (2 * np.pi)  # one-sided per rad/s
        for lo in (0.01, 0.1, 1.0):
            band = (omega >= lo) & (omega < 10 * lo)
            ratio = psd[band].mean() / dryden_psd(omega[band], sigma, L, turb.airspeed_m_s, comp).mean()
            assert 0.9 < ratio < 1.1, (comp, lo, ratio)
        assert np.std(y[:, j]) == pytest.approx(sigma, rel=0.05)


def test_dryden_scales_mil_hdbk_1797():
    s = DrydenScales.low_altitude(200.0, 15 * 0.514444)
    h_ft = 200.0 / 0.3048
    assert s.sigma_w == pytest.approx(0.1 * 15 * 0.514444)
    assert s.L_w == pytest.approx(h_ft / 2 * 0.3048)
    assert s.L_u == pytest.approx(2 * s.L_v)
    assert s.sigma_u / s.sigma_w == pytest.approx(1 / (0.177 + 0.000823 * h_ft) ** 0.4)


def test_analytic_psd_integrates_to_variance():
    omega = np.logspace(-6, 5, 200_001)
    for comp in ("u", "v"):
        area = np.trapezoid(dryden_psd(omega, 1.3, 150.0, 8.0, comp), omega)
        assert area == pytest.approx(1.3**2, rel=1e-3)


def test_same_seed_same_wind_bit_for_bit_whatever_the_query_order():
    a = DrydenTurbulence(np.random.default_rng(7), intensity="moderate")
    b = DrydenTurbulence(np.random.default_rng(7), intensity="moderate")
    times = np.arange(0.0, 120.0, 0.01)
    forward = np.array([a(t, ORIGIN) for t in times])
    backward = np.array([b(t, ORIGIN) for t in times[::-1]])[::-1]
    assert np.array_equal(forward, backward)
    c = DrydenTurbulence(np.random.default_rng(8), intensity="moderate")
    assert not np.array_equal(forward, np.array([c(t, ORIGIN) for t in times]))


def test_dryden_heading_rotates_components():
    t = DrydenTurbulence(np.random.default_rng(1), heading_rad=math.pi / 2)
    u, v, w = t.body_components(5.0)
    np.testing.assert_allclose(t(5.0, ORIGIN), [-v, u, w], atol=1e-12)


def test_step_wind_paper_and_ramp():
    paper = StepWind([(200.0, (1.0, 2.0, 0.0))])
    assert np.array_equal(paper(199.99, ORIGIN), [0, 0, 0])
    assert np.array_equal(paper(200.0, ORIGIN), [1, 2, 0])
    ramp = StepWind([(10.0, (2.0, 0.0, 0.0))], ramp_tau_s=5.0)
    assert ramp(15.0, ORIGIN)[0] == pytest.approx(2.0 * (1 - math.exp(-1)))
    two = StepWind([(20.0, (0.0, 1.0, 0.0)), (10.0, (1.0, 0.0, 0.0))], initial_ned_m_s=(0, 0, 1))
    assert np.array_equal(two(5.0, ORIGIN), [0, 0, 1])
    assert np.array_equal(two(15.0, ORIGIN), [1, 0, 0])
    assert np.array_equal(two(25.0, ORIGIN), [0, 1, 0])


def test_shear_profiles():
    log = ShearWind((5.0, 0.0, 0.0), reference_alt_m=10.0, roughness_m=0.1)
    assert log(0.0, np.array([0.0, 0.0, -10.0]))[0] == pytest.approx(5.0)
    assert log(0.0, np.array([0.0, 0.0, -100.0]))[0] == pytest.approx(5.0 * math.log(1000) / math.log(100))
    assert log(0.0, np.array([0.0, 0.0, 0.0]))[0] == 0.0
    lin = ShearWind((0.0, 2.0, 0.0), reference_alt_m=100.0, profile="linear", gradient_per_m=0.01)
    assert lin(0.0, np.array([0.0, 0.0, -200.0]))[1] == pytest.approx(4.0)


def test_one_minus_cosine_gust_and_sums():
    g = Gust1Cos(start_s=10.0, duration_s=4.0, amplitude_ned_m_s=(0.0, 0.0, -3.0))
    assert g(12.0, ORIGIN)[2] == pytest.approx(-3.0)
    assert g(11.0, ORIGIN)[2] == pytest.approx(-1.5)
    assert np.array_equal(g(9.9, ORIGIN), [0, 0, 0]) and np.array_equal(g(14.1, ORIGIN), [0, 0, 0])
    total = ConstantWind((1.0, 0.0, 0.0)) + g + StepWind([(0.0, (0.0, 1.0, 0.0))])
    np.testing.assert_allclose(total(12.0, ORIGIN), [1.0, 1.0, -3.0])


def test_parse_wind_specs():
    w = parse_wind(["0,0,0", "1,2,0@200"])
    assert np.array_equal(w(100.0, ORIGIN), [0, 0, 0]) and np.array_equal(w(250.0, ORIGIN), [1, 2, 0])
    assert parse_wind([]) is None
    turbulent = parse_wind(["3,0,0"], turbulence="light", seed=5)
    assert not np.array_equal(turbulent(1.0, ORIGIN), [3, 0, 0])
    for bad in ("1,2", "1,2,x", "1,2,0@-3", "1,2,0@soon", "nan,0,0"):
        with pytest.raises(ValueError, match="--wind"):
            parse_wind([bad])


@pytest.mark.parametrize(
    "make",
    [
        lambda: ConstantWind((1.0, math.nan, 0.0)),
        lambda: StepWind([(math.inf, (1, 0, 0))]),
        lambda: StepWind([(1.0, (1, 0))]),
        lambda: ShearWind((1, 0, 0), profile="cubic"),
        lambda: Gust1Cos(0.0, 0.0, (1, 0, 0)),
        lambda: DrydenTurbulence(np.random.default_rng(0), intensity="hurricane"),
        lambda: DrydenTurbulence(42),
    ],
)
def test_bad_wind_parameters_are_value_errors(make):
    with pytest.raises(ValueError):
        make()
