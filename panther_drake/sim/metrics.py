"""Outcome metrics computed from a run's logs (what a user and a test judge a run by)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from panther_drake.estimation.complementary import roll_pitch


def base_tilt(quaternions_wxyz: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body z axis and the world z axis, per sample.

    For a quaternion (w, x, y, z) the (2, 2) entry of its rotation matrix is
    ``1 - 2 (x^2 + y^2) / |q|^2``.
    """
    q = np.asarray(quaternions_wxyz, dtype=float)
    R22 = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2) / np.sum(q * q, axis=1)
    return np.arccos(np.clip(R22, -1.0, 1.0))


def floating_base_metrics(
    times: np.ndarray,
    positions: np.ndarray,
    nominal_height: float,
    settle_time: float,
    fall_height_fraction: float = 0.5,
    fall_tilt: float = 0.8,
) -> dict:
    """Metrics of a floating-base run from the logged generalized positions.

    Args:
        times: sample times (s), shape (T,).
        positions: plant positions of the robot, shape (T, nq), Drake's
            floating-base order ``[qw, qx, qy, qz, x, y, z, joints...]``.
        nominal_height: the base height the run should hold (m).
        settle_time: samples before it are excluded from ``max_tilt_rad`` and
            the fall test, which judge the held stance (s).
        fall_height_fraction: a base below this fraction of the nominal height
            after ``settle_time`` counts as a fall.
        fall_tilt: a tilt above this after ``settle_time`` counts as a fall (rad).
    """
    if positions.ndim != 2 or positions.shape[0] != times.size or times.size == 0:
        raise ValueError("floating_base_metrics: times and positions do not match")
    tilt = base_tilt(positions[:, :4])
    height = positions[:, 6]
    held = times >= settle_time
    if not np.any(held):
        held = np.ones_like(times, dtype=bool)
    fell = bool(np.any(height[held] < fall_height_fraction * nominal_height)
                or np.any(tilt[held] > fall_tilt) or not np.all(np.isfinite(positions)))
    return {
        "fell": fell,
        "final_base_height_m": float(height[-1]),
        "nominal_height_m": float(nominal_height),
        "final_height_error_m": float(height[-1] - nominal_height),
        "max_tilt_rad": float(np.max(tilt[held])),
        "max_tilt_whole_run_rad": float(np.max(tilt)),
        "final_base_xy_m": [float(positions[-1, 4]), float(positions[-1, 5])],
    }


def planar_metrics(times: np.ndarray, x: np.ndarray, z: np.ndarray, pitch: np.ndarray,
                   nominal_height: float, settle_time: float,
                   fall_height_fraction: float = 0.5, fall_tilt: float = 0.8) -> dict:
    """Metrics of a planar (boom) run: base x, z (m) and pitch (rad) per sample.

    The same fall rules as :func:`floating_base_metrics`; the tilt is ``|pitch|``.
    """
    if not (times.size == x.size == z.size == pitch.size) or times.size == 0:
        raise ValueError("planar_metrics: signals do not match")
    held = times >= settle_time
    if not np.any(held):
        held = np.ones_like(times, dtype=bool)
    tilt = np.abs(pitch)
    finite = np.all(np.isfinite(x)) and np.all(np.isfinite(z)) and np.all(np.isfinite(pitch))
    fell = bool(np.any(z[held] < fall_height_fraction * nominal_height)
                or np.any(tilt[held] > fall_tilt) or not finite)
    return {
        "fell": fell,
        "final_base_height_m": float(z[-1]),
        "nominal_height_m": float(nominal_height),
        "final_height_error_m": float(z[-1] - nominal_height),
        "max_tilt_rad": float(np.max(tilt[held])),
        "final_base_x_m": float(x[-1]),
    }


def timing_metrics(sim_time: float, wall_time: float) -> dict:
    return {
        "sim_time_s": float(sim_time),
        "wall_time_s": float(wall_time),
        "realtime_factor": float(sim_time / wall_time) if wall_time > 0 else float("inf"),
    }


def torque_metrics(torques: np.ndarray, limits: np.ndarray) -> dict:
    """Peak |torque| and the fraction of samples at a limit."""
    peak = np.max(np.abs(torques), axis=0) if torques.size else np.zeros_like(limits)
    at_limit = np.abs(torques) >= limits - 1e-9
    return {
        "max_joint_torque_nm": float(np.max(peak)) if peak.size else 0.0,
        "torque_saturation_fraction": float(np.mean(at_limit)) if torques.size else 0.0,
    }


def orientation_error_metrics(true_body: np.ndarray, estimate: np.ndarray) -> dict:
    """How far the estimator's orientation is from the plant's, per sample (T, 18 each:
    ``vec(R_WB)`` column-major in columns 6:15): the angle (rad) of ``R_est^T R_true``,
    its RMS and maximum, and the heading drift at the end, the yaw (about W's z, rad) of
    ``R_est R_true^T``, estimated minus true (an IMU's gyro bias drifts it: gravity does
    not observe it)."""
    n = min(len(true_body), len(estimate))
    if n == 0:
        raise ValueError("orientation_error_metrics: empty logs")
    # vec(R) column-major: reshape to (3, 3) gives R^T.
    Rt = np.asarray(true_body, dtype=float)[:n, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    Re = np.asarray(estimate, dtype=float)[:n, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    rel = np.einsum("nji,njk->nik", Re, Rt)  # R_est^T R_true
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    world = np.einsum("nij,nkj->nik", Re[-1:], Rt[-1:])[0]  # R_est R_true^T at the end
    return {
        "orientation_error_rms_rad": float(np.sqrt(np.mean(angle ** 2))),
        "orientation_error_max_rad": float(np.max(angle)),
        "final_yaw_drift_rad": float(np.arctan2(world[1, 0], world[0, 0])),
    }


def locomotion_metrics(times: np.ndarray, true_body: np.ndarray, estimate: np.ndarray,
                       command: np.ndarray, nominal_height: float, tracking_start: float,
                       fall_height_fraction: float = 0.5, fall_tilt: float = 0.8) -> dict:
    """Metrics of a locomotion run from logs sampled at the same ``times`` (T,) (s).

    Args:
        true_body: the plant's true SRB state (T, 18) ``[p_W, v_W, vec(R_WB), w_B]``.
        estimate: the estimator's ``body_state`` (T, 18), same layout.
        command: the user command (T, 7) ``[v_x, v_y, yaw_rate, ...]`` (heading frame).
        nominal_height: commanded CoM height (m), for the fall test.
        tracking_start: velocity tracking is judged from this time on (s).

    The commanded planar velocity is rotated into W by the true heading; the velocity
    error is the norm of the planar (x, y, W) error (m/s).  A fall: the base below
    ``fall_height_fraction`` of the nominal height, a tilt above ``fall_tilt`` (rad), or a
    non-finite state.
    """
    n = min(len(times), len(true_body), len(estimate), len(command))
    t, x, e, c = times[:n], true_body[:n], estimate[:n], command[:n]
    roll, pitch = roll_pitch(x)
    R22 = x[:, 14]  # vec(R) column-major: R[2, 2] is entry 8 of vec
    tilt = np.arccos(np.clip(R22, -1.0, 1.0))
    finite = bool(np.all(np.isfinite(x)))
    fell = bool(not finite or np.any(x[:, 2] < fall_height_fraction * nominal_height)
                or np.any(tilt > fall_tilt))
    yaw = np.arctan2(x[:, 7], x[:, 6])  # R[1, 0], R[0, 0]
    cy, sy = np.cos(yaw), np.sin(yaw)
    v_cmd = np.stack([cy * c[:, 0] - sy * c[:, 1], sy * c[:, 0] + cy * c[:, 1]], axis=1)
    v_err = np.linalg.norm(x[:, 3:5] - v_cmd, axis=1)
    judged = t >= tracking_start
    if not np.any(judged):
        judged = np.ones_like(t, dtype=bool)
    est_err = e[:, 3:6] - x[:, 3:6]
    # World yaw rate (R w_B)_z; vec(R) is column-major, so R[2, :] is entries 2, 5, 8.
    yaw_rate = np.einsum("nj,nj->n", x[:, [8, 11, 14]], x[:, 15:18])
    yaw_rate_err = yaw_rate - c[:, 2]
    return {
        "fell": fell,
        "tracking_start_s": float(tracking_start),
        "velocity_rms_error_mps": float(np.sqrt(np.mean(v_err[judged] ** 2))),
        "velocity_max_error_mps": float(np.max(v_err[judged])),
        "mean_velocity_after_ramp_mps": [float(v) for v in np.mean(x[judged, 3:5], axis=0)],
        "yaw_rate_rms_error_rad_s": float(np.sqrt(np.mean(yaw_rate_err[judged] ** 2))),
        "mean_yaw_rate_after_ramp_rad_s": float(np.mean(yaw_rate[judged])),
        "max_abs_roll_rad": float(np.max(np.abs(roll))),
        "max_abs_pitch_rad": float(np.max(np.abs(pitch))),
        "estimator_velocity_rms_error_mps": [float(v) for v in
                                             np.sqrt(np.mean(est_err ** 2, axis=0))],
        "estimator_horizontal_velocity_rms_error_mps": float(
            np.sqrt(np.mean(np.sum(est_err[:, :2] ** 2, axis=1)))),
        "distance_travelled_m": float(np.linalg.norm(x[-1, :2] - x[0, :2])),
        "final_base_height_m": float(x[-1, 2]),
        # Steady offsets after the ramp against the commanded height and pose (columns
        # 3-5 of the command): a sag or a lean the gait's oscillation averages out of.
        "mean_height_error_after_ramp_m": float(np.mean(x[judged, 2] - c[judged, 3])),
        "mean_roll_error_after_ramp_rad": float(np.mean(roll[judged] - c[judged, 4])),
        "mean_pitch_error_after_ramp_rad": float(np.mean(pitch[judged] - c[judged, 5])),
        **orientation_error_metrics(x, e),
    }


def command_changes(times: np.ndarray, command: np.ndarray, resolution: float = 0.01
                    ) -> list[list[float]]:
    """The velocity commands of a run as rows ``[t (s), v_x (m/s), v_y (m/s), yaw_rate
    (rad/s)]``: the first sample, every sample where some entry moved by more than
    ``resolution`` from the last row kept, and the last sample.  A ramp is kept at that
    resolution; a steady command is one row."""
    t = np.asarray(times, dtype=float)
    c = np.asarray(command, dtype=float)[: len(t), :3]
    t = t[: len(c)]
    if t.size == 0:
        return []
    rows = [0]
    for k in range(1, len(t)):
        if np.max(np.abs(c[k] - c[rows[-1]])) > resolution:
            rows.append(k)
    if rows[-1] != len(t) - 1:
        rows.append(len(t) - 1)
    return [[float(t[k]), *map(float, c[k])] for k in rows]


def teleop_command_metrics(times: np.ndarray, command: np.ndarray) -> dict:
    """What a teleoperated run was asked to do, from its logged command (T, 7):
    ``teleop_commands`` (:func:`command_changes`), the largest ``|v_x|, |v_y|, |yaw
    rate|`` commanded (``teleop_max_abs_command``), the time-averaged command
    (``teleop_mean_command``) and the last one (``teleop_final_command``)."""
    c = np.asarray(command, dtype=float)[:, :3]
    if c.size == 0:
        return {"teleop_commands": [], "teleop_max_abs_command": None,
                "teleop_mean_command": None, "teleop_final_command": None}
    return {"teleop_commands": command_changes(times, command),
            "teleop_max_abs_command": np.max(np.abs(c), axis=0).tolist(),
            "teleop_mean_command": np.mean(c, axis=0).tolist(),
            "teleop_final_command": c[-1].tolist()}


@dataclass
class HealthEnvelope:
    """When a locomotion run that did not fall still failed: its ``degraded`` flag.

    Every bound is judged after the ramp (``tracking_start_s``), on the run's own metrics.
    The height and tilt bounds are those the thesis' gaits hold (the reference height
    within 2 cm, the body within 0.1 rad); the others are chosen.

    Attributes:
        height_error: largest mean |base height - commanded height| (m).
        tilt: largest mean |roll - commanded roll| and |pitch - commanded pitch| (rad).
        velocity_error_abs, velocity_error_rel: the velocity's RMS error may reach the
            larger of ``velocity_error_abs`` (m/s) and ``velocity_error_rel`` times the
            commanded planar speed.
        torque_saturation: largest fraction of the joint-torque samples at a limit.
        mpc_fallbacks: largest fraction of MPC updates that kept the previous forces.
    """

    height_error: float = 0.02
    tilt: float = 0.1
    velocity_error_abs: float = 0.1  # chosen
    velocity_error_rel: float = 0.2  # chosen
    torque_saturation: float = 0.05  # chosen
    mpc_fallbacks: float = 0.01  # chosen

    def validate(self) -> HealthEnvelope:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"health.{f.name} must be a positive finite number, "
                                 f"got {value!r}")
        return self


def health_metrics(metrics: dict, command_speed: float,
                   envelope: HealthEnvelope | None = None) -> dict:
    """``degraded`` (bool) and ``degraded_reasons`` (list of str) of a locomotion run from
    its metrics (:func:`locomotion_metrics`, :func:`mpc_metrics`, :func:`torque_metrics`)
    against ``envelope``; ``command_speed`` is the commanded planar speed (m/s).  A fall
    is degraded too (reason ``"fell"``)."""
    env = (envelope or HealthEnvelope()).validate()
    reasons = []
    if metrics.get("fell"):
        reasons.append("fell")
    sag = metrics.get("mean_height_error_after_ramp_m", 0.0)
    if not abs(sag) <= env.height_error:
        reasons.append(f"height {sag:+.3f} m off the command (> {env.height_error:g} m)")
    for axis in ("roll", "pitch"):
        lean = metrics.get(f"mean_{axis}_error_after_ramp_rad", 0.0)
        if not abs(lean) <= env.tilt:
            reasons.append(f"mean {axis} {lean:+.3f} rad off the command (> {env.tilt:g} rad)")
    allowed = max(env.velocity_error_abs, env.velocity_error_rel * command_speed)
    v_err = metrics.get("velocity_rms_error_mps", 0.0)
    if not v_err <= allowed:
        reasons.append(f"velocity RMS error {v_err:.3f} m/s (> {allowed:.3g} m/s)")
    saturated = metrics.get("torque_saturation_fraction", 0.0)
    if not saturated <= env.torque_saturation:
        reasons.append(f"{saturated:.1%} of the torque samples at a limit "
                       f"(> {env.torque_saturation:.0%})")
    solves = metrics.get("mpc_solves", 0)
    fallbacks = metrics.get("mpc_fallbacks", 0)
    if solves and not fallbacks / solves <= env.mpc_fallbacks:
        reasons.append(f"{fallbacks} of {solves} MPC updates fell back "
                       f"(> {env.mpc_fallbacks:.0%})")
    return {"degraded": bool(reasons), "degraded_reasons": reasons}


def mpc_metrics(status: np.ndarray) -> dict:
    """MPC health from the logged ``status`` port (T, 7) of
    :class:`panther_drake.systems.rf_mpc.RfMpcController` (one sample per solve; repeated
    samples of the same solve count are dropped): the solves, the fallbacks by kind (a QP
    the back end did not solve, inputs the step rejected: NaN, inf, a malformed
    reference), the solve-time percentiles of the successful solves (s)."""
    s = np.asarray(status, dtype=float)
    if s.size == 0:
        return {"mpc_solves": 0, "mpc_fallbacks": 0,
                "mpc_fallbacks_by_kind": {"qp_failed": 0, "rejected_input": 0}}
    _, first = np.unique(s[:, 4], return_index=True)
    s = s[np.sort(first)]
    s = s[s[:, 4] > 0]
    times = s[:, 0][s[:, 1] > 0.5] if np.any(s[:, 1] > 0.5) else s[:, 0]

    def pct(q: float) -> float:
        return float(np.percentile(times, q)) if len(times) else float("nan")

    last = s[-1] if len(s) else np.zeros(s.shape[1])
    by_kind = {"qp_failed": int(last[6]), "rejected_input": int(last[5])} if s.shape[1] > 6 \
        else {}
    return {
        "mpc_solves": int(last[4]),
        "mpc_fallbacks": int(last[2]),
        "mpc_fallbacks_by_kind": by_kind,
        "mpc_solve_time_median_s": pct(50),
        "mpc_solve_time_p95_s": pct(95),
        "mpc_solve_time_p99_s": pct(99),
        "mpc_solve_time_max_s": float(np.max(times)) if len(times) else float("nan"),
        "mpc_iterations_median": float(np.median(s[:, 3])) if len(s) else float("nan"),
    }


def aerial_phase_metrics(times: np.ndarray, in_contact: np.ndarray, period: float,
                         start: float) -> dict:
    """Flight phases (all four feet out of contact) per gait cycle.

    Args:
        times: sample times (T,) (s), uniformly spaced.
        in_contact: true contact flags (T, 4) of FL, FR, HL, HR.
        period: gait period (s); cycles are the windows ``[start + k period, start +
            (k + 1) period)`` that lie wholly inside the run.
        start: the first judged cycle starts here (s).

    ``aerial_phase_ms`` lists the total flight time of each cycle (ms, sample-counted, so
    resolved to the sample period); ``aerial_phase_min_ms`` is its minimum (0 without a
    full cycle); ``aerial_time_fraction`` is the flight fraction of the judged time.
    """
    t = np.asarray(times, dtype=float)
    flying = ~np.any(np.asarray(in_contact, dtype=bool), axis=1)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    per_cycle = []
    k = 0
    while start + (k + 1) * period <= t[-1] + 1e-12:
        window = (t >= start + k * period) & (t < start + (k + 1) * period)
        per_cycle.append(1e3 * dt * float(np.count_nonzero(flying[window])))
        k += 1
    judged = t >= start
    return {
        "aerial_phase_ms": per_cycle,
        "aerial_phase_min_ms": float(min(per_cycle)) if per_cycle else 0.0,
        "aerial_phase_median_ms": float(np.median(per_cycle)) if per_cycle else 0.0,
        "aerial_time_fraction": float(np.mean(flying[judged])) if np.any(judged) else 0.0,
    }


def pose_metrics(times: np.ndarray, true_body: np.ndarray, command: np.ndarray,
                 start: float, settle: float = 0.4) -> dict:
    """Tracking of a pose command (height, roll, pitch, yaw offset) by a standing robot.

    Args:
        times: sample times (T,) (s); true_body: the true SRB state (T, 18); command: the
            command (T, 7) ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``.
        start: tracking is judged from this time on (s).
        settle: a sample is at steady state when the pose command has not changed in the
            ``settle`` seconds before it (chosen 0.4 s).

    The yaw error is the true yaw minus (the initial yaw + the commanded offset).  Reports
    the RMS error of each from ``start`` on (``*_rms_error``) and the RMS and max error
    over the steady-state samples (``*_steady_rms_error``, ``*_steady_max_error``) (m or
    rad).
    """
    n = min(len(times), len(true_body), len(command))
    t, x, c = np.asarray(times[:n], dtype=float), true_body[:n], command[:n]
    roll, pitch = roll_pitch(x)
    yaw = np.arctan2(x[:, 7], x[:, 6])
    errors = {
        "height": x[:, 2] - c[:, 3],
        "roll": roll - c[:, 4],
        "pitch": pitch - c[:, 5],
        "yaw": np.angle(np.exp(1j * (yaw - yaw[0] - c[:, 6]))),
    }
    judged = t >= start
    if not np.any(judged):
        judged = np.ones_like(t, dtype=bool)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    lag = max(1, round(settle / dt)) if dt > 0 else 1
    pose = c[:, 3:7]
    steady = np.zeros(n, dtype=bool)
    for k in range(lag, n):
        steady[k] = np.all(np.abs(pose[k - lag:k + 1] - pose[k]) < 1e-12)
    steady &= judged
    out = {}
    for name, e in errors.items():
        out[f"pose_{name}_rms_error"] = float(np.sqrt(np.mean(e[judged] ** 2)))
        es = e[steady] if np.any(steady) else e[judged]
        out[f"pose_{name}_steady_rms_error"] = float(np.sqrt(np.mean(es ** 2)))
        out[f"pose_{name}_steady_max_error"] = float(np.max(np.abs(es)))
    out["pose_steady_samples"] = int(np.count_nonzero(steady))
    return out


def touchdown_metrics(times: np.ndarray, schedule: np.ndarray, detected: np.ndarray,
                      tolerance: float = 5e-3) -> dict:
    """How the FSM's touchdowns (swing -> stance switches of ``schedule`` (T, 4)) line up with
    the contact observer's detections (``detected`` (T, 4), rising edges), per leg.

    ``touchdowns``: FSM touchdowns after the first sample; ``touchdowns_on_detection``: the
    fraction of them within ``tolerance`` (s, chosen 5 ms: the log period and the FSM's
    1 ms update) after or before a detection's rising edge of the same leg (1 when the
    event-based FSM switched on the observer's touchdowns).
    """
    t = np.asarray(times, dtype=float)
    n = min(len(t), len(schedule), len(detected))
    t = t[:n]
    sched = np.asarray(schedule[:n]) > 0.5
    det = np.asarray(detected[:n]) > 0.5
    total, matched = 0, 0
    for i in range(sched.shape[1]):
        td = t[1:][sched[1:, i] & ~sched[:-1, i]]
        rise = t[1:][det[1:, i] & ~det[:-1, i]]
        total += td.size
        if rise.size:
            matched += int(np.sum(np.min(np.abs(td[:, None] - rise[None, :]), axis=1)
                                  <= tolerance + 1e-12))
    return {"touchdowns": int(total),
            "touchdowns_on_detection": float(matched / total) if total else 0.0}


def flight_events(times: np.ndarray, in_contact: np.ndarray, after: float
                  ) -> tuple[float | None, float | None]:
    """``(lift-off, touchdown)`` (s) of the first flight after ``after``: the first sample
    with no foot in contact, and the first one after it with a foot in contact again
    (``None`` for what does not happen)."""
    t = np.asarray(times, dtype=float)
    air = ~np.any(np.asarray(in_contact, dtype=bool), axis=1) & (t >= after)
    if not air.any():
        return None, None
    i = int(np.argmax(air))
    back = ~air & (np.arange(t.size) > i)
    return float(t[i]), (float(t[int(np.argmax(back))]) if back.any() else None)


def settle_time(times: np.ndarray, signal: np.ndarray, bound: float, start: float
                ) -> float | None:
    """The time (s after ``start``) from which ``|signal|`` (T,) stays below ``bound`` to
    the end of the run (``None`` if it never does)."""
    t = np.asarray(times, dtype=float)
    bad = (np.abs(np.asarray(signal, dtype=float)) >= bound) & (t >= start)
    if not np.any(t >= start):
        return None
    if bad[-1]:
        return None
    last_bad = np.flatnonzero(bad)
    t0 = float(t[last_bad[-1] + 1]) if last_bad.size else float(t[np.argmax(t >= start)])
    return max(t0 - start, 0.0)


def jump_metrics(times: np.ndarray, true_body: np.ndarray, com_height: np.ndarray,
                 foot_height: np.ndarray, t_start: float, t_detected: float | None,
                 settle_speed: float, nominal_height: float) -> dict:
    """Outcome of a jump from the logs at ``times`` (T,) (s).

    Args:
        true_body: the plant's true body state (T, 18) ``[p_W, v_W, vec(R_WB), w_B]``.
        com_height: the whole robot's CoM height above the ground (T,) (m).
        foot_height: the bottom of each foot above the ground (T, 4) (m); below 0: contact.
        t_start: the jump starts here (s).
        t_detected: when the landing phase started on the observer's touchdown (s).
        settle_speed: the x-y speed bound of the landing's settle time (m/s).
        nominal_height: the standing height (m), for the fall test.

    ``jumping_height_m`` is the peak CoM height above the ground (the height the point-mass
    TO of Section 2.6.1 plans); ``peak_foot_clearance_m`` the largest height of the lowest
    foot.  Landing roll and pitch are the largest after the true touchdown; the settle
    time is from it until the x-y speed stays below ``settle_speed``.  A fall: the base
    below half the standing height or tilted more than 0.8 rad at the end.
    """
    t = np.asarray(times, dtype=float)
    x = np.asarray(true_body, dtype=float)
    contact = np.asarray(foot_height) < 0.0
    lift, touch = flight_events(t, contact, t_start)
    out: dict = {"jumped": lift is not None, "t_liftoff_s": lift, "t_touchdown_s": touch,
                 "t_touchdown_detected_s": t_detected}
    air = (t >= lift) & (t < touch) if lift is not None and touch is not None else \
        np.zeros(t.size, bool)
    out["flight_time_s"] = (touch - lift) if lift is not None and touch is not None else 0.0
    out["touchdown_detection_delay_s"] = (
        t_detected - touch if touch is not None and t_detected is not None else None)
    out["jumping_height_m"] = float(np.max(com_height))
    out["peak_com_height_m"] = float(np.max(com_height))
    out["peak_base_height_m"] = float(np.max(x[:, 2]))
    out["peak_foot_clearance_m"] = float(np.max(np.min(foot_height, axis=1)[air])) \
        if air.any() else 0.0
    if lift is not None:
        i = int(np.searchsorted(t, lift))
        out["takeoff_angular_velocity_rad_s"] = float(np.linalg.norm(x[i, 15:18]))
        out["takeoff_vertical_velocity_mps"] = float(x[i, 5])
        out["flight_angular_velocity_max_rad_s"] = float(
            np.max(np.linalg.norm(x[air, 15:18], axis=1))) if air.any() else 0.0
    roll, pitch = roll_pitch(x)
    if touch is not None:
        after = t >= touch
        out["landing_max_abs_roll_rad"] = float(np.max(np.abs(roll[after])))
        out["landing_max_abs_pitch_rad"] = float(np.max(np.abs(pitch[after])))
        v_xy = np.linalg.norm(x[:, 3:5], axis=1)
        out["landing_xy_settle_time_s"] = settle_time(t, v_xy, settle_speed, touch)
        w_xy = np.linalg.norm(x[:, 15:17], axis=1)
        out["landing_xy_angular_settle_time_s"] = settle_time(t, w_xy, 0.1, touch)
    tilt = np.arccos(np.clip(x[:, 14], -1.0, 1.0))  # R[2, 2]: body z against world z
    out["fell"] = bool(x[-1, 2] < 0.5 * nominal_height or tilt[-1] > 0.8
                       or not np.all(np.isfinite(x)))
    out["final_base_height_m"] = float(x[-1, 2])
    return out


def joint_limit_metrics(torques: np.ndarray, speeds: np.ndarray, effort_limit: np.ndarray,
                        velocity_limit: np.ndarray) -> dict:
    """Peak joint torques and speeds against the robot's limits (Table 2.1 for Panther):
    ``torques_within_limits`` (to 1e-9 N m) and the largest ratios."""
    tau = np.abs(np.asarray(torques, dtype=float))
    w = np.abs(np.asarray(speeds, dtype=float))
    lim_t, lim_w = np.asarray(effort_limit, float), np.asarray(velocity_limit, float)
    return {
        "torques_within_limits": bool(np.all(tau <= lim_t + 1e-9)),
        "max_torque_ratio": float(np.max(tau / lim_t)),
        "max_joint_speed_rad_s": float(np.max(w)),
        "max_joint_speed_ratio": float(np.max(w / lim_w)),
        "max_knee_speed_rad_s": float(np.max(w[:, 2::3])),
        "max_hip_speed_rad_s": float(np.max(w[:, 1::3])),
    }


def qp_metrics(status: np.ndarray) -> dict:
    """Solve times of the wrench QP from its logged ``status`` (T, 5) (one sample per log
    period; repeated solve counts dropped, like :func:`mpc_metrics`)."""
    m = mpc_metrics(status)
    return {k.replace("mpc_", "qp_"): v for k, v in m.items()}


def unwrapped_rotation_y(true_body: np.ndarray) -> np.ndarray:
    """``log(R)_y`` (rad) per sample, continued through +-pi (Fig. 3.16 (c)): the y part
    of the rotation vector of ``R_WB``, unwrapped over time where it jumps by 2 pi."""
    from panther_drake.math.so3 import log_so3

    R = np.asarray(true_body, dtype=float)[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    return np.unwrap(np.array([log_so3(Rk)[1] for Rk in R]))


def kappa_inv_series(true_body: np.ndarray) -> np.ndarray:
    """``kappa^-1(T_Theta)`` of (3.4) per sample of the body states (T, 18)."""
    from panther_drake.math.so3 import euler_zyx_from_rotation, kappa_inv

    R = np.asarray(true_body, dtype=float)[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    return np.array([kappa_inv(euler_zyx_from_rotation(Rk)) for Rk in R])


def tracking_errors(times: np.ndarray, true_body: np.ndarray, X_ref: np.ndarray,
                    dt_ref: float, t_start: float) -> tuple[np.ndarray, np.ndarray]:
    """``|e_p|`` (m) and ``|e_R|`` (rad) of (3.44) per sample against the reference states
    ``X_ref`` (K, 18) sampled every ``dt_ref`` (s) from ``t_start`` (held outside)."""
    from panther_drake.math.so3 import log_so3

    t = np.asarray(times, dtype=float)
    k = np.clip(np.rint((t - t_start) / dt_ref).astype(int), 0, X_ref.shape[0] - 1)
    x = np.asarray(true_body, dtype=float)
    e_p = np.linalg.norm(x[:, 0:3] - X_ref[k, 0:3], axis=1)
    R = x[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    Rd = X_ref[k, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    e_R = np.array([np.linalg.norm(log_so3(a.T @ b)) for a, b in zip(Rd, R, strict=True)])
    return e_p, e_R


def body_corner_heights(true_body: np.ndarray, body_size: np.ndarray) -> np.ndarray:
    """Height (m) above z = 0 of the lowest corner of the body's box (extents
    ``body_size``, centred on B) per sample of the body states (T, 18)."""
    x = np.asarray(true_body, dtype=float)
    R = x[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    half = 0.5 * np.asarray(body_size, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                        for sz in (-1, 1)]) * half
    z = x[:, 2:3] + np.einsum("tj,cj->tc", R[:, 2, :], corners)
    return z.min(axis=1)


def tumble_metrics(times: np.ndarray, true_body: np.ndarray, phase: np.ndarray,
                   foot_height: np.ndarray, X_ref: np.ndarray, dt_ref: float,
                   t_start: float, kinv_ref: np.ndarray, body_size: np.ndarray,
                   settle: float = 0.3) -> dict:
    """Outcome of a controlled tumble from its logs at ``times`` (T,) (s).

    Args:
        true_body: the plant's body states (T, 18); phase: the maneuver phase per sample
            (T,) (1 four feet, 2 hind feet, 3 flight, 4 landing).
        foot_height: the feet's bottoms above the ground (T, 4) (m).
        X_ref, dt_ref, t_start: the reference states, their period and start (s).
        kinv_ref: ``kappa^-1`` along the reference (K,).
        body_size: the body box's extents (m), for its contact with the ground.
        settle: the settling is judged over the last ``settle`` seconds (s).

    ``min_kappa_inv_hind_stance``: the smallest ``kappa^-1`` (3.4) of the true orientation
    while the scheduler has only the hind feet in stance.  ``landed`` (it did not fall,
    chosen criteria): the body's box never touches the ground after the start, and at the
    end the body is upside down within 0.5 rad (the angle between body z and world -z)
    with its origin above 0.12 m.  ``settled``: landed, and over the last ``settle`` s on
    at least three feet with the body slower than 0.5 m/s.
    """
    t = np.asarray(times, dtype=float)
    x = np.asarray(true_body, dtype=float)
    ph = np.rint(np.asarray(phase, dtype=float))
    kinv = kappa_inv_series(x)
    e_p, e_R = tracking_errors(t, x, X_ref, dt_ref, t_start)
    hind = ph == 2
    stance = (ph == 1) | hind
    inverted_tilt = np.arccos(np.clip(-x[:, 14], -1.0, 1.0))  # body z against world -z
    last = t >= t[-1] - settle
    feet_down = np.sum(np.asarray(foot_height) < 0.002, axis=1)
    speed = np.linalg.norm(x[:, 3:6], axis=1)
    corner = body_corner_heights(x, body_size)
    body_touched = bool(np.any(corner[t >= t_start] < 0.0))
    landed = bool(not body_touched and inverted_tilt[-1] < 0.5 and x[-1, 2] > 0.12
                  and np.all(np.isfinite(x)))
    settled = bool(landed and np.all(feet_down[last] >= 3) and np.all(speed[last] < 0.5))
    out = {
        "min_kappa_inv_hind_stance": float(np.min(kinv[hind])) if hind.any() else None,
        "time_kappa_inv_below_0.1_in_contact_s": float(np.sum((kinv < 0.1) & hind)
                                                      * np.median(np.diff(t))),
        "reference_min_kappa_inv": float(np.min(kinv_ref)),
        "peak_e_R_stance_rad": float(np.max(e_R[stance])) if stance.any() else None,
        "peak_e_p_stance_m": float(np.max(e_p[stance])) if stance.any() else None,
        "landed": landed,
        "settled": settled,
        "body_touched_ground": body_touched,
        "min_body_corner_height_m": float(np.min(corner[t >= t_start])),
        "final_inverted_tilt_rad": float(inverted_tilt[-1]),
        "final_base_height_m": float(x[-1, 2]),
        "final_rotation_y_rad": float(unwrapped_rotation_y(x)[-1]),
    }
    return out
