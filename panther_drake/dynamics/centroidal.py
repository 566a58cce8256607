"""The robot's CoM and angular momentum with its legs moving relative to the body: what the
single rigid body of (3.8) leaves out.

The body frame B sits at the CoM of the nominal stance; when the legs fold or swing the CoM
moves (:func:`com_offset`) and the legs carry angular momentum of their own
(:func:`legs_angular_momentum`).  In the squat jump's push-off and the tumble's stance the
legs swing at up to 30 rad/s and hold several times the body's angular momentum: the GRFs'
torque builds the robot's (centroidal) momentum, and the body turns by what the legs do
not keep.  :func:`centroidal_rate` is the angular velocity a rigid body of the robot's
composite inertia would need for the robot's total angular momentum, ``w_B + I^-1
L_legs``; the controllers that regulate it steer the momentum the flight keeps.

Both are written on :class:`~panther_drake.robots.quadruped.LegGeometry` (the URDF's link
masses, CoMs and inertias) and tested against MultibodyPlant.  Frames: B body; SI units.
"""

import numpy as np

from panther_drake.jit import njit
from panther_drake.math.so3 import cross3, mm, mv
from panther_drake.robots.kinematics import leg_frames
from panther_drake.robots.quadruped import LegGeometry

__all__ = ["centroidal_rate", "com_offset", "legs_angular_momentum"]


@njit
def com_offset(legs: LegGeometry, q: np.ndarray, q_ref: np.ndarray, mass: float
               ) -> np.ndarray:
    """The CoM's displacement (3, m, B) at the joint angles ``q`` (12) from where it is at
    ``q_ref`` (the nominal stance, where B's origin is the CoM): ``sum_l m_l (c_l(q) -
    c_l(q_ref)) / M`` over the legs' links (ABAD link, thigh, shank), ``c_l`` a link's CoM
    in B, ``M`` (kg) the robot's mass."""
    out = np.zeros(3)
    p, R, _ = leg_frames(legs, q)
    p0, R0, _ = leg_frames(legs, q_ref)
    for i in range(4):
        for link in range(3):
            c = p[i, link] + mv(R[i, link], legs.link_com[i, link])
            c0 = p0[i, link] + mv(R0[i, link], legs.link_com[i, link])
            out += (legs.link_mass[i, link] / mass) * (c - c0)
    return out


@njit
def legs_angular_momentum(legs: LegGeometry, q: np.ndarray, v: np.ndarray,
                          com_B: np.ndarray) -> np.ndarray:
    """The legs' angular momentum (3, N m s, B) about the CoM ``com_B`` (B) from their
    joint motion relative to the body (joint angles and rates ``q``, ``v`` (12)): ``sum_l
    (I_l w_l + m_l (c_l - com_B) x v_l)`` over the legs' links, ``w_l = sum_j z_j
    q_dot_j`` and ``v_l = sum_j z_j x (c_l - p_j) q_dot_j`` over the joints ``j`` before
    link ``l``.  The rotors' reflected inertia is left out, as Drake's plant leaves it
    out of the robot's momentum (it adds it to the joints' diagonal only)."""
    out = np.zeros(3)
    P, Rs, Z = leg_frames(legs, q)
    for i in range(4):
        p, R, z = P[i], Rs[i], Z[i]
        w = np.zeros(3)
        for link in range(3):
            c = p[link] + mv(R[link], legs.link_com[i, link])
            w += z[link] * v[3 * i + link]
            vl = np.zeros(3)
            for j in range(link + 1):
                vl += cross3(z[j], c - p[j]) * v[3 * i + j]
            I_B = mm(mm(R[link], legs.link_inertia[i, link]), R[link].T.copy())
            out += mv(I_B, w) + legs.link_mass[i, link] * cross3(c - com_B, vl)
    return out


@njit
def centroidal_rate(legs: LegGeometry, x18: np.ndarray, q: np.ndarray, v: np.ndarray,
                    q_ref: np.ndarray, mass: float, inertia_inv: np.ndarray) -> np.ndarray:
    """``x18`` (the body state ``[p_W, v_W, vec(R_WB), w_B]``) with ``w_B`` replaced by the
    centroidal rate ``w_B + I^-1 L_legs`` (module docstring), ``L_legs`` about the CoM at
    the joint angles and rates ``q``, ``v`` (12), ``I^-1`` the inverse composite inertia
    (B); ``q_ref`` the joint angles at which B's origin is the CoM."""
    com = com_offset(legs, q, q_ref, mass)
    out = x18.copy()
    out[15:18] = x18[15:18] + mv(inertia_inv, legs_angular_momentum(legs, q, v, com))
    return out
