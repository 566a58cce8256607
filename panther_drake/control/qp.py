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

:meth:`QpSolver.solve` takes a :class:`QpProblem` and returns a :class:`QpResult`;
:meth:`QpSolver.solve_arrays` is the same solve on the bare arrays, for a caller that
made them itself (the RF-MPC's compiled step: C-contiguous float arrays of consistent
shapes, ``lb <= ub``), without the two wrappers.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from panther_drake.jit import njit, specialize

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

@njit
def _crossed_bounds(lb: np.ndarray, ub: np.ndarray) -> bool:
    """Some ``lb > ub`` (compiled: the MPC builds a QP every step)."""
    for i in range(lb.size):
        if lb[i] > ub[i]:
            return True
    return False


@dataclass
class QpProblem:
    """``min 1/2 z^T H z + f^T z  s.t.  lb <= A z <= ub``; ``H`` (n, n), ``A`` (m, n).
    The arrays are made C-contiguous floats (copies only where they are not)."""

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def __post_init__(self) -> None:
        for name in ("H", "f", "A", "lb", "ub"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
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
    """Base class: ``solve(problem) -> QpResult``; never raises on a failed solve.

    A back end implements :meth:`_solve`; one that can skip the :class:`QpProblem`
    overrides :meth:`_solve_arrays` too (as :class:`DaqpSolver` does).
    """

    name: str = "base"

    def solve(self, problem: QpProblem) -> QpResult:
        z, ok, status, iters, seconds = self.solve_arrays(problem.H, problem.f, problem.A,
                                                          problem.lb, problem.ub)
        return QpResult(z, ok, status, self.name, seconds, iters)

    def solve_arrays(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lb: np.ndarray,
                     ub: np.ndarray) -> tuple[np.ndarray, bool, str, int, float]:
        """The solve of :meth:`solve` on the arrays of a :class:`QpProblem` (C-contiguous
        floats, shapes consistent, ``lb <= ub``: not checked here).  Returns ``(z,
        success, status text, iterations, wall time (s))``; ``z`` is a C-contiguous
        float array."""
        t0 = time.perf_counter()
        n = f.shape[0]
        if n == 0:
            return np.zeros(0), True, "empty", 0, 0.0
        try:
            z, ok, status, iters = self._solve_arrays(H, f, A, lb, ub)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            z, ok, status, iters = np.full(n, np.nan), False, f"error: {e}", 0
        # A sum is non-finite iff an entry is (or it overflows: then look closer).
        if ok and not (math.isfinite(sum(z.tolist())) or np.isfinite(z).all()):
            ok, status = False, "non-finite solution"
        return z, ok, status, iters, time.perf_counter() - t0

    def _solve_arrays(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lb: np.ndarray,
                      ub: np.ndarray) -> tuple[np.ndarray, bool, str, int]:
        """Back-end solve on the arrays: ``(z, success, status text, iterations)`` with
        ``z`` a C-contiguous float array (default: :meth:`_solve` of a :class:`QpProblem`
        made of them)."""
        z, ok, status, iters = self._solve(QpProblem(H, f, A, lb, ub))
        return np.ascontiguousarray(z, dtype=float), ok, status, iters

    @abstractmethod
    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        """Back-end solve: ``(z, success, status text, iterations)``."""


@njit
def _has_equalities(lb: np.ndarray, ub: np.ndarray) -> bool:
    """Some row has ``lb == ub`` (an equality)."""
    for i in range(lb.size):
        if lb[i] == ub[i]:
            return True
    return False


class DaqpSolver(QpSolver):
    """DAQP (dual active set, dense).  Exact to round-off.

    The bounds are passed as they are (DAQP takes infinite bounds: the results equal
    those with the infinities clipped to +-1e20, bit for bit, on the recorded MPC
    problems); equality rows (``lb == ub``) are marked as such.
    """

    name = "daqp"

    def __init__(self) -> None:
        import daqp

        self.daqp = daqp
        # Looked up once (numba's type dispatch costs microseconds per call).
        self._has_equalities = specialize(_has_equalities, np.zeros(1), np.zeros(1))

    def daqp_arguments(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lb: np.ndarray,
                       ub: np.ndarray) -> tuple:
        """The arguments ``(H, f, A, bupper, blower, sense)`` this back end passes to
        ``daqp.solve`` (``sense`` None without equality rows)."""
        sense = None
        if self._has_equalities(lb, ub):
            sense = np.where(lb == ub, 5, 0).astype(np.intc)  # 5: an equality row
        return H, f, A, ub, lb, sense

    def _solve(self, problem: QpProblem) -> tuple[np.ndarray, bool, str, int]:
        return self._solve_arrays(problem.H, problem.f, problem.A, problem.lb, problem.ub)

    def _solve_arrays(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lb: np.ndarray,
                      ub: np.ndarray) -> tuple[np.ndarray, bool, str, int]:
        z, _, flag, info = self.daqp.solve(*self.daqp_arguments(H, f, A, lb, ub))
        ok = flag in (1, 2)  # 1 optimal, 2 soft-optimal
        return z, ok, f"exitflag {flag}", info["iterations"]  # z: float64, C-contiguous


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
