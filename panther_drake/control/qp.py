"""A small interface to dense convex QP solvers, for the condensed MPC QPs.

Every back end solves the same problem

    minimize    1/2 z^T H z + f^T z
    subject to  lb <= A z <= ub           (rows with lb = -inf are one-sided)

with ``H`` symmetric positive definite (the condensed RF-MPC Hessian always
is: it contains the control weight ``R_u > 0``).  Back ends:

- ``"daqp"``: DAQP, a dual active-set solver for dense QPs; exact (active-set
  solutions are accurate to round-off).  The default (measured fastest, see
  ``panther bench mpc``).
- ``"quadprog"``: Goldfarb-Idnani dual active set; exact; two-sided rows are
  split into two one-sided rows.
- ``"osqp"``: ADMM, set up anew for every problem (no warm start: the
  result depends only on the problem); solved to tight tolerances (1e-9)
  since its stopping test is relative.

A failed solve never raises: :class:`QpResult` carries ``success=False`` and
the solver's status text, and the caller (the MPC) decides what to do.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from panther_drake.jit import njit

__all__ = [
    "QP_SOLVERS",
    "DaqpSolver",
    "OsqpSolver",
    "QpProblem",
    "QpResult",
    "QpSolver",
    "QuadprogSolver",
    "make_qp_solver",
]

#: A finite stand-in for infinite bounds, for back ends that need one.
_BIG = 1e20


@njit
def _crossed_bounds(lb: np.ndarray, ub: np.ndarray) -> bool:
    """Some ``lb > ub`` (compiled: the MPC builds a QP every step)."""
    for i in range(lb.size):
        if lb[i] > ub[i]:
            return True
    return False


@dataclass
class QpProblem:
    """``min 1/2 z^T H z + f^T z  s.t.  lb <= A z <= ub``; ``H`` (n, n), ``A`` (m, n)."""

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def __post_init__(self) -> None:
        n = self.f.shape[0]
        if self.H.shape != (n, n):
            raise ValueError(f"QP: H must be ({n}, {n}), got {self.H.shape}")
        m = self.lb.shape[0]
        if self.A.shape != (m, n) or self.ub.shape != (m,):
            raise ValueError(
                f"QP: A must be ({m}, {n}) with lb, ub of length {m}; got A {self.A.shape}, "
                f"ub {self.ub.shape}"
            )
        if _crossed_bounds(self.lb, self.ub):
            raise ValueError("QP: infeasible bounds (some lb > ub)")

    @property
    def num_vars(self) -> int:
        return int(self.f.shape[0])

    @property
    def num_constraints(self) -> int:
        return int(self.lb.shape[0])


@dataclass
class QpResult:
    """Solution ``z`` (n,), ``success``, solver ``status`` text, wall ``solve_time`` (s)."""

    z: np.ndarray
    success: bool
    status: str
    solver: str
    solve_time: float
    iterations: int = 0


class QpSolver(ABC):
    """Base class: ``solve(problem) -> QpResult``; never raises on a failed solve."""

    name: str = "base"

    def solve(self, problem: QpProblem) -> QpResult:
        t0 = time.perf_counter()
        n = problem.num_vars
        if n == 0:
            return QpResult(np.zeros(0), True, "empty", self.name, 0.0)
        try:
            z, ok, status, iters = self._solve(problem)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            z, ok, status, iters = np.full(n, np.nan), False, f"error: {e}", 0
        if ok and not np.isfinite(z).all():
            ok, status = False, "non-finite solution"
        return QpResult(z, ok, status, self.name, time.perf_counter() - t0, iters)

    @abstractmethod
    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        """Back-end solve: ``(z, success, status text, iterations)``."""


class DaqpSolver(QpSolver):
    """DAQP (dual active set, dense).  Exact to round-off."""

    name = "daqp"

    def __init__(self) -> None:
        import daqp

        self._daqp = daqp

    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        m = problem.num_constraints
        A = np.ascontiguousarray(problem.A) if m else np.zeros((0, problem.num_vars))
        lb = np.maximum(problem.lb, -_BIG)
        ub = np.minimum(problem.ub, _BIG)
        sense = (lb == ub).astype(np.int32)
        sense *= 5  # equality rows
        z, _, flag, info = self._daqp.solve(
            np.ascontiguousarray(problem.H), np.ascontiguousarray(problem.f), A, ub, lb, sense
        )
        ok = flag in (1, 2)  # 1 optimal, 2 soft-optimal
        return np.asarray(z, dtype=float), ok, f"exitflag {flag}", int(info.get("iterations", 0))


class QuadprogSolver(QpSolver):
    """quadprog (Goldfarb-Idnani).  Exact; ``C^T z >= b`` form."""

    name = "quadprog"

    def __init__(self) -> None:
        import quadprog

        self._qp = quadprog

    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        A, lb, ub = problem.A, problem.lb, problem.ub
        eq = lb == ub
        lo = np.isfinite(lb) & ~eq
        hi = np.isfinite(ub) & ~eq
        C = np.vstack([A[eq], A[lo], -A[hi]]).T
        b = np.concatenate([ub[eq], lb[lo], -ub[hi]])
        try:
            z, _, _, iters, _, _ = self._qp.solve_qp(
                problem.H, -problem.f, C if C.size else np.zeros((problem.num_vars, 0)),
                b, int(eq.sum()),
            )
        except ValueError as e:  # quadprog reports infeasibility as ValueError
            return np.full(problem.num_vars, np.nan), False, str(e), 0
        return np.asarray(z), True, "optimal", int(iters[0])


class OsqpSolver(QpSolver):
    """OSQP (ADMM), set up anew for every problem: the result depends only on the
    problem passed in (no warm start from earlier calls, no state in the solver).

    The price is a fresh setup (sparse copies of ``H`` and ``A`` and a KKT
    factorization) and a cold start on every call, so more ADMM iterations than a
    warm-started solve of a similar problem; ``panther bench mpc`` gives the time.
    Solved to tight tolerances (``eps``, 1e-9 by default) since its stopping test is
    relative.
    """

    name = "osqp"

    def __init__(self, eps: float = 1e-9, max_iter: int = 20000) -> None:
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        self._sp = sp
        self._eps = eps
        self._max_iter = max_iter

    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        n, m = problem.num_vars, problem.num_constraints
        P = self._sp.csc_matrix(np.triu(problem.H))  # OSQP reads the upper triangle
        A = self._sp.csc_matrix(problem.A if m else np.zeros((0, n)))
        solver = self._osqp.OSQP()
        solver.setup(
            P, problem.f.copy(), A, problem.lb.copy(), problem.ub.copy(), eps_abs=self._eps,
            eps_rel=self._eps, max_iter=self._max_iter, polishing=False, verbose=False,
            warm_starting=False,
        )
        res = solver.solve(raise_error=False)
        status = str(res.info.status)
        ok = status.startswith("solved")
        return np.asarray(res.x, dtype=float), ok, status, int(res.info.iter)


#: Back-end names accepted by :func:`make_qp_solver`.
QP_SOLVERS: tuple[str, ...] = ("daqp", "quadprog", "osqp")


def make_qp_solver(name: str = "daqp") -> QpSolver:
    """A solver back end by name (one of :data:`QP_SOLVERS`)."""
    if name == "daqp":
        return DaqpSolver()
    if name == "quadprog":
        return QuadprogSolver()
    if name == "osqp":
        return OsqpSolver()
    raise ValueError(f"unknown QP solver {name!r}; choose one of {', '.join(QP_SOLVERS)}")
