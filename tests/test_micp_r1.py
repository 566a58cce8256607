"""The MIQCP (4.19) on small instances: both formulations, true constraints, infeasibility."""

import dataclasses

import numpy as np
import pytest

from panther_drake.planning import solvers
from panther_drake.planning.micp.cspace import CSpaceConfig, joint_torques
from panther_drake.planning.micp.r1 import R1PlanConfig, build_program, plan_r1
from panther_drake.planning.terrains import micp_terrain
from panther_drake.robots.hopper_r1 import HopperR1Params

#: Test size, and the thesis' (4.19) without the flight clearance (tested on its own in
#: test_micp_flight.py; its binaries take Drake's B&B minutes on these programs).
SMALL = dict(n_jumps=1, n_nodes=4, bezier_order=3, t_air_step=0.1, objective="goal_l1",
             flight_samples=0)


def _cfg(**kw):
    return R1PlanConfig(**{**SMALL, "cspace": CSpaceConfig(n_angle=3, n_radius=1), **kw})


@pytest.fixture(scope="module")
def step_plans():
    t = micp_terrain("step_up")
    return t, {f: plan_r1(t, _cfg(formulation=f), solver="bnb", time_limit=60,
                       speed_replan=False)
               for f in ("bigm", "hull")}


def _check_plan(plan, terrain, cfg):
    par = cfg.params
    # Dynamics (4.2): finite-difference acceleration of the CoM equals u/m + a_g.
    for s in plan.stances:
        t = np.linspace(0.02, s.duration - 0.02, 7)
        h = 1e-4
        p_m, _ = s.state(t - h, plan.mass)
        p_0, _ = s.state(t, plan.mass)
        p_p, _ = s.state(t + h, plan.mass)
        acc = (p_p - 2 * p_0 + p_m) / h**2
        np.testing.assert_allclose(acc, s.grf(t) / plan.mass + [0, -9.81], atol=1e-3)
        seg = terrain.segments[terrain.segment_index(s.foot[0])]
        assert abs(s.foot[1] - seg.height(s.foot[0])) < 1e-6  # foothold on its segment
        # Torque limit (4.11) with the true Jacobian at the nodes; friction cone (4.20).
        tn = np.linspace(0, s.duration, cfg.n_nodes)
        q, _ = s.state(tn, plan.mass)
        u = s.grf(tn)
        tau = joint_torques(q - s.foot, u, par)
        assert np.max(np.linalg.norm(tau, axis=1)) <= par.torque_limit + 1e-4
        assert np.all(np.abs(u @ seg.tangent) <= seg.mu * (u @ seg.normal) + 1e-6)
    assert plan.continuity_error() < 1e-6  # flights exactly ballistic (4.5)
    final, v = plan.stances[-1].liftoff_state(plan.mass)
    assert terrain.in_goal(final, tol=1e-6)
    np.testing.assert_allclose(v, 0.0, atol=1e-6)


def test_both_formulations_feasible_same_objective(step_plans):
    terrain, plans = step_plans
    for f, (plan, res) in plans.items():
        assert plan is not None, f
        assert res.mip.status == "optimal"
        _check_plan(plan, terrain, _cfg(formulation=f))
        assert plan.info["solver"]["status"] == "optimal"
        assert plan.info["verification"]["foothold_segments"][-1] == "step"
    # Same optimum within the solvers' guaranteed gaps (Drake's B&B: abs 1e-2).
    (ob_b, lb_b), (ob_h, lb_h) = [(plans[f][1].mip.objective, plans[f][1].mip.best_bound)
                                  for f in ("bigm", "hull")]
    assert lb_b <= ob_h + 1e-6 and lb_h <= ob_b + 1e-6
    assert abs(ob_b - ob_h) <= 1e-2 + 1e-6


def test_gap_terrain():
    t = micp_terrain("gap")
    plan, res = plan_r1(t, _cfg(formulation="hull"), solver="bnb", time_limit=60,
                        speed_replan=False)
    assert plan is not None and res.mip.solver == "bnb"
    assert plan.info["verification"]["foothold_segments"] == ["near", "far"]
    _check_plan(plan, t, _cfg())


def test_hull_footholds_same_optimum():
    """The convex-hull form of the segment disjunction (footholds, friction cones) gives a
    valid plan with the same optimum as the big-M form, on both back ends."""
    t = micp_terrain("gap")
    _, rref = plan_r1(t, _cfg(formulation="hull"), solver="bnb", time_limit=60,
                      speed_replan=False)
    cfg = _cfg(formulation="hull", hull_footholds=True)
    plan, res = plan_r1(t, cfg, solver="bnb", time_limit=60, speed_replan=False)
    assert plan is not None and res.mip.status == "optimal"
    _check_plan(plan, t, cfg)
    assert abs(res.mip.objective - rref.mip.objective) <= 1e-2 + 1e-6
    cfg_p = cfg.replace(torque_polygon=12)
    plan_p, res_p = plan_r1(t, cfg_p, solver="scip", time_limit=60, prioritize=True,
                            speed_replan=False)
    assert plan_p is not None and res_p.mip.status == "optimal"
    _check_plan(plan_p, t, cfg_p)
    assert plan_p.info["verification"]["foothold_segments"] == ["near", "far"]


def test_weak_robot_is_infeasible():
    t = micp_terrain("step_up")
    weak = CSpaceConfig(n_angle=3, n_radius=1, params=HopperR1Params(torque_limit=0.5))
    plan, res = plan_r1(t, _cfg(formulation="hull", cspace=weak), solver="bnb", time_limit=60)
    assert plan is None
    assert res.status == "infeasible" and res.mip.certificate is not None


def test_bad_config():
    with pytest.raises(ValueError):
        R1PlanConfig(formulation="sos")
    with pytest.raises(ValueError):
        R1PlanConfig(n_jumps=0)


@pytest.mark.long_solve
@pytest.mark.slow
def test_parkour_full_size():
    """Fig. 4.5 at full size (24 cells, inscribed 12-gon torque polygons, flight clearance,
    SCIP; ~3-10 min on a loaded 2-core machine): two jumps reach the goal using the slope
    as the stepping stone, one jump is infeasible.  The slope is the optimum's only route:
    a hop on the ground whose leap clears the slope's pillar cannot end at the goal's
    centre (objective 0.051 m, 0 via the slope), so any optimal plan lands on the slope;
    without the flight clearance the ground hop flew through the pillar
    (benchmarks/README.md, ``micp``)."""
    t = micp_terrain("parkour")
    cfg = R1PlanConfig(n_jumps=2, formulation="hull", objective="goal_l1", torque_polygon=12)
    plan, res = plan_r1(t, cfg, solver="scip", time_limit=900, speed_replan=False)
    assert plan is not None and res.mip.objective < 1e-6
    _check_plan(plan, t, cfg)
    v = plan.info["verification"]
    assert v["foothold_segments"] == ["ground", "slope", "platform"]
    assert v["flight_com_clearance_min"] >= cfg.hip_clearance - 1e-6
    assert v["flight_foot_clearance_min"] >= -1e-6
    # The other route, the ground hop: its best plan misses the goal's centre.
    rp = build_program(t, cfg)
    ground = [s.name for s in t.segments].index("ground")
    rp.prog.AddLinearEqualityConstraint(rp.b_fp[0][ground] == 1)
    hop = solvers.solve_mip(rp.prog, "scip", 900)
    assert hop.status == "optimal" and hop.best_bound > 0.04
    plan1, res1 = plan_r1(t, cfg.replace(n_jumps=1), solver="scip", time_limit=900)
    assert plan1 is None and res1.status == "infeasible"


@pytest.mark.long_solve
@pytest.mark.slow
def test_parkour_without_slope_hops_on_the_ground():
    """Fig. 4.5 at full size without the sloped obstacle (~5 min): two jumps still reach the
    goal's centre, by a countermovement hop on the ground and one long leap; it is the
    slope's pillar in the way of that leap that makes the slope the route on the shipped
    terrain (test_parkour_full_size)."""
    t = micp_terrain("parkour")
    no_slope = dataclasses.replace(t, segments=[s for s in t.segments if s.name != "slope"])
    cfg = R1PlanConfig(n_jumps=2, formulation="hull", objective="goal_l1", torque_polygon=12)
    plan, res = plan_r1(no_slope.validate(), cfg, solver="scip", time_limit=1800,
                        speed_replan=False)
    assert plan is not None and res.mip.objective < 1e-6
    _check_plan(plan, no_slope, cfg)
    assert plan.info["verification"]["foothold_segments"] == ["ground", "ground", "platform"]


def test_parkour_one_jump_is_infeasible():
    """Fig. 4.5 at test size: one jump cannot reach the goal (a certificate, no plan)."""
    t = micp_terrain("parkour")
    plan1, res1 = plan_r1(t, _cfg(formulation="hull", torque_polygon=12), solver="scip",
                          time_limit=60)
    assert plan1 is None and res1.status == "infeasible"
    assert res1.mip.certificate["solver"] == "scip"


@pytest.mark.slow
def test_parkour_small_two_jumps_too_conservative():
    """Fig. 4.5 at test size (6 cells, ~20 s): the coarse relaxation (4.16) keeps too little
    of the torque capability for the parkour; the 24-cell program finds the plan
    (test_parkour_full_size), the point of refining N_d (Section 4.3.2)."""
    t = micp_terrain("parkour")
    cfg = _cfg(n_jumps=2, formulation="hull", torque_polygon=12)
    plan, res = plan_r1(t, cfg, solver="scip", time_limit=300)
    assert plan is None and res.status == "infeasible"


def test_speed_polygons_bound_each_joint_along_its_row():
    """``cell_speed_polygons``: at the polygon's corners (the fastest stance velocities it
    allows) no joint passes the limit anywhere in the cell (2000 fresh samples, not the
    200 it was built from); along the leg the bound is the knee's, as the ball's in the
    outer cells (knee-limited near extension), across the leg it allows over twice the
    ball's speed there (the hip is slow at that radius)."""
    from scipy.optimize import linprog

    from panther_drake.planning.micp.cspace import jacobian
    from panther_drake.planning.micp.ellipsoids import cell_ellipsoids
    from panther_drake.planning.micp.r1 import cell_speed_polygons, cell_speed_radii

    ell = cell_ellipsoids(CSpaceConfig())
    w = 0.9 * HopperR1Params().speed_limit  # Table 2.1, max. HIP/KNEE speed; the margin
    C, ball = cell_speed_polygons(ell, w), cell_speed_radii(ell, w)
    rng = np.random.default_rng(7)
    outer = [k for k, c in enumerate(ell.cells) if np.linalg.norm(c.vertices, axis=1).max()
             > 0.25]
    assert len(outer) == 12
    for k, cell in enumerate(ell.cells):
        Jinv = np.linalg.inv(jacobian(cell.sample(2000, rng), ell.config.params))
        worst = 0.0
        for ang in np.linspace(0.0, 2 * np.pi, 48, endpoint=False):
            d = np.array([np.cos(ang), np.sin(ang)])
            r = linprog(-d, A_ub=C[k], b_ub=np.full(len(C[k]), w), bounds=[(None, None)] * 2)
            worst = max(worst, float(np.abs(Jinv @ r.x).max()))
        assert worst <= 1.01 * w  # the samples between the 200 are within 1 %
        if k in outer:
            q = cell.vertices.mean(axis=0)
            along = q / np.linalg.norm(q)
            across = np.array([-along[1], along[0]])
            assert w / np.max(C[k] @ along) == pytest.approx(ball[k], rel=0.05)
            assert w / np.max(C[k] @ across) > 2.4 * ball[k]
