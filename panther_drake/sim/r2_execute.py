"""Executing an R2 plan (:class:`~panther_drake.planning.micp.r2_plan.R2Plan`) on R2's
Drake plant (Section 4.4.5, Figs. 4.9-4.11).

The plant is R2 on its boom's planar idealization (:mod:`panther_drake.robots.biped_r2`:
the torso translates in x-z and pitches) on the terrain's boxes, SAP at 1 ms, tracked by
:class:`~panther_drake.systems.r2_jump.R2JumpController`.  :func:`record_plan_motion`
plays a plan back kinematically (no physics) on the same plant and terrain.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from panther_drake.control.r2_jump import R2JumpGains, leg_angles_for
from panther_drake.planning.micp.r2_plan import R2Plan
from panther_drake.planning.terrain import Terrain
from panther_drake.robots import biped_r2, loading
from panther_drake.robots.biped_r2 import BipedR2Params
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlantConfig
from panther_drake.systems.r2_jump import R2JumpController
from panther_drake.viz.planning_meshcat import draw_terrain, save_recording, terrain_camera


def _r2_on_terrain(builder: DiagramBuilder, terrain: Terrain, p: BipedR2Params,
                   time_step: float = 1e-3):
    """R2 on a finalized discrete plant with ``terrain``'s boxes (no flat ground) in
    ``builder``; returns ``(plant, scene_graph, model, index)`` with ``index`` the plant's
    position indices of :data:`biped_r2.JOINT_NAMES`."""
    pc = PlantConfig(ground=False, time_step=time_step)
    plant, scene_graph = plant_util.add_plant(builder, pc)
    plant_util.add_environment(plant, pc, terrain.to_boxes())
    model = loading.load_biped_r2(plant, p)
    plant.Finalize()
    plant_util.exclude_self_collisions(plant, scene_graph, model)
    plant_util.check_actuator_order(plant, model, biped_r2.ACTUATED_JOINTS)
    idx = loading.position_indices(plant, model, biped_r2.JOINT_NAMES)
    return plant, scene_graph, model, idx


def _pose(plan: R2Plan, t: float, p: BipedR2Params, offset: float) -> np.ndarray:
    """Kinematic ``q_full`` (7,) of the plan at ``t``: the torso on the planned path, the
    feet on the stance's footholds (in stance), the legs by IK (held in flight at the
    last stance's posture blended to the next's)."""
    kind, j = plan.phase(t)
    q, _ = plan.state(t)
    q = q + np.array([0.0, offset, 0.0])
    half = p.body_length / 2
    local = np.array([[half, 0.0], [-half, 0.0]]) + np.array([0.0, offset])
    if kind == "flight" and j + 1 < len(plan.stances):
        a, b = plan.stances[j], plan.stances[j + 1]
        off = np.array([0.0, offset, 0.0])
        qa = a.liftoff_state(plan.inertia)[0] + off
        qb = b.q_touchdown + off
        la = leg_angles_for(qa, a.foothold + local, p)
        lb = leg_angles_for(qb, b.foothold + local, p)
        s = (t - a.t_liftoff) / max(b.t_touchdown - a.t_liftoff, 1e-9)
        legs = la + (lb - la) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    else:
        st = plan.stances[max(j, 0)]
        legs = leg_angles_for(q, st.foothold + local, p)
    return np.concatenate([q, legs])


def execute_plan(plan: R2Plan, terrain: Terrain, params: BipedR2Params | None = None,
                 mu: float | None = None, gains: R2JumpGains | None = None,
                 record: str | Path | None = None, meshcat=None,
                 settle_time: float = 0.6, motor: bool = True) -> dict:
    """Simulates R2 executing ``plan`` on ``terrain`` for ``plan.duration + settle_time``
    s (SAP, 1 ms).

    The robot starts at rest in the plan's first configuration (the feet's sphere centres
    ``foot_radius`` above the ground, so every torso height is offset by it), the legs by
    IK.  ``mu``: the planner's friction coefficient (default: the terrain's smallest).
    ``motor``: the motors' torque-speed line between the controller and the plant
    (:func:`~panther_drake.sim.plant.add_actuation`; False: the full torque at any speed);
    the default gains' controller bounds its stance torques by the same line
    (:attr:`~panther_drake.control.r2_jump.R2JumpGains.torque_speed_line`) iff ``motor``.

    Returns metrics (SI units): ``com_rms_deviation_m`` / ``com_max_deviation_m`` (torso
    position minus the plan's, over the plan's duration), ``pitch_rms_deviation_rad``,
    ``final_q`` (offset removed), ``reached_goal`` (the final CoM in the goal region and
    the pitch within the plan's goal bound, ``plan.info``), ``fell`` (the torso within
    5 cm of the ground, or a foot off the terrain), ``max_abs_torque`` vs ``torque_limit``,
    ``saturated_fraction`` (of the commands), ``max_joint_speed_rad_s`` (the four leg
    joints, the whole run) vs ``speed_limit_rad_s`` and ``within_speed_limit``,
    ``touchdown_times`` vs ``planned_touchdown_times``,
    ``stances_reached``, ``wall_time_s``; and arrays ``times``, ``state`` (K, 14),
    ``torques`` (K, 4), ``phases`` (K, 3), ``wrench`` (K, 3, commanded), ``q`` (K, 3,
    offset removed) and ``q_plan`` (K', 3, over the plan's duration) for plots (drop them
    before writing JSON).
    """
    if not plan.stances:
        raise ValueError("execute_plan: the plan has no stance")
    p = params or BipedR2Params(total_mass=plan.mass)
    if abs(p.total_mass - plan.mass) > 1e-9:
        raise ValueError(f"execute_plan: params mass {p.total_mass} differs from the plan's "
                         f"{plan.mass} kg")
    mu = float(mu if mu is not None else min(s.mu for s in terrain.segments))
    g = gains or R2JumpGains(com_offset=p.foot_radius, torque_speed_line=motor)
    if record is not None and meshcat is None:
        meshcat = Meshcat()

    builder = DiagramBuilder()
    plant, scene_graph, model, idx = _r2_on_terrain(builder, terrain, p)
    nq = plant.num_positions()
    S = np.zeros((14, 2 * nq))
    S[np.arange(7), idx] = 1.0
    S[7 + np.arange(7), nq + idx] = 1.0
    select = builder.AddNamedSystem("r2_state", MatrixGain(S))
    ctrl = builder.AddNamedSystem("r2_jump_controller", R2JumpController(plan, p, mu, g,
                                                                        terrain=terrain))
    builder.Connect(plant.get_state_output_port(), select.get_input_port())
    builder.Connect(select.get_output_port(), ctrl.GetInputPort("state"))
    plant_util.add_actuation(builder, plant, model, ctrl.GetOutputPort("joint_torques"), motor)
    log = plant_util.add_logger(builder, select.get_output_port(), 2e-3, "state_log")
    tau_log = plant_util.add_logger(builder, ctrl.GetOutputPort("joint_torques"), 2e-3,
                                    "torque_log")
    phase_log = plant_util.add_logger(builder, ctrl.GetOutputPort("phase"), 2e-3, "phase_log")
    wrench_log = plant_util.add_logger(builder, ctrl.GetOutputPort("wrench"), 2e-3,
                                       "wrench_log")
    if meshcat is not None:
        plant_util.add_meshcat(builder, plant, scene_graph, meshcat, *terrain_camera(terrain))
        draw_terrain(meshcat, terrain)
    diagram = builder.Build()

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    q = np.zeros(nq)
    q[idx] = _pose(plan, 0.0, p, p.foot_radius)
    plant.SetPositions(pctx, q)
    plant.SetVelocities(pctx, np.zeros(plant.num_velocities()))
    if meshcat is not None and record is not None:
        meshcat.StartRecording(frames_per_second=64.0)
    duration = plan.duration + settle_time
    t0 = time.perf_counter()
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - t0
    if meshcat is not None and record is not None:
        save_recording(meshcat, record)

    data = log.FindLog(ctx)
    times, X = data.sample_times(), data.data().T
    taus = tau_log.FindLog(ctx).data().T
    phases = phase_log.FindLog(ctx).data().T
    off = np.array([0.0, p.foot_radius, 0.0])
    in_plan = times <= plan.duration
    ref = np.array([plan.state(t)[0] for t in times[in_plan]]) + off
    dev = np.linalg.norm(X[in_plan, :2] - ref[:, :2], axis=1)
    pitch_dev = X[in_plan, 2] - ref[:, 2]
    td = ctrl.GetOutputPort("touchdown_times").Eval(ctrl.GetMyContextFromRoot(ctx))
    final = X[-1, :3] - off
    z_ground = terrain.height(final[0])[0]
    feet = biped_r2.foot_positions(X[-1, :7], p)
    feet_ok = all(np.isfinite(terrain.height(f[0])[0])
                  and abs(f[1] - p.foot_radius - terrain.height(f[0])[0]) < 0.02 for f in feet)
    fell = bool(not np.all(np.isfinite(X)) or not np.isfinite(z_ground)
                or final[1] - z_ground < 0.05 or not feet_ok)
    goal_pitch = float(plan.info.get("goal_pitch", np.inf))
    speed = float(np.max(np.abs(X[:, 10:14])))
    return {
        "com_rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
        "com_max_deviation_m": float(dev.max()),
        "pitch_rms_deviation_rad": float(np.sqrt(np.mean(pitch_dev**2))),
        "pitch_max_deviation_rad": float(np.abs(pitch_dev).max()),
        "final_q": final.tolist(),
        "final_velocity": X[-1, 7:10].tolist(),
        "reached_goal": bool(terrain.in_goal(final[:2], tol=1e-3)
                             and abs(final[2]) <= goal_pitch + 1e-3 and not fell),
        "fell": fell,
        "max_abs_torque": float(np.max(np.abs(taus))),
        "torque_limit": p.torque_limit,
        "saturated_fraction": float(np.mean(np.any(np.abs(taus) >= p.torque_limit - 1e-9,
                                                   axis=1))),
        "max_joint_speed_rad_s": speed,
        "speed_limit_rad_s": p.speed_limit,
        "within_speed_limit": bool(speed <= p.speed_limit),
        "motor_torque_speed": bool(motor),
        "touchdown_times": [None if not np.isfinite(t) else float(t) for t in td[1:]],
        "planned_touchdown_times": [s.t_touchdown for s in plan.stances[1:]],
        "stances_reached": int(phases[:, 0].max()) + 1,
        "n_stances": len(plan.stances),
        "simulated_time_s": duration,
        "wall_time_s": wall,
        "times": times,
        "state": X,
        "torques": taus,
        "phases": phases,
        "wrench": wrench_log.FindLog(ctx).data().T,
        "q": X[:, :3] - off,
        "q_plan": ref - off,
    }


def record_plan_motion(plan: R2Plan, terrain: Terrain, record: str | Path,
                       params: BipedR2Params | None = None, meshcat=None, fps: float = 64.0,
                       hold: float = 0.5) -> dict:
    """Writes a Meshcat HTML recording of the *planned* motion (no physics): the torso on
    the planned path, the feet on the footholds in stance, the legs by IK.

    Returns ``{"frames", "duration_s", "file", "bytes"}``.
    """
    if not plan.stances:
        raise ValueError("record_plan_motion: the plan has no stance")
    if not fps > 0:
        raise ValueError(f"record_plan_motion: fps must be positive, got {fps}")
    p = params or BipedR2Params(total_mass=plan.mass)
    meshcat = meshcat or Meshcat()
    builder = DiagramBuilder()
    plant, scene_graph, _, idx = _r2_on_terrain(builder, terrain, p)
    camera, target = terrain_camera(terrain)
    meshcat.SetCameraPose(np.asarray(camera), np.asarray(target))
    meshcat.SetProperty("/Grid", "visible", False)
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                   MeshcatVisualizerParams(publish_period=1.0 / fps))
    draw_terrain(meshcat, terrain)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    q = np.zeros(plant.num_positions())
    duration = plan.duration + hold
    times = np.arange(0.0, duration + 0.5 / fps, 1.0 / fps)
    meshcat.StartRecording(frames_per_second=fps)
    for t in times:
        q[idx] = _pose(plan, min(float(t), plan.duration), p, p.foot_radius)
        plant.SetPositions(pctx, q)
        ctx.SetTime(float(t))
        diagram.ForcedPublish(ctx)
    save_recording(meshcat, record)
    return {"frames": int(times.size), "duration_s": float(duration), "file": str(record),
            "bytes": Path(record).stat().st_size}
