"""Swing-leg control (Section 2.4.2): the foot trajectory to the foothold of (2.17), tracked
with workspace inverse dynamics (2.14)-(2.15) plus feedback (2.16).

For a swing leg with foot position ``p^f`` and velocity relative to the body (B)::

    a_x = p_dd_d + K_p^ff (p_d - p^f) + K_d^ff (p_dot_d - p_dot^f)                  (2.15)
    tau = D(q) J^-1 (a_x - J_dot q_dot) + h(q, q_dot)                              (2.14)
          + J^T (K_p^fb (p_d - p^f) + K_d^fb (p_dot_d - p_dot^f))                   (2.16)

``D`` and ``h`` of the leg on a stationary base (:mod:`panther_drake.dynamics.swing_leg`),
``J`` and ``J_dot q_dot`` from :mod:`panther_drake.robots.kinematics`, ``J^-1`` a damped
least-squares inverse (well defined at the singular stretched leg).  The desired foot point
is planned in W (:func:`swing_trajectory`) and moved into B with the estimated body state
(the body's own acceleration is unknown to the controller and dropped: the stationary-base
model).  The feedback term is applied as a workspace force ``J^T (K e)``, so its gains are
N/m and N s/m.  Frames: W world (z up), B body.  Units SI.
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.control.foot_placement import footholds
from panther_drake.dynamics.swing_leg import swing_leg_dynamics
from panther_drake.jit import all_finite, njit
from panther_drake.math.small import inv3, rotate_rows
from panther_drake.math.so3 import cross3, mm, mv
from panther_drake.robots.quadruped import LegGeometry


@dataclass
class SwingConfig:
    """Swing trajectory, foot placement and swing-leg gains.

    The thesis gives no swing gains (Table B.2 lists only the MPC weights and gait
    timings); the values below are chosen and their reasons given.

    Attributes:
        apex_height: swing height above the higher of lift-off and touchdown (m): 0.10
            (the author's public RF-MPC code; 0.15 there for the bound).
        kp_ff: ``K_p^ff`` of (2.15), 1/s^2: chosen 900 (a 30 rad/s, 4.8 Hz error dynamics,
            fast against a 0.15 s swing).
        kd_ff: ``K_d^ff`` of (2.15), 1/s: chosen 48 (damping ratio 0.8 with ``kp_ff``).
        kp_fb: ``K_p^fb`` of (2.16) (N/m, applied as ``J^T K e``): chosen 300, below the
            700 N/m set-point stiffness of the force-calibration experiment
            (Section 2.5.4).
        kd_fb: ``K_d^fb`` of (2.16) (N s/m): chosen 6 (the foot's effective mass through
            the reflected inertia is ~0.1 kg, so this damps the feedback loop well).
        step_clip: bound on the foot-placement offset from the hip in x and y (m): 0.15
            (the author's public RF-MPC code).
        touchdown_speed: downward foot speed (m/s) continued past the end of a swing that
            the event-based FSM extends (late touchdown): chosen 0.3.
        damping: damping of the least-squares inverse of ``J`` near singularities (m):
            chosen 1e-3.
    """

    apex_height: float = 0.10  # the author's RF-MPC code
    kp_ff: float = 900.0  # chosen
    kd_ff: float = 48.0  # chosen
    kp_fb: list[float] = field(default_factory=lambda: [300.0, 300.0, 300.0])  # chosen
    kd_fb: list[float] = field(default_factory=lambda: [6.0, 6.0, 6.0])  # chosen
    step_clip: float = 0.15  # the author's RF-MPC code
    touchdown_speed: float = 0.3  # chosen
    damping: float = 1e-3  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "SwingConfig":
        scalars = {"apex_height": self.apex_height, "kp_ff": self.kp_ff, "kd_ff": self.kd_ff,
                   "step_clip": self.step_clip, "touchdown_speed": self.touchdown_speed,
                   "damping": self.damping}
        for name, value in scalars.items():
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"SwingConfig.{name} must be finite and >= 0, got {value}")
        for name in ("kp_fb", "kd_fb"):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (3,) or not np.isfinite(k).all() or np.any(k < 0.0):
                raise ValueError(f"SwingConfig.{name} must be 3 gains >= 0, got {k}")
        return self

    def gains(self) -> "SwingGains":
        """The gains for the compiled law."""
        self.validate()
        return SwingGains(float(self.kp_ff), float(self.kd_ff),
                          np.asarray(self.kp_fb, dtype=float),
                          np.asarray(self.kd_fb, dtype=float), float(self.damping),
                          float(self.apex_height), float(self.touchdown_speed),
                          float(self.step_clip))


class SwingGains(NamedTuple):
    """:class:`SwingConfig` as numbers and arrays, for numba."""

    kp_ff: float
    kd_ff: float
    kp_fb: np.ndarray
    kd_fb: np.ndarray
    damping: float
    apex_height: float
    touchdown_speed: float
    step_clip: float


@njit
def swing_trajectory(p0: np.ndarray, p1: np.ndarray, apex_height: float, t_swing: float,
                     s: float, touchdown_speed: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot position, velocity and acceleration (W) at swing phase ``s`` from the lift-off
    point ``p0`` to the touchdown target ``p1`` (m), over ``t_swing`` (s)::

        p(s) = p0 + b(s) (p1 - p0) + h bump(s) e_z,   b = 3 s^2 - 2 s^3,
        bump = 16 s^2 (1 - s)^2,   h = apex + max(z0, z1) - (z0 + z1) / 2,
        v = p'(s) / T_sw,   a = p''(s) / T_sw^2

    ``b`` is the cubic Bezier blend with control points 0, 0, 1, 1 (zero velocity at both
    ends; not zero acceleration: ``a = (+-6 (p1 - p0) + 32 h e_z) / T_sw^2`` at lift-off
    and touchdown); the bump puts the foot ``apex`` above the higher end at ``s = 1/2``.
    For ``s > 1`` (a swing the event-based FSM extends) the foot keeps ``p1``'s x, y and
    moves down at ``touchdown_speed``; ``s`` is clipped below at 0.
    """
    if not (t_swing > 0.0) or math.isnan(s):
        raise ValueError("swing_trajectory: need t_swing > 0 and a finite phase")
    s = max(s, 0.0)
    if s > 1.0:
        p = p1.copy()
        p[2] -= touchdown_speed * (s - 1.0) * t_swing
        v = np.zeros(3)
        v[2] = -touchdown_speed
        return p, v, np.zeros(3)
    b, db, ddb = 3.0 * s**2 - 2.0 * s**3, 6.0 * s - 6.0 * s**2, 6.0 - 12.0 * s
    h = apex_height + max(p0[2], p1[2]) - 0.5 * (p0[2] + p1[2])
    bump = 16.0 * s**2 * (1.0 - s) ** 2
    dbump = 32.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    ddbump = 32.0 * (1.0 - 6.0 * s + 6.0 * s**2)
    d = p1 - p0
    e_z = np.zeros(3)
    e_z[2] = 1.0
    p = p0 + b * d + h * bump * e_z
    v = (db * d + h * dbump * e_z) / t_swing
    a = (ddb * d + h * ddbump * e_z) / t_swing**2
    return p, v, a


@njit
def damped_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^T (J J^T + lambda^2 I)^-1``: the least-squares inverse of ``J``, damped by
    ``lambda`` (m) near singularities (the 3x3 inverse in closed form)."""
    A = mm(J, J.T)  # J J^T + lambda^2 I
    for k in range(3):
        A[k, k] += damping**2
    return mm(J.T, inv3(A))


@njit
def swing_leg_torque(D: np.ndarray, h: np.ndarray, J: np.ndarray, jdot_v: np.ndarray,
                     p_BF: np.ndarray, v_BF: np.ndarray, p_d: np.ndarray, v_d: np.ndarray,
                     a_d: np.ndarray, gains: SwingGains) -> np.ndarray:
    """Joint torques (3, N m) of (2.14)-(2.16) for the desired foot point ``(p_d, v_d,
    a_d)`` relative to B, in B, from the leg's ``D``, ``h``, ``J``, ``J_dot q_dot`` and its
    foot position and velocity ``p_BF``, ``v_BF``."""
    e, e_dot = p_d - p_BF, v_d - v_BF
    a_x = a_d + gains.kp_ff * e + gains.kd_ff * e_dot  # (2.15)
    tau_ff = mv(D, mv(damped_inverse(J, gains.damping), a_x - jdot_v)) + h  # (2.14)
    return tau_ff + mv(J.T, gains.kp_fb * e + gains.kd_fb * e_dot)  # (2.16)


@njit
def swing_torques_into(legs: LegGeometry, x18: np.ndarray, kinematics: np.ndarray,
                       q: np.ndarray, v: np.ndarray, gait_state: np.ndarray,
                       command: np.ndarray, t_stance: np.ndarray, gains: SwingGains,
                       tau: np.ndarray, targets: np.ndarray) -> None:
    """Joint torques (12, N m; zero on stance legs) into ``tau`` and desired foot
    positions (4 x 3, W, row-major; the current feet for stance legs) into ``targets``
    (12) of the swing legs.

    Args:
        legs: the legs' geometry and inertias.
        x18: the estimated body state ``[p_W, v_W, vec(R_WB), w_B]``.
        kinematics: the legs' kinematics vector (84) of the encoder sample ``q``, ``v``.
        q, v: joint angles and rates (12).
        gait_state: ``[mode (4), phase (4), mode duration (4, s), lift-off foot positions
            (12, W)]`` of the FSM: each swing starts where its foot lifted off.
        command: the velocity command (7) of the footholds (2.17), in the heading frame:
            the body's yaw less the command's yaw offset.
        t_stance: the gait's stance times (4, s).
        gains: trajectory and gains.

    Raises:
        ValueError: NaN or inf in an input, or a command with a height <= 0.
    """
    if not (all_finite(x18) and all_finite(kinematics) and all_finite(q) and all_finite(v)
            and all_finite(gait_state) and all_finite(command)):
        raise ValueError("swing controller: an input contains NaN or inf")
    p, v_WB = x18[0:3], x18[3:6]
    R = x18[6:15].reshape(3, 3).T  # vec(R) is column-major
    w_B = x18[15:18]
    p_BF = kinematics[0:12].reshape(4, 3)
    targets_W = targets.reshape(4, 3)
    targets_W[:] = p + rotate_rows(R, p_BF)  # the feet in W
    tau[:] = 0.0
    mode, phase, duration = gait_state[0:4], gait_state[4:8], gait_state[8:12]
    if (mode > 0.5).all():
        return
    t_swing = np.where(duration > 0.0, duration, 1.0)
    t_remaining = np.maximum((1.0 - phase) * t_swing, 0.0)
    # The command's heading frame: the body's yaw less the commanded yaw offset.
    heading = math.atan2(R[1, 0], R[0, 0]) - command[6]
    holds = footholds(x18, command, heading, t_remaining, t_stance,
                      legs.abad_origin + legs.hip_origin, gains.step_clip, 0.0)
    D, h = swing_leg_dynamics(legs, q, v)
    J = kinematics[12:48].reshape(4, 3, 3)
    v_BF, jdot_v = kinematics[48:60].reshape(4, 3), kinematics[60:72].reshape(4, 3)
    for i in range(4):
        if mode[i] > 0.5:
            continue
        start = gait_state[12 + 3 * i: 15 + 3 * i]
        target = holds[i]
        target[2] = start[2]  # flat ground: land at the lift-off height
        p_W, v_W, a_W = swing_trajectory(start, target, gains.apex_height, t_swing[i],
                                         phase[i], gains.touchdown_speed)
        targets_W[i] = p_W
        # The desired point relative to the moving body, in B.
        p_d = mv(R.T, p_W - p)
        v_d = mv(R.T, v_W - v_WB) - cross3(w_B, p_d)
        a_d = mv(R.T, a_W)
        tau[3 * i: 3 * i + 3] = swing_leg_torque(D[i], h[i], J[i], jdot_v[i], p_BF[i],
                                                 v_BF[i], p_d, v_d, a_d, gains)


@njit
def swing_torques(legs: LegGeometry, x18: np.ndarray, kinematics: np.ndarray,
                  q: np.ndarray, v: np.ndarray, gait_state: np.ndarray, command: np.ndarray,
                  t_stance: np.ndarray, gains: SwingGains) -> tuple[np.ndarray, np.ndarray]:
    """:func:`swing_torques_into` returning ``(tau (12), targets (4, 3))``."""
    tau, targets = np.empty(12), np.empty(12)
    swing_torques_into(legs, x18, kinematics, q, v, gait_state, command, t_stance, gains,
                       tau, targets)
    return tau, targets.reshape(4, 3)
