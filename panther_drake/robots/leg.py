"""Analytic kinematics of the planar two-link leg shared by Panther, R1 and R2.

Convention (used by every robot in this package):

- The leg moves in the sagittal x-z plane of its hip frame H (x forward,
  z up).  Both joints rotate about +y of H, so a positive angle swings the
  link from pointing down (-z) toward -x (backward).
- ``q = [q_hip, q_knee]`` with zero meaning the whole leg points straight
  down.  The thigh has length ``l1`` from the hip to the knee, the shank
  ``l2`` from the knee to the foot point (the centre of the foot sphere).
- Knees bend backward (Section 2.1.1): the knee lies behind the hip-foot
  line, which is the branch ``q_knee < 0``.

Foot position in H (the thesis' Fig. 2.7 leg, planar part)::

    p_HF = [-l1 sin(q1) - l2 sin(q1 + q2),
            -l1 cos(q1) - l2 cos(q1 + q2)]        (x, z)

All functions are vectorized over leading dimensions of ``q`` or ``p``.
"""

from __future__ import annotations

import numpy as np


def _check_lengths(l1: float, l2: float) -> None:
    if not (l1 > 0.0 and l2 > 0.0):
        raise ValueError(f"link lengths must be positive, got l1={l1}, l2={l2}")


def knee_position(q: np.ndarray, l1: float) -> np.ndarray:
    """Knee position ``p_HK = [x, z]`` (m) in the hip frame for ``q = [q_hip, q_knee]``."""
    q = np.asarray(q, dtype=float)
    return np.stack([-l1 * np.sin(q[..., 0]), -l1 * np.cos(q[..., 0])], axis=-1)


def foot_position(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Foot position ``p_HF = [x, z]`` (m) in the hip frame."""
    _check_lengths(l1, l2)
    q = np.asarray(q, dtype=float)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    return np.stack(
        [-l1 * np.sin(q1) - l2 * np.sin(q12), -l1 * np.cos(q1) - l2 * np.cos(q12)], axis=-1
    )


def foot_jacobian(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Jacobian ``d p_HF / d q`` (2x2, rows x and z), so that ``v_HF = J q_dot``.

    ``J^T f`` maps a force ``f`` applied *by* the foot to the joint torques
    that produce it.
    """
    _check_lengths(l1, l2)
    q = np.asarray(q, dtype=float)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)
    row_x = np.stack([-l1 * c1 - l2 * c12, -l2 * c12], axis=-1)
    row_z = np.stack([l1 * s1 + l2 * s12, l2 * s12], axis=-1)
    return np.stack([row_x, row_z], axis=-2)


def inverse_kinematics(p: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Joint angles placing the foot at ``p = [x, z]`` (hip frame), knee-backward branch.

    Raises:
        ValueError: if a target is outside the annulus ``|l1 - l2| <= |p| <= l1 + l2``
            (a tolerance of 1e-12 m admits the boundary).
    """
    _check_lengths(l1, l2)
    p = np.asarray(p, dtype=float)
    if p.shape[-1] != 2:
        raise ValueError(f"foot position must have 2 entries (x, z), got shape {p.shape}")
    x, z = p[..., 0], p[..., 1]
    r2 = x * x + z * z
    tol = 1e-12
    if np.any(~np.isfinite(r2)):
        raise ValueError("foot position contains NaN or inf")
    r = np.sqrt(r2)
    if np.any(r > l1 + l2 + tol) or np.any(r < abs(l1 - l2) - tol):
        raise ValueError(
            f"foot position out of reach: |p| must lie in [{abs(l1 - l2)}, {l1 + l2}] m"
        )
    cos_knee = np.clip((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    q_knee = -np.arccos(cos_knee)  # knee-backward branch
    # Angle of the hip-to-foot vector, measured from -z toward -x, minus the
    # angle the knee bend adds between that vector and the thigh.
    q_hip = np.arctan2(-x, -z) - np.arctan2(l2 * np.sin(q_knee), l1 + l2 * np.cos(q_knee))
    return np.stack([q_hip, q_knee], axis=-1)
