"""Executing an MICP plan on R1's Drake plant (Fig. 4.6): tracking, goal, torques, contact."""

import dataclasses

import numpy as np
import pytest

from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
from panther_drake.planning.micp.terrains import get_terrain
from panther_drake.planning.plan import JumpPlan
from panther_drake.robots.hopper_r1 import HopperR1Params
from panther_drake.sim.r1_execute import execute_plan


@pytest.fixture(scope="module")
def step_plan():
    terrain = get_terrain("step_up")
    cfg = R1PlanConfig(n_jumps=1, formulation="hull", n_nodes=4, bezier_order=3,
                       t_air_step=0.1, objective="goal_l1",
                       cspace=CSpaceConfig(n_angle=3, n_radius=1))
    plan, _ = plan_r1(terrain, cfg, solver="bnb", time_limit=60)
    assert plan is not None
    return terrain, plan


def test_step_up_executes_to_goal(step_plan):
    terrain, plan = step_plan
    m = execute_plan(plan, terrain)
    assert m["reached_goal"] and not m["fell"]
    assert m["stances_reached"] == 2
    assert m["max_abs_torque"] <= m["torque_limit"] + 1e-9
    assert m["com_rms_deviation_m"] < 0.08
    # The knee observer (2.18) detected the landing near the planned touchdown.
    (td,) = m["touchdown_times"]
    assert td is not None and abs(td - plan.stances[1].t_touchdown) < 0.15


def test_execute_rejects_bad_plans(step_plan):
    terrain, plan = step_plan
    with pytest.raises(ValueError):
        execute_plan(plan, terrain, HopperR1Params(total_mass=2.0))
    s = plan.stances[1]
    off = dataclasses.replace(s, foot=np.array([0.35, 0.0]))  # over the gap before the step
    with pytest.raises(ValueError):
        execute_plan(JumpPlan(plan.mass, [plan.stances[0], off]), terrain)
    with pytest.raises(ValueError):
        execute_plan(JumpPlan(plan.mass, []), terrain)
