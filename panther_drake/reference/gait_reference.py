"""The FSM's desired trajectories ``(X_d, U_d)`` over the MPC horizon (Fig. 3.7) and the
footholds of (2.17), from a user command.

Command (7): ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``: the planar
velocity (m/s) in the heading frame (the desired yaw), the turning rate (rad/s), the CoM
height (m) and the body orientation offsets of the pose experiment (rad, Fig. 3.9).

Reference vector (the ``reference`` port), for a horizon ``N``, flattened in this order:

- ``X_d``: ``(N+1, 18)`` desired states at ``t + k dt``, ``k = 0..N``, each
  ``[p_W, v_W, vec(R_WB), w_B]``::

      p = [p_d + v_d t_k, height],  v = v_d = Rz(psi_k) [v_x, v_y, 0],
      R = Rz(psi_k + yaw_offset) Ry(pitch) Rx(roll),  psi_k = psi_d + yaw_rate t_k,
      w_B = R^T [0, 0, yaw_rate];

  with the bounding reference (Section 3.3.5) the height gains the orbit's ``z - height``,
  the pitch its ``theta``, ``v_z`` its ``z_dot`` and ``w_B`` the term
  ``Rx(roll)^T [0, theta_dot, 0]``;
- ``U_d``: ``(N, 12)`` desired forces (N, W) over ``[t + k dt, t + (k+1) dt)``: the weight
  shared by the legs in stance at each step, or impulse-scaled (the stance forces average
  the weight over a gait period), or the bounding reference's Bezier force profile;
- ``p_feet``: ``(N, 12)`` foot positions (m, W) during step ``k``: stance feet where they
  stand, footholds (2.17) where a leg lands;

so ``reference_size(N) = 18 (N+1) + 24 N``; :func:`unpack_reference` inverts it.  These
are the fields of :class:`panther_drake.control.rf_mpc.MpcReference` (with the contact
schedule of :func:`panther_drake.control.gait.timeline`).
"""

from __future__ import annotations

import math

import numpy as np

from panther_drake.control import gait
from panther_drake.control.foot_placement import GRAVITY, footholds
from panther_drake.jit import all_finite, njit
from panther_drake.math.so3 import rpy_matrix
from panther_drake.reference.bounding import BoundingReference

COMMAND_SIZE = 7


@njit
def reference_size(horizon: int) -> int:
    """Length of the flattened reference for a horizon of ``horizon`` steps."""
    return 18 * (horizon + 1) + 24 * horizon


def default_command(height: float) -> np.ndarray:
    """Stand still at ``height`` (m), level."""
    return np.array([0.0, 0.0, 0.0, height, 0.0, 0.0, 0.0])


def check_command(command: np.ndarray) -> np.ndarray:
    """``command`` as a finite 7-vector with a positive height; ValueError otherwise."""
    c = np.asarray(command, dtype=float)
    if c.shape != (COMMAND_SIZE,) or not np.isfinite(c).all():
        raise ValueError(f"command must be {COMMAND_SIZE} finite numbers [vx, vy, yaw_rate, "
                         f"height, roll, pitch, yaw_offset], got {c}")
    if c[3] <= 0.0:
        raise ValueError(f"commanded height must be positive, got {c[3]}")
    return c


@njit
def pack_reference_into(X: np.ndarray, U: np.ndarray, p_feet: np.ndarray,
                        out: np.ndarray) -> None:
    """Flattens ``X`` (N+1, 18), ``U`` (N, 12) and ``p_feet`` (N, 12) into the reference
    vector ``out`` (module docstring)."""
    out[:X.size] = X.ravel()
    out[X.size: X.size + U.size] = U.ravel()
    out[X.size + U.size:] = p_feet.ravel()


@njit
def pack_reference(X: np.ndarray, U: np.ndarray, p_feet: np.ndarray) -> np.ndarray:
    """:func:`pack_reference_into` a new vector."""
    out = np.empty(X.size + U.size + p_feet.size)
    pack_reference_into(X, U, p_feet, out)
    return out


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


@njit
def desired_states(command: np.ndarray, p_d_xy: np.ndarray, yaw_d: float, dt_pred: float,
                   orbit: np.ndarray) -> np.ndarray:
    """``X_d`` (N+1, 18) of the module docstring; ``orbit`` (N+1, 4) holds the bounding
    reference's ``[z - height, z_dot, theta, theta_dot]`` at the steps (zeros otherwise)."""
    N1 = orbit.shape[0]
    X = np.zeros((N1, 18))
    roll, yaw_rate = command[4], command[2]
    for k in range(N1):
        t = k * dt_pred
        heading = yaw_d + yaw_rate * t
        c, s = math.cos(heading), math.sin(heading)
        v_W = np.empty(3)
        v_W[0], v_W[1] = c * command[0] - s * command[1], s * command[0] + c * command[1]
        v_W[2] = orbit[k, 1]
        R = rpy_matrix(roll, command[5] + orbit[k, 2], heading + command[6])
        X[k, 0] = p_d_xy[0] + v_W[0] * t
        X[k, 1] = p_d_xy[1] + v_W[1] * t
        X[k, 2] = command[3] + orbit[k, 0]
        X[k, 3:6] = v_W
        X[k, 6:15] = R.T.copy().reshape(9)  # vec(R): the columns of R
        # w_B = R^T [0, 0, yaw_rate] + Rx(roll)^T [0, theta_dot, 0]
        X[k, 15:18] = yaw_rate * R[2]
        X[k, 16] += orbit[k, 3] * math.cos(roll)
        X[k, 17] -= orbit[k, 3] * math.sin(roll)
    return X


@njit
def desired_forces(schedule: np.ndarray, weight: float, impulse_fz: float) -> np.ndarray:
    """``U_d`` (N, 12): at step ``k`` each stance leg carries ``impulse_fz`` (N) if it is
    positive (impulse scaling), else the weight shared by the legs in stance."""
    N = schedule.shape[0]
    U = np.zeros((N, 12))
    for k in range(N):
        n_stance = (schedule[k] > 0.5).sum()
        share = impulse_fz if impulse_fz > 0.0 else (weight / n_stance if n_stance else 0.0)
        for i in range(4):
            if schedule[k, i] > 0.5:
                U[k, 3 * i + 2] = share
    return U


@njit
def foot_positions_over_horizon(fsm_state: np.ndarray, timing: gait.GaitTiming,
                                feet_W: np.ndarray, holds: np.ndarray, dt_pred: float,
                                N: int) -> np.ndarray:
    """``p_feet`` (N, 12): a stance leg stays at ``feet_W`` until its lift-off, every other
    leg (and a stance leg after its lift-off) is at its foothold ``holds``."""
    out = np.empty((N, 12))
    for k in range(N):
        t = k * dt_pred
        for i in range(4):
            keep = fsm_state[i] > 0.5 and (timing.is_stand
                                          or t < timing.t_stance[i] - fsm_state[4 + i])
            out[k, 3 * i: 3 * i + 3] = feet_W[i] if keep else holds[i]
    return out


@njit
def touchdown_times(fsm_state: np.ndarray, timing: gait.GaitTiming) -> np.ndarray:
    """Time (s) from now to each leg's next touchdown: the rest of the current mode, plus
    the swing for a leg in stance."""
    left = np.maximum(gait.mode_duration(timing, fsm_state) - fsm_state[4:8], 0.0)
    return np.where(fsm_state[0:4] > 0.5, left + timing.t_swing, left)


def bound_cycle_time(timing: gait.GaitTiming, fsm_state: np.ndarray) -> float:
    """Where the FSM is in a bounding cycle (s, 0 = front touchdown, in ``[0, T)``): the
    circular mean over the legs of their cycle positions less their offsets."""
    T = float(timing.t_stance[0] + timing.t_swing[0])
    c = gait.cycle_position(timing, fsm_state) - timing.offset
    angle = np.angle(np.mean(np.exp(2j * np.pi * c / T)))
    return float(np.mod(angle * T / (2 * np.pi), T))


@njit
def assemble_reference(x18: np.ndarray, command: np.ndarray, p_d_xy: np.ndarray,
                       yaw_d: float, fsm_state: np.ndarray, timing: gait.GaitTiming,
                       feet_W: np.ndarray, dt_pred: float, horizon: int, mass: float,
                       hips_B: np.ndarray, clip: float, ground_z: float, impulse_fz: float,
                       orbit: np.ndarray, bounding_U: np.ndarray, out: np.ndarray
                       ) -> np.ndarray:
    """The flattened reference (module docstring) of :func:`build_reference`'s arguments,
    written into ``out`` (:func:`reference_size`); returns the contact schedule (N, 4).
    ``orbit`` (N+1, 4) is the bounding reference's orbit (zeros otherwise), ``bounding_U``
    its forces (N, 12) or an empty (0, 12) array for the weight-sharing forces
    (``impulse_fz`` > 0: impulse-scaled).

    Raises:
        ValueError: NaN or inf in the body state, the command or the feet.
    """
    if not (all_finite(x18) and all_finite(command) and all_finite(feet_W)):
        raise ValueError("gait reference: body_state, command or the feet contain NaN or inf")
    schedule, _ = gait.timeline(timing, fsm_state, dt_pred, horizon)
    X = desired_states(command, p_d_xy, yaw_d, dt_pred, orbit)
    U = bounding_U if bounding_U.shape[0] == horizon else desired_forces(
        schedule, mass * GRAVITY, impulse_fz)
    if timing.is_stand:
        holds = feet_W
    else:
        holds = footholds(x18, command, yaw_d, touchdown_times(fsm_state, timing),
                          timing.t_stance, hips_B, clip, ground_z)
    feet = foot_positions_over_horizon(fsm_state, timing, feet_W, holds, dt_pred, horizon)
    pack_reference_into(X, U, feet, out)
    return schedule


def impulse_force(timing: gait.GaitTiming, mass: float) -> float:
    """The normal force (N) each stance leg carries under impulse scaling: the forces'
    average over a period is the weight, ``fz sum_i T_st,i / T_i = m g``."""
    return mass * GRAVITY / float(np.sum(timing.t_stance / (timing.t_stance + timing.t_swing)))


def bounding_terms(timing: gait.GaitTiming, fsm_state: np.ndarray, dt_pred: float,
                   horizon: int, bounding: BoundingReference) -> tuple[np.ndarray, np.ndarray]:
    """The bounding reference's orbit ``[z - height, z_dot, theta, theta_dot]`` (N+1, 4)
    at the steps, phased by :func:`bound_cycle_time`, and its forces (N, 12): each stance
    leg carries half its pair's Bezier force at the leg's stance phase."""
    schedule, cycle = gait.timeline(timing, fsm_state, dt_pred, horizon)
    orbit = bounding.orbit(bound_cycle_time(timing, fsm_state)
                           + dt_pred * np.arange(horizon + 1))
    orbit[:, 0] -= bounding.height
    s = cycle / timing.t_stance[None, :]  # stance phase
    half_pair = 0.5 * bounding.stance_force(s.ravel()).reshape(horizon, 4)
    U = np.zeros((horizon, 12))
    U[:, 2::3] = np.where(schedule > 0.5, half_pair, 0.0)
    return orbit, U


def build_reference(x18: np.ndarray, command: np.ndarray, p_d_xy: np.ndarray, yaw_d: float,
                    fsm_state: np.ndarray, timing: gait.GaitTiming, feet_W: np.ndarray,
                    dt_pred: float, horizon: int, mass: float, hips_B: np.ndarray,
                    clip: float = 0.15, ground_z: float = 0.0, impulse_scaling: bool = False,
                    bounding: BoundingReference | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The contact schedule (N, 4) and the flattened reference (module docstring).

    Args:
        x18: estimated body state ``[p_W, v_W, vec(R_WB), w_B]``.
        command: the user command (7).
        p_d_xy: desired CoM x, y now (m, W); yaw_d: desired heading now (rad).
        fsm_state: the FSM state (12) of the gait ``timing``.
        feet_W: current foot positions (4, 3, W).
        dt_pred, horizon: prediction step (s) and steps N.
        mass: the MPC model's mass (kg).
        hips_B: hip positions in B (4, 3, m), for the footholds.
        clip, ground_z: foot-placement clip (m) and foothold height (m).
        impulse_scaling: scale the stance forces so that their time average over a gait
            period equals the weight (for gaits with aerial phases).
        bounding: the bounding reference of Section 3.3.5 (a bound gait only, see
            :func:`bounding_terms`); ``impulse_scaling`` is then ignored.
    """
    N = int(horizon)
    if bounding is not None and not timing.is_stand:
        orbit, U = bounding_terms(timing, fsm_state, dt_pred, N, bounding)
    else:
        orbit, U = np.zeros((N + 1, 4)), np.zeros((0, 12))
    fz = impulse_force(timing, mass) if impulse_scaling and not timing.is_stand else 0.0
    reference = np.empty(reference_size(N))
    schedule = assemble_reference(
        np.asarray(x18, dtype=float), check_command(command), np.asarray(p_d_xy, dtype=float),
        float(yaw_d), np.asarray(fsm_state, dtype=float), timing,
        np.ascontiguousarray(feet_W, dtype=float), float(dt_pred), N, float(mass),
        np.asarray(hips_B, dtype=float), float(clip), float(ground_z), fz, orbit, U, reference)
    return schedule, reference
