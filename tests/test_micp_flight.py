"""The MIQCP's flight clearance: the swing foot's path, the free space above a terrain, and
plans that stay out of the terrain in flight (which the thesis' (4.19) does not ensure)."""

import numpy as np
import pytest
from pydrake.symbolic import Variable

from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.flight import (
    SWING_RETRACTION,
    clearance,
    free_columns,
    min_jerk,
    swing_offset,
)
from panther_drake.planning.micp.r1 import (
    R1PlanConfig,
    build_program,
    flight_clearances,
    plan_r1,
)
from panther_drake.planning.terrain import Region, Terrain, TerrainSegment
from panther_drake.planning.terrains import micp_terrain

SMALL = dict(n_jumps=1, n_nodes=4, bezier_order=3, t_air_step=0.1, objective="goal_l1",
             formulation="hull", torque_polygon=12, cspace=CSpaceConfig(n_angle=3, n_radius=1))


def test_swing_offset_blends_liftoff_to_touchdown_with_retraction():
    p_lo, p_td, r = np.array([-0.10, -0.22]), np.array([0.06, -0.25]), 0.05
    np.testing.assert_allclose(swing_offset(p_lo, p_td, 0.0, r)[0], p_lo, atol=1e-15)
    np.testing.assert_allclose(swing_offset(p_lo, p_td, 1.0, r)[0], p_td, atol=1e-15)
    np.testing.assert_allclose(swing_offset(p_lo, p_td, 0.5, r)[0],
                               (p_lo + p_td) / 2 + [0.0, r], atol=1e-15)
    # Zero blend velocity at the ends (minimum jerk), the retraction's pi r there.
    np.testing.assert_allclose(swing_offset(p_lo, p_td, 0.0, r)[1], [0.0, np.pi * r])
    np.testing.assert_allclose(swing_offset(p_lo, p_td, 1.0, r)[1], [0.0, -np.pi * r],
                               atol=1e-15)
    for s in (0.1, 0.37, 0.8):  # derivative against central differences
        h = 1e-6
        fd = (swing_offset(p_lo, p_td, s + h, r)[0] - swing_offset(p_lo, p_td, s - h, r)[0])
        np.testing.assert_allclose(swing_offset(p_lo, p_td, s, r)[1], fd / (2 * h), rtol=1e-7)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)
    assert SWING_RETRACTION > 0


def test_swing_offset_on_symbolic_offsets_is_the_float_one():
    """The planner evaluates the same function on its decision variables."""
    a, b = [Variable("a0"), Variable("a1")], [Variable("b0"), Variable("b1")]
    p_lo, p_td = np.array([-0.12, -0.2]), np.array([0.03, -0.24])
    env = dict(zip(a + b, [*p_lo, *p_td], strict=True))
    for s in (0.2, 0.5, 0.9):
        sym = swing_offset(np.array(a, dtype=object), np.array(b, dtype=object), s)[0]
        np.testing.assert_allclose([e.Evaluate(env) for e in sym], swing_offset(p_lo, p_td, s)[0],
                                   atol=1e-15)


def test_free_columns_against_terrain_height():
    """Without widening, a point's clearance over a segment is its height above
    Terrain.height, independently computed; over the pit there is no floor."""
    t = micp_terrain("parkour")
    cols = free_columns(t, 0.0)
    assert [len(c.lines) for c in cols] == [1, 0, 1, 0, 1]  # ground, gap, slope, pit, platform
    rng = np.random.default_rng(0)
    P = np.column_stack([rng.uniform(*t.x_range, 400), rng.uniform(-0.5, 1.5, 400)])
    h = t.height(P[:, 0])
    c = clearance(P, cols)
    over = ~np.isnan(h)
    np.testing.assert_allclose(c[over], P[over, 1] - h[over], atol=1e-12)
    assert np.all(np.isinf(c[~over]) & (c[~over] > 0))
    # Widened pillars: just left of the slope's near wall is now inside it.
    inside = np.array([[0.34, 0.40]])
    assert clearance(inside, cols)[0] == np.inf
    assert clearance(inside, free_columns(t, 0.02))[0] < 0


def _wall_terrain(height: float) -> Terrain:
    """Ground, a wall too narrow to stand on (0.04 m < twice the foothold margin), ground
    with the goal behind it."""
    return Terrain(name="wall", segments=[
        TerrainSegment(-0.30, 0.20, 0.0, 0.0, "near"),
        TerrainSegment(0.32, 0.36, height, height, "wall"),
        TerrainSegment(0.45, 1.15, 0.0, 0.0, "far")],
        goal=Region.box(0.60, 0.90, 0.10, 0.28, "goal"), start=[0.0, 0.18]).validate()


def test_thesis_program_flies_through_a_wall_the_clearance_forbids():
    """An 0.8 m wall no jump of R1 clears: (4.19) without flight clearance plans straight
    through it; with the clearance the program is infeasible (SCIP's certificate)."""
    t = _wall_terrain(0.8)
    plan, res = plan_r1(t, R1PlanConfig(**SMALL, flight_samples=0), solver="scip",
                        time_limit=120, speed_replan=False)  # (4.19) as written
    assert plan is not None and res.mip.status == "optimal"
    com_clear, _ = flight_clearances(plan, t)
    assert com_clear < -0.1  # the CoM itself inside the wall
    plan_c, res_c = plan_r1(t, R1PlanConfig(**SMALL), solver="scip", time_limit=120,
                            speed_replan=False)
    assert plan_c is None and res_c.status == "infeasible"
    assert res_c.mip.certificate["solver"] == "scip"


def test_clearance_takes_the_flight_over_a_low_wall():
    """A 0.25 m wall: the plan jumps over it; the CoM and the swing foot clear the terrain
    along the whole flight (200 samples), not only at the program's 9 samples."""
    t = _wall_terrain(0.25)
    cfg = R1PlanConfig(**SMALL)
    plan, res = plan_r1(t, cfg, solver="scip", time_limit=120, speed_replan=False)
    assert plan is not None and res.mip.status == "optimal"
    com_clear, foot_clear = flight_clearances(plan, t)
    assert com_clear >= cfg.hip_clearance - 1e-6
    assert foot_clear >= -1e-6
    v = plan.info["verification"]
    assert v["flight_com_clearance_min"] == com_clear and v["final_in_goal"]
    # One binary per column for the CoM and the foot at the 9 samples and both ends.
    base = build_program(t, cfg.replace(flight_samples=0)).stats()["binaries"]
    n_col = len(free_columns(t, cfg.flight_widen))
    assert res.program_stats["binaries"] == base + (cfg.flight_samples + 2) * 2 * n_col


def test_bad_flight_config():
    with pytest.raises(ValueError):
        R1PlanConfig(flight_samples=-1)
    with pytest.raises(ValueError):
        R1PlanConfig(foot_clearance=-0.01)
    with pytest.raises(ValueError):
        free_columns(micp_terrain("gap"), -0.1)
