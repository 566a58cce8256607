"""Slow: every shipped robot trots (walking trot, Table B.2 timing) for 10 s on the full
stack with its controllers scaled from Panther's (sim/scaling.py) at the speed of
Panther's Froude number at 0.5 m/s, with and without a lateral push of 10 % of its weight
for 0.1 s: does not fall, tracks, keeps roll and pitch small.  The community robots skip without
example-robot-data."""

from dataclasses import replace

import pytest

from panther_drake.robots.description import example_robot_data_dir
from panther_drake.robots.loading import robot_model
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scaling import froude_number
from panther_drake.sim.scenario import named_scenario
from panther_drake.systems.push import PushConfig

pytestmark = pytest.mark.slow
ERD = pytest.mark.skipif(example_robot_data_dir() is None,
                         reason="example-robot-data is not installed")
ROBOTS = ["panther", pytest.param("go1", marks=ERD), pytest.param("a1", marks=ERD),
          pytest.param("solo12", marks=ERD)]
_RUNS: dict = {}


def _run(name: str, push: bool) -> tuple[dict, float]:
    """The 10 s trot of ``name`` (metrics, commanded speed), run once per session."""
    if (name, push) not in _RUNS:
        model = robot_model(name)
        scenario = named_scenario("trot-walk", robot=model)
        if push:
            scenario = replace(scenario, pushes=[PushConfig(
                start_time=5.0, duration=0.1, force=[0.0, 0.1 * model.weight, 0.0])])
        speed = scenario.command.velocity[0]
        assert froude_number(speed, model) == pytest.approx(
            froude_number(0.5, robot_model("panther")))
        metrics, _ = simulate_locomotion(scenario, robot=model)
        _RUNS[name, push] = metrics, speed
    return _RUNS[name, push]


@pytest.mark.parametrize("push", [False, True], ids=["plain", "push"])
@pytest.mark.parametrize("name", ROBOTS)
def test_trot_stays_up_and_level(name, push):
    metrics, speed = _run(name, push)
    assert not metrics["fell"]
    assert metrics["distance_travelled_m"] > 0.7 * speed * 7.0  # m: ~7 s at speed
    assert metrics["max_abs_roll_rad"] < 0.1
    assert metrics["max_abs_pitch_rad"] < 0.1
    assert metrics["torque_saturation_fraction"] < 0.01


@pytest.mark.parametrize("push", [False, True], ids=["plain", "push"])
@pytest.mark.parametrize("name", ROBOTS)
def test_trot_tracks_the_command_within_15_percent(name, push):
    metrics, speed = _run(name, push)
    assert metrics["velocity_rms_error_mps"] < 0.15 * speed
