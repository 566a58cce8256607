"""``make_stand_diagram``: Panther drops in a crouch and stands up on a joint-space PD
controller; and the stand controller it shares with the planar robots' diagrams.

Desired joints and feed-forward torques follow hold - cubic rise - hold profiles
(:func:`hold_rise_hold`); a :class:`~panther_drake.systems.joint_pd.JointPdController`
tracks them, with a feed-forward that carries the weight, ``-J^T f`` per leg.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from panther_drake.control.joint_pd import stance_feedforward
from panther_drake.robots.kinematics import compute_leg_kinematics, inverse_kinematics
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import GRAVITY, QuadrupedModel
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import StandConfig, StandScenario
from panther_drake.systems.joint_pd import JointPdController


def hold_rise_hold(config: StandConfig, duration: float, start: np.ndarray,
                   goal: np.ndarray) -> PiecewisePolynomial:
    """``start`` until ``config.start_time``, a cubic with zero end slopes to ``goal``
    over ``config.rise_time``, then ``goal`` past ``duration``."""
    t0 = max(config.start_time, 1e-6)
    t1 = config.start_time + config.rise_time
    breaks = [0.0, t0, t1, max(duration, t1) + 1.0]
    samples = np.column_stack([start, start, goal, goal])
    return PiecewisePolynomial.CubicHermite(breaks, samples, np.zeros_like(samples))


def add_stand_controller(builder: DiagramBuilder, plant: MultibodyPlant,
                         model: ModelInstanceIndex, joint_names: Sequence[str],
                         config: StandConfig, duration: float,
                         q_start: np.ndarray, q_goal: np.ndarray,
                         ff_start: np.ndarray, ff_goal: np.ndarray,
                         motor: bool = True) -> JointPdController:
    """Adds the stand reference, feed-forward and PD controller driving ``model``'s
    actuators (ordered as ``joint_names``; through the motors' torque-speed line if
    ``motor``, :func:`~panther_drake.sim.plant.add_actuation`); returns the controller."""
    plant_util.check_actuator_order(plant, model, joint_names)
    selector = plant_util.add_joint_state_selector(
        builder, plant, plant_util.joint_indices(plant, model, joint_names))
    controller = builder.AddNamedSystem(
        "stand_controller",
        JointPdController(config.kp, config.kd, plant_util.effort_limits(plant, model)))
    reference = builder.AddNamedSystem(
        "stand_reference",
        TrajectorySource(hold_rise_hold(config, duration, q_start, q_goal),
                         output_derivative_order=1))
    feedforward = builder.AddNamedSystem(
        "stand_feedforward",
        TrajectorySource(hold_rise_hold(config, duration, ff_start, ff_goal)))
    builder.Connect(selector.get_output_port(), controller.GetInputPort("joint_state"))
    builder.Connect(reference.get_output_port(), controller.GetInputPort("desired_state"))
    builder.Connect(feedforward.get_output_port(), controller.GetInputPort("feedforward_torque"))
    plant_util.add_actuation(builder, plant, model, controller.GetOutputPort("joint_torques"),
                             motor)
    return controller


def crouch_joint_angles(model: QuadrupedModel, leg_length: float) -> np.ndarray:
    """Joint angles (12) with every foot centre ``leg_length`` (m) straight below its hip.

    Raises:
        ValueError: ``leg_length`` out of the legs' reach.
    """
    q = np.zeros(12)
    for i in range(4):
        target = model.hip_positions_B[i] - np.array([0.0, 0.0, leg_length])
        q[3 * i: 3 * i + 3] = inverse_kinematics(model.legs, i, target,
                                                 model.nominal_joint_angles[3 * i: 3 * i + 3])
    return q


def standing_feedforward(model: QuadrupedModel, q_joints: np.ndarray) -> np.ndarray:
    """Joint torques (12) carrying the robot's weight equally on four feet at ``q_joints``."""
    J = compute_leg_kinematics(model.legs, q_joints)["J"]
    weight = np.array([0.0, 0.0, model.mass * GRAVITY / 4.0])
    return stance_feedforward(list(J), [weight] * 4)


@dataclass
class StandDiagram:
    """A built stand diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    robot: QuadrupedModel
    scenario: StandScenario
    state_logger: VectorLogSink
    torque_logger: VectorLogSink
    meshcat: Meshcat | None
    #: Initial joint angles (rad, controller order) and base pose.
    q0_joints: np.ndarray
    X_WB0: RigidTransform
    nominal_height: float
    #: After a run: ``{"t", "state", "torque"}`` arrays from the loggers.
    logs: dict | None = None

    def set_initial_state(self, context: Context) -> None:
        """Writes the scenario's initial base pose and crouch into ``context``."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetFreeBodyPose(
            plant_context, self.plant.GetBodyByName(self.robot.description.base_link,
                                                    self.model), self.X_WB0)
        for name, q in zip(self.robot.joint_names, self.q0_joints, strict=True):
            self.plant.GetJointByName(name, self.model).set_angle(plant_context, q)


def make_stand_diagram(scenario: StandScenario | None = None, meshcat: Meshcat | None = None,
                       robot: QuadrupedModel | None = None) -> StandDiagram:
    """Builds the robot (default Panther) on its terrain with the joint-space PD stand
    controller: it tracks a cubic rise from the crouch to the stance at ``stand_height``.

    Raises:
        ValueError: a crouch or stand height out of the legs' reach.
    """
    scenario = (scenario or StandScenario()).validate()
    robot = robot or panther_model()
    builder = DiagramBuilder()
    plant, scene_graph, model = plant_util.add_quadruped(builder, scenario.plant, robot,
                                                         scenario.terrain)
    nominal_height = scenario.stand_height or robot.nominal_height
    hip_z = float(robot.hip_positions_B[0, 2])
    q_crouch = crouch_joint_angles(robot, scenario.crouch_leg_length)
    q_stand = crouch_joint_angles(robot, nominal_height + hip_z - robot.foot_radius)
    controller = add_stand_controller(
        builder, plant, model, robot.joint_names, scenario.stand, scenario.duration,
        q_crouch, q_stand, standing_feedforward(robot, q_crouch),
        standing_feedforward(robot, q_stand), scenario.plant.motor_torque_speed)
    state_logger = plant_util.add_logger(builder, plant.get_state_output_port(model),
                                         scenario.log_period, "state_logger")
    torque_logger = plant_util.add_logger(builder, controller.GetOutputPort("joint_torques"),
                                          scenario.log_period, "torque_logger")
    if meshcat is not None:
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_{scenario.name}")
    base_height = (scenario.crouch_leg_length - hip_z + robot.foot_radius
                   + scenario.drop_height)
    X_WB0 = RigidTransform(RollPitchYaw(scenario.initial_rpy),
                           [scenario.initial_xy[0], scenario.initial_xy[1], base_height])
    return StandDiagram(diagram, plant, scene_graph, model, robot, scenario, state_logger,
                        torque_logger, meshcat, q_crouch, X_WB0, nominal_height)
