"""The squat jump's jumping phase: the point-mass vertical trajectory optimization of
Section 2.6.1, by direct collocation, with the legs' torque and speed limits.

Model (Section 2.6.1: "the robot is modeled as a point-mass moving in the vertical
direction, since the torso is assumed to remain at the nominal orientation").  The CoM
height ``z`` (m, above flat ground) under the total vertical ground reaction force ``F``
(N), shared equally by the four feet::

    m z_dd = F - m g

The feet stand straight below the hips (the nominal stance's footprint), so each leg is
a planar two-link chain whose hip-to-foot distance is ``r = z - z_hip_B - r_foot`` (the
hips at ``z_hip_B`` in B, B at the CoM, the foot spheres of radius ``r_foot`` on the
ground).  Its knee angle follows from ``r`` (law of cosines) and the knee is the only
joint that carries the vertical load (the foot is below the hip: the hip's moment arm is
zero); by virtual work its torque and speed are::

    tau_knee = (F / 4) dr/dq_k,    q_dot_knee = r_dot / (dr/dq_k),
    dr/dq_k = l1 l2 |sin q_k| / r,    l1 l2 cos q_k = (r^2 - l1^2 - l2^2) / 2

so Table 2.1's HIP/KNEE torque (9.811 N m) and speed (33.4 rad/s) limits bound the
force and the CoM speed at every height.  They are imposed squared, as polynomials,
``(F/4)^2 S^2 <= (a_tau tau)^2 r^2`` and ``z_dot^2 r^2 <= (a_w omega)^2 S^2`` with
``S^2 = (l1 l2 sin q_k)^2 = l1^2 l2^2 - ((r^2 - l1^2 - l2^2) / 2)^2``, at fractions
``a_tau = torque_fraction`` (chosen 0.85: the joint friction's compensation (2.20) takes
5 % of the limit, and the QP's feedback needs the rest) and ``a_w = speed_fraction``
(chosen 1: the plan keeps Table 2.1's speed exactly; the plant bounds only the torque).
For Panther's equal links the hip turns at half the knee's rate, within its limit
whenever the knee is.

Transcription: ``K + 1`` knots a uniform ``h`` apart (``h`` a variable: the push-off
time is free), the force linear between knots; Hermite-Simpson collocation of the double
integrator, which for a force linear in time is exact::

    z_dot_{k+1} = z_dot_k + h (a_k + a_{k+1}) / 2
    z_{k+1}     = z_k + h z_dot_k + h^2 (2 a_k + a_{k+1}) / 6,   a_k = F_k / m - g

so the reference sampled at the plant's rate (:class:`SquatJumpPlan.sample`) satisfies
the dynamics to round-off.  Boundary conditions: at rest in the crouch ``z_crouch`` with
``F_0 = m g``; lift-off at the last knot, ``F_K = 0`` and ``z_dot_K >= 0``.

Two problems on that transcription:

- ``objective="target"`` (the reference the controller tracks): reach the take-off speed
  of the wanted apex with least effort and smooth force, ``sum h (F_k / m g)^2 +
  w_smooth sum ((F_{k+1} - F_k) / m g)^2`` (chosen weights).
- ``objective="max"`` (the probe of what the limits allow): maximize ``z_dot_K``; its
  apex is the highest jump this posture can make under the limits.

Solver: Drake's ``MathematicalProgram`` with SNOPT (default) or IPOPT, each from the
constant-force initial guesses of :data:`GUESS_DURATIONS`, keeping the best solution (the
problem is not convex).  SNOPT is the default because it finds the same optimum from every
guess in well under a second, while IPOPT stops at its iteration limit from some of them
(measured; ``benchmarks/README.md``, section ``maneuvers``).  A solve that
does not reach an optimum raises :class:`JumpOptimizationError` with the solver's status
(never a silent fall-back).  Plans are cached on disk like the twist jump's (keyed by
the setup, the objective, the solver and :data:`TO_VERSION`).

Frames and units: W world, z up; SI units throughout.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from panther_drake.errors import TrajectoryOptimizationError
from panther_drake.reference.maneuver import ManeuverReference
from panther_drake.robots.quadruped import GRAVITY, QuadrupedModel

__all__ = ["TO_VERSION", "JumpOptimizationError", "SquatJumpPlan", "SquatJumpSetup",
           "apex_height", "knee_angle", "knee_moment_arm", "maneuver_from_plan",
           "optimize_squat_jump", "rotor_force", "squat_jump_setup", "takeoff_speed_for"]

#: Bump when the transcription changes (invalidates cached plans).
TO_VERSION = 1


class JumpOptimizationError(TrajectoryOptimizationError):
    """The squat jump's TO did not converge (the message has the solver's status)."""


@dataclass(frozen=True, kw_only=True)
class SquatJumpSetup:
    """The jump's numbers (SI units; the robot's from :func:`squat_jump_setup`).

    Attributes:
        mass: total mass (kg).
        thigh, shank: link lengths (m) (Table 2.1: 0.14 each for Panther).
        foot_radius: radius of the foot spheres (m).
        hip_height_B: height of the hips in B, B at the CoM (m).
        knee_torque_limit, knee_speed_limit: Table 2.1's HIP/KNEE limits (N m, rad/s).
        torque_fraction, speed_fraction: the fractions of those limits the plan may use
            (module docstring).
        crouch_height: CoM height of the crouched start (m).
        apex: the wanted apex CoM height above the ground (m) (``objective="target"``).
        knots: number of intervals ``K``.
        h_min, h_max: bounds of the knot spacing (s).
        w_smooth: weight of the force-rate term of the cost (chosen).
        reach_fraction: the legs stay below this fraction of ``thigh + shank`` (chosen
            0.98: the stretched knee is singular).
        gravity: g (m/s^2).
    """

    mass: float
    thigh: float
    shank: float
    foot_radius: float
    hip_height_B: float
    knee_torque_limit: float
    knee_speed_limit: float
    torque_fraction: float = 0.85  # chosen
    speed_fraction: float = 1.0  # chosen
    crouch_height: float = 0.06  # chosen
    apex: float = 0.7  # Section 2.6.2: the 0.7 m jump
    knots: int = 40  # chosen
    h_min: float = 1e-3
    h_max: float = 2e-2
    w_smooth: float = 0.1  # chosen
    reach_fraction: float = 0.98  # chosen
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        positive = ("mass", "thigh", "shank", "foot_radius", "knee_torque_limit",
                    "knee_speed_limit", "torque_fraction", "speed_fraction", "crouch_height",
                    "h_min", "h_max", "gravity")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SquatJumpSetup.{name} must be positive, got {value!r}")
        if not (isinstance(self.apex, int | float) and math.isfinite(self.apex)
                and self.apex > self.crouch_height):
            raise ValueError(f"SquatJumpSetup.apex must be above the crouch, got "
                             f"{self.apex!r} m")
        if int(self.knots) != self.knots or self.knots < 4:
            raise ValueError(f"SquatJumpSetup.knots must be an integer >= 4, got {self.knots}")
        if self.h_min > self.h_max:
            raise ValueError("SquatJumpSetup: h_min > h_max")
        if not (0.0 < self.torque_fraction <= 1.0 and 0.0 < self.speed_fraction <= 1.0
                and 0.0 < self.reach_fraction < 1.0):
            raise ValueError("SquatJumpSetup: torque_fraction and speed_fraction in (0, 1], "
                             "reach_fraction in (0, 1)")
        r0 = self.leg_length(self.crouch_height)
        if not self.r_min < r0 < self.r_max:
            raise ValueError(f"SquatJumpSetup.crouch_height {self.crouch_height} m puts the "
                             f"hip {r0:.4f} m above the foot, outside the legs' range "
                             f"({self.r_min:.4f}, {self.r_max:.4f}) m")

    @property
    def weight(self) -> float:
        """``m g`` (N)."""
        return self.mass * self.gravity

    @property
    def r_min(self) -> float:
        """Shortest hip-to-foot distance (m): the links folded, ``|l1 - l2|``, plus 1 mm."""
        return abs(self.thigh - self.shank) + 1e-3

    @property
    def r_max(self) -> float:
        """Longest hip-to-foot distance the plan may use (m)."""
        return self.reach_fraction * (self.thigh + self.shank)

    def leg_length(self, z: float):
        """Hip-to-foot distance ``r`` (m) at CoM height ``z`` (m): works on floats and on
        Drake's symbolic and autodiff scalars."""
        return z - self.hip_height_B - self.foot_radius


def squat_jump_setup(model: QuadrupedModel, **fields) -> SquatJumpSetup:
    """The jump's setup for ``model``: its mass, shortest thigh and shank, foot radius,
    mean hip height in B and the HIP/KNEE limits (the knee joints' ``effort_limit`` and
    ``velocity_limit``, Table 2.1 for Panther); ``fields`` set the rest."""
    return SquatJumpSetup(
        mass=float(model.mass), thigh=float(np.min(model.thigh_lengths)),
        shank=float(np.min(model.shank_lengths)), foot_radius=float(model.foot_radius),
        hip_height_B=float(np.mean(model.hip_positions_B[:, 2])),
        knee_torque_limit=float(np.min(model.effort_limit[2::3])),
        knee_speed_limit=float(np.min(model.velocity_limit[2::3])), **fields)


def knee_moment_arm(setup: SquatJumpSetup, z: np.ndarray | float) -> np.ndarray:
    """``dr/dq_k = l1 l2 |sin q_k| / r`` (m) at CoM heights ``z`` (m) (module docstring):
    the knee torque per newton of vertical foot force, and the CoM speed per rad/s of
    knee speed."""
    r = setup.leg_length(np.asarray(z, dtype=float))
    c = 0.5 * (r**2 - setup.thigh**2 - setup.shank**2)
    s2 = np.maximum((setup.thigh * setup.shank) ** 2 - c**2, 0.0)
    return np.sqrt(s2) / r


def takeoff_speed_for(rise: float, gravity: float = GRAVITY) -> float:
    """CoM speed (m/s) at lift-off that rises ``rise`` (m) in ballistic flight."""
    return math.sqrt(2.0 * gravity * rise)


def apex_height(z_takeoff: float, v_takeoff: float, gravity: float = GRAVITY) -> float:
    """Apex CoM height (m) of a ballistic flight from ``(z_takeoff, v_takeoff)``."""
    return z_takeoff + 0.5 * v_takeoff**2 / gravity


@dataclass
class SquatJumpPlan:
    """A solved jumping phase.

    Attributes:
        t, z, z_dot, force: the knots (K + 1): time from the jump's start (s), CoM height
            (m), vertical speed (m/s) and total vertical GRF (N).
        objective: ``"target"`` or ``"max"``.
        solver, status: the NLP solver and its result.
        solve_time: wall time of the solves from every initial guess (s) (of the original
            solves if cached).
        from_cache: read from the disk cache.
        setup: what was solved.
    """

    t: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    force: np.ndarray
    objective: str
    solver: str
    status: str
    solve_time: float
    from_cache: bool
    setup: SquatJumpSetup

    @property
    def duration(self) -> float:
        """Push-off time (s)."""
        return float(self.t[-1])

    @property
    def takeoff_height(self) -> float:
        return float(self.z[-1])

    @property
    def takeoff_speed(self) -> float:
        return float(self.z_dot[-1])

    @property
    def apex_height(self) -> float:
        """Apex CoM height above the ground (m) of the ballistic flight after lift-off."""
        return apex_height(self.takeoff_height, self.takeoff_speed, self.setup.gravity)

    @property
    def flight_time(self) -> float:
        """Time (s) from lift-off back to the lift-off height."""
        return 2.0 * self.takeoff_speed / self.setup.gravity

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(z, z_dot, F)`` at times ``t`` (s from the jump's start), exact for the force
        linear between knots; held at the ends (before 0: the crouch, after the last knot:
        the lift-off state and zero force)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        h = self.t[1] - self.t[0]
        k = np.clip(np.floor(t / h).astype(int), 0, self.t.size - 2)
        s = t - self.t[k]
        a0 = self.force[k] / self.setup.mass - self.setup.gravity
        a1 = self.force[k + 1] / self.setup.mass - self.setup.gravity
        j = (a1 - a0) / h
        z = self.z[k] + self.z_dot[k] * s + a0 * s**2 / 2 + j * s**3 / 6
        zd = self.z_dot[k] + a0 * s + j * s**2 / 2
        F = self.force[k] + (self.force[k + 1] - self.force[k]) * s / h
        return z, zd, F

    def knee_loads(self) -> tuple[np.ndarray, np.ndarray]:
        """Knee torque (N m) and speed (rad/s) at the knots (module docstring)."""
        arm = knee_moment_arm(self.setup, self.z)
        return 0.25 * self.force * arm, np.abs(self.z_dot) / np.maximum(arm, 1e-12)


def _check_objective(objective: str) -> None:
    if objective not in ("target", "max"):
        raise ValueError(f"unknown squat-jump objective {objective!r}; choose target or max")


def _solve(setup: SquatJumpSetup, objective: str, solver_name: str, T0: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, str, bool, float]:
    """The NLP from a constant-force initial guess over ``T0`` (s); returns ``(z, z_dot,
    F, h, status, success, wall time)``."""
    from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

    K, m, g, s = int(setup.knots), setup.mass, setup.gravity, setup
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(K + 1, "z")
    zd = prog.NewContinuousVariables(K + 1, "zd")
    F = prog.NewContinuousVariables(K + 1, "F")
    h = prog.NewContinuousVariables(1, "h")[0]
    prog.AddBoundingBoxConstraint(s.h_min, s.h_max, h)
    z_lo = s.crouch_height  # the crouch is the deepest point: no counter-movement
    z_hi = s.r_max + s.hip_height_B + s.foot_radius
    prog.AddBoundingBoxConstraint(z_lo, z_hi, z)
    prog.AddBoundingBoxConstraint(0.0, np.inf, F)  # f_z >= 0: the feet only push
    prog.AddBoundingBoxConstraint(s.crouch_height, s.crouch_height, z[0])
    prog.AddBoundingBoxConstraint(0.0, 0.0, zd[0])
    prog.AddBoundingBoxConstraint(m * g, m * g, F[0])  # at rest in the crouch
    prog.AddBoundingBoxConstraint(0.0, 0.0, F[K])  # lift-off
    prog.AddBoundingBoxConstraint(0.0, np.inf, zd[K])
    for k in range(K):  # exact collocation of m z_dd = F - m g, F linear in t
        a0, a1 = F[k] / m - g, F[k + 1] / m - g
        prog.AddConstraint(zd[k + 1] - zd[k] - h * (a0 + a1) / 2 == 0)
        prog.AddConstraint(z[k + 1] - z[k] - h * zd[k] - h * h * (2 * a0 + a1) / 6 == 0)
    l1, l2 = s.thigh, s.shank
    tau = s.torque_fraction * s.knee_torque_limit
    omega = s.speed_fraction * s.knee_speed_limit
    for k in range(K + 1):
        r = s.leg_length(z[k])
        c = 0.5 * (r * r - l1**2 - l2**2)
        S2 = (l1 * l2) ** 2 - c * c
        prog.AddConstraint(0.0625 * F[k] * F[k] * S2 - tau**2 * r * r <= 0)  # knee torque
        prog.AddConstraint(zd[k] * zd[k] * r * r - omega**2 * S2 <= 0)  # knee speed
    if objective == "target":
        prog.AddConstraint(zd[K] * zd[K] - 2.0 * g * (s.apex - z[K]) == 0)  # the apex
        w = 1.0 / s.weight
        prog.AddCost(h * sum((w * F[k]) ** 2 for k in range(K + 1)))
        prog.AddCost(s.w_smooth * sum((w * (F[k + 1] - F[k])) ** 2 for k in range(K)))
    else:  # the highest apex
        prog.AddCost(-(z[K] + zd[K] * zd[K] / (2.0 * g)))
    # Initial guess: a constant push 2 m g over T0.
    T0 = min(max(T0, K * s.h_min), K * s.h_max)
    tt = np.linspace(0.0, T0, K + 1)
    a_guess = 1.0 * g
    zg = np.minimum(s.crouch_height + 0.5 * a_guess * tt**2, z_hi - 1e-3)
    prog.SetInitialGuess(z, zg)
    prog.SetInitialGuess(zd, np.gradient(zg, tt))
    prog.SetInitialGuess(F, np.r_[m * g, np.full(K - 1, 2 * m * g), 0.0])
    prog.SetInitialGuess(h, T0 / K)
    opts = SolverOptions()
    if solver_name == "ipopt":
        solver = IpoptSolver()
        opts.SetOption(solver.id(), "tol", 1e-9)
        opts.SetOption(solver.id(), "max_iter", 500)
        opts.SetOption(solver.id(), "print_level", 0)
    elif solver_name == "snopt":
        solver = SnoptSolver()
        opts.SetOption(solver.id(), "Major optimality tolerance", 1e-8)
        opts.SetOption(solver.id(), "Major feasibility tolerance", 1e-9)
        opts.SetOption(solver.id(), "Major iterations limit", 3000)
    else:
        raise ValueError(f"unknown TO solver {solver_name!r}; choose ipopt or snopt")
    if not solver.available():
        raise RuntimeError(f"{solver_name} is not available in this Drake build")
    t0 = time.perf_counter()
    result = solver.Solve(prog, None, opts)
    elapsed = time.perf_counter() - t0
    status = str(result.get_solution_result()).split(".")[-1]
    return (result.GetSolution(z), result.GetSolution(zd), result.GetSolution(F),
            float(result.GetSolution(h)), status, bool(result.is_success()), elapsed)


#: Push-off times (s) of the initial guesses (chosen: short, medium and long pushes).
GUESS_DURATIONS = (0.08, 0.15, 0.25)


def _value(setup: SquatJumpSetup, objective: str, sol) -> float:
    """The cost of a solution (lower is better): effort, or minus the apex."""
    z, zd, F, h = sol[0], sol[1], sol[2], sol[3]
    if objective == "max":
        return -apex_height(float(z[-1]), float(zd[-1]), setup.gravity)
    w = 1.0 / setup.weight
    return float(h * np.sum((w * F) ** 2) + setup.w_smooth * np.sum((w * np.diff(F)) ** 2))


def _cache_path(setup: SquatJumpSetup, objective: str, solver: str,
                cache_dir: str | Path | None) -> Path:
    root = Path(cache_dir if cache_dir is not None else os.environ.get(
        "PANTHER_CACHE_DIR", Path.home() / ".cache" / "panther_drake"))
    key = json.dumps({"v": TO_VERSION, "setup": asdict(setup), "objective": objective,
                      "solver": solver}, sort_keys=True)
    return root / f"squat_jump_to_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"


def optimize_squat_jump(setup: SquatJumpSetup, objective: str = "target",
                        solver: str = "snopt", cache_dir: str | Path | None = None,
                        use_cache: bool = True) -> SquatJumpPlan:
    """Solve the jumping phase's TO (module docstring); cached on disk in ``cache_dir``
    (default ``$PANTHER_CACHE_DIR`` or ``~/.cache/panther_drake``).

    Raises:
        JumpOptimizationError: the solver did not reach an optimum (its status is in the
            message; nothing is cached).
        ValueError: an unknown objective or solver.
    """
    _check_objective(objective)
    path = _cache_path(setup, objective, solver, cache_dir)
    if use_cache and path.exists():
        d = np.load(path, allow_pickle=False)
        z, zd, F, h = d["z"], d["z_dot"], d["force"], float(d["h"])
        status, elapsed, cached = str(d["status"]), float(d["solve_time"]), True
    else:
        # The problem is not convex: solve from a few push-off times, keep the best.
        best = None
        elapsed = 0.0
        for T0 in GUESS_DURATIONS:
            sol = _solve(setup, objective, solver, T0)
            elapsed += sol[-1]
            if sol[5] and (best is None or _value(setup, objective, sol)
                           < _value(setup, objective, best)):
                best = sol
        if best is None:
            status, ok = sol[4], False
        else:
            z, zd, F, h, status, ok, _ = best
        if not ok:
            raise JumpOptimizationError(
                f"squat-jump TO ({objective}, {solver}) did not converge: {status} (wanted "
                f"a {setup.apex:.3f} m apex from a {setup.crouch_height:.3f} m crouch with "
                f"{setup.torque_fraction:.0%} of the knee torque {setup.knee_torque_limit:g} "
                f"N m and {setup.speed_fraction:.0%} of its speed "
                f"{setup.knee_speed_limit:g} rad/s)")
        cached = False
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(path, z=z, z_dot=zd, force=F, h=h, status=status, solve_time=elapsed)
        except OSError:  # a read-only cache is not an error
            pass
    t = h * np.arange(z.size)
    return SquatJumpPlan(t=t, z=z, z_dot=zd, force=F, objective=objective, solver=solver,
                         status=status, solve_time=elapsed, from_cache=cached, setup=setup)


def knee_angle(setup: SquatJumpSetup, z: np.ndarray) -> np.ndarray:
    """The knee's bend ``|q_k|`` (rad) at CoM heights ``z`` (m), feet below the hips."""
    r = setup.leg_length(np.asarray(z, dtype=float))
    c = (r**2 - setup.thigh**2 - setup.shank**2) / (2.0 * setup.thigh * setup.shank)
    return np.pi - np.arccos(np.clip(-c, -1.0, 1.0))


def rotor_force(setup: SquatJumpSetup, t: np.ndarray, z: np.ndarray,
                knee_rotor_inertia: float) -> np.ndarray:
    """The foot force (N, per foot) that accelerates a knee's reflected rotor inertia
    ``J_k`` (kg m^2) along the sampled heights ``z`` (m) at times ``t`` (s): ``-J_k
    b_dd / (dr/dq_k)`` with ``b = |q_k|`` the knee's bend (the leg extends as it
    decreases), so that the knee torque ``-J^T f`` of the joint controller also
    spins its rotor (the massless-leg GRF would leave the push-off 4-7 % short on Panther,
    measured: ``J_k = 0.00106`` kg m^2 at up to 330 rad/s^2)."""
    bend = knee_angle(setup, z)
    bdd = np.gradient(np.gradient(bend, t), t)
    return -knee_rotor_inertia * bdd / np.maximum(knee_moment_arm(setup, z), 1e-6)


def maneuver_from_plan(plan: SquatJumpPlan, xy: np.ndarray, yaw: float, feet_W: np.ndarray,
                       landing_height: float, knee_rotor_inertia: float = 0.0,
                       dt: float = 1e-3) -> ManeuverReference:
    """The squat jump as a :class:`~panther_drake.reference.maneuver.ManeuverReference`:
    the plan sampled every ``dt`` (s) through the push-off (all four feet in contact, the
    total force shared equally, plus each knee rotor's :func:`rotor_force`), then the
    ballistic flight until the CoM is back down at ``landing_height`` (m, the touchdown
    height of the landing posture), at ``xy`` (m, W), level with heading ``yaw`` (rad);
    ``feet_W`` (4, 3) the feet's centres at the start."""
    g = plan.setup.gravity
    v0, z0 = plan.takeoff_speed, plan.takeoff_height
    # flight: z0 + v0 t - g t^2 / 2 = landing_height
    disc = v0**2 + 2.0 * g * (z0 - landing_height)
    if disc < 0.0:
        raise ValueError(f"squat jump: the flight never reaches the landing height "
                         f"{landing_height} m")
    t_flight = (v0 + math.sqrt(disc)) / g
    n_push = math.ceil(plan.duration / dt - 1e-9)
    n_all = math.ceil((plan.duration + t_flight) / dt - 1e-9)
    t = dt * np.arange(n_all + 1)
    z, zd, F = plan.sample(np.minimum(t, plan.duration))
    fl = t > plan.duration
    s = t[fl] - plan.duration
    z[fl] = z0 + v0 * s - 0.5 * g * s**2
    zd[fl] = v0 - g * s
    F[fl] = 0.0
    c, sn = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    X = np.zeros((t.size, 18))
    X[:, 0], X[:, 1], X[:, 2] = xy[0], xy[1], z
    X[:, 5] = zd
    X[:, 6:15] = R.T.reshape(9)
    U = np.zeros((t.size, 12))
    foot = F / 4.0
    push = ~fl
    if knee_rotor_inertia > 0.0:
        foot[push] += rotor_force(plan.setup, t[push], z[push], knee_rotor_inertia)
    U[:, 2::3] = foot[:, None]
    frames = np.tile(np.eye(3), (4, 1, 1))
    return ManeuverReference(
        name="squat-jump", dt=dt, X=X, U=U, phase_end=np.array([n_push * dt]),
        phase_contact=np.ones((1, 4)), flight_time=t_flight, feet_W=np.asarray(feet_W),
        frames=frames, source=f"{plan.solver} ({plan.status})")
