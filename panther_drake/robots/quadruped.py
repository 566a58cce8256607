"""What the controllers and estimators know of a 12-DoF quadruped: :class:`QuadrupedModel`.

A quadruped is described by its URDF plus the few facts a URDF does not hold
(:class:`QuadrupedDescription`: which links are the feet, the joint order, the nominal
stance height, an optional inertia for the MPC's single rigid body).  Everything else is
*derived* from the URDF through a MultibodyPlant by
:func:`panther_drake.robots.loading.quadruped_model`: mass, CoM and composite inertia in
the nominal stance, the legs' joint origins and axes, link inertias, reflected rotor
inertias, foot radius and joint limits.  The result, :class:`QuadrupedModel`, is plain
data (numpy arrays); this module imports nothing from Drake, so the control laws that
take a model stay pure.

Conventions.  Body frame B = the base link's frame, x forward, z up.  Legs in the order
FL, FR, HL, HR; each leg is ABAD (about the base's x axis), HIP and KNEE (about the y
axis of the link before them); joint angles are leg-major, ``q[3 i + j]``.  At zero
joint angles every joint frame is parallel to B (checked when the model is derived), so
a leg's kinematics are fixed by four offsets, see :class:`LegGeometry` and
:mod:`panther_drake.robots.kinematics`.  Units SI.

This module must not use string annotations: ``yaml_load_typed`` reads the description's
field types.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.errors import RobotDescriptionError

GRAVITY = 9.81  # m/s^2, the plants' and models' gravity
LEG_NAMES: tuple[str, ...] = ("FL", "FR", "HL", "HR")
JOINTS_PER_LEG: tuple[str, ...] = ("abad", "hip", "knee")


class LegGeometry(NamedTuple):
    """The four legs as arrays, for the compiled laws (a NamedTuple numba can take).

    A leg ``i`` is the chain B -ABAD-> A -HIP-> T (thigh) -KNEE-> S (shank) -> F (foot-sphere
    centre); each frame is parallel to its parent's at zero angle, and each joint turns
    about ``sign * axis`` with axis x for ABAD and y for HIP and KNEE.

    Attributes:
        abad_origin: (4, 3) ABAD joint origin in B (m).
        hip_origin: (4, 3) HIP joint origin in the ABAD link frame A (m).
        knee_origin: (4, 3) KNEE joint origin in the thigh frame T (m).
        foot_origin: (4, 3) foot-sphere centre in the shank frame S (m).
        joint_sign: (4, 3) +1 or -1: the sign of each joint's axis.
        link_mass: (4, 3) masses of the ABAD link, thigh and shank (kg; the foot's
            mass, if any, is lumped into the shank).
        link_com: (4, 3, 3) each link's CoM in its own frame (m).
        link_inertia: (4, 3, 3, 3) each link's rotational inertia about its CoM, in its
            frame (kg m^2).
        rotor_inertia: (4, 3) reflected rotor inertia of each joint, ``gear_ratio^2
            rotor_inertia`` (kg m^2): what Drake adds to the mass matrix's diagonal.
    """

    abad_origin: np.ndarray
    hip_origin: np.ndarray
    knee_origin: np.ndarray
    foot_origin: np.ndarray
    joint_sign: np.ndarray
    link_mass: np.ndarray
    link_com: np.ndarray
    link_inertia: np.ndarray
    rotor_inertia: np.ndarray


class StateLayout(NamedTuple):
    """Where a quadruped's numbers sit in its MultibodyPlant model-instance state
    ``[q, v]`` (the plant's ``get_state_output_port(model)``), as indices into ``q`` and
    ``v`` of the instance.

    Attributes:
        nq, nv: sizes of the instance's ``q`` and ``v``.
        base_q: (7,) the floating base's quaternion ``wxyz`` and position ``p_WB``.
        base_v: (6,) its angular velocity ``w_WB`` and velocity ``v_WB`` (both in W).
        joint_q, joint_v: (12,) the leg joints in the controllers' order.
    """

    nq: int
    nv: int
    base_q: np.ndarray
    base_v: np.ndarray
    joint_q: np.ndarray
    joint_v: np.ndarray


@dataclass
class QuadrupedDescription:
    """The facts of a quadruped that its URDF does not hold (plain data; the schema of a
    robot description YAML, loaded by :func:`panther_drake.robots.loading.load_description`).

    Everything else (mass, CoM, composite inertia in the nominal stance, hip positions,
    link lengths, abduction offsets, joint axes, link inertias, rotor inertias, ranges) is
    derived from the URDF through a MultibodyPlant.

    Attributes:
        name: label.
        urdf: ``package://`` URL or file path of the URDF (a relative path in a YAML file
            is relative to that file).
        packages: package name -> directory, registered before parsing (relative paths
            as for ``urdf``).  ``panther_drake`` and, when installed,
            ``example-robot-data`` are always registered.
        base_link: the floating base's link (the URDF's root link).
        joint_names: the 12 leg joints, leg-major FL, FR, HL, HR x ABAD, HIP, KNEE (the
            controllers' order; the actuators are made to follow it).
        foot_links: the links (FL, FR, HL, HR) whose frame origin is the centre of the
            spherical foot.
        foot_radius: radius of the feet (m); ``None`` reads it from the foot links'
            sphere collision geometry.
        nominal_height: height of the base frame above flat ground in the nominal
            stance (feet straight below the hips) (m).
        srb_inertia: the rotational inertia (kg m^2, about the CoM, B axes) the MPC's
            single rigid body uses: 3 numbers (a diagonal) or 9 (row-major); ``None``
            uses the composite inertia derived from the URDF.
        add_actuators: give every leg joint an actuator when the URDF declares no
            ``<transmission>`` for it (e.g. A1's and Solo12's URDFs); otherwise a leg
            joint without one is an error.
        replace_collisions: drop the URDF's collision geometry and collide with a sphere
            of ``foot_radius`` at each foot and a box ``body_box`` on the base (for URDFs
            whose collision meshes Drake cannot use, e.g. Solo12's ``.stl``, or whose
            leg boxes would touch the ground).
        body_box: size (m) of the base's collision box, centred on the base frame, when
            ``replace_collisions``; ``None`` keeps the size of a box the URDF gives the
            base (or a link welded to it), else no body box.
        foot_stiffness: point-contact stiffness of the feet (N/m) when
            ``replace_collisions``; ``None`` scales Panther's 1e4 N/m with the mass
            (the same static deflection, about 1.3 mm per foot in a four-foot stance).
        effort_limits, velocity_limits: joint torque (N m) and speed (rad/s) limits in
            place of the URDF's: 3 numbers (ABAD, HIP, KNEE of every leg) or 12.
        rotor_inertia: reflected (output-side) rotor inertias ``gear_ratio^2 J_rotor``
            (kg m^2) in place of the URDF's: 3 numbers (ABAD, HIP, KNEE) or 12, written
            as Drake's rotor inertia with gear ratio 1.  Every leg joint needs one (the
            knee's is the ``I^kn`` of the contact observer (2.18)).
        knee_signs: the sign of each leg's knee angle in the nominal stance (FL, FR, HL,
            HR: -1 a knee pointing backward as Panther's); ``None`` takes the sign of
            the midpoint of the knee's range, or -1 if it is unlimited or spans 0.
    """

    name: str = "quadruped"
    urdf: str = ""
    packages: dict[str, str] = field(default_factory=dict)
    base_link: str = "base"
    joint_names: list[str] = field(default_factory=lambda: [
        f"{leg}_{joint}" for leg in LEG_NAMES for joint in JOINTS_PER_LEG])
    foot_links: list[str] = field(default_factory=lambda: [f"{leg}_foot" for leg in LEG_NAMES])
    foot_radius: float | None = None
    nominal_height: float = 0.2
    srb_inertia: list[float] | None = None
    add_actuators: bool = False
    replace_collisions: bool = False
    body_box: list[float] | None = None
    foot_stiffness: float | None = None
    effort_limits: list[float] | None = None
    velocity_limits: list[float] | None = None
    rotor_inertia: list[float] | None = None
    knee_signs: list[float] | None = None

    def error(self, field_name: str, message: str) -> RobotDescriptionError:
        """The one-line error ``robot description NAME: FIELD: MESSAGE``."""
        return RobotDescriptionError(f"robot description {self.name!r}: {field_name}: "
                                     f"{message}")

    def validate(self) -> "QuadrupedDescription":
        """Checks what can be checked without the URDF.

        Raises:
            RobotDescriptionError: naming the field.
        """
        def positive(x) -> bool:
            return isinstance(x, int | float) and bool(np.isfinite(x)) and x > 0.0

        if not self.urdf:
            raise self.error("urdf", "is empty")
        if len(self.joint_names) != 12 or len(set(self.joint_names)) != 12:
            raise self.error("joint_names", f"must be 12 distinct names (4 legs x ABAD, "
                             f"HIP, KNEE), got {len(self.joint_names)}: {self.joint_names}")
        if len(self.foot_links) != 4 or len(set(self.foot_links)) != 4:
            raise self.error("foot_links", f"must name 4 distinct links, got "
                             f"{self.foot_links}")
        if not positive(self.nominal_height):
            raise self.error("nominal_height", f"must be positive, got {self.nominal_height}")
        if self.foot_radius is not None and not positive(self.foot_radius):
            raise self.error("foot_radius", f"must be positive, got {self.foot_radius}")
        if self.srb_inertia is not None and len(self.srb_inertia) not in (3, 9):
            raise self.error("srb_inertia", f"must have 3 or 9 numbers, got "
                             f"{self.srb_inertia}")
        if self.body_box is not None and (len(self.body_box) != 3
                                          or not all(positive(s) for s in self.body_box)):
            raise self.error("body_box", f"must be 3 positive sizes, got {self.body_box}")
        if self.foot_stiffness is not None and not positive(self.foot_stiffness):
            raise self.error("foot_stiffness", f"must be positive, got {self.foot_stiffness}")
        for name in ("effort_limits", "velocity_limits"):
            limits = getattr(self, name)
            if limits is None:
                continue
            if len(limits) not in (3, 12):
                raise self.error(name, f"must have 3 (ABAD, HIP, KNEE) or 12 numbers, got "
                                 f"{len(limits)}")
            if not all(positive(x) for x in limits):
                raise self.error(name, f"must be positive and finite, got {limits}")
        if self.rotor_inertia is not None and (
                len(self.rotor_inertia) not in (3, 12)
                or not all(positive(x) for x in self.rotor_inertia)):
            raise self.error("rotor_inertia", f"must be 3 (ABAD, HIP, KNEE) or 12 positive "
                             f"numbers, got {self.rotor_inertia}")
        if self.knee_signs is not None and (len(self.knee_signs) != 4 or any(
                s not in (-1, 1) for s in self.knee_signs)):
            raise self.error("knee_signs", f"must be 4 numbers, each -1 or 1, got "
                             f"{self.knee_signs}")
        return self

    def limits(self, name: str) -> np.ndarray | None:
        """``effort_limits``, ``velocity_limits`` or ``rotor_inertia`` as 12 numbers
        (``None`` if not given)."""
        limits = getattr(self, name)
        if limits is None:
            return None
        limits = np.asarray(limits, dtype=float)
        return np.tile(limits, 4) if limits.size == 3 else limits


@dataclass(frozen=True, eq=False)
class QuadrupedModel:
    """A 12-DoF quadruped as the controllers see it, derived from its URDF.

    Attributes:
        name: label.
        joint_names: the 12 leg joints in the controllers' order (leg-major).
        mass: total mass (kg).
        com_B: CoM in B in the nominal stance (m).
        inertia_B: composite rotational inertia about the CoM in the nominal stance, B
            axes (kg m^2).
        srb_inertia_B: the inertia of the MPC's single rigid body (kg m^2):
            ``inertia_B`` unless the description gives one.
        legs: the legs' geometry and inertias (:class:`LegGeometry`).
        foot_radius: radius of the spherical feet (m).
        nominal_height: base height above flat ground in the nominal stance (m).
        nominal_joint_angles: (12,) joint angles of the nominal stance (rad).
        effort_limit, velocity_limit: (12,) joint torque (N m) and speed (rad/s) limits.
        position_lower, position_upper: (12,) joint ranges (rad; +-inf if unlimited).
        body_size: (3,) extents of the base's collision box (m), or of the hips' span when
            it has none (for drawings).
        description: what the model was derived from.
    """

    name: str
    joint_names: tuple[str, ...]
    mass: float
    com_B: np.ndarray
    inertia_B: np.ndarray
    srb_inertia_B: np.ndarray
    legs: LegGeometry
    foot_radius: float
    nominal_height: float
    nominal_joint_angles: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray
    body_size: np.ndarray
    description: QuadrupedDescription

    @property
    def weight(self) -> float:
        """``m g`` (N)."""
        return self.mass * GRAVITY

    @property
    def hip_positions_B(self) -> np.ndarray:
        """(4, 3) HIP joint origins in B with the ABAD joints at zero (m)."""
        return self.legs.abad_origin + self.legs.hip_origin

    @property
    def thigh_lengths(self) -> np.ndarray:
        """(4,) HIP-to-KNEE distances (m)."""
        return np.linalg.norm(self.legs.knee_origin, axis=1)

    @property
    def shank_lengths(self) -> np.ndarray:
        """(4,) KNEE-to-foot-centre distances (m)."""
        return np.linalg.norm(self.legs.foot_origin, axis=1)

    @property
    def leg_length(self) -> float:
        """Mean hip-to-foot-centre length of the stretched leg, thigh plus shank (m): the
        length the controllers scale with (:mod:`panther_drake.sim.scaling`)."""
        return float(np.mean(self.thigh_lengths + self.shank_lengths))

    @property
    def knee_rotor_inertia(self) -> np.ndarray:
        """(4,) reflected rotor inertia of the knees (kg m^2), the ``I^kn`` of (2.18)."""
        return self.legs.rotor_inertia[:, 2].copy()
