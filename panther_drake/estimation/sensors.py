"""What Panther's sensors measure: the IMU (orientation, gyro, accelerometer) and the joint
encoders, with white noise and constant biases (a pure core of
:class:`panther_drake.systems.sensors.SensorModel`).

The IMU sits at the base frame's origin with B's axes.  From the plant's floating base
(quaternion ``q_WB`` wxyz, angular velocity ``w_W`` and origin acceleration ``a_W``, both
in W) it measures::

    orientation  R_WB exp(hat(n_R))                       n_R ~ N(0, s_R^2 I)
    gyro         R^T w_W + b_w + n_w                       (rad/s, B)
    accelerometer R^T (a_W - g_W) + b_a + n_a              (the specific force, m/s^2, B)

and the encoders the 12 joint angles and rates plus noise.

The orientation the IMU reports.  Section 2.4.1: "the torso orientation and angular
velocity are directly measured using the IMU data": Panther's IMU unit reports its
attitude, which an IMU computes on board (an AHRS) from its own gyro and accelerometer.
So the attitude filter lives here, in the sensor, and the estimator keeps reading the
packet's quaternion as the thesis' does.  With ``SensorConfig.attitude.enabled`` (the
default) the quaternion is that of a Mahony filter on SO(3) (:func:`attitude_update`)::

    e      = (f_B / g) x (R_hat^T e_z)  f_B / g: the measured "up" in B, scaled
    b_hat <- b_hat - k_i e dt
    R_hat <- R_hat exp(hat(w_gyro - b_hat + k_p e) dt)

run on the biased, noisy gyro and accelerometer samples: roll and pitch are pulled to
the accelerometer's gravity direction (a gyro bias leaves a bounded tilt error
``b / k_p``, which the optional ``k_i`` term removes); the yaw is unobservable from
gravity and drifts with the gyro bias' component along the vertical (``b_z t`` when
level).  Unlike Mahony's filter, the specific force is not normalized: the walking
trot's ``|f_B|`` swings between about 0.5 and 2 g in step with its fore-aft forces, so
the mean of ``f_B / |f_B|`` is tilted from gravity (measured: 11 mrad of steady pitch
error at ``k_p = 1``), while the mean of ``f_B`` is gravity whenever the mean
acceleration vanishes (0.9 mrad off on the same run).  In free fall ``f_B`` and the
correction vanish.  The filter starts at the true orientation (the robot powers up
standing still; the heading is the start's).  Disabled (``SensorConfig.ideal()``), the
quaternion is the plant's, rotated by the white ``orientation_noise``.

The noise of sample ``k`` is a pure function of ``(seed, stream, k)``
(:func:`standard_normal`: a counter-based generator, splitmix64 hashing and the
Box-Muller transform), so a run is reproducible and no generator state is kept anywhere.
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.jit import all_finite, njit
from panther_drake.math.so3 import cross3, mv
from panther_drake.robots.quadruped import StateLayout

GRAVITY = 9.81  # m/s^2, along -z of W
#: Gravity in W (m/s^2).  (Inside the compiled laws gravity enters as the scalar: a global
#: array there would be unpickled at every call.)
GRAVITY_W = np.array([0.0, 0.0, -GRAVITY])
#: Noise streams: one per sensor, so that changing one's noise leaves the others'.
IMU_STREAM, ENCODER_STREAM = 0, 1


@dataclass
class AttitudeFilterConfig:
    """The IMU's on-board attitude filter (module docstring).  The thesis gives none of its
    numbers.

    Attributes:
        enabled: the orientation comes from the filter (True) or is the plant's plus
            ``SensorConfig.orientation_noise`` (False).
        k_p: proportional gain on the accelerometer's tilt error (rad/s per unit error):
            chosen 0.5.  A gyro bias ``b`` leaves a steady tilt error ``|b_xy| / k_p``
            (2.8 mrad for the default bias); a horizontal acceleration ``a`` tilts the
            estimate towards ``a / g`` at the rate ``k_p`` (the walking trot's start ramp,
            0.25 m/s^2 for 2 s: 19 mrad at its end, measured) and the error decays in
            ``1 / k_p`` = 2 s afterwards.  Measured on the 10 s walking trot: 0.2 leaves
            8.4 mrad of pitch error at the end, 0.5 4.7 mrad (both mostly the biases).
        k_i: integral gain (rad/s^2), the roll and pitch components of the gyro bias
            learnt: chosen 0, because it learns every sustained acceleration too (the
            start ramp) as a bias and keeps it for ``~1 / sqrt(k_i)``; ``k_p^2 / 4``
            gives a critically damped loop.
    """

    enabled: bool = True
    k_p: float = 0.5  # chosen
    k_i: float = 0.0  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "AttitudeFilterConfig":
        for name in ("k_p", "k_i"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"AttitudeFilterConfig.{name} must be >= 0, got {value}")
        return self

    def gains(self) -> "AttitudeGains":
        return AttitudeGains(float(self.k_p), float(self.k_i))


class AttitudeGains(NamedTuple):
    """:class:`AttitudeFilterConfig`'s gains as numbers (for numba)."""

    k_p: float
    k_i: float


#: Layout of the attitude filter's state: ``q_hat`` (wxyz, 4), the gyro bias estimate
#: ``b_hat`` (B, rad/s, 3) and the index of the last sample it took (1; -1 before the
#: first: :data:`ATTITUDE_INITIAL`).
ATTITUDE_STATE_SIZE = 8
ATTITUDE_INITIAL = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


@dataclass
class SensorConfig:
    """Rates, noise and bias of the sensors (SI units).  The thesis gives the rates only.

    Attributes:
        rate: IMU and encoder sample rate (Hz): the IMU's 1 kHz of Section 3.4.2.  The
            hardware samples the encoders at 4 kHz; with the plant stepping at 1 kHz,
            faster samples of it repeat the same value, so both run at ``rate``.
        accel_noise, gyro_noise: white-noise standard deviations per sample (m/s^2,
            rad/s): chosen 0.05 and 0.005, a MEMS IMU of the thesis' class (about
            0.14 mg/sqrt(Hz) and 0.0035 deg/s/sqrt(Hz) at 1 kHz, rounded up).
        orientation_noise: rotation-vector noise std of the IMU's orientation (rad) when
            the attitude filter is off: chosen 0.002.
        accel_bias, gyro_bias: constant biases (B) (m/s^2, rad/s): chosen 0.02 and 0.001
            per axis.
        encoder_noise, encoder_velocity_noise: joint angle and rate noise std (rad,
            rad/s): chosen 1e-4 (conservative for a 14-bit encoder behind the 23.36:1
            gearbox) and 0.02 (a differentiated and filtered encoder).
        seed: seed of the noise.
        attitude: the on-board attitude filter that makes the orientation
            (:class:`AttitudeFilterConfig`).
    """

    rate: float = 1000.0  # Section 3.4.2
    accel_noise: float = 0.05  # chosen
    gyro_noise: float = 0.005  # chosen
    orientation_noise: float = 0.002  # chosen
    accel_bias: list[float] = field(default_factory=lambda: [0.02, -0.02, 0.02])  # chosen
    gyro_bias: list[float] = field(default_factory=lambda: [0.001, -0.001, 0.001])  # chosen
    encoder_noise: float = 1e-4  # chosen
    encoder_velocity_noise: float = 0.02  # chosen
    seed: int = 0
    attitude: AttitudeFilterConfig = field(default_factory=AttitudeFilterConfig)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "SensorConfig":
        self.attitude.validate()
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"SensorConfig.rate must be positive (Hz), got {self.rate}")
        for name in ("accel_noise", "gyro_noise", "orientation_noise", "encoder_noise",
                     "encoder_velocity_noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorConfig.{name} must be >= 0, got {value}")
        for name in ("accel_bias", "gyro_bias"):
            b = np.asarray(getattr(self, name), dtype=float)
            if b.shape != (3,) or not np.isfinite(b).all():
                raise ValueError(f"SensorConfig.{name} must be 3 finite numbers, got {b}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"SensorConfig.seed must be a non-negative integer, got "
                             f"{self.seed}")
        return self

    @staticmethod
    def ideal() -> "SensorConfig":
        """No noise, no bias: the plant's truth (the orientation too: no attitude
        filter)."""
        return SensorConfig(accel_noise=0.0, gyro_noise=0.0, orientation_noise=0.0,
                            accel_bias=[0.0] * 3, gyro_bias=[0.0] * 3, encoder_noise=0.0,
                            encoder_velocity_noise=0.0,
                            attitude=AttitudeFilterConfig(enabled=False))

    def noise(self) -> "SensorNoise":
        """The numbers of this configuration for the compiled measurement functions."""
        return SensorNoise(float(self.accel_noise), float(self.gyro_noise),
                           float(self.orientation_noise),
                           np.asarray(self.accel_bias, dtype=float),
                           np.asarray(self.gyro_bias, dtype=float), float(self.encoder_noise),
                           float(self.encoder_velocity_noise), int(self.seed))


class SensorNoise(NamedTuple):
    """:class:`SensorConfig`'s noise and biases as numbers and arrays (for numba)."""

    accel_noise: float
    gyro_noise: float
    orientation_noise: float
    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    encoder_noise: float
    encoder_velocity_noise: float
    seed: int



@njit
def _splitmix64(x: np.uint64) -> np.uint64:
    """One round of the splitmix64 mixer (a bijection of 64-bit integers)."""
    z = x + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit
def standard_normal(seed: int, stream: int, k: int, i: int) -> float:
    """Entry ``i`` of the standard normal noise of sample ``k`` of ``stream``: a pure
    function of its arguments (counter-based: the four integers are hashed into two
    uniforms, then the Box-Muller transform)."""
    h = _splitmix64(np.uint64(seed))
    h = _splitmix64(h ^ np.uint64(stream))
    h = _splitmix64(h ^ np.uint64(k))
    h = _splitmix64(h ^ np.uint64(i))
    g = _splitmix64(h)
    u1 = (float(h >> np.uint64(11)) + 1.0) * 2.0 ** -53  # (0, 1]
    u2 = float(g >> np.uint64(11)) * 2.0 ** -53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit
def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b`` of quaternions (wxyz)."""
    c = np.empty(4)
    c[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    c[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    c[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    c[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return c


@njit
def _quat_exp(xi: np.ndarray) -> np.ndarray:
    """The unit quaternion (wxyz) of the rotation vector ``xi`` (rad)."""
    theta = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
    q = np.empty(4)
    if theta < 1e-12:
        q[0], q[1:4] = 1.0, 0.5 * xi
    else:
        q[0], q[1:4] = math.cos(0.5 * theta), (math.sin(0.5 * theta) / theta) * xi
    return q


@njit
def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    """``R`` (3x3) of the quaternion ``q`` (wxyz), normalized first."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R = np.empty((3, 3))  # entry by entry: nested-list literals are slow in numba
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), \
        2.0 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), \
        2.0 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), \
        1.0 - 2.0 * (x * x + y * y)
    return R


@njit
def imu_measurement(quat_WB: np.ndarray, w_W: np.ndarray, a_W: np.ndarray,
                    noise: SensorNoise, k: int, out: np.ndarray) -> None:
    """The IMU reading of sample ``k`` (module docstring) into ``out`` (10):
    ``[quat_WB (wxyz, 4), w_B (3, rad/s), f_B (3, m/s^2)]``."""
    R = rotation_from_quaternion(quat_WB)
    n = np.empty(9)
    for i in range(9):
        n[i] = standard_normal(noise.seed, IMU_STREAM, k, i)
    out[4:7] = mv(R.T, w_W) + noise.gyro_bias + noise.gyro_noise * n[0:3]
    specific_force = a_W.copy()  # a_W - g_W
    specific_force[2] += GRAVITY
    out[7:10] = mv(R.T, specific_force) + noise.accel_bias + noise.accel_noise * n[3:6]
    q = quat_WB / math.sqrt(np.sum(quat_WB * quat_WB))
    if noise.orientation_noise > 0.0:
        q = _quat_multiply(q, _quat_exp(noise.orientation_noise * n[6:9]))
    out[0:4] = q


@njit
def encoder_measurement(q: np.ndarray, v: np.ndarray, noise: SensorNoise, k: int,
                        out: np.ndarray) -> None:
    """The encoders of sample ``k`` into ``out`` (24): ``[q (12, rad), q_dot (12, rad/s)]``
    of the joint angles ``q`` and rates ``v`` plus noise."""
    for i in range(12):
        out[i] = q[i] + noise.encoder_noise * standard_normal(noise.seed, ENCODER_STREAM, k, i)
        out[12 + i] = v[i] + noise.encoder_velocity_noise * standard_normal(
            noise.seed, ENCODER_STREAM, k, 12 + i)


@njit
def sample_sensors_into(x: np.ndarray, vdot: np.ndarray, layout: StateLayout,
                        noise: SensorNoise, k: int, imu: np.ndarray,
                        joints: np.ndarray) -> None:
    """Sample ``k`` of the IMU into ``imu`` (10: :func:`imu_measurement`) and of the
    encoders into ``joints`` (24: :func:`encoder_measurement`) from the robot's plant state
    ``x`` (nq + nv) and accelerations ``vdot`` (nv), laid out as ``layout`` says."""
    if not (all_finite(x) and all_finite(vdot)):
        raise ValueError("sensors: the plant state or accelerations contain NaN or inf")
    q, v = x[:layout.nq], x[layout.nq:]
    imu_measurement(q[layout.base_q[:4]], v[layout.base_v[:3]], vdot[layout.base_v[3:]],
                    noise, k, imu)
    encoder_measurement(q[layout.joint_q], v[layout.joint_v], noise, k, joints)


@njit
def sample_sensors(x: np.ndarray, vdot: np.ndarray, layout: StateLayout, noise: SensorNoise,
                   k: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sample_sensors_into` returning ``(imu (10), joints (24))``."""
    imu, joints = np.empty(10), np.empty(24)
    sample_sensors_into(x, vdot, layout, noise, k, imu, joints)
    return imu, joints


@njit
def attitude_update(state: np.ndarray, quat_WB: np.ndarray, gyro: np.ndarray,
                    accel: np.ndarray, gains: AttitudeGains, dt: float, k: int) -> None:
    """The IMU's Mahony attitude filter (module docstring) taking sample ``k``, in place
    on ``state`` (:data:`ATTITUDE_STATE_SIZE`: ``q_hat`` wxyz, ``b_hat`` (rad/s, B), the
    last sample's index).  A sample already taken (``k`` not after the last) changes
    nothing, so that an update repeated at one time (Drake's initialization event and
    a periodic one, a re-initialized Context) is idempotent.

    Args:
        quat_WB: the plant's true orientation (wxyz): taken only at the first update,
            when the last index is negative (the filter starts at the truth, no bias).
        gyro: the gyro sample ``w_B`` (rad/s), biased and noisy.
        accel: the accelerometer sample ``f_B`` (m/s^2).
        gains: ``k_p`` (rad/s), ``k_i`` (rad/s^2).
        dt: sample period (s); the step integrates over ``(k - last) dt``.
    """
    if state[7] < 0.0:
        n = math.sqrt(np.sum(quat_WB * quat_WB))
        state[0:4] = quat_WB / n
        state[4:7] = 0.0
        state[7] = k
        return
    if k <= state[7]:
        return
    dt = dt * (k - state[7])
    state[7] = k
    q = state[0:4].copy()
    R = rotation_from_quaternion(q)
    # The tilt error: the accelerometer's up (not normalized, module docstring) against
    # the estimated up R_hat^T e_z, in B.
    e = cross3(accel / GRAVITY, R[2, :].copy())
    state[4:7] -= gains.k_i * e * dt
    w = gyro - state[4:7] + gains.k_p * e
    q = _quat_multiply(q, _quat_exp(w * dt))
    state[0:4] = q / math.sqrt(np.sum(q * q))


@njit
def sample_imu_attitude_into(x: np.ndarray, vdot: np.ndarray, layout: StateLayout,
                             noise: SensorNoise, attitude_on: bool, gains: AttitudeGains,
                             dt: float, k: int, imu: np.ndarray, joints: np.ndarray,
                             attitude: np.ndarray) -> None:
    """:func:`sample_sensors_into`, then, with ``attitude_on``, the attitude filter's step
    on the sample's gyro and accelerometer (:func:`attitude_update`, its state
    ``attitude`` in place) whose estimate replaces the packet's quaternion."""
    sample_sensors_into(x, vdot, layout, noise, k, imu, joints)
    if attitude_on:
        attitude_update(attitude, x[:layout.nq][layout.base_q[:4]], imu[4:7], imu[7:10],
                        gains, dt, k)
        imu[0:4] = attitude[0:4]
