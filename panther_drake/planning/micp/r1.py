"""The MIQCP (4.19) for R1: jumps over piecewise affine terrain with relaxed torque limits.

Decision variables (4.18) per stance ``j = 0..N_j`` (``N_j`` jumps, ``N_j + 1`` stances: the
start stance at rest, ``N_j - 1`` intermediate stances and the landing stance that ends at
rest in the goal): GRF Bezier coefficients ``alpha_u`` (M+1, 2) (N, world), touchdown CoM
state ``q0, v0``, foothold ``p_fp``; per flight the aerial time ``T_air``; binaries
``B^fp`` (segment of each foothold, (4.6)-(4.8)), ``B^cs`` (cell of each node, (4.9)-(4.10))
and ``B^mc`` (piece of each ``T_air``, McCormick envelopes for ``v T`` and the secant of
``T^2``, Section 4.2.4).

Constraints: the Bezier maps (4.3)/(A.1) of the reduced model (4.2) ``m q'' = u + m a_g``
with fixed stance durations; the flight kinematics (4.5) (relaxed); foothold on its segment
(4.7) with big-M; ``N_t`` nodes per stance at which the local configuration
``q - p_fp`` lies in the chosen cell (4.9) and ``|L_k^T u| <= tau_max`` (4.17, the
ellipsoid ``X_k = L_k L_k^T`` of (4.16)); the friction cone (4.20) on every GRF Bezier
coefficient (hence on the whole polynomial, convex-hull property); start and goal sets
(4.19c)-(4.19d).

Two formulations of the cell disjunction (4.19h)-(4.19j):

- ``"bigm"`` (the thesis): ``A_k q <= b_k + M (1 - B_k)``, ``|L_k^T u| <= tau + M (1 - B_k)``;
- ``"hull"``: disaggregated (perspective) copies ``q = sum_k q_k``, ``u = sum_k u_k``,
  ``A_k q_k <= b_k B_k``, ``|L_k^T u_k| <= tau B_k``, whose continuous relaxation is the
  convex hull of the union of the cells' sets (exact relaxation of the disjunction).

Flights (4.5): by default (``flight_model="discrete"``) the aerial time is chosen from a grid
by binaries and the take-off velocity is disaggregated over the grid, which makes (4.5)
exact and linear, so every plan is exactly ballistic.  The thesis' McCormick envelopes of
``v T`` and a secant of ``T^2`` (Section 4.2.4, ``flight_model="mccormick"``) are a
relaxation; their plans are then *polished*: with the binaries fixed, the exact flight
equations become nonlinear equalities solved by SNOPT (IPOPT fallback) from the MIP
solution; if that fails the MIP plan is kept and its continuity error is reported.

Flight clearance (chosen, on by default; :mod:`.flight`): (4.19) keeps the robot out of the
terrain only in stance ((4.4c)-(4.4d)); at sampled fractions of every flight, and on the
chords between them, the CoM and the swing foot on the jump controller's path stay above
the terrain, a disjunction over the free space's columns with one binary per column and
point.  Without it the optimum may fly through an obstacle (``benchmarks/README.md``,
``micp``: the parkour's ground hop through the slope's pillar).

Torque ellipses can be replaced by inscribed regular polygons (``torque_polygon``), which is
conservative and turns the program into a MILP, the form SCIP solves fastest
(benchmarks/README.md, ``micp``).

The returned :class:`~panther_drake.planning.plan.JumpPlan` carries the solver report in
``plan.info``; :func:`verify_plan` re-checks it against the true (unrelaxed) constraints.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver
from pydrake.symbolic import Expression, Variable

from panther_drake.math.bezier import bernstein_basis, integration_operator
from panther_drake.planning import solvers
from panther_drake.planning.micp.cspace import CSpaceConfig, in_cspace, joint_torques
from panther_drake.planning.micp.cspace import jacobian as cspace_jacobian
from panther_drake.planning.micp.ellipsoids import CellEllipsoids, cell_ellipsoids
from panther_drake.planning.micp.flight import (
    SWING_RETRACTION,
    free_columns,
    swing_offset,
)
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan, StancePhase
from panther_drake.planning.terrain import Terrain
from panther_drake.robots.hopper_r1 import HopperR1Params

FORMULATIONS = ("bigm", "hull")
OBJECTIVES = ("goal_l2", "goal_l1", "feasibility")
SPEED_BOUNDS = ("ball", "polygon")
INCUMBENTS = ("off", "relaxed_cells", "relaxation", "hybrid")


@dataclass(frozen=True)
class R1PlanConfig:
    """Settings of the MIQCP (chosen values unless cited)."""

    n_jumps: int = 2
    #: Order M of the GRF Bezier polynomial (Section 4.2.1; the thesis gives no number).
    bezier_order: int = 4
    #: Nodes N_t per stance (Section 4.2.1), endpoints included.
    n_nodes: int = 5
    #: Fixed stance durations (s): jump stances and the final landing stance.
    stance_time: float = 0.30
    landing_time: float = 0.35
    #: Aerial time range (s) and its number of pieces (McCormick and secant of T^2, 4.2.4).
    t_air: tuple[float, float] = (0.10, 0.70)
    n_t_pieces: int = 3
    #: ``"discrete"``: T_air from the grid ``t_air[0] + k t_air_step`` chosen by binaries,
    #: with ``v`` disaggregated over the grid, which makes (4.5) exact and linear (chosen,
    #: default); ``"mccormick"``: the thesis' McCormick envelopes (Section 4.2.4), relaxed,
    #: followed by an NLP polish of the flights.
    flight_model: str = "discrete"
    t_air_step: float = 0.05
    #: Take-off velocity ranges of the McCormick envelopes (m/s), x and z (Section 4.2.4).
    vx_range: tuple[float, float] = (-1.0, 4.0)
    vz_range: tuple[float, float] = (-1.0, 5.0)
    #: GRF box (N): |Fx| <= f_max, 0 <= Fz <= f_max.
    f_max: float = 150.0
    formulation: str = "bigm"
    objective: str = "goal_l2"
    #: Replace the torque ellipses by inscribed polygons with this many sides (None: cones).
    torque_polygon: int | None = None
    #: GRF zero at every liftoff and touchdown (the foot leaves/meets the ground unloaded).
    zero_force_at_switch: bool = False
    #: Hip clearance above a sloped segment's line at the nodes (m), (4.4c) per segment.
    hip_clearance: float = 0.05
    #: Footholds stay this far inside their segment's x-domain (m), so the foot does not
    #: land on an edge (chosen; (4.7) with a shrunken domain).
    foothold_margin: float = 0.04
    #: Start CoM height above the foot (m), at rest; None uses ``terrain.start``.
    start_height: float | None = None
    #: With ``formulation="hull"``, also the segment disjunction (foothold on its segment,
    #: friction cone) in convex-hull form instead of big-M (the hip clearance on slopes
    #: stays big-M).
    hull_footholds: bool = False
    #: Flight clearance (chosen, :mod:`.flight`; (4.19) has none, so its flights may pass
    #: through an obstacle): at this many interior fractions ``s = i / (n + 1)`` of every
    #: flight the CoM stays ``hip_clearance`` and the swing foot
    #: (:func:`.flight.swing_offset`) ``foot_clearance`` (m) above the terrain, whose
    #: pillars are widened by ``flight_widen`` (m), and so do the chords between samples
    #: (:func:`_flight_clearance`).  0: none, the thesis' program.  With
    #: ``flight_model="mccormick"`` it holds for the relaxed flight; the polish does not
    #: re-impose it (:func:`verify_plan` reports the true clearance).
    flight_samples: int = 9
    foot_clearance: float = 0.01
    flight_widen: float = 0.02
    #: Retraction of the swing foot in the planner's model of the swing (m); the jump
    #: controller's default is the same :data:`.flight.SWING_RETRACTION`.
    swing_retraction: float = SWING_RETRACTION
    #: The motors' speed limit in the program (chosen; (4.19) has none): at every node the
    #: stance velocity ``|v(t_i)|_2 <= w_max / max_(q in c_k) max_j |row_j J(q)^-1|_2``
    #: for the node's cell ``c_k`` (:func:`cell_speed_radii`), so that no joint passes
    #: ``speed_margin`` times the speed limit (Table 2.1, max. HIP/KNEE speed) there; the
    #: velocity is linear in the Bezier coefficients, so this is a cone per cell, with the
    #: same big-M/hull choice as the torque ellipsoids (a polygon with ``torque_polygon``).
    #: Off: the thesis' program, and :func:`plan_r1` re-plans with it on when the plan's
    #: post-check finds a joint too fast.
    joint_speed_limit: bool = False
    #: Fraction of the speed limit the nodes may use (chosen: between the nodes the dense
    #: post-check may still find the speed above the nodes').
    speed_margin: float = 0.9
    #: The shape of each cell's set of allowed stance velocities: ``"ball"``, the radius of
    #: :func:`cell_speed_radii` in every direction; ``"polygon"``, the ``speed_sides``
    #: linear constraints of :func:`cell_speed_polygons`, which bound each joint's speed
    #: along its own row of ``J^-1`` (a push along the leg is limited by the knee near
    #: extension, one across it by the hip near the shortest leg, not both everywhere).
    #: ``"ball"`` is the default (chosen): on the shipped parkour both are infeasible (the
    #: polygon's proof took 327 s CPU against the ball's 48 s) and on the test-size step-up
    #: both return the same optimum (benchmarks/README.md, ``micp``).
    speed_bound: str = "ball"
    speed_sides: int = 12
    cspace: CSpaceConfig = field(default_factory=CSpaceConfig)
    #: A fix-and-solve incumbent handed to SCIP as its starting solution
    #: (:mod:`.r1_incumbent`): ``"off"`` (default), ``"relaxed_cells"`` (segments in x
    #: order, aerial times and cells from the program with the cells' binaries relaxed),
    #: ``"relaxation"`` (from the LP relaxation) or ``"hybrid"`` (the choices of the hybrid
    #: planner's plan, Chapter 5; ``"relaxed_cells"`` when it finds none with ``n_jumps``
    #: jumps); each of its stages gets ``incumbent_stage_limit`` CPU s (chosen: on the
    #: parkour the relax-and-fix took 40 s and the neighbours stage 43 s, benchmarks/README.md
    #: ``micp``).
    incumbent: str = "off"
    incumbent_stage_limit: float = 60.0

    def __post_init__(self) -> None:
        if isinstance(self.n_jumps, bool) or int(self.n_jumps) != self.n_jumps \
                or self.n_jumps < 1:
            raise ValueError(f"n_jumps must be a positive integer, got {self.n_jumps!r}")
        if self.bezier_order < 1 or self.n_nodes < 2 or self.n_t_pieces < 1:
            raise ValueError("bezier_order >= 1, n_nodes >= 2 and n_t_pieces >= 1 required")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, got "
                             f"{self.formulation!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        for name in ("t_air", "vx_range", "vz_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must be (lo, hi) with lo < hi, got {(lo, hi)}")
        if not self.t_air[0] > 0:
            raise ValueError(f"t_air must be positive, got {self.t_air}")
        if not (self.stance_time > 0 and self.landing_time > 0 and self.f_max > 0):
            raise ValueError("stance_time, landing_time and f_max must be positive")
        if self.flight_model not in ("discrete", "mccormick"):
            raise ValueError(f"flight_model must be 'discrete' or 'mccormick', got "
                             f"{self.flight_model!r}")
        if not self.t_air_step > 0:
            raise ValueError(f"t_air_step must be positive, got {self.t_air_step}")
        if self.torque_polygon is not None and self.torque_polygon < 3:
            raise ValueError(f"torque_polygon needs >= 3 sides, got {self.torque_polygon}")
        if isinstance(self.flight_samples, bool) or int(self.flight_samples) != \
                self.flight_samples or self.flight_samples < 0:
            raise ValueError(f"flight_samples must be a non-negative integer, got "
                             f"{self.flight_samples!r}")
        if not (self.foot_clearance >= 0 and self.flight_widen >= 0
                and self.swing_retraction >= 0):
            raise ValueError("foot_clearance, flight_widen and swing_retraction must be >= 0")
        if not 0 < self.speed_margin <= 1:
            raise ValueError(f"speed_margin must be in (0, 1], got {self.speed_margin}")
        if self.speed_bound not in SPEED_BOUNDS:
            raise ValueError(f"speed_bound must be one of {SPEED_BOUNDS}, got "
                             f"{self.speed_bound!r}")
        if isinstance(self.speed_sides, bool) or int(self.speed_sides) != self.speed_sides \
                or self.speed_sides < 3:
            raise ValueError(f"speed_sides must be an integer >= 3, got {self.speed_sides!r}")
        if self.incumbent not in INCUMBENTS:
            raise ValueError(f"incumbent must be one of {INCUMBENTS}, got {self.incumbent!r}")
        if not self.incumbent_stage_limit > 0:
            raise ValueError(f"incumbent_stage_limit must be positive, got "
                             f"{self.incumbent_stage_limit}")

    def replace(self, **changes) -> R1PlanConfig:
        return dataclasses.replace(self, **changes)

    @property
    def params(self) -> HopperR1Params:
        return self.cspace.params


@dataclass
class R1Program:
    """The built MIQCP and handles to its variables (arrays of ``pydrake`` variables)."""

    prog: MathematicalProgram
    config: R1PlanConfig
    terrain: Terrain
    ellipsoids: CellEllipsoids
    alpha_u: list[np.ndarray]
    q0: list[np.ndarray]
    v0: list[np.ndarray]
    foot: list[np.ndarray]
    t_air: list
    b_fp: list[np.ndarray]
    b_cs: list[np.ndarray]
    b_mc: list[np.ndarray]
    durations: list[float]
    start: np.ndarray
    start_foot: np.ndarray
    build_time_s: float = 0.0
    #: Column binaries of the flight clearance, one (samples, 2 points, columns) array per
    #: flight (empty without flight clearance).
    b_fl: list[np.ndarray] = field(default_factory=list)

    def stats(self) -> dict:
        p = self.prog
        binaries = sum(int(np.size(b)) for b in self.b_fp + self.b_cs + self.b_mc
                       + self.b_fl)
        return {"variables": p.num_vars(), "binaries": binaries,
                "lorentz_cones": len(p.lorentz_cone_constraints()),
                "linear_constraints": len(p.linear_constraints())
                + len(p.linear_equality_constraints()),
                "build_time_s": self.build_time_s}


@dataclass
class R1PlanResult:
    """What :func:`plan_r1` returns besides the plan."""

    status: str
    mip: solvers.MipResult
    plan: JumpPlan | None
    program_stats: dict
    polished: bool = False
    polish_message: str = ""
    verification: dict | None = None
    #: When :func:`plan_r1` re-planned for the motors' speed limit: the first solve's
    #: solver report, objective and ``joint_speed`` check.
    first_solve: dict | None = None

    @property
    def feasible(self) -> bool:
        return self.plan is not None

    def report(self) -> dict:
        return {"status": self.status, "solver": self.mip.report(),
                "program": self.program_stats, "polished": self.polished,
                "polish_message": self.polish_message, "verification": self.verification,
                "first_solve": self.first_solve}


def _start_state(terrain: Terrain, config: R1PlanConfig) -> tuple[np.ndarray, np.ndarray]:
    if terrain.start is None:
        raise ValueError(f"terrain {terrain.name!r} has no start position")
    x0 = float(terrain.start[0])
    s = terrain.segment_index(x0)
    if s is None:
        raise ValueError(f"terrain {terrain.name!r}: start x = {x0} is over no segment")
    foot = np.array([x0, float(terrain.segments[s].height(x0))])
    h = config.start_height if config.start_height is not None else terrain.start[1] - foot[1]
    return foot + np.array([0.0, h]), foot


def _stance_maps(M: int, T: float, n_nodes: int):
    """Bezier maps of one stance: velocity/position coefficients (4.3) and node bases."""
    A1, B1 = integration_operator(M, T)  # acc (M+1) -> vel (M+2)
    A2, B2 = integration_operator(M + 1, T)  # vel (M+2) -> pos (M+3)
    s = np.linspace(0.0, 1.0, n_nodes)
    return A1, B1, A2, B2, bernstein_basis(M, s), bernstein_basis(M + 2, s)


def cell_speed_radii(ell: CellEllipsoids, w_max: float, samples: int = 200,
                     seed: int = 0) -> np.ndarray:
    """Per cell ``c_k``: the largest stance speed ``|v|_2`` (m/s) that keeps every joint
    within ``w_max`` (rad/s) anywhere in the cell, ``w_max / max_q max_j |row_j J(q)^-1|``
    (``q_dot = -J(q)^-1 v`` with the foot fixed), the max over the cell's vertices and
    ``samples`` uniform points (chosen: sampled like the ellipsoids' check, seeded)."""
    rng = np.random.default_rng(seed)
    out = np.empty(len(ell.cells))
    for k, cell in enumerate(ell.cells):
        Q = cell.sample(samples, rng)
        Jinv = np.linalg.inv(cspace_jacobian(Q, ell.config.params))
        out[k] = w_max / float(np.max(np.linalg.norm(Jinv, axis=2)))
    return out


def cell_speed_polygons(ell: CellEllipsoids, w_max: float, sides: int = 12,
                        samples: int = 200, seed: int = 0) -> np.ndarray:
    """Per cell ``c_k``: ``C_k`` (sides, 2) (s/m) such that ``C_k v <= w_max`` (``v`` the
    stance velocity, m/s) keeps every joint within ``w_max`` (rad/s) at the cell's vertices
    and ``samples`` uniform points (chosen, seeded, as :func:`cell_speed_radii`).

    The joint speeds are ``q_dot = -J(q)^-1 v``, so the allowed set is the intersection
    of the slabs ``|r_j(q) . v| <= w_max`` over the rows ``r_j`` of ``J^-1``: the polar of
    the convex hull of the points ``+-r_j(q)``.  A ``sides``-gon circumscribed about that
    hull (edge normals at ``2 pi i / sides``) contains it, so the constraints ``c_m . v <=
    w_max`` at its vertices ``c_m`` imply every slab (each ``r_j`` is a convex combination
    of the ``c_m``); the set is bounded (both rows span the plane), so with the hull
    formulation ``C_k v_k <= w_max B_k`` forces ``v_k = 0`` off the cell."""
    rng = np.random.default_rng(seed)
    ang = 2 * np.pi * np.arange(sides) / sides
    N = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    out = np.empty((len(ell.cells), sides, 2))
    for k, cell in enumerate(ell.cells):
        Q = cell.sample(samples, rng)
        R = np.linalg.inv(cspace_jacobian(Q, ell.config.params)).reshape(-1, 2)
        P = np.vstack([R, -R])
        h = (P @ N.T).max(axis=0)  # support of the hull along every edge normal
        for m in range(sides):
            n2 = (m + 1) % sides
            out[k, m] = np.linalg.solve(np.stack([N[m], N[n2]]), [h[m], h[n2]])
    return out


def build_program(terrain: Terrain, config: R1PlanConfig | None = None,
                  fixed: dict | None = None, ellipsoids: CellEllipsoids | None = None
                  ) -> R1Program:
    """Builds the MIQCP (4.19) for ``terrain`` (see :func:`_build`)."""
    # numpy's spurious "invalid value in matmul" on object arrays (see math/bezier.py).
    with np.errstate(invalid="ignore"):
        return _build(terrain, config, fixed, ellipsoids)


def _build(terrain: Terrain, config: R1PlanConfig | None, fixed: dict | None,
           ellipsoids: CellEllipsoids | None) -> R1Program:
    """Builds the MIQCP (4.19) for ``terrain``.

    ``fixed`` (used by the polish step) maps ``"b_fp"``, ``"b_cs"``, ``"b_mc"`` to 0/1
    arrays and ``"t_air"`` to aerial times: those variables become constants (so the
    flight kinematics (4.5) are exact and the program is convex).  ``ellipsoids``: the
    cells and torque ellipsoids (4.16) of ``config.cspace`` if already solved (the polish
    step reuses the first build's); None solves them (:func:`cell_ellipsoids`).
    """
    t_start = time.perf_counter()
    cfg = config or R1PlanConfig()
    terrain = terrain.validate()
    if terrain.goal is None:
        raise ValueError(f"terrain {terrain.name!r} has no goal region")
    ell = ellipsoids if ellipsoids is not None else cell_ellipsoids(cfg.cspace)
    if ell.config != cfg.cspace:
        raise ValueError("build_program: the ellipsoids are of another C-space config")
    par = cfg.params
    m, tau = par.total_mass, par.torque_limit  # (4.2) D = m I; (4.11) tau_max
    M, Nt, Nj = cfg.bezier_order, cfg.n_nodes, cfg.n_jumps
    segs = terrain.segments
    Ns, Nd = len(segs), len(ell.cells)
    start, start_foot = _start_state(terrain, cfg)
    start_seg = terrain.segment_index(start_foot[0])
    prog = MathematicalProgram()
    qlb, qub = np.array(cfg.cspace.q_lb), np.array(cfg.cspace.q_ub)
    x_lo, x_hi = terrain.x_range
    z_lo = min(min(s.z_lo, s.z_hi) for s in segs)
    z_hi = max(max(s.z_lo, s.z_hi) for s in segs)
    fmax = cfg.f_max
    polygon = None
    if cfg.torque_polygon is not None:
        ang = 2 * np.pi * np.arange(cfg.torque_polygon) / cfg.torque_polygon
        polygon = (np.stack([np.cos(ang), np.sin(ang)], axis=1),
                   tau * np.cos(np.pi / cfg.torque_polygon))  # inscribed: conservative
    fixed = fixed or {}
    speed_radii = speed_polygon = speed_C = None
    w_node = cfg.speed_margin * cfg.params.speed_limit
    if cfg.joint_speed_limit and cfg.speed_bound == "ball":
        speed_radii = cell_speed_radii(ell, w_node)
        if polygon is not None:
            speed_polygon = (polygon[0], np.cos(np.pi / cfg.torque_polygon))
    elif cfg.joint_speed_limit:
        speed_C = cell_speed_polygons(ell, w_node, cfg.speed_sides)
        # Big-M: every cell's set lies in the box |v_d| <= v_box (its vertices' bound).
        v_box = max(_polygon_box(C, w_node) for C in speed_C)

    def binaries(name, shape, key, j):
        if key in fixed:
            return np.asarray(fixed[key][j], dtype=float).reshape(shape)
        return prog.NewBinaryVariables(*shape, name) if len(shape) == 2 else \
            prog.NewBinaryVariables(shape[0], name)

    alpha_u, q0s, v0s, feet, t_airs, b_fps, b_css, b_mcs, durations = ([] for _ in range(9))
    b_fls = []
    columns = free_columns(terrain, cfg.flight_widen) if cfg.flight_samples else []
    lift_q = lift_v = None
    # Big-M constants (chosen from the variable boxes).
    M_seg = 2.0 * (x_hi - x_lo + z_hi - z_lo) + 1.0
    M_fric = 2.0 * (1.0 + max(s.mu for s in segs)) * np.sqrt(2.0) * fmax
    normals = np.abs(ell.L).max() * np.sqrt(2) * fmax * np.sqrt(2)
    M_tau = max(normals - tau, 0.0) + 1.0
    corners = np.array([[qlb[0], qlb[1]], [qlb[0], qub[1]], [qub[0], qlb[1]], [qub[0], qub[1]]])
    for j in range(Nj + 1):
        T = cfg.landing_time if j == Nj else cfg.stance_time
        durations.append(T)
        A1, B1, A2, B2, Bu, Bq = _stance_maps(M, T, Nt)
        Bv = bernstein_basis(M + 1, np.linspace(0.0, 1.0, Nt))  # velocity at the nodes
        au = prog.NewContinuousVariables(M + 1, 2, f"alpha_u{j}")
        prog.AddBoundingBoxConstraint(-fmax, fmax, au[:, 0])
        prog.AddBoundingBoxConstraint(0.0, fmax, au[:, 1])
        if j == 0:
            q0, v0, foot = start.astype(object), np.zeros(2, dtype=object), start_foot
            b_fp = None
        else:
            q0 = prog.NewContinuousVariables(2, f"q_td{j}")
            v0 = prog.NewContinuousVariables(2, f"v_td{j}")
            foot = prog.NewContinuousVariables(2, f"p_fp{j}")
            prog.AddBoundingBoxConstraint([x_lo, z_lo], [x_hi, z_hi], foot)
            b_fp = binaries(f"B_fp{j}", (Ns,), "b_fp", j - 1)
            if "b_fp" not in fixed:
                prog.AddLinearEqualityConstraint(np.sum(b_fp) == 1)  # (4.8)
        with np.errstate(invalid="ignore"):
            acc = au / m + A_G[None, :]  # (4.2)
            av = A1 @ acc + B1 @ v0[None, :]  # (4.3)
            aq = A2 @ av + B2 @ q0[None, :]
            u_nodes = Bu @ au
            q_nodes = Bq @ aq
        # Foothold on its segment (4.6)-(4.7), friction cone (4.20) on the coefficients.
        seg_choices = [(start_seg, 1.0)] if j == 0 else list(enumerate(b_fp))
        hull_fp = (j > 0 and cfg.formulation == "hull" and cfg.hull_footholds
                   and np.asarray(b_fp).dtype == object)
        if hull_fp:  # convex hull of the segment disjunction (foothold, friction cone)
            _foothold_hull(prog, cfg, segs, foot, au, b_fp, fmax, j)
        for s_idx, b in seg_choices:
            seg = segs[s_idx]
            big = (1.0 - b) if j > 0 else 0.0
            if hull_fp:
                if abs(seg.slope) > 1e-12:  # (4.4c) stays big-M (it couples q and foot)
                    n = seg.normal
                    for i in range(Nt):
                        _add(prog, cfg.hip_clearance - n @ (q_nodes[i] - foot) - M_seg * big,
                             "<=0")
                continue
            if j > 0:
                As, bs = seg.halfspaces()
                bs = bs - np.array([0.0, 0.0, cfg.foothold_margin, cfg.foothold_margin])
                for row, rhs in zip(As, bs, strict=True):
                    _add(prog, row @ foot - rhs - M_seg * big, "<=0")
            n, t, mu = seg.normal, seg.tangent, seg.mu
            for k in range(M + 1):
                un, ut = n @ au[k], t @ au[k]
                _add(prog, ut - mu * un - M_fric * big, "<=0")
                _add(prog, -ut - mu * un - M_fric * big, "<=0")
                _add(prog, -un - M_fric * big, "<=0")
            if abs(seg.slope) > 1e-12:  # (4.4c) with the segment's normal, at the nodes
                for i in range(Nt):
                    _add(prog, cfg.hip_clearance - n @ (q_nodes[i] - foot) - M_seg * big,
                         "<=0")
        # Rest at start and end; unloaded foot at the switches.
        weight = np.array([0.0, m * GRAVITY])
        if j == 0:
            _eq(prog, au[0], weight)
        if j == Nj:
            _eq(prog, au[-1], weight)
            _eq(prog, av[-1], np.zeros(2))
            Ag, bg = terrain.goal.halfspaces()  # (4.19d)
            for row, rhs in zip(Ag, bg, strict=True):
                _add(prog, row @ aq[-1] - rhs, "<=0")
        if cfg.zero_force_at_switch:
            if j < Nj:
                _eq(prog, au[-1], np.zeros(2))
            if j > 0:
                _eq(prog, au[0], np.zeros(2))
        # C-space cells and torque ellipsoids at the nodes (4.9)-(4.10), (4.17).
        b_cs = binaries(f"B_cs{j}", (Nt, Nd), "b_cs", j)
        for i in range(Nt):
            ql = q_nodes[i] - foot
            for d in range(2):
                _add(prog, ql[d] - qub[d], "<=0")
                _add(prog, qlb[d] - ql[d], "<=0")
            if "b_cs" not in fixed:
                prog.AddLinearEqualityConstraint(np.sum(b_cs[i]) == 1)  # (4.10)
            _cell_disjunction(prog, cfg, ell, ql, u_nodes[i], b_cs[i], tau, corners, M_tau,
                              polygon, fmax)
            if speed_radii is not None:  # |v(t_i)| within the node's cell's radius
                b = b_cs[i]
                radius = (speed_radii @ b if np.asarray(b).dtype == object
                          else float(speed_radii[int(np.argmax(b))]))
                _torque(prog, np.eye(2), Bv[i] @ av, 1.0, radius, speed_polygon, 0.0)
            if speed_C is not None:
                _speed_disjunction(prog, cfg, speed_C, w_node, v_box, Bv[i] @ av, b_cs[i])
        # Flight from the previous liftoff (4.5), clear of the terrain.
        if j > 0:
            T_air, b_mc, position = _flight(prog, cfg, lift_q, lift_v, q0, v0, fixed, j - 1)
            t_airs.append(T_air)
            b_mcs.append(b_mc)
            if cfg.flight_samples and position is not None:
                b_fls.append(_flight_clearance(prog, cfg, columns, (z_lo - 10.0, z_hi + 10.0),
                                               position, feet[-1] - lift_q, foot - q0, j - 1))
        lift_q, lift_v = aq[-1], av[-1]
        alpha_u.append(au)
        q0s.append(q0)
        v0s.append(v0)
        feet.append(foot)
        if b_fp is not None:
            b_fps.append(b_fp)
        b_css.append(b_cs)
    # Objective (4.19a).
    goal_c = terrain.goal.array().mean(axis=0)
    final = aq[-1]
    if cfg.objective == "goal_l2":
        prog.AddQuadraticCost(1.0 * ((final[0] - goal_c[0]) ** 2
                                            + (final[1] - goal_c[1]) ** 2))
    elif cfg.objective == "goal_l1":
        e = prog.NewContinuousVariables(2, "goal_err")
        for d in range(2):
            _add(prog, final[d] - goal_c[d] - e[d], "<=0")
            _add(prog, goal_c[d] - final[d] - e[d], "<=0")
        prog.AddLinearCost(np.sum(e))
    return R1Program(prog, cfg, terrain, ell, alpha_u, q0s, v0s, feet, t_airs, b_fps, b_css,
                     b_mcs, durations, start, start_foot, time.perf_counter() - t_start,
                     b_fls)


def _constant(expr) -> float | None:
    if isinstance(expr, float | int | np.floating):
        return float(expr)
    if isinstance(expr, Expression) and expr.GetVariables().empty():
        return float(expr.Evaluate())
    return None


def _add(prog: MathematicalProgram, expr, kind: str = "<=0") -> None:
    """Adds ``expr <= 0`` (``kind == "<=0"``) or ``expr == 0`` (``"==0"``); a constant
    ``expr`` is checked instead (ValueError if violated)."""
    c = _constant(expr)
    if c is not None:
        if (kind == "<=0" and c > 1e-9) or (kind == "==0" and abs(c) > 1e-9):
            raise ValueError("a constant constraint of the fixed program is violated")
        return
    if kind == "==0":
        prog.AddLinearEqualityConstraint(expr == 0)
    else:
        prog.AddLinearConstraint(expr <= 0)


def _eq(prog: MathematicalProgram, exprs, values) -> None:
    """Component-wise ``exprs == values``."""
    for e, v in zip(np.asarray(exprs).reshape(-1), np.asarray(values, dtype=float).reshape(-1),
                    strict=True):
        _add(prog, e - v, "==0")


def _cell_disjunction(prog, cfg: R1PlanConfig, ell: CellEllipsoids, ql, u, b, tau,
                      corners, M_tau, polygon, fmax) -> None:
    """(4.19h)-(4.19j) for one node: big-M (thesis) or convex hull (perspective)."""
    if np.asarray(b).dtype != object:  # polish: only the chosen cell
        k = int(np.argmax(b))
        cell = ell.cells[k]
        for row, rhs in zip(cell.A, cell.b, strict=True):
            _add(prog, row @ ql - rhs, "<=0")
        _torque(prog, ell.L[k], u, tau, 1.0, polygon, 0.0)
        return
    if cfg.formulation == "bigm":
        for k, cell in enumerate(ell.cells):
            Mk = np.maximum((corners @ cell.A.T - cell.b).max(axis=0), 0.0)  # valid big-M
            for row, rhs, mk in zip(cell.A, cell.b, Mk, strict=True):
                prog.AddLinearConstraint(row @ ql - rhs - mk * (1.0 - b[k]) <= 0)  # (4.9)
            _torque(prog, ell.L[k], u, tau, 1.0, polygon, M_tau * (1.0 - b[k]))  # (4.17)
        return
    # Convex hull: disaggregate q and u over the cells.
    Nd = len(ell.cells)
    qk = prog.NewContinuousVariables(Nd, 2, "q_k")
    uk = prog.NewContinuousVariables(Nd, 2, "u_k")
    for d in range(2):
        prog.AddLinearEqualityConstraint(np.sum(qk[:, d]) - ql[d] == 0)
        prog.AddLinearEqualityConstraint(np.sum(uk[:, d]) - u[d] == 0)
    for k, cell in enumerate(ell.cells):
        for row, rhs in zip(cell.A, cell.b, strict=True):
            prog.AddLinearConstraint(row @ qk[k] - rhs * b[k] <= 0)
        prog.AddLinearConstraint(uk[k, 1] >= 0)
        prog.AddLinearConstraint(uk[k, 1] - fmax * b[k] <= 0)
        prog.AddLinearConstraint(uk[k, 0] - fmax * b[k] <= 0)
        prog.AddLinearConstraint(-uk[k, 0] - fmax * b[k] <= 0)
        _torque(prog, ell.L[k], uk[k], tau, b[k], polygon, 0.0)


def _polygon_box(C: np.ndarray, w: float) -> float:
    """``max |v_d|`` over the bounded polygon ``{v : C v <= w}`` (m/s), by LP."""
    from scipy.optimize import linprog

    out = 0.0
    for c in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        r = linprog(-np.array(c, dtype=float), A_ub=C, b_ub=np.full(len(C), w),
                    bounds=[(None, None)] * 2)
        if not r.success:
            raise ValueError(f"the speed polygon is unbounded ({r.message})")
        out = max(out, -float(r.fun))
    return out


def _speed_disjunction(prog, cfg: R1PlanConfig, speed_C: np.ndarray, w: float,
                       v_box: float, v, b) -> None:
    """``C_k v <= w`` for the node's cell ``k`` (:func:`cell_speed_polygons`): big-M with
    ``|v_d| <= v_box``, or the convex hull (``v = sum_k v_k``, ``C_k v_k <= w B_k``)."""
    if np.asarray(b).dtype != object:  # polish: only the chosen cell
        for row in speed_C[int(np.argmax(b))]:
            _add(prog, row @ v - w, "<=0")
        return
    if cfg.formulation == "bigm":
        corners = v_box * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
        for k, C in enumerate(speed_C):
            Mk = np.maximum((corners @ C.T).max(axis=0) - w, 0.0)
            for row, mk in zip(C, Mk, strict=True):
                prog.AddLinearConstraint(row @ v - w - mk * (1.0 - b[k]) <= 0)
        return
    vk = prog.NewContinuousVariables(len(speed_C), 2, "v_k")
    for d in range(2):
        prog.AddLinearEqualityConstraint(np.sum(vk[:, d]) - v[d] == 0)
    for k, C in enumerate(speed_C):
        for row in C:
            prog.AddLinearConstraint(row @ vk[k] - w * b[k] <= 0)


def _foothold_hull(prog, cfg: R1PlanConfig, segs, foot, au, b_fp, fmax, j) -> None:
    """(4.6)-(4.8) and the friction cone (4.20) as the convex hull of the segment
    disjunction: ``foot = sum_s f_s``, ``alpha_u = sum_s a_s``, ``A_s f_s <= b_s B_s``
    (segment ``s`` with the foothold margin), ``a_s`` in segment ``s``'s friction cone and
    in the GRF box scaled by ``B_s``; its relaxation is exact for the disjunction."""
    Ns, K = len(segs), au.shape[0]
    fs = prog.NewContinuousVariables(Ns, 2, f"p_fp_s{j}")
    a_s = [prog.NewContinuousVariables(K, 2, f"alpha_u_s{j}_{s}") for s in range(Ns)]
    for d in range(2):
        prog.AddLinearEqualityConstraint(np.sum(fs[:, d]) - foot[d] == 0)
        for k in range(K):
            prog.AddLinearEqualityConstraint(sum(a[k, d] for a in a_s) - au[k, d] == 0)
    for s, seg in enumerate(segs):
        b = b_fp[s]
        As, bs = seg.halfspaces()
        bs = bs - np.array([0.0, 0.0, cfg.foothold_margin, cfg.foothold_margin])
        for row, rhs in zip(As, bs, strict=True):
            prog.AddLinearConstraint(row @ fs[s] - rhs * b <= 0)
        n, t, mu = seg.normal, seg.tangent, seg.mu
        for k in range(K):
            un, ut = n @ a_s[s][k], t @ a_s[s][k]
            prog.AddLinearConstraint(ut - mu * un <= 0)
            prog.AddLinearConstraint(-ut - mu * un <= 0)
            prog.AddLinearConstraint(a_s[s][k, 0] - fmax * b <= 0)
            prog.AddLinearConstraint(-a_s[s][k, 0] - fmax * b <= 0)
            prog.AddLinearConstraint(a_s[s][k, 1] - fmax * b <= 0)
            prog.AddLinearConstraint(-a_s[s][k, 1] - fmax * b <= 0)


def _torque(prog, L, u, tau, scale, polygon, slack) -> None:
    """``|L^T u| <= tau * scale + slack`` as a Lorentz cone, or an inscribed polygon."""
    with np.errstate(invalid="ignore"):
        y = L.T @ u
    if polygon is None:
        prog.AddLorentzConeConstraint(np.array([tau * scale + slack, y[0], y[1]]))
    else:
        D, r = polygon
        for d in D:
            prog.AddLinearConstraint(d @ y - r * scale - slack <= 0)


def _flight(prog, cfg: R1PlanConfig, qL, vL, q1, v1, fixed, j):
    """(4.5) from liftoff ``(qL, vL)`` to touchdown ``(q1, v1)``: piecewise McCormick
    envelopes of ``w = v T`` and the piecewise secant of ``T^2`` (Section 4.2.4), on
    ``n_t_pieces`` pieces of ``T`` chosen by binaries ``B^mc`` (disaggregated form).

    Returns ``(T, B^mc, position)``: ``position(s)`` is the CoM at the fraction ``s`` of
    the flight, ``qL + s (v T) + a_g s^2 T^2 / 2``, affine in the variables (exact for the
    discrete model, relaxed with McCormick), None in the polish (nonlinear there)."""
    if "b_mc" in fixed:  # polish: exact kinematics (4.5), T fixed (convex) or free (NLP)
        if "t_air" in fixed:
            T = float(fixed["t_air"][j])
        else:
            T = prog.NewContinuousVariables(1, f"T_air{j}")[0]
            prog.AddBoundingBoxConstraint(cfg.t_air[0], cfg.t_air[1], T)
        for d in range(2):
            e_q = q1[d] - qL[d] - vL[d] * T - 0.5 * A_G[d] * T * T
            e_v = v1[d] - vL[d] - A_G[d] * T
            if isinstance(T, float):
                _add(prog, e_q, "==0")
                _add(prog, e_v, "==0")
            else:
                prog.AddConstraint(e_q == 0)
                prog.AddConstraint(e_v == 0)
        return T, np.zeros(0), None
    if cfg.flight_model == "discrete":
        return _flight_discrete(prog, cfg, qL, vL, q1, v1, j)
    P = cfg.n_t_pieces
    taus = np.linspace(cfg.t_air[0], cfg.t_air[1], P + 1)
    lam = prog.NewBinaryVariables(P, f"B_mc{j}")
    prog.AddLinearEqualityConstraint(np.sum(lam) == 1)
    T = prog.NewContinuousVariables(1, f"T_air{j}")[0]
    Tp = prog.NewContinuousVariables(P, f"T_piece{j}")
    prog.AddLinearEqualityConstraint(np.sum(Tp) - T == 0)
    for p in range(P):
        prog.AddLinearConstraint(taus[p] * lam[p] - Tp[p] <= 0)
        prog.AddLinearConstraint(Tp[p] - taus[p + 1] * lam[p] <= 0)
    # Secant of T^2 on each piece: exact at the breakpoints, above T^2 in between.
    T2 = sum((taus[p] + taus[p + 1]) * Tp[p] - taus[p] * taus[p + 1] * lam[p]
             for p in range(P))
    ranges = (cfg.vx_range, cfg.vz_range)
    vT = []
    for d in range(2):
        lo, hi = ranges[d]
        prog.AddLinearConstraint(vL[d] - hi <= 0)
        prog.AddLinearConstraint(lo - vL[d] <= 0)
        vp = prog.NewContinuousVariables(P, f"v_piece{j}_{d}")
        wp = prog.NewContinuousVariables(P, f"w_piece{j}_{d}")
        prog.AddLinearEqualityConstraint(np.sum(vp) - vL[d] == 0)
        for p in range(P):
            a, c = taus[p], taus[p + 1]
            prog.AddLinearConstraint(lo * lam[p] - vp[p] <= 0)
            prog.AddLinearConstraint(vp[p] - hi * lam[p] <= 0)
            # McCormick envelope of w = v T on [lo, hi] x [a, c] (scaled by lam_p).
            prog.AddLinearConstraint(lo * Tp[p] + a * vp[p] - lo * a * lam[p] - wp[p] <= 0)
            prog.AddLinearConstraint(hi * Tp[p] + c * vp[p] - hi * c * lam[p] - wp[p] <= 0)
            prog.AddLinearConstraint(wp[p] - hi * Tp[p] - a * vp[p] + hi * a * lam[p] <= 0)
            prog.AddLinearConstraint(wp[p] - lo * Tp[p] - c * vp[p] + lo * c * lam[p] <= 0)
        prog.AddLinearEqualityConstraint(q1[d] - qL[d] - np.sum(wp) - 0.5 * A_G[d] * T2 == 0)
        prog.AddLinearEqualityConstraint(v1[d] - vL[d] - A_G[d] * T == 0)
        vT.append(np.sum(wp))

    def position(s):
        return np.array([qL[d] + s * vT[d] + 0.5 * A_G[d] * s * s * T2 for d in range(2)])
    return T, lam, position


def _flight_clearance(prog, cfg: R1PlanConfig, columns, z_box, position, p_lo, p_td, j
                      ) -> np.ndarray:
    """The flight clearance of flight ``j`` (:mod:`.flight`) at ``s_i = i / (n + 1)``,
    ``i = 0..n+1``, for the CoM ``position(s)`` and the swing foot ``position(s) +
    swing_offset(p_lo, p_td, s)`` (``p_lo``/``p_td`` the foot's offsets from the CoM at
    liftoff and touchdown, affine expressions); returns the binaries, shape
    ``(n + 2, 2, n_columns)``.

    Each point lies in one column of ``columns`` (the convex hull of the column
    disjunction: disaggregated copies, as the cells (4.19h)-(4.19j); ``z_box`` bounds the
    copies' heights) and above its lines, by ``hip_clearance`` (CoM) or ``foot_clearance``
    (foot) at the interior samples and by 0 at liftoff and touchdown, where the stance
    constraints hold the foot on its segment.  Between samples: both ends of the chord
    from ``s_i`` to ``s_i+1`` clear the lines of every column the chord spans (big-M on
    the column binaries), so the chord is above the terrain (each line's half-plane is
    convex); the CoM's arc lies above its chord (``x`` linear, ``z`` concave in time), and
    the foot's leaves it by millimetres (the minimum-jerk blend), which
    ``foot_clearance`` and ``flight_widen`` cover."""
    n, Nc = cfg.flight_samples + 2, len(columns)
    b = prog.NewBinaryVariables(n * 2 * Nc, f"B_fl{j}").reshape(n, 2, Nc)
    z_lo, z_hi = z_box
    x_abs = max(max(abs(c.x_lo), abs(c.x_hi)) for c in columns)
    points = []
    for i in range(n):
        s = i / (n - 1)
        com = position(s)
        foot = com + swing_offset(p_lo, p_td, s, cfg.swing_retraction)[0]
        inner = 0 < i < n - 1
        points.append(((com, cfg.hip_clearance if inner else 0.0),
                       (foot, cfg.foot_clearance if inner else 0.0)))
        for k, (point, margin) in enumerate(points[-1]):
            bk = b[i, k]
            prog.AddLinearEqualityConstraint(np.sum(bk) == 1)
            xz = prog.NewContinuousVariables(Nc, 2, f"p_fl{j}_{i}_{k}")
            for d in range(2):
                prog.AddLinearEqualityConstraint(np.sum(xz[:, d]) - point[d] == 0)
            for c, col in enumerate(columns):
                x, z, bc = xz[c, 0], xz[c, 1], bk[c]
                prog.AddLinearConstraint(col.x_lo * bc - x <= 0)
                prog.AddLinearConstraint(x - col.x_hi * bc <= 0)
                prog.AddLinearConstraint(z_lo * bc - z <= 0)
                prog.AddLinearConstraint(z - z_hi * bc <= 0)
                for a, c0 in col.lines:
                    prog.AddLinearConstraint(a * x + (c0 + margin) * bc - z <= 0)
    # Chords: point i at or left of column c and point i+1 at or right of it (or the other
    # way round) means the chord spans c; then both clear c's lines.
    for i in range(n - 1):
        for k in range(2):
            left = [np.cumsum(b[i + e, k]) for e in (0, 1)]  # at or left of column c
            right = [np.cumsum(b[i + e, k][::-1])[::-1] for e in (0, 1)]
            for c, col in enumerate(columns):
                for a, c0 in col.lines:
                    for e in (0, 1):
                        point, margin = points[i + e][k]
                        big = abs(a) * x_abs + abs(c0) + margin - z_lo
                        for spans in (left[0][c] + right[1][c], right[0][c] + left[1][c]):
                            prog.AddLinearConstraint(
                                a * point[0] + c0 + margin - point[1] - big * (2 - spans) <= 0)
    return b


def air_times(cfg: R1PlanConfig) -> np.ndarray:
    """The aerial-time grid of the ``"discrete"`` flight model (s)."""
    n = int(np.floor((cfg.t_air[1] - cfg.t_air[0]) / cfg.t_air_step + 1e-9))
    return cfg.t_air[0] + cfg.t_air_step * np.arange(n + 1)


def _flight_discrete(prog, cfg: R1PlanConfig, qL, vL, q1, v1, j):
    """(4.5) exactly, with ``T = sum_k tau_k lam_k`` on a grid: ``v = sum_k v_k``,
    ``lam_k lo <= v_k <= lam_k hi``, ``v T = sum_k tau_k v_k``, ``T^2 = sum_k tau_k^2 lam_k``
    (all linear, the convex hull of the disjunction over the grid)."""
    taus = air_times(cfg)
    lam = prog.NewBinaryVariables(taus.size, f"B_mc{j}")
    prog.AddLinearEqualityConstraint(np.sum(lam) == 1)
    T = taus @ lam
    ranges = (cfg.vx_range, cfg.vz_range)
    vT = []
    for d in range(2):
        lo, hi = ranges[d]
        vk = prog.NewContinuousVariables(taus.size, f"v_k{j}_{d}")
        prog.AddLinearEqualityConstraint(np.sum(vk) - vL[d] == 0)
        for k in range(taus.size):
            prog.AddLinearConstraint(lo * lam[k] - vk[k] <= 0)
            prog.AddLinearConstraint(vk[k] - hi * lam[k] <= 0)
        prog.AddLinearEqualityConstraint(q1[d] - qL[d] - taus @ vk
                                         - 0.5 * A_G[d] * ((taus**2) @ lam) == 0)
        prog.AddLinearEqualityConstraint(v1[d] - vL[d] - A_G[d] * T == 0)
        vT.append(taus @ vk)
    T2 = (taus**2) @ lam

    def position(s):
        return np.array([qL[d] + s * vT[d] + 0.5 * A_G[d] * s * s * T2 for d in range(2)])
    return T, lam, position


def _values(result: solvers.MipResult, arr) -> np.ndarray:
    """Values of variables, expressions or constants (any array shape) in a MIP solution."""
    a = np.asarray(arr, dtype=object)
    out = np.empty(a.shape, dtype=float)
    for idx, e in np.ndenumerate(a):
        if isinstance(e, Variable):
            out[idx] = result.value(np.array([e]))[0]
        elif isinstance(e, Expression):
            env = {v: float(result.value(np.array([v]))[0]) for v in e.GetVariables()}
            out[idx] = e.Evaluate(env)
        else:
            out[idx] = float(e)
    return out


def _to_plan(rp: R1Program, get) -> JumpPlan:
    cfg = rp.config
    stances, t = [], 0.0
    for j in range(cfg.n_jumps + 1):
        q0 = get(rp.q0[j]) if j > 0 else rp.start
        v0 = get(rp.v0[j]) if j > 0 else np.zeros(2)
        foot = get(rp.foot[j]) if j > 0 else rp.start_foot
        if j > 0:
            t += float(np.atleast_1d(get(rp.t_air[j - 1]))[0])
        stances.append(StancePhase(t, rp.durations[j], foot, get(rp.alpha_u[j]), q0, v0))
        t += rp.durations[j]
    return JumpPlan(cfg.params.total_mass, stances, 0.0)


def verify_plan(plan: JumpPlan, terrain: Terrain, config: R1PlanConfig,
                samples_per_stance: int = 50) -> dict:
    """Checks a plan against the *true* constraints (not the relaxations).

    At the ``N_t`` nodes and at ``samples_per_stance`` points per stance: joint torques
    ``-J(q)^T u`` with the exact Jacobian from IK (4.11) (max |tau_i| and max 2-norm), the
    friction cone (4.20) of the foothold's segment, the C-space (4.4); footholds on their
    segments (4.7); flight continuity (4.5); the final CoM in the goal; the smallest
    height of the CoM and of the swing foot above the terrain in flight
    (:func:`flight_clearances`, negative: inside the terrain); ``joint_speed``: the peak
    stance joint speed against the motors' limit
    (:func:`~panther_drake.planning.joint_speed.r1_plan_speed_check`).
    """
    from panther_drake.planning.joint_speed import r1_plan_speed_check

    par = config.params
    out = {"continuity_error": plan.continuity_error()}
    tau_nodes, tau_all, fric, cs_ok, foot_err = [], [], [], True, 0.0
    for s in plan.stances:
        seg_i = terrain.segment_index(s.foot[0])
        if seg_i is None:
            foot_err = np.inf
            continue
        seg = terrain.segments[seg_i]
        foot_err = max(foot_err, abs(s.foot[1] - float(seg.height(s.foot[0]))))
        for n, key in ((config.n_nodes, "node"), (samples_per_stance, "dense")):
            tl = np.linspace(0.0, s.duration, n)
            q, _ = s.state(tl, plan.mass)
            u = s.grf(tl)
            ql = q - s.foot
            inside = in_cspace(ql, config.cspace, tol=1e-6)
            if key == "node":
                cs_ok = cs_ok and bool(np.all(inside))
            qr = np.linalg.norm(ql, axis=1)
            valid = qr < par.reach - 1e-9
            tq = np.full((n, 2), np.inf)
            tq[valid] = joint_torques(ql[valid], u[valid], par)
            (tau_nodes if key == "node" else tau_all).append(tq)
            un, ut = u @ seg.normal, u @ seg.tangent
            fric.append(float(np.max(np.abs(ut) - seg.mu * un)))
    tn, ta = np.vstack(tau_nodes), np.vstack(tau_all)
    final_q, final_v = plan.stances[-1].liftoff_state(plan.mass)
    com_clear, foot_clear = flight_clearances(plan, terrain, config.swing_retraction)
    out.update({
        "max_abs_torque_nodes": float(np.max(np.abs(tn))),
        "max_torque_norm_nodes": float(np.max(np.linalg.norm(tn, axis=1))),
        "max_abs_torque_dense": float(np.max(np.abs(ta))),
        "torque_limit": par.torque_limit,
        "friction_violation_max": float(max(fric)),
        "nodes_in_cspace": bool(cs_ok),
        "foothold_error_m": float(foot_err),
        "final_com": final_q.tolist(),
        "final_velocity": final_v.tolist(),
        "final_in_goal": bool(terrain.in_goal(final_q, tol=1e-5)),
        "flight_com_clearance_min": com_clear,
        "flight_foot_clearance_min": foot_clear,
        "footholds": [s.foot.tolist() for s in plan.stances],
        "foothold_segments": [terrain.segments[i].name if (i := terrain.segment_index(
            s.foot[0])) is not None else None for s in plan.stances],
        "joint_speed": r1_plan_speed_check(plan, par),
    })
    return out


def flight_clearances(plan: JumpPlan, terrain: Terrain, retraction: float = SWING_RETRACTION,
                      samples: int = 200) -> tuple[float, float]:
    """Smallest height (m) of the CoM and of the swing foot (:func:`.flight.swing_offset`
    with ``retraction``) above ``terrain`` (:meth:`~panther_drake.planning.terrain.Terrain.
    height`; nothing over gaps and outside) over every flight of ``plan``, at ``samples``
    points per flight (ends excluded, where the foot is on its foothold); ``inf`` for a
    plan without flights or flights only over gaps.  Negative: inside the terrain."""

    def height_above(P):
        h = terrain.height(P[:, 0])
        return np.where(np.isnan(h), np.inf, P[:, 1] - h)

    com_min = foot_min = np.inf
    for a, b, T in zip(plan.stances[:-1], plan.stances[1:], plan.flight_times(), strict=True):
        if T <= 0:
            continue
        q_lo, v_lo = a.liftoff_state(plan.mass)
        p_lo, p_td = a.foot - q_lo, b.foot - b.com_touchdown
        s = np.linspace(0.0, 1.0, samples + 2)[1:-1]
        com = q_lo + np.outer(s * T, v_lo) + 0.5 * np.outer((s * T) ** 2, A_G)
        foot = com + np.array([swing_offset(p_lo, p_td, si, retraction)[0] for si in s])
        com_min = min(com_min, float(height_above(com).min()))
        foot_min = min(foot_min, float(height_above(foot).min()))
    return com_min, foot_min


def branch_priorities(rp: R1Program, order: tuple[str, ...] = ("b_fp", "b_mc", "b_cs")
                      ) -> dict[int, int]:
    """SCIP branching priorities ``{variable id: priority}``: the binaries named in
    ``order`` first to last (footholds, then aerial times, then cells by default), so
    that the search fixes the contact sequence before the C-space cells."""
    out = {}
    for rank, name in enumerate(order):
        for arr in getattr(rp, name):
            for v in np.asarray(arr, dtype=object).reshape(-1):
                if isinstance(v, Variable):
                    out[v.get_id()] = len(order) - rank
    return out


def plan_r1(terrain: Terrain, config: R1PlanConfig | None = None, solver: str = "auto",
            time_limit: float = 60.0, rel_gap: float = 1e-4, polish: bool = True,
            scip: solvers.ScipOptions | None = None, prioritize: bool = False,
            clock: str = "cpu", speed_replan: bool = True
            ) -> tuple[JumpPlan | None, R1PlanResult]:
    """Solves the MIQCP (4.19) on ``terrain``; returns ``(plan or None, result)``.

    ``scip`` tunes the SCIP back end; ``prioritize`` adds :func:`branch_priorities`.
    ``plan`` is None when the solver proves infeasibility (``result.mip.certificate``) or
    finds no incumbent in ``time_limit`` seconds (``clock``: of CPU time, or ``"wall"``,
    :func:`~panther_drake.planning.solvers.solve_mip`).  ``plan.info`` holds the solver report,
    program size, polish outcome and :func:`verify_plan` numbers.

    ``speed_replan``: when the plan's post-check (:func:`verify_plan`'s ``joint_speed``)
    finds a joint above the motors' speed limit and ``config.joint_speed_limit`` is off,
    solve again with it on in the time left; the result is the second solve's, with the
    first's outcome in ``result.first_solve`` (the second may also be too fast between
    its nodes, or find no plan).
    """
    cfg = config or R1PlanConfig()
    plan, res = _plan_r1_once(terrain, cfg, solver, time_limit, rel_gap, polish, scip,
                              prioritize, clock)
    speed = (res.verification or {}).get("joint_speed")
    if (plan is None or not speed_replan or cfg.joint_speed_limit
            or speed["within_speed_limit"]):
        return plan, res
    used = res.mip.cpu_s if clock == "cpu" and res.mip.cpu_s is not None else res.mip.time_s
    first = {"mip": res.mip.report(), "joint_speed": speed,
             "objective": res.mip.objective}
    if time_limit - used < 1.0:
        res.first_solve = {**first, "replan": "no time left"}
        return plan, res
    plan2, res2 = _plan_r1_once(terrain, cfg.replace(joint_speed_limit=True), solver,
                                time_limit - used, rel_gap, polish, scip, prioritize, clock)
    res2.first_solve = first
    if plan2 is not None:
        plan2.info["first_solve"] = first
    return plan2, res2


def _plan_r1_once(terrain: Terrain, cfg: R1PlanConfig, solver: str, time_limit: float,
                  rel_gap: float, polish: bool, scip: solvers.ScipOptions | None,
                  prioritize: bool, clock: str) -> tuple[JumpPlan | None, R1PlanResult]:
    rp = build_program(terrain, cfg)
    if prioritize:
        scip = dataclasses.replace(scip or solvers.ScipOptions(),
                                   priorities=branch_priorities(rp))
    inc = None
    if cfg.incumbent != "off" and solvers.resolve_solver(solver, rp.prog) == "scip":
        from panther_drake.planning.micp import r1_incumbent

        inc = r1_incumbent.warm_start(rp, cfg.incumbent, cfg.incumbent_stage_limit)
        scip = r1_incumbent.scip_start(rp, inc, scip)
        time_limit = max(time_limit - inc.cpu_s, 1.0)
    mip = solvers.solve_mip(rp.prog, solver, time_limit, rel_gap, scip=scip, clock=clock)
    stats = rp.stats()
    if inc is not None:
        stats["incumbent"] = inc.report()
    if not mip.has_solution:
        return None, R1PlanResult(mip.status, mip, None, stats)

    def get(a):
        return _values(mip, a)

    plan = _to_plan(rp, get)
    polished, msg = False, "not attempted"
    if cfg.flight_model == "discrete":
        msg = "not needed: the discrete flight model is exact"
    elif polish:
        plan, polished, msg = _polish(rp, get, plan)
    verification = verify_plan(plan, terrain, cfg)
    out = R1PlanResult(mip.status, mip, plan, stats, polished, msg, verification)
    plan.info = {"planner": "micp_r1", "terrain": terrain.name, "config": {
        "n_jumps": cfg.n_jumps, "formulation": cfg.formulation, "objective": cfg.objective,
        "n_cells": len(rp.ellipsoids.cells), "n_nodes": cfg.n_nodes,
        "bezier_order": cfg.bezier_order, "torque_polygon": cfg.torque_polygon,
        "joint_speed_limit": cfg.joint_speed_limit, "speed_bound": cfg.speed_bound},
        **out.report()}
    return plan, out


def _polish(rp: R1Program, get, plan: JumpPlan) -> tuple[JumpPlan, bool, str]:
    """Fixes the binaries of the MIP solution and re-solves with the exact flight
    kinematics (4.5) as nonlinear equalities (SNOPT, else IPOPT), initialised from the MIP
    solution.  Returns the polished plan (or the MIP plan if the NLP fails)."""
    fixed = {"b_fp": [np.round(get(b)) for b in rp.b_fp],
             "b_cs": [np.round(get(b)) for b in rp.b_cs],
             "b_mc": [np.round(get(b)) for b in rp.b_mc]}
    try:
        rp2 = build_program(rp.terrain, rp.config, fixed=fixed, ellipsoids=rp.ellipsoids)
    except ValueError as e:
        return plan, False, f"polish skipped: {e}"
    prog = rp2.prog
    guess = np.zeros(prog.num_vars())
    for a, b in ((rp2.alpha_u, rp.alpha_u), (rp2.q0[1:], rp.q0[1:]), (rp2.v0[1:], rp.v0[1:]),
                 (rp2.foot[1:], rp.foot[1:])):
        for x2, x1 in zip(a, b, strict=True):
            prog.SetDecisionVariableValueInVector(x2, get(x1), guess)
    for T2, T1 in zip(rp2.t_air, rp.t_air, strict=True):
        prog.SetDecisionVariableValueInVector(np.array([T2]), np.atleast_1d(get(np.array([T1]))),
                                              guess)
    for solver in (SnoptSolver(), IpoptSolver()):
        if not solver.available():
            continue
        res = solver.Solve(prog, guess)
        if res.is_success():
            name = solver.solver_id().name()
            return (_to_plan(rp2, lambda a, r=res: _drake_values(r, a)), True,
                    f"exact flight kinematics with the MIP's binaries fixed: {name} solved")
    return plan, False, f"polish failed ({res.get_solution_result()}); MIP values kept"


def _drake_values(res, a) -> np.ndarray:
    """Values of variables, expressions or constants (any shape) in a Drake result."""
    arr = np.asarray(a, dtype=object)
    out = np.empty(arr.shape, dtype=float)
    for idx, e in np.ndenumerate(arr):
        if isinstance(e, Variable):
            out[idx] = res.GetSolution(e)
        elif isinstance(e, Expression):
            out[idx] = res.GetSolution(e).Evaluate()
        else:
            out[idx] = float(e)
    return out
