"""SensorModel: ports, the IMU and encoder maths, seeded noise and bias, sample-and-hold."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from panther_drake.systems.sensors import (
    SensorConfig,
    SensorModel,
    encoder_measurement,
    imu_measurement,
    quat_to_rotation,
)

RPY = RollPitchYaw(0.2, -0.3, 1.0)
R = RotationMatrix(RPY).matrix()


def plant_state(seed=0):
    rng = np.random.default_rng(seed)
    x = np.zeros(37)
    x[:4] = RotationMatrix(RPY).ToQuaternion().wxyz()
    x[4:7] = [0.1, -0.2, 0.2]
    x[7:19] = rng.uniform(-1, 1, 12)
    x[19:22] = [0.3, -0.1, 0.5]  # w_WB in W
    x[22:25] = [0.4, 0.0, -0.1]
    x[25:] = rng.uniform(-5, 5, 12)
    return x


def test_ports():
    s = SensorModel()
    assert [s.get_input_port(i).get_name() for i in range(2)] == [
        "plant_state", "generalized_acceleration"]
    sizes = {s.get_output_port(i).get_name(): s.get_output_port(i).size()
             for i in range(s.num_output_ports())}
    assert sizes == {"imu_orientation": 4, "imu_angular_velocity": 3,
                     "imu_linear_acceleration": 3, "joint_state": 24}
    for i in range(s.num_output_ports()):  # sampled and held: no direct feedthrough
        assert not s.HasDirectFeedthrough(0, i) and not s.HasDirectFeedthrough(1, i)


def test_ideal_imu_and_encoders_are_the_truth():
    x = plant_state()
    vdot = np.zeros(18)
    vdot[3:6] = [1.0, -2.0, 0.5]  # a_WBo in W
    m = imu_measurement(x, vdot, SensorConfig.ideal(), k=7)
    assert quat_to_rotation(m[:4]) == pytest.approx(R)
    assert m[4:7] == pytest.approx(R.T @ x[19:22])  # gyro: w_B = R^T w_W
    # Accelerometer: specific force R^T (a - g); at rest it reads +g along world up.
    assert m[7:10] == pytest.approx(R.T @ (vdot[3:6] - [0, 0, -9.81]))
    at_rest = imu_measurement(x, np.zeros(18), SensorConfig.ideal(), 0)
    assert R @ at_rest[7:10] == pytest.approx([0.0, 0.0, 9.81])
    enc = encoder_measurement(x, SensorConfig.ideal(), 3)
    assert enc == pytest.approx(np.r_[x[7:19], x[25:]])


def test_noise_is_seeded_with_configured_statistics():
    x = plant_state()
    cfg = SensorConfig(seed=3)
    samples = np.array([imu_measurement(x, np.zeros(18), cfg, k) for k in range(3000)])
    again = np.array([imu_measurement(x, np.zeros(18), cfg, k) for k in range(3000)])
    assert np.array_equal(samples, again)  # a pure function of (seed, k)
    other = imu_measurement(x, np.zeros(18), SensorConfig(seed=4), 0)
    assert not np.allclose(other, samples[0])
    ideal = imu_measurement(x, np.zeros(18), SensorConfig.ideal(), 0)
    gyro_err = samples[:, 4:7] - ideal[4:7]
    acc_err = samples[:, 7:10] - ideal[7:10]
    assert gyro_err.mean(axis=0) == pytest.approx(cfg.gyro_bias, abs=4 * 0.005 / np.sqrt(3000))
    assert acc_err.mean(axis=0) == pytest.approx(cfg.accel_bias, abs=4 * 0.05 / np.sqrt(3000))
    assert gyro_err.std(axis=0) == pytest.approx(np.full(3, cfg.gyro_noise), rel=0.1)
    assert acc_err.std(axis=0) == pytest.approx(np.full(3, cfg.accel_noise), rel=0.1)
    angles = [np.linalg.norm(RotationMatrix(quat_to_rotation(q).T @ R).ToAngleAxis().angle())
              for q in samples[:200, :4]]
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(
        np.sqrt(3) * cfg.orientation_noise, rel=0.2)
    enc = np.array([encoder_measurement(x, cfg, k) for k in range(2000)])
    assert (enc[:, 12:] - x[25:]).std() == pytest.approx(cfg.encoder_velocity_noise, rel=0.1)


def test_sample_and_hold_at_the_imu_rate():
    cfg = SensorConfig(imu_rate=100.0, encoder_rate=1000.0)
    s = SensorModel(cfg)
    sim = Simulator(s)
    ctx = sim.get_mutable_context()
    s.GetInputPort("plant_state").FixValue(ctx, plant_state())
    s.GetInputPort("generalized_acceleration").FixValue(ctx, np.zeros(18))
    sim.Initialize()  # sampled at initialization: never the placeholder default
    gyro0 = s.GetOutputPort("imu_angular_velocity").Eval(ctx).copy()
    assert gyro0 == pytest.approx(R.T @ plant_state()[19:22], abs=0.05)
    values = []
    for t in np.arange(1, 40) * 1e-3 + 5e-4:
        sim.AdvanceTo(t)
        values.append(s.GetOutputPort("imu_angular_velocity").Eval(ctx).copy())
    values = np.array(values)
    changes = np.where(np.any(np.diff(values, axis=0) != 0, axis=1))[0]
    assert np.array_equal(changes, [8, 18, 28])  # new samples at 10, 20, 30 ms only
    enc = s.GetOutputPort("joint_state").Eval(ctx)
    assert enc[:12] == pytest.approx(plant_state()[7:19], abs=1e-3)


@pytest.mark.parametrize("kwargs, message", [
    ({"imu_rate": 0.0}, "imu_rate"),
    ({"gyro_noise": -1.0}, "gyro_noise"),
    ({"accel_bias": [0.0, 0.0]}, "accel_bias"),
])
def test_bad_config_raises(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SensorConfig(**kwargs)


def test_bad_state_raises():
    x = plant_state()
    x[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        imu_measurement(x, np.zeros(18), SensorConfig(), 0)
    with pytest.raises(ValueError, match="37"):
        encoder_measurement(np.zeros(30), SensorConfig(), 0)
