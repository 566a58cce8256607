"""Swing leg control (2.14)-(2.17): the foot trajectory, foot placement, the workspace
inverse dynamics on the welded plant, the SwingLegController system, and legs held in the
air tracking their swings (with and without joint friction and its compensation)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from panther_drake.control import gait
from panther_drake.control.foot_placement import GRAVITY, foot_placement, footholds
from panther_drake.control.joint import JointControllerConfig
from panther_drake.control.swing import (
    SwingConfig,
    damped_inverse,
    swing_leg_torque,
    swing_torques,
    swing_trajectory,
)
from panther_drake.dynamics.swing_leg import swing_leg_dynamics
from panther_drake.math.so3 import exp_so3
from panther_drake.robots import kinematics
from panther_drake.robots.actuator import FrictionParams
from panther_drake.robots.loading import load_panther, panther_model
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlantConfig
from panther_drake.systems.actuator import ActuatorFriction
from panther_drake.systems.contact_observer import ContactObserver
from panther_drake.systems.gait import GaitScheduler
from panther_drake.systems.joint import JointController
from panther_drake.systems.leg_kinematics import LegKinematics
from panther_drake.systems.swing import SwingLegController

MODEL = panther_model()
P0 = np.array([0.15, 0.14, 0.01])
P1 = np.array([0.22, 0.15, 0.01])


def vec(R):
    return np.asarray(R).flatten(order="F")


def body_state(p=(0.0, 0.0, 0.2), v=(0.0, 0.0, 0.0), R=None, w_B=(0.0, 0.0, 0.0)):
    return np.r_[p, v, vec(np.eye(3) if R is None else R), w_B].astype(float)


# --- the trajectory ----------------------------------------------------------------------


def test_trajectory_boundary_values_and_apex():
    p, v, _ = swing_trajectory(P0, P1, 0.1, 0.15, 0.0)
    np.testing.assert_allclose(p, P0, atol=1e-15)
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    p, v, _ = swing_trajectory(P0, P1, 0.1, 0.15, 1.0)
    np.testing.assert_allclose(p, P1, atol=1e-15)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    p, v, _ = swing_trajectory(P0, P1, 0.1, 0.15, 0.5)
    assert p[2] == pytest.approx(0.01 + 0.1, abs=1e-15)  # apex height 0.10 m
    np.testing.assert_allclose(p[:2], 0.5 * (P0 + P1)[:2], atol=1e-15)
    assert v[2] == pytest.approx(0.0, abs=1e-12)  # the top of the arc
    # The ends' accelerations: the blend's +-6 (p1 - p0) and the bump's 32 h, over T^2.
    for s, sign in ((0.0, 1.0), (1.0, -1.0)):
        a = swing_trajectory(P0, P1, 0.1, 0.15, s)[2]
        np.testing.assert_allclose(a, (sign * 6.0 * (P1 - P0) + [0.0, 0.0, 32.0 * 0.1])
                                   / 0.15**2, rtol=1e-13)
    # s < 0 is clipped to the lift-off point.
    np.testing.assert_array_equal(swing_trajectory(P0, P1, 0.1, 0.15, -0.3)[0], P0)
    # Late touchdown (s > 1): keep x, y, descend at touchdown_speed.
    p, v, a = swing_trajectory(P0, P1, 0.1, 0.15, 1.2, touchdown_speed=0.3)
    np.testing.assert_allclose(p, P1 - [0.0, 0.0, 0.3 * 0.2 * 0.15], atol=1e-15)
    np.testing.assert_array_equal(v, [0.0, 0.0, -0.3])
    np.testing.assert_array_equal(a, np.zeros(3))


def test_apex_is_above_the_higher_end():
    """Landing 4 cm higher (a step up): the foot clears the higher end by the apex
    height at s = 1/2 (the rising blend puts the top of the arc a little later and
    higher), and the trajectory never dips below the lower end."""
    high = P1 + np.array([0.0, 0.0, 0.04])
    p, _, _ = swing_trajectory(P0, high, 0.1, 0.15, 0.5)
    assert p[2] == pytest.approx(high[2] + 0.1, abs=1e-15)
    s = np.linspace(0, 1, 1001)
    z = np.array([swing_trajectory(P0, high, 0.1, 0.15, si)[0][2] for si in s])
    assert z.min() == pytest.approx(P0[2], abs=1e-15)
    assert high[2] + 0.1 < z.max() < high[2] + 0.1 + 0.002 and 0.5 < s[z.argmax()] < 0.55


def test_trajectory_derivatives_are_consistent():
    """Central differences in time (s = t / T_sw) of the position and velocity give the
    velocity and acceleration, including at the ends (one-sided there)."""
    T, h = 0.15, 1e-6
    for s in np.linspace(0.05, 0.95, 7):
        p_m, v_m, _ = swing_trajectory(P0, P1, 0.1, T, s - h / T)
        p_p, v_p, _ = swing_trajectory(P0, P1, 0.1, T, s + h / T)
        _, v, a = swing_trajectory(P0, P1, 0.1, T, s)
        np.testing.assert_allclose((p_p - p_m) / (2 * h), v, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose((v_p - v_m) / (2 * h), a, rtol=1e-5, atol=1e-4)
    for s, sign in ((0.0, 1.0), (1.0, -1.0)):
        _, v0, a0 = swing_trajectory(P0, P1, 0.1, T, s)
        _, v1, _ = swing_trajectory(P0, P1, 0.1, T, s + sign * h / T)
        np.testing.assert_allclose(sign * (v1 - v0) / h, a0, rtol=1e-4, atol=1e-2)


def test_bad_trajectory_inputs_raise():
    with pytest.raises(ValueError, match="t_swing > 0"):
        swing_trajectory(P0, P1, 0.1, 0.0, 0.5)
    with pytest.raises(ValueError, match="finite phase"):
        swing_trajectory(P0, P1, 0.1, 0.15, np.nan)


# --- foot placement (2.17) -------------------------------------------------------------


def test_foot_placement_closed_form():
    p_hip = np.array([0.15, 0.094, 0.2])
    v, v_d = np.array([0.6, 0.1, 0.0]), np.array([0.5, 0.0, 0.0])
    got = foot_placement(p_hip, v, v_d, 0.3, 0.2)
    k = np.sqrt(0.2 / 9.81)
    expected = p_hip[:2] + 0.15 * v_d[:2] + k * (v - v_d)[:2]  # (2.17)
    np.testing.assert_allclose(got[:2], expected, rtol=1e-15)
    assert got[2] == 0.0
    assert foot_placement(p_hip, v, v_d, 0.3, 0.2, ground_z=0.03)[2] == 0.03
    # The offset is clipped per axis at +-max_offset.
    far = foot_placement(p_hip, np.array([5.0, -5.0, 0.0]), v_d, 0.3, 0.2)
    np.testing.assert_allclose(far[:2] - p_hip[:2], [0.15, -0.15], rtol=1e-15)
    near = foot_placement(p_hip, np.array([5.0, -5.0, 0.0]), v_d, 0.3, 0.2, GRAVITY, 0.05)
    np.testing.assert_allclose(near[:2] - p_hip[:2], [0.05, -0.05], rtol=1e-15)
    with pytest.raises(ValueError, match="z0 > 0"):
        foot_placement(p_hip, v, v_d, 0.3, 0.0)
    with pytest.raises(ValueError, match="t_stance > 0"):
        foot_placement(p_hip, v, v_d, 0.0, 0.2)


def test_footholds_by_hand():
    """Four legs of a turning, tilted, moving body: each foothold is (2.17) at the hip
    predicted to its touchdown, with the hip velocities of the rigid body and of the
    command (in the heading frame)."""
    R = RotationMatrix(RollPitchYaw(0.1, -0.05, 0.7)).matrix()
    p, v, w_B = np.array([0.3, -0.2, 0.21]), np.array([0.4, 0.1, 0.05]), np.array([0.1, -0.2, 0.5])
    x18 = body_state(p, v, R, w_B)
    command = np.array([0.5, -0.1, 0.4, 0.19, 0.0, 0.0, 0.0])
    heading, t_remaining = 0.65, np.array([0.0, 0.05, 0.1, 0.2])
    t_stance = np.array([0.3, 0.3, 0.25, 0.25])
    hips = MODEL.hip_positions_B
    got = footholds(x18, command, heading, t_remaining, t_stance, hips, 0.15, 0.02)
    c, s = np.cos(heading), np.sin(heading)
    v_cmd = np.array([c * 0.5 + s * 0.1, s * 0.5 - c * 0.1, 0.0])
    for i in range(4):
        r = R @ hips[i]
        v_hip = v + np.cross(R @ w_B, r)
        v_hip_d = v_cmd + np.cross([0.0, 0.0, 0.4], r)
        hip = p + r + v_hip_d * t_remaining[i]
        offset = t_stance[i] / 2 * v_hip_d + np.sqrt(0.19 / 9.81) * (v_hip - v_hip_d)
        expected = np.r_[hip[:2] + np.clip(offset[:2], -0.15, 0.15), 0.02]
        np.testing.assert_allclose(got[i], expected, rtol=1e-14, atol=1e-15)


# --- the workspace inverse dynamics (2.14)-(2.16) --------------------------------------


@pytest.fixture(scope="module")
def welded():
    """Panther with its base welded at the world origin: B = W, q = the 12 joints."""
    plant = MultibodyPlant(0.0)
    model = load_panther(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model),
                     RigidTransform())
    plant.Finalize()
    return plant, model, plant.CreateDefaultContext()


def plant_foot_acceleration(welded, q, v, tau, i):
    """The acceleration (B = W) of foot ``i`` of the welded plant driven by ``tau``."""
    plant, model, ctx = welded
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    M = plant.CalcMassMatrix(ctx)
    qdd = np.linalg.solve(M, tau - plant.CalcBiasTerm(ctx)
                          + plant.CalcGravityGeneralizedForces(ctx))
    foot = plant.GetFrameByName(f"{('FL', 'FR', 'HL', 'HR')[i]}_foot", model)
    world = plant.world_frame()
    J = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, foot,
                                                np.zeros(3), world, world)
    bias = plant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, foot,
                                                   np.zeros(3), world, world).ravel()
    return J @ qdd + bias


@pytest.mark.parametrize("leg", range(4))
def test_swing_torque_realizes_the_workspace_acceleration(welded, leg):
    """(2.14)-(2.15): on the welded plant, the feed-forward torque makes the foot
    accelerate at ``a_x = a_d + K_p (p_d - p) + K_d (v_d - v)``."""
    rng = np.random.default_rng(leg)
    q = MODEL.nominal_joint_angles + rng.uniform(-0.4, 0.4, 12)
    v = rng.uniform(-4.0, 4.0, 12)
    gains = SwingConfig(kp_fb=[0.0] * 3, kd_fb=[0.0] * 3, damping=0.0).gains()
    k = kinematics.compute_leg_kinematics(MODEL.legs, q, v)
    leg_ = slice(3 * leg, 3 * leg + 3)
    D_all, h_all = swing_leg_dynamics(MODEL.legs, q, v)
    D, h = D_all[leg], h_all[leg]
    p_d = k["p_BF"][leg] + np.array([0.01, -0.005, 0.02])
    v_d = k["v_BF"][leg] + np.array([0.1, 0.0, -0.2])
    a_d = np.array([1.0, 2.0, 3.0])
    tau_leg = swing_leg_torque(D, h, k["J"][leg], k["jdot_v"][leg], k["p_BF"][leg],
                               k["v_BF"][leg], p_d, v_d, a_d, gains)
    tau = np.zeros(12)
    # The other legs get the torques that hold them (zero acceleration): no coupling.
    for j in range(4):
        if j != leg:
            tau[3 * j: 3 * j + 3] = h_all[j]
    tau[leg_] = tau_leg
    a_x = a_d + gains.kp_ff * (p_d - k["p_BF"][leg]) + gains.kd_ff * (v_d - k["v_BF"][leg])
    np.testing.assert_allclose(plant_foot_acceleration(welded, q, v, tau, leg), a_x,
                               rtol=1e-9, atol=1e-9)
    # (2.16): the feedback adds J^T (K_p^fb e + K_d^fb e_dot), a workspace force.
    fb = SwingConfig(kp_fb=[300.0, 200.0, 100.0], kd_fb=[6.0, 5.0, 4.0], damping=0.0).gains()
    extra = swing_leg_torque(D, h, k["J"][leg], k["jdot_v"][leg], k["p_BF"][leg],
                             k["v_BF"][leg], p_d, v_d, a_d, fb) - tau_leg
    e, e_dot = p_d - k["p_BF"][leg], v_d - k["v_BF"][leg]
    np.testing.assert_allclose(extra, k["J"][leg].T @ (np.array([300.0, 200.0, 100.0]) * e
                                                       + np.array([6.0, 5.0, 4.0]) * e_dot),
                               rtol=1e-12, atol=1e-14)


def test_damped_inverse_is_the_regularized_least_squares_solution():
    """``J^+ b`` minimizes ``|J x - b|^2 + lambda^2 |x|^2`` (checked with lstsq on the
    stacked system); at lambda = 0 it is the inverse; at the stretched, singular leg it
    stays bounded by ``1 / (2 lambda)`` (the largest of ``sigma / (sigma^2 + lambda^2)``)."""
    J = kinematics.compute_leg_kinematics(MODEL.legs, MODEL.nominal_joint_angles)["J"][0]
    np.testing.assert_allclose(damped_inverse(J, 0.0), np.linalg.inv(J), rtol=1e-12,
                               atol=1e-13)
    b = np.array([0.3, -0.1, 0.2])
    for lam in (1e-3, 0.05):
        x = np.linalg.lstsq(np.vstack([J, lam * np.eye(3)]), np.r_[b, np.zeros(3)],
                            rcond=None)[0]
        np.testing.assert_allclose(damped_inverse(J, lam) @ b, x, rtol=1e-9)
    straight = kinematics.compute_leg_kinematics(MODEL.legs, np.zeros(12))["J"][0]
    assert np.linalg.matrix_rank(straight, tol=1e-9) == 2
    assert np.linalg.norm(damped_inverse(straight, 1e-3), 2) <= 1.0 / (2 * 1e-3) + 1e-9


def test_swing_torques_track_the_trajectory_in_the_moving_body():
    """swing_torques: stance legs get zero and their current foot as target; a swing leg
    follows swing_trajectory from its lift-off point to the foothold of (2.17) (at the
    lift-off height), moved into the moving, rotating body frame: the desired velocity is
    the time derivative of ``R^T (p_W - p)`` (central differences over the rigid
    motion)."""
    R = RotationMatrix(RollPitchYaw(0.05, -0.1, 0.3)).matrix()
    p, v_WB = np.array([0.1, 0.0, 0.21]), np.array([0.3, -0.1, 0.02])
    w_B = np.array([0.2, 0.1, -0.4])
    x18 = body_state(p, v_WB, R, w_B)
    rng = np.random.default_rng(5)
    q = MODEL.nominal_joint_angles + rng.uniform(-0.2, 0.2, 12)
    qd = rng.uniform(-2.0, 2.0, 12)
    k84 = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, q, qd, k84)
    k = kinematics.unpack_kinematics(k84)
    feet_W = p + k["p_BF"] @ R.T
    liftoff = feet_W + np.array([0.02, 0.0, -0.19])  # where FR lifted off
    # FR in swing at phase 0.3 of a 0.2 s swing; the others in stance.
    g = np.r_[[1.0, 0.0, 1.0, 1.0], [0.4, 0.3, 0.1, 0.9], [0.3, 0.2, 0.3, 0.3],
              liftoff.ravel()]
    command = np.array([0.4, 0.0, 0.2, 0.2, 0.0, 0.0, 0.0])
    t_stance = np.full(4, 0.3)
    cfg = SwingConfig()
    gains = cfg.gains()
    tau, targets = swing_torques(MODEL.legs, x18, k84, q, qd, g, command, t_stance, gains)
    for i in (0, 2, 3):
        np.testing.assert_array_equal(tau[3 * i: 3 * i + 3], 0.0)
        np.testing.assert_allclose(targets[i], feet_W[i], atol=1e-15)
    heading = np.arctan2(R[1, 0], R[0, 0])
    hold = footholds(x18, command, heading, np.full(4, 0.7 * 0.2), t_stance,
                     MODEL.hip_positions_B, cfg.step_clip, 0.0)[1]
    end = np.r_[hold[:2], liftoff[1, 2]]

    def desired_in_body(t):
        """The desired point at time t along the rigid motion, in B."""
        p_W = swing_trajectory(liftoff[1], end, cfg.apex_height, 0.2, 0.3 + t / 0.2)[0]
        R_t = R @ exp_so3(w_B * t)
        return R_t.T @ (p_W - (p + v_WB * t))

    p_W, _, a_W = swing_trajectory(liftoff[1], end, cfg.apex_height, 0.2, 0.3)
    np.testing.assert_allclose(targets[1], p_W, atol=1e-15)
    dt = 1e-6
    v_d = (desired_in_body(dt) - desired_in_body(-dt)) / (2 * dt)
    D_all, h_all = swing_leg_dynamics(MODEL.legs, q, qd)
    D, h = D_all[1], h_all[1]
    expected = swing_leg_torque(D, h, k["J"][1], k["jdot_v"][1], k["p_BF"][1], k["v_BF"][1],
                                desired_in_body(0.0), v_d, R.T @ a_W, gains)
    np.testing.assert_allclose(tau[3:6], expected, rtol=1e-6, atol=1e-6)
    assert np.abs(tau[3:6]).max() > 0.1
    # All legs in stance: no swing torques.
    g[1] = 1.0
    tau, targets = swing_torques(MODEL.legs, x18, k84, q, qd, g, command, t_stance, gains)
    np.testing.assert_array_equal(tau, 0.0)
    np.testing.assert_allclose(targets, feet_W, atol=1e-15)
    g[4] = np.nan
    with pytest.raises(ValueError, match="swing controller: an input contains NaN"):
        swing_torques(MODEL.legs, x18, k84, q, qd, g, command, t_stance, gains)


def test_swing_footholds_take_the_command_in_the_heading_frame():
    """The command's velocity is in the heading frame, which excludes the commanded yaw
    offset (the GaitScheduler's heading): a body turned by exactly the offset and
    commanded 0.5 m/s forward steps along the heading (world x here), not along its own
    x axis."""
    offset = 0.5
    R = RotationMatrix(RollPitchYaw(0.0, 0.0, offset)).matrix()
    x18 = body_state((0.0, 0.0, 0.2), (0.5, 0.0, 0.0), R)
    k84 = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, MODEL.nominal_joint_angles, np.zeros(12), k84)
    feet_W = x18[:3] + kinematics.unpack_kinematics(k84)["p_BF"] @ R.T
    # FL at the end of its swing: the target is the foothold, refreshed for t_remaining 0.
    g = np.r_[[0.0, 1.0, 1.0, 1.0], [1.0, 0.0, 0.0, 0.0], [0.15, 0.3, 0.3, 0.3],
              feet_W.ravel()]
    command = np.array([0.5, 0.0, 0.0, 0.2, 0.0, 0.0, offset])
    gains = SwingConfig().gains()
    _, targets = swing_torques(MODEL.legs, x18, k84, MODEL.nominal_joint_angles, np.zeros(12),
                               g, command, np.full(4, 0.3), gains)
    hold = footholds(x18, command, 0.0, np.zeros(4), np.full(4, 0.3), MODEL.hip_positions_B,
                     gains.step_clip, 0.0)[0]
    np.testing.assert_allclose(targets[0], np.r_[hold[:2], feet_W[0, 2]], atol=1e-12)
    hip = R @ MODEL.hip_positions_B[0]
    step = targets[0, :2] - hip[:2]
    np.testing.assert_allclose(step, [0.3 / 2 * 0.5, 0.0], atol=1e-12)  # (2.17), v = v_d


@pytest.mark.parametrize("kwargs, message", [
    ({"apex_height": -0.1}, "apex_height"),
    ({"kp_ff": np.nan}, "kp_ff"),
    ({"kp_fb": [1.0, 2.0]}, "kp_fb"),
    ({"kd_fb": [1.0, -2.0, 1.0]}, "kd_fb"),
    ({"damping": -1e-3}, "damping"),
])
def test_bad_swing_configs_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SwingConfig(**kwargs)


# --- the system ------------------------------------------------------------------------


def fixed_controller(gait_state, q=None, qd=None, x18=None):
    ctrl = SwingLegController(MODEL, gait.trot_walk())
    ctx = ctrl.CreateDefaultContext()
    q = MODEL.nominal_joint_angles if q is None else q
    qd = np.zeros(12) if qd is None else qd
    x18 = body_state() if x18 is None else x18
    k84 = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, q, qd, k84)
    ctrl.GetInputPort("body_state").FixValue(ctx, x18)
    ctrl.GetInputPort("joint_state").FixValue(ctx, np.r_[q, qd])
    ctrl.GetInputPort("leg_kinematics").FixValue(ctx, k84)
    ctrl.GetInputPort("gait_state").FixValue(ctx, gait_state)
    return ctrl, ctx, k84


def test_controller_ports_and_feedthrough():
    ctrl = SwingLegController(MODEL, gait.trot_walk())
    sizes = {ctrl.get_input_port(i).get_name(): ctrl.get_input_port(i).size()
             for i in range(ctrl.num_input_ports())}
    assert sizes == {"body_state": 18, "joint_state": 24, "leg_kinematics": 84,
                     "gait_state": 24, "command": 7}
    outs = {ctrl.get_output_port(i).get_name(): ctrl.get_output_port(i).size()
            for i in range(ctrl.num_output_ports())}
    assert outs == {"swing_torques": 12, "foot_targets": 12}
    assert ctrl.num_discrete_state_groups() == 0 and ctrl.num_continuous_states() == 0
    for i in range(ctrl.num_input_ports()):
        assert ctrl.HasDirectFeedthrough(i, 0)
    with pytest.raises(ValueError, match="t_stance"):
        SwingLegController(MODEL, gait.GaitParams(t_stance=[0.3, 0.3, 0.3, -1.0]))


def test_controller_stance_legs_get_zero_and_a_swing_leg_its_trajectory():
    x18 = body_state()
    feet_W = x18[:3] + kinematics.foot_positions(MODEL.legs, MODEL.nominal_joint_angles)
    ctrl, ctx, _ = fixed_controller(np.r_[np.ones(4), np.zeros(4), np.ones(4),
                                          feet_W.ravel()])
    np.testing.assert_array_equal(ctrl.GetOutputPort("swing_torques").Eval(ctx), 0.0)
    np.testing.assert_allclose(ctrl.GetOutputPort("foot_targets").Eval(ctx), feet_W.ravel(),
                               atol=1e-15)
    # FL in swing at mid-phase, standing still: the target is the apex above the hip.
    g = np.r_[[0.0, 1.0, 1.0, 1.0], [0.5, 0.0, 0.0, 0.0], [0.15, 0.3, 0.3, 0.3],
              feet_W.ravel()]
    ctrl.GetInputPort("gait_state").FixValue(ctx, g)
    tau = ctrl.GetOutputPort("swing_torques").Eval(ctx)
    assert np.abs(tau[:3]).max() > 0.01 and np.all(tau[3:] == 0.0)
    targets = ctrl.GetOutputPort("foot_targets").Eval(ctx).reshape(4, 3)
    assert targets[0, 2] == pytest.approx(feet_W[0, 2] + SwingConfig().apex_height, abs=1e-12)
    np.testing.assert_allclose(targets[0, :2], MODEL.hip_positions_B[0, :2], atol=1e-12)
    # The command port, when connected, moves the foothold: forward at 0.5 m/s.
    ctrl.GetInputPort("command").FixValue(ctx, [0.5, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    ahead = ctrl.GetOutputPort("foot_targets").Eval(ctx).reshape(4, 3)
    assert ahead[0, 0] > targets[0, 0] + 0.01
    g[12] = np.nan
    ctrl.GetInputPort("gait_state").FixValue(ctx, g)
    with pytest.raises(ValueError, match="swing controller: an input contains NaN"):
        ctrl.GetOutputPort("swing_torques").Eval(ctx)


# --- legs in the air, closed loop ------------------------------------------------------


def build_hanging_leg(base_height: float, gait_params=None, events: bool = False,
                      friction: FrictionParams | None = None, compensate: bool = True):
    """Panther with its base welded level at ``base_height``; encoders (the true joint
    state), leg kinematics, the gait scheduler (started at t = 0) and the swing controller
    driving the legs, the contact observer watching the knees; stance legs get no torque.
    With ``friction``, the torques go through the JointController (every leg on its swing
    torques, friction compensation (2.20) if ``compensate``) and the joints have that
    friction (ActuatorFriction).  Returns the simulator and the loggers of the foot
    targets, joint state, contact state, residual and gait state."""
    gait_params = gait_params or gait.trot_walk()
    builder = DiagramBuilder()
    plant, _, model = plant_util.add_quadruped(builder, PlantConfig(), MODEL,
                                               base_height=base_height)
    selector = plant_util.add_joint_state_selector(
        builder, plant, plant_util.joint_indices(plant, model, MODEL.joint_names))
    x18 = body_state((0.0, 0.0, base_height))
    body = builder.AddSystem(ConstantVectorSource(x18))
    legs = builder.AddSystem(LegKinematics(MODEL))
    scheduler = builder.AddSystem(GaitScheduler(MODEL, gait_params, 0.0, 6, 0.08, 0.15))
    swing = builder.AddSystem(SwingLegController(MODEL, gait_params))
    observer = builder.AddSystem(ContactObserver(MODEL))
    joints = selector.get_output_port()
    builder.Connect(joints, legs.get_input_port())
    for system in (scheduler, swing):
        builder.Connect(body.get_output_port(), system.GetInputPort("body_state"))
        builder.Connect(legs.get_output_port(), system.GetInputPort("leg_kinematics"))
    builder.Connect(joints, swing.GetInputPort("joint_state"))
    builder.Connect(joints, observer.GetInputPort("joint_state"))
    builder.Connect(scheduler.GetOutputPort("gait_state"), swing.GetInputPort("gait_state"))
    if events:
        builder.Connect(observer.GetOutputPort("contact_detected"),
                        scheduler.GetInputPort("contact_detected"))
    torques = swing.GetOutputPort("swing_torques")
    if friction is not None:
        jc = builder.AddSystem(JointController(MODEL, JointControllerConfig(
            compensate_friction=compensate, friction_c1=friction.c1, friction_c2=friction.c2,
            friction_omega_thr=friction.omega_thr)))
        for name, value in (("body_state", x18), ("stance_forces", np.zeros(12)),
                            ("contact_state", np.zeros(4))):
            builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(),
                            jc.GetInputPort(name))
        builder.Connect(joints, jc.GetInputPort("joint_state"))
        builder.Connect(legs.get_output_port(), jc.GetInputPort("leg_kinematics"))
        builder.Connect(torques, jc.GetInputPort("swing_torques"))
        torques = jc.GetOutputPort("joint_torques")
        actuator = builder.AddSystem(ActuatorFriction(friction))
        builder.Connect(torques, actuator.GetInputPort("joint_torques"))
        builder.Connect(joints, actuator.GetInputPort("joint_state"))
        builder.Connect(actuator.GetOutputPort("actuation"),
                        plant.get_actuation_input_port(model))
    else:
        builder.Connect(torques, plant.get_actuation_input_port(model))
    builder.Connect(torques, observer.GetInputPort("joint_torques"))
    logs = tuple(plant_util.add_logger(builder, port, 1e-3, name) for port, name in (
        (swing.GetOutputPort("foot_targets"), "targets"), (joints, "joints"),
        (scheduler.GetOutputPort("contact_state"), "contact"),
        (observer.GetOutputPort("residual"), "residual"),
        (scheduler.GetOutputPort("gait_state"), "gait_state")))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(ctx)
    for name, q in zip(MODEL.joint_names, MODEL.nominal_joint_angles, strict=True):
        plant.GetJointByName(name, model).set_angle(plant_ctx, q)
    return sim, logs


def swing_errors(sim, logs, base_height):
    """Foot position errors (m) of the swing legs against their targets, every 1 ms."""
    ctx = sim.get_context()
    t_log, q_log, c_log = (log.FindLog(ctx).data().T for log in logs[:3])
    errors = []
    for k in range(len(q_log)):
        feet = kinematics.foot_positions(MODEL.legs, q_log[k, :12])
        feet[:, 2] += base_height
        for i in np.flatnonzero(c_log[k] < 0.5):
            errors.append(np.linalg.norm(feet[i] - t_log[k, 3 * i: 3 * i + 3]))
    return np.array(errors)


def test_leg_in_the_air_tracks_the_swing_trajectory():
    """Closed loop: with the base held 0.4 m up, swing legs follow their foot trajectory
    from their lift-off points.  The trot swings every leg once in 0.45 s; only the swing
    phases are judged (stance legs hang limp).  No touchdown is declared on legs swinging
    in the air."""
    sim, logs = build_hanging_leg(0.4)
    sim.AdvanceTo(0.46)
    errors = swing_errors(sim, logs, 0.4)
    assert errors.size > 4 * 140  # every leg swung (0.15 s each)
    rms = float(np.sqrt(np.mean(errors**2)))
    print(f"swing tracking: rms {rms * 1e3:.2f} mm, max {errors.max() * 1e3:.2f} mm")
    assert rms < 0.005 and errors.max() < 0.012, (rms, errors.max())
    ctx = sim.get_context()
    c_log = logs[2].FindLog(ctx).data().T
    r = logs[3].FindLog(ctx).data().T
    in_swing = c_log < 0.5
    print(f"max |r| in swing: {np.max(np.abs(r[in_swing])):.3f} N m")
    assert np.max(np.abs(r[in_swing])) < ContactObserver(MODEL).config.threshold


def test_friction_compensation_improves_swing_tracking():
    """Closed loop with joint friction (2.20) in the plant (c1 = 0.3 N m, c2 = 0.1, an
    exaggerated friction so that it matters): the compensation of the JointController
    brings the swing tracking error back down."""
    friction = FrictionParams(c1=0.3, c2=0.1, omega_thr=0.5)
    rms = {}
    for compensate in (False, True):
        sim, logs = build_hanging_leg(0.4, friction=friction, compensate=compensate)
        sim.AdvanceTo(0.23)  # FR and HL swing from 0.075 s to 0.225 s
        e = swing_errors(sim, logs, 0.4)
        assert e.size > 2 * 140
        rms[compensate] = float(np.sqrt(np.mean(e**2)))
    print(f"swing tracking with friction: rms {rms[False] * 1e3:.2f} mm uncompensated, "
          f"{rms[True] * 1e3:.2f} mm compensated")
    assert rms[True] < 0.6 * rms[False]
