"""SO(3) helpers for the representation-free MPC (Chapter 3).

Conventions:

- ``R`` (``R_WB``) maps vectors expressed in the body frame B to the world
  (inertial) frame W, called {S} in the thesis.  World z is up.
- ``vec`` stacks columns (column-major, as MATLAB and the thesis do), so
  ``vec(R) = [R[:, 0]; R[:, 1]; R[:, 2]]``.
- Angles are in radians; rotation vectors ``xi`` (axis times angle) in rad.
- Euler angles follow the Z-Y-X body sequence of (3.1),
  ``R = Rz(yaw) Ry(pitch) Rx(roll)``, which is Drake's ``RollPitchYaw``.

The maps are written once, as numba kernels without validation (:func:`hat3`,
:func:`exp3`, :func:`log3`, :func:`right_jacobian_inverse3`, and the small helpers
:func:`cross3`, :func:`vee_skew3`, :func:`mm`, :func:`mv`) that the compiled control
laws call; the public functions (:func:`hat`, :func:`exp_so3`, :func:`log_so3`,
:func:`right_jacobian_inverse`) validate their input and call them.  The Euler-angle
conversions delegate to :class:`pydrake.math.RollPitchYaw`.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from panther_drake.jit import njit

__all__ = [
    "N_MATRIX",
    "N_PINV",
    "cross3",
    "euler_rate_matrix",
    "euler_rate_matrix_inverse",
    "euler_zyx_from_rotation",
    "exp3",
    "exp_so3",
    "hat",
    "hat3",
    "kappa_inv",
    "log3",
    "log_so3",
    "mm",
    "mv",
    "orthonormalize",
    "right_jacobian_inverse",
    "right_jacobian_inverse3",
    "rotation_from_euler_zyx",
    "unvec",
    "vec",
    "vee",
    "vee_skew3",
]


# --------------------------------------------------------------------------
# Compiled kernels (no validation): the one implementation of each map
# --------------------------------------------------------------------------
_SMALL_ANGLE = 1e-4  # rad; below this the Taylor series are exact to double precision
# Below this |sin(angle)| the skew part of R is round-off; both +-angle*axis then
# reproduce R to ~1e-13, and log_so3 returns the canonical sign.
_PI_SIGN_TOL = 1e-13
# Beyond pi - this (rad) the axis of log_so3 comes from the symmetric part of R.
_NEAR_PI = 1e-2
# Below this angle (rad) J_r^{-1} uses the Taylor series of its coefficient.
_SMALL_ANGLE_JR = 1e-3


@njit
def mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The product ``a @ b`` of small matrices (loops: below about 10 x 10 they beat a
    call into BLAS, which is what ``@`` compiles to)."""
    n, m, q = a.shape[0], a.shape[1], b.shape[1]
    c = np.zeros((n, q))
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            for j in range(q):
                c[i, j] += aik * b[k, j]
    return c


@njit
def mv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The product ``a @ x`` of a small matrix and a vector (see :func:`mm`)."""
    y = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            y[i] += a[i, k] * x[k]
    return y


@njit
def hat3(v: np.ndarray) -> np.ndarray:
    """Hat map of one 3-vector: ``hat3(a) @ b == cross(a, b)`` (Section 3.2.1)."""
    S = np.zeros((3, 3))  # entry by entry: a nested-list literal is slow in numba
    S[0, 1], S[0, 2] = -v[2], v[1]
    S[1, 0], S[1, 2] = v[2], -v[0]
    S[2, 0], S[2, 1] = -v[1], v[0]
    return S


@njit
def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of 3-vectors."""
    c = np.empty(3)
    c[0] = a[1] * b[2] - a[2] * b[1]
    c[1] = a[2] * b[0] - a[0] * b[2]
    c[2] = a[0] * b[1] - a[1] * b[0]
    return c


@njit
def vee_skew3(M: np.ndarray) -> np.ndarray:
    """``vee((M - M^T) / 2)``: the rotation-vector part of a 3x3 matrix."""
    w = np.empty(3)
    w[0] = 0.5 * (M[2, 1] - M[1, 2])
    w[1] = 0.5 * (M[0, 2] - M[2, 0])
    w[2] = 0.5 * (M[1, 0] - M[0, 1])
    return w


@njit
def _hat_rows(v: np.ndarray) -> np.ndarray:
    """:func:`hat3` of each row of ``v`` (K, 3): (K, 3, 3)."""
    S = np.empty((v.shape[0], 3, 3))
    for k in range(v.shape[0]):
        S[k] = hat3(v[k])
    return S


@njit
def exp3(xi: np.ndarray) -> np.ndarray:
    """``exp(hat(xi))`` by Rodrigues' formula, ``xi`` (rad) a rotation vector; the
    coefficients ``sin(t)/t`` and ``(1 - cos t)/t^2`` by their Taylor series below
    1e-4 rad (exact to round-off at and near zero)."""
    x, y, z = xi[0], xi[1], xi[2]
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < _SMALL_ANGLE:
        t2 = theta * theta
        a, b = 1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / (theta * theta)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y
    R[1, 0], R[1, 1], R[1, 2] = b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x
    R[2, 0], R[2, 1], R[2, 2] = b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)
    return R


@njit
def log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector ``xi`` (rad), ``|xi| <= pi``, with ``exp3(xi) = R``.

    The angle is ``atan2(|vee(R - R^T)|/2, (tr R - 1)/2)`` (accurate near 0 and pi,
    where ``arccos`` loses half the digits); near 0 ``t / sin t`` is its Taylor
    series; near pi the axis comes from the symmetric part
    ``(R + R^T)/2 - cos(t) I = (1 - cos t) a a^T`` with the sign of the skew part
    ``vee(R - R^T) = 2 sin(t) a``, and at pi (skew part at round-off) the axis has
    its largest-magnitude component positive.
    """
    w = vee_skew3(R)  # sin(t) a
    s = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = math.atan2(s, c)
    if theta < _SMALL_ANGLE:
        t2 = theta * theta
        return (1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0) * w  # t/sin(t) series
    if theta < math.pi - _NEAR_PI:
        return (theta / s) * w
    B = 0.5 * (R + R.T) - c * np.eye(3)  # = (1 - c) a a^T
    i = int(np.argmax(np.diag(B)))
    a = B[:, i] / math.sqrt(max(B[i, i], 0.0) * (1.0 - c))
    a = a / math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if s > _PI_SIGN_TOL:
        if a[0] * w[0] + a[1] * w[1] + a[2] * w[2] < 0.0:
            a = -a
    elif a[int(np.argmax(np.abs(a)))] < 0.0:
        a = -a
    return theta * a


@njit
def right_jacobian_inverse3(xi: np.ndarray) -> np.ndarray:
    """``J_r^{-1}(xi) = I + hat(xi)/2 + g(t) hat(xi)^2``, ``t = |xi| < 2 pi``, with
    ``g = 1/t^2 - (1 + cos t) / (2 t sin t)`` (its Taylor series below 1e-3 rad)."""
    theta = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
    if theta < _SMALL_ANGLE_JR:
        t2 = theta * theta
        g = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        g = 1.0 / (theta * theta) - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    K = hat3(xi)
    return np.eye(3) + 0.5 * K + g * mm(K, K)


# --------------------------------------------------------------------------
# hat / vee / vec
# --------------------------------------------------------------------------
def hat(v: np.ndarray) -> np.ndarray:
    """Hat map R^3 -> so(3): ``hat(a) @ b == cross(a, b)`` (Section 3.2.1).

    Vectorized: ``v`` of shape ``(..., 3)`` gives ``(..., 3, 3)``.
    """
    v = np.asarray(v, dtype=float)
    if v.shape[-1:] != (3,):
        raise ValueError(f"hat expects a (..., 3) array, got shape {v.shape}")
    return _hat_rows(np.ascontiguousarray(v.reshape(-1, 3))).reshape((*v.shape[:-1], 3, 3))


def vee(S: np.ndarray, atol: float | None = 1e-6) -> np.ndarray:
    """Vee map so(3) -> R^3, the inverse of :func:`hat`.

    Returns the vector of the skew-symmetric part ``(S - S^T) / 2``.  When
    ``atol`` is not None, raises ``ValueError`` if ``S`` is not skew-symmetric
    to within ``atol * max(1, max|S|)`` (a loose check that catches passing a
    rotation matrix by mistake).  Vectorized over leading dimensions.
    """
    S = np.asarray(S, dtype=float)
    if S.shape[-2:] != (3, 3):
        raise ValueError(f"vee expects a (..., 3, 3) array, got shape {S.shape}")
    if atol is not None:
        sym = S + np.swapaxes(S, -1, -2)
        scale = max(1.0, float(np.max(np.abs(S)))) if S.size else 1.0
        if np.max(np.abs(sym), initial=0.0) > 2.0 * atol * scale:
            raise ValueError("vee: matrix is not skew-symmetric")
    return 0.5 * np.stack(
        [
            S[..., 2, 1] - S[..., 1, 2],
            S[..., 0, 2] - S[..., 2, 0],
            S[..., 1, 0] - S[..., 0, 1],
        ],
        axis=-1,
    )


def vec(M: np.ndarray) -> np.ndarray:
    """Column-major vectorization of a matrix: ``vec(M)[i + rows * j] = M[i, j]``."""
    M = np.asarray(M, dtype=float)
    if M.ndim != 2:
        raise ValueError(f"vec expects a 2-D array, got shape {M.shape}")
    return M.reshape(-1, order="F")


def unvec(v: np.ndarray, rows: int = 3, cols: int | None = None) -> np.ndarray:
    """Inverse of :func:`vec`: reshape a column-major vector into ``rows x cols``."""
    v = np.asarray(v, dtype=float).reshape(-1)
    if cols is None:
        cols = v.size // rows
    if rows * cols != v.size:
        raise ValueError(f"unvec: cannot reshape {v.size} entries into {rows}x{cols}")
    return v.reshape((rows, cols), order="F")


def _make_n_matrix() -> np.ndarray:
    """The columns ``vec(hat(e_k))`` written out (not computed with :func:`hat`, whose
    kernel would compile at import)."""
    return np.array([
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0],  # vec(hat(e_1))
        [0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],  # vec(hat(e_2))
        [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # vec(hat(e_3))
    ]).T


#: The constant 9x3 matrix of Section 3.2.3 with ``vec(hat(v)) = N_MATRIX @ v`` (3.18).
N_MATRIX: np.ndarray = _make_n_matrix()
N_MATRIX.setflags(write=False)

#: Left pseudo-inverse ``N^+`` of :data:`N_MATRIX` used in (3.25). Since
#: ``N^T N = 2 I``, ``N^+ = N^T / 2`` and ``N^+ vec(S) = vee(S)`` for skew ``S``.
N_PINV: np.ndarray = N_MATRIX.T / 2.0
N_PINV.setflags(write=False)


# --------------------------------------------------------------------------
# exp / log
# --------------------------------------------------------------------------
def exp_so3(xi: np.ndarray) -> np.ndarray:
    """Exponential map so(3) -> SO(3): ``exp(hat(xi))`` by Rodrigues' formula.

    ``xi`` (rad) is a rotation vector (axis times angle).  Uses Taylor series
    of ``sin(t)/t`` and ``(1 - cos t)/t^2`` for angles below 1e-4 rad, so the
    result is exact to round-off at and near zero (:func:`exp3`).
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (3,):
        raise ValueError(f"exp_so3 expects a 3-vector, got shape {xi.shape}")
    if not np.all(np.isfinite(xi)):
        raise ValueError("exp_so3: non-finite rotation vector")
    return exp3(xi)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Logarithm map SO(3) -> R^3: the rotation vector ``xi`` with ``exp_so3(xi) = R``.

    The result has ``|xi| <= pi``; robust near 0 and at pi (see :func:`log3`).
    ``R`` should be a rotation matrix (orthonormal, det +1); it is not
    projected, so pass ``orthonormalize(R)`` for noisy inputs.
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"log_so3 expects a 3x3 matrix, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ValueError("log_so3: non-finite matrix")
    return log3(R)


def right_jacobian_inverse(xi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian ``J_r^{-1}(xi)`` of SO(3).

    If ``R(t) = R0 exp(hat(xi(t)))`` then ``R^T R_dot = hat(w_B)`` with
    ``xi_dot = J_r^{-1}(xi) w_B``.  Used by the Lie-group integrator in
    :mod:`panther_drake.dynamics.srb`.  Valid for ``|xi| < 2 pi``.
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (3,):
        raise ValueError(f"right_jacobian_inverse expects a 3-vector, got shape {xi.shape}")
    return right_jacobian_inverse3(xi)


# --------------------------------------------------------------------------
# Projection
# --------------------------------------------------------------------------
def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Closest rotation matrix to ``R`` in the Frobenius norm (SVD projection, det +1)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"orthonormalize expects a 3x3 matrix, got shape {R.shape}")
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt))) or 1.0])
    return U @ D @ Vt


# --------------------------------------------------------------------------
# Euler angles, Z-Y-X (3.1)-(3.4)
# --------------------------------------------------------------------------
@njit
def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of (3.1), compiled (for the laws that build it at
    run time; :func:`rotation_from_euler_zyx` is Drake's)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    R = np.empty((3, 3))  # entry by entry: nested-list literals are slow in numba
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    return R


def rotation_from_euler_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` of (3.1); angles in rad.

    This is exactly Drake's ``RollPitchYaw(roll, pitch, yaw).ToRotationMatrix()``
    (space-fixed X-Y-Z = body-fixed Z-Y-X).
    """
    return RollPitchYaw(float(roll), float(pitch), float(yaw)).ToRotationMatrix().matrix()


def euler_zyx_from_rotation(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_from_euler_zyx`: ``[roll, pitch, yaw]`` (rad).

    Ranges ``roll, yaw in [-pi, pi]`` and ``pitch in [-pi/2, pi/2]`` (Drake's
    high-accuracy ``RollPitchYaw(RotationMatrix)``).
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"expected a 3x3 matrix, got shape {R.shape}")
    return RollPitchYaw(RotationMatrix(R)).vector()


def _rpy(theta: np.ndarray) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (3,):
        raise ValueError(f"expected Euler angles [roll, pitch, yaw], got shape {theta.shape}")
    return theta


def euler_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """``T_Theta`` of (3.2): world angular velocity ``w_W = T_Theta @ Theta_dot``.

    ``theta = Theta = [roll phi, pitch theta, yaw psi]`` (rad), Z-Y-X as in (3.1).
    Depends on pitch and yaw only; singular at pitch = +-pi/2.
    """
    _, p, y = _rpy(theta)
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cp * cy, -sy, 0.0], [cp * sy, cy, 0.0], [-sp, 0.0, 1.0]])


def euler_rate_matrix_inverse(theta: np.ndarray) -> np.ndarray:
    """``T_Theta^{-1}`` of (3.3): ``Theta_dot = T_Theta^{-1} @ w_W``.

    Raises ``ValueError`` at the gimbal-lock singularity ``cos(pitch) = 0``.
    """
    _, p, y = _rpy(theta)
    cp, cy, sy = math.cos(p), math.cos(y), math.sin(y)
    if abs(cp) < 1e-12:
        raise ValueError("euler_rate_matrix_inverse: singular at pitch = +-pi/2")
    tp = math.tan(p)
    return np.array([[cy / cp, sy / cp, 0.0], [-sy, cy, 0.0], [cy * tp, sy * tp, 1.0]])


def kappa_inv(theta: np.ndarray) -> float:
    """Distance-to-singularity metric ``1 / cond_2(T_Theta)`` of (3.4), in [0, 1].

    The singular values of ``T_Theta`` are known in closed form: the columns
    of (3.2) are unit vectors with ``T^T T = [[1, 0, -s], [0, 1, 0], [-s, 0, 1]]``,
    ``s = sin(pitch)``, whose eigenvalues are ``1 - |s|, 1, 1 + |s|``.  Hence
    ``kappa^{-1} = sqrt((1 - |s|) / (1 + |s|))``: 1 at pitch 0, monotonically
    decreasing in ``|pitch|`` on [0, pi/2], exactly 0 at pitch = +-pi/2 (no
    division by zero, no warnings).  Equal to ``1/np.linalg.cond(T, 2)`` (tested).
    """
    _, p, _ = _rpy(theta)
    s = min(abs(math.sin(p)), 1.0)
    return math.sqrt((1.0 - s) / (1.0 + s))
