"""Bounding reference from the planar 3-DoF model and impulse scaling (Section 3.3.5).

The robot is a single rigid body in the sagittal plane with DoFs ``(x, z,
theta)`` (theta = pitch about +y, nose down positive).  The contact sequence
is front stance, aerial phase I, hind stance, aerial phase II, with the
timing of the :meth:`~panther_drake.control.gait.GaitSchedule.bound` gait.
In each stance the total vertical GRF of the leg pair has the Bezier shape
``F_z(s) = alpha * sum_j c_j b_j(s)``, ``s`` the normalized stance time, and
the pitch torque is the lever arm of the foot pair times ``F_z`` (feet below
the hips, ``+-L/2``).

Impulse scaling [107]: over one period the vertical impulse must equal the
weight's, ``2 alpha T_st mean(c) = M g T``, which fixes ``alpha``; the front
and hind angular impulses cancel by symmetry.  Periodicity of ``z`` and
``theta`` then fixes the initial rates analytically: with ``a(t)`` the
acceleration over the period, ``zdot(0) = -(1/T) int_0^T int_0^t a``, and the
initial heights are set so that ``z`` averages the nominal height and
``theta`` averages zero.  Forward motion is the constant-acceleration ramp of
the trot reference (Section 3.3.2: 1.0 m/s^2 to 2.5 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panther_drake.math.bezier import bezier_eval
from panther_drake.math.so3 import exp_so3
from panther_drake.robots.quadruped import GRAVITY

__all__ = ["BoundingReference"]


@dataclass(kw_only=True)
class BoundingReference:
    """Periodic bounding reference (see the module docstring).

    The robot enters as the four numbers the planar model needs (``mass``,
    ``inertia_yy``, ``half_length``, ``height``), so this pure core knows no robot;
    every field is keyword-only.

    Attributes:
        mass: total mass M (kg).
        inertia_yy: pitch inertia I_yy of the single rigid body (kg m^2, about the CoM).
        half_length: lever arm of the foot pairs (m): the hips' distance ahead of and
            behind the CoM along body x (Table 2.1's body length / 2 for Panther).
        height: mean CoM height (m).
        t_stance: stance time of each pair (s) (Table B.1, Sim. Bound: 0.1).
        t_swing: swing time of each leg (s) (Table B.1, Sim. Bound: 0.16).
        v_target: final forward speed (m/s); accel: ramp (m/s^2).
        shape: Bezier coefficients of the force profile (chosen: smooth, zero
            at touchdown and lift-off).
        gravity: g (m/s^2).
        t_start: the bounding cycle starts here (front stance first) (s).
        samples: grid points per period of the orbit's quadrature.
    """

    mass: float
    inertia_yy: float
    half_length: float
    height: float
    t_stance: float = 0.1  # Table B.1, Sim. Bound, T_st
    t_swing: float = 0.16  # Table B.1, Sim. Bound, T_sw
    v_target: float = 2.5  # Section 3.3.2
    accel: float = 1.0  # Section 3.3.2
    shape: tuple[float, ...] = (0.0, 0.8, 1.0, 1.0, 0.8, 0.0)
    gravity: float = GRAVITY
    t_start: float = 0.0
    samples: int = 2000
    _grid: np.ndarray = field(init=False, repr=False)
    _orbit: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.t_swing >= self.t_stance:
            raise ValueError("bounding needs t_swing >= t_stance (two aerial phases)")
        T = self.period
        c = np.asarray(self.shape, float)
        # Impulse scaling: 2 alpha T_st mean(c) = M g T (mean of a Bezier
        # polynomial = mean of its coefficients).
        self.alpha = self.mass * self.gravity * T / (2.0 * self.t_stance * c.mean())
        t = np.linspace(0.0, T, self.samples + 1)
        Fz_front, Fz_hind = self._pair_forces(t)
        a_z = (Fz_front + Fz_hind) / self.mass - self.gravity
        a_th = self.half_length * (Fz_hind - Fz_front) / self.inertia_yy  # tau_y = -x F_z
        orbit = []
        for a, mean in ((a_z, self.height), (a_th, 0.0)):
            v_rel = _cumtrapz(a, t)  # int_0^t a
            v0 = -_cumtrapz(v_rel, t)[-1] / T  # periodicity: int_0^T v = 0
            v = v0 + v_rel
            x_rel = _cumtrapz(v, t)
            x0 = mean - np.trapezoid(x_rel, t) / T
            orbit.append((x0 + x_rel, v))
        self._grid = t
        self._orbit = np.array([orbit[0][0], orbit[0][1], orbit[1][0], orbit[1][1]])

    @property
    def period(self) -> float:
        return self.t_stance + self.t_swing

    def _pair_forces(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Total vertical force (N) of the front and hind pair at cycle times ``t``."""
        T, Ts = self.period, self.t_stance
        c = np.asarray(self.shape, float)
        out = []
        for t0 in (0.0, 0.5 * T):
            s = (np.mod(t - t0, T)) / Ts
            inside = s < 1.0
            f = np.zeros_like(t)
            if np.any(inside):
                f[inside] = self.alpha * bezier_eval(c, s[inside], 1.0)
            out.append(f)
        return out[0], out[1]

    def stance_force(self, s: np.ndarray) -> np.ndarray:
        """Total vertical force (N) of a leg pair at stance phases ``s`` (0 at touchdown,
        1 at lift-off): ``alpha * sum_j c_j b_j(s)``; zero outside ``[0, 1]``."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.zeros_like(s)
        inside = (s >= 0.0) & (s <= 1.0)
        if np.any(inside):
            out[inside] = self.alpha * bezier_eval(np.asarray(self.shape, float), s[inside],
                                                   1.0)
        return out

    def orbit(self, tc: np.ndarray) -> np.ndarray:
        """The periodic orbit ``(z, z_dot, theta, theta_dot)`` (m, m/s, rad, rad/s), shape
        ``(len(tc), 4)``, at cycle times ``tc`` (s; 0 = front touchdown, taken mod the
        period)."""
        tc = np.mod(np.atleast_1d(np.asarray(tc, dtype=float)), self.period)
        return np.stack([np.interp(tc, self._grid, row) for row in self._orbit], axis=1)

    def _cycle(self, t: float) -> np.ndarray:
        tc = np.mod(t - self.t_start, self.period)
        return np.array([np.interp(tc, self._grid, row) for row in self._orbit])

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        z, zd, th, thd = self._cycle(t)
        T = self.v_target / self.accel
        s = min(max(t, 0.0), T)
        x = 0.5 * self.accel * s * s + self.v_target * max(t - T, 0.0)
        vx = self.accel * s
        R = exp_so3(np.array([0.0, th, 0.0]))
        return np.array([x, 0.0, z]), np.array([vx, 0.0, zd]), R, np.array([0.0, thd, 0.0])

    def forces(self, t: float, contact: np.ndarray) -> np.ndarray:
        """Desired forces (12,): each pair's vertical force split between its two legs
        (legs not in contact get none)."""
        tc = np.array([np.mod(t - self.t_start, self.period)])
        ff, fh = (float(v[0]) for v in self._pair_forces(tc))
        u = np.zeros((4, 3))
        c = np.asarray(contact, bool)
        for legs, f in (((0, 1), ff), ((2, 3), fh)):
            n = sum(c[i] for i in legs)
            for i in legs:
                if c[i] and n:
                    u[i, 2] = f / n
        return u.reshape(12)


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out
