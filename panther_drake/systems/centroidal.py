"""CentroidalBodyState: the body state with its angular velocity replaced by the robot's
centroidal rate (the legs' angular momentum included), a thin system around
:func:`panther_drake.dynamics.centroidal.centroidal_rate`."""

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.dynamics.centroidal import centroidal_rate
from panther_drake.jit import specialize
from panther_drake.robots.quadruped import QuadrupedModel


class CentroidalBodyState(LeafSystem):
    """``body_state`` with ``w_B + I^-1 L_legs`` in place of ``w_B``, for a single-rigid-body
    controller that should steer the robot's whole angular momentum (the legs' swing
    included) rather than the body's alone.

    Input ports:
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``joint_state`` (24): encoders ``[q, q_dot]``.
        ``contact_state`` (4): with ``swing_legs_only`` only (see ``__init__``).
    Output port:
        ``body_state`` (18): the same with the centroidal rate (rad/s, B); direct
            feedthrough, stateless.  ``I`` is the robot's composite inertia in the nominal
            stance (the model's ``inertia_B``).
    """

    def __init__(self, model: QuadrupedModel, swing_legs_only: bool = False) -> None:
        """``swing_legs_only``: count the momentum of the legs in swing only (an input port
        ``contact_state`` (4), stance 1 / swing 0, the scheduler's), for a stance
        controller whose single rigid body turns with its stance legs about their fixed
        feet: a stance leg's motion relative to the body is the body's own rotation over
        its foot, which the rigid body already models; a swing leg's is not."""
        super().__init__()
        self._legs = model.legs
        self._mass = float(model.mass)
        self._q_ref = np.asarray(model.nominal_joint_angles, dtype=float).copy()
        self._inertia_inv = np.linalg.inv(np.asarray(model.inertia_B, dtype=float))
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._contact = (self.DeclareVectorInputPort("contact_state", 4) if swing_legs_only
                         else None)
        z = np.zeros
        self._law = specialize(centroidal_rate, self._legs, z(18), z(12), z(12), self._q_ref,
                               self._mass, self._inertia_inv)
        self.DeclareVectorOutputPort("body_state", 18, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        joints = self._joints.Eval(context)
        rates = joints[12:].copy()
        if self._contact is not None:
            rates[np.repeat(self._contact.Eval(context) > 0.5, 3)] = 0.0
        output.SetFromVector(self._law(
            self._legs, np.array(self._body.Eval(context), dtype=float), joints[:12].copy(),
            rates, self._q_ref, self._mass, self._inertia_inv))
