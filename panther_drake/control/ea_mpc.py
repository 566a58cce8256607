"""Euler-angle MPC (EA-MPC), the baseline of Sections 3.1 and 3.3.3.

The same horizon QP as the RF-MPC (:mod:`panther_drake.control.rf_mpc`: cost
(3.31), force constraints (3.40), decay, condensing), but with the Z-Y-X Euler
angles ``Theta = [roll, pitch, yaw]`` of (3.1) as the orientation state, in the
manner of the convex MPC the thesis compares against:

    x = [p_W, v_W, Theta, w_W]   (12),   w_W the *world* angular velocity.

Dynamics, linearized about the operating point (the measured state and the
previous force ``u_op``) with the **full** ``T_Theta`` of (3.2) (no small-angle
simplification of roll and pitch):

- ``Theta_dot = T_Theta^{-1}(Theta) w_W`` (3.3), linearized in ``Theta`` and
  ``w_W``, including the derivative of ``T_Theta^{-1}`` with respect to pitch
  and yaw (``rate_jacobian=True``, the default: the first-order Taylor
  expansion); with ``rate_jacobian=False`` the matrix is frozen at the operating
  point, ``Theta_{k+1} = Theta_k + dt T_Theta^{-1}(Theta_op) w_k``, the way the
  convex MPC [29] the thesis builds its EA-MPC on treats its (small-angle)
  ``R_z(psi)^T`` -- here with the full ``T_Theta``;
- ``d/dt (I_W w_W) = tau - w_W x I_W w_W`` with the world inertia
  ``I_W = R_op I_B R_op^T`` frozen over the horizon;
- ``p, v`` as in the RF-MPC.

The reference orientation enters as Euler angles too: ``Theta_d`` is extracted
from ``R_d`` (Drake's Z-Y-X extraction, pitch in [-pi/2, pi/2]) and each of its
angles is replaced by the representative nearest the measured angle (a 2 pi
shift, :func:`wrap_angle`), so the cost (3.31) sees ``Theta - Theta_d`` in
Euler coordinates -- no rotation-matrix error anywhere, no clamping, no
regularization.  (Without that 2 pi shift a reference with roll = yaw = pi,
which is what the extraction returns for pitch beyond pi/2, makes the raw
difference jump by 2 pi whenever the measured roll crosses +-pi: a wrapping
bug, not the singularity, that breaks the controller at every pitch.)

Near pitch = +-pi/2 ``T_Theta^{-1}`` blows up (``kappa^{-1}`` of (3.4) tends to
0); exactly at it the model does not exist, and :meth:`EaMpc.solve` reports
the failure and falls back on the previous plan, as for a failed QP.
"""

from __future__ import annotations

import math
import time

import numpy as np

from panther_drake.control.mpc_qp import HorizonProblem, condense
from panther_drake.control.qp import QpSolver, make_qp_solver
from panther_drake.control.rf_mpc import (
    MpcReference,
    MpcSolution,
    RfMpcConfig,
    check_forces,
    check_reference,
    check_state18,
    fallback_solution,
    force_bounds,
)
from panther_drake.dynamics.srb import SrbParams
from panther_drake.math.so3 import (
    euler_rate_matrix_inverse,
    euler_zyx_from_rotation,
    hat,
    rotation_from_euler_zyx,
)

__all__ = ["EaMpc", "euler_rate_inverse_jacobian", "linearize_srb_euler", "wrap_angle"]

_I3 = np.eye(3)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi) (rad)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def euler_rate_inverse_jacobian(theta: np.ndarray, w_W: np.ndarray) -> np.ndarray:
    """``d (T_Theta^{-1}(Theta) w_W) / d Theta`` (3, 3), from (3.3).

    ``T_Theta^{-1}`` depends on pitch and yaw only, so the roll column is zero.
    """
    _, th, ps = (float(a) for a in theta)
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    if abs(ct) < 1e-12:
        raise ValueError("Euler-angle model singular at pitch = +-pi/2")
    d_pitch = np.array([[cp * st / ct**2, sp * st / ct**2, 0.0], [0.0, 0.0, 0.0],
                        [cp / ct**2, sp / ct**2, 0.0]])
    d_yaw = np.array([[-sp / ct, cp / ct, 0.0], [-cp, -sp, 0.0],
                      [-sp * st / ct, cp * st / ct, 0.0]])
    return np.column_stack([np.zeros(3), d_pitch @ w_W, d_yaw @ w_W])


def linearize_srb_euler(
    p_op: np.ndarray, theta_op: np.ndarray, w_W_op: np.ndarray, u_op: np.ndarray,
    p_feet: np.ndarray, params: SrbParams, dt: float, rate_jacobian: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete affine dynamics ``x+ = A x + B du + d`` of the EA-MPC, about the
    operating point; ``x = [p, v, Theta, w_W]``, ``du = u - u_op`` (forward Euler).

    ``rate_jacobian=False`` drops ``d(T_Theta^{-1} w)/dTheta`` (the Euler rows
    become ``Theta+ = Theta + dt T_Theta^{-1}(Theta_op) w``)."""
    u = np.asarray(u_op, dtype=float).reshape(4, 3)
    feet = np.asarray(p_feet, dtype=float).reshape(4, 3)
    theta_op = np.asarray(theta_op, dtype=float)
    w = np.asarray(w_W_op, dtype=float)
    T_inv = euler_rate_matrix_inverse(theta_op)  # (3.3)
    J = euler_rate_inverse_jacobian(theta_op, w) if rate_jacobian else np.zeros((3, 3))
    R_op = rotation_from_euler_zyx(*theta_op)
    I_W = R_op @ params.inertia_B @ R_op.T
    I_W_inv = R_op @ params.inertia_B_inv @ R_op.T
    r = feet - np.asarray(p_op, dtype=float)[None, :]
    r_hat = hat(r)
    F_op = u.sum(axis=0)
    tau_op = np.einsum("lij,lj->i", r_hat, u)
    C_w = hat(I_W @ w) - hat(w) @ I_W  # d(-w x I w)/dw
    A = np.eye(12)
    B = np.zeros((12, 12))
    d = np.zeros(12)
    A[0:3, 3:6] = dt * _I3
    B[3:6, :] = (dt / params.mass) * np.tile(_I3, (1, 4))
    d[3:6] = dt * (F_op / params.mass + params.a_g)
    A[6:9, 6:9] = _I3 + dt * J
    A[6:9, 9:12] = dt * T_inv
    d[6:9] = -dt * J @ theta_op
    A[9:12, 0:3] = dt * I_W_inv @ hat(F_op)  # d tau / d p = sum hat(u_i)
    A[9:12, 9:12] = _I3 + dt * I_W_inv @ C_w
    B[9:12, :] = dt * I_W_inv @ r_hat.transpose(1, 0, 2).reshape(3, 12)
    d[9:12] = dt * I_W_inv @ (tau_op - hat(F_op) @ p_op - np.cross(w, I_W @ w) - C_w @ w)
    return A, B, d


class EaMpc:
    """The Euler-angle MPC; same interface as :class:`~panther_drake.control.rf_mpc.RfMpc`.

    ``config.scheme`` is ignored: the EA-MPC is linearized about the operating
    point (as used for the thesis' comparisons).  ``rate_jacobian`` selects the
    Euler-rate linearization (see the module docstring).
    """

    def __init__(self, config: RfMpcConfig, params: SrbParams, solver: QpSolver | None = None,
                 rate_jacobian: bool = True) -> None:
        self.config = config
        self.params = params
        self.qp_solver = solver or make_qp_solver(config.solver)
        self.rate_jacobian = bool(rate_jacobian)

    def build(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference) -> HorizonProblem:
        cfg, prm = self.config, self.params
        p, v, R, w_B = check_state18(x18)
        u_op = check_forces(u_op)
        check_reference(ref, cfg.horizon)
        N, dt = cfg.horizon, cfg.dt
        theta = euler_zyx_from_rotation(R)
        w_W = R @ w_B
        A = np.empty((N, 12, 12))
        B = np.empty((N, 12, 12))
        d = np.empty((N, 12))
        for k in range(N):  # only the footholds change along the horizon
            A[k], B[k], d[k] = linearize_srb_euler(p, theta, w_W, u_op, ref.p_feet[k], prm, dt,
                                                   self.rate_jacobian)
        x0 = np.concatenate([p, v, theta, w_W])
        f = np.empty((N, 12))
        f[:, 0:3] = ref.p[1:]
        f[:, 3:6] = ref.v[1:]
        for k in range(1, N + 1):
            theta_d = euler_zyx_from_rotation(ref.R[k])
            f[k - 1, 6:9] = theta + wrap_angle(theta_d - theta)  # nearest representative
            f[k - 1, 9:12] = ref.R[k] @ ref.w[k]  # desired world angular velocity
        E = np.tile(np.eye(12), (N, 1, 1))
        gam = cfg.gamma ** np.arange(N + 1)
        W = np.outer(gam[1:], np.asarray(cfg.q, dtype=float))
        W[-1] = gam[N] * cfg.q_final
        Ru = np.outer(gam[:N], np.tile(np.asarray(cfg.r, dtype=float), 4))
        u_lin = np.tile(u_op, (N, 1))
        fz_min, fz_max = force_bounds(cfg, ref.contact, prm.mass * prm.gravity)
        return HorizonProblem(A=A, B=B, d=d, x0=x0, E=E, f=f, W=W, Ru=Ru, g=ref.u - u_lin,
                              u_lin=u_lin, contact=ref.contact, frames=ref.frames,
                              mu=cfg.mu, fz_min=fz_min, fz_max=fz_max)

    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | None = None) -> MpcSolution:
        """One EA-MPC step; ValueError on bad input, never on a QP failure or at
        the Euler-angle singularity (status text says which)."""
        t0 = time.perf_counter()
        check_state18(x18)
        try:
            h = self.build(x18, u_op, ref)
        except ValueError as e:
            if "singular" not in str(e):
                raise
            sol = fallback_solution(previous, ref, f"model failed: {e}", self.qp_solver.name)
            sol.step_time = time.perf_counter() - t0
            return sol
        cq = condense(h)
        res = self.qp_solver.solve(cq.qp)
        if not res.success:
            sol = fallback_solution(previous, ref, f"qp failed: {res.status}", res.solver)
            sol.qp_time, sol.iterations = res.solve_time, res.iterations
            sol.step_time = time.perf_counter() - t0
            return sol
        u_plan = h.u_lin + cq.forces(res.z)
        u_plan[~np.repeat(ref.contact, 3, axis=1)] = 0.0
        X = np.vstack([h.x0, cq.states(res.z)])
        R_pred = np.array([rotation_from_euler_zyx(*th) for th in X[:, 6:9]])
        return MpcSolution(
            u=u_plan[0].copy(), u_plan=u_plan, x_pred=X, R_pred=R_pred, success=True,
            status=res.status, solver=res.solver, qp_time=res.solve_time,
            step_time=time.perf_counter() - t0, num_vars=cq.qp.num_vars,
            iterations=res.iterations,
        )
