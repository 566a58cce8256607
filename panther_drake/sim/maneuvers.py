"""The aperiodic maneuvers on the full MultibodyPlant: the squat jump (Section 2.6), and
the stack they share with the twist jump and the controlled tumble (Chapter 3).

::

    plant ──state, v_dot──► SensorModel ──imu──► StateEstimator ──body_state──────────┐
      ▲                         └─joint_state─► LegKinematics ──leg_kinematics──┐      │
      │ actuation        ContactObserver ──contact_detected──► ManeuverScheduler ◄───┤
    ActuatorFriction ◄─joint_torques── JointController ◄─stance_forces── force system ◄┤
                                        ▲    ▲ stance_legs       (WrenchQpController or
                     PostureController ─┘    └─ ManeuverScheduler   RfMpcController)

The controllers read only the simulated sensors (through the estimator and the encoders);
``ground_truth`` feeds them the plant's true body state instead (debugging only).  The
scheduler's ``contact_state`` tells the estimator which feet are on the ground, its
``stance_legs`` tells the joint controller which legs take stance forces (the others take
the PostureController's torques).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, System
from pydrake.systems.primitives import VectorLogSink

from panther_drake.estimation.complementary import body_state_from_plant_state
from panther_drake.reference.maneuver import ManeuverReference
from panther_drake.robots.kinematics import inverse_kinematics
from panther_drake.robots.loading import load_quadruped, panther_model, state_layout
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import ControlStackConfig
from panther_drake.systems.actuator import ActuatorFriction, MotorTorqueSpeed
from panther_drake.systems.contact_observer import ContactObserver
from panther_drake.systems.joint import JointController
from panther_drake.systems.leg_kinematics import LegKinematics
from panther_drake.systems.maneuver import ManeuverScheduler
from panther_drake.systems.posture import PostureController
from panther_drake.systems.sensors import SensorModel
from panther_drake.systems.state_estimator import GroundTruthState, StateEstimator

__all__ = ["ManeuverDiagram", "ManeuverStack", "add_maneuver_stack", "joint_angles_for",
           "make_squat_jump_diagram", "squat_jump_maneuver"]


@dataclass
class ManeuverStack:
    """Handles to the systems :func:`add_maneuver_stack` added."""

    sensors: SensorModel
    kinematics: LegKinematics
    estimator: StateEstimator
    scheduler: ManeuverScheduler
    force: System
    posture: PostureController
    observer: ContactObserver
    joint_controller: JointController
    friction: ActuatorFriction | None
    ground_truth: GroundTruthState | None
    #: The motors' torque-speed line on the plant side (None: switched off).
    motor: MotorTorqueSpeed | None = None


def add_maneuver_stack(builder: DiagramBuilder, plant: MultibodyPlant,
                       instance: ModelInstanceIndex, robot: QuadrupedModel,
                       config: ControlStackConfig, scheduler: ManeuverScheduler,
                       force: System, posture: PostureController,
                       ground_truth: bool = False, centroidal: bool = False,
                       motor: bool = True) -> ManeuverStack:
    """Adds the sensors, leg kinematics, estimator, contact observer, joint controller and
    the plant's joint friction around ``plant`` (finalized), adds ``scheduler``, the stance
    force system ``force`` (a :class:`~panther_drake.systems.wrench_qp.
    WrenchQpController`, fed the scheduler's ``wrench_reference``, or an
    :class:`~panther_drake.systems.rf_mpc.RfMpcController`, fed its ``reference`` and
    ``contact_schedule``) and ``posture``, and wires them (module docstring).  With
    ``centroidal`` the force system reads the body state with the centroidal rate
    (:class:`~panther_drake.systems.centroidal.CentroidalBodyState`).

    Raises:
        ValueError: a bad configuration, or a force system with neither input.
    """
    config.validate()
    plant_util.check_actuator_order(plant, instance, robot.joint_names)
    layout = state_layout(plant, instance, robot.joint_names, robot.description.base_link)
    sensors = builder.AddNamedSystem("sensors", SensorModel(layout, config.sensors))
    kinematics = builder.AddNamedSystem("leg_kinematics", LegKinematics(robot))
    estimator = builder.AddNamedSystem("state_estimator",
                                       StateEstimator(robot, config.estimator))
    observer = builder.AddNamedSystem("contact_observer", ContactObserver(
        robot, config.observer, config.low_level_rate))
    joint = builder.AddNamedSystem("joint_controller", JointController(robot, config.joint))
    builder.AddNamedSystem("maneuver_scheduler", scheduler)
    builder.AddNamedSystem("stance_force_controller", force)
    builder.AddNamedSystem("posture_controller", posture)

    plant_state = plant.get_state_output_port(instance)
    builder.Connect(plant_state, sensors.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(instance),
                    sensors.GetInputPort("generalized_acceleration"))
    builder.Connect(sensors.GetOutputPort("imu"), estimator.GetInputPort("imu"))
    joint_state = sensors.GetOutputPort("joint_state")
    for system in (kinematics, scheduler, posture, observer, joint):
        builder.Connect(joint_state, system.GetInputPort("joint_state"))
    leg_kin = kinematics.GetOutputPort("leg_kinematics")
    for system in (estimator, scheduler, posture, joint):
        builder.Connect(leg_kin, system.GetInputPort("leg_kinematics"))
    truth = None
    body_state = estimator.GetOutputPort("body_state")
    if ground_truth:
        truth = builder.AddNamedSystem("ground_truth", GroundTruthState(layout))
        builder.Connect(plant_state, truth.GetInputPort("plant_state"))
        body_state = truth.GetOutputPort("body_state")
    for system in (scheduler, joint):
        builder.Connect(body_state, system.GetInputPort("body_state"))
    if centroidal:
        from panther_drake.systems.centroidal import CentroidalBodyState

        rate = builder.AddNamedSystem("centroidal_rate", CentroidalBodyState(robot))
        builder.Connect(body_state, rate.GetInputPort("body_state"))
        builder.Connect(joint_state, rate.GetInputPort("joint_state"))
        builder.Connect(rate.GetOutputPort("body_state"), force.GetInputPort("body_state"))
    else:
        builder.Connect(body_state, force.GetInputPort("body_state"))
    builder.Connect(scheduler.GetOutputPort("contact_state"),
                    estimator.GetInputPort("contact_state"))
    stance = scheduler.GetOutputPort("stance_legs")
    builder.Connect(stance, joint.GetInputPort("contact_state"))
    builder.Connect(observer.GetOutputPort("contact_detected"),
                    scheduler.GetInputPort("contact_detected"))
    builder.Connect(scheduler.GetOutputPort("posture_start"),
                    posture.GetInputPort("posture_start"))
    if force.HasInputPort("wrench_reference"):
        builder.Connect(scheduler.GetOutputPort("wrench_reference"),
                        force.GetInputPort("wrench_reference"))
        builder.Connect(leg_kin, force.GetInputPort("leg_kinematics"))
        builder.Connect(joint_state, force.GetInputPort("joint_state"))
        builder.Connect(stance, force.GetInputPort("contact_state"))
    elif force.HasInputPort("reference") and force.HasInputPort("contact_schedule"):
        builder.Connect(scheduler.GetOutputPort("reference"), force.GetInputPort("reference"))
        builder.Connect(scheduler.GetOutputPort("contact_schedule"),
                        force.GetInputPort("contact_schedule"))
    else:
        raise ValueError("the stance force system needs a 'wrench_reference' input (QP) or "
                         "'reference' and 'contact_schedule' inputs (MPC)")
    builder.Connect(force.GetOutputPort("stance_forces"), joint.GetInputPort("stance_forces"))
    builder.Connect(posture.GetOutputPort("swing_torques"),
                    joint.GetInputPort("swing_torques"))
    torques = joint.GetOutputPort("joint_torques")
    builder.Connect(torques, observer.GetInputPort("joint_torques"))
    motor_system, friction = plant_util.add_actuation(
        builder, plant, instance, torques, motor,
        config.friction() if config.plant_friction else None)
    return ManeuverStack(sensors, kinematics, estimator, scheduler, force, posture, observer,
                         joint, friction, truth, motor_system)


def joint_angles_for(robot: QuadrupedModel, p_BF: np.ndarray, q_guess: np.ndarray | None = None
                     ) -> np.ndarray:
    """The joint angles (12) putting the feet at ``p_BF`` ((4, 3), B, m), knees bent
    backward (from the nominal stance's angles unless ``q_guess``).

    Raises:
        ValueError: a foot out of reach.
    """
    q0 = robot.nominal_joint_angles if q_guess is None else np.asarray(q_guess, float)
    return np.concatenate([inverse_kinematics(robot.legs, i, np.asarray(p_BF[i], float),
                                              q0[3 * i: 3 * i + 3]) for i in range(4)])


@dataclass
class ManeuverDiagram:
    """A built maneuver diagram and what a run needs.

    Attributes:
        X_WB0, q0: the robot's start: base pose and joint angles.
        loggers: by name: ``state`` (the robot's plant state), ``torque`` (12),
            ``estimate`` (18), ``forces`` (12, the stance force system's), ``stance`` and
            ``contact`` (the scheduler's, 4 each), ``detected`` (4), ``phase`` (the
            maneuver state, 4), ``wrench_reference`` (25), ``status`` (5) and, with the
            QP, ``desired_wrench`` (6).
    """

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    robot: QuadrupedModel
    scenario: object
    stack: ManeuverStack
    maneuver: ManeuverReference
    X_WB0: RigidTransform
    q0: np.ndarray
    loggers: dict[str, VectorLogSink]
    meshcat: Meshcat | None
    nominal_height: float
    extras: dict = field(default_factory=dict)
    logs: dict | None = None
    last_context: Context | None = None

    def set_initial_state(self, context: Context) -> None:
        """The robot at its start pose, at rest, its feet on the ground; the estimator
        starts from that pose (as after standing there)."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        base = self.plant.GetBodyByName(self.robot.description.base_link, self.model)
        self.plant.SetFreeBodyPose(plant_context, base, self.X_WB0)
        for name, q in zip(self.robot.joint_names, self.q0, strict=True):
            self.plant.GetJointByName(name, self.model).set_angle(plant_context, q)
        q = self.X_WB0.rotation().ToQuaternion()
        x18 = body_state_from_plant_state(
            np.r_[q.w(), q.x(), q.y(), q.z(), self.X_WB0.translation()], np.zeros(6))
        est = self.stack.estimator
        est.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector(
            x18)


def add_loggers(builder: DiagramBuilder, plant: MultibodyPlant, instance: ModelInstanceIndex,
                stack: ManeuverStack, period: float) -> dict[str, VectorLogSink]:
    """The loggers of :class:`ManeuverDiagram` at ``period`` (s)."""
    log = plant_util.add_logger
    s = stack
    loggers = {
        "state": log(builder, plant.get_state_output_port(instance), period, "state_log"),
        "torque": log(builder, s.joint_controller.GetOutputPort("joint_torques"), period,
                      "torque_log"),
        "estimate": log(builder, s.estimator.GetOutputPort("body_state"), period,
                        "estimate_log"),
        "forces": log(builder, s.force.GetOutputPort("stance_forces"), period, "force_log"),
        "stance": log(builder, s.scheduler.GetOutputPort("stance_legs"), period,
                      "stance_log"),
        "contact": log(builder, s.scheduler.GetOutputPort("contact_state"), period,
                       "contact_log"),
        "detected": log(builder, s.observer.GetOutputPort("contact_detected"), period,
                        "detected_log"),
        "phase": log(builder, s.scheduler.GetOutputPort("maneuver_state"), period,
                     "phase_log"),
        "wrench_reference": log(builder, s.scheduler.GetOutputPort("wrench_reference"),
                                period, "wrench_reference_log"),
        "status": log(builder, s.force.GetOutputPort("status"), period, "status_log"),
    }
    if s.force.HasOutputPort("desired_wrench"):
        loggers["desired_wrench"] = log(builder, s.force.GetOutputPort("desired_wrench"),
                                        period, "desired_wrench_log")
    return loggers


def add_visualization(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph,
                      meshcat: Meshcat, robot: QuadrupedModel, stack: ManeuverStack,
                      camera: np.ndarray, target: np.ndarray) -> None:
    """The robot, its GRF arrows and the reference ghost (the scheduler's reference) in
    ``meshcat``."""
    from panther_drake.systems.ghost import ReferenceGhost

    plant_util.add_meshcat(builder, plant, scene_graph, meshcat, camera=camera, target=target)
    ghost = builder.AddNamedSystem("reference_ghost", ReferenceGhost(
        meshcat, stack.scheduler.horizon, tuple(robot.body_size)))
    builder.Connect(stack.scheduler.GetOutputPort("reference"), ghost.get_input_port())


# ---------------------------------------------------------------------------------------
# The squat jump (Section 2.6)
# ---------------------------------------------------------------------------------------


def squat_jump_maneuver(robot: QuadrupedModel, scenario) -> tuple[ManeuverReference, object,
                                                                 np.ndarray, np.ndarray]:
    """The squat jump's plan and maneuver for ``scenario`` (a
    :class:`~panther_drake.sim.scenario.SquatJumpScenario`): ``(maneuver, plan, crouch
    feet in B (4, 3), landing posture feet in B (4, 3))``.

    Raises:
        JumpOptimizationError: the TO did not converge.
    """
    from panther_drake.reference.squat_jump import (
        maneuver_from_plan,
        optimize_squat_jump,
        squat_jump_setup,
    )

    jump = scenario.jump
    setup = squat_jump_setup(robot, crouch_height=jump.crouch_height, apex=jump.apex_height,
                             torque_fraction=jump.torque_fraction,
                             speed_fraction=jump.speed_fraction)
    plan = optimize_squat_jump(setup, "target", solver=jump.solver)
    hips = robot.hip_positions_B
    crouch = hips - np.array([0.0, 0.0, setup.leg_length(jump.crouch_height)])
    landing = hips - np.array([0.0, 0.0, jump.landing_leg_length])
    feet_W = crouch + np.array([0.0, 0.0, jump.crouch_height])
    landing_height = jump.landing_leg_length + robot.foot_radius - float(np.mean(hips[:, 2]))
    maneuver = maneuver_from_plan(plan, np.zeros(2), 0.0, feet_W, landing_height,
                                  float(np.mean(robot.knee_rotor_inertia)))
    return maneuver, plan, crouch, landing


def make_squat_jump_diagram(scenario=None, meshcat: Meshcat | None = None,
                            robot: QuadrupedModel | None = None) -> ManeuverDiagram:
    """Panther's squat jump (Section 2.6) on the full plant: the crouch held by the QP
    wrench controller, the jumping phase (QP + the TO's feed-forward), the aerial phase
    (the swing-leg law to the landing posture) and the landing (the QP with the landing
    gains), the touchdown from the contact observer.

    Raises:
        ScenarioError: bad scenario values.
        JumpOptimizationError: the TO did not converge.
    """
    from panther_drake.sim.scenario import SquatJumpScenario
    from panther_drake.systems.wrench_qp import WrenchQpController

    scenario = (scenario or SquatJumpScenario()).validate()
    robot = robot or panther_model()
    maneuver, plan, crouch_B, landing_B = squat_jump_maneuver(robot, scenario)
    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    plant_util.add_environment(plant, scenario.plant, [])
    instance = load_quadruped(plant, robot.description)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, instance)
    scheduler = ManeuverScheduler(robot, maneuver, scenario.t_start, horizon=1,
                                  dt_pred=0.01, landing_stance=True,
                                  config=scenario.scheduler)
    force = WrenchQpController(robot, scenario.qp, scenario.stack.joint)
    posture = PostureController(robot, target_B=landing_B, config=scenario.posture)
    stack = add_maneuver_stack(builder, plant, instance, robot, scenario.stack, scheduler,
                               force, posture, scenario.ground_truth,
                               motor=scenario.plant.motor_torque_speed)
    loggers = add_loggers(builder, plant, instance, stack, scenario.log_period)
    if meshcat is not None:
        add_visualization(builder, plant, scene_graph, meshcat, robot, stack,
                          camera=np.array([1.2, -1.6, 0.6]), target=np.array([0.0, 0.0, 0.35]))
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_{scenario.name}")
    q0 = joint_angles_for(robot, crouch_B)
    X_WB0 = RigidTransform(RotationMatrix(), [0.0, 0.0, scenario.jump.crouch_height + 0.001])
    return ManeuverDiagram(diagram=diagram, plant=plant, scene_graph=scene_graph,
                           model=instance, robot=robot, scenario=scenario, stack=stack,
                           maneuver=maneuver, X_WB0=X_WB0, q0=q0, loggers=loggers,
                           meshcat=meshcat, nominal_height=robot.nominal_height,
                           extras={"plan": plan, "landing_B": landing_B})


def squat_jump_feasibility(robot: QuadrupedModel, scenario) -> dict:
    """What Table 2.1's knee limits allow (the ``max`` TO of
    :mod:`panther_drake.reference.squat_jump`): the highest CoM apex from the scenario's
    crouch at the scenario's fractions of the limits and at the full limits, and the foot
    clearance those give with the legs in the landing posture (the CoM apex less the
    landing posture's height).  The thesis' 0.7 m as a foot clearance would need the CoM
    at ``0.7 +`` that height."""
    from panther_drake.reference.squat_jump import optimize_squat_jump, squat_jump_setup

    jump = scenario.jump
    posture_height = jump.landing_leg_length + robot.foot_radius - float(
        np.mean(robot.hip_positions_B[:, 2]))
    out = {"landing_posture_com_height_m": posture_height}
    for label, tf, sf in (("scenario_limits", jump.torque_fraction, jump.speed_fraction),
                          ("table_2_1_limits", 1.0, 1.0)):
        setup = squat_jump_setup(robot, crouch_height=jump.crouch_height,
                                 apex=jump.apex_height, torque_fraction=tf, speed_fraction=sf)
        plan = optimize_squat_jump(setup, "max", solver=jump.solver)
        out[f"max_apex_{label}_m"] = plan.apex_height
        out[f"max_takeoff_speed_{label}_mps"] = plan.takeoff_speed
        out[f"max_clearance_{label}_m"] = plan.apex_height - posture_height
    out["com_apex_for_0.7_m_clearance_m"] = 0.7 + posture_height
    return out


# ---------------------------------------------------------------------------------------
# The controlled tumble (Section 3.5.4)
# ---------------------------------------------------------------------------------------


def inverted_posture(robot: QuadrupedModel) -> np.ndarray:
    """Joint angles (12) of the upside-down landing posture: each leg's nominal stance
    turned over at the hip by pi (the hip rotates 360 deg, Section 2.1.3), the feet above
    the body in B, below it in the world once the body has flipped."""
    q = np.asarray(robot.nominal_joint_angles, dtype=float).copy()
    q[1::3] += np.pi
    return q


def stage_box(robot: QuadrupedModel, stage_height: float, front_x: float):
    """The stage under the front feet (a :class:`~panther_drake.planning.terrain.
    TerrainBox`; ``None`` for a zero height): 0.3 m deep from 5 cm behind the front feet
    (at ``front_x``), as wide as 0.5 m (chosen)."""
    from panther_drake.planning.terrain import TerrainBox

    if stage_height <= 0.0:
        return None
    return TerrainBox(name="stage", size=[0.3, 0.5, float(stage_height)],
                      position=[float(front_x) - 0.05 + 0.15, 0.0, stage_height / 2.0],
                      rpy=[0.0, 0.0, 0.0], mu=0.8)


def tumble_plan(robot: QuadrupedModel, scenario):
    """The tumble's TO for a :class:`~panther_drake.sim.scenario.BackflipScenario` (the
    reference's stage, not the plant's: the perturbed case keeps the 80 mm reference).

    Raises:
        TumbleOptimizationError: the TO did not converge.
    """
    from panther_drake.reference.tumble import optimize_tumble, tumble_setup

    cfg = scenario.tumble
    setup = tumble_setup(robot, stage_height=cfg.stage_height,
                         landing_height=cfg.landing_height, over_rotation=cfg.over_rotation)
    return optimize_tumble(setup, solver=cfg.solver)


def make_backflip_diagram(scenario=None, meshcat: Meshcat | None = None,
                          robot: QuadrupedModel | None = None) -> ManeuverDiagram:
    """Panther's controlled tumble (Section 3.5.4, Figs. 3.14-3.16) on the full plant: the
    front feet on the stage, the RF-MPC (Table B.2, Exp. Backflip) tracking the tumble TO's
    reference through the four-foot and the hind-foot stance, then a joint impedance to the
    upside-down posture through the flight and the landing.  ``scenario.controller``
    ``"ea-mpc"`` runs the Euler-angle MPC on the same reference instead.

    Raises:
        ScenarioError: bad scenario values.
        TumbleOptimizationError: the TO did not converge.
    """
    from panther_drake.reference.tumble import start_pose, tumble_maneuver, tumble_setup
    from panther_drake.sim.scenario import BackflipScenario
    from panther_drake.sim.terrain import add_terrain_boxes
    from panther_drake.systems.maneuver_mpc import EaMpcController
    from panther_drake.systems.rf_mpc import RfMpcController

    scenario = (scenario or BackflipScenario()).validate()
    robot = robot or panther_model()
    plan = tumble_plan(robot, scenario)
    maneuver = tumble_maneuver(plan, robot.hip_positions_B[:, 1])
    # The plant's start: on the scenario's stage (the perturbed case: higher than the
    # reference's).
    actual = tumble_setup(robot, stage_height=scenario.stage_height,
                          landing_height=scenario.tumble.landing_height)
    q0_2d, feet_2d = start_pose(actual)
    c, s = np.cos(q0_2d[2]), np.sin(q0_2d[2])
    R0 = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    p0 = np.array([q0_2d[0], 0.0, q0_2d[1]])
    feet_W = np.array([[feet_2d[pair][0], robot.hip_positions_B[leg, 1], feet_2d[pair][1]]
                       for leg, pair in enumerate((0, 0, 1, 1))])
    q0 = joint_angles_for(robot, (feet_W - p0) @ R0)
    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    plant_util.add_environment(plant, scenario.plant, [])
    box = stage_box(robot, scenario.stage_height, feet_2d[0][0])
    if box is not None:
        add_terrain_boxes(plant, [box])
    instance = load_quadruped(plant, robot.description)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, instance)
    cls = EaMpcController if scenario.controller == "ea-mpc" else RfMpcController
    force = cls(robot, scenario.mpc)
    scheduler = ManeuverScheduler(robot, maneuver, scenario.t_start, horizon=force.horizon,
                                  dt_pred=force.mpc.config.dt, landing_stance=False,
                                  config=scenario.scheduler)
    posture = PostureController(robot, target_q=inverted_posture(robot),
                                config=scenario.posture)
    stack = add_maneuver_stack(builder, plant, instance, robot, scenario.stack, scheduler,
                               force, posture, scenario.ground_truth, scenario.centroidal,
                               scenario.plant.motor_torque_speed)
    loggers = add_loggers(builder, plant, instance, stack, scenario.log_period)
    loggers["reference"] = plant_util.add_logger(
        builder, force.GetOutputPort("reference_state"), scenario.log_period, "reference_log")
    if meshcat is not None:
        from pydrake.visualization import AddFrameTriadIllustration

        AddFrameTriadIllustration(scene_graph=scene_graph, plant=plant,
                                  body=plant.GetBodyByName(robot.description.base_link,
                                                           instance),
                                  length=0.15, radius=0.004)
        add_visualization(builder, plant, scene_graph, meshcat, robot, stack,
                          camera=np.array([0.3, -1.4, 0.5]), target=np.array([0.0, 0.0, 0.25]))
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_{scenario.name}")
    return ManeuverDiagram(diagram=diagram, plant=plant, scene_graph=scene_graph,
                           model=instance, robot=robot, scenario=scenario, stack=stack,
                           maneuver=maneuver, X_WB0=RigidTransform(RotationMatrix(R0),
                                                                  p0 + np.array([0.0, 0.0, 0.001])),
                           q0=q0, loggers=loggers, meshcat=meshcat,
                           nominal_height=robot.nominal_height,
                           extras={"plan": plan, "stage": box})


# ---------------------------------------------------------------------------------------
# The twist jump off a slope (Section 3.3.3)
# ---------------------------------------------------------------------------------------


def twist_jump_setup_for(robot: QuadrupedModel, slope_deg: float):
    """The twist jump's :class:`~panther_drake.reference.twist_jump.TwistJumpSetup` for
    ``robot`` on a ``slope_deg`` slope: its hips, shortest thigh + shank and nominal CoM
    height (the SRB studies' setup, so the cached TO is shared)."""
    from panther_drake.reference.twist_jump import TwistJumpSetup

    return TwistJumpSetup(
        hips_B=tuple(tuple(float(c) for c in h) for h in robot.hip_positions_B),
        leg_reach=float(np.min(robot.thigh_lengths + robot.shank_lengths)),
        height=float(robot.nominal_height), slope_deg=float(slope_deg))


def twist_jump_plan(robot: QuadrupedModel, scenario):
    """The twist jump's TO on the reference's slope (45 deg, Section 3.3.3) for a
    :class:`~panther_drake.sim.scenario.TwistJumpScenario` (cached on disk).

    Raises:
        TrajectoryOptimizationError: the TO did not converge.
    """
    from panther_drake.dynamics.srb import SrbParams
    from panther_drake.errors import TrajectoryOptimizationError
    from panther_drake.reference.twist_jump import optimize_twist_jump

    setup = twist_jump_setup_for(robot, scenario.reference_slope_deg)
    plan = optimize_twist_jump(setup, SrbParams.from_model(robot), solver=scenario.solver)
    if not plan.success:
        raise TrajectoryOptimizationError(
            f"twist-jump TO ({scenario.solver}) did not converge: {plan.status} (slope "
            f"{scenario.reference_slope_deg:g} deg, max violation {plan.max_violation:.2g})")
    return plan, setup


def twist_jump_maneuver(plan, setup, actual) -> ManeuverReference:
    """The twist jump as a :class:`~panther_drake.reference.maneuver.ManeuverReference`:
    the TO's 1 ms reference (``plan.reference``), its phases (four feet, then the hind
    feet, Section 3.3.3), the feet of ``setup``'s start and the contact frames of the
    ``actual`` slope under every foot."""
    ref = plan.reference
    _, feet, _ = setup.initial_state()
    return ManeuverReference(
        name="twist-jump", dt=float(ref.t[1] - ref.t[0]), X=ref.X, U=ref.U,
        phase_end=np.array([setup.t_four, setup.t_four + setup.t_hind]),
        phase_contact=np.array([[1.0, 1, 1, 1], [0, 0, 1, 1]]),
        flight_time=setup.t_flight, feet_W=feet, frames=np.tile(actual.frame, (4, 1, 1)),
        source=plan.solver)


def slope_box(setup, foot_radius: float, mu: float):
    """The slope of ``setup`` as a :class:`~panther_drake.planning.terrain.TerrainBox`:
    its top face ``foot_radius`` below the plane of the feet's centres (through the world
    origin, normal ``setup.frame[2]``), from 0.1 m below the origin to 1 m up the slope,
    1 m wide, 0.1 m thick."""
    from panther_drake.planning.terrain import TerrainBox

    F = setup.frame
    top = 0.45 * F[0] - foot_radius * F[2]
    center = top - 0.05 * F[2]
    return TerrainBox(name="slope", size=[1.1, 1.0, 0.1], position=center.tolist(),
                      rpy=[0.0, -setup.angle, 0.0], mu=float(mu))


def make_twist_jump_diagram(scenario=None, meshcat: Meshcat | None = None,
                            robot: QuadrupedModel | None = None) -> ManeuverDiagram:
    """Panther's twist jump off a slope (Section 3.3.3, Fig. 3.5) on the full plant: the
    robot at rest on the plant's slope (``scenario.slope_deg``; the body parallel to it),
    the RF-MPC (Table B.1, Acro. Mnvr.) tracking the 45 deg TO's reference through the
    four-foot and the hind-foot stance with the slope's friction pyramids, a joint
    impedance to the upright stance posture for flight and landing.

    Raises:
        ScenarioError: bad scenario values.
        TrajectoryOptimizationError: the TO did not converge.
    """
    from panther_drake.sim.scenario import TwistJumpScenario
    from panther_drake.sim.terrain import add_terrain_boxes
    from panther_drake.systems.maneuver_mpc import EaMpcController
    from panther_drake.systems.rf_mpc import RfMpcController

    scenario = (scenario or TwistJumpScenario()).validate()
    robot = robot or panther_model()
    plan, setup = twist_jump_plan(robot, scenario)
    actual = twist_jump_setup_for(robot, scenario.slope_deg)
    maneuver = twist_jump_maneuver(plan, setup, actual)
    x0, feet_W, R0 = actual.initial_state()
    p0 = x0[0:3]
    q0 = joint_angles_for(robot, (feet_W - p0) @ R0)
    builder = DiagramBuilder()
    plant, scene_graph = plant_util.add_plant(builder, scenario.plant)
    plant_util.add_environment(plant, scenario.plant, [])
    box = slope_box(actual, robot.foot_radius, scenario.slope_mu)
    add_terrain_boxes(plant, [box])
    instance = load_quadruped(plant, robot.description)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, instance)
    cls = EaMpcController if scenario.controller == "ea-mpc" else RfMpcController
    force = cls(robot, scenario.mpc, contact_frames=np.tile(actual.frame, (4, 1, 1)))
    scheduler = ManeuverScheduler(robot, maneuver, scenario.t_start, horizon=force.horizon,
                                  dt_pred=force.mpc.config.dt, landing_stance=False,
                                  config=scenario.scheduler)
    posture = PostureController(robot, target_q=np.asarray(robot.nominal_joint_angles),
                                config=scenario.posture)
    stack = add_maneuver_stack(builder, plant, instance, robot, scenario.stack, scheduler,
                               force, posture, scenario.ground_truth, scenario.centroidal,
                               scenario.plant.motor_torque_speed)
    loggers = add_loggers(builder, plant, instance, stack, scenario.log_period)
    if meshcat is not None:
        add_visualization(builder, plant, scene_graph, meshcat, robot, stack,
                          camera=np.array([0.4, -1.8, 0.8]), target=np.array([0.0, 0.0, 0.3]))
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_{scenario.name}")
    n = actual.frame[2]
    return ManeuverDiagram(diagram=diagram, plant=plant, scene_graph=scene_graph,
                           model=instance, robot=robot, scenario=scenario, stack=stack,
                           maneuver=maneuver,
                           X_WB0=RigidTransform(RotationMatrix(R0), p0 + 0.001 * n),
                           q0=q0, loggers=loggers, meshcat=meshcat,
                           nominal_height=robot.nominal_height,
                           extras={"plan": plan, "slope": box, "setup": setup})
