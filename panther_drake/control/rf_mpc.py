"""Representation-free MPC (RF-MPC), Section 3.2: a pure numpy core.

Read top to bottom, one MPC step is

1. :func:`linearize_srb` -- the variation-based linearization of the SRB model
   (3.8) about an operating point, (3.9)-(3.17), vectorized with Kronecker
   products (3.18)-(3.28) (evaluated in closed form; :func:`_xi_rows_kron` is
   the literal version), discretized (3.29)-(3.30), batched over the horizon
   steps; :func:`linearize_srb_horizon_lti` is its fast path for scheme 2;
2. :func:`orientation_error_map` etc. -- the cost (3.31)-(3.38) with the
   linearized orientation error (3.36), terminal cost and decay ``gamma``;
3. the force constraints (3.40) and the QP (3.41)-(3.43), condensed by
   :mod:`panther_drake.control.mpc_qp` and solved by a back end of
   :mod:`panther_drake.control.qp`;
4. the applied force ``u_op + du_0``.

Frames and units: world frame W (z up); ``p`` (m) and ``v`` (m/s) CoM
position and velocity in W; ``R = R_WB``; ``w`` (rad/s) the body angular
velocity in B; forces ``u`` (N) world-frame, legs FL, FR, HL, HR; foot
positions (m) in W.  MPC state (3.29): ``x = [p, v, xi, w_B]`` where
``R ~= R_lin (I + hat(xi))`` (3.9).

**Erratum (DESIGN.md).**  With ``R = R_op (I + dR)``, ``R^T tau = R_op^T tau +
dR^T (R_op^T tau_op)``: the second term of (3.16) and the first term of
``C_w^xi`` in (3.28) need the *body-frame* torque ``R_op^T tau_op``, not
``tau_op`` as printed.  :func:`linearize_srb` uses the corrected form; the
printed one is kept behind ``torque_in_body_frame=False`` only so that the
second-order test can show it is wrong (first-order error).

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

**Speed** (``panther bench mpc``).  One step is about a hundred small numpy
calls, so the code avoids per-step Python loops and tiny allocations: the N
steps are linearized in one batched call, everything that depends only on the
contact schedule and the weights is cached per contact pattern
(:func:`~panther_drake.control.mpc_qp.condense`), and 3x3 algebra uses closed
forms instead of 9x9 Kronecker products.  The tests check every fast path
against the literal equations (loop-based reference step, Kronecker form).

A QP failure never raises: :meth:`RfMpc.solve` returns the previous plan
shifted by one step with ``success=False`` (Fig. 3.7: ``u_op`` in the state).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from panther_drake.control.mpc_qp import HorizonProblem, condense, identity_error_maps
from panther_drake.control.qp import QpSolver, make_qp_solver
from panther_drake.dynamics.srb import SrbParams
from panther_drake.math.so3 import N_MATRIX, N_PINV, hat, log_so3, orthonormalize, vec

__all__ = [
    "SCHEMES",
    "MpcReference",
    "MpcSolution",
    "RfMpc",
    "RfMpcConfig",
    "linearize_srb",
    "linearize_srb_horizon_lti",
    "psi_prediction_error",
    "table_b1",
]

SCHEMES: tuple[str, ...] = ("operating_point", "reference")
_I3 = np.eye(3)
_I3x4 = np.tile(_I3, (1, 4))  # [I I I I]
_ZERO3 = np.zeros(3)
#: Below this angle (rad) the logarithm uses the Taylor series of t / sin(t)
#: (as :func:`~panther_drake.math.so3.log_so3`).
_SMALL_ANGLE = 1e-4
#: Bound on the entries of the per-contact-pattern caches of :class:`RfMpc`.
_CACHE_SIZE = 64


#: hat(e_i) flattened, so that ``hat(v) = (v @ _HAT_BASIS).reshape(3, 3)``.
_HAT_BASIS = hat(_I3).reshape(3, 9)
#: ``[r_1 .. r_4] @ _HAT_ROW_BASIS`` is ``[hat(r_1) .. hat(r_4)]`` (3, 12), flattened.
_HAT_ROW_BASIS = np.einsum("lm,cij->lcimj", np.eye(4), hat(_I3)).reshape(12, 36)
#: ``M.reshape(9) @ _VEE_SKEW = vee(M - M^T)`` (the entries of hat(e_i) are the +-1
#: that pick ``M_21 - M_12`` etc.).
_VEE_SKEW = _HAT_BASIS.T


def _hat(v: np.ndarray) -> np.ndarray:
    """:func:`~panther_drake.math.so3.hat` for the hot path: one product with a
    constant basis (exact: each entry is +-one component), no validation.
    ``v`` (..., 3) gives (..., 3, 3)."""
    return (v @ _HAT_BASIS).reshape((*v.shape[:-1], 3, 3))


def _log_so3_floats(M: np.ndarray) -> list[float]:
    """:func:`~panther_drake.math.so3.log_so3` of one rotation, with plain floats
    (the same formulas; near pi, where the axis needs the symmetric part, it is
    called).  For the hot path: no validation."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = M.ravel().tolist()
    wx, wy, wz = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)  # sin(t) a
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    theta = math.atan2(s, 0.5 * (m00 + m11 + m22 - 1.0))
    if theta < _SMALL_ANGLE:
        t2 = theta * theta
        k = 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0  # t/sin(t) series
    elif theta < math.pi - 1e-2:
        k = theta / s
    else:
        return log_so3(M).tolist()
    return [k * wx, k * wy, k * wz]


def _log_so3_rows(Ms: np.ndarray, out: np.ndarray, scale: float = 1.0) -> None:
    """``out[k] = scale * log_so3(Ms[k])`` for the rotations ``Ms`` (K, 3, 3);
    ``out`` (K, 3) may be a view.  Repeated rotations (a reference often keeps
    one orientation over the horizon) are computed once."""
    first = Ms[0].tobytes()
    if Ms.tobytes() == first * len(Ms):  # all equal
        out[:] = [scale * t for t in _log_so3_floats(Ms[0])]
        return
    seen: dict[bytes, list[float]] = {}
    for k, M in enumerate(Ms):
        key = M.tobytes()
        xi = seen.get(key)
        if xi is None:
            xi = seen[key] = [scale * t for t in _log_so3_floats(M)]
        out[k] = xi


@functools.lru_cache(maxsize=16)
def _world_frames(n: int) -> np.ndarray:
    """Default contact frames of an n-step reference: world axes, read-only (n, 4, 3, 3)."""
    return np.broadcast_to(_I3, (n, 4, 3, 3))


@functools.lru_cache(maxsize=16)
def _constant_blocks(dt: float, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """The state-independent blocks of (3.30): ``A`` with ``p+ = p + dt v`` and
    ``xi+ = xi + dt w + ...`` (identity elsewhere) and ``B`` with
    ``v+ = v + dt F / M``; read-only."""
    A = np.eye(12)
    B = np.zeros((12, 12))
    A[0:3, 3:6] = dt * _I3  # p+ = p + dt v
    A[6:9, 9:12] = dt * _I3  # xi+ = ... + dt w (3.25), scheme 2
    B[3:6, :] = (dt / mass) * _I3x4  # v+ = v + dt (F/M + a_g)
    A.setflags(write=False)
    B.setflags(write=False)
    return A, B


@functools.lru_cache(maxsize=16)
def _inertia_blocks(dt: float, params: SrbParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``dt I^-1`` (3, 3), ``dt I^-1 hat(e_c)`` for c = 0, 1, 2 as (3, 9) (so that
    ``dt I^-1 hat(b) = (b @ it).reshape(3, 3)``) and ``dt a_g``; read-only."""
    dtI_inv = dt * params.inertia_B_inv
    left = (dtI_inv @ hat(_I3)).reshape(3, 9)
    dt_ag = dt * params.a_g
    for arr in (dtI_inv, left, dt_ag):
        arr.setflags(write=False)
    return dtI_inv, left, dt_ag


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
            constraints (feet glued, Fig. 3.1).  Default 0.6 (DESIGN.md: the
            thesis does not give mu for the simulations; the author's code
            used an optimistic 1.0).
        fz_min: minimum normal force of a stance foot (N), >= 0 (3.40).
        fz_max_factor: maximum normal force as a multiple of ``M g / n_stance``
            at each step (the author's code used 3, DESIGN.md).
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
def _xi_rows_kron(
    R: np.ndarray, w: np.ndarray, dt: float, R_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation rows of (3.30) computed literally with Kronecker products.

    (3.20)-(3.21) give ``vec(R_dot) = C^c + C^xi xi + C^w w``; forward Euler
    (3.22) with ``xi_{k+1}`` based at ``R_b``,
    ``R_b (I + hat(xi_{k+1})) = R (I + hat(xi_k)) + dt R_dot``, vectorized (3.24)
    and multiplied by ``N^+`` (3.25).  For ``R_b = R`` this is exactly (3.25).
    Returns ``(A_xixi, A_xiw, d_xi)``.
    """
    N, Np = N_MATRIX, N_PINV
    w_hat = hat(w)
    kron_R = np.kron(_I3, R)
    C_xi_c = vec(R @ w_hat) - kron_R @ N @ w  # (3.21)
    C_xi_xi = np.kron(_I3, R @ w_hat) @ N - kron_R @ N @ w_hat
    C_xi_w = kron_R @ N
    M = R_b.T @ R
    kron_Rbt = np.kron(_I3, R_b.T)
    A_xixi = Np @ np.kron(_I3, M) @ N + dt * Np @ kron_Rbt @ C_xi_xi
    A_xiw = dt * Np @ kron_Rbt @ C_xi_w
    d_xi = Np @ vec(M - _I3) + dt * Np @ kron_Rbt @ C_xi_c
    return A_xixi, A_xiw, d_xi


def _as_batch(a: np.ndarray, shape: tuple[int, ...], name: str) -> tuple[np.ndarray, bool]:
    """``a`` as a float array ``(K, *shape)`` (K = 1 if unbatched) and whether it was batched."""
    a = np.asarray(a, dtype=float)
    batched = a.ndim == len(shape) + 1
    if a.shape[batched:] != shape or a.ndim > len(shape) + 1:
        raise ValueError(f"linearize_srb: {name} must be {shape} or (K, *{shape}), "
                         f"got {a.shape}")
    return (a if batched else a[None]), batched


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
    (K, 3, 3)); then the results have a leading K.  The MPC linearizes all N
    horizon steps in one call: scheme 2 with the feet of each step, scheme 1
    about each step's reference.

    The Kronecker forms (3.18)-(3.28) are evaluated in closed form (3x3
    products only; :func:`_xi_rows_kron` is the literal version, and the tests
    check that both agree).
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
    K = sizes.pop() if sizes else 1
    I_B, I_inv = params.inertia_B, params.inertia_B_inv
    RT = R.transpose(0, 2, 1)
    w_hat = _hat(w)  # (Kw, 3, 3)

    # Wrench at the operating point (3.7): r_i = p_i - p_op, per foot configuration.
    r_row = (feet - p[:, None, :]).reshape(-1, 12)  # [r_1 .. r_4]
    r_hat_row = (r_row @ _HAT_ROW_BASIS).reshape(-1, 3, 12)  # [hat(r_1) .. hat(r_4)]
    tau_op = (r_hat_row @ u[:, :, None])[:, :, 0]  # sum_i r_i x u_i (world)
    F_op = u @ _I3x4.T  # sum_i u_i

    # Rotation rows (3.15)-(3.25).  (3.20)-(3.21) give vec(R_dot) = C^c + C^xi xi
    # + C^w w; forward Euler (3.22) with xi_{k+1} based at R_b and N^+ (3.25):
    # hat(xi_{k+1}) = M - I + M hat(xi) (I + dt hat(w_op)) + dt M hat(w) with
    # M = R_b^T R_op, of which N^+ vec(.) keeps vee(skew part).  With
    # vee(skew(M hat(v))) = P v, P = (tr(M) I - M^T)/2, and
    # vee(skew(M hat(xi) hat(w))) = -(hat(M w)/2 + vee(skew M) w^T) xi:
    if Rb is None:
        # Scheme 2, R_b = R_op (M = I, P = I): exactly (3.25).
        A_xixi = _I3 - (0.5 * dt) * w_hat
        A_xiw = dt * _I3
        d_xi = 0.0
    else:
        M = Rb.transpose(0, 2, 1) @ R
        P = 0.5 * (np.trace(M, axis1=1, axis2=2)[:, None, None] * _I3 - M.transpose(0, 2, 1))
        d_xi = 0.5 * (M.reshape(-1, 9) @ _VEE_SKEW)  # vee(skew M), (3.24)-(3.25)
        Mw = (M @ w[:, :, None])[:, :, 0]
        A_xixi = P - dt * (0.5 * _hat(Mw) + d_xi[:, :, None] * w[:, None, :])
        A_xiw = dt * P

    # Angular-velocity dynamics (3.16)-(3.17), (3.26)-(3.28), erratum fixed.
    Iw = w @ I_B.T
    C_w_w = _hat(Iw) - w_hat @ I_B
    tau_B = (tau_op[:, None, :] @ R)[:, 0, :]  # R^T tau_op
    # (I x b^T) N xi = hat(xi)^T b = b x xi, so (I x b^T) N = hat(b).  The
    # printed (3.28) also has "- C_w^w hat(w_op)" here; it is wrong (module
    # docstring): the gyroscopic term depends on w only.
    C_w_xi = _hat(tau_B if torque_in_body_frame else tau_op)
    C_w_p = RT @ _hat(F_op)  # R^T sum_i hat(u_i) = R^T hat(sum_i u_i)
    # C_w^c = -hat(w) I w - C_w^w w - C_w^p p_op + R^T tau_op, where the first
    # two terms sum to hat(w) I w (the constant of the linearized gyroscopic term).
    C_w_c = ((w_hat @ Iw[:, :, None]) - C_w_p @ p[:, :, None])[:, :, 0] + tau_B
    dtI_inv = dt * I_inv

    # Discrete affine dynamics (3.29)-(3.30): p+ = p + dt v, v+ = v + dt (F/M + a_g),
    # (3.25) for xi, w+ = w + dt I^-1 (...) (3.27).
    A0, B0 = _constant_blocks(dt, params.mass)
    A = np.repeat(A0[None], K, axis=0)
    A[:, 6:9, 6:9] = A_xixi
    A[:, 6:9, 9:12] = A_xiw
    A[:, 9:12, 0:3] = dtI_inv @ C_w_p
    A[:, 9:12, 6:9] = dtI_inv @ C_w_xi
    A[:, 9:12, 9:12] = _I3 + dtI_inv @ C_w_w
    B = np.repeat(B0[None], K, axis=0)
    B[:, 9:12, :] = (dtI_inv @ RT) @ r_hat_row  # dt I^-1 R^T [hat(r_1) .. hat(r_4)]
    d = np.zeros((K, 12))
    d[:, 3:6] = (dt / params.mass) * F_op + dt * params.a_g
    d[:, 6:9] = d_xi
    d[:, 9:12] = C_w_c @ dtI_inv.T
    if batched:
        return A, B, d
    return A[0], B[0], d[0]


def linearize_srb_horizon_lti(
    p_op: np.ndarray,
    R_op: np.ndarray,
    w_op: np.ndarray,
    u_op: np.ndarray,
    p_feet: np.ndarray,
    params: SrbParams,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fast path of :func:`linearize_srb` for scheme 2 over a whole horizon.

    The same equations (3.9)-(3.30), with ``R_next = R_op``, for one operating
    point ``(p_op (3,), R_op (3, 3), w_op (3,), u_op (12,))`` and the N foot
    configurations ``p_feet`` (N, 4, 3) of the horizon steps; returns ``A``
    (N, 12, 12), ``B`` (N, 12, 12), ``d`` (N, 12) exactly as the batched
    :func:`linearize_srb` does (tested).  The blocks that do not depend on the
    feet are computed once, as 2-D products; only the torque of ``u_op``
    about the feet, (3.7), and the lever arms in ``B`` vary with the step.
    No validation (the caller has checked its inputs).
    """
    I_B = params.inertia_B
    dtI_inv, dtI_inv_hat, dt_ag = _inertia_blocks(dt, params)
    Iw = I_B.dot(w_op)
    F_op = _I3x4.dot(u_op)  # sum_i u_i
    # hat(w), hat(I w), hat(F_op) in one product.
    w_hat, Iw_hat, F_hat = np.concatenate((w_op, Iw, F_op)).reshape(3, 3).dot(
        _HAT_BASIS).reshape(3, 3, 3)
    Q = dtI_inv.dot(R_op.T)  # dt I^-1 R^T
    # Per step: [hat(r_1) .. hat(r_4)] (3.7) and tau_op = sum_i r_i x u_i.
    r_hat_row = (p_feet - p_op).reshape(-1, 12).dot(_HAT_ROW_BASIS).reshape(-1, 3, 12)
    tau_op = r_hat_row.dot(u_op)  # (N, 3), world frame
    N = tau_op.shape[0]

    A0, B0 = _constant_blocks(dt, params.mass)
    Ac = A0.copy()  # the blocks shared by all steps
    Ac[6:9, 6:9] -= (0.5 * dt) * w_hat  # (3.25): I - dt hat(w_op)/2
    Ac[9:12, 0:3] = Q.dot(F_hat)  # dt I^-1 C_w^p, C_w^p = R^T hat(F_op)   (3.27)-(3.28)
    Ac[9:12, 9:12] += dtI_inv.dot(Iw_hat - w_hat.dot(I_B))  # I + dt I^-1 C_w^w
    A = Ac[None].repeat(N, axis=0)  # (methods: no dispatch overhead of np.repeat)
    # dt I^-1 C_w^xi with C_w^xi = hat(R^T tau_op) (erratum fixed).
    A[:, 9:12, 6:9] = tau_op.dot(R_op).dot(dtI_inv_hat).reshape(N, 3, 3)
    B = B0[None].repeat(N, axis=0)
    B[:, 9:12, :] = np.matmul(Q, r_hat_row)  # dt I^-1 R^T [hat(r_1) .. hat(r_4)]
    d = np.zeros((N, 12))
    d[:, 3:6] = (dt / params.mass) * F_op + dt_ag
    # dt I^-1 C_w^c with C_w^c = hat(w) I w - C_w^p p_op + R^T tau_op (see linearize_srb).
    d[:, 9:12] = tau_op.dot(Q.T) + (dtI_inv.dot(w_hat.dot(Iw)) - Ac[9:12, 0:3].dot(p_op))
    return A, B, d


# --------------------------------------------------------------------------
# Reference and solution containers
# --------------------------------------------------------------------------
@dataclass
class MpcReference:
    """Reference over the horizon, sampled at ``t + k dt``.

    Attributes:
        p, v: (N+1, 3) desired CoM position (m) and velocity (m/s), W.
        R: (N+1, 3, 3) desired ``R_WB``.
        w: (N+1, 3) desired body angular velocity (rad/s), B.
        u: (N, 12) desired forces (N), W.
        contact: (N, 4) bool contact schedule (stance = True) of step k.
        p_feet: (N, 4, 3) foot positions (m) during step k (stance feet where
            they stand, future footholds where a leg lands).
        frames: optional (N, 4, 3, 3) contact frames, rows ``t1, t2, n``
            (default: world, flat ground).
    """

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    u: np.ndarray
    contact: np.ndarray
    p_feet: np.ndarray
    frames: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.u = np.asarray(self.u, dtype=float)
        if self.u.ndim != 2 or self.u.shape[1] != 12:
            raise ValueError(f"reference u must be (N, 12), got {self.u.shape}")
        n = self.u.shape[0]
        shapes = {"p": (n + 1, 3), "v": (n + 1, 3), "R": (n + 1, 3, 3), "w": (n + 1, 3),
                  "contact": (n, 4), "p_feet": (n, 4, 3)}
        for name, shape in shapes.items():
            a = np.asarray(getattr(self, name), dtype=bool if name == "contact" else float)
            if a.shape != shape:
                raise ValueError(f"reference {name} must have shape {shape}, got {a.shape}")
            if name != "contact" and not np.all(np.isfinite(a)):
                raise ValueError(f"reference {name} contains NaN or inf")
            setattr(self, name, a)
        if not np.all(np.isfinite(self.u)):
            raise ValueError("reference u contains NaN or inf")
        if self.frames is None:
            self.frames = _world_frames(n)
        else:
            self.frames = np.asarray(self.frames, dtype=float)
            if self.frames.shape != (n, 4, 3, 3):
                raise ValueError(f"reference frames must be ({n}, 4, 3, 3)")

    @property
    def horizon(self) -> int:
        return int(self.u.shape[0])


@dataclass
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
    extras: dict = field(default_factory=dict)


# --------------------------------------------------------------------------
# Input checks shared with the EA-MPC
# --------------------------------------------------------------------------
def check_state18(x18: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validated ``(p, v, R, w_B)`` from the SRB state (3.6); ValueError if bad."""
    x = np.array(x18, dtype=float)  # a copy: the returned parts are views of it
    if x.shape != (18,):
        raise ValueError(f"MPC state must be the SRB 18-vector (3.6), got shape {x.shape}")
    # Plain floats: for nine numbers this is several times faster than numpy calls.
    vals = x.tolist()
    # A sum is non-finite iff an entry is (or it overflows: then look closer).
    if not math.isfinite(sum(vals)) and not np.all(np.isfinite(x)):
        raise ValueError("MPC state contains NaN or inf")
    a0, a1, a2, b0, b1, b2, c0, c1, c2 = vals[6:15]  # the columns a, b, c of R (vec)
    err = max(abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0), abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
              abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0), abs(a0 * b0 + a1 * b1 + a2 * b2),
              abs(a0 * c0 + a1 * c1 + a2 * c2), abs(b0 * c0 + b1 * c1 + b2 * c2))  # R^T R - I
    det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    if not err <= 1e-6 or det <= 0:
        raise ValueError("MPC state: R is not a rotation matrix (R^T R != I to 1e-6 or det<0)")
    return x[0:3], x[3:6], x[6:15].reshape(3, 3, order="F").copy(), x[15:18]


def check_forces(u: np.ndarray, name: str = "u_op") -> np.ndarray:
    """``u`` as a (12,) float array; ValueError if it is not 12 finite forces."""
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (12,):
        raise ValueError(f"{name} must hold 12 forces (4 legs x 3), got {u.size}")
    # A sum is non-finite iff an entry is (or it overflows: then look closer).
    if not math.isfinite(sum(u.tolist())) and not np.all(np.isfinite(u)):
        raise ValueError(f"{name} contains NaN or inf")
    return u


def force_bounds(cfg: RfMpcConfig, contact: np.ndarray, weight: float) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    """Per-step normal-force bounds (3.40): ``fz_min`` and ``fz_max`` (or the factor
    times ``M g / n_stance``) on stance legs; (N, 4) each."""
    n_stance = np.maximum(contact.sum(axis=1, keepdims=True), 1)
    if cfg.fz_max is not None:
        fz_max = np.full(contact.shape, float(cfg.fz_max))
    else:
        fz_max = np.broadcast_to(cfg.fz_max_factor * weight / n_stance, contact.shape).copy()
    fz_min = np.full(contact.shape, cfg.fz_min)
    bad = contact & (fz_max < fz_min)
    if np.any(bad):
        k, leg = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"infeasible force bounds (3.40) at step {k}, leg {leg}: "
                         f"fz_max {fz_max[k, leg]:.4g} N < fz_min {fz_min[k, leg]:.4g} N")
    return fz_min, fz_max


def fallback_solution(
    previous: MpcSolution | None, ref: MpcReference, status: str, solver: str, nx: int = 12
) -> MpcSolution:
    """The previous plan shifted by one step (or the reference forces), swing legs zeroed."""
    N = ref.horizon
    if previous is not None and previous.u_plan.shape == (N, 12):
        plan = np.vstack([previous.u_plan[1:], previous.u_plan[-1:]])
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
    """The RF-MPC of Section 3.2.  Holds only its configuration and the QP back
    end (whose workspace may be reused between calls); everything that changes
    between steps (``u_op``, the previous plan) is passed in.

    Example::

        mpc = RfMpc(table_b1("trot"), SrbParams.panther())
        sol = mpc.solve(x18, u_op, reference, previous=sol)
        apply(sol.u)
    """

    def __init__(self, config: RfMpcConfig | None = None, params: SrbParams | None = None,
                 solver: QpSolver | None = None) -> None:
        self.config = config or RfMpcConfig()
        self.params = params or SrbParams.panther()
        self.qp_solver = solver or make_qp_solver(self.config.solver)
        # What is constant across steps (the config is frozen): the cost weights
        # with decay and terminal weights (3.41a), (3.38), the identity part of
        # the error maps E_k, and caches per contact pattern (a periodic gait
        # revisits the same few) of the force bounds (3.40) and the constraint
        # structure of the condensed QP.
        cfg = self.config
        N = cfg.horizon
        gam = cfg.gamma ** np.arange(N + 1)
        W = np.outer(gam[1:], np.asarray(cfg.q, dtype=float))
        W[-1] = gam[N] * cfg.q_final  # terminal cost gamma^N l_T (3.41a)
        Ru = np.outer(gam[:N], np.tile(np.asarray(cfg.r, dtype=float), 4))  # (3.38)
        E0 = np.zeros((N, 12, 12))
        E0[:, np.arange(12), np.arange(12)] = 1.0
        for arr in (W, Ru, E0):
            arr.setflags(write=False)
        self._W, self._Ru, self._E0 = W, Ru, E0
        self._bounds_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._qp_cache: dict = {}

    def _force_bounds(self, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`force_bounds` (3.40), cached per contact pattern."""
        key = contact.tobytes()
        bounds = self._bounds_cache.get(key)
        if bounds is None:
            prm = self.params
            bounds = force_bounds(self.config, contact, prm.mass * prm.gravity)
            for arr in bounds:
                arr.setflags(write=False)
            if len(self._bounds_cache) >= _CACHE_SIZE:
                self._bounds_cache.clear()
            self._bounds_cache[key] = bounds
        return bounds

    # -- assembly ------------------------------------------------------------
    def build(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference) -> tuple[
            HorizonProblem, np.ndarray, np.ndarray]:
        """The horizon problem (3.41) for this state; returns it with the
        tangent-space rotations ``R_lin`` (N+1, 3, 3) and forces ``u_lin`` (N, 12).

        The inputs are validated here (the API boundary); ``ref`` was validated
        when it was constructed.  ``W``, ``Ru``, ``fz_min`` and ``fz_max`` of the
        result are shared, read-only arrays, and so is ``R_lin`` in scheme 2 (a
        broadcast view of ``R_op``).
        """
        h, R_lin = self._build(x18, u_op, ref)
        return h, np.broadcast_to(R_lin, (ref.horizon + 1, 3, 3)), h.u_lin

    def _build(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference) -> tuple[
            HorizonProblem, np.ndarray]:
        """:meth:`build`, with ``R_lin`` as (3, 3) in scheme 2 (it broadcasts)."""
        cfg = self.config
        p, v, R, w = check_state18(x18)
        u_op = check_forces(u_op)
        if ref.horizon != cfg.horizon:
            raise ValueError(f"reference horizon {ref.horizon} != config horizon {cfg.horizon}")
        N, dt, prm = cfg.horizon, cfg.dt, self.params

        # Dynamics (3.30) of the N steps, linearized in one batched call.
        if cfg.scheme == "operating_point":  # scheme 2: LTI about (x_op, u_op)
            R_lin, R_lin_next = R, R
            u_lin = u_op[None].repeat(N, axis=0)
            # Only the footholds change along the horizon (B, and A and d through
            # the torque of u_op about them).
            A, B, d = linearize_srb_horizon_lti(p, R, w, u_op, ref.p_feet, prm, dt)
            x0 = np.concatenate((p, v, _ZERO3, w))  # (3.41d): xi_0 = 0
        else:  # scheme 1: LTV about the reference (x_d,k, u_d,k), xi_{k+1} at R_d,k+1
            R_lin, R_lin_next = ref.R, ref.R[1:]
            u_lin = ref.u
            A, B, d = linearize_srb(ref.p[:N], ref.R[:N], ref.w[:N], ref.u, ref.p_feet, prm, dt,
                                    R_next=R_lin_next)
            x0 = np.concatenate((p, v, log_so3(ref.R[0].T @ R), w))

        # Cost (3.31)-(3.38) on x_1..x_N: e = E x - f.
        RdtRl = ref.R[1:].transpose(0, 2, 1) @ R_lin_next
        # (3.34): e_w = w - R^T R_d w_d with R = R_lin (I + hat(xi)) to first
        # order: R^T R_d w_d = b - hat(xi) b = b + hat(b) xi, b = R_lin^T R_d w_d.
        w_d = ref.w[1:]
        b = (w_d[:, None, :] @ RdtRl)[:, 0, :] if w_d.any() else np.zeros((N, 3))
        f = np.empty((N, 12))
        f[:, 0:3] = ref.p[1:]  # e_p = p - p_d
        f[:, 3:6] = ref.v[1:]  # e_pdot = v - v_d
        _log_so3_rows(RdtRl, f[:, 6:9], -1.0)  # (3.36): e_R = log(R_d^T R_lin) + xi
        f[:, 9:12] = b  # e_w = w - b - hat(b) xi
        if b.any():
            E = self._E0.copy()
            E[:, 9:12, 6:9] = _hat(-b)
        else:  # w_d = 0: E_k = I (condense then skips the product)
            E = identity_error_maps(N)
        g = ref.u - u_lin  # (3.38): u_lin + du - u_d
        fz_min, fz_max = self._force_bounds(ref.contact)  # (3.40)
        h = HorizonProblem(A=A, B=B, d=d, x0=x0, E=E, f=f, W=self._W, Ru=self._Ru, g=g,
                           u_lin=u_lin, contact=ref.contact, frames=ref.frames,
                           mu=cfg.mu, fz_min=fz_min, fz_max=fz_max)
        return h, R_lin

    # -- one step ------------------------------------------------------------
    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | None = None) -> MpcSolution:
        """One MPC step: linearize, assemble, solve (3.41); apply ``u_lin,0 + du_0``.

        Raises ValueError on bad input (shapes, NaN, non-orthonormal ``R``);
        never on a QP failure (see :func:`fallback_solution`).
        """
        t0 = time.perf_counter()
        h, R_lin = self._build(x18, u_op, ref)
        cq = condense(h, self._qp_cache)
        res = self.qp_solver.solve(cq.qp)
        if not res.success:
            sol = fallback_solution(previous, ref, f"qp failed: {res.status}", res.solver)
            sol.qp_time, sol.step_time = res.solve_time, time.perf_counter() - t0
            return sol
        # u = u_lin + du; on swing legs du = -u_lin, so the force is exactly zero.
        u_plan = cq.forces(res.z)
        u_plan += h.u_lin
        X = cq.trajectory(res.z)  # x_0..x_N
        R_pred = R_lin @ _hat(X[:, 6:9])
        R_pred += R_lin  # R_lin (I + hat(xi)) (3.9), the R-bar_k of (3.45)
        return MpcSolution(
            u=u_plan[0].copy(), u_plan=u_plan, x_pred=X, R_pred=R_pred, success=True,
            status=res.status, solver=res.solver, qp_time=res.solve_time,
            step_time=time.perf_counter() - t0, num_vars=cq.qp.num_vars,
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
