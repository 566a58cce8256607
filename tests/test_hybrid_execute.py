"""Executing a hybrid plan on R1's Drake plant (Fig. 5.1, Fig. 5.8); slow."""

import pytest

from panther_drake.planning.hybrid.planner import plan_hybrid
from panther_drake.planning.terrains import hybrid_terrain


@pytest.mark.slow
def test_experiment_plan_runs_on_the_plant():
    """On ideal motors (the full torque at any speed; the TO^1's model)."""
    execute_plan = pytest.importorskip("panther_drake.sim.r1_execute").execute_plan
    terrain = hybrid_terrain("experiment")
    res = plan_hybrid(terrain, seed=0)
    assert res.success and res.verification["ok"]
    m = execute_plan(res.plan, terrain, motor=False)
    print({k: m[k] for k in ("com_rms_deviation_m", "com_max_deviation_m", "max_abs_torque",
                             "saturated_fraction", "final_com")})
    assert not m["fell"]
    assert m["reached_goal"]  # on the 0.9 m platform, via the 0.4 m one
    assert m["com_rms_deviation_m"] < 0.06  # ~3 cm (was 0.64 m)
    assert m["com_max_deviation_m"] < 0.2
    assert m["stances_reached"] == m["n_stances"]  # the contact observer saw every stance
    assert m["max_abs_torque"] <= m["torque_limit"] + 1e-9  # Fig. 5.8: within 10 N m


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "the hybrid TO^1 bounds the joint speeds but not the torque at speed: on the default "
    "plant, the motors' torque-speed line on, the Fig. 5.1 plan's CoM is 0.67 m RMS "
    "(1.33 m max) off the plan, 18 % of the torque samples at the limit"))
def test_experiment_plan_runs_on_the_motors():
    execute_plan = pytest.importorskip("panther_drake.sim.r1_execute").execute_plan
    terrain = hybrid_terrain("experiment")
    res = plan_hybrid(terrain, seed=0)
    m = execute_plan(res.plan, terrain)
    assert m["reached_goal"] and not m["fell"]
    assert m["com_rms_deviation_m"] < 0.06
