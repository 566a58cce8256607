"""The walking trot under commands and disturbances: turning, pushes on the base,
a plant mass that differs from the controllers' model, and the seeded robustness trials."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator

from panther_drake.robots.panther import PantherParams
from panther_drake.sim import metrics as metrics_mod
from panther_drake.sim import robustness
from panther_drake.sim.locomotion import make_locomotion_diagram
from panther_drake.sim.run import run_scenario
from panther_drake.sim.scenario import (
    SCENARIOS,
    TURN_COMMAND,
    LocomotionScenario,
    ScenarioError,
)
from panther_drake.systems.push import PushConfig, PushForce


def test_push_force_is_on_only_during_the_push():
    push = PushForce([PushConfig(start_time=1.0, duration=0.1, force=[0.0, 27.0, 0.0],
                                 point=[0.1, 0.0, 0.0])], body_index=BodyIndex(7))
    assert push.force(0.99) == [] and push.force(1.1) == []
    (f,) = push.force(1.05)
    assert int(f.body_index) == 7
    np.testing.assert_allclose(f.p_BoBq_B, [0.1, 0.0, 0.0])
    np.testing.assert_allclose(f.F_Bq_W.translational(), [0.0, 27.0, 0.0])
    np.testing.assert_allclose(f.F_Bq_W.rotational(), 0.0)


@pytest.mark.parametrize("bad", [dict(duration=0.0), dict(force=[1.0, 2.0]),
                                 dict(point=[np.nan, 0.0, 0.0]), dict(start_time=-1.0)])
def test_bad_push_is_a_scenario_error(bad):
    with pytest.raises(ScenarioError, match="push"):
        LocomotionScenario(pushes=[PushConfig(**bad)]).validate()


def test_bad_mass_error_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="mass_error"):
        LocomotionScenario(mass_error=float("nan")).validate()


def test_push_changes_the_momentum_by_its_impulse():
    """A 27 N push in +y for 10 ms on the robot lifted 0.5 m (no contact): the robot's
    linear momentum along y changes by F t = 0.27 N s, the difference of two runs."""
    t_end = 0.01
    scenario = LocomotionScenario(duration=t_end, pushes=[PushConfig(start_time=0.0,
                                                                     duration=t_end)])
    momentum = []
    for sc in (scenario, dataclasses.replace(scenario, pushes=[])):
        handles = make_locomotion_diagram(sc)
        simulator = Simulator(handles.diagram)
        handles.set_initial_state(simulator.get_mutable_context())
        plant_context = handles.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        base = handles.plant.GetBodyByName("base", handles.model)
        X = handles.plant.GetFreeBodyPose(plant_context, base)
        handles.plant.SetFreeBodyPose(plant_context, base,
                                      RigidTransform(X.rotation(),
                                                     X.translation() + np.array([0, 0, 0.5])))
        simulator.AdvanceTo(t_end)
        momentum.append(handles.plant.CalcSpatialMomentumInWorldAboutPoint(
            plant_context, [handles.model], np.zeros(3)).translational())
    # 1e-4 N s (0.04 %): the SAP solve's convergence tolerance (its joint-friction
    # and limit constraints are internal and conserve momentum).
    np.testing.assert_allclose(momentum[0] - momentum[1], [0.0, 27.0 * t_end, 0.0],
                               atol=1e-4)


def test_mass_error_makes_the_plant_heavier_only():
    handles = make_locomotion_diagram(LocomotionScenario(duration=1.0, mass_error=0.1))
    simulator = Simulator(handles.diagram)
    handles.set_initial_state(simulator.get_mutable_context())
    plant_context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    nominal = PantherParams().total_mass  # Table 2.1
    assert handles.plant.CalcTotalMass(plant_context, [handles.model]) == pytest.approx(
        1.1 * nominal, rel=1e-9)
    # The extra mass is distributed like the base's own: the base's CoM stays put.
    base = handles.plant.GetBodyByName("base", handles.model)
    np.testing.assert_allclose(base.CalcCenterOfMassInBodyFrame(plant_context),
                               base.default_com(), atol=1e-15)
    assert handles.robot.mass == pytest.approx(nominal)  # the controllers' model


def test_yaw_rate_metrics_closed_form():
    n, dt, rate = 400, 0.005, 0.4
    t = np.arange(n) * dt
    body = np.zeros((n, 18))
    body[:, 2] = 0.2
    yaw = rate * t
    R = np.zeros((n, 3, 3))
    R[:, 0, 0], R[:, 0, 1] = np.cos(yaw), -np.sin(yaw)
    R[:, 1, 0], R[:, 1, 1] = np.sin(yaw), np.cos(yaw)
    R[:, 2, 2] = 1.0
    body[:, 6:15] = R.transpose(0, 2, 1).reshape(n, 9)  # column-major vec(R)
    body[:, 17] = rate  # w_B z
    command = np.zeros((n, 7))
    command[:, 2], command[:, 3] = 0.5, 0.2
    m = metrics_mod.locomotion_metrics(t, body, body, command, 0.2, tracking_start=0.5)
    assert m["mean_yaw_rate_after_ramp_rad_s"] == pytest.approx(rate)
    assert m["yaw_rate_rms_error_rad_s"] == pytest.approx(0.1)


def test_turning_trot_tracks_the_yaw_rate():
    """Walking trot at 0.3 m/s while turning at 0.5 rad/s for 4 s: the body turns at the
    commanded rate and keeps the speed along its heading."""
    assert "trot-walk-turn" in SCENARIOS
    m = run_scenario("trot-walk-turn", duration=4.0)
    assert not m["fell"]
    assert m["mean_yaw_rate_after_ramp_rad_s"] == pytest.approx(TURN_COMMAND[2], abs=0.05)
    assert m["yaw_rate_rms_error_rad_s"] < 0.1
    assert m["velocity_rms_error_mps"] < 0.1
    assert m["max_abs_roll_rad"] < 0.06 and m["max_abs_pitch_rad"] < 0.06


def test_trials_are_seeded_and_within_bounds():
    config = robustness.RobustnessConfig(trials=20, seed=3)
    a, b = robustness.draw_trials(config), robustness.draw_trials(config)
    assert a == b
    forces = np.array([t.push_force_y for t in a])
    assert np.all(np.abs(forces) <= 27.0) and np.any(forces > 0) and np.any(forces < 0)
    assert all(abs(t.mass_error) <= 0.1 for t in a)
    assert all(2.5 <= t.push_start <= 8.0 for t in a)
    assert robustness.draw_trials(dataclasses.replace(config, seed=4)) != a
    with pytest.raises(ValueError, match="no time for a push"):
        robustness.draw_trials(robustness.RobustnessConfig(duration=3.0))


def test_three_pushed_trials_do_not_fall(tmp_path):
    """The fast version of the robustness acceptance: 3 seeded 5 s trials."""
    summary = robustness.run_trials(robustness.RobustnessConfig(trials=3, duration=5.0),
                                    workers=2)
    assert summary["not_fallen"] == 3, summary["rows"]
    assert max(abs(r["push_force_y"]) for r in summary["rows"]) > 5.0  # a real push
    assert robustness.plot(summary, tmp_path / "r.png").stat().st_size > 10_000


@pytest.mark.slow
def test_twenty_pushed_trials_acceptance():
    summary = robustness.run_trials(robustness.RobustnessConfig(), workers=2)
    assert summary["not_fallen"] >= 19, summary["rows"]
