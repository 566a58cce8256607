"""Twisting jump off a slope: the offline trajectory optimization of Section 3.3.5.

Setup (Section 3.3.3).  The robot stands on a slope of ``slope_deg`` (45 deg),
front facing up the slope, body parallel to it; 0.1 s with all four feet in
contact, 0.1 s with the hind feet only, then 0.3 s of flight; it should land
facing away from the slope, upright: a backflip with a half twist
(``R_land = R_z(pi)``; from ``R_y(-45 deg)`` this is a rotation by pi about an
axis in the x-z plane, passing the Euler-angle singularity).

TO (single shooting, 24 variables; Section 3.3.5).  The variables are the GRFs
of the four feet (3 components each, slope frame: along-slope, lateral,
normal), constant over each of the two stance phases (the front feet's
phase-2 forces are fixed to zero by their bounds).  Each evaluation integrates
(3.8) with RK4 at 10 ms (:func:`rollout_generic`).  Cost: control effort plus
the landing-pose deviation (chordal ``|R_land - R(T)|_F^2``, ~``2 |e_R|^2``).
Constraints: fixed initial state; bounded final state (CoM at least 0.2 m
behind its start and between 0.15 m and 0.6 m high, landing angular velocity
bounded); fixed contact sequence and timing; kinematic reachability (each
foot within the leg length of its hip at lift-off, Table 2.1: thigh +
shank); collision avoidance (the CoM at least 0.12 m from the slope plane at
every flight sample); friction pyramid and normal-force bounds; and a via
pose: at the end of the hind stance the body x axis is within
:data:`VIA_ANGLE` = 0.1 rad of vertical (the thesis' reference passes the
Euler singularity, kappa^-1 < 0.1, while the hind feet are in contact; without
this constraint the solver finds a shorter, mostly-yaw twist that stays far
from it).

Solver.  Drake's ``MathematicalProgram`` with SNOPT (default) or IPOPT; the
cost and constraints are one Python function evaluated on ``AutoDiffXd``, so
the gradients are exact (no finite differences) and one evaluation gives the
value and the full Jacobian.  SNOPT is the default because, from the same
:func:`_initial_guess`, it reaches ``kSolutionFound`` in a few hundred
evaluations while IPOPT stops at its iteration limit with a worse cost and a
larger violation (chosen by measurement; the numbers are in
``benchmarks/README.md``, section ``studies``).  The study metrics report the
run at hand.  The result is cached on disk (:func:`optimize_twist_jump`), keyed
by the setup, the inertial parameters, the solver, ``max_iter`` and
:data:`TO_VERSION`.

The robot enters as numbers: its hip positions, leg reach and nominal CoM height in
:class:`TwistJumpSetup`, its single rigid body in the
:class:`~panther_drake.dynamics.srb.SrbParams` passed to each function.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from panther_drake.dynamics.srb import SrbParams, srb_step, state_from
from panther_drake.math.so3 import exp_so3, log_so3

__all__ = ["ContactSequence", "TrajectoryReference", "TwistJumpPlan", "TwistJumpSetup",
           "optimize_twist_jump", "rollout_generic", "simulate_jump", "to_params"]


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


@dataclass(frozen=True, kw_only=True)
class TwistJumpSetup:
    """Geometry and timing of the jump (Section 3.3.3; chosen values marked).

    The robot's numbers (``hips_B``, ``leg_reach``, ``height``) have no default: the
    caller takes them from its robot model (the study:
    :func:`panther_drake.studies.twist_jump.jump_setup`).  Every field is a float or a
    tuple, so the setup keys the on-disk cache of :func:`optimize_twist_jump`.

    Attributes:
        hips_B: the four hips (FL, FR, HL, HR) relative to the CoM, body frame (m).
        leg_reach: largest hip-to-foot distance (m): thigh + shank (Table 2.1).
        height: nominal CoM height above the ground, here the slope (m).
        slope_deg: slope angle (deg).
        t_four, t_hind, t_flight: durations of the four-foot stance, the hind stance and
            the flight (s).
        mu: friction coefficient of the pyramid (3.40).
        fz_max: per-foot normal force bound (N).
        s_com: the CoM's start up the slope (m).
        dt: TO integration step (s).
    """

    hips_B: tuple[tuple[float, float, float], ...]
    leg_reach: float
    height: float
    slope_deg: float = 45.0  # Section 3.3.3
    t_four: float = 0.1  # Section 3.3.3: four feet in contact
    t_hind: float = 0.1  # Section 3.3.3: hind feet in contact
    t_flight: float = 0.3  # Section 3.3.3: aerial phase
    mu: float = 0.6  # chosen: the MPC's default (MpcConfig.mu; the thesis gives none)
    fz_max: float = 150.0  # chosen: per-foot normal force bound (N)
    s_com: float = 0.4  # chosen: CoM 0.4 m up the slope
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
        feet = p0 + (np.asarray(self.hips_B, float) - [0.0, 0.0, self.height]) @ R0.T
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


# --------------------------------------------------------------------------
# The TO model: the same SRB dynamics (3.8), written once for float and for
# Drake's AutoDiffXd (object arrays), so the solver gets exact gradients.
# --------------------------------------------------------------------------
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _hat(w: np.ndarray) -> np.ndarray:
    z = 0.0 * w[0]
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def rollout_generic(z: np.ndarray, setup: TwistJumpSetup, params: SrbParams,
                    dt: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray]:
    """Open-loop rollout of the jump used inside the TO: ``(p, v, R, w_B)`` per sample.

    Classical RK4 at ``dt`` (default ``setup.dt``) on ``(p, v, R, w_B)`` with
    (3.8): ``p' = v``, ``v' = sum f / M + a_g``, ``R' = R hat(w_B)``,
    ``I w_B' = R^T sum (p_i - p) x f_i - w_B x I w_B``; forces constant per
    phase (slope-frame variables ``z`` (24,), N), feet fixed.  Works on float
    arrays and on object arrays of ``AutoDiffXd`` (exact derivatives of every
    output with respect to ``z``): only +, -, * are used, no branches on values.
    ``R`` is not re-projected onto SO(3), which keeps the rollout to those three
    operations; over the short jump it stays orthonormal and agrees with
    :func:`simulate_jump` (RKMK4 at 1 ms) to the tolerances asserted in
    ``tests/test_twist_jump.py``.
    Returns arrays of shapes (K+1, 3), (K+1, 3), (K+1, 3, 3), (K+1, 3).
    """
    dt = setup.dt if dt is None else float(dt)
    z = np.asarray(z)
    x0, feet, _ = setup.initial_state()
    F = setup.frame
    U = (z.reshape(2, 4, 3) @ F)  # (2, 4, 3) world forces per phase
    sched = setup.schedule()
    I_B, I_inv = params.inertia_B, params.inertia_B_inv
    inv_m, a_g = 1.0 / params.mass, params.a_g
    zero = 0.0 * z.reshape(-1)[0]
    p = x0[0:3] + zero
    v = x0[3:6] + zero
    R = x0[6:15].reshape(3, 3, order="F") + zero
    w = x0[15:18] + zero
    n = round(setup.t_final / dt)
    P, V, Rs, W = [p], [v], [R], [w]
    for i in range(n):
        c = sched.contact((i + 0.5) * dt)
        if c.any():
            f = U[0] if (i + 0.5) * dt < setup.t_four else U[1]
            f = f * c[:, None]
            F_tot = f.sum(axis=0)
            M0 = sum(_cross(feet[j], f[j]) for j in range(4) if c[j])
        else:
            F_tot = M0 = None
        acc = a_g + (F_tot * inv_m if F_tot is not None else 0.0)

        def rhs(p_s, v_s, R_s, w_s, acc=acc, F_tot=F_tot, M0=M0):
            Iw = I_B @ w_s
            if F_tot is not None:
                tau = M0 - _cross(p_s, F_tot)  # world torque about the CoM (3.7)
                wd = I_inv @ (R_s.T @ tau - _cross(w_s, Iw))
            else:
                wd = I_inv @ (-_cross(w_s, Iw))
            return v_s, acc, R_s @ _hat(w_s), wd

        k1 = rhs(p, v, R, w)
        h2 = 0.5 * dt
        k2 = rhs(p + h2 * k1[0], v + h2 * k1[1], R + h2 * k1[2], w + h2 * k1[3])
        k3 = rhs(p + h2 * k2[0], v + h2 * k2[1], R + h2 * k2[2], w + h2 * k2[3])
        k4 = rhs(p + dt * k3[0], v + dt * k3[1], R + dt * k3[2], w + dt * k3[3])
        s = dt / 6.0
        p = p + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v = v + dt * acc
        R = R + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        w = w + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        P.append(p)
        V.append(v)
        Rs.append(R)
        W.append(w)
    return np.array(P), np.array(V), np.array(Rs), np.array(W)


#: Via pose (chosen): at the end of the hind stance the body x axis is within
#: this angle (rad) of vertical, so the reference passes the Euler singularity
#: there with kappa^-1 <= sqrt((1 - cos a) / (1 + cos a)) = tan(a / 2) = 0.05
#: (Section 3.3.3: kappa^-1 < 0.1 while the hind feet are in contact).
VIA_ANGLE = 0.1
#: Cost weights (chosen): control effort (1/N^2) and landing pose (chordal
#: ``|R_land - R(T)|_F^2 = 4 (1 - cos |e_R|)``, about ``2 |e_R|^2``).
W_EFFORT, W_LAND = 1e-5, 50.0
#: Bounded final state (chosen): CoM at least 0.2 m behind its start, between
#: 0.15 m and 0.6 m high, landing |w_B| <= 15 rad/s; flight clearance 0.12 m.
X_BACK, Z_LAND, W_LAND_MAX, CLEARANCE = 0.2, (0.15, 0.6), 15.0, 0.12


def _outputs(z: np.ndarray, setup: TwistJumpSetup, params: SrbParams) -> np.ndarray:
    """``[cost, constraints...]`` of the TO at ``z`` (float or AutoDiffXd)."""
    P, _, Rs, W = rollout_generic(z, setup, params)
    _, feet, _ = setup.initial_state()
    F = setup.frame
    z_flat = np.asarray(z).reshape(-1)
    dR = Rs[-1] - R_LAND
    cost = W_EFFORT * (z_flat @ z_flat) + W_LAND * (dR * dR).sum()
    i1 = round(setup.t_four / setup.dt)
    i2 = round((setup.t_four + setup.t_hind) / setup.dt)
    hips = np.asarray(setup.hips_B, float)

    def reach2(i: int, j: int):  # squared hip-to-foot distance at sample i
        d = P[i] + Rs[i] @ hips[j] - feet[j]
        return d @ d

    g = [P[-1][0] - P[0][0], P[-1][2], W[-1] @ W[-1],
         *(reach2(i1, j) for j in (0, 1)), *(reach2(i2, j) for j in (2, 3)),
         Rs[i2][2, 0],  # world z of the body x axis (1: pointing straight up)
         *(P[i] @ F[2] for i in range(i2 + 1, len(P)))]  # flight clearance
    return np.array([cost, *g])


def _constraint_bounds(setup: TwistJumpSetup, n_flight: int) -> tuple[np.ndarray, np.ndarray]:
    r2 = setup.leg_reach**2
    lo = [-np.inf, Z_LAND[0], 0.0, 0.0, 0.0, 0.0, 0.0, math.cos(VIA_ANGLE)]
    hi = [-X_BACK, Z_LAND[1], W_LAND_MAX**2, r2, r2, r2, r2, 1.0]
    return (np.array(lo + [CLEARANCE] * n_flight), np.array(hi + [np.inf] * n_flight))


@dataclass
class TwistJumpPlan:
    """The TO result: variables, solver report and the 1 ms reference.

    ``max_violation`` is the largest constraint violation at ``z`` (m, N, ...,
    in each constraint's units); ``solve_time`` the wall time (s) of the solve
    (of the original solve when loaded from the cache)."""

    z: np.ndarray
    success: bool
    solver: str
    cost: float
    landing_orientation_error_rad: float
    reference: TrajectoryReference = field(repr=False)
    status: str = ""
    solve_time: float = float("nan")
    iterations: int = -1
    max_violation: float = float("nan")
    from_cache: bool = False


#: Bump when the TO formulation changes (invalidates cached results).
TO_VERSION = 3


def _initial_guess(setup: TwistJumpSetup, params: SrbParams) -> np.ndarray:
    """Heuristic start (slope frame): phase 1 each foot pushes with half the
    weight along the normal; phase 2 each hind foot with the full weight."""
    w = params.mass * params.gravity
    z0 = np.zeros(24)
    z0[2:12:3] = w / 2
    z0[20:24:3] = w
    return z0


def _bounds(setup: TwistJumpSetup) -> tuple[np.ndarray, np.ndarray]:
    fz_max, mu = setup.fz_max, setup.mu
    lb = np.tile([-mu * fz_max, -mu * fz_max, 0.0], 8)
    ub = np.tile([mu * fz_max, mu * fz_max, fz_max], 8)
    lb[12:18] = ub[12:18] = 0.0  # phase 2: front feet in swing
    return lb, ub


def _solve(setup: TwistJumpSetup, params: SrbParams, solver_name: str,
           z0: np.ndarray, max_iter: int) -> tuple[np.ndarray, str, bool, float, int]:
    """One solve with exact (AutoDiffXd) gradients; returns ``(z, status, ok, time, iters)``."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

    n_flight = round(setup.t_final / setup.dt) - round((setup.t_four + setup.t_hind) / setup.dt)
    lo, hi = _constraint_bounds(setup, n_flight)
    memo: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    n_eval = [0]

    def value_and_jac(zv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = zv.tobytes()
        if key not in memo:
            n_eval[0] += 1
            y = _outputs(InitializeAutoDiff(zv).reshape(-1), setup, params)
            memo.clear()
            memo[key] = (ExtractValue(y).reshape(-1), ExtractGradient(y))
        return memo[key]

    def part(rows: slice):
        def f(zz):
            if zz.dtype == object:
                zv = ExtractValue(zz).reshape(-1)
                y, J = value_and_jac(zv)
                return InitializeAutoDiff(y[rows], J[rows] @ ExtractGradient(zz)).reshape(-1)
            return value_and_jac(np.asarray(zz, float))[0][rows]
        return f

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(24, "f")
    lb, ub = _bounds(setup)
    prog.AddBoundingBoxConstraint(lb, ub, z)
    mu = setup.mu
    for leg in range(8):  # friction pyramid (3.40) in the slope frame
        fx, fy, fn = z[3 * leg], z[3 * leg + 1], z[3 * leg + 2]
        for e in (fx - mu * fn, -fx - mu * fn, fy - mu * fn, -fy - mu * fn):
            prog.AddLinearConstraint(e <= 0)
    cost_fn = part(slice(0, 1))
    prog.AddCost(lambda v: cost_fn(v)[0], z)
    prog.AddConstraint(part(slice(1, 1 + lo.size)), lo, hi, z)
    opts = SolverOptions()
    if solver_name == "snopt":
        solver = SnoptSolver()
        opts.SetOption(solver.id(), "Major iterations limit", max_iter)
        opts.SetOption(solver.id(), "Major optimality tolerance", 1e-7)
        opts.SetOption(solver.id(), "Major feasibility tolerance", 1e-8)
    elif solver_name == "ipopt":
        solver = IpoptSolver()
        opts.SetOption(solver.id(), "max_iter", max_iter)
        opts.SetOption(solver.id(), "tol", 1e-8)
        opts.SetOption(solver.id(), "print_level", 0)
    else:
        raise ValueError(f"unknown TO solver {solver_name!r}; choose snopt or ipopt")
    if not solver.available():
        raise RuntimeError(f"{solver_name} is not available in this Drake build")
    t0 = time.perf_counter()
    result = solver.Solve(prog, np.clip(z0, lb, ub), opts)
    elapsed = time.perf_counter() - t0
    status = str(result.get_solution_result()).split(".")[-1]
    return (result.GetSolution(z), status, bool(result.is_success()), elapsed, n_eval[0])


def _violation(z: np.ndarray, setup: TwistJumpSetup, params: SrbParams) -> float:
    y = _outputs(z, setup, params)[1:]
    lo, hi = _constraint_bounds(setup, y.size - 8)
    lb, ub = _bounds(setup)
    v = [np.maximum(lo - y, 0.0).max(), np.maximum(y - hi, 0.0).max(),
         np.maximum(lb - z, 0.0).max(), np.maximum(z - ub, 0.0).max()]
    zz = z.reshape(8, 3)
    v.append(max(0.0, float((np.abs(zz[:, :2]) - setup.mu * zz[:, 2:3]).max())))
    return float(max(v))


#: Decimals (of kg and kg m^2) to which the TO rounds the inertial parameters it is given.
PARAM_DECIMALS = 12


def to_params(params: SrbParams) -> SrbParams:
    """The inertial parameters the TO integrates and its cache is keyed by: ``params``
    with mass and inertia rounded to :data:`PARAM_DECIMALS` decimals.

    Why: SNOPT's path from the mirror-symmetric :func:`_initial_guess` depends on the
    last bits of the problem data (a mass a few ulps off, as a mass summed from a URDF's
    links is, ends at the iteration limit instead of the optimum), so the plan is made a
    function of the physical parameters, not of how their floats were computed.  The
    rounding moves them by at most 5e-13 (kg, kg m^2), far below anything (3.8)
    resolves."""
    return SrbParams(mass=round(float(params.mass), PARAM_DECIMALS),
                     inertia_B=np.round(params.inertia_B, PARAM_DECIMALS),
                     gravity=params.gravity)


def _cache_path(setup: TwistJumpSetup, params: SrbParams, solver_name: str, max_iter: int,
                cache_dir: str | Path | None) -> Path:
    root = Path(cache_dir if cache_dir is not None else os.environ.get(
        "PANTHER_CACHE_DIR", Path.home() / ".cache" / "panther_drake"))
    key = json.dumps({"v": TO_VERSION, "setup": asdict(setup), "solver": solver_name,
                      "max_iter": int(max_iter),
                      "mass": params.mass,
                      "inertia": np.round(params.inertia_B, PARAM_DECIMALS).tolist(),
                      "g": params.gravity}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    return root / f"twist_jump_to_{digest}.npz"


def optimize_twist_jump(setup: TwistJumpSetup, params: SrbParams, solver: str = "snopt",
                        max_iter: int = 500, cache_dir: str | Path | None = None,
                        use_cache: bool = True) -> TwistJumpPlan:
    """Solve the 24-variable TO (Drake ``MathematicalProgram``, exact gradients).

    ``setup`` holds the geometry, ``params`` the single rigid body (3.8) the TO
    integrates, as :func:`to_params` rounds it; the plan's reference is simulated with
    the same.  ``solver`` is ``"snopt"`` (default, see the module docstring) or
    ``"ipopt"``.  The result is cached in ``cache_dir`` (default ``$PANTHER_CACHE_DIR``
    or ``~/.cache/panther_drake``) under a key of the setup, the rounded inertial
    parameters, the solver, ``max_iter`` and :data:`TO_VERSION`; ``use_cache=False``
    forces a solve (and refreshes the file).
    """
    params = to_params(params)
    path = _cache_path(setup, params, solver, max_iter, cache_dir)
    if use_cache and path.exists():
        d = np.load(path, allow_pickle=False)
        zs, status, ok = d["z"], str(d["status"]), bool(d["success"])
        elapsed, iters, cached = float(d["solve_time"]), int(d["iterations"]), True
    else:
        zs, status, ok, elapsed, iters = _solve(setup, params, solver,
                                                _initial_guess(setup, params), max_iter)
        cached = False
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(path, z=zs, status=status, success=ok, solve_time=elapsed,
                     iterations=iters)
        except OSError:  # a read-only cache is not an error; the result is still returned
            pass
    y = _outputs(zs, setup, params)
    T, X, U = simulate_jump(zs, setup, params, dt=1e-3)
    R_T = X[-1, 6:15].reshape(3, 3, order="F")
    return TwistJumpPlan(
        z=zs, success=ok, solver=f"{solver} ({status})", cost=float(y[0]),
        reference=TrajectoryReference(T, X, U),
        landing_orientation_error_rad=float(np.linalg.norm(log_so3(R_LAND.T @ R_T))),
        status=status, solve_time=elapsed, iterations=iters,
        max_violation=_violation(zs, setup, params), from_cache=cached)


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
