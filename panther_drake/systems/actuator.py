"""The actuators between the controller and the plant: ``MotorTorqueSpeed``, the DC motors'
torque-speed line (:func:`panther_drake.robots.actuator.available_torque`), and
``ActuatorFriction``, the joints' friction (2.20) (the physics the joint controller's
compensation is for, :func:`panther_drake.robots.actuator.actuator_output`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.jit import specialize
from panther_drake.robots.actuator import (
    FrictionParams,
    actuator_output_into,
    available_torque_into,
)


class ActuatorFriction(LeafSystem):
    """Joint friction of the real actuators (2.20).

    Input ports:
        ``joint_torques`` (n): commanded torques (N m).
        ``joint_state`` (2 n): the true joint state ``[q, q_dot]`` (rad, rad/s) of the plant
            (not the encoders: this is the physics, not a controller).
    Output port:
        ``actuation`` (n): ``tau - (c1 + c2 |tau|) sat(omega)`` (N m), direct feedthrough.
    """

    def __init__(self, friction: FrictionParams | None = None, num_joints: int = 12):
        super().__init__()
        f = friction or FrictionParams()
        self._c = (float(f.c1), float(f.c2), float(f.omega_thr))
        self._n = int(num_joints)
        self._tau = self.DeclareVectorInputPort("joint_torques", self._n)
        self._x = self.DeclareVectorInputPort("joint_state", 2 * self._n)
        self._law = specialize(actuator_output_into, np.zeros(self._n), np.zeros(self._n),
                               *self._c, np.zeros(self._n))
        self.DeclareVectorOutputPort("actuation", self._n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        c1, c2, omega_thr = self._c
        self._law(self._tau.Eval(context), self._x.Eval(context)[self._n:], c1, c2, omega_thr,
                  output.get_mutable_value())


class MotorTorqueSpeed(LeafSystem):
    """The DC motors' torque-speed line: motoring, the torque available falls linearly from
    the stall torque ``tau_max`` at rest to zero at the no-load speed ``w_max``; braking, the
    full ``tau_max`` (:func:`~panther_drake.robots.actuator.available_torque_into`).
    ``tau_max`` (N m) and ``w_max`` (rad/s) per joint, positive (``inf``: no limit).

    Input ports:
        ``joint_torques`` (n): commanded torques (N m).
        ``joint_state`` (2 n): the true joint state ``[q, q_dot]`` (rad, rad/s) of the plant.
    Output port:
        ``actuation`` (n): the torques the motors deliver (N m), direct feedthrough.
    """

    def __init__(self, tau_max, w_max):
        super().__init__()
        self._tau_max = np.array(tau_max, dtype=float).ravel()
        self._w_max = np.array(w_max, dtype=float).ravel()
        self._n = self._tau_max.size
        if (self._w_max.size != self._n or not np.all(self._tau_max > 0)
                or not np.all(self._w_max > 0)):
            raise ValueError("MotorTorqueSpeed: tau_max and w_max must be positive (inf: no "
                             "limit) and of one length")
        self._tau = self.DeclareVectorInputPort("joint_torques", self._n)
        self._x = self.DeclareVectorInputPort("joint_state", 2 * self._n)
        self._law = specialize(available_torque_into, np.zeros(self._n), np.zeros(self._n),
                               self._tau_max, self._w_max, np.zeros(self._n))
        self.DeclareVectorOutputPort("actuation", self._n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        self._law(self._tau.Eval(context), self._x.Eval(context)[self._n:], self._tau_max,
                  self._w_max, output.get_mutable_value())
