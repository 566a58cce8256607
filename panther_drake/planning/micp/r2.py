"""The MICP (4.28)-(4.31) for R2: jumps over flat-topped terrain with wrench polytopes.

Decision variables (4.30) per stance ``j``: the wrench's Bezier coefficients ``alpha_u``
(M+1, 3) (N, N, N m; Table 4.1's ``u = [F_x, F_z, tau_y]``), the touchdown state ``q0, v0``
(``[x, z, theta]``, m and rad), the foothold configuration ``p_fp = [x_fp, z_fp]`` (the
feet at ``x_fp +- L/2``, Assumption 1); per flight the aerial time ``T_air``; binaries
``B^fp`` (the segment of each foothold, (4.6)-(4.8)), ``B^cs`` (the cell of each node,
(4.28)-(4.29)) and ``B^mc`` (the aerial time's grid point, Section 4.2.4).

Stances: ``N_j`` take-off stances (the first starts at rest on the terrain's start) and,
by default, a landing stance that ends at rest with the CoM in the goal region (chosen:
the thesis plans up to the last touchdown, ``landing=False`` here, which puts that
touchdown in the goal).  Each stance has a fixed duration and ``N_t`` nodes (endpoints
included) at which (4.31i)-(4.31j) hold: the local configuration ``q(t_i) - q_fp`` in the
chosen cell (4.22) and the wrench in that cell's polytope (4.27).  The wrench is zero at
every lift-off and touchdown (as the coefficients of Table 4.2 end) and the weight at the
start and the end.

Constraints: the Bezier maps (4.3)/(A.1) of the reduced model (4.2) (4.31b); start and
goal (4.31c)-(4.31d); the flights (4.5) (4.31e), exact: the aerial time on a grid chosen
by binaries and the take-off velocity disaggregated over it (:mod:`.mip_tools`); the
footholds (4.31f)-(4.31g) in convex-hull form (both feet on one flat segment, inside its
ends by ``foothold_margin``); the cells (4.31h)-(4.31j), by big-M as the thesis
(``formulation="bigm"``) or as the convex hull of the disjunction (``"hull"``, default:
disaggregated copies of the node's configuration and wrench per cell).  No friction cone:
it is in the FWPs (Section 4.4.4).

Objective (4.31a): ``goal_l1`` (default; the L1 distance of the final CoM to the goal
region's centre plus ``pitch_weight`` times the final pitch, a MILP), ``goal_l2`` (its
square, the thesis' MIQP) or ``feasibility``.

:func:`plan_r2` solves it and returns an :class:`~.r2_plan.R2Plan`; :func:`verify_plan`
checks the plan against the true constraints at every node (the forces of the legs in
contact by an LP with the true Jacobians, the joint torques, the regions).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Variable

from panther_drake.math.bezier import bernstein_basis, integration_operator
from panther_drake.planning import solvers
from panther_drake.planning.micp import fwp
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.mip_tools import (
    add_rows,
    air_times,
    discrete_flight,
    equate,
    less_equal,
    values,
)
from panther_drake.planning.micp.r2_cspace import DS, REGIONS, R2CSpaceConfig
from panther_drake.planning.micp.r2_plan import A_G3, R2Plan, R2StancePhase
from panther_drake.planning.plan import GRAVITY
from panther_drake.planning.terrain import Terrain, TerrainError

FORMULATIONS = ("bigm", "hull")
OBJECTIVES = ("goal_l1", "goal_l2", "feasibility")

#: Table 4.2: the Bezier coefficients of the wrench of the two platform jumps (N, N, N m).
TABLE_4_2: dict[str, np.ndarray] = {
    "forward": np.array([[0.0, -7.6, 33.8, -33.7, 90.1, 0.0],  # alpha_fx
                         [25.1, -69.0, 152.0, -50.0, 262.7, 0.0],  # alpha_fz
                         [0.0, 5.5, -25.3, 25.5, -5.8, 0.0]]).T,  # alpha_tau_y
    "backward": np.array([[0.0, 198.4, -404.8, 296.7, -135.5, 0.0],
                          [25.1, -171.9, 631.8, -786.8, 623.5, 0.0],
                          [0.0, 44.5, -79.4, 48.2, -14.5, 0.0]]).T,
}


@dataclass(frozen=True)
class R2PlanConfig:
    """Settings of the MICP (chosen values unless cited)."""

    n_jumps: int = 1
    #: Order M of the wrench's Bezier polynomial: 5, the six coefficients of Table 4.2.
    bezier_order: int = 5
    #: Nodes N_t per stance (endpoints included).
    n_nodes: int = 7
    #: Fixed stance durations (s): the take-off stances and the landing stance.
    stance_time: float = 0.40
    landing_time: float = 0.40
    #: Plan a landing stance that ends at rest in the goal (chosen); False: the thesis'
    #: program, whose last touchdown is in the goal (its local configuration in the convex
    #: hull of the double-stance cells).
    landing: bool = True
    #: The landing stance's configuration stays in this box of local configurations
    #: ``(lo, hi)`` (m, m, rad) inside ``Omega_ds`` and its wrench in the box's one polytope
    #: (:func:`fwp.box_polytope`): no cell binaries (chosen); None: cells as the take-off
    #: stances.
    landing_box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = (
        (-0.03, 0.15, -0.10), (0.06, 0.20, 0.10))
    #: Nodes of a landing stance in the box (no binaries, so more of them are cheap).
    landing_nodes: int = 9
    #: Aerial time range and grid step (s) of the exact flight model.
    t_air: tuple[float, float] = (0.10, 0.60)
    t_air_step: float = 0.05
    #: Take-off velocity ranges of the flight model: x, z (m/s) and pitch rate (rad/s).
    v_range: tuple[tuple[float, float], ...] = ((-3.0, 3.0), (-2.0, 4.0), (-15.0, 15.0))
    formulation: str = "hull"
    objective: str = "goal_l1"
    #: Weight of the final pitch in the objective (m/rad).
    pitch_weight: float = 0.1
    #: The final pitch's bound (rad): part of the goal set Q_g (4.31d).
    goal_pitch: float = 0.2
    #: Feet stay this far inside their segment's ends (m): room for a foot to pass an
    #: edge before touchdown.
    foothold_margin: float = 0.05
    #: The stance regions the program may use (Section 4.4.5: the platform jumps are
    #: "constrained within the double stance region").
    regions: tuple[str, ...] = ("ds", "fs", "bs")
    #: The representative polytopes (4.26): sampling and shrink (:func:`fwp.cell_polytopes`).
    fwp_samples: str = "dense"
    fwp_shrink: int = 40
    #: Friction coefficient of the FFPs (4.23b); None: the terrain's smallest.
    mu: float | None = None
    #: The total force's friction cone ``|F_x| <= mu F_z`` at this many instants per
    #: stance (chosen; 0: none): the sum of the feet's forces is in the cone at every
    #: configuration, so this holds the wrench's force in it between the nodes too,
    #: without binaries.
    cone_samples: int = 21
    #: Fraction of Table 2.1's joint torque limit the cells' polytopes allow at the nodes
    #: (chosen): with only ``n_nodes`` nodes the Bezier wrench between them exceeds what
    #: the nodes allow (about 10 % at 5 nodes, ``benchmarks/README.md``); every polytope
    #: scales exactly with the limit (the FFP (4.23) is homogeneous in ``tau_max``).
    torque_margin: float = 0.9
    cspace: R2CSpaceConfig = field(default_factory=R2CSpaceConfig)
    #: The motors in the program (chosen; (4.31) has none): at every node the joint
    #: speeds of the legs in contact ``q_dot = K(q) v`` (:func:`cell_speed_rows`: the rows
    #: of ``K`` over the node's cell, as R1's cone per cell) stay within ``speed_margin``
    #: times the speed limit (Table 2.1, max. HIP/KNEE speed).  With
    #: ``torque_speed_line`` the node's wrench and speed share the DC motors' line: the
    #: wrench in ``s`` times the cell's polytope and the speeds within ``1 - s`` of the
    #: limit, ``s`` in [0, 1] a variable per node, so ``|tau| / tau_max + |q_dot| /
    #: w_max <= 1`` at every joint (linear in the hull form).  Off: the thesis' program,
    #: and :func:`plan_r2` re-plans with it on (the line as set) when the plan's
    #: post-check finds a joint too fast.
    joint_speed_limit: bool = False
    #: Fraction of the speed limit the nodes may use (chosen, R1's: between the nodes the
    #: dense post-check may still find the speed above the nodes').
    speed_margin: float = 0.9
    #: Off by default (the speeds alone, as R1's): the backward platform jump within the
    #: line at 0.9 of the speed limit is proven infeasible (README, the motors' speed).
    torque_speed_line: bool = False

    def __post_init__(self) -> None:
        for name in ("n_jumps", "bezier_order", "n_nodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < (0 if name == "n_jumps" else 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.n_jumps == 0 and not self.landing:
            raise ValueError("n_jumps must be >= 1 without a landing stance")
        if self.n_nodes < 2:
            raise ValueError(f"n_nodes must be >= 2, got {self.n_nodes}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, got "
                             f"{self.formulation!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if not (self.stance_time > 0 and self.landing_time > 0):
            raise ValueError("stance_time and landing_time must be positive")
        lo, hi = self.t_air
        if not 0 < lo < hi or not self.t_air_step > 0:
            raise ValueError(f"t_air must be 0 < lo < hi and t_air_step > 0, got "
                             f"{self.t_air}, {self.t_air_step}")
        if len(self.v_range) != 3 or not all(a < b for a, b in self.v_range):
            raise ValueError(f"v_range must be three (lo, hi) with lo < hi, got {self.v_range}")
        if not self.regions or any(r not in REGIONS for r in self.regions) \
                or "ds" not in self.regions:
            raise ValueError(f"regions must include 'ds' and be among {REGIONS}, got "
                             f"{self.regions}")
        if self.mu is not None and not self.mu > 0:
            raise ValueError(f"mu must be positive, got {self.mu}")
        if isinstance(self.cone_samples, bool) or int(self.cone_samples) != self.cone_samples \
                or self.cone_samples < 0:
            raise ValueError(f"cone_samples must be a non-negative integer, got "
                             f"{self.cone_samples!r}")
        if not 0.0 < self.torque_margin <= 1.0:
            raise ValueError(f"torque_margin must be in (0, 1], got {self.torque_margin}")
        if not (self.goal_pitch > 0 and self.pitch_weight >= 0 and self.foothold_margin >= 0):
            raise ValueError("goal_pitch > 0, pitch_weight >= 0, foothold_margin >= 0 needed")
        if not 0 < self.speed_margin <= 1:
            raise ValueError(f"speed_margin must be in (0, 1], got {self.speed_margin}")
        if self.joint_speed_limit and self.formulation != "hull":
            raise ValueError("joint_speed_limit needs formulation='hull'")

    def replace(self, **changes) -> R2PlanConfig:
        return dataclasses.replace(self, **changes)

    @property
    def params(self):
        return self.cspace.params

    @property
    def inertia(self) -> np.ndarray:
        """``diag(D)`` of (4.2), Table 4.1: ``[m, m, I_theta]``."""
        p = self.params
        return np.array([p.total_mass, p.total_mass, p.pitch_inertia])

    @property
    def n_stances(self) -> int:
        return self.n_jumps + (1 if self.landing else 0)


@dataclass(frozen=True)
class R2Start:
    """A given state to plan from: the configuration ``q`` and velocity ``v`` (3,) of the
    first stance's start and its foothold configuration ``[x_fp, z_fp]``.  At rest the
    first wrench is the weight, else (a touchdown) zero."""

    q: tuple[float, float, float]
    v: tuple[float, float, float] = (0.0, 0.0, 0.0)
    foothold: tuple[float, float] = (0.0, 0.0)

    @property
    def at_rest(self) -> bool:
        return not np.any(np.asarray(self.v) != 0.0)


@dataclass
class R2Program:
    """The built MICP and handles to its variables."""

    prog: MathematicalProgram
    config: R2PlanConfig
    terrain: Terrain
    polys: fwp.CellPolytopes
    #: Indices (into ``polys.cells``) of the cells the program uses.
    cell_index: np.ndarray
    alpha_u: list[np.ndarray]
    q0: list[np.ndarray]
    v0: list[np.ndarray]
    foothold: list[np.ndarray]
    t_air: list
    b_fp: list[np.ndarray]
    b_cs: list[np.ndarray]
    b_mc: list[np.ndarray]
    durations: list[float]
    #: Without a landing stance: the final touchdown's state and foothold.
    final_q: np.ndarray | None = None
    final_v: np.ndarray | None = None
    final_foothold: np.ndarray | None = None
    build_time_s: float = 0.0

    def stats(self) -> dict:
        p = self.prog
        binaries = sum(int(np.size(b)) for b in self.b_fp + self.b_cs + self.b_mc)
        return {"variables": p.num_vars(), "binaries": binaries,
                "continuous": p.num_vars() - binaries,
                "linear_constraints": sum(b.evaluator().num_constraints() for b in
                                          list(p.linear_constraints())
                                          + list(p.linear_equality_constraints())),
                "cells": len(self.cell_index), "build_time_s": self.build_time_s}


@dataclass
class R2PlanResult:
    """What :func:`plan_r2` returns besides the plan."""

    status: str
    mip: solvers.MipResult
    plan: R2Plan | None
    program_stats: dict
    verification: dict | None = None
    #: When :func:`plan_r2` re-planned for the motors (``joint_speed_limit``): the first
    #: solve's solver report, objective and ``joint_speed`` check.
    first_solve: dict | None = None

    @property
    def feasible(self) -> bool:
        return self.plan is not None

    def report(self) -> dict:
        return {"status": self.status, "solver": self.mip.report(),
                "program": self.program_stats, "verification": self.verification}


def _friction(terrain: Terrain, cfg: R2PlanConfig) -> float:
    return float(cfg.mu if cfg.mu is not None else min(s.mu for s in terrain.segments))


def check_terrain(terrain: Terrain, cfg: R2PlanConfig) -> Terrain:
    """Validates ``terrain`` for R2: flat segments, a goal, a start over a segment long
    enough for both feet.

    Raises:
        TerrainError: naming the problem.
    """
    terrain = terrain.validate()
    for s in terrain.segments:
        if abs(s.z_hi - s.z_lo) > 1e-9:
            raise TerrainError(f"terrain {terrain.name!r}: segment {s.name!r} is sloped; the "
                               f"R2 planner takes flat segments (Assumption 1 on level "
                               f"ground)")
    if terrain.goal is None:
        raise TerrainError(f"terrain {terrain.name!r} has no goal region")
    if terrain.start is None:
        raise TerrainError(f"terrain {terrain.name!r} has no start position")
    if min(s.mu for s in terrain.segments) <= 0 and cfg.mu is None:
        raise TerrainError(f"terrain {terrain.name!r}: R2 needs friction (mu > 0)")
    x0 = float(terrain.start[0])
    i = terrain.segment_index(x0)
    half = cfg.cspace.stance_width / 2
    if i is None or not (terrain.segments[i].x_lo <= x0 - half
                         and x0 + half <= terrain.segments[i].x_hi):
        raise TerrainError(f"terrain {terrain.name!r}: both feet of the start (x = {x0} +- "
                           f"{half} m) must stand on one segment")
    return terrain


def _maps(M: int, T: float, n_nodes: int):
    A1, B1 = integration_operator(M, T)  # acceleration (M+1) -> velocity (M+2)
    A2, B2 = integration_operator(M + 1, T)  # velocity (M+2) -> configuration (M+3)
    s = np.linspace(0.0, 1.0, n_nodes)
    return A1, B1, A2, B2, bernstein_basis(M, s), bernstein_basis(M + 2, s)


def build_program(terrain: Terrain, config: R2PlanConfig | None = None,
                  polys: fwp.CellPolytopes | None = None, start: R2Start | None = None
                  ) -> R2Program:
    """Builds the MICP (4.31) for ``terrain`` (see the module docstring).  ``polys``: the
    cells and polytopes of ``config`` if already computed (else from the cache);
    ``start``: the state to plan from (default: at rest on ``terrain.start``)."""
    with np.errstate(invalid="ignore"):  # numpy on object arrays (drake#17898)
        return _build(terrain, config or R2PlanConfig(), polys, start)


def _build(terrain: Terrain, cfg: R2PlanConfig, polys: fwp.CellPolytopes | None,
           start: R2Start | None) -> R2Program:
    t_start = time.perf_counter()
    terrain = check_terrain(terrain, cfg)
    mu = _friction(terrain, cfg)
    if polys is None:
        polys = fwp.cell_polytopes(cfg.cspace, mu, cfg.fwp_samples, cfg.fwp_shrink)
    if polys.config != cfg.cspace or abs(polys.mu - mu) > 1e-12:
        raise ValueError("build_program: the polytopes are of another C-space or friction")
    inertia = cfg.inertia
    m = cfg.params.total_mass
    weight = np.array([0.0, m * GRAVITY, 0.0])
    allowed = [REGIONS.index(r) for r in cfg.regions]
    cell_index = np.array([k for k, c in enumerate(polys.cells) if c.region in allowed])
    cells = [polys.cells[k] for k in cell_index]
    PA = [polys.A[k] for k in cell_index]
    Pb = [cfg.torque_margin * polys.b[k] for k in cell_index]  # b >= 0: scales about 0
    Nd, M, Nt = len(cells), cfg.bezier_order, cfg.n_nodes
    half = cfg.cspace.stance_width / 2
    qlb, qub = np.array(cfg.cspace.q_lb), np.array(cfg.cspace.q_ub)
    ubox = cfg.torque_margin * polys.wrench_bound()
    # Segments both feet fit on, with their foothold-configuration x-ranges (4.7).
    segs = [(s, s.x_lo + half + cfg.foothold_margin, s.x_hi - half - cfg.foothold_margin)
            for s in terrain.segments]
    segs = [(s, lo, hi) for s, lo, hi in segs if lo <= hi]
    if not segs:
        raise TerrainError(f"terrain {terrain.name!r}: no segment is long enough for both "
                           f"feet ({2 * half + 2 * cfg.foothold_margin:.3f} m)")
    if start is None:
        x0 = float(terrain.start[0])
        seg0 = terrain.segments[terrain.segment_index(x0)]
        start = R2Start((x0, float(terrain.start[1]), 0.0), foothold=(x0, seg0.z_lo))
    start_foot = np.array(start.foothold, dtype=float)
    start_q, start_v = np.array(start.q, dtype=float), np.array(start.v, dtype=float)
    local0 = start_q - np.array([*start_foot, 0.0])
    if not any(c.contains(local0, 1e-9) for c in cells):
        raise TerrainError(f"terrain {terrain.name!r}: the start (local configuration "
                           f"{np.round(local0, 3).tolist()}) is in no cell")

    prog = MathematicalProgram()
    x_lo, x_hi = terrain.x_range
    z_lo = min(s.z_lo for s in terrain.segments)
    z_hi = max(s.z_lo for s in terrain.segments)
    taus = air_times(cfg.t_air, cfg.t_air_step)
    # Big-M constants, valid over the boxes of the node's configuration and wrench.
    qcorners = np.array(np.meshgrid(*zip(qlb, qub, strict=True))).reshape(3, -1).T
    ucorners = np.array(np.meshgrid(*zip(-ubox, ubox, strict=True))).reshape(3, -1).T

    out = {k: [] for k in ("alpha_u", "q0", "v0", "foothold", "t_air", "b_fp", "b_cs",
                           "b_mc", "durations")}
    lift_q = lift_v = None
    n_st = cfg.n_stances
    aq = av = au = None
    box = None
    if cfg.landing and cfg.landing_box is not None:
        box = fwp.box_polytope(cfg.cspace, polys.mu, *cfg.landing_box)
    speed_rows = box_rows = None
    w_speed = cfg.speed_margin * cfg.params.speed_limit
    if cfg.joint_speed_limit:
        speed_rows = cell_speed_rows(cells, cfg.cspace)
        if box is not None:
            box_rows = box_speed_rows(box, cfg.cspace)
    for j in range(n_st):
        landing = cfg.landing and j == n_st - 1
        T = cfg.landing_time if landing else cfg.stance_time
        in_box = landing and box is not None
        Nt = cfg.landing_nodes if in_box else cfg.n_nodes
        A1, B1, A2, B2, Bu, Bq = _maps(M, T, Nt)
        au = prog.NewContinuousVariables(M + 1, 3, f"alpha_u{j}")
        for d in range(3):
            prog.AddBoundingBoxConstraint(-4 * ubox[d], 4 * ubox[d], au[:, d])
        if j == 0:
            q0, v0, foot = start_q.astype(object), start_v.astype(object), start_foot
            b_fp = None
        else:
            q0 = prog.NewContinuousVariables(3, f"q_td{j}")
            v0 = prog.NewContinuousVariables(3, f"v_td{j}")
            prog.AddBoundingBoxConstraint([x_lo - 0.5, z_lo, -np.pi], [x_hi + 0.5, z_hi + 1.0,
                                                                        np.pi], q0)
            # Touchdown velocities: the take-off range, the fall below it (g T_max).
            fall = GRAVITY * cfg.t_air[1]
            prog.AddBoundingBoxConstraint([r[0] - fall for r in cfg.v_range],
                                          [r[1] for r in cfg.v_range], v0)
            foot, b_fp = _foothold(prog, segs, j)
        acc = au / inertia[None, :] + A_G3[None, :]  # (4.2)
        av = A1 @ acc + B1 @ v0[None, :]  # (4.3)
        aq = A2 @ av + B2 @ q0[None, :]
        # Wrench at the switches (Table 4.2 starts at the weight and ends at zero).
        equate(prog, au[0], weight if j == 0 and start.at_rest else np.zeros(3))
        if cfg.cone_samples:  # |F_x| <= mu F_z of the total force between the nodes
            Bs = bernstein_basis(M, np.linspace(0.0, 1.0, cfg.cone_samples))
            C = np.array([[1.0, -polys.mu], [-1.0, -polys.mu]])
            # rows: C @ (Bs[i] @ au[:, :2]) <= 0, in the coefficients of au[:, 0:2]
            rows = np.vstack([np.kron(Bs[i], C[r]) for i in range(len(Bs)) for r in range(2)])
            add_rows(prog, rows, np.zeros(len(rows)), au[:, :2].reshape(-1))
        if landing:
            equate(prog, au[-1], weight)
            equate(prog, av[-1], np.zeros(3))
        else:
            equate(prog, au[-1], np.zeros(3))
        # Nodes: configuration relative to the foothold, wrench; cells (4.31h)-(4.31j).
        qn = prog.NewContinuousVariables(Nt, 3, f"q_node{j}")
        un = prog.NewContinuousVariables(Nt, 3, f"u_node{j}")
        qlo, qhi = (box.lo, box.hi) if in_box else (qlb, qub)
        for d in range(3):
            prog.AddBoundingBoxConstraint(qlo[d], qhi[d], qn[:, d])
            prog.AddBoundingBoxConstraint(-ubox[d], ubox[d], un[:, d])
        fp3 = np.array([foot[0], foot[1], 0.0], dtype=object)
        equate(prog, qn, (Bq @ aq) - fp3[None, :])
        equate(prog, un, Bu @ au)
        Bv = bernstein_basis(M + 1, np.linspace(0.0, 1.0, Nt))
        if in_box:  # one polytope for the whole box: no binaries
            b_cs = np.zeros((Nt, 0), dtype=object)
            for i in range(Nt):
                add_rows(prog, box.A, cfg.torque_margin * box.b, un[i])
                if box_rows is not None:
                    _speed_node(prog, cfg, [box_rows], w_speed, Bv[i] @ av, [un[i]],
                                [box.A], [cfg.torque_margin * box.b], None, f"{j}_{i}")
        else:
            b_cs = prog.NewBinaryVariables(Nt, Nd, f"B_cs{j}")
            for i in range(Nt):
                prog.AddLinearEqualityConstraint(np.ones((1, Nd)), [1.0], b_cs[i])  # (4.31h)
                uk = _disjunction(prog, cfg.formulation, cells, PA, Pb, qn[i], un[i],
                                  b_cs[i], qcorners, ucorners, f"{j}_{i}")
                if speed_rows is not None:
                    _speed_node(prog, cfg, speed_rows, w_speed, Bv[i] @ av, uk, PA, Pb,
                                b_cs[i], f"{j}_{i}")
        if j > 0:  # (4.31e): the flight from the previous lift-off
            Tj, b_mc = discrete_flight(prog, taus, cfg.v_range, A_G3, lift_q, lift_v, q0, v0,
                                       str(j - 1))
            out["t_air"].append(Tj)
            out["b_mc"].append(b_mc)
        lift_q, lift_v = aq[-1], av[-1]
        for key, val in (("alpha_u", au), ("q0", q0), ("v0", v0), ("foothold", foot),
                         ("b_cs", b_cs), ("durations", T)):
            out[key].append(val)
        if b_fp is not None:
            out["b_fp"].append(b_fp)
    final_q = final_v = final_foot = None
    if cfg.landing:
        final = aq[-1]
    else:  # the thesis: the last touchdown in the goal, in the double-stance region's hull
        final_q = prog.NewContinuousVariables(3, "q_final")
        final_v = prog.NewContinuousVariables(3, "v_final")
        final_foot, b_fp = _foothold(prog, segs, n_st)
        out["b_fp"].append(b_fp)
        Tj, b_mc = discrete_flight(prog, taus, cfg.v_range, A_G3, lift_q, lift_v, final_q,
                                   final_v, str(n_st - 1))
        out["t_air"].append(Tj)
        out["b_mc"].append(b_mc)
        Ah, bh = polys.region_hull(DS)
        local = final_q - np.array([final_foot[0], final_foot[1], 0.0], dtype=object)
        less_equal(prog, Ah @ local, bh)
        final = final_q
    # (4.31d): the goal region and the final pitch.
    Ag, bg = terrain.goal.halfspaces()
    less_equal(prog, Ag @ final[:2], bg)
    less_equal(prog, np.array([final[2], -final[2]]), cfg.goal_pitch)
    goal_c = terrain.goal.array().mean(axis=0)
    if cfg.objective == "goal_l1":
        e = prog.NewContinuousVariables(3, "goal_err")
        target = np.array([goal_c[0], goal_c[1], 0.0])
        less_equal(prog, final - target - e, 0.0)
        less_equal(prog, target - final - e, 0.0)
        prog.AddLinearCost(np.array([1.0, 1.0, cfg.pitch_weight]), 0.0, e)
    elif cfg.objective == "goal_l2":
        prog.AddQuadraticCost((final[0] - goal_c[0]) ** 2 + (final[1] - goal_c[1]) ** 2
                              + cfg.pitch_weight**2 * final[2] ** 2)
    return R2Program(prog, cfg, terrain, polys, cell_index, out["alpha_u"], out["q0"],
                     out["v0"], out["foothold"], out["t_air"], out["b_fp"], out["b_cs"],
                     out["b_mc"], out["durations"], final_q, final_v, final_foot,
                     time.perf_counter() - t_start)


def _foothold(prog: MathematicalProgram, segs, j: int):
    """(4.31f)-(4.31g) in convex-hull form: ``x_fp = sum_s x_s`` with
    ``lo_s B_s <= x_s <= hi_s B_s``, ``z_fp = sum_s z_s B_s``, ``sum_s B_s = 1``."""
    Ns = len(segs)
    b = prog.NewBinaryVariables(Ns, f"B_fp{j}")
    xs = prog.NewContinuousVariables(Ns, f"x_fp_s{j}")
    prog.AddLinearEqualityConstraint(np.ones((1, Ns)), [1.0], b)  # (4.31f)
    lo = np.array([s[1] for s in segs])
    hi = np.array([s[2] for s in segs])
    z = np.array([s[0].z_lo for s in segs])
    add_rows(prog, np.hstack([-np.eye(Ns), np.diag(lo)]), np.zeros(Ns), np.concatenate([xs, b]))
    add_rows(prog, np.hstack([np.eye(Ns), -np.diag(hi)]), np.zeros(Ns), np.concatenate([xs, b]))
    foot = np.array([np.sum(xs), z @ b], dtype=object)
    return foot, b


def _disjunction(prog, formulation, cells, PA, Pb, q, u, b, qcorners, ucorners, name):
    """(4.31i)-(4.31j) for one node: ``B_k => q in c_k and u in FWP_k``.  Returns the
    wrench's disaggregated copies (Nd, 3) of the hull form (None for big-M)."""
    Nd = len(cells)
    if formulation == "bigm":
        for k, c in enumerate(cells):
            Mq = np.maximum((qcorners @ c.A.T - c.b).max(axis=0), 0.0)
            add_rows(prog, np.hstack([c.A, Mq[:, None]]), c.b + Mq, np.concatenate([q, [b[k]]]))
            Mu = np.maximum((ucorners @ PA[k].T - Pb[k]).max(axis=0), 0.0)
            add_rows(prog, np.hstack([PA[k], Mu[:, None]]), Pb[k] + Mu,
                     np.concatenate([u, [b[k]]]))
        return None
    qk = prog.NewContinuousVariables(Nd, 3, f"q_k{name}")
    uk = prog.NewContinuousVariables(Nd, 3, f"u_k{name}")
    S = np.hstack([np.tile(np.eye(3), Nd), -np.eye(3)])
    add_rows(prog, S, np.zeros(3), np.concatenate([qk.reshape(-1), q]), equality=True)
    add_rows(prog, S, np.zeros(3), np.concatenate([uk.reshape(-1), u]), equality=True)
    for k, c in enumerate(cells):
        add_rows(prog, np.hstack([c.A, -c.b[:, None]]), np.zeros(len(c.b)),
                 np.concatenate([qk[k], [b[k]]]))
        add_rows(prog, np.hstack([PA[k], -Pb[k][:, None]]), np.zeros(len(Pb[k])),
                 np.concatenate([uk[k], [b[k]]]))
    return uk


def _hull_rows(P: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``P`` and ``-P`` (rows in R^3): ``max_p |p . v|``
    over ``P`` is the largest ``r . v`` over them (all of them if the hull is flat)."""
    from scipy.spatial import ConvexHull, QhullError

    Q = np.vstack([P, -P])
    try:
        return Q[ConvexHull(Q).vertices]
    except QhullError:  # flat (e.g. one leg at few samples): every row, still exact
        return Q


def cell_speed_rows(cells: list[cs.Cell], config: R2CSpaceConfig, samples: int = 60,
                    seed: int = 0) -> list[np.ndarray]:
    """Per cell ``c_k``: rows ``R_k`` (n_k, 3) such that the joint speeds (rad/s) of the
    legs in contact of the cell's region stay within ``w`` at the cell's vertices and
    ``samples - 4`` uniform points (chosen: seeded, like R1's
    :func:`~panther_drake.planning.micp.r1.cell_speed_radii`) iff ``R_k v <= w`` for the
    torso velocity ``v = [v_x, v_z, theta_dot]``: the hull vertices of the rows of
    ``+-K(q)`` (:func:`~panther_drake.planning.joint_speed.r2_joint_speed_map`, the feet on
    the local footholds)."""
    from panther_drake.planning.joint_speed import r2_joint_speed_map

    rng = np.random.default_rng(seed)
    out = []
    for cell in cells:
        legs = stance_legs(cell.region)
        P = [r2_joint_speed_map(q, config.footholds(), config.params, legs)
             for q in cell.sample(samples, rng)]
        out.append(_hull_rows(np.vstack(P)))
    return out


def box_speed_rows(box: fwp.BoxPolytope, config: R2CSpaceConfig, samples: int = 60,
                   seed: int = 0) -> np.ndarray:
    """:func:`cell_speed_rows` of the landing box (double stance): its 8 corners and
    ``samples`` uniform points."""
    from panther_drake.planning.joint_speed import r2_joint_speed_map

    rng = np.random.default_rng(seed)
    corners = np.array(np.meshgrid(*zip(box.lo, box.hi, strict=True))).reshape(3, -1).T
    Q = np.vstack([corners, box.lo + (box.hi - box.lo) * rng.random((samples, 3))])
    return _hull_rows(np.vstack([r2_joint_speed_map(q, config.footholds(), config.params,
                                                    (0, 1)) for q in Q]))


def _speed_node(prog: MathematicalProgram, cfg: R2PlanConfig, rows: list[np.ndarray],
                w: float, v, uk, PA, Pb, b, name: str) -> None:
    """The joint-speed limit at one node (:attr:`R2PlanConfig.joint_speed_limit`): the
    torso velocity ``v`` (3 affine expressions) disaggregated over the cells (``b``: the
    node's cell binaries; None: one cell, always chosen) with ``R_k v_k <= w (B_k - s_k)``
    and, with the torque-speed line, the cell's wrench copy ``uk[k]`` in ``s_k`` times its
    polytope ``PA[k] u <= Pb[k]`` (``0 <= s_k <= B_k``; without the line ``s_k = 0``)."""
    line = cfg.torque_speed_line
    if b is None:
        if line:
            s = prog.NewContinuousVariables(1, f"s_line{name}")
            prog.AddBoundingBoxConstraint(0.0, 1.0, s)
            add_rows(prog, np.hstack([PA[0], -Pb[0][:, None]]), np.zeros(len(Pb[0])),
                     np.concatenate([uk[0], s]))
            less_equal(prog, rows[0] @ v + w * s[0], w)
        else:
            less_equal(prog, rows[0] @ v, w)
        return
    Nd = len(rows)
    vk = prog.NewContinuousVariables(Nd, 3, f"v_k{name}")
    equate(prog, vk.sum(axis=0), v)
    # |v_k| <= V B_k (chosen V: twice the flight model's velocity range, which the stance
    # velocities stay within): keeps the copies of cells not chosen at zero where the
    # rows of a single stance (rank 2) leave a direction free.
    V = 2.0 * np.array([max(abs(lo) + GRAVITY * cfg.t_air[1], abs(hi))
                        for lo, hi in cfg.v_range])
    for k in range(Nd):
        for d in range(3):
            add_rows(prog, np.array([[1.0, -V[d]], [-1.0, -V[d]]]), np.zeros(2),
                     np.array([vk[k, d], b[k]]))
        R = rows[k]
        if line:
            s = prog.NewContinuousVariables(1, f"s_line{name}_{k}")
            add_rows(prog, np.array([[-1.0, 0.0], [1.0, -1.0]]), np.zeros(2),
                     np.array([s[0], b[k]]))  # 0 <= s_k <= B_k
            add_rows(prog, np.hstack([PA[k], -Pb[k][:, None]]), np.zeros(len(Pb[k])),
                     np.concatenate([uk[k], s]))
            add_rows(prog, np.hstack([R, np.full((len(R), 1), w), np.full((len(R), 1), -w)]),
                     np.zeros(len(R)), np.concatenate([vk[k], s, [b[k]]]))
        else:
            add_rows(prog, np.hstack([R, np.full((len(R), 1), -w)]), np.zeros(len(R)),
                     np.concatenate([vk[k], [b[k]]]))


def branch_priorities(rp: R2Program, order: tuple[str, ...] = ("b_fp", "b_mc", "b_cs")
                      ) -> dict[int, int]:
    """SCIP branching priorities ``{variable id: priority}``: the footholds first, then
    the aerial times, then the cells."""
    out = {}
    for rank, name in enumerate(order):
        for arr in getattr(rp, name):
            for v in np.asarray(arr, dtype=object).reshape(-1):
                if isinstance(v, Variable):
                    out[v.get_id()] = len(order) - rank
    return out


def _to_plan(rp: R2Program, get) -> R2Plan:
    cfg = rp.config
    stances, t = [], 0.0
    for j in range(cfg.n_stances):
        if j > 0:
            t += float(np.atleast_1d(get(np.array([rp.t_air[j - 1]])))[0])
        if rp.b_cs[j].shape[1] == 0:  # the landing box: double stance, no cell
            idx = np.full(rp.b_cs[j].shape[0], -1)
            regions = np.full(rp.b_cs[j].shape[0], DS)
        else:
            idx = rp.cell_index[np.argmax(get(rp.b_cs[j]), axis=1)]
            regions = np.array([rp.polys.cells[k].region for k in idx])
        stances.append(R2StancePhase(t, rp.durations[j], get(rp.foothold[j]),
                                     get(rp.alpha_u[j]), get(rp.q0[j]), get(rp.v0[j]),
                                     idx, regions))
        t += rp.durations[j]
    plan = R2Plan(cfg.inertia, stances)
    if not cfg.landing:
        T = float(np.atleast_1d(get(np.array([rp.t_air[-1]])))[0])
        plan.info["final_touchdown"] = {"t": t + T, "q": get(rp.final_q).tolist(),
                                        "v": get(rp.final_v).tolist(),
                                        "foothold": get(rp.final_foothold).tolist()}
    return plan


def stance_legs(region: int) -> tuple[int, ...]:
    """The legs in contact in a region (4.21): both, the front (0) or the back (1)."""
    return {0: (0, 1), 1: (0,), 2: (1,)}[int(region)]


def verify_plan(plan: R2Plan, terrain: Terrain, config: R2PlanConfig,
                samples_per_stance: int = 50) -> dict:
    """Checks a plan against the *true* constraints (not the cells' polytopes).

    At the ``N_t`` nodes of every stance and at ``samples_per_stance`` instants per
    stance: the region (4.21) of the local configuration (exact test) and, for the legs
    in contact there, the forces that produce the planned wrench with the smallest largest
    joint torque (:func:`fwp.force_distribution`, true Jacobians by IK): the largest
    ``|tau|`` against the limit, whether the wrench is producible (double stance) and the
    moment mismatch of single stances.  Also: footholds on their segments (4.7), flight
    continuity (4.5), the final state in the goal; ``joint_speed``: the peak stance joint
    speed of the legs in contact against the motors' limit and the largest ratio of the
    joint torques (the forces above) to the torque-speed line
    (:func:`~panther_drake.planning.joint_speed.r2_plan_speed_check`).
    """
    from panther_drake.planning.joint_speed import r2_plan_speed_check

    cs_cfg = config.cspace
    mu = _friction(terrain, config)
    tau_nodes, tau_dense, moment, outside, infeasible = 0.0, 0.0, 0.0, 0, 0
    region_match = True
    for s in plan.stances:
        n_nodes = len(s.node_cells) if s.node_cells.size else config.n_nodes
        for n, key in ((n_nodes, "node"), (samples_per_stance, "dense")):
            tl = np.linspace(0.0, s.duration, n)
            q, _ = s.state(tl, plan.inertia)
            u = s.wrench(tl)
            local = q - np.array([*s.foothold, 0.0])
            reg = cs.stance_region(local, cs_cfg, tol=1e-6)
            if key == "node" and s.node_regions.size:
                region_match &= bool(np.all(reg == s.node_regions))
            for qi, ui, ri in zip(local, u, reg, strict=True):
                if ri == cs.NONE:
                    outside += key == "node"
                    continue
                d = fwp.force_distribution(qi, ui, cs_cfg, mu, stance_legs(ri))
                if not d["feasible"]:
                    infeasible += key == "node"
                    continue
                if key == "node":
                    tau_nodes = max(tau_nodes, d["max_torque"])
                    moment = max(moment, abs(d["moment_error"]))
                else:
                    tau_dense = max(tau_dense, d["max_torque"])
    foot_err = 0.0
    for s in plan.stances:
        half = cs_cfg.stance_width / 2
        ok = False
        for seg in terrain.segments:
            if (seg.x_lo - 1e-9 <= s.foothold[0] - half and s.foothold[0] + half
                    <= seg.x_hi + 1e-9):
                ok = ok or abs(s.foothold[1] - seg.z_lo) < 1e-6
        foot_err = max(foot_err, 0.0 if ok else np.inf)
    if config.landing:
        final_q, final_v = plan.stances[-1].liftoff_state(plan.inertia)
    else:
        ft = plan.info["final_touchdown"]
        final_q, final_v = np.array(ft["q"]), np.array(ft["v"])
    return {
        "max_abs_torque_nodes": tau_nodes, "max_abs_torque_dense": tau_dense,
        "torque_limit": cs_cfg.params.torque_limit,
        "max_moment_error_nodes": moment,
        "nodes_outside_cspace": int(outside), "nodes_wrench_infeasible": int(infeasible),
        "node_regions_match": bool(region_match),
        "continuity_error": plan.continuity_error(),
        "footholds_on_segments": bool(np.isfinite(foot_err)),
        "footholds": [s.foothold.tolist() for s in plan.stances],
        "foothold_segments": [_segment_name(terrain, s.foothold[0]) for s in plan.stances],
        "node_regions": [[REGIONS[r] for r in s.node_regions] for s in plan.stances],
        "final_q": final_q.tolist(), "final_v": final_v.tolist(),
        "final_in_goal": bool(terrain.in_goal(final_q[:2], tol=1e-5)
                              and abs(final_q[2]) <= config.goal_pitch + 1e-6),
        "joint_speed": r2_plan_speed_check(
            plan, cs_cfg.params, lambda ql: legs_in_region(ql, cs_cfg),
            torques=lambda ql, u, legs: fwp.force_distribution(ql, u, cs_cfg, mu, legs)[
                "torques"].reshape(4)),
    }


def legs_in_region(q_local: np.ndarray, config: cs.R2CSpaceConfig) -> tuple[int, ...]:
    """The legs in contact (0 front, 1 back) at the local configuration ``q_local`` (3,)
    (the torso relative to the foothold): :func:`stance_legs` of its region (4.21), none
    outside the C-space."""
    region = int(cs.stance_region(np.asarray(q_local)[None], config, tol=1e-6)[0])
    return () if region == cs.NONE else stance_legs(region)


def _segment_name(terrain: Terrain, x: float) -> str | None:
    i = terrain.segment_index(float(x))
    return None if i is None else terrain.segments[i].name


def plan_r2(terrain: Terrain, config: R2PlanConfig | None = None, solver: str = "auto",
            time_limit: float = 60.0, rel_gap: float = 1e-4,
            scip: solvers.ScipOptions | None = None, prioritize: bool = False,
            polys: fwp.CellPolytopes | None = None, start: R2Start | None = None,
            clock: str = "cpu", speed_replan: bool = True
            ) -> tuple[R2Plan | None, R2PlanResult]:
    """Solves the MICP (4.31) on ``terrain``; returns ``(plan or None, result)``.

    ``plan`` is None when the solver proves infeasibility (``result.mip.certificate``) or
    finds no incumbent within ``time_limit`` s (``clock``: of CPU time, or ``"wall"``,
    :func:`~panther_drake.planning.solvers.solve_mip`).  ``plan.info`` holds the solver report,
    the program's size and :func:`verify_plan`'s numbers.

    ``speed_replan``: when the plan's post-check (:func:`verify_plan`'s ``joint_speed``)
    finds a joint above the motors' speed limit and ``config.joint_speed_limit`` is off,
    solve again with it on in the time left (:func:`_motor_replan`, as
    :func:`~panther_drake.planning.micp.r1.plan_r1`).

    Raises:
        TerrainError / ValueError: for a terrain R2 cannot start on or bad settings.
    """
    cfg = config or R2PlanConfig()
    rp = build_program(terrain, cfg, polys, start)
    if prioritize:
        scip = dataclasses.replace(scip or solvers.ScipOptions(),
                                   priorities=branch_priorities(rp))
    mip = solvers.solve_mip(rp.prog, solver, time_limit, rel_gap, scip=scip, clock=clock)
    stats = rp.stats()
    if not mip.has_solution:
        return None, R2PlanResult(mip.status, mip, None, stats)
    plan = _to_plan(rp, lambda a: values(mip, a))
    ver = verify_plan(plan, rp.terrain, cfg)
    res = R2PlanResult(mip.status, mip, plan, stats, ver)
    plan.info.update({"planner": "micp_r2", "terrain": terrain.name,
                      "goal_pitch": cfg.goal_pitch, "config": {
        "n_jumps": cfg.n_jumps, "formulation": cfg.formulation, "objective": cfg.objective,
        "n_cells": [int(n) for n in cfg.cspace.n_cells], "regions": list(cfg.regions),
        "n_nodes": cfg.n_nodes, "bezier_order": cfg.bezier_order, "landing": cfg.landing,
        "mu": rp.polys.mu}, **res.report()})
    if speed_replan and not cfg.joint_speed_limit \
            and not ver["joint_speed"]["within_speed_limit"]:
        return _motor_replan(terrain, cfg, solver, time_limit, rel_gap, scip, prioritize,
                             polys, start, clock, plan, res)
    return plan, res


def _motor_replan(terrain, cfg: R2PlanConfig, solver, time_limit, rel_gap, scip, prioritize,
                  polys, start, clock, plan: R2Plan, res: R2PlanResult
                  ) -> tuple[R2Plan | None, R2PlanResult]:
    """:func:`plan_r2` again with ``joint_speed_limit`` on in the time the first solve
    left; the result is the second solve's, the first's outcome in ``first_solve``."""
    used = res.mip.cpu_s if clock == "cpu" and res.mip.cpu_s is not None else res.mip.time_s
    first = {"mip": res.mip.report(), "joint_speed": res.verification["joint_speed"],
             "objective": res.mip.objective}
    if time_limit - used < 1.0:
        res.first_solve = {**first, "replan": "no time left"}
        return plan, res
    plan2, res2 = plan_r2(terrain, cfg.replace(joint_speed_limit=True), solver,
                          time_limit - used, rel_gap, scip, prioritize, polys, start, clock,
                          speed_replan=False)
    res2.first_solve = first
    if plan2 is not None:
        plan2.info["first_solve"] = first
        plan2.info["joint_speed_limit"] = True
    return plan2, res2
