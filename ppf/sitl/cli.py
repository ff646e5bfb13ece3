"""``ppf trim`` and ``ppf simulate``: the simulator's offline commands.

Owns: their options and output formatting. The numbers come from :mod:`sitl.model.trim` and
:mod:`sitl.model.integrator`; nothing here computes physics.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trim", help="steady-state numbers of the model (glide, level flight, turns)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--params",
        metavar="TOML",
        help="model parameters (default: the paper's Table 1, Set B; docs/model.md)",
    )
    p.set_defaults(handler=run_trim)

    p = sub.add_parser(
        "simulate",
        help="open-loop headless flight of the 8-DOF model from the paper's initial state",
        description="Fly the model open-loop (fixed brake and thrust) from the paper's initial "
        "state (h = 230 m, 8 m/s) and print the track.",
    )
    p.add_argument("--duration", type=float, default=120.0, metavar="S", help="seconds to fly (default 120)")
    p.add_argument(
        "--delta-a", type=float, default=0.0, help="asymmetric brake δa in [-1, 1] (+ = right turn)"
    )
    p.add_argument("--delta-s", type=float, default=0.0, help="symmetric brake δs in [0, 1]")
    p.add_argument("--thrust", type=float, default=0.0, metavar="N", help="thrust in newtons")
    p.add_argument(
        "--wind",
        action="append",
        default=[],
        metavar="N,E,D[@T]",
        help="wind in m/s NED, optionally from time T; repeat for a schedule (e.g. --wind 1,2,0@200)",
    )
    p.add_argument("--turbulence", choices=("light", "moderate", "severe"), help="add Dryden turbulence")
    p.add_argument("--seed", type=int, default=0, help="random seed for turbulence")
    p.add_argument("--dt", type=float, default=0.01, metavar="S", help="RK4 step (default 0.01 s)")
    p.add_argument("--every", type=float, default=10.0, metavar="S", help="print a row every S seconds")
    p.add_argument("--params", metavar="TOML", help="model parameters")
    p.add_argument("--out", metavar="CSV", help="write every step to a CSV file")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(handler=run_simulate)


def _params(path: str | None):
    from ppf.sitl.model import default_params, load_params

    return load_params(path) if path else default_params()


def run_trim(args: argparse.Namespace) -> int:
    from ppf.sitl.model.trim import format_report, trim_report

    report = trim_report(_params(args.params))
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    from ppf.sitl.model import PAPER_INITIAL_STATE, simulate
    from ppf.sitl.model.dynamics import velocity_ned
    from ppf.sitl.wind import parse_wind

    params = _params(args.params)
    for name in ("duration", "dt", "every"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"--{name}: must be a positive number of seconds, got {value!r}")
    command = (args.delta_a, args.delta_s, args.thrust)
    _check_command(command, params.thrust_max)
    wind = parse_wind(args.wind, turbulence=args.turbulence, seed=args.seed, altitude_m=230.0)
    tr = simulate(
        params, np.array(PAPER_INITIAL_STATE), args.duration, command=command, wind=wind, dt_s=args.dt
    )
    h = -tr.states[:, 2]
    if args.out:
        _write_csv(Path(args.out), tr)
    summary = {
        "duration_s": float(tr.t_s[-1]),
        "final": {
            "north_m": float(tr.states[-1, 0]),
            "east_m": float(tr.states[-1, 1]),
            "alt_m": float(h[-1]),
            "heading_deg": math.degrees(tr.states[-1, 5]),
        },
        "alt_lost_m": float(h[0] - h[-1]),
        "min_line_tension_N": float(tr.line_tension_N.min()),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print("    t s    north m     east m      alt m   ground m/s   sink m/s   heading °")
    v_ned = velocity_ned(tr.states)
    stride = max(1, round(args.every / args.dt))
    for k in range(0, len(tr.t_s), stride):
        x, v = tr.states[k], v_ned[k]
        print(
            f"{tr.t_s[k]:7.1f} {x[0]:10.1f} {x[1]:10.1f} {-x[2]:10.1f} {math.hypot(v[0], v[1]):12.2f} "
            f"{v[2]:10.2f} {math.degrees(x[5]) % 360:11.1f}"
        )
    print(f"altitude lost: {summary['alt_lost_m']:.1f} m in {summary['duration_s']:.0f} s", file=sys.stderr)
    return 0


def _check_command(command: tuple[float, float, float], thrust_max: float) -> None:
    d_a, d_s, thrust = command
    if not -1.0 <= d_a <= 1.0:
        raise ValueError(f"--delta-a: must be in [-1, 1], got {d_a!r}")
    if not (0.0 <= d_s <= 1.0 and d_s + abs(d_a) <= 1.0):
        raise ValueError(f"--delta-s: need 0 <= δs and δs + |δa| <= 1, got {d_s!r}")
    if not 0.0 <= thrust <= thrust_max:
        raise ValueError(f"--thrust: must be in [0, {thrust_max:.1f}] N, got {thrust!r}")


def _write_csv(path: Path, tr) -> None:
    from ppf.sitl.model.dynamics import STATE_NAMES

    n = len(tr.actuators)
    cols = np.column_stack([tr.t_s[:n], tr.states[:n], tr.actuators, tr.wind_ned_m_s, tr.line_tension_N])
    header = ",".join(
        [
            "t_s",
            *STATE_NAMES,
            "delta_left",
            "delta_right",
            "thrust_N",
            "wind_n_m_s",
            "wind_e_m_s",
            "wind_d_m_s",
            "line_tension_N",
        ]
    )
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.9g")
