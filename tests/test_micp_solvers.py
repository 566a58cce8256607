"""The MIP back-end switch: Drake B&B (subprocess) and SCIP agree; infeasible and limits."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from panther_drake.planning.solvers import ScipOptions, solve_mip, to_scip


def _knapsack(extra_infeasible: bool = False):
    with np.errstate(invalid="ignore"):  # numpy on object arrays (RobotLocomotion/drake#17898)
        return _build_knapsack(extra_infeasible)


def _build_knapsack(extra_infeasible: bool):
    prog = MathematicalProgram()
    b = prog.NewBinaryVariables(4, "b")
    x = prog.NewContinuousVariables(2, "x")
    w = np.array([3.0, 4.0, 5.0, 6.0])
    prog.AddLinearConstraint(w @ b <= 10.0)
    prog.AddBoundingBoxConstraint(-2.0, 2.0, x)
    prog.AddLorentzConeConstraint(np.array([1.0 + b[0], x[0], x[1]]))  # |x| <= 1 + b0
    prog.AddRotatedLorentzConeConstraint(np.array([1.0 + 0 * x[0], 1.0 + b[1], x[1]]))
    prog.AddLinearCost(-(np.array([4.0, 5.0, 6.0, 7.0]) @ b) - x[0])
    prog.AddQuadraticCost(0.5 * (x[1] - 0.3) ** 2)
    if extra_infeasible:
        prog.AddLinearConstraint(b[2] + b[3] >= 2.0)  # 5 + 6 > 10
    return prog, b, x


def test_bnb_and_scip_agree():
    prog, b, _x = _knapsack()
    r_bnb = solve_mip(prog, "bnb", time_limit=30)
    r_scip = solve_mip(prog, "scip", time_limit=30)
    assert r_bnb.status == r_scip.status == "optimal"
    assert r_bnb.objective == pytest.approx(r_scip.objective, abs=1e-4)
    np.testing.assert_allclose(r_bnb.value(b), r_scip.value(b), atol=1e-6)
    assert r_scip.gap is not None and r_scip.gap <= 1e-3
    assert r_scip.nodes >= 1
    for key in ("solver", "status", "objective", "best_bound", "gap", "nodes", "time_s"):
        assert key in r_bnb.report()


def test_infeasible_gives_certificate_not_solution():
    prog, _, _ = _knapsack(extra_infeasible=True)
    for solver in ("bnb", "scip"):
        r = solve_mip(prog, solver, time_limit=30)
        assert r.status == "infeasible"
        assert r.x is None and r.certificate is not None
        with pytest.raises(RuntimeError):
            r.value(prog.decision_variables())


def test_errors():
    prog, _, _ = _knapsack()
    with pytest.raises(ValueError):
        solve_mip(prog, "cplex")
    with pytest.raises(ValueError):
        solve_mip(prog, "bnb", time_limit=-1)
    _model, xs = to_scip(prog)
    assert len(xs) == prog.num_vars()


def test_scip_options():
    """Emphasis, presolve, heuristics, branching priorities and a (partial) start keep the
    optimum; bad settings are rejected."""
    prog, b, _x = _knapsack()
    ref = solve_mip(prog, "scip", time_limit=30)
    start = {v.get_id(): val for v, val in zip(prog.decision_variables(), ref.x, strict=True)}
    opts = ScipOptions(emphasis="feasibility", presolve="aggressive", heuristics="fast",
                       priorities={v.get_id(): 10 for v in b}, start=start,
                       params={"timing/clocktype": 1})
    r = solve_mip(prog, "scip", time_limit=30, scip=opts)
    assert r.status == "optimal"
    assert r.objective == pytest.approx(ref.objective, abs=1e-6)
    assert r.cpu_s is not None and r.cpu_s >= 0.0
    np.testing.assert_allclose(r.value(b), ref.value(b), atol=1e-6)
    for bad in (ScipOptions(emphasis="fastest"), ScipOptions(presolve="max")):
        with pytest.raises(ValueError):
            solve_mip(prog, "scip", time_limit=30, scip=bad)
