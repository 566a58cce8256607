"""Executing a :class:`~panther_drake.planning.plan.JumpPlan` on R1's Drake plant (Fig. 4.6).

:func:`execute_plan` runs the plans of both planners, the MICP of Chapter 4 and the hybrid
planner of Chapter 5: any consistent plan (stance feet on the terrain's segments, flights
ballistic) can be run.  :func:`record_plan_motion` plays a plan back kinematically (no
physics) on the same plant and terrain.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from panther_drake.control.r1_jump import R1JumpControllerConfig, swing_target
from panther_drake.planning.plan import JumpPlan
from panther_drake.planning.terrain import Terrain
from panther_drake.robots import hopper_r1, loading
from panther_drake.robots.hopper_r1 import HopperR1Params, system_com
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlantConfig
from panther_drake.systems.r1_jump import R1JumpController
from panther_drake.viz.meshcat_scene import quiet_meshcat
from panther_drake.viz.planning_meshcat import draw_terrain, save_recording, terrain_camera


def execute_plan(plan: JumpPlan, terrain: Terrain, params: HopperR1Params | None = None,
                 meshcat=None, record: str | Path | None = None,
                 controller: R1JumpControllerConfig | None = None,
                 settle_time: float = 0.5, motor: bool = True) -> dict:
    """Simulates R1 (MultibodyPlant, SAP, 1 ms) executing ``plan`` on ``terrain``.

    The robot starts at the plan's first touchdown state (position and velocity; legs by IK
    to the first foothold; the foot sphere's centre ``foot_radius`` above the surface, so
    every CoM is offset by ``foot_radius`` up), and runs for ``plan.duration +
    settle_time`` seconds with :class:`R1JumpController`.  Params default to
    ``HopperR1Params(total_mass=plan.mass)``.

    Returns metrics (SI units): ``com_rms_deviation_m`` / ``com_max_deviation_m`` (simulated
    whole-robot CoM, legs included, minus planned CoM, same absolute time, over the plan's
    duration), ``final_com``,
    ``reached_goal`` (the final CoM, offset removed, in ``terrain.goal``), ``fell``,
    ``max_abs_torque`` vs ``torque_limit``, ``saturated_fraction`` (of the commands),
    ``max_joint_speed_rad_s`` (hip and knee, the whole run) vs ``speed_limit_rad_s`` and
    ``within_speed_limit`` (and ``peak_joint_speed_time_s``), ``touchdown_times`` (by
    the contact observer) vs ``planned_touchdown_times``, ``stances_reached``, ``wall_time_s``,
    and the arrays ``times`` (K,), ``com`` (K, 2) (simulated whole-robot CoM) and
    ``com_plan`` (planned CoM + offset, over the plan's duration) for plots (drop them
    before writing JSON).
    With ``record`` (and a Meshcat, created if None) writes an HTML recording.  ``motor``:
    the motors' torque-speed line between the controller and the plant
    (:func:`~panther_drake.sim.plant.add_actuation`; False: the full torque at any speed).
    """
    if not plan.stances:
        raise ValueError("execute_plan: the plan has no stance")
    p = params or HopperR1Params(total_mass=plan.mass)
    if abs(p.total_mass - plan.mass) > 1e-9:
        raise ValueError(f"execute_plan: params mass {p.total_mass} differs from the plan's "
                         f"{plan.mass} kg")
    normals, mus = [], []
    for j, s in enumerate(plan.stances):
        i = terrain.segment_index(float(s.foot[0]))
        if i is None:
            raise ValueError(f"execute_plan: stance {j} foothold {s.foot} is over no segment")
        normals.append(terrain.segments[i].normal)
        mus.append(terrain.segments[i].mu)
    if record is not None and meshcat is None:
        meshcat = quiet_meshcat()
    cfg = controller or R1JumpControllerConfig(com_offset=p.foot_radius)

    builder = DiagramBuilder()
    plant, scene_graph, model = _r1_on_terrain(builder, terrain, p)
    ctrl = builder.AddNamedSystem("r1_jump_controller",
                                  R1JumpController(plan, p, normals, mus, cfg))
    builder.Connect(plant.get_state_output_port(model), ctrl.GetInputPort("state"))
    plant_util.add_actuation(builder, plant, model, ctrl.GetOutputPort("joint_torques"), motor)
    log = plant_util.add_logger(builder, plant.get_state_output_port(model), 2e-3, "state_log")
    tau_log = plant_util.add_logger(builder, ctrl.GetOutputPort("joint_torques"), 2e-3,
                                    "torque_log")
    phase_log = plant_util.add_logger(builder, ctrl.GetOutputPort("phase"), 2e-3, "phase_log")
    if meshcat is not None:
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat,
                               *terrain_camera(terrain))
        draw_terrain(meshcat, terrain)
    diagram = builder.Build()

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    s0 = plan.stances[0]
    com0 = s0.com_touchdown + np.array([0.0, p.foot_radius])
    qj = hopper_r1.inverse_kinematics(s0.foot + np.array([0.0, p.foot_radius]) - com0, p)
    idx = loading.position_indices(plant, model, hopper_r1.JOINT_NAMES)
    q = np.zeros(plant.num_positions())
    q[idx] = [com0[0], com0[1], qj[0], qj[1]]
    plant.SetPositions(pctx, q)
    # The first touchdown velocity (zero for the MICP's start at rest): the foot stays put,
    # so the joints move with J qdot = -v (foot relative to the hip).
    v = np.zeros(plant.num_velocities())
    J0 = hopper_r1.foot_jacobian(qj, p)
    if abs(np.linalg.det(J0)) > 1e-9:
        v[idx] = [*s0.vel_touchdown, *np.linalg.solve(J0, -s0.vel_touchdown)]
    plant.SetVelocities(pctx, v)
    if meshcat is not None and record is not None:
        meshcat.StartRecording(frames_per_second=64.0)
    t0 = time.perf_counter()
    duration = plan.duration + settle_time
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - t0
    if meshcat is not None and record is not None:
        save_recording(meshcat, record)

    data = log.FindLog(ctx)
    times, X = data.sample_times(), data.data().T
    nq = plant.num_positions()
    vidx = np.concatenate([idx, nq + idx])
    com = np.array([system_com(xk[vidx], p)[0] for xk in X])  # whole-robot CoM
    taus = tau_log.FindLog(ctx).data().T
    phases = phase_log.FindLog(ctx).data().T
    in_plan = times <= plan.duration
    ref = np.array([plan.com_state(t)[0] for t in times[in_plan]]) + np.array([0, p.foot_radius])
    dev = np.linalg.norm(com[in_plan] - ref, axis=1)
    td = ctrl.GetOutputPort("touchdown_times").Eval(ctrl.GetMyContextFromRoot(ctx))
    final = com[-1] - np.array([0.0, p.foot_radius])
    z_ground = terrain.height(final[0])
    fell = bool(not np.all(np.isfinite(X)) or (np.isfinite(z_ground[0])
                                                and final[1] - z_ground[0] < 0.05))
    joint_speed = np.max(np.abs(X[:, nq + idx[2:]]), axis=1)
    speed = float(joint_speed.max())
    return {
        "com_rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
        "com_max_deviation_m": float(dev.max()),
        "final_com": final.tolist(),
        "reached_goal": bool(terrain.in_goal(final, tol=1e-3)),
        "fell": fell,
        "max_abs_torque": float(np.max(np.abs(taus))),
        "torque_limit": p.torque_limit,
        "saturated_fraction": float(np.mean(np.any(np.abs(taus) >= p.torque_limit - 1e-9,
                                                   axis=1))),
        "max_joint_speed_rad_s": speed,
        "speed_limit_rad_s": p.speed_limit,
        "within_speed_limit": bool(speed <= p.speed_limit),
        "peak_joint_speed_time_s": float(times[int(np.argmax(joint_speed))]),
        "motor_torque_speed": bool(motor),
        "touchdown_times": [None if not np.isfinite(t) else float(t) for t in td[1:]],
        "planned_touchdown_times": [s.t_touchdown for s in plan.stances[1:]],
        "stances_reached": int(phases[:, 0].max()) + 1,
        "n_stances": len(plan.stances),
        "simulated_time_s": duration,
        "wall_time_s": wall,
        "times": times,
        "com": com,
        "com_plan": ref,
    }


def _r1_on_terrain(builder: DiagramBuilder, terrain: Terrain, p: HopperR1Params):
    """R1 on a finalized discrete plant with ``terrain`` (no flat ground) in ``builder``;
    returns ``(plant, scene_graph, model)``."""
    pc = PlantConfig(ground=False)
    plant, scene_graph = plant_util.add_plant(builder, pc)
    plant_util.add_environment(plant, pc, terrain.to_boxes())
    model = loading.load_hopper_r1(plant, p)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, model)
    return plant, scene_graph, model


def plan_pose(plan: JumpPlan, t: float, params: HopperR1Params,
              swing_clearance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Kinematic pose of R1 following ``plan`` at time ``t`` (s): hip position (world, m;
    the plan's point mass, Table 4.1) and ``[q_hip, q_knee]`` (rad) by IK.

    In stance the foot stays on the planned foothold; in flight it follows the
    controller's retracting minimum-jerk swing (:func:`~panther_drake.control.r1_jump.
    swing_target`; ``swing_clearance`` in m, None: the controller's default).
    The foot sphere's centre is ``foot_radius`` above the surface, like the simulation.
    """
    p = params
    if swing_clearance is None:
        swing_clearance = R1JumpControllerConfig().swing_clearance
    lift = np.array([0.0, p.foot_radius])
    phase, j = plan.phase(t)
    hip = plan.com_state(t)[0] + lift
    if phase != "flight" or j >= len(plan.stances) - 1:
        rel = plan.stances[max(j, 0)].foot + lift - hip
    else:
        rel = swing_target(plan, j, t - plan.stances[j].t_liftoff, swing_clearance)[0]
    r = np.linalg.norm(rel)
    if r > 0.999 * p.reach:  # keep IK defined at (near) full extension
        rel = rel * (0.999 * p.reach / r)
    return hip, hopper_r1.inverse_kinematics(rel, p)


def record_plan_motion(plan: JumpPlan, terrain: Terrain, record: str | Path,
                       params: HopperR1Params | None = None, meshcat=None,
                       fps: float = 64.0, hold: float = 0.5) -> dict:
    """Writes a Meshcat HTML recording of the *planned* motion (no physics): the hip on the
    planned CoM path, the legs by IK (:func:`plan_pose`), the terrain and goal drawn.

    Returns ``{"frames": int, "duration_s": float, "file": str, "bytes": int}``.

    Raises:
        ValueError: for an empty plan, a mass mismatch or ``fps <= 0``.
    """
    if not plan.stances:
        raise ValueError("record_plan_motion: the plan has no stance")
    if not fps > 0:
        raise ValueError(f"record_plan_motion: fps must be positive, got {fps}")
    p = params or HopperR1Params(total_mass=plan.mass)
    if abs(p.total_mass - plan.mass) > 1e-9:
        raise ValueError(f"record_plan_motion: params mass {p.total_mass} differs from the "
                         f"plan's {plan.mass} kg")
    meshcat = meshcat or quiet_meshcat()

    builder = DiagramBuilder()
    plant, scene_graph, model = _r1_on_terrain(builder, terrain, p)
    camera, target = terrain_camera(terrain)
    meshcat.SetCameraPose(np.asarray(camera), np.asarray(target))
    meshcat.SetProperty("/Grid", "visible", False)
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                   MeshcatVisualizerParams(publish_period=1.0 / fps))
    draw_terrain(meshcat, terrain)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    idx = loading.position_indices(plant, model, hopper_r1.JOINT_NAMES)
    q = np.zeros(plant.num_positions())
    duration = plan.duration + hold
    times = np.arange(0.0, duration + 0.5 / fps, 1.0 / fps)
    meshcat.StartRecording(frames_per_second=fps)
    for t in times:
        hip, qj = plan_pose(plan, min(float(t), plan.duration), p)
        q[idx] = [hip[0], hip[1], qj[0], qj[1]]
        plant.SetPositions(pctx, q)
        ctx.SetTime(float(t))
        diagram.ForcedPublish(ctx)
    save_recording(meshcat, record)
    return {"frames": int(times.size), "duration_s": float(duration), "file": str(record),
            "bytes": Path(record).stat().st_size}
