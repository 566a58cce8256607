"""Analytic kinematics of one Panther leg in the body frame B (Fig. 2.7).

A leg is the ABAD joint (about body x at ``p_BA``) followed by the planar
two-link leg of :mod:`panther_drake.robots.leg` whose hip sits ``d`` (the ABAD
offset) to the side of the ABAD axis::

    p_BF = p_BA + Rx(q_abad) [x_s, s_y d, z_s],   (x_s, z_s) = leg.foot_position(q_hip, q_knee)

with ``s_y = +1`` for left legs and ``-1`` for right legs.  ``q`` of a leg is
``[q_abad, q_hip, q_knee]`` (rad); positions are of the foot-sphere centre (m).
"""

from __future__ import annotations

import numpy as np

from panther_drake.robots import leg
from panther_drake.robots.panther import LEG_NAMES, LEG_SIGNS, PantherParams


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _check_leg(leg_name: str) -> None:
    if leg_name not in LEG_SIGNS:
        raise ValueError(f"unknown leg {leg_name!r}; expected one of {LEG_NAMES}")


def _check_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (3,):
        raise ValueError(f"leg joint vector must have shape (3,), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("leg joint vector contains NaN or inf")
    return q


def foot_position(q: np.ndarray, leg_name: str, params: PantherParams) -> np.ndarray:
    """Foot position ``p_BF`` (3,) in the body frame."""
    _check_leg(leg_name)
    q = _check_q(q)
    _, sy = LEG_SIGNS[leg_name]
    x_s, z_s = leg.foot_position(q[1:], params.thigh_length, params.shank_length)
    local = np.array([x_s, sy * params.abad_offset, z_s])
    return params.abad_position(leg_name) + _rot_x(q[0]) @ local


def foot_jacobian(q: np.ndarray, leg_name: str, params: PantherParams) -> np.ndarray:
    """Jacobian ``d p_BF / d q`` (3x3) in the body frame; ``tau = J^T f`` maps a
    force the foot exerts (B axes) to the leg's joint torques."""
    _check_leg(leg_name)
    q = _check_q(q)
    _, sy = LEG_SIGNS[leg_name]
    _, z_s = leg.foot_position(q[1:], params.thigh_length, params.shank_length)
    J_s = leg.foot_jacobian(q[1:], params.thigh_length, params.shank_length)
    Rx = _rot_x(q[0])
    # d Rx / d q_abad = Rx hat(e_x).
    d_abad = Rx @ np.array([0.0, -z_s, sy * params.abad_offset])
    J_sag = np.zeros((3, 2))
    J_sag[[0, 2], :] = J_s
    return np.column_stack([d_abad, Rx @ J_sag])


def inverse_kinematics(p_BF: np.ndarray, leg_name: str, params: PantherParams) -> np.ndarray:
    """Joint angles ``[q_abad, q_hip, q_knee]`` placing the foot at ``p_BF``.

    Chooses the foot below the ABAD axis and the knee-backward branch.

    Raises:
        ValueError: for a target closer to the ABAD axis than the offset ``d``
            or beyond the leg's reach.
    """
    _check_leg(leg_name)
    p = np.asarray(p_BF, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"foot position must be a finite 3-vector, got {p!r}")
    _, sy = LEG_SIGNS[leg_name]
    d = params.abad_offset
    px, py, pz = p - params.abad_position(leg_name)
    r2_yz = py * py + pz * pz - d * d
    if r2_yz < 0.0:
        raise ValueError("foot position is inside the ABAD offset: out of reach")
    z_s = -np.sqrt(r2_yz)
    q_abad = np.arctan2(pz, py) - np.arctan2(z_s, sy * d)
    q_abad = (q_abad + np.pi) % (2.0 * np.pi) - np.pi
    q_hip, q_knee = leg.inverse_kinematics(
        np.array([px, z_s]), params.thigh_length, params.shank_length
    )
    return np.array([q_abad, q_hip, q_knee])
