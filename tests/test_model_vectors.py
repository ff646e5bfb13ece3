"""Check 1: docs/model.md §4.5 TEST 1 and TEST 2, and the compiled path against the dense reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf.sitl.model import default_params, evaluate
from ppf.sitl.model.reference import reference_accelerations

# The test vectors were produced with the rounded joint constants below (docs/model.md §4.5).
P_TEST = default_params(twist_stiffness_N_m_rad=7.4688, twist_damping_N_m_s_rad=8.6253)
D = math.radians

TEST1_X0 = np.array([0, 0, -230, 0, 0, 0, 0, 0, 8, 0, 1.5, 0, 0, 0, 0, 0.0])
TEST1_X = np.array(
    [0.6186, 0, 1.02669, 0, -2.72093, 0, -3.86715, 0, 1.50923, 0, 0.95562, 0, 25.19756, 0, 672.06685, 0, 0]
)
TEST2_X0 = np.array([0, 0, -200, D(5), D(2), D(30), D(4), D(3), 8, 0.5, 1.2, 0.05, -0.02, 0.1, 0.1, -0.05])
TEST2_U = (0.2, 0.1, 150.0)
TEST2_WIND = np.array([1.0, 2.0, 0.0])
TEST2_X = np.array(
    [1.51417, 0.30182, 2.22215, 0.14820, 0.38142, 0.03617, 0.24995, 1.60280, 3.09233,
     0.15427, 0.18013, 0.10271, 36.68025, -11.99812, 560.75106, 5.70045, 0.04020]
)  # fmt: skip
TEST2_XDOT = np.array(
    [6.76468, 4.35997, 0.95906, 0.05342, -0.02864, 0.09794, 0.1, -0.05,
     1.51417, 0.30182, 2.22215, 0.14820, 0.38142, 0.03617, -0.19633, 0.07003]
)  # fmt: skip

# The spec prints 5 decimals: allow 1e-4 relative plus half a unit of the last printed digit.
PRINT_HALF_ULP = 5e-6


def assert_matches_printed(actual: np.ndarray, printed: np.ndarray) -> None:
    err = np.abs(actual - printed)
    assert np.all(err <= 1e-4 * np.abs(printed) + PRINT_HALF_ULP), err
    assert np.linalg.norm(actual - printed) <= 1e-4 * np.linalg.norm(printed)


def test_test1_paper_initial_state():
    xdot, X, aux = evaluate(TEST1_X0, (0, 0, 0), (0, 0, 0), P_TEST)
    assert_matches_printed(X, TEST1_X)
    assert_matches_printed(aux[0:3], np.array([8.12317, 0, 0.51386]))
    assert math.degrees(aux[6]) == pytest.approx(3.6197, rel=1e-4)
    assert aux[8] == pytest.approx(8.13941, rel=1e-5)
    assert xdot[14] == pytest.approx(3.67655, rel=1e-5)
    assert abs(xdot[15]) < 1e-12


def test_test2_general_state_with_wind():
    xdot, X, aux = evaluate(TEST2_X0, TEST2_U, TEST2_WIND, P_TEST)
    assert_matches_printed(X, TEST2_X)
    assert_matches_printed(xdot, TEST2_XDOT)
    assert_matches_printed(aux[0:6], np.array([7.59437, 0.40582, 0.83654, 0.05317, 0.07765, 0.04712]))
    assert math.degrees(aux[6]) == pytest.approx(9.4171, rel=1e-4)
    assert math.degrees(aux[7]) == pytest.approx(-6.9578, rel=1e-4)
    assert aux[8] == pytest.approx(5.7929, rel=1e-4)


def test_reference_reproduces_the_vectors_too():
    X, xdot = reference_accelerations(TEST2_X0, TEST2_U, TEST2_WIND, P_TEST)
    assert_matches_printed(X, TEST2_X)
    assert_matches_printed(xdot, TEST2_XDOT)


@settings(max_examples=300, deadline=None)
@given(
    angles=st.lists(st.floats(-1.2, 1.2), min_size=5, max_size=5),
    body=st.lists(st.floats(-12.0, 12.0), min_size=3, max_size=3),
    rates=st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5),
    delta_a=st.floats(-1.0, 1.0),
    delta_s=st.floats(0.0, 1.0),
    thrust=st.floats(0.0, 272.0),
    wind=st.lists(st.floats(-8.0, 8.0), min_size=3, max_size=3),
    munk=st.booleans(),
)
def test_block_elimination_equals_dense_solve(angles, body, rates, delta_a, delta_s, thrust, wind, munk):
    """The compiled Schur-complement path and the literal 17×17 solve agree to rounding."""
    delta_s = min(delta_s, 1.0 - abs(delta_a))
    p = P_TEST if not munk else P_TEST.replace(munk_moment=True, hinge_damping_N_m_s_rad=20.0)
    x = np.array([10.0, -5.0, -150.0, *angles, body[0] + 8.0, body[1], body[2], *rates])
    u = (delta_a, delta_s, thrust)
    xdot, X, _ = evaluate(x, u, wind, p)
    X_ref, xdot_ref = reference_accelerations(x, u, np.array(wind), p)
    # Both are exact solves of a well-conditioned system: agreement to ~1e-12 of the magnitude.
    assert np.max(np.abs(X - X_ref)) <= 1e-10 * (1.0 + np.max(np.abs(X_ref)))
    assert np.max(np.abs(xdot - xdot_ref)) <= 1e-10 * (1.0 + np.max(np.abs(xdot_ref)))
