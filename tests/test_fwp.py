"""R2's feasible wrench polytopes (Section 4.4.2, (4.23)-(4.27)), checked against pydrake's
polytopes (``HPolyhedron``, ``VPolytope``) and against the forces that produce a wrench,
solved for directly."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry.optimization import HPolyhedron, VPolytope
from scipy.optimize import linprog

from panther_drake.planning.micp import fwp
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.robots import biped_r2

MU = 0.8
CONFIG = cs.R2CSpaceConfig()
#: A double-stance configuration (m, m, rad): CoM 0.17 m high, 2 cm ahead, pitched.
Q_DS = np.array([0.02, 0.17, 0.05])


def _true_jacobians(q_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World foot Jacobians of both legs from the robot model (biped_r2's IK and
    Jacobian, not the C-space module) and the feet's moment arms."""
    p = CONFIG.params
    half = p.body_length / 2
    feet = np.array([[half, 0.0], [-half, 0.0]])
    qj = biped_r2.joint_angles_for_feet(q_local, feet, p)
    q_full = np.concatenate([q_local, qj])
    J = np.stack([biped_r2.foot_jacobian(q_full, p, i)[:, 3 + 2 * i:5 + 2 * i]
                  for i in range(2)])
    return J, feet - q_local[:2]


def _producing_forces(q_local: np.ndarray, u: np.ndarray) -> np.ndarray | None:
    """Forces ``f_0, f_1`` with ``|J_i^T f_i|_inf <= tau_max``, ``|f_x| <= mu f_z`` and
    ``sum [f_i; r_i ^ f_i] = u`` (a feasibility LP), or None if there are none."""
    J, r = _true_jacobians(q_local)
    tau = CONFIG.params.torque_limit
    A_eq = np.zeros((3, 4))
    A_ub, b_ub = [], []
    for i in range(2):
        A_eq[:2, 2 * i:2 * i + 2] = np.eye(2)
        A_eq[2, 2 * i:2 * i + 2] = [r[i, 1], -r[i, 0]]  # tau_y = r_z f_x - r_x f_z
        for row in np.vstack([J[i].T, -J[i].T, [[1.0, -MU], [-1.0, -MU]]]):
            full = np.zeros(4)
            full[2 * i:2 * i + 2] = row
            A_ub.append(full)
        b_ub += [tau] * 4 + [0.0, 0.0]
    res = linprog(np.zeros(4), A_ub=np.array(A_ub), b_ub=np.array(b_ub), A_eq=A_eq, b_eq=u,
                  bounds=[(None, None)] * 4, method="highs")
    return res.x.reshape(2, 2) if res.status == 0 else None


def test_minkowski_sum_of_two_boxes_is_the_box_of_the_sums():
    lo1, hi1 = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 3.0, 2.5])
    lo2, hi2 = np.array([0.5, -2.0, -1.0]), np.array([0.7, 1.0, 4.0])

    def corners(lo, hi):
        return np.array(np.meshgrid(*zip(lo, hi, strict=True))).reshape(3, -1).T

    V = fwp.minkowski_sum(corners(lo1, hi1), corners(lo2, hi2))
    assert len(V) == 8
    expected = corners(lo1 + lo2, hi1 + hi2)
    assert sorted(map(tuple, np.round(V, 12))) == sorted(map(tuple, np.round(expected, 12)))
    # and in H-representation: the box's six faces
    A, b = fwp.hull_hrep(V)
    box = HPolyhedron.MakeBox(lo1 + lo2, hi1 + hi2)
    assert len(b) == 6
    for v in VPolytope(box).vertices().T:
        assert np.all(A @ v <= b + 1e-9)


def test_ffp_vertices_match_drake():
    J, _ = _true_jacobians(Q_DS)
    for i in range(2):
        A, b = fwp.ffp(J[i], CONFIG.params.torque_limit, MU)
        ours = fwp.ffp_vertices(J[i], CONFIG.params.torque_limit, MU)
        drake = VPolytope(HPolyhedron(A, b)).GetMinimalRepresentation().vertices().T
        assert len(ours) == len(drake)
        for v in drake:
            assert np.min(np.linalg.norm(ours - v, axis=1)) < 1e-9


def test_double_stance_fwp_matches_drakes_hull():
    V = fwp.fwp_ds_vertices(Q_DS, CONFIG, MU)
    A, b = fwp.fwp_ds(Q_DS, CONFIG, MU)
    drake = HPolyhedron(VPolytope(V.T))
    # Each polytope's vertices lie in the other.
    assert np.all(drake.A() @ V.T <= drake.b()[:, None] + 1e-9)
    Vd = VPolytope(drake).vertices().T
    assert np.all(Vd @ A.T <= b + 1e-9)


def test_a_wrench_inside_the_fwp_is_produced_by_forces_inside_each_ffp():
    rng = np.random.default_rng(0)
    V = fwp.fwp_ds_vertices(Q_DS, CONFIG, MU)
    J, r = _true_jacobians(Q_DS)
    tau = CONFIG.params.torque_limit
    for _ in range(20):
        u = rng.dirichlet(np.ones(len(V))) @ V  # a point of the polytope
        f = _producing_forces(Q_DS, u)
        assert f is not None
        for i in range(2):
            assert np.max(np.abs(J[i].T @ f[i])) <= tau + 1e-7
            assert abs(f[i, 0]) <= MU * f[i, 1] + 1e-7
        w = f.sum(axis=0)
        assert np.allclose([w[0], w[1], sum(fwp.wedge(r[i], f[i]) for i in range(2))], u,
                           atol=1e-7)


def test_a_wrench_outside_the_fwp_is_not_produced():
    A, b = fwp.fwp_ds(Q_DS, CONFIG, MU)
    V = fwp.fwp_ds_vertices(Q_DS, CONFIG, MU)
    center = V.mean(axis=0)
    for k in range(len(b)):
        if b[k] <= 1e-6:
            continue
        # Beyond facet k by 1 % of its offset along its normal.
        u = center + (b[k] - A[k] @ center + 0.01 * b[k]) * A[k]
        assert A[k] @ u > b[k]
        assert _producing_forces(Q_DS, u) is None


def test_single_stance_fwp_holds_the_moment_equality():
    q = np.array([0.0, 0.18, 0.4])  # pitched nose down: the back hip up
    A, b = fwp.fwp_ss(q, 0, CONFIG, MU)
    r = cs.moment_arms(q, CONFIG)[0]
    V = fwp.polytope_vertices3(A, b, cs.FS)
    assert np.allclose(V[:, 2], fwp.wedge(r[None, :], V[:, :2]), atol=1e-9)
    off = V.mean(axis=0) + np.array([0.0, 0.0, 0.5])  # the moment off by 0.5 N m
    assert np.any(A @ off > b + 1e-9)


def _assert_inside_the_true_fwp(polys):
    # Fresh samples (another seed than the shrink's).
    report = fwp.check_cells(polys, n_samples=25, seed=11)
    assert report["max_violation_ds"] <= 1e-9
    assert report["max_torque_excess_ss"] <= 1e-9
    assert report["violating_fraction"] == 0.0
    assert np.all((polys.shrink_factors > 0.8) & (polys.shrink_factors <= 1.0))


def test_cell_polytopes_lie_in_the_true_fwp_inside_their_cells(tmp_path):
    """A coarse discretization (fast); the planner's default one in the slow test below."""
    _assert_inside_the_true_fwp(
        fwp.cell_polytopes(CONFIG.replace(n_cells=(13, 9, 9)), MU, shrink=30, cache=tmp_path))


@pytest.mark.slow
def test_default_cell_polytopes_lie_in_the_true_fwp_inside_their_cells():
    _assert_inside_the_true_fwp(fwp.cell_polytopes(CONFIG, MU))


def test_the_thesis_vertex_intersection_is_not_inside_the_true_fwp():
    """(4.26) intersects the FWPs at a cell's 4 vertices; inside the cell the true FWP is
    smaller somewhere (the reason for the dense sampling and the shrink)."""
    rng = np.random.default_rng(3)
    cells = cs.cells_of_region(CONFIG, cs.DS)
    worst = 0.0
    for cell in cells[:6]:
        A, b = fwp.cell_polytope(cell, CONFIG, MU, "vertices")
        V = fwp.hrep_vertices(A, b)
        for q in cell.sample(20, rng)[4:]:
            At, bt = fwp.fwp_ds(q, CONFIG, MU)
            worst = max(worst, float(np.max(V @ At.T - bt)))
    assert worst > 0.1  # N


def test_cell_polytopes_come_back_from_the_cache(tmp_path):
    small = CONFIG.replace(n_cells=(13, 0, 0))
    a = fwp.cell_polytopes(small, MU, shrink=5, cache=tmp_path)
    b = fwp.cell_polytopes(small, MU, shrink=5, cache=tmp_path)
    assert not a.from_cache and b.from_cache
    assert len(list(tmp_path.glob("r2_fwp_*.npz"))) == 1
    for x, y in zip(a.A, b.A, strict=True):
        assert np.array_equal(x, y)
    assert np.array_equal(a.shrink_factors, b.shrink_factors)
    with pytest.raises(ValueError, match="mu"):
        fwp.cell_polytopes(small, -1.0, cache=tmp_path)
    with pytest.raises(ValueError, match="samples"):
        fwp.cell_polytopes(small, MU, samples="all", cache=tmp_path)


def test_force_distribution_reports_torques_and_infeasibility():
    V = fwp.fwp_ds_vertices(Q_DS, CONFIG, MU)
    u = 0.5 * V.mean(axis=0)
    d = fwp.force_distribution(Q_DS, u, CONFIG, MU)
    J, _ = _true_jacobians(Q_DS)
    assert d["feasible"]
    assert np.allclose(d["torques"], -np.einsum("kji,kj->ki", J, d["forces"]))
    assert d["max_torque"] <= CONFIG.params.torque_limit
    pull = np.array([0.0, -5.0, 0.0])  # pulling on the ground
    assert not fwp.force_distribution(Q_DS, pull, CONFIG, MU)["feasible"]


def test_box_polytope_lies_in_the_true_fwp(tmp_path):
    lo, hi = np.array([-0.03, 0.15, -0.1]), np.array([0.06, 0.20, 0.1])
    box = fwp.box_polytope(CONFIG, MU, lo, hi, shrink=30, cache=tmp_path)
    V = fwp.hrep_vertices(box.A, box.b)
    rng = np.random.default_rng(5)
    for q in lo + (hi - lo) * rng.random((15, 3)):
        At, bt = fwp.fwp_ds(q, CONFIG, MU)
        assert np.max(V @ At.T - bt) <= 1e-9
    assert fwp.box_polytope(CONFIG, MU, lo, hi, shrink=30, cache=tmp_path).from_cache
    with pytest.raises(ValueError, match="not inside the double-stance region"):
        fwp.box_polytope(CONFIG, MU, [-0.1, 0.05, -0.5], [0.1, 0.3, 0.5], cache=tmp_path)
