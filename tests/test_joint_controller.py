"""The joint controller of Fig. 3.7: -J^T R^T f on stance legs, swing torques per the
schedule, friction compensation (2.20), Table 2.1 limits; the plant-side friction of
ActuatorFriction against the compensation; and the commanded foot forces on a plant."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from panther_drake.control.joint import JointControllerConfig, joint_torques
from panther_drake.robots import kinematics
from panther_drake.robots.actuator import FrictionParams, actuator_output
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import LEG_NAMES
from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import PlantConfig
from panther_drake.systems.actuator import ActuatorFriction
from panther_drake.systems.joint import JointController
from panther_drake.systems.leg_kinematics import LegKinematics

MODEL = panther_model()
R = RotationMatrix(RollPitchYaw(0.1, -0.2, 0.5)).matrix()
F = np.array([1.0, -2.0, 13.0, 0.5, 0.5, 14.0, -1.0, 0.0, 12.0, 0.0, 1.5, 15.0])
LIMITS = np.tile([8.41, 9.811, 9.811], 4)  # Table 2.1


def x18_of(R_WB, p=(0.0, 0.0, 0.2)):
    return np.r_[p, np.zeros(3), R_WB.flatten(order="F"), np.zeros(3)]


def kinematics_of(q, v=None):
    out = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, q, np.zeros(12) if v is None else v, out)
    return out


def sat(omega, thr):
    """The relaxed sign function (2.21) (continuous middle branch omega / thr)."""
    return np.clip(np.asarray(omega) / thr, -1.0, 1.0)


def run(x18, k84, v, forces, swing, contact, config=None, limits=LIMITS):
    out = np.empty(12)
    joint_torques(x18, k84, v, forces, swing, contact, limits,
                  (config or JointControllerConfig()).compensation(), out)
    return out


def test_model_limits_are_table_2_1():
    np.testing.assert_allclose(MODEL.effort_limit, LIMITS, rtol=1e-12)


def test_stance_torques_are_minus_jt_rt_f_and_swing_legs_take_their_torques():
    q = MODEL.nominal_joint_angles + 0.1
    k84 = kinematics_of(q)
    J = kinematics.unpack_kinematics(k84)["J"]
    swing = np.linspace(-1.0, 1.0, 12)
    contact = np.array([1.0, 0.0, 0.0, 1.0])
    off = JointControllerConfig(compensate_friction=False)
    tau = run(x18_of(R), k84, np.zeros(12), F, swing, contact, off)
    for i in range(4):
        leg = slice(3 * i, 3 * i + 3)
        expected = -J[i].T @ R.T @ F[leg] if contact[i] else swing[leg]
        np.testing.assert_allclose(tau[leg], expected, rtol=1e-14, atol=1e-15)
    # The mapping's virtual work: the joints' power equals the power of -f on the feet
    # moving at R v_BF (the foot velocity relative to the body, in W).
    rng = np.random.default_rng(0)
    v = rng.normal(size=12)
    v_BF = kinematics.unpack_kinematics(kinematics_of(q, v))["v_BF"]
    tau = run(x18_of(R), k84, v, F, swing, np.ones(4), off)
    assert tau @ v == pytest.approx(-sum(F[3 * i: 3 * i + 3] @ (R @ v_BF[i])
                                         for i in range(4)), rel=1e-12)


@pytest.mark.parametrize("load_abs", [False, True])
def test_friction_compensation_2_20_and_the_limits(load_abs):
    """tau_out = tau + (c1 + c2 tau) sat(omega) (2.20) (``|tau|`` in the load term when
    configured), then clipped at Table 2.1's limits."""
    cfg = JointControllerConfig(friction_c1=0.1, friction_c2=0.05, friction_omega_thr=0.5,
                                friction_load_abs=load_abs)
    q = MODEL.nominal_joint_angles
    k84 = kinematics_of(q)
    v = np.linspace(-2.0, 2.0, 12)  # through the threshold: every branch of sat
    swing = np.linspace(3.0, -3.0, 12)
    motor = run(x18_of(R), k84, v, F, swing, np.zeros(4),
                JointControllerConfig(compensate_friction=False))
    np.testing.assert_array_equal(motor, swing)
    tau = run(x18_of(R), k84, v, F, swing, np.zeros(4), cfg)
    load = np.abs(swing) if load_abs else swing
    np.testing.assert_allclose(tau, swing + (0.1 + 0.05 * load) * sat(v, 0.5), rtol=1e-14)
    # Standing still: no friction, whatever the torque.
    np.testing.assert_array_equal(run(x18_of(R), k84, np.zeros(12), F, swing, np.zeros(4),
                                      cfg), swing)
    # Saturation at the limits.
    big = run(x18_of(R), k84, v, 100 * F, 100 * swing, np.array([1.0, 0.0, 1.0, 0.0]), cfg)
    assert np.all(np.abs(big) <= LIMITS) and np.any(np.abs(big) == 9.811) \
        and np.any(np.abs(big) == 8.41)


def test_bad_inputs_and_configs_raise():
    k84 = kinematics_of(MODEL.nominal_joint_angles)
    forces = F.copy()
    forces[4] = np.nan
    with pytest.raises(ValueError, match="joint controller: an input contains NaN"):
        run(x18_of(R), k84, np.zeros(12), forces, np.zeros(12), np.ones(4))
    with pytest.raises(ValueError, match="omega_thr"):
        JointControllerConfig(friction_omega_thr=0.0)
    with pytest.raises(ValueError, match="finite"):
        JointControllerConfig(friction_c1=np.inf)


def test_plant_side_friction_against_the_compensation():
    """The plant's friction, ``tau - (c1 + c2 |tau|) sat(omega)``, against the
    controller's compensation of the same constants: while driving forward, the delivered
    torque is off only by ``c2 (c1 + c2 tau)`` (the model is linear in the commanded torque), far
    less than the uncompensated loss; while braking the friction still opposes the
    motion; at rest nothing is lost."""
    fr = FrictionParams(c1=0.2, c2=0.1, omega_thr=0.5)
    cfg = JointControllerConfig(friction_c1=fr.c1, friction_c2=fr.c2,
                                friction_omega_thr=fr.omega_thr)
    v = np.full(12, 2.0)  # beyond omega_thr: sat = 1
    tau = np.linspace(0.1, 2.0, 12)  # driving: same sign as v
    k84 = kinematics_of(MODEL.nominal_joint_angles)
    compensated = run(x18_of(R), k84, v, F, tau, np.zeros(4), cfg)
    delivered = actuator_output(compensated, v, fr.c1, fr.c2, fr.omega_thr)
    np.testing.assert_allclose(delivered, tau - fr.c2 * (fr.c1 + fr.c2 * tau), rtol=1e-14)
    loss = tau - actuator_output(tau, v, fr.c1, fr.c2, fr.omega_thr)
    np.testing.assert_allclose(loss, fr.c1 + fr.c2 * tau, rtol=1e-14)
    # The compensated residual is c2 times the uncompensated loss, joint by joint.
    np.testing.assert_allclose(tau - delivered, fr.c2 * loss, rtol=1e-12)
    assert np.abs(delivered - tau).max() < loss.min()
    # Braking (tau against v): |tau| in the load term, so friction opposes the motion.
    np.testing.assert_allclose(actuator_output(-tau, v, fr.c1, fr.c2, fr.omega_thr),
                               -tau - (fr.c1 + fr.c2 * tau), rtol=1e-14)
    np.testing.assert_array_equal(actuator_output(tau, np.zeros(12), fr.c1, fr.c2,
                                                  fr.omega_thr), tau)
    # Driving backward (tau, omega < 0): with |tau| in the load term the compensation
    # cancels the friction as well as forward; the printed ``c2 tau sat`` of (2.20) has the
    # load term's sign flipped there, so the error is c2 (c1 + (2 - c2) |tau|), worse than
    # no compensation once |tau| > c1 / c2.
    tau = np.linspace(0.1, 4.0, 12)
    loss = fr.c1 + fr.c2 * tau
    for load_abs, error in ((True, fr.c2 * loss), (False, fr.c2 * (fr.c1 + (2 - fr.c2) * tau))):
        cfg = JointControllerConfig(friction_c1=fr.c1, friction_c2=fr.c2,
                                    friction_omega_thr=fr.omega_thr, friction_load_abs=load_abs)
        back = actuator_output(run(x18_of(R), k84, -v, F, -tau, np.zeros(4), cfg), -v, fr.c1,
                               fr.c2, fr.omega_thr)
        np.testing.assert_allclose(back - (-tau), error, rtol=1e-12)
    np.testing.assert_array_equal(error > loss, tau > fr.c1 / fr.c2)  # c1 / c2 = 2 N m
    with pytest.raises(ValueError, match="actuator: joint torques or joint speeds contain"):
        actuator_output(tau, np.full(12, np.nan), fr.c1, fr.c2, fr.omega_thr)


def test_system_ports_and_eval():
    jc = JointController(MODEL)
    sizes = {jc.get_input_port(i).get_name(): jc.get_input_port(i).size()
             for i in range(jc.num_input_ports())}
    assert sizes == {"body_state": 18, "joint_state": 24, "leg_kinematics": 84,
                     "stance_forces": 12, "swing_torques": 12, "contact_state": 4}
    assert jc.num_output_ports() == 1 and jc.GetOutputPort("joint_torques").size() == 12
    assert jc.num_discrete_state_groups() == 0
    for i in range(jc.num_input_ports()):
        assert jc.HasDirectFeedthrough(i, 0)
    ctx = jc.CreateDefaultContext()
    q = MODEL.nominal_joint_angles
    v = np.r_[np.zeros(6), np.full(3, 0.1), np.zeros(3)]
    k84 = kinematics_of(q, v)
    J = kinematics.unpack_kinematics(k84)["J"]
    jc.GetInputPort("body_state").FixValue(ctx, x18_of(R))
    jc.GetInputPort("joint_state").FixValue(ctx, np.r_[q, v])
    jc.GetInputPort("leg_kinematics").FixValue(ctx, k84)
    jc.GetInputPort("stance_forces").FixValue(ctx, F)
    jc.GetInputPort("swing_torques").FixValue(ctx, np.full(12, 0.25))
    jc.GetInputPort("contact_state").FixValue(ctx, [1.0, 1.0, 0.0, 1.0])
    out = jc.GetOutputPort("joint_torques").Eval(ctx)
    cfg = JointControllerConfig()
    for i in (0, 1, 3):  # at rest: no friction
        np.testing.assert_allclose(out[3 * i: 3 * i + 3], -J[i].T @ R.T @ F[3 * i: 3 * i + 3],
                                   rtol=1e-14)
    # HL in swing at 0.1 rad/s: the swing torque plus (2.20) with sat = 0.1 / omega_thr.
    np.testing.assert_allclose(out[6:9], 0.25 + (cfg.friction_c1 + cfg.friction_c2 * 0.25)
                               * 0.1 / cfg.friction_omega_thr, rtol=1e-14)
    x = x18_of(R)
    x[3] = np.nan
    jc.GetInputPort("body_state").FixValue(ctx, x)
    with pytest.raises(ValueError, match="joint controller: an input contains NaN"):
        jc.GetOutputPort("joint_torques").Eval(ctx)


def test_actuator_friction_system():
    fr = FrictionParams(c1=0.2, c2=0.1, omega_thr=0.5)
    system = ActuatorFriction(fr)
    assert [system.get_input_port(i).get_name() for i in range(2)] == ["joint_torques",
                                                                        "joint_state"]
    assert system.GetInputPort("joint_state").size() == 24
    assert system.HasDirectFeedthrough(0, 0) and system.HasDirectFeedthrough(1, 0)
    ctx = system.CreateDefaultContext()
    x = np.r_[np.full(12, 7.0), np.linspace(-1.0, 1.0, 12)]  # angles must not matter
    tau = np.linspace(2.0, -2.0, 12)
    system.GetInputPort("joint_state").FixValue(ctx, x)
    system.GetInputPort("joint_torques").FixValue(ctx, tau)
    np.testing.assert_allclose(system.GetOutputPort("actuation").Eval(ctx),
                               tau - (0.2 + 0.1 * np.abs(tau)) * sat(x[12:], 0.5), rtol=1e-14)
    one = ActuatorFriction(fr, num_joints=1)
    assert one.GetInputPort("joint_state").size() == 2


def test_commanded_forces_reach_the_ground():
    """A plant at rest: base welded at the stance height, feet on the ground.  The joint
    controller's -J^T R^T f torques make the ground push each foot with f (plus the leg's
    own weight, -J^{-T} tau_g)."""
    builder = DiagramBuilder()
    plant, _, model = plant_util.add_quadruped(builder, PlantConfig(), MODEL,
                                               base_height=MODEL.nominal_height - 0.001)
    selector = plant_util.add_joint_state_selector(
        builder, plant, plant_util.joint_indices(plant, model, MODEL.joint_names))
    legs = builder.AddSystem(LegKinematics(MODEL))
    jc = builder.AddSystem(JointController(MODEL, JointControllerConfig(
        compensate_friction=False)))
    forces = np.array([2.0, -1.0, 12.0, 0.0, 1.0, 13.0, -1.5, 0.5, 14.0, 1.0, 0.0, 11.0])
    for name, value in (("body_state", x18_of(np.eye(3))), ("stance_forces", forces),
                        ("swing_torques", np.zeros(12)), ("contact_state", np.ones(4))):
        src = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(src.get_output_port(), jc.GetInputPort(name))
    builder.Connect(selector.get_output_port(), legs.get_input_port())
    builder.Connect(selector.get_output_port(), jc.GetInputPort("joint_state"))
    builder.Connect(legs.get_output_port(), jc.GetInputPort("leg_kinematics"))
    builder.Connect(jc.GetOutputPort("joint_torques"), plant.get_actuation_input_port(model))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    for name, q in zip(MODEL.joint_names, MODEL.nominal_joint_angles, strict=True):
        plant.GetJointByName(name, model).set_angle(pctx, q)
    sim.AdvanceTo(0.3)
    results = plant.get_contact_results_output_port().Eval(pctx)
    ground = {}
    for k in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(k)
        for body, sign in ((info.bodyB_index(), 1.0), (info.bodyA_index(), -1.0)):
            name = plant.get_body(body).name()
            if name.endswith("_foot"):
                ground[name[:2]] = sign * info.contact_force()
    assert sorted(ground) == sorted(LEG_NAMES)
    # Expected: f_i minus the leg weight's share, -J^{-T} tau_g (static balance).
    tau_g = plant.CalcGravityGeneralizedForces(pctx)
    q = np.array([plant.GetJointByName(n, model).get_angle(pctx) for n in MODEL.joint_names])
    J = kinematics.compute_leg_kinematics(MODEL.legs, q)["J"]
    idx = [plant.GetJointByName(n, model).velocity_start() for n in MODEL.joint_names]
    errors = []
    for i, name in enumerate(LEG_NAMES):
        tg = tau_g[idx[3 * i: 3 * i + 3]]
        expected = forces[3 * i: 3 * i + 3] - np.linalg.solve(J[i].T, tg)
        errors.append(np.abs(ground[name] - expected).max())
    print(f"J^T mapping: max foot force error {max(errors):.4f} N")
    assert max(errors) < 0.2  # of 11-14 N; SAP regularizes friction (slow creep)
