"""RfMpcController: structure, one MPC update against the standing closed form (forces sum
to M g), NaN handling; and the walking trot on the full 12-DoF plant with the control
stack (a short closed loop here, the 10 s acceptance runs marked slow)."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from panther_drake.control.qp import QpSolver
from panther_drake.control.rf_mpc import MpcReference
from panther_drake.math.so3 import vec
from panther_drake.reference import gait_reference
from panther_drake.robots.loading import panther_model
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scenario import (
    SCENARIOS,
    LocomotionScenario,
    ScenarioError,
    VelocityCommandConfig,
)
from panther_drake.systems.rf_mpc import STATUS_FIELDS, RfMpcController, RfMpcControllerConfig

N = 6  # Table B.2, Exp. TrotWalk
ROBOT = panther_model()
MG = ROBOT.mass * 9.81


def standing_inputs(height: float = 0.20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body state, contact schedule (all stance) and reference of Panther standing level at
    ``height`` with feet under the hips, the reference equal to the state."""
    x18 = np.r_[0.0, 0.0, height, np.zeros(3), vec(np.eye(3)), np.zeros(3)]
    feet = ROBOT.hip_positions_B.copy()
    feet[:, 2] = ROBOT.foot_radius
    X = np.tile(x18, (N + 1, 1))
    U = np.tile([0.0, 0.0, MG / 4.0], (N, 4))
    reference = gait_reference.pack_reference(X, U, np.tile(feet.ravel(), (N, 1)))
    return x18, np.ones(4 * N), reference


def updated(system: RfMpcController, x18, schedule, reference, initial_forces=None):
    context = system.CreateDefaultContext()
    system.GetInputPort("body_state").FixValue(context, x18)
    system.GetInputPort("contact_schedule").FixValue(context, schedule)
    system.GetInputPort("reference").FixValue(context, reference)
    if initial_forces is not None:
        context.SetDiscreteState(0, initial_forces)
    step(system, context)
    return context


def step(system: RfMpcController, context) -> None:
    """One periodic MPC update (the event at f_MPC) applied to ``context``."""
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def test_structure_ports_and_no_feedthrough():
    system = RfMpcController(ROBOT)
    assert system.config.rate == 250.0  # Table B.2, Exp. TrotWalk f_MPC
    sizes = {system.get_input_port(i).get_name(): system.get_input_port(i).size()
             for i in range(system.num_input_ports())}
    assert sizes == {"body_state": 18, "contact_schedule": 4 * N,
                     "reference": 18 * (N + 1) + 24 * N}
    assert system.GetOutputPort("stance_forces").size() == 12
    assert system.GetOutputPort("status").size() == len(STATUS_FIELDS)
    for i in range(system.num_input_ports()):
        for name in ("stance_forces", "status", "reference_state"):
            assert not system.HasDirectFeedthrough(i, system.GetOutputPort(name).get_index())
    context = system.CreateDefaultContext()
    f0 = system.GetOutputPort("stance_forces").Eval(context)
    np.testing.assert_allclose(f0.reshape(4, 3).sum(axis=0), [0.0, 0.0, MG])
    # The periodic event is at 1 / f_MPC.
    periodic = system.GetUniquePeriodicDiscreteUpdateAttribute()
    assert periodic.period_sec() == pytest.approx(1 / 250.0)
    with pytest.raises(ValueError, match="rate"):
        RfMpcController(ROBOT, RfMpcControllerConfig(rate=0.0))
    with pytest.raises(ValueError, match=r"Table B\.1"):
        RfMpcController(ROBOT, RfMpcControllerConfig(table="walk"))


def test_one_update_standing_forces_carry_the_weight():
    system = RfMpcController(ROBOT)
    x18, schedule, reference = standing_inputs()
    # Start from a lopsided u_op so that the update has to do the work.
    u_op = np.tile([0.0, 0.0, MG / 4.0], 4) * np.repeat([1.5, 0.5, 0.5, 1.5], 3)
    context = updated(system, x18, schedule, reference, u_op)
    forces = system.GetOutputPort("stance_forces").Eval(context).reshape(4, 3)
    status = system.status_dict(context)
    print(f"standing MPC forces {forces.round(3).tolist()}, status {status}")
    assert status["success"] == 1.0 and status["fallbacks"] == 0.0 and status["solves"] == 1
    assert status["solve_time"] > 0.0 and status["iterations"] >= 1
    # The reference state it tracked: X_d[0], the first block of the reference input.
    np.testing.assert_array_equal(system.GetOutputPort("reference_state").Eval(context),
                                  reference[:18])
    np.testing.assert_allclose(forces.sum(axis=0), [0.0, 0.0, MG], atol=0.02 * MG)
    np.testing.assert_allclose(forces[:, 2], MG / 4.0, atol=0.1 * MG / 4.0)
    # The previous plan is in the state: a second update from it stays at M g.
    step(system, context)
    forces2 = system.GetOutputPort("stance_forces").Eval(context).reshape(4, 3)
    np.testing.assert_allclose(forces2.sum(axis=0), [0.0, 0.0, MG], atol=0.02 * MG)
    assert system.status_dict(context)["solves"] == 2


def test_swing_legs_get_no_force_and_nan_keeps_previous():
    system = RfMpcController(ROBOT)
    x18, _, reference = standing_inputs()
    trot = np.tile([1.0, 0.0, 0.0, 1.0], N)  # FL, HR in stance
    context = updated(system, x18, trot, reference)
    forces = system.GetOutputPort("stance_forces").Eval(context).reshape(4, 3)
    np.testing.assert_array_equal(forces[[1, 2]], 0.0)
    assert forces[:, 2].sum() == pytest.approx(MG, rel=0.05)
    # A NaN estimate: the previous forces stay latched and a fallback is counted.
    bad = x18.copy()
    bad[3] = np.nan
    system.GetInputPort("body_state").FixValue(context, bad)
    step(system, context)
    np.testing.assert_array_equal(
        system.GetOutputPort("stance_forces").Eval(context).reshape(4, 3), forces)
    status = system.status_dict(context)
    assert status["fallbacks"] == 1.0 and status["success"] == 0.0 and status["solves"] == 2


def test_update_hands_the_ports_to_the_core():
    """One update latches the core's step on the ports' values as they are (the reference
    vector, the flat contact schedule, u_op from the state), bit for bit, and keeps its
    plan."""
    system = RfMpcController(ROBOT)
    x18, _, reference = standing_inputs()
    schedule = np.tile([1.0, 0.0, 0.0, 1.0], N)
    schedule[4 * 3:] = np.tile([0.0, 1.0, 1.0, 0.0], N - 3)
    u_op = np.tile([0.0, 0.0, MG / 4.0], 4) * np.repeat([1.2, 0.9, 0.8, 1.1], 3)
    context = updated(system, x18, schedule, reference, u_op)
    sol = system.mpc.solve(x18, u_op, MpcReference.from_vector(reference, schedule))
    assert sol.success
    np.testing.assert_array_equal(system.GetOutputPort("stance_forces").Eval(context), sol.u)
    plan = context.get_discrete_state(1).get_value()
    np.testing.assert_array_equal(plan[:-1], sol.u_plan.ravel())
    assert plan[-1] == 1.0
    assert system.status_dict(context)["iterations"] == sol.iterations


@pytest.mark.parametrize("where", ["state", "forces", "feet"])
def test_non_finite_reference_counts_a_fallback(where):
    """The core rejects a NaN or inf in the reference port (desired states, forces or
    footholds): the forces stay latched and a fallback is counted."""
    system = RfMpcController(ROBOT)
    x18, schedule, reference = standing_inputs()
    context = updated(system, x18, schedule, reference)
    forces = system.GetOutputPort("stance_forces").Eval(context).copy()
    nx = 18 * (N + 1)
    bad = reference.copy()
    bad[{"state": nx - 3, "forces": nx + 5, "feet": bad.size - 1}[where]] = np.inf
    system.GetInputPort("reference").FixValue(context, bad)
    step(system, context)
    np.testing.assert_array_equal(system.GetOutputPort("stance_forces").Eval(context), forces)
    status = system.status_dict(context)
    assert status["fallbacks"] == 1.0 and status["success"] == 0.0 and status["solves"] == 2
    np.testing.assert_array_equal(system.GetOutputPort("reference_state").Eval(context),
                                  bad[:18])


class FailingSolver(QpSolver):
    """A QP back end that always fails (to exercise the fallback of Fig. 3.7)."""

    name = "failing"

    def _solve(self, problem):
        return np.full(problem.num_vars, np.nan), False, "forced failure", 0


def test_qp_failure_falls_back_without_raising():
    x18, schedule, reference = standing_inputs()
    good = RfMpcController(ROBOT)
    context = updated(good, x18, schedule, reference)
    plan = context.get_discrete_state(1).get_value().copy()
    system = RfMpcController(ROBOT, solver=FailingSolver())
    # First failure: no previous plan, the reference forces (M g / 4 each) are applied.
    ctx = updated(system, x18, schedule, reference)
    np.testing.assert_allclose(system.GetOutputPort("stance_forces").Eval(ctx),
                               np.tile([0.0, 0.0, MG / 4.0], 4))
    status = system.status_dict(ctx)
    assert status["success"] == 0.0 and status["fallbacks"] == 1.0
    # With a previous plan in the state: it is shifted by one step (the second force).
    ctx.SetDiscreteState(1, plan)
    step(system, ctx)
    np.testing.assert_allclose(system.GetOutputPort("stance_forces").Eval(ctx), plan[12:24])
    assert system.status_dict(ctx)["fallbacks"] == 2.0


def test_scenario_yaml():
    scenario = yaml_load_typed(
        schema=LocomotionScenario, defaults=SCENARIOS["trot-walk"](),
        data="duration: 3.0\nground_truth: true\ncommand: {velocity: [0.0, 0.3, 0.0]}\n"
             "mpc: {rate: 160.0}\n").validate()
    assert scenario.duration == 3.0 and scenario.ground_truth
    assert scenario.command.velocity == [0.0, 0.3, 0.0] and scenario.mpc.rate == 160.0
    with pytest.raises(ScenarioError, match="gait"):
        dataclasses.replace(scenario, gait="gallop").validate()
    # A field that does not exist (e.g. the old stack.gait) is an error, never ignored.
    with pytest.raises(RuntimeError, match="gait"):
        yaml_load_typed(schema=LocomotionScenario, defaults=SCENARIOS["trot-walk"](),
                        data="stack: {gait: {start_time: 2.0}}\n")


def _trot(duration: float, vx: float) -> tuple[dict, object]:
    scenario = dataclasses.replace(
        SCENARIOS["trot-walk"](), duration=duration,
        command=VelocityCommandConfig(velocity=[vx, 0.0, 0.0], start_time=0.8,
                                      acceleration=1.0))
    return simulate_locomotion(scenario)


def test_short_closed_loop_trot_on_the_full_plant():
    """2.5 s: stand, trot from 0.5 s, 0.4 m/s after a ramp ending at 1.2 s; estimator in
    the loop."""
    metrics, handles = _trot(2.5, 0.4)
    print({k: metrics[k] for k in ("velocity_rms_error_mps", "velocity_max_error_mps",
                                   "max_abs_roll_rad", "max_abs_pitch_rad",
                                   "estimator_horizontal_velocity_rms_error_mps",
                                   "mpc_solve_time_median_s", "mpc_fallbacks",
                                   "realtime_factor", "distance_travelled_m")})
    contact = handles.logs["forces"].reshape(-1, 4, 3)[:, :, 2] > 0.0
    assert np.any(contact.sum(axis=1) == 2)  # it trotted (two stance legs)
    assert not metrics["fell"]
    assert metrics["mean_velocity_after_ramp_mps"][0] > 0.3
    assert metrics["distance_travelled_m"] > 0.4
    assert metrics["velocity_rms_error_mps"] < 0.15
    assert metrics["max_abs_roll_rad"] < 0.06 and metrics["max_abs_pitch_rad"] < 0.06
    assert metrics["estimator_horizontal_velocity_rms_error_mps"] < 0.05
    assert metrics["mpc_fallbacks"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["trot-walk", "trot-walk-sideways"])
def test_trot_walk_acceptance_10s(name):
    """Acceptance: the walking trot at 0.5 m/s forward (and 0.3 m/s sideways) for
    10 s does not fall, velocity RMS error after the ramp <= 0.1 m/s, roll and pitch within
    +-0.06 rad (Section 3.5.2), estimator horizontal velocity RMS error <= 0.05 m/s."""
    metrics, _ = simulate_locomotion(SCENARIOS[name]())
    print(metrics)
    assert not metrics["fell"]
    assert metrics["velocity_rms_error_mps"] <= 0.1
    assert metrics["max_abs_roll_rad"] <= 0.06 and metrics["max_abs_pitch_rad"] <= 0.06
    assert metrics["estimator_horizontal_velocity_rms_error_mps"] <= 0.05
    assert metrics["mpc_fallbacks"] == 0
