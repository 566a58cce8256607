"""SwingLegController: swing foot trajectories to the footholds of (2.17), tracked with
workspace inverse dynamics (2.14)-(2.15) plus feedback (2.16) (a thin system around
:mod:`panther_drake.control.swing`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.control.gait import GaitParams
from panther_drake.control.swing import SwingConfig, swing_torques_into
from panther_drake.jit import specialize
from panther_drake.reference.gait_reference import COMMAND_SIZE, default_command
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.systems.gait import GAIT_STATE_SIZE


class SwingLegController(LeafSystem):
    """Joint torques of the swing legs (zero on stance legs).

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``joint_state`` (24): encoders ``[q, q_dot]``.
        ``leg_kinematics`` (84): the legs' kinematics of the same encoder sample.
        ``gait_state`` (24): ``[mode, phase, mode duration, lift-off foot positions]`` of the
            GaitScheduler.
        ``command`` (7): the user command (the desired velocity of (2.17)); optional
            (default: stand still at the body's current height).
    Output ports:
        ``swing_torques`` (12): N m, direct feedthrough from all inputs.
        ``foot_targets`` (12): desired foot positions (W, m) of the swing legs now; the
            current foot positions for stance legs.

    Stateless: each swing runs from the foot's lift-off position (latched by the FSM) to
    the foothold of (2.17) with the estimated hip velocity, refreshed at every evaluation
    (the predicted hip at touchdown moves with the body), at the lift-off height (flat
    ground).
    """

    def __init__(self, model: QuadrupedModel, gait_params: GaitParams,
                 config: SwingConfig | None = None):
        super().__init__()
        self._config = (config or SwingConfig()).validate()
        self._legs = model.legs
        self._gains = self._config.gains()
        self._t_stance = np.asarray(gait_params.validate().t_stance, dtype=float)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._gait_state = self.DeclareVectorInputPort("gait_state", GAIT_STATE_SIZE)
        self._command = self.DeclareVectorInputPort("command", COMMAND_SIZE)
        z = np.zeros
        self._law = specialize(swing_torques_into, self._legs, z(18), z(KINEMATICS_SIZE),
                               z(12), z(12), z(GAIT_STATE_SIZE), z(7), self._t_stance,
                               self._gains, z(12), z(12))
        self.DeclareVectorOutputPort("swing_torques", 12, self._calc_torques)
        self.DeclareVectorOutputPort("foot_targets", 12, self._calc_targets)

    @property
    def config(self) -> SwingConfig:
        return self._config

    def _evaluate(self, context: Context, g: np.ndarray, tau: np.ndarray,
                  targets: np.ndarray) -> None:
        """The law into ``tau`` (12) and ``targets`` (12)."""
        body = self._body.Eval(context)
        joints = self._joints.Eval(context)
        command = (self._command.Eval(context) if self._command.HasValue(context)
                   else default_command(max(float(body[2]), 1e-3)))
        self._law(self._legs, body, self._kinematics.Eval(context), joints[:12], joints[12:],
                  g, command, self._t_stance, self._gains, tau, targets)

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        g = self._gait_state.Eval(context)
        if g[0] > 0.5 and g[1] > 0.5 and g[2] > 0.5 and g[3] > 0.5:  # all in stance
            output.SetZero()
            return
        self._evaluate(context, g, output.get_mutable_value(), np.empty(12))

    def _calc_targets(self, context: Context, output: BasicVector) -> None:
        self._evaluate(context, self._gait_state.Eval(context), np.empty(12),
                       output.get_mutable_value())
