"""The planners' post-check of the joint speeds: R1's and R2's stance joint speeds from the
planned Bezier velocity through the legs' Jacobians, against finite differences of the IK,
and a synthetic leap too fast for Table 2.1's 33.4 rad/s flagged, a slow one passed."""

import numpy as np
import pytest

from panther_drake.planning import joint_speed
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2 import legs_in_region
from panther_drake.planning.micp.r2_plan import R2Plan, R2StancePhase
from panther_drake.planning.plan import GRAVITY, JumpPlan, StancePhase
from panther_drake.robots import biped_r2, hopper_r1

R1 = hopper_r1.HopperR1Params()
R2 = biped_r2.BipedR2Params()


def r1_leap(push: float, duration: float) -> JumpPlan:
    """One vertical push from rest with the CoM 0.16 m above the foot: a constant GRF of
    ``push`` times the weight for ``duration`` s."""
    grf = np.tile([0.0, push * R1.total_mass * GRAVITY], (4, 1))
    return JumpPlan(R1.total_mass, [StancePhase(0.0, duration, [0.0, 0.0], grf, [0.02, 0.16],
                                                [0.0, 0.0])], final_flight=0.1)


def test_r1_speeds_match_finite_differences_of_the_ik():
    plan = r1_leap(3.0, 0.08)
    t, qd = joint_speed.r1_stance_joint_speeds(plan, R1, 101)
    s = plan.stances[0]
    h = 1e-6

    def q(tt):
        return hopper_r1.inverse_kinematics(s.foot - s.state(tt, plan.mass)[0], R1)

    for k in (10, 50, 90):
        fd = (q(t[k] + h) - q(t[k] - h)) / (2 * h)
        np.testing.assert_allclose(qd[k], fd, rtol=1e-5, atol=1e-6)


def test_r1_too_fast_leap_is_flagged_and_a_slow_one_passes():
    fast = r1_leap(5.0, 0.07)  # 2.75 m/s at lift-off, the leg at 0.257 of 0.28 m
    rep = joint_speed.r1_plan_speed_check(fast, R1)
    assert not rep["within_speed_limit"]
    assert rep["max_joint_speed_rad_s"] > 1.4 * R1.speed_limit  # 49 rad/s
    assert rep["peak_joint"] == "knee"
    assert rep["peak_time_s"] == pytest.approx(0.07)  # the fastest at lift-off
    assert rep["max_torque_speed_ratio"] == np.inf  # driving past the no-load speed
    assert rep["speed_limit_rad_s"] == 33.4  # Table 2.1, max. HIP/KNEE speed
    slow = joint_speed.r1_plan_speed_check(r1_leap(1.2, 0.08), R1)
    assert slow["within_speed_limit"] and 0 < slow["max_joint_speed_rad_s"] < R1.speed_limit
    assert slow["speed_samples_over_limit"] == 0.0
    assert 0 < slow["max_torque_speed_ratio"] < 1


def test_torque_speed_ratio():
    tau = np.array([[5.0, -5.0], [5.0, 1.0]])
    qd = np.array([[0.5 * 33.4, 10.0], [-30.0, 16.7]])  # driving: (0, 0) and (1, 1)
    assert joint_speed.torque_speed_ratio(tau, qd, 10.0, 33.4) == pytest.approx(1.0)
    # reversed: (0, 1) at 0.71 and (1, 0), 5 N m at 30 rad/s, over the line (1 N m)
    assert joint_speed.torque_speed_ratio(-tau, qd, 10.0, 33.4) == pytest.approx(
        5.0 / (10.0 * (1 - 30.0 / 33.4)))
    assert joint_speed.torque_speed_ratio(tau, 0 * qd, 10.0, 33.4) == 0.0


def r2_push(push: float, pitch_rate: float = 0.0) -> R2Plan:
    """R2 in double stance over its footholds, pushed up from rest."""
    m = R2.total_mass
    w = np.tile([0.0, push * m * GRAVITY, 0.0], (4, 1))
    return R2Plan([m, m, R2.pitch_inertia], [R2StancePhase(
        0.0, 0.08, [0.0, 0.0], w, [0.0, 0.16, 0.0], [0.0, 0.0, pitch_rate])])


def test_r2_speeds_match_finite_differences_of_the_ik():
    plan = r2_push(2.0, pitch_rate=1.0)
    s = plan.stances[0]
    config = cs.R2CSpaceConfig()
    t, qd = joint_speed.r2_stance_joint_speeds(plan, R2, lambda ql: (0, 1), 51)
    half = R2.body_length / 2
    feet = np.array([[half, 0.0], [-half, 0.0]])
    h = 1e-6

    def q(tt):
        return biped_r2.joint_angles_for_feet(s.state(tt, plan.inertia)[0], feet, R2)

    for k in (5, 25, 45):
        fd = (q(t[k] + h) - q(t[k] - h)) / (2 * h)
        np.testing.assert_allclose(qd[k], fd, rtol=1e-5, atol=1e-6)
    assert legs_in_region(np.array([0.0, 0.16, 0.0]), config) == (0, 1)


def test_r2_too_fast_push_is_flagged():
    config = cs.R2CSpaceConfig()
    rep = joint_speed.r2_plan_speed_check(r2_push(4.0), R2,
                                          lambda ql: legs_in_region(ql, config))
    assert not rep["within_speed_limit"] and rep["max_joint_speed_rad_s"] > R2.speed_limit
    ok = joint_speed.r2_plan_speed_check(r2_push(1.2), R2,
                                         lambda ql: legs_in_region(ql, config))
    assert ok["within_speed_limit"] and ok["max_joint_speed_rad_s"] > 0
