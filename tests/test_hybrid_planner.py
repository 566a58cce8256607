"""The full hybrid planner (Algorithm 1) on the terrains of Figs. 5.4-5.5, the quasi-static
baseline (Section 5.4.3) and the CLI.  Every returned plan is re-verified independently."""

import json

import numpy as np
import pytest

from panther_drake.planning.hybrid.planner import HybridConfig, plan_hybrid, verify_plan
from panther_drake.planning.hybrid.quasi_static import (
    QuasiStaticConfig,
    plan_quasi_static,
    quasi_static_set,
    v_max_from_map,
)
from panther_drake.planning.hybrid.reachability import (
    DEFAULT_MAP_PATH,
    ReachabilityMap,
    load_default_map,
)
from panther_drake.planning.hybrid.stance_to import StanceTOConfig
from panther_drake.planning.plan import A_G
from panther_drake.planning.terrains import HYBRID_TERRAINS, hybrid_terrain
from panther_drake.robots.hopper_r1 import HopperR1Params

PARAMS = HopperR1Params.chapter5()


#: nine_jump (Fig. 5.5, about 11 stances) takes several seconds on a loaded machine: slow.
CASES = [pytest.param(n, marks=pytest.mark.slow) if n == "nine_jump" else n
         for n in HYBRID_TERRAINS]


@pytest.mark.parametrize("name", CASES)
def test_terrain_solved_and_verified(name):
    res = plan_hybrid(hybrid_terrain(name), seed=1)
    terrain = hybrid_terrain(name)
    assert res.success, res.message
    plan = res.plan
    assert plan.mass == pytest.approx(1.1)
    ver = verify_plan(plan, terrain, PARAMS)
    assert ver["ok"]
    # Torques recomputed from the leg's kinematics, friction, joint speeds.
    assert ver["max_torque"] <= PARAMS.torque_limit
    assert ver["max_friction_ratio"] <= 0.8 + 1e-6
    assert all(s["max_joint_speed"] <= PARAMS.speed_limit for s in ver["stances"])
    # Ballistic flights (4.5) that clear the terrain and forbidden regions.
    assert plan.continuity_error() < 1e-4
    for a, b in zip(plan.stances[:-1], plan.stances[1:], strict=True):
        T = b.t_touchdown - a.t_liftoff
        assert T > 0
        p0, v0 = a.liftoff_state(plan.mass)
        ts = np.linspace(0, T, 100)
        P = p0 + np.outer(ts, v0) + 0.5 * np.outer(ts * ts, A_G)
        assert not terrain.collides(P).any()
    # Starts at rest at the start, ends at rest in the goal.
    np.testing.assert_allclose(plan.stances[0].vel_touchdown, 0.0)
    p_end, v_end = plan.stances[-1].liftoff_state(plan.mass)
    assert terrain.in_goal(p_end)
    assert np.linalg.norm(v_end) < 1e-3
    # The time split of Fig. 5.6 adds up.
    t = res.timings
    assert t["rrt"] + t["shortcut"] + t["to"] <= t["total"] + 1e-6
    assert len(res.path_shortcut) <= len(res.path)


def test_same_seed_same_plan():
    t = hybrid_terrain("flat")
    a, b = plan_hybrid(t, seed=4), plan_hybrid(t, seed=4)
    assert a.success and b.success
    assert len(a.plan.stances) == len(b.plan.stances)
    for sa, sb in zip(a.plan.stances, b.plan.stances, strict=True):
        np.testing.assert_allclose(sa.foot, sb.foot)
        np.testing.assert_allclose(sa.grf_bezier, sb.grf_bezier, atol=1e-9)


def test_stances_in_worker_processes_give_the_same_plan():
    """TO^1 per stance through the persistent pool (``to_workers=2``) is the same pure
    computation as in-process, so the plan is identical."""
    t = hybrid_terrain("flat")
    a = plan_hybrid(t, seed=4)
    b = plan_hybrid(t, config=HybridConfig(to_workers=2), seed=4)
    assert a.success and b.success and b.verification["ok"]
    assert len(a.plan.stances) == len(b.plan.stances)
    for sa, sb in zip(a.plan.stances, b.plan.stances, strict=True):
        np.testing.assert_allclose(sa.grf_bezier, sb.grf_bezier, atol=1e-9)
    assert b.metrics()["cpu_to_workers_s"] > 0  # the workers' CPU time is accounted


def test_to_failures_trim_the_tree():
    """With a TO that cannot converge, every candidate path fails: the planner trims and
    resumes (Algorithm 1, line 14) until its budget runs out, and returns no plan."""
    cfg = HybridConfig(to=StanceTOConfig(max_iterations=1, minimize_torque=False),
                       max_time=1.5, use_to2=False)
    res = plan_hybrid(hybrid_terrain("flat"), config=cfg, seed=0)
    assert not res.success and res.plan is None
    assert res.trims >= 1 and res.to1_failures >= 1
    assert res.tree.size < res.tree.n  # trimmed nodes are gone


def test_quasi_static_baseline():
    rmap = load_default_map()
    v_max = v_max_from_map(rmap)
    assert 0.5 < v_max < 5.0
    region = quasi_static_set(v_max)
    assert region.contains(np.array([0.0, 0.9 * v_max]))
    assert not region.contains(np.array([0.0, 1.1 * v_max]))
    res = plan_quasi_static(hybrid_terrain("flat"), rmap, seed=0)
    assert res.success and len(res.path_shortcut) >= 2
    assert hybrid_terrain("flat").in_goal(res.path_shortcut[-1].p)
    # The quasi-static planner ignores momentum: a gap wider than its from-rest range
    # is out of reach (Fig. 5.7 (c)).
    far = hybrid_terrain(f"benchmark:h=0.5,w={max(1.2, 2 * v_max * v_max / 9.81)}")
    res = plan_quasi_static(far, rmap, QuasiStaticConfig(max_time=1.0), seed=0)
    assert not res.success



def test_a_shared_map_does_not_carry_results_between_runs():
    """The shipped map is loaded once per process and remembers its eroded polygons; a run
    on it after other runs returns the plan a run on a freshly loaded map returns, and no
    caller can change the shared map's arrays."""
    shared = load_default_map()
    assert load_default_map() is shared
    plan_hybrid(hybrid_terrain("stairs_lrr"), shared, seed=3)  # fills the shared memo
    a = plan_hybrid(hybrid_terrain("flat"), shared, seed=0)
    b = plan_hybrid(hybrid_terrain("flat"), ReachabilityMap.load(DEFAULT_MAP_PATH), seed=0)
    assert a.success and b.success and len(a.plan.stances) == len(b.plan.stances)
    for sa, sb in zip(a.plan.stances, b.plan.stances, strict=True):
        np.testing.assert_array_equal(sa.grf_bezier, sb.grf_bezier)
        np.testing.assert_array_equal(sa.foot, sb.foot)
        assert sa.t_touchdown == sb.t_touchdown
    for arr in (shared.success, shared.vin, shared.forward(None).vertices):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = arr[0]


def test_quasi_static_certifies_with_its_to_config():
    """``QuasiStaticConfig.to`` is the TO^1 that certifies the stances: on flat ground it
    succeeds with the default, and without friction (mu = 0, no horizontal force) no jump
    toward the goal can be certified."""
    from dataclasses import replace

    rmap = load_default_map()
    flat = hybrid_terrain("flat")
    ok = plan_quasi_static(flat, rmap, QuasiStaticConfig(max_time=5.0, budget_clock="cpu"),
                           seed=0)
    assert ok.success and ok.stances
    no_friction = replace(HybridConfig().to, mu=0.0)
    res = plan_quasi_static(flat, rmap, QuasiStaticConfig(max_time=1.5, budget_clock="cpu",
                                                          to=no_friction), seed=0)
    assert not res.success

def test_cli(tmp_path):
    from panther_drake.cli import main

    png, js, html = tmp_path / "p.png", tmp_path / "m.json", tmp_path / "r.html"
    assert main(["plan", "hybrid", "--terrain", "flat", "--seed", "2", "--plot", str(png),
                 "--metrics", str(js), "--record", str(html)]) == 0
    assert html.stat().st_size > 10_000
    m = json.loads(js.read_text())
    assert m["success"] and m["jumps"] >= 1 and png.stat().st_size > 10_000
    for key in ("time_rrt_s", "time_shortcut_s", "time_to_s", "tree_nodes", "to2_uses"):
        assert key in m
    assert main(["plan", "hybrid", "--terrain", "moon"]) == 2
    assert main(["plan", "reachability", "--plot", str(tmp_path / "map.png")]) == 0


def test_cli_execute_writes_scalar_metrics(tmp_path, capsys):
    """``--execute`` runs the plan on R1's plant, prints the tracking and writes it to the
    metrics without the per-sample arrays.  The hybrid TO^1 keeps the joints within the
    speed limit but not within the motors' torque-speed line: on the plant with the line
    the landings drive the knee past 33.4 rad/s (measured 39.8), so the run exits 1."""
    from panther_drake.cli import main

    js = tmp_path / "m.json"
    assert main(["plan", "hybrid", "--terrain", "flat", "--seed", "2", "--execute",
                 "--metrics", str(js)]) == 1
    out = capsys.readouterr().out
    assert "execution: CoM RMS" in out and "too fast for the motors" in out
    m = json.loads(js.read_text())
    ex = m["execution"]
    assert ex["stances_reached"] == ex["n_stances"] and not ex["fell"] and ex["reached_goal"]
    assert not ex["within_speed_limit"] and ex["max_joint_speed_rad_s"] > 33.4
    assert m["joint_speed"]["within_speed_limit"]  # the plan itself is within the limit
    assert not {"times", "com", "com_plan"} & set(ex)
