"""The state estimator of Section 2.4.1: the complementary filter (2.13) for the CoM position
and velocity, the torso orientation and angular velocity from the IMU.

Velocity, at the IMU rate with period ``dt``::

    v_{k+1} = v_k + a_k dt,     a_k = a_k^acc - K_v (v_k - v_k^enc)                (2.13)

``a^acc`` is the accelerometer's specific force rotated to W plus gravity, ``v^enc`` the
average over the feet in contact of the CoM velocity from leg kinematics.  The position is
fused the same way ("similarly", Section 2.4.1) from the estimated velocity and the
position from leg kinematics ``p^enc``::

    p_{k+1} = p_k + (v_k - K_p (p_k - p_k^enc)) dt

Low frequencies come from the legs, high frequencies from the accelerometer: the transfer
functions from ``v^enc`` and from ``a^acc`` are ``K_v / (s + K_v)`` and ``1 / (s + K_v)``.

Leg kinematics of a stance foot ``i`` (on the ground at ``p_WF_i``), with the foot position
``p_BF_i`` and velocity ``v_BF_i = J_i q_dot_i`` relative to B, in B::

    p^enc_i = p_WF_i - R p_BF_i,      v^enc_i = v_WF_i - R (v_BF_i + w_B x p_BF_i)

``p_WF_i`` is latched when the foot touches down (from the current estimate; its height
pinned to a known flat ground, ``ground_height``, when given).  With no foot in contact
(aerial phases) only the accelerometer integrates.

Rolling feet.  ``p_BF`` is the centre of the spherical foot (radius ``r``), which rolls on
the ground as the shank turns: with no slip at the contact point below it, the centre moves
at ``v_WF_i = r (w_WS_i x n)`` (``w_WS_i = R (w_B + w_BS_i)`` the shank's angular velocity,
``n = e_z`` the flat ground's normal); the latched ``p_WF_i`` moves with it.  The shanks
sweep forward-to-back through stance, so ignoring it (``rolling_feet=False``:
``v_WF_i = 0``) reads the forward speed low by ``r`` times the sweep rate.

Frames: W world (z up), B body; ``R = R_WB``; ``w_B`` in B.  Units SI.  The update is one
compiled function, :func:`update_estimate`, of the estimator's state and inputs (in
place; :func:`estimator_update` returns the new state instead).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from panther_drake.estimation.sensors import GRAVITY, rotation_from_quaternion
from panther_drake.jit import all_finite, njit
from panther_drake.math.small import rotate_rows
from panther_drake.math.so3 import hat3, mv

#: Layout of the estimator's memory (its second discrete-state group): the latched world
#: foot positions (4 x 3, m), the previous contact flags (4) and an initialized flag (1).
MEMORY_SIZE = 17
BODY_STATE_SIZE = 18


@dataclass
class ComplementaryFilterConfig:
    """Gains of (2.13).  The thesis calls ``K_p^v`` "tunable" and gives no values.

    Attributes:
        k_velocity: diagonal of ``K_p^v`` (1/s): chosen 10 in x, y (crossover ~1.6 Hz, well
            below the 2.2 Hz walking-trot stride, so stance-leg kinematic ripple is
            filtered while an accelerometer bias ``b`` makes only ``b / K`` of velocity
            error) and 20 in z (the height matters more for the MPC).
        k_position: diagonal of the position gain (1/s): chosen 5 (slower than velocity).
        ground_height: if set, the height (m) of the ground under the feet; a foot's
            latched position has ``z = ground_height + foot_radius``.  ``None`` latches the
            height from the estimate (uneven or moving ground).  Chosen 0.0: the flat
            ground of the scenarios, which makes the height observable from the start.
        rolling_feet: the stance feet's centres move as the feet roll (module docstring);
            the ground normal is taken as world z.
    """

    k_velocity: list[float] = field(default_factory=lambda: [10.0, 10.0, 20.0])  # chosen
    k_position: list[float] = field(default_factory=lambda: [5.0, 5.0, 5.0])  # chosen
    ground_height: float | None = 0.0  # chosen
    rolling_feet: bool = True

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "ComplementaryFilterConfig":
        for name in ("k_velocity", "k_position"):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (3,) or not np.isfinite(k).all() or np.any(k < 0.0):
                raise ValueError(f"ComplementaryFilterConfig.{name} must be 3 non-negative "
                                 f"gains (1/s), got {k}")
        if self.ground_height is not None and not np.isfinite(self.ground_height):
            raise ValueError("ComplementaryFilterConfig.ground_height must be finite or None")
        return self


@njit
def complementary_step(p: np.ndarray, v: np.ndarray, a_acc_W: np.ndarray,
                       p_enc: np.ndarray, v_enc: np.ndarray, legs_in_contact: bool,
                       k_position: np.ndarray, k_velocity: np.ndarray,
                       dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of (2.13) and its position analogue: ``(p_{k+1}, v_{k+1})`` (W, m, m/s).

    Without a leg in contact (``legs_in_contact`` false) the kinematic terms drop out and
    the accelerometer alone integrates.
    """
    a = a_acc_W.copy()
    p_dot = v.copy()
    if legs_in_contact:
        a -= k_velocity * (v - v_enc)  # (2.13)
        p_dot -= k_position * (p - p_enc)
    return p + p_dot * dt, v + a * dt


@njit
def update_estimate(body: np.ndarray, memory: np.ndarray, imu: np.ndarray,
                    kinematics: np.ndarray, contact: np.ndarray, k_position: np.ndarray,
                    k_velocity: np.ndarray, dt: float, ground_height: float,
                    foot_radius: float, rolling_feet: bool) -> None:
    """One update of the estimator (module docstring), in place: ``body`` and ``memory``
    become ``body'`` and ``memory'``.

    Args:
        body: the estimate ``[p_W, v_W, vec(R_WB) column-major, w_B]`` (18).
        memory: latched feet (12), previous contact (4), initialized flag (1).
        imu: the IMU's ``[orientation (wxyz), gyro w_B (rad/s), specific force f_B
            (m/s^2, B)]`` (10).
        kinematics: the legs' :func:`~panther_drake.robots.kinematics.leg_kinematics`
            vector (84) of the encoder sample.
        contact: legs in stance (4, 1/0).
        k_position, k_velocity: diagonal gains (3) (1/s).
        dt: period (s).
        ground_height: flat-ground height (m) the feet are pinned to at touchdown, or NaN
            to latch the estimate's height.
        foot_radius: radius of the feet (m).
        rolling_feet: move the stance feet as they roll.

    Raises:
        ValueError: NaN or inf in the inputs, or a zero quaternion (``body`` and
            ``memory`` are then unchanged).
    """
    if not (all_finite(imu) and all_finite(kinematics) and all_finite(contact)):
        raise ValueError("state estimator: an input contains NaN or inf")
    if imu[0] ** 2 + imu[1] ** 2 + imu[2] ** 2 + imu[3] ** 2 < 1e-18:
        raise ValueError("state estimator: the IMU orientation is not a quaternion (zero)")
    w_B, f_B = imu[4:7], imu[7:10]
    R = rotation_from_quaternion(imu[0:4])
    p, v = body[0:3].copy(), body[3:6].copy()
    p_BF = kinematics[0:12].reshape(4, 3)
    v_BF = kinematics[48:60].reshape(4, 3)
    w_BS = kinematics[72:84].reshape(4, 3)
    feet = memory[0:12].reshape(4, 3)  # updated in place
    in_contact = contact > 0.5
    previous = memory[12:16] > 0.5
    pinned = not math.isnan(ground_height)
    feet_B = rotate_rows(R, p_BF)  # R p_BF: the feet relative to the body, in W
    if memory[16] < 0.5:  # first update: no touchdown history; height from the legs
        previous[:] = False
        if pinned and in_contact.any():
            z = 0.0
            for i in range(4):
                if in_contact[i]:
                    z += ground_height + foot_radius - feet_B[i, 2]
            p[2] = z / in_contact.sum()
    # Touchdown: latch the foot where the estimate puts it.
    for i in range(4):
        if in_contact[i] and not previous[i]:
            feet[i] = p + feet_B[i]
            if pinned:
                feet[i, 2] = ground_height + foot_radius
    # Leg kinematics of the stance feet.
    n = 0
    p_enc, v_enc = np.zeros(3), np.zeros(3)
    v_feet = rotate_rows(R, v_BF + rotate_rows(hat3(w_B), p_BF))  # R (v_BF + w_B x p_BF)
    w_WS = rotate_rows(R, w_B + w_BS)  # the shanks' angular velocities in W
    for i in range(4):
        if not in_contact[i]:
            continue
        n += 1
        p_enc += feet[i] - feet_B[i]
        v_enc -= v_feet[i]
        if rolling_feet:
            v_WF = np.zeros(3)  # r w_WS x e_z
            v_WF[0], v_WF[1] = foot_radius * w_WS[i, 1], -foot_radius * w_WS[i, 0]
            v_enc += v_WF
            feet[i] += v_WF * dt
    if n > 0:
        p_enc /= n
        v_enc /= n
    a_acc_W = mv(R, f_B)  # + g_W
    a_acc_W[2] -= GRAVITY
    p_next, v_next = complementary_step(p, v, a_acc_W, p_enc, v_enc, n > 0, k_position,
                                        k_velocity, dt)
    body[0:3] = p_next
    body[3:6] = v_next
    body[6:15] = R.T.copy().reshape(9)  # vec(R): the columns of R
    body[15:18] = w_B
    memory[12:16] = contact
    memory[16] = 1.0


@njit
def estimator_update(body: np.ndarray, memory: np.ndarray, imu: np.ndarray,
                     kinematics: np.ndarray, contact: np.ndarray, k_position: np.ndarray,
                     k_velocity: np.ndarray, dt: float, ground_height: float,
                     foot_radius: float, rolling_feet: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`update_estimate` on copies: ``(body', memory')``."""
    body_next, memory_next = body.copy(), memory.copy()
    update_estimate(body_next, memory_next, imu, kinematics, contact, k_position,
                    k_velocity, dt, ground_height, foot_radius, rolling_feet)
    return body_next, memory_next


def body_state_from_plant_state(q_base: np.ndarray, v_base: np.ndarray) -> np.ndarray:
    """The SRB state (18) ``[p_W, v_W, vec(R_WB), w_B]`` from a MultibodyPlant floating
    base's ``[quat wxyz, p_WB]`` (7) and ``[w_W, v_W]`` (6): the one place the plant's
    convention (quaternion; world angular velocity) becomes the controllers'.

    Raises:
        ValueError: wrong sizes or non-finite values.
    """
    q = np.asarray(q_base, dtype=float)
    v = np.asarray(v_base, dtype=float)
    if q.shape != (7,) or v.shape != (6,) or not (np.isfinite(q).all() and np.isfinite(v).all()):
        raise ValueError(f"floating base state must be 7 + 6 finite numbers, got shapes "
                         f"{q.shape}, {v.shape}")
    R = rotation_from_quaternion(q[:4])
    return np.concatenate([q[4:7], v[3:6], R.T.reshape(9), R.T @ v[0:3]])


def roll_pitch(body_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (rad, ``Rz Ry Rx`` convention) of SRB states (T, 18) whose
    ``vec(R_WB)`` (column-major) is in columns 6:15."""
    R = np.asarray(body_states, dtype=float)[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    return roll, pitch
