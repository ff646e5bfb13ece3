"""A command line that talks back: ``ppf fly``'s progress line on a real terminal (a pty) and
silence on a pipe; ``ppf replay LOG`` alone opening the ground station; a lockstep ``ppf sitl``
saying why its tick goes unanswered (real ``ppf autopilot`` processes, each way it happens);
``ppf fly`` refusing a mission the vehicle would refuse before anything starts.

Every wait is on a line of output or a process's end, with a deadline that only fails a hang.
"""

from __future__ import annotations

import asyncio
import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import termios
import time
from pathlib import Path

import pytest
from fullstack import ppf

from ppf.cli import build_parser, main
from ppf.missions.formats import dump_plan
from ppf.missions.model import MAX_ITEMS, NAV_LOITER_UNLIM, NAV_WAYPOINT, MissionItem
from ppf.protocol import actuators
from ppf.protocol.dialect import mavlink
from ppf.protocol.lockstep import holding_heartbeat
from ppf.sitl.tickwatch import WARN_AFTER_S, TickWatch
from ppf.stack.launcher import Stack, StackSpec
from ppf.stack.progress import ERASE

REPLAY_LOG = Path(__file__).parent / "data" / "gcs-s-path.mcap"


def _terminal(rows: int = 24, columns: int = 100) -> tuple[int, int]:
    """A pty pair (master, slave) of a terminal's size, as a terminal emulator opens one."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    return master, slave


def _read_until_exit(master: int, proc: subprocess.Popen, timeout_s: float, answer=None) -> bytes:
    """What ``proc`` writes on the terminal until it exits (the pty's end of file); ``answer(seen)``
    may return bytes to type once."""
    seen, deadline = b"", time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([master], [], [], 0.5)
        if ready:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: every writer of the terminal has closed it
                break
            if not data:
                break
            seen += data
            typed = answer(seen) if answer is not None else None
            if typed:
                os.write(master, typed)
                answer = None
        elif proc.poll() is not None:
            break
    else:
        proc.kill()
        raise AssertionError(f"still running after {timeout_s:g} s; it wrote {seen[-500:]!r}")
    proc.wait(timeout=30)
    return seen


# ---- ppf fly: its progress line -----------------------------------------------------------------


def test_ppf_fly_draws_its_progress_on_a_terminal_and_nothing_on_a_pipe(tmp_path):
    # 6 s of sim time at 3× real time: about 2 s of flight, a dozen redraws at most 4 a second.
    fly = ("fly", "--duration", "6", "--speedup", "3")
    master, slave = _terminal()
    on_tty = subprocess.Popen(
        ppf(*fly, "--out", str(tmp_path / "tty")), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=slave,
    )  # fmt: skip
    os.close(slave)
    piped = subprocess.Popen(
        ppf(*fly, "--out", str(tmp_path / "pipe")), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        drawn = _read_until_exit(master, on_tty, 300.0).decode()
    finally:
        os.close(master)
    summary = on_tty.stdout.read().decode()
    out, err = piped.communicate(timeout=300)
    assert on_tty.returncode == 0 and piped.returncode == 0, (drawn, err)

    # On the terminal: one line redrawn in place (never a new line), erased at the end.
    assert "\n" not in drawn and drawn.startswith(ERASE) and drawn.endswith(ERASE)
    lines = [line for line in drawn.split(ERASE) if line]
    assert lines[0] == "ppf fly smc: starting ppf autopilot and ppf sitl"
    assert "ppf fly smc: uploading the mission (1 item)" in lines
    flight = [re.match(r"ppf fly smc: (\d+\.\d)/6 s sim, (?:[\d.]+× real time, )?(\w+), item 1/1", line)
              for line in lines]  # fmt: skip
    flight = [m for m in flight if m]
    times = [float(m.group(1)) for m in flight]
    assert times and times == sorted(times) and times[-1] <= 6.0  # the vehicle's clock, as it runs
    assert "auto" in {m.group(2) for m in flight}  # the mode, from the vehicle's heartbeat
    assert lines[-1] == "ppf fly smc: summarising the flight"
    assert summary.startswith("smc: ")  # stdout is the summary alone, as before

    # On a pipe: not a character of it; stdout the same summary.
    assert "ppf fly smc" not in err and "\r" not in err and out.startswith("smc: ")
    # Neither flight's SITL had a tick go unanswered (both processes' output is in processes.log).
    for run in ("tty", "pipe"):
        (log,) = (tmp_path / run).glob("*/processes.log")
        assert "unanswered" not in log.read_text()


# ---- ppf fly: a mission the vehicle would refuse ------------------------------------------------


def _plan(path: Path, items: list[MissionItem]) -> Path:
    path.write_text(dump_plan(items, None), encoding="utf-8")  # dump_plan writes an empty one too
    return path


@pytest.mark.parametrize(
    "items, says",
    [
        ([], "the mission is empty"),
        ([MissionItem(NAV_WAYPOINT, 49.1 + i * 1e-4, 8.7, 100.0) for i in range(MAX_ITEMS + 1)],
         f"{MAX_ITEMS + 1} items, and the vehicle stores at most {MAX_ITEMS}"),
        ([MissionItem(NAV_WAYPOINT, 49.101, 8.7, -5.0)], "item 0: altitude -5 m is 5 m below home"),
        ([MissionItem(NAV_LOITER_UNLIM, 49.101, 8.7, 100.0, param3=5.0)], "loiter radius 5 m"),
    ],
    ids=["empty", "over-size", "below-home", "loiter-too-tight"],
)  # fmt: skip
def test_ppf_fly_refuses_what_the_vehicle_would_before_starting_anything(tmp_path, capsys, items, says):
    mission = _plan(tmp_path / "m.plan", items)
    run_dir = tmp_path / "run"
    assert main(["fly", str(mission), "--out", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert (
        err.startswith(f"ppf fly: error: {mission}: the vehicle would refuse this mission: ") and says in err
    )
    assert not run_dir.exists()  # no process started: not even the run's directory was made


# ---- ppf replay LOG: the ground station ---------------------------------------------------------


def test_replay_of_a_log_alone_opens_the_ground_station_on_a_terminal():
    master, slave = _terminal(24, 80)
    env = dict(os.environ, TERM="xterm-256color")
    proc = subprocess.Popen(
        ppf("replay", str(REPLAY_LOG)),
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env=env,
        start_new_session=True,
    )
    os.close(slave)
    try:  # the screen is up when its title is: then q, as a user quits
        drawn = _read_until_exit(
            master, proc, 60.0, lambda seen: b"q" if b"replay gcs-s-path.mcap" in seen else None
        )
    finally:
        os.close(master)
    assert proc.returncode == 0 and b"replay \xe2\x96\xb6" in drawn, drawn[-2000:]  # the replay bar: ▶


def test_replay_of_a_log_alone_is_the_replay_ground_station_with_its_mission():
    """What ``ppf replay LOG`` opens, built from the command line itself, driven by Textual's pilot."""
    from ppf.gcs.cli import replay_app
    from ppf.gcs.sources import ReplaySource

    args = build_parser("replay").parse_args(["replay", str(REPLAY_LOG)])
    app = replay_app(args)
    assert isinstance(app.source, ReplaySource) and app.source.replay.speed == 1.0  # --speed's default

    async def run() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            replay = app.source.replay
            await pilot.press("space")
            paused = replay.paused
            await pilot.press("space")
            assert replay.paused is not paused  # space plays and pauses it
            assert app.source.session.items  # the mission the log's ground station uploaded

    asyncio.run(run())


# ---- ppf sitl: an unanswered tick ---------------------------------------------------------------


def _sitl_says(stack: Stack) -> subprocess.Popen:
    """A real ``ppf autopilot`` and a lockstep ``ppf sitl`` whose stderr is a pipe to read."""
    stack.start("autopilot", stack.autopilot_command())
    sitl = subprocess.Popen(
        stack.sitl_command(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, bufsize=0
    )
    stack.procs["sitl"] = sitl  # stopped with the stack
    return sitl


def _line_with(stack: Stack, part: str, timeout_s: float) -> str:
    """The first line the stack's SITL writes on stderr that contains ``part``. Read from the pipe
    as it comes (a buffered reader would keep lines that select() no longer sees)."""
    sitl = stack.procs["sitl"]
    deadline, said = time.monotonic() + timeout_s, b""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([sitl.stderr], [], [], 0.5)
        if ready:
            data = os.read(sitl.stderr.fileno(), 65536)
            if not data:
                break
            said += data
            found = [
                line
                for line in said.decode().splitlines(keepends=True)
                if part in line and line.endswith("\n")
            ]
            if found:
                return found[0].strip()
    raise AssertionError(
        f"no line with {part!r} within {timeout_s:g} s (sitl exit code {sitl.poll()}): {said.decode()!r}; "
        f"{stack.output}: {stack.output.read_text()!r}"
    )


def test_a_lockstep_sitl_says_why_its_tick_goes_unanswered_and_when_it_is_held(tmp_path):
    # Both stacks at once: each waits WARN_AFTER_S (5 s) of wall time for its line.
    forgot = StackSpec(tmp_path / "ardupilot", ("--speedup", "0"), ("--backend", "ardupilot"), logs=False)
    holds = StackSpec(tmp_path / "held", ("--speedup", "0"), ("--wait-for-auto",), logs=False)
    with Stack(forgot) as no_lockstep, Stack(holds) as held:  # no mission is ever started on either
        generous = 60.0 + WARN_AFTER_S  # the processes' start on a loaded machine, then the wait
        _sitl_says(no_lockstep), _sitl_says(held)
        line = _line_with(no_lockstep, "tick 0", generous)
        assert line.startswith("ppf sitl: tick 0 (t = 0.00 s) unanswered for ")
        assert "heard from the autopilot" in line and "no actuator command" in line and "--lockstep" in line
        line = _line_with(held, "tick 0", generous)
        assert line.startswith("ppf sitl: tick 0 (t = 0.00 s) held by the autopilot for ")
        assert "on purpose" in line and "--wait-for-auto" in line and "unanswered" not in line


def _from_autopilot(msg):
    """``msg`` as the SITL receives it from the autopilot (255/191): packed and parsed."""
    return mavlink.MAVLink(None, 255, 191).decode(bytearray(msg.pack(mavlink.MAVLink(None, 255, 191))))


def test_each_cause_of_an_unanswered_tick_is_named():
    """The rest of the causes, on the SITL's own records of real MAVLink frames (an autopilot
    that stopped, half a command set, a stale answer, nobody there)."""
    sent, later = 100.0, 100.0 + WARN_AFTER_S

    nobody = TickWatch()
    assert nobody.check(sent + 1.0, 0, 0.0, sent, set(), False) is None  # not yet
    assert "nothing heard on the link" in nobody.check(later, 0, 0.0, sent, set(), False)
    assert nobody.check(later + 1.0, 0, 0.0, sent, set(), False) is None  # said at most every 10 s

    stopped = TickWatch()  # it answered 250 ticks, then went silent
    stopped.frame(
        _from_autopilot(mavlink.MAVLink_command_long_message(1, 1, 511, 0, 30, 20000, 0, 0, 0, 0, 0)), 1.0
    )
    assert "has it stopped?" in stopped.check(later, 250, 5.0, sent, set(), True)

    half = TickWatch()
    for servo in (1, 2):  # DO_SET_SERVO for the brakes, the throttle never
        half.frame(
            _from_autopilot(mavlink.MAVLink_command_long_message(1, 1, 183, 0, servo, 1500, 0, 0, 0, 0, 0)),
            sent,
        )
    line = half.check(later, 0, 0.0, sent, {actuators.LEFT, actuators.RIGHT}, False)
    assert "set only the left brake and right brake, not the throttle" in line

    stale = TickWatch()
    stale.stale(40_000, sent + 0.5)
    assert "for t = 0.04 s, not this tick" in stale.check(later, 0, 0.0, sent, set(), True)

    held = TickWatch()
    held.frame(_from_autopilot(holding_heartbeat()), sent + 0.01)
    assert "on purpose" in held.check(later, 0, 0.0, sent, set(), False)
    assert held.check(later + 60.0, 0, 0.0, sent, set(), False) is None  # a note, said once
