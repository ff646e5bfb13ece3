"""The channel controllers on the paper's simplified channel (eq. 5): ξ̈ = b u + f.

LESO convergence and its rate independence, and the SMC's asymptotic tracking under a
non-diminishing disturbance where LADRC keeps a residual.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ppf.autopilot.control import Ladrc, LadrcGains, Leso, Prefilter, SlidingMode, SmcGains, sign


def run_observer(omega_o, dt, f_of_t, t_end=30.0, b=1.0, b0=1.0, fine=1e-3):
    """Integrate ξ̈ = b u + f(t) finely (u a known sinusoid) and feed the LESO at its rate."""
    leso = Leso(omega_o, b0, dt)
    leso.reset(0.0)
    x, v, t = 0.0, 0.0, 0.0
    n_sub = round(dt / fine)
    errors = []
    u = 0.0
    while t < t_end - 1e-9:
        for _ in range(n_sub):
            acc = b * u + f_of_t(t)
            v += acc * fine
            x += v * fine
            t += fine
        leso.step(x, u)
        # Total disturbance ξ3 = f + (b − b0) u (eq. 6), at the sample instant.
        errors.append((t, leso.z3 - (f_of_t(t) + (b - b0) * u), leso.z1 - x, leso.z2 - v))
        u = 0.3 * math.sin(0.5 * t)
    return np.array(errors)


@pytest.mark.parametrize("dt", [0.01, 0.02, 1.0])
def test_leso_estimates_a_constant_disturbance(dt):
    e = run_observer(10.0, dt, lambda t: 0.7, t_end=60.0)
    assert abs(e[-1, 1]) < 1e-3 and abs(e[-1, 2]) < 1e-3


def test_leso_ramp_error_shrinks_with_bandwidth():
    """Theorem 1: the bound on ε falls as ω_o rises (a ramp has ẇ ≠ 0: residual ∝ 1/ω_o)."""
    residual = []
    for omega in (2.0, 4.0, 8.0, 16.0):
        e = run_observer(omega, 0.005, lambda t: 0.2 * t, t_end=20.0)
        residual.append(np.max(np.abs(e[e[:, 0] > 10.0, 1])))
    assert all(a > 1.5 * b for a, b in itertools.pairwise(residual))


def test_multi_rate_leso_predicts_between_samples_and_corrects_at_each():
    """50 Hz ticks, a sample every 50th (1 Hz GPS). On an exact model (ξ̈ = b0 u + d sampled
    with the same zero-order hold) the error map over a sample interval is (I − LC)Φ(1 s), all
    poles at e^(−ω_o · 1 s): after a few samples the error is at rounding level, and the
    prediction in between is exact too (the model and the plant are the same equations)."""
    dt, every, b0, d = 0.02, 50, 0.5, -0.3
    leso = Leso(5.0, b0, dt)
    leso.reset(0.0)
    x = v = 0.0
    errors = []
    for k in range(1, 50 * every + 1):
        u = 0.4 * math.sin(0.05 * k)
        acc = b0 * u + d  # the plant over the tick, with the input held (the LESO's own ZOH model)
        x, v = x + dt * v + 0.5 * dt * dt * acc, v + dt * acc
        leso.step(x, u, fresh=k % every == 0)
        errors.append((k, leso.z1 - x, leso.z2 - v, leso.z3 - d))
    e = np.array(errors)
    settled = e[e[:, 0] > 10 * every]  # ten samples in: (e^(−5))^30 ≈ 1e-65 of the start error
    assert np.max(np.abs(settled[:, 1:])) < 1e-9  # rounding level over 2000 ticks of O(1) states
    # The stale ticks did not correct: one sample every ``every`` ticks.
    assert leso.ticks_since_sample == 0


def test_multi_rate_leso_with_a_sample_every_tick_is_the_single_rate_one():
    a, b = Leso(2.5, 0.8, 0.02), Leso(2.5, 0.8, 0.02)
    for leso in (a, b):
        leso.reset(0.1)
    for k in range(200):
        y, u = math.sin(0.01 * k), 0.1 * math.cos(0.03 * k)
        a.step(y, u)
        b.step(y, u, fresh=True)
    assert (a.z1, a.z2, a.z3) == (b.z1, b.z2, b.z3)
    assert Leso(5.0, 1.0, 0.02).gains(50) == pytest.approx(Leso(5.0, 1.0, 1.0).gains(1), rel=1e-12)


@pytest.mark.parametrize("omega_o", [10.0, 20.0])
def test_leso_is_stable_and_convergent_at_one_hertz(omega_o):
    """Forward Euler diverges for ω_o·T > ~0.8; the current discrete form does not."""
    leso = Leso(omega_o, 1.0, 1.0)
    assert 0.0 < leso.pole < 1e-4  # all three error poles at e^(−ω_o T)
    e = run_observer(omega_o, 1.0, lambda t: 0.5 + 0.01 * t, t_end=60.0)
    assert np.all(np.isfinite(e))
    assert np.max(np.abs(e[-10:, 1])) < 0.05  # the ramp's residual at 1 Hz: ẇ·T ~ 0.01


def test_leso_error_poles_are_where_the_design_puts_them():
    for dt, omega in ((0.02, 10.0), (1.0, 10.0), (0.01, 3.0)):
        leso = Leso(omega, 0.5, dt)
        phi = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1.0]])
        L = np.array([leso.l1, leso.l2, leso.l3])
        poly = np.poly((np.eye(3) - np.outer(L, [1, 0, 0])) @ phi)
        np.testing.assert_allclose(poly, np.poly([leso.pole] * 3), atol=1e-9)


def closed_loop(controller: str, t_end=80.0, dt=0.01):
    """Eq. 5 with b = 1.3 b0 and f = 0.5 + 0.3 sin(0.4 t): the disturbance never dies out."""
    b0, b = 1.0, 1.3
    leso = Leso(15.0, b0, dt)
    if controller == "smc":
        law = SlidingMode(SmcGains(c0=1.5, k1=1.0, k2=0.3, ks=0.4), b0, leso.beta2, dt)
    else:
        law = Ladrc(LadrcGains(omega_c=1.5), b0)
    x, v, u, t = 1.0, 0.0, 0.0, 0.0
    leso.reset(x)
    out = []
    for _ in range(round(t_end / dt)):
        for _ in range(10):
            acc = b * u + 0.5 + 0.3 * math.sin(0.4 * t)
            v += acc * dt / 10
            x += v * dt / 10
            t += dt / 10
        leso.step(x, u)
        u, _ = law.step(x - 0.0, leso.z2, leso.z3, x - leso.z1, 0.0, -50.0, 50.0)
        out.append((t, x))
    return np.array(out)


def test_smc_drives_the_error_to_zero_where_ladrc_keeps_a_residual():
    smc, ladrc = closed_loop("smc"), closed_loop("ladrc")
    late = smc[:, 0] > 60.0
    smc_residual = np.max(np.abs(smc[late, 1]))
    ladrc_residual = np.max(np.abs(ladrc[late, 1]))
    assert smc_residual < 2e-3
    assert ladrc_residual > 3 * smc_residual  # the LESO's lag leaves LADRC a residual


def test_smc_integral_does_not_wind_up_while_saturated():
    law = SlidingMode(SmcGains(c0=1.0, k1=1.0, k2=0.0, ks=1.0), 1.0, 0.0, 0.1)
    for _ in range(100):
        u, raw = law.step(-10.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0)  # large error: saturated high
        assert u == 1.0 and raw > 1.0
    assert law.integral == 0.0  # held: integrating sgn(e1) = −1 would only deepen saturation


def test_sign_and_boundary_layer():
    assert (sign(2.0), sign(-0.1), sign(0.0)) == (1.0, -1.0, 0.0)
    assert sign(0.05, 0.1) == pytest.approx(0.5) and sign(-5.0, 0.1) == -1.0
    with pytest.raises(ValueError, match="law"):
        SmcGains(1, 1, 1, 1, law="bogus")


def test_prefilter_is_smooth_rate_limited_and_settles():
    pf = Prefilter(0.15, 1.0, rate_max=1.2)
    pf.reset(200.0, -1.5)
    rates = []
    r = 0.0
    for _ in range(int(200 / 0.02)):
        r, r_dot, _ = pf.step(160.0, 0.02)
        rates.append(r_dot)
    assert max(abs(v) for v in rates) <= 1.2
    assert r == pytest.approx(160.0, abs=1e-3)
    assert max(np.abs(np.diff(rates))) < 0.01  # continuous rate: twice differentiable in effect
