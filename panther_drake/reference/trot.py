"""Trotting reference (3.46) and a constant-pose reference.

A reference gives the desired SRB state at time ``t`` -- ``p_d`` (m, W),
``v_d`` (m/s, W), ``R_d`` (``R_WB``) and ``w_d`` (rad/s, body frame) -- and the
desired forces for a contact pattern.  The robot enters as numbers (its mass and the
CoM height to start from), so this pure core knows no robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from panther_drake.robots.quadruped import GRAVITY

__all__ = ["PoseReference", "Reference", "TrotReference", "weight_split"]


class Reference(Protocol):
    """What the SRB runner needs from a reference."""

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(p_d, v_d, R_d, w_d)`` at time ``t`` (s)."""
        ...

    def forces(self, t: float, contact: np.ndarray) -> np.ndarray:
        """Desired forces (12,) (N, W) at time ``t`` for contact flags (4,)."""
        ...


def weight_split(contact: np.ndarray, mass: float, gravity: float = GRAVITY) -> np.ndarray:
    """(3.46): ``u^{x,y} = 0``, ``u^z_i = b_i / sum(b) M g``; zeros in pure flight."""
    b = np.asarray(contact, dtype=float).reshape(4)
    n = b.sum()
    u = np.zeros((4, 3))
    if n > 0:
        u[:, 2] = b / n * mass * gravity
    return u.reshape(12)


@dataclass(frozen=True)
class TrotReference:
    """Constant acceleration from rest to a target velocity (Section 3.3.5, trotting).

    Attributes:
        mass: the robot's mass M (kg), for the force reference (3.46).
        p0: initial CoM position (3,) (m, W).
        v_target: final CoM velocity (3,) (m/s), world.
        accel: magnitude of the constant acceleration (m/s^2).
        t_start: the robot rests until this time (s).
        gravity: g (m/s^2), for (3.46).
    """

    mass: float
    p0: tuple[float, float, float]
    v_target: tuple[float, float, float] = (0.5, 0.0, 0.0)  # Section 3.3.1
    accel: float = 0.5  # Section 3.3.1
    t_start: float = 0.0
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        if not self.accel > 0:
            raise ValueError(f"accel must be positive (m/s^2), got {self.accel}")

    @property
    def ramp_time(self) -> float:
        return float(np.linalg.norm(self.v_target)) / self.accel

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        vt = np.asarray(self.v_target, dtype=float)
        T = self.ramp_time
        s = min(max(t - self.t_start, 0.0), T) if T > 0 else 0.0
        after = max(t - self.t_start - T, 0.0)
        frac = s / T if T > 0 else 1.0
        v = vt * frac
        p = np.asarray(self.p0, dtype=float) + vt * (0.5 * s * frac) + vt * after
        return p, v, np.eye(3), np.zeros(3)

    def forces(self, t: float, contact: np.ndarray) -> np.ndarray:
        return weight_split(contact, self.mass, self.gravity)


@dataclass(frozen=True)
class PoseReference:
    """A constant pose held at rest: CoM ``p`` (3,) (m, W) and orientation ``R`` (``R_WB``);
    the forces are the weight ``mass * gravity`` (kg, m/s^2) split by (3.46)."""

    mass: float
    p: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    gravity: float = GRAVITY

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return np.asarray(self.p, float), np.zeros(3), np.asarray(self.R, float), np.zeros(3)

    def forces(self, t: float, contact: np.ndarray) -> np.ndarray:
        return weight_split(contact, self.mass, self.gravity)
