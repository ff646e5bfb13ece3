"""report.md: our SMC and LADRC next to the paper's numbers, with the choices that produced them."""

from __future__ import annotations

import math

from .scenarios import PAPER

PROTOCOL = """\
## Tuning protocol

`ppf experiment tune` (experiments/tuning.py) runs it and says whether the defaults are its
choice. Only the law differs between the controllers: both share each channel's observer
(ω_o, modelled input lag), the crab compensation, guidance (k_e = 20 m), prefilter and
actuator limits; the SMC's law gains are Table 2 and are never searched. The tuning flights
are not acceptance scenarios: a straight line 40 m east of the start, and a 200 m circle
flown counter-clockwise, both at 160 m with a (−1.5, 1, 0) m/s wind step at 150 s. Per
channel, for each shared setting on the grid, the SMC and LADRC (at each ω_c) are flown;
the setting minimising SMC cost + best LADRC cost is chosen, then LADRC's best ω_c on it.
Costs combine RMS error, the post-wind peak, the largest error over the last 100 s or the
settling time, and penalties for saturation, chattering and non-convergence.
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
   LESO, at the protocol's lower ω_o = 2.5 rad/s, does best without one.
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
    out += [UNITS, CHANGES, PROTOCOL]
    return "\n".join(out)
