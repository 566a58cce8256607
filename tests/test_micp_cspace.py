"""C-space (4.4), triangulation (4.9)-(4.10) and the ellipsoid SDP (4.16) with its check."""

import numpy as np
import pytest

from panther_drake.planning.micp.cspace import CSpaceConfig, in_cspace, jacobian, triangulate
from panther_drake.planning.micp.ellipsoids import (
    bounding_ellipsoid,
    cell_ellipsoids,
    check_conservativeness,
)
from panther_drake.planning.terrains import MICP_TERRAINS, micp_terrain


def test_triangulation_is_inside_cspace():
    cfg = CSpaceConfig()
    cells = triangulate(cfg)
    assert len(cells) == cfg.n_cells == 24  # Fig. 4.2(b)
    rng = np.random.default_rng(3)
    for c in cells:
        pts = c.sample(200, rng)
        assert np.all(in_cspace(pts, cfg, tol=1e-9))
        assert np.all(c.contains(c.vertices, tol=1e-9))
        assert not c.contains(c.vertices.mean(axis=0) + np.array([1.0, 1.0]))[0]
    # (4.4d): a hip far behind the foot puts the backward knee under the ground.
    assert not in_cspace(np.array([[-0.2, 0.08]]), cfg)[0]


def test_ellipsoid_sdp_bounds_vertices_and_is_conservative():
    ell = cell_ellipsoids(CSpaceConfig(), inflate=False)
    for cell, X in zip(ell.cells, ell.X, strict=True):
        J = jacobian(cell.vertices)
        for Ji in J:
            assert np.linalg.eigvalsh(X - Ji @ Ji.T).min() > -1e-6  # (4.15)
    # Minimum trace: X equals the single matrix when only one is given.
    J = jacobian(np.array([[0.0, 0.2]]))[0]
    np.testing.assert_allclose(bounding_ellipsoid((J @ J.T)[None]), J @ J.T, atol=1e-6)
    report = check_conservativeness(ell, n_samples=200)
    # The SDP over the vertices already bounds every interior sample (Fig. 4.4).
    assert report["max_ratio"] <= 1.0 + 1e-5
    assert 0.5 < report["mean_retained_capacity"] < 1.0
    inflated = check_conservativeness(cell_ellipsoids(CSpaceConfig()), n_samples=200)
    assert inflated["max_ratio"] <= 1.0
    assert inflated["violating_fraction"] == 0.0


def test_bad_configs_and_terrains():
    with pytest.raises(ValueError):
        CSpaceConfig(r_lb=0.3, r_ub=0.2)
    with pytest.raises(ValueError):
        CSpaceConfig(n_angle=0)
    with pytest.raises(ValueError):
        micp_terrain("nowhere")
    for name in MICP_TERRAINS:
        t = micp_terrain(name)
        assert t.goal is not None and t.start is not None
    slope = micp_terrain("parkour").segments[1]
    assert slope.mu < abs(slope.slope)  # cannot stand statically (Section 4.3.4)
    assert micp_terrain("parkour").segments[2].z_lo == pytest.approx(0.66)


def test_ellipsoids_are_solved_per_call_and_match_their_program():
    """No ellipsoids are kept between calls: two solves are equal, not the same object; a
    program built with the ellipsoids of another C-space is refused."""
    from panther_drake.planning.micp.r1 import R1PlanConfig, build_program

    small = CSpaceConfig(n_angle=3, n_radius=1)
    a, b = cell_ellipsoids(small), cell_ellipsoids(small)
    assert a is not b
    np.testing.assert_array_equal(a.X, b.X)
    terrain = micp_terrain("step_up")
    assert build_program(terrain, R1PlanConfig(n_jumps=1, cspace=small), ellipsoids=a) \
        .ellipsoids is a
    with pytest.raises(ValueError, match="another C-space"):
        build_program(terrain, R1PlanConfig(n_jumps=1), ellipsoids=a)
