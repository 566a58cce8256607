"""The joint controller of Fig. 3.7: leg forces to joint torques, friction compensation
(2.20)-(2.21) and the robot's torque limits.

Stance legs: the MPC's ground reaction force ``f_i`` (W, the force the ground exerts on
foot ``i``) is produced by the joint torques ``tau_i = -J_i^T R_WB^T f_i`` (``J_i`` the foot
Jacobian relative to B, in B: at rest the leg must push the ground with ``-f_i``).  Swing
legs take the swing controller's torques.  The commanded motor torque is then corrected for
friction, ``tau_out = tau_motor + tau_f`` (2.20), and saturated at the actuators' limits.
Units SI.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from panther_drake.jit import all_finite, njit
from panther_drake.math.small import mtv_rows, unrotate_rows
from panther_drake.robots.actuator import FrictionParams, friction_torque


@dataclass
class JointControllerConfig:
    """Friction compensation of the joint controller.

    Attributes:
        compensate_friction: add ``tau_f`` of (2.20).
        friction_c1, friction_c2, friction_omega_thr: the controller's model of (2.20)
            (N m, -, rad/s); the thesis gives none, so the defaults equal
            :class:`~panther_drake.robots.actuator.FrictionParams`'s (not thesis values).
        friction_load_abs: use ``|tau_motor|`` in the load term, ``(c1 + c2 |tau|) sat``,
            instead of the printed ``c2 tau sat`` of (2.20).  The two agree where
            ``tau >= 0``; for ``tau < 0`` the printed load term has the other sign, also
            while the motor drives backward (``tau, omega < 0``): against the plant's
            friction (:func:`~panther_drake.robots.actuator.actuator_output`, the
            ``|tau|`` form) it then leaves ``c2 (c1 + (2 - c2) |tau|)`` uncompensated at
            ``|sat| = 1``, more than no compensation once ``|tau| > c1 / c2``.  Default
            False: the thesis' form.
    """

    compensate_friction: bool = True
    friction_c1: float = FrictionParams.c1
    friction_c2: float = FrictionParams.c2
    friction_omega_thr: float = FrictionParams.omega_thr
    friction_load_abs: bool = False

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "JointControllerConfig":
        FrictionParams(self.friction_c1, self.friction_c2, self.friction_omega_thr)
        return self

    def compensation(self) -> "FrictionCompensation":
        """The numbers of the compensation, for the compiled law."""
        self.validate()
        return FrictionCompensation(bool(self.compensate_friction), float(self.friction_c1),
                                    float(self.friction_c2), float(self.friction_omega_thr),
                                    bool(self.friction_load_abs))


class FrictionCompensation(NamedTuple):
    """:class:`JointControllerConfig` as numbers, for numba."""

    enabled: bool
    c1: float
    c2: float
    omega_thr: float
    load_abs: bool


@njit
def joint_torques(x18: np.ndarray, kinematics: np.ndarray, v: np.ndarray,
                  forces_W: np.ndarray, swing: np.ndarray, contact: np.ndarray,
                  limits: np.ndarray, friction: FrictionCompensation,
                  out: np.ndarray) -> None:
    """The commanded joint torques (12, N m), written into ``out``.

    Args:
        x18: the estimated body state (for ``R_WB``).
        kinematics: the legs' kinematics vector (84; the Jacobians are used).
        v: joint rates (12, rad/s), for the friction's speed.
        forces_W: the ground reaction forces on the feet (12 = 4 x 3, N, W).
        swing: the swing legs' torques (12, N m).
        contact: legs in stance (4, 1/0): they produce ``-J^T R^T f``, the others swing.
        limits: torque limits (12, N m).
        friction: the compensation of (2.20).

    Raises:
        ValueError: NaN or inf in an input.
    """
    if not (all_finite(x18) and all_finite(kinematics) and all_finite(v)
            and all_finite(forces_W) and all_finite(swing) and all_finite(contact)):
        raise ValueError("joint controller: an input contains NaN or inf")
    R = x18[6:15].reshape(3, 3).T  # vec(R) is column-major
    J = kinematics[12:48].reshape(4, 3, 3)
    f = np.ascontiguousarray(forces_W).reshape(4, 3)
    stance = -mtv_rows(J, unrotate_rows(R, f))  # -J^T R^T f for all legs
    tau = out
    tau[:] = swing
    for i in range(4):
        if contact[i] > 0.5:
            tau[3 * i: 3 * i + 3] = stance[i]
    for k in range(12):
        if friction.enabled:
            load = abs(tau[k]) if friction.load_abs else tau[k]
            tau[k] += friction_torque(v[k], load, friction.c1, friction.c2,
                                      friction.omega_thr)  # (2.20)
        tau[k] = min(max(tau[k], -limits[k]), limits[k])
