"""The swing leg's D and h of (2.14) (a 3-link manipulator on a stationary base,
Section 2.4.2) against MultibodyPlant with Panther's base welded, and the LegKinematics
system around the compiled leg kinematics."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from panther_drake.dynamics.swing_leg import swing_leg_dynamics
from panther_drake.robots import kinematics
from panther_drake.robots.loading import load_panther, panther_model
from panther_drake.systems.leg_kinematics import LegKinematics

MODEL = panther_model()


def leg_dynamics(legs, i, q, v):
    """``D``, ``h`` of leg ``i`` at its own angles and rates (3 each), the other legs at
    zero."""
    q12, v12 = np.zeros(12), np.zeros(12)
    q12[3 * i: 3 * i + 3], v12[3 * i: 3 * i + 3] = q, v
    D, h = swing_leg_dynamics(legs, q12, v12)
    return D[i], h[i]


@pytest.fixture(scope="module")
def welded():
    """Panther with its base welded level at the world origin (B = W, gravity -z): the
    plant's coordinates are the 12 joints in the controllers' order."""
    plant = MultibodyPlant(0.0)
    model = load_panther(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model),
                     RigidTransform())
    plant.Finalize()
    assert plant.num_positions() == plant.num_velocities() == 12
    order = [plant.GetJointByName(n, model).position_start() for n in MODEL.joint_names]
    assert order == list(range(12))
    return plant, plant.CreateDefaultContext()


def plant_terms(welded, q, v):
    """The plant's mass matrix M(q) and its h = C(q, v) v - tau_g(q) (12 x 12, 12)."""
    plant, ctx = welded
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    return (plant.CalcMassMatrix(ctx),
            plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx))


@pytest.mark.parametrize("seed", range(4))
def test_d_and_h_equal_the_welded_plants(welded, seed):
    """D is the leg's block of the plant's mass matrix (links plus the reflected rotor
    inertias of Table 2.2), h the leg's Coriolis, centrifugal and gravity torques; the legs
    of a welded base do not couple."""
    rng = np.random.default_rng(seed)
    q = MODEL.nominal_joint_angles + rng.uniform(-1.0, 1.0, 12)
    v = rng.uniform(-10.0, 10.0, 12)
    M, h_plant = plant_terms(welded, q, v)
    D, h = swing_leg_dynamics(MODEL.legs, q, v)
    for i in range(4):
        leg = slice(3 * i, 3 * i + 3)
        np.testing.assert_allclose(D[i], M[leg, leg], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(h[i], h_plant[leg], rtol=1e-11, atol=1e-13)
        others = np.r_[0:3 * i, 3 * i + 3:12]
        assert np.abs(M[leg][:, others]).max() == 0.0


def test_d_is_spd_and_carries_the_rotor_inertia(welded):
    q = MODEL.nominal_joint_angles[:3]
    D, _ = leg_dynamics(MODEL.legs, 0, q, np.zeros(3))
    np.testing.assert_allclose(D, D.T, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(D) > 0.0)
    # The knee's diagonal: shank inertia about the knee axis plus J_out K = 1.06e-3.
    no_rotor = MODEL.legs._replace(rotor_inertia=np.zeros((4, 3)))
    D0, _ = leg_dynamics(no_rotor, 0, q, np.zeros(3))
    np.testing.assert_allclose(np.diag(D - D0), MODEL.legs.rotor_inertia[0], rtol=1e-12)
    assert D[2, 2] - D0[2, 2] == pytest.approx(1.06e-3, rel=1e-3)  # Table 2.2


def test_h_at_rest_is_the_gravity_torque_and_quadratic_in_the_rates(welded):
    """h(q, 0) = -tau_g; h(q, v) - h(q, 0) is quadratic in v (Coriolis and centrifugal)."""
    rng = np.random.default_rng(7)
    q = MODEL.nominal_joint_angles[3:6] + rng.uniform(-0.5, 0.5, 3)
    v = rng.uniform(-5.0, 5.0, 3)
    _, h0 = leg_dynamics(MODEL.legs, 1, q, np.zeros(3))
    _, h1 = leg_dynamics(MODEL.legs, 1, q, v)
    _, h2 = leg_dynamics(MODEL.legs, 1, q, 2.0 * v)
    np.testing.assert_allclose(h2 - h0, 4.0 * (h1 - h0), rtol=1e-10)
    q12 = MODEL.nominal_joint_angles.copy()
    q12[3:6] = q
    plant, ctx = welded
    plant.SetPositions(ctx, q12)
    np.testing.assert_allclose(h0, -plant.CalcGravityGeneralizedForces(ctx)[3:6], rtol=1e-12)
    # Straight down and at rest gravity acts along the thigh and shank: no HIP or KNEE
    # torque; the ABAD holds the links' weight at their lateral offset from its axis.
    _, h_down = leg_dynamics(MODEL.legs, 0, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(h_down[1:], 0.0, atol=1e-15)
    assert h_down[0] != 0.0


def test_leg_kinematics_system():
    """Ports, direct feedthrough from the encoders, the compiled kinematics in its output,
    NaN rejected with a clear message."""
    system = LegKinematics(MODEL)
    assert system.num_input_ports() == 1 and system.num_output_ports() == 1
    assert system.GetInputPort("joint_state").size() == 24
    assert system.GetOutputPort("leg_kinematics").size() == kinematics.KINEMATICS_SIZE == 84
    assert system.HasDirectFeedthrough(0, 0)
    assert system.num_discrete_state_groups() == 0 and system.num_continuous_states() == 0
    ctx = system.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q = MODEL.nominal_joint_angles + rng.uniform(-0.3, 0.3, 12)
    v = rng.uniform(-3.0, 3.0, 12)
    system.GetInputPort("joint_state").FixValue(ctx, np.r_[q, v])
    out = kinematics.unpack_kinematics(system.GetOutputPort("leg_kinematics").Eval(ctx))
    expected = kinematics.compute_leg_kinematics(MODEL.legs, q, v)
    for name in ("p_BF", "J", "v_BF", "jdot_v", "w_BS"):
        np.testing.assert_array_equal(out[name], expected[name])
    np.testing.assert_allclose(out["v_BF"], np.einsum("lij,lj->li", out["J"], v.reshape(4, 3)),
                               rtol=1e-12, atol=1e-15)
    q[4] = np.nan
    system.GetInputPort("joint_state").FixValue(ctx, np.r_[q, v])
    with pytest.raises(ValueError, match="leg kinematics: the joint state contains NaN"):
        system.GetOutputPort("leg_kinematics").Eval(ctx)
