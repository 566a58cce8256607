"""Forward kinematics of the abduction-hip-knee legs of a quadruped, in the body frame B.

Leg ``i`` (:class:`~panther_drake.robots.quadruped.LegGeometry`) with joint angles
``q = [q_a, q_h, q_k]``::

    R_A = Rx(s_a q_a),  R_T = R_A Ry(s_h q_h),  R_S = R_T Ry(s_k q_k)
    p_H = p_A + R_A o_H,   p_K = p_H + R_T o_K,   p_F = p_K + R_S o_F

(``p_A`` the ABAD origin, ``o_H``, ``o_K``, ``o_F`` the offsets of the hip, knee and foot
centre in the frame before them, ``s`` the axes' signs; Panther's Fig. 2.7 leg is
``o_H = [0, +-d, 0]``, ``o_K = [0, 0, -l1]``, ``o_F = [0, 0, -l2]``).  With the joint axes in
B, ``z_a = s_a e_x``, ``z_h = z_k = s R_A e_y``, the foot velocity relative to B is
``v_F = J q_dot`` with the columns ``J_j = z_j x (p_F - p_j)``, and its bias acceleration
(the ``J_dot q_dot`` of (2.14)) is

    J_dot q_dot = sum_j q_dot_j [ (w_{j-1} x z_j) x (p_F - p_j) + z_j x (v_F - v_j) ],

``w_j`` the angular velocity of the link after joint ``j`` and ``v_j`` the velocity of
joint ``j``'s origin (both relative to B).  The tests check all of it against
MultibodyPlant.  Positions are of the foot-sphere centre; units m, rad, s.
"""

from __future__ import annotations

import math

import numpy as np

from panther_drake.jit import all_finite, njit
from panther_drake.math.small import cross_rows, mm_rows, mv_rows
from panther_drake.math.so3 import cross3, mm, mv
from panther_drake.robots.quadruped import LegGeometry

#: Layout of the vector :func:`leg_kinematics` fills: foot positions ``p_BF`` (4 x 3),
#: Jacobians ``J`` (4 x 3 x 3, row-major), foot velocities ``v_BF = J q_dot`` (4 x 3), bias
#: accelerations ``J_dot q_dot`` (4 x 3) and the shanks' angular velocities ``w_BS``
#: (4 x 3), all relative to B and in B.
P_BF = slice(0, 12)
JACOBIAN = slice(12, 48)
V_BF = slice(48, 60)
JDOT_V = slice(60, 72)
W_BS = slice(72, 84)
KINEMATICS_SIZE = 84


@njit
def _rot_x(a: np.ndarray) -> np.ndarray:
    """``Rx(a[k])`` for each angle ``a[k]`` (rad): (n, 3, 3)."""
    R = np.zeros((a.shape[0], 3, 3))  # entry by entry: nested-list literals are slow in numba
    for k in range(a.shape[0]):
        c, s = math.cos(a[k]), math.sin(a[k])
        R[k, 0, 0], R[k, 1, 1], R[k, 1, 2], R[k, 2, 1], R[k, 2, 2] = 1.0, c, -s, s, c
    return R


@njit
def _rot_y(a: np.ndarray) -> np.ndarray:
    """``Ry(a[k])`` for each angle ``a[k]`` (rad): (n, 3, 3)."""
    R = np.zeros((a.shape[0], 3, 3))
    for k in range(a.shape[0]):
        c, s = math.cos(a[k]), math.sin(a[k])
        R[k, 0, 0], R[k, 0, 2], R[k, 1, 1], R[k, 2, 0], R[k, 2, 2] = c, s, 1.0, -s, c
    return R


@njit
def leg_frames(legs: LegGeometry, q: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint origins, link rotations and joint axes of the four legs at the joint angles
    ``q`` (12), computed for all legs at once (each array's first axis is the leg).

    Returns ``(p, R, z)``: ``p`` (4, 4, 3) the ABAD, HIP, KNEE origins and the foot centre;
    ``R`` (4, 3, 3, 3) the rotations of the ABAD link, thigh and shank; ``z`` (4, 3, 3) the
    three joint axes; all in B.
    """
    s = legs.joint_sign
    angle = np.ascontiguousarray(q).reshape(4, 3) * s  # about the unsigned axes
    R = np.empty((4, 3, 3, 3))
    R[:, 0] = _rot_x(angle[:, 0])  # R_A
    R[:, 1] = mm_rows(R[:, 0], _rot_y(angle[:, 1]))  # R_T = R_A Ry
    R[:, 2] = mm_rows(R[:, 1], _rot_y(angle[:, 2]))  # R_S = R_T Ry
    p = np.empty((4, 4, 3))
    p[:, 0] = legs.abad_origin
    p[:, 1] = p[:, 0] + mv_rows(R[:, 0], legs.hip_origin)
    p[:, 2] = p[:, 1] + mv_rows(R[:, 1], legs.knee_origin)
    p[:, 3] = p[:, 2] + mv_rows(R[:, 2], legs.foot_origin)
    z = np.zeros((4, 3, 3))
    for i in range(4):
        z[i, 0, 0] = s[i, 0]
        z[i, 1] = s[i, 1] * R[i, 0, :, 1]
        z[i, 2] = s[i, 2] * R[i, 0, :, 1]
    return p, R, z


@njit
def foot_positions(legs: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Foot-centre positions ``p_BF`` (4, 3) for the 12 joint angles ``q`` (rad)."""
    p, _, _ = leg_frames(legs, q)
    return p[:, 3].copy()


@njit
def leg_kinematics(legs: LegGeometry, q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """Fills ``out`` (:data:`KINEMATICS_SIZE`) with ``p_BF``, ``J``, ``v_BF``,
    ``J_dot q_dot`` and ``w_BS`` of the four legs (module docstring) for the joint angles
    ``q`` (12, rad) and rates ``v`` (12, rad/s).

    Raises:
        ValueError: NaN or inf in ``q`` or ``v``.
    """
    if not (all_finite(q) and all_finite(v)):
        raise ValueError("leg kinematics: the joint state contains NaN or inf")
    p, _, z = leg_frames(legs, q)
    q_dot = np.ascontiguousarray(v).reshape(4, 3)
    foot = p[:, 3]
    J = out[12:48].reshape(4, 3, 3)  # JACOBIAN, filled in place
    for j in range(3):
        J[:, :, j] = cross_rows(z[:, j], foot - p[:, j])
    v_F = mv_rows(J, q_dot)
    # Angular velocities w_j of the links and velocities v_j of the joint origins.
    w = np.zeros((4, 3))
    v_j = np.zeros((4, 3))
    bias = np.zeros((4, 3))
    for j in range(3):
        if j > 0:
            v_j += cross_rows(w, p[:, j] - p[:, j - 1])
        z_j, q_dot_j = z[:, j], q_dot[:, j:j + 1]
        bias += q_dot_j * (cross_rows(cross_rows(w, z_j), foot - p[:, j])
                           + cross_rows(z_j, v_F - v_j))
        w += z_j * q_dot_j
    out[0:12].reshape(4, 3)[:] = foot  # P_BF
    out[48:60] = v_F.reshape(12)  # V_BF
    out[60:72] = bias.reshape(12)  # JDOT_V
    out[72:84] = w.reshape(12)  # W_BS


def unpack_kinematics(k: np.ndarray) -> dict[str, np.ndarray]:
    """The fields of a :func:`leg_kinematics` vector as arrays (views): ``p_BF``, ``v_BF``,
    ``jdot_v``, ``w_BS`` (4, 3) and ``J`` (4, 3, 3)."""
    k = np.asarray(k, dtype=float)
    if k.shape != (KINEMATICS_SIZE,):
        raise ValueError(f"leg kinematics must have {KINEMATICS_SIZE} entries, got {k.shape}")
    return {"p_BF": k[P_BF].reshape(4, 3), "J": k[JACOBIAN].reshape(4, 3, 3),
            "v_BF": k[V_BF].reshape(4, 3), "jdot_v": k[JDOT_V].reshape(4, 3),
            "w_BS": k[W_BS].reshape(4, 3)}


def compute_leg_kinematics(legs: LegGeometry, q: np.ndarray,
                           v: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """:func:`leg_kinematics` with its inputs checked, unpacked (see
    :func:`unpack_kinematics`); ``v`` defaults to zero."""
    q = np.asarray(q, dtype=float)
    v = np.zeros(12) if v is None else np.asarray(v, dtype=float)
    if q.shape != (12,) or v.shape != (12,) or not np.isfinite(q).all() \
            or not np.isfinite(v).all():
        raise ValueError(f"joint angles and rates must be 12 finite numbers each, got shapes "
                         f"{q.shape}, {v.shape}")
    out = np.empty(KINEMATICS_SIZE)
    leg_kinematics(legs, q, v, out)
    return unpack_kinematics(out)


@njit
def _leg_ik(legs: LegGeometry, i: int, target: np.ndarray, q0: np.ndarray,
            iterations: int) -> tuple[np.ndarray, float]:
    q = q0.copy()
    q12 = np.zeros(12)  # leg i's angles among the four legs' (the others unused)
    err = 0.0
    for _ in range(iterations):
        q12[3 * i: 3 * i + 3] = q
        p_all, _, z_all = leg_frames(legs, q12)
        p, z = p_all[i], z_all[i]
        e = target - p[3]
        err = math.sqrt(e @ e)
        if err < 1e-12:
            break
        J = np.empty((3, 3))
        for j in range(3):
            J[:, j] = cross3(z[j], p[3] - p[j])
        # Damped least squares: robust near the workspace boundary.
        q = q + mv(J.T.copy(), np.linalg.solve(mm(J, J.T.copy()) + 1e-8 * np.eye(3), e))
    return q, err


def inverse_kinematics(legs: LegGeometry, i: int, p_BF: np.ndarray, q0: np.ndarray,
                       tol: float = 1e-9) -> np.ndarray:
    """Joint angles (3) of leg ``i`` placing its foot centre at ``p_BF`` (B, m), by Newton's
    method from ``q0`` (which picks the branch, e.g. the knee bent backward).

    Raises:
        ValueError: the target is out of reach (no convergence to ``tol``).
    """
    target = np.asarray(p_BF, dtype=float)
    if target.shape != (3,) or not np.isfinite(target).all():
        raise ValueError(f"foot position must be a finite 3-vector, got {p_BF!r}")
    q, err = _leg_ik(legs, int(i), target, np.asarray(q0, dtype=float), 100)
    if not err <= tol:
        raise ValueError(f"foot position {target} of leg {i} is out of reach "
                         f"(residual {err:.3g} m)")
    return q
