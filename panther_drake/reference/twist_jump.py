"""Twisting jump off a slope: the offline trajectory optimization of Section 3.3.5.

Setup (Section 3.3.3).  The robot stands on a slope of ``slope_deg`` (45 deg),
front facing up the slope, body parallel to it; 0.1 s with all four feet in
contact, 0.1 s with the hind feet only, then 0.3 s of flight; it should land
facing away from the slope, upright: a backflip with a half twist
(``R_land = R_z(pi)``; from ``R_y(-45 deg)`` this is a rotation by pi about an
axis in the x-z plane, passing the Euler-angle singularity).

TO (single shooting, 24 variables).  The variables are the GRFs of the four
feet (3 components each, slope frame: along-slope, lateral, normal), constant
over each of the two stance phases (the front feet's phase-2 forces are fixed
to zero by their bounds).  Each evaluation integrates (3.8) with RKMK4.  Cost:
control effort plus the landing-pose deviation ``|log(R_land^T R(T))|^2``.
Constraints: fixed initial state; bounded final state (CoM at least 0.2 m
behind its start and between 0.15 m and 0.6 m high, landing angular velocity
bounded); fixed contact sequence and timing; kinematic reachability (each
foot within the leg length 0.28 m of its hip at lift-off, Table 2.1: thigh +
shank); collision avoidance (the CoM at least 0.12 m from the
slope plane in flight); friction pyramid and normal-force bounds; and a via
pose: at the end of the hind stance the body x axis is within 0.2 rad of
vertical (the thesis' reference passes the Euler singularity, kappa^-1 < 0.1,
while the hind feet are in contact; without this constraint IPOPT finds a
shorter, mostly-yaw twist that stays far from it).  Solved by
IPOPT through Drake's ``MathematicalProgram``, gradients by forward
differences of the simulation (exact AutoDiff through the integrator would
cost more than the 25 simulations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from panther_drake.dynamics.srb import SrbParams, srb_step, state_from
from panther_drake.math.so3 import exp_so3, log_so3
from panther_drake.robots.panther import PantherParams
from panther_drake.sim.srb_runner import hips_body

__all__ = ["ContactSequence", "TrajectoryReference", "TwistJumpSetup", "optimize_twist_jump"]


@dataclass(frozen=True)
class ContactSequence:
    """A fixed, non-periodic contact schedule: phases ``(t_end, flags)``; after the
    last phase no foot is in contact.  Duck-types
    :class:`~panther_drake.control.gait.GaitSchedule` for the SRB runner (no
    touchdowns: every stance starts at ``-inf``)."""

    phases: tuple[tuple[float, tuple[bool, bool, bool, bool]], ...]
    t_stance: float = 0.1

    def contact(self, t: float) -> np.ndarray:
        for t_end, flags in self.phases:
            if t < t_end - 1e-12:
                return np.array(flags, bool)
        return np.zeros(4, bool)

    def contact_horizon(self, t: float, horizon: int, dt: float) -> np.ndarray:
        return np.array([self.contact(t + k * dt) for k in range(horizon)])

    def stance_start(self, t: float, leg: int) -> float:
        return -math.inf


@dataclass(frozen=True)
class TwistJumpSetup:
    """Geometry and timing of the jump (Section 3.3.3; chosen values marked)."""

    slope_deg: float = 45.0  # Section 3.3.3
    t_four: float = 0.1  # Section 3.3.3: four feet in contact
    t_hind: float = 0.1  # Section 3.3.3: hind feet in contact
    t_flight: float = 0.3  # Section 3.3.3: aerial phase
    mu: float = 0.6  # DESIGN.md default
    fz_max: float = 150.0  # chosen: per-foot normal force bound (N)
    s_com: float = 0.4  # chosen: CoM 0.4 m up the slope
    height: float = 0.2  # nominal CoM height above the slope (m)
    leg_reach: float = 0.28  # Table 2.1: thigh + shank (m)
    dt: float = 0.01  # TO integration step (s)

    @property
    def angle(self) -> float:
        return math.radians(self.slope_deg)

    @property
    def frame(self) -> np.ndarray:
        """Slope contact frame: rows t1 (up the slope), t2 (y), n (normal)."""
        a = self.angle
        return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                         [-math.sin(a), 0.0, math.cos(a)]])

    @property
    def t_final(self) -> float:
        return self.t_four + self.t_hind + self.t_flight

    def schedule(self) -> ContactSequence:
        return ContactSequence(((self.t_four, (True, True, True, True)),
                                (self.t_four + self.t_hind, (False, False, True, True))))

    def initial_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x0 (18,), feet (4, 3), R0)``: at rest, parallel to the slope."""
        F = self.frame
        R0 = exp_so3(np.array([0.0, -self.angle, 0.0]))  # nose up, body z = slope normal
        p0 = self.s_com * F[0] + self.height * F[2]
        feet = p0 + (hips_body(PantherParams()) - [0.0, 0.0, self.height]) @ R0.T
        return state_from(p0, np.zeros(3), R0, np.zeros(3)), feet, R0


R_LAND = exp_so3(np.array([0.0, 0.0, math.pi]))  # upright, facing away from the slope


def _forces_world(z: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(2, 12) world forces of the two stance phases from the slope-frame variables."""
    return (z.reshape(2, 4, 3) @ F).reshape(2, 12)


def simulate_jump(z: np.ndarray, setup: TwistJumpSetup, params: SrbParams,
                  dt: float | None = None, x0: np.ndarray | None = None,
                  feet: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Open-loop SRB rollout of the jump: times (K,), states (K, 18), forces (K, 12)."""
    dt = setup.dt if dt is None else dt
    x0_, feet_, _ = setup.initial_state()
    x = x0_ if x0 is None else x0
    feet = feet_ if feet is None else feet
    U = _forces_world(np.asarray(z, float), setup.frame)
    n = round(setup.t_final / dt)
    T = np.arange(n + 1) * dt
    X = np.empty((n + 1, 18))
    Us = np.zeros((n + 1, 12))
    X[0] = x
    sched = setup.schedule()
    for i in range(n):
        t = T[i] + 0.5 * dt
        c = sched.contact(t)
        u = (U[0] if t < setup.t_four else U[1]) * np.repeat(c, 3) if c.any() else np.zeros(12)
        Us[i] = u
        X[i + 1] = srb_step(X[i], u, feet, params, dt)
    return T, X, Us


def _outputs(z: np.ndarray, setup: TwistJumpSetup, params: SrbParams) -> np.ndarray:
    """[cost, constraints...] of the TO at ``z``."""
    _, X, _ = simulate_jump(z, setup, params)
    _, feet, _ = setup.initial_state()
    F = setup.frame
    R_T = X[-1, 6:15].reshape(3, 3, order="F")
    e_R = log_so3(R_LAND.T @ R_T)
    cost = 1e-5 * float(z @ z) + 100.0 * float(e_R @ e_R)
    p0 = X[0, 0:3]
    i1 = round(setup.t_four / setup.dt)
    i2 = round((setup.t_four + setup.t_hind) / setup.dt)
    hips = hips_body(PantherParams())

    def reach(i: int, j: int) -> float:  # hip-to-foot distance at sample i
        R = X[i, 6:15].reshape(3, 3, order="F")
        return float(np.linalg.norm(X[i, 0:3] + R @ hips[j] - feet[j]))

    reach_front = [reach(i1, j) for j in (0, 1)]
    reach_hind = [reach(i2, j) for j in (2, 3)]
    flight = X[i2::5, 0:3]
    clearance = (flight - 0.0) @ F[2]  # distance to the slope plane through the origin
    # Via pose: at the end of the hind stance the body x axis points straight up
    # (pitch -pi/2, the Euler singularity the thesis' reference passes then).
    x_axis_up = float(X[i2, 8])  # R[2, 0]: world z of the body x axis
    g = [X[-1, 0] - p0[0], X[-1, 2], float(np.linalg.norm(X[-1, 15:18])),
         *reach_front, *reach_hind, float(clearance.min()), x_axis_up]
    return np.array([cost, *g])


@dataclass
class TwistJumpPlan:
    """The TO result: variables, solver report and the 1 ms reference."""

    z: np.ndarray
    success: bool
    solver: str
    cost: float
    landing_orientation_error_rad: float
    reference: TrajectoryReference = field(repr=False)


def optimize_twist_jump(setup: TwistJumpSetup | None = None,
                        params: SrbParams | None = None) -> TwistJumpPlan:
    """Solve the 24-variable TO with IPOPT (Drake); returns the plan."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    from pydrake.solvers import IpoptSolver, MathematicalProgram

    setup = setup or TwistJumpSetup()
    params = params or SrbParams.panther()
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def value_and_jac(zv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = zv.tobytes()
        if key not in cache:
            y = _outputs(zv, setup, params)
            J = np.empty((y.size, zv.size))
            for j in range(zv.size):
                h = 1e-4 * max(1.0, abs(zv[j]))
                zp = zv.copy()
                zp[j] += h
                J[:, j] = (_outputs(zp, setup, params) - y) / h
            cache.clear()
            cache[key] = (y, J)
        return cache[key]

    def wrap(rows: slice):
        def f(z):
            if z.dtype == object:
                zv = ExtractValue(z).reshape(-1)
                y, J = value_and_jac(zv)
                return InitializeAutoDiff(y[rows], J[rows] @ ExtractGradient(z)).reshape(-1)
            y = _outputs(np.asarray(z, float), setup, params)
            return y[rows]
        return f

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(24, "f")
    fz_max, mu = setup.fz_max, setup.mu
    lb = np.tile([-mu * fz_max, -mu * fz_max, 0.0], 8)
    ub = np.tile([mu * fz_max, mu * fz_max, fz_max], 8)
    lb[12:18] = ub[12:18] = 0.0  # phase 2: front feet in swing
    prog.AddBoundingBoxConstraint(lb, ub, z)
    for leg in range(8):  # friction pyramid (3.40) in the slope frame
        fx, fy, fn = z[3 * leg], z[3 * leg + 1], z[3 * leg + 2]
        for e in (fx - mu * fn, -fx - mu * fn, fy - mu * fn, -fy - mu * fn):
            prog.AddLinearConstraint(e <= 0)
    prog.AddCost(lambda v: wrap(slice(0, 1))(v)[0], z)
    r = setup.leg_reach
    prog.AddConstraint(wrap(slice(1, 10)),
                       [-np.inf, 0.15, 0.0, 0.0, 0.0, 0.0, 0.0, 0.12, math.cos(0.2)],
                       [-0.2, 0.6, 15.0, r, r, r, r, np.inf, 1.0], z)
    w = params.mass * params.gravity
    z0 = np.zeros(24)
    z0[2:12:3] = w / 2
    z0[20:24:3] = w
    from pydrake.solvers import SolverOptions

    opts = SolverOptions()
    opts.SetOption(IpoptSolver.id(), "max_iter", 200)
    opts.SetOption(IpoptSolver.id(), "tol", 1e-6)
    result = IpoptSolver().Solve(prog, z0, opts)
    status = result.get_solution_result()
    zs = result.GetSolution(z)
    y = _outputs(zs, setup, params)
    T, X, U = simulate_jump(zs, setup, params, dt=1e-3)
    R_T = X[-1, 6:15].reshape(3, 3, order="F")
    return TwistJumpPlan(z=zs, success=bool(result.is_success()), solver=f"ipopt ({status})",
                         cost=float(y[0]), reference=TrajectoryReference(T, X, U),
                         landing_orientation_error_rad=float(np.linalg.norm(
                             log_so3(R_LAND.T @ R_T))))


class TrajectoryReference:
    """A sampled SRB trajectory as a reference: ``state(t)`` and ``forces(t, c)``
    by zero-order lookup at the sample at or before ``t``."""

    def __init__(self, t: np.ndarray, X: np.ndarray, U: np.ndarray) -> None:
        self.t, self.X, self.U = np.asarray(t), np.asarray(X), np.asarray(U)

    def _i(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.t, t + 1e-9) - 1, 0, len(self.t) - 1))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        x = self.X[self._i(t)]
        return x[0:3].copy(), x[3:6].copy(), x[6:15].reshape(3, 3, order="F").copy(), \
            x[15:18].copy()

    def forces(self, t: float, contact: np.ndarray) -> np.ndarray:
        return self.U[self._i(t)] * np.repeat(np.asarray(contact, bool), 3)
