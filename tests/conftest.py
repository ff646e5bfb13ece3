"""Shared fixtures: the default parameters and the paper's initial state (docs/model.md §7.7)."""

from __future__ import annotations

import numpy as np
import pytest

from ppf.sitl.model import PAPER_INITIAL_STATE, default_params

PAPER_IC = np.array(PAPER_INITIAL_STATE)


def pytest_configure(config):
    """Compile the flight computer and the in-process loop once, before the workers start: on a
    fresh install numba's on-disk cache is empty, and every worker and every ``ppf autopilot`` a
    test starts would otherwise compile them at once (~8 s each), racing the tests' timeouts."""
    if hasattr(config, "workerinput"):  # an xdist worker: the controller has done it
        return
    from ppf.experiments.scenarios import circle

    circle(duration_s=0.1).run("smc")  # importing ppf.autopilot.compiled compiles the step


@pytest.fixture(scope="session")
def params():
    return default_params()


@pytest.fixture
def paper_ic():
    return PAPER_IC.copy()
