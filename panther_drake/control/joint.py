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
from panther_drake.robots.actuator import FrictionParams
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


def _friction_term(v: np.ndarray, load: np.ndarray, c1: float, c2: float,
                   omega_thr: float) -> np.ndarray:
    """``tau_f = (c1 + c2 load) sat(v)`` of (2.20) with the relaxed sign (2.21), the same
    arithmetic as :func:`panther_drake.robots.actuator.friction_compensation` on arrays
    (``min(max(., -1), 1)`` equals its ``clip`` for finite inputs) without its per-call
    checks, which the config's validation has already done (1 kHz path)."""
    sat = np.minimum(np.maximum(v / omega_thr, -1.0), 1.0)
    return (c1 + c2 * load) * sat


def stance_torques(q: np.ndarray, R_WB: np.ndarray, forces_W: np.ndarray,
                   params: PantherParams) -> np.ndarray:
    """Joint torques (12, N m) producing the ground reaction forces ``forces_W`` (12 = 4 x
    3, N, in W, on the feet) at joint angles ``q`` (12, rad): ``-J_i^T R^T f_i`` per leg."""
    q = _check("q", q, 12)
    f = _check("stance forces", forces_W, 12).reshape(4, 3)
    R = np.asarray(R_WB, dtype=float)
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise ValueError("R_WB must be a finite 3x3 matrix")
    return _stance_torques(q, R, f, params)


def _stance_torques(q: np.ndarray, R: np.ndarray, f: np.ndarray,
                    params: PantherParams) -> np.ndarray:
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
    precomputed for speed).

    :func:`stance_torques`, :func:`merge_torques` and (2.20) on Python floats (the 1 kHz
    path: numpy's per-call overhead on 3-vectors exceeds the arithmetic); equal to them up
    to rounding (tested).

    Raises:
        ValueError: an input of the wrong size or with NaN/inf.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    R = np.asarray(R_WB, dtype=float)
    f = np.asarray(forces_W, dtype=float)
    sw = np.asarray(swing, dtype=float)
    c = np.asarray(contact, dtype=float)
    shapes = (q.shape, v.shape, R.shape, f.shape, sw.shape, c.shape)
    if shapes != ((12,), (12,), (3, 3), (12,), (12,), (4,)):
        raise ValueError(f"joint_torques: need q, v (12), R_WB (3x3), forces (12), swing "
                         f"(12), contact (4); got shapes {shapes}")
    if not np.isfinite(np.concatenate([q, v, R.ravel(), f, sw, c])).all():
        raise ValueError("joint_torques: an input contains NaN or inf")
    _, J = feet_and_jacobians(q, params)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    Jl, fl, tau = J.tolist(), f.tolist(), sw.tolist()
    for leg, in_stance in enumerate(c.tolist()):
        if in_stance > 0.5:  # -J^T R^T f
            fx, fy, fz = fl[3 * leg: 3 * leg + 3]
            b0 = fx * r00 + fy * r10 + fz * r20
            b1 = fx * r01 + fy * r11 + fz * r21
            b2 = fx * r02 + fy * r12 + fz * r22
            (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = Jl[leg]
            tau[3 * leg] = -(j00 * b0 + j10 * b1 + j20 * b2)
            tau[3 * leg + 1] = -(j01 * b0 + j11 * b1 + j21 * b2)
            tau[3 * leg + 2] = -(j02 * b0 + j12 * b1 + j22 * b2)
    lim = (config.limits() if limits is None else np.asarray(limits, dtype=float)).tolist()
    if config.compensate_friction:
        c1, c2 = config.friction_c1, config.friction_c2
        thr, load_abs = config.friction_omega_thr, config.friction_load_abs
        for k, (t, w) in enumerate(zip(tau, v.tolist(), strict=True)):
            sat = min(max(w / thr, -1.0), 1.0)  # (2.21)
            tau[k] = t + (c1 + c2 * (abs(t) if load_abs else t)) * sat  # (2.20)
    return np.array([min(max(t, -m), m) for t, m in zip(tau, lim, strict=True)])


def actuator_output(tau_cmd: np.ndarray, v: np.ndarray, friction: FrictionParams) -> np.ndarray:
    """What a joint with friction delivers for a command ``tau_cmd`` (N m) at rate ``v``
    (rad/s): ``tau_cmd - (c1 + c2 |tau_cmd|) sat(v)``.  The plant-side friction model: the
    friction of (2.20) in its dissipative form (the load term uses ``|tau|`` so that the
    friction always opposes the motion; it equals (2.20) while the motor drives)."""
    tau_cmd = _check("tau_cmd", tau_cmd, 12)
    v = _check("v", v, 12)
    c1, c2, thr = friction.c1, friction.c2, friction.omega_thr
    # _friction_term on Python floats (1 kHz path).
    return np.array([t - (c1 + c2 * abs(t)) * min(max(w / thr, -1.0), 1.0)
                     for t, w in zip(tau_cmd.tolist(), v.tolist(), strict=True)])
