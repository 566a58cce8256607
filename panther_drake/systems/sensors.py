"""SensorModel: Panther's IMU (accelerometer, gyro, orientation) and joint encoders.

What the controllers see (Fig. 3.7): sampled, noisy, biased measurements of the plant,
held between samples.  The IMU sits at the body frame's origin B with B's axes.
"""


import functools
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.control.leg_kinematics import cross

GRAVITY_W = np.array([0.0, 0.0, -9.81])  # m/s^2

#: Layout of the plant's model state (Drake's floating base first): q = [quat wxyz (4),
#: p_WB (3), joints (12)], v = [w_WB in W (3), v_WB in W (3), joint rates (12)].
NQ, NV = 19, 18


@dataclass
class SensorConfig:
    """Rates, noise and bias of the sensors (SI units).  The thesis gives the rates only.

    Attributes:
        imu_rate: IMU sample rate (Hz), 1 kHz (Section 3.4.2).
        encoder_rate: encoder sample rate (Hz): the hardware samples at 4 kHz
            (Section 3.4.2); chosen 1 kHz by default because the plant steps at 1 kHz and
            faster samples of it repeat the same value.
        accel_noise, gyro_noise: white-noise standard deviations per sample (m/s^2,
            rad/s): chosen 0.05 and 0.005, a MEMS IMU of the thesis' class (the VN-100
            datasheet class: ~0.14 mg/sqrt(Hz), 0.0035 deg/s/sqrt(Hz) at 1 kHz, rounded up).
        orientation_noise: rotation-vector noise std of the IMU's orientation (rad):
            chosen 0.002.
        accel_bias, gyro_bias: constant biases (B frame) (m/s^2, rad/s): chosen 0.02 and
            0.001 per axis.
        encoder_noise, encoder_velocity_noise: joint angle and rate noise std (rad,
            rad/s): chosen 1e-4 (about one count of a 14-bit encoder after the 23.36:1
            gearbox would be finer; 1e-4 is conservative) and 0.02 (a differentiated and
            filtered encoder).
        seed: seed of the noise; the noise of sample ``k`` is a pure function of
            ``(seed, k)``, so runs are deterministic and no generator is kept in memory.
    """

    imu_rate: float = 1000.0  # Section 3.4.2
    encoder_rate: float = 1000.0  # chosen (see docstring)
    accel_noise: float = 0.05  # chosen
    gyro_noise: float = 0.005  # chosen
    orientation_noise: float = 0.002  # chosen
    accel_bias: list[float] = field(default_factory=lambda: [0.02, -0.02, 0.02])  # chosen
    gyro_bias: list[float] = field(default_factory=lambda: [0.001, -0.001, 0.001])  # chosen
    encoder_noise: float = 1e-4  # chosen
    encoder_velocity_noise: float = 0.02  # chosen
    seed: int = 0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "SensorConfig":
        for name in ("imu_rate", "encoder_rate"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"SensorConfig.{name} must be positive (Hz), got {value}")
        for name in ("accel_noise", "gyro_noise", "orientation_noise", "encoder_noise",
                     "encoder_velocity_noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorConfig.{name} must be >= 0, got {value}")
        for name in ("accel_bias", "gyro_bias"):
            b = np.asarray(getattr(self, name), dtype=float)
            if b.shape != (3,) or not np.isfinite(b).all():
                raise ValueError(f"SensorConfig.{name} must be 3 finite numbers, got {b}")
        return self

    @staticmethod
    def ideal() -> "SensorConfig":
        """No noise, no bias."""
        return SensorConfig(accel_noise=0.0, gyro_noise=0.0, orientation_noise=0.0,
                            accel_bias=[0.0] * 3, gyro_bias=[0.0] * 3, encoder_noise=0.0,
                            encoder_velocity_noise=0.0)


_NOISE_BLOCK = 1024  # samples per generated block of noise


@functools.lru_cache(maxsize=8)
def _noise_block(seed: int, stream: int, block: int, width: int) -> np.ndarray:
    noise = np.random.default_rng([seed, stream, block]).standard_normal((_NOISE_BLOCK, width))
    noise.flags.writeable = False
    return noise


def standard_noise(seed: int, stream: int, k: int, width: int) -> np.ndarray:
    """Standard normal noise (width) of sample ``k`` of ``stream``: a pure function of
    ``(seed, stream, k)``.  Drawn by blocks of 1024 samples, memoized (the cache changes
    only the speed, never a value)."""
    if k < 0:
        raise ValueError(f"sample index must be >= 0, got {k}")
    return _noise_block(int(seed), int(stream), k // _NOISE_BLOCK, width)[k % _NOISE_BLOCK]


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """``R`` (3x3) of the unit quaternion ``q`` (wxyz)."""
    w, x, y, z = np.asarray(q, dtype=float).tolist()  # Python floats: faster than numpy's
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b`` of quaternions (wxyz)."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + cross(av, bv)])


def _exp_quat(xi: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz) of the rotation vector ``xi`` (rad)."""
    theta = float(np.linalg.norm(xi))
    if theta < 1e-12:
        return np.array([1.0, 0.5 * xi[0], 0.5 * xi[1], 0.5 * xi[2]])
    axis = xi / theta
    return np.concatenate([[np.cos(theta / 2)], np.sin(theta / 2) * axis])


def imu_measurement(x: np.ndarray, vdot: np.ndarray, config: SensorConfig,
                    k: int) -> np.ndarray:
    """The IMU reading (10) at sample ``k`` from the plant's model state ``x`` (37) and
    generalized accelerations ``vdot`` (18): ``[quat_WB (wxyz, 4), w_B (3, rad/s),
    f_B (3, m/s^2)]``.

    ``w_B = R^T w_W`` (Drake's floating base uses the world angular velocity), the
    accelerometer measures the specific force ``f_B = R^T (a_WBo - g_W)``; both with bias
    and white noise.  The orientation is ``R_WB exp(hat(n))`` with noise ``n``.

    Scalar arithmetic (``math``) throughout: at 1 kHz numpy's per-call overhead on
    3-vectors would dominate (the same formulas as :func:`quat_to_rotation`,
    :func:`_exp_quat` and :func:`quat_multiply`).
    """
    x = np.asarray(x, dtype=float)
    vdot = np.asarray(vdot, dtype=float)
    if x.shape != (NQ + NV,) or vdot.shape != (NV,):
        raise ValueError(f"imu_measurement: need state (37) and accelerations (18), got "
                         f"{x.shape}, {vdot.shape}")
    if not (np.isfinite(x).all() and np.isfinite(vdot).all()):
        raise ValueError("imu_measurement: plant state or accelerations contain NaN/inf")
    qw, qx, qy, qz = x[:4].tolist()
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
    # R^T of quat_to_rotation, row by row (columns of R).
    r00, r10, r20 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)
    r01, r11, r21 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)
    r02, r12, r22 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    wx, wy, wz = x[NQ: NQ + 3].tolist()
    ax, ay, az = vdot[3:6].tolist()
    ax, ay, az = ax - GRAVITY_W[0], ay - GRAVITY_W[1], az - GRAVITY_W[2]
    n = standard_noise(config.seed, 0, k, 9).tolist()
    gb, ab = config.gyro_bias, config.accel_bias
    gn, an = config.gyro_noise, config.accel_noise
    out = np.empty(10)
    out[4] = (r00 * wx + r10 * wy + r20 * wz) + gb[0] + gn * n[0]
    out[5] = (r01 * wx + r11 * wy + r21 * wz) + gb[1] + gn * n[1]
    out[6] = (r02 * wx + r12 * wy + r22 * wz) + gb[2] + gn * n[2]
    out[7] = (r00 * ax + r10 * ay + r20 * az) + ab[0] + an * n[3]
    out[8] = (r01 * ax + r11 * ay + r21 * az) + ab[1] + an * n[4]
    out[9] = (r02 * ax + r12 * ay + r22 * az) + ab[2] + an * n[5]
    if config.orientation_noise > 0.0:
        on = config.orientation_noise
        xi0, xi1, xi2 = on * n[6], on * n[7], on * n[8]
        theta = math.sqrt(xi0 * xi0 + xi1 * xi1 + xi2 * xi2)
        if theta < 1e-12:
            bw, bx, by, bz = 1.0, 0.5 * xi0, 0.5 * xi1, 0.5 * xi2
        else:
            sh = math.sin(theta / 2)
            bw, bx, by, bz = (math.cos(theta / 2), sh * (xi0 / theta), sh * (xi1 / theta),
                              sh * (xi2 / theta))
        bn = math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
        bw, bx, by, bz = bw / bn, bx / bn, by / bn, bz / bn
        # Hamilton product (qw, qv) (bw, bv).
        qw, qx, qy, qz = (qw * bw - (qx * bx + qy * by + qz * bz),
                          qw * bx + bw * qx + (qy * bz - qz * by),
                          qw * by + bw * qy + (qz * bx - qx * bz),
                          qw * bz + bw * qz + (qx * by - qy * bx))
    out[0], out[1], out[2], out[3] = qw, qx, qy, qz
    return out


def encoder_measurement(x: np.ndarray, config: SensorConfig, k: int) -> np.ndarray:
    """Joint encoders (24) at sample ``k``: ``[q (12, rad), q_dot (12, rad/s)]`` with noise."""
    x = np.asarray(x, dtype=float)
    if x.shape != (NQ + NV,) or not np.isfinite(x).all():
        raise ValueError(f"encoder_measurement: need a finite state of 37, got {x.shape}")
    n = standard_noise(config.seed, 1, k, 24)
    out = np.empty(24)
    np.multiply(config.encoder_noise, n[:12], out=out[:12])
    out[:12] += x[7:NQ]
    np.multiply(config.encoder_velocity_noise, n[12:], out=out[12:])
    out[12:] += x[NQ + 6:]
    return out


class SensorModel(LeafSystem):
    """IMU and joint encoders sampled from the plant, with seeded noise and bias.

    Input ports:
        ``plant_state`` (37): the robot's model state ``[q (19), v (18)]``
            (``plant.get_state_output_port(model)``).
        ``generalized_acceleration`` (18): the robot's ``v_dot``
            (``plant.get_generalized_acceleration_output_port(model)``).
    Output ports (all held samples, no direct feedthrough):
        ``imu_orientation`` (4): quaternion of ``R_WB``, wxyz.
        ``imu_angular_velocity`` (3): gyro, ``w_B`` (rad/s).
        ``imu_linear_acceleration`` (3): accelerometer specific force ``f_B`` (m/s^2).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s), leg-major FL, FR, HL,
            HR x ABAD, HIP, KNEE.

    Discrete state: the last IMU sample (groups: orientation 4, gyro 3, accelerometer 3)
    and the last encoder sample (24), each updated periodically at its own rate, and both
    sampled at initialization.
    """

    def __init__(self, config: SensorConfig | None = None):
        super().__init__()
        self._config = (config or SensorConfig()).validate()
        cfg = self._config
        self._x_port = self.DeclareVectorInputPort("plant_state", NQ + NV)
        self._a_port = self.DeclareVectorInputPort("generalized_acceleration", NV)
        # One discrete-state group per output port: the outputs are state output ports
        # (computed in C++, no Python callback per step).
        self._imu_groups = (self.DeclareDiscreteState([1.0, 0.0, 0.0, 0.0]),
                            self.DeclareDiscreteState(3),
                            self.DeclareDiscreteState(-GRAVITY_W))
        self._enc = self.DeclareDiscreteState(24)
        if cfg.imu_rate == cfg.encoder_rate:  # one event, half the Python callbacks
            self.DeclarePeriodicDiscreteUpdateEvent(1.0 / cfg.imu_rate, 0.0, self._initialize)
        else:
            self.DeclarePeriodicDiscreteUpdateEvent(1.0 / cfg.imu_rate, 0.0, self._update_imu)
            self.DeclarePeriodicDiscreteUpdateEvent(1.0 / cfg.encoder_rate, 0.0,
                                                    self._update_enc)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        for name, group in zip(("imu_orientation", "imu_angular_velocity",
                                "imu_linear_acceleration"), self._imu_groups, strict=True):
            self.DeclareStateOutputPort(name, group)
        self.DeclareStateOutputPort("joint_state", self._enc)

    @property
    def config(self) -> "SensorConfig":
        return self._config

    def _sample_index(self, context: Context, rate: float) -> int:
        return round(context.get_time() * rate)

    def _update_imu(self, context: Context, state: DiscreteValues) -> None:
        k = self._sample_index(context, self._config.imu_rate)
        m = imu_measurement(self._x_port.Eval(context), self._a_port.Eval(context),
                            self._config, k)
        q_group, w_group, f_group = self._imu_groups
        state.set_value(q_group, m[:4])
        state.set_value(w_group, m[4:7])
        state.set_value(f_group, m[7:])

    def _update_enc(self, context: Context, state: DiscreteValues) -> None:
        k = self._sample_index(context, self._config.encoder_rate)
        state.set_value(self._enc, encoder_measurement(self._x_port.Eval(context),
                                                       self._config, k))

    def _initialize(self, context: Context, state: DiscreteValues) -> None:
        """Samples both sensors (at Simulator.Initialize(), so that no controller ever
        sees the placeholder default state; and periodically when the rates are equal)."""
        self._update_imu(context, state)
        self._update_enc(context, state)
