"""add_control_stack: the wiring of Fig. 3.7, and Panther standing for 2 s on the full
stack (sensors, estimator in the loop, FSM, swing, observer, joint controller, friction)
with a stand-in for the MPC."""

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from panther_drake.control import gait
from panther_drake.estimation.sensors import SensorConfig
from panther_drake.math.so3 import hat, log_so3
from panther_drake.reference import gait_reference
from panther_drake.robots.loading import panther_model, state_layout
from panther_drake.sim import plant as plant_util
from panther_drake.sim.locomotion import add_control_stack
from panther_drake.sim.metrics import base_tilt
from panther_drake.sim.scenario import ControlStackConfig, PlantConfig
from panther_drake.systems.state_estimator import GroundTruthState

HORIZON = 6


class EqualShareStance(LeafSystem):
    """Stand-in for the RF-MPC (same port names, periodic at f_MPC = 250 Hz, Table B.2,
    forces held in its discrete state): mg/4 per stance foot at the nominal stance,
    corrected by a PD on the estimated position, attitude and velocity towards the
    GaitScheduler's reference, the wrench distributed over the stance feet at the
    reference's foot positions (least squares).  Test scaffolding only."""

    def __init__(self, mass: float, horizon: int = HORIZON):
        super().__init__()
        self._mass = mass
        self._n = horizon
        self.DeclareVectorInputPort("body_state", 18)
        self.DeclareVectorInputPort("contact_schedule", 4 * horizon)
        self.DeclareVectorInputPort("reference", gait_reference.reference_size(horizon))
        f0 = np.tile([0.0, 0.0, mass * 9.81 / 4], 4)
        self._forces = self.DeclareDiscreteState(f0)
        self.DeclarePeriodicDiscreteUpdateEvent(1 / 250, 0.0, self._update)
        self.DeclareStateOutputPort("stance_forces", self._forces)

    def _update(self, context, discrete_state):
        x = self.GetInputPort("body_state").Eval(context)
        stance = self.GetInputPort("contact_schedule").Eval(context)[:4] > 0.5
        ref = gait_reference.unpack_reference(self.GetInputPort("reference").Eval(context),
                                              self._n)
        m = self._mass
        R = x[6:15].reshape(3, 3, order="F")
        force = m * (np.array([0.0, 0.0, 9.81]) + np.array([20.0, 20.0, 100.0])
                     * (ref["p"][0] - x[:3]) - np.array([5.0, 5.0, 20.0]) * x[3:6])
        torque = -20.0 * (R @ log_so3(ref["R"][0].T @ R)) - 1.0 * (R @ x[15:18])
        A = np.zeros((6, 12))
        for i in np.where(stance)[0]:
            A[:3, 3 * i: 3 * i + 3] = np.eye(3)
            A[3:, 3 * i: 3 * i + 3] = hat(ref["p_feet"][0, i] - x[:3])
        discrete_state.set_value(self._forces, np.linalg.pinv(A) @ np.r_[force, torque])


ROBOT = panther_model()


def build(config=None, mpc=None, gait_params=None, ground_truth=False):
    """Panther and the stack with ``mpc`` (default the stand-in) and a constant command:
    stand still at the nominal height."""
    builder = DiagramBuilder()
    plant, _, model = plant_util.add_quadruped(builder, PlantConfig(), ROBOT)
    command = builder.AddSystem(ConstantVectorSource(
        gait_reference.default_command(ROBOT.nominal_height)))
    stack = add_control_stack(builder, plant, model, ROBOT, config or ControlStackConfig(),
                              gait_params or gait.stand(), 0.3,
                              mpc or EqualShareStance(ROBOT.mass), HORIZON, 0.08,
                              command.get_output_port(), ground_truth)
    return builder, plant, model, stack, ROBOT


def _truth(builder, plant, model):
    truth = builder.AddSystem(GroundTruthState(state_layout(plant, model, ROBOT.joint_names)))
    builder.Connect(plant.get_state_output_port(model), truth.GetInputPort("plant_state"))
    return truth



def _standing_simulator(builder, plant, model, params):
    """Builds the diagram and a simulator whose robot starts in the nominal stance."""
    sim = Simulator(builder.Build())
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetFreeBodyPose(pctx, plant.GetBodyByName("base", model),
                          RigidTransform([0.0, 0.0, params.nominal_height + 0.002]))
    for name, q in zip(params.joint_names, params.nominal_joint_angles, strict=True):
        plant.GetJointByName(name, model).set_angle(pctx, q)
    return sim, ctx

def test_structure_and_port_checks():
    builder, _, _, stack, _ = build()
    names = {s.get_name() for s in builder.GetSystems()}
    assert {"sensors", "leg_kinematics", "state_estimator", "gait_scheduler",
            "swing_controller", "contact_observer", "joint_controller",
            "actuator_friction"} <= names
    assert stack.body_state.get_system() is stack.estimator  # the estimate, not the truth
    diagram = builder.Build()
    assert diagram.GetSubsystemByName("gait_scheduler").GetOutputPort(
        "contact_schedule").size() == 4 * HORIZON
    # Ground-truth switch, and an MPC missing a port.
    _, _, _, truth_stack, _ = build(ground_truth=True)
    assert isinstance(truth_stack.ground_truth, GroundTruthState)
    assert truth_stack.body_state.get_system() is truth_stack.ground_truth

    class NoReference(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("body_state", 18)
            self.DeclareVectorOutputPort("stance_forces", 12, lambda c, o: None)

    with pytest.raises(ValueError, match="contact_schedule"):
        build(mpc=NoReference())


def test_stands_on_the_full_stack_with_the_estimator_in_the_loop():
    builder, plant, model, stack, params = build()
    truth = _truth(builder, plant, model)
    true_log = plant_util.add_logger(builder, truth.GetOutputPort("body_state"), 1e-2, "t")
    est_log = plant_util.add_logger(builder, stack.body_state, 1e-2, "e")
    q_log = plant_util.add_logger(builder, plant.get_state_output_port(model), 1e-2, "q")
    sim, ctx = _standing_simulator(builder, plant, model, params)
    sim.AdvanceTo(2.0)
    true_x = true_log.FindLog(ctx).data().T
    est_x = est_log.FindLog(ctx).data().T
    q = q_log.FindLog(ctx).data().T
    n = min(len(true_x), len(est_x))
    height_err = np.abs(true_x[:, 2] - params.nominal_height).max()
    tilt = base_tilt(q[:, :4]).max()
    v_rms = np.sqrt(np.mean((est_x[:n, 3:6] - true_x[:n, 3:6]) ** 2, axis=0))
    drift = np.linalg.norm(true_x[-1, :2])
    print(f"stand on stack: max height error {height_err * 1e3:.1f} mm, max tilt "
          f"{tilt:.4f} rad, xy drift {drift * 1e3:.1f} mm, estimator v RMS {v_rms} m/s")
    assert height_err < 0.01 and tilt < 0.05 and drift < 0.02  # it did not fall
    assert np.all(v_rms < 0.01)


def test_config_loads_from_yaml():
    text = """
sensors: {seed: 5, accel_noise: 0.1}
estimator: {filter: {k_velocity: [5.0, 5.0, 10.0], ground_height: null}}
scheduler: {max_yaw_error: 0.3, impulse_scaling: true}
"""
    cfg = yaml_load_typed(schema=ControlStackConfig, data=text,
                          defaults=ControlStackConfig()).validate()
    assert cfg.sensors.seed == 5 and cfg.sensors.gyro_noise == SensorConfig().gyro_noise
    assert cfg.estimator.filter.ground_height is None
    assert cfg.scheduler.max_yaw_error == 0.3 and cfg.scheduler.impulse_scaling
    bad = yaml_load_typed(schema=ControlStackConfig, data="sensors: {rate: -1.0}",
                          defaults=ControlStackConfig())
    with pytest.raises(ValueError, match="rate"):
        bad.validate()
    # Fields that belong to the scenario (the gait, its start, the command) are not the
    # stack's: YAML naming them is an error, not silently ignored.
    for text in ("gait: {start_time: 0.5}", "command: [0.5, 0, 0, 0.2, 0, 0, 0]",
                 "ground_truth: true"):
        with pytest.raises(RuntimeError):
            yaml_load_typed(schema=ControlStackConfig, data=text,
                            defaults=ControlStackConfig())


@pytest.mark.slow
def test_trots_in_place_on_the_full_stack():
    """Walking trot (Table B.2 timing) in place for 1.5 s with the stand-in MPC: swing legs,
    the FSM and the estimator in the loop keep the body level."""
    builder, plant, model, stack, params = build(gait_params=gait.trot_walk())
    truth = _truth(builder, plant, model)
    true_log = plant_util.add_logger(builder, truth.GetOutputPort("body_state"), 1e-2, "t")
    est_log = plant_util.add_logger(builder, stack.body_state, 1e-2, "e")
    c_log = plant_util.add_logger(builder, stack.scheduler.GetOutputPort("contact_state"), 1e-2,
                                  "c")
    sim, ctx = _standing_simulator(builder, plant, model, params)
    sim.AdvanceTo(1.5)
    true_x = true_log.FindLog(ctx).data().T
    est_x = est_log.FindLog(ctx).data().T
    contact = c_log.FindLog(ctx).data().T
    n = min(len(true_x), len(est_x))
    assert np.any(contact.sum(axis=1) == 2)  # it trotted
    R = true_x[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1, 1))
    v_rms = np.sqrt(np.mean((est_x[:n, 3:6] - true_x[:n, 3:6]) ** 2, axis=0))
    print(f"trot in place: max |roll| {np.abs(roll).max():.3f}, max |pitch| "
          f"{np.abs(pitch).max():.3f} rad, estimator v RMS {v_rms} m/s")
    assert np.abs(roll).max() < 0.06 and np.abs(pitch).max() < 0.06
    assert np.abs(true_x[:, 2] - params.nominal_height).max() < 0.015
    assert np.all(v_rms < 0.03)


class BodyProbe(LeafSystem):
    """Stand-in MPC that outputs no force: only its ``body_state`` input is read."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("body_state", 18)
        self.DeclareVectorInputPort("contact_schedule", 4 * HORIZON)
        self.DeclareVectorInputPort("reference", gait_reference.reference_size(HORIZON))
        self.DeclareVectorOutputPort("stance_forces", 12, lambda c, o: o.SetZero())


@pytest.mark.parametrize("centroidal", [False, True])
def test_the_mpc_sees_the_centroidal_rate_when_asked(centroidal):
    """``mpc_centroidal_rate``: the MPC's body state is the CentroidalBodyState's (the
    estimate, the encoders and the scheduler's contact state in); the other systems keep
    the estimate."""
    probe = BodyProbe()
    builder, plant, model, stack, params = build(
        ControlStackConfig(mpc_centroidal_rate=centroidal), mpc=probe)
    assert stack.body_state.get_system() is stack.estimator
    names = {s.get_name() for s in builder.GetSystems()}
    assert ("mpc_centroidal_rate" in names) == centroidal
    sim, ctx = _standing_simulator(builder, plant, model, params)
    sim.AdvanceTo(0.003)
    seen = probe.get_input_port(0).Eval(probe.GetMyContextFromRoot(ctx))
    source = (sim.get_system().GetSubsystemByName("mpc_centroidal_rate") if centroidal
              else stack.estimator)
    np.testing.assert_array_equal(
        seen, source.GetOutputPort("body_state").Eval(source.GetMyContextFromRoot(ctx)))


def test_centroidal_body_state_counts_the_swing_legs_only_when_asked():
    """CentroidalBodyState: ``w_B + I^-1 L_legs`` of the legs' joint rates; with
    ``swing_legs_only`` the stance legs' rates (contact_state 1) are left out."""
    from panther_drake.dynamics.centroidal import centroidal_rate
    from panther_drake.systems.centroidal import CentroidalBodyState

    rng = np.random.default_rng(1)
    body = np.r_[0.0, 0.0, 0.2, 0.3, 0.0, 0.0, np.eye(3).ravel(), 0.1, -0.2, 0.05]
    q = np.asarray(ROBOT.nominal_joint_angles, dtype=float) + rng.uniform(-0.2, 0.2, 12)
    v = rng.uniform(-6.0, 6.0, 12)
    contact = np.array([1.0, 0.0, 0.0, 1.0])
    args = (np.asarray(ROBOT.nominal_joint_angles, dtype=float), ROBOT.mass,
            np.linalg.inv(ROBOT.inertia_B))
    all_legs = centroidal_rate(ROBOT.legs, body, q, v, *args)
    v_swing = v * np.repeat(contact < 0.5, 3)
    swing_only = centroidal_rate(ROBOT.legs, body, q, v_swing, *args)
    assert np.abs(all_legs[15:18] - swing_only[15:18]).max() > 1e-3
    assert np.abs(swing_only[15:18] - body[15:18]).max() > 1e-3
    for flag, expected in ((False, all_legs), (True, swing_only)):
        system = CentroidalBodyState(ROBOT, swing_legs_only=flag)
        ctx = system.CreateDefaultContext()
        system.GetInputPort("body_state").FixValue(ctx, body)
        system.GetInputPort("joint_state").FixValue(ctx, np.r_[q, v])
        assert system.HasInputPort("contact_state") == flag
        if flag:
            system.GetInputPort("contact_state").FixValue(ctx, contact)
        np.testing.assert_allclose(system.GetOutputPort("body_state").Eval(ctx), expected,
                                   atol=1e-14)
