"""Allocation-free 3-vector and 3×3-matrix algebra for compiled code.

Owns: the small numba helpers the dynamics use. Vectors are 3-tuples of floats and matrices
are 3-tuples of row 3-tuples, so numba keeps them in registers instead of allocating arrays
(an allocation costs about as much as the whole right-hand side).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def mv(M, v):
    """M v."""
    return (dot(M[0], v), dot(M[1], v), dot(M[2], v))


@njit(cache=True)
def mtv(M, v):
    """Mᵀ v."""
    return (
        M[0][0] * v[0] + M[1][0] * v[1] + M[2][0] * v[2],
        M[0][1] * v[0] + M[1][1] * v[1] + M[2][1] * v[2],
        M[0][2] * v[0] + M[1][2] * v[1] + M[2][2] * v[2],
    )


@njit(cache=True)
def transpose(M):
    return (
        (M[0][0], M[1][0], M[2][0]),
        (M[0][1], M[1][1], M[2][1]),
        (M[0][2], M[1][2], M[2][2]),
    )


@njit(cache=True)
def mm(A, B):
    """A B."""
    Bt = transpose(B)
    return (
        (dot(A[0], Bt[0]), dot(A[0], Bt[1]), dot(A[0], Bt[2])),
        (dot(A[1], Bt[0]), dot(A[1], Bt[1]), dot(A[1], Bt[2])),
        (dot(A[2], Bt[0]), dot(A[2], Bt[1]), dot(A[2], Bt[2])),
    )


@njit(cache=True)
def madd(A, B):
    return (add(A[0], B[0]), add(A[1], B[1]), add(A[2], B[2]))


@njit(cache=True)
def mat(a):
    """A 3×3 array as a tuple matrix."""
    return ((a[0, 0], a[0, 1], a[0, 2]), (a[1, 0], a[1, 1], a[1, 2]), (a[2, 0], a[2, 1], a[2, 2]))


@njit(cache=True)
def vec(a):
    """A length-3 array as a tuple vector."""
    return (a[0], a[1], a[2])
