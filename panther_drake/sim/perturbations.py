"""The perturbation model of the Monte-Carlo study (:mod:`panther_drake.sim.monte_carlo`):
what differs between the plant, its world and sensors and the controllers' nominal
model, drawn per trial from the trial's own seed.

:class:`PerturbationConfig` is plain data loaded from YAML with Drake's
``yaml_load_typed`` (:func:`load_perturbations`); every term has an ``enabled`` switch and
its magnitudes.  :func:`draw` turns a config and a trial seed into a :class:`Draw` (plain
numbers, stored in the trial's result line), and :func:`apply` makes the trial's
:class:`~panther_drake.sim.scenario.LocomotionScenario` from a nominal one and a draw, so a
trial can be re-run from its stored line alone.

A disabled term leaves the nominal scenario's value (e.g. the nominal sensors, which have
noise and biases of their own, :class:`~panther_drake.estimation.sensors.SensorConfig`).

The defaults are moderate (every one chosen; the thesis states none except the 27 N push
of Section 3.3.4): errors a careful identification of a robot of Panther's size leaves.

This module must not use string annotations: ``yaml_load_typed`` reads the field types.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from panther_drake.planning.terrain import TerrainBox
from panther_drake.systems.push import PushConfig

MAX_PUSH_N = 27.0  # N, the push of Section 3.3.4 (Fig. 3.6)

#: The per-term generator streams (:func:`draw`): a term's values never depend on
#: whether another term is enabled.
_STREAMS = {"inertia": 1, "friction": 2, "imu": 3, "encoder": 4, "ground": 5,
            "terrain": 6, "latency": 7}


class PerturbationError(ValueError):
    """A perturbation config is malformed or out of range."""


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise PerturbationError(f"perturbations: {message}")


def _nonneg(name: str, value, high: float = math.inf) -> None:
    _check(isinstance(value, int | float) and math.isfinite(value) and 0 <= value <= high,
           f"{name} must be in [0, {high:g}], got {value!r}")


@dataclass
class MassTerm:
    """The plant's base mass, inertia and CoM against the controllers' model.

    Attributes:
        mass: mass error ``U(-mass, mass)`` times the robot's total mass, on the base
            (chosen 0.1: the robustness study's +-10 %).
        inertia: each second moment of the base along its axes times ``1 + U(-inertia,
            inertia)`` (chosen 0.2: CAD inertias of a robot with cables and electronics
            are rarely better than 20 %).
        com_offset: the base CoM moved by ``U(-com_offset, com_offset)`` per axis (m;
            chosen 0.005: a CAD model's CoM with hand-placed batteries and cables is good
            to a few mm).  The trot is sensitive to it: a 3 mm lateral offset alone leans
            the walking trot by a mean 0.125 rad of roll (measured), beyond the envelope's
            0.1 rad, since no controller has an integral term on the attitude.
    """

    enabled: bool = True
    mass: float = 0.1  # chosen
    inertia: float = 0.2  # chosen
    com_offset: float = 0.005  # m, chosen

    def validate(self) -> None:
        _nonneg("mass.mass", self.mass, 0.45)
        _nonneg("mass.inertia", self.inertia, 0.45)
        _nonneg("mass.com_offset", self.com_offset, 0.05)


@dataclass
class JointFrictionTerm:
    """The plant's joint friction (2.20) against the joint controller's compensation.

    Attributes:
        relative: the plant's ``c1`` and ``c2`` are each ``1 + U(-relative, relative)``
            times the nominal (chosen 0.5: the constants are placeholders, not
            identified, :class:`~panther_drake.robots.actuator.FrictionParams`).
    """

    enabled: bool = True
    relative: float = 0.5  # chosen

    def validate(self) -> None:
        _nonneg("joint_friction.relative", self.relative, 1.0)


@dataclass
class ImuTerm:
    """IMU noise and biases.

    Attributes:
        noise_scale: the nominal noise standard deviations (accelerometer, gyro,
            orientation) times a factor log-uniform in ``[1 / noise_scale, noise_scale]``
            (chosen 2: the spread of data-sheet values across MEMS IMUs of one class).
        accel_bias: per-axis accelerometer bias ``U(-accel_bias, accel_bias)`` (m/s^2;
            chosen 0.1, about 10 mg, a MEMS turn-on bias).
        gyro_bias: per-axis gyro bias ``U(-gyro_bias, gyro_bias)`` (rad/s; chosen 0.005,
            about 0.3 deg/s).
        reseed: each trial's noise from its own seed (else the nominal sensors' seed).
    """

    enabled: bool = True
    noise_scale: float = 2.0  # chosen
    accel_bias: float = 0.1  # m/s^2, chosen
    gyro_bias: float = 0.005  # rad/s, chosen
    reseed: bool = True

    def validate(self) -> None:
        _check(isinstance(self.noise_scale, int | float) and 1.0 <= self.noise_scale <= 10.0,
               f"imu.noise_scale must be in [1, 10], got {self.noise_scale!r}")
        _nonneg("imu.accel_bias", self.accel_bias, 2.0)
        _nonneg("imu.gyro_bias", self.gyro_bias, 0.2)


@dataclass
class EncoderTerm:
    """Encoder noise.

    Attributes:
        noise_scale: the nominal joint angle and rate noise times a factor log-uniform in
            ``[1 / noise_scale, noise_scale]`` (chosen 2, as the IMU's).
    """

    enabled: bool = True
    noise_scale: float = 2.0  # chosen

    def validate(self) -> None:
        _check(isinstance(self.noise_scale, int | float) and 1.0 <= self.noise_scale <= 10.0,
               f"encoder.noise_scale must be in [1, 10], got {self.noise_scale!r}")


@dataclass
class GroundTerm:
    """Ground friction: the ground's (and the terrain boxes') Coulomb coefficient
    ``U(mu_min, mu_max)`` (chosen 0.6-1.0 around the nominal 0.8: indoor floors and
    rubber feet)."""

    enabled: bool = True
    mu_min: float = 0.6  # chosen
    mu_max: float = 1.0  # chosen

    def validate(self) -> None:
        _nonneg("ground.mu_min", self.mu_min, 2.0)
        _nonneg("ground.mu_max", self.mu_max, 2.0)
        _check(0 < self.mu_min <= self.mu_max,
               f"ground: need 0 < mu_min <= mu_max, got {self.mu_min}, {self.mu_max}")


@dataclass
class PushTerm:
    """One random push on the base.

    Attributes:
        max_force: force ``U(0, max_force)`` (N; 27, the push of Section 3.3.4).
        duration: how long it lasts (s; chosen 0.1, the robustness study's).
        direction: ``"horizontal"``: a uniform azimuth in the world's x-y plane;
            ``"lateral"``: along +-y (the robustness study's).
        point_fraction: the point it acts at, uniform in the body box shrunk to this
            fraction of its half-sizes (0: the base origin; chosen 0.5).
        start_after_ramp, recovery: it starts uniformly between ``start_after_ramp``
            after the command's ramp and ``recovery`` before the end of the run (s;
            chosen 0.5 and 2, the robustness study's).
    """

    enabled: bool = True
    max_force: float = MAX_PUSH_N
    duration: float = 0.1  # s, chosen
    direction: str = "horizontal"
    point_fraction: float = 0.5  # chosen
    start_after_ramp: float = 0.5  # s, chosen
    recovery: float = 2.0  # s, chosen

    def validate(self) -> None:
        _nonneg("push.max_force", self.max_force, 1000.0)
        _check(isinstance(self.duration, int | float) and 0 < self.duration <= 2.0,
               f"push.duration must be in (0, 2] s, got {self.duration!r}")
        _check(self.direction in ("horizontal", "lateral"),
               f"push.direction must be 'horizontal' or 'lateral', got {self.direction!r}")
        _nonneg("push.point_fraction", self.point_fraction, 1.0)
        _check(isinstance(self.start_after_ramp, int | float)
               and math.isfinite(self.start_after_ramp),
               f"push.start_after_ramp must be finite, got {self.start_after_ramp!r}")
        _nonneg("push.recovery", self.recovery, 100.0)


@dataclass
class TerrainTerm:
    """Small unevenness: low boxes on the ground along the commanded path.

    Attributes:
        count: number of boxes (chosen 12).
        max_height: each box's top ``U(0.2 max_height, max_height)`` above the ground
            (m; chosen 0.01, half the 2 cm the swing feet clear at their lowest apex).
        min_size, max_size: their length and width, each ``U(min_size, max_size)``
            (m; chosen 0.1-0.3, about one foot step).
        half_width: across the path within +-half_width (m; chosen 0.3, the stance's
            width and more), along it from 0.4 m ahead of the start (clear of the initial
            stance) to where the command takes the robot.
    """

    enabled: bool = True
    count: int = 12  # chosen
    max_height: float = 0.01  # m, chosen
    min_size: float = 0.1  # m, chosen
    max_size: float = 0.3  # m, chosen
    half_width: float = 0.3  # m, chosen

    def validate(self) -> None:
        _check(isinstance(self.count, int) and 0 <= self.count <= 200,
               f"terrain.count must be an integer in [0, 200], got {self.count!r}")
        _nonneg("terrain.max_height", self.max_height, 0.05)
        _nonneg("terrain.min_size", self.min_size, 2.0)
        _nonneg("terrain.max_size", self.max_size, 2.0)
        _check(0 < self.min_size <= self.max_size,
               f"terrain: need 0 < min_size <= max_size, got {self.min_size}, "
               f"{self.max_size}")
        _nonneg("terrain.half_width", self.half_width, 5.0)


@dataclass
class LatencyTerm:
    """Control latency: the joint torques reach the plant a whole number of 1 ms samples
    late, uniform in ``[0, max_delay]`` (s; chosen 0.002: a CAN or EtherCAT bus' round
    trip and the motor drivers' update)."""

    enabled: bool = True
    max_delay: float = 0.002  # s, chosen

    def validate(self) -> None:
        _nonneg("latency.max_delay", self.max_delay, 0.05)


@dataclass
class PerturbationConfig:
    """Every perturbation term of a Monte-Carlo trial (each with ``enabled``)."""

    mass: MassTerm = field(default_factory=MassTerm)
    joint_friction: JointFrictionTerm = field(default_factory=JointFrictionTerm)
    imu: ImuTerm = field(default_factory=ImuTerm)
    encoder: EncoderTerm = field(default_factory=EncoderTerm)
    ground: GroundTerm = field(default_factory=GroundTerm)
    push: PushTerm = field(default_factory=PushTerm)
    terrain: TerrainTerm = field(default_factory=TerrainTerm)
    latency: LatencyTerm = field(default_factory=LatencyTerm)

    def validate(self) -> "PerturbationConfig":
        for f in dataclasses.fields(self):
            term = getattr(self, f.name)
            _check(isinstance(term.enabled, bool), f"{f.name}.enabled must be true or false")
            term.validate()
        return self

    @staticmethod
    def none() -> "PerturbationConfig":
        """Every term switched off (the nominal scenario)."""
        c = PerturbationConfig()
        for f in dataclasses.fields(c):
            getattr(c, f.name).enabled = False
        return c


def load_perturbations(filename: str | Path | None) -> PerturbationConfig:
    """The defaults overridden by the YAML file ``filename`` (None: the defaults),
    validated.

    Raises:
        PerturbationError: an unreadable file, an unknown key, a bad type or value
            (one line).
    """
    config = PerturbationConfig()
    if filename is None:
        return config.validate()
    from pydrake.common.yaml import yaml_load_typed

    path = Path(filename)
    if not path.is_file():
        raise PerturbationError(f"perturbations: no such file {str(path)!r}")
    try:
        config = yaml_load_typed(filename=str(path), defaults=config)
    except (RuntimeError, ValueError, TypeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise PerturbationError(f"perturbations {path.name}: {first}") from None
    return config.validate()


@dataclass
class Draw:
    """One trial's drawn perturbation (plain numbers; None / empty: the term is off).

    Attributes:
        seed: the trial's seed.
        mass_error: relative to the robot's mass.
        inertia_error: per base axis (relative).
        com_offset: m, base frame.
        friction_scale: ``[c1, c2]`` factors of the plant's joint friction.
        imu_noise_scale, accel_bias (m/s^2), gyro_bias (rad/s), sensor_seed: the IMU.
        encoder_noise_scale: the encoders.
        ground_mu: the ground's friction coefficient.
        push_start (s), push_duration (s), push_force (N, W), push_point (m, B): the push.
        terrain: boxes as rows ``[x, y, yaw, length, width, height]`` (m, rad).
        actuation_delay: s.
    """

    seed: int
    mass_error: float = 0.0
    inertia_error: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    com_offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    friction_scale: list[float] | None = None
    imu_noise_scale: float | None = None
    accel_bias: list[float] | None = None
    gyro_bias: list[float] | None = None
    sensor_seed: int | None = None
    encoder_noise_scale: float | None = None
    ground_mu: float | None = None
    push_start: float | None = None
    push_duration: float | None = None
    push_force: list[float] | None = None
    push_point: list[float] | None = None
    terrain: list[list[float]] = field(default_factory=list)
    actuation_delay: float = 0.0

    def push_magnitude(self) -> float:
        """The push's force (N); 0 without one."""
        return 0.0 if self.push_force is None else float(np.linalg.norm(self.push_force))


def _log_uniform(rng: np.random.Generator, scale: float) -> float:
    return float(np.exp(rng.uniform(-np.log(scale), np.log(scale))))


def draw(config: PerturbationConfig, scenario, seed: int, body_size) -> Draw:
    """The perturbation of the trial of ``seed`` on the nominal ``scenario`` (a validated
    :class:`~panther_drake.sim.scenario.LocomotionScenario`; its command and duration
    place the push and the terrain); ``body_size`` (3, m) is the robot's body box.

    The push (magnitude, direction sign or azimuth, start) and then the mass error come
    from ``default_rng(seed)`` in that order, as the robustness study drew them (its preset
    reproduces its trials); every other term draws from its own stream
    ``default_rng([seed, k])``, so switching one term never changes another's values.

    Raises:
        PerturbationError: the push has no time window in the run.
    """
    config.validate()
    out = Draw(seed=int(seed))
    rng = np.random.default_rng(seed)
    p = config.push
    magnitude = rng.uniform(0.0, p.max_force)
    if p.direction == "lateral":
        force = [0.0, float(rng.choice([-1.0, 1.0]) * magnitude), 0.0]
    else:
        angle = rng.uniform(-np.pi, np.pi)
        force = [float(magnitude * np.cos(angle)), float(magnitude * np.sin(angle)), 0.0]
    first = scenario.command.ramp_end() + p.start_after_ramp
    last = scenario.duration - p.recovery
    if p.enabled and not first < last:
        raise PerturbationError(
            f"perturbations: a {scenario.duration:g} s run leaves no time for a push "
            f"between {p.start_after_ramp:g} s after the ramp (ends "
            f"{scenario.command.ramp_end():g} s) and {p.recovery:g} s of recovery")
    # Drawn even when off (or without a window): the mass error's draw follows.
    start = rng.uniform(min(first, last), max(first, last))
    mass_error = rng.uniform(-config.mass.mass, config.mass.mass)
    if p.enabled:
        half = 0.5 * np.asarray(body_size, dtype=float) * p.point_fraction
        point = np.random.default_rng([seed, 0]).uniform(-half, half) if p.point_fraction \
            else np.zeros(3)
        out.push_start, out.push_duration = float(start), float(p.duration)
        out.push_force = force
        out.push_point = [float(v) for v in point]
    if config.mass.enabled:
        out.mass_error = float(mass_error)
        r = np.random.default_rng([seed, _STREAMS["inertia"]])
        out.inertia_error = [float(v) for v in r.uniform(-config.mass.inertia,
                                                         config.mass.inertia, 3)]
        out.com_offset = [float(v) for v in r.uniform(-config.mass.com_offset,
                                                      config.mass.com_offset, 3)]
    if config.joint_friction.enabled:
        r = np.random.default_rng([seed, _STREAMS["friction"]])
        e = config.joint_friction.relative
        out.friction_scale = [float(v) for v in 1.0 + r.uniform(-e, e, 2)]
    if config.imu.enabled:
        r = np.random.default_rng([seed, _STREAMS["imu"]])
        out.imu_noise_scale = _log_uniform(r, config.imu.noise_scale)
        out.accel_bias = [float(v) for v in r.uniform(-config.imu.accel_bias,
                                                      config.imu.accel_bias, 3)]
        out.gyro_bias = [float(v) for v in r.uniform(-config.imu.gyro_bias,
                                                     config.imu.gyro_bias, 3)]
        if config.imu.reseed:
            out.sensor_seed = int(seed)
    if config.encoder.enabled:
        r = np.random.default_rng([seed, _STREAMS["encoder"]])
        out.encoder_noise_scale = _log_uniform(r, config.encoder.noise_scale)
    if config.ground.enabled:
        r = np.random.default_rng([seed, _STREAMS["ground"]])
        out.ground_mu = float(r.uniform(config.ground.mu_min, config.ground.mu_max))
    if config.terrain.enabled and config.terrain.count and config.terrain.max_height > 0:
        out.terrain = _draw_terrain(config.terrain, scenario,
                                    np.random.default_rng([seed, _STREAMS["terrain"]]))
    if config.latency.enabled:
        r = np.random.default_rng([seed, _STREAMS["latency"]])
        rate = scenario.stack.low_level_rate
        steps = int(r.integers(0, math.floor(config.latency.max_delay * rate + 1e-9) + 1))
        out.actuation_delay = steps / rate
    return out


def _draw_terrain(t: TerrainTerm, scenario, rng: np.random.Generator) -> list[list[float]]:
    """Boxes along the commanded straight path (from the initial position along the
    command's planar direction in W; the robot starts heading along x)."""
    v = np.asarray(scenario.command.velocity[:2], dtype=float)
    speed = float(np.linalg.norm(v))
    along = v / speed if speed > 0 else np.array([1.0, 0.0])
    across = np.array([-along[1], along[0]])
    length = max(1.0, speed * max(scenario.duration - scenario.command.start_time, 0.0))
    rows = []
    for _ in range(t.count):
        s = rng.uniform(0.4, 0.4 + length)
        c = rng.uniform(-t.half_width, t.half_width)
        xy = np.asarray(scenario.initial_xy, dtype=float) + s * along + c * across
        rows.append([float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi)),
                     float(rng.uniform(t.min_size, t.max_size)),
                     float(rng.uniform(t.min_size, t.max_size)),
                     float(rng.uniform(0.2 * t.max_height, t.max_height))])
    return rows


#: How far a terrain box reaches below the ground (m): the box is ``height + SINK`` thick,
#: so its top is ``height`` above z = 0.
SINK = 0.02


def apply(scenario, d: Draw, name: str | None = None):
    """The nominal locomotion ``scenario`` perturbed by ``d`` (validated)."""
    stack = scenario.stack
    sensors = dataclasses.replace(stack.sensors)
    if d.imu_noise_scale is not None:
        k = d.imu_noise_scale
        sensors = dataclasses.replace(
            sensors, accel_noise=sensors.accel_noise * k, gyro_noise=sensors.gyro_noise * k,
            orientation_noise=sensors.orientation_noise * k,
            accel_bias=list(d.accel_bias), gyro_bias=list(d.gyro_bias))
    if d.sensor_seed is not None:
        sensors = dataclasses.replace(sensors, seed=int(d.sensor_seed))
    if d.encoder_noise_scale is not None:
        k = d.encoder_noise_scale
        sensors = dataclasses.replace(sensors, encoder_noise=sensors.encoder_noise * k,
                                      encoder_velocity_noise=sensors.encoder_velocity_noise * k)
    stack = dataclasses.replace(stack, sensors=sensors, actuation_delay=d.actuation_delay)
    if d.friction_scale is not None:
        stack = dataclasses.replace(stack, friction_c1=stack.friction_c1 * d.friction_scale[0],
                                    friction_c2=stack.friction_c2 * d.friction_scale[1])
    plant = scenario.plant
    mu = plant.ground_mu if d.ground_mu is None else d.ground_mu
    if d.ground_mu is not None:
        plant = dataclasses.replace(plant, ground_mu=mu)
    pushes = list(scenario.pushes)
    if d.push_force is not None:
        pushes.append(PushConfig(start_time=d.push_start, duration=d.push_duration,
                                 force=list(d.push_force), point=list(d.push_point)))
    terrain = list(scenario.terrain) + [
        TerrainBox(name=f"bump{i}", size=[length, width, height + SINK],
                   position=[x, y, 0.5 * (height - SINK)], rpy=[0.0, 0.0, yaw], mu=mu)
        for i, (x, y, yaw, length, width, height) in enumerate(d.terrain)]
    return dataclasses.replace(
        scenario, name=name or scenario.name, stack=stack, plant=plant, pushes=pushes,
        terrain=terrain, mass_error=scenario.mass_error + d.mass_error,
        inertia_error=[a + b for a, b in zip(scenario.inertia_error, d.inertia_error,
                                             strict=True)],
        com_offset=[a + b for a, b in zip(scenario.com_offset, d.com_offset, strict=True)],
    ).validate()


def draw_from_dict(data: dict) -> Draw:
    """A :class:`Draw` from its stored dict (a result line's ``draw``)."""
    names = {f.name for f in dataclasses.fields(Draw)}
    return Draw(**{k: v for k, v in data.items() if k in names})
