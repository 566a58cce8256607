"""Foot placement (2.17): velocity feed-forward plus capture-point feedback::

    p_step = p^h + (T_st / 2) v_d^h + sqrt(z0 / g) (v^h - v_d^h)          (2.17)

on the ground plane, with ``p^h`` the hip's ground projection and ``v^h``, ``v_d^h`` its
measured and desired velocities.  The offset from the hip is clipped per horizontal axis
(the author's public RF-MPC code clipped it to +-0.15 m).  :func:`footholds` applies it to
the four legs of a body state and a velocity command, with the hip predicted to the
touchdown.  Frames: world, m, m/s.
"""

from __future__ import annotations

import math

import numpy as np

from panther_drake.jit import njit
from panther_drake.math.so3 import cross3, mv

GRAVITY = 9.81  # m/s^2


@njit
def foot_placement(p_hip: np.ndarray, v_hip: np.ndarray, v_des: np.ndarray, t_stance: float,
                   z0: float, gravity: float = GRAVITY, max_offset: float = 0.15,
                   ground_z: float = 0.0) -> np.ndarray:
    """Touchdown location (3,) of one foot by (2.17).

    Args:
        p_hip: hip position (3,) in W (m); its ground projection is used.
        v_hip: hip velocity (3,) in W (m/s); only x, y are used.
        v_des: desired hip velocity (3,) in W (m/s).
        t_stance: prescribed stance time T_st (s), > 0.
        z0: nominal hip height z0^h (m), > 0.
        max_offset: clip of the offset from the hip projection per axis (m).
        ground_z: height of the (flat) ground (m).
    """
    if p_hip.shape[0] != 3 or v_hip.shape[0] != 3 or v_des.shape[0] != 3:
        raise ValueError("foot_placement: p_hip, v_hip and v_des must be 3-vectors")
    if not (z0 > 0.0 and t_stance > 0.0):
        raise ValueError("foot_placement: need z0 > 0 and t_stance > 0")
    root = math.sqrt(z0 / gravity)
    out = np.empty(3)
    for a in range(2):
        offset = 0.5 * t_stance * v_des[a] + root * (v_hip[a] - v_des[a])  # (2.17)
        out[a] = p_hip[a] + min(max(offset, -max_offset), max_offset)
    out[2] = ground_z
    return out


@njit
def footholds(x18: np.ndarray, command: np.ndarray, heading: float, t_remaining: np.ndarray,
              t_stance: np.ndarray, hips_B: np.ndarray, clip: float,
              ground_z: float) -> np.ndarray:
    """Footholds (4, 3, W) of the four legs for touchdowns ``t_remaining`` (4, s) from now.

    The body state ``x18`` gives each hip ``p^h = p + R r_i`` (``r_i = hips_B[i]``) and its
    velocity ``v^h = v + (R w_B) x (R r_i)``; the command (7: ``[v_x, v_y, yaw_rate,
    height, ...]`` in the heading frame ``heading``) its desired velocity
    ``v_d^h = v_d + w_d x (R r_i)`` with ``v_d = Rz(heading) [v_x, v_y, 0]``,
    ``w_d = [0, 0, yaw_rate]``.  The hip is predicted to the touchdown at the desired
    velocity, ``p^h + v_d^h t_remaining``, and (2.17) applied there with ``z0`` the
    commanded height.
    """
    p, v = x18[0:3], x18[3:6]
    R = np.ascontiguousarray(x18[6:15].reshape(3, 3).T)  # vec(R) is column-major
    w_W = mv(R, x18[15:18])
    c, s = math.cos(heading), math.sin(heading)
    v_d = np.zeros(3)
    v_d[0], v_d[1] = c * command[0] - s * command[1], s * command[0] + c * command[1]
    w_d = np.zeros(3)
    w_d[2] = command[2]
    out = np.empty((4, 3))
    for i in range(4):
        r = mv(R, hips_B[i])
        v_hip = v + cross3(w_W, r)
        v_hip_d = v_d + cross3(w_d, r)
        hip_at_touchdown = p + r + v_hip_d * t_remaining[i]
        out[i] = foot_placement(hip_at_touchdown, v_hip, v_hip_d, t_stance[i], command[3],
                                GRAVITY, clip, ground_z)
    return out
