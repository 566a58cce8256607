"""GaitScheduler: the finite state machine of Section 3.4.1 as a LeafSystem.

Wraps :mod:`panther_drake.control.gait` (phases, guards, resets, the contact schedule) and
:mod:`panther_drake.reference.gait_reference` (``X_d``, ``U_d``, footholds).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control import gait
from panther_drake.control.gait import FSM_STATE_SIZE, GaitParams, GaitTiming
from panther_drake.jit import all_finite, njit, specialize
from panther_drake.math.small import rotate_rows
from panther_drake.math.so3 import mv
from panther_drake.reference import gait_reference
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel

#: Layout of the scheduler's main state group: the FSM state (12), a started flag, an
#: initialized flag, the desired x, y (2, m), the desired heading (rad) and the feet's
#: positions at their last lift-off (12, m, W).
_STARTED, _INIT, _YAW, _LIFTOFF = 12, 13, 16, slice(17, 29)
STATE_SIZE = 29
#: Length of the ``gait_state`` output: ``[mode (4), phase (4), mode duration (4),
#: lift-off foot positions (12)]``.
GAIT_STATE_SIZE = 24


@dataclass
class GaitSchedulerConfig:
    """Settings of :class:`GaitScheduler` (the gait, its start and the MPC's horizon are
    the scenario's, passed to the system).

    Attributes:
        rate: FSM update rate (Hz): chosen 1 kHz, the estimator's rate (Section 3.4.2).
        max_position_error: the desired x, y are integrated from the commanded velocity and
            kept within this distance of the estimate (m): chosen 0.05 so that a pushed or
            slow robot is not asked to catch up more than a few centimetres.
        max_yaw_error: the same for the heading (rad): chosen 0.2.
        impulse_scaling: scale the reference's stance forces to the weight's impulse over a
            period (for gaits with aerial phases, Section 3.3.5); otherwise the weight is
            shared by the stance legs of each step.
        bounding_reference: the planar bounding reference of Section 3.3.5 (Bezier forces,
            impulse scaling, the periodic height and pitch orbit) phased by the FSM; for
            bounds only (front and hind pairs half a period apart).
        bounding_shape: Bezier coefficients of that reference's force profile (its
            default, chosen: zero at touchdown and lift-off).
        ground_height: height of the flat ground for the footholds (m): chosen 0.0.
    """

    rate: float = 1000.0  # chosen
    max_position_error: float = 0.05  # chosen
    max_yaw_error: float = 0.2  # chosen
    impulse_scaling: bool = False  # chosen
    bounding_reference: bool = False  # Section 3.3.5
    bounding_shape: list[float] = field(
        default_factory=lambda: list(BoundingReference.shape))  # chosen
    ground_height: float = 0.0  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "GaitSchedulerConfig":
        for name in ("rate", "max_position_error", "max_yaw_error"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"GaitSchedulerConfig.{name} must be positive, got {value}")
        if not np.isfinite(self.ground_height):
            raise ValueError("GaitSchedulerConfig.ground_height must be finite")
        shape = np.asarray(self.bounding_shape, dtype=float)
        if shape.ndim != 1 or shape.size < 2 or not np.isfinite(shape).all() or \
                shape.mean() <= 0.0:
            raise ValueError("GaitSchedulerConfig.bounding_shape must be >= 2 finite Bezier "
                             f"coefficients with a positive mean, got {self.bounding_shape}")
        return self


def check_bound(g: GaitParams) -> None:
    """The bounding reference needs a bound: equal stance and swing times (``T_sw >=
    T_st``), the front and hind pairs half a period apart."""
    front, hind = np.asarray(g.offset[:2]), np.asarray(g.offset[2:])
    T = float(g.period[0])
    if g.is_stand or np.ptp(g.t_stance) > 0 or np.ptp(g.t_swing) > 0 or \
            np.ptp(front) > 0 or np.ptp(hind) > 0 or g.t_swing[0] < g.t_stance[0] or \
            abs(np.mod(hind[0] - front[0], T) - 0.5 * T) > 1e-9:
        raise ValueError("the bounding reference needs a bound: equal stance and swing times "
                         f"(T_sw >= T_st), front and hind pairs half a period apart; got {g}")


@njit
def gait_state(timing: GaitTiming, fsm_state: np.ndarray, started: bool,
               liftoff: np.ndarray, out: np.ndarray) -> None:
    """The ``gait_state`` output (24), into ``out``: ``[mode (4), phase s (4), mode
    duration T_j (4), lift-off foot positions (12, W)]`` (the duration with the phase-lock
    stretch); while standing (or before the gait starts) phase 0 and duration 1 s."""
    out[12:24] = liftoff
    out[0:4] = fsm_state[0:4]
    if not started or timing.is_stand:
        out[4:8] = 0.0
        out[8:12] = 1.0
    else:
        out[4:8] = gait.phase(timing, fsm_state)
        out[8:12] = gait.mode_duration(timing, fsm_state)


@njit
def scheduler_update(x: np.ndarray, body: np.ndarray, kinematics: np.ndarray,
                     command: np.ndarray, t: float,
                     dt: float, start_time: float, timing: GaitTiming,
                     detected: np.ndarray, use_detections: bool, max_position_error: float,
                     max_yaw_error: float, contact: np.ndarray, gait_out: np.ndarray) -> None:
    """One scheduler step, in place: the state ``x`` (:data:`STATE_SIZE`) becomes
    ``x'``; ``contact`` (4) gets the ``contact_state`` and ``gait_out`` (24) the
    ``gait_state`` of ``x'``.

    The desired x, y are integrated from the commanded velocity (kept within
    ``max_position_error`` of the estimate) and the heading from the yaw rate (within
    ``max_yaw_error``); the FSM waits in the stand until ``start_time``, then starts from
    the gait's offsets and steps with the touchdown detections (if ``use_detections``) and
    the gait clock ``t - start_time``.  A leg that lifts off has its foot position (from
    the body state and the legs' ``kinematics``) latched: the start of its swing.

    Raises:
        ValueError: NaN or inf in the body state or command, or a height <= 0.
    """
    if not (all_finite(body) and all_finite(kinematics) and all_finite(command)
            and all_finite(detected)):
        raise ValueError("gait scheduler: body_state, leg_kinematics, command or "
                         "contact_detected contain NaN or inf")
    if not command[3] > 0.0:
        raise ValueError("gait scheduler: the commanded height must be positive")
    out = x.copy()
    yaw_body = math.atan2(body[7], body[6])  # atan2(R[1, 0], R[0, 0]), vec is column-major
    if x[_INIT] < 0.5:
        out[14], out[15] = body[0], body[1]
        out[_YAW] = yaw_body - command[6]  # the heading without the yaw offset
        out[_INIT] = 1.0
    else:
        c, s = math.cos(x[_YAW]), math.sin(x[_YAW])
        p0 = x[14] + (c * command[0] - s * command[1]) * dt
        p1 = x[15] + (s * command[0] + c * command[1]) * dt
        e0, e1 = p0 - body[0], p1 - body[1]
        norm = math.sqrt(e0 * e0 + e1 * e1)
        if norm > max_position_error:
            scale = max_position_error / norm
            p0, p1 = body[0] + e0 * scale, body[1] + e1 * scale
        out[14], out[15] = p0, p1
        # The heading state excludes the commanded yaw offset (the reference adds it back).
        yaw = yaw_body - command[6]
        a = x[_YAW] + command[2] * dt - yaw
        error = math.atan2(math.sin(a), math.cos(a))  # wrapped to (-pi, pi]
        out[_YAW] = yaw + min(max(error, -max_yaw_error), max_yaw_error)
    if x[_STARTED] < 0.5:
        if t >= start_time - 1e-9:
            out[0:FSM_STATE_SIZE] = gait.initial_state(timing)
            out[_STARTED] = 1.0
    else:
        out[0:FSM_STATE_SIZE] = gait.fsm_step(timing, x[0:FSM_STATE_SIZE], dt, detected,
                                              use_detections, t - start_time)
    R = body[6:15].reshape(3, 3).T  # vec(R) is column-major
    for i in range(4):
        if x[i] > 0.5 and out[i] < 0.5:  # lift-off
            out[17 + 3 * i: 20 + 3 * i] = body[0:3] + mv(R, kinematics[3 * i: 3 * i + 3])
    x[:] = out
    contact[:] = np.where(x[0:4] > 0.5, 1.0, 0.0)
    gait_state(timing, x[0:FSM_STATE_SIZE], x[_STARTED] > 0.5, x[17:29], gait_out)


@njit
def contact_schedule(timing: GaitTiming, fsm_state: np.ndarray, dt_pred: float,
                     horizon: int, out: np.ndarray) -> None:
    """The ``contact_schedule`` output (4 N, row-major ``(N, 4)``) of
    :func:`~panther_drake.control.gait.timeline`, into ``out``."""
    contact, _ = gait.timeline(timing, fsm_state, dt_pred, horizon)
    out[:] = contact.ravel()


@njit
def scheduler_reference(x: np.ndarray, body: np.ndarray, kinematics: np.ndarray,
                        command: np.ndarray, timing: GaitTiming, dt_pred: float,
                        horizon: int, mass: float, hips_B: np.ndarray, clip: float,
                        ground_z: float, impulse_fz: float, orbit: np.ndarray,
                        bounding_U: np.ndarray, out: np.ndarray) -> None:
    """The ``reference`` output into ``out``
    (:func:`~panther_drake.reference.gait_reference.assemble_reference`) from the
    scheduler's state ``x``: the desired x, y and heading of the state once initialized
    (before: the estimate's), the FSM state, the feet in W from the body state and the
    legs' ``kinematics``."""
    R = body[6:15].reshape(3, 3).T  # vec(R) is column-major
    feet_W = body[0:3] + rotate_rows(R, kinematics[0:12].reshape(4, 3))
    if x[_INIT] > 0.5:
        p_d_xy, yaw_d = x[14:16].copy(), x[_YAW]
    else:
        p_d_xy, yaw_d = body[0:2].copy(), math.atan2(R[1, 0], R[0, 0])
    gait_reference.assemble_reference(
        body, command, p_d_xy, yaw_d, x[0:FSM_STATE_SIZE].copy(), timing, feet_W, dt_pred,
        horizon, mass, hips_B, clip, ground_z, impulse_fz, orbit, bounding_U, out)


class GaitScheduler(LeafSystem):
    """Per-leg phases, guards and resets (Fig. 3.8); the contact schedule and reference
    for the MPC (Fig. 3.7).

    Input ports:
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``leg_kinematics`` (84): the legs' kinematics, for the stance feet's positions.
        ``command`` (7): ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``
            (heading frame; m/s, rad/s, m, rad); optional (default: stand still at the
            robot's nominal height).
        ``contact_detected`` (4): touchdown detections (1/0) of the contact observer; used
            by event-based gaits; optional.
    Output ports:
        ``contact_schedule`` (4 N): contact flags of step ``k`` of the horizon, row-major
            ``(N, 4)`` (from the state: no direct feedthrough).
        ``reference`` (18 (N+1) + 24 N): ``X_d``, ``U_d`` and foot positions, see
            :mod:`panther_drake.reference.gait_reference` (direct feedthrough from
            ``body_state``, ``leg_kinematics``, ``command``).
        ``contact_state`` (4): current stance (1) / swing (0) per leg (a state port).
        ``gait_state`` (24): ``[mode (4), phase s (4), mode duration T_j (4, s), lift-off
            foot positions (12, m, W)]`` (a state port; ``T_j`` includes the phase-lock
            stretch; while standing: phase 0 and duration 1 s; the lift-off positions are
            latched from the estimate when a leg enters swing, where its swing starts).

    Discrete state: the main group (:data:`STATE_SIZE`: FSM state, started and initialized
    flags, desired x, y and heading) and the ``contact_state`` and ``gait_state`` outputs
    (state output ports, written by the same update).  Periodic update at ``config.rate``.
    """

    def __init__(self, model: QuadrupedModel, gait_params: GaitParams, start_time: float,
                 horizon: int, dt_pred: float, step_clip: float,
                 config: GaitSchedulerConfig | None = None):
        """Args:
            model: the robot (mass for ``U_d``, hips for the footholds, nominal height).
            gait_params: the gait; before ``start_time`` (s) every leg is in stance.
            horizon, dt_pred: the MPC's horizon ``N`` and prediction step (s).
            step_clip: foot-placement clip of (2.17) (m), the swing controller's.
            config: the scheduler's settings.
        """
        super().__init__()
        self._config = (config or GaitSchedulerConfig()).validate()
        cfg = self._config
        gait_params.validate()
        if not (np.isfinite(start_time) and start_time >= 0.0):
            raise ValueError(f"GaitScheduler: start_time must be >= 0, got {start_time}")
        if int(horizon) != horizon or horizon < 1 or not dt_pred > 0.0:
            raise ValueError(f"GaitScheduler: need horizon >= 1 and dt_pred > 0, got "
                             f"{horizon}, {dt_pred}")
        self._gait = gait_params
        self._stand = gait.stand()
        self._timing = gait_params.timing()
        self._stand_timing = self._stand.timing()
        self._start_time = float(start_time)
        self._n, self._dt_pred = int(horizon), float(dt_pred)
        self._step_clip = float(step_clip)
        self._mass = float(model.mass)
        self._hips = model.hip_positions_B.copy()
        self._height = float(model.nominal_height)
        self._feet_z = cfg.ground_height + model.foot_radius
        self._default_command = gait_reference.default_command(self._height)
        self._impulse_fz = (gait_reference.impulse_force(self._timing, self._mass)
                            if cfg.impulse_scaling and not self._timing.is_stand else 0.0)
        self._flat_orbit = np.zeros((self._n + 1, 4))
        self._no_forces = np.zeros((0, 12))
        readonly = np.zeros(STATE_SIZE)
        readonly.setflags(write=False)  # as the Context's state values are
        self._timeline_law = specialize(contact_schedule, self._timing,
                                        readonly[0:FSM_STATE_SIZE], self._dt_pred, self._n,
                                        np.zeros(4 * self._n))
        self._reference_law = specialize(
            scheduler_reference, readonly, np.zeros(18), np.zeros(KINEMATICS_SIZE),
            np.zeros(7), self._timing, self._dt_pred, self._n, self._mass, self._hips,
            self._step_clip, self._feet_z, 0.0, self._flat_orbit, self._no_forces,
            np.zeros(gait_reference.reference_size(self._n)))
        self._bounding = None
        if cfg.bounding_reference:
            check_bound(gait_params)
            self._bounding = BoundingReference(
                t_stance=float(gait_params.t_stance[0]), t_swing=float(gait_params.t_swing[0]),
                height=self._height, shape=tuple(cfg.bounding_shape), mass=self._mass,
                inertia_yy=float(model.srb_inertia_B[1, 1]),
                half_length=float(self._hips[0, 0]))
        self._dt = 1.0 / cfg.rate
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._command = self.DeclareVectorInputPort("command", gait_reference.COMMAND_SIZE)
        self._detected = self.DeclareVectorInputPort("contact_detected", 4)
        x0 = np.zeros(STATE_SIZE)
        x0[0:FSM_STATE_SIZE] = gait.standing_state()
        self._state = self.DeclareDiscreteState(x0)
        self._contact_group = self.DeclareDiscreteState(np.ones(4))
        g0 = np.empty(GAIT_STATE_SIZE)
        gait_state(self._timing, x0[0:FSM_STATE_SIZE], False, x0[_LIFTOFF], g0)
        self._gait_group = self.DeclareDiscreteState(g0)
        self._law = specialize(scheduler_update, np.zeros(STATE_SIZE), np.zeros(18),
                               np.zeros(KINEMATICS_SIZE), np.zeros(7), 0.0,
                               self._dt, self._start_time, self._timing, np.zeros(4), True,
                               cfg.max_position_error, cfg.max_yaw_error, np.zeros(4),
                               np.zeros(GAIT_STATE_SIZE))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("contact_schedule", 4 * self._n, self._calc_schedule,
                                     {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort(
            "reference", gait_reference.reference_size(self._n), self._calc_reference,
            {self.discrete_state_ticket(self._state), self._body.ticket(),
             self._kinematics.ticket(), self._command.ticket()})
        self.DeclareStateOutputPort("contact_state", self._contact_group)
        self.DeclareStateOutputPort("gait_state", self._gait_group)

    @property
    def config(self) -> "GaitSchedulerConfig":
        return self._config

    @property
    def gait(self) -> GaitParams:
        return self._gait

    def _timing_of(self, x: np.ndarray) -> GaitTiming:
        return self._timing if x[_STARTED] > 0.5 else self._stand_timing

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # Drake hands the update the current discrete state to overwrite: the law updates
        # the main group in place and writes the two outputs' groups.
        cfg = self._config
        use_detections = self._detected.HasValue(context)
        detected = self._detected.Eval(context) if use_detections else np.zeros(4)
        command = (self._command.Eval(context) if self._command.HasValue(context)
                   else self._default_command)
        self._law(discrete_state.get_mutable_value(self._state), self._body.Eval(context),
                  self._kinematics.Eval(context), command, context.get_time(), self._dt,
                  self._start_time, self._timing, detected, use_detections,
                  cfg.max_position_error, cfg.max_yaw_error,
                  discrete_state.get_mutable_value(self._contact_group),
                  discrete_state.get_mutable_value(self._gait_group))

    def _calc_schedule(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        self._timeline_law(self._timing_of(x), x[0:FSM_STATE_SIZE], self._dt_pred, self._n,
                           output.get_mutable_value())

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        started = x[_STARTED] > 0.5
        timing = self._timing if started else self._stand_timing
        if self._bounding is not None and started:
            orbit, U = gait_reference.bounding_terms(timing, x[0:FSM_STATE_SIZE].copy(),
                                                     self._dt_pred, self._n, self._bounding)
        else:
            orbit, U = self._flat_orbit, self._no_forces
        command = (self._command.Eval(context) if self._command.HasValue(context)
                   else self._default_command)
        self._reference_law(x, self._body.Eval(context), self._kinematics.Eval(context),
                            command, timing, self._dt_pred, self._n, self._mass, self._hips,
                            self._step_clip, self._feet_z,
                            self._impulse_fz if started else 0.0, orbit, U,
                            output.get_mutable_value())


def mpc_reference_fields(reference: np.ndarray, contact_schedule: np.ndarray,
                         horizon: int) -> dict[str, np.ndarray]:
    """The keyword arguments of :class:`panther_drake.control.rf_mpc.MpcReference` from the
    ``reference`` and ``contact_schedule`` port values."""
    fields = gait_reference.unpack_reference(reference, horizon)
    c = np.asarray(contact_schedule, dtype=float)
    if c.shape != (4 * horizon,):
        raise ValueError(f"contact_schedule must have {4 * horizon} entries, got {c.shape}")
    fields["contact"] = c.reshape(horizon, 4) > 0.5
    return fields
