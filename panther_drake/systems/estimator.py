"""StateEstimator: the complementary filter (2.13) and the IMU's orientation -> ``body_state``.

This is the one place where the plant's floating-base convention (quaternion and
position; angular velocity in W) becomes the SRB state of DESIGN.md, ``[p_W, v_W,
vec(R_WB) column-major, w_B]`` (18): :func:`body_state_from_plant_state` for the
ground-truth switch, and the IMU's (quaternion, body rates) in :class:`StateEstimator`.
"""


from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.estimation.complementary import (
    ComplementaryFilterConfig,
    accelerometer_to_world,
    complementary_step,
    kinematic_estimates,
    latch_feet,
    leg_kinematics,
)
from panther_drake.math.so3 import vec
from panther_drake.robots.panther import PantherParams
from panther_drake.systems.sensors import NQ, NV, quat_to_rotation

BODY_STATE_SIZE = 18


def rotation_from_quaternion(quat_wxyz: np.ndarray) -> np.ndarray:
    """``R_WB`` (3x3) from a (not necessarily unit) quaternion wxyz."""
    q = np.asarray(quat_wxyz, dtype=float)
    n = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"quaternion must be 4 finite numbers, not zero, got {q}")
    return quat_to_rotation(q / n)


def body_state_from_plant_state(x: np.ndarray) -> np.ndarray:
    """The SRB state (18) ``[p_W, v_W, vec(R_WB), w_B]`` from the robot's MultibodyPlant
    model state ``[quat wxyz, p_WB, joints | w_W, v_W, joint rates]`` (37).

    ``p`` is the base frame's origin, which is the robot's CoM in the nominal stance
    (:mod:`panther_drake.robots.panther`); ``w_B = R^T w_W``.
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (NQ + NV,) or not np.isfinite(x).all():
        raise ValueError(f"plant state must be 37 finite numbers, got shape {x.shape}")
    R = rotation_from_quaternion(x[:4])
    return np.r_[x[4:7], x[NQ + 3: NQ + 6], vec(R), R.T @ x[NQ: NQ + 3]]


@dataclass
class StateEstimatorConfig:
    """Settings of :class:`StateEstimator`.

    Attributes:
        filter: gains of (2.13) and the ground assumption.
        rate: update rate (Hz): 1 kHz, the IMU rate of Section 3.4.2.
        initial_position: the estimate before the first update and the x, y it starts
            from (m, W); the height is re-initialized from leg kinematics at the first
            update when ``filter.ground_height`` is set.
    """

    filter: ComplementaryFilterConfig = field(default_factory=ComplementaryFilterConfig)
    rate: float = 1000.0  # Section 3.4.2
    initial_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.2])

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "StateEstimatorConfig":
        self.filter.validate()
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"StateEstimatorConfig.rate must be positive, got {self.rate}")
        p = np.asarray(self.initial_position, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError("StateEstimatorConfig.initial_position must be 3 finite numbers")
        return self


class StateEstimator(LeafSystem):
    """CoM position and velocity from the complementary filter (2.13); orientation and
    angular velocity from the IMU (Section 2.4.1).

    Input ports:
        ``imu_orientation`` (4): quaternion of ``R_WB`` (wxyz).
        ``imu_angular_velocity`` (3): gyro ``w_B`` (rad/s).
        ``imu_linear_acceleration`` (3): specific force ``f_B`` (m/s^2).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
        ``contact_state`` (4): legs in stance (1) or swing (0), from the gait scheduler;
            when not connected every leg counts as in contact.
    Output port:
        ``body_state`` (18): ``[p_W, v_W, vec(R_WB), w_B]`` (m, m/s, -, rad/s), from the
            discrete state (latched; no direct feedthrough).

    Discrete state (35): the body state (18), the latched world positions of the feet
    (12, m), the previous contact flags (4) and an initialized flag (1).  Periodic update
    at ``config.rate``.
    """

    def __init__(self, params: PantherParams | None = None,
                 config: StateEstimatorConfig | None = None):
        super().__init__()
        self._params = params or PantherParams()
        self._config = (config or StateEstimatorConfig()).validate()
        self._quat = self.DeclareVectorInputPort("imu_orientation", 4)
        self._gyro = self.DeclareVectorInputPort("imu_angular_velocity", 3)
        self._acc = self.DeclareVectorInputPort("imu_linear_acceleration", 3)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._contact = self.DeclareVectorInputPort("contact_state", 4)
        x0 = np.zeros(35)
        x0[:3] = self._config.initial_position
        x0[6:15] = vec(np.eye(3))
        self._state = self.DeclareDiscreteState(x0)
        self._dt = 1.0 / self._config.rate
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "body_state", BODY_STATE_SIZE, self._calc_body_state,
            {self.discrete_state_ticket(self._state)})

    @property
    def config(self) -> "StateEstimatorConfig":
        return self._config

    def _calc_body_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:18])

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._state).get_value()
        R = rotation_from_quaternion(self._quat.Eval(context))
        w_B = np.asarray(self._gyro.Eval(context), dtype=float)
        f_B = np.asarray(self._acc.Eval(context), dtype=float)
        joints = np.asarray(self._joints.Eval(context), dtype=float)
        for name, value in (("gyro", w_B), ("accelerometer", f_B), ("joint_state", joints)):
            if not np.isfinite(value).all():
                raise ValueError(f"StateEstimator: {name} input contains NaN or inf")
        if self._contact.HasValue(context):
            contact = np.asarray(self._contact.Eval(context), dtype=float) > 0.5
        else:
            contact = np.ones(4, dtype=bool)
        kin = leg_kinematics(joints[:12], joints[12:], self._params)
        filt = self._config.filter
        p, v = x[:3].copy(), x[3:6].copy()
        feet = x[18:30].reshape(4, 3)
        prev = x[30:34] > 0.5
        if x[34] < 0.5:  # first update: start from the kinematics where they are known
            prev = np.zeros(4, dtype=bool)
            if filt.ground_height is not None and np.any(contact):
                foot_z = filt.ground_height + self._params.foot_radius
                p[2] = np.mean(foot_z - (kin.p_BF[contact] @ R.T)[:, 2])
        touchdown = contact & ~prev
        feet = latch_feet(feet, p, R, kin, touchdown, filt.ground_height,
                          self._params.foot_radius)
        p_enc, v_enc = kinematic_estimates(kin, R, w_B, feet, contact)
        p, v = complementary_step(p, v, accelerometer_to_world(f_B, R), p_enc, v_enc,
                                  np.asarray(filt.k_position), np.asarray(filt.k_velocity),
                                  self._dt)
        out = np.concatenate([p, v, vec(R), w_B, feet.ravel(), contact.astype(float), [1.0]])
        discrete_state.set_value(self._state, out)


class GroundTruthState(LeafSystem):
    """The ``ground_truth`` debugging switch: ``body_state`` (18) straight from the plant.

    Input port ``plant_state`` (37); output port ``body_state`` (18), direct feedthrough.
    """

    def __init__(self):
        super().__init__()
        self._x = self.DeclareVectorInputPort("plant_state", NQ + NV)
        self.DeclareVectorOutputPort(
            "body_state", BODY_STATE_SIZE,
            lambda c, o: o.SetFromVector(body_state_from_plant_state(self._x.Eval(c))))
