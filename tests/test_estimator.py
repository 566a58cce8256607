"""The complementary filter (2.13), the estimator's update (leg kinematics of the stance
feet, touchdown latch, rolling feet) and the StateEstimator system: closed forms, a rigid
motion over planted and rolling feet, ports, and the estimate following the true base
while Panther stands up on the plant."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from panther_drake.estimation.complementary import (
    ComplementaryFilterConfig,
    body_state_from_plant_state,
    complementary_step,
    estimator_update,
)
from panther_drake.estimation.sensors import SensorConfig
from panther_drake.robots import kinematics
from panther_drake.robots.loading import load_panther, panther_model, state_layout
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import StandScenario
from panther_drake.sim.stand import add_stand_controller, crouch_joint_angles, standing_feedforward
from panther_drake.systems.leg_kinematics import LegKinematics
from panther_drake.systems.sensors import SensorModel
from panther_drake.systems.state_estimator import (
    GroundTruthState,
    StateEstimator,
    StateEstimatorConfig,
)

MODEL = panther_model()
DT = 1e-3
K = np.array([10.0, 10.0, 20.0])
KP = np.array([5.0, 5.0, 5.0])
G = np.array([0.0, 0.0, -9.81])
RADIUS = MODEL.foot_radius


def quaternion(R):
    return RotationMatrix(R).ToQuaternion().wxyz()


def kin84(q, qd):
    out = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, q, qd, out)
    return out


def imu_of(R, w_B, a_W=(0.0, 0.0, 0.0)):
    """An ideal IMU reading of a base with rotation R, body rate w_B, acceleration a_W."""
    return np.r_[quaternion(R), w_B, R.T @ (np.asarray(a_W) - G)]


def update(body, memory, imu, k, contact, ground=0.0, rolling=True, k_p=KP, k_v=K):
    return estimator_update(body, memory, imu, k, np.asarray(contact, dtype=float), k_p, k_v,
                            DT, ground, RADIUS, rolling)


# --- (2.13) --------------------------------------------------------------------------------


def test_filter_converges_to_the_kinematic_estimates_at_rates_k():
    """From rest with no acceleration: v_k = v_enc (1 - (1 - K_v dt)^k) (2.13); with the
    velocity held at zero, p_k = p_enc (1 - (1 - K_p dt)^k)."""
    v_enc = np.array([0.3, -0.1, 0.05])
    p_enc = np.array([0.2, -0.4, 0.19])
    p, v = np.zeros(3), np.zeros(3)
    for k in range(1, 301):
        p, v = complementary_step(p, v, np.zeros(3), p_enc, v_enc, True, KP, K, DT)
        if k in (1, 50, 300):
            np.testing.assert_allclose(v, v_enc * (1 - (1 - K * DT) ** k), rtol=1e-12)
    p = np.zeros(3)
    for k in range(1, 301):
        p, _ = complementary_step(p, np.zeros(3), np.zeros(3), p_enc, v_enc, True, KP, K, DT)
        if k in (1, 50, 300):
            np.testing.assert_allclose(p, p_enc * (1 - (1 - KP * DT) ** k), rtol=1e-12)


def test_filter_integrates_the_accelerometer_and_a_bias_costs_b_over_k():
    # Pure integration without contact: the kinematic estimates are ignored.
    p, v = complementary_step(np.zeros(3), np.ones(3), np.array([1.0, 0, 0]),
                              np.full(3, 9.0), np.full(3, 9.0), False, KP, K, DT)
    np.testing.assert_allclose(v, [1.001, 1.0, 1.0], rtol=1e-15)
    np.testing.assert_allclose(p, np.full(3, DT), rtol=1e-15)
    # A biased accelerometer at rest: steady-state velocity error b / K.
    b = np.array([0.05, -0.05, 0.1])
    p, v = np.zeros(3), np.zeros(3)
    for _ in range(3000):
        p, v = complementary_step(p, v, b, np.zeros(3), np.zeros(3), True, KP, K, DT)
    np.testing.assert_allclose(v, b / K, rtol=1e-9)
    # ... which the position loop turns into a position error v / K_p.
    np.testing.assert_allclose(p, b / K / KP, rtol=1e-3)


# --- the update: leg kinematics of the stance feet ----------------------------------------


MOTION = {"R": RotationMatrix(RollPitchYaw(0.1, -0.05, 0.3)).matrix(),
          "p": np.array([0.2, 0.1, 0.19]), "v": np.array([0.3, -0.2, 0.05]),
          "w_B": np.array([0.2, 0.1, -0.3])}
Q = MODEL.nominal_joint_angles + np.tile([0.05, -0.1, 0.2], 4)


def rates_keeping_the_feet(R, v, w_B, rolling):
    """Joint rates (12) for which every foot centre moves in W as the rigid motion ``(v,
    w_B)`` over feet planted (still) or rolling without slip (``r w_WS x e_z``): per leg a
    linear system, built from the kinematics' response to unit joint rates."""
    qd = np.zeros(12)
    for i in range(4):
        b = _foot_slip(R, v, w_B, rolling, i, np.zeros(3))
        A = np.column_stack([_foot_slip(R, v, w_B, rolling, i, e) - b for e in np.eye(3)])
        qd[3 * i: 3 * i + 3] = np.linalg.solve(A, -b)
    return qd


def _foot_slip(R, v, w_B, rolling, i, qd_leg):
    """Foot ``i``'s centre velocity in W with its leg's joint rates ``qd_leg``, less the
    velocity it must have (zero, or the rolling ``r w_WS x e_z``): affine in ``qd_leg``."""
    rates = np.zeros(12)
    rates[3 * i: 3 * i + 3] = qd_leg
    k = kinematics.unpack_kinematics(kin84(Q, rates))
    v_F = v + R @ (np.cross(w_B, k["p_BF"][i]) + k["v_BF"][i])
    if rolling:
        v_F = v_F - RADIUS * np.cross(R @ (w_B + k["w_BS"][i]), [0.0, 0.0, 1.0])
    return v_F


def initialized_memory(feet_W, contact):
    return np.r_[np.asarray(feet_W).ravel(), np.asarray(contact, dtype=float), 1.0]


@pytest.mark.parametrize("rolling", [False, True])
def test_leg_kinematics_recover_a_rigid_motion(rolling):
    """A body in rigid motion over feet that stay put (or roll without slip): the stance
    feet's leg kinematics recover its position and velocity, so the filter, started on the
    truth, stays on it (p + v dt, v); the accelerometer reads the motion's acceleration
    (zero here)."""
    R, p, v, w_B = MOTION["R"], MOTION["p"], MOTION["v"], MOTION["w_B"]
    qd = rates_keeping_the_feet(R, v, w_B, rolling)
    k = kin84(Q, qd)
    feet_W = p + kinematics.unpack_kinematics(k)["p_BF"] @ R.T
    body = np.r_[p, v, R.flatten(order="F"), w_B]
    contact = [1.0, 1.0, 1.0, 1.0]
    out, memory = update(body, initialized_memory(feet_W, contact), imu_of(R, w_B), k,
                         contact, rolling=rolling)
    np.testing.assert_allclose(out[:3], p + v * DT, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out[3:6], v, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out[6:15], R.flatten(order="F"), atol=1e-15)
    np.testing.assert_array_equal(out[15:], w_B)
    # Two legs are enough: the estimate averages the legs in contact.
    out2, _ = update(body, initialized_memory(feet_W, [1, 0, 0, 1]), imu_of(R, w_B), k,
                     [1, 0, 0, 1], rolling=rolling)
    np.testing.assert_allclose(out2[:6], out[:6], rtol=1e-12, atol=1e-15)
    # Rolling feet move with their centres' velocity; with rolling_feet=False they stay.
    moved = memory[:12].reshape(4, 3) - feet_W
    if rolling:
        assert np.abs(moved[:, :2]).max() > 1e-6 and np.all(moved[:, 2] == 0.0)
    else:
        assert np.all(moved == 0.0)


def test_ignoring_the_rolling_reads_the_speed_off_by_the_mean_rolling_velocity():
    R, p, v, w_B = MOTION["R"], MOTION["p"], MOTION["v"], MOTION["w_B"]
    qd = rates_keeping_the_feet(R, v, w_B, rolling=True)
    k = kin84(Q, qd)
    kin = kinematics.unpack_kinematics(k)
    feet_W = p + kin["p_BF"] @ R.T
    rolling = np.array([RADIUS * np.cross(R @ (w_B + kin["w_BS"][i]), [0, 0, 1.0])
                        for i in range(4)])
    assert np.abs(rolling[:, :2]).max() > 0.005
    body = np.r_[p, v, R.flatten(order="F"), w_B]
    k_v = np.full(3, 1.0 / DT)  # one step of (2.13) lands on v_enc
    out, _ = update(body, initialized_memory(feet_W, np.ones(4)), imu_of(R, w_B), k, np.ones(4),
                    rolling=False, k_v=k_v)
    np.testing.assert_allclose(out[3:6], v - rolling.mean(axis=0), rtol=1e-10, atol=1e-14)


def test_touchdown_latches_the_foot_and_the_first_update_finds_the_height():
    R = RotationMatrix(RollPitchYaw(0.05, 0.1, -0.4)).matrix()
    k = kin84(Q, np.zeros(12))
    p_BF = kinematics.unpack_kinematics(k)["p_BF"]
    body = np.r_[0.5, -0.5, 0.3, np.zeros(3), R.flatten(order="F"), np.zeros(3)]
    imu = imu_of(R, np.zeros(3))
    # First update, FL and HR in contact, ground pinned at 0.02 m: the height is the one
    # that puts those feet's centres one radius above the ground.
    out, memory = update(body, np.zeros(17), imu, k, [1, 0, 0, 1], ground=0.02)
    z = np.mean([0.02 + RADIUS - (R @ p_BF[i])[2] for i in (0, 3)])
    assert out[2] == pytest.approx(z, abs=1e-14)
    np.testing.assert_allclose(out[:2], [0.5, -0.5], atol=1e-15)
    feet = memory[:12].reshape(4, 3)
    for i in (0, 3):
        np.testing.assert_allclose(feet[i, :2], (body[:3] + R @ p_BF[i])[:2], atol=1e-15)
        assert feet[i, 2] == pytest.approx(0.02 + RADIUS, abs=1e-15)
    np.testing.assert_array_equal(feet[[1, 2]], 0.0)  # in the air: nothing latched
    np.testing.assert_array_equal(memory[12:], [1, 0, 0, 1, 1])
    # FR touches down later: latched where the estimate puts it; the others keep theirs.
    _, memory2 = update(out, memory, imu, k, [1, 1, 0, 1], ground=0.02)
    feet2 = memory2[:12].reshape(4, 3)
    np.testing.assert_allclose(feet2[1, :2], (out[:3] + R @ p_BF[1])[:2], atol=1e-15)
    np.testing.assert_array_equal(feet2[[0, 3]], feet[[0, 3]])  # no rolling: at rest
    # Not pinned (NaN): no height from the legs, the foot latched at the estimate's height.
    out3, memory3 = update(body, np.zeros(17), imu, k, [1, 0, 0, 0], ground=np.nan)
    assert out3[2] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(memory3[:3], body[:3] + R @ p_BF[0], atol=1e-15)


def test_without_contact_only_the_accelerometer_integrates():
    R = RotationMatrix(RollPitchYaw(0.2, 0.0, 1.0)).matrix()
    a_W = np.array([1.0, -2.0, 0.5])
    body = np.r_[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, R.flatten(order="F"), np.zeros(3)]
    k = kin84(Q, np.ones(12))
    out, memory = update(body, initialized_memory(np.ones((4, 3)), np.zeros(4)),
                         imu_of(R, np.zeros(3), a_W), k, np.zeros(4))
    np.testing.assert_allclose(out[:3], body[:3] + body[3:6] * DT, rtol=1e-14)
    np.testing.assert_allclose(out[3:6], body[3:6] + a_W * DT, rtol=1e-13)
    np.testing.assert_array_equal(memory[:12], 1.0)


def test_update_rejects_nan_and_a_zero_quaternion():
    body, memory = np.zeros(18), np.zeros(17)
    k = kin84(Q, np.zeros(12))
    imu = imu_of(np.eye(3), np.zeros(3))
    bad = imu.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="state estimator: an input contains NaN"):
        update(body, memory, bad, k, np.ones(4))
    with pytest.raises(ValueError, match="not a quaternion"):
        update(body, memory, np.r_[np.zeros(4), imu[4:]], k, np.ones(4))


# --- the plant's state, the system ---------------------------------------------------------


def test_body_state_from_plant_state_matches_drake():
    plant = MultibodyPlant(0.0)
    model = load_panther(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    base = plant.GetBodyByName("base", model)
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 2.0), [0.1, 0.2, 0.3])
    plant.SetFreeBodyPose(ctx, base, X)
    w_W, v_W = np.array([0.5, -1.0, 2.0]), np.array([0.1, 0.2, -0.3])
    plant.SetFreeBodySpatialVelocity(ctx, base, SpatialVelocity(w=w_W, v=v_W))
    layout = state_layout(plant, model, MODEL.joint_names)
    x = np.r_[plant.GetPositions(ctx, model), plant.GetVelocities(ctx, model)]
    x18 = body_state_from_plant_state(x[layout.base_q], x[layout.nq + layout.base_v])
    R = X.rotation().matrix()
    np.testing.assert_allclose(x18[:3], [0.1, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(x18[3:6], v_W, atol=1e-15)
    np.testing.assert_allclose(x18[6:15], R.flatten(order="F"), atol=1e-15)  # vec
    np.testing.assert_allclose(R @ x18[15:], base.EvalSpatialVelocityInWorld(ctx).rotational(),
                               atol=1e-14)
    with pytest.raises(ValueError, match="7 \\+ 6 finite"):
        body_state_from_plant_state(np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="finite"):
        body_state_from_plant_state(np.r_[1.0, np.zeros(5), np.nan], np.zeros(6))
    truth = GroundTruthState(layout)
    assert truth.HasDirectFeedthrough(0, 0)
    tctx = truth.CreateDefaultContext()
    truth.GetInputPort("plant_state").FixValue(tctx, x)
    np.testing.assert_array_equal(truth.GetOutputPort("body_state").Eval(tctx), x18)


def test_estimator_ports_and_no_direct_feedthrough():
    est = StateEstimator(MODEL)
    sizes = {est.get_input_port(i).get_name(): est.get_input_port(i).size()
             for i in range(est.num_input_ports())}
    assert sizes == {"imu": 10, "leg_kinematics": 84, "contact_state": 4}
    assert est.num_output_ports() == 1 and est.GetOutputPort("body_state").size() == 18
    for i in range(est.num_input_ports()):
        assert not est.HasDirectFeedthrough(i, 0)  # latched output


def fixed_estimator(qd, contact=None, steps=300):
    """The estimator on fixed inputs (a still, tilted, gravity-compensated IMU; the
    nominal stance with joint rates ``qd``) after ``steps`` updates."""
    est = StateEstimator(MODEL, StateEstimatorConfig(initial_position=[0.5, -0.5, 0.3]))
    sim = Simulator(est)
    ctx = sim.get_mutable_context()
    R = RotationMatrix(RollPitchYaw(0.0, 0.05, 0.4)).matrix()
    est.GetInputPort("imu").FixValue(ctx, imu_of(R, np.zeros(3)))
    est.GetInputPort("leg_kinematics").FixValue(ctx, kin84(MODEL.nominal_joint_angles, qd))
    if contact is not None:
        est.GetInputPort("contact_state").FixValue(ctx, np.asarray(contact, dtype=float))
    sim.AdvanceTo((steps - 0.5) * DT)
    return est.GetOutputPort("body_state").Eval(ctx), R


def test_estimator_on_fixed_inputs():
    x18, R = fixed_estimator(np.zeros(12))  # contact_state not connected: all in contact
    p_BF = kinematics.foot_positions(MODEL.legs, MODEL.nominal_joint_angles)
    # Height from the legs on flat ground (ground_height = 0): feet at z = foot radius.
    assert x18[2] == pytest.approx(np.mean(RADIUS - (p_BF @ R.T)[:, 2]), abs=1e-12)
    np.testing.assert_allclose(x18[:2], [0.5, -0.5], atol=1e-12)  # from initial_position
    np.testing.assert_allclose(x18[3:6], 0.0, atol=1e-12)
    np.testing.assert_allclose(x18[6:15], R.flatten(order="F"), atol=1e-15)
    np.testing.assert_array_equal(x18[15:], 0.0)
    # Feet moving backward at 0.2 m/s in B: the filter converges at the rate of (2.13) to
    # v_enc = R [0.2, 0, 0] plus the rolling of the turning shanks.
    J = kinematics.compute_leg_kinematics(MODEL.legs, MODEL.nominal_joint_angles)["J"]
    qd = np.concatenate([np.linalg.solve(J[i], [-0.2, 0.0, 0.0]) for i in range(4)])
    x18, R = fixed_estimator(qd, steps=301)
    w_BS = kinematics.unpack_kinematics(kin84(MODEL.nominal_joint_angles, qd))["w_BS"]
    rolling = np.mean([RADIUS * np.cross(R @ w, [0.0, 0.0, 1.0]) for w in w_BS], axis=0)
    v_enc = R @ np.array([0.2, 0.0, 0.0]) + rolling
    np.testing.assert_allclose(x18[3:6], v_enc * (1 - (1 - K * DT) ** 301), rtol=1e-9,
                               atol=1e-12)
    # No foot in contact: pure integration of a gravity-compensated accelerometer.
    x18, _ = fixed_estimator(qd, contact=np.zeros(4))
    np.testing.assert_allclose(x18[:3], [0.5, -0.5, 0.3], atol=1e-12)
    np.testing.assert_allclose(x18[3:6], 0.0, atol=1e-12)


def test_estimator_rejects_nan_and_bad_configs():
    est = StateEstimator(MODEL)
    sim = Simulator(est)
    ctx = sim.get_mutable_context()
    est.GetInputPort("imu").FixValue(ctx, [1.0, 0, 0, 0, np.nan, 0, 0, 0, 0, 9.81])
    est.GetInputPort("leg_kinematics").FixValue(ctx, kin84(Q, np.zeros(12)))
    with pytest.raises(ValueError, match="state estimator: an input contains NaN"):
        sim.AdvanceTo(0.002)
    with pytest.raises(ValueError, match="k_velocity"):
        ComplementaryFilterConfig(k_velocity=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="k_position"):
        ComplementaryFilterConfig(k_position=[1.0, 1.0])
    with pytest.raises(ValueError, match="ground_height"):
        ComplementaryFilterConfig(ground_height=np.inf)
    with pytest.raises(ValueError, match="rate"):
        StateEstimatorConfig(rate=0.0)
    with pytest.raises(ValueError, match="initial_position"):
        StateEstimatorConfig(initial_position=[0.0, np.nan, 0.2])


def test_estimator_tracks_the_stand_up():
    """Closed loop (plant + stand controller), estimator open loop on noisy, biased
    sensors: Panther drops 5 cm and rises 6 cm; the estimate follows the true base."""
    scenario = StandScenario(duration=1.5).validate()
    builder = DiagramBuilder()
    plant, _, model = plant_util.add_quadruped(builder, scenario.plant, MODEL)
    hip_z = float(MODEL.hip_positions_B[0, 2])
    q_crouch = crouch_joint_angles(MODEL, scenario.crouch_leg_length)
    q_stand = crouch_joint_angles(MODEL, MODEL.nominal_height + hip_z - RADIUS)
    add_stand_controller(builder, plant, model, MODEL.joint_names, scenario.stand,
                         scenario.duration, q_crouch, q_stand,
                         standing_feedforward(MODEL, q_crouch),
                         standing_feedforward(MODEL, q_stand))
    layout = state_layout(plant, model, MODEL.joint_names)
    sensors = builder.AddSystem(SensorModel(layout, SensorConfig(seed=1)))
    legs = builder.AddSystem(LegKinematics(MODEL))
    est = builder.AddSystem(StateEstimator(MODEL, StateEstimatorConfig(
        initial_position=[0.0, 0.0, 0.15])))
    truth = builder.AddSystem(GroundTruthState(layout))
    builder.Connect(plant.get_state_output_port(model), sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(model),
                    sensors.GetInputPort("generalized_acceleration"))
    builder.Connect(plant.get_state_output_port(model), truth.GetInputPort("plant_state"))
    builder.Connect(sensors.GetOutputPort("imu"), est.GetInputPort("imu"))
    builder.Connect(sensors.GetOutputPort("joint_state"), legs.get_input_port())
    builder.Connect(legs.get_output_port(), est.GetInputPort("leg_kinematics"))
    est_log = plant_util.add_logger(builder, est.GetOutputPort("body_state"), 1e-3, "est")
    true_log = plant_util.add_logger(builder, truth.GetOutputPort("body_state"), 1e-3, "true")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetFreeBodyPose(plant_ctx, plant.GetBodyByName("base", model), RigidTransform(
        [0.0, 0.0, scenario.crouch_leg_length - hip_z + RADIUS + scenario.drop_height]))
    for name, q in zip(MODEL.joint_names, q_crouch, strict=True):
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
