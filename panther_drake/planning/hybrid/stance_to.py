"""Stance trajectory optimization for R1: TO^1 (5.1) and TO^2 (5.3)-(5.4).

Model (Section 4.2.1, Table 4.1): R1 is a point mass ``m`` at the hip,
``q = [x, z]`` (world frame W, z up, m), driven by the ground reaction force
``F = [Fx, Fz]`` (N, world frame) of a foot that stays at the foothold
``p_f`` during stance: ``m q_ddot = F + m a_g`` (4.2).

Motion primitive (Fig. 5.2): the kinematic path of the sampling stage is a
sequence of parabolas through reference points ``c`` (the CoM ``h_nominal``
above a foothold).  The incoming parabola of a stance is
``P_in(s) = c + v_in s + a_g s^2 / 2`` and the outgoing one
``P_out(s) = c + v_out s + a_g s^2 / 2``; touchdown is ``x_TD = P_in(s_TD)``
and liftoff ``x_LO = P_out(s_LO)`` (5.1d), both with free ``s``.  The first
stance starts at rest and the last one ends at rest; their free ends only
obey the workspace (Section 5.2.1).

Transcription (chosen; why: below).  The GRF is a
Bezier polynomial of order ``M`` (coefficients ``alpha_F``, Section 4.2.1);
because the reduced dynamics (4.2) are a double integrator, velocity and
position are Bezier polynomials whose coefficients are *linear* maps of
``alpha_F`` and the touchdown state ((4.3), Appendix A).  The state is
therefore an exact closed-form function of the decision variables
``(alpha_F, T_st, s_TD, s_LO)``: this is single shooting with exact
integration.  Multiple shooting (the thesis' CasADi choice, Section 5.4.1)
would add per-interval state variables and defect constraints that here
are identities, so it only enlarges the NLP; direct collocation would add an
integration error that this form does not have.  The remaining nonlinearity
is the bilinear ``T_st``-coefficient product and the leg kinematics in the
torque and C-space constraints, enforced at ``N`` sampled nodes (5.1b)-(5.1c).
The friction cone (5.1e) is imposed on the Bezier coefficients of the GRF
(linear constraints); by the convex-hull property of Bezier polynomials it
then holds at every instant, not only at the nodes.

The joint torques follow from the geometry without an inverse-kinematics
call: with ``l = p_f - q`` the foot relative to the hip and ``k`` the knee
(knee-backward branch, relative to the hip), ``tau = J^T f`` with
``f = -F`` the force the foot applies on the ground (:mod:`panther_drake.robots.leg`)
gives ``tau_hip = F_z l_x - F_x l_z`` and ``tau_knee = F_z (l - k)_x - F_x (l - k)_z``.

Derivatives: every constraint and the cost are evaluated by one vectorized
numpy function; its Jacobian is computed by the complex-step method (exact to
machine precision) and handed to Drake as an AutoDiffXd gradient, so the NLP
solver (SNOPT by default, IPOPT selectable) sees exact first derivatives.

The cost (5.1a) is ``sum_k ||tau_k|| T_st``; we use the smooth
``sum_k ||tau_k||^2 T_st / N`` (the 2-norm is not differentiable at zero
torque, which a solver hits at touchdown), a documented deviation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from panther_drake.math.bezier import bernstein_basis, bezier_eval, integrate_coefficients
from panther_drake.planning.plan import A_G, GRAVITY, StancePhase
from panther_drake.robots import leg
from panther_drake.robots.hopper_r1 import HopperR1Params

__all__ = [
    "StanceSolution",
    "StanceSpec",
    "StanceTOConfig",
    "StanceTOError",
    "TwoStanceSolution",
    "check_stance",
    "parabola",
    "solve_to1",
    "solve_to2",
]


#: Largest constraint violation accepted by the re-check of a solution (N m, m, m^2).
CHECK_TOLERANCE = 1e-4
#: Leg-length excursion between the TO's nodes accepted by the dense re-check (m);
#: the physical reach (0.28 m) is checked without slack.
LEG_LENGTH_SLACK = 2e-3


class StanceTOError(ValueError):
    """Bad input to a stance TO."""


@dataclass(frozen=True)
class StanceTOConfig:
    """Settings of TO^1/TO^2.  Values the thesis does not give are marked chosen."""

    #: GRF Bezier order M (Section 4.2.1, N_B); chosen: 5 (6 control points).
    bezier_order: int = 5
    #: Sampled nodes N of (5.1b)-(5.1c) per stance, including both ends; chosen.
    n_nodes: int = 12
    #: Friction coefficient of the cone C(mu) (5.1e); chosen (the terrains' default).
    mu: float = 0.8
    #: Fraction of the joint torque limit enforced at the nodes (5.1c), so that the
    #: continuous trajectory between nodes stays within the full limit; chosen.
    torque_margin: float = 0.95
    #: CoM height above the foothold of the parabolas' reference point c (m); chosen.
    h_nominal: float = 0.18
    #: Leg length bounds [r_lb, r_ub] of (4.4f) (m); chosen (reach 0.28 m).
    leg_length: tuple[float, float] = (0.10, 0.26)
    #: Bound on the hip's offset along the terrain tangent, the box (4.4a) (m); chosen.
    box_tangent: float = 0.22
    #: Minimum height of hip and knee above the ground plane, (4.4c)-(4.4d) (m); chosen.
    clearance: float = 0.01
    #: Stance duration bounds (s); chosen.
    stance_time: tuple[float, float] = (0.08, 0.6)
    #: Bounds of the touchdown and liftoff parabola parameters s_TD, s_LO (s); chosen.
    s_touchdown: tuple[float, float] = (-0.15, 0.05)
    s_liftoff: tuple[float, float] = (-0.05, 0.15)
    #: Flight time bounds of TO^2 (5.3e) (s); chosen.
    air_time: tuple[float, float] = (0.05, 1.5)
    #: "snopt" or "ipopt" (both ship in the drake wheel).
    solver: str = "snopt"
    #: Feasibility tolerance of the solver and of :func:`check_stance`.
    tolerance: float = 1e-6
    #: Optimality tolerance of the solver (the cost only shapes the solution).
    optimality_tolerance: float = 1e-3
    #: Major iteration limit of the solver.
    max_iterations: int = 200
    #: Enforce the joint speed limit of Table 2.1 (33.4 rad/s) at the nodes, with
    #: ``torque_margin``.  Not in (5.1); chosen: without it the massless-leg model lets
    #: R1 leave the ground far faster than its motors can follow (benchmarks/README.md,
    #: ``hybrid``).
    joint_speed_limit: bool = True
    #: DC-motor torque-speed line at the nodes, ``|tau + (tau_max / qd_max) qd| <= tau_max``
    #: per joint (the voltage limit: the torque a joint can *deliver* falls linearly to
    #: zero at Table 2.1's max. speed, taken as the no-load speed; braking keeps the full
    #: ``tau_max``).  Not in (5.1); chosen, off by default (the shipped map has it off).
    torque_speed_line: bool = False
    #: Minimize the torque cost (5.1a); False solves the feasibility problem only
    #: (what the reachability map needs: existence, Section 5.2.2).
    minimize_torque: bool = True

    def __post_init__(self) -> None:
        if int(self.bezier_order) != self.bezier_order or self.bezier_order < 1:
            raise StanceTOError(f"bezier_order must be an integer >= 1, got {self.bezier_order}")
        if int(self.n_nodes) != self.n_nodes or self.n_nodes < 2:
            raise StanceTOError(f"n_nodes must be an integer >= 2, got {self.n_nodes}")
        if not self.mu >= 0:
            raise StanceTOError(f"mu must be >= 0, got {self.mu}")
        if not 0 < self.torque_margin <= 1:
            raise StanceTOError(f"torque_margin must be in (0, 1], got {self.torque_margin}")
        for name in ("leg_length", "stance_time", "s_touchdown", "s_liftoff", "air_time"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise StanceTOError(f"{name} must be finite with lo <= hi, got {(lo, hi)}")
        if self.leg_length[0] <= 0 or self.stance_time[0] <= 0:
            raise StanceTOError("leg_length and stance_time lower bounds must be positive")
        if self.solver not in ("snopt", "ipopt"):
            raise StanceTOError(f"solver must be 'snopt' or 'ipopt', got {self.solver!r}")


@dataclass
class StanceSpec:
    """One stance of the motion primitive (Fig. 5.2).

    ``v_in`` None: the stance starts at rest (first jump); ``v_out`` None: it ends
    at rest (last jump).  ``c`` defaults to ``foot + [0, h_nominal]``.
    ``s_touchdown``/``s_liftoff`` override the config bounds (the planner
    tightens them so that consecutive flights keep a positive duration).
    """

    foot: np.ndarray
    v_in: np.ndarray | None = None
    v_out: np.ndarray | None = None
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))
    c: np.ndarray | None = None
    mu: float | None = None
    s_touchdown: tuple[float, float] | None = None
    s_liftoff: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        self.foot = _vec2(self.foot, "foot")
        self.normal = _vec2(self.normal, "normal")
        norm = np.linalg.norm(self.normal)
        if norm < 1e-9 or self.normal[1] <= 0:
            raise StanceTOError(f"normal must point up (n_z > 0), got {self.normal}")
        self.normal = self.normal / norm
        if self.v_in is not None:
            self.v_in = _vec2(self.v_in, "v_in")
        if self.v_out is not None:
            self.v_out = _vec2(self.v_out, "v_out")
        if self.c is not None:
            self.c = _vec2(self.c, "c")

    def reference(self, cfg: StanceTOConfig) -> np.ndarray:
        return self.c if self.c is not None else self.foot + np.array([0.0, cfg.h_nominal])


def _vec2(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise StanceTOError(f"{name} must be 2 finite numbers [x, z], got {v!r}")
    return a


def parabola(p: np.ndarray, v: np.ndarray, s):
    """Ballistic state ``Phi(x, s)`` (5.4): position and velocity after time ``s``."""
    return p + v * s + 0.5 * A_G * s * s, v + A_G * s


# ---------------------------------------------------------------------------
# The vectorized stance model (works on float and complex arrays, with any
# leading batch shape, so the complex-step Jacobian is one batched call).
# ---------------------------------------------------------------------------
class _StanceModel:
    def __init__(self, cfg: StanceTOConfig, params: HopperR1Params, spec: StanceSpec):
        self.cfg, self.params, self.spec = cfg, params, spec
        M, N = cfg.bezier_order, cfg.n_nodes
        self.M, self.N = M, N
        s = np.linspace(0.0, 1.0, N)
        self.Bf = bernstein_basis(M, s)  # (N, M+1): GRF at the nodes
        self.Bp = bernstein_basis(M + 2, s)  # (N, M+3): position at the nodes
        self.m = params.total_mass
        self.n = spec.normal
        self.t = np.array([spec.normal[1], -spec.normal[0]])  # tangent toward +x
        self.tau_max = cfg.torque_margin * params.torque_limit
        self.Bv = bernstein_basis(M + 1, s)  # (N, M+2): velocity at the nodes
        self.qd_max = (cfg.torque_margin * params.speed_limit if cfg.joint_speed_limit
                       else np.inf)
        #: Slope of the torque-speed line (N m s/rad); None: no line.
        self.k_line = (params.torque_limit / params.speed_limit if cfg.torque_speed_line
                       else None)
        self.per_node = 10 if cfg.torque_speed_line else 8

    def integrate(self, alpha, T, p0, v0):
        """Velocity (.., M+2, 2) and position (.., M+3, 2) Bezier coefficients (4.3)."""
        M = self.M
        acc = alpha / self.m + A_G
        Tb = T[..., None, None]
        zero = np.zeros_like(acc[..., :1, :])
        av = v0[..., None, :] + Tb / (M + 1) * np.concatenate(
            [zero, np.cumsum(acc, axis=-2)], axis=-2)
        zero = np.zeros_like(av[..., :1, :])
        ap = p0[..., None, :] + Tb / (M + 2) * np.concatenate(
            [zero, np.cumsum(av, axis=-2)], axis=-2)
        return av, ap

    def node_constraints(self, alpha, ap, av):
        """Per-node [tau_hip, tau_knee, hip_t, hip_n, knee_n, |l|^2, qd_hip, qd_knee] and,
        with the torque-speed line, [tau_hip + k qd_hip, tau_knee + k qd_knee]: shape
        (.., per_node N).  ``tau . qd`` is the power the leg delivers to the body."""
        p = self.params
        l1, l2 = p.thigh_length, p.shank_length
        P = self.Bp @ ap
        V = self.Bv @ av
        F = self.Bf @ alpha
        l = self.spec.foot - P  # foot relative to hip (world axes)
        d2 = l[..., 0] ** 2 + l[..., 1] ** 2
        d = np.sqrt(d2)
        a = (l1 * l1 - l2 * l2 + d2) / (2.0 * d)
        h2 = l1 * l1 - a * a
        h2 = np.where(h2.real < 1e-8, 1e-8 + 0.0 * h2, h2)  # out of reach: derivative-free
        h = np.sqrt(h2)
        ux, uz = l[..., 0] / d, l[..., 1] / d
        # Knee-backward branch: the knee is on the side [u_z, -u_x] of the hip-foot line.
        kx = a * ux + h * uz
        kz = a * uz - h * ux
        tau_hip = F[..., 1] * l[..., 0] - F[..., 0] * l[..., 1]
        rx, rz = l[..., 0] - kx, l[..., 1] - kz
        tau_knee = F[..., 1] * rx - F[..., 0] * rz
        hip_t = -(l[..., 0] * self.t[0] + l[..., 1] * self.t[1])
        hip_n = -(l[..., 0] * self.n[0] + l[..., 1] * self.n[1])
        knee_n = (kx - l[..., 0]) * self.n[0] + (kz - l[..., 1]) * self.n[1]
        # Joint speeds (Table 2.1 limit): the foot is fixed, so the foot moves relative
        # to the hip at -V = J qd with J = [[l_z, r_z], [-l_x, -r_x]] (columns y x r).
        det = l[..., 0] * rz - l[..., 1] * rx
        qd_hip = (rx * V[..., 0] + rz * V[..., 1]) / det
        qd_knee = -(l[..., 0] * V[..., 0] + l[..., 1] * V[..., 1]) / det
        cols = [tau_hip, tau_knee, hip_t, hip_n, knee_n, d2, qd_hip, qd_knee]
        if self.k_line is not None:
            cols += [tau_hip + self.k_line * qd_hip, tau_knee + self.k_line * qd_knee]
        g = np.stack(cols, axis=-1)
        cost = np.sum(tau_hip**2 + tau_knee**2, axis=-1) / self.N
        return g.reshape(*g.shape[:-2], -1), cost

    def node_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.cfg
        r_lb, r_ub = c.leg_length
        w = self.qd_max
        lo = np.array([-self.tau_max, -self.tau_max, -c.box_tangent, c.clearance, c.clearance,
                       r_lb**2, -w, -w])
        hi = np.array([self.tau_max, self.tau_max, c.box_tangent, r_ub, np.inf, r_ub**2, w, w])
        if self.k_line is not None:
            lo = np.append(lo, [-self.tau_max, -self.tau_max])
            hi = np.append(hi, [self.tau_max, self.tau_max])
        return np.tile(lo, self.N), np.tile(hi, self.N)


# ---------------------------------------------------------------------------
# Program assembly
# ---------------------------------------------------------------------------
class _Layout:
    """Slices of one stance's variables in the program's decision vector."""

    def __init__(self, start: int, M: int, static_start: bool, has_liftoff: bool):
        self.alpha = slice(start, start + 2 * (M + 1))
        i = self.alpha.stop
        self.T = i
        i += 1
        self.td = slice(i, i + (2 if static_start else 1))
        i = self.td.stop
        self.lo = slice(i, i + (1 if has_liftoff else 0))
        self.stop = self.lo.stop


def _complex_jacobian(fun, z: np.ndarray, h: float = 1e-30):
    """``fun(z)`` and its Jacobian by the complex step (one batched call)."""
    n = z.size
    Z = z[None, :] + 1j * h * np.eye(n)
    vals = fun(np.concatenate([z[None, :].astype(complex), Z], axis=0))
    f = vals[0].real
    J = (vals[1:].imag / h).T
    return f, J


class _CachedFunction:
    """Evaluates ``fun`` once per decision vector; serves both costs and constraints.

    One is made per solve (the constraint and cost callbacks of one program share it) and
    dropped with the program: it remembers only the last point the solver asked for, a
    pure function of that point, and is never shared between solves."""

    def __init__(self, fun):
        self.fun = fun
        self.key: bytes | None = None
        self.value: np.ndarray | None = None
        self.jac: np.ndarray | None = None

    def eval(self, z: np.ndarray):
        key = z.tobytes()
        if key != self.key:
            self.value, self.jac = _complex_jacobian(self.fun, z)
            self.key = key
        return self.value, self.jac

    def part(self, rows: slice):
        def f(x):
            if x.dtype == object:
                val = ExtractValue(x).reshape(-1)
                grad = ExtractGradient(x)
                v, J = self.eval(val)
                return InitializeAutoDiff(v[rows], J[rows] @ grad).reshape(-1)
            v, _ = self.eval(np.asarray(x, dtype=float))
            return v[rows]
        return f


@dataclass
class StanceSolution:
    """A solved stance.  Positions and velocities in the world frame (m, m/s)."""

    success: bool
    duration: float
    grf_bezier: np.ndarray  # (M+1, 2), N
    foot: np.ndarray
    com_touchdown: np.ndarray
    vel_touchdown: np.ndarray
    com_liftoff: np.ndarray
    vel_liftoff: np.ndarray
    #: Parabola parameters s_TD, s_LO (s); NaN for a start/stop at rest.
    s_touchdown: float
    s_liftoff: float
    cost: float
    solve_time: float
    solver_status: str
    checks: dict = field(default_factory=dict)
    #: CPU time of the process that solved it (s), set by the planner's task wrapper.
    cpu_time: float = 0.0

    def phase(self, t_touchdown: float) -> StancePhase:
        return StancePhase(t_touchdown=t_touchdown, duration=self.duration, foot=self.foot,
                           grf_bezier=self.grf_bezier, com_touchdown=self.com_touchdown,
                           vel_touchdown=self.vel_touchdown)


@dataclass
class TwoStanceSolution:
    """TO^2 (5.3): two stances and the flight between them."""

    success: bool
    first: StanceSolution
    second: StanceSolution
    air_time: float
    solve_time: float
    solver_status: str


def _make_solver(cfg: StanceTOConfig):
    options = SolverOptions()
    if cfg.solver == "snopt":
        solver = SnoptSolver()
        sid = solver.solver_id()
        options.SetOption(sid, "Major feasibility tolerance", cfg.tolerance)
        options.SetOption(sid, "Major optimality tolerance", cfg.optimality_tolerance)
        options.SetOption(sid, "Major iterations limit", cfg.max_iterations)
        options.SetOption(sid, "Print file", "")
    else:
        solver = IpoptSolver()
        sid = solver.solver_id()
        options.SetOption(sid, "tol", cfg.optimality_tolerance)
        options.SetOption(sid, "constr_viol_tol", cfg.tolerance)
        options.SetOption(sid, "max_iter", cfg.max_iterations)
        options.SetOption(sid, "print_level", 0)
    if not solver.available():
        raise RuntimeError(f"solver {cfg.solver} is not available in this drake build")
    return solver, options


def _touchdown(spec: StanceSpec, ref: np.ndarray, z_td):
    """Touchdown state from the touchdown variables (.., 1 or 2)."""
    if spec.v_in is None:  # at rest, position free in Omega (Section 5.2.1)
        p0 = z_td
        return p0, np.zeros_like(p0)
    s = z_td[..., 0:1]
    return ref + spec.v_in * s + 0.5 * A_G * s * s, spec.v_in + A_G * s


def _liftoff_residual(spec: StanceSpec, ref, z_lo, pT, vT):
    """(5.1d) on P_out, or rest at the end: zero velocity (2 or 4 entries)."""
    if spec.v_out is None:
        return vT
    s = z_lo[..., 0:1]
    return np.concatenate([pT - (ref + spec.v_out * s + 0.5 * A_G * s * s),
                           vT - (spec.v_out + A_G * s)], axis=-1)


def _add_stance_linear(prog, z, lay: _Layout, spec: StanceSpec, cfg: StanceTOConfig,
                       m: float, touchdown: str, lifts_off: bool) -> None:
    """Friction cone (5.1e) on the GRF coefficients, rest pins, variable bounds.

    ``touchdown``: "rest" (position variables), "parabola" (s_TD on P_in) or "none"
    (no touchdown variables: TO^2's second stance).  ``lifts_off``: whether s_LO exists;
    a stance that neither lifts off nor is followed by a free flight ends at rest.
    """
    M = cfg.bezier_order
    mu = cfg.mu if spec.mu is None else spec.mu
    n = spec.normal
    t = np.array([n[1], -n[0]])
    alpha = z[lay.alpha].reshape(M + 1, 2)
    A = np.array([n, t - mu * n, -t - mu * n])  # F.n >= 0, |F.t| <= mu F.n
    lb = np.array([0.0, -np.inf, -np.inf])
    ub = np.array([np.inf, 0.0, 0.0])
    for k in range(M + 1):
        prog.AddLinearConstraint(A, lb, ub, alpha[k])
    weight = np.array([0.0, m * GRAVITY])
    if touchdown == "rest":  # standing still at the start: the force balances gravity
        prog.AddBoundingBoxConstraint(weight, weight, alpha[0])
        ref = spec.reference(cfg)
        r = cfg.leg_length[1]
        prog.AddBoundingBoxConstraint(ref - r, ref + r, z[lay.td])
    elif touchdown == "parabola":
        lo, hi = spec.s_touchdown or cfg.s_touchdown
        prog.AddBoundingBoxConstraint(lo, hi, z[lay.td])
    if spec.v_out is None:  # standing still at the end
        prog.AddBoundingBoxConstraint(weight, weight, alpha[M])
    elif lifts_off:
        lo, hi = spec.s_liftoff or cfg.s_liftoff
        prog.AddBoundingBoxConstraint(lo, hi, z[lay.lo])
    prog.AddBoundingBoxConstraint(cfg.stance_time[0], cfg.stance_time[1], z[lay.T])


def _initial_guess(model: _StanceModel, spec: StanceSpec, cfg: StanceTOConfig, T0: float,
                   p0: np.ndarray, v0: np.ndarray, pT: np.ndarray, vT: np.ndarray | None):
    """GRF coefficients close to the weight that meet the boundary states at T0 (least squares).

    The end state is affine in ``alpha_F`` for fixed ``T``, so this is one lstsq.
    """
    M, m = cfg.bezier_order, model.m
    ref_alpha = np.tile([0.0, m * GRAVITY], (M + 1, 1))
    rows, rhs = [], []
    n_a = 2 * (M + 1)
    basis = np.eye(n_a).reshape(n_a, M + 1, 2)
    T = np.full(n_a + 1, T0)
    alphas = np.concatenate([np.zeros((1, M + 1, 2)), basis], axis=0)
    av, ap = model.integrate(alphas, T, np.tile(p0, (n_a + 1, 1)), np.tile(v0, (n_a + 1, 1)))
    endv = av[:, -1, :]
    endp = ap[:, -1, :]
    Av = (endv[1:] - endv[0]).T
    Ap = (endp[1:] - endp[0]).T
    if vT is not None:
        rows.append(Av)
        rhs.append(vT - endv[0])
    if spec.v_out is not None:
        rows.append(Ap)
        rhs.append(pT - endp[0])
    pins = []
    if spec.v_in is None:
        pins.append(0)
    if spec.v_out is None:
        pins.append(M)
    for k in pins:
        for d in range(2):
            e = np.zeros(n_a)
            e[2 * k + d] = 1.0
            rows.append(e[None, :])
            rhs.append(np.array([ref_alpha[k, d]]))
    A = np.vstack(rows)
    b = np.concatenate(rhs) - A @ ref_alpha.reshape(-1)
    delta = np.linalg.lstsq(A, b, rcond=None)[0]
    return (ref_alpha.reshape(-1) + delta).reshape(M + 1, 2)


def _guess_violation(model: _StanceModel, alpha, T: float, p0, v0) -> float:
    """Sum of squared, scaled violations of a stance's nodal constraints (5.1b)-(5.1c) and
    friction cone (5.1e) at a candidate initial guess (0: it satisfies them all)."""
    av, ap = model.integrate(alpha[None], np.array([T]), p0[None], v0[None])
    g, _ = model.node_constraints(alpha[None], ap, av)
    lo, hi = model.node_bounds()
    cfg, params = model.cfg, model.params
    r_ub = cfg.leg_length[1]
    w = params.speed_limit
    scale = [model.tau_max, model.tau_max, cfg.box_tangent, r_ub, r_ub, r_ub**2, w, w]
    if model.k_line is not None:
        scale += [model.tau_max, model.tau_max]
    viol = np.maximum(np.maximum(lo - g[0], g[0] - hi), 0.0) / np.tile(scale, model.N)
    mu = cfg.mu if model.spec.mu is None else model.spec.mu
    Fn, Ft = alpha @ model.n, alpha @ model.t
    cone = np.maximum(np.maximum(np.abs(Ft) - mu * Fn, -Fn), 0.0) / (model.m * GRAVITY)
    return float(np.sum(viol**2) + np.sum(cone**2))


def _rest_start_guess(model: _StanceModel, spec: StanceSpec, cfg: StanceTOConfig,
                      ref: np.ndarray, T_fixed: float | None = None):
    """Initial guess ``(T, s_LO, p_TD, alpha_F)`` of a stance that starts at rest and lifts
    off on ``P_out``.

    The touchdown position is free (Section 5.2.1), so it is placed where a constant
    acceleration from rest reaches the liftoff state ``P_out(s_LO)`` in ``T``:
    ``p_TD = x_LO - v_LO T / 2``.  Of a grid of ``(T, s_LO)`` within their bounds, the
    candidate whose least-squares GRF (:func:`_initial_guess`) violates the nodal and
    friction constraints least is taken.  (Touching down and lifting off at ``c`` itself,
    the guess of a stance with a given ``v_in``, would need the ground to pull the body
    down to turn rest into ``v_out`` without moving: SNOPT's verdict from there depended
    on the last bits of the guess, tests/test_hybrid_stance_to.py.)
    """
    s_lo, s_hi = spec.s_liftoff or cfg.s_liftoff
    Ts = [T_fixed] if T_fixed else np.linspace(cfg.stance_time[0], cfg.stance_time[1], 12)
    best = None
    for T in Ts:
        for s in np.linspace(s_lo, s_hi, 9):
            pT, vT = parabola(ref, spec.v_out, s)
            p0 = pT - 0.5 * vT * T
            alpha = _initial_guess(model, spec, cfg, T, p0, np.zeros(2), pT, vT)
            score = _guess_violation(model, alpha, T, p0, np.zeros(2))
            if best is None or score < best[0]:
                best = (score, float(T), float(s), p0, alpha)
    return best[1:]


class _StanceBlock:
    """One stance inside a program: its model, layout and evaluation."""

    def __init__(self, cfg, params, spec, start):
        self.cfg, self.spec = cfg, spec
        self.model = _StanceModel(cfg, params, spec)
        self.ref = spec.reference(cfg)
        self.lay = _Layout(start, cfg.bezier_order, spec.v_in is None, spec.v_out is not None)

    def unpack(self, Z):
        M = self.cfg.bezier_order
        alpha = Z[..., self.lay.alpha].reshape(*Z.shape[:-1], M + 1, 2)
        return alpha, Z[..., self.lay.T], Z[..., self.lay.td], Z[..., self.lay.lo]


def _check_common(model: _StanceModel, alpha, T, p0, v0, tol: float) -> dict:
    """Re-evaluates the nodal constraints of a solution (real arithmetic)."""
    av, ap = model.integrate(alpha[None], np.array([T]), p0[None], v0[None])
    g, cost = model.node_constraints(alpha[None], ap, av)
    lo, hi = model.node_bounds()
    viol = float(np.max(np.maximum(lo - g[0], g[0] - hi)))
    # Friction cone (5.1e) on the coefficients and the stance-time bounds: linear
    # constraints an early-stopped solver may leave violated.
    spec = model.spec
    mu = model.cfg.mu if spec.mu is None else spec.mu
    Fn, Ft = alpha @ model.n, alpha @ model.t
    viol = max(viol, float(np.max(np.abs(Ft) - mu * Fn)), float(np.max(-Fn)),
               model.cfg.stance_time[0] - T, T - model.cfg.stance_time[1])
    return {"node_violation": viol, "ok": viol <= CHECK_TOLERANCE,
            "cost": float(cost[0] * T), "p_end": ap[0, -1], "v_end": av[0, -1]}


def _build_solution(block: _StanceBlock, zsol, success, status, t_solve, p0=None, v0=None):
    cfg, spec, model = block.cfg, block.spec, block.model
    alpha, T, ztd, zlo = block.unpack(zsol)
    T = float(T)
    if p0 is None:
        p0, v0 = _touchdown(spec, block.ref, ztd)
    chk = _check_common(model, alpha, T, p0, v0, cfg.tolerance)
    pT, vT = chk.pop("p_end"), chk.pop("v_end")
    if spec.v_out is not None and zlo.size == 0:  # TO^2's first stance: free liftoff
        s_lo = float("nan")
        chk["liftoff_error"] = 0.0
    elif spec.v_out is not None:
        s_lo = float(zlo[0])
        pe, ve = parabola(block.ref, spec.v_out, s_lo)
        chk["liftoff_error"] = float(max(np.max(np.abs(pe - pT)), np.max(np.abs(ve - vT))))
    else:
        s_lo = float("nan")
        chk["liftoff_error"] = float(np.max(np.abs(vT)))
    chk["ok"] = bool(chk["ok"] and chk["liftoff_error"] <= 1e-4)
    # A solution counts when the independent re-check passes: a solver stopped at
    # its iteration limit on a feasible point has still found a feasible stance.
    usable = success or "IterationLimit" in status
    return StanceSolution(
        success=bool(usable and chk["ok"]), duration=T, grf_bezier=alpha.copy(),
        foot=spec.foot.copy(), com_touchdown=np.asarray(p0, float).copy(),
        vel_touchdown=np.asarray(v0, float).copy(), com_liftoff=pT, vel_liftoff=vT,
        s_touchdown=(float("nan") if spec.v_in is None or ztd.size == 0
                     else float(ztd[0])), s_liftoff=s_lo,
        cost=chk["cost"], solve_time=t_solve, solver_status=status, checks=chk)


def solve_to1(spec: StanceSpec, params: HopperR1Params | None = None,
              config: StanceTOConfig | None = None,
              initial_stance_time: float | None = None) -> StanceSolution:
    """TO^1 (5.1): a stance from ``P_in`` (or rest) to ``P_out`` (or rest).

    Returns a :class:`StanceSolution`; ``success`` is the solver's verdict *and*
    an independent re-check of every constraint at the nodes (torque (5.1c),
    C-space (5.1b)/(4.4), liftoff on ``P_out`` (5.1d)).  Friction (5.1e) holds by
    construction (linear constraints on the coefficients).
    """
    params = params or HopperR1Params.chapter5()
    cfg = config or StanceTOConfig()
    if spec.v_in is None and spec.v_out is None:
        raise StanceTOError("a stance that starts and ends at rest is not a jump")
    t0 = time.perf_counter()
    block = _StanceBlock(cfg, params, spec, 0)
    lay = block.lay
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(lay.stop, "z")
    _add_stance_linear(prog, z, lay, spec, cfg, params.total_mass,
                       "rest" if spec.v_in is None else "parabola", True)
    n_eq = 2 if spec.v_out is None else 4
    n_node = block.model.per_node * cfg.n_nodes

    def fun(Z):
        alpha, T, ztd, zlo = block.unpack(Z)
        p0, v0 = _touchdown(spec, block.ref, ztd)
        av, ap = block.model.integrate(alpha, T, p0, v0)
        eq = _liftoff_residual(spec, block.ref, zlo, ap[..., -1, :], av[..., -1, :])
        g, cost = block.model.node_constraints(alpha, ap, av)
        return np.concatenate([eq, g, (cost * T)[..., None]], axis=-1)

    cache = _CachedFunction(fun)
    lo, hi = block.model.node_bounds()
    prog.AddConstraint(cache.part(slice(0, n_eq + n_node)), np.concatenate([np.zeros(n_eq), lo]),
                       np.concatenate([np.zeros(n_eq), hi]), z, "liftoff (5.1d), nodes (5.1b-c)")
    if cfg.minimize_torque:
        prog.AddCost(lambda x: cache.part(slice(n_eq + n_node, n_eq + n_node + 1))(x)[0], z)

    # Initial guess: touchdown and liftoff at the reference point c; a start at rest
    # accelerates into the liftoff instead (_rest_start_guess).
    guess = np.zeros(lay.stop)
    if spec.v_in is None:
        T0, s0, p0, alpha0 = _rest_start_guess(block.model, spec, cfg, block.ref,
                                               initial_stance_time)
        guess[lay.td] = p0
        guess[lay.lo] = s0
    else:
        T0 = initial_stance_time or 0.5 * sum(cfg.stance_time) * 0.6
        p0, v0 = block.ref.copy(), spec.v_in.copy()
        vT = np.zeros(2) if spec.v_out is None else spec.v_out
        alpha0 = _initial_guess(block.model, spec, cfg, T0, p0, v0, block.ref, vT)
    guess[lay.T] = T0
    guess[lay.alpha] = alpha0.reshape(-1)
    prog.SetInitialGuess(z, guess)
    solver, options = _make_solver(cfg)
    result = solver.Solve(prog, guess, options)
    zsol = result.GetSolution(z)
    status = str(result.get_solution_result())
    return _build_solution(block, zsol, result.is_success(), status,
                           time.perf_counter() - t0)


def solve_to2(first: StanceSpec, second: StanceSpec, params: HopperR1Params | None = None,
              config: StanceTOConfig | None = None,
              air_time_guess: float | None = None) -> TwoStanceSolution:
    """TO^2 (5.3)-(5.4): two stances and the flight between them.

    ``first.v_out`` and ``second.v_in`` describe the kinematic flight of the path
    (used for the initial guess only); the flight of the solution is free:
    ``x_TD^2 = Phi(x_LO^1, T_air)`` (5.3e), with the new touchdown on the second
    foothold.  ``first`` may start at rest, ``second`` may end at rest.
    """
    params = params or HopperR1Params.chapter5()
    cfg = config or StanceTOConfig()
    if first.v_out is None:
        raise StanceTOError("TO^2: the first stance must lift off (v_out given)")
    if second.v_in is None:
        raise StanceTOError("TO^2: the second stance must land (v_in given)")
    t0 = time.perf_counter()
    M = cfg.bezier_order
    # Block 1 has no liftoff constraint (its liftoff state is free, 5.3); block 2 has
    # no touchdown variables (its touchdown is Phi of block 1's liftoff).
    b1 = _StanceBlock(cfg, params, first, 0)
    b1.lay = _Layout(0, M, first.v_in is None, False)
    b2 = _StanceBlock(cfg, params, second, b1.lay.stop + 1)
    lay2 = _Layout(b1.lay.stop + 1, M, False, second.v_out is not None)
    lay2.td = slice(lay2.td.start, lay2.td.start)  # no touchdown variables
    lay2.lo = slice(lay2.td.stop, lay2.td.stop + (1 if second.v_out is not None else 0))
    lay2.stop = lay2.lo.stop
    b2.lay = lay2
    i_air = b1.lay.stop
    n = lay2.stop
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(n, "z")

    # Linear constraints of each block (friction, pins, bounds).
    _add_stance_linear(prog, z, b1.lay, first, cfg, params.total_mass,
                       "rest" if first.v_in is None else "parabola", False)
    _add_stance_linear(prog, z, lay2, second, cfg, params.total_mass, "none", True)
    prog.AddBoundingBoxConstraint(cfg.air_time[0], cfg.air_time[1], z[i_air])

    n_eq = 2 if second.v_out is None else 4
    n_node = b1.model.per_node * cfg.n_nodes

    def states(Z):
        a1, T1, td1, _ = b1.unpack(Z)
        p0, v0 = _touchdown(first, b1.ref, td1)
        av1, ap1 = b1.model.integrate(a1, T1, p0, v0)
        Ta = Z[..., i_air][..., None]
        pL, vL = ap1[..., -1, :], av1[..., -1, :]
        p2 = pL + vL * Ta + 0.5 * A_G * Ta * Ta  # (5.4)
        v2 = vL + A_G * Ta
        a2 = Z[..., lay2.alpha].reshape(*Z.shape[:-1], M + 1, 2)
        T2 = Z[..., lay2.T]
        av2, ap2 = b2.model.integrate(a2, T2, p2, v2)
        return a1, T1, ap1, av1, a2, T2, av2, ap2, p2, v2

    def fun(Z):
        a1, T1, ap1, av1, a2, T2, av2, ap2, _, _ = states(Z)
        zlo = Z[..., lay2.lo]
        eq = _liftoff_residual(second, b2.ref, zlo, ap2[..., -1, :], av2[..., -1, :])
        g1, c1 = b1.model.node_constraints(a1, ap1, av1)
        g2, c2 = b2.model.node_constraints(a2, ap2, av2)
        return np.concatenate([eq, g1, g2, (c1 * T1 + c2 * T2)[..., None]], axis=-1)

    cache = _CachedFunction(fun)
    lo1, hi1 = b1.model.node_bounds()
    lo2, hi2 = b2.model.node_bounds()
    prog.AddConstraint(cache.part(slice(0, n_eq + 2 * n_node)),
                       np.concatenate([np.zeros(n_eq), lo1, lo2]),
                       np.concatenate([np.zeros(n_eq), hi1, hi2]), z,
                       "liftoff (5.3d), nodes (5.3b-c)")
    k = n_eq + 2 * n_node
    if cfg.minimize_torque:
        prog.AddCost(lambda x: cache.part(slice(k, k + 1))(x)[0], z)

    # Initial guess from the kinematic path: stance 1 c -> c with v_out, stance 2 likewise.
    T0 = 0.5 * sum(cfg.stance_time) * 0.6
    guess = np.zeros(n)
    for blk, spec in ((b1, first), (b2, second)):
        p0 = blk.ref.copy()
        v0 = np.zeros(2) if spec.v_in is None else spec.v_in
        vT = np.zeros(2) if spec.v_out is None else spec.v_out
        guess[blk.lay.alpha] = _initial_guess(blk.model, spec, cfg, T0, p0, v0, blk.ref,
                                              vT).reshape(-1)
        guess[blk.lay.T] = T0
    dz = second.v_in - first.v_out
    guess[i_air] = air_time_guess if air_time_guess else float(max(-dz[1] / GRAVITY, 0.1))
    if first.v_in is None:  # accelerate from rest into the flight (as TO^1 does)
        T1, s1, p1, alpha1 = _rest_start_guess(b1.model, first, cfg, b1.ref)
        guess[b1.lay.td] = p1
        guess[b1.lay.T] = T1
        guess[b1.lay.alpha] = alpha1.reshape(-1)
        guess[i_air] = float(np.clip(guess[i_air] - s1, *cfg.air_time))
    prog.SetInitialGuess(z, guess)
    solver, options = _make_solver(cfg)
    result = solver.Solve(prog, guess, options)
    zs = result.GetSolution(z)
    status = str(result.get_solution_result())
    t_solve = time.perf_counter() - t0
    s1 = _build_solution(b1, zs, True, status, t_solve)
    *_, p2, v2 = states(zs[None])
    s2 = _build_solution(b2, zs, True, status, t_solve, p0=p2[0], v0=v2[0])
    s2.s_touchdown = float("nan")
    usable = result.is_success() or "IterationLimit" in status
    ok = bool(usable and s1.success and s2.success and cfg.air_time[0] - 1e-9
              <= zs[i_air] <= cfg.air_time[1] + 1e-9)
    return TwoStanceSolution(success=ok, first=s1, second=s2, air_time=float(zs[i_air]),
                             solve_time=t_solve, solver_status=status)


# ---------------------------------------------------------------------------
# Independent verification (dense samples, the robot's own kinematics)
# ---------------------------------------------------------------------------
def check_stance(phase: StancePhase, mass: float, params: HopperR1Params | None = None,
                 mu: float = 0.8, normal: np.ndarray | None = None,
                 leg_length: tuple[float, float] = (0.10, 0.26), samples: int = 200,
                 check_speed: bool = True) -> dict:
    """Re-verifies a stance densely with :func:`panther_drake.robots.leg.inverse_kinematics`
    and :func:`~panther_drake.robots.leg.foot_jacobian` (not the TO's own formulas).

    Returns the largest joint torque (N m) and joint speed (rad/s, Table 2.1 limit
    unless ``check_speed`` is False) over ``samples`` instants, the largest
    friction ratio ``|F_t| / F_n``, the smallest normal force (N), the leg length
    range (m) and the lowest hip and knee heights above the ground plane (m).
    """
    p = params or HopperR1Params.chapter5()
    n = np.array([0.0, 1.0]) if normal is None else np.asarray(normal, float) / np.linalg.norm(
        normal)
    t = np.array([n[1], -n[0]])
    ts = np.linspace(0.0, phase.duration, samples)
    P, Vc = phase.state(ts, mass)
    F = phase.grf(ts)
    l = phase.foot - P
    r = np.linalg.norm(l, axis=1)
    inside = r <= p.reach
    q = leg.inverse_kinematics(l[inside] * min(1.0, 1.0), p.thigh_length, p.shank_length)
    J = leg.foot_jacobian(q, p.thigh_length, p.shank_length)
    tau = -np.einsum("kji,kj->ki", J, F[inside])  # tau = J^T f, f = -F (foot on ground)
    knee = P[inside] + leg.knee_position(q, p.thigh_length)
    qd = np.linalg.solve(J, -Vc[inside][..., None])[..., 0]  # J qd = foot velocity rel. hip
    Fn = F @ n
    Ft = F @ t
    ratio = np.where(Fn > 1e-9, np.abs(Ft) / np.maximum(Fn, 1e-9), np.where(
        np.abs(Ft) > 1e-9, np.inf, 0.0))
    return {
        "max_torque": float(np.max(np.abs(tau))) if inside.all() else float("inf"),
        "max_friction_ratio": float(np.max(ratio)),
        "min_normal_force": float(np.min(Fn)),
        "max_joint_speed": float(np.max(np.abs(qd))) if inside.all() else float("inf"),
        "leg_length": (float(r.min()), float(r.max())),
        "min_hip_height": float(np.min((P - phase.foot) @ n)),
        "min_knee_height": float(np.min((knee - phase.foot) @ n)) if inside.all() else -np.inf,
        "ok": bool(inside.all()
                   and np.max(np.abs(tau)) <= p.torque_limit + 1e-6
                   and (not check_speed or np.max(np.abs(qd)) <= p.speed_limit + 1e-6)
                   and np.max(ratio) <= mu + 1e-6 and np.min(Fn) >= -1e-6
                   and r.min() >= leg_length[0] - LEG_LENGTH_SLACK
                   and r.max() <= leg_length[1] + LEG_LENGTH_SLACK),
    }


def stance_trajectory(sol: StanceSolution, mass: float, samples: int = 50):
    """CoM positions, velocities and GRFs of a solved stance at ``samples`` instants."""
    ts = np.linspace(0.0, sol.duration, samples)
    acc = sol.grf_bezier / mass + A_G
    vel = integrate_coefficients(acc, sol.vel_touchdown, sol.duration)
    pos = integrate_coefficients(vel, sol.com_touchdown, sol.duration)
    return (ts, bezier_eval(pos, ts, sol.duration), bezier_eval(vel, ts, sol.duration),
            bezier_eval(sol.grf_bezier, ts, sol.duration))
