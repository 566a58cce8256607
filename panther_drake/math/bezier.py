"""Bezier polynomials and their linear integration operator (Appendix A).

A Bezier polynomial of order ``M`` over a duration ``T`` (s) is

    x(t) = sum_{k=0}^{M} alpha[k] * b_{k,M}(t / T),
    b_{k,M}(s) = C(M, k) s^k (1 - s)^(M - k),

with coefficients (control points) ``alpha`` of shape ``(M + 1, d)``: one row
per control point, one column per dimension (the thesis' layout, e.g.
``alpha_q in R^{(M+2) x 3}`` in (A.1)).  Drake's ``BezierCurve`` stores the
transpose (``d x (M + 1)``); :func:`to_drake` converts.

Integration (A.1)-(A.2): the derivative of an order ``M + 1`` polynomial with
coefficients ``beta`` has coefficients ``(M + 1)/T (beta[k+1] - beta[k])``.
Stacking those ``M + 1`` equations with ``beta[0] = x0`` gives

    (M + 1)/T * Phi(M, T) @ beta = [alpha; x0],

which :func:`integrate_coefficients` solves and :func:`integration_operator`
exposes as the linear map ``beta = A @ alpha + B @ x0[None, :]``.
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import BezierCurve
from scipy.special import comb

__all__ = [
    "bernstein_basis",
    "bezier_eval",
    "differentiate_coefficients",
    "integrate_coefficients",
    "integration_operator",
    "phi_matrix",
    "to_drake",
]


def _check_order(M: int) -> int:
    if isinstance(M, bool) or int(M) != M or M < 0:
        raise ValueError(f"Bezier order M must be a non-negative integer, got {M!r}")
    return int(M)


def _check_duration(T: float) -> float:
    T = float(T)
    if not np.isfinite(T) or T <= 0.0:
        raise ValueError(f"Bezier duration T must be a positive finite number (s), got {T}")
    return T


def _as_coefficients(alpha: np.ndarray) -> tuple[np.ndarray, bool]:
    """Return ``alpha`` as ``(M + 1, d)`` float array and whether it was 1-D."""
    alpha = np.asarray(alpha, dtype=float)
    if alpha.ndim == 1:
        alpha2, was_1d = alpha[:, None], True
    elif alpha.ndim == 2:
        alpha2, was_1d = alpha, False
    else:
        raise ValueError(
            f"Bezier coefficients must have shape (M+1,) or (M+1, d), got {alpha.shape}"
        )
    if alpha2.shape[0] < 1:
        raise ValueError("Bezier coefficients need at least one control point")
    if not np.all(np.isfinite(alpha2)):
        raise ValueError("Bezier coefficients must be finite")
    return alpha2, was_1d


def bernstein_basis(M: int, s: np.ndarray | float) -> np.ndarray:
    """Bernstein basis of order ``M`` at normalized times ``s`` in [0, 1].

    Returns shape ``(M + 1,)`` for scalar ``s`` and ``(len(s), M + 1)`` for an
    array: ``B[j, k] = C(M, k) s_j^k (1 - s_j)^(M - k)``.
    """
    M = _check_order(M)
    s_arr = np.asarray(s, dtype=float)
    scalar = s_arr.ndim == 0
    s_arr = np.atleast_1d(s_arr)
    if s_arr.ndim != 1:
        raise ValueError(f"s must be a scalar or 1-D array, got shape {s_arr.shape}")
    tol = 1e-12
    if not np.all(np.isfinite(s_arr)) or np.any(s_arr < -tol) or np.any(s_arr > 1.0 + tol):
        raise ValueError("normalized time s must lie in [0, 1]")
    s_arr = np.clip(s_arr, 0.0, 1.0)
    k = np.arange(M + 1)
    B = comb(M, k)[None, :] * s_arr[:, None] ** k * (1.0 - s_arr[:, None]) ** (M - k)
    return B[0] if scalar else B


def bezier_eval(alpha: np.ndarray, t: np.ndarray | float, T: float) -> np.ndarray:
    """Evaluate the Bezier polynomial with coefficients ``alpha`` at times ``t`` in [0, T].

    ``alpha``: ``(M + 1, d)`` (or ``(M + 1,)`` for a scalar polynomial);
    ``t`` (s): scalar or 1-D.  Returns ``(d,)`` for scalar ``t``, ``(len(t), d)``
    otherwise (the ``d`` axis is dropped when ``alpha`` is 1-D).
    """
    T = _check_duration(T)
    alpha2, was_1d = _as_coefficients(alpha)
    t_arr = np.asarray(t, dtype=float)
    B = bernstein_basis(alpha2.shape[0] - 1, t_arr / T)
    X = B @ alpha2
    return X[..., 0] if was_1d else X


def phi_matrix(M: int, T: float) -> np.ndarray:
    """``Phi(M, T)`` in R^{(M+2) x (M+2)} exactly as (A.2).

    1-based: ``Phi[i, i] = -1`` and ``Phi[i, i+1] = 1`` for ``i = 1..M+1``,
    ``Phi[M+2, 1] = T / (M + 1)``, zero elsewhere.
    """
    M = _check_order(M)
    T = _check_duration(T)
    n = M + 2
    Phi = np.zeros((n, n))
    idx = np.arange(M + 1)
    Phi[idx, idx] = -1.0
    Phi[idx, idx + 1] = 1.0
    Phi[M + 1, 0] = T / (M + 1)
    return Phi


def integration_operator(M: int, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear map of (A.1): ``alpha_int = A @ alpha + B @ x0[None, :]``.

    ``alpha`` (M + 1, d) are the coefficients of the rate ``x_dot`` (order M),
    ``x0`` (d,) the initial value, ``alpha_int`` (M + 2, d) the coefficients of
    ``x(t) = x0 + int_0^t x_dot`` (order M + 1).  Returns ``A`` (M+2, M+1) and
    ``B`` (M+2, 1); they are the columns of ``((M + 1)/T Phi)^{-1}``, written in
    closed form: ``alpha_int[k] = x0 + T/(M+1) sum_{i<k} alpha[i]``.  Both act on
    the control-point axis, so they apply unchanged to symbolic arrays of
    decision variables in a ``MathematicalProgram`` (e.g. (4.3)); wrap such
    products in ``np.errstate(invalid="ignore")`` to silence numpy's spurious
    "invalid value encountered in matmul" on object arrays (RobotLocomotion/drake#17898).
    """
    M = _check_order(M)
    T = _check_duration(T)
    A = np.tril(np.ones((M + 2, M + 1)), k=-1) * (T / (M + 1))
    B = np.ones((M + 2, 1))
    return A, B


def integrate_coefficients(alpha: np.ndarray, x0: np.ndarray | float, T: float) -> np.ndarray:
    """Solve (A.1) for the coefficients of the integral of a Bezier polynomial.

    ``alpha`` (M + 1, d): rate coefficients; ``x0`` (d,): value at t = 0;
    ``T`` (s): duration.  Returns ``alpha_int`` (M + 2, d) with
    ``(M + 1)/T (alpha_int[i+1] - alpha_int[i]) = alpha[i]`` and
    ``alpha_int[0] = x0``.  1-D ``alpha`` with scalar ``x0`` gives a 1-D result.
    """
    T = _check_duration(T)
    alpha2, was_1d = _as_coefficients(alpha)
    d = alpha2.shape[1]
    x0_arr = np.asarray(x0, dtype=float).reshape(-1)
    if x0_arr.shape != (d,):
        raise ValueError(
            f"x0 must have {d} entries to match alpha of shape {alpha2.shape}, got {x0_arr.size}"
        )
    if not np.all(np.isfinite(x0_arr)):
        raise ValueError("x0 must be finite")
    A, B = integration_operator(alpha2.shape[0] - 1, T)
    out = A @ alpha2 + B @ x0_arr[None, :]
    return out[:, 0] if was_1d else out


def differentiate_coefficients(alpha: np.ndarray, T: float) -> np.ndarray:
    """Coefficients (M, d) of the time derivative of an order-M Bezier polynomial.

    The inverse of :func:`integrate_coefficients` (the first M + 1 rows of (A.1)).
    """
    T = _check_duration(T)
    alpha2, was_1d = _as_coefficients(alpha)
    M = alpha2.shape[0] - 1
    if M == 0:
        out = np.zeros((1, alpha2.shape[1]))
    else:
        out = (M / T) * np.diff(alpha2, axis=0)
    return out[:, 0] if was_1d else out


def to_drake(alpha: np.ndarray, t0: float, T: float) -> BezierCurve:
    """Drake ``BezierCurve`` on ``[t0, t0 + T]`` with control points ``alpha.T``.

    A 1-D ``alpha`` becomes a 1-row curve.
    """
    T = _check_duration(T)
    alpha2, _ = _as_coefficients(alpha)
    t0 = float(t0)
    if not np.isfinite(t0):
        raise ValueError(f"t0 must be finite, got {t0}")
    return BezierCurve(t0, t0 + T, np.ascontiguousarray(alpha2.T))
