"""How ppf's frames travel: MAVLink links over pymavlink's transports (UDP, TCP, serial) and a
virtual null-modem cable for serial tests (``ppf serial-pair``). I/O only: what the frames mean
is :mod:`ppf.protocol`'s."""

from .link import Link, LinkError, check_url, free_udp_port

__all__ = ["Link", "LinkError", "check_url", "free_udp_port"]
