"""The QP wrench controller (2.22)-(2.24): the desired wrench against its closed form, the QP
against the least-norm solution of its unconstrained problem, the friction pyramid and the
joint-torque rows binding when the wrench is out of reach; the CoM shift and the legs'
angular momentum against MultibodyPlant; the LeafSystem with fixed inputs (FixValue/Eval)."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from panther_drake.control.joint import JointControllerConfig
from panther_drake.control.qp import make_qp_solver
from panther_drake.control.wrench_qp import (
    WrenchGainsConfig,
    WrenchQpConfig,
    desired_wrench,
    net_wrench_of,
    solve_wrench_qp,
    wrench_qp_problem,
)
from panther_drake.dynamics.centroidal import com_offset, legs_angular_momentum
from panther_drake.math.so3 import exp_so3, log_so3
from panther_drake.robots import kinematics
from panther_drake.robots.loading import load_quadruped, panther_model
from panther_drake.systems.maneuver import WRENCH_REFERENCE_SIZE
from panther_drake.systems.wrench_qp import (
    STATUS_FIELDS,
    WrenchQpController,
    usable_torque,
)

MODEL = panther_model()
R = RotationMatrix(RollPitchYaw(0.05, -0.08, 0.3)).matrix()
STANDING = MODEL.nominal_joint_angles


def x18_of(R_WB, p=(0.0, 0.0, 0.2), v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return np.r_[p, v, R_WB.flatten(order="F"), w]


def kinematics_of(q, v=None):
    out = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, q, np.zeros(12) if v is None else v, out)
    return out


def params(**fields):
    return WrenchQpConfig(**fields).params(usable_torque(MODEL.effort_limit, None))


def test_desired_wrench_2_23_2_24_closed_form():
    gains = WrenchGainsConfig(kp=[100, 200, 300], kd=[10, 20, 30], kr=[5, 6, 7],
                              kw=[0.5, 0.6, 0.7]).gains()
    R_d = exp_so3(np.array([0.01, 0.02, -0.03]))
    w_d = np.array([0.3, -0.2, 0.1])
    x = x18_of(R, p=(0.01, -0.02, 0.21), v=(0.1, 0.2, -0.3), w=(1.0, -2.0, 0.5))
    f_ff, tau_ff = np.array([1.0, 2.0, 60.0]), np.array([0.1, 0.0, -0.1])
    f_d, tau_d = desired_wrench(x, np.array([0.0, 0.0, 0.2]), np.zeros(3), R_d, w_d, f_ff,
                                tau_ff, gains)
    e_p, e_v = np.array([0.01, -0.02, 0.01]), np.array([0.1, 0.2, -0.3])
    np.testing.assert_allclose(f_d, f_ff - gains.kp * e_p - gains.kd * e_v, atol=1e-12)
    S = R_d.T @ R - R.T @ R_d  # (2.24)
    e_R = 0.5 * np.array([S[2, 1], S[0, 2], S[1, 0]])
    e_w = np.array([1.0, -2.0, 0.5]) - R.T @ R_d @ w_d
    np.testing.assert_allclose(tau_d, tau_ff - gains.kr * e_R - gains.kw * e_w, atol=1e-12)
    # e_R is the vee of the skew part: sin(angle) times the axis of log(R_d^T R).
    phi = log_so3(R_d.T @ R)
    np.testing.assert_allclose(e_R, np.sin(np.linalg.norm(phi)) * phi / np.linalg.norm(phi),
                               atol=1e-12)


def _least_norm(x18, kin, f_d, tau_d, prm):
    """The unconstrained optimum of (2.22)'s cost in closed form (no solver):
    ``(W^T Q W + eps I)^-1 W^T Q w`` with the wrench map W built from cross products."""
    Rm = x18[6:15].reshape(3, 3).T
    W = np.zeros((6, 12))
    for i in range(4):
        W[0:3, 3 * i: 3 * i + 3] = np.eye(3)
        p = kin[3 * i: 3 * i + 3]
        for a in range(3):
            W[3:6, 3 * i + a] = np.cross(p, Rm.T[:, a])
    Q = np.diag(np.r_[prm.q_force, prm.q_torque])
    w = np.r_[f_d, tau_d]
    return np.linalg.solve(W.T @ Q @ W + prm.regularization * np.eye(12), W.T @ Q @ w)


def test_feasible_wrench_is_met_and_equals_the_least_norm_split():
    prm = params()
    x = x18_of(R)
    kin = kinematics_of(STANDING)
    f_d, tau_d = np.array([3.0, -2.0, 60.0]), np.array([0.5, -0.3, 0.2])
    solver = make_qp_solver("daqp")
    f, ok, status, _, _ = solve_wrench_qp(solver, x, kin, np.zeros(3), np.ones(4), f_d,
                                          tau_d, prm)
    assert ok, status
    np.testing.assert_allclose(f, _least_norm(x, kin, f_d, tau_d, prm), atol=1e-7)
    F, tau = net_wrench_of(x, kin[0:12].reshape(4, 3).copy(), f)
    # The regularization moves the wrench by eps / Q of the forces' size: below 1e-2.
    np.testing.assert_allclose(F, f_d, atol=1e-2)
    np.testing.assert_allclose(tau, tau_d, atol=1e-2)
    g, ok2, _, _, _ = solve_wrench_qp(make_qp_solver("quadprog"), x, kin, np.zeros(3),
                                      np.ones(4), f_d, tau_d, prm)  # exact, like DAQP
    assert ok2
    np.testing.assert_allclose(g, f, atol=1e-7)
    g, ok3, _, _, _ = solve_wrench_qp(make_qp_solver("osqp"), x, kin, np.zeros(3),
                                      np.ones(4), f_d, tau_d, prm)
    assert ok3  # ADMM: the split along the weakly weighted directions is looser
    np.testing.assert_allclose(np.concatenate(net_wrench_of(x, kin[0:12].reshape(4, 3).copy(),
                                                            g)),
                               np.r_[F, tau], atol=1e-6)


def test_friction_pyramid_binds_when_the_wrench_is_out_of_reach():
    prm = params(mu=0.6)
    x = x18_of(np.eye(3))
    kin = kinematics_of(STANDING)
    f_d = np.array([60.0, 0.0, 40.0])  # 1.5 times the pyramid's 0.6 f_z
    f, ok, _, _, _ = solve_wrench_qp(make_qp_solver("daqp"), x, kin, np.zeros(3),
                                     np.ones(4), f_d, np.zeros(3), prm)
    assert ok
    legs = f.reshape(4, 3)
    np.testing.assert_allclose(np.abs(legs[:, 0]), 0.6 * legs[:, 2], atol=1e-9)
    assert np.all(legs[:, 2] > 0.0)
    assert legs[:, 0].sum() < f_d[0]  # the lateral force is short of the wish


def test_swing_legs_carry_no_force_and_torque_rows_bind():
    x = x18_of(np.eye(3))
    kin = kinematics_of(STANDING)
    contact = np.array([1.0, 0.0, 0.0, 1.0])
    f, ok, _, _, _ = solve_wrench_qp(make_qp_solver("daqp"), x, kin, np.zeros(3), contact,
                                     np.array([0.0, 0.0, 54.0]), np.zeros(3), params())
    assert ok
    np.testing.assert_array_equal(f.reshape(4, 3)[[1, 2]], 0.0)
    # Ask for far more than the knees give: the joint torques -J^T R^T f sit at the bound.
    prm = params(torque_fraction=0.5)
    f, ok, _, _, _ = solve_wrench_qp(make_qp_solver("daqp"), x, kin, np.zeros(3),
                                     np.ones(4), np.array([0.0, 0.0, 600.0]), np.zeros(3),
                                     prm)
    assert ok
    J = kin[12:48].reshape(4, 3, 3)
    tau = np.concatenate([-J[i].T @ f[3 * i: 3 * i + 3] for i in range(4)])
    assert np.max(np.abs(tau) / prm.torque_limit) == pytest.approx(1.0, abs=1e-7)
    A = wrench_qp_problem(x, kin, np.zeros(3), np.ones(4), np.zeros(3), np.zeros(3), prm)[2]
    np.testing.assert_allclose(A[28:40] @ f, tau, atol=1e-12)


def test_bad_inputs_raise():
    kin = kinematics_of(STANDING)
    with pytest.raises(ValueError, match="NaN"):
        wrench_qp_problem(x18_of(np.eye(3)), kin, np.zeros(3), np.ones(4),
                          np.array([np.nan, 0, 0]), np.zeros(3), params())
    with pytest.raises(ValueError, match="f_min"):
        WrenchQpConfig(f_min=200.0).validate()
    with pytest.raises(ValueError, match="solver"):
        WrenchQpConfig(solver="nosuch").validate()
    with pytest.raises(ValueError, match="gains"):
        WrenchGainsConfig(kp=[1.0, -1.0, 0.0]).validate()


def _plant():
    plant = MultibodyPlant(time_step=0.0)
    model = load_quadruped(plant, MODEL.description)
    plant.Finalize()
    return plant, model


def _set(plant, model, context, q, v):
    for j, name in enumerate(MODEL.joint_names):
        joint = plant.GetJointByName(name, model)
        joint.set_angle(context, q[j])
        joint.set_angular_rate(context, v[j])


def test_com_offset_and_legs_momentum_against_multibody_plant():
    plant, model = _plant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q = STANDING + rng.uniform(-0.4, 0.4, 12)
    v = rng.uniform(-20.0, 20.0, 12)
    _set(plant, model, context, STANDING, np.zeros(12))
    c0 = plant.CalcCenterOfMassPositionInWorld(context, [model])
    _set(plant, model, context, q, v)
    c = plant.CalcCenterOfMassPositionInWorld(context, [model])
    shift = com_offset(MODEL.legs, q, STANDING, MODEL.mass)
    np.testing.assert_allclose(shift, c - c0, atol=1e-12)
    # Base at rest at the world's origin, level: the plant's angular momentum about the CoM
    # is the legs' (the reflected rotor inertia is not in the plant's momentum).
    L = plant.CalcSpatialMomentumInWorldAboutPoint(context, [model], c).rotational()
    np.testing.assert_allclose(legs_angular_momentum(MODEL.legs, q, v, c),
                               L, atol=1e-12)


def _controller_context(system, x18, kin, contact, ref):
    context = system.CreateDefaultContext()
    system.GetInputPort("body_state").FixValue(context, x18)
    system.GetInputPort("leg_kinematics").FixValue(context, kin)
    system.GetInputPort("joint_state").FixValue(context, np.r_[STANDING, np.zeros(12)])
    system.GetInputPort("contact_state").FixValue(context, contact)
    system.GetInputPort("wrench_reference").FixValue(context, ref)
    return context


def _reference(p_d, f_ff=(0.0, 0.0, 0.0), gains=1.0):
    ref = np.zeros(WRENCH_REFERENCE_SIZE)
    ref[0:3] = p_d
    ref[6:15] = np.eye(3).flatten(order="F")
    ref[18:21] = f_ff
    ref[24] = gains
    return ref


def test_system_fixvalue_eval_meets_the_wrench_and_keeps_the_last_forces():
    system = WrenchQpController(MODEL, friction=JointControllerConfig())
    assert system.GetOutputPort("stance_forces").size() == 12
    assert system.GetOutputPort("status").size() == len(STATUS_FIELDS)
    for port in ("stance_forces", "status", "desired_wrench"):
        assert not system.HasDirectFeedthrough(0, system.GetOutputPort(port).get_index())
    x = x18_of(np.eye(3), p=(0.0, 0.0, 0.2))
    kin = kinematics_of(STANDING)
    f_ff = np.array([0.0, 0.0, MODEL.weight + 5.0])
    context = _controller_context(system, x, kin, np.ones(4),
                                  _reference((0.0, 0.0, 0.2), f_ff=f_ff))
    before = system.GetOutputPort("stance_forces").Eval(context).copy()
    np.testing.assert_allclose(before.reshape(4, 3)[:, 2], MODEL.weight / 4.0)
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    f = system.GetOutputPort("stance_forces").Eval(context)
    F, tau = net_wrench_of(x, kin[0:12].reshape(4, 3).copy(), f)
    np.testing.assert_allclose(F, f_ff, atol=1e-2)  # the state is the reference: f_d = f_ff
    np.testing.assert_allclose(tau, 0.0, atol=1e-2)
    status = system.GetOutputPort("status").Eval(context)
    assert status[1] == 1.0 and status[2] == 0.0 and status[4] == 1.0
    # A NaN estimate: the forces stay, a fallback is counted, nothing raises.
    system.GetInputPort("body_state").FixValue(context, np.full(18, np.nan))
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(system.GetOutputPort("stance_forces").Eval(context), f)
    assert system.GetOutputPort("status").Eval(context)[2] == 1.0
    # Gain set -1 (flight): no stance forces.
    system.GetInputPort("body_state").FixValue(context, x)
    system.GetInputPort("wrench_reference").FixValue(context, _reference((0, 0, 0.2),
                                                                         gains=-1.0))
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(system.GetOutputPort("stance_forces").Eval(context), 0.0)


def test_system_pyramid_binds_through_the_feedback():
    """A 10 cm position error in x with K_p = 1000 N/m asks 100 N sideways against 54 N of
    weight: the forces end on the pyramid's faces."""
    system = WrenchQpController(MODEL)
    x = x18_of(np.eye(3), p=(-0.1, 0.0, 0.2))
    ref = _reference((0.0, 0.0, 0.2), f_ff=(0.0, 0.0, MODEL.weight), gains=0.0)
    context = _controller_context(system, x, kinematics_of(STANDING), np.ones(4), ref)
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    legs = system.GetOutputPort("stance_forces").Eval(context).reshape(4, 3)
    mu = system.config.qp.mu
    np.testing.assert_allclose(legs[:, 0], mu * legs[:, 2], atol=1e-8)
    wrench = system.GetOutputPort("desired_wrench").Eval(context)
    assert wrench[0] == pytest.approx(1000.0 * 0.1)  # the hold gains' K_p in x
