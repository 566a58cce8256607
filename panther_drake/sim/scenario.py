"""Scenario dataclasses: everything a simulation run varies, loadable from YAML.

A scenario is plain data (``DESIGN.md``, principle 2).  Load one with
:func:`load_scenario`, which uses Drake's ``yaml_load_typed`` and then
:meth:`validate`, so bad values fail with one clear message.
"""


import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from pydrake.common.yaml import yaml_load_typed

from panther_drake.planning.terrain import TerrainBox


class ScenarioError(ValueError):
    """A scenario is malformed or has values out of range."""


@dataclass
class PlantConfig:
    """How the MultibodyPlant is built."""

    #: Discrete time step (s).
    time_step: float = 1e-3
    #: Drake's discrete contact approximation: sap, tamsi, similar, lagged.
    contact_approximation: str = "sap"
    #: Friction of the flat ground.
    ground_mu: float = 0.8
    #: Add the flat ground plane at z = 0.
    ground: bool = True


@dataclass
class StandConfig:
    """Joint PD stand-up controller (chosen gains: the thesis has no stand controller)."""

    kp: float = 40.0  # N m / rad, chosen
    kd: float = 1.0  # N m s / rad, chosen
    #: Time before the stand-up starts, so the robot lands first (s).
    start_time: float = 0.3
    #: Duration of the stand-up from the crouch to the nominal stance (s).
    rise_time: float = 1.0


@dataclass
class PantherScenario:
    """A Panther run: the stand scenario is the default."""

    name: str = "stand"
    #: Simulated time (s).
    duration: float = 3.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    #: Gap between the lowest foot and the ground at t = 0 (m).
    drop_height: float = 0.05
    #: Vertical hip-to-foot distance of the initial crouch (m).
    crouch_leg_length: float = 0.13
    #: Initial base position in x, y (m) and orientation roll, pitch, yaw (rad).
    initial_xy: list[float] = field(default_factory=lambda: [0.0, 0.0])
    initial_rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Target CoM height of the stance; None uses PantherParams.nominal_height (m).
    stand_height: float | None = None
    stand: StandConfig = field(default_factory=StandConfig)
    terrain: list[TerrainBox] = field(default_factory=list)
    #: Period of the state and torque loggers (s).
    log_period: float = 5e-3

    def validate(self) -> "PantherScenario":
        _positive(self, "duration", self.duration)
        _positive(self, "plant.time_step", self.plant.time_step)
        _positive(self, "log_period", self.log_period)
        _positive(self, "crouch_leg_length", self.crouch_leg_length)
        _positive(self, "stand.rise_time", self.stand.rise_time)
        _nonnegative(self, "drop_height", self.drop_height)
        _nonnegative(self, "stand.start_time", self.stand.start_time)
        _nonnegative(self, "stand.kp", self.stand.kp)
        _nonnegative(self, "stand.kd", self.stand.kd)
        _nonnegative(self, "plant.ground_mu", self.plant.ground_mu)
        if self.stand_height is not None:
            _positive(self, "stand_height", self.stand_height)
        _vector(self, "initial_xy", self.initial_xy, 2)
        _vector(self, "initial_rpy", self.initial_rpy, 3)
        approximations = ("sap", "tamsi", "similar", "lagged")
        if self.plant.contact_approximation not in approximations:
            raise ScenarioError(
                f"scenario {self.name!r}: plant.contact_approximation must be one of "
                f"{approximations}, got {self.plant.contact_approximation!r}"
            )
        for box in self.terrain:
            _vector(self, f"terrain[{box.name}].size", box.size, 3)
            _vector(self, f"terrain[{box.name}].position", box.position, 3)
            _vector(self, f"terrain[{box.name}].rpy", box.rpy, 3)
            if min(box.size) <= 0:
                raise ScenarioError(f"scenario {self.name!r}: terrain box {box.name!r} "
                                    f"needs positive sizes, got {box.size}")
        return self


def _finite(value: float) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def _positive(s: object, name: str, value: float) -> None:
    if not (_finite(value) and value > 0):
        raise ScenarioError(f"scenario {getattr(s, 'name', '?')!r}: {name} must be a positive "
                            f"finite number, got {value!r}")


def _nonnegative(s: object, name: str, value: float) -> None:
    if not (_finite(value) and value >= 0):
        raise ScenarioError(f"scenario {getattr(s, 'name', '?')!r}: {name} must be a "
                            f"non-negative finite number, got {value!r}")


def _vector(s: object, name: str, value: list[float], size: int) -> None:
    if len(value) != size or not all(_finite(v) for v in value):
        raise ScenarioError(f"scenario {getattr(s, 'name', '?')!r}: {name} must be {size} "
                            f"finite numbers, got {value!r}")


T = TypeVar("T")


def load_scenario(schema: type[T], filename: str | Path | None = None,
                  defaults: T | None = None) -> T:
    """Loads a scenario of type ``schema`` from YAML (keys override ``defaults``).

    Raises:
        ScenarioError: the file is missing, is not valid YAML for the schema,
            or has out-of-range values.
    """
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
    validate = getattr(scenario, "validate", None)
    return validate() if validate is not None else scenario


@dataclass
class PlanarScenario:
    """A run of the planar robots R1 (``robot: r1``) or R2 (``robot: r2``) on their boom."""

    name: str = "r1-stand"
    robot: str = "r1"
    #: Total mass override (kg); None keeps the robot's default (R1 0.91, R2 2.56).
    mass: float | None = None
    duration: float = 2.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    drop_height: float = 0.05
    crouch_leg_length: float = 0.13
    #: Target hip height above the ground (m), chosen like Panther's stance.
    stand_height: float = 0.20
    stand: StandConfig = field(default_factory=StandConfig)
    terrain: list[TerrainBox] = field(default_factory=list)
    log_period: float = 5e-3

    def validate(self) -> "PlanarScenario":
        if self.robot not in ("r1", "r2"):
            raise ScenarioError(f"scenario {self.name!r}: robot must be 'r1' or 'r2', "
                                f"got {self.robot!r}")
        if self.mass is not None:
            _positive(self, "mass", self.mass)
        _positive(self, "duration", self.duration)
        _positive(self, "plant.time_step", self.plant.time_step)
        _positive(self, "log_period", self.log_period)
        _positive(self, "crouch_leg_length", self.crouch_leg_length)
        _positive(self, "stand_height", self.stand_height)
        _positive(self, "stand.rise_time", self.stand.rise_time)
        _nonnegative(self, "drop_height", self.drop_height)
        _nonnegative(self, "stand.start_time", self.stand.start_time)
        _nonnegative(self, "stand.kp", self.stand.kp)
        _nonnegative(self, "stand.kd", self.stand.kd)
        for box in self.terrain:
            _vector(self, f"terrain[{box.name}].size", box.size, 3)
            _vector(self, f"terrain[{box.name}].position", box.position, 3)
            _vector(self, f"terrain[{box.name}].rpy", box.rpy, 3)
        return self
