"""Joint-space PD with feed-forward torque and saturation (the "stand" controller)."""

from __future__ import annotations

import numpy as np


def joint_pd_torques(
    q: np.ndarray,
    v: np.ndarray,
    q_des: np.ndarray,
    v_des: np.ndarray,
    tau_ff: np.ndarray,
    kp: np.ndarray | float,
    kd: np.ndarray | float,
    effort_limit: np.ndarray,
) -> np.ndarray:
    """``tau = clip(tau_ff + kp (q_des - q) + kd (v_des - v), -limit, limit)`` (N m).

    All vectors have one entry per joint (rad, rad/s, N m); ``kp`` (N m/rad)
    and ``kd`` (N m s/rad) are scalars or per-joint vectors.
    """
    tau = tau_ff + kp * (q_des - q) + kd * (v_des - v)
    return np.clip(tau, -effort_limit, effort_limit)


def stance_feedforward(jacobians: list[np.ndarray], foot_forces: list[np.ndarray]) -> np.ndarray:
    """Joint torques ``-J_i^T f_i`` holding ground reaction forces ``f_i`` (on the feet).

    ``J_i`` maps the leg's joint velocities to the foot velocity relative to the
    body; at rest the leg torques must balance the ground's push, so
    ``tau_i = -J_i^T f_i``.  Returns the stacked torques of all legs.
    """
    return np.concatenate([-J.T @ f for J, f in zip(jacobians, foot_forces, strict=True)])
