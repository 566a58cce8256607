"""The MIP back-end switch: Drake B&B (subprocess) and SCIP agree; infeasible and limits."""

import warnings

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from panther_drake.planning.solvers import (
    ScipOptions,
    program_data,
    program_from_data,
    solve_mip,
    to_scip,
)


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


def test_bnb_child_gets_the_program_as_data_without_fork():
    """B&B's child process rebuilds the program from arrays (no fork of this multi-threaded
    process: Python 3.12 warns about one); the copy has the same variables, bindings and
    costs, and B&B on it finds the same optimum."""
    prog, b, _x = _knapsack()
    data = program_data(prog)
    copy = program_from_data(data)
    assert copy.num_vars() == prog.num_vars()
    assert [v.get_type() for v in copy.decision_variables()] == [
        v.get_type() for v in prog.decision_variables()]
    assert len(copy.GetAllConstraints()) == len(prog.GetAllConstraints())
    assert len(copy.GetAllCosts()) == len(prog.GetAllCosts())
    rng = np.random.default_rng(0)
    for _ in range(5):
        z = rng.uniform(-1.0, 1.0, prog.num_vars())
        for c, c2 in zip(prog.GetAllConstraints(), copy.GetAllConstraints(), strict=True):
            i = [prog.FindDecisionVariableIndex(v) for v in c.variables()]
            i2 = [copy.FindDecisionVariableIndex(v) for v in c2.variables()]
            assert i == i2
            np.testing.assert_allclose(c.evaluator().Eval(z[i]), c2.evaluator().Eval(z[i2]))
        assert sum(float(prog.EvalBinding(c, z)[0]) for c in prog.GetAllCosts()) == (
            pytest.approx(sum(float(copy.EvalBinding(c, z)[0]) for c in copy.GetAllCosts())))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        r = solve_mip(prog, "bnb", time_limit=30)
    assert r.status == "optimal"
    r_scip = solve_mip(prog, "scip", time_limit=30)
    assert r.objective == pytest.approx(r_scip.objective, abs=1e-4)
    np.testing.assert_allclose(r.value(b), r_scip.value(b), atol=1e-6)
    # A binding the copy does not know: no data (B&B then forks the process as before).
    other = MathematicalProgram()
    y = other.NewContinuousVariables(1)
    other.AddConstraint(lambda v: v**3, [0.0], [1.0], y)
    assert program_data(other) is None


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


def test_time_limits_count_cpu_seconds_by_default():
    """The limit's clock: CPU by default (SCIP's timing/clocktype 1, the B&B child's CPU
    time read from /proc), wall on request; the reports say which, and a busy-waiting
    process' CPU seconds are what /proc reports."""
    import os
    import time

    from panther_drake.planning.solvers import _process_cpu_seconds

    prog, _b, _x = _knapsack()
    for solver in ("scip", "bnb"):
        cpu = solve_mip(prog, solver, time_limit=30)
        assert cpu.status == "optimal" and cpu.clock == "cpu" and cpu.cpu_s is not None
        assert cpu.report()["clock"] == "cpu"
        wall = solve_mip(prog, solver, time_limit=30, clock="wall")
        assert wall.status == "optimal" and wall.clock == "wall"
    c0, t0 = _process_cpu_seconds(os.getpid()), time.process_time()
    while time.process_time() - t0 < 0.3:
        pass
    assert _process_cpu_seconds(os.getpid()) - c0 == pytest.approx(0.3, abs=0.05)
    assert _process_cpu_seconds(2**22 + 12345) is None  # no such process
    with pytest.raises(ValueError, match="clock"):
        solve_mip(prog, "scip", clock="sundial")
