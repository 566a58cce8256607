"""LeafSystem wrapper of :func:`panther_drake.control.joint_pd.joint_pd_torques`."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.control.joint_pd import joint_pd_torques


class JointPdController(LeafSystem):
    """Joint PD with feed-forward, saturated at the actuators' effort limits.

    Input ports:
        ``joint_state`` (2n): measured ``[q, v]`` (rad, rad/s).
        ``desired_state`` (2n): ``[q_des, v_des]``.
        ``feedforward_torque`` (n): N m.
    Output port:
        ``joint_torques`` (n): N m, direct feedthrough.
    """

    def __init__(self, kp: np.ndarray | float, kd: np.ndarray | float, effort_limit: np.ndarray):
        super().__init__()
        self._limit = np.asarray(effort_limit, dtype=float)
        n = self._limit.size
        self._kp = np.broadcast_to(np.asarray(kp, dtype=float), (n,)).copy()
        self._kd = np.broadcast_to(np.asarray(kd, dtype=float), (n,)).copy()
        if np.any(self._kp < 0) or np.any(self._kd < 0) or np.any(self._limit <= 0):
            raise ValueError("JointPdController: gains must be >= 0 and limits > 0")
        self._n = n
        self._state = self.DeclareVectorInputPort("joint_state", 2 * n)
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._ff = self.DeclareVectorInputPort("feedforward_torque", n)
        self.DeclareVectorOutputPort("joint_torques", n, self._calc_torques)

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        n = self._n
        x = self._state.Eval(context)
        xd = self._desired.Eval(context)
        output.SetFromVector(
            joint_pd_torques(x[:n], x[n:], xd[:n], xd[n:], self._ff.Eval(context),
                             self._kp, self._kd, self._limit)
        )
