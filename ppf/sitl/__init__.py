"""The simulator side of ppf: the 8-DOF model (:mod:`.model`), wind, sensors, the simulated
flight controller (:mod:`.vehicle`, no I/O) and ``ppf sitl`` (:mod:`.app`: its link, lockstep
and truth log), plus ``ppf trim`` and ``ppf simulate``. Never imports ``ppf.autopilot``: the two
meet over MAVLink (:mod:`ppf.protocol`), or in :mod:`ppf.experiments`."""
