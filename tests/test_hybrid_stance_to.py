"""TO^1 (5.1) and TO^2 (5.3)-(5.4) for R1: dynamics, torque, friction, C-space, boundaries."""

import numpy as np
import pytest

from panther_drake.planning.hybrid.stance_to import (
    StanceSpec,
    StanceTOConfig,
    StanceTOError,
    _StanceModel,
    check_stance,
    parabola,
    solve_to1,
    solve_to2,
)
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan
from panther_drake.robots import leg
from panther_drake.robots.hopper_r1 import HopperR1Params

PARAMS = HopperR1Params.chapter5()
M = PARAMS.total_mass
CFG = StanceTOConfig()


def test_torque_formula_matches_leg_jacobian():
    """The TO's geometric torques equal J^T f (f = -F) from the leg's own IK and Jacobian."""
    rng = np.random.default_rng(0)
    model = _StanceModel(CFG, PARAMS, StanceSpec(foot=[0.0, 0.0]))
    for _ in range(20):
        l = rng.uniform([-0.15, -0.25], [0.15, -0.1])  # foot relative to hip
        F = rng.uniform([-10, 5], [10, 40])
        hip = -l
        # Constant position and force: all coefficients equal.
        v = rng.uniform(-2, 2, size=2)  # CoM velocity
        ap = np.tile(hip, (CFG.bezier_order + 3, 1))
        av = np.tile(v, (CFG.bezier_order + 2, 1))
        alpha = np.tile(F, (CFG.bezier_order + 1, 1))
        g, _ = model.node_constraints(alpha, ap, av)
        q = leg.inverse_kinematics(l, PARAMS.thigh_length, PARAMS.shank_length)
        J = leg.foot_jacobian(q, PARAMS.thigh_length, PARAMS.shank_length)
        tau = -J.T @ F
        np.testing.assert_allclose(g[:2], tau, atol=1e-9)
        # Joint speeds: the foot is fixed, so J qd = -v (Table 2.1 speed limit).
        np.testing.assert_allclose(g[6:8], np.linalg.solve(J, -v), atol=1e-9)
        knee = leg.knee_position(q, PARAMS.thigh_length)  # relative to the hip
        assert g[4] == pytest.approx(knee[1] - l[1], abs=1e-9)  # knee above the foot


@pytest.fixture(scope="module")
def jump():
    spec = StanceSpec(foot=[0.3, 0.1], v_in=[0.5, -2.0], v_out=[1.0, 2.5])
    return spec, solve_to1(spec, PARAMS, CFG)


def test_to1_boundary_conditions_and_dynamics(jump):
    spec, sol = jump
    assert sol.success, sol.solver_status
    c = spec.reference(CFG)
    # (5.1d): touchdown on P_in and liftoff on P_out.
    p_td, v_td = parabola(c, spec.v_in, sol.s_touchdown)
    np.testing.assert_allclose(sol.com_touchdown, p_td, atol=1e-9)
    np.testing.assert_allclose(sol.vel_touchdown, v_td, atol=1e-9)
    phase = sol.phase(0.0)
    p_lo, v_lo = phase.liftoff_state(M)  # integrated by the plan type (4.2)-(4.3)
    p_ref, v_ref = parabola(c, spec.v_out, sol.s_liftoff)
    np.testing.assert_allclose(p_lo, p_ref, atol=1e-4)
    np.testing.assert_allclose(v_lo, v_ref, atol=1e-4)
    # Dynamics (4.2): the plan's velocity is the integral of F/m + a_g (trapezoid check).
    ts = np.linspace(0.0, sol.duration, 2001)
    _, v = phase.state(ts, M)
    acc = phase.grf(ts) / M + A_G
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:, 0] + acc[:-1, 0]) * np.diff(ts))])
    np.testing.assert_allclose(v[:, 0] - v[0, 0], integral, atol=1e-5)
    assert CFG.stance_time[0] - 1e-9 <= sol.duration <= CFG.stance_time[1] + 1e-9


def test_to1_torque_friction_cspace(jump):
    _, sol = jump
    chk = check_stance(sol.phase(0.0), M, PARAMS, mu=CFG.mu, leg_length=CFG.leg_length)
    assert chk["ok"]
    assert chk["max_torque"] <= PARAMS.torque_limit
    assert chk["max_joint_speed"] <= PARAMS.speed_limit
    assert chk["max_friction_ratio"] <= CFG.mu + 1e-6
    assert chk["min_normal_force"] >= -1e-6
    assert chk["min_hip_height"] >= CFG.clearance - 1e-3
    assert chk["min_knee_height"] >= CFG.clearance - 1e-3
    lo, hi = chk["leg_length"]
    assert CFG.leg_length[0] - 2e-3 <= lo and hi <= CFG.leg_length[1] + 2e-3
    # The torque limit must be active or nearly so for such a strong jump.
    assert chk["max_torque"] > 3.0


def test_to1_start_and_stop_at_rest():
    start = solve_to1(StanceSpec(foot=[0.0, 0.0], v_in=None, v_out=[1.0, 2.5]), PARAMS, CFG)
    assert start.success
    np.testing.assert_allclose(start.vel_touchdown, 0.0)
    np.testing.assert_allclose(start.grf_bezier[0], [0.0, M * GRAVITY], atol=1e-6)
    stop = solve_to1(StanceSpec(foot=[0.0, 0.0], v_in=[1.0, -2.5], v_out=None), PARAMS, CFG)
    assert stop.success
    _, v_end = stop.phase(0.0).liftoff_state(M)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-4)
    np.testing.assert_allclose(stop.grf_bezier[-1], [0.0, M * GRAVITY], atol=1e-6)
    assert check_stance(stop.phase(0.0), M, PARAMS)["ok"]


def test_to1_from_rest_does_not_hang_on_rounding(monkeypatch):
    """The start at rest from a guess that accelerates into the liftoff: SNOPT's verdict
    does not depend on the last bits of the guess.  (The former guess, touchdown and
    liftoff both at c, needed the ground to pull R1 down; SNOPT then failed for 4 of 10
    relative perturbations of 1e-14 on Drake 1.51.1, and for the unperturbed guess on
    Drake 1.58 with numpy 2.5's rounding.)"""
    import panther_drake.planning.hybrid.stance_to as st
    rng = np.random.default_rng(0)
    exact = st._initial_guess
    monkeypatch.setattr(st, "_initial_guess", lambda *a: exact(*a) * (
        1.0 + 1e-14 * rng.standard_normal((CFG.bezier_order + 1, 2))))
    spec = StanceSpec(foot=[0.0, 0.0], v_in=None, v_out=[1.0, 2.5])
    sols = [solve_to1(spec, PARAMS, CFG) for _ in range(6)]
    assert all(s.success for s in sols), [s.solver_status for s in sols]
    np.testing.assert_allclose([s.cost for s in sols], sols[0].cost, rtol=1e-3)


def test_to2_from_rest_does_not_hang_on_rounding(monkeypatch):
    """TO^2 whose first stance starts at rest takes the same guess (7 of 8 perturbed solves
    succeeded with touchdown and liftoff at c on Drake 1.51.1)."""
    import panther_drake.planning.hybrid.stance_to as st
    rng = np.random.default_rng(0)
    exact = st._initial_guess
    monkeypatch.setattr(st, "_initial_guess", lambda *a: exact(*a) * (
        1.0 + 1e-14 * rng.standard_normal((CFG.bezier_order + 1, 2))))
    c0, c1 = np.array([0.0, 0.18]), np.array([0.6, 0.18])
    T = 0.5
    v_out = (c1 - c0 - 0.5 * A_G * T * T) / T
    first = StanceSpec(foot=[0, 0], v_in=None, v_out=v_out)
    second = StanceSpec(foot=[0.6, 0], v_in=v_out + A_G * T, v_out=[1.0, 2.0])
    for _ in range(4):
        res = solve_to2(first, second, PARAMS, StanceTOConfig(minimize_torque=False))
        assert res.success, res.solver_status
        np.testing.assert_allclose(res.first.vel_touchdown, 0.0)


def test_to1_infeasible_requests_fail():
    quick = StanceTOConfig(max_iterations=60)  # as the map sweep: infeasible NLPs stop early
    # 8 m/s straight up is far beyond 10 N m and 33.4 rad/s through a 0.28 m leg.
    assert not solve_to1(StanceSpec(foot=[0, 0], v_in=[0, -2], v_out=[0, 8.0]), PARAMS,
                         quick).success
    # 3.5 m/s is within the torque limit but not the joint speed limit (Table 2.1).
    spec = StanceSpec(foot=[0, 0], v_in=[0, -2], v_out=[0, 3.5])
    fast = StanceTOConfig(joint_speed_limit=False)
    assert solve_to1(spec, PARAMS, fast).success
    assert not solve_to1(spec, PARAMS, quick).success
    # Friction: reversing 3 m/s of horizontal speed with mu = 0.1 is impossible.
    spec = StanceSpec(foot=[0, 0], v_in=[3.0, -1.0], v_out=[-3.0, 1.5], mu=0.1)
    assert not solve_to1(spec, PARAMS, quick).success


def test_to1_ipopt_agrees_on_feasibility():
    spec = StanceSpec(foot=[0, 0], v_in=[0.0, -2.0], v_out=[-1.0, 2.0])
    sol = solve_to1(spec, PARAMS, StanceTOConfig(solver="ipopt", minimize_torque=False))
    assert sol.success
    assert check_stance(sol.phase(0.0), M, PARAMS)["ok"]


def test_to2_two_stances_and_flight():
    c0, c1 = np.array([0.0, 0.18]), np.array([0.6, 0.18])
    T = 0.5
    v_out = (c1 - c0 - 0.5 * A_G * T * T) / T
    v_in = v_out + A_G * T
    first = StanceSpec(foot=[0, 0], v_in=[1.0, -2.0], v_out=v_out)
    second = StanceSpec(foot=[0.6, 0], v_in=v_in, v_out=[1.0, 2.0])
    res = solve_to2(first, second, PARAMS, StanceTOConfig(minimize_torque=False))
    assert res.success
    plan = JumpPlan(M, [res.first.phase(0.0), res.second.phase(res.first.duration + res.air_time)])
    assert plan.continuity_error() < 1e-6  # (5.3e)-(5.4)
    for s in plan.stances:
        assert check_stance(s, M, PARAMS)["ok"]
    p_lo, v_lo = plan.stances[1].liftoff_state(M)
    p_ref, v_ref = parabola(second.reference(CFG), second.v_out, res.second.s_liftoff)
    np.testing.assert_allclose(p_lo, p_ref, atol=1e-4)
    np.testing.assert_allclose(v_lo, v_ref, atol=1e-4)


def test_bad_input():
    with pytest.raises(StanceTOError):
        StanceSpec(foot=[0, np.nan])
    with pytest.raises(StanceTOError):
        StanceSpec(foot=[0, 0], normal=[0, -1])
    with pytest.raises(StanceTOError):
        StanceTOConfig(solver="cplex")
    with pytest.raises(StanceTOError):
        StanceTOConfig(stance_time=(0.5, 0.1))
    with pytest.raises(StanceTOError):
        solve_to1(StanceSpec(foot=[0, 0]))
    with pytest.raises(StanceTOError):
        solve_to2(StanceSpec(foot=[0, 0], v_out=None, v_in=[0, -1]),
                  StanceSpec(foot=[1, 0], v_in=[0, -1]))
