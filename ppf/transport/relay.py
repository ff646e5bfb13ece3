"""A seeded lossy UDP relay: a bad radio between a ground station and a vehicle, on loopback.

Owns two things, kept apart so that each can be used alone:

- :class:`LossDecider`, the pure part: for each datagram and its direction, whether it gets
  through, drawn from a random generator passed in (``random.Random`` or
  ``numpy.random.Generator``: anything with ``random()``), with a loss probability per
  direction, and counts of what was forwarded and dropped. In-process tests use it as the loss
  channel between two state machines.
- :class:`LossyRelay`, the socket loop: a context manager that binds one UDP socket on a free
  loopback port and forwards, in a thread, every datagram between the ground station's address
  and the vehicle's, dropping each with the decider's probability for its direction. The
  vehicle sends to :attr:`LossyRelay.port` (``udpout``); its address is learnt from its first
  datagram unless given. The ground station listens where it always does (``udpin``) and
  answers the relay's port. Datagrams are forwarded whole and in order: a MAVLink bundle that
  was one datagram is kept or lost as one, as on a radio that loses packets.

Nothing here reads MAVLink: the relay moves bytes.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

Address = tuple[str, int]
POLL_S = 0.05  # the longest the thread blocks before it looks whether it should stop


class Uniform(Protocol):
    """A seeded source of uniform numbers in [0, 1): ``random.Random`` or a numpy Generator."""

    def random(self) -> float: ...


class Direction(Enum):
    UP = "up"  # ground station → vehicle
    DOWN = "down"  # vehicle → ground station


def _probability(name: str, p: float) -> float:
    if not (math.isfinite(p) and 0.0 <= p <= 1.0):
        raise ValueError(f"{name}: a loss probability is in 0..1, got {p!r}")
    return float(p)


@dataclass
class LossDecider:
    """Whether each datagram gets through: lost with probability ``loss_up`` (ground station →
    vehicle) or ``loss_down`` (vehicle → ground station), one draw of ``rng`` per datagram."""

    rng: Uniform
    loss_up: float = 0.0
    loss_down: float = 0.0
    forwarded: dict[Direction, int] = field(default_factory=lambda: dict.fromkeys(Direction, 0))
    dropped: dict[Direction, int] = field(default_factory=lambda: dict.fromkeys(Direction, 0))

    def __post_init__(self) -> None:
        self.set_loss(self.loss_up, self.loss_down)

    def set_loss(self, loss_up: float, loss_down: float) -> None:
        self.loss_up = _probability("loss_up", loss_up)
        self.loss_down = _probability("loss_down", loss_down)

    def passes(self, direction: Direction) -> bool:
        """One datagram in ``direction``: True if it is to be delivered (and counted so)."""
        p = self.loss_up if direction is Direction.UP else self.loss_down
        kept = float(self.rng.random()) >= p  # one draw per datagram, loss-free or not: same sequence
        (self.forwarded if kept else self.dropped)[direction] += 1
        return kept


class LossyRelay:
    """A UDP relay on loopback between ``gcs_address`` (where the ground station listens) and
    the vehicle (which sends to :attr:`port`), dropping datagrams as ``decider`` says. Use as a
    context manager: the socket is bound on construction, the thread runs inside the ``with``."""

    def __init__(
        self,
        decider: LossDecider,
        gcs_address: Address,
        vehicle_address: Address | None = None,
        host: str = "127.0.0.1",
    ) -> None:
        self.decider = decider
        self.gcs_address = gcs_address
        self.vehicle_address = vehicle_address  # None: the first sender other than the GCS
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, 0))  # the OS picks a free port: nobody else can hold it
        self._sock.setblocking(False)
        self.port: int = self._sock.getsockname()[1]
        self._lock = threading.Lock()  # the decider is shared with set_loss from other threads
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"lossy-relay-{self.port}", daemon=True)
        self.unroutable = 0  # GCS datagrams before the vehicle's address was known
        self.error: BaseException | None = None  # what ended the thread, if anything did

    @property
    def url(self) -> str:
        """The URL the vehicle sends its GCS link to."""
        return f"udpout:127.0.0.1:{self.port}"

    def set_loss(self, loss_up: float, loss_down: float) -> None:
        """Change the loss probabilities while the relay runs (0, 0: a loss-free path)."""
        with self._lock:
            self.decider.set_loss(loss_up, loss_down)

    def counts(self) -> dict[str, int]:
        """Datagrams forwarded and dropped so far, per direction: ``up_forwarded``, ..."""
        with self._lock:
            d = self.decider
            return {
                f"{k.value}_{what}": n
                for what, table in (("forwarded", d.forwarded), ("dropped", d.dropped))
                for k, n in table.items()
            }

    def __enter__(self) -> LossyRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self._sock.close()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                readable, _, _ = select.select([self._sock], [], [], POLL_S)
                if readable:
                    self._drain()
        except BaseException as exc:  # kept for the owner to see; the relay stops, like a dead radio
            self.error = exc

    def _drain(self) -> None:
        while True:
            try:
                data, sender = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # an ICMP error from an earlier send: nobody there yet
                continue
            if sender == self.gcs_address:
                direction, to = Direction.UP, self.vehicle_address
            else:
                if self.vehicle_address is None:
                    self.vehicle_address = sender
                if sender != self.vehicle_address:
                    continue  # a third party: not on this radio
                direction, to = Direction.DOWN, self.gcs_address
            if to is None:
                self.unroutable += 1
                continue
            with self._lock:
                kept = self.decider.passes(direction)
            if kept:  # the other end not listening (yet): as on a radio, nothing to say
                with contextlib.suppress(OSError):
                    self._sock.sendto(data, to)
