"""Dynamics of a swing leg: "a 3-link serial manipulator attached to the torso, which is
considered as a stationary base" (Section 2.4.2).

For the leg's joint angles ``q`` and rates ``q_dot`` (3 each), with the body level and at
rest in gravity ``g = [0, 0, -9.81]`` (B = W), the equations of motion are
``tau = D(q) q_ddot + h(q, q_dot)`` (the ``D`` and ``h`` of (2.14)):

- ``D = sum_l (m_l Jv_l^T Jv_l + Jw_l^T I_l Jw_l) + diag(J_rotor)``, with ``Jv_l``,
  ``Jw_l`` the Jacobians of link ``l``'s CoM velocity and angular velocity (columns
  ``z_j x (c_l - p_j)`` and ``z_j`` for the joints ``j <= l``), ``I_l`` its inertia about
  the CoM in B, and ``J_rotor`` the reflected rotor inertias (Table 2.2; Drake adds them to
  the mass matrix's diagonal the same way);
- ``h`` = Coriolis, centrifugal and gravity torques, by the recursive Newton-Euler
  algorithm with ``q_ddot = 0``.

The geometry and inertias come from :class:`~panther_drake.robots.quadruped.LegGeometry`
(derived from the URDF); the tests check ``D`` and ``h`` against MultibodyPlant.  Units SI.
"""

from __future__ import annotations

import numpy as np

from panther_drake.jit import njit
from panther_drake.math.so3 import cross3, mm, mv
from panther_drake.robots.kinematics import leg_frames
from panther_drake.robots.quadruped import LegGeometry

GRAVITY = 9.81  # m/s^2, along -z of the stationary base


@njit
def swing_leg_dynamics(legs: LegGeometry, i: int, q: np.ndarray,
                       qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D, h)`` (3x3, kg m^2; 3, N m) of leg ``i`` at ``q``, ``q_dot`` (module docstring)."""
    p, R, z = leg_frames(legs, i, q)
    com = np.empty((3, 3))
    inertia = np.empty((3, 3, 3))
    for link in range(3):
        com[link] = p[link] + mv(R[link], legs.link_com[i, link])
        inertia[link] = mm(mm(R[link], legs.link_inertia[i, link]), R[link].T.copy())
    # Mass matrix from the links' Jacobians.
    D = np.diag(legs.rotor_inertia[i].copy())
    for link in range(3):
        Jv = np.zeros((3, 3))
        Jw = np.zeros((3, 3))
        for j in range(link + 1):
            Jv[:, j] = cross3(z[j], com[link] - p[j])
            Jw[:, j] = z[j]
        D += legs.link_mass[i, link] * mm(Jv.T.copy(), Jv) + mm(mm(Jw.T.copy(), inertia[link]), Jw)
    # Recursive Newton-Euler with q_ddot = 0: forward pass for the links' motion...
    w = np.zeros((3, 3))  # angular velocity of each link
    w_dot = np.zeros((3, 3))
    a_origin = np.zeros((3, 3))  # acceleration of each joint origin
    a_com = np.zeros((3, 3))
    w_prev, w_dot_prev, a_prev = np.zeros(3), np.zeros(3), np.zeros(3)
    for j in range(3):
        if j > 0:
            r = p[j] - p[j - 1]
            a_prev = a_prev + cross3(w_dot_prev, r) + cross3(w_prev, cross3(w_prev, r))
        w[j] = w_prev + z[j] * qdot[j]
        w_dot[j] = w_dot_prev + cross3(w_prev, z[j]) * qdot[j]
        a_origin[j] = a_prev
        rc = com[j] - p[j]
        a_com[j] = a_prev + cross3(w_dot[j], rc) + cross3(w[j], cross3(w[j], rc))
        w_prev, w_dot_prev = w[j], w_dot[j]
    # ... and the backward pass for the forces, moments and joint torques.
    h = np.zeros(3)
    f_next, n_next = np.zeros(3), np.zeros(3)  # wrench of the next link on this one
    for j in range(2, -1, -1):
        m = legs.link_mass[i, j]
        a_minus_g = a_com[j].copy()  # the CoM's acceleration less gravity
        a_minus_g[2] += GRAVITY
        f = m * a_minus_g + f_next
        n_com = mv(inertia[j], w_dot[j]) + cross3(w[j], mv(inertia[j], w[j]))
        n = n_com + cross3(com[j] - p[j], m * a_minus_g) + n_next
        if j < 2:
            n += cross3(p[j + 1] - p[j], f_next)
        h[j] = np.sum(z[j] * n)
        f_next, n_next = f, n
    return D, h
