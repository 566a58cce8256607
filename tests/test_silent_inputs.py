"""Inputs that used to be accepted silently (exit 0, nonsense out) are refused in one
line with exit status 2, naming what is wrong."""

import math

import pytest

from panther_drake.cli import main
from panther_drake.robots.actuator import gearbox_report, thesis_bounds
from panther_drake.robots.loading import panther_model
from panther_drake.sim.scenario import height_range

#: YAML configs of ``sim trot-walk`` and a fragment of the one-line error each must give.
CONFIGS = {
    "speed": ("command: {velocity: [50.0, 0.0, 0.0]}", "planar speed of 50 m/s"),
    "yaw_rate": ("command: {velocity: [0.3, 0.0, 9.0]}", "yaw rate of 9 rad/s"),
    "height": ("command: {height: 5.0}", "base height of 5 m is outside panther's reach"),
    "pose_offset": ("command: {pose_waypoints: [[1.0, 0.0, 0, 0, 0], [2.0, -0.15, 0, 0, 0]]}",
                    "base height of 0.05 m"),
    "late_push": ("pushes: [{start_time: 50.0, duration: 0.1, force: [0, 27, 0]}]",
                  "pushes[0] (50 s for 0.1 s) ends after the 10 s run"),
    "far_push": ("pushes: [{start_time: 3.0, duration: 0.1, force: [0, 27, 0], "
                 "point: [10.0, 0, 0]}]", "pushes[0].point [10.0, 0.0, 0.0] m is off"),
    "log_period": ("log_period: 100", "log_period 100 s is not below the run's duration, 10 s"),
    "nan_xy": ("initial_xy: [.nan, 0.0]", "initial_xy must be 2 finite numbers"),
}


def _run(argv, capsys):
    status = main(argv)
    err = capsys.readouterr().err.strip()
    return status, err


@pytest.mark.parametrize("name", list(CONFIGS))
def test_bad_scenario_is_one_line_and_exit_2(tmp_path, capsys, name):
    text, fragment = CONFIGS[name]
    config = tmp_path / "bad.yaml"
    config.write_text(text + "\n")
    status, err = _run(["sim", "trot-walk", "--config", str(config), "--quiet"], capsys)
    assert status == 2
    assert len(err.splitlines()) == 1 and fragment in err, err


def test_a_push_is_checked_against_the_duration_given_on_the_command_line(tmp_path, capsys):
    config = tmp_path / "push.yaml"
    config.write_text("pushes: [{start_time: 3.0, duration: 0.1, force: [0, 27, 0]}]\n")
    status, err = _run(["sim", "trot-walk", "--config", str(config), "--duration", "2",
                        "--quiet"], capsys)
    assert status == 2 and "ends after the 2 s run" in err


@pytest.mark.parametrize("argv, fragment", [
    (["sim", "stand", "--duration=--"], "argument --duration: expected a value, got '--'"),
    (["design", "gearbox", "--ratio", "3"], "outside the range the teeth bounds can make, "
                                            "5 to 36.29"),
    (["design", "gearbox", "--ratio", "1e9"], "outside the range"),
])
def test_bad_arguments_are_one_line_and_exit_2(capsys, argv, fragment):
    status, err = _run(argv, capsys)
    assert status == 2
    assert len(err.splitlines()) == 1 and fragment in err, err


def test_the_gear_ratio_range_is_that_of_the_teeth():
    bounds = thesis_bounds()
    lo, hi = bounds.ratio_range()
    # (2.6) falls with N_s and N_p2 and grows with N_p1: the smallest ratio is at the box's
    # corner (most sun and planet-2 teeth, fewest planet-1 teeth).
    (_, s_hi), (a_lo, _), (_, b_hi), _ = bounds.teeth_ranges()
    assert lo == pytest.approx((s_hi + a_lo) * (a_lo + b_hi) / (s_hi * b_hi))
    assert lo == pytest.approx(5.0) and hi == pytest.approx(36.291666666666664)
    assert gearbox_report(hi)["integer_program"]["gear_ratio"] == pytest.approx(hi)
    with pytest.raises(ValueError, match="outside the range"):
        gearbox_report(math.nextafter(hi, math.inf) * (1 + 1e-9))


def test_height_range_is_inside_the_leg():
    robot = panther_model()
    low, high = height_range(robot)
    leg = robot.thigh_lengths[0] + robot.shank_lengths[0]
    assert low < robot.nominal_height < high < leg + robot.foot_radius
