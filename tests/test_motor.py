"""The DC motors' torque-speed line: the pure core (motoring against braking, the ends of the
line) and the plant-side system on a one-joint plant (a rotor driven at stall torque tends
to the no-load speed and no further; braking stops it at the full torque)."""

import numpy as np
import pytest
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from panther_drake.robots.actuator import available_torque
from panther_drake.robots.panther import PantherParams
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlantConfig
from panther_drake.systems.actuator import MotorTorqueSpeed

TAU_MAX = PantherParams().leg_torque_limit  # Table 2.1, max. HIP/KNEE torque
W_MAX = PantherParams().leg_speed_limit  # Table 2.1, max. HIP/KNEE speed


def test_zero_speed_gives_the_full_torque_either_way():
    tau = np.array([TAU_MAX, -TAU_MAX, 3.0, -3.0, 2 * TAU_MAX, -2 * TAU_MAX])
    np.testing.assert_array_equal(available_torque(tau, 0.0, TAU_MAX, W_MAX),
                                  np.clip(tau, -TAU_MAX, TAU_MAX))


def test_motoring_falls_linearly_to_zero_at_the_rated_speed():
    for frac in (0.25, 0.5, 0.9):
        w = frac * W_MAX
        limit = TAU_MAX * (1.0 - frac)
        assert available_torque(TAU_MAX, w, TAU_MAX, W_MAX) == pytest.approx(limit, rel=1e-12)
        assert available_torque(-TAU_MAX, -w, TAU_MAX, W_MAX) == pytest.approx(-limit,
                                                                               rel=1e-12)
        small = 0.5 * limit  # below the line: passed through
        assert available_torque(small, w, TAU_MAX, W_MAX) == small
    assert available_torque(TAU_MAX, W_MAX, TAU_MAX, W_MAX) == 0.0
    assert available_torque(-1.0, -1.5 * W_MAX, TAU_MAX, W_MAX) == 0.0  # beyond: none


def test_braking_keeps_the_full_torque():
    for w in (0.5 * W_MAX, W_MAX, 2.0 * W_MAX):
        assert available_torque(-TAU_MAX, w, TAU_MAX, W_MAX) == -TAU_MAX
        assert available_torque(TAU_MAX, -w, TAU_MAX, W_MAX) == TAU_MAX
        assert available_torque(-3 * TAU_MAX, w, TAU_MAX, W_MAX) == -TAU_MAX


def test_per_joint_limits_and_bad_input():
    out = available_torque([8.0, 8.0], [40.0, 40.0], [8.41, 9.811], [79.8, 33.4])
    # ABAD's line at 40 rad/s: 8.41 (1 - 40 / 79.8) = 4.19 N m; the knee's is past 33.4
    np.testing.assert_allclose(out, [8.41 * (1 - 40 / 79.8), 0.0], rtol=1e-12)
    assert available_torque(5.0, 1e3, 9.811, np.inf) == 5.0  # no speed limit
    with pytest.raises(ValueError, match="NaN or inf"):
        available_torque([np.nan], [0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="positive"):
        available_torque(1.0, 0.0, 1.0, 0.0)


def _rotor(motor: bool, command: float, v0: float = 0.0, duration: float = 0.5):
    """A disc on a vertical revolute joint (gravity does no work on it) with the Panther
    knee's limits, driven by a constant command (N m) through :func:`add_actuation`;
    returns the joint speed (rad/s) logged every 1 ms."""
    builder = DiagramBuilder()
    plant, _ = plant_util.add_plant(builder, PlantConfig(ground=False))
    inertia = 0.01  # kg m^2 about the axis, chosen: the line's time constant 34 ms
    body = plant.AddRigidBody("rotor", SpatialInertia(
        1.0, np.zeros(3), UnitInertia(inertia, inertia, inertia)))
    model = body.model_instance()
    joint = plant.AddJoint(RevoluteJoint("spin", plant.world_frame(), body.body_frame(),
                                         [0.0, 0.0, 1.0]))
    joint.set_velocity_limits([-W_MAX], [W_MAX])
    plant.AddJointActuator("spin_motor", joint, TAU_MAX)
    plant.Finalize()
    source = builder.AddSystem(ConstantVectorSource([command]))
    systems = plant_util.add_actuation(builder, plant, model, source.get_output_port(), motor)
    assert (systems[0] is not None) == motor and systems[1] is None
    logger = plant_util.add_logger(builder, plant.get_state_output_port(model), 1e-3, "log")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(ctx), [v0])
    sim.AdvanceTo(duration)
    return logger.FindLog(ctx).sample_times(), logger.FindLog(ctx).data()[1]


def test_motor_limits_from_the_urdf():
    from pydrake.multibody.plant import MultibodyPlant

    from panther_drake.robots import loading
    plant = MultibodyPlant(1e-3)
    model = loading.load_hopper_r1(plant)
    plant.Finalize()
    tau, w = plant_util.motor_limits(plant, model)
    np.testing.assert_array_equal(tau, [10.0, 10.0])  # R1's own limit (Section 5.4.5)
    np.testing.assert_array_equal(w, [W_MAX, W_MAX])


def test_rotor_at_stall_torque_tends_to_the_no_load_speed():
    t, w = _rotor(True, TAU_MAX)
    assert np.all(w <= W_MAX) and w[-1] > 0.99 * W_MAX
    # the line's first-order response: w = W_MAX (1 - exp(-t / T)), T = I W_MAX / TAU_MAX
    T = 0.01 * W_MAX / TAU_MAX
    k = np.searchsorted(t, T)
    assert w[k] == pytest.approx(W_MAX * (1 - np.exp(-t[k] / T)), rel=0.05)
    t_off, w_off = _rotor(False, TAU_MAX)
    assert w_off[-1] == pytest.approx(TAU_MAX / 0.01 * t_off[-1], rel=0.01)  # no line: 490


def test_rotor_brakes_at_the_full_torque():
    """From the no-load speed, the opposite stall torque stops the rotor in I w / tau."""
    t, w = _rotor(True, -TAU_MAX, v0=W_MAX, duration=0.1)
    t_stop = t[np.argmax(w <= 0.0)]
    assert t_stop == pytest.approx(0.01 * W_MAX / TAU_MAX, abs=2e-3)


def test_system_ports_and_bad_limits():
    system = MotorTorqueSpeed([TAU_MAX, 8.41], [W_MAX, 79.8])
    assert system.GetInputPort("joint_state").size() == 4
    ctx = system.CreateDefaultContext()
    system.GetInputPort("joint_torques").FixValue(ctx, [TAU_MAX, -8.41])
    system.GetInputPort("joint_state").FixValue(ctx, [0.0, 0.0, 0.5 * W_MAX, -39.9])
    np.testing.assert_allclose(system.GetOutputPort("actuation").Eval(ctx),
                               [0.5 * TAU_MAX, -0.5 * 8.41])
    with pytest.raises(ValueError, match="positive"):
        MotorTorqueSpeed([1.0], [0.0])
    with pytest.raises(ValueError, match="one length"):
        MotorTorqueSpeed([1.0, 1.0], [1.0])


def test_panther_stack_and_planar_stand_carry_the_motors():
    """The locomotion stack, the maneuvers' and the planar stand put the motors between
    the controller and the plant (Table 2.1's limits for Panther), and the switch
    ``plant.motor_torque_speed`` takes them out."""
    import dataclasses

    from panther_drake.sim.locomotion import make_locomotion_diagram
    from panther_drake.sim.planar import make_planar_diagram
    from panther_drake.sim.scenario import LocomotionScenario, PlanarScenario

    d = make_locomotion_diagram(LocomotionScenario())
    motor = d.stack.motor
    assert motor is not None and d.stack.friction is not None
    ctx = motor.CreateDefaultContext()
    motor.GetInputPort("joint_torques").FixValue(ctx, np.full(12, 20.0))
    motor.GetInputPort("joint_state").FixValue(ctx, np.r_[np.zeros(12), np.full(12, 16.7)])
    np.testing.assert_allclose(motor.GetOutputPort("actuation").Eval(ctx),
                               np.tile([8.41 * (1 - 16.7 / 79.8), 0.5 * TAU_MAX,
                                        0.5 * TAU_MAX], 4))  # Table 2.1: ABAD, HIP, KNEE
    off = LocomotionScenario()
    off = dataclasses.replace(off, plant=dataclasses.replace(off.plant,
                                                             motor_torque_speed=False))
    assert make_locomotion_diagram(off).stack.motor is None
    planar = make_planar_diagram(PlanarScenario())
    names = [s.get_name() for s in planar.diagram.GetSystems()]
    assert "motor_torque_speed" in names
