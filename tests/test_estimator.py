"""The complementary filter (2.13) and the StateEstimator: maths, ports, and the estimator
following the true base state while Panther stands up."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from panther_drake.estimation.complementary import (
    ComplementaryFilterConfig,
    complementary_step,
    kinematic_estimates,
    latch_feet,
    leg_kinematics,
    rolling_velocities,
)
from panther_drake.math.so3 import vec
from panther_drake.robots.loading import load_panther
from panther_drake.robots.panther import PantherParams
from panther_drake.sim import plant as plant_util
from panther_drake.sim.panther_sim import JOINT_NAMES, crouch_joint_angles, standing_feedforward
from panther_drake.sim.scenario import PantherScenario
from panther_drake.sim.stand import add_stand_controller
from panther_drake.systems.estimator import (
    GroundTruthState,
    StateEstimator,
    StateEstimatorConfig,
    body_state_from_plant_state,
)
from panther_drake.systems.sensors import SensorConfig, SensorModel

DT = 1e-3
K = np.array([10.0, 10.0, 20.0])


def test_filter_converges_to_the_kinematic_velocity_at_rate_k():
    v_enc = np.array([0.3, -0.1, 0.05])
    p, v = np.zeros(3), np.zeros(3)
    for k in range(1, 301):
        p, v = complementary_step(p, v, np.zeros(3), None, v_enc, np.zeros(3), K, DT)
        if k in (1, 50, 300):  # closed form of (2.13): v_k = v_enc (1 - (1 - K dt)^k)
            assert v == pytest.approx(v_enc * (1 - (1 - K * DT) ** k))


def test_filter_passes_accelerometer_high_frequencies_and_bias_as_bias_over_k():
    # Pure integration without contact.
    p, v = complementary_step(np.zeros(3), np.ones(3), np.array([1.0, 0, 0]), None, None,
                              K, K, DT)
    assert v == pytest.approx([1.001, 1.0, 1.0]) and p == pytest.approx(np.full(3, DT))
    # A biased accelerometer at rest: steady-state error b / K.
    b = np.array([0.05, -0.05, 0.1])
    p, v = np.zeros(3), np.zeros(3)
    for _ in range(3000):
        p, v = complementary_step(p, v, b, np.zeros(3), np.zeros(3), K, K, DT)
    assert v == pytest.approx(b / K, rel=1e-3)
    with pytest.raises(ValueError, match="finite"):
        complementary_step(np.zeros(3), np.full(3, np.nan), b, None, None, K, K, DT)


def test_leg_kinematics_of_a_moving_body_with_planted_feet():
    """v^enc = -R (J q_dot + w_B x p_BF) recovers the body velocity of a rigid motion with
    the feet fixed in W; p^enc = p_WF - R p_BF its position."""
    params = PantherParams()
    R = RotationMatrix(RollPitchYaw(0.1, -0.05, 0.3)).matrix()
    p, v, w_B = np.array([0.2, 0.1, 0.19]), np.array([0.3, -0.2, 0.05]), np.array([0.2, 0.1, -0.3])
    q = params.nominal_joint_angles() + np.array([0.05, -0.1, 0.2] * 4)
    kin0 = leg_kinematics(q, np.zeros(12), params)
    feet_W = p + kin0.p_BF @ R.T
    # Joint rates that keep the feet still: J q_dot = R^T (-v) - w_B x p_BF per leg.
    qdot = np.zeros(12)
    from panther_drake.robots import panther_kinematics
    for i, name in enumerate(("FL", "FR", "HL", "HR")):
        J = panther_kinematics.foot_jacobian(q[3 * i: 3 * i + 3], name, params)
        qdot[3 * i: 3 * i + 3] = np.linalg.solve(J, R.T @ (-v) - np.cross(w_B, kin0.p_BF[i]))
    kin = leg_kinematics(q, qdot, params)
    p_enc, v_enc = kinematic_estimates(kin, R, w_B, feet_W, np.ones(4))
    assert p_enc == pytest.approx(p) and v_enc == pytest.approx(v)
    # Only the legs in contact count; none: no estimate.
    assert kinematic_estimates(kin, R, w_B, feet_W, np.zeros(4)) == (None, None)
    latched = latch_feet(np.zeros((4, 3)), p, R, kin, [1, 0, 0, 1], 0.0, params.foot_radius)
    assert latched[0, :2] == pytest.approx(feet_W[0, :2]) and latched[0, 2] == 0.01
    assert np.all(latched[1] == 0.0)


def test_leg_kinematics_of_rolling_feet():
    """Feet that roll without slipping (the sphere's contact point still, its centre moving
    at r w_WS x e_z): v^enc with the rolling term recovers the body velocity; the plain form
    (foot_radius 0) is off by the feet's mean rolling velocity."""
    params = PantherParams()
    r = params.foot_radius
    R = RotationMatrix(RollPitchYaw(0.05, 0.1, -0.2)).matrix()
    v, w_B = np.array([1.0, 0.1, -0.05]), np.array([0.3, -2.0, 0.4])
    q = params.nominal_joint_angles() + np.array([0.05, 0.3, -0.4] * 4)
    kin0 = leg_kinematics(q, np.zeros(12), params)
    # Per leg, J qd - R^T v_roll(qd) = R^T (-v) - w_B x p_BF with v_roll linear in qd
    # (plus the body-rate part): a 3x3 linear system.
    qdot = np.zeros(12)
    from panther_drake.robots import panther_kinematics
    for i, name in enumerate(("FL", "FR", "HL", "HR")):
        leg = slice(3 * i, 3 * i + 3)
        J = panther_kinematics.foot_jacobian(q[leg], name, params)

        def roll_of(qd_leg, with_body, leg=leg, i=i):
            qd = np.zeros(12)
            qd[leg] = qd_leg
            kin = leg_kinematics(q, qd, params)
            return rolling_velocities(kin, R, w_B if with_body else np.zeros(3), r)[i]
        A = np.column_stack([J[:, j] - R.T @ roll_of(np.eye(3)[j], False) for j in range(3)])
        rhs = R.T @ (-v) - np.cross(w_B, kin0.p_BF[i]) + R.T @ roll_of(np.zeros(3), True)
        qdot[leg] = np.linalg.solve(A, rhs)
    kin = leg_kinematics(q, qdot, params)
    rolling = rolling_velocities(kin, R, w_B, r)
    assert np.abs(rolling[:, :2]).max() > 0.01 and np.all(rolling[:, 2] == 0.0)
    _, v_roll = kinematic_estimates(kin, R, w_B, np.zeros((4, 3)), np.ones(4), r)
    assert v_roll == pytest.approx(v, abs=1e-12)
    _, v_plain = kinematic_estimates(kin, R, w_B, np.zeros((4, 3)), np.ones(4))
    assert v_plain == pytest.approx(v - rolling.mean(axis=0), abs=1e-12)


def test_body_state_from_plant_state_matches_drake():
    params = PantherParams()
    plant = MultibodyPlant(0.0)
    model = load_panther(plant, params)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    base = plant.GetBodyByName("base", model)
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 2.0), [0.1, 0.2, 0.3])
    plant.SetFreeBodyPose(ctx, base, X)
    w_W, v_W = np.array([0.5, -1.0, 2.0]), np.array([0.1, 0.2, -0.3])
    v = plant.GetVelocities(ctx, model)
    v[:3], v[3:6] = w_W, v_W
    plant.SetVelocities(ctx, model, v)
    x = np.r_[plant.GetPositions(ctx, model), plant.GetVelocities(ctx, model)]
    x18 = body_state_from_plant_state(x)
    R = X.rotation().matrix()
    assert x18[:3] == pytest.approx([0.1, 0.2, 0.3]) and x18[3:6] == pytest.approx(v_W)
    assert x18[6:15] == pytest.approx(R.flatten(order="F"))  # vec, column-major
    assert x18[15:] == pytest.approx(R.T @ w_W)  # body-frame angular velocity
    spatial = base.EvalSpatialVelocityInWorld(ctx)
    assert R @ x18[15:] == pytest.approx(spatial.rotational())
    with pytest.raises(ValueError, match="37"):
        body_state_from_plant_state(np.zeros(36))
    truth = GroundTruthState()
    tctx = truth.CreateDefaultContext()
    truth.GetInputPort("plant_state").FixValue(tctx, x)
    assert truth.GetOutputPort("body_state").Eval(tctx) == pytest.approx(x18)


def test_estimator_ports():
    est = StateEstimator()
    names = [est.get_input_port(i).get_name() for i in range(est.num_input_ports())]
    assert names == ["imu_orientation", "imu_angular_velocity", "imu_linear_acceleration",
                     "joint_state", "contact_state"]
    assert est.GetOutputPort("body_state").size() == 18
    for i in range(est.num_input_ports()):
        assert not est.HasDirectFeedthrough(i, 0)  # latched output


def fixed_estimator(qdot, contact=(1, 1, 1, 1), steps=300):
    params = PantherParams()
    est = StateEstimator(params, StateEstimatorConfig(initial_position=[0.5, -0.5, 0.3]))
    sim = Simulator(est)
    ctx = sim.get_mutable_context()
    R = RotationMatrix(RollPitchYaw(0.0, 0.05, 0.4))
    est.GetInputPort("imu_orientation").FixValue(ctx, R.ToQuaternion().wxyz())
    est.GetInputPort("imu_angular_velocity").FixValue(ctx, np.zeros(3))
    est.GetInputPort("imu_linear_acceleration").FixValue(ctx, R.matrix().T @ [0, 0, 9.81])
    q = params.nominal_joint_angles()
    est.GetInputPort("joint_state").FixValue(ctx, np.r_[q, qdot])
    est.GetInputPort("contact_state").FixValue(ctx, np.asarray(contact, dtype=float))
    sim.AdvanceTo((steps - 0.5) * DT)
    return est.GetOutputPort("body_state").Eval(ctx), R.matrix(), params, q


def test_estimator_maths_on_fixed_inputs():
    x18, R, params, q = fixed_estimator(np.zeros(12))
    kin = leg_kinematics(q, np.zeros(12), params)
    # Height from the legs on flat ground (ground_height = 0): feet at z = foot radius.
    expected_z = np.mean(params.foot_radius - (kin.p_BF @ R.T)[:, 2])
    assert x18[2] == pytest.approx(expected_z, abs=1e-9)
    assert x18[:2] == pytest.approx([0.5, -0.5])  # x, y start from initial_position
    assert x18[3:6] == pytest.approx(np.zeros(3), abs=1e-12)
    assert x18[6:15] == pytest.approx(vec(R)) and x18[15:] == pytest.approx(np.zeros(3))
    # Feet moving backward at 0.2 m/s in B: the filter converges to v_enc = -R v_BF plus
    # the rolling of the turning shanks, at the rate of (2.13).
    qdot = np.zeros(12)
    from panther_drake.robots import panther_kinematics
    for i, name in enumerate(("FL", "FR", "HL", "HR")):
        J = panther_kinematics.foot_jacobian(q[3 * i: 3 * i + 3], name, params)
        qdot[3 * i: 3 * i + 3] = np.linalg.solve(J, [-0.2, 0.0, 0.0])
    x18, R, _, _ = fixed_estimator(qdot, steps=301)
    kin = leg_kinematics(q, qdot, params)
    _, v_enc = kinematic_estimates(kin, R, np.zeros(3), np.zeros((4, 3)), np.ones(4),
                                   params.foot_radius)
    assert v_enc == pytest.approx(R @ np.array([0.2, 0.0, 0.0])
                                  + rolling_velocities(kin, R, np.zeros(3),
                                                       params.foot_radius).mean(axis=0))
    assert x18[3:6] == pytest.approx(v_enc * (1 - (1 - K * DT) ** 301), rel=1e-6, abs=1e-9)
    # No foot in contact: pure integration of a gravity-compensated accelerometer.
    x18, _, _, _ = fixed_estimator(qdot, contact=(0, 0, 0, 0))
    assert x18[3:6] == pytest.approx(np.zeros(3), abs=1e-9)


def test_estimator_rejects_nan():
    est = StateEstimator()
    sim = Simulator(est)
    ctx = sim.get_mutable_context()
    est.GetInputPort("imu_orientation").FixValue(ctx, [1.0, 0, 0, 0])
    est.GetInputPort("imu_angular_velocity").FixValue(ctx, [np.nan, 0, 0])
    est.GetInputPort("imu_linear_acceleration").FixValue(ctx, [0, 0, 9.81])
    est.GetInputPort("joint_state").FixValue(ctx, np.zeros(24))
    with pytest.raises(ValueError, match="NaN"):
        sim.AdvanceTo(0.002)
    with pytest.raises(ValueError, match="k_velocity"):
        ComplementaryFilterConfig(k_velocity=[1.0, -1.0, 1.0])


def test_estimator_tracks_the_stand_up():
    """Closed loop (plant + stand controller), estimator open loop on noisy, biased
    sensors: Panther drops 5 cm and rises 6 cm; the estimate follows the true base."""
    params = PantherParams()
    scenario = PantherScenario(duration=1.5).validate()
    builder = DiagramBuilder()
    plant, _, model = plant_util.add_panther(builder, scenario.plant, params,
                                             scenario.terrain)
    q_crouch = crouch_joint_angles(params, scenario.crouch_leg_length)
    q_stand = crouch_joint_angles(params, params.nominal_height - params.foot_radius)
    add_stand_controller(builder, plant, model, JOINT_NAMES, scenario.stand, scenario.duration,
                         q_crouch, q_stand, standing_feedforward(params, q_crouch),
                         standing_feedforward(params, q_stand))
    sensors = builder.AddSystem(SensorModel(SensorConfig(seed=1)))
    est = builder.AddSystem(StateEstimator(params, StateEstimatorConfig(
        initial_position=[0.0, 0.0, 0.15])))
    truth = builder.AddSystem(GroundTruthState())
    builder.Connect(plant.get_state_output_port(model), sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(model),
                    sensors.GetInputPort("generalized_acceleration"))
    builder.Connect(plant.get_state_output_port(model), truth.GetInputPort("plant_state"))
    for name in ("imu_orientation", "imu_angular_velocity", "imu_linear_acceleration",
                 "joint_state"):
        builder.Connect(sensors.GetOutputPort(name), est.GetInputPort(name))
    est_log = plant_util.add_logger(builder, est.GetOutputPort("body_state"), 1e-3, "est")
    true_log = plant_util.add_logger(builder, truth.GetOutputPort("body_state"), 1e-3, "true")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetFreeBodyPose(plant_ctx, plant.GetBodyByName("base", model), RigidTransform(
        [0.0, 0.0, scenario.crouch_leg_length + params.foot_radius + scenario.drop_height]))
    for name, q in zip(JOINT_NAMES, q_crouch, strict=True):
        plant.GetJointByName(name, model).set_angle(plant_ctx, q)
    sim.AdvanceTo(scenario.duration)
    t = est_log.FindLog(ctx).sample_times()
    est_x = est_log.FindLog(ctx).data().T
    true_x = true_log.FindLog(ctx).data().T
    # Judge from 0.3 s (the drop has landed; the rise runs 0.3-1.3 s at up to 9 cm/s).
    n = min(len(t), len(true_x))
    held = t[:n] >= 0.3
    v_err = est_x[:n][held, 3:6] - true_x[:n][held, 3:6]
    rms = np.sqrt(np.mean(v_err**2, axis=0))
    z_err = np.abs(est_x[:n][held, 2] - true_x[:n][held, 2])
    rise = true_x[:n][held, 5].max()
    print(f"estimator on stand-up: velocity RMS error {rms} m/s, max height error "
          f"{z_err.max() * 1e3:.1f} mm, peak rise speed {rise:.3f} m/s")
    assert rise > 0.05  # the robot really rose
    assert np.all(rms < 0.02)
    # The height error of the drop (feet assumed on the ground while falling) decays at
    # K_p = 5 /s to the ~1.5 mm of the feet's contact compression.
    assert z_err.max() < 0.008
    assert z_err[t[:n][held] >= 0.8].max() < 0.003
    tilt_err = np.abs(est_x[:n][held, 6:15] - true_x[:n][held, 6:15]).max()
    assert tilt_err < 0.01
