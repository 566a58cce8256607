"""LegKinematics: the legs' kinematics of the encoder sample, computed once per sample and
shared by every controller that needs them (a thin system around
:mod:`panther_drake.robots.kinematics`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE, leg_kinematics
from panther_drake.robots.quadruped import QuadrupedModel


class LegKinematics(LeafSystem):
    """Foot positions, Jacobians, velocities, bias accelerations and shank rates.

    Input port:
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
    Output port:
        ``leg_kinematics`` (84): ``[p_BF (12), J (36), v_BF (12), J_dot q_dot (12),
            w_BS (12)]`` relative to B, in B (see
            :func:`~panther_drake.robots.kinematics.unpack_kinematics`); direct
            feedthrough, cached by Drake until the encoder sample changes.  Stateless.
    """

    def __init__(self, model: QuadrupedModel):
        super().__init__()
        self._legs = model.legs
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._law = specialize(leg_kinematics, self._legs, np.zeros(12), np.zeros(12),
                               np.zeros(KINEMATICS_SIZE))
        self.DeclareVectorOutputPort("leg_kinematics", KINEMATICS_SIZE, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        joints = self._joints.Eval(context)
        self._law(self._legs, joints[:12], joints[12:], output.get_mutable_value())
