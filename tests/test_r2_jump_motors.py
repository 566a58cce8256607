"""R2's jump controller against the DC motors' torque-speed line (fast, no simulation):
the joint torque bounds, the wrench distribution within them, the landing's foothold
shift; and the MICP's joint-speed rows of a cell (:func:`cell_speed_rows`)."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.control.r2_jump import (
    R2JumpGains,
    R2JumpLaw,
    distribute_wrench,
    joint_torque_bounds,
    leg_angles_for,
    leg_jacobians,
)
from panther_drake.planning import joint_speed
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2 import cell_speed_rows
from panther_drake.planning.micp.r2_plan import R2Plan, R2StancePhase
from panther_drake.planning.plan import GRAVITY
from panther_drake.robots import biped_r2
from panther_drake.robots.actuator import available_torque

P = biped_r2.BipedR2Params()
TAU, W = P.torque_limit, P.speed_limit  # Table 2.1: 9.811 N m, 33.4 rad/s


def test_joint_torque_bounds_are_the_line():
    qd = np.array([0.0, 16.7, -16.7, 40.0])
    lo, hi = joint_torque_bounds(qd, TAU, W)
    # At rest the stall torque either way; driving at half the no-load speed half of it,
    # braking the full torque; past the no-load speed nothing driving.
    assert lo == pytest.approx([-TAU, -TAU, -TAU / 2, -TAU])
    assert hi == pytest.approx([TAU, TAU / 2, TAU, 0.0])
    rng = np.random.default_rng(0)
    for _ in range(50):
        tau, w = rng.uniform(-12, 12, 4), rng.uniform(-40, 40, 4)
        lo, hi = joint_torque_bounds(w, TAU, W)
        assert np.allclose(np.clip(tau, lo, hi), available_torque(tau, w, TAU, W))


def _stance():
    """R2 in double stance, the torso 0.16 m above its footholds, level."""
    half = P.body_length / 2
    q = np.array([0.0, 0.16, 0.0])
    feet = np.array([[half, 0.0], [-half, 0.0]])
    q_full = np.concatenate([q, leg_angles_for(q, feet, P)])
    return q_full, feet


def test_distribution_within_the_line_keeps_the_pitch_moment():
    """A push with the front knee near its no-load speed, the back one slow: the plant
    clips the front knee alone, which leaves a pitch moment; bounded by the line the QP
    gives up force and keeps most of the moment (its weight is 100 times the forces')."""
    q_full, feet = _stance()
    J = leg_jacobians(q_full, P)
    r = feet - q_full[:2]
    u = np.array([0.0, 150.0, 0.0])  # N, N, N m: a push the stall torque allows
    g = R2JumpGains()
    qd = np.zeros(4)
    f_ideal = distribute_wrench(u, (0, 1), J, r, 0.8, TAU, g)
    tau_ideal = np.concatenate([-J[i].T @ f_ideal[i] for i in range(2)])
    knee = 1  # the front knee, driving in the push's sense at 80 % of the no-load speed
    qd[knee] = 0.8 * W * np.sign(tau_ideal[knee])
    lo, hi = joint_torque_bounds(qd, TAU, W)
    line = hi[knee] if tau_ideal[knee] > 0 else -lo[knee]
    assert abs(tau_ideal[knee]) > 1.5 * line  # the ideal distribution is over the line
    f = distribute_wrench(u, (0, 1), J, r, 0.8, TAU, g, tau_bounds=(lo, hi))
    tau = np.concatenate([-J[i].T @ f[i] for i in range(2)])
    assert np.all(tau >= lo - 1e-6) and np.all(tau <= hi + 1e-6)

    def wrench(tau_legs):  # the wrench the joint torques produce on the torso
        out = np.zeros(3)
        for i in range(2):
            fi = np.linalg.solve(-J[i].T, tau_legs[2 * i:2 * i + 2])
            out += [fi[0], fi[1], r[i, 1] * fi[0] - r[i, 0] * fi[1]]
        return out

    clipped = wrench(available_torque(tau_ideal, qd, TAU, W))
    bounded = wrench(tau)
    assert abs(clipped[2]) > 0.5  # N m: the plant's clipping pitches the torso
    assert abs(bounded[2]) < 0.3 * abs(clipped[2])  # measured: 2.3 vs 8.7 N m
    assert bounded[1] > 0.5 * u[1]  # still a push


def test_landing_is_tracked_relative_to_the_feet():
    """The foothold shift is the feet's mean x minus the planned foothold's; the stance's
    reference moves with it (and not with the shift off)."""
    m = P.total_mass
    w = np.tile([0.0, m * GRAVITY, 0.0], (4, 1))
    plan = R2Plan([m, m, P.pitch_inertia], [
        R2StancePhase(0.0, 0.2, [0.0, 0.0], w, [0.0, 0.16, 0.0], [0.0, 0.0, 0.0]),
        R2StancePhase(0.5, 0.2, [0.4, 0.0], w, [0.4, 0.16, 0.0], [0.0, 0.0, 0.0])])
    law = R2JumpLaw(plan, P, 0.8)
    q_full, _ = _stance()
    x = np.concatenate([q_full + np.r_[0.43, 0, 0, 0, 0, 0, 0], np.zeros(7)])
    assert law.foothold_shift(x, 1) == pytest.approx(0.03)
    assert law.foothold_shift(x, 0) == 0.0
    q0 = law.reference(1, 0.1)[0]
    assert law.reference(1, 0.1, 0.03)[0] - q0 == pytest.approx([0.03, 0.0, 0.0])
    off = R2JumpLaw(plan, P, 0.8, R2JumpGains(anchor_to_feet=False))
    assert off.foothold_shift(x, 1) == 0.0


def test_cell_speed_rows_bound_the_joint_speeds():
    """``R v <= w`` at a cell's sampled points iff every joint of the legs in contact is
    within ``w``; checked against the speed map at the same points."""
    cfg = cs.R2CSpaceConfig()
    cells = [c for c in cs.discretize(cfg) if c.region == cs.DS][:3]
    rows = cell_speed_rows(cells, cfg, samples=30, seed=3)
    rng = np.random.default_rng(3)
    for cell, R in zip(cells, rows, strict=True):
        Q = cell.sample(30, rng)  # the same points (same seed, same order)
        K = np.vstack([joint_speed.r2_joint_speed_map(q, cfg.footholds(), P, (0, 1))
                       for q in Q])
        for _ in range(20):
            v = rng.normal(size=3) * [1.0, 1.0, 5.0]
            assert np.max(R @ v) == pytest.approx(np.max(np.abs(K @ v)), rel=1e-9)


def test_speed_limit_settings_are_checked():
    from panther_drake.planning.micp.r2 import R2PlanConfig

    with pytest.raises(ValueError, match="hull"):
        R2PlanConfig(joint_speed_limit=True, formulation="bigm")
    with pytest.raises(ValueError, match="speed_margin"):
        R2PlanConfig(speed_margin=0.0)
