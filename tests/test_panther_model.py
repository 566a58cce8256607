"""Panther's URDF against its parameters (Table 2.1, 2.2); the nominal stance they define.
(The robot model's kinematics are tested against the plant in test_quadruped_model.py.)"""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

from panther_drake.robots import actuator, kinematics
from panther_drake.robots.loading import MODELS_DIR, load_panther, panther_model
from panther_drake.robots.panther import (
    JOINT_NAMES_PER_LEG,
    LEG_NAMES,
    PantherParams,
    panther_urdf,
)

PARAMS = PantherParams()


@pytest.fixture(scope="module")
def panther():
    plant = MultibodyPlant(time_step=1e-3)
    model = load_panther(plant)
    plant.Finalize()
    return plant, model, plant.CreateDefaultContext()


def _set_joints(plant, model, context, q12):
    for i, name in enumerate(LEG_NAMES):
        for j, joint in enumerate(JOINT_NAMES_PER_LEG):
            plant.GetJointByName(f"{name}_{joint}", model).set_angle(context, q12[3 * i + j])


def test_committed_urdf_is_generated_from_parameters():
    assert (MODELS_DIR / "panther.urdf").read_text() == panther_urdf(PARAMS)


def test_masses(panther):
    plant, model, context = panther
    assert plant.CalcTotalMass(context, [model]) == pytest.approx(5.5, abs=1e-12)  # Table 2.1
    legs = sum(plant.GetBodyByName(f"{n}_{link}", model).default_mass()
               for n in LEG_NAMES for link in ("abad_link", "thigh", "shank"))
    assert legs < 0.10 * 5.5  # Section 2.1.3: light legs
    assert legs == pytest.approx(4 * PARAMS.leg_mass)


def test_lengths_and_axes(panther):
    plant, model, context = panther
    base = plant.GetBodyByName("base", model).body_frame()

    def position(frame_name):
        frame = plant.GetFrameByName(frame_name, model)
        return plant.CalcPointsPositions(context, frame, np.zeros(3), base).ravel()

    hip = {n: plant.GetJointByName(f"{n}_hip", model).frame_on_child().name() for n in LEG_NAMES}
    # Body length 0.301 m between hip motors (Table 2.1).
    assert position(hip["FL"])[0] - position(hip["HL"])[0] == pytest.approx(0.301, abs=1e-12)
    for n in LEG_NAMES:
        knee = position(plant.GetJointByName(f"{n}_knee", model).frame_on_child().name())
        foot = position(f"{n}_foot")
        h = position(hip[n])
        assert np.linalg.norm(knee - h) == pytest.approx(0.14, abs=1e-12)  # thigh
        assert np.linalg.norm(foot - knee) == pytest.approx(0.14, abs=1e-12)  # shank
        axes = [plant.GetJointByName(f"{n}_{j}", model).revolute_axis()
                for j in JOINT_NAMES_PER_LEG]
        np.testing.assert_allclose(axes, [[1, 0, 0], [0, 1, 0], [0, 1, 0]], atol=1e-15)


def test_limits_and_reflected_inertia(panther):
    plant, model, _ = panther
    for n in LEG_NAMES:
        for j in JOINT_NAMES_PER_LEG:
            joint = plant.GetJointByName(f"{n}_{j}", model)
            act = plant.GetJointActuatorByName(f"{n}_{j}_motor", model)
            torque, speed = (8.41, 79.8) if j == "abad" else (9.811, 33.4)  # Table 2.1
            assert act.effort_limit() == pytest.approx(torque, abs=1e-12)
            assert joint.velocity_upper_limits()[0] == pytest.approx(speed, abs=1e-12)
            assert joint.velocity_lower_limits()[0] == pytest.approx(-speed, abs=1e-12)
            # Table 2.2: reflected inertia J_out = GR^2 * rotor inertia.
            assert act.default_gear_ratio() == pytest.approx(23.36, abs=1e-12)
            j_out = act.default_gear_ratio() ** 2 * act.default_rotor_inertia()
            assert j_out == pytest.approx(actuator.J_OUT[j], rel=1e-9)
        hip = plant.GetJointByName(f"{n}_hip", model)
        assert np.isinf(hip.position_upper_limits()[0])  # 360 deg hip (Section 2.1.3)
        knee = plant.GetJointByName(f"{n}_knee", model)
        assert knee.position_upper_limits()[0] <= 0.0  # knee bends backward only


def test_reflected_inertia_in_mass_matrix(panther):
    plant, model, context = panther
    M = plant.CalcMassMatrix(context)
    joint = plant.GetJointByName("FL_knee", model)
    # Knee at rest: the shank about the knee axis plus the reflected rotor inertia.
    shank = plant.GetBodyByName("FL_shank", model)
    I_shank = shank.default_spatial_inertia().Shift(np.zeros(3))
    link_part = I_shank.CalcRotationalInertia().CopyToFullMatrix3()[1, 1]
    assert M[joint.velocity_start(), joint.velocity_start()] == pytest.approx(
        link_part + 1.06e-3, rel=1e-9)  # Table 2.2, J_out K


def test_composite_inertia_is_valid_and_close_to_table(panther):
    plant, model, context = panther
    _set_joints(plant, model, context, PARAMS.nominal_joint_angles())
    base = plant.GetBodyByName("base", model)
    bodies = [plant.get_body(i).index() for i in plant.GetBodyIndices(model)]
    M_Bo = plant.CalcSpatialInertia(context, base.body_frame(), bodies)
    # The robot's CoM is the body frame's origin in the nominal stance (the URDF is built so).
    np.testing.assert_allclose(M_Bo.get_com(), np.zeros(3), atol=1e-12)
    I = M_Bo.CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(I, PARAMS.composite_inertia(), atol=1e-9)
    assert M_Bo.IsPhysicallyValid()
    moments = np.linalg.eigvalsh(I)
    assert moments[0] + moments[1] >= moments[2]
    table = np.diag(PARAMS.inertia_table)
    # Table 2.1 itself is not realizable ...
    assert table[0, 0] + table[2, 2] < table[1, 1]
    # ... the URDF's composite is within 0.01 kg m^2 of it, entry by entry.
    assert np.max(np.abs(I - table)) < 0.01
    # The base link alone is a valid body at least body_width wide.
    b = np.diag(PARAMS.base_inertia())
    assert b[0] + b[2] - b[1] >= 2 * PARAMS.base_mass * PARAMS.body_width**2 / 12 - 1e-12
    unit = base.default_unit_inertia()
    assert SpatialInertia(PARAMS.base_mass, np.zeros(3), unit).IsPhysicallyValid()


def test_composite_inertia_is_the_closest_valid_one():
    """No valid base inertia gets the composite closer to Table 2.1 (sampled check)."""
    rng = np.random.default_rng(0)
    rest = np.diag(PARAMS.composite_inertia() - PARAMS.base_inertia())
    target = np.asarray(PARAMS.inertia_table)
    best = np.linalg.norm(np.diag(PARAMS.base_inertia()) + rest - target)
    margin = 2 * PARAMS.base_mass * PARAMS.body_width**2 / 12
    b0 = np.diag(PARAMS.base_inertia())
    for _ in range(2000):
        b = b0 + rng.normal(scale=0.003, size=3)
        if b[0] + b[2] - b[1] >= margin and np.all(b > 0):
            assert np.linalg.norm(b + rest - target) >= best - 1e-12


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="leg link masses exceed"):
        PantherParams(total_mass=0.3)
    with pytest.raises(ValueError, match="thigh_length must be positive"):
        PantherParams(thigh_length=0.0)
    with pytest.raises(ValueError, match="out of the legs' reach"):
        PantherParams(nominal_height=0.5)


def test_nominal_stance_puts_feet_under_hips():
    """PantherParams' nominal joint angles (the URDF's source) put every foot centre
    straight below its hip, one foot radius above the ground at the nominal height."""
    q = PARAMS.nominal_joint_angles()
    feet = kinematics.foot_positions(panther_model().legs, q)
    for i, n in enumerate(LEG_NAMES):
        np.testing.assert_allclose(feet[i, :2], PARAMS.hip_position(n)[:2], atol=1e-12)
        assert feet[i, 2] == pytest.approx(-(PARAMS.nominal_height - PARAMS.foot_radius),
                                           abs=1e-12)
    assert q[2] < 0.0  # the knee bends backward (Section 2.1.1)
