"""The 8-DOF powered-parafoil model (docs/model.md): parameters, equations of motion, RK4, trim.

Public contract::

    from ppf.sitl.model import default_params, derivatives
    p = default_params(payload_mass_kg=90.0)
    xdot = derivatives(t, x, (delta_a, delta_s, thrust_N), wind_ned, p)
"""

from .dynamics import (
    AUX_NAMES,
    CONTROL_NAMES,
    PAPER_INITIAL_STATE,
    STATE_NAMES,
    canopy_outputs,
    derivatives,
    evaluate,
)
from .integrator import LinesSlackWarning, SimulationDivergedError, Simulator, Trajectory, simulate
from .params import AeroCoefficients, Params, default_params, load_params

__all__ = [
    "AUX_NAMES",
    "CONTROL_NAMES",
    "PAPER_INITIAL_STATE",
    "STATE_NAMES",
    "AeroCoefficients",
    "LinesSlackWarning",
    "Params",
    "SimulationDivergedError",
    "Simulator",
    "Trajectory",
    "canopy_outputs",
    "default_params",
    "derivatives",
    "evaluate",
    "load_params",
    "simulate",
]
