"""Integral action against a model error (e.g. the plant heavier than the controllers'
model): the height and the body's roll and pitch errors, integrated, shift the MPC's
reference so that the plant, not the model, sits at the commanded pose.

Why.  The RF-MPC (3.41) predicts with the model's mass and inertia; with a heavier plant
its planned forces fall short and the body settles where the tracking cost's pull
balances the missing weight: a steady sag (3 cm for a 25 % heavier Panther) and a lean.
An integrator on the error removes any constant offset of this kind (offset-free
tracking by reference shaping), without touching the MPC's model or weights.

The law, at period ``dt``, with ``e = [z_ref - z, roll_ref - roll, pitch_ref - pitch]``
(the reference's first state ``X_d[0]`` against the estimate; roll and pitch in the
heading frame, ``Rz Ry Rx``)::

    I <- clip(I + K e dt, -I_max, I_max)      while at least two legs are in stance
    I <- 0                                     after a fall (tilt or height, below)
    X_d[k]:  z += I_z,   R <- Rz(psi_k) Ry(I_pitch) Rx(I_roll) Rz(psi_k)^T R

Anti-windup: the clip, the freeze in flight and with fewer than two stance legs (the
MPC cannot hold the pose then) and conditional integration (an error larger than
``error_window`` is a transient, e.g. a push or a landing, and is not integrated).  When
the model is right the steady errors are those of the gait alone (millimetres), so the
offsets stay near zero.

Frames: W world (z up), ``psi_k`` the heading of ``X_d[k]``.  Units SI.
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.jit import all_finite, njit
from panther_drake.math.so3 import mm, rpy_matrix

#: The integrator's state: ``[I_z (m), I_roll (rad), I_pitch (rad)]``.
INTEGRAL_SIZE = 3


@dataclass
class ModelErrorIntegralConfig:
    """Gains and limits of the integral action (module docstring).  The thesis has none:
    every number is chosen.

    Attributes:
        enabled: add the integral action between the gait scheduler and the MPC.
        gains: ``K`` for height, roll, pitch (1/s): chosen 2.0: a time constant of 0.5 s,
            a gait period (0.45 s) and well below the MPC's height and attitude loop
            (it settles a step in ~0.1 s), so the integral does not fight it; a 3 cm sag
            is removed in ~2 s.
        limits: ``I_max`` (m, rad, rad): chosen 0.06 m (twice the sag of a 25 % mass
            error) and 0.25 rad: the lean a base CoM 5 mm to the side gives a trot
            without the integral (0.2 rad, about -43 rad/m), with margin; at 0.1 rad
            (2.5 times a 25 % mass error's lean) trials with a 4.4-4.9 mm CoM offset
            kept 0.12 rad of roll at the clip (2 of 50 Monte-Carlo trials).
        error_window: errors above these (m, rad, rad) are not integrated: chosen 0.05 m
            and 0.15 rad, larger than a steady model error's, smaller than a push's.
        fall_tilt: an estimated tilt above this (rad) resets the integral: chosen 0.8, the
            metrics' fall tilt.
        fall_height_fraction: an estimated height below this fraction of the reference's
            resets it too: chosen 0.5, the metrics' fall height.
        rate: update rate (Hz): chosen 250, f_MPC of Table B.2 Exp. TrotWalk, so that the
            scheduler's reference is evaluated at the MPC's samples only (at the same time
            both read one cached value).
    """

    enabled: bool = False
    gains: list[float] = field(default_factory=lambda: [2.0, 2.0, 2.0])  # chosen
    limits: list[float] = field(default_factory=lambda: [0.06, 0.25, 0.25])  # chosen
    error_window: list[float] = field(default_factory=lambda: [0.05, 0.15, 0.15])  # chosen
    fall_tilt: float = 0.8  # chosen
    fall_height_fraction: float = 0.5  # chosen
    rate: float = 250.0  # chosen, f_MPC of Table B.2 Exp. TrotWalk

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "ModelErrorIntegralConfig":
        for name in ("gains", "limits", "error_window"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (3,) or not np.isfinite(a).all() or np.any(a < 0.0):
                raise ValueError(f"ModelErrorIntegralConfig.{name} must be 3 non-negative "
                                 f"numbers (height, roll, pitch), got {a}")
        for name in ("fall_tilt", "fall_height_fraction", "rate"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"ModelErrorIntegralConfig.{name} must be positive, got "
                                 f"{value}")
        return self

    def params(self) -> "IntegralParams":
        return IntegralParams(np.asarray(self.gains, dtype=float),
                              np.asarray(self.limits, dtype=float),
                              np.asarray(self.error_window, dtype=float),
                              float(self.fall_tilt), float(self.fall_height_fraction))


class IntegralParams(NamedTuple):
    """:class:`ModelErrorIntegralConfig`'s numbers (for numba)."""

    gains: np.ndarray
    limits: np.ndarray
    error_window: np.ndarray
    fall_tilt: float
    fall_height_fraction: float


@njit
def _heading_roll_pitch(R: np.ndarray) -> tuple[float, float, float]:
    """``(yaw, roll, pitch)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    pitch = -math.asin(min(max(R[2, 0], -1.0), 1.0))
    roll = math.atan2(R[2, 1], R[2, 2])
    return yaw, roll, pitch


@njit
def integral_update(integral: np.ndarray, reference: np.ndarray, body: np.ndarray,
                    schedule: np.ndarray, params: IntegralParams, dt: float) -> None:
    """One step of the integrator (module docstring), in place on ``integral`` (3).

    Args:
        reference: the scheduler's reference (its first 18 entries, ``X_d[0]``, are read).
        body: the estimate ``[p_W, v_W, vec(R_WB), w_B]`` (18).
        schedule: the contact schedule (4 N, row-major (N, 4)); its first row is now.
        dt: period (s).

    Raises:
        ValueError: NaN or inf in the inputs.
    """
    if not (all_finite(reference[0:18]) and all_finite(body) and all_finite(schedule)):
        raise ValueError("model-error integral: an input contains NaN or inf")
    R = body[6:15].reshape(3, 3).T  # vec(R) is column-major
    R_ref = reference[6:15].reshape(3, 3).T
    tilt = math.acos(min(max(R[2, 2], -1.0), 1.0))
    if tilt > params.fall_tilt or body[2] < params.fall_height_fraction * reference[2]:
        integral[:] = 0.0
        return
    stance = 0
    for i in range(4):
        if schedule[i] > 0.5:
            stance += 1
    if stance < 2:
        return
    yaw, roll, pitch = _heading_roll_pitch(R)
    yaw_ref, roll_ref, pitch_ref = _heading_roll_pitch(R_ref)
    # The estimate's roll and pitch in the reference's heading frame.
    c, s = math.cos(yaw - yaw_ref), math.sin(yaw - yaw_ref)
    e = np.empty(3)
    e[0] = reference[2] - body[2]
    e[1] = roll_ref - (c * roll - s * pitch)
    e[2] = pitch_ref - (s * roll + c * pitch)
    for j in range(3):
        if abs(e[j]) <= params.error_window[j]:
            integral[j] = min(max(integral[j] + params.gains[j] * e[j] * dt,
                                  -params.limits[j]), params.limits[j])


@njit
def shifted_reference(reference: np.ndarray, integral: np.ndarray, horizon: int,
                      out: np.ndarray) -> None:
    """``reference`` with the integral's offsets on ``X_d`` (module docstring) into
    ``out`` (the same layout; ``U_d`` and the feet unchanged)."""
    out[:] = reference
    D = rpy_matrix(integral[1], integral[2], 0.0)  # Ry(I_pitch) Rx(I_roll)
    for k in range(horizon + 1):
        x = out[18 * k: 18 * (k + 1)]
        x[2] += integral[0]
        R = x[6:15].reshape(3, 3).T.copy()  # vec(R) is column-major
        Rz = rpy_matrix(0.0, 0.0, math.atan2(R[1, 0], R[0, 0]))
        x[6:15] = mm(mm(mm(Rz, D), Rz.T.copy()), R).T.copy().reshape(9)
