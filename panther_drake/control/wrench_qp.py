"""The QP wrench controller of the squat jump, Section 2.6.1, (2.22)-(2.24).

While all four feet are on the ground the robot is over-actuated: many ground reaction
forces (GRFs) make the net wrench the body needs.  The desired wrench about the CoM is a
feed-forward plus PD feedback (2.23), with the geometric SO(3) errors (2.24)::

    f_d   = f_ff - K_p e_p - K_pdot e_pdot              e_p = p - p_d, e_pdot = v - v_d
    tau_d = tau_ff - K_R e_R - K_w e_w                  (2.23)
    e_R = 1/2 (R_d^T R - R^T R_d)^vee,   e_w = w_B - R^T R_d w_B,d                (2.24)

and the QP (2.22) finds the 12 GRFs ``f = [f_1 .. f_4]`` (N, W) whose wrench is closest::

    minimize   e_f^T Q_f e_f + e_tau^T Q_tau e_tau + eps |f|^2
    subject to f_min <= f_i,z <= f_max, |f_i,x|, |f_i,y| <= mu f_i,z (stance legs)
               f_i = 0 (swing legs)                                              (2.22)
               |J_i^T R^T f_i| <= tau_max (stance legs; an addition, see below)

with ``e_f = sum f_i - f_d`` (W) and ``e_tau = R^T sum r_i x f_i - tau_d`` (B), ``r_i =
R (p_BF,i - c_B)`` the foot's lever arm about the CoM ``c_B`` (in B).  The body frame sits
at the CoM of the nominal stance; as the legs fold the CoM moves
(:func:`~panther_drake.dynamics.centroidal.com_offset`, from the legs' link masses: 0.8 mm
back and 2.5 mm up in Panther's squat-jump crouch).
``eps`` (chosen 1e-4 / N^2, the "regularization" of :class:`WrenchQpConfig`) is not in
(2.22): six wrench rows cannot fix twelve forces, and the tiny term picks the least-norm
split, making the Hessian positive definite for the dual active-set back ends of
:mod:`panther_drake.control.qp`.

The last row is not in (2.22): it keeps each stance leg's joint torques, ``-J_i^T R^T
f_i`` (what the joint controller of Fig. 3.7 commands, ``J_i`` the foot Jacobian in B),
within the torque the joints have (``tau_max``, :class:`WrenchQpConfig`'s
``torque_limit``).  Without it a knee at its limit is clipped by the joint controller, the
foot's force turns away from what the QP chose and its horizontal part pitches the body;
with it the QP trades the wrench's components by their weights instead (measured on the
squat jump, whose push-off runs the knees near their 9.811 N m).

Two notes on the printed equations.  The orientation error (2.24) and ``K_R``, ``K_w``
act in the body frame (the frame of ``e_R`` in the geometric controller the thesis cites),
so ``tau_d`` is a body-frame torque, and the QP compares it with the GRFs' torque in B.
The printed ``e_w = w_B - R R_d w_B,d`` has ``R R_d``, which is not a map between frames;
the cited controller's ``R^T R_d`` (``w_d`` carried from the desired body frame into B)
is used.

The matrices of the QP are built by one compiled call, :func:`wrench_qp_problem`; a back
end of :mod:`panther_drake.control.qp` solves it (DAQP by default); a failed solve
never raises (:func:`solve_wrench_qp` reports it).  Frames: W world (z up), B body;
``R = R_WB``; units SI.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.control.qp import QpProblem, QpSolver
from panther_drake.jit import all_finite, njit
from panther_drake.math.so3 import mm, mv, vee_skew3

__all__ = ["WRENCH_QP_ROWS", "WrenchGains", "WrenchGainsConfig", "WrenchQpConfig",
           "WrenchQpParams", "desired_wrench", "net_wrench_of",
           "solve_wrench_qp", "wrench_qp_problem"]

#: Rows of the QP's constraint matrix: 12 simple bounds, 4 pyramid faces per leg and the
#: 12 joint torques.
WRENCH_QP_ROWS = 12 + 16 + 12


@dataclass
class WrenchGainsConfig:
    """Diagonal gains of (2.23) (one phase's), plain data.

    Attributes:
        kp: ``K_p`` (N/m), x y z.
        kd: ``K_pdot`` (N s/m).
        kr: ``K_R`` (N m/rad), body axes.
        kw: ``K_w`` (N m s/rad), body axes.
    """

    kp: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    kd: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    kr: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    kw: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self) -> "WrenchGainsConfig":
        for name in ("kp", "kd", "kr", "kw"):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (3,) or not np.isfinite(k).all() or np.any(k < 0.0):
                raise ValueError(f"WrenchGainsConfig.{name} must be 3 gains >= 0, got "
                                 f"{getattr(self, name)!r}")
        return self

    def gains(self) -> "WrenchGains":
        self.validate()
        return WrenchGains(*(np.asarray(getattr(self, n), dtype=float)
                             for n in ("kp", "kd", "kr", "kw")))


class WrenchGains(NamedTuple):
    """:class:`WrenchGainsConfig` as arrays, for the compiled law."""

    kp: np.ndarray
    kd: np.ndarray
    kr: np.ndarray
    kw: np.ndarray


@dataclass
class WrenchQpConfig:
    """Weights and bounds of the QP (2.22).  The thesis gives none of them.

    Attributes:
        q_force: diagonal of ``Q_f`` (1/N^2), W axes: chosen 1.
        q_torque: diagonal of ``Q_tau`` (1/(N m)^2), B axes: chosen 100 (a 1 N m torque
            error costs as much as a 10 N force error, about the ratio of the body's
            lever arms, 0.1-0.15 m).
        regularization: ``eps`` of the module docstring (1/N^2): chosen 1e-4.
        mu: friction pyramid coefficient: chosen 0.6, the MPC's (the plant's combined
            foot-ground friction is 0.69).
        f_min, f_max: bounds of each stance foot's normal force (N): chosen 0 (the
            pyramid's ``f_z >= 0``) and 150 (above the largest force the knees can make,
            about 120 N per foot in the crouch, so the joint torque limits, not this
            bound, saturate first).
        solver: the QP back end (:data:`panther_drake.control.qp.QP_SOLVERS`).
        torque_fraction: the joint torque rows bound ``|J^T R^T f|`` by this fraction of
            the torque the joint controller can command on top of its friction
            compensation (``(limit - c1) / (1 + c2)``, (2.20)): chosen 1.
    """

    q_force: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])  # chosen
    q_torque: list[float] = field(default_factory=lambda: [100.0, 100.0, 100.0])  # chosen
    regularization: float = 1e-4  # chosen
    mu: float = 0.6  # chosen
    f_min: float = 0.0  # chosen
    f_max: float = 150.0  # chosen
    solver: str = "daqp"
    torque_fraction: float = 1.0  # chosen

    def validate(self) -> "WrenchQpConfig":
        for name in ("q_force", "q_torque"):
            q = np.asarray(getattr(self, name), dtype=float)
            if q.shape != (3,) or not np.isfinite(q).all() or np.any(q < 0.0):
                raise ValueError(f"WrenchQpConfig.{name} must be 3 weights >= 0")
        for name in ("regularization", "mu", "f_max", "torque_fraction"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"WrenchQpConfig.{name} must be positive, got {value!r}")
        if not (np.isfinite(self.f_min) and 0.0 <= self.f_min <= self.f_max):
            raise ValueError(f"WrenchQpConfig: need 0 <= f_min <= f_max, got {self.f_min}, "
                             f"{self.f_max}")
        from panther_drake.control.qp import QP_SOLVERS

        if self.solver not in QP_SOLVERS:
            raise ValueError(f"WrenchQpConfig.solver must be one of {QP_SOLVERS}, got "
                             f"{self.solver!r}")
        return self

    def params(self, torque_limit: np.ndarray) -> "WrenchQpParams":
        """The numbers for the compiled law, with the joint torques ``torque_limit`` (12,
        N m) the stance legs may use (the fraction applied here)."""
        self.validate()
        tau = np.asarray(torque_limit, dtype=float)
        if tau.shape != (12,) or not np.all(tau > 0.0):
            raise ValueError(f"WrenchQpConfig.params: torque_limit must be 12 positive "
                             f"torques, got {torque_limit!r}")
        return WrenchQpParams(np.asarray(self.q_force, dtype=float),
                              np.asarray(self.q_torque, dtype=float),
                              float(self.regularization), float(self.mu), float(self.f_min),
                              float(self.f_max), self.torque_fraction * tau)


class WrenchQpParams(NamedTuple):
    """:class:`WrenchQpConfig`'s numbers, for the compiled law."""

    q_force: np.ndarray
    q_torque: np.ndarray
    regularization: float
    mu: float
    f_min: float
    f_max: float
    torque_limit: np.ndarray


@njit
def desired_wrench(x18: np.ndarray, p_d: np.ndarray, v_d: np.ndarray, R_d: np.ndarray,
                   w_d: np.ndarray, f_ff: np.ndarray, tau_ff: np.ndarray,
                   gains: WrenchGains) -> tuple[np.ndarray, np.ndarray]:
    """``(f_d (3, N, W), tau_d (3, N m, B))`` of (2.23)-(2.24) for the body state ``x18``
    ``[p_W, v_W, vec(R_WB), w_B]`` and the desired ``p_d``, ``v_d`` (W), ``R_d`` (``R_WB``),
    ``w_d`` (B), ``f_ff`` (W) and ``tau_ff`` (B)."""
    R = np.ascontiguousarray(x18[6:15].reshape((3, 3)).T)  # vec(R) is column-major
    e_p = x18[0:3] - p_d
    e_v = x18[3:6] - v_d
    M = mm(R_d.T.copy(), R)
    e_R = vee_skew3(M)  # (2.24): 1/2 (R_d^T R - R^T R_d)^vee
    e_w = x18[15:18] - mv(M.T.copy(), w_d)  # (2.24), with R^T R_d (module docstring)
    f_d = f_ff - gains.kp * e_p - gains.kd * e_v  # (2.23)
    tau_d = tau_ff - gains.kr * e_R - gains.kw * e_w  # (2.23)
    return f_d, tau_d


@njit
def wrench_qp_problem(x18: np.ndarray, kinematics: np.ndarray, com_B: np.ndarray,
                      contact: np.ndarray, f_d: np.ndarray, tau_d: np.ndarray,
                      params: WrenchQpParams
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(H, g, A, lb, ub)`` of (2.22) in the form ``min 1/2 f^T H f + g^T f, lb <= A f <=
    ub`` (:class:`~panther_drake.control.qp.QpProblem`): 12 variables, the GRFs on the
    feet (N, W); rows 0-11 the bounds of each component, then 4 pyramid faces per leg,
    then the 12 joint torques ``-J_i^T R^T f_i``.

    Args:
        x18: the body state (for ``R_WB``).
        kinematics: the legs' kinematics vector (84): the feet in B (m) and their
            Jacobians.
        com_B: the CoM in B (m) (:func:`com_offset`).
        contact: (4,) stance (1) or swing (0) per leg.
        f_d, tau_d: the desired wrench (N, W; N m, B) of :func:`desired_wrench`.
        params: weights and bounds.

    Raises:
        ValueError: NaN or inf in an input.
    """
    if not (all_finite(x18) and all_finite(kinematics) and all_finite(contact)
            and all_finite(f_d) and all_finite(tau_d) and all_finite(com_B)):
        raise ValueError("wrench QP: an input contains NaN or inf")
    R = np.ascontiguousarray(x18[6:15].reshape((3, 3)).T)
    p_BF = kinematics[0:12].reshape((4, 3)) - com_B.reshape((1, 3))
    # The wrench map W f = [sum f_i (W); R^T sum r_i x f_i (B)], r_i = R (p_BF,i - c_B):
    # R^T (r x f) = (p_BF - c_B) x (R^T f): the torque rows of leg i are hat(.) R^T.
    Wm = np.zeros((6, 12))
    for i in range(4):
        px, py, pz = p_BF[i, 0], p_BF[i, 1], p_BF[i, 2]
        for a in range(3):
            Wm[a, 3 * i + a] = 1.0
            Wm[3, 3 * i + a] = py * R[a, 2] - pz * R[a, 1]
            Wm[4, 3 * i + a] = pz * R[a, 0] - px * R[a, 2]
            Wm[5, 3 * i + a] = px * R[a, 1] - py * R[a, 0]
    q = np.empty(6)
    q[0:3] = params.q_force
    q[3:6] = params.q_torque
    w = np.empty(6)
    w[0:3] = f_d
    w[3:6] = tau_d
    H = np.zeros((12, 12))
    g = np.zeros(12)
    for r in range(6):
        for j in range(12):
            wq = q[r] * Wm[r, j]
            g[j] -= 2.0 * wq * w[r]
            for k in range(12):
                H[j, k] += 2.0 * wq * Wm[r, k]
    for j in range(12):
        H[j, j] += 2.0 * params.regularization
    A = np.zeros((WRENCH_QP_ROWS, 12))
    lb = np.zeros(WRENCH_QP_ROWS)
    ub = np.zeros(WRENCH_QP_ROWS)
    mu = params.mu
    for i in range(4):
        stance = contact[i] > 0.5
        for a in range(3):
            A[3 * i + a, 3 * i + a] = 1.0
        if stance:  # swing legs keep lb = ub = 0 on all three components
            lim = mu * params.f_max
            lb[3 * i], ub[3 * i] = -lim, lim
            lb[3 * i + 1], ub[3 * i + 1] = -lim, lim
            lb[3 * i + 2], ub[3 * i + 2] = params.f_min, params.f_max
        row = 12 + 4 * i
        for s in range(2):  # |f_x|, |f_y| <= mu f_z: +-f_t - mu f_z <= 0
            for sign in (1.0, -1.0):
                A[row, 3 * i + s] = sign
                A[row, 3 * i + 2] = -mu
                lb[row], ub[row] = -1e20, 0.0
                row += 1
        # Joint torques -J_i^T R^T f_i: row j of leg i is -(R J_i[:, j])^T.
        J = kinematics[12 + 9 * i: 21 + 9 * i].reshape((3, 3))
        for j in range(3):
            r = 28 + 3 * i + j
            for a in range(3):
                A[r, 3 * i + a] = -(R[a, 0] * J[0, j] + R[a, 1] * J[1, j] + R[a, 2] * J[2, j])
            lim = params.torque_limit[3 * i + j] if stance else 1e20
            lb[r], ub[r] = -lim, lim
    return H, g, A, lb, ub


@njit
def net_wrench_of(x18: np.ndarray, p_BF: np.ndarray, forces: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The wrench of the GRFs ``forces`` (12, N, W) on feet at ``p_BF`` ((4, 3), B,
    relative to the CoM) as the QP sees it: ``(sum f_i (W), R^T sum r_i x f_i (B))``."""
    R = np.ascontiguousarray(x18[6:15].reshape((3, 3)).T)
    F = np.zeros(3)
    tau_B = np.zeros(3)
    for i in range(4):
        f_B = mv(R.T.copy(), forces[3 * i: 3 * i + 3])
        F += forces[3 * i: 3 * i + 3]
        p = p_BF[i]
        tau_B[0] += p[1] * f_B[2] - p[2] * f_B[1]
        tau_B[1] += p[2] * f_B[0] - p[0] * f_B[2]
        tau_B[2] += p[0] * f_B[1] - p[1] * f_B[0]
    return F, tau_B


def solve_wrench_qp(solver: QpSolver, x18: np.ndarray, kinematics: np.ndarray,
                    com_B: np.ndarray, contact: np.ndarray, f_d: np.ndarray,
                    tau_d: np.ndarray, params: WrenchQpParams,
                    problem_law=wrench_qp_problem
                    ) -> tuple[np.ndarray, bool, str, int, float]:
    """Solve (2.22): ``(forces (12), success, status, iterations, solve time (s))``.

    Never raises on a failed solve (the caller keeps its last feasible forces); raises
    ``ValueError`` on NaN or inf inputs.  ``problem_law`` is :func:`wrench_qp_problem`
    or its compiled entry point (:func:`panther_drake.jit.specialize`).
    """
    H, g, A, lb, ub = problem_law(x18, kinematics, com_B, contact, f_d, tau_d, params)
    res = solver.solve(QpProblem(H, g, A, lb, ub))
    return res.z, res.success, res.status, res.iterations, res.solve_time
