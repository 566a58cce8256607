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
force) and they are not QP variables, so no degenerate ``[0, 0]`` bounds
appear (DESIGN.md, solver facts).  The state is eliminated too (condensing):
``X = s + G z``, so the QP has ``3 x (number of stance leg-steps)`` variables,
e.g. 72 for a trot with N = 6 and two stance legs per step.  A horizon in pure
flight has no variables at all and is still well posed (the empty QP).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from panther_drake.control.qp import QpProblem

__all__ = ["CondensedQp", "HorizonProblem", "condense", "identity_error_maps"]

NX = 12
NU = 12


@dataclass
class HorizonProblem:
    """Data of the horizon QP (3.41); ``N`` steps, shapes below.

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

    ``du_full = du_fixed + scatter(z)`` (N, 12), ``X = s + G z`` with ``X``
    (N, 12) the predicted ``x_1..x_N``.  ``s`` (N, 12) and ``G`` (N, 12, nz)
    are views of the prediction array ``Mt`` (N+1, 1+nz, 12) with
    ``Mt[k] = [s_k | G_k]^T`` for ``x_k`` (k = 0..N; ``s_0 = x_0``,
    ``G_0 = 0``).
    """

    qp: QpProblem
    mask: np.ndarray
    du_fixed: np.ndarray
    s: np.ndarray
    G: np.ndarray
    Mt: np.ndarray | None = None

    def forces(self, z: np.ndarray) -> np.ndarray:
        """Force variations ``du`` (N, 12) from the QP solution ``z``."""
        du = self.du_fixed.copy()
        du.reshape(-1)[self.mask] = z
        return du.reshape(-1, NU)

    def states(self, z: np.ndarray) -> np.ndarray:
        """Predicted states ``x_1..x_N`` (N, 12) from ``z``."""
        return self.s + self.G @ z

    def trajectory(self, z: np.ndarray) -> np.ndarray:
        """Predicted states ``x_0..x_N`` (N+1, 12) from ``z`` (needs ``Mt``)."""
        z1 = np.empty(z.shape[0] + 1)
        z1[0] = 1.0
        z1[1:] = z
        return z1 @ self.Mt


@dataclass
class _Structure:
    """Everything of the condensed QP that depends only on the contact schedule,
    the contact frames, ``mu``, the force bounds and the weights (a periodic
    gait revisits the same few), so that :func:`condense` only does arithmetic.

    The QP variables ``z`` are the stance forces, step-major: step ``k`` owns
    ``z[cols[k]:cols[k+1]]``.

    Attributes:
        mask: (N * 12,) stance force entries (read-only); idx: their indices;
            nz: their count.
        cols: N + 1 first variables of each step (a list).
        neg_swing: (N, 12) -1 on swing force entries, 0 on stance ones.
        src, dst: indices into ``[B.ravel(), c.ravel(), x_0]`` and into the
            flattened (N+1, 1+nz, 12) array ``Mt`` of the (transposed) blocks
            ``[x_0 | 0]`` and ``[c_k | B_k restricted to the stance forces of
            step k]`` of the prediction recursion (see :func:`condense`);
            every other entry is 0.
        A_in: (5 nb, nz) block-diagonal constraint matrix of the QP (3.40).
        offset_map: (5 nb, N * 12) ``row . u_lin`` of every constraint row.
        lb0, ub0: (5 nb,) bounds on ``row . u`` (``-inf`` on the pyramid
            faces, ``fz_min``/``fz_max`` on the normal rows).
        W, Ru: the weight arrays (kept so that their ``id`` in the cache key
            stays unique); w_sqrt2: (N * 12,) ``sqrt(2 W)``; ru2: (nz,) ``2 Ru``
            on the stance forces.
    """

    mask: np.ndarray
    idx: np.ndarray
    nz: int
    cols: list
    neg_swing: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    A_in: np.ndarray
    offset_map: np.ndarray
    lb0: np.ndarray
    ub0: np.ndarray
    W: np.ndarray
    Ru: np.ndarray
    w_sqrt2: np.ndarray
    ru2: np.ndarray


def _structure(h: HorizonProblem) -> _Structure:
    N = h.contact.shape[0]
    contact = h.contact.astype(bool)
    stance = np.repeat(contact, 3, axis=1)  # (N, 12)
    mask = stance.reshape(-1)
    idx = np.flatnonzero(mask)
    nz = int(idx.size)
    cols = [0, *np.cumsum(3 * contact.sum(axis=1)).tolist()]
    neg_swing = np.where(stance, 0.0, -1.0)
    # Source [B.ravel(), c.ravel(), x_0]: block 0 of the layout is [x_0 | 0]^T,
    # block k + 1 is [c_k | B_k[:, stance forces of step k] in their columns]^T.
    off_c, off_x0 = N * NX * NU, N * NX * NU + N * NX
    rows = np.arange(NX)
    gather = np.full((N + 1, 1 + nz, NX), -1, dtype=np.intp)
    gather[0, 0, :] = off_x0 + rows
    gather[1:, 0, :] = off_c + np.arange(N)[:, None] * NX + rows
    for k in range(N):
        j = np.arange(cols[k], cols[k + 1])
        gather[k + 1, 1 + j, :] = k * NX * NU + rows[None, :] * NU + (idx[j] - NU * k)[:, None]
    gather = gather.reshape(-1)
    dst = np.flatnonzero(gather >= 0)
    src = gather[dst]
    w_sqrt2 = np.sqrt(2.0 * h.W).reshape(-1)
    ru2 = 2.0 * h.Ru.reshape(-1)[idx]
    for arr in (mask, idx, neg_swing, src, dst, w_sqrt2, ru2):
        arr.setflags(write=False)
    ks, legs = np.nonzero(contact)
    nb = ks.size
    common = (mask, idx, nz, cols, neg_swing, src, dst)
    weights = (h.W, h.Ru, w_sqrt2, ru2)
    if h.mu is None or nz == 0:
        empty = np.zeros(0)
        return _Structure(*common, np.zeros((0, nz)), np.zeros((0, N * NU)), empty, empty,
                          *weights)
    mu = float(h.mu)
    F = h.frames[ks, legs]  # (nb, 3, 3), rows t1, t2, n
    t1, t2, nrm = F[:, 0], F[:, 1], F[:, 2]
    rows5 = np.stack([t1 - mu * nrm, -t1 - mu * nrm, t2 - mu * nrm, -t2 - mu * nrm, nrm],
                     axis=1)  # (nb, 5, 3)
    A_in = np.zeros((nb, 5, nb, 3))
    A_in[np.arange(nb), :, np.arange(nb), :] = rows5
    A_in = A_in.reshape(nb * 5, nz)
    offset_map = np.zeros((nb, 5, N, 4, 3))
    offset_map[np.arange(nb), :, ks, legs, :] = rows5
    offset_map = offset_map.reshape(nb * 5, N * NU)
    lb0 = np.full((nb, 5), -np.inf)
    ub0 = np.zeros((nb, 5))
    lb0[:, 4] = h.fz_min[ks, legs]
    ub0[:, 4] = h.fz_max[ks, legs]
    for arr in (offset_map, lb0, ub0):  # A_in stays writable: daqp wants a writable buffer
        arr.setflags(write=False)
    return _Structure(*common, A_in, offset_map, lb0.reshape(-1), ub0.reshape(-1), *weights)


#: Bound on the number of structures a cache keeps.
_CACHE_SIZE = 64


@functools.lru_cache(maxsize=32)
def identity_error_maps(N: int) -> np.ndarray:
    """Read-only (N, 12, 12) identities: pass this object as ``HorizonProblem.E``
    when every ``E_k = I`` and :func:`condense` skips the product with ``E``."""
    E = np.broadcast_to(np.eye(NX), (N, NX, NX))
    return E


def condense(h: HorizonProblem, cache: dict | None = None) -> CondensedQp:
    """Eliminate states and swing forces from (3.41); returns the dense QP (3.43).

    This is the condensed counterpart of the sparse form (3.42)-(3.43): the
    equality constraints (3.41b) are solved for the states, leaving only the
    stance forces ``z`` as variables.  In three steps:

    1. **Prediction** ``x_k = s_k + G_k z``.  With ``M_k = [s_k | G_k]``
       (12, 1 + nz), ``M_0 = [x_0 | 0]`` and the recursion (3.41b) is
       ``M_{k+1} = A_k M_k + [c_k | B~_k]``: ``B~_k`` is ``B_k`` restricted to
       the stance forces of step k (placed in their columns) and
       ``c_k = d_k + B_k du_fixed,k`` the affine term with the fixed swing
       forces ``du = -u_lin``.  The affine part rides along as column 0, and
       only the nonzero columns (inputs of earlier steps) are propagated.
    2. **Cost** (3.31)-(3.38), (3.41a).  The weighted residuals
       ``L_k = sqrt(2 W_k) (E_k M_k - [f_k | 0])`` give, with one product,
       ``L^T L = [[., f_x^T], [f_x, H_x]]``: the state part of the Hessian
       ``H_x = 2 sum_k G_k^T E_k^T W_k E_k G_k`` and of the gradient.  Then
       ``H = H_x + 2 Ru``, ``f = f_x - 2 Ru g``.
    3. **Constraints** (3.40): ``row . (u_lin + du)`` within the cached bounds.

    ``cache`` (optional, a dict owned by the caller, e.g. one per MPC) keeps
    the :class:`_Structure` per contact schedule, frames, ``mu``, force bounds
    and weight arrays (by identity: pass the same read-only ``W`` and ``Ru``
    each call); only the numbers that depend on the state are recomputed.
    The QP's ``A`` is then shared between calls: back ends must not modify it.
    """
    if cache is None:
        st = _structure(h)
    else:
        key = (h.mu, h.contact.tobytes(), h.frames.tobytes(), h.fz_min.tobytes(),
               h.fz_max.tobytes(), id(h.W), id(h.Ru))
        st = cache.get(key)
        if st is None or st.W is not h.W or st.Ru is not h.Ru:
            if len(cache) >= _CACHE_SIZE:
                cache.clear()
            st = cache[key] = _structure(h)
    N = h.A.shape[0]
    nz, cols = st.nz, st.cols
    # 1. Prediction (3.41b), transposed: Mt_k = M_k^T, so that the columns of
    #    earlier inputs are a contiguous prefix of rows.
    du_fixed = h.u_lin * st.neg_swing  # swing legs: du = -u_lin (zero force)
    c = h.d + (h.B @ du_fixed[:, :, None])[:, :, 0]
    Mt = np.zeros((N + 1, 1 + nz, NX))
    Mt.put(st.dst, np.concatenate((h.B.reshape(-1), c.reshape(-1), h.x0)).take(st.src))
    AT = h.A.transpose(0, 2, 1).copy()
    for k in range(N):
        m = 1 + cols[k]  # x_k depends on the inputs of steps < k only
        Mt[k + 1, :m] += Mt[k, :m].dot(AT[k])  # M_{k+1} += A_k M_k

    # 2. Cost (3.41a): residuals e_k = E_k x_k - f_k, weighted: the rows of L
    #    are [residual offset; Jacobian^T] over all steps.
    EMt = Mt[1:] if h.E is identity_error_maps(N) else Mt[1:] @ h.E.transpose(0, 2, 1)
    L = EMt.transpose(1, 0, 2).reshape(1 + nz, N * NX) * st.w_sqrt2
    L[0] -= h.f.reshape(-1) * st.w_sqrt2
    LtL = L @ L.T  # symmetric (a Gram matrix)
    H = LtL[1:, 1:].copy()
    H.flat[:: nz + 1] += st.ru2  # + 2 Ru on the diagonal
    f = LtL[1:, 0] - st.ru2 * h.g.reshape(-1).take(st.idx)

    # 3. Force constraints (3.40) on each stance leg-step: row . (u_lin + du).
    offset = st.offset_map.dot(h.u_lin.reshape(-1))
    qp = QpProblem(H, f, st.A_in, st.lb0 - offset, st.ub0 - offset)
    return CondensedQp(qp, st.mask, du_fixed, Mt[1:, 0], Mt[1:, 1:].transpose(0, 2, 1), Mt)
