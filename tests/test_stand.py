"""The stand diagram: structure, the physical outcome, and scenario validation."""

import dataclasses

import numpy as np
import pytest

from panther_drake.planning.terrain import TerrainBox
from panther_drake.robots.loading import panther_model
from panther_drake.sim.metrics import base_tilt, floating_base_metrics
from panther_drake.sim.run import simulate_stand
from panther_drake.sim.scenario import ScenarioError, StandConfig, StandScenario, load_scenario
from panther_drake.sim.stand import make_stand_diagram


def test_diagram_structure():
    handles = make_stand_diagram(StandScenario(duration=0.1))
    controller = handles.diagram.GetSubsystemByName("stand_controller")
    assert controller.GetInputPort("joint_state").size() == 24
    assert controller.GetInputPort("desired_state").size() == 24
    assert controller.GetOutputPort("joint_torques").size() == 12
    assert handles.plant.num_actuated_dofs(handles.model) == 12
    assert handles.plant.time_step() == pytest.approx(1e-3)
    assert [handles.plant.get_joint_actuator(i).joint().name()
            for i in handles.plant.GetJointActuatorIndices(handles.model)] == list(
                panther_model().joint_names)


def test_stand_holds_nominal_height():
    metrics, handles = simulate_stand(StandScenario(duration=2.5))
    assert not metrics["fell"]
    assert abs(metrics["final_base_height_m"] - handles.nominal_height) < 0.02
    assert metrics["max_tilt_rad"] < 0.05
    assert metrics["realtime_factor"] > 0
    # It really stood up: the crouch started 6 cm lower than the stance.
    assert metrics["final_base_height_m"] > 0.15 + 0.03


def test_stand_on_custom_height_and_terrain():
    scenario = StandScenario(duration=2.0, stand_height=0.17,
                               terrain=[TerrainBox(name="step", size=[0.3, 0.3, 0.05],
                                                   position=[0.8, 0.0, 0.025])])
    metrics, _ = simulate_stand(scenario)
    assert not metrics["fell"]
    assert metrics["final_base_height_m"] == pytest.approx(0.17, abs=0.01)


def test_weak_controller_does_not_reach_height():
    """The metrics can fail: with tiny gains and no time to rise, the height is off."""
    scenario = StandScenario(duration=1.0, stand=StandConfig(kp=2.0, kd=0.05, rise_time=0.3))
    metrics, handles = simulate_stand(scenario)
    assert abs(metrics["final_base_height_m"] - handles.nominal_height) > 0.02


def test_fall_detection_on_synthetic_logs():
    times = np.linspace(0, 1, 11)
    q = np.zeros((11, 19))
    q[:, 0] = 1.0
    q[:, 6] = 0.2
    assert not floating_base_metrics(times, q, 0.2, settle_time=0.0)["fell"]
    q[-1, 6] = 0.05
    assert floating_base_metrics(times, q, 0.2, settle_time=0.0)["fell"]
    q[-1, 6] = 0.2
    q[-1, :4] = [np.cos(0.5), np.sin(0.5), 0, 0]  # rolled by 1 rad
    assert base_tilt(q[-1:, :4])[0] == pytest.approx(1.0)
    assert floating_base_metrics(times, q, 0.2, settle_time=0.0)["fell"]


@pytest.mark.parametrize("change, message", [
    ({"duration": -1.0}, "duration"),
    ({"duration": float("nan")}, "duration"),
    ({"drop_height": -0.1}, "drop_height"),
    ({"initial_rpy": [0.0, 0.0]}, "initial_rpy"),
    ({"plant": dataclasses.replace(StandScenario().plant, contact_approximation="x")},
     "contact_approximation"),
    ({"terrain": [TerrainBox(size=[1.0, -1.0, 0.1])]}, "positive sizes"),
])
def test_bad_values_raise(change, message):
    with pytest.raises(ScenarioError, match=message):
        dataclasses.replace(StandScenario(), **change).validate()


def test_yaml_loading(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("duration: 1.5\nstand: {kp: 50.0}\nterrain:\n  - {name: a, size: [1, 1, 1]}\n")
    s = load_scenario(StandScenario, good)
    assert s.duration == 1.5 and s.stand.kp == 50.0 and s.stand.kd == StandConfig().kd
    assert s.terrain[0].size == [1, 1, 1]
    for text, message in (("duration: [1", "parsing"), ("durationx: 1", "unknown"),
                          ("stand: {kp: -3}", "stand.kp")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(ScenarioError, match=message):
            load_scenario(StandScenario, bad)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(StandScenario, tmp_path / "missing.yaml")
