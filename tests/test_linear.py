"""Linearisation against docs/model.md §7.6 and against the nonlinear model; closed-loop stability:
the relays' handling, the finite-difference step's check, the gain sensitivity and its command."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from ppf.autopilot.control import LadrcGains
from ppf.autopilot.flight import FlightConfig
from ppf.experiments.stability import RELAY_E1, RELAY_SIGMA, analyse, gains, sensitivity, spectral_radius
from ppf.sitl.model import simulate
from ppf.sitl.model.linear import linearize, modes
from ppf.sitl.model.trim import glide_trim

# docs/model.md §7.6, unpowered trim: (real, imag) of each mode, printed to 3 digits.
MODES_7_6 = [(-4.95, 0.0), (-2.20, 0.0), (-0.443, 0.923), (-0.137, 0.949), (-0.080, 1.083), (-2.15, 3.87),
             (-0.266, 6.091)]  # fmt: skip


def test_linear_modes_match_model_md_7_6(params):
    A, _ = linearize(params, np.array(glide_trim(params).state), (0.0, 0.0, 0.0))
    got = modes(A)
    assert len(got) == len(MODES_7_6)
    for e, (re, im) in zip(got, MODES_7_6, strict=True):
        assert e.real == pytest.approx(re, abs=0.006) and e.imag == pytest.approx(im, abs=0.006)
    assert all(e.real < 0 for e in got)  # all stable, no spiral mode


def test_linearisation_predicts_small_perturbations(params):
    """The odd part of the nonlinear response to ±δa matches the linear model to first order.

    The brake mixing gives the odd part a |δa|·δa term (mean deflection × lateral response),
    so the relative mismatch must fall in proportion to the input: halving δa halves it.
    """
    trim = np.array(glide_trim(params).state)
    A, B = linearize(params, trim, (0.0, 0.0, 0.0))
    mismatch = []
    for amplitude in (0.02, 0.01):
        runs = [simulate(params, trim, 3.0, command=(s, 0.0, 0.0), actuators0=(max(-s, 0), max(s, 0), 0.0))
                for s in (amplitude, -amplitude)]  # fmt: skip
        odd = (runs[0].states[-1] - runs[1].states[-1]) / 2
        M = np.zeros((17, 17))
        M[:16, :16], M[:16, 16] = A, B[:, 0] * amplitude
        dx = (scipy.linalg.expm(3.0 * M) @ np.r_[np.zeros(16), 1.0])[:16]
        mismatch.append(np.abs(odd[3:] - dx[3:]).max() / np.abs(dx[3:]).max())
    assert mismatch[1] < 0.04
    assert mismatch[0] / mismatch[1] == pytest.approx(2.0, rel=0.1)


def test_default_channels_are_stable_at_50_hz():
    for controller in ("smc", "ladrc"):
        cfg = replace(FlightConfig(), controller=controller)
        for channel in ("lateral", "longitudinal"):
            assert spectral_radius(channel, cfg)[0] < 1.0, (controller, channel)


def test_root_causes_are_linear_instabilities():
    d = FlightConfig()
    # Without the input-lag model the altitude loop is unstable (the z3 positive feedback).
    no_lag = replace(d, longitudinal=replace(d.longitudinal, input_lag_s=0.0))
    assert spectral_radius("longitudinal", no_lag)[0] > 1.0
    # The law as printed, its relays left out: the altitude loop (no lag model) is unstable too.
    assert spectral_radius("longitudinal", FlightConfig.as_printed())[0] > 1.0
    # Course over ground as ξ1: the heading loop goes unstable through the payload's lateral
    # pendulum (docs/control.md §7.5, ≈ 1.1 rad/s); heading feedback is stable.
    rho, freq = spectral_radius("lateral", replace(d, lateral_feedback="course"))
    assert rho > 1.0 and 0.8 < freq < 1.6


def _with_smc(flight: FlightConfig, channel: str, **changes) -> FlightConfig:
    cfg = getattr(flight, channel)
    return replace(flight, **{channel: replace(cfg, smc=replace(cfg.smc, **changes))})


def test_a_boundary_layer_relay_is_in_the_map_a_true_relay_is_not():
    d = FlightConfig()
    for channel in ("lateral", "longitudinal"):
        layered = _with_smc(d, channel, boundary_layer=0.1)
        rho = analyse(channel, layered).rho
        k2 = getattr(layered, channel).smc.k2
        # Slope k2/φ_σ from 0.5 or 1 to four times that: far more than the map's rounding (1e-15).
        assert abs(analyse(channel, _with_smc(layered, channel, k2=4 * k2)).rho - rho) > 1e-6
        assert RELAY_SIGMA not in analyse(channel, layered).relays_excluded
        # φ_σ = 0 (the altitude default): k2 sgn σ is a true relay, outside the map, and said to be.
        plain = _with_smc(d, channel, boundary_layer=0.0)
        bare = analyse(channel, plain)
        assert bare.relays_excluded == (RELAY_SIGMA,)
        assert analyse(channel, _with_smc(plain, channel, k2=4.0)).rho == bare.rho


def test_the_law_as_printed_is_a_number_not_a_differentiated_jump():
    """As printed both relays have no boundary layer: left out, the row is a loop's ρ (it was
    2.5·10⁵ and 8.4·10⁶ when sgn(e1) was differentiated across its jump)."""
    for channel in ("lateral", "longitudinal"):
        s = analyse(channel, FlightConfig.as_printed())
        assert s.relays_excluded == (RELAY_SIGMA, RELAY_E1)
        assert math.isfinite(s.rho) and 0.9 < s.rho < 1.1, (channel, s)


def test_the_loop_is_the_channel_s_not_the_other_subsystem_s_modes():
    """At symmetric level trim thrust does not move the lateral plant: its open-loop pendulum
    mode (−0.094 ± 1.15j /s) is in the altitude map, but no altitude gain moves it, and it
    used to be reported as the LADRC altitude loop's dominant mode (ρ 0.998122 at 1.15 rad/s)."""
    f = replace(FlightConfig(), controller="ladrc")
    base = analyse("longitudinal", f)
    assert abs(base.freq_rad_s - 1.15) > 0.1
    lon = f.longitudinal
    faster = replace(f, longitudinal=replace(lon, ladrc=LadrcGains(2 * lon.ladrc.omega_c)))
    assert abs(analyse("longitudinal", faster).rho - base.rho) > 1e-4  # measured 1e-3


def test_the_map_is_checked_linear_at_its_step():
    s = analyse("lateral", FlightConfig())
    assert s.nonlinearity < 1e-12  # rounding only: the step is inside φ_e = 0.1 rad
    # A unit step in heading moves e1 by ~1 rad, ten times φ_e: not linear, and refused.
    with pytest.raises(ArithmeticError, match="boundary layer"):
        analyse("lateral", FlightConfig(), eps=1.0)


def test_sensitivity_has_one_row_per_gain_and_factor_at_any_rate():
    for controller, rate in (("smc", 50.0), ("ladrc", 1.0)):
        flight = replace(FlightConfig(), controller=controller, control_rate_hz=rate)
        cases = sensitivity(flight, "longitudinal", factors=(0.5, 2.0))
        assert [(c.gain, c.factor) for c in cases] == [(g, f) for g in gains(controller) for f in (0.5, 2.0)]
        # Finite, and a discrete mode's frequency is at most Nyquist's, π × the rate.
        assert all(math.isfinite(c.rho) and 0 <= c.freq_rad_s <= math.pi * rate + 1e-9 for c in cases)
    lateral = {c.gain: c.note for c in sensitivity(FlightConfig(), "lateral")}  # φ_σ 0.1, no lag
    altitude = {c.gain: c.note for c in sensitivity(FlightConfig(), "longitudinal")}  # φ_σ = 0
    assert lateral["k2"] == "" and "0" in lateral["input_lag_s"] and lateral["omega_o"] == ""
    assert "relay" in altitude["k2"]


def test_stability_command_prints_json():
    out = subprocess.run(
        [sys.executable, "-m", "ppf", "experiment", "stability", "--control-rate", "1", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["control_rate_hz"] == 1.0
    for controller in ("smc", "ladrc"):
        for channel in ("lateral", "longitudinal"):
            r = data[controller][channel]
            assert math.isfinite(r["rho"]) and len(r["sensitivity"]) == 2 * len(gains(controller))
