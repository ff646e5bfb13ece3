"""Shared fixtures: the default parameters and the paper's initial state (docs/model.md §7.7)."""

from __future__ import annotations

import numpy as np
import pytest

from ppf.sitl.model import PAPER_INITIAL_STATE, default_params

PAPER_IC = np.array(PAPER_INITIAL_STATE)


@pytest.fixture(scope="session")
def params():
    return default_params()


@pytest.fixture
def paper_ic():
    return PAPER_IC.copy()
