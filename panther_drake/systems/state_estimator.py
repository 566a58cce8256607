"""StateEstimator: the complementary filter (2.13) and the IMU's orientation -> ``body_state``
(a thin system around :mod:`panther_drake.estimation.complementary`); GroundTruthState, the
same port from the plant's true state."""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.estimation.complementary import (
    BODY_STATE_SIZE,
    MEMORY_SIZE,
    ComplementaryFilterConfig,
    body_state_from_plant_state,
    update_estimate,
)
from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel, StateLayout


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
        ``imu`` (10): the IMU packet ``[quaternion of R_WB (wxyz), w_B (rad/s), f_B
            (m/s^2)]`` of :class:`~panther_drake.systems.sensors.SensorModel`.
        ``leg_kinematics`` (84): the legs' kinematics of the encoder sample
            (:class:`~panther_drake.systems.leg_kinematics.LegKinematics`).
        ``contact_state`` (4): legs in stance (1) or swing (0), from the gait scheduler;
            when not connected every leg counts as in contact.
    Output port:
        ``body_state`` (18): ``[p_W, v_W, vec(R_WB), w_B]`` (m, m/s, -, rad/s), from the
            discrete state (latched; no direct feedthrough).

    Discrete state: the body state (18) and the filter's memory (17: the latched world
    positions of the feet, the previous contact flags, an initialized flag).  Periodic
    update at ``config.rate``.
    """

    def __init__(self, model: QuadrupedModel, config: StateEstimatorConfig | None = None):
        super().__init__()
        self._config = (config or StateEstimatorConfig()).validate()
        filt = self._config.filter
        self._imu = self.DeclareVectorInputPort("imu", 10)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._contact = self.DeclareVectorInputPort("contact_state", 4)
        body0 = np.zeros(BODY_STATE_SIZE)
        body0[:3] = self._config.initial_position
        body0[6:15] = np.eye(3).ravel()
        self._body_state = self.DeclareDiscreteState(body0)
        self._memory = self.DeclareDiscreteState(np.zeros(MEMORY_SIZE))
        self._dt = 1.0 / self._config.rate
        self._k_p = np.asarray(filt.k_position, dtype=float)
        self._k_v = np.asarray(filt.k_velocity, dtype=float)
        self._ground = math.nan if filt.ground_height is None else float(filt.ground_height)
        self._foot_radius = float(model.foot_radius)
        self._rolling = bool(filt.rolling_feet)
        self._law = specialize(update_estimate, np.zeros(BODY_STATE_SIZE),
                               np.zeros(MEMORY_SIZE), np.zeros(10),
                               np.zeros(KINEMATICS_SIZE), np.zeros(4), self._k_p, self._k_v,
                               self._dt, self._ground, self._foot_radius, self._rolling)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareStateOutputPort("body_state", self._body_state)

    @property
    def config(self) -> "StateEstimatorConfig":
        return self._config

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # Drake hands the update the current discrete state to overwrite: the law updates
        # both groups in place.
        contact = (self._contact.Eval(context) if self._contact.HasValue(context)
                   else np.ones(4))
        self._law(discrete_state.get_mutable_value(self._body_state),
                  discrete_state.get_mutable_value(self._memory), self._imu.Eval(context),
                  self._kinematics.Eval(context), contact, self._k_p, self._k_v, self._dt,
                  self._ground, self._foot_radius, self._rolling)


class GroundTruthState(LeafSystem):
    """``body_state`` (18) straight from the plant: the ``ground_truth`` debugging switch.

    Input port ``plant_state`` (nq + nv); output port ``body_state`` (18), direct
    feedthrough (:func:`~panther_drake.estimation.complementary.body_state_from_plant_state`).
    """

    def __init__(self, layout: StateLayout):
        super().__init__()
        self._layout = layout
        self._x = self.DeclareVectorInputPort("plant_state", layout.nq + layout.nv)
        self.DeclareVectorOutputPort("body_state", BODY_STATE_SIZE, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        L = self._layout
        x = self._x.Eval(context)
        output.SetFromVector(body_state_from_plant_state(x[L.base_q], x[L.nq + L.base_v]))
