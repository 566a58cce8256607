"""A planned sequence of jumps for R1: the common output of the MICP and hybrid planners.

A plan alternates stance phases and flights.  In stance ``j`` the foot stays
at ``foot`` and the ground reaction force (world ``[Fx, Fz]``, N) is a Bezier
polynomial over the stance duration (Section 4.2.1); the CoM follows the
reduced model (4.2), ``m q_ddot = u + m a_g``, so its velocity and position are
Bezier polynomials too ((4.3), Appendix A).  Flights are ballistic (4.5).
Executors (the R1 plant) consume this type; planners produce it.
"""

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from panther_drake.math.bezier import bezier_eval, integrate_coefficients

GRAVITY = 9.81  # m/s^2
A_G = np.array([0.0, -GRAVITY])


@dataclass
class StancePhase:
    """One stance: touchdown state, foothold, GRF Bezier coefficients, duration."""

    #: Touchdown time in the plan (s).
    t_touchdown: float
    #: Stance duration T_st (s).
    duration: float
    #: Foothold ``[x, z]`` in the world (m).
    foot: np.ndarray
    #: GRF Bezier coefficients, shape (M+1, 2), world ``[Fx, Fz]`` (N).
    grf_bezier: np.ndarray
    #: CoM position and velocity ``[x, z]`` at touchdown (m, m/s).
    com_touchdown: np.ndarray
    vel_touchdown: np.ndarray

    def __post_init__(self) -> None:
        self.foot = np.asarray(self.foot, dtype=float).reshape(2)
        self.grf_bezier = np.asarray(self.grf_bezier, dtype=float)
        self.com_touchdown = np.asarray(self.com_touchdown, dtype=float).reshape(2)
        self.vel_touchdown = np.asarray(self.vel_touchdown, dtype=float).reshape(2)
        if self.grf_bezier.ndim != 2 or self.grf_bezier.shape[1] != 2:
            raise ValueError(f"grf_bezier must be (M+1, 2), got {self.grf_bezier.shape}")
        if not self.duration > 0:
            raise ValueError(f"stance duration must be positive, got {self.duration}")

    @property
    def t_liftoff(self) -> float:
        return self.t_touchdown + self.duration

    def _coefficients(self, mass: float) -> tuple[np.ndarray, np.ndarray]:
        """Bezier coefficients of velocity and position over the stance ((4.3))."""
        acc = self.grf_bezier / mass + A_G  # (4.2); a constant adds to every coefficient
        vel = integrate_coefficients(acc, self.vel_touchdown, self.duration)
        pos = integrate_coefficients(vel, self.com_touchdown, self.duration)
        return vel, pos

    def grf(self, t_local: np.ndarray | float) -> np.ndarray:
        """GRF (N) at stance-local times in [0, duration]."""
        return bezier_eval(self.grf_bezier, np.clip(t_local, 0.0, self.duration), self.duration)

    def state(self, t_local: np.ndarray | float, mass: float) -> tuple[np.ndarray, np.ndarray]:
        """CoM position and velocity at stance-local times."""
        vel, pos = self._coefficients(mass)
        t = np.clip(t_local, 0.0, self.duration)
        return bezier_eval(pos, t, self.duration), bezier_eval(vel, t, self.duration)

    def liftoff_state(self, mass: float) -> tuple[np.ndarray, np.ndarray]:
        vel, pos = self._coefficients(mass)
        return pos[-1].copy(), vel[-1].copy()


@dataclass
class JumpPlan:
    """A sequence of stances for a robot of ``mass`` (kg); flights fill the gaps."""

    mass: float
    stances: list[StancePhase] = field(default_factory=list)
    #: Time after the last liftoff that the plan covers (the last flight, s).
    final_flight: float = 0.0
    #: Free-form planner report (solver, status, times...).
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ValueError(f"mass must be positive, got {self.mass}")
        for a, b in pairwise(self.stances):
            if b.t_touchdown < a.t_liftoff - 1e-9:
                raise ValueError("stances overlap in time")

    @property
    def duration(self) -> float:
        return self.stances[-1].t_liftoff + self.final_flight if self.stances else 0.0

    def flight_times(self) -> list[float]:
        """Durations of the flights between consecutive stances (s)."""
        return [b.t_touchdown - a.t_liftoff
                for a, b in pairwise(self.stances)]

    def phase(self, t: float) -> tuple[str, int]:
        """``("stance", j)``, ``("flight", j)`` after stance j, or ``("before", -1)``."""
        for j, s in enumerate(self.stances):
            if t < s.t_touchdown:
                return ("before", -1) if j == 0 else ("flight", j - 1)
            if t <= s.t_liftoff:
                return "stance", j
        return "flight", len(self.stances) - 1

    def com_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned CoM position and velocity at plan time ``t``."""
        kind, j = self.phase(t)
        if kind == "before":
            s = self.stances[0]
            return s.com_touchdown.copy(), s.vel_touchdown.copy()
        s = self.stances[j]
        if kind == "stance":
            p, v = s.state(t - s.t_touchdown, self.mass)
            return p, v
        p0, v0 = s.liftoff_state(self.mass)
        dt = t - s.t_liftoff
        return p0 + v0 * dt + 0.5 * A_G * dt * dt, v0 + A_G * dt

    def sample(self, dt: float = 1e-3) -> dict[str, np.ndarray]:
        """Times, CoM positions/velocities, GRFs and a stance flag at a fixed step."""
        times = np.arange(0.0, self.duration + 0.5 * dt, dt)
        com = np.zeros((times.size, 2))
        vel = np.zeros((times.size, 2))
        grf = np.zeros((times.size, 2))
        stance = np.zeros(times.size, dtype=bool)
        for i, t in enumerate(times):
            com[i], vel[i] = self.com_state(t)
            kind, j = self.phase(t)
            if kind == "stance":
                stance[i] = True
                grf[i] = self.stances[j].grf(t - self.stances[j].t_touchdown)
        return {"t": times, "com": com, "vel": vel, "grf": grf, "stance": stance}

    def continuity_error(self) -> float:
        """Largest mismatch (m or m/s) between a ballistic flight from each liftoff
        and the next touchdown state: zero for a consistent plan."""
        err = 0.0
        for a, b in pairwise(self.stances):
            p0, v0 = a.liftoff_state(self.mass)
            T = b.t_touchdown - a.t_liftoff
            err = max(err, float(np.max(np.abs(p0 + v0 * T + 0.5 * A_G * T * T
                                               - b.com_touchdown))),
                      float(np.max(np.abs(v0 + A_G * T - b.vel_touchdown))))
        return err
