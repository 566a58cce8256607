"""Executing a hybrid plan on R1's Drake plant (Fig. 5.1, Fig. 5.8); slow."""

import pytest

from panther_drake.planning.hybrid.planner import plan_hybrid
from panther_drake.planning.terrains import hybrid_terrain


@pytest.mark.slow
def test_experiment_plan_runs_on_the_plant():
    execute_plan = pytest.importorskip("panther_drake.sim.r1_execute").execute_plan
    terrain = hybrid_terrain("experiment")
    res = plan_hybrid(terrain, seed=0)
    assert res.success and res.verification["ok"]
    m = execute_plan(res.plan, terrain)
    print({k: m[k] for k in ("com_rms_deviation_m", "com_max_deviation_m", "max_abs_torque",
                             "saturated_fraction", "final_com")})
    assert not m["fell"]
    assert m["reached_goal"]  # on the 0.9 m platform, via the 0.4 m one
    assert m["com_rms_deviation_m"] < 0.06  # ~3 cm (was 0.64 m)
    assert m["com_max_deviation_m"] < 0.2
    assert m["stances_reached"] == m["n_stances"]  # the contact observer saw every stance
    assert m["max_abs_torque"] <= m["torque_limit"] + 1e-9  # Fig. 5.8: within 10 N m
