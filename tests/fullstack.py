"""Real ``ppf sitl`` + ``ppf autopilot`` processes for the tests: ppf's own launcher and client.

Every wait here is on a message or on the vehicle's clock, with a deadline as the only use of
the wall clock (a deadline fails a test that hangs; it never decides one that passes).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.protocol.ids import SYSID
from ppf.stack.launcher import Stack, StackSpec, ppf_command

S_PATH, _ = load_mission(example_path("s-path"))
CIRCLE, _ = load_mission(example_path("circle"))
TARGET = (1, 1)
ppf = ppf_command


@contextlib.contextmanager
def running_stack(
    tmp: Path, sitl_args=("--speedup", "2"), autopilot_args=(), start: bool = True, **spec
) -> Iterator[Stack]:
    """Both processes (``start``), stopped with SIGTERM on exit so their logs are closed."""
    with Stack(StackSpec(tmp, tuple(sitl_args), tuple(autopilot_args), **spec)) as stack:
        yield stack.start_all() if start else stack


def is_(kind: str):
    """A predicate: a message of this type."""
    return lambda m: m.get_type() == kind


def from_vehicle(kind: str):
    """A predicate: a message of this type from the vehicle (sysid 1)."""
    return lambda m: m.get_type() == kind and m.get_srcSystem() == SYSID


def ack_of(command: int):
    """A predicate: the COMMAND_ACK of ``command``."""
    return lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
