"""All four legs' foot positions and Jacobians in one vectorized pass (B frame).

The same kinematics as :mod:`panther_drake.robots.panther_kinematics` (tested equal), for
the 1 kHz loops where calling the per-leg functions twelve times a step would dominate
the run time.  ``q`` (12) leg-major FL, FR, HL, HR x ABAD, HIP, KNEE (rad); positions of
the foot-sphere centres relative to B in B (m).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from panther_drake.robots.panther import LEG_NAMES, LEG_SIGNS, PantherParams

_SIGN_Y = np.array([LEG_SIGNS[n][1] for n in LEG_NAMES])


def abad_positions(params: PantherParams) -> np.ndarray:
    """ABAD joint positions (4, 3) in B (m)."""
    return np.array([params.abad_position(n) for n in LEG_NAMES])


@functools.lru_cache(maxsize=8)
def _leg_constants(params: PantherParams) -> tuple[tuple[float, float, float, float], ...]:
    """Per leg ``(x_abad, y_abad, z_abad, sign_y d)`` (m) (``params`` is frozen)."""
    abad = abad_positions(params)
    return tuple((float(a[0]), float(a[1]), float(a[2]), float(sy * params.abad_offset))
                 for a, sy in zip(abad, _SIGN_Y, strict=True))


#: The last arguments and results of :func:`feet_and_jacobians`, one tuple ``(q bytes,
#: params, abad, (p, J))`` replaced as a whole (thread-safe).  The systems of one
#: simulation step (estimator, gait scheduler, swing and joint controllers) all evaluate
#: the kinematics of the same encoder sample; the repeated calls return the first one's
#: (read-only) arrays instead of recomputing them.  The function is pure, so this changes
#: only the speed.
_LAST: tuple | None = None


def feet_and_jacobians(q: np.ndarray, params: PantherParams,
                       abad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions ``p_BF`` (4, 3) and Jacobians ``d p_BF / d q_leg`` (4, 3, 3).

    Args:
        q: joint angles (12, rad).
        params: robot parameters (link lengths, ABAD offset, ABAD positions).
        abad: ABAD positions (4, 3) replacing ``params``' (:func:`abad_positions`, the
            default).

    Returns:
        Read-only arrays (the last call's result is reused for the same arguments).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (12,):
        raise ValueError(f"joint angles must be 12 finite numbers, got shape {q.shape}")
    global _LAST
    key = q.tobytes()
    last = _LAST
    if last is not None and key == last[0] and params is last[1] and abad is last[2]:
        return last[3]
    if not np.isfinite(q).all():
        raise ValueError("joint angles must be 12 finite numbers (NaN or inf)")
    l1, l2 = float(params.thigh_length), float(params.shank_length)
    if abad is None:
        consts = _leg_constants(params)
    else:
        a = np.asarray(abad, dtype=float)
        if a.shape != (4, 3):
            raise ValueError(f"abad must be (4, 3), got {a.shape}")
        consts = tuple((float(a[i, 0]), float(a[i, 1]), float(a[i, 2]),
                        float(_SIGN_Y[i] * params.abad_offset)) for i in range(4))
    qs = q.tolist()
    p_flat: list[float] = []
    j_flat: list[float] = []
    cos, sin = math.cos, math.sin
    for i in range(4):
        qa, q1, q2 = qs[3 * i], qs[3 * i + 1], qs[3 * i + 2]
        ax, ay, az, yd = consts[i]
        q12 = q1 + q2
        c1, s1, c12, s12 = cos(q1), sin(q1), cos(q12), sin(q12)
        ca, sa = cos(qa), sin(qa)
        x_s = -l1 * s1 - l2 * s12
        z_s = -l1 * c1 - l2 * c12
        p_flat += (ax + x_s, ay + (ca * yd - sa * z_s), az + (sa * yd + ca * z_s))
        dx1, dx2 = -l1 * c1 - l2 * c12, -l2 * c12
        dz1, dz2 = l1 * s1 + l2 * s12, l2 * s12
        j_flat += (0.0, dx1, dx2,
                   -ca * z_s - sa * yd, -sa * dz1, -sa * dz2,
                   -sa * z_s + ca * yd, ca * dz1, ca * dz2)
    p = np.array(p_flat).reshape(4, 3)
    J = np.array(j_flat).reshape(4, 3, 3)
    p.flags.writeable = False
    J.flags.writeable = False
    _LAST = (key, params, abad, (p, J))
    return p, J


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis of 3-vectors (broadcasting); numpy's ``np.cross`` is an
    order of magnitude slower on single vectors, which matters at 1 kHz."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
