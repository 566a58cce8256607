"""A maneuver's reference: the single-rigid-body trajectory a trajectory optimization gave
(the squat jump's, the twist jump's, the tumble's), with its contact schedule, as plain
data; and the compiled lookups the maneuver scheduler makes of it at the plant's rate.

:class:`ManeuverReference` holds the SRB states ``X`` (K, 18) ``[p_W, v_W, vec(R_WB), w_B]``
(3.6) and forces ``U`` (K, 12) (N, W, legs FL FR HL HR) sampled every ``dt`` from the
maneuver's start, the timed phases (their ends and legs in contact, see
:mod:`panther_drake.control.maneuver`), the nominal flight, the ground's contact frames
under the feet and the robot's start (its feet in W).  :func:`sample_reference` reads it
at any time (linear between samples for the vectors, the nearest sample for ``R``; held
before the start and after the end); :func:`horizon_reference` builds the RF-MPC's
reference vector (the GaitScheduler's layout,
:mod:`panther_drake.reference.gait_reference`) over a horizon, with the forces masked by
the predicted contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from panther_drake.jit import njit
from panther_drake.reference.gait_reference import pack_reference

__all__ = ["ManeuverReference", "horizon_reference", "sample_reference"]


@dataclass(frozen=True, eq=False)
class ManeuverReference:
    """A maneuver's SRB reference and schedule (module docstring).

    Attributes:
        name: label.
        dt: sample period of ``X``, ``U`` (s).
        X: (K, 18) reference states from the maneuver's start.
        U: (K, 12) reference forces (N, W).
        phase_end: (P,) end of each timed phase after the start (s).
        phase_contact: (P, 4) legs in contact in each timed phase.
        flight_time: nominal flight (s) after the last timed phase.
        feet_W: (4, 3) the feet's centres (m, W) at the start.
        frames: (4, 3, 3) contact frame of the ground under each foot (rows: two tangents,
            the normal).
        source: what produced it (e.g. the TO's solver and status).
    """

    name: str
    dt: float
    X: np.ndarray
    U: np.ndarray
    phase_end: np.ndarray
    phase_contact: np.ndarray
    flight_time: float
    feet_W: np.ndarray
    frames: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        X, U = np.ascontiguousarray(self.X, float), np.ascontiguousarray(self.U, float)
        if X.ndim != 2 or X.shape[1] != 18 or U.shape != (X.shape[0], 12) or X.shape[0] < 2:
            raise ValueError(f"maneuver {self.name!r}: X must be (K, 18) and U (K, 12), K >= "
                             f"2; got {X.shape}, {U.shape}")
        if not (np.isfinite(X).all() and np.isfinite(U).all()):
            raise ValueError(f"maneuver {self.name!r}: the reference has NaN or inf")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"maneuver {self.name!r}: dt must be positive")
        end = np.ascontiguousarray(self.phase_end, float).reshape(-1)
        contact = np.ascontiguousarray(self.phase_contact, float).reshape(-1, 4)
        if end.size < 1 or contact.shape[0] != end.size or np.any(np.diff(end) <= 0) or \
                end[0] <= 0:
            raise ValueError(f"maneuver {self.name!r}: phase_end must increase from > 0 and "
                             "match phase_contact (P, 4)")
        if not (math.isfinite(self.flight_time) and self.flight_time > 0):
            raise ValueError(f"maneuver {self.name!r}: flight_time must be positive")
        feet = np.ascontiguousarray(self.feet_W, float)
        frames = np.ascontiguousarray(self.frames, float)
        if feet.shape != (4, 3) or frames.shape != (4, 3, 3):
            raise ValueError(f"maneuver {self.name!r}: feet_W (4, 3), frames (4, 3, 3)")
        for name, value in (("X", X), ("U", U), ("phase_end", end), ("phase_contact", contact),
                            ("feet_W", feet), ("frames", frames)):
            object.__setattr__(self, name, value)

    @property
    def duration(self) -> float:
        """Time covered by the samples (s)."""
        return (self.X.shape[0] - 1) * self.dt

    @property
    def stance_end(self) -> float:
        """End of the last timed phase (s after the start): the lift-off."""
        return float(self.phase_end[-1])

    def times(self) -> np.ndarray:
        return self.dt * np.arange(self.X.shape[0])

    def rotations(self) -> np.ndarray:
        """``R_WB`` (K, 3, 3) of the samples."""
        return self.X[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)


@njit
def sample_reference(X: np.ndarray, U: np.ndarray, dt: float, t: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The state (18) and forces (12) at ``t`` (s from the start): linear between samples,
    ``vec(R)`` from the nearest sample; held outside ``[0, (K - 1) dt]``."""
    K = X.shape[0]
    s = min(max(t / dt, 0.0), K - 1.0)
    k = min(int(s), K - 2)
    a = s - k
    x = (1.0 - a) * X[k] + a * X[k + 1]
    u = (1.0 - a) * U[k] + a * U[k + 1]
    x[6:15] = X[k + 1, 6:15] if a >= 0.5 else X[k, 6:15]
    return x, u


@njit
def horizon_reference(X: np.ndarray, U: np.ndarray, dt: float, t: float, dt_pred: float,
                      contact: np.ndarray, feet_W: np.ndarray) -> np.ndarray:
    """The RF-MPC reference vector over ``contact.shape[0]`` steps from ``t`` (s from the
    maneuver's start) every ``dt_pred`` (s): ``X_d`` (N+1), ``U_d`` (N; zero on the legs
    the predicted ``contact`` (N, 4) has in the air) and the feet (N; ``feet_W`` (4, 3),
    where the feet stand now)."""
    N = contact.shape[0]
    Xd = np.empty((N + 1, 18))
    Ud = np.empty((N, 12))
    feet = np.empty((N, 12))
    for k in range(N + 1):
        x, u = sample_reference(X, U, dt, t + k * dt_pred)
        Xd[k] = x
        if k < N:
            for i in range(4):
                for j in range(3):
                    Ud[k, 3 * i + j] = u[3 * i + j] if contact[k, i] > 0.5 else 0.0
                    feet[k, 3 * i + j] = feet_W[i, j]
    return pack_reference(Xd, Ud, feet)
