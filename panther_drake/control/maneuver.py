"""Aperiodic maneuvers (the squat jump of Section 2.6, the twist jump of Section 3.3.3, the
controlled tumble of Section 3.5.4): their phase machine, the landing reference and the
laws of the legs that are not in stance.

**Phases.**  A maneuver is a fixed sequence of timed stance phases (each with its set of
legs in contact), then a flight, then a landing::

    0 before the start (standing) -> 1..P timed phases -> P+1 flight -> P+2 landing

The machine is the FSM of Section 3.4.1 for one aperiodic schedule: a timed phase ends on
the time guard ``t - t_start >= phase_end[i]`` (the reset starts the next phase's dwell);
the flight ends on the event guard of the event-based FSM, a touchdown detected by the
contact observer (Section 2.4.3) on at least ``touchdown_count`` legs once the flight has
lasted ``min_flight_fraction`` of its nominal time (earlier detections are the lift-off's
and the swinging legs' transients), or, without one, when it reaches
``max_flight_fraction`` of it.  The landing lasts to the end of the run.

Each phase says which legs the estimator treats as on the ground (``contact_state``)
and which legs the joint controller drives with stance forces (``stance_legs``): the
timed phases' contact legs for both; none in flight; in the landing all four are on the
ground, and they take stance forces when the landing is force-controlled (the squat
jump's QP) and not when it is an impedance (the tumble's, Section 3.5.4).

**The landing reference** (:func:`landing_reference`) for a force-controlled landing
(chosen; Section 2.6.2 gives only the damping ``K_pdot = diag(30, 30, 50)`` N s/m): from
the touchdown state ``(p_td, v_td)`` the CoM is brought to rest with a constant
deceleration over a vertical stroke ``s``, ``a = -v_td / T_stop`` with ``T_stop = 2 s /
|v_td,z|``, then the height rises back to the standing height along a cubic over
``t_rise``; the feed-forward force is ``m (g e_z + a)``.

**Legs not in stance.**  In flight each leg follows a desired foot point relative to the
body, blended from where its foot was at lift-off to a landing posture by the cubic
``3 s^2 - 2 s^3`` over ``t_blend`` (:func:`posture_blend`), and tracked by the
swing-leg law (2.14)-(2.16) of :mod:`panther_drake.control.swing`
(:func:`posture_torques`).  The tumble's legs instead follow joint angles, interpolated
the same way, under a joint-space impedance (:func:`joint_impedance_torques`): its legs
swing over the body (the hip turns by about pi), where a straight foot path would pass
through the hip.

Frames: W world (z up), B body; units SI.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from panther_drake.control.swing import SwingGains, swing_leg_torque
from panther_drake.dynamics.swing_leg import swing_leg_dynamics
from panther_drake.jit import all_finite, njit
from panther_drake.robots.quadruped import LegGeometry

__all__ = ["MANEUVER_STATE_SIZE", "LandingProfile", "ManeuverPhasesConfig", "ManeuverTiming",
           "contact_flags", "flight_phase", "initial_state", "joint_impedance_torques",
           "landing_phase", "landing_reference", "maneuver_step", "posture_blend",
           "posture_torques", "predicted_contact"]

#: The phase machine's state: ``[phase, t_phase_start (s), touchdown time (s, NaN before),
#: lift-off time (s, NaN before)]``.
MANEUVER_STATE_SIZE = 4


@dataclass
class ManeuverPhasesConfig:
    """The event guard of the flight (module docstring); none of it is in the thesis.

    Attributes:
        min_flight_fraction: detections before this fraction of the nominal flight are
            ignored: chosen 0.5 (the lift-off and the legs' swing to the landing posture
            excite the knee residual of (2.18) early in the flight).
        max_flight_fraction: without a detection the landing starts here: chosen 1.5.
        touchdown_count: detections needed to declare the touchdown: chosen 1 (the first
            foot down starts the landing, Section 2.6.2).
    """

    min_flight_fraction: float = 0.5  # chosen
    max_flight_fraction: float = 1.5  # chosen
    touchdown_count: int = 1  # chosen

    def validate(self) -> "ManeuverPhasesConfig":
        if not (0.0 <= self.min_flight_fraction <= 1.0 <= self.max_flight_fraction
                and math.isfinite(self.max_flight_fraction)):
            raise ValueError("ManeuverPhasesConfig: need 0 <= min_flight_fraction <= 1 <= "
                             "max_flight_fraction < inf")
        if int(self.touchdown_count) != self.touchdown_count or not 1 <= \
                self.touchdown_count <= 4:
            raise ValueError("ManeuverPhasesConfig.touchdown_count must be 1..4")
        return self


class ManeuverTiming(NamedTuple):
    """A maneuver's schedule, for the compiled phase machine.

    Attributes:
        t_start: the first timed phase starts here (s, simulation time).
        phase_end: (P,) end of each timed phase, from ``t_start`` (s), increasing.
        phase_contact: (P, 4) legs in contact in each timed phase (1/0).
        flight_time: nominal flight duration (s).
        min_flight_fraction, max_flight_fraction, touchdown_count: the event guard.
        landing_stance: the landing drives the legs with stance forces (1) or not (0).
    """

    t_start: float
    phase_end: np.ndarray
    phase_contact: np.ndarray
    flight_time: float
    min_flight_fraction: float
    max_flight_fraction: float
    touchdown_count: int
    landing_stance: bool


@njit
def flight_phase(timing: ManeuverTiming) -> int:
    """The flight's phase number, ``P + 1``."""
    return timing.phase_end.shape[0] + 1


@njit
def landing_phase(timing: ManeuverTiming) -> int:
    """The landing's phase number, ``P + 2``."""
    return timing.phase_end.shape[0] + 2


def initial_state() -> np.ndarray:
    """Before the start: phase 0, no touchdown or lift-off yet."""
    return np.array([0.0, 0.0, math.nan, math.nan])


@njit
def maneuver_step(timing: ManeuverTiming, state: np.ndarray, t: float,
                  detected: np.ndarray) -> np.ndarray:
    """The phase machine's next state at time ``t`` (s) with the observer's touchdown
    detections ``detected`` (4, 1/0) (module docstring)."""
    if not (all_finite(detected) and math.isfinite(t)):
        raise ValueError("maneuver phases: time or contact_detected is NaN or inf")
    out = state.copy()
    phase = int(state[0] + 0.5)
    P = timing.phase_end.shape[0]
    eps = 1e-9
    if phase == 0 and t >= timing.t_start - eps:
        phase, out[1] = 1, timing.t_start
    while 1 <= phase <= P and t - timing.t_start >= timing.phase_end[phase - 1] - eps:
        out[1] = timing.t_start + timing.phase_end[phase - 1]
        phase += 1
        if phase == P + 1:
            out[3] = out[1]  # lift-off
    if phase == P + 1:
        elapsed = t - out[1]
        n = 0
        for i in range(4):
            if detected[i] > 0.5:
                n += 1
        if (elapsed >= timing.min_flight_fraction * timing.flight_time - eps
                and n >= timing.touchdown_count) or \
                elapsed >= timing.max_flight_fraction * timing.flight_time - eps:
            phase, out[1], out[2] = P + 2, t, t
    out[0] = float(phase)
    return out


@njit
def contact_flags(timing: ManeuverTiming, phase: int) -> tuple[np.ndarray, np.ndarray]:
    """``(contact_state, stance_legs)`` (4 each, 1/0) of a phase (module docstring)."""
    P = timing.phase_end.shape[0]
    if phase == 0:
        return np.ones(4), np.ones(4)
    if phase <= P:
        c = timing.phase_contact[phase - 1].astype(np.float64)
        return c.copy(), c.copy()
    if phase == P + 1:
        return np.zeros(4), np.zeros(4)
    return np.ones(4), (np.ones(4) if timing.landing_stance else np.zeros(4))


@njit
def predicted_contact(timing: ManeuverTiming, state: np.ndarray, t: float, dt: float,
                      horizon: int) -> np.ndarray:
    """The legs in contact (``horizon``, 4) at ``t + k dt`` as the schedule predicts
    them: the current phase now, later phases by their times (the flight by its nominal
    time, then the landing's four legs)."""
    out = np.zeros((horizon, 4))
    phase = int(state[0] + 0.5)
    P = timing.phase_end.shape[0]
    for k in range(horizon):
        tk = t + k * dt
        if k == 0:
            p = phase
        elif phase == 0 and tk < timing.t_start:
            p = 0
        elif phase >= P + 2:
            p = P + 2
        else:
            s = tk - timing.t_start
            p = P + 1
            for i in range(P):
                if s < timing.phase_end[i]:
                    p = i + 1
                    break
            if p == P + 1:
                start = timing.t_start + timing.phase_end[P - 1]
                if phase == P + 1:
                    start = state[1]
                if tk - start >= timing.flight_time:
                    p = P + 2
        out[k] = contact_flags(timing, p)[0]
    return out


class LandingProfile(NamedTuple):
    """The landing reference's numbers (module docstring).

    Attributes:
        stroke: vertical stopping distance ``s`` (m).
        stand_height: CoM height to rise back to (m).
        t_rise: duration of the rise (s).
        min_speed: the stop uses at least this touchdown speed (m/s), so that a slow
            touchdown still gets a finite stop time.
    """

    stroke: float
    stand_height: float
    t_rise: float
    min_speed: float


@njit
def landing_reference(p_td: np.ndarray, v_td: np.ndarray, t: float, mass: float,
                      gravity: float, profile: LandingProfile
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p_d, v_d, f_ff)`` (m, m/s, N; W) at ``t`` (s) after the touchdown at ``p_td``,
    ``v_td`` (module docstring)."""
    speed = max(abs(v_td[2]), profile.min_speed)
    t_stop = 2.0 * profile.stroke / speed
    p_d = p_td.copy()
    v_d = np.zeros(3)
    f_ff = np.zeros(3)
    f_ff[2] = mass * gravity
    if t < t_stop:
        a = -v_td / t_stop
        p_d += v_td * t + 0.5 * a * t * t
        v_d[:] = v_td + a * t
        f_ff += mass * a
        return p_d, v_d, f_ff
    p_d += 0.5 * v_td * t_stop
    z0 = p_d[2]
    s = min((t - t_stop) / profile.t_rise, 1.0)
    b = 3.0 * s * s - 2.0 * s * s * s
    db = (6.0 * s - 6.0 * s * s) / profile.t_rise
    ddb = (6.0 - 12.0 * s) / profile.t_rise ** 2 if s < 1.0 else 0.0
    dz = profile.stand_height - z0
    p_d[2] = z0 + b * dz
    v_d[2] = db * dz
    f_ff[2] += mass * ddb * dz
    return p_d, v_d, f_ff


@njit
def posture_blend(p0: np.ndarray, p1: np.ndarray, t: float, t_blend: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration at ``t`` (s) of the cubic blend ``p0 + (3 s^2 -
    2 s^3) (p1 - p0)``, ``s = t / t_blend`` clipped to [0, 1] (any shape of ``p0``, ``p1``:
    foot points or joint angles)."""
    s = min(max(t / t_blend, 0.0), 1.0)
    d = p1 - p0
    b = 3.0 * s * s - 2.0 * s * s * s
    inside = 0.0 < t < t_blend
    db = (6.0 * s - 6.0 * s * s) / t_blend if inside else 0.0
    ddb = (6.0 - 12.0 * s) / t_blend ** 2 if inside else 0.0
    return p0 + b * d, db * d, ddb * d


@njit
def posture_torques(legs: LegGeometry, kinematics: np.ndarray, q: np.ndarray,
                    v: np.ndarray, start_B: np.ndarray, target_B: np.ndarray,
                    elapsed: np.ndarray, t_blend: float, gains: SwingGains) -> np.ndarray:
    """Joint torques (12, N m) of the swing-leg law (2.14)-(2.16) holding each foot ``i``
    on the blend from ``start_B[i]`` to ``target_B[i]`` ((4, 3), B, m) ``elapsed[i]`` (s)
    after its lift-off (NaN: not lifted off, zero torque), from the legs' ``kinematics``
    vector (84) and joint angles and rates ``q``, ``v`` (12)."""
    if not (all_finite(kinematics) and all_finite(q) and all_finite(v)
            and all_finite(start_B) and all_finite(target_B)):
        raise ValueError("posture controller: an input contains NaN or inf")
    tau = np.zeros(12)
    if np.all(np.isnan(elapsed)):
        return tau
    D, h = swing_leg_dynamics(legs, q, v)
    for i in range(4):
        if math.isnan(elapsed[i]):
            continue
        p_d, v_d, a_d = posture_blend(start_B[i], target_B[i], elapsed[i], t_blend)
        J = np.ascontiguousarray(kinematics[12 + 9 * i: 21 + 9 * i].reshape(3, 3))
        tau[3 * i: 3 * i + 3] = swing_leg_torque(
            D[i], h[i], J, kinematics[60 + 3 * i: 63 + 3 * i], kinematics[3 * i: 3 * i + 3],
            kinematics[48 + 3 * i: 51 + 3 * i], p_d, v_d, a_d, gains)
    return tau


@njit
def joint_impedance_torques(q: np.ndarray, v: np.ndarray, q_start: np.ndarray,
                            q_target: np.ndarray, elapsed: np.ndarray, t_blend: float,
                            kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """Joint-space impedance (12, N m): ``kp (q_d - q) + kd (q_dot_d - q_dot)`` about leg
    ``i``'s blend ``q_d(t)`` from ``q_start`` to ``q_target`` (rad) ``elapsed[i]`` (s)
    after its lift-off (NaN: not lifted off, zero torque) (module docstring)."""
    if not (all_finite(q) and all_finite(v) and all_finite(q_start)
            and all_finite(q_target)):
        raise ValueError("joint impedance: an input contains NaN or inf")
    tau = np.zeros(12)
    for i in range(4):
        if math.isnan(elapsed[i]):
            continue
        a, b = 3 * i, 3 * i + 3
        q_d, v_d, _ = posture_blend(q_start[a:b], q_target[a:b], elapsed[i], t_blend)
        tau[a:b] = kp[a:b] * (q_d - q[a:b]) + kd[a:b] * (v_d - v[a:b])
    return tau
