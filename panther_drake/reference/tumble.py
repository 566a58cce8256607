"""The controlled tumble (backflip) of Section 3.5.4: its reference by direct collocation on
the 2-D single rigid body (Section 3.3.5, "Controlled Tumble").

Setup (Section 3.5.4, Figs. 3.14-3.16).  The robot stands with its front feet on a stage
``stage_height`` high (80 mm), its hind feet on the ground, body pitched nose-up to rest
on both with its legs vertical; it flips backward about the y axis, passing the upright
pose (body x along world z, the Euler singularity) while the hind feet are still in
contact, and "lands with the upside-down orientation".  Choices where the text is open:

- *Total rotation*: from the start pose to upside down, ``theta_T = -pi`` (a rotation of
  ``pi`` about -y, less the start's nose-up pitch): Section 3.5.4 says it lands upside
  down, and Fig. 3.16 (c) has ``log(R)_y`` decreasing monotonically while the Euler pitch
  is not (it turns back after the singularity, as it does on the way to ``R_y(-pi)``).
- *Timing*: all four feet for ``t_four`` = 0.12 s, the hind feet alone until the hind
  stance has lasted ``t_hind_total`` = 0.3 s, the flight ``t_flight`` = 0.3 s (Table B.2,
  Exp. Backflip: ``T_st`` 0.12 (0.3), ``T_sw`` 0.3); the hind stance's end and the flight
  are free within ``+-duration_slack`` (chosen 0.06 s) so the solver can meet the landing.
- *Landing posture*: upside down, each leg turned over by pi at the hip (the hip rotates
  360 deg, Section 2.1.3: "permitting Panther to walk even when the body is upside-down"),
  the CoM ``landing_height`` above the ground at touchdown (chosen 0.21 m, 1 cm above the
  nominal stance, for stroke).
- *Over-rotation*: the reference lands at ``theta_T = -pi - over_rotation`` (chosen 0.4
  rad).  The planar SRB keeps no momentum in the legs; on the plant the hind feet drag
  for some 40 ms after their lift-off while the legs swing to the landing posture, and
  the body flies with about 80 % of the reference's pitch rate and touches down early,
  about 0.5 rad short of upside down, on its hind feet, and rocks onto the front ones
  (measured).  The extra rotation asked of the reference gets it a little further
  (0.48 rad short on the 80 mm stage) and lets the perturbed 130 mm case come to rest on
  four feet within the run, where without it the body still rocks on two (measured).
- *Passing the singularity in contact*: at the hind feet's lift-off the body is past the
  upright pose by ``past_upright`` (chosen 0.1 rad), so ``kappa^-1`` of (3.4) drops below
  0.1 (``|sin theta| > 0.98``) and through 0 while the hind feet push (Section 3.5.4,
  Fig. 3.16 (d)).

Model: the planar SRB, ``q = (x, z, theta)`` with ``theta`` the rotation about +y
(nose-up negative), under the front pair's and the hind pair's forces ``(f_x, f_z)`` at
their feet (the pairs' feet at fixed points; their torque about the CoM is ``r_z f_x -
r_x f_z``)::

    m x_dd = f_x,F + f_x,H,   m z_dd = f_z,F + f_z,H - m g,   I_yy theta_dd = tau_y

Transcription (trapezoidal direct collocation, the method of the OptimTraj library the
thesis used): 27 knots (Section 3.3.5: "27 time steps"), 7 intervals in the four-foot
phase, 10 in the hind stance, 9 in the flight; at each knot the 6 states and the 4 pair
forces, and the two free durations: 27 (6 + 4) + 2 = 272 variables, the thesis' count.
Constraints: the collocation defects, the fixed initial state at rest (its forces hold it:
zero acceleration), the friction pyramid and a normal-force bound per stance pair
(3.39)-(3.40), no force on a pair in the air, each stance foot within the leg's reach of
its hip, the body clear of the ground in flight, the via pose past upright at lift-off,
the landing pose, height and bounded rates; :attr:`TumblePlan.constraint_count` gives
their number (the thesis: 366, for a formulation it does not list in full).  Cost
("penalizes large GRF and rewards smooth force profiles"): ``sum h |f|^2 / (m g)^2 +
w_smooth sum |f_{k+1} - f_k|^2 / (m g)^2``.

Solver: Drake's ``MathematicalProgram`` with SNOPT (default) or IPOPT.  A solve that does
not reach an optimum raises :class:`TumbleOptimizationError` with the solver's status.  The
result is cached on disk (keyed by the setup, the inertial parameters, the solver and
:data:`TO_VERSION`), like the twist jump's.

The 3-D reference (:func:`tumble_maneuver`) samples the collocation solution every 1 ms
(states quadratic and forces linear between knots, the trapezoidal interpolation), with
``R = R_y(theta)``, ``w_B = (0, theta_dot, 0)`` and each pair's force shared by its two
feet.  Frames: W world (z up), B body; SI units.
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

__all__ = ["TO_VERSION", "TumbleOptimizationError", "TumblePlan", "TumbleSetup",
           "optimize_tumble", "start_pose", "tumble_maneuver", "tumble_setup"]

#: Bump when the transcription changes (invalidates cached plans).
TO_VERSION = 1
#: Intervals of the three phases (four feet, hind feet, flight): 26 intervals, 27 knots.
INTERVALS = (7, 10, 9)


class TumbleOptimizationError(TrajectoryOptimizationError):
    """The tumble's TO did not converge (the message has the solver's status)."""


@dataclass(frozen=True, kw_only=True)
class TumbleSetup:
    """The tumble's numbers (SI units; the robot's from :func:`tumble_setup`).

    Attributes:
        mass: total mass (kg).
        inertia_yy: pitch inertia of the single rigid body (kg m^2) (Table 2.1: 0.112).
        hip_x: the hips' distance from the CoM along body x (m) (half of Table 2.1's body
            length).
        leg_reach: the longest hip-to-foot distance (m) (thigh + shank, Table 2.1).
        foot_radius: radius of the feet (m).
        stand_leg: hip-to-foot distance of the legs at the start (m): chosen, the
            nominal stance's.
        stage_height: the stage under the front feet (m): 0.08 (Section 3.5.4).
        t_four: the four-foot phase (s): 0.12 (Table B.2, Exp. Backflip ``T_st``).
        t_hind_total: the hind feet's stance (s): 0.3 (Table B.2, ``T_st`` (0.3)).
        t_flight: the flight (s): 0.3 (Table B.2, Exp. Backflip ``T_sw``).
        duration_slack: the hind stance's end and the flight may move by this (s).
        mu: friction pyramid coefficient (3.39): chosen 0.6, the MPC's.
        fz_max: normal-force bound per pair (N): chosen 160 (80 N a foot).
        past_upright: the body's rotation past upright at lift-off (rad).
        over_rotation: the reference's rotation beyond upside down at touchdown (rad).
        landing_height: CoM height at touchdown (m).
        landing_rate: bound of the pitch rate at touchdown (rad/s): chosen 8.
        clearance: the body's lowest corner above the ground in flight (m): chosen 0.02.
        body_half_height: half the body's height (m), for that clearance.
        w_smooth: weight of the force-rate term (chosen).
        gravity: g (m/s^2).
    """

    mass: float
    inertia_yy: float
    hip_x: float
    leg_reach: float
    foot_radius: float
    stand_leg: float
    body_half_height: float
    stage_height: float = 0.08  # Section 3.5.4
    t_four: float = 0.12  # Table B.2, Exp. Backflip
    t_hind_total: float = 0.3  # Table B.2, Exp. Backflip
    t_flight: float = 0.3  # Table B.2, Exp. Backflip
    duration_slack: float = 0.06  # chosen
    mu: float = 0.6  # chosen
    fz_max: float = 160.0  # chosen
    past_upright: float = 0.1  # chosen
    over_rotation: float = 0.4  # chosen
    landing_height: float = 0.21  # chosen
    landing_rate: float = 8.0  # chosen
    clearance: float = 0.02  # chosen
    w_smooth: float = 1.0  # chosen
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"TumbleSetup.{name} must be a finite number, got {value!r}")
        positive = ("mass", "inertia_yy", "hip_x", "leg_reach", "foot_radius", "stand_leg",
                    "t_four", "t_hind_total", "t_flight", "mu", "fz_max", "landing_height",
                    "landing_rate", "gravity")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"TumbleSetup.{name} must be positive, got "
                                 f"{getattr(self, name)!r}")
        if not 0.0 <= self.over_rotation < 1.0:
            raise ValueError(f"TumbleSetup.over_rotation must be in [0, 1) rad, got "
                             f"{self.over_rotation!r}")
        if not 0.0 <= self.stage_height < 2.0 * self.hip_x:
            raise ValueError(f"TumbleSetup.stage_height must be in [0, {2 * self.hip_x:.3f}) m "
                             f"(the body's length), got {self.stage_height!r}")
        if not self.t_hind_total > self.t_four + self.duration_slack:
            raise ValueError("TumbleSetup: the hind stance must outlast the four-foot phase "
                             "by more than the slack")
        if not self.stand_leg < self.leg_reach:
            raise ValueError("TumbleSetup.stand_leg must be below the leg's reach")

    @property
    def pitch0(self) -> float:
        """The start's pitch (rad, nose up < 0): the hips' height difference is the
        stage's, the legs vertical and equally long."""
        return -math.asin(self.stage_height / (2.0 * self.hip_x))

    @property
    def weight(self) -> float:
        return self.mass * self.gravity


def tumble_setup(model: QuadrupedModel, **fields) -> TumbleSetup:
    """The tumble for ``model``: its mass, its SRB pitch inertia (``srb_inertia_B``, Table
    2.1 for Panther), the hips' mean distance from the CoM along x, its shortest thigh +
    shank, foot radius, nominal stance leg and half body height; ``fields`` set the rest."""
    hips = np.asarray(model.hip_positions_B, dtype=float)
    return TumbleSetup(
        mass=float(model.mass), inertia_yy=float(model.srb_inertia_B[1, 1]),
        hip_x=float(np.mean(np.abs(hips[:, 0]))),
        leg_reach=float(np.min(model.thigh_lengths + model.shank_lengths)),
        foot_radius=float(model.foot_radius),
        stand_leg=float(model.nominal_height - model.foot_radius - np.mean(hips[:, 2])),
        body_half_height=float(model.body_size[2] / 2.0), **fields)


def start_pose(setup: TumbleSetup) -> tuple[np.ndarray, np.ndarray]:
    """``(q0 = (x, z, theta), feet (2, 2))``: the CoM at x = 0, the front and hind feet's
    centres ``(x, z)`` at rest (the legs vertical, each ``stand_leg`` long)."""
    th = setup.pitch0
    c, s = math.cos(th), math.sin(th)
    z = setup.foot_radius + setup.stand_leg - setup.hip_x * s  # the hind hip's height
    front = np.array([setup.hip_x * c, setup.stage_height + setup.foot_radius])
    hind = np.array([-setup.hip_x * c, setup.foot_radius])
    return np.array([0.0, z, th]), np.vstack([front, hind])


@dataclass
class TumblePlan:
    """A solved tumble: the knots and the solver's report.

    Attributes:
        t: (27,) knot times (s); X: (27, 6) ``(x, z, theta, x_dot, z_dot, theta_dot)``;
        F: (27, 4) ``(f_x, f_z)`` of the front pair, then the hind pair (N, W).
        feet: (2, 2) the front and hind feet's centres ``(x, z)`` (m).
        t_liftoff_front, t_liftoff_hind: the pairs' lift-offs (s).
        solver, status, solve_time, from_cache: the solve (the original one's time if
            cached).
        num_variables, constraint_count: the NLP's size.
    """

    t: np.ndarray
    X: np.ndarray
    F: np.ndarray
    feet: np.ndarray
    t_liftoff_front: float
    t_liftoff_hind: float
    solver: str
    status: str
    solve_time: float
    from_cache: bool
    num_variables: int
    constraint_count: int
    setup: TumbleSetup

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def flight_time(self) -> float:
        return self.duration - self.t_liftoff_hind

    def derivative(self) -> np.ndarray:
        """The state derivative (27, 6) at the knots (the dynamics)."""
        return np.array([_rhs(self.X[k], self.F[k], self.feet, self.setup, _phase(k))
                         for k in range(self.X.shape[0])])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (T, 6) and forces (T, 4) at times ``t`` (s): the trapezoidal
        interpolation (forces linear, states quadratic between knots); held outside."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        h = self.t[k + 1] - self.t[k]
        tau = (t - self.t[k])[:, None]
        f = self.derivative()
        X = self.X[k] + f[k] * tau + (f[k + 1] - f[k]) * tau**2 / (2.0 * h[:, None])
        F = self.F[k] + (self.F[k + 1] - self.F[k]) * tau / h[:, None]
        return X, F


def _phase(k: int) -> int:
    """The phase (0 four feet, 1 hind feet, 2 flight) of the interval starting at knot k
    (the last knot: the flight)."""
    n1, n2, _ = INTERVALS
    return 0 if k < n1 else 1 if k < n1 + n2 else 2


def _rhs(x, f, feet, s: TumbleSetup, phase: int):
    """The planar SRB's state derivative (floats or Drake scalars)."""
    fx = f[0] + f[2]
    fz = f[1] + f[3]
    tau = 0.0 * x[0]
    for j in range(2):
        if phase == 0 or (phase == 1 and j == 1):
            rx, rz = feet[j][0] - x[0], feet[j][1] - x[1]
            tau = tau + rz * f[2 * j] - rx * f[2 * j + 1]
    return np.array([x[3], x[4], x[5], fx / s.mass, fz / s.mass - s.gravity,
                     tau / s.inertia_yy])


def _solve(setup: TumbleSetup, solver_name: str
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, bool, float, int, int]:
    from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions
    from pydrake.symbolic import cos, sin

    s = setup
    n1, n2, n3 = INTERVALS
    K = n1 + n2 + n3
    q0, feet = start_pose(s)
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(K + 1, 6, "x")
    F = prog.NewContinuousVariables(K + 1, 4, "f")
    T = prog.NewContinuousVariables(2, "T")  # the hind stance's end, the flight
    t_hind = s.t_hind_total
    prog.AddBoundingBoxConstraint(t_hind - s.duration_slack, t_hind + s.duration_slack, T[0])
    prog.AddBoundingBoxConstraint(s.t_flight - s.duration_slack,
                                  s.t_flight + s.duration_slack, T[1])
    h = [s.t_four / n1] * n1 + [(T[0] - s.t_four) / n2] * n2 + [T[1] / n3] * n3
    # Forces: bounds per phase (a pair in the air carries none).
    for k in range(K + 1):
        ph = _phase(k) if k < K else 2
        for j in range(2):
            on = ph == 0 or (ph == 1 and j == 1)
            if (k == n1 and j == 0) or (k == n1 + n2 and j == 1):
                on = True  # the lift-off knot ends the stance: the force may still act
            fx, fz = F[k, 2 * j], F[k, 2 * j + 1]
            if on:
                prog.AddBoundingBoxConstraint(0.0, s.fz_max, fz)
                prog.AddLinearConstraint(fx - s.mu * fz <= 0)  # (3.39)
                prog.AddLinearConstraint(-fx - s.mu * fz <= 0)
            else:
                prog.AddBoundingBoxConstraint(0.0, 0.0, fx)
                prog.AddBoundingBoxConstraint(0.0, 0.0, fz)
    # The lift-off knots carry no force (the pair leaves the ground there).
    prog.AddBoundingBoxConstraint(0.0, 0.0, F[n1, 0:2])
    prog.AddBoundingBoxConstraint(0.0, 0.0, F[n1 + n2, 2:4])
    # Initial state at rest, held there by its forces.
    x0 = np.r_[q0, np.zeros(3)]
    prog.AddBoundingBoxConstraint(x0, x0, X[0])
    a0 = _rhs(X[0], F[0], feet, s, 0)
    for e in a0[3:6]:
        prog.AddConstraint(e == 0)
    # Collocation defects (trapezoidal).
    for k in range(K):
        fk = _rhs(X[k], F[k], feet, s, _phase(k))
        fk1 = _rhs(X[k + 1], F[k + 1], feet, s, _phase(k))
        for i in range(6):
            prog.AddConstraint(X[k + 1, i] - X[k, i] - 0.5 * h[k] * (fk[i] + fk1[i]) == 0)
    # Reach: each stance foot within the leg's reach of its hip.
    for k in range(K + 1):
        ph = _phase(min(k, K - 1))
        for j, sign in ((0, 1.0), (1, -1.0)):
            stance = ph == 0 or (ph == 1 and j == 1) or (k == n1 and j == 0) or \
                (k == n1 + n2 and j == 1)
            if not stance:
                continue
            th = X[k, 2]
            hx = X[k, 0] + sign * s.hip_x * cos(th)
            hz = X[k, 1] - sign * s.hip_x * sin(th)
            d2 = (hx - feet[j][0]) ** 2 + (hz - feet[j][1]) ** 2
            prog.AddConstraint(d2 <= s.leg_reach**2)
    # Flight: the body's corners clear of the ground.
    for k in range(n1 + n2 + 1, K + 1):
        th = X[k, 2]
        for sx in (1.0, -1.0):
            for sz in (1.0, -1.0):
                cz = X[k, 1] - sx * s.hip_x * sin(th) + sz * s.body_half_height * cos(th)
                prog.AddConstraint(cz >= s.clearance)
    # Via pose: past upright at the hind lift-off; the landing.
    prog.AddBoundingBoxConstraint(-np.inf, -math.pi / 2 - s.past_upright, X[n1 + n2, 2])
    theta_T = -math.pi - s.over_rotation
    prog.AddBoundingBoxConstraint(theta_T, theta_T, X[K, 2])
    prog.AddBoundingBoxConstraint(s.landing_height, s.landing_height, X[K, 1])
    prog.AddBoundingBoxConstraint(-s.landing_rate, s.landing_rate, X[K, 5])
    prog.AddBoundingBoxConstraint(-np.inf, 0.0, X[K, 4])  # coming down
    # Cost.
    w = 1.0 / s.weight
    for k in range(K + 1):
        hk = h[min(k, K - 1)]
        prog.AddCost(hk * w * w * sum(F[k, i] * F[k, i] for i in range(4)))
    for k in range(K):
        prog.AddCost(s.w_smooth * w * w * sum((F[k + 1, i] - F[k, i]) ** 2
                                              for i in range(4)))
    # Initial guess: a linear sweep of the pose, weight shared by the stance pairs.
    t_guess = np.cumsum([0.0] + [s.t_four / n1] * n1 + [(t_hind - s.t_four) / n2] * n2
                        + [s.t_flight / n3] * n3)
    frac = t_guess / t_guess[-1]
    th_g = q0[2] + frac * (-math.pi - s.over_rotation - q0[2])
    z_g = q0[1] + 0.15 * np.sin(math.pi * frac)
    Xg = np.zeros((K + 1, 6))
    Xg[:, 0] = -0.1 * frac
    Xg[:, 1] = z_g
    Xg[:, 2] = th_g
    Xg[:, 3:6] = np.gradient(Xg[:, 0:3], t_guess, axis=0)
    Fg = np.zeros((K + 1, 4))
    Fg[:n1, 1] = Fg[:n1, 3] = 0.5 * s.weight
    Fg[n1:n1 + n2, 3] = s.weight
    prog.SetInitialGuess(X, Xg)
    prog.SetInitialGuess(F, Fg)
    prog.SetInitialGuess(T, [t_hind, s.t_flight])
    opts = SolverOptions()
    if solver_name == "snopt":
        solver = SnoptSolver()
        opts.SetOption(solver.id(), "Major optimality tolerance", 1e-6)
        opts.SetOption(solver.id(), "Major feasibility tolerance", 1e-8)
        opts.SetOption(solver.id(), "Major iterations limit", 3000)
    elif solver_name == "ipopt":
        solver = IpoptSolver()
        opts.SetOption(solver.id(), "tol", 1e-7)
        opts.SetOption(solver.id(), "max_iter", 3000)
        opts.SetOption(solver.id(), "print_level", 0)
    else:
        raise ValueError(f"unknown TO solver {solver_name!r}; choose snopt or ipopt")
    if not solver.available():
        raise RuntimeError(f"{solver_name} is not available in this Drake build")
    t0 = time.perf_counter()
    result = solver.Solve(prog, None, opts)
    elapsed = time.perf_counter() - t0
    status = str(result.get_solution_result()).split(".")[-1]
    n_constraints = sum(b.evaluator().num_constraints()
                        for b in prog.GetAllConstraints())
    Tv = result.GetSolution(T)
    return (result.GetSolution(X), result.GetSolution(F), Tv, status,
            bool(result.is_success()), elapsed, prog.num_vars(), n_constraints)


def _cache_path(setup: TumbleSetup, solver: str, cache_dir: str | Path | None) -> Path:
    root = Path(cache_dir if cache_dir is not None else os.environ.get(
        "PANTHER_CACHE_DIR", Path.home() / ".cache" / "panther_drake"))
    key = json.dumps({"v": TO_VERSION, "setup": asdict(setup), "solver": solver},
                     sort_keys=True)
    return root / f"tumble_to_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"


def optimize_tumble(setup: TumbleSetup, solver: str = "snopt",
                    cache_dir: str | Path | None = None, use_cache: bool = True) -> TumblePlan:
    """Solve the tumble's TO (module docstring), cached in ``cache_dir`` (default
    ``$PANTHER_CACHE_DIR`` or ``~/.cache/panther_drake``).

    Raises:
        TumbleOptimizationError: no optimum (the solver's status in the message).
    """
    path = _cache_path(setup, solver, cache_dir)
    if use_cache and path.exists():
        d = np.load(path, allow_pickle=False)
        X, F, Tv = d["X"], d["F"], d["T"]
        status, elapsed, nv, nc = (str(d["status"]), float(d["solve_time"]),
                                   int(d["num_variables"]), int(d["constraint_count"]))
        cached = True
    else:
        X, F, Tv, status, ok, elapsed, nv, nc = _solve(setup, solver)
        if not ok:
            raise TumbleOptimizationError(
                f"tumble TO ({solver}) did not converge: {status} (stage "
                f"{setup.stage_height:.3f} m, hind stance {setup.t_hind_total:g} s, flight "
                f"{setup.t_flight:g} s)")
        cached = False
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(path, X=X, F=F, T=Tv, status=status, solve_time=elapsed,
                     num_variables=nv, constraint_count=nc)
        except OSError:
            pass
    n1, n2, n3 = INTERVALS
    t = np.concatenate([np.linspace(0.0, setup.t_four, n1 + 1),
                        np.linspace(setup.t_four, Tv[0], n2 + 1)[1:],
                        np.linspace(Tv[0], Tv[0] + Tv[1], n3 + 1)[1:]])
    _, feet = start_pose(setup)
    return TumblePlan(t=t, X=X, F=F, feet=feet, t_liftoff_front=setup.t_four,
                      t_liftoff_hind=float(Tv[0]), solver=solver, status=status,
                      solve_time=elapsed, from_cache=cached, num_variables=nv,
                      constraint_count=nc, setup=setup)


def _rot_y(th: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tumble_maneuver(plan: TumblePlan, hips_y: np.ndarray, dt: float = 1e-3
                    ) -> ManeuverReference:
    """The tumble as a :class:`~panther_drake.reference.maneuver.ManeuverReference` in 3-D:
    the plan sampled every ``dt`` (s) (module docstring), the feet at the plan's pair
    positions at the hips' lateral offsets ``hips_y`` (4,) (FL FR HL HR, m), the flat
    ground's and stage's contact frames (world axes)."""
    t = dt * np.arange(math.floor(plan.duration / dt + 1e-9) + 1)
    Xs, Fs = plan.sample(t)
    X = np.zeros((t.size, 18))
    X[:, 0], X[:, 2] = Xs[:, 0], Xs[:, 1]
    X[:, 3], X[:, 5] = Xs[:, 3], Xs[:, 4]
    for k in range(t.size):
        X[k, 6:15] = _rot_y(Xs[k, 2]).T.reshape(9)  # vec(R), column-major
    X[:, 16] = Xs[:, 5]
    U = np.zeros((t.size, 12))
    for leg, pair in enumerate((0, 0, 1, 1)):
        U[:, 3 * leg] = 0.5 * Fs[:, 2 * pair]
        U[:, 3 * leg + 2] = 0.5 * Fs[:, 2 * pair + 1]
    feet = np.zeros((4, 3))
    for leg, pair in enumerate((0, 0, 1, 1)):
        feet[leg] = [plan.feet[pair][0], hips_y[leg], plan.feet[pair][1]]
    return ManeuverReference(
        name="tumble", dt=dt, X=X, U=U,
        phase_end=np.array([plan.t_liftoff_front, plan.t_liftoff_hind]),
        phase_contact=np.array([[1.0, 1, 1, 1], [0, 0, 1, 1]]),
        flight_time=plan.flight_time, feet_W=feet, frames=np.tile(np.eye(3), (4, 1, 1)),
        source=f"{plan.solver} ({plan.status})")
