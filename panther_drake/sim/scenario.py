"""Scenarios: everything a simulation run varies, as plain data loadable from YAML, and the
named scenarios of ``panther sim NAME``.

A scenario is a dataclass; :func:`load_scenario` reads YAML overrides with Drake's
``yaml_load_typed`` and then validates, so bad values fail with one clear message.  Every
field means one thing: nothing a scenario holds is overwritten when the diagram is built
(the gait and its start, the command and the ground-truth switch are the scenario's; the
systems' configurations hold only what is theirs).

This module must not use string annotations: ``yaml_load_typed`` reads the field types.
"""

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn, TypeVar

import numpy as np
from pydrake.multibody.plant import DiscreteContactApproximation

from panther_drake import catalog
from panther_drake.control import gait as gait_mod
from panther_drake.control.joint import JointControllerConfig
from panther_drake.control.model_error import ModelErrorIntegralConfig
from panther_drake.control.swing import SwingConfig
from panther_drake.estimation.sensors import AttitudeFilterConfig, SensorConfig
from panther_drake.planning.terrain import TerrainBox
from panther_drake.robots.actuator import FrictionParams
from panther_drake.sim.balance import PlatformConfig
from panther_drake.sim.metrics import HealthEnvelope
from panther_drake.systems.contact_observer import MomentumObserverConfig
from panther_drake.systems.gait import GaitSchedulerConfig, check_bound
from panther_drake.systems.maneuver import ManeuverSchedulerConfig
from panther_drake.systems.maneuver_mpc import ManeuverMpcConfig
from panther_drake.systems.posture import PostureControllerConfig
from panther_drake.systems.push import PushConfig
from panther_drake.systems.rf_mpc import F_MPC_TABLE_B2, RfMpcControllerConfig
from panther_drake.systems.state_estimator import StateEstimatorConfig
from panther_drake.systems.wrench_qp import WrenchQpControllerConfig

#: The discrete contact approximations a scenario may ask for: those of the installed Drake,
#: by the names ``MultibodyPlantConfig.discrete_contact_approximation`` takes (Drake 1.51 has
#: tamsi, sap, similar and lagged; Drake 1.58 removed TAMSI).
CONTACT_APPROXIMATIONS = tuple(name.removeprefix("k").lower()
                               for name in DiscreteContactApproximation.__members__)


def check_contact_approximation(name: str) -> None:
    """Raises ValueError (one line, listing the available ones) unless the installed Drake
    has the discrete contact approximation ``name``."""
    if name not in CONTACT_APPROXIMATIONS:
        raise ValueError(f"plant.contact_approximation must be one of this Drake's "
                         f"{', '.join(CONTACT_APPROXIMATIONS)}, got {name!r}")


class ScenarioError(ValueError):
    """A scenario is malformed or has values out of range."""


def _fail(name: str, message: str) -> NoReturn:
    raise ScenarioError(f"scenario {name!r}: {message}")


def _finite(value) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def _positive(s, name: str, value) -> None:
    if not (_finite(value) and value > 0):
        _fail(s.name, f"{name} must be a positive finite number, got {value!r}")


def _nonnegative(s, name: str, value) -> None:
    if not (_finite(value) and value >= 0):
        _fail(s.name, f"{name} must be a non-negative finite number, got {value!r}")


def _vector(s, name: str, value, size: int) -> None:
    if len(value) != size or not all(_finite(v) for v in value):
        _fail(s.name, f"{name} must be {size} finite numbers, got {value!r}")


#: The fastest planar command (m/s) a locomotion scenario accepts: the thesis' fastest
#: controlled gait, the bound to 2.5 m/s (Fig. 3.4).
MAX_SPEED = 2.5
#: The fastest yaw-rate command (rad/s) a locomotion scenario accepts (chosen; the thesis
#: gives no turning rate: four times ``trot-walk-turn``'s 0.5 rad/s).
MAX_YAW_RATE = 2.0


def _log_period(s) -> None:
    _positive(s, "log_period", s.log_period)
    if s.log_period >= s.duration:
        _fail(s.name, f"log_period {s.log_period:g} s is not below the run's duration, "
                      f"{s.duration:g} s (the logs would hold one sample)")


def _pushes_inside(s) -> None:
    for i, push in enumerate(s.pushes):
        if push.start_time + push.duration > s.duration:
            _fail(s.name, f"pushes[{i}] ({push.start_time:g} s for {push.duration:g} s) "
                          f"ends after the {s.duration:g} s run")


def height_range(robot) -> tuple[float, float]:
    """The base heights (m) a stance can hold: the hip above the foot's centre between a
    quarter and 95 % of the leg's length (thigh + shank; fully stretched is singular),
    plus the foot's radius and the hips' height in the base frame."""
    leg = float(np.min(robot.thigh_lengths + robot.shank_lengths))
    hip_z = float(np.min(robot.hip_positions_B[:, 2]))
    low, high = 0.25 * leg, 0.95 * leg
    return (-hip_z + low + robot.foot_radius, -hip_z + high + robot.foot_radius)


@dataclass
class PlantConfig:
    """How the MultibodyPlant is built.

    Attributes:
        time_step: discrete time step (s).
        contact_approximation: Drake's discrete contact approximation
            (:data:`CONTACT_APPROXIMATIONS`).
        ground_mu: friction of the flat ground.
        ground: add the flat ground plane at z = 0.
        motor_torque_speed: the motors' torque-speed line on the plant side
            (:class:`~panther_drake.systems.actuator.MotorTorqueSpeed`: motoring, the torque
            falls linearly from the joint's effort limit at rest to zero at its velocity
            limit, the no-load speed); False: the full torque at any speed.
    """

    time_step: float = 1e-3
    contact_approximation: str = "sap"
    ground_mu: float = 0.8
    ground: bool = True
    motor_torque_speed: bool = True

    def validate(self, s) -> None:
        _positive(s, "plant.time_step", self.time_step)
        _nonnegative(s, "plant.ground_mu", self.ground_mu)
        try:
            check_contact_approximation(self.contact_approximation)
        except ValueError as e:
            _fail(s.name, str(e))


def _validate_terrain(s, terrain: list[TerrainBox]) -> None:
    for box in terrain:
        _vector(s, f"terrain[{box.name}].size", box.size, 3)
        _vector(s, f"terrain[{box.name}].position", box.position, 3)
        _vector(s, f"terrain[{box.name}].rpy", box.rpy, 3)
        if min(box.size) <= 0:
            _fail(s.name, f"terrain box {box.name!r} needs positive sizes, got {box.size}")


@dataclass
class StandConfig:
    """Joint PD stand-up controller (chosen gains: the thesis has no stand controller).

    Attributes:
        kp, kd: PD gains (N m/rad, N m s/rad).
        start_time: time before the stand-up starts, so the robot lands first (s).
        rise_time: duration of the stand-up from the crouch to the nominal stance (s).
    """

    kp: float = 40.0  # chosen
    kd: float = 1.0  # chosen
    start_time: float = 0.3
    rise_time: float = 1.0

    def validate(self, s) -> None:
        _positive(s, "stand.rise_time", self.rise_time)
        _nonnegative(s, "stand.start_time", self.start_time)
        _nonnegative(s, "stand.kp", self.kp)
        _nonnegative(s, "stand.kd", self.kd)


@dataclass
class StandScenario:
    """Panther drops in a crouch and stands up on a joint PD controller (``sim stand``).

    Attributes:
        name: label.
        duration: simulated time (s).
        plant: how the plant is built.
        drop_height: gap between the lowest foot and the ground at t = 0 (m).
        crouch_leg_length: vertical hip-to-foot distance of the initial crouch (m).
        initial_xy, initial_rpy: initial base position x, y (m) and roll, pitch, yaw (rad).
        stand_height: target base height of the stance (m); None: the robot's nominal.
        stand: the stand controller.
        terrain: static boxes in the world.
        log_period: period of the state and torque loggers (s).
    """

    name: str = "stand"
    duration: float = 3.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    drop_height: float = 0.05
    crouch_leg_length: float = 0.13
    initial_xy: list[float] = field(default_factory=lambda: [0.0, 0.0])
    initial_rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    stand_height: float | None = None
    stand: StandConfig = field(default_factory=StandConfig)
    terrain: list[TerrainBox] = field(default_factory=list)
    log_period: float = 5e-3

    def validate(self) -> "StandScenario":
        _positive(self, "duration", self.duration)
        _log_period(self)
        _positive(self, "crouch_leg_length", self.crouch_leg_length)
        _nonnegative(self, "drop_height", self.drop_height)
        if self.stand_height is not None:
            _positive(self, "stand_height", self.stand_height)
        _vector(self, "initial_xy", self.initial_xy, 2)
        _vector(self, "initial_rpy", self.initial_rpy, 3)
        self.plant.validate(self)
        self.stand.validate(self)
        _validate_terrain(self, self.terrain)
        return self


@dataclass
class PlanarScenario:
    """A run of the planar robots R1 (``robot: r1``) or R2 (``robot: r2``) on their boom.

    Attributes:
        mass: total mass override (kg); None keeps the robot's (R1 0.91, R2 2.56).
        stand_height: target hip height above the ground (m), chosen like Panther's stance.
        (the others as :class:`StandScenario`).
    """

    name: str = "r1-stand"
    robot: str = "r1"
    mass: float | None = None
    duration: float = 2.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    drop_height: float = 0.05
    crouch_leg_length: float = 0.13
    stand_height: float = 0.20
    stand: StandConfig = field(default_factory=StandConfig)
    terrain: list[TerrainBox] = field(default_factory=list)
    log_period: float = 5e-3

    def validate(self) -> "PlanarScenario":
        if self.robot not in ("r1", "r2"):
            _fail(self.name, f"robot must be 'r1' or 'r2', got {self.robot!r}")
        if self.mass is not None:
            _positive(self, "mass", self.mass)
        _positive(self, "duration", self.duration)
        _log_period(self)
        _positive(self, "crouch_leg_length", self.crouch_leg_length)
        _positive(self, "stand_height", self.stand_height)
        _nonnegative(self, "drop_height", self.drop_height)
        self.plant.validate(self)
        self.stand.validate(self)
        _validate_terrain(self, self.terrain)
        return self


@dataclass
class VelocityCommandConfig:
    """The user command of a locomotion run: a planar velocity in the heading frame, reached
    by a ramp, and an optional pose sequence.

    Attributes:
        velocity: target ``[v_x (m/s), v_y (m/s), yaw_rate (rad/s)]``.
        start_time: the ramp starts here (s).
        acceleration: the commanded speed grows at this rate (m/s^2) (the yaw rate scales
            with it), so the ramp lasts ``|v| / acceleration``.
        height: commanded base height (m); ``None``: the robot's nominal height.
        pose_waypoints: a pose command sequence, rows ``[t (s), height offset (m), roll,
            pitch, yaw_offset (rad)]`` with increasing times, linearly interpolated and held
            before the first and after the last row (empty: no pose command).
    """

    velocity: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.0])
    start_time: float = 1.0
    acceleration: float = 0.5
    height: float | None = None
    pose_waypoints: list[list[float]] = field(default_factory=list)

    def ramp_duration(self) -> float:
        """Duration of the ramp (s) (0 for a zero command)."""
        return float(np.hypot(self.velocity[0], self.velocity[1])) / self.acceleration

    def ramp_end(self) -> float:
        """Time at which the full command is reached (s)."""
        return self.start_time + self.ramp_duration()

    def validate(self, s) -> None:
        _vector(s, "command.velocity", self.velocity, 3)
        speed = float(np.hypot(self.velocity[0], self.velocity[1]))
        if speed > MAX_SPEED:
            _fail(s.name, f"command.velocity: a planar speed of {speed:g} m/s is beyond the "
                          f"{MAX_SPEED:g} m/s the controllers are made for")
        if abs(self.velocity[2]) > MAX_YAW_RATE:
            _fail(s.name, f"command.velocity: a yaw rate of {self.velocity[2]:g} rad/s is "
                          f"beyond +-{MAX_YAW_RATE:g} rad/s")
        _positive(s, "command.acceleration", self.acceleration)
        _nonnegative(s, "command.start_time", self.start_time)
        if self.height is not None:
            _positive(s, "command.height", self.height)
        if self.pose_waypoints:
            w = np.asarray(self.pose_waypoints, dtype=float)
            if w.ndim != 2 or w.shape[1] != 5 or not np.all(np.isfinite(w)):
                _fail(s.name, "command.pose_waypoints must be rows of 5 finite numbers "
                              "[t, height offset, roll, pitch, yaw_offset]")
            if np.any(np.diff(w[:, 0]) <= 0):
                _fail(s.name, "command.pose_waypoints times must increase")


@dataclass
class ControlStackConfig:
    """The configurations of the control stack's systems (Fig. 3.7) and of the plant's
    joint friction.

    Attributes:
        sensors, estimator, scheduler, swing, observer, joint: the systems' settings.
        plant_friction: put the joint friction (2.20) of ``friction_*`` between the
            controller and the plant, so that the compensation matters.
        friction_c1, friction_c2, friction_omega_thr: the plant's friction (N m, -,
            rad/s); the defaults are those of FrictionParams (not thesis values).
        low_level_rate: rate of the swing controller's and the observer's updates (Hz):
            chosen 1 kHz, the plant's step.
        actuation_delay: the joint torques reach the plant this late (s; a whole number
            of ``1 / low_level_rate`` samples, a Drake ``DiscreteTimeDelay``): the
            latency of the bus and the motor drivers (0: none).
        model_error: the integral action on the height and attitude errors between the
            scheduler and the MPC (:mod:`panther_drake.control.model_error`), against a
            plant that differs from the model (e.g. ``mass_error``); off by default.
        mpc_centroidal_rate: feed the MPC the body state with the centroidal rate ``w_B +
            I^-1 L_swing`` (:class:`~panther_drake.systems.centroidal.CentroidalBodyState`,
            ``swing_legs_only``) in place of the base's angular velocity: the SRB of (3.8)
            has the robot's composite inertia ``I``, so the angular momentum it regulates,
            ``I w``, is the robot's only with the swing legs' own momentum (their motion
            relative to the base) counted; the stance legs turn with the body over their
            feet, as the SRB does.  With the base's rate, the base's recoil from a swing
            (no change of the robot's momentum) reads as the whole robot turning, and the
            MPC's correction (lateral stance forces below the CoM) sways the robot; it
            matters as the legs' share of the mass grows (Solo12's 54 %).  Off by default.
    """

    sensors: SensorConfig = field(default_factory=SensorConfig)
    estimator: StateEstimatorConfig = field(default_factory=StateEstimatorConfig)
    scheduler: GaitSchedulerConfig = field(default_factory=GaitSchedulerConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    observer: MomentumObserverConfig = field(default_factory=MomentumObserverConfig)
    joint: JointControllerConfig = field(default_factory=JointControllerConfig)
    plant_friction: bool = True
    friction_c1: float = FrictionParams.c1
    friction_c2: float = FrictionParams.c2
    friction_omega_thr: float = FrictionParams.omega_thr
    low_level_rate: float = 1000.0  # chosen
    model_error: ModelErrorIntegralConfig = field(default_factory=ModelErrorIntegralConfig)
    actuation_delay: float = 0.0
    mpc_centroidal_rate: bool = False

    def delay_steps(self) -> int:
        """:attr:`actuation_delay` in samples of ``1 / low_level_rate``."""
        return round(self.actuation_delay * self.low_level_rate)

    def validate(self) -> "ControlStackConfig":
        for sub in (self.sensors, self.estimator, self.scheduler, self.swing, self.observer,
                    self.joint, self.model_error):
            sub.validate()
        self.friction()
        if not (np.isfinite(self.low_level_rate) and self.low_level_rate > 0.0):
            raise ValueError("ControlStackConfig.low_level_rate must be positive")
        steps = self.actuation_delay * self.low_level_rate
        if not (np.isfinite(steps) and steps >= 0 and abs(steps - round(steps)) < 1e-6):
            raise ValueError(f"ControlStackConfig.actuation_delay must be a non-negative "
                             f"multiple of 1/low_level_rate, got {self.actuation_delay!r} s")
        return self

    def friction(self) -> FrictionParams:
        """The plant's joint friction."""
        return FrictionParams(self.friction_c1, self.friction_c2, self.friction_omega_thr)


@dataclass
class LocomotionScenario:
    """A run of Panther on the full control stack.

    Attributes:
        name: label.
        duration: simulated time (s).
        gait: a gait of :data:`panther_drake.control.gait.GAITS` (Table B.2 timing).
        gait_start: the gait starts here (s); before it the robot stands on four legs.
        command: the ramped velocity command.
        ground_truth: the controllers read the plant's true body state (debugging).
        plant: how the MultibodyPlant is built.
        stack: the control stack's systems.
        mpc: the RF-MPC controller's settings (its horizon and step are the gait
            scheduler's too).
        log_period: period of the state loggers (s).
        metrics_delay: velocity-tracking metrics start this long after the ramp ends (s).
        initial_xy: initial base position x, y (m).
        pushes: forces on the base during the run (:class:`PushConfig`).
        mass_error: the plant's base is ``(1 + mass_error)`` times heavier, by
            ``mass_error`` times the robot's total mass, distributed like the base's own
            (same CoM, scaled inertia); the controllers keep the nominal model.
        platform: the tilting platform of ``balance`` (:mod:`panther_drake.sim.balance`);
            when enabled it replaces the ground (``plant.ground`` must be false).
        health: the envelope outside which a run that did not fall is ``degraded``.
        gait_time_scale: the gait's stance, swing and offset times multiplied by this
            (another robot's gait: :func:`panther_drake.sim.scaling.scale_to_robot`).
        inertia_error: the plant's base second moments along its x, y, z axes are
            ``(1 + inertia_error[i])`` times the model's (about the base's CoM; the
            inertia stays physical), the controllers keep the nominal model.
        com_offset: the plant's base CoM is moved by this (m, base frame).
        terrain: static boxes on the ground (e.g. small unevenness).
    """

    name: str = "trot-walk"
    duration: float = 10.0
    gait: str = "trot-walk"
    gait_start: float = 0.5
    command: VelocityCommandConfig = field(default_factory=VelocityCommandConfig)
    ground_truth: bool = False
    plant: PlantConfig = field(default_factory=PlantConfig)
    stack: ControlStackConfig = field(default_factory=ControlStackConfig)
    mpc: RfMpcControllerConfig = field(default_factory=RfMpcControllerConfig)
    log_period: float = 5e-3
    metrics_delay: float = 0.5
    initial_xy: list[float] = field(default_factory=lambda: [0.0, 0.0])
    pushes: list[PushConfig] = field(default_factory=list)
    mass_error: float = 0.0
    platform: PlatformConfig = field(default_factory=PlatformConfig)
    health: HealthEnvelope = field(default_factory=HealthEnvelope)
    gait_time_scale: float = 1.0
    inertia_error: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    com_offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    terrain: list[TerrainBox] = field(default_factory=list)

    def gait_params(self) -> gait_mod.GaitParams:
        """The gait named by :attr:`gait`, its times scaled by :attr:`gait_time_scale`."""
        gait = gait_mod.GAITS[self.gait]()
        if self.gait_time_scale == 1.0:
            return gait
        s = self.gait_time_scale
        return dataclasses.replace(gait, t_stance=[s * t for t in gait.t_stance],
                                   t_swing=[s * t for t in gait.t_swing],
                                   offset=[s * t for t in gait.offset])

    def validate(self) -> "LocomotionScenario":
        _positive(self, "duration", self.duration)
        if self.gait not in gait_mod.GAITS:
            _fail(self.name, f"gait must be one of {sorted(gait_mod.GAITS)}, got {self.gait!r}")
        self.command.validate(self)
        _nonnegative(self, "gait_start", self.gait_start)
        _nonnegative(self, "metrics_delay", self.metrics_delay)
        _log_period(self)
        _positive(self, "gait_time_scale", self.gait_time_scale)
        self.plant.validate(self)
        _vector(self, "initial_xy", self.initial_xy, 2)
        if not (_finite(self.mass_error) and -0.5 < self.mass_error < 1.0):
            _fail(self.name, f"mass_error must be in (-0.5, 1), got {self.mass_error}")
        _vector(self, "inertia_error", self.inertia_error, 3)
        if not all(-0.5 < e < 1.0 for e in self.inertia_error):
            _fail(self.name, f"inertia_error must be in (-0.5, 1), got {self.inertia_error}")
        _vector(self, "com_offset", self.com_offset, 3)
        if not all(abs(c) <= 0.05 for c in self.com_offset):
            _fail(self.name, f"com_offset must be within +-0.05 m, got {self.com_offset}")
        _validate_terrain(self, self.terrain)
        try:
            for push in self.pushes:
                push.validate()
            if self.platform.enabled:
                self.platform.validate()
            self.stack.validate()
            self.mpc.validate()
            self.health.validate()
            if self.stack.scheduler.bounding_reference:
                check_bound(self.gait_params())
        except ValueError as e:
            _fail(self.name, str(e))
        _pushes_inside(self)
        if self.platform.enabled and self.plant.ground:
            _fail(self.name, "the platform brings its own floor: set plant.ground to false")
        return self

    def check_robot(self, robot) -> "LocomotionScenario":
        """Checks what depends on the robot (a :class:`QuadrupedModel`): the commanded
        height (with every pose waypoint's offset) inside :func:`height_range`, every push
        applied on the body's box."""
        low, high = height_range(robot)
        height = robot.nominal_height if self.command.height is None else self.command.height
        offsets = [row[1] for row in self.command.pose_waypoints] or [0.0]
        for h in (height + min(offsets), height + max(offsets)):
            if not low <= h <= high:
                _fail(self.name, f"command.height: a base height of {h:g} m is outside "
                                 f"{robot.name}'s reach, {low:.3g} to {high:.3g} m")
        half = np.asarray(robot.body_size, dtype=float) / 2
        for i, push in enumerate(self.pushes):
            if np.any(np.abs(push.point) > half + 1e-9):
                _fail(self.name, f"pushes[{i}].point {list(push.point)} m is off "
                                 f"{robot.name}'s body (a box of half-sizes "
                                 f"{[round(float(h), 4) for h in half]} m)")
        return self


def _maneuver_stack() -> ControlStackConfig:
    """The stack of the maneuvers: that of the locomotion scenarios
    (:func:`_locomotion_stack`, the friction compensation's ``|tau|`` load term), with
    the IMU's orientation the plant's plus white noise (the attitude filter off, chosen).
    Measured on the ten seeded tumbles: with the filter at the locomotion's ``k_p = 0.5``
    none lands (through a maneuver's pushes, flights and flips the specific force is no
    gravity reading; gating it on ``|f|`` and ``|w|`` landed none of three either); with
    the gyro alone (``k_p = 0``) the RF-MPC's land, but the EA-MPC baseline's peak stance
    error drops from 0.44 to 0.28 rad, so the comparison of Section 3.5.4 is kept on the
    orientation it was measured with."""
    return ControlStackConfig(
        joint=JointControllerConfig(friction_load_abs=True),
        sensors=SensorConfig(attitude=AttitudeFilterConfig(enabled=False)))


def _validate_common(s, systems) -> None:
    """The checks every maneuver scenario shares."""
    _positive(s, "duration", s.duration)
    _nonnegative(s, "t_start", s.t_start)
    _log_period(s)
    s.plant.validate(s)
    try:
        s.stack.validate()
        for system in systems:
            system.validate()
    except ValueError as e:
        _fail(s.name, str(e))


#: The TO back ends of the maneuvers.
TO_SOLVERS = ("snopt", "ipopt")


@dataclass
class SquatJumpConfig:
    """The squat jump of Section 2.6.

    Attributes:
        apex_height: the wanted apex of the CoM above the ground (m): Section 2.6.2's
            0.7 m "jumping height", read as the CoM's (see :mod:`panther_drake.sim.
            maneuvers` and the metrics).
        crouch_height: CoM height of the crouched start (m): chosen 0.06 ("a crouched
            position to maximize its jumping stroke", Section 2.6.2; the knees at
            -2.67 rad against their -2.8 rad limit, the body 35 mm above the ground).
        torque_fraction, speed_fraction: the fractions of Table 2.1's knee torque and
            speed the TO may use: chosen 0.85 and 1 (:mod:`panther_drake.reference.
            squat_jump`).
        landing_leg_length: hip-to-foot distance of the aerial and landing posture, feet
            below the hips (m): chosen 0.21, 2 cm longer than the nominal stance's, for
            stroke to stop in.
        solver: the TO's NLP solver (:data:`TO_SOLVERS`).
    """

    apex_height: float = 0.7  # Section 2.6.2
    crouch_height: float = 0.06  # chosen
    torque_fraction: float = 0.85  # chosen
    speed_fraction: float = 1.0  # chosen
    landing_leg_length: float = 0.21  # chosen
    solver: str = "snopt"

    def validate(self, s) -> None:
        for name in ("apex_height", "crouch_height", "landing_leg_length"):
            _positive(s, f"jump.{name}", getattr(self, name))
        for name in ("torque_fraction", "speed_fraction"):
            value = getattr(self, name)
            if not (_finite(value) and 0.0 < value <= 1.0):
                _fail(s.name, f"jump.{name} must be in (0, 1], got {value!r}")
        if not self.apex_height > self.crouch_height:
            _fail(s.name, "jump.apex_height must be above jump.crouch_height")
        if self.solver not in TO_SOLVERS:
            _fail(s.name, f"jump.solver must be one of {TO_SOLVERS}, got {self.solver!r}")


def _squat_scheduler() -> ManeuverSchedulerConfig:
    return ManeuverSchedulerConfig()


@dataclass
class SquatJumpScenario:
    """Panther's squat jump (Section 2.6, Figs. 2.10-2.12) on the full control stack.

    Attributes:
        name: label.
        duration: simulated time (s).
        t_start: the jumping phase starts here (s); before it the QP holds the crouch.
        jump: the jump and its TO.
        plant: how the MultibodyPlant is built.
        stack: sensors, estimator, contact observer, joint controller, joint friction
            (the locomotion stack's systems; its gait settings are unused).
        scheduler: the phases' event guard and the landing reference.
        qp: the wrench QP controller (2.22)-(2.24) and its phases' gains.
        posture: the aerial phase's swing-leg law.
        ground_truth: the controllers read the plant's true body state (debugging).
        log_period: period of the loggers (s).
        settle_window: the x-y velocity must stay below ``settle_speed`` from a time
            within this long after the touchdown (s): Fig. 2.12's landing, chosen 1 s.
        settle_speed: (m/s), chosen 0.1.
    """

    name: str = "squat-jump"
    duration: float = 2.5
    t_start: float = 0.5
    jump: SquatJumpConfig = field(default_factory=SquatJumpConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    stack: ControlStackConfig = field(default_factory=_maneuver_stack)
    scheduler: ManeuverSchedulerConfig = field(default_factory=_squat_scheduler)
    qp: WrenchQpControllerConfig = field(default_factory=WrenchQpControllerConfig)
    posture: PostureControllerConfig = field(default_factory=PostureControllerConfig)
    ground_truth: bool = False
    log_period: float = 1e-3
    settle_window: float = 1.0  # chosen
    settle_speed: float = 0.1  # chosen

    def validate(self) -> "SquatJumpScenario":
        _validate_common(self, (self.scheduler, self.qp, self.posture))
        self.jump.validate(self)
        _positive(self, "settle_window", self.settle_window)
        _positive(self, "settle_speed", self.settle_speed)
        if self.posture.mode != "foot":
            _fail(self.name, "posture.mode must be 'foot' (the swing-leg law, Section 2.6.2)")
        return self


#: The stage heights ``panther sim backflip`` accepts (m) (:data:`panther_drake.catalog.
#: STAGE_HEIGHT_RANGE`).
STAGE_HEIGHT_RANGE = catalog.STAGE_HEIGHT_RANGE
#: The MPCs a maneuver can run.
MANEUVER_CONTROLLERS = ("rf-mpc", "ea-mpc")


@dataclass
class TumbleConfig:
    """The tumble's TO (:mod:`panther_drake.reference.tumble`).

    Attributes:
        stage_height: the stage the reference is solved for (m): 0.08 (Section 3.5.4).
        landing_height: CoM height at touchdown (m): chosen 0.21.
        over_rotation: the reference's rotation beyond upside down (rad)
            (:mod:`panther_drake.reference.tumble`).
        solver: the NLP solver (:data:`TO_SOLVERS`).
    """

    stage_height: float = 0.08  # Section 3.5.4
    landing_height: float = 0.21  # chosen
    over_rotation: float = 0.4  # chosen
    solver: str = "snopt"

    def validate(self, s) -> None:
        if not (_finite(self.over_rotation) and 0.0 <= self.over_rotation < 1.0):
            _fail(s.name, f"tumble.over_rotation must be in [0, 1) rad, got "
                          f"{self.over_rotation!r}")
        lo, hi = STAGE_HEIGHT_RANGE
        if not (_finite(self.stage_height) and lo <= self.stage_height <= hi):
            _fail(s.name, f"tumble.stage_height must be in [{lo}, {hi}] m, got "
                          f"{self.stage_height!r}")
        _positive(s, "tumble.landing_height", self.landing_height)
        if self.solver not in TO_SOLVERS:
            _fail(s.name, f"tumble.solver must be one of {TO_SOLVERS}, got {self.solver!r}")


def _backflip_stack() -> ControlStackConfig:
    """The maneuvers' stack with the estimator latching the feet's heights from its
    estimate (the front feet stand on the stage, not on the flat ground)."""
    from panther_drake.estimation.complementary import ComplementaryFilterConfig

    stack = _maneuver_stack()
    stack.estimator = StateEstimatorConfig(filter=ComplementaryFilterConfig(ground_height=None))
    return stack


def _backflip_mpc() -> ManeuverMpcConfig:
    """Table B.1's Acro. Mnvr. weights (the thesis' simulation column for its acrobatic
    maneuver: N 7, T_pred 0.01 s, f_MPC 100 Hz), normal forces within 80 N a foot (the
    TO's bound).  Table B.2's Exp. Backflip column (``table: b2-backflip``) leaves the
    pitch unweighted (``Q_Ry = Q_wy = 0``, the pitch left to the feed-forward forces); on
    the plant the front legs' swing after their lift-off then slows the body's rotation
    unopposed: it is 0.37 rad behind the reference at the hind lift-off and lands 1 rad
    short of upside down (measured), where Table B.1's weights keep |e_R| below 0.01 rad
    through the hind stance."""
    return ManeuverMpcConfig(table="acro", rate=100.0, fz_max=80.0)  # Table B.1


def _joint_posture() -> PostureControllerConfig:
    """The tumble's impedance: joint mode, the legs turned over in 0.2 s (chosen: a pi
    turn of the hips then peaks near 24 rad/s, within Table 2.1's 33.4 rad/s), stiffness
    12 N m/rad and damping 0.4 N m s/rad (:class:`~panther_drake.systems.posture.
    PostureControllerConfig`'s; stiffer legs, 15 and 0.6, stop the body on its hind feet
    when it lands short of upside down and hold it there, measured)."""
    return PostureControllerConfig(mode="joint", t_blend=0.2)


@dataclass
class BackflipScenario:
    """Panther's controlled tumble (Section 3.5.4, Figs. 3.14-3.16) on the full control
    stack.

    Attributes:
        name: label.
        duration: simulated time (s).
        t_start: the tumble starts here (s); before it the MPC holds the start pose.
        stage_height: the plant's stage under the front feet (m): 0.08 (Section 3.5.4);
            0.13 is the thesis' perturbed case (the reference stays the 80 mm one).
        tumble: the reference's TO.
        controller: ``"rf-mpc"`` or ``"ea-mpc"`` (the Euler-angle MPC, same weights).
        plant, stack, scheduler: as :class:`SquatJumpScenario`'s.
        mpc: the MPC (Table B.1, Acro. Mnvr., see :func:`_backflip_mpc`; normal forces
            within 80 N a foot, the TO's bound).
        posture: the flight's and landing's impedance (joint mode).
        centroidal: the MPC reads the centroidal rate (``w_B + I^-1 L_legs``,
            :mod:`panther_drake.dynamics.centroidal`) instead of the body's: chosen, so
            that it gives the robot the angular momentum the reference's flight needs
            while the front legs swing over in the hind stance.
        ground_truth: the controllers read the plant's true body state (debugging).
        log_period: period of the loggers (s).
    """

    name: str = "backflip"
    duration: float = 2.0
    t_start: float = 0.3
    stage_height: float = 0.08  # Section 3.5.4
    tumble: TumbleConfig = field(default_factory=TumbleConfig)
    controller: str = "rf-mpc"
    plant: PlantConfig = field(default_factory=PlantConfig)
    stack: ControlStackConfig = field(default_factory=_backflip_stack)
    scheduler: ManeuverSchedulerConfig = field(default_factory=ManeuverSchedulerConfig)
    mpc: ManeuverMpcConfig = field(default_factory=_backflip_mpc)
    posture: PostureControllerConfig = field(default_factory=_joint_posture)
    centroidal: bool = True  # chosen
    ground_truth: bool = False
    log_period: float = 2e-3

    def validate(self) -> "BackflipScenario":
        _validate_common(self, (self.scheduler, self.mpc, self.posture))
        lo, hi = STAGE_HEIGHT_RANGE
        if not (_finite(self.stage_height) and lo <= self.stage_height <= hi):
            _fail(self.name, f"stage_height must be in [{lo}, {hi}] m, got "
                             f"{self.stage_height!r}")
        self.tumble.validate(self)
        if self.controller not in MANEUVER_CONTROLLERS:
            _fail(self.name, f"controller must be one of {MANEUVER_CONTROLLERS}, got "
                             f"{self.controller!r}")
        if self.posture.mode != "joint":
            _fail(self.name, "posture.mode must be 'joint' (the impedance of Section 3.5.4)")
        return self


#: The slopes ``panther sim twist-jump`` accepts (deg) (:data:`panther_drake.catalog.
#: SLOPE_RANGE_DEG`).
SLOPE_RANGE_DEG = catalog.SLOPE_RANGE_DEG


def _twist_mpc() -> ManeuverMpcConfig:
    """Table B.1's Acro. Mnvr. column (the thesis' twist-jump simulation: N 7, T_pred
    0.01 s, f_MPC 100 Hz), normal forces within the TO's 150 N a foot."""
    return ManeuverMpcConfig(table="acro", rate=100.0, fz_max=150.0)  # Table B.1


@dataclass
class TwistJumpScenario:
    """Panther's twisting jump off a slope (Section 3.3.3, Fig. 3.5) on the full control
    stack.

    Attributes:
        name: label.
        duration: simulated time (s).
        t_start: the jump starts here (s): 0, at rest on the slope (the thesis' start).
        slope_deg: the plant's slope (deg): 45 (Section 3.3.3); 53.6 is the thesis'
            perturbation (the start pose parallel to the slope, the 45 deg reference).
        reference_slope_deg: the slope the TO is solved for (deg): 45.
        slope_mu: the slope's friction coefficient: chosen 1.0 (with the feet's 0.6 the
            plant's contact has 0.75, above the TO's pyramid of 0.6).
        solver: the TO's NLP solver (``snopt``, ``ipopt``).
        controller: ``"rf-mpc"`` or ``"ea-mpc"``.
        plant, stack, scheduler: as :class:`BackflipScenario`'s.
        mpc: the MPC (:func:`_twist_mpc`).
        posture: the flight's and landing's impedance (joint mode, to the nominal stance).
        centroidal: the MPC reads the centroidal rate (as :class:`BackflipScenario`).
        ground_truth: the controllers read the plant's true body state (debugging).
        log_period: period of the loggers (s).
    """

    name: str = "twist-jump"
    duration: float = 1.2
    t_start: float = 0.0
    slope_deg: float = 45.0  # Section 3.3.3
    reference_slope_deg: float = 45.0  # Section 3.3.3
    slope_mu: float = 1.0  # chosen
    solver: str = "snopt"
    controller: str = "rf-mpc"
    plant: PlantConfig = field(default_factory=PlantConfig)
    stack: ControlStackConfig = field(default_factory=_backflip_stack)
    scheduler: ManeuverSchedulerConfig = field(default_factory=ManeuverSchedulerConfig)
    mpc: ManeuverMpcConfig = field(default_factory=_twist_mpc)
    posture: PostureControllerConfig = field(default_factory=_joint_posture)
    centroidal: bool = True  # chosen
    ground_truth: bool = False
    log_period: float = 2e-3

    def validate(self) -> "TwistJumpScenario":
        _validate_common(self, (self.scheduler, self.mpc, self.posture))
        lo, hi = SLOPE_RANGE_DEG
        for name in ("slope_deg", "reference_slope_deg"):
            value = getattr(self, name)
            if not (_finite(value) and lo <= value <= hi):
                _fail(self.name, f"{name} must be in [{lo:g}, {hi:g}] deg, got {value!r}")
        _positive(self, "slope_mu", self.slope_mu)
        if self.solver not in TO_SOLVERS:
            _fail(self.name, f"solver must be one of {TO_SOLVERS}, got {self.solver!r}")
        if self.controller not in MANEUVER_CONTROLLERS:
            _fail(self.name, f"controller must be one of {MANEUVER_CONTROLLERS}, got "
                             f"{self.controller!r}")
        if self.posture.mode != "joint":
            _fail(self.name, "posture.mode must be 'joint'")
        return self


T = TypeVar("T")


def load_scenario(schema: type[T], filename: str | Path | None = None,
                  defaults: T | None = None, validate: bool = True) -> T:
    """Loads a scenario of type ``schema`` from YAML (keys override ``defaults``) and
    validates it (unless ``validate`` is false: the caller changes it further first).

    Raises:
        ScenarioError: the file is missing, is not valid YAML for the schema (an unknown
            key included), or has out-of-range values.
    """
    from pydrake.common.yaml import yaml_load_typed

    scenario = defaults if defaults is not None else schema()
    if filename is not None:
        path = Path(filename)
        if not path.is_file():
            raise ScenarioError(f"config file not found: {path}")
        try:
            scenario = yaml_load_typed(filename=str(path), defaults=scenario)
        except Exception as e:  # Drake raises RuntimeError with the offending key
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ScenarioError(f"{path}: {first}") from e
    return scenario.validate() if validate else scenario


# ---------------------------------------------------------------------------------------
# The named scenarios
# ---------------------------------------------------------------------------------------


def _locomotion_stack(model_error: bool = False, mpc_centroidal_rate: bool = False,
                      **scheduler) -> ControlStackConfig:
    """The stack of every locomotion scenario: the joint controller's friction compensation
    uses the load term ``c2 |tau|`` (``friction_load_abs``), the form of the plant's
    friction model: the printed ``c2 tau`` of (2.20) under-compensates a braking joint by
    ``2 c2 |tau|``, and in sideways walking, where the stance ABAD joints are back-driven,
    that left a steady roll.  ``model_error`` switches on the integral action on the
    height and attitude errors (:mod:`panther_drake.control.model_error`),
    ``mpc_centroidal_rate`` the MPC's centroidal angular velocity
    (:attr:`ControlStackConfig.mpc_centroidal_rate`)."""
    return ControlStackConfig(joint=JointControllerConfig(friction_load_abs=True),
                              scheduler=GaitSchedulerConfig(**scheduler),
                              model_error=ModelErrorIntegralConfig(enabled=model_error),
                              mpc_centroidal_rate=mpc_centroidal_rate)


def trot_walk(name: str = "trot-walk",
              velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)) -> LocomotionScenario:
    """Walking trot of Fig. 3.11 / Section 3.5.2 (Table B.2 timing: 0.3 s stance, 0.15 s
    swing; Table B.2 Exp. TrotWalk weights, f_MPC 250 Hz) at ``velocity`` (heading frame,
    m/s, m/s, rad/s), reached by a 0.5 m/s^2 ramp (chosen) from t = 1 s.  With the
    integral action on the height and attitude errors: a trot stands on one diagonal at a
    time, about which the stance forces make no moment, so without it a base CoM 5 mm to
    the side leans the body by 0.2 rad and a 25 % heavier plant sags 3 cm.  The MPC
    regulates the centroidal angular velocity (the legs' swing counted;
    :attr:`ControlStackConfig.mpc_centroidal_rate`)."""
    return LocomotionScenario(
        name=name, duration=10.0, gait="trot-walk",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=0.5),
        stack=_locomotion_stack(model_error=True, mpc_centroidal_rate=True))


#: The command of ``trot-walk-turn``: ``[v_x (m/s), v_y (m/s), yaw rate (rad/s)]``, chosen
#: (the thesis gives no turning rate).
TURN_COMMAND = (0.3, 0.0, 0.5)


def trot_run(name: str = "trot-run",
             velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)) -> LocomotionScenario:
    """Running trot of Fig. 3.12 / Section 3.5.3: Table B.2 timing 0.12 s stance, 0.2 s
    swing (a 40 ms flight twice per 0.32 s cycle), Table B.2 Exp. TrotRun weights
    (``T_pred`` 0.05 s, ``N_hor`` 6, f_MPC 250 Hz), at ``velocity`` (chosen 0.5 m/s, the
    walking trot's) reached by the walking trot's ramp.  The reference forces are
    impulse-scaled (their average over a cycle is the weight; chosen: with 37 % stance the
    weight shared by the stance legs cannot hold the body up).  With the walking trot's
    integral action on the height and attitude errors."""
    return LocomotionScenario(
        name=name, duration=10.0, gait="trot-run",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=0.5),
        stack=_locomotion_stack(model_error=True, impulse_scaling=True),
        mpc=RfMpcControllerConfig(table="b2-trot-run", rate=F_MPC_TABLE_B2["b2-trot-run"]),
        log_period=2e-3)


BOUND_T_PRED = 0.025  # s, chosen (see bound)
BOUND_ACCELERATION = 1.0  # m/s^2, Section 3.3.2 (the bounding simulation's ramp)


def bound_sensors() -> SensorConfig:
    """The bound's sensors: the IMU's attitude filter off (its orientation the plant's plus
    white noise), as in the maneuvers.  The filter's accelerometer correction cannot tell
    the bound's fore-aft accelerations from gravity: measured (Monte-Carlo study, 50
    seeded 6 s trials at 1 m/s, default perturbations) 38 of 50 inside the envelope with
    k_p 0.5 (12 falls), 48 of 50 with k_p 0.1, which still falls at 2.5 m/s."""
    return SensorConfig(attitude=AttitudeFilterConfig(enabled=False))


def bound(name: str = "bound",
          velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> LocomotionScenario:
    """Bound of Fig. 3.13 / Section 3.5.3 at ``velocity`` (chosen 1 m/s), reached by the
    1.0 m/s^2 ramp of Section 3.3.2 from t = 1 s: front and hind pairs half a cycle apart,
    event-based FSM (touchdowns from the contact observer end or extend the swings,
    Section 3.5.3), Table B.2 Exp. Bound weights (``N_hor`` 7, gamma 0.8, f_MPC 160 Hz).

    Reference ``(X_d, U_d)``: the planar bounding reference of Section 3.3.5 (Bezier force
    profiles, impulse scaling, periodic height and pitch), phased by the FSM.  With the
    generic reference (constant height, zero pitch, constant impulse-scaled forces) the MPC
    fights the bound's natural pitch oscillation with large horizontal forces and the robot
    falls below 1 m/s.  The FSM is phase-locked to the gait clock (``phase_lock`` 1,
    :mod:`panther_drake.control.gait`): without it the pairs' periods drift until the hind
    legs land during the front stance.

    Timing: stance 0.1 s (Table B.2, Exp. Bound) and swing 0.16 s (Table B.1, Sim. Bound).
    ``T_pred`` chosen 0.025 s instead of the table's 0.01 s: a 7-step horizon of 0.01 s
    (70 ms) does not reach past the flight phase.  Swing apex 0.10 m (SwingConfig): with
    0.15 m (the author's code for the bound) touchdowns come late and off the detections.

    Sensors: the IMU's orientation is the plant's plus white noise (:func:`bound_sensors`).
    """
    return LocomotionScenario(
        name=name, duration=10.0, gait="bound-short-swing",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=BOUND_ACCELERATION),
        stack=dataclasses.replace(_locomotion_stack(bounding_reference=True),  # Section 3.3.5
                                  sensors=bound_sensors()),
        mpc=RfMpcControllerConfig(table="b2-bound", rate=F_MPC_TABLE_B2["b2-bound"],
                                  dt=BOUND_T_PRED),
        log_period=2e-3)


#: The pose sequence of ``pose`` (chosen, in the manner of Fig. 3.9): ``(channel, value)``
#: steps of the command ``[height offset (m), roll, pitch, yaw_offset (rad)]``, each reached
#: by a 0.3 s linear ramp and held 0.7 s (chosen).  The yaw offsets stay within the
#: GaitScheduler's ``max_yaw_error`` (0.2 rad).
POSE_STEPS: tuple[tuple[int, float], ...] = (
    (0, 0.025), (0, -0.025), (0, 0.0), (2, 0.15), (2, -0.15), (2, 0.0),
    (3, 0.15), (3, -0.15), (3, 0.0))
POSE_RAMP, POSE_HOLD = 0.3, 0.7  # s, chosen


def pose_waypoints(start: float = 1.0, steps=POSE_STEPS, ramp: float = POSE_RAMP,
                   hold: float = POSE_HOLD) -> list[list[float]]:
    """Waypoints ``[t, height offset, roll, pitch, yaw_offset]`` of ``steps`` from ``start``."""
    pose = [0.0, 0.0, 0.0, 0.0]
    rows, t = [[start, *pose]], start
    for channel, value in steps:
        pose[channel] = value
        t += ramp
        rows.append([t, *pose])
        t += hold
        rows.append([t, *pose])
    return rows


def pose(name: str = "pose") -> LocomotionScenario:
    """Pose control of Fig. 3.9 / Section 3.5.1: standing on four feet, tracking commanded
    height, pitch and yaw steps (:data:`POSE_STEPS`), Table B.2 Exp. Pose/Balance weights
    (``T_pred`` 0.02 s, ``N_hor`` 6, f_MPC 250 Hz)."""
    waypoints = pose_waypoints()
    return LocomotionScenario(
        name=name, duration=waypoints[-1][0] + 0.5, gait="stand",
        command=VelocityCommandConfig(velocity=[0.0, 0.0, 0.0], start_time=1.0,
                                      pose_waypoints=waypoints),
        stack=_locomotion_stack(),
        mpc=RfMpcControllerConfig(table="b2-pose", rate=F_MPC_TABLE_B2["b2-pose"]))


def balance(name: str = "balance") -> LocomotionScenario:
    """Balance on a tilting platform, Fig. 3.10 / Section 3.5.1: standing on four feet on
    a plate pivoted on a sphere that tilts along a prescribed roll/pitch motion
    (:class:`panther_drake.sim.balance.PlatformConfig`: 0.2 rad at 0.5 Hz in roll, 0.2 rad
    at 0.35 Hz in pitch, chosen; the thesis' operator perturbs it by hand), with the
    orientation reference level; Table B.2 Exp. Pose/Balance weights (``T_pred`` 0.02 s,
    ``N_hor`` 6, f_MPC 250 Hz).  The platform replaces the ground (its top is z = 0 at
    zero tilt)."""
    return LocomotionScenario(
        name=name, duration=10.0, gait="stand",
        command=VelocityCommandConfig(velocity=[0.0, 0.0, 0.0], start_time=1.0),
        plant=PlantConfig(ground=False),
        platform=PlatformConfig(enabled=True, start_time=1.0),
        stack=_locomotion_stack(),
        mpc=RfMpcControllerConfig(table="b2-pose", rate=F_MPC_TABLE_B2["b2-pose"]))


#: The scenarios by name (the names and descriptions are :data:`panther_drake.catalog.
#: SCENARIOS`): a function returning the scenario's default data.
SCENARIOS: dict[str, Callable[[], object]] = {
    "stand": StandScenario,
    "r1-stand": lambda: PlanarScenario(name="r1-stand", robot="r1"),
    "r2-stand": lambda: PlanarScenario(name="r2-stand", robot="r2"),
    "trot-walk": trot_walk,
    "trot-walk-sideways": lambda: trot_walk("trot-walk-sideways", (0.0, 0.3, 0.0)),
    "trot-walk-turn": lambda: trot_walk("trot-walk-turn", TURN_COMMAND),
    "trot-run": trot_run,
    "bound": bound,
    "pose": pose,
    "balance": balance,
    "squat-jump": SquatJumpScenario,
    "backflip": BackflipScenario,
    "twist-jump": TwistJumpScenario,
}
assert tuple(SCENARIOS) == tuple(catalog.SCENARIOS)


def named_scenario(name: str, config: str | Path | None = None,
                   duration: float | None = None, robot=None, **fields):
    """Scenario ``name`` with the YAML overrides of ``config``, the ``duration`` (s) and
    top-level ``fields`` (e.g. ``stage_height`` of the backflip, ``slope_deg`` of the
    twist jump; ``None`` values are skipped).  With ``robot`` (a
    :class:`~panther_drake.robots.quadruped.QuadrupedModel`) a locomotion scenario's
    defaults are first scaled to it (:func:`panther_drake.sim.scaling.scale_to_robot`);
    the YAML overrides apply to the scaled values.

    Raises:
        ScenarioError: unknown name, bad config file, bad values, or a field the
            scenario does not have.
    """
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    defaults = SCENARIOS[name]()
    if robot is not None:
        if not isinstance(defaults, LocomotionScenario):
            raise ScenarioError(f"a robot is only for the locomotion scenarios, not {name!r}")
        from panther_drake.sim.scaling import scale_to_robot

        defaults = scale_to_robot(defaults, robot)
    scenario = load_scenario(type(defaults), config, defaults=defaults, validate=False)
    fields = {k: v for k, v in fields.items() if v is not None}
    for key in fields:
        if key not in {f.name for f in dataclasses.fields(scenario)}:
            raise ScenarioError(f"scenario {name!r} has no {key.replace('_', '-')}")
    if duration is not None:
        fields["duration"] = duration
    # One validation of the result: a push in the YAML is checked against the run's
    # duration as given on the command line.
    return dataclasses.replace(scenario, **fields).validate()
