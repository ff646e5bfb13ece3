"""How ppf's frames travel: MAVLink links over pymavlink's transports (UDP, TCP, serial), a
virtual null-modem cable for serial tests (``ppf serial-pair``), MAVLink 2 signing with its key
files (``ppf signing-key``) and a seeded lossy UDP relay (a bad radio, for tests and
benchmarks). I/O only: what the frames mean is :mod:`ppf.protocol`'s."""

from .link import Link, LinkError, check_url, free_udp_port, reject_kind
from .relay import Direction, LossDecider, LossyRelay

__all__ = [
    "Direction",
    "Link",
    "LinkError",
    "LossDecider",
    "LossyRelay",
    "check_url",
    "free_udp_port",
    "reject_kind",
]
