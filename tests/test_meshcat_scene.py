"""Meshcat that follows the robot: the ground drawn wherever the robot can go, a camera
that follows the body live and frames the whole path in a recording, recordings that open
at the start, and a teleoperated run's metrics holding the commands it received.

The recording's scene is read back from its HTML (the msgpack commands it embeds), so
these tests see what a browser is given, not what the code meant to draw."""

import base64
import logging
import re

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from panther_drake.robots.loading import panther_model
from panther_drake.sim import metrics as metrics_mod
from panther_drake.sim.locomotion import (
    REACH_SPEED_MARGIN,
    make_locomotion_diagram,
    reachable_distance,
)
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scenario import LocomotionScenario, VelocityCommandConfig
from panther_drake.sim.terrain import GROUND_MARGIN, GROUND_VISUAL_SIZE, ground_size
from panther_drake.systems.camera import FOLLOW_OFFSET, CameraFollower, follow_camera
from panther_drake.systems.push import PushConfig
from panther_drake.systems.teleop import TeleopConfig
from panther_drake.viz.meshcat_scene import (
    FIELD_OF_VIEW_DEG,
    GROUND_GRID_PATH,
    path_camera,
    quiet_meshcat,
)

msgpack = pytest.importorskip("msgpack")


def scene_commands(html: str) -> list[dict]:
    """The commands a Meshcat static HTML file gives the browser, in order."""
    found = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [msgpack.unpackb(base64.b64decode(b), strict_map_key=False) for b in found]


def three_to_drake(p) -> np.ndarray:
    """A point of three.js' y-up world in Drake's z-up world."""
    x, y, z = p
    return np.array([x, -z, y])


def scene_camera(commands: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The camera position and target (Drake's world) the last commands set."""
    camera = target = None
    for c in commands:
        if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>" \
                and c["property"] == "position":
            camera = three_to_drake(c["value"])
        elif c["type"] == "set_target":
            target = three_to_drake(c["value"])
    assert camera is not None and target is not None
    return camera, target


def scene_pose(commands: list[dict], suffix: str) -> np.ndarray:
    """The last static pose (4x4) of the scene path that ends with ``suffix``."""
    poses = [np.asarray(c["matrix"], dtype=float).reshape(4, 4, order="F") for c in commands
             if c["type"] == "set_transform" and c["path"].endswith(suffix)]
    assert poses, suffix
    return poses[-1]


def scene_object(commands: list[dict], suffix: str) -> tuple[dict, np.ndarray]:
    """The geometry and the last static pose (4x4) of the object whose path ends with
    ``suffix``."""
    geometries = [c["object"]["geometries"][0] for c in commands
                  if c["type"] == "set_object" and c["path"].endswith(suffix)]
    assert geometries, suffix
    return geometries[-1], scene_pose(commands, suffix)


def in_view(camera: np.ndarray, target: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Angle (deg) of each point off the camera's view axis."""
    axis = (target - camera) / np.linalg.norm(target - camera)
    rays = points - camera
    cos = rays @ axis / np.linalg.norm(rays, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_ground_size_closed_form():
    assert ground_size() == GROUND_VISUAL_SIZE
    assert ground_size(10.0) == pytest.approx(2 * (10.0 + GROUND_MARGIN))
    with pytest.raises(ValueError, match="reach"):
        ground_size(-1.0)
    with pytest.raises(ValueError, match="reach"):
        ground_size(float("nan"))


def test_reachable_distance_closed_form():
    robot = panther_model()
    sc = LocomotionScenario(duration=10.0, initial_xy=[3.0, 4.0], command=VelocityCommandConfig(
        velocity=[0.3, -0.4, 0.5], start_time=1.0))
    assert reachable_distance(sc, robot) == pytest.approx(
        5.0 + (1 + REACH_SPEED_MARGIN) * 0.5 * 9.0)
    # Teleop: the largest command a person can give, from t = 0.
    top = TeleopConfig().max_command
    assert reachable_distance(sc, robot, teleop=True) == pytest.approx(
        5.0 + (1 + REACH_SPEED_MARGIN) * np.hypot(top[0], top[1]) * 10.0)
    # A push adds the speed its impulse gives, for a second.
    pushed = LocomotionScenario(duration=1.0, command=VelocityCommandConfig(
        velocity=[0.0, 0.0, 0.0]), pushes=[PushConfig(force=[0.0, 30.0, 0.0], duration=0.2)])
    assert reachable_distance(pushed, robot) == pytest.approx(6.0 / robot.mass)


def test_the_readme_run_is_drawn_to_its_end():
    """The README's 10 s trot-walk ran to x = 4.11 m; the ground is drawn beyond it."""
    sc = LocomotionScenario()  # trot-walk, 10 s, 0.5 m/s
    assert ground_size(reachable_distance(sc, panther_model())) / 2 > 4.11 + 1.0


def test_path_camera_sees_the_whole_path():
    for path in (np.c_[np.linspace(0.0, 4.1, 50), np.zeros(50), np.full(50, 0.2)],
                 np.c_[np.zeros(50), np.linspace(-3.0, 2.0, 50), np.full(50, 0.2)],
                 np.array([[1.0, 1.0, 0.2]])):
        camera, target = path_camera(path)
        np.testing.assert_allclose(target, 0.5 * (path.min(0) + path.max(0)))
        assert np.linalg.norm(camera - target) >= 1.2 - 1e-12
        assert camera[2] > target[2]
        assert np.all(in_view(camera, target, path) < FIELD_OF_VIEW_DEG / 2)
    with pytest.raises(ValueError, match="finite"):
        path_camera(np.full((2, 3), np.nan))


def test_quiet_meshcat_does_not_announce_itself(caplog):
    with caplog.at_level(logging.INFO, logger="drake"):
        meshcat = quiet_meshcat()
    assert meshcat.port() > 0
    assert not [r for r in caplog.records if "listening" in r.getMessage()]
    assert logging.getLogger("drake").level == logging.NOTSET or \
        logging.getLogger("drake").level <= logging.INFO


def test_camera_follower_looks_at_the_body():
    meshcat = quiet_meshcat()
    follower = CameraFollower(meshcat, body_index=1, target_height=0.15)
    context = follower.CreateDefaultContext()
    p = np.array([2.5, -1.0, 0.21])
    follower.get_input_port().FixValue(context, AbstractValue.Make(
        [RigidTransform(), RigidTransform(p)]))
    follower.ForcedPublish(context)
    camera, target = scene_camera(scene_commands(meshcat.StaticHtml()))
    np.testing.assert_allclose(target, [2.5, -1.0, 0.15], atol=1e-9)
    np.testing.assert_allclose(camera, target + FOLLOW_OFFSET, atol=1e-9)
    np.testing.assert_allclose(follow_camera(p, np.array(FOLLOW_OFFSET), 0.15)[1], target)
    with pytest.raises(ValueError, match="offset"):
        CameraFollower(meshcat, 1, 0.15, offset=(0.0, 0.0, 0.0))


def test_live_and_teleop_diagrams_follow_the_body():
    meshcat = quiet_meshcat()
    sc = LocomotionScenario(duration=1.0)
    for kwargs, follows in (({"follow": True}, True), ({"teleop": True}, True), ({}, False)):
        handles = make_locomotion_diagram(sc, meshcat=meshcat, **kwargs)
        names = {s.get_name() for s in handles.diagram.GetSystems()}
        assert ("camera_follower" in names) == follows, kwargs
        meshcat.DeleteAddedControls()


def test_teleop_ground_is_large():
    """A teleoperated run may go anywhere a person drives it for its whole duration."""
    meshcat = quiet_meshcat()
    handles = make_locomotion_diagram(LocomotionScenario(duration=300.0), meshcat=meshcat,
                                      teleop=True)
    inspector = handles.scene_graph.model_inspector()
    sizes = {}
    for g in inspector.GetAllGeometryIds():
        name = inspector.GetName(g).split("::")[-1]
        if name in ("ground", "ground_visual"):
            sizes[name] = inspector.GetShape(g).width()
    meshcat.DeleteAddedControls()
    assert len(sizes) == 2 and min(sizes.values()) > 2 * 0.5 * 300.0


def test_recording_path_stays_over_the_drawn_ground(tmp_path):
    """A short walk that starts 2.8 m out (the old 6 m ground ended at 3 m): the recording's
    drawn ground contains the simulated base path, with room for the legs; the recording
    opens at time 0 (the robot at its start) and its camera sees the whole path."""
    sc = LocomotionScenario(duration=1.5, initial_xy=[2.8, 0.0], gait_start=0.2,
                            command=VelocityCommandConfig(velocity=[0.5, 0.0, 0.0],
                                                          start_time=0.2, acceleration=2.0))
    record = tmp_path / "walk.html"
    metrics, handles = simulate_locomotion(sc, record=record)
    assert not metrics["fell"]
    path = handles.logs["true_body"][:, :3]
    commands = scene_commands(record.read_text())

    ground, X_WG = scene_object(commands, "/ground_visual")
    assert ground["type"] == "BoxGeometry"
    lo = X_WG[:2, 3] - 0.5 * np.array([ground["width"], ground["height"]])
    hi = X_WG[:2, 3] + 0.5 * np.array([ground["width"], ground["height"]])
    legs = 0.5 * float(np.max(handles.robot.body_size[:2])) + 0.1  # the feet reach out
    assert np.all(path[:, :2] >= lo + legs) and np.all(path[:, :2] <= hi - legs), \
        (path[:, :2].min(0), path[:, :2].max(0), lo, hi)
    assert path[-1, 0] > 2.8 + 0.1  # it did walk (toward the old ground's edge)

    # Lines every metre over the whole ground (a moving view shows the motion).
    grid = [c for c in commands if c["type"] == "set_object"
            and c["path"] == GROUND_GRID_PATH]
    assert len(grid) == 1
    packed = grid[0]["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    x = np.frombuffer(packed.data, dtype=np.float32).reshape(-1, 3)  # a Float32Array
    np.testing.assert_allclose(x.min(0)[:2], lo, atol=1e-5)
    np.testing.assert_allclose(x.max(0)[:2], hi, atol=1e-5)
    assert len(x) == 2 * 2 * (2 * int(np.floor(0.5 * ground["width"])) + 1)

    X_WB = scene_pose(commands, "/panther/base")
    np.testing.assert_allclose(X_WB[:3, 3], path[0], atol=2e-3)  # opens at the start

    camera, target = scene_camera(commands)
    assert np.all(in_view(camera, target, path) < FIELD_OF_VIEW_DEG / 2)
    assert np.linalg.norm(camera - target) < 5.0  # not a speck


@pytest.mark.slow
def test_readme_run_recording_stays_over_the_drawn_ground(tmp_path):
    """The README's own run (trot-walk, 10 s: to x = 4.11 m, where the old ground ended at
    3 m): the recording's drawn ground holds the whole path."""
    record = tmp_path / "trot.html"
    metrics, handles = simulate_locomotion(LocomotionScenario(), record=record)
    path = handles.logs["true_body"][:, :3]
    assert metrics["distance_travelled_m"] > 4.0
    commands = scene_commands(record.read_text())
    ground, X_WG = scene_object(commands, "/ground_visual")
    half = 0.5 * np.array([ground["width"], ground["height"]])
    legs = 0.5 * float(np.max(handles.robot.body_size[:2])) + 0.1
    assert np.all(np.abs(path[:, :2] - X_WG[:2, 3]) <= half - legs)
    camera, target = scene_camera(commands)
    assert np.all(in_view(camera, target, path) < FIELD_OF_VIEW_DEG / 2)


def test_teleop_command_metrics_closed_form():
    t = np.arange(6) * 0.1
    c = np.zeros((6, 7))
    c[:, 0] = [0.0, 0.005, 0.02, 0.02, 0.02, 0.1]
    c[:, 2] = [0.0, 0.0, 0.0, 0.0, -0.3, -0.3]
    rows = metrics_mod.command_changes(t, c)
    np.testing.assert_allclose(rows, [[0.0, 0, 0, 0], [0.2, 0.02, 0, 0], [0.4, 0.02, 0, -0.3],
                                      [0.5, 0.1, 0, -0.3]])
    m = metrics_mod.teleop_command_metrics(t, c)
    np.testing.assert_allclose(m["teleop_max_abs_command"], [0.1, 0.0, 0.3])
    np.testing.assert_allclose(m["teleop_final_command"], [0.1, 0.0, -0.3])
    np.testing.assert_allclose(m["teleop_mean_command"], [np.mean(c[:, 0]), 0.0, -0.1])


def test_teleop_metrics_log_the_commands_received():
    """A gamepad held at half stick back before the run: the metrics hold the rate-limited
    command toward it, not the scenario's 0.5 m/s."""
    meshcat = quiet_meshcat()
    sc = LocomotionScenario(duration=0.4)
    meshcat._InjectWebsocketMessage(msgpack.packb(
        {"type": "gamepad", "name": "", "gamepad": {"index": 0, "button_values": [0.0],
                                                     "axes": [0.0, 0.5, 0.0, 0.0]}}))
    metrics, _ = simulate_locomotion(sc, meshcat=meshcat, teleop=True)
    meshcat.DeleteAddedControls()
    assert metrics["command_source"] == "teleop" and metrics["command_velocity"] is None
    # Target -0.5 (0.5 - 0.1) / 0.9 = -0.22 m/s, approached at 0.5 m/s^2 in steps of
    # 0.01 m/s every 0.02 s: 19 or 20 steps by the last sample at 0.4 s.
    final = metrics["teleop_final_command"]
    assert -0.2 - 1e-9 <= final[0] <= -0.19 + 1e-9
    assert final[1:] == [0.0, 0.0] and metrics["teleop_max_abs_command"][1:] == [0.0, 0.0]
    rows = np.array(metrics["teleop_commands"])
    assert rows[0, 1] == 0.0 and rows[-1, 1] == final[0] and len(rows) >= 10
    assert np.all(np.diff(rows[:, 0]) > 0)
    # The command line's summary says what was received.
    from panther_drake.cli.sim import summary

    line = [ln for ln in summary("trot-walk", metrics) if "largest command received" in ln]
    assert len(line) == 1 and f"{metrics['teleop_max_abs_command'][0]:.4g}, 0, 0" in line[0]


def test_a_recording_does_not_announce_a_server(tmp_path, capsys, caplog):
    """``panther sim ... --record`` serves nothing live: no "listening" line, no URL."""
    from panther_drake.cli import main

    record = tmp_path / "stand.html"
    with caplog.at_level(logging.INFO, logger="drake"):
        assert main(["sim", "stand", "--duration", "0.05", "--record", str(record),
                     "--quiet"]) == 0
    out = capsys.readouterr()
    assert record.stat().st_size > 100_000
    assert not [r for r in caplog.records if "listening" in r.getMessage()]
    assert "listening" not in out.err + out.out and "http://" not in out.err + out.out


def test_a_live_scene_is_announced_once(capsys, caplog):
    """``panther sim ... --meshcat`` serves the scene live: its address, once."""
    from panther_drake.cli import main

    with caplog.at_level(logging.INFO, logger="drake"):
        assert main(["sim", "stand", "--duration", "0.05", "--meshcat", "--quiet"]) == 0
    out = capsys.readouterr()
    assert not [r for r in caplog.records if "listening" in r.getMessage()]
    assert len(re.findall(r"Meshcat: http://\S+", out.err)) == 1
