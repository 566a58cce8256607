"""The joint speeds a plan asks of the motors: the post-check of the jumping planners against
the robot's speed limit (Table 2.1, max. HIP/KNEE speed).

In stance the feet stay on their footholds, so the legs' joint velocities follow from the
planned body velocity (the Bezier velocity of (4.3)) through the legs' Jacobians at the
planned configurations (by IK, (4.11)): R1, ``J(q) q_dot = d(p_foot - p_hip)/dt = -v``; R2,
per leg in contact, ``J_leg,W q_dot_leg = -J_base,W [v_x, v_z, theta_dot]``.  The flights'
swing motion is the controller's, not the plan's, and is not checked here (the execution's
peak joint speed is, :func:`panther_drake.sim.r1_execute.execute_plan`).
"""

from __future__ import annotations

import numpy as np

from panther_drake.planning.micp.r2_plan import R2Plan
from panther_drake.planning.plan import JumpPlan
from panther_drake.robots import biped_r2, hopper_r1

#: Samples per stance of the dense check (chosen: 1-2 ms steps for the planners' 0.1-0.4 s
#: stances; the speed is smooth, a Bezier through the Jacobian).
SAMPLES_PER_STANCE = 200


def r1_stance_joint_speeds(plan: JumpPlan, params: hopper_r1.HopperR1Params,
                           samples_per_stance: int = SAMPLES_PER_STANCE
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, qdot)``: plan times (s, (K,)) and R1's ``[hip, knee]`` speeds (rad/s, (K, 2))
    at ``samples_per_stance`` instants of every stance (ends included), the foot on its
    foothold and the hip on the planned CoM (the reduced model's point mass, Table 4.1).
    Configurations at (or beyond) full extension give ``inf`` (a singular Jacobian)."""
    t, qd, _ = _r1_stance_samples(plan, params, samples_per_stance)
    return t, qd


def _r1_stance_samples(plan: JumpPlan, params: hopper_r1.HopperR1Params,
                       samples_per_stance: int):
    """``(t, qdot, tau)``: :func:`r1_stance_joint_speeds` and the stance joint torques
    ``tau = -J^T u`` (N m, (K, 2); ``u`` the planned GRF, so that ``tau . qdot = u . v``,
    the power the motors put into the body)."""
    ts, qds, taus = [], [], []
    for s in plan.stances:
        tl = np.linspace(0.0, s.duration, int(samples_per_stance))
        com, vel = s.state(tl, plan.mass)
        u = s.grf(tl)
        qd = np.full((tl.size, 2), np.inf)
        tau = np.zeros((tl.size, 2))
        for k in range(tl.size):
            rel = s.foot - com[k]  # the foot relative to the hip (world = leg plane)
            if np.linalg.norm(rel) >= params.reach - 1e-9:
                continue
            J = hopper_r1.foot_jacobian(hopper_r1.inverse_kinematics(rel, params), params)
            qd[k] = np.linalg.solve(J, -vel[k])
            tau[k] = -J.T @ u[k]
        ts.append(s.t_touchdown + tl)
        qds.append(qd)
        taus.append(tau)
    return np.concatenate(ts), np.vstack(qds), np.vstack(taus)


def torque_speed_ratio(tau: np.ndarray, qdot: np.ndarray, tau_max: float,
                       w_max: float) -> float:
    """The largest ``|tau| / (tau_max (1 - |qdot| / w_max))`` over the samples where the
    motors drive (``tau qdot > 0``): at most 1 within the DC motors' torque-speed line
    (:func:`~panther_drake.robots.actuator.available_torque`), ``inf`` where a driving
    joint is at or past ``w_max``; 0 if no joint drives."""
    tau, qdot = np.asarray(tau, dtype=float), np.asarray(qdot, dtype=float)
    driving = tau * qdot > 0
    if not np.any(driving):
        return 0.0
    line = tau_max * (1.0 - np.abs(qdot[driving]) / w_max)
    with np.errstate(divide="ignore"):
        ratio = np.where(line > 0, np.abs(tau[driving]) / np.maximum(line, 1e-300), np.inf)
    return float(np.max(ratio))


def r2_joint_speed_map(q_torso: np.ndarray, feet_W: np.ndarray,
                       params: biped_r2.BipedR2Params, legs: tuple[int, ...]) -> np.ndarray:
    """``K`` (2 len(legs), 3): the joint speeds ``q_dot`` (rad/s) of the ``legs`` (their
    ``[hip, knee]`` in order) per unit torso velocity ``[v_x, v_z, theta_dot]`` with the
    feet held at ``feet_W`` (2, 2; world or relative to the foothold, m): ``J_leg,W q_dot =
    -J_base,W v``.  A leg not in ``legs`` (its foot anywhere) is not used.

    Raises:
        ValueError: a foot of ``legs`` out of reach or such a leg singular.
    """
    q_torso = np.asarray(q_torso, dtype=float)
    feet = np.array(feet_W, dtype=float)
    for i in {0, 1} - set(legs):  # any reachable place: below its hip
        feet[i] = biped_r2.hip_positions(q_torso, params)[i] - [0.0, 0.5 * params.reach]
    joints = biped_r2.joint_angles_for_feet(q_torso, feet, params)
    q_full = np.concatenate([q_torso, joints])
    rows = []
    for i in legs:
        J = biped_r2.foot_jacobian(q_full, params, i)
        J_leg = J[:, 3 + 2 * i:5 + 2 * i]
        if abs(np.linalg.det(J_leg)) < 1e-12:
            raise ValueError(f"leg {i} is singular")
        rows.append(np.linalg.solve(J_leg, -J[:, :3]))
    return np.vstack(rows) if rows else np.zeros((0, 3))


def r2_stance_joint_speeds(plan: R2Plan, params: biped_r2.BipedR2Params,
                           legs_in_contact, samples_per_stance: int = SAMPLES_PER_STANCE
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, qdot)``: plan times (s, (K,)) and R2's ``[front hip, front knee, back hip,
    back knee]`` speeds (rad/s, (K, 4)) at ``samples_per_stance`` instants of every stance;
    the legs in contact (``legs_in_contact(q_local)`` -> indices, 0 front, 1 back, for the
    torso configuration relative to the foothold) have their feet at ``foothold +- L/2``,
    the others read 0 (their motion is the controller's).  Out of reach: ``inf``."""
    t, qd, _ = _r2_stance_samples(plan, params, legs_in_contact, samples_per_stance)
    return t, qd


def _r2_stance_samples(plan: R2Plan, params: biped_r2.BipedR2Params, legs_in_contact,
                       samples_per_stance: int, torques=None):
    """``(t, qdot, tau)``: :func:`r2_stance_joint_speeds` and, if ``torques(q_local, u,
    legs)`` -> (4,) is given, the joint torques (N m, (K, 4)) of the planned wrench ``u``
    at the samples (else zeros)."""
    half = params.body_length / 2
    feet_local = np.array([[half, 0.0], [-half, 0.0]])
    ts, qds, taus = [], [], []
    for s in plan.stances:
        tl = np.linspace(0.0, s.duration, int(samples_per_stance))
        q, v = s.state(tl, plan.inertia)
        u = s.wrench(tl)
        qd = np.zeros((tl.size, 4))
        tau = np.zeros((tl.size, 4))
        for k in range(tl.size):
            local = q[k] - np.array([*s.foothold, 0.0])
            legs = tuple(legs_in_contact(local))
            cols = [j for i in legs for j in (2 * i, 2 * i + 1)]
            try:
                qd[k, cols] = r2_joint_speed_map(q[k], s.foothold + feet_local, params,
                                                 legs) @ v[k]
            except ValueError:
                qd[k, cols] = np.inf
                continue
            if torques is not None and legs:
                tau[k] = torques(local, u[k], legs)
        ts.append(s.t_touchdown + tl)
        qds.append(qd)
        taus.append(tau)
    return np.concatenate(ts), np.vstack(qds), np.vstack(taus)


def speed_report(t: np.ndarray, qdot: np.ndarray, speed_limit: float,
                 joint_names: tuple[str, ...]) -> dict:
    """The peak of ``|qdot|`` (rad/s) against ``speed_limit``: ``max_joint_speed_rad_s``,
    ``speed_limit_rad_s``, ``within_speed_limit``, where (``peak_joint``, ``peak_time_s``)
    and ``speed_samples_over_limit`` (the fraction of samples with a joint over it)."""
    w = np.abs(np.asarray(qdot, dtype=float))
    k, i = np.unravel_index(int(np.argmax(w)), w.shape)
    peak = float(w[k, i])
    return {
        "max_joint_speed_rad_s": peak,
        "speed_limit_rad_s": float(speed_limit),
        "within_speed_limit": bool(peak <= speed_limit),
        "peak_joint": joint_names[i],
        "peak_time_s": float(t[k]),
        "speed_samples_over_limit": float(np.mean(np.any(w > speed_limit, axis=1))),
    }


def r1_plan_speed_check(plan: JumpPlan, params: hopper_r1.HopperR1Params,
                        samples_per_stance: int = SAMPLES_PER_STANCE) -> dict:
    """:func:`speed_report` of :func:`r1_stance_joint_speeds` against
    ``params.speed_limit`` (Table 2.1, max. HIP/KNEE speed), and
    ``max_torque_speed_ratio``: :func:`torque_speed_ratio` of the stance torques against the
    line from ``params.torque_limit`` at rest to ``params.speed_limit`` (above 1: the plan
    asks more torque at speed than the motors give)."""
    t, qd, tau = _r1_stance_samples(plan, params, samples_per_stance)
    out = speed_report(t, qd, params.speed_limit, hopper_r1.ACTUATED_JOINTS)
    out["max_torque_speed_ratio"] = torque_speed_ratio(tau, qd, params.torque_limit,
                                                       params.speed_limit)
    return out


def r2_plan_speed_check(plan: R2Plan, params: biped_r2.BipedR2Params, legs_in_contact,
                        samples_per_stance: int = SAMPLES_PER_STANCE, torques=None) -> dict:
    """:func:`speed_report` of :func:`r2_stance_joint_speeds` against
    ``params.speed_limit`` (Table 2.1, max. HIP/KNEE speed); with ``torques(q_local, u,
    legs)`` -> the joint torques (4,) (N m) of the planned wrench ``u`` (e.g. the forces
    with the smallest largest torque), also ``max_torque_speed_ratio``:
    :func:`torque_speed_ratio` against the line from ``params.torque_limit`` at rest to
    ``params.speed_limit`` (above 1: the plan asks more torque at speed than the motors
    give)."""
    t, qd, tau = _r2_stance_samples(plan, params, legs_in_contact, samples_per_stance,
                                    torques)
    out = speed_report(t, qd, params.speed_limit, biped_r2.ACTUATED_JOINTS)
    if torques is not None:
        out["max_torque_speed_ratio"] = torque_speed_ratio(tau, qd, params.torque_limit,
                                                           params.speed_limit)
    return out
