"""``make_locomotion_diagram``: a quadruped on its MultibodyPlant with the control stack of
Fig. 3.7 (sensors, estimator, gait FSM, RF-MPC, swing legs, contact observer, joint
controller) and the scenario's command.

::

    plant ──state, v_dot──► SensorModel ──imu_*──────────────► StateEstimator ──body_state─┐
      ▲                         └─joint_state─► LegKinematics ──leg_kinematics─┤ (all)       │
      │ actuation                   ContactObserver ──contact_detected──► GaitScheduler ◄───┤
    ActuatorFriction ◄─joint_torques── JointController ◄─stance_forces── RfMpcController ◄─┤
                                          ▲   ▲ contact_state             (contact_schedule,
                       SwingLegController ┘   └─────────── GaitScheduler   reference)

The controllers see only the sensors (through the estimator); ``ground_truth`` feeds them
the plant's true body state instead (debugging only).  Ports, rates and what to change
where: ``docs/ARCHITECTURE.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, RotationalInertia, SpatialInertia
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    OutputPort,
    System,
)
from pydrake.systems.primitives import (
    DiscreteTimeDelay,
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from panther_drake.control.gait import GaitParams
from panther_drake.reference.gait_reference import COMMAND_SIZE
from panther_drake.robots.loading import load_quadruped, panther_model, state_layout
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.sim import plant as plant_util
from panther_drake.sim.balance import Platform, add_platform, connect_platform
from panther_drake.sim.scenario import (
    ControlStackConfig,
    LocomotionScenario,
    ScenarioError,
    VelocityCommandConfig,
)
from panther_drake.sim.terrain import ground_size
from panther_drake.systems.actuator import ActuatorFriction, MotorTorqueSpeed
from panther_drake.systems.centroidal import CentroidalBodyState
from panther_drake.systems.contact_observer import ContactObserver
from panther_drake.systems.gait import GaitScheduler
from panther_drake.systems.joint import JointController
from panther_drake.systems.leg_kinematics import LegKinematics
from panther_drake.systems.model_error import ModelErrorIntegral
from panther_drake.systems.push import PushForce
from panther_drake.systems.rf_mpc import RfMpcController
from panther_drake.systems.sensors import SensorModel
from panther_drake.systems.state_estimator import GroundTruthState, StateEstimator
from panther_drake.systems.swing import SwingLegController
from panther_drake.viz.meshcat_scene import draw_ground_grid, path_camera

#: The ports an MPC system must have to be wired by :func:`add_control_stack` (those of
#: :class:`~panther_drake.systems.rf_mpc.RfMpcController`).
MPC_INPUTS = ("body_state", "contact_schedule", "reference")
MPC_OUTPUT = "stance_forces"


@dataclass
class ControlStack:
    """Handles to the systems :func:`add_control_stack` added."""

    sensors: SensorModel
    kinematics: LegKinematics
    estimator: StateEstimator
    scheduler: GaitScheduler
    swing: SwingLegController
    observer: ContactObserver
    joint_controller: JointController
    mpc: System
    friction: ActuatorFriction | None
    ground_truth: GroundTruthState | None
    #: The body state the controllers use (the estimator's, or the ground truth's).
    body_state: OutputPort
    #: The motors' torque-speed line on the plant side (None: switched off).
    motor: MotorTorqueSpeed | None = None


def add_control_stack(builder: DiagramBuilder, plant: MultibodyPlant,
                      instance: ModelInstanceIndex, robot: QuadrupedModel,
                      config: ControlStackConfig, gait: GaitParams, gait_start: float,
                      mpc: System, horizon: int, dt_pred: float, command: OutputPort,
                      ground_truth: bool = False, motor: bool = True) -> ControlStack:
    """Adds the sensors, leg kinematics, estimator, gait scheduler, swing controller,
    contact observer, joint controller, the MPC ``mpc`` and the plant's joint friction
    around ``plant`` (finalized), and wires them.

    Args:
        builder, plant, instance: the builder, its plant and the robot's model instance
            (actuators in the order of ``robot.joint_names``).
        robot: the robot model every controller uses.
        config: the systems' settings.
        gait, gait_start: the gait and when it starts (s).
        mpc: the MPC (added to ``builder`` here): an
            :class:`~panther_drake.systems.rf_mpc.RfMpcController` or any system with its
            port names (:data:`MPC_INPUTS`, :data:`MPC_OUTPUT`).
        horizon, dt_pred: the MPC's horizon ``N`` and prediction step (s), the
            scheduler's reference's.
        command: an output port (7) with the user command.
        ground_truth: feed the controllers the plant's true body state.

    Raises:
        ValueError: a bad configuration or an MPC without the port names.
    """
    config.validate()
    for name in MPC_INPUTS:
        if not mpc.HasInputPort(name):
            raise ValueError(f"the MPC system has no input port {name!r} (needs {MPC_INPUTS})")
    if not mpc.HasOutputPort(MPC_OUTPUT) or mpc.GetOutputPort(MPC_OUTPUT).size() != 12:
        raise ValueError(f"the MPC system needs an output port {MPC_OUTPUT!r} of size 12")
    plant_util.check_actuator_order(plant, instance, robot.joint_names)
    layout = state_layout(plant, instance, robot.joint_names, robot.description.base_link)
    sensors = builder.AddNamedSystem("sensors", SensorModel(layout, config.sensors))
    kinematics = builder.AddNamedSystem("leg_kinematics", LegKinematics(robot))
    estimator = builder.AddNamedSystem("state_estimator",
                                       StateEstimator(robot, config.estimator))
    scheduler = builder.AddNamedSystem("gait_scheduler", GaitScheduler(
        robot, gait, gait_start, horizon, dt_pred, config.swing.step_clip,
        config.scheduler))
    swing = builder.AddNamedSystem("swing_controller", SwingLegController(
        robot, gait, config.swing))
    observer = builder.AddNamedSystem("contact_observer", ContactObserver(
        robot, config.observer, config.low_level_rate))
    joint = builder.AddNamedSystem("joint_controller", JointController(robot, config.joint))
    builder.AddNamedSystem("rf_mpc", mpc)

    plant_state = plant.get_state_output_port(instance)
    builder.Connect(plant_state, sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(instance),
                    sensors.GetInputPort("generalized_acceleration"))
    builder.Connect(sensors.GetOutputPort("imu"), estimator.GetInputPort("imu"))
    joint_state = sensors.GetOutputPort("joint_state")
    for system in (kinematics, swing, observer, joint):
        builder.Connect(joint_state, system.GetInputPort("joint_state"))
    for system in (estimator, scheduler, swing, joint):
        builder.Connect(kinematics.GetOutputPort("leg_kinematics"),
                        system.GetInputPort("leg_kinematics"))

    truth = None
    body_state = estimator.GetOutputPort("body_state")
    if ground_truth:
        truth = builder.AddNamedSystem("ground_truth", GroundTruthState(layout))
        builder.Connect(plant_state, truth.GetInputPort("plant_state"))
        body_state = truth.GetOutputPort("body_state")
    for system in (scheduler, swing, joint):
        builder.Connect(body_state, system.GetInputPort("body_state"))
    mpc_body = body_state
    if config.mpc_centroidal_rate:
        centroidal = builder.AddNamedSystem("mpc_centroidal_rate", CentroidalBodyState(
            robot, swing_legs_only=True))
        builder.Connect(body_state, centroidal.GetInputPort("body_state"))
        builder.Connect(joint_state, centroidal.GetInputPort("joint_state"))
        builder.Connect(scheduler.GetOutputPort("contact_state"),
                        centroidal.GetInputPort("contact_state"))
        mpc_body = centroidal.GetOutputPort("body_state")
    builder.Connect(mpc_body, mpc.GetInputPort("body_state"))
    for system in (scheduler, swing):
        builder.Connect(command, system.GetInputPort("command"))

    contact_state = scheduler.GetOutputPort("contact_state")
    builder.Connect(contact_state, estimator.GetInputPort("contact_state"))
    builder.Connect(contact_state, joint.GetInputPort("contact_state"))
    builder.Connect(scheduler.GetOutputPort("gait_state"), swing.GetInputPort("gait_state"))
    builder.Connect(observer.GetOutputPort("contact_detected"),
                    scheduler.GetInputPort("contact_detected"))
    builder.Connect(scheduler.GetOutputPort("contact_schedule"),
                    mpc.GetInputPort("contact_schedule"))
    reference = scheduler.GetOutputPort("reference")
    if config.model_error.enabled:
        integral = builder.AddNamedSystem("model_error_integral",
                                          ModelErrorIntegral(horizon, config.model_error))
        builder.Connect(reference, integral.GetInputPort("reference"))
        builder.Connect(body_state, integral.GetInputPort("body_state"))
        builder.Connect(scheduler.GetOutputPort("contact_schedule"),
                        integral.GetInputPort("contact_schedule"))
        reference = integral.GetOutputPort("reference")
    builder.Connect(reference, mpc.GetInputPort("reference"))
    builder.Connect(mpc.GetOutputPort("stance_forces"), joint.GetInputPort("stance_forces"))
    builder.Connect(swing.GetOutputPort("swing_torques"), joint.GetInputPort("swing_torques"))
    torques = joint.GetOutputPort("joint_torques")
    builder.Connect(torques, observer.GetInputPort("joint_torques"))
    if config.delay_steps() > 0:  # the bus' latency: the plant gets the torques late
        delay = builder.AddNamedSystem("actuation_delay", DiscreteTimeDelay(
            1.0 / config.low_level_rate, config.delay_steps(), 12))
        builder.Connect(torques, delay.get_input_port())
        torques = delay.get_output_port()

    motor_system, friction = plant_util.add_actuation(
        builder, plant, instance, torques, motor,
        config.friction() if config.plant_friction else None)
    return ControlStack(sensors, kinematics, estimator, scheduler, swing, observer, joint, mpc,
                        friction, truth, body_state, motor_system)


#: Speeds above the command the reach allows for (a fraction of the commanded speed).
REACH_SPEED_MARGIN = 0.2  # chosen


def reachable_distance(scenario: LocomotionScenario, robot: QuadrupedModel,
                       teleop: bool = False) -> float:
    """How far from the origin (m) the base can get in ``scenario``: its start's distance,
    plus the commanded planar speed (with teleop: the largest a person can command,
    :class:`~panther_drake.systems.teleop.TeleopConfig`), :data:`REACH_SPEED_MARGIN` above
    it, over the time after the command starts, plus for each push the speed its impulse
    gives the robot's mass, for one second."""
    if teleop:
        from panther_drake.systems.teleop import TeleopConfig

        speed, start = float(np.hypot(*TeleopConfig().max_command[:2])), 0.0
    else:
        speed = float(np.hypot(*scenario.command.velocity[:2]))
        start = scenario.command.start_time
    reach = float(np.hypot(*scenario.initial_xy))
    reach += (1.0 + REACH_SPEED_MARGIN) * speed * max(scenario.duration - start, 0.0)
    for push in scenario.pushes:
        reach += float(np.linalg.norm(push.force[:2])) * push.duration / robot.mass * 1.0
    return reach


def command_trajectory(config: VelocityCommandConfig, height: float,
                       duration: float) -> PiecewisePolynomial:
    """The command (7) ``[s(t) v_x, s(t) v_y, s(t) yaw_rate, height + dh(t), roll(t),
    pitch(t), yaw_offset(t)]`` as a piecewise-linear trajectory over ``[0, duration]``:
    ``s`` rises linearly from 0 at ``start_time`` to 1 at the ramp's end, the pose follows
    the waypoints (held before the first and after the last).  Both are linear between the
    union of their breakpoints, so the first-order hold is exact."""
    ramp = max(config.ramp_duration(), 1e-6)  # a zero ramp: a 1 us step
    waypoints = np.asarray(config.pose_waypoints, dtype=float).reshape(-1, 5)
    knots = {0.0, config.start_time, config.start_time + ramp, *waypoints[:, 0].tolist()}
    end = max(duration, max(knots)) + 1.0
    times = np.array(sorted(k for k in knots | {end} if k >= 0.0))
    s = np.clip((times - config.start_time) / ramp, 0.0, 1.0)
    values = np.zeros((COMMAND_SIZE, times.size))
    values[0:3] = np.outer(np.asarray(config.velocity, dtype=float), s)
    values[3] = height
    if waypoints.size:
        for j in range(4):
            values[3 + j] += np.interp(times, waypoints[:, 0], waypoints[:, 1 + j])
    return PiecewisePolynomial.FirstOrderHold(times, values)


@dataclass
class LocomotionDiagram:
    """A built locomotion diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    robot: QuadrupedModel
    scenario: LocomotionScenario
    stack: ControlStack
    command: LeafSystem  # a TrajectorySource, or the TeleopCommand with teleop
    #: Loggers by name: ``state`` (the robot's plant state), ``torque`` (12), ``estimate``
    #: (18), ``command`` (7), ``status`` (MPC, 5), ``forces`` (12), ``schedule`` (the FSM's
    #: stance flags, 4), ``detected`` (the observer's, 4), and, at the MPC rate like the
    #: status, ``reference`` (X_d[0] each MPC update tracked, 18); ``platform`` (4) with
    #: the balance platform.
    loggers: dict[str, VectorLogSink]
    meshcat: Meshcat | None
    nominal_height: float
    platform: Platform | None = None
    #: After a run: the logs (:func:`panther_drake.sim.run.simulate_locomotion`) and the
    #: simulator's root context.
    logs: dict | None = None
    last_context: Context | None = None

    def set_initial_state(self, context: Context) -> None:
        """The robot standing at its nominal height and joint angles, 2 mm above ground;
        the scenario's mass error added to the base."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        robot, sc = self.robot, self.scenario
        base = self.plant.GetBodyByName(robot.description.base_link, self.model)
        self.plant.SetFreeBodyPose(plant_context, base, RigidTransform(
            [sc.initial_xy[0], sc.initial_xy[1], robot.nominal_height + 0.002]))
        for name, q in zip(robot.joint_names, robot.nominal_joint_angles, strict=True):
            self.plant.GetJointByName(name, self.model).set_angle(plant_context, q)
        if sc.mass_error != 0.0 or any(sc.inertia_error) or any(sc.com_offset):
            base.SetSpatialInertiaInBodyFrame(plant_context, perturbed_inertia(
                base.default_spatial_inertia(), sc.mass_error * robot.mass,
                sc.inertia_error, sc.com_offset))


def perturbed_inertia(M_BBo_B: SpatialInertia, extra_mass: float, inertia_error,
                      com_offset) -> SpatialInertia:
    """The body's spatial inertia (about its origin, body frame) with ``extra_mass`` (kg)
    distributed like its own (the central inertia scaled with the mass), its second
    moments along the body axes scaled by ``1 + inertia_error`` (3) and its CoM moved by
    ``com_offset`` (3, m).  Scaling the second-moment matrix ``J = tr(I)/2 1 - I`` by a
    positive diagonal keeps the inertia physical."""
    m0 = M_BBo_B.get_mass()
    p = M_BBo_B.get_com()
    I_cm = M_BBo_B.Shift(p).CalcRotationalInertia().CopyToFullMatrix3()
    J = 0.5 * np.trace(I_cm) * np.eye(3) - I_cm
    s = np.sqrt(1.0 + np.asarray(inertia_error, dtype=float))
    m = m0 + extra_mass
    J = (m / m0) * (s[:, None] * J * s[None, :])
    I = np.trace(J) * np.eye(3) - J
    return SpatialInertia.MakeFromCentralInertia(
        m, p + np.asarray(com_offset, dtype=float),
        RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))


def make_locomotion_diagram(scenario: LocomotionScenario | None = None,
                            meshcat: Meshcat | None = None,
                            robot: QuadrupedModel | None = None,
                            teleop: bool = False, follow: bool = False) -> LocomotionDiagram:
    """Builds the robot (default Panther) with the control stack and the RF-MPC.

    Args:
        scenario: what to run (validated here); default :class:`LocomotionScenario`
            (``trot-walk``).
        meshcat: if given, the robot, contact-force arrows and the reference body pose
            (a translucent ghost, :class:`panther_drake.systems.ghost.ReferenceGhost`) are
            drawn in it.
        robot: the robot model (plant and controllers).
        teleop: the velocity command comes from a person through ``meshcat`` (gamepad,
            keys or sliders, :class:`panther_drake.systems.teleop.TeleopCommand`) instead
            of the scenario's ramp.
        follow: Meshcat's camera follows the body
            (:class:`panther_drake.systems.camera.CameraFollower`; for a live view);
            otherwise it is set once, on the whole commanded path.

    The ground is drawn (and collides) out to :func:`reachable_distance` from the origin.

    Raises:
        ScenarioError: bad scenario values, or ``teleop`` without ``meshcat``.
    """
    robot = robot or panther_model()
    scenario = (scenario or LocomotionScenario()).validate().check_robot(robot)
    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    reach = reachable_distance(scenario, robot, teleop)
    plant_util.add_environment(plant, scenario.plant, scenario.terrain, reach)
    platform = add_platform(plant, scenario.platform) if scenario.platform.enabled else None
    instance = load_quadruped(plant, robot.description)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, instance)

    height = scenario.command.height or robot.nominal_height
    if teleop:
        if meshcat is None:
            raise ScenarioError("teleop needs a Meshcat to read the commands from")
        from panther_drake.systems.teleop import TeleopCommand

        command = builder.AddNamedSystem("teleop_command", TeleopCommand(meshcat, height))
        command_port = command.GetOutputPort("command")
    else:
        command = builder.AddNamedSystem("velocity_command", TrajectorySource(
            command_trajectory(scenario.command, height, scenario.duration)))
        command_port = command.get_output_port()
    mpc = RfMpcController(robot, scenario.mpc)
    stack = add_control_stack(builder, plant, instance, robot, scenario.stack,
                              scenario.gait_params(), scenario.gait_start, mpc, mpc.horizon,
                              mpc.mpc.config.dt, command_port, scenario.ground_truth,
                              scenario.plant.motor_torque_speed)
    if scenario.pushes:
        push = builder.AddNamedSystem("push", PushForce(
            scenario.pushes, plant.GetBodyByName(robot.description.base_link,
                                                 instance).index()))
        builder.Connect(push.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())
    period, mpc_period = scenario.log_period, 1.0 / scenario.mpc.rate
    log = plant_util.add_logger
    loggers = {
        "state": log(builder, plant.get_state_output_port(instance), period, "state_log"),
        "torque": log(builder, stack.joint_controller.GetOutputPort("joint_torques"), period,
                      "torque_log"),
        "estimate": log(builder, stack.estimator.GetOutputPort("body_state"), period,
                        "estimate_log"),
        "command": log(builder, command_port, period, "command_log"),
        "status": log(builder, mpc.GetOutputPort("status"), mpc_period, "mpc_status_log"),
        "forces": log(builder, mpc.GetOutputPort("stance_forces"), period, "force_log"),
        "schedule": log(builder, stack.scheduler.GetOutputPort("contact_state"), period,
                        "contact_state_log"),
        "detected": log(builder, stack.observer.GetOutputPort("contact_detected"), period,
                        "contact_detected_log"),
        "reference": log(builder, mpc.GetOutputPort("reference_state"), mpc_period,
                         "reference_log"),
    }
    if platform is not None:
        connect_platform(builder, plant, platform, scenario.duration)
        loggers["platform"] = log(builder, plant.get_state_output_port(platform.model),
                                  period, "platform_log")
    if meshcat is not None:
        # Until the run's path is known (a recording frames it after the run), a camera
        # that sees the whole commanded straight path: from the side of its middle.
        start = np.array([*scenario.initial_xy, 0.15])
        v = np.asarray(scenario.command.velocity[:2], dtype=float)
        travel = v * max(scenario.duration - scenario.command.start_time, 0.0)
        camera, target = path_camera(np.array([start, start + np.append(travel, 0.0)]))
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat, camera=camera,
                               target=target)
        if scenario.plant.ground:  # 1 m lines, so that a moving view shows the motion
            draw_ground_grid(meshcat, ground_size(reach))
        if follow or teleop:
            from panther_drake.systems.camera import CameraFollower

            base = plant.GetBodyByName(robot.description.base_link, instance)
            follower = builder.AddNamedSystem("camera_follower", CameraFollower(
                meshcat, base.index(), 0.75 * height))
            builder.Connect(plant.get_body_poses_output_port(), follower.get_input_port())
        from panther_drake.systems.ghost import ReferenceGhost

        ghost = builder.AddNamedSystem("reference_ghost", ReferenceGhost(
            meshcat, mpc.horizon, tuple(robot.body_size)))
        builder.Connect(stack.scheduler.GetOutputPort("reference"), ghost.get_input_port())
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_{scenario.name}")
    return LocomotionDiagram(diagram=diagram, plant=plant, scene_graph=scene_graph,
                             model=instance, robot=robot, scenario=scenario, stack=stack,
                             command=command, loggers=loggers, meshcat=meshcat,
                             nominal_height=height, platform=platform)

