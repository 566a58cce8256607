"""Per-cell torque ellipsoids: the minimum bounding ellipsoid SDP (4.16) and its check.

For a cell ``c_k`` with vertices ``q_i`` the SDP (4.16) is::

    minimize tr(W X)  subject to  X >= J(q_i) J(q_i)^T  (LMI (4.15)),  W = I

so that ``u^T X u <= tau_max^2`` (4.14) implies the torque limit (4.11)
``|J(q_i)^T u|_2 <= tau_max`` at the vertices.  The thesis observes (Fig. 4.4) that samples
beyond the vertices do not change ``X``; :func:`check_conservativeness` measures whether
the implication also holds in the cells' interiors, and :func:`cell_ellipsoids` can inflate
``X_k`` by the worst sampled ratio so that it does at every sample.

Solved with Drake (Clarabel, SCS fallback) each time :func:`cell_ellipsoids` is called,
once per :func:`~panther_drake.planning.micp.r1.plan_r1` (its polish step reuses them): no
results are kept between calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver

from panther_drake.planning.micp.cspace import Cell, CSpaceConfig, jacobian, triangulate


def bounding_ellipsoid(matrices: np.ndarray) -> np.ndarray:
    """Solves (4.16) for PSD matrices ``J_i J_i^T`` (N, n, n): the ``X`` of least trace with
    ``X >= every matrix``.

    Raises:
        RuntimeError: if neither Clarabel nor SCS solves the SDP.
    """
    M = np.asarray(matrices, dtype=float)
    if M.ndim != 3 or M.shape[1] != M.shape[2]:
        raise ValueError(f"matrices must be (N, n, n), got {M.shape}")
    n = M.shape[1]
    prog = MathematicalProgram()
    X = prog.NewSymmetricContinuousVariables(n, "X")
    with np.errstate(invalid="ignore"):  # numpy on object arrays (RobotLocomotion/drake#17898)
        for Mi in M:
            prog.AddPositiveSemidefiniteConstraint(X - Mi)  # (4.15)
        prog.AddLinearCost(np.trace(X))  # (4.16), W = I ("hip and knee motors are the same")
    for solver in (ClarabelSolver(), ScsSolver()):
        result = solver.Solve(prog)
        if result.is_success():
            Xv = result.GetSolution(X)
            return 0.5 * (Xv + Xv.T)
    raise RuntimeError(f"SDP (4.16) failed: {result.get_solution_result()}")


@dataclass(frozen=True)
class CellEllipsoids:
    """Cells with their ellipsoid matrices ``X_k`` (N_d, 2, 2) (m^2, so ``u^T X u`` is N^2 m^2)
    and Cholesky-type factors ``L_k`` with ``X_k = L_k L_k^T`` (so (4.17) is the cone
    ``|L_k^T u| <= tau_max``)."""

    config: CSpaceConfig
    cells: tuple[Cell, ...]
    X: np.ndarray
    L: np.ndarray
    #: Factor by which each X_k was inflated after the sampling check (1 = the SDP's X).
    inflation: np.ndarray


def _factor(X: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(X)
    return V @ np.diag(np.sqrt(np.maximum(w, 0.0)))


def _ratios(cell: Cell, X: np.ndarray, config: CSpaceConfig, n: int,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: ``lambda_max(X^-1/2 J J^T X^-1/2)`` and the mean over directions of
    ``sqrt(d^T X d / d^T J J^T d)``-based retained capacity."""
    pts = cell.sample(n, rng)
    J = jacobian(pts, config.params)
    JJt = J @ np.swapaxes(J, -1, -2)
    w, V = np.linalg.eigh(X)
    Xi = V @ np.diag(1.0 / np.sqrt(w)) @ V.T
    lam = np.linalg.eigvalsh(Xi @ JJt @ Xi)[:, -1]
    angles = np.linspace(0.0, np.pi, 36, endpoint=False)
    D = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    true = np.einsum("di,kij,dj->kd", D, JJt, D)
    relaxed = np.einsum("di,ij,dj->d", D, X, D)
    # Largest force along d: tau/sqrt(d^T X d) (relaxed) vs tau/sqrt(d^T J J^T d) (true).
    retained = np.sqrt(true / relaxed[None, :]).mean(axis=1)
    return lam, retained


def cell_ellipsoids(config: CSpaceConfig | None = None, inflate: bool = True,
                    n_check: int = 400, seed: int = 0) -> CellEllipsoids:
    """The triangulation of ``config`` and the SDP (4.16) solution per cell.

    With ``inflate`` each ``X_k`` is scaled by ``max(1, lambda_max)`` over ``n_check``
    samples of its cell (see :func:`check_conservativeness`), so the relaxed constraint
    implies (4.11) at every sample and not only at the vertices.  Deterministic for a given
    ``seed`` (the triangulation's and the samples' random generator).
    """
    config = config or CSpaceConfig()
    cells = tuple(triangulate(config, seed))
    rng = np.random.default_rng(seed)
    Xs, Ls, infl = [], [], []
    for cell in cells:
        J = jacobian(cell.vertices, config.params)
        X = bounding_ellipsoid(J @ np.swapaxes(J, -1, -2))  # vertices only (Fig. 4.4)
        factor = 1.0
        if inflate:
            lam, _ = _ratios(cell, X, config, n_check, rng)
            factor = max(1.0, float(lam.max())) * (1.0 + 1e-6)
        Xs.append(factor * X)
        Ls.append(_factor(factor * X))
        infl.append(factor)
    return CellEllipsoids(config, cells, np.array(Xs), np.array(Ls), np.array(infl))


def check_conservativeness(ell: CellEllipsoids, n_samples: int = 1000, seed: int = 1) -> dict:
    """Samples every cell: does ``u^T X_k u <= tau^2`` imply ``|J(q)^T u| <= tau`` there?

    Returns a dict with, over all samples: ``max_ratio`` = max ``lambda_max(X^-1/2 J J^T
    X^-1/2)`` (<= 1 means the relaxed constraint is conservative at every sample; its square
    root is the worst torque overshoot factor), ``violating_fraction`` (samples with ratio >
    1), per-cell ``max_ratio_per_cell``, and ``mean_retained_capacity`` / ``min_retained_
    capacity``: the largest force the relaxation admits along a direction divided by the
    largest the true limit admits, averaged over 36 directions (1 = no loss).
    """
    rng = np.random.default_rng(seed)
    per_cell, retained_all, lam_all = [], [], []
    for cell, X in zip(ell.cells, ell.X, strict=True):
        lam, retained = _ratios(cell, X, ell.config, n_samples, rng)
        per_cell.append(float(lam.max()))
        lam_all.append(lam)
        retained_all.append(retained)
    lam = np.concatenate(lam_all)
    ret = np.concatenate(retained_all)
    return {
        "n_cells": len(ell.cells),
        "samples_per_cell": n_samples,
        "max_ratio": float(lam.max()),
        "torque_overshoot_factor": float(np.sqrt(max(lam.max(), 0.0))),
        "violating_fraction": float(np.mean(lam > 1.0 + 1e-9)),
        "max_ratio_per_cell": per_cell,
        "mean_retained_capacity": float(ret.mean()),
        "min_retained_capacity": float(ret.min()),
        "inflation": ell.inflation.tolist(),
    }
