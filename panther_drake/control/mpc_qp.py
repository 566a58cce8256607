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

from dataclasses import dataclass

import numpy as np

from panther_drake.control.qp import QpProblem

__all__ = ["CondensedQp", "HorizonProblem", "condense"]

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

    ``du_full = du_fixed + scatter(z)`` (N*12), ``X = s + G z`` with ``X``
    (N, 12) the predicted ``x_1..x_N``.
    """

    qp: QpProblem
    mask: np.ndarray
    du_fixed: np.ndarray
    s: np.ndarray
    G: np.ndarray

    def forces(self, z: np.ndarray) -> np.ndarray:
        """Force variations ``du`` (N, 12) from the QP solution ``z``."""
        du = self.du_fixed.copy()
        du[self.mask] = z
        return du.reshape(-1, NU)

    def states(self, z: np.ndarray) -> np.ndarray:
        """Predicted states ``x_1..x_N`` (N, 12) from ``z``."""
        return self.s + self.G @ z


@dataclass
class _Structure:
    """What the condensed QP's shape depends on: the contact schedule, the
    contact frames and ``mu`` (a periodic gait revisits the same few).

    Attributes:
        mask: (N * 12,) stance force entries (read-only); nz: their count.
        ks, legs: the stance leg-steps, step-major.
        rows: (nb, 5, 3) constraint rows (3.40) per stance leg-step: the pyramid
            faces ``+-t_j - mu n`` and the normal ``n``; None without constraints.
        A_in: (5 nb, 3 nb) block-diagonal constraint matrix of the QP.
        lb0: (nb, 5) lower-bound template (``-inf`` on the pyramid faces).
    """

    mask: np.ndarray
    nz: int
    ks: np.ndarray
    legs: np.ndarray
    rows: np.ndarray | None
    A_in: np.ndarray
    lb0: np.ndarray


def _structure(h: HorizonProblem) -> _Structure:
    mask = np.repeat(h.contact.astype(bool), 3, axis=1).reshape(-1)
    mask.setflags(write=False)
    nz = int(np.count_nonzero(mask))
    ks, legs = np.nonzero(h.contact)
    if h.mu is None or nz == 0:
        return _Structure(mask, nz, ks, legs, None, np.zeros((0, nz)), np.zeros((0, 5)))
    nb = ks.size
    mu = float(h.mu)
    F = h.frames[ks, legs]  # (nb, 3, 3), rows t1, t2, n
    t1, t2, nrm = F[:, 0], F[:, 1], F[:, 2]
    rows = np.stack([t1 - mu * nrm, -t1 - mu * nrm, t2 - mu * nrm, -t2 - mu * nrm, nrm],
                    axis=1)  # (nb, 5, 3)
    A_in = np.zeros((nb, 5, nb, 3))
    A_in[np.arange(nb), :, np.arange(nb), :] = rows
    A_in = A_in.reshape(nb * 5, nz)
    lb0 = np.full((nb, 5), -np.inf)
    return _Structure(mask, nz, ks, legs, rows, A_in, lb0)


#: Bound on the number of structures a cache keeps.
_CACHE_SIZE = 64


def condense(h: HorizonProblem, cache: dict | None = None) -> CondensedQp:
    """Eliminate states and swing forces from (3.41); returns the dense QP (3.43).

    This is the condensed counterpart of the sparse form (3.42)-(3.43): the
    equality constraints ``A_eq z = b_eq`` are solved for the states, leaving
    only the stance forces as variables.

    ``cache`` (optional, a dict owned by the caller, e.g. one per MPC) keeps
    the structure per contact schedule, frames and ``mu`` (:class:`_Structure`);
    only the numbers that depend on the state are recomputed.  The QP's
    ``A`` is then shared between calls: back ends must not modify it.
    """
    if cache is None:
        st = _structure(h)
    else:
        key = (h.mu, h.contact.tobytes(), h.frames.tobytes())
        st = cache.get(key)
        if st is None:
            if len(cache) >= _CACHE_SIZE:
                cache.clear()
            st = cache[key] = _structure(h)
    N = h.A.shape[0]
    mask, nz = st.mask, st.nz
    # Prediction matrices: x_k = s_k + G_k @ du (du the full N*12 force vector),
    # by the recursion x_{k+1} = A_k x_k + B_k du_k + d_k (3.41b).
    G = np.zeros((N, NX, N * NU))
    steps = np.arange(N)
    G.reshape(N, NX, N, NU)[steps, :, steps, :] = h.B  # x_{k+1} <- B_k du_k
    s = np.empty((N, NX))
    x = s[0] = h.A[0] @ h.x0 + h.d[0]
    for k in range(1, N):
        G[k, :, : k * NU] = h.A[k] @ G[k - 1, :, : k * NU]  # earlier inputs, propagated
        x = s[k] = h.A[k] @ x + h.d[k]
    du_fixed = np.where(mask, 0.0, -h.u_lin.reshape(-1))  # swing legs: zero force
    s += G @ du_fixed
    Gz = G[:, :, mask]  # (N, 12, nz)

    # Cost (3.41a): residuals r_k = E_k s_k - f_k, Jacobians E_k Gz_k.
    EG = (h.E @ Gz).reshape(N * NX, nz)
    r = (h.E @ s[:, :, None]).reshape(N * NX) - h.f.reshape(-1)
    WEG = h.W.reshape(N * NX, 1) * EG
    ru2 = 2.0 * h.Ru.reshape(-1)[mask]
    H = EG.T @ WEG
    H += H.T  # 2 EG^T W EG, exactly symmetric
    H.flat[:: nz + 1] += ru2  # + 2 Ru on the diagonal
    f = 2.0 * (WEG.T @ r) - ru2 * h.g.reshape(-1)[mask]

    # Force constraints (3.40) on each stance leg-step (variables in blocks of 3):
    # rows . (u_lin + du) within the bounds.
    if st.rows is None:
        lb = ub = np.zeros(0)
    else:
        ks, legs = st.ks, st.legs
        ul = h.u_lin.reshape(N, 4, 3)[ks, legs]  # (nb, 3)
        offset = (st.rows @ ul[:, :, None])[:, :, 0]  # row . u_lin
        lb = st.lb0.copy()
        ub = -offset
        lb[:, 4] = h.fz_min[ks, legs] - offset[:, 4]
        ub[:, 4] = h.fz_max[ks, legs] - offset[:, 4]
        lb, ub = lb.reshape(-1), ub.reshape(-1)
    return CondensedQp(QpProblem(H, f, st.A_in, lb, ub), mask, du_fixed, s, Gz)
