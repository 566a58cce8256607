"""R1 (hopper) and R2 (planar biped): parameters, URDF models and kinematics vs Drake."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from panther_drake.robots import actuator, biped_r2, hopper_r1, loading
from panther_drake.robots.biped_r2 import BipedR2Params
from panther_drake.robots.hopper_r1 import HopperR1Params
from panther_drake.robots.loading import MODELS_DIR

N_RANDOM = 20


def _plant(load, params=None):
    plant = MultibodyPlant(time_step=0.001)
    instance = load(plant, params)
    plant.Finalize()
    return plant, instance, plant.CreateDefaultContext()


@pytest.fixture(scope="module")
def r1():
    return _plant(loading.load_hopper_r1)


@pytest.fixture(scope="module")
def r2():
    return _plant(loading.load_biped_r2)


def _foot_xz(plant, context, body_name):
    p = plant.CalcPointsPositions(context, plant.GetFrameByName(body_name), np.zeros(3),
                                  plant.world_frame())
    return p[[0, 2], 0]


def _foot_jacobian_xz(plant, context, body_name):
    J = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, plant.GetFrameByName(body_name), np.zeros(3),
        plant.world_frame(), plant.world_frame())
    return J[[0, 2], :]


# --- parameters ------------------------------------------------------------------
def test_params_cite_thesis_numbers():
    p1 = HopperR1Params()
    assert p1.total_mass == 0.91 and HopperR1Params.chapter5().total_mass == 1.1
    assert HopperR1Params.chapter5().thigh_length == p1.thigh_length == 0.14
    assert p1.torque_limit == 10.0 and p1.speed_limit == 33.4
    assert p1.body_mass == pytest.approx(0.91 - 0.06, abs=1e-15)
    p2 = BipedR2Params()
    assert p2.total_mass == 2.56 and p2.body_length == 0.301 and p2.torque_limit == 9.811
    assert p2.pitch_inertia == pytest.approx(0.112 * 2.56 / 5.5, rel=1e-15)
    for p in (p1, p2):
        assert p.reflected_inertia("hip") == pytest.approx(actuator.J_OUT["hip"], rel=1e-14)
        assert p.reflected_inertia("knee") == pytest.approx(actuator.J_OUT["knee"], rel=1e-14)
        assert p.gear_ratio == actuator.GEAR_RATIO


@pytest.mark.parametrize("cls", [HopperR1Params, BipedR2Params])
@pytest.mark.parametrize(
    "changes, match",
    [
        ({"total_mass": -1.0}, "total_mass"),
        ({"total_mass": 0.05}, "no mass for the body"),
        ({"thigh_mass": 0.0}, "thigh_mass"),
        ({"shank_length": float("nan")}, "shank_length"),
        ({"torque_limit": 0.0}, "torque_limit"),
        ({"knee_limits": (0.0, 2.8)}, "knee-backward"),
        ({"hip_limits": (1.0, -1.0)}, "lower < upper"),
        ({"knee_rotor_inertia": -1e-6}, "knee_rotor_inertia"),
    ],
)
def test_params_validation(cls, changes, match):
    with pytest.raises(ValueError, match=match):
        cls(**changes)


def test_r2_params_validation_inertia():
    with pytest.raises(ValueError, match="negative inertia"):
        BipedR2Params(pitch_inertia=1e-3)
    with pytest.raises(ValueError, match="triangle"):
        BipedR2Params(torso_roll_inertia=1.0)


# --- URDF files -------------------------------------------------------------------
@pytest.mark.parametrize(
    "filename, generate",
    [("hopper_r1.urdf", hopper_r1.hopper_r1_urdf), ("biped_r2.urdf", biped_r2.biped_r2_urdf)],
)
def test_committed_urdf_is_generated(filename, generate):
    assert (MODELS_DIR / filename).read_text() == generate(), (
        f"{filename} is stale: run python -m panther_drake.robots.write_models"
    )


@pytest.mark.parametrize(
    "load, params, expected",
    [
        (loading.load_hopper_r1, None, 0.91),  # package:// file
        (loading.load_hopper_r1, HopperR1Params.chapter5(), 1.1),  # generated string
        (loading.load_biped_r2, None, 2.56),
        (loading.load_biped_r2, BipedR2Params(total_mass=3.1), 3.1),
    ],
)
def test_total_mass(load, params, expected):
    plant, _, context = _plant(load, params)
    assert abs(plant.CalcTotalMass(context) - expected) < 1e-12


def test_chapter5_mass_string_path_differs_from_file():
    plant, _, context = _plant(loading.load_hopper_r1, HopperR1Params.chapter5())
    assert abs(plant.CalcTotalMass(context) - 1.1) < 1e-12
    assert abs(plant.GetBodyByName("base").default_mass() - 1.04) < 1e-12


# --- structure, limits, actuators -------------------------------------------------
def test_r1_structure_and_link_lengths(r1):
    plant, instance, _ = r1
    p = HopperR1Params()
    assert plant.num_positions() == plant.num_velocities() == 4
    assert list(loading.position_indices(plant, instance, hopper_r1.JOINT_NAMES)) == [0, 1, 2, 3]
    assert plant.GetBodyByName("x_slider").default_mass() == 0.0
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.array([0.3, 0.5, 0.0, 0.0]))
    hip = plant.GetFrameByName("thigh").CalcPoseInWorld(ctx).translation()
    foot = plant.GetFrameByName("foot").CalcPoseInWorld(ctx).translation()
    knee = plant.GetFrameByName("shank").CalcPoseInWorld(ctx).translation()
    np.testing.assert_allclose(hip, [0.3, 0.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(knee - hip, [0.0, 0.0, -p.thigh_length], atol=1e-15)
    np.testing.assert_allclose(foot - hip, [0.0, 0.0, -(p.thigh_length + p.shank_length)],
                               atol=1e-15)
    np.testing.assert_allclose(hopper_r1.hip_position([0.3, 0.5, 1.0, -1.0]), [0.3, 0.5])


def test_r2_structure_and_link_lengths(r2):
    plant, instance, _ = r2
    p = BipedR2Params()
    assert plant.num_positions() == plant.num_velocities() == 7
    assert list(loading.position_indices(plant, instance, biped_r2.JOINT_NAMES)) == list(range(7))
    ctx = plant.CreateDefaultContext()
    for name, sign in (("front", 1.0), ("back", -1.0)):
        hip = plant.GetFrameByName(f"{name}_thigh").CalcPoseInWorld(ctx).translation()
        foot = plant.GetFrameByName(f"{name}_foot").CalcPoseInWorld(ctx).translation()
        np.testing.assert_allclose(hip, [sign * 0.301 / 2, 0.0, 0.0], atol=1e-15)
        np.testing.assert_allclose(foot - hip, [0.0, 0.0, -(p.thigh_length + p.shank_length)],
                                   atol=1e-15)


@pytest.mark.parametrize("robot", ["r1", "r2"])
def test_limits_and_actuators(robot, request):
    plant, instance, _ = request.getfixturevalue(robot)
    p = HopperR1Params() if robot == "r1" else BipedR2Params()
    actuated = hopper_r1.ACTUATED_JOINTS if robot == "r1" else biped_r2.ACTUATED_JOINTS
    assert plant.num_actuators() == len(actuated)
    for name in actuated:
        joint = plant.GetJointByName(name, instance)
        lower, upper = p.knee_limits if name.endswith("knee") else p.hip_limits
        assert joint.position_lower_limits()[0] == pytest.approx(lower, abs=1e-9)
        assert joint.position_upper_limits()[0] == pytest.approx(upper, abs=1e-9)
        assert joint.velocity_lower_limits()[0] == -p.speed_limit
        assert joint.velocity_upper_limits()[0] == p.speed_limit
        motor = plant.GetJointActuatorByName(f"{name}_motor", instance)
        assert motor.joint().name() == name
        assert motor.effort_limit() == p.torque_limit
        rotor = p.knee_rotor_inertia if name.endswith("knee") else p.hip_rotor_inertia
        assert motor.default_rotor_inertia() == pytest.approx(rotor, rel=1e-9)
        assert motor.default_gear_ratio() == p.gear_ratio
        J_out = actuator.J_OUT["knee" if name.endswith("knee") else "hip"]
        reflected = motor.default_gear_ratio() ** 2 * motor.default_rotor_inertia()
        assert reflected == pytest.approx(J_out, rel=1e-9)
    # Unactuated base coordinates: no limits.
    base = ("x", "z") if robot == "r1" else ("x", "z", "pitch")
    for name in base:
        joint = plant.GetJointByName(name, instance)
        assert np.isinf(joint.position_lower_limits()[0])
        assert np.isinf(joint.position_upper_limits()[0])


@pytest.mark.parametrize(
    "load, params",
    [(loading.load_hopper_r1, HopperR1Params()), (loading.load_biped_r2, BipedR2Params())],
)
def test_reflected_inertia_in_mass_matrix(load, params):
    plant, instance, context = _plant(load, params)
    bare = params.replace(hip_rotor_inertia=0.0, knee_rotor_inertia=0.0)
    plant0, _, context0 = _plant(load, bare)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, plant.num_positions())
    plant.SetPositions(context, q)
    plant0.SetPositions(context0, q)
    dM = plant.CalcMassMatrix(context) - plant0.CalcMassMatrix(context0)
    expected = np.zeros(plant.num_velocities())
    for name in (hopper_r1.ACTUATED_JOINTS if load is loading.load_hopper_r1
                 else biped_r2.ACTUATED_JOINTS):
        key = "knee" if name.endswith("knee") else "hip"
        expected[plant.GetJointByName(name, instance).velocity_start()] = actuator.J_OUT[key]
    np.testing.assert_allclose(dM, np.diag(expected), rtol=0, atol=1e-12)


def test_r1_mass_matrix_by_hand(r1):
    """Hip and knee diagonal of M at q = 0: link inertias about the joints + J_out."""
    plant, _, _ = r1
    p = HopperR1Params()
    ctx = plant.CreateDefaultContext()
    M = plant.CalcMassMatrix(ctx)
    l1, l2 = p.thigh_length, p.shank_length
    I_thigh = p.thigh_mass * (3 * p.thigh_radius**2 + l1**2) / 12
    I_shank = p.shank_mass * (3 * p.shank_radius**2 + l2**2) / 12
    knee = I_shank + p.shank_mass * (l2 / 2) ** 2
    hip = I_thigh + p.thigh_mass * (l1 / 2) ** 2 + I_shank + p.shank_mass * (l1 + l2 / 2) ** 2
    assert M[3, 3] == pytest.approx(knee + actuator.J_OUT["knee"], abs=1e-12)
    assert M[2, 2] == pytest.approx(hip + actuator.J_OUT["hip"], abs=1e-12)
    assert M[0, 0] == pytest.approx(p.total_mass, abs=1e-12)
    assert M[1, 1] == pytest.approx(p.total_mass, abs=1e-12)


def test_r2_pitch_inertia_matches_plant(r2):
    plant, instance, _ = r2
    p = BipedR2Params()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(5)
    bodies = plant.GetBodyIndices(instance)
    base = plant.GetFrameByName("base")
    for k in range(5):
        q = np.zeros(7) if k == 0 else rng.uniform(-1.5, 1.5, 7)
        plant.SetPositions(ctx, q)
        M_Bo_B = plant.CalcSpatialInertia(ctx, base, bodies)
        com_B = M_Bo_B.get_com()
        I_com = M_Bo_B.Shift(com_B).CalcRotationalInertia().CopyToFullMatrix3()
        com, iyy = p.com_and_pitch_inertia(q[3:])
        np.testing.assert_allclose(com_B[[0, 2]], com, atol=1e-12)
        assert abs(com_B[1]) < 1e-15
        assert iyy == pytest.approx(I_com[1, 1], abs=1e-12)
        if k == 0:
            assert I_com[1, 1] == pytest.approx(p.pitch_inertia, abs=1e-12)


# --- kinematics vs MultibodyPlant ------------------------------------------------------
def test_r1_kinematics_vs_plant(r1):
    plant, _, _ = r1
    p = HopperR1Params()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(N_RANDOM):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1),
                            rng.uniform(-2.8, 0.0, 1)])
        plant.SetPositions(ctx, q)
        foot_W = _foot_xz(plant, ctx, "foot")
        np.testing.assert_allclose(
            hopper_r1.hip_position(q[:2]) + hopper_r1.foot_position(q[2:], p), foot_W,
            atol=1e-9)
        knee_W = _foot_xz(plant, ctx, "shank")
        np.testing.assert_allclose(q[:2] + hopper_r1.knee_position(q[2:], p), knee_W,
                                   atol=1e-9)
        J_W = _foot_jacobian_xz(plant, ctx, "foot")
        np.testing.assert_allclose(J_W[:, :2], np.eye(2), atol=1e-9)
        np.testing.assert_allclose(J_W[:, 2:], hopper_r1.foot_jacobian(q[2:], p), atol=1e-9)


def test_r2_kinematics_vs_plant(r2):
    plant, _, _ = r2
    p = BipedR2Params()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(1)
    qs = []
    for _ in range(N_RANDOM):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1),
                            rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2.8, 0.0, 1),
                            rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2.8, 0.0, 1)])
        qs.append(q)
        plant.SetPositions(ctx, q)
        feet = biped_r2.foot_positions(q, p)
        hips = biped_r2.hip_positions(q[:3], p)
        for i, name in enumerate(biped_r2.LEGS):
            np.testing.assert_allclose(feet[i], _foot_xz(plant, ctx, f"{name}_foot"), atol=1e-9)
            np.testing.assert_allclose(hips[i], _foot_xz(plant, ctx, f"{name}_thigh"),
                                       atol=1e-9)
            np.testing.assert_allclose(biped_r2.foot_jacobian(q, p, name),
                                       _foot_jacobian_xz(plant, ctx, f"{name}_foot"),
                                       atol=1e-9)
    # Batched evaluation agrees with the loop.
    qs = np.array(qs)
    np.testing.assert_allclose(biped_r2.foot_positions(qs, p)[7],
                               biped_r2.foot_positions(qs[7], p), atol=1e-15)
    np.testing.assert_allclose(biped_r2.foot_jacobian(qs, p, "back")[4],
                               biped_r2.foot_jacobian(qs[4], p, 1), atol=1e-15)


def test_r2_bad_arguments():
    with pytest.raises(ValueError, match="unknown leg"):
        biped_r2.foot_jacobian(np.zeros(7), None, "middle")
    with pytest.raises(ValueError, match="7 entries"):
        biped_r2.foot_positions(np.zeros(4))


# --- inverse kinematics ----------------------------------------------------------------
def _reachable_targets(rng, l1, l2, n):
    r = rng.uniform(abs(l1 - l2) + 0.02, l1 + l2 - 1e-3, n)
    angle = rng.uniform(-np.pi, np.pi, n)
    return np.stack([r * np.sin(angle), -r * np.cos(angle)], axis=-1)


@pytest.mark.parametrize("module, params", [(hopper_r1, HopperR1Params()),
                                            (biped_r2, BipedR2Params())])
def test_ik_round_trip(module, params):
    rng = np.random.default_rng(2)
    fk = hopper_r1.foot_position if module is hopper_r1 else biped_r2.leg_foot_position
    for target in _reachable_targets(rng, params.thigh_length, params.shank_length, N_RANDOM):
        q = module.inverse_kinematics(target, params)
        assert q[1] < 0.0
        np.testing.assert_allclose(fk(q, params), target, atol=1e-10)
    with pytest.raises(ValueError, match="out of reach"):
        module.inverse_kinematics(np.array([0.0, -(params.reach + 1e-3)]), params)
    with pytest.raises(ValueError, match="out of reach"):
        module.inverse_kinematics(np.array([0.0, 0.0]), params.replace(shank_length=0.1))


def test_r2_joint_angles_for_feet_round_trip():
    p = BipedR2Params()
    rng = np.random.default_rng(4)
    for _ in range(N_RANDOM):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-0.8, 0.8, 1),
                            rng.uniform(-1.5, 1.5, 1), rng.uniform(-2.6, -0.2, 1),
                            rng.uniform(-1.5, 1.5, 1), rng.uniform(-2.6, -0.2, 1)])
        feet = biped_r2.foot_positions(q, p)
        q_legs = biped_r2.joint_angles_for_feet(q[:3], feet, p)
        np.testing.assert_allclose(q_legs, q[3:], atol=1e-10)
    with pytest.raises(ValueError, match="out of reach"):
        biped_r2.joint_angles_for_feet(np.zeros(3), np.array([[0.15, -0.3], [-0.15, -0.2]]), p)
