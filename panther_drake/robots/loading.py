"""Loading the robots' URDFs into a MultibodyPlant.

The URDFs live in the top-level ``models/`` directory of the repository, installed as
``panther_drake/models``; Drake finds them as ``package://panther_drake/models/<file>``
once :func:`register_package` has run on a parser.  This is the only module of
:mod:`panther_drake.robots` that needs :mod:`pydrake.multibody`: the parameter modules
(:mod:`~panther_drake.robots.panther`, :mod:`~panther_drake.robots.hopper_r1`,
:mod:`~panther_drake.robots.biped_r2`) are plain data and URDF text.
"""

from __future__ import annotations

import functools
import importlib.resources
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex

from panther_drake.robots import biped_r2, hopper_r1
from panther_drake.robots.biped_r2 import BipedR2Params, biped_r2_urdf
from panther_drake.robots.hopper_r1 import HopperR1Params, hopper_r1_urdf
from panther_drake.robots.panther import PantherParams, panther_description, panther_urdf
from panther_drake.robots.quadruped import (
    LegGeometry,
    QuadrupedDescription,
    QuadrupedModel,
    StateLayout,
)

PACKAGE_NAME = "panther_drake"
#: The directory holding the URDFs (``models/`` of the source tree, or
#: ``site-packages/panther_drake/models`` of an installed wheel).
MODELS_DIR = Path(str(importlib.resources.files("panther_drake.models")))


def register_package(parser: Parser) -> None:
    """Makes ``package://panther_drake/models/...`` URLs resolvable by ``parser``: the
    package root is the directory that holds ``models/``."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(MODELS_DIR.parent))


def model_url(filename: str) -> str:
    """``package://`` URL of a model file in ``models/``."""
    if not (MODELS_DIR / filename).is_file():
        raise FileNotFoundError(f"no model named {filename!r} in {MODELS_DIR}")
    return f"package://{PACKAGE_NAME}/models/{filename}"


def _add(plant: MultibodyPlant, parser: Parser | None, filename: str,
         text: str | None) -> ModelInstanceIndex:
    parser = parser or Parser(plant)
    register_package(parser)
    if text is None:
        (instance,) = parser.AddModels(url=model_url(filename))
    else:
        (instance,) = parser.AddModelsFromString(text, "urdf")
    return instance


def load_panther(plant: MultibodyPlant, params: PantherParams | None = None,
                 parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds Panther to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/panther.urdf``; other
    parameters load the URDF generated for them (:func:`~panther_drake.robots.panther.
    panther_urdf`).
    """
    default = params is None or params == PantherParams()
    return _add(plant, parser, "panther.urdf", None if default else panther_urdf(params))


def load_hopper_r1(plant: MultibodyPlant, params: HopperR1Params | None = None,
                   parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds R1 to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/hopper_r1.urdf``; any other
    parameters (e.g. :meth:`HopperR1Params.chapter5`) load the URDF generated for them.
    Pass ``parser`` to control naming (e.g. auto-renaming).
    """
    default = params is None or params == HopperR1Params()
    return _add(plant, parser, hopper_r1.URDF_FILENAME,
                None if default else hopper_r1_urdf(params))


def load_biped_r2(plant: MultibodyPlant, params: BipedR2Params | None = None,
                  parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds R2 to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/biped_r2.urdf``; any other
    parameters load the URDF generated for them.
    """
    default = params is None or params == BipedR2Params()
    return _add(plant, parser, biped_r2.URDF_FILENAME,
                None if default else biped_r2_urdf(params))


def load_quadruped(plant: MultibodyPlant, description: QuadrupedDescription,
                   parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds the quadruped of ``description`` (its URDF, mended if it needs it:
    :func:`panther_drake.robots.description.prepared_urdf`) to ``plant`` (before
    ``Finalize``), with its packages registered.

    Raises:
        RobotDescriptionError: the description does not fit its URDF (naming the field).
    """
    from panther_drake.robots.description import package_paths, prepared_urdf

    parser = parser or Parser(plant)
    package_map = parser.package_map()
    for name, path in package_paths(description).items():
        if not package_map.Contains(name):
            package_map.Add(name, path)
    urdf = prepared_urdf(description)
    try:
        if urdf.startswith("package://"):
            (instance,) = parser.AddModels(url=urdf)
        else:
            (instance,) = parser.AddModels(urdf)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise description.error("urdf", f"Drake cannot parse it: {first}") from None
    return instance


def position_indices(plant: MultibodyPlant, instance: ModelInstanceIndex,
                     joint_names: tuple[str, ...]) -> np.ndarray:
    """Indices into the plant's ``q`` of the named 1-DoF joints (all of R1's and R2's
    joints are 1-DoF, so these index ``v`` too): ``q_plant[idx] = q``, with ``q`` in the
    order of ``joint_names`` (e.g. :data:`panther_drake.robots.hopper_r1.JOINT_NAMES`)."""
    return np.array([plant.GetJointByName(n, instance).position_start() for n in joint_names])


# --- a quadruped's model, derived from its URDF ---------------------------------------------


def _spatial_inertia(plant: MultibodyPlant, context, frame, bodies) -> tuple[float, np.ndarray,
                                                                             np.ndarray]:
    """(mass, CoM in ``frame``, rotational inertia about the CoM in ``frame``'s axes) of
    ``bodies`` at ``context``."""
    M = plant.CalcSpatialInertia(context, frame, [b.index() for b in bodies])
    mass = float(M.get_mass())
    com = np.asarray(M.get_com(), dtype=float).copy() if mass > 0.0 else np.zeros(3)
    inertia = (M.Shift(com).CalcRotationalInertia().CopyToFullMatrix3() if mass > 0.0
               else np.zeros((3, 3)))
    return mass, com, inertia


def quadruped_model(description: QuadrupedDescription) -> QuadrupedModel:
    """The :class:`~panther_drake.robots.quadruped.QuadrupedModel` of ``description``,
    derived from its URDF through a MultibodyPlant (see that module's docstring).

    A leg is the chain of its three joints; each joint's parent may be the link before
    it or any body welded to it (Go1's rotors, A1's shoulder), and those welded bodies
    count as that link.  The offsets are read between the joints' frames at zero angles,
    so link frames need not sit at the joints.

    Raises:
        RobotDescriptionError: naming the description's field: a link or joint that is
            missing, a base that is not floating, fewer than 12 revolute joints, a leg
            that is not abduction-hip-knee with joint frames parallel to the base's, feet
            without a sphere, a limit that is not positive, or a nominal stance out of
            the legs' reach.
    """
    from pydrake.geometry import Box, SceneGraph, Sphere
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import RevoluteJoint
    from pydrake.systems.framework import DiagramBuilder

    from panther_drake.robots.kinematics import inverse_kinematics

    d = description.validate()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    assert isinstance(scene_graph, SceneGraph)
    instance = load_quadruped(plant, d)
    plant.Finalize()
    context = plant.CreateDefaultContext()

    def joint(k: int):
        name = d.joint_names[k]
        if not plant.HasJointNamed(name, instance):
            raise d.error(f"joint_names[{k}]", f"no joint {name!r} in the URDF")
        j = plant.GetJointByName(name, instance)
        if not isinstance(j, RevoluteJoint):
            raise d.error(f"joint_names[{k}]", f"joint {name!r} is not revolute")
        return j

    def body(field_name: str, name: str):
        if not plant.HasBodyNamed(name, instance):
            raise d.error(field_name, f"no link {name!r} in the URDF")
        return plant.GetBodyByName(name, instance)

    revolute = [plant.get_joint(j) for j in plant.GetJointIndices(instance)
                if isinstance(plant.get_joint(j), RevoluteJoint)]
    if len(revolute) < 12:
        raise d.error("joint_names", f"the URDF has {len(revolute)} revolute joints; a "
                      "quadruped needs 12 leg joints")
    base = body("base_link", d.base_link)
    if not base.is_floating_base_body():
        floating = [plant.get_body(b).name() for b in plant.GetBodyIndices(instance)
                    if plant.get_body(b).is_floating_base_body()]
        hint = (f" (the floating base is {floating[0]!r})" if floating
                else " (the URDF fixes the robot to the world)")
        raise d.error("base_link", f"{d.base_link!r} is not a floating base{hint}")

    def welded(b) -> set[int]:
        return {int(w.index()) for w in plant.GetBodiesWeldedTo(b)} | {int(b.index())}

    def parallel(X, what: str) -> np.ndarray:
        if not np.allclose(X.rotation().matrix(), np.eye(3), atol=1e-9):
            raise d.error("joint_names", f"{what}: the joint frames must be parallel to the "
                          "base's at zero angles (URDF joint origins with rpy = 0)")
        return X.translation().copy()

    def axis_sign(jt, axis: int, k: int) -> float:
        a = np.asarray(jt.revolute_axis(), dtype=float)
        e = np.zeros(3)
        e[axis] = 1.0
        for sign in (1.0, -1.0):
            if np.allclose(a, sign * e, atol=1e-9):
                return sign
        raise d.error(f"joint_names[{k}]", f"joint {jt.name()!r} turns about {a}; an "
                      f"abduction-hip-knee leg needs {'xyy'[axis]} there")

    actuators = {plant.get_joint_actuator(a).joint().index(): plant.get_joint_actuator(a)
                 for a in plant.GetJointActuatorIndices(instance)}
    offsets = np.zeros((4, 4, 3))
    signs = np.ones((4, 3))
    link_mass, link_com = np.zeros((4, 3)), np.zeros((4, 3, 3))
    link_inertia, rotor = np.zeros((4, 3, 3, 3)), np.zeros((4, 3))
    effort, speed = np.zeros(12), np.zeros(12)
    lower, upper = np.zeros(12), np.zeros(12)
    foot_radii = []
    inspector = scene_graph.model_inspector()
    B = base.body_frame()
    for i in range(4):
        chain = [joint(3 * i + j) for j in range(3)]
        parent, parent_frame = base, B
        for j, jt in enumerate(chain):
            k = 3 * i + j
            what = f"joint {jt.name()!r}"
            if int(jt.parent_body().index()) not in welded(parent):
                raise d.error(f"joint_names[{k}]", f"{what} does not follow "
                              f"{parent.name()!r}: the leg's joints must be ABAD, HIP, KNEE "
                              "in that order")
            offsets[i, j] = parallel(plant.CalcRelativeTransform(
                context, parent_frame, jt.frame_on_parent()), what)
            parallel(plant.CalcRelativeTransform(context, B, jt.frame_on_child()), what)
            signs[i, j] = axis_sign(jt, 0 if j == 0 else 1, k)
            lower[k], upper[k] = jt.position_lower_limits()[0], jt.position_upper_limits()[0]
            speed[k] = jt.velocity_upper_limits()[0]
            actuator = actuators.get(jt.index())
            if actuator is None:
                raise d.error("add_actuators", f"{what} has no actuator")
            effort[k] = actuator.effort_limit()
            rotor[i, j] = actuator.default_gear_ratio() ** 2 * actuator.default_rotor_inertia()
            parent, parent_frame = jt.child_body(), jt.frame_on_child()
        foot = body(f"foot_links[{i}]", d.foot_links[i])
        if int(foot.index()) not in welded(parent):
            raise d.error(f"foot_links[{i}]", f"link {foot.name()!r} is not welded to the "
                          f"shank {parent.name()!r} of joint {chain[2].name()!r}")
        offsets[i, 3] = plant.CalcRelativeTransform(context, parent_frame,
                                                    foot.body_frame()).translation()
        # The links' inertias, in the frames of the joints before them; the bodies welded
        # to a link (rotors, the foot) count as that link.
        for j, jt in enumerate(chain):
            bodies = [plant.get_body(BodyIndex(b)) for b in sorted(welded(jt.child_body()))]
            link_mass[i, j], link_com[i, j], link_inertia[i, j] = _spatial_inertia(
                plant, context, jt.frame_on_child(), bodies)
        spheres = [inspector.GetShape(g) for g in plant.GetCollisionGeometriesForBody(foot)]
        spheres = [s for s in spheres if isinstance(s, Sphere)]
        if spheres:
            foot_radii.append(spheres[0].radius())
    for field_name, values, unit in (("effort_limits", effort, "N m"),
                                     ("velocity_limits", speed, "rad/s")):
        bad = [k for k in range(12) if not (np.isfinite(values[k]) and values[k] > 0.0)]
        if bad:
            k = bad[0]
            raise d.error(field_name, f"joint {d.joint_names[k]!r} has the limit "
                          f"{values[k]:g} {unit} in the URDF; give {field_name}")
    if not np.all(rotor > 0.0):
        k = int(np.flatnonzero(~(rotor.ravel() > 0.0))[0])
        raise d.error("rotor_inertia", f"joint {d.joint_names[k]!r} has no rotor inertia in "
                      "the URDF; give rotor_inertia (the knees' is the contact observer's "
                      "I^kn, (2.18))")
    if d.foot_radius is not None:
        foot_radius = float(d.foot_radius)
    elif len(foot_radii) == 4 and np.ptp(foot_radii) < 1e-9:
        foot_radius = float(foot_radii[0])
    else:
        raise d.error("foot_radius", "the feet have no (equal) sphere collision geometry; "
                      "give foot_radius")
    legs = LegGeometry(offsets[:, 0].copy(), offsets[:, 1].copy(), offsets[:, 2].copy(),
                       offsets[:, 3].copy(), signs, link_mass, link_com, link_inertia, rotor)

    # The nominal stance: feet straight below the hips, the spheres on the ground.
    q_nominal = np.zeros(12)
    for i in range(4):
        target = legs.abad_origin[i] + legs.hip_origin[i]
        target[1] += legs.knee_origin[i, 1] + legs.foot_origin[i, 1]  # Solo12's offsets
        target[2] = -(d.nominal_height - foot_radius)
        lo, hi = lower[3 * i + 2], upper[3 * i + 2]
        if d.knee_signs is not None:
            sign = float(d.knee_signs[i])
        elif np.isfinite(lo) and np.isfinite(hi) and lo * hi >= 0.0 and lo + hi != 0.0:
            sign = float(np.sign(lo + hi))
        else:
            sign = -1.0
        knee0 = sign * 1.0
        q0 = np.array([0.0, -0.5 * knee0, knee0]) * signs[i]
        try:
            q_nominal[3 * i: 3 * i + 3] = inverse_kinematics(legs, i, target, q0)
        except ValueError as e:
            raise d.error("nominal_height", f"{d.nominal_height} m is out of the legs' "
                          f"reach ({e})") from None
    for name, q in zip(d.joint_names, q_nominal, strict=True):
        plant.GetJointByName(name, instance).set_angle(context, q)
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
    mass, com_B, inertia_B = _spatial_inertia(plant, context, B, bodies)
    if d.srb_inertia is None:
        srb_inertia = inertia_B.copy()
    else:
        s = np.asarray(d.srb_inertia, dtype=float)
        srb_inertia = np.diag(s) if s.size == 3 else s.reshape(3, 3)
    boxes = [inspector.GetShape(g) for g in plant.GetCollisionGeometriesForBody(base)]
    boxes = [b for b in boxes if isinstance(b, Box)]
    if boxes:
        body_size = np.array([boxes[0].width(), boxes[0].depth(), boxes[0].height()])
    else:
        hips = legs.abad_origin + legs.hip_origin
        body_size = np.array([np.ptp(hips[:, 0]), np.ptp(hips[:, 1]), 0.05])
    arrays = (com_B, inertia_B, srb_inertia, q_nominal, effort, speed, lower, upper,
              body_size, *legs)
    for a in arrays:
        a.setflags(write=False)
    return QuadrupedModel(
        name=d.name, joint_names=tuple(d.joint_names), mass=mass, com_B=com_B,
        inertia_B=inertia_B, srb_inertia_B=srb_inertia, legs=legs, foot_radius=foot_radius,
        nominal_height=float(d.nominal_height), nominal_joint_angles=q_nominal,
        effort_limit=effort, velocity_limit=speed, position_lower=lower, position_upper=upper,
        body_size=body_size, description=d)


@functools.lru_cache(maxsize=8)
def robot_model(source: str) -> QuadrupedModel:
    """The model of a shipped robot (``panther``, ``go1``, ``a1``, ``solo12``) or of a
    description YAML file (:func:`panther_drake.robots.description.load_description`).
    Memoized by name or path (a file edited during a session is not reloaded)."""
    from panther_drake.robots.description import load_description

    return quadruped_model(load_description(source))


@functools.lru_cache(maxsize=4)
def panther_model(params: PantherParams | None = None) -> QuadrupedModel:
    """Panther's :class:`~panther_drake.robots.quadruped.QuadrupedModel`, from
    ``models/panther.urdf`` (or the URDF generated for ``params``) and
    :func:`~panther_drake.robots.panther.panther_description`.  Memoized: the model is
    immutable and a pure function of ``params``."""
    return quadruped_model(panther_description(params))


def state_layout(plant: MultibodyPlant, instance: ModelInstanceIndex,
                 joint_names: tuple[str, ...], base_link: str = "base") -> StateLayout:
    """The :class:`~panther_drake.robots.quadruped.StateLayout` of ``instance`` in the
    finalized ``plant`` (the floating base and the joints named ``joint_names``)."""
    q_full = np.arange(plant.num_positions(), dtype=float)
    v_full = np.arange(plant.num_velocities(), dtype=float)
    q_of = {int(k): i for i, k in enumerate(plant.GetPositionsFromArray(instance, q_full))}
    v_of = {int(k): i for i, k in enumerate(plant.GetVelocitiesFromArray(instance, v_full))}
    base = plant.GetBodyByName(base_link, instance)
    if not base.is_floating_base_body():
        raise ValueError(f"{base_link!r} is not a floating base")
    q0, v0 = base.floating_positions_start(), base.floating_velocities_start_in_v()
    joints = [plant.GetJointByName(n, instance) for n in joint_names]
    return StateLayout(
        nq=plant.num_positions(instance), nv=plant.num_velocities(instance),
        base_q=np.array([q_of[q0 + k] for k in range(7)]),
        base_v=np.array([v_of[v0 + k] for k in range(6)]),
        joint_q=np.array([q_of[j.position_start()] for j in joints]),
        joint_v=np.array([v_of[j.velocity_start()] for j in joints]))
