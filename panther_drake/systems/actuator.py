"""ActuatorFriction: the joints' friction (2.20) between the controller and the plant (the
physics the joint controller's compensation is for), a thin system around
:func:`panther_drake.robots.actuator.actuator_output`."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.jit import specialize
from panther_drake.robots.actuator import FrictionParams, actuator_output_into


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
