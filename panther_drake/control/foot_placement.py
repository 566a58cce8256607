"""Foot placement policy (2.17): velocity feed-forward plus capture-point feedback.

    p_step = p_hip + (T_st / 2) v_d + sqrt(z0 / g) (v - v_d)          (2.17)

on the ground plane; the offset from the hip is clipped to ``max_offset``
per horizontal axis (the author's RF-MPC code clipped it to +-0.15 m,
DESIGN.md).  Frames: world, m, m/s.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["foot_placement"]


def foot_placement(
    p_hip: np.ndarray,
    v_hip: np.ndarray,
    v_des: np.ndarray,
    t_stance: float,
    z0: float,
    gravity: float = 9.81,
    max_offset: float = 0.15,
    ground_z: float = 0.0,
) -> np.ndarray:
    """Touchdown location (3,) of one foot by (2.17).

    Args:
        p_hip: hip position (3,) in W (m); its ground projection is used.
        v_hip: hip velocity (3,) in W (m/s); only x, y are used.
        v_des: desired hip velocity (3,) in W (m/s).
        t_stance: prescribed stance time T_st (s).
        z0: nominal hip height z0^h (m), > 0.
        max_offset: clip of the offset from the hip projection per axis (m).
        ground_z: height of the (flat) ground (m).
    """
    p_hip = np.asarray(p_hip, dtype=float)
    v = np.asarray(v_hip, dtype=float)
    vd = np.asarray(v_des, dtype=float)
    if p_hip.shape != (3,) or v.shape != (3,) or vd.shape != (3,):
        raise ValueError("foot_placement: p_hip, v_hip and v_des must be 3-vectors")
    if not (z0 > 0 and t_stance > 0):
        raise ValueError("foot_placement: need z0 > 0 and t_stance > 0")
    offset = 0.5 * t_stance * vd[:2] + math.sqrt(z0 / gravity) * (v[:2] - vd[:2])
    offset = np.clip(offset, -max_offset, max_offset)
    return np.array([p_hip[0] + offset[0], p_hip[1] + offset[1], ground_z])
