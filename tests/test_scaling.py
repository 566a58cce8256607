"""Controller scaling (sim/scaling.py): Panther is its own fixed point; the scaled
scenario keeps Panther's Froude number and gait phase; and the scaled RF-MPC of a
dynamically similar robot (lengths x lam, mass x mu, inertia x mu lam^2) plans the same
forces in units of its weight as Panther's (Table B.2 weights) at the similar state."""

import dataclasses
import math

import numpy as np
import pytest

from panther_drake.control.rf_mpc import MpcReference, RfMpc
from panther_drake.dynamics.srb import SrbParams, state_from
from panther_drake.math.so3 import exp_so3
from panther_drake.robots.loading import panther_model
from panther_drake.sim.scaling import froude_number, scale_factors, scale_to_robot
from panther_drake.sim.scenario import named_scenario

PANTHER = panther_model()
LAM, MU = 2.0, 3.0


def _similar_robot():
    legs = PANTHER.legs._replace(knee_origin=PANTHER.legs.knee_origin * LAM,
                                 foot_origin=PANTHER.legs.foot_origin * LAM)
    return dataclasses.replace(PANTHER, mass=PANTHER.mass * MU, legs=legs)


def test_panther_is_its_own_fixed_point():
    scenario = named_scenario("trot-walk")
    assert scale_to_robot(scenario, PANTHER) is scenario


def test_froude_number_and_gait_timing():
    robot = _similar_robot()
    assert scale_factors(robot) == pytest.approx((LAM, MU))
    base = named_scenario("trot-walk")
    scaled = scale_to_robot(base, robot)
    assert froude_number(scaled.command.velocity[0], robot) == pytest.approx(
        froude_number(base.command.velocity[0], PANTHER))  # 0.5 m/s for Panther
    np.testing.assert_allclose(scaled.gait_params().t_stance,
                               np.asarray(base.gait_params().t_stance) * math.sqrt(LAM))
    # The MPC's horizon covers the same part of the gait cycle.
    assert scaled.mpc.mpc_config().dt == pytest.approx(base.mpc.mpc_config().dt * math.sqrt(LAM))
    assert scaled.stack.swing.apex_height == pytest.approx(base.stack.swing.apex_height * LAM)


def test_pose_waypoints_scale_their_height_offsets():
    base = named_scenario("pose")
    scaled = scale_to_robot(base, _similar_robot())
    w0, w1 = (np.asarray(s.command.pose_waypoints) for s in (base, scaled))
    assert np.abs(w0[:, 1]).max() > 0  # the sequence has height steps
    np.testing.assert_allclose(w1[:, 1], w0[:, 1] * LAM)  # lengths
    np.testing.assert_allclose(w1[:, [0, 2, 3, 4]], w0[:, [0, 2, 3, 4]])  # times, angles


def _problem(lam: float, mu: float, N: int):
    """The SRB, a perturbed state and a trotting reference of Panther scaled by lam, mu:
    lengths x lam, speeds x sqrt(lam), rates / sqrt(lam), forces x mu."""
    m, I = PANTHER.mass * mu, PANTHER.srb_inertia_B * mu * lam**2
    params = SrbParams(mass=m, inertia_B=I)
    weight = m * params.gravity
    s = math.sqrt(lam)
    x = state_from(np.array([0.01, -0.005, 0.19]) * lam, np.array([0.3, 0.02, 0.0]) * s,
                   exp_so3(np.array([0.05, -0.03, 0.02])), np.array([0.2, -0.1, 0.3]) / s)
    contact = np.ones((N, 4), bool)
    contact[:3, 1] = contact[:3, 2] = False
    contact[3:, 0] = contact[3:, 3] = False
    u = np.repeat(contact, 3, axis=1) * np.tile([0, 0, 1.0], 4) * weight / 2
    feet = PANTHER.hip_positions_B * lam + np.array([0.0, 0.0, -0.19 * lam])
    dt = 0.04 * s
    ref = MpcReference(
        p=np.array([[0.0, 0.0, 0.2]]) * lam + np.outer(np.arange(N + 1), [0.5 * s * dt, 0, 0]),
        v=np.tile([0.5 * s, 0.0, 0.0], (N + 1, 1)), R=np.tile(np.eye(3), (N + 1, 1, 1)),
        w=np.zeros((N + 1, 3)), u=u, contact=contact, p_feet=np.tile(feet, (N, 1, 1)))
    return params, x, ref, weight


def test_scaled_mpc_plans_the_same_forces_in_units_of_the_weight():
    base = named_scenario("trot-walk")
    N = base.mpc.mpc_config().horizon
    plans = []
    for lam, mu, scenario in ((1.0, 1.0, base),
                              (LAM, MU, scale_to_robot(base, _similar_robot()))):
        params, x, ref, weight = _problem(lam, mu, N)
        config = dataclasses.replace(scenario.mpc.mpc_config(), dt=0.04 * math.sqrt(lam))
        solution = RfMpc(config, params).solve(x, ref.u[0], ref)
        assert solution.success
        plans.append(solution.u_plan / weight)
    assert np.abs(plans[0]).max() > 0.1  # the feet carry the weight
    np.testing.assert_allclose(plans[1], plans[0], atol=1e-6)
