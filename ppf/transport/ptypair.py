"""A virtual null-modem cable: two pseudo-terminals whose bytes cross over, at a given baud rate.

Owns ``ppf serial-pair`` and the test fixture behind every serial test: a serial link between
two ppf processes (``ppf sitl --link /dev/pts/A`` and ``ppf autopilot --vehicle /dev/pts/B``)
behaves as over a USB-serial cable. What a real UART does and a pty does not, it does here:

- Raw bytes: both slave ends are put in raw mode at once, so nothing is echoed or translated
  before a program opens them (pyserial also sets raw mode when it opens a port).
- Baud rate: each direction is paced to ``baud / 10`` bytes per second (8N1), so a link that
  carries too much falls behind as a real one would (a pty alone has no speed).
- A peer that goes away: the pair holds both slave ends open itself, so a process closing
  its end (or dying) never hangs up the other; bytes written meanwhile are lost, as on a wire.
- A cable pulled: :meth:`unplug` drops everything in both directions until :meth:`plug`.

The copy runs in a background thread; :meth:`close` stops it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
import threading
import time
import tty


class PtyPair:
    """Two connected pseudo-terminals; :attr:`paths` are the device names to open."""

    def __init__(self, baud: int | None = 115200) -> None:
        if baud is not None and not 300 <= baud <= 4_000_000:
            raise ValueError(f"baud: 300..4000000, got {baud!r}")
        self.baud = baud
        self._fds = []
        for _ in range(2):
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self._fds.append((master, slave))
        self.paths = tuple(os.ttyname(slave) for _, slave in self._fds)
        self.bytes_moved = [0, 0]
        self.unplugged = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pty-pair", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        masters = [m for m, _ in self._fds]
        pending = [bytearray(), bytearray()]  # bytes on their way from end i to the other end
        rate = None if self.baud is None else self.baud / 10.0
        budget = [0.0, 0.0]
        last = time.monotonic()
        while not self._stop.is_set():
            readable, _, _ = select.select(masters, [], [], 0.005)
            for i, m in enumerate(masters):
                if m in readable:
                    with contextlib.suppress(OSError):  # nothing there, or no one on that end
                        pending[i] += os.read(m, 65536)
            if self.unplugged.is_set():  # on a pulled cable, bytes go nowhere
                pending[0].clear()
                pending[1].clear()
            now = time.monotonic()
            for i in (0, 1):
                if not pending[i]:
                    budget[i] = 0.0  # an idle line does not save up bandwidth
                    continue
                if rate is None:
                    n = len(pending[i])
                else:
                    budget[i] = min(budget[i] + rate * (now - last), rate * 0.05)
                    n = min(len(pending[i]), int(budget[i]))
                if n <= 0:
                    continue
                try:
                    sent = os.write(masters[1 - i], bytes(pending[i][:n]))
                except (BlockingIOError, OSError):
                    sent = 0
                del pending[i][:sent]
                budget[i] -= sent
                self.bytes_moved[i] += sent
            last = now

    def unplug(self) -> None:
        """Pull the cable: nothing crosses, either way, until :meth:`plug`."""
        self.unplugged.set()

    def plug(self) -> None:
        self.unplugged.clear()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        for master, slave in self._fds:
            for fd in (master, slave):
                with contextlib.suppress(OSError):
                    os.close(fd)

    def __enter__(self) -> PtyPair:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serial-pair",
        help="a virtual null-modem cable: two connected serial devices (ptys) for sitl and autopilot",
        description="Create two pseudo-terminals whose bytes cross over at BAUD, print their paths, and "
        "relay until interrupted.",
    )
    p.add_argument("--baud", type=int, default=115200, help="line speed to emulate (default 115200)")
    p.set_defaults(handler=_run_pair)


def _run_pair(args: argparse.Namespace) -> int:
    with PtyPair(args.baud) as pair:
        print(f"{pair.paths[0]} {pair.paths[1]}", flush=True)
        print(
            f"ppf serial-pair: {pair.paths[0]} <-> {pair.paths[1]} at {args.baud} baud; Ctrl-C to stop",
            file=sys.stderr,
        )
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0
