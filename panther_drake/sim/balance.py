"""The tilting platform of the balance experiment (Section 3.5.1, Fig. 3.10).

The robot "stands on a platform pivoted on a sphere" that an operator perturbs; the
controller keeps the body level.  Here the plate is a rigid box on a 2-axis pivot at the
sphere's centre, driven along a prescribed roll/pitch motion::

    world ──pitch (about W y)──► platform_gimbal ──roll (about gimbal x)──► platform

so that ``R_WP = Ry(pitch) Rx(roll)``: the joint angles *are* the plate's roll and pitch
in the ``Rz Ry Rx`` convention of :func:`panther_drake.estimation.complementary.roll_pitch` (yaw 0).

Frames: the plate's body frame P has its origin at the centre of the plate's top surface
(the origin of {P} in Fig. 3.10 (a), under the centre of the four feet), x forward, z up;
at zero tilt the top surface is the plane z = 0 of W, the ground the estimator and the
gait scheduler assume (``ground_height`` 0).  The pivot (the sphere's centre) lies
``pivot_depth`` below P's origin.  Units SI, angles in rad.

Prescribed motion.  Drake 1.51's MultibodyPlant has no kinematic (prescribed-motion)
joints; the robust way it offers is a *PD-controlled joint actuator*
(``JointActuator.set_controller_gains``) fed with the desired state
``[q_d, v_d]`` on the plant's ``desired_state`` input port: with the SAP discrete solver the
PD term is integrated implicitly, so stiff gains (here ``kp`` = 2e4 N m/rad) stay stable at
the 1 ms step and the plate follows the trajectory to within the one-step sample lag
``|v| dt`` (``tests/test_balance.py`` checks it with the robot's mass on the plate).  The
plant must use the SAP solver (``contact_approximation`` sap, similar or lagged), checked.
The desired state comes from a ``TrajectorySource`` of a cubic-Hermite
``PiecewisePolynomial`` sampled from the closed form :func:`platform_motion`.

The thesis gives no amplitude or frequency (the operator perturbs the platform by hand);
the defaults (0.2 rad roll at 0.5 Hz, 0.2 rad pitch at 0.35 Hz, reached by a 1 s smooth
ramp) are chosen.

Estimator caveat: the complementary filter's leg kinematics (2.13) assumes stance feet
fixed in W.  On the plate they move: a foot at ``r`` from the pivot moves at
``|w_P x r|`` (up to ~0.1 m/s vertically at the defaults, front and hind feet in opposite
directions, so their average, which the filter uses, is only the pivot-depth term
``pivot_depth * |w_P|`` ~ 0.04 m/s, horizontal).  The estimated CoM velocity and position
are therefore approximate here; the orientation (from the IMU) is exact.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    PdControllerGains,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from panther_drake.sim.terrain import GROUND_THICKNESS, terrain_properties

#: Joint names, in actuator (and desired-state) order.
JOINTS = ("platform_pitch", "platform_roll")
PLATE_COLOR = np.array([0.45, 0.55, 0.75, 1.0])
SPHERE_COLOR = np.array([0.15, 0.15, 0.15, 1.0])
FLOOR_COLOR = np.array([0.8, 0.8, 0.78, 1.0])
FLOOR_SIZE = 6.0  # m


@dataclass
class PlatformConfig:
    """The tilting platform of ``balance`` (all values chosen: the thesis gives none).

    Attributes:
        enabled: add the platform (the ``balance`` scenario); a plain run has none.
        size: plate extents x, y, thickness (m): chosen 0.5 x 0.35 x 0.02, wide enough
            for the feet (+-0.15 m, +-0.094 m) at any tilt.
        mass: plate mass (kg): chosen 2.
        pivot_depth: the pivot (sphere centre) lies this far below the plate's top (m):
            chosen 0.07, the plate thickness plus the drawn sphere's radius (0.05 m).
        center_xy: pivot position in W x, y (m): under the centre of the feet.
        roll_amplitude, pitch_amplitude: tilt amplitudes (rad): chosen 0.2 each.
        roll_frequency, pitch_frequency: tilt frequencies (Hz): chosen 0.5 and 0.35
            (incommensurate, so the tilt sweeps every direction).
        roll_phase, pitch_phase: phases of the sinusoids (rad).
        start_time: the motion starts here (s).
        ramp_time: the amplitudes rise from 0 to full over this time by a smoothstep (s),
            so the prescribed velocity and acceleration are continuous.
        kp, kd: gains of the PD-controlled actuators that impose the motion (N m/rad,
            N m s/rad): chosen stiff (implicit in SAP).
        effort_limit: their torque limit (N m).
        mu: friction coefficient of the plate (the ground's 0.8).
        sample_period: the prescribed trajectory's cubic-Hermite knots are this far apart
            (s).
    """

    enabled: bool = False
    size: list[float] = field(default_factory=lambda: [0.5, 0.35, 0.02])
    mass: float = 2.0
    pivot_depth: float = 0.07
    center_xy: list[float] = field(default_factory=lambda: [0.0, 0.0])
    roll_amplitude: float = 0.2
    roll_frequency: float = 0.5
    roll_phase: float = 0.0
    pitch_amplitude: float = 0.2
    pitch_frequency: float = 0.35
    pitch_phase: float = 0.0
    start_time: float = 1.0
    ramp_time: float = 1.0
    kp: float = 2e4
    kd: float = 2e2
    effort_limit: float = 1e4
    mu: float = 0.8
    sample_period: float = 5e-3

    def validate(self) -> "PlatformConfig":
        """Raises ValueError on a bad value; returns ``self``."""
        size = np.asarray(self.size, dtype=float)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise ValueError(f"PlatformConfig.size must be 3 positive lengths, got {self.size}")
        if not self.pivot_depth > size[2]:
            raise ValueError("PlatformConfig.pivot_depth must exceed the plate thickness "
                             f"({size[2]} m), got {self.pivot_depth}")
        if len(self.center_xy) != 2 or not np.all(np.isfinite(self.center_xy)):
            raise ValueError("PlatformConfig.center_xy must be 2 finite numbers")
        for name in ("mass", "kp", "effort_limit", "sample_period"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"PlatformConfig.{name} must be positive, got {value}")
        for name in ("roll_amplitude", "pitch_amplitude", "roll_frequency",
                     "pitch_frequency", "start_time", "ramp_time", "kd", "mu"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"PlatformConfig.{name} must be >= 0, got {value}")
        if max(self.roll_amplitude, self.pitch_amplitude) >= 0.6:
            raise ValueError("PlatformConfig amplitudes must be below 0.6 rad")
        return self

    @property
    def sphere_radius(self) -> float:
        """Radius of the drawn sphere: it touches the plate's underside (m)."""
        return self.pivot_depth - self.size[2]

    def amplitude(self) -> float:
        """The larger of the two tilt amplitudes (rad)."""
        return float(max(self.roll_amplitude, self.pitch_amplitude))


def _smoothstep(t: np.ndarray, start: float, ramp: float) -> tuple[np.ndarray, np.ndarray]:
    """``s(t)`` rising smoothly (quintic ``10 tau^3 - 15 tau^4 + 6 tau^5``, so the
    prescribed velocity and acceleration are continuous) from 0 at ``start`` to 1 at
    ``start + ramp``, and ``ds/dt`` (1/s)."""
    if ramp <= 0.0:
        return (t >= start).astype(float), np.zeros_like(t)
    tau = np.clip((t - start) / ramp, 0.0, 1.0)
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            30 * tau**2 * (1 - tau) ** 2 / ramp)


def platform_motion(t: float | np.ndarray, config: PlatformConfig
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The prescribed joint angles ``[pitch, roll]`` (rad) and rates (rad/s) at ``t`` (s).

    ``angle_j(t) = s(t) A_j sin(2 pi f_j (t - t0) + phi_j)``, ``s`` the smooth ramp from
    ``start_time`` (:func:`_smoothstep`).  For an array ``t`` (T,) the outputs are (T, 2).
    """
    t_arr = np.atleast_1d(np.asarray(t, dtype=float))
    s, ds = _smoothstep(t_arr, config.start_time, config.ramp_time)
    tau = np.maximum(t_arr - config.start_time, 0.0)
    q, v = [], []
    for amp, freq, phase in ((config.pitch_amplitude, config.pitch_frequency,
                              config.pitch_phase),
                             (config.roll_amplitude, config.roll_frequency,
                              config.roll_phase)):
        w = 2 * np.pi * freq
        arg = w * tau + phase
        q.append(s * amp * np.sin(arg))
        v.append(ds * amp * np.sin(arg) + s * amp * w * np.cos(arg) * (t_arr >= config.start_time))
    q_out, v_out = np.stack(q, axis=1), np.stack(v, axis=1)
    if np.ndim(t) == 0:
        return q_out[0], v_out[0]
    return q_out, v_out


def platform_trajectory(config: PlatformConfig, duration: float) -> PiecewisePolynomial:
    """A cubic-Hermite ``PiecewisePolynomial`` (2 rows: pitch, roll) of
    :func:`platform_motion` on ``[0, duration]`` with knots every ``sample_period``."""
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    n = max(2, int(np.ceil(duration / config.sample_period)) + 1)
    breaks = np.linspace(0.0, duration, n)
    q, v = platform_motion(breaks, config)
    return PiecewisePolynomial.CubicHermite(breaks, q.T, v.T)


def rotation_from_angles(pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """``R_WP = Ry(pitch) Rx(roll)`` (..., 3, 3) of the platform's joint angles (rad)."""
    pitch, roll = np.asarray(pitch, dtype=float), np.asarray(roll, dtype=float)
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    z = np.zeros_like(cp)
    return np.stack([np.stack([cp, sp * sr, sp * cr], -1),
                     np.stack([z, cr, -sr], -1),
                     np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def platform_angular_velocity(state: np.ndarray) -> np.ndarray:
    """The plate's angular velocity in its own frame, ``w_P`` (T, 3) (rad/s), from its
    logged state (T, 4) ``[pitch, roll, pitch_rate, roll_rate]``:
    ``w_W = pitch_dot e_y + Ry(pitch) roll_dot e_x``, so
    ``w_P = Rx(roll)^T pitch_dot e_y + roll_dot e_x``."""
    x = np.asarray(state, dtype=float)
    roll, pitch_dot, roll_dot = x[:, 1], x[:, 2], x[:, 3]
    return np.stack([roll_dot, np.cos(roll) * pitch_dot, -np.sin(roll) * pitch_dot], axis=1)


@dataclass
class Platform:
    """Handles to the platform in a plant."""

    config: PlatformConfig
    model: ModelInstanceIndex
    plate: RigidBody
    joints: tuple[RevoluteJoint, RevoluteJoint]
    #: World height of the floor's top (m).
    floor_height: float
    source: TrajectorySource | None = None


def lowest_plate_point(config: PlatformConfig) -> float:
    """The lowest world height (m) a corner of the plate reaches at full amplitude."""
    lx, ly, th = (np.asarray(config.size, dtype=float) / 2) * [1, 1, 2]
    corners = np.array([[sx * lx, sy * ly, config.pivot_depth - th]
                        for sx in (-1, 1) for sy in (-1, 1)])
    lowest = 0.0
    for p in (-config.pitch_amplitude, config.pitch_amplitude):
        for r in (-config.roll_amplitude, config.roll_amplitude):
            z = (rotation_from_angles(p, r) @ corners.T)[2] - config.pivot_depth
            lowest = min(lowest, float(z.min()))
    return lowest


def add_platform(plant: MultibodyPlant, config: PlatformConfig) -> Platform:
    """Adds the plate, its 2-axis pivot, the drawn sphere and a floor to ``plant`` (before
    Finalize) in a model instance ``platform``.

    The floor (collision and visual) sits below the lowest point of the plate at full
    tilt, so the plate never touches it but a robot that falls off lands on it.
    """
    config.validate()
    if plant.get_discrete_contact_solver() != DiscreteContactSolver.kSap:
        raise ValueError("the platform's implicit PD actuators need the SAP solver: use "
                         "plant.contact_approximation sap, similar or lagged")
    model = plant.AddModelInstance("platform")
    lx, ly, th = config.size
    world = plant.world_body()
    pivot = np.array([config.center_xy[0], config.center_xy[1], -config.pivot_depth])
    gimbal = plant.AddRigidBody("platform_gimbal", model, SpatialInertia(
        0.05, np.zeros(3), UnitInertia.SolidSphere(0.02)))  # chosen, small
    plate = plant.AddRigidBody("platform", model, SpatialInertia.SolidBoxWithMass(
        config.mass, lx, ly, th).Shift([0.0, 0.0, th / 2]))  # about P: box centre th/2 below
    F_pivot = plant.AddFrame(FixedOffsetFrame("platform_pivot", world.body_frame(),
                                              RigidTransform(pivot)))
    F_plate_pivot = plant.AddFrame(FixedOffsetFrame(
        "platform_pivot_on_plate", plate.body_frame(),
        RigidTransform([0.0, 0.0, -config.pivot_depth])))
    pitch = plant.AddJoint(RevoluteJoint(JOINTS[0], F_pivot, gimbal.body_frame(),
                                         [0.0, 1.0, 0.0]))
    roll = plant.AddJoint(RevoluteJoint(JOINTS[1], gimbal.body_frame(), F_plate_pivot,
                                        [1.0, 0.0, 0.0]))
    for joint in (pitch, roll):
        actuator = plant.AddJointActuator(f"{joint.name()}_actuator", joint,
                                          config.effort_limit)
        actuator.set_controller_gains(PdControllerGains(p=config.kp, d=config.kd))

    X_PG = RigidTransform([0.0, 0.0, -th / 2])
    plant.RegisterCollisionGeometry(plate, X_PG, Box(lx, ly, th), "platform_collision",
                                    terrain_properties(config.mu))
    plant.RegisterVisualGeometry(plate, X_PG, Box(lx, ly, th), "platform_visual",
                                 PLATE_COLOR)
    radius = config.sphere_radius
    plant.RegisterVisualGeometry(world, RigidTransform(pivot), Sphere(radius),
                                 "platform_sphere_visual", SPHERE_COLOR)
    floor = min(-config.pivot_depth - radius, lowest_plate_point(config) - 0.02)
    post = -config.pivot_depth - radius - floor
    if post > 1e-3:
        plant.RegisterVisualGeometry(
            world, RigidTransform(pivot + np.array([0.0, 0.0, -radius - post / 2])),
            Cylinder(0.4 * radius, post), "platform_post_visual", SPHERE_COLOR)
    X_WF = RigidTransform([0.0, 0.0, floor - GROUND_THICKNESS / 2])
    plant.RegisterCollisionGeometry(world, X_WF, Box(40.0, 40.0, GROUND_THICKNESS),
                                    "platform_floor", terrain_properties(config.mu))
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, floor - 0.001
                                                        - GROUND_THICKNESS / 2]),
                                 Box(FLOOR_SIZE, FLOOR_SIZE, GROUND_THICKNESS),
                                 "platform_floor_visual", FLOOR_COLOR)
    return Platform(config=config, model=model, plate=plate, joints=(pitch, roll),
                    floor_height=floor)


def connect_platform(builder: DiagramBuilder, plant: MultibodyPlant, platform: Platform,
                     duration: float) -> TrajectorySource:
    """Feeds the platform actuators' desired state ``[q_d, v_d]`` from a TrajectorySource
    of :func:`platform_trajectory` over ``[0, duration]`` (held after it), and zero
    feed-forward torque.  Call after Finalize."""
    from pydrake.systems.primitives import ConstantVectorSource

    source = builder.AddNamedSystem("platform_motion", TrajectorySource(
        platform_trajectory(platform.config, duration), output_derivative_order=1,
        zero_derivatives_beyond_limits=True))
    builder.Connect(source.get_output_port(),
                    plant.get_desired_state_input_port(platform.model))
    zero = builder.AddNamedSystem("platform_feedforward", ConstantVectorSource(np.zeros(2)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(platform.model))
    platform.source = source
    return source


def plate_heights(platform_states: np.ndarray, points_W: np.ndarray,
                  config: PlatformConfig) -> np.ndarray:
    """Signed heights (m) of world points above the plate's top plane.

    Args:
        platform_states: (T, 4) ``[pitch, roll, pitch_rate, roll_rate]``.
        points_W: (T, K, 3) points in W (m).
    """
    x = np.asarray(platform_states, dtype=float)
    R = rotation_from_angles(x[:, 0], x[:, 1])  # (T, 3, 3)
    pivot = np.array([config.center_xy[0], config.center_xy[1], -config.pivot_depth])
    normal = R[:, :, 2]  # z axis of P in W
    origin = pivot + R @ np.array([0.0, 0.0, config.pivot_depth])  # (T, 3)
    d = np.asarray(points_W, dtype=float) - origin[:, None, :]
    return np.einsum("tkj,tj->tk", d, normal)


def _stats(a: np.ndarray) -> tuple[float, float]:
    return float(np.max(np.abs(a))), float(np.sqrt(np.mean(a**2)))


def balance_metrics(times: np.ndarray, body_roll: np.ndarray, body_pitch: np.ndarray,
                    platform_states: np.ndarray, config: PlatformConfig,
                    judge_from: float | None = None) -> dict:
    """Body vs platform roll/pitch (rad) statistics of a balance run.

    Args:
        times: sample times (T,) (s).
        body_roll, body_pitch: the body's true roll and pitch (T,) (rad).
        platform_states: the plate's joint state (T, 4) ``[pitch, roll, rates]``.
        judge_from: statistics use samples from this time on (default: the motion's
            start, ``config.start_time``).

    Returns the max and RMS of |roll| and |pitch| of both, the ratios body / platform of
    the max and RMS of the tilt ``sqrt(roll^2 + pitch^2)`` and per axis, and
    ``balance_ratio_ok`` (max-ratio of both axes at most 1/3, a chosen acceptance bound).
    """
    n = min(len(times), len(body_roll), len(body_pitch), len(platform_states))
    t = np.asarray(times[:n], dtype=float)
    start = config.start_time if judge_from is None else judge_from
    sel = t >= start
    if not np.any(sel):
        raise ValueError(f"balance_metrics: no samples after t = {start} s")
    br, bp = np.asarray(body_roll[:n])[sel], np.asarray(body_pitch[:n])[sel]
    pp, pr = np.asarray(platform_states[:n, 0])[sel], np.asarray(platform_states[:n, 1])[sel]
    out = {"platform_roll_amplitude_rad": float(config.roll_amplitude),
           "platform_pitch_amplitude_rad": float(config.pitch_amplitude),
           "platform_roll_frequency_hz": float(config.roll_frequency),
           "platform_pitch_frequency_hz": float(config.pitch_frequency),
           "balance_judged_from_s": float(start)}
    for who, roll, pitch in (("platform", pr, pp), ("body", br, bp)):
        for axis, a in (("roll", roll), ("pitch", pitch), ("tilt", np.hypot(roll, pitch))):
            mx, rms = _stats(a)
            out[f"{who}_max_abs_{axis}_rad"] = mx
            out[f"{who}_rms_{axis}_rad"] = rms
    for axis in ("roll", "pitch", "tilt"):
        for stat in ("max_abs", "rms"):
            den = out[f"platform_{stat}_{axis}_rad"]
            out[f"balance_ratio_{stat}_{axis}"] = (out[f"body_{stat}_{axis}_rad"] / den
                                                   if den > 0 else float("nan"))
    out["balance_ratio_ok"] = bool(out["balance_ratio_max_abs_roll"] <= 1 / 3
                                   and out["balance_ratio_max_abs_pitch"] <= 1 / 3)
    return out


def foot_positions(handles, states: np.ndarray) -> np.ndarray:
    """World positions (T, 4, 3) (m) of the foot sphere centres (FL, FR, HL, HR) of a
    LocomotionDiagram's robot per logged model state (T, nq + nv)."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    frames = [plant.GetFrameByName(name, model) for name in handles.robot.description.foot_links]
    out = np.empty((len(states), 4, 3))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, model, x)
        for i, frame in enumerate(frames):
            out[k, i] = frame.CalcPoseInWorld(context).translation()
    return out


def balance_logs_and_metrics(handles, logs: dict, times: np.ndarray) -> dict:
    """For a run with a platform: adds ``logs["platform"]`` (T, 4) (its joint state) and
    ``logs["platform_angular_velocity"]`` (T, 3) (:func:`platform_angular_velocity`),
    replaces ``logs["foot_height"]`` / ``logs["in_contact"]`` by the heights of the foot
    spheres' bottoms above the plate's top plane (m) (negative: in contact), and returns
    :func:`balance_metrics` of the body's true roll/pitch vs the platform's (plus
    ``platform_max_foot_slip_m``, the largest horizontal drift of a foot relative to the
    plate, in P)."""
    from panther_drake.estimation.complementary import roll_pitch

    platform: Platform = handles.platform
    cfg = platform.config
    state = handles.loggers["platform"].FindLog(handles.last_context).data().T
    n = min(len(times), len(state), len(logs["state"]), len(logs["true_body"]))
    logs["platform"] = state
    logs["platform_angular_velocity"] = platform_angular_velocity(state)
    feet = foot_positions(handles, logs["state"][:n])
    heights = plate_heights(state[:n], feet, cfg) - handles.robot.foot_radius
    logs["foot_height"] = heights
    logs["in_contact"] = heights < 0.0
    # Feet in P: R_WP^T (p_WF - p_WPo); their drift from the first sample (slip).
    R = rotation_from_angles(state[:n, 0], state[:n, 1])
    pivot = np.array([cfg.center_xy[0], cfg.center_xy[1], -cfg.pivot_depth])
    origin = pivot + R @ np.array([0.0, 0.0, cfg.pivot_depth])
    feet_P = np.einsum("tji,tkj->tki", R, feet - origin[:, None, :])
    slip = np.linalg.norm(feet_P[:, :, :2] - feet_P[:1, :, :2], axis=2)
    roll, pitch = roll_pitch(logs["true_body"][:n])
    out = balance_metrics(times[:n], roll, pitch, state[:n], cfg)
    out["platform_max_foot_slip_m"] = float(np.max(slip))
    return out
