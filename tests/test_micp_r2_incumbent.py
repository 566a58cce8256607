"""The fix-and-solve incumbent of R2's MICP (:mod:`panther_drake.planning.micp.incumbent`)
on the backward platform jump (one jump, double stance, 160 binaries): the guessed
segments, a pumped cell guess and a small MIP give a plan that satisfies every constraint
of the *unfixed* program and, checked against the true kinematics, lands in the goal
within the torque limit."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.planning.micp import incumbent as inc
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2 import R2PlanConfig, _to_plan, build_program, verify_plan
from panther_drake.planning.terrains import r2_terrain


def test_segment_sequence_puts_the_stepping_stone_between_start_and_goal():
    t = r2_terrain("parkour")
    assert inc.segment_sequence(t, R2PlanConfig(n_jumps=2)) == ["left_platform",
                                                                 "high_platform"]
    assert inc.segment_sequence(t, R2PlanConfig(n_jumps=1)) == ["high_platform"]
    assert inc.segment_sequence(r2_terrain("platform-backward"), R2PlanConfig()) == \
        ["platform"]


def test_bad_stage_and_segment_one_line():
    rp = build_program(r2_terrain("platform-forward"), R2PlanConfig(regions=("ds",)))
    with pytest.raises(ValueError, match="unknown stage"):
        inc.find_incumbent(rp, stages=("cells", "everything"))
    with pytest.raises(ValueError, match="not one of the footholds"):
        inc.segment_fixes(rp, ["moon"])


def test_incumbent_of_the_backward_jump_is_feasible_for_the_full_program():
    terrain = r2_terrain("platform-backward")
    cfg = R2PlanConfig(n_jumps=1, regions=("ds",))
    rp = build_program(terrain, cfg)
    res = inc.find_incumbent(rp, stages=("cells", "neighbours"), stage_limit=30.0, pump=10)
    assert res.found, res.report()
    # Every constraint of the program without the fixes holds at the incumbent.
    prog, x = rp.prog, res.x
    for b in prog.GetAllConstraints():
        vals = x[[prog.FindDecisionVariableIndex(v) for v in b.variables()]]
        assert b.evaluator().CheckSatisfied(vals, 1e-6), b
    binaries = np.concatenate([np.ravel(rp.b_cs[0]), *[np.ravel(b) for b in rp.b_mc]])
    bx = x[[prog.FindDecisionVariableIndex(v) for v in binaries]]
    assert np.allclose(bx, np.round(bx), atol=1e-6)
    # The plan, against the true kinematics: on the platform, in the goal, within limits.
    idx = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    from panther_drake.planning import solvers
    from panther_drake.planning.micp.mip_tools import values

    mip = solvers.MipResult("incumbent", "feasible", x=x, _index=idx)
    plan = _to_plan(rp, lambda a: values(mip, a))
    ver = verify_plan(plan, terrain, cfg)
    assert ver["foothold_segments"] == ["ground", "platform"]
    assert ver["final_in_goal"] and ver["footholds_on_segments"]
    assert ver["continuity_error"] < 1e-6
    assert ver["nodes_outside_cspace"] == 0 and ver["nodes_wrench_infeasible"] == 0
    assert ver["max_abs_torque_nodes"] <= cfg.params.torque_limit
    assert all(np.all(s.node_regions == cs.DS) for s in plan.stances)
