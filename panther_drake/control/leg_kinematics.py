"""All four legs' foot positions and Jacobians in one vectorized pass (B frame).

The same kinematics as :mod:`panther_drake.robots.panther_kinematics` (tested equal), for
the 1 kHz loops where calling the per-leg functions twelve times a step would dominate
the run time.  ``q`` (12) leg-major FL, FR, HL, HR x ABAD, HIP, KNEE (rad); positions of
the foot-sphere centres relative to B in B (m).
"""

from __future__ import annotations

import numpy as np

from panther_drake.robots.panther import LEG_NAMES, LEG_SIGNS, PantherParams

_SIGN_Y = np.array([LEG_SIGNS[n][1] for n in LEG_NAMES])


def abad_positions(params: PantherParams) -> np.ndarray:
    """ABAD joint positions (4, 3) in B (m)."""
    return np.array([params.abad_position(n) for n in LEG_NAMES])


def feet_and_jacobians(q: np.ndarray, params: PantherParams,
                       abad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions ``p_BF`` (4, 3) and Jacobians ``d p_BF / d q_leg`` (4, 3, 3).

    Args:
        q: joint angles (12, rad).
        params: robot parameters (link lengths, ABAD offset, ABAD positions).
        abad: precomputed :func:`abad_positions` (optional, for speed).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (12,) or not np.isfinite(q).all():
        raise ValueError(f"joint angles must be 12 finite numbers, got shape {q.shape}")
    if abad is None:
        abad = abad_positions(params)
    l1, l2, d = params.thigh_length, params.shank_length, params.abad_offset
    qa, q1, q2 = q[0::3], q[1::3], q[2::3]
    q12 = q1 + q2
    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)
    ca, sa = np.cos(qa), np.sin(qa)
    x_s = -l1 * s1 - l2 * s12
    z_s = -l1 * c1 - l2 * c12
    yd = _SIGN_Y * d
    p = abad + np.stack([x_s, ca * yd - sa * z_s, sa * yd + ca * z_s], axis=1)
    dx1, dx2 = -l1 * c1 - l2 * c12, -l2 * c12
    dz1, dz2 = l1 * s1 + l2 * s12, l2 * s12
    J = np.empty((4, 3, 3))
    J[:, 0, 0] = 0.0
    J[:, 1, 0] = -ca * z_s - sa * yd
    J[:, 2, 0] = -sa * z_s + ca * yd
    J[:, 0, 1], J[:, 1, 1], J[:, 2, 1] = dx1, -sa * dz1, ca * dz1
    J[:, 0, 2], J[:, 1, 2], J[:, 2, 2] = dx2, -sa * dz2, ca * dz2
    return p, J


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis of 3-vectors (broadcasting); numpy's ``np.cross`` is an
    order of magnitude slower on single vectors, which matters at 1 kHz."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)
