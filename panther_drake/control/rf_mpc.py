"""Representation-free MPC (RF-MPC), Section 3.2.

Read top to bottom, one MPC step is

1. :func:`linearize_srb` -- the variation-based linearization of the SRB model
   (3.8) about an operating point: the rotation rows (3.15)-(3.25) in
   :func:`_rotation_rows`; the discrete affine dynamics (3.29)-(3.30) with the
   angular-velocity rows (3.16)-(3.17), (3.26)-(3.28) in
   :func:`_operating_point_rows` (what the operating point fixes) and
   :func:`_foothold_rows` (the torque of ``u_op`` about the footholds), for every
   horizon step by :func:`_linearize`;
2. :func:`_tracking_cost` -- the cost (3.31)-(3.38) with the linearized
   orientation error (3.36); decay ``gamma`` and terminal weights (3.41a) are
   fixed by the configuration (:class:`RfMpc`);
3. :func:`force_bounds` and the QP (3.40)-(3.43), condensed by
   :func:`panther_drake.control.mpc_qp.condense` and solved by a back end of
   :mod:`panther_drake.control.qp`;
4. the applied force ``u_lin,0 + du_0`` and the predicted rotations (3.9).

The laws are numba kernels (``panther_drake.jit.njit``): array code citing the
equations, compiled.  :meth:`RfMpc.solve` runs them in two compiled calls, one
before the QP (:func:`_step_qp`: the input checks, linearization, cost, bounds,
condensing) and one after (:func:`_solution`), and hands the QP's arrays to the back
end as they are (:meth:`~panther_drake.control.qp.QpSolver.solve_arrays`): every
array returned from a compiled call costs most of a microsecond, every Python-side
check or wrapper more.  The reference is one packed vector (:class:`MpcReference`,
the layout of the GaitScheduler's ``reference`` port), checked for NaN and inf by the
compiled step.  :meth:`RfMpc.build` and :func:`~panther_drake.control.mpc_qp.condense`
expose the same kernels stage by stage.  The MPC holds no state: everything that
changes between steps is an argument.

Frames and units: world frame W (z up); ``p`` (m) and ``v`` (m/s) CoM
position and velocity in W; ``R = R_WB``; ``w`` (rad/s) the body angular
velocity in B; forces ``u`` (N) world-frame, legs FL, FR, HL, HR; foot
positions (m) in W.  MPC state (3.29): ``x = [p, v, xi, w_B]`` where
``R ~= R_lin (I + hat(xi))`` (3.9).

**Erratum in (3.16) and (3.28).**  With ``R = R_op (I + dR)``,
``R^T tau = R_op^T tau + dR^T (R_op^T tau_op)``: the second term of (3.16) and
the first term of ``C_w^xi`` in (3.28) need the *body-frame* torque
``R_op^T tau_op``, not ``tau_op`` as printed.  :func:`linearize_srb` uses the
corrected form; the printed one is kept behind ``torque_in_body_frame=False``
only so that the second-order test can show it is wrong (first-order error).

**A second slip, found by the same test.**  (3.16) linearizes the gyroscopic
term ``-hat(w) I w`` in the transported variation ``dw`` of (3.11), as if
``w = w_op + dw``; but by (3.12) ``w = w_op + dw - dR w_op``.  Substituting
(3.19) then leaves the term ``-(hat(I w_op) - hat(w_op) I) hat(w_op) xi`` in
``C_w^xi`` of (3.28), a spurious first-order dependence on ``xi``: the state
``w`` is the body angular velocity itself, and ``-hat(w) I w`` does not depend
on ``R`` at all.  Linearizing it directly in ``w - w_op`` (as here) makes the
one-step prediction second-order accurate; with the printed term it is only
first order whenever ``w_op != 0``.

**Two linearization schemes (Section 3.3.4).**  ``scheme="operating_point"``
(scheme 2, the default, LTI): every step is linearized about the measured
state and the previous force ``u_op``, ``xi`` lives in the tangent space at
``R_op`` and ``u_k = u_op + du_k``.  ``scheme="reference"`` (scheme 1, LTV):
step ``k`` is linearized about the reference ``(x_d,k, u_d,k)``, ``xi_k``
lives at ``R_d,k`` and ``u_k = u_d,k + du_k``; (3.23) then picks up the
transport ``R_d,k+1^T R_d,k`` between consecutive tangent spaces.

A QP failure never raises: :meth:`RfMpc.solve` returns the previous plan
shifted by one step with ``success=False`` (Fig. 3.7: ``u_op`` in the state).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from panther_drake.control.mpc_qp import (
    HorizonProblem,
    condense_arrays,
    predict_states,
)
from panther_drake.control.qp import QpSolver, make_qp_solver
from panther_drake.dynamics.srb import SrbParams, net_wrench, rotation_of_state
from panther_drake.jit import all_finite, njit, specialize
from panther_drake.math.so3 import (
    cross3,
    hat3,
    log3,
    log_so3,
    mm,
    mv,
    orthonormalize,
    vee_skew3,
)

__all__ = [
    "SCHEMES",
    "MpcReference",
    "MpcSolution",
    "RfMpc",
    "RfMpcConfig",
    "check_forces",
    "check_reference",
    "check_state18",
    "fallback_solution",
    "force_bounds",
    "linearize_srb",
    "psi_prediction_error",
    "reference_size",
    "table_b1",
]

SCHEMES: tuple[str, ...] = ("operating_point", "reference")


# --------------------------------------------------------------------------
# Configuration: Table B.1
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class RfMpcConfig:
    """RF-MPC settings.  Weights are diagonals in the order of (3.29).

    Attributes:
        horizon: N, prediction steps (Table B.1 ``N_hor``).
        dt: prediction step (s) (Table B.1 ``T_pred``).
        gamma: decay factor in (0, 1] of (3.41a).
        q: stage state weights ``[Q_p (3), Q_pdot (3), Q_R (3), Q_w (3)]``.
        q_terminal: terminal weights, same layout (Table B.1 values in
            parenthesis; where none is given the stage weight is used).
        r: force weights ``[R_ux, R_uy, R_uz]`` (per leg), 1/N^2.
        mu: friction pyramid coefficient (3.40); ``None`` removes all force
            constraints (feet glued, Fig. 3.1).  The thesis does not give mu
            for the simulations; 0.6 is a safe default (the author's code used
            an optimistic 1.0).
        fz_min: minimum normal force of a stance foot (N), >= 0 (3.40).
        fz_max_factor: maximum normal force as a multiple of ``M g / n_stance``
            at each step (the author's code used 3).
        fz_max: absolute maximum normal force (N); overrides the factor.
        scheme: ``"operating_point"`` (LTI, scheme 2) or ``"reference"`` (LTV).
        solver: QP back end (:data:`panther_drake.control.qp.QP_SOLVERS`).
    """

    horizon: int = 6
    dt: float = 0.08
    gamma: float = 1.0
    q: tuple[float, ...] = (1e5, 2e5, 3e5, 5e2, 1e3, 1e3, 1e3, 1e4, 8e2, 40, 40, 10)
    q_terminal: tuple[float, ...] | None = None
    r: tuple[float, float, float] = (0.1, 0.2, 0.1)
    mu: float | None = 0.6
    fz_min: float = 0.0
    fz_max_factor: float = 3.0
    fz_max: float | None = None
    scheme: str = "operating_point"
    solver: str = "daqp"

    def __post_init__(self) -> None:
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {self.horizon}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive (s), got {self.dt}")
        if not (0.0 < self.gamma <= 1.0):
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        for name, w, n in (("q", self.q, 12), ("q_terminal", self.q_terminal, 12),
                           ("r", self.r, 3)):
            if w is None:
                continue
            a = np.asarray(w, dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name} must be {n} finite non-negative weights, got {w}")
        if np.any(np.asarray(self.r) <= 0):
            raise ValueError("force weights r must be positive (the QP must be strictly convex)")
        if self.mu is not None and not (np.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"mu must be positive or None, got {self.mu}")
        if not (np.isfinite(self.fz_min) and self.fz_min >= 0):
            raise ValueError(f"fz_min must be >= 0 (3.40), got {self.fz_min}")
        fz_max = self.fz_max if self.fz_max is not None else np.inf
        if self.fz_max is not None and not fz_max > 0:
            raise ValueError(f"fz_max must be positive, got {self.fz_max}")
        if self.fz_max is not None and self.fz_max < self.fz_min:
            raise ValueError(f"infeasible force bounds: fz_max {self.fz_max} < fz_min "
                             f"{self.fz_min} (3.40)")
        if not self.fz_max_factor > 0:
            raise ValueError(f"fz_max_factor must be positive, got {self.fz_max_factor}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")

    @property
    def q_final(self) -> np.ndarray:
        return np.asarray(self.q if self.q_terminal is None else self.q_terminal, dtype=float)


def table_b1(name: str, **overrides) -> RfMpcConfig:
    """RF-MPC weights of Table B.1 (simulations) by column name.

    ``name`` is ``"pose"`` (Sim. Pose), ``"trot"`` (Sim. TrotWalk), ``"bound"``
    (Sim. Bound) or ``"acro"`` (Acro. Mnvr.); ``overrides`` replace fields.
    """
    if name == "pose":
        cfg = dict(  # Table B.1, Sim. Pose
            q=(3e5, 5e5, 2e5, 10, 8, 10, 5e2, 2e3, 1e3, 2, 4, 3),
            q_terminal=(1e5, 1e5, 1e5, 30, 30, 30, 5e2, 3e3, 1e3, 2, 4, 3),
            r=(0.1, 0.1, 0.1), horizon=7, gamma=1.0, dt=0.05,
        )
    elif name == "trot":
        cfg = dict(  # Table B.1, Sim. TrotWalk
            q=(1e5, 2e5, 3e5, 5e2, 1e3, 1e3, 1e3, 1e4, 8e2, 40, 40, 10),
            r=(0.1, 0.2, 0.1), horizon=6, gamma=1.0, dt=0.08,
        )
    elif name == "bound":
        cfg = dict(  # Table B.1, Sim. Bound
            q=(8e4, 5e4, 3e6, 4e3, 5e2, 7e2, 8e3, 5e5, 8e3, 2e2, 1e2, 2e2),
            q_terminal=(8e4, 5e4, 3e6, 5e2, 5e2, 5e2, 8e3, 5e4, 8e3, 2e2, 1e2, 2e2),
            r=(0.2, 0.2, 0.2), horizon=6, gamma=0.9, dt=0.01,
        )
    elif name == "acro":
        cfg = dict(  # Table B.1, Acro. Mnvr.
            q=(5e6, 5e6, 5e6, 5e3, 5e3, 5e3, 1e6, 1e6, 1e6, 5e3, 5e3, 5e3),
            r=(0.1, 0.1, 0.1), horizon=7, gamma=0.9, dt=0.01,
        )
    else:
        raise ValueError(f"unknown Table B.1 column {name!r}; choose pose, trot, bound or acro")
    cfg.update(overrides)
    return RfMpcConfig(**cfg)


# --------------------------------------------------------------------------
# Linearization (3.9)-(3.30)
# --------------------------------------------------------------------------
@njit
def _rotation_rows(M: np.ndarray, w: np.ndarray,
                   dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of ``xi`` in (3.30): ``xi_{k+1} = A_xixi xi_k + A_xiw w_k + d_xi``.

    (3.15) with (3.19), vectorized (3.20)-(3.21), stepped by forward Euler (3.22) with
    ``xi_{k+1}`` in the tangent space at ``R_b`` and ``M = R_b^T R_op``:
    ``R_b (I + hat(xi_{k+1})) = R_op (I + hat(xi_k)) (I + dt hat(w_k))``, i.e.
    (3.23)-(3.24) ``hat(xi_{k+1}) ~ M - I + M hat(xi) (I + dt hat(w_op)) + dt M hat(w)``
    to first order, of which ``N^+ vec(.)`` (3.25) keeps the vee of the skew part.
    The Kronecker products (3.18)-(3.21) evaluate in closed form with

        vee(skew(M hat(v))) = P v,  P = (tr(M) I - M^T) / 2,
        vee(skew(M hat(xi) hat(w))) = -(hat(M w) / 2 + vee(skew M) w^T) xi.

    Scheme 2 has ``R_b = R_op``, ``M = I``: ``P = I``, ``d_xi = 0`` and this is
    exactly (3.25), ``A_xixi = I - dt hat(w_op) / 2``, ``A_xiw = dt I``.
    """
    P = 0.5 * (np.trace(M) * np.eye(3) - M.T)
    d_xi = vee_skew3(M)
    Mw_hat = hat3(mv(M, w))
    A_xixi = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A_xixi[i, j] = P[i, j] - dt * (0.5 * Mw_hat[i, j] + d_xi[i] * w[j])
    return A_xixi, dt * P, d_xi


@njit
def _operating_point_rows(p: np.ndarray, R: np.ndarray, w: np.ndarray, u: np.ndarray,
                          M: np.ndarray, inertia: np.ndarray, inertia_inv: np.ndarray,
                          mass: float, a_g: np.ndarray, dt: float, A: np.ndarray,
                          B: np.ndarray, d: np.ndarray) -> None:
    """The part of (3.29)-(3.30), ``x+ = A x + B du + d`` with ``x = [p, v, xi, w]`` and
    ``du = u - u_op``, that does not depend on the footholds, into ``A`` (12, 12), ``B``
    (12, 12), ``d`` (12,), linearized about ``(p, R, w, u)`` with ``xi+`` in the tangent
    space of ``R_b`` (``M = R_b^T R``, see :func:`_rotation_rows`):

    - ``p+ = p + dt v``, ``v+ = v + dt (F / M + a_g)``, ``F = sum_i (u_op,i + du_i)``;
    - the ``xi`` rows (3.25);
    - of ``w+ = w + dt I^-1 (...)`` (3.27): ``C^w = hat(I w_op) - hat(w_op) I`` (the
      linearized gyroscopic term), ``C^dp = R^T sum_i hat(u_i)`` (the torque of u_op
      about a moved CoM) and the part ``hat(w_op) I w_op - C^dp p_op`` of ``C^c`` (3.28).

    :func:`_foothold_rows` adds the rest.
    """
    A[:, :] = 0.0
    B[:, :] = 0.0
    d[:] = 0.0
    for i in range(12):
        A[i, i] = 1.0
    F = u[0:3] + u[3:6] + u[6:9] + u[9:12]
    for i in range(3):
        A[i, 3 + i] = dt
        for leg in range(4):
            B[3 + i, 3 * leg + i] = dt / mass
    d[3:6] = (dt / mass) * F + dt * a_g
    A[6:9, 6:9], A[6:9, 9:12], d[6:9] = _rotation_rows(M, w, dt)
    Iw = mv(inertia, w)
    C_w = hat3(Iw) - mm(hat3(w), inertia)
    C_p = mm(R.T, hat3(F))
    dt_I_inv = dt * inertia_inv
    A[9:12, 0:3] = mm(dt_I_inv, C_p)
    A[9:12, 9:12] += mm(dt_I_inv, C_w)
    d[9:12] = mv(dt_I_inv, cross3(w, Iw) - mv(C_p, p))


@njit
def _foothold_rows(p: np.ndarray, R: np.ndarray, u: np.ndarray, feet: np.ndarray,
                   body_torque: bool, dt_I_inv: np.ndarray, A: np.ndarray, B: np.ndarray,
                   d: np.ndarray) -> None:
    """The footholds' part of (3.27)-(3.28), added to the rows of ``w+`` of ``A``, ``B``,
    ``d`` (``dt_I_inv = dt I^-1``): the torque ``tau_op = sum_i r_i x u_op,i`` (3.7),
    ``r_i = p_i^f - p``, enters ``C^c`` as ``R^T tau_op`` and ``C^xi = hat(R^T tau_op)``;
    and ``C^du = R^T [hat(r_1) .. hat(r_4)]``.

    Both slips of the printed (3.16)/(3.28) are fixed (module docstring): ``C^xi`` is
    ``hat(R^T tau_op)`` (``(I x b^T) N = hat(b)``), ``hat(tau_op)`` as printed with
    ``body_torque=False``; and it has no ``- C^w hat(w_op)`` term, since the
    gyroscopic term depends on ``w`` only.
    """
    _, tau = net_wrench(p, feet, u.reshape((4, 3)))
    tau_B = mv(R.T, tau)
    A[9:12, 6:9] = mm(dt_I_inv, hat3(tau_B if body_torque else tau))
    d[9:12] += mv(dt_I_inv, tau_B)
    r_hat = np.zeros((3, 12))  # [hat(r_1) .. hat(r_4)]
    for leg in range(4):
        rx, ry, rz = feet[leg, 0] - p[0], feet[leg, 1] - p[1], feet[leg, 2] - p[2]
        r_hat[0, 3 * leg + 1], r_hat[0, 3 * leg + 2] = -rz, ry
        r_hat[1, 3 * leg + 0], r_hat[1, 3 * leg + 2] = rz, -rx
        r_hat[2, 3 * leg + 0], r_hat[2, 3 * leg + 1] = -ry, rx
    B[9:12, :] = mm(mm(dt_I_inv, R.T), r_hat)


@njit
def _at(a: np.ndarray, k: int) -> int:
    """Row ``k`` of a batch, or row 0 of a batch of one (broadcast)."""
    return k if a.shape[0] > 1 else 0


@njit
def _linearize(p, R, w, u, feet, R_next, body_torque, inertia, inertia_inv, mass, a_g, dt):
    """(3.29)-(3.30) over a batch: ``p`` (K, 3), ``R`` (K, 3, 3), ``w`` (K, 3), ``u``
    (K, 12), ``feet`` (K, 4, 3), ``R_next`` (K, 3, 3) or None (scheme 2: ``R_b = R``);
    a batch of one is broadcast.  Returns ``A``, ``B`` (K, 12, 12), ``d`` (K, 12).

    With one operating point for all K (the LTI scheme 2 over a horizon) only the
    footholds change, and :func:`_operating_point_rows` runs once."""
    K = max(p.shape[0], R.shape[0], w.shape[0], u.shape[0], feet.shape[0])
    one_point = max(p.shape[0], R.shape[0], w.shape[0], u.shape[0]) == 1
    if R_next is not None:
        K = max(K, R_next.shape[0])
        one_point = one_point and R_next.shape[0] == 1
    A = np.empty((K, 12, 12))
    B = np.empty((K, 12, 12))
    d = np.empty((K, 12))
    A_op, B_op, d_op = np.empty((12, 12)), np.empty((12, 12)), np.empty(12)
    dt_I_inv = dt * inertia_inv
    for k in range(K):
        pk, Rk, uk, fk = p[_at(p, k)], R[_at(R, k)], u[_at(u, k)], feet[_at(feet, k)]
        if k > 0 and one_point and np.array_equal(fk, feet[_at(feet, k - 1)]):
            A[k], B[k], d[k] = A[k - 1], B[k - 1], d[k - 1]  # same footholds: same rows
            continue
        if k == 0 or not one_point:
            M = np.eye(3) if R_next is None else mm(R_next[_at(R_next, k)].T, Rk)
            _operating_point_rows(pk, Rk, w[_at(w, k)], uk, M, inertia, inertia_inv, mass,
                                  a_g, dt, A_op, B_op, d_op)
        A[k], B[k], d[k] = A_op, B_op, d_op
        _foothold_rows(pk, Rk, uk, fk, body_torque, dt_I_inv, A[k], B[k], d[k])
    return A, B, d


def _as_batch(a: np.ndarray, shape: tuple[int, ...], name: str) -> tuple[np.ndarray, bool]:
    """``a`` as a float array ``(K, *shape)`` (K = 1 if unbatched) and whether it was batched."""
    a = np.asarray(a, dtype=float)
    batched = a.ndim == len(shape) + 1
    if a.shape[batched:] != shape or a.ndim > len(shape) + 1:
        raise ValueError(f"linearize_srb: {name} must be {shape} or (K, *{shape}), "
                         f"got {a.shape}")
    return np.ascontiguousarray(a if batched else a[None]), batched


def linearize_srb(
    p_op: np.ndarray,
    R_op: np.ndarray,
    w_op: np.ndarray,
    u_op: np.ndarray,
    p_feet: np.ndarray,
    params: SrbParams,
    dt: float,
    R_next: np.ndarray | None = None,
    torque_in_body_frame: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete affine SRB dynamics ``x+ = A x + B du + d`` of (3.30).

    Linearized about the operating point ``(p_op, R_op, w_op, u_op)`` with
    feet ``p_feet`` (4, 3); ``x = [p, v, xi, w_B]`` with ``R = R_op(I + hat(xi))``
    (3.9) and ``du = u - u_op``.  The velocity ``v`` enters linearly, so it
    needs no operating value.

    ``R_next`` is the rotation whose tangent space holds ``xi_{k+1}`` (default
    ``R_op``, the LTI scheme 2 of (3.25); the LTV scheme 1 passes ``R_d,k+1``).

    Returns ``A`` (12, 12), ``B`` (12, 12), ``d`` (12,).  Every argument may
    also carry a leading batch axis K (``p_op`` (K, 3), ``R_op`` (K, 3, 3),
    ``w_op`` (K, 3), ``u_op`` (K, 12), ``p_feet`` (K, 4, 3), ``R_next``
    (K, 3, 3)); then the results have a leading K.
    """
    p, b0 = _as_batch(p_op, (3,), "p_op")
    R, b1 = _as_batch(R_op, (3, 3), "R_op")
    w, b2 = _as_batch(w_op, (3,), "w_op")
    u, b3 = _as_batch(u_op, (12,), "u_op")
    feet, b4 = _as_batch(p_feet, (4, 3), "p_feet")
    batched = b0 or b1 or b2 or b3 or b4
    Rb = None
    if R_next is not None:
        Rb, b5 = _as_batch(R_next, (3, 3), "R_next")
        batched = batched or b5
    sizes = {a.shape[0] for a in (p, R, w, u, feet, Rb) if a is not None} - {1}
    if len(sizes) > 1:
        raise ValueError(f"linearize_srb: inconsistent batch sizes {sorted(sizes)}")
    A, B, d = _linearize(p, R, w, u, feet, Rb, bool(torque_in_body_frame), params.inertia_B,
                         params.inertia_B_inv, params.mass, params.a_g, float(dt))
    if batched:
        return A, B, d
    return A[0], B[0], d[0]


# --------------------------------------------------------------------------
# The horizon problem (3.41): dynamics, cost (3.31)-(3.38), bounds (3.40)
# --------------------------------------------------------------------------
@njit
def _tracking_cost(R_lin: np.ndarray, p_d: np.ndarray, v_d: np.ndarray, R_d: np.ndarray,
                   w_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The state errors (3.32) of ``x_1..x_N`` as ``e_k = E_k x_k - f_k``: ``E``
    (N, 12, 12), ``f`` (N, 12), from the reference ``p_d, v_d, R_d, w_d`` (N+1, ...)
    and the tangent-space rotations ``R_lin`` (N+1, 3, 3, or one, broadcast):

    - ``e_p = p - p_d``, ``e_pdot = v - v_d``;
    - (3.36): ``e_R = log(R_d^T R_lin) + xi``;
    - (3.34): ``e_w = w - R^T R_d w_d`` with ``R = R_lin (I + hat(xi))`` to first
      order, ``R^T R_d w_d = b - hat(xi) b = b + hat(b) xi``, ``b = R_lin^T R_d w_d``.
    """
    N = p_d.shape[0] - 1
    E = np.zeros((N, 12, 12))
    f = np.empty((N, 12))
    for k in range(1, N + 1):
        RdT_Rl = mm(R_d[k].T, R_lin[_at(R_lin, k)])
        b = mv(RdT_Rl.T, w_d[k])
        f[k - 1, 0:3] = p_d[k]
        f[k - 1, 3:6] = v_d[k]
        f[k - 1, 6:9] = -log3(RdT_Rl)
        f[k - 1, 9:12] = b
        for i in range(12):
            E[k - 1, i, i] = 1.0
        E[k - 1, 9:12, 6:9] = -hat3(b)
    return E, f


@njit
def _horizon_problem(x, u_op, p_d, v_d, R_d, w_d, u_d, p_feet, lti, inertia, inertia_inv,
                     mass, a_g, dt):
    """Dynamics (3.30) and cost (3.31)-(3.38) of the N steps from the SRB state ``x``
    (3.6), in the chosen scheme:

    - scheme 2 (``lti``): every step about the measured ``(p, R, w)`` and ``u_op``, with
      the footholds of the step; ``R_lin = R``, ``u_lin = u_op``, ``xi_0 = 0`` (3.41d);
    - scheme 1: step k about the reference ``(x_d,k, u_d,k)`` with ``xi_{k+1}`` at
      ``R_d,k+1``; ``R_lin = R_d``, ``u_lin = u_d``, ``xi_0 = log(R_d,0^T R)``.

    Returns ``A, B, d, x0, E, f, g, u_lin, R_lin`` (``g = u_d - u_lin``, (3.38)).
    """
    N = u_d.shape[0]
    p, v, R, w = x[0:3].copy(), x[3:6].copy(), rotation_of_state(x), x[15:18].copy()
    if lti:
        A, B, d = _linearize(p.reshape((1, 3)), R.reshape((1, 3, 3)), w.reshape((1, 3)),
                             u_op.reshape((1, 12)), p_feet, None, True, inertia, inertia_inv,
                             mass, a_g, dt)
        R_lin = R.reshape((1, 3, 3)).copy()
        u_lin = np.empty((N, 12))
        u_lin[:] = u_op
        xi0 = np.zeros(3)
    else:
        A, B, d = _linearize(p_d[:N], R_d[:N], w_d[:N], u_d, p_feet, R_d[1:], True, inertia,
                             inertia_inv, mass, a_g, dt)
        R_lin = R_d.copy()
        u_lin = u_d.copy()
        xi0 = log3(mm(R_d[0].T, R))
    x0 = np.concatenate((p, v, xi0, w))
    E, f = _tracking_cost(R_lin, p_d, v_d, R_d, w_d)
    return A, B, d, x0, E, f, u_d - u_lin, u_lin, R_lin


@njit
def _force_bounds(contact: np.ndarray, fz_min: float, fz_max: float, absolute: bool,
                  factor: float, weight: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(3.40) normal-force bounds (N), (N, 4) each: ``fz_min`` and ``fz_max`` if
    ``absolute``, else ``factor * weight / n_stance`` of the step.  Also the first
    infeasible stance leg-step ``4 k + leg`` (``fz_max < fz_min``), or -1."""
    N = contact.shape[0]
    lo = np.full((N, 4), fz_min)
    hi = np.empty((N, 4))
    bad = -1
    for k in range(N):
        cap = fz_max if absolute else factor * weight / max(np.sum(contact[k]), 1)
        hi[k] = cap
        for leg in range(4):
            if bad < 0 and contact[k, leg] and cap < fz_min:
                bad = 4 * k + leg
    return lo, hi, bad


@njit
def _input_error(x: np.ndarray, u_op: np.ndarray, reference: np.ndarray,
                 contact: np.ndarray, N: int) -> int:
    """0 if the inputs of a step are good, else the first :data:`_INPUT_ERRORS` code:
    the state (3.6) (finite, a rotation in ``vec(R)``: :func:`_state18_error`), finite
    ``u_op``, a packed reference (:class:`MpcReference`) and contacts of horizon ``N``,
    finite.  (The contact frames' shape was checked with the reference.)"""
    state = _state18_error(x)
    if state != 0:
        return state
    if not all_finite(u_op):
        return 3
    return _reference_error(reference, contact, N)


@njit
def _reference_error(reference: np.ndarray, contact: np.ndarray, N: int) -> int:
    """0 if a packed reference and its contacts have horizon ``N`` and are finite, else
    the :data:`_INPUT_ERRORS` code (4: horizon, 5: not finite)."""
    if reference.size != reference_size(N) or contact.shape[0] != N:
        return 4
    if not all_finite(reference):
        return 5
    return 0


#: The messages of the codes of :func:`_input_error` (``{}``: the two horizons).
_INPUT_ERRORS = {
    1: "MPC state contains NaN or inf",
    2: "MPC state: R is not a rotation matrix (R^T R != I to 1e-6 or det<0)",
    3: "u_op contains NaN or inf",
    4: "reference horizon {} != config horizon {}",
    5: "reference contains NaN or inf",
}


@njit
def _reference_fields(reference: np.ndarray, N: int) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fields of a packed reference (:class:`MpcReference`) of horizon ``N``:
    ``p, v`` (N+1, 3), ``R`` (N+1, 3, 3), ``w`` (N+1, 3), ``u`` (N, 12), ``p_feet``
    (N, 4, 3)."""
    p, v, w = np.empty((N + 1, 3)), np.empty((N + 1, 3)), np.empty((N + 1, 3))
    R = np.empty((N + 1, 3, 3))
    for k in range(N + 1):
        row = reference[18 * k:18 * k + 18]  # the state (3.6)
        for i in range(3):
            p[k, i], v[k, i], w[k, i] = row[i], row[3 + i], row[15 + i]
            for j in range(3):
                R[k, i, j] = row[6 + 3 * j + i]  # vec(R) is column-major
    u = reference[18 * (N + 1):30 * N + 18].copy().reshape((N, 12))
    p_feet = reference[30 * N + 18:].copy().reshape((N, 4, 3))
    return p, v, R, w, u, p_feet


@njit
def _step_qp(x, u_op, reference, contact, frames, W, Ru, lti, constrained, mu, fz_min, fz_max,
             absolute, fz_max_factor, inertia, inertia_inv, mass, a_g, gravity, dt):
    """One compiled call for the QP of a step: the input checks (:func:`_input_error`),
    :func:`_horizon_problem`, :func:`_force_bounds` and
    :func:`~panther_drake.control.mpc_qp.condense_arrays` (every array that crosses the
    Python boundary costs time).  Returns ``H, f, A_in, lb, ub`` of (3.43), the
    prediction ``Mt`` of :func:`~panther_drake.control.mpc_qp._prediction` and an error
    code: 0, an :func:`_input_error` code, or 6 if the force bounds of a stance leg are
    infeasible (:func:`_force_bounds`); the arrays are empty when it is not 0."""
    N = W.shape[0]
    error = _input_error(x, u_op, reference, contact, N)
    lo, hi = np.empty((0, 4)), np.empty((0, 4))
    if error == 0:
        lo, hi, bad = _force_bounds(contact, fz_min, fz_max, absolute, fz_max_factor,
                                    mass * gravity)
        error = 6 if bad >= 0 else 0
    if error != 0:
        return (np.empty((0, 0)), np.empty(0), np.empty((0, 0)), np.empty(0), np.empty(0),
                np.empty((0, 0, 12)), error)
    p_d, v_d, R_d, w_d, u_d, p_feet = _reference_fields(reference, N)
    A, B, d, x0, E, f, g, u_lin, _ = _horizon_problem(
        x, u_op, p_d, v_d, R_d, w_d, u_d, p_feet, lti, inertia, inertia_inv, mass, a_g, dt)
    H, grad, A_in, lb, ub, _, _, Mt = condense_arrays(
        A, B, d, x0, E, f, W, Ru, g, u_lin, contact, frames, constrained, mu, lo, hi)
    return H, grad, A_in, lb, ub, Mt, 0


@njit
def _solution(z, contact, Mt, x, u_op, reference, lti):
    """The planned forces ``u = u_lin + du`` (N, 12) (``du = z`` on the stance legs,
    step-major; on swing legs ``du = -u_lin``: the force is exactly zero), the predicted
    states ``x_0..x_N`` (N+1, 12) and rotations ``R-bar_k = R_lin,k (I + hat(xi_k))``
    (3.9), not projected onto SO(3).  ``u_lin``, ``R_lin`` are those of the scheme (see
    :func:`_horizon_problem`): ``u_op`` and ``R`` of the state ``x`` if ``lti``, else
    the reference's ``u_d``, ``R_d``."""
    N = contact.shape[0]
    if lti:
        u_lin, R_lin = u_op.reshape((1, 12)), rotation_of_state(x).reshape((1, 3, 3))
    else:
        _, _, R_lin, _, u_lin, _ = _reference_fields(reference, N)
    u_plan = np.zeros((N, 12))
    j = 0
    for k in range(N):
        for leg in range(4):
            if contact[k, leg]:
                for i in range(3 * leg, 3 * leg + 3):
                    u_plan[k, i] = u_lin[_at(u_lin, k), i] + z[j]
                    j += 1
    X = predict_states(Mt, z)
    R_pred = np.empty((X.shape[0], 3, 3))
    for k in range(X.shape[0]):
        Rl = R_lin[_at(R_lin, k)]
        R_pred[k] = Rl + mm(Rl, hat3(X[k, 6:9]))
    return u_plan, X, R_pred


# --------------------------------------------------------------------------
# Reference and solution containers
# --------------------------------------------------------------------------
@njit
def reference_size(horizon: int) -> int:
    """Length of a packed reference (:class:`MpcReference`) of ``horizon`` steps:
    ``18 (N+1) + 24 N``."""
    return 18 * (horizon + 1) + 24 * horizon


class MpcReference:
    """Reference over the horizon, sampled at ``t + k dt``.

    Fields (read as views of :attr:`data`, so writing into them changes the reference):
        p, v: (N+1, 3) desired CoM position (m) and velocity (m/s), W.
        R: (N+1, 3, 3) desired ``R_WB``.
        w: (N+1, 3) desired body angular velocity (rad/s), B.
        u: (N, 12) desired forces (N), W.
        p_feet: (N, 4, 3) foot positions (m) during step k (stance feet where
            they stand, future footholds where a leg lands).
        contact: (N, 4) bool contact schedule (stance = True) of step k.
        frames: (N, 4, 3, 3) contact frames, rows ``t1, t2, n`` (world, flat ground,
            unless given).

    Stored packed, as the MPC's compiled step reads it: :attr:`data`, the flat vector
    of ``X_d`` (N+1, 18), the desired states ``[p, v, vec(R) column-major, w]`` (3.6),
    then ``u`` (N, 12), then ``p_feet`` (N, 12) -- the layout of the GaitScheduler's
    ``reference`` port (:mod:`panther_drake.reference.gait_reference`), so that
    :meth:`from_vector` takes a port's value without a copy.  The constructor checks the
    shapes; the values (NaN, inf) are checked by the MPC at every step.
    """

    __slots__ = ("_frames", "contact", "data")

    def __init__(self, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
                 u: np.ndarray, contact: np.ndarray, p_feet: np.ndarray,
                 frames: np.ndarray | None = None) -> None:
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != 12:
            raise ValueError(f"reference u must be (N, 12), got {u.shape}")
        n = u.shape[0]
        fields = {"p": (p, (n + 1, 3)), "v": (v, (n + 1, 3)), "R": (R, (n + 1, 3, 3)),
                  "w": (w, (n + 1, 3)), "contact": (contact, (n, 4)),
                  "p_feet": (p_feet, (n, 4, 3))}
        for name, (a, shape) in fields.items():
            if np.shape(a) != shape:
                raise ValueError(f"reference {name} must have shape {shape}, got "
                                 f"{np.shape(a)}")
        self.data = np.empty(reference_size(n))
        self.contact = np.ascontiguousarray(contact, dtype=bool)
        self._frames = None if frames is None else _checked_frames(frames, n)
        self.p[:], self.v[:], self.R[:], self.w[:] = p, v, R, w
        self.u[:], self.p_feet[:] = u, p_feet

    @classmethod
    def from_vector(cls, reference: np.ndarray, contact: np.ndarray,
                    frames: np.ndarray | None = None) -> MpcReference:
        """The reference held by a packed vector (:attr:`data`'s layout), without a copy
        when it is a C-contiguous float vector; ``contact`` (N, 4) bool, or the flat
        ``4 N`` flags of the GaitScheduler's ``contact_schedule`` (stance where > 0.5).
        Checked by the MPC when it solves."""
        self = cls.__new__(cls)
        self.data = np.ascontiguousarray(reference, dtype=float)
        if self.data.ndim != 1:
            raise ValueError(f"a packed reference is a vector, got shape {self.data.shape}")
        c = np.asarray(contact)
        if c.dtype != np.bool_:
            c = c > 0.5
        self.contact = np.ascontiguousarray(c.reshape(-1, 4))
        self._frames = None
        if frames is not None:
            self._frames = _checked_frames(frames, self.contact.shape[0])
        return self

    @property
    def horizon(self) -> int:
        return int(self.contact.shape[0])

    @property
    def X(self) -> np.ndarray:
        """(N+1, 18) the desired states (3.6)."""
        N = self.horizon
        return self.data[:18 * (N + 1)].reshape(N + 1, 18)

    @property
    def p(self) -> np.ndarray:
        return self.X[:, 0:3]

    @property
    def v(self) -> np.ndarray:
        return self.X[:, 3:6]

    @property
    def R(self) -> np.ndarray:
        return self.X[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)  # vec is column-major

    @property
    def w(self) -> np.ndarray:
        return self.X[:, 15:18]

    @property
    def u(self) -> np.ndarray:
        N = self.horizon
        return self.data[18 * (N + 1):30 * N + 18].reshape(N, 12)

    @property
    def p_feet(self) -> np.ndarray:
        N = self.horizon
        return self.data[30 * N + 18:].reshape(N, 4, 3)

    @property
    def frames(self) -> np.ndarray:
        """(N, 4, 3, 3) the contact frames (identities for the world frame)."""
        if self._frames is not None:
            return self._frames
        return np.tile(np.eye(3), (self.horizon, 4, 1, 1))


def _checked_frames(frames: np.ndarray, N: int) -> np.ndarray:
    """``frames`` as a C-contiguous (N, 4, 3, 3) float array; ValueError if it is not one."""
    frames = np.ascontiguousarray(frames, dtype=float)
    if frames.shape != (N, 4, 3, 3):
        raise ValueError(f"reference frames must be ({N}, 4, 3, 3), got {frames.shape}")
    return frames


@dataclass(slots=True)
class MpcSolution:
    """Result of one MPC step.

    Attributes:
        u: (12,) force to apply now (N, W): ``u_lin,0 + du_0``, zero on swing legs.
        u_plan: (N, 12) planned forces over the horizon.
        x_pred: (N+1, 12) predicted MPC states ``x_0..x_N`` (3.29).
        R_pred: (N+1, 3, 3) predicted rotations ``R_lin,k (I + hat(xi_k))``
            (the ``R-bar_k`` of (3.45), not projected onto SO(3)).
        success: the QP was solved; if False, ``u``/``u_plan`` are the
            previous plan shifted by one step (or the reference forces).
        status: solver status text.
        solver: back-end name.
        qp_time: QP solve wall time (s); step_time: whole step (s).
        num_vars: QP size.
        iterations: the QP back end's iteration count (0 if it reports none).
    """

    u: np.ndarray
    u_plan: np.ndarray
    x_pred: np.ndarray
    R_pred: np.ndarray
    success: bool
    status: str
    solver: str
    qp_time: float = 0.0
    step_time: float = 0.0
    num_vars: int = 0
    iterations: int = 0
    extras: dict = field(default_factory=dict)


# --------------------------------------------------------------------------
# Input checks shared with the EA-MPC
# --------------------------------------------------------------------------
@njit
def _state18_error(x: np.ndarray) -> int:
    """0 if the SRB state (3.6) is finite with a rotation matrix in ``vec(R)``
    (``R^T R = I`` to 1e-6, ``det R > 0``); 1 if it has NaN or inf; 2 if ``R`` is not
    a rotation."""
    if not np.all(np.isfinite(x)):
        return 1
    R = rotation_of_state(x)
    err = np.max(np.abs(mm(R.T, R) - np.eye(3)))
    c = cross3(R[:, 1], R[:, 2])
    det = R[0, 0] * c[0] + R[1, 0] * c[1] + R[2, 0] * c[2]
    return 0 if err <= 1e-6 and det > 0 else 2


def _state_array(x18: np.ndarray) -> np.ndarray:
    """``x18`` as a C-contiguous (18,) float array (no copy if it is one); ValueError if
    it has another shape."""
    x = np.ascontiguousarray(x18, dtype=float)
    if x.shape != (18,):
        raise ValueError(f"MPC state must be the SRB 18-vector (3.6), got shape {x.shape}")
    return x


def _forces_array(u: np.ndarray, name: str = "u_op") -> np.ndarray:
    """``u`` as a C-contiguous (12,) float array (no copy if it is one); ValueError if it
    does not hold 12 numbers."""
    u = np.ascontiguousarray(u, dtype=float)
    if u.shape != (12,):
        if u.size != 12:
            raise ValueError(f"{name} must hold 12 forces (4 legs x 3), got {u.size}")
        u = u.reshape(12)
    return u


def _checked_state(x18: np.ndarray) -> np.ndarray:
    """The SRB state (3.6) as a new (18,) float array; ValueError if it is not one."""
    x = _state_array(x18).copy()
    error = _state18_error(x)
    if error:
        raise ValueError(_INPUT_ERRORS[error])
    return x


def check_state18(x18: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validated ``(p, v, R, w_B)`` from the SRB state (3.6); ValueError if bad."""
    x = _checked_state(x18)
    return x[0:3], x[3:6], x[6:15].reshape(3, 3, order="F").copy(), x[15:18]


def check_forces(u: np.ndarray, name: str = "u_op") -> np.ndarray:
    """``u`` as a new (12,) float array; ValueError if it is not 12 finite forces."""
    u = _forces_array(u, name).copy()
    # A sum is non-finite iff an entry is (or it overflows: then look closer).
    if not math.isfinite(sum(u.tolist())) and not np.all(np.isfinite(u)):
        raise ValueError(f"{name} contains NaN or inf")
    return u


def check_reference(ref: MpcReference, horizon: int) -> None:
    """ValueError if ``ref`` is not a finite reference of ``horizon`` steps (the checks
    of :func:`_input_error`)."""
    error = _reference_error(ref.data, ref.contact, horizon)
    if error:
        raise ValueError(_INPUT_ERRORS[error].format(ref.horizon, horizon))


def force_bounds(cfg: RfMpcConfig, contact: np.ndarray, weight: float) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    """Per-step normal-force bounds (3.40) (N): ``fz_min`` and ``fz_max`` (or the factor
    times ``M g / n_stance``, ``weight = M g``) on stance legs; (N, 4) each.  ValueError
    if a stance leg's bounds are infeasible."""
    contact = np.ascontiguousarray(contact, dtype=bool)
    absolute = cfg.fz_max is not None
    fz_min, fz_max, bad = _force_bounds(contact, float(cfg.fz_min),
                                        float(cfg.fz_max) if absolute else 0.0, absolute,
                                        float(cfg.fz_max_factor), float(weight))
    if bad >= 0:
        k, leg = divmod(bad, 4)
        raise ValueError(f"infeasible force bounds (3.40) at step {k}, leg {leg}: "
                         f"fz_max {fz_max[k, leg]:.4g} N < fz_min {fz_min[k, leg]:.4g} N")
    return fz_min, fz_max


def fallback_solution(
    previous: MpcSolution | np.ndarray | None, ref: MpcReference, status: str, solver: str,
    nx: int = 12,
) -> MpcSolution:
    """The previous plan (an :class:`MpcSolution` or its ``u_plan`` (N, 12)) shifted by
    one step, or the reference forces without one; swing legs zeroed."""
    N = ref.horizon
    previous = getattr(previous, "u_plan", previous)
    if previous is not None and np.shape(previous) == (N, 12):
        plan = np.vstack([previous[1:], previous[-1:]])
    else:
        plan = ref.u.copy()
    plan = plan * np.repeat(ref.contact, 3, axis=1)
    return MpcSolution(
        u=plan[0].copy(), u_plan=plan, x_pred=np.full((N + 1, nx), np.nan),
        R_pred=np.full((N + 1, 3, 3), np.nan), success=False, status=status, solver=solver,
    )


# --------------------------------------------------------------------------
# The MPC
# --------------------------------------------------------------------------
class RfMpc:
    """The RF-MPC of Section 3.2.  Holds only its configuration, the SRB model, the
    cost weights fixed by the configuration and the QP back end; everything that
    changes between steps (``u_op``, the previous plan) is passed in, and
    :meth:`solve` writes no attribute.

    Example::

        mpc = RfMpc(table_b1("trot"), SrbParams.from_model(model))
        sol = mpc.solve(x18, u_op, reference, previous=sol)
        apply(sol.u)
    """

    def __init__(self, config: RfMpcConfig, params: SrbParams,
                 solver: QpSolver | None = None) -> None:
        """Args:
            config: horizon, weights, force bounds, scheme and QP back end.
            params: the single rigid body (3.8) (e.g. ``SrbParams.from_model(model)``).
            solver: a QP back end overriding ``config.solver``.
        """
        self.config = config
        self.params = params
        self.qp_solver = solver or make_qp_solver(config.solver)
        # The weights of x_1..x_N and du_0..du_{N-1} with decay and terminal weights,
        # (3.41a) and (3.38): gamma^k Q (gamma^N Q_T at k = N), gamma^k R_u.
        cfg = self.config
        N = cfg.horizon
        gam = cfg.gamma ** np.arange(N + 1)
        W = np.outer(gam[1:], np.asarray(cfg.q, dtype=float))
        W[-1] = gam[N] * cfg.q_final
        self._W = W
        self._Ru = np.outer(gam[:N], np.tile(np.asarray(cfg.r, dtype=float), 4))
        # The world frames of a reference without contact frames (never written).
        self._world_frames = np.tile(np.eye(3), (N, 4, 1, 1))
        # The arguments of _step_qp after the step's own (x, u_op, reference, contact,
        # frames), fixed by the configuration and the model.
        absolute = cfg.fz_max is not None
        self._lti = cfg.scheme == "operating_point"
        self._fixed = (self._W, self._Ru, self._lti, cfg.mu is not None,
                       0.0 if cfg.mu is None else float(cfg.mu), float(cfg.fz_min),
                       float(cfg.fz_max) if absolute else 0.0, absolute,
                       float(cfg.fz_max_factor), params.inertia_B, params.inertia_B_inv,
                       params.mass, params.a_g, params.gravity, float(cfg.dt))
        # The two compiled calls of solve, looked up once for the types of the arguments
        # solve passes (C-contiguous float64 or bool arrays); numba's type dispatch costs
        # microseconds per call.
        x, u = np.zeros(18), np.zeros(12)
        reference, contact = np.zeros(reference_size(N)), np.zeros((N, 4), bool)
        self._step_qp = specialize(_step_qp, x, u, reference, contact, self._world_frames,
                                   *self._fixed)
        self._solution = specialize(_solution, np.zeros(0), contact,
                                    np.zeros((N + 1, 1, 12)), x, u, reference, True)

    def build(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference) -> tuple[
            HorizonProblem, np.ndarray, np.ndarray]:
        """The horizon problem (3.41) for this state; returns it with the
        tangent-space rotations ``R_lin`` (N+1, 3, 3) and forces ``u_lin`` (N, 12).

        The inputs are checked as by :meth:`solve`.  ``W`` and ``Ru`` of the result are
        the MPC's own arrays (do not modify them).
        """
        h, R_lin = self._build(x18, u_op, ref)
        return h, np.broadcast_to(R_lin, (ref.horizon + 1, 3, 3)), h.u_lin

    def _build(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference) -> tuple[
            HorizonProblem, np.ndarray]:
        """:meth:`build`, with ``R_lin`` as (1, 3, 3) in scheme 2 (it broadcasts)."""
        cfg, prm = self.config, self.params
        x, u_op, frames = self._inputs(x18, u_op, ref)
        self._check(_input_error(x, u_op, ref.data, ref.contact, cfg.horizon), ref)
        p_d, v_d, R_d, w_d, u_d, p_feet = _reference_fields(ref.data, cfg.horizon)
        A, B, d, x0, E, f, g, u_lin, R_lin = _horizon_problem(
            x, u_op, p_d, v_d, R_d, w_d, u_d, p_feet, self._lti, prm.inertia_B,
            prm.inertia_B_inv, prm.mass, prm.a_g, cfg.dt)
        fz_min, fz_max = force_bounds(cfg, ref.contact, prm.mass * prm.gravity)  # (3.40)
        h = HorizonProblem(A=A, B=B, d=d, x0=x0, E=E, f=f, W=self._W, Ru=self._Ru, g=g,
                           u_lin=u_lin, contact=ref.contact, frames=frames, mu=cfg.mu,
                           fz_min=fz_min, fz_max=fz_max)
        return h, R_lin

    def _inputs(self, x18: np.ndarray, u_op: np.ndarray,
                ref: MpcReference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state, ``u_op`` and the contact frames as the compiled step takes them
        (C-contiguous float arrays; their values are checked there)."""
        frames = self._world_frames if ref._frames is None else ref._frames
        return _state_array(x18), _forces_array(u_op), frames

    def _check(self, error: int, ref: MpcReference) -> None:
        """ValueError with the reason of a nonzero :func:`_step_qp` error code."""
        if error == 6:
            cfg, prm = self.config, self.params
            force_bounds(cfg, ref.contact, prm.mass * prm.gravity)  # raises, with the reason
        if error:
            raise ValueError(_INPUT_ERRORS[error].format(ref.horizon, self.config.horizon))

    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | np.ndarray | None = None) -> MpcSolution:
        """One MPC step: linearize, assemble, solve (3.41); apply ``u_lin,0 + du_0``.

        The same kernels as :meth:`build` and
        :func:`~panther_drake.control.mpc_qp.condense`, in one compiled call before the
        QP and one after.  ``previous`` (the last :class:`MpcSolution` or its ``u_plan``)
        is used only when the QP fails.  Raises ValueError on bad input (shapes, NaN or
        inf, non-orthonormal ``R``, infeasible force bounds); never on a QP failure (see
        :func:`fallback_solution`).
        """
        t0 = time.perf_counter()
        x, u, frames = self._inputs(x18, u_op, ref)
        H, grad, A_in, lb, ub, Mt, error = self._step_qp(x, u, ref.data, ref.contact, frames,
                                                         *self._fixed)
        if error:
            self._check(error, ref)
        z, ok, status, iters, qp_time = self.qp_solver.solve_arrays(H, grad, A_in, lb, ub)
        if not ok:
            sol = fallback_solution(previous, ref, f"qp failed: {status}", self.qp_solver.name)
            sol.qp_time, sol.iterations = qp_time, iters
            sol.step_time = time.perf_counter() - t0
            return sol
        u_plan, X, R_pred = self._solution(z, ref.contact, Mt, x, u, ref.data, self._lti)
        return MpcSolution(
            u=u_plan[0].copy(), u_plan=u_plan, x_pred=X, R_pred=R_pred, success=True,
            status=status, solver=self.qp_solver.name, qp_time=qp_time,
            step_time=time.perf_counter() - t0, num_vars=grad.shape[0], iterations=iters,
        )


def psi_prediction_error(R_pred: np.ndarray, R_actual: np.ndarray) -> float:
    """Prediction quality of the rotations (3.45).

    ``Psi = sum_{k=1..N} ||R~_k - R-bar_k||_F + |log(R_op,t+k^T R~_k)|`` with
    ``R-bar_k`` the predicted (unprojected) rotation, ``R~_k`` its projection
    onto SO(3) and ``R_op,t+k`` the rotation actually reached at ``t + k dt``.
    ``R_pred`` (N+1, 3, 3) (index 0 = now) and ``R_actual`` (N+1, 3, 3).
    """
    total = 0.0
    for k in range(1, R_pred.shape[0]):
        Rt = orthonormalize(R_pred[k])
        total += float(np.linalg.norm(Rt - R_pred[k]))
        total += float(np.linalg.norm(log_so3(R_actual[k].T @ Rt)))
    return total
