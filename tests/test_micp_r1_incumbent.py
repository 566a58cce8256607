"""Fix-and-solve incumbents for R1's MICP (4.19) at test size: feasible for the full
program, SCIP started from one reaches the same optimum, a plan's own choices solve."""

import numpy as np
import pytest

from panther_drake.planning import solvers
from panther_drake.planning.micp import r1_incumbent as ri
from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.r1 import R1PlanConfig, _to_plan, build_program, plan_r1
from panther_drake.planning.terrains import micp_terrain

pytestmark = pytest.mark.skipif(not solvers.available_solvers()["scip"],
                                reason="SCIP is not installed")

#: Test size (6 cells, 4 nodes, order 3, T_air grid 0.1 s), the MILP form SCIP solves.
CFG = R1PlanConfig(n_jumps=1, n_nodes=4, bezier_order=3, t_air_step=0.1,
                   objective="goal_l1", torque_polygon=12,
                   cspace=CSpaceConfig(n_angle=3, n_radius=1))
SCIP = solvers.ScipOptions(params={"timing/clocktype": 1})


@pytest.fixture(scope="module")
def step_up():
    rp = build_program(micp_terrain("step_up"), CFG)
    cold = solvers.solve_mip(rp.prog, "scip", 60.0, 1e-4, scip=SCIP)
    assert cold.status == "optimal"
    return rp, cold


def _violations(prog, x, tol=1e-6):
    return [b for b in prog.GetAllConstraints()
            if not b.evaluator().CheckSatisfied(prog.GetBindingVariableValues(b, x), tol)]


def test_incumbent_feasible_and_scip_from_it_reaches_the_optimum(step_up):
    rp, cold = step_up
    inc = ri.incumbent_for(rp, stage_limit=30.0)
    assert inc.found, inc.report()
    assert _violations(rp.prog, inc.x) == []  # feasible for the full program
    assert inc.objective >= cold.objective - 1e-6
    warm = solvers.solve_mip(rp.prog, "scip", 60.0, 1e-4, scip=ri.scip_start(rp, inc, SCIP))
    assert warm.status == "optimal"
    assert warm.objective == pytest.approx(cold.objective, abs=1e-6)


def test_a_plans_own_choices_give_its_optimum(step_up):
    """choices_from_plan reads back the optimum's segments, aerial times and cells: the
    program with all of them fixed is feasible at the optimum's objective."""
    rp, cold = step_up
    idx = {v.get_id(): i for i, v in enumerate(rp.prog.decision_variables())}
    plan = _to_plan(rp, lambda a: np.vectorize(
        lambda e: cold.x[idx[e.get_id()]] if hasattr(e, "get_id") else
        e.Evaluate({v: cold.x[idx[v.get_id()]] for v in e.GetVariables()})
        if hasattr(e, "Evaluate") else float(e), otypes=[float])(np.asarray(a, dtype=object)))
    ch = ri.choices_from_plan(rp, plan)
    val = np.vectorize(lambda v: cold.x[idx[v.get_id()]], otypes=[float])
    assert ch.segments == [int(np.argmax(val(b))) for b in rp.b_fp]
    assert ch.air == [int(np.argmax(val(b))) for b in rp.b_mc]
    inc = ri.find_incumbent(rp, ch, stages=("cells",))
    assert inc.stage == "cells", inc.report()
    assert inc.objective == pytest.approx(cold.objective, abs=1e-6)


def test_plan_r1_with_the_incumbent_hook():
    plan, res = plan_r1(micp_terrain("step_up"), CFG.replace(incumbent="relaxed_cells"),
                        solver="scip", time_limit=60.0, speed_replan=False)
    assert res.status == "optimal" and plan is not None
    assert res.program_stats["incumbent"]["found"]
    assert res.verification["final_in_goal"] and res.verification["nodes_in_cspace"]
    with pytest.raises(ValueError, match="incumbent"):
        CFG.replace(incumbent="guess")


def test_cli_incumbent_flag(tmp_path, capsys):
    from panther_drake.cli import main

    js = tmp_path / "plan.json"
    rc = main(["plan", "r1", "--terrain", "step_up", "--jumps", "1", "--small",
               "--solver", "scip", "--flight-samples", "0", "--time-limit", "60",
               "--incumbent", "relaxed_cells", "--metrics", str(js)])
    assert rc == 0
    import json

    inc = json.loads(js.read_text())["plan"]["program"]["incumbent"]
    assert inc["found"] and inc["choices"]["segments"] == ["step"]
    assert main(["plan", "r1", "--incumbent", "guess"]) == 2  # bad input
