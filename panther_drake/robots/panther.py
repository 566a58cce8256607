"""Panther's parameters (Table 2.1) and its URDF model.

:class:`PantherParams` is the single source of every number in
``models/panther.urdf``.  Thesis values are cited; where the
thesis is silent the value is marked ``chosen`` with its reason, in this file
only.

Frames and ordering: body frame B at the CoM of the robot in
its nominal stance, x forward, z up; legs FL, FR, HL, HR; each leg ABAD (about
body x), HIP and KNEE (about the y axis of the ABAD link), knees bending
backward (``q_knee < 0``, see :mod:`panther_drake.robots.leg`).

The inertia of Table 2.1
------------------------
Table 2.1 gives ``I = diag(0.026, 0.112, 0.075)`` kg m^2 for the whole robot.
No rigid body has it: principal moments must satisfy the triangle inequality
and here ``Ixx + Izz = 0.101 < Iyy = 0.112``.  The URDF instead carries the
physically valid inertia closest to it: the legs' contribution at the nominal
stance is fixed by their masses and geometry, and the base link's principal
moments ``b`` minimise ``|| composite(b) - I_table ||_F`` subject to being the
inertia of a body at least as wide as the real one (``bx + bz - by >=
2 m_base w^2 / 12``, the ``2 sum(m y^2)`` of a uniform slab of width ``w``).
The solution, diag of the composite = (0.0339, 0.1041, 0.0829)
with Ixz = -0.0011 from the backward knees, moves each diagonal entry by
0.0079 kg m^2 (see :meth:`PantherParams.composite_inertia` and the printout of
``python -m panther_drake.robots.write_models``); the MPC's single-rigid-body
model may keep Table 2.1's values, a realistic model mismatch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panther_drake.robots import actuator, leg
from panther_drake.robots.quadruped import JOINTS_PER_LEG as JOINT_NAMES_PER_LEG
from panther_drake.robots.quadruped import LEG_NAMES, QuadrupedDescription
from panther_drake.robots.urdf import ContactMaterial, UrdfWriter, box_inertia, rod_inertia_z

#: (sign_x, sign_y) of each leg: front +x, left +y.
LEG_SIGNS: dict[str, tuple[float, float]] = {
    "FL": (1.0, 1.0),
    "FR": (1.0, -1.0),
    "HL": (-1.0, 1.0),
    "HR": (-1.0, -1.0),
}


@dataclass(frozen=True)
class PantherParams:
    """Physical parameters of Panther.  SI units: kg, m, N m, rad/s."""

    # --- Table 2.1 -------------------------------------------------------
    total_mass: float = 5.5  # Table 2.1, total mass
    body_length: float = 0.301  # Table 2.1, body length (motor to motor): hips at +-L/2
    thigh_length: float = 0.14  # Table 2.1, linkage length (thigh)
    shank_length: float = 0.14  # Table 2.1, linkage length (shin)
    enclosing_size: tuple[float, float, float] = (0.405, 0.235, 0.145)  # Table 2.1, LxWxH
    inertia_table: tuple[float, float, float] = (0.026, 0.112, 0.075)  # Table 2.1, Ixx Iyy Izz
    abad_torque_limit: float = 8.41  # Table 2.1, max. ABAD torque
    leg_torque_limit: float = 9.811  # Table 2.1, max. HIP/KNEE torque
    abad_speed_limit: float = 79.8  # Table 2.1, max. ABAD speed
    leg_speed_limit: float = 33.4  # Table 2.1, max. HIP/KNEE speed

    # --- chosen: the thesis is silent ------------------------------------
    # Body width between the ABAD axes and the ABAD-to-hip offset, from the
    # author's public RF-MPC code: hips at (+-L/2, +-(W/2 + d), 0).
    body_width: float = 0.088  # chosen (RF-MPC code)
    abad_offset: float = 0.05  # chosen (RF-MPC code)
    body_height: float = 0.05  # chosen (RF-MPC code), visual and collision box
    # Link masses.  Section 2.1.3: the legs are light so that the control can
    # assume massless legs; together these make 8 % of the total mass.  The
    # HIP and KNEE motors sit on the ABAD link in the real robot; lumping them
    # into the base (and the ABAD link) keeps the legs light as Table 2.1's
    # single-body inertia assumes.
    abad_link_mass: float = 0.05  # chosen
    thigh_mass: float = 0.04  # chosen
    shank_mass: float = 0.02  # chosen (includes the foot)
    foot_radius: float = 0.01  # chosen: Nylon foot with Sorbothane cushion (Section 2.1.3)
    #: Nominal CoM height above flat ground (the author's RF-MPC code).
    nominal_height: float = 0.20  # chosen (RF-MPC code)
    # Joint ranges.  The hip rotates 360 deg (Section 2.1.3): a continuous
    # joint.  ABAD and knee ranges are not given.
    abad_range: tuple[float, float] = (-0.8, 0.8)  # chosen
    knee_range: tuple[float, float] = (-2.8, 0.0)  # chosen: knee bends backward only
    # Compliant point contact of the Sorbothane-cushioned feet: ~1.3 mm
    # static deflection per foot in a four-foot stance.
    foot_contact: ContactMaterial = field(
        default_factory=lambda: ContactMaterial(
            stiffness=1.0e4,  # chosen, N/m
            dissipation=5.0,  # chosen, s/m (Hunt-Crossley, TAMSI/lagged)
            relaxation_time=0.01,  # chosen, s (SAP)
            mu_static=0.8,  # chosen
            mu_dynamic=0.6,  # chosen: a safe value for rubber on common floors
        )
    )
    body_contact: ContactMaterial = field(
        default_factory=lambda: ContactMaterial(
            stiffness=1.0e5, dissipation=5.0, relaxation_time=0.01, mu_static=0.6, mu_dynamic=0.5
        )
    )

    def __post_init__(self) -> None:
        positive = {
            "total_mass": self.total_mass,
            "body_length": self.body_length,
            "thigh_length": self.thigh_length,
            "shank_length": self.shank_length,
            "body_width": self.body_width,
            "abad_offset": self.abad_offset,
            "foot_radius": self.foot_radius,
            "nominal_height": self.nominal_height,
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"PantherParams.{name} must be positive and finite, got {value}")
        if self.base_mass <= 0.0:
            raise ValueError("PantherParams: leg link masses exceed the total mass")
        reach = self.thigh_length + self.shank_length
        if not self.nominal_height - self.foot_radius < reach:
            raise ValueError(
                f"PantherParams.nominal_height {self.nominal_height} m is out of the legs' reach"
            )

    # --- derived quantities -------------------------------------------------
    @property
    def leg_link_masses(self) -> tuple[float, float, float]:
        return (self.abad_link_mass, self.thigh_mass, self.shank_mass)

    @property
    def leg_mass(self) -> float:
        """Mass of one leg (kg): ABAD link, thigh, shank."""
        return float(sum(self.leg_link_masses))

    @property
    def base_mass(self) -> float:
        return self.total_mass - 4.0 * self.leg_mass

    def abad_position(self, leg_name: str) -> np.ndarray:
        """ABAD joint position in B at the nominal stance (m)."""
        sx, sy = LEG_SIGNS[leg_name]
        return np.array([sx * self.body_length / 2, sy * self.body_width / 2, 0.0])

    def hip_position(self, leg_name: str) -> np.ndarray:
        """HIP joint position in B with ABAD at zero (m): (+-L/2, +-(W/2 + d), 0)."""
        sx, sy = LEG_SIGNS[leg_name]
        return np.array(
            [sx * self.body_length / 2, sy * (self.body_width / 2 + self.abad_offset), 0.0]
        )

    def nominal_joint_angles(self) -> np.ndarray:
        """Joint angles (12, leg-major: FL abad/hip/knee, FR ..., HL ..., HR ...) of the
        nominal stance: feet straight below the hips, foot spheres touching the ground
        when the CoM is at ``nominal_height``."""
        q_leg = leg.inverse_kinematics(
            np.array([0.0, -(self.nominal_height - self.foot_radius)]),
            self.thigh_length,
            self.shank_length,
        )
        return np.tile(np.array([0.0, q_leg[0], q_leg[1]]), 4)

    def _link_inertias_nominal(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """(mass, CoM in B, rotational inertia about the CoM in B axes) of every leg
        link at the nominal stance."""
        _, q_hip, q_knee = self.nominal_joint_angles()[:3]  # ABAD at zero
        knee_x, knee_z = leg.knee_position(np.array([q_hip, q_knee]), self.thigh_length)
        out = []
        for name in LEG_NAMES:
            _, sy = LEG_SIGNS[name]
            abad_com = self.abad_position(name) + np.array([0.0, sy * self.abad_offset / 2, 0.0])
            out.append((self.abad_link_mass, abad_com, self.abad_link_inertia()))
            hip = self.hip_position(name)
            knee = hip + np.array([knee_x, 0.0, knee_z])
            for mass, start, length, angle, inertia in (
                (self.thigh_mass, hip, self.thigh_length, q_hip, self.thigh_inertia()),
                (self.shank_mass, knee, self.shank_length, q_hip + q_knee, self.shank_inertia()),
            ):
                R = _rot_y(angle)
                out.append((mass, start + R @ np.array([0.0, 0.0, -length / 2]),
                            R @ inertia @ R.T))
        return out

    def abad_link_inertia(self) -> np.ndarray:
        return box_inertia(self.abad_link_mass, (0.04, self.abad_offset, 0.04))

    def thigh_inertia(self) -> np.ndarray:
        return rod_inertia_z(self.thigh_mass, self.thigh_length, 0.01)

    def shank_inertia(self) -> np.ndarray:
        return rod_inertia_z(self.shank_mass, self.shank_length, 0.005)

    def base_com(self) -> np.ndarray:
        """Base link CoM in B (m) that puts the robot's CoM at B's origin in the
        nominal stance."""
        links = self._link_inertias_nominal()
        first_moment = sum(m * c for m, c, _ in links)
        return -first_moment / self.base_mass

    def _legs_and_offset_inertia(self) -> np.ndarray:
        """Composite inertia about B's origin of everything but the base's own
        rotational inertia: legs plus the base's parallel-axis term."""
        total = np.zeros((3, 3))
        c = self.base_com()
        total += self.base_mass * (c @ c * np.eye(3) - np.outer(c, c))
        for m, r, inertia in self._link_inertias_nominal():
            total += inertia + m * (r @ r * np.eye(3) - np.outer(r, r))
        return total

    def base_inertia(self) -> np.ndarray:
        """Principal moments (diagonal) of the base link about its CoM (kg m^2).

        Minimises ``|| composite - diag(inertia_table) ||_F`` over diagonal base
        inertias that a body of width ``body_width`` could have (module
        docstring).  One linear inequality is active, so the minimiser is the
        Euclidean projection of the unconstrained optimum onto that half-space.
        """
        rest = np.diag(self._legs_and_offset_inertia())
        b = np.asarray(self.inertia_table) - rest
        # Half-space a.b >= c with a = (1, -1, 1): bx + bz - by >= 2 m w^2 / 12.
        a = np.array([1.0, -1.0, 1.0])
        c = 2.0 * self.base_mass * self.body_width**2 / 12.0
        if a @ b < c:
            b = b + (c - a @ b) * a / (a @ a)
        if np.any(b <= 0.0) or b[0] + b[1] < b[2] or b[1] + b[2] < b[0]:
            raise ValueError("PantherParams: no valid base inertia near Table 2.1")
        return np.diag(b)

    def composite_inertia(self) -> np.ndarray:
        """Rotational inertia of the whole robot about its CoM in the nominal stance,
        B axes (kg m^2): what the URDF realizes in place of Table 2.1's."""
        return self.base_inertia() + self._legs_and_offset_inertia()


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def panther_urdf(params: PantherParams | None = None) -> str:
    """The URDF text of Panther for ``params`` (default: :class:`PantherParams`)."""
    p = params or PantherParams()
    w = UrdfWriter("panther")
    w.comment("Generated by panther_drake.robots.panther.panther_urdf(); do not edit by hand.")
    w.comment("Numbers: panther_drake/robots/panther.py (Table 2.1, Table 2.2, chosen values).")
    w.material("body_grey", (0.35, 0.35, 0.38, 1.0))
    w.material("motor_black", (0.1, 0.1, 0.1, 1.0))
    w.material("link_orange", (0.95, 0.55, 0.15, 1.0))
    w.material("foot_blue", (0.15, 0.35, 0.8, 1.0))
    body_box = (p.body_length, p.body_width, p.body_height)
    w.link(
        "base",
        p.base_mass,
        com=p.base_com(),
        inertia=p.base_inertia(),
        visuals=[("box", {"size": " ".join(f"{s:.6g}" for s in body_box)}, (0, 0, 0),
                  "body_grey")],
        collisions=[("box", {"size": " ".join(f"{s:.6g}" for s in body_box)}, (0, 0, 0),
                     p.body_contact)],
    )
    gear = actuator.GEAR_RATIO  # Table 2.2 / Section 2.2.2
    for name in LEG_NAMES:
        _, sy = LEG_SIGNS[name]
        abad, hip, knee = (f"{name}_{j}" for j in JOINT_NAMES_PER_LEG)
        w.link(
            f"{name}_abad_link",
            p.abad_link_mass,
            com=(0.0, sy * p.abad_offset / 2, 0.0),
            inertia=p.abad_link_inertia(),
            visuals=[("cylinder", {"radius": "0.022", "length": "0.03"},
                      (0.0, sy * p.abad_offset, 0.0), "motor_black")],
        )
        w.joint(abad, "revolute", "base", f"{name}_abad_link", xyz=p.abad_position(name),
                axis=(1, 0, 0), lower=p.abad_range[0], upper=p.abad_range[1],
                effort=p.abad_torque_limit, velocity=p.abad_speed_limit)
        w.link(
            f"{name}_thigh",
            p.thigh_mass,
            com=(0.0, 0.0, -p.thigh_length / 2),
            inertia=p.thigh_inertia(),
            visuals=[("cylinder", {"radius": "0.01", "length": f"{p.thigh_length:.6g}"},
                      (0.0, 0.0, -p.thigh_length / 2), "link_orange")],
        )
        w.joint(hip, "continuous", f"{name}_abad_link", f"{name}_thigh",
                xyz=(0.0, sy * p.abad_offset, 0.0), axis=(0, 1, 0),
                effort=p.leg_torque_limit, velocity=p.leg_speed_limit)
        w.link(
            f"{name}_shank",
            p.shank_mass,
            com=(0.0, 0.0, -p.shank_length / 2),
            inertia=p.shank_inertia(),
            visuals=[("cylinder", {"radius": "0.006", "length": f"{p.shank_length:.6g}"},
                      (0.0, 0.0, -p.shank_length / 2), "motor_black")],
        )
        w.joint(knee, "revolute", f"{name}_thigh", f"{name}_shank",
                xyz=(0.0, 0.0, -p.thigh_length), axis=(0, 1, 0),
                lower=p.knee_range[0], upper=p.knee_range[1],
                effort=p.leg_torque_limit, velocity=p.leg_speed_limit)
        # The foot: a massless frame at the sphere centre, welded to the shank.
        w.link(
            f"{name}_foot",
            0.0,
            visuals=[("sphere", {"radius": f"{p.foot_radius:.6g}"}, (0, 0, 0), "foot_blue")],
            collisions=[("sphere", {"radius": f"{p.foot_radius:.6g}"}, (0, 0, 0),
                         p.foot_contact)],
        )
        w.joint(f"{name}_foot_fixed", "fixed", f"{name}_shank", f"{name}_foot",
                xyz=(0.0, 0.0, -p.shank_length))
        # Reflected rotor inertia J_out = GR^2 J_rotor (Table 2.2): Drake adds
        # gear_ratio^2 * rotor_inertia to the joint's mass-matrix diagonal.
        for joint, module in ((abad, "abad"), (hip, "hip"), (knee, "knee")):
            w.actuator(joint, rotor_inertia=actuator.J_OUT[module] / gear**2, gear_ratio=gear)
    return w.to_string()


def panther_description(params: PantherParams | None = None) -> QuadrupedDescription:
    """What Panther's URDF does not hold: its nominal stance height and the inertia of
    Table 2.1 for the MPC's single rigid body (a deliberate model mismatch: no rigid body
    has it, see the module docstring; the plant carries the closest valid one).  The
    URDF is ``models/panther.urdf``, or the one generated for ``params``."""
    p = params or PantherParams()
    if params is None or params == PantherParams():
        urdf = "package://panther_drake/models/panther.urdf"
    else:
        urdf = _write_generated(p)
    return QuadrupedDescription(name="panther", urdf=urdf, nominal_height=p.nominal_height,
                                srb_inertia=list(p.inertia_table))


def _write_generated(p: PantherParams) -> str:
    """The URDF of ``p`` in a temporary file (named by its content), for parsing."""
    import hashlib
    import tempfile
    from pathlib import Path

    text = panther_urdf(p)
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f"panther_drake_panther_{digest}.urdf"
    if not path.is_file():
        path.write_text(text)
    return str(path)
