"""Small pieces of the MICP planners' programs: matrix-form constraints, the exact
discrete-time flight of (4.5), reading a solution.

- :func:`add_rows`: ``A x <= b`` (or ``==``) on a vector of decision variables, in
  matrix form (no symbolic expressions, which cost most of a program's build time).
- :func:`discrete_flight`: the aerial-phase kinematics (4.5) in any dimension with the
  aerial time chosen from a grid by binaries and the take-off velocity disaggregated over
  the grid, which makes the bilinear ``v T`` and the square ``T^2`` of Section 4.2.4 exact
  and linear (the convex hull of the disjunction over the grid).
- :func:`values`: values of variables, affine expressions or constants in a
  :class:`~panther_drake.planning.solvers.MipResult`; :func:`solution_getter` the same at
  any point ``x`` of a program's decision variables.
- The fix-and-solve incumbents' pieces, shared by R1's and R2's
  (:mod:`.r1_incumbent`, :mod:`.incumbent`): :func:`segment_sequence` (a guess of the
  footholds' segments), :func:`fix_variables` (a clone with variables fixed),
  :func:`start_values` (a solution as SCIP's start) and :class:`Incumbent` (a stage-wise
  search's result).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram
from pydrake.symbolic import Expression, Variable

from panther_drake.planning import solvers


def add_rows(prog: MathematicalProgram, A: np.ndarray, b: np.ndarray, x: np.ndarray,
             equality: bool = False) -> None:
    """``A x <= b`` (``equality``: ``A x == b``) for a vector of decision variables ``x``;
    nothing for zero rows."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    if A.shape[0] == 0:
        return
    x = np.asarray(x, dtype=object).reshape(-1)
    if equality:
        prog.AddLinearEqualityConstraint(A, b, x)
    else:
        prog.AddLinearConstraint(A, np.full(b.shape, -np.inf), b, x)


def affine_rows(exprs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(C, d, x)`` with ``exprs = C x + d`` for affine expressions (or variables or
    constants) ``exprs`` (any shape, flattened)."""
    E = [e if isinstance(e, Expression) else Expression(e)
         for e in np.asarray(exprs, dtype=object).reshape(-1)]
    from pydrake.symbolic import DecomposeAffineExpressions

    C, d, x = DecomposeAffineExpressions(E)
    return C, d, x


def equate(prog: MathematicalProgram, lhs, rhs) -> None:
    """``lhs == rhs`` component-wise for affine expressions / variables / constants; a
    constant row is checked instead (ValueError if it is violated)."""
    with np.errstate(invalid="ignore"):
        diff = np.asarray(lhs, dtype=object).reshape(-1) - np.asarray(rhs, dtype=object
                                                                      ).reshape(-1)
    C, d, x = affine_rows(diff)
    keep = np.any(C != 0.0, axis=1) if C.size else np.zeros(len(d), dtype=bool)
    if np.any(np.abs(d[~keep]) > 1e-9):
        raise ValueError("a constant equality of the program is violated")
    if np.any(keep):
        prog.AddLinearEqualityConstraint(C[keep], -d[keep], x)


def less_equal(prog: MathematicalProgram, exprs, bound=0.0) -> None:
    """``exprs <= bound`` component-wise (affine); constant rows are checked instead."""
    with np.errstate(invalid="ignore"):
        diff = np.asarray(exprs, dtype=object).reshape(-1) - np.broadcast_to(
            np.asarray(bound, dtype=object), np.shape(np.asarray(exprs, dtype=object)
                                                      .reshape(-1)))
    C, d, x = affine_rows(diff)
    keep = np.any(C != 0.0, axis=1) if C.size else np.zeros(len(d), dtype=bool)
    if np.any(d[~keep] > 1e-9):
        raise ValueError("a constant inequality of the program is violated")
    if np.any(keep):
        prog.AddLinearConstraint(C[keep], np.full(int(keep.sum()), -np.inf), -d[keep], x)


def air_times(t_air: tuple[float, float], step: float) -> np.ndarray:
    """The aerial-time grid ``t_air[0] + k step`` up to ``t_air[1]`` (s)."""
    n = int(np.floor((t_air[1] - t_air[0]) / step + 1e-9))
    return t_air[0] + step * np.arange(n + 1)


def discrete_flight(prog: MathematicalProgram, taus: np.ndarray, v_ranges, a_g: np.ndarray,
                    q_lift, v_lift, q_td, v_td, name: str):
    """(4.5) from lift-off ``(q_lift, v_lift)`` to touchdown ``(q_td, v_td)`` (affine
    expressions, dimension ``d``) with gravity ``a_g`` (d,): ``T = sum_k tau_k lam_k``
    (``lam`` binary, one of them 1), ``v = sum_k v_k`` with ``lam_k lo <= v_k <= lam_k hi``
    per axis (``v_ranges``: (d, 2), the take-off velocity range), then
    ``q_td = q_lift + sum_k tau_k v_k + a_g/2 sum_k tau_k^2 lam_k`` and
    ``v_td = v_lift + a_g T``.  Returns ``(T, lam)`` (an expression and the binaries)."""
    taus = np.asarray(taus, dtype=float)
    K = taus.size
    lam = prog.NewBinaryVariables(K, f"B_mc{name}")
    prog.AddLinearEqualityConstraint(np.ones((1, K)), [1.0], lam)
    d = len(a_g)
    for i in range(d):
        lo, hi = v_ranges[i]
        vk = prog.NewContinuousVariables(K, f"v_k{name}_{i}")
        # lam_k lo <= v_k <= lam_k hi
        A = np.hstack([np.eye(K), -hi * np.eye(K)])
        add_rows(prog, A, np.zeros(K), np.concatenate([vk, lam]))
        A = np.hstack([-np.eye(K), lo * np.eye(K)])
        add_rows(prog, A, np.zeros(K), np.concatenate([vk, lam]))
        with np.errstate(invalid="ignore"):
            equate(prog, np.array([np.sum(vk)]), np.array([v_lift[i]]))
            equate(prog, np.array([q_td[i]]),
                   np.array([q_lift[i] + taus @ vk + 0.5 * a_g[i] * ((taus**2) @ lam)]))
            equate(prog, np.array([v_td[i]]), np.array([v_lift[i] + a_g[i] * (taus @ lam)]))
    with np.errstate(invalid="ignore"):
        T = taus @ lam
    return T, lam


def values(result: solvers.MipResult, arr) -> np.ndarray:
    """Values of variables, affine expressions or constants (any shape) in a solution."""
    a = np.asarray(arr, dtype=object)
    out = np.empty(a.shape, dtype=float)
    for idx, e in np.ndenumerate(a):
        if isinstance(e, Variable):
            out[idx] = result.value(np.array([e]))[0]
        elif isinstance(e, Expression):
            env = {v: float(result.value(np.array([v]))[0]) for v in e.GetVariables()}
            out[idx] = e.Evaluate(env)
        else:
            out[idx] = float(e)
    return out


def solution_getter(prog: MathematicalProgram, x: np.ndarray):
    """``get(a)``: the values of variables, affine expressions or constants ``a`` (any
    shape) of ``prog`` at ``x``, its decision variables' values (:func:`values`)."""
    idx = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    point = solvers.MipResult("point", "given", x=np.asarray(x, dtype=float), _index=idx)
    return lambda a: values(point, a)


def fix_variables(prog: MathematicalProgram, pairs) -> MathematicalProgram:
    """A clone of ``prog`` with the variables of each ``(variables, values)`` pair fixed
    to the values (bounds only: a solution of the clone is one of ``prog``)."""
    out = prog.Clone()
    for v, val in pairs:
        v = np.asarray(v, dtype=object).reshape(-1)
        if v.size:
            val = np.asarray(val, dtype=float).reshape(-1)
            out.AddBoundingBoxConstraint(val, val, v)
    return out


def start_values(prog: MathematicalProgram, x: np.ndarray) -> dict[int, float]:
    """``{variable id: value}`` of the point ``x`` of ``prog``'s decision variables, for
    :class:`~panther_drake.planning.solvers.ScipOptions` ``start``."""
    return {v.get_id(): float(val) for v, val in zip(prog.decision_variables(), x,
                                                     strict=True)}


def segment_sequence(terrain, n_after: int) -> list[int]:
    """A guess of the foothold segment (index) of each of the ``n_after`` stances after
    the first: the last is the segment under the goal region's centre; the ``n_after - 1``
    before it go, in x order, on the segments strictly between the start's and the goal's,
    spread evenly over them (the goal's segment again when there are none).

    Raises:
        ValueError: no segment under the goal's centre.
    """
    i0 = terrain.segment_index(float(terrain.start[0]))
    goal_x = float(terrain.goal.array().mean(axis=0)[0])
    ig = terrain.segment_index(goal_x)
    if ig is None:
        raise ValueError(f"terrain {terrain.name!r}: no segment under the goal's centre "
                         f"(x = {goal_x:.3f} m)")
    order = sorted(range(len(terrain.segments)), key=lambda i: terrain.segments[i].x_lo)
    a, b = sorted((order.index(i0), order.index(ig)))
    between = [order[k] for k in range(a + 1, b)]
    if order.index(ig) < order.index(i0):
        between = between[::-1]
    seq = [between[min(len(between) - 1, (k * len(between)) // max(n_after - 1, 1))]
           if between else ig for k in range(n_after - 1)]
    return [*seq, ig]


@dataclass
class Incumbent:
    """A fix-and-solve search's result: the solution (values of the program's decision
    variables, None if no stage found one), the stage that found it, its objective, one
    entry per stage tried (status, objective, CPU s, nodes, binaries left free) and the
    CPU seconds spent."""

    x: np.ndarray | None
    stage: str | None
    objective: float | None
    stages: list[dict] = field(default_factory=list)
    cpu_s: float = 0.0

    @property
    def found(self) -> bool:
        return self.x is not None

    def start(self, prog: MathematicalProgram) -> dict[int, float]:
        """``{variable id: value}`` of the solution (for ``ScipOptions.start``)."""
        return start_values(prog, self.x)

    def report(self) -> dict:
        return {"found": self.found, "stage": self.stage, "objective": self.objective,
                "stages": self.stages, "cpu_s": self.cpu_s}
