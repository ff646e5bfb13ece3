"""How ppf's frames travel: MAVLink links over pymavlink's transports (UDP, TCP, serial) and a
virtual null-modem cable for serial tests (``ppf serial-pair``), and MAVLink 2 signing with its
key files (``ppf signing-key``). I/O only: what the frames mean is :mod:`ppf.protocol`'s."""

from .link import Link, LinkError, check_url, free_udp_port, reject_kind

__all__ = ["Link", "LinkError", "check_url", "free_udp_port", "reject_kind"]
