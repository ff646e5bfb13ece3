"""Linearisation of the 8-DOF model: ẋ ≈ f(x0, u0) + A (x − x0) + B (u − u0).

Owns: numerical Jacobians by central differences (the model is smooth except for the brake
mixing's |δa| at δa = 0; there the δa column is the symmetric difference, the two-sided
derivative of the odd part, which is what a small steering input sees), and the modal table
of docs/model.md §7.6.
"""

from __future__ import annotations

import numpy as np

from .dynamics import evaluate
from .params import Params

# Relative step per state, scaled so each perturbation is small against that state's range.
_STEP = np.array([1e-3, 1e-3, 1e-3] + [1e-6] * 5 + [1e-6] * 3 + [1e-6] * 5)


def linearize(
    params: Params,
    x0: np.ndarray,
    u0: tuple[float, float, float],
    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """(A (16×16), B (16×3)) about (x0, u0); B's columns are δa, δs, T_N."""
    x0 = np.asarray(x0, dtype=float)

    def f(x, u):
        return evaluate(x, u, wind_ned, params)[0]

    A = np.empty((16, 16))
    for j in range(16):
        h = _STEP[j]
        dx = np.zeros(16)
        dx[j] = h
        A[:, j] = (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * h)
    B = np.empty((16, 3))
    d_a, d_s, thrust = u0
    h = 1e-5
    B[:, 0] = (f(x0, (d_a + h, d_s, thrust)) - f(x0, (d_a - h, d_s, thrust))) / (2 * h)
    h_s = 1e-5 if d_s + abs(d_a) + 1e-5 <= 1.0 else -1e-5
    lo_s = max(d_s - abs(h_s), 0.0)
    B[:, 1] = (f(x0, (d_a, lo_s + 2 * abs(h_s), thrust)) - f(x0, (d_a, lo_s, thrust))) / (2 * abs(h_s))
    h_t = 1e-3
    B[:, 2] = (f(x0, (d_a, d_s, thrust + h_t)) - f(x0, (d_a, d_s, max(thrust - h_t, 0.0)))) / (
        thrust + h_t - max(thrust - h_t, 0.0)
    )
    return A, B


def modes(A: np.ndarray) -> list[complex]:
    """The non-trivial eigenvalues (docs/model.md §7.6 leaves out position and heading): sorted by
    frequency, one of each conjugate pair."""
    ev = np.linalg.eigvals(A)
    ev = [e for e in ev if abs(e) > 1e-6 and e.imag >= 0]
    return sorted(ev, key=lambda e: (abs(e.imag), e.real))
