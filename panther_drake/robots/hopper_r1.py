"""Robot R1: the single-legged hopper on a boom (Chapters 4 and 5).

R1 is "a 2 DoF leg module rigidly mounted on the end of a passive boom system
with radius R_boom = 1.25 m" (Section 4.3.4).  The planners model it as a
point mass with ``q = [x, z]`` (Table 4.1).  The Drake model keeps the leg
and replaces the boom by its planar idealization: a body that translates in
the world x-z plane without rotating::

    world --x (prismatic, +x)--> x_slider (massless)
          --z (prismatic, +z)--> base --hip (+y)--> thigh --knee (+y)--> shank
          --fixed--> foot (massless frame at the centre of the foot sphere)

The hip joint is at the origin of ``base``, so the hip's world position is
``[x, z]``.  The boom's own inertia and the curvature of the boom's path are
not modelled.

Leg angles follow :mod:`panther_drake.robots.leg`: both joints rotate about
+y, zero is the leg straight down, the knee bends backward (``q_knee < 0``).
R1's state is ``x = [x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]`` (m, rad, m/s, rad/s).

Besides the parameters and the URDF, the module holds R1's kinematics (hip, knee and
foot, IK) and its rigid-body dynamics in closed form (:func:`rigid_body_terms`, the
Lagrangian of the two-link leg on the translating base, compiled; :func:`system_com`),
which the jump controller evaluates at 1 kHz instead of a MultibodyPlant; the tests check
them against MultibodyPlant on the URDF of the same parameters.

:class:`HopperR1Params` is the single source of every number in
``models/hopper_r1.urdf``.  Thesis values are cited; values the
thesis does not give are marked ``chosen`` with their reason, here only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from panther_drake.jit import njit
from panther_drake.robots import leg
from panther_drake.robots.actuator import GEAR_RATIO, J_OUT
from panther_drake.robots.quadruped import GRAVITY
from panther_drake.robots.urdf import ContactMaterial, UrdfWriter, box_inertia, rod_inertia_z

#: Names of R1's joints in the URDF, in the order of its generalized positions.
JOINT_NAMES: tuple[str, ...] = ("x", "z", "hip", "knee")
#: Names of the actuated joints (one actuator each, named ``<joint>_motor``).
ACTUATED_JOINTS: tuple[str, ...] = ("hip", "knee")
URDF_FILENAME = "hopper_r1.urdf"

#: Compliant point contact of the foot (chosen): with 1e4 N/m a 0.91 kg robot
#: standing on its foot compresses it by about 0.9 mm.
DEFAULT_FOOT_CONTACT = ContactMaterial(
    stiffness=1.0e4,  # chosen, N/m
    dissipation=5.0,  # chosen, s/m (Hunt-Crossley, TAMSI and lagged solvers)
    relaxation_time=0.01,  # chosen, s (SAP solver)
    # chosen: Drake combines it with a surface's mu_s into 2 mu_s / (1 + mu_s), so the
    # contact grips at least as well as the surface's mu_s the planners assume.
    mu_static=1.0,
    mu_dynamic=1.0,  # chosen
)


def check_leg_params(p, cls_name: str) -> None:
    """Validation shared by :class:`HopperR1Params` and ``BipedR2Params``.

    Raises:
        ValueError: naming the first offending field.
    """
    positive = {
        "total_mass": p.total_mass,
        "thigh_length": p.thigh_length,
        "shank_length": p.shank_length,
        "thigh_mass": p.thigh_mass,
        "shank_mass": p.shank_mass,
        "thigh_radius": p.thigh_radius,
        "shank_radius": p.shank_radius,
        "foot_radius": p.foot_radius,
        "torque_limit": p.torque_limit,
        "speed_limit": p.speed_limit,
        "gear_ratio": p.gear_ratio,
    }
    for name, value in positive.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{cls_name}.{name} must be positive and finite, got {value}")
    for name in ("hip_rotor_inertia", "knee_rotor_inertia"):
        value = getattr(p, name)
        if not (np.isfinite(value) and value >= 0.0):
            raise ValueError(f"{cls_name}.{name} must be non-negative and finite, got {value}")
    if not p.body_mass > 0.0:
        raise ValueError(
            f"{cls_name}: the leg links ({p.total_mass - p.body_mass:.6g} kg) leave no mass "
            f"for the body (total_mass = {p.total_mass} kg)"
        )
    for name in ("hip_limits", "knee_limits"):
        lower, upper = getattr(p, name)
        if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
            raise ValueError(f"{cls_name}.{name} must be finite with lower < upper, got "
                             f"({lower}, {upper})")
    if not p.knee_limits[0] < 0.0:
        raise ValueError(
            f"{cls_name}.knee_limits must admit the knee-backward branch q_knee < 0, "
            f"got {p.knee_limits}"
        )
    c = p.contact
    if not (c.stiffness > 0.0 and c.dissipation >= 0.0 and c.relaxation_time >= 0.0):
        raise ValueError(f"{cls_name}.contact: stiffness must be positive and the "
                         f"dissipation and relaxation time non-negative, got {c}")
    if not 0.0 <= c.mu_dynamic <= c.mu_static:
        raise ValueError(f"{cls_name}.contact: need 0 <= mu_dynamic <= mu_static, got {c}")


class PlanarLegParams:
    """Methods shared by the parameter dataclasses of the planar robots R1 and R2,
    whose legs are the same two-link module (fields ``thigh_*``, ``shank_*``,
    ``gear_ratio``, ``hip_rotor_inertia``, ``knee_rotor_inertia``)."""

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def leg_mass(self) -> float:
        """Thigh plus shank of one leg (kg)."""
        return self.thigh_mass + self.shank_mass

    @property
    def reach(self) -> float:
        """Fully extended leg: hip to foot centre (m)."""
        return self.thigh_length + self.shank_length

    def reflected_inertia(self, joint: str) -> float:
        """``gear_ratio^2 * rotor_inertia`` of a hip or knee joint (``hip``,
        ``front_knee``, ...), kg m^2."""
        if joint.endswith("hip"):
            rotor = self.hip_rotor_inertia
        elif joint.endswith("knee"):
            rotor = self.knee_rotor_inertia
        else:
            raise ValueError(f"no rotor on joint {joint!r}: expected a hip or knee joint")
        return self.gear_ratio**2 * rotor


@dataclass(frozen=True)
class HopperR1Params(PlanarLegParams):
    """Physical parameters of R1.  SI units: kg, m, N m, rad/s, kg m^2."""

    # --- thesis -----------------------------------------------------------
    #: Total moving mass: "The R1 robot is 0.91 kg" (Section 4.3.4, Chapter 4
    #: experiments); :meth:`chapter5` gives the 1.1 kg of Section 5.4.4.
    total_mass: float = 0.91
    thigh_length: float = 0.14  # Table 2.1, linkage length (thigh): "Panther-type leg"
    shank_length: float = 0.14  # Table 2.1, linkage length (shin)
    #: Joint torque limit: "both hip and knee torques are within the torque
    #: limit (10 Nm)" (Section 5.4.5, Fig. 5.8).  Chapter 4 gives no number
    #: for R1; the same leg module is used (Section 5.4.4), so the same limit.
    torque_limit: float = 10.0
    speed_limit: float = 33.4  # Table 2.1, max. HIP/KNEE speed
    #: Output-side gear ratio of the HIP/KNEE modules (Section 2.2, Table 2.2).
    gear_ratio: float = GEAR_RATIO
    #: Rotor inertia on the motor side (kg m^2), ``J_out / GR^2`` so that Drake's
    #: reflected inertia ``GR^2 * rotor_inertia`` equals Table 2.2's J_out.
    hip_rotor_inertia: float = J_OUT["hip"] / GEAR_RATIO**2
    knee_rotor_inertia: float = J_OUT["knee"] / GEAR_RATIO**2

    # --- chosen: the thesis is silent ---------------------------------------
    # Section 2.1.3: the thigh and shank weigh under 10 % of a leg module, the
    # premise of the massless-leg model; the same values as Panther's links.
    thigh_mass: float = 0.04  # chosen
    shank_mass: float = 0.02  # chosen (includes the foot)
    thigh_radius: float = 0.01  # chosen: rod inertia and visual of the thigh
    shank_radius: float = 0.005  # chosen: carbon tube shank (Section 2.1.3)
    foot_radius: float = 0.01  # chosen: Nylon foot with Sorbothane cushion (Section 2.1.3)
    #: Box of the body (visual and rotational inertia; R1 does not rotate, so
    #: the inertia only has to be valid).
    body_size: tuple[float, float, float] = (0.08, 0.06, 0.06)  # chosen
    hip_limits: tuple[float, float] = (-np.pi, np.pi)  # chosen: the hip turns 360 deg (2.1.3)
    knee_limits: tuple[float, float] = (-2.8, 0.0)  # chosen: knee bends backward only
    contact: ContactMaterial = DEFAULT_FOOT_CONTACT

    def __post_init__(self) -> None:
        check_leg_params(self, type(self).__name__)
        if not all(np.isfinite(s) and s > 0.0 for s in self.body_size):
            raise ValueError(f"HopperR1Params.body_size must be positive, got {self.body_size}")

    @classmethod
    def chapter5(cls, **overrides) -> HopperR1Params:
        """R1 as used in Chapter 5: "the total moving mass is 1.1 kg" (Section 5.4.4)."""
        return cls(**{"total_mass": 1.1, **overrides})

    # --- derived quantities -------------------------------------------------
    @property
    def body_mass(self) -> float:
        """Mass of ``base``: everything that is not the leg links (kg)."""
        return self.total_mass - self.leg_mass


# --- URDF ------------------------------------------------------------------
def _size(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def write_planar_leg(w: UrdfWriter, p, parent: str, hip_xyz, prefix: str = "") -> None:
    """Adds a Panther-type planar leg (thigh, shank, foot) to ``w``.

    Joints ``{prefix}hip`` at ``hip_xyz`` in ``parent`` and ``{prefix}knee``,
    both about +y; links ``{prefix}thigh``, ``{prefix}shank`` and the massless
    ``{prefix}foot`` frame at the foot-sphere centre.  ``p`` provides the leg
    fields of :class:`HopperR1Params` (also used by R2).
    """
    thigh, shank, foot = f"{prefix}thigh", f"{prefix}shank", f"{prefix}foot"
    hip, knee = f"{prefix}hip", f"{prefix}knee"
    w.link(
        thigh,
        p.thigh_mass,
        com=(0.0, 0.0, -p.thigh_length / 2),
        inertia=rod_inertia_z(p.thigh_mass, p.thigh_length, p.thigh_radius),
        visuals=[("cylinder", {"radius": f"{p.thigh_radius:.10g}",
                               "length": f"{p.thigh_length:.10g}"},
                  (0.0, 0.0, -p.thigh_length / 2), "link_orange")],
    )
    w.joint(hip, "revolute", parent, thigh, xyz=hip_xyz, axis=(0, 1, 0),
            lower=p.hip_limits[0], upper=p.hip_limits[1],
            effort=p.torque_limit, velocity=p.speed_limit)
    w.link(
        shank,
        p.shank_mass,
        com=(0.0, 0.0, -p.shank_length / 2),
        inertia=rod_inertia_z(p.shank_mass, p.shank_length, p.shank_radius),
        visuals=[("cylinder", {"radius": f"{p.shank_radius:.10g}",
                               "length": f"{p.shank_length:.10g}"},
                  (0.0, 0.0, -p.shank_length / 2), "link_black")],
    )
    w.joint(knee, "revolute", thigh, shank, xyz=(0.0, 0.0, -p.thigh_length), axis=(0, 1, 0),
            lower=p.knee_limits[0], upper=p.knee_limits[1],
            effort=p.torque_limit, velocity=p.speed_limit)
    sphere = {"radius": f"{p.foot_radius:.10g}"}
    w.link(foot, 0.0, visuals=[("sphere", sphere, (0, 0, 0), "foot_blue")],
           collisions=[("sphere", sphere, (0, 0, 0), p.contact)])
    w.joint(f"{prefix}foot_fixed", "fixed", shank, foot, xyz=(0.0, 0.0, -p.shank_length))
    # Reflected rotor inertia: Drake adds gear_ratio^2 * rotor_inertia to the
    # joint's diagonal of the mass matrix.
    w.actuator(hip, rotor_inertia=p.hip_rotor_inertia, gear_ratio=p.gear_ratio)
    w.actuator(knee, rotor_inertia=p.knee_rotor_inertia, gear_ratio=p.gear_ratio)


def write_materials(w: UrdfWriter) -> None:
    w.material("body_grey", (0.35, 0.35, 0.38, 1.0))
    w.material("link_orange", (0.95, 0.55, 0.15, 1.0))
    w.material("link_black", (0.1, 0.1, 0.1, 1.0))
    w.material("foot_blue", (0.15, 0.35, 0.8, 1.0))


def hopper_r1_urdf(params: HopperR1Params | None = None) -> str:
    """The URDF text of R1 for ``params`` (default: :class:`HopperR1Params`)."""
    p = params or HopperR1Params()
    w = UrdfWriter("hopper_r1")
    w.comment("Generated by panther_drake.robots.hopper_r1.hopper_r1_urdf(); do not edit.")
    w.comment("Numbers: panther_drake/robots/hopper_r1.py (thesis Sections 4.3.4, 5.4.4, "
              "Table 2.1, Table 2.2, chosen values).")
    w.comment("Planar idealization of the boom: base translates in x-z, does not rotate.")
    write_materials(w)
    w.link("x_slider", 0.0)
    w.joint("x", "prismatic", "world", "x_slider", axis=(1, 0, 0))
    w.link(
        "base",
        p.body_mass,
        inertia=box_inertia(p.body_mass, p.body_size),
        visuals=[("box", {"size": _size(p.body_size)}, (0, 0, 0), "body_grey")],
    )
    w.joint("z", "prismatic", "x_slider", "base", axis=(0, 0, 1))
    write_planar_leg(w, p, "base", (0.0, 0.0, 0.0))
    return w.to_string()


# --- kinematics --------------------------------------------------------------
def hip_position(q_base: np.ndarray) -> np.ndarray:
    """Hip position in the world, ``[x, z]`` (m): the base coordinates themselves."""
    q_base = np.asarray(q_base, dtype=float)
    return q_base[..., :2].copy()


def knee_position(q_joint: np.ndarray, params: HopperR1Params | None = None) -> np.ndarray:
    """Knee position relative to the hip, ``[x, z]`` (m), for ``q_joint = [q_hip, q_knee]``."""
    p = params or HopperR1Params()
    return leg.knee_position(q_joint, p.thigh_length)


def foot_position(q_joint: np.ndarray, params: HopperR1Params | None = None) -> np.ndarray:
    """Foot (sphere centre) relative to the hip, ``[x, z]`` (m).

    The base does not rotate, so this is also the world-frame offset: the foot
    is at ``hip_position(q[:2]) + foot_position(q[2:])``.
    """
    p = params or HopperR1Params()
    return leg.foot_position(q_joint, p.thigh_length, p.shank_length)


def foot_jacobian(q_joint: np.ndarray, params: HopperR1Params | None = None) -> np.ndarray:
    """``d p_foot / d [q_hip, q_knee]`` (2x2, rows x and z).

    Joint torques producing a foot force ``f``: ``tau = J^T f``.  The world
    Jacobian w.r.t. ``[x, z, q_hip, q_knee]`` is ``[I_2, J]``.
    """
    p = params or HopperR1Params()
    return leg.foot_jacobian(q_joint, p.thigh_length, p.shank_length)


def inverse_kinematics(p_foot_rel_hip: np.ndarray,
                       params: HopperR1Params | None = None) -> np.ndarray:
    """``[q_hip, q_knee]`` placing the foot at ``p_foot_rel_hip = [x, z]``, knee backward.

    Raises:
        ValueError: if the target is out of reach.
    """
    p = params or HopperR1Params()
    return leg.inverse_kinematics(p_foot_rel_hip, p.thigh_length, p.shank_length)


# --- dynamics ----------------------------------------------------------------------
def system_com(x: np.ndarray, params: HopperR1Params) -> tuple[np.ndarray, np.ndarray]:
    """Whole-robot CoM position and velocity (world ``[x, z]``, m and m/s) from R1's state
    ``[x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]``: body at the hip, thigh and shank at
    their midpoints (as in the URDF), massless foot.  The planners' point mass (Table 4.1)
    is this CoM."""
    p = params
    q, v = np.asarray(x[:4], dtype=float), np.asarray(x[4:8], dtype=float)
    knee = knee_position(q[2:], p)
    foot = foot_position(q[2:], p)
    c_th, c_sh = p.thigh_mass / p.total_mass, p.shank_mass / p.total_mass
    offset = c_th * knee / 2 + c_sh * (knee + foot) / 2
    Jk = np.array([[-p.thigh_length * np.cos(q[2]), 0.0],
                   [p.thigh_length * np.sin(q[2]), 0.0]])
    Jf = foot_jacobian(q[2:], p)
    v_off = (c_th * Jk / 2 + c_sh * (Jk + Jf) / 2) @ v[2:]
    return q[:2] + offset, v[:2] + v_off


def inertial_constants(params: HopperR1Params) -> np.ndarray:
    """The inertial constants of :func:`rigid_body_terms`, from the same parameters and
    formulas the URDF is written from: ``[m_base, m_thigh, m_shank (kg), l_thigh,
    l_shank (m), I_thigh, I_shank (kg m^2, about y through the link's CoM), I_r,hip,
    I_r,knee (kg m^2, reflected rotor inertia GR^2 J_rotor, Table 2.2)]``."""
    p = params
    return np.array([
        p.body_mass, p.thigh_mass, p.shank_mass, p.thigh_length, p.shank_length,
        rod_inertia_z(p.thigh_mass, p.thigh_length, p.thigh_radius)[1, 1],
        rod_inertia_z(p.shank_mass, p.shank_length, p.shank_radius)[1, 1],
        p.reflected_inertia("hip"), p.reflected_inertia("knee")])


@njit
def rigid_body_terms(q_joint: np.ndarray, v_joint: np.ndarray, k: np.ndarray):
    """R1's rigid-body terms at joint angles ``q_joint = [q_hip, q_knee]`` (rad) and rates
    ``v_joint`` (rad/s), in generalized velocities ``v = [vx, vz, v_hip, v_knee]``; ``k``
    from :func:`inertial_constants`.  (They do not depend on the base position.)

    Returns ``(M, c, g, Jf, bf, Jc, bc)``: the mass matrix ``M`` (4, 4) and the Coriolis
    and centripetal forces ``c = C(q, v) v`` (4,) and generalized gravity forces ``g`` (4,)
    of ``M vdot + c = g + B tau + Jf^T f``; the foot's world Jacobian ``Jf`` (2, 4) and
    bias acceleration ``bf = Jf_dot v`` (2,); the same for the whole-robot CoM, ``Jc``,
    ``bc``.

    Derivation: with ``e(a) = [-sin a, -cos a]`` (a link pointing down at angle ``a``,
    :mod:`panther_drake.robots.leg`), the thigh's CoM is at ``hip + l1 e(q1) / 2``, the
    shank's at ``hip + l1 e(q1) + l2 e(q1 + q2) / 2``; each link ``i`` contributes
    ``m_i J_i^T J_i`` (CoM Jacobian ``J_i``) plus ``I_i`` on its angular rate (``q1``,
    ``q1 + q2``; planar rotation about y, a principal axis, so no gyroscopic term) to
    ``M``, ``m_i J_i^T J_i_dot v`` to ``c`` and ``m_i J_i^T a_g`` to ``g``; the reflected
    rotor inertias add to the joints' diagonal entries, as MultibodyPlant does.
    """
    m_b, m1, m2, l1, l2, i1, i2, ir1, ir2 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], \
        k[8]
    q1, q12 = q_joint[0], q_joint[0] + q_joint[1]
    w1, w12 = v_joint[0], v_joint[0] + v_joint[1]
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    # CoM Jacobians (columns vx, vz, v_hip, v_knee) and J_dot v of base, thigh, shank.
    Jb = np.zeros((2, 4))
    Jb[0, 0] = Jb[1, 1] = 1.0
    J1 = Jb.copy()
    J1[0, 2], J1[1, 2] = -0.5 * l1 * c1, 0.5 * l1 * s1
    J2 = Jb.copy()
    J2[0, 2], J2[1, 2] = -l1 * c1 - 0.5 * l2 * c12, l1 * s1 + 0.5 * l2 * s12
    J2[0, 3], J2[1, 3] = -0.5 * l2 * c12, 0.5 * l2 * s12
    a1 = np.array([0.5 * l1 * s1 * w1 * w1, 0.5 * l1 * c1 * w1 * w1])
    a2 = np.array([l1 * s1 * w1 * w1 + 0.5 * l2 * s12 * w12 * w12,
                   l1 * c1 * w1 * w1 + 0.5 * l2 * c12 * w12 * w12])
    M = m_b * (Jb.T @ Jb) + m1 * (J1.T @ J1) + m2 * (J2.T @ J2)
    M[2, 2] += i1 + i2 + ir1
    M[2, 3] += i2
    M[3, 2] += i2
    M[3, 3] += i2 + ir2
    c = m1 * (J1.T @ a1) + m2 * (J2.T @ a2)
    g = (m_b * Jb.T + m1 * J1.T + m2 * J2.T) @ np.array([0.0, -GRAVITY])
    # The foot: hip + l1 e(q1) + l2 e(q1 + q2) (the foot sphere's centre).
    Jf = Jb.copy()
    Jf[0, 2], Jf[1, 2] = -l1 * c1 - l2 * c12, l1 * s1 + l2 * s12
    Jf[0, 3], Jf[1, 3] = -l2 * c12, l2 * s12
    bf = np.array([l1 * s1 * w1 * w1 + l2 * s12 * w12 * w12,
                   l1 * c1 * w1 * w1 + l2 * c12 * w12 * w12])
    m = m_b + m1 + m2
    Jc = (m_b * Jb + m1 * J1 + m2 * J2) / m
    bc = (m1 * a1 + m2 * a2) / m
    return M, c, g, Jf, bf, Jc, bc
