"""The in-process flight compiled end to end: model, sensors and flight computer in one numba loop.

Owns :func:`fly_compiled`, the fast path of :func:`ppf.experiments.runner.fly`: the same flight,
tick for tick and bit for bit (``tests/test_compiled.py``), with no Python between the ticks. Each
tick it samples the sensors (:class:`ppf.sitl.sensors.Sensors`' schedule, GPS at its own rate,
seeded noise drawn beforehand from the same stream in the same order), holds the position through
a GPS outage as the runner does, steps the compiled flight computer
(:func:`ppf.autopilot.compiled.step_kernel`) and integrates the model over the control period
(:func:`ppf.sitl.model.integrator.integrate`), logging what :class:`~.runner.FlightLog` keeps.

It flies what the runner flies without MAVLink: a setup with ``mavlink_home`` (MAVLink or NMEA
quantisation, done by the Python codecs) or a wind that depends on position (sampled where the
vehicle is) goes through the runner's Python loop, with the compiled flight computer in it.
The wind is sampled beforehand for every model step (:meth:`WindField.sample`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit

from ppf.autopilot.compiled import (
    L_CROSS,
    L_FINISHED,
    L_SEGMENT,
    S_ALT_REF,
    S_ALT_TARGET,
    S_HAS_ALT_TARGET,
    S_HAS_LAST,
    S_LAST,
    CompiledFlightComputer,
    pack_path,
    project_segment,
    step_kernel,
)
from ppf.protocol.sensors import GPS_FIX_3D, GPS_NO_FIX
from ppf.sitl.model.dynamics import N_STATE
from ppf.sitl.model.integrator import LinesSlackWarning, SimulationDivergedError, integrate

# What the kernel says when it stops early.
DONE, DIVERGED, BAD_COMMAND = 0, 1, 2


def can_fly(setup) -> bool:
    """Whether :func:`fly_compiled` flies this setup (else the runner's Python loop does)."""
    return setup.mavlink_home is None and (setup.wind is None or not setup.wind.position_dependent)


@njit(cache=True)
def _velocity_ned(x):
    """dynamics.velocity_ned_of: C_pnᵀ V_p, in the same operations."""
    phi, theta, psi, u, v, w = x[3], x[4], x[5], x[8], x[9], x[10]
    cf, sf, ct, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    return (
        ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w,
        ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w,
        -st * u + sf * ct * v + cf * ct * w,
    )


@njit(cache=True)
def _fly(
    fc_c, fc_s, mission, owners, own, events, reached, path,
    x0, act0, cs, dt, steps_per_tick, tick_times, winds,
    period, gps_period, pos_noise, vel_noise, noisy_pos, noisy_vel, outages, thrust_max,
    out_states, out_commands, out_cross, out_alt_ref, out_alt_target, out_segment, out_complete, out_tension,
):  # fmt: skip
    """The runner's loop (see :func:`ppf.experiments.runner.fly`), all ticks. Returns
    (status, tick, model steps done in that tick)."""
    spt = steps_per_tick
    x = x0.copy()
    act = act0.copy()
    commands = np.empty((spt, 3))
    states = np.empty((spt + 1, N_STATE))
    applied = np.empty((spt, 3))
    tension = np.empty(spt)
    separate_gps = math.isfinite(gps_period)
    next_t = -math.inf
    have_sample = False
    next_gps_t = -math.inf
    have_gps = False
    gps_t = 0.0
    pos = np.zeros(3)
    vel = np.zeros(3)
    att = np.zeros(3)
    i_noise = 0
    have_fix = False
    fix_pos = np.zeros(3)
    fix_vel = np.zeros(3)
    fix_sampled = 0.0  # when the last fix's position was sampled (its t − age)
    complete = False
    for k in range(tick_times.shape[0]):
        t = tick_times[k]
        # Sensors.sample: due at its rate; the GPS part at its own.
        if not have_sample or t >= next_t - 1e-9:
            att[0], att[1], att[2] = x[3], x[4], x[5]
            if not separate_gps or not have_gps or t >= next_gps_t - 1e-9:
                vn, ve, vd = _velocity_ned(x)
                pos[0], pos[1], pos[2] = x[0], x[1], x[2]
                vel[0], vel[1], vel[2] = vn, ve, vd
                for j in range(3):  # only where there is noise: x + 0.0 would turn −0.0 into 0.0
                    if noisy_pos:
                        pos[j] = pos[j] + pos_noise[i_noise, j]
                    if noisy_vel:
                        vel[j] = vel[j] + vel_noise[i_noise, j]
                i_noise += 1
                if separate_gps:
                    gps_t = t
                    next_gps_t = (next_gps_t if math.isfinite(next_gps_t) else t) + gps_period
                    have_gps = True
            have_sample = True
            next_t = (next_t if math.isfinite(next_t) else t) + period
        age = t - gps_t if separate_gps else 0.0
        fix = GPS_FIX_3D
        m_pos0, m_pos1, m_pos2, m_vel0, m_vel1, m_vel2 = pos[0], pos[1], pos[2], vel[0], vel[1], vel[2]
        in_outage = False
        for i in range(outages.shape[0]):
            if outages[i, 0] <= t < outages[i, 1]:
                in_outage = True
        measured = True
        if not in_outage:
            have_fix = True
            fix_pos[:] = pos
            fix_vel[:] = vel
            fix_sampled = t - age
        elif have_fix:  # no fix: the position and velocity stop where they were
            m_pos0, m_pos1, m_pos2 = fix_pos[0], fix_pos[1], fix_pos[2]
            m_vel0, m_vel1, m_vel2 = fix_vel[0], fix_vel[1], fix_vel[2]
            fix = GPS_NO_FIX
            age = t - fix_sampled
        else:
            measured = False
        if measured:
            left, right, thrust = step_kernel(
                fc_c, fc_s, mission, owners, own, events, reached, t, m_pos0, m_pos1, m_pos2,
                m_vel0, m_vel1, m_vel2, att[0], att[1], att[2], fix, age,
            )  # fmt: skip
            delta_a, thrust = right - left, min(thrust_max, thrust)
        else:
            delta_a, thrust = 0.0, 0.0
        out_states[k] = x
        out_commands[k, 0], out_commands[k, 1], out_commands[k, 2] = delta_a, 0.0, thrust
        has_last = fc_s[S_HAS_LAST] > 0.0
        if has_last:
            out_cross[k] = fc_s[S_LAST + L_CROSS]
        else:  # before control: segment 0's projection, as the runner takes it
            out_cross[k] = project_segment(path, 0, x[0], x[1], 0.0, False)[1]
        out_alt_ref[k] = fc_s[S_ALT_REF]
        out_alt_target[k] = fc_s[S_ALT_TARGET] if fc_s[S_HAS_ALT_TARGET] > 0.0 else math.nan
        out_segment[k] = int(fc_s[S_LAST + L_SEGMENT]) if has_last else 0
        complete = complete or (has_last and fc_s[S_LAST + L_FINISHED] > 0.0)
        out_complete[k] = complete
        # Simulator.hold: the command over the control period.
        if not (math.isfinite(delta_a) and math.isfinite(thrust)):
            return BAD_COMMAND, k, 0
        for j in range(spt):
            commands[j, 0], commands[j, 1], commands[j, 2] = delta_a, 0.0, thrust
        done = integrate(x, act, commands, winds[k * spt : (k + 1) * spt], dt, cs, states, applied, tension)
        out_tension[k * spt : (k + 1) * spt] = tension
        if done < spt:
            return DIVERGED, k, done
        x[:] = states[spt]
        act[:] = applied[spt - 1]
    return DONE, tick_times.shape[0], 0


def fly_compiled(setup, fc: CompiledFlightComputer, sim, sensors, log) -> None:
    """Fly ``setup`` with the compiled loop into ``log`` (a :class:`~.runner.FlightLog`), from
    the simulator, sensors and flight computer the runner made."""
    cfg = setup.flight
    spt = round(cfg.dt_s / setup.dt_s)
    n_ticks = round(setup.duration_s / cfg.dt_s)
    # Simulator time: t0 + steps·dt at each tick; the wind at each step's start, as Simulator._run.
    tick_times = sim.t_s + (np.arange(n_ticks) * spt).astype(float) * sim.dt_s
    step_times = (tick_times[:, None] + np.arange(spt)[None, :] * sim.dt_s).ravel()
    if setup.wind is not None:
        winds = setup.wind.sample(step_times, sim.x[0:3].copy())
        if not np.isfinite(winds).all():
            bad = step_times[np.flatnonzero(~np.isfinite(winds).all(axis=1))[0]]
            raise ValueError(f"wind: the wind field returned a non-finite value near t={bad:.3f} s")
    else:
        winds = np.zeros((len(step_times), 3))
    # The sensors' noise, drawn as Sensors._gps draws it: per GPS sample, position then velocity.
    sc = sensors.cfg
    n_draw = 3 * (sc.gps_noise_m > 0) + 3 * (sc.gps_velocity_noise_m_s > 0)
    z = sensors.rng.normal(0.0, 1.0, (n_ticks, n_draw)) if n_draw else np.zeros((n_ticks, 0))
    pos_noise, vel_noise = np.zeros((n_ticks, 3)), np.zeros((n_ticks, 3))
    if sc.gps_noise_m > 0:
        pos_noise = 0.0 + sc.gps_noise_m * z[:, :3]  # Generator.normal(loc, σ) is loc + σ·z
    if sc.gps_velocity_noise_m_s > 0:
        vel_noise = 0.0 + sc.gps_velocity_noise_m_s * z[:, n_draw - 3 :]
    gps_period = math.nan if sensors.gps_period is None else sensors.gps_period
    outages = np.array(setup.gps_outages, dtype=float).reshape(-1, 2)
    n_steps = n_ticks * spt
    states = np.empty((n_ticks, N_STATE))
    commands = np.empty((n_ticks, 3))
    cross, alt_ref, alt_target = np.empty(n_ticks), np.empty(n_ticks), np.empty(n_ticks)
    segment, complete = np.empty(n_ticks, dtype=np.int64), np.empty(n_ticks, dtype=np.bool_)
    tension = np.empty(n_steps)
    status, k, done = _fly(
        *fc.kernel_arrays(), pack_path(setup.path),
        sim.x, sim.actuators, sim._cs, sim.dt_s, spt, tick_times, winds,
        sensors.period, gps_period, pos_noise, vel_noise, sc.gps_noise_m > 0, sc.gps_velocity_noise_m_s > 0,
        outages, setup.params.thrust_max,
        states, commands, cross, alt_ref, alt_target, segment, complete, tension,
    )  # fmt: skip
    if status == BAD_COMMAND:
        raise ValueError(f"command: expected 3 finite values, got {tuple(commands[k])!r}")
    _note_slack(tension[: k * spt].reshape(k, spt), step_times)
    if status == DIVERGED:
        t_bad = tick_times[k] + (done + 1) * sim.dt_s
        raise SimulationDivergedError(
            f"the state became non-finite at t = {t_bad:.3f} s (step {k * spt + done + 1})"
        )
    log.t_s, log.states, log.commands = tick_times, states, commands
    log.cross_track_m, log.alt_ref_m, log.alt_target_m = cross, alt_ref, alt_target
    log.segment, log.mission_complete = segment, complete


def _note_slack(tension: np.ndarray, step_times: np.ndarray) -> None:
    """Simulator._note_tension after each control period (rows of ``tension``): a warning at
    the first slack step of a period with one, unless the period before ended slack."""
    slack = tension <= 0.0
    if not slack.any():
        return
    ended_slack = np.concatenate(([False], slack[:-1, -1]))
    spt = tension.shape[1]
    for k in np.flatnonzero(slack.any(axis=1) & ~ended_slack).tolist():
        i = k * spt + int(np.argmax(slack[k]))
        warnings.warn(
            f"suspension lines slack at t = {step_times[i]:.2f} s (line tension {tension.flat[i]:.1f} N): "
            "the model does not represent slack lines",
            LinesSlackWarning,
            stacklevel=4,
        )
