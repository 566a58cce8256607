"""Shared pieces of every simulation diagram: the plant, terrain, selectors, loggers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ContactModel,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JointIndex, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, VectorLogSink

from panther_drake.planning.terrain import TerrainBox
from panther_drake.robots.actuator import FrictionParams
from panther_drake.robots.loading import load_quadruped
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.sim.scenario import PlantConfig, check_contact_approximation
from panther_drake.sim.terrain import add_ground, add_terrain_boxes
from panther_drake.systems.actuator import ActuatorFriction, MotorTorqueSpeed


def add_plant(builder: DiagramBuilder, config: PlantConfig) -> tuple[MultibodyPlant, SceneGraph]:
    """A discrete MultibodyPlant with point contact and the configured approximation
    (ValueError if the installed Drake does not have it)."""
    check_contact_approximation(config.contact_approximation)
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step,
            discrete_contact_approximation=config.contact_approximation,
            contact_model="point",
        ),
        builder,
    )
    assert plant.get_contact_model() == ContactModel.kPoint
    return plant, scene_graph


def add_environment(plant: MultibodyPlant, config: PlantConfig,
                    terrain: Sequence[TerrainBox], reach: float = 0.0) -> None:
    """The flat ground (if ``config.ground``), drawn out to ``reach`` (m) from the origin
    and beyond (:func:`panther_drake.sim.terrain.ground_size`), and the ``terrain``
    boxes."""
    if config.ground:
        add_ground(plant, config.ground_mu, reach)
    add_terrain_boxes(plant, list(terrain))


def exclude_self_collisions(plant: MultibodyPlant, scene_graph: SceneGraph,
                            model: ModelInstanceIndex) -> None:
    """Filters contact between any two bodies of ``model`` (call after Finalize)."""
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(model)]
    geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )


def add_quadruped(builder: DiagramBuilder, config: PlantConfig, model: QuadrupedModel,
                  terrain: Sequence[TerrainBox] = (), base_height: float | None = None,
                  ) -> tuple[MultibodyPlant, SceneGraph, ModelInstanceIndex]:
    """The quadruped of ``model`` (its description's URDF) on the configured ground and
    ``terrain``, finalized, self-collisions filtered.  With ``base_height`` (m) the base is
    welded level at that height above the world origin (a hanging or propped robot for
    tests); otherwise it floats."""
    plant, scene_graph = add_plant(builder, config)
    add_environment(plant, config, terrain)
    instance = load_quadruped(plant, model.description)
    if base_height is not None:
        plant.WeldFrames(plant.world_frame(),
                         plant.GetFrameByName(model.description.base_link, instance),
                         RigidTransform([0.0, 0.0, base_height]))
    plant.Finalize()
    exclude_self_collisions(plant, scene_graph, instance)
    return plant, scene_graph, instance


def joint_indices(plant: MultibodyPlant, model: ModelInstanceIndex,
                  names: Sequence[str]) -> list[JointIndex]:
    return [plant.GetJointByName(n, model).index() for n in names]


def add_joint_state_selector(builder: DiagramBuilder, plant: MultibodyPlant,
                             indices: Sequence[JointIndex]) -> MatrixGain:
    """A MatrixGain turning the plant's full state into ``[q; v]`` of the named joints."""
    S = plant.MakeStateSelectorMatrix(list(indices))
    selector = builder.AddNamedSystem("joint_state_selector", MatrixGain(S))
    builder.Connect(plant.get_state_output_port(), selector.get_input_port())
    return selector


def check_actuator_order(plant: MultibodyPlant, model: ModelInstanceIndex,
                         names: Sequence[str]) -> None:
    """The actuation input port follows actuator order; the controllers use ``names``."""
    actuated = [plant.get_joint_actuator(i).joint().name()
                for i in plant.GetJointActuatorIndices(model)]
    if actuated != list(names):
        raise RuntimeError(f"actuator order {actuated} differs from the joint order {list(names)}")


def add_meshcat(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph,
                meshcat: Meshcat, camera: Sequence[float] = (0.7, -1.0, 0.5),
                target: Sequence[float] = (0.0, 0.0, 0.15)) -> MeshcatVisualizer:
    """Illustration geometry and ground-reaction-force arrows (green) in Meshcat,
    with the camera at ``camera`` looking at ``target`` (world, m)."""
    meshcat.SetCameraPose(np.asarray(camera, dtype=float), np.asarray(target, dtype=float))
    meshcat.SetProperty("/Grid", "visible", False)  # the ground is drawn instead
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 64)
    )
    ContactVisualizer.AddToBuilder(
        builder, plant, meshcat,
        ContactVisualizerParams(publish_period=1 / 64, newtons_per_meter=60.0, radius=0.004,
                                force_threshold=0.5),
    )
    return visualizer


def effort_limits(plant: MultibodyPlant, model: ModelInstanceIndex) -> np.ndarray:
    return np.array([plant.get_joint_actuator(i).effort_limit()
                     for i in plant.GetJointActuatorIndices(model)])


def add_logger(builder: DiagramBuilder, port, period: float, name: str) -> VectorLogSink:
    """A periodic VectorLogSink on ``port``."""
    logger = LogVectorOutput(port, builder, publish_period=period)
    logger.set_name(name)
    return logger


def motor_limits(plant: MultibodyPlant, model: ModelInstanceIndex) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """``(tau_max, w_max)``: the actuated joints' effort limits (N m) and velocity limits
    (rad/s, the smaller of the upper and minus the lower), in actuator order, as the URDF
    gives them (Table 2.1 for Panther, R1, R2)."""
    tau, w = [], []
    for i in plant.GetJointActuatorIndices(model):
        actuator = plant.get_joint_actuator(i)
        joint = actuator.joint()
        tau.append(actuator.effort_limit())
        w.append(min(float(joint.velocity_upper_limits()[0]),
                     -float(joint.velocity_lower_limits()[0])))
    return np.array(tau), np.array(w)


def add_actuation(builder: DiagramBuilder, plant: MultibodyPlant, model: ModelInstanceIndex,
                  torques, motor: bool = True, friction: FrictionParams | None = None,
                  ) -> tuple[MotorTorqueSpeed | None, ActuatorFriction | None]:
    """Connects the commanded joint torques (the output port ``torques``, actuator order) to
    the plant's actuation of ``model`` through the plant-side actuators: the motors'
    torque-speed line (:class:`MotorTorqueSpeed`, limits from :func:`motor_limits`; if
    ``motor``), then the joints' friction (2.20) (:class:`ActuatorFriction`; with
    ``friction``).  Both read the plant's true joint state.  Returns the two systems (None
    where left out)."""
    names = [plant.get_joint_actuator(i).joint().name()
             for i in plant.GetJointActuatorIndices(model)]
    motor_system = friction_system = None
    true_joints = None
    if motor or friction is not None:
        true_joints = builder.AddNamedSystem("true_joint_state", MatrixGain(
            plant.MakeStateSelectorMatrix(joint_indices(plant, model, names))))
        builder.Connect(plant.get_state_output_port(), true_joints.get_input_port())
    if motor:
        motor_system = builder.AddNamedSystem("motor_torque_speed",
                                              MotorTorqueSpeed(*motor_limits(plant, model)))
        builder.Connect(torques, motor_system.GetInputPort("joint_torques"))
        builder.Connect(true_joints.get_output_port(), motor_system.GetInputPort("joint_state"))
        torques = motor_system.GetOutputPort("actuation")
    if friction is not None:
        friction_system = builder.AddNamedSystem("actuator_friction",
                                                 ActuatorFriction(friction, len(names)))
        builder.Connect(torques, friction_system.GetInputPort("joint_torques"))
        builder.Connect(true_joints.get_output_port(),
                        friction_system.GetInputPort("joint_state"))
        torques = friction_system.GetOutputPort("actuation")
    builder.Connect(torques, plant.get_actuation_input_port(model))
    return motor_system, friction_system
