"""JointController (Fig. 3.7): stance GRFs through ``J^T``, swing torques per the schedule,
friction compensation (2.20), torque limits (Table 2.1); and ActuatorFriction, the
plant-side joint friction that the compensation is for."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.control.joint import JointControllerConfig, actuator_output, joint_torques
from panther_drake.robots.actuator import FrictionParams
from panther_drake.robots.panther import PantherParams


class JointController(LeafSystem):
    """Leg forces to joint torques.

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB), w_B]`` (for ``R_WB``).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
        ``stance_forces`` (12): ground reaction forces on the feet (N, W), FL, FR, HL, HR.
        ``swing_torques`` (12): joint torques of the swing legs (N m).
        ``contact_state`` (4): stance (1) / swing (0) per leg.
    Output port:
        ``joint_torques`` (12): commanded torques (N m), direct feedthrough.  Stateless.
    """

    def __init__(self, params: PantherParams | None = None,
                 config: JointControllerConfig | None = None):
        super().__init__()
        self._params = params or PantherParams()
        self._config = (config or JointControllerConfig()).validate()
        self._limits = self._config.limits()
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._forces = self.DeclareVectorInputPort("stance_forces", 12)
        self._swing = self.DeclareVectorInputPort("swing_torques", 12)
        self._contact = self.DeclareVectorInputPort("contact_state", 4)
        self.DeclareVectorOutputPort("joint_torques", 12, self._calc)

    @property
    def config(self) -> JointControllerConfig:
        return self._config

    def _calc(self, context: Context, output: BasicVector) -> None:
        x18 = np.asarray(self._body.Eval(context), dtype=float)
        if x18.shape != (18,) or not np.isfinite(x18).all():
            raise ValueError("JointController: body_state contains NaN or inf")
        joints = np.asarray(self._joints.Eval(context), dtype=float)
        R = x18[6:15].reshape(3, 3, order="F")
        output.SetFromVector(joint_torques(
            joints[:12], joints[12:], R, self._forces.Eval(context), self._swing.Eval(context),
            self._contact.Eval(context), self._params, self._config, self._limits))


class ActuatorFriction(LeafSystem):
    """Joint friction of the real actuators (2.20), between the controller and the plant.

    Input ports:
        ``joint_torques`` (12): commanded torques (N m).
        ``joint_state`` (24): the true joint state ``[q, q_dot]`` (rad, rad/s) of the plant
            (not the encoders: this is the physics, not a controller).
    Output port:
        ``actuation`` (12): ``tau - (c1 + c2 |tau|) sat(omega)`` (N m), direct feedthrough
            (see :func:`panther_drake.control.joint.actuator_output`).
    """

    def __init__(self, friction: FrictionParams | None = None):
        super().__init__()
        self._friction = friction or FrictionParams()
        self._tau = self.DeclareVectorInputPort("joint_torques", 12)
        self._x = self.DeclareVectorInputPort("joint_state", 24)
        self.DeclareVectorOutputPort("actuation", 12, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = np.asarray(self._x.Eval(context), dtype=float)
        output.SetFromVector(actuator_output(self._tau.Eval(context), x[12:], self._friction))
