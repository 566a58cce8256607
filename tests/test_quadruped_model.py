"""The quadruped model derived from the URDF, and the compiled leg kinematics, against
PantherParams (the URDF's source) and MultibodyPlant."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from panther_drake.robots import kinematics
from panther_drake.robots.actuator import J_OUT
from panther_drake.robots.loading import load_panther, panther_model, quadruped_model
from panther_drake.robots.panther import LEG_NAMES, PantherParams, panther_description
from panther_drake.robots.quadruped import QuadrupedDescription

PARAMS = PantherParams()
MODEL = panther_model()


def test_derived_model_equals_the_dataclass():
    """The model read from the URDF through MultibodyPlant gives the numbers the URDF was
    generated from."""
    assert MODEL.mass == pytest.approx(PARAMS.total_mass, abs=1e-12)  # Table 2.1
    np.testing.assert_allclose(MODEL.com_B, 0.0, atol=1e-12)
    np.testing.assert_allclose(MODEL.inertia_B, PARAMS.composite_inertia(), atol=1e-11)
    np.testing.assert_allclose(MODEL.srb_inertia_B, np.diag(PARAMS.inertia_table))
    np.testing.assert_allclose(MODEL.hip_positions_B,
                               [PARAMS.hip_position(n) for n in LEG_NAMES], atol=1e-15)
    np.testing.assert_allclose(MODEL.thigh_lengths, PARAMS.thigh_length)
    np.testing.assert_allclose(MODEL.shank_lengths, PARAMS.shank_length)
    np.testing.assert_allclose(MODEL.nominal_joint_angles, PARAMS.nominal_joint_angles(),
                               atol=1e-12)
    assert MODEL.foot_radius == PARAMS.foot_radius
    np.testing.assert_allclose(MODEL.effort_limit, np.tile(
        [PARAMS.abad_torque_limit, PARAMS.leg_torque_limit, PARAMS.leg_torque_limit], 4))
    np.testing.assert_allclose(MODEL.velocity_limit, np.tile(
        [PARAMS.abad_speed_limit, PARAMS.leg_speed_limit, PARAMS.leg_speed_limit], 4))
    np.testing.assert_allclose(MODEL.knee_rotor_inertia, J_OUT["knee"], rtol=1e-9)  # 10 digits
    np.testing.assert_allclose(MODEL.legs.link_mass.sum(axis=0),
                               4 * np.array(PARAMS.leg_link_masses))


def test_other_parameters_give_their_own_model():
    heavy = panther_model(PantherParams(total_mass=6.0, thigh_length=0.15))
    assert heavy.mass == pytest.approx(6.0)
    np.testing.assert_allclose(heavy.thigh_lengths, 0.15)


def test_bad_descriptions_name_the_problem():
    good = panther_description()
    for change, message in ((dict(foot_links=["FL_foot", "FR_foot", "HL_foot", "nope"]),
                             "no link 'nope'"),
                            (dict(joint_names=["x"] * 12), "12 distinct"),
                            (dict(nominal_height=0.5), "out of the legs' reach"),
                            (dict(nominal_height=-1.0), "positive")):
        d = QuadrupedDescription(**{**good.__dict__, **change})
        with pytest.raises(ValueError, match=message):
            quadruped_model(d)
    swapped = list(good.joint_names)
    swapped[1], swapped[2] = swapped[2], swapped[1]
    with pytest.raises(ValueError, match="does not follow"):
        quadruped_model(QuadrupedDescription(**{**good.__dict__, "joint_names": swapped}))


@pytest.fixture(scope="module")
def welded():
    """Panther with its base welded at the world origin: the plant's world frame is B."""
    plant = MultibodyPlant(0.0)
    model = load_panther(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model),
                     RigidTransform())
    plant.Finalize()
    return plant, model, plant.CreateDefaultContext()


@pytest.mark.parametrize("seed", range(4))
def test_kinematics_match_the_plant(welded, seed):
    plant, model, context = welded
    rng = np.random.default_rng(seed)
    q = MODEL.nominal_joint_angles + rng.uniform(-0.6, 0.6, 12)
    v = rng.uniform(-8.0, 8.0, 12)
    plant.SetPositions(context, q)  # the welded plant's coordinates are the 12 joints
    plant.SetVelocities(context, v)
    k = kinematics.compute_leg_kinematics(MODEL.legs, q, v)
    world = plant.world_frame()
    for i, name in enumerate(LEG_NAMES):
        foot = plant.GetFrameByName(f"{name}_foot", model)
        p = plant.CalcPointsPositions(context, foot, np.zeros(3), world).ravel()
        J = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, foot,
                                                    np.zeros(3), world, world)
        bias = plant.CalcBiasTranslationalAcceleration(context, JacobianWrtVariable.kV, foot,
                                                       np.zeros(3), world, world).ravel()
        shank = plant.GetBodyByName(f"{name}_shank", model)
        w = plant.EvalBodySpatialVelocityInWorld(context, shank).rotational()
        np.testing.assert_allclose(k["p_BF"][i], p, atol=1e-14)
        np.testing.assert_allclose(k["J"][i], J[:, 3 * i: 3 * i + 3], atol=1e-14)
        np.testing.assert_allclose(k["v_BF"][i], J @ v, atol=1e-13)
        np.testing.assert_allclose(k["jdot_v"][i], bias, atol=1e-12)
        np.testing.assert_allclose(k["w_BS"][i], w, atol=1e-13)
    np.testing.assert_allclose(kinematics.foot_positions(MODEL.legs, q), k["p_BF"])


def test_inverse_kinematics_round_trip_and_reach():
    rng = np.random.default_rng(1)
    for i in range(4):
        q0 = MODEL.nominal_joint_angles[3 * i: 3 * i + 3]
        q = q0 + rng.uniform(-0.3, 0.3, 3)
        target = kinematics.foot_positions(MODEL.legs, np.tile(q, 4))[i]
        q_ik = kinematics.inverse_kinematics(MODEL.legs, i, target, q0)
        np.testing.assert_allclose(q_ik, q, atol=1e-9)
    with pytest.raises(ValueError, match="out of reach"):
        kinematics.inverse_kinematics(MODEL.legs, 0, [0.0, 0.0, -1.0], np.zeros(3))


def test_kinematics_reject_bad_input():
    with pytest.raises(ValueError, match="12 finite"):
        kinematics.compute_leg_kinematics(MODEL.legs, np.zeros(11))
    with pytest.raises(ValueError, match="12 finite"):
        kinematics.compute_leg_kinematics(MODEL.legs, np.full(12, np.nan))
    with pytest.raises(ValueError, match="84 entries"):
        kinematics.unpack_kinematics(np.zeros(3))
