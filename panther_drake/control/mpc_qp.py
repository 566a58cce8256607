"""Condensing of a horizon MPC with ground-reaction-force inputs into a dense QP.

Shared by the RF-MPC (:mod:`panther_drake.control.rf_mpc`) and the Euler-angle
baseline (:mod:`panther_drake.control.ea_mpc`).  The horizon problem is
(3.41): states ``x_1..x_N`` (12 each) follow the affine dynamics

    x_{k+1} = A_k x_k + B_k du_k + d_k,      k = 0..N-1,  x_0 given  (3.30), (3.41b)

with force variations ``du_k`` (12, world frame, legs FL FR HL HR) about the
linearization forces ``u_lin,k`` so the applied force is ``u_k = u_lin,k + du_k``.
The cost is

    sum_{k=1..N} (E_k x_k - f_k)^T diag(W_k) (E_k x_k - f_k)
      + sum_{k=0..N-1} (du_k - g_k)^T diag(Ru_k) (du_k - g_k)      (3.31)-(3.38), (3.41a)

where the caller folds the decay ``gamma^k`` and the terminal weights into
``W_k`` and ``Ru_k``.  Force constraints (3.40), per stance leg and step, in
the contact frame (rows ``t1, t2, n`` of a rotation, world ``I`` by default):

    |t_j . u| <= mu n . u  (j = 1, 2),        fz_min <= n . u <= fz_max.

Swing legs are **eliminated**: their ``du`` is fixed to ``-u_lin`` (zero
force) and they are not QP variables, so the QP has no degenerate ``[0, 0]``
bounds (equality rows that only add work and degeneracy for the back ends).
The state is eliminated too (condensing):
``x_k = s_k + G_k z``, so the QP has ``3 x (number of stance leg-steps)``
variables, e.g. 72 for a trot with N = 6 and two stance legs per step.  A
horizon in pure flight has no variables at all and is still well posed (the
empty QP).

The condensing is one numba kernel, :func:`condense_arrays`, pure in its arguments:
nothing is cached between calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panther_drake.control.qp import QpProblem
from panther_drake.jit import njit
from panther_drake.math.so3 import mv

__all__ = ["CondensedQp", "HorizonProblem", "condense"]

NX = 12
NU = 12


@dataclass
class HorizonProblem:
    """Data of the horizon QP (3.41); ``N`` steps, shapes below.  Every array is a
    C-contiguous float (``contact`` bool) array, as the compiled kernels want them.

    Attributes:
        A, B: (N, 12, 12) dynamics (3.30) per step; d: (N, 12).
        x0: (12,) initial state (3.41d) in the MPC's coordinates.
        E, f: (N, 12, 12), (N, 12) error maps of ``x_1..x_N``: ``e_k = E_k x_k - f_k``.
        W: (N, 12) state weights, decay and terminal weights included.
        Ru: (N, 12) force weights, decay included; g: (N, 12) target ``du``.
        u_lin: (N, 12) linearization forces (N).
        contact: (N, 4) bool, True = stance.
        frames: (N, 4, 3, 3) contact frames, rows ``t1, t2, n`` (world).
        mu: friction coefficient of the pyramid, or None for no force
            constraints at all (feet glued, as in the pose study of Fig. 3.1).
        fz_min, fz_max: (N, 4) normal-force bounds (N).
    """

    A: np.ndarray
    B: np.ndarray
    d: np.ndarray
    x0: np.ndarray
    E: np.ndarray
    f: np.ndarray
    W: np.ndarray
    Ru: np.ndarray
    g: np.ndarray
    u_lin: np.ndarray
    contact: np.ndarray
    frames: np.ndarray
    mu: float | None
    fz_min: np.ndarray
    fz_max: np.ndarray


@dataclass
class CondensedQp:
    """The dense QP and the maps back to forces and states.

    ``du = du_fixed + scatter(z)`` (N, 12) with ``z`` the stance forces
    (``mask`` (N * 12,) marks them, step-major); ``x_k = [1, z] @ Mt[k]`` for
    ``k = 0..N`` with ``Mt`` (N+1, 1 + nz, 12) the transposed prediction
    ``[s_k | G_k]^T`` (affine part and sensitivities, see :func:`_prediction`).
    """

    qp: QpProblem
    mask: np.ndarray
    du_fixed: np.ndarray
    Mt: np.ndarray

    def forces(self, z: np.ndarray) -> np.ndarray:
        """Force variations ``du`` (N, 12) from the QP solution ``z``."""
        return scatter_forces(self.du_fixed, self.mask, np.ascontiguousarray(z, dtype=float))

    def trajectory(self, z: np.ndarray) -> np.ndarray:
        """Predicted states ``x_0..x_N`` (N+1, 12) from ``z``."""
        return predict_states(self.Mt, np.ascontiguousarray(z, dtype=float))

    def states(self, z: np.ndarray) -> np.ndarray:
        """Predicted states ``x_1..x_N`` (N, 12) from ``z``."""
        return self.trajectory(z)[1:]


@njit
def scatter_forces(du_fixed: np.ndarray, mask: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``du_fixed`` (N, 12) with its stance entries (``mask`` (N * 12,), step-major)
    replaced by ``z``."""
    du = du_fixed.copy()
    flat = du.reshape(-1)
    j = 0
    for i in range(flat.size):
        if mask[i]:
            flat[i] = z[j]
            j += 1
    return du


@njit
def predict_states(Mt: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``x_k = s_k + G_k z = [1, z] @ Mt[k]`` for every k: (N+1, 12) (loops: the
    products are too small for a call into BLAS)."""
    X = np.empty((Mt.shape[0], NX))
    for k in range(Mt.shape[0]):
        X[k] = Mt[k, 0]
        for a in range(z.size):
            za = z[a]
            for r in range(NX):
                X[k, r] += za * Mt[k, 1 + a, r]
    return X


# --------------------------------------------------------------------------
# The condensing kernel (3.41) -> (3.43)
# --------------------------------------------------------------------------
@njit
def _stance_columns(contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The QP variables: ``mask`` (N * 12,) of the stance force entries and the first
    variable ``cols[k]`` of each step (N + 1,), step-major."""
    N = contact.shape[0]
    mask = np.zeros(N * NU, dtype=np.bool_)
    cols = np.zeros(N + 1, dtype=np.int64)
    for k in range(N):
        cols[k + 1] = cols[k]
        for leg in range(4):
            if contact[k, leg]:
                mask[k * NU + 3 * leg:k * NU + 3 * leg + 3] = True
                cols[k + 1] += 3
    return mask, cols


@njit
def _prediction(A: np.ndarray, B: np.ndarray, d: np.ndarray, x0: np.ndarray,
                du_fixed: np.ndarray, mask: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Eliminate the states (3.41b): ``x_k = s_k + G_k z``, as ``M_k = [s_k | G_k]``
    (12, 1 + nz) with the affine part in column 0 riding along:

        M_0 = [x_0 | 0],   M_{k+1} = A_k M_k + [B_k du_fixed,k + d_k | B~_k],

    ``B~_k`` the columns of ``B_k`` of the stance forces of step k (swing forces fixed
    at ``du_fixed``), placed in the columns of their variables.  ``x_k`` depends on the
    forces of steps < k only: ``M_k`` has ``1 + cols[k]`` nonzero columns.  Stored
    transposed, ``Mt[k] = M_k^T`` (1 + nz, 12), so that they are a contiguous prefix of
    rows (the products go to BLAS).
    """
    N, nz = A.shape[0], cols[-1]
    Mt = np.zeros((N + 1, 1 + nz, NX))
    Mt[0, 0] = x0
    for k in range(N):
        m = 1 + cols[k]
        np.dot(Mt[k, :m], A[k].T, Mt[k + 1, :m])
        Mt[k + 1, 0] += mv(B[k], du_fixed[k]) + d[k]
        j = m
        for i in range(NU):
            if mask[k * NU + i]:
                for r in range(NX):
                    Mt[k + 1, j, r] = B[k, r, i]
                j += 1
    return Mt


@njit
def _is_identity(M: np.ndarray) -> bool:
    """``M`` is exactly the identity matrix."""
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            if M[i, j] != (1.0 if i == j else 0.0):
                return False
    return True


#: Steps per Gram product of :func:`_hessian_gradient` (chosen by timing: fewer steps
#: per product skip more zeros, but each product is then a smaller call into BLAS).
GRAM_STEPS = 3


@njit
def _hessian_gradient(Mt: np.ndarray, E: np.ndarray, f: np.ndarray, W: np.ndarray,
                      Ru: np.ndarray, g: np.ndarray, mask: np.ndarray,
                      cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``H`` and ``f`` of (3.43) in the stance forces ``z``, from the cost (3.31)-(3.38),
    (3.41a).

    With ``x_k = s_k + G_k z`` the state cost is ``sum_k |r_k + L_k z|^2`` with the
    weighted residuals ``[r_k | L_k] = sqrt(2 W_k) (E_k M_k - [f_k | 0])`` (the 2 of
    ``1/2 z^T H z``), so ``H = sum_k L_k^T L_k + 2 Ru`` and ``f = sum_k L_k^T r_k -
    2 Ru g``.  ``L_k`` has ``cols[k]`` nonzero columns (the forces of the steps before
    k), so the sum is taken as Gram products of :data:`GRAM_STEPS` consecutive steps
    ``a < k <= b`` stacked, each over the ``cols[b]`` forces they depend on.  The lower
    triangle is mirrored: ``H`` is symmetric to the bit.
    """
    N, nz = E.shape[0], Mt.shape[1] - 1
    H = np.zeros((nz, nz))
    grad = np.zeros(nz)
    for a in range(0, N, GRAM_STEPS):
        b = min(a + GRAM_STEPS, N)
        n = cols[b]
        Lt = np.zeros((1 + n, NX * (b - a)))  # [r | L]^T of x_{a+1}..x_b, in columns
        for k in range(a + 1, b + 1):
            m = 1 + cols[k]
            # E_k = I (no desired rotation): no product.
            EMt = Mt[k, :m] if _is_identity(E[k - 1]) else Mt[k, :m] @ E[k - 1].T
            w = np.sqrt(2.0 * W[k - 1])
            c = NX * (k - 1 - a)
            for j in range(NX):
                Lt[0, c + j] = w[j] * (EMt[0, j] - f[k - 1, j])
            for i in range(1, m):
                for j in range(NX):
                    Lt[i, c + j] = w[j] * EMt[i, j]
        L_T = Lt[1:]
        Hg = L_T @ L_T.T
        fg = L_T @ Lt[0]
        for i in range(n):
            grad[i] += fg[i]
            for j in range(i + 1):
                H[i, j] += Hg[i, j]
    for i in range(nz):
        for j in range(i + 1, nz):
            H[i, j] = H[j, i]
    j = 0
    for i in range(mask.size):
        if mask[i]:
            ru2 = 2.0 * Ru.flat[i]
            H[j, j] += ru2
            grad[j] -= ru2 * g.flat[i]
            j += 1
    return H, grad


@njit
def _force_constraints(contact: np.ndarray, frames: np.ndarray, mu: float,
                       fz_min: np.ndarray, fz_max: np.ndarray, u_lin: np.ndarray,
                       nz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3.40) on each stance leg-step, in its contact frame (rows ``t1, t2, n``), as
    ``lb <= A_in z <= ub`` on the variation ``z`` about ``u_lin``:

        (+-t_j - mu n) . (u_lin + du) <= 0  (j = 1, 2),   fz_min <= n . (u_lin + du) <= fz_max.

    Five rows per stance leg-step, in the order of the variables.
    """
    N = contact.shape[0]
    A_in = np.zeros((5 * (nz // 3), nz))
    lb = np.full(5 * (nz // 3), -np.inf)
    ub = np.zeros(5 * (nz // 3))
    block = 0
    for k in range(N):
        for leg in range(4):
            if not contact[k, leg]:
                continue
            frame, ul = frames[k, leg], u_lin[k, 3 * leg:3 * leg + 3]
            for r in range(5):  # rows +t1, -t1, +t2, -t2 (pyramid), n (normal force)
                row, offset = 5 * block + r, 0.0
                for c in range(3):
                    if r < 4:
                        a = (1.0 - 2.0 * (r % 2)) * frame[r // 2, c] - mu * frame[2, c]
                    else:
                        a = frame[2, c]
                    A_in[row, 3 * block + c] = a
                    offset += a * ul[c]
                if r < 4:
                    ub[row] = -offset
                else:
                    lb[row] = fz_min[k, leg] - offset
                    ub[row] = fz_max[k, leg] - offset
            block += 1
    return A_in, lb, ub


@njit
def condense_arrays(A, B, d, x0, E, f, W, Ru, g, u_lin, contact, frames, constrained, mu,
                    fz_min, fz_max):
    """:func:`condense` on the arrays of a :class:`HorizonProblem` (``constrained`` is
    ``mu is not None``).  Returns ``H, f, A_in, lb, ub`` of the QP and ``mask, du_fixed,
    Mt`` of the :class:`CondensedQp`."""
    mask, cols = _stance_columns(contact)
    nz = cols[-1]
    du_fixed = np.zeros_like(u_lin)
    for i in range(mask.size):  # swing legs: du = -u_lin (zero force)
        if not mask[i]:
            du_fixed.flat[i] = -u_lin.flat[i]
    Mt = _prediction(A, B, d, x0, du_fixed, mask, cols)
    H, grad = _hessian_gradient(Mt, E, f, W, Ru, g, mask, cols)
    if constrained and nz > 0:
        A_in, lb, ub = _force_constraints(contact, frames, mu, fz_min, fz_max, u_lin, nz)
    else:
        A_in, lb, ub = np.zeros((0, nz)), np.zeros(0), np.zeros(0)
    return H, grad, A_in, lb, ub, mask, du_fixed, Mt


def condense(h: HorizonProblem) -> CondensedQp:
    """Eliminate states and swing forces from (3.41); returns the dense QP (3.43).

    This is the condensed counterpart of the sparse form (3.42)-(3.43): the
    equality constraints (3.41b) are solved for the states, leaving only the
    stance forces ``z`` as variables.  In three steps (one compiled kernel,
    :func:`condense_arrays`):

    1. **Prediction** ``x_k = s_k + G_k z`` (:func:`_prediction`), forward in k.
    2. **Cost** (3.31)-(3.38), (3.41a): the Hessian and the gradient in the forces
       from the weighted residuals of the predicted states (:func:`_hessian_gradient`).
    3. **Constraints** (3.40) on ``u_lin + du`` (:func:`_force_constraints`).

    A pure function of ``h``: nothing is cached between calls.
    """
    constrained = h.mu is not None
    H, grad, A_in, lb, ub, mask, du_fixed, Mt = condense_arrays(
        h.A, h.B, h.d, h.x0, h.E, h.f, h.W, h.Ru, h.g, h.u_lin, h.contact, h.frames,
        constrained, float(h.mu) if constrained else 0.0, h.fz_min, h.fz_max)
    return CondensedQp(QpProblem(H, grad, A_in, lb, ub), mask, du_fixed, Mt)
