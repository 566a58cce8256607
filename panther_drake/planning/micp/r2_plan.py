"""A planned sequence of jumps for R2: stances with Bezier wrenches, ballistic flights.

R2's reduced model is a single rigid body (Table 4.1): ``q = [x, z, theta]`` (m, m, rad;
the CoM and the pitch about +y), input the wrench about the CoM ``u = [F_x, F_z, tau_y]``
(N, N, N m), inertia ``D = diag(m, m, I_theta)``, and (4.2) ``q_ddot = D^-1 u + a_g`` with
``a_g = [0, -g, 0]``.  In stance ``j`` the wrench is a Bezier polynomial over the stance
(Section 4.2.1), so the velocity and the configuration are Bezier polynomials too ((4.3),
Appendix A); flights are ballistic in ``x, z`` and of constant pitch rate (4.5).  The feet
of a stance are at ``x_fp +- L/2`` on the ground at ``z_fp`` (Assumption 1); which of them
push follows from the configuration (Assumption 2), :func:`stance_legs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from panther_drake.math.bezier import bezier_eval, integrate_coefficients
from panther_drake.planning.plan import GRAVITY

#: (4.2) gravity of the rigid body's configuration ``[x, z, theta]``.
A_G3 = np.array([0.0, -GRAVITY, 0.0])


@dataclass
class R2StancePhase:
    """One stance: touchdown time and state, foothold configuration, wrench coefficients."""

    #: Touchdown time in the plan (s).
    t_touchdown: float
    #: Stance duration (s).
    duration: float
    #: Foothold configuration ``[x_fp, z_fp]`` (m): the midpoint of the two feet.
    foothold: np.ndarray
    #: Wrench Bezier coefficients (M+1, 3): ``[F_x, F_z, tau_y]`` (N, N, N m).
    wrench_bezier: np.ndarray
    #: Configuration and velocity at touchdown (m, rad; m/s, rad/s).
    q_touchdown: np.ndarray
    v_touchdown: np.ndarray
    #: Cell (4.22) of each node (-1 unknown) and its region (0 ds, 1 fs, 2 bs).
    node_cells: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    node_regions: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    def __post_init__(self) -> None:
        self.foothold = np.asarray(self.foothold, dtype=float).reshape(2)
        self.wrench_bezier = np.asarray(self.wrench_bezier, dtype=float)
        self.q_touchdown = np.asarray(self.q_touchdown, dtype=float).reshape(3)
        self.v_touchdown = np.asarray(self.v_touchdown, dtype=float).reshape(3)
        self.node_cells = np.asarray(self.node_cells, dtype=int)
        self.node_regions = np.asarray(self.node_regions, dtype=int)
        if self.wrench_bezier.ndim != 2 or self.wrench_bezier.shape[1] != 3:
            raise ValueError(f"wrench_bezier must be (M+1, 3), got {self.wrench_bezier.shape}")
        if not self.duration > 0:
            raise ValueError(f"stance duration must be positive, got {self.duration}")

    @property
    def t_liftoff(self) -> float:
        return self.t_touchdown + self.duration

    def coefficients(self, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bezier coefficients of the velocity (M+2, 3) and configuration (M+3, 3), (4.3)."""
        acc = self.wrench_bezier / inertia + A_G3  # (4.2), D = diag(inertia)
        vel = integrate_coefficients(acc, self.v_touchdown, self.duration)
        pos = integrate_coefficients(vel, self.q_touchdown, self.duration)
        return vel, pos

    def wrench(self, t_local: np.ndarray | float) -> np.ndarray:
        """The wrench at stance-local times in ``[0, duration]``."""
        return bezier_eval(self.wrench_bezier, np.clip(t_local, 0.0, self.duration),
                           self.duration)

    def state(self, t_local: np.ndarray | float, inertia: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """Configuration and velocity at stance-local times."""
        vel, pos = self.coefficients(inertia)
        t = np.clip(t_local, 0.0, self.duration)
        return bezier_eval(pos, t, self.duration), bezier_eval(vel, t, self.duration)

    def acceleration(self, t_local: np.ndarray | float, inertia: np.ndarray) -> np.ndarray:
        """(4.2) ``D^-1 u + a_g`` at stance-local times."""
        return self.wrench(t_local) / inertia + A_G3

    def liftoff_state(self, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        vel, pos = self.coefficients(inertia)
        return pos[-1].copy(), vel[-1].copy()


@dataclass
class R2Plan:
    """A sequence of stances of a rigid body with ``inertia = [m, m, I_theta]`` (kg, kg,
    kg m^2); flights fill the gaps."""

    inertia: np.ndarray
    stances: list[R2StancePhase] = field(default_factory=list)
    #: Planner report (solver, status, times, configuration).
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.inertia = np.asarray(self.inertia, dtype=float).reshape(3)
        if not np.all(self.inertia > 0):
            raise ValueError(f"inertia must be positive, got {self.inertia}")
        for a, b in pairwise(self.stances):
            if b.t_touchdown < a.t_liftoff - 1e-9:
                raise ValueError("stances overlap in time")

    @property
    def mass(self) -> float:
        return float(self.inertia[0])

    @property
    def duration(self) -> float:
        return self.stances[-1].t_liftoff if self.stances else 0.0

    def flight_times(self) -> list[float]:
        return [b.t_touchdown - a.t_liftoff for a, b in pairwise(self.stances)]

    def phase(self, t: float) -> tuple[str, int]:
        """``("stance", j)``, ``("flight", j)`` after stance ``j``, or ``("after", last)``."""
        for j, s in enumerate(self.stances):
            if t < s.t_touchdown:
                return "flight", j - 1
            if t <= s.t_liftoff:
                return "stance", j
        return "after", len(self.stances) - 1

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned configuration and velocity at plan time ``t`` (held after the end)."""
        kind, j = self.phase(t)
        s = self.stances[max(j, 0)]
        if kind == "stance":
            return s.state(t - s.t_touchdown, self.inertia)
        q0, v0 = s.liftoff_state(self.inertia)
        if kind == "after":
            return q0, v0
        dt = t - s.t_liftoff
        return q0 + v0 * dt + 0.5 * A_G3 * dt * dt, v0 + A_G3 * dt

    def wrench(self, t: float) -> np.ndarray:
        """Planned wrench at ``t`` (zero in flight, the last one held after the end)."""
        kind, j = self.phase(t)
        s = self.stances[max(j, 0)]
        if kind == "flight":
            return np.zeros(3)
        return s.wrench(min(t - s.t_touchdown, s.duration))

    def sample(self, dt: float = 2e-3) -> dict[str, np.ndarray]:
        """Times, configurations, velocities, wrenches and the stance index (-1 in flight)."""
        times = np.arange(0.0, self.duration + 0.5 * dt, dt)
        q = np.zeros((times.size, 3))
        v = np.zeros((times.size, 3))
        u = np.zeros((times.size, 3))
        stance = np.full(times.size, -1)
        for i, t in enumerate(times):
            q[i], v[i] = self.state(t)
            u[i] = self.wrench(t)
            kind, j = self.phase(t)
            if kind == "stance":
                stance[i] = j
        return {"t": times, "q": q, "v": v, "u": u, "stance": stance}

    def continuity_error(self) -> float:
        """Largest mismatch between a ballistic flight (4.5) from each liftoff and the next
        touchdown state (m, rad, m/s, rad/s): zero for a consistent plan."""
        err = 0.0
        for a, b in pairwise(self.stances):
            q0, v0 = a.liftoff_state(self.inertia)
            T = b.t_touchdown - a.t_liftoff
            err = max(err, float(np.max(np.abs(q0 + v0 * T + 0.5 * A_G3 * T * T
                                               - b.q_touchdown))),
                      float(np.max(np.abs(v0 + A_G3 * T - b.v_touchdown))))
        return err

    @staticmethod
    def from_dict(d: dict) -> R2Plan:
        """The plan of :meth:`to_dict` (``info`` too when present)."""
        return R2Plan(d["inertia"], [R2StancePhase(**st) for st in d["stances"]],
                      dict(d.get("info", {})))

    def to_dict(self) -> dict:
        """JSON-able plan."""
        return {"inertia": self.inertia.tolist(), "stances": [
            {"t_touchdown": s.t_touchdown, "duration": s.duration,
             "foothold": s.foothold.tolist(), "wrench_bezier": s.wrench_bezier.tolist(),
             "q_touchdown": s.q_touchdown.tolist(), "v_touchdown": s.v_touchdown.tolist(),
             "node_cells": s.node_cells.tolist(), "node_regions": s.node_regions.tolist()}
            for s in self.stances]}
