"""The simulator side of ppf: the 8-DOF model, wind and sensors (and, later, the MAVLink
flight-controller emulation). Never imports ``autopilot``: the two meet over MAVLink."""
