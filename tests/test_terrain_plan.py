"""Terrain (4.7), the named terrains of both planners and the JumpPlan type they share."""

import numpy as np
import pytest

from panther_drake.planning.plan import A_G, JumpPlan, StancePhase
from panther_drake.planning.terrain import (
    Region,
    Terrain,
    TerrainError,
    TerrainSegment,
    load_terrain,
)
from panther_drake.planning.terrains import (
    HYBRID_TERRAINS,
    MICP_TERRAINS,
    hybrid_terrain,
    micp_terrain,
)


def make_terrain():
    return Terrain(name="t", segments=[
        TerrainSegment(0.3, 0.6, 0.1, 0.4, "slope"),  # given out of order on purpose
        TerrainSegment(-0.5, 0.3, 0.0, 0.0, "floor"),
        TerrainSegment(0.9, 1.5, 0.66, 0.66, "top"),
    ], goal=Region.box(1.0, 1.4, 0.8, 1.2, "goal"),
        forbidden=[Region([[0.7, 0.0], [0.8, 0.5], [0.75, 0.0]], "tooth")]).validate()


def test_segments_heights_normals_halfspaces():
    t = make_terrain()
    assert [s.name for s in t.segments] == ["floor", "slope", "top"]
    np.testing.assert_allclose(t.height([0.0, 0.45, 1.2]), [0.0, 0.25, 0.66])
    assert np.isnan(t.height([0.75])[0])  # the gap
    slope = t.segments[1]
    assert slope.angle == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(slope.normal, [-np.sqrt(0.5), np.sqrt(0.5)])
    A, b = slope.halfspaces()
    assert np.all(A @ [0.45, 0.25] <= b + 1e-12)
    assert np.any(A @ [0.45, 0.30] > b)  # off the line
    assert np.any(A @ [0.65, 0.45] > b)  # on the line, outside the x-domain


def test_collision_goal_forbidden():
    t = make_terrain()
    hits = t.collides(np.array([[0.45, 0.2], [0.45, 0.3], [0.75, -5.0], [0.76, 0.1]]))
    np.testing.assert_array_equal(hits, [True, False, False, True])
    assert t.in_goal([1.2, 0.9]) and not t.in_goal([1.2, 0.5])


def test_boxes_put_surfaces_on_segments():
    t = make_terrain()
    surfaces = [b for b in t.to_boxes() if b.name.endswith("_surface")]
    for box, seg in zip(surfaces, t.segments, strict=True):
        # The top face's centre lies on the segment's midpoint.
        pitch = box.rpy[1]
        up = np.array([np.sin(pitch), np.cos(pitch)])  # R_y(pitch) applied to the box z axis
        top = np.array([box.position[0], box.position[2]]) + up * box.size[2] / 2
        np.testing.assert_allclose(top, [(seg.x_lo + seg.x_hi) / 2, (seg.z_lo + seg.z_hi) / 2],
                                   atol=1e-12)


@pytest.mark.parametrize("segments, message", [
    ([], "no segments"),
    ([TerrainSegment(0.0, -1.0)], "x_hi > x_lo"),
    ([TerrainSegment(0.0, 1.0), TerrainSegment(0.5, 2.0)], "overlap"),
    ([TerrainSegment(0.0, float("nan"))], "NaN"),
])
def test_bad_terrain(segments, message):
    with pytest.raises(TerrainError, match=message):
        Terrain(segments=segments).validate()


def test_yaml_round_trip(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("name: step\nsegments:\n  - {x_lo: 0, x_hi: 1, z_lo: 0, z_hi: 0}\n"
                    "  - {x_lo: 1, x_hi: 2, z_lo: 0.3, z_hi: 0.3, name: top}\n"
                    "goal: {vertices: [[1.5, 0.3], [2, 0.3], [2, 1], [1.5, 1]]}\n")
    t = load_terrain(path)
    assert t.height([1.5])[0] == pytest.approx(0.3) and t.in_goal([1.8, 0.5])
    path.write_text("segmentz: []\n")
    with pytest.raises(TerrainError, match="segmentz"):
        load_terrain(path)


def test_named_terrains_and_yaml_files(tmp_path):
    """Each planner's lookup knows its own names (the two "gap" terrains are different
    scenes), takes a YAML file, and rejects an unknown name by listing its own."""
    for registry, lookup in ((MICP_TERRAINS, micp_terrain), (HYBRID_TERRAINS, hybrid_terrain)):
        for name in registry:
            assert lookup(name).name == name
        with pytest.raises(ValueError, match=", ".join(registry)):
            lookup("moon")
    assert micp_terrain("gap").segments[1].x_lo == pytest.approx(0.50)  # a 0.30 m gap
    assert hybrid_terrain("gap").forbidden  # Fig. 5.4(c)'s saw-tooth
    path = tmp_path / "t.yaml"
    path.write_text("name: mine\nsegments:\n  - {x_lo: 0, x_hi: 1, z_lo: 0, z_hi: 0}\n")
    assert micp_terrain(str(path)).name == hybrid_terrain(str(path)).name == "mine"


def _two_jump_plan(mass=1.1):
    grf = np.array([[0.0, mass * 9.81], [4.0, 40.0], [4.0, 40.0], [0.0, mass * 9.81]])
    s1 = StancePhase(0.0, 0.2, [0.0, 0.0], grf, [0.0, 0.2], [0.0, 0.0])
    p, v = s1.liftoff_state(mass)
    T = 2 * v[1] / 9.81
    s2 = StancePhase(0.2 + T, 0.2, [p[0] + v[0] * T, 0.0], np.tile([0.0, mass * 9.81], (2, 1)),
                     p + v * T + 0.5 * A_G * T * T, v + A_G * T)
    return JumpPlan(mass, [s1, s2], final_flight=0.1)


def test_plan_dynamics_match_numerical_integration():
    plan = _two_jump_plan()
    s = plan.stances[0]
    # Integrate m a = F + m g numerically over the first stance.
    t = np.linspace(0.0, s.duration, 4001)
    acc = s.grf(t) / plan.mass + A_G
    vel = s.vel_touchdown + np.concatenate([[[0, 0]], np.cumsum(
        0.5 * (acc[1:] + acc[:-1]) * np.diff(t)[:, None], axis=0)])
    pos = s.com_touchdown + np.concatenate([[[0, 0]], np.cumsum(
        0.5 * (vel[1:] + vel[:-1]) * np.diff(t)[:, None], axis=0)])
    p, v = s.liftoff_state(plan.mass)
    np.testing.assert_allclose(v, vel[-1], atol=1e-7)
    np.testing.assert_allclose(p, pos[-1], atol=1e-7)


def test_plan_continuity_and_phases():
    plan = _two_jump_plan()
    assert plan.continuity_error() < 1e-12
    assert plan.phase(0.1) == ("stance", 0)
    assert plan.phase(0.3)[0] == "flight"
    assert plan.phase(plan.stances[1].t_touchdown + 0.01) == ("stance", 1)
    samples = plan.sample(1e-3)
    assert samples["stance"].any() and not samples["stance"].all()
    # Continuous CoM across the touchdown of the second stance.
    t_td = plan.stances[1].t_touchdown
    before, _ = plan.com_state(t_td - 1e-6)
    after, _ = plan.com_state(t_td + 1e-6)
    assert np.linalg.norm(after - before) < 1e-5
    # A broken plan reports its discontinuity.
    plan.stances[1].com_touchdown = plan.stances[1].com_touchdown + np.array([0.05, 0.0])
    assert plan.continuity_error() == pytest.approx(0.05)
    with pytest.raises(ValueError):
        StancePhase(0.0, -0.1, [0, 0], np.zeros((3, 2)), [0, 0], [0, 0])


def test_the_readme_terrain_example_loads_and_is_planned(tmp_path):
    """The terrain YAML the README documents is a valid terrain that the hybrid planner
    solves (its plan verified against the robot's limits and ending in the goal)."""
    from pathlib import Path

    from panther_drake.planning.hybrid.planner import plan_hybrid, verify_plan
    from panther_drake.robots.hopper_r1 import HopperR1Params

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("<!-- terrain-example -->", 1)[1]
    text = block.split("```yaml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "terrain.yaml"
    path.write_text(text)
    terrain = load_terrain(path)
    assert terrain.name == "gap_then_step" and terrain.segment_index(0.9) is None  # the gap
    result = plan_hybrid(terrain, seed=1)
    assert result.success, result.message
    verified = verify_plan(result.plan, terrain, HopperR1Params())
    assert verified["ok"] and verified["ends_in_goal"]
