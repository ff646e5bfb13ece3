"""Where a lockstep tick goes: the per-tick budget of ``ppf sitl`` and ``ppf autopilot``.

``python -m ppf.benchmarks.tick_budget [--duration S] [--json]`` flies the circle on the full
stack (``ppf fly``'s processes, lockstep over loopback UDP, both logging) with each process run
under a timer: the functions that make up a tick are wrapped with ``time.perf_counter`` and
their *exclusive* time (a wrapped call inside another counts for itself, not its parent) is
summed per part, then divided by the ticks flown. What no part claims is ``other`` (the loop's
own code); the time blocked in ``select`` is ``waiting`` (the other process and the round trip).
The wrappers cost about 0.3 µs a call, so the figures are slightly high; docs/performance.md has
the table and how to read it.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import runpy
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

# Part name per wrapped function, for each process: (module, qualified name, part).
SITL_PARTS = [
    ("ppf.sitl.app", "Loop.run", "other"),
    ("ppf.sitl.vehicle", "SitlVehicle.advance", "model step"),
    ("ppf.sitl.sensors", "Sensors.sample", "sensors"),
    ("ppf.sitl.vehicle", "SitlVehicle.bundle", "packing"),
    ("ppf.transport.link", "Link.pack", "packing"),
    ("ppf.sitl.app", "Loop.log_truth", "logging"),
    ("ppf.sitl.app", "Loop.flush_log", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.frame", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.json", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.location", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.raw", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.text", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.geojson", "logging"),
    ("pymavlink.mavutil", "mavudp.write", "send"),
    ("ppf.transport.link", "Link.receive", "receive/parse"),
    ("ppf.sitl.app", "Loop._handle", "handle command"),
    ("selectors", "EpollSelector.select", "waiting"),
]
AUTOPILOT_PARTS = [
    ("ppf.autopilot.app", "Loop.run", "other"),
    ("ppf.transport.link", "Link.receive", "receive/parse"),
    ("ppf.autopilot.vehicle_link", "VehicleLink.on_message", "vehicle-state decode"),
    ("ppf.autopilot.vehicle_link", "VehicleLink._step", "vehicle-state decode"),  # counts the ticks
    ("ppf.autopilot.flight", "FlightComputer.step", "flight computer step"),  # PPF_FLIGHT_COMPUTER=reference
    ("ppf.autopilot.compiled", "CompiledFlightComputer.step", "flight computer step"),
    ("ppf.protocol.actuators", "encode", "command pack/send"),
    ("ppf.transport.link", "Link.pack", "command pack/send"),
    ("pymavlink.mavutil", "mavudp.write", "command pack/send"),
    ("ppf.autopilot.app", "Loop._log_step", "logging"),
    ("ppf.autopilot.app", "Loop._log_in", "logging"),
    ("ppf.autopilot.app", "Loop._log_vehicle_batch", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.frame", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.json", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.location", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.raw", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.text", "logging"),
    ("ppf.telemetry.log", "TelemetryLog.geojson", "logging"),
    ("ppf.autopilot.app", "Loop._chores", "chores"),
    ("ppf.autopilot.app", "Loop._read_gcs", "chores"),
    ("selectors", "EpollSelector.select", "waiting"),
]
TICKS = {
    "sitl": ("ppf.sitl.vehicle", "SitlVehicle.advance"),
    "autopilot": ("ppf.autopilot.vehicle_link", "VehicleLink._step"),  # one per tick, either computer
}


class _Timers:
    """Exclusive time per part, on the thread's CPU clock (time another process ran while this
    one was preempted, in a sendto that woke it, is not this part's) and on the wall clock: a
    stack of open calls, each charged its own time only. :meth:`calibrate` measures what the
    wrappers themselves cost, in the call and in its caller, for :meth:`corrected`."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self.wall: dict[str, float] = {}
        self.calls: dict[str, int] = {}  # per wrapped function
        self.own_calls: dict[str, int] = {}  # per part: its wrapped calls
        self.child_calls: dict[str, int] = {}  # per part: wrapped calls made from inside it
        self.stack: list[list] = []  # [child CPU time, child wall time, child calls]
        self.overhead_s = (0.0, 0.0)  # (in the call, in its caller), CPU seconds

    def wrap(self, fn: Callable, part: str, key: str) -> Callable:
        cpu_clock, wall_clock = time.thread_time, time.perf_counter
        cpu, wall, calls, stack = self.cpu, self.wall, self.calls, self.stack
        own, children = self.own_calls, self.child_calls

        def timed(*args, **kwargs):
            frame = [0.0, 0.0, 0]
            stack.append(frame)
            c0, w0 = cpu_clock(), wall_clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dc, dw = cpu_clock() - c0, wall_clock() - w0
                stack.pop()
                cpu[part] = cpu.get(part, 0.0) + dc - frame[0]
                wall[part] = wall.get(part, 0.0) + dw - frame[1]
                calls[key] = calls.get(key, 0) + 1
                own[part] = own.get(part, 0) + 1
                children[part] = children.get(part, 0) + frame[2]
                if stack:
                    parent = stack[-1]
                    parent[0] += dc
                    parent[1] += dw
                    parent[2] += 1

        timed.__wrapped__ = fn  # type: ignore[attr-defined]
        return timed

    def calibrate(self, n: int = 20000) -> None:
        probe = _Timers()
        inner = probe.wrap(lambda: None, "inner", "inner")
        alone = probe.wrap(lambda: None, "alone", "alone")
        outer = probe.wrap(lambda: inner(), "outer", "outer")
        for _ in range(n):
            alone()
            outer()
        in_call = probe.cpu["alone"] / n
        self.overhead_s = (in_call, max(0.0, probe.cpu["outer"] / n - in_call))

    def corrected(self) -> dict[str, float]:
        """CPU seconds per part less the wrappers' own cost."""
        in_call, in_caller = self.overhead_s
        return {
            part: max(
                0.0, s - self.own_calls.get(part, 0) * in_call - self.child_calls.get(part, 0) * in_caller
            )
            for part, s in self.cpu.items()
        }


def _install(process: str, timers: _Timers) -> None:
    import importlib

    for module_name, qualname, part in SITL_PARTS if process == "sitl" else AUTOPILOT_PARTS:
        owner = importlib.import_module(module_name)
        *path, name = qualname.split(".")
        for attr in path:
            owner = getattr(owner, attr)
        if hasattr(owner, name):  # an older tree may lack one (the budget before a change)
            setattr(owner, name, timers.wrap(getattr(owner, name), part, qualname))


def run_process(process: str, out: str, argv: list[str]) -> int:
    """``ppf PROCESS ARGV`` with the timers in; the sums go to ``out`` (JSON) at exit."""
    timers = _Timers()
    timers.calibrate()
    _install(process, timers)

    def dump() -> None:
        ticks = timers.calls.get(TICKS[process][1], 0)
        sums = {"ticks": ticks, "cpu_s": timers.corrected(), "wall_s": timers.wall, "calls": timers.calls,
                "overhead_us": [1e6 * x for x in timers.overhead_s]}  # fmt: skip
        Path(out).write_text(json.dumps(sums))

    atexit.register(dump)
    sys.argv = ["ppf", process, *argv]
    try:  # as ``python -m ppf PROCESS ARGV`` (ppf.cli is a layer above this one)
        runpy.run_module("ppf", run_name="__main__", alter_sys=True)
    except SystemExit as done:
        return int(done.code or 0)
    return 0


def fly_budget(duration_s: float = 100.0, out: Path | None = None, logs: bool = True) -> dict:
    """Fly the circle with both processes timed (``logs``: both logging, as ``ppf fly``);
    {process: {part: µs per tick}}, the wall per tick and the real-time factor."""
    import ppf.stack.launcher as launcher
    from ppf.missions.examples import example_path
    from ppf.stack.fly import FlyOptions, fly

    from .fullstack import circle_without_logs

    with tempfile.TemporaryDirectory() as tmp:
        where = Path(out or tmp)
        where.mkdir(parents=True, exist_ok=True)
        original = launcher.ppf_command

        def command(process: str, *args: str) -> list[str]:
            sums = str(where / f"{process}-budget.json")
            return [sys.executable, "-m", "ppf.benchmarks.tick_budget", "--process", process, sums, *args]

        launcher.ppf_command = command
        try:
            if logs:
                options = FlyOptions(example_path("circle"), duration_s=duration_s, wind=["1,2,0@200"],
                                     out=where / "fly", quiet=True)  # fmt: skip
                wall_s = fly(options).wall_s
            else:
                wall_s = circle_without_logs(duration_s, where / "fly")
        finally:
            launcher.ppf_command = original
        ticks = duration_s * 50  # 50 Hz
        budget: dict = {"wall_per_tick_us": 1e6 * wall_s / ticks, "rtf": duration_s / wall_s}
        for process in ("sitl", "autopilot"):
            sums = json.loads((where / f"{process}-budget.json").read_text())
            ticks = max(1, sums["ticks"])
            parts = {part: 1e6 * s / ticks for part, s in sorted(sums["cpu_s"].items())}
            parts["select (CPU)"] = parts.pop("waiting", 0.0)
            parts["work (CPU, all parts)"] = sum(parts.values())
            parts["waiting (wall, in select)"] = 1e6 * sums["wall_s"].get("waiting", 0.0) / ticks
            parts["loop (wall, all parts)"] = 1e6 * sum(sums["wall_s"].values()) / ticks
            parts["timed calls per tick"] = sum(sums["calls"].values()) / ticks
            budget[process] = parts
    return budget


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--process"]:
        return run_process(argv[1], argv[2], argv[3:])
    p = argparse.ArgumentParser(prog="python -m ppf.benchmarks.tick_budget", description=__doc__)
    p.add_argument("--duration", type=float, default=100.0, help="sim seconds of the circle (default 100)")
    p.add_argument("--no-logs", action="store_true", help="neither process logs")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    budget = fly_budget(args.duration, logs=not args.no_logs)
    if args.json:
        print(json.dumps(budget, indent=2))
        return 0
    print(f"wall per tick {budget['wall_per_tick_us']:.0f} µs ({budget['rtf']:.1f}x real time), "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    for process in ("sitl", "autopilot"):
        print(process)
        for part, us in budget[process].items():
            print(f"  {part:28s} {us:8.1f} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
