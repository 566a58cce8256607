"""ManeuverScheduler: the phases of an aperiodic maneuver (squat jump, twist jump, tumble)
and the references of its controllers, a thin system around
:mod:`panther_drake.control.maneuver` and :mod:`panther_drake.reference.maneuver`."""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control import maneuver as phases
from panther_drake.control.maneuver import (
    MANEUVER_STATE_SIZE,
    LandingProfile,
    ManeuverPhasesConfig,
    ManeuverTiming,
)
from panther_drake.jit import njit, specialize
from panther_drake.math.so3 import mv
from panther_drake.reference import gait_reference
from panther_drake.reference.maneuver import (
    ManeuverReference,
    horizon_reference,
    sample_reference,
)
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import GRAVITY, QuadrupedModel

#: Layout of the ``wrench_reference`` output: ``p_d`` (3, W), ``v_d`` (3, W), ``vec(R_d)``
#: (9), ``w_d`` (3, B), ``f_ff`` (3, N, W), ``tau_ff`` (3, N m, B), the gain set (1; -1:
#: no stance forces).
WRENCH_REFERENCE_SIZE = 25
#: Gain sets of the wrench reference: before the start, the timed phases, the landing.
GAINS_HOLD, GAINS_MANEUVER, GAINS_LANDING, GAINS_OFF = 0, 1, 2, -1
#: Layout of the ``posture_start`` output: per leg the foot in B at its last lift-off
#: (12, m), its joint angles then (12, rad) and the time (4, s; NaN before the first).
POSTURE_START_SIZE = 28


@dataclass
class LandingConfig:
    """The force-controlled landing's reference (:func:`panther_drake.control.maneuver.
    landing_reference`); none of it is in the thesis.

    Attributes:
        stroke: vertical stopping distance after touchdown (m): chosen 0.1 (about half
            the legs' travel from the landing posture to the crouch).
        stand_height: CoM height to rise back to (m); None: the robot's nominal height.
        t_rise: duration of that rise (s): chosen 0.5.
        min_speed: smallest touchdown speed the stop is timed for (m/s): chosen 0.5.
    """

    stroke: float = 0.1  # chosen
    stand_height: float | None = None
    t_rise: float = 0.5  # chosen
    min_speed: float = 0.5  # chosen

    def validate(self) -> "LandingConfig":
        for name in ("stroke", "t_rise", "min_speed"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"LandingConfig.{name} must be positive, got {value!r}")
        if self.stand_height is not None and not (np.isfinite(self.stand_height)
                                                  and self.stand_height > 0.0):
            raise ValueError("LandingConfig.stand_height must be positive")
        return self


@dataclass
class ManeuverSchedulerConfig:
    """Settings of :class:`ManeuverScheduler`.

    Attributes:
        rate: update rate (Hz): chosen 1 kHz, the estimator's (Section 3.4.2).
        phases: the flight's event guard.
        landing: the force-controlled landing's reference.
    """

    rate: float = 1000.0  # chosen
    phases: ManeuverPhasesConfig = field(default_factory=ManeuverPhasesConfig)
    landing: LandingConfig = field(default_factory=LandingConfig)

    def validate(self) -> "ManeuverSchedulerConfig":
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"ManeuverSchedulerConfig.rate must be positive, got {self.rate}")
        self.phases.validate()
        self.landing.validate()
        return self


@njit
def scheduler_step(timing: ManeuverTiming, state: np.ndarray, t: float,
                   detected: np.ndarray, body: np.ndarray, kinematics: np.ndarray,
                   q: np.ndarray, stance_before: np.ndarray, posture: np.ndarray,
                   touchdown: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One update: ``(state', contact_state, stance_legs, posture_start', touchdown')``;
    a leg leaving stance latches its foot in B, joint angles and the time; entering the
    landing latches the body state."""
    out = phases.maneuver_step(timing, state, t, detected)
    phase = int(out[0] + 0.5)
    contact, stance = phases.contact_flags(timing, phase)
    post = posture.copy()
    for i in range(4):
        if stance_before[i] > 0.5 and stance[i] < 0.5:
            post[3 * i: 3 * i + 3] = kinematics[3 * i: 3 * i + 3]
            post[12 + 3 * i: 15 + 3 * i] = q[3 * i: 3 * i + 3]
            post[24 + i] = t
    td = touchdown.copy()
    if phase == phases.landing_phase(timing) and int(state[0] + 0.5) != phase:
        td[:] = body
    return out, contact, stance, post, td


@njit
def wrench_reference(timing: ManeuverTiming, state: np.ndarray, t: float, X: np.ndarray,
                     U: np.ndarray, dt: float, touchdown: np.ndarray, R_land: np.ndarray,
                     mass: float, profile: LandingProfile) -> np.ndarray:
    """The ``wrench_reference`` vector (:data:`WRENCH_REFERENCE_SIZE`) at ``t``: the
    maneuver's reference before and during the timed phases (``f_ff`` the sum of its
    forces), none in flight, the landing reference after the touchdown."""
    out = np.zeros(WRENCH_REFERENCE_SIZE)
    phase = int(state[0] + 0.5)
    P = timing.phase_end.shape[0]
    if phase == P + 1:
        out[0:3] = touchdown[0:3]
        out[6:15] = R_land.T.copy().reshape(9)
        out[24] = GAINS_OFF
        return out
    if phase == P + 2:
        p_d, v_d, f_ff = phases.landing_reference(touchdown[0:3], touchdown[3:6],
                                                  t - state[2], mass, GRAVITY, profile)
        out[0:3], out[3:6], out[18:21] = p_d, v_d, f_ff
        out[6:15] = R_land.T.copy().reshape(9)
        out[24] = GAINS_LANDING
        return out
    x, u = sample_reference(X, U, dt, t - timing.t_start)
    if phase == 0:
        x, u = X[0].copy(), U[0].copy()
        x[3:6] = 0.0
        x[15:18] = 0.0
    out[0:18] = x
    for i in range(4):
        out[18:21] += u[3 * i: 3 * i + 3]
    out[24] = GAINS_HOLD if phase == 0 else GAINS_MANEUVER
    return out


def _yaw_only(R: np.ndarray) -> np.ndarray:
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ManeuverScheduler(LeafSystem):
    """The phase machine of a maneuver (:mod:`panther_drake.control.maneuver`) and its
    references.

    Input ports:
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``leg_kinematics`` (84): the legs' kinematics (the feet in B).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (the joint angles at lift-off).
        ``contact_detected`` (4): the contact observer's touchdown flags.
    Output ports (state ports, written at each update):
        ``contact_state`` (4): the legs the estimator treats as on the ground.
        ``stance_legs`` (4): the legs driven by stance forces (the joint controller's
            ``contact_state``).
        ``maneuver_state`` (4): ``[phase, phase start (s), touchdown time (s), lift-off
            time (s)]`` (NaN before they happen).
        ``posture_start`` (28): per leg its foot in B and joint angles at its last
            lift-off, and the time (:data:`POSTURE_START_SIZE`).
        ``touchdown_state`` (18): the estimate at the touchdown.
    Computed outputs (from the state, the time and, for the MPC's, the estimate):
        ``wrench_reference`` (25): the QP controller's reference
            (:data:`WRENCH_REFERENCE_SIZE`).
        ``reference`` (18 (N+1) + 24 N), ``contact_schedule`` (4 N): the RF-MPC's, in the
            GaitScheduler's layout, from the maneuver's reference over the horizon.

    Periodic update at ``config.rate``.
    """

    def __init__(self, model: QuadrupedModel, maneuver: ManeuverReference, t_start: float,
                 horizon: int, dt_pred: float, landing_stance: bool,
                 config: ManeuverSchedulerConfig | None = None) -> None:
        """Args:
            model: the robot (its mass for the landing's feed-forward, its nominal height).
            maneuver: the reference and its schedule.
            t_start: simulation time of the maneuver's start (s).
            horizon, dt_pred: the MPC's horizon and step (s) of the ``reference`` output.
            landing_stance: the landing takes stance forces (a QP landing) or not (an
                impedance landing).
            config: rate, event guard, landing reference.
        """
        super().__init__()
        self._config = (config or ManeuverSchedulerConfig()).validate()
        cfg = self._config
        if not (np.isfinite(t_start) and t_start >= 0.0):
            raise ValueError(f"ManeuverScheduler: t_start must be >= 0, got {t_start}")
        if int(horizon) != horizon or horizon < 1 or not dt_pred > 0.0:
            raise ValueError("ManeuverScheduler: need horizon >= 1 and dt_pred > 0")
        self._maneuver = maneuver
        self._timing = ManeuverTiming(
            float(t_start), maneuver.phase_end, maneuver.phase_contact,
            float(maneuver.flight_time), float(cfg.phases.min_flight_fraction),
            float(cfg.phases.max_flight_fraction), int(cfg.phases.touchdown_count),
            bool(landing_stance))
        land = cfg.landing
        self._profile = LandingProfile(
            float(land.stroke), float(land.stand_height or model.nominal_height),
            float(land.t_rise), float(land.min_speed))
        self._mass = float(model.mass)
        self._n, self._dt_pred = int(horizon), float(dt_pred)
        self._dt = 1.0 / cfg.rate
        self._R_land = _yaw_only(maneuver.rotations()[-1])
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._detected = self.DeclareVectorInputPort("contact_detected", 4)
        self._state = self.DeclareDiscreteState(phases.initial_state())
        self._contact = self.DeclareDiscreteState(np.ones(4))
        self._stance = self.DeclareDiscreteState(np.ones(4))
        posture = np.zeros(POSTURE_START_SIZE)
        posture[24:28] = math.nan
        self._posture = self.DeclareDiscreteState(posture)
        self._touchdown = self.DeclareDiscreteState(maneuver.X[0].copy())
        ro = [np.zeros(n) for n in (MANEUVER_STATE_SIZE, 4, POSTURE_START_SIZE, 18)]
        for a in ro:
            a.setflags(write=False)
        self._step_law = specialize(scheduler_step, self._timing, ro[0], 0.0, np.zeros(4),
                                    np.zeros(18), np.zeros(KINEMATICS_SIZE), np.zeros(12),
                                    ro[1], ro[2], ro[3])
        self._wrench_law = specialize(wrench_reference, self._timing, ro[0], 0.0,
                                      maneuver.X, maneuver.U, float(maneuver.dt), ro[3],
                                      self._R_land, self._mass, self._profile)
        self._contact_law = specialize(phases.predicted_contact, self._timing, ro[0], 0.0,
                                       self._dt_pred, self._n)
        self._horizon_law = specialize(horizon_reference, maneuver.X, maneuver.U,
                                       float(maneuver.dt), 0.0, self._dt_pred,
                                       np.zeros((self._n, 4)), np.zeros((4, 3)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareStateOutputPort("contact_state", self._contact)
        self.DeclareStateOutputPort("stance_legs", self._stance)
        self.DeclareStateOutputPort("maneuver_state", self._state)
        self.DeclareStateOutputPort("posture_start", self._posture)
        self.DeclareStateOutputPort("touchdown_state", self._touchdown)
        state_tickets = {self.discrete_state_ticket(self._state),
                         self.discrete_state_ticket(self._touchdown), self.time_ticket()}
        self.DeclareVectorOutputPort("wrench_reference", WRENCH_REFERENCE_SIZE,
                                     self._calc_wrench, state_tickets)
        self.DeclareVectorOutputPort(
            "reference", gait_reference.reference_size(self._n), self._calc_reference,
            {self.discrete_state_ticket(self._state), self.time_ticket(), self._body.ticket(),
             self._kinematics.ticket()})
        self.DeclareVectorOutputPort("contact_schedule", 4 * self._n, self._calc_schedule,
                                     {self.discrete_state_ticket(self._state),
                                      self.time_ticket()})

    @property
    def timing(self) -> ManeuverTiming:
        return self._timing

    @property
    def maneuver(self) -> ManeuverReference:
        return self._maneuver

    @property
    def horizon(self) -> int:
        return self._n

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        ds = context.get_discrete_state
        state, contact, stance, posture, td = self._step_law(
            self._timing, ds(self._state).get_value(), context.get_time(),
            self._detected.Eval(context), self._body.Eval(context),
            self._kinematics.Eval(context), self._joints.Eval(context)[:12],
            ds(self._stance).get_value(), ds(self._posture).get_value(),
            ds(self._touchdown).get_value())
        discrete_state.set_value(self._state, state)
        discrete_state.set_value(self._contact, contact)
        discrete_state.set_value(self._stance, stance)
        discrete_state.set_value(self._posture, posture)
        discrete_state.set_value(self._touchdown, td)

    def _calc_wrench(self, context: Context, output: BasicVector) -> None:
        m = self._maneuver
        output.SetFromVector(self._wrench_law(
            self._timing, context.get_discrete_state(self._state).get_value(),
            context.get_time(), m.X, m.U, float(m.dt),
            context.get_discrete_state(self._touchdown).get_value(), self._R_land,
            self._mass, self._profile))

    def _schedule(self, context: Context) -> np.ndarray:
        return self._contact_law(self._timing,
                                 context.get_discrete_state(self._state).get_value(),
                                 context.get_time(), self._dt_pred, self._n)

    def _calc_schedule(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._schedule(context).ravel())

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        body = self._body.Eval(context)
        R = body[6:15].reshape(3, 3).T
        feet_W = body[:3] + self._kinematics.Eval(context)[0:12].reshape(4, 3) @ R.T
        m = self._maneuver
        output.SetFromVector(self._horizon_law(
            m.X, m.U, float(m.dt), context.get_time() - self._timing.t_start, self._dt_pred,
            self._schedule(context), np.ascontiguousarray(feet_W)))


def feet_world(body: np.ndarray, kinematics: np.ndarray) -> np.ndarray:
    """The feet (4, 3, m, W) of a body state and kinematics vector."""
    R = np.ascontiguousarray(body[6:15].reshape(3, 3).T)
    return np.array([body[0:3] + mv(R, kinematics[3 * i: 3 * i + 3]) for i in range(4)])
