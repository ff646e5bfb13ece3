"""The flight computer side of ppf: control, guidance, modes (and, later, the MAVLink links).
Never imports ``sitl``: the two meet over MAVLink, or in ``experiments``."""
