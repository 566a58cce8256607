"""The FSM's desired trajectories ``(X_d, U_d)`` over the MPC horizon (Fig. 3.7) and the
footholds of (2.17), from a user command.

Command (7): ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``: the planar
velocity (m/s) in the heading frame (the desired yaw), the turning rate (rad/s), the CoM
height (m) and the body orientation offsets of the pose experiment (rad, Fig. 3.9).

Reference vector (the ``reference`` port), for a horizon ``N``, flattened in this order:

- ``X_d``: ``(N+1, 18)`` desired states at ``t + k dt``, ``k = 0..N``, each
  ``[p_W, v_W, vec(R_WB), w_B]``;
- ``U_d``: ``(N, 12)`` desired forces (N, W) over ``[t + k dt, t + (k+1) dt)``;
- ``p_feet``: ``(N, 12)`` foot positions (m, W) during step ``k``: stance feet where they
  stand, footholds (2.17) where a leg lands.

so ``reference_size(N) = 18 (N+1) + 24 N``; :func:`unpack_reference` inverts it.  These
are the fields of :class:`panther_drake.control.rf_mpc.MpcReference` (with the contact
schedule of :func:`panther_drake.control.gait_fsm.contact_schedule`).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from panther_drake.control import gait_fsm
from panther_drake.control.leg_kinematics import cross
from panther_drake.control.swing import foot_placement
from panther_drake.math.so3 import vec
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots.panther import LEG_NAMES, PantherParams

COMMAND_SIZE = 7
GRAVITY = 9.81  # m/s^2


def reference_size(horizon: int) -> int:
    """Length of the flattened reference for a horizon of ``horizon`` steps."""
    return 18 * (horizon + 1) + 24 * horizon


def default_command(height: float) -> np.ndarray:
    """Stand still at ``height`` (m), level."""
    return np.array([0.0, 0.0, 0.0, height, 0.0, 0.0, 0.0])


def check_command(command: np.ndarray) -> np.ndarray:
    c = np.asarray(command, dtype=float)
    if c.shape != (COMMAND_SIZE,) or not np.isfinite(c).all():
        raise ValueError(f"command must be {COMMAND_SIZE} finite numbers [vx, vy, yaw_rate, "
                         f"height, roll, pitch, yaw_offset], got {c}")
    if c[3] <= 0.0:
        raise ValueError(f"commanded height must be positive, got {c[3]}")
    return c


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return rot_z(yaw) @ Ry @ Rx


def yaw_of(R_WB: np.ndarray) -> float:
    """Heading of the body x axis (rad)."""
    return float(np.arctan2(R_WB[1, 0], R_WB[0, 0]))


def pack_reference(X: np.ndarray, U: np.ndarray, p_feet: np.ndarray) -> np.ndarray:
    """Flattens ``X`` (N+1, 18), ``U`` (N, 12), ``p_feet`` (N, 12) (module docstring)."""
    return np.concatenate([np.ravel(X), np.ravel(U), np.ravel(p_feet)])


def unpack_reference(reference: np.ndarray, horizon: int) -> dict[str, np.ndarray]:
    """The fields of a flattened reference: ``p, v`` (N+1, 3), ``R`` (N+1, 3, 3) (from the
    column-major ``vec``), ``w`` (N+1, 3), ``u`` (N, 12), ``p_feet`` (N, 4, 3)."""
    r = np.asarray(reference, dtype=float)
    if r.shape != (reference_size(horizon),):
        raise ValueError(f"reference must have {reference_size(horizon)} entries for a "
                         f"horizon {horizon}, got {r.shape}")
    nx = 18 * (horizon + 1)
    X = r[:nx].reshape(horizon + 1, 18)
    U = r[nx: nx + 12 * horizon].reshape(horizon, 12)
    feet = r[nx + 12 * horizon:].reshape(horizon, 4, 3)
    R = X[:, 6:15].reshape(horizon + 1, 3, 3).transpose(0, 2, 1)  # vec is column-major
    return {"p": X[:, :3].copy(), "v": X[:, 3:6].copy(), "R": R.copy(), "w": X[:, 15:].copy(),
            "u": U.copy(), "p_feet": feet.copy()}


def hip_states(x18: np.ndarray, params: PantherParams) -> tuple[np.ndarray, np.ndarray]:
    """Hip positions and velocities (4, 3) in W of the body state ``x18``."""
    p, v = x18[:3], x18[3:6]
    R = x18[6:15].reshape(3, 3, order="F")
    w_W = R @ x18[15:18]
    r = np.array([R @ params.hip_position(n) for n in LEG_NAMES])
    return p + r, v + cross(w_W, r)


def footholds_numpy(x18: np.ndarray, command: np.ndarray, heading: float,
                    t_remaining: np.ndarray, t_stance: np.ndarray, params: PantherParams,
                    clip: float, ground_z: float) -> np.ndarray:
    """Foot placement (2.17) of every leg (4, 3, W) for touchdowns ``t_remaining`` (4, s)
    from now, with the desired hip velocity of the command (heading frame ``heading``).

    The reference implementation (numpy, through
    :func:`panther_drake.control.swing.foot_placement`); :func:`footholds` is the same on
    floats (tests/test_gait_fsm.py compares them)."""
    c = check_command(command)
    hips, v_hips = hip_states(x18, params)
    Rz = rot_z(heading)
    v_d = Rz @ np.array([c[0], c[1], 0.0])
    w_d = np.array([0.0, 0.0, c[2]])
    out = np.zeros((4, 3))
    for i in range(4):
        r = hips[i] - x18[:3]
        v_hip_d = v_d + cross(w_d, r)
        out[i] = foot_placement(hips[i], v_hips[i], v_hip_d, float(t_stance[i]), c[3],
                                float(t_remaining[i]), clip, ground_z)
    return out


def bound_cycle_time(gait: gait_fsm.GaitParams, state: gait_fsm.FsmState) -> float:
    """Where the FSM is in a bounding cycle (s, 0 = front touchdown, in ``[0, T)``): the
    circular mean over the legs of their cycle positions less their offsets."""
    T = float(gait.period[0])
    c = gait_fsm.cycle_position(gait, state) - np.asarray(gait.offset, dtype=float)
    angle = np.angle(np.mean(np.exp(2j * np.pi * c / T)))
    return float(np.mod(angle * T / (2 * np.pi), T))


def build_reference_numpy(x18: np.ndarray, command: np.ndarray, p_d_xy: np.ndarray,
                          yaw_d: float,
                    schedule: np.ndarray, state: gait_fsm.FsmState, gait: gait_fsm.GaitParams,
                    feet_W: np.ndarray, dt_pred: float, mass: float, params: PantherParams,
                    clip: float = 0.15, ground_z: float = 0.0,
                    impulse_scaling: bool = False,
                    bounding: BoundingReference | None = None) -> np.ndarray:
    """The flattened reference (module docstring) for the horizon of ``schedule``.

    The reference implementation (numpy); :func:`build_reference` is the same on floats
    (tests/test_gait_fsm.py compares them).

    Args:
        x18: estimated body state.
        command: the user command (7).
        p_d_xy: desired CoM x, y now (m, W); yaw_d: desired heading now (rad).
        schedule: contact schedule (N, 4).
        state, gait: the FSM state and gait (for the touchdown times of swing legs).
        feet_W: current foot positions (4, 3, W).
        dt_pred: prediction step (s).
        mass: the MPC model's mass (kg).
        clip, ground_z: foot-placement clip (m) and foothold height (m).
        impulse_scaling: scale the stance forces so that their time average over a gait
            period equals the weight (for gaits with aerial phases); otherwise the weight
            is shared by the legs in stance at each step.
        bounding: the planar bounding reference of Section 3.3.5; when given (a bound
            gait), its periodic orbit, phased by :func:`bound_cycle_time`, adds the height
            oscillation, the pitch ``theta`` and their rates to ``X_d``, and each stance
            leg's force in ``U_d`` is half its pair's Bezier force at the leg's stance
            phase (impulse-scaled; ``impulse_scaling`` is then ignored).

    Desired states: ``p = [p_d_xy + v_d t_k, height]``, ``v = v_d`` (W, from the heading
    frame), ``R = Rz(yaw_d + yaw_rate t_k + yaw_offset) Ry(pitch) Rx(roll)``,
    ``w_B = R^T [0, 0, yaw_rate]``; with ``bounding``, the height gains the orbit's
    ``z - height``, the pitch its ``theta``, ``v_z`` its ``z_dot`` and ``w_B`` the term
    ``Rx(roll)^T [0, theta_dot, 0]``.
    """
    c = check_command(command)
    schedule = np.asarray(schedule, dtype=float)
    N = schedule.shape[0]
    if bounding is not None and not gait.is_stand:
        orbit = bounding.orbit(bound_cycle_time(gait, state) + dt_pred * np.arange(N + 1))
        orbit[:, 0] -= bounding.height
    else:
        orbit, bounding = np.zeros((N + 1, 4)), None
    X = np.zeros((N + 1, 18))
    for k in range(N + 1):
        t = k * dt_pred
        heading = yaw_d + c[2] * t
        v_W = rot_z(heading) @ np.array([c[0], c[1], orbit[k, 1]])
        R = rpy_matrix(c[4], c[5] + orbit[k, 2], heading + c[6])
        X[k, :3] = [p_d_xy[0] + v_W[0] * t, p_d_xy[1] + v_W[1] * t, c[3] + orbit[k, 0]]
        X[k, 3:6] = v_W
        X[k, 6:15] = vec(R)
        X[k, 15:] = R.T @ np.array([0.0, 0.0, c[2]])
        if bounding is not None:
            X[k, 15:] += rpy_matrix(c[4], 0.0, 0.0).T @ np.array([0.0, orbit[k, 3], 0.0])
    weight = mass * GRAVITY
    U = np.zeros((N, 12))
    if bounding is not None:
        _, cycle = gait_fsm.timeline(gait, state, dt_pred, N)
        s = cycle / np.asarray(gait.t_stance, dtype=float)[None, :]  # stance phase
        half_pair = 0.5 * bounding.stance_force(s.ravel()).reshape(N, 4)
        U[:, 2::3] = np.where(schedule > 0.5, half_pair, 0.0)
    else:
        if impulse_scaling and not gait.is_stand:
            duty = np.asarray(gait.t_stance) / gait.period
            fz = np.full(4, weight / np.sum(duty))
        else:
            fz = None
        for k in range(N):
            stance = schedule[k] > 0.5
            if np.any(stance):
                share = fz if fz is not None else np.full(4, weight / np.sum(stance))
                U[k, 2::3] = np.where(stance, share, 0.0)
    # Feet: stance legs stay where they are; a leg that lands within the horizon lands
    # on its foothold (2.17).
    t_st = np.asarray(gait.t_stance, dtype=float)
    T_sw = np.asarray(gait.t_swing, dtype=float)
    in_stance = state.mode > 0.5
    if gait.is_stand:
        holds = np.asarray(feet_W, dtype=float)
    else:
        T_now = gait_fsm.mode_duration(gait, state.mode, state.stretch)
        t_touch = np.where(in_stance, np.maximum(T_now - state.dwell, 0.0) + T_sw,
                           np.maximum(T_now - state.dwell, 0.0))
        holds = footholds_numpy(x18, c, yaw_d, t_touch, t_st, params, clip, ground_z)
    feet = np.zeros((N, 4, 3))
    for k in range(N):
        t = k * dt_pred
        for i in range(4):
            keep = in_stance[i] and (gait.is_stand or t < t_st[i] - state.dwell[i])
            feet[k, i] = feet_W[i] if keep else holds[i]
    return pack_reference(X, U, feet.reshape(N, 12))


# ---------------------------------------------------------------------------------------
# Float fast paths (the GaitScheduler and SwingLegController at 1 kHz; ``panther bench
# sim``).  The numpy functions above are the reference; these do the same arithmetic on
# Python floats, which for 3-vectors is several times faster than numpy calls
# (tests/test_gait_fsm.py compares them).
# ---------------------------------------------------------------------------------------


def command_floats(command: np.ndarray) -> list[float]:
    """:func:`check_command` returning a list of floats."""
    c = command.tolist() if isinstance(command, np.ndarray) else list(command)
    if len(c) != COMMAND_SIZE or not math.isfinite(sum(c)):  # NaN and inf propagate
        raise ValueError(f"command must be {COMMAND_SIZE} finite numbers [vx, vy, yaw_rate, "
                         f"height, roll, pitch, yaw_offset], got {command}")
    if c[3] <= 0.0:
        raise ValueError(f"commanded height must be positive, got {c[3]}")
    return c


@functools.lru_cache(maxsize=8)
def _hip_floats(params: PantherParams) -> tuple[tuple[float, float, float], ...]:
    """Hip positions in B (m) per leg as floats (``params`` is frozen)."""
    return tuple(tuple(float(x) for x in params.hip_position(n)) for n in LEG_NAMES)


def footholds(x18: np.ndarray, command: np.ndarray, heading: float, t_remaining: np.ndarray,
              t_stance: np.ndarray, params: PantherParams, clip: float,
              ground_z: float) -> np.ndarray:
    """Foot placement (2.17) of every leg (4, 3, W) for touchdowns ``t_remaining`` (4, s)
    from now, with the desired hip velocity of the command (heading frame ``heading``)::

        p_hip = p + R r_i,   v_hip = v + (R w_B) x (R r_i),   v_hip_d = v_d + w_d x (R r_i)
        p_step = p_hip + v_hip_d t_rem + T_st/2 v_hip_d + sqrt(z0/g) (v_hip - v_hip_d)  (2.17)

    (``v_d = Rz(heading) [v_x, v_y, 0]``, ``w_d = [0, 0, yaw_rate]``, ``z0`` the commanded
    height, the offset from the predicted hip clipped to ``+-clip`` per axis; see
    :func:`panther_drake.control.swing.foot_placement`).  :func:`footholds_numpy` is the
    numpy reference of the same arithmetic.
    """
    c = command_floats(command)
    xs = np.asarray(x18, dtype=float).tolist()
    t_rem = np.asarray(t_remaining, dtype=float).tolist()
    t_st = np.asarray(t_stance, dtype=float).tolist()
    if len(xs) != 18 or len(t_rem) != 4 or len(t_st) != 4:
        raise ValueError("footholds: x18 must have 18 entries, t_remaining and t_stance 4")
    if not math.isfinite(sum(xs) + sum(t_rem) + sum(t_st)):  # NaN and inf propagate
        raise ValueError("footholds: x18, t_remaining and t_stance must be finite")
    return np.array(_footholds_floats(xs, c, float(heading), t_rem, t_st, params, clip,
                                      ground_z)).reshape(4, 3)


def _footholds_floats(xs: list[float], c: list[float], heading: float, t_rem: list[float],
                      t_st: list[float], params: PantherParams, clip: float,
                      ground_z: float) -> list[float]:
    """:func:`footholds` on validated floats (flat list of 12)."""
    if not (c[3] > 0.0 and min(t_st) > 0.0 and min(t_rem) >= 0.0):
        raise ValueError("foot_placement: need z0 > 0, t_stance > 0, t_remaining >= 0")
    px, py, _, vx, vy, _ = xs[:6]
    R00, R10, R20, R01, R11, R21, R02, R12, R22 = xs[6:15]  # vec(R) is column-major
    wx, wy, wz = xs[15:18]
    ww0 = R00 * wx + R01 * wy + R02 * wz  # w_W = R w_B
    ww1 = R10 * wx + R11 * wy + R12 * wz
    ww2 = R20 * wx + R21 * wy + R22 * wz
    ch, sh = math.cos(heading), math.sin(heading)
    vd0, vd1 = ch * c[0] - sh * c[1], sh * c[0] + ch * c[1]
    yaw_rate = c[2]
    root = math.sqrt(c[3] / GRAVITY)
    out = []
    for i, (hx, hy, hz) in enumerate(_hip_floats(params)):
        r0 = R00 * hx + R01 * hy + R02 * hz
        r1 = R10 * hx + R11 * hy + R12 * hz
        r2 = R20 * hx + R21 * hy + R22 * hz
        hip0, hip1 = px + r0, py + r1
        v_hip0 = vx + (ww1 * r2 - ww2 * r1)
        v_hip1 = vy + (ww2 * r0 - ww0 * r2)
        r0, r1 = hip0 - px, hip1 - py  # as the reference: hip minus CoM
        vhd0, vhd1 = vd0 - yaw_rate * r1, vd1 + yaw_rate * r0
        half = 0.5 * t_st[i]
        o0 = half * vhd0 + root * (v_hip0 - vhd0)
        o1 = half * vhd1 + root * (v_hip1 - vhd1)
        o0 = min(max(o0, -clip), clip)
        o1 = min(max(o1, -clip), clip)
        out += (hip0 + vhd0 * t_rem[i] + o0, hip1 + vhd1 * t_rem[i] + o1, ground_z)
    return out


def build_reference(x18: np.ndarray, command: np.ndarray, p_d_xy: np.ndarray, yaw_d: float,
                    schedule: np.ndarray, state: gait_fsm.FsmState, gait: gait_fsm.GaitParams,
                    feet_W: np.ndarray, dt_pred: float, mass: float, params: PantherParams,
                    clip: float = 0.15, ground_z: float = 0.0,
                    impulse_scaling: bool = False,
                    bounding: BoundingReference | None = None) -> np.ndarray:
    """The flattened reference (module docstring): :func:`build_reference_numpy` (see
    there for the arguments and the formulas) with the desired states, the weight shares
    and the feet on floats.

    ``R_k = Rz(psi_k) Ry(theta) Rx(phi)`` is written out (ZYX Euler angles), ``w_B =
    R^T [0, 0, yaw_rate]`` is the yaw rate times R's last row; the bounding reference's
    forces (``bounding``, the bound only) keep the numpy code.
    """
    c = command_floats(command)
    schedule = np.asarray(schedule, dtype=float)
    N = schedule.shape[0]
    stand = gait.is_stand
    xs = np.asarray(x18, dtype=float).tolist()
    if len(xs) != 18 or not math.isfinite(sum(xs)):
        raise ValueError("build_reference: x18 must be 18 finite numbers")
    if bounding is not None and not stand:
        orbit = bounding.orbit(bound_cycle_time(gait, state) + dt_pred * np.arange(N + 1))
        orbit[:, 0] -= bounding.height
        orb = orbit.tolist()
    else:
        orb, bounding = None, None
    px, py = (float(v) for v in p_d_xy)
    yaw_d = float(yaw_d)
    vx, vy, yaw_rate, height, roll = c[0], c[1], c[2], c[3], c[4]
    cr, sr = math.cos(roll), math.sin(roll)
    cos, sin = math.cos, math.sin
    X: list[float] = []
    for k in range(N + 1):
        t = k * dt_pred
        heading = yaw_d + yaw_rate * t
        ch, sh = cos(heading), sin(heading)
        if orb is None:
            dz, pitch, vz, pitch_rate = 0.0, c[5], 0.0, 0.0
        else:
            dz, pitch, vz, pitch_rate = orb[k][0], c[5] + orb[k][2], orb[k][1], orb[k][3]
        vw0, vw1 = ch * vx - sh * vy, sh * vx + ch * vy
        yaw = heading + c[6]
        cy, sy, cp, sp = cos(yaw), sin(yaw), cos(pitch), sin(pitch)
        cysp, sysp = cy * sp, sy * sp
        R20, R21, R22 = -sp, cp * sr, cp * cr
        X += (px + vw0 * t, py + vw1 * t, height + dz, vw0, vw1, vz,
              cy * cp, sy * cp, R20,  # vec(R): column-major
              cysp * sr - sy * cr, sysp * sr + cy * cr, R21,
              cysp * cr + sy * sr, sysp * cr - cy * sr, R22)
        if orb is None:
            X += (R20 * yaw_rate, R21 * yaw_rate, R22 * yaw_rate)
        else:  # + Rx(roll)^T [0, theta_dot, 0]
            X += (R20 * yaw_rate, R21 * yaw_rate + cr * pitch_rate,
                  R22 * yaw_rate - sr * pitch_rate)
    weight = mass * GRAVITY
    sched = schedule.ravel().tolist()
    if bounding is not None:
        U = np.zeros((N, 12))
        _, cycle = gait_fsm.timeline(gait, state, dt_pred, N)
        s = cycle / np.asarray(gait.t_stance, dtype=float)[None, :]  # stance phase
        half_pair = 0.5 * bounding.stance_force(s.ravel()).reshape(N, 4)
        U[:, 2::3] = np.where(schedule > 0.5, half_pair, 0.0)
        U_list = U.ravel().tolist()
    else:
        fz = None
        if impulse_scaling and not stand:
            fz = weight / sum(float(a) / float(b) for a, b in zip(gait.t_stance, gait.period,
                                                                  strict=True))
        U_list = []
        for k in range(N):
            row = sched[4 * k: 4 * k + 4]
            n_stance = sum(1 for f in row if f > 0.5)
            share = fz if fz is not None else (weight / n_stance if n_stance else 0.0)
            for f in row:
                U_list += (0.0, 0.0, share if f > 0.5 else 0.0)
    # Feet: stance legs stay where they are; a leg that lands within the horizon lands
    # on its foothold (2.17).
    t_st = [float(t) for t in gait.t_stance]
    mode, dwell = state.mode.tolist(), state.dwell.tolist()
    in_stance = [m > 0.5 for m in mode]
    feet_now = np.asarray(feet_W, dtype=float).tolist()
    if stand:
        holds = feet_now
    else:
        stretch = state.stretch.tolist()
        t_touch = []
        for i in range(4):
            T_now = (t_st[i] if in_stance[i] else float(gait.t_swing[i])) + stretch[i]
            left = max(T_now - dwell[i], 0.0)
            t_touch.append(left + float(gait.t_swing[i]) if in_stance[i] else left)
        flat = _footholds_floats(xs, c, yaw_d, t_touch, t_st, params, clip, ground_z)
        holds = [flat[3 * i: 3 * i + 3] for i in range(4)]
    feet: list[float] = []
    for k in range(N):
        t = k * dt_pred
        for i in range(4):
            keep = in_stance[i] and (stand or t < t_st[i] - dwell[i])
            feet += feet_now[i] if keep else holds[i]
    return np.array(X + U_list + feet)
