"""Outcome metrics computed from a run's logs (what a user and a test judge a run by)."""

from __future__ import annotations

import numpy as np


def base_tilt(quaternions_wxyz: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body z axis and the world z axis, per sample.

    For a quaternion (w, x, y, z) the (2, 2) entry of its rotation matrix is
    ``1 - 2 (x^2 + y^2) / |q|^2``.
    """
    q = np.asarray(quaternions_wxyz, dtype=float)
    R22 = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2) / np.sum(q * q, axis=1)
    return np.arccos(np.clip(R22, -1.0, 1.0))


def floating_base_metrics(
    times: np.ndarray,
    positions: np.ndarray,
    nominal_height: float,
    settle_time: float,
    fall_height_fraction: float = 0.5,
    fall_tilt: float = 0.8,
) -> dict:
    """Metrics of a floating-base run from the logged generalized positions.

    Args:
        times: sample times (s), shape (T,).
        positions: plant positions of the robot, shape (T, nq), Drake's
            floating-base order ``[qw, qx, qy, qz, x, y, z, joints...]``.
        nominal_height: the base height the run should hold (m).
        settle_time: samples before it are excluded from ``max_tilt_rad`` and
            the fall test, which judge the held stance (s).
        fall_height_fraction: a base below this fraction of the nominal height
            after ``settle_time`` counts as a fall.
        fall_tilt: a tilt above this after ``settle_time`` counts as a fall (rad).
    """
    if positions.ndim != 2 or positions.shape[0] != times.size or times.size == 0:
        raise ValueError("floating_base_metrics: times and positions do not match")
    tilt = base_tilt(positions[:, :4])
    height = positions[:, 6]
    held = times >= settle_time
    if not np.any(held):
        held = np.ones_like(times, dtype=bool)
    fell = bool(np.any(height[held] < fall_height_fraction * nominal_height)
                or np.any(tilt[held] > fall_tilt) or not np.all(np.isfinite(positions)))
    return {
        "fell": fell,
        "final_base_height_m": float(height[-1]),
        "nominal_height_m": float(nominal_height),
        "final_height_error_m": float(height[-1] - nominal_height),
        "max_tilt_rad": float(np.max(tilt[held])),
        "max_tilt_whole_run_rad": float(np.max(tilt)),
        "final_base_xy_m": [float(positions[-1, 4]), float(positions[-1, 5])],
    }


def planar_metrics(times: np.ndarray, x: np.ndarray, z: np.ndarray, pitch: np.ndarray,
                   nominal_height: float, settle_time: float,
                   fall_height_fraction: float = 0.5, fall_tilt: float = 0.8) -> dict:
    """Metrics of a planar (boom) run: base x, z (m) and pitch (rad) per sample.

    The same fall rules as :func:`floating_base_metrics`; the tilt is ``|pitch|``.
    """
    if not (times.size == x.size == z.size == pitch.size) or times.size == 0:
        raise ValueError("planar_metrics: signals do not match")
    held = times >= settle_time
    if not np.any(held):
        held = np.ones_like(times, dtype=bool)
    tilt = np.abs(pitch)
    finite = np.all(np.isfinite(x)) and np.all(np.isfinite(z)) and np.all(np.isfinite(pitch))
    fell = bool(np.any(z[held] < fall_height_fraction * nominal_height)
                or np.any(tilt[held] > fall_tilt) or not finite)
    return {
        "fell": fell,
        "final_base_height_m": float(z[-1]),
        "nominal_height_m": float(nominal_height),
        "final_height_error_m": float(z[-1] - nominal_height),
        "max_tilt_rad": float(np.max(tilt[held])),
        "final_base_x_m": float(x[-1]),
    }


def timing_metrics(sim_time: float, wall_time: float) -> dict:
    return {
        "sim_time_s": float(sim_time),
        "wall_time_s": float(wall_time),
        "realtime_factor": float(sim_time / wall_time) if wall_time > 0 else float("inf"),
    }


def torque_metrics(torques: np.ndarray, limits: np.ndarray) -> dict:
    """Peak |torque| and the fraction of samples at a limit."""
    peak = np.max(np.abs(torques), axis=0) if torques.size else np.zeros_like(limits)
    at_limit = np.abs(torques) >= limits - 1e-9
    return {
        "max_joint_torque_nm": float(np.max(peak)) if peak.size else 0.0,
        "torque_saturation_fraction": float(np.mean(at_limit)) if torques.size else 0.0,
    }
