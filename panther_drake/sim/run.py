"""Running a built diagram: simulate, record Meshcat, collect logs and metrics; and
:func:`run_scenario`, what ``panther sim NAME`` does."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from panther_drake.catalog import LOCOMOTION_SCENARIOS
from panther_drake.estimation.complementary import body_state_from_plant_state
from panther_drake.progress import advance
from panther_drake.robots.loading import state_layout
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.sim import metrics as metrics_mod
from panther_drake.sim.locomotion import LocomotionDiagram, make_locomotion_diagram
from panther_drake.sim.planar import PlanarDiagram, make_planar_diagram
from panther_drake.sim.scenario import (
    BackflipScenario,
    LocomotionScenario,
    PlanarScenario,
    ScenarioError,
    SquatJumpScenario,
    StandScenario,
    TwistJumpScenario,
    named_scenario,
)
from panther_drake.sim.stand import StandDiagram, make_stand_diagram
from panther_drake.viz.meshcat_scene import frame_path, quiet_meshcat


def make_meshcat() -> Meshcat:
    """A Meshcat server on a free local port (works headless; no browser needed), made
    without Drake's "listening for connections" line: who serves it live says where
    (``panther sim --meshcat`` prints the address)."""
    return quiet_meshcat()


def write_recording(meshcat: Meshcat, path: str | Path) -> Path:
    """Writes Meshcat's current scene and recording as a self-contained HTML file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path


def simulate(handles, meshcat: Meshcat | None = None, record: str | Path | None = None,
             realtime_rate: float = 0.0, path=None) -> float:
    """Runs a built diagram (``handles`` with ``diagram``, ``scenario.duration`` and
    ``set_initial_state``) from a fresh context; returns the wall time (s) of
    ``AdvanceTo`` (with a progress bar in simulated time, :mod:`panther_drake.progress`).
    ``handles.last_context`` is the simulator's root context afterwards.

    A recording (``meshcat`` and ``record``) opens at the start: after the run the scene is
    drawn again at time 0 before the HTML is written.  ``path``, if given, is called with
    ``handles`` after the run and returns points (N, 3) (the base's path) that the
    recording's camera frames whole (:func:`panther_drake.viz.meshcat_scene.frame_path`).
    """
    simulator = Simulator(handles.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context)
    recording = meshcat is not None and record is not None
    initial = context.Clone() if recording else None
    if recording:
        meshcat.StartRecording(frames_per_second=64.0, set_visualizations_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    advance(simulator, handles.scenario.duration)
    wall = time.perf_counter() - start
    handles.last_context = context
    if recording:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        # The scene outside the animation shows the start, not the end, of the run.
        handles.diagram.ForcedPublish(initial)
        if path is not None:
            frame_path(meshcat, path(handles))
        write_recording(meshcat, record)
    return wall


def base_path(handles) -> np.ndarray:
    """The robot's base positions (T, 3) (m, W) over a finished locomotion or maneuver run
    (from its ``state`` logger)."""
    _, states = _log(handles.loggers["state"], handles.last_context)
    return true_body_states(handles, states)[:, :3]


def _log(logger, context) -> tuple[np.ndarray, np.ndarray]:
    log = logger.FindLog(context)
    return log.sample_times(), log.data().T


def _limits(handles) -> np.ndarray:
    plant = handles.plant
    return np.array([plant.get_joint_actuator(i).effort_limit()
                     for i in plant.GetJointActuatorIndices(handles.model)])


def simulate_stand(scenario: StandScenario | None = None, meshcat: Meshcat | None = None,
                   record: str | Path | None = None, realtime_rate: float = 0.0,
                   robot: QuadrupedModel | None = None) -> tuple[dict, StandDiagram]:
    """Builds and runs the stand diagram; returns ``(metrics, handles)``.

    Args:
        scenario: the run (default: stand).
        meshcat: draw live in this Meshcat; one is created when ``record`` is set.
        record: write Meshcat's static HTML recording to this file.
        realtime_rate: 0 runs as fast as possible, 1 paces to wall-clock time.
        robot: the robot (default Panther).
    """
    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_stand_diagram(scenario, meshcat=meshcat, robot=robot)
    wall = simulate(handles, meshcat, record, realtime_rate)
    times, states = _log(handles.state_logger, handles.last_context)
    _, torques = _log(handles.torque_logger, handles.last_context)
    handles.logs = {"t": times, "state": states, "torque": torques}
    nq = handles.plant.num_positions(handles.model)
    sc = handles.scenario
    out = {"scenario": sc.name, "robot": handles.robot.name}
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    out.update(metrics_mod.floating_base_metrics(times, states[:, :nq], handles.nominal_height,
                                                 settle_time=sc.stand.start_time
                                                 + sc.stand.rise_time))
    out.update(metrics_mod.torque_metrics(torques, _limits(handles)))
    return out, handles


def true_body_states(handles, states: np.ndarray) -> np.ndarray:
    """The SRB states (T, 18) of logged robot plant states (T, nq + nv)."""
    layout = state_layout(handles.plant, handles.model, handles.robot.joint_names,
                          handles.robot.description.base_link)
    return np.array([body_state_from_plant_state(x[layout.base_q], x[layout.nq + layout.base_v])
                     for x in states]).reshape(-1, 18)


def foot_heights(handles, states: np.ndarray) -> np.ndarray:
    """Height (m) of the bottom of each foot sphere (FL, FR, HL, HR) above the flat ground at
    z = 0, per logged plant state (T, nq + nv); negative means penetration, which for the
    plant's point contact is exactly when the foot carries a contact force."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    frames = [plant.GetFrameByName(name, model) for name in handles.robot.description.foot_links]
    out = np.empty((len(states), 4))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, model, x)
        for i, frame in enumerate(frames):
            out[k, i] = frame.CalcPoseInWorld(context).translation()[2]
    return out - handles.robot.foot_radius


def locomotion_logs(handles: LocomotionDiagram) -> dict:
    """The logs of a finished locomotion run (arrays, one row per sample): ``t``,
    ``state``, ``torque``, ``true_body`` (from the plant state), ``estimate``, ``command``,
    ``forces``, ``schedule`` (the FSM's stance flags), ``detected`` (the contact
    observer's), ``foot_height`` (sphere bottom above the ground, m), ``in_contact`` (true
    contact, from the foot heights), and at the MPC rate ``status`` and ``reference`` (the
    reference state X_d[0] each update tracked) with their times ``t_status`` and
    ``t_reference``."""
    context = handles.last_context
    logs: dict = {}
    for key, logger in handles.loggers.items():
        t, data = _log(logger, context)
        logs[key] = data
        if key == "state":
            logs["t"] = t
        elif key in ("status", "reference"):
            logs[f"t_{key}"] = t
    logs["true_body"] = true_body_states(handles, logs["state"])
    logs["foot_height"] = foot_heights(handles, logs["state"])
    logs["in_contact"] = logs["foot_height"] < 0.0
    return logs


def simulate_locomotion(scenario: LocomotionScenario | None = None,
                        meshcat: Meshcat | None = None, record: str | Path | None = None,
                        realtime_rate: float = 0.0, teleop: bool = False,
                        robot: QuadrupedModel | None = None,
                        ) -> tuple[dict, LocomotionDiagram]:
    """Builds and runs the robot (default Panther) on the full control stack with the
    RF-MPC; returns ``(metrics, handles)`` (see :func:`simulate_stand` for the arguments;
    ``handles.logs``: :func:`locomotion_logs`).  With ``teleop`` the command comes from
    ``meshcat``.

    A ``meshcat`` passed in is taken to be watched live: its camera follows the body.  The
    recording's camera frames the whole path.  With ``teleop`` the metrics hold the
    commands received (``command_velocity`` is None; ``teleop_commands``,
    :func:`panther_drake.sim.metrics.command_changes`)."""
    live = meshcat is not None
    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_locomotion_diagram(scenario, meshcat=meshcat, teleop=teleop, follow=live,
                                      robot=robot)
    wall = simulate(handles, meshcat, record, realtime_rate, path=base_path)
    logs = handles.logs = locomotion_logs(handles)
    times = logs["t"]
    sc = handles.scenario
    gait = sc.gait_params()
    out = {"scenario": sc.name, "robot": handles.robot.name, "gait": sc.gait,
           "command_source": "teleop" if teleop else "scenario",
           "command_velocity": None if teleop else list(sc.command.velocity),
           "ground_truth": sc.ground_truth, "mpc_rate_hz": sc.mpc.rate}
    if teleop:
        out.update(metrics_mod.teleop_command_metrics(times, logs["command"]))
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    out.update(metrics_mod.locomotion_metrics(
        times, logs["true_body"], logs["estimate"], logs["command"], handles.nominal_height,
        sc.command.ramp_end() + sc.metrics_delay))
    if sc.command.pose_waypoints:
        out.update(metrics_mod.pose_metrics(times, logs["true_body"], logs["command"],
                                            sc.command.start_time))
    if not gait.is_stand:
        out.update(metrics_mod.touchdown_metrics(times, logs["schedule"], logs["detected"]))
        out.update(metrics_mod.aerial_phase_metrics(
            times, logs["in_contact"], float(np.max(gait.period)),
            sc.gait_start + float(np.max(gait.period))))
    out.update(metrics_mod.mpc_metrics(logs["status"]))
    out.update(metrics_mod.torque_metrics(logs["torque"], _limits(handles)))
    # Peak joint speeds against the robot's limits (Table 2.1 for Panther): the plant does
    # not cap them, so a gait beyond the motors' speed shows here.
    out.update(metrics_mod.joint_limit_metrics(
        logs["torque"], _joint_speeds(handles, logs["state"]), _limits(handles),
        handles.robot.velocity_limit))
    if handles.platform is not None:  # balance: plate-relative contact and metrics
        from panther_drake.sim.balance import balance_logs_and_metrics

        out.update(balance_logs_and_metrics(handles, logs, times))
    # The velocity bound scales with the fastest planar command the run received.
    speed = float(np.max(np.hypot(logs["command"][:, 0], logs["command"][:, 1]), initial=0.0))
    out.update(metrics_mod.health_metrics(out, speed, sc.health))
    return out, handles


def simulate_planar(scenario: PlanarScenario | None = None, meshcat: Meshcat | None = None,
                    record: str | Path | None = None,
                    realtime_rate: float = 0.0) -> tuple[dict, PlanarDiagram]:
    """Builds and runs an R1 or R2 diagram; returns ``(metrics, handles)`` (see
    :func:`simulate_stand` for the arguments)."""
    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_planar_diagram(scenario, meshcat=meshcat)
    wall = simulate(handles, meshcat, record, realtime_rate)
    times, states = _log(handles.state_logger, handles.last_context)
    _, torques = _log(handles.torque_logger, handles.last_context)
    handles.logs = {"t": times, "state": states, "torque": torques}
    plant, model = handles.plant, handles.model

    def column(name):
        return states[:, plant.GetJointByName(name, model).position_start()
                      - plant.GetJointByName("x", model).position_start()]

    pitch = column("pitch") if handles.scenario.robot == "r2" else np.zeros_like(times)
    sc = handles.scenario
    out = {"scenario": sc.name, "robot": sc.robot, "mass_kg": handles.params.total_mass}
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    out.update(metrics_mod.planar_metrics(times, column("x"), column("z"), pitch,
                                          handles.nominal_height,
                                          settle_time=sc.stand.start_time + sc.stand.rise_time))
    out.update(metrics_mod.torque_metrics(torques, _limits(handles)))
    return out, handles


def com_heights(handles, states: np.ndarray) -> np.ndarray:
    """Height (m) of the whole robot's CoM above z = 0 per logged plant state."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    out = np.empty(len(states))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, model, x)
        out[k] = plant.CalcCenterOfMassPositionInWorld(context, [model])[2]
    return out


def maneuver_logs(handles) -> dict:
    """The logs of a finished maneuver run (one row per sample): ``t``, and every logger
    of :class:`~panther_drake.sim.maneuvers.ManeuverDiagram` by name, with
    ``true_body`` (the plant's body state), ``com_height`` (m), ``foot_height`` (m) and
    ``in_contact`` (from the foot heights) added."""
    context = handles.last_context
    logs: dict = {}
    for key, logger in handles.loggers.items():
        t, data = _log(logger, context)
        logs[key] = data
        if key == "state":
            logs["t"] = t
    logs["true_body"] = true_body_states(handles, logs["state"])
    logs["com_height"] = com_heights(handles, logs["state"])
    logs["foot_height"] = foot_heights(handles, logs["state"])
    logs["in_contact"] = logs["foot_height"] < 0.0
    return logs


def _joint_speeds(handles, states: np.ndarray) -> np.ndarray:
    layout = state_layout(handles.plant, handles.model, handles.robot.joint_names,
                          handles.robot.description.base_link)
    return states[:, layout.nq + layout.joint_v]


def simulate_squat_jump(scenario=None, meshcat: Meshcat | None = None,
                        record: str | Path | None = None,
                        realtime_rate: float = 0.0) -> tuple[dict, object]:
    """Builds and runs the squat jump (:func:`panther_drake.sim.maneuvers.
    make_squat_jump_diagram`); returns ``(metrics, handles)``.

    Raises:
        JumpOptimizationError: the TO did not converge.
    """
    from panther_drake.sim.maneuvers import make_squat_jump_diagram, squat_jump_feasibility

    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_squat_jump_diagram(scenario, meshcat=meshcat)
    wall = simulate(handles, meshcat, record, realtime_rate)
    logs = handles.logs = maneuver_logs(handles)
    sc, robot, plan = handles.scenario, handles.robot, handles.extras["plan"]
    t = logs["t"]
    landing = np.flatnonzero(logs["phase"][:, 0] >= 2.5)
    t_detected = float(t[landing[0]]) if landing.size else None
    out = {"scenario": sc.name, "robot": robot.name,
           "jumping_height_definition": "peak CoM height above the ground"}
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    out.update(metrics_mod.jump_metrics(t, logs["true_body"], logs["com_height"],
                                        logs["foot_height"], sc.t_start, t_detected,
                                        sc.settle_speed, robot.nominal_height))
    out["landing_xy_settled_within_window"] = bool(
        out.get("landing_xy_settle_time_s") is not None
        and out["landing_xy_settle_time_s"] <= sc.settle_window)
    out.update(metrics_mod.torque_metrics(logs["torque"], _limits(handles)))
    out.update(metrics_mod.joint_limit_metrics(logs["torque"], _joint_speeds(
        handles, logs["state"]), robot.effort_limit, robot.velocity_limit))
    out.update(metrics_mod.qp_metrics(logs["status"]))
    out.update({"to_status": plan.status, "to_solver": plan.solver,
                "to_solve_time_s": plan.solve_time, "to_from_cache": plan.from_cache,
                "to_push_off_time_s": plan.duration, "to_apex_m": plan.apex_height,
                "to_takeoff_speed_mps": plan.takeoff_speed,
                "to_peak_force_n": float(np.max(plan.force)),
                "to_peak_knee_torque_nm": float(np.max(plan.knee_loads()[0])),
                "to_peak_knee_speed_rad_s": float(np.max(plan.knee_loads()[1]))})
    out.update(squat_jump_feasibility(robot, sc))
    return out, handles


def backflip_series(handles, step: float = 2e-3, span: tuple[float, float] = (-0.1, 1.6)
                    ) -> dict:
    """The series of Fig. 3.16 of a finished tumble run on a grid of times from the
    maneuver's start (``span`` (s), every ``step``): ``t``, ``com_height`` (m),
    ``knee_FL``, ``knee_HL`` (N m), ``pitch``, ``rotation_y``, ``kappa_inv`` (rad, -), and
    the phases' ends (``phase_end``, s) for the shading."""
    logs, sc = handles.logs, handles.scenario
    grid = np.arange(span[0], span[1] + 1e-9, step)
    t = logs["t"] - sc.t_start
    keep = grid <= t[-1]
    grid = grid[keep]

    def on_grid(y):
        return np.interp(grid, t, y)

    return {"t": grid, "com_height": on_grid(logs["com_height"]),
            "knee_FL": on_grid(logs["torque"][:, 2]), "knee_HL": on_grid(logs["torque"][:, 8]),
            "pitch": on_grid(logs["pitch"]), "rotation_y": on_grid(logs["rotation_y"]),
            "kappa_inv": on_grid(logs["kappa_inv"]),
            "phase_end": np.asarray(handles.maneuver.phase_end, dtype=float)}


def simulate_backflip(scenario=None, meshcat: Meshcat | None = None,
                      record: str | Path | None = None,
                      realtime_rate: float = 0.0) -> tuple[dict, object]:
    """Builds and runs the controlled tumble (:func:`panther_drake.sim.maneuvers.
    make_backflip_diagram`); returns ``(metrics, handles)``; ``handles.logs`` gains the
    series of Fig. 3.16: ``kappa_inv``, ``pitch`` (the Euler angle), ``rotation_y``
    (``log(R)_y``, unwrapped), ``e_p`` and ``e_R`` (3.44).

    Raises:
        TumbleOptimizationError: the TO did not converge.
    """
    from panther_drake.estimation.complementary import roll_pitch
    from panther_drake.sim.maneuvers import make_backflip_diagram

    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_backflip_diagram(scenario, meshcat=meshcat)
    wall = simulate(handles, meshcat, record, realtime_rate)
    logs = handles.logs = maneuver_logs(handles)
    sc, robot, plan, man = (handles.scenario, handles.robot, handles.extras["plan"],
                            handles.maneuver)
    t, x = logs["t"], logs["true_body"]
    kinv_ref = metrics_mod.kappa_inv_series(man.X)
    logs["kappa_inv"] = metrics_mod.kappa_inv_series(x)
    logs["pitch"] = roll_pitch(x)[1]
    logs["rotation_y"] = metrics_mod.unwrapped_rotation_y(x)
    logs["e_p"], logs["e_R"] = metrics_mod.tracking_errors(t, x, man.X, man.dt, sc.t_start)
    out = {"scenario": sc.name, "robot": robot.name, "controller": sc.controller,
           "stage_height_m": sc.stage_height, "reference_stage_height_m":
           sc.tumble.stage_height, "mpc_table": sc.mpc.table, "mpc_rate_hz": sc.mpc.rate}
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    out.update(metrics_mod.tumble_metrics(t, x, logs["phase"][:, 0], logs["foot_height"],
                                          man.X, man.dt, sc.t_start, kinv_ref,
                                          robot.body_size))
    out.update(metrics_mod.torque_metrics(logs["torque"], _limits(handles)))
    out.update(metrics_mod.joint_limit_metrics(logs["torque"], _joint_speeds(
        handles, logs["state"]), robot.effort_limit, robot.velocity_limit))
    out.update(metrics_mod.mpc_metrics(logs["status"]))
    out.update({"to_status": plan.status, "to_solver": plan.solver,
                "to_solve_time_s": plan.solve_time, "to_from_cache": plan.from_cache,
                "to_variables": plan.num_variables, "to_constraints": plan.constraint_count,
                "to_knots": int(plan.t.size), "to_hind_liftoff_s": plan.t_liftoff_hind,
                "to_flight_time_s": plan.flight_time})
    return out, handles


def simulate_twist_jump(scenario=None, meshcat: Meshcat | None = None,
                        record: str | Path | None = None,
                        realtime_rate: float = 0.0) -> tuple[dict, object]:
    """Builds and runs the twist jump off a slope (:func:`panther_drake.sim.maneuvers.
    make_twist_jump_diagram`); returns ``(metrics, handles)``; ``handles.logs`` gains
    ``e_p``, ``e_R`` (3.44), ``kappa_inv`` and ``kappa_inv_reference`` (3.4) and
    ``terrain_clearance`` (the feet's bottoms above the slope or the ground, m).

    Raises:
        TrajectoryOptimizationError: the TO did not converge.
    """
    from panther_drake.sim.maneuvers import make_twist_jump_diagram

    if record is not None and meshcat is None:
        meshcat = make_meshcat()
    handles = make_twist_jump_diagram(scenario, meshcat=meshcat)
    wall = simulate(handles, meshcat, record, realtime_rate)
    logs = handles.logs = maneuver_logs(handles)
    sc, robot, plan, man = (handles.scenario, handles.robot, handles.extras["plan"],
                            handles.maneuver)
    t, x = logs["t"], logs["true_body"]
    logs["e_p"], logs["e_R"] = metrics_mod.tracking_errors(t, x, man.X, man.dt, sc.t_start)
    logs["kappa_inv"] = metrics_mod.kappa_inv_series(x)
    k = np.clip(np.rint((t - sc.t_start) / man.dt).astype(int), 0, man.X.shape[0] - 1)
    logs["kappa_inv_reference"] = metrics_mod.kappa_inv_series(man.X)[k]
    n = man.frames[0, 2]
    centers = logs["foot_height"] + robot.foot_radius  # the centres' heights above z = 0
    feet = foot_centers(handles, logs["state"])
    logs["terrain_clearance"] = np.minimum(centers - robot.foot_radius, feet @ n)
    ph = np.rint(logs["phase"][:, 0])
    out = {"scenario": sc.name, "robot": robot.name, "controller": sc.controller,
           "slope_deg": sc.slope_deg, "reference_slope_deg": sc.reference_slope_deg,
           "mpc_table": sc.mpc.table, "mpc_rate_hz": sc.mpc.rate}
    out.update(metrics_mod.timing_metrics(sc.duration, wall))
    for label, mask in (("stance", (ph == 1) | (ph == 2)), ("four_feet", ph == 1),
                        ("hind_feet", ph == 2), ("flight", ph == 3)):
        out[f"peak_e_R_{label}_rad"] = float(np.max(logs["e_R"][mask])) if mask.any() \
            else None
        out[f"peak_e_p_{label}_m"] = float(np.max(logs["e_p"][mask])) if mask.any() else None
    hind = ph == 2
    out["min_kappa_inv_hind_stance"] = float(np.min(logs["kappa_inv"][hind])) \
        if hind.any() else None
    out["reference_min_kappa_inv"] = float(np.min(metrics_mod.kappa_inv_series(man.X)))
    lift = np.flatnonzero(ph >= 3)
    out["e_R_at_liftoff_rad"] = float(logs["e_R"][lift[0]]) if lift.size else None
    tilt = np.arccos(np.clip(x[:, 14], -1.0, 1.0))
    out["final_tilt_rad"] = float(tilt[-1])
    out["landed_upright"] = bool(tilt[-1] < 0.5 and x[-1, 2] > 0.12)
    out.update(metrics_mod.torque_metrics(logs["torque"], _limits(handles)))
    out.update(metrics_mod.mpc_metrics(logs["status"]))
    out.update({"to_status": plan.status, "to_solver": plan.solver,
                "to_solve_time_s": plan.solve_time, "to_from_cache": plan.from_cache,
                "to_max_violation": plan.max_violation})
    return out, handles


def foot_centers(handles, states: np.ndarray) -> np.ndarray:
    """The feet's centres (T, 4, 3) (m, W) per logged plant state."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    frames = [plant.GetFrameByName(n, model) for n in handles.robot.description.foot_links]
    out = np.empty((len(states), 4, 3))
    for k, x in enumerate(states):
        plant.SetPositionsAndVelocities(context, model, x)
        for i, frame in enumerate(frames):
            out[k, i] = frame.CalcPoseInWorld(context).translation()
    return out


def _num(x: float) -> str:
    return f"{x:.3g}"


def locomotion_title(name: str, scenario: LocomotionScenario, teleop: bool = False) -> str:
    """The figure title of a locomotion run: the command and what sets the scenario apart
    (gait, mass error, pushes, pose waypoints, ground truth, the balance platform), so that
    two runs' figures say how they differ."""
    sc = scenario
    if teleop:
        command = "command: teleop"
    else:
        vx, vy, wz = sc.command.velocity
        command = (f"command v = ({_num(vx)}, {_num(vy)}) m/s, yaw rate {_num(wz)} rad/s "
                   f"from {_num(sc.command.start_time)} s")
    parts = [f"gait {sc.gait}", command,
             f"mass error {sc.mass_error * 100:+.0f} %"]
    if sc.pushes:
        pushes = ", ".join(f"{_num(float(np.linalg.norm(p.force)))} N "
                           f"[{', '.join(_num(f) for f in p.force)}] at "
                           f"{_num(p.start_time)} s for {_num(p.duration)} s"
                           for p in sc.pushes)
        parts.append(f"pushes: {pushes}")
    else:
        parts.append("no pushes")
    if sc.command.pose_waypoints:
        parts.append(f"{len(sc.command.pose_waypoints)} pose waypoints")
    if sc.platform.enabled:
        parts.append("tilting platform")
    if sc.ground_truth:
        parts.append("ground-truth state")
    lines, line = [], f"panther sim {name}: "
    for part in parts:  # wrapped for the figure's width
        if len(line) + len(part) > 95 and line.strip():
            lines.append(line.rstrip("; "))
            line = ""
        line += part + "; "
    lines.append(line.rstrip("; "))
    return "\n".join(lines)


#: Simulated time of a teleoperated run without ``duration`` (s).
TELEOP_DURATION = 300.0


def run_scenario(name: str, config: str | Path | None = None, duration: float | None = None,
                 record: str | Path | None = None, meshcat: Meshcat | None = None,
                 realtime_rate: float = 0.0, plot: str | Path | None = None,
                 teleop: bool = False, robot: str | None = None, **fields) -> dict:
    """Loads scenario ``name`` (with YAML overrides from ``config``), runs it, returns the
    metrics.

    Args:
        meshcat: a live Meshcat to draw in (a recording makes its own when None).
        realtime_rate: 0 runs as fast as possible; 1 paces the run to the wall clock.
        plot: write the figure of the run's signals to this PNG (locomotion scenarios,
            :func:`panther_drake.viz.locomotion_plots.plot_locomotion`).
        teleop: take the velocity command from ``meshcat`` (gamepad, keys, sliders)
            instead of the scenario's ramp (locomotion scenarios; needs ``meshcat``);
            without ``duration`` it runs :data:`TELEOP_DURATION`.
        robot: a shipped robot's name or a robot description YAML file
            (:func:`panther_drake.robots.loading.robot_model`) for the locomotion
            scenarios, whose settings are scaled to it
            (:func:`panther_drake.sim.scaling.scale_to_robot`); default Panther.
        fields: top-level scenario fields to set (``stage_height``, ``slope_deg``).

    Raises:
        ScenarioError: unknown name, bad config file or bad values.
    """
    model = None
    if robot is not None:
        if name not in LOCOMOTION_SCENARIOS:
            raise ScenarioError(f"--robot is only for the locomotion scenarios, not {name!r}")
        from panther_drake.robots.loading import robot_model

        model = robot_model(str(robot))
    scenario = named_scenario(name, config,
                              TELEOP_DURATION if teleop and duration is None else duration,
                              robot=model, **fields)
    locomotion = isinstance(scenario, LocomotionScenario)
    if isinstance(scenario, TwistJumpScenario):
        if teleop:
            raise ScenarioError(f"--teleop needs a locomotion scenario, not {name!r}")
        metrics, handles = simulate_twist_jump(scenario, meshcat, record, realtime_rate)
        if plot is not None:
            from panther_drake.viz.maneuver_plots import plot_twist_jump

            plot_twist_jump({f"{scenario.controller}, {scenario.slope_deg:g} deg":
                             handles.logs}, scenario.t_start, handles.maneuver, plot,
                            title=f"panther sim {name}")
        return metrics
    if isinstance(scenario, BackflipScenario):
        if teleop:
            raise ScenarioError(f"--teleop needs a locomotion scenario, not {name!r}")
        metrics, handles = simulate_backflip(scenario, meshcat, record, realtime_rate)
        if plot is not None:
            from panther_drake.viz.maneuver_plots import plot_backflip_trials

            plot_backflip_trials([backflip_series(handles)], None, plot,
                                 title=f"panther sim {name}")
        return metrics
    if isinstance(scenario, SquatJumpScenario):
        if teleop:
            raise ScenarioError(f"--teleop needs a locomotion scenario, not {name!r}")
        metrics, handles = simulate_squat_jump(scenario, meshcat, record, realtime_rate)
        if plot is not None:
            from panther_drake.viz.maneuver_plots import plot_squat_jump

            plot_squat_jump(handles.logs, handles.extras["plan"], scenario.t_start, plot,
                            title=f"panther sim {name}")
        return metrics
    if plot is not None and not locomotion:
        raise ScenarioError(f"--plot is only available for the locomotion and maneuver "
                            f"scenarios, not {name!r}")
    if teleop and (not locomotion or meshcat is None):
        raise ScenarioError(f"--teleop needs a locomotion scenario and a live Meshcat, not "
                            f"{name!r}" + ("" if meshcat is not None else " without one"))
    if locomotion:
        metrics, handles = simulate_locomotion(scenario, meshcat=meshcat, record=record,
                                               realtime_rate=realtime_rate, teleop=teleop,
                                               robot=model)
    elif isinstance(scenario, PlanarScenario):
        metrics, handles = simulate_planar(scenario, meshcat, record, realtime_rate)
    else:
        metrics, handles = simulate_stand(scenario, meshcat, record, realtime_rate)
    if plot is not None:
        from panther_drake.viz.locomotion_plots import plot_locomotion

        title = (locomotion_title(name, scenario, teleop) if locomotion
                 else f"panther sim {name}")
        plot_locomotion(handles.logs, plot, title=title)
    return metrics
