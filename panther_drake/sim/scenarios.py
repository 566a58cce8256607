"""The named scenarios of ``panther sim NAME`` and how each one runs."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from panther_drake import catalog
from panther_drake.sim.scenario import (
    PantherScenario,
    PlanarScenario,
    ScenarioError,
    load_scenario,
)


@dataclass(frozen=True)
class ScenarioEntry:
    """A named scenario: its default data and the function that runs it."""

    description: str
    defaults: Callable[[], object]
    run: Callable[..., tuple[dict, object]]


def _run_panther(scenario, meshcat, record, realtime_rate):
    from panther_drake.sim.run import simulate_panther

    return simulate_panther(scenario, meshcat=meshcat, record=record,
                            realtime_rate=realtime_rate)


def _run_locomotion(scenario, meshcat, record, realtime_rate, teleop=False):
    from panther_drake.sim.run import simulate_locomotion

    return simulate_locomotion(scenario, meshcat=meshcat, record=record,
                               realtime_rate=realtime_rate, teleop=teleop)


def _trot_walk(name: str = "trot-walk", velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)
               ) -> object:
    """Walking trot of Fig. 3.11 / Section 3.5.2 (Table B.2 timing: 0.3 s stance, 0.15 s
    swing; Table B.2 Exp. TrotWalk weights, f_MPC 250 Hz) at ``velocity`` (heading frame,
    m/s, m/s, rad/s), reached by a 0.5 m/s^2 ramp (chosen) from t = 1 s.

    The joint controller's friction compensation uses the load term ``c2 |tau|``
    (``friction_load_abs``), the form of the plant's friction model: the printed
    ``c2 tau`` of (2.20) under-compensates a braking joint by ``2 c2 |tau|``, and in
    sideways walking, where the stance ABAD joints are back-driven, that left a steady
    0.13 rad roll (measured; 0.03 rad with the matching form).
    """
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig

    return LocomotionScenario(
        name=name, duration=10.0, gait="trot-walk",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=0.5),
        stack=ControlStackConfig(joint=JointControllerConfig(friction_load_abs=True)))


#: The command of ``trot-walk-turn``: ``[v_x (m/s), v_y (m/s), yaw rate (rad/s)]``, chosen
#: (the thesis gives no turning rate).
TURN_COMMAND = (0.3, 0.0, 0.5)


def _trot_run(name: str = "trot-run", velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)
              ) -> object:
    """Running trot of Fig. 3.12 / Section 3.5.3: Table B.2 timing 0.12 s stance, 0.2 s
    swing (a 40 ms flight twice per 0.32 s cycle), Table B.2 Exp. TrotRun weights
    (``T_pred`` 0.05 s, ``N_hor`` 6, f_MPC 250 Hz), at ``velocity`` (chosen 0.5 m/s, the
    walking trot's) reached by the walking trot's ramp.  The reference forces are
    impulse-scaled (their average over a cycle is the weight; chosen: with 37 % stance the
    weight shared by the stance legs cannot hold the body up).
    """
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig
    from panther_drake.systems.gait import GaitSchedulerConfig
    from panther_drake.systems.rf_mpc_controller import F_MPC_TABLE_B2, RfMpcControllerConfig

    return LocomotionScenario(
        name=name, duration=10.0, gait="trot-run",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=0.5),
        stack=ControlStackConfig(
            joint=JointControllerConfig(friction_load_abs=True),
            gait=GaitSchedulerConfig(dt_pred=0.05, horizon=6,  # Table B.2, Exp. TrotRun
                                     impulse_scaling=True)),
        mpc=RfMpcControllerConfig(table="b2-trot-run",
                                  rate=F_MPC_TABLE_B2["b2-trot-run"]),
        log_period=2e-3)


BOUND_T_PRED = 0.025  # s, chosen (see _bound)


BOUND_ACCELERATION = 1.0  # m/s^2, Section 3.3.2 (the bounding simulation's ramp)


def _bound(name: str = "bound", velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)
           ) -> object:
    """Bound of Fig. 3.13 / Section 3.5.3 at ``velocity`` (the issue's 1 m/s), reached by
    the 1.0 m/s^2 ramp of Section 3.3.2 from t = 1 s: front and hind pairs half a cycle
    apart, event-based FSM (touchdowns from the contact observer end or extend the swings,
    Section 3.5.3), Table B.2 Exp. Bound weights (``N_hor`` 7, gamma 0.8, f_MPC 160 Hz).

    Reference ``(X_d, U_d)``: the planar bounding reference of Section 3.3.5 (Bezier force
    profiles, impulse scaling, periodic height and pitch,
    :class:`~panther_drake.reference.bounding.BoundingReference`), phased by the FSM.  With
    the generic reference (constant height, zero pitch, constant impulse-scaled forces)
    the MPC fought the bound's natural pitch oscillation with horizontal forces of up to
    half the normal force (front legs braking, hind legs pushing), the speed swung by
    +-0.3 m/s every cycle, and the robot fell at 0.8-1.0 m/s (measured).

    The FSM is phase-locked to the gait clock (``phase_lock`` 1, chosen,
    :mod:`panther_drake.control.gait_fsm`): without it the hind pair's period (0.250-0.253
    s) drifted from the front pair's (0.254-0.258 s) until, after ~2.3 s, the hind legs
    landed during the front stance, an early detection put a foot still in the air into
    stance, and the estimator and the robot followed it down (measured at 1 m/s).

    Measured (10 s, estimator in the loop): mean speed 1.006 m/s after the ramp, velocity
    RMS error 0.072 m/s, 146 touchdowns, all on observer detections, flights >= 38 ms
    (1.07 and 0.10 m/s before the estimator accounted for the rolling feet).

    Timing: stance 0.1 s (Table B.2, Exp. Bound) and swing 0.16 s (Table B.1, Sim. Bound).
    With the experiment's 0.2 s swing this reference also bounds 10 s at 1 m/s (measured:
    mean 1.10 m/s, RMS error 0.15 m/s, height down to 0.14 m); the generic reference fell
    within 2.5 s with it.  ``T_pred`` chosen 0.025 s instead of the table's 0.01 s: a
    7-step horizon of 0.01 s (70 ms) does not reach past the flight phase; with it this
    reference bounds but lags at 0.85 m/s with a 0.5 rad pitch swing, the generic one fell
    in 3 s (measured).  Swing apex 0.10 m (SwingConfig): with 0.15 m (the author's code
    for the bound) a third of the FSM touchdowns were not on a detection and it fell
    within 5 s (measured).
    """
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig
    from panther_drake.systems.gait import GaitSchedulerConfig
    from panther_drake.systems.rf_mpc_controller import F_MPC_TABLE_B2, RfMpcControllerConfig

    return LocomotionScenario(
        name=name, duration=10.0, gait="bound-short-swing",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=BOUND_ACCELERATION),
        stack=ControlStackConfig(
            joint=JointControllerConfig(friction_load_abs=True),
            gait=GaitSchedulerConfig(dt_pred=BOUND_T_PRED, horizon=7,  # Table B.2, Exp. Bound
                                     bounding_reference=True)),  # Section 3.3.5
        mpc=RfMpcControllerConfig(table="b2-bound", rate=F_MPC_TABLE_B2["b2-bound"],
                                  dt=BOUND_T_PRED),
        log_period=2e-3)


#: The pose sequence of ``pose`` (chosen, in the manner of Fig. 3.9): ``(channel, value)``
#: steps of the command ``[height offset (m), roll, pitch, yaw_offset (rad)]``, each reached
#: by a 0.3 s linear ramp and held 0.7 s (chosen).  The yaw offsets stay within the
#: GaitScheduler's ``max_yaw_error`` (0.2 rad).
POSE_STEPS: tuple[tuple[int, float], ...] = (
    (0, 0.025), (0, -0.025), (0, 0.0), (2, 0.15), (2, -0.15), (2, 0.0),
    (3, 0.15), (3, -0.15), (3, 0.0))
POSE_RAMP, POSE_HOLD = 0.3, 0.7  # s, chosen


def pose_waypoints(start: float = 1.0, steps=POSE_STEPS, ramp: float = POSE_RAMP,
                   hold: float = POSE_HOLD) -> list[list[float]]:
    """Waypoints ``[t, height offset, roll, pitch, yaw_offset]`` of ``steps`` from ``start``."""
    pose = [0.0, 0.0, 0.0, 0.0]
    rows, t = [[start, *pose]], start
    for channel, value in steps:
        pose[channel] = value
        t += ramp
        rows.append([t, *pose])
        t += hold
        rows.append([t, *pose])
    return rows


def _pose(name: str = "pose") -> object:
    """Pose control of Fig. 3.9 / Section 3.5.1: standing on four feet, tracking commanded
    height, pitch and yaw steps (:data:`POSE_STEPS`), Table B.2 Exp. Pose/Balance weights
    (``T_pred`` 0.02 s, ``N_hor`` 6, f_MPC 250 Hz)."""
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig
    from panther_drake.systems.gait import GaitSchedulerConfig
    from panther_drake.systems.rf_mpc_controller import F_MPC_TABLE_B2, RfMpcControllerConfig

    waypoints = pose_waypoints()
    return LocomotionScenario(
        name=name, duration=waypoints[-1][0] + 0.5, gait="stand",
        command=VelocityCommandConfig(velocity=[0.0, 0.0, 0.0], start_time=1.0,
                                      pose_waypoints=waypoints),
        stack=ControlStackConfig(
            joint=JointControllerConfig(friction_load_abs=True),
            gait=GaitSchedulerConfig(dt_pred=0.02, horizon=6)),  # Table B.2, Exp. Pose
        mpc=RfMpcControllerConfig(table="b2-pose", rate=F_MPC_TABLE_B2["b2-pose"]))


def _balance(name: str = "balance") -> object:
    """Balance on a tilting platform, Fig. 3.10 / Section 3.5.1: standing on four feet on
    a plate pivoted on a sphere that tilts along a prescribed roll/pitch motion
    (:class:`panther_drake.sim.balance.PlatformConfig`: 0.2 rad at 0.5 Hz in roll, 0.2 rad
    at 0.35 Hz in pitch, chosen; the thesis' operator perturbs it by hand), with the
    orientation reference level; Table B.2 Exp. Pose/Balance weights (``T_pred`` 0.02 s,
    ``N_hor`` 6, f_MPC 250 Hz).  The platform replaces the ground (its top is z = 0 at
    zero tilt)."""
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.balance import PlatformConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig
    from panther_drake.sim.scenario import PlantConfig
    from panther_drake.systems.gait import GaitSchedulerConfig
    from panther_drake.systems.rf_mpc_controller import F_MPC_TABLE_B2, RfMpcControllerConfig

    return LocomotionScenario(
        name=name, duration=10.0, gait="stand",
        command=VelocityCommandConfig(velocity=[0.0, 0.0, 0.0], start_time=1.0),
        plant=PlantConfig(ground=False),
        platform=PlatformConfig(enabled=True, start_time=1.0),
        stack=ControlStackConfig(
            joint=JointControllerConfig(friction_load_abs=True),
            gait=GaitSchedulerConfig(dt_pred=0.02, horizon=6)),  # Table B.2, Exp. Balance
        mpc=RfMpcControllerConfig(table="b2-pose", rate=F_MPC_TABLE_B2["b2-pose"]))


def _run_planar(scenario, meshcat, record, realtime_rate):
    from panther_drake.sim.run import simulate_planar

    return simulate_planar(scenario, meshcat=meshcat, record=record,
                           realtime_rate=realtime_rate)


#: The scenarios by name; names and descriptions are :data:`panther_drake.catalog.SCENARIOS`.
SCENARIOS: dict[str, ScenarioEntry] = {
    "stand": ScenarioEntry(catalog.SCENARIOS["stand"], PantherScenario, _run_panther),
    "r1-stand": ScenarioEntry(
        catalog.SCENARIOS["r1-stand"],
        lambda: PlanarScenario(name="r1-stand", robot="r1"), _run_planar),
    "r2-stand": ScenarioEntry(
        catalog.SCENARIOS["r2-stand"],
        lambda: PlanarScenario(name="r2-stand", robot="r2"), _run_planar),
    "trot-walk": ScenarioEntry(catalog.SCENARIOS["trot-walk"], _trot_walk, _run_locomotion),
    "trot-walk-sideways": ScenarioEntry(
        catalog.SCENARIOS["trot-walk-sideways"],
        lambda: _trot_walk("trot-walk-sideways", (0.0, 0.3, 0.0)), _run_locomotion),
    "trot-walk-turn": ScenarioEntry(
        catalog.SCENARIOS["trot-walk-turn"],
        lambda: _trot_walk("trot-walk-turn", TURN_COMMAND), _run_locomotion),
    "trot-run": ScenarioEntry(catalog.SCENARIOS["trot-run"], _trot_run, _run_locomotion),
    "bound": ScenarioEntry(catalog.SCENARIOS["bound"], _bound, _run_locomotion),
    "pose": ScenarioEntry(catalog.SCENARIOS["pose"], _pose, _run_locomotion),
    "balance": ScenarioEntry(catalog.SCENARIOS["balance"], _balance, _run_locomotion),
}
assert tuple(SCENARIOS) == tuple(catalog.SCENARIOS)


#: Simulated time of a teleoperated run without ``--duration`` (s).
TELEOP_DURATION = 300.0


def run_scenario(name: str, config: str | Path | None = None, duration: float | None = None,
                 record: str | Path | None = None, meshcat=None,
                 realtime_rate: float = 0.0, plot: str | Path | None = None,
                 teleop: bool = False) -> dict:
    """Loads scenario ``name`` (with YAML overrides from ``config``), runs it, returns metrics.

    Args:
        meshcat: a live Meshcat to draw in (a recording makes its own when None).
        realtime_rate: 0 runs as fast as possible; 1 paces the run to the wall clock.
        plot: write the figure of the run's signals to this PNG (locomotion scenarios,
            :func:`panther_drake.viz.locomotion_plots.plot_locomotion`).
        teleop: take the velocity command from ``meshcat`` (gamepad, keys, sliders)
            instead of the scenario's ramp (locomotion scenarios; needs ``meshcat``);
            without ``duration`` it runs :data:`TELEOP_DURATION`.

    Raises:
        ScenarioError: unknown name, bad config file or bad values.
    """
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    entry = SCENARIOS[name]
    if plot is not None and entry.run is not _run_locomotion:
        raise ScenarioError(f"--plot is only available for the locomotion scenarios, not "
                            f"{name!r}")
    if teleop and (entry.run is not _run_locomotion or meshcat is None):
        raise ScenarioError(f"--teleop needs a locomotion scenario and a live Meshcat, not "
                            f"{name!r}" + ("" if meshcat is not None else " without one"))
    scenario = load_scenario(type(entry.defaults()), config, defaults=entry.defaults())
    if teleop and duration is None:
        duration = TELEOP_DURATION
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration).validate()
    kwargs = {"teleop": True} if teleop else {}
    metrics, handles = entry.run(scenario, meshcat=meshcat, record=record,
                                 realtime_rate=realtime_rate, **kwargs)
    if plot is not None:
        from panther_drake.viz.locomotion_plots import plot_locomotion

        plot_locomotion(handles.logs, plot, title=f"panther sim {name}")
    return metrics
