"""JointController (Fig. 3.7): stance GRFs through ``J^T``, swing torques per the schedule,
friction compensation (2.20) and the torque limits, a thin system around
:mod:`panther_drake.control.joint`."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.control.joint import JointControllerConfig, joint_torques
from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel


class JointController(LeafSystem):
    """Leg forces to joint torques.

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB), w_B]`` (for ``R_WB``).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
        ``leg_kinematics`` (84): the legs' kinematics (their Jacobians).
        ``stance_forces`` (12): ground reaction forces on the feet (N, W), FL, FR, HL, HR.
        ``swing_torques`` (12): joint torques of the swing legs (N m).
        ``contact_state`` (4): stance (1) / swing (0) per leg.
    Output port:
        ``joint_torques`` (12): commanded torques (N m) within the robot's limits, direct
            feedthrough.  Stateless.
    """

    def __init__(self, model: QuadrupedModel, config: JointControllerConfig | None = None):
        super().__init__()
        self._config = (config or JointControllerConfig()).validate()
        self._friction = self._config.compensation()
        self._limits = np.asarray(model.effort_limit, dtype=float)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._forces = self.DeclareVectorInputPort("stance_forces", 12)
        self._swing = self.DeclareVectorInputPort("swing_torques", 12)
        self._contact = self.DeclareVectorInputPort("contact_state", 4)
        z = np.zeros
        self._law = specialize(joint_torques, z(18), z(KINEMATICS_SIZE), z(12), z(12), z(12),
                               z(4), self._limits, self._friction, z(12))
        self.DeclareVectorOutputPort("joint_torques", 12, self._calc)

    @property
    def config(self) -> JointControllerConfig:
        return self._config

    def _calc(self, context: Context, output: BasicVector) -> None:
        joints = self._joints.Eval(context)
        self._law(self._body.Eval(context), self._kinematics.Eval(context), joints[12:],
                  self._forces.Eval(context), self._swing.Eval(context),
                  self._contact.Eval(context), self._limits, self._friction,
                  output.get_mutable_value())
