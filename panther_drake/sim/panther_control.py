"""``make_panther_control_diagram``: Panther on the full 12-DoF MultibodyPlant with the
control stack of Fig. 3.7 (sensors, estimator, FSM, RF-MPC, swing legs, contact observer,
joint controller) and a ramped planar velocity command.

``LocomotionScenario`` is plain data, loadable with
:func:`panther_drake.sim.scenario.load_scenario` (this module must not use string
annotations: Drake's ``yaml_load_typed`` reads the dataclass field types).
"""

import dataclasses
from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from panther_drake.control import gait_fsm, gait_reference
from panther_drake.dynamics.srb import SrbParams
from panther_drake.robots.loading import load_panther
from panther_drake.robots.panther import PantherParams
from panther_drake.sim import plant as plant_util
from panther_drake.sim.balance import Platform, PlatformConfig, add_platform, connect_platform
from panther_drake.sim.control_stack import ControlStack, ControlStackConfig, add_control_stack
from panther_drake.sim.panther_sim import JOINT_NAMES
from panther_drake.sim.scenario import PlantConfig, ScenarioError
from panther_drake.systems.estimator import GroundTruthState
from panther_drake.systems.gait import GaitSchedulerConfig
from panther_drake.systems.rf_mpc_controller import RfMpcController, RfMpcControllerConfig


@dataclass
class VelocityCommandConfig:
    """A planar velocity command in the heading frame with a ramp.

    Attributes:
        velocity: target ``[v_x (m/s), v_y (m/s), yaw_rate (rad/s)]``.
        start_time: the ramp starts here (s).
        acceleration: the commanded speed grows at this rate (m/s^2) (the yaw rate scales
            with it), so the ramp lasts ``|v| / acceleration``.
        height: commanded CoM height (m); ``None`` uses the gait's nominal height.
        pose_waypoints: a pose command sequence, rows ``[t (s), height offset (m), roll,
            pitch, yaw_offset (rad)]`` with increasing times, linearly interpolated and held
            before the first and after the last row (empty: no pose command).
    """

    velocity: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.0])
    start_time: float = 1.0
    acceleration: float = 0.5
    height: float | None = None
    pose_waypoints: list[list[float]] = field(default_factory=list)

    def pose(self, t: float) -> np.ndarray:
        """``[height offset, roll, pitch, yaw_offset]`` commanded at ``t`` (s)."""
        if not self.pose_waypoints:
            return np.zeros(4)
        w = np.asarray(self.pose_waypoints, dtype=float)
        return np.array([np.interp(t, w[:, 0], w[:, j]) for j in range(1, 5)])

    def ramp_duration(self) -> float:
        """Duration of the ramp (s) (0 for a zero command)."""
        speed = float(np.hypot(self.velocity[0], self.velocity[1]))
        return speed / self.acceleration

    def ramp_end(self) -> float:
        """Time at which the full command is reached (s)."""
        return self.start_time + self.ramp_duration()


class VelocityCommand(LeafSystem):
    """The ``command`` (7) of the GaitScheduler: ``[v_x, v_y, yaw_rate, height, 0, 0, 0]``
    with the planar part ``s(t) * velocity``, ``s`` rising linearly from 0 at
    ``start_time`` to 1 after the ramp.  Stateless; depends on time only."""

    def __init__(self, config: VelocityCommandConfig, height: float) -> None:
        super().__init__()
        self._config = config
        self._target = np.asarray(config.velocity, dtype=float)
        self._height = float(height)
        self._ramp = config.ramp_duration()
        self.DeclareVectorOutputPort("command", gait_reference.COMMAND_SIZE, self._calc)

    def value(self, t: float) -> np.ndarray:
        """The command at time ``t`` (s)."""
        cfg = self._config
        if self._ramp <= 0.0:
            s = 1.0 if t >= cfg.start_time else 0.0
        else:
            s = min(max((t - cfg.start_time) / self._ramp, 0.0), 1.0)
        if not cfg.pose_waypoints:  # the same values without the pose lookup (1 kHz path)
            return np.array([s * self._target[0], s * self._target[1], s * self._target[2],
                             self._height, 0.0, 0.0, 0.0])
        pose = cfg.pose(t)
        return np.r_[s * self._target, self._height + pose[0], pose[1:]]

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.value(context.get_time()))


@dataclass
class PushConfig:
    """A constant force on the base for a while (a push).

    Attributes:
        start_time: the push starts here (s).
        duration: how long it lasts (s).
        force: the force ``[f_x, f_y, f_z]`` (N, world frame).
        point: where it acts, ``[x, y, z]`` (m, base frame; the base origin is the nominal
            CoM).
    """

    start_time: float = 2.0
    duration: float = 0.1
    force: list[float] = field(default_factory=lambda: [0.0, 27.0, 0.0])
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self) -> "PushConfig":
        if not (np.isfinite(self.start_time) and self.start_time >= 0):
            raise ValueError(f"push start_time must be >= 0, got {self.start_time}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"push duration must be positive, got {self.duration}")
        for name in ("force", "point"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"push {name} must be 3 finite numbers, got "
                                 f"{getattr(self, name)}")
        return self


class PushForce(LeafSystem):
    """The pushes as ``ExternallyAppliedSpatialForce`` on ``body`` (output
    ``spatial_forces``, for the plant's ``applied_spatial_force`` input).  Depends on time
    only; outside every push the list is empty."""

    def __init__(self, pushes: list[PushConfig], body_index) -> None:
        super().__init__()
        self._pushes = [p.validate() for p in pushes]
        self._body_index = body_index
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def force(self, t: float) -> list[ExternallyAppliedSpatialForce]:
        """The applied forces at time ``t`` (s)."""
        out = []
        for push in self._pushes:
            if push.start_time <= t < push.start_time + push.duration:
                f = ExternallyAppliedSpatialForce()
                f.body_index = self._body_index
                f.p_BoBq_B = np.asarray(push.point, dtype=float)
                f.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(push.force, dtype=float))
                out.append(f)
        return out

    def _calc(self, context: Context, output) -> None:
        output.set_value(self.force(context.get_time()))


@dataclass
class LocomotionScenario:
    """A locomotion run of Panther on the full control stack.

    Attributes:
        name: label.
        duration: simulated time (s).
        gait: a gait of :data:`panther_drake.control.gait_fsm.GAITS` (Table B.2 timing).
        gait_start: the gait starts here (s); before it the robot stands on four legs.
        command: the ramped velocity command.
        ground_truth: the controllers read the plant's true body state (debugging).
        plant: how the MultibodyPlant is built.
        stack: the control stack's configuration (its ``gait.gait``, ``gait.start_time``,
            ``ground_truth`` and ``command`` are set from the fields above).
        mpc: the RF-MPC controller's settings.
        log_period: period of the state loggers (s).
        metrics_delay: velocity-tracking metrics start this long after the ramp ends (s).
        initial_xy: initial base position x, y (m).
        pushes: forces on the base during the run (:class:`PushConfig`).
        mass_error: the plant's total mass is ``(1 + mass_error)`` times the nominal one
            (the extra mass in the base); the controllers keep the nominal model.
        platform: the tilting platform of ``balance`` (:mod:`panther_drake.sim.balance`);
            when enabled it replaces the ground (``plant.ground`` must be false).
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

    def validate(self) -> "LocomotionScenario":
        def fail(msg: str) -> NoReturn:
            raise ScenarioError(f"scenario {self.name!r}: {msg}")

        if not (np.isfinite(self.duration) and self.duration > 0):
            fail(f"duration must be positive, got {self.duration}")
        if self.gait not in gait_fsm.GAITS:
            fail(f"gait must be one of {sorted(gait_fsm.GAITS)}, got {self.gait!r}")
        cmd = self.command
        if len(cmd.velocity) != 3 or not np.all(np.isfinite(cmd.velocity)):
            fail(f"command.velocity must be 3 finite numbers, got {cmd.velocity}")
        if not (np.isfinite(cmd.acceleration) and cmd.acceleration > 0):
            fail(f"command.acceleration must be positive, got {cmd.acceleration}")
        for name in ("gait_start", "metrics_delay"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                fail(f"{name} must be >= 0, got {value}")
        if not (np.isfinite(cmd.start_time) and cmd.start_time >= 0):
            fail(f"command.start_time must be >= 0, got {cmd.start_time}")
        if cmd.height is not None and not cmd.height > 0:
            fail(f"command.height must be positive, got {cmd.height}")
        if cmd.pose_waypoints:
            w = np.asarray(cmd.pose_waypoints, dtype=float)
            if w.ndim != 2 or w.shape[1] != 5 or not np.all(np.isfinite(w)):
                fail("command.pose_waypoints must be rows of 5 finite numbers "
                     "[t, height offset, roll, pitch, yaw_offset]")
            if np.any(np.diff(w[:, 0]) <= 0):
                fail("command.pose_waypoints times must increase")
        if not self.log_period > 0 or not self.plant.time_step > 0:
            fail("log_period and plant.time_step must be positive")
        if len(self.initial_xy) != 2:
            fail("initial_xy must be 2 numbers")
        if not (np.isfinite(self.mass_error) and -0.5 < self.mass_error < 1.0):
            fail(f"mass_error must be in (-0.5, 1), got {self.mass_error}")
        for push in self.pushes:
            try:
                push.validate()
            except ValueError as e:
                fail(str(e))
        if self.platform.enabled:
            try:
                self.platform.validate()
            except ValueError as e:
                fail(str(e))
            if self.plant.ground:
                fail("the platform brings its own floor: set plant.ground to false")
        try:
            self.stack_config().validate()
            mpc_cfg = self.mpc.validate().mpc_config()
        except ValueError as e:
            fail(str(e))
        gait_cfg = self.stack.gait
        if mpc_cfg.horizon != gait_cfg.horizon or abs(mpc_cfg.dt - gait_cfg.dt_pred) > 1e-12:
            fail(f"the MPC's horizon and step ({mpc_cfg.horizon}, {mpc_cfg.dt} s) differ from "
                 f"the gait scheduler's ({gait_cfg.horizon}, {gait_cfg.dt_pred} s)")
        return self

    def stack_config(self) -> ControlStackConfig:
        """The control stack's configuration with this scenario's gait and switch."""
        gait_cfg = dataclasses.replace(self.stack.gait, gait=gait_fsm.GAITS[self.gait](),
                                       start_time=self.gait_start)
        return dataclasses.replace(self.stack, gait=gait_cfg, ground_truth=self.ground_truth,
                                   command=None)


@dataclass
class LocomotionDiagram:
    """A built locomotion diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    params: PantherParams
    scenario: LocomotionScenario
    stack: ControlStack
    mpc: RfMpcController
    command: LeafSystem  # VelocityCommand, or TeleopCommand with teleop
    #: Loggers: true plant model state (37), joint torques (12), true body state (18),
    #: estimator body state (18), command (7), MPC status (5), stance forces (12),
    #: scheduled contact (4), the contact observer's touchdown detections (4) and, at the
    #: MPC rate like the status, the reference state X_d[0] (18) each update tracked.
    state_logger: VectorLogSink
    torque_logger: VectorLogSink
    true_body_logger: VectorLogSink
    estimate_logger: VectorLogSink
    command_logger: VectorLogSink
    status_logger: VectorLogSink
    force_logger: VectorLogSink
    schedule_logger: VectorLogSink
    detected_logger: VectorLogSink
    reference_logger: VectorLogSink
    meshcat: Meshcat | None
    nominal_height: float
    #: After a run: the logs (see :func:`panther_drake.sim.run.simulate_locomotion`) and
    #: the simulator's root context.
    logs: dict | None = None
    last_context: Context | None = None
    #: The balance platform and the logger of its joint state (4), when enabled.
    platform: Platform | None = None
    platform_logger: VectorLogSink | None = None

    def set_initial_state(self, context: Context) -> None:
        """Panther standing at its nominal height and joint angles, 2 mm above ground."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        xy = self.scenario.initial_xy
        self.plant.SetFreeBodyPose(
            plant_context, self.plant.GetBodyByName("base", self.model),
            RigidTransform([xy[0], xy[1], self.params.nominal_height + 0.002]))
        for name, q in zip(JOINT_NAMES, self.params.nominal_joint_angles(), strict=True):
            self.plant.GetJointByName(name, self.model).set_angle(plant_context, q)


def make_panther_control_diagram(scenario: LocomotionScenario | None = None,
                                 meshcat: Meshcat | None = None,
                                 params: PantherParams | None = None,
                                 teleop: bool = False) -> LocomotionDiagram:
    """Builds Panther with the control stack and :class:`RfMpcController`.

    Args:
        scenario: what to run (validated here); default :class:`LocomotionScenario`
            (``trot-walk``).
        meshcat: if given, the robot, contact-force arrows and the reference body pose
            (a translucent ghost, :class:`panther_drake.viz.ghost.ReferenceGhost`) are
            drawn in it.
        params: robot parameters (plant and controllers); default :class:`PantherParams`.
        teleop: the velocity command comes from a person through ``meshcat`` (gamepad,
            keys or sliders, :class:`panther_drake.systems.teleop.TeleopCommand`) instead
            of the scenario's ramp.

    Raises:
        ScenarioError: bad scenario values, or ``teleop`` without ``meshcat``.
    """
    scenario = (scenario or LocomotionScenario()).validate()
    params = params or PantherParams()
    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    plant_util.add_environment(plant, scenario.plant, [])
    platform = add_platform(plant, scenario.platform) if scenario.platform.enabled else None
    plant_params = params
    if scenario.mass_error != 0.0:
        plant_params = dataclasses.replace(
            params, total_mass=params.total_mass * (1.0 + scenario.mass_error))
    model = load_panther(plant, plant_params)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, model)

    stack_cfg = scenario.stack_config()
    gait_cfg: GaitSchedulerConfig = stack_cfg.gait
    height = scenario.command.height or gait_cfg.nominal_height
    if teleop:
        if meshcat is None:
            raise ScenarioError("teleop needs a Meshcat to read the commands from")
        from panther_drake.systems.teleop import TeleopCommand

        command = builder.AddNamedSystem("teleop_command", TeleopCommand(meshcat, height))
    else:
        command = builder.AddNamedSystem("velocity_command",
                                         VelocityCommand(scenario.command, height))
    mpc = RfMpcController(scenario.mpc, SrbParams.panther())
    mpc.set_name("rf_mpc")
    stack = add_control_stack(builder, plant, model, stack_cfg, mpc, params,
                              command.GetOutputPort("command"))

    if scenario.pushes:
        push = builder.AddNamedSystem(
            "push", PushForce(scenario.pushes, plant.GetBodyByName("base", model).index()))
        builder.Connect(push.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())
    truth = builder.AddNamedSystem("true_body_state", GroundTruthState())
    builder.Connect(plant.get_state_output_port(model), truth.GetInputPort("plant_state"))
    period = scenario.log_period
    log = plant_util.add_logger
    loggers = dict(
        state_logger=log(builder, plant.get_state_output_port(model), period, "state_log"),
        torque_logger=log(builder, stack.joint_controller.GetOutputPort("joint_torques"),
                          period, "torque_log"),
        true_body_logger=log(builder, truth.GetOutputPort("body_state"), period, "true_log"),
        estimate_logger=log(builder, stack.estimator.GetOutputPort("body_state"), period,
                            "estimate_log"),
        command_logger=log(builder, command.GetOutputPort("command"), period, "command_log"),
        status_logger=log(builder, mpc.GetOutputPort("status"), 1.0 / scenario.mpc.rate,
                          "mpc_status_log"),
        force_logger=log(builder, mpc.GetOutputPort("stance_forces"), period, "force_log"),
        schedule_logger=log(builder, stack.gait.GetOutputPort("contact_state"), period,
                            "contact_schedule_log"),
        detected_logger=log(builder, stack.observer.GetOutputPort("contact_detected"), period,
                            "contact_detected_log"),
    )
    # The reference state X_d[0] each MPC update tracked (a state port: no extra
    # evaluation of the scheduler's reference).
    loggers["reference_logger"] = log(builder, mpc.GetOutputPort("reference_state"),
                                      1.0 / scenario.mpc.rate, "reference_log")
    if platform is not None:
        connect_platform(builder, plant, platform, scenario.duration)
        loggers["platform_logger"] = log(builder, plant.get_state_output_port(platform.model),
                                         period, "platform_log")
    if meshcat is not None:
        # A fixed camera that sees the whole commanded path: from the side of its
        # middle, back far enough for its length.
        v = np.asarray(scenario.command.velocity[:2], dtype=float)
        travel = v * max(scenario.duration - scenario.command.start_time, 0.0)
        middle = np.array([travel[0] / 2, travel[1] / 2, 0.15])
        distance = max(1.2, 0.8 * float(np.linalg.norm(travel)))
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat,
                               camera=middle + np.array([0.4, -1.0, 0.4]) * distance,
                               target=middle)
        from panther_drake.viz.ghost import ReferenceGhost

        ghost = builder.AddNamedSystem("reference_ghost", ReferenceGhost(
            meshcat, gait_cfg.horizon,
            (params.body_length, params.body_width, params.body_height)))
        builder.Connect(stack.gait.GetOutputPort("reference"), ghost.get_input_port())
    diagram = builder.Build()
    diagram.set_name(f"panther_{scenario.name}")
    return LocomotionDiagram(diagram=diagram, plant=plant, scene_graph=scene_graph,
                             model=model, params=params, scenario=scenario, stack=stack,
                             mpc=mpc, command=command, meshcat=meshcat,
                             nominal_height=height, platform=platform, **loggers)
