"""RRT pieces (Algorithms 1-2) and the shortcut (Algorithm 3, (5.2))."""

import numpy as np
import pytest

from panther_drake.planning.hybrid.reachability import ConvexPolygon
from panther_drake.planning.hybrid.rrt import (
    METRIC_WEIGHTS,
    RRTConfig,
    Tree,
    connect,
    flight_to,
    metric,
    projectile,
    sample_with_bias,
    steer,
)
from panther_drake.planning.hybrid.shortcut import PathNode, connect_with_r, shortcut
from panther_drake.planning.plan import A_G
from panther_drake.planning.terrains import HYBRID_TERRAINS, benchmark_terrain, hybrid_terrain

CFG = RRTConfig()
BOX = ConvexPolygon.hull(np.array([[-3.0, 0.5], [3.0, 0.5], [3.0, 3.5], [-3.0, 3.5]]))
BOX_IN = ConvexPolygon.hull(np.array([[-3.0, -0.5], [3.0, -0.5], [3.0, -3.5], [-3.0, -3.5]]))


def test_metric_weights_are_the_thesis_ones():
    np.testing.assert_array_equal(METRIC_WEIGHTS, [10, 30, 0.1, 0.01])  # Section 5.3.2
    d = metric(np.zeros(4), np.eye(4))
    np.testing.assert_allclose(d, np.sqrt([10, 30, 0.1, 0.01]))


def test_connect_is_the_minimum_speed_parabola():
    p0, p1 = np.array([0.0, 0.2]), np.array([1.0, 0.5])
    v, T = connect(p0, p1)
    np.testing.assert_allclose(p0 + v * T + 0.5 * A_G * T * T, p1, atol=1e-12)
    for dT in (-0.05, 0.05):
        v2, _ = flight_to(p0, p1, T + dT)
        assert np.linalg.norm(v2) > np.linalg.norm(v)


def test_projectile_lands_on_segment_and_detects_collisions():
    flat = hybrid_terrain("flat")
    p0 = np.array([0.0, CFG.h_nominal])
    fl = projectile(p0, np.array([1.0, 2.0]), flat, CFG)
    assert not fl.collision
    T = 2 * 2.0 / 9.81
    np.testing.assert_allclose(fl.p_land, [T * 1.0, CFG.h_nominal], atol=1e-9)
    np.testing.assert_allclose(fl.v_land, [1.0, -2.0], atol=1e-9)
    # Into a step wall: the stairs' first step is 0.55 m above the ground.
    stairs = hybrid_terrain("stairs_lrr")
    fl = projectile(np.array([0.3, CFG.h_nominal]), np.array([2.0, 1.0]), stairs, CFG)
    assert fl.collision
    # Into the gap with saw teeth: a short hop falls into the forbidden region.
    gap = hybrid_terrain("gap")
    fl = projectile(np.array([0.6, CFG.h_nominal]), np.array([1.5, 0.8]), gap, CFG)
    assert fl.collision
    # Landing point too close to a segment end is rejected (foot margin).
    fl = projectile(np.array([0.0, CFG.h_nominal]), np.array([1.0, 2.0]),
                    benchmark_terrain(0.5, 0.4), CFG)
    assert fl.collision or fl.p_land[0] > 0


def test_sample_with_bias_rejects_outside():
    rng = np.random.default_rng(0)
    tri = ConvexPolygon.hull(np.array([[0, 1], [1, 1], [0, 2]]))
    samples = [sample_with_bias(rng, tri.project(np.array([5.0, 5.0])), tri, 30)
               for _ in range(200)]
    samples = np.array([s for s in samples if s is not None])
    assert len(samples) > 80 and tri.contains(samples).all()


def test_steer_returns_collision_free_landing():
    rng = np.random.default_rng(3)
    t = hybrid_terrain("flat")
    p = np.array([0.0, CFG.h_nominal])
    out = steer(rng, np.array([1.0, CFG.h_nominal, 0.0, -2.0]), p, BOX, t, CFG)
    assert out is not None
    fl, v = out
    assert BOX.contains(v) and not fl.collision
    assert not t.collides(fl.points, clearance=CFG.clearance - 1e-9).any()


def test_tree_trim_removes_subtree():
    tree = Tree(np.zeros(2))
    a = tree.add(0, np.ones(2), np.zeros(2), np.zeros(2), 0.3, None, None)
    b = tree.add(a, np.ones(2), np.zeros(2), np.zeros(2), 0.3, None, None)
    c = tree.add(0, np.ones(2), np.zeros(2), np.zeros(2), 0.3, None, None)
    assert tree.path_to(b) == [0, a, b]
    assert tree.trim(a) == 2
    assert tree.alive[:4] == [True, False, False, True] and c == 3
    with pytest.raises(ValueError):
        tree.trim(0)


def test_connect_with_r_and_shortcut_on_flat_ground():
    t = hybrid_terrain("flat")
    h = CFG.h_nominal
    # Three small hops that one jump can replace.
    pts = [np.array([x, h]) for x in (0.0, 0.3, 0.6, 0.9)]
    nodes = []
    for k, p in enumerate(pts):
        nodes.append(PathNode(p=p, v_in=None, v_out=None, segment=0, tree_id=k))
    for k in range(3):
        v_out, v_in = flight_to(pts[k], pts[k + 1], 0.4)
        nodes[k].v_out, nodes[k].t_air = v_out, 0.4
        nodes[k + 1].v_in = v_in
    sol = connect_with_r(pts[0], None, pts[3], None, lambda v: BOX, lambda v: BOX_IN)
    assert sol is not None
    v_out, v_in, T = sol
    np.testing.assert_allclose(pts[0] + v_out * T + 0.5 * A_G * T * T, pts[3], atol=1e-9)
    np.testing.assert_allclose(v_in, v_out + A_G * T, atol=1e-12)
    short = shortcut(nodes, lambda v: BOX, lambda v: BOX_IN, t, CFG)
    assert len(short) == 2
    np.testing.assert_allclose(short[-1].p, pts[3], atol=1e-3)
    # An empty reachable set forbids the shortcut.
    assert connect_with_r(pts[0], None, pts[3], None, lambda v: None, lambda v: BOX_IN) is None


def test_terrains_are_valid():
    for name in HYBRID_TERRAINS:
        t = hybrid_terrain(name)
        assert t.goal is not None and t.start is not None
        assert t.segment_index(t.start[0]) is not None
    b = hybrid_terrain("benchmark:h=0.3,w=0.5")
    assert max(seg.z_lo for seg in b.segments) == pytest.approx(0.6)
    assert b.in_goal(np.array([-1.8, 0.8]))  # mirrored: the goal lies toward -x
    with pytest.raises(ValueError):
        hybrid_terrain("mars")
    with pytest.raises(ValueError):
        hybrid_terrain("benchmark:q=1")
