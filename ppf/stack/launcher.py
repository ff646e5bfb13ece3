"""The full stack as processes: ``ppf sitl`` and ``ppf autopilot`` on free loopback ports, or on
the two ends of a baud-paced pty pair, started, watched and stopped.

Owns the wiring a user would otherwise type: the vehicle link (UDP, or a virtual serial cable
as a USB lead would join them), the optional NMEA GPS line (a second pty pair: ``ppf sitl
--nmea`` → ``ppf autopilot --gps-nmea``), the GCS link the autopilot sends to (a free UDP port a
:class:`~ppf.stack.client.GcsClient` listens on), the state directory, both MCAP logs and one
``processes.log`` with both processes' output. Both logs stamp sim time 0 as the same Unix time
(``--log-epoch-ns``: when the stack was made), so they line up when opened together, and a
restarted process goes on in the same time base. :meth:`Stack.check` turns a process that died
into a :class:`ProcessExited` naming it and that file; leaving the context stops both with
SIGTERM (so their logs are closed), then SIGKILL if they do not go within 10 s.

Used by ``ppf fly``, the tests that run the stack, and the benchmarks.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from ppf.protocol.ids import GCS
from ppf.transport import free_udp_port
from ppf.transport.ptypair import PtyPair
from ppf.transport.signing import load_key, new_key, write_key

from .client import GcsClient

DEFAULT_BAUD = 115200


class StackError(ChildProcessError):
    """A stack that could not run (an OSError, so the command line prints one line)."""


class ProcessExited(StackError):
    """A process of the stack ended while it should have been running."""


def ppf_command(*args: str) -> list[str]:
    """``python -m ppf ARGS`` with this interpreter (the checkout's or the venv's ppf)."""
    return [sys.executable, "-m", "ppf", *args]


@dataclass
class StackSpec:
    """What to start. Paths default to files in ``out``; ``*_args`` are added to each command."""

    out: Path
    sitl_args: Sequence[str] = ()
    autopilot_args: Sequence[str] = ()
    serial_baud: int | None = None  # the vehicle link over a pty pair at this baud; None: UDP
    nmea_baud: int | None = None  # GPS as NMEA over a second pty pair at this baud; None: none
    gcs_port: int | None = None  # the GCS link's port; None: a free one
    sitl_log: Path | None = None
    autopilot_log: Path | None = None
    state_dir: Path | None = None
    signing_key: Path | None = None  # the GCS link's key file (ppf signing-key); the vehicle link
    # then gets a fresh key of its own (vehicle-signing.key in ``out``), the SITL's too
    logs: bool = True  # False: neither process logs (ppf sitl without --log, ppf autopilot --no-log)
    log_epoch_ns: int | None = None  # the Unix time both logs stamp sim time 0 as; None: now


class Stack:
    """The processes of one :class:`StackSpec`; a context manager."""

    def __init__(self, spec: StackSpec) -> None:
        self.spec = spec
        out = spec.out
        self.sitl_log = spec.sitl_log or out / "sitl.mcap"
        self.autopilot_log = spec.autopilot_log or out / "autopilot.mcap"
        self.state_dir = spec.state_dir or out / "state"
        self.output = out / "processes.log"
        self.log_epoch_ns = time.time_ns() if spec.log_epoch_ns is None else spec.log_epoch_ns
        self.gcs_port = spec.gcs_port or free_udp_port()
        self.procs: dict[str, subprocess.Popen] = {}
        self.vehicle_key: Path | None = None  # the vehicle link's key file, when signing
        self.cable: PtyPair | None = None  # the vehicle link's pty pair (unplug/plug), if serial
        self.nmea: PtyPair | None = None
        self._exit = contextlib.ExitStack()
        self._out: IO[bytes] | None = None
        if spec.serial_baud is None:
            port = free_udp_port()
            while port == self.gcs_port:
                port = free_udp_port()
            self.sitl_end, self.autopilot_end = f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"

    @property
    def gcs_url(self) -> str:
        """Where a ground station listens for the autopilot."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    # ---- processes ---------------------------------------------------------------------------

    def __enter__(self) -> Stack:
        spec = self.spec
        spec.out.mkdir(parents=True, exist_ok=True)
        try:
            if spec.serial_baud is not None:
                self.cable = self._exit.enter_context(PtyPair(spec.serial_baud))
                self.sitl_end, self.autopilot_end = self.cable.paths
            if spec.nmea_baud is not None:
                self.nmea = self._exit.enter_context(PtyPair(spec.nmea_baud))
            self._out = self._exit.enter_context(open(self.output, "ab"))
            if spec.signing_key is not None:
                self.vehicle_key = spec.out / "vehicle-signing.key"
                write_key(self.vehicle_key, new_key())
        except BaseException:
            self._exit.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _baud(self) -> str:
        return str(self.spec.serial_baud or DEFAULT_BAUD)

    def sitl_command(self, log: Path | None = None, *extra: str) -> list[str]:
        cmd = ppf_command("sitl", "--link", self.sitl_end, "--baud", self._baud())
        if self.spec.logs:
            cmd += ["--log", str(log or self.sitl_log), "--log-epoch-ns", str(self.log_epoch_ns)]
        if self.nmea is not None:
            cmd += ["--nmea", self.nmea.paths[0], "--nmea-baud", str(self.spec.nmea_baud)]
        if self.vehicle_key is not None:
            cmd += ["--signing-key", str(self.vehicle_key)]
        return [*cmd, *self.spec.sitl_args, *extra]

    def autopilot_command(self, *extra: str) -> list[str]:
        cmd = ppf_command(
            "autopilot", "--vehicle", self.autopilot_end, "--baud", self._baud(),
            "--gcs", f"udpout:127.0.0.1:{self.gcs_port}", "--state-dir", str(self.state_dir),
        )  # fmt: skip
        if self.spec.logs:
            cmd += ["--log", str(self.autopilot_log), "--log-epoch-ns", str(self.log_epoch_ns)]
        else:
            cmd += ["--no-log"]
        if self.nmea is not None:
            cmd += ["--gps-nmea", self.nmea.paths[1], "--gps-nmea-baud", str(self.spec.nmea_baud)]
        if self.spec.signing_key is not None and self.vehicle_key is not None:
            cmd += [
                "--signing-key",
                str(self.spec.signing_key),
                "--vehicle-signing-key",
                str(self.vehicle_key),
            ]
        return [*cmd, *self.spec.autopilot_args, *extra]

    def start(self, name: str, command: list[str]) -> subprocess.Popen:
        """Start (or restart) process ``name`` with its output into processes.log."""
        old = self.procs.get(name)
        if old is not None and old.poll() is None:
            raise StackError(f"ppf {name} is already running")
        out = self._output(name)
        proc = subprocess.Popen(command, stdout=out, stderr=out)
        self.procs[name] = proc
        return proc

    def _output(self, name: str) -> IO[bytes] | None:
        """Where process ``name`` writes its stdout and stderr: processes.log."""
        return self._out

    def start_all(self) -> Stack:
        """The autopilot first (it listens on the vehicle link), then the SITL."""
        self.start("autopilot", self.autopilot_command())
        self.start("sitl", self.sitl_command())
        return self

    def kill(self, name: str) -> None:
        """SIGKILL process ``name`` (a crash, a pulled cable): it is no longer watched."""
        proc = self.procs.pop(name)
        proc.kill()
        proc.wait()

    def check(self) -> None:
        """ProcessExited if a process has ended with an error, or the autopilot at all."""
        for name, p in self.procs.items():
            code = p.poll()
            if code is not None and (code != 0 or name == "autopilot"):
                raise ProcessExited(f"ppf {name} exited with code {code} (see {self.output})")

    def stop(self, name: str | None = None, timeout_s: float = 10.0) -> None:
        """SIGTERM (then SIGKILL) to one process, or to all and release the ptys."""
        procs = [self.procs[name]] if name is not None else list(self.procs.values())
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if name is None:
            self._exit.close()

    # ---- talking to it -----------------------------------------------------------------------

    def client(self, ids: tuple[int, int] = GCS) -> GcsClient:
        """A ground station on the GCS link that stops waiting the moment a process dies (signing
        with the stack's key, if it has one)."""
        key = load_key(self.spec.signing_key) if self.spec.signing_key is not None else None
        return GcsClient(self.gcs_url, ids, alive=self.check, signing_key=key)
