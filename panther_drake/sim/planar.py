"""Diagrams of the planar robots R1 and R2 (boom-constrained, x-z plane) with a stand controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from panther_drake.control.joint_pd import stance_feedforward
from panther_drake.robots import biped_r2, hopper_r1, leg, loading
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlanarScenario
from panther_drake.sim.stand import add_stand_controller

GRAVITY = 9.81  # m/s^2


@dataclass
class PlanarDiagram:
    """A built R1 or R2 diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    params: hopper_r1.HopperR1Params | biped_r2.BipedR2Params
    scenario: PlanarScenario
    state_logger: VectorLogSink
    torque_logger: VectorLogSink
    meshcat: Meshcat | None
    #: Initial generalized positions, named.
    q0: dict[str, float]
    nominal_height: float
    #: After a run: ``{"t", "state", "torque"}`` arrays from the loggers.
    logs: dict | None = None

    def set_initial_state(self, context: Context) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        q = self.plant.GetPositions(plant_context, self.model)
        offset = self.plant.GetJointByName("x", self.model).position_start()
        for name, value in self.q0.items():
            q[self.plant.GetJointByName(name, self.model).position_start() - offset] = value
        self.plant.SetPositions(plant_context, self.model, q)


def _leg_pose(params, leg_length: float) -> np.ndarray:
    return leg.inverse_kinematics(np.array([0.0, -leg_length]), params.thigh_length,
                                  params.shank_length)


def make_planar_diagram(scenario: PlanarScenario | None = None,
                        meshcat: Meshcat | None = None) -> PlanarDiagram:
    """Builds R1 or R2 (``scenario.robot``) on its terrain with the joint PD stand controller.

    The stand controller tracks a cubic rise of the hip height from a crouch
    to ``scenario.stand_height`` with the weight carried by ``-J^T f`` per leg
    (R1: one leg, R2: two legs, ``f = m g / n_legs`` up).
    """
    scenario = (scenario or PlanarScenario()).validate()
    if scenario.robot == "r1":
        params = hopper_r1.HopperR1Params()
        load, actuated, legs = loading.load_hopper_r1, hopper_r1.ACTUATED_JOINTS, 1
    else:
        params = biped_r2.BipedR2Params()
        load, actuated, legs = loading.load_biped_r2, biped_r2.ACTUATED_JOINTS, 2
    if scenario.mass is not None:
        params = params.replace(total_mass=scenario.mass)
    reach = params.thigh_length + params.shank_length
    for name, length in (("crouch_leg_length", scenario.crouch_leg_length),
                         ("stand_height - foot_radius",
                          scenario.stand_height - params.foot_radius)):
        if not 0.0 < length < reach:
            raise ValueError(f"{name} = {length} m is out of the leg's reach ({reach} m)")

    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    plant_util.add_environment(plant, scenario.plant, scenario.terrain)
    model = load(plant, params)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, model)
    plant_util.check_actuator_order(plant, model, actuated)

    q_crouch = np.tile(_leg_pose(params, scenario.crouch_leg_length), legs)
    q_stand = np.tile(_leg_pose(params, scenario.stand_height - params.foot_radius), legs)
    weight = np.array([0.0, params.total_mass * GRAVITY / legs])

    def feedforward(q):
        jacobians = [leg.foot_jacobian(q[2 * i:2 * i + 2], params.thigh_length,
                                       params.shank_length) for i in range(legs)]
        return stance_feedforward(jacobians, [weight] * legs)

    controller = add_stand_controller(
        builder, plant, model, actuated, scenario.stand, scenario.duration, q_crouch, q_stand,
        feedforward(q_crouch), feedforward(q_stand), scenario.plant.motor_torque_speed)
    state_logger = plant_util.add_logger(builder, plant.get_state_output_port(model),
                                         scenario.log_period, "state_logger")
    torque_logger = plant_util.add_logger(builder, controller.GetOutputPort("joint_torques"),
                                          scenario.log_period, "torque_logger")
    if meshcat is not None:
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat, camera=(0.0, -1.2, 0.3),
                               target=(0.0, 0.0, 0.15))
    diagram = builder.Build()
    diagram.set_name(f"{scenario.robot}_{scenario.name}")

    q0 = {"x": 0.0, "z": scenario.crouch_leg_length + params.foot_radius + scenario.drop_height}
    if scenario.robot == "r2":
        q0["pitch"] = 0.0
    q0.update(zip(actuated, q_crouch, strict=True))
    return PlanarDiagram(diagram, plant, scene_graph, model, params, scenario, state_logger,
                         torque_logger, meshcat, q0, scenario.stand_height)
