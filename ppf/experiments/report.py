"""report.md: our SMC and LADRC next to the paper's numbers, with the choices that produced them."""

from __future__ import annotations

import math

from .scenarios import PAPER

PROTOCOL = """\
## Tuning protocol and gain sets

`ppf experiment tune --gains NAME` (experiments/tuning.py) runs it for one gain set, at the
set's control and GPS rates, and says whether the set is its choice. Only the law differs
between the controllers: both share each channel's observer (ω_o, b0, modelled input lag),
the crab compensation, guidance (k_e = 20 m), prefilter and actuator limits; each law's own
gains are searched on a grid of the same kind (LADRC's ω_c; the SMC's where the set lists
them: at 50 Hz only the heading boundary layer φ_σ, Table 2 stays; at 1 Hz c0 and k_s). The
tuning flights are not acceptance scenarios: a straight line 40 m east of the start, and a
200 m circle flown counter-clockwise, both at 160 m with a (−1.5, 1, 0) m/s wind step at
150 s. Per channel, for each shared setting, the setting minimising best SMC cost + best
LADRC cost is chosen, then each law's best gains on it. Costs combine RMS error, the
post-wind peak, the calm-air peak, the largest error over the last 100 s or the settling
time, and penalties for saturation, chattering and non-convergence. The sets:
"""


def why_ladrc() -> str:
    """Why LADRC can be ahead: the two heading loops' poles with the shipped 50 Hz gains."""
    from ppf.autopilot.config import GAIN_SETS

    lat = GAIN_SETS["50hz"].lateral
    sm = lat.smc
    k = sm.k1 + (sm.k2 / sm.boundary_layer if sm.boundary_layer > 0 else 0.0)
    return f"""\
### Where LADRC is ahead, and why

On this model the heading loop's bandwidth is set by the plant (the brake turns the track
through yaw, heading and the payload's sideslip; a faster loop rings on the payload's lateral
pendulum), not by the law. With perfect cancellation of z3 the SMC's heading loop is
ë = −(c0 + k) ė − c0 k e, k = k1 + k2/φ_σ inside the boundary layer: poles at −c0 = −{sm.c0:g} and
−k = −{k:.2g} rad/s with Table 2's gains, one of them slow; LADRC's is a double pole at
−ω_c = −{lat.ladrc.omega_c:g} rad/s, where the protocol placed it for this plant. The protocol gives
both laws the observer that minimises their summed cost, and Table 2's SMC gains are not
searched at 50 Hz, so where the plant, not the robustness to a bounded disturbance, limits the
loop, LADRC's tuned bandwidth wins. The SMC's relay and integral earn their keep where the
disturbance is persistent (the Monte-Carlo over payload mass) rather than a step.
"""


BOUND = """\
## The wind step: what any brake command can do (`ppf experiment wind-bound`)

For each controller, from the truth state it flew the circle to at the wind step, the brake
is chosen by open-loop optimisation with perfect foresight of the wind (piecewise-constant
δa, the thrust as the controller commanded it, the model's own actuator dynamics), started
from the controller's own schedule, the brake held, full brake toward the new crab angle and
seeded random schedules. The wind carries the vehicle across the path at once, while the
brake turns the track only through yaw, heading and the payload's sideslip (half a unit of
brake moves it 3 cm in the first second), and the realistic brake slews at 1/s. Each
controller's peak is shown as a multiple of its own bound: how far feedback is from the best
any brake command could do from where it stood.
"""

UNITS = """\
## Unit interpretation

- Lateral: ξ1 is the payload heading in rad (the crab angle, course − heading from GPS, is
  added to the tracking error so the track, not the heading, is held); δa is normalised to
  [−1, 1]; b0 = 0.8 as printed (this model's ψ̈/δa is 0.30 rad/s² per unit, docs/model.md §8).
- Longitudinal: ξ1 is the altitude in m; the input is thrust in units of 10 N, so the paper's
  b0 = 0.12 is within 35 % of this model's ḧ/T = 0.089 per 10 N (docs/model.md §8). Thrust in
  newtons with b0 = 0.12 would be 13.5× off.
"""

CHANGES = """\
## Changes from the law as printed, and why

1. The plant's response lags the input (thrust: the payload pitches first, ḧ peaks ~1 s after
   a step; brake: the canopy must roll and yaw). A LESO built on ξ̈ = b0 u + ξ3 books the
   missing response as disturbance and −z3/b0 then cancels the input: positive feedback
   around a lag, seen as a 0.3 Hz thrust limit cycle between 0 and T_max. The altitude LESO
   is fed the applied thrust through a first-order model of that lag (1.0 s); the heading
   LESO's lag is the tuning protocol's choice too.
2. ∫k_s sgn(e1) is a relay integrator; against the same lag it limit-cycles. A boundary
   layer on e1 alone (φ = 10 m, 0.1 rad) makes it linear near the reference.
3. −β2 ε1 cancels the observer's own correction of z2 (law "no_beta2" drops it).
4. Commands respect the actuators' rates (brake 1/s, thrust 300 N/s), so the observer's
   input is what the actuators deliver.
5. Course over ground as ξ1 destabilises the heading loop: the course lags the heading
   through the payload's lateral pendulum (~1.1 rad/s).
6. Crab compensation: the heading reference is the course reference minus the crab angle,
   either measured (course − heading) or from the wind triangle of a low-passed wind
   estimate, whose rate can also feed the heading-rate reference. The protocol chooses.
7. A boundary layer on the σ relay (heading, φ_σ from the protocol): with a true relay the
   heading rides a 0.3–0.4 m limit cycle on the circle in calm air.
8. Gains per rate (gain sets), and an observer that predicts between GPS samples (multi-rate
   LESO): a loop tuned at 50 Hz is unstable at 1 Hz.
"""


def short(v) -> str:
    """A metric for a one-line summary."""
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def json_safe(obj):
    """Metrics as JSON can carry them: NaN and inf become null; keys starting with "_" (private
    series) are left out."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items() if not k.startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, tuple):
        return "–".join(_fmt(x) for x in v)
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, float):
        return "n/a" if math.isnan(v) else f"{v:.2f}"
    return str(v)


#: Where a scenario's figure for a paper metric lives when it is not under the metric's own name
#: (the Monte-Carlo's worst run).
PAPER_KEYS = {("monte-carlo", "lateral_max_after_wind_m"): "lateral_max_after_wind_m_max",
              ("monte-carlo", "altitude_settling_s"): "altitude_settling_s_max"}  # fmt: skip
EQUAL = 0.02  # within 2 % the two controllers are "level": below the spread of seeds and masses


def _ours(name: str, metric: str, m: dict):
    return m.get(PAPER_KEYS.get((name, metric), metric))


def comparison_table(sections: dict[str, dict[str, dict]]) -> str:
    """Every paper metric: ours beside the paper's for both controllers, which of ours is ahead
    (all of these are errors or times: lower is better), and whether our SMC meets the paper's."""
    rows = [
        "| scenario | metric | ours SMC | ours LADRC | paper SMC | paper LADRC | ahead (ours) "
        "| SMC vs paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, results in sections.items():
        for metric, (p_smc, p_ladrc) in PAPER.get(name, {}).items():
            smc, ladrc = (_ours(name, metric, results.get(c, {})) for c in ("smc", "ladrc"))
            ahead = "—"
            if (
                isinstance(smc, float)
                and isinstance(ladrc, float)
                and not (math.isnan(smc) or math.isnan(ladrc))
            ):
                if abs(smc - ladrc) <= EQUAL * max(abs(smc), abs(ladrc)):
                    ahead = "level"
                else:
                    ahead = "SMC" if smc < ladrc else "**LADRC**"
            limit = max(p_smc) if isinstance(p_smc, tuple) else p_smc
            meets = "—"
            if isinstance(smc, float) and limit is not None:
                meets = (
                    "n/a (never settles)" if math.isnan(smc) else ("met" if smc <= limit else "**not met**")
                )
            rows.append(
                f"| {name} | {metric} | {_fmt(smc)} | {_fmt(ladrc)} | {_fmt(p_smc)} | {_fmt(p_ladrc)} | "
                f"{ahead} | {meets} |"
            )
    return "\n".join(rows)


def gain_set_table() -> str:
    """The shipped gain sets (ppf.autopilot.config.GAIN_SETS), one row per set and channel."""
    from ppf.autopilot.config import GAIN_SETS

    def g(x: float) -> str:
        return f"{x:g}"

    rows = [
        "| set | control / GPS Hz | channel | ω_o | b0 | lag s | c0 | k1 | k2 | k_s | φ_σ | φ_e "
        "| LADRC ω_c | crab |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, gs in GAIN_SETS.items():
        for channel, ch in (("heading", gs.lateral), ("altitude", gs.longitudinal)):
            sm = ch.smc
            values = (ch.omega_o, ch.b0, ch.input_lag_s, sm.c0, sm.k1, sm.k2, sm.ks, sm.boundary_layer,
                      sm.boundary_layer_e1, ch.ladrc.omega_c)  # fmt: skip
            crab = gs.crab_source if channel == "heading" else ""
            rows.append(
                f"| `{name}` | {g(gs.control_rate_hz)} / {g(gs.gps_rate_hz)} | {channel} | "
                + " | ".join(g(v) for v in values)
                + f" | {crab} |"
            )
    return "\n".join(rows)


def scenario_table(name: str, results: dict[str, dict]) -> str:
    paper = PAPER.get(name, {})
    keys = list(dict.fromkeys([*paper, *next(iter(results.values())).keys()]))
    keys = [
        k for k in keys if not k.startswith("_") and not isinstance(next(iter(results.values())).get(k), list)
    ]
    head = "| metric | " + " | ".join(f"ours {c.upper()}" for c in results) + " | paper SMC | paper LADRC |"
    rows = [head, "|" + "---|" * (len(results) + 3)]
    for k in keys:
        p = paper.get(k, (None, None))
        ours = " | ".join(_fmt(results[c].get(k)) for c in results)
        rows.append(f"| {k} | {ours} | {_fmt(p[0])} | {_fmt(p[1])} |")
    return "\n".join(rows)


def stability_table(rows: list) -> str:
    """The linear-stability rows: (label, lateral, longitudinal :class:`stability.Stability`)."""
    out = [
        "## Linear closed-loop stability (experiments.stability)",
        "",
        "Spectral radius of the discrete closed loop, model linearised at level flight (< 1 is stable),",
        "and the frequency of its dominant mode. A relay with a boundary layer φ > 0 is linear inside",
        "it (slope gain/φ) and is in the map; a true relay (φ = 0) has no linearisation and is left",
        "out, named in the last column (what it does is a describing-function question).",
        "",
        "| configuration | lateral ρ | at rad/s | longitudinal ρ | at rad/s | relays excluded |",
        "|---|---|---|---|---|---|",
    ]
    for label, lat, lon in rows:
        if lat.relays_excluded == lon.relays_excluded:
            relays = ", ".join(lat.relays_excluded) or "none"
        else:
            per = (("lat", lat), ("lon", lon))
            relays = "; ".join(f"{name}: {', '.join(s.relays_excluded) or 'none'}" for name, s in per)
        modes = " | ".join(f"{s.rho:.4g} | {s.freq_rad_s:.3g}" for s in (lat, lon))
        out.append(f"| {label} | {modes} | {relays} |")
    return "\n".join(out) + "\n"


def bound_lines(bound: dict) -> list[str]:
    """One line per controller: its bound, the starts' results, its flown peak and the ratio."""
    pieces = f"{bound['piece_s']:g} s pieces"
    if bound["fine_s"] < bound["horizon_s"]:
        pieces += f" to {bound['fine_s']:g} s, {bound['coarse_piece_s']:g} s after"
    head = (
        f"Wind step {bound['wind_m_s']:.2f} m/s, {bound['actuators']} actuators, "
        f"{bound['horizon_s']:g} s horizon ({pieces}):"
    )
    lines = [head]
    for c, r in bound["controllers"].items():
        starts = ", ".join(f"{s['start']} {s['found_m']:.2f}" for s in r["starts"])
        paper = bound["paper_m"].get(c)
        lines.append(
            f"- {c.upper()}: from its state at the step no brake schedule found keeps |e_p| below "
            f"{r['bound_lateral_max_after_wind_m']:.2f} m (starts, m: {starts}); it flew "
            f"{r['lateral_max_after_wind_m']:.2f} m = {r['ratio_to_bound']:.2f}× its bound"
            + (f" (the paper: {paper:.2f} m)." if paper is not None else ".")
        )
    return lines


def bound_section(bound: dict) -> str:
    return BOUND + "\n" + "\n".join(bound_lines(bound)) + "\n"


def render(
    sections: dict[str, dict[str, dict]],
    variants: list[tuple[str, dict]] | None = None,
    stability: list | None = None,
    bound: dict | None = None,
) -> str:
    out = ["# ppf experiments: the paper's scenarios on the 8-DOF model", ""]
    out += ["## Against the paper", "", comparison_table(sections), "", why_ladrc()]
    for name, results in sections.items():
        out += [f"## {name}", "", scenario_table(name, results), ""]
    if variants:
        out += ["## Effect of each choice (circle, SMC unless stated)", "",
                "| variant | lateral max after wind m | lateral max before wind m | altitude settling s | "
                "saturation lat | chattering thrust N |", "|---|---|---|---|---|---|"]  # fmt: skip
        columns = (
            "lateral_max_after_wind_m",
            "lateral_max_before_wind_m",
            "altitude_settling_s",
            "saturation_fraction_lateral",
            "chattering_thrust_N",
        )
        for label, m in variants:
            out.append(f"| {label} | " + " | ".join(_fmt(m.get(k)) for k in columns) + " |")
        out.append("")
    if bound:
        out.append(bound_section(bound))
    if stability:
        out.append(stability_table(stability))
    out += [UNITS, CHANGES, PROTOCOL, gain_set_table(), ""]
    return "\n".join(out)
