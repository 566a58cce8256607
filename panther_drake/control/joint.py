"""The joint controller of Fig. 3.7: leg forces to joint torques, friction compensation
(2.20)-(2.21) and the torque limits of Table 2.1.

Stance legs: the MPC's ground reaction force ``f_i`` (W, the force the ground exerts on
foot ``i``) is produced by the joint torques ``tau_i = -J_i^T R_WB^T f_i`` (``J_i`` the foot
Jacobian relative to B, in B: at rest the leg must push the ground with ``-f_i``).  Swing
legs take the swing controller's torques.  The commanded motor torque is then corrected
for friction, ``tau_out = tau_motor + tau_f`` (2.20), and saturated.  Units SI.
"""


from dataclasses import dataclass

import numpy as np

from panther_drake.control.leg_kinematics import feet_and_jacobians
from panther_drake.robots.actuator import FrictionParams, friction_compensation
from panther_drake.robots.panther import PantherParams


@dataclass
class JointControllerConfig:
    """Friction compensation and torque limits.

    Attributes:
        compensate_friction: add ``tau_f`` of (2.20).
        friction_c1, friction_c2, friction_omega_thr: the controller's model of (2.20)
            (N m, -, rad/s); the thesis gives none, so the defaults equal
            :class:`~panther_drake.robots.actuator.FrictionParams`'s (not thesis values).
        friction_load_abs: use ``|tau_motor|`` in the load term, ``(c1 + c2 |tau|) sat``,
            instead of the printed ``c2 tau sat`` of (2.20).  The two agree while the motor
            drives (``tau`` and ``omega`` of one sign); while it brakes the printed form
            lowers the friction estimate.  Default False: the thesis' form.
        abad_limit, leg_limit: torque limits (N m), Table 2.1 (8.41 ABAD, 9.811 HIP/KNEE).
    """

    compensate_friction: bool = True
    friction_c1: float = FrictionParams.c1
    friction_c2: float = FrictionParams.c2
    friction_omega_thr: float = FrictionParams.omega_thr
    friction_load_abs: bool = False
    abad_limit: float = 8.41  # Table 2.1
    leg_limit: float = 9.811  # Table 2.1

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "JointControllerConfig":
        FrictionParams(self.friction_c1, self.friction_c2, self.friction_omega_thr)
        if not (self.abad_limit > 0.0 and self.leg_limit > 0.0):
            raise ValueError("JointControllerConfig: torque limits must be positive")
        return self

    def friction(self) -> FrictionParams:
        return FrictionParams(self.friction_c1, self.friction_c2, self.friction_omega_thr)

    def limits(self) -> np.ndarray:
        """Per-joint torque limits (12, N m) in the order FL, FR, HL, HR x ABAD, HIP, KNEE."""
        return np.tile([self.abad_limit, self.leg_limit, self.leg_limit], 4)


def _check(name: str, x: np.ndarray, n: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (n,) or not np.isfinite(x).all():
        raise ValueError(f"{name} must be {n} finite numbers, got shape {x.shape}")
    return x


def stance_torques(q: np.ndarray, R_WB: np.ndarray, forces_W: np.ndarray,
                   params: PantherParams) -> np.ndarray:
    """Joint torques (12, N m) producing the ground reaction forces ``forces_W`` (12 = 4 x
    3, N, in W, on the feet) at joint angles ``q`` (12, rad): ``-J_i^T R^T f_i`` per leg."""
    q = _check("q", q, 12)
    f = _check("stance forces", forces_W, 12).reshape(4, 3)
    R = np.asarray(R_WB, dtype=float)
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise ValueError("R_WB must be a finite 3x3 matrix")
    _, J = feet_and_jacobians(q, params)
    f_B = f @ R  # rows R^T f_i
    return -np.einsum("lji,lj->li", J, f_B).ravel()


def merge_torques(stance: np.ndarray, swing: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Per leg: stance torques where ``contact[i]`` (4, truthy) and swing torques otherwise."""
    stance = _check("stance torques", stance, 12)
    swing = _check("swing torques", swing, 12)
    c = _check("contact", contact, 4) > 0.5
    return np.where(np.repeat(c, 3), stance, swing)


def joint_torques(q: np.ndarray, v: np.ndarray, R_WB: np.ndarray, forces_W: np.ndarray,
                  swing: np.ndarray, contact: np.ndarray, params: PantherParams,
                  config: JointControllerConfig,
                  limits: np.ndarray | None = None) -> np.ndarray:
    """The commanded joint torques (12, N m): merged stance/swing motor torques, friction
    compensation ``tau_motor + tau_f(v, tau_motor)`` (2.20) with the joint rates ``v``
    (rad/s), clipped to the limits of Table 2.1 (``limits``: ``config.limits()``,
    precomputed for speed)."""
    v = _check("v", v, 12)
    tau = merge_torques(stance_torques(q, R_WB, forces_W, params), swing, contact)
    if config.compensate_friction:
        load = np.abs(tau) if config.friction_load_abs else tau
        tau = tau + friction_compensation(v, load, config.friction_c1, config.friction_c2,
                                          config.friction_omega_thr)
    lim = config.limits() if limits is None else limits
    return np.clip(tau, -lim, lim)


def actuator_output(tau_cmd: np.ndarray, v: np.ndarray, friction: FrictionParams) -> np.ndarray:
    """What a joint with friction delivers for a command ``tau_cmd`` (N m) at rate ``v``
    (rad/s): ``tau_cmd - (c1 + c2 |tau_cmd|) sat(v)``.  The plant-side friction model: the
    friction of (2.20) in its dissipative form (the load term uses ``|tau|`` so that the
    friction always opposes the motion; it equals (2.20) while the motor drives)."""
    tau_cmd = _check("tau_cmd", tau_cmd, 12)
    v = _check("v", v, 12)
    return tau_cmd - friction_compensation(v, np.abs(tau_cmd), friction.c1, friction.c2,
                                           friction.omega_thr)
