"""GaitScheduler: the finite state machine of Section 3.4.1 as a LeafSystem.

Wraps :mod:`panther_drake.control.gait_fsm` (phases, guards, resets, the contact schedule)
and :mod:`panther_drake.control.gait_reference` (``X_d``, ``U_d``, footholds).
"""


import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control import gait_fsm, gait_reference
from panther_drake.control.gait_fsm import FsmState, GaitParams
from panther_drake.estimation.complementary import leg_kinematics
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots.panther import PantherParams

_FSM, _STARTED, _INIT, _PXY, _YAW = slice(0, 12), 12, 13, slice(14, 16), 16
_STATE_SIZE = 17


@dataclass
class GaitSchedulerConfig:
    """Settings of :class:`GaitScheduler`.

    Attributes:
        gait: the gait timing (default: the stand).
        start_time: the gait starts at this time (s); before it every leg is in stance.
        horizon: MPC prediction horizon ``N_hor``: 6 (Table B.2, TrotWalk).
        dt_pred: MPC prediction step ``T_pred`` (s): 0.08 (Table B.2, TrotWalk).
        rate: FSM update rate (Hz): chosen 1 kHz, the estimator's rate (Section 3.4.2).
        mass: mass of the MPC's model for ``U_d`` (kg): 5.5 (Table 2.1).
        nominal_height: commanded CoM height when no command is connected (m): 0.20
            (DESIGN.md, author's RF-MPC code).
        max_position_error: the desired x, y are integrated from the commanded velocity and
            kept within this distance of the estimate (m): chosen 0.05 so that a pushed or
            slow robot is not asked to catch up more than a few centimetres.
        max_yaw_error: the same for the heading (rad): chosen 0.2.
        impulse_scaling: reference forces whose average over a period is the weight
            (see :func:`~panther_drake.control.gait_reference.build_reference`); chosen
            False (the weight shared by the stance legs).
        bounding_reference: take ``X_d`` (height, pitch and their rates) and ``U_d`` from
            the planar bounding reference of Section 3.3.5
            (:class:`~panther_drake.reference.bounding.BoundingReference`: Bezier force
            profiles, impulse scaling) phased by the FSM; for bounds only (front and
            hind pairs half a period apart).  Default False.
        bounding_shape: Bezier coefficients of that reference's force profile (its
            default, chosen: zero at touchdown and lift-off).
        step_clip: foot-placement clip (m): 0.15 (DESIGN.md).
        ground_height: height of the flat ground for the footholds (m): chosen 0.0.
    """

    gait: GaitParams = field(default_factory=gait_fsm.stand)
    start_time: float = 0.0
    horizon: int = 6  # Table B.2
    dt_pred: float = 0.08  # Table B.2
    rate: float = 1000.0  # chosen
    mass: float = 5.5  # Table 2.1
    nominal_height: float = 0.20  # DESIGN.md
    max_position_error: float = 0.05  # chosen
    max_yaw_error: float = 0.2  # chosen
    impulse_scaling: bool = False  # chosen
    bounding_reference: bool = False  # Section 3.3.5
    bounding_shape: list[float] = field(
        default_factory=lambda: list(BoundingReference.shape))  # chosen
    step_clip: float = 0.15  # DESIGN.md
    ground_height: float = 0.0  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "GaitSchedulerConfig":
        self.gait.validate()
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"GaitSchedulerConfig.horizon must be a positive integer, got "
                             f"{self.horizon}")
        for name in ("dt_pred", "rate", "mass", "nominal_height", "max_position_error",
                     "max_yaw_error", "step_clip"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"GaitSchedulerConfig.{name} must be positive, got {value}")
        if not (np.isfinite(self.start_time) and self.start_time >= 0.0):
            raise ValueError("GaitSchedulerConfig.start_time must be >= 0")
        shape = np.asarray(self.bounding_shape, dtype=float)
        if shape.ndim != 1 or shape.size < 2 or not np.isfinite(shape).all() or \
                shape.mean() <= 0.0:
            raise ValueError("GaitSchedulerConfig.bounding_shape must be >= 2 finite Bezier "
                             f"coefficients with a positive mean, got {self.bounding_shape}")
        return self

    def check_bound(self) -> None:
        """With ``bounding_reference``, the gait must be a bound: equal stance and swing
        times (``T_sw >= T_st``), the front and hind pairs half a period apart."""
        if not self.bounding_reference:
            return
        g = self.gait
        front, hind = np.asarray(g.offset[:2]), np.asarray(g.offset[2:])
        T = float(g.period[0])
        if g.is_stand or np.ptp(g.t_stance) > 0 or np.ptp(g.t_swing) > 0 or \
                np.ptp(front) > 0 or np.ptp(hind) > 0 or g.t_swing[0] < g.t_stance[0] or \
                abs(np.mod(hind[0] - front[0], T) - 0.5 * T) > 1e-9:
            raise ValueError("GaitSchedulerConfig.bounding_reference needs a bound: equal "
                             "stance and swing times (T_sw >= T_st), front and hind pairs "
                             f"half a period apart; got {g}")


class GaitScheduler(LeafSystem):
    """Per-leg phases, guards and resets (Fig. 3.8); the contact schedule and reference
    for the MPC (Fig. 3.7).

    Input ports:
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``joint_state`` (24): encoders ``[q, q_dot]``, for the stance feet's positions.
        ``command`` (7): ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``
            (heading frame; m/s, rad/s, m, rad); optional (default: stand still at
            ``nominal_height``).
        ``contact_detected`` (4): touchdown detections (1/0) of the contact observer; used
            by event-based gaits; optional.
    Output ports:
        ``contact_schedule`` (4 N): contact flags of step ``k`` of the horizon, row-major
            ``(N, 4)`` (from the state: no direct feedthrough).
        ``reference`` (18 (N+1) + 24 N): ``X_d``, ``U_d`` and foot positions, see
            :mod:`panther_drake.control.gait_reference` (direct feedthrough from
            ``body_state``, ``joint_state``, ``command``).
        ``contact_state`` (4): current stance (1) / swing (0) per leg (a state port).
        ``gait_state`` (12): ``[mode (4), phase s (4), mode duration T_j (4, s)]`` (a state
            port; ``T_j`` includes the phase-lock stretch; while standing: phase 0 and
            duration 1 s).

    Discrete state: group 0 (17): FSM mode (4), dwell (4) and stretch (4)
    (:class:`FsmState`), started flag, initialized flag, desired x, y (2) and heading (1);
    groups 1 (4) and 2 (12): the ``contact_state`` and ``gait_state`` outputs of group 0
    (state output ports, see :meth:`derived_outputs`).  Periodic update at
    ``config.rate``, on floats; the gait clock of the phase lock is ``t - start_time``.
    """

    def __init__(self, params: PantherParams | None = None,
                 config: GaitSchedulerConfig | None = None):
        super().__init__()
        self._params = params or PantherParams()
        self._config = (config or GaitSchedulerConfig()).validate()
        cfg = self._config
        n = int(cfg.horizon)
        self._n = n
        self._stand = gait_fsm.stand()
        self._t_stance = np.asarray(cfg.gait.t_stance, dtype=float)
        self._t_swing = np.asarray(cfg.gait.t_swing, dtype=float)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._command = self.DeclareVectorInputPort("command", gait_reference.COMMAND_SIZE)
        self._detected = self.DeclareVectorInputPort("contact_detected", 4)
        x0 = np.zeros(_STATE_SIZE)
        x0[_FSM] = gait_fsm.standing_state().to_vector()
        self._bounding = None
        cfg.check_bound()
        if cfg.bounding_reference:
            g = cfg.gait
            self._bounding = BoundingReference(
                t_stance=float(g.t_stance[0]), t_swing=float(g.t_swing[0]),
                height=cfg.nominal_height, shape=tuple(cfg.bounding_shape), mass=cfg.mass,
                half_length=float(self._params.hip_position("FL")[0]))
        self._state = self.DeclareDiscreteState(x0)
        # ``contact_state`` and ``gait_state``, pure functions of the FSM state read by
        # 1 kHz systems, are kept in discrete state groups of their own, written by the
        # same update (state output ports: no Python callback per evaluation).  Initial
        # values: those of ``x0`` (standing, not started); whoever sets the main group by
        # hand must set them from :meth:`derived_outputs` (the update does).  The
        # contact schedule, read only at the MPC rate, stays a cached output of the state.
        self._consts = gait_fsm.GaitConstants.of(cfg.gait)
        self._stand_consts = gait_fsm.GaitConstants.of(self._stand)
        contact0, gait0 = self.derived_outputs(x0)
        self._contact_group = self.DeclareDiscreteState(contact0)
        self._gait_group = self.DeclareDiscreteState(gait0)
        self._dt = 1.0 / cfg.rate
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self._schedule_port = self.DeclareVectorOutputPort(
            "contact_schedule", 4 * n, self._calc_schedule,
            {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("reference", gait_reference.reference_size(n),
                                     self._calc_reference)
        self.DeclareStateOutputPort("contact_state", self._contact_group)
        self.DeclareStateOutputPort("gait_state", self._gait_group)

    @property
    def config(self) -> "GaitSchedulerConfig":
        return self._config

    # --- helpers --------------------------------------------------------------------------
    def _gait(self, x: np.ndarray) -> GaitParams:
        return self._config.gait if x[_STARTED] > 0.5 else self._stand

    def _fsm(self, context: Context) -> tuple[np.ndarray, FsmState, GaitParams]:
        x = context.get_discrete_state(self._state).get_value()
        return x, FsmState.from_vector(x[_FSM]), self._gait(x)

    def _command_value(self, context: Context) -> np.ndarray:
        if self._command.HasValue(context):
            return gait_reference.check_command(self._command.Eval(context))
        return gait_reference.default_command(self._config.nominal_height)

    def _body_value(self, context: Context) -> np.ndarray:
        x18 = np.asarray(self._body.Eval(context), dtype=float)
        if not np.isfinite(x18).all():
            raise ValueError("GaitScheduler: body_state contains NaN or inf")
        return x18

    # --- update -----------------------------------------------------------------------------
    def derived_outputs(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``contact_state`` (4) and ``gait_state`` (12) of a value ``x`` (17) of the main
        state group (float fast paths; the reference functions are ``mode > 0.5`` and
        :func:`~panther_drake.control.gait_fsm.phase` with
        :func:`~panther_drake.control.gait_fsm.mode_duration`)."""
        xs = np.asarray(x, dtype=float).tolist()
        mode, dwell, stretch = xs[0:4], xs[4:8], xs[8:12]
        contact = [1.0 if m > 0.5 else 0.0 for m in mode]
        g = gait_fsm.gait_state_floats(self._consts, mode, dwell, stretch,
                                       xs[_STARTED] > 0.5)
        return np.array(contact), np.array(g)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        """One FSM step at ``config.rate`` on floats: the desired x, y integrated from the
        commanded velocity (clipped to ``max_position_error`` around the estimate), the
        heading from the yaw rate (clipped to ``max_yaw_error``), then
        :func:`~panther_drake.control.gait_fsm.step_floats` (the reference is
        :func:`~panther_drake.control.gait_fsm.step`) and the derived outputs."""
        cfg = self._config
        x = context.get_discrete_state(self._state).get_value().tolist()
        xb = self._body.Eval(context).tolist()
        if not all(math.isfinite(v) for v in xb):
            raise ValueError("GaitScheduler: body_state contains NaN or inf")
        cmd = (gait_reference.command_floats(self._command.Eval(context))
               if self._command.HasValue(context)
               else gait_reference.default_command(cfg.nominal_height).tolist())
        yaw_body = math.atan2(xb[7], xb[6])  # yaw_of(R): R[1, 0], R[0, 0] (column-major)
        if x[_INIT] < 0.5:
            x[14], x[15] = xb[0], xb[1]
            x[_YAW] = yaw_body - cmd[6]  # heading without the yaw offset
            x[_INIT] = 1.0
        else:  # integrate the commanded velocity, kept near the estimate
            dt = self._dt
            c, s_ = math.cos(x[_YAW]), math.sin(x[_YAW])
            p0 = x[14] + (c * cmd[0] - s_ * cmd[1]) * dt
            p1 = x[15] + (s_ * cmd[0] + c * cmd[1]) * dt
            e0, e1 = p0 - xb[0], p1 - xb[1]
            norm = math.sqrt(e0 * e0 + e1 * e1)
            if norm > cfg.max_position_error:
                scale = cfg.max_position_error / norm
                p0, p1 = xb[0] + e0 * scale, xb[1] + e1 * scale
            x[14], x[15] = p0, p1
            # The heading state excludes the commanded yaw offset (the reference adds
            # it back), so compare it with the estimated yaw less that offset.
            yaw = yaw_body - cmd[6]
            a = x[_YAW] + cmd[2] * dt - yaw
            yaw_err = math.atan2(math.sin(a), math.cos(a))  # wrapped to (-pi, pi]
            x[_YAW] = yaw + min(max(yaw_err, -cfg.max_yaw_error), cfg.max_yaw_error)
        t = context.get_time()
        if x[_STARTED] < 0.5:
            if t >= cfg.start_time - 1e-9:
                x[_FSM] = gait_fsm.initial_state(cfg.gait).to_vector().tolist()
                x[_STARTED] = 1.0
        else:
            touchdown = (self._detected.Eval(context).tolist()
                         if self._detected.HasValue(context) else None)
            mode, dwell, stretch = gait_fsm.step_floats(
                self._consts, x[0:4], x[4:8], x[8:12], self._dt, touchdown,
                clock=t - cfg.start_time)
            x[_FSM] = mode + dwell + stretch
        value = np.array(x)
        discrete_state.set_value(self._state, value)
        contact, g = self.derived_outputs(value)
        discrete_state.set_value(self._contact_group, contact)
        discrete_state.set_value(self._gait_group, g)

    # --- outputs ---------------------------------------------------------------------------
    def _calc_schedule(self, context: Context, output: BasicVector) -> None:
        """The contact schedule (N, 4) row-major:
        :func:`~panther_drake.control.gait_fsm.timeline_floats` (the reference is
        :func:`~panther_drake.control.gait_fsm.contact_schedule`), the stand's before the
        gait starts."""
        xs = context.get_discrete_state(self._state).get_value().tolist()
        consts = self._consts if xs[_STARTED] > 0.5 else self._stand_consts
        schedule, _ = gait_fsm.timeline_floats(consts, xs[0:4], xs[4:8], xs[8:12],
                                               float(self._config.dt_pred), self._n)
        output.SetFromVector(np.array(schedule))

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        cfg = self._config
        x, state, gait = self._fsm(context)
        x18 = self._body_value(context)
        joints = np.asarray(self._joints.Eval(context), dtype=float)
        kin = leg_kinematics(joints[:12], joints[12:], self._params)
        R = x18[6:15].reshape(3, 3, order="F")
        feet_W = x18[:3] + kin.p_BF @ R.T
        if x[_INIT] > 0.5:
            p_d_xy, yaw_d = x[_PXY], float(x[_YAW])
        else:
            p_d_xy, yaw_d = x18[:2], gait_reference.yaw_of(R)
        schedule = self._schedule_port.Eval(context).reshape(self._n, 4)
        output.SetFromVector(gait_reference.build_reference(
            x18, self._command_value(context), p_d_xy, yaw_d, schedule, state, gait, feet_W,
            cfg.dt_pred, cfg.mass, self._params, cfg.step_clip,
            cfg.ground_height + self._params.foot_radius, cfg.impulse_scaling,
            self._bounding if x[_STARTED] > 0.5 else None))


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
