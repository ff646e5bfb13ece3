"""ppf: powered-parafoil autopilot, simulator and ground station."""

__version__ = "0.1.0"
