"""``panther robot check``: the derived numbers and the standing test of each shipped robot
(the community ones skip without example-robot-data), and bad descriptions exit 2 with a
one-line error naming the field."""

import json

import pytest

from panther_drake.cli import main
from panther_drake.robots.description import example_robot_data_dir
from panther_drake.robots.panther import PantherParams
from panther_drake.sim.robot_check import check_robot

ROBOTS = ["panther", *[pytest.param(name, marks=pytest.mark.skipif(
    example_robot_data_dir() is None, reason="example-robot-data is not installed"))
    for name in ("go1", "a1", "solo12")]]


@pytest.mark.parametrize("name", ROBOTS)
def test_shipped_robot_stands(name):
    """Each robot rises from a crouch and ends standing at its nominal height, level."""
    m = check_robot(name)
    assert m["passed"], m.get("failures")
    assert not m["stand"]["fell"]
    assert abs(m["stand"]["final_height_error_m"]) < 0.01  # m
    assert m["stand"]["max_tilt_rad"] < 0.01
    assert m["stand"]["torque_saturation_fraction"] == 0.0


def test_cli_json_and_table(capsys, tmp_path):
    assert main(["robot", "check", "panther", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["mass_kg"] == pytest.approx(PantherParams().total_mass)  # Table 2.1: 5.5 kg
    assert m["passed"] is True
    metrics = tmp_path / "m.json"
    assert main(["robot", "check", "panther", "--metrics", str(metrics)]) == 0
    out = capsys.readouterr().out
    assert "mass" in out and "passed" in out
    assert json.loads(metrics.read_text())["robot"] == "panther"


@pytest.mark.parametrize("text, field", [
    ("foot_links: [FL_foot, FR_foot, HL_foot, nope]\n", "foot_links[3]"),
    ("effort_limits: [1.0, 0.0, 1.0]\n", "effort_limits"),
    ("joint_names: [a, b, c]\n", "joint_names"),
    ("base_link: FL_thigh\n", "base_link"),
])
def test_bad_description_exits_2_naming_the_field(tmp_path, capsys, text, field):
    path = tmp_path / "robot.yaml"
    path.write_text("name: bad\nurdf: package://panther_drake/models/panther.urdf\n"
                    "nominal_height: 0.2\n" + text)
    assert main(["robot", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"'bad': {field}:" in err


def test_sim_robot_flag(capsys, tmp_path):
    """--robot is for the locomotion scenarios; a bad description exits 2."""
    assert main(["sim", "stand", "--robot", "panther"]) == 2
    assert "--robot is only for the locomotion scenarios" in capsys.readouterr().err
    assert main(["sim", "trot-walk", "--robot", str(tmp_path / "none.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.skipif(example_robot_data_dir() is None, reason="example-robot-data is not "
                    "installed")
def test_sim_trot_walk_go1_short(capsys):
    """Go1 on Panther's stack (walking trot, Table B.2) for 2.5 s: it walks, level."""
    assert main(["sim", "trot-walk", "--robot", "go1", "--duration", "2.5", "--json",
                 "--quiet"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["robot"] == "go1"
    assert not m["fell"]
    assert m["distance_travelled_m"] > 0.3  # m: the 0.5 m/s command after its ramp
    assert m["max_abs_roll_rad"] < 0.1 and m["max_abs_pitch_rad"] < 0.1
