"""Small dense linear algebra for the compiled laws: 3-vectors and 3x3 matrices stacked
along a first axis (one per leg or per link), and the closed-form solve of a 3x3 system.

Inside numba every array an expression creates is a heap allocation, which costs more
than the arithmetic of a 3-vector; a law that runs the four legs (or the three links of a
leg) through one of these functions makes one temporary for all of them.  Each entry is
summed in the order of :func:`~panther_drake.math.so3.mv` and
:func:`~panther_drake.math.so3.mm` (``k = 0, 1, 2`` from zero), so a product here equals
theirs bit for bit.  Shapes: ``x``, ``a``, ``b`` (n, 3); ``A``, ``B`` (n, 3, 3); ``R``
one (3, 3).
"""

from __future__ import annotations

import numpy as np

from panther_drake.jit import njit

__all__ = ["cross_rows", "dot_rows", "inv3", "mm_rows", "mmt_rows", "mtm_rows", "mtv_rows",
           "mv_rows", "rotate_rows", "solve3", "unrotate_rows"]


@njit
def mv_rows(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A[k] @ x[k]`` for each ``k``: (n, 3)."""
    y = np.zeros(x.shape)
    for k in range(x.shape[0]):
        for i in range(3):
            for j in range(3):
                y[k, i] += A[k, i, j] * x[k, j]
    return y


@njit
def mtv_rows(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A[k].T @ x[k]`` for each ``k``: (n, 3)."""
    y = np.zeros(x.shape)
    for k in range(x.shape[0]):
        for i in range(3):
            for j in range(3):
                y[k, i] += A[k, j, i] * x[k, j]
    return y


@njit
def mm_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A[k] @ B[k]`` for each ``k``: (n, 3, 3)."""
    C = np.zeros(B.shape)
    for k in range(B.shape[0]):
        for i in range(3):
            for m in range(3):
                a = A[k, i, m]
                for j in range(3):
                    C[k, i, j] += a * B[k, m, j]
    return C


@njit
def mtm_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A[k].T @ B[k]`` for each ``k``: (n, 3, 3)."""
    C = np.zeros(B.shape)
    for k in range(B.shape[0]):
        for i in range(3):
            for m in range(3):
                for j in range(3):
                    C[k, i, j] += A[k, m, i] * B[k, m, j]
    return C


@njit
def mmt_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A[k] @ B[k].T`` for each ``k``: (n, 3, 3)."""
    C = np.zeros(B.shape)
    for k in range(B.shape[0]):
        for i in range(3):
            for m in range(3):
                a = A[k, i, m]
                for j in range(3):
                    C[k, i, j] += a * B[k, j, m]
    return C


@njit
def rotate_rows(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``R @ x[k]`` for each row ``k`` of ``x`` (one matrix for all): (n, 3)."""
    y = np.zeros(x.shape)
    for k in range(x.shape[0]):
        for i in range(3):
            for j in range(3):
                y[k, i] += R[i, j] * x[k, j]
    return y


@njit
def unrotate_rows(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``R.T @ x[k]`` for each row ``k`` of ``x``: (n, 3)."""
    y = np.zeros(x.shape)
    for k in range(x.shape[0]):
        for i in range(3):
            for j in range(3):
                y[k, i] += R[j, i] * x[k, j]
    return y


@njit
def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[k] x b[k]`` for each ``k``: (n, 3) (the formula of
    :func:`~panther_drake.math.so3.cross3`)."""
    c = np.empty(a.shape)
    for k in range(a.shape[0]):
        c[k, 0] = a[k, 1] * b[k, 2] - a[k, 2] * b[k, 1]
        c[k, 1] = a[k, 2] * b[k, 0] - a[k, 0] * b[k, 2]
        c[k, 2] = a[k, 0] * b[k, 1] - a[k, 1] * b[k, 0]
    return c


@njit
def dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[k] . b[k]`` for each ``k``: (n,)."""
    d = np.zeros(a.shape[0])
    for k in range(a.shape[0]):
        for i in range(3):
            d[k] += a[k, i] * b[k, i]
    return d


@njit
def inv3(A: np.ndarray) -> np.ndarray:
    """The inverse of a 3x3 matrix, ``adj(A) / det(A)``: its rows are the cross products
    of ``A``'s columns, ``inv(A) = [a_1 x a_2; a_2 x a_0; a_0 x a_1] / (a_0 . (a_1 x
    a_2))``.  For the well-conditioned (e.g. damped) matrices of the laws: no pivoting, no
    singularity check (a singular ``A`` gives inf or NaN)."""
    C = np.empty((3, 3))
    for r in range(3):  # row r: column (r + 1) x column (r + 2)
        i, j = (r + 1) % 3, (r + 2) % 3
        C[r, 0] = A[1, i] * A[2, j] - A[2, i] * A[1, j]
        C[r, 1] = A[2, i] * A[0, j] - A[0, i] * A[2, j]
        C[r, 2] = A[0, i] * A[1, j] - A[1, i] * A[0, j]
    det = A[0, 0] * C[0, 0] + A[1, 0] * C[0, 1] + A[2, 0] * C[0, 2]
    return C / det


@njit
def solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``A x = b`` for a 3x3 ``A`` (:func:`inv3`'s closed form, the same
    caveats)."""
    C = inv3(A)
    x = np.zeros(3)
    for i in range(3):
        for j in range(3):
            x[i] += C[i, j] * b[j]
    return x
