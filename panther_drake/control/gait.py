"""Time-based contact schedule (Section 3.3.1: "the gait pattern ... is executed
using a time-based schedule"); a pure core, wrapped later by a GaitScheduler.

Each leg (FL, FR, HL, HR) repeats a stance of ``t_stance`` followed by a swing
of ``t_swing``; leg ``i`` starts its stance at ``t_start + offset_i * period``
(mod the period).  Before ``t_start`` every leg stands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GaitSchedule"]


@dataclass(frozen=True)
class GaitSchedule:
    """Periodic gait timing; times in s, offsets as fractions of the period.

    Attributes:
        t_stance: stance duration T_st (s); ``inf`` for a permanent stance.
        t_swing: swing duration T_sw (s).
        offsets: phase offsets (fraction of the period) of FL, FR, HL, HR.
        t_start: all legs stand before this time (s).
        name: label.
    """

    t_stance: float
    t_swing: float
    offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)
    t_start: float = 0.0
    name: str = "gait"

    def __post_init__(self) -> None:
        if not self.t_stance > 0 or not self.t_swing >= 0:
            raise ValueError(f"gait: need t_stance > 0 and t_swing >= 0 (s), got "
                             f"{self.t_stance}, {self.t_swing}")
        if len(self.offsets) != 4:
            raise ValueError("gait: four phase offsets (FL, FR, HL, HR) are required")

    @classmethod
    def stand(cls) -> GaitSchedule:
        return cls(t_stance=math.inf, t_swing=0.0, offsets=(0, 0, 0, 0), name="stand")

    @classmethod
    def trot(cls, t_stance: float = 0.3, t_swing: float = 0.15, t_start: float = 0.0
             ) -> GaitSchedule:
        """Trot: diagonal pairs FL+HR and FR+HL half a period apart.  Defaults:
        Table B.1, Sim. TrotWalk (T_st 0.3 s, T_sw 0.15 s)."""
        return cls(t_stance, t_swing, (0.0, 0.5, 0.5, 0.0), t_start, "trot")

    @classmethod
    def bound(cls, t_stance: float = 0.1, t_swing: float = 0.16, t_start: float = 0.0
              ) -> GaitSchedule:
        """Bound: front pair, then hind pair half a period later.  Defaults:
        Table B.1, Sim. Bound (T_st 0.1 s, T_sw 0.16 s): two 0.03 s aerial phases."""
        return cls(t_stance, t_swing, (0.0, 0.0, 0.5, 0.5), t_start, "bound")

    @property
    def period(self) -> float:
        return self.t_stance + self.t_swing

    def _phase_time(self, t: float, leg: int) -> float:
        """Time since the start of leg's current cycle (s), in [0, period)."""
        s = t - self.t_start - self.offsets[leg] * self.period
        return s - math.floor(s / self.period) * self.period

    def leg_in_stance(self, t: float, leg: int) -> bool:
        if math.isinf(self.t_stance) or t < self.t_start:
            return True
        return self._phase_time(t, leg) < self.t_stance - 1e-12

    def contact(self, t: float) -> np.ndarray:
        """Contact flags (4,) bool at time ``t`` (True = stance)."""
        return np.array([self.leg_in_stance(t, i) for i in range(4)])

    def contact_horizon(self, t: float, horizon: int, dt: float) -> np.ndarray:
        """Contact flags (N, 4) of the MPC steps starting at ``t + k dt``."""
        return np.array([self.contact(t + k * dt) for k in range(horizon)])

    def stance_start(self, t: float, leg: int) -> float:
        """Start time of the stance containing ``t`` (``-inf`` for the initial
        stand or a permanent stance); only meaningful while in stance."""
        if math.isinf(self.t_stance):
            return -math.inf
        if t < self.t_start:
            return -math.inf
        start = t - self._phase_time(t, leg)
        if start < self.t_start:  # the first cycle of a leg with an offset
            return -math.inf
        return start
