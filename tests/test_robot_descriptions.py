"""Robot description files (models/robots/*.yaml): Panther's gives the dataclass's robot;
the community quadrupeds of example-robot-data (skipped when it is not installed) load
as 12-actuator quadrupeds whose derived kinematics match MultibodyPlant; bad
descriptions fail in one line naming the field."""

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from panther_drake.catalog import ROBOTS
from panther_drake.dynamics.swing_leg import swing_leg_dynamics
from panther_drake.errors import RobotDescriptionError
from panther_drake.robots import kinematics
from panther_drake.robots.actuator import J_OUT
from panther_drake.robots.description import (
    example_robot_data_dir,
    load_description,
    urdf_file,
)
from panther_drake.robots.loading import load_quadruped, panther_model, quadruped_model
from panther_drake.robots.panther import PantherParams

COMMUNITY = ("go1", "a1", "solo12")
needs_erd = pytest.mark.skipif(example_robot_data_dir() is None,
                               reason="example-robot-data is not installed "
                                      "(pip install 'panther-drake[robots]')")


def test_panther_yaml_gives_the_dataclass_robot():
    """models/robots/panther.yaml derives the mass (Table 2.1: 5.5 kg) and the composite
    inertia PantherParams generates the URDF from, and the same model as
    panther_model()."""
    params = PantherParams()
    model = quadruped_model(load_description("panther"))
    assert model.mass == pytest.approx(params.total_mass, abs=1e-12)
    np.testing.assert_allclose(model.inertia_B, params.composite_inertia(), atol=1e-11)
    np.testing.assert_allclose(model.srb_inertia_B, np.diag(params.inertia_table))  # Table 2.1
    reference = panther_model()
    for name in ("com_B", "nominal_joint_angles", "effort_limit", "velocity_limit"):
        np.testing.assert_array_equal(getattr(model, name), getattr(reference, name))
    for a, b in zip(model.legs, reference.legs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_every_shipped_robot_has_a_description():
    for name in ROBOTS:
        assert load_description(name).name == name


def _urdf_mass(name: str) -> float:
    """The sum of the URDF's <mass> elements, read from the file itself."""
    root = ET.parse(urdf_file(load_description(name))).getroot()
    return sum(float(m.get("value")) for m in root.iter("mass"))


@needs_erd
@pytest.mark.parametrize("name", COMMUNITY)
def test_community_robot_loads_with_12_actuators_in_order(name):
    d = load_description(name)
    model = quadruped_model(d)
    assert model.mass == pytest.approx(_urdf_mass(name), rel=1e-6)
    plant = MultibodyPlant(1e-3)
    instance = load_quadruped(plant, d)
    plant.Finalize()
    actuated = [plant.get_joint_actuator(i).joint().name()
                for i in plant.GetJointActuatorIndices(instance)]
    assert actuated == list(d.joint_names)
    assert np.all(model.effort_limit > 0) and np.all(model.effort_limit < 100)
    assert np.all(model.velocity_limit > 0) and np.all(model.velocity_limit < 100)
    # The nominal stance puts the four feet on the ground below the hips.
    feet = kinematics.foot_positions(model.legs, model.nominal_joint_angles)
    np.testing.assert_allclose(feet[:, 2], -(model.nominal_height - model.foot_radius),
                               atol=1e-9)
    np.testing.assert_allclose(feet[:, 0], model.hip_positions_B[:, 0], atol=1e-9)


def test_go1_numbers():
    """Go1's URDF as the issue measured it: 13.1 kg, thigh and shank 0.213 m."""
    if example_robot_data_dir() is None:
        pytest.skip("example-robot-data is not installed")
    model = quadruped_model(load_description("go1"))
    assert model.mass == pytest.approx(13.1, abs=0.01)
    np.testing.assert_allclose(model.thigh_lengths, 0.213)
    np.testing.assert_allclose(model.shank_lengths, 0.213)
    np.testing.assert_allclose(np.abs(model.hip_positions_B), [[0.1881, 0.04675 + 0.08, 0]] * 4,
                               atol=1e-12)


@needs_erd
@pytest.mark.parametrize("name", ["go1", "solo12"])
def test_community_kinematics_match_the_plant(name):
    """The analytic leg kinematics derived from the plant (offsets between joint frames,
    welded rotor bodies, Solo12's knee and foot offsets along y) against MultibodyPlant:
    foot positions, Jacobians, J_dot v and the shank rates, at random states; and the
    swing-leg dynamics D, h of (2.14) against the plant's mass matrix and bias term."""
    d = load_description(name)
    model = quadruped_model(d)
    plant = MultibodyPlant(0.0)
    instance = load_quadruped(plant, d)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(d.base_link, instance),
                     RigidTransform())
    plant.Finalize()
    context = plant.CreateDefaultContext()
    joints = [plant.GetJointByName(n, instance) for n in d.joint_names]
    world = plant.world_frame()
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = model.nominal_joint_angles + rng.uniform(-0.5, 0.5, 12)
        v = rng.uniform(-8.0, 8.0, 12)
        v_plant = np.zeros(plant.num_velocities())
        for j, qj, vj in zip(joints, q, v, strict=True):
            j.set_angle(context, qj)
            v_plant[j.velocity_start()] = vj
        plant.SetVelocities(context, v_plant)
        columns = [j.velocity_start() for j in joints]
        k = kinematics.compute_leg_kinematics(model.legs, q, v)
        for i, foot_name in enumerate(d.foot_links):
            foot = plant.GetFrameByName(foot_name, instance)
            p = plant.CalcPointsPositions(context, foot, np.zeros(3), world).ravel()
            J = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, foot, np.zeros(3), world, world)[:, columns]
            bias = plant.CalcBiasTranslationalAcceleration(
                context, JacobianWrtVariable.kV, foot, np.zeros(3), world, world).ravel()
            w = plant.EvalBodySpatialVelocityInWorld(context, joints[3 * i + 2].child_body())
            np.testing.assert_allclose(k["p_BF"][i], p, atol=1e-12)
            np.testing.assert_allclose(k["J"][i], J[:, 3 * i: 3 * i + 3], atol=1e-12)
            np.testing.assert_allclose(k["jdot_v"][i], bias, atol=1e-10)
            np.testing.assert_allclose(k["w_BS"][i], w.rotational(), atol=1e-12)
        M = plant.CalcMassMatrix(context)[np.ix_(columns, columns)]
        h_plant = (plant.CalcBiasTerm(context)
                   - plant.CalcGravityGeneralizedForces(context))[columns]
        D, h = swing_leg_dynamics(model.legs, q, v)
        for i in range(4):
            leg = slice(3 * i, 3 * i + 3)
            np.testing.assert_allclose(D[i], M[leg, leg], rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(h[i], h_plant[leg], rtol=1e-10, atol=1e-10)


def _panther(**change) -> object:
    return dataclasses.replace(load_description("panther"), **change)


@pytest.mark.parametrize("change, field", [
    (dict(foot_links=["FL_foot", "FR_foot", "HL_foot", "nope"]), "foot_links[3]"),
    (dict(base_link="trunk"), "base_link"),
    (dict(joint_names=["FL_abad"] * 12), "joint_names"),
    (dict(joint_names=[f"j{k}" for k in range(11)]), "joint_names"),
    (dict(effort_limits=[8.0, 0.0, 9.0]), "effort_limits"),
    (dict(velocity_limits=[-1.0, 30.0, 30.0]), "velocity_limits"),
    (dict(nominal_height=0.5), "nominal_height"),
    (dict(knee_signs=[0, 1, 1, 1]), "knee_signs"),
    (dict(rotor_inertia=[1e-3, 0.0, 1e-3]), "rotor_inertia"),
])
def test_bad_description_names_the_field(change, field):
    with pytest.raises(RobotDescriptionError) as e:
        quadruped_model(_panther(**change))
    message = str(e.value)
    assert "\n" not in message
    assert f"'panther': {field}:" in message


def _panther_urdf_variant(tmp_path, edit) -> str:
    path = urdf_file(load_description("panther"))
    root = ET.parse(path).getroot()
    edit(root)
    out = tmp_path / "variant.urdf"
    out.write_text(ET.tostring(root, encoding="unicode"))
    return str(out)


def test_urdf_problems_name_the_field(tmp_path):
    """A base fixed to the world, a leg joint without a transmission, a zero effort
    limit, a leg joint that is not revolute (11 leg joints) in the URDF: each a one-line
    error naming the field that fixes it."""

    def fix_to_world(root):
        ET.SubElement(root, "link", name="world")
        j = ET.SubElement(root, "joint", name="weld", type="fixed")
        ET.SubElement(j, "parent", link="world")
        ET.SubElement(j, "child", link="base")

    def drop_transmission(root):
        root.remove(next(t for t in root.findall("transmission")
                         if t.find("joint").get("name") == "HR_knee"))

    def zero_effort(root):
        next(j for j in root.findall("joint") if j.get("name") == "FR_hip") \
            .find("limit").set("effort", "0")

    def weld_a_knee(root):  # 11 leg joints left
        next(j for j in root.findall("joint") if j.get("name") == "HR_knee").set("type",
                                                                                "fixed")

    for edit, field in ((fix_to_world, "base_link"), (drop_transmission, "add_actuators"),
                        (zero_effort, "effort_limits"), (weld_a_knee, r"joint_names\[11\]")):
        with pytest.raises(RobotDescriptionError, match=rf"'panther': {field}:"):
            quadruped_model(_panther(urdf=_panther_urdf_variant(tmp_path, edit)))
    # add_actuators mends the missing transmission (and rotor_inertia gives its inertia:
    # Table 2.2's J_out).
    model = quadruped_model(_panther(urdf=_panther_urdf_variant(tmp_path, drop_transmission),
                                     add_actuators=True, rotor_inertia=list(J_OUT.values())))
    assert model.mass == pytest.approx(5.5)
    np.testing.assert_allclose(model.knee_rotor_inertia, J_OUT["knee"])


@needs_erd
def test_missing_rotor_inertia_names_the_field():
    """Go1's URDF has no reflected rotor inertia; the contact observer (2.18) needs the
    knees'.  The description's rotor_inertia reaches the plant's mass matrix."""
    d = load_description("go1")
    with pytest.raises(RobotDescriptionError, match=r"'go1': rotor_inertia:"):
        quadruped_model(dataclasses.replace(d, rotor_inertia=None))
    model = quadruped_model(d)
    np.testing.assert_allclose(model.legs.rotor_inertia, np.tile(d.rotor_inertia, (4, 1)))


@needs_erd
def test_unusable_collision_mesh_names_the_field():
    """Solo12 collides with .stl meshes (Drake's convex hull takes .obj, .vtk, .gltf)."""
    d = dataclasses.replace(load_description("solo12"), replace_collisions=False)
    with pytest.raises(RobotDescriptionError, match=r"replace_collisions: .*\.stl"):
        quadruped_model(d)


def test_missing_file_and_unknown_key(tmp_path):
    with pytest.raises(RobotDescriptionError, match="no such file"):
        load_description(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nurdf: x.urdf\nfoot_link: [a]\n")
    with pytest.raises(RobotDescriptionError, match="foot_link"):
        load_description(bad)


def test_a_new_robot_from_a_yaml_file_next_to_its_urdf(tmp_path):
    """A user's description: a URDF path relative to the YAML file, a package of its own,
    the joints and feet named; it derives the robot the URDF holds (here Panther's)."""
    (tmp_path / "urdf").mkdir()
    (tmp_path / "urdf" / "robot.urdf").write_text(
        urdf_file(load_description("panther")).read_text())
    (tmp_path / "robot.yaml").write_text(
        "name: mine\nurdf: urdf/robot.urdf\npackages: {mine: urdf}\nnominal_height: 0.18\n"
        "foot_links: [FL_foot, FR_foot, HL_foot, HR_foot]\n")
    d = load_description(tmp_path / "robot.yaml")
    assert d.packages["mine"] == str(tmp_path / "urdf")
    model = quadruped_model(d)
    assert model.mass == pytest.approx(PantherParams().total_mass)
    feet = kinematics.foot_positions(model.legs, model.nominal_joint_angles)
    np.testing.assert_allclose(feet[:, 2], -(0.18 - model.foot_radius), atol=1e-9)


@needs_erd
def test_solo12_visual_stl_meshes_are_drawn_as_obj():
    """Drake's Meshcat draws .obj, .gltf and .dae only: Solo12's .stl visuals are loaded as
    .obj copies with the same vertices (its bounding box to float32 precision)."""
    from pydrake.geometry import Mesh, Role
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from panther_drake.robots.description import _read_stl, prepared_urdf

    d = load_description("solo12")
    mended = ET.parse(prepared_urdf(d)).getroot()
    visuals = [m.get("filename") for v in mended.iter("visual") for m in v.iter("mesh")]
    assert visuals and all(f.endswith(".obj") for f in visuals)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    load_quadruped(plant, d)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    meshes = [inspector.GetShape(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)
              if isinstance(inspector.GetShape(g), Mesh)]
    assert len(meshes) == 17  # the base, 4 x (shoulder, upper leg, lower leg, foot)
    assert all(m.extension() == ".obj" for m in meshes)
    source = urdf_file(d).parent.parent / "meshes/stl/solo12/solo_12_base.stl"
    stl = _read_stl(source).reshape(-1, 3)
    (obj,) = [str(m.source().path()) for m in meshes
              if "solo_12_base" in str(m.source().path())]
    v = np.array([[float(x) for x in line.split()[1:]] for line in open(obj)
                  if line.startswith("v ")])
    np.testing.assert_allclose(v.min(axis=0), stl.min(axis=0), atol=1e-7)
    np.testing.assert_allclose(v.max(axis=0), stl.max(axis=0), atol=1e-7)
