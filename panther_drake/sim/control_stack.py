"""``add_control_stack``: the controllers of Fig. 3.7 around a Panther MultibodyPlant.

::

    plant ──state, v_dot──► SensorModel ──imu_*, joint_state──► StateEstimator ──body_state──┐
      ▲                                                                                    │
      │ actuation                       ContactObserver ──contact_detected──► GaitScheduler ◄┘
    ActuatorFriction ◄─joint_torques── JointController ◄─stance_forces── mpc_system
                                          ▲   ▲                          (body_state,
                       SwingLegController ┘   └ contact_state             contact_schedule,
                                                                          reference)

The controllers see only the sensors (through the estimator); ``ground_truth=True``
feeds them the plant's true state instead (debugging only).  The MPC is any system with
the RfMpcController port names: inputs ``body_state``, ``contact_schedule``,
``reference`` and an output ``stance_forces`` (12).
"""


from dataclasses import dataclass, field

from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort, System
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from panther_drake.control import gait_reference
from panther_drake.control.joint import JointControllerConfig
from panther_drake.control.swing import SwingConfig
from panther_drake.robots.actuator import FrictionParams
from panther_drake.robots.panther import PantherParams
from panther_drake.sim import plant as plant_util
from panther_drake.sim.panther_sim import JOINT_NAMES
from panther_drake.systems.contact_observer import ContactObserver, MomentumObserverConfig
from panther_drake.systems.estimator import (
    GroundTruthState,
    StateEstimator,
    StateEstimatorConfig,
)
from panther_drake.systems.gait import GaitScheduler, GaitSchedulerConfig
from panther_drake.systems.joint_controller import ActuatorFriction, JointController
from panther_drake.systems.sensors import SensorConfig, SensorModel
from panther_drake.systems.swing import SwingLegController

MPC_INPUTS = ("body_state", "contact_schedule", "reference")
MPC_OUTPUT = "stance_forces"


@dataclass
class ControlStackConfig:
    """Everything :func:`add_control_stack` varies (plain data, YAML-loadable).

    Attributes:
        sensors, estimator, gait, swing, observer, joint: the systems' configurations.
        plant_friction: put the joint friction (2.20) of ``friction_*`` between the
            controller and the plant, so that the compensation matters.
        friction_c1, friction_c2, friction_omega_thr: the plant's friction (N m, -,
            rad/s); the defaults are those of FrictionParams (not thesis values).
        ground_truth: feed the controllers the plant's true body state (debugging).
        command: constant command ``[v_x, v_y, yaw_rate, height, roll, pitch, yaw_offset]``
            used when no command port is given; ``None``: stand still at
            ``gait.nominal_height``.
        low_level_rate: rate of the swing controller's and the observer's updates (Hz):
            chosen 1 kHz, the plant's step.
    """

    sensors: SensorConfig = field(default_factory=SensorConfig)
    estimator: StateEstimatorConfig = field(default_factory=StateEstimatorConfig)
    gait: GaitSchedulerConfig = field(default_factory=GaitSchedulerConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    observer: MomentumObserverConfig = field(default_factory=MomentumObserverConfig)
    joint: JointControllerConfig = field(default_factory=JointControllerConfig)
    plant_friction: bool = True
    friction_c1: float = FrictionParams.c1
    friction_c2: float = FrictionParams.c2
    friction_omega_thr: float = FrictionParams.omega_thr
    ground_truth: bool = False
    command: list[float] | None = None
    low_level_rate: float = 1000.0  # chosen

    def validate(self) -> "ControlStackConfig":
        for sub in (self.sensors, self.estimator, self.gait, self.swing, self.observer,
                    self.joint):
            sub.validate()
        FrictionParams(self.friction_c1, self.friction_c2, self.friction_omega_thr)
        if self.command is not None:
            gait_reference.check_command(self.command)
        if not self.low_level_rate > 0.0:
            raise ValueError("ControlStackConfig.low_level_rate must be positive")
        return self


@dataclass
class ControlStack:
    """Handles to the systems :func:`add_control_stack` added."""

    sensors: SensorModel
    estimator: StateEstimator
    gait: GaitScheduler
    swing: SwingLegController
    observer: ContactObserver
    joint_controller: JointController
    friction: ActuatorFriction | None
    ground_truth: GroundTruthState | None
    mpc: System | None
    #: The body state the controllers use (the estimator's, or the ground truth's).
    body_state: OutputPort
    #: The command every controller reads.
    command: OutputPort


def _check_mpc(mpc: System) -> None:
    for name in MPC_INPUTS:
        if not mpc.HasInputPort(name):
            raise ValueError(f"mpc_system has no input port {name!r} (needs {MPC_INPUTS})")
    if not mpc.HasOutputPort(MPC_OUTPUT) or mpc.GetOutputPort(MPC_OUTPUT).size() != 12:
        raise ValueError(f"mpc_system needs an output port {MPC_OUTPUT!r} of size 12")


def add_control_stack(builder: DiagramBuilder, plant: MultibodyPlant,
                      model: ModelInstanceIndex, config: ControlStackConfig | None = None,
                      mpc_system: System | None = None, params: PantherParams | None = None,
                      command: OutputPort | None = None) -> ControlStack:
    """Adds the sensors, estimator, gait scheduler, swing controller, contact observer and
    joint controller (and the plant's joint friction) to ``builder`` around ``plant``.

    Args:
        builder: the builder holding ``plant`` (finalized).
        plant, model: the plant and Panther's model instance (actuators in the order of
            :data:`panther_drake.sim.panther_sim.JOINT_NAMES`).
        config: the configuration (default :class:`ControlStackConfig`).
        mpc_system: a system with the RfMpcController port names, added to ``builder`` if
            it is not yet in it, and wired; ``None`` leaves the JointController's
            ``stance_forces`` input for the caller to connect.
        params: robot parameters of the controllers' models (default PantherParams).
        command: an output port of size 7 with the user command; default a constant
            (``config.command``).

    Returns:
        Handles to the added systems.

    Raises:
        ValueError: a bad configuration or an ``mpc_system`` without the port names.
    """
    config = (config or ControlStackConfig()).validate()
    params = params or PantherParams()
    plant_util.check_actuator_order(plant, model, JOINT_NAMES)
    if mpc_system is not None:
        _check_mpc(mpc_system)
    gait_cfg = config.gait
    sensors = builder.AddNamedSystem("sensors", SensorModel(config.sensors))
    estimator = builder.AddNamedSystem("state_estimator", StateEstimator(params,
                                                                         config.estimator))
    gait = builder.AddNamedSystem("gait_scheduler", GaitScheduler(params, gait_cfg))
    swing = builder.AddNamedSystem(
        "swing_controller",
        SwingLegController(params, config.swing, gait_cfg.gait, config.low_level_rate))
    observer = builder.AddNamedSystem("contact_observer",
                                      ContactObserver(config.observer, config.low_level_rate))
    joint = builder.AddNamedSystem("joint_controller", JointController(params, config.joint))

    plant_state = plant.get_state_output_port(model)
    builder.Connect(plant_state, sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(model),
                    sensors.GetInputPort("generalized_acceleration"))
    for name in ("imu_orientation", "imu_angular_velocity", "imu_linear_acceleration"):
        builder.Connect(sensors.GetOutputPort(name), estimator.GetInputPort(name))
    joint_state = sensors.GetOutputPort("joint_state")
    for system in (estimator, gait, swing, observer, joint):
        builder.Connect(joint_state, system.GetInputPort("joint_state"))

    ground_truth = None
    body_state = estimator.GetOutputPort("body_state")
    if config.ground_truth:
        ground_truth = builder.AddNamedSystem("ground_truth", GroundTruthState())
        builder.Connect(plant_state, ground_truth.GetInputPort("plant_state"))
        body_state = ground_truth.GetOutputPort("body_state")
    for system in (gait, swing, joint):
        builder.Connect(body_state, system.GetInputPort("body_state"))

    if command is None:
        value = (config.command if config.command is not None
                 else gait_reference.default_command(gait_cfg.nominal_height))
        source = builder.AddNamedSystem("command", ConstantVectorSource(list(value)))
        command = source.get_output_port()
    for system in (gait, swing):
        builder.Connect(command, system.GetInputPort("command"))

    contact_state = gait.GetOutputPort("contact_state")
    builder.Connect(contact_state, estimator.GetInputPort("contact_state"))
    builder.Connect(contact_state, joint.GetInputPort("contact_state"))
    builder.Connect(gait.GetOutputPort("gait_state"), swing.GetInputPort("gait_state"))
    builder.Connect(observer.GetOutputPort("contact_detected"),
                    gait.GetInputPort("contact_detected"))
    builder.Connect(swing.GetOutputPort("swing_torques"), joint.GetInputPort("swing_torques"))
    torques = joint.GetOutputPort("joint_torques")
    builder.Connect(torques, observer.GetInputPort("joint_torques"))

    friction = None
    if config.plant_friction:
        friction = builder.AddNamedSystem("actuator_friction", ActuatorFriction(
            FrictionParams(config.friction_c1, config.friction_c2, config.friction_omega_thr)))
        true_joints = builder.AddNamedSystem("true_joint_state", MatrixGain(
            plant.MakeStateSelectorMatrix(plant_util.joint_indices(plant, model,
                                                                   JOINT_NAMES))))
        builder.Connect(plant.get_state_output_port(), true_joints.get_input_port())
        builder.Connect(torques, friction.GetInputPort("joint_torques"))
        builder.Connect(true_joints.get_output_port(), friction.GetInputPort("joint_state"))
        builder.Connect(friction.GetOutputPort("actuation"),
                        plant.get_actuation_input_port(model))
    else:
        builder.Connect(torques, plant.get_actuation_input_port(model))

    if mpc_system is not None:
        if not _in_builder(builder, mpc_system):
            builder.AddSystem(mpc_system)
        builder.Connect(body_state, mpc_system.GetInputPort("body_state"))
        builder.Connect(gait.GetOutputPort("contact_schedule"),
                        mpc_system.GetInputPort("contact_schedule"))
        builder.Connect(gait.GetOutputPort("reference"), mpc_system.GetInputPort("reference"))
        builder.Connect(mpc_system.GetOutputPort(MPC_OUTPUT),
                        joint.GetInputPort("stance_forces"))
    return ControlStack(sensors, estimator, gait, swing, observer, joint, friction,
                        ground_truth, mpc_system, body_state, command)


def _in_builder(builder: DiagramBuilder, system: System | LeafSystem) -> bool:
    return any(s is system for s in builder.GetSystems())
