"""SensorModel: the robot's IMU and joint encoders, a thin system around
:mod:`panther_drake.estimation.sensors`.

What the controllers see (Fig. 3.7): sampled, noisy, biased measurements of the plant,
held between samples.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.estimation.sensors import (
    ATTITUDE_INITIAL,
    ATTITUDE_STATE_SIZE,
    GRAVITY_W,
    SensorConfig,
    sample_imu_attitude_into,
)
from panther_drake.jit import specialize
from panther_drake.robots.quadruped import StateLayout

#: Layout of the ``imu`` port: orientation quaternion ``R_WB`` (wxyz), gyro ``w_B``
#: (rad/s), accelerometer specific force ``f_B`` (m/s^2).
IMU_QUATERNION, IMU_GYRO, IMU_ACCEL = slice(0, 4), slice(4, 7), slice(7, 10)
IMU_SIZE = 10


class SensorModel(LeafSystem):
    """IMU and joint encoders sampled from the plant, with seeded noise and bias.

    Input ports:
        ``plant_state`` (nq + nv): the robot's model state
            (``plant.get_state_output_port(model)``), laid out as ``layout`` says.
        ``generalized_acceleration`` (nv): the robot's ``v_dot``
            (``plant.get_generalized_acceleration_output_port(model)``).
    Output ports (held samples, no direct feedthrough; state output ports):
        ``imu`` (10): ``[quaternion of R_WB (wxyz), w_B (rad/s), f_B (m/s^2)]``, one IMU
            packet (:data:`IMU_QUATERNION`, :data:`IMU_GYRO`, :data:`IMU_ACCEL`).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s), in the controllers'
            joint order.

    Discrete state: one group per output and the IMU's attitude filter (8: ``q_hat``,
    ``b_hat``, the last sample's index; :func:`~panther_drake.estimation.sensors.attitude_update`),
    updated periodically at ``config.rate`` and at initialization (so that no controller
    sees a placeholder).  With ``config.attitude.enabled`` false (``SensorConfig.ideal()``)
    the filter's group stays untouched and the orientation is the plant's plus noise.
    """

    def __init__(self, layout: StateLayout, config: SensorConfig | None = None):
        super().__init__()
        self._config = (config or SensorConfig()).validate()
        self._layout = layout
        self._noise = self._config.noise()
        self._rate = float(self._config.rate)
        self._x = self.DeclareVectorInputPort("plant_state", layout.nq + layout.nv)
        self._a = self.DeclareVectorInputPort("generalized_acceleration", layout.nv)
        imu0 = np.zeros(IMU_SIZE)
        imu0[0], imu0[IMU_ACCEL] = 1.0, -GRAVITY_W
        self._imu = self.DeclareDiscreteState(imu0)
        self._joints = self.DeclareDiscreteState(24)
        self._attitude = self.DeclareDiscreteState(ATTITUDE_INITIAL)
        self._attitude_on = bool(self._config.attitude.enabled)
        self._gains = self._config.attitude.gains()
        self._dt = 1.0 / self._rate
        self._sample_law = specialize(sample_imu_attitude_into,
                                      np.zeros(layout.nq + layout.nv), np.zeros(layout.nv),
                                      layout, self._noise, True, self._gains, self._dt, 0,
                                      np.zeros(IMU_SIZE), np.zeros(24),
                                      np.zeros(ATTITUDE_STATE_SIZE))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / self._rate, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareStateOutputPort("imu", self._imu)
        self.DeclareStateOutputPort("joint_state", self._joints)

    @property
    def config(self) -> SensorConfig:
        return self._config

    def _update(self, context: Context, state: DiscreteValues) -> None:
        """Sample ``k = round(t rate)``, written straight into the groups (the attitude
        filter's state stepped in place)."""
        self._sample_law(self._x.Eval(context), self._a.Eval(context), self._layout,
                         self._noise, self._attitude_on, self._gains, self._dt,
                         round(context.get_time() * self._rate),
                         state.get_mutable_value(self._imu),
                         state.get_mutable_value(self._joints),
                         state.get_mutable_value(self._attitude))
