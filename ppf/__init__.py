"""ppf: a powered-parafoil autopilot, simulator and ground station.

One package: ``ppf.sitl`` (the 8-DOF model as a MAVLink flight controller), ``ppf.autopilot``
(the flight computer and its process), ``ppf.gcs`` (the terminal ground station and replay),
``ppf.stack`` (``ppf fly`` and a scriptable GCS), ``ppf.experiments`` (the paper's scenarios,
in-process), on ``ppf.protocol`` (the MAVLink interface), ``ppf.transport``, ``ppf.telemetry``
and ``ppf.missions``; the command line is :mod:`ppf.cli`. Documentation: ``docs/``.
"""

__version__ = "0.1.0"
