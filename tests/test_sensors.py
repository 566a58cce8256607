"""The sensors: the counter-based noise (statistics, independence, determinism), the IMU
and encoder measurements against a floating Panther's MultibodyPlant, seeded noise and
bias, and the SensorModel system (ports, sample-and-hold at its rate, errors)."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from panther_drake.estimation.sensors import (
    ENCODER_STREAM,
    IMU_STREAM,
    AttitudeFilterConfig,
    SensorConfig,
    encoder_measurement,
    imu_measurement,
    sample_sensors,
    standard_normal,
)
from panther_drake.robots.loading import load_panther, panther_model, state_layout
from panther_drake.systems.sensors import IMU_ACCEL, IMU_GYRO, IMU_QUATERNION, SensorModel

MODEL = panther_model()
RPY = RollPitchYaw(0.2, -0.3, 1.0)
R = RotationMatrix(RPY).matrix()


@pytest.fixture(scope="module")
def floating():
    """A continuous floating Panther, posed and moving: ``(plant, model, context, layout,
    x, vdot)`` with ``x`` the model's state and ``vdot`` its forward-dynamics
    accelerations (no contact, no actuation)."""
    plant = MultibodyPlant(0.0)
    model = load_panther(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    layout = state_layout(plant, model, MODEL.joint_names)
    rng = np.random.default_rng(0)
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("base", model),
                          RigidTransform(RPY, [0.1, -0.2, 0.2]))
    for name, q in zip(MODEL.joint_names, MODEL.nominal_joint_angles
                       + rng.uniform(-0.3, 0.3, 12), strict=True):
        plant.GetJointByName(name, model).set_angle(ctx, q)
    v = rng.uniform(-3.0, 3.0, plant.num_velocities())
    plant.SetVelocities(ctx, model, v)
    plant.get_actuation_input_port(model).FixValue(ctx, np.zeros(12))
    x = np.r_[plant.GetPositions(ctx, model), plant.GetVelocities(ctx, model)]
    vdot = plant.EvalTimeDerivatives(ctx).get_vector().CopyToVector()[plant.num_positions():]
    return plant, model, ctx, layout, x, vdot


def test_standard_normal_statistics():
    """Mean 0, variance 1, the Gaussian's tails and kurtosis, from one stream's samples;
    the streams, the entries of a sample, consecutive samples and seeds uncorrelated; a
    pure function of its arguments."""
    n = 40000
    z = np.array([standard_normal(3, IMU_STREAM, k, 0) for k in range(n)])
    se = 1.0 / np.sqrt(n)
    assert abs(z.mean()) < 4 * se
    assert z.std() == pytest.approx(1.0, abs=4 * se * np.sqrt(2))
    assert np.mean(np.abs(z) > 1.96) == pytest.approx(0.05, abs=0.006)
    assert np.mean(z**4) == pytest.approx(3.0, abs=0.15)
    others = {
        "stream": [standard_normal(3, ENCODER_STREAM, k, 0) for k in range(n)],
        "entry": [standard_normal(3, IMU_STREAM, k, 1) for k in range(n)],
        "next sample": [standard_normal(3, IMU_STREAM, k + 1, 0) for k in range(n)],
        "seed": [standard_normal(4, IMU_STREAM, k, 0) for k in range(n)],
    }
    for name, w in others.items():
        assert abs(np.corrcoef(z, w)[0, 1]) < 4 * se, name
    # Pure: the same arguments give the same number, in any order of calls.
    assert standard_normal(3, IMU_STREAM, 17, 0) == z[17]
    assert np.array_equal(others["next sample"][:-1], z[1:])


def test_ideal_imu_and_encoders_are_the_plants_truth(floating):
    plant, model, ctx, layout, x, vdot = floating
    imu, enc = sample_sensors(x, vdot, layout, SensorConfig.ideal().noise(), 7)
    base = plant.GetBodyByName("base", model)
    R_WB = plant.EvalBodyPoseInWorld(ctx, base).rotation()
    q_imu = imu[IMU_QUATERNION]
    assert np.linalg.norm(q_imu) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(RotationMatrix(Quaternion(q_imu)).matrix(), R, atol=1e-14)
    np.testing.assert_allclose(R_WB.matrix(), R, atol=1e-14)
    V = plant.EvalBodySpatialVelocityInWorld(ctx, base)
    np.testing.assert_allclose(imu[IMU_GYRO], R.T @ V.rotational(), rtol=1e-13, atol=1e-14)
    # Accelerometer: the specific force R^T (a_WBo - g) of the base origin.
    A = plant.EvalBodySpatialAccelerationInWorld(ctx, base)
    np.testing.assert_allclose(imu[IMU_ACCEL], R.T @ (A.translational() - [0.0, 0.0, -9.81]),
                               rtol=1e-12, atol=1e-12)
    angles = [plant.GetJointByName(n, model).get_angle(ctx) for n in MODEL.joint_names]
    rates = [plant.GetJointByName(n, model).get_angular_rate(ctx) for n in MODEL.joint_names]
    np.testing.assert_array_equal(enc, np.r_[angles, rates])


def test_accelerometer_reads_zero_in_free_fall_and_g_at_rest(floating):
    """A robot at rest falling freely (no contact): every body falls at g, the specific
    force vanishes; held still it reads +g along the world's up."""
    plant, model, _, layout, _, _ = floating
    ctx = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("base", model),
                          RigidTransform(RPY, [0.0, 0.0, 0.5]))
    plant.get_actuation_input_port(model).FixValue(ctx, np.zeros(12))
    x = np.r_[plant.GetPositions(ctx, model), plant.GetVelocities(ctx, model)]
    vdot = plant.EvalTimeDerivatives(ctx).get_vector().CopyToVector()[plant.num_positions():]
    ideal = SensorConfig.ideal().noise()
    imu, _ = sample_sensors(x, vdot, layout, ideal, 0)
    np.testing.assert_allclose(imu[IMU_ACCEL], 0.0, atol=1e-12)
    imu, _ = sample_sensors(x, np.zeros(layout.nv), layout, ideal, 0)
    np.testing.assert_allclose(R @ imu[IMU_ACCEL], [0.0, 0.0, 9.81], atol=1e-13)


def test_noise_and_bias_have_the_configured_statistics(floating):
    _, _, _, layout, x, vdot = floating
    cfg = SensorConfig(seed=3)
    noise = cfg.noise()
    ideal, ideal_enc = sample_sensors(x, vdot, layout, SensorConfig.ideal().noise(), 0)
    n = 3000
    samples = [sample_sensors(x, vdot, layout, noise, k) for k in range(n)]
    imu = np.array([s[0] for s in samples])
    enc = np.array([s[1] for s in samples])
    again = np.array([sample_sensors(x, vdot, layout, noise, k)[0] for k in range(n)])
    assert np.array_equal(imu, again)  # a pure function of (seed, k)
    other = sample_sensors(x, vdot, layout, SensorConfig(seed=4).noise(), 0)[0]
    assert np.all(other[4:] != imu[0, 4:])
    gyro_err = imu[:, IMU_GYRO] - ideal[IMU_GYRO]
    acc_err = imu[:, IMU_ACCEL] - ideal[IMU_ACCEL]
    se = 1.0 / np.sqrt(n)
    np.testing.assert_allclose(gyro_err.mean(axis=0), cfg.gyro_bias, atol=4 * 0.005 * se)
    np.testing.assert_allclose(acc_err.mean(axis=0), cfg.accel_bias, atol=4 * 0.05 * se)
    np.testing.assert_allclose(gyro_err.std(axis=0), cfg.gyro_noise, rtol=0.1)
    np.testing.assert_allclose(acc_err.std(axis=0), cfg.accel_noise, rtol=0.1)
    # Orientation: a unit quaternion rotated by a rotation vector of std 0.002 per axis.
    quats = imu[:, IMU_QUATERNION]
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-14)
    q_true = ideal[IMU_QUATERNION]
    cos_half = np.abs(quats @ q_true)  # the relative rotation's angle from the dot product
    angles = 2.0 * np.arccos(np.minimum(cos_half, 1.0))
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(np.sqrt(3) * cfg.orientation_noise,
                                                        rel=0.1)
    # Encoders: unbiased, with the configured std on angles and rates.
    q_err, v_err = enc[:, :12] - ideal_enc[:12], enc[:, 12:] - ideal_enc[12:]
    assert abs(q_err.mean()) < 4 * cfg.encoder_noise * se / np.sqrt(12)
    assert q_err.std() == pytest.approx(cfg.encoder_noise, rel=0.05)
    assert v_err.std() == pytest.approx(cfg.encoder_velocity_noise, rel=0.05)
    # Errors of different channels are uncorrelated.
    assert abs(np.corrcoef(gyro_err[:, 0], acc_err[:, 0])[0, 1]) < 4 * se
    assert abs(np.corrcoef(q_err[:, 2], v_err[:, 2])[0, 1]) < 4 * se
    assert abs(np.corrcoef(acc_err[:, 1], v_err[:, 0])[0, 1]) < 4 * se


def test_one_sensors_noise_leaves_the_others():
    """Separate streams: turning the encoder noise off changes no IMU number; turning
    the IMU noise off changes no encoder number."""
    q, v = np.linspace(-1, 1, 12), np.linspace(2, -2, 12)
    quat, w, a = np.array([1.0, 0, 0, 0]), np.array([0.1, 0.2, 0.3]), np.zeros(3)
    base = SensorConfig(seed=5)
    quiet_enc = SensorConfig(seed=5, encoder_noise=0.0, encoder_velocity_noise=0.0)
    quiet_imu = SensorConfig(seed=5, accel_noise=0.0, gyro_noise=0.0, orientation_noise=0.0)
    for k in (0, 1, 999):
        imu1, imu2, enc1, enc2 = np.empty(10), np.empty(10), np.empty(24), np.empty(24)
        imu_measurement(quat, w, a, base.noise(), k, imu1)
        imu_measurement(quat, w, a, quiet_enc.noise(), k, imu2)
        assert np.array_equal(imu1, imu2)
        encoder_measurement(q, v, base.noise(), k, enc1)
        encoder_measurement(q, v, quiet_imu.noise(), k, enc2)
        assert np.array_equal(enc1, enc2)
        encoder_measurement(q, v, quiet_enc.noise(), k, enc2)
        np.testing.assert_array_equal(enc2, np.r_[q, v])


def test_ports_and_no_direct_feedthrough(floating):
    layout = floating[3]
    s = SensorModel(layout)
    sizes = {s.get_input_port(i).get_name(): s.get_input_port(i).size()
             for i in range(s.num_input_ports())}
    assert (layout.nq, layout.nv) == (19, 18)
    assert sizes == {"plant_state": 37, "generalized_acceleration": 18}
    outs = {s.get_output_port(i).get_name(): s.get_output_port(i).size()
            for i in range(s.num_output_ports())}
    assert outs == {"imu": 10, "joint_state": 24}
    for i in range(s.num_input_ports()):  # sampled and held: no direct feedthrough
        for j in range(s.num_output_ports()):
            assert not s.HasDirectFeedthrough(i, j)


def test_sample_and_hold_at_the_configured_rate(floating):
    _, _, _, layout, x, vdot = floating
    cfg = SensorConfig(rate=100.0, seed=2)
    s = SensorModel(layout, cfg)
    sim = Simulator(s)
    ctx = sim.get_mutable_context()
    s.GetInputPort("plant_state").FixValue(ctx, x)
    s.GetInputPort("generalized_acceleration").FixValue(ctx, vdot)
    sim.Initialize()  # sampled at initialization: never the placeholder default
    raw = sample_sensors(x, vdot, layout, cfg.noise(), 0)[0]
    held = s.GetOutputPort("imu").Eval(ctx)
    np.testing.assert_array_equal(held[4:], raw[4:])
    # The attitude filter starts at the true orientation.
    q_true = x[layout.base_q[:4]]
    np.testing.assert_allclose(held[IMU_QUATERNION], q_true / np.linalg.norm(q_true),
                               rtol=0, atol=1e-15)
    values = []
    for t in np.arange(1, 40) * 1e-3 + 5e-4:
        sim.AdvanceTo(t)
        values.append(s.GetOutputPort("imu").Eval(ctx).copy())
    values = np.array(values)
    changes = np.where(np.any(np.diff(values, axis=0) != 0, axis=1))[0]
    assert np.array_equal(changes, [8, 18, 28])  # new samples at 10, 20, 30 ms only
    # The sample at 30 ms is number 3 of the noise: k = round(t * rate).
    imu, enc = sample_sensors(x, vdot, layout, cfg.noise(), 3)
    np.testing.assert_array_equal(s.GetOutputPort("imu").Eval(ctx)[4:], imu[4:])
    np.testing.assert_array_equal(s.GetOutputPort("joint_state").Eval(ctx), enc)


@pytest.mark.parametrize("kwargs, message", [
    ({"rate": 0.0}, "rate"),
    ({"gyro_noise": -1.0}, "gyro_noise"),
    ({"encoder_noise": np.nan}, "encoder_noise"),
    ({"accel_bias": [0.0, 0.0]}, "accel_bias"),
    ({"gyro_bias": [0.0, np.inf, 0.0]}, "gyro_bias"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
])
def test_bad_config_raises(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SensorConfig(**kwargs)


def test_bad_state_raises(floating):
    _, _, _, layout, x, vdot = floating
    x = x.copy()
    x[3] = np.nan
    with pytest.raises(ValueError, match="sensors: the plant state or accelerations contain"):
        sample_sensors(x, vdot, layout, SensorConfig().noise(), 0)
    s = SensorModel(layout)
    ctx = s.CreateDefaultContext()
    s.GetInputPort("plant_state").FixValue(ctx, x)
    s.GetInputPort("generalized_acceleration").FixValue(ctx, vdot)
    with pytest.raises(ValueError, match="NaN"):
        Simulator(s, ctx).Initialize()


def _run_attitude_filter(gyro_bias, seconds, w_W=(0.0, 0.0, 0.0), config=None):
    """The IMU's attitude filter (its compiled kernel, stepped at 1 kHz) on a body that
    stands still or spins at the constant world rate ``w_W``, from a tilted start, with
    a biased and noisy gyro and a noisy accelerometer reading gravity: the true and the
    estimated orientations, per second."""
    from pydrake.math import RotationMatrix as Rm

    from panther_drake.estimation.sensors import ATTITUDE_INITIAL, attitude_update

    cfg = config or SensorConfig(gyro_bias=list(gyro_bias), seed=2)
    noise, gains, dt = cfg.noise(), cfg.attitude.gains(), 1.0 / cfg.rate
    R0 = RotationMatrix(RollPitchYaw(0.1, -0.05, 0.3))
    w_W = np.asarray(w_W, dtype=float)
    state = ATTITUDE_INITIAL.copy()
    imu = np.empty(10)
    true, est = [], []
    for k in range(int(seconds * cfg.rate) + 1):
        R_true = Rm(RollPitchYaw(0.0, 0.0, float(w_W[2]) * k * dt).ToRotationMatrix().matrix()
                    @ R0.matrix())
        imu_measurement(R_true.ToQuaternion().wxyz(), w_W, np.zeros(3), noise, k, imu)
        attitude_update(state, R_true.ToQuaternion().wxyz(), imu[IMU_GYRO], imu[IMU_ACCEL],
                        gains, dt, k)
        if k == 5:  # a sample taken again changes nothing
            again = state.copy()
            attitude_update(again, R_true.ToQuaternion().wxyz(), imu[IMU_GYRO],
                            imu[IMU_ACCEL], gains, dt, k)
            assert np.array_equal(again, state)
        if k % int(cfg.rate) == 0:
            true.append(R_true.matrix())
            est.append(RotationMatrix(Quaternion(state[0:4])).matrix())
    return np.array(true), np.array(est)


def test_a_gyro_bias_drifts_the_yaw_and_not_the_tilt():
    """The orientation the IMU reports integrates the biased gyro: the yaw (unobservable
    from gravity) drifts at the bias' z component, ``b_z t``; roll and pitch are pulled back
    by the accelerometer, their error bounded by ``b / k_p``, and removed by the optional
    integral term."""
    b = np.array([0.01, -0.01, 0.02])  # rad/s, 10x the default bias
    k_p = SensorConfig().attitude.k_p
    with_k_i = AttitudeFilterConfig(k_p=k_p, k_i=k_p**2 / 4)
    for w_W in ((0.0, 0.0, 0.0), (0.0, 0.0, 0.5)):  # standing, turning at 0.5 rad/s
        for attitude in (AttitudeFilterConfig(), with_k_i):
            cfg = SensorConfig(gyro_bias=list(b), seed=2, attitude=attitude)
            R_true, R_est = _run_attitude_filter(b, 40.0, w_W, cfg)
            err = np.einsum("nji,njk->nik", R_est, R_true)  # R_est^T R_true
            yaw_err = np.arctan2(err[:, 1, 0], err[:, 0, 0])  # true minus estimated yaw
            t = np.arange(len(R_true))
            # Estimated minus true yaw is +b_z t (the estimate turns with the bias).
            np.testing.assert_allclose(-yaw_err[10:], b[2] * t[10:], rtol=0.05)
            tilt_err = np.arccos(np.clip(np.einsum("ni,ni->n", R_est[:, 2], R_true[:, 2]),
                                         -1, 1))
            bound = np.linalg.norm(b[:2]) / k_p
            assert tilt_err.max() < 1.2 * bound, tilt_err.max()
            if attitude.k_i == 0.0:
                # The steady error |b_xy| / k_p; turning, the bias' direction turns in W
                # at w_z and the error is |b_xy| / |k_p + i w_z|.  The accelerometer's
                # bias (2.9 mrad of tilt) adds to it.
                steady = np.linalg.norm(b[:2]) / np.hypot(k_p, w_W[2])
                assert tilt_err[-1] == pytest.approx(steady, rel=0.15), tilt_err[-1]
            else:  # the integral learnt the gyro bias: left, the accelerometer's bias
                floor = np.linalg.norm(cfg.accel_bias[:2]) / 9.81
                assert tilt_err[-1] < floor + 0.05 * bound, (tilt_err[-1], floor)
    # Without the accelerometer's correction the tilt drifts with the bias too.
    open_loop = SensorConfig(gyro_bias=list(b), seed=2, attitude=AttitudeFilterConfig(k_p=0.0))
    R_true, R_est = _run_attitude_filter(b, 40.0, config=open_loop)
    tilt = np.arccos(np.clip(R_est[-1, 2] @ R_true[-1, 2], -1, 1))
    assert tilt == pytest.approx(40.0 * np.linalg.norm(b[:2]), rel=0.05)


def test_ideal_sensors_report_the_true_orientation_and_the_default_drifts(floating):
    """SensorModel held on a still, tilted body for 3 s: with the ideal config (no attitude
    filter) the ``imu`` quaternion is the plant's, bit for bit; with the default config it
    is the filter's, which started at the truth and whose heading has drifted by the
    default gyro bias' component along the vertical times ``t``, while the tilt stays
    within ``|b| / k_p``."""
    _, _, _, layout, x, _ = floating
    still = x.copy()
    still[layout.nq:] = 0.0
    q_true = still[layout.base_q[:4]]
    R_true = RotationMatrix(Quaternion(q_true / np.linalg.norm(q_true))).matrix()
    quats = {}
    for name, cfg in (("ideal", SensorConfig.ideal()), ("default", SensorConfig())):
        s = SensorModel(layout, cfg)
        sim = Simulator(s)
        ctx = sim.get_mutable_context()
        s.GetInputPort("plant_state").FixValue(ctx, still)
        s.GetInputPort("generalized_acceleration").FixValue(ctx, np.zeros(layout.nv))
        sim.AdvanceTo(3.0)
        quats[name] = s.GetOutputPort("imu").Eval(ctx)[IMU_QUATERNION]
    np.testing.assert_array_equal(quats["ideal"], q_true / np.linalg.norm(q_true))
    cfg = SensorConfig()
    R_est = RotationMatrix(Quaternion(quats["default"])).matrix()
    err = R_est @ R_true.T  # the estimate's error, in W
    yaw_drift = np.arctan2(err[1, 0], err[0, 0])  # about the world's vertical
    # Unobservable from gravity: the bias' component along the up direction (in B).
    b_up = np.dot(cfg.gyro_bias, R_true[2])
    assert yaw_drift == pytest.approx(b_up * 3.0, rel=0.1)
    tilt = np.arccos(np.clip(R_est[2] @ R_true[2], -1, 1))
    assert tilt < np.linalg.norm(cfg.gyro_bias) / cfg.attitude.k_p
