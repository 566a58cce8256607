"""Robot R2: the planar two-legged robot on a boom (Section 4.4).

R2 "is composed of a torso made of a carbon fiber tube and two legs modules",
the centre of the torso "connected via a bearing to the end of the boom"
(Section 4.4.5).  The planners model it as one rigid body with ``q = [x, z,
theta]`` (Table 4.1).  The Drake model keeps the legs and replaces the boom by
its planar idealization::

    world --x (prismatic, +x)--> x_slider (massless)
          --z (prismatic, +z)--> z_slider (massless)
          --pitch (revolute, +y)--> base (the torso, CoM at its origin)
    base --front_hip (+y) at (+L/2, 0, 0)--> front_thigh --front_knee--> front_shank
         --fixed--> front_foot;   the same with ``back_`` at (-L/2, 0, 0).

Generalized positions used by the functions here (not necessarily Drake's
order; see :func:`position_indices`)::

    q_full = [x, z, pitch, q_front_hip, q_front_knee, q_back_hip, q_back_knee]

Every angle is about +y, as in :mod:`panther_drake.robots.leg`, so a positive
``pitch`` turns the torso's +x axis toward -z (nose down), and the leg angles
add to it: the world angle of a thigh is ``pitch + q_hip``.  Both legs lie in
the torso's x-z plane (y = 0); only the feet carry collision geometry, so the
two feet can touch each other but the shanks pass through each other.

:class:`BipedR2Params` is the single source of every number in
``models/biped_r2.urdf``.  Thesis values are cited; values the
thesis does not give are marked ``chosen`` with their reason, here only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panther_drake.robots import leg as leg_kinematics
from panther_drake.robots.actuator import GEAR_RATIO, J_OUT
from panther_drake.robots.hopper_r1 import (
    DEFAULT_FOOT_CONTACT,
    PlanarLegParams,
    check_leg_params,
    write_materials,
    write_planar_leg,
)
from panther_drake.robots.panther import PantherParams
from panther_drake.robots.urdf import ContactMaterial, UrdfWriter

#: Leg names, in the order of ``foot_positions`` rows and of ``q_full``.
LEGS: tuple[str, ...] = ("front", "back")
#: Names of R2's joints in the URDF, in the order of ``q_full``.
JOINT_NAMES: tuple[str, ...] = (
    "x", "z", "pitch", "front_hip", "front_knee", "back_hip", "back_knee",
)
#: Names of the actuated joints (one actuator each, named ``<joint>_motor``).
ACTUATED_JOINTS: tuple[str, ...] = ("front_hip", "front_knee", "back_hip", "back_knee")
URDF_FILENAME = "biped_r2.urdf"

#: Panther's Table 2.1: "the rest of the physical parameters can be found in Table 2.1"
#: (Section 4.4.5); R2's torso inertia is scaled from Panther's.
_TABLE_2_1 = PantherParams()
_R2_MASS = 2.56  # Section 4.4.5


@dataclass(frozen=True)
class BipedR2Params(PlanarLegParams):
    """Physical parameters of R2.  SI units: kg, m, N m, rad/s, kg m^2."""

    # --- thesis -----------------------------------------------------------
    #: "The total mass of the robot is 2.56 kg, and the rest of the physical
    #: parameters can be found in Table 2.1" (Section 4.4.5).
    total_mass: float = _R2_MASS
    body_length: float = _TABLE_2_1.body_length  # Table 2.1: hips at +-L/2
    thigh_length: float = _TABLE_2_1.thigh_length  # Table 2.1
    shank_length: float = _TABLE_2_1.shank_length  # Table 2.1
    torque_limit: float = _TABLE_2_1.leg_torque_limit  # Table 2.1, max. HIP/KNEE torque
    speed_limit: float = _TABLE_2_1.leg_speed_limit  # Table 2.1, max. HIP/KNEE speed
    gear_ratio: float = GEAR_RATIO  # Section 2.2, Table 2.2
    hip_rotor_inertia: float = J_OUT["hip"] / GEAR_RATIO**2  # Table 2.2 J_out / GR^2
    knee_rotor_inertia: float = J_OUT["knee"] / GEAR_RATIO**2  # Table 2.2 J_out / GR^2

    # --- chosen: the thesis is silent ---------------------------------------
    #: Pitch inertia of the whole robot about its CoM with the legs straight
    #: down (q = 0): the ``I_theta`` of Table 4.1.  Chosen: Table 2.1's Iyy (of the
    #: heavier Panther of the same body length) scaled by the mass ratio, i.e. the same
    #: mass distribution.  It is below
    #: the bound M (L/2)^2 = 0.058 kg m^2 of all the mass at the hips, as it
    #: must be for a robot whose heavy motors sit at the ends of the torso.  The
    #: torso link's own inertia is what remains after the legs (see
    #: :attr:`torso_pitch_inertia`).
    pitch_inertia: float = _TABLE_2_1.inertia_table[1] * _R2_MASS / _TABLE_2_1.total_mass
    #: Out-of-plane moments of the torso link (irrelevant for planar motion,
    #: only need to be physically valid): roll scaled like the pitch; yaw equal
    #: to the pitch, as for a slender body along x.
    torso_roll_inertia: float = (_TABLE_2_1.inertia_table[0] * _R2_MASS
                                 / _TABLE_2_1.total_mass)
    torso_tube_size: float = 0.03  # chosen: side of the torso's visual box (carbon tube)
    thigh_mass: float = 0.04  # chosen (as R1 and Panther, Section 2.1.3: light legs)
    shank_mass: float = 0.02  # chosen (includes the foot)
    thigh_radius: float = 0.01  # chosen
    shank_radius: float = 0.005  # chosen
    foot_radius: float = 0.01  # chosen
    hip_limits: tuple[float, float] = (-np.pi, np.pi)  # chosen: the hip turns 360 deg (2.1.3)
    knee_limits: tuple[float, float] = (-2.8, 0.0)  # chosen: knee bends backward only
    contact: ContactMaterial = DEFAULT_FOOT_CONTACT

    def __post_init__(self) -> None:
        name = type(self).__name__
        check_leg_params(self, name)
        for field in ("body_length", "pitch_inertia", "torso_roll_inertia", "torso_tube_size"):
            value = getattr(self, field)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}.{field} must be positive and finite, got {value}")
        if not self.torso_pitch_inertia > 0.0:
            raise ValueError(
                f"{name}.pitch_inertia = {self.pitch_inertia} kg m^2 is smaller than the "
                f"legs' own contribution; the torso would need a negative inertia"
            )
        if self.torso_roll_inertia > 2.0 * self.torso_pitch_inertia:
            raise ValueError(
                f"{name}: torso inertia diag({self.torso_roll_inertia}, "
                f"{self.torso_pitch_inertia}, {self.torso_pitch_inertia}) violates the "
                f"triangle inequality"
            )

    # --- derived quantities -------------------------------------------------
    @property
    def body_mass(self) -> float:
        """Mass of the torso link ``base`` (kg)."""
        return self.total_mass - 2.0 * self.leg_mass

    def hip_offset(self, leg_name: str | int) -> np.ndarray:
        """Hip position in the torso frame, ``[x, z]`` (m): ``(+-L/2, 0)``."""
        sign = 1.0 if _leg_index(leg_name) == 0 else -1.0
        return np.array([sign * self.body_length / 2, 0.0])

    def com_and_pitch_inertia(self, q_joints: np.ndarray) -> tuple[np.ndarray, float]:
        """Whole-robot CoM in the torso frame ``[x, z]`` (m) and pitch inertia about it
        (kg m^2), for ``q_joints = [q_fh, q_fk, q_bh, q_bk]``."""
        return _com_and_pitch_inertia(self, np.asarray(q_joints, dtype=float),
                                      self.torso_pitch_inertia)

    @property
    def torso_pitch_inertia(self) -> float:
        """Iyy of the torso link about its CoM: :attr:`pitch_inertia` minus what the
        legs (straight down) add about the robot's CoM."""
        _, legs_only = _com_and_pitch_inertia(self, np.zeros(4), 0.0)
        return self.pitch_inertia - legs_only

    @property
    def torso_inertia(self) -> np.ndarray:
        """Rotational inertia of the torso link about its CoM (3x3, kg m^2)."""
        iyy = self.torso_pitch_inertia
        return np.diag([self.torso_roll_inertia, iyy, iyy])


def _com_and_pitch_inertia(p: BipedR2Params, q_joints: np.ndarray,
                           torso_iyy: float) -> tuple[np.ndarray, float]:
    # (mass, CoM in torso x-z, Iyy about own CoM).  Iyy of a link is unchanged
    # by its rotation about y.
    parts = [(p.body_mass, np.zeros(2), torso_iyy)]
    l1, l2 = p.thigh_length, p.shank_length
    for i, name in enumerate(LEGS):
        q_leg = q_joints[2 * i:2 * i + 2]
        hip = p.hip_offset(name)
        parts.append((p.thigh_mass, hip + leg_kinematics.knee_position(q_leg, l1 / 2),
                      p.thigh_mass * (3 * p.thigh_radius**2 + l1**2) / 12))
        parts.append((p.shank_mass, hip + leg_kinematics.foot_position(q_leg, l1, l2 / 2),
                      p.shank_mass * (3 * p.shank_radius**2 + l2**2) / 12))
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    iyy = sum(i + m * float((c - com) @ (c - com)) for m, c, i in parts)
    return com, iyy


# --- URDF ------------------------------------------------------------------
def biped_r2_urdf(params: BipedR2Params | None = None) -> str:
    """The URDF text of R2 for ``params`` (default: :class:`BipedR2Params`)."""
    p = params or BipedR2Params()
    w = UrdfWriter("biped_r2")
    w.comment("Generated by panther_drake.robots.biped_r2.biped_r2_urdf(); do not edit.")
    w.comment("Numbers: panther_drake/robots/biped_r2.py (thesis Section 4.4.5, Table 2.1, "
              "Table 2.2, chosen values).")
    w.comment("Planar idealization of the boom: the torso translates in x-z and pitches.")
    write_materials(w)
    w.link("x_slider", 0.0)
    w.joint("x", "prismatic", "world", "x_slider", axis=(1, 0, 0))
    w.link("z_slider", 0.0)
    w.joint("z", "prismatic", "x_slider", "z_slider", axis=(0, 0, 1))
    t = p.torso_tube_size
    w.link(
        "base",
        p.body_mass,
        inertia=p.torso_inertia,
        visuals=[("box", {"size": f"{p.body_length:.10g} {t:.10g} {t:.10g}"}, (0, 0, 0),
                  "body_grey")],
    )
    w.joint("pitch", "continuous", "z_slider", "base", axis=(0, 1, 0))
    for name in LEGS:
        x, z = p.hip_offset(name)
        write_planar_leg(w, p, "base", (x, 0.0, z), prefix=f"{name}_")
    return w.to_string()


# --- kinematics --------------------------------------------------------------
def _leg_index(leg_name: str | int) -> int:
    if leg_name in (0, "front"):
        return 0
    if leg_name in (1, "back"):
        return 1
    raise ValueError(f"unknown leg {leg_name!r}; expected 'front', 'back', 0 or 1")


def _rotation(pitch: np.ndarray) -> np.ndarray:
    """x-z block of the rotation about +y by ``pitch``: ``[[c, s], [-s, c]]`` (..., 2, 2)."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.stack([np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)], axis=-2)


def _split(q_full: np.ndarray) -> np.ndarray:
    q_full = np.asarray(q_full, dtype=float)
    if q_full.shape[-1] != 7:
        raise ValueError(f"q_full must have 7 entries {JOINT_NAMES}, got shape {q_full.shape}")
    return q_full


def hip_positions(q_base: np.ndarray, params: BipedR2Params | None = None) -> np.ndarray:
    """World hip positions ``[[x, z]_front, [x, z]_back]`` (..., 2, 2) for
    ``q_base = [x, z, pitch, ...]``."""
    p = params or BipedR2Params()
    q_base = np.asarray(q_base, dtype=float)
    R = _rotation(q_base[..., 2])
    offsets = np.stack([p.hip_offset(0), p.hip_offset(1)])  # (2, 2)
    return q_base[..., None, :2] + np.einsum("...ij,kj->...ki", R, offsets)


def leg_foot_position(q_leg: np.ndarray, params: BipedR2Params | None = None) -> np.ndarray:
    """Foot relative to its hip in the torso frame, ``[x, z]`` (m), for ``[q_hip, q_knee]``."""
    p = params or BipedR2Params()
    return leg_kinematics.foot_position(q_leg, p.thigh_length, p.shank_length)


def leg_foot_jacobian(q_leg: np.ndarray, params: BipedR2Params | None = None) -> np.ndarray:
    """``d (foot rel. hip, torso frame) / d [q_hip, q_knee]`` (2x2)."""
    p = params or BipedR2Params()
    return leg_kinematics.foot_jacobian(q_leg, p.thigh_length, p.shank_length)


def inverse_kinematics(p_foot_rel_hip: np.ndarray,
                       params: BipedR2Params | None = None) -> np.ndarray:
    """``[q_hip, q_knee]`` of one leg placing its foot at ``p_foot_rel_hip = [x, z]``
    (torso frame, relative to that leg's hip), knee backward.

    Raises:
        ValueError: if the target is out of reach.
    """
    p = params or BipedR2Params()
    return leg_kinematics.inverse_kinematics(p_foot_rel_hip, p.thigh_length, p.shank_length)


def foot_positions(q_full: np.ndarray, params: BipedR2Params | None = None) -> np.ndarray:
    """World foot positions ``[[x, z]_front, [x, z]_back]`` (..., 2, 2)."""
    p = params or BipedR2Params()
    q = _split(q_full)
    R = _rotation(q[..., 2])
    out = []
    for i in range(2):
        r_B = p.hip_offset(i) + leg_foot_position(q[..., 3 + 2 * i:5 + 2 * i], p)
        out.append(q[..., :2] + np.einsum("...ij,...j->...i", R, r_B))
    return np.stack(out, axis=-2)


def foot_jacobian(q_full: np.ndarray, params: BipedR2Params | None,
                  leg: str | int) -> np.ndarray:
    """``d p_foot_W / d q_full`` of one leg (..., 2, 7), rows world x and z.

    Columns: ``x, z`` give the identity; ``pitch`` gives ``dR/dpitch r_B`` with
    ``r_B`` the foot in the torso frame; the leg's own joints ``R J_leg``; the
    other leg zeros.  All joints are 1-DoF, so this is also the Jacobian with
    respect to ``q_full``'s velocities.
    """
    p = params or BipedR2Params()
    i = _leg_index(leg)
    q = _split(q_full)
    q_leg = q[..., 3 + 2 * i:5 + 2 * i]
    pitch = q[..., 2]
    R = _rotation(pitch)
    c, s = np.cos(pitch), np.sin(pitch)
    dR = np.stack([np.stack([-s, c], axis=-1), np.stack([-c, -s], axis=-1)], axis=-2)
    r_B = p.hip_offset(i) + leg_foot_position(q_leg, p)
    J = np.zeros((*q.shape[:-1], 2, 7))
    J[..., 0, 0] = 1.0
    J[..., 1, 1] = 1.0
    J[..., :, 2] = np.einsum("...ij,...j->...i", dR, r_B)
    J[..., :, 3 + 2 * i:5 + 2 * i] = R @ leg_foot_jacobian(q_leg, p)
    return J


def joint_angles_for_feet(q_base: np.ndarray, p_feet_W: np.ndarray,
                          params: BipedR2Params | None = None) -> np.ndarray:
    """Leg joint angles ``[q_fh, q_fk, q_bh, q_bk]`` that put the feet at the world
    positions ``p_feet_W = [[x, z]_front, [x, z]_back]`` for torso ``q_base =
    [x, z, pitch]`` (knee-backward branch): the IK of Section 4.4.1.

    Raises:
        ValueError: if a foot is out of its leg's reach.
    """
    p = params or BipedR2Params()
    q_base = np.asarray(q_base, dtype=float)
    p_feet_W = np.asarray(p_feet_W, dtype=float)
    hips = hip_positions(q_base, p)  # (..., 2, 2)
    R = _rotation(q_base[..., 2])
    # Torso frame: R^T (p_W - hip_W).
    rel_B = np.einsum("...ji,...kj->...ki", R, p_feet_W - hips)
    q = inverse_kinematics(rel_B, p)  # (..., 2, 2): leg, joint
    return q.reshape(*q.shape[:-2], 4)
