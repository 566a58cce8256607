"""SwingLegController: swing foot trajectories to footholds (2.17), tracked with workspace
inverse dynamics (2.14)-(2.15) plus feedback (2.16)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control import gait_fsm, gait_reference
from panther_drake.control.gait_fsm import GaitParams
from panther_drake.control.swing import (
    LegDynamics,
    SwingConfig,
    swing_leg_torque,
    swing_trajectory,
    world_to_body_trajectory,
)
from panther_drake.estimation.complementary import leg_kinematics
from panther_drake.robots.panther import PantherParams


class SwingLegController(LeafSystem):
    """Joint torques of the swing legs (zero on stance legs).

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``joint_state`` (24): encoders ``[q, q_dot]``.
        ``gait_state`` (12): ``[mode, phase, mode duration]`` of the GaitScheduler.
        ``command`` (7): the user command (the desired velocity of (2.17)); optional
            (default: stand still at the body's current height).
    Output ports:
        ``swing_torques`` (12): N m, direct feedthrough from all inputs.
        ``foot_targets`` (12): desired foot positions (W, m) of the swing legs now; the
            current foot positions for stance legs.

    Discrete state (16): lift-off positions of the feet (4 x 3, W), latched when a leg
    enters swing, and the previous modes (4).  Periodic update at ``rate``.

    The foothold follows (2.17) with the estimated hip velocity; it is refreshed at every
    evaluation (the predicted hip at touchdown moves with the body), at the lift-off height
    (flat-ground assumption).
    """

    def __init__(self, params: PantherParams | None = None, config: SwingConfig | None = None,
                 gait: GaitParams | None = None, rate: float = 1000.0):
        super().__init__()
        self._params = params or PantherParams()
        self._config = (config or SwingConfig()).validate()
        self._gait = (gait or gait_fsm.stand()).validate()
        if not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"SwingLegController: rate must be positive, got {rate}")
        self._dynamics = LegDynamics(self._params)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._gait_state = self.DeclareVectorInputPort("gait_state", 12)
        self._command = self.DeclareVectorInputPort("command", gait_reference.COMMAND_SIZE)
        x0 = np.r_[np.zeros(12), np.ones(4)]
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, 0.0, self._update)
        self.DeclareVectorOutputPort("swing_torques", 12, self._calc_torques)
        self.DeclareVectorOutputPort("foot_targets", 12, self._calc_targets)

    @property
    def config(self) -> SwingConfig:
        return self._config

    def _inputs(self, context: Context):
        x18 = np.asarray(self._body.Eval(context), dtype=float)
        joints = np.asarray(self._joints.Eval(context), dtype=float)
        g = np.asarray(self._gait_state.Eval(context), dtype=float)
        for name, value in (("body_state", x18), ("joint_state", joints), ("gait_state", g)):
            if not np.isfinite(value).all():
                raise ValueError(f"SwingLegController: {name} contains NaN or inf")
        return x18, joints, g

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._state).get_value().copy()
        x18, joints, g = self._inputs(context)
        mode = g[:4]
        lift = (mode < 0.5) & (x[12:16] > 0.5)
        if np.any(lift):
            kin = leg_kinematics(joints[:12], joints[12:], self._params)
            R = x18[6:15].reshape(3, 3, order="F")
            feet_W = x18[:3] + kin.p_BF @ R.T
            lifted = x[:12].reshape(4, 3)
            lifted[lift] = feet_W[lift]
            x[:12] = lifted.ravel()
        x[12:16] = mode
        discrete_state.set_value(self._state, x)

    def _desired(self, context: Context, x18: np.ndarray, joints: np.ndarray,
                 g: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
        """Desired foot (p, v, a) in W per leg, ``None`` for stance legs."""
        cfg = self._config
        mode, phase, duration = g[:4], g[4:8], g[8:12]
        if np.all(mode > 0.5):
            return [None] * 4
        x = context.get_discrete_state(self._state).get_value()
        lifted = x[:12].reshape(4, 3).copy()
        just_lifted = (mode < 0.5) & (x[12:16] > 0.5)  # before this step's latch
        R = x18[6:15].reshape(3, 3, order="F")
        if np.any(just_lifted):
            kin = leg_kinematics(joints[:12], joints[12:], self._params)
            lifted[just_lifted] = (x18[:3] + kin.p_BF @ R.T)[just_lifted]
        if self._command.HasValue(context):
            cmd = gait_reference.check_command(self._command.Eval(context))
        else:
            cmd = gait_reference.default_command(max(float(x18[2]), 1e-3))
        t_sw = np.where(duration > 0.0, duration, 1.0)
        t_remaining = np.maximum((1.0 - phase) * t_sw, 0.0)
        holds = gait_reference.footholds(
            x18, cmd, gait_reference.yaw_of(R), t_remaining,
            np.asarray(self._gait.t_stance, dtype=float), self._params, cfg.step_clip, 0.0)
        out: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = []
        for i in range(4):
            if mode[i] > 0.5:
                out.append(None)
                continue
            target = holds[i].copy()
            target[2] = lifted[i, 2]
            out.append(swing_trajectory(lifted[i], target, cfg.apex_height, float(t_sw[i]),
                                        float(phase[i]), cfg.touchdown_speed))
        return out

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        if np.all(self._gait_state.Eval(context)[:4] > 0.5):  # every leg in stance
            output.SetFromVector(np.zeros(12))
            return
        x18, joints, g = self._inputs(context)
        desired = self._desired(context, x18, joints, g)
        tau = np.zeros(12)
        if any(d is not None for d in desired):
            terms = self._dynamics.terms(joints[:12], joints[12:],
                                         np.array([d is not None for d in desired]))
            R = x18[6:15].reshape(3, 3, order="F")
            for i, d in enumerate(desired):
                if d is None:
                    continue
                p_B, v_B, a_B = world_to_body_trajectory(*d, x18[:3], x18[3:6], R, x18[15:18])
                tau[3 * i: 3 * i + 3] = swing_leg_torque(terms[i], p_B, v_B, a_B, self._config)
        output.SetFromVector(tau)

    def _calc_targets(self, context: Context, output: BasicVector) -> None:
        x18, joints, g = self._inputs(context)
        desired = self._desired(context, x18, joints, g)
        kin = leg_kinematics(joints[:12], joints[12:], self._params)
        R = x18[6:15].reshape(3, 3, order="F")
        feet_W = x18[:3] + kin.p_BF @ R.T
        out = np.array([feet_W[i] if d is None else d[0] for i, d in enumerate(desired)])
        output.SetFromVector(out.ravel())
