"""Live use of the locomotion diagram: the teleoperated command from Meshcat
(gamepad, keys, sliders) and the reference ghost drawn beside the robot."""

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from panther_drake.reference import gait_reference
from panther_drake.robots.description import example_robot_data_dir
from panther_drake.robots.loading import robot_model
from panther_drake.sim.locomotion import make_locomotion_diagram
from panther_drake.sim.run import run_scenario
from panther_drake.sim.scenario import LocomotionScenario, ScenarioError, named_scenario
from panther_drake.systems.ghost import GHOST_PATH, reference_pose
from panther_drake.systems.teleop import (
    CONTROLS,
    STOP_BUTTON,
    TeleopCommand,
    TeleopConfig,
    gamepad_target,
    key_label,
    rate_limit,
)

msgpack = pytest.importorskip("msgpack")


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def inject(meshcat: Meshcat, message: dict) -> None:
    """What a browser sends (a key press clicks its button; a gamepad reports its axes)."""
    meshcat._InjectWebsocketMessage(msgpack.packb(message))


def test_gamepad_target_closed_form():
    top = np.array([0.5, 0.3, 1.0])
    # Full forward (stick up), half right, no turn; 0.1 deadzone rescaled.
    np.testing.assert_allclose(gamepad_target([0.55, -1.0, 0.0, 0.0], top, 0.1),
                               [0.5, -0.3 * 0.45 / 0.9, 0.0])
    np.testing.assert_allclose(gamepad_target([0.05, 0.09, -0.08], top, 0.1), 0.0)
    np.testing.assert_allclose(gamepad_target([0.0, 0.0, -2.0, 0.0], top, 0.1), [0, 0, 1.0])
    np.testing.assert_allclose(gamepad_target([np.nan], top, 0.1), 0.0)  # short, NaN


def test_rate_limit_closed_form():
    np.testing.assert_allclose(rate_limit(np.zeros(3), [1.0, -1.0, 0.001], [0.5, 0.5, 1.0],
                                          0.02), [0.01, -0.01, 0.001])


def test_bad_teleop_config():
    with pytest.raises(ValueError, match="max_command"):
        TeleopConfig(max_command=(0.5, 0.0, 1.0)).validate()


def command_after(system: TeleopCommand, context, seconds: float) -> np.ndarray:
    simulator = Simulator(system, context)
    simulator.AdvanceTo(context.get_time() + seconds)
    return system.get_output_port().Eval(context)


def test_sliders_keys_and_gamepad_drive_the_command(meshcat):
    config = TeleopConfig()
    system = TeleopCommand(meshcat, height=0.2, config=config)
    context = system.CreateDefaultContext()
    out = system.get_output_port().Eval(context)
    assert out.shape == (gait_reference.COMMAND_SIZE,)
    np.testing.assert_allclose(out, [0, 0, 0, 0.2, 0, 0, 0])

    # Two presses of W and one of Q: the sliders step; the output follows within the
    # acceleration limit (0.5 m/s^2: 0.2 m/s after 0.4 s, 0.25 rad/s after 0.25 s).
    forward, _, turn = (name for name, *_ in CONTROLS)
    for label in (f"{forward} + (W)", f"{forward} + (W)", f"{turn} + (Q)"):
        inject(meshcat, {"type": "button", "name": label})
    out = command_after(system, context, 0.2)
    assert meshcat.GetSliderValue(forward) == pytest.approx(0.2)
    assert meshcat.GetSliderValue(turn) == pytest.approx(0.25)
    assert 0.09 < out[0] < 0.11  # rising at 0.5 m/s^2
    out = command_after(system, context, 0.4)
    np.testing.assert_allclose(out[:3], [0.2, 0.0, 0.25], atol=1e-9)

    # A slider set in the browser is the target too.
    inject(meshcat, {"type": "slider", "name": forward, "value": -0.1})
    np.testing.assert_allclose(command_after(system, context, 1.0)[0], -0.1, atol=1e-9)

    # Space stops; a connected gamepad then takes over from the sliders.
    inject(meshcat, {"type": "button", "name": STOP_BUTTON})
    np.testing.assert_allclose(command_after(system, context, 1.0)[:3], 0.0, atol=1e-9)
    inject(meshcat, {"type": "gamepad", "name": "",
                     "gamepad": {"index": 0, "button_values": [0.0],
                                 "axes": [0.0, -1.0, 0.0, 0.0]}})
    np.testing.assert_allclose(command_after(system, context, 2.0)[:3],
                               [config.max_command[0], 0.0, 0.0], atol=1e-9)
    meshcat.DeleteAddedControls()


def test_key_label():
    assert key_label("KeyW") == "W" and key_label("Space") == "Space"


def test_teleop_needs_meshcat_and_a_locomotion_scenario(meshcat):
    with pytest.raises(ScenarioError, match="Meshcat"):
        make_locomotion_diagram(LocomotionScenario(duration=1.0), teleop=True)
    with pytest.raises(ScenarioError, match="locomotion"):
        run_scenario("stand", meshcat=meshcat, teleop=True)
    with pytest.raises(ScenarioError, match="live Meshcat"):
        run_scenario("trot-walk", teleop=True)


def test_teleop_diagram_uses_the_teleop_command(meshcat):
    handles = make_locomotion_diagram(LocomotionScenario(duration=1.0), meshcat=meshcat,
                                           teleop=True)
    assert isinstance(handles.command, TeleopCommand)
    context = handles.diagram.CreateDefaultContext()
    command = handles.command.get_output_port().Eval(
        handles.command.GetMyContextFromRoot(context))
    assert command[3] == pytest.approx(handles.nominal_height)
    meshcat.DeleteAddedControls()


def test_reference_pose_closed_form():
    X = RigidTransform(RollPitchYaw(0.1, -0.2, 0.7), [0.3, -0.1, 0.2])
    reference = np.zeros(gait_reference.reference_size(3))
    reference[0:3] = X.translation()
    reference[6:15] = X.rotation().matrix().reshape(-1, order="F")
    np.testing.assert_allclose(reference_pose(reference).GetAsMatrix4(), X.GetAsMatrix4(),
                               atol=1e-12)
    with pytest.raises(ValueError, match="rotation"):
        reference_pose(np.zeros(18))


def test_ghost_follows_the_reference_in_a_run(meshcat):
    """A short trot with Meshcat: the ghost is drawn at the scheduler's reference pose,
    near the robot's base."""
    handles = make_locomotion_diagram(LocomotionScenario(duration=0.3), meshcat=meshcat)
    simulator = Simulator(handles.diagram)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context)
    simulator.AdvanceTo(0.3)
    reference = handles.stack.scheduler.GetOutputPort("reference").Eval(
        handles.stack.scheduler.GetMyContextFromRoot(context))
    packed = msgpack.unpackb(meshcat._GetPackedTransform(GHOST_PATH))
    drawn = np.asarray(packed["matrix"]).reshape(4, 4, order="F")
    # The last publish was at most one period (1/64 s) ago.
    np.testing.assert_allclose(drawn[:3, 3], reference[:3], atol=5e-3)
    base = handles.plant.GetBodyByName("base", handles.model)
    X_WB = handles.plant.EvalBodyPoseInWorld(handles.plant.GetMyContextFromRoot(context), base)
    assert np.linalg.norm(drawn[:3, 3] - X_WB.translation()) < 0.03


@pytest.mark.skipif(example_robot_data_dir() is None,
                    reason="example-robot-data is not installed")
def test_teleop_drives_another_robot():
    """``--teleop --robot go1``: the keys drive Go1's trot, at Go1's own standing height,
    and the robot walks forward without falling."""
    meshcat = Meshcat()  # its own: the module's has a gamepad connected, which overrides keys
    robot = robot_model("go1")
    scenario = named_scenario("trot-walk", robot=robot, duration=2.0)
    handles = make_locomotion_diagram(scenario, meshcat=meshcat, robot=robot, teleop=True)
    assert handles.nominal_height == pytest.approx(robot.nominal_height)
    forward = CONTROLS[0][0]
    for _ in range(2):  # two presses of W: 0.2 m/s
        inject(meshcat, {"type": "button", "name": f"{forward} + (W)"})
    simulator = Simulator(handles.diagram)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context)
    x0 = handles.plant.EvalBodyPoseInWorld(
        handles.plant.GetMyContextFromRoot(context),
        handles.plant.GetBodyByName(robot.description.base_link, handles.model)).translation()
    simulator.AdvanceTo(2.0)
    plant_context = handles.plant.GetMyContextFromRoot(context)
    base = handles.plant.GetBodyByName(robot.description.base_link, handles.model)
    X_WB = handles.plant.EvalBodyPoseInWorld(plant_context, base)
    command = handles.command.get_output_port().Eval(
        handles.command.GetMyContextFromRoot(context))
    np.testing.assert_allclose(command[:4], [0.2, 0.0, 0.0, robot.nominal_height], atol=1e-9)
    # Rising at 0.5 m/s^2 to 0.2 m/s in 0.4 s, then 0.2 m/s: 0.36 m in 2 s when tracked.
    assert X_WB.translation()[0] - x0[0] > 0.7 * 0.36
    assert X_WB.translation()[2] > 0.6 * robot.nominal_height
    assert abs(RollPitchYaw(X_WB.rotation()).pitch_angle()) < 0.1
    meshcat.DeleteAddedControls()
