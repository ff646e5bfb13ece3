"""``ppf experiment NAME``: the paper's scenarios in-process, with metrics, figures and a report."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

from ppf.autopilot.config import GAIN_SET_NAMES

from .report import json_safe, short

NAMES = ("circle", "s-path", "monte-carlo", "hil", "robust", "all", "tune", "wind-bound", "stability")
ACTUATORS = ("realistic", "ideal")  # scenarios.ACTUATORS, not imported: it loads the model


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="the paper's scenarios in-process (circle, s-path, monte-carlo, hil, all; tune, wind-bound, "
        "stability)",
        description="Fly the paper's scenarios with the flight computer and the 8-DOF model in one "
        "process, deterministically, and report the tracking metrics.",
    )
    p.add_argument("name", choices=NAMES)
    p.add_argument("--controller", choices=("smc", "ladrc", "both"), default="both")
    p.add_argument("--out", metavar="DIR", help="write figures, metrics.json and report.md here")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--duration", type=float, metavar="S", help="seconds to fly (default 400)")
    p.add_argument("--radius", type=float, metavar="M", help="circle radius (default 120 m)")
    p.add_argument(
        "--wind", metavar="N,E,D", help="wind step in m/s NED (circle default 1,2,0); 0,0,0 for none"
    )
    p.add_argument("--wind-time", type=float, metavar="S", help="time of the wind step (default 200 s)")
    p.add_argument("--payload-mass", type=float, metavar="KG", help="payload mass (default 76.5 kg)")
    p.add_argument("--control-rate", type=float, metavar="HZ", help="controller rate (default 50, hil 1)")
    p.add_argument(
        "--gps-rate",
        type=float,
        metavar="HZ",
        help="GPS rate, up to the control rate (default: the control rate)",
    )
    p.add_argument(
        "--gains",
        choices=GAIN_SET_NAMES,
        help="gain set (default: the one made for the control and GPS rates)",
    )
    p.add_argument(
        "--actuators",
        choices=ACTUATORS,
        default="realistic",
        help="realistic: the model's brake slew and thrust lag, commands rate-limited to match "
        "(default); ideal: the paper's idealised plant, no actuator lag, slew or rate limit",
    )
    p.add_argument("--gps-noise", type=float, default=0.0, metavar="M", help="1-σ GPS position noise")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--law", choices=("paper", "no_beta2"), help="SMC law variant")
    p.add_argument("--as-printed", action="store_true", help="the paper's controller exactly as printed")
    p.add_argument("--lateral-feedback", choices=("heading", "course"))
    p.add_argument("--no-crab", action="store_true", help="heading feedback without crab compensation")
    p.add_argument("--k-e", type=float, metavar="M", help="guidance length k_e (default 20 m)")
    p.add_argument(
        "--reaction",
        metavar="S,S,…",
        help="wind-bound: the bound when the brake stays the controller's own for the first S seconds",
    )
    p.add_argument("--runs", type=int, default=50, help="monte-carlo runs (default 50)")
    p.add_argument("--workers", type=int, help="monte-carlo local processes (default: all cores)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run monte-carlo on a dask cluster")
    p.set_defaults(handler=run)


def _vector(text: str, name: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--{name}: expected N,E,D in m/s, got {text!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"--{name}: expected three finite numbers N,E,D, got {text!r}")
    return v  # type: ignore[return-value]


def _positive(args: argparse.Namespace, name: str) -> None:
    value = getattr(args, name.replace("-", "_"))
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"--{name}: must be > 0, got {value!r}")


def build(name: str, args: argparse.Namespace):
    from ppf.autopilot.flight import FlightConfig

    from .scenarios import BUILDERS

    for option in ("duration", "radius", "payload-mass", "control-rate", "gps-rate", "k-e", "wind-time"):
        _positive(args, option)
    kw: dict = {}
    if args.radius is not None:
        if name == "s-path":
            raise ValueError("--radius: the s-path has no circle")
        kw["radius_m"] = args.radius
        kw["center_ne"] = (0.0, args.radius)
    scenario = BUILDERS["circle" if name == "monte-carlo" else name](**kw)  # monte-carlo varies the circle
    flight = FlightConfig.as_printed() if args.as_printed else scenario.flight
    rate = args.control_rate or scenario.control_rate_hz
    # The semi-physical rig's GPS stays at 1 Hz when its control rate is raised (an IMU at that rate).
    gps_rate = args.gps_rate or (scenario.gps_rate_hz or scenario.sensor_rate_hz if name == "hil" else rate)
    if gps_rate > rate:
        raise ValueError(f"--gps-rate: at most the control rate ({rate:g} Hz), got {gps_rate:g}")
    if args.gains:
        flight = flight.with_gains(args.gains)
    elif not args.as_printed and (args.control_rate or args.gps_rate):
        flight = flight.for_rates(rate, gps_rate)
    if args.law:
        flight = flight.with_law(args.law)
    if args.lateral_feedback:
        flight = replace(flight, lateral_feedback=args.lateral_feedback)
    if args.no_crab:
        flight = replace(flight, crab_compensation=False)
    if args.k_e is not None:
        flight = replace(flight, k_e_m=args.k_e)
    changes: dict = {"flight": flight, "seed": args.seed, "actuators": args.actuators}
    if args.duration is not None:
        changes["duration_s"] = args.duration
    if args.wind is not None:
        w = _vector(args.wind, "wind")
        changes["wind_ned_m_s"] = None if not any(w) else w
    if args.wind_time is not None:
        changes["wind_time_s"] = args.wind_time
    if args.payload_mass is not None:
        changes["payload_mass_kg"] = args.payload_mass
    if args.control_rate is not None:
        changes["control_rate_hz"] = changes["sensor_rate_hz"] = args.control_rate
    if gps_rate < rate:
        changes["gps_rate_hz"] = gps_rate
    if args.gps_noise:
        if not (math.isfinite(args.gps_noise) and args.gps_noise >= 0):
            raise ValueError(f"--gps-noise: must be >= 0, got {args.gps_noise!r}")
        changes["gps_noise_m"] = args.gps_noise
    return replace(scenario, **changes)


def run(args: argparse.Namespace) -> int:
    from . import montecarlo
    from .report import render

    if args.name == "tune":
        return _tune(args)
    controllers = ("smc", "ladrc") if args.controller == "both" else (args.controller,)
    if args.name == "wind-bound":
        return _wind_bound(args, controllers)
    if args.name == "stability":
        return _stability_cli(args, controllers)
    names = ("circle", "s-path", "monte-carlo", "hil", "robust") if args.name == "all" else (args.name,)
    out = Path(args.out) if args.out else None
    results: dict[str, dict] = {}
    sections: dict[str, dict] = {}
    variants = bound = None
    for name in names:
        scenario = build(name, args)
        if name == "robust":
            results[name] = sections[name] = {c: _robust(scenario, c, args) for c in controllers}
            continue
        if name == "monte-carlo":
            per = {}
            series = {}
            for c in controllers:
                runs = montecarlo.run(c, args.runs, args.seed, args.workers, args.scheduler, base=scenario)
                series[c] = [r.pop("_series") for r in runs]
                per[c] = montecarlo.summary(runs)
            results[name] = per
            sections[name] = {
                c: {k: v for k, v in m.items() if not isinstance(v, list)} for c, m in per.items()
            }
            if out:
                from ppf.figures import monte_carlo_figure

                monte_carlo_figure(series, out)
            continue
        per, logs = {}, {}
        for c in controllers:
            per[c], logs[c] = scenario.run(c)
        results[name] = per
        sections[name] = per
        if out:
            from ppf.figures import scenario_figures

            scenario_figures(name, scenario.path, logs, out)
            if name == "circle":
                from .bound import wind_step_bound

                variants = _variants(scenario)
                if scenario.wind_ned_m_s is not None:
                    bound = wind_step_bound(scenario, controllers, seed=args.seed)
    payload = results[names[0]] if len(names) == 1 else results
    if out:
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(json_safe(payload), indent=2), encoding="utf-8")
        (out / "report.md").write_text(render(sections, variants, _stability(), bound), encoding="utf-8")
        print(f"wrote {out}/report.md, metrics.json and figures", file=sys.stderr)
    if args.json:
        print(json.dumps(json_safe(payload), indent=2))
    elif not out:
        for name, per in results.items():
            print(f"{name}:")
            for c, m in per.items():
                shown = {k: v for k, v in m.items() if not isinstance(v, list)}
                print(f"  {c}: " + ", ".join(f"{k}={short(v)}" for k, v in shown.items()))
    return 0


def _robust(scenario, controller: str, args: argparse.Namespace) -> dict:
    """RMS e_p (truth, t ≥ 100 s) over the robust scenario's seeds, from ``--seed`` on."""
    from . import montecarlo
    from .scenarios import ROBUST_SEEDS

    runs = montecarlo.run_seeds(scenario, controller, range(args.seed, args.seed + ROBUST_SEEDS),
                                args.workers, args.scheduler)  # fmt: skip
    rms = [r["rms_cross_track_m"] for r in runs]
    return {
        "seeds": ROBUST_SEEDS,
        "rms_cross_track_m": rms,
        "rms_cross_track_mean_m": sum(rms) / len(rms),
        "rms_cross_track_max_m": max(rms),
        "rms_altitude_error_max_m": max(r["rms_altitude_error_m"] for r in runs),
        # None when the flights end before the wind steps
        "lateral_max_after_wind_max_m": max(
            (r.get("lateral_max_after_wind_m", math.nan) for r in runs), default=math.nan
        ),
    }


def _wind_bound(args: argparse.Namespace, controllers: tuple[str, ...]) -> int:
    from .bound import wind_step_bound
    from .report import bound_lines

    scenario = build("circle", args)
    if args.reaction:
        return _reaction(scenario, controllers, args)
    result = wind_step_bound(scenario, controllers, seed=args.seed)
    if args.json:
        print(json.dumps(json_safe(result), indent=2))
        return 0
    print("\n".join(bound_lines(result)))
    return 0


def _reaction(scenario, controllers: tuple[str, ...], args: argparse.Namespace) -> int:
    """``wind-bound --reaction D,D,…``: the bound when the brake stays each controller's own for
    the first D seconds after the step (what a late reaction costs)."""
    from .bound import reaction_sweep

    try:
        delays = tuple(float(d) for d in args.reaction.split(","))
    except ValueError:
        raise ValueError(f"--reaction: seconds separated by commas, got {args.reaction!r}") from None
    if not all(math.isfinite(d) and d >= 0 for d in delays):
        raise ValueError(f"--reaction: each delay must be >= 0 s, got {args.reaction!r}")
    result = {c: reaction_sweep(scenario, c, delays) for c in controllers}
    if args.json:
        print(json.dumps(json_safe(result), indent=2))
        return 0
    for c, rows in result.items():
        shown = ", ".join(f"{r['reaction_s']:g} s: {r['bound_lateral_max_after_wind_m']:.2f} m" for r in rows)
        print(f"{c}: reacting late, the best peak |e_p| after the wind step is {shown}")
    return 0


def _tune(args: argparse.Namespace) -> int:
    from .tuning import defaults_match, tune

    gains = args.gains or "50hz"
    result = tune(args.workers, gains=gains)
    match = defaults_match(result["choice"], gains)
    if args.json:
        print(json.dumps({"gains": gains, "choice": result["choice"], "defaults_match": match}, indent=2))
        return 0
    for channel, c in result["choice"].items():
        verdict = f"matches the {gains} set" if match[channel] else f"DIFFERS from the {gains} set"
        smc = ", ".join(f"{k} = {v}" for k, v in c["smc"].items()) or "Table 2"
        print(
            f"{gains} {channel}: observer ω_o = {c['omega_o']} rad/s, b0 = {c['b0']}, input lag "
            f"{c['input_lag_s']} s; SMC {smc}; LADRC ω_c = {c['ladrc_omega_c']} rad/s "
            f"(cost SMC {c['cost_smc']:.3f}, LADRC {c['cost_ladrc']:.3f}); {verdict}"
        )
    return 0


def _variants(scenario) -> list[tuple[str, dict]]:
    """The circle re-flown with each design choice switched, to show its effect."""
    from ppf.autopilot.flight import FlightConfig

    base = scenario.flight
    cases = [
        ("ppf defaults (SMC)", base, "smc"),
        ("ppf defaults (LADRC)", base, "ladrc"),
        ("law as printed (FlightConfig.as_printed)", FlightConfig.as_printed(), "smc"),
        ("eq. 12 with −β2ε1, otherwise defaults", base.with_law("paper"), "smc"),
        ("LESO without the input-lag model", _no_lag(base), "smc"),
        ("heading relay without its boundary layer (φ_σ = 0)", _no_sigma_layer(base), "smc"),
        ("lateral feedback: course over ground", replace(base, lateral_feedback="course"), "smc"),
        ("heading without crab compensation", replace(base, crab_compensation=False), "smc"),
        ("measured crab, with its rate", replace(base, crab_rate_compensation=True), "smc"),
        ("crab from the wind triangle", replace(base, crab_source="wind"), "smc"),
        (
            "crab from the wind triangle, with its rate",
            replace(base, crab_source="wind", crab_rate_compensation=True),
            "smc",
        ),
        ("k_e = 10 m", replace(base, k_e_m=10.0), "smc"),
        ("k_e = 40 m", replace(base, k_e_m=40.0), "smc"),
    ]
    return [(label, replace(scenario, flight=cfg).run(c)[0]) for label, cfg, c in cases]


def _stability() -> list:
    """The report's table: (label, lateral, longitudinal :class:`stability.Stability`) per case."""
    from ppf.autopilot.flight import FlightConfig

    from .stability import analyse

    d = FlightConfig()  # the 50 Hz gain set
    one_hz = d.for_rates(1.0)  # the 1 Hz gain set
    cases = [
        ("50 Hz set, SMC, 50 Hz", d),
        ("50 Hz set, LADRC, 50 Hz", replace(d, controller="ladrc")),
        ("law as printed, 50 Hz", FlightConfig.as_printed()),
        ("50 Hz set without the input-lag model", _no_lag(d)),
        ("50 Hz set, SMC, flown at 10 Hz", replace(d, control_rate_hz=10.0)),
        ("50 Hz set, SMC, flown at 2 Hz", replace(d, control_rate_hz=2.0)),
        ("50 Hz set, SMC, flown at 1 Hz", replace(d, control_rate_hz=1.0)),
        ("50 Hz set, LADRC, flown at 1 Hz", replace(d, controller="ladrc", control_rate_hz=1.0)),
        ("1 Hz set, SMC, 1 Hz", one_hz),
        ("1 Hz set, LADRC, 1 Hz", replace(one_hz, controller="ladrc")),
    ]
    return [(label, analyse("lateral", c), analyse("longitudinal", c)) for label, c in cases]


def _stability_cli(args: argparse.Namespace, controllers: tuple[str, ...]) -> int:
    """Each channel's linear stability and its sensitivity to each gain (×0.5, ×2), per controller,
    for the circle's flight with the options given (--control-rate, --as-printed, --law, ...)."""
    from dataclasses import asdict

    from .stability import CHANNELS, SYMBOLS, analyse, sensitivity

    scenario = build("circle", args)
    flight = replace(scenario.flight, control_rate_hz=scenario.control_rate_hz)
    result: dict = {"control_rate_hz": flight.control_rate_hz}
    for c in controllers:
        fc = replace(flight, controller=c)
        result[c] = {}
        for channel in CHANNELS:
            base = asdict(analyse(channel, fc))
            base["sensitivity"] = [asdict(case) for case in sensitivity(fc, channel)]
            result[c][channel] = base
    if args.json:
        print(json.dumps(json_safe(result), indent=2))
        return 0
    print(
        f"linear stability at {flight.control_rate_hz:g} Hz: spectral radius ρ (< 1 stable), "
        "the dominant mode's growth rate ln ρ / T in 1/s, its frequency in rad/s"
    )
    for c in controllers:
        for channel in CHANNELS:
            r = result[c][channel]
            relays = ", ".join(r["relays_excluded"]) or "none"
            print(f"{c} {channel}: {_mode(r)}", end="")
            print(f" (relays excluded: {relays})")
            by_gain: dict[str, list[dict]] = {}
            for case in r["sensitivity"]:
                by_gain.setdefault(case["gain"], []).append(case)
            for gain, cases in by_gain.items():
                shown = "; ".join(f"×{k['factor']:g}: {_mode(k)}" for k in cases)
                note = f"  ({cases[0]['note']})" if cases[0]["note"] else ""
                base_value = cases[0]["value"] / cases[0]["factor"]
                print(f"  {SYMBOLS[gain]} = {base_value:.4g}  {shown}{note}")
    return 0


def _mode(r: dict) -> str:
    return f"ρ {r['rho']:.6f}, {r['growth_per_s']:+.3g}/s at {r['freq_rad_s']:.3g} rad/s"


def _no_sigma_layer(cfg):
    lat = cfg.lateral
    return replace(cfg, lateral=replace(lat, smc=replace(lat.smc, boundary_layer=0.0)))


def _no_lag(cfg):
    return replace(
        cfg,
        lateral=replace(cfg.lateral, input_lag_s=0.0),
        longitudinal=replace(cfg.longitudinal, input_lag_s=0.0),
    )
