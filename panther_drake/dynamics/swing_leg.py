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
from panther_drake.math.small import cross_rows, dot_rows, mm_rows, mmt_rows, mtm_rows, mv_rows
from panther_drake.robots.kinematics import leg_frames
from panther_drake.robots.quadruped import LegGeometry

GRAVITY = 9.81  # m/s^2, along -z of the stationary base


@njit
def swing_leg_dynamics(legs: LegGeometry, q: np.ndarray,
                       qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D, h)`` of the four legs at the joint angles ``q`` and rates ``q_dot`` (12 each):
    ``D`` (4, 3, 3, kg m^2) and ``h`` (4, 3, N m), leg ``i`` in ``D[i]``, ``h[i]`` (module
    docstring).  All legs at once: each array's first axis is the leg."""
    p, R, z = leg_frames(legs, q)
    qdot = np.ascontiguousarray(qdot).reshape(4, 3)
    com = np.empty((4, 3, 3))  # leg, link, xyz
    inertia = np.empty((4, 3, 3, 3))
    for link in range(3):
        R_l = R[:, link]
        com[:, link] = p[:, link] + mv_rows(R_l, legs.link_com[:, link])
        inertia[:, link] = mmt_rows(mm_rows(R_l, legs.link_inertia[:, link]), R_l)
    # Mass matrix from the links' Jacobians.
    D = np.zeros((4, 3, 3))
    for j in range(3):
        D[:, j, j] = legs.rotor_inertia[:, j]
    Jv = np.zeros((4, 3, 3))  # the columns j <= link; the others stay zero
    Jw = np.zeros((4, 3, 3))
    for link in range(3):
        for j in range(link + 1):
            Jv[:, :, j] = cross_rows(z[:, j], com[:, link] - p[:, j])
            Jw[:, :, j] = z[:, j]
        D += (legs.link_mass[:, link, None, None] * mtm_rows(Jv, Jv)
              + mm_rows(mtm_rows(Jw, inertia[:, link]), Jw))
    # Recursive Newton-Euler with q_ddot = 0: forward pass for the links' motion...
    w = np.zeros((4, 3, 3))  # angular velocity of each link
    w_dot = np.zeros((4, 3, 3))
    a_com = np.zeros((4, 3, 3))
    w_prev, w_dot_prev, a_prev = np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3))
    for j in range(3):
        if j > 0:
            r = p[:, j] - p[:, j - 1]
            a_prev = a_prev + cross_rows(w_dot_prev, r) + cross_rows(w_prev,
                                                                     cross_rows(w_prev, r))
        w[:, j] = w_prev + z[:, j] * qdot[:, j:j + 1]
        w_dot[:, j] = w_dot_prev + cross_rows(w_prev, z[:, j]) * qdot[:, j:j + 1]
        rc = com[:, j] - p[:, j]
        a_com[:, j] = a_prev + cross_rows(w_dot[:, j], rc) + cross_rows(
            w[:, j], cross_rows(w[:, j], rc))
        w_prev, w_dot_prev = w[:, j], w_dot[:, j]
    # ... and the backward pass for the forces, moments and joint torques.
    h = np.zeros((4, 3))
    f_next, n_next = np.zeros((4, 3)), np.zeros((4, 3))  # wrench of the next link on this one
    for j in range(2, -1, -1):
        m = legs.link_mass[:, j, None]
        a_minus_g = a_com[:, j].copy()  # the CoM's acceleration less gravity
        a_minus_g[:, 2] += GRAVITY
        f = m * a_minus_g + f_next
        I_j = inertia[:, j]
        n_com = mv_rows(I_j, w_dot[:, j]) + cross_rows(w[:, j], mv_rows(I_j, w[:, j]))
        n = n_com + cross_rows(com[:, j] - p[:, j], m * a_minus_g) + n_next
        if j < 2:
            n += cross_rows(p[:, j + 1] - p[:, j], f_next)
        h[:, j] = dot_rows(z[:, j], n)
        f_next, n_next = f, n
    return D, h
